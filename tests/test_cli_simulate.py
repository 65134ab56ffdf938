"""``flexvehicle simulate``: JSON summary, files, and error exits."""

import json

import pytest

from flexvehicle.cli import main
from flexvehicle.results import read_csv


def test_simulate_json_and_files(tmp_path, capsys):
    out = tmp_path / "sim"
    code = main(["simulate", "--stop", "0.2", "--step", "5e-4", "--out", str(out), "--json"])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert set(summary["runs"]) == {"rigid", "elastic"}
    for run in summary["runs"].values():
        assert run["diverged"] is False and run["t_divergence"] is None
        assert run["max_abs_alpha"] == pytest.approx(1.0, rel=1e-6)   # the initial 1 deg
        assert run["t_end"] == pytest.approx(0.2)
    for name in ("rigid.csv", "elastic.csv", "fig11_alpha.png", "fig15_dynamic_pressure.png",
                 "altitude_mach.png", "summary.json"):
        assert (out / name).is_file(), name
    table, units = read_csv(out / "elastic.csv")
    assert units["alpha"] == "rad" and table["time"][-1] == pytest.approx(0.2)
    assert not list(tmp_path.glob(".sim.partial-*"))


def test_simulate_elastic_only_with_low_alpha_limit(tmp_path, capsys):
    code = main(["simulate", "--elastic", "--stop", "0.5", "--step", "5e-4", "--alpha-limit", "0.9",
                 "--out", str(tmp_path / "s"), "--json"])
    assert code == 0
    run = json.loads(capsys.readouterr().out)["runs"]["elastic"]
    assert run["diverged"] is True and run["t_divergence"] < 0.1
    assert "exceeded the limit 0.9 deg" in run["reason"]


@pytest.mark.parametrize("arguments, message", [
    (["--config", "does-not-exist.json"], "does not exist"),
    (["--step", "-1"], "must be > 0"),
    (["--alpha-limit", "0"], "--alpha-limit 0: must be > 0"),
])
def test_simulate_errors_exit_2_and_write_nothing(tmp_path, capsys, arguments, message):
    out = tmp_path / "never"
    assert main(["simulate", "--out", str(out), *arguments]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and message in error[0] and error[0].startswith("flexvehicle simulate: error:")
    assert not out.exists()
