"""Time histories of rigid against elastic flights: the paper's Figs. 11-15, plus altitude and Mach."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from . import new_figure, save_figure

#: (file stem, column, axis label, factor from SI to the plotted unit, paper figure)
FLIGHT_FIGURES = (
    ("fig11_alpha", "alpha", "angle of attack alpha [deg]", np.degrees(1.0), "Fig. 11"),
    ("fig12_beta", "beta", "sideslip angle beta [deg]", np.degrees(1.0), "Fig. 12"),
    ("fig13_pitch_rate", "q", "pitch rate q [deg/s]", np.degrees(1.0), "Fig. 13"),
    ("fig14_yaw_rate", "r", "yaw rate r [deg/s]", np.degrees(1.0), "Fig. 14"),
    ("fig15_dynamic_pressure", "dynamic_pressure", "dynamic pressure [MPa]", 1e-6, "Fig. 15"),
)

_STYLES = {"rigid": dict(color="tab:blue", linestyle="-"), "elastic": dict(color="tab:red", linestyle="-")}


def _style(label: str, index: int) -> dict:
    return _STYLES.get(label, dict(color=f"C{index + 2}", linestyle="--"))


def _column(table, name: str):
    """``table[name]``, or a co-simulation's ``Component.name`` column (flexcosim names a variable
    recorded at two components by both: the vehicle's altitude feeds ThrustAtmosphere and Wind)."""
    names = table.dtype.names
    if name in names:
        return table[name]
    return table[next(n for n in names if n.endswith(f".{name}"))]


def plot_flight_comparison(runs: Mapping[str, np.ndarray], out_dir, title: str = "") -> list[Path]:
    """Write the PNGs of alpha, beta, q, r and qbar against time with every run overlaid.

    Parameters
    ----------
    runs : mapping
        Label (e.g. ``"rigid"``, ``"elastic"``) to a structured array with ``time`` [s] and the
        columns ``alpha``, ``beta`` [rad], ``q``, ``r`` [rad/s], ``dynamic_pressure`` [Pa],
        ``altitude`` [m] and ``mach``.
    out_dir : path
        Folder for the files (``fig11_alpha.png`` ... ``fig15_dynamic_pressure.png`` and
        ``altitude_mach.png``).
    title : str
        Text in front of every figure title.

    Returns
    -------
    list of pathlib.Path
        The files written.
    """
    out_dir = Path(out_dir)
    written = []
    for stem, column, ylabel, factor, figure_name in FLIGHT_FIGURES:
        fig, axes = new_figure()
        ax = axes[0, 0]
        for index, (label, table) in enumerate(runs.items()):
            ax.plot(table["time"], factor * table[column], label=label, **_style(label, index))
        ax.set_xlabel("time [s]")
        ax.set_ylabel(ylabel)
        ax.set_title(f"{title}{ylabel.split(' [')[0]} ({figure_name} of the paper)")
        ax.legend()
        path = out_dir / f"{stem}.png"
        save_figure(fig, path)
        written.append(path)

    fig, axes = new_figure(2, 1, height_in=6.0, sharex=True)
    for index, (label, table) in enumerate(runs.items()):
        axes[0, 0].plot(table["time"], _column(table, "altitude"), label=label, **_style(label, index))
        axes[1, 0].plot(table["time"], table["mach"], label=label, **_style(label, index))
    axes[0, 0].set_ylabel("altitude [m]")
    axes[0, 0].set_title(f"{title}altitude and Mach number")
    axes[0, 0].legend()
    axes[1, 0].set_ylabel("Mach number")
    axes[1, 0].set_xlabel("time [s]")
    path = out_dir / "altitude_mach.png"
    save_figure(fig, path)
    written.append(path)
    return written
