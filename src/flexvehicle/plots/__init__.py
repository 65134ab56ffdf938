"""Every figure of flexvehicle, one module per subject, all with the Agg backend.

- :mod:`flexvehicle.plots.ganam` -- MSE, OFP and PSE against the number of terms (paper Figs. 4-10)
- :mod:`flexvehicle.plots.modes` -- mode shapes and distributed properties (paper Fig. 3)
- :mod:`flexvehicle.plots.flight` -- rigid against elastic time histories (paper Figs. 11-15)
- :mod:`flexvehicle.plots.stability` -- SM_eff, divergence boundary and eigenvalues against qbar
"""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402


def new_figure(nrows: int = 1, ncols: int = 1, width_in: float = 7.0, height_in: float = 4.5, **kwargs):
    """A figure and axes with the house style (grid on, tight layout at save time)."""
    fig, axes = plt.subplots(nrows, ncols, figsize=(width_in, height_in), squeeze=False, **kwargs)
    for ax in axes.flat:
        ax.grid(True, alpha=0.35)
    return fig, axes


def save_figure(fig, path, dpi: int = 120) -> None:
    """Save a figure as PNG and release its memory."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
