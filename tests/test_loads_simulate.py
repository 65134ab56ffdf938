"""Loads in the flight simulation and ``flexvehicle simulate --load-stations`` (SPEC section 12)."""

import json

import numpy as np
import pytest

from flexvehicle import loads
from flexvehicle.cli import main
from flexvehicle.dynamics import ModelOptions, build_model
from flexvehicle.results import read_csv
from flexvehicle.simulate import scenario_a, simulate


@pytest.fixture(scope="module")
def model():
    return build_model(options=ModelOptions(n_bending_modes=2, n_torsion_modes=1, n_elements=100))


@pytest.fixture(scope="module")
def runs(model):
    plain = simulate(scenario_a(), model=model, step_s=1e-3, output_interval_s=0.01, stop_s=0.3)
    with_loads = simulate(scenario_a(), model=model, step_s=1e-3, output_interval_s=0.01, stop_s=0.3,
                          load_stations_m=[2.0, 5.0, 10.0], envelope_stations=11)
    return plain, with_loads


def test_loads_change_nothing_else_bit_for_bit(runs):
    plain, with_loads = runs
    assert plain.loads_envelope is None
    for name in plain.table.dtype.names:
        assert np.array_equal(plain.table[name], with_loads.table[name]), name
    extra = set(with_loads.table.dtype.names) - set(plain.table.dtype.names)
    assert extra == set(loads.column_names([2.0, 5.0, 10.0]))
    assert with_loads.units["bending_y_at_5m"] == "N.m" and with_loads.units["shear_z_at_2m"] == "N"


def test_columns_and_envelope_agree_with_the_load_model(runs, model):
    """Columns equal LoadModel on the recorded state; the envelope at 5 m is the largest resultant
    of the 5 m columns; at L only the thrust's axial part remains (free end)."""
    _, run = runs
    table = run.table
    bending = np.hypot(table["bending_y_at_5m"], table["bending_z_at_5m"])
    envelope = run.loads_envelope["table"]
    at_5 = int(np.flatnonzero(envelope["station"] == 5.0)[0])
    assert envelope["max_bending"][at_5] == bending.max()
    assert envelope["time_max_bending"][at_5] == table["time"][np.argmax(bending)]
    assert envelope["max_abs_torque"][at_5] == np.abs(table["torque_at_5m"]).max()
    assert bending.max() > 1e4
    np.testing.assert_allclose(-table["force_x_at_10m"], table["thrust"], rtol=1e-12)
    assert np.max(np.abs(table["bending_y_at_10m"])) < 1e-9 * bending.max()
    assert np.all(envelope["max_bending"] >= 0.0) and envelope["max_bending"][0] == 0.0


def test_simulate_cli_writes_loads_columns_envelope_and_plot(tmp_path, capsys):
    out = tmp_path / "sim"
    code = main(["simulate", "--elastic", "--modes", "2", "--stop", "0.1", "--step", "1e-3",
                 "--load-stations", "2.5,7.5", "--envelope-stations", "21", "--out", str(out), "--json"])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    peaks = summary["runs"]["elastic"]["loads"]
    assert peaks["max_bending"]["value"] > 1e4 and 0.0 < peaks["max_bending"]["station_m"] < 10.0
    table, units = read_csv(out / "elastic.csv")
    assert units["bending_z_at_7.5m [N.m]".split(" [")[0]] == "N.m" and "torque_at_2.5m" in table.dtype.names
    envelope, env_units = read_csv(out / "elastic_loads_envelope.csv")
    assert len(envelope) == 21 and env_units["max_bending"] == "N.m"
    assert envelope["max_bending"].max() == pytest.approx(peaks["max_bending"]["value"], rel=1e-15)
    assert (out / "loads_envelope.png").stat().st_size > 10000


@pytest.mark.parametrize("arguments, message", [
    (["--load-stations", "2.5,x"], "--load-stations '2.5,x': 'x' is not a number"),
    (["--load-stations", "12"], "load station 12.0 m must be within [0, 10] m"),
    (["--load-stations", "5,5"], "a station is given twice"),
    (["--load-stations", "5", "--envelope-stations", "1"], "--envelope-stations 1: must be >= 2"),
])
def test_bad_load_options_exit_2_and_write_nothing(tmp_path, capsys, arguments, message):
    out = tmp_path / "never"
    assert main(["simulate", "--rigid", "--stop", "0.01", "--step", "1e-3", "--out", str(out), *arguments]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and message in error[0], error
    assert not out.exists()
