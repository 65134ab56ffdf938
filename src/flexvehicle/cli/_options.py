"""One wording for option errors, and the library's field names translated to the options typed.

Every command says what is wrong with an option the same way, naming the option the user typed
and the value (``--step -0.001: must be > 0``, ``--modes 25: must be within 0..20``):
:func:`option_error`. The library (``ModelOptions``, ``modal_analysis``, ``AutopilotParameters``)
names its own fields (``n_bending_modes = 25 must be within 0..20``); :func:`as_typed` rewrites
such a message in the option wording when the command has that option, so that the user reads
``--modes``, not ``n_bending_modes``. :func:`did_you_mean` is the hint of every "unknown name"
message.
"""

from __future__ import annotations

import difflib
import math
import re

#: Library field -> the option that sets it (in every command that has the option).
OPTION_OF_FIELD = {
    "mach": "--mach",
    "n_bending_modes": "--modes",
    "n_bending": "--modes",
    "n_torsion_modes": "--torsion-modes",
    "n_torsion": "--torsion-modes",
    "n_elements": "--elements",
    "stiffness_scale": "--stiffness-scale",
    "imu_station_m": "--imu-station",
    "rate_gain_s": "--rate-gain",
    "roll_gain_s": "--roll-gain",
    "notch_frequency_hz": "--notch",
    "sample_period_s": "--sample-period",
    "altitude_m": "--altitude",
    "thrust_n": "--thrust",
    "step_s": "--step",
    "stop_s": "--stop",
    "output_interval_s": "--output-interval",
    "alpha_limit_deg": "--alpha-limit",
}

#: ``--option = value [unit] must ...``: an option named, in the older wording.
_OPTION_MESSAGE = re.compile(r"^(?P<option>--[a-z][a-z0-9-]*) = (?P<value>\S+?)(?: (?P<unit>[A-Za-z/^0-9]+))?:? "
                             r"(?P<reason>must .*)$")
#: ``field = value must ...`` or ``field = value: ...`` at the start of a message.
_FIELD_MESSAGE = re.compile(r"^(?P<field>[a-z_][a-z0-9_]*) = (?P<value>\S+?):? (?P<reason>(must|is|should) .*)$")


def _show(value) -> str:
    if isinstance(value, float):
        return f"{value:g}" if math.isfinite(value) else str(value)
    return str(value)


def option_error(option: str, value, reason: str):
    """The :class:`~flexvehicle.errors.InputError` of a bad option value, in the one wording:
    ``--step -0.001: must be > 0``."""
    from ..errors import InputError

    return InputError(f"{option} {_show(value)}: {reason}")


def as_typed(message: str, options) -> str:
    """``message`` with a leading library field (``n_elements = 5 must be at least 10``) written
    as the option the user typed (``--elements 5: must be at least 10``), when ``options`` (the
    option strings of the command) holds that option; otherwise ``message`` unchanged."""
    typed = _OPTION_MESSAGE.match(message)
    if typed and typed["option"] in options:  # "--step = 1e-300 s must be ..." -> "--step 1e-300 s: must be ..."
        unit = f" {typed['unit']}" if typed["unit"] else ""
        return f"{typed['option']} {typed['value']}{unit}: {typed['reason']}"
    match = _FIELD_MESSAGE.match(message)
    if not match:
        return message
    option = OPTION_OF_FIELD.get(match["field"])
    if option is None or option not in options:
        return message
    value = match["value"].strip("'\"")
    try:
        value = _show(float(value)) if "." in value or "e" in value.lower() else value
    except ValueError:
        pass
    return f"{option} {value}: {match['reason']}"


def option_strings(parser) -> set:
    """Every option string of an argparse parser (``{"--modes", "--out", ...}``)."""
    if parser is None:
        return set()
    return {option for action in parser._actions for option in action.option_strings}  # noqa: SLF001


def did_you_mean(name: str, choices, what: str = "known") -> str:
    """`` (did you mean 'alpha0'?)`` when a choice is close, else `` (known: a, b, c)``."""
    choices = sorted(str(choice) for choice in choices)
    close = difflib.get_close_matches(str(name), choices, n=1, cutoff=0.6)
    if close:
        return f" (did you mean {close[0]!r}?)"
    shown = ", ".join(choices[:40]) + (", ..." if len(choices) > 40 else "")
    return f" ({what}: {shown})" if choices else ""


#: The one description of ``--json`` (every command).
JSON_HELP = "print the summary as one JSON object on standard output, nothing else there"


def add_json_option(parser) -> None:
    """``--json`` with :data:`JSON_HELP`."""
    parser.add_argument("--json", action="store_true", help=JSON_HELP)
