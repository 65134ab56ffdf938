"""``flexvehicle stability``: the Table 9 comparison, JSON output, files, and bad input."""

from __future__ import annotations

import json

import pytest

from flexvehicle.cli import main
from flexvehicle.results import read_csv

FAST = ["--methods", "quasi-static,eigen", "--mach-points", "4", "--workers", "1", "--no-flight-path"]


def test_json_output_has_the_table9_figures(tmp_path, capsys):
    out = tmp_path / "stability"
    assert main(["stability", "--out", str(out), "--json", *FAST]) == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)  # stdout holds only JSON
    assert "table 9" in captured.err  # progress goes to stderr
    assert summary["mach"] == 3.3
    q = summary["q_div"]
    assert set(q) == {"quasi_static", "eigen", "time_domain", "one_mode", "single_plane", "paper_diagonal"}
    assert q["quasi_static"] == pytest.approx(1.021e6, rel=0.002)
    assert q["eigen"] == pytest.approx(1.083e6, rel=0.002)
    assert q["one_mode"] == pytest.approx(1.061e6, rel=0.002)
    assert q["single_plane"] == pytest.approx(2.02e6, rel=0.005)
    assert q["time_domain"] is None  # not asked for
    assert summary["rigid_static_margin"] == pytest.approx(2.115, abs=5e-4)
    assert summary["rigid_coupled_stability_lost_mach"] == pytest.approx(3.935, abs=5e-4)
    assert summary["units"]["q_div"] == "Pa"
    assert summary["published_q_div"] == {"Elyada (1989)": 1.149e6, "Haddadpour (2006)": 1.087e6, "paper": 1.013e6}
    for name in ("summary.json", "table9.txt", "effective_static_margin.csv", "effective_static_margin.png",
                 "divergence_boundary.csv", "divergence_boundary.png", "eigenvalues.csv", "eigenvalues.png"):
        assert (out / name).is_file(), name
    assert json.loads((out / "summary.json").read_text()) == summary
    boundary, units = read_csv(out / "divergence_boundary.csv")
    assert list(boundary["mach"]) == pytest.approx([1.5, 2.5, 3.5, 4.5])
    assert units["q_div_eigen"] == "Pa"
    assert boundary["q_div_quasi_static"][-1] == 0.0  # beyond Mach 3.935 the rigid vehicle is unstable
    sm, _ = read_csv(out / "effective_static_margin.csv")
    assert sm["static_margin_pitch"][0] == pytest.approx(2.1147, abs=1e-4)


def test_readable_table_with_time_domain_and_flight_path(tmp_path, capsys):
    out = tmp_path / "stability"
    code = main(["stability", "--out", str(out), "--methods", "time", "--mach-points", "2", "--workers", "1",
                 "--mach-range", "3.0,3.6"])
    assert code == 0
    text = capsys.readouterr().out
    assert "published: Elyada (1989)" in text and "1.1490e+06" in text
    assert "time domain (bisection)" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["q_div"]["time_domain"] == pytest.approx(1.083e6, rel=0.02)
    assert summary["q_div"]["quasi_static"] is None
    path, units = read_csv(out / "flight_path.csv")
    assert units["dynamic_pressure"] == "Pa"
    assert path["mach"].max() == pytest.approx(3.67, abs=0.02)  # scenario A's burn-out Mach number
    assert not (out / "eigenvalues.csv").exists()


@pytest.mark.parametrize("arguments, message", [
    (["--methods", "magic"], "--methods"),
    (["--mach", "-1"], "--mach"),
    (["--modes", "0"], "--modes"),
    (["--thrust", "-5"], "--thrust"),
    (["--altitude", "1e6"], "--altitude"),
    (["--mach-range", "4,2"], "--mach-range"),
    (["--vehicle", "missing.json"], "missing.json"),
])
def test_bad_input_is_a_one_line_error_and_writes_nothing(tmp_path, capsys, arguments, message):
    out = tmp_path / "stability"
    assert main(["stability", "--out", str(out), *arguments]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and error[0].startswith("flexvehicle stability: error:") and message in error[0]
    assert not out.exists()
