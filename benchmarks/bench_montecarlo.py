"""Benchmark: Monte Carlo flights -- cost per run, local processes against a local Dask cluster,
memory against N.

Three measurements, each printed as measured in this one run (the machine may be shared):

1. cost per run: ``--runs`` dispersed ten-second elastic scenario-A flights in moderate
   turbulence (examples/montecarlo_vehicle_a.json, RK4 1e-3 s) serially on each runtime that
   exists (``python``; ``c`` once ``flexvehicle.runtime.simulate`` lands), and the ratio;
2. the same set on 2 local processes and on a local Dask cluster of 2 workers
   (``dask.distributed.LocalCluster``): wall time, and whether ``runs.csv`` is byte-identical
   to the serial one (it must be);
3. memory: the peak resident size of this process (serial runs, ``ru_maxrss``) after N and
   after 4 N runs -- the results stream to disk, so it must not grow with N.

Usage: ``python benchmarks/bench_montecarlo.py [--runs N] [--duration S] [--json]``
(defaults 6 runs of 10 s; ``--duration 2`` for a quick look).
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def config(duration_s: float, runtime: str = "python"):
    from flexvehicle.montecarlo import load_config

    base = load_config(ROOT / "examples" / "montecarlo_vehicle_a.json")
    return replace(base, stop_s=float(duration_s), runtime=runtime,
                   scenario=replace(base.scenario, duration_s=float(duration_s)))


def timed(cfg, runs, out, **kwargs):
    from flexvehicle.montecarlo import run_montecarlo

    start = time.perf_counter()
    result = run_montecarlo(cfg, runs, out, seed=7, progress=False, plots=False, **kwargs)
    return time.perf_counter() - start, result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=6, help="runs per measurement (default 6)")
    parser.add_argument("--duration", type=float, default=10.0, help="flight time [s] (default 10)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    from flexvehicle.montecarlo import _base_modal, runtime_simulator

    report = {"runs": args.runs, "duration_s": args.duration}
    work = Path(tempfile.mkdtemp(prefix="bench_montecarlo_"))
    try:
        cfg = config(args.duration)
        n, nt = cfg.model_options.modes
        _base_modal(cfg.scenario.vehicle_file, n, nt, cfg.model_options.n_elements)  # modal analysis once
        serial_s, serial = timed(cfg, args.runs, work / "serial", workers=1)
        report["python_s_per_run"] = serial_s / args.runs
        report["diverged"] = serial.summary["diverged"]
        try:
            runtime_simulator("c")
            c_s, _ = timed(config(args.duration, "c"), args.runs, work / "c", workers=1)
            report["c_s_per_run"] = c_s / args.runs
            report["python_over_c"] = serial_s / c_s
        except Exception as error:  # noqa: BLE001 -- report why the C runtime was not timed
            report["c_runtime"] = f"not available: {error}"
        reference = (work / "serial" / "runs.csv").read_bytes()
        local_s, _ = timed(cfg, args.runs, work / "local2", workers=2)
        report["local_2_workers_s"] = local_s
        report["local_2_identical"] = (work / "local2" / "runs.csv").read_bytes() == reference
        try:
            from dask.distributed import Client, LocalCluster

            with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
                    Client(cluster) as client:
                dask_s, _ = timed(cfg, args.runs, work / "dask2", client=client)
            report["dask_2_workers_s"] = dask_s
            report["dask_2_identical"] = (work / "dask2" / "runs.csv").read_bytes() == reference
        except ImportError:
            report["dask"] = "dask.distributed is not installed (pip install .[dask])"
        short = config(min(args.duration, 1.0))
        timed(short, args.runs, work / "memory", workers=1)
        rss_n = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        timed(short, 4 * args.runs, work / "memory", workers=1)  # resumes: 3 N more runs
        rss_4n = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        report["peak_rss_mb_after_n"] = rss_n / 1024
        report["peak_rss_mb_after_4n"] = rss_4n / 1024
        report["peak_rss_growth"] = rss_4n / rss_n
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"{args.runs} dispersed elastic scenario-A flights of {args.duration:g} s in moderate turbulence "
          f"(RK4 1e-3 s; {report['diverged']} diverged)")
    print(f"  python runtime, serial: {report['python_s_per_run']:.2f} s per run")
    if "c_s_per_run" in report:
        print(f"  c runtime, serial:      {report['c_s_per_run']:.2f} s per run ({report['python_over_c']:.1f} x faster)")
    else:
        print(f"  c runtime: {report['c_runtime']}")
    print(f"  2 local processes: {report['local_2_workers_s']:.1f} s, runs.csv identical: {report['local_2_identical']}")
    if "dask_2_workers_s" in report:
        print(f"  local Dask, 2 workers: {report['dask_2_workers_s']:.1f} s, runs.csv identical: "
              f"{report['dask_2_identical']}")
    else:
        print(f"  dask: {report['dask']}")
    print(f"  peak RSS after N = {args.runs}: {report['peak_rss_mb_after_n']:.0f} MB, after 4 N: "
          f"{report['peak_rss_mb_after_4n']:.0f} MB (x {report['peak_rss_growth']:.3f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
