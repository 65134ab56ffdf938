"""Thrust misalignment and lateral CG offset (flexvehicle.dynamics, "Thrust misalignment and CG
offset"): analytic loads of the rigid vehicle in vacuum, the mirror symmetry of pitch and yaw
misalignment on the axisymmetric vehicle, the modal forcing at the nozzle, zero values bit for
bit the aligned model, and the one-line errors."""

import math

import numpy as np
import pytest

from flexvehicle.dynamics import FlightInputs, InitialConditions, ModelOptions, build_model
from flexvehicle.errors import InputError
from flexvehicle.structure import modal_analysis
from flexvehicle.vehicle import vehicle_a

THRUST_N = 9.0e4
#: Near vacuum: the aerodynamic loads are ~1e-25 of the thrust's.
VACUUM = FlightInputs(THRUST_N, True, 1e-30, 330.0)


@pytest.fixture(scope="module")
def modal():
    return modal_analysis(vehicle_a(), n_bending=6, n_torsion=3, n_elements=200)


def model_with(modal, **options):
    return build_model(None, None, ModelOptions(gravity=False, **options), modal=modal)


def level_state(model, **initial):
    return model.initial_state(InitialConditions(mach=3.0, **initial), 330.0)


@pytest.mark.parametrize("delta", [0.01, -0.003, 0.2])
def test_rigid_pitch_misalignment_in_vacuum_gives_t_sin_delta_and_its_moment(modal, delta):
    model = model_with(modal, elastic=False, thrust_misalignment_pitch_rad=delta)
    state = level_state(model)
    derivative = model.rhs(0.0, state, VACUUM)
    arm = model.vehicle.nozzle_station_m - model.cg_station_m  # l_n = s_T - s_cg > 0 (nozzle aft)
    # body = NED for the level state heading north: u_dot along north, w_dot along down
    assert derivative[3] * model.mass_kg == pytest.approx(THRUST_N * math.cos(delta), rel=1e-12)
    assert derivative[5] * model.mass_kg == pytest.approx(THRUST_N * math.sin(delta), rel=1e-12)
    assert derivative[4] == pytest.approx(0.0, abs=1e-20)
    assert derivative[11] * model.inertia_pitch_kg_m2 == pytest.approx(THRUST_N * arm * math.sin(delta), rel=1e-12)
    assert derivative[12] == pytest.approx(0.0, abs=1e-20) and derivative[10] == pytest.approx(0.0, abs=1e-20)


def test_rigid_yaw_misalignment_in_vacuum_is_the_mirror(modal):
    delta = 0.02
    model = model_with(modal, elastic=False, thrust_misalignment_yaw_rad=delta)
    derivative = model.rhs(0.0, level_state(model), VACUUM)
    arm = model.vehicle.nozzle_station_m - model.cg_station_m
    assert derivative[4] * model.mass_kg == pytest.approx(THRUST_N * math.sin(delta), rel=1e-12)
    assert derivative[12] * model.inertia_pitch_kg_m2 == pytest.approx(-THRUST_N * arm * math.sin(delta), rel=1e-12)
    assert derivative[11] == pytest.approx(0.0, abs=1e-20)


def test_both_angles_give_the_unit_direction_of_the_two_projections(modal):
    pitch, yaw = 0.05, -0.12
    model = model_with(modal, elastic=False, thrust_misalignment_pitch_rad=pitch, thrust_misalignment_yaw_rad=yaw)
    dx, dy, dz = model.thrust_direction
    assert dx * dx + dy * dy + dz * dz == pytest.approx(1.0, rel=1e-15)
    assert math.atan2(dz, dx) == pytest.approx(pitch, rel=1e-14)  # projection on x-z
    assert math.atan2(dy, dx) == pytest.approx(yaw, rel=1e-14)    # projection on x-y


@pytest.mark.parametrize("offset_y, offset_z", [(0.0, 0.01), (-0.004, 0.0), (0.003, -0.006)])
def test_cg_offset_gives_the_axial_thrust_an_arm(modal, offset_y, offset_z):
    """A CG below the axis (z_c > 0) and the thrust on the axis: M_y = -T z_c (nose down)."""
    model = model_with(modal, elastic=False, cg_offset_y_m=offset_y, cg_offset_z_m=offset_z)
    derivative = model.rhs(0.0, level_state(model), VACUUM)
    inertia = model.inertia_pitch_kg_m2
    assert derivative[11] * inertia == pytest.approx(-THRUST_N * offset_z, rel=1e-12, abs=1e-18)
    assert derivative[12] * inertia == pytest.approx(THRUST_N * offset_y, rel=1e-12, abs=1e-18)
    assert derivative[3] * model.mass_kg == pytest.approx(THRUST_N, rel=1e-14)  # no lateral force
    assert derivative[5] == 0.0 and derivative[4] == 0.0


def test_cg_offset_arm_carries_the_axial_aerodynamic_force_too(modal):
    air = FlightInputs(0.0, False, 1.1117, 336.43)
    base = model_with(modal, elastic=False)
    offset = model_with(modal, elastic=False, cg_offset_z_m=0.01)
    state = level_state(base, alpha_rad=0.01)
    fx_aero = base.outputs(state, air)["aero_force_x"]
    assert fx_aero < -1e3
    difference = (offset.rhs(0.0, state, air)[11] - base.rhs(0.0, state, air)[11]) * base.inertia_pitch_kg_m2
    assert difference == pytest.approx(-0.01 * fx_aero, rel=1e-9)
    # the aerodynamic moment output carries the drag's arm, not the thrust's
    thrust_air = air._replace(thrust_n=THRUST_N, motor_on=True)
    outputs, reference = offset.outputs(state, thrust_air), base.outputs(state, thrust_air)
    assert outputs["aero_moment_y"] - reference["aero_moment_y"] == pytest.approx(
        -0.01 * outputs["aero_force_x"], rel=1e-9)


def mirror(model, vector):
    """The reflection y <-> z (a symmetry of the axisymmetric body) of a state or derivative at
    the identity attitude: east <-> down, the quaternion's (b, c, d) -> (-b, -d, -c), p -> -p,
    q -> -r, r -> -q, zeta <-> eta, gamma -> -gamma."""
    layout = model.layout
    out = np.array(vector, dtype=float)
    out[[1, 2]] = vector[[2, 1]]
    out[[4, 5]] = vector[[5, 4]]
    out[7:10] = -vector[7], -vector[9], -vector[8]
    out[10:13] = -vector[10], -vector[12], -vector[11]
    out[layout.zeta], out[layout.eta] = vector[layout.eta], vector[layout.zeta]
    out[layout.zeta_dot], out[layout.eta_dot] = vector[layout.eta_dot], vector[layout.zeta_dot]
    out[layout.gamma], out[layout.gamma_dot] = -vector[layout.gamma], -vector[layout.gamma_dot]
    return out


def test_yaw_misalignment_mirrors_pitch_misalignment_on_the_elastic_vehicle(modal):
    delta = 0.015
    pitch = model_with(modal, thrust_misalignment_pitch_rad=delta, cg_offset_z_m=0.004)
    yaw = model_with(modal, thrust_misalignment_yaw_rad=delta, cg_offset_y_m=0.004)
    rng = np.random.default_rng(4)
    for _ in range(5):
        state = np.zeros(pitch.layout.size)
        state[0:3] = (0.0, 0.0, -1000.0)
        state[3:6] = (1000.0, *rng.normal(0.0, 5.0, 2))
        state[6] = 1.0  # identity attitude: body = NED
        state[10:13] = rng.normal(0.0, 0.2, 3)
        state[13:] = rng.normal(0.0, 1e-3, state.size - 13)
        expected = mirror(pitch, pitch.rhs(0.0, state, VACUUM))
        actual = yaw.rhs(0.0, mirror(pitch, state), VACUUM)
        scale = np.maximum(np.abs(expected), 1e-6 * np.max(np.abs(expected[13:])))
        assert np.all(np.abs(actual - expected) <= 1e-10 * scale), np.abs(actual - expected) / scale


def test_lateral_thrust_loads_the_modes_through_the_nozzle_values(modal):
    delta = 0.01
    aligned = model_with(modal)
    misaligned = model_with(modal, thrust_misalignment_pitch_rad=delta)
    state = level_state(aligned)
    layout = aligned.layout
    n = layout.n_bending
    difference = misaligned.rhs(0.0, state, VACUUM) - aligned.rhs(0.0, state, VACUUM)
    phi = aligned.modal.station_modes(aligned.vehicle.nozzle_station_m).phi[:n]
    gen_mass = aligned.modal.bending_generalized_mass_kg[:n]
    # elastic state zero: the follower terms vanish, only the lateral force T sin(delta) at s_T acts
    np.testing.assert_allclose(difference[layout.zeta_dot], THRUST_N * math.sin(delta) * phi / gen_mass,
                               rtol=1e-10)
    np.testing.assert_allclose(difference[layout.eta_dot], 0.0, atol=1e-12)


def test_the_follower_terms_take_the_axial_component(modal):
    """With elastic coordinates the follower thrust's slope terms scale with T cos(delta)."""
    delta = 0.2
    aligned = model_with(modal)
    misaligned = model_with(modal, thrust_misalignment_yaw_rad=delta)
    state = level_state(aligned)
    state[aligned.layout.zeta] = [1e-3, -5e-4, 2e-4]
    y = np.zeros(aligned.n_y)
    y[:state.size - 13] = state[13:]
    follower = aligned.term_matrices[aligned._thrust_term, -4:] @ y  # per newton of axial thrust
    fy, fz, my, mz = misaligned.thrust_loads(THRUST_N, y)
    assert fz == pytest.approx(THRUST_N * math.cos(delta) * follower[1], rel=1e-12)
    assert my == pytest.approx(THRUST_N * math.cos(delta) * follower[2], rel=1e-12)
    arm = aligned.vehicle.nozzle_station_m - aligned.cg_station_m
    assert fy == pytest.approx(THRUST_N * math.sin(delta), rel=1e-12)
    assert mz == pytest.approx(-THRUST_N * arm * math.sin(delta), rel=1e-12)


def test_zero_values_are_bit_for_bit_the_aligned_model(modal):
    default = build_model(None, None, ModelOptions(), modal=modal)
    zeros = build_model(None, None, ModelOptions(thrust_misalignment_pitch_rad=0.0, thrust_misalignment_yaw_rad=-0.0,
                                                 cg_offset_y_m=0.0, cg_offset_z_m=-0.0), modal=modal)
    assert not zeros.thrust_misaligned and not zeros.cg_offset
    rng = np.random.default_rng(9)
    for _ in range(5):
        state = level_state(default, alpha_rad=rng.uniform(-0.05, 0.05), q_rad_s=rng.uniform(-0.2, 0.2))
        state[13:] = rng.normal(0.0, 1e-3, state.size - 13)
        inputs = FlightInputs(THRUST_N, True, 1.1, 336.0)
        np.testing.assert_array_equal(zeros.rhs(0.0, state, inputs), default.rhs(0.0, state, inputs))
        assert zeros.outputs(state, inputs) == default.outputs(state, inputs)


@pytest.mark.parametrize("options, message", [
    (dict(thrust_misalignment_pitch_rad=0.3), r"thrust_misalignment_pitch_rad = 0.3 must be within \[-0.2, 0.2\] rad"),
    (dict(thrust_misalignment_yaw_rad=math.nan), "thrust_misalignment_yaw_rad = nan must be within"),
    (dict(cg_offset_y_m=math.inf), "cg_offset_y_m = inf must be a finite number"),
    (dict(cg_offset_z_m="0.1"), "cg_offset_z_m = '0.1' must be a finite number"),
])
def test_bad_values_are_one_line_errors(options, message):
    with pytest.raises(InputError, match=message):
        ModelOptions(**options).validated()


def test_a_cg_offset_outside_the_body_is_refused(modal):
    with pytest.raises(InputError, match=r"cg_offset_z_m = 0.5 m lies outside the body \(radius 0.25 m\)"):
        model_with(modal, cg_offset_z_m=0.5)


# ------------------------------------------------------------------ scenario keys, simulate, C runtime
def test_scenario_keys_fly_on_both_runtimes_alike(tmp_path):
    """The scenario keys reach the model: the flight differs from the aligned one, and the C
    runtime flies the same terms (every recorded value within 1e-10 of its column's scale)."""
    import json

    from flexvehicle.simulate import Scenario, load_scenario, simulate

    pytest.importorskip("flexvehicle.runtime.vehicle")
    path = tmp_path / "misaligned.json"
    path.write_text(json.dumps({"duration_s": 0.3, "thrust_misalignment_pitch_rad": 0.01,
                                "thrust_misalignment_yaw_rad": -0.005, "cg_offset_y_m": 0.002,
                                "cg_offset_z_m": 0.004}))
    scenario = load_scenario(path)
    options = ModelOptions(n_bending_modes=2, n_torsion_modes=1)
    kwargs = dict(step_s=1e-3, output_interval_s=1e-2)
    python = simulate(scenario, options, **kwargs)
    try:
        c = simulate(scenario, options, runtime="c", **kwargs)
    except InputError as error:  # no C compiler here
        pytest.skip(str(error))
    aligned = simulate(Scenario(duration_s=0.3, initial=scenario.initial), options, **kwargs)
    for name in ("alpha", "beta", "q", "r", "zeta_1", "eta_1"):
        scale = float(np.max(np.abs(python.table[name])))
        assert float(np.max(np.abs(c.table[name] - python.table[name]))) <= 1e-10 * scale, name
    assert abs(python.table["q"][-1] - aligned.table["q"][-1]) > 1e-3
    assert abs(python.table["r"][-1] - aligned.table["r"][-1]) > 1e-4


def test_scenario_values_are_checked_and_not_given_twice(tmp_path):
    from flexvehicle.simulate import Scenario, scenario_from_data, scenario_options

    with pytest.raises(InputError, match=r"^where: scenario thrust_misalignment_yaw_rad = -0.25 must be within"):
        scenario_from_data({"thrust_misalignment_yaw_rad": -0.25}, "where", tmp_path)
    scenario = Scenario(cg_offset_z_m=0.01)
    assert scenario_options(scenario, ModelOptions()).cg_offset_z_m == 0.01
    assert scenario_options(scenario, ModelOptions(cg_offset_z_m=0.01)).cg_offset_z_m == 0.01
    with pytest.raises(InputError, match="scenario cg_offset_z_m = 0.01 and the model option cg_offset_z_m = 0.02 "
                                         "differ: give it once"):
        scenario_options(scenario, ModelOptions(cg_offset_z_m=0.02))
