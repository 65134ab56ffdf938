"""What a new user hits (issue 21): wrong results and crashes, provenance, consistent options.

Most commands run in this process (``flexvehicle.cli.main``, or tests/cli_support.py's
:func:`run_cli` for flexcosim refusals, which gives the subprocess's exit code and output). In
subprocesses: ``--version`` through ``python -m`` (the process entry), the FMU in a host
without scipy, and the flexcosim runs (they load FMUs, which the pytest process never does).
"""

from __future__ import annotations

import errno
import json
import subprocess
import sys
from pathlib import Path

import pytest

from cli_support import run_cli
from flexvehicle.cli import main
from flexvehicle.errors import InputError

FLEXVEHICLE = [sys.executable, "-m", "flexvehicle"]
FLEXCOSIM = [sys.executable, "-m", "flexcosim"]


def _one_error_line(capsys, prefix: str) -> str:
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert len(lines) == 1, captured.err
    assert lines[0].startswith(prefix), lines[0]
    return lines[0]


def _nothing_left(folder: Path, name: str) -> bool:
    return not any(p.name.startswith((name, f".{name}")) for p in folder.iterdir())


# ----------------------------------------------------------------------------- 1.2 disk full
def test_a_full_disk_is_one_line_exit_1_and_leaves_nothing(tmp_path, capsys, monkeypatch):
    import matplotlib.figure

    def full(self, path, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")   # as PIL raises it, no file name

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", full)
    code = main(["modes", "--modes", "2", "--torsion-modes", "1", "--out", str(tmp_path / "out")])
    assert code == 1
    line = _one_error_line(capsys, "flexvehicle modes: error: ")
    assert line == (f"flexvehicle modes: error: cannot write the results into {tmp_path / 'out'}: "
                    "No space left on device (nothing was written)")
    assert _nothing_left(tmp_path, "out")


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
def test_an_out_where_no_folder_can_be_made_is_refused_with_exit_2(tmp_path, capsys):
    code = main(["modes", "--modes", "1", "--torsion-modes", "0", "--out", "/proc/flexvehicle-x/y"])
    assert code == 2
    line = _one_error_line(capsys, "flexvehicle modes: error: --out /proc/flexvehicle-x/y")
    assert "cannot create the folder" in line


# ----------------------------------------------------------------------------- 1.3 Table 9
def test_table9_compares_with_the_published_values_only_for_the_published_case():
    from flexvehicle.stability.table9 import Table9

    published = Table9(3.3, 0.0, 0.0, 3, 1)
    assert published.matches_published_case and "published: paper" in published.format()
    assert published.to_dict()["published_q_div"]["paper"] == 1.013e6
    for case, difference in (
        (Table9(3.3, 0.0, 0.0, 3, 1, stiffness_scale=0.5), "stiffness scale 0.5"),
        (Table9(3.3, 0.0, 0.0, 3, 1, vehicle_name="my vehicle", vehicle_embedded=False), "vehicle 'my vehicle'"),
        (Table9(3.0, 0.0, 0.0, 3, 1), "Mach 3"),
    ):
        text, summary = case.format(), case.to_dict()
        assert "published:" not in text and difference in text
        assert summary["published_case_matches"] is False and summary["published_q_div"] is None


def test_stability_records_the_vehicle_and_the_stiffness_scale(tmp_path, capsys):
    out = tmp_path / "s"
    code = main(["stability", "--stiffness-scale", "0.5", "--methods", "quasi-static", "--mach-points", "2",
                 "--no-flight-path", "--workers", "1", "--json", "--out", str(out)])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["published_case_matches"] is False and summary["published_q_div"] is None
    assert summary["stiffness_scale"] == 0.5 and summary["vehicle"] == "vehicle A"
    record = summary["provenance"]
    assert record["options"]["--stiffness-scale"] == 0.5 and record["vehicle"]["embedded"] is True
    assert len(record["vehicle"]["sha256"]) == 64 and record["flexvehicle_version"]
    table = (out / "table9.txt").read_text()
    assert table.startswith("# flexvehicle stability (") and "--stiffness-scale 0.5" in table.splitlines()[0]
    assert "published:" not in table and "stiffness scale 0.5" in table
    # the halved stiffness halves the quasi-static divergence pressure (q_D proportional to EI)
    assert json.loads((out / "summary.json").read_text())["provenance"] == record


# ----------------------------------------------------------------------------- 1.4 open loop
def test_autopilot_options_without_rate_gain_are_refused(tmp_path, capsys):
    code = main(["simulate", "--notch", "25", "--roll-gain", "0.3", "--sample-period", "0.0005",
                 "--out", str(tmp_path / "out")])
    assert code == 2
    line = _one_error_line(capsys, "flexvehicle simulate: error: ")
    assert "--roll-gain 0.3, --notch 25, --sample-period 0.0005: autopilot options without --rate-gain" in line
    assert _nothing_left(tmp_path, "out")


# ----------------------------------------------------------------------------- 1.5 fit
def test_fit_refuses_a_response_that_is_an_input(tmp_path, capsys):
    data = tmp_path / "data.csv"
    data.write_text("alpha_deg,CN\n0,0\n1,0.1\n2,0.2\n3,0.3\n", encoding="utf-8")
    code = main(["fit", str(data), "--inputs", "alpha_deg", "--responses", "CN,alpha_deg",
                 "--out", str(tmp_path / "out")])
    assert code == 2
    line = _one_error_line(capsys, "flexvehicle fit: error: --responses CN,alpha_deg: alpha_deg is also in --inputs")


# ----------------------------------------------------------------------------- 1.6 elements
@pytest.mark.parametrize("elements", ["5", "9", "1001"])
def test_modes_refuses_element_counts_outside_10_to_1000(tmp_path, capsys, elements):
    assert main(["modes", "--elements", elements, "--out", str(tmp_path / "out")]) == 2
    assert _one_error_line(capsys, "") == f"flexvehicle modes: error: --elements {elements}: must be within 10..1000"


def test_the_model_options_refuse_fewer_than_10_elements_as_the_commands_do():
    from flexvehicle.dynamics import ModelOptions
    from flexvehicle.structure import MIN_ELEMENTS

    assert MIN_ELEMENTS == 10
    with pytest.raises(InputError, match="n_elements = 9 must be at least 10"):
        ModelOptions(n_elements=9).validated()


# ----------------------------------------------------------------------------- 1.7 BOM
def test_a_csv_with_a_byte_order_mark_is_read(tmp_path, capsys):
    from flexvehicle.ganam.dataio import CsvTable

    rows = "".join(f"{a},{0.05 * a + 0.001 * a * a}\n" for a in range(-10, 11))
    plain, bom = tmp_path / "plain.csv", tmp_path / "bom.csv"
    plain.write_text("alpha_deg,CN\n" + rows, encoding="utf-8")
    bom.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes())          # Excel's "CSV UTF-8"
    assert CsvTable(bom).names == CsvTable(plain).names == ["alpha_deg", "CN"]
    for name in ("plain", "bom"):
        assert main(["fit", str(tmp_path / f"{name}.csv"), "--inputs", "alpha_deg", "--responses", "CN",
                     "--json", "--out", str(tmp_path / f"out_{name}")]) == 0
    capsys.readouterr()
    for name in ("CN_model.json", "CN_table.csv"):
        assert (tmp_path / "out_plain" / name).read_text().replace("plain.csv", "X") == \
            (tmp_path / "out_bom" / name).read_text().replace("bom.csv", "X")


# ----------------------------------------------------------------------------- 1.8 scipy
def test_an_fmu_in_a_host_python_without_scipy_says_so_at_instantiate(fmu_provider, tmp_path):
    script = r"""
import sys
sys.modules["scipy"] = None                      # the host's Python has no scipy
from ctypes import byref
from fmpy import extract, read_model_description
from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, free)
from fmpy.logging import addLoggerProxy
path = sys.argv[1]
description = read_model_description(path)
def logger(env, instance, status, category, message):
    print(f"log|{status}|{message.decode()}", flush=True)
callbacks = fmi2CallbackFunctions()
callbacks.logger = fmi2CallbackLoggerTYPE(logger)
callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
addLoggerProxy(byref(callbacks))
fmu = FMU2Slave(guid=description.guid, unzipDirectory=extract(path, sys.argv[2]),
                modelIdentifier=description.coSimulation.modelIdentifier, instanceName="vehicle")
try:
    fmu.instantiate(loggingOn=True, callbacks=callbacks)
    print("instantiated")
except Exception as error:
    print("refused", error)
"""
    for name in ("FlexibleVehicle", "Autopilot"):
        completed = subprocess.run([sys.executable, "-c", script, str(fmu_provider.path(name)),
                                    str(tmp_path / name)], capture_output=True, text=True, timeout=300)
        assert "refused" in completed.stdout, completed.stdout + completed.stderr
        assert "this FMU runs in the host's Python" in completed.stdout
        assert "which needs numpy and scipy; missing: scipy" in completed.stdout
        assert "pip install numpy scipy" in completed.stdout


# ----------------------------------------------------------------------------- 2.1 version
@pytest.mark.parametrize("command", [FLEXVEHICLE, FLEXCOSIM, [sys.executable, "-m", "flexcosim.cli"]])
def test_version_of_both_command_lines(command):
    from flexvehicle.provenance import package_version

    completed = subprocess.run([*command, "--version"], capture_output=True, text=True, timeout=120)
    assert completed.returncode == 0, completed.stderr
    prog = "flexvehicle" if "flexvehicle" in command else "flexcosim"
    assert completed.stdout.startswith(f"{prog} {package_version()} (Python {sys.version.split()[0]}, numpy ")


def test_provenance_names_the_vehicle_file_and_its_hash(tmp_path):
    import hashlib

    from flexvehicle.provenance import caption, provenance
    from flexvehicle.vehicle import load_vehicle, vehicle_a

    path = tmp_path / "mine.json"
    data = vehicle_a().to_dict()
    data["name"] = "mine"
    path.write_text(json.dumps(data), encoding="utf-8")
    record = provenance("flexvehicle modes", vehicle=load_vehicle(path))
    assert record["vehicle"] == {"name": "mine", "file": str(path.resolve()), "embedded": False,
                                 "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
    assert f"mine ({path.resolve()}, sha256 {record['vehicle']['sha256'][:12]})" in caption(record)
    assert provenance("flexvehicle modes")["vehicle"]["embedded"] is True


def test_plots_carry_the_provenance_caption(tmp_path):
    from flexvehicle.plots import captioned, new_figure, save_figure

    fig, axes = new_figure()
    axes[0, 0].plot([0, 1], [0, 1])
    texts = []
    original = fig.savefig

    def spy(path, **kwargs):
        texts.extend(t.get_text() for t in fig.texts)
        original(path, **kwargs)

    fig.savefig = spy
    with captioned("flexvehicle stability (0.1.0) | vehicle A"):
        save_figure(fig, tmp_path / "a.png")
    assert texts == ["flexvehicle stability (0.1.0) | vehicle A"] and (tmp_path / "a.png").stat().st_size > 0


# ----------------------------------------------------------------------------- 2.2 wording
@pytest.mark.parametrize("arguments, message", [
    (["stability", "--mach", "-1"], "--mach -1: must be > 0"),
    (["stability", "--modes", "25"], "--modes 25: must be within 1..20"),
    (["ase", "--imu-station", "nan"], "--imu-station nan: must be a finite station"),
    (["modes", "--elements", "2"], "--elements 2: must be within 10..1000"),
    (["modes", "--modes", "-1"], "--modes -1: must be >= 0"),
    (["simulate", "--modes", "25"], "--modes 25: must be within 0..20"),
    (["simulate", "--elements", "3"], "--elements 3: must be within 10..1000"),
    (["simulate", "--stiffness-scale", "0"], "--stiffness-scale 0: must be > 0"),
    (["simulate", "--rate-gain", "-1"], "--rate-gain -1: must be >= 0"),
])
def test_errors_name_the_option_typed_in_one_wording(tmp_path, capsys, arguments, message):
    code = main([*arguments, "--out", str(tmp_path / "out")])
    assert code == 2
    line = _one_error_line(capsys, f"flexvehicle {arguments[0]}: error: ")
    assert line == f"flexvehicle {arguments[0]}: error: {message}"


def test_as_typed_rewrites_only_fields_of_options_the_command_has():
    from flexvehicle.cli._options import as_typed

    assert as_typed("n_bending_modes = 25 must be within 0..20", {"--modes"}) == "--modes 25: must be within 0..20"
    assert as_typed("n_bending_modes = 25 must be within 0..20", {"--mach"}) == \
        "n_bending_modes = 25 must be within 0..20"
    assert as_typed("vehicle file 'x': imu_station_m = 3 must be", {"--imu-station"}) == \
        "vehicle file 'x': imu_station_m = 3 must be"
    assert as_typed("--step = 1e-300 s must be at least 1e-06 s", {"--step"}) == "--step 1e-300 s: must be at least 1e-06 s"


# ----------------------------------------------------------------------------- 2.3 options
#: Defaults that differ on purpose (each says so in its --help and in the manual): ``modes``
#: reports more of the spectrum than the models fly with; ``stability``'s Mach is the published
#: Table 9 case; in ``simulate`` giving --rate-gain closes the loop, so it has no default, and
#: --sample-period is only accepted with it.
DEFAULTS_THAT_DIFFER = {"modes": ("--modes", "--torsion-modes"), "stability": ("--mach",), "ase": ("--mach",),
                        "simulate": ("--rate-gain", "--sample-period"), }


def test_the_same_option_has_the_same_default_and_metavar_everywhere():
    import argparse

    from flexvehicle.cli import _subcommand_parser, build_parser

    parser = build_parser()
    seen: dict = {}
    metavars: dict = {}
    for command in ("modes", "simulate", "stability", "ase"):
        for action in _subcommand_parser(parser, command)._actions:
            for option in action.option_strings:
                if action.default is argparse.SUPPRESS or option in ("-h", "--help", "--out"):
                    continue
                metavars.setdefault(option, {})[command] = action.metavar
                if option not in DEFAULTS_THAT_DIFFER.get(command, ()):
                    seen.setdefault(option, {})[command] = (action.default, action.help if option == "--json" else "")
    for table in (seen, metavars):
        for option, by_command in table.items():
            assert len(set(by_command.values())) == 1, (option, by_command)
    assert {"--vehicle", "--elements", "--stiffness-scale"} <= {o for o, c in metavars.items() if "simulate" in c}
    assert seen["--altitude"] == {"stability": (1000.0, ""), "ase": (1000.0, "")}


def test_an_unknown_initial_condition_key_lists_the_allowed_ones(tmp_path, capsys):
    config = tmp_path / "s.json"
    config.write_text(json.dumps({"initial": {"altitude": 1000}}), encoding="utf-8")
    assert main(["simulate", "--config", str(config), "--out", str(tmp_path / "out")]) == 2
    line = _one_error_line(capsys, "flexvehicle simulate: error: ")
    assert "unknown initial-condition key 'altitude' (known: " in line and "altitude_m" in line and "alpha_deg" in line


# ----------------------------------------------------------------------------- flexcosim run
@pytest.fixture(scope="module")
def vehicle_ssp(fmu_provider):
    return fmu_provider.ssp_path()


def _cosim(*arguments, cwd):
    return subprocess.run([*FLEXCOSIM, "run", *map(str, arguments)], capture_output=True, text=True,
                          cwd=cwd, timeout=600)


def test_flexcosim_records_the_overrides_and_the_vehicle(vehicle_ssp, tmp_path):
    out = tmp_path / "cosim"
    completed = _cosim(vehicle_ssp, "--rigid", "--stop", "0.2", "--param", "FlexibleVehicle.mach0=2.5",
                       "--out", out, cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    record = json.loads((out / "summary.json").read_text())["provenance"]
    assert record["command"] == "flexcosim run" and record["parameters"] == {"FlexibleVehicle.mach0": "2.5"}
    assert record["vehicle"]["embedded"] is True and len(record["system_sha256"]) == 64
    assert record["options"]["--stop"] == 0.2
    assert "FlexibleVehicle.mach0=2.5" in completed.stdout.splitlines()[1]


@pytest.mark.parametrize("parameter, message", [
    ("FlexibleVehicle.alpah0=0.01", "FlexibleVehicle has no variable 'alpah0' (did you mean 'alpha0'?)"),
    ("FlexibleVehicel.alpha0=0.01", "there is no component 'FlexibleVehicel' (did you mean 'FlexibleVehicle'?)"),
    ("FlexibleVehicle.alpha0=1", "--param FlexibleVehicle.alpha0=1: 57.3 deg, at or beyond the divergence limit "
                                 "10 deg (--alpha-limit); alpha0 is in radians"),
])
def test_flexcosim_param_mistakes_are_named(vehicle_ssp, tmp_path, parameter, message):
    completed = run_cli(FLEXCOSIM, "run", vehicle_ssp, "--param", parameter, "--out", tmp_path / "cosim",
                        cwd=tmp_path)   # the master's refusal, before an FMU is loaded: in this process
    assert completed.returncode == 2
    lines = completed.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("flexcosim run: error: --param ") and message in lines[0], lines
    assert not (tmp_path / "cosim").exists()


def test_flexcosim_shows_its_usage_on_parse_errors(tmp_path):
    completed = run_cli(FLEXCOSIM, "run", "--stop", "abc", cwd=tmp_path)
    assert completed.returncode == 2 and completed.stderr.startswith("usage: flexcosim run ")
    assert completed.stderr.rstrip().splitlines()[-1] == \
        "flexcosim run: error: argument --stop: invalid float value: 'abc'"


def test_the_closed_loop_header_shows_the_autopilot_settings_and_overrides(fmu_provider, tmp_path):
    system = fmu_provider.ssp_path("VehicleA_autopilot")
    completed = _cosim(system, "--run", "nominal", "--stop", "0.05", "--param", "Autopilot.rate_gain=0.12",
                       "--out", tmp_path / "closed", cwd=tmp_path)
    assert completed.returncode == 0, completed.stderr
    header = completed.stdout.splitlines()[:3]
    assert "Autopilot.rate_gain=0.12" in header[1]
    assert header[2].startswith("autopilot (nominal): rate_gain 0.12, ") and "sample_period 0.001" in header[2]
    record = json.loads((tmp_path / "closed" / "summary.json").read_text())["provenance"]
    assert record["autopilot"]["nominal"]["rate_gain"] == 0.12


def test_the_simulate_caption_names_the_burn_and_the_runtime(tmp_path):
    """The figures' caption (also printed) says whether the propellant burned and which runtime
    stepped the vehicle, so two figures of scenario A cannot be mistaken for each other."""
    from cli_support import run_cli

    common = ["simulate", "--elastic", "--stop", "0.01", "--elements", "20"]
    burning = run_cli("flexvehicle", *common, "--variable-mass", "--out", tmp_path / "burn", cwd=tmp_path)
    assert burning.returncode == 0, burning.stderr
    constant = run_cli("flexvehicle", *common, "--out", tmp_path / "constant", cwd=tmp_path)
    assert constant.returncode == 0, constant.stderr
    burn_caption, constant_caption = ([line for line in run.stdout.splitlines()
                                       if line.startswith("flexvehicle simulate (")][-1] for run in (burning, constant))
    assert "| --variable-mass" in burn_caption and "--runtime python" in burn_caption
    assert "--variable-mass" not in constant_caption and "--runtime python" in constant_caption
