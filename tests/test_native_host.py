"""The FMUs in a plain C FMI host (native/fmi2_host.c), as any native FMI tool loads them.

Every host is a subprocess with a clean environment (PATH=/usr/bin:/bin, no LD_PRELOAD, no
PYTHONHOME, no virtual environment): the native layer of build.py (native/fmi2_python_shim.c)
must find a Python with numpy and scipy by itself (here: the interpreter recorded at build
time), load it, and forward the FMI calls to pythonfmu's library. See the manual, docs/manual/fmus.md.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path
from urllib.parse import quote

import pytest

from fmu_support import FMI_DISCARD, FMI_ERROR, FMI_OK, ROOT
from shared_results import closed_loop_run, flexcosim_run
from native_support import (clean_environment, compile_host, extract_fmu, file_uri, library_of,
                            load_lines, run_host, system_plan)

CATEGORY_OF_STATUS = {1: "logStatusWarning", 2: "logStatusDiscard", 3: "logStatusError",
                      4: "logStatusFatal"}


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("native")


@pytest.fixture(scope="module")
def host(work) -> Path:
    return compile_host(work / "fmi2_host")


@pytest.fixture(scope="module")
def vehicle(fmu_provider, work) -> Path:
    return extract_fmu(fmu_provider.path("FlexibleVehicle"), work / "FlexibleVehicle")


@pytest.fixture(scope="module")
def atmosphere(fmu_provider, work) -> Path:
    return extract_fmu(fmu_provider.path("ThrustAtmosphere"), work / "ThrustAtmosphere")


def references(unzipped: Path) -> dict[str, int]:
    """Variable name -> value reference (from modelDescription.xml; no FMU is loaded)."""
    import xml.etree.ElementTree as ET
    root = ET.parse(unzipped / "modelDescription.xml").getroot()
    return {v.get("name"): int(v.get("valueReference")) for v in root.find("ModelVariables")}


def vehicle_lines(slot: int, vehicle: Path, name: str, parameters: dict | None = None,
                  air_density: float = 1.1116596736996904, speed_of_sound: float = 336.4345625017908):
    """Instantiate, set parameters, initialize and set constant inputs of a vehicle instance."""
    vr = references(vehicle)
    lines = load_lines(slot, library_of(vehicle, "FlexibleVehicle"), file_uri(vehicle / "resources"), name)
    lines += [f"setup {slot} 0", f"enter {slot}"]
    for key, value in (parameters or {}).items():
        lines.append(f"setr {slot} {vr[key]} {value!r}")
    lines += [f"exit {slot}", f"setr {slot} {vr['air_density']} {air_density!r}",
              f"setr {slot} {vr['speed_of_sound']} {speed_of_sound!r}"]
    return lines


def assert_categories(run) -> None:
    """Every message the host got has a category, the one of its status for warnings and worse."""
    assert run.logs, run.describe()
    for instance, status, category, message in run.logs:
        assert category != "(null)" and category, (instance, status, message)
        if status >= 1:
            assert category == CATEGORY_OF_STATUS[status], (instance, status, category, message)


# ----------------------------------------------------------------------------- scenario A
#: Flight time of the C host's scenario A run [s]. The test checks a property of the layer (the
#: Python FMUs behind it answer a C host as they answer fmpy, to the last bit), and the first
#: second covers every path the full flight takes: the motor burns (for 4 s), the air data
#: follow the altitude, the bending and torsion modes are excited and ring. Where the full flight
#: matters it runs elsewhere: this host's divergence stop (``limit``) at 4.307 s with the
#: standalone FMUs (test_standalone_fmu.py), the Python FMUs' divergence at 4.307 s in fmpy
#: (test_example_fmpy.py, test_standalone_equality.py: the shared run compared with here).
SCENARIO_HOST_STOP_S = 1.0


def test_scenario_a_in_a_c_host_agrees_bit_for_bit_with_flexcosim(host, fmu_provider, work, shared_results):
    """Scenario A, elastic, both FMUs at 1 ms: the C host's Gauss-Seidel run of the first
    :data:`SCENARIO_HOST_STOP_S` against ``flexcosim run --elastic`` (fmpy in Python; its
    defaults: Gauss-Seidel, the system's 1 ms step, recorded every 10 ms, checked in its
    summary), every recorded column of every row to then equal to the last bit. The flexcosim
    run is the one test_example_fmpy.py compares with (tests/shared_results.py), stopped by the
    10 deg divergence criterion at 4.307 s."""
    ssp = fmu_provider.ssp_path()
    completed, out = flexcosim_run(shared_results, ssp, "--elastic")
    assert completed.returncode == 0, completed.stderr
    settings = json.loads((out / "summary.json").read_text(encoding="utf-8"))["settings"]["elastic"]
    assert settings["algorithm"] == "gauss-seidel" and settings["step_s"] == 1e-3
    assert settings["output_interval_s"] == 0.01
    with open(out / "elastic.csv", newline="", encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    header, everything = rows[0], [[float(cell) for cell in row] for row in rows[1:]]
    assert 4.2 < everything[-1][0] < 4.4              # the shared run: divergence at 4.307 s
    rows_to_stop = int(round(SCENARIO_HOST_STOP_S / 0.01)) + 1
    expected = everything[:rows_to_stop]
    assert expected[-1][0] == pytest.approx(SCENARIO_HOST_STOP_S, abs=1e-12)

    plan, recorded = system_plan(ssp, work / "scenario", "elastic", stop_s=SCENARIO_HOST_STOP_S, step_s=1e-3,
                                 record_every=10)
    run = run_host(host, plan, work / "scenario-run", timeout=900)
    assert run.returncode == 0, run.describe()
    assert len(header) == len(recorded) + 1
    assert run.end == "reached"
    assert len(run.rows) == len(expected) == rows_to_stop, (len(run.rows), len(expected))
    mismatches = [(row[0], header[j]) for row, reference in zip(run.rows, expected)
                  for j, (a, b) in enumerate(zip(row, reference)) if a != b]
    assert not mismatches, mismatches[:10]
    # not a comparison of constants: the modes of scenario A (3 + 3 bending, 1 torsion) rang and
    # the vehicle pitched
    modes = [j for j, name in enumerate(header) if name.split(" [")[0] in
             ("zeta_1", "zeta_2", "zeta_3", "eta_1", "eta_2", "eta_3", "gamma_1")]
    assert len(modes) == 7 and all(any(row[j] != 0.0 for row in run.rows) for j in modes)
    alpha = header.index(next(h for h in header if h.startswith("alpha [")))
    assert max(row[alpha] for row in run.rows) - min(row[alpha] for row in run.rows) > 1e-4


def test_the_closed_loop_system_with_three_fmus_in_a_c_host_agrees_bit_for_bit(host, fmu_provider, work,
                                                                              shared_results):
    """build/VehicleA_autopilot.ssp (vehicle, motor and atmosphere, autopilot), run "nominal",
    first 0.5 s: the layer is the same for every FMU of build.py's list. The flexcosim side is
    the session's one closed-loop run (tests/shared_results.py: its defaults, Gauss-Seidel, 1 ms
    steps, a row every 10 ms, to 1 s), whose first 51 rows are the host's 0.5 s."""
    try:
        ssp = fmu_provider.ssp_path("VehicleA_autopilot")
    except StopIteration:
        pytest.skip("build.py has no VehicleA_autopilot system")
    completed, out = closed_loop_run(shared_results, ssp)
    assert completed.returncode == 0, completed.stderr
    settings = json.loads((out / "summary.json").read_text(encoding="utf-8"))["settings"]["nominal"]
    assert settings["algorithm"] == "gauss-seidel" and settings["step_s"] == 1e-3
    assert settings["output_interval_s"] == 0.01
    with open(out / "nominal.csv", newline="", encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    header, expected = rows[0], [[float(cell) for cell in row] for row in rows[1:52]]
    assert expected[-1][0] == pytest.approx(0.5, abs=1e-12) and len(rows) == 102
    plan, recorded = system_plan(ssp, work / "closed-loop-fmus", "nominal", stop_s=0.5, step_s=1e-3,
                                 record_every=10)
    run = run_host(host, plan, work / "closed-loop-run", timeout=900)
    assert run.returncode == 0, run.describe()
    assert run.end == "reached" and len(header) == len(recorded) + 1
    assert len(run.rows) == len(expected) == 51
    mismatches = [(row[0], header[j]) for row, reference in zip(run.rows, expected)
                  for j, (a, b) in enumerate(zip(row, reference)) if a != b]
    assert not mismatches, mismatches[:10]
    fins = [j for j, name in enumerate(header) if name.startswith("fin_")]
    assert fins and any(row[j] != 0.0 for row in run.rows for j in fins)   # the loop is closed


# ----------------------------------------------------------------------------- statuses
def test_errors_are_fmi2error_with_a_category_and_bad_inputs_never_crash(host, vehicle, atmosphere, work):
    vr = references(vehicle)
    av = references(atmosphere)
    plan = vehicle_lines(0, vehicle, "bad", {"stiffness_scale": -1.0})
    plan += ["step 0 0 0.001", "step 0 0 0.001", "terminate 0", "free 0"]
    plan += vehicle_lines(1, vehicle, "good")
    plan += [
        f"setr 1 {vr['motor_on']} 1.0",          # fmi2SetReal on a Boolean
        f"setb 1 {vr['motor_on']} 1",            # the right setter
        f"setr 1 99999 1.0",                     # unknown value reference
        f"getr 1 {vr['motor_on']}",              # fmi2GetReal on a Boolean
        f"seti 1 {vr['thrust']} 3",              # fmi2SetInteger on a Real
        "step 1 0 -0.001",                       # a negative step
        "step 1 0 0.001",                        # still fine afterwards
        f"setr 1 {vr['thrust']} nan",
        "step 1 0.001 0.001",
        f"setr 1 {vr['thrust']} 0.0",
        f"setr 1 {vr['air_density']} -1.0",
        "step 1 0.001 0.001",
        f"setr 1 {vr['air_density']} nan",
        "step 1 0.001 0.001",
        f"setr 1 {vr['air_density']} 1.1",
        f"setr 1 {vr['speed_of_sound']} -340.0",
        "step 1 0.001 0.001",
        f"setr 1 {vr['air_density']} 1.1",
        f"setr 1 {vr['speed_of_sound']} 336.0",
        "step 1 0.001 0.001",                    # recovered
        f"getr 1 {vr['alpha']}",
        "terminate 1", "free 1",
    ]
    plan += load_lines(2, library_of(atmosphere, "ThrustAtmosphere"), file_uri(atmosphere / "resources"), "air")
    plan += ["setup 2 0", "enter 2", f"setr 2 {av['thrust_scale']} -1.0", "exit 2", "step 2 0 0.01", "free 2"]
    run = run_host(host, plan, work / "statuses")
    assert run.returncode == 0, run.describe()
    assert run.status("exit", 0) == FMI_ERROR
    assert run.status("step", 0, 0) == run.status("step", 0, 1) == FMI_ERROR
    bad = [m for i, s, c, m in run.logs if i == "bad" and s == FMI_ERROR]
    assert len(bad) == 3 and all("stiffness_scale = -1.0" in m for m in bad), bad
    setr = [s for name, slot, s in run.calls if name == "setr" and slot == 1]
    # motor_on as Real, unknown vr; then the NaN and bad air data setters pass (checked at doStep)
    assert setr[:2] == [FMI_OK, FMI_OK]                       # the air data of vehicle_lines
    assert setr[2:4] == [FMI_ERROR, FMI_ERROR] and set(setr[4:]) == {FMI_OK}, setr
    assert run.status("setb", 1) == FMI_OK
    assert run.status("getr", 1, 0) == FMI_ERROR and run.status("seti", 1) == FMI_ERROR
    steps = [s for name, slot, s in run.calls if name == "step" and slot == 1]
    assert steps[0] == FMI_ERROR and steps[1] == FMI_OK
    assert all(s in (FMI_DISCARD, FMI_ERROR) for s in steps[2:6]), steps
    assert steps[6] == FMI_OK and math.isfinite(run.values[-1])
    good = [(s, m) for i, s, c, m in run.logs if i == "good" and s >= FMI_DISCARD]
    for text in (f"valueReference={vr['motor_on']} is not of type Real", "99999", "communicationStepSize = -0.001",
                 "thrust = nan", "air_density = -1.0", "air_density = nan", "speed_of_sound = -340.0"):
        assert any(text in m for _, m in good), (text, good)
    assert run.status("exit", 2) == FMI_ERROR and run.status("step", 2) == FMI_ERROR
    assert any(i == "air" and s == FMI_ERROR and "thrust_scale" in m for i, s, c, m in run.logs)
    assert_categories(run)


def test_messages_with_logging_off_keep_errors_and_drop_the_rest(host, vehicle, work):
    vr = references(vehicle)
    lines = vehicle_lines(0, vehicle, "quiet-one")
    lines.insert(3, "quiet 0")                   # before "instantiate": logging off
    lines += [f"setr 0 {vr['motor_on']} 1.0", "step 0 0 0.001", "free 0"]
    run = run_host(host, lines, work / "quiet")
    assert run.returncode == 0, run.describe()
    assert [s for _, s, _, _ in run.logs] == [FMI_ERROR], run.logs   # no "started Python" note
    assert run.status("setr", 0, 0) == FMI_OK and run.status("setr", 0, 2) == FMI_ERROR
    assert_categories(run)


# ----------------------------------------------------------------------------- resources
def test_every_file_uri_form_of_the_resource_location(host, vehicle, work):
    odd = work / "an fmu dir+%x"
    if not odd.exists():
        shutil.copytree(vehicle, odd)
    resources = odd / "resources"
    encoded = quote(str(resources))                       # ' ' -> %20, '%' -> %25
    forms = {
        "triple-slash": f"file://{encoded}",
        "one-slash": f"file:{encoded}",
        "localhost": f"file://localhost{encoded}",
        "trailing-slash": f"file://{encoded}/",
        "letters-encoded": "file://" + encoded.replace("resources", "%72esour%63es"),
        "pathlib": resources.as_uri(),
        "plain-path": str(resources),
    }
    bad = {
        "other-host": f"file://example.com{encoded}",
        "relative": "file:resources",
        "http": "http://localhost/resources",
        "not-resources": file_uri(odd / "binaries"),
        "empty": "",
    }
    library = library_of(odd, "FlexibleVehicle")
    altitude = references(vehicle)["altitude"]
    plan = []
    for slot, (label, uri) in enumerate(forms.items()):
        plan += load_lines(slot, library, uri, label)
        plan += [f"setup {slot} 0", f"enter {slot}", f"exit {slot}", f"step {slot} 0 0.001",
                 f"getr {slot} {altitude}"]
    for slot, (label, uri) in enumerate(bad.items(), start=len(forms)):
        plan += load_lines(slot, library, uri, label)
    run = run_host(host, plan, work / "uris")
    assert run.returncode == 0, run.describe()
    for slot, label in enumerate(forms):
        assert run.instantiated[slot], (label, run.describe())
        assert run.status("step", slot) == FMI_OK, label
    assert len(run.values) == len(forms) and len(set(run.values)) == 1
    assert 999.0 < run.values[0] < 1001.0            # scenario A starts at 1000 m
    for slot, label in enumerate(bad, start=len(forms)):
        assert run.instantiated[slot] is False, label
        messages = [(s, c, m) for i, s, c, m in run.logs if i == label]
        assert messages and messages[0][:2] == (FMI_ERROR, "logStatusError"), (label, messages)
    assert any("example.com" in m for i, s, c, m in run.logs if i == "other-host")


# ----------------------------------------------------------------------------- instances
def test_two_vehicle_instances_with_different_parameters_stay_independent(host, vehicle, work):
    vr = references(vehicle)
    outputs = [vr[name] for name in ("alpha", "q", "zeta_1", "nose_deflection_z", "altitude")]
    parameters = {"stiff": {"stiffness_scale": 1.0}, "soft": {"stiffness_scale": 0.4, "mach0": 2.5}}

    def steps(slot, n=40):
        return [f"step {slot} {k * 1e-3!r} 0.001" for k in range(n)]

    def reads(slot):
        return [f"getr {slot} {v}" for v in outputs]

    together = vehicle_lines(0, vehicle, "stiff", parameters["stiff"])
    together += vehicle_lines(1, vehicle, "soft", parameters["soft"])
    for k in range(40):                                    # interleaved steps
        together += [f"step 0 {k * 1e-3!r} 0.001", f"step 1 {k * 1e-3!r} 0.001"]
    together += reads(0) + reads(1)
    both = run_host(host, together, work / "together")
    alone = {}
    for slot, name in enumerate(parameters):
        plan = vehicle_lines(0, vehicle, name, parameters[name]) + steps(0) + reads(0)
        alone[name] = run_host(host, plan, work / f"alone-{name}")
        assert alone[name].returncode == 0, alone[name].describe()
    assert both.returncode == 0, both.describe()
    assert all(status == FMI_OK for _, _, status in both.calls), both.calls
    n = len(outputs)
    assert both.values[:n] == alone["stiff"].values
    assert both.values[n:] == alone["soft"].values
    assert both.values[:n] != both.values[n:]


def exit_plans(vehicle: Path, atmosphere: Path) -> dict[str, list[str]]:
    """Two FMUs, two instances each, freed and unloaded in different orders (or never)."""
    base = []
    for slot, (unzipped, identifier) in enumerate([(vehicle, "FlexibleVehicle"), (vehicle, "FlexibleVehicle"),
                                                   (atmosphere, "ThrustAtmosphere"),
                                                   (atmosphere, "ThrustAtmosphere")]):
        base += load_lines(slot, library_of(unzipped, identifier), file_uri(unzipped / "resources"),
                           f"{identifier}-{slot}")
        base += [f"setup {slot} 0", f"enter {slot}", f"exit {slot}", f"step {slot} 0 0.001"]
    return {
        "free-all-unload-all": base + ["free 3", "free 0", "free 2", "free 1",
                                       "unload 0", "unload 1", "unload 2", "unload 3"],
        "free-some": base + ["free 1", "unload 1", "free 2"],
        "free-none": base,
        # a host that unloads libraries with instances alive (slots 1 and 2 are never freed)
        "unload-first": base + ["terminate 0", "free 0", "unload 0", "unload 1", "unload 2", "free 3"],
    }


def test_ten_runs_in_a_row_with_two_fmus_and_several_instances_exit_cleanly(host, vehicle, atmosphere, work):
    plans = exit_plans(vehicle, atmosphere)
    labels = list(plans)
    codes = []
    for index in range(10):
        label = labels[index % len(labels)]
        run = run_host(host, plans[label], work / f"exit-{index}",
                       environment=clean_environment(MALLOC_CHECK_="3"))
        codes.append((label, run.returncode))
        assert run.returncode == 0, (label, run.describe())
        assert all(status == FMI_OK for name, _, status in run.calls if name != "unload"), run.calls
        assert "free()" not in run.stderr and "corrupted" not in run.stderr, run.stderr
    assert [code for _, code in codes] == [0] * 10


# ----------------------------------------------------------------------------- interpreters
def test_the_host_environment_python_variables_do_not_matter(host, vehicle, work):
    """PYTHONHOME at a virtual environment killed pythonfmu's own start of Python; the layer
    ignores PYTHON* variables of the host."""
    environment = clean_environment(PYTHONHOME=sys.prefix, PYTHONPATH="/nonexistent",
                                    PYTHONSTARTUP="/nonexistent.py")
    run = run_host(host, vehicle_lines(0, vehicle, "env") + ["step 0 0 0.001", "free 0"],
                   work / "environment", environment=environment)
    assert run.returncode == 0, run.describe()
    assert run.status("step", 0) == FMI_OK
    started = [m for _, s, c, m in run.logs if m.startswith("started Python")]
    assert started and "recorded at build time" in started[0], run.logs


def test_a_named_python_that_cannot_run_gives_null_with_the_reason(host, vehicle, work):
    environment = clean_environment(FLEXVEHICLE_PYTHON="/nonexistent/bin/python3")
    run = run_host(host, load_lines(0, library_of(vehicle, "FlexibleVehicle"),
                                    file_uri(vehicle / "resources"), "nopython"),
                   work / "no-python", environment=environment)
    assert run.returncode == 0, run.describe()
    assert run.instantiated[0] is False
    (instance, status, category, message), = run.logs
    assert (status, category) == (FMI_ERROR, "logStatusError")
    assert "/nonexistent/bin/python3 (FLEXVEHICLE_PYTHON) cannot be run" in message
    assert "numpy scipy" in message


@pytest.fixture(scope="module")
def python_without_scipy(work) -> Path:
    """A fresh virtual environment with numpy only (skip if it cannot be made here): made without
    pip, numpy (this interpreter's installed package, linked) on its path by a ``.pth`` file,
    which is what an installed numpy is to the interpreter; nothing else of this environment."""
    import numpy

    target = work / "numpy-only"
    python = target / "bin" / "python"
    if not python.exists():
        made = subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(target)],
                              capture_output=True, text=True, timeout=300)
        if made.returncode != 0:
            pytest.skip(f"cannot make a virtual environment: {made.stderr.strip()[-300:]}")
        installed = Path(numpy.__file__).resolve().parent.parent
        packages = target / "numpy-packages"
        packages.mkdir()
        for entry in installed.iterdir():
            if entry.name == "numpy" or entry.name.startswith(("numpy.", "numpy-")):
                (packages / entry.name).symlink_to(entry)
        site, = (target / "lib").glob("python*/site-packages")
        (site / "numpy_only.pth").write_text(f"{packages}\n", encoding="utf-8")
    check = subprocess.run([str(python), "-c", "import numpy\ntry:\n import scipy\nexcept ImportError:"
                            "\n print('no scipy')"], capture_output=True, text=True, timeout=120)
    if check.stdout.strip() != "no scipy":
        pytest.skip(f"the fresh venv is not numpy-without-scipy: {check.stdout} {check.stderr}")
    return python


def test_a_named_python_without_scipy_gives_null_naming_the_package(host, vehicle, work,
                                                                    python_without_scipy):
    environment = clean_environment(FLEXVEHICLE_PYTHON=str(python_without_scipy))
    run = run_host(host, load_lines(0, library_of(vehicle, "FlexibleVehicle"),
                                    file_uri(vehicle / "resources"), "noscipy"),
                   work / "no-scipy", environment=environment)
    assert run.returncode == 0, run.describe()
    assert run.instantiated[0] is False
    (instance, status, category, message), = run.logs
    assert (instance, status, category) == ("noscipy", FMI_ERROR, "logStatusError")
    assert f"{python_without_scipy} (FLEXVEHICLE_PYTHON)" in message
    assert "without the packages the FMU needs: scipy (ModuleNotFoundError" in message
    assert "numpy (" not in message                     # numpy is there
    assert "set FLEXVEHICLE_PYTHON" in message
