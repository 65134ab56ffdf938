"""Benchmark: vehicle A's divergence boundary at 20 Mach numbers, serial against parallel.

Each case runs the coupled quasi-static analysis and the eigenvalue analysis (speed held, sea
level speed of sound, 3 bending modes per plane and 1 torsion mode) at one Mach number from 1.5
to 4.5; the sweep runs once serially in this process and once on local processes
(:func:`flexvehicle.stability.sweep`, default one per core). The per-process model caches are
cleared before each timing, so both include building the model; each is repeated (default 3)
and the fastest run is reported, since the machine may be shared. Target: under 10 s serially.
Prints a table, or one JSON object with ``--json``.

Usage: ``python benchmarks/bench_stability.py [--json] [--points N] [--workers N] [--repeat N]``
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from flexvehicle.stability import StabilityCase, sweep
from flexvehicle.stability import sweeps as sweep_module

TARGET_SERIAL_S = 10.0


def timed_sweep(machs, workers):
    sweep_module.case_model.cache_clear()
    sweep_module._vehicle_and_aero.cache_clear()
    start = time.perf_counter()
    result = sweep(StabilityCase(methods=("quasi_static", "eigen")), {"mach": machs}, workers=workers, progress=False)
    return time.perf_counter() - start, result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--points", type=int, default=20, help="Mach numbers (default 20)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="local processes (default: cores)")
    parser.add_argument("--repeat", type=int, default=3, help="timed repetitions, fastest reported (default 3)")
    args = parser.parse_args()

    machs = np.linspace(1.5, 4.5, args.points).tolist()
    timed_sweep([3.3], 1)  # warm-up: imports (scipy, matplotlib-free), first model
    serial_runs = [timed_sweep(machs, 1) for _ in range(max(1, args.repeat))]
    parallel_runs = [timed_sweep(machs, args.workers) for _ in range(max(1, args.repeat))]
    serial_s, serial = min(serial_runs, key=lambda run: run[0])
    parallel_s, parallel = min(parallel_runs, key=lambda run: run[0])
    elapsed = serial.column("elapsed")
    quasi = serial.column("q_div_quasi_static")
    eigen = serial.column("q_div_eigen")
    same = all(np.array_equal(serial.column(name), parallel.column(name))
               for name in ("q_div_quasi_static", "q_div_eigen"))
    at_33 = sweep(StabilityCase(methods=("quasi_static", "eigen")), {"mach": [3.3]}, workers=1, progress=False)
    result = {
        "cases": args.points,
        "workers": args.workers,
        "cores": os.cpu_count(),
        "repeat": args.repeat,
        f"serial_{args.points}_mach_median_s": float(np.median([run[0] for run in serial_runs])),
        f"parallel_{args.points}_mach_median_s": float(np.median([run[0] for run in parallel_runs])),
        f"serial_{args.points}_mach_s": serial_s,
        f"parallel_{args.points}_mach_s": parallel_s,
        "speedup": serial_s / parallel_s,
        "per_case_median_ms": 1e3 * float(np.median(elapsed)),
        "target_serial_s": TARGET_SERIAL_S,
        "ratio_to_target": serial_s / TARGET_SERIAL_S,
        "parallel_equals_serial": bool(same),
        "q_div_quasi_static_mach_3_3_pa": float(at_33.column("q_div_quasi_static")[0]),
        "q_div_eigen_mach_3_3_pa": float(at_33.column("q_div_eigen")[0]),
        "mach": machs,
        "q_div_quasi_static_pa": quasi.tolist(),
        "q_div_eigen_pa": eigen.tolist(),
    }
    if args.json:
        print(json.dumps(result))
        return 0
    print(f"vehicle A divergence boundary, {args.points} Mach numbers 1.5..4.5, quasi-static + eigenvalue methods, "
          f"best of {args.repeat}")
    print(f"  {'run':34s} {'time [s]':>9s}")
    print(f"  {'serial (this process), fastest':34s} {serial_s:9.2f}")
    print(f"  {f'parallel ({args.workers} processes), fastest':34s} {parallel_s:9.2f}   (speed-up {result['speedup']:.2f})")
    print(f"  {'median per case':34s} {result['per_case_median_ms'] / 1e3:9.3f}")
    print(f"  {'target (serial)':34s} {TARGET_SERIAL_S:9.2f}   (ratio {result['ratio_to_target']:.3f})")
    print(f"  parallel numbers identical to serial: {same}")
    print(f"  {'Mach':>6s} {'q_div quasi-static [Pa]':>24s} {'q_div eigen [Pa]':>18s}")
    for mach, q_qs, q_eig in zip(machs, quasi, eigen):
        print(f"  {mach:6.3f} {q_qs:24.4e} {q_eig:18.4e}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
