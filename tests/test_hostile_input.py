"""Hostile input, round two (issue 22): files written outside ``--out``, non-atomic output,
file contents in messages, the lock link; silent wrong results; hangs; tracebacks.

Each test builds the hostile input itself and asserts the refusal (one line, naming what is
wrong), that nothing is written outside the output folder, or that the bound holds in seconds.

Command lines that refuse their input before any work run in this process through
``tests/cli_support.py``'s :func:`run_cli` (the console scripts' entry points, the same exit
code and output as a subprocess; a time limit fails a bound that no longer holds instead of
hanging). In subprocesses: whatever loads an FMU (the FMU reads ``vehicle_file``), the Ctrl-C
of a parallel sweep (a process group), and FMU snippets (tests/fmu_support.py).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

import pytest

from cli_support import run_cli
from flexcosim.ssp import read_system
from flexvehicle import limits, output, vehicle
from flexvehicle.errors import InputError
from flexvehicle.output import MARKER, atomic_output_dir

ASIDE, JOURNAL = ".flexvehicle-replacing", ".flexvehicle-replacing.json"   # flexvehicle.output's

FLEXCOSIM = [sys.executable, "-m", "flexcosim.cli"]
FLEXVEHICLE = [sys.executable, "-m", "flexvehicle"]
SECRET = "tok-3f9a1c77e0b2-SECRET"


def run(command, *args, cwd, timeout=300, env=None):
    return subprocess.run([*command, *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          timeout=timeout, env=env)


def error_line(completed) -> str:
    lines = [line for line in completed.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, completed.stderr
    return lines[0]


@pytest.fixture(scope="module")
def ssp(fmu_provider):
    return fmu_provider.ssp_path()


@pytest.fixture(autouse=True)
def private_temp(tmp_path, monkeypatch):
    folder = tmp_path / "temp"
    folder.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(folder))
    monkeypatch.setenv("TMPDIR", str(folder))
    return folder


def craft(ssp: Path, destination: Path, edits=(), members=None) -> Path:
    """A copy of ``ssp`` with text edits of its SSD (each ``old`` must occur) and extra members."""
    with zipfile.ZipFile(ssp) as source:
        contents = {name: source.read(name) for name in source.namelist()}
    text = contents["SystemStructure.ssd"].decode("utf-8")
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new)
    contents["SystemStructure.ssd"] = text.encode("utf-8")
    contents.update(members or {})
    with zipfile.ZipFile(destination, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in contents.items():
            archive.writestr(name, data)
    return destination


# ============================================================================ 1.1 names of runs
@pytest.mark.parametrize("name", ["/tmp/x/precious", "../../x", "a\\b", "..", "tab&#9;here", "nl&#10;x", "x" * 101, ""])
def test_run_names_that_are_not_plain_labels_are_refused(ssp, tmp_path, name):
    crafted = craft(ssp, tmp_path / "bad.ssp", edits=[('<fv:Run name="rigid"', f'<fv:Run name="{name}"')])
    with pytest.raises(InputError) as caught:
        read_system(crafted)
    message = str(caught.value)
    assert "run" in message and "\n" not in message and len(message) < 400, message


@pytest.mark.parametrize("name", ["../../precious", "/tmp/abs/precious", "y" * 300])
def test_system_names_that_are_not_plain_labels_are_refused(ssp, tmp_path, name):
    crafted = craft(ssp, tmp_path / "bad.ssp", edits=[('version="1.0" name="VehicleA"',
                                                        f'version="1.0" name="{name}"')])
    with pytest.raises(InputError, match="system name"):
        read_system(crafted)


def test_flexcosim_run_writes_nothing_outside_out_for_a_hostile_run_name(ssp, tmp_path):
    outside = tmp_path / "x"
    outside.mkdir()
    name = str(outside / "precious")
    crafted = craft(ssp, tmp_path / "bad.ssp", edits=[('<fv:Run name="rigid"', f'<fv:Run name="{name}"')])
    completed = run_cli(FLEXCOSIM, "run", crafted, "--stop", "0.01", "--out", tmp_path / "out", cwd=tmp_path)
    assert completed.returncode == 2, completed.stderr
    assert "run name" in error_line(completed) and "Traceback" not in completed.stderr
    assert list(outside.iterdir()) == [] and not (tmp_path / "out").exists()


def test_staged_files_stay_in_the_staging_folder(tmp_path):
    assert limits.staged_file(tmp_path, "rigid.csv") == tmp_path / "rigid.csv"
    for name in ("../x.csv", "/tmp/x.csv", "a/b.csv", "..csv", "x\x00.csv"):
        with pytest.raises(InputError):
            limits.staged_file(tmp_path, name)


# ============================================================================ 1.2 --out . recoverable
def _old_results(folder: Path, n: int = 50) -> dict[str, str]:
    with atomic_output_dir(folder, replace_all=True) as staging:
        for k in range(n):
            (staging / f"old{k}.txt").write_text(f"old {k}")
        (staging / "sub").mkdir()
        (staging / "sub" / "inner.txt").write_text("old inner")
    return _contents(folder)


def _contents(folder: Path) -> dict[str, str]:
    return {p.relative_to(folder).as_posix(): p.read_text() for p in sorted(folder.rglob("*")) if p.is_file()
            and p.name != MARKER}


class _Interrupt(BaseException):
    pass


def _interrupt_after(monkeypatch, calls: int):
    """Make the ``calls``-th os.replace/unlink/rmtree of the output module raise (a Ctrl-C there)."""
    count = {"n": 0}

    def counting(function):
        def wrapper(*args, **kwargs):
            count["n"] += 1
            if count["n"] == calls:
                raise _Interrupt()
            return function(*args, **kwargs)
        return wrapper

    for module, name in ((output.os, "replace"), (output.os, "unlink"), (output.shutil, "rmtree")):
        monkeypatch.setattr(module, name, counting(getattr(module, name)))
    return count


@pytest.mark.parametrize("calls", [1, 3, 20, 45, 52, 55])
def test_out_dot_interrupted_while_replacing_keeps_the_old_results_whole(tmp_path, monkeypatch, calls):
    here = tmp_path / "here"
    before = _old_results(here)
    monkeypatch.chdir(here)
    count = _interrupt_after(monkeypatch, calls)
    with pytest.raises(_Interrupt):
        with atomic_output_dir(".", replace_all=True) as staging:
            for k in range(5):
                (staging / f"new{k}.txt").write_text(f"new {k}")
    monkeypatch.undo()
    assert count["n"] >= calls
    after = _contents(here)
    assert after == before and (here / MARKER).is_file(), sorted(after)
    assert not (here / ASIDE).exists() and not (here / JOURNAL).exists()


@pytest.mark.parametrize("calls", [3, 40, 53, 56, 58])
def test_out_dot_killed_while_replacing_is_finished_or_undone_by_the_next_run(tmp_path, monkeypatch, calls):
    """A kill (no clean-up at all) at any point: the folder is one whole run after the recovery."""
    here = tmp_path / "here"
    before = _old_results(here)
    monkeypatch.chdir(here)
    new = {f"new{k}.txt": f"new {k}" for k in range(5)}
    _interrupt_after(monkeypatch, calls)
    recover_replacement = output.recover_replacement
    monkeypatch.setattr(output, "recover_replacement", lambda destination: None)  # killed: nothing runs
    try:
        with atomic_output_dir(".", replace_all=True) as staging:
            for name, text in new.items():
                (staging / name).write_text(text)
    except _Interrupt:
        pass
    monkeypatch.setattr(output.os, "replace", os.replace)
    monkeypatch.setattr(output.os, "unlink", os.unlink)
    monkeypatch.setattr(output.shutil, "rmtree", __import__("shutil").rmtree)
    monkeypatch.setattr(output, "recover_replacement", recover_replacement)
    output.check_output_dir(here)   # still an output folder, not "files that no run wrote"
    recover_replacement(here)
    assert _contents(here) in (before, new), sorted(_contents(here))
    assert (here / MARKER).is_file() and not (here / ASIDE).exists() and not (here / JOURNAL).exists()
    with atomic_output_dir(".", replace_all=True) as staging:   # and the next run replaces it
        (staging / "next.txt").write_text("next")
    assert _contents(here) == {"next.txt": "next"}


# ============================================================================ 1.3 contents in messages
def _credentials(tmp_path: Path) -> Path:
    path = tmp_path / "credentials.json"
    path.write_text(json.dumps({"token": SECRET, "name": SECRET * 10, "length_m": SECRET}), encoding="utf-8")
    return path


def test_a_credentials_file_read_as_a_vehicle_file_is_not_printed(tmp_path):
    path = _credentials(tmp_path)
    with pytest.raises(InputError) as caught:
        vehicle.load_vehicle(path)
    assert "token" in str(caught.value) and SECRET[:6] not in str(caught.value)
    data = json.loads(vehicle.VEHICLE_A_PATH.read_text())
    for hostile in ({**data, "token": SECRET}, {"name": SECRET, "length_m": SECRET}, [SECRET], SECRET):
        with pytest.raises(InputError) as caught:   # not (yet) recognized as a vehicle file
            vehicle.vehicle_from_dict(hostile)
        assert SECRET[:6] not in str(caught.value), str(caught.value)
    with pytest.raises(InputError, match='length_m\' = "ten"'):   # a vehicle file: its values are shown
        vehicle.vehicle_from_dict({**data, "length_m": "ten"})


def test_files_of_other_kinds_are_not_printed_by_the_other_readers(tmp_path):
    """Before a file is recognized as its kind (a thrust curve's header, a vehicle file's keys)
    no string of it is printed; after that a cell is shown (cut), e.g. ``time 'abc'``."""
    from flexvehicle.aero import AeroModel
    from flexvehicle.ganam.dataio import CsvTable
    from flexvehicle.simulate import load_scenario
    from flexvehicle.thrust import ThrustCurve

    cases = [
        ("s.json", json.dumps({"duration_s": SECRET}), load_scenario),
        ("s2.json", json.dumps({"name": [SECRET]}), load_scenario),
        ("a.json", json.dumps({"format": SECRET}), AeroModel.from_json),
        ("t.csv", f"{SECRET},{SECRET}\n1,2\n", ThrustCurve.from_file),
        ("t.eng", f"M 1 {SECRET} 0 1 2 X\n0 1\n", ThrustCurve.from_file),
    ]
    for name, text, reader in cases:
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        with pytest.raises(InputError) as caught:
            reader(path)
        assert SECRET[:6] not in str(caught.value), (name, str(caught.value))
    table = tmp_path / "db.csv"
    table.write_text(f"alpha,[{SECRET * 3}]]\n1,1\n0.1,2\n", encoding="utf-8")
    with pytest.raises(InputError) as caught:   # a header cell that is no column name
        CsvTable(table)
    assert SECRET * 2 not in str(caught.value) and "line 1" in str(caught.value)


def test_flexcosim_vehicle_file_param_on_a_credentials_file_does_not_print_it(ssp, tmp_path):
    path = _credentials(tmp_path)
    completed = run(FLEXCOSIM, "run", ssp, "--rigid", "--stop", "0.01", "--param",   # the FMU reads it: subprocess
                    f"FlexibleVehicle.vehicle_file={path}", "--out", tmp_path / "out", cwd=tmp_path)
    assert completed.returncode == 2, completed.stderr
    assert SECRET[:6] not in completed.stderr + completed.stdout, completed.stderr
    assert "token" in error_line(completed)


# ============================================================================ 1.4 the lock file
@pytest.mark.skipif(not hasattr(os, "O_NOFOLLOW"), reason="POSIX only")
def test_a_planted_lock_link_does_not_create_its_target(tmp_path):
    target = tmp_path / "elsewhere" / "created-by-the-run"
    target.parent.mkdir()
    (tmp_path / ".out.lock").symlink_to(target)
    with pytest.raises(InputError, match="lock file .* symbolic link"):
        with atomic_output_dir(tmp_path / "out", replace_all=True) as staging:
            (staging / "a.txt").write_text("1")
    assert not os.path.lexists(target) and not (tmp_path / "out").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == [".out.lock", "elsewhere", "temp"]


# ============================================================================ 3. silent wrong results
def _int_variable(kind="Integer"):
    from types import SimpleNamespace
    return SimpleNamespace(type=kind)


@pytest.mark.parametrize("value", [4294967297, "4294967297", "2147483648", "-2147483649", "1" * 400, 2**40 + 1])
def test_integers_outside_32_bits_are_refused_not_wrapped(value):
    from flexcosim.component import coerce_value

    with pytest.raises(InputError, match="32-bit"):
        coerce_value(_int_variable(), value, "FlexibleVehicle.n_bending_modes")
    assert coerce_value(_int_variable(), "2147483647", "x") == 2**31 - 1


@pytest.mark.parametrize("value, message", [("nan", "finite"), ("inf", "finite"), ("-inf", "finite"),
                                            ("1e308", "beyond the limit"), ("1" * 400, "finite")])
def test_non_finite_and_absurd_reals_are_refused_by_the_master(value, message):
    from flexcosim.component import coerce_value

    with pytest.raises(InputError, match=message):
        coerce_value(_int_variable("Real"), value, "FlexibleVehicle.wind_north")


@pytest.mark.parametrize("parameter, message", [
    ("FlexibleVehicle.n_bending_modes=4294967297", "32-bit range"),
    ("FlexibleVehicle.wind_north=nan", "must be a finite number"),
    ("ThrustAtmosphere.thrust_scale=1e308", "beyond the limit"),
])
def test_flexcosim_refuses_wrapping_non_finite_and_absurd_params(ssp, tmp_path, parameter, message):
    completed = run_cli(FLEXCOSIM, "run", ssp, "--rigid", "--stop", "0.01", "--param", parameter,
                    "--out", tmp_path / "out", cwd=tmp_path)
    assert completed.returncode == 2, completed.stderr
    assert message in error_line(completed) and not (tmp_path / "out").exists()


def test_an_ssv_with_an_integer_outside_32_bits_is_refused_on_reading(ssp, tmp_path):
    """A guard: an .ssv Integer is an xs:int (the schema refuses 2^32 + 1); --param is the master's."""
    with zipfile.ZipFile(ssp) as archive:
        ssv = archive.read("VehicleA_rigid.ssv").decode()
    assert "<ssv:Parameters>" in ssv
    ssv = ssv.replace("<ssv:Parameters>", '<ssv:Parameters><ssv:Parameter name="n_bending_modes">'
                      '<ssv:Integer value="4294967297"/></ssv:Parameter>', 1)
    crafted = craft(ssp, tmp_path / "wrap.ssp", members={"VehicleA_rigid.ssv": ssv.encode()})
    with pytest.raises(InputError, match="4294967297"):   # the schema's xs:int, before the master's check
        read_system(crafted)


def test_thrust_scale_is_bounded():
    from flexvehicle.thrust import vehicle_a_motor

    with pytest.raises(InputError, match=r"thrust_scale = 1e\+308 must be within \[0, 100\]"):
        vehicle_a_motor().with_options(thrust_scale=1e308)


def test_an_aero_model_with_duplicate_inputs_is_refused(tmp_path):
    from flexvehicle.aero import AeroModel
    from flexvehicle.ganam.model import GanamModel

    content = AeroModel.from_json(vehicle.VEHICLE_A_PATH.parent / "vehicle_a_aero.json").to_dict() \
        if (vehicle.VEHICLE_A_PATH.parent / "vehicle_a_aero.json").exists() else None
    model = {"response": "CN", "inputs": ["alpha", "alpha", "mach"], "terms": [[1, 0, 0]], "coefficients": [1.0]}
    with pytest.raises(InputError, match="given twice"):
        GanamModel.from_dict(model)
    with pytest.raises(InputError, match="alpha given twice"):
        GanamModel("CN", ["alpha", "alpha", "mach"], [(1, 0, 0)], [1.0])
    del content


@pytest.mark.parametrize("thrust, ok", [(-1e9, False), (-1.0, False), (2e9, False), (0.0, True), (9e4, True)])
def test_the_vehicle_refuses_negative_or_absurd_thrust(thrust, ok):
    from flexvehicle import dynamics

    inputs = dynamics.FlightInputs(thrust, True, 1.1, 336.0, 0.0, 0.0, 0.0)
    if ok:
        dynamics.check_inputs(inputs)
    else:
        with pytest.raises(InputError, match="thrust"):
            dynamics.check_inputs(inputs)


@pytest.mark.parametrize("digits", [400, 5000])
def test_json_integers_of_hundreds_of_digits_name_the_file(tmp_path, digits):
    from flexvehicle.aero import AeroModel
    from flexvehicle.simulate import load_scenario

    data = json.loads(vehicle.VEHICLE_A_PATH.read_text())
    for name, content, reader in (("v.json", {**data, "length_m": "@"}, vehicle.load_vehicle),
                                  ("s.json", {"duration_s": "@"}, load_scenario),
                                  ("a.json", {"format": "@"}, AeroModel.from_json)):
        path = tmp_path / name
        path.write_text(json.dumps(content).replace('"@"', "7" * digits), encoding="utf-8")
        with pytest.raises(InputError) as caught:
            reader(path)
        assert name in str(caught.value) and f"{digits} digits" in str(caught.value), str(caught.value)


def test_fit_of_values_that_overflow_is_one_line(tmp_path):
    rows = "\n".join(f"{a / 20 - 1},{1e308 * (a / 20 - 1)}" for a in range(41))
    (tmp_path / "big.csv").write_text("alpha,cn\n" + rows + "\n", encoding="utf-8")
    completed = run_cli(FLEXVEHICLE, "fit", "big.csv", "--responses", "cn", "--inputs", "alpha", "--out", "fit",
                    cwd=tmp_path)
    assert completed.returncode == 2, completed.stderr
    assert "overflowed double precision" in error_line(completed) and not (tmp_path / "fit").exists()


VEHICLE_FMU_THRUST = """
driver = FmuDriver(ARGS["fmu"], "v")
driver.initialize(0.0, parameters=ARGS.get("parameters", {}), inputs={"air_density": 1.1, "speed_of_sound": 336.4})
results = {}
for thrust in ARGS["thrusts"]:
    driver.set("thrust", thrust)
    results[str(thrust)] = driver.do_step(0.0, 1e-3)
emit({"steps": results, "messages": [m[2] for m in driver.messages], "statuses": [m[0] for m in driver.messages]})
driver.close()
"""


def test_the_vehicle_fmu_discards_a_step_with_negative_thrust(fmu_provider):
    from fmu_support import FMI_DISCARD, FMI_FATAL, run_snippet

    result = run_snippet(VEHICLE_FMU_THRUST, {"fmu": str(fmu_provider.path("FlexibleVehicle")),
                                              "thrusts": [-1e9, 9e4]})
    assert result["steps"]["-1000000000.0"] == FMI_DISCARD
    assert any("input thrust = -1e+09 N must be within [0, 1e+09] N" in m for m in result["messages"])
    assert result["steps"]["90000.0"] != FMI_DISCARD and FMI_FATAL not in result["statuses"]


def test_the_vehicle_fmu_names_a_vehicle_file_with_a_400_digit_integer(fmu_provider, tmp_path):
    from fmu_support import FMI_FATAL, run_snippet

    data = json.loads(vehicle.VEHICLE_A_PATH.read_text())
    path = tmp_path / "long.json"
    path.write_text(json.dumps({**data, "length_m": "@"}).replace('"@"', "9" * 400), encoding="utf-8")
    result = run_snippet(VEHICLE_FMU_THRUST, {"fmu": str(fmu_provider.path("FlexibleVehicle")), "thrusts": [0.0],
                                              "parameters": {"vehicle_file": str(path)}})
    assert any("long.json" in m and "400 digits" in m for m in result["messages"]), result["messages"]
    assert not any("internal error" in m for m in result["messages"]) and FMI_FATAL not in result["statuses"]


# ============================================================================ 2. hangs and exhaustion
@pytest.mark.parametrize("arguments", [("--step", "1e-300"), ("--step", "5e-324"), ("--stop", "1e308"),
                                       ("--output-interval", "1e308")])
def test_flexcosim_step_counts_are_bounded(ssp, tmp_path, arguments):
    completed = run_cli(FLEXCOSIM, "run", ssp, "--rigid", *arguments, "--out", tmp_path / "out", cwd=tmp_path,
                    timeout=120)
    assert completed.returncode == 2, completed.stderr
    assert "a run takes at most 1e+07 steps" in error_line(completed)


def test_an_ssd_base_step_of_1e_300_is_refused(ssp, tmp_path):
    crafted = craft(ssp, tmp_path / "tiny.ssp", edits=[('baseStepSize="0.001"', 'baseStepSize="1e-300"')])
    completed = run_cli(FLEXCOSIM, "run", crafted, "--rigid", "--out", tmp_path / "out", cwd=tmp_path, timeout=120)
    assert completed.returncode == 2 and "steps" in error_line(completed), completed.stderr
    from flexcosim.master import time_grid
    with pytest.raises(InputError, match="at most 1e\\+07 steps"):
        time_grid(0.0, 10.0, 1e-300)


@pytest.mark.parametrize("arguments, message", [
    (("simulate", "--stop", "1e308"), "a run takes at most"),
    (("simulate", "--output-interval", "1e308"), "a run takes at most"),
    (("ase", "--communication-step", "1e-300", "--stations", "0"), "steps per sample period"),
    (("ase", "--sample-period", "1e-300", "--stations", "0"), "sample_period_s = 1e-300 s must be at least 1e-06 s"),
])
def test_flexvehicle_steps_and_sample_periods_are_bounded(tmp_path, arguments, message):
    completed = run_cli(FLEXVEHICLE, *arguments, "--out", tmp_path / "out", cwd=tmp_path, timeout=120)
    assert completed.returncode == 2, completed.stderr
    assert message in error_line(completed) and "Traceback" not in completed.stderr


def test_long_names_are_refused_on_loading(ssp, tmp_path):
    from flexvehicle.simulate import load_scenario

    data = json.loads(vehicle.VEHICLE_A_PATH.read_text())
    path = tmp_path / "v.json"
    path.write_text(json.dumps({**data, "name": "n" * 10_000_000}), encoding="utf-8")
    with pytest.raises(InputError, match="10000000 characters, more than the limit of 100"):
        vehicle.load_vehicle(path)
    with pytest.raises(InputError, match="description': 5000 characters, more than the limit of 4096"):
        vehicle.vehicle_from_dict({**data, "description": "d" * 5000})
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"name": "s" * 200_000}), encoding="utf-8")
    with pytest.raises(InputError, match="200000 characters"):
        load_scenario(path)
    crafted = craft(ssp, tmp_path / "long.ssp", edits=[('version="1.0" name="VehicleA"',
                                                         f'version="1.0" name="{"x" * 1_000_000}"')])
    with pytest.raises(InputError, match="system name: 1000000 characters"):
        read_system(crafted)


def test_files_are_read_without_blocking(tmp_path, monkeypatch):
    """/proc/kmsg is a "regular" file that blocks: every read must be non-blocking (EAGAIN)."""
    from flexvehicle import files

    path = tmp_path / "v.json"
    path.write_text("{}", encoding="utf-8")
    blocking = []
    real_read = os.read

    def read(descriptor, size):
        blocking.append(os.get_blocking(descriptor))
        return real_read(descriptor, size)

    monkeypatch.setattr(files.os, "read", read)
    files.read_bytes(path, "x", 100)
    assert blocking and not any(blocking)

    def would_block(descriptor, size):
        raise BlockingIOError(11, "Resource temporarily unavailable")

    monkeypatch.setattr(files.os, "read", would_block)
    with pytest.raises(InputError, match="cannot be read without waiting"):
        files.read_bytes(path, "vehicle file 'kmsg'", 100)


def test_an_ssd_folder_reads_only_the_files_it_references(ssp, tmp_path, monkeypatch):
    folder = tmp_path / "folder"
    with zipfile.ZipFile(ssp) as archive:
        archive.extractall(folder)
    sparse = tmp_path / "sparse.bin"
    with open(sparse, "wb") as handle:
        handle.truncate(2 * 1024**3)               # 2 GiB, no disk used
    (folder / "unused.ssv").symlink_to(sparse)
    (folder / "other.ssd").symlink_to(sparse)
    real_write = zipfile.ZipFile.write

    def write(self, filename, *args, **kwargs):
        assert Path(filename).name not in ("unused.ssv", "other.ssd"), f"{filename} was read"
        return real_write(self, filename, *args, **kwargs)

    monkeypatch.setattr(zipfile.ZipFile, "write", write)
    with read_system(folder) as system:
        assert set(system.runs) == {"rigid", "elastic"}
    # a referenced parameter set that is a link to such a file: refused by size, unread
    (folder / "VehicleA_rigid.ssv").unlink()
    (folder / "VehicleA_rigid.ssv").symlink_to(sparse)
    with pytest.raises(InputError, match="larger than the limit|outside the system folder"):
        read_system(folder)


def _zip(path: Path, members: dict) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in members.items():
            archive.writestr(name, data)
    return path


def test_an_fmu_of_many_1_mib_members_is_refused_by_its_total_ratio(tmp_path):
    from flexcosim.component import check_fmu_archive

    members = {f"resources/zeros{k}.bin": bytes(1024 * 1024) for k in range(20)}
    fmu = _zip(tmp_path / "bomb.fmu", {"modelDescription.xml": b"<fmiModelDescription/>", **members})
    assert fmu.stat().st_size < 40 * 20 * 1024                # each member alone: ratio ~1000 at 1 MiB
    with pytest.raises(InputError, match="expand more than 100 times in all"):
        check_fmu_archive(fmu)


def test_an_ssp_of_many_1_mib_members_is_refused_by_its_total_ratio(ssp, tmp_path, monkeypatch):
    from flexcosim import ssp as ssp_module

    with zipfile.ZipFile(ssp) as archive:
        ssd = archive.read("SystemStructure.ssd").decode()
    names = [f"p{k}.ssv" for k in range(12)]
    bindings = "".join(f'<ssd:ParameterBinding source="{name}"/>' for name in names)
    members = {name: b" " * (1024 * 1024) for name in names}
    members.update({"resources/FlexibleVehicle.fmu": b"x", "resources/ThrustAtmosphere.fmu": b"x"})
    assert "</ssd:ParameterBindings>" in ssd
    crafted = craft(ssp, tmp_path / "many.ssp", edits=[("</ssd:ParameterBindings>", bindings + "</ssd:ParameterBindings>")],
                    members=members)
    with pytest.raises(InputError, match="expand more than 100 times in all"):
        read_system(crafted)


def test_model_descriptions_are_bounded_in_size_and_variables(tmp_path, monkeypatch):
    from flexcosim import component
    from flexcosim.component import check_fmu_archive

    variables = b"".join(b'<ScalarVariable name="v%d" valueReference="%d"><Real/></ScalarVariable>' % (k, k)
                         for k in range(60_000))
    fmu = _zip(tmp_path / "wide.fmu", {"modelDescription.xml": b"<fmiModelDescription><ModelVariables>"
                                       + variables + b"</ModelVariables></fmiModelDescription>"})
    with pytest.raises(InputError, match="60000 variables, more than the limit of 50000"):
        check_fmu_archive(fmu)
    monkeypatch.setattr(component, "MAX_MODEL_DESCRIPTION_BYTES", 1024 * 1024)
    with pytest.raises(InputError, match="modelDescription.xml is .* more than the limit|larger than the limit"):
        check_fmu_archive(fmu)


def test_fit_refuses_overlong_lines_and_samples_the_whole_file(tmp_path, monkeypatch):
    from flexvehicle import files
    from flexvehicle.ganam import dataio

    long_line = tmp_path / "long.csv"
    with open(long_line, "w", encoding="utf-8") as handle:
        handle.write("alpha,cn\n" + "1" * (2 * 1024 * 1024) + "\n")
    with pytest.raises(InputError, match="line 2 is longer than the limit of 1048576 characters"):
        dataio.CsvTable(long_line)
    dense = tmp_path / "dense.csv"            # a first line of 70 kB hides the dense rows after it
    with open(dense, "w", encoding="utf-8") as handle:
        handle.write("# " + "x" * 70_000 + "\nalpha,cn\n" + "1,2\n" * 500_000)
    monkeypatch.setattr(files, "available_memory_bytes", lambda: 50e6)   # 1e6 cells need 150 MB
    with pytest.raises(InputError, match="needs about .* GiB of memory"):
        dataio.CsvTable(dense)


@pytest.mark.parametrize("options, message", [
    ({"max_order": 100000}, "max_order must be at most 30"),
    ({"max_order": 3, "include": ["alpha^99999999"]}, "above the limit of 30"),
    ({"max_order": 25}, "more than 2000 candidate terms"),
])
def test_candidate_counts_are_bounded_before_anything_is_built(options, message):
    from flexvehicle.ganam.candidates import candidate_exponents

    with pytest.raises(InputError, match=message):
        candidate_exponents(("alpha", "beta", "mach"), options["max_order"], None,
                            tuple(options.get("include", ())))
    assert len(candidate_exponents(("alpha",), 30)) == 31


# ============================================================================ 5. one line, never a traceback
@pytest.mark.parametrize("out, message", [
    ("/proc/x", "cannot write in /proc"),
    ("/sys/kernel/x", "cannot write in /sys/kernel"),
    ("/dev/null", "exists and is a character device, not a folder"),
    ("a" * 300, "a folder name is longer than 200 bytes"),
])
def test_out_that_cannot_be_written_is_one_line(ssp, tmp_path, out, message):
    if out.startswith("/sys") and not os.path.isdir("/sys/kernel"):
        pytest.skip("no /sys")
    completed = run_cli(FLEXCOSIM, "run", ssp, "--rigid", "--stop", "0.01", "--out", out, cwd=tmp_path)
    assert completed.returncode == 2, completed.stderr
    assert message in error_line(completed) and "Traceback" not in completed.stderr


def test_an_immutable_out_folder_is_one_line(tmp_path):
    folder = tmp_path / "immutable"
    folder.mkdir()
    if subprocess.run(["chattr", "+i", str(folder)], capture_output=True).returncode != 0:
        pytest.skip("chattr +i not permitted here")
    try:
        completed = run_cli(FLEXVEHICLE, "modes", "--modes", "1", "--out", folder, cwd=tmp_path)
    finally:
        subprocess.run(["chattr", "-i", str(folder)], capture_output=True)
    assert completed.returncode == 2, completed.stderr
    assert "cannot be written" in error_line(completed)


def test_a_10000_character_source_is_one_line(ssp, tmp_path):
    crafted = craft(ssp, tmp_path / "long.ssp", edits=[('source="resources/FlexibleVehicle.fmu"',
                                                         f'source="{"a" * 10000}.fmu"')])
    completed = run_cli(FLEXCOSIM, "run", crafted, "--stop", "0.01", "--out", tmp_path / "out", cwd=tmp_path)
    assert completed.returncode == 2, completed.stderr
    line = error_line(completed)
    assert "10004 characters, more than the limit of 1024" in line and len(line) < 400


def test_a_stop_before_the_start_time_names_the_given_value(ssp, tmp_path):
    crafted = craft(ssp, tmp_path / "late.ssp", edits=[('startTime="0.0" stopTime="10.0"',
                                                         'startTime="20.0" stopTime="30.0"')])
    completed = run_cli(FLEXCOSIM, "run", crafted, "--stop", "0.01", "--out", tmp_path / "out", cwd=tmp_path)
    assert completed.returncode == 2
    line = error_line(completed)
    assert "--stop 0.01 s is not after the system's start time 20 s" in line and "-19.99" not in line


@pytest.mark.parametrize("version", ["1.0", "3.0"])
def test_fmi_1_and_3_fmus_are_named_as_such(fmu_provider, tmp_path, version):
    from flexcosim.component import FmuModel

    source = fmu_provider.path("FlexibleVehicle")
    with zipfile.ZipFile(source) as archive:
        members = {name: archive.read(name) for name in archive.namelist()}
    members["modelDescription.xml"] = members["modelDescription.xml"].replace(
        b'fmiVersion="2.0"', f'fmiVersion="{version}"'.encode())
    fmu = _zip(tmp_path / "other.fmu", members)
    with pytest.raises(InputError, match=f"is an FMI '{version}' FMU; flexcosim runs FMI 2.0"):
        FmuModel(fmu)


def test_a_system_with_two_vehicles_is_refused_before_the_run(ssp, tmp_path):
    import re

    with zipfile.ZipFile(ssp) as archive:
        ssd = archive.read("SystemStructure.ssd").decode()
    component = re.search(r'<ssd:Component name="FlexibleVehicle".*?</ssd:Component>', ssd, re.S).group(0)
    second = re.sub(r"<ssd:ParameterBindings>.*?</ssd:ParameterBindings>", "",
                    component.replace('name="FlexibleVehicle"', 'name="Second"', 1), flags=re.S)
    crafted = craft(ssp, tmp_path / "two.ssp", edits=[(component, component + second)])
    completed = run_cli(FLEXCOSIM, "run", crafted, "--rigid", "--stop", "0.05", "--out", tmp_path / "out",
                    cwd=tmp_path)
    assert completed.returncode == 2, completed.stderr
    assert "2 components have the flight outputs (FlexibleVehicle, Second)" in error_line(completed)
    assert "rigid" not in completed.stderr.split("error:")[0]      # no progress bar: refused before the run


def test_no_rk4_sub_step_is_longer_than_the_internal_step():
    from flexvehicle.integrate import substep_count

    assert substep_count(1e-3, 2.5e-4) == 4                      # scenario A: exact, unchanged
    assert substep_count(1.4e-3, 1e-3) == 2                      # was 1 sub-step of 1.4 ms
    assert substep_count(1e-3, 1e-2) == 1
    assert substep_count(0.1, 0.1 / 3) == 3                      # a ratio of 3 up to round-off
    for interval, step in ((1.4e-3, 1e-3), (7e-3, 2.5e-4), (1e-3, 3e-4)):
        assert interval / substep_count(interval, step) <= step * (1 + 1e-9)


@pytest.mark.skipif(not hasattr(os, "killpg"), reason="POSIX process groups")
def test_ctrl_c_on_a_parallel_stability_sweep_is_one_line(tmp_path):
    """Ctrl-C reaches the whole process group: the workers ignore it and are ended by the parent
    (a KeyboardInterrupt in each worker sometimes added an "Exception ignored in
    threading._shutdown" traceback)."""
    import signal
    import time

    # without the time-domain method table 9 takes a second; the boundary sweep is the parallel part
    process = subprocess.Popen([*FLEXVEHICLE, "stability", "--workers", "2", "--methods", "quasi-static,eigen",
                                "--out", str(tmp_path / "out")],
                               cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               start_new_session=True)
    started = []
    for line in process.stderr:                       # the workers are busy with the sweep once it
        started.append(line)                          # has made progress
        if line.startswith("divergence boundary") and "%" in line and not line.split()[2].startswith("0%"):
            break
    time.sleep(0.2)
    os.killpg(process.pid, signal.SIGINT)
    _, rest = process.communicate(timeout=120)
    stderr = "".join(started) + rest
    assert process.returncode == 130, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert lines[-1] == "flexvehicle stability: interrupted", stderr
    assert "Traceback" not in stderr and "Exception ignored" not in stderr, stderr
    assert all("%" in line for line in lines[:-1]), stderr          # only progress lines before it
    assert not (tmp_path / "out").exists()


def test_each_fmu_is_extracted_once_and_the_extractions_are_capped_in_all(fmu_provider, monkeypatch):
    """Each component extracted its FMU: four components of one FMU extracted four times the
    limit. Now the components of one FMU share one extraction while any is open, and the FMUs
    extracted at once are capped in all."""
    from flexcosim import component
    from flexcosim.component import FmuComponent, FmuModel

    atmosphere = FmuModel(fmu_provider.path("ThrustAtmosphere"))
    autopilot = FmuModel(fmu_provider.path("Autopilot"))
    size = component._archive_size(atmosphere.path)
    four = [FmuComponent(atmosphere, f"once{k}") for k in range(4)]
    try:
        assert len({c.unzip_dir for c in four}) == 1            # one folder for the four
        assert component._EXTRACTED_TOTAL == size
        four[0].close()
        assert Path(four[1].unzip_dir).is_dir()                 # the others still use it
        assert four[1].get_value("thrust") == four[2].get_value("thrust")
    finally:
        for c in four:
            c.close()
    assert not Path(four[0].unzip_dir).exists() and component._EXTRACTED_TOTAL == 0
    monkeypatch.setattr(component, "MAX_FMU_EXTRACTED_BYTES", size + component._archive_size(autopilot.path) // 2)
    first = FmuComponent(atmosphere, "cap1")
    try:
        FmuComponent(atmosphere, "cap2").close()               # the same FMU: no new extraction
        with pytest.raises(InputError, match="more than .* MiB"):
            FmuComponent(autopilot, "cap3")
    finally:
        first.close()
    FmuComponent(autopilot, "cap4").close()                   # the budget is given back on close
    assert component._EXTRACTED_TOTAL == 0
