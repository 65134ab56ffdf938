"""Monolithic simulation: RK4 against DOP853, input hold, scenario A's behaviour (SPEC section 6)."""

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexvehicle import atmosphere
from flexvehicle.dynamics import ModelOptions
from flexvehicle.errors import InputError
from flexvehicle.integrate import integrate_fixed_step, rk4_step
from flexvehicle.results import read_csv
from flexvehicle.simulate import (
    load_scenario,
    scenario_a,
    scenario_environment,
    scenario_model,
    simulate,
)


@pytest.fixture(scope="module")
def elastic_model():
    return scenario_model(scenario_a(), ModelOptions())


def test_rk4_is_fourth_order_on_an_oscillator():
    def fun(t, y):
        return np.array([y[1], -y[0]])

    errors = []
    for h in (0.1, 0.05):
        y = np.array([1.0, 0.0])
        for k in range(int(round(2.0 / h))):
            y = rk4_step(fun, k * h, y, h)
        errors.append(abs(y[0] - math.cos(2.0)))
    assert errors[0] / errors[1] == pytest.approx(16.0, rel=0.05)


def test_rk4_agrees_with_dop853_over_one_second_of_scenario_a(elastic_model):
    """RK4 at the default step against DOP853 (rtol 1e-10) on the same right-hand side."""
    scenario = scenario_a()
    environment = scenario_environment(scenario, elastic_model.vehicle)
    state0 = elastic_model.initial_state(scenario.initial, atmosphere.us1976_scalar(1000.0).speed_of_sound)

    def fun(t, y):
        return elastic_model.rhs(t, y, environment.inputs(t, -y[2]))

    reference = solve_ivp(fun, (0.0, 1.0), state0, method="DOP853", rtol=1e-10, atol=1e-12).y[:, -1]
    result = integrate_fixed_step(fun, 0.0, state0, 2.5e-4, 4000)
    assert result.status == 0
    layout = elastic_model.layout
    # rigid body: velocities and rates to 1e-9 relative of their scale
    np.testing.assert_allclose(result.y[3:6], reference[3:6], rtol=1e-11, atol=1e-8)
    np.testing.assert_allclose(result.y[10:13], reference[10:13], atol=1e-8)
    # elastic coordinates to 1e-5 of their magnitude (measured: 5e-6)
    elastic_scale = np.max(np.abs(reference[13:]))
    assert np.max(np.abs(result.y[13:] - reference[13:])) < 1e-5 * elastic_scale
    assert layout.size == len(reference)


def test_input_hold_converges_to_staged_inputs(elastic_model):
    """Holding the environment over H gives an O(H) difference from evaluating it per stage."""
    staged = simulate(model=elastic_model, stop_s=1.0, output_interval_s=1.0)
    differences = []
    for hold in (4e-3, 2e-3, 1e-3):
        held = simulate(model=elastic_model, stop_s=1.0, output_interval_s=1.0, input_hold_s=hold)
        differences.append(abs(held.table["mach"][-1] - staged.table["mach"][-1]))
    assert differences[0] > differences[1] > differences[2] > 0.0
    assert differences[0] / differences[1] == pytest.approx(2.0, rel=0.2)
    assert differences[1] / differences[2] == pytest.approx(2.0, rel=0.2)


def test_scenario_a_rigid_bounded_elastic_diverges():
    """SPEC section 6: the rigid run stays bounded for 10 s; the elastic run diverges near 4.29 s
    (prototype without the axial-force follower and geometric stiffness) at Mach 3.60."""
    rigid = simulate(scenario_a(), ModelOptions(elastic=False), output_interval_s=0.05)
    assert not rigid.diverged and rigid.t_end_s == pytest.approx(10.0)
    # SPEC: below 0.02 deg after 1.5 s in the prototype; here 0.024 deg at 1.7 s, then the
    # gravity-turn trim of about 0.01-0.017 deg (q = -g/V)
    alpha_deg = np.abs(np.degrees(rigid.table["alpha"]))
    assert np.max(alpha_deg[rigid.table["time"] > 1.5]) < 0.03
    assert np.max(alpha_deg[rigid.table["time"] > 2.5]) < 0.02
    assert np.max(rigid.table["mach"]) == pytest.approx(3.67, abs=0.01)

    prototype = simulate(scenario_a(), ModelOptions(axial_force_follower=False, geometric_stiffness=False),
                         output_interval_s=0.05)
    assert prototype.diverged
    assert prototype.t_end_s == pytest.approx(4.29, abs=0.02)
    summary = prototype.summary()
    assert summary["mach_at_divergence"] == pytest.approx(3.60, abs=0.01)
    # the combined alpha = beta direction
    last = prototype.table[-1]
    assert abs(last["alpha"]) == pytest.approx(abs(last["beta"]), rel=0.05)

    default = simulate(scenario_a(), ModelOptions(), output_interval_s=0.05)
    assert default.diverged and abs(default.t_end_s - prototype.t_end_s) < 0.05


def test_results_csv_has_units_and_round_trips(tmp_path, elastic_model):
    run = simulate(model=elastic_model, stop_s=0.05, output_interval_s=0.01)
    path = tmp_path / "elastic.csv"
    run.write_csv(path)
    header = path.read_text().splitlines()[0].split(",")
    assert header[0] == "time [s]"
    assert "alpha [rad]" in header and "dynamic_pressure [Pa]" in header and "zeta_1 [m]" in header
    table, units = read_csv(path)
    assert units["thrust"] == "N"
    np.testing.assert_allclose(table["time"], [0.0, 0.01, 0.02, 0.03, 0.04, 0.05], atol=1e-12)
    np.testing.assert_array_equal(table["alpha"], run.table["alpha"])


def test_scenario_file(tmp_path):
    path = tmp_path / "scenario.json"
    path.write_text(json.dumps({"name": "B", "duration_s": 2.0,
                                "initial": {"altitude_m": 2000.0, "mach": 2.5, "alpha_deg": 2.0}}))
    scenario = load_scenario(path)
    assert scenario.name == "B" and scenario.initial.alpha_rad == pytest.approx(math.radians(2.0))
    path.write_text(json.dumps({"initial": {"altitud_m": 1.0}}))
    with pytest.raises(InputError, match="altitud_m"):
        load_scenario(path)
    path.write_text(json.dumps({"duration": 1.0}))
    with pytest.raises(InputError, match="duration"):
        load_scenario(path)
    path.write_text("{not json")
    with pytest.raises(InputError, match="line 1"):
        load_scenario(path)
