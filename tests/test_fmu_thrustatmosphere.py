"""ThrustAtmosphere.fmu, built and run in subprocesses (see tests/fmu_support.py).

The FMU must give exactly what flexvehicle.atmosphere and flexvehicle.thrust give, validate
with fmpy, roll back through FMU states, and answer every bad input with its documented status
(fmu/thrustatmosphere_fmu.py) without taking the host down.
"""

import math
import textwrap

import numpy as np
import pytest

from fmu_support import FMI_DISCARD, FMI_ERROR, FMI_OK, FMI_WARNING, has_native_layer, run_snippet
from flexvehicle.atmosphere import us1976
from flexvehicle.thrust import ThrustCurve, vehicle_a_motor

OUTPUTS = ["thrust", "motor_on", "air_density", "speed_of_sound", "air_pressure",
           "air_temperature"]
AIR = {"air_density": "density", "speed_of_sound": "speed_of_sound",
       "air_pressure": "pressure", "air_temperature": "temperature"}


def snippet(code: str, **args):
    return run_snippet(textwrap.dedent(code), args)


def expected_outputs(curve, time_s, altitude_m, temperature_offset_k=0.0):
    air = us1976(float(altitude_m), temperature_offset_k)
    values = {"thrust": curve.thrust_n(float(time_s)), "motor_on": curve.motor_on(float(time_s))}
    values.update({name: getattr(air, field) for name, field in AIR.items()})
    return values


def assert_outputs_equal(actual, expected, context):
    for name in OUTPUTS:
        if name == "motor_on":
            assert bool(actual[name]) == expected[name], (context, name)
        else:
            assert actual[name] == expected[name], (context, name, actual[name], expected[name])


# ----------------------------------------------------------------------------- description
def test_fmu_validates_and_describes_its_variables(thrust_atmosphere_fmu, fmu_provider):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    assert validate_fmu(thrust_atmosphere_fmu) == []
    md = read_model_description(thrust_atmosphere_fmu)
    assert md.guid == fmu_provider.expected_guid("ThrustAtmosphere")
    assert md.generationDateAndTime is None
    assert md.coSimulation.canGetAndSetFMUstate and md.coSimulation.canSerializeFMUstate
    variables = {v.name: v for v in md.modelVariables}
    expected = {  # name: (type, causality, variability, unit, start)
        "thrust_curve_file": ("String", "parameter", "fixed", None, ""),
        "thrust_scale": ("Real", "parameter", "fixed", "1", "1"),
        "ignition_time": ("Real", "parameter", "fixed", "s", "0"),
        "temperature_offset": ("Real", "parameter", "fixed", "K", "0"),
        "altitude": ("Real", "input", "continuous", "m", "0"),
        "thrust": ("Real", "output", "continuous", "N", None),
        "motor_on": ("Boolean", "output", "discrete", None, None),
        "air_density": ("Real", "output", "continuous", "kg/m3", None),
        "speed_of_sound": ("Real", "output", "continuous", "m/s", None),
        "air_pressure": ("Real", "output", "continuous", "Pa", None),
        "air_temperature": ("Real", "output", "continuous", "K", None),
    }
    assert set(variables) == set(expected)
    for name, (kind, causality, variability, unit, start) in expected.items():
        variable = variables[name]
        assert (variable.type, variable.causality, variable.variability, variable.unit,
                variable.start) == (kind, causality, variability, unit, start), name
    units = {unit.name: unit.baseUnit for unit in md.unitDefinitions}
    assert (units["N"].kg, units["N"].m, units["N"].s) == (1, 1, -2)
    assert (units["Pa"].kg, units["Pa"].m, units["Pa"].s) == (1, -1, -2)
    assert (units["kg/m3"].kg, units["kg/m3"].m) == (1, -3)
    dependencies = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs}
    assert dependencies == {"thrust": [], "motor_on": [], "air_density": ["altitude"],
                            "speed_of_sound": ["altitude"], "air_pressure": ["altitude"],
                            "air_temperature": ["altitude"]}
    assert sorted(u.variable.name for u in md.initialUnknowns) == sorted(OUTPUTS)
    experiment = md.defaultExperiment
    assert (experiment.startTime, experiment.stopTime, experiment.stepSize) == ("0.0", "10.0",
                                                                                 "0.001")


def test_fmu_runs_on_its_bundled_package(thrust_atmosphere_fmu):
    result = snippet("""
        import sys
        driver = FmuDriver(ARGS["fmu"])
        module = sys.modules["thrustatmosphere_fmu"]
        atmosphere = sys.modules.get("flexvehicle_thrustatmosphere.atmosphere")
        emit({"package": module.PHYSICS_PACKAGE,
              "slave_file": module.__file__,
              "atmosphere_file": atmosphere.__file__ if atmosphere else None,
              "unzip_dir": driver.unzip_dir,
              "host_has_flexvehicle": "flexvehicle" in sys.modules})
        driver.close()
    """, fmu=thrust_atmosphere_fmu)
    assert result["package"] == "flexvehicle_thrustatmosphere"
    assert result["slave_file"].startswith(result["unzip_dir"])
    assert result["atmosphere_file"].startswith(result["unzip_dir"])
    assert result["host_has_flexvehicle"] is False


# ----------------------------------------------------------------------------- simulation
@pytest.mark.parametrize("parameters", [
    {},
    {"thrust_scale": 0.5, "ignition_time": 0.5, "temperature_offset": 12.5},
])
def test_simulate_fmu_matches_the_python_models(thrust_atmosphere_fmu, parameters):
    result = snippet("""
        import numpy as np
        from fmpy import simulate_fmu
        signal = np.array([(0.0, 0.0), (2.0, 30000.0), (6.0, 85000.0)],
                          dtype=[("time", float), ("altitude", float)])
        rows = simulate_fmu(ARGS["fmu"], start_time=0.0, stop_time=6.0, output_interval=0.03,
                            input=signal, start_values=ARGS["parameters"],
                            output=ARGS["outputs"] + ["altitude"])
        emit({name: rows[name].tolist() for name in rows.dtype.names})
    """, fmu=thrust_atmosphere_fmu, parameters=parameters, outputs=OUTPUTS)
    curve = vehicle_a_motor(thrust_scale=parameters.get("thrust_scale", 1.0),
                            ignition_time_s=parameters.get("ignition_time", 0.0))
    offset = parameters.get("temperature_offset", 0.0)
    times = np.array(result["time"])
    assert len(times) == 201 and times[-1] == pytest.approx(6.0)
    for index, time_s in enumerate(times):
        row = {name: result[name][index] for name in OUTPUTS}
        assert_outputs_equal(row, expected_outputs(curve, time_s, result["altitude"][index],
                                                   offset), time_s)
    # fmpy sets the input at t_n, then samples the outputs at t_(n+1): the recorded altitude
    # is the ramp at the previous communication point.
    ramp = np.interp(times[:-1], [0.0, 2.0, 6.0], [0.0, 30000.0, 85000.0])
    np.testing.assert_allclose(result["altitude"][1:], ramp, rtol=1e-12, atol=1e-9)
    burning = np.array(result["motor_on"], dtype=bool)
    start = parameters.get("ignition_time", 0.0)
    np.testing.assert_array_equal(burning, (times >= start) & (times < start + 4.0))


STEP_SNIPPET = """
    driver = FmuDriver(ARGS["fmu"])
    status = driver.initialize(ARGS["start"], parameters=ARGS["parameters"],
                               inputs={"altitude": ARGS["altitudes"][0]})
    rows = []
    time = ARGS["start"]
    for altitude in ARGS["altitudes"]:
        rows.append({"time": time, "altitude": altitude, "set": driver.set("altitude", altitude),
                     **driver.get_many(ARGS["outputs"])})
        rows[-1]["step"] = driver.do_step(time, ARGS["step"])
        time = time + ARGS["step"]
    driver.close()
    emit({"exit_init": status, "rows": rows, "messages": driver.messages})
"""

ALTITUDES = [0.0, 1000.0, 11019.067832000108, 11000.0, 20000.0, 32000.0, 47350.09222212044,
             51000.0, 71000.0, 79999.9, 80000.0, 83210.5, 86000.0, 5.0e-3]


@pytest.mark.parametrize("parameters", [
    {},
    {"thrust_scale": 1.25, "ignition_time": 0.35, "temperature_offset": -20.0},
])
def test_step_by_step_driving_matches_us1976_exactly(thrust_atmosphere_fmu, parameters):
    result = snippet(STEP_SNIPPET, fmu=thrust_atmosphere_fmu, start=0.0, step=0.3,
                     parameters=parameters, altitudes=ALTITUDES, outputs=OUTPUTS)
    assert result["exit_init"] == FMI_OK
    curve = vehicle_a_motor(thrust_scale=parameters.get("thrust_scale", 1.0),
                            ignition_time_s=parameters.get("ignition_time", 0.0))
    for row in result["rows"]:
        assert row["set"] == FMI_OK and row["step"] == FMI_OK
        assert_outputs_equal(row, expected_outputs(curve, row["time"], row["altitude"],
                                                   parameters.get("temperature_offset", 0.0)),
                             row["time"])
    assert [row["motor_on"] for row in result["rows"]].count(True) >= 10
    assert [m for m in result["messages"] if m[0] != FMI_OK] == []


@pytest.mark.parametrize("start_time, burning", [(0.0, True), (2.0, True), (4.5, False)])
def test_outputs_are_valid_right_after_initialization(thrust_atmosphere_fmu, start_time,
                                                      burning):
    result = snippet("""
        driver = FmuDriver(ARGS["fmu"])
        status = driver.initialize(ARGS["start"], inputs={"altitude": 12345.0})
        emit({"status": status, **driver.get_many(ARGS["outputs"])})
        driver.close()
    """, fmu=thrust_atmosphere_fmu, start=start_time, outputs=OUTPUTS)
    assert result["status"] == FMI_OK
    assert_outputs_equal(result, expected_outputs(vehicle_a_motor(), start_time, 12345.0),
                         start_time)
    assert bool(result["motor_on"]) is burning


# ----------------------------------------------------------------------------- FMU state
ROLLBACK_SNIPPET = """
    def run(driver, time, altitudes):
        rows = []
        for altitude in altitudes:
            driver.set("altitude", altitude)
            rows.append(driver.get_many(ARGS["outputs"]))
            assert driver.do_step(time, 0.25) == FMI_OK
            time = time + 0.25
        rows.append(driver.get_many(ARGS["outputs"]))
        return rows

    altitudes = ARGS["altitudes"]
    a = FmuDriver(ARGS["fmu"], "original")
    a.initialize(0.0, parameters=ARGS["parameters"], inputs={"altitude": 500.0})
    run(a, 0.0, [500.0, 1500.0, 2500.0, 3500.0])          # to t = 1.0
    status, state = a.call("getFMUstate")
    first = run(a, 1.0, altitudes)
    restored = a.call("setFMUstate", state)[0]
    again = run(a, 1.0, altitudes)
    serialized = bytes(a.fmu.serializeFMUstate(state))

    b = FmuDriver(ARGS["fmu"], "fresh", unzip_dir=a.unzip_dir)
    b.initialize(7.0, parameters={"thrust_scale": 3.0, "temperature_offset": 40.0},
                 inputs={"altitude": 60000.0})
    copy = b.fmu.deSerializeFMUstate(serialized)
    b.fmu.setFMUstate(copy)
    parameters = b.get_many(["thrust_scale", "ignition_time", "temperature_offset"])
    fresh = run(b, 1.0, altitudes)
    a.fmu.freeFMUstate(state)
    b.fmu.freeFMUstate(copy)
    b.close()
    a.close()
    emit({"get_status": status, "set_status": restored, "first": first, "again": again,
          "fresh": fresh, "parameters": parameters, "serialized": list(serialized),
          "bad_messages": [m for m in a.messages + b.messages if m[0] != FMI_OK]})
"""

RESUME_SNIPPET = """
    driver = FmuDriver(ARGS["fmu"], "other-process")
    driver.initialize(0.0)
    state = driver.fmu.deSerializeFMUstate(bytes(ARGS["serialized"]))
    driver.fmu.setFMUstate(state)
    rows, time = [], 1.0
    for altitude in ARGS["altitudes"]:
        driver.set("altitude", altitude)
        rows.append(driver.get_many(ARGS["outputs"]))
        driver.do_step(time, 0.25)
        time = time + 0.25
    rows.append(driver.get_many(ARGS["outputs"]))
    driver.close()
    emit(rows)
"""


def test_rollback_and_serialized_state_reproduce_steps_bit_for_bit(thrust_atmosphere_fmu,
                                                                    tmp_path):
    curve_file = tmp_path / "motor.csv"
    curve_file.write_text("time_s,thrust_N\n0,0\n0.5,5000\n3.2,4000\n3.6,0\n", encoding="utf-8")
    parameters = {"thrust_curve_file": str(curve_file), "thrust_scale": 0.8,
                  "ignition_time": 0.3, "temperature_offset": 7.5}
    altitudes = [4000.0, 4700.5, 5300.25, 6100.0, 7000.0, 9000.0, 12000.0, 16000.0, 20000.0,
                 24000.0, 28000.0, 33000.0]
    result = snippet(ROLLBACK_SNIPPET, fmu=thrust_atmosphere_fmu, parameters=parameters,
                     altitudes=altitudes, outputs=OUTPUTS)
    assert (result["get_status"], result["set_status"]) == (FMI_OK, FMI_OK)
    assert result["first"] == result["again"] == result["fresh"]
    assert result["parameters"] == {"thrust_scale": 0.8, "ignition_time": 0.3,
                                    "temperature_offset": 7.5}
    assert result["bad_messages"] == []
    # The rows are the models' values: CSV curve, scale, ignition, ISA + dT.
    curve = ThrustCurve.from_csv(curve_file, thrust_scale=0.8, ignition_time_s=0.3)
    time = 1.0
    for row, altitude in zip(result["first"], altitudes):
        assert_outputs_equal(row, expected_outputs(curve, time, altitude, 7.5), time)
        time += 0.25
    assert any(row["motor_on"] for row in result["first"])
    assert not result["first"][-1]["motor_on"]
    # The state survives a fresh process (the curve travels inside the state: remove the file).
    curve_file.unlink()
    resumed = snippet(RESUME_SNIPPET, fmu=thrust_atmosphere_fmu,
                      serialized=result["serialized"], altitudes=altitudes, outputs=OUTPUTS)
    assert resumed == result["first"]


# ----------------------------------------------------------------------------- bad input
BAD_ALTITUDE_SNIPPET = """
    results = []
    for index, altitude in enumerate(ARGS["altitudes"]):
        driver = FmuDriver(ARGS["fmu"], f"bad-altitude-{index}")
        driver.initialize(0.0, inputs={"altitude": 1000.0})
        count = len(driver.messages)
        set_status = driver.set("altitude", altitude)
        values = driver.get_many(ARGS["outputs"])
        step_status = driver.do_step(0.0, 0.1)
        messages = driver.messages_since(count)
        recover_set = driver.set("altitude", 2000.0)
        recover_step = driver.do_step(0.0, 0.1)
        recovered = driver.get_many(["air_density", "thrust"])
        driver.close()
        results.append({"set": set_status, "values": values, "step": step_status,
                        "messages": messages, "recover": [recover_set, recover_step],
                        "recovered": recovered})
    emit(results)
"""


def test_bad_altitude_inputs_are_discarded_and_the_host_survives(thrust_atmosphere_fmu):
    altitudes = [math.nan, math.inf, -math.inf, -10.0, 86000.5, 1.0e7]
    results = snippet(BAD_ALTITUDE_SNIPPET, fmu=thrust_atmosphere_fmu, altitudes=altitudes,
                      outputs=OUTPUTS)
    native = has_native_layer(thrust_atmosphere_fmu)
    for altitude, result in zip(altitudes, results):
        # the native layer returns the logged error; pythonfmu's own binary cannot
        assert result["set"] == (FMI_ERROR if native else FMI_OK)
        assert result["step"] == FMI_DISCARD
        values = result["values"]
        assert all(math.isnan(values[name]) for name in AIR)
        assert values["thrust"] == 90e3 and values["motor_on"]  # time-only outputs stay valid
        statuses = [status for status, _, _ in result["messages"]]
        assert statuses == [FMI_ERROR, FMI_DISCARD]
        for _, _, text in result["messages"]:
            assert f"altitude = {altitude!r} m" in text and "\n" not in text
        assert result["recover"] == [FMI_OK, FMI_OK]
        assert result["recovered"]["air_density"] == us1976(2000.0).density


BAD_PARAMETER_SNIPPET = """
    results = []
    for index, parameters in enumerate(ARGS["cases"]):
        driver = FmuDriver(ARGS["fmu"], f"bad-parameter-{index}")
        exit_status = driver.initialize(0.0, parameters=parameters, inputs={"altitude": 1000.0})
        values = driver.get_many(ARGS["outputs"])
        step_status = driver.do_step(0.0, 0.1)
        second_step = driver.do_step(0.0, 0.1)
        terminate = driver.call("terminate")[0]
        driver.fmu.freeInstance()
        results.append({"exit": exit_status, "values": values,
                        "steps": [step_status, second_step], "terminate": terminate,
                        "messages": driver.messages})
    emit(results)
"""


def test_bad_parameters_are_reported_and_every_step_discarded(thrust_atmosphere_fmu, tmp_path):
    malformed = tmp_path / "malformed.csv"
    malformed.write_text("time_s,thrust_N\n0,100\n0.5,abc\n", encoding="utf-8")
    cases = [
        ({"thrust_scale": -1.0}, "thrust_scale = -1.0"),
        ({"thrust_scale": math.nan}, "thrust_scale = nan"),
        ({"ignition_time": math.inf}, "ignition_time = inf"),
        ({"temperature_offset": 500.0}, "temperature_offset = 500.0"),
        ({"temperature_offset": math.nan}, "temperature_offset = nan"),
        ({"thrust_curve_file": str(tmp_path / "missing.eng")}, "missing.eng' does not exist"),
        ({"thrust_curve_file": str(malformed)}, "line 3: thrust 'abc' is not a number"),
        ({"thrust_curve_file": str(tmp_path / "motor.txt")}, "unknown suffix '.txt'"),
    ]
    results = snippet(BAD_PARAMETER_SNIPPET, fmu=thrust_atmosphere_fmu,
                      cases=[case for case, _ in cases], outputs=OUTPUTS)
    native = has_native_layer(thrust_atmosphere_fmu)
    for (parameters, text), result in zip(cases, results):
        # fmi2Error from the native layer; pythonfmu's own binary cannot return it
        assert result["exit"] == (FMI_ERROR if native else FMI_OK), parameters
        errors = [m for m in result["messages"] if m[0] == FMI_ERROR]
        # logged in exitInitializationMode and again by each doStep
        assert len(errors) == 3 and all(text in e[2] for e in errors), (parameters, result["messages"])
        assert next(iter(parameters)) in errors[0][2]
        assert result["steps"] == [FMI_ERROR if native else FMI_DISCARD] * 2
        assert all(math.isnan(result["values"][name]) for name in ["thrust", *AIR])
        assert result["values"]["motor_on"] in (0, False)
        assert result["terminate"] == FMI_OK


def test_host_errors_get_neutral_answers_and_the_host_survives(thrust_atmosphere_fmu):
    result = snippet("""
        driver = FmuDriver(ARGS["fmu"])
        driver.initialize(0.0, parameters={"thrust_scale": 2.0}, inputs={"altitude": 1000.0})
        out = {}
        count = len(driver.messages)
        out["late_parameter"] = driver.set("thrust_scale", 5.0)
        out["thrust_scale"] = driver.get("thrust_scale")
        out["thrust"] = driver.get("thrust")
        out["bad_vr"] = driver.call("getReal", [999])
        out["bad_type"] = driver.call("getReal", [driver.variables["motor_on"].valueReference])
        out["bad_set"] = driver.call("setReal", [12345], [1.0])[0]
        out["negative_step"] = driver.do_step(0.0, -0.1)
        out["nan_step"] = driver.do_step(float("nan"), 0.1)
        good = driver.fmu.getFMUstate()
        garbage = driver.fmu.deSerializeFMUstate(b"not a state")
        out["set_garbage"] = driver.call("setFMUstate", garbage)[0]
        out["after_garbage"] = driver.get_many(["thrust", "air_density"])
        out["good_step"] = driver.do_step(0.0, 0.1)
        driver.fmu.freeFMUstate(good)
        driver.fmu.freeFMUstate(garbage)
        out["messages"] = driver.messages_since(count)
        driver.close()
        emit(out)
    """, fmu=thrust_atmosphere_fmu)
    native = has_native_layer(thrust_atmosphere_fmu)
    # with the native layer every logged error is fmi2Error (and fmpy then returns no values);
    # pythonfmu's own binary answers fmi2OK (NaN values) and fmi2Discard for the steps
    assert result["late_parameter"] == FMI_OK  # fmpy does not raise on fmi2Warning
    assert result["thrust_scale"] == 2.0
    assert result["thrust"] == 180e3
    for call in ("bad_vr", "bad_type"):
        if native:
            assert result[call][0] == FMI_ERROR, call
        else:
            assert result[call][0] == FMI_OK and math.isnan(result[call][1][0]), call
    assert result["bad_set"] == (FMI_ERROR if native else FMI_OK)
    bad_step = FMI_ERROR if native else FMI_DISCARD
    assert result["negative_step"] == bad_step and result["nan_step"] == bad_step
    assert result["set_garbage"] == (FMI_ERROR if native else FMI_OK)
    assert result["after_garbage"] == {"thrust": 180e3, "air_density": us1976(1000.0).density}
    assert result["good_step"] == FMI_OK
    kinds = [(status, text) for status, _, text in result["messages"]]
    assert kinds[0][0] == FMI_WARNING and "thrust_scale = 5.0 ignored" in kinds[0][1]
    assert sum("internal error" in text for status, text in kinds if status == FMI_ERROR) == 3
    assert any("communicationStepSize = -0.1" in text for _, text in kinds)
    assert any("FMU state of format 'undecodable' rejected" in text for _, text in kinds)


def test_simulate_fmu_stops_at_an_out_of_range_altitude_and_survives(thrust_atmosphere_fmu):
    result = snippet("""
        import numpy as np
        from fmpy import simulate_fmu
        signal = np.array([(0.0, 80000.0), (1.0, 90000.0)],
                          dtype=[("time", float), ("altitude", float)])
        from fmpy.fmi1 import FMICallException
        messages = []
        try:
            rows = simulate_fmu(ARGS["fmu"], stop_time=1.0, output_interval=0.1, input=signal,
                                output=["altitude", "air_density"], debug_logging=True,
                                logger=lambda *args: messages.append((args[2], args[4].decode())))
        except FMICallException as error:
            emit({"raised": int(error.status), "messages": messages})
        else:
            emit({name: rows[name].tolist() for name in rows.dtype.names} | {"messages": messages})
    """, fmu=thrust_atmosphere_fmu)
    if has_native_layer(thrust_atmosphere_fmu):
        # The altitude passes 86 km after t = 0.6 s: the native layer returns the error logged
        # by fmi2SetReal(altitude = 87 km) and fmpy raises; the process survives.
        assert result["raised"] == FMI_ERROR
        assert [status for status, _ in result["messages"]] == [FMI_ERROR]
        assert "altitude = 87000.0" in result["messages"][0][1]
        return
    # pythonfmu's own binary: doStep(0.7) returns fmi2Discard, fmpy stops at the last
    # successful time 0.7 s and returns what it has, ending with the bad sample.
    assert result["time"][-1] == pytest.approx(0.7) and max(result["time"]) < 1.0
    assert result["altitude"][-1] == pytest.approx(87000.0)
    assert math.isnan(result["air_density"][-1])
    assert all(math.isfinite(value) for value in result["air_density"][:-1])
    assert [status for status, _ in result["messages"]] == [FMI_ERROR, FMI_DISCARD]
    assert all("altitude = 87000.0" in text for _, text in result["messages"])


# ----------------------------------------------------------------------------- String parameter
@pytest.mark.parametrize("kind", ["csv", "eng", "relative csv"])
def test_a_thrust_curve_file_set_as_string_takes_effect(thrust_atmosphere_fmu, tmp_path, kind):
    if kind == "eng":
        path = tmp_path / "motor.eng"
        path.write_text("; test\nM 500 3000 0 100 300 Test\n0.2 40000\n2.0 60000\n2.5 0\n",
                        encoding="utf-8")
    else:
        path = tmp_path / "motor.csv"
        path.write_text("time_s,thrust_N\n0,20000\n1.0,50000\n3.0,50000\n3.3,0\n",
                        encoding="utf-8")
    name = path.name if kind == "relative csv" else str(path)
    times = [0.0, 0.1, 0.45, 1.0, 1.7, 2.2, 3.1, 3.4]
    result = run_snippet(textwrap.dedent("""
        driver = FmuDriver(ARGS["fmu"])
        status = driver.initialize(0.0, parameters={"thrust_curve_file": ARGS["file"],
                                                    "thrust_scale": 1.5},
                                   inputs={"altitude": 100.0})
        rows, time = [], 0.0
        for target in ARGS["times"]:
            if target > time:
                assert driver.do_step(time, target - time) == FMI_OK
                time = target
            rows.append({"time": time, **driver.get_many(["thrust", "motor_on"])})
        emit({"status": status, "file": driver.get("thrust_curve_file"), "rows": rows,
              "messages": driver.messages})
        driver.close()
    """), {"fmu": thrust_atmosphere_fmu, "file": name, "times": times}, cwd=tmp_path)
    assert result["status"] == FMI_OK and result["file"] == name
    assert [m for m in result["messages"] if m[0] != FMI_OK] == []
    curve = ThrustCurve.from_file(path, thrust_scale=1.5)
    for row in result["rows"]:
        assert row["thrust"] == curve.thrust_n(row["time"]), row
        assert bool(row["motor_on"]) == curve.motor_on(row["time"])
    assert result["rows"][3]["thrust"] != vehicle_a_motor().thrust_n(1.0)
