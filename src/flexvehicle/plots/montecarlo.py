"""Monte Carlo figures: convergence of the probability of divergence, histograms, influence."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import new_figure, save_figure


def plot_montecarlo(rows: list[dict], summary: dict, config, out) -> list[str]:
    """Write ``convergence.png``, ``histograms.png`` and ``influence.png`` into ``out``; returns the names."""
    out = Path(out)
    rows = sorted(rows, key=lambda row: row["run"])
    written = []
    diverged = np.array([row["diverged"] for row in rows], dtype=float)
    n = np.arange(1, len(rows) + 1)

    # convergence of the estimate against N, with its Clopper-Pearson band
    fig, axes = new_figure(width_in=7.0, height_in=4.0)
    ax = axes[0, 0]
    points = summary["convergence"]
    ns = [p["n"] for p in points]
    ax.fill_between(ns, [p["ci95"][0] for p in points], [p["ci95"][1] for p in points], alpha=0.25,
                    label="95 % Clopper-Pearson interval")
    ax.plot(n, np.cumsum(diverged) / n, lw=1.2, label="estimate P(diverge)")
    ax.set_xscale("log")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("runs N")
    ax.set_ylabel("probability of divergence")
    low, high = summary["ci95_clopper_pearson"]
    ax.set_title(f"P = {summary['probability_of_divergence']:.3f} [{low:.3f}, {high:.3f}] after "
                 f"{summary['runs']} runs", fontsize=10)
    ax.legend(loc="best", fontsize=8)
    save_figure(fig, out / "convergence.png")
    written.append("convergence.png")

    # histograms: outcomes, then each dispersed input split by outcome
    inputs = [name for name in config.input_names if name != "turbulence_seed"]
    panels = [("max_abs_alpha", "max |alpha| [deg]"), ("t_divergence", "time of divergence [s]"),
              ("mach_at_divergence", "Mach at divergence"), ("max_nose_deflection", "max nose deflection [m]")]
    panels += [(name, f"{name} [{_unit(name)}]") for name in inputs]
    ncols = 3
    nrows = max(1, math.ceil(len(panels) / ncols))
    fig, axes = new_figure(nrows, ncols, width_in=10.0, height_in=2.6 * nrows)
    for ax, (name, label) in zip(axes.flat, panels):
        values = np.array([row[name] for row in rows], dtype=float)
        finite = np.isfinite(values)
        if not finite.any():
            ax.text(0.5, 0.5, "no values (no run diverged)" if "divergence" in name else "no values",
                    ha="center", va="center", transform=ax.transAxes, fontsize=8)
        else:
            bins = np.histogram_bin_edges(values[finite], bins=min(30, max(5, int(np.sqrt(finite.sum())))))
            ax.hist([values[finite & (diverged == 1)], values[finite & (diverged == 0)]], bins=bins, stacked=True,
                    label=["diverged", "bounded"], color=["tab:red", "tab:blue"], alpha=0.8)
        ax.set_xlabel(label, fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=7)
    save_figure(fig, out / "histograms.png")
    written.append("histograms.png")

    # inputs ranked by influence
    influence = summary["influence"]
    if influence:
        fig, axes = new_figure(width_in=7.0, height_in=0.45 * len(influence) + 1.5)
        ax = axes[0, 0]
        names = [entry["input"] for entry in influence][::-1]
        divergence = [entry["rank_correlation_diverged"] for entry in influence][::-1]
        alpha = [entry["rank_correlation_max_abs_alpha"] for entry in influence][::-1]
        y = np.arange(len(names))
        ax.barh(y + 0.2, np.nan_to_num(divergence), height=0.4, label="with divergence", color="tab:red")
        ax.barh(y - 0.2, np.nan_to_num(alpha), height=0.4, label="with max |alpha|", color="tab:blue")
        ax.set_yticks(y, names, fontsize=8)
        ax.axvline(0.0, color="k", lw=0.8)
        noise = summary.get("rank_correlation_noise_level")
        if noise is not None and math.isfinite(noise):
            for sign in (-1, 1):
                ax.axvline(sign * noise, color="0.4", lw=0.8, ls="--",
                           label=f"noise level of {summary['runs']} runs (5 %)" if sign > 0 else None)
        ax.set_xlim(-1, 1)
        ax.set_xlabel("Spearman rank correlation")
        ax.set_title("inputs ranked by influence", fontsize=10)
        ax.legend(fontsize=8, loc="lower right")
        save_figure(fig, out / "influence.png")
        written.append("influence.png")
    return written


def _unit(name: str) -> str:
    from ..montecarlo import QUANTITIES

    return QUANTITIES[name].unit if name in QUANTITIES else ""
