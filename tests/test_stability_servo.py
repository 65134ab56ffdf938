"""Closed-loop aeroservoelastic analysis against SPEC section 10's reference figures and the co-simulation's delays."""

import math

import numpy as np
import pytest

from flexvehicle import autopilot as ap
from flexvehicle.dynamics import ModelOptions, build_model
from flexvehicle.errors import InputError
from flexvehicle.stability import analysis_options, servo

# SPEC section 10 (independent prototype; Mach 3.0, 1000 m, 90 kN, speed held, 3 + 3 bending modes,
# 1 torsion mode, pitch loop, T = 1 ms, 30 Hz actuator). Values: (station, notch) -> (K without
# delay, K with a one-sample delay). The figures are rounded to three digits (<= 0.45 %) and the
# prototype differs in its finite-difference Jacobian; 1 % is the tolerance (6 modes or 400
# elements move them by up to 4 %, so the tolerance still tests the loop, not the discretization).
REFERENCE = {(1.0, 0.0): (0.124, 0.165), (5.2, 0.0): (1.15, 0.94), (1.0, 25.85): (0.354, 0.263)}
REFERENCE_MODE1_HZ = (23.6, 22.6)


@pytest.fixture(scope="module")
def model90():
    return build_model(None, None, analysis_options(ModelOptions(), 90.0e3))


@pytest.fixture(scope="module")
def plant90(model90):
    return servo.vehicle_plant(model90, servo.reference_point(3.0, 1000.0, 90.0e3), 1.0)


def kcrit(plant, station=1.0, notch=0.0, communication_step_s=0.0, delay=0, **changes):
    params = ap.AutopilotParameters(notch_frequency_hz=notch, **changes)
    return servo.critical_gain(servo.ServoLoop(plant.with_imu_station(station), params, "pitch",
                                               communication_step_s, delay))


@pytest.mark.parametrize("station, notch", list(REFERENCE))
def test_critical_gain_against_the_reference_figures(plant90, station, notch):
    without, with_delay = REFERENCE[(station, notch)]
    assert kcrit(plant90, station, notch).rate_gain_s == pytest.approx(without, rel=0.01)
    assert kcrit(plant90, station, notch, delay=1).rate_gain_s == pytest.approx(with_delay, rel=0.01)


def test_bending_mode_1_goes_unstable_near_the_reference_frequencies(plant90):
    for delay, frequency in zip((0, 1), REFERENCE_MODE1_HZ):
        critical = kcrit(plant90, 1.0, delay=delay)
        assert critical.mode == "bending 1"
        assert critical.plane == "pitch"
        # 0.05 Hz: the reference's rounding; well away from the in-vacuo 25.85 Hz.
        assert critical.frequency_hz == pytest.approx(frequency, abs=0.06)


def test_gyro_near_the_slope_node_raises_the_critical_gain_several_times(plant90):
    near_node = kcrit(plant90, 5.2).rate_gain_s
    forward = kcrit(plant90, 1.0).rate_gain_s
    assert near_node > 5.0 * forward
    # The mode-1 slope vanishes near 5.2 m (SPEC section 10).
    _, slopes = plant90.modal.bending_at([5.0, 5.4])
    assert slopes[0, 0] * slopes[0, 1] < 0.0


def test_thrust_changes_the_critical_gain_by_under_half_a_percent():
    model0 = build_model(None, None, analysis_options(ModelOptions(), 0.0))
    plant0 = servo.vehicle_plant(model0, servo.reference_point(3.0, 1000.0, 0.0), 1.0)
    model90 = build_model(None, None, analysis_options(ModelOptions(), 90.0e3), modal=model0.modal)
    plant90 = servo.vehicle_plant(model90, servo.reference_point(3.0, 1000.0, 90.0e3), 1.0)
    for station in (1.0, 5.2):
        k0, k90 = kcrit(plant0, station).rate_gain_s, kcrit(plant90, station).rate_gain_s
        assert k0 != k90  # the thrust terms are in the loop
        assert abs(k0 / k90 - 1.0) < 0.005


def emulate_cosimulation(plant, params, duration_s, internal_step_s=2.5e-4):
    """The co-simulation's exchange with the linear vehicle: each component steps from t_n with the
    inputs of t_n; the vehicle (RK4 inside its step) holds the fin positions the autopilot output at
    t_n; the autopilot (flexvehicle.autopilot.step) reads the gyro of t_n. Returns zeta_1(t_n)."""
    a, b, c = plant.a, plant.b, plant.c
    z = np.zeros(a.shape[0])
    z[plant.names.index("zeta_dot_1")] = 1e-3
    state, fins = ap.initial_state(), np.zeros(3)
    period = params.sample_period_s
    substeps = round(period / internal_step_s)
    h = period / substeps
    history = []
    for _ in range(round(duration_s / period)):
        gyro = c @ z
        state, outputs = ap.step(state, gyro, params, period)

        def f(x):
            return a @ x + b @ fins

        for _ in range(substeps):
            k1 = f(z)
            k2 = f(z + 0.5 * h * k1)
            k3 = f(z + 0.5 * h * k2)
            k4 = f(z + h * k3)
            z = z + h / 6.0 * (k1 + 2.0 * (k2 + k3) + k4)
        fins = outputs[:3]  # exchanged at t_{n+1}
        history.append(z[plant.names.index("zeta_1")])
    return np.abs(np.array(history))


def test_the_default_loop_has_exactly_the_cosimulation_delays(plant90):
    """Between the hold-model K_crit (0.1435) and the z^-1 one (0.165) the two models disagree on
    the sign of the growth; the emulated co-simulation follows the hold model's growth rate."""
    hold = kcrit(plant90, 1.0, communication_step_s=None).rate_gain_s
    computational = kcrit(plant90, 1.0, delay=1).rate_gain_s
    gain = 0.5 * (hold + computational)
    params = ap.AutopilotParameters(rate_gain_s=gain)
    predicted = {}
    for name, (step, delay) in {"hold": (None, 0), "z^-1": (0.0, 1), "continuous": (0.0, 0)}.items():
        loop = servo.ServoLoop(plant90, params, "pitch", step, delay)
        predicted[name] = math.log(loop.spectral_radius(gain)) / params.sample_period_s
    envelope = emulate_cosimulation(plant90, params, 3.0)
    growth = math.log(envelope[2500:3000].max() / envelope[1000:1500].max()) / 1.5
    assert predicted["hold"] > 0.2 and predicted["z^-1"] < -0.2
    assert growth == pytest.approx(predicted["hold"], rel=0.02)


def test_fine_fin_hold_tends_to_the_continuous_connection(plant90):
    continuous = kcrit(plant90, 1.0).rate_gain_s
    fine = kcrit(plant90, 1.0, communication_step_s=1e-3 / 64).rate_gain_s
    coarse = kcrit(plant90, 1.0, communication_step_s=1e-3).rate_gain_s
    assert fine == pytest.approx(continuous, rel=0.005)
    assert coarse > 1.1 * continuous  # the hold of a whole sample: a half-sample of lag


def test_critical_gain_agrees_with_the_mode_1_gain_margin(plant90):
    params = ap.AutopilotParameters(rate_gain_s=0.05)
    result = servo.analyse_loop(servo.ServoLoop(plant90, params, "pitch", None))
    band = result.modes[0]
    assert result.critical.mode == "bending 1"
    assert 0.05 * 10 ** (band.gain_margin_db / 20.0) == pytest.approx(result.critical.rate_gain_s, rel=1e-5)
    assert band.phase_crossover_hz == pytest.approx(result.critical.frequency_hz, abs=0.01)
    assert result.closed_loop_stable
    # The rigid rate loop at this gain does not reach |L| = 1: its margins are undefined.
    assert result.rigid.phase_margin_deg is None and result.rigid.crossover_hz is None
    # Beyond K_crit: unstable; below it: stable.
    loop = servo.ServoLoop(plant90, params, "pitch", None)
    assert loop.spectral_radius(0.7 * result.critical.rate_gain_s) < 1.0 < loop.spectral_radius(1.4 * result.critical.rate_gain_s)


def test_loop_response_matches_the_closed_loop_characteristic(plant90):
    """1 + L(z) vanishes at the closed-loop roots (pitch loop alone)."""
    params = ap.AutopilotParameters(rate_gain_s=0.1)
    loop = servo.ServoLoop(plant90, params, "pitch", None)
    roots = np.linalg.eigvals(loop.closed_loop_matrix(0.1))
    a, b, c = loop.open_loop(0.1)
    root = roots[np.argmax(np.abs(roots))]
    value = (c @ np.linalg.solve(root * np.eye(a.shape[0]) - a, b))[0, 0]
    assert abs(1.0 - value) < 1e-6  # G = 1 there, i.e. 1 + L = 0


def test_open_loop_roots_are_labelled(plant90):
    loop = servo.ServoLoop(plant90, ap.AutopilotParameters(notch_frequency_hz=25.85), "pitch", None)
    roots, labels = loop.open_loop_roots()
    assert labels.count("bending 1") == 4  # pitch and yaw, conjugate pairs
    assert labels.count("actuator") == 2 and labels.count("notch") == 2
    assert labels.count("torsion 1") == 2
    np.testing.assert_allclose(np.sort_complex(roots), np.sort_complex(np.linalg.eigvals(loop.closed_loop_matrix(0.0))),
                               atol=1e-9)


def test_gyro_matrix_is_the_vehicle_model_gyro(model90, plant90):
    """The analysis's gyro equals flexvehicle.dynamics' imu_rates at the model's station."""
    plant = servo.vehicle_plant(model90, plant90.point)  # the model's station (vehicle data, 2.5 m)
    assert plant.imu_station_m == pytest.approx(model90.imu_station_m)
    system = servo.SpeedHeldSystem(model90, plant90.point)
    rng = np.random.default_rng(3)
    z = rng.normal(size=system.size) * 1e-3 * system.scales
    x = system.full_state(z)
    np.testing.assert_allclose(plant.c @ z, model90.imu_rates(x), rtol=1e-12, atol=1e-15)


def test_fin_input_matrix_is_the_fin_force_with_its_arm(model90, plant90):
    point = plant90.point
    names = plant90.names
    force = point.dynamic_pressure_pa * model90.reference_area_m2 * 2.0  # qbar S CN_delta per rad
    arm = model90.fin_arm_m
    assert arm == pytest.approx(-4.327, abs=0.01)
    b = plant90.b[:, 0]
    assert b[names.index("q")] == pytest.approx(arm * force / model90.inertia_pitch_kg_m2, rel=1e-7)
    assert b[names.index("q")] < 0.0  # positive fin_pitch: nose down
    phi_fin = model90.modal.at_fin.phi
    mass = model90.modal.bending_generalized_mass_kg
    assert b[names.index("zeta_dot_1")] == pytest.approx(-force * phi_fin[0] / mass[0], rel=1e-7)


def test_station_sweep_peaks_near_the_slope_node(plant90):
    params = ap.AutopilotParameters(rate_gain_s=0.05)
    stations = np.linspace(4.6, 5.6, 11)
    sweep = servo.station_sweep(plant90, params, stations, communication_step_s=0.0)
    peak = stations[np.nanargmax(sweep["mode1_gain_margin_db"])]
    assert abs(peak - 5.2) <= 0.2
    # The mode-1 gain margin falls as |phi_1'| grows: 20 log10 of the slope ratio, about.
    assert np.all(np.isfinite(sweep["critical_rate_gain_s"]))


def test_scenario_a_critical_gain_helper():
    critical = servo.scenario_a_critical_gain(imu_station_m=1.0, communication_step_s=0.0)
    assert critical.rate_gain_s == pytest.approx(0.124, rel=0.01)
    assert critical.mode == "bending 1"


def test_bad_arguments(plant90):
    params = ap.AutopilotParameters()
    with pytest.raises(InputError, match="imu_station_m"):
        plant90.with_imu_station(12.0)
    with pytest.raises(InputError, match="communication_step_s"):
        servo.ServoLoop(plant90, params, "pitch", 3e-4)
    with pytest.raises(InputError, match="loops"):
        servo.ServoLoop(plant90, params, "yaw")
    with pytest.raises(InputError, match="command_delay_samples"):
        servo.ServoLoop(plant90, params, "pitch", None, -1)


def rigid_dampings(loop, gain):
    roots, labels = loop.track(gain, steps=40)
    s = np.log(roots[[label == "rigid" for label in labels]]) / loop.params.sample_period_s
    return [-x.real / abs(x) for x in sorted(s[s.imag > 0.01], key=abs)]


def test_short_period_damping_gains_against_the_reference(plant90):
    """SPEC section 10: short-period damping 0.5 needs K of about 0.085 s (pitch loop) to 0.103 s
    (both loops). The pitch-yaw cross-derivatives make two rigid oscillatory modes (1.5 and
    2.5 Hz); with the pitch loop the first reaches 0.5 at 0.085 s, with both loops both do at 0.103 s."""
    from scipy.optimize import brentq

    params = ap.AutopilotParameters()
    pitch = servo.ServoLoop(plant90, params, "pitch", 0.0)
    both = servo.ServoLoop(plant90, params, "pitch-yaw", 0.0)
    assert len(rigid_dampings(pitch, 0.0)) == 2
    k_pitch = brentq(lambda k: max(rigid_dampings(pitch, k)) - 0.5, 0.05, 0.12, xtol=1e-5)
    k_both = brentq(lambda k: min(rigid_dampings(both, k)) - 0.5, 0.05, 0.14, xtol=1e-5)
    assert k_pitch == pytest.approx(0.085, abs=0.001)
    assert k_both == pytest.approx(0.103, abs=0.001)


# ---------------------------------------------------------------------------------------------
# Margins through python-control (issue 18)
# ---------------------------------------------------------------------------------------------
def delayed_lag_margins(b: float, a: float, period: float):
    """Closed-form margins of L(z) = b / (z (z - a)): |L| = b / |z - a| on the unit circle.

    Phase crossover: Im(z^2 - a z) = sin(th) (2 cos(th) - a) = 0 at cos(th) = a / 2, where
    z^2 - a z = -1, so L = -b and the gain margin is -20 log10 b. Gain crossover: |z - a| = b,
    cos(th_c) = (1 + a^2 - b^2) / (2 a); the phase of L there is -th_c - arg(exp(j th_c) - a).
    """
    theta_p = math.acos(a / 2.0)
    theta_c = math.acos((1.0 + a * a - b * b) / (2.0 * a))
    phase = -theta_c - math.atan2(math.sin(theta_c), math.cos(theta_c) - a)
    distance = abs(math.degrees(phase) + 180.0)
    to_hz = 1.0 / (2.0 * math.pi * period)
    return -20.0 * math.log10(b), theta_p * to_hz, distance, theta_c * to_hz


def test_band_margins_of_a_hand_built_loop_match_the_closed_form():
    import control

    period, a, b = 1e-3, 0.9, 0.5
    system = control.tf([b], [1.0, -a, 0.0], dt=period)
    result = servo.band_margins(servo.loop_crossings(system), (0.0, 500.0), "rigid", "pitch", math.nan,
                                structural=False)
    gm, f_gm, pm, f_pm = delayed_lag_margins(b, a, period)
    assert result.gain_margin_db == pytest.approx(gm, abs=1e-4)           # 6.02 dB
    assert result.phase_crossover_hz == pytest.approx(f_gm, rel=1e-5)      # 188.5 Hz
    assert result.phase_margin_deg == pytest.approx(pm, abs=1e-3)
    assert result.crossover_hz == pytest.approx(f_pm, rel=1e-5)
    assert result.phase_margin_deg > 0.0


def one_mode_loop(period=1e-3, frequency_hz=25.0, damping=0.02, gain=0.3):
    """A hand-built one-mode loop: a pitch-rate gyro on a bending mode behind a lag and the hold,
    L(z) = g (z - 1) (1 - p) / (z (z - p) (z^2 - 2 r cos(w T) z + r^2)) with the pole pair of the
    mode (r = exp(-zeta w T)); written with numpy polynomials for an independent evaluation."""
    omega = 2.0 * math.pi * frequency_hz
    r, angle, p = math.exp(-damping * omega * period), omega * period * math.sqrt(1 - damping**2), 0.8
    numerator = gain * (1.0 - p) * np.array([1.0, -1.0])
    denominator = np.polymul([1.0, 0.0], np.polymul([1.0, -p], [1.0, -2.0 * r * math.cos(angle), r * r]))
    return numerator, denominator


def test_band_margins_of_a_one_mode_loop_match_an_independent_dense_evaluation():
    """Crossings found with numpy on a 2e5-point grid, refined by bisection on the polynomial
    ratio, against the python-control path of the analysis (state space, FRD, band)."""
    import control
    from scipy.optimize import brentq

    period = 1e-3
    numerator, denominator = one_mode_loop(period)

    def loop(f):
        z = np.exp(1j * 2 * math.pi * np.asarray(f) * period)
        return np.polyval(numerator, z) / np.polyval(denominator, z)

    f = np.linspace(0.01, 499.99, 200_001)
    values = loop(f)
    magnitude = np.log(np.abs(values))
    gain_crossings = [brentq(lambda x: math.log(abs(loop(x))), f[k], f[k + 1])
                      for k in np.nonzero(np.diff(np.sign(magnitude)))[0]]
    distances = [abs((math.degrees(np.angle(loop(x))) % 360.0) - 180.0) for x in gain_crossings]
    phase_crossings = [brentq(lambda x: loop(x).imag, f[k], f[k + 1])
                       for k in np.nonzero(np.diff(np.sign(values.imag)))[0] if values[k].real < 0]
    margins = [-20 * math.log10(abs(loop(x))) for x in phase_crossings]
    system = control.ss(control.tf(numerator, denominator, dt=period))
    band = servo.band_margins(servo.loop_crossings(system), (10.0, 60.0), "bending 1", "pitch", 25.0)
    k = int(np.argmin(distances))
    assert band.phase_margin_deg == pytest.approx(distances[k], abs=0.01)
    assert band.crossover_hz == pytest.approx(gain_crossings[k], abs=1e-3)
    k = int(np.argmin(np.abs(margins)))
    assert band.gain_margin_db == pytest.approx(margins[k], abs=0.01)
    assert band.stabilization == "phase"  # the mode's peak exceeds unity
    assert band.peak_gain_db > 0.0
    scale = 0.5 * 10 ** (-band.peak_gain_db / 20.0)  # the peak at -6 dB
    quiet = servo.band_margins(servo.loop_crossings(system * scale), (10.0, 60.0), "bending 1", "pitch", 25.0)
    assert quiet.stabilization == "gain" and quiet.phase_margin_deg is None
    assert quiet.peak_gain_db == pytest.approx(-6.02, abs=0.05)


@pytest.fixture(scope="module")
def plant0(model90):
    model0 = build_model(None, None, analysis_options(ModelOptions(), 0.0), modal=model90.modal)
    return servo.vehicle_plant(model0, servo.reference_point(3.0, 1000.0, 0.0), 1.0)


@pytest.mark.parametrize("station, gain, band, phase_margin_deg, crossover_hz", [
    (1.0, 0.05, 1, 43.8, 25.52),   # issue 18: reported -126.4 deg at 26.8 Hz, true 43 deg at 25.5 Hz
    (2.5, 0.10, 1, 18.7, 24.72),   # issue 18: true 18.5 deg at 24.7 Hz
])
def test_structural_phase_margins_are_the_issue_figures(plant0, station, gain, band, phase_margin_deg, crossover_hz):
    """CLI defaults (thrust 0, fin position held over the 1 ms sample)."""
    params = ap.AutopilotParameters(rate_gain_s=gain)
    result = servo.analyse_loop(servo.ServoLoop(plant0.with_imu_station(station), params))
    mode = result.modes[band - 1]
    assert result.closed_loop_stable
    assert mode.phase_margin_deg == pytest.approx(phase_margin_deg, abs=0.3)
    assert mode.crossover_hz == pytest.approx(crossover_hz, abs=0.05)
    assert mode.stabilization == "phase"
    # the phase of L at the crossover is -180 deg +- the margin (python-control's value, exact L)
    exact = complex(servo.ServoLoop(plant0.with_imu_station(station), params).loop_response(mode.crossover_hz, gain)[0])
    assert abs(exact) == pytest.approx(1.0, abs=1e-3)  # the FRD spline: 0.01 dB
    assert abs(math.degrees(np.angle(-exact))) == pytest.approx(mode.phase_margin_deg, abs=0.05)


def test_rigid_margins_come_from_the_rigid_only_loop(plant0):
    """Issue 18: at 2.5 m, K = 0.1 s the rigid phase margin is about 106 deg (full loop: 105.7 deg
    at 3.14 Hz; rigid-only loop 105.2 deg at 3.44 Hz) and the rigid loop's phase crossover lies
    near 27 Hz, beyond half the mode-1 frequency; with a notch it moves to 15.7 Hz."""
    params = ap.AutopilotParameters(rate_gain_s=0.1)
    loop = servo.ServoLoop(plant0.with_imu_station(2.5), params)
    result = servo.analyse_loop(loop)
    rigid = result.rigid
    assert rigid.phase_margin_deg == pytest.approx(106.0, abs=1.5)
    assert rigid.crossover_hz == pytest.approx(3.44, abs=0.05)
    assert rigid.gain_margin_db is not None and rigid.phase_crossover_hz == pytest.approx(27.0, abs=0.3)
    # The rigid-only loop's gain margin is the gain at which its own closed loop goes unstable.
    rigid_loop = loop.rigid_only()
    limit = 0.1 * 10 ** (rigid.gain_margin_db / 20.0)
    assert rigid_loop.spectral_radius(0.99 * limit) < 1.0 < rigid_loop.spectral_radius(1.01 * limit)
    # The full loop's lowest-frequency crossings agree with the rigid-only loop.
    full = servo.loop_crossings(loop.loop_system(0.1), disk=False)
    low = full.gain_crossovers_hz < 10.0
    assert np.min(np.abs(full.gain_crossover_phase_deg[low])) == pytest.approx(rigid.phase_margin_deg, abs=1.0)
    notch = servo.analyse_loop(servo.ServoLoop(plant0, ap.AutopilotParameters(rate_gain_s=0.2,
                                                                             notch_frequency_hz=25.85)))
    assert notch.rigid.phase_crossover_hz == pytest.approx(15.66, abs=0.05)


def test_disk_margins_are_inside_the_classical_ones(plant0):
    result = servo.analyse_loop(servo.ServoLoop(plant0, ap.AutopilotParameters(rate_gain_s=0.05)))
    for band in [result.rigid, *result.modes]:
        if band.gain_margin_db is not None and band.gain_margin_db > 0:
            assert band.disk_gain_margin_db <= band.gain_margin_db + 1e-6, band.name
        if band.phase_margin_deg is not None:
            assert band.disk_phase_margin_deg <= band.phase_margin_deg + 1e-6, band.name


# ---------------------------------------------------------------------------------------------
# The stable window and the outer attitude loop (issue 18)
# ---------------------------------------------------------------------------------------------
SCHEDULE = dict(schedule_pressure_pa=(4e5, 6e5, 8e5, 1e6), attitude_gain=(0.5, 1.0, 2.0, 3.0))


@pytest.fixture(scope="module")
def burnout_plant(model90):
    """Scenario A at t = 4 s (rigid flight): Mach 3.672, 856.5 kPa, 920 m, thrust just off; gyro 2.5 m."""
    from flexvehicle.stability.operating_point import OperatingPoint

    model0 = build_model(None, None, analysis_options(ModelOptions(), 0.0), modal=model90.modal)
    return servo.vehicle_plant(model0, OperatingPoint(3.672, 856.5e3, 0.0, 920.5), 2.5)


def test_window_is_zero_to_k_crit_where_the_open_loop_is_stable(plant90):
    loop = servo.ServoLoop(plant90, ap.AutopilotParameters())
    window = servo.stable_window(loop)
    assert window.k_min_s == 0.0 and window.lower_mode == "none"
    assert window.k_max_s == pytest.approx(servo.critical_gain(loop).rate_gain_s, rel=1e-9)
    assert window.upper_mode == "bending 1" and window.contains(0.1) and not window.contains(0.2)


def test_rate_feedback_cannot_hold_the_burnout_point_the_attitude_loop_can(burnout_plant):
    """Pure rate feedback: no stable K at all (the rigid divergence root needs K above the gain
    at which bending 1 goes unstable). The outer attitude loop at its scheduled gain (2.28 at
    856.5 kPa) opens a window [0, 0.14 s] that contains K = 0.05 s; its ends are checked on the
    closed-loop spectral radius."""
    rate_only = servo.stable_window(servo.ServoLoop(burnout_plant, ap.AutopilotParameters()))
    assert rate_only.empty
    params = ap.AutopilotParameters(rate_gain_s=0.05, **SCHEDULE)
    loop = servo.ServoLoop(burnout_plant, params)
    assert loop.attitude_gain == pytest.approx(2.0 + (856.5e3 - 8e5) / 2e5, rel=1e-12)
    window = servo.stable_window(loop)
    assert window.k_min_s == 0.0 and window.contains(0.05)
    assert window.k_max_s == pytest.approx(0.143, abs=0.01) and window.upper_mode == "bending 1"
    assert loop.spectral_radius(0.99 * window.k_max_s) < 1.0 < loop.spectral_radius(1.01 * window.k_max_s)
    roots, labels = loop.open_loop_roots()
    assert labels.count("attitude") == 1  # the pitch integrator (pitch loop alone)
    result = servo.analyse_loop(loop, with_critical=False)
    assert result.closed_loop_stable and result.rigid.gain_margin_db > 6.0
