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
or deflection limit caps it in a limit cycle. The growth rate sigma [1/s] is an exponential fit
``envelope ~ exp(sigma t)`` (least squares on the logarithm) to the window envelopes after the
first window, up to where the envelope first reaches :data:`SATURATION_FRACTION` of its largest
value (beyond it the limits saturate the growth; the fit is then an estimate of the unstable
eigenvalue's real part), or over all windows when the largest envelope is the first fitted one
(decay or a limit cycle reached at once). The verdict: *grew* when the fitted envelope changes by
more than a factor :data:`SUSTAIN_FACTOR` over the fitted span with sigma > 0, *decayed* when
it does with sigma < 0, *sustained* otherwise (neither: a limit cycle or a neutral mode).
Sampling: windows of ``window_s`` need several samples per mode period for a sharp amplitude;
with the co-simulation's default 10 ms recording a 25 Hz mode is sampled at scattered phases, so
the peak-to-peak still measures the amplitude to within some 10 %.
"""

from __future__ import annotations

import math

import numpy as np

#: The exponential fit stops where the envelope first reaches this fraction of its largest value.
SATURATION_FRACTION = 0.7
#: A fitted change of the envelope within this factor (either way) over the fit is "sustained".
SUSTAIN_FACTOR = 1.25
#: Default window [s] of the envelope plots (several periods of the first bending mode, 20-26 Hz).
DEFAULT_WINDOW_S = 0.25
#: Window [s] of the growth fit: two and a half mode-1 periods, short enough to see the
#: exponential phase of a fast-growing mode before the fin limits saturate it.
GROWTH_WINDOW_S = 0.1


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


def growth_of(time_s, values, window_s: float = GROWTH_WINDOW_S) -> dict:
    """Growth summary of one coordinate (module docstring).

    Returns
    -------
    dict
        ``initial``, ``peak`` (largest after the first window), ``final`` envelopes [units of
        ``values``], ``t_peak`` [s], ``growth_rate`` sigma [1/s] of the exponential fit (None with
        fewer than two usable windows), ``fit_s`` (its time span [start, end]), ``verdict``
        (``"grew"``, ``"sustained"`` or ``"decayed"``) and ``grew`` (verdict == "grew").
    """
    centres, envelope = oscillation_envelope(time_s, values, window_s)
    empty = {"initial": None, "peak": None, "final": None, "t_peak": None, "growth_rate": None, "fit_s": None,
             "verdict": None, "grew": False}
    if envelope.size < 2:
        return empty
    initial, final = float(envelope[0]), float(envelope[-1])
    first = 1 if envelope.size >= 3 else 0
    later = envelope[first:]
    peak_index = first + int(np.argmax(later))
    peak = float(envelope[peak_index])
    end = first + int(np.argmax(later >= SATURATION_FRACTION * peak))
    if end - first < 1:  # the largest envelope comes first: decay or an early limit cycle
        end = envelope.size - 1
    span = slice(first, end + 1)
    t, e = centres[span], envelope[span]
    usable = e > 0.0
    rate = fit = None
    verdict = "sustained"
    if usable.sum() >= 2:
        rate = float(np.polyfit(t[usable], np.log(e[usable]), 1)[0])
        fit = [float(t[usable][0]), float(t[usable][-1])]
        change = rate * (fit[1] - fit[0])
        if change > math.log(SUSTAIN_FACTOR):
            verdict = "grew"
        elif change < -math.log(SUSTAIN_FACTOR):
            verdict = "decayed"
    elif peak == 0.0:
        verdict = "decayed"
    return {"initial": initial, "peak": peak, "final": final, "t_peak": float(centres[peak_index]),
            "growth_rate": rate, "fit_s": fit, "verdict": verdict, "grew": verdict == "grew"}


def bending_coordinates(names) -> list[str]:
    """The bending coordinates ``zeta_i``, ``eta_i`` among column names, in mode order."""
    found = [name for name in names if name.split("_")[0] in ("zeta", "eta") and name.count("_") == 1
             and name.split("_")[1].isdigit()]
    return sorted(found, key=lambda name: (int(name.split("_")[1]), name.startswith("eta")))


def bending_growth(table, window_s: float = GROWTH_WINDOW_S) -> dict:
    """Per bending coordinate of a run's table, :func:`growth_of`, and whether any grew.

    Parameters
    ----------
    table : numpy.ndarray
        Structured array with ``time`` and bending coordinates ``zeta_i``, ``eta_i`` [m].

    Returns
    -------
    dict
        ``{"coordinates": {"zeta_1": {...}, ...}, "grew": [names that grew], "sustained": [names
        neither growing nor decaying], "any_grew": bool, "all_decayed": bool, "window_s": ..}`` (coordinates that are identically zero are left out: modes not carried).
    """
    names = table.dtype.names or ()
    coordinates = {}
    for name in bending_coordinates(names):
        values = np.asarray(table[name], dtype=float)
        if not np.any(values != 0.0) or not np.all(np.isfinite(values)):
            continue
        coordinates[name] = growth_of(table["time"], values, window_s)
    grew = [name for name, result in coordinates.items() if result["verdict"] == "grew"]
    sustained = [name for name, result in coordinates.items() if result["verdict"] == "sustained"]
    return {"coordinates": coordinates, "grew": grew, "sustained": sustained, "any_grew": bool(grew),
            "all_decayed": all(result["verdict"] == "decayed" for result in coordinates.values()),
            "window_s": window_s}


def format_growth(results: dict[str, dict]) -> str:
    """Readable lines: per run, which bending coordinates grew, were sustained or decayed, with
    the envelopes and the fitted growth rate of each."""
    lines = []
    for label, result in results.items():
        parts = []
        for name, growth in result["coordinates"].items():
            if growth["initial"] is None:
                continue
            rate = "" if growth["growth_rate"] is None else f", sigma {growth['growth_rate']:+.2f} 1/s"
            parts.append(f"{name}: {growth['verdict']}{rate} (first window {growth['initial']:.2e} m, later max "
                         f"{growth['peak']:.2e} m, last {growth['final']:.2e} m)")
        sustained = result.get("sustained", [])
        if result["any_grew"]:
            verdict = "bending GREW: " + ", ".join(result["grew"])
        elif sustained:
            verdict = "bending sustained (neither growing nor decaying): " + ", ".join(sustained)
        else:
            verdict = "every bending mode decayed"
        lines.append(f"{label}: {verdict}")
        lines.extend(f"    {part}" for part in parts)
    return "\n".join(lines)
