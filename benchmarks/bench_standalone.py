"""The standalone FMUs (C runtime, issue 17) against the pythonfmu FMUs, ratios from one run.

- **flexcosim run, scenario A** (rigid 10 s and elastic to its divergence at 4.307 s, the
  ``flexcosim run`` command end to end: read and check the SSP, instantiate, run, write CSV and
  plots) with ``build/VehicleA_standalone.ssp`` against ``build/VehicleA.ssp``. Target: the
  standalone run at least 5x faster.
  Also the co-simulation alone (flexcosim's master, ``run_system`` of both runs, without the
  command's imports, CSV and plots, which take the same few seconds for both kinds).
- **Two instances in two threads** of one C host (native/fmi2_threads.c, the vehicle FMU, constant
  scenario-A inputs) against one instance alone. Target: wall time within 1.3x (the instances
  share nothing; a pythonfmu FMU serializes them on the interpreter lock).
- **doStep cost in a C host**: the vehicle FMU's doStep at 1 ms (3 + 3 bending modes, 1 torsion
  mode, RK4 at 2.5e-4 s inside), standalone against the pythonfmu FMU behind the native layer
  (native/fmi2_host.c ``loop``).

Wall times on a shared machine vary with its load; the ratios are measured in the same run, the
kinds interleaved. Usage: ``python build.py && python benchmarks/bench_standalone.py [--json]
[--skip-cosim] [--steps N]``.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "build"
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_fmu import LOOP_INPUTS, loop_plan  # noqa: E402  (the same constant inputs as bench_fmu)

CLEAN = {"PATH": "/usr/bin:/bin", "HOME": os.environ.get("HOME", "/tmp")}


def flexcosim_run(ssp: Path, out: Path) -> float:
    """Wall seconds of ``flexcosim run SSP`` (both runs, CSV and plots)."""
    start = time.perf_counter()
    completed = subprocess.run([str(Path(sys.executable).parent / "flexcosim"), "run", str(ssp), "--out", str(out)],
                               capture_output=True, text=True, timeout=3600)
    elapsed = time.perf_counter() - start
    if completed.returncode != 0:
        raise RuntimeError(f"flexcosim run {ssp} failed:\n{completed.stderr[-2000:]}")
    return elapsed


SIMULATION = """
import json, sys, time
from flexcosim.ssp import read_system
from flexcosim.runner import run_system
with read_system(sys.argv[1]) as system:
    start = time.perf_counter()
    for name in ("rigid", "elastic"):
        run_system(system, name, stop_s=10.0, step_s=1e-3, output_interval_s=0.01)
    print(json.dumps(time.perf_counter() - start))
"""


def simulation_time(ssp: Path) -> float:
    """Wall seconds of flexcosim's master alone (run_system, both runs; no imports, CSV or plots)."""
    completed = subprocess.run([sys.executable, "-c", SIMULATION, str(ssp)], capture_output=True, text=True,
                               timeout=3600)
    if completed.returncode != 0:
        raise RuntimeError(completed.stderr[-2000:])
    return float(completed.stdout.strip().splitlines()[-1])


def references(fmu: Path) -> tuple[str, dict]:
    with zipfile.ZipFile(fmu) as archive:
        root = ET.fromstring(archive.read("modelDescription.xml"))
    return root.get("guid"), {v.get("name"): int(v.get("valueReference")) for v in root.find("ModelVariables")}


def compile_c(source: Path, output: Path, *libraries: str) -> Path:
    import fmpy

    command = [os.environ.get("CC", "cc"), "-std=c99", "-O2", f"-I{Path(fmpy.__file__).parent / 'c-code'}",
               "-o", str(output), str(source), *libraries]
    subprocess.run(command, check=True, capture_output=True, text=True)
    return output


def threads(program: Path, unzipped: Path, guid: str, refs: dict, n_steps: int) -> dict:
    """fmi2_threads: one instance, then two in two threads (constant scenario-A inputs)."""
    settings = [f"{refs[name]}={value!r}" for name, value in LOOP_INPUTS.items()]
    completed = subprocess.run([str(program), str(unzipped / "binaries" / "linux64" / "FlexibleVehicle.so"), guid,
                                (unzipped / "resources").as_uri(), str(n_steps), "0.001", "2", str(refs["alpha"]),
                                *settings], capture_output=True, text=True, env=CLEAN, timeout=3600)
    if completed.returncode != 0:
        raise RuntimeError(completed.stdout + completed.stderr)
    found = {}
    for line in completed.stdout.splitlines():
        key, *values = line.split()
        if key != "value":
            found[key] = float(values[0])
    return found


def python_do_step_us(host: Path, fmu: Path, work: Path, n_steps: int) -> float:
    """The pythonfmu vehicle FMU's doStep in the C host (its native layer), microseconds."""
    unzipped = work / "python-vehicle"
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(unzipped)
    guid, refs = references(fmu)
    plan = work / "plan-python.txt"
    plan.write_text(loop_plan(unzipped / "binaries" / "linux64" / "FlexibleVehicle.so", (unzipped / "resources").as_uri(),
                              refs, n_steps, 1e-3, guid), encoding="utf-8")
    completed = subprocess.run([str(host), str(plan)], capture_output=True, text=True, env=CLEAN, timeout=3600)
    found = {line.split()[0]: float(line.split()[1]) for line in completed.stdout.splitlines()
             if line.startswith("loop_s")}
    if "loop_s" not in found:
        raise RuntimeError(f"the C host failed on the Python FMU:\n{completed.stdout[-2000:]}{completed.stderr[-2000:]}")
    return 1e6 * found["loop_s"] / n_steps


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--skip-cosim", action="store_true", help="skip the flexcosim runs (the slow part)")
    parser.add_argument("--steps", type=int, default=10000, help="doSteps per C-host loop (default 10000)")
    args = parser.parse_args(argv)
    standalone_ssp, python_ssp = BUILD / "VehicleA_standalone.ssp", BUILD / "VehicleA.ssp"
    vehicle = BUILD / "standalone" / "FlexibleVehicle.fmu"
    for path in (standalone_ssp, python_ssp, vehicle):
        if not path.is_file():
            print(f"bench_standalone: {path} not found: run `python build.py` first", file=sys.stderr)
            return 2
    figures: dict[str, float] = {}
    with tempfile.TemporaryDirectory(prefix="bench-standalone-") as folder:
        work = Path(folder)
        program = compile_c(ROOT / "native" / "fmi2_threads.c", work / "fmi2_threads", "-ldl", "-lpthread")
        host = compile_c(ROOT / "native" / "fmi2_host.c", work / "fmi2_host", "-ldl", "-lm")
        unzipped = work / "vehicle"
        with zipfile.ZipFile(vehicle) as archive:
            archive.extractall(unzipped)
        guid, refs = references(vehicle)
        found = threads(program, unzipped, guid, refs, args.steps)
        figures["c_do_step_us"] = found["step_us"]
        figures["one_instance_s"] = found["single_s"]
        figures["two_threads_s"] = found["parallel_s"]
        figures["two_threads_ratio"] = found["parallel_s"] / found["single_s"]
        figures["thread_cpu_ratio"] = max(found["thread_cpu_s_0"], found["thread_cpu_s_1"]) / found["single_cpu_s"]
        figures["python_do_step_us"] = python_do_step_us(host, BUILD / "FlexibleVehicle.fmu", work,
                                                         max(200, args.steps // 5))
        figures["do_step_speedup"] = figures["python_do_step_us"] / figures["c_do_step_us"]
        if not args.skip_cosim:
            figures["flexcosim_standalone_s"] = flexcosim_run(standalone_ssp, work / "out-standalone")
            figures["flexcosim_python_s"] = flexcosim_run(python_ssp, work / "out-python")
            figures["flexcosim_speedup"] = figures["flexcosim_python_s"] / figures["flexcosim_standalone_s"]
            figures["master_standalone_s"] = simulation_time(standalone_ssp)
            figures["master_python_s"] = simulation_time(python_ssp)
            figures["master_speedup"] = figures["master_python_s"] / figures["master_standalone_s"]
    if args.json:
        print(json.dumps(figures, indent=2))
        return 0
    print(f"vehicle doStep at 1 ms in a C host: standalone {figures['c_do_step_us']:.1f} us, "
          f"pythonfmu {figures['python_do_step_us']:.0f} us: {figures['do_step_speedup']:.1f}x")
    print(f"two vehicles in two threads: {figures['two_threads_s']:.3f} s against {figures['one_instance_s']:.3f} s "
          f"for one: {figures['two_threads_ratio']:.2f}x (target <= 1.3); CPU time per thread "
          f"{figures['thread_cpu_ratio']:.2f}x the single instance's (1.0: nothing serializes them)")
    if "flexcosim_speedup" in figures:
        print(f"flexcosim run scenario A (rigid + elastic, CSV and plots): standalone {figures['flexcosim_standalone_s']:.1f} s, "
              f"Python {figures['flexcosim_python_s']:.1f} s: {figures['flexcosim_speedup']:.1f}x (target >= 5)")
        print(f"  of which the co-simulation (flexcosim's master, both runs): standalone "
              f"{figures['master_standalone_s']:.1f} s, Python {figures['master_python_s']:.1f} s: "
              f"{figures['master_speedup']:.1f}x")
    print(f"(load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
