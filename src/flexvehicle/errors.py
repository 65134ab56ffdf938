"""Exception types shared by every flexvehicle module.

Every error caused by bad user input (a file, a column, a parameter value) is an
:class:`InputError`, a :class:`ValueError` subclass whose message is one readable line that
names the offending field and value. The command-line tools turn it into exit code 2.
"""


import re

#: numpy scalar reprs (numpy >= 2: ``np.float64(0.5)``, ``np.True_``) inside a message.
_NUMPY_SCALAR = re.compile(r"\b(?:np|numpy)\.(?:float|int|uint|complex|longdouble|clongdouble|str_|bytes_)"
                           r"\d*_?\(([^()]*)\)")
_NUMPY_BOOL = re.compile(r"\b(?:np|numpy)\.(True|False)_")


def plain_text(message) -> str:
    """``message`` as one line with numpy scalar reprs replaced by their values.

    ``"constant (np.float64(0.5))"`` -> ``"constant (0.5)"``; every run of whitespace (newlines
    too) becomes one space. Every error message of the project goes through it.
    """
    text = " ".join(str(message).split())
    text = _NUMPY_SCALAR.sub(r"\1", text)
    return _NUMPY_BOOL.sub(r"\1", text)


class FlexVehicleError(Exception):
    """Base class of the errors raised by flexvehicle."""


class InputError(FlexVehicleError, ValueError):
    """Bad input: the message is one line naming the field and the value."""

    def __init__(self, message: str):
        super().__init__(plain_text(message))


class SimulationDiverged(FlexVehicleError):
    """A run left the model's validity; ``time_s`` and ``reason`` say where and why."""

    def __init__(self, time_s: float, reason: str):
        super().__init__(plain_text(f"t = {time_s:.6g} s: {reason}"))
        self.time_s = time_s
        self.reason = reason
