"""FlexibleVehicle.fmu, built and run in subprocesses (see tests/fmu_support.py).

The FMU must reproduce the monolithic simulation in its input-hold mode, validate with fmpy,
roll back through FMU states bit for bit, run in a second FMI host (libcosimpy), and answer every
bad input with its documented status (fmu/flexiblevehicle_fmu.py) without taking the host down.
"""

import math
import textwrap

import numpy as np
import pytest

from fmu_support import FMI_DISCARD, FMI_ERROR, FMI_OK, has_native_layer, run_snippet
from flexvehicle.dynamics import StateLayout
from flexvehicle.simulate import scenario_a, simulate
from shared_results import scenario_model  # the model simulate builds, once per process and options

STATE_OUTPUTS = list(StateLayout(3, 1).names)
STATE_OUTPUTS[2] = "altitude"  # the FMU reports altitude = -down
ENVIRONMENT = ["thrust", "motor_on", "air_density", "speed_of_sound"]


def snippet(code: str, **args):
    return run_snippet(textwrap.dedent(code), args, timeout=300)


@pytest.fixture(scope="module")
def vehicle_fmu(fmu_provider):
    return str(fmu_provider.path("FlexibleVehicle"))


@pytest.fixture(scope="module")
def atmosphere_fmu(fmu_provider):
    return str(fmu_provider.path("ThrustAtmosphere"))


def test_fmu_validates_and_simulates_with_fmpy(vehicle_fmu):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    assert validate_fmu(vehicle_fmu) == []
    md = read_model_description(vehicle_fmu)
    variables = {v.name: v for v in md.modelVariables}
    for name, (causality, unit) in {"thrust": ("input", "N"), "air_density": ("input", "kg/m3"),
                                    "alpha": ("output", "rad"), "zeta_6": ("output", "m"),
                                    "gamma_dot_3": ("output", "rad/s"), "internal_step": ("parameter", "s"),
                                    "dynamic_pressure": ("output", "Pa")}.items():
        assert variables[name].causality == causality and variables[name].unit == unit, name
    assert variables["elastic"].type == "Boolean" and variables["n_bending_modes"].type == "Integer"
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    result = snippet("""
        from fmpy import simulate_fmu
        rows = simulate_fmu(ARGS["fmu"], stop_time=0.05, output_interval=0.01,
                            start_values={"thrust": 90000.0, "motor_on": True, "air_density": 1.1117,
                                          "speed_of_sound": 336.43},
                            output=["alpha", "beta", "mach", "zeta_1", "altitude"])
        emit({"time": rows["time"].tolist(), "alpha": rows["alpha"].tolist(),
              "mach": rows["mach"].tolist(), "zeta_1": rows["zeta_1"].tolist()})
    """, fmu=vehicle_fmu)
    np.testing.assert_allclose(result["time"], [0.0, 0.01, 0.02, 0.03, 0.04, 0.05], atol=1e-12)
    assert result["alpha"][0] == pytest.approx(math.radians(1.0), rel=1e-12)   # scenario A start
    assert result["mach"][0] == pytest.approx(3.0 * 336.4346 / 336.43, rel=1e-4)
    assert result["alpha"][-1] < result["alpha"][0]          # the stable vehicle pitches down
    assert result["zeta_1"][0] == 0.0 and result["zeta_1"][-1] != 0.0


COUPLED_LOOP = """
    veh = FmuDriver(ARGS["vehicle"], "vehicle")
    ta = FmuDriver(ARGS["atmosphere"], "atmosphere", unzip_dir=None)
    veh.initialize(0.0, parameters=ARGS["parameters"])
    ta.initialize(0.0)
    H, n_steps = ARGS["step"], ARGS["n_steps"]
    for n in range(n_steps):
        t = n * H
        ta.set("altitude", veh.get("altitude"))
        for name in ARGS["environment"]:
            veh.set(name, ta.get(name))
        status = veh.do_step(t, (n + 1) * H - t)
        assert status == FMI_OK, veh.messages[-3:]
        ta.do_step(t, (n + 1) * H - t)
    emit(veh.get_many(ARGS["outputs"]))
    veh.close()
    ta.close()
"""


@pytest.mark.parametrize("elastic", [True, False])
def test_fmu_loop_reproduces_the_monolithic_input_hold_run(vehicle_fmu, atmosphere_fmu, elastic):
    step, n_steps = 1e-3, 500
    outputs = STATE_OUTPUTS if elastic else STATE_OUTPUTS[:13]
    result = snippet(COUPLED_LOOP, vehicle=vehicle_fmu, atmosphere=atmosphere_fmu,
                     parameters={"elastic": elastic}, step=step, n_steps=n_steps,
                     environment=ENVIRONMENT, outputs=outputs)
    from flexvehicle.dynamics import ModelOptions

    options = ModelOptions(elastic=elastic)
    reference = simulate(scenario_a(), options, stop_s=step * n_steps, input_hold_s=step,
                         output_interval_s=step * n_steps, model=scenario_model(None, options)).table[-1]
    for name in outputs:
        expected = reference[name]
        assert abs(result[name] - expected) <= 1e-9 * max(abs(expected), 1e-12), name


ROLLBACK = """
    import numpy as np
    inputs = {"thrust": 90000.0, "motor_on": True, "air_density": 1.1, "speed_of_sound": 336.0}
    def run(driver, t0, n):
        rows = []
        for k in range(n):
            driver.do_step(t0 + k * 0.002, 0.002)
            rows.append(driver.get_many(ARGS["outputs"]))
        return rows
    a = FmuDriver(ARGS["fmu"], "original")
    a.initialize(0.0, parameters={"n_bending_modes": 2, "stiffness_scale": 0.9}, inputs=inputs)
    run(a, 0.0, 5)
    status, state = a.call("getFMUstate")
    first = run(a, 0.01, 2)
    restored = a.call("setFMUstate", state)[0]
    again = run(a, 0.01, 2)
    serialized = bytes(a.fmu.serializeFMUstate(state))
    b = FmuDriver(ARGS["fmu"], "fresh", unzip_dir=a.unzip_dir)
    b.initialize(0.0, inputs={"air_density": 0.5})        # other parameters: the state brings them
    copy = b.fmu.deSerializeFMUstate(serialized)
    set_status = b.call("setFMUstate", copy)[0]
    fresh = run(b, 0.01, 2)
    modes = b.get("n_bending_modes")
    bad = [m for m in a.messages + b.messages if m[0] != FMI_OK]
    a.fmu.freeFMUstate(state); b.fmu.freeFMUstate(copy)
    b.close(); a.close()
    emit({"statuses": [status, restored, set_status], "first": first, "again": again,
          "fresh": fresh, "modes": modes, "bad": bad})
"""


def test_rollback_and_serialized_state_reproduce_steps_bit_for_bit(vehicle_fmu):
    outputs = ["alpha", "beta", "q", "r", "zeta_1", "zeta_2", "zeta_3", "eta_dot_2", "gamma_1", "mach",
               "aero_moment_y"]
    result = snippet(ROLLBACK, fmu=vehicle_fmu, outputs=outputs)
    assert result["statuses"] == [FMI_OK, FMI_OK, FMI_OK]
    assert result["first"] == result["again"] == result["fresh"]
    assert result["modes"] == 2 and result["bad"] == []
    assert result["first"][-1]["zeta_3"] == 0.0 and result["first"][-1]["zeta_2"] != 0.0
    assert result["first"][0]["alpha"] != result["first"][1]["alpha"]


BAD_INPUTS = """
    results = {}
    good = {"thrust": 0.0, "motor_on": False, "air_density": 1.2, "speed_of_sound": 340.0}
    driver = FmuDriver(ARGS["fmu"], "bad-inputs")   # one instance takes every case in turn
    driver.initialize(0.0, inputs=good)
    t = 0.0
    for label, name, value in ARGS["cases"]:
        count = len(driver.messages)
        driver.set(name, value)
        step = driver.do_step(t, 0.001)
        messages = [m[2] for m in driver.messages_since(count)]
        driver.set(name, good.get(name, 0.0))
        recovered = driver.do_step(t, 0.001)   # the discarded step again
        t += 0.001
        alpha = driver.get("alpha")
        results[label] = {"step": step, "messages": messages, "recovered": recovered, "alpha": alpha}
    driver.close()
    emit(results)
"""


def test_bad_inputs_are_discarded_with_a_message_and_the_host_survives(vehicle_fmu):
    """Each bad input is discarded with a message naming it, and the same instance then steps on
    (one instance for all the cases: each case starts from where the last one recovered, so the
    instance survives them all in a row; one model build instead of one per case)."""
    cases = [("nan-thrust", "thrust", math.nan), ("inf-density", "air_density", math.inf),
             ("zero-density", "air_density", 0.0), ("negative-sound", "speed_of_sound", -340.0),
             ("nan-wind", "wind_east", math.nan)]
    result = snippet(BAD_INPUTS, fmu=vehicle_fmu, cases=cases)
    for label, name, value in cases:
        case = result[label]
        assert case["step"] == FMI_DISCARD, label
        assert any(name in message for message in case["messages"]), (label, case["messages"])
        assert case["recovered"] == FMI_OK and math.isfinite(case["alpha"]), label


BAD_PARAMETERS = """
    results = {}
    for label, parameters in ARGS["cases"].items():
        driver = FmuDriver(ARGS["fmu"], label)
        exit_status = driver.initialize(0.0, parameters=parameters)
        messages = [m[2] for m in driver.messages]
        step = driver.do_step(0.0, 0.001)
        second = driver.do_step(0.0, 0.001)
        alpha = driver.get("alpha")
        driver.close()
        results[label] = {"exit": exit_status, "messages": messages, "steps": [step, second],
                          "alpha": alpha}
    emit(results)
"""


def test_bad_parameters_are_logged_and_every_step_discarded(vehicle_fmu, tmp_path):
    broken = tmp_path / "broken_vehicle.json"
    broken.write_text('{"name": "x", "length_m": -1}', encoding="utf-8")
    cases = {
        "modes": ({"n_bending_modes": 9}, "n_bending_modes"),
        "torsion": ({"n_torsion_modes": -1}, "n_torsion_modes"),
        "step": ({"internal_step": 0.0}, "internal_step"),
        "stiffness": ({"stiffness_scale": -2.0}, "stiffness_scale"),
        "mach": ({"mach0": math.nan}, "mach0"),
        "altitude": ({"altitude0": -500.0}, "altitude0"),
        "missing-file": ({"vehicle_file": str(tmp_path / "nope.json")}, "vehicle_file"),
        "broken-file": ({"vehicle_file": str(broken)}, "vehicle_file"),
        "aero-file": ({"aero_model_file": str(broken)}, "aero_model_file"),
    }
    result = snippet(BAD_PARAMETERS, fmu=vehicle_fmu, cases={k: v[0] for k, v in cases.items()})
    native = has_native_layer(vehicle_fmu)
    for label, (_, name) in cases.items():
        case = result[label]
        # The native layer returns fmi2Error for the logged error; pythonfmu's own binary
        # cannot (fmi2OK, then every step fmi2Discard)
        failed = FMI_ERROR if native else FMI_OK
        assert case["exit"] == failed, label
        assert any(name in message and "invalid parameter" in message for message in case["messages"]), \
            (label, case["messages"])
        assert case["steps"] == [FMI_ERROR if native else FMI_DISCARD] * 2, label
        assert math.isnan(case["alpha"]), label


def test_a_state_that_turns_non_finite_is_discarded_and_kept(vehicle_fmu):
    result = snippet("""
        driver = FmuDriver(ARGS["fmu"], "unstable")
        driver.initialize(0.0, parameters={"internal_step": 0.05},
                          inputs={"air_density": 1.2, "speed_of_sound": 340.0})
        before = driver.get("zeta_1")
        status = driver.do_step(0.0, 20.0)   # RK4 at 50 ms on 26-131 Hz modes blows up
        messages = [m[2] for m in driver.messages if "non-finite" in m[2]]
        after = driver.get("zeta_1")
        alpha = driver.get("alpha")
        driver.close()
        emit({"status": status, "messages": messages, "before": before, "after": after, "alpha": alpha})
    """, fmu=vehicle_fmu)
    assert result["status"] == FMI_DISCARD
    assert result["messages"]
    assert result["after"] == result["before"] == 0.0
    assert result["alpha"] == pytest.approx(math.radians(1.0), rel=1e-12)


def test_fmu_runs_in_libcosimpy_with_the_same_result_as_fmpy(vehicle_fmu):
    """libcosim (an independent FMI host) and fmpy give the same states for the same inputs."""
    outputs = ["alpha", "beta", "q", "r", "mach", "zeta_1", "eta_1", "gamma_1", "altitude"]
    inputs = {"thrust": 90000.0, "air_density": 1.1117, "speed_of_sound": 336.43}
    fmpy_result = snippet("""
        driver = FmuDriver(ARGS["fmu"], "fmpy")
        driver.initialize(0.0, inputs={**ARGS["inputs"], "motor_on": True})
        for n in range(200):
            driver.do_step(n * 1e-3, (n + 1) * 1e-3 - n * 1e-3)
        emit(driver.get_many(ARGS["outputs"]))
        driver.close()
    """, fmu=vehicle_fmu, outputs=outputs, inputs=inputs)
    libcosim_result = snippet("""
        from libcosimpy.CosimEnums import CosimVariableType
        from libcosimpy.CosimExecution import CosimExecution
        from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
        from libcosimpy.CosimObserver import CosimObserver
        from libcosimpy.CosimSlave import CosimLocalSlave
        log_output_level(CosimLogLevel.ERROR)
        execution = CosimExecution.from_step_size(step_size=int(1e6))   # 1 ms in ns
        index = execution.add_local_slave(CosimLocalSlave(fmu_path=ARGS["fmu"], instance_name="vehicle"))
        references = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
        for name, value in ARGS["inputs"].items():
            execution.real_initial_value(index, references[name], value)
        execution.boolean_initial_value(index, references["motor_on"], True)
        observer = CosimObserver.create_last_value()
        execution.add_observer(observer)
        execution.simulate_until(target_time=int(0.2e9))
        values = observer.last_real_values(index, [references[n] for n in ARGS["outputs"]])
        emit(dict(zip(ARGS["outputs"], values)))
    """, fmu=vehicle_fmu, outputs=outputs, inputs=inputs)
    for name in outputs:
        assert libcosim_result[name] == pytest.approx(fmpy_result[name], rel=1e-12, abs=1e-15), name
    assert fmpy_result["alpha"] != pytest.approx(math.radians(1.0), rel=1e-3)   # it moved
