"""Closed-loop runs: did a bending mode grow? (SPEC section 10)

A run of the vehicle with the autopilot (monolithic, :func:`flexvehicle.simulate.simulate` with
``autopilot=``, or co-simulated through the Autopilot FMU) records the bending coordinates
``zeta_i`` and ``eta_i``. :func:`oscillation_envelope` measures, in successive windows, the
peak-to-peak amplitude of a coordinate after removing its straight-line trend in each window
(the quasi-static deflection under the slowly varying load); :func:`bending_growth` applies it to
every bending coordinate of a table and says whether the oscillation grew.

Criterion: the elastic coordinates start at zero, so the first window holds the start-up
transient (the initial angle of attack deflects the body and rings its modes). A stable loop
lets that ring decay; an unstable one makes it grow exponentially until the fin actuator's rate
or deflection limit caps it in a limit cycle. A coordinate *grew* when, after the first window,
its envelope exceeds :data:`GROWTH_FACTOR` times the first window's, or when the last window's
is still at least :data:`SUSTAIN_FRACTION` of the first window's (it did not decay: a limit
cycle reached within the first window). The growth rate [1/s] is the least-squares slope of the
logarithm of the envelope against time over the windows up to its peak (positive: growing).
Sampling: windows of ``window_s`` need several samples per mode period for a sharp amplitude;
with the co-simulation's default 10 ms recording a 25 Hz mode is sampled at scattered phases, so
the peak-to-peak still measures the amplitude to within some 10 %.
"""

from __future__ import annotations

import math

import numpy as np

#: Envelope growth after the first window that counts as growth.
GROWTH_FACTOR = 2.0
#: A last-window envelope at least this fraction of the first window's counts as "did not decay".
SUSTAIN_FRACTION = 0.5
#: Default window [s] (several periods of the first bending mode, 20-26 Hz).
DEFAULT_WINDOW_S = 0.25


def oscillation_envelope(time_s, values, window_s: float = DEFAULT_WINDOW_S) -> tuple[np.ndarray, np.ndarray]:
    """Peak-to-peak amplitude of ``values`` in successive windows, each detrended by a line fit.

    Parameters
    ----------
    time_s, values : array_like
        Samples (time increasing).
    window_s : float
        Window length [s].

    Returns
    -------
    centres_s, envelope : numpy.ndarray
        Window centres [s] and peak-to-peak amplitudes (units of ``values``); windows with fewer
        than 3 samples are left out.
    """
    time_s = np.asarray(time_s, dtype=float)
    values = np.asarray(values, dtype=float)
    if not (math.isfinite(window_s) and window_s > 0.0):
        raise ValueError(f"window_s = {window_s!r} must be > 0")
    start = time_s[0] if time_s.size else 0.0
    index = np.floor((time_s - start) / window_s + 1e-9).astype(int) if time_s.size else np.zeros(0, int)
    centres, envelope = [], []
    for k in np.unique(index):
        mask = index == k
        if mask.sum() < 3:
            continue
        t, y = time_s[mask], values[mask]
        slope, offset = np.polyfit(t - t.mean(), y, 1)
        residual = y - (offset + slope * (t - t.mean()))
        centres.append(start + (k + 0.5) * window_s)
        envelope.append(float(np.ptp(residual)))
    return np.asarray(centres), np.asarray(envelope)


def growth_of(time_s, values, window_s: float = DEFAULT_WINDOW_S) -> dict:
    """Growth summary of one coordinate (module docstring): ``initial``, ``peak``, ``final``
    envelopes, ``t_peak`` [s], ``growth_rate`` [1/s] and ``grew``."""
    centres, envelope = oscillation_envelope(time_s, values, window_s)
    if envelope.size < 2:
        return {"initial": None, "peak": None, "final": None, "t_peak": None, "growth_rate": None, "grew": False}
    initial, final = float(envelope[0]), float(envelope[-1])
    later = envelope[1:]
    peak_index = 1 + int(np.argmax(later))
    peak = float(envelope[peak_index])
    grew = bool(peak > GROWTH_FACTOR * initial or final >= SUSTAIN_FRACTION * initial) and peak > 0.0
    positive = envelope[: peak_index + 1] > 0.0
    rate = None
    if grew and positive.sum() >= 2 and peak_index >= 1:
        rate = float(np.polyfit(centres[: peak_index + 1][positive], np.log(envelope[: peak_index + 1][positive]), 1)[0])
    elif not grew:
        tail = envelope > 0.0
        if tail.sum() >= 2:
            rate = float(np.polyfit(centres[tail], np.log(envelope[tail]), 1)[0])
    return {"initial": initial, "peak": peak, "final": final, "t_peak": float(centres[peak_index]),
            "growth_rate": rate, "grew": grew}


def bending_coordinates(names) -> list[str]:
    """The bending coordinates ``zeta_i``, ``eta_i`` among column names, in mode order."""
    found = [name for name in names if name.split("_")[0] in ("zeta", "eta") and name.count("_") == 1
             and name.split("_")[1].isdigit()]
    return sorted(found, key=lambda name: (int(name.split("_")[1]), name.startswith("eta")))


def bending_growth(table, window_s: float = DEFAULT_WINDOW_S) -> dict:
    """Per bending coordinate of a run's table, :func:`growth_of`, and whether any grew.

    Parameters
    ----------
    table : numpy.ndarray
        Structured array with ``time`` and bending coordinates ``zeta_i``, ``eta_i`` [m].

    Returns
    -------
    dict
        ``{"coordinates": {"zeta_1": {...}, ...}, "grew": [names that grew], "any_grew": bool,
        "window_s": ..}`` (coordinates that are identically zero are left out: modes not carried).
    """
    names = table.dtype.names or ()
    coordinates = {}
    for name in bending_coordinates(names):
        values = np.asarray(table[name], dtype=float)
        if not np.any(values != 0.0) or not np.all(np.isfinite(values)):
            continue
        coordinates[name] = growth_of(table["time"], values, window_s)
    grew = [name for name, result in coordinates.items() if result["grew"]]
    return {"coordinates": coordinates, "grew": grew, "any_grew": bool(grew), "window_s": window_s}


def format_growth(results: dict[str, dict]) -> str:
    """Readable lines: per run, whether a bending mode grew, with the envelopes of the first modes."""
    lines = []
    for label, result in results.items():
        parts = []
        for name, growth in result["coordinates"].items():
            if growth["initial"] is None:
                continue
            rate = "" if growth["growth_rate"] is None else f", {growth['growth_rate']:+.2f} 1/s"
            parts.append(f"{name}: first window {growth['initial']:.2e} m, later max {growth['peak']:.2e} m, "
                         f"last {growth['final']:.2e} m{rate}")
        verdict = ("bending GREW: " + ", ".join(result["grew"])) if result["any_grew"] else "no bending mode grew"
        lines.append(f"{label}: {verdict}")
        lines.extend(f"    {part}" for part in parts)
    return "\n".join(lines)
