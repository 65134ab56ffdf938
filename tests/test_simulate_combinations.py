"""Internal loads and variable mass (SPEC section 12) combined with turbulence (SPEC section 13),
and what the C runtime and the Monte Carlo refuse of them (SPEC section 11).

The loads and the variable-mass equations read the wind through the flight inputs, the same
inputs the right-hand side gets, so in turbulence they see the wind held over each interval.
The C runtime flies both (its loads of a burning vehicle are Python's LoadModel of the
quasi-steady models at the C states) but refuses, with one line, variable mass in turbulence or
a gust in the default mode (its C-recorded path has no burn).
"""

import json
from dataclasses import replace

import numpy as np
import pytest

from flexvehicle import loads
from flexvehicle.cli import main
from flexvehicle.dynamics import FlightInputs, ModelOptions, build_model
from flexvehicle.errors import InputError
from flexvehicle.simulate import scenario_a, simulate
from flexvehicle.turbulence import path_to_ned, velocity_angles

STEP_S = 2e-3
RIGID = ModelOptions(elastic=False, n_elements=40)


@pytest.fixture(scope="module")
def rigid_model():
    return build_model(options=RIGID)


@pytest.fixture(scope="module")
def turbulent():
    return replace(scenario_a(), turbulence=3, turbulence_seed=5, wind_ned_m_s=(2.0, -3.0, 0.5))


def _state(row) -> np.ndarray:
    """The rigid model's state vector from a recorded row."""
    return np.array([row["north"], row["east"], -row["altitude"], row["v_north"], row["v_east"], row["v_down"],
                     row["quat_a"], row["quat_b"], row["quat_c"], row["quat_d"], row["p"], row["q"], row["r"]])


def _inputs(row, wind) -> FlightInputs:
    return FlightInputs(row["thrust"], bool(row["motor_on"]), row["air_density"], row["speed_of_sound"], *wind)


def test_loads_in_turbulence_see_the_held_wind(rigid_model, turbulent):
    """The loads columns of a turbulent run are the load model's at the recorded state with the
    recorded (held) wind, not with the mean wind; adding them changes no other column bit for
    bit, and the whole body stays balanced (at L only the thrust's axial part remains)."""
    settings = dict(model=rigid_model, step_s=STEP_S, output_interval_s=0.02, stop_s=0.4)
    plain = simulate(turbulent, **settings).table
    run = simulate(turbulent, load_stations_m=[5.0, 10.0], envelope_stations=5, **settings).table
    for name in plain.dtype.names:
        assert np.array_equal(plain[name], run[name]), name
    model = loads.LoadModel(rigid_model, [5.0])
    gust_effect = []
    for row in run[1::4]:
        held = (row["wind_north"], row["wind_east"], row["wind_down"])
        expected = model.loads(_state(row), _inputs(row, held))
        assert row["shear_z_at_5m"] == pytest.approx(float(expected.shear_z[0]), rel=1e-12, abs=1e-9)
        assert row["bending_y_at_5m"] == pytest.approx(float(expected.bending_y[0]), rel=1e-12, abs=1e-9)
        mean_only = model.loads(_state(row), _inputs(row, turbulent.wind_ned_m_s))
        gust_effect.append(abs(row["bending_y_at_5m"] - float(mean_only.bending_y[0])))
    # severe turbulence (sigma_w of metres per second at about 1000 m/s): a visible share of the moment
    assert max(gust_effect) > 1e-3 * np.max(np.abs(run["bending_y_at_5m"]))
    np.testing.assert_allclose(-run["force_x_at_10m"], run["thrust"], rtol=1e-12)
    assert np.max(np.abs(run["bending_y_at_10m"])) < 1e-9 * np.max(np.abs(run["bending_y_at_5m"]))


def test_variable_mass_in_turbulence(turbulent):
    """The burn follows the thrust only, so the mass history is the calm run's bit for bit; the
    flight feels the wind (alpha differs), alpha0 is relative to the whole wind at t = 0, the wind
    columns are the path components turned into NED plus the mean, and the loads balance."""
    settings = dict(step_s=STEP_S, output_interval_s=STEP_S, stop_s=0.4, variable_mass=True, burn_fractions=2)
    calm = simulate(scenario_a(), RIGID, **settings).table
    run = simulate(turbulent, RIGID, load_stations_m=[10.0], envelope_stations=3, **settings).table
    assert np.array_equal(run["mass"], calm["mass"]) and run["mass"][-1] < run["mass"][0]
    assert np.max(np.abs(run["alpha"] - calm["alpha"])) > 1e-4
    assert run["alpha"][0] == pytest.approx(np.radians(1.0), abs=1e-12)
    for previous, row in zip(run[:-1:37], run[1::37]):
        gamma, chi = velocity_angles(previous["v_north"], previous["v_east"], previous["v_down"])
        expected = np.add(path_to_ned(gamma, chi, row["turbulence_u"], row["turbulence_v"], row["turbulence_w"]),
                          turbulent.wind_ned_m_s)
        assert (row["wind_north"], row["wind_east"], row["wind_down"]) == pytest.approx(tuple(expected), abs=1e-12)
    np.testing.assert_allclose(-run["force_x_at_10m"], run["thrust"], rtol=1e-9, atol=1e-6)
    # held inputs (the co-simulation's way): the held thrust burns the same propellant
    held = simulate(turbulent, RIGID, input_hold_s=4e-3, **{**settings, "output_interval_s": 0.02}).table
    at = {round(t, 6): i for i, t in enumerate(calm["time"])}
    assert held["mass"][-1] == pytest.approx(calm["mass"][at[0.4]], rel=1e-12)
    assert np.max(np.abs(held["turbulence_w"])) > 0.0


def test_variable_mass_refuses_a_prebuilt_constant_mass_model(rigid_model):
    with pytest.raises(InputError, match="pass variable_model=, not model="):
        simulate(scenario_a(), RIGID, model=rigid_model, stop_s=0.01, step_s=1e-3, variable_mass=True)


@pytest.mark.parametrize("scenario_changes, keywords, message", [
    ({"variable_mass": True, "turbulence": 3}, {}, "runtime = 'c' flies turbulence and gusts in the default mode"),
    ({"gust_amplitude_m_s": 5.0, "gust_length_m": 50.0}, {"variable_mass": True},
     "runtime = 'c' flies turbulence and gusts in the default mode at constant mass only"),
])
def test_simulate_runtime_c_refuses_variable_mass_in_turbulence(scenario_changes, keywords, message):
    """Refused before anything is built or compiled (no C compiler needed for the refusal)."""
    with pytest.raises(InputError, match=message) as error:
        simulate(replace(scenario_a(), **scenario_changes), stop_s=0.01, runtime="c", **keywords)
    assert "\n" not in str(error.value) and "use runtime = 'python'" in str(error.value)


@pytest.mark.parametrize("arguments, scenario, message", [
    (["--variable-mass"], {"turbulence": 3},
     "--runtime c flies turbulence and gusts at constant mass only without --input-hold (--variable-mass): "
     "use --runtime python, or --input-hold"),
    ([], {"turbulence": 3, "variable_mass": True},
     "--runtime c flies turbulence and gusts at constant mass only without --input-hold (the scenario's "
     "variable_mass)"),
])
def test_cli_runtime_c_refuses_variable_mass_in_turbulence(tmp_path, capsys, arguments, scenario, message):
    out = tmp_path / "never"
    if scenario is not None:
        path = tmp_path / "s.json"
        path.write_text(json.dumps(scenario), encoding="utf-8")
        arguments = [*arguments, "--config", str(path)]
    assert main(["simulate", "--rigid", "--stop", "0.01", "--step", "1e-3", "--runtime", "c", "--out", str(out),
                 *arguments]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and message in error[0], error
    assert not out.exists()


@pytest.mark.parametrize("runtime, key, value, message", [
    ("c", "variable_mass", True, "the Monte Carlo runs fly constant mass only"),
    ("python", "variable_mass", True, "the Monte Carlo runs fly constant mass only"),
])
def test_montecarlo_refuses_variable_mass_at_config_load(tmp_path, runtime, key, value, message):
    from flexvehicle.montecarlo import load_config

    data = {"scenario": {"duration_s": 0.2, key: value}, "simulation": {"runtime": runtime},
            "dispersions": {"thrust_scale": {"distribution": "normal", "mean": 1.0, "std": 0.03}}}
    path = tmp_path / "mc.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    with pytest.raises(InputError, match=message.replace("(", r"\(").replace(")", r"\)")) as error:
        load_config(path)
    assert "\n" not in str(error.value)
    # the same configuration without the key loads
    data["scenario"].pop(key)
    path.write_text(json.dumps(data), encoding="utf-8")
    assert load_config(path).runtime == runtime
