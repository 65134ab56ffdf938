"""Burn-out inside fixed RK4 steps: the delivered impulse and its convergence order in h.

A step that ends at a thrust discontinuity must integrate the thrust it had (the limit from the
left), and a step that contains one is split there
(:func:`flexvehicle.integrate.rk4_step_across_breakpoints`). Evaluating the last RK4 stage after
burn-out loses T h / 6 of impulse (3.75 N s at h = 2.5e-4 s for vehicle A's 90 kN): an error of
first order in h where RK4 should give fourth.
"""

import math

import numpy as np
import pytest

from flexvehicle import thrust as thrust_module
from flexvehicle.dynamics import ModelOptions
from flexvehicle.integrate import rk4_step, rk4_step_across_breakpoints
from flexvehicle.simulate import scenario_a, scenario_model, simulate
from flexvehicle.thrust import ThrustCurve

MASS_KG = 1099.0


def delivered_impulse_ns(curve: ThrustCurve, h: float, stop_s: float, split: bool = True) -> float:
    """m v(stop) of a point mass pushed by the curve from rest, RK4 at step h on t_k = k h."""
    breakpoints = sorted(curve.breakpoints_s)

    def with_side(t, y, side):
        return np.array([curve.thrust_n_scalar(t, side) / MASS_KG])

    y = np.zeros(1)
    for k in range(int(round(stop_s / h))):
        if split:
            y = rk4_step_across_breakpoints(with_side, k * h, y, h, breakpoints)
        else:
            y = rk4_step(lambda t, y_: with_side(t, y_, 0), k * h, y, h)
    return MASS_KG * float(y[0])


def test_thrust_just_before_a_time_is_the_left_limit():
    motor = ThrustCurve.constant(9.0e4, 4.0, ignition_time_s=0.5)
    assert [motor.thrust_n_scalar(4.5, side) for side in (-1, 0, 1)] == [9.0e4, 0.0, 0.0]
    assert [motor.thrust_n_scalar(0.5, side) for side in (-1, 0, 1)] == [0.0, 9.0e4, 9.0e4]
    assert [motor.thrust_n_scalar(2.0, side) for side in (-1, 0, 1)] == [9.0e4] * 3
    assert motor.breakpoints_s == (0.5, 4.5)
    table = ThrustCurve.from_table([0.0, 1.0, 3.0], [500.0, 800.0, 200.0], ignition_time_s=1.0)
    assert [table.thrust_n_scalar(4.0, side) for side in (-1, 0, 1)] == [200.0, 200.0, 0.0]
    assert [table.thrust_n_scalar(1.0, side) for side in (-1, 0, 1)] == [0.0, 500.0, 500.0]
    assert [table.thrust_n_scalar(2.0, side) for side in (-1, 0, 1)] == [800.0] * 3
    assert table.thrust_n_scalar(4.0 + 1e-12) == 0.0
    assert table.breakpoints_s == (1.0, 2.0, 4.0)


@pytest.mark.parametrize("h", [2.5e-4, 3.0e-4, 7.0e-3])  # burn-out at a step end, inside, inside
def test_the_burn_delivers_its_whole_impulse(h):
    motor = thrust_module.vehicle_a_motor()
    assert delivered_impulse_ns(motor, h, 5.0) == pytest.approx(motor.total_impulse_ns, rel=1e-12)
    # a table with a jump at ignition (0.1234 s, inside a step) and a jump at its end
    table = ThrustCurve.from_table([0.0, 0.3, 1.7, 2.0], [4.0e4, 6.0e4, 5.0e4, 3.0e4], ignition_time_s=0.1234)
    assert delivered_impulse_ns(table, h, 2.5) == pytest.approx(table.total_impulse_ns, rel=1e-12)


def test_without_the_left_limit_the_burn_loses_t_h_over_6():
    """The defect this guards against: 3.75 N s short at 2.5e-4 s, first order in h."""
    motor = thrust_module.vehicle_a_motor()
    for h in (2.5e-4, 5.0e-4):
        lost = motor.total_impulse_ns - delivered_impulse_ns(motor, h, 5.0, split=False)
        assert lost == pytest.approx(9.0e4 * h / 6.0, rel=1e-6)


@pytest.fixture(scope="module")
def rigid_speed_at():
    """Airspeed of rigid scenario A at 4.8 s (after burn-out at 4 s) against the RK4 step."""
    scenario = scenario_a()
    model = scenario_model(scenario, ModelOptions(elastic=False))
    cache = {}

    def speed(h):
        if h not in cache:
            cache[h] = simulate(scenario, model=model, step_s=h, output_interval_s=4.8, stop_s=4.8).table[-1]["airspeed"]
        return cache[h]

    return speed


@pytest.mark.parametrize("steps", [(8e-3, 4e-3, 2e-3), (6e-3, 3e-3, 1.5e-3)])  # burn-out on / inside steps
def test_speed_after_burnout_converges_at_fourth_order(rigid_speed_at, steps):
    reference = rigid_speed_at(5e-4)
    errors = [abs(rigid_speed_at(h) - reference) for h in steps]
    orders = [math.log2(e0 / e1) for e0, e1 in zip(errors[:-1], errors[1:])]
    # measured: errors 9.6e-8, 6.8e-9, 4.3e-10 m/s (orders 3.8, 4.0); 3.2e-8, 2.2e-9, 1.3e-10
    assert all(3.5 < order < 4.5 for order in orders), (errors, orders)
    assert errors[0] < 2e-7


def test_the_old_last_stage_gave_a_first_order_speed_error(rigid_speed_at, monkeypatch):
    """With the left limit ignored (the old behaviour) the error is T h / (6 m) order 1."""
    reference = rigid_speed_at(5e-4)
    scenario = scenario_a()
    model = scenario_model(scenario, ModelOptions(elastic=False))
    original = ThrustCurve.thrust_n_scalar
    monkeypatch.setattr(ThrustCurve, "thrust_n_scalar", lambda self, t, side=0: original(self, t))
    errors = [abs(simulate(scenario, model=model, step_s=h, output_interval_s=4.8, stop_s=4.8).table[-1]["airspeed"]
                  - reference) for h in (8e-3, 4e-3)]
    assert math.log2(errors[0] / errors[1]) == pytest.approx(1.0, abs=0.05)
    assert errors[1] == pytest.approx(9.0e4 * 4e-3 / (6.0 * MASS_KG), rel=0.2)  # 0.061 m/s
