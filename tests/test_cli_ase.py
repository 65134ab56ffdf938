"""``flexvehicle ase``: JSON shape, figures, files, and bad input."""

from __future__ import annotations

import json

import pytest

from flexvehicle.cli import main

ISSUE_KEYS = ["mach", "dynamic_pressure", "imu_station", "rate_gain", "rigid", "modes", "critical_rate_gain",
              "critical_mode", "closed_loop_stable"]


def test_json_has_the_issue_shape_and_the_reference_figure(tmp_path, capsys):
    out = tmp_path / "ase"
    code = main(["ase", "--imu-station", "1.0", "--thrust", "90000", "--communication-step", "0",
                 "--stations", "3", "--out", str(out), "--json"])
    assert code == 0
    captured = capsys.readouterr()
    summary = json.loads(captured.out)  # stdout holds only JSON
    assert list(summary)[:len(ISSUE_KEYS)] == ISSUE_KEYS
    assert set(summary) == set(ISSUE_KEYS) | {"details", "provenance"}
    assert summary["provenance"]["command"] == "flexvehicle ase" and summary["provenance"]["options"]["--rate-gain"] == 0.05
    assert summary["mach"] == 3.0 and summary["imu_station"] == 1.0 and summary["rate_gain"] == 0.05
    assert summary["dynamic_pressure"] == pytest.approx(566.2e3, rel=1e-3)  # rho(1000 m) (3 a)^2 / 2
    assert set(summary["rigid"]) == {"gain_margin_db", "phase_margin_deg", "crossover_hz"}
    assert [m["mode"] for m in summary["modes"]] == [1, 2, 3]
    assert set(summary["modes"][0]) == {"mode", "plane", "frequency_hz", "gain_margin_db", "phase_margin_deg"}
    assert summary["modes"][0]["plane"] == "pitch"
    assert summary["modes"][0]["frequency_hz"] == pytest.approx(26.1, abs=0.3)
    # SPEC section 10: 0.124 s without delay, bending 1.
    assert summary["critical_rate_gain"] == pytest.approx(0.124, rel=0.01)
    assert summary["critical_mode"] == "bending 1"
    assert summary["closed_loop_stable"] is True
    # The gain margin of mode 1 is the critical gain's ratio to K.
    assert 0.05 * 10 ** (summary["modes"][0]["gain_margin_db"] / 20) == pytest.approx(summary["critical_rate_gain"], rel=1e-5)
    assert summary["rigid"]["crossover_hz"] is None  # |L| < 1 in the rigid band at this gain
    for name in ("summary.json", "loop_response.csv", "loop_bode.png", "closed_loop_eigenvalues.csv",
                 "station_sweep.csv", "mode1_margin_vs_station.png"):
        assert (out / name).is_file(), name
    assert (out / "loop_bode.png").stat().st_size > 20_000
    assert json.loads((out / "summary.json").read_text()) == summary
    sweep_lines = (out / "station_sweep.csv").read_text().splitlines()
    assert sweep_lines[0].startswith("imu_station [m],mode1_gain_margin_db [dB]")
    assert len(sweep_lines) == 4


def test_readable_report_with_the_cosimulation_delay_and_a_notch(tmp_path, capsys):
    out = tmp_path / "ase"
    assert main(["ase", "--imu-station", "1.0", "--rate-gain", "0.2", "--notch", "25.85", "--stations", "0",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "vehicle holds the fin positions over 1 ms" in text
    assert "notch 25.85 Hz" in text
    assert "undefined" in text
    assert "closed loop at K = 0.2 s: stable" in text  # the notch makes K = 0.2 s safe at 1.0 m
    summary = json.loads((out / "summary.json").read_text())
    assert summary["critical_rate_gain"] == pytest.approx(0.298, rel=0.01)  # between 0.263 and 0.354
    assert not (out / "station_sweep.csv").exists()
    # Without the notch the same gain is unstable.
    assert main(["ase", "--imu-station", "1.0", "--rate-gain", "0.2", "--stations", "0", "--out", str(out),
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["closed_loop_stable"] is False


@pytest.mark.parametrize("argv, message", [
    (["--imu-station", "12"], "imu_station_m = 12.0 m must be within [0, 10] m"),
    (["--notch", "600"], "--notch 600: must be below the Nyquist frequency"),
    (["--communication-step", "3e-4"], "communication_step_s"),
    (["--rate-gain", "-1"], "--rate-gain -1: must be >= 0"),
    (["--sample-period", "0"], "--sample-period 0: must be > 0"),
    (["--mach", "nan"], "--mach nan: must be > 0"),
    (["--modes", "9"], "--modes 9: must be within 1..6"),
])
def test_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, argv, message):
    out = tmp_path / "ase"
    assert main(["ase", "--stations", "2", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("flexvehicle ase: error: ")
    assert message in err
    assert len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_vehicle_unstable_without_the_autopilot(tmp_path, capsys):
    """Beyond Mach 3.935 the rigid vehicle is statically unstable (SPEC section 6): K_crit = 0."""
    out = tmp_path / "ase"
    assert main(["ase", "--mach", "4.0", "--stations", "2", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "unstable without the autopilot (K = 0): a rigid root" in text
    summary = json.loads((out / "summary.json").read_text())
    assert summary["critical_rate_gain"] == 0.0
    assert summary["critical_mode"] == "rigid"
    assert summary["closed_loop_stable"] is False
    assert (out / "mode1_margin_vs_station.png").is_file()
