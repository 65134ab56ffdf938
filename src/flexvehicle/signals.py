"""Ctrl-C and SIGTERM for the command lines: end cleanly, leave nothing half-written.

Python's default SIGTERM ends the process at once, without running ``finally`` blocks, so a
run killed by ``kill`` or a job scheduler would leave its staging folder behind.
:func:`terminate_as_exception` turns SIGTERM into :class:`Terminated` (raised like Ctrl-C's
``KeyboardInterrupt``), so that every ``with`` block cleans up and the command exits with 143.

Code that calls into FMUs must not see an exception raised in the middle of an FMU call (the
slave of a pythonfmu FMU runs in the host's interpreter, and an exception there becomes
fmi2Fatal). :func:`deferred_signals` therefore only records SIGINT and SIGTERM, and
:func:`raise_if_pending` (called by the co-simulation master between FMU calls) raises the
recorded one. A second Ctrl-C while one is pending raises at once.
"""

from __future__ import annotations

import contextlib
import signal
import threading


class Terminated(BaseException):
    """The process received SIGTERM (a ``BaseException``, like ``KeyboardInterrupt``)."""


_pending: list[int] = []


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _raise_terminated(signum, frame):  # noqa: ARG001 -- signal handler signature
    raise Terminated()


@contextlib.contextmanager
def terminate_as_exception():
    """Within the block, SIGTERM raises :class:`Terminated` (no-op outside the main thread)."""
    if not _in_main_thread():
        yield
        return
    if signal.getsignal(signal.SIGTERM) is signal.SIG_IGN:
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _record(signum, frame):  # noqa: ARG001
    if signum == signal.SIGINT and signal.SIGINT in _pending:
        raise KeyboardInterrupt
    _pending.append(signum)


def raise_if_pending() -> None:
    """Raise ``KeyboardInterrupt`` or :class:`Terminated` for a signal recorded by :func:`deferred_signals`."""
    if _pending:
        signum = _pending[0]
        _pending.clear()
        if signum == signal.SIGTERM:
            raise Terminated()
        raise KeyboardInterrupt


@contextlib.contextmanager
def deferred_signals():
    """Within the block, SIGINT and SIGTERM are recorded for :func:`raise_if_pending`.

    On leaving the block a signal still pending is raised (unless an exception is already
    propagating).
    """
    if not _in_main_thread():
        yield
        return
    previous = {number: signal.signal(number, _record) for number in (signal.SIGINT, signal.SIGTERM)
                if signal.getsignal(number) is not signal.SIG_IGN}  # keep what the parent ignores
    _pending.clear()
    try:
        yield
        raise_if_pending()
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
        _pending.clear()
