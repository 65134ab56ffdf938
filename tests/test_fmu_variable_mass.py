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
with a message.
"""

from __future__ import annotations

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


def monolithic(input_hold_s):
    from flexvehicle.dynamics import ModelOptions
    from flexvehicle.simulate import scenario_a, simulate

    return simulate(scenario_a(), ModelOptions(), variable_mass=True, step_s=2.5e-4, output_interval_s=0.01,
                    input_hold_s=input_hold_s)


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
    import math
    from fmu_support import FmuDriver
    results = {}
    for variable_mass in (False, True):
        driver = FmuDriver(ARGS["fmu"])
        for name, value in {"variable_mass": variable_mass, "n_bending_modes": 2, "internal_step": 1e-3}.items():
            assert driver.set(name, value) == 0, driver.messages
        fmu = driver.fmu
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        driver.set("thrust", 9.0e4)
        driver.set("motor_on", True)
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.01)
        results[str(variable_mass)] = [driver.get(n) for n in ("bending_moment_y", "axial_force", "mass")]
    emit({name: [None if math.isnan(v) else v for v in values] for name, values in results.items()})
"""


@pytest.mark.parametrize("kind", ["python", "standalone"])
def test_load_outputs_read_nan_with_variable_mass(kind, fmu_provider, standalone_provider):
    """With variable_mass the load outputs read NaN in both FMUs (the data carry no mass
    distribution per burned fraction); at constant mass they are the loads."""
    path = fmu_provider.path("FlexibleVehicle") if kind == "python" else standalone_provider.path("FlexibleVehicle")
    result = run_snippet(textwrap.dedent(LOADS), {"fmu": str(path)}, timeout=600)
    bending, axial, mass = result["False"]
    assert bending is not None and axial is not None and axial < 0.0 and mass == pytest.approx(1099.0)
    assert result["True"][:2] == [None, None] and result["True"][2] < 1099.0
