"""Reading an aerodynamic database (CSV) for a fit, with one-line errors that name the problem.

Format: a header row of column names, each ``name`` or ``name [unit]`` (the house format of
:mod:`flexvehicle.results`), then one row per data point; lines starting with ``#`` are
comments. Columns named ``*_deg`` used as inputs are converted to radians and named without
the suffix (SPEC section 2: degrees only at the edges).
"""

from __future__ import annotations

import csv
import math
import os
import re
from collections.abc import Sequence

import numpy as np

from .. import files
from ..errors import InputError
from ..limits import MAX_CSV_LINE_CHARS, shown, shown_name
from .candidates import closest_name
from .errors import GanamInputError

#: Memory [bytes] per cell of a fit database while it is read and fitted (measured with
#: ``flexvehicle fit`` on 10-column databases of 1e5 and 4e5 rows, 9-character cells: the peak
#: resident size grew by 144 bytes per cell, about 15 times the file size; 25-30 times for
#: short cells such as ``0.1``). The text of every cell is kept for error messages.
BYTES_PER_CELL = 150
#: Bytes sampled from the start of a database to count its cells per byte.
_SAMPLE_BYTES = 1 << 16

_HEADER_CELL = re.compile(r"^\s*(?P<name>[^\[\]]+?)\s*(\[(?P<unit>[^\]]*)\])?\s*$")


def check_memory(handle, size_bytes: int, where: str) -> None:
    """Refuse, before reading it, a database that would not fit in the memory available.

    The cells per byte are counted on the first 64 kB of ``handle`` (rewound afterwards); the
    need is :data:`BYTES_PER_CELL` per cell against :func:`flexvehicle.files.available_memory_bytes`.
    """
    sample = handle.read(_SAMPLE_BYTES)
    handle.seek(0)
    if not sample or size_bytes <= len(sample):
        return
    cells_per_byte = (sample.count(",") + sample.count("\n") + 1) / len(sample)
    raw = getattr(handle, "buffer", None)
    if raw is not None and raw.seekable():  # 8 more samples spread over the file: the densest counts
        for k in range(1, 9):
            raw.seek(size_bytes * k // 9)
            chunk = raw.read(_SAMPLE_BYTES)
            if chunk:
                cells_per_byte = max(cells_per_byte, (chunk.count(b",") + chunk.count(b"\n") + 1) / len(chunk))
        raw.seek(0)
        handle.seek(0)
    cells = cells_per_byte * size_bytes
    need = cells * BYTES_PER_CELL
    available = files.available_memory_bytes()
    if need > available:
        gib = 1024.0 * files.MIB
        raise GanamInputError(
            f"{where}: {size_bytes / files.MIB:.0f} MiB of CSV ({cells:.3g} cells) needs about "
            f"{need / gib:.1f} GiB of memory to fit ({BYTES_PER_CELL} bytes per cell), "
            f"{available / gib:.1f} GiB available; fit a subset of the rows")


def _bounded_lines(handle, path):
    """The lines of ``handle``, each read with a bound (a 4 GB file without a newline is refused
    after :data:`flexvehicle.limits.MAX_CSV_LINE_CHARS` characters, not read whole)."""
    number = 0
    while True:
        line = handle.readline(MAX_CSV_LINE_CHARS + 1)
        if not line:
            return
        number += 1
        if len(line) > MAX_CSV_LINE_CHARS:
            raise GanamInputError(f"{path}: line {number} is longer than the limit of "
                                  f"{MAX_CSV_LINE_CHARS} characters")
        yield line


class CsvTable:
    """Columns of a CSV file as text, converted on demand.

    Attributes
    ----------
    path : str
    names : list of str
    units : dict of str to str
    """

    def __init__(self, path: str | os.PathLike):
        self.path = str(path)
        try:
            # utf-8-sig: a spreadsheet's "CSV UTF-8" starts with a byte-order mark, which is not a column name
            handle, size = files.open_text(path, str(path), missing=": no such file", newline="",
                                           encoding="utf-8-sig")
        except InputError as error:
            raise GanamInputError(str(error)) from None
        try:
            with handle:
                check_memory(handle, size, str(path))
                lines = [(number, row) for number, row in enumerate(csv.reader(_bounded_lines(handle, path)),
                                                                    start=1)]
        except MemoryError:
            raise GanamInputError(f"{path}: {size / files.MIB:.0f} MiB of CSV does not fit in memory "
                                  f"(reading it takes about {BYTES_PER_CELL} bytes per cell)") from None
        except (OSError, UnicodeDecodeError, csv.Error) as error:
            raise GanamInputError(f"{path}: cannot read as CSV ({error})") from None
        lines = [
            (n, row) for n, row in lines if any(c.strip() for c in row) and not row[0].lstrip().startswith("#")
        ]
        if not lines:
            raise GanamInputError(f"{path}: no header row (empty file)")
        header_line, header = lines[0]
        self.names, self.units = [], {}
        for cell in header:
            match = _HEADER_CELL.match(cell)
            if not match:
                raise GanamInputError(f"{path}: line {header_line}: bad header cell {shown_name(cell)}")
            name = match.group("name")
            if name in self.units:
                raise GanamInputError(f"{path}: line {header_line}: duplicate column {name!r}")
            self.names.append(name)
            self.units[name] = (match.group("unit") or "").strip()
        self._rows = lines[1:]
        if not self._rows:
            raise GanamInputError(f"{path}: no data rows after the header")
        for number, row in self._rows:
            if len(row) != len(self.names):
                raise GanamInputError(f"{path}: line {number}: {len(row)} cells, the header has {len(self.names)}")

    def __len__(self) -> int:
        return len(self._rows)

    def column(self, name: str, role: str = "") -> np.ndarray:
        """The column as float64; non-numeric, empty, NaN or infinite cells raise GanamInputError."""
        if name not in self.units:
            close = closest_name(name, self.names)
            hint = f"; did you mean {close!r}?" if close else f"; columns: {', '.join(self.names)}"
            raise GanamInputError(f"{self.path}: {role + ' ' if role else ''}column {name!r} not found{hint}")
        index = self.names.index(name)
        values = np.empty(len(self._rows))
        for position, (number, row) in enumerate(self._rows):
            text = row[index].strip()
            try:
                value = float(text)
            except ValueError:
                what = "empty cell" if not text else f"non-numeric value {shown(text, True)}"
                raise GanamInputError(f"{self.path}: line {number}, column {name!r}: {what}") from None
            if not math.isfinite(value):
                raise GanamInputError(
                    f"{self.path}: line {number}, column {name!r}: {text} (NaN or infinite rows are not allowed)"
                )
            values[position] = value
        return values


def fit_columns(table: CsvTable, inputs: Sequence[str], responses: Sequence[str]):
    """Fit data from a CSV table: ``*_deg`` inputs in radians, named without the suffix.

    Returns
    -------
    data : dict of str to numpy.ndarray
        Model input names and response names -> values (angles in radians).
    input_names : list of str
        The model's input names (``alpha_deg`` -> ``alpha``).
    units : dict
        Unit of each model input and response (``rad`` for converted angles).
    """
    data, names, units = {}, [], {}
    for column in inputs:
        values = table.column(column, "input")
        if column.endswith("_deg") and len(column) > 4:
            name, values, unit = column[: -len("_deg")], np.radians(values), "rad"
        else:
            name, unit = column, table.units.get(column, "")
        if name in data:
            raise GanamInputError(f"inputs: {column!r} gives the name {name!r} twice")
        data[name] = values
        names.append(name)
        units[name] = unit
    for column in responses:
        if column in data:
            raise GanamInputError(f"response {column!r} is also an input")
        data[column] = table.column(column, "response")
        units[column] = table.units.get(column, "")
    return data, names, units


def load_database(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Every column of a database CSV as float arrays, ready for :func:`flexvehicle.ganam.fit`.

    ``#`` lines are comments; a column named ``name_deg`` is converted to radians and named
    ``name`` (``alpha_deg`` -> ``alpha``), unless a column ``name`` exists too. For the units of a
    header ``name [unit]``, use :class:`CsvTable` and :func:`fit_columns`.

    Raises
    ------
    GanamInputError
        For a missing file, a bad header, a non-numeric, empty, NaN or infinite cell (naming
        the line and column).
    """
    table = CsvTable(path)
    data: dict[str, np.ndarray] = {}
    for name in table.names:
        values = table.column(name)
        if name.endswith("_deg") and len(name) > 4 and name[: -len("_deg")] not in table.units:
            data[name[: -len("_deg")]] = np.radians(values)
        else:
            data[name] = values
    return data
