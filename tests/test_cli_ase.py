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
    assert set(summary) == set(ISSUE_KEYS) | {"details", "requirements", "provenance"}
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
    for name in ("summary.json", "loop_response.csv", "loop_bode.png", "nichols.png", "closed_loop_eigenvalues.csv",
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


@pytest.fixture(scope="module")
def default_case(tmp_path_factory):
    """``flexvehicle ase --imu-station 1.0 --stations 0 --export models.npz --json``, once for the
    two tests that read it (the requirements table and the .npz export): ``(out, export, summary)``.
    --export only adds the file; the analysis and summary are those of the run without it."""
    import contextlib
    import io

    folder = tmp_path_factory.mktemp("ase_default")
    out, export = folder / "ase", folder / "models.npz"
    printed = io.StringIO()
    with contextlib.redirect_stdout(printed):
        code = main(["ase", "--imu-station", "1.0", "--stations", "0", "--out", str(out), "--export", str(export),
                     "--json"])
    assert code == 0
    return out, export, json.loads(printed.getvalue())


def test_requirements_table_for_the_default_case(tmp_path, capsys, default_case):
    """Issue 18's default case (gyro at 1.0 m, K = 0.05 s, the co-simulation's fin hold): mode 1 is
    phase-stabilized with 43.8 deg at 25.5 Hz, short of 60 deg; a 40 deg requirement passes it."""
    shared_out, _, summary = default_case
    out = tmp_path / "ase"
    rows = {(row["band"], row["margin"]): row for row in summary["requirements"]["rows"]}
    mode1 = rows[("bending 1", "phase")]
    assert mode1["stabilization"] == "phase" and mode1["required"] == 60.0 and mode1["passed"] is False
    assert mode1["value"] == pytest.approx(43.8, abs=0.3) and mode1["frequency_hz"] == pytest.approx(25.52, abs=0.05)
    assert summary["modes"][0]["phase_margin_deg"] == pytest.approx(43.8, abs=0.3)  # positive: a stable loop
    assert rows[("rigid", "gain")]["passed"] is True and rows[("rigid", "gain")]["value"] == pytest.approx(31.8, abs=0.1)
    assert rows[("bending 2", "gain")]["stabilization"] == "gain" and rows[("bending 2", "gain")]["required"] == 8.0
    assert summary["requirements"]["all_passed"] is False
    assert (shared_out / "nichols.png").stat().st_size > 20_000
    assert main(["ase", "--imu-station", "1.0", "--stations", "0", "--out", str(out), "--require-structural", "8",
                 "40"]) == 0
    text = capsys.readouterr().out
    assert "requirements: all met" in text and "FAIL" not in text


def test_sweep_finds_the_stable_window_along_scenario_a(tmp_path, capsys):
    """Issue 18: beyond Mach 3.49 the open loop is unstable; with the gyro at 2.5 m the window at
    t = 4 s (Mach 3.67, thrust just off) is empty or starts above zero (K_min > 0, bounded below by
    the rigid divergence root), while at t = 0 it is [0, K_crit]."""
    out = tmp_path / "ase"
    assert main(["ase", "--stations", "0", "--sweep", "--sweep-times", "0,4", "--sweep-mach", "3,4",
                 "--sweep-altitude", "1000", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    start, burnout = summary["window"]["trajectory"]
    assert start["mach"] == 3.0 and start["k_min_s"] == 0.0 and start["upper_mode"] == "bending 1"
    assert start["k_max_s"] == pytest.approx(summary["critical_rate_gain"], rel=0.02)  # thrust on vs off
    assert burnout["mach"] == pytest.approx(3.67, abs=0.02)
    assert burnout["k_min_s"] is None or burnout["k_min_s"] > 0.0
    assert burnout["stable_at_gain"] is False  # K = 0.05 s cannot hold it
    grid3, grid4 = summary["window"]["grid"]
    assert grid3["k_min_s"] == 0.0 and grid4["k_min_s"] is None  # Mach 4: no rate gain is stable
    for name in ("window_trajectory.csv", "window_trajectory.png", "window_grid.csv", "window_grid.png"):
        assert (out / name).stat().st_size > 0, name
    assert (out / "window_trajectory.csv").read_text().splitlines()[0].startswith("time [s],mach,altitude [m]")


@pytest.mark.parametrize("suffix", [".npz", ".mat"])
def test_export_loads_into_python_control_with_the_same_margins(tmp_path, capsys, suffix, request):
    import control
    import numpy as np

    if suffix == ".npz":      # the module's one run of the default case with --export models.npz
        _, path, summary = request.getfixturevalue("default_case")
    else:
        path = tmp_path / f"models{suffix}"
        out = tmp_path / "ase"
        assert main(["ase", "--imu-station", "1.0", "--stations", "0", "--out", str(out), "--export", str(path),
                     "--json"]) == 0
        summary = json.loads(capsys.readouterr().out)
    if suffix == ".npz":
        data = dict(np.load(path))
        names = [str(n) for n in data["plant_states"]]
    else:
        from scipy.io import loadmat
        data = loadmat(path)
        names = [str(np.squeeze(n)) for n in np.ravel(data["plant_states"])]
    dt = float(np.squeeze(data["loop_dt"]))
    assert dt == 1e-3
    loop = control.ss(data["loop_A"], data["loop_B"], data["loop_C"], data["loop_D"], dt)
    # The exported loop's mode-1 gain margin: K_crit / K of the report.
    omega = 2 * np.pi * np.linspace(20.0, 30.0, 2001)
    response = control.frequency_response(loop, omega).complex.reshape(-1)
    crossing = np.argmin(np.abs(np.angle(-response)))
    assert -20 * np.log10(abs(response[crossing])) == pytest.approx(summary["modes"][0]["gain_margin_db"], abs=0.02)
    assert names[:5] == ["v", "w", "p", "q", "r"] and "zeta_1" in names
    plant = control.ss(data["plant_A"], data["plant_B"], data["plant_C"], data["plant_D"])
    assert plant.ninputs == 3 and plant.noutputs == 3 and plant.nstates == len(names)


def test_export_with_a_wrong_suffix_exits_2(tmp_path, capsys):
    out = tmp_path / "ase"
    assert main(["ase", "--stations", "0", "--out", str(out), "--export", str(tmp_path / "m.txt")]) == 2
    assert "--export" in capsys.readouterr().err and not out.exists()


def test_outer_loop_raises_the_closed_loop_divergence_pressure(tmp_path, capsys):
    """Mach 3.3 (Table 9's case), gyro at 2.5 m, K = 0.05 s: open-loop static divergence at
    1.083e6 Pa (eigenvalues, speed held); the rate loop alone 1.14e6 Pa; with the attitude
    schedule the closed loop holds to 1.99e6 Pa, where a slow rigid oscillation goes unstable."""
    out = tmp_path / "ase"
    schedule = "4e5:0.5,6e5:1,8e5:2,1e6:3"
    assert main(["ase", "--mach", "3.3", "--altitude", "0", "--divergence", "--attitude-schedule", schedule,
                 "--stations", "0", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    divergence = summary["divergence"]
    assert divergence["open_loop_pa"] == pytest.approx(1.083e6, rel=0.005)
    assert divergence["closed_loop_pa"] == pytest.approx(1.99e6, rel=0.01)
    assert divergence["closed_loop_mode"] == "rigid"
    qbar = summary["dynamic_pressure"]  # 771 kPa at sea level: between the 6e5 and 8e5 breakpoints
    assert summary["outer_loop"]["attitude_gain_here"] == pytest.approx(1.0 + (qbar - 6e5) / 2e5, rel=1e-12)
    assert main(["ase", "--mach", "3.3", "--altitude", "0", "--divergence", "--stations", "0", "--out", str(out),
                 "--json"]) == 0
    rate_only = json.loads(capsys.readouterr().out)["divergence"]
    assert rate_only["closed_loop_pa"] == pytest.approx(1.14e6, rel=0.01)
    assert "outer_loop" not in json.loads((out / "summary.json").read_text())


@pytest.mark.parametrize("argv, message", [
    (["--attitude-schedule", "1e5:1,2e5:2"], "must be 4 QBAR:GAIN pairs"),
    (["--attitude-schedule", "4e5:1,3e5:1,5e5:1,6e5:1"], "non-decreasing"),
    (["--sweep", "--sweep-times", "0,x"], "--sweep-times"),
])
def test_outer_loop_and_sweep_bad_input_exits_2(tmp_path, capsys, argv, message):
    out = tmp_path / "ase"
    assert main(["ase", "--stations", "0", "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1 and not out.exists()
