"""The report of a fit: the paper's table (Tables 1-7) as markdown and CSV.

Columns: N, Term, MSE, OFP, PSE, J-hat, ERR, one row per ranked orthogonal function, each for
the model made of the first N ranked functions (eqs. 51-53). The row of the selected size is
marked in bold in markdown, as in the paper.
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
    lines = [
        f"Terms ranked for {model.response} (m = {model.statistics.get('m', '?')}, "
        f"selected n = {model.n_selected}):",
        "",
        "| " + " | ".join(HEADINGS) + " |",
        "| " + " | ".join(["---:", ":---"] + ["---:"] * 5) + " |",
    ]
    for row in table_rows(model, rows):
        cells = [str(row["n"]), f"`{row['term']}`"] + [
            f"{row[key]:.{digits}f}" for key in ("mse", "ofp", "pse", "j_hat", "err")
        ]
        if row["n"] == model.n_selected:
            cells = [f"**{cell}**" for cell in cells]
        lines.append("| " + " | ".join(cells) + " |")
    if model.dependent:
        lines += ["", "Dependent candidates (skipped): " + ", ".join(f"`{t}`" for t in model.dependent)]
    lines += ["", f"Model: `{model.equation()}`", ""]
    return "\n".join(lines)


def write_table_csv(model: GanamModel, path: str | os.PathLike, rows: int | None = None) -> None:
    """Write the table as CSV with columns ``n, term, mse, ofp, pse, j_hat, err`` (all rows by default)."""
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(TABLE_KEYS)
        for row in table_rows(model, rows):
            writer.writerow([row["n"], row["term"]] + [repr(float(row[key])) for key in TABLE_KEYS[2:]])


def write_table_markdown(model: GanamModel, path: str | os.PathLike, rows: int | None = 10) -> None:
    """Write :func:`table_markdown` to a file."""
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(f"# GANAM fit of {model.response}\n\n")
        handle.write(table_markdown(model, rows))
