"""The vehicle's aerodynamic model set: CA motor-on, CA motor-off, CY, CN, Cl, Cm, Cn.

Seven GANAM polynomials in alpha, beta [rad] and Mach number (SPEC section 2): CA axial force
(positive aft), CY side force (along +y), CN normal force (positive up, along -z), Cl, Cm, Cn
moments about the centre of gravity; reference area S = pi D^2 / 4 and length D. The paper's
C_X is our CA and its C_Z our CN. Body forces: Fx = -qbar S CA, Fy = qbar S CY,
Fz = -qbar S CN; moments qbar S D (Cl, Cm, Cn).

:func:`vehicle_a_model` returns vehicle A's models, the paper's eqs. (77)-(83), shipped as
``data/aero_vehicle_a.json``.

Model-set file (JSON), ``format`` ``"flexvehicle.aero-model-set"``, ``version`` 1::

    {"format": "flexvehicle.aero-model-set", "version": 1, "vehicle": "...", "description": "...",
     "models": {"CA_motor_on": <GANAM model object>, "CA_motor_off": ..., "CY": ..., "CN": ...,
                "Cl": ..., "Cm": ..., "Cn": ...}}

each model object as written by :meth:`flexvehicle.ganam.GanamModel.to_dict`, with inputs
among ``alpha`` [rad], ``beta`` [rad] and ``mach``.

The scalar methods used inside the equations of motion are compiled once per model set into
plain Python arithmetic on floats (no numpy per call).
"""

from __future__ import annotations

import functools
import json
import math
import os
import re
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from .errors import InputError
from .limits import shown
from .ganam.model import GanamModel, read_json, write_json

AERO_FORMAT = "flexvehicle.aero-model-set"
AERO_VERSION = 1
MODEL_KEYS = ("CA_motor_on", "CA_motor_off", "CY", "CN", "Cl", "Cm", "Cn")
AERO_INPUTS = ("alpha", "beta", "mach")
_ANGLE_UNITS = ("", "rad")
_MACH_UNITS = ("", "1", "-")
_DATA_FILE = Path(__file__).resolve().parent / "data" / "aero_vehicle_a.json"
#: Read when the module is imported, so that a bundled copy of the package (inside an FMU) keeps
#: working after its files are removed (see flexvehicle.vehicle).
_DATA_TEXT = _DATA_FILE.read_text(encoding="utf-8")


#: Most terms of one model of a set, and the highest exponent of an input in a term: a full
#: polynomial of total degree 20 in alpha, beta and Mach has 1771 terms. The set is compiled to
#: Python expressions (one line per power), so an exponent of 1e7 or 1e5 terms in a file would
#: take minutes or overflow the compiler's recursion.
MAX_TERMS = 2000
MAX_EXPONENT = 30


class AeroModel:
    """The vehicle's aerodynamic model set (SPEC section 2).

    Parameters
    ----------
    models : mapping
        GanamModel for each key of :data:`MODEL_KEYS` (``"CA_motor_on"``, ``"CA_motor_off"``,
        ``"CY"``, ``"CN"``, ``"Cl"``, ``"Cm"``, ``"Cn"``); inputs among alpha, beta [rad], mach.
    vehicle, description : str
        Informative text stored in the file.

    Attributes
    ----------
    models : dict of str to GanamModel
    """

    def __init__(
        self, models: Mapping[str, GanamModel], vehicle: str = "", description: str = "", where: str = "aero model"
    ):
        missing = [key for key in MODEL_KEYS if key not in models]
        if missing:
            raise InputError(f"{where}: missing model(s) {', '.join(missing)} (needs {', '.join(MODEL_KEYS)})")
        unknown = [key for key in models if key not in MODEL_KEYS]
        if unknown:
            raise InputError(f"{where}: unknown model(s) {', '.join(unknown)} (expected {', '.join(MODEL_KEYS)})")
        for key in MODEL_KEYS:
            model = models[key]
            if not isinstance(model, GanamModel):
                raise InputError(f"{where}: model {key} is a {type(model).__name__}, not a GanamModel")
            if len(model.exponents) > MAX_TERMS:
                raise InputError(f"{where}: model {key}: {len(model.exponents)} terms, more than {MAX_TERMS}")
            for index, exponents in enumerate(model.exponents):
                if max(exponents, default=0) > MAX_EXPONENT:
                    raise InputError(f"{where}: model {key}: term {index} has exponents {list(exponents)}; "
                                     f"each must be at most {MAX_EXPONENT}")
            for name in model.inputs:
                if name not in AERO_INPUTS:
                    raise InputError(f"{where}: model {key}: input {name!r} is not one of {', '.join(AERO_INPUTS)}")
                unit = model.units.get(name, "")
                allowed = _MACH_UNITS if name == "mach" else _ANGLE_UNITS
                if unit not in allowed:
                    raise InputError(
                        f"{where}: model {key}: input {name!r} has unit {unit!r}, expected {allowed[-1]!r}"
                    )
        self.models = {key: models[key] for key in MODEL_KEYS}
        self.vehicle = str(vehicle)
        self.description = str(description)
        self._compile()

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict:
        """The model set as a JSON-ready dict."""
        return {
            "format": AERO_FORMAT,
            "version": AERO_VERSION,
            "vehicle": self.vehicle,
            "description": self.description,
            "models": {key: self.models[key].to_dict() for key in MODEL_KEYS},
        }

    def to_json(self, path: str | os.PathLike) -> None:
        """Write the model-set file."""
        write_json(self.to_dict(), path)

    @classmethod
    def from_dict(cls, content, where: str = "aero model") -> "AeroModel":
        """Build a model set from :meth:`to_dict` output; errors name ``where``."""
        if not isinstance(content, Mapping):
            raise InputError(f"{where}: expected a JSON object, got {type(content).__name__}")
        if content.get("format") != AERO_FORMAT:
            raise InputError(f"{where}: format ({shown(content.get('format'))}) is not {AERO_FORMAT!r}")
        if content.get("version") != AERO_VERSION:
            raise InputError(
                f"{where}: unsupported version {shown(content.get('version'))} (this code reads {AERO_VERSION})"
            )
        models_field = content.get("models")
        if not isinstance(models_field, Mapping):
            raise InputError(f"{where}: 'models' must be an object holding {', '.join(MODEL_KEYS)}")
        models = {}
        for key, value in models_field.items():
            models[key] = GanamModel.from_dict(value, where=f"{where}: model {key}")
        return cls(models, vehicle=content.get("vehicle", ""), description=content.get("description", ""), where=where)

    @classmethod
    def from_json(cls, path: str | os.PathLike) -> "AeroModel":
        """Read a model-set file; a malformed file raises InputError naming the file and the problem."""
        return cls.from_dict(read_json(path), where=str(path))

    # ------------------------------------------------------------------ evaluation
    def _compile(self) -> None:
        """Generate the scalar fast paths as plain Python functions of floats.

        Each polynomial becomes one arithmetic expression in the powers ``a1, a2, ..``
        (alpha), ``b1, ..`` (beta), ``m1, ..`` (Mach) with the coefficients written as exact
        float literals (``repr``), so a call costs a few hundred nanoseconds.
        """
        symbols = {"alpha": "a", "beta": "b", "mach": "m"}

        def expression(model: GanamModel, derivative_of: str | None = None, at_zero_angles: bool = False) -> str:
            parts = []
            for exponents, value in zip(model.exponents, model.coefficients):
                powers = dict(zip(model.inputs, exponents))
                factor = float(value)
                if derivative_of is not None:
                    if not powers.get(derivative_of):
                        continue
                    factor *= powers[derivative_of]
                    powers[derivative_of] -= 1
                if at_zero_angles and (powers.get("alpha") or powers.get("beta")):
                    continue
                factors = [f"{symbols[name]}{power}" for name, power in powers.items() if power]
                parts.append("*".join([repr(factor)] + factors))
            return " + ".join(parts) if parts else "0.0"

        def function(signature: str, body: list[str]) -> list[str]:
            text = "\n".join(body)
            top: dict[str, int] = {}
            for symbol, power in re.findall(r"\b([abm])(\d+)\b", text):
                top[symbol] = max(top.get(symbol, 0), int(power))
            lines = [f"def {signature}:"]
            for symbol, name in (("a", "alpha"), ("b", "beta"), ("m", "mach")):
                for power in range(1, top.get(symbol, 0) + 1):
                    lines.append(f"    {symbol}{power} = " + (name if power == 1 else f"{symbol}{power - 1}*{name}"))
            return lines + body + [""]

        value = {key: expression(model) for key, model in self.models.items()}
        slope = {key: [f"({expression(model, name)})" for name in AERO_INPUTS] for key, model in self.models.items()}
        others = ("CY", "CN", "Cl", "Cm", "Cn")
        source = function(
            "coefficients(alpha, beta, mach, motor_on)",
            [
                f"    ca = ({value['CA_motor_on']}) if motor_on else ({value['CA_motor_off']})",
                "    return (ca, " + ", ".join(f"({value[key]})" for key in others) + ")",
            ],
        )
        rows = [f"([{', '.join(slope['CA_motor_on'])}] if motor_on else [{', '.join(slope['CA_motor_off'])}])"]
        rows += [f"[{', '.join(slope[key])}]" for key in others]
        source += function("derivatives(alpha, beta, mach, motor_on)", [f"    return [{', '.join(rows)}]"])
        source += function(
            "lift_slope_and_margin(mach)",
            [
                f"    cn_alpha = {expression(self.models['CN'], 'alpha', at_zero_angles=True)}",
                f"    cm_alpha = {expression(self.models['Cm'], 'alpha', at_zero_angles=True)}",
                "    return (cn_alpha, -cm_alpha / cn_alpha if cn_alpha != 0.0 else nan)",
            ],
        )
        namespace = {"nan": math.nan}
        self._source = "\n".join(source)
        exec(compile(self._source, "<flexvehicle.aero compiled model set>", "exec"), namespace)  # noqa: S102
        self._coefficients = namespace["coefficients"]
        self._derivatives = namespace["derivatives"]
        self._lift_slope_and_margin = namespace["lift_slope_and_margin"]

    def coefficients(self, alpha_rad: float, beta_rad: float, mach: float, motor_on: bool) -> tuple:
        """(CA, CY, CN, Cl, Cm, Cn) at one flight condition (scalar fast path).

        Parameters
        ----------
        alpha_rad, beta_rad : float
            Angle of attack and sideslip [rad].
        mach : float
            Mach number [-].
        motor_on : bool
            Selects CA motor-on (eq. 77) or motor-off (eq. 78).

        Returns
        -------
        tuple of 6 float
        """
        return self._coefficients(alpha_rad, beta_rad, mach, motor_on)

    def derivatives(self, alpha_rad: float, beta_rad: float, mach: float, motor_on: bool) -> np.ndarray:
        """d(CA, CY, CN, Cl, Cm, Cn) / d(alpha [rad], beta [rad], mach), shape (6, 3)."""
        return np.array(self._derivatives(alpha_rad, beta_rad, mach, motor_on), dtype=float)

    def lift_slope_and_margin(self, mach: float) -> tuple[float, float]:
        """(CN_alpha [1/rad], SM = -Cm_alpha / CN_alpha [calibres]) at alpha = beta = 0.

        Scalar fast path, called once per right-hand side (SPEC sections 2 and 6).
        """
        return self._lift_slope_and_margin(mach)

    def predict(self, alpha_rad, beta_rad, mach, motor_on: bool) -> np.ndarray:
        """Vectorized (CA, CY, CN, Cl, Cm, Cn): array of shape ``broadcast + (6,)``."""
        data = {"alpha": alpha_rad, "beta": beta_rad, "mach": mach}
        keys = ("CA_motor_on" if motor_on else "CA_motor_off", "CY", "CN", "Cl", "Cm", "Cn")
        return np.stack([np.asarray(self.models[key].predict(data), dtype=float) for key in keys], axis=-1)

    def validity_ranges(self) -> dict[str, tuple[float, float]]:
        """The intersection of the models' data ranges per input (alpha, beta [rad], mach)."""
        ranges: dict[str, tuple[float, float]] = {}
        for model in self.models.values():
            for name, (low, high) in model.ranges.items():
                if name in ranges:
                    ranges[name] = (max(ranges[name][0], low), min(ranges[name][1], high))
                else:
                    ranges[name] = (low, high)
        return ranges


@functools.lru_cache(maxsize=1)
def vehicle_a_model() -> AeroModel:
    """Vehicle A's aerodynamic model set: the paper's eqs. (77)-(83) (cached; do not modify).

    CA motor-on (77), CA motor-off (78), CY (79), CN = the paper's C_Z (80), Cl (81), Cm (82),
    Cn (83), alpha and beta in radians, with the paper's Tables 1-7 as fit statistics.
    """
    return AeroModel.from_dict(json.loads(_DATA_TEXT), where=str(_DATA_FILE))


def vehicle_a_model_path() -> Path:
    """Path of the shipped model-set file of vehicle A."""
    return _DATA_FILE
