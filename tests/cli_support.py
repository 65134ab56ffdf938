"""Run ``flexvehicle`` / ``flexcosim`` in the pytest process, as a subprocess would (issue 21.4).

A subprocess of either command costs 0.45-0.8 s of CPU for starting Python, numpy and the
package, even when the command only refuses its input. Tests of a refusal (one error line, the
exit code, nothing written) call :func:`run_cli` instead: the entry points the console scripts
call (``flexvehicle.cli:main``, ``flexcosim.cli:main``, see ``pyproject.toml``) with ``argv``,
standard output and error captured, ``SystemExit`` (argparse) turned into the exit code, and the
process state the command may change restored afterwards. ``tests/test_cli_support.py`` checks
on a sample of error cases that the exit code and standard error are the subprocess's, byte
for byte.

What stays in subprocesses (the tests say so where they do it): signals (SIGINT, SIGTERM),
environment variables read at start-up, ``--version`` and ``python -m``, the console scripts,
resource limits, stdin and locale, whole runs of a command (at least one per command), and
anything that loads an FMU -- all pythonfmu FMUs in one process share its interpreter
(``tests/fmu_support.py``), so :func:`run_cli` fails the test if ``flexcosim`` would
instantiate one.

Restored after each call: the working directory, ``os.environ``, the umask, every signal
handler, the root logger's handlers and level, the warnings filters, and the matplotlib
figures the command left open.
"""

from __future__ import annotations

import contextlib
import io
import logging
import os
import signal
import subprocess
import sys
import threading
import warnings
from dataclasses import dataclass, field

#: The entry point of each command, by the module name a test's command list ends with.
_ENTRY_POINTS = {
    "flexvehicle": ("flexvehicle.cli", "main"),
    "flexvehicle.cli": ("flexvehicle.cli", "main"),
    "flexcosim": ("flexcosim.cli", "main"),
    "flexcosim.cli": ("flexcosim.cli", "main"),
}


@dataclass
class CliResult:
    """What the tests read of a :class:`subprocess.CompletedProcess`."""

    args: list = field(default_factory=list)
    returncode: int = 0
    stdout: str = ""
    stderr: str = ""


class FmuInstantiated(BaseException):
    """An in-process ``flexcosim`` run reached an FMU instantiation (not caught by the CLI)."""


def _entry_point(command):
    """``(module, function)`` for ``[python, "-m", "flexvehicle"]``, ``"flexcosim"``, ..."""
    name = command if isinstance(command, str) else command[-1]
    try:
        module, function = _ENTRY_POINTS[str(name)]
    except KeyError:
        raise ValueError(f"run_cli runs flexvehicle or flexcosim, not {command!r}") from None
    import importlib

    return getattr(importlib.import_module(module), function)


def _exit_code(error: SystemExit) -> tuple[int, str]:
    """The exit status and the text Python prints for ``SystemExit(code)`` at the top level."""
    code = error.code
    if code is None:
        return 0, ""
    if isinstance(code, int):
        return code, ""
    return 1, f"{code}\n"


@contextlib.contextmanager
def _no_fmu_instances():
    """Within the block, instantiating an FMU raises :class:`FmuInstantiated`."""
    from flexcosim import component

    original = component.FmuComponent.__init__

    def refuse(self, model, name, *args, **kwargs):
        raise FmuInstantiated(f"an in-process CLI run would instantiate the FMU of {name}: "
                              "run this case in a subprocess (tests/cli_support.py)")

    component.FmuComponent.__init__ = refuse
    try:
        yield
    finally:
        component.FmuComponent.__init__ = original


class _TimedOut(BaseException):
    """The time limit of :func:`run_cli` ran out (not caught by the CLI's ``except Exception``)."""


@contextlib.contextmanager
def _time_limit(seconds):
    """Within the block, raise :class:`_TimedOut` after ``seconds`` of wall time (None: no limit)."""
    if seconds is None:
        yield
        return

    def expire(signum, frame):
        raise _TimedOut()

    previous = signal.signal(signal.SIGALRM, expire)
    signal.setitimer(signal.ITIMER_REAL, float(seconds))
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


@contextlib.contextmanager
def _process_state_restored(cwd, env):
    old_cwd = os.getcwd()
    old_environ = dict(os.environ)
    old_umask = os.umask(0o022)
    os.umask(old_umask)
    handlers = {}
    for signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGPIPE, signal.SIGALRM):
        handlers[signum] = signal.getsignal(signum)
    root = logging.getLogger()
    old_handlers, old_level = list(root.handlers), root.level
    figures = None
    if "matplotlib.pyplot" in sys.modules:
        figures = set(sys.modules["matplotlib.pyplot"].get_fignums())
    try:
        if env is not None:
            os.environ.clear()
            os.environ.update({str(k): str(v) for k, v in env.items()})
        if "COLUMNS" not in os.environ:  # argparse wraps usage to the terminal: a pipe's 80 columns
            os.environ["COLUMNS"] = "80"
        if cwd is not None:
            os.chdir(cwd)
        with warnings.catch_warnings():
            yield
    finally:
        os.chdir(old_cwd)
        if dict(os.environ) != old_environ:
            os.environ.clear()
            os.environ.update(old_environ)
        os.umask(old_umask)
        for signum, handler in handlers.items():
            if handler is not None and signal.getsignal(signum) is not handler:
                signal.signal(signum, handler)
        root.handlers[:] = old_handlers
        root.setLevel(old_level)
        if "matplotlib.pyplot" in sys.modules:
            pyplot = sys.modules["matplotlib.pyplot"]
            for number in set(pyplot.get_fignums()) - (figures or set()):
                pyplot.close(number)


def run_cli(command, *args, cwd=None, env=None, timeout=None) -> CliResult:
    """Run ``command`` (``[python, "-m", "flexvehicle"]``, ``"flexcosim"``, ...) with ``args``
    in this process; returns the exit code and the captured standard output and error.

    ``cwd`` and ``env`` (the whole environment, like :func:`subprocess.run`'s) hold for the
    call only. ``timeout`` (seconds of wall time, in the main thread) raises
    :class:`subprocess.TimeoutExpired` as :func:`subprocess.run` does, so that a bound that no
    longer holds fails the test instead of hanging it (the interval timer interrupts Python
    code, not one long C call). Raises :class:`AssertionError` if a ``flexcosim`` run would
    instantiate an FMU.
    """
    main = _entry_point(command)
    if timeout is not None and threading.current_thread() is not threading.main_thread():
        timeout = None                                    # signals reach the main thread only
    argv = [os.fspath(a) if isinstance(a, os.PathLike) else str(a) for a in args]
    out, err = io.StringIO(), io.StringIO()
    with _process_state_restored(cwd, env):
        try:
            with _no_fmu_instances(), _time_limit(timeout), contextlib.redirect_stdout(out), \
                    contextlib.redirect_stderr(err):
                try:
                    code = main(argv)
                    code = 0 if code is None else int(code)
                except SystemExit as error:
                    code, text = _exit_code(error)
                    err.write(text)
        except FmuInstantiated as error:
            raise AssertionError(str(error)) from None
        except _TimedOut:
            raise subprocess.TimeoutExpired([str(command), *argv], timeout, out.getvalue(), err.getvalue()) from None
    return CliResult(args=[*(command if isinstance(command, list) else [command]), *argv],
                     returncode=code, stdout=out.getvalue(), stderr=err.getvalue())
