"""Autopilot: notch, zero-order hold, fin actuator and its limits (SPEC section 10)."""

import math

import numpy as np
import pytest

from flexvehicle import autopilot as ap
from flexvehicle.errors import InputError


def notch_params(**changes):
    values = dict(rate_gain_s=0.1, notch_frequency_hz=25.85, notch_zero_damping=0.02, notch_pole_damping=0.5)
    values.update(changes)
    return ap.AutopilotParameters(**values)


# ------------------------------------------------------------------------------------- notch
def test_notch_gain_is_depth_at_its_frequency_and_unity_at_dc_and_nyquist():
    params = notch_params()
    depth = 0.02 / 0.5
    gain = np.abs(ap.notch_frequency_response(params, [0.0, 25.85, 500.0]))
    assert gain[0] == pytest.approx(1.0, abs=1e-12)
    assert gain[1] == pytest.approx(depth, rel=1e-9)  # prewarping puts the continuous gain there
    assert gain[2] == pytest.approx(1.0, abs=1e-12)  # z = -1: the continuous gain at infinity
    # Far from the notch the gain approaches 1; the minimum lies at the notch frequency.
    frequencies = np.linspace(1.0, 499.0, 4981)
    response = np.abs(ap.notch_frequency_response(params, frequencies))
    assert frequencies[np.argmin(response)] == pytest.approx(25.85, abs=0.1)
    assert response[frequencies > 200.0].min() > 0.99


def test_notch_without_prewarping_would_miss_the_depth():
    """A plain Tustin notch at a coarse sample period misses the frequency; ours does not."""
    params = notch_params(sample_period_s=1.0 / 120.0, notch_frequency_hz=40.0)
    assert abs(ap.notch_frequency_response(params, 40.0)) == pytest.approx(0.04, rel=1e-9)


def test_notch_state_space_matches_its_transfer_function():
    params = notch_params()
    a, b, c, d = ap.notch_state_space(params)
    for frequency in (3.0, 25.85, 80.0):
        z = np.exp(1j * 2 * math.pi * frequency * params.sample_period_s)
        gain = (c @ np.linalg.solve(z * np.eye(2) - a, b) + d)[0, 0]
        assert gain == pytest.approx(complex(ap.notch_frequency_response(params, frequency)), rel=1e-10)


def test_width_depth_conversion():
    zero, pole = ap.notch_damping_from_width_depth(25.0, 25.0, 0.04)
    assert (zero, pole) == pytest.approx((0.02, 0.5))
    params = notch_params(notch_frequency_hz=25.0, notch_zero_damping=zero, notch_pole_damping=pole)
    assert params.notch_width_hz == pytest.approx(25.0)
    assert params.notch_depth == pytest.approx(0.04)


def test_notch_in_the_loop_attenuates_a_sinusoid_at_its_frequency_by_the_depth():
    params = notch_params(actuator_frequency_hz=1000.0)
    state = ap.initial_state()
    commands = []
    period = params.sample_period_s
    for k in range(4000):
        q = math.sin(2 * math.pi * 25.85 * k * period)
        state, out = ap.step(state, (0.0, q, 0.0), params, period)
        commands.append(out[3])
    steady = np.array(commands[2000:])
    assert np.max(np.abs(steady)) / params.rate_gain_s == pytest.approx(0.04, rel=2e-3)


# ---------------------------------------------------------------------------- control law
def test_signs_and_gains_of_the_control_law():
    params = ap.AutopilotParameters(rate_gain_s=0.2, roll_gain_s=0.05)
    state, out = ap.step(ap.initial_state(), (0.3, 0.1, -0.2), params, params.sample_period_s)
    names = dict(zip(ap.OUTPUT_NAMES, out))
    assert names["fin_pitch_command"] == pytest.approx(0.2 * 0.1)
    assert names["fin_yaw_command"] == pytest.approx(0.2 * -0.2)
    assert names["fin_roll_command"] == pytest.approx(-0.05 * 0.3)


def test_zero_order_hold_samples_only_at_the_sample_instants():
    params = ap.AutopilotParameters(rate_gain_s=1.0, sample_period_s=1e-3)
    state = ap.initial_state()
    dt = 1e-4
    held = []
    for k in range(30):
        q = 1e-3 * (k + 1)  # a new input at every communication step
        state, out = ap.step(state, (0.0, q, 0.0), params, dt)
        held.append(out[3])
    held = np.array(held)
    # The command read at step k is the input of the last sample at or before t_k: k = 0, 10, 20.
    expected = np.repeat([1e-3, 11e-3, 21e-3], 10)
    np.testing.assert_allclose(held, expected, rtol=0, atol=1e-15)


def test_long_step_equals_the_same_samples_in_short_steps():
    params = notch_params(sample_period_s=1e-3)
    one = ap.step(ap.initial_state(), (0.01, 0.02, -0.03), params, 2.5e-3)[0]
    many = ap.initial_state()
    for _ in range(25):
        many = ap.step(many, (0.01, 0.02, -0.03), params, 1e-4)[0]
    np.testing.assert_allclose(one, many, rtol=1e-9, atol=1e-14)


def test_controller_state_space_reproduces_the_sampled_commands():
    params = notch_params(roll_gain_s=0.03)
    a, b, c, d = ap.controller_state_space(params)
    rng = np.random.default_rng(1)
    gyro = rng.normal(scale=0.01, size=(200, 3))
    x = np.zeros(a.shape[0])
    state = ap.initial_state()
    for k in range(200):
        expected = c @ x + d @ gyro[k]
        x = a @ x + b @ gyro[k]
        state = ap.sample(state, gyro[k], params)
        np.testing.assert_allclose(state[4:7], expected, rtol=1e-12, atol=1e-16)


# ------------------------------------------------------------------------------- actuator
def analytic_step(t, omega, zeta):
    damped = omega * math.sqrt(1 - zeta**2)
    return 1 - np.exp(-zeta * omega * t) * (np.cos(damped * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(damped * t))


def run_actuator(params, command, n_steps, dt):
    x = np.zeros(6)
    positions, rates = [], []
    for _ in range(n_steps):
        x = ap.actuator_advance(x, np.array([command, 0.0, 0.0]), params, dt)
        positions.append(x[0])
        rates.append(x[1])
    return np.array(positions), np.array(rates)


def test_small_step_response_is_the_analytic_second_order_response():
    params = ap.AutopilotParameters()
    command = math.radians(0.5)  # peak rate about 60 deg/s: no limit active
    positions, rates = run_actuator(params, command, 200, 1e-3)
    t = 1e-3 * np.arange(1, 201)
    omega = 2 * math.pi * 30.0
    np.testing.assert_allclose(positions, command * analytic_step(t, omega, 0.7), rtol=0, atol=1e-12 * command)
    assert np.max(np.abs(rates)) < params.fin_rate_limit_rad_s


def test_rk4_path_agrees_with_the_exact_update():
    params = ap.AutopilotParameters(fin_rate_limit_rad_s=1e3)  # exact path
    tight = ap.AutopilotParameters(fin_limit_rad=math.radians(20.0))
    command = math.radians(0.5)
    exact, _ = run_actuator(params, command, 100, 1e-3)
    # The same motion through the limited path's right-hand side (RK4, 1e-4 s), no limit reached:
    x = np.zeros(2)
    rk4 = []
    for _ in range(100):
        for _ in range(10):
            h = 1e-4
            k1 = ap._actuator_derivative(x, np.array([command]), tight)
            k2 = ap._actuator_derivative(x + 0.5 * h * k1, np.array([command]), tight)
            k3 = ap._actuator_derivative(x + 0.5 * h * k2, np.array([command]), tight)
            k4 = ap._actuator_derivative(x + h * k3, np.array([command]), tight)
            x = x + h / 6 * (k1 + 2 * (k2 + k3) + k4)
        rk4.append(x[0])
    np.testing.assert_allclose(rk4, exact, rtol=0, atol=1e-7 * command)


def test_rate_limit_gives_a_ramp_at_the_limit():
    params = ap.AutopilotParameters()
    command = math.radians(15.0)
    positions, rates = run_actuator(params, command, 300, 1e-3)
    limit = params.fin_rate_limit_rad_s
    assert np.max(np.abs(rates)) <= limit * (1 + 1e-12)
    assert np.max(rates) == pytest.approx(limit, rel=1e-3)  # the ramp runs at the limit
    # Linear unlimited response would need 15 deg * w / (2 zeta) ~ 2000 deg/s: it is the ramp.
    assert positions[-1] == pytest.approx(command, rel=1e-3)
    # Time to 10 deg: ramp at 300 deg/s from rest (first-order rate lag 1/(2 zeta w) ~ 3.8 ms).
    t10 = 1e-3 * (np.argmax(positions >= math.radians(10.0)) + 1)
    assert t10 == pytest.approx(10.0 / 300.0 + 1 / (2 * 0.7 * 2 * math.pi * 30), abs=2e-3)


def test_deflection_limit_is_never_exceeded():
    params = ap.AutopilotParameters(fin_rate_limit_rad_s=math.radians(3000.0))
    positions, _ = run_actuator(params, math.radians(30.0), 300, 1e-3)
    assert np.max(positions) <= params.fin_limit_rad
    assert positions[-1] == pytest.approx(params.fin_limit_rad, rel=1e-9)
    # The linear response to a 19.5 deg command overshoots by 4.6 %: the hard stop cuts it.
    positions, _ = run_actuator(params, math.radians(19.5), 300, 1e-3)
    # (sampled every 1 ms, so the recorded peak lies a little below the stop)
    assert math.radians(19.9) < np.max(positions) <= params.fin_limit_rad
    free = ap.AutopilotParameters(fin_rate_limit_rad_s=math.radians(3000.0), fin_limit_rad=math.radians(40.0))
    unlimited, _ = run_actuator(free, math.radians(19.5), 300, 1e-3)
    assert np.max(unlimited) == pytest.approx(math.radians(19.5) * (1 + math.exp(-math.pi * 0.7 / math.sqrt(1 - 0.49))), rel=1e-3)
    assert positions[-1] == pytest.approx(math.radians(19.5), rel=1e-6)


def test_actuator_state_space_and_zero_order_hold():
    params = ap.AutopilotParameters()
    a, b, c, _ = ap.actuator_state_space(params, channels=1)
    phi, gamma = ap.zero_order_hold(a, b, 1e-3)
    x = np.zeros(2)
    for _ in range(50):
        x = phi @ x + gamma[:, 0] * 1.0
    assert (c @ x)[0] == pytest.approx(analytic_step(0.05, 2 * math.pi * 30, 0.7), abs=1e-12)
    # Steady state gain 1.
    assert (-c @ np.linalg.solve(a, b))[0, 0] == pytest.approx(1.0)


# ----------------------------------------------------------------------------- validation
@pytest.mark.parametrize("name, value", [
    ("sample_period_s", 0.0), ("sample_period_s", -1e-3), ("rate_gain_s", -0.1), ("rate_gain_s", math.nan),
    ("notch_frequency_hz", 600.0), ("notch_pole_damping", 0.0), ("actuator_frequency_hz", 0.0),
    ("actuator_damping", -0.7), ("fin_limit_rad", 0.0), ("fin_rate_limit_rad_s", math.inf), ("roll_gain_s", "1"),
])
def test_bad_parameters_name_the_parameter(name, value):
    with pytest.raises(InputError, match=name):
        ap.AutopilotParameters(**{name: value})


def test_bad_inputs_and_state():
    params = ap.AutopilotParameters()
    with pytest.raises(InputError, match="imu_p"):
        ap.step(ap.initial_state(), (math.nan, 0.0, 0.0), params, 1e-3)
    with pytest.raises(InputError, match="state"):
        ap.step(np.zeros(3), (0.0, 0.0, 0.0), params, 1e-3)
    with pytest.raises(InputError, match="dt"):
        ap.step(ap.initial_state(), (0.0, 0.0, 0.0), params, -1e-3)
    with pytest.raises(InputError, match="unknown"):
        params.replace(gain=1.0)


# ------------------------------------------------------------------------ outer attitude loop (issue 18)
def random_inputs(n, seed=5):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.normal(0, 0.05, (n, 3)), rng.uniform(3e5, 1.2e6, n), np.zeros(n)])


def test_default_outer_loop_leaves_the_rate_law_bit_for_bit():
    """With the default (zero) schedule, five inputs give exactly the states and outputs of three,
    and the commands are exactly K q_f (no 0.0 added)."""
    params = notch_params(roll_gain_s=0.02)
    inputs = random_inputs(50)
    three, five = ap.initial_state(), ap.initial_state()
    for values in inputs:
        three, out3 = ap.step(three, values[:3], params, 1e-3)
        five, out5 = ap.step(five, values, params, 1e-3)
        np.testing.assert_array_equal(out3, out5)
    np.testing.assert_array_equal(three, five)
    negative_zero = ap.sample(ap.initial_state(), (0.0, -0.0, 0.0), ap.AutopilotParameters())
    assert math.copysign(1.0, negative_zero[4]) == 1.0 * math.copysign(1.0, 0.05 * -0.0)


def test_attitude_schedule_interpolates_and_holds_its_ends():
    params = ap.AutopilotParameters(schedule_pressure_pa=(4e5, 6e5, 6e5, 1e6), attitude_gain=(0.5, 1.0, 2.0, 3.0))
    assert ap.scheduled_attitude_gain(params, 0.0) == 0.5
    assert ap.scheduled_attitude_gain(params, 5e5) == pytest.approx(0.75)
    assert ap.scheduled_attitude_gain(params, 6e5) == 2.0  # equal breakpoints: the later gain from there
    assert ap.scheduled_attitude_gain(params, 8e5) == pytest.approx(2.5)
    assert ap.scheduled_attitude_gain(params, 5e6) == 3.0
    with pytest.raises(InputError, match="non-decreasing"):
        ap.AutopilotParameters(schedule_pressure_pa=(2.0, 1.0, 3.0, 4.0))
    with pytest.raises(InputError, match="attitude_gain"):
        ap.AutopilotParameters(attitude_gain=(0.0, -1.0, 0.0, 0.0))


def test_controller_state_space_is_the_sampled_law_with_the_outer_loop():
    """The linear analysis's controller (notch, attitude integrators, gains) reproduces
    autopilot.sample's commands sample after sample."""
    params = notch_params(rate_gain_s=0.07, schedule_pressure_pa=(0.0, 1e6, 1e6, 1e6),
                          attitude_gain=(1.0, 3.0, 3.0, 3.0), attitude_washout_s=0.5)
    qbar = 7.0e5
    a, b, c, d = ap.controller_state_space(params, qbar)
    assert a.shape == (6, 6)  # 2 notch states per channel + 2 attitude integrators
    x = np.zeros(a.shape[0])
    state = ap.initial_state()
    rng = np.random.default_rng(1)
    for _ in range(200):
        gyro = rng.normal(0, 0.05, 3)
        state = ap.sample(state, gyro, params, qbar)
        command = c @ x + d @ gyro
        x = a @ x + b @ gyro
        np.testing.assert_allclose(state[4:7], command, rtol=1e-12, atol=1e-15)
    assert ap.scheduled_attitude_gain(params, qbar) == pytest.approx(2.4)


def test_pitch_injection_adds_to_the_actuator_input_only():
    params = ap.AutopilotParameters()
    base = ap.step(ap.initial_state(), [0.0, 0.1, 0.0], params, 1e-3)[0]
    injected, out = ap.step(ap.initial_state(), [0.0, 0.1, 0.0, 0.0, 0.01], params, 1e-3)
    assert injected[4] == base[4]  # the law's command is unchanged
    assert out[0] > base[7]  # the actuator moved further
    reference = ap.step(ap.initial_state(), [0.0, 0.1 + 0.01 / 0.05, 0.0], params, 1e-3)[0]
    np.testing.assert_allclose(injected[7:13], reference[7:13], rtol=1e-12)
