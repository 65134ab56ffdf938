"""FlexibleVehicle.fmu through fmpy against the monolithic simulation (issue: FMUs).

The 10 s elastic scenario A (divergence limit lifted, so both runs cover all 10 s): the vehicle
FMU driven through fmpy's FMU2Slave at a 1 ms communication step (the environment computed in
Python at every communication point, as a master would feed it), against the monolithic
simulation at the same internal RK4 step (2.5e-4 s), measured in one run. Target: ratio <= 1.3.

Usage: ``python build.py && python benchmarks/bench_fmu.py [--json] [--fmu build/FlexibleVehicle.fmu]``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))


def run_fmu(path: str, environment, stop_s: float, step_s: float) -> tuple[float, float]:
    """Wall time [s] and final Mach number of the FMU driven over ``stop_s`` at ``step_s``."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    description = read_model_description(path)
    unzip_dir = extract(path)
    references = {v.name: v.valueReference for v in description.modelVariables}
    fmu = FMU2Slave(guid=description.guid, unzipDirectory=unzip_dir,
                    modelIdentifier=description.coSimulation.modelIdentifier, instanceName="vehicle")
    start = time.perf_counter()
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    real_inputs = [references[n] for n in ("thrust", "air_density", "speed_of_sound")]
    motor = [references["motor_on"]]
    altitude = [references["altitude"]]
    n_steps = int(round(stop_s / step_s))
    for n in range(n_steps):
        t = n * step_s
        inputs = environment.inputs(t, fmu.getReal(altitude)[0])
        fmu.setReal(real_inputs, [inputs.thrust_n, inputs.air_density_kg_m3, inputs.speed_of_sound_m_s])
        fmu.setBoolean(motor, [inputs.motor_on])
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=(n + 1) * step_s - t)
    elapsed = time.perf_counter() - start
    mach = fmu.getReal([references["mach"]])[0]
    fmu.terminate()
    fmu.freeInstance()
    return elapsed, mach


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--fmu", default=str(ROOT / "build" / "FlexibleVehicle.fmu"))
    parser.add_argument("--stop", type=float, default=10.0, help="simulated time [s]")
    args = parser.parse_args()

    from flexvehicle.dynamics import ModelOptions
    from flexvehicle.simulate import scenario_a, scenario_environment, scenario_model, simulate
    from fmu_support import release_pythonfmu_libraries

    if not Path(args.fmu).is_file():
        sys.exit(f"bench_fmu: {args.fmu} not found; run python build.py first")
    scenario = replace(scenario_a(), alpha_limit_deg=90.0)
    model = scenario_model(scenario, ModelOptions())
    environment = scenario_environment(scenario, model.vehicle)

    start = time.perf_counter()
    monolithic = simulate(scenario, model=model, stop_s=args.stop, output_interval_s=0.1)
    monolithic_s = time.perf_counter() - start
    fmu_s, fmu_mach = run_fmu(args.fmu, environment, args.stop, 1e-3)
    release_pythonfmu_libraries()

    figures = {
        "simulated_s": args.stop,
        "monolithic_s": monolithic_s,
        "fmu_fmpy_1ms_s": fmu_s,
        "ratio_fmu_to_monolithic": fmu_s / monolithic_s,
        "final_mach_monolithic": float(monolithic.table["mach"][-1]),
        "final_mach_fmu": fmu_mach,
    }
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f"elastic scenario A, {args.stop:g} s, RK4 2.5e-4 s")
    print(f"  monolithic (environment at every RK4 stage)   {monolithic_s:8.2f} s")
    print(f"  FMU through fmpy, 1 ms communication step     {fmu_s:8.2f} s")
    print(f"  ratio FMU / monolithic                        {fmu_s / monolithic_s:8.2f}   (target <= 1.3)")
    print(f"  final Mach: monolithic {figures['final_mach_monolithic']:.6f}, FMU {fmu_mach:.6f}")


if __name__ == "__main__":
    main()
