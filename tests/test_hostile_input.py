"""Hostile input, round two (issue 22): files written outside ``--out``, non-atomic output,
file contents in messages, the lock link; silent wrong results; hangs; tracebacks.

Each test builds the hostile input itself and asserts the refusal (one line, naming what is
wrong), that nothing is written outside the output folder, or that the bound holds in seconds.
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
    completed = run(FLEXCOSIM, "run", crafted, "--stop", "0.01", "--out", tmp_path / "out", cwd=tmp_path)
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
    table.write_text(f"alpha,cn\n{SECRET},1\n0.1,2\n", encoding="utf-8")
    with pytest.raises(InputError) as caught:
        CsvTable(table).column("alpha")
    assert SECRET[:6] not in str(caught.value) and "line 2" in str(caught.value)


def test_flexcosim_vehicle_file_param_on_a_credentials_file_does_not_print_it(ssp, tmp_path):
    path = _credentials(tmp_path)
    completed = run(FLEXCOSIM, "run", ssp, "--rigid", "--stop", "0.01", "--param",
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
