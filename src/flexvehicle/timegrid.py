"""Fixed-step time grids: whole numbers of steps, and times that are the grid's decimal values.

A run of step h records at t_n = n h. Computed as a float product, 70 x 0.01 is
0.7000000000000001; :func:`grid_times` gives the float nearest to the exact decimal product
(0.7), from the decimal value of h (its shortest repr), so CSV and JSON show the grid's times
and a co-simulation master and the monolithic simulation agree on every time point.

:func:`whole_steps` refuses a span that is not a whole number of steps (never rounded
silently) with a message naming the options involved.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from fractions import Fraction

from .errors import InputError
from .limits import check_step_count


def _decimal(value: float) -> Fraction:
    return Fraction(repr(float(value)))


def grid_times(step_s: float, start_s: float = 0.0) -> Callable[[int], float]:
    """``n -> start + n step`` rounded once from the exact decimal value (see the module docstring)."""
    step, start = _decimal(step_s), _decimal(start_s)
    if start == 0:
        numerator, denominator = step.numerator, step.denominator
        return lambda n: (n * numerator) / denominator
    return lambda n: float(start + n * step)


def grid_time(n: int, step_s: float, start_s: float = 0.0) -> float:
    """The n-th point of the grid of step ``step_s`` from ``start_s`` (see :func:`grid_times`)."""
    return grid_times(step_s, start_s)(n)


def _seconds(value: float) -> str:
    return f"{value:.9g} s"


def whole_steps(span_s: float, step_s: float, span_name: str, step_name: str) -> int:
    """The number of steps of ``step_s`` in ``span_s``; ``InputError`` when it is not whole.

    Parameters
    ----------
    span_s, step_s : float
        Positive durations [s].
    span_name, step_name : str
        How the message names them, e.g. ``"--stop"`` and ``"--step"``.
    """
    for name, value in ((span_name, span_s), (step_name, step_s)):
        if not (math.isfinite(value) and value > 0.0):
            raise InputError(f"{name} {value:g}: must be > 0")
    if step_s > span_s * (1.0 + 1e-12):
        raise InputError(f"{step_name} {_seconds(step_s)} is longer than {span_name} {_seconds(span_s)}")
    check_step_count(span_s, step_s, span_name, step_name)  # before the exact count: 1e308 / 5e-324
    exact = _decimal(span_s) / _decimal(step_s)
    n = round(exact)
    if n < 1 or abs(exact - n) > 1e-9 * n:
        raise InputError(f"{span_name} {_seconds(span_s)} is not a whole number of {step_name} "
                         f"{_seconds(step_s)} ({float(exact):.6g} steps)")
    return int(n)
