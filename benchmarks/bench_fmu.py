"""FlexibleVehicle.fmu through fmpy against the monolithic simulation (issue: FMUs).

The 10 s elastic scenario A (divergence limit lifted, so both runs cover all 10 s): the vehicle
FMU driven through fmpy's FMU2Slave at a 1 ms communication step (the environment computed in
Python at every communication point, as a master would feed it), against the monolithic
simulation at the same internal RK4 step (2.5e-4 s), measured in one run. Target: ratio <= 1.3.

The native hosts (issue: any FMI tool): the vehicle's fmi2DoStep at 1 ms with constant inputs
(scenario A's at t = 0) for ``--native-steps`` steps, the same loop three ways, measured in one
run, each repeated ``--repeat`` times (minimum kept):

- in the plain C host of ``native/fmi2_host.c`` through the native layer (the FMU as built,
  clean environment: the layer starts the build interpreter);
- in the same C host calling pythonfmu's library directly (``resources/linux64/<id>.pythonfmu``, with
  libpython in ``LD_PRELOAD`` and the build interpreter's ``bin`` first on PATH -- the only
  way pythonfmu's binary loads in a native host): the ratio of the two is the cost of the
  native layer per step (target: at most 2 %);
- in fmpy (Python host), the same loop.

The first ratio is dominated by noise (the machine's load, and the two ways of starting the
interpreter); the layer's own cost is measured exactly by the same C loop into a stub library
whose functions return at once, through the layer and directly (2e6 calls, process CPU time).

Usage: ``python build.py && python benchmarks/bench_fmu.py [--json] [--fmu build/FlexibleVehicle.fmu]``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import xml.etree.ElementTree as ET
import sys
import sysconfig
import tempfile
import time
import zipfile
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


#: Constant inputs of the native loops: scenario A at t = 0 (1000 m, motor burning).
LOOP_INPUTS = {"thrust": 90e3, "air_density": 1.1116596736996904, "speed_of_sound": 336.4345625017908}


def loop_plan(library: Path, resources: str, references: dict, n_steps: int, step_s: float,
              guid: str = "") -> str:
    """A plan for the C host: instantiate (with the FMU's GUID, which the layer checks),
    initialize, constant inputs, a timed doStep loop."""
    lines = [f"library 0 {library}", f"guid 0 {guid}", f"resources 0 {resources}", "quiet 0",
             "instantiate 0 vehicle", "setup 0 0", "enter 0", "exit 0"]
    lines += [f"setr 0 {references[name]} {value!r}" for name, value in LOOP_INPUTS.items()]
    lines += [f"setb 0 {references['motor_on']} 1", f"loop 0 {n_steps} {step_s!r}", "free 0"]
    return "\n".join(lines) + "\n"


def run_c_host(host: Path, unzip_dir: Path, references: dict, n_steps: int, step_s: float,
               direct: bool) -> tuple[float, float]:
    """Wall and process-CPU seconds of ``n_steps`` doSteps in the C host, through the layer or
    pythonfmu directly."""
    binaries = unzip_dir / "binaries" / "linux64"
    resources = (unzip_dir / "resources").as_uri()
    environment = {"PATH": "/usr/bin:/bin", "HOME": os.environ.get("HOME", "/tmp")}
    if direct:
        library = unzip_dir / "resources" / "linux64" / "FlexibleVehicle.pythonfmu"
        libpython = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")
        environment.update(LD_PRELOAD=str(libpython), PATH=f"{Path(sys.prefix) / 'bin'}:/usr/bin:/bin")
    else:
        library = binaries / "FlexibleVehicle.so"
    plan = unzip_dir.parent / ("plan-direct.txt" if direct else "plan-layer.txt")
    guid = ET.parse(unzip_dir / "modelDescription.xml").getroot().get("guid", "")
    plan.write_text(loop_plan(library, resources, references, n_steps, step_s, guid), encoding="utf-8")
    completed = subprocess.run([str(host), str(plan)], capture_output=True, text=True,
                               env=environment, timeout=3600)
    found = {line.split()[0]: float(line.split()[1]) for line in completed.stdout.splitlines()
             if line.startswith("loop_")}
    if "loop_s" not in found:  # pythonfmu's library may abort at exit (the README says why); the loop ran before
        raise RuntimeError(f"C host ({'direct' if direct else 'layer'}) failed: exit "
                           f"{completed.returncode}\n{completed.stdout[-2000:]}\n{completed.stderr[-2000:]}")
    return found["loop_s"], found["loop_cpu_s"]


def run_fmpy_loop(path: str, n_steps: int, step_s: float) -> tuple[float, float]:
    """Wall and process-CPU seconds of the C host's loop (constant inputs) in fmpy."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    description = read_model_description(path)
    unzip_dir = extract(path)
    references = {v.name: v.valueReference for v in description.modelVariables}
    fmu = FMU2Slave(guid=description.guid, unzipDirectory=unzip_dir,
                    modelIdentifier=description.coSimulation.modelIdentifier, instanceName="vehicle")
    fmu.instantiate(loggingOn=False)
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.setReal([references[n] for n in LOOP_INPUTS], list(LOOP_INPUTS.values()))
    fmu.setBoolean([references["motor_on"]], [True])
    start, start_cpu = time.perf_counter(), time.process_time()
    for n in range(n_steps):
        fmu.doStep(currentCommunicationPoint=n * step_s, communicationStepSize=(n + 1) * step_s - n * step_s)
    elapsed, elapsed_cpu = time.perf_counter() - start, time.process_time() - start_cpu
    fmu.terminate()
    fmu.freeInstance()
    shutil.rmtree(unzip_dir, ignore_errors=True)
    return elapsed, elapsed_cpu


def native_figures(path: str, n_steps: int, repeat: int) -> dict:
    """The three loops of the module docstring (minimum of ``repeat`` interleaved runs)."""
    import xml.etree.ElementTree as ET

    compiler = shutil.which(os.environ.get("CC", "cc"))
    with zipfile.ZipFile(path) as archive:
        if "resources/linux64/FlexibleVehicle.pythonfmu" not in archive.namelist():
            return {"native": "the FMU has no native layer (built without a C compiler)"}
    if compiler is None:
        return {"native": "no C compiler for the C host"}
    with tempfile.TemporaryDirectory(prefix="bench-native-") as work:
        work = Path(work)
        unzip_dir = work / "FlexibleVehicle"
        with zipfile.ZipFile(path) as archive:
            archive.extractall(unzip_dir)
        root = ET.parse(unzip_dir / "modelDescription.xml").getroot()
        references = {v.get("name"): int(v.get("valueReference")) for v in root.find("ModelVariables")}
        host = work / "fmi2_host"
        subprocess.run([compiler, "-O2", "-o", str(host), str(ROOT / "native" / "fmi2_host.c"), "-ldl", "-lm"],
                       check=True, timeout=300)
        call_cost_s = layer_call_cost(compiler, host, work, unzip_dir / "resources")
        layer, direct, fmpy_loop = [], [], []
        for _ in range(repeat):
            layer.append(run_c_host(host, unzip_dir, references, n_steps, 1e-3, direct=False))
            direct.append(run_c_host(host, unzip_dir, references, n_steps, 1e-3, direct=True))
            fmpy_loop.append(run_fmpy_loop(path, n_steps, 1e-3))
    figures = {"native_steps": n_steps, "repeat": repeat, "layer_cost_per_call_ns": 1e9 * call_cost_s}
    for label, runs in (("c_host_layer", layer), ("c_host_direct", direct), ("fmpy_loop", fmpy_loop)):
        figures[f"{label}_s"] = min(wall for wall, _ in runs)
        figures[f"{label}_cpu_s"] = min(cpu for _, cpu in runs)
        figures[f"{label}_runs"] = runs
    for kind in ("", "_cpu"):
        figures[f"layer_overhead{kind}_percent"] = 100.0 * (
            figures[f"c_host_layer{kind}_s"] / figures[f"c_host_direct{kind}_s"] - 1.0)
    # the layer's own cost against the CPU time of one vehicle step
    figures["layer_cost_percent_of_step"] = 100.0 * call_cost_s * n_steps / figures["c_host_direct_cpu_s"]
    return figures


#: A stand-in for pythonfmu's library: every FMI function returns at once (fmi2OK). Behind the
#: layer it measures the layer's own cost per call, without Python noise.
STUB_SOURCE = r"""
#define F(name) int name(void) { return 0; }
static int instance;
void *fmi2Instantiate(void) { return &instance; }
void fmi2FreeInstance(void) {}
void finalizePythonInterpreter(void) {}
F(fmi2SetDebugLogging) F(fmi2SetupExperiment) F(fmi2EnterInitializationMode)
F(fmi2ExitInitializationMode) F(fmi2Terminate) F(fmi2Reset) F(fmi2GetReal) F(fmi2GetInteger)
F(fmi2GetBoolean) F(fmi2GetString) F(fmi2SetReal) F(fmi2SetInteger) F(fmi2SetBoolean)
F(fmi2SetString) F(fmi2GetFMUstate) F(fmi2SetFMUstate) F(fmi2FreeFMUstate)
F(fmi2SerializedFMUstateSize) F(fmi2SerializeFMUstate) F(fmi2DeSerializeFMUstate)
F(fmi2GetDirectionalDerivative) F(fmi2SetRealInputDerivatives) F(fmi2GetRealOutputDerivatives)
F(fmi2DoStep) F(fmi2CancelStep) F(fmi2GetStatus) F(fmi2GetRealStatus) F(fmi2GetIntegerStatus)
F(fmi2GetBooleanStatus) F(fmi2GetStringStatus)
"""


def layer_call_cost(compiler: str, host: Path, work: Path, resources: Path, n_calls: int = 2_000_000) -> float:
    """Seconds the native layer adds to one fmi2DoStep: the C host's loop through the layer into
    a stub library, minus the same loop calling the stub directly (minimum of 5 runs each)."""
    stub_dir = work / "stub" / "binaries" / "linux64"
    stub_dir.mkdir(parents=True)
    stub_resources = work / "stub" / "resources"              # the layer's layout, with the stub
    (stub_resources / "linux64").mkdir(parents=True)          # in place of pythonfmu's library
    shutil.copy(resources / "slavemodule.txt", stub_resources / "slavemodule.txt")
    stub_library = stub_resources / "linux64" / "Stub.pythonfmu"
    source = work / "stub.c"
    source.write_text(STUB_SOURCE, encoding="utf-8")
    subprocess.run([compiler, "-O2", "-shared", "-fPIC", "-o", str(stub_library), str(source)],
                   check=True, timeout=300)
    subprocess.run([compiler, "-std=gnu99", "-O2", "-shared", "-fPIC", "-fvisibility=hidden",
                    "-Wno-format-truncation", f'-DSHIM_BUILD_PYTHON="{Path(sys.prefix) / "bin" / "python3"}"',
                    "-o", str(stub_dir / "Stub.so"), str(ROOT / "native" / "fmi2_python_shim.c"),
                    "-ldl", "-lpthread"], check=True, timeout=300)
    environment = {"PATH": "/usr/bin:/bin", "HOME": os.environ.get("HOME", "/tmp")}
    times = {}
    for label, library in (("layer", stub_dir / "Stub.so"), ("direct", stub_library)):
        plan = work / f"stub-{label}.txt"
        plan.write_text(f"library 0 {library}\nresources 0 {stub_resources.as_uri()}\nquiet 0\n"
                        f"instantiate 0 stub\nloop 0 {n_calls} 0.001\n", encoding="utf-8")
        runs = []
        for _ in range(5):
            completed = subprocess.run([str(host), str(plan)], capture_output=True, text=True,
                                       env=environment, timeout=600)
            runs += [float(line.split()[1]) for line in completed.stdout.splitlines()
                     if line.startswith("loop_cpu_s ")]
        if not runs:
            raise RuntimeError(f"stub loop ({label}) failed: {completed.stdout[-1000:]} {completed.stderr[-1000:]}")
        times[label] = min(runs) / n_calls
    return times["layer"] - times["direct"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--fmu", default=str(ROOT / "build" / "FlexibleVehicle.fmu"))
    parser.add_argument("--stop", type=float, default=10.0, help="simulated time [s]")
    parser.add_argument("--native-steps", type=int, default=2000,
                        help="doSteps of the native-host loops (default 2000: 2 s)")
    parser.add_argument("--repeat", type=int, default=3, help="runs of each native-host loop")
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
    native = native_figures(args.fmu, args.native_steps, args.repeat)
    monolithic_step_s = monolithic_s / round(args.stop / 1e-3)

    figures = {
        "simulated_s": args.stop,
        "monolithic_s": monolithic_s,
        "fmu_fmpy_1ms_s": fmu_s,
        "ratio_fmu_to_monolithic": fmu_s / monolithic_s,
        "final_mach_monolithic": float(monolithic.table["mach"][-1]),
        "final_mach_fmu": fmu_mach,
        "monolithic_per_1ms_us": 1e6 * monolithic_step_s,
        **native,
    }
    if args.json:
        print(json.dumps(figures, indent=2))
        return
    print(f"elastic scenario A, {args.stop:g} s, RK4 2.5e-4 s")
    print(f"  monolithic (environment at every RK4 stage)   {monolithic_s:8.2f} s")
    print(f"  FMU through fmpy, 1 ms communication step     {fmu_s:8.2f} s")
    print(f"  ratio FMU / monolithic                        {fmu_s / monolithic_s:8.2f}   (target <= 1.3)")
    print(f"  final Mach: monolithic {figures['final_mach_monolithic']:.6f}, FMU {fmu_mach:.6f}")
    if "c_host_layer_s" not in native:
        print(f"  native hosts: skipped ({native['native']})")
        return
    n = native["native_steps"]
    print(f"vehicle fmi2DoStep at 1 ms, constant inputs, {n} steps, min of {native['repeat']} runs "
          "[us per step: wall, process CPU]")
    for label, key in (("C host through the native layer", "c_host_layer"),
                       ("C host, pythonfmu's library (LD_PRELOAD)", "c_host_direct"),
                       ("fmpy (Python host)", "fmpy_loop")):
        print(f"  {label:<45}{1e6 * native[key + '_s'] / n:8.0f} {1e6 * native[key + '_cpu_s'] / n:8.0f}")
    print(f"  {'monolithic simulation, per 1 ms (wall)':<45}{figures['monolithic_per_1ms_us']:8.0f}")
    print(f"  layer vs pythonfmu's library, per step (CPU) {native['layer_overhead_cpu_percent']:+8.2f} %"
          "   (noise: different interpreter start)")
    print(f"  layer vs pythonfmu's library, per step (wall){native['layer_overhead_percent']:+8.2f} %")
    print(f"  the layer's own cost per call (stub library) {native['layer_cost_per_call_ns']:8.1f} ns"
          f" = {native['layer_cost_percent_of_step']:.4f} % of a step   (target <= 2 %)")


if __name__ == "__main__":
    main()
