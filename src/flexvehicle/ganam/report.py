"""The report of a fit: the paper's table (Tables 1-7) as markdown and CSV.

Columns: N, Term, MSE, OFP, PSE, J-hat, ERR, one row per ranked orthogonal function, each for
the orthogonal-function model made of the first N ranked functions (eqs. 51-53), plus CV-MSE
(the cross-validated MSE of the least-squares refit of the first N terms) when the size was
chosen by cross-validation. The row of the selected size is marked in bold in markdown, as in
the paper. Below the table: the residual MSE of the reported model (the least-squares refit of
the selected monomials, or the exact mapping), which differs from the table's MSE when the
one-shot functions of the selected terms hold further candidates.
"""

from __future__ import annotations

import csv
import os

from .model import TABLE_KEYS, GanamModel

HEADINGS = ("N", "Term", "MSE", "OFP", "PSE", "J-hat", "ERR")


def table_rows(model: GanamModel, rows: int | None = 10) -> list[dict]:
    """The first ``rows`` rows of the model's table (all for None), always including the selected one."""
    table = model.table
    if rows is None or rows >= len(table):
        return list(table)
    return list(table[: max(int(rows), model.n_selected)])


def _rule_text(model: GanamModel) -> str:
    if model.settings.get("cv_rule", "1se") == "min":
        return "CV-MSE minimum"
    return "one-standard-error rule: smallest N within one standard error of the minimum"


def table_markdown(model: GanamModel, rows: int | None = 10, digits: int = 6) -> str:
    """The paper's table as a markdown table (the selected size in bold).

    Parameters
    ----------
    model : GanamModel
        A fitted model (with its table).
    rows : int or None
        Rows to show (the paper shows 10); None for all.
    digits : int
        Decimals of the statistics (the paper prints 6).
    """
    with_cv = bool(model.table) and "cv_mse" in model.table[0]
    headings = HEADINGS + (("CV-MSE",) if with_cv else ())
    keys = ("mse", "ofp", "pse", "j_hat", "err") + (("cv_mse",) if with_cv else ())
    lines = [
        f"Terms ranked for {model.response} (m = {model.statistics.get('m', '?')}, "
        f"selected n = {model.n_selected}); MSE, OFP, PSE, J-hat and ERR of the orthogonal-function "
        f"model of the first N ranked functions (eqs. 51-53)"
        + (f"; CV-MSE: cross-validated MSE of the least-squares refit of the first N terms "
           f"(size by the {_rule_text(model)})" if with_cv else "")
        + ":",
        "",
        "| " + " | ".join(headings) + " |",
        "| " + " | ".join(["---:", ":---"] + ["---:"] * (len(headings) - 2)) + " |",
    ]
    for row in table_rows(model, rows):
        cells = [str(row["n"]), f"`{row['term']}`"] + [f"{row[key]:.{digits}f}" for key in keys]
        if row["n"] == model.n_selected:
            cells = [f"**{cell}**" for cell in cells]
        lines.append("| " + " | ".join(cells) + " |")
    if model.dependent:
        lines += ["", "Dependent candidates (skipped): " + ", ".join(f"`{t}`" for t in model.dependent)]
    statistics = model.statistics
    if "residual_mse" in statistics:
        what = ("exact mapping of the orthogonal-function model" if model.settings.get("coefficients") == "exact"
                else "least-squares refit of the selected monomials")
        lines += ["", f"Reported model ({what}): residual MSE {statistics['residual_mse']:.{digits}g}, "
                  f"rms {statistics['residual_rms']:.4g}, R^2 {statistics['r_squared']:.4f} "
                  f"(table MSE at n = {model.n_selected}: {statistics['mse']:.{digits}g})"]
    lines += ["", f"Model: `{model.equation()}`", ""]
    return "\n".join(lines)


def write_table_csv(model: GanamModel, path: str | os.PathLike, rows: int | None = None) -> None:
    """Write the table as CSV with columns ``n, term, mse, ofp, pse, j_hat, err`` (and ``cv_mse``), all rows by default."""
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        keys = TABLE_KEYS + (("cv_mse",) if model.table and "cv_mse" in model.table[0] else ())
        writer.writerow(keys)
        for row in table_rows(model, rows):
            writer.writerow([row["n"], row["term"]] + [repr(float(row[key])) for key in keys[2:]])


def write_table_markdown(model: GanamModel, path: str | os.PathLike, rows: int | None = 10) -> None:
    """Write :func:`table_markdown` to a file."""
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(f"# GANAM fit of {model.response}\n\n")
        handle.write(table_markdown(model, rows))
