"""Wind.fmu and build/VehicleA_turbulence.ssp (SPEC section 13), run in subprocesses (tests/fmu_support.py).

The FMU must carry exactly SPEC 13's variables, reproduce flexvehicle.turbulence.WindField bit
for bit, answer bad parameters and inputs with its documented status, and, in the SSP, feed the
vehicle's wind inputs so that the co-simulation of a gust is the monolithic one.
"""

import math
import textwrap

import numpy as np
import pytest

from flexvehicle.simulate import scenario_a, simulate
from flexvehicle.turbulence import WindField, WindSettings
from fmu_support import FMI_DISCARD, FMI_OK, run_snippet
from shared_results import scenario_model


def snippet(code: str, **args):
    return run_snippet(textwrap.dedent(code), args, timeout=600)


@pytest.fixture(scope="module")
def wind_fmu(fmu_provider):
    return str(fmu_provider.path("Wind"))


def test_variables_are_exactly_spec_13(wind_fmu, fmu_provider):
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    assert validate_fmu(wind_fmu) == []
    variables = {v.name: v for v in read_model_description(wind_fmu).modelVariables}
    expected = {"turbulence": ("parameter", None), "seed": ("parameter", None),
                "gust_direction": ("parameter", None),
                **{f"sigma_{c}": ("parameter", "m/s") for c in "uvw"},
                **{f"length_{c}": ("parameter", "m") for c in "uvw"},
                **{f"mean_wind_{c}": ("parameter", "m/s") for c in ("north", "east", "down")},
                "gust_amplitude": ("parameter", "m/s"), "gust_length": ("parameter", "m"),
                "gust_start": ("parameter", "m"),
                "airspeed": ("input", "m/s"), "altitude": ("input", "m"),
                "flight_path_angle": ("input", "rad"), "heading": ("input", "rad"),
                **{f"wind_{c}": ("output", "m/s") for c in ("north", "east", "down")},
                **{f"turbulence_{c}": ("output", "m/s") for c in "uvw"}}
    assert set(variables) == set(expected)
    for name, (causality, unit) in expected.items():
        assert (variables[name].causality, variables[name].unit) == (causality, unit), name
    assert {variables[n].type for n in ("turbulence", "seed", "gust_direction")} == {"Integer"}
    # the vehicle's path outputs were appended after every earlier variable (their value
    # references follow gamma_dot_3's); later additions come after them, so none of these moved
    vehicle = read_model_description(str(fmu_provider.path("FlexibleVehicle"))).modelVariables
    references = {v.name: v.valueReference for v in vehicle}
    assert references["flight_path_angle"] == references["gamma_dot_3"] + 1
    assert references["heading"] == references["gamma_dot_3"] + 2
    later = [v.name for v in vehicle if v.valueReference > references["heading"]]
    assert "thrust_misalignment_pitch" in later and "load_station" in later and "shear_y" in later


SEQUENCE = """
    driver = FmuDriver(ARGS["fmu"], "sequence")
    for name, value in ARGS["inputs"][0].items():
        driver.set(name, value)
    status = driver.initialize(0.0, parameters=ARGS["parameters"])
    rows = [driver.get_many(ARGS["outputs"])]
    H = ARGS["step"]
    for n, inputs in enumerate(ARGS["inputs"][1:]):
        status = driver.do_step(n * H, H)
        assert status == FMI_OK, driver.messages[-3:]
        for name, value in inputs.items():
            driver.set(name, value)
        rows.append(driver.get_many(ARGS["outputs"]))
    emit(rows)
    driver.close()
"""

OUTPUTS = ["wind_north", "wind_east", "wind_down", "turbulence_u", "turbulence_v", "turbulence_w"]


def test_fmu_is_the_wind_field_bit_for_bit(wind_fmu):
    parameters = {"turbulence": 3, "seed": 42, "mean_wind_north": 4.0, "mean_wind_down": -1.0,
                  "length_w": 250.0, "gust_amplitude": 6.0, "gust_length": 40.0, "gust_start": 30.0,
                  "gust_direction": 2}
    step, n = 1e-3, 120
    inputs = [{"airspeed": 900.0 + k, "altitude": 400.0 - 0.5 * k, "flight_path_angle": 0.001 * k,
               "heading": 0.3 - 0.002 * k} for k in range(n + 1)]
    rows = snippet(SEQUENCE, fmu=wind_fmu, parameters=parameters, inputs=inputs, outputs=OUTPUTS, step=step)
    field = WindField(WindSettings(turbulence=3, seed=42, mean_wind_ned_m_s=(4.0, 0.0, -1.0),
                                   length_m=(0.0, 0.0, 250.0), gust_amplitude_m_s=6.0, gust_length_m=40.0,
                                   gust_start_m=30.0, gust_direction=2), 400.0)
    expected = []
    for k in range(len(inputs)):
        held = inputs[max(k - 1, 0)]  # the inputs held over the step that ended here
        if k:
            field.advance(held["airspeed"] * step, held["altitude"])
        expected.append(list(field.ned(held["flight_path_angle"], held["heading"])) + list(field.path_components()))
    np.testing.assert_array_equal(np.array([[row[name] for name in OUTPUTS] for row in rows]), np.array(expected))
    assert max(abs(row["turbulence_v"]) for row in rows) > 3.0  # the gust (6 m/s at 70 m) is in


BAD = """
    results = {}
    for label, (parameters, bad_input) in ARGS["cases"].items():
        driver = FmuDriver(ARGS["fmu"], label)
        exit_status = driver.initialize(0.0, parameters=parameters)
        count = len(driver.messages)
        if bad_input:
            driver.set(*bad_input)
        step = driver.do_step(0.0, 1e-3)
        messages = [m[2] for m in driver.messages]
        value = driver.get("wind_down")
        driver.close()
        results[label] = {"exit": exit_status, "step": step, "messages": messages, "value": value}
    emit(results)
"""


def test_bad_parameters_and_inputs_answer_with_a_message(wind_fmu):
    cases = {"severity": [{"turbulence": 5}, None], "seed": [{"seed": -3}, None],
             "sigma": [{"sigma_w": -1.0}, None], "gust": [{"gust_amplitude": 3.0}, None],
             "airspeed": [{"turbulence": 2}, ["airspeed", math.nan]],
             "negative": [{"turbulence": 2}, ["airspeed", -5.0]]}
    result = snippet(BAD, fmu=wind_fmu, cases=cases)
    for label, text in (("severity", "turbulence = 5"), ("seed", "seed = -3"), ("sigma", "sigma_w = -1.0"),
                        ("gust", "gust_length = 0.0 must be > 0")):
        case = result[label]
        assert case["step"] != FMI_OK and math.isnan(case["value"]), label
        assert any(text in message for message in case["messages"]), (label, case["messages"])
    for label, text in (("airspeed", "input airspeed = nan"), ("negative", "airspeed = -5.0")):
        case = result[label]
        assert case["exit"] == FMI_OK and case["step"] == FMI_DISCARD, label
        assert any(text in message for message in case["messages"]), (label, case["messages"])


RUN = """
    from flexcosim.ssp import read_system
    from flexcosim.runner import run_system
    with read_system(ARGS["ssp"]) as system:
        runs = list(system.runs)
        components = list(system.components)
        result = run_system(system, ARGS["run"], stop_s=ARGS["stop"], step_s=1e-3,
                            output_interval_s=ARGS["interval"], record=ARGS["record"],
                            overrides=ARGS["overrides"])
    emit({"runs": runs, "components": components, "reason": result.reason,
          **{n: result.table[n].tolist() for n in result.table.dtype.names}})
"""


#: The "gust" run of the turbulence systems, shortened: the gust at 150-250 m of flown distance.
GUST_STOP_S = 0.5
GUST_OVERRIDES = {"Wind.gust_start": 150.0, "Wind.gust_length": 100.0}
GUST_RECORD = (["FlexibleVehicle." + n for n in ("alpha", "beta", "airspeed")]
               + ["Wind." + n for n in ("wind_down", "turbulence_w")])


def gust_cosimulation(ssp):
    """The "gust" run of a turbulence system through flexcosim, recorded every 10 ms, with the
    checks both kinds of FMU share (the runs the system names, the whole flight)."""
    cosim = snippet(RUN, ssp=str(ssp), run="gust", stop=GUST_STOP_S, interval=0.01, record=GUST_RECORD,
                    overrides=GUST_OVERRIDES)
    assert cosim["runs"] == ["moderate", "severe", "gust"]
    assert cosim["reason"] == "reached the end time 0.5 s"
    return cosim


def gust_scenario():
    """Scenario A with the gust of :data:`GUST_OVERRIDES` (15 m/s, the system's amplitude)."""
    from dataclasses import replace

    return replace(scenario_a(), gust_amplitude_m_s=15.0, gust_length_m=100.0, gust_start_m=150.0)


def test_ssp_gust_run_is_the_monolithic_gust_flight(fmu_provider):
    """build/VehicleA_turbulence.ssp, run "gust" (15 m/s vertical; here d_m = 100 m from 150 m of
    flown distance, to keep the flight short):
    flexcosim's Gauss-Seidel through vehicle, motor/atmosphere and Wind is the monolithic
    simulation of the same gust in input-hold mode (the same exchange: the Wind FMU has no
    direct feedthrough, the vehicle gets the wind of t_n and the Wind the vehicle's airspeed
    and angles of t_n), bit for bit."""
    ssp = fmu_provider.ssp_path("VehicleA_turbulence")
    cosim = gust_cosimulation(ssp)
    assert cosim["components"] == ["FlexibleVehicle", "ThrustAtmosphere", "Wind"]
    gusty = gust_scenario()
    model = scenario_model(gusty)  # one modal analysis for both runs (the same vehicle and options)
    reference = simulate(gusty, stop_s=GUST_STOP_S, input_hold_s=1e-3, output_interval_s=0.01, model=model).table
    assert np.max(reference["turbulence_w"]) == pytest.approx(15.0, rel=1e-2)  # sampled every 10 m
    calm = simulate(scenario_a(), stop_s=GUST_STOP_S, input_hold_s=1e-3, output_interval_s=0.01, model=model).table
    excursion = np.max(np.abs(reference["alpha"] - calm["alpha"]))
    assert excursion > math.radians(0.3)  # the gust moves alpha
    for name in ("turbulence_w", "wind_down", "alpha", "beta", "airspeed"):
        np.testing.assert_array_equal(np.asarray(cosim[name]), reference[name], err_msg=name)


def test_standalone_ssp_gust_run_is_the_monolithic_gust_flight(standalone_provider):
    """VehicleA_turbulence_standalone.ssp (the three C FMUs, no Python), run "gust" as above:
    the monolithic simulation of the same gust on the C runtime (the same C vehicle and wind.c;
    no randomness in a gust), every recorded value within 1e-9 of its column's scale; the
    "moderate" run flies a field of its own (the standalone Wind's generator) of the right size."""
    ssp = standalone_provider.ssp_path("VehicleA_turbulence")
    cosim = gust_cosimulation(ssp)
    gusty = gust_scenario()
    reference = simulate(gusty, stop_s=GUST_STOP_S, input_hold_s=1e-3, output_interval_s=0.01, runtime="c").table
    for name in ("turbulence_w", "wind_down", "alpha", "beta", "airspeed"):
        scale = float(np.max(np.abs(reference[name])))
        assert float(np.max(np.abs(np.asarray(cosim[name]) - reference[name]))) <= 1e-9 * scale, name
    moderate = snippet(RUN, ssp=str(ssp), run="moderate", stop=0.2, interval=0.001, record=["Wind.turbulence_w"],
                       overrides={})
    w = np.asarray(moderate["turbulence_w"])
    assert np.all(np.isfinite(w)) and 0.01 < np.max(np.abs(w)) < 20.0 and np.ptp(w) > 0.0


VEHICLE = """
    driver = FmuDriver(ARGS["fmu"], "vehicle")
    driver.initialize(0.0, parameters={"flight_path_angle0": 0.1, "heading0": 0.3, "n_elements": 40})
    rows = [driver.get_many(ARGS["outputs"])]
    driver.set("wind_down", 20.0)   # no feedthrough: the path angles are those of the inertial velocity
    rows.append(driver.get_many(ARGS["outputs"]))
    emit(rows)
    driver.close()
"""


def test_vehicle_path_angle_outputs(fmu_provider):
    from flexvehicle.turbulence import velocity_angles

    names = ["flight_path_angle", "heading", "v_north", "v_east", "v_down", "alpha"]
    rows = snippet(VEHICLE, fmu=str(fmu_provider.path("FlexibleVehicle")), outputs=names)
    for row in rows:
        assert (row["flight_path_angle"], row["heading"]) == pytest.approx((0.1, 0.3), abs=1e-12)
        assert (row["flight_path_angle"], row["heading"]) == velocity_angles(row["v_north"], row["v_east"], row["v_down"])
    assert rows[1]["alpha"] != rows[0]["alpha"]  # the wind input acts on the air data


def test_flexcosim_run_of_the_turbulence_system_plots_the_flight(standalone_provider, tmp_path):
    """`flexcosim run` of a turbulence system: the vehicle's altitude feeds ThrustAtmosphere and
    Wind, so it is recorded as two columns ThrustAtmosphere.altitude, Wind.altitude; the flight
    plots take it from there (they asked for a plain "altitude" column and failed)."""
    import subprocess
    import sys

    ssp = standalone_provider.ssp_path("VehicleA_turbulence")
    out = tmp_path / "out"
    completed = subprocess.run([sys.executable, "-m", "flexcosim", "run", str(ssp), "--run", "gust", "--stop", "0.05",
                                "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, completed.stderr[-3000:]
    assert (out / "altitude_mach.png").is_file() and (out / "gust.csv").is_file()
    header = (out / "gust.csv").read_text().splitlines()[0]
    assert "ThrustAtmosphere.altitude" in header and "Wind.altitude" in header
