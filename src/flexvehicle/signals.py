"""Ctrl-C and SIGTERM for the command lines: end cleanly, leave nothing half-written.

Python's default SIGTERM ends the process at once, without running ``finally`` blocks, so a
run killed by ``kill`` or a job scheduler would leave its staging folder behind.
:func:`terminate_as_exception` turns SIGTERM into :class:`Terminated` (raised like Ctrl-C's
``KeyboardInterrupt``), so that every ``with`` block cleans up and the command exits with 143.

Code that calls into FMUs must not see an exception raised in the middle of an FMU call (the
slave of a pythonfmu FMU runs in the host's interpreter, and an exception there becomes
fmi2Fatal). :func:`deferred_signals` therefore only records SIGINT and SIGTERM, and
:func:`raise_if_pending` (called by the co-simulation master between FMU calls) raises the
recorded one. A second Ctrl-C while one is pending raises at once. SIGTERM is recorded by the
handler of :func:`terminate_as_exception` (what the command lines install), so that handlers
chained in front of it (``flexcosim.temporary``) still run.
"""

from __future__ import annotations

import contextlib
import signal
import threading


class Terminated(BaseException):
    """The process received SIGTERM (a ``BaseException``, like ``KeyboardInterrupt``)."""


_pending: list[int] = []
#: Depth of :func:`deferred_signals` blocks; while > 0 the handlers only record the signal.
_deferring = 0


def _in_main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _on_sigterm(signum, frame):  # noqa: ARG001 -- signal handler signature
    if _deferring:
        _pending.append(signal.SIGTERM)
        return
    raise Terminated()


@contextlib.contextmanager
def terminate_as_exception():
    """Within the block, SIGTERM raises :class:`Terminated` (no-op outside the main thread).

    Inside a :func:`deferred_signals` block the same handler only records the signal. Handlers
    that other code installs on top of this one and then calls (``flexcosim.temporary`` removes
    the run's temporary folders first) keep working.
    """
    if not _in_main_thread() or signal.getsignal(signal.SIGTERM) is signal.SIG_IGN:
        yield
        return
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _on_sigint(signum, frame):  # noqa: ARG001
    if signal.SIGINT in _pending:  # a second Ctrl-C: at once
        raise KeyboardInterrupt
    _pending.append(signal.SIGINT)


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
    """Within the block, SIGINT (and SIGTERM, under :func:`terminate_as_exception`) are only
    recorded, for :func:`raise_if_pending`.

    On leaving the block a signal still pending is raised (unless an exception is already
    propagating). Outside the main thread it does nothing.
    """
    global _deferring
    if not _in_main_thread():
        yield
        return
    previous = None
    if signal.getsignal(signal.SIGINT) is not signal.SIG_IGN:  # keep what the parent ignores
        previous = signal.signal(signal.SIGINT, _on_sigint)
    if not _deferring:
        _pending.clear()
    _deferring += 1
    try:
        yield
    finally:
        _deferring -= 1
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    if not _deferring:
        raise_if_pending()
