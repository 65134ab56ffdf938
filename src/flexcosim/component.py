"""One FMU as a co-simulation component: fmpy's ``FMU2Slave`` with names, types, units and errors.

:class:`FmuModel`
    An FMU file and its modelDescription.xml (no binary loaded): variables by name, their
    types, causalities and units, the unit definitions, and which outputs have direct
    feedthrough (ModelStructure). The SSP reader and the connection checks work on it alone,
    so they can run in any process.
:class:`FmuComponent`
    One instance of an :class:`FmuModel` (FMI 2.0 co-simulation): extraction, instantiation
    with a logger that keeps the FMU's messages, typed get/set by name, parameters and start
    values, fmi2Get/SetFMUstate, fast readers and writers with cached value references for
    the master's loop, and a teardown that never raises (:meth:`FmuComponent.close`).
:func:`release_pythonfmu_libraries`
    The workaround for pythonfmu 0.7.0's crash of a Python host at process exit (below).

Errors: every FMI call goes through one check. A returned fmi2Error or fmi2Fatal, or a message
logged with status error or fatal during the call (pythonfmu's only way to report an error),
raises :class:`flexcosim.errors.FmuError` naming the component, the call and the FMU's log
message. fmi2Discard from doStep is returned, not raised, so that the master can roll back
and retry (:mod:`flexcosim.master`).

The exit crash (pythonfmu 0.7.0, Linux). The FMU library keeps its Python-interpreter state in
a static ``std::shared_ptr`` and resets it in a library destructor
(``__attribute__((destructor)) onLibraryUnload`` -> ``finalizePythonInterpreter``). The library
has STB_GNU_UNIQUE symbols, so ``dlclose`` (fmpy's freeInstance) never unloads it; at process
exit the C++ static destructors run first (``__run_exit_handlers``) and ``_dl_fini`` then calls
the library destructor on the destroyed shared_ptr: a double free, after which glibc aborts the
process or not, depending on the heap layout (measured with the test harness: 0 to 12 crashes
in 12 identical runs; traced with valgrind). Calling the library's exported
``finalizePythonInterpreter()`` once all its instances are freed empties the shared_ptr in
time, and the exit is clean. :func:`release_pythonfmu_libraries` does that; flexcosim's command
line calls it before it returns, and an ``atexit`` handler registered with the first component
closes any component still open and calls it too.
"""

from __future__ import annotations

import atexit
import math
import os
import re
import weakref
import zipfile
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path

from fmpy.fmi1 import FMICallException

from flexvehicle.limits import (INT32_RANGE, MAX_ABS_REAL, MAX_MODEL_DESCRIPTION_BYTES, MAX_MODEL_VARIABLES,
                               check_text, shown, shown_name)

from . import temporary
from .errors import FmuError, InputError, one_line

FMI_OK, FMI_WARNING, FMI_DISCARD, FMI_ERROR, FMI_FATAL = range(5)

#: FMI types flexcosim reads and writes.
SUPPORTED_TYPES = ("Real", "Integer", "Boolean", "String")


# ----------------------------------------------------------------------------- exit workaround
def release_pythonfmu_libraries() -> list[str]:
    """Call ``finalizePythonInterpreter()`` of every pythonfmu library loaded in this process.

    Call it after the last FMU instance is freed (the module docstring says why). It looks up
    the loaded FMU libraries in ``/proc/self/maps`` (they may already be deleted from disk) and
    opens them with ``RTLD_NOLOAD``, so it never loads anything. Only for Python hosts: in a
    host that is not Python the same call would finalize the embedded interpreter. Calling it
    twice is harmless.

    Returns
    -------
    list of str
        The library paths it released.
    """
    import ctypes

    try:
        with open("/proc/self/maps", encoding="utf-8", errors="replace") as handle:
            lines = handle.read().splitlines()
    except OSError:
        return []
    paths: list[str] = []
    for line in lines:
        fields = line.split(None, 5)
        if len(fields) < 6:
            continue
        path = fields[5].strip()
        if path.endswith(" (deleted)"):
            path = path[: -len(" (deleted)")]
        if "/binaries/" in path and path.endswith(".so") and path not in paths:
            paths.append(path)
    released = []
    for path in paths:
        try:
            library = ctypes.CDLL(path, mode=os.RTLD_NOLOAD)
        except OSError:
            continue
        finalize = getattr(library, "finalizePythonInterpreter", None)
        if finalize is not None:
            finalize()
            released.append(path)
    return released


_OPEN_COMPONENTS: "weakref.WeakSet[FmuComponent]" = weakref.WeakSet()
#: Instance name -> the component that receives its log messages (see the logger in FmuComponent).
_LOG_TARGETS: dict[str, "weakref.ref[FmuComponent]"] = {}
_AT_EXIT_REGISTERED = False


def close_all_components() -> None:
    """Close every component still open (without raising), then release the pythonfmu libraries."""
    for component in list(_OPEN_COMPONENTS):
        component.close()
    release_pythonfmu_libraries()


def _register_at_exit() -> None:
    global _AT_EXIT_REGISTERED
    if not _AT_EXIT_REGISTERED:
        atexit.register(close_all_components)
        _AT_EXIT_REGISTERED = True


# ----------------------------------------------------------------------------- model description
#: Largest total an FMU may extract to [bytes] (fmpy extracts the whole archive for each
#: instance; vehicle A's FMUs hold 1.1 MB each) and the largest ratio of extracted to stored
#: size of a member over 1 MiB (an FMU is untrusted input: a zip bomb must not fill the disk).
MAX_FMU_EXTRACTED_BYTES = 2048 * 1024 * 1024
MAX_FMU_COMPRESSION_RATIO = 100.0


#: Bytes the live components have extracted (their FMUs' declared sizes), capped at
#: MAX_FMU_EXTRACTED_BYTES in all.
_EXTRACTED_TOTAL = 0
#: One extraction per FMU file while any component of it is open: (resolved path, size, mtime)
#: -> [folder, number of open components, declared size]. Components of one FMU share the
#: folder (fmpy loads its binary once per path, as a master instantiating an FMU twice does), so
#: four components of one FMU no longer extract it four times.
_SHARED_EXTRACTIONS: dict[tuple, list] = {}


def _extraction_key(path) -> tuple:
    resolved = Path(path).resolve()
    try:
        status = resolved.stat()
        return (str(resolved), status.st_size, status.st_mtime_ns)
    except OSError:
        return (str(resolved), None, None)


def _archive_size(path) -> int:
    """The declared extracted size of an FMU [bytes] (its zip directory)."""
    try:
        with zipfile.ZipFile(path) as archive:
            return sum(info.file_size for info in archive.infolist())
    except (OSError, zipfile.BadZipFile):
        return 0


_FMI_VERSION = re.compile(rb"""fmiVersion\s*=\s*["']([^"']{0,20})["']""")


def check_fmu_archive(path: str | os.PathLike) -> str | None:
    """Refuse an FMU whose members would extract beyond the limits above (``InputError``).

    The sizes come from the zip directory; Python's zipfile (which fmpy's extraction uses)
    never writes more than a member's declared size, so checking them bounds the extraction.
    Returns the ``fmiVersion`` of its modelDescription.xml (None if it names none).
    """
    with zipfile.ZipFile(path) as archive:
        total = compressed = 0
        for info in archive.infolist():
            total += info.file_size
            compressed += info.compress_size
            if info.file_size > 1024 * 1024 and info.file_size > MAX_FMU_COMPRESSION_RATIO * max(info.compress_size, 1):
                raise InputError(f"FMU {path}: {info.filename} expands more than "
                                 f"{MAX_FMU_COMPRESSION_RATIO:g} times (a zip bomb?); refused")
        if total > MAX_FMU_EXTRACTED_BYTES:
            raise InputError(f"FMU {path}: extracts to {total / 2**20:.0f} MiB, more than the limit of "
                             f"{MAX_FMU_EXTRACTED_BYTES / 2**20:.0f} MiB")
        if total > 1024 * 1024 and total > MAX_FMU_COMPRESSION_RATIO * max(compressed, 1):
            # in all, too: many members of exactly 1 MiB of zeros each pass the check above
            raise InputError(f"FMU {path}: its members expand more than {MAX_FMU_COMPRESSION_RATIO:g} "
                             "times in all (a zip bomb?); refused")
        try:
            description = archive.getinfo("modelDescription.xml")
        except KeyError:
            return None  # fmpy's reader names it
        if description.file_size > MAX_MODEL_DESCRIPTION_BYTES:
            raise InputError(f"FMU {path}: modelDescription.xml is {description.file_size / 2**20:.0f} MiB, "
                             f"more than the limit of {MAX_MODEL_DESCRIPTION_BYTES / 2**20:.0f} MiB")
        count = 0
        version = None
        with archive.open(description) as source:  # counted while read: the directory's size may lie
            tail = b""
            read = 0
            while chunk := source.read(1 << 20):
                if version is None and not read:
                    match = _FMI_VERSION.search(chunk[:65536])
                    version = match.group(1).decode("ascii", "replace") if match else ""
                read += len(chunk)
                if read > MAX_MODEL_DESCRIPTION_BYTES:
                    raise InputError(f"FMU {path}: modelDescription.xml is larger than the limit of "
                                     f"{MAX_MODEL_DESCRIPTION_BYTES / 2**20:.0f} MiB")
                count += (tail + chunk).count(b"<ScalarVariable") - tail.count(b"<ScalarVariable")
                tail = chunk[-32:]
        if count > MAX_MODEL_VARIABLES:
            raise InputError(f"FMU {path}: {count} variables, more than the limit of {MAX_MODEL_VARIABLES}")
    return version or None


class FmuModel:
    """An FMI 2.0 co-simulation FMU file and its model description (no binary loaded).

    Parameters
    ----------
    path : path
        The ``.fmu`` file.

    Raises
    ------
    InputError
        If the file is missing, is not an FMU, or is not an FMI 2.0 co-simulation FMU.
    """

    def __init__(self, path: str | os.PathLike):
        from fmpy import read_model_description

        self.path = Path(path)
        if not self.path.is_file():
            raise InputError(f"FMU {self.path} does not exist")
        try:
            version = check_fmu_archive(self.path)
            if version is not None and version != "2.0":  # fmpy's reader failed on them with int(None)
                raise InputError(f"FMU {self.path} is an FMI {shown_name(version, 10)} FMU; flexcosim runs "
                                 "FMI 2.0 co-simulation FMUs only")
            description = read_model_description(str(self.path), validate=False)
        except InputError:
            raise
        except (zipfile.BadZipFile, KeyError, OSError) as error:
            raise InputError(f"FMU {self.path} is not a valid FMU: {one_line(error)}") from None
        except Exception as error:  # noqa: BLE001 -- fmpy raises bare Exceptions for bad XML
            raise InputError(f"FMU {self.path}: unreadable modelDescription.xml: "
                             f"{one_line(error)}") from None
        if description.fmiVersion != "2.0" or description.coSimulation is None:
            raise InputError(f"FMU {self.path} is not an FMI 2.0 co-simulation FMU "
                             f"(fmiVersion {description.fmiVersion})")
        self.model_description = description
        self.guid = description.guid
        self.model_identifier = description.coSimulation.modelIdentifier
        self.variables = {variable.name: variable for variable in description.modelVariables}
        self.unit_definitions = {unit.name: unit for unit in description.unitDefinitions}
        self.can_get_and_set_state = bool(description.coSimulation.canGetAndSetFMUstate)
        #: output name -> names of the inputs it depends on directly (None: on all inputs)
        self.output_dependencies: dict[str, list[str] | None] = {}
        for unknown in description.outputs:
            dependencies = unknown.dependencies
            self.output_dependencies[unknown.variable.name] = (
                None if dependencies is None else [v.name for v in dependencies])

    def __repr__(self) -> str:
        return f"FmuModel({str(self.path)!r})"

    @property
    def name(self) -> str:
        """The model name of the FMU."""
        return self.model_description.modelName

    def variable(self, name: str, owner: str | None = None):
        """The fmpy ``ModelVariable`` called ``name``; ``InputError`` if there is none.

        ``owner`` (a component name) is used in the message.
        """
        try:
            return self.variables[name]
        except KeyError:
            who = owner or self.model_identifier
            raise InputError(f"{who} has no variable {name!r} (FMU {self.path.name})") from None

    def unit(self, name: str) -> str | None:
        """The unit of a Real variable (None for other types or a Real without unit)."""
        variable = self.variable(name)
        return getattr(variable, "unit", None) if variable.type == "Real" else None

    def has_feedthrough(self, output: str) -> bool:
        """Whether an output depends directly on an input at a communication point.

        FMI 2.0: an output listed in ModelStructure/Outputs without a ``dependencies``
        attribute depends on every input; an empty list means none.
        """
        dependencies = self.output_dependencies.get(output)
        has_inputs = any(v.causality == "input" for v in self.variables.values())
        if dependencies is None:
            return has_inputs
        return bool(dependencies)

    def names(self, causality: str, types: Iterable[str] = SUPPORTED_TYPES) -> list[str]:
        """Variable names of one causality (``"output"``, ``"input"``, ``"parameter"``), in order."""
        wanted = set(types)
        return [v.name for v in self.model_description.modelVariables
                if v.causality == causality and v.type in wanted]


def _shown(value) -> str:
    """A value of a parameter set or ``--param`` in a message: its repr, cut to 40 characters."""
    return shown_name(value) if isinstance(value, str) else shown(value)


def _int32(number: int, where: str) -> int:
    """``number`` if it is an FMI 2.0 Integer (32 bits); else :class:`InputError` (it would wrap)."""
    low, high = INT32_RANGE
    if not low <= number <= high:
        raise InputError(f"{where} = {shown(number)} is outside the 32-bit range of an FMI Integer "
                         f"[{low}, {high}]")
    return number


def coerce_value(variable, value, where: str):
    """``value`` converted to the Python type of an FMU variable; ``InputError`` if it does not fit.

    Parameters
    ----------
    variable : fmpy ModelVariable
        The target variable.
    value : str, bool, int or float
        A value from a parameter set or the command line (strings are parsed: ``true``/``false``/
        ``1``/``0`` for Booleans, integers without a fraction for Integers).
    where : str
        Names the value in the error message, e.g. ``FlexibleVehicle.n_bending_modes``.
    """
    kind = variable.type
    if kind == "Real":
        if isinstance(value, bool):
            raise InputError(f"{where} = {value!r}: a Real needs a number")
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise InputError(f"{where} = {_shown(value)} is not a number") from None
        except OverflowError:  # an int of 400 digits
            number = math.inf
        if not math.isfinite(number):
            raise InputError(f"{where} = {_shown(value)}: must be a finite number")
        if abs(number) > MAX_ABS_REAL:
            raise InputError(f"{where} = {number:g} is beyond the limit of +-{MAX_ABS_REAL:g} "
                             "the master sets")
        return number
    if kind in ("Integer", "Enumeration"):
        if isinstance(value, bool):
            raise InputError(f"{where} = {value!r}: an Integer needs a whole number")
        if isinstance(value, int):
            return _int32(value, where)
        text = str(value).strip()
        if len(text) > 40:
            raise InputError(f"{where} = {_shown(text)} is not a 32-bit integer")
        try:
            return _int32(int(text), where)
        except ValueError:
            try:
                number = float(text)
            except ValueError:
                raise InputError(f"{where} = {_shown(value)} is not an integer") from None
            if not (math.isfinite(number) and number == int(number)):
                raise InputError(f"{where} = {_shown(value)} is not an integer") from None
            return _int32(int(number), where)
    if kind == "Boolean":
        if isinstance(value, bool):
            return value
        if isinstance(value, (int, float)) and value in (0, 1):
            return bool(value)
        text = str(value).strip().lower()
        if text in ("true", "1"):
            return True
        if text in ("false", "0"):
            return False
        raise InputError(f"{where} = {_shown(value)} is not a Boolean (true, false, 1 or 0)")
    if kind == "String":
        return check_text(str(value), where)
    raise InputError(f"{where}: variables of type {kind} are not supported")


# ----------------------------------------------------------------------------- instance
class FmuComponent:
    """One FMI 2.0 co-simulation instance of an FMU, through fmpy's ``FMU2Slave``.

    Parameters
    ----------
    model : FmuModel or path
        The FMU.
    name : str
        Instance name (the SSP component name); used in every message. Instance names must be
        unique among the components open in one process: pythonfmu 0.7.0 delivers the log
        messages of all its instances through the callbacks of the one instantiated last, so
        the logger routes them by instance name.
    unzip_dir : path, optional
        An extracted copy of the FMU to use (it is then not removed on close); by default the
        FMU is extracted into a temporary folder that :meth:`close` removes.
    logging_on : bool
        ``loggingOn`` of fmi2Instantiate. pythonfmu forwards the slave's messages only when it
        is True, and the error messages depend on them, so keep it on.

    Attributes
    ----------
    messages : list of (int, str, str)
        Every message the FMU logged: status, category, text.
    """

    def __init__(self, model: FmuModel | str | os.PathLike, name: str, *,
                 unzip_dir: str | os.PathLike | None = None, logging_on: bool = True):
        from ctypes import byref

        from fmpy import calloc, extract, free
        from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE,
                               fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                               fmi2CallbackLoggerTYPE)

        self.model = model if isinstance(model, FmuModel) else FmuModel(model)
        self.name = name
        self.messages: list[tuple[int, str, str]] = []
        self.initialized = False
        self.in_initialization_mode = False
        #: The message logged with the last fmi2Discard of doStep.
        self.last_discard_message = ""
        self._fmu = None
        self._closed = False
        self._owns_unzip_dir = unzip_dir is None
        self._extraction_key = None
        if unzip_dir is not None:
            self.unzip_dir = str(unzip_dir)
        else:  # one extraction per FMU file (shared while open); the total of the live ones is capped
            global _EXTRACTED_TOTAL
            key = _extraction_key(self.model.path)
            shared = _SHARED_EXTRACTIONS.get(key)
            if shared is not None and not os.path.isdir(shared[0]):  # removed under us: extract anew
                _EXTRACTED_TOTAL -= shared[2]
                del _SHARED_EXTRACTIONS[key]
                shared = None
            if shared is not None:
                shared[1] += 1
            else:
                size = _archive_size(self.model.path)
                if _EXTRACTED_TOTAL + size > MAX_FMU_EXTRACTED_BYTES:
                    raise InputError(f"{name}: extracting {self.model.path.name} ({size / 2**20:.0f} MiB) would "
                                     f"bring the FMUs extracted at once to more than "
                                     f"{MAX_FMU_EXTRACTED_BYTES / 2**20:.0f} MiB")
                try:
                    folder = extract(str(self.model.path))
                except Exception as error:  # noqa: BLE001 -- zipfile/OS errors
                    raise InputError(f"{name}: cannot extract {self.model.path}: {one_line(error)}") from None
                temporary.register(folder)  # removed on SIGTERM too
                _EXTRACTED_TOTAL += size
                shared = _SHARED_EXTRACTIONS[key] = [folder, 1, size]
            self._extraction_key = key
            self.unzip_dir = shared[0]

        def logger(component, instance, status, category, message):
            # pythonfmu 0.7.0 logs every instance of a process through the callbacks of the
            # instance created last: route each message by its instance name.
            name = (instance or b"").decode("utf-8", "replace")
            target = _LOG_TARGETS.get(name)
            target = target() if target is not None else None
            (target or self).messages.append((int(status), (category or b"").decode("utf-8", "replace"),
                                              (message or b"").decode("utf-8", "replace")))

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(byref(callbacks))  # formats printf-style messages
        except Exception:  # noqa: BLE001 -- without the proxy the messages arrive unformatted
            pass
        self._callbacks = callbacks  # the ctypes callbacks must stay alive with the instance
        try:
            fmu = FMU2Slave(guid=self.model.guid, unzipDirectory=self.unzip_dir,
                            modelIdentifier=self.model.model_identifier, instanceName=name)
        except Exception as error:  # noqa: BLE001 -- the binary cannot be loaded
            self._remove_unzip_dir()
            raise FmuError(name, "loading the FMU binary", FMI_FATAL, str(error)) from None
        count = len(self.messages)
        _LOG_TARGETS[name] = weakref.ref(self)
        try:
            fmu.instantiate(callbacks=callbacks, loggingOn=logging_on)
        except Exception:  # noqa: BLE001 -- fmpy raises Exception("Failed to instantiate model")
            self._remove_unzip_dir()
            raise FmuError(name, "fmi2Instantiate", FMI_ERROR, self._messages_since(count)) from None
        self._fmu = fmu
        _LOG_TARGETS[name] = weakref.ref(self)
        _OPEN_COMPONENTS.add(self)
        _register_at_exit()

    def __repr__(self) -> str:
        return f"FmuComponent({self.name!r}, {str(self.model.path)!r})"

    # ------------------------------------------------------------------ status checks
    def _messages_since(self, count: int, minimum_status: int = FMI_OK) -> str:
        texts = [text for status, _, text in self.messages[count:] if status >= minimum_status]
        return "; ".join(one_line(t) for t in texts if t.strip())

    def _call(self, call: str, function: Callable, *args):
        """Run an FMU2Slave method; raise FmuError on fmi2Error/Fatal or a logged error.

        Returns ``(status, result)``; status is fmi2OK, fmi2Warning or fmi2Discard.
        """
        if self._fmu is None:
            raise FmuError(self.name, call, FMI_ERROR, "the component is closed")
        count = len(self.messages)
        try:
            result = function(*args)
            status = FMI_OK
        except FMICallException as error:
            status, result = int(error.status), None
        self._check(call, status, count)
        return status, result

    def _check(self, call: str, status: int, count: int) -> None:
        if status >= FMI_ERROR:
            raise FmuError(self.name, call, status,
                           self._messages_since(count, FMI_WARNING) or self._messages_since(count))
        if len(self.messages) > count:
            errors = self._messages_since(count, FMI_ERROR)
            if errors:
                raise FmuError(self.name, call, FMI_ERROR, errors, logged=True)

    def last_messages(self, count: int) -> str:
        """The messages logged since the message ``count`` (one line, '; '-separated)."""
        return self._messages_since(count, FMI_WARNING) or self._messages_since(count)

    # ------------------------------------------------------------------ life cycle
    def setup_experiment(self, start_time_s: float = 0.0, stop_time_s: float | None = None) -> None:
        """fmi2SetupExperiment (no tolerance)."""
        self._call(f"fmi2SetupExperiment(startTime = {start_time_s!r} s)", self._fmu.setupExperiment,
                   None, float(start_time_s), None if stop_time_s is None else float(stop_time_s))

    def enter_initialization_mode(self) -> None:
        """fmi2EnterInitializationMode."""
        self._call("fmi2EnterInitializationMode", self._fmu.enterInitializationMode)
        self.in_initialization_mode = True

    def exit_initialization_mode(self) -> None:
        """fmi2ExitInitializationMode; an FMU that logs an error here refused its parameters."""
        self._call("fmi2ExitInitializationMode", self._fmu.exitInitializationMode)
        self.in_initialization_mode = False
        self.initialized = True

    def do_step(self, time_s: float, step_s: float) -> int:
        """fmi2DoStep from ``time_s`` over ``step_s``; returns fmi2OK, fmi2Warning or fmi2Discard.

        ``noSetFMUStatePriorToCurrentPoint`` is false: the master may roll back.
        """
        count = len(self.messages)
        try:
            self._fmu.doStep(time_s, step_s, 0)
            status = FMI_OK
        except FMICallException as error:
            status = int(error.status)
        if status >= FMI_ERROR or len(self.messages) > count:
            self._check(f"fmi2DoStep(t = {time_s:.9g} s, h = {step_s:.9g} s)", status, count)
        if status == FMI_DISCARD:
            self.last_discard_message = self.last_messages(count)
        return status

    def terminate(self) -> None:
        """fmi2Terminate."""
        self._call("fmi2Terminate", self._fmu.terminate)
        self.initialized = False

    def close(self) -> list[str]:
        """Terminate (if initialized), free the instance and remove the extracted files.

        Never raises: it is called after errors too. Returns the problems met (one line each).
        """
        problems: list[str] = []
        if self._closed:
            return problems
        self._closed = True
        _OPEN_COMPONENTS.discard(self)
        target = _LOG_TARGETS.get(self.name)
        if target is not None and target() is self:
            del _LOG_TARGETS[self.name]
        fmu, self._fmu = self._fmu, None
        if fmu is not None:
            if self.initialized or self.in_initialization_mode:
                try:
                    fmu.terminate()
                except Exception as error:  # noqa: BLE001
                    problems.append(f"{self.name}: fmi2Terminate failed: {one_line(error)}")
            try:
                fmu.freeInstance()
            except Exception as error:  # noqa: BLE001
                problems.append(f"{self.name}: fmi2FreeInstance failed: {one_line(error)}")
        self.initialized = self.in_initialization_mode = False
        self._remove_unzip_dir()
        return problems

    def _remove_unzip_dir(self) -> None:
        """Give this component's share of its FMU's extraction back; the last one removes it."""
        global _EXTRACTED_TOTAL
        key, self._extraction_key = getattr(self, "_extraction_key", None), None
        shared = _SHARED_EXTRACTIONS.get(key) if key is not None else None
        if shared is None:
            return
        shared[1] -= 1
        if shared[1] <= 0:
            del _SHARED_EXTRACTIONS[key]
            _EXTRACTED_TOTAL -= shared[2]
            temporary.remove_temporary(shared[0])

    def __enter__(self) -> "FmuComponent":
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False

    # ------------------------------------------------------------------ values by name
    def variable(self, name: str):
        """The fmpy ``ModelVariable`` called ``name`` (``InputError`` naming the component if none)."""
        return self.model.variable(name, self.name)

    def set_value(self, name: str, value) -> None:
        """Set one variable by name with the setter of its type (``value`` is converted)."""
        variable = self.variable(name)
        value = coerce_value(variable, value, f"{self.name}.{name}")
        reference = [variable.valueReference]
        setter = {"Real": self._fmu.setReal, "Integer": self._fmu.setInteger,
                  "Enumeration": self._fmu.setInteger, "Boolean": self._fmu.setBoolean,
                  "String": self._fmu.setString}[variable.type]
        self._call(f"fmi2Set{variable.type}({name} = {value!r})", setter, reference, [value])

    def set_values(self, values: Mapping[str, object]) -> None:
        """Set parameters or start values by name, in the given order."""
        for name, value in values.items():
            self.set_value(name, value)

    def get_value(self, name: str):
        """The value of one variable by name (float, int, bool or str)."""
        variable = self.variable(name)
        getter = {"Real": self._fmu.getReal, "Integer": self._fmu.getInteger,
                  "Enumeration": self._fmu.getInteger, "Boolean": self._fmu.getBoolean,
                  "String": self._fmu.getString}[variable.type]
        _, values = self._call(f"fmi2Get{variable.type}({name})", getter, [variable.valueReference])
        value = values[0]
        if variable.type == "Boolean":
            return bool(value)
        if isinstance(value, bytes):
            return value.decode("utf-8")
        return value

    def get_values(self, names: Iterable[str]) -> dict:
        """Values of several variables by name."""
        return {name: self.get_value(name) for name in names}

    # ------------------------------------------------------------------ fast access for the master
    def reader(self, names: Sequence[str]) -> Callable[[], list]:
        """A function that returns the current values of ``names`` (floats; Booleans as 0/1).

        Value references and ctypes buffers are prepared once; each call is one
        fmi2GetReal/Integer/Boolean per type present. Strings are not supported here.
        """
        from fmpy.fmi2 import fmi2Boolean, fmi2Integer, fmi2Real, fmi2ValueReference

        groups = []
        for kind, ctype, function in (("Real", fmi2Real, self._fmu.fmi2GetReal),
                                      ("Integer", fmi2Integer, self._fmu.fmi2GetInteger),
                                      ("Boolean", fmi2Boolean, self._fmu.fmi2GetBoolean)):
            types = (kind, "Enumeration") if kind == "Integer" else (kind,)
            positions = [i for i, n in enumerate(names) if self.variable(n).type in types]
            if positions:
                references = (fmi2ValueReference * len(positions))(
                    *[self.variable(names[i]).valueReference for i in positions])
                buffer = (ctype * len(positions))()
                groups.append((positions, function, references, len(positions), buffer, kind))
        unsupported = [n for n in names if self.variable(n).type not in ("Real", "Integer",
                                                                         "Enumeration", "Boolean")]
        if unsupported:
            raise InputError(f"{self.name}.{unsupported[0]}: only Real, Integer and Boolean "
                             "variables can be connected or recorded")
        size = len(names)
        component = self._fmu.component

        def fetch(function, references, count, buffer, kind, positions) -> None:
            """One fmi2Get<kind> into ``buffer``; a failure or an error logged raises FmuError."""
            logged = len(self.messages)
            try:
                function(component, references, count, buffer)
                status = FMI_OK
            except FMICallException as error:
                status = int(error.status)
            if status or len(self.messages) > logged:
                self._check(f"fmi2Get{kind}({', '.join(names[i] for i in positions)})", status, logged)

        if len(groups) == 1 and groups[0][0] == list(range(size)):
            positions, function, references, count, buffer, kind = groups[0]

            def read_one_type() -> list:
                fetch(function, references, count, buffer, kind, positions)
                return buffer[:] if kind == "Real" else [float(v) for v in buffer]

            return read_one_type

        def read() -> list:
            values = [0.0] * size
            for positions, function, references, count, buffer, kind in groups:
                fetch(function, references, count, buffer, kind, positions)
                for position, value in zip(positions, buffer):
                    values[position] = float(value)
            return values

        return read

    def writer(self, names: Sequence[str]) -> Callable[[Sequence], None]:
        """A function that sets ``names`` to a sequence of values (numbers; Booleans from 0/1).

        Like :meth:`reader`, with buffers prepared once. A message logged with status error
        during the set (e.g. an input the FMU rejects) raises :class:`FmuError`.
        """
        from fmpy.fmi2 import fmi2Boolean, fmi2Integer, fmi2Real, fmi2ValueReference

        groups = []
        for kind, ctype, function, convert in (
                ("Real", fmi2Real, self._fmu.fmi2SetReal, float),
                ("Integer", fmi2Integer, self._fmu.fmi2SetInteger, int),
                ("Boolean", fmi2Boolean, self._fmu.fmi2SetBoolean, lambda v: 1 if v else 0)):
            types = (kind, "Enumeration") if kind == "Integer" else (kind,)
            positions = [i for i, n in enumerate(names) if self.variable(n).type in types]
            if positions:
                references = (fmi2ValueReference * len(positions))(
                    *[self.variable(names[i]).valueReference for i in positions])
                groups.append((positions, function, references, len(positions), ctype * len(positions),
                               convert, kind))
        unsupported = [n for n in names if self.variable(n).type not in ("Real", "Integer",
                                                                         "Enumeration", "Boolean")]
        if unsupported:
            raise InputError(f"{self.name}.{unsupported[0]}: only Real, Integer and Boolean "
                             "variables can be connected")
        component = self._fmu.component

        def write(values: Sequence) -> None:
            count = len(self.messages)
            for positions, function, references, size, array_type, convert, kind in groups:
                buffer = array_type(*[convert(values[i]) for i in positions])
                try:
                    function(component, references, size, buffer)
                    status = FMI_OK
                except FMICallException as error:
                    status = int(error.status)
                if status or len(self.messages) > count:
                    assignments = ", ".join(f"{names[i]} = {values[i]!r}" for i in positions)
                    self._check(f"fmi2Set{kind}({assignments})", status, count)

        return write

    # ------------------------------------------------------------------ FMU state
    def get_state(self):
        """fmi2GetFMUstate: a new state handle (free it with :meth:`free_state`)."""
        if not self.model.can_get_and_set_state:
            raise FmuError(self.name, "fmi2GetFMUstate", FMI_ERROR,
                           "the FMU does not declare canGetAndSetFMUstate")
        return self._call("fmi2GetFMUstate", self._fmu.getFMUstate)[1]

    def set_state(self, state) -> None:
        """fmi2SetFMUstate: restore a state from :meth:`get_state`."""
        self._call("fmi2SetFMUstate", self._fmu.setFMUstate, state)

    def free_state(self, state) -> None:
        """fmi2FreeFMUstate."""
        if state is not None and self._fmu is not None:
            self._call("fmi2FreeFMUstate", self._fmu.freeFMUstate, state)
