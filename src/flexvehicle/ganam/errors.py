"""The error type of the GANAM fitter."""

from ..errors import InputError


class GanamInputError(InputError):
    """Bad input to a GANAM fit or model file: one line naming the field and the value.

    A :class:`ValueError` (through :class:`flexvehicle.errors.InputError`), so the command line
    turns it into exit code 2.
    """
