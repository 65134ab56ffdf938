"""The FlexibleVehicle FMU's propellant burn (parameters variable_mass, total_impulse; outputs mass,
burned_fraction), pythonfmu and standalone, against the monolithic ``simulate --variable-mass``.

Measured here: scenario A elastic with ``variable_mass = true`` through ``flexcosim`` (1 ms
communication steps) equals the monolithic input-hold run with the same hold (1 ms, RK4 steps of
2.5e-4 s) to 1e-12 of each column's range (the co-simulation integrates the delivered impulse
with the state, the monolithic run grows the fraction linearly: the same numbers up to round-off),
and the monolithic default run (inputs at every RK4 stage) to the co-simulation's input-hold
tolerance, 6.4e-6 of the range up to 4.16 s; both diverge at 4.162 s (the default run at
4.1615 s: within one communication step). The Python FMU equals the standalone one to 1e-12
(4e-13 measured). The variable-mass FMU state rolls back bit for bit, and bad values are refused
with a message. With variable_mass the load outputs of both FMUs are LoadRecorder's with
fractions on the FMU's own state, inputs and burned fraction (1e-12; measured 1e-17 Python,
3e-16 standalone, 1.3e-15 between the two) and vanish at the free ends.
"""

from __future__ import annotations

import functools
import textwrap

import numpy as np
import pytest

from fmu_support import run_snippet

RUN = """
    from flexcosim.ssp import read_system
    from flexcosim.runner import run_system
    with read_system(ARGS["ssp"]) as system:
        run = run_system(system, "elastic", stop_s=ARGS["stop"], step_s=1e-3, output_interval_s=0.01,
                         overrides=ARGS["overrides"])
    emit({"reason": run.reason, "end": float(run.table["time"][-1]),
          "columns": {c: run.table[c].tolist() for c in run.table.dtype.names}})
"""
BURN = {"FlexibleVehicle.variable_mass": True}


def cosim(ssp, overrides, stop_s=4.5):
    return run_snippet(textwrap.dedent(RUN), {"ssp": str(ssp), "overrides": overrides, "stop": stop_s}, timeout=900)


def monolithic_model():
    """The VariableMassModel ``simulate(scenario_a(), ModelOptions(), variable_mass=True)`` builds
    (its default burn fractions), built once for both monolithic runs (and the process's other
    files: tests/shared_results.scenario_a_variable_model)."""
    from shared_results import scenario_a_variable_model

    return scenario_a_variable_model()


def monolithic(input_hold_s):
    from flexvehicle.dynamics import ModelOptions
    from flexvehicle.simulate import scenario_a, simulate

    return simulate(scenario_a(), ModelOptions(), variable_mass=True, step_s=2.5e-4, output_interval_s=0.01,
                    input_hold_s=input_hold_s, variable_model=monolithic_model())


def relative_errors(reference, columns, names, rows=None):
    rows = slice(None) if rows is None else rows
    result = {}
    for name in names:
        x, y = np.asarray(reference[name])[rows], np.asarray(columns[name], float)[rows]
        result[name] = float(np.max(np.abs(x - y)) / (np.max(np.abs(x)) + 1e-300))
    return result


COMPARED = ("alpha", "beta", "q", "r", "p", "mach", "altitude", "zeta_1", "eta_1", "gamma_1", "nose_deflection_z",
            "aero_moment_y", "imu_az", "mass", "burned_fraction")


@pytest.fixture(scope="module")
def standalone_burn(standalone_provider):
    return cosim(standalone_provider.ssp_path(), BURN)


def test_standalone_cosim_reproduces_the_monolithic_burn(standalone_burn):
    run = standalone_burn
    assert run["reason"].startswith("|alpha| = 10.032 deg") and run["end"] == pytest.approx(4.162, abs=1e-9)
    mass = np.asarray(run["columns"]["mass"])
    assert mass[0] == pytest.approx(1099.0, rel=1e-9) and mass[-1] == pytest.approx(1099.0 - 143.0, rel=1e-9)
    assert run["columns"]["burned_fraction"][-1] == 1.0
    held = monolithic(1e-3)  # the co-simulation's exact counterpart: inputs held over 1 ms
    assert held.t_end_s == run["end"] and held.reason == run["reason"]
    errors = relative_errors(held.table, run["columns"], COMPARED)
    assert max(errors.values()) < 1e-12, errors  # round-off (2.5e-13 measured)
    staged = monolithic(None)  # the default mode: inputs at every RK4 stage
    assert abs(staged.t_end_s - run["end"]) <= 1e-3 + 1e-9
    errors = relative_errors(staged.table, run["columns"], COMPARED, slice(0, len(staged.table) - 1))
    assert max(errors.values()) < 2e-5, errors  # the input hold's error (6.4e-6 measured)
    assert max(errors.values()) > 1e-7  # and it is one: the staged run is another integration


def test_python_fmu_equals_the_standalone_fmu(fmu_provider, standalone_burn):
    python = cosim(fmu_provider.ssp_path(), BURN)
    assert python["reason"] == standalone_burn["reason"] and python["end"] == standalone_burn["end"]
    assert python["columns"].keys() == standalone_burn["columns"].keys()
    worst = relative_errors(python["columns"], standalone_burn["columns"], list(python["columns"]))
    assert max(worst.values()) < 1e-12, sorted(worst.items(), key=lambda item: -item[1])[:3]


def test_constant_mass_default_reports_the_constant_mass(standalone_provider):
    run = cosim(standalone_provider.ssp_path(), {}, stop_s=0.05)
    assert set(run["columns"]["mass"]) == {1099.0} or np.allclose(run["columns"]["mass"], 1099.0, rtol=1e-12)
    assert set(run["columns"]["burned_fraction"]) == {0.0}


ROLLBACK = """
    import math
    from fmu_support import FmuDriver
    driver = FmuDriver(ARGS["fmu"])
    for name, value in ARGS["parameters"].items():
        assert driver.set(name, value) == 0, driver.messages
    fmu = driver.fmu
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    names = ["q", "alpha", "mass", "burned_fraction", "zeta_1", "imu_q"]
    t, h = 0.0, 0.02

    def step(t):
        driver.set("thrust", 9.0e4)
        driver.set("motor_on", True)
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        return t + h

    for _ in range(10):
        t = step(t)
    saved = fmu.getFMUstate()
    serialized = fmu.serializeFMUstate(saved)
    first = []
    for _ in range(5):
        t = step(t)
        first.append([driver.get(n) for n in names])
    fmu.setFMUstate(saved)
    t = 10 * h
    again = []
    for _ in range(5):
        t = step(t)
        again.append([driver.get(n) for n in names])
    restored = fmu.deSerializeFMUstate(serialized)
    fmu.setFMUstate(restored)
    t = 10 * h
    third = []
    for _ in range(5):
        t = step(t)
        third.append([driver.get(n) for n in names])
    emit({"first": first, "again": again, "third": third})
"""


@pytest.mark.parametrize("kind", ["python", "standalone"])
def test_variable_mass_state_rolls_back_bit_for_bit(kind, fmu_provider, standalone_provider):
    path = fmu_provider.path("FlexibleVehicle") if kind == "python" else standalone_provider.path("FlexibleVehicle")
    result = run_snippet(textwrap.dedent(ROLLBACK), {"fmu": str(path), "parameters": {
        "variable_mass": True, "internal_step": 1e-3, "n_bending_modes": 2}}, timeout=600)
    assert result["first"] == result["again"] == result["third"]
    burned = [row[3] for row in result["first"]]
    assert burned == pytest.approx([(11 + k) * 0.02 * 9.0e4 / 3.6e5 for k in range(5)], rel=1e-12)
    assert result["first"][-1][2] == pytest.approx(1099.0 - 143.0 * burned[-1], rel=1e-9)  # a uniform burn


BAD = """
    from fmu_support import FmuDriver
    results = {}
    for label, parameters in ARGS["cases"].items():
        driver = FmuDriver(ARGS["fmu"])
        for name, value in parameters.items():
            driver.set(name, value)
        driver.fmu.setupExperiment(startTime=0.0)
        driver.fmu.enterInitializationMode()
        status, _ = driver.call("exitInitializationMode")
        results[label] = [status, [m for _, _, m in driver.messages]]
        driver.call("terminate")
        driver.call("freeInstance")
    emit(results)
"""


@pytest.mark.parametrize("kind", ["python", "standalone"])
def test_bad_total_impulse_is_refused_with_a_message(kind, fmu_provider, standalone_provider):
    path = fmu_provider.path("FlexibleVehicle") if kind == "python" else standalone_provider.path("FlexibleVehicle")
    cases = {"zero": {"total_impulse": 0.0, "variable_mass": True}, "negative": {"total_impulse": -5.0},
             "nan": {"total_impulse": float("nan"), "variable_mass": True}}
    result = run_snippet(textwrap.dedent(BAD), {"fmu": str(path), "cases": cases}, timeout=600)
    texts = {"zero": "total_impulse = 0.0 N.s must be > 0", "negative": "total_impulse = -5.0 N.s must be > 0",
             "nan": "total_impulse = nan N.s must be > 0"}
    for label, (status, messages) in result.items():
        assert status != 0 or kind == "python", (label, messages)  # pythonfmu 0.7 logs it (fmi_guard)
        assert any(texts[label] in message for message in messages), (label, messages)


def test_variable_mass_needs_a_propellant_block(tmp_path):
    """The Python FMU's build_vehicle_model with a vehicle file without one, and the C adapter
    with data that carry no vm_* records: the same one-line refusal."""
    import json
    import sys

    from flexvehicle.errors import InputError
    from flexvehicle.vehicle import VEHICLE_A_PATH

    sys.path.insert(0, str(__import__("fmu_support").ROOT / "fmu"))
    import flexiblevehicle_fmu as slave

    data = json.loads(VEHICLE_A_PATH.read_text(encoding="utf-8"))
    data.pop("propellant", None)
    plain = tmp_path / "plain.json"
    plain.write_text(json.dumps(data), encoding="utf-8")
    parameters = {name: start for name, start, _, _ in slave.REAL_PARAMETERS}
    parameters.update({name: start for name, start, _ in slave.INTEGER_PARAMETERS})
    parameters.update({name: start for name, start, _ in slave.BOOLEAN_PARAMETERS})
    parameters.update(vehicle_file=str(plain), aero_model_file="", variable_mass=True, total_impulse=3.6e5)
    with pytest.raises(InputError, match=r"variable_mass = True: vehicle_file = '.*plain.json' has no propellant"):
        slave.build_vehicle_model(parameters)

    runtime = pytest.importorskip("flexvehicle.runtime.vehicle")
    try:
        runtime._functions()
    except Exception as error:  # no C compiler
        pytest.skip(f"C runtime unavailable: {error}")
    from flexvehicle.runtime import ModelInstance

    instance = ModelInstance("fv_flexible_vehicle_class", runtime.vehicle_resources())  # constant-mass data
    assert instance.set("variable_mass", True) == 0
    instance.enter_initialization()
    assert instance.exit_initialization() != 0
    assert "variable_mass = True: vehicle_file = '' has no propellant block" in instance.last_message()


FMPY = """
    from fmpy import simulate_fmu
    result = simulate_fmu(ARGS["fmu"], stop_time=0.5, step_size=0.01, output_interval=0.01,
                          start_values={"variable_mass": True, "thrust": 9.0e4, "motor_on": True,
                                        "total_impulse": 4.5e5}, output=["mass", "burned_fraction"])
    emit({"mass": result["mass"].tolist(), "burned_fraction": result["burned_fraction"].tolist()})
"""


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_standalone_fmi2_and_fmi3_burn_with_a_set_total_impulse(version, standalone_provider):
    """fmpy's simulate_fmu on both FMI versions: 90 kN held for 0.5 s of a 4.5e5 N s motor burns
    f = 0.1 of the 143 kg (the mass is linear in f for vehicle A's uniformly burning grain)."""
    path = standalone_provider.path("FlexibleVehicle", version)
    result = run_snippet(textwrap.dedent(FMPY), {"fmu": str(path)}, timeout=300)
    assert result["burned_fraction"][0] == 0.0 and result["burned_fraction"][-1] == pytest.approx(0.1, rel=1e-12)
    assert result["mass"][0] == pytest.approx(1099.0, rel=1e-12)
    assert result["mass"][-1] == pytest.approx(1099.0 - 14.3, rel=1e-9)


LOADS = """
    from fmu_support import FmuDriver
    results = {}
    for station in ARGS["stations"]:
        driver = FmuDriver(ARGS["fmu"])
        for name, value in dict(ARGS["parameters"], load_station=station).items():
            assert driver.set(name, value) == 0, driver.messages
        fmu = driver.fmu
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        for name, value in ARGS["inputs"].items():
            driver.set(name, value)
        readings, t = [], 0.0
        for steps in ARGS["steps"]:
            for _ in range(steps):
                fmu.doStep(currentCommunicationPoint=t, communicationStepSize=0.01)
                t += 0.01
            driver.set("fin_pitch", -0.02)  # after the step: the loads follow the current inputs
            readings.append({name: driver.get(name) for name in ARGS["read"]})
            driver.set("fin_pitch", ARGS["inputs"]["fin_pitch"])
        results[str(station)] = readings
    emit(results)
"""
LOAD_OUTPUTS = {"shear_y": "shear_y", "shear_z": "shear_z", "bending_moment_y": "bending_y",
                "bending_moment_z": "bending_z", "torque": "torque", "axial_force": "force_x"}
FMU_INPUTS = {"thrust": 9.0e4, "motor_on": True, "air_density": 1.05, "speed_of_sound": 336.0, "wind_north": 3.0,
              "wind_east": -2.0, "wind_down": 1.0, "fin_pitch": 0.02, "fin_yaw": -0.01, "fin_roll": 0.005}
#: 9e4 N of a 4.5e4 N s motor: burn-out at 0.5 s; read at f = 0.46 (between two quasi-steady
#: models), 0.5 (a grid fraction) and after burn-out (f clipped to 1)
LOAD_PARAMETERS = {"variable_mass": True, "n_bending_modes": 2, "internal_step": 1e-3, "total_impulse": 4.5e4}
LOAD_STEPS = [23, 2, 30]
LOAD_STATIONS = [0.0, 4.2, 10.0]


@functools.lru_cache(maxsize=1)
def python_fmu_model():
    """The Python FMU's own VariableMassModel of LOAD_PARAMETERS (fmu/flexiblevehicle_fmu.build_vehicle_model)."""
    import sys

    sys.path.insert(0, str(__import__("fmu_support").ROOT / "fmu"))
    try:
        import flexiblevehicle_fmu as slave
    finally:
        sys.path.pop(0)
    parameters = {name: start for name, start, _, _ in slave.REAL_PARAMETERS}
    parameters.update({name: start for name, start, _ in slave.INTEGER_PARAMETERS})
    parameters.update({name: start for name, start, _ in slave.BOOLEAN_PARAMETERS})
    parameters.update({name: "" for name in ("vehicle_file", "aero_model_file")}, **LOAD_PARAMETERS)
    parameters[slave.LOAD_STATION_PARAMETER[0]] = slave.LOAD_STATION_PARAMETER[1]
    model, _ = slave.build_vehicle_model(parameters)
    return model


def load_readings(path):
    model = python_fmu_model()
    names = list(model.layout.names)
    names[2] = "altitude"
    read = names + list(LOAD_OUTPUTS) + ["burned_fraction", "mass"]
    return run_snippet(textwrap.dedent(LOADS), {"fmu": str(path), "parameters": LOAD_PARAMETERS, "inputs": FMU_INPUTS,
                                                "steps": LOAD_STEPS, "read": read, "stations": LOAD_STATIONS},
                       timeout=900)


@pytest.fixture(scope="module")
def burn_loads(fmu_provider, standalone_provider):
    return {"python": load_readings(fmu_provider.path("FlexibleVehicle")),
            "standalone": load_readings(standalone_provider.path("FlexibleVehicle"))}


@functools.lru_cache(maxsize=None)
def station_recorder(station):
    """LoadRecorder with fractions (the quasi-steady models of the Python FMU's model) at one
    station, built once per station (0.2 s each; its ``loads`` is a pure function of its arguments)."""
    from flexvehicle import loads

    model = python_fmu_model()
    return loads.LoadRecorder(model.models, [station], fractions=model.fractions)


def recorded_loads(reading, station):
    """LoadRecorder with fractions (the quasi-steady models of the Python FMU's model) on the
    state, current inputs and burned fraction an FMU reports."""
    from flexvehicle import dynamics

    model = python_fmu_model()
    names = list(model.layout.names)
    names[2] = "altitude"
    state = np.array([reading[name] for name in names], dtype=float)
    state[2] = -state[2]
    inputs = dynamics.FlightInputs(*[float(v) for v in dict(FMU_INPUTS, fin_pitch=-0.02).values()])
    return station_recorder(station).loads(state, inputs, reading["burned_fraction"]), state, inputs


@pytest.mark.parametrize("kind", ["python", "standalone"])
def test_load_outputs_with_variable_mass_are_the_burning_vehicles_loads(kind, burn_loads):
    """With variable_mass the load outputs of both FMUs are LoadRecorder's with fractions (the two
    quasi-steady models' loads around the burned fraction, blended) on the FMU's own state,
    inputs and burned fraction, to 1e-12 of the station's largest load component (measured: 1e-17
    Python, 3e-16 standalone); read between two fractions, on one and past burn-out (clipped to 1)."""
    tolerance = 1e-12
    fractions = []
    for station in LOAD_STATIONS:
        for reading in burn_loads[kind][str(station)]:
            expected, _, _ = recorded_loads(reading, station)
            scale = max(abs(float(getattr(expected, field)[0])) for field in LOAD_OUTPUTS.values())
            for name, field in LOAD_OUTPUTS.items():
                value = float(getattr(expected, field)[0])
                assert abs(reading[name] - value) <= tolerance * max(scale, 1.0), (station, name, reading[name], value)
            fractions.append(reading["burned_fraction"])
    assert fractions[:3] == pytest.approx([0.46, 0.5, 1.0], rel=1e-12)
    mid = burn_loads[kind]["4.2"]
    assert abs(mid[0]["bending_moment_y"]) > 1e3 and mid[0]["axial_force"] < 0.0  # loaded, in compression
    assert mid[0]["mass"] < 1099.0 and mid[2]["mass"] == pytest.approx(1099.0 - 143.0, rel=1e-9)


def test_python_and_standalone_fmus_give_the_same_burning_loads(burn_loads):
    for station in LOAD_STATIONS:
        for python, standalone in zip(burn_loads["python"][str(station)], burn_loads["standalone"][str(station)]):
            scale = max(max(abs(python[name]) for name in LOAD_OUTPUTS), 1.0)
            for name in LOAD_OUTPUTS:
                assert abs(python[name] - standalone[name]) <= 1e-12 * scale, (station, name)  # 1.3e-15 measured


@pytest.mark.parametrize("kind", ["python", "standalone"])
def test_burning_loads_vanish_at_the_free_ends(kind, burn_loads):
    """As tests/test_loads.py at every burned fraction: zero at the nose; at s = L minus the
    thrust's axial part and its lateral part along the nozzle slope (the nozzle is at L), which
    blends the two quasi-steady models' slopes as the loads do; zero moments."""
    import bisect

    model = python_fmu_model()
    fractions = model.fractions
    n = model.layout.n_bending
    for reading in burn_loads[kind]["0.0"]:
        for name in LOAD_OUTPUTS:
            assert reading[name] == 0.0, name
    for reading in burn_loads[kind]["10.0"]:
        _, state, inputs = recorded_loads(reading, 10.0)
        f = min(1.0, max(0.0, reading["burned_fraction"]))
        i = min(bisect.bisect_right(fractions, f) - 1, len(fractions) - 2)
        w = (f - fractions[i]) / (fractions[i + 1] - fractions[i])
        slopes = [m.modal.station_modes(10.0).dphi[:n] for m in (model.models[i], model.models[i + 1])]
        slope_z = (1.0 - w) * float(slopes[0] @ state[model.layout.zeta]) + w * float(slopes[1] @ state[model.layout.zeta])
        slope_y = (1.0 - w) * float(slopes[0] @ state[model.layout.eta]) + w * float(slopes[1] @ state[model.layout.eta])
        thrust = inputs.thrust_n
        at_end = {"axial_force": -thrust, "shear_y": thrust * slope_y, "shear_z": thrust * slope_z,
                  "torque": 0.0, "bending_moment_y": 0.0, "bending_moment_z": 0.0}
        scale = max(abs(burn_loads[kind]["4.2"][0][name]) for name in LOAD_OUTPUTS)
        for name in LOAD_OUTPUTS:
            assert abs(reading[name] - at_end[name]) <= 1e-10 * scale, (name, reading[name], at_end[name])


TWO_RUNS = """
    from flexcosim.ssp import read_system
    from flexcosim.runner import run_system
    results = []
    with read_system(ARGS["ssp"]) as system:
        for name in ("rigid", "elastic"):
            run = run_system(system, name, stop_s=0.1, step_s=1e-3, output_interval_s=0.05, overrides=ARGS["overrides"])
            results.append({"reason": run.reason, "end": float(run.table["time"][-1]),
                            "burned": float(run.table["burned_fraction"][-1])})
    emit(results)
"""


def test_a_second_run_in_one_process_burns_too(fmu_provider):
    """``flexcosim run --param FlexibleVehicle.variable_mass=true`` flies rigid, then elastic, in
    one process. The Python FMU's bundled package stays imported from the first run's extraction
    folder, which is removed after that run; vehicle A's propellant file used to be read from there
    at each instantiation, so the second run failed with "vehicle_a_propellant.json: not found"."""
    completed = run_snippet(textwrap.dedent(TWO_RUNS), {"ssp": str(fmu_provider.ssp_path()), "overrides": BURN},
                            timeout=300)
    assert [run["end"] for run in completed] == [pytest.approx(0.1), pytest.approx(0.1)], completed
    # the motor delivers 90 kN of the 3.6e5 N s impulse: 0.1 s burns 2.5 % of the propellant
    assert [run["burned"] for run in completed] == [pytest.approx(0.025, rel=1e-3)] * 2
