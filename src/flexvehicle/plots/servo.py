"""Figures of the closed-loop aeroservoelastic analysis (SPEC section 10): the Bode chart of the
loop broken at the pitch actuator input, and the mode-1 margin against the gyro station with the
mode-1 slope shape."""

from __future__ import annotations

import math

import numpy as np

from . import new_figure, save_figure


def plot_loop_bode(analysis, path) -> None:
    """Gain and phase of ``L`` (negative feedback convention) with the bands, modes and crossovers.

    Parameters
    ----------
    analysis : flexvehicle.stability.servo.ServoAnalysis
    path : path-like
        PNG file.
    """
    f = np.asarray(analysis.frequencies_hz)
    response = np.asarray(analysis.loop_response)
    gain_db = 20.0 * np.log10(np.maximum(np.abs(response), 1e-300))
    phase_deg = np.degrees(np.unwrap(np.angle(response)))
    # Put the low-frequency phase in (-180, 180] so that -180 deg lines mean what they say.
    phase_deg -= 360.0 * np.round(phase_deg[0] / 360.0)
    fig, axes = new_figure(2, 1, width_in=8.0, height_in=7.0, sharex=True)
    top, bottom = axes[0, 0], axes[1, 0]
    top.semilogx(f, gain_db, color="C0", label=f"L, K = {analysis.params.rate_gain_s:g} s")
    top.axhline(0.0, color="0.3", linewidth=0.8)
    bottom.semilogx(f, phase_deg, color="C0")
    for level in range(-1440, 1441, 360):
        if phase_deg.min() - 30 <= level - 180 <= phase_deg.max() + 30:
            bottom.axhline(level - 180, color="0.3", linewidth=0.8, linestyle=":")
    for k, band in enumerate(analysis.modes):
        color = f"C{k + 1}"
        for ax in (top, bottom):
            ax.axvline(band.frequency_hz, color=color, linewidth=0.8, linestyle="--",
                       label=f"{band.name} ({band.plane}) {band.frequency_hz:.1f} Hz" if ax is top else None)
        if band.gain_margin_db is not None:
            top.plot([band.phase_crossover_hz], [-band.gain_margin_db], "v", color=color,
                     label=f"GM {band.name}: {band.gain_margin_db:.1f} dB")
    rigid = analysis.rigid
    if rigid.crossover_hz is not None:
        top.plot([rigid.crossover_hz], [0.0], "o", color="k",
                 label=f"rigid crossover {rigid.crossover_hz:.2f} Hz, PM {rigid.phase_margin_deg:.0f} deg")
    if rigid.gain_margin_db is not None:
        top.plot([rigid.phase_crossover_hz], [-rigid.gain_margin_db], "s", color="k",
                 label=f"GM rigid-only loop: {rigid.gain_margin_db:.1f} dB")
    rigid_response = getattr(analysis, "rigid_loop_response", None)
    if rigid_response is not None:
        rigid_phase = np.degrees(np.unwrap(np.angle(rigid_response)))
        rigid_phase -= 360.0 * np.round(rigid_phase[0] / 360.0)
        top.semilogx(f, 20.0 * np.log10(np.maximum(np.abs(rigid_response), 1e-300)), color="0.5", linestyle="--",
                     linewidth=1.0, label="rigid-only loop")
        bottom.semilogx(f, rigid_phase, color="0.5", linestyle="--", linewidth=1.0)
    critical = analysis.critical
    title = (f"Loop at the pitch actuator input: Mach {analysis.point.mach:g}, qbar "
             f"{analysis.point.dynamic_pressure_pa / 1e3:.0f} kPa, gyro at {analysis.imu_station_m:g} m"
             + (f", notch {analysis.params.notch_frequency_hz:g} Hz" if analysis.params.notch_on else ""))
    if math.isfinite(critical.rate_gain_s):
        title += (f"\nK_crit = {critical.rate_gain_s:.4g} s ({critical.mode} at {critical.frequency_hz:.1f} Hz); "
                  f"closed loop {'stable' if analysis.closed_loop_stable else 'UNSTABLE'} at K")
    top.set_title(title, fontsize=10)
    top.set_ylabel("|L| [dB]")
    bottom.set_ylabel("phase of L [deg]")
    bottom.set_xlabel("frequency [Hz] (up to the Nyquist frequency)")
    top.legend(fontsize=7, loc="lower left")
    save_figure(fig, path)


def plot_station_sweep(sweep: dict, path, imu_station_m: float, rate_gain_s: float, length_m: float,
                       mode1_frequency_hz: float | None = None) -> None:
    """Mode-1 gain margin and critical gain against the gyro station, mode-1 slope overlaid.

    Parameters
    ----------
    sweep : dict
        :func:`flexvehicle.stability.servo.station_sweep` output.
    path : path-like
    imu_station_m : float
        The analysed station (marked).
    rate_gain_s : float
    length_m : float
        Body length (axis range).
    mode1_frequency_hz : float, optional
    """
    s = np.asarray(sweep["station_m"])
    fig, axes = new_figure(2, 1, width_in=8.0, height_in=7.0, sharex=True)
    top, bottom = axes[0, 0], axes[1, 0]
    top.plot(s, sweep["mode1_gain_margin_db"], "o-", color="C0", markersize=3,
             label=f"mode-1 gain margin at K = {rate_gain_s:g} s")
    top.axhline(0.0, color="0.3", linewidth=0.8)
    top.set_ylabel("mode-1 gain margin [dB]")
    slope_axis = top.twinx()
    slope = np.asarray(sweep["mode1_slope_per_m"])
    fine = sweep.get("slope_station_m")
    if fine is not None:
        slope_axis.plot(fine, sweep["slope_fine_per_m"], color="C3", linewidth=1.2, label="mode-1 slope phi_1'(s)")
    else:
        slope_axis.plot(s, slope, color="C3", linewidth=1.2, label="mode-1 slope phi_1'(s)")
    slope_axis.axhline(0.0, color="C3", linewidth=0.5, linestyle=":")
    slope_axis.set_ylabel("mode-1 slope phi_1' [1/m]", color="C3")
    lines = top.get_legend_handles_labels()
    more = slope_axis.get_legend_handles_labels()
    top.legend(lines[0] + more[0], lines[1] + more[1], fontsize=8, loc="upper left")
    title = "Gyro station: mode-1 margin and critical rate gain"
    if mode1_frequency_hz:
        title += f" (mode 1 at {mode1_frequency_hz:.1f} Hz)"
    top.set_title(title, fontsize=10)
    gains = np.asarray(sweep["critical_rate_gain_s"], dtype=float)
    gains = np.where((gains > 0.0) & np.isfinite(gains), gains, np.nan)  # 0: unstable at K = 0
    modes = list(sweep["critical_mode"])
    kinds = sorted(set(modes))
    for k, kind in enumerate(kinds):
        mask = np.array([m == kind for m in modes])
        bottom.plot(s[mask], gains[mask], "o", markersize=4, color=f"C{k}", label=f"K_crit: {kind}")
    bottom.plot(s, gains, color="0.5", linewidth=0.8)
    if np.any(np.isfinite(gains)):
        bottom.set_yscale("log")
    else:
        bottom.text(0.5, 0.5, "unstable at K = 0 at every station", transform=bottom.transAxes, ha="center")
    bottom.axhline(rate_gain_s, color="k", linestyle="--", linewidth=0.8, label=f"K = {rate_gain_s:g} s")
    bottom.set_ylabel("critical rate gain K_crit [s]")
    bottom.set_xlabel("gyro station s_imu [m from the nose]")
    bottom.legend(fontsize=8)
    for ax in (top, bottom):
        ax.axvline(imu_station_m, color="0.4", linestyle=":", linewidth=1.0)
    bottom.set_xlim(0.0, length_m)
    save_figure(fig, path)


def _wrapped_phase(response: np.ndarray) -> np.ndarray:
    """Phase of ``L`` in (-360, 0] deg with nan at the wraps (so every -180 deg crossing meets the
    one critical point of the Nichols chart)."""
    phase = np.degrees(np.angle(response))
    phase = np.where(phase > 0.0, phase - 360.0, phase)
    jumps = np.abs(np.diff(phase)) > 180.0
    phase = phase.copy()
    phase[1:][jumps] = np.nan
    return phase


def _exclusion(ax, gain_db: float, phase_deg: float, color: str, label: str) -> None:
    """The diamond around (-180 deg, 0 dB) with corners at +-gain_db and -180 +- phase_deg."""
    from matplotlib.patches import Polygon

    corners = [(-180.0 - phase_deg, 0.0), (-180.0, gain_db), (-180.0 + phase_deg, 0.0), (-180.0, -gain_db)]
    ax.add_patch(Polygon(corners, closed=True, facecolor=color, edgecolor=color, alpha=0.18, label=label))


def plot_nichols(analysis, path, requirements=None) -> None:
    """Nichols chart of the full loop and the rigid-only loop with the requirement regions.

    The rigid requirement (gain and phase margin) and the structural ones (gain margin of a
    gain-stabilized mode, phase margin of a phase-stabilized one) are drawn as exclusion
    diamonds around the critical point; the crossings of each band are marked.

    Parameters
    ----------
    analysis : flexvehicle.stability.servo.ServoAnalysis
    path : path-like
    requirements : flexvehicle.stability.servo.MarginRequirements, optional
    """
    from ..stability.servo import MarginRequirements

    requirements = requirements or MarginRequirements()
    response = np.asarray(analysis.loop_response)
    f = np.asarray(analysis.frequencies_hz)
    fig, axes = new_figure(1, 1, width_in=8.0, height_in=6.5)
    ax = axes[0, 0]
    _exclusion(ax, requirements.structural_gain_margin_db, requirements.structural_phase_margin_deg, "C3",
               f"structural: {requirements.structural_gain_margin_db:g} dB (gain-stab.) / "
               f"{requirements.structural_phase_margin_deg:g} deg (phase-stab.)")
    _exclusion(ax, requirements.rigid_gain_margin_db, requirements.rigid_phase_margin_deg, "C1",
               f"rigid: {requirements.rigid_gain_margin_db:g} dB / {requirements.rigid_phase_margin_deg:g} deg")
    gain = 20.0 * np.log10(np.maximum(np.abs(response), 1e-300))
    ax.plot(_wrapped_phase(response), gain, color="C0", linewidth=1.2, label=f"full loop, K = {analysis.params.rate_gain_s:g} s")
    rigid_response = getattr(analysis, "rigid_loop_response", None)
    if rigid_response is not None:
        ax.plot(_wrapped_phase(np.asarray(rigid_response)), 20.0 * np.log10(np.maximum(np.abs(rigid_response), 1e-300)),
                color="0.45", linestyle="--", linewidth=1.0, label="rigid-only loop")
    for k, band in enumerate(analysis.modes):
        inside = (f >= band.band_hz[0]) & (f <= band.band_hz[1])
        peak = int(np.argmax(np.where(inside, gain, -np.inf)))
        ax.plot([_wrapped_phase(response[[peak]])[0]], [gain[peak]], "o", color=f"C{k + 4}", markersize=5,
                label=f"{band.name} peak {gain[peak]:.1f} dB ({band.stabilization}-stabilized)")
    ax.plot([-180.0], [0.0], "k+", markersize=12)
    ax.set_xlim(-360.0, 0.0)
    ax.set_ylim(max(-60.0, float(np.nanmin(gain[np.isfinite(gain)])) - 5) if np.any(np.isfinite(gain)) else -60, 
                max(20.0, float(np.nanmax(gain)) + 5.0) if np.any(np.isfinite(gain)) else 20.0)
    ax.set_xticks(np.arange(-360, 1, 45))
    ax.set_xlabel("phase of L [deg] (wrapped to (-360, 0])")
    ax.set_ylabel("|L| [dB]")
    ax.set_title(f"Nichols chart, loop at the pitch actuator input: Mach {analysis.point.mach:g}, gyro at "
                 f"{analysis.imu_station_m:g} m" + (f", notch {analysis.params.notch_frequency_hz:g} Hz"
                                                     if analysis.params.notch_on else ""), fontsize=10)
    ax.legend(fontsize=7, loc="lower left")
    save_figure(fig, path)


def plot_window_sweep(rows: list, x, xlabel: str, path, rate_gain_s: float, title: str) -> None:
    """The stable window [K_min, K_max] and the margins at the rate gain along a sweep.

    Parameters
    ----------
    rows : list of dict
        :func:`flexvehicle.stability.servo.window_sweep` output.
    x : array_like
        Abscissa of each row (time [s] or Mach).
    xlabel, title : str
    path : path-like
    rate_gain_s : float
        The gain of the margins (drawn across the window).
    """
    x = np.asarray(x, dtype=float)

    def column(name):
        return np.array([np.nan if row[name] is None else float(row[name]) for row in rows])

    k_min, k_max = column("k_min_s"), column("k_max_s")
    empty = ~np.isfinite(k_min)  # no stable gain (None in JSON, nan here)
    k_max = np.where(~empty & ~np.isfinite(k_max), 100.0, k_max)  # stable up to the scan's end
    k_max[empty] = np.nan
    fig, axes = new_figure(2, 1, width_in=8.0, height_in=7.0, sharex=True)
    top, bottom = axes[0, 0], axes[1, 0]
    shown_min = np.where(empty, np.nan, np.maximum(k_min, 1e-4))
    top.fill_between(x, np.where(empty, 1e-4, shown_min), np.where(empty, 1e-4, k_max), where=~empty, color="C2",
                     alpha=0.25, label="stable window [K_min, K_max] (K_min = 0 drawn at 1e-4)")
    lower = sorted({r["lower_mode"] for r, e in zip(rows, empty) if not e and r["k_min_s"] > 0})
    upper = sorted({r["upper_mode"] for r, e in zip(rows, empty) if not e})
    top.plot(x, shown_min, "v-", color="C3", label="K_min" + (f" ({', '.join(lower)})" if lower else ""))
    top.plot(x, k_max, "^-", color="C0", label="K_max" + (f" ({', '.join(upper)})" if upper else ""))
    if np.any(empty):
        top.plot(x[empty], np.full(empty.sum(), 1e-2), "s", color="k", markersize=7,
                 label="no stable rate gain (K <= 100 s)")
    top.axhline(rate_gain_s, color="k", linestyle="--", linewidth=1.0, label=f"K = {rate_gain_s:g} s")
    top.set_yscale("log")
    top.set_ylabel("rate gain K [s]")
    top.set_title(title, fontsize=10)
    top.legend(fontsize=7, loc="upper right")
    bottom.plot(x, column("rigid_gain_margin_db"), "o-", color="C1", label="rigid GM [dB]")
    bottom.plot(x, column("mode1_gain_margin_db"), "s-", color="C4", label="bending 1 GM [dB]")
    bottom.axhline(6.0, color="C1", linestyle=":", linewidth=0.8)
    bottom.axhline(8.0, color="C4", linestyle=":", linewidth=0.8)
    bottom.set_ylabel("gain margin at K [dB]")
    twin = bottom.twinx()
    twin.plot(x, column("rigid_phase_margin_deg"), "o--", color="C5", label="rigid PM [deg]")
    twin.plot(x, column("mode1_phase_margin_deg"), "s--", color="C6", label="bending 1 PM [deg]")
    twin.set_ylabel("phase margin at K [deg]")
    unstable = np.array([not row["stable_at_gain"] for row in rows])
    if np.any(unstable):
        bottom.plot(x[unstable], np.zeros(unstable.sum()), "x", color="r", markersize=10, label="closed loop UNSTABLE at K")
    lines, more = bottom.get_legend_handles_labels(), twin.get_legend_handles_labels()
    bottom.legend(lines[0] + more[0], lines[1] + more[1], fontsize=7, loc="lower left")
    bottom.set_xlabel(xlabel)
    save_figure(fig, path)
