"""Internal loads by force summation (SPEC section 12): free-end balance at every instant, a
quasi-static pull-up against a hand calculation, force summation against mode displacement."""

import numpy as np
import pytest

from flexvehicle import loads
from flexvehicle.aero import AeroModel, vehicle_a_model
from flexvehicle.dynamics import FlightInputs, InitialConditions, ModelOptions, build_model
from flexvehicle.errors import InputError
from flexvehicle.structure import modal_analysis
from flexvehicle.vehicle import vehicle_a, vehicle_from_dict

#: Free-end tolerance: a load at an end divided by the largest load of its kind along the body.
#: The end sums are the equations of motion's own sums (same exact quadrature), so only
#: round-off remains (measured ~1e-14); 1e-10 leaves room for other BLAS orderings.
END_TOLERANCE = 1e-10

STATIONS = np.linspace(0.0, 10.0, 41)


@pytest.fixture(scope="module")
def modal8():
    return modal_analysis(vehicle_a(), n_bending=8, n_torsion=10, n_elements=200)


def random_state(model, rng):
    """A random flight state: attitude, rates, elastic coordinates and velocities."""
    state = model.initial_state(
        InitialConditions(altitude_m=2000.0, mach=rng.uniform(1.5, 4.0), alpha_rad=rng.uniform(-0.1, 0.1),
                          beta_rad=rng.uniform(-0.1, 0.1), roll_rad=rng.uniform(-1, 1),
                          flight_path_angle_rad=rng.uniform(-0.5, 0.5), p_rad_s=rng.uniform(-2, 2),
                          q_rad_s=rng.uniform(-0.5, 0.5), r_rad_s=rng.uniform(-0.5, 0.5)), 330.0)
    n_el = model.layout.size - 13
    state[13:] = rng.normal(size=n_el) * np.where(np.arange(n_el) % 2 == 0, 2e-3, 5e-2)
    return state


def random_inputs(rng, fins=True):
    return FlightInputs(rng.uniform(0.0, 1.2e5), bool(rng.integers(2)), rng.uniform(0.3, 1.2), 330.0,
                        fin_pitch_rad=rng.uniform(-0.05, 0.05) if fins else 0.0,
                        fin_yaw_rad=rng.uniform(-0.05, 0.05) if fins else 0.0,
                        fin_roll_rad=rng.uniform(-0.05, 0.05) if fins else 0.0)


def scale_of(values):
    return max(np.max(np.abs(values)), 1.0)


def vehicle_a_with(**changes):
    data = vehicle_a().to_dict()
    data.update(changes)
    return vehicle_from_dict(data)


@pytest.mark.parametrize("options", [
    dict(n_bending_modes=3, n_torsion_modes=1),
    dict(n_bending_modes=6, n_torsion_modes=3, paper_diagonal=True),
    dict(n_bending_modes=2, n_torsion_modes=2, axial_force_follower=False, geometric_stiffness=False),
    dict(elastic=False),
    dict(n_bending_modes=3, n_torsion_modes=1, thrust_misalignment_pitch_rad=0.05, thrust_misalignment_yaw_rad=-0.03,
         cg_offset_y_m=0.004, cg_offset_z_m=-0.007),
    dict(elastic=False, thrust_misalignment_pitch_rad=-0.02, cg_offset_z_m=0.01),
])
def test_loads_vanish_at_both_ends_but_the_thrust_at_the_nozzle(modal8, options):
    """At s = 0 nothing lies ahead: exactly zero. At s = L every load but the thrust at the nozzle
    (s_T = L) is ahead: the loads are minus the thrust's axial and lateral part, and zero moments
    (the thrust acts at the cut's own deflected point)."""
    model = build_model(vehicle_a(), vehicle_a_model(), ModelOptions(**options), modal=modal8)
    load_model = loads.LoadModel(model, STATIONS)
    rng = np.random.default_rng(12)
    nozzle = model.modal.station_modes(10.0)
    n = model.layout.n_bending
    for _ in range(8):
        state = random_state(model, rng)
        inputs = random_inputs(rng)
        result = load_model.loads(state, inputs)
        slope_z = float(nozzle.dphi[:n] @ state[model.layout.zeta]) if n else 0.0
        slope_y = float(nozzle.dphi[:n] @ state[model.layout.eta]) if n else 0.0
        dx, dy, dz = model.thrust_direction  # a misaligned thrust: its lateral components too
        thrust = inputs.thrust_n
        thrust_at_end = {"force_x": thrust * dx, "shear_y": thrust * dy - thrust * dx * slope_y,
                         "shear_z": thrust * dz - thrust * dx * slope_z, "torque": 0.0, "bending_y": 0.0,
                         "bending_z": 0.0}
        for name in loads.LOAD_NAMES:
            values = getattr(result, name)
            assert values[0] == 0.0, name
            residual = values[-1] + thrust_at_end[name]
            assert abs(residual) <= END_TOLERANCE * scale_of(values), (name, residual, scale_of(values))
        assert scale_of(result.bending_y) > 1e3  # the loads are not trivially zero


@pytest.mark.parametrize("extra", [{}, dict(thrust_misalignment_pitch_rad=0.04, thrust_misalignment_yaw_rad=0.06,
                                           cg_offset_y_m=-0.008, cg_offset_z_m=0.005)])
def test_loads_vanish_at_the_aft_end_when_the_nozzle_is_inside_the_body(extra):
    """With the nozzle at 9.5 m every load lies ahead of the cut at L: all six vanish (also with
    a misaligned thrust and an offset CG: their point load and the offset mass line's arm)."""
    vehicle = vehicle_a_with(nozzle_station_m=9.5)
    model = build_model(vehicle, vehicle_a_model(), ModelOptions(n_bending_modes=4, n_torsion_modes=2, n_elements=120,
                                                                 **extra))
    load_model = loads.LoadModel(model, STATIONS)
    rng = np.random.default_rng(5)
    for _ in range(6):
        result = load_model.loads(random_state(model, rng), random_inputs(rng))
        for name in loads.LOAD_NAMES:
            values = getattr(result, name)
            assert abs(values[-1]) <= END_TOLERANCE * scale_of(values), name


def uniform_beam(length_m=10.0, mass_per_length=100.0):
    """A uniform beam with concentrated lift slopes at nose and tail (SPEC section 7's beam)."""
    data = vehicle_a().to_dict()
    segment = dict(data["properties"]["segments"][1], start_m=0.0, end_m=length_m,
                   mass_per_length_kg_per_m=mass_per_length)
    data.update(properties={"kind": "segments", "segments": [segment]},
                lift_parts=[{"name": "nose", "shape": "point", "start_m": 0.0, "end_m": 0.0},
                            {"name": "tail", "shape": "point", "start_m": length_m, "end_m": length_m}],
                length_m=length_m, fin_station_m=9.0, imu_station_m=2.5, nozzle_station_m=length_m,
                axial_force_station_m=0.0)
    return vehicle_from_dict(data)


def test_quasi_static_pull_up_agrees_with_a_hand_calculation():
    """Rigid uniform beam (m0 = 100 kg/m, L = 10 m) pulling up (q = 0.1 rad/s, alpha = 4 deg),
    lift as two point forces F_n (nose) and F_t (tail) that carry the model's aerodynamic force
    and moment: F_n + F_t = F_z, (L/2)(F_t - F_n) = M_y. By hand, with the d'Alembert load
    -m0 (F_z / m - q_dot x) and q_dot = M_y / (m L^2 / 12):

        V_z(L/2) = (F_t - F_n) / 4,     M_y(L/2) = -(F_n + F_t) L / 8,
        V_z(s) = F_n - m0 s F_z / m + m0 q_dot (L s / 2 - s^2 / 2)  (any s in (0, L)).
    """
    L, m0 = 10.0, 100.0
    model = build_model(uniform_beam(L, m0), vehicle_a_model(), ModelOptions(elastic=False, n_elements=40))
    assert model.cg_station_m == pytest.approx(L / 2, rel=1e-14)
    state = model.initial_state(InitialConditions(altitude_m=3000.0, mach=3.0, alpha_rad=np.radians(4.0),
                                                  q_rad_s=0.1), 328.6)
    inputs = FlightInputs(9.0e4, True, 0.909, 328.6)
    out = model.outputs(state, inputs)
    fz, my = out["aero_force_z"], out["aero_moment_y"]
    f_tail = 0.5 * fz + my / L
    f_nose = fz - f_tail
    mass = m0 * L
    q_dot = my / (mass * L * L / 12.0)
    assert fz < -1e4 and abs(my) > 1e3  # a real pull-up: lift upwards, unbalanced moment
    s = np.array([0.5 * L, 2.0, 7.3])
    result = loads.internal_loads(model, state, inputs, s)
    assert result.shear_z[0] == pytest.approx((f_tail - f_nose) / 4.0, rel=1e-10)
    assert result.bending_y[0] == pytest.approx(-(f_nose + f_tail) * L / 8.0, rel=1e-10)
    hand_shear = f_nose - m0 * s * fz / mass + m0 * q_dot * (L * s / 2.0 - s * s / 2.0)
    hand_moment = (-s * f_nose + m0 * fz / mass * s * s / 2.0
                   - m0 * q_dot * (L * s * s / 4.0 - s ** 3 / 6.0))
    np.testing.assert_allclose(result.shear_z, hand_shear, rtol=1e-10)
    np.testing.assert_allclose(result.bending_y, hand_moment, rtol=1e-10)
    # the axial load: thrust at L not ahead; drag at the nose, the axial inertia -m0 F_x / m and
    # the centripetal load m0 q^2 x of the pull-up
    fx_total = out["aero_force_x"] + inputs.thrust_n
    hand_axial = out["aero_force_x"] - m0 * s * fx_total / mass + m0 * 0.1 ** 2 * (L * s / 2.0 - s * s / 2.0)
    np.testing.assert_allclose(result.force_x, hand_axial, rtol=1e-10)


def quasi_static(model, state, inputs):
    """The state with the elastic coordinates at their quasi-static equilibrium (zeta_dd = 0 with
    zeta_dot = 0): the elastic accelerations are affine in the coordinates, so one linear solve."""
    layout = model.layout
    coords = np.r_[np.arange(layout.zeta.start, layout.zeta.stop), np.arange(layout.eta.start, layout.eta.stop),
                   np.arange(layout.gamma.start, layout.gamma.stop)]
    accelerations = np.r_[np.arange(layout.zeta_dot.start, layout.zeta_dot.stop),
                          np.arange(layout.eta_dot.start, layout.eta_dot.stop),
                          np.arange(layout.gamma_dot.start, layout.gamma_dot.stop)]
    base = model.rhs(0.0, state, inputs)[accelerations]
    matrix = np.empty((coords.size, coords.size))
    for column, index in enumerate(coords):
        shifted = state.copy()
        shifted[index] += 1e-3
        matrix[:, column] = (model.rhs(0.0, shifted, inputs)[accelerations] - base) / 1e-3
    state = state.copy()
    state[coords] = np.linalg.solve(matrix, -base)
    assert np.max(np.abs(model.rhs(0.0, state, inputs)[accelerations])) < 1e-9
    return state


def symmetric_aero():
    """Vehicle A's linear, symmetric aerodynamic model: its global loads are exactly the linear
    strip-theory loads that force the modes (SPEC section 4), so nothing but modal truncation
    separates the two methods (vehicle A's own model has cross-coupling and nonlinear terms that
    reach the rigid body only)."""
    from pathlib import Path

    import flexvehicle
    return AeroModel.from_json(Path(flexvehicle.__file__).parent / "data" / "aero_vehicle_a_symmetric.json")


def convergence(modal, aero, pairs, inputs):
    """Largest |FS - MD| / largest |FS| of (bending, torque) for (n_bending, n_torsion) pairs."""
    stations = np.array([1.0, 2.5, 5.0, 7.5, 9.0])
    bending_errors, torque_errors, force_summation = [], [], []
    for n, nt in pairs:
        model = build_model(vehicle_a(), aero, ModelOptions(n_bending_modes=n, n_torsion_modes=nt, gravity=False),
                            modal=modal)
        state = model.initial_state(InitialConditions(altitude_m=1000.0, mach=2.5, alpha_rad=0.05, beta_rad=0.02),
                                    336.0)
        state = quasi_static(model, state, inputs)
        load_model = loads.LoadModel(model, stations)
        fs, md = load_model.loads(state, inputs), load_model.mode_displacement(state)
        bending_errors.append(max(np.max(np.abs(fs.bending_y - md.bending_y)) / np.max(np.abs(fs.bending_y)),
                                  np.max(np.abs(fs.bending_z - md.bending_z)) / np.max(np.abs(fs.bending_z))))
        torque_errors.append(np.max(np.abs(fs.torque - md.torque)) / max(np.max(np.abs(fs.torque)), 1e-300))
        force_summation.append(np.r_[fs.bending_y, fs.bending_z])
    spread = np.max(np.abs(np.array(force_summation) - force_summation[-1])) / np.max(np.abs(force_summation[-1]))
    return bending_errors, torque_errors, spread


def test_force_summation_and_mode_displacement_converge_to_each_other(modal8):
    """Quasi-static aeroelastic equilibrium of vehicle A at Mach 2.5, alpha 0.05, beta 0.02, 90 kN
    thrust: the mode-displacement moments -EI sum phi'' zeta and EI sum phi'' eta approach the
    force-summation ones as bending modes are added, while force summation hardly moves (it
    converges fast). Torque likewise with torsion modes, on vehicle A's own model (roll moment
    from Cl at the fins; a point torque makes mode displacement converge slowly)."""
    inputs = FlightInputs(9.0e4, True, 1.1, 336.0)
    bending, _, spread = convergence(modal8, symmetric_aero(), ((1, 1), (2, 1), (4, 1), (6, 1), (8, 1)), inputs)
    print("bending |FS - MD| / |FS|:", np.round(bending, 4), "FS spread", spread)
    # measured: 0.25, 0.17, 0.063, 0.019, 0.0075 for 1, 2, 4, 6, 8 modes; FS spread 0.0085
    assert bending[-1] < 0.02
    assert bending[-1] < 0.4 * bending[0]
    assert all(later < earlier * 1.05 for earlier, later in zip(bending, bending[1:])), bending
    assert spread < 0.01
    _, torque, _ = convergence(modal8, vehicle_a_model(), ((1, 1), (1, 4), (1, 10)), inputs)
    print("torque |FS - MD| / |FS|:", np.round(torque, 4))  # measured 0.77, 0.24, 0.087
    assert torque[-1] < 0.12 and torque[-1] < 0.2 * torque[0], torque


def test_rigid_part_amplitudes_reproduce_force_and_moment():
    model = build_model(vehicle_a(), vehicle_a_model(), ModelOptions(elastic=False, n_elements=60))
    load_model = loads.LoadModel(model, [5.0])
    x = model.cg_station_m - load_model.part_centroids_m
    for force, moment in ((-3.0e4, 2.0e4), (0.0, 1.0e4), (5.0e3, 0.0)):
        u = load_model.rigid_part_amplitudes(force, moment, "z")
        assert u.sum() == pytest.approx(force, abs=1e-9)
        assert -(x @ u) == pytest.approx(moment, rel=1e-12, abs=1e-9)
        u = load_model.rigid_part_amplitudes(force, moment, "y")
        assert x @ u == pytest.approx(moment, rel=1e-12, abs=1e-9)


@pytest.mark.parametrize("stations, message", [
    ([11.0], "load station 11.0 m must be within [0, 10] m"),
    ([float("nan")], "load station nan m must be within"),
    ([], "give at least one station"),
    (["a"], "must be numbers in metres"),
])
def test_bad_stations_are_refused_in_one_line(stations, message):
    model = build_model(vehicle_a(), vehicle_a_model(), ModelOptions(elastic=False, n_elements=60))
    with pytest.raises(InputError, match=message.replace("[", r"\[").replace("]", r"\]")):
        loads.LoadModel(model, stations)
