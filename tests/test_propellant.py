"""Propellant burn and variable mass (SPEC section 12): the vehicle data's propellant block, mass
properties against the burned fraction, quasi-steady modes and their interpolation, the
variable-mass rigid terms, the burn schedule, and the constant-mass default left unchanged."""

import json

import numpy as np
import pytest

from flexvehicle import propellant
from flexvehicle.cli import main
from flexvehicle.dynamics import FlightInputs, InitialConditions, ModelOptions, build_model
from flexvehicle.errors import InputError
from flexvehicle.structure import modal_analysis
from flexvehicle.thrust import ThrustCurve
from flexvehicle.vehicle import vehicle_a, vehicle_a_propellant, vehicle_from_dict

OPTIONS = ModelOptions(n_bending_modes=3, n_torsion_modes=1, n_elements=120)


@pytest.fixture(scope="module")
def variable5():
    return propellant.VariableMassModel(vehicle_a_propellant(), None, OPTIONS, total_impulse_ns=3.6e5, n_fractions=5)


def flight_state(model, rng):
    state = model.initial_state(InitialConditions(altitude_m=1000.0, mach=3.0, alpha_rad=0.02, beta_rad=0.01,
                                                  p_rad_s=0.4, q_rad_s=0.1, r_rad_s=-0.05), 336.0)
    state[13:] = rng.normal(size=state.size - 13) * 1e-3
    return state


def test_vehicle_a_propellant_is_vehicle_a_loaded_with_13_percent_in_the_motor_section():
    loaded, printed = vehicle_a_propellant(), vehicle_a()
    grain = loaded.propellant
    assert (grain.start_m, grain.end_m, grain.mass_kg, grain.regression) == (4.0, 9.4, 143.0, "uniform")
    s = np.linspace(0.0, 10.0, 1001)
    assert np.array_equal(loaded.mass_per_length(s), printed.mass_per_length(s))
    full, empty = modal_analysis(loaded, 3, 1, 200), modal_analysis(loaded.at_burned_fraction(1.0), 3, 1, 200)
    reference = modal_analysis(printed, 3, 1, 200)
    assert np.array_equal(full.bending_omega_rad_s, reference.bending_omega_rad_s)  # same mesh, same modes
    assert grain.mass_kg / full.mass_kg == pytest.approx(0.130, abs=5e-4)
    assert empty.mass_kg == pytest.approx(full.mass_kg - 143.0, rel=1e-14)
    # the constant-mass model of the loaded vehicle is vehicle A's, bit for bit
    a, b = build_model(loaded, None, OPTIONS), build_model(printed, None, OPTIONS)
    state = flight_state(a, np.random.default_rng(0))
    inputs = FlightInputs(9e4, True, 1.1, 336.0)
    assert np.array_equal(a.rhs(0.0, state, inputs), b.rhs(0.0, state, inputs))


@pytest.mark.parametrize("regression", ["uniform", "from_forward_end", "from_aft_end"])
def test_mass_cg_and_inertias_follow_the_burned_fraction_by_hand(regression):
    """m(f) = m0 - f m_p; the burned part (uniform: the whole grain at f m_p / l; from an end: a
    length f l full) leaves the CG and the inertia about it by the parallel-axis theorem, and
    I_x(f) = I_x0 - f m_p k^2. Against the modal analysis' exact quadrature."""
    data = vehicle_a_propellant().to_dict()
    data["propellant"]["regression"] = regression
    vehicle = vehicle_from_dict(data)
    full = modal_analysis(vehicle, 1, 1, 120)
    m0, s0, i0, ix0 = full.mass_kg, full.cg_station_m, full.inertia_pitch_kg_m2, full.inertia_roll_kg_m2
    a, b, mp, k = 4.0, 9.4, 143.0, vehicle.propellant.radius_of_gyration_m
    length = b - a
    for f in (0.0, 0.2, 0.5, 0.77, 1.0):
        burned_mass = f * mp
        if regression == "uniform":
            centre, burned_length = 0.5 * (a + b), length
        elif regression == "from_forward_end":
            centre, burned_length = a + 0.5 * f * length, f * length
        else:
            centre, burned_length = b - 0.5 * f * length, f * length
        mass = m0 - burned_mass
        cg = (m0 * s0 - burned_mass * centre) / mass
        inertia = i0 + m0 * (cg - s0) ** 2 - burned_mass * (burned_length ** 2 / 12.0 + (centre - cg) ** 2)
        modal = modal_analysis(vehicle.at_burned_fraction(f), 1, 1, 120)
        assert modal.mass_kg == pytest.approx(mass, rel=1e-13)
        assert modal.cg_station_m == pytest.approx(cg, rel=1e-13)
        assert modal.inertia_pitch_kg_m2 == pytest.approx(inertia, rel=1e-12)
        assert modal.inertia_roll_kg_m2 == pytest.approx(ix0 - burned_mass * k * k, rel=1e-13)


def test_quasi_steady_modes_keep_their_signs_and_interpolation_converges(variable5):
    """Unit nose value at every fraction: neighbouring shapes agree (MAC > 0.999, positive). The
    interpolated model at f = 0.3 approaches the model built at 0.3 as fractions are added,
    about as 1/N^2 (measured on the modal accelerations: 2.99, 0.77, 0.135, 0.049 m/s^2 for
    N = 2, 3, 5, 9 against 584), and equals a grid fraction's model exactly."""
    agreement = propellant.mode_sign_agreement(variable5.models)
    assert np.all(agreement > 0.999), agreement
    for model in variable5.models:
        assert np.all(model.phi_nose == 1.0)
    vehicle = vehicle_a_propellant()
    exact = build_model(vehicle.at_burned_fraction(0.3), None, OPTIONS)
    rng = np.random.default_rng(4)
    state = flight_state(exact, rng)
    inputs = FlightInputs(0.0, False, 1.1, 336.0)
    reference = exact.rhs(0.0, state, inputs)
    errors = []
    for n in (2, 3, 5, 9):
        model = variable5 if n == 5 else propellant.VariableMassModel(vehicle, None, OPTIONS, total_impulse_ns=3.6e5,
                                                                        n_fractions=n)
        errors.append(np.max(np.abs(model.rhs(0.0, state, inputs, 0.3) - reference)))
    print("interpolation error against N = 2, 3, 5, 9:", errors)
    assert all(later < 0.6 * earlier for earlier, later in zip(errors, errors[1:])), errors
    assert errors[2] < 5e-4 * np.max(np.abs(reference[13:]))
    grid = build_model(vehicle.at_burned_fraction(0.25), None, OPTIONS)
    assert np.array_equal(variable5.rhs(0.0, state, inputs, 0.25), grid.rhs(0.0, state, inputs))


def test_variable_mass_terms_jet_damping_inertia_rate_coriolis(variable5):
    """With the motor off every variable-mass term is zero; burning at 90 kN the pitch
    acceleration changes by (m_dot l_n^2 - dI/dt) q / I, the roll acceleration by -(dI_x/dt) p / I_x,
    and the body-axis force by the exhaust's Coriolis force 2 m_dot (0, r x_n, -q x_n)."""
    rng = np.random.default_rng(7)
    state = flight_state(variable5.models[0], rng)
    f = 0.4
    model = variable5.model_at(f)
    off = FlightInputs(0.0, False, 1.1, 336.0)
    assert np.array_equal(variable5.rhs(0.0, state, off, f), model.rhs(0.0, state, off))
    on = FlightInputs(9e4, True, 1.1, 336.0)
    plain, burning = model.rhs(0.0, state, on), variable5.rhs(0.0, state, on, f)
    props = variable5.mass_properties(f)
    rate = 9e4 / 3.6e5
    m_dot = -143.0 * rate
    l_n = 10.0 - props["cg_station_m"]
    p, q, r = state[10:13]
    jet = m_dot * l_n ** 2 - props["d_inertia_pitch_kg_m2_df"] * rate
    assert jet < -500.0  # net damping: the jet (-783 N m s) beats the inertia loss (+156)
    assert burning[11] - plain[11] == pytest.approx(jet * q / props["inertia_pitch_kg_m2"], rel=1e-9)
    assert burning[12] - plain[12] == pytest.approx(jet * r / props["inertia_pitch_kg_m2"], rel=1e-9)
    assert burning[10] - plain[10] == pytest.approx(-props["d_inertia_roll_kg_m2_df"] * rate * p
                                                    / props["inertia_roll_kg_m2"], rel=1e-9)
    # Coriolis force in the body axes: rotate the inertial acceleration difference back
    a, b, c, d = state[6:10]
    dcm = np.array([[a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (a * c + b * d)],
                    [2 * (a * d + b * c), a * a - b * b + c * c - d * d, 2 * (c * d - a * b)],
                    [2 * (b * d - a * c), 2 * (a * b + c * d), a * a - b * b - c * c + d * d]])
    body = dcm.T @ (burning[3:6] - plain[3:6]) * props["mass_kg"]
    expected = np.array([2 * m_dot * props["d_cg_station_m_df"] * rate, 2 * m_dot * r * -l_n, -2 * m_dot * q * -l_n])
    np.testing.assert_allclose(body, expected, rtol=1e-9, atol=1e-9)


def test_burn_schedule_consumes_exactly_the_propellant():
    constant = ThrustCurve.constant(9e4, 4.0)
    schedule = propellant.BurnSchedule(constant.with_options(ignition_time_s=0.5))
    assert [schedule.fraction(t) for t in (0.0, 0.5, 2.5, 4.5, 9.0)] == [0.0, 0.0, 0.5, 1.0, 1.0]
    table = ThrustCurve.from_table([0.0, 1.0, 3.0], [0.0, 2e4, 1e4])
    schedule = propellant.BurnSchedule(table)
    assert schedule.total_impulse_ns == pytest.approx(4e4)
    assert schedule.fraction(1.0) == pytest.approx(1e4 / 4e4)
    assert schedule.fraction(2.0) == pytest.approx((1e4 + 0.5 * (2e4 + 1.5e4)) / 4e4)
    assert schedule.fraction(3.0) == 1.0
    with pytest.raises(InputError, match="delivers no impulse"):
        propellant.BurnSchedule(constant.with_options(thrust_scale=0.0))


def test_a_variable_mass_flight_burns_the_propellant_and_keeps_the_loads_balanced():
    from flexvehicle.simulate import scenario_a, simulate

    run = simulate(scenario_a(), ModelOptions(elastic=False, n_elements=60), step_s=2e-3, output_interval_s=0.1,
                   stop_s=5.0, variable_mass=True, burn_fractions=3, load_stations_m=[5.0, 10.0], envelope_stations=6)
    table = run.table
    at = {round(t, 6): i for i, t in enumerate(table["time"])}
    assert table["mass"][at[0.0]] == pytest.approx(1099.0, rel=1e-14)
    assert table["mass"][at[2.0]] == pytest.approx(1099.0 - 71.5, rel=1e-12)
    assert table["mass"][at[4.5]] == pytest.approx(956.0, rel=1e-12)
    assert table["burned_fraction"][at[4.5]] == 1.0 and table["jet_damping"][at[4.5]] == 0.0
    assert np.all(np.diff(table["cg_station"][: at[4.0] + 1]) < 0.0)  # the CG moves forward during the burn
    np.testing.assert_allclose(-table["force_x_at_10m"], table["thrust"], rtol=1e-9, atol=1e-6)
    assert run.units["mass"] == "kg" and run.settings["variable_mass"]["burn_fractions"] == 3
    # the same impulse on less mass: by burn-out the rocket equation gives
    # (T / m_dot) ln(m0 / m1) - I / m0 = 2517.5 ln(1099 / 956) - 327.6 = 23.4 m/s more, less the
    # larger drag deceleration of the lighter vehicle (a few m/s)
    constant = simulate(scenario_a(), ModelOptions(elastic=False, n_elements=60), step_s=2e-3, output_interval_s=0.1,
                        stop_s=5.0)
    gain = table["airspeed"][at[4.0]] - constant.table["airspeed"][at[4.0]]
    assert 15.0 < gain < 23.4, gain


def test_variable_mass_with_an_input_hold_converges_to_the_staged_run():
    """Held inputs (the co-simulation's way) burn the propellant by the held thrust: the mass at
    2 s is the staged run's (constant thrust: exact), and the flights agree closer as H shrinks."""
    from flexvehicle.simulate import scenario_a, simulate, variable_mass_model

    options = ModelOptions(elastic=False, n_elements=60)
    model = variable_mass_model(scenario_a(), options, 3)
    settings = dict(step_s=1e-3, output_interval_s=0.5, stop_s=4.5, variable_mass=True, variable_model=model)
    staged = simulate(scenario_a(), options, **settings).table
    differences = []
    for hold in (4e-3, 2e-3):
        held = simulate(scenario_a(), options, input_hold_s=hold, **settings).table
        assert held["mass"][4] == pytest.approx(1099.0 - 71.5, rel=1e-12)  # t = 2 s
        assert held["mass"][-1] == pytest.approx(956.0, rel=1e-12)
        differences.append(np.max(np.abs(held["airspeed"] - staged["airspeed"])))
    assert differences[1] < 0.5 * differences[0], differences


@pytest.mark.parametrize("arguments, message", [
    (["--variable-mass", "--burn-fractions", "1"], "--burn-fractions 1: must be within 2..101"),
])
def test_variable_mass_cli_errors(tmp_path, capsys, arguments, message):
    out = tmp_path / "never"
    assert main(["simulate", "--rigid", "--stop", "0.01", "--step", "1e-3", "--out", str(out), *arguments]) == 2
    error = capsys.readouterr().err.strip().splitlines()
    assert len(error) == 1 and message in error[0], error
    assert not out.exists()


def test_variable_mass_needs_a_propellant_block(tmp_path, capsys):
    vehicle = tmp_path / "plain.json"
    vehicle.write_text(json.dumps(vehicle_a().to_dict()), encoding="utf-8")
    scenario = tmp_path / "s.json"
    scenario.write_text(json.dumps({"vehicle_file": "plain.json", "variable_mass": True}), encoding="utf-8")
    out = tmp_path / "never"
    assert main(["simulate", "--rigid", "--config", str(scenario), "--stop", "0.01", "--step", "1e-3",
                 "--out", str(out)]) == 2
    assert "has no propellant block" in capsys.readouterr().err
    scenario.write_text(json.dumps({"variable_mass": "yes"}), encoding="utf-8")
    assert main(["simulate", "--config", str(scenario), "--out", str(out)]) == 2
    assert "variable_mass = " in capsys.readouterr().err and not out.exists()


@pytest.mark.parametrize("change, message", [
    ({"start_m": 9.0, "end_m": 4.0}, "field 'propellant.end_m' = 4.0: must be greater than propellant.start_m = 9"),
    ({"mass_kg": 700.0}, "field 'propellant.mass_kg' = 700.0: the grain's 129.63 kg/m exceeds"),
    ({"mass_kg": -1.0}, "field 'propellant.mass_kg' = -1.0: must be positive"),
    ({"regression": "sideways"}, "field 'propellant.regression' = \"sideways\": must be one of uniform"),
    ({"radius_of_gyration_m": 0.4}, "field 'propellant.radius_of_gyration_m' = 0.4: must be within [0, D/2 = 0.25]"),
    ({"end_m": 12.0}, "field 'propellant.end_m' = 12.0: station outside [0, 10] m"),
    ({"burn": 1}, "field 'propellant.burn' = 1: unknown key"),
])
def test_bad_propellant_blocks_are_refused_in_one_line(change, message):
    data = vehicle_a_propellant().to_dict()
    data["propellant"].update(change)
    with pytest.raises(InputError) as error:
        vehicle_from_dict(data)
    assert message in str(error.value) and "\n" not in str(error.value), str(error.value)


def test_propellant_mass_from_the_rasp_header(tmp_path):
    """``"mass_kg": "motor"`` takes the propellant mass of the .eng header (fifth field), and the
    burn then consumes it; without a .eng motor it is refused in one line."""
    (tmp_path / "motor.eng").write_text("; a motor\nM90 500 6000 0 120.5 300.0 test\n0.0 90000\n4.0 90000\n4.01 0\n",
                                        encoding="utf-8")
    data = vehicle_a_propellant().to_dict()
    data["motor"] = {"kind": "file", "path": "motor.eng"}
    data["propellant"]["mass_kg"] = "motor"
    vehicle = vehicle_from_dict(data, base_dir=tmp_path)
    assert vehicle.propellant.mass_kg == 120.5
    assert modal_analysis(vehicle.at_burned_fraction(1.0), 1, 1, 60).mass_kg == pytest.approx(1099.0 - 120.5, rel=1e-13)
    data["motor"] = {"kind": "constant", "thrust_n": 9e4, "burn_time_s": 4.0}
    with pytest.raises(InputError, match="needs a RASP .eng motor file"):
        vehicle_from_dict(data, base_dir=tmp_path)


def test_stability_at_a_burned_fraction(tmp_path, capsys):
    """``flexvehicle stability --burned-fraction`` and ``StabilityCase.burned_fraction`` analyse the
    vehicle with that fraction of its propellant gone; f = 0 is vehicle A exactly."""
    from flexvehicle.stability import StabilityCase, analysis_options, sweep
    from flexvehicle.stability.quasi_static import quasi_static_divergence

    result = sweep(StabilityCase(methods=("quasi_static",)), {"burned_fraction": [0.0, 1.0]}, workers=1,
                   progress=False)
    q0, q1 = result.column("q_div_quasi_static").tolist()
    plain = sweep(StabilityCase(methods=("quasi_static",)), {"mach": [3.3]}, workers=1, progress=False)
    assert q0 == plain.column("q_div_quasi_static")[0]
    options = analysis_options(ModelOptions(n_bending_modes=3, n_torsion_modes=1), 0.0)
    burned = build_model(vehicle_a_propellant().at_burned_fraction(1.0), None, options)
    assert q1 == quasi_static_divergence(burned, 3.3, 0.0, coupled=True).dynamic_pressure_pa
    assert q1 > 1.01 * q0  # the burned-out vehicle: CG forward, frequencies up
    out = tmp_path / "stab"
    assert main(["stability", "--burned-fraction", "1", "--methods", "quasi-static", "--mach-points", "3",
                 "--no-flight-path", "--workers", "1", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["burned_fraction"] == 1.0 and summary["q_div"]["quasi_static"] == pytest.approx(q1, rel=1e-12)
    assert main(["stability", "--burned-fraction", "1.5", "--out", str(tmp_path / "never")]) == 2
    assert "--burned-fraction 1.5: must be within 0..1" in capsys.readouterr().err
    with pytest.raises(InputError, match="burned_fraction = 2 must be within"):
        StabilityCase(burned_fraction=2).validated()
