"""Result tables: numpy structured arrays with units, written as CSV.

The CSV header holds one cell per column, ``name [unit]`` (``name`` alone for a quantity
without unit), so that both people and ``numpy``/``pandas`` can read it; :func:`read_csv`
returns the table and the units again.
"""

from __future__ import annotations

import csv
import os
import re
from collections.abc import Mapping

import numpy as np

from .errors import InputError

_HEADER_CELL = re.compile(r"^\s*(?P<name>[^\[\]]+?)\s*(\[(?P<unit>[^\]]*)\])?\s*$")


def header_cell(name: str, unit: str | None) -> str:
    """The CSV header cell of a column: ``name [unit]``, or ``name`` without a unit."""
    return f"{name} [{unit}]" if unit else name


def write_csv(path: str | os.PathLike, table: np.ndarray, units: Mapping[str, str]) -> None:
    """Write a structured array as CSV with ``name [unit]`` headers.

    Parameters
    ----------
    path : path
        Destination file.
    table : numpy.ndarray
        Structured array; every field becomes a column, in field order.
    units : mapping
        Unit string of each field (missing or empty: no unit).
    """
    names = table.dtype.names
    if names is None:
        raise TypeError("write_csv needs a structured array")
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow([header_cell(name, units.get(name, "")) for name in names])
        columns = [table[name] for name in names]
        for row in zip(*columns):
            writer.writerow([_format_cell(value) for value in row])


def _format_cell(value) -> str:
    if isinstance(value, (bool, np.bool_)):
        return "1" if value else "0"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return repr(float(value))


def read_csv(path: str | os.PathLike) -> tuple[np.ndarray, dict[str, str]]:
    """Read a CSV written by :func:`write_csv`.

    Returns
    -------
    table : numpy.ndarray
        Structured array of float64 columns.
    units : dict
        Unit of each column ('' where the header gave none).
    """
    with open(path, newline="", encoding="utf-8") as handle:
        rows = list(csv.reader(handle))
    if not rows:
        raise InputError(f"{path}: empty CSV file")
    names, units = [], {}
    for cell in rows[0]:
        match = _HEADER_CELL.match(cell)
        if not match:
            raise InputError(f"{path}: line 1: bad header cell {cell!r}")
        name = match.group("name")
        names.append(name)
        units[name] = match.group("unit") or ""
    data = np.empty(len(rows) - 1, dtype=[(name, "f8") for name in names])
    for index, row in enumerate(rows[1:]):
        if len(row) != len(names):
            raise InputError(f"{path}: line {index + 2}: {len(row)} cells, header has {len(names)}")
        try:
            data[index] = tuple(float(cell) for cell in row)
        except ValueError as error:
            raise InputError(f"{path}: line {index + 2}: {error}") from None
    return data, units
