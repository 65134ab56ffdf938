"""Fin control loads and inertial sensors on the flexible body (SPEC section 10)."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from flexvehicle.aero import vehicle_a_model
from flexvehicle.dynamics import FlightInputs, ModelOptions, build_model, check_inputs
from flexvehicle.errors import InputError
from flexvehicle.structure import modal_analysis
from flexvehicle.vehicle import vehicle_a, vehicle_from_dict

AIR = FlightInputs(0.0, False, 1.1117, 336.43)  # 1000 m
NO_AIR = FlightInputs(0.0, False, 0.0, 336.43)
SPEED = 3.0 * 336.43


@pytest.fixture(scope="module")
def modal():
    return modal_analysis(vehicle_a(), n_bending=3, n_torsion=1, n_elements=200)


def make_model(modal, **options):
    return build_model(vehicle_a(), vehicle_a_model(), ModelOptions(**options), modal=modal)


def level_state(model, rates=(0.0, 0.0, 0.0)):
    """Identity attitude, flying north at Mach 3: body and NED axes coincide, alpha = beta = 0."""
    state = np.zeros(model.layout.size)
    state[2] = -1000.0
    state[3] = SPEED
    state[6] = 1.0
    state[10:13] = rates
    return state


def test_vehicle_a_control_data_and_arm(modal):
    model = make_model(modal)
    assert (model.fin_cn_delta, model.fin_cy_delta, model.fin_cl_delta) == (2.0, 2.0, 0.5)
    assert model.imu_station_m == 2.5
    assert model.fin_arm_m == pytest.approx(-4.33, abs=0.01)  # SPEC section 10


@pytest.mark.parametrize("delta", [0.01, -0.03])
def test_fin_pitch_loads_rigid_and_modal(modal, delta):
    """dF_z = -qbar S CN_delta delta at s_fin: the CG acceleration, the pitch moment with the arm
    x(s_fin) and the generalized forces phi_i(s_fin) F_z."""
    model = make_model(modal)
    state = level_state(model)
    base = model.rhs(0.0, state, AIR)
    moved = model.rhs(0.0, state, AIR._replace(fin_pitch_rad=delta))
    change = moved - base
    qbar = 0.5 * AIR.air_density_kg_m3 * SPEED**2
    force_z = -qbar * math.pi * 0.25**2 * 2.0 * delta
    arm = modal.cg_station_m - 9.7
    phi_fin, _ = modal.bending_at(np.array([9.7]))
    layout = model.layout
    assert change[5] == pytest.approx(force_z / modal.mass_kg, rel=1e-12)  # v_down: body z = down
    assert change[11] == pytest.approx(-arm * force_z / modal.inertia_pitch_kg_m2, rel=1e-12)
    assert math.copysign(1.0, change[11]) == -math.copysign(1.0, delta)  # + fin_pitch: nose down
    np.testing.assert_allclose(change[layout.zeta_dot], phi_fin[:, 0] * force_z / modal.bending_generalized_mass_kg,
                               rtol=1e-12)
    untouched = np.ones(layout.size, dtype=bool)
    untouched[[5, 11]] = False
    untouched[layout.zeta_dot] = False
    assert np.all(change[untouched] == 0.0)  # nothing else moves: no yaw, roll, torsion
    loads = model.outputs(state, AIR._replace(fin_pitch_rad=delta))
    loads0 = model.outputs(state, AIR)
    assert loads["aero_force_z"] - loads0["aero_force_z"] == pytest.approx(force_z, rel=1e-12)
    assert loads["aero_moment_y"] - loads0["aero_moment_y"] == pytest.approx(-arm * force_z, rel=1e-12)


def test_fin_yaw_and_roll_loads(modal):
    model = make_model(modal)
    state = level_state(model)
    base = model.rhs(0.0, state, AIR)
    qbar = 0.5 * AIR.air_density_kg_m3 * SPEED**2
    area = math.pi * 0.25**2
    arm = modal.cg_station_m - 9.7
    layout = model.layout
    yaw = model.rhs(0.0, state, AIR._replace(fin_yaw_rad=0.02)) - base
    force_y = qbar * area * 2.0 * 0.02
    phi_fin, _ = modal.bending_at(np.array([9.7]))
    assert yaw[4] == pytest.approx(force_y / modal.mass_kg, rel=1e-12)
    assert yaw[12] == pytest.approx(arm * force_y / modal.inertia_pitch_kg_m2, rel=1e-12)
    assert yaw[12] < 0.0  # + fin_yaw: tail to +y, nose left
    np.testing.assert_allclose(yaw[layout.eta_dot], phi_fin[:, 0] * force_y / modal.bending_generalized_mass_kg,
                               rtol=1e-12)
    roll = model.rhs(0.0, state, AIR._replace(fin_roll_rad=0.02)) - base
    moment_x = qbar * area * 0.5 * 0.5 * 0.02
    theta_fin = modal.torsion_at(np.array([9.7]))[:, 0]
    assert roll[10] == pytest.approx(moment_x / modal.inertia_roll_kg_m2, rel=1e-12)
    assert roll[10] > 0.0  # + fin_roll rolls right
    np.testing.assert_allclose(roll[layout.gamma_dot], theta_fin * moment_x / modal.torsion_generalized_inertia_kg_m2,
                               rtol=1e-9)


def test_fins_at_zero_take_no_branch(modal):
    """Explicit zero fins and the inputs without fins give the same bits (existing results)."""
    model = make_model(modal)
    state = level_state(model, rates=(0.1, 0.02, -0.03))
    state[13:] = np.linspace(-1e-3, 1e-3, model.layout.size - 13)
    plain = FlightInputs(9e4, True, 1.1117, 336.43)
    zeros = FlightInputs(9e4, True, 1.1117, 336.43, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert np.array_equal(model.rhs(0.0, state, plain), model.rhs(0.0, state, zeros))
    # and the fin loads are what moves the result, not a changed base
    moved = model.rhs(0.0, state, plain._replace(fin_pitch_rad=1e-3))
    assert not np.array_equal(moved, model.rhs(0.0, state, plain))


def test_fin_inputs_checked():
    with pytest.raises(InputError, match="fin_yaw_rad"):
        check_inputs(AIR._replace(fin_yaw_rad=math.nan))


def mode1_slope_node(modal):
    return brentq(lambda s: modal.bending_at(np.array([s]))[1][0, 0], 4.0, 6.5)


def test_gyro_sees_the_local_slope_rate(modal):
    """Only mode 1 moving: q_imu - q = phi_1'(s_imu) zeta_dot_1, r_imu - r = -phi_1'(s_imu) eta_dot_1."""
    for station in (1.0, 2.5, 8.0):
        model = make_model(modal, imu_station_m=station)
        state = level_state(model, rates=(0.01, 0.02, 0.03))
        layout = model.layout
        state[layout.zeta_dot.start] = 0.05
        state[layout.eta_dot.start] = -0.04
        state[layout.gamma_dot.start] = 0.3
        _, dphi = modal.bending_at(np.array([station]))
        theta = modal.torsion_at(np.array([station]))[0, 0]
        out = model.outputs(state, AIR)
        assert out["imu_q"] - 0.02 == pytest.approx(dphi[0, 0] * 0.05, rel=1e-12)
        assert out["imu_r"] - 0.03 == pytest.approx(-dphi[0, 0] * -0.04, rel=1e-12)
        assert out["imu_p"] - 0.01 == pytest.approx(theta * 0.3, rel=1e-12)
        assert abs(dphi[0, 0] * 0.05) > 1e-3  # a visible signal away from the node


def test_gyro_blind_to_mode1_at_its_slope_node(modal):
    node = mode1_slope_node(modal)
    assert node == pytest.approx(5.2, abs=0.1)  # SPEC section 10
    model = make_model(modal, imu_station_m=node)
    state = level_state(model, rates=(0.0, 0.02, 0.0))
    state[model.layout.zeta_dot.start] = 0.5
    assert model.outputs(state, AIR)["imu_q"] == pytest.approx(0.02, abs=1e-10)
    state[model.layout.zeta_dot.start + 1] = 0.5  # mode 2 is seen there
    assert abs(model.outputs(state, AIR)["imu_q"] - 0.02) > 1e-3


def test_accelerometer_rigid_terms(modal):
    """In vacuum: thrust gives T/m along x; a pitch rate gives the centripetal -q^2 x; q_dot x."""
    model = make_model(modal, imu_station_m=1.0)
    arm = modal.cg_station_m - 1.0
    state = level_state(model, rates=(0.0, 0.3, 0.0))
    out = model.outputs(state, NO_AIR._replace(thrust_n=9e4))
    assert out["imu_ax"] == pytest.approx(9e4 / modal.mass_kg - 0.09 * arm, rel=1e-12)
    assert out["imu_az"] == pytest.approx(0.0, abs=1e-9)
    # the pitch acceleration of the fin moment, seen at the arm (fins with air)
    fins = AIR._replace(fin_pitch_rad=0.01)
    still = level_state(model)
    derivative = model.rhs(0.0, still, fins)
    out = model.outputs(still, fins)
    rigid = model.outputs(still, AIR)
    qbar = 0.5 * AIR.air_density_kg_m3 * SPEED**2
    force_z = -qbar * math.pi * 0.25**2 * 2.0 * 0.01
    base = model.rhs(0.0, still, AIR)
    expected_change = (force_z / modal.mass_kg - (derivative[11] - base[11]) * arm
                       + float(model.phi_imu @ (derivative[model.layout.zeta_dot] - base[model.layout.zeta_dot])))
    assert out["imu_az"] - rigid["imu_az"] == pytest.approx(expected_change, rel=1e-9)
    elastic = float(model.phi_imu @ (derivative[model.layout.zeta_dot] - base[model.layout.zeta_dot]))
    assert abs(elastic) > 1e-3  # the tail force excites bending that the accelerometer feels


def test_accelerometer_elastic_acceleration(modal):
    """In vacuum with only zeta_1 displaced: imu_az = phi_1(s_imu) zeta_dd_1 = -w_1^2 phi_1 zeta_1."""
    model = make_model(modal, imu_station_m=1.0, geometric_stiffness=False)
    state = level_state(model)
    state[model.layout.zeta.start] = 1e-3
    out = model.outputs(state, NO_AIR)
    phi, _ = modal.bending_at(np.array([1.0]))
    omega = modal.bending_omega_rad_s[0]
    assert out["imu_az"] == pytest.approx(-omega**2 * phi[0, 0] * 1e-3, rel=1e-9)
    assert out["imu_ay"] == 0.0 and out["imu_ax"] == 0.0


def test_imu_station_validated(modal):
    with pytest.raises(InputError, match="imu_station_m"):
        make_model(modal, imu_station_m=12.0)
    data = vehicle_a().to_dict()
    data["imu_station_m"] = -1.0
    with pytest.raises(InputError, match="imu_station_m"):
        vehicle_from_dict(data)
    data["imu_station_m"] = 7.5
    assert vehicle_from_dict(data).imu_station_m == 7.5
    del data["imu_station_m"], data["fin_cn_delta_per_rad"]
    defaults = vehicle_from_dict(data)
    assert (defaults.imu_station_m, defaults.fin_cn_delta_per_rad) == (2.5, 2.0)
