"""The C wind field (native/runtime/wind.c) against flexvehicle.turbulence, and turbulent flights
on the C runtime against the Python simulator (SPEC sections 11 and 13).

The field itself is compared bit for bit: the Dryden intensities and lengths at random altitudes
in the three altitude regimes and every severity (with and without overrides), and random
sequences of advances (random flown distances, altitudes crossing the regimes, the normals of
the same seeded generator) with the path components (gust included) and the NED wind at random
path angles. The flights (scenario A, elastic and rigid, turbulence and a gust) agree with the
Python simulator to the C runtime's round-off (every recorded column within 1e-10 of its scale,
the same steps and end), the same seed gives the same bytes and another seed another field.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from flexvehicle import dynamics
from flexvehicle.turbulence import WindField, WindSettings
from shared_results import scenario_model
from standalone_support import assert_tables_agree

wind = pytest.importorskip("flexvehicle.runtime.wind")
try:
    wind._functions()
except Exception as error:  # no C compiler: the whole module is skipped with the reason
    pytest.skip(f"C runtime unavailable: {error}", allow_module_level=True)

from flexvehicle.runtime.wind import CWindField, c_scales  # noqa: E402


def random_settings(rng, overrides: bool) -> WindSettings:
    sigma = tuple(rng.uniform(0.5, 5.0, 3) * (rng.random(3) < 0.5)) if overrides else (0.0, 0.0, 0.0)
    length = tuple(rng.uniform(50.0, 900.0, 3) * (rng.random(3) < 0.5)) if overrides else (0.0, 0.0, 0.0)
    return WindSettings(turbulence=int(rng.integers(0, 4)), seed=int(rng.integers(0, 2**31)), sigma_m_s=sigma,
                        length_m=length, mean_wind_ned_m_s=tuple(rng.normal(0.0, 5.0, 3)),
                        gust_amplitude_m_s=float(rng.normal(0.0, 10.0)), gust_length_m=float(rng.uniform(20.0, 300.0)),
                        gust_start_m=float(rng.uniform(0.0, 500.0)), gust_direction=int(rng.integers(1, 4)))


def test_scales_equal_python_bit_for_bit():
    rng = np.random.default_rng(20)
    # below 10 ft, low (<= 1000 ft), between, medium/high (>= 2000 ft, the chart's nodes and beyond)
    altitudes = np.concatenate([[-5.0, 0.0, 2.0, 304.8, 609.6, 22860.0, 30000.0],
                                rng.uniform(0.0, 300.0, 30), rng.uniform(300.0, 620.0, 30),
                                rng.uniform(600.0, 25000.0, 60)])
    for overrides in (False, True):
        for _ in range(20):
            settings = random_settings(rng, overrides)
            for altitude in altitudes:
                assert c_scales(settings, altitude) == settings._scales_tuple(float(altitude)), (settings, altitude)


def test_advance_path_components_and_ned_equal_python_bit_for_bit():
    rng = np.random.default_rng(21)
    for case in range(12):
        settings = random_settings(rng, overrides=case % 3 == 2)
        altitude = float(rng.uniform(0.0, 3000.0))
        python = WindField(settings, altitude)
        c = CWindField(WindField(settings, altitude))  # its own copy of the generator: the same stream
        for step in range(400):
            distance = float(rng.choice([0.0, rng.uniform(0.0, 2.0), rng.uniform(0.0, 400.0)], p=[0.05, 0.8, 0.15]))
            altitude = float(np.clip(altitude + rng.normal(0.0, 30.0), 0.0, 25000.0))
            normals = c.field.rng.standard_normal(5) if distance > 0.0 else np.zeros(5)
            python.advance(distance, altitude)
            assert c.advance(distance, altitude, normals) == (5 if distance > 0.0 else 0)
            assert c.path_components() == python.path_components(), (case, step)
            gamma, chi = rng.uniform(-1.5, 1.5), rng.uniform(-np.pi, np.pi)
            assert c.ned(gamma, chi) == python.ned(gamma, chi), (case, step)
        c.sync()
        state, expected = c.field.state_dict(), python.state_dict()
        for key in ("distance_m", "x_u", "x_v", "x_w", "scales"):
            assert state[key] == expected[key], key


def test_refused_advance_leaves_the_field_unchanged():
    c = CWindField(WindField(WindSettings(turbulence=2, seed=1), 100.0))
    before = c.path_components(), c.struct.distance
    for distance, altitude in ((-1.0, 100.0), (float("nan"), 100.0), (float("inf"), 100.0), (1.0, float("nan"))):
        assert c.advance(distance, altitude, np.ones(5)) == -1
    assert (c.path_components(), c.struct.distance) == before


# The Python runs take their model from tests/shared_results.scenario_model: the model simulate
# builds for itself, built once per options for this file (a 200-element modal analysis each);
# the C runs build theirs as usual (from the cached export).
SCENARIOS = {
    "moderate": dict(turbulence=2, turbulence_seed=3),
    "severe_and_gust": dict(turbulence=3, turbulence_seed=11, gust_amplitude_m_s=15.0, gust_length_m=150.0,
                            gust_start_m=100.0, gust_direction=2, wind_ned_m_s=(3.0, -4.0, 0.5)),
    "gust_only": dict(gust_amplitude_m_s=20.0, gust_length_m=120.0, gust_start_m=50.0, gust_direction=3),
}


@pytest.mark.parametrize("name, elastic", [("moderate", True), ("severe_and_gust", False), ("gust_only", True)])
def test_turbulent_flight_on_the_c_runtime_gives_the_python_results(name, elastic):
    from flexvehicle.simulate import scenario_a, simulate

    scenario = replace(scenario_a(), **SCENARIOS[name])
    options = dynamics.ModelOptions(elastic=elastic)
    python = simulate(scenario, options, stop_s=0.6, step_s=5e-4, output_interval_s=5e-3,
                      model=scenario_model(scenario, options))  # built once per options
    c_run = simulate(scenario, options, stop_s=0.6, step_s=5e-4, output_interval_s=5e-3, runtime="c")
    assert_tables_agree(c_run.table, python.table)
    for column in ("wind_north", "wind_east", "wind_down", "turbulence_u", "turbulence_v", "turbulence_w"):
        np.testing.assert_allclose(c_run.table[column], python.table[column], rtol=0, atol=1e-11, err_msg=column)
    assert np.ptp(c_run.table["wind_down"]) > 0.5  # the field moved
    assert (c_run.diverged, c_run.t_end_s, c_run.reason) == (python.diverged, python.t_end_s, python.reason)


def test_turbulent_c_flight_same_seed_same_bytes_other_seed_differs():
    from flexvehicle.simulate import scenario_a, simulate

    scenario = replace(scenario_a(), turbulence=3, turbulence_seed=5)
    options = dynamics.ModelOptions(elastic=False)
    kwargs = dict(stop_s=0.4, step_s=1e-3, output_interval_s=1e-3, runtime="c")
    a, b = simulate(scenario, options, **kwargs), simulate(scenario, options, **kwargs)
    assert a.table.tobytes() == b.table.tobytes()
    other = simulate(replace(scenario, turbulence_seed=6), options, **kwargs)
    assert not np.array_equal(a.table["wind_down"], other.table["wind_down"])
    assert not np.array_equal(a.table["alpha"], other.table["alpha"])


def test_turbulent_divergence_stops_both_runtimes_at_the_same_step():
    """A tight alpha limit in severe turbulence: the same step, message and last row."""
    from flexvehicle.simulate import scenario_a, simulate

    scenario = replace(scenario_a(), turbulence=3, turbulence_seed=2, alpha_limit_deg=1.02)
    options = dynamics.ModelOptions(elastic=False)
    python = simulate(scenario, options, stop_s=2.0, step_s=1e-3, output_interval_s=1e-2,
                      model=scenario_model(scenario, options))
    c_run = simulate(scenario, options, stop_s=2.0, step_s=1e-3, output_interval_s=1e-2, runtime="c")
    assert python.diverged and "exceeded the limit" in python.reason
    assert (c_run.t_end_s, c_run.reason) == (python.t_end_s, python.reason)
    assert_tables_agree(c_run.table, python.table)


def test_turbulent_closed_loop_on_the_c_runtime():
    """The input-hold mode (the autopilot's loop) with the field in Python and the vehicle in C."""
    from flexvehicle.autopilot import AutopilotParameters
    from flexvehicle.simulate import scenario_a, simulate

    scenario = replace(scenario_a(), turbulence=2, turbulence_seed=9)
    autopilot = AutopilotParameters(rate_gain_s=0.05, sample_period_s=1e-3)
    python = simulate(scenario, stop_s=0.2, autopilot=autopilot, model=scenario_model(scenario))
    c_run = simulate(scenario, stop_s=0.2, autopilot=autopilot, runtime="c")
    assert_tables_agree(c_run.table, python.table)


def test_normals_left_over_come_first_then_the_same_stream():
    """An advance of zero distance takes no normals: those left over in a block are handed out
    first in the next, so the C field takes exactly the Python field's stream."""
    settings = WindSettings(turbulence=2, seed=4)
    reference = WindField(settings, 100.0).rng.standard_normal(40)
    c = CWindField(WindField(settings, 100.0))
    block = c._normals(15)
    assert np.array_equal(block, reference[:15])
    c._pending = block[7:]  # 7 taken by the C run
    assert np.array_equal(c._normals(20), reference[7:27])
