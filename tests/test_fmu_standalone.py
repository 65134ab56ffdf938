"""FlexibleVehicle.fmu used standalone (``fmpy.simulate_fmu``, no atmosphere FMU): the default
air-data inputs are the U.S. Standard Atmosphere 1976 at the default ``altitude0`` (1000 m), so
the first outputs read mach0 = 3.0 (with the sea-level defaults they read 2.966), in
initialization mode and after it; and input signals given to simulate_fmu reach the vehicle.
FMUs run in subprocesses (tests/fmu_support.py).
"""

import textwrap

import pytest

from fmu_support import run_snippet
from flexvehicle.atmosphere import us1976_scalar

STANDALONE = """
    import numpy as np
    from fmpy import simulate_fmu
    names = ["mach", "altitude", "airspeed", "alpha", "dynamic_pressure"]
    alone = simulate_fmu(ARGS["fmu"], stop_time=0.1, output=names)
    inputs = ["thrust", "motor_on", "air_density", "speed_of_sound", "wind_north", "wind_east", "wind_down"]
    dtype = [("time", float)] + [(n, np.bool_ if n == "motor_on" else float) for n in inputs]
    runs = {}
    for thrust in (0.0, 90e3):   # constant atmosphere at 1000 m, motor on (motor-on axial force)
        signals = np.array([(t, thrust, True, ARGS["rho"], ARGS["a"], 0.0, 0.0, 0.0) for t in (0.0, 1.0)],
                           dtype=dtype)
        runs[thrust] = simulate_fmu(ARGS["fmu"], stop_time=0.1, input=signals, output=names)
    driver = FmuDriver(ARGS["fmu"])      # initialization mode: the outputs of the default inputs
    driver.fmu.setupExperiment(startTime=0.0)
    driver.fmu.enterInitializationMode()
    in_initialization = driver.get_many(["mach", "dynamic_pressure", "air_density", "speed_of_sound"])
    driver.fmu.exitInitializationMode()
    driver.close()
    emit({"alone": {n: alone[n].tolist() for n in names},
          "coast": {n: runs[0.0][n].tolist() for n in names},
          "thrust": {n: runs[90e3][n].tolist() for n in names},
          "in_initialization": in_initialization})
"""


@pytest.fixture(scope="module")
def vehicle_fmu(fmu_provider):
    return str(fmu_provider.path("FlexibleVehicle"))


@pytest.fixture(scope="module")
def standalone(vehicle_fmu):
    air = us1976_scalar(1000.0)
    return run_snippet(textwrap.dedent(STANDALONE), {"fmu": vehicle_fmu, "rho": air.density,
                                                     "a": air.speed_of_sound}, timeout=300)


def test_default_inputs_are_the_standard_atmosphere_at_the_default_altitude0(vehicle_fmu):
    from fmpy import read_model_description   # the XML only: no FMU binary in this process

    variables = {v.name: v for v in read_model_description(vehicle_fmu).modelVariables}
    altitude0 = float(variables["altitude0"].start)
    air = us1976_scalar(altitude0)
    assert altitude0 == 1000.0
    # pythonfmu writes 16 significant digits; the FMU's own defaults are those same numbers
    assert float(variables["air_density"].start) == pytest.approx(air.density, rel=1e-15)
    assert float(variables["speed_of_sound"].start) == pytest.approx(air.speed_of_sound, rel=1e-15)
    assert air.density == pytest.approx(1.1117, abs=1e-4) and air.speed_of_sound == pytest.approx(336.43, abs=0.01)


def test_standalone_first_outputs_read_mach0(standalone):
    air = us1976_scalar(1000.0)
    alone = standalone["alone"]
    assert alone["mach"][0] == pytest.approx(3.0, rel=1e-14)
    assert alone["airspeed"][0] == pytest.approx(3.0 * air.speed_of_sound, rel=1e-14)
    assert alone["dynamic_pressure"][0] == pytest.approx(0.5 * air.density * (3.0 * air.speed_of_sound) ** 2,
                                                         rel=1e-13)
    assert alone["altitude"][0] == 1000.0
    assert standalone["in_initialization"]["mach"] == pytest.approx(3.0, rel=1e-14)
    assert standalone["in_initialization"]["dynamic_pressure"] == pytest.approx(alone["dynamic_pressure"][0],
                                                                               rel=1e-14)


def test_simulate_fmu_input_signals_reach_the_vehicle(standalone):
    coast, thrust = standalone["coast"], standalone["thrust"]
    assert coast["mach"][0] == pytest.approx(3.0, rel=1e-14) and thrust["mach"][0] == pytest.approx(3.0, rel=1e-14)
    # 90 kN for 0.1 s on 1099 kg along the body axis (alpha ~ 1 deg): dV = T t cos(alpha) / m = 8.19 m/s
    mass = 80 * 1.5 + 100 * 2.5 + 120 * 5.4 + 135 * 0.6      # SPEC section 6: 1099 kg
    gained = thrust["airspeed"][-1] - coast["airspeed"][-1]
    assert gained == pytest.approx(90e3 * 0.1 / mass, rel=0.01)
    # the drag of the coasting vehicle at qbar 5.7e5 Pa slows it by several m/s in 0.1 s
    assert coast["airspeed"][-1] < coast["airspeed"][0] - 1.0


def test_the_fmu_defaults_are_the_model_description_start_values(vehicle_fmu, standalone):
    from fmpy import read_model_description

    variables = {v.name: v for v in read_model_description(vehicle_fmu).modelVariables}
    for name in ("air_density", "speed_of_sound"):
        assert standalone["in_initialization"][name] == float(variables[name].start), name
