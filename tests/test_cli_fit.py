"""``flexvehicle fit``: outputs, JSON, and the error paths (exit code 2, nothing half-written)."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from flexvehicle.aero import AeroModel, vehicle_a_model
from flexvehicle.output import MARKER
from flexvehicle.cli import main
from flexvehicle.ganam import GanamModel

ROOT = Path(__file__).resolve().parent.parent
SYNTHETIC = ROOT / "examples" / "vehicle_a_synthetic_aero.csv"
RESPONSES = ["CA", "CY", "CN", "Cl", "Cm", "Cn"]


@pytest.fixture(scope="module")
def fitted(tmp_path_factory):
    out = tmp_path_factory.mktemp("fit") / "out"
    argv = ["fit", str(SYNTHETIC), "--inputs", "alpha_deg,beta_deg,mach", "--responses", ",".join(RESPONSES),
            "--out", str(out), "--json"]
    return argv, out


def test_cli_writes_model_table_and_plot_per_response(fitted, capsys):
    argv, out = fitted
    assert main(argv) == 0
    captured = capsys.readouterr()
    report = json.loads(captured.out)  # --json prints only JSON on stdout
    assert sorted(report["responses"]) == sorted(RESPONSES)
    for name in RESPONSES:
        entry = report["responses"][name]
        assert {"terms", "coefficients", "n_selected", "table"} <= set(entry)
        assert len(entry["terms"]) == len(entry["coefficients"]) == entry["n_selected"]
        assert set(entry["table"][0]) == {"n", "term", "mse", "ofp", "pse", "j_hat", "err"}
        for suffix in ("_model.json", "_table.md", "_table.csv", "_pse.png"):
            assert (out / f"{name}{suffix}").stat().st_size > 0
        assert (out / f"{name}_pse.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    cn = report["responses"]["CN"]
    assert set(cn["terms"]) == {"alpha", "alpha*mach", "beta"}
    assert cn["coefficients"][cn["terms"].index("alpha")] == pytest.approx(17.3014, rel=0.01)
    # *_deg columns are fitted in radians under the name without the suffix.
    model = GanamModel.from_json(out / "CN_model.json")
    assert model.inputs == ["alpha", "beta", "mach"] and model.units["alpha"] == "rad"
    assert model.ranges["alpha"] == pytest.approx((-math.radians(6), math.radians(6)))
    # With CA (for both motor states) and the five others the model set is written too.
    aero = AeroModel.from_json(out / "aero_model.json")
    cn_alpha, margin = aero.lift_slope_and_margin(3.3)
    assert cn_alpha == pytest.approx(vehicle_a_model().lift_slope_and_margin(3.3)[0], rel=0.01)
    assert margin == pytest.approx(2.115, rel=0.03)


def test_cli_summary_text(tmp_path, capsys):
    out = tmp_path / "f16"
    code = main(["fit", str(ROOT / "examples" / "f16" / "cm_alpha_elevator.csv"), "--inputs", "alpha_deg,elevator_deg",
                 "--responses", "Cm", "--out", str(out), "--table-rows", "4", "--ranking", "greedy"])
    assert code == 0
    text = capsys.readouterr().out
    assert "m = 60 points" in text and "Cm = " in text and "PSE = " in text and "| N | Term |" in text
    assert sorted(p.name for p in out.iterdir() if p.name != MARKER) == [
        "Cm_model.json", "Cm_pse.png", "Cm_table.csv", "Cm_table.md", "summary.json"]
    assert not (out / "aero_model.json").exists()


def test_cli_options_reach_the_fit(tmp_path, capsys):
    out = tmp_path / "o"
    code = main(["fit", str(SYNTHETIC), "--inputs", "alpha_deg,beta_deg,mach", "--responses", "Cm", "--out", str(out),
                 "--json", "--sigma", "mean-square", "--k", "10", "--max-order", "2", "--exclude", "beta",
                 "--max-degree", "mach=1", "--coefficients", "exact"])
    assert code == 0
    entry = json.loads(capsys.readouterr().out)["responses"]["Cm"]
    model = GanamModel.from_json(out / "Cm_model.json")
    assert model.settings["k"] == 10.0 and model.settings["sigma"] == "mean-square"
    assert model.settings["coefficients"] == "exact" and model.settings["n_candidates"] == 10 - 1 - 1
    assert "beta" not in [row["term"] for row in entry["table"]]


def write(path, text):
    path.write_text(text)
    return path


def small_csv(tmp_path, rows=30, edit=None):
    rng = np.random.default_rng(0)
    lines = ["alpha_deg,beta_deg,mach,CY"]
    for _ in range(rows):
        a, b, m = rng.uniform(-6, 6), rng.uniform(-6, 6), rng.uniform(1.5, 4.9)
        lines.append(f"{a},{b},{m},{-17.3 * math.radians(b) + 0.01 * rng.standard_normal()}")
    if edit:
        lines = edit(lines)
    return write(tmp_path / "data.csv", "\n".join(lines) + "\n")


@pytest.mark.parametrize(
    "edit, extra, message",
    [
        (None, ["--inputs", "alpha_deg,beta_deg,mach_number"], "input column 'mach_number' not found; did you mean 'mach'?"),
        (None, ["--responses", "Cy"], "response column 'Cy' not found; did you mean 'CY'?"),
        (lambda lines: lines[:5] + ["1.0,2.0,abc,0.1"] + lines[6:], [], "line 6, column 'mach': non-numeric value 'abc'"),
        (lambda lines: lines[:3] + ["1.0,nan,3.0,0.1"] + lines[4:], [], "line 4, column 'beta_deg': nan (NaN or infinite"),
        (lambda lines: lines[:3] + ["1.0,,3.0,0.1"] + lines[4:], [], "line 4, column 'beta_deg': empty cell"),
        (lambda lines: lines[:12], [], "11 data points are fewer than the 20 candidate terms"),
        (lambda lines: [lines[0]] + [",".join(l.split(",")[:3] + ["0.5"]) for l in lines[1:]], [], "response 'CY' is constant"),
        (None, ["--max-order", "0"], "--max-order must be >= 1, got 0"),
        (lambda lines: lines[:4] + ["1.0,2.0"] + lines[5:], [], "line 5: 2 cells, the header has 4"),
        (None, ["--max-degree", "mach"], "--max-degree: 'mach' is not NAME=INTEGER"),
        (None, ["--include", "alpha_deg^2"], "unknown variable 'alpha_deg'"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, capsys, edit, extra, message):
    data = small_csv(tmp_path, edit=edit)
    out = tmp_path / "out"
    argv = ["fit", str(data), "--inputs", "alpha_deg,beta_deg,mach", "--responses", "CY", "--out", str(out)]
    code = main(argv + extra)
    captured = capsys.readouterr()
    assert code == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("flexvehicle fit: error: ")
    assert message in lines[0]
    assert captured.out == ""
    assert not out.exists()  # nothing half-written
    assert not any(p.name.startswith(".out.partial") for p in tmp_path.iterdir())


def test_cli_failure_in_a_later_response_leaves_existing_output_untouched(tmp_path, capsys):
    data = small_csv(tmp_path, rows=40, edit=lambda lines: [lines[0] + ",flat"] + [l + ",1.0" for l in lines[1:]])
    out = tmp_path / "out"
    out.mkdir()
    (out / MARKER).write_text("{}")  # an earlier run's folder
    (out / "keep.txt").write_text("earlier results")
    code = main(["fit", str(data), "--inputs", "alpha_deg,beta_deg,mach", "--responses", "CY,flat", "--out", str(out)])
    assert code == 2 and "response 'flat' is constant" in capsys.readouterr().err
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "keep.txt"]


def test_cli_missing_file(tmp_path, capsys):
    assert main(["fit", str(tmp_path / "nope.csv"), "--inputs", "a", "--responses", "b", "--out", str(tmp_path / "o")]) == 2
    assert "nope.csv: no such file" in capsys.readouterr().err


# ----------------------------------------------------------------------------- selection and held-out report
def test_cli_holdout_report_matches_the_library(tmp_path, capsys):
    from flexvehicle.ganam import holdout_report
    from flexvehicle.ganam.dataio import CsvTable, fit_columns

    out = tmp_path / "h"
    code = main(["fit", str(SYNTHETIC), "--inputs", "alpha_deg,beta_deg,mach", "--responses", "CN,Cm", "--out", str(out),
                 "--json", "--sigma", "residual", "--holdout", "0.2", "--seed", "3"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    data, inputs, _ = fit_columns(CsvTable(SYNTHETIC), ["alpha_deg", "beta_deg", "mach"], ["CN", "Cm"])
    for name in ("CN", "Cm"):
        entry = report["responses"][name]
        expected = holdout_report(data, name, inputs, fraction=0.2, holdout_seed=3, sigma="residual")
        assert entry["holdout"]["rms_selected"] == pytest.approx(expected["rms_selected"], rel=1e-12)
        assert entry["holdout"]["rms_full"] == pytest.approx(expected["rms_full"], rel=1e-12)
        assert entry["holdout"]["n_test"] == round(0.2 * 1458)
        # The noise of the synthetic database bounds the held-out error from below.
        assert entry["holdout"]["rms_selected"] > 0.5 * {"CN": 2e-3, "Cm": 1e-2}[name]
        assert entry["pse_model"].startswith("orthogonal-function model")
        model = GanamModel.from_json(out / f"{name}_model.json")
        assert model.settings["sigma"] == "residual" and model.settings["k"] == 2.0
    rows = (out / "holdout.csv").read_text().splitlines()
    assert rows[0].startswith("response,method,fraction_or_folds,seed,n_test,rms_selected,rms_full")
    assert [row.split(",")[0] for row in rows[1:]] == ["CN", "Cm"]
    assert float(rows[1].split(",")[5]) == pytest.approx(report["responses"]["CN"]["holdout"]["rms_selected"], rel=1e-15)


def test_cli_cv_selection_and_kfold_holdout_text(tmp_path, capsys):
    out = tmp_path / "cv"
    code = main(["fit", str(ROOT / "examples" / "f16" / "cx_alpha_elevator.csv"), "--inputs", "alpha_deg,elevator_deg",
                 "--responses", "CX", "--out", str(out), "--selection", "cv", "--folds", "4", "--seed", "2",
                 "--holdout-folds", "3"])
    assert code == 0
    text = capsys.readouterr().out
    assert "selection cv (4 shuffled folds, seed 2, one-standard-error rule)" in text
    assert "held-out rms (3-fold cross-validation, seed 2, 60 points): selected model" in text
    assert "(orthogonal-function model)" in text and "refit residual rms" in text
    assert "CV-MSE" in (out / "CX_table.md").read_text()
    assert (out / "CX_table.csv").read_text().splitlines()[0].endswith(",cv_mse")
    model = GanamModel.from_json(out / "CX_model.json")
    assert model.settings["folds"] == 4 and model.settings["seed"] == 2
    cv = np.array([row["cv_mse"] for row in model.table])
    se = np.array([row["cv_se"] for row in model.table])
    best = int(np.argmin(cv))  # the smallest size within one standard error of the minimum
    assert model.n_selected == int(np.argmax(cv <= cv[best] + se[best])) + 1 <= best + 1


@pytest.mark.parametrize("extra, message", [
    (["--holdout", "1.5"], "--holdout must be a fraction between 0 and 1 (exclusive), got 1.5"),
    (["--holdout-folds", "1"], "--holdout-folds must be >= 2, got 1"),
    (["--folds", "1", "--selection", "cv"], "--folds must be >= 2, got 1"),
    (["--seed", "-4"], "--seed must be >= 0, got -4"),
    (["--sigma", "residual", "--max-order", "5", "--include", "alpha^6"],
     "sigma='residual' needs more data points than the"),
])
def test_cli_bad_selection_options_exit_2(tmp_path, capsys, extra, message):
    data = small_csv(tmp_path, rows=57)
    out = tmp_path / "out"
    code = main(["fit", str(data), "--inputs", "alpha_deg,beta_deg,mach", "--responses", "CY", "--out", str(out)] + extra)
    captured = capsys.readouterr()
    assert code == 2 and message in captured.err and len(captured.err.strip().splitlines()) == 1
    assert not out.exists()


def test_cli_holdout_and_holdout_folds_exclude_each_other(tmp_path, capsys):
    data = small_csv(tmp_path)
    try:
        code = main(["fit", str(data), "--inputs", "alpha_deg,beta_deg,mach", "--responses", "CY",
                     "--out", str(tmp_path / "o"), "--holdout", "0.2", "--holdout-folds", "3"])
    except SystemExit as error:  # argparse's own exit
        code = error.code
    assert code == 2 and "not allowed with argument" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
