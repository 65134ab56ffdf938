"""Cost of the Python right-hand side and a bit-for-bit check of the runs that use it.

The Python right-hand side (:meth:`flexvehicle.dynamics.FlexibleVehicleModel.rhs`, the
variable-mass one of :mod:`flexvehicle.propellant`, the staged environment of
:func:`flexvehicle.simulate.simulate`) is evaluated by the monolithic simulation, by the Python
FlexibleVehicle FMU and thus by most slow tests. Its speed-ups must leave every result bit for
bit unchanged; this script checks that and measures the gain.

``--hashes`` prints, as JSON, the sha256 of the full table (and the end reason) of each run:
scenario A rigid and elastic (10 s, default options), the prototype options
(``axial_force_follower=False, geometric_stiffness=False``), an input-hold run
(``input_hold_s=1e-3``), a variable-mass run, a turbulent run (moderate Dryden, seed 7), a
closed-loop run with the fins moving (rate gain 0.05 s) and thrust misalignment with a CG
offset (the last five 1 s).

``--speed`` prints the CPU time (``time.process_time``) of the rigid 10 s and elastic scenario A
runs (models prebuilt) and of one right-hand side call.

Without either, with ``--base SRC`` (the ``src`` folder of another checkout, e.g. a worktree of
main), it runs both in subprocesses, the current code's ``src`` and the base's, alternating
``--repeat`` times, prints the CPU ratios new / base and asserts that the hashes are identical.

Usage: ``python benchmarks/bench_python_rhs.py --base /work/wt/py-hotpath-base/src [--repeat 2]``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

HERE_SRC = Path(__file__).resolve().parents[1] / "src"


def table_hash(run) -> str:
    digest = hashlib.sha256(run.table.tobytes())
    digest.update(repr((run.table.dtype.names, run.diverged, run.t_end_s, run.reason)).encode())
    return digest.hexdigest()


def hashes() -> dict[str, str]:
    from flexvehicle.autopilot import AutopilotParameters
    from flexvehicle.dynamics import ModelOptions
    from flexvehicle.simulate import scenario_a, simulate

    a = scenario_a()
    runs = {
        "rigid": lambda: simulate(a, ModelOptions(elastic=False)),
        "elastic": lambda: simulate(a, ModelOptions()),
        "prototype": lambda: simulate(a, ModelOptions(axial_force_follower=False, geometric_stiffness=False)),
        "input_hold": lambda: simulate(a, ModelOptions(), input_hold_s=1e-3, stop_s=1.0),
        "variable_mass": lambda: simulate(a, ModelOptions(), variable_mass=True, stop_s=1.0),
        "variable_mass_hold": lambda: simulate(a, ModelOptions(), variable_mass=True, input_hold_s=1e-3, stop_s=0.5),
        "turbulent": lambda: simulate(replace(a, turbulence=2, turbulence_seed=7), ModelOptions(), stop_s=1.0),
        "closed_loop": lambda: simulate(a, ModelOptions(), autopilot=AutopilotParameters(rate_gain_s=0.05,
                                                                                         roll_gain_s=0.01),
                                        stop_s=1.0),
        "misaligned": lambda: simulate(a, ModelOptions(thrust_misalignment_pitch_rad=0.01,
                                                       thrust_misalignment_yaw_rad=-0.004,
                                                       cg_offset_y_m=0.002, cg_offset_z_m=-0.003), stop_s=1.0),
    }
    return {name: table_hash(make()) for name, make in runs.items()}


def speed() -> dict[str, float]:
    import numpy as np

    from flexvehicle.dynamics import FlightInputs, ModelOptions
    from flexvehicle.simulate import scenario_a, scenario_model, simulate

    a = scenario_a()
    result = {}
    for label, options in (("rigid", ModelOptions(elastic=False)), ("elastic", ModelOptions())):
        model = scenario_model(a, options)
        start = time.process_time()
        simulate(a, options, model=model)
        result[f"{label}_cpu_s"] = time.process_time() - start
    model = scenario_model(a, ModelOptions())
    state = model.initial_state(a.initial, 336.4)
    state[13:] = np.linspace(-1e-3, 1e-3, state.size - 13)
    inputs = FlightInputs(90e3, True, 1.1, 336.4)
    calls = 20000
    rhs = model.rhs
    start = time.process_time()
    for _ in range(calls):
        rhs(0.0, state, inputs)
    result["rhs_us"] = (time.process_time() - start) / calls * 1e6
    return result


def run_child(src: str, flag: str) -> dict:
    env = dict(os.environ, PYTHONPATH=src)
    out = subprocess.run([sys.executable, __file__, flag], env=env, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hashes", action="store_true", help="print the hashes of this interpreter's code (JSON)")
    parser.add_argument("--speed", action="store_true", help="print the CPU times of this interpreter's code (JSON)")
    parser.add_argument("--base", default=None, metavar="SRC", help="src folder of the code to compare with")
    parser.add_argument("--repeat", type=int, default=2, help="alternations of the speed measurement (default 2)")
    parser.add_argument("--no-hashes", action="store_true", help="compare the speed only")
    args = parser.parse_args()
    if args.hashes:
        print(json.dumps(hashes()))
        return
    if args.speed:
        print(json.dumps(speed()))
        return
    if args.base is None:
        parser.error("give --hashes, --speed or --base SRC")
    new_src = str(HERE_SRC)
    if not args.no_hashes:
        new_hashes, base_hashes = run_child(new_src, "--hashes"), run_child(args.base, "--hashes")
        for name in base_hashes:
            print(f"{name:20s} {new_hashes[name][:16]}  {'same' if new_hashes[name] == base_hashes[name] else 'DIFFERENT'}")
    totals = {"new": {}, "base": {}}
    for _ in range(args.repeat):
        for side, src in (("base", args.base), ("new", new_src)):
            for key, value in run_child(src, "--speed").items():
                totals[side][key] = min(totals[side].get(key, float("inf")), value)
    for key in totals["base"]:
        print(f"{key:12s} base {totals['base'][key]:9.3f}  new {totals['new'][key]:9.3f}  "
              f"ratio new/base {totals['new'][key] / totals['base'][key]:.3f}")
    if not args.no_hashes:
        assert new_hashes == base_hashes, "the results changed"
        print("all hashes identical")


if __name__ == "__main__":
    main()
