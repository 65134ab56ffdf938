"""The in-process CLI runner of the tests (tests/cli_support.py) against the real subprocess.

Each case runs once in a subprocess, as users run it, and once through :func:`run_cli`; the exit
code, standard output and standard error must be identical, byte for byte. The cases cover every
kind of refusal the converted tests rely on: an :class:`InputError` of each command, argparse
errors with the subcommand's usage (``SystemExit`` from argparse), an unknown option, a bad
``--out``, ``--help`` on standard output and the help shown without a subcommand.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import warnings

import pytest

from cli_support import run_cli
from fmu_support import ROOT

FLEXVEHICLE = [sys.executable, "-m", "flexvehicle"]
FLEXCOSIM = [sys.executable, "-m", "flexcosim.cli"]

CASES = {
    "simulate range": (FLEXVEHICLE, ["simulate", "--step", "0", "--out", "out"]),
    "simulate grid": (FLEXVEHICLE, ["simulate", "--stop", "0.3", "--step", "7e-4", "--out", "out"]),
    "simulate scenario file": (FLEXVEHICLE, ["simulate", "--config", "scenario.json", "--out", "out"]),
    "argparse invalid value": (FLEXVEHICLE, ["simulate", "--step", "abc"]),
    "argparse unknown option": (FLEXVEHICLE, ["stability", "--bogus"]),
    "argparse unknown command": (FLEXVEHICLE, ["no-such-command"]),
    "no command": (FLEXVEHICLE, []),
    "subcommand help": (FLEXVEHICLE, ["modes", "--help"]),
    "modes elements": (FLEXVEHICLE, ["modes", "--elements", "5", "--out", "out"]),
    "bad out": (FLEXVEHICLE, ["ase", "--out", "a_file"]),
    "fit missing file": (FLEXVEHICLE, ["fit", "missing.csv", "--inputs", "a", "--responses", "b"]),
    "flexcosim range": (FLEXCOSIM, ["run", "--step", "-1e-3"]),
    "flexcosim parse error": (FLEXCOSIM, ["run", "--stop", "abc"]),
    "flexcosim missing system": (FLEXCOSIM, ["run", "missing.ssp", "--out", "out"]),
}


def _prepare(folder):
    (folder / "a_file").write_text("not a folder")
    (folder / "scenario.json").write_text(json.dumps({"wind_ned_m_s": [1, 2]}), encoding="utf-8")


@pytest.mark.parametrize("case", list(CASES))
def test_in_process_runs_give_the_subprocess_exit_code_and_output(tmp_path, case):
    command, arguments = CASES[case]
    (tmp_path / "sub").mkdir()
    (tmp_path / "in").mkdir()
    _prepare(tmp_path / "sub")
    _prepare(tmp_path / "in")
    environment = {key: value for key, value in os.environ.items() if key != "COLUMNS"}
    expected = subprocess.run([*command, *arguments], capture_output=True, text=True, cwd=tmp_path / "sub",
                              timeout=120, env=environment)
    got = run_cli(command, *arguments, cwd=tmp_path / "in")
    assert expected.returncode != 0 or case == "subcommand help"
    assert got.returncode == expected.returncode
    assert got.stderr == expected.stderr
    assert got.stdout == expected.stdout
    # nothing written in either place, the same
    assert sorted(p.name for p in (tmp_path / "in").iterdir()) == sorted(p.name for p in (tmp_path / "sub").iterdir())


def test_the_runner_restores_the_process_state(tmp_path):
    cwd, environ = os.getcwd(), dict(os.environ)
    handlers = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
    filters = list(warnings.filters)
    got = run_cli(FLEXVEHICLE, "simulate", "--step", "0", "--out", "out", cwd=tmp_path,
                  env={**os.environ, "FLEXVEHICLE_TEST_VARIABLE": "1"})
    assert got.returncode == 2 and got.stdout == ""
    assert got.stderr == "flexvehicle simulate: error: --step 0: must be > 0\n"
    assert os.getcwd() == cwd and dict(os.environ) == environ
    assert (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM)) == handlers
    assert list(warnings.filters) == filters


def test_the_runner_refuses_to_instantiate_an_fmu_in_the_pytest_process(tmp_path, fmu_provider):
    with pytest.raises(AssertionError, match="would instantiate the FMU"):
        run_cli(FLEXCOSIM, "run", fmu_provider.ssp_path(), "--rigid", "--stop", "0.01", "--out", tmp_path / "out",
                cwd=tmp_path)
    assert not (tmp_path / "out").exists()


def test_the_runner_calls_the_console_script_entry_points():
    import tomllib

    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["scripts"]
    assert scripts == {"flexvehicle": "flexvehicle.cli:main", "flexcosim": "flexcosim.cli:main"}


def test_a_run_longer_than_its_timeout_fails_like_subprocess_run(tmp_path, monkeypatch):
    import time

    from flexvehicle.cli import simulate as simulate_command

    def forever(args):
        while True:
            time.sleep(0.01)

    monkeypatch.setattr(simulate_command, "run", forever)
    before = signal.getsignal(signal.SIGALRM)
    start = time.perf_counter()
    with pytest.raises(subprocess.TimeoutExpired):
        run_cli(FLEXVEHICLE, "simulate", "--out", "out", cwd=tmp_path, timeout=0.5)
    assert time.perf_counter() - start < 30
    assert signal.getsignal(signal.SIGALRM) is before and signal.getitimer(signal.ITIMER_REAL) == (0.0, 0.0)
