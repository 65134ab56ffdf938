"""The internal loads (SPEC section 12) in C against Python, measured in one run.

- One evaluation of the force-summation loads of one state: :meth:`flexvehicle.loads.LoadModel.loads`
  (Python) against :meth:`flexvehicle.runtime.vehicle.CLoadModel.loads` (``vehicle_loads.c``
  through ctypes), at 1 station (the FMU's ``load_station``) and at 52 (a run's columns and its
  51-station envelope), with one right-hand side of each runtime as the unit.
- A flight with loads against the same flight without (2 s of scenario A, elastic, step 5e-4 s,
  recorded every 2 ms, 11 envelope stations: the Monte Carlo bending-moment outcome's setting),
  on both runtimes.

Usage: ``python benchmarks/bench_loads.py [--json]``. Prints ratios of numbers measured in this
run (the machine's load changes the absolute figures, not much the ratios).
"""

from __future__ import annotations

import argparse
import json
import time
import timeit

import numpy as np


def per_call(function, repeat: int = 5, number: int = 200) -> float:
    return min(timeit.repeat(function, repeat=repeat, number=number)) / number


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print the numbers as JSON")
    args = parser.parse_args()

    from flexvehicle import dynamics, loads
    from flexvehicle.runtime.vehicle import c_model_for, export_model_for
    from flexvehicle.simulate import scenario_a, simulate

    export = export_model_for(None, None, 200)
    model = dynamics.build_model(export.vehicle, export.aero, dynamics.ModelOptions(), modal=export.modal)
    c_model = c_model_for(model)
    state = model.initial_state(dynamics.InitialConditions(), 336.0)
    state[13:] = 1e-3
    inputs = dynamics.FlightInputs(9e4, True, 1.1, 336.0, fin_pitch_rad=0.01)
    results = {"rhs_python_s": per_call(lambda: model.rhs(0.0, state, inputs)),
               "rhs_c_ctypes_s": per_call(lambda: c_model.rhs(0.0, state, inputs))}
    for label, stations in (("1", [5.0]), ("52", np.concatenate([[5.0], np.linspace(0.0, 10.0, 51)]))):
        python_loads, c_loads = loads.LoadModel(model, stations), c_model.load_model(stations)
        results[f"loads_{label}_python_s"] = per_call(lambda: python_loads.loads(state, inputs))
        results[f"loads_{label}_c_s"] = per_call(lambda: c_loads.loads(state, inputs))
    settings = dict(stop_s=2.0, step_s=5e-4, output_interval_s=2e-3)
    for runtime in ("python", "c"):
        simulate(scenario_a(), stop_s=0.01, step_s=5e-4, output_interval_s=2e-3, runtime=runtime, model=model)
        start = time.perf_counter()
        simulate(scenario_a(), runtime=runtime, model=model, **settings)
        plain = time.perf_counter() - start
        start = time.perf_counter()
        simulate(scenario_a(), runtime=runtime, model=model, load_stations_m=(5.0,), envelope_stations=11, **settings)
        results[f"flight_with_loads_over_without_{runtime}"] = (time.perf_counter() - start) / plain
    if args.json:
        print(json.dumps(results, indent=2))
        return
    for label in ("1", "52"):
        python_s, c_s = results[f"loads_{label}_python_s"], results[f"loads_{label}_c_s"]
        print(f"loads at {label:>2} stations: Python {python_s / results['rhs_python_s']:.1f} rhs, "
              f"C {c_s / results['rhs_c_ctypes_s']:.1f} C rhs (ctypes); C is {python_s / c_s:.0f}x faster")
    for runtime in ("python", "c"):
        print(f"2 s of scenario A with loads (11 envelope stations) / without, {runtime} runtime: "
              f"{results[f'flight_with_loads_over_without_{runtime}']:.2f}x")


if __name__ == "__main__":
    main()
