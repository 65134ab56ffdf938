"""Test harness for built FMUs: getting them, and driving them in a fresh interpreter.

All pythonfmu FMUs in one process share that process's Python interpreter, and a misbehaving
FMU can take the process down. So the tests never load an FMU in the pytest process: each test
runs a snippet in a subprocess (:func:`run_snippet`) that returns a JSON result, and a crash
shows up as a failed test with the subprocess's exit code and output.

Parts
-----
:class:`FmuProvider`
    Paths of built FMUs for a test session: ``build/<name>.fmu`` when it is present and up to
    date (its GUID is the one ``build.py`` would give the current sources), else built once into
    a temporary folder by ``python build.py --out <tmp> --only <name>`` (in a subprocess too).
    ``tests/conftest.py`` makes one per session (fixture ``fmu_provider``).
    :meth:`FmuProvider.ssp_path` packs ``VehicleA.ssp`` from the current ``ssp/`` files and
    those FMUs (build.py's ``build_ssp``), once per session.
:func:`edited_ssp_dir`
    Extracts an ``.ssp`` into an SSD directory with text edits (bad or changed systems).
:func:`run_snippet`
    Runs Python code in a fresh interpreter with ``ARGS`` (a JSON-able dict) and the helpers of
    this module imported; the code calls ``emit(result)`` once; returns ``result``.
:class:`FmuDriver`
    For use inside snippets: one FMU instance through fmpy's ``FMU2Slave``, with log capture
    (``messages``), typed ``set``/``get`` by variable name, and ``call`` returning the FMI status
    instead of raising, so that every status can be asserted.
:func:`release_pythonfmu_libraries`
    A workaround for a crash of the HOST at process exit, which pythonfmu 0.7.0 causes in any
    Python process that loaded one of its FMUs (see below). Every snippet calls it at its end.
    The implementation lives in :mod:`flexcosim.component` (the master needs it too).

The exit crash (pythonfmu 0.7.0, Linux). The FMU library keeps its Python-interpreter state
in a static ``std::shared_ptr`` and resets it in a library destructor
(``__attribute__((destructor)) onLibraryUnload`` -> ``finalizePythonInterpreter``). The library
has STB_GNU_UNIQUE symbols, so ``dlclose`` (fmpy's freeInstance) never unloads it; at process
exit the C++ static destructors run first (``__run_exit_handlers``) and ``_dl_fini`` then calls
the library destructor on the destroyed shared_ptr: a double free. glibc then aborts the process
("corrupted double-linked list", exit -6) or not, depending on the heap layout -- measured here
from 0 to 12 crashes in 12 identical runs of a snippet that used ``simulate_fmu``, and traced
with valgrind (invalid read in ``finalizePythonInterpreter`` from ``_dl_fini`` of a block freed
in ``__run_exit_handlers``). Calling the library's exported ``finalizePythonInterpreter()``
once all its instances are freed empties the shared_ptr in time, and the exit is clean (0 of 12).
Any Python host of these FMUs (the flexcosim master too) should do the same before it exits.

Log messages (pythonfmu 0.7.0): all instances in one process log through the callbacks of the
instance created last, so :class:`FmuDriver` may see the messages of another driver that was
created after it; :class:`flexcosim.component.FmuComponent` routes them by instance name.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path


TESTS_DIR = Path(__file__).resolve().parent
ROOT = TESTS_DIR.parent
BUILD_DIR = ROOT / "build"
RESULT_MARKER = "@@FMU-SNIPPET-RESULT@@"

FMI_OK, FMI_WARNING, FMI_DISCARD, FMI_ERROR, FMI_FATAL = range(5)


# ----------------------------------------------------------------------------- build access
def load_build_module():
    """``build.py`` as a module (it has no heavy imports at module level)."""
    spec = importlib.util.spec_from_file_location("_flexvehicle_build", ROOT / "build.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("_flexvehicle_build", module)
    spec.loader.exec_module(module)
    return module


def has_native_layer(path) -> bool:
    """True if the FMU's linux64 binary is build.py's native layer (``native/``), which returns
    fmi2Error where the slave logs an error; False for pythonfmu's own binary (no C compiler at
    build time), whose statuses are only fmi2OK, fmi2Discard (doStep) and fmi2Fatal."""
    with zipfile.ZipFile(path) as archive:
        return any(name.startswith("resources/linux64/") and name.endswith(".pythonfmu")
                   for name in archive.namelist())


def fmu_guid(path: Path) -> str | None:
    """The GUID in an FMU's modelDescription.xml (None if the file is missing or unreadable)."""
    import xml.etree.ElementTree as ET
    try:
        with zipfile.ZipFile(path) as archive:
            return ET.fromstring(archive.read("modelDescription.xml")).get("guid")
    except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError):
        return None


class FmuProvider:
    """Built FMUs for the tests, found up to date in ``build/`` or built once into ``work_dir``."""

    def __init__(self, work_dir: Path, build_dir: Path = BUILD_DIR):
        self.work_dir = Path(work_dir)
        self.build_dir = Path(build_dir)
        self._build = load_build_module()
        self._paths: dict[str, Path] = {}

    def definition(self, name: str):
        for definition in self._build.FMU_DEFINITIONS:
            if definition.name == name:
                return definition
        raise KeyError(f"no FMU definition named {name!r} in build.py")

    def expected_guid(self, name: str) -> str:
        return self._build.guid_for(self.definition(name))

    def path(self, name: str) -> Path:
        """Path of an up-to-date ``<name>.fmu``; builds it (once per session) if needed."""
        if name in self._paths:
            return self._paths[name]
        expected = self.expected_guid(name)
        candidate = self.build_dir / f"{name}.fmu"
        if fmu_guid(candidate) != expected:
            out = self.work_dir / name
            completed = subprocess.run(
                [sys.executable, str(ROOT / "build.py"), "--out", str(out), "--only", name, "--no-standalone"],
                capture_output=True, text=True, cwd=ROOT, timeout=600)
            if completed.returncode != 0:
                raise RuntimeError(f"building {name} failed (exit {completed.returncode}):\n"
                                   f"{completed.stdout}\n{completed.stderr}")
            candidate = out / f"{name}.fmu"
            if fmu_guid(candidate) != expected:
                raise RuntimeError(f"{candidate}: GUID {fmu_guid(candidate)} after building, "
                                   f"expected {expected}")
        self._paths[name] = candidate
        return candidate

    def ssp_path(self, name: str = "VehicleA") -> Path:
        """An ``.ssp`` of the current ``ssp/`` files with up-to-date FMUs (packed once per session).

        Packed with build.py's :func:`build_ssp` from :meth:`path` of every FMU it needs, and
        checked like build.py checks it (schema, variables, units).
        """
        key = f"{name}.ssp"
        if key in self._paths:
            return self._paths[key]
        definition = next(d for d in self._build.SSP_DEFINITIONS if d.name == name)
        fmus = {source: self.path(Path(source).stem) for source in definition.fmu_sources()}
        out = self.work_dir / "ssp"
        out.mkdir(parents=True, exist_ok=True)
        built = self._build.build_ssp(definition, fmus, out)
        self._paths[key] = built.path
        return built.path


def edited_ssp_dir(ssp: Path, destination: Path, edits: dict | None = None,
                   remove: tuple[str, ...] = ()) -> Path:
    """Extract an ``.ssp`` into ``destination`` (an SSD directory) and edit its text files.

    Parameters
    ----------
    edits : dict, optional
        ``{file name: [(old, new), ...]}``: each ``old`` must occur in the file; all
        occurrences are replaced.
    remove : tuple of str
        Archive names to delete after extraction (e.g. ``resources/FlexibleVehicle.fmu``).
    """
    destination = Path(destination)
    with zipfile.ZipFile(ssp) as archive:
        archive.extractall(destination)
    for name, replacements in (edits or {}).items():
        path = destination / name
        text = path.read_text(encoding="utf-8")
        for old, new in replacements:
            if old not in text:
                raise AssertionError(f"{name}: {old!r} not found")
            text = text.replace(old, new)
        path.write_text(text, encoding="utf-8")
    for name in remove:
        (destination / name).unlink()
    return destination


# ----------------------------------------------------------------------------- subprocesses
_PRELUDE = f"""
import json, sys
sys.path.insert(0, {str(TESTS_DIR)!r})
from fmu_support import (FmuDriver, emit, release_pythonfmu_libraries, FMI_OK, FMI_WARNING,
                         FMI_DISCARD, FMI_ERROR, FMI_FATAL)
ARGS = json.loads(sys.argv[1])
"""
_EPILOGUE = """
release_pythonfmu_libraries()
"""


def release_pythonfmu_libraries() -> list[str]:
    """Call ``finalizePythonInterpreter()`` of every pythonfmu library loaded in this process.

    The one implementation is :func:`flexcosim.component.release_pythonfmu_libraries` (the
    master needs it too); it is imported only when called, so that a snippet's process loads
    neither flexcosim nor flexvehicle before it asks for them (some tests check that an FMU
    runs on its bundled copy of the package alone).
    """
    from flexcosim.component import release_pythonfmu_libraries as release

    return release()


def emit(result) -> None:
    """Inside a snippet: hand ``result`` (JSON-able; NaN allowed) back to the test."""
    sys.stdout.write("\n" + RESULT_MARKER + json.dumps(result) + "\n")
    sys.stdout.flush()


def run_snippet(code: str, args: dict | None = None, *, cwd: str | os.PathLike | None = None,
                timeout: float = 120.0):
    """Run ``code`` in a fresh Python interpreter and return what it passed to ``emit``.

    Parameters
    ----------
    code : str
        Python source; ``ARGS``, ``emit``, ``FmuDriver`` and the ``FMI_*`` statuses are defined.
    args : dict, optional
        JSON-able values given to the snippet as ``ARGS`` (paths as strings).
    cwd : path, optional
        Working directory of the subprocess.
    timeout : float
        Seconds before the subprocess is killed.

    Raises
    ------
    AssertionError
        If the subprocess exits non-zero (an exception, or a crash such as a segfault, exit
        -11) or emits nothing; the message holds its exit code, stdout and stderr.
    """
    completed = subprocess.run(
        [sys.executable, "-c", f"{_PRELUDE}\n{code}\n{_EPILOGUE}", json.dumps(args or {})],
        capture_output=True, text=True, cwd=cwd, timeout=timeout)
    results = [line[len(RESULT_MARKER):] for line in completed.stdout.splitlines()
               if line.startswith(RESULT_MARKER)]
    if completed.returncode != 0 or len(results) != 1:
        raise AssertionError(
            f"snippet subprocess exited with {completed.returncode} and {len(results)} results"
            f"\n--- stdout ---\n{completed.stdout[-6000:]}\n--- stderr ---\n"
            f"{completed.stderr[-6000:]}")
    return json.loads(results[0])


# ----------------------------------------------------------------------------- inside snippets
class FmuDriver:
    """One co-simulation instance of an FMU through fmpy's ``FMU2Slave`` (use in snippets).

    Parameters
    ----------
    path : str
        The ``.fmu`` file.
    instance_name : str
        FMI instance name.
    logging_on : bool
        Passed to fmi2Instantiate; pythonfmu forwards log messages only when it is True.
    unzip_dir : str, optional
        Reuse an extracted FMU (several instances of one FMU).

    It deliberately does not use :class:`flexcosim.component.FmuComponent`: the FMU tests run
    in interpreters that have not imported ``flexvehicle``, which proves that the FMUs use
    their bundled copies. Unlike FmuComponent it does not route pythonfmu's log messages by
    instance name, so with two drivers alive a message may land in the newer driver's list.
    """

    def __init__(self, path: str, instance_name: str = "instance", logging_on: bool = True,
                 unzip_dir: str | None = None):
        from ctypes import byref

        from fmpy import calloc, extract, free, read_model_description
        from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE,
                               fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                               fmi2CallbackLoggerTYPE)

        self.model_description = read_model_description(path)
        self.unzip_dir = str(unzip_dir or extract(path))
        self.owns_unzip_dir = unzip_dir is None
        self.variables = {v.name: v for v in self.model_description.modelVariables}
        self.messages: list[tuple[int, str, str]] = []

        def logger(component, instance, status, category, message):
            self.messages.append((int(status), (category or b"").decode("utf-8", "replace"),
                                  (message or b"").decode("utf-8", "replace")))

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(byref(callbacks))
        except Exception:  # noqa: BLE001 -- the proxy only formats printf-style messages
            pass
        self._callbacks = callbacks  # keep the ctypes callbacks alive
        self.fmu = FMU2Slave(guid=self.model_description.guid, unzipDirectory=self.unzip_dir,
                             modelIdentifier=self.model_description.coSimulation.modelIdentifier,
                             instanceName=instance_name)
        self.fmu.instantiate(callbacks=callbacks, loggingOn=logging_on)

    # -- calls that report the status instead of raising
    def call(self, function: str, *args, **kwargs):
        """Call an FMU2Slave method; returns ``(status, result)`` (status from the exception)."""
        from fmpy.fmi1 import FMICallException
        try:
            result = getattr(self.fmu, function)(*args, **kwargs)
        except FMICallException as error:
            return int(error.status), None
        return FMI_OK, result

    def _vr(self, name: str) -> int:
        return self.variables[name].valueReference

    def set(self, name: str, value) -> int:
        """Set one variable by name with the setter of its type; returns the status."""
        kind = self.variables[name].type
        if kind == "Real":
            return self.call("setReal", [self._vr(name)], [float(value)])[0]
        if kind == "Integer":
            return self.call("setInteger", [self._vr(name)], [int(value)])[0]
        if kind == "Boolean":
            return self.call("setBoolean", [self._vr(name)], [bool(value)])[0]
        return self.call("setString", [self._vr(name)], [str(value)])[0]

    def get(self, name: str):
        """Value of one variable by name (raises on a non-OK status)."""
        kind = self.variables[name].type
        getter = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger,
                  "Boolean": self.fmu.getBoolean, "String": self.fmu.getString}[kind]
        value = getter([self._vr(name)])[0]
        return value.decode("utf-8") if isinstance(value, bytes) else value

    def get_many(self, names) -> dict:
        return {name: self.get(name) for name in names}

    def initialize(self, start_time: float = 0.0, parameters: dict | None = None,
                   inputs: dict | None = None) -> int:
        """setupExperiment, enterInitializationMode, set parameters and inputs, exit.

        Returns the status of exitInitializationMode (setting statuses must be OK).
        """
        self.fmu.setupExperiment(startTime=start_time)
        self.fmu.enterInitializationMode()
        for name, value in {**(parameters or {}), **(inputs or {})}.items():
            status = self.set(name, value)
            if status != FMI_OK:
                raise RuntimeError(f"setting {name} = {value!r} returned status {status}")
        return self.call("exitInitializationMode")[0]

    def do_step(self, time: float, step: float) -> int:
        return self.call("doStep", currentCommunicationPoint=time, communicationStepSize=step)[0]

    def messages_since(self, count: int) -> list[tuple[int, str, str]]:
        return self.messages[count:]

    def close(self) -> None:
        """terminate, freeInstance, and remove the extracted files if this driver made them."""
        import shutil
        self.call("terminate")
        self.fmu.freeInstance()
        release_pythonfmu_libraries()
        if self.owns_unzip_dir:
            shutil.rmtree(self.unzip_dir, ignore_errors=True)
