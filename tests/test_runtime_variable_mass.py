"""The C runtime's propellant burn (native/runtime/vehicle_mass.c) against flexvehicle.propellant.

The C code builds the quasi-steady model of every burned fraction from the ``vm_*`` records of
the data file (flexvehicle.runtime_data.variable_mass_records) and interpolates them as
VariableMassModel does; these tests tie the two: the right-hand side on random states at random
burned fractions and mass-flow rates (1e-12 on the scale of each group of the derivative), the
outputs (mass, CG, inertia, jet damping included), the input-hold RK4 steps, the delivered
impulse of a thrust table, the data checks, and scenario A with variable mass on both runtimes
(the divergence time to the step, every recorded column within 1e-9 of its range).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from flexvehicle import dynamics, propellant, runtime_data, vehicle
from flexvehicle.errors import InputError

runtime = pytest.importorskip("flexvehicle.runtime.vehicle")
try:
    runtime._functions()
except Exception as error:  # no C compiler: the whole module is skipped with the reason
    pytest.skip(f"C runtime unavailable: {error}", allow_module_level=True)

from flexvehicle.runtime.vehicle import (CEnvironment, CVariableMassModel, c_variable_model_for,  # noqa: E402
                                         variable_mass_data)

TOTAL_IMPULSE_NS = 3.6e5


def groups(layout):
    return {"position": slice(0, 3), "acceleration": slice(3, 6), "quaternion": slice(6, 10),
            "rates": slice(10, 13), "zeta_dot": layout.zeta, "zeta_ddot": layout.zeta_dot,
            "eta_dot": layout.eta, "eta_ddot": layout.eta_dot, "gamma_dot": layout.gamma,
            "gamma_ddot": layout.gamma_dot}


def random_case(rng, layout):
    """A state and inputs spread over and beyond scenario A's flight (fins sometimes deflected)."""
    state = np.zeros(layout.size)
    state[0:3] = rng.normal(0.0, 500.0, 3) + (0.0, 0.0, -3000.0)
    attitude = rng.normal(size=4)
    state[6:10] = attitude / np.linalg.norm(attitude)
    a, b, c, d = state[6:10]
    dcm = np.array([[a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (a * c + b * d)],
                    [2 * (a * d + b * c), a * a - b * b + c * c - d * d, 2 * (c * d - a * b)],
                    [2 * (b * d - a * c), 2 * (a * b + c * d), a * a - b * b - c * c + d * d]])
    wind = rng.normal(0.0, 10.0, 3)
    state[3:6] = dcm @ (rng.uniform(600.0, 1300.0) * np.array([1.0, *rng.normal(0.0, 0.06, 2)])) + wind
    state[10:13] = rng.normal(0.0, 0.5, 3)
    n, nt = layout.n_bending, layout.n_torsion
    scale = 1e-3 / (1.0 + np.arange(n))
    for block, size in ((layout.zeta, 1.0), (layout.zeta_dot, 20.0), (layout.eta, 1.0), (layout.eta_dot, 20.0)):
        state[block] = rng.normal(0.0, size, n) * scale
    state[layout.gamma] = rng.normal(0.0, 1e-3, nt)
    state[layout.gamma_dot] = rng.normal(0.0, 0.3, nt)
    fin = rng.normal(0.0, 0.05, 3) if rng.random() < 0.5 else np.zeros(3)
    inputs = dynamics.FlightInputs(float(rng.uniform(0.0, 1.2e5)), bool(rng.integers(2)),
                                   float(rng.uniform(0.05, 1.3)), float(rng.uniform(280.0, 345.0)),
                                   *wind.tolist(), *fin.tolist())
    return state, inputs


_MODELS = {}


def models(**options):
    """(Python VariableMassModel, its C counterpart) of vehicle A with its propellant, cached."""
    key = tuple(sorted(options.items()))
    if key not in _MODELS:
        if not options:  # the same arguments as scenario A's burn model: that one (five modal analyses)
            python = scenario_a_variable_model()
            assert python.total_impulse_ns == TOTAL_IMPULSE_NS  # built with aero=None (the default) as well
            assert python.options == dynamics.ModelOptions()
        else:
            python = propellant.VariableMassModel(vehicle.vehicle_a_propellant(), None,
                                                  dynamics.ModelOptions(**options), total_impulse_ns=TOTAL_IMPULSE_NS)
        _MODELS[key] = python, c_variable_model_for(python)
    return _MODELS[key]


def scenario_a_variable_model():
    """``variable_mass_model(scenario_a(), ModelOptions())``, built once for the scenario A runs
    (and the process's other files: tests/shared_results.scenario_a_variable_model)."""
    from shared_results import scenario_a_variable_model as shared

    return shared()


def random_fraction(rng, fractions):
    """A burned fraction: inside an interval, on a grid fraction, or outside [0, 1] or NaN (clipped as
    Python clips it: NaN is 0)."""
    pick = rng.random()
    if pick < 0.2:
        return float(rng.choice(fractions))
    if pick < 0.25:
        return float(rng.choice([-0.1, 1.2, math.nan]))
    return float(rng.uniform(0.0, 1.0))


def random_rate(rng):
    """df/dt [1/s]: from the thrust (None), zero, or a given mass flow (vehicle A burns at 0.25/s)."""
    pick = rng.random()
    return None if pick < 0.4 else 0.0 if pick < 0.5 else float(rng.uniform(0.0, 0.6))


@pytest.mark.parametrize("options, cases", [({}, 400), ({"n_bending_modes": 6, "n_torsion_modes": 3}, 200),
                                            ({"elastic": False}, 200),
                                            ({"n_bending_modes": 2, "n_torsion_modes": 1, "bending_damping_ratio": 0.05,
                                              "imu_station_m": 3.0, "geometric_stiffness": False}, 150)])
def test_rhs_equals_python_at_random_fractions_and_mass_flows(options, cases):
    python, c = models(**options)
    rng = np.random.default_rng(19 + len(options))
    worst = 0.0
    for _ in range(cases):
        state, inputs = random_case(rng, python.layout)
        fraction, rate = random_fraction(rng, python.fractions), random_rate(rng)
        expected = python.rhs(0.0, state, inputs, fraction, rate)
        got = c.rhs(0.0, state, inputs, fraction, rate)
        for name, block in groups(python.layout).items():
            if block.stop > block.start:
                scale = np.max(np.abs(expected[block])) + 1e-300
                error = np.max(np.abs(got[block] - expected[block])) / scale
                worst = max(worst, error)
                assert error < 1e-12, (name, fraction, rate, error)
    assert worst < 1e-12


def test_the_burn_terms_matter_on_both_sides():
    """The comparison above sees the burn: the mass flow changes q_dot by more than round-off, in
    C as in Python, and the C derivative at a mid-interval fraction is neither neighbour's."""
    python, c = models()
    rng = np.random.default_rng(5)
    state, inputs = random_case(rng, python.layout)
    state[11] = 0.4
    burning, coasting = c.rhs(0.0, state, inputs, 0.3, 0.25), c.rhs(0.0, state, inputs, 0.3, 0.0)
    jet = (burning[11] - coasting[11]) * python.mass_properties(0.3)["inertia_pitch_kg_m2"]
    expected = python.rhs(0.0, state, inputs, 0.3, 0.25)[11] - python.rhs(0.0, state, inputs, 0.3, 0.0)[11]
    assert abs(burning[11] - coasting[11]) > 1e-6 * abs(burning[11])
    assert burning[11] - coasting[11] == pytest.approx(expected, rel=1e-9)
    props = python.mass_properties(0.3)
    l_n = python.nozzle_station_m - props["cg_station_m"]
    assert jet == pytest.approx((-python.propellant_mass_kg * 0.25 * l_n ** 2
                                 - props["d_inertia_pitch_kg_m2_df"] * 0.25) * 0.4, rel=1e-6)
    at_grid = [c.rhs(0.0, state, inputs, f, 0.0) for f in (0.25, 0.5)]
    middle = c.rhs(0.0, state, inputs, 0.3, 0.0)
    assert all(np.max(np.abs(middle - g)) > 0.0 for g in at_grid)


@pytest.mark.parametrize("options", [{}, {"elastic": False}])
def test_outputs_equal_python(options):
    python, c = models(**options)
    rng = np.random.default_rng(7)
    for _ in range(60):
        state, inputs = random_case(rng, python.layout)
        fraction = random_fraction(rng, python.fractions)
        expected = python.outputs(state, inputs, fraction)
        got = c.outputs(state, inputs, fraction)
        assert list(got) == list(expected)
        for name, value in expected.items():
            assert got[name] == pytest.approx(value, rel=1e-11, abs=1e-11 * (1.0 + abs(value))), name
    assert set(runtime.VARIABLE_MASS_OUTPUTS) <= set(got)


def test_input_hold_steps_equal_python():
    """c.step(n_steps) is the Python input-hold loop (VariableMassModel.step per substep), across
    burn-out too (the fraction reaching 1 inside a step)."""
    python, c = models()
    rng = np.random.default_rng(11)
    for start_fraction, rate in ((0.0, 0.25), (0.37, 0.25), (0.99, 0.25), (1.0, 0.0), (0.6, 0.0)):
        state, inputs = random_case(rng, python.layout)
        state[10:13] *= 0.1
        state[13:] *= 0.1
        expected, h, t0 = state.copy(), 5e-4, 1.25
        for k in range(40):
            expected = python.step(t0 + k * h, expected, h, inputs, start_fraction + rate * (k * h), rate)
        got = c.step(t0, state, h, inputs, start_fraction, rate, n_steps=40)
        for name, block in groups(python.layout).items():
            if block.stop > block.start:
                scale = np.max(np.abs(expected[block] - state[block])) + 1e-300
                assert np.max(np.abs(got[block] - expected[block])) / scale < 1e-9, (name, start_fraction)


def test_imu_rates_at_a_fraction():
    python, c = models()
    rng = np.random.default_rng(3)
    state, _ = random_case(rng, python.layout)
    for fraction in (0.0, 0.3, 0.75, 1.0):
        assert c.imu_rates(state, fraction) == pytest.approx(python.model_at(fraction).imu_rates(state), rel=1e-13)


def test_delivered_impulse_of_a_thrust_table_and_of_the_constant_motor(tmp_path):
    from flexvehicle.simulate import Environment
    from flexvehicle.thrust import ThrustCurve, vehicle_a_motor

    table = tmp_path / "motor.csv"
    table.write_text("time_s,thrust_N\n0,0\n0.1,80000\n1.5,95000\n3.2,60000\n3.5,0\n", encoding="utf-8")
    curves = [vehicle_a_motor(thrust_scale=1.1, ignition_time_s=0.2),
              ThrustCurve.from_file(table, thrust_scale=0.9, ignition_time_s=0.05)]
    for curve in curves:
        environment = CEnvironment(Environment(thrust_curve=curve))
        for t in [-1.0, 0.0, 0.05, 0.1, 0.17, 0.2, 1.0, 1.55, 3.0, 3.25, 3.55, 4.2, 10.0]:
            assert runtime.impulse_ns(environment, t) == pytest.approx(propellant.impulse_ns(curve, t), rel=1e-15,
                                                                       abs=1e-9)
        assert runtime.impulse_ns(environment, 50.0) == pytest.approx(curve.total_impulse_ns, rel=1e-12)


def test_the_data_carry_the_fractions_and_are_checked():
    data = variable_mass_data(vehicle.vehicle_a_propellant(), None)
    records = runtime_data.decode_records(data)
    np.testing.assert_array_equal(records["vm_fractions"], np.linspace(0.0, 1.0, propellant.DEFAULT_FRACTIONS))
    assert records["vm_propellant"][0] == vehicle.vehicle_a_propellant().propellant.mass_kg
    masses = records["vm_mass"].reshape(-1, 4)[:, 0]
    assert masses[0] - masses[-1] == pytest.approx(records["vm_propellant"][0], rel=1e-9)
    assert records["vm_bending_omega"].shape == (propellant.DEFAULT_FRACTIONS * 6,)
    # a wrong-size vm record (valid checksum) is the C parser's clean error
    entries = [(name, runtime_data.TYPE_BYTES if isinstance(values, bytes) else
                runtime_data.TYPE_INT32 if values.dtype.kind == "i" else runtime_data.TYPE_FLOAT64,
                values[:-1] if name == "vm_bending_mass" else values) for name, values in records.items()]
    with pytest.raises(InputError, match="record vm_bending_mass has the wrong type or size"):
        CVariableMassModel(data=runtime_data.encode_records(entries), total_impulse_ns=TOTAL_IMPULSE_NS)
    with pytest.raises(InputError, match="total impulse"):
        CVariableMassModel(data=data, total_impulse_ns=0.0)
    # constant-mass data: no burn to fly
    with pytest.raises(InputError, match="no propellant burn"):
        CVariableMassModel(data=runtime.vehicle_data(), total_impulse_ns=TOTAL_IMPULSE_NS)
    with pytest.raises(InputError, match="no propellant block"):
        runtime_data.variable_mass_records(vehicle.vehicle_a())


@pytest.mark.parametrize("input_hold_s", [None, 2e-3])
def test_scenario_a_variable_mass_python_and_c(input_hold_s):
    """Scenario A, elastic, propellant burning: the same divergence (time and reason) on both
    runtimes and every recorded column within 1e-9 of its range (1 ms steps to keep it short)."""
    from flexvehicle.simulate import scenario_a, simulate

    options = dynamics.ModelOptions()
    model = scenario_a_variable_model()
    settings = dict(step_s=1e-3, output_interval_s=0.01, variable_mass=True, variable_model=model,
                    input_hold_s=input_hold_s)
    python = simulate(scenario_a(), options, **settings)
    c = simulate(scenario_a(), options, runtime="c", **settings)
    assert python.diverged and c.diverged and c.reason == python.reason
    assert c.t_end_s == python.t_end_s and 4.0 < c.t_end_s < 4.4
    assert c.table.dtype.names == python.table.dtype.names and len(c.table) == len(python.table)
    for name in python.table.dtype.names:
        scale = np.max(np.abs(python.table[name])) + 1e-300
        assert np.max(np.abs(c.table[name] - python.table[name])) <= 1e-9 * scale, name
    assert c.settings["runtime"] == "c" and c.settings["variable_mass"] == python.settings["variable_mass"]
    assert python.table["burned_fraction"][-1] == pytest.approx(1.0) and c.table["mass"][-1] < c.table["mass"][0]


def test_cli_runtime_c_flies_the_burn(tmp_path):
    """``simulate --variable-mass --runtime c`` writes the Python run's CSV. The ``--runtime c``
    run is the command of the loads-and-propellant manual page's quick check, as written there."""
    from flexvehicle.cli import main

    for runtime_name in ("python", "c"):
        assert main(["simulate", "--rigid", "--stop", "0.2", "--step", "1e-3", "--output-interval", "0.05",
                     "--variable-mass", "--runtime", runtime_name,
                     "--out", str(tmp_path / runtime_name)]) == 0
    tables = []
    for name in ("python", "c"):
        path = tmp_path / name / "rigid.csv"
        header = path.read_text(encoding="utf-8").splitlines()[0].split(",")
        tables.append(dict(zip([column.split(" [")[0] for column in header],
                               np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2).T)))
    assert list(tables[0]) == list(tables[1]) and "burned_fraction" in tables[0]
    for name in tables[0]:
        np.testing.assert_allclose(tables[1][name], tables[0][name], rtol=1e-9, atol=1e-9, err_msg=name)
    assert tables[1]["burned_fraction"][-1] == pytest.approx(0.05)
    assert not math.isnan(tables[1]["jet_damping"][-1]) and tables[1]["jet_damping"][-1] < 0.0


def test_closed_loop_variable_mass_python_and_c():
    """The closed loop (autopilot on the gyro of the quasi-steady model at the held fraction) on
    both runtimes: every column within 1e-10 of its range."""
    from flexvehicle.autopilot import AutopilotParameters
    from flexvehicle.simulate import scenario_a, simulate

    options = dynamics.ModelOptions()
    settings = dict(step_s=2.5e-4, output_interval_s=0.01, stop_s=0.3, variable_mass=True,
                    variable_model=scenario_a_variable_model(), autopilot=AutopilotParameters())
    python = simulate(scenario_a(), options, **settings)
    c = simulate(scenario_a(), options, runtime="c", **settings)
    assert c.table.dtype.names == python.table.dtype.names
    for name in python.table.dtype.names:
        scale = np.max(np.abs(python.table[name])) + 1e-300
        assert np.max(np.abs(c.table[name] - python.table[name])) <= 1e-10 * scale, name
    assert np.max(np.abs(c.table["fin_pitch"])) > 0.0 and c.table["burned_fraction"][-1] == pytest.approx(0.075)


def test_c_burning_loads_equal_the_python_recorder_at_random_fractions():
    """fv_vehicle_vm_loads (a C LoadModel per quasi-steady model, each on its fraction's mass
    distribution vm_element_mass / vm_element_roll_inertia, the two around the fraction blended)
    against LoadRecorder with fractions on random states, inputs, stations and burned fractions
    (grid fractions, outside [0, 1] and NaN included: the same clipping): every component to 1e-12
    of its largest value along the body; the misalignment and CG offset options included."""
    from flexvehicle import loads

    for options, cases in (({}, 60), ({"n_bending_modes": 6, "n_torsion_modes": 3, "thrust_misalignment_pitch_rad": 0.01,
                                       "cg_offset_z_m": 0.004}, 30)):
        python, c = models(**options)
        rng = np.random.default_rng(11)
        nodes = python.models[0].modal.nodes_m
        stations = np.unique(np.concatenate([[0.0, 10.0], rng.choice(nodes, 5), rng.uniform(0.0, 10.0, 6)]))
        recorder = loads.LoadRecorder(python.models, stations, 3, fractions=python.fractions)
        c_recorder = loads.LoadRecorder(python.models, stations, 3, fractions=python.fractions, c_model=c)
        for _ in range(cases):
            state, inputs = random_case(rng, python.layout)
            fraction = random_fraction(rng, python.fractions)
            expected = recorder.loads(state, inputs, fraction)
            result = c_recorder.loads(state, inputs, fraction)
            for name, x, y in zip(loads.LOAD_NAMES, expected, result):
                assert np.max(np.abs(x - y)) <= 1e-12 * (np.max(np.abs(x)) + 1e-300), (options, name, fraction)
        # the mass distribution is the fraction's: the loaded and the burnt-out model differ
        state, inputs = random_case(rng, python.layout)
        full, empty = (c_recorder.loads(state, inputs, f).shear_z for f in (0.0, 1.0))
        assert np.max(np.abs(full - empty)) > 1e-3 * np.max(np.abs(full))


def test_c_burning_loads_need_the_per_fraction_mass_distribution():
    """A data file without vm_element_mass (an older export) flies the burn but refuses its C
    loads in one line; a recorder with other fractions than the C model's is refused."""
    from flexvehicle import loads

    data = variable_mass_data(vehicle.vehicle_a_propellant(), None)
    records = runtime_data.decode_records(data)
    entries = [(name, runtime_data.TYPE_BYTES if isinstance(values, bytes) else
                runtime_data.TYPE_INT32 if values.dtype.kind == "i" else runtime_data.TYPE_FLOAT64, values)
               for name, values in records.items() if name not in ("vm_element_mass", "vm_element_roll_inertia")]
    old = CVariableMassModel(data=runtime_data.encode_records(entries), total_impulse_ns=TOTAL_IMPULSE_NS)
    with pytest.raises(InputError, match="C internal loads of the burn: the vehicle data carries no internal-load"):
        old.variable_load_model([5.0])
    python, c = models()
    with pytest.raises(InputError, match="burned fractions"):
        loads.LoadRecorder(python.models[:3], [5.0], fractions=[0.0, 0.5, 1.0], c_model=c)
    with pytest.raises(InputError, match="burned fractions"):  # a constant-mass C model has none
        loads.LoadRecorder(python.models, [5.0], fractions=python.fractions, c_model=runtime.CVehicleModel())


def test_burn_with_loads_and_misalignment_python_and_c():
    """Variable mass with load stations and a thrust misalignment and CG offset on both runtimes:
    the C run's loads are C's (fv_vehicle_vm_loads, LoadRecorder with c_model and fractions) at
    the C states, so every column (the load columns included) and the envelope agree within 1e-9
    of their range; the misalignment changes the run (it is flown, not ignored)."""
    from flexvehicle.simulate import scenario_a, simulate

    scenario = replace(scenario_a(), thrust_misalignment_pitch_rad=0.01, cg_offset_z_m=0.005,
                       load_stations_m=(2.5, 5.0))
    options = dynamics.ModelOptions(n_elements=40)
    settings = dict(step_s=1e-3, output_interval_s=0.01, stop_s=0.5, variable_mass=True)
    python = simulate(scenario, options, **settings)
    c = simulate(scenario, options, runtime="c", **settings)
    assert c.table.dtype.names == python.table.dtype.names and "bending_y_at_5m" in c.table.dtype.names
    for name in python.table.dtype.names:
        scale = np.max(np.abs(python.table[name])) + 1e-300
        assert np.max(np.abs(c.table[name] - python.table[name])) <= 1e-9 * scale, name
    expected, table = python.loads_envelope["table"], c.loads_envelope["table"]
    for name in expected.dtype.names:
        if not name.startswith("time_"):
            assert np.max(np.abs(table[name] - expected[name])) <= 1e-9 * (np.max(np.abs(expected[name])) + 1e-300)
    for name, of in (("time_max_shear", "max_shear"), ("time_max_bending", "max_bending")):
        loaded = expected[of] > 1e-6 * np.max(expected[of])  # not the free ends' round-off
        np.testing.assert_array_equal(table[name][loaded], expected[name][loaded], err_msg=name)
    aligned = simulate(replace(scenario, thrust_misalignment_pitch_rad=0.0, cg_offset_z_m=0.0), options,
                       runtime="c", **settings)
    assert abs(aligned.table["q"][-1] - c.table["q"][-1]) > 1e-3 * np.max(np.abs(c.table["q"]))
