"""Autopilot.fmu, built and run in subprocesses (see tests/fmu_support.py; SPEC section 10).

The FMU must reproduce flexvehicle.autopilot's discrete update, hold its command between
samples, respect the actuator limits, validate with fmpy, roll back through FMU states bit for
bit, and answer bad inputs and parameters with its documented status without taking the host
down.
"""

import math
import textwrap

import numpy as np
import pytest

from flexvehicle import autopilot
from fmu_support import FMI_DISCARD, FMI_ERROR, FMI_OK, has_native_layer, run_snippet

OUTPUTS = list(autopilot.OUTPUT_NAMES)


def snippet(code: str, **args):
    return run_snippet(textwrap.dedent(code), args, timeout=300)


@pytest.fixture(scope="module")
def autopilot_fmu(fmu_provider):
    return str(fmu_provider.path("Autopilot"))


def test_fmu_validates_and_declares_its_variables(autopilot_fmu):
    import xml.etree.ElementTree as ET
    import zipfile

    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    assert validate_fmu(autopilot_fmu) == []
    md = read_model_description(autopilot_fmu)
    variables = {v.name: v for v in md.modelVariables}
    expected = {"rate_gain": ("parameter", "s", 0.05), "roll_gain": ("parameter", "s", 0.0),
                "sample_period": ("parameter", "s", 1e-3), "notch_frequency": ("parameter", "Hz", 0.0),
                "notch_zero_damping": ("parameter", "1", 0.02), "notch_pole_damping": ("parameter", "1", 0.5),
                "actuator_frequency": ("parameter", "Hz", 30.0), "actuator_damping": ("parameter", "1", 0.7),
                "fin_limit": ("parameter", "rad", math.radians(20.0)),
                "fin_rate_limit": ("parameter", "rad/s", math.radians(300.0)),
                "imu_p": ("input", "rad/s", 0.0), "imu_q": ("input", "rad/s", 0.0), "imu_r": ("input", "rad/s", 0.0)}
    for name, (causality, unit, start) in expected.items():
        variable = variables[name]
        assert (variable.causality, variable.unit) == (causality, unit), name
        assert float(variable.start) == pytest.approx(start, rel=1e-15), name
    for name in OUTPUTS:
        assert (variables[name].causality, variables[name].unit) == ("output", "rad"), name
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    with zipfile.ZipFile(autopilot_fmu) as archive:
        root = ET.fromstring(archive.read("modelDescription.xml"))
    dependencies = [u.get("dependencies") for u in root.find("ModelStructure/Outputs")]
    assert dependencies == [""] * 6  # no direct feedthrough: no algebraic loop with the vehicle


SEQUENCE = """
    driver = FmuDriver(ARGS["fmu"], "sequence")
    driver.initialize(0.0, parameters=ARGS["parameters"])
    rows = [driver.get_many(ARGS["outputs"])]
    H = ARGS["step"]
    for n, gyro in enumerate(ARGS["gyro"]):
        for name, value in zip(("imu_p", "imu_q", "imu_r", "dynamic_pressure", "fin_pitch_injection"), gyro):
            driver.set(name, value)
        status = driver.do_step(n * H, H)
        assert status == FMI_OK, driver.messages[-3:]
        rows.append(driver.get_many(ARGS["outputs"]))
    emit(rows)
    driver.close()
"""


def gyro_sequence(n_steps, step_s):
    t = np.arange(n_steps) * step_s
    return np.column_stack([0.02 * np.cos(30.0 * t), 0.05 * np.sin(2 * math.pi * 25.0 * t),
                            -0.03 * np.sin(2 * math.pi * 7.0 * t)])


@pytest.mark.parametrize("step_s", [1e-3, 2.5e-4])
def test_fmu_reproduces_the_discrete_update_and_holds_between_samples(autopilot_fmu, step_s):
    fmu_parameters = {"rate_gain": 0.2, "roll_gain": 0.1, "notch_frequency": 25.85}
    params = autopilot.AutopilotParameters(rate_gain_s=0.2, roll_gain_s=0.1, notch_frequency_hz=25.85)
    gyro = gyro_sequence(80, step_s)
    rows = snippet(SEQUENCE, fmu=autopilot_fmu, parameters=fmu_parameters, outputs=OUTPUTS, step=step_s,
                   gyro=gyro.tolist())
    state = autopilot.initial_state()
    expected = [autopilot.outputs(state)]
    for values in gyro:
        state, out = autopilot.step(state, values, params, step_s)
        expected.append(out)
    np.testing.assert_array_equal(np.array([[row[name] for name in OUTPUTS] for row in rows]), np.array(expected))
    commands = np.array([row["fin_pitch_command"] for row in rows[1:]])
    if step_s < 1e-3:  # four communication steps per sample: the command changes every fourth
        changes = np.flatnonzero(np.diff(commands) != 0.0) + 1
        assert set(changes % 4) == {0}
    # the roll law: fin_roll_command = -K_p p at the last sample
    last_sample = (len(gyro) - 1) // round(1e-3 / step_s) * round(1e-3 / step_s)
    assert rows[-1]["fin_roll_command"] == pytest.approx(-0.1 * gyro[last_sample, 0], rel=1e-12)


def test_actuator_limits_in_the_fmu(autopilot_fmu):
    """A command beyond the limits: the fin stops at 20 deg and never moves faster than 300 deg/s;
    a small command settles at K q (second-order actuator, unit DC gain)."""
    n_steps = 300
    big = snippet(SEQUENCE, fmu=autopilot_fmu, parameters={"rate_gain": 1.0}, outputs=OUTPUTS, step=1e-3,
                  gyro=[[0.0, 2.0, -0.01]] * n_steps)
    pitch = np.array([row["fin_pitch"] for row in big])
    assert pitch.max() == pytest.approx(math.radians(20.0), rel=1e-12)
    assert np.max(np.abs(np.diff(pitch))) / 1e-3 <= math.radians(300.0) * (1 + 1e-9)
    assert np.max(np.abs(np.diff(pitch))) / 1e-3 > 0.9 * math.radians(300.0)  # the rate limit acted
    assert big[-1]["fin_pitch_command"] == 2.0  # the command itself is not limited
    assert big[-1]["fin_yaw"] == pytest.approx(-0.01, rel=1e-6)  # small: settles at K r


ROLLBACK = """
    a = FmuDriver(ARGS["fmu"], "original")
    a.initialize(0.0, parameters={"rate_gain": 0.3, "notch_frequency": 40.0, "sample_period": 2e-3})
    def run(driver, t0, n):
        rows = []
        for k in range(n):
            driver.set("imu_q", 0.01 * (k + 1)); driver.set("imu_r", -0.02 * k)
            driver.do_step(t0 + k * 1e-3, 1e-3)
            rows.append(driver.get_many(ARGS["outputs"]))
        return rows
    run(a, 0.0, 7)
    status, state = a.call("getFMUstate")
    first = run(a, 7e-3, 5)
    restored = a.call("setFMUstate", state)[0]
    again = run(a, 7e-3, 5)
    serialized = bytes(a.fmu.serializeFMUstate(state))
    b = FmuDriver(ARGS["fmu"], "fresh", unzip_dir=a.unzip_dir)
    b.initialize(0.0)                       # default parameters: the state brings the others
    copy = b.fmu.deSerializeFMUstate(serialized)
    set_status = b.call("setFMUstate", copy)[0]
    fresh = run(b, 7e-3, 5)
    gain = b.get("rate_gain")
    bad = [m for m in a.messages + b.messages if m[0] != FMI_OK]
    a.fmu.freeFMUstate(state); b.fmu.freeFMUstate(copy)
    b.close(); a.close()
    emit({"statuses": [status, restored, set_status], "first": first, "again": again, "fresh": fresh,
          "gain": gain, "bad": bad})
"""


def test_rollback_and_serialized_state_reproduce_steps_bit_for_bit(autopilot_fmu):
    result = snippet(ROLLBACK, fmu=autopilot_fmu, outputs=OUTPUTS)
    assert result["statuses"] == [FMI_OK, FMI_OK, FMI_OK]
    assert result["first"] == result["again"] == result["fresh"]
    assert result["gain"] == 0.3 and result["bad"] == []
    # a 2 ms sample period: the command changes every second 1 ms step
    commands = [row["fin_pitch_command"] for row in result["first"]]
    assert commands[0] != commands[1] == commands[2] != commands[3] == commands[4]  # samples at 8, 10 ms


BAD_INPUTS = """
    results = {}
    for label, name, value in ARGS["cases"]:
        driver = FmuDriver(ARGS["fmu"], label)
        driver.initialize(0.0)
        driver.set("imu_q", 0.1); driver.do_step(0.0, 1e-3)
        before = driver.get_many(ARGS["outputs"])
        count = len(driver.messages)
        driver.set(name, value)
        step = driver.do_step(1e-3, 1e-3)
        messages = [m[2] for m in driver.messages_since(count)]
        after = driver.get_many(ARGS["outputs"])
        driver.set(name, 0.0)
        recovered = driver.do_step(1e-3, 1e-3)
        driver.close()
        results[label] = {"step": step, "messages": messages, "recovered": recovered,
                          "unchanged": before == after}
    emit(results)
"""


def test_bad_inputs_are_discarded_with_a_message_and_the_state_kept(autopilot_fmu):
    cases = [("nan-q", "imu_q", math.nan), ("inf-p", "imu_p", math.inf), ("ninf-r", "imu_r", -math.inf)]
    result = snippet(BAD_INPUTS, fmu=autopilot_fmu, cases=cases, outputs=OUTPUTS)
    for label, name, _ in cases:
        case = result[label]
        assert case["step"] == FMI_DISCARD and case["recovered"] == FMI_OK, label
        assert case["unchanged"], label
        assert any(name in message for message in case["messages"]), (label, case["messages"])


BAD_PARAMETERS = """
    results = {}
    for label, parameters in ARGS["cases"].items():
        driver = FmuDriver(ARGS["fmu"], label)
        exit_status = driver.initialize(0.0, parameters=parameters)
        messages = [m[2] for m in driver.messages]
        steps = [driver.do_step(0.0, 1e-3), driver.do_step(0.0, 1e-3)]
        value = driver.get("fin_pitch")
        driver.close()
        results[label] = {"exit": exit_status, "messages": messages, "steps": steps, "fin_pitch": value}
    emit(results)
"""


def test_bad_parameters_are_logged_and_every_step_discarded(autopilot_fmu):
    cases = {
        "gain": ({"rate_gain": -0.1}, "rate_gain"),
        "roll": ({"roll_gain": math.nan}, "roll_gain"),
        "period": ({"sample_period": 0.0}, "sample_period"),
        "nyquist": ({"notch_frequency": 600.0}, "notch_frequency"),
        "notch-negative": ({"notch_frequency": -5.0}, "notch_frequency"),
        "pole": ({"notch_frequency": 25.0, "notch_pole_damping": 0.0}, "notch_pole_damping"),
        "actuator": ({"actuator_frequency": -30.0}, "actuator_frequency"),
        "damping": ({"actuator_damping": 0.0}, "actuator_damping"),
        "limit": ({"fin_limit": 0.0}, "fin_limit"),
        "rate-limit": ({"fin_rate_limit": math.inf}, "fin_rate_limit"),
    }
    result = snippet(BAD_PARAMETERS, fmu=autopilot_fmu, cases={k: v[0] for k, v in cases.items()})
    # fmi2Error behind the native layer; pythonfmu's own binary cannot return it (fmi2OK, and
    # every step fmi2Discard)
    native = has_native_layer(autopilot_fmu)
    for label, (_, name) in cases.items():
        case = result[label]
        assert case["exit"] == (FMI_ERROR if native else FMI_OK), label
        assert any(f"{name} = " in m and "invalid parameter" in m for m in case["messages"]), \
            (label, case["messages"])
        assert not any("_hz" in m or "_rad" in m for m in case["messages"]), case["messages"]  # FMU names
        assert case["steps"] == [FMI_ERROR if native else FMI_DISCARD] * 2, label
        assert math.isnan(case["fin_pitch"]), label


# Issue 18: the appended outer-loop variables (the C port matches this table).
APPENDED = [("schedule_pressure_1", "parameter", "Pa", 0.0), ("schedule_pressure_2", "parameter", "Pa", 0.0),
            ("schedule_pressure_3", "parameter", "Pa", 0.0), ("schedule_pressure_4", "parameter", "Pa", 0.0),
            ("attitude_gain_1", "parameter", "1", 0.0), ("attitude_gain_2", "parameter", "1", 0.0),
            ("attitude_gain_3", "parameter", "1", 0.0), ("attitude_gain_4", "parameter", "1", 0.0),
            ("attitude_washout", "parameter", "s", 2.0), ("dynamic_pressure", "input", "Pa", 0.0),
            ("fin_pitch_injection", "input", "rad", 0.0)]
ORIGINAL = ["rate_gain", "roll_gain", "sample_period", "notch_frequency", "notch_zero_damping", "notch_pole_damping",
            "actuator_frequency", "actuator_damping", "fin_limit", "fin_rate_limit", "imu_p", "imu_q", "imu_r",
            *OUTPUTS]


def test_outer_loop_variables_are_appended_after_the_original_table(autopilot_fmu):
    from fmpy import read_model_description

    variables = read_model_description(autopilot_fmu).modelVariables
    assert [(v.valueReference, v.name) for v in variables[:19]] == list(enumerate(ORIGINAL))
    assert [(v.name, v.causality, v.unit, float(v.start)) for v in variables[19:]] == APPENDED
    assert [v.valueReference for v in variables[19:]] == list(range(19, 30))


def test_fmu_outer_loop_with_schedule_and_injection_is_the_pure_law(autopilot_fmu):
    """Scheduled attitude gain (dynamic pressure across the breakpoints) and the pitch injection
    through the FMU equal flexvehicle.autopilot.step with the five inputs, bit for bit."""
    step_s = 1e-3
    fmu_parameters = {"rate_gain": 0.05, "schedule_pressure_1": 4e5, "schedule_pressure_2": 6e5,
                      "schedule_pressure_3": 8e5, "schedule_pressure_4": 1e6, "attitude_gain_1": 0.5,
                      "attitude_gain_2": 1.0, "attitude_gain_3": 2.0, "attitude_gain_4": 3.0, "attitude_washout": 1.5}
    params = autopilot.AutopilotParameters(rate_gain_s=0.05, schedule_pressure_pa=(4e5, 6e5, 8e5, 1e6),
                                           attitude_gain=(0.5, 1.0, 2.0, 3.0), attitude_washout_s=1.5)
    gyro = gyro_sequence(60, step_s)
    qbar = np.linspace(3e5, 1.1e6, len(gyro))
    injection = 1e-3 * np.sin(2 * math.pi * 10.0 * np.arange(len(gyro)) * step_s)
    inputs = np.column_stack([gyro, qbar, injection])
    rows = snippet(SEQUENCE, fmu=autopilot_fmu, parameters=fmu_parameters, outputs=OUTPUTS, step=step_s,
                   gyro=inputs.tolist())
    state = autopilot.initial_state()
    expected = [autopilot.outputs(state)]
    for values in inputs:
        state, out = autopilot.step(state, values, params, step_s)
        expected.append(out)
    np.testing.assert_array_equal(np.array([[row[name] for name in OUTPUTS] for row in rows]), np.array(expected))
    assert state[-2] != 0.0  # the attitude integrator ran
