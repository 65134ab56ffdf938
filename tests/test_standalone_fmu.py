"""The standalone FMUs (C runtime behind the FMI 2.0 / 3.0 entry layers, SPEC section 11) in hosts
and checkers that are not ours, and against the pythonfmu FMUs' interface.

- the interface is the Python FMU's: every name, value reference, type, causality, variability,
  unit and start value, in FMI 2.0 and (types mapped) FMI 3.0; fmpy validates both, and the
  ``fmpy validate`` command passes;
- the FMI status cases from C (native/fmi2_status_check.c) on FlexibleVehicle and
  ThrustAtmosphere in a clean environment (PATH=/usr/bin:/bin, nothing else; the program checks
  that no libpython is mapped into it);
- two vehicle instances in two threads of one C host (native/fmi2_threads.c) give the single
  instance's result bit for bit (instances share no state; timing: benchmarks/bench_standalone.py);
- fmpy compiles the source vehicle FMU (sources/, SourceFiles) and gets the same results;
- libcosim's C library (native/cosim_run.c, libcosimc of libcosimpy) runs
  VehicleA_standalone.ssp like flexcosim's Jacobi master;
- fmu-manipulation-toolbox: ``fmutool -check`` and a container of the standalone system;
- the project's C host (native/fmi2_host.c) runs scenario A with the standalone FMUs in a clean
  environment bit for bit like flexcosim, and again built with AddressSanitizer and
  UndefinedBehaviorSanitizer (the FMU binaries compiled from their own sources with them).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import textwrap
import time
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pytest

from fmu_support import ROOT, run_snippet
from native_support import HOST_SOURCE, clean_environment, file_uri, run_host
from standalone_support import STATUS_CHECK3_SOURCE, STATUS_CHECK_SOURCE, compile_program, run_status_check, source_compiler, unzip

NAMES = ("FlexibleVehicle", "ThrustAtmosphere", "Autopilot", "Wind")
FMI3_TYPES = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}


def model_description(path: Path) -> ET.Element:
    with zipfile.ZipFile(path) as archive:
        return ET.fromstring(archive.read("modelDescription.xml"))


def fmi2_variables(root: ET.Element) -> dict:
    return {v.get("name"): (v.get("valueReference"), v[0].tag, v.get("causality"), v.get("variability"),
                            v.get("initial"), v[0].get("unit"), v[0].get("start"))
            for v in root.find("ModelVariables")}


@pytest.mark.parametrize("name", NAMES)
def test_the_interface_is_the_python_fmus(fmu_provider, standalone_provider, name):
    from fmpy.validation import validate_fmu

    python = fmi2_variables(model_description(fmu_provider.path(name)))
    fmi2 = standalone_provider.path(name, "2.0")
    fmi3 = standalone_provider.path(name, "3.0")
    assert validate_fmu(str(fmi2)) == [] and validate_fmu(str(fmi3)) == []
    root2 = model_description(fmi2)
    assert fmi2_variables(root2) == python
    cosimulation = root2.find("CoSimulation")
    assert cosimulation.get("needsExecutionTool") == "false"
    assert cosimulation.get("canGetAndSetFMUstate") == cosimulation.get("canSerializeFMUstate") == "true"
    root3 = model_description(fmi3)
    fmi3_vars = {v.get("name"): v for v in root3.find("ModelVariables")}
    assert fmi3_vars.pop("time").get("causality") == "independent"
    assert set(fmi3_vars) == set(python)
    for variable, (vr, tag, causality, variability, initial, unit, start) in python.items():
        node = fmi3_vars[variable]
        assert (node.get("valueReference"), node.tag, node.get("causality"), node.get("unit")) == \
            (vr, FMI3_TYPES[tag], causality, unit), variable
        found = node.find("Start").get("value") if tag == "String" and start is not None else node.get("start")
        assert found == start, variable
    assert root3.get("instantiationToken") != root2.get("guid")
    with zipfile.ZipFile(fmi2) as archive:
        entries = archive.namelist()
    assert f"binaries/linux64/{name}.so" in entries
    assert not any(entry.endswith(".py") or ".pythonfmu" in entry for entry in entries)   # no Python inside


def test_fmpy_validate_command(standalone_provider):
    for version in ("2.0", "3.0"):
        completed = subprocess.run([sys.executable, "-m", "fmpy", "validate",
                                    str(standalone_provider.path("FlexibleVehicle", version))],
                                   capture_output=True, text=True, timeout=120)
        assert completed.returncode == 0 and "No problems found" in completed.stdout, completed.stdout


def _guid(path: Path) -> str:
    root = model_description(path)
    return root.get("guid") or root.get("instantiationToken")


def _vr(path: Path, variable: str) -> int:
    return int(next(v.get("valueReference") for v in model_description(path).find("ModelVariables")
                    if v.get("name") == variable))


@pytest.fixture(scope="module")
def status_check(tmp_path_factory):
    return compile_program(STATUS_CHECK_SOURCE, tmp_path_factory.mktemp("status") / "fmi2_status_check")


STATUS_KEYS = {
    "FlexibleVehicle": {"input": "air_density", "input_value": "1.1", "output": "altitude",
                        "fixed": "stiffness_scale", "string": "vehicle_file"},
    "ThrustAtmosphere": {"input": "altitude", "input_value": "1000", "output": "air_density",
                         "fixed": "thrust_scale", "string": "thrust_curve_file"},
    "Autopilot": {"input": "imu_q", "input_value": "0", "output": "fin_pitch", "fixed": "rate_gain"},
    "Wind": {"input": "airspeed", "input_value": "1000", "output": "wind_down", "fixed": "sigma_u"},
}


def status_keys(fmu: Path, name: str) -> list[str]:
    keys = []
    for key, value in STATUS_KEYS[name].items():
        keys.append(f"{key}={value}" if key == "input_value" else f"{key}={_vr(fmu, value)}")
    return keys + ["discard=1"]


@pytest.mark.parametrize("name", NAMES)
def test_status_cases_from_c_in_a_clean_environment(standalone_provider, status_check, tmp_path, name):
    fmu = standalone_provider.path(name)
    unzipped = unzip(fmu, tmp_path / "unzipped")
    completed = run_status_check(status_check, unzipped / "binaries" / "linux64" / f"{name}.so", _guid(fmu),
                                 unzipped / "resources", *status_keys(fmu, name))
    assert completed.returncode == 0, completed.stdout[-6000:] + completed.stderr
    assert "ALL PASSED" in completed.stdout and "PASS no libpython in the host process" in completed.stdout


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_status_cases_from_c_in_a_clean_environment(standalone_provider, tmp_path, name):
    fmu = standalone_provider.path(name, "3.0")
    program = compile_program(STATUS_CHECK3_SOURCE, tmp_path / "fmi3_status_check")
    unzipped = unzip(fmu, tmp_path / "unzipped")
    keys = {key: _vr(fmu, value) for key, value in STATUS_KEYS[name].items() if key in ("input", "output", "fixed")}
    completed = run_status_check(program, unzipped / "binaries" / "x86_64-linux" / f"{name}.so", _guid(fmu),
                                 f"{unzipped / 'resources'}/", *(f"{k}={v}" for k, v in keys.items()),
                                 f"time={_vr(fmu, 'time')}")
    assert completed.returncode == 0, completed.stdout[-6000:] + completed.stderr
    assert "ALL PASSED" in completed.stdout


def test_two_vehicles_in_two_threads_give_the_single_result(standalone_provider, tmp_path):
    fmu = standalone_provider.path("FlexibleVehicle")
    unzipped = unzip(fmu, tmp_path / "vehicle")
    program = compile_program(ROOT / "native" / "fmi2_threads.c", tmp_path / "fmi2_threads")
    completed = subprocess.run([str(program), str(unzipped / "binaries" / "linux64" / "FlexibleVehicle.so"),
                                _guid(fmu), file_uri(unzipped / "resources"), "300", "0.001", "2",
                                str(_vr(fmu, "zeta_1")), f"{_vr(fmu, 'thrust')}=90000"],
                               capture_output=True, text=True, env=clean_environment(), timeout=120)
    assert completed.returncode == 0, completed.stdout + completed.stderr
    values = {line.split()[1]: line.split()[2] for line in completed.stdout.splitlines() if line.startswith("value")}
    assert values["-1"] == values["0"] == values["1"] and float(values["-1"]) != 0.0


SIMULATE = """
    from fmpy import simulate_fmu
    names = ["altitude", "alpha", "q", "zeta_1", "mach"]
    results = {key: simulate_fmu(path, stop_time=0.05, step_size=0.001, output=names)
               for key, path in ARGS["fmus"].items()}   # one simulation per FMU, all the outputs
    emit({key: {n: result[n].tolist() for n in names} for key, result in results.items()})
"""


def test_fmpy_compiles_the_source_vehicle_fmu_and_gets_the_same_results(standalone_provider, tmp_path):
    build_platform_binary = source_compiler()
    fmu = standalone_provider.path("FlexibleVehicle")
    unzipped = unzip(fmu, tmp_path / "vehicle")
    binary = unzipped / "binaries" / "linux64" / "FlexibleVehicle.so"
    binary.unlink()
    (tmp_path / "cmake").mkdir()
    build_platform_binary(unzipped, build_dir=tmp_path / "cmake")
    assert binary.is_file()
    results = run_snippet(textwrap.dedent(SIMULATE), {"fmus": {"shipped": str(fmu), "compiled": str(unzipped)}})
    assert results["compiled"] == results["shipped"]
    assert results["shipped"]["zeta_1"][-1] != 0.0


LIBCOSIM_STOP_S = 0.5
FLEXCOSIM_JACOBI = """
    from flexcosim.ssp import read_system
    from flexcosim.runner import run_system
    with read_system(ARGS["ssp"]) as system:
        run = run_system(system, None, stop_s=ARGS["stop"], step_s=1e-3, algorithm="jacobi",
                         record=["FlexibleVehicle." + n for n in ARGS["outputs"]])
    emit({n: float(run.table[n][-1]) for n in ARGS["outputs"]})
"""


def test_libcosim_c_library_runs_the_standalone_ssp_like_flexcosim(standalone_provider, tmp_path):
    from test_cosim_libcosim import INPUT_DEPENDENT, OUTPUTS
    from test_native_libcosim import libcosimc_library
    from native_support import compile_host

    ssp = standalone_provider.ssp_path()
    library = libcosimc_library()
    program = compile_host(tmp_path / "cosim_run", ROOT / "native" / "cosim_run.c",
                           libraries=(str(library), f"-Wl,-rpath,{library.parent}"))
    completed = subprocess.run([str(program), str(ssp), str(LIBCOSIM_STOP_S), "0.001", "FlexibleVehicle", *OUTPUTS],
                               capture_output=True, text=True, env=clean_environment(), timeout=300, cwd=tmp_path)
    assert completed.returncode == 0, (completed.stdout, completed.stderr)
    native = {line.split()[1]: float(line.split()[2]) for line in completed.stdout.splitlines()
              if line.startswith("value ")}
    flexcosim = run_snippet(textwrap.dedent(FLEXCOSIM_JACOBI), {"ssp": str(ssp), "stop": LIBCOSIM_STOP_S,
                                                                "outputs": OUTPUTS})
    for name in OUTPUTS:
        if name in INPUT_DEPENDENT:   # read before/after the exchange (test_cosim_libcosim says why)
            assert abs(native[name] / flexcosim[name] - 1.0) < 1e-6, name
        else:
            assert native[name] == pytest.approx(flexcosim[name], rel=1e-10, abs=1e-15), name
    assert native["zeta_1"] != 0.0 and 999.0 < native["altitude"] < 1000.0


def _fmutool(*args: str) -> subprocess.CompletedProcess:
    tool = str(Path(sys.executable).parent / "fmutool")
    if not Path(tool).is_file():
        pytest.skip("fmu-manipulation-toolbox (fmutool) is not installed")
    return subprocess.run([tool, *args], capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_fmutool_check_passes(standalone_provider, version):
    for name in ("FlexibleVehicle",):
        completed = _fmutool("-input", str(standalone_provider.path(name, version)), "-check")
        output = completed.stdout + completed.stderr
        assert completed.returncode == 0, output
        assert "ERROR" not in output, output


CONTAINER_RUN = """
    from fmpy import simulate_fmu
    result = simulate_fmu(ARGS["container"], stop_time=0.2, step_size=0.001,
                          output=ARGS["outputs"])
    emit({n: float(result[n][-1]) for n in ARGS["outputs"]})
"""
GAUSS_SEIDEL = """
    from flexcosim.ssp import read_system
    from flexcosim.runner import run_system
    with read_system(ARGS["ssp"]) as system:
        run = run_system(system, "elastic", stop_s=0.2, step_s=1e-3, algorithm=ARGS["algorithm"],
                         record=["FlexibleVehicle.altitude", "FlexibleVehicle.zeta_1"])
    emit({"altitude": float(run.table["altitude"][-1]), "zeta_1": float(run.table["zeta_1"][-1])})
"""


def test_fmu_manipulation_toolbox_container_of_the_standalone_fmus(standalone_provider, tmp_path):
    """A container FMU (fmucontainer) of vehicle and atmosphere, wired as in the SSP, runs in fmpy
    and follows the coupled system."""
    vehicle = standalone_provider.path("FlexibleVehicle")
    atmosphere = standalone_provider.path("ThrustAtmosphere")
    folder = tmp_path / "fmus"
    folder.mkdir()
    shutil.copyfile(vehicle, folder / "FlexibleVehicle.fmu")
    shutil.copyfile(atmosphere, folder / "ThrustAtmosphere.fmu")
    links = [("ThrustAtmosphere.fmu", "thrust", "FlexibleVehicle.fmu", "thrust"),
             ("ThrustAtmosphere.fmu", "motor_on", "FlexibleVehicle.fmu", "motor_on"),
             ("ThrustAtmosphere.fmu", "air_density", "FlexibleVehicle.fmu", "air_density"),
             ("ThrustAtmosphere.fmu", "speed_of_sound", "FlexibleVehicle.fmu", "speed_of_sound"),
             ("FlexibleVehicle.fmu", "altitude", "ThrustAtmosphere.fmu", "altitude")]
    description = {"name": "VehicleA_container.fmu", "step_size": 0.001, "auto_link": False, "auto_input": False,
                   "auto_output": False,
                   "fmu": ["ThrustAtmosphere.fmu", "FlexibleVehicle.fmu"],
                   "link": [[f"{a}", b, f"{c}", d] for a, b, c, d in links],
                   "output": [["FlexibleVehicle.fmu", "altitude", "altitude"],
                              ["FlexibleVehicle.fmu", "zeta_1", "zeta_1"]]}
    (folder / "VehicleA_container.json").write_text(json.dumps(description))
    tool = str(Path(sys.executable).parent / "fmucontainer")
    if not Path(tool).is_file():
        pytest.skip("fmu-manipulation-toolbox (fmucontainer) is not installed")
    completed = subprocess.run([tool, "-container", "VehicleA_container.json", "-fmu-directory", str(folder)],
                               capture_output=True, text=True, timeout=300, cwd=folder)
    container = folder / "VehicleA_container.fmu"
    assert completed.returncode == 0 and container.is_file(), completed.stdout + completed.stderr
    result = run_snippet(textwrap.dedent(CONTAINER_RUN), {"container": str(container),
                                                          "outputs": ["altitude", "zeta_1"]})
    reference = run_snippet(textwrap.dedent(GAUSS_SEIDEL), {"ssp": str(standalone_provider.ssp_path()),
                                                            "algorithm": "jacobi"})
    # the container exchanges in parallel (as libcosim and flexcosim's Jacobi mode) on the default
    # (elastic) parameters of the FMUs: within a step's lag of the atmosphere of the SSP run
    assert result["altitude"] == pytest.approx(reference["altitude"], rel=1e-6)
    assert result["zeta_1"] == pytest.approx(reference["zeta_1"], rel=1e-2)
    assert result["zeta_1"] != 0.0


# ------------------------------------------------------------------------------------------ C host
def _host_plan(ssp: Path, unzip_root: Path, libraries: dict[str, Path] | None = None,
               stop_s: float = 10.0, run: str = "elastic"):
    """native_support.system_plan for FMUs without the pythonfmu layer (optionally other binaries)."""
    import native_support

    original = native_support.extract_fmu

    def extract(fmu, destination):
        unzip(fmu, destination)
        name = Path(fmu).stem
        if libraries and name in libraries:
            shutil.copyfile(libraries[name], destination / "binaries" / "linux64" / f"{name}.so")
        return destination

    native_support.extract_fmu = extract
    try:
        return native_support.system_plan(ssp, unzip_root, run, stop_s=stop_s, step_s=1e-3, record_every=10)
    finally:
        native_support.extract_fmu = original


FLEXCOSIM_RUN = """
    from flexcosim.ssp import read_system
    from flexcosim.runner import run_system, default_recording
    with read_system(ARGS["ssp"]) as system:
        run = run_system(system, ARGS["run"], stop_s=ARGS["stop"], step_s=1e-3, output_interval_s=0.01)
        names = [r.split(".", 1)[1] for r in default_recording(system)]
    emit({"reason": run.reason, "time": run.table["time"].tolist(),
          "columns": [run.table[n].tolist() for n in names]})
"""


@pytest.fixture(scope="module")
def flexcosim_elastic(standalone_provider):
    return run_snippet(textwrap.dedent(FLEXCOSIM_RUN), {"ssp": str(standalone_provider.ssp_path()),
                                                        "run": "elastic", "stop": 10.0}, timeout=300)


#: Scenario A under the sanitizers: the first second (the burn, bending excited), not to divergence.
ASAN_STOP_S = 1.0


def _compare_rows(host, reference):
    """The host's rows equal flexcosim's (all of them, or the first ones for a shorter run)."""
    rows = host.rows
    assert len(rows) <= len(reference["time"]) and len(rows) > 10
    for k, row in enumerate(rows):
        assert row[0] == pytest.approx(reference["time"][k], abs=1e-12)
        assert row[1:] == [column[k] for column in reference["columns"]], f"row {k}"


def test_c_host_runs_scenario_a_with_the_standalone_fmus_like_flexcosim(standalone_provider, flexcosim_elastic,
                                                                        tmp_path):
    from native_support import compile_host

    host = compile_host(tmp_path / "fmi2_host", HOST_SOURCE)
    plan, _ = _host_plan(standalone_provider.ssp_path(), tmp_path / "fmus")
    run = run_host(host, plan, tmp_path / "work", environment=clean_environment())
    assert run.returncode == 0, run.describe()
    assert run.end == "stopped" and run.rows[-1][0] == pytest.approx(4.307, abs=1e-9)   # the divergence
    assert len(run.rows) == len(flexcosim_elastic["time"])
    _compare_rows(run, flexcosim_elastic)                                                  # bit for bit


def test_scenario_a_clean_under_address_and_undefined_behavior_sanitizers(standalone_provider, flexcosim_elastic,
                                                                         tmp_path):
    from native_support import compile_host
    from standalone_support import load_build_standalone

    builder = load_build_standalone()
    started = time.perf_counter()
    flags = ("-O0", "-fsanitize=address,undefined", "-fno-omit-frame-pointer", "-fno-sanitize-recover=all")
    libraries = {}
    (tmp_path / "objects").mkdir()
    compiler = builder.Compiler(tmp_path / "objects", extra_flags=flags)   # model objects shared by both
    for name in ("FlexibleVehicle", "ThrustAtmosphere"):
        fmu = standalone_provider.path(name)
        with zipfile.ZipFile(fmu) as archive:
            sources = {Path(n).name: archive.read(n) for n in archive.namelist()
                       if n.startswith("sources/") and n.endswith((".c", ".h"))}
        libraries[name] = tmp_path / f"{name}.so"
        compiler.link(sources, libraries[name], "fmi2_entry.c")   # the FMU's own sources
    host = compile_host(tmp_path / "fmi2_host_asan", HOST_SOURCE, extra_flags=flags)
    compiled = time.perf_counter()
    plan, _ = _host_plan(standalone_provider.ssp_path(), tmp_path / "fmus", libraries, stop_s=ASAN_STOP_S)
    run = run_host(host, plan, tmp_path / "work",
                   environment=clean_environment(ASAN_OPTIONS="detect_leaks=1", UBSAN_OPTIONS="print_stacktrace=1"))
    assert run.returncode == 0, run.describe()
    assert "AddressSanitizer" not in run.stderr and "runtime error" not in run.stderr, run.stderr[-4000:]
    print(f"sanitizer build {compiled - started:.1f} s, run {time.perf_counter() - compiled:.1f} s")
    assert run.end == "reached" and run.rows[-1][0] == pytest.approx(ASAN_STOP_S)
    _compare_rows(run, flexcosim_elastic)       # the same numbers at -O0 with the sanitizers


def test_without_a_c_compiler_the_build_says_so_and_keeps_the_python_fmus(tmp_path):
    import os

    environment = dict(os.environ, CC="no-such-c-compiler")
    completed = subprocess.run([sys.executable, str(ROOT / "build.py"), "--out", str(tmp_path / "out"),
                                "--only", "ThrustAtmosphere", "--skip-validate"],
                               capture_output=True, text=True, env=environment, cwd=ROOT, timeout=600)
    assert completed.returncode == 0, completed.stdout + completed.stderr
    assert "the standalone FMUs (C runtime, no Python on the target) were not built: no C compiler" \
        in completed.stdout, completed.stdout
    assert (tmp_path / "out" / "ThrustAtmosphere.fmu").is_file()
    assert not (tmp_path / "out" / "standalone").exists()


def test_flexcosim_run_fmus_standalone_picks_the_standalone_system(standalone_provider, tmp_path):
    flexcosim = str(Path(sys.executable).parent / "flexcosim")
    (tmp_path / "VehicleA.ssp").write_bytes(b"not an SSP: --fmus standalone must not read it")
    shutil.copyfile(standalone_provider.ssp_path(), tmp_path / "VehicleA_standalone.ssp")
    completed = subprocess.run([flexcosim, "run", str(tmp_path / "VehicleA.ssp"), "--fmus", "standalone", "--elastic",
                                "--stop", "0.05", "--out", str(tmp_path / "out"), "--json"],
                               capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, completed.stderr
    assert json.loads(completed.stdout)["runs"]["elastic"]["t_end"] == pytest.approx(0.05)
    (tmp_path / "VehicleA_standalone.ssp").unlink()
    completed = subprocess.run([flexcosim, "run", str(tmp_path / "VehicleA.ssp"), "--fmus", "standalone",
                                "--out", str(tmp_path / "out2")], capture_output=True, text=True, timeout=300)
    assert completed.returncode == 2
    assert "VehicleA_standalone.ssp not found" in completed.stderr and not (tmp_path / "out2").exists()


def test_fmi3_fmus_give_the_fmi2_results_bit_for_bit(standalone_provider):
    """One model code: fmpy runs the FMI 3.0 and FMI 2.0 vehicle and atmosphere alike."""
    fmus = {f"{name} {version}": str(standalone_provider.path(name, version))
            for name in ("FlexibleVehicle",) for version in ("2.0", "3.0")}
    results = run_snippet(textwrap.dedent(SIMULATE), {"fmus": fmus})
    assert results["FlexibleVehicle 3.0"] == results["FlexibleVehicle 2.0"]
    assert results["FlexibleVehicle 2.0"]["zeta_1"][-1] != 0.0
    atmosphere = run_snippet(textwrap.dedent("""
        from fmpy import simulate_fmu
        emit({v: simulate_fmu(p, stop_time=0.01, step_size=0.001, start_values={"altitude": 5000.0},
                              output=["air_density", "thrust"])["air_density"].tolist() for v, p in ARGS.items()})
    """), {version: str(standalone_provider.path("ThrustAtmosphere", version)) for version in ("2.0", "3.0")})
    assert atmosphere["2.0"] == atmosphere["3.0"]
    from flexvehicle.atmosphere import us1976_scalar
    assert atmosphere["2.0"][-1] == pytest.approx(us1976_scalar(5000.0).density, rel=1e-15)   # US 1976 at 5 km
