"""build/VehicleA_autopilot.ssp: the closed loop of vehicle, atmosphere and autopilot (SPEC section 10).

Three FMUs co-simulated by flexcosim (in subprocesses, tests/fmu_support.py): the system and its
named runs, Gauss-Seidel against the monolithic closed-loop simulation, libcosim against
flexcosim's Jacobi algorithm, and the nonlinear check of the linear critical gain (0.7 K_crit
decays, 1.4 K_crit grows, envelope of zeta_1 over successive windows).
"""

import math
import textwrap

import numpy as np
import pytest

from flexvehicle import autopilot
from flexvehicle.closed_loop import oscillation_envelope
from flexvehicle.dynamics import ModelOptions
from flexvehicle.simulate import scenario_a, simulate
from fmu_support import run_snippet


def snippet(code: str, **args):
    return run_snippet(textwrap.dedent(code), args, timeout=600)


@pytest.fixture(scope="module")
def ssp(fmu_provider):
    return fmu_provider.ssp_path("VehicleA_autopilot")


def test_the_closed_loop_system_and_its_runs(ssp):
    from flexcosim.ssp import read_system

    with read_system(ssp) as system:
        assert list(system.components) == ["FlexibleVehicle", "ThrustAtmosphere", "Autopilot"]
        links = {(c.source_component, c.source_variable, c.target_component, c.target_variable)
                 for c in system.connections}
        assert len(links) == 11  # the Autopilot's dynamic_pressure input stays unconnected (issue 18)
        for name in ("imu_p", "imu_q", "imu_r"):
            assert ("FlexibleVehicle", name, "Autopilot", name) in links
        for name in ("fin_pitch", "fin_yaw", "fin_roll"):
            assert ("Autopilot", name, "FlexibleVehicle", name) in links
        assert list(system.runs) == ["nominal", "forward_gyro", "forward_gyro_notch"]
        expected = {None: (5.2, 0.1, 0.0), "nominal": (5.2, 0.1, 0.0), "forward_gyro": (1.0, 0.2, 0.0),
                    "forward_gyro_notch": (1.0, 0.2, 25.85)}
        for run, (station, gain, notch) in expected.items():
            parameters = system.parameters(run)
            vehicle, pilot = parameters["FlexibleVehicle"], parameters["Autopilot"]
            assert (vehicle["imu_station"], pilot["rate_gain"], pilot["notch_frequency"]) == (station, gain, notch)
            assert vehicle["elastic"] is True and vehicle["alpha0"] == pytest.approx(math.radians(1.0))
            assert pilot["sample_period"] == 1e-3 and pilot["actuator_frequency"] == 30.0
        assert system.step_s == 1e-3 and system.stop_time_s == 10.0


RUN = """
    from flexcosim.ssp import read_system
    from flexcosim.runner import run_system
    results = {}
    with read_system(ARGS["ssp"]) as system:
        for label, (run, algorithm, overrides) in ARGS["cases"].items():
            result = run_system(system, run, stop_s=ARGS["stop"], step_s=1e-3, algorithm=algorithm,
                                output_interval_s=ARGS["interval"], overrides=overrides,
                                record=ARGS["record"])
            results[label] = {"reason": result.reason, "retries": len(result.retries),
                              **{n: result.table[n].tolist() for n in result.table.dtype.names}}
    emit(results)
"""

RECORD = ["FlexibleVehicle." + n for n in ("alpha", "beta", "q", "r", "zeta_1", "eta_1", "imu_q", "altitude")] + \
    ["Autopilot." + n for n in ("fin_pitch", "fin_yaw", "fin_roll", "fin_pitch_command")]


#: Flight time of the short flexcosim runs below [s].
SHORT_STOP_S = 0.3


@pytest.fixture(scope="module")
def short_runs(ssp):
    """The 0.3 s runs two tests below read, in one subprocess: run "forward_gyro" with
    Gauss-Seidel, and the system's default run with Jacobi and with Gauss-Seidel (record:
    :data:`RECORD`, which holds every column both tests read; recording does not change a run)."""
    return snippet(RUN, ssp=str(ssp), stop=SHORT_STOP_S, interval=0.01, record=RECORD,
                   cases={"forward": ["forward_gyro", "gauss-seidel", {}], "jacobi": [None, "jacobi", {}],
                          "gauss-seidel": [None, "gauss-seidel", {}]})


def test_gauss_seidel_is_the_monolithic_closed_loop_run(short_runs):
    """flexcosim's Gauss-Seidel through the three FMUs is the monolithic closed-loop simulation
    in input-hold mode (same exchange: fin positions of t_n held by the vehicle, gyro of t_n to
    the autopilot), to round-off."""
    stop = SHORT_STOP_S
    cosim = short_runs["forward"]
    assert cosim["reason"] == "reached the end time 0.3 s" and cosim["retries"] == 0
    params = autopilot.AutopilotParameters(rate_gain_s=0.2, roll_gain_s=0.05)
    reference = simulate(scenario_a(), ModelOptions(imu_station_m=1.0), stop_s=stop, input_hold_s=1e-3,
                         output_interval_s=0.01, autopilot=params).table
    np.testing.assert_allclose(cosim["time"], reference["time"], rtol=0, atol=1e-12)
    for name in ("alpha", "beta", "q", "r", "zeta_1", "eta_1", "imu_q", "fin_pitch", "fin_yaw", "fin_roll",
                 "fin_pitch_command"):
        scale = float(np.max(np.abs(reference[name])))
        assert scale > 0.0, name
        assert float(np.max(np.abs(np.asarray(cosim[name]) - reference[name]))) <= 1e-9 * scale, name
    # the loop acts: the fins move, and the gyro at 1 m sees bending (imu_q differs from q)
    assert np.max(np.abs(reference["fin_pitch"])) > math.radians(0.1)
    assert np.max(np.abs(reference["imu_q"] - reference["q"])) > 1e-3


LIBCOSIM = """
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(ARGS["ssp"], step_size=int(1e6))   # 1 ms in ns
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    execution.simulate_until(target_time=int(ARGS["stop"] * 1e9))
    values = {}
    for component, names in ARGS["outputs"].items():
        references = {v.name.decode(): v.reference for v in execution.slave_variables(index[component])}
        read = observer.last_real_values(index[component], [references[n] for n in names])
        values.update({f"{component}.{n}": v for n, v in zip(names, read)})
    emit({"values": values, "components": sorted(index)})
"""


def test_the_three_fmu_ssp_runs_in_libcosim_like_flexcosim_jacobi(ssp, short_runs):
    stop = SHORT_STOP_S
    outputs = {"FlexibleVehicle": ["alpha", "q", "zeta_1", "eta_1", "imu_q", "imu_station"],
               "Autopilot": ["fin_pitch", "fin_yaw", "fin_pitch_command", "rate_gain"]}
    libcosim = snippet(LIBCOSIM, ssp=str(ssp), stop=stop, outputs=outputs)
    record = [f"{c}.{n}" for c, names in outputs.items() for n in names if n not in ("imu_station", "rate_gain")]
    assert set(record) <= set(RECORD)
    flexcosim = short_runs                 # its "jacobi" and "gauss-seidel" runs, to SHORT_STOP_S
    assert libcosim["components"] == ["Autopilot", "FlexibleVehicle", "ThrustAtmosphere"]
    values = libcosim["values"]
    assert values["FlexibleVehicle.imu_station"] == 5.2 and values["Autopilot.rate_gain"] == 0.1  # bindings
    for reference in record:
        name = reference.split(".")[1]
        jacobi = flexcosim["jacobi"][name][-1]
        assert values[reference] == pytest.approx(jacobi, rel=1e-9, abs=1e-14), reference
        gauss_seidel = flexcosim["gauss-seidel"][name][-1]
        if name in ("alpha", "q", "zeta_1"):  # the comparison tells the orderings apart
            assert abs(jacobi - gauss_seidel) > 1e3 * abs(values[reference] - jacobi), reference
    assert values["Autopilot.fin_pitch"] != 0.0


@pytest.fixture(scope="module")
def critical_gain():
    """The linear K_crit of the pitch loop at scenario A's t = 0 (gyro at 1.0 m, co-simulation delays)."""
    from flexvehicle.stability.servo import scenario_a_critical_gain

    result = scenario_a_critical_gain(imu_station_m=1.0)
    assert result.mode == "bending 1"
    return result.rate_gain_s


def linear_growth_rate(rate_gain_s: float) -> float:
    """ln(spectral radius) / T of the linear loop at scenario A's t = 0 (gyro at 1 m) [1/s]."""
    from flexvehicle.dynamics import build_model
    from flexvehicle.stability import analysis_options, servo

    point = servo.reference_point(3.0, 1000.0, 90.0e3)
    model = build_model(None, None, analysis_options(ModelOptions(), 90.0e3))
    loop = servo.ServoLoop(servo.vehicle_plant(model, point, 1.0), autopilot.AutopilotParameters())
    return math.log(loop.spectral_radius(rate_gain_s)) / 1e-3


def test_linear_critical_gain_agrees_with_the_nonlinear_cosimulation(ssp, critical_gain):
    """Through the FMUs: 0.7 K_crit lets the mode-1 oscillation decay, 1.4 K_crit makes it grow.

    Scenario A at t = 0 (thrust on) with a small initial angle of attack (0.05 deg), so that the
    oscillation stays small and linear until it has shown its trend; envelope of zeta_1 over
    successive 0.1 s windows."""
    start = {"FlexibleVehicle.alpha0": math.radians(0.05), "FlexibleVehicle.beta0": 0.0,
             "Autopilot.roll_gain": 0.0}
    cases = {f"{factor}": ["forward_gyro", "gauss-seidel", {**start, "Autopilot.rate_gain": factor * critical_gain}]
             for factor in (0.7, 1.4)}
    runs = snippet(RUN, ssp=str(ssp), stop=0.6, interval=1e-3, record=["FlexibleVehicle.zeta_1",
                                                                        "Autopilot.fin_pitch"], cases=cases)
    decaying = oscillation_envelope(runs["0.7"]["time"], runs["0.7"]["zeta_1"], 0.1)[1]
    growing = oscillation_envelope(runs["1.4"]["time"], runs["1.4"]["zeta_1"], 0.1)[1]
    assert np.all(np.diff(decaying) < 0.0), decaying           # decays window after window
    assert decaying[-1] < 0.5 * decaying[0], decaying
    assert np.all(np.diff(growing) > 0.0), growing             # grows window after window
    assert growing[-1] > 5.0 * growing[0], growing             # measured: x 9.8 in 0.5 s
    assert max(np.abs(runs["1.4"]["fin_pitch"])) > 5.0 * max(np.abs(runs["0.7"]["fin_pitch"]))
    # The exponential fit of the envelope estimates the linear closed-loop eigenvalue's real part
    # (issue 18: -2.31 /s at 0.7 K_crit, +3.99 /s at 1.4 K_crit).
    from flexvehicle.closed_loop import growth_of
    for factor, verdict in (("0.7", "decayed"), ("1.4", "grew")):
        growth = growth_of(runs[factor]["time"], runs[factor]["zeta_1"])
        predicted = linear_growth_rate(float(factor) * critical_gain)
        assert growth["verdict"] == verdict
        # measured +4.56 against +3.99 /s at 1.4 K_crit: the 0.4 s fit of this short run
        # still holds the decaying start-up ring of the other roots (the old estimate said +1.0 /s)
        assert growth["growth_rate"] == pytest.approx(predicted, rel=0.15), (factor, predicted)


def test_flexcosim_run_reports_which_bending_mode_grew(ssp, tmp_path, shared_results):
    """``flexcosim run build/VehicleA_autopilot.ssp``: per run whether a bending mode grew, the
    closed-loop plots, and a one-line error for an unknown run."""
    import json

    from cli_support import run_cli
    from shared_results import closed_loop_run

    # `--run nominal --run forward_gyro --stop 1 --json`, the run test_example_fmpy.py and
    # test_native_host.py compare with (tests/shared_results.py): read, never written
    completed, out = closed_loop_run(shared_results, ssp)
    assert completed.returncode == 0, completed.stderr
    runs = json.loads(completed.stdout)["runs"]
    assert list(runs) == ["nominal", "forward_gyro"]
    nominal, forward = runs["nominal"]["bending_growth"], runs["forward_gyro"]["bending_growth"]
    assert nominal["any_grew"] is False and nominal["coordinates"]["zeta_1"]["growth_rate"] < 0.0
    assert nominal["coordinates"]["zeta_1"]["verdict"] == "decayed"
    # K = 0.2 s > K_crit at 1 m: the mode reaches the fin-rate limit cycle at once and keeps it
    assert forward["coordinates"]["zeta_1"]["verdict"] in ("grew", "sustained")
    assert forward["all_decayed"] is False
    assert forward["coordinates"]["zeta_1"]["final"] > 3.0 * nominal["coordinates"]["zeta_1"]["final"]
    for name in ("closed_loop_nominal.png", "closed_loop_forward_gyro.png", "bending_envelope.png",
                 "nominal.csv", "forward_gyro.csv", "fig11_alpha.png", "summary.json"):
        assert (out / name).stat().st_size > 0, name
    header = (out / "forward_gyro.csv").read_text(encoding="utf-8").splitlines()[0]
    for column in ("fin_pitch [rad]", "imu_q [rad/s]", "zeta_1 [m]", "fin_pitch_command [rad]"):
        assert column in header, column
    # refused before an FMU is loaded: in this process (tests/cli_support.py)
    bad = run_cli("flexcosim", "run", ssp, "--run", "nope", "--stop", 0.1, "--out", tmp_path / "bad",
                  cwd=tmp_path)
    assert bad.returncode == 2 and "no run 'nope'" in bad.stderr and not (tmp_path / "bad").exists()


MULTISINE = """
    import math
    import numpy as np
    from flexcosim.ssp import read_system
    from flexcosim.runner import run_system
    from flexvehicle import loop_measurement
    d = loop_measurement.multisine(np.arange(1.0, 41.0), math.radians(ARGS["amplitude_deg"]))
    with read_system(ARGS["ssp"]) as system:
        result = run_system(system, None, stop_s=ARGS["stop"], step_s=1e-3, output_interval_s=1e-3,
                            overrides=ARGS["overrides"], signals={"Autopilot.fin_pitch_injection": d},
                            alpha_limit_deg=None, record=["Autopilot.fin_pitch_command", "FlexibleVehicle.mach",
                            "FlexibleVehicle.dynamic_pressure", "FlexibleVehicle.altitude", "ThrustAtmosphere.thrust"])
    emit({"reason": result.reason, **{n: result.table[n].tolist() for n in result.table.dtype.names}})
"""


def test_measured_loop_transfer_matches_the_computed_one(ssp):
    """Issue 18: a multisine (1 to 40 Hz, 1 Hz apart, 0.05 deg each, Schroeder phases) at the pitch
    actuator input of the co-simulation through the three FMUs; gyro at 1 m, K = 0.05 s, the
    thrust about the drag (thrust_scale 0.27: Mach 3.000 -> 3.002 over the run), alpha0 = 0. The
    loop transfer -C / (C + D) over the second 1-s period against the linear analysis at the
    run's mean Mach, dynamic pressure, altitude and thrust, with the loops the FMU closes (pitch
    and yaw). Measured: within 0.2 dB and 0.5 deg."""
    from flexvehicle import loop_measurement
    from flexvehicle.dynamics import build_model
    from flexvehicle.stability import analysis_options, servo
    from flexvehicle.stability.operating_point import OperatingPoint

    overrides = {"FlexibleVehicle.imu_station": 1.0, "Autopilot.rate_gain": 0.05, "Autopilot.roll_gain": 0.0,
                 "FlexibleVehicle.alpha0": 0.0, "FlexibleVehicle.beta0": 0.0, "ThrustAtmosphere.thrust_scale": 0.27}
    run = snippet(MULTISINE, ssp=str(ssp), stop=2.0, amplitude_deg=0.05, overrides=overrides)
    assert run["reason"] == "reached the end time 2 s"
    t = np.asarray(run["time"])
    frequencies = np.arange(1.0, 41.0)
    injection = loop_measurement.multisine(frequencies, math.radians(0.05))
    measured = loop_measurement.estimate_loop_transfer(t, run["fin_pitch_command"], injection(t - 1e-3),
                                                       frequencies, 1.0, 1.0)
    window = t >= 1.0
    point = OperatingPoint(*(float(np.mean(np.asarray(run[name])[window]))
                             for name in ("mach", "dynamic_pressure", "thrust", "altitude")))
    assert abs(point.mach - 3.0) < 0.01
    model = build_model(None, None, analysis_options(ModelOptions(), point.thrust_n))
    loop = servo.ServoLoop(servo.vehicle_plant(model, point, 1.0), autopilot.AutopilotParameters(rate_gain_s=0.05),
                           "pitch-yaw")
    computed = loop.loop_response(frequencies, 0.05)
    gain_db = 20 * np.log10(np.abs(measured) / np.abs(computed))
    phase_deg = np.degrees(np.angle(measured / computed))
    assert np.max(np.abs(gain_db)) < 1.0, gain_db
    assert np.max(np.abs(phase_deg)) < 5.0, phase_deg
    assert np.max(np.abs(gain_db)) < 0.3 and np.max(np.abs(phase_deg)) < 1.0  # what it measures
    # the pitch loop alone is not what the FMU closes: 4 dB off near the coupled rigid modes
    pitch_only = servo.ServoLoop(loop.plant, loop.params, "pitch").loop_response(frequencies, 0.05)
    assert np.max(np.abs(20 * np.log10(np.abs(measured) / np.abs(pitch_only)))) > 2.0


SIGNAL_COPY = """
    from flexcosim.ssp import read_system
    from flexcosim.runner import run_system
    with read_system(ARGS["ssp"]) as system:
        result = run_system(system, None, stop_s=0.05, step_s=1e-3, output_interval_s=1e-3,
                            overrides=ARGS["overrides"], record=ARGS["record"],
                            signals={"Autopilot.dynamic_pressure": "FlexibleVehicle.dynamic_pressure"})
    emit({n: result.table[n].tolist() for n in result.table.dtype.names})
"""


def test_the_schedule_reads_the_vehicle_dynamic_pressure_through_a_signal_copy(ssp):
    """run_system(signals={"Autopilot.dynamic_pressure": "FlexibleVehicle.dynamic_pressure"})
    feeds the attitude-gain schedule; the loop then flies the outer-loop law (a fin command that
    differs from the rate law's)."""
    schedule = {"Autopilot.schedule_pressure_1": 4e5, "Autopilot.schedule_pressure_2": 6e5,
                "Autopilot.schedule_pressure_3": 8e5, "Autopilot.schedule_pressure_4": 1e6,
                "Autopilot.attitude_gain_1": 0.5, "Autopilot.attitude_gain_2": 1.0,
                "Autopilot.attitude_gain_3": 2.0, "Autopilot.attitude_gain_4": 3.0}
    record = ["FlexibleVehicle.dynamic_pressure", "Autopilot.dynamic_pressure", "Autopilot.fin_pitch_command",
              "FlexibleVehicle.imu_q"]
    run = snippet(SIGNAL_COPY, ssp=str(ssp), overrides=schedule, record=record)
    np.testing.assert_array_equal(run["Autopilot.dynamic_pressure"], run["FlexibleVehicle.dynamic_pressure"])
    assert min(run["Autopilot.dynamic_pressure"]) > 5e5
    # K q plus the attitude term: the command is not the rate law's 0.1 q_imu (nominal run: K = 0.1 s)
    rate_law = 0.1 * np.asarray(run["imu_q"])
    assert np.max(np.abs(np.asarray(run["fin_pitch_command"][2:]) - rate_law[1:-1])) > 1e-5
