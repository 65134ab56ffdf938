"""Figures of the stability analysis: SM_eff against qbar, the divergence boundary against Mach
with a flight path, and the eigenvalues of the speed-held system against qbar (SPEC section 7)."""

from __future__ import annotations

import math

import numpy as np

from . import new_figure, save_figure


def _mark(ax, value, label, color, style="--"):
    if value is not None and math.isfinite(value) and value > 0.0:
        ax.axvline(value, color=color, linestyle=style, linewidth=1.0, label=label)


def plot_effective_static_margin(curves: dict, path, mach: float, q_div_coupled_pa=None,
                                 q_div_single_plane_pa=None) -> None:
    """SM_eff of both planes and the static stiffnesses against the dynamic pressure.

    Parameters
    ----------
    curves : dict
        :func:`flexvehicle.stability.effective_static_margin` output.
    path : path-like
        PNG file.
    mach : float
    q_div_coupled_pa, q_div_single_plane_pa : float, optional
        Divergence pressures to mark [Pa].
    """
    q_mpa = np.asarray(curves["dynamic_pressure"]) / 1e6
    fig, axes = new_figure(2, 1, width_in=7.5, height_in=7.0, sharex=True)
    top, bottom = axes[0, 0], axes[1, 0]
    top.plot(q_mpa, curves["static_margin_pitch"], color="C0", label="pitch plane")
    top.plot(q_mpa, curves["static_margin_yaw"], color="C1", linestyle=":", linewidth=2.0, label="yaw plane")
    top.axhline(0.0, color="0.3", linewidth=0.8)
    top.set_ylabel("effective static margin [D]")
    top.set_title(f"Effective static margin and stiffness, Mach {mach:g}")
    bottom.plot(q_mpa, curves["pitch_stiffness"], color="C0", label="single plane: -Cm_alpha,eff")
    bottom.plot(q_mpa, curves["coupled_stiffness"], color="C3", label="coupled: smallest eigenvalue of K_eff")
    bottom.axhline(0.0, color="0.3", linewidth=0.8)
    bottom.set_ylabel("static stiffness per qbar S D [1/rad]")
    bottom.set_xlabel("dynamic pressure qbar [MPa]")
    for ax in (top, bottom):
        _mark(ax, None if q_div_coupled_pa is None else q_div_coupled_pa / 1e6, "coupled divergence", "C3")
        _mark(ax, None if q_div_single_plane_pa is None else q_div_single_plane_pa / 1e6,
              "single-plane divergence", "C0", ":")
        ax.legend(fontsize=8)
    save_figure(fig, path)


def plot_divergence_boundary(mach, boundaries: dict, path, flight_mach=None, flight_q_pa=None,
                             flight_label: str = "scenario A, rigid flight path", lost_mach=None) -> None:
    """Divergence dynamic pressure against Mach, with a flight path (qbar against Mach) overlaid.

    Parameters
    ----------
    mach : array_like
        Mach numbers of the boundary.
    boundaries : dict of str to array_like
        Label -> qbar_D [Pa] at each Mach number (non-finite values are not drawn).
    path : path-like
    flight_mach, flight_q_pa : array_like, optional
        The flight path.
    lost_mach : float, optional
        Mach number where the rigid vehicle loses coupled static stability (marked).
    """
    mach = np.asarray(mach, dtype=float)
    fig, axes = new_figure(1, 1, width_in=7.5, height_in=5.0)
    ax = axes[0, 0]
    for index, (label, values) in enumerate(boundaries.items()):
        values = np.asarray(values, dtype=float)
        shown = np.isfinite(values)
        ax.plot(mach[shown], values[shown] / 1e6, marker="o", markersize=3, color=f"C{index}", label=label)
    if flight_mach is not None and flight_q_pa is not None:
        ax.plot(np.asarray(flight_mach), np.asarray(flight_q_pa) / 1e6, color="k", linewidth=1.5, label=flight_label)
    if lost_mach is not None and math.isfinite(lost_mach):
        ax.axvline(lost_mach, color="0.4", linestyle="--", linewidth=1.0,
                   label=f"rigid coupled stability lost (M = {lost_mach:.3f})")
    ax.set_xlabel("Mach number")
    ax.set_ylabel("dynamic pressure [MPa]")
    ax.set_ylim(bottom=0.0)
    ax.set_title("Divergence boundary (stable below the curves)")
    ax.legend(fontsize=8)
    save_figure(fig, path)


def plot_eigenvalues(dynamic_pressures_pa, eigenvalues, path, mach: float, q_div_pa=None,
                     max_frequency_hz: float = 40.0) -> None:
    """Eigenvalues of the speed-held system against qbar: real parts, and the root locus.

    Parameters
    ----------
    dynamic_pressures_pa : array_like, shape (k,)
    eigenvalues : array_like, complex, shape (k, size)
    path : path-like
    mach : float
    q_div_pa : float, optional
        Boundary to mark [Pa].
    max_frequency_hz : float
        Only eigenvalues with |Im| / 2 pi below this are drawn (rigid and first elastic modes).
    """
    q_mpa = np.asarray(dynamic_pressures_pa, dtype=float) / 1e6
    values = np.asarray(eigenvalues)
    frequency = np.abs(values.imag) / (2.0 * np.pi)
    shown = frequency <= max_frequency_hz
    fig, axes = new_figure(1, 2, width_in=11.0, height_in=4.8)
    left, right = axes[0, 0], axes[0, 1]
    q_grid = np.broadcast_to(q_mpa[:, None], values.shape)
    by_frequency = left.scatter(q_grid[shown], values.real[shown], s=6, c=frequency[shown], cmap="viridis")
    fig.colorbar(by_frequency, ax=left).set_label("|imaginary part| / 2 pi [Hz]")
    left.axhline(0.0, color="0.3", linewidth=0.8)
    _mark(left, None if q_div_pa is None else q_div_pa / 1e6, "divergence / flutter", "C3")
    left.set_xlabel("dynamic pressure qbar [MPa]")
    left.set_ylabel("real part [1/s]")
    left.set_title(f"Eigenvalues (|f| <= {max_frequency_hz:g} Hz), Mach {mach:g}")
    if q_div_pa is not None:
        left.legend(fontsize=8)
    points = right.scatter(values.real[shown], values.imag[shown] / (2.0 * np.pi), s=6, c=q_grid[shown], cmap="plasma")
    right.axvline(0.0, color="0.3", linewidth=0.8)
    right.set_xlabel("real part [1/s]")
    right.set_ylabel("imaginary part / 2 pi [Hz]")
    right.set_title("Root locus")
    colorbar = fig.colorbar(points, ax=right)
    colorbar.set_label("qbar [MPa]")
    save_figure(fig, path)
