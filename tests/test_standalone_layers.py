"""The FMI 2.0 and FMI 3.0 entry layers (native/fmi2, native/fmi3, native/fmi_common) on the tests'
own C model (tests/native/fv_test_model.c: y' = (gain u - y) / tau, RK4 sub-steps), built into
FMUs by build_standalone.py exactly as the flexvehicle models are:

- fmpy validates both FMUs and simulates them: y follows the analytic 2 (1 - exp(-t / 0.05)), and
  FMI 2.0 and 3.0 give the same numbers bit for bit (one model code);
- fmpy compiles the FMI 3.0 source FMU (sources/buildDescription.xml) and gets the same results
  (the FMI 2.0 SourceFiles: tests/test_standalone_fmu.py, on the vehicle);
- the status and state-machine cases from C (native/fmi2_status_check.c) in a clean environment,
  and again with AddressSanitizer and UndefinedBehaviorSanitizer;
- FMI 3.0: the instantiation token, the state machine, FMU state and the independent variable
  through fmpy's FMU3Slave.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile

import pytest

from standalone_support import (
    STATUS_CHECK3_SOURCE,
    source_compiler,
    GAIN, STATUS_CHECK_SOURCE, TEST_MODEL_SOURCE, build_test_model_fmus, compile_layer_library, compile_program,
    run_status_check, lag_y, unzip,
)
from fmu_support import ROOT

STATUS_KEYS = ("input=3", "output=4", "fixed=1", "string=7", "resource_vr=9", "discard=1")


@pytest.fixture(scope="module")
def fmus(tmp_path_factory):
    return build_test_model_fmus(tmp_path_factory.mktemp("standalone-test-model"))


@pytest.fixture(scope="module")
def status_check(tmp_path_factory):
    return compile_program(STATUS_CHECK_SOURCE, tmp_path_factory.mktemp("status-check") / "fmi2_status_check")


def simulate(path, **kwargs):
    from fmpy import simulate_fmu
    return simulate_fmu(str(path), stop_time=0.1, step_size=0.001, output=["y", "steps"], **kwargs)


def test_both_fmus_validate_and_declare_what_they_are(fmus):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    for version, path in fmus.items():
        assert validate_fmu(str(path)) == [], version
        md = read_model_description(str(path))
        assert md.fmiVersion == version
        assert md.coSimulation.needsExecutionTool is False
        assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
        names = {v.name: v for v in md.modelVariables}
        assert names["gain"].valueReference == 1 and names["y"].causality == "output"
        assert names["u"].unit == "1" and names["tau"].unit == "s"
    with zipfile.ZipFile(fmus["2.0"]) as archive:
        entries = set(archive.namelist())
        root = ET.fromstring(archive.read("modelDescription.xml"))
    assert "binaries/linux64/FvTestModel.so" in entries and "resources/readme.txt" in entries
    listed = {f.get("name") for f in root.iter("File")}
    assert {"fmi2_entry.c", "fv_entry.c", "fv_log.c", "fv_test_model.c"} <= listed
    assert all(f"sources/{name}" in entries for name in listed) and "sources/fv_fmu_config.h" in entries
    categories = [c.get("name") for c in root.iter("Category")]
    assert categories == ["logEvents", "logStatusWarning", "logStatusDiscard", "logStatusError",
                          "logStatusFatal", "logAll"]
    with zipfile.ZipFile(fmus["3.0"]) as archive:
        entries = set(archive.namelist())
        root = ET.fromstring(archive.read("modelDescription.xml"))
    assert "binaries/x86_64-linux/FvTestModel.so" in entries and "sources/buildDescription.xml" in entries
    time = [v for v in root.find("ModelVariables") if v.get("causality") == "independent"]
    assert [(v.tag, v.get("name"), v.get("valueReference")) for v in time] == [("Float64", "time", "11")]
    assert root.find("ModelStructure/Output").get("valueReference") == "4"


def test_fmpy_simulates_both_versions_to_the_analytic_lag_bit_for_bit_alike(fmus):
    results = {version: simulate(path) for version, path in fmus.items()}
    two, three = results["2.0"], results["3.0"]
    assert list(two["y"]) == list(three["y"])          # one model code, bit for bit
    assert list(two["time"]) == pytest.approx(list(three["time"]), abs=1e-12)
    assert two["y"][-1] == pytest.approx(lag_y(0.1), rel=1e-9)
    assert two["steps"][-1] == 100
    changed = simulate(fmus["3.0"], start_values={"gain": 3.0})
    assert changed["y"][-1] == pytest.approx(lag_y(0.1) * 3.0 / GAIN, rel=1e-9)


def test_fmpy_compiles_the_source_fmus_and_gets_the_same_results(fmus, tmp_path):
    build_platform_binary = source_compiler()
    for version, path in [("3.0", fmus["3.0"])]:   # FMI 2.0 SourceFiles: the vehicle's test
        unzipped = unzip(path, tmp_path / f"fmi{version[0]}")
        platform = "linux64" if version == "2.0" else "x86_64-linux"
        binary = unzipped / "binaries" / platform / "FvTestModel.so"
        shipped = binary.read_bytes()
        binary.unlink()
        build_dir = tmp_path / f"cmake{version[0]}"
        build_dir.mkdir()
        build_platform_binary(unzipped, build_dir=build_dir)
        assert binary.is_file() and binary.read_bytes() != shipped    # fmpy's own build
        assert list(simulate(unzipped)["y"]) == list(simulate(path)["y"]), version


def test_status_cases_from_c_in_a_clean_environment(fmus, status_check, tmp_path):
    unzipped = unzip(fmus["2.0"], tmp_path / "fmu dir ü")   # a space and a non-ASCII byte in the path
    from fmpy import read_model_description
    guid = read_model_description(str(fmus["2.0"])).guid
    library = unzipped / "binaries" / "linux64" / "FvTestModel.so"
    completed = run_status_check(status_check, library, guid, unzipped / "resources", *STATUS_KEYS)
    assert completed.returncode == 0, completed.stdout[-6000:] + completed.stderr
    assert "ALL PASSED" in completed.stdout
    assert "PASS no libpython in the host process" in completed.stdout
    passed = [line for line in completed.stdout.splitlines() if line.startswith("PASS")]
    assert len(passed) >= 80


def test_status_cases_clean_under_address_and_undefined_behavior_sanitizers(tmp_path, status_check):
    flags = ("-O1", "-g", "-fsanitize=address,undefined", "-fno-omit-frame-pointer", "-fno-sanitize-recover=all")
    library = compile_layer_library("2.0", tmp_path / "FvTestModel.so",
                                    [ROOT / "native" / "runtime" / "fv_log.c", TEST_MODEL_SOURCE],
                                    "fv_test_model_class", "{asan-token}", *flags)
    program = compile_program(STATUS_CHECK_SOURCE, tmp_path / "fmi2_status_check_asan", *flags)
    resources = tmp_path / "resources"
    resources.mkdir()
    completed = run_status_check(program, library, "{asan-token}", resources, *STATUS_KEYS,
                                 environment={"PATH": "/usr/bin:/bin", "ASAN_OPTIONS": "detect_leaks=1",
                                              "UBSAN_OPTIONS": "print_stacktrace=1"})
    assert completed.returncode == 0, completed.stdout[-4000:] + completed.stderr[-6000:]
    assert "ERROR: AddressSanitizer" not in completed.stderr and "runtime error" not in completed.stderr
    assert "ALL PASSED" in completed.stdout


FMI3_CASES = """
import math
from fmpy import read_model_description, extract
from fmpy.fmi3 import FMU3Slave
from fmpy.fmi1 import FMICallException
path = ARGS["fmu"]
md = read_model_description(path)
unzipped = extract(path)
messages = []
def make(token=None):
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier="FvTestModel", instanceName="i")
    return fmu
result = {}
fmu = FMU3Slave(guid="{wrong}", unzipDirectory=unzipped, modelIdentifier="FvTestModel", instanceName="i")
try:
    fmu.instantiate(loggingOn=True, logMessage=lambda *a: messages.append(a))
    result["wrong_token"] = "instantiated"
except Exception as error:
    result["wrong_token"] = type(error).__name__
def status(call, *args):
    try:
        call(*args)
        return "OK"
    except FMICallException as error:
        return error.status
fmu = make()
fmu.instantiate(loggingOn=True)
result["step_before_init"] = status(fmu.doStep, 0.0, 0.001)
result["exit_without_enter"] = status(fmu.exitInitializationMode)
result["enter"] = status(fmu.enterInitializationMode, None, 0.0, None)
result["enter_twice"] = status(fmu.enterInitializationMode, None, 0.0, None)
result["set_output"] = status(fmu.setFloat64, [4], [1.0])
result["float32"] = status(fmu.getFloat32, [4])
result["exit"] = status(fmu.exitInitializationMode)
result["set_fixed_after_init"] = status(fmu.setFloat64, [1], [1.0])
result["step_skip"] = status(fmu.doStep, 0.001, 0.001)
state = fmu.getFMUState()
fmu.doStep(0.0, 0.001)
result["time_after_step"] = fmu.getFloat64([11])[0]
y1 = fmu.getFloat64([4])[0]
fmu.doStep(0.001, 0.001)
fmu.setFMUState(state)
result["time_after_restore"] = fmu.getFloat64([11])[0]
fmu.doStep(0.0, 0.001)
result["rollback_bit_exact"] = fmu.getFloat64([4])[0] == y1
blob = fmu.serializeFMUState(state)
again = fmu.deserializeFMUState(blob)
fmu.setFMUState(again)
fmu.doStep(0.0, 0.001)
result["serialized_bit_exact"] = fmu.getFloat64([4])[0] == y1
result["set_time"] = status(fmu.setFloat64, [11], [5.0])
fmu.setFloat64([3], [math.nan])
result["nan_input"] = status(fmu.doStep, 0.001, 0.001)
fmu.freeFMUState(state)
fmu.freeFMUState(again)
result["terminate"] = status(fmu.terminate)
result["step_after_terminate"] = status(fmu.doStep, 0.001, 0.001)
fmu.freeInstance()
emit(result)
"""


def test_fmi3_state_machine_token_and_fmu_state_through_fmpy(fmus):
    from fmu_support import run_snippet

    result = run_snippet(FMI3_CASES, {"fmu": str(fmus["3.0"])}, timeout=120)
    errors = {key: value for key, value in result.items() if value == 3}   # fmi3Error
    assert result["wrong_token"] != "instantiated"
    assert set(errors) == {"step_before_init", "exit_without_enter", "enter_twice", "set_output", "float32",
                           "set_fixed_after_init", "step_skip", "set_time", "step_after_terminate"}, result
    assert result["enter"] == result["exit"] == result["terminate"] == "OK"
    assert result["nan_input"] == 2                                       # fmi3Discard
    assert result["time_after_step"] == 0.001 and result["time_after_restore"] == 0.0
    assert result["rollback_bit_exact"] is True and result["serialized_bit_exact"] is True


def test_fmi3_status_cases_from_c_under_the_sanitizers(tmp_path):
    flags = ("-O0", "-fsanitize=address,undefined", "-fno-omit-frame-pointer", "-fno-sanitize-recover=all")
    library = compile_layer_library("3.0", tmp_path / "FvTestModel.so",
                                    [ROOT / "native" / "runtime" / "fv_log.c", TEST_MODEL_SOURCE],
                                    "fv_test_model_class", "{asan-token}", *flags, "-DFV_TIME_VR=11u")
    program = compile_program(STATUS_CHECK3_SOURCE, tmp_path / "fmi3_status_check_asan", *flags)
    resources = tmp_path / "resources"
    resources.mkdir()
    completed = run_status_check(program, library, "{asan-token}", f"{resources}/", "input=3", "output=4", "fixed=1",
                                 "time=11", environment={"PATH": "/usr/bin:/bin", "ASAN_OPTIONS": "detect_leaks=1"})
    assert completed.returncode == 0, completed.stdout[-4000:] + completed.stderr[-6000:]
    assert "ALL PASSED" in completed.stdout and "runtime error" not in completed.stderr
