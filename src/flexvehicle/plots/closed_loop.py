"""Closed-loop runs (SPEC section 10): fin deflections, gyro rates and bending coordinates."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..closed_loop import DEFAULT_WINDOW_S, oscillation_envelope
from ..limits import staged_file
from . import new_figure, save_figure

_DEG = np.degrees(1.0)


def _plot_columns(ax, table, columns, factor, ylabel):
    names = table.dtype.names or ()
    for column, style in columns:
        if column in names:
            ax.plot(table["time"], factor * table[column], label=column, linewidth=0.8, **style)
    ax.set_ylabel(ylabel)
    ax.legend(loc="upper right", fontsize="small", ncol=3)


def plot_closed_loop(runs: Mapping[str, np.ndarray], out_dir, title: str = "",
                     window_s: float = DEFAULT_WINDOW_S) -> list[Path]:
    """Write ``closed_loop_<label>.png`` per run and ``bending_envelope.png`` for all runs.

    Parameters
    ----------
    runs : mapping
        Label to a structured array with ``time`` [s], the fin positions ``fin_pitch``,
        ``fin_yaw``, ``fin_roll`` [rad], the gyro rates ``imu_p``, ``imu_q``, ``imu_r`` [rad/s]
        and bending coordinates ``zeta_1``, ``eta_1`` [m] (missing columns are left out).
    out_dir : path
    title : str
        Text in front of every figure title.
    window_s : float
        Window of the oscillation envelope [s] (:func:`flexvehicle.closed_loop.oscillation_envelope`).

    Returns
    -------
    list of pathlib.Path
    """
    out_dir = Path(out_dir)
    written = []
    blue, red, green = dict(color="tab:blue"), dict(color="tab:red"), dict(color="tab:green")
    for label, table in runs.items():
        fig, axes = new_figure(3, 1, height_in=8.0, sharex=True)
        _plot_columns(axes[0, 0], table, (("fin_pitch", blue), ("fin_yaw", red), ("fin_roll", green)), _DEG,
                      "fin deflection [deg]")
        _plot_columns(axes[1, 0], table, (("imu_q", blue), ("imu_r", red), ("imu_p", green)), _DEG,
                      "gyro rate at the IMU [deg/s]")
        _plot_columns(axes[2, 0], table, (("zeta_1", blue), ("eta_1", red)), 1e3,
                      "bending mode 1 [mm nose]")
        axes[0, 0].set_title(f"{title}{label}: fins, gyro, bending mode 1", fontsize="medium")
        axes[2, 0].set_xlabel("time [s]")
        path = staged_file(out_dir, f"closed_loop_{label}.png", "run name")
        save_figure(fig, path)
        written.append(path)

    fig, axes = new_figure()
    ax = axes[0, 0]
    for index, (label, table) in enumerate(runs.items()):
        names = table.dtype.names or ()
        for column, linestyle in (("zeta_1", "-"), ("eta_1", ":")):
            if column in names and np.any(table[column] != 0.0):
                centres, envelope = oscillation_envelope(table["time"], table[column], window_s)
                positive = envelope > 0.0
                ax.semilogy(centres[positive], 1e3 * envelope[positive], linestyle=linestyle, marker=".",
                            color=f"C{index}", label=f"{label} {column}")
    ax.set_xlabel("time [s]")
    ax.set_ylabel(f"peak-to-peak per {window_s:g} s window [mm]")
    ax.set_title(f"{title}oscillation envelope of bending mode 1")
    ax.legend(fontsize="small")
    path = out_dir / "bending_envelope.png"
    save_figure(fig, path)
    written.append(path)
    return written
