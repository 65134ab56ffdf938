"""FMI status semantics of the Python FMUs' native layer (issue 22 section 4), from a plain C host.

native/fmi2_host.c drives the layer (native/fmi2_python_shim.c) as a native FMI tool does, in a
clean environment (tests/native_support.py): FMU states (no leak, NULL after free, a freed or
NULL state is fmi2Error), the FMI 2.0 state machine, the GUID, doStep times, file URIs in any
case, a renamed binary, strings that are not UTF-8, zero airspeed, and an interpreter isolated
from the host's working folder, PYTHONPATH and locale.
"""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

import pytest

from fmu_support import FMI_DISCARD, FMI_ERROR, FMI_FATAL, FMI_OK, run_snippet
from native_support import (clean_environment, compile_host, extract_fmu, file_uri, library_of,
                            load_lines, run_host)
from test_native_host import references, vehicle_lines


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("native-status")


@pytest.fixture(scope="module")
def host(work) -> Path:
    return compile_host(work / "fmi2_host")


@pytest.fixture(scope="module")
def vehicle(fmu_provider, work) -> Path:
    return extract_fmu(fmu_provider.path("FlexibleVehicle"), work / "FlexibleVehicle")


@pytest.fixture(scope="module")
def atmosphere(fmu_provider, work) -> Path:
    return extract_fmu(fmu_provider.path("ThrustAtmosphere"), work / "ThrustAtmosphere")


def statuses(run, call: str, slot: int = 0) -> list[int]:
    return [status for name, s, status in run.calls if name == call and s == slot]


def messages(run, status: int = FMI_ERROR) -> list[str]:
    return [m for _, s, _, m in run.logs if s == status]


# ----------------------------------------------------------------------------- 4.3 FMU states
def test_fmu_states_do_not_leak_are_null_after_free_and_bad_ones_are_errors(host, vehicle, work):
    n = 3000
    plan = vehicle_lines(0, vehicle, "states") + ["step 0 0 0.001", "getstate 0 0", "rss 0"]
    plan += ["getstate 0 0"] * n + ["rss 0"]             # an existing state updated n times
    plan += ["freestate 0 0", "freestate 0 0",           # NULL afterwards; a second free is a no-op
             "getstate 0 1", "copystate 0 1 2", "freestate 0 1",
             "setstate 0 2",                              # a freed state (the host kept a copy)
             "setstate 0 5",                              # NULL
             "statesize 0 5",                             # NULL
             "step 0 0.001 0.001",                        # the instance goes on
             "free 0"]
    run = run_host(host, plan, work / "states")
    assert run.returncode == 0, run.describe()
    rss_before, rss_after = [int(line.split()[1]) for line in run.stdout.splitlines() if line.startswith("rss_kb ")]
    assert rss_after - rss_before < 2000, (rss_before, rss_after)    # kB; it grew ~2 kB per call
    assert set(statuses(run, "getstate")) == {FMI_OK}
    assert statuses(run, "freestate") == [FMI_OK, FMI_OK, FMI_OK]
    free_values = run.values[n + 1:n + 3]                 # after the n + 1 getstate values
    assert free_values == [0.0, 0.0]                      # *state is NULL after fmi2FreeFMUstate
    assert statuses(run, "setstate") == [FMI_ERROR, FMI_ERROR]
    assert statuses(run, "statesize") == [FMI_ERROR]
    assert statuses(run, "step")[-1] == FMI_OK
    assert FMI_FATAL not in [s for _, _, s in run.calls]
    errors = messages(run)
    assert any("not a state of this instance" in m for m in errors)
    assert any("FMUstate is NULL" in m for m in errors)


# ----------------------------------------------------------------------------- 4.4 / 4.10 wrong calls
def test_calls_in_the_wrong_state_are_fmi2error(host, vehicle, work):
    vr = references(vehicle)
    air = [f"setr 0 {vr['air_density']} 1.1", f"setr 0 {vr['speed_of_sound']} 336.4"]
    plan = load_lines(0, library_of(vehicle, "FlexibleVehicle"), file_uri(vehicle / "resources"), "order")
    plan += ["step 0 0 0.001",                 # before initialization: fmi2Error, not fmi2Discard
             "exit 0",                         # exit without enter
             "setup 0 0", "enter 0", "enter 0",  # enter twice
             "exit 0", *air,
             "setup 0 0",                      # setup after initialization
             "step 0 0 0.001",                 # fine
             "step 0 0.005 0.001",             # skips ahead
             "step 0 0 0.001",                 # goes back
             "getstate 0 0", "step 0 0.001 0.001", "setstate 0 0",
             "step 0 0.001 0.001",             # the same step again after restoring the state
             "terminate 0", "step 0 0.002 0.001",  # after terminate
             "free 0"]
    run = run_host(host, plan, work / "order")
    assert run.returncode == 0, run.describe()
    assert statuses(run, "step") == [FMI_ERROR, FMI_OK, FMI_ERROR, FMI_ERROR, FMI_OK, FMI_OK, FMI_ERROR]
    assert statuses(run, "exit") == [FMI_ERROR, FMI_OK]
    assert statuses(run, "enter") == [FMI_OK, FMI_ERROR]
    assert statuses(run, "setup") == [FMI_OK, FMI_ERROR]
    errors = messages(run)
    for text in ("fmi2DoStep refused: the instance is instantiated", "fmi2ExitInitializationMode refused",
                 "fmi2EnterInitializationMode refused: the instance is in initialization mode",
                 "fmi2SetupExperiment refused: the instance is initialized", "skips ahead",
                 "goes back without fmi2SetFMUstate", "fmi2DoStep refused: the instance is terminated"):
        assert any(text in m for m in errors), (text, errors)


def test_a_wrong_guid_or_another_fmus_resources_are_refused(host, vehicle, atmosphere, work):
    vehicle_guid = next(line.split(" ", 2)[2] for line in
                        load_lines(0, library_of(vehicle, "FlexibleVehicle"), "x", "x") if line.startswith("guid"))
    plan = load_lines(0, library_of(vehicle, "FlexibleVehicle"), file_uri(vehicle / "resources"), "wrong",
                      guid="{00000000-0000-0000-0000-000000000000}")
    plan += load_lines(1, library_of(vehicle, "FlexibleVehicle"), file_uri(atmosphere / "resources"), "other",
                       guid=vehicle_guid)
    run = run_host(host, plan, work / "guid")
    assert run.returncode == 0, run.describe()
    assert run.instantiated == {0: False, 1: False}
    errors = messages(run)
    assert len(errors) == 2 and all("is not the GUID" in m for m in errors), errors


# ----------------------------------------------------------------------------- 4.5 URIs, names, outputs
def test_uris_in_any_case_a_renamed_binary_and_setting_an_output(host, vehicle, work):
    vr = references(vehicle)
    resources = (vehicle / "resources").resolve()
    renamed = work / "renamed" / "copy_of_the_layer.so"
    renamed.parent.mkdir(exist_ok=True)
    shutil.copyfile(library_of(vehicle, "FlexibleVehicle"), renamed)
    guid_line = load_lines(0, library_of(vehicle, "FlexibleVehicle"), "x", "x")[1]
    plan = [f"library 0 {renamed}", guid_line.replace("guid 0", "guid 0"), f"resources 0 FILE://{resources}",
            "instantiate 0 upper",
            f"library 1 {library_of(vehicle, 'FlexibleVehicle')}", guid_line.replace("guid 0", "guid 1"),
            f"resources 1 file://LOCALHOST{resources}", "instantiate 1 localhost",
            "setup 1 0", "enter 1", "exit 1", f"setr 1 {vr['alpha']} 0.5", "free 1", "free 0"]
    run = run_host(host, plan, work / "uris")
    assert run.returncode == 0, run.describe()
    assert run.instantiated == {0: True, 1: True}, run.logs
    assert statuses(run, "setr", 1) == [FMI_ERROR]
    assert any("alpha (value reference" in m and "cannot be set: its causality is output" in m
               for m in messages(run)), run.logs


def test_a_relative_python_is_named_as_needing_an_absolute_path(host, vehicle, work):
    run = run_host(host, load_lines(0, library_of(vehicle, "FlexibleVehicle"), file_uri(vehicle / "resources"),
                                    "relative"),
                   work / "relative", environment=clean_environment(FLEXVEHICLE_PYTHON="python3"))
    assert run.returncode == 0, run.describe()
    assert run.instantiated[0] is False
    assert any("python3 (FLEXVEHICLE_PYTHON) is not an absolute path" in m for m in messages(run)), run.logs


# ----------------------------------------------------------------------------- 4.9 strings, zero airspeed
def test_a_string_that_is_not_utf8_and_zero_airspeed_keep_the_instance(host, vehicle, work):
    vr = references(vehicle)
    from flexvehicle.atmosphere import us1976_scalar

    mach0_times_a = 3.0 * us1976_scalar(1000.0).speed_of_sound   # the initial inertial velocity (north)
    plan = load_lines(0, library_of(vehicle, "FlexibleVehicle"), file_uri(vehicle / "resources"), "bytes")
    plan += [f"sets 0 {vr['vehicle_file']} fffe41", "setup 0 0", "enter 0", "exit 0",
             f"setr 0 {vr['air_density']} 1.1116596736996904", f"setr 0 {vr['speed_of_sound']} 336.4345625017908",
             f"setr 0 {vr['wind_north']} {mach0_times_a!r}", "step 0 0 0.001",
             f"setr 0 {vr['wind_north']} 0.0", "step 0 0 0.001", "free 0"]
    run = run_host(host, plan, work / "bytes")
    assert run.returncode == 0, run.describe()
    assert statuses(run, "sets") == [FMI_ERROR]
    assert statuses(run, "exit") == [FMI_OK]             # the instance lives on
    assert statuses(run, "step") == [FMI_DISCARD, FMI_OK]
    assert any("is not UTF-8 text" in m for m in messages(run))
    discards = messages(run, FMI_DISCARD)
    assert any("the airspeed is zero" in m and "wind_north" in m for m in discards), run.logs
    assert not any("ZeroDivisionError" in m or "internal error" in m for _, _, _, m in run.logs)


# ----------------------------------------------------------------------------- 4.1 / 4.2 isolation, locale
def test_the_hosts_working_folder_and_pythonpath_do_not_reach_the_interpreter(host, vehicle, work):
    here = work / "shadowing"
    shadow = work / "shadow-path"
    for folder in (here, shadow):
        folder.mkdir(exist_ok=True)
        for module in ("csv", "json", "numpy"):
            (folder / f"{module}.py").write_text("raise ImportError('the host working folder was imported')\n")
    plan = vehicle_lines(0, vehicle, "shadow") + ["step 0 0 0.001", "free 0"]
    run = run_host(host, plan, here, environment=clean_environment(PYTHONPATH=str(shadow)))
    assert run.returncode == 0, run.describe()
    assert run.instantiated[0] and statuses(run, "step") == [FMI_OK], run.logs


def test_a_non_ascii_fmu_path_in_the_c_locale(host, fmu_provider, work):
    unzipped = extract_fmu(fmu_provider.path("FlexibleVehicle"), work / "Fahrzeug-ü-日本")
    environment = clean_environment()
    environment.pop("LANG")
    environment["LC_ALL"] = "C"
    run = run_host(host, vehicle_lines(0, unzipped, "locale") + ["step 0 0 0.001", "free 0"],
                   work / "locale", environment=environment)
    assert run.returncode == 0, run.describe()
    assert run.instantiated[0] and statuses(run, "step") == [FMI_OK], run.logs


# ----------------------------------------------------------------------------- 4.6 what an instance adds
INSTANCES = """
import sys
before = None
for k in range(30):
    driver = FmuDriver(ARGS["fmu"], f"air{k}")
    driver.initialize(0.0)
    driver.close()
    if k == 0:
        before = len(sys.path)
emit({"before": before, "after": len(sys.path)})
"""


def test_instances_leave_sys_path_as_they_found_it(fmu_provider):
    result = run_snippet(INSTANCES, {"fmu": str(fmu_provider.path("ThrustAtmosphere"))})
    assert result["after"] == result["before"], result
