"""Errors of the co-simulation master: every one is a single readable line.

- bad user input (a missing file, an SSP that does not validate, a connection to a variable that
  does not exist, a unit mismatch, a ``--param`` that does not parse) is a
  :class:`flexvehicle.errors.InputError` (a ``ValueError``), as everywhere in the project;
- an FMU that fails a call is an :class:`FmuError`, naming the component, the FMI call and the
  FMU's own log message, e.g. ``FlexibleVehicle: fmi2ExitInitializationMode logged an error:
  invalid parameter: n_bending_modes = 9 must be within 0..6``.

pythonfmu 0.7.0 slaves cannot return fmi2Error (fmu/fmi_guard.py): they log the problem with
status error and discard the following steps. flexcosim therefore treats a message logged with
status fmi2Error or fmi2Fatal during a call as that call's status (FMI 2.0 section 2.1.5: the
status of a log message is the status the function returns).
"""

from __future__ import annotations

from flexvehicle.errors import InputError, plain_text

__all__ = ["CosimError", "FmuError", "InputError", "ParameterRefused", "STATUS_NAMES", "status_name"]

#: FMI 2.0 status codes and their names.
STATUS_NAMES = {0: "fmi2OK", 1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal",
                5: "fmi2Pending"}


def status_name(status: int) -> str:
    """``fmi2OK`` ... ``fmi2Pending`` for a status code (the number for an unknown one)."""
    return STATUS_NAMES.get(int(status), f"status {int(status)}")


def one_line(text: str) -> str:
    """``text`` with every run of whitespace (newlines too) replaced by one space, numpy scalar
    reprs by their values (:func:`flexvehicle.errors.plain_text`)."""
    return plain_text(text)


class CosimError(Exception):
    """A co-simulation failed; the message is one line."""

    def __init__(self, message: str):
        super().__init__(one_line(message))


class FmuError(CosimError):
    """An FMU call failed.

    Attributes
    ----------
    component : str
        Instance name of the component.
    call : str
        The FMI call with its arguments, e.g. ``fmi2DoStep(t = 0.001 s, h = 0.001 s)``.
    status : int
        The FMI status (returned, or the status of the error message it logged).
    fmu_message : str
        The FMU's log message for the call ('' when it logged none).
    logged : bool
        True when the call returned fmi2OK but logged an error (pythonfmu's only way to report one).
    """

    def __init__(self, component: str, call: str, status: int, fmu_message: str = "",
                 logged: bool = False):
        self.component = component
        self.call = call
        self.status = int(status)
        self.fmu_message = one_line(fmu_message)
        self.logged = logged
        verb = "logged an error" if logged else f"returned {status_name(status)}"
        text = self.fmu_message or "(the FMU logged no message)"
        super().__init__(f"{component}: {call} {verb}: {text}")


#: How the FMUs of this project begin the message of a parameter they refuse (fmu/fmi_guard.py).
INVALID_PARAMETER = "invalid parameter:"


class ParameterRefused(InputError):
    """An FMU refused a parameter value during initialization: bad input, with the FMU's message.

    The message is ``<component>: <the FMU's message>``, e.g. ``FlexibleVehicle: invalid
    parameter: n_bending_modes = 9 must be within 0..6``, whichever FMI call first reported it.
    """

    def __init__(self, component: str, fmu_message: str):
        super().__init__(f"{component}: {fmu_message}")
        self.component = component
        self.fmu_message = fmu_message

    @classmethod
    def from_fmu_error(cls, error: "FmuError") -> "ParameterRefused | None":
        """The refusal an :class:`FmuError` reports (its message says ``invalid parameter:``), or None."""
        text = error.fmu_message
        start = text.find(INVALID_PARAMETER)
        if start < 0:
            return None
        end = text.find("; " + INVALID_PARAMETER, start)  # the same refusal logged again
        return cls(error.component, text[start:end if end >= 0 else len(text)])
