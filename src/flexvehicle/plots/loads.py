"""Loads envelope along the body: largest bending moment, shear and torque over a flight."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from . import new_figure, save_figure
from .flight import _style

#: (envelope column, axis label, factor from SI to the plotted unit)
ENVELOPE_PANELS = (
    ("max_bending", "max |M| = max sqrt(M_y^2 + M_z^2) [kN m]", 1e-3),
    ("max_shear", "max |V| = max sqrt(V_y^2 + V_z^2) [kN]", 1e-3),
    ("max_abs_torque", "max |T| = max |M_x| [N m]", 1.0),
)


def plot_loads_envelope(envelopes: Mapping[str, np.ndarray], out_dir, title: str = "",
                        stations_m=()) -> Path:
    """Write ``loads_envelope.png``: bending, shear and torque envelopes against station.

    Parameters
    ----------
    envelopes : mapping
        Run label to its envelope table (:meth:`flexvehicle.loads.LoadRecorder.envelope`).
    out_dir : path
        Folder of the file.
    title : str
        Text in front of the figure title.
    stations_m : sequence of float
        Stations of the recorded load columns, marked on the axes.
    """
    fig, axes = new_figure(3, 1, height_in=8.0, sharex=True)
    for row, (column, label, factor) in enumerate(ENVELOPE_PANELS):
        ax = axes[row, 0]
        for index, (run, table) in enumerate(envelopes.items()):
            ax.plot(table["station"], factor * table[column], label=run, **_style(run, index))
        for station in stations_m:
            ax.axvline(station, color="0.6", linewidth=0.8, linestyle=":")
        ax.set_ylabel(label, fontsize=8)
    axes[0, 0].set_title(f"{title}internal loads envelope over the flight (force summation)")
    axes[0, 0].legend()
    axes[-1, 0].set_xlabel("station from the nose s [m]")
    path = Path(out_dir) / "loads_envelope.png"
    save_figure(fig, path)
    return path
