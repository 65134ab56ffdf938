"""Turbulence and gusts in the monolithic simulation (SPEC section 13, scenario keys)."""

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from flexvehicle.dynamics import ModelOptions, build_model
from flexvehicle.errors import InputError
from flexvehicle.simulate import load_scenario, scenario_a, simulate
from flexvehicle.turbulence import one_minus_cosine, path_to_ned, velocity_angles


@pytest.fixture(scope="module")
def rigid_model():
    return build_model(options=ModelOptions(elastic=False, n_elements=40))


def _fly(model, scenario, stop_s=0.8, step_s=1e-3):
    return simulate(scenario, model=model, step_s=step_s, output_interval_s=step_s, stop_s=stop_s)


def test_same_seed_same_flight_bit_for_bit_other_seed_differs(rigid_model):
    scenario = replace(scenario_a(), turbulence=3, turbulence_seed=5)
    a, b = _fly(rigid_model, scenario), _fly(rigid_model, scenario)
    assert a.table.tobytes() == b.table.tobytes()
    c = _fly(rigid_model, replace(scenario, turbulence_seed=6))
    assert not np.array_equal(a.table["alpha"], c.table["alpha"])


def test_wind_columns_are_the_path_components_in_ned(rigid_model):
    scenario = replace(scenario_a(), turbulence=2, turbulence_seed=1, wind_ned_m_s=(3.0, -4.0, 0.5))
    table = _fly(rigid_model, scenario).table
    for previous, row in zip(table[:-1:97], table[1::97]):  # turned with the angles one step before
        gamma, chi = velocity_angles(previous["v_north"], previous["v_east"], previous["v_down"])
        expected = np.add(path_to_ned(gamma, chi, row["turbulence_u"], row["turbulence_v"], row["turbulence_w"]),
                          (3.0, -4.0, 0.5))
        assert (row["wind_north"], row["wind_east"], row["wind_down"]) == pytest.approx(tuple(expected), abs=1e-12)
    # the initial angles are relative to the whole wind at t = 0
    assert table["alpha"][0] == pytest.approx(math.radians(1.0), abs=1e-12)
    assert table["beta"][0] == pytest.approx(math.radians(0.5), abs=1e-12)


def test_vertical_gust_lowers_alpha_by_about_its_angle(rigid_model):
    """A 1 - cos gust of 20 m/s down at about 1000 m/s: the recorded gust follows the exact shape
    of the flown distance (integrated from the recorded airspeed) and alpha falls below the
    no-gust run by a fraction of the gust angle 20 / V (the vehicle weathercocks into it)."""
    vm, dm, start = 20.0, 150.0, 200.0
    base = scenario_a()
    gusty = replace(base, gust_amplitude_m_s=vm, gust_length_m=dm, gust_start_m=start, gust_direction=3)
    step = 1e-3
    calm, run = _fly(rigid_model, base, 0.6, step).table, _fly(rigid_model, gusty, 0.6, step).table
    distance = np.concatenate([[0.0], np.cumsum(run["airspeed"][:-1] * step)])
    assert run["turbulence_w"] == pytest.approx(one_minus_cosine(distance, vm, dm, start), abs=0.02)
    assert run["turbulence_u"].tolist() == [0.0] * len(run) and run["turbulence_v"].tolist() == [0.0] * len(run)
    peak = np.argmax(run["turbulence_w"])
    assert run["turbulence_w"][peak] == pytest.approx(vm, rel=1e-3)
    drop = calm["alpha"][peak] - run["alpha"][peak]
    assert 0.3 * vm / run["airspeed"][peak] < drop < 1.05 * vm / run["airspeed"][peak]


def test_scenario_file_turbulence_keys(tmp_path):
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"turbulence": "moderate", "turbulence_seed": 4, "turbulence_length_m": [0, 0, 300],
                                "gust_amplitude_m_s": 5.0, "gust_length_m": 100.0, "gust_direction": 2}))
    scenario = load_scenario(path)
    assert (scenario.turbulence, scenario.turbulence_seed, scenario.turbulence_length_m) == (2, 4, (0.0, 0.0, 300.0))
    for content, text in (({"turbulence": "stormy"}, "turbulence = 'stormy'"),
                          ({"turbulence_seed": 1.5}, "turbulence_seed = 1.5 must be an integer"),
                          ({"turbulence_sigma_m_s": [1, 2]}, "turbulence_sigma_m_s = a list of 2 items must be a list of 3"),
                          ({"gust_amplitude_m_s": 3.0}, "gust_length_m = 0.0 must be > 0"),
                          ({"gust_direction": 0, "gust_amplitude_m_s": 1.0, "gust_length_m": 5.0},
                           "gust_direction = 0")):
        path.write_text(json.dumps(content))
        with pytest.raises(InputError, match=f"scenario file {path}: .*{text}"):
            load_scenario(path)
