"""Initial attitude from velocity-axis angles and the wind-to-body rotation (SPEC section 6).

alpha0, beta0, the flight path angle, the heading and the bank angle of the velocity axes must
hold exactly for any values, in the monolithic simulator and in the FlexibleVehicle FMU (which
share :func:`flexvehicle.quaternion.from_flight_angles` through ``initial_state``).
"""

import math
import textwrap

import numpy as np
import pytest

from fmu_support import run_snippet
from flexvehicle import quaternion as quat
from flexvehicle.dynamics import FlightInputs, InitialConditions, ModelOptions, build_model

# (flight path angle, alpha0, beta0, roll0, heading) [deg]
CASES = [
    (30.0, 5.0, 5.0, 0.0, 0.0),        # the case: the old 3-2-1 gave alpha 4.905, beta 4.329
    (30.0, 5.0, 5.0, 40.0, 20.0),
    (-60.0, 8.0, -7.0, 120.0, -135.0),
    (0.0, 1.0, 0.5, 0.0, 0.0),         # scenario A
    (85.0, -3.0, 9.0, -170.0, 179.0),
]
SPEED_OF_SOUND_M_S = 336.43
WIND_NED_M_S = (12.0, -7.0, 3.0)


@pytest.fixture(scope="module")
def rigid_model():
    return build_model(options=ModelOptions(elastic=False))


def velocity_angles(velocity_ned):
    """Flight path angle and heading [rad] of a NED velocity."""
    speed = np.linalg.norm(velocity_ned)
    return math.asin(-velocity_ned[2] / speed), math.atan2(velocity_ned[1], velocity_ned[0])


@pytest.mark.parametrize("gamma_deg, alpha_deg, beta_deg, roll_deg, heading_deg", CASES)
def test_initial_state_holds_every_angle(rigid_model, gamma_deg, alpha_deg, beta_deg, roll_deg, heading_deg):
    gamma, alpha, beta, roll, heading = map(math.radians, (gamma_deg, alpha_deg, beta_deg, roll_deg, heading_deg))
    conditions = InitialConditions(mach=3.0, flight_path_angle_rad=gamma, alpha_rad=alpha, beta_rad=beta,
                                   roll_rad=roll, heading_rad=heading)
    state = rigid_model.initial_state(conditions, SPEED_OF_SOUND_M_S, WIND_NED_M_S)
    inputs = FlightInputs(0.0, False, 1.0, SPEED_OF_SOUND_M_S, *WIND_NED_M_S)
    air = rigid_model.air_data(state, inputs)
    assert air.alpha_rad == pytest.approx(alpha, abs=1e-14)
    assert air.beta_rad == pytest.approx(beta, abs=1e-14)
    assert air.mach == pytest.approx(3.0, rel=1e-14)
    air_velocity = state[3:6] - np.array(WIND_NED_M_S)
    path, course = velocity_angles(air_velocity)
    assert path == pytest.approx(gamma, abs=1e-13)
    assert math.remainder(course - heading, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
    # the bank angle: the velocity axes' y axis (in body axes R_y(-alpha) R_z(beta) e_y) has the
    # down component sin(mu) cos(gamma) of the 3-2-1 velocity-axis attitude
    dcm = quat.dcm_body_to_inertial(state[6:10])
    y_velocity_axes = dcm @ np.array([-math.sin(beta) * math.cos(alpha), math.cos(beta),
                                      -math.sin(beta) * math.sin(alpha)])
    assert y_velocity_axes[2] == pytest.approx(math.sin(roll) * math.cos(gamma), abs=1e-14)
    assert np.linalg.norm(state[6:10]) == pytest.approx(1.0, abs=1e-15)


@pytest.mark.parametrize("heading_deg, alpha_deg, beta_deg", [(0.0, 1.0, 0.5), (37.0, -4.0, 6.0)])
def test_level_unbanked_flight_reduces_to_the_321_sequence(heading_deg, alpha_deg, beta_deg):
    heading, alpha, beta = map(math.radians, (heading_deg, alpha_deg, beta_deg))
    attitude = quat.from_flight_angles(heading, 0.0, 0.0, alpha, beta)
    yaw, pitch, roll = quat.to_euler_321(attitude)
    assert yaw == pytest.approx(heading - beta, abs=1e-15)
    assert pitch == pytest.approx(alpha, abs=1e-15)
    assert roll == pytest.approx(0.0, abs=1e-15)
    np.testing.assert_allclose(attitude, quat.from_euler_321(heading - beta, alpha, 0.0), atol=1e-16)


def test_no_aerodynamic_angles_gives_the_velocity_axes():
    attitude = quat.from_flight_angles(0.4, -0.3, 1.1, 0.0, 0.0)
    np.testing.assert_allclose(attitude, quat.from_euler_321(0.4, -0.3, 1.1), atol=1e-16)


def test_product_composes_direction_cosine_matrices():
    rng = np.random.default_rng(3)
    left, right = (quat.normalized(rng.normal(size=4)) for _ in range(2))
    np.testing.assert_allclose(quat.dcm_body_to_inertial(quat.product(left, right)),
                               quat.dcm_body_to_inertial(left) @ quat.dcm_body_to_inertial(right), atol=1e-15)


def test_fmu_starts_at_the_requested_angles(fmu_provider):
    """The FlexibleVehicle FMU's first outputs hold alpha0, beta0, gamma and heading."""
    gamma, alpha, beta, roll, heading = map(math.radians, (30.0, 5.0, 5.0, 40.0, 20.0))
    code = textwrap.dedent("""
        veh = FmuDriver(ARGS["fmu"], "vehicle")
        veh.initialize(0.0, parameters=ARGS["parameters"],
                       inputs={"air_density": 1.1117, "speed_of_sound": ARGS["a"]})
        emit({name: veh.get(name) for name in ("alpha", "beta", "mach", "v_north", "v_east", "v_down",
                                              "roll", "pitch", "yaw")})
    """)
    parameters = {"flight_path_angle0": gamma, "alpha0": alpha, "beta0": beta, "roll0": roll,
                  "heading0": heading, "mach0": 3.0, "elastic": False}
    result = run_snippet(code, {"fmu": str(fmu_provider.path("FlexibleVehicle")), "parameters": parameters,
                                "a": SPEED_OF_SOUND_M_S}, timeout=300)
    assert result["alpha"] == pytest.approx(alpha, abs=1e-13)
    assert result["beta"] == pytest.approx(beta, abs=1e-13)
    path, course = velocity_angles(np.array([result["v_north"], result["v_east"], result["v_down"]]))
    assert path == pytest.approx(gamma, abs=1e-13) and course == pytest.approx(heading, abs=1e-13)
    expected = quat.to_euler_321(quat.from_flight_angles(heading, gamma, roll, alpha, beta))
    np.testing.assert_allclose([result["yaw"], result["pitch"], result["roll"]], expected, atol=1e-13)
