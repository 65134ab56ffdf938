"""Writing results so that a failed run leaves nothing half-written and a folder holds one run.

:func:`atomic_output_dir` gives a temporary folder next to the destination; the files written
into it reach the destination only when the ``with`` block finishes without an exception. A
run that fails (or is interrupted) leaves the destination as it was and no staging folder.

With ``replace_all=True`` (what every command line uses) the destination becomes exactly the
staging folder: the old folder is moved aside and the new one renamed into its place, so the
folder always holds the complete results of one run (never an old ``rigid.csv`` beside a new
elastic summary), and two runs writing the same folder at once leave the results of one of
them, whole. Such folders carry a marker file, :data:`MARKER`; a non-empty folder without it
(files the user put there, ``--out .``) is refused rather than replaced. The swap is done
under a lock (``fcntl.flock`` on ``.<name>.lock`` beside the folder, opened without following
a link, removed afterwards), so concurrent runs commit one after the other. The current folder
(``--out .``) cannot be renamed: its entries are replaced in place, recoverably
(:func:`recover_replacement`: an interrupted replacement is undone at once, or finished or
undone by the next run into the folder).

:func:`check_output_dir` makes the same checks up front, so that a command can refuse a bad
``--out`` (an existing file, a folder that cannot be created, a foreign folder) before it
starts the work.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import stat
import tempfile
import time
import uuid
from pathlib import Path

from .errors import InputError
from .files import _kind

#: Longest folder name of ``--out`` [bytes]: the staging folder adds about 30 (NAME_MAX is 255).
_MAX_NAME_BYTES = 200
#: The file that marks a folder as written by a flexvehicle or flexcosim run.
MARKER = ".flexvehicle-output"
#: Inside an output folder replaced in place (``--out .``): the old entries while the new ones
#: move in, and the names of the new ones (:func:`recover_replacement`).
ASIDE = ".flexvehicle-replacing"
JOURNAL = ".flexvehicle-replacing.json"


def _first_existing_ancestor(path: Path) -> Path:
    for candidate in (path, *path.parents):
        if os.path.lexists(candidate):
            return candidate
    return Path(".")


def check_output_dir(destination: str | os.PathLike, option: str = "--out",
                     replace_all: bool = True) -> Path:
    """Check that ``destination`` can become an output folder; return it as a Path.

    Raises
    ------
    InputError
        When it names an existing file, a folder that cannot be created (a file on the way, no
        write permission) or, with ``replace_all``, a non-empty folder that no run wrote
        (it holds no :data:`MARKER`).
    """
    text = os.fspath(destination)
    if not text.strip():
        raise InputError(f"{option} is empty: give an output folder")
    destination = Path(text)
    if any(len(part.encode("utf-8", "surrogateescape")) > _MAX_NAME_BYTES for part in destination.parts):
        raise InputError(f"{option} {text[:60]}...: a folder name is longer than {_MAX_NAME_BYTES} bytes")
    if len(os.fsencode(os.path.abspath(text))) > 3000:
        raise InputError(f"{option}: the path is longer than 3000 bytes")
    if os.path.lexists(destination) and not destination.is_dir():
        if destination.is_symlink() and not destination.exists():
            kind = "a broken link"
        else:
            try:
                mode = os.stat(destination).st_mode
            except OSError:
                mode = 0
            kind = "a file, not a folder" if stat.S_ISREG(mode) else f"{_kind(mode)}, not a folder"
        raise InputError(f"{option} {text}: exists and is {kind}")
    if destination.is_dir():
        if replace_all and not (destination / MARKER).is_file() and not _is_real_dir(destination / ASIDE) \
                and any(destination.iterdir()):
            raise InputError(f"{option} {text}: the folder holds files that no flexvehicle run "
                             "wrote; give a new or empty folder")
        if replace_all and not os.access(destination, os.W_OK | os.X_OK):
            raise InputError(f"{option} {text}: the folder cannot be written (permissions, or immutable)")
        parent = destination.resolve().parent
    else:
        parent = destination.parent
    ancestor = _first_existing_ancestor(parent)
    if not ancestor.is_dir():
        raise InputError(f"{option} {text}: cannot create the folder: {ancestor} is not a folder")
    if not os.access(ancestor, os.W_OK | os.X_OK):
        raise InputError(f"{option} {text}: cannot create the folder: no write permission in {ancestor}")
    return destination


@contextlib.contextmanager
def _folder_lock(parent: Path, name: str):
    """Hold an exclusive lock on ``parent/.<name>.lock`` (created, then removed)."""
    try:
        import fcntl
    except ImportError:  # not POSIX: no lock, the swap is still whole-folder
        yield
        return
    path = parent / f".{name}.lock"
    flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    while True:
        try:  # O_NOFOLLOW: a planted link must not make the run create (or lock) its target
            handle = os.open(path, flags, 0o644)
        except OSError as error:
            if os.path.islink(path):
                raise InputError(f"--out: the lock file {path} is a symbolic link; remove it") from None
            raise InputError(f"--out: cannot create the lock file {path}: {error.strerror}") from None
        if not stat.S_ISREG(os.fstat(handle).st_mode):
            os.close(handle)
            raise InputError(f"--out: the lock file {path} is not a regular file; remove it")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX)
            try:  # the holder before us may have removed the file: lock the current one
                same = os.stat(path).st_ino == os.fstat(handle).st_ino
            except FileNotFoundError:
                same = False
        except BaseException:
            os.close(handle)
            raise
        if same:
            break
        os.close(handle)
    try:
        yield
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)
        os.close(handle)


@contextlib.contextmanager
def atomic_output_dir(destination: str | os.PathLike, replace_all: bool = False):
    """Yield a staging folder whose files land in ``destination`` only on success.

    Parameters
    ----------
    destination : path
        The output folder; created if missing.
    replace_all : bool
        False: files already there with the same names are replaced, other files are left
        alone (the FMU build folder). True: the destination is replaced as a whole by the new
        results (see the module docstring); a non-empty folder that no run wrote is refused.

    Yields
    ------
    pathlib.Path
        The staging folder to write into.

    Raises
    ------
    InputError
        A destination that cannot be an output folder (:func:`check_output_dir`).
    """
    destination = check_output_dir(destination, replace_all=replace_all)
    # absolute ("--out ." has no name); through a link: replace the folder it points to, keep the link
    destination = destination.resolve() if destination.is_symlink() else Path(os.path.abspath(destination))
    parent = destination.parent if str(destination.parent) else Path(".")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise InputError(f"--out {destination}: cannot create the folder: {error.strerror}") from None
    try:
        staging = Path(tempfile.mkdtemp(prefix=f".{destination.name}.partial-", dir=parent))
    except OSError as error:  # /proc, /sys, a read-only or full file system
        raise InputError(f"--out {destination}: cannot create the folder (cannot write in {parent}: "
                         f"{error.strerror})") from None
    if replace_all:  # the staging folder becomes the output folder: give it a folder's usual mode
        mask = os.umask(0o022)
        os.umask(mask)
        os.chmod(staging, 0o777 & ~mask)
    try:
        yield staging
        if replace_all:
            (staging / MARKER).write_text(json.dumps({
                "written_by": "flexvehicle", "pid": os.getpid(),
                "finished": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}) + "\n",
                encoding="utf-8")
        with _folder_lock(parent, destination.name):
            if replace_all:
                try:
                    _swap_in(staging, destination)
                except OSError as error:  # an immutable folder, a full disk: nothing was replaced
                    raise InputError(f"--out {destination}: cannot replace the folder: "
                                     f"{error.strerror or error}") from None
            else:
                destination.mkdir(parents=True, exist_ok=True)
                for item in sorted(staging.iterdir()):
                    target = destination / item.name
                    if target.is_dir() and not target.is_symlink():
                        shutil.rmtree(target)
                    os.replace(item, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _is_real_dir(path: Path) -> bool:
    return path.is_dir() and not path.is_symlink()


def _remove(path: Path) -> None:
    if _is_real_dir(path):
        shutil.rmtree(path)
    elif os.path.lexists(path):
        path.unlink()


def recover_replacement(destination: Path) -> None:
    """Finish or undo an in-place replacement of ``destination`` that was interrupted.

    The in-place replacement (:func:`_replace_contents`) moves the old entries into
    :data:`ASIDE`, writes the names of the new entries into :data:`JOURNAL`, moves the new
    entries in (the :data:`MARKER` last) and then removes :data:`ASIDE`. With the marker in the
    folder and the journal written the new entries are all in: the old ones are removed
    (finish); otherwise the new ones named in the journal are removed and the old ones moved
    back (undo). Called under the folder lock, before every replacement of the folder.
    """
    aside, journal = destination / ASIDE, destination / JOURNAL
    partial = destination / (JOURNAL + ".partial")
    if os.path.lexists(partial):
        _remove(partial)
    if not os.path.lexists(aside):
        if os.path.lexists(journal):
            _remove(journal)
        return
    if not _is_real_dir(aside):
        raise InputError(f"--out {destination}: {ASIDE} is not a folder; remove it")
    if journal.is_file() and not journal.is_symlink() and (destination / MARKER).is_file():
        shutil.rmtree(aside)  # finish: the new entries are all in
        journal.unlink()
        return
    if journal.is_file() and not journal.is_symlink():  # undo: the new entries out, the old ones back
        try:
            names = json.loads(journal.read_text(encoding="utf-8"))
        except (ValueError, OSError):
            names = []
        for name in names if isinstance(names, list) else []:
            if isinstance(name, str) and name not in (ASIDE, JOURNAL) and "/" not in name:
                _remove(destination / name)
    for item in aside.iterdir():
        target = destination / item.name
        if os.path.lexists(target):
            _remove(target)
        os.replace(item, target)
    aside.rmdir()
    if os.path.lexists(journal):
        _remove(journal)


def _replace_contents(staging: Path, destination: Path) -> None:
    """Replace what ``destination`` holds by what ``staging`` holds, keeping the folder itself
    (the current folder), recoverably (:func:`recover_replacement`); called under the lock."""
    aside, journal = destination / ASIDE, destination / JOURNAL
    try:
        aside.mkdir()
        if os.path.lexists(destination / MARKER):  # the marker first: a half-moved folder is not "done"
            os.replace(destination / MARKER, aside / MARKER)
        for item in destination.iterdir():
            if item.name not in (ASIDE, JOURNAL):
                os.replace(item, aside / item.name)
        names = sorted(item.name for item in staging.iterdir() if item.name != MARKER)
        partial = destination / (JOURNAL + ".partial")
        partial.write_text(json.dumps(names + [MARKER]), encoding="utf-8")
        os.replace(partial, journal)
        for name in names:
            os.replace(staging / name, destination / name)
        os.replace(staging / MARKER, destination / MARKER)
    except BaseException:
        with contextlib.suppress(OSError):
            (destination / (JOURNAL + ".partial")).unlink()
        recover_replacement(destination)  # undo (or finish, when only the clean-up was left)
        raise
    recover_replacement(destination)  # finish: remove the old entries


def _swap_in(staging: Path, destination: Path) -> None:
    """Replace ``destination`` (if any) by ``staging``; called under the folder lock."""
    if _is_real_dir(destination):
        recover_replacement(destination)  # an earlier replacement that was interrupted
    check_output_dir(destination)  # it may have changed while the run worked
    if destination.is_dir() and Path(os.getcwd()).resolve().is_relative_to(destination.resolve()):
        # the current folder (or one above it): keep the folder itself, replace what it holds
        _replace_contents(staging, destination)
        return
    old = None
    if destination.is_dir():
        old = destination.with_name(f".{destination.name}.old-{uuid.uuid4().hex[:12]}")
        os.rename(destination, old)
    try:
        os.rename(staging, destination)
    except BaseException:
        if old is not None and not os.path.lexists(destination):
            os.rename(old, destination)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
