"""Measured loop transfer: a multisine at the pitch actuator input of the closed loop (issue 18).

The Autopilot's ``fin_pitch_injection`` input adds a signal ``d`` to the held pitch command at the
actuator input, the loop's break point. With the loop closed, the actuator input is ``u = c + d``,
``c`` the law's command (the Autopilot output ``fin_pitch_command``), and ``c = -L u``, so the
loop transfer at an excited frequency is ``L = -C / U = -C / (C + D)`` with ``C``, ``D`` the
complex amplitudes at the excited frequencies over a whole number of the multisine's periods (after
the start-up transient has decayed), fitted by least squares together with a straight line that
takes the slow drift of the free flight. Pairing: the Autopilot's ``fin_pitch_command`` recorded at the end of
the step ``[t_(k-1), t_k]`` is the command held over that step, and the injection set at
``t_(k-1)`` is the one added over it: :func:`estimate_loop_transfer` takes the recorded command
at ``t_k`` with the injection of ``t_k - h``. Pure functions: no FMI code here; the
co-simulation that records ``c`` is :func:`flexcosim.runner.run_system` with ``signals=``.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import InputError


def multisine(frequencies_hz, amplitude_rad: float, seed: int = 0):
    """A multisine ``d(t) = sum a sin(2 pi f_i t + phi_i)`` with Schroeder phases (a low crest factor).

    Returns
    -------
    callable
        ``d(t)`` [rad] for a time [s] (float or array).
    """
    frequencies = np.asarray(frequencies_hz, dtype=float)
    if frequencies.size == 0 or not np.all(frequencies > 0.0):
        raise InputError("multisine frequencies must be > 0")
    n = frequencies.size
    phases = -math.pi * np.arange(1, n + 1) * np.arange(n) / n  # Schroeder
    amplitude = float(amplitude_rad)

    def signal(t):
        t = np.asarray(t, dtype=float)
        return amplitude * np.sin(2.0 * math.pi * frequencies[:, None] * np.atleast_1d(t)[None, :]
                                  + phases[:, None]).sum(axis=0).reshape(t.shape)

    return signal


def _coefficients(time_s: np.ndarray, values: np.ndarray, frequencies_hz: np.ndarray) -> np.ndarray:
    """Complex amplitudes ``a_i`` of ``values ~ c0 + c1 t + sum Re(a_i exp(j 2 pi f_i t))``: one
    least-squares fit of a line and the excited sinusoids together, so that the slow drift of the
    free flight is removed without taking anything from the excited frequencies."""
    t = time_s - time_s[0]
    phase = 2.0 * math.pi * frequencies_hz[None, :] * t[:, None]
    basis = np.hstack([np.ones((t.size, 1)), t[:, None] / max(t[-1], 1e-300), np.cos(phase), np.sin(phase)])
    solution = np.linalg.lstsq(basis, values, rcond=None)[0]
    n = frequencies_hz.size
    return solution[2:2 + n] - 1j * solution[2 + n:]


def estimate_loop_transfer(time_s, command_rad, injection_rad, frequencies_hz, start_s: float,
                           period_s: float, periods: int = 1) -> np.ndarray:
    """``L(f) = -C / (C + D)`` at the multisine's frequencies from recorded signals.

    Parameters
    ----------
    time_s : array_like
        Sample times [s] (uniform; the communication points).
    command_rad : array_like
        The recorded ``fin_pitch_command`` at those times [rad] (the command held over the
        step that ends there).
    injection_rad : array_like
        The injection applied over the same steps [rad] (the value set at the step's start).
    frequencies_hz : array_like
        The excited frequencies (whole multiples of ``1 / period_s``).
    start_s : float
        Start of the analysis window [s] (after the transient).
    period_s : float
        The multisine's period [s]; the window is ``periods`` periods long.
    """
    time_s = np.asarray(time_s, dtype=float)
    frequencies = np.asarray(frequencies_hz, dtype=float)
    dt = float(np.median(np.diff(time_s)))
    samples = int(round(periods * period_s / dt))
    first = int(np.searchsorted(time_s, start_s - 0.5 * dt))
    window = slice(first, first + samples)
    if first + samples > time_s.size:
        raise InputError(f"the record ends before {start_s + periods * period_s:g} s")
    t = time_s[window]
    c = _coefficients(t, np.asarray(command_rad, dtype=float)[window], frequencies)
    d = _coefficients(t, np.asarray(injection_rad, dtype=float)[window], frequencies)
    return -c / (c + d)
