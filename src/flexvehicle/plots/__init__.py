"""Every figure of flexvehicle, one module per subject, all with the Agg backend.

- :mod:`flexvehicle.plots.ganam` -- MSE, OFP and PSE against the number of terms (paper Figs. 4-10)
- :mod:`flexvehicle.plots.modes` -- mode shapes and distributed properties (paper Fig. 3)
- :mod:`flexvehicle.plots.flight` -- rigid against elastic time histories (paper Figs. 11-15)
- :mod:`flexvehicle.plots.stability` -- SM_eff, divergence boundary and eigenvalues against qbar
"""

from __future__ import annotations

import contextlib


def _pyplot():
    """``matplotlib.pyplot`` with the Agg backend, imported at the first figure: a command that
    stops at an input error, or writes no figure, does not pay for importing matplotlib (about
    0.5 s of CPU per process). The backend is chosen once, at that first import, as it was at
    the import of this package before."""
    if not _PYPLOT:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        _PYPLOT.append(plt)
    return _PYPLOT[0]


_PYPLOT: list = []

#: The caption line :func:`save_figure` writes under every figure (see :func:`captioned`).
_CAPTION: list[str] = []


@contextlib.contextmanager
def captioned(text: str):
    """Within the block, every figure saved by :func:`save_figure` carries ``text`` as a small
    caption line at its bottom (the run's provenance: :func:`flexvehicle.provenance.caption`)."""
    _CAPTION.append(str(text))
    try:
        yield
    finally:
        _CAPTION.pop()


def new_figure(nrows: int = 1, ncols: int = 1, width_in: float = 7.0, height_in: float = 4.5, **kwargs):
    """A figure and axes with the house style (grid on, tight layout at save time)."""
    fig, axes = _pyplot().subplots(nrows, ncols, figsize=(width_in, height_in), squeeze=False, **kwargs)
    for ax in axes.flat:
        ax.grid(True, alpha=0.35)
    return fig, axes


def save_figure(fig, path, dpi: int = 120) -> None:
    """Save a figure as PNG and release its memory (with the caption of :func:`captioned`)."""
    if _CAPTION:
        fig.tight_layout(rect=(0.0, 0.035, 1.0, 1.0))
        fig.text(0.005, 0.005, _CAPTION[-1], fontsize=6, color="0.35", ha="left", va="bottom",
                 wrap=True)
        fig.savefig(path, dpi=dpi)
        _pyplot().close(fig)
        return
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    _pyplot().close(fig)
