"""Benchmark: Monte Carlo flights -- the C runtime's 1000 flights, cost per run against the
Python simulator, local processes against a local Dask cluster, memory against N.

Four measurements, each printed as measured in this one run (the machine may be shared: the
load average is printed beside them):

1. the set: ``--c-runs`` (1000) dispersed ten-second elastic scenario-A flights in moderate
   turbulence (examples/montecarlo_vehicle_a.json, RK4 1e-3 s) on the in-process C runtime
   (``"runtime": "c"``: ctypes over native/runtime, turbulence included) on 2 local processes;
   the wall time against the issue's 2 minutes;
2. cost per run: ``--runs`` of the same flights serially on each runtime, and the ratio;
3. the C set again on a local Dask cluster of 2 workers (``dask.distributed.LocalCluster``):
   wall time, and whether ``runs.csv`` is byte-identical to the process pool's (it must be);
   likewise the Python runtime's ``--runs`` serial, on 2 processes and on Dask;
4. memory: the peak resident size of this process (serial C runs of 1 s, ``ru_maxrss``) after
   N and after 4 N runs -- the results stream to disk, so it must not grow with N.

Usage: ``python benchmarks/bench_montecarlo.py [--runs N] [--c-runs M] [--duration S] [--json]``
(defaults 6 and 1000 runs of 10 s; ``--c-runs 100 --duration 2`` for a quick look).
"""

from __future__ import annotations

import argparse
import json
import os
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


def load() -> str:
    return "load average " + " ".join(f"{v:.2f}" for v in os.getloadavg()) + f" on {os.cpu_count()} cores"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=6, help="serial runs per runtime (default 6)")
    parser.add_argument("--c-runs", type=int, default=1000, help="runs of the C set (default 1000)")
    parser.add_argument("--duration", type=float, default=10.0, help="flight time [s] (default 10)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    from flexvehicle.montecarlo import _base_modal, runtime_simulator

    report = {"runs": args.runs, "c_runs": args.c_runs, "duration_s": args.duration, "load_before": load()}
    work = Path(tempfile.mkdtemp(prefix="bench_montecarlo_"))
    try:
        cfg = config(args.duration)
        n, nt = cfg.model_options.modes
        _base_modal(cfg.scenario.vehicle_file, n, nt, cfg.model_options.n_elements)  # modal analysis once
        c_cfg = None
        try:
            runtime_simulator("c")
            c_cfg = config(args.duration, "c")
        except Exception as error:  # noqa: BLE001 -- report why the C runtime was not timed
            report["c_runtime"] = f"not available: {error}"
        if c_cfg is not None:
            timed(c_cfg, 2, work / "warm", workers=1)  # the export model and library, as a worker's first run
            set_s, result = timed(c_cfg, args.c_runs, work / "c_set", workers=2)
            report["c_set_2_workers_s"] = set_s
            report["c_set_diverged"] = result.summary["diverged"]
            report["c_set_under_2_minutes"] = set_s < 120.0
            report["load_after_c_set"] = load()
        serial_s, serial = timed(cfg, args.runs, work / "serial", workers=1)
        report["python_s_per_run"] = serial_s / args.runs
        report["diverged"] = serial.summary["diverged"]
        if c_cfg is not None:
            c_s, _ = timed(c_cfg, args.runs, work / "c", workers=1)
            report["c_s_per_run"] = c_s / args.runs
            report["python_over_c"] = serial_s / c_s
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
                if c_cfg is not None:
                    c_dask_s, _ = timed(c_cfg, args.c_runs, work / "c_dask2", client=client)
                    report["c_set_dask_2_workers_s"] = c_dask_s
                    report["c_set_dask_identical"] = ((work / "c_dask2" / "runs.csv").read_bytes()
                                                      == (work / "c_set" / "runs.csv").read_bytes())
        except ImportError:
            report["dask"] = "dask.distributed is not installed (pip install .[dask])"
        short = config(min(args.duration, 1.0), "c" if c_cfg is not None else "python")
        memory_runs = 50 if c_cfg is not None else args.runs
        timed(short, memory_runs, work / "memory", workers=1)
        rss_n = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        timed(short, 4 * memory_runs, work / "memory", workers=1)  # resumes: 3 N more runs
        rss_4n = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        report["memory_runs"] = memory_runs
        report["peak_rss_mb_after_n"] = rss_n / 1024
        report["peak_rss_mb_after_4n"] = rss_4n / 1024
        report["peak_rss_growth"] = rss_4n / rss_n
        report["load_after"] = load()
    finally:
        shutil.rmtree(work, ignore_errors=True)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"dispersed elastic scenario-A flights of {args.duration:g} s in moderate turbulence (RK4 1e-3 s); "
          f"{report['load_before']} before")
    if "c_set_2_workers_s" in report:
        print(f"  {args.c_runs} flights, c runtime, 2 local processes: {report['c_set_2_workers_s']:.1f} s "
              f"({'under' if report['c_set_under_2_minutes'] else 'OVER'} 2 minutes; "
              f"{report['c_set_diverged']} diverged; {report['load_after_c_set']} after)")
    else:
        print(f"  c runtime: {report['c_runtime']}")
    print(f"  python runtime, serial: {report['python_s_per_run']:.3f} s per run ({args.runs} runs, "
          f"{report['diverged']} diverged)")
    if "c_s_per_run" in report:
        print(f"  c runtime, serial:      {report['c_s_per_run']:.3f} s per run ({report['python_over_c']:.1f} x "
              "faster, the same runs)")
    print(f"  python, 2 local processes: {report['local_2_workers_s']:.1f} s, runs.csv identical: "
          f"{report['local_2_identical']}")
    if "dask_2_workers_s" in report:
        print(f"  python, local Dask, 2 workers: {report['dask_2_workers_s']:.1f} s, runs.csv identical: "
              f"{report['dask_2_identical']}")
        if "c_set_dask_2_workers_s" in report:
            print(f"  {args.c_runs} flights, c runtime, local Dask, 2 workers: {report['c_set_dask_2_workers_s']:.1f} s, "
                  f"runs.csv identical to the process pool's: {report['c_set_dask_identical']}")
    else:
        print(f"  dask: {report['dask']}")
    print(f"  peak RSS after N = {report['memory_runs']}: {report['peak_rss_mb_after_n']:.0f} MB, after 4 N: "
          f"{report['peak_rss_mb_after_4n']:.0f} MB (x {report['peak_rss_growth']:.3f}); {report['load_after']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
