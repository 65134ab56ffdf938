"""Fixed-step classical fourth-order Runge-Kutta (paper section 3) and a guarded driver.

The contract is small, in the manner of scipy's ``integrate._ivp`` solvers: :func:`rk4_step`
advances ``y' = fun(t, y)`` by one step; :func:`integrate_fixed_step` repeats it on the grid
``t_k = t0 + k h`` (no accumulated drift), applies a post-step projection (the quaternion
renormalization of eq. 63), asks a ``check`` callable after every step whether to stop, and
reports ``status`` (0: reached the end, 1: stopped by the check) and ``message``.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .errors import InputError

#: Smallest RK4 step [s] a user may ask for (the FMU's ``internal_step``, ``simulate --step``).
#: Vehicle A's highest carried mode (6 bending modes per plane, 3 torsion modes) is below 1 kHz,
#: so RK4 is stable and accurate far above 1e-6 s; smaller steps only multiply the work.
MIN_STEP_S = 1.0e-6
#: Most RK4 steps one call may take (one FMU doStep: ``ceil(H / internal_step)``); at about
#: 60 us per step (four right-hand sides) a call stays under about a minute.
MAX_SUBSTEPS = 1_000_000


def rk4_step(fun: Callable[[float, np.ndarray], np.ndarray], t: float, y: np.ndarray, h: float) -> np.ndarray:
    """One classical RK4 step of ``y' = fun(t, y)`` from ``t`` to ``t + h``.

    Parameters
    ----------
    fun : callable
        Right-hand side ``fun(t, y) -> dy/dt``; it must not modify ``y``.
    t : float
        Time at the start of the step [s].
    y : numpy.ndarray
        State at ``t``.
    h : float
        Step [s].

    Returns
    -------
    numpy.ndarray
        State at ``t + h`` (a new array).
    """
    half = 0.5 * h
    k1 = fun(t, y)
    k2 = fun(t + half, y + half * k1)
    k3 = fun(t + half, y + half * k2)
    k4 = fun(t + h, y + h * k3)
    return y + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def check_step(step_s: float, name: str = "step") -> float:
    """``step_s`` as a float after checking it is finite and at least :data:`MIN_STEP_S`.

    Raises
    ------
    InputError
        Naming ``name`` and the value.
    """
    try:
        step = float(step_s)
    except (TypeError, ValueError):
        raise InputError(f"{name} = {step_s!r} must be a number of seconds") from None
    if not (math.isfinite(step) and step >= MIN_STEP_S):
        raise InputError(f"{name} = {step!r} s must be at least {MIN_STEP_S:g} s (and finite)")
    return step


def substep_count(interval_s: float, step_s: float, name: str = "step") -> int:
    """Number of equal RK4 steps, ``max(1, ceil(interval_s / step_s))``, for an interval [s]:
    no sub-step is longer than ``step_s`` (a ratio within 1e-9 of a whole number counts as it;
    rounding made a doStep of 1.4 internal steps one sub-step 1.4 times too long).

    Raises
    ------
    InputError
        When it exceeds :data:`MAX_SUBSTEPS` (or the interval is not finite); the message
        names ``name``, the step and the interval.
    """
    step = check_step(step_s, name)
    ratio = float(interval_s) / step
    if not (math.isfinite(ratio) and ratio <= MAX_SUBSTEPS + 0.5):
        raise InputError(f"an interval of {float(interval_s)!r} s would take more than {MAX_SUBSTEPS} "
                         f"RK4 steps of {name} = {step!r} s; use shorter intervals or a longer step")
    return max(1, int(math.ceil(ratio * (1.0 - 1e-9))))


def rk4_step_across_breakpoints(fun: Callable[[float, np.ndarray, int], np.ndarray], t: float,
                                y: np.ndarray, h: float, breakpoints=()) -> np.ndarray:
    """RK4 from ``t`` to ``t + h`` for a right-hand side with jumps at known times.

    The step is split into RK4 pieces at every breakpoint strictly inside it; the first stage of
    each piece calls ``fun(t_start, y, +1)`` (the right-hand side just after the piece's start,
    its limit from the right), the last ``fun(t_end, y, -1)`` (just before the piece's end),
    the two middle stages ``fun(t, y, 0)``. So a step that ends at a jump (motor burn-out)
    integrates the input it had, and the error stays of fourth order;
    evaluating the last stage after the jump would lose ``h/6`` of the jump's size, an error of
    first order in h. A breakpoint within ``1e-9 h`` of the step's end counts as its end.

    Parameters
    ----------
    fun : callable
        ``fun(t, y, side) -> dy/dt``; ``side`` -1 asks for the limit from the left at ``t``, +1
        for the limit from the right, 0 for the value.
    t, h : float
        Start [s] and length [s] of the step.
    y : numpy.ndarray
        State at ``t``.
    breakpoints : sorted sequence of float
        Times [s] of the jumps (all of them; those outside the step are skipped).

    Returns
    -------
    numpy.ndarray
        State at ``t + h`` (a new array; no projection applied).
    """
    t_end = t + h
    tolerance = 1e-9 * abs(h)
    first = bisect.bisect_left(breakpoints, t - tolerance)
    last = bisect.bisect_right(breakpoints, t_end + tolerance)
    if first == last:  # no jump near the step (most steps): one piece
        return _rk4_piece(fun, t, t, y, t_end, t_end)
    nearby = breakpoints[first:last]
    ends = [b for b in nearby if t + tolerance < b < t_end - tolerance] + [t_end]
    at_end = [b for b in nearby if abs(b - t_end) <= tolerance]
    end_times = ends[:-1] + [at_end[0] if at_end else t_end]
    at_start = [b for b in nearby if abs(b - t) <= tolerance]
    start, start_time = t, (at_start[0] if at_start else t)
    for piece_end, evaluation_time in zip(ends, end_times):
        y = _rk4_piece(fun, start, start_time, y, piece_end, evaluation_time)
        start = start_time = piece_end
    return y


def _rk4_piece(fun, start, start_time, y, piece_end, evaluation_time):
    """One RK4 step from ``start`` to ``piece_end`` (the arithmetic of :func:`rk4_step`, h =
    piece_end - start) whose first stage is ``fun(start_time, y, +1)``, last stage
    ``fun(evaluation_time, ., -1)`` and middle stages ``fun(start + h/2, ., 0)``."""
    h = piece_end - start
    half = 0.5 * h
    k1 = fun(start_time, y, 1)
    k2 = fun(start + half, y + half * k1, 0)
    k3 = fun(start + half, y + half * k2, 0)
    k4 = fun(evaluation_time, y + h * k3, -1)
    return y + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)


def renormalize_quaternion(state: np.ndarray, quaternion_slice: slice = slice(6, 10)) -> np.ndarray:
    """Divide the quaternion block of ``state`` by its norm, in place (eq. 63); returns state."""
    block = state[quaternion_slice]
    block /= math.sqrt(float(block.dot(block)))
    return state


@dataclass
class FixedStepResult:
    """Outcome of :func:`integrate_fixed_step`.

    Attributes
    ----------
    t : float
        Time reached [s].
    y : numpy.ndarray
        State at ``t``.
    n_steps : int
        Steps taken.
    status : int
        0 when the end was reached, 1 when ``check`` stopped the run.
    message : str
        Why the run ended.
    """

    t: float
    y: np.ndarray
    n_steps: int
    status: int
    message: str


def integrate_fixed_step(
    fun: Callable[[float, np.ndarray], np.ndarray],
    t0: float,
    y0: np.ndarray,
    h: float,
    n_steps: int,
    *,
    post_step: Callable[[np.ndarray], np.ndarray] | None = renormalize_quaternion,
    check: Callable[[float, np.ndarray], str | None] | None = None,
    on_step: Callable[[int, float, np.ndarray], None] | None = None,
) -> FixedStepResult:
    """Integrate ``n_steps`` RK4 steps on the grid ``t0 + k h``.

    Parameters
    ----------
    fun : callable
        Right-hand side ``fun(t, y)``.
    t0, y0 : float, numpy.ndarray
        Initial time [s] and state.
    h : float
        Step [s] (> 0).
    n_steps : int
        Number of steps.
    post_step : callable, optional
        Applied to the new state after every step (default: quaternion renormalization).
    check : callable, optional
        ``check(t, y)`` after every step; a non-empty string stops the run with that reason.
        A non-finite state always stops it.
    on_step : callable, optional
        ``on_step(k, t, y)`` after every step (recording, progress).
    """
    if not (h > 0.0 and math.isfinite(h)):
        raise ValueError(f"step h = {h} must be a positive finite number")
    y = np.array(y0, dtype=float)
    t = t0
    for k in range(1, n_steps + 1):
        y = rk4_step(fun, t, y, h)
        if post_step is not None:
            y = post_step(y)
        t = t0 + k * h
        if not np.all(np.isfinite(y)):
            return FixedStepResult(t, y, k, 1, f"state became non-finite at t = {t:.6g} s")
        if on_step is not None:
            on_step(k, t, y)
        if check is not None:
            reason = check(t, y)
            if reason:
                return FixedStepResult(t, y, k, 1, reason)
    return FixedStepResult(t, y, n_steps, 0, "reached the end time")
