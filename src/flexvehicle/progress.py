"""A small progress bar on standard error for the long-running commands.

It draws a bar when standard error is a terminal and prints a line at every tenth otherwise
(so CI logs stay short); ``enabled=False`` silences it (used with ``--json``).
"""

from __future__ import annotations

import sys
import time


class ProgressBar:
    """Progress of ``total`` units of work, e.g. simulated seconds or sweep cases.

    Parameters
    ----------
    total : float
        Amount of work at completion (same unit as the values given to :meth:`update`).
    label : str
        Text in front of the bar.
    enabled : bool
        False draws nothing.
    stream : file, optional
        Where to draw; standard error by default.
    """

    def __init__(self, total: float, label: str = "", enabled: bool = True, stream=None):
        self.total = float(total) if total else 1.0
        self.label = label
        self.enabled = enabled
        self.stream = stream if stream is not None else sys.stderr
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._start = time.perf_counter()
        self._last_draw = 0.0
        self._last_decile = -1
        self._done = 0.0

    def update(self, done: float) -> None:
        """Set the amount of work done so far (absolute, not an increment)."""
        self._done = min(float(done), self.total)
        if not self.enabled:
            return
        fraction = self._done / self.total
        now = time.perf_counter()
        if self._tty:
            if now - self._last_draw < 0.1 and fraction < 1.0:
                return
            self._last_draw = now
            width = 30
            filled = int(round(width * fraction))
            bar = "#" * filled + "-" * (width - filled)
            self.stream.write(f"\r{self.label} [{bar}] {100 * fraction:5.1f}% {now - self._start:6.1f} s")
            self.stream.flush()
        else:
            decile = int(10 * fraction)
            if decile > self._last_decile:
                self._last_decile = decile
                self.stream.write(f"{self.label} {10 * decile:3d}% ({now - self._start:.1f} s)\n")
                self.stream.flush()

    def close(self, message: str = "") -> None:
        """Finish the bar (draws 100 % when the work completed) and end the line."""
        if not self.enabled:
            return
        if self._tty:
            self.stream.write("\r\033[K" if message else "\n")
            if message:
                self.stream.write(f"{self.label} {message}\n")
        elif message:
            self.stream.write(f"{self.label} {message}\n")
        self.stream.flush()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False
