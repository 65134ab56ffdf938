"""MSE, OFP and PSE against the number of orthogonal modeling functions (paper Figs. 4-10)."""

from __future__ import annotations

import os

from . import new_figure, save_figure


def plot_pse(model, path: str | os.PathLike, rows: int | None = None, log_scale: bool = False) -> None:
    """Plot a fit's MSE, OFP and PSE versus the number of terms, marking the selected size.

    Parameters
    ----------
    model : flexvehicle.ganam.GanamModel
        A fitted model with its table (eqs. 51-53).
    path : path
        PNG file to write.
    rows : int, optional
        Number of ranked terms to show (all by default).
    log_scale : bool
        Logarithmic ordinate (useful when MSE falls by decades).
    """
    table = model.table if rows is None else model.table[: max(int(rows), model.n_selected)]
    if not table:
        raise ValueError(f"model {model.response} has no fit table to plot")
    n = [row["n"] for row in table]
    fig, axes = new_figure()
    ax = axes[0, 0]
    ax.plot(n, [row["mse"] for row in table], "o-", label="MSE")
    ax.plot(n, [row["ofp"] for row in table], "s--", label="OFP")
    ax.plot(n, [row["pse"] for row in table], "^-", label="PSE")
    chosen = model.n_selected
    if 1 <= chosen <= len(table):
        ax.axvline(chosen, color="0.5", linestyle=":", linewidth=1.0)
        ax.plot([chosen], [table[chosen - 1]["pse"]], "o", markersize=11, markerfacecolor="none", color="k",
                label=f"selected: {chosen} terms")
    if log_scale:
        ax.set_yscale("log")
    ax.set_xlabel("number of orthogonal modeling functions n")
    ax.set_ylabel(f"{model.response}: MSE, OFP, PSE")
    settings = model.settings
    ax.set_title(
        f"{model.response}: MSE, OFP, PSE versus number of terms "
        f"(k = {settings.get('k', '?')}, sigma0^2 = {settings.get('sigma', '?')})",
        fontsize=10,
    )
    ax.set_xticks(n)
    ax.legend()
    save_figure(fig, path)
