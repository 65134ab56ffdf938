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
    # mode-1 slope node
    assert verdicts["1.0"]["any_grew"] is True and "zeta_1" in verdicts["1.0"]["grew"]
    assert verdicts["5.2"]["any_grew"] is False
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
