"""Temporary folders of a run (an ``.ssp``'s extracted copy, each FMU's extraction), removed on SIGTERM too.

A run keeps files in the system's temporary folder while it works: the copy of an ``.ssp``
archive (:mod:`flexcosim.ssp`) and the folder fmpy extracts each FMU into
(:class:`flexcosim.component.FmuComponent`). They are removed when the run closes them; and
since SIGTERM's default action ends a process without running any cleanup, :func:`register`
installs a SIGTERM handler while folders are registered that removes them all and then ends
the process by the signal as before (or calls the Python handler that was installed, which may
do more). The handler only deletes files: it frees no FMU instance (the main thread may be
inside one), and the process is ending anyway.
"""

from __future__ import annotations

import os
import shutil
import signal
import tempfile
import threading

#: Folders still in use, to remove on SIGTERM.
_FOLDERS: set[str] = set()
_PREVIOUS_HANDLER = None


def _on_sigterm(signum, frame):
    for folder in list(_FOLDERS):
        shutil.rmtree(folder, ignore_errors=True)
    _FOLDERS.clear()
    previous = _PREVIOUS_HANDLER
    signal.signal(signal.SIGTERM, previous if callable(previous) else signal.SIG_DFL)
    if callable(previous):
        previous(signum, frame)
    else:
        os.kill(os.getpid(), signal.SIGTERM)


def register(folder: str | os.PathLike) -> str:
    """Remove ``folder`` on SIGTERM until :func:`remove` is called for it; returns it as a string.

    The handler is installed only over SIGTERM's default action or a Python handler (which it
    then calls), and only from the main thread; a process that ignores SIGTERM keeps doing so.
    """
    global _PREVIOUS_HANDLER
    folder = str(folder)
    _FOLDERS.add(folder)
    try:
        current = signal.getsignal(signal.SIGTERM)
        if (current is signal.SIG_DFL or (callable(current) and current is not _on_sigterm)) and \
                threading.current_thread() is threading.main_thread():
            _PREVIOUS_HANDLER = current
            signal.signal(signal.SIGTERM, _on_sigterm)
    except (ValueError, OSError, AttributeError):  # not the main thread, or no SIGTERM here
        pass
    return folder


def make_temporary(prefix: str) -> str:
    """A new temporary folder (``tempfile.mkdtemp``), :func:`register`-ed."""
    return register(tempfile.mkdtemp(prefix=prefix))


def remove_temporary(folder: str | os.PathLike, delete: bool = True) -> None:
    """Delete ``folder`` (unless ``delete`` is False) and stop watching it; the SIGTERM handler
    is taken back when no folder is left."""
    folder = str(folder)
    if delete:
        shutil.rmtree(folder, ignore_errors=True)
    _FOLDERS.discard(folder)
    if not _FOLDERS and signal.getsignal(signal.SIGTERM) is _on_sigterm:
        try:
            previous = _PREVIOUS_HANDLER
            signal.signal(signal.SIGTERM, previous if callable(previous) else signal.SIG_DFL)
        except (ValueError, OSError):
            pass
