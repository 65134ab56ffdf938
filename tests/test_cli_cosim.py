"""``flexcosim run``: results against the monolithic simulation, parameter sets and --param,
the default system, and every error path.

The runs, and every error that needs an FMU loaded, run the command in a subprocess, as users
run it (an FMU is never loaded in the pytest process: tests/fmu_support.py). Errors found before
any FMU is loaded (the system file, --param syntax, the time grid, argparse) run in this process
through tests/cli_support.py's :func:`run_cli`, which gives the same exit code and output.
"""

import json
import re
import subprocess
import sys
import tomllib

import numpy as np
import pytest

from cli_support import run_cli
from fmu_support import ROOT, edited_ssp_dir
from shared_results import file_hash, flexcosim_run
from flexvehicle.dynamics import ModelOptions
from flexvehicle.results import read_csv
from flexvehicle.simulate import scenario_a, simulate

STOP_S = 0.3
FIGURES = ("fig11_alpha.png", "fig12_beta.png", "fig13_pitch_rate.png", "fig14_yaw_rate.png",
           "fig15_dynamic_pressure.png", "altitude_mach.png")
STIFFNESS = ('name="stiffness_scale" description="factor on EI and GJ"><ssv:Real value="1.0"',
             'name="stiffness_scale" description="factor on EI and GJ"><ssv:Real value="0.8"')


def flexcosim(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "flexcosim.cli", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=600)


def flexcosim_in_process(*args, cwd=ROOT):
    """``flexcosim`` refusing its input before any FMU is loaded, in this process (tests/cli_support.py)."""
    return run_cli("flexcosim", *args, cwd=cwd)


def error_lines(completed) -> list[str]:
    """The non-empty lines of standard error, after the usage argparse shows on a parse error."""
    lines = [line for line in completed.stderr.splitlines() if line.strip()]
    if lines and lines[0].startswith("usage: flexcosim run "):
        lines = [line for line in lines if line.startswith("flexcosim run: ")]
    return lines


@pytest.fixture(scope="module")
def ssp(fmu_provider):
    return fmu_provider.ssp_path()


@pytest.fixture(scope="module")
def default_run(ssp, tmp_path_factory):
    """``flexcosim run --stop 0.3 --json`` in a folder holding build/VehicleA.ssp: the default
    system and the default --out (results/cosim), checked in test_run_writes_csv_plots_..."""
    here = tmp_path_factory.mktemp("cli")
    (here / "build").mkdir()
    (here / "build" / "VehicleA.ssp").symlink_to(ssp)
    completed = flexcosim("run", "--stop", STOP_S, "--json", cwd=here)
    assert completed.returncode == 0, completed.stderr
    return here / "results" / "cosim", json.loads(completed.stdout)


def monolithic(elastic: bool, stop_s: float, **kwargs):
    return simulate(scenario_a(), ModelOptions(elastic=elastic), stop_s=stop_s, input_hold_s=1e-3, **kwargs)


def test_the_console_script_is_declared():
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]["scripts"]
    assert scripts["flexcosim"] == "flexcosim.cli:main"


def test_run_writes_csv_plots_and_the_flexvehicle_summary(default_run, ssp):
    out, document = default_run
    assert list(document) == ["runs"] and list(document["runs"]) == ["rigid", "elastic"]
    for label in ("rigid", "elastic"):
        reference = monolithic(label == "elastic", STOP_S)
        summary = document["runs"][label]
        assert summary.keys() == reference.summary().keys()          # flexvehicle simulate --json
        assert summary["diverged"] is False and summary["t_end"] == pytest.approx(STOP_S, abs=1e-12)
        for key in ("max_abs_alpha", "max_abs_beta", "max_abs_q", "max_abs_r", "max_dynamic_pressure"):
            assert summary[key] == pytest.approx(reference.summary()[key], rel=1e-6), (label, key)
        table, units = read_csv(out / f"{label}.csv")
        assert units["alpha"] == "rad" and units["dynamic_pressure"] == "Pa" and units["thrust"] == "N"
        np.testing.assert_allclose(table["time"], reference.table["time"], rtol=0, atol=1e-12)
        for name in ("alpha", "beta", "q", "r", "altitude", "zeta_1", "thrust", "air_density"):
            if name not in reference.table.dtype.names:     # the rigid model carries no modes
                assert not np.any(table[name]), (label, name)
                continue
            scale = max(float(np.max(np.abs(reference.table[name]))), 1e-30)
            assert np.max(np.abs(table[name] - reference.table[name])) <= 1e-9 * scale, (label, name)
        assert (np.max(np.abs(table["zeta_1"])) > 0.0) == (label == "elastic")
    for name in FIGURES + ("summary.json",):
        assert (out / name).stat().st_size > 0, name
    saved = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert saved["runs"] == document["runs"]
    settings = saved["settings"]["rigid"]
    assert settings["algorithm"] == "gauss-seidel" and settings["step_s"] == 1e-3
    assert settings["parameters"]["FlexibleVehicle"]["elastic"] is False
    assert not list(out.parent.glob(".cosim.partial-*"))
    # the defaults: the system build/VehicleA.ssp of the current folder, --out results/cosim
    record = saved["provenance"]
    assert record["system"] == "build/VehicleA.ssp" and record["system_sha256"] == file_hash(ssp)
    assert sorted(p.name for p in out.parent.parent.iterdir()) == ["build", "results"]
    assert sorted(p.name for p in out.parent.iterdir()) == ["cosim"]


def test_the_elastic_vehicle_diverges_like_the_monolithic_run(ssp, shared_results):
    """``flexcosim run SSP --elastic``: the session's one shared run (tests/shared_results.py, also
    read by test_example_fmpy.py, test_native_host.py and test_standalone_equality.py; read, never
    written), to its divergence at 4.3 s (the default stop 10 s: the run ends at the divergence,
    as it did with --stop 5). The default system and --out are checked on the fixture default_run."""
    completed, out = flexcosim_run(shared_results, ssp, "--elastic")
    assert completed.returncode == 0, completed.stderr
    assert "diverged" in completed.stdout and "yes" in completed.stdout.split("diverged")[1].splitlines()[0]
    summary = json.loads((out / "summary.json").read_text())["runs"]["elastic"]
    reference = monolithic(True, 5.0).summary()
    assert reference["diverged"] and summary["diverged"]
    assert summary["t_divergence"] == pytest.approx(reference["t_divergence"], abs=1e-12)
    assert summary["mach_at_divergence"] == pytest.approx(reference["mach_at_divergence"], rel=1e-6)
    assert summary["t_divergence"] == pytest.approx(4.29, abs=0.05)          # SPEC section 6
    assert summary["mach_at_divergence"] == pytest.approx(3.60, abs=0.02)
    assert "exceeded the limit 10 deg" in summary["reason"]
    assert completed.stdout.count(f"elastic: {summary['reason']}") == 1     # the reason once


def test_stiffness_scale_in_the_ssv_changes_elastic_not_rigid_and_param_overrides(ssp, tmp_path, default_run):
    default_out, _ = default_run
    softer = edited_ssp_dir(ssp, tmp_path / "softer", {"VehicleA_elastic.ssv": [STIFFNESS],
                                                       "VehicleA_rigid.ssv": [STIFFNESS]})
    completed = flexcosim("run", softer, "--stop", STOP_S, "--out", tmp_path / "soft")
    assert completed.returncode == 0, completed.stderr
    overridden = flexcosim("run", ssp, "--elastic", "--stop", STOP_S, "--out", tmp_path / "param",
                           "--param", "FlexibleVehicle.stiffness_scale=0.8")
    assert overridden.returncode == 0, overridden.stderr
    default = {label: read_csv(default_out / f"{label}.csv")[0] for label in ("rigid", "elastic")}
    soft = {label: read_csv(tmp_path / "soft" / f"{label}.csv")[0] for label in ("rigid", "elastic")}
    param = read_csv(tmp_path / "param" / "elastic.csv")[0]
    assert np.array_equal(soft["rigid"], default["rigid"])                  # rigid: no stiffness
    change = np.max(np.abs(soft["elastic"]["zeta_1"] - default["elastic"]["zeta_1"]))
    assert change > 0.05 * np.max(np.abs(default["elastic"]["zeta_1"]))     # softer: larger bending
    assert np.max(np.abs(soft["elastic"]["zeta_1"])) > np.max(np.abs(default["elastic"]["zeta_1"]))
    assert np.array_equal(param, soft["elastic"])                            # --param == the .ssv edit
    assert not (tmp_path / "param" / "rigid.csv").exists()
    settings = json.loads((tmp_path / "param" / "summary.json").read_text())["settings"]["elastic"]
    assert settings["parameters"]["FlexibleVehicle"]["stiffness_scale"] == 0.8


def test_without_a_build_it_says_to_run_build_py(tmp_path):
    completed = flexcosim_in_process("run", cwd=tmp_path)
    assert completed.returncode == 2
    lines = error_lines(completed)
    assert len(lines) == 1 and lines[0].startswith("flexcosim run: error: build/VehicleA.ssp not found")
    assert "python build.py" in lines[0]
    assert not (tmp_path / "results").exists()


ALTITUDE_OUT = '<ssd:Connector name="altitude" kind="output"><ssc:Real unit="m"/></ssd:Connector>'


@pytest.mark.parametrize("case, edits, remove, arguments, code, message", [
    ("missing FMU", {}, ("resources/ThrustAtmosphere.fmu",), [], 2,
     r"component ThrustAtmosphere \(source resources/ThrustAtmosphere.fmu\): FMU .* does not exist"),
    ("unknown variable", {"SystemStructure.ssd": [
        (ALTITUDE_OUT, ALTITUDE_OUT.replace('"altitude"', '"height"')),
        ('startConnector="altitude"', 'startConnector="height"')]}, (), [], 2,
     "connector FlexibleVehicle.height: FlexibleVehicle has no variable 'height'"),
    ("unit mismatch", {"SystemStructure.ssd": [(ALTITUDE_OUT, ALTITUDE_OUT.replace('unit="m"', 'unit="km"'))]},
     (), [], 2, "unit mismatch, the SSD gives km but the FMU variable is in m"),
    ("FMU refuses a parameter", {}, (), ["--param", "FlexibleVehicle.n_bending_modes=9"], 2,
     r"error: FlexibleVehicle: invalid parameter: n_bending_modes = 9 must be within 0..6$"),
    ("bad --param", {}, (), ["--param", "stiffness_scale=0.8"], 2, "must be Component.variable=value"),
    ("bad --param value", {}, (), ["--param", "FlexibleVehicle.elastic=maybe"], 2, "is not a Boolean"),
    ("stop off the grid", {}, (), ["--stop", "0.0105"], 2,
     r"--stop 0.0105 s is not a whole number of the system's communication step 0.001 s \(10.5 steps\)"),
    ("bad algorithm", {}, (), ["--algorithm", "newton"], 2, "argument --algorithm: invalid choice"),
])
def test_errors_are_one_line_non_zero_and_leave_no_results(ssp, tmp_path, case, edits, remove, arguments,
                                                          code, message):
    system = edited_ssp_dir(ssp, tmp_path / "system", edits, remove) if edits or remove else ssp
    out = tmp_path / "out"
    # refused before an FMU is loaded: in this process; the FMU's own refusal: in a subprocess
    runner = flexcosim if case == "FMU refuses a parameter" else flexcosim_in_process
    completed = runner("run", system, "--stop", 0.1, "--out", out, *arguments)
    assert completed.returncode == code, (case, completed.stderr)
    lines = error_lines(completed)
    assert len(lines) == 1, (case, lines)
    assert lines[0].startswith("flexcosim run: error: ") and re.search(message, lines[0]), (case, lines)
    assert completed.stdout == ""
    assert not out.exists()


def test_an_fmu_failing_in_the_second_run_leaves_no_result_of_the_first(ssp, tmp_path):
    broken = edited_ssp_dir(ssp, tmp_path / "broken", {"VehicleA_elastic.ssv": [
        ('<ssv:Integer value="3"/>', '<ssv:Integer value="9"/>')]})
    out = tmp_path / "out"
    completed = flexcosim("run", broken, "--stop", 0.1, "--out", out)
    assert completed.returncode == 2                                     # the FMU refused its parameter
    assert "rigid" in completed.stderr                                   # the rigid run did run
    last = error_lines(completed)[-1]
    assert last == "flexcosim run: error: FlexibleVehicle: invalid parameter: n_bending_modes = 9 must be within 0..6"
    assert not out.exists() and not list(tmp_path.glob(".out.partial-*"))
