"""Discrete rate-damping autopilot with notch filter and fin actuator (SPEC section 10).

Pure code, no FMI: the Autopilot FMU, the monolithic closed-loop simulator and the linear
aeroservoelastic analysis (:mod:`flexvehicle.stability.servo`) all use this module.

Control law
-----------
At the sample instants ``t_k = k T`` (``T`` = ``sample_period_s``) the autopilot reads the gyro
rates at the IMU station and computes the fin commands (SPEC section 10)::

    fin_pitch_command = K  q_f        q_f = N(z) q_imu   (optional notch)
    fin_yaw_command   = K  r_f        r_f = N(z) r_imu
    fin_roll_command  = -K_p p_imu

with ``K`` = ``rate_gain_s`` and ``K_p`` = ``roll_gain_s``. Signs: positive ``fin_pitch``
pitches the nose down, so ``+K q`` damps the pitch rate; positive ``fin_yaw`` yaws the nose
left, so ``+K r`` damps the yaw rate; positive ``fin_roll`` rolls right, hence ``-K_p p``.
The commands are held over the sample period (zero-order hold) and the computation takes no
time (the command computed from the sample at ``t_k`` acts from ``t_k``).

Outer attitude loop (optional; issue 18)
----------------------------------------
Beyond Mach 3.49 the elastic vehicle A diverges statically (a real rigid root) and no pure rate
gain holds it. The outer loop feeds back the attitude the gyro integrates, with a washout, at
the same samples (pure functions :func:`attitude_update` and :func:`scheduled_attitude_gain`)::

    theta_(k+1) = w theta_k + T q_f,    psi_(k+1) = w psi_k + T r_f,    w = exp(-T / tau_w)
    fin_pitch_command = K q_f + K_theta(qbar) theta_(k+1)
    fin_yaw_command   = K r_f + K_theta(qbar) psi_(k+1)

(``tau_w`` = ``attitude_washout_s``; 0 = pure integration, ``w = 1``). ``theta``, ``psi`` [rad]
are the pitch and yaw attitude changes seen by the gyro (rigid rotation plus the local slope of
the bending modes at the IMU station); the washout lets the slow gravity turn through while the
loop stiffens the vehicle against the divergence (a nose-up attitude change commands a nose-down
fin, as the rate term does). ``K_theta(qbar)`` [rad fin per rad attitude] is a gain schedule over
the dynamic pressure input ``dynamic_pressure`` [Pa]: :data:`SCHEDULE_POINTS` breakpoints
``schedule_pressure_pa`` (non-decreasing) with the gains ``attitude_gain``, linear between
breakpoints and constant beyond the ends. The defaults (all gains 0) leave the rate-damping law
bit for bit unchanged (the attitude term is added only where ``K_theta != 0``).

Injection
---------
The input ``fin_pitch_injection`` [rad] (default 0) is added to the held pitch command at the
actuator input (the loop's break point), for measuring the loop transfer (chirp or multisine).
The output ``fin_pitch_command`` stays the law's command, so the loop transfer is
``L = -C / (C + D)`` with ``C``, ``D`` the spectra of the command and the injection.

Notch
-----
The continuous second-order notch ::

    N(s) = (s^2 + 2 zeta_z w_n s + w_n^2) / (s^2 + 2 zeta_p w_n s + w_n^2)

has unit gain at DC and at high frequency and the gain ``depth = zeta_z / zeta_p`` at ``w_n``.
It is discretized by the bilinear (Tustin) transform prewarped at the notch frequency,
``s = c (z - 1) / (z + 1)`` with ``c = w_n / tan(w_n T / 2)``, so that the discrete notch has
exactly the continuous gains at DC (``z = 1``), at the notch frequency and at the Nyquist
frequency (``z = -1``, the continuous gain at infinity). The notch may be specified by its two
damping ratios (``notch_zero_damping``, ``notch_pole_damping``) or by width and depth
(:func:`notch_damping_from_width_depth`: ``zeta_p = width / (2 f_n)``, the -3 dB bandwidth of
a deep notch, and ``zeta_z = depth zeta_p``).

Fin actuator
------------
A second-order servo per channel (natural frequency ``w_a`` = 2 pi ``actuator_frequency_hz``,
damping ``zeta_a``) written as a rate loop behind a rate limiter, which is the linear
second-order actuator while no limit is reached::

    c_lim     = clip(c, -fin_limit, fin_limit)
    rate_cmd  = clip(w_a / (2 zeta_a) (c_lim - delta), -rate_limit, rate_limit)
    d(delta)/dt     = delta_dot
    d(delta_dot)/dt = 2 zeta_a w_a (rate_cmd - delta_dot)
                    = w_a^2 (c - delta) - 2 zeta_a w_a delta_dot     (no limit active)

plus a hard stop: the position is clamped to ``+-fin_limit`` (and an outward rate set to 0).
Over a step with the command held, the update is exact (matrix exponential, the same ZOH
matrices the linear analysis uses) while no limit is active at the start or the end of the
step; otherwise the step is integrated with RK4 in sub-steps of at most
:data:`LIMITED_SUBSTEP_S`.

State vector
------------
:data:`STATE_NAMES` (length :data:`STATE_SIZE`): the notch states of the pitch and the yaw
channels (transposed direct form II; zero when the notch is off), the held commands, the
actuator positions and rates, the time to the next sample (0 at start: the first call
samples at once), and the pitch and yaw attitude integrators of the outer loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from functools import lru_cache

import numpy as np

from .errors import InputError
from .limits import MIN_SAMPLE_PERIOD_S

#: Names of the autopilot state vector, in order.
STATE_NAMES = (
    "notch_pitch_1", "notch_pitch_2", "notch_yaw_1", "notch_yaw_2",
    "fin_pitch_command", "fin_yaw_command", "fin_roll_command",
    "fin_pitch", "fin_pitch_rate", "fin_yaw", "fin_yaw_rate", "fin_roll", "fin_roll_rate",
    "time_to_sample", "attitude_pitch", "attitude_yaw",
)
STATE_SIZE = len(STATE_NAMES)
#: Names of the inputs, in order: gyro rates at the IMU station [rad/s], the dynamic pressure of
#: the gain schedule [Pa] and the injection at the pitch actuator input [rad]. ``step`` also takes
#: the first three alone (the others then 0).
INPUT_NAMES = ("imu_p", "imu_q", "imu_r", "dynamic_pressure", "fin_pitch_injection")
#: Breakpoints of the attitude-gain schedule.
SCHEDULE_POINTS = 4
#: Names of the outputs, in order: actuator positions [rad], then held commands [rad].
OUTPUT_NAMES = ("fin_pitch", "fin_yaw", "fin_roll", "fin_pitch_command", "fin_yaw_command", "fin_roll_command")

_NOTCH = {"pitch": slice(0, 2), "yaw": slice(2, 4)}
_COMMAND = slice(4, 7)
_ACTUATOR = slice(7, 13)
_POSITIONS = slice(7, 13, 2)
_TIME_TO_SAMPLE = 13
_ATTITUDE = slice(14, 16)

#: Longest RK4 sub-step of the actuator while a limit is active [s].
LIMITED_SUBSTEP_S = 1.0e-4
#: A sample is due when the time to it is below this fraction of the sample period.
SAMPLE_TOLERANCE = 1.0e-9


def _number(name: str, value, minimum: float | None = None, strict: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise InputError(f"{name} = {value!r} must be a number")
    value = float(value)
    if not math.isfinite(value):
        raise InputError(f"{name} = {value!r} must be finite")
    if minimum is not None:
        if strict and not value > minimum:
            raise InputError(f"{name} = {value!r} must be > {minimum:g}")
        if not strict and not value >= minimum:
            raise InputError(f"{name} = {value!r} must be >= {minimum:g}")
    return value


@dataclass(frozen=True)
class AutopilotParameters:
    """Parameters of the rate-damping autopilot, its notch and its fin actuator (SI units).

    Attributes
    ----------
    rate_gain_s : float
        K [s]: fin deflection [rad] per pitch or yaw rate [rad/s], >= 0.
    roll_gain_s : float
        K_p [s], >= 0.
    sample_period_s : float
        T [s], > 0 (default 1e-3).
    notch_frequency_hz : float
        Notch centre frequency f_n [Hz]; 0 = no notch; otherwise 0 < f_n < 1 / (2 T).
    notch_zero_damping : float
        zeta_z of the notch numerator, >= 0 (default 0.02).
    notch_pole_damping : float
        zeta_p of the notch denominator, > 0 (default 0.5). Depth = zeta_z / zeta_p.
    actuator_frequency_hz : float
        Fin actuator natural frequency [Hz], > 0 (default 30).
    actuator_damping : float
        Fin actuator damping ratio, > 0 (default 0.7).
    fin_limit_rad : float
        Deflection limit [rad], > 0 (default 20 deg).
    fin_rate_limit_rad_s : float
        Rate limit [rad/s], > 0 (default 300 deg/s).
    schedule_pressure_pa : tuple of float
        :data:`SCHEDULE_POINTS` dynamic-pressure breakpoints [Pa] of the attitude-gain schedule,
        non-decreasing, >= 0 (default all 0).
    attitude_gain : tuple of float
        Attitude gain K_theta [rad/rad] at each breakpoint, >= 0 (default all 0: no outer loop).
    attitude_washout_s : float
        Washout time constant tau_w of the attitude integrators [s], >= 0 (default 2; 0 = pure
        integration).
    """

    rate_gain_s: float = 0.05
    roll_gain_s: float = 0.0
    sample_period_s: float = 1.0e-3
    notch_frequency_hz: float = 0.0
    notch_zero_damping: float = 0.02
    notch_pole_damping: float = 0.5
    actuator_frequency_hz: float = 30.0
    actuator_damping: float = 0.7
    fin_limit_rad: float = math.radians(20.0)
    fin_rate_limit_rad_s: float = math.radians(300.0)
    schedule_pressure_pa: tuple = (0.0,) * SCHEDULE_POINTS
    attitude_gain: tuple = (0.0,) * SCHEDULE_POINTS
    attitude_washout_s: float = 2.0

    def __post_init__(self):
        self.validated()

    def validated(self) -> "AutopilotParameters":
        """Check every parameter; raise :class:`InputError` naming the first bad one."""
        _number("rate_gain_s", self.rate_gain_s, 0.0)
        _number("roll_gain_s", self.roll_gain_s, 0.0)
        period = _number("sample_period_s", self.sample_period_s, 0.0, strict=True)
        if not period >= MIN_SAMPLE_PERIOD_S:  # 1e-300 s gave a 3e290 Hz autopilot
            raise InputError(f"sample_period_s = {period!r} s must be at least {MIN_SAMPLE_PERIOD_S:g} s")
        notch = _number("notch_frequency_hz", self.notch_frequency_hz, 0.0)
        if notch > 0.0 and not notch < 0.5 / period:
            raise InputError(f"notch_frequency_hz = {notch!r} must be below the Nyquist frequency "
                             f"1 / (2 sample_period_s) = {0.5 / period:g} Hz")
        _number("notch_zero_damping", self.notch_zero_damping, 0.0)
        _number("notch_pole_damping", self.notch_pole_damping, 0.0, strict=True)
        _number("actuator_frequency_hz", self.actuator_frequency_hz, 0.0, strict=True)
        _number("actuator_damping", self.actuator_damping, 0.0, strict=True)
        _number("fin_limit_rad", self.fin_limit_rad, 0.0, strict=True)
        _number("fin_rate_limit_rad_s", self.fin_rate_limit_rad_s, 0.0, strict=True)
        for name in ("schedule_pressure_pa", "attitude_gain"):
            values = getattr(self, name)
            if not isinstance(values, tuple) or len(values) != SCHEDULE_POINTS:
                raise InputError(f"{name} = {values!r} must be a tuple of {SCHEDULE_POINTS} numbers")
            for k, value in enumerate(values):
                _number(f"{name}[{k}]", value, 0.0)
        pressures = self.schedule_pressure_pa
        for k in range(1, SCHEDULE_POINTS):
            if pressures[k] < pressures[k - 1]:
                raise InputError(f"schedule_pressure_pa = {pressures!r} must be non-decreasing")
        _number("attitude_washout_s", self.attitude_washout_s, 0.0)
        return self

    @property
    def outer_loop_on(self) -> bool:
        """True when some attitude gain of the schedule is > 0."""
        return any(gain > 0.0 for gain in self.attitude_gain)

    @property
    def notch_on(self) -> bool:
        """True when a notch is configured (``notch_frequency_hz > 0``)."""
        return self.notch_frequency_hz > 0.0

    @property
    def notch_depth(self) -> float:
        """Gain of the notch at its frequency, ``zeta_z / zeta_p``."""
        return self.notch_zero_damping / self.notch_pole_damping

    @property
    def notch_width_hz(self) -> float:
        """Width of the notch ``2 zeta_p f_n`` [Hz] (the -3 dB bandwidth of a deep notch)."""
        return 2.0 * self.notch_pole_damping * self.notch_frequency_hz

    def replace(self, **changes) -> "AutopilotParameters":
        """A validated copy with some fields changed."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        unknown = set(changes) - set(values)
        if unknown:
            raise InputError(f"unknown autopilot parameter(s): {', '.join(sorted(unknown))}")
        values.update(changes)
        return AutopilotParameters(**values)


def notch_damping_from_width_depth(frequency_hz: float, width_hz: float, depth: float) -> tuple[float, float]:
    """Damping ratios ``(zeta_z, zeta_p)`` of a notch of given width [Hz] and depth (gain at f_n).

    ``zeta_p = width / (2 f_n)``, ``zeta_z = depth zeta_p``.
    """
    frequency_hz = _number("notch_frequency_hz", frequency_hz, 0.0, strict=True)
    width_hz = _number("notch_width_hz", width_hz, 0.0, strict=True)
    depth = _number("notch_depth", depth, 0.0)
    pole = width_hz / (2.0 * frequency_hz)
    return depth * pole, pole


# ---------------------------------------------------------------------------------------------
# Outer attitude loop
# ---------------------------------------------------------------------------------------------
def scheduled_attitude_gain(params: AutopilotParameters, dynamic_pressure_pa: float) -> float:
    """K_theta at ``dynamic_pressure_pa`` [Pa]: linear between the schedule's breakpoints, the end
    values beyond them (equal breakpoints: the later gain from there on)."""
    pressures, gains = params.schedule_pressure_pa, params.attitude_gain
    qbar = float(dynamic_pressure_pa)
    if qbar <= pressures[0]:
        return float(gains[0])
    for k in range(1, SCHEDULE_POINTS):
        if qbar < pressures[k]:
            span = pressures[k] - pressures[k - 1]
            fraction = (qbar - pressures[k - 1]) / span
            return float(gains[k - 1] + fraction * (gains[k] - gains[k - 1]))
    return float(gains[-1])


def attitude_washout_factor(params: AutopilotParameters) -> float:
    """``w = exp(-T / tau_w)`` of the attitude integrators (1 for pure integration)."""
    if params.attitude_washout_s == 0.0:
        return 1.0
    return math.exp(-params.sample_period_s / params.attitude_washout_s)


def attitude_update(attitude, filtered_rates, params: AutopilotParameters) -> tuple[float, float]:
    """The attitude integrators after a sample: ``w theta + T q_f``, ``w psi + T r_f`` [rad]."""
    w, period = attitude_washout_factor(params), params.sample_period_s
    theta, psi = (float(value) for value in attitude)
    q_f, r_f = (float(value) for value in filtered_rates)
    return w * theta + period * q_f, w * psi + period * r_f


# ---------------------------------------------------------------------------------------------
# Notch
# ---------------------------------------------------------------------------------------------
def notch_coefficients(params: AutopilotParameters) -> tuple[np.ndarray, np.ndarray]:
    """Discrete notch ``(b, a)``: ``N(z) = (b0 + b1 z^-1 + b2 z^-2) / (1 + a1 z^-1 + a2 z^-2)``.

    Tustin with prewarping at the notch frequency (module docstring). Without a notch,
    ``b = (1, 0, 0)``, ``a = (1, 0, 0)``.
    """
    if not params.notch_on:
        return np.array([1.0, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
    period = params.sample_period_s
    omega = 2.0 * math.pi * params.notch_frequency_hz
    c = omega / math.tan(0.5 * omega * period)

    def quadratic(damping):
        return np.array([c * c + 2.0 * damping * omega * c + omega * omega,
                         -2.0 * c * c + 2.0 * omega * omega,
                         c * c - 2.0 * damping * omega * c + omega * omega])

    b = quadratic(params.notch_zero_damping)
    a = quadratic(params.notch_pole_damping)
    return b / a[0], a / a[0]


def notch_state_space(params: AutopilotParameters):
    """Discrete state-space ``(A, B, C, D)`` of one notch channel at the sample period.

    Transposed direct form II (the state of :func:`step`): ``y = s1 + b0 x``,
    ``s1' = -a1 s1 + s2 + (b1 - a1 b0) x``, ``s2' = -a2 s1 + (b2 - a2 b0) x``. Without a notch,
    zero states and ``D = 1``.
    """
    if not params.notch_on:
        return np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.ones((1, 1))
    b, a = notch_coefficients(params)
    matrix_a = np.array([[-a[1], 1.0], [-a[2], 0.0]])
    matrix_b = np.array([[b[1] - a[1] * b[0]], [b[2] - a[2] * b[0]]])
    return matrix_a, matrix_b, np.array([[1.0, 0.0]]), np.array([[b[0]]])


def notch_frequency_response(params: AutopilotParameters, frequency_hz) -> np.ndarray:
    """Complex gain of the discrete notch at ``frequency_hz`` (``z = exp(j w T)``)."""
    b, a = notch_coefficients(params)
    z_inv = np.exp(-1j * 2.0 * math.pi * np.asarray(frequency_hz, dtype=float) * params.sample_period_s)
    return (b[0] + b[1] * z_inv + b[2] * z_inv**2) / (a[0] + a[1] * z_inv + a[2] * z_inv**2)


def controller_state_space(params: AutopilotParameters, dynamic_pressure_pa: float = 0.0):
    """Discrete ``(A, B, C, D)`` of notch + control law, gyro ``(p, q, r)`` -> commands.

    Outputs ``(fin_pitch_command, fin_yaw_command, fin_roll_command)``; states: the pitch then
    the yaw notch states (none without a notch), then, when the scheduled attitude gain at
    ``dynamic_pressure_pa`` is not 0, the pitch and yaw attitude integrators. Valid at the
    sample instants (the commands are then held: the zero-order hold is in the plant's
    discretization).
    """
    na, nb, nc, nd = notch_state_space(params)
    k, kp = params.rate_gain_s, params.roll_gain_s
    k_att = scheduled_attitude_gain(params, dynamic_pressure_pa)
    m = na.shape[0]
    extra = 2 if k_att != 0.0 else 0
    size = 2 * m + extra
    a = np.zeros((size, size))
    b = np.zeros((size, 3))
    c = np.zeros((3, size))
    d = np.zeros((3, 3))
    w, period = attitude_washout_factor(params), params.sample_period_s
    for channel, gyro in ((0, 1), (1, 2)):  # pitch <- q, yaw <- r
        rows = slice(channel * m, (channel + 1) * m)
        a[rows, rows] = na
        b[rows, gyro] = nb[:, 0]
        c[channel, rows] = k * nc[0]
        d[channel, gyro] = k * nd[0, 0]
        if extra:
            # theta' = w theta + T q_f with q_f = nc s + nd q; command += k_att theta'
            j = 2 * m + channel
            a[j, j] = w
            a[j, rows] = period * nc[0]
            b[j, gyro] = period * nd[0, 0]
            c[channel, j] += k_att * w
            c[channel, rows] += k_att * period * nc[0]
            d[channel, gyro] += k_att * period * nd[0, 0]
    d[2, 0] = -kp
    return a, b, c, d


# ---------------------------------------------------------------------------------------------
# Actuator
# ---------------------------------------------------------------------------------------------
def actuator_state_space(params: AutopilotParameters, channels: int = 1):
    """Continuous ``(A, B, C, D)`` of the linear fin actuator, ``channels`` identical channels.

    State per channel ``(delta, delta_dot)``; ``delta'' = w_a^2 (c - delta) - 2 zeta_a w_a delta'``;
    output ``delta``.
    """
    omega = 2.0 * math.pi * params.actuator_frequency_hz
    zeta = params.actuator_damping
    one_a = np.array([[0.0, 1.0], [-omega * omega, -2.0 * zeta * omega]])
    one_b = np.array([[0.0], [omega * omega]])
    one_c = np.array([[1.0, 0.0]])
    eye = np.eye(channels)
    return np.kron(eye, one_a), np.kron(eye, one_b), np.kron(eye, one_c), np.zeros((channels, channels))


def zero_order_hold(a: np.ndarray, b: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact discretization ``(Phi, Gamma)`` of ``x' = A x + B u`` with ``u`` held over ``dt``."""
    from scipy.linalg import expm

    n, m = b.shape
    block = np.zeros((n + m, n + m))
    block[:n, :n] = a * dt
    block[:n, n:] = b * dt
    exponential = expm(block)
    return exponential[:n, :n], exponential[:n, n:]


@lru_cache(maxsize=64)
def _actuator_exact(frequency_hz: float, damping: float, dt: float):
    params = AutopilotParameters(actuator_frequency_hz=frequency_hz, actuator_damping=damping)
    a, b, _, _ = actuator_state_space(params)
    phi, gamma = zero_order_hold(a, b, dt)
    return phi, gamma[:, 0]


def _actuator_derivative(x: np.ndarray, command: np.ndarray, params: AutopilotParameters) -> np.ndarray:
    omega = 2.0 * math.pi * params.actuator_frequency_hz
    zeta = params.actuator_damping
    position, rate = x[0::2], x[1::2]
    limited = np.clip(command, -params.fin_limit_rad, params.fin_limit_rad)
    rate_command = np.clip(omega / (2.0 * zeta) * (limited - position),
                           -params.fin_rate_limit_rad_s, params.fin_rate_limit_rad_s)
    dx = np.empty_like(x)
    dx[0::2] = rate
    dx[1::2] = 2.0 * zeta * omega * (rate_command - rate)
    return dx


def _hard_stop(x: np.ndarray, params: AutopilotParameters) -> np.ndarray:
    limit = params.fin_limit_rad
    position, rate = x[0::2], x[1::2]
    high, low = position > limit, position < -limit
    position[high], position[low] = limit, -limit
    rate[high & (rate > 0.0)] = 0.0
    rate[low & (rate < 0.0)] = 0.0
    np.clip(rate, -params.fin_rate_limit_rad_s, params.fin_rate_limit_rad_s, out=rate)
    return x


def _unlimited(x: np.ndarray, command: np.ndarray, params: AutopilotParameters) -> bool:
    # plain floats: three channels, called twice per step (numpy's reductions cost more here)
    gain = 2.0 * math.pi * params.actuator_frequency_hz / (2.0 * params.actuator_damping)
    limit, rate_limit = params.fin_limit_rad, params.fin_rate_limit_rad_s
    values = x.tolist()
    for c, position, rate in zip(command.tolist(), values[0::2], values[1::2]):
        if not (abs(c) <= limit and abs(position) <= limit and abs(gain * (c - position)) <= rate_limit
                and abs(rate) <= rate_limit):
            return False
    return True


def actuator_advance(x: np.ndarray, command: np.ndarray, params: AutopilotParameters, dt: float) -> np.ndarray:
    """Actuator states ``(delta, delta_dot) x 3`` after ``dt`` [s] with the commands held.

    Exact (matrix exponential) while no limit is active at the start and at the end of the
    step; RK4 in sub-steps of at most :data:`LIMITED_SUBSTEP_S` with the limits otherwise.
    """
    x = np.asarray(x, dtype=float)
    command = np.asarray(command, dtype=float)
    if dt <= 0.0:
        return x.copy()
    if _unlimited(x, command, params):
        # The cache key is dt to 12 significant digits: communication steps t_(n+1) - t_n differ
        # in their last bits from step to step, and each miss is a matrix exponential.
        phi, gamma = _actuator_exact(float(params.actuator_frequency_hz), float(params.actuator_damping),
                                     float(f"{float(dt):.12g}"))
        pairs = x.reshape(-1, 2)
        new = (pairs @ phi.T + command[:, None] * gamma[None, :]).reshape(-1)
        if _unlimited(new, command, params):
            return new
    substeps = max(1, math.ceil(dt / LIMITED_SUBSTEP_S - 1e-9))
    h = dt / substeps
    y = x.copy()
    for _ in range(substeps):
        k1 = _actuator_derivative(y, command, params)
        k2 = _actuator_derivative(y + 0.5 * h * k1, command, params)
        k3 = _actuator_derivative(y + 0.5 * h * k2, command, params)
        k4 = _actuator_derivative(y + h * k3, command, params)
        y = _hard_stop(y + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4), params)
    return y


# ---------------------------------------------------------------------------------------------
# Discrete update
# ---------------------------------------------------------------------------------------------
def initial_state() -> np.ndarray:
    """The state at rest: filters and actuator at zero, a sample due at once."""
    return np.zeros(STATE_SIZE)


def outputs(state: np.ndarray) -> np.ndarray:
    """Outputs :data:`OUTPUT_NAMES` of a state: fin positions, then held commands [rad]."""
    state = np.asarray(state, dtype=float)
    return np.concatenate([state[_POSITIONS], state[_COMMAND]])


def sample(state: np.ndarray, gyro_rad_s, params: AutopilotParameters, dynamic_pressure_pa: float = 0.0) -> np.ndarray:
    """The state after a sample: notch update, attitude integrators and new held commands (the
    actuator untouched). ``dynamic_pressure_pa`` [Pa] sets the scheduled attitude gain."""
    new = np.array(state, dtype=float)
    p, q, r = (float(value) for value in gyro_rad_s)
    filtered = {}
    if params.notch_on:
        b, a = notch_coefficients(params)
        for channel, value in (("pitch", q), ("yaw", r)):
            s1, s2 = new[_NOTCH[channel]]
            y = b[0] * value + s1
            new[_NOTCH[channel]] = (b[1] * value - a[1] * y + s2, b[2] * value - a[2] * y)
            filtered[channel] = y
    else:
        filtered = {"pitch": q, "yaw": r}
    pitch, yaw = params.rate_gain_s * filtered["pitch"], params.rate_gain_s * filtered["yaw"]
    theta, psi = attitude_update(new[_ATTITUDE], (filtered["pitch"], filtered["yaw"]), params)
    new[_ATTITUDE] = (theta, psi)
    k_att = scheduled_attitude_gain(params, dynamic_pressure_pa)
    if k_att != 0.0:  # only then: the default law stays bit for bit the rate-damping one
        pitch += k_att * theta
        yaw += k_att * psi
    new[_COMMAND] = (pitch, yaw, -params.roll_gain_s * p)
    return new


def step(state, inputs, params: AutopilotParameters, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Advance the autopilot from ``t`` to ``t + dt`` [s].

    Parameters
    ----------
    state : array_like, shape (STATE_SIZE,)
        The state at ``t`` (:data:`STATE_NAMES`).
    inputs : array_like, shape (3,) or (5,)
        :data:`INPUT_NAMES` at ``t``: gyro rates ``(imu_p, imu_q, imu_r)`` [rad/s], then
        optionally the dynamic pressure [Pa] and the pitch injection [rad] (else 0), held over
        the step (a sample that falls inside the step reads them too).
    params : AutopilotParameters
    dt : float
        Step [s], >= 0; any value: the samples due at ``t`` and inside the step are taken at
        their instants, the actuator integrated between them with the commands held.

    Returns
    -------
    state : numpy.ndarray
        The state at ``t + dt``.
    outputs : numpy.ndarray
        :data:`OUTPUT_NAMES` at ``t + dt``.
    """
    dt = _number("dt", dt, 0.0)
    state = np.array(state, dtype=float)
    if state.shape != (STATE_SIZE,):
        raise InputError(f"autopilot state has shape {state.shape}, expected ({STATE_SIZE},)")
    values = np.asarray(inputs, dtype=float)
    if values.shape not in ((3,), (len(INPUT_NAMES),)) or not np.all(np.isfinite(values)):
        raise InputError(f"autopilot inputs {INPUT_NAMES} = {values.tolist()!r} must be 3 or "
                         f"{len(INPUT_NAMES)} finite numbers")
    gyro = values[:3]
    dynamic_pressure = float(values[3]) if values.size > 3 else 0.0
    injection = float(values[4]) if values.size > 4 else 0.0
    period = params.sample_period_s
    tolerance = SAMPLE_TOLERANCE * period
    remaining = dt
    first = True
    while True:
        # A sample is taken when due, except within round-off of the end of the step (it
        # belongs to the next call, which reads the inputs at that instant).
        if state[_TIME_TO_SAMPLE] <= tolerance and (first or remaining > tolerance):
            state = sample(state, gyro, params, dynamic_pressure)
            state[_TIME_TO_SAMPLE] += period
        first = False
        # The rest of the step when the next sample is due within round-off of its end (no
        # sliver steps of 1e-18 s from the accumulated time to the sample).
        advance = remaining if remaining <= state[_TIME_TO_SAMPLE] + tolerance else state[_TIME_TO_SAMPLE]
        command = state[_COMMAND]
        if injection != 0.0:  # the actuator input: the held command plus the injection
            command = command.copy()
            command[0] += injection
        state[_ACTUATOR] = actuator_advance(state[_ACTUATOR], command, params, advance)
        state[_TIME_TO_SAMPLE] -= advance
        remaining -= advance
        if remaining <= 0.0:
            break
    return state, outputs(state)
