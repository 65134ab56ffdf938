"""Exception types shared by every flexvehicle module.

Every error caused by bad user input (a file, a column, a parameter value) is an
:class:`InputError`, a :class:`ValueError` subclass whose message is one readable line that
names the offending field and value. The command-line tools turn it into exit code 2.
"""


class FlexVehicleError(Exception):
    """Base class of the errors raised by flexvehicle."""


class InputError(FlexVehicleError, ValueError):
    """Bad input: the message is one line naming the field and the value."""

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))


class SimulationDiverged(FlexVehicleError):
    """A run left the model's validity; ``time_s`` and ``reason`` say where and why."""

    def __init__(self, time_s: float, reason: str):
        super().__init__(f"t = {time_s:.6g} s: {reason}")
        self.time_s = time_s
        self.reason = reason
