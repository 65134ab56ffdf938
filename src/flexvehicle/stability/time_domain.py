"""Time-domain stability: runs of the nonlinear model at fixed Mach and density (SPEC section 7).

A run integrates the nonlinear speed-held system (:class:`~flexvehicle.stability.linear.SpeedHeldSystem`,
built on :meth:`flexvehicle.dynamics.FlexibleVehicleModel.rhs`) with the classical RK4 method at
a fixed step (paper section 3), from straight flight perturbed by small rigid angles (default
alpha = 1e-3 rad, beta = 5e-4 rad, both planes excited). The response is classified from the
scaled state ``y_j(t) = z_j(t) / s_j`` (scales of the speed-held system):

- the envelope ``A(t) = max_j |y_j|`` is compared between the two halves of the second half of
  the run: it grows when the maximum over the last quarter exceeds the one over the third
  quarter (or when |alpha| or |beta| passes the divergence criterion, 10 deg, first);
- a growing response oscillates when its dominant component (largest scaled amplitude at the
  end) changes sign at least twice over the second half; otherwise it diverges.

Classes: ``"decaying"``, ``"oscillatory_growing"`` (flutter) and ``"diverging"`` (static
divergence). The boundary search bisects the dynamic pressure (geometrically) between a decaying
and a growing run until the bracket is within the tolerance (1 % by default) and reports its
geometric mean; the kind of instability is the class of the upper run.

The default step is ``min(2e-3 s, 1 / omega_max)`` with ``omega_max`` the highest modal circular
frequency of the model (RK4's stability limit on the imaginary axis is 2.83 / omega), and the
default duration 4 s: near the boundary the divergent eigenvalue of vehicle A moves by about
0.25 1/s per 1 % of dynamic pressure, so half a percent from the boundary the envelope changes
by about 13 % between the last two quarters of the run, and the classification separates runs
1 % apart (the faster modes have decayed by then).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .linear import SpeedHeldSystem
from .operating_point import OperatingPoint

DEFAULT_DURATION_S = 4.0
DEFAULT_ALPHA_RAD = 1.0e-3
DEFAULT_BETA_RAD = 5.0e-4
#: Divergence criterion on |alpha| and |beta| [rad] (SPEC section 6).
ANGLE_LIMIT_RAD = math.radians(10.0)
#: Largest default RK4 step [s].
MAX_STEP_S = 2.0e-3

CLASSES = ("decaying", "oscillatory_growing", "diverging")


def default_step_s(model) -> float:
    """min(2e-3 s, 1 / omega_max) with the model's highest modal circular frequency."""
    n, nt = model.layout.n_bending, model.layout.n_torsion
    omegas = list(np.asarray(model.modal.bending_omega_rad_s[:n])) + list(np.asarray(model.modal.torsion_omega_rad_s[:nt]))
    omega_max = max(omegas) if omegas else 0.0
    return min(MAX_STEP_S, 1.0 / omega_max) if omega_max > 0.0 else MAX_STEP_S


@dataclass(frozen=True, eq=False)
class TimeResponse:
    """One run of the speed-held nonlinear model.

    Attributes
    ----------
    point : OperatingPoint
    times_s : numpy.ndarray
        Sample times [s] (every RK4 step).
    states : numpy.ndarray, shape (len(times), size)
        Reduced states (see :class:`~flexvehicle.stability.linear.SpeedHeldSystem`).
    names : tuple of str
    classification : str
        One of :data:`CLASSES`.
    growth_ratio : float
        Envelope maximum over the last quarter divided by that over the third quarter
        (``inf`` when the run stopped at the angle limit).
    sign_changes : int
        Sign changes of the dominant component over the second half.
    stopped_early : bool
        The run passed the angle limit before the end.
    step_s : float
    """

    point: OperatingPoint
    times_s: np.ndarray
    states: np.ndarray
    names: tuple
    classification: str
    growth_ratio: float
    sign_changes: int
    stopped_early: bool
    step_s: float

    @property
    def alpha_rad(self) -> np.ndarray:
        """Angle of attack atan2(w, u) [rad] along the run."""
        v, w = self.states[:, 0], self.states[:, 1]
        speed = self.point.airspeed_m_s
        return np.arctan2(w, np.sqrt(np.maximum(speed**2 - v * v - w * w, 0.0)))

    @property
    def beta_rad(self) -> np.ndarray:
        """Sideslip asin(v / V) [rad] along the run."""
        return np.arcsin(np.clip(self.states[:, 0] / self.point.airspeed_m_s, -1.0, 1.0))


def classify(times_s: np.ndarray, scaled: np.ndarray, stopped_early: bool) -> tuple[str, float, int]:
    """Classification of a scaled response (see the module docstring).

    Returns
    -------
    classification : str
    growth_ratio : float
    sign_changes : int
    """
    t = np.asarray(times_s)
    y = np.asarray(scaled)
    end = t[-1]
    second_half = t >= 0.5 * end
    envelope = np.max(np.abs(y), axis=1)
    if stopped_early:
        ratio = math.inf
    else:
        third = (t >= 0.5 * end) & (t < 0.75 * end)
        last = t >= 0.75 * end
        before = float(np.max(envelope[third])) if np.any(third) else 0.0
        ratio = float(np.max(envelope[last]) / before) if before > 0.0 else math.inf
    dominant = int(np.argmax(np.abs(y[-1])))
    signal = y[second_half, dominant]
    signs = np.sign(signal[signal != 0.0])
    sign_changes = int(np.count_nonzero(signs[1:] != signs[:-1]))
    if not ratio > 1.0:
        return "decaying", ratio, sign_changes
    return ("oscillatory_growing" if sign_changes >= 2 else "diverging"), ratio, sign_changes


def time_response(model, point: OperatingPoint, duration_s: float = DEFAULT_DURATION_S,
                  step_s: float | None = None, alpha_rad: float = DEFAULT_ALPHA_RAD,
                  beta_rad: float = DEFAULT_BETA_RAD, rigid: bool = True) -> TimeResponse:
    """Run the speed-held nonlinear model from a small perturbation and classify the response.

    Parameters
    ----------
    model : FlexibleVehicleModel
    point : OperatingPoint
        Fixed Mach number, dynamic pressure (through the density), thrust.
    duration_s : float
        Length of the run [s].
    step_s : float, optional
        RK4 step [s]; :func:`default_step_s` by default.
    alpha_rad, beta_rad : float
        Initial perturbation of the rigid angles [rad] (with ``rigid=False``, the first
        bending coordinate of each plane is perturbed by ``alpha_rad`` and ``beta_rad`` times
        the body length instead).
    rigid : bool
        See :class:`~flexvehicle.stability.linear.SpeedHeldSystem`.
    """
    if not (math.isfinite(duration_s) and duration_s > 0.0):
        raise InputError(f"duration_s = {duration_s!r} must be > 0")
    step_s = default_step_s(model) if step_s is None else float(step_s)
    if not (math.isfinite(step_s) and 0.0 < step_s <= duration_s / 8.0):
        raise InputError(f"step_s = {step_s!r} must be > 0 and at most duration_s / 8")
    system = SpeedHeldSystem(model, point, rigid)
    speed = point.airspeed_m_s
    z = np.zeros(system.size)
    if rigid:
        z[0] = speed * math.sin(beta_rad)
        z[1] = speed * math.cos(beta_rad) * math.sin(alpha_rad)
    else:
        n = model.layout.n_bending
        if n:
            z[0] = alpha_rad * model.vehicle.length_m
            z[2 * n] = beta_rad * model.vehicle.length_m
    n_steps = int(math.ceil(duration_s / step_s))
    h = duration_s / n_steps
    rhs = system.rhs
    times = [0.0]
    states = [z.copy()]
    stopped = False
    for k in range(1, n_steps + 1):
        k1 = rhs(z)
        k2 = rhs(z + 0.5 * h * k1)
        k3 = rhs(z + 0.5 * h * k2)
        k4 = rhs(z + h * k3)
        z = z + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        times.append(k * h)
        states.append(z.copy())
        if not np.all(np.isfinite(z)):
            stopped = True
            break
        if rigid and (abs(z[0]) > speed * math.sin(ANGLE_LIMIT_RAD) or abs(z[1]) > speed * math.sin(ANGLE_LIMIT_RAD)):
            stopped = True
            break
    times_s = np.array(times)
    states_arr = np.array(states)
    scaled = states_arr / system.scales
    scaled = np.where(np.isfinite(scaled), scaled, np.sign(np.nan_to_num(scaled)) * 1e300)
    classification, ratio, sign_changes = classify(times_s, scaled, stopped)
    return TimeResponse(point, times_s, states_arr, system.names, classification, ratio, sign_changes,
                        stopped, h)


@dataclass(frozen=True, eq=False)
class TimeDomainBoundary:
    """Result of the time-domain bisection on the dynamic pressure.

    Attributes
    ----------
    dynamic_pressure_pa : float
        Geometric mean of the final bracket [Pa] (0 if the lowest pressure tried already
        grows, ``inf`` if no growing run was found up to the limit).
    kind : str
        ``"divergence"`` (upper run diverging), ``"flutter"`` (upper run oscillatory growing)
        or ``"none"``.
    bracket_pa : tuple of float
        (highest decaying, lowest growing) dynamic pressure [Pa].
    runs : tuple of (float, str)
        Every run's dynamic pressure and class, in the order run.
    """

    dynamic_pressure_pa: float
    kind: str
    bracket_pa: tuple
    runs: tuple


def time_domain_divergence(model, mach: float, guess_pa: float = 1.0e6, thrust_n: float = 0.0,
                           altitude_m: float = 0.0, tolerance: float = 0.01, duration_s: float = DEFAULT_DURATION_S,
                           step_s: float | None = None, max_dynamic_pressure_pa: float = 1.0e8,
                           min_dynamic_pressure_pa: float = 1.0e3, progress=None) -> TimeDomainBoundary:
    """Lowest dynamic pressure whose response grows, by bisection to ``tolerance`` (SPEC section 7).

    The bracket starts at ``guess_pa / 1.25`` and ``guess_pa * 1.25`` and widens by factors of
    1.5 until its lower end decays and its upper end grows; it is then halved geometrically
    until ``upper / lower - 1 <= tolerance``.

    Parameters
    ----------
    model : FlexibleVehicleModel
    mach : float
    guess_pa : float
        Where to start looking [Pa] (e.g. the quasi-static result).
    thrust_n, altitude_m : float
    tolerance : float
        Relative width of the final bracket (default 1 %).
    duration_s, step_s : float
        Of every run (see :func:`time_response`).
    max_dynamic_pressure_pa, min_dynamic_pressure_pa : float
        Search limits [Pa].
    progress : callable, optional
        Called with the number of runs done after every run.
    """
    if not (math.isfinite(tolerance) and 0.0 < tolerance < 1.0):
        raise InputError(f"tolerance = {tolerance!r} must be within (0, 1)")
    if not (math.isfinite(guess_pa) and guess_pa > 0.0):
        raise InputError(f"guess_pa = {guess_pa!r} must be > 0")
    runs = []

    def grows(q):
        point = OperatingPoint(mach, float(q), thrust_n, altitude_m)
        response = time_response(model, point, duration_s, step_s)
        runs.append((float(q), response.classification))
        if progress is not None:
            progress(len(runs))
        return response.classification != "decaying", response.classification

    low = max(guess_pa / 1.25, min_dynamic_pressure_pa)
    high = min(guess_pa * 1.25, max_dynamic_pressure_pa)
    low_grows, low_class = grows(low)
    if low_grows:
        high, high_class = low, low_class
        while low_grows:
            if low <= min_dynamic_pressure_pa:
                kind = "flutter" if high_class == "oscillatory_growing" else "divergence"
                return TimeDomainBoundary(0.0, kind, (0.0, low), tuple(runs))
            high, high_class = low, low_class
            low = max(low / 1.5, min_dynamic_pressure_pa)
            low_grows, low_class = grows(low)
    else:
        high_grows, high_class = grows(high)
        while not high_grows:
            if high >= max_dynamic_pressure_pa:
                return TimeDomainBoundary(math.inf, "none", (high, math.inf), tuple(runs))
            low = high
            high = min(high * 1.5, max_dynamic_pressure_pa)
            high_grows, high_class = grows(high)
    while high / low - 1.0 > tolerance:
        middle = math.sqrt(low * high)
        middle_grows, middle_class = grows(middle)
        if middle_grows:
            high, high_class = middle, middle_class
        else:
            low = middle
    kind = "flutter" if high_class == "oscillatory_growing" else "divergence"
    return TimeDomainBoundary(math.sqrt(low * high), kind, (low, high), tuple(runs))
