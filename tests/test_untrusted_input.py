"""Hostile and faulty input (issue 12, security review): every file parameter, range and archive.

Each test builds the hostile input itself (a FIFO, /dev/zero, a zip bomb, an .ssp whose sources
leave the archive, ...) and asserts the one-line refusal naming the parameter, or that nothing
outside the limits is read, extracted or left behind. Built FMUs run in subprocesses
(tests/fmu_support.py), and so do the signal tests, the memory limit (resource.setrlimit) and
the FMU's refusal of an .ssv; the command-line range refusals run in this process
(tests/cli_support.py's :func:`run_cli`: the same exit code and output as a subprocess).
"""

import json
import math
import os
import re
import signal
import subprocess
import sys
import tempfile
import textwrap
import threading
import zipfile
from pathlib import Path

import pytest

import flexcosim.ssp as ssp_module
from cli_support import run_cli
from flexcosim.ssp import read_system
from flexvehicle import dynamics, files, integrate, structure, vehicle
from flexvehicle.aero import AeroModel
from flexvehicle.errors import InputError
from flexvehicle.ganam import dataio
from flexvehicle.ganam.dataio import CsvTable
from flexvehicle.simulate import load_scenario
from flexvehicle.thrust import ThrustCurve
from fmu_support import FMI_DISCARD, FMI_ERROR, FMI_FATAL, FMI_OK, ROOT, has_native_layer, run_snippet

posix_only = pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs and /dev/zero")

#: Every reader of a user-named file, with the suffix it expects.
READERS = {
    "vehicle": (".json", vehicle.load_vehicle),
    "aero model": (".json", AeroModel.from_json),
    "thrust curve": (".csv", ThrustCurve.from_file),
    "scenario": (".json", load_scenario),
    "fit database": (".csv", CsvTable),
}


def _call_with_timeout(function, *args, timeout=10.0):
    """Run ``function(*args)`` in a daemon thread; returns the exception raised (a hang fails)."""
    outcome = {}

    def target():
        try:
            function(*args)
            outcome["error"] = None
        except BaseException as error:  # noqa: BLE001 -- reported to the test
            outcome["error"] = error

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    thread.join(timeout)
    assert not thread.is_alive(), f"{function} blocked for more than {timeout} s"
    return outcome["error"]


# ----------------------------------------------------------------------------- file parameters
@posix_only
@pytest.mark.parametrize("reader", READERS)
def test_a_fifo_is_refused_without_blocking(tmp_path, reader):
    suffix, function = READERS[reader]
    fifo = tmp_path / f"pipe{suffix}"
    os.mkfifo(fifo)
    error = _call_with_timeout(function, fifo)
    assert isinstance(error, InputError), (reader, error)
    assert "FIFO" in str(error) and "pipe" in str(error) and "\n" not in str(error)


@posix_only
@pytest.mark.parametrize("reader", READERS)
def test_dev_zero_is_refused_unread(tmp_path, reader):
    suffix, function = READERS[reader]
    link = tmp_path / f"zero{suffix}"       # a link with the right suffix (or /dev/zero itself)
    link.symlink_to("/dev/zero")
    for path in ([link] if reader == "thrust curve" else [link, Path("/dev/zero")]):
        error = _call_with_timeout(function, path)
        assert isinstance(error, InputError), (reader, error)
        assert "character device" in str(error) and str(path) in str(error)


@posix_only
def test_a_vehicle_naming_a_fifo_as_its_motor_or_aero_model_names_the_field(tmp_path):
    data = json.loads(vehicle.VEHICLE_A_PATH.read_text(encoding="utf-8"))
    os.mkfifo(tmp_path / "motor.eng")
    os.mkfifo(tmp_path / "aero.json")
    for field, value in (("motor", {"kind": "file", "path": "motor.eng"}), ("aero_model_file", "aero.json")):
        edited = dict(data, **{field: value})
        error = _call_with_timeout(vehicle.vehicle_from_dict, edited, tmp_path)
        assert isinstance(error, InputError) and "FIFO" in str(error), error
        assert (field if field != "motor" else "motor.path") in str(error)


def test_files_over_the_size_limit_are_refused_before_reading(tmp_path, monkeypatch):
    text = vehicle.VEHICLE_A_PATH.read_text(encoding="utf-8")
    path = tmp_path / "big.json"
    path.write_text(text + " " * 5000, encoding="utf-8")
    assert vehicle.load_vehicle(path).name == "vehicle A"          # within the 16 MiB limit
    monkeypatch.setattr(files, "MAX_JSON_BYTES", len(text))
    with pytest.raises(InputError, match=r"big.json.*larger than the limit of \d+ bytes"):
        vehicle.load_vehicle(path)
    curve = tmp_path / "motor.csv"
    curve.write_text("time_s,thrust_N\n0,100\n1,100\n", encoding="utf-8")
    monkeypatch.setattr(files, "MAX_THRUST_CURVE_BYTES", 10)
    with pytest.raises(InputError, match="motor.csv.*larger than the limit"):
        ThrustCurve.from_file(curve)


def test_read_bytes_never_reads_past_the_limit(tmp_path):
    path = tmp_path / "data.bin"
    path.write_bytes(b"x" * 1000)
    assert files.read_bytes(path, "data", 1000) == b"x" * 1000
    with pytest.raises(InputError, match="larger than the limit of 999 bytes"):
        files.read_bytes(path, "data", 999)


@pytest.mark.parametrize("reader", ["vehicle", "aero model", "scenario"])
def test_deeply_nested_json_is_a_one_line_error_naming_the_file(tmp_path, reader):
    _, function = READERS[reader]
    for depth in (100, 200_000):    # past the depth limit; past Python's recursion limit
        path = tmp_path / f"nested{depth}.json"
        path.write_text('{"name": ' + "[" * depth + "]" * depth + "}", encoding="utf-8")
        with pytest.raises(InputError) as error:
            function(path)
        message = str(error.value)
        assert f"nested{depth}.json" in message and "nested more than 64 levels" in message, message
        assert "RecursionError" not in message and "\n" not in message
    assert files.json_depth(json.loads("[[1, {\"a\": [2]}]]")) == 4


def test_aero_model_files_with_huge_exponents_or_term_counts_are_refused_quickly(tmp_path):
    from flexvehicle import aero

    data = json.loads(aero.vehicle_a_model_path().read_text(encoding="utf-8"))
    for label, terms, message in (
            ("exponent", [[10_000_000, 0, 0]], r"model CN: term 0 has exponents \[10000000, 0, 0\]; each must be at most 30"),
            ("terms", [[i % 7, (i // 7) % 7, i // 49] for i in range(50_000)], "model CN: 50000 terms, more than 2000")):
        edited = json.loads(json.dumps(data))
        edited["models"]["CN"].update(terms=terms, coefficients=[1.0] * len(terms), term_names=["t"] * len(terms))
        path = tmp_path / f"{label}.json"
        path.write_text(json.dumps(edited), encoding="utf-8")
        with pytest.raises(InputError, match=message) as error:   # was: minutes, or RecursionError
            AeroModel.from_json(path)
        assert f"{label}.json" in str(error.value)


# ----------------------------------------------------------------------------- ranges
@pytest.mark.parametrize("options, name", [
    ({"n_elements": 10000}, "n_elements = 10000 must be at most 1000"),
    ({"stiffness_scale": 1e308}, r"stiffness_scale = 1e\+308 must be within \[1e-06, 1e\+06\]"),
    ({"stiffness_scale": 1e-300}, "stiffness_scale = 1e-300 must be within"),
])
def test_model_options_out_of_range_are_refused_before_any_work(options, name):
    with pytest.raises(InputError, match=name):
        dynamics.ModelOptions(**options).validated()
    with pytest.raises(InputError, match=name.split(" ")[0]):
        structure.modal_analysis(vehicle.vehicle_a(), 3, 1, options.get("n_elements", 200),
                                 options.get("stiffness_scale", 1.0))


def test_the_range_limits_still_give_modes():
    assert structure.MAX_ELEMENTS == 1000
    low, high = structure.STIFFNESS_SCALE_RANGE
    reference = structure.modal_analysis(vehicle.vehicle_a(), 1, 1, 100).bending_omega_rad_s[0]
    for scale in (low, high):   # frequencies scale with sqrt(stiffness_scale)
        omega = structure.modal_analysis(vehicle.vehicle_a(), 1, 1, 100, scale).bending_omega_rad_s[0]
        assert omega == pytest.approx(reference * math.sqrt(scale), rel=1e-9)


@pytest.mark.parametrize("mach", [1e-300, 0.0, -1.0, 31.0])
def test_initial_mach_out_of_range_names_mach(mach):
    model = dynamics.build_model(options=dynamics.ModelOptions(elastic=False))
    with pytest.raises(InputError, match=r"initial condition mach = .* must be within \[0.01, 30\]"):
        model.initial_state(dynamics.InitialConditions(mach=mach), 340.0)


@pytest.mark.parametrize("key, value", [("bending_stiffness_n_m2", 1e300),
                                        ("mass_per_length_kg_per_m", 1e-300)])
def test_vehicle_magnitudes_that_would_overflow_the_matrices_are_named(key, value):
    data = json.loads(vehicle.VEHICLE_A_PATH.read_text(encoding="utf-8"))
    for segment in data["properties"]["segments"]:
        segment[key] = value
    with pytest.raises(InputError, match=re.escape(f"properties.segments[0].{key}' = {value!r}: must be within")):
        vehicle.vehicle_from_dict(data, vehicle.VEHICLE_A_PATH.parent)


def test_step_and_substep_bounds():
    for bad in (1e-300, 5e-324, 0.0, -1e-3, math.nan, math.inf):
        with pytest.raises(InputError, match="internal_step = .* must be at least 1e-06 s"):
            integrate.check_step(bad, "internal_step")
    assert integrate.substep_count(1e-3, 2.5e-4) == 4
    assert integrate.substep_count(0.0, 2.5e-4) == 1
    assert integrate.substep_count(1.0, 1e-6) == 1_000_000
    with pytest.raises(InputError, match="more than 1000000 RK4 steps of internal_step = 1e-06 s"):
        integrate.substep_count(1.0 + 1e-5, 1e-6, "internal_step")
    with pytest.raises(InputError, match="more than"):
        integrate.substep_count(1e308, 2.5e-4)


def test_cli_refuses_out_of_range_values_with_one_line(tmp_path):
    for argv, message in (
            (["modes", "--elements", "10000", "--out", str(tmp_path / "m")], "--elements 10000: must be within 10..1000"),
            (["stability", "--stiffness-scale", "1e308", "--methods", "quasi-static",
              "--out", str(tmp_path / "s")], "--stiffness-scale 1e+308: must be within"),
            (["simulate", "--step", "1e-300", "--stop", "0.01", "--out", str(tmp_path / "r")],
             "--step 1e-300 s: must be at least 1e-06 s")):
        completed = run_cli("flexvehicle", *argv, timeout=120, cwd=tmp_path)
        assert completed.returncode == 2, (argv, completed.stderr)
        lines = completed.stderr.strip().splitlines()
        assert len(lines) == 1 and message in lines[0], (argv, completed.stderr)
        assert not (tmp_path / argv[-1]).exists()


# ----------------------------------------------------------------------------- the FMU
FMU_CASES = """
    results = {}
    for label, case in ARGS["cases"].items():
        driver = FmuDriver(ARGS["fmu"], label)
        exit_status = driver.initialize(0.0, parameters=case["parameters"],
                                        inputs={"air_density": 1.1, "speed_of_sound": 336.4})
        altitude = driver.get("altitude")
        step = driver.do_step(0.0, case["step"])
        messages = [m[2] for m in driver.messages]
        statuses = [m[0] for m in driver.messages]
        after = driver.get("altitude")
        driver.close()
        results[label] = {"exit": exit_status, "step": step, "messages": messages,
                          "statuses": statuses, "altitude": [altitude, after]}
    emit(results)
"""


@posix_only
def test_fmu_parameters_out_of_range_are_named_and_nothing_hangs(vehicle_fmu, tmp_path):
    fifo = tmp_path / "vehicle.json"
    os.mkfifo(fifo)
    cases = {
        "fifo": ({"vehicle_file": str(fifo)}, 1e-3, "is a FIFO (named pipe); only regular files are read"),
        "zero": ({"aero_model_file": "/dev/zero"}, 1e-3, "aero_model_file = '/dev/zero': /dev/zero: is a character device"),
        "tiny-step": ({"internal_step": 1e-300}, 1e-3, "internal_step = 1e-300 s must be at least 1e-06 s"),
        "denormal-step": ({"internal_step": 5e-324}, 1e-3, "internal_step = 5e-324 s must be at least"),
        "elements": ({"n_elements": 10000}, 1e-3, "n_elements = 10000 must be at most 1000"),
        "stiffness": ({"stiffness_scale": 1e308}, 1e-3, "stiffness_scale = 1e+308 must be within"),
        "mach": ({"mach0": 1e-300}, 1e-3, "mach0 = 1e-300 must be within [0.01, 30]"),
        "substeps": ({"internal_step": 1e-6}, 2.0, "more than 1000000 RK4 steps of internal_step"),
    }
    result = run_snippet(textwrap.dedent(FMU_CASES), {"fmu": vehicle_fmu, "cases": {
        label: {"parameters": parameters, "step": step} for label, (parameters, step, _) in cases.items()}},
        timeout=300)
    # an invalid parameter is fmi2Error on every step behind the native layer (fmi2Discard with
    # pythonfmu's own binary); too many sub-steps refuse only that step (fmi2Discard)
    invalid = FMI_ERROR if has_native_layer(vehicle_fmu) else FMI_DISCARD
    for label, (_, _, message) in cases.items():
        case = result[label]
        assert case["step"] == (FMI_DISCARD if label == "substeps" else invalid), (label, case)
        assert any(message in text for text in case["messages"]), (label, case["messages"])
        assert FMI_FATAL not in case["statuses"], label
        assert not any(name in text for text in case["messages"]
                       for name in ("Error:", "IndexError", "ZeroDivisionError", "OverflowError")), case
    assert result["substeps"]["altitude"] == [1000.0, 1000.0]     # refused step: state unchanged


@posix_only
def test_thrust_atmosphere_fmu_refuses_a_fifo_or_device_as_thrust_curve(fmu_provider, tmp_path):
    fifo = tmp_path / "motor.csv"
    os.mkfifo(fifo)
    zero = tmp_path / "zero.eng"
    zero.symlink_to("/dev/zero")
    result = run_snippet(textwrap.dedent("""
        results = {}
        for path in ARGS["paths"]:
            driver = FmuDriver(ARGS["fmu"], "thrust")
            exit_status = driver.initialize(0.0, parameters={"thrust_curve_file": path}, inputs={"altitude": 1000.0})
            step = driver.do_step(0.0, 0.001)
            results[path] = {"exit": exit_status, "step": step, "messages": [m[2] for m in driver.messages]}
            driver.close()
        emit(results)
    """), {"fmu": str(fmu_provider.path("ThrustAtmosphere")), "paths": [str(fifo), str(zero)]}, timeout=120)
    native = has_native_layer(fmu_provider.path("ThrustAtmosphere"))
    for path, words in ((str(fifo), "is a FIFO (named pipe)"), (str(zero), "is a character device")):
        case = result[path]
        # fmi2Error behind the native layer; pythonfmu's own binary: fmi2OK, then fmi2Discard
        assert case["exit"] == (FMI_ERROR if native else FMI_OK), case
        assert case["step"] == (FMI_ERROR if native else FMI_DISCARD), case
        assert any("thrust_curve_file" in text and words in text for text in case["messages"]), case


INTERRUPT = """
    import os, signal, threading
    driver = FmuDriver(ARGS["fmu"], "interrupted")
    driver.initialize(0.0, inputs={"air_density": 1.1, "speed_of_sound": 336.4})
    before = driver.get("altitude")
    threading.Timer(0.3, lambda: os.kill(os.getpid(), signal.SIGINT)).start()
    try:
        status = driver.do_step(0.0, 50.0)      # 200000 RK4 sub-steps: seconds
        outcome = f"returned {status}"
    except KeyboardInterrupt:
        outcome = "KeyboardInterrupt"
    interrupted = driver.get("altitude")
    messages = [(m[0], m[2]) for m in driver.messages]
    after_status = driver.do_step(0.0, 0.001)
    after = driver.get("altitude")
    driver.close()
    emit({"outcome": outcome, "before": before, "interrupted": interrupted, "messages": messages,
          "after_status": after_status, "after": after})
"""


@posix_only
def test_ctrl_c_inside_do_step_is_no_fatal_error_and_reaches_the_python_host(vehicle_fmu):
    result = run_snippet(textwrap.dedent(INTERRUPT), {"fmu": vehicle_fmu}, timeout=300)
    assert result["outcome"] == "KeyboardInterrupt", result
    assert all(status != FMI_FATAL for status, _ in result["messages"]), result["messages"]
    assert any("interrupted (SIGINT)" in text for _, text in result["messages"])
    assert result["interrupted"] == result["before"] == 1000.0      # the state is the one before
    assert result["after_status"] == FMI_OK and result["after"] > 1000.0   # and it steps on


@pytest.fixture(scope="module")
def vehicle_fmu(fmu_provider):
    return str(fmu_provider.path("FlexibleVehicle"))


# ----------------------------------------------------------------------------- .ssp archives
@pytest.fixture(scope="module")
def ssp(fmu_provider):
    return fmu_provider.ssp_path()


def craft_ssp(ssp: Path, destination: Path, edits=(), members=None, replace=None) -> Path:
    """A copy of ``ssp`` with text edits of the SSD and extra or replaced members.

    ``members`` and ``replace`` map archive names to bytes (or to a callable writing into the
    archive, for big members); replaced members keep their name.
    """
    with zipfile.ZipFile(ssp) as source:
        contents = {name: source.read(name) for name in source.namelist()}
    ssd = contents["SystemStructure.ssd"].decode("utf-8")
    for old, new in edits:
        assert old in ssd, old
        ssd = ssd.replace(old, new)
    contents["SystemStructure.ssd"] = ssd.encode("utf-8")
    contents.update(replace or {})
    contents.update(members or {})
    with zipfile.ZipFile(destination, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in contents.items():
            if callable(data):
                with archive.open(name, "w") as sink:
                    data(sink)
            else:
                archive.writestr(name, data)
    return destination


def zeros(megabytes: int):
    def write(sink):
        block = bytes(1 << 20)
        for _ in range(megabytes):
            sink.write(block)
    return write


@pytest.fixture(autouse=True)
def private_temp(tmp_path, monkeypatch):
    """A temporary folder of this test alone (other processes use the system's meanwhile)."""
    folder = tmp_path / "temp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    monkeypatch.setenv("TMPDIR", str(folder))
    return folder


def _temporaries() -> set[str]:
    return {p.name for p in Path(tempfile.gettempdir()).glob("flexcosim-ssp-*")}


def test_only_the_files_the_system_names_are_extracted(ssp, tmp_path):
    crafted = craft_ssp(ssp, tmp_path / "extra.ssp", members={
        "junk/zeros.bin": zeros(64), "notes.txt": b"x" * 1000, "unused.ssv": b"<x/>"})
    assert crafted.stat().st_size < ssp.stat().st_size + 200_000    # 64 MiB of zeros compress to 64 kB
    with read_system(crafted) as system:
        extracted = sorted(p.relative_to(system.root).as_posix() for p in system.root.rglob("*") if p.is_file())
    assert extracted == ["SystemStructure.ssd", "VehicleA_elastic.ssv", "VehicleA_rigid.ssv",
                         "resources/FlexibleVehicle.fmu", "resources/ThrustAtmosphere.fmu"]


def test_a_zip_bomb_in_place_of_an_fmu_is_refused_and_nothing_is_left(ssp, tmp_path):
    before = _temporaries()
    crafted = craft_ssp(ssp, tmp_path / "bomb.ssp", replace={"resources/FlexibleVehicle.fmu": zeros(64)})
    with pytest.raises(InputError, match=r"bomb.ssp: resources/FlexibleVehicle.fmu expands more than 100 times"):
        read_system(crafted)
    assert _temporaries() == before


def test_an_fmu_holding_a_zip_bomb_is_refused_before_fmpy_extracts_it(vehicle_fmu, tmp_path):
    from flexcosim.component import FmuModel

    bomb = tmp_path / "Bomb.fmu"
    with zipfile.ZipFile(vehicle_fmu) as source, zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as archive:
        for name in source.namelist():
            archive.writestr(name, source.read(name))
        with archive.open("resources/zeros.bin", "w") as sink:
            zeros(64)(sink)
    assert FmuModel(vehicle_fmu).model_identifier == "FlexibleVehicle"
    with pytest.raises(InputError, match="resources/zeros.bin expands more than 100 times"):
        FmuModel(bomb)


def test_the_extraction_limits_hold(ssp, tmp_path, monkeypatch):
    before = _temporaries()
    with zipfile.ZipFile(ssp) as archive:  # a limit above each FMU but below the two together
        sizes = sorted(info.file_size for info in archive.infolist() if info.filename.endswith(".fmu"))
    limit = sizes[-1] + sizes[0] // 2
    monkeypatch.setattr(ssp_module, "MAX_SSP_EXTRACTED_BYTES", limit)
    with pytest.raises(InputError, match=f"exceed the extraction limit of {limit / 2**20:g} MiB"):
        read_system(ssp)
    monkeypatch.setattr(ssp_module, "MAX_SSP_EXTRACTED_BYTES", 1 << 30)
    monkeypatch.setattr(ssp_module, "MAX_SSP_XML_BYTES", 2000)             # the SSD is 6 kB
    with pytest.raises(InputError, match="SystemStructure.ssd is larger than the limit"):
        read_system(ssp)
    assert _temporaries() == before
    folder = tmp_path / "folder"
    with zipfile.ZipFile(ssp) as archive:
        archive.extractall(folder)
    with pytest.raises(InputError, match="SystemStructure.ssd: .*larger than the limit of 2000 bytes"):
        read_system(folder)                                                 # an SSD directory too


OUTSIDE_SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet version="1.0" name="outside" xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssv:Parameters>
    <ssv:Parameter name="stiffness_scale"><ssv:Real value="0.5" unit="1"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""


def _outside_sources(tmp_path: Path):
    outside = tmp_path / "outside.ssv"
    outside.write_text(OUTSIDE_SSV, encoding="utf-8")
    fmu_source = 'source="resources/FlexibleVehicle.fmu"'
    binding = 'source="VehicleA_elastic.ssv"/>\n        </ssd:ParameterBindings>'
    for reference in ("../outside.ssv", "resources/../../outside.ssv", str(outside), outside.as_uri(),
                      "file:outside.ssv", "http://example.org/outside.ssv"):
        yield reference, [(binding, binding.replace("VehicleA_elastic.ssv", reference))]
    for reference in ("../FlexibleVehicle.fmu", str(ROOT / "build" / "FlexibleVehicle.fmu")):
        yield reference, [(fmu_source, f'source="{reference}"')]


def test_sources_outside_the_archive_are_refused(ssp, tmp_path):
    (tmp_path / "a").mkdir()
    for index, (reference, edits) in enumerate(_outside_sources(tmp_path)):
        crafted = craft_ssp(ssp, tmp_path / "a" / f"outside{index}.ssp", edits)
        with pytest.raises(InputError, match="only files inside the system") as error:
            read_system(crafted)
        assert reference in str(error.value) and "\n" not in str(error.value)


def test_sources_outside_an_ssd_directory_are_refused_also_through_a_link(ssp, tmp_path):
    for index, (reference, edits) in enumerate(_outside_sources(tmp_path)):
        folder = tmp_path / f"d{index}"
        craft_ssp(ssp, tmp_path / f"d{index}.ssp", edits)
        with zipfile.ZipFile(tmp_path / f"d{index}.ssp") as archive:
            archive.extractall(folder)
        with pytest.raises(InputError, match="only files inside the system"):
            read_system(folder)
    if hasattr(os, "symlink"):
        folder = tmp_path / "linked"
        with zipfile.ZipFile(ssp) as archive:
            archive.extractall(folder)
        (folder / "VehicleA_elastic.ssv").unlink()
        (folder / "VehicleA_elastic.ssv").symlink_to(tmp_path / "outside.ssv")
        with pytest.raises(InputError, match="outside the system folder"):
            read_system(folder)


def test_a_dotdot_is_refused_even_when_it_would_stay_inside(ssp, tmp_path):
    binding = 'source="VehicleA_elastic.ssv"/>\n        </ssd:ParameterBindings>'
    crafted = craft_ssp(ssp, tmp_path / "inside.ssp",
                        [(binding, binding.replace("VehicleA_elastic.ssv", "resources/../VehicleA_elastic.ssv"))])
    with pytest.raises(InputError, match="without '..'"):
        read_system(crafted)


def test_an_ssv_asking_for_10000_elements_is_refused_in_a_second(ssp, tmp_path):
    with zipfile.ZipFile(ssp) as archive:
        ssv = archive.read("VehicleA_elastic.ssv").decode("utf-8")
    parameter = '<ssv:Parameter name="n_elements"><ssv:Integer value="10000"/></ssv:Parameter>'
    ssv = ssv.replace("</ssv:Parameters>", parameter + "\n  </ssv:Parameters>")
    crafted = craft_ssp(ssp, tmp_path / "elements.ssp", replace={"VehicleA_elastic.ssv": ssv.encode("utf-8")})
    completed = subprocess.run([sys.executable, "-m", "flexcosim.cli", "run", str(crafted), "--elastic",
                                "--out", str(tmp_path / "out")], capture_output=True, text=True,
                               timeout=120, cwd=tmp_path)
    assert completed.returncode in (1, 2), completed.stderr[-3000:]      # 2 once FMU refusals are bad input
    lines = completed.stderr.strip().splitlines()
    assert "n_elements = 10000 must be at most 1000" in lines[-1], completed.stderr[-3000:]
    assert not (tmp_path / "out").exists()


@posix_only
def test_sigterm_leaves_no_extracted_copy(ssp, tmp_path, private_temp):
    code = textwrap.dedent("""
        import sys, time
        from flexcosim.ssp import read_system
        system = read_system(sys.argv[1])
        print(system.root, flush=True)
        time.sleep(60)
    """)
    process = subprocess.Popen([sys.executable, "-c", code, str(ssp)], stdout=subprocess.PIPE, text=True)
    try:
        root = Path(process.stdout.readline().strip())
        assert root.is_dir() and (root / "SystemStructure.ssd").is_file()
        process.send_signal(signal.SIGTERM)
        assert process.wait(timeout=30) == -signal.SIGTERM     # it still dies of the signal
    finally:
        if process.poll() is None:
            process.kill()
    assert not root.exists() and root.parent == private_temp


def _signal_flexcosim_run(ssp, tmp_path, private_temp, signum):
    """Start ``flexcosim run``, send ``signum`` once the FMUs step, return (exit code, stderr)."""
    process = subprocess.Popen(
        # the rigid run to 60 s takes tens of seconds of wall time: still stepping when signalled
        [sys.executable, "-m", "flexcosim.cli", "run", str(ssp), "--rigid", "--stop", "60",
         "--out", str(tmp_path / "out")],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        deadline = 120
        while len(list(private_temp.iterdir())) < 3 and deadline > 0:   # the .ssp copy and two FMUs
            threading.Event().wait(0.1)
            deadline -= 0.1
        threading.Event().wait(1.0)           # inside the FMUs' steps
        assert process.poll() is None
        process.send_signal(signum)
        _, err = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            process.kill()
    return process.returncode, err


@posix_only
def test_sigterm_during_flexcosim_run_leaves_nothing_in_temp(ssp, tmp_path, private_temp):
    code, err = _signal_flexcosim_run(ssp, tmp_path, private_temp, signal.SIGTERM)
    assert code == -signal.SIGTERM, err[-3000:]
    assert not list(private_temp.iterdir())       # neither the .ssp copy nor the FMUs' folders


@posix_only
def test_ctrl_c_during_flexcosim_run_is_exit_130_and_leaves_nothing(ssp, tmp_path, private_temp):
    code, err = _signal_flexcosim_run(ssp, tmp_path, private_temp, signal.SIGINT)
    assert code == 130, err[-3000:]
    assert err.replace("\r", "\n").strip().splitlines()[-1] == "flexcosim run: interrupted"
    assert "fmi2Fatal" not in err and "Fatal" not in err
    assert not (tmp_path / "out").exists() and not list(private_temp.iterdir())


# ----------------------------------------------------------------------------- fit databases
def test_the_memory_check_refuses_a_database_before_reading_it(tmp_path, monkeypatch):
    path = tmp_path / "db.csv"
    path.write_text("a,b\n" + "1,2\n" * 100_000, encoding="utf-8")     # 400 kB, 2e5 cells
    monkeypatch.setattr(files, "available_memory_bytes", lambda: 10e6)
    with pytest.raises(InputError, match=r"db.csv: 0 MiB of CSV \(2e\+05 cells\) needs about 0.0 GiB"):
        CsvTable(path)
    monkeypatch.setattr(files, "available_memory_bytes", lambda: 40e6)    # 2e5 x 150 B = 30 MB
    assert len(CsvTable(path)) == 100_000
    assert dataio.BYTES_PER_CELL == 150


FIT_UNDER_A_MEMORY_LIMIT = """
import math, resource, sys
from flexvehicle import files
if sys.argv[2] == "no-check":
    files.available_memory_bytes = lambda: math.inf
from flexvehicle.cli import main
size = next(int(line.split()[1]) * 1024 for line in open("/proc/self/status") if line.startswith("VmSize:"))
resource.setrlimit(resource.RLIMIT_AS, (size + 200 * 2**20, resource.RLIM_INFINITY))
sys.exit(main(["fit", sys.argv[1], "--inputs", "a", "--responses", "b", "--out", "out"]))
"""


@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="Linux only")
@pytest.mark.parametrize("mode, message", [
    ("check", r"needs about 0.\d GiB of memory to fit \(150 bytes per cell\), 0.\d GiB available"),
    ("no-check", "of CSV does not fit in memory"),
])
def test_fit_of_a_database_larger_than_memory_is_exit_2_with_one_line(tmp_path, mode, message):
    path = tmp_path / "big.csv"
    with open(path, "w", encoding="ascii") as handle:   # 12 MB, 6e6 cells: about 0.9 GB to read
        handle.write("a,b,c\n")
        handle.write("1,2,3\n" * 2_000_000)
    completed = subprocess.run([sys.executable, "-c", FIT_UNDER_A_MEMORY_LIMIT, str(path), mode],
                               capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert completed.returncode == 2, completed.stderr[-3000:]
    lines = completed.stderr.strip().splitlines()
    assert len(lines) == 1 and "big.csv" in lines[0], completed.stderr[-3000:]
    assert re.search(message, lines[0]), lines[0]
    assert "MemoryError" not in lines[0] and not (tmp_path / "out").exists()
