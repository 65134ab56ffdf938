"""The co-simulation master: fixed communication steps, Gauss-Seidel or Jacobi, rollback on discard.

Time grid
---------
Communication points are ``t_n = t_0 + n h``, the float nearest to the exact decimal product
(:func:`flexvehicle.timegrid.grid_times`: never accumulated, no drift, and 0.7 rather than
0.7000000000000001); each step is ``doStep(t_n, t_{n+1} - t_n)``. The stop time and the
output interval must be whole numbers of steps.

Exchange of values at a communication point
-------------------------------------------
The master reads the connected outputs of every component once after each step (cached
readers with prepared value references, no name look-ups in the loop) and sets the inputs
before the next step. The two algorithms differ in which outputs an input sees:

``gauss-seidel`` (default)
    The components' inputs are updated in dependency order
    (:func:`flexcosim.connection.dependency_order`): a component whose outputs respond
    directly to its inputs (direct feedthrough, from ModelStructure) gets its inputs first and
    its outputs are read again before they are passed on. For scenario A: the atmosphere gets
    the vehicle's current altitude, its air data at t_n are read, then the vehicle gets them
    and steps. This is exactly the monolithic simulation's input-hold mode
    (``flexvehicle.simulate.simulate(..., input_hold_s=h)``), bit for bit.
``jacobi``
    Every input at t_n gets the outputs as they were read right after the previous step (or
    initialization), with no re-evaluation of direct feedthrough: the atmosphere's air data
    lag the altitude by one step. This is libcosim's fixed-step algorithm, including its
    initialization (below), so the two agree to round-off.

Initialization: the parameters and start values are set, then the components enter
initialization mode; the connections are propagated N times (N = the number of components,
as libcosim does) so that inputs that matter for initialization are consistent, then the
components exit initialization mode and their outputs are read.

Discarded steps
---------------
Before each step the master saves every component's FMU state (fmi2GetFMUstate; the cost is
measured in ``benchmarks/bench_cosim.py``). When a component returns fmi2Discard, every
component is rolled back to the saved state and the step is made again as 2, 4, ... up to
``2**max_halvings`` equal sub-steps with an exchange at each sub-step point; every retry is
reported (:class:`StepRetry`, ``on_retry``). If the smallest sub-step is discarded too, the
run ends with :class:`flexcosim.errors.FmuError` naming the component, the call and the FMU's
message (e.g. an FMU with an invalid parameter, which discards every step). An FMU that
logs an error already in fmi2ExitInitializationMode stops the run there.

A stop condition (:mod:`flexcosim.stop`) can end the run early with a reason; so does an
exchanged value that is not finite (it is never passed on to another FMU).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

from flexvehicle.signals import raise_if_pending
from flexvehicle.limits import check_step_count
from flexvehicle.timegrid import grid_times, whole_steps

from .component import FMI_DISCARD, FmuComponent
from .connection import Connection, check_connections, dependency_order
from .errors import FmuError, InputError, ParameterRefused

ALGORITHMS = ("gauss-seidel", "jacobi")


@dataclass(frozen=True)
class StepRetry:
    """A communication step that was discarded and made again with sub-steps."""

    time_s: float
    step_s: float
    substeps: int
    component: str
    message: str

    def __str__(self) -> str:
        return (f"{self.component} discarded the step at t = {self.time_s:.9g} s "
                f"({self.message or 'no message'}); retried as {self.substeps} sub-steps of "
                f"{self.step_s / self.substeps:.6g} s")


@dataclass
class RunOutcome:
    """How a :meth:`Master.run` ended.

    Attributes
    ----------
    start_time_s, end_time_s : float
        First and last communication point reached [s].
    n_steps : int
        Communication steps made.
    stopped_early : bool
        True when a stop condition (or a non-finite value) ended the run before the stop time.
    reason : str
        Why the run ended.
    retries : list of StepRetry
        Every discarded step that was retried with sub-steps.
    """

    start_time_s: float
    end_time_s: float
    n_steps: int
    stopped_early: bool
    reason: str
    retries: list[StepRetry] = field(default_factory=list)


def time_grid(start_time_s: float, stop_time_s: float, step_s: float) -> int:
    """Number of communication steps of ``step_s`` from start to stop; ``InputError`` if not whole."""
    for name, value in (("step", step_s), ("start time", start_time_s), ("stop time", stop_time_s)):
        if not math.isfinite(value):
            raise InputError(f"{name} {value!r} s is not finite")
    if not step_s > 0.0:
        raise InputError(f"communication step {step_s!r} s must be > 0")
    span = stop_time_s - start_time_s
    if not span > 0.0:
        raise InputError(f"stop time {stop_time_s!r} s must be after the start time {start_time_s!r} s")
    check_step_count(span, step_s, "the run", "the communication step")  # 1e-300 s ran forever
    n_steps = int(round(span / step_s))
    if n_steps < 1 or abs(n_steps * step_s - span) > 1e-9 * max(1.0, abs(stop_time_s)):
        raise InputError(f"stop time {stop_time_s!r} s is not a whole number of communication steps "
                         f"of {step_s!r} s from {start_time_s!r} s ({span / step_s:.6g} steps)")
    return n_steps


class Master:
    """A fixed-step co-simulation master over :class:`~flexcosim.component.FmuComponent` s.

    Parameters
    ----------
    components : sequence of FmuComponent
        Instantiated components (unique names); the master closes them in :meth:`close`.
    connections : sequence of Connection
        Checked with :func:`~flexcosim.connection.check_connections` (names, causalities,
        types, units).
    algorithm : {"gauss-seidel", "jacobi"}
        See the module docstring.
    unit_definitions : mapping, optional
        More unit definitions for the unit checks (the SSD's Units).

    Attributes
    ----------
    order : list of str
        The order of the input updates and steps.
    notes : list of str
        Remarks on the set-up (an algebraic loop that had to be broken, rollback unavailable).
    """

    def __init__(self, components: Sequence[FmuComponent], connections: Sequence[Connection],
                 algorithm: str = "gauss-seidel", unit_definitions: Mapping[str, object] | None = None):
        if algorithm not in ALGORITHMS:
            raise InputError(f"algorithm {algorithm!r} must be one of {', '.join(ALGORITHMS)}")
        self.algorithm = algorithm
        self.components: dict[str, FmuComponent] = {}
        for component in components:
            if component.name in self.components:
                raise InputError(f"two components are named {component.name!r}")
            self.components[component.name] = component
        models = {name: c.model for name, c in self.components.items()}
        self.connections = check_connections(models, list(connections), unit_definitions)
        self.notes: list[str] = []
        order, loops = dependency_order(list(self.components), self.connections, models)
        if algorithm == "gauss-seidel":
            self.order = order
            if loops:
                self.notes.append("algebraic loop of direct-feedthrough connections between "
                                  f"{', '.join(loops)}: broken with the values of the previous step")
        else:
            self.order = list(self.components)
        self.can_roll_back = all(c.model.can_get_and_set_state for c in self.components.values())
        if not self.can_roll_back:
            missing = [n for n, c in self.components.items() if not c.model.can_get_and_set_state]
            self.notes.append(f"no rollback of discarded steps: {', '.join(missing)} cannot get "
                              "and set its FMU state")
        self._build_plan(models)
        self.start_time_s = 0.0
        self.time_s = 0.0
        self.initialized = False
        self._has_run = False

    # ------------------------------------------------------------------ exchange plan
    def _build_plan(self, models) -> None:
        outputs: dict[str, list[str]] = {}
        inputs: dict[str, list[tuple[str, str, str]]] = {}
        for connection in self.connections:
            names = outputs.setdefault(connection.source_component, [])
            if connection.source_variable not in names:
                names.append(connection.source_variable)
            inputs.setdefault(connection.target_component, []).append(
                (connection.target_variable, connection.source_component, connection.source_variable))
        self._output_names = outputs
        self._readers = {name: self.components[name].reader(names) for name, names in outputs.items()}
        self._values: dict[str, list[float]] = {name: [0.0] * len(names) for name, names in outputs.items()}
        # Writers in update order: (component, writer, [(source, index in the source's values)]).
        self._writers = []
        for name in self.order:
            if name in inputs:
                targets = [target for target, _, _ in inputs[name]]
                sources = [(source, outputs[source].index(variable)) for _, source, variable in inputs[name]]
                self._writers.append((name, self.components[name].writer(targets), sources))
        # Gauss-Seidel: outputs with direct feedthrough are read again after their inputs are set.
        self._reread: set[str] = set()
        if self.algorithm == "gauss-seidel":
            for name, names in outputs.items():
                if name in inputs and any(models[name].has_feedthrough(n) for n in names):
                    self._reread.add(name)
        # Every output is read after the step: a component whose outputs are re-read during the
        # exchange may also feed a component that comes before it in the update order (the
        # vehicle's state outputs to the atmosphere, when its airspeed feeds a Wind FMU), and
        # that one must see the outputs of the new state, not those re-read before the step.
        self._post_step_sources = list(outputs)

    def _read_outputs(self, names) -> None:
        values, readers = self._values, self._readers
        for name in names:
            values[name] = readers[name]()

    def _exchange(self) -> None:
        """Set every connected input from the current outputs (see the module docstring)."""
        values, readers, reread = self._values, self._readers, self._reread
        for name, write, sources in self._writers:
            write([values[source][index] for source, index in sources])
            if name in reread:
                values[name] = readers[name]()

    def _non_finite(self, time_s: float) -> str | None:
        for name, values in self._values.items():
            for index, value in enumerate(values):
                if not math.isfinite(value):
                    return (f"{name}.{self._output_names[name][index]} became non-finite ({value}) "
                            f"at t = {time_s:.6g} s")
        return None

    # ------------------------------------------------------------------ initialization
    def initialize(self, start_time_s: float = 0.0, stop_time_s: float | None = None,
                   parameters: Mapping[str, Mapping[str, object]] | None = None) -> None:
        """Set parameters and start values, initialize every component, propagate the connections.

        Parameters
        ----------
        start_time_s, stop_time_s : float
            Passed to fmi2SetupExperiment [s].
        parameters : mapping, optional
            Component name to ``{variable: value}`` (values are converted to the variables'
            types; strings as in SSP parameter files).
        """
        parameters = dict(parameters or {})
        unknown = sorted(set(parameters) - set(self.components))
        if unknown:
            raise InputError(f"parameters for an unknown component {unknown[0]!r}")
        try:
            for name, component in self.components.items():
                component.set_values(parameters.get(name, {}))
                component.setup_experiment(start_time_s, stop_time_s)
                component.enter_initialization_mode()
                raise_if_pending()
            for _ in range(len(self.components)):
                self._read_outputs(self._output_names)
                self._exchange()
            for component in self.components.values():
                component.exit_initialization_mode()
                raise_if_pending()
            self._read_outputs(self._output_names)
        except FmuError as error:
            refused = ParameterRefused.from_fmu_error(error)
            if refused is None:
                raise
            raise refused from None
        self.start_time_s = self.time_s = float(start_time_s)
        self.initialized = True

    # ------------------------------------------------------------------ stepping
    def run(self, stop_time_s: float, step_s: float, *, recorder=None, stop_condition=None,
            progress=None, on_retry: Callable[[StepRetry], None] | None = None,
            max_halvings: int = 4, rollback: bool = True) -> RunOutcome:
        """Step from the start time to ``stop_time_s`` in communication steps of ``step_s``.

        Parameters
        ----------
        stop_time_s : float
            End time [s]; a whole number of steps after the start time.
        step_s : float
            Communication step h [s].
        recorder : Recorder, optional
            Sampled at the start, every ``round(interval / h)`` steps, at the end and where the
            run stops.
        stop_condition : optional
            ``bind(components)`` and ``check(t) -> reason or None`` (:mod:`flexcosim.stop`).
        progress : ProgressBar, optional
            Updated with the simulated time.
        on_retry : callable, optional
            Called with every :class:`StepRetry`.
        max_halvings : int
            A discarded step is retried with up to ``2**max_halvings`` sub-steps.
        rollback : bool
            Save the FMU states before each step so that a discarded step can be retried (off:
            a discard ends the run).

        Returns
        -------
        RunOutcome
        """
        if not self.initialized:
            raise InputError("initialize the master before running it")
        if self._has_run:
            raise InputError("a master runs once after initialize(); make a new one for another run")
        self._has_run = True
        t0 = self.start_time_s
        n_steps = time_grid(t0, float(stop_time_s), float(step_s))
        h = float(step_s)
        if not (isinstance(max_halvings, int) and 0 <= max_halvings <= 20):
            raise InputError(f"max_halvings = {max_halvings!r} must be an integer within 0..20")
        rollback = rollback and self.can_roll_back
        components = [self.components[name] for name in self.order]
        if recorder is not None:
            recorder.bind(self.components)
            record_every = whole_steps(recorder.interval_s, h, "output interval", "communication step")
        if stop_condition is not None:
            stop_condition.bind(self.components)
        check = stop_condition.check if stop_condition is not None else (lambda t: None)
        retries: list[StepRetry] = []

        reason = self._non_finite(t0)
        if not reason:
            self._exchange()
            reason = self._non_finite(t0) or check(t0)
        if recorder is not None:
            recorder.sample(t0)
        if reason:
            return RunOutcome(t0, t0, 0, True, reason, retries)

        post_step, read_outputs, exchange = self._post_step_sources, self._read_outputs, self._exchange
        non_finite = self._non_finite
        time_at = grid_times(h, t0)
        t = t0
        n = 0
        for n in range(1, n_steps + 1):
            raise_if_pending()  # Ctrl-C or SIGTERM between steps, never inside an FMU call
            t_start, t = time_at(n - 1), time_at(n)
            states = [c.get_state() for c in components] if rollback else None
            try:
                for component in components:
                    if component.do_step(t_start, t - t_start) == FMI_DISCARD:
                        self._retry(components, states, component, t_start, t, max_halvings,
                                    retries, on_retry)
                        break
            finally:
                if states is not None:
                    for component, state in zip(components, states):
                        try:
                            component.free_state(state)
                        except FmuError:  # never mask the error that got us here
                            pass
            read_outputs(post_step)
            reason = non_finite(t)
            if not reason:
                exchange()
                reason = non_finite(t) or check(t)
            if recorder is not None and (reason or n % record_every == 0 or n == n_steps):
                recorder.sample(t)
            if reason:
                break
            if progress is not None and n % 200 == 0:
                progress.update(t - t0)
        self.time_s = t
        if progress is not None:
            progress.update(t - t0)
        if reason:
            return RunOutcome(t0, t, n, True, reason, retries)
        return RunOutcome(t0, t, n, False, f"reached the end time {stop_time_s:g} s", retries)

    def _retry(self, components, states, failed, t_start, t_end, max_halvings, retries, on_retry) -> None:
        """Roll back to ``states`` and make [t_start, t_end] in 2, 4, ... sub-steps; raise if impossible."""
        message = failed.last_discard_message
        call = f"fmi2DoStep(t = {t_start:.9g} s, h = {t_end - t_start:.9g} s)"
        substeps = 1
        while True:
            if states is None:
                raise FmuError(failed.name, call, FMI_DISCARD,
                               f"{message} (no rollback: the step cannot be retried)")
            if substeps >= 2 ** max_halvings:
                raise FmuError(failed.name, call, FMI_DISCARD,
                               f"{message} (the step from t = {t_start:.9g} s still failed as "
                               f"{substeps} sub-steps)" if substeps > 1 else message)
            substeps *= 2
            for component, state in zip(components, states):
                component.set_state(state)
            self._read_outputs(self._output_names)
            retry = StepRetry(t_start, t_end - t_start, substeps, failed.name, message)
            retries.append(retry)
            if on_retry is not None:
                on_retry(retry)
            width = (t_end - t_start) / substeps
            succeeded = True
            for k in range(substeps):
                a = t_start + k * width
                b = t_end if k == substeps - 1 else t_start + (k + 1) * width
                if k > 0:
                    self._read_outputs(self._post_step_sources)
                self._exchange()
                for component in components:
                    if component.do_step(a, b - a) == FMI_DISCARD:
                        failed, message = component, component.last_discard_message
                        call = f"fmi2DoStep(t = {a:.9g} s, h = {b - a:.9g} s)"
                        succeeded = False
                        break
                if not succeeded:
                    break
            if succeeded:
                return

    # ------------------------------------------------------------------ teardown
    def close(self) -> list[str]:
        """Terminate and free every component (never raises); returns the problems met."""
        problems: list[str] = []
        for component in self.components.values():
            problems.extend(component.close())
        self.initialized = False
        return problems

    def __enter__(self) -> "Master":
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False
