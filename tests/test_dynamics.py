"""Equations of motion: invariants, analytic solutions and sign conventions (SPEC section 4)."""

import math

import numpy as np
import pytest

from flexvehicle import quaternion as quat
from flexvehicle.aero import vehicle_a_model
from flexvehicle.dynamics import (
    FlightInputs,
    InitialConditions,
    ModelOptions,
    StateLayout,
    build_model,
    check_inputs,
)
from flexvehicle.errors import InputError
from flexvehicle.structure import modal_analysis
from flexvehicle.vehicle import vehicle_a

SEA_LEVEL = FlightInputs(0.0, False, 1.225, 340.294)
NO_AIR = FlightInputs(0.0, False, 0.0, 340.294)  # density zero: aerodynamics off


@pytest.fixture(scope="module")
def modal6():
    return modal_analysis(vehicle_a(), n_bending=6, n_torsion=3, n_elements=200)


def make_model(modal6, **options):
    options.setdefault("n_bending_modes", 3)
    options.setdefault("n_torsion_modes", 1)
    return build_model(vehicle_a(), vehicle_a_model(), ModelOptions(**options), modal=modal6)


def body_state(model, body_velocity, rates=(0.0, 0.0, 0.0), altitude_m=1000.0):
    """A state with identity attitude, so inertial and body velocities coincide."""
    state = np.zeros(model.layout.size)
    state[2] = -altitude_m
    state[3:6] = body_velocity
    state[6] = 1.0
    state[10:13] = rates
    return state


def run(model, state, inputs, h, n_steps):
    history = [state]
    for k in range(n_steps):
        state = model.step(k * h, state, h, inputs)
        history.append(state)
    return np.array(history)


def test_state_layout_names_and_size():
    layout = StateLayout(3, 1)
    assert layout.size == 13 + 4 * 3 + 2 * 1
    assert len(layout.names) == layout.size
    assert layout.names[layout.zeta.start] == "zeta_1"
    assert layout.names[layout.eta_dot.stop - 1] == "eta_dot_3"
    assert layout.names[layout.gamma_dot.start] == "gamma_dot_1"
    assert layout.units["zeta_dot_2"] == "m/s" and layout.units["gamma_1"] == "rad"
    assert StateLayout(0, 0).size == 13


def test_initial_state_gives_alpha_beta_exactly(modal6):
    model = make_model(modal6)
    conditions = InitialConditions(altitude_m=1000.0, mach=3.0, alpha_rad=math.radians(1.0),
                                   beta_rad=math.radians(0.5))
    state = model.initial_state(conditions, 336.43)
    air = model.air_data(state, SEA_LEVEL)
    assert air.alpha_rad == pytest.approx(math.radians(1.0), rel=1e-13)
    assert air.beta_rad == pytest.approx(math.radians(0.5), rel=1e-13)
    assert air.mach * 340.294 / 336.43 == pytest.approx(3.0, rel=1e-13)
    assert np.linalg.norm(state[6:10]) == pytest.approx(1.0, abs=1e-15)


def test_torque_free_rigid_body_conserves_momentum_and_energy(modal6):
    model = make_model(modal6, elastic=False, gravity=False)
    state = body_state(model, (1000.0, 0.0, 0.0), rates=(2.0, 0.7, -0.4))
    inertia = np.diag([model.inertia_roll_kg_m2, model.inertia_pitch_kg_m2, model.inertia_pitch_kg_m2])

    def invariants(state):
        omega = state[10:13]
        momentum_inertial = quat.dcm_body_to_inertial(state[6:10]) @ (inertia @ omega)
        energy = 0.5 * omega @ inertia @ omega
        return momentum_inertial, energy

    h0, e0 = invariants(state)
    history = run(model, state, NO_AIR, 1e-3, 2000)
    h1, e1 = invariants(history[-1])
    assert np.linalg.norm(h1 - h0) / np.linalg.norm(h0) < 1e-9
    assert abs(e1 - e0) / e0 < 1e-9
    norms = np.linalg.norm(history[:, 6:10], axis=1)
    assert np.max(np.abs(norms - 1.0)) < 1e-14


def test_ballistic_flight_matches_parabola(modal6):
    model = make_model(modal6, elastic=False)
    velocity = np.array([300.0, 40.0, -150.0])
    state = body_state(model, velocity, altitude_m=5000.0)
    h, n_steps = 0.01, 500
    final = run(model, state, NO_AIR, h, n_steps)[-1]
    t = h * n_steps
    gravity = np.array([0.0, 0.0, 9.80665])
    expected_position = state[0:3] + velocity * t + 0.5 * gravity * t ** 2
    np.testing.assert_allclose(final[0:3], expected_position, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(final[3:6], velocity + gravity * t, rtol=1e-12, atol=1e-10)


def test_free_elastic_vibration_at_modal_frequency(modal6):
    model = make_model(modal6, gravity=False, bending_damping_ratio=0.0, torsion_damping_ratio=0.0)
    state = body_state(model, (1000.0, 0.0, 0.0))
    state[model.layout.zeta.start + 1] = 1e-3   # second bending mode, pitch plane
    state[model.layout.gamma.start] = 1e-4      # first torsion mode
    h = 2.5e-5
    history = run(model, state, NO_AIR, h, 4000)
    t = h * np.arange(len(history))

    def measured_omega(signal):
        crossings = np.where(np.diff(np.sign(signal)) != 0)[0]
        # linear interpolation of the zero crossings
        times = t[crossings] - signal[crossings] * h / (signal[crossings + 1] - signal[crossings])
        return math.pi / np.mean(np.diff(times))

    omega_bending = measured_omega(history[:, model.layout.zeta.start + 1])
    omega_torsion = measured_omega(history[:, model.layout.gamma.start])
    assert omega_bending == pytest.approx(modal6.bending_omega_rad_s[1], rel=2e-4)
    assert omega_torsion == pytest.approx(modal6.torsion_omega_rad_s[0], rel=2e-4)
    # the other modes stay at rest: no aerodynamic or gyroscopic coupling without rates
    assert np.max(np.abs(history[:, model.layout.zeta.start])) < 1e-15
    assert np.max(np.abs(history[:, model.layout.eta])) < 1e-15


def mirrored(model, state):
    """Reflection y <-> z (a cruciform vehicle's symmetry): alpha <-> beta, q -> -r, r -> -q."""
    layout = model.layout
    mirror = state.copy()
    mirror[3:6] = state[[3, 5, 4]]
    mirror[10:13] = -state[[10, 12, 11]]
    mirror[layout.zeta], mirror[layout.eta] = state[layout.eta], state[layout.zeta]
    mirror[layout.zeta_dot], mirror[layout.eta_dot] = state[layout.eta_dot], state[layout.zeta_dot]
    mirror[layout.gamma] = -state[layout.gamma]
    mirror[layout.gamma_dot] = -state[layout.gamma_dot]
    return mirror


def test_mirror_symmetry_of_pitch_and_yaw(modal6):
    """Swapping the planes mirrors the response of the axisymmetric vehicle.

    The mirror is exact for the structure, strip theory, thrust and the printed models, but
    alpha = atan2(w, u) and beta = asin(v / V) are not mirror images of each other beyond
    first order (they differ by O(alpha^2 beta)), so the responses agree to a few 1e-4 of
    their amplitude at these 1 deg angles, and to round-off at angles a hundred times smaller.
    """
    model = make_model(modal6, gravity=False)
    speed = 3.3 * 340.294
    alpha0, beta0 = math.radians(1.0), math.radians(0.5)
    inputs = FlightInputs(50e3, True, 0.8, 340.294)
    rigid_and_elastic = np.r_[3:6, 10:model.layout.size]

    def mirror_error(angle_scale):
        velocity = speed * np.array([math.cos(angle_scale * alpha0) * math.cos(angle_scale * beta0),
                                     math.sin(angle_scale * beta0),
                                     math.sin(angle_scale * alpha0) * math.cos(angle_scale * beta0)])
        state = body_state(model, velocity)
        first = run(model, state, inputs, 2.5e-4, 800)
        second = run(model, mirrored(model, state), inputs, 2.5e-4, 800)
        expected = np.array([mirrored(model, row) for row in first])
        scale = np.max(np.abs(first[:, rigid_and_elastic]), axis=0) + 1e-300
        error = np.abs(second[:, rigid_and_elastic] - expected[:, rigid_and_elastic]) / scale
        alpha_first = np.array([model.air_data(row, inputs).alpha_rad for row in first])
        beta_second = np.array([model.air_data(row, inputs).beta_rad for row in second])
        angle_error = np.max(np.abs(beta_second - alpha_first)) / np.max(np.abs(alpha_first))
        return np.max(error), angle_error, alpha_first

    state_error, angle_error, alpha_history = mirror_error(1.0)
    assert state_error < 1e-3 and angle_error < 1e-3
    # the response really moved: alpha changed by more than a tenth of its start value
    assert abs(alpha_history[-1] - alpha0) > 0.1 * alpha0
    small_state_error, small_angle_error, _ = mirror_error(0.01)
    assert small_state_error < 1e-7 and small_angle_error < 1e-7


def test_rate_damping_signs(modal6):
    """A positive pitch rate gives a nose-down moment, a positive yaw rate a nose-left one."""
    for elastic in (False, True):
        model = make_model(modal6, elastic=elastic, gravity=False)
        speed = 1000.0
        pitching = model.outputs(body_state(model, (speed, 0.0, 0.0), rates=(0.0, 0.5, 0.0)), SEA_LEVEL)
        yawing = model.outputs(body_state(model, (speed, 0.0, 0.0), rates=(0.0, 0.0, 0.5)), SEA_LEVEL)
        assert pitching["aero_moment_y"] < 0.0
        assert yawing["aero_moment_z"] < 0.0
        # the pitch rate acts in the pitch plane only
        assert abs(pitching["aero_moment_z"]) < 1e-9 * abs(pitching["aero_moment_y"])


def test_static_sign_conventions(modal6):
    """Positive alpha: normal force up (-z) and, at the stable margin, nose-down moment."""
    model = make_model(modal6, elastic=False, gravity=False)
    speed = 3.0 * 340.294
    alpha = math.radians(1.0)
    loads = model.outputs(body_state(model, (speed * math.cos(alpha), 0.0, speed * math.sin(alpha))), SEA_LEVEL)
    assert loads["aero_force_z"] < 0.0
    assert loads["aero_moment_y"] < 0.0
    assert loads["static_margin"] == pytest.approx(
        (105.8426 - 23.52 * 3.0) / (17.3014 - 1.198 * 3.0), rel=1e-4)


def test_lift_weights_reproduce_cn_alpha_and_centre_of_pressure(modal6):
    model = make_model(modal6)
    weights = model.lift_part_weights(3.3)
    assert weights == pytest.approx([5.017, 8.331], abs=2e-3)   # SPEC section 6
    cn_alpha, margin = model.aero.lift_slope_and_margin(3.3)
    centroids = [part.centroid_m for part in model.lift_parts]
    assert sum(weights) == pytest.approx(cn_alpha, rel=1e-12)
    assert np.dot(weights, centroids) / sum(weights) == pytest.approx(
        model.cg_station_m + margin * model.reference_length_m, rel=1e-12)


def test_paper_diagonal_option_drops_only_off_diagonal_coupling(modal6):
    full = make_model(modal6)
    paper = make_model(modal6, paper_diagonal=True)
    n = full.layout.n_bending
    part = full.term_matrices[1][:n, :n]
    assert np.count_nonzero(part - np.diag(np.diag(part))) > 0
    np.testing.assert_array_equal(np.diag(paper.term_matrices[1][:n, :n]), np.diag(part))
    assert np.count_nonzero(paper.term_matrices[1][:n, :n] - np.diag(np.diag(part))) == 0


def test_rigid_model_is_the_elastic_model_without_modes(modal6):
    """At zero elastic coordinates both models give the same rigid-body derivatives."""
    rigid = make_model(modal6, elastic=False)
    elastic = make_model(modal6)
    speed = 3.0 * 340.294
    rigid_state = body_state(rigid, (speed, 20.0, 30.0), rates=(0.1, 0.2, -0.1))
    elastic_state = np.zeros(elastic.layout.size)
    elastic_state[:13] = rigid_state
    inputs = FlightInputs(90e3, True, 1.1, 336.0)
    np.testing.assert_allclose(elastic.rhs(0.0, elastic_state, inputs)[:13],
                               rigid.rhs(0.0, rigid_state, inputs), rtol=1e-13, atol=1e-12)


def test_follower_thrust_and_geometric_stiffness_enter_only_with_deflection(modal6):
    model = make_model(modal6, gravity=False)
    state = body_state(model, (1000.0, 0.0, 0.0))
    with_thrust = FlightInputs(90e3, True, 0.0, 340.0)
    derivative = model.rhs(0.0, state, with_thrust)
    # straight, undeformed: thrust only accelerates along x
    assert derivative[3] == pytest.approx(90e3 / model.mass_kg, rel=1e-12)
    assert np.all(derivative[[4, 5, 10, 11, 12]] == 0.0)
    deflected = state.copy()
    deflected[model.layout.zeta.start] = 1e-3
    loads_on = model.rhs(0.0, deflected, with_thrust)
    loads_off = model.rhs(0.0, deflected, with_thrust._replace(thrust_n=0.0))
    # the follower force of a deflected nozzle pitches the vehicle
    assert loads_on[11] != loads_off[11]
    # and it is not an aerodynamic load: without air the aerodynamic outputs stay zero
    outputs = model.outputs(deflected, with_thrust)
    thrust_moment = model.inertia_pitch_kg_m2 * abs(loads_on[11] - loads_off[11])
    assert thrust_moment > 1.0
    assert abs(outputs["aero_moment_y"]) < 1e-12 * thrust_moment
    assert abs(outputs["aero_force_z"]) < 1e-12 * thrust_moment


def test_bad_inputs_are_named():
    with pytest.raises(InputError, match="air_density"):
        check_inputs(FlightInputs(0.0, False, -1.0, 340.0))
    with pytest.raises(InputError, match="speed_of_sound"):
        check_inputs(FlightInputs(0.0, False, 1.0, 0.0))
    with pytest.raises(InputError, match="thrust_n"):
        check_inputs(FlightInputs(float("nan"), False, 1.0, 340.0))
    with pytest.raises(InputError, match="stiffness_scale"):
        ModelOptions(stiffness_scale=0.0).validated()
    with pytest.raises(InputError, match="n_bending_modes"):
        ModelOptions(n_bending_modes=-1).validated()
    with pytest.raises(InputError, match="mach"):
        InitialConditions(mach=0.0).validated()
