"""Connections between components, by name, checked against the FMUs' model descriptions.

A :class:`Connection` feeds an input of one component from an output of another
(``ThrustAtmosphere.altitude <- FlexibleVehicle.altitude``). :func:`check_connections` checks
a list of them against the :class:`~flexcosim.component.FmuModel` of every component before
any FMU is instantiated: the components and variables exist, the source is an output and the
target an input, the types agree, an input has at most one source, and the units agree.

Units: two Real variables connect when their units are the same name, or when both units are
defined (FMU UnitDefinitions, or the SSD's Units) with the same SI base-unit exponents, factor
and offset (e.g. ``N`` and ``kg.m/s2``). A variable without a unit connects to anything (FMI
leaves its unit open). A connection between units that differ, e.g. ``m`` and ``km``, is an
error: flexcosim converts nothing implicitly (an SSP LinearTransformation would be the way;
it is not supported yet).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from .errors import InputError

_BASE_UNITS = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


@dataclass(frozen=True)
class Connection:
    """``target_component.target_variable <- source_component.source_variable``."""

    source_component: str
    source_variable: str
    target_component: str
    target_variable: str

    @property
    def source(self) -> str:
        return f"{self.source_component}.{self.source_variable}"

    @property
    def target(self) -> str:
        return f"{self.target_component}.{self.target_variable}"

    def __str__(self) -> str:
        return f"{self.target} <- {self.source}"


def unit_signature(unit) -> tuple | None:
    """(base-unit exponents..., factor, offset) of an fmpy or SSP unit definition (None if absent)."""
    if unit is None:
        return None
    base = getattr(unit, "baseUnit", unit)  # fmpy FMU units keep them in .baseUnit, SSP units inline
    if base is None:
        return None
    exponents = tuple(int(getattr(base, name, 0) or 0) for name in _BASE_UNITS)
    return exponents + (float(getattr(base, "factor", 1.0) or 1.0),
                        float(getattr(base, "offset", 0.0) or 0.0))


def units_agree(unit_a: str | None, unit_b: str | None,
                definitions: Sequence[Mapping[str, object]] = ()) -> bool:
    """Whether two unit names denote the same unit.

    Parameters
    ----------
    unit_a, unit_b : str or None
        Unit names; None or '' means no unit (agrees with anything).
    definitions : sequence of mappings
        Unit definitions by name (fmpy ``Unit`` objects of the FMUs, ``ssc:Unit`` objects of the
        SSD); the first definition found for a name is used.
    """
    if not unit_a or not unit_b or unit_a == unit_b:
        return True

    def signature(name):
        for table in definitions:
            if name in table:
                return unit_signature(table[name])
        return None

    first, second = signature(unit_a), signature(unit_b)
    return first is not None and first == second


def check_connections(models: Mapping[str, object], connections: Sequence[Connection],
                      extra_unit_definitions: Mapping[str, object] | None = None) -> list[Connection]:
    """Check connections against the components' model descriptions; returns them unchanged.

    Parameters
    ----------
    models : mapping
        Component name to its :class:`~flexcosim.component.FmuModel`.
    connections : sequence of Connection
    extra_unit_definitions : mapping, optional
        More unit definitions by name (the SSD's Units).

    Raises
    ------
    InputError
        Naming the connection and what is wrong with it (unknown component or variable,
        wrong causality, type or unit mismatch, an input connected twice).
    """
    targets: dict[str, Connection] = {}
    for connection in connections:
        for component in (connection.source_component, connection.target_component):
            if component not in models:
                raise InputError(f"connection {connection}: there is no component {component!r}")
        source_model = models[connection.source_component]
        target_model = models[connection.target_component]
        try:
            source = source_model.variable(connection.source_variable, connection.source_component)
            target = target_model.variable(connection.target_variable, connection.target_component)
        except InputError as error:
            raise InputError(f"connection {connection}: {error}") from None
        if source.causality != "output":
            raise InputError(f"connection {connection}: {connection.source} is not an output "
                             f"(causality {source.causality})")
        if target.causality != "input":
            raise InputError(f"connection {connection}: {connection.target} is not an input "
                             f"(causality {target.causality})")
        integer_like = {"Integer", "Enumeration"}
        if source.type != target.type and not {source.type, target.type} <= integer_like:
            raise InputError(f"connection {connection}: type mismatch, {connection.source} is "
                             f"{source.type} and {connection.target} is {target.type}")
        if source.type == "Real":
            source_unit = source_model.unit(connection.source_variable)
            target_unit = target_model.unit(connection.target_variable)
            tables = [source_model.unit_definitions, target_model.unit_definitions]
            if extra_unit_definitions:
                tables.append(extra_unit_definitions)
            if not units_agree(source_unit, target_unit, tables):
                raise InputError(f"connection {connection}: unit mismatch, {connection.source} is "
                                 f"in {source_unit} and {connection.target} in {target_unit}")
        if connection.target in targets:
            raise InputError(f"connection {connection}: {connection.target} is already connected "
                             f"to {targets[connection.target].source}")
        targets[connection.target] = connection
    return list(connections)


def dependency_order(component_names: Sequence[str], connections: Sequence[Connection],
                     models: Mapping[str, object]) -> tuple[list[str], list[str]]:
    """The order in which to update the components' inputs at a communication point.

    A component must come after every component that feeds it through an output with direct
    feedthrough (an output that responds to that component's own inputs at the same instant,
    e.g. ThrustAtmosphere.air_density of its altitude): such an output has to be re-evaluated
    with the new inputs before it is passed on. Outputs without feedthrough (FlexibleVehicle's,
    functions of its state) impose no order. Ties keep the given order.

    Returns
    -------
    order : list of str
        Component names.
    loops : list of str
        Components on an algebraic loop of direct-feedthrough connections (empty normally);
        they stay in the given order, and their loop is broken with the previous values.
    """
    predecessors: dict[str, set[str]] = {name: set() for name in component_names}
    for connection in connections:
        if connection.source_component == connection.target_component:
            continue
        model = models[connection.source_component]
        if model.has_feedthrough(connection.source_variable):
            predecessors[connection.target_component].add(connection.source_component)
    order: list[str] = []
    remaining = list(component_names)
    while remaining:
        ready = [name for name in remaining if not (predecessors[name] - set(order))]
        if not ready:  # an algebraic loop: keep the given order for the rest
            return order + remaining, remaining
        order.append(ready[0])
        remaining.remove(ready[0])
    return order, []
