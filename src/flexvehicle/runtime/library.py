"""Compile, load and call the C runtime (``native/runtime``) with :mod:`ctypes`.

The shared library holds every ``native/runtime/*.c`` file (the model code of the standalone
FMUs without their FMI entry layers). It is compiled with the system C compiler (``cc``, or
``$CC``) on first use into a cache folder named by a hash of the sources and flags, so editing
a C file rebuilds it and concurrent processes (pytest-xdist workers) share one build.

:class:`ModelInstance` wraps one instance of an ``fv_model_class`` (``fv_model.h``): the
variable table, typed set/get by name, initialization and doStep, with the model's log
messages collected in :attr:`ModelInstance.messages`.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path

from ..errors import InputError

#: Compiler flags of the in-process library (the FMU binaries use the same standard and warnings).
CFLAGS = ("-std=c99", "-O2", "-fPIC", "-Wall", "-Wextra", "-Werror", "-pedantic")
LIBRARY_NAME = "libfvruntime.so"

#: fv_status values (fv_model.h).
STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal")
FV_REAL, FV_INTEGER, FV_BOOLEAN, FV_STRING = range(4)
CAUSALITY_NAMES = ("parameter", "tunable parameter", "input", "output", "calculated parameter", "local")


class RuntimeUnavailable(RuntimeError):
    """The C runtime cannot be built or loaded here (no sources, no C compiler, compile error)."""


def source_dir() -> Path:
    """The folder of the C runtime's sources.

    ``$FLEXVEHICLE_RUNTIME_SOURCES`` when set, else ``native/runtime`` of the source tree this
    package is installed from (an editable install).
    """
    override = os.environ.get("FLEXVEHICLE_RUNTIME_SOURCES")
    folder = Path(override) if override else Path(__file__).resolve().parents[3] / "native" / "runtime"
    if not (folder / "fv_model.h").is_file():
        raise RuntimeUnavailable(
            f"the C runtime's sources are not at {folder}: install flexvehicle from its source tree "
            "(pip install -e .) or set FLEXVEHICLE_RUNTIME_SOURCES to native/runtime")
    return folder


def _sources(folder: Path) -> list[Path]:
    return sorted(folder.glob("*.c"))


def _compiler() -> str:
    compiler = os.environ.get("CC", "cc")
    if shutil.which(compiler) is None:
        raise RuntimeUnavailable(f"no C compiler found ({compiler!r} is not on PATH): the C runtime needs one")
    return compiler


def _cache_root() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "flexvehicle"


def library_path() -> Path:
    """Path of the compiled shared library, building it first when the sources changed."""
    folder = source_dir()
    sources = _sources(folder)
    compiler = _compiler()
    digest = hashlib.sha256()
    digest.update(" ".join((compiler,) + CFLAGS).encode())
    for path in sorted(folder.glob("*.[ch]")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    target_dir = _cache_root() / f"runtime-{digest.hexdigest()[:16]}"
    target = target_dir / LIBRARY_NAME
    if target.is_file():
        return target
    target_dir.mkdir(parents=True, exist_ok=True)
    handle, partial = tempfile.mkstemp(prefix=".build-", suffix=".so", dir=target_dir)
    os.close(handle)
    command = [compiler, *CFLAGS, "-shared", "-o", partial, *map(str, sources), "-lm"]
    result = subprocess.run(command, capture_output=True, text=True)
    if result.returncode != 0:
        os.unlink(partial)
        raise RuntimeUnavailable("the C runtime did not compile:\n" + result.stderr.strip())
    os.replace(partial, target)  # atomic: a concurrent build of the same sources gives the same file
    return target


_LOCK = threading.Lock()
_LIBRARY: ctypes.CDLL | None = None


def library() -> ctypes.CDLL:
    """The loaded runtime library (built on first use)."""
    global _LIBRARY
    with _LOCK:
        if _LIBRARY is None:
            _LIBRARY = ctypes.CDLL(str(library_path()))
        return _LIBRARY


# ---------------------------------------------------------------------------- fv_model.h types
_LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p)


class _LogSink(ctypes.Structure):
    _fields_ = [("log", _LOGGER), ("env", ctypes.c_void_p)]


class _Variable(ctypes.Structure):
    _fields_ = [("vr", ctypes.c_uint), ("name", ctypes.c_char_p), ("type", ctypes.c_int),
                ("causality", ctypes.c_int)]


_VP, _ST, _UI, _D = ctypes.c_void_p, ctypes.c_int, ctypes.c_uint, ctypes.c_double


class _ModelClass(ctypes.Structure):
    _fields_ = [
        ("model_identifier", ctypes.c_char_p), ("guid", ctypes.c_char_p),
        ("variables", ctypes.POINTER(_Variable)), ("n_variables", ctypes.c_size_t),
        ("state_size", ctypes.c_size_t),
        ("instantiate", ctypes.CFUNCTYPE(_VP, ctypes.c_char_p, ctypes.POINTER(_LogSink))),
        ("free_instance", ctypes.CFUNCTYPE(None, _VP)),
        ("reset", ctypes.CFUNCTYPE(_ST, _VP)),
        ("set_real", ctypes.CFUNCTYPE(_ST, _VP, _UI, _D)),
        ("get_real", ctypes.CFUNCTYPE(_ST, _VP, _UI, ctypes.POINTER(_D))),
        ("set_integer", ctypes.CFUNCTYPE(_ST, _VP, _UI, ctypes.c_int)),
        ("get_integer", ctypes.CFUNCTYPE(_ST, _VP, _UI, ctypes.POINTER(ctypes.c_int))),
        ("set_boolean", ctypes.CFUNCTYPE(_ST, _VP, _UI, ctypes.c_int)),
        ("get_boolean", ctypes.CFUNCTYPE(_ST, _VP, _UI, ctypes.POINTER(ctypes.c_int))),
        ("set_string", ctypes.CFUNCTYPE(_ST, _VP, _UI, ctypes.c_char_p)),
        ("get_string", ctypes.CFUNCTYPE(_ST, _VP, _UI, ctypes.POINTER(ctypes.c_char_p))),
        ("enter_initialization", ctypes.CFUNCTYPE(_ST, _VP, _D)),
        ("exit_initialization", ctypes.CFUNCTYPE(_ST, _VP)),
        ("do_step", ctypes.CFUNCTYPE(_ST, _VP, _D, _D)),
        ("state", ctypes.CFUNCTYPE(_VP, _VP)),
        ("state_restored", ctypes.CFUNCTYPE(_ST, _VP)),
    ]


class ModelInstance:
    """One instance of a C model class, called in process (no FMI layer).

    Parameters
    ----------
    class_symbol : str
        The exported ``fv_model_class`` constant, e.g. ``"fv_thrust_atmosphere_class"``.
    resource_dir : str or os.PathLike, optional
        Folder the model reads its exported data from (the FMU's ``resources``).

    Raises
    ------
    RuntimeUnavailable
        When the library cannot be built or the instance cannot be made.
    InputError
        From :meth:`check` when a call returns Error or worse.
    """

    def __init__(self, class_symbol: str, resource_dir: str | os.PathLike | None = None):
        self._class = _ModelClass.in_dll(library(), class_symbol)
        self.variables = {}
        for index in range(self._class.n_variables):
            variable = self._class.variables[index]
            self.variables[variable.name.decode()] = (variable.vr, variable.type, variable.causality)
        self.messages: list[tuple[str, str, str]] = []

        def log(_env, status, category, message):
            self.messages.append((STATUS_NAMES[status], (category or b"").decode(),
                                  (message or b"").decode("utf-8", "replace")))

        self._logger = _LOGGER(log)  # kept alive as long as the instance
        self._sink = _LogSink(self._logger, None)
        folder = None if resource_dir is None else os.fsencode(os.fspath(resource_dir))
        self._instance = self._class.instantiate(folder, ctypes.byref(self._sink))
        if not self._instance:
            raise RuntimeUnavailable(f"{self.model_identifier}: instantiate failed: {self.last_message()}")

    @property
    def model_identifier(self) -> str:
        return self._class.model_identifier.decode()

    @property
    def guid(self) -> str:
        return self._class.guid.decode()

    def last_message(self) -> str:
        return self.messages[-1][2] if self.messages else "(no message)"

    def check(self, status: int, what: str) -> int:
        """Raise :class:`InputError` with the model's last message for Error and Fatal."""
        if status >= 3:
            raise InputError(f"{self.model_identifier}.{what}: {STATUS_NAMES[status]}: {self.last_message()}")
        return status

    def _lookup(self, name: str, kind: int) -> int:
        try:
            vr, vtype, _ = self.variables[name]
        except KeyError:
            raise KeyError(f"{self.model_identifier} has no variable {name!r}") from None
        if vtype != kind:
            raise TypeError(f"{self.model_identifier}.{name} is not of that type")
        return vr

    def set(self, name: str, value) -> int:
        """Set a variable by name with the setter of its type; returns the fv_status."""
        vr, vtype, _ = self.variables[name]
        if vtype == FV_REAL:
            return self._class.set_real(self._instance, vr, float(value))
        if vtype == FV_INTEGER:
            return self._class.set_integer(self._instance, vr, int(value))
        if vtype == FV_BOOLEAN:
            return self._class.set_boolean(self._instance, vr, 1 if value else 0)
        return self._class.set_string(self._instance, vr, os.fsencode(value) if isinstance(value, str) else value)

    def get(self, name: str):
        """The value of a variable by name (float, int, bool or str); raises on Error."""
        vr, vtype, _ = self.variables[name]
        if vtype == FV_REAL:
            value = ctypes.c_double()
            self.check(self._class.get_real(self._instance, vr, ctypes.byref(value)), f"get {name}")
            return value.value
        if vtype in (FV_INTEGER, FV_BOOLEAN):
            value = ctypes.c_int()
            getter = self._class.get_integer if vtype == FV_INTEGER else self._class.get_boolean
            self.check(getter(self._instance, vr, ctypes.byref(value)), f"get {name}")
            return value.value if vtype == FV_INTEGER else bool(value.value)
        value = ctypes.c_char_p()
        self.check(self._class.get_string(self._instance, vr, ctypes.byref(value)), f"get {name}")
        return (value.value or b"").decode("utf-8", "replace")

    def enter_initialization(self, start_time: float = 0.0) -> int:
        return self._class.enter_initialization(self._instance, float(start_time))

    def exit_initialization(self) -> int:
        return self._class.exit_initialization(self._instance)

    def do_step(self, current_time: float, step_size: float) -> int:
        return self._class.do_step(self._instance, float(current_time), float(step_size))

    def reset(self) -> int:
        return self._class.reset(self._instance)

    def save_state(self) -> bytes:
        """A copy of the instance's POD block (what an FMU state holds)."""
        return ctypes.string_at(self._class.state(self._instance), self._class.state_size)

    def restore_state(self, block: bytes) -> int:
        if len(block) != self._class.state_size:
            raise ValueError("state block of the wrong size")
        ctypes.memmove(self._class.state(self._instance), block, len(block))
        return self._class.state_restored(self._instance)

    def close(self) -> None:
        if self._instance:
            self._class.free_instance(self._instance)
            self._instance = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:  # interpreter shutdown
            pass
