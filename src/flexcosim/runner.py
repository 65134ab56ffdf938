"""Running a system: SSP parameters applied, FMUs instantiated, connected, run, recorded, closed.

:func:`run_system` is what ``flexcosim run`` does for each run of a system: it merges the
parameter bindings of the chosen run with the overrides, instantiates every component, builds
the :class:`~flexcosim.master.Master`, initializes and runs it with a
:class:`~flexcosim.recorder.Recorder` and the divergence criterion of SPEC section 6
(:class:`~flexcosim.stop.AngleLimit` on the flight component's ``alpha`` and ``beta``), and
always closes the FMUs, also after an error. The result, :class:`CosimRun`, has the same
summary as the monolithic simulation (:func:`flexvehicle.simulate.flight_summary`).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field


from flexvehicle.signals import raise_if_pending
from flexvehicle.simulate import SimulationRun
from flexvehicle.timegrid import grid_time, whole_steps

from .component import FmuComponent
from .errors import InputError
from .master import Master, StepRetry, time_grid
from .recorder import Recorder
from .ssp import SystemDescription
from .stop import AngleLimit

#: Outputs that make a component the flight vehicle of a system (the summary and the plots).
FLIGHT_OUTPUTS = ("alpha", "beta", "q", "r", "mach", "dynamic_pressure", "altitude")
#: Communication step when neither the caller nor the SSD (OSP annotation) gives one [s].
DEFAULT_STEP_S = 1e-3


@dataclass
class CosimRun(SimulationRun):
    """Result of one co-simulation run: a :class:`flexvehicle.simulate.SimulationRun` (same
    table, summary and CSV) whose ``settings`` hold the system, run, algorithm, steps,
    parameters applied and notes, plus the steps the master had to retry.

    Attributes
    ----------
    retries : list of StepRetry
        Steps an FMU discarded and the master rolled back and retried with sub-steps.
    """

    retries: list[StepRetry] = field(default_factory=list)


def flight_components(system: SystemDescription) -> list[str]:
    """The components with every output of :data:`FLIGHT_OUTPUTS`, in SSD order."""
    names = []
    for name in system.components:
        model = system.model(name)
        if all(model.variables.get(output) is not None and model.variables[output].causality == "output"
               for output in FLIGHT_OUTPUTS):
            names.append(name)
    return names


def flight_component(system: SystemDescription) -> str | None:
    """The first component with every output of :data:`FLIGHT_OUTPUTS` (None if there is none)."""
    names = flight_components(system)
    return names[0] if names else None


def default_recording(system: SystemDescription) -> list[str]:
    """``Component.variable`` of what a run records by default.

    Every connected input (what each component was given) and every output that is not
    connected (a connected output appears as the input it feeds), Real, Integer and Boolean,
    component by component in SSD order.
    """
    connected_outputs = {(c.source_component, c.source_variable) for c in system.connections}
    connected_inputs = [(c.target_component, c.target_variable) for c in system.connections]
    references = []
    for name in system.components:
        model = system.model(name)
        for output in model.names("output", ("Real", "Integer", "Boolean", "Enumeration")):
            if (name, output) not in connected_outputs:
                references.append(f"{name}.{output}")
        references += [f"{name}.{variable}" for component, variable in connected_inputs if component == name]
    return references


class InputSignals:
    """Time functions written to component inputs at every communication point, then the
    wrapped stop condition (the master calls ``check(t)`` after each exchange, before the step
    from ``t``)."""

    def __init__(self, signals: Mapping[str, object], then=None):
        self._signals = []
        for reference, source in signals.items():
            valid = callable(source) or (isinstance(source, str) and "." in source)
            if "." not in reference or not valid:
                raise InputError(f"signal {reference!r} must be 'Component.variable' with a function of time "
                                 "or a 'Component.output' to copy")
            self._signals.append((*reference.split(".", 1), source))
        self._then = then
        self._bound = []

    def bind(self, components) -> None:
        self._bound = []
        for component, variable, source in self._signals:
            names = [component] + ([source.split(".", 1)[0]] if isinstance(source, str) else [])
            for name in names:
                if name not in components:
                    raise InputError(f"signal {component}.{variable}: no component {name!r}")
            if isinstance(source, str):
                owner, output = source.split(".", 1)
                owner_component = components[owner]
                self._bound.append((components[component], variable,
                                    lambda t, c=owner_component, o=output: c.get_value(o)))
            else:
                self._bound.append((components[component], variable, source))
        if self._then is not None:
            self._then.bind(components)

    def check(self, time_s: float):
        for component, variable, function in self._bound:
            component.set_value(variable, float(function(time_s)))
        return self._then.check(time_s) if self._then is not None else None


def run_system(system: SystemDescription, run: str | None = None, *,
               overrides: Mapping[str, object] | None = None, step_s: float | None = None,
               stop_s: float | None = None, algorithm: str = "gauss-seidel",
               output_interval_s: float = 0.01, record: Sequence[str] | None = None,
               alpha_limit_deg: float | None = 10.0, label: str | None = None, progress=None,
               on_retry: Callable[[StepRetry], None] | None = None, max_halvings: int = 4,
               rollback: bool = True, signals: Mapping[str, object] | None = None) -> CosimRun:
    """Co-simulate one run of a system.

    Parameters
    ----------
    system : SystemDescription
        From :func:`flexcosim.ssp.read_system`.
    run : str, optional
        A named run of the system (``rigid``, ``elastic``); None runs the system's own bindings.
    overrides : mapping, optional
        ``Component.variable`` to value; override every binding.
    step_s : float, optional
        Communication step [s]; default the SSD's (OSP annotation), else 1 ms.
    stop_s : float, optional
        End time [s]; default the DefaultExperiment's stopTime.
    algorithm : {"gauss-seidel", "jacobi"}
    output_interval_s : float
        Recording interval [s], a whole number of communication steps.
    record : sequence of str, optional
        ``Component.variable`` to record; :func:`default_recording` by default.
    alpha_limit_deg : float or None
        Divergence limit on |alpha| and |beta| of the flight component [deg]; None: no limit.
    label : str, optional
        Name of the run (default: ``run``, else the system's name).
    progress : ProgressBar, optional
    on_retry : callable, optional
        Called with each :class:`~flexcosim.master.StepRetry`.
    max_halvings, rollback
        See :meth:`flexcosim.master.Master.run`.
    signals : mapping, optional
        ``Component.variable`` (an input) to a function of time [s] or to a
        ``"Component.output"`` to copy: written at every communication point after the
        exchange, so the step from ``t`` holds ``f(t)`` (a multisine at
        ``Autopilot.fin_pitch_injection``) or the output at ``t`` (``"FlexibleVehicle.dynamic_pressure"``
        to ``Autopilot.dynamic_pressure`` for the attitude-gain schedule, a link outside the SSP
        so that the system's own Gauss-Seidel order stays as it is).

    Returns
    -------
    CosimRun

    Raises
    ------
    InputError
        Bad parameters, steps or times (before any FMU is instantiated where possible), or
        :class:`~flexcosim.errors.ParameterRefused`: a parameter an FMU refused when it
        initialized, with the FMU's message.
    KeyboardInterrupt, flexvehicle.signals.Terminated
        Ctrl-C or SIGTERM recorded by :func:`flexvehicle.signals.deferred_signals`, raised
        between FMU calls (the components are closed first).
    FmuError
        An FMU failed (the components are closed before it propagates).
    """
    label = label or run or system.name
    parameters = system.parameters(run, overrides)
    start_s = system.start_time_s or 0.0
    step = float(step_s if step_s is not None else (system.step_s or DEFAULT_STEP_S))
    stop = stop_s if stop_s is not None else system.stop_time_s
    if stop is None:
        raise InputError(f"{system.path}: no stop time (give one; the SSD has no DefaultExperiment stopTime)")
    stop = float(stop)
    time_grid(start_s, stop, step)  # bad steps fail before the FMUs are loaded
    whole_steps(output_interval_s, step, "output interval", "communication step")
    stop_condition = None
    if alpha_limit_deg is not None:
        vehicle = flight_component(system)
        if vehicle is None:
            raise InputError(f"{system.path}: no component has the flight outputs "
                             f"{', '.join(FLIGHT_OUTPUTS)}, so there is no divergence criterion")
        stop_condition = AngleLimit(vehicle, alpha_limit_deg)
    if signals:
        stop_condition = InputSignals(signals, stop_condition)
    recorder = Recorder(list(record) if record is not None else default_recording(system),
                        output_interval_s)
    components: list[FmuComponent] = []
    retries: list[StepRetry] = []

    def report(retry: StepRetry) -> None:
        retries.append(retry)
        if on_retry is not None:
            on_retry(retry)

    try:
        for name in system.components:
            components.append(FmuComponent(system.model(name), name))
            raise_if_pending()
        master = Master(components, system.connections, algorithm, system.units)
        master.initialize(start_s, stop, parameters)
        outcome = master.run(stop, step, recorder=recorder, stop_condition=stop_condition,
                             progress=progress, on_retry=report, max_halvings=max_halvings,
                             rollback=rollback)
        notes = list(master.notes)
    finally:
        for component in components:
            component.close()
    settings = {
        "system": str(system.path), "system_name": system.name, "run": run, "algorithm": algorithm,
        "step_s": step, "start_s": start_s, "stop_s": stop,
        "output_interval_s": grid_time(whole_steps(output_interval_s, step, "output interval",
                                                   "communication step"), step),
        "alpha_limit_deg": alpha_limit_deg, "parameters": parameters,
        "retries": [str(r) for r in retries], "notes": notes,
    }
    return CosimRun(label, recorder.table(), dict(recorder.units), outcome.stopped_early,
                    outcome.end_time_s, outcome.reason, settings, retries)
