"""Bounds on untrusted input, in one place (issue 22): names, free text, values shown in messages, steps.

Every reader of a user-named file, SSD or FMU parameter applies these bounds when it loads its
input, before any work starts, so that a hostile value fails in a second with one line instead
of running for minutes (a 10 MB name in a plot title), writing outside the output folder (a run
named ``../../x``) or printing what a file that is not of the expected kind holds (a
credentials file named as a vehicle file). The standalone C FMUs apply the same numbers.

- :data:`MAX_NAME_CHARS`: a name (vehicle, scenario, SSD system, run) is at most 100
  characters; a name that becomes a file name (a run's ``<name>.csv``) is a plain label
  (:func:`check_label`: no ``/``, ``\\``, ``..`` or control characters).
- :data:`MAX_TEXT_CHARS`: free text (a description) is at most 4096 characters.
- :data:`MAX_RUN_STEPS`: a run takes at most 10^7 communication steps (a 1e-300 s step is refused
  before it starts, like the FMU's sub-step limit).
- :func:`shown`: how a message shows a value read from a file: numbers as a short prefix, clearly
  cut, other values by their JSON type and size only -- never the text of a string.
"""

from __future__ import annotations

import json
import math
import os
import unicodedata
from pathlib import Path

from .errors import InputError

#: Longest name [characters] of a vehicle, scenario, SSD system or run.
MAX_NAME_CHARS = 100
#: Longest free text [characters]: a description of a vehicle, system or run.
MAX_TEXT_CHARS = 4096
#: Most communication steps of one run (scenario A: 10^4 at 1 ms; a day at 10 ms: 8.6 10^6).
MAX_RUN_STEPS = 10_000_000
#: Shortest autopilot sample period [s] (1 MHz; the RK4 step floor, integrate.MIN_STEP_S).
MIN_SAMPLE_PERIOD_S = 1.0e-6
#: Most autopilot samples one FMU doStep may take (like the vehicle's integrate.MAX_SUBSTEPS: a
#: doStep of 1e300 s ran for ever).
MAX_SAMPLES_PER_STEP = 1_000_000
#: Most vehicle hold steps per autopilot sample period (``flexvehicle ase --communication-step``).
MAX_HOLD_SUBSTEPS = 1000
#: Most candidate terms of a GANAM fit (an aerodynamic model holds at most 2000 terms) and the
#: largest exponent of a term (the aerodynamic model format's; also the largest ``max_order``).
MAX_CANDIDATES = 2000
MAX_TERM_EXPONENT = 30
#: Longest line of a fit database [characters] (a row of 10^5 cells of 10 characters).
MAX_CSV_LINE_CHARS = 1024 * 1024
#: Largest modelDescription.xml [bytes] and most variables of an FMU the master reads.
MAX_MODEL_DESCRIPTION_BYTES = 16 * 1024 * 1024
MAX_MODEL_VARIABLES = 50_000
#: Most components of one system (each instance extracts its FMU).
MAX_COMPONENTS = 64
#: Most characters of a number shown in a message (longer ones are cut, ending in "...").
MAX_SHOWN_NUMBER_CHARS = 24
#: Largest magnitude of a Real value the co-simulation master sets (``--param``, a parameter
#: set): the vehicle file's SI range; 1e308 overflowed the FMUs' arithmetic.
MAX_ABS_REAL = 1e15
#: FMI 2.0 Integers are 32-bit: a larger value would reach the FMU modulo 2^32.
INT32_RANGE = (-2**31, 2**31 - 1)
#: Largest factor on a thrust curve (``thrust_scale``).
MAX_THRUST_SCALE = 100.0
#: Largest thrust [N] the vehicle FMU takes as its ``thrust`` input (a Saturn V has 3.5e7 N).
MAX_THRUST_N = 1e9
#: Most digits of a JSON integer (a 64-bit integer has 20; longer ones are refused on reading).
MAX_JSON_INTEGER_DIGITS = 30


def _cut(text: str, limit: int) -> str:
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def shown(value, recognized: bool = False) -> str:
    """``value`` (parsed from an untrusted file) as a message may show it.

    A number is shown as written, cut to :data:`MAX_SHOWN_NUMBER_CHARS` characters (an integer of
    more digits by its number of digits); ``true``/``false``/``null`` as such; a string, list or
    object only by its type and size (``a string of 12 characters``), so that a message never
    prints the content of a file that was not written as the kind of file it was read as.
    With ``recognized`` (the file has been recognized as its kind: a vehicle file's keys, a
    thrust curve's header) a string, list or object is shown as JSON, cut to 60 characters.
    """
    if recognized and isinstance(value, (str, list, tuple, dict)):
        try:
            return _cut(json.dumps(value) if not isinstance(value, str) else repr(value), 60)
        except (TypeError, ValueError):
            pass
    if value is None or isinstance(value, bool):
        return {None: "null", True: "true", False: "false"}[value]
    if isinstance(value, int):
        digits = len(str(abs(value))) if abs(value).bit_length() < 1000 else None
        if digits is None or digits > MAX_SHOWN_NUMBER_CHARS:
            return "an integer of more than {} digits".format(MAX_SHOWN_NUMBER_CHARS)
        return str(value)
    if isinstance(value, float):
        return _cut(repr(value) if math.isfinite(value) else str(value), MAX_SHOWN_NUMBER_CHARS)
    if isinstance(value, str):
        return f"a string of {_count(len(value), 'character')}"
    if isinstance(value, (list, tuple)):
        return f"a list of {_count(len(value), 'item')}"
    if isinstance(value, dict):
        return f"an object of {_count(len(value), 'key')}"
    try:
        number = float(value)  # numpy scalars
    except (TypeError, ValueError, OverflowError):
        return f"a {type(value).__name__}"
    return _cut(repr(number), MAX_SHOWN_NUMBER_CHARS)


def shown_name(text: str, limit: int = 40) -> str:
    """A name for a message: its repr, cut to ``limit`` characters (for names that are refused)."""
    return _cut(repr(str(text)[:limit + 1]), limit + 2)


def _control(character: str) -> bool:
    return unicodedata.category(character) in ("Cc", "Cf", "Zl", "Zp", "Cs", "Co", "Cn")


def check_text(text, what: str, limit: int = MAX_TEXT_CHARS) -> str:
    """``text`` if it is a string of at most ``limit`` characters, else an :class:`InputError`."""
    if not isinstance(text, str):
        raise InputError(f"{what} must be a string, not {shown(text)}")
    if len(text) > limit:
        raise InputError(f"{what}: {len(text)} characters, more than the limit of {limit}")
    return text


def check_name(text, what: str) -> str:
    """A name (at most :data:`MAX_NAME_CHARS` characters, no control characters); returns it."""
    check_text(text, what, MAX_NAME_CHARS)
    if any(_control(character) for character in text):
        raise InputError(f"{what} {shown_name(text)}: holds control characters")
    return text


def check_label(text, what: str) -> str:
    """A name that becomes part of a file name: :func:`check_name`, not empty, and none of
    ``/``, ``\\``, ``..`` or a NUL; returns it."""
    check_name(text, what)
    if not text.strip():
        raise InputError(f"{what} is empty")
    if "/" in text or "\\" in text or ".." in text or "\0" in text:
        raise InputError(f"{what} {shown_name(text)}: must be a plain label (no '/', '\\' or '..'), "
                         "it names an output file")
    return text


def staged_file(staging: str | os.PathLike, file_name: str, what: str = "output file") -> Path:
    """``staging / file_name``, checked to be a file directly inside the staging folder."""
    check_label(file_name, what)
    path = Path(staging) / file_name
    if path.parent != Path(staging) or os.path.islink(path):
        raise InputError(f"{what} {shown_name(file_name)}: not a plain file name")
    return path


def check_step_count(span_s: float, step_s: float, span_name: str, step_name: str) -> None:
    """Refuse a run of more than :data:`MAX_RUN_STEPS` steps (``span_s / step_s``), before the
    exact count is computed (which would take the time of the run for a 1e-300 s step)."""
    if not (step_s > 0.0 and math.isfinite(span_s)):
        return  # the callers' own checks name these
    steps = span_s / step_s
    if not steps <= MAX_RUN_STEPS * (1.0 + 1e-9):
        count = f"{steps:.3g}" if math.isfinite(steps) else "more than 1e308"
        raise InputError(f"{span_name} {span_s:.9g} s is {count} steps of {step_name} {step_s:.3g} s; "
                         f"a run takes at most {MAX_RUN_STEPS:.0e} steps")
