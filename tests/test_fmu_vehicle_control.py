"""FlexibleVehicle.fmu: fin inputs, the imu_station parameter and the sensor outputs (SPEC section 10).

Built FMUs run in subprocesses (tests/fmu_support.py).
"""

import math
import textwrap

import pytest

from fmu_support import FMI_DISCARD, FMI_ERROR, FMI_OK, has_native_layer, run_snippet
from flexvehicle.dynamics import FlightInputs, InitialConditions, ModelOptions, build_model

SENSORS = ["imu_p", "imu_q", "imu_r", "imu_ax", "imu_ay", "imu_az"]
FINS = ["fin_pitch", "fin_yaw", "fin_roll"]


def snippet(code: str, **args):
    return run_snippet(textwrap.dedent(code), args, timeout=300)


@pytest.fixture(scope="module")
def vehicle_fmu(fmu_provider):
    return str(fmu_provider.path("FlexibleVehicle"))


def test_model_description_declares_fins_station_and_sensors(vehicle_fmu):
    import xml.etree.ElementTree as ET
    import zipfile

    from fmpy import read_model_description

    md = read_model_description(vehicle_fmu)
    variables = {v.name: v for v in md.modelVariables}
    for name in FINS:
        assert (variables[name].causality, variables[name].unit, float(variables[name].start)) == ("input", "rad", 0.0)
    station = variables["imu_station"]
    assert (station.causality, station.unit, float(station.start)) == ("parameter", "m", 2.5)
    units = {"imu_p": "rad/s", "imu_q": "rad/s", "imu_r": "rad/s", "imu_ax": "m/s2", "imu_ay": "m/s2",
             "imu_az": "m/s2"}
    for name, unit in units.items():
        assert (variables[name].causality, variables[name].unit) == ("output", unit), name
        assert variables[name].description
    with zipfile.ZipFile(vehicle_fmu) as archive:
        root = ET.fromstring(archive.read("modelDescription.xml"))
    index = {v.get("name"): str(i + 1) for i, v in enumerate(root.iter("ScalarVariable"))}
    outputs = {u.get("index"): u.get("dependencies") for u in root.find("ModelStructure/Outputs")}
    initial = {u.get("index") for u in root.find("ModelStructure/InitialUnknowns")}
    for name in SENSORS:
        assert index[name] in initial, name
    for name in ("imu_p", "imu_q", "imu_r"):  # the gyro reads the state only: no algebraic loop
        assert outputs[index[name]] == "", name
    every_input = {index[n] for n in ("thrust", "motor_on", "air_density", "speed_of_sound", "wind_north",
                                      "wind_east", "wind_down", *FINS)}
    for name in ("imu_ax", "imu_ay", "imu_az"):  # the specific force: the current loads
        assert set(outputs[index[name]].split()) == every_input, name
    for name, fin in (("aero_force_z", "fin_pitch"), ("aero_moment_y", "fin_pitch"), ("aero_force_y", "fin_yaw"),
                      ("aero_moment_z", "fin_yaw"), ("aero_moment_x", "fin_roll")):
        assert index[fin] in outputs[index[name]].split(), name
    assert index["fin_pitch"] not in outputs[index["aero_force_x"]].split()


FIN_RUN = """
    driver = FmuDriver(ARGS["fmu"], "fins")
    driver.initialize(0.0, parameters=ARGS["parameters"], inputs=ARGS["inputs"])
    initial = driver.get_many(ARGS["outputs"])
    for n in range(ARGS["n_steps"]):
        status = driver.do_step(n * 1e-3, 1e-3)
        assert status == FMI_OK, driver.messages[-3:]
    emit({"initial": initial, "final": driver.get_many(ARGS["outputs"])})
    driver.close()
"""


def test_fin_inputs_and_sensors_match_the_model(vehicle_fmu):
    """The FMU with held fin deflections reproduces flexvehicle.dynamics stepped with them, and
    its sensor outputs are the model's at the final state."""
    inputs = {"thrust": 90000.0, "motor_on": True, "air_density": 1.1117, "speed_of_sound": 336.43,
              "fin_pitch": 0.02, "fin_yaw": -0.01, "fin_roll": 0.005}
    parameters = {"imu_station": 1.0}
    outputs = ["alpha", "beta", "q", "r", "p", "zeta_1", "zeta_dot_1", "eta_1", "gamma_1"] + SENSORS
    result = snippet(FIN_RUN, fmu=vehicle_fmu, parameters=parameters, inputs=inputs, outputs=outputs,
                     n_steps=40)
    model = build_model(options=ModelOptions(imu_station_m=1.0))
    from flexvehicle.atmosphere import us1976_scalar
    conditions = InitialConditions(alpha_rad=math.radians(1.0), beta_rad=math.radians(0.5))
    state = model.initial_state(conditions, us1976_scalar(1000.0).speed_of_sound)
    held = FlightInputs(90000.0, True, 1.1117, 336.43, 0.0, 0.0, 0.0, 0.02, -0.01, 0.005)
    for name, value in model.outputs(state, held).items():  # initialization: inputs as set
        if name in result["initial"] and name in SENSORS[:3]:
            assert result["initial"][name] == pytest.approx(value, rel=1e-12, abs=1e-15), name
    for n in range(40):
        for k in range(4):
            state = model.step(n * 1e-3 + k * 2.5e-4, state, 2.5e-4, held)
    expected = model.outputs(state, held)
    for name in outputs:
        assert result["final"][name] == pytest.approx(expected[name], rel=1e-9, abs=1e-14), name
    # the fins moved the vehicle: pitch fin up -> nose-down rate; the gyro at 1 m sees bending
    assert expected["q"] < 0.0
    assert abs(expected["imu_q"] - expected["q"]) > 1e-4


def test_bad_fin_input_and_station_are_rejected(vehicle_fmu):
    result = snippet("""
        good = {"thrust": 0.0, "motor_on": False, "air_density": 1.2, "speed_of_sound": 340.0}
        driver = FmuDriver(ARGS["fmu"], "bad-fin")
        driver.initialize(0.0, inputs=good)
        count = len(driver.messages)
        driver.set("fin_yaw", float("nan"))
        step = driver.do_step(0.0, 0.001)
        messages = [m[2] for m in driver.messages_since(count)]
        driver.set("fin_yaw", 0.0)
        recovered = driver.do_step(0.0, 0.001)
        driver.close()
        station = FmuDriver(ARGS["fmu"], "bad-station")
        station.initialize(0.0, parameters={"imu_station": 11.0}, inputs=good)
        station_messages = [m[2] for m in station.messages]
        station_step = station.do_step(0.0, 0.001)
        gyro = station.get("imu_q")
        station.close()
        emit({"step": step, "messages": messages, "recovered": recovered,
              "station_messages": station_messages, "station_step": station_step, "gyro": gyro})
    """, fmu=vehicle_fmu)
    assert result["step"] == FMI_DISCARD and result["recovered"] == FMI_OK
    assert any("fin_yaw" in message for message in result["messages"]), result["messages"]
    assert any("imu_station" in m and "invalid parameter" in m for m in result["station_messages"]), \
        result["station_messages"]
    # an invalid parameter: every step is fmi2Error behind the native layer, fmi2Discard with
    # pythonfmu's own binary
    assert result["station_step"] == (FMI_ERROR if has_native_layer(vehicle_fmu) else FMI_DISCARD)
    assert math.isnan(result["gyro"])
