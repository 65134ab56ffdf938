"""Variable mass and loads (issue 19): their cost against the constant-mass flight.

- Scenario A, elastic (3 + 1 modes), 3 s at a 1e-3 s step (the burn), constant mass against
  ``--variable-mass`` with 5 burned fractions; models built beforehand, so the ratio is that of
  the integration (target in the issue: 1.3). The builds are printed separately (the variable-mass
  model is 5 modal analyses).
- The same constant-mass flight with loads at 3 stations and a 51-station envelope, recorded every
  0.01 s, against without.
- The same two flights (constant mass, variable mass) on the C runtime (``runtime="c"``,
  ``native/runtime/vehicle_mass.c``), the data exported and the library built beforehand (a
  warm-up run of each), the C model's construction inside ``simulate`` (measured alone) left
  out; skipped with a note when no C compiler is found.

Ratios measured in one run, best of ``--repeat`` (CPU time; the machine may be shared).
Usage: ``python benchmarks/bench_variable_mass.py [--json] [--repeat N] [--stop S]``.
"""

from __future__ import annotations

import argparse
import json
import time


def _cpu(function):
    start = time.process_time()
    function()
    return time.process_time() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--stop", type=float, default=3.0)
    args = parser.parse_args()

    from flexvehicle.dynamics import ModelOptions
    from flexvehicle.simulate import scenario_a, scenario_model, simulate, variable_mass_model

    scenario, options = scenario_a(), ModelOptions()
    holder = {}
    build_constant = _cpu(lambda: holder.update(model=scenario_model(scenario, options)))
    build_variable = _cpu(lambda: holder.update(variable=variable_mass_model(scenario, options)))
    settings = dict(step_s=1e-3, stop_s=args.stop)
    best = {"constant": float("inf"), "variable": float("inf"), "loads": float("inf")}
    for _ in range(max(1, args.repeat)):
        best["constant"] = min(best["constant"], _cpu(lambda: simulate(scenario, options, model=holder["model"],
                                                                      **settings)))
        best["variable"] = min(best["variable"], _cpu(lambda: simulate(
            scenario, options, variable_mass=True, variable_model=holder["variable"], **settings)))
        best["loads"] = min(best["loads"], _cpu(lambda: simulate(scenario, options, model=holder["model"],
                                                                load_stations_m=[2.5, 5.0, 7.5], **settings)))
    result = {
        "build_constant_s": build_constant, "build_variable_s": build_variable,
        "constant_s": best["constant"], "variable_s": best["variable"], "loads_s": best["loads"],
        "variable_ratio": best["variable"] / best["constant"], "loads_ratio": best["loads"] / best["constant"],
    }
    try:
        from flexvehicle.runtime import library_path

        library_path()
    except Exception as error:  # no C compiler: the C runtime's ratio is not measured
        result["c_runtime"] = f"not measured: {error}"
    else:
        def c_constant():
            simulate(scenario, options, model=holder["model"], runtime="c", **settings)

        def c_variable():
            simulate(scenario, options, variable_mass=True, variable_model=holder["variable"], runtime="c",
                     **settings)

        from flexvehicle.runtime.vehicle import c_model_for, c_variable_model_for

        c_constant(), c_variable()  # export and compile once
        c_best = {"constant": float("inf"), "variable": float("inf"), "build_constant": float("inf"),
                  "build_variable": float("inf")}
        for _ in range(max(1, args.repeat) + 1):
            c_best["constant"] = min(c_best["constant"], _cpu(c_constant))
            c_best["variable"] = min(c_best["variable"], _cpu(c_variable))
            # simulate builds its C model on every call (parse the data, assemble the models): that
            # part, measured alone, is left out of the ratio, as the Python builds are
            c_best["build_constant"] = min(c_best["build_constant"], _cpu(lambda: c_model_for(holder["model"])))
            c_best["build_variable"] = min(c_best["build_variable"],
                                           _cpu(lambda: c_variable_model_for(holder["variable"])))
        c_constant_s = c_best["constant"] - c_best["build_constant"]
        c_variable_s = c_best["variable"] - c_best["build_variable"]
        result.update(c_constant_s=c_constant_s, c_variable_s=c_variable_s,
                      c_build_constant_s=c_best["build_constant"], c_build_variable_s=c_best["build_variable"],
                      c_variable_ratio=c_variable_s / c_constant_s)
    if args.json:
        print(json.dumps(result, indent=2))
    else:
        print(f"model build: constant {build_constant:.2f} s, variable mass (5 fractions) {build_variable:.2f} s")
        print(f"{args.stop:g} s of scenario A elastic at 1e-3 s: constant {best['constant']:.2f} s, variable mass "
              f"{best['variable']:.2f} s (ratio {result['variable_ratio']:.2f}, target 1.3), with loads "
              f"{best['loads']:.2f} s (ratio {result['loads_ratio']:.2f})")
        if "c_variable_ratio" in result:
            print(f"the same on the C runtime: constant {result['c_constant_s']:.3f} s, variable mass "
                  f"{result['c_variable_s']:.3f} s (ratio {result['c_variable_ratio']:.2f}, target 1.3); C model "
                  f"builds (left out) {result['c_build_constant_s'] * 1e3:.1f} ms and "
                  f"{result['c_build_variable_s'] * 1e3:.1f} ms")
        else:
            print(f"C runtime {result['c_runtime']}")


if __name__ == "__main__":
    main()
