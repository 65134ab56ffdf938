"""GuardedSlave: the pythonfmu 0.7.0 base class of the project's slaves.

No exception may leave a pythonfmu callback. What pythonfmu 0.7.0 does with one (read from its
C++ wrapper, ``pythonfmu-export/src/pythonfmu/{fmi2.cpp,PySlaveInstance.cpp}``, and measured
here):

- A Python exception escaping ANY callback (setters, getters, setup_experiment,
  enter/exit_initialization_mode, do_step, terminate, the FMU-state calls) becomes fmi2Fatal.
  The wrapper then releases its references to the slave instance, its class and its log queue
  although it keeps using them: the next exception, or later calls, can segfault the host
  (measured: a second exception in do_step killed the process with SIGSEGV).
- There is no way to return fmi2Error (or fmi2Warning) from Python: every normal return gives
  fmi2OK, whatever was logged. The only other status is fmi2Discard, from do_step returning
  False.
- ``self.log(msg, Fmi2Status.error)`` reaches the host's logger only when the host enabled
  logging (``loggingOn`` in fmi2Instantiate, or fmi2SetDebugLogging).

So a slave derived from :class:`GuardedSlave` implements the hooks :meth:`initialize`,
:meth:`advance`, :meth:`state_dict` and :meth:`load_state_dict`; the base class calls them
inside guards, logs every problem with status error and category ``logStatusError`` (naming
the variable and the value), and makes doStep return False. Getters and setters are guarded
too (pythonfmu raises on an unknown value reference or a variable of another type).

Statuses (the error plumbing of the native layer, ``native/fmi2_python_shim.c``, which
build.py puts in front of pythonfmu's linux64 library): the layer watches the messages a call
logs, and a message of status error makes that call return fmi2Error, a warning makes fmi2OK
fmi2Warning, while a discard stays what doStep returns. So the rule for slaves is: **log a
problem with the status the FMI call should return**, and never let an exception escape
(it would be fmi2Fatal):

- an invalid parameter: error in fmi2ExitInitializationMode and in every later doStep
  (:attr:`GuardedSlave.problem`);
- a setter or getter of the wrong type or of an unknown value reference, a malformed FMU
  state, an internal error in any callback: error;
- a bad doStep call (a non-finite time or a negative step): error;
- an input the model cannot use for this step (a NaN, a negative density): discard, from
  :meth:`advance` (the host may change the input or roll back and retry);
- a parameter set after initialization (ignored): warning.

With pythonfmu's own binary (no C compiler at build time, win64, Python hosts that load it
directly) the same messages are logged; only the statuses stay pythonfmu's (fmi2OK, and
fmi2Discard from doStep).

build.py bundles this module into every FMU under a unique name (``<package alias>_guard``),
because all pythonfmu FMUs of a process share one interpreter.

Memory per instance (issue 22, 4.6): pythonfmu 0.7.0's ``findClass`` (run by every
fmi2Instantiate) executes the slave module's source again, with the module's namespace as
globals and a fresh dict as locals, to look for the class. Every class statement then built a new
class that pythonfmu keeps forever (it never releases the ``__mro__`` list it makes of each class
it finds), 32 kB per instantiate/free cycle. :class:`SlaveClassMeta` makes that re-execution
hand back the class the import made, and takes the other classes out of the throw-away locals;
it also holds one reference to the module's namespace per re-execution, which ``findClass``
releases once although it never owned it (without that reference the namespace would be freed
under the module after a few dozen instances). And an instance must die when pythonfmu drops it
(fmi2FreeInstance): its variables' accessors (pythonfmu's default lambdas, the slaves' closures
and bound methods) would hold it and make it a reference cycle that only a full run of Python's
cyclic collector frees, so dead instances piled up between those runs (FlexibleVehicle, with
its load and misalignment variables: 9-30 kB per instantiate/free cycle).
:meth:`GuardedSlave.register_variable` gives every accessor a weak proxy of the instance instead.
"""

from __future__ import annotations

import functools
import json
import math
import sys
import types
import weakref

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Status

#: Module namespaces, one entry per re-execution by pythonfmu's findClass (see the docstring).
_NAMESPACE_REFERENCES: list = []


class SlaveClassMeta(type(Fmi2Slave)):
    """The metaclass of the slaves: a class statement run again by pythonfmu gives the same class.

    pythonfmu 0.7.0 runs the slave module's code a second time per fmi2Instantiate with the
    module's namespace as globals and a new dict as locals (a normal import or
    ``importlib.reload`` runs it with one dict for both). In that second run a class statement
    whose class the module already has returns that class, so nothing new is built, and the
    other classes bound so far (imported names: the module's own are still found in its
    namespace) leave the locals, because pythonfmu keeps a list of every class it finds there.
    """

    def __new__(mcls, name, bases, namespace, **kwargs):
        module_frame = sys._getframe(1)
        if module_frame.f_locals is not module_frame.f_globals:
            existing = module_frame.f_globals.get(name)
            if (type(existing) is mcls and existing.__qualname__ == namespace.get("__qualname__")
                    and existing.__module__ == namespace.get("__module__")):
                scratch = module_frame.f_locals
                if "_fmi_guard_counted" not in scratch:   # once per re-execution
                    scratch["_fmi_guard_counted"] = True
                    _NAMESPACE_REFERENCES.append(module_frame.f_globals)
                for key in [k for k, v in scratch.items() if isinstance(v, type)]:
                    del scratch[key]
                if "__classcell__" in namespace:   # the methods' super() cell: the class returned
                    namespace["__classcell__"].cell_contents = existing
                return existing
        return super().__new__(mcls, name, bases, namespace, **kwargs)


def _cell_holds(cell, obj) -> bool:
    """Whether closure ``cell`` holds ``obj`` (an empty cell holds nothing)."""
    try:
        return cell.cell_contents is obj
    except ValueError:
        return False


def _quiet_numpy():
    """``numpy.errstate(all="ignore")`` (a context of this thread only; the results are checked)."""
    import numpy

    return numpy.errstate(all="ignore")


def _raise_interrupt_in(host_frame) -> None:
    """Raise KeyboardInterrupt in ``host_frame`` at its next trace event (see ``_interrupted``)."""
    previous = sys.gettrace()

    def raise_here(frame, event, arg):
        frame.f_trace = None
        sys.settrace(previous)
        raise KeyboardInterrupt

    def other_frames(frame, event, arg):  # no tracing of frames the FMU call runs meanwhile
        return None

    host_frame.f_trace = raise_here
    sys.settrace(other_frames)


class GuardedSlave(Fmi2Slave, metaclass=SlaveClassMeta):
    """Fmi2Slave whose callbacks never raise; problems are logged with the status they mean.

    Subclasses set :attr:`STATE_FORMAT` and implement the four hooks. A problem that makes the
    instance unusable (an invalid parameter) goes into :attr:`problem`; while it is set every
    doStep logs it as an error and returns False (fmi2Error behind the native layer).
    :meth:`advance` may return a message to refuse one step (fmi2Discard) without poisoning
    the instance.
    """

    #: Identifies the FMU state layout; a state of another format is rejected.
    STATE_FORMAT = "GuardedSlave/1"
    #: Modules the slave needs in the host's Python (checked at instantiate).
    REQUIRED_MODULES: tuple = ("numpy",)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.problem: str | None = None
        self.initialized = False
        self.time_s = 0.0
        self.missing_modules = self._missing_modules_message()
        if self.missing_modules:  # instantiate fails (NULL) with this message; nothing else can work
            raise ImportError(self.missing_modules)

    def _missing_modules_message(self) -> str | None:
        """The FMU's own words when the host's Python lacks a module of :attr:`REQUIRED_MODULES`."""
        import importlib
        import platform

        missing = []
        for name in self.REQUIRED_MODULES:
            try:
                importlib.import_module(name)
            except Exception as error:  # noqa: BLE001 -- ImportError, or a broken installation
                missing.append(f"{name} ({type(error).__name__}: {error})")
        if not missing:
            return None
        needed = " and ".join(self.REQUIRED_MODULES)
        return (f"{self.instance_name}: this FMU runs in the host's Python ({sys.executable or 'embedded'}, "
                f"Python {platform.python_version()}), which needs {needed}; missing: {'; '.join(missing)}. "
                f"Install them into that Python (python -m pip install {' '.join(self.REQUIRED_MODULES)}) "
                "or use a host whose Python has them")

    # ------------------------------------------------------------------ hooks
    def initialize(self) -> None:
        """Apply the parameters (exit_initialization_mode); raise ``ValueError`` to refuse them."""

    def advance(self, current_time_s: float, step_s: float) -> str | None:
        """Advance from ``current_time_s`` by ``step_s``; return a message to discard the step."""
        return None

    def state_dict(self) -> dict:
        """The whole internal state, JSON-able (lists, floats, strings)."""
        return {}

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict` output; raise to reject it (the state then stays as it was)."""

    def refresh_outputs(self) -> None:
        """Recompute the output variables from the internal state."""

    # ------------------------------------------------------------------ logging
    def log_error(self, message: str) -> None:
        """Log ``message`` with status error (the native layer returns fmi2Error for the call)."""
        self.log(message, Fmi2Status.error, "logStatusError")

    def log_discard(self, message: str) -> None:
        """Log ``message`` with status discard (doStep returns fmi2Discard)."""
        self.log(message, Fmi2Status.discard, "logStatusDiscard")

    def _guard(self, call: str, error: BaseException) -> None:
        if isinstance(error, KeyboardInterrupt):
            self._interrupted(call)
            return
        self.log_error(f"{self.instance_name}: internal error in {call}: {type(error).__name__}: {error}")

    def _interrupted(self, call: str) -> None:
        """Ctrl-C (SIGINT) arrived while Python ran this callback: not an FMU failure.

        The call ends as if refused (doStep: fmi2Discard, the state as before the step; a getter:
        neutral values) and a warning is logged. When the host is Python code in this thread
        (fmpy, flexcosim), the interrupt is handed back to it: KeyboardInterrupt is raised in the
        host's frame that made the FMI call, once the call has returned. (Raising it any earlier
        would trip in pythonfmu's own Python calls after the callback, which is fmi2Fatal; so a
        one-shot trace function on that frame raises it at its next line.) A native host (no
        Python frame below the callback) gets the refusal only.
        """
        self.log(f"{self.instance_name}: {call} interrupted (SIGINT); the state is unchanged",
                 Fmi2Status.warning)
        frame = sys._getframe(1)
        while frame is not None and frame.f_code.co_filename == __file__:
            frame = frame.f_back
        if frame is not None:
            _raise_interrupt_in(frame)

    def register_variable(self, var, nested: bool = True):
        """Register ``var`` (pythonfmu), its getter and setter holding the instance weakly.

        pythonfmu's own accessors (lambdas over ``owner``) and the slaves' (closures over ``self``,
        bound methods) would make every instance a reference cycle (instance -> ``vars`` ->
        accessor -> instance), freed only when Python's cyclic garbage collector happens to run
        a full collection: fmi2FreeInstance then released nothing, and a host that instantiates
        and frees FMUs kept several dead instances (FlexibleVehicle: ~100 kB each) resident
        (issue 22, 4.6). A ``weakref.proxy`` in their place breaks the cycle, so the last
        reference pythonfmu drops frees the instance at once; the accessors behave the same (the
        instance outlives its variables' accessors).
        """
        default_getter, default_setter = var.getter is None, var.setter is None
        super().register_variable(var, nested)
        if not (nested and "." in var.name):  # pythonfmu's lambdas also close over var: a cycle of their own
            if default_getter:
                var.getter = functools.partial(getattr, self._weak_self(), var.local_name)
            if default_setter and var.setter is not None:
                var.setter = functools.partial(setattr, self._weak_self(), var.local_name)
        var.getter = self._weakly_bound(var.getter)
        var.setter = self._weakly_bound(var.setter)

    def _weak_self(self):
        """A ``weakref.proxy`` of this instance (one per instance)."""
        proxy = self.__dict__.get("_fmi_guard_weak_self")
        if proxy is None:
            proxy = self.__dict__["_fmi_guard_weak_self"] = weakref.proxy(self)
        return proxy

    def _weakly_bound(self, accessor):
        """``accessor`` with every strong reference to this instance replaced by a weak proxy."""
        if accessor is None:
            return None
        if isinstance(accessor, types.MethodType) and accessor.__self__ is self:
            return types.MethodType(accessor.__func__, self._weak_self())
        closure = getattr(accessor, "__closure__", None)
        if not closure or not any(_cell_holds(cell, self) for cell in closure):
            return accessor
        proxy = self._weak_self()
        cells = tuple(types.CellType(proxy) if _cell_holds(cell, self) else cell for cell in closure)
        rebound = types.FunctionType(accessor.__code__, accessor.__globals__, accessor.__name__,
                                     accessor.__defaults__, cells)
        rebound.__kwdefaults__ = accessor.__kwdefaults__
        rebound.__qualname__ = accessor.__qualname__
        return rebound

    def fixed_parameter_setter(self, name: str):
        """A setter that stores a parameter before initialization and refuses it afterwards."""
        def setter(value):
            if self.initialized:
                self.log(f"{name} = {value!r} ignored: {name} is a fixed parameter and cannot "
                         "change after initialization", Fmi2Status.warning)
                return
            setattr(self, name, value)
        return setter

    # ------------------------------------------------------------------ FMI callbacks
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        try:
            start = float(start_time)
            if math.isfinite(start):
                self.time_s = start
            else:
                self.log_error(f"startTime = {start!r} s is not finite; using 0 s")
        except (Exception, KeyboardInterrupt) as error:  # noqa: BLE001 -- nothing may escape (module docstring)
            self._guard("setup_experiment", error)

    def enter_initialization_mode(self):
        try:
            super().enter_initialization_mode()
        except (Exception, KeyboardInterrupt) as error:  # noqa: BLE001
            self._guard("enter_initialization_mode", error)

    def terminate(self):
        try:
            super().terminate()
        except (Exception, KeyboardInterrupt) as error:  # noqa: BLE001
            self._guard("terminate", error)

    def exit_initialization_mode(self):
        if self.missing_modules:
            self.problem = self.missing_modules
            self.log_error(self.problem)
            self.initialized = True
            return
        try:
            self.problem = None
            try:
                self.initialize()
            except ValueError as error:
                self.problem = f"invalid parameter: {error}"
                self.log_error(self.problem)
            self.initialized = True
            self.refresh_outputs()
        except (Exception, KeyboardInterrupt) as error:  # noqa: BLE001
            self.problem = ("initialization interrupted (SIGINT)" if isinstance(error, KeyboardInterrupt)
                            else f"initialization failed: {type(error).__name__}: {error}")
            self._guard("exit_initialization_mode", error)

    def do_step(self, current_time, step_size):
        try:
            if self.problem is not None:
                self.log_error(self.problem)
                return False
            current, step = float(current_time), float(step_size)
            if not (math.isfinite(current) and math.isfinite(step) and step >= 0.0):
                self.log_error(f"doStep(currentCommunicationPoint = {current_time!r} s, "
                               f"communicationStepSize = {step_size!r} s) rejected: a time must "
                               "be finite and a step >= 0")
                return False
            with _quiet_numpy():  # its RuntimeWarnings must not reach the host's stderr
                refusal = self.advance(current, step)
            if refusal:
                self.log_discard(refusal)
                return False
            return True
        except (Exception, KeyboardInterrupt) as error:  # noqa: BLE001
            self._guard("do_step", error)
            return False

    def _guarded_get(self, call, vrs, neutral):
        try:
            return call(vrs)
        except (Exception, KeyboardInterrupt) as error:  # noqa: BLE001
            self._guard(f"get of value references {list(vrs)}", error)
            return [neutral] * len(vrs)

    def _guarded_set(self, call, vrs, values):
        try:
            for vr in vrs:  # an output (or any variable without a setter) cannot be set
                variable = self.vars.get(vr)
                if variable is not None and getattr(variable, "setter", None) is None:
                    self.log_error(f"{variable.name} (value reference {vr}) cannot be set: its causality is "
                                   f"{getattr(variable.causality, 'name', variable.causality)}")
                    return
            call(vrs, values)
        except (Exception, KeyboardInterrupt) as error:  # noqa: BLE001
            self._guard(f"set of value references {list(vrs)}", error)

    def get_real(self, vrs):
        return self._guarded_get(super().get_real, vrs, math.nan)

    def get_integer(self, vrs):
        return self._guarded_get(super().get_integer, vrs, 0)

    def get_boolean(self, vrs):
        return self._guarded_get(super().get_boolean, vrs, False)

    def get_string(self, vrs):
        return self._guarded_get(super().get_string, vrs, "")

    def set_real(self, vrs, values):
        self._guarded_set(super().set_real, vrs, values)

    def set_integer(self, vrs, values):
        self._guarded_set(super().set_integer, vrs, values)

    def set_boolean(self, vrs, values):
        self._guarded_set(super().set_boolean, vrs, values)

    def set_string(self, vrs, values):
        self._guarded_set(super().set_string, vrs, values)

    # ------------------------------------------------------------------ FMU state
    def _get_fmu_state(self):
        try:
            return {"format": self.STATE_FORMAT, "time_s": self.time_s, "initialized": self.initialized,
                    "problem": self.problem, "model": self.state_dict()}
        except (Exception, KeyboardInterrupt) as error:  # noqa: BLE001
            self._guard("fmi2GetFMUstate", error)
            return {"format": "invalid"}

    # pythonfmu calls these two on the class for fmi2(De)SerializeFMUstate; bytes that are not
    # a state of this slave must not raise (fmi2Fatal), so they become a state that
    # _set_fmu_state rejects with a logged error.
    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        try:
            return json.dumps(state).encode("utf-8")
        except Exception as error:  # noqa: BLE001
            return json.dumps({"format": "unserializable",
                               "error": f"{type(error).__name__}: {error}"}).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(state: bytes):
        try:
            return json.loads(bytes(state).decode("utf-8"))
        except Exception as error:  # noqa: BLE001
            return {"format": "undecodable", "error": f"{type(error).__name__}: {error}"}

    def _set_fmu_state(self, state):
        try:
            if not isinstance(state, dict) or state.get("format") != self.STATE_FORMAT:
                found = state.get("format") if isinstance(state, dict) else type(state).__name__
                detail = state.get("error") if isinstance(state, dict) else None
                self.log_error(f"FMU state of format {found!r} rejected (expected "
                               f"{self.STATE_FORMAT!r}{'; ' + detail if detail else ''}); "
                               "the state is unchanged")
                return
            time_s = float(state["time_s"])
            initialized = bool(state["initialized"])
            problem = state["problem"]
            if problem is not None and not isinstance(problem, str):
                raise TypeError(f"problem = {problem!r} is not a string")
            self.load_state_dict(state["model"])  # raises before changing anything if malformed
            self.time_s, self.initialized, self.problem = time_s, initialized, problem
            self.refresh_outputs()
        except (Exception, KeyboardInterrupt) as error:  # noqa: BLE001
            self._guard("fmi2SetFMUstate", error)
