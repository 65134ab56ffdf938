"""Recording chosen outputs of a co-simulation at an output interval.

A :class:`Recorder` names its columns as ``Component.variable`` references. The master calls
:meth:`Recorder.sample` at every communication point that falls on the output interval (and at
the last one); the recorder reads the values through the components' cached readers (one
fmi2GetReal/Boolean/Integer per component and type) and keeps them as rows. :meth:`table`
returns a numpy structured array with ``time`` [s] first, :attr:`units` the unit of every
column (from modelDescription.xml; Booleans and Integers as ``1``), and :meth:`write_csv`
writes it with ``name [unit]`` headers (:func:`flexvehicle.results.write_csv`).

Column names: the bare variable name when it is unique among the recorded variables (so
``alpha``, ``mach``: the names of the monolithic simulation's tables, which the flight plots
and :func:`flexvehicle.simulate.flight_summary` use), ``Component.variable`` otherwise.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence

import numpy as np

from .errors import InputError


def split_reference(reference: str) -> tuple[str, str]:
    """``"Component.variable"`` -> ``("Component", "variable")`` (the variable may hold dots)."""
    component, dot, variable = str(reference).partition(".")
    if not dot or not component or not variable:
        raise InputError(f"{reference!r} must be Component.variable")
    return component, variable


def column_names(references: Sequence[str]) -> list[str]:
    """Column names for ``Component.variable`` references (see the module docstring)."""
    pairs = [split_reference(r) for r in references]
    counts: dict[str, int] = {}
    for _, variable in pairs:
        counts[variable] = counts.get(variable, 0) + 1
    names = [variable if counts[variable] == 1 else f"{component}.{variable}"
             for component, variable in pairs]
    if len(set(names)) != len(names) or "time" in names:
        duplicates = sorted({n for n in names if names.count(n) > 1 or n == "time"})
        raise InputError(f"recorded variables give duplicate columns: {', '.join(duplicates)}")
    return names


class Recorder:
    """Rows of chosen outputs at an output interval.

    Parameters
    ----------
    references : sequence of str
        ``Component.variable`` of every recorded variable (Real, Integer or Boolean).
    interval_s : float
        Output interval [s]; a whole number of communication steps (the master refuses others).
    names : sequence of str, optional
        Column names (default :func:`column_names`).
    """

    def __init__(self, references: Sequence[str], interval_s: float, names: Sequence[str] | None = None):
        if not (interval_s > 0.0):
            raise InputError(f"output interval {interval_s!r} s must be > 0")
        self.references = list(references)
        if not self.references:
            raise InputError("nothing to record: give at least one Component.variable")
        self.interval_s = float(interval_s)
        self.names = list(names) if names is not None else column_names(self.references)
        if len(self.names) != len(self.references):
            raise InputError("the recorder needs one column name per variable")
        self.units: dict[str, str] = {"time": "s"}
        self._rows: list[list[float]] = []
        self._readers: list = []
        self._positions: list[list[int]] = []

    def bind(self, components: Mapping[str, object]) -> None:
        """Prepare the readers (one per component) and the units; called by the master."""
        by_component: dict[str, list[int]] = {}
        for index, reference in enumerate(self.references):
            component, variable = split_reference(reference)
            if component not in components:
                raise InputError(f"cannot record {reference}: there is no component {component!r}")
            by_component.setdefault(component, []).append(index)
        self._readers, self._positions = [], []
        for component_name, indices in by_component.items():
            component = components[component_name]
            variables = [split_reference(self.references[i])[1] for i in indices]
            for i, variable in zip(indices, variables):
                info = component.variable(variable)
                unit = component.model.unit(variable) if info.type == "Real" else "1"
                self.units[self.names[i]] = unit or ""
            self._readers.append(component.reader(variables))
            self._positions.append(indices)
        self._rows = []

    def sample(self, time_s: float) -> list[float]:
        """Read and keep one row at ``time_s``; returns it (time first)."""
        row = [0.0] * (len(self.references) + 1)
        row[0] = time_s
        for reader, indices in zip(self._readers, self._positions):
            for index, value in zip(indices, reader()):
                row[index + 1] = value
        self._rows.append(row)
        return row

    @property
    def n_rows(self) -> int:
        return len(self._rows)

    def table(self) -> np.ndarray:
        """The rows so far as a structured array of float64 columns, ``time`` first."""
        dtype = [("time", "f8")] + [(name, "f8") for name in self.names]
        return np.array([tuple(row) for row in self._rows], dtype=dtype)

    def write_csv(self, path: str | os.PathLike) -> None:
        """Write :meth:`table` as CSV with ``name [unit]`` headers."""
        from flexvehicle.results import write_csv

        write_csv(path, self.table(), self.units)
