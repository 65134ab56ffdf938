"""``flexvehicle simulate --rate-gain K``: the monolithic closed loop (SPEC section 10)."""

import json

import pytest

from flexvehicle.cli import main
from flexvehicle.results import read_csv


def test_closed_loop_runs_report_bending_growth_by_gyro_station(tmp_path, capsys):
    verdicts = {}
    for station in ("1.0", "5.2"):
        out = tmp_path / f"imu{station}"
        code = main(["simulate", "--elastic", "--rate-gain", "0.2", "--imu-station", station, "--stop", "0.5",
                     "--out", str(out), "--json"])
        assert code == 0
        run = json.loads(capsys.readouterr().out)["runs"]["elastic"]
        verdicts[station] = run["bending_growth"]
        for name in ("elastic.csv", "closed_loop_elastic.png", "bending_envelope.png", "fig11_alpha.png"):
            assert (out / name).is_file(), name
        table, units = read_csv(out / "elastic.csv")
        assert units["fin_pitch"] == "rad" and units["imu_q"] == "rad/s"
        assert abs(table["fin_pitch"]).max() > 0.0
    # K = 0.2 s is above K_crit (about 0.14 s) with the gyro at 1 m, far below it (about 1 s) at the
    # mode-1 slope node. At 1 m the mode grows within the first 0.1 s window into the fin-rate limit
    # cycle, which the rest of the run sustains (issue 18: "sustained", not "grew" beside a decay).
    assert verdicts["1.0"]["coordinates"]["zeta_1"]["verdict"] in ("grew", "sustained")
    assert verdicts["1.0"]["all_decayed"] is False
    assert verdicts["5.2"]["any_grew"] is False
    assert verdicts["5.2"]["coordinates"]["zeta_1"]["verdict"] == "decayed"
    assert verdicts["5.2"]["coordinates"]["zeta_1"]["growth_rate"] < 0.0


@pytest.mark.parametrize("arguments, message", [
    (["--rate-gain", "-1"], "--rate-gain -1: must be >= 0"),
    (["--rate-gain", "0.1", "--notch", "900"], "--notch 900: must be below the Nyquist frequency"),
    (["--rate-gain", "0.1", "--imu-station", "11"], "imu_station_m = 11.0 m must be within [0, 10] m"),
])
def test_closed_loop_errors_exit_2_and_write_nothing(tmp_path, capsys, arguments, message):
    out = tmp_path / "never"
    assert main(["simulate", "--stop", "0.1", "--out", str(out), *arguments]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and message in error[0], error
    assert not out.exists()


@pytest.mark.parametrize("sigma, verdict", [(4.0, "grew"), (-2.3, "decayed"), (0.0, "sustained")])
def test_growth_rate_is_an_exponential_fit_to_the_envelope_before_saturation(sigma, verdict):
    """A 25 Hz oscillation growing (or decaying) at sigma, capped at 5 times its start amplitude
    (a rate-limited limit cycle), on a slowly varying trend, recorded every 10 ms."""
    import math

    import numpy as np

    from flexvehicle.closed_loop import growth_of

    t = np.arange(0.0, 2.0, 0.01)
    amplitude = np.minimum(np.exp(sigma * t), 5.0)
    values = 1e-4 * (amplitude * np.sin(2 * math.pi * 25.3 * t + 0.3) + 3.0 * t)
    result = growth_of(t, values)
    assert result["verdict"] == verdict
    assert result["grew"] is (verdict == "grew")
    if sigma != 0.0:
        assert result["growth_rate"] == pytest.approx(sigma, rel=0.06)
    else:
        assert abs(result["growth_rate"]) < 0.1


def test_the_monolithic_closed_loop_feeds_the_gain_schedule_its_dynamic_pressure():
    """The outer loop's gain is scheduled over dynamic pressure (SPEC 10, issue 18): scenario A
    flies at qbar > 6e5 Pa, so a schedule whose first breakpoint (0 Pa) has another gain but which
    reaches 2.0 by 1e5 Pa must fly exactly as the constant schedule 2.0, on both runtimes.
    (Fed no dynamic pressure, the schedule read 0 Pa and flew the first breakpoint's gain.)"""
    import numpy as np

    from flexvehicle.autopilot import AutopilotParameters
    from flexvehicle.simulate import scenario_a, simulate

    def autopilot(first_gain):
        return AutopilotParameters(rate_gain_s=0.05, sample_period_s=1e-3,
                                   schedule_pressure_pa=(0.0, 1e5, 2e5, 3e5),
                                   attitude_gain=(first_gain, 2.0, 2.0, 2.0))

    for runtime in ("python", "c"):
        constant = simulate(scenario_a(), stop_s=0.3, autopilot=autopilot(2.0), runtime=runtime).table
        scheduled = simulate(scenario_a(), stop_s=0.3, autopilot=autopilot(0.0), runtime=runtime).table
        assert float(np.min(constant["dynamic_pressure"])) > 3e5
        for name in constant.dtype.names:
            assert np.array_equal(constant[name], scheduled[name], equal_nan=True), (runtime, name)
        no_outer = simulate(scenario_a(), stop_s=0.3, runtime=runtime,
                            autopilot=AutopilotParameters(rate_gain_s=0.05, sample_period_s=1e-3)).table
        assert not np.array_equal(constant["fin_pitch"], no_outer["fin_pitch"])  # the outer loop acts
