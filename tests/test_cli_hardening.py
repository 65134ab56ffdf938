"""The error contract of every command line, as users meet it (issue 12): one line, exit 2,
nothing written; Ctrl-C and SIGTERM; an output folder holds the results of one run; times on
the grid.

Refusals of a command that fails fast (bad options, scenario files, ``--out``, time grids, the
master's own ``--param`` checks) run in this process through ``tests/cli_support.py``'s
:func:`run_cli`, which calls the console scripts' entry points and gives the same exit code and
output as a subprocess (checked in tests/test_cli_support.py): a subprocess costs 0.5-0.8 s of
start-up per call. In subprocesses, as users run them: the signal tests (SIGINT, SIGTERM and
the exit status they leave), the two concurrent runs into one folder, ``build.py``, anything
that loads an FMU (the flexcosim runs; the FMUs' parameter messages, one after the other in one
fresh interpreter) and one whole run of ``simulate``, ``modes``, ``fit`` and ``flexcosim run``
each (the flexcosim run: the session's shared closed-loop run, tests/shared_results.py).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from cli_support import run_cli
from fmu_support import ROOT
from flexvehicle.errors import InputError, plain_text
from flexvehicle.output import MARKER, atomic_output_dir, check_output_dir
from flexvehicle.results import read_csv
from flexvehicle.timegrid import grid_times, whole_steps

FLEXVEHICLE = [sys.executable, "-m", "flexvehicle"]
FLEXCOSIM = [sys.executable, "-m", "flexcosim.cli"]
F16_CM = ROOT / "examples" / "f16" / "cm_alpha_elevator.csv"


def run(command, *args, cwd, timeout=600):
    return subprocess.run([*command, *map(str, args)], capture_output=True, text=True, cwd=cwd,
                          timeout=timeout)


def error_line(completed) -> str:
    """The only non-empty line of standard error (fails when there are more)."""
    lines = [line for line in completed.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, completed.stderr
    return lines[0]


def nothing_written(folder: Path) -> bool:
    """True when ``folder`` holds no output and no hidden staging, old or lock entry."""
    return not any(p.name.startswith(("out", ".out")) for p in folder.iterdir())


@pytest.fixture(scope="module")
def ssp(fmu_provider):
    return fmu_provider.ssp_path()


# ----------------------------------------------------------------------------- scenario files
@pytest.mark.parametrize("content, message", [
    ({"duration_s": "abc"}, 'duration_s = a string of 3 characters must be a number, not a string'),
    ({"wind_ned_m_s": 3}, "wind_ned_m_s = 3 must be a list of 3 numbers"),
    ({"wind_ned_m_s": [1, 2]}, "wind_ned_m_s = a list of 2 items must be a list of 3 numbers"),
    ({"wind_ned_m_s": [1, "2", 3]}, 'wind_ned_m_s = a string of 1 character must be a number, not a string'),
    ({"windspeed": 3}, "unknown key 'windspeed'"),
    ({"initial": {"alpha_deg": "x"}}, 'initial.alpha_deg = a string of 1 character must be a number, not a string'),
    ({"initial": {"altitude": 1000}}, "unknown initial-condition key 'altitude'"),
    ({"initial": 5}, "initial = 5 must be an object, not a number"),
    ({"initial": {"alpha_deg": 1, "alpha_rad": 0.02}}, "initial.alpha_rad gives alpha_rad a second time"),
    ({"thrust_scale": True}, "thrust_scale = true must be a number, not a Boolean"),
    ({"vehicle_file": 7}, "vehicle_file = 7 must be a file name (a string) or null"),
    ({"name": ["A"]}, 'name = a list of 1 item must be a string'),
    ({"duration_s": -1}, "duration_s = -1.0 must be > 0"),
])
def test_scenario_file_errors_are_one_line_exit_2(tmp_path, content, message):
    config = tmp_path / "scenario.json"
    config.write_text(json.dumps(content), encoding="utf-8")
    completed = run_cli(FLEXVEHICLE, "simulate", "--config", config, "--stop", "0.01", "--out", tmp_path / "out",
                    cwd=tmp_path)
    assert completed.returncode == 2
    line = error_line(completed)
    assert line.startswith(f"flexvehicle simulate: error: scenario file {config}: ") and message in line, line
    assert "Traceback" not in completed.stderr and completed.stdout == ""
    assert nothing_written(tmp_path)


def test_the_example_scenario_file_is_scenario_a(tmp_path):
    from flexvehicle.simulate import load_scenario, scenario_a

    example = load_scenario(ROOT / "examples" / "scenario_a.json")
    reference = scenario_a()
    for name in ("altitude_m", "mach", "alpha_rad", "beta_rad", "flight_path_angle_rad", "heading_rad"):
        assert getattr(example.initial, name) == pytest.approx(getattr(reference.initial, name), abs=1e-15), name
    assert example.duration_s == reference.duration_s and example.wind_ned_m_s == reference.wind_ned_m_s
    assert example.thrust_scale == reference.thrust_scale and example.alpha_limit_deg == reference.alpha_limit_deg


# ----------------------------------------------------------------------------- --out checks
COMMANDS = {
    "fit": (FLEXVEHICLE, ["fit", F16_CM, "--inputs", "alpha_deg,elevator_deg", "--responses", "Cm"]),
    "modes": (FLEXVEHICLE, ["modes"]),
    "simulate": (FLEXVEHICLE, ["simulate", "--stop", "0.01"]),
    "stability": (FLEXVEHICLE, ["stability"]),
    "ase": (FLEXVEHICLE, ["ase"]),
    "montecarlo": (FLEXVEHICLE, ["montecarlo", str(ROOT / "examples" / "montecarlo_vehicle_a.json"), "--runs", "1"]),
    "flexcosim run": (FLEXCOSIM, ["run", "SSP", "--stop", "0.01"]),
}


@pytest.mark.parametrize("command", list(COMMANDS))
@pytest.mark.parametrize("where, message", [
    ("a_file", "exists and is a file, not a folder"),
    ("a_file/sub", "cannot create the folder: a_file is not a folder"),
    ("foreign", "the folder holds files that no flexvehicle run wrote; give a new or empty folder"),
])
def test_a_bad_out_is_refused_before_the_work_starts(tmp_path, ssp, command, where, message):
    (tmp_path / "a_file").write_text("not a folder")
    (tmp_path / "foreign").mkdir()
    (tmp_path / "foreign" / "notes.txt").write_text("my own file")
    program, arguments = COMMANDS[command]
    arguments = [ssp if a == "SSP" else a for a in arguments]
    completed = run_cli(program, *arguments, "--out", where, cwd=tmp_path)
    assert completed.returncode == 2
    prog = "flexcosim run" if command == "flexcosim run" else f"flexvehicle {command}"
    # one line and nothing else: no progress output, so no work was started
    assert error_line(completed) == f"{prog}: error: --out {where}: {message}"
    assert (tmp_path / "a_file").read_text() == "not a folder"
    assert sorted(p.name for p in (tmp_path / "foreign").iterdir()) == ["notes.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file", "foreign"]


@pytest.mark.parametrize("where, message", [
    ("a_file", "exists and is a file, not a folder"),
    ("a_file/sub", "cannot create the folder: a_file is not a folder"),
])
def test_build_py_refuses_a_bad_out_before_building(tmp_path, where, message):
    (tmp_path / "a_file").write_text("not a folder")
    completed = run([sys.executable, ROOT / "build.py"], "--out", where, cwd=tmp_path)
    assert completed.returncode == 2
    assert error_line(completed) == f"build.py: error: --out {where}: {message}"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


def test_check_output_dir_accepts_new_empty_and_earlier_output_folders(tmp_path):
    assert check_output_dir(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    (tmp_path / "empty").mkdir()
    check_output_dir(tmp_path / "empty")
    (tmp_path / "earlier").mkdir()
    (tmp_path / "earlier" / MARKER).write_text("{}")
    (tmp_path / "earlier" / "rigid.csv").write_text("time [s]\n0.0\n")
    check_output_dir(tmp_path / "earlier")
    with pytest.raises(InputError, match="is empty"):
        check_output_dir("")


# ----------------------------------------------------------------------------- steps and times
@pytest.mark.parametrize("arguments, message", [
    (["--step", "1", "--stop", "0.5"], "--step 1 s is longer than --stop 0.5 s"),
    (["--stop", "0.3", "--step", "7e-4"], "--stop 0.3 s is not a whole number of --step 0.0007 s (428.571 steps)"),
    (["--step", "3e-4"], "the scenario's duration_s 10 s is not a whole number of --step 0.0003 s (33333.3 steps)"),
    (["--stop", "0.1", "--output-interval", "0.0101"],
     "--output-interval 0.0101 s is not a whole number of --step 0.00025 s (40.4 steps)"),
    (["--stop", "0.1", "--output-interval", "1e-4"], "--step 0.00025 s is longer than --output-interval 0.0001 s"),
    (["--stop", "0.1", "--input-hold", "1e-3", "--step", "3e-4"],
     "--input-hold 0.001 s is not a whole number of --step 0.0003 s (3.33333 steps)"),
    (["--stop", "0.1", "--input-hold", "3e-3"], "--stop 0.1 s is not a whole number of --input-hold 0.003 s"),
    (["--stop", "0.1", "--rate-gain", "0.05", "--sample-period", "3e-3"],
     "--stop 0.1 s is not a whole number of --sample-period 0.003 s (33.3333 steps)"),
    (["--step", "-1e-3"], "--step -0.001: must be > 0"),
    (["--step", "0"], "--step 0: must be > 0"),
    (["--stop", "-inf"], "--stop -inf: must be > 0"),
    (["--output-interval", "nan"], "--output-interval nan: must be > 0"),
    (["--modes", "-1"], "--modes -1: must be >= 0"),
])
def test_simulate_time_grid_errors(tmp_path, arguments, message):
    completed = run_cli(FLEXVEHICLE, "simulate", *arguments, "--out", tmp_path / "out", cwd=tmp_path)
    assert completed.returncode == 2
    line = error_line(completed)
    assert line == f"flexvehicle simulate: error: {message}" or line.startswith(
        f"flexvehicle simulate: error: {message}"), line
    assert nothing_written(tmp_path)


def test_step_zero_names_only_the_step(tmp_path):
    line = error_line(run_cli(FLEXVEHICLE, "simulate", "--step", "0", "--out", tmp_path / "out", cwd=tmp_path))
    assert "--step" in line and "--stop" not in line and "None" not in line


def test_argparse_errors_show_the_subcommand_usage(tmp_path):
    completed = run_cli(FLEXVEHICLE, "simulate", "--step", "abc", cwd=tmp_path)
    assert completed.returncode == 2
    assert completed.stderr.startswith("usage: flexvehicle simulate ")
    assert completed.stderr.rstrip().splitlines()[-1] == \
        "flexvehicle simulate: error: argument --step: invalid float value: 'abc'"
    completed = run_cli(FLEXVEHICLE, "stability", "--bogus", cwd=tmp_path)
    assert completed.returncode == 2 and completed.stderr.startswith("usage: flexvehicle stability ")
    assert "unrecognized arguments: --bogus" in completed.stderr


def test_negative_numbers_reach_the_range_checks(tmp_path):
    line = error_line(run_cli(FLEXVEHICLE, "stability", "--thrust", "-1e4", "--out", tmp_path / "o", cwd=tmp_path))
    assert line == "flexvehicle stability: error: --thrust -10000: must be >= 0"
    line = error_line(run_cli(FLEXCOSIM, "run", "--step", "-1e-3", cwd=tmp_path))
    assert line == "flexcosim run: error: --step -0.001: must be > 0"


def test_times_are_the_grid_values(tmp_path):
    out = tmp_path / "out"
    completed = run(FLEXVEHICLE, "simulate", "--rigid", "--stop", "0.7", "--step", "1e-3", "--elements", 20, "--out", out,
                    "--json",
                    cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    assert json.loads(completed.stdout)["runs"]["rigid"]["t_end"] == 0.7
    table, _ = read_csv(out / "rigid.csv")
    assert table["time"].tolist() == [float(f"{k / 100}") for k in range(71)]
    text = (out / "rigid.csv").read_text()
    assert "\n0.7," in text and "0.7000000000000001" not in text and "0.30000000000000004" not in text
    settings = json.loads((out / "summary.json").read_text())["settings"]["rigid"]
    assert settings["output_interval_s"] == 0.01 and settings["stop_s"] == 0.7


def test_grid_times_and_whole_steps():
    at = grid_times(0.01)
    assert [at(n) for n in (3, 7, 70, 1000)] == [0.03, 0.07, 0.7, 10.0]
    assert 70 * 0.01 != 0.7  # what the grid avoids
    assert grid_times(2.5e-4)(2800) == 0.7 and grid_times(1e-3, 0.1)(200) == 0.3
    assert whole_steps(10.0, 2.5e-4, "stop", "step") == 40000
    assert whole_steps(0.1 + 0.2, 0.1, "stop", "step") == 3       # round-off is not an error
    with pytest.raises(InputError, match=r"^stop 0.3 s is not a whole number of step 0.0007 s \(428.571 steps\)$"):
        whole_steps(0.3, 7e-4, "stop", "step")


# ----------------------------------------------------------------------------- one run per folder
def test_an_output_folder_holds_one_run(tmp_path):
    out = tmp_path / "out"
    first = run_cli(FLEXVEHICLE, "simulate", "--rigid", "--stop", "0.02", "--elements", 20, "--out", out, cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    assert (out / "rigid.csv").is_file() and (out / MARKER).is_file()
    second = run_cli(FLEXVEHICLE, "simulate", "--elastic", "--stop", "0.02", "--elements", 20, "--out", out, cwd=tmp_path)
    assert second.returncode == 0, second.stderr
    assert not (out / "rigid.csv").exists()                              # no stale rigid run
    assert (out / "elastic.csv").is_file()
    assert list(json.loads((out / "summary.json").read_text())["runs"]) == ["elastic"]
    assert oct((out).stat().st_mode & 0o777) == oct(0o777 & ~_umask())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]        # no staging, old copy or lock


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _modes(out, n_modes, cwd):
    return run_cli(FLEXVEHICLE, "modes", "--modes", n_modes, "--torsion-modes", 1, "--elements", 20, "--out", out,
                   cwd=cwd)   # 20 elements: the folder is what is tested, not the modes


def _modes_folder_is_one_run(folder: Path) -> int:
    """The number of bending modes of the run in ``folder``, checked in every file that has it."""
    summary = json.loads((folder / "summary.json").read_text())
    n_modes = len(summary["bending_hz"])
    table, _ = read_csv(folder / "bending_modes.csv")
    shapes, _ = read_csv(folder / "mode_shapes.csv")
    assert len(table) == n_modes and sum(name.startswith("phi_") for name in shapes.dtype.names) == n_modes
    return n_modes


def test_out_dot_replaces_the_contents_of_the_current_folder(tmp_path):
    here = tmp_path / "here"
    here.mkdir()
    assert _modes(".", 1, here).returncode == 0
    assert _modes_folder_is_one_run(here) == 1
    (here / "mine.txt").write_text("x")  # a file put into an output folder goes with the next run
    assert _modes(".", 2, here).returncode == 0
    assert _modes_folder_is_one_run(here) == 2 and not (here / "mine.txt").exists() and (here / MARKER).is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["here"]     # no staging, old copy or lock


def test_a_failed_run_leaves_the_earlier_results(tmp_path):
    out = tmp_path / "out"
    assert _modes(out, 1, tmp_path).returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    failed = run_cli(FLEXVEHICLE, "modes", "--elements", "0", "--out", out, cwd=tmp_path)
    assert failed.returncode == 2
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_two_runs_writing_the_same_folder_at_once_leave_one_whole_run(tmp_path):
    out = tmp_path / "out"
    processes = [subprocess.Popen([*FLEXVEHICLE, "modes", "--modes", str(n), "--elements", "20", "--out", str(out)],
                                  cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
                 for n in (1, 2)]
    for process in processes:
        assert process.wait(timeout=600) == 0, process.stderr.read()
        process.stderr.close()
    assert _modes_folder_is_one_run(out) in (1, 2)                      # never a mix of two runs
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_concurrent_commits_are_serialized_by_the_lock(tmp_path):
    """Many threads commit into one folder: every commit lands whole, the last one wins."""
    out = tmp_path / "out"
    errors = []

    def commit(index: int) -> None:
        try:
            with atomic_output_dir(out, replace_all=True) as staging:
                for k in range(20):
                    (staging / f"part{k}.txt").write_text(str(index))
                time.sleep(0.01)
        except Exception as error:  # noqa: BLE001 -- collected and asserted below
            errors.append(error)

    threads = [threading.Thread(target=commit, args=(i,)) for i in range(8)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    values = {p.read_text() for p in out.glob("part*.txt")}
    assert len(list(out.glob("part*.txt"))) == 20 and len(values) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]


def test_replace_all_keeps_a_link_and_replaces_its_target(tmp_path):
    target = tmp_path / "real"
    with atomic_output_dir(target, replace_all=True) as staging:
        (staging / "a.txt").write_text("1")
    link = tmp_path / "link"
    link.symlink_to(target, target_is_directory=True)
    with atomic_output_dir(link, replace_all=True) as staging:
        (staging / "b.txt").write_text("2")
    assert link.is_symlink() and sorted(p.name for p in target.iterdir()) == [MARKER, "b.txt"]


# ----------------------------------------------------------------------------- signals
def _start_and_signal(command, tmp_path, signum, env=None):
    """Start ``command``, send ``signum`` once its progress output shows it is working."""
    process = subprocess.Popen([*map(str, command)], cwd=tmp_path, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, env=env)
    lines = []
    for line in process.stderr:
        lines.append(line)
        if "%" in line and not line.split()[1].startswith("0%"):  # the run has made progress
            process.send_signal(signum)
            break
    rest = process.stderr.read()
    process.stdout.read()
    process.wait(timeout=120)
    process.stderr.close()
    process.stdout.close()
    return process.returncode, "".join(lines) + rest


@pytest.mark.parametrize("signum, code, word", [(signal.SIGINT, 130, "interrupted"),
                                                (signal.SIGTERM, -signal.SIGTERM, "terminated")])
def test_simulate_interrupted_or_terminated_leaves_nothing(tmp_path, signum, code, word):
    returncode, stderr = _start_and_signal([*FLEXVEHICLE, "simulate", "--rigid", "--elements", 20, "--out", "out"],
                                           tmp_path, signum)
    assert returncode == code
    assert stderr.rstrip().splitlines()[-1] == f"flexvehicle simulate: {word}"
    assert "Traceback" not in stderr
    assert list(tmp_path.iterdir()) == []                                 # no staging folder either


@pytest.mark.parametrize("signum, code, word", [(signal.SIGINT, 130, "interrupted"),
                                                (signal.SIGTERM, -signal.SIGTERM, "terminated")])
def test_flexcosim_interrupted_or_terminated_leaves_nothing(tmp_path, ssp, signum, code, word):
    work, temporary = tmp_path / "work", tmp_path / "tmp"   # TMPDIR: the SSP and FMU extractions
    work.mkdir()
    temporary.mkdir()
    returncode, stderr = _start_and_signal([*FLEXCOSIM, "run", ssp, "--rigid", "--out", "out"], work, signum,
                                           env={**os.environ, "TMPDIR": str(temporary)})
    assert returncode == code, stderr
    assert stderr.rstrip().splitlines()[-1] == f"flexcosim run: {word}"
    assert "Traceback" not in stderr and "fmi2" not in stderr
    assert list(work.iterdir()) == []
    assert list(temporary.iterdir()) == []                                # extracted FMUs removed too


# ----------------------------------------------------------------------------- flexcosim parameters
PARAMETER_ERRORS = [
    ("FlexibleVehicle.thrust=5", "--param FlexibleVehicle.thrust: this input is connected to "
     "ThrustAtmosphere.thrust, which sets it at every step; a connected input cannot be given a value"),
    ("ThrustAtmosphere.altitude=100", "--param ThrustAtmosphere.altitude: this input is connected to "
     "FlexibleVehicle.altitude"),
    ("FlexibleVehicle.stiffness_scale=-1", "FlexibleVehicle: invalid parameter: stiffness_scale = -1.0 must be > 0"),
    ("FlexibleVehicle.n_bending_modes=9", "FlexibleVehicle: invalid parameter: n_bending_modes = 9 must be within 0..6"),
    ("FlexibleVehicle.vehicle_file=missing.json", "FlexibleVehicle: invalid parameter: vehicle_file = "),
    ("ThrustAtmosphere.thrust_scale=-1", "ThrustAtmosphere: invalid parameter: thrust_scale = -1.0"),
]

#: ``flexcosim run`` of each case whose refusal comes from an FMU, one after the other in one
#: fresh interpreter (an FMU is never loaded in the pytest process; one interpreter for the
#: four saves three start-ups of Python, the package and the FMUs' embedded Python).
FMU_REFUSALS = """
import contextlib, io, os
from flexcosim.cli import main
results = {}
for case in ARGS["cases"]:
    os.chdir(case["folder"])
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(case["argv"])
        except SystemExit as error:
            code = error.code
    results[case["parameter"]] = {"returncode": code, "stdout": out.getvalue(), "stderr": err.getvalue(),
                                  "listing": sorted(os.listdir(case["folder"]))}
emit(results)
"""


@pytest.fixture(scope="module")
def fmu_refusals(ssp, tmp_path_factory):
    """What ``flexcosim run --param P`` gave for each FMU-refused ``P`` of PARAMETER_ERRORS."""
    from fmu_support import run_snippet

    cases = []
    for parameter, message in PARAMETER_ERRORS:
        if not message.startswith("--param "):
            folder = tmp_path_factory.mktemp("param")
            cases.append({"parameter": parameter, "folder": str(folder),
                          "argv": ["run", str(ssp), "--elastic", "--stop", "0.01", "--param", parameter,
                                   "--out", "out"]})
    return run_snippet(FMU_REFUSALS, {"cases": cases}, timeout=600)


@pytest.mark.parametrize("parameter, message", PARAMETER_ERRORS)
def test_flexcosim_parameter_errors_exit_2_with_the_fmu_message(tmp_path, ssp, parameter, message, request):
    if message.startswith("--param "):     # the master refuses a connected input before any FMU loads
        completed = run_cli(FLEXCOSIM, "run", ssp, "--elastic", "--stop", "0.01", "--param", parameter,
                            "--out", "out", cwd=tmp_path)
        listing = sorted(p.name for p in tmp_path.iterdir())
    else:                                  # the FMU's own refusal: in a fresh interpreter
        result = request.getfixturevalue("fmu_refusals")[parameter]
        completed = subprocess.CompletedProcess([], result["returncode"], result["stdout"], result["stderr"])
        listing = result["listing"]
    assert completed.returncode == 2, completed.stderr
    line = error_line(completed)
    assert line.startswith(f"flexcosim run: error: {message}"), line
    assert "fmi2GetReal" not in line and "logged an error" not in line
    assert completed.stdout == "" and listing == []


@pytest.mark.parametrize("arguments, message", [
    (["--stop", "0.0105"], "--stop 0.0105 s is not a whole number of the system's communication step 0.001 s"),
    (["--stop", "0.01", "--output-interval", "0.0015"],
     "--output-interval 0.0015 s is not a whole number of the system's communication step 0.001 s (1.5 steps)"),
    (["--stop", "0.01", "--step", "0.02"], "--step 0.02 s is longer than --stop 0.01 s"),
    (["--step", "0"], "--step 0: must be > 0"),
])
def test_flexcosim_time_grid_errors(tmp_path, ssp, arguments, message):
    completed = run_cli(FLEXCOSIM, "run", ssp, *arguments, "--out", "out", cwd=tmp_path)
    assert completed.returncode == 2
    assert error_line(completed).startswith(f"flexcosim run: error: {message}")
    assert list(tmp_path.iterdir()) == []


def test_flexcosim_times_are_the_grid_values(fmu_provider, shared_results):
    """The master's recorded times are the grid values k / 100, not sums of 0.01 (0.07, not
    0.07000000000000001), up to the stop time exactly. Read on the session's one closed-loop
    ``flexcosim run`` (tests/shared_results.py: ``--run nominal --run forward_gyro --stop 1
    --json``, 1 ms steps recorded every 10 ms; read, never written): its 101 times cover as
    many accumulated-sum mismatches as 0.7 s did, and no FMU is loaded for this test alone."""
    from shared_results import CLOSED_LOOP_ARGUMENTS, closed_loop_run

    assert "--stop" in CLOSED_LOOP_ARGUMENTS and CLOSED_LOOP_ARGUMENTS[CLOSED_LOOP_ARGUMENTS.index("--stop") + 1] == "1"
    completed, out = closed_loop_run(shared_results, fmu_provider.ssp_path("VehicleA_autopilot"))
    assert completed.returncode == 0, completed.stderr
    runs = json.loads(completed.stdout)["runs"]
    grid = [float(f"{k / 100}") for k in range(101)]
    assert sum(0.01 * k != value for k, value in enumerate(grid)) == 10     # the property is exercised (0.7 s: 6)
    for label in ("nominal", "forward_gyro"):
        assert runs[label]["t_end"] == 1.0
        table, _ = read_csv(out / f"{label}.csv")
        assert table["time"].tolist() == grid, label


# ----------------------------------------------------------------------------- messages
def test_no_numpy_reprs_in_messages(tmp_path):
    data = tmp_path / "flat.csv"
    rng = np.random.default_rng(1)
    rows = [f"{a},{b},{m},0.5" for a, b, m in rng.uniform([-5, -5, 1.5], [5, 5, 4], size=(60, 3))]
    data.write_text("alpha_deg,beta_deg,mach,CY\n" + "\n".join(rows) + "\n")
    completed = run_cli(FLEXVEHICLE, "fit", data, "--inputs", "alpha_deg,beta_deg,mach", "--responses", "CY",
                    "--out", "out", cwd=tmp_path)
    assert completed.returncode == 2
    assert error_line(completed) == f"flexvehicle fit: error: {data}: CY: response 'CY' is constant (0.5): nothing to fit"


def test_plain_text_removes_numpy_scalar_reprs():
    text = f"{np.float64(0.5)!r} {[np.int64(3), np.float32(1.5)]} {np.True_!r} {np.float64(-1e-300)!r}\n x"
    assert plain_text(text) == "0.5 [3, 1.5] True -1e-300 x"
    assert str(InputError(f"value {np.float64(2.0)!r}")) == "value 2.0"


# ----------------------------------------------------------------------------- figures and tables
def _legend_texts(fig) -> list[list[str]]:
    return [[text.get_text() for text in ax.get_legend().get_texts()] if ax.get_legend() else []
            for ax in fig.axes]


def test_reference_lines_of_the_modal_figures_have_legend_entries(monkeypatch, tmp_path):
    from flexvehicle.plots import modes as modes_plots
    from flexvehicle.structure import modal_analysis
    from flexvehicle.vehicle import vehicle_a

    figures = []
    monkeypatch.setattr(modes_plots, "save_figure", lambda fig, path: figures.append(fig))
    vehicle = vehicle_a()
    model = modal_analysis(vehicle, n_bending=2, n_torsion=1, n_elements=60)
    modes_plots.plot_mode_shapes(model, tmp_path / "mode_shapes.png")
    modes_plots.plot_distributed_properties(vehicle, tmp_path / "properties.png")
    shapes, properties = (_legend_texts(fig) for fig in figures)
    cg = f"CG, s = {model.cg_station_m:.3f} m"
    assert shapes == [["1: " + f"{model.bending_frequency_hz[0]:.2f} Hz", f"2: {model.bending_frequency_hz[1]:.2f} Hz", cg],
                      [f"1: {model.torsion_frequency_hz[0]:.2f} Hz", cg]]
    fins, nozzle = f"fins, s = {vehicle.fin_station_m:.3f} m", f"nozzle, s = {vehicle.nozzle_station_m:.3f} m"
    assert properties[0] == [fins, nozzle]
    assert properties[4][-2:] == [fins, nozzle] and len(properties[4]) == len(vehicle.lift_parts) + 2
    # every kind of dashed or dotted reference line drawn is explained by a legend of its figure
    for fig in figures:
        drawn = {line.get_linestyle() for ax in fig.axes for line in ax.get_lines()
                 if line.get_linestyle() in ("--", "-.", ":")}
        explained = {handle.get_linestyle() for ax in fig.axes if ax.get_legend()
                     for handle in ax.get_legend().legend_handles}
        assert drawn and drawn <= explained


def test_the_table9_text_says_which_case_the_published_values_are_for():
    from flexvehicle.stability.table9 import Table9

    other = Table9(3.0, 0.0, 90000.0, 3, 1)
    assert ("  (published values not shown: they are for the embedded vehicle A at Mach 3.3, stiffness "
            "scale 1, without thrust; this case differs: Mach 3, thrust 90000 N)") in other.format().splitlines()
    assert other.to_dict()["published_case"] == {"vehicle": "vehicle A (embedded)", "stiffness_scale": 1.0,
                                                 "mach": 3.3, "thrust": 0.0}
    assert other.to_dict()["published_case_matches"] is False
    published = Table9(3.3, 0.0, 0.0, 3, 1)
    assert "published values not shown" not in published.format() and published.to_dict()["published_case_matches"]
    assert "this case differs: thrust 1000 N" in Table9(3.3, 0.0, 1000.0, 3, 1).format()


# ----------------------------------------------------------------------------- README claims
def test_the_f16_example_prints_its_r_squared_where_the_manual_says(tmp_path):
    readme = (ROOT / "docs" / "manual" / "fit.md").read_text(encoding="utf-8")
    for csv, response in (("cm_alpha_elevator.csv", "Cm"), ("cx_alpha_elevator.csv", "CX")):
        command = next(line for line in readme.splitlines()  # the F-16 example's one-line command
                       if line.startswith(f"flexvehicle fit examples/f16/{csv}") and "--out results/f16_" in line
                       and not line.endswith("\\"))
        arguments = command.split()[2:]
        out = arguments[arguments.index("--out") + 1]
        assert out.startswith("results/f16_") and out != "results/fit"   # vehicle A's fit stays
        completed = run(FLEXVEHICLE, "fit", *[str(ROOT / a) if a.startswith("examples/") else a for a in arguments],
                        cwd=tmp_path)
        assert completed.returncode == 0, completed.stderr
        printed = completed.stdout.splitlines()
        equation = next(i for i, line in enumerate(printed) if line.startswith(f"  {response} = "))
        claimed = readme.split(command, 1)[1].splitlines()[2].strip("# ").strip()
        assert printed[equation + 1].strip() == claimed                  # R^2 = 0.9xxx (...)
        model = json.loads((tmp_path / out / f"{response}_model.json").read_text())
        assert claimed.startswith(f"R^2 = {model['statistics']['r_squared']:.4f}")


def test_the_manual_does_not_claim_json_for_build_py():
    readme = (ROOT / "docs" / "manual" / "errors-and-outputs.md").read_text(encoding="utf-8")
    for text in (readme, (ROOT / "README.md").read_text(encoding="utf-8")):
        assert "Every command prints a readable summary, takes `--json`" not in text
    build = (ROOT / "build.py").read_text(encoding="utf-8")
    if '"--json"' not in build:
        assert "`python build.py` prints one line per FMU instead" in readme


def test_the_manual_documents_every_scenario_key():
    from dataclasses import fields

    from flexvehicle.dynamics import InitialConditions
    from flexvehicle.simulate import Scenario

    readme = (ROOT / "docs" / "manual" / "simulate.md").read_text(encoding="utf-8")
    section = readme.split("**Scenario files**", 1)[1].split("**Time grid.**", 1)[0]
    assert "examples/scenario_a.json" in section
    for field in fields(Scenario):
        assert f"`{field.name}`" in section, field.name
    for field in fields(InitialConditions):  # by name or by its degree form
        degrees = field.name.replace("_rad_s", "_deg_s").replace("_rad", "_deg")
        assert f"`{field.name}`" in section or f"`{degrees}`" in section, field.name
    example = json.loads((ROOT / "examples" / "scenario_a.json").read_text(encoding="utf-8"))
    assert set(example) == {field.name for field in fields(Scenario)}


SIGNAL_CHAIN = r"""
import os, signal, sys, tempfile
from flexcosim import temporary
from flexvehicle.signals import Terminated, deferred_signals, raise_if_pending, terminate_as_exception

events = []
with terminate_as_exception():
    outer = temporary.make_temporary("outer-")          # like the .ssp copy
    try:
        with deferred_signals():
            inner = temporary.make_temporary("inner-")  # like an FMU's extraction
            os.kill(os.getpid(), signal.SIGTERM)         # inside an "FMU call": only recorded
            events.append("recorded")
            temporary.remove_temporary(inner)
    except Terminated:
        events.append("raised on leaving the block")
    events.append(f"outer removed: {not os.path.exists(outer)}")
    second = temporary.make_temporary("second-")
    try:
        with deferred_signals():
            pass
        os.kill(os.getpid(), signal.SIGTERM)             # after the block (plots): raised at once
        events.append("not raised")
    except Terminated:
        events.append("raised at once")
    events.append(f"second removed: {not os.path.exists(second)}")
print(";".join(events))
"""


def test_sigterm_handlers_chain_with_the_temporary_folder_cleanup(tmp_path):
    completed = subprocess.run([sys.executable, "-c", SIGNAL_CHAIN], capture_output=True, text=True,
                               timeout=60, env={**os.environ, "TMPDIR": str(tmp_path)})
    assert completed.returncode == 0, completed.stderr
    assert completed.stdout.strip() == ("recorded;raised on leaving the block;outer removed: True;"
                                        "raised at once;second removed: True")
    assert list(tmp_path.iterdir()) == []
