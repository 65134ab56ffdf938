"""Writing results so that a failed run leaves nothing half-written.

:func:`atomic_output_dir` gives a temporary folder next to the destination; the files written
into it are moved into the destination only when the ``with`` block finishes without an
exception. A run that fails leaves the destination as it was.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from pathlib import Path


@contextlib.contextmanager
def atomic_output_dir(destination: str | os.PathLike):
    """Yield a staging folder whose files land in ``destination`` only on success.

    Parameters
    ----------
    destination : path
        The output folder; created if missing. Files already there with the same names are
        replaced, other files are left alone.

    Yields
    ------
    pathlib.Path
        The staging folder to write into.
    """
    destination = Path(destination)
    parent = destination.parent if str(destination.parent) else Path(".")
    parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{destination.name}.partial-", dir=parent))
    try:
        yield staging
        destination.mkdir(parents=True, exist_ok=True)
        for item in sorted(staging.iterdir()):
            target = destination / item.name
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            os.replace(item, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
