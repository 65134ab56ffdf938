"""A fitted GANAM polynomial: evaluation, gradient, equation, JSON file, mirror.

The model is y = sum_j c_j prod_i x_i^(e_ij) in the original variables (angles in radians),
the form of the paper's eqs. (77)-(83).

Model file (JSON), ``format`` ``"flexvehicle.ganam-model"``, ``version`` 1::

    {"format": "flexvehicle.ganam-model", "version": 1, "response": "CY",
     "inputs": [{"name": "alpha", "unit": "rad", "min": -0.1047, "max": 0.1047}, ...],
     "response_unit": "",
     "terms": [[0, 1, 0], [1, 0, 0], [0, 1, 1]],        # exponent tuples, order of "inputs"
     "term_names": ["beta", "alpha", "beta*mach"],       # informative; "terms" rule
     "coefficients": [-17.3014, 1.1288, 1.198],
     "n_selected": 3, "settings": {...}, "statistics": {...},
     "table": [{"n": 1, "term": "beta", "mse": ..., "ofp": ..., "pse": ..., "j_hat": ..., "err": ...}],
     "dependent": [], "source": "..."}
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence

import numpy as np

from .. import files
from ..errors import InputError
from ..limits import shown, shown_name
from .candidates import evaluate_monomials, parse_term, term_name
from .errors import GanamInputError

MODEL_FORMAT = "flexvehicle.ganam-model"
MODEL_VERSION = 1
TABLE_KEYS = ("n", "term", "mse", "ofp", "pse", "j_hat", "err")


class GanamModel:
    """A polynomial response model y(x_1..x_l) with the statistics of its fit.

    Parameters
    ----------
    response : str
        Name of the modelled coefficient.
    inputs : sequence of str
        Explanatory variables, in the order of the exponent tuples.
    exponents : sequence of tuple of int
        One exponent tuple per term.
    coefficients : sequence of float
        One coefficient per term.
    units : mapping, optional
        Unit of each input and of the response ('' where unknown).
    ranges : mapping, optional
        (min, max) of each input in the fitted data: the domain of validity.
    n_selected : int, optional
        Number of orthogonal functions chosen by the fit (defaults to the number of terms).
    table : sequence of dict, optional
        One row per ranked term with keys ``n, term, mse, ofp, pse, j_hat, err``.
    dependent : sequence of str, optional
        Candidates found dependent (skipped) in the fit.
    settings, statistics : mapping, optional
        Fit options and fit statistics.
    source : str, optional
        Where the model comes from (e.g. the paper's equation number).
    """

    def __init__(
        self,
        response: str,
        inputs: Sequence[str],
        exponents: Sequence[Sequence[int]],
        coefficients: Sequence[float],
        units: Mapping[str, str] | None = None,
        ranges: Mapping[str, Sequence[float]] | None = None,
        n_selected: int | None = None,
        table: Sequence[Mapping] = (),
        dependent: Sequence[str] = (),
        settings: Mapping | None = None,
        statistics: Mapping | None = None,
        source: str = "",
    ):
        self.response = str(response)
        self.inputs = [str(name) for name in inputs]
        if len(set(self.inputs)) != len(self.inputs):  # a second alpha would be read as the first
            twice = sorted({name for name in self.inputs if self.inputs.count(name) > 1})
            raise GanamInputError(f"inputs {', '.join(twice)} given twice")
        self.exponents = [tuple(int(p) for p in e) for e in exponents]
        self.coefficients = np.asarray(coefficients, dtype=float).copy()
        if len(self.exponents) != self.coefficients.size:
            raise GanamInputError(f"{len(self.exponents)} terms but {self.coefficients.size} coefficients")
        for e in self.exponents:
            if len(e) != len(self.inputs) or min(e, default=0) < 0:
                raise GanamInputError(f"term exponents {list(e)} do not fit inputs {', '.join(self.inputs)}")
        if len(set(self.exponents)) != len(self.exponents):
            raise GanamInputError("duplicate terms")
        self.units = {name: "" for name in self.inputs + [self.response]}
        self.units.update({str(key): str(value) for key, value in dict(units or {}).items()})
        self.ranges = {str(key): (float(value[0]), float(value[1])) for key, value in dict(ranges or {}).items()}
        self.n_selected = int(n_selected) if n_selected is not None else len(self.exponents)
        self.table = [dict(row) for row in table]
        self.dependent = [str(term) for term in dependent]
        self.settings = dict(settings or {})
        self.statistics = dict(statistics or {})
        self.source = str(source)

    @classmethod
    def _from_fit(cls, response, inputs, exponents, coefficients, units, ranges, n_selected, table, dependent,
                  settings, statistics, source: str = "") -> "GanamModel":
        """Assemble a model from the fitter's own, already checked results (no re-validation).

        The fitter builds every field in the checked form (exponent tuples of ints, one per
        input, unique; a float array of coefficients; str units; float ranges); models from
        users and files go through ``__init__``.
        """
        model = cls.__new__(cls)
        model.response, model.inputs, model.exponents = response, inputs, exponents
        model.coefficients, model.units, model.ranges = coefficients, units, ranges
        model.n_selected, model.table, model.dependent = n_selected, table, dependent
        model.settings, model.statistics, model.source = settings, statistics, source
        return model

    # ------------------------------------------------------------------ description
    @property
    def terms(self) -> list[str]:
        """Term names, e.g. ``["1", "mach", "mach^3", "mach^2"]``."""
        return [term_name(e, self.inputs) for e in self.exponents]

    def __repr__(self) -> str:
        return f"GanamModel({self.equation()!r})"

    def equation(self, digits: int = 4) -> str:
        """The model as an equation, e.g. ``CX = 0.2650 + 0.0402 mach - 0.0285 mach^2``."""
        parts = []
        for value, name in zip(self.coefficients, self.terms):
            magnitude = abs(float(value))
            fixed = magnitude == 0 or magnitude >= 10.0**-digits
            number = f"{magnitude:.{digits}f}" if fixed else f"{magnitude:.{digits}e}"
            body = number if name == "1" else f"{number} {name}"
            sign = "-" if value < 0 else "+"
            parts.append((sign, body))
        if not parts:
            return f"{self.response} = 0"
        first_sign, first = parts[0]
        text = ("-" if first_sign == "-" else "") + first
        for sign, body in parts[1:]:
            text += f" {sign} {body}"
        return f"{self.response} = {text}"

    # ------------------------------------------------------------------ evaluation
    def _columns(self, data) -> list[np.ndarray]:
        if isinstance(data, Mapping) or hasattr(data, "columns"):
            columns = []
            for name in self.inputs:
                try:
                    columns.append(np.asarray(data[name], dtype=float))
                except KeyError:
                    raise GanamInputError(f"model {self.response}: input {name!r} missing from the data") from None
            return columns
        array = np.asarray(data, dtype=float)
        if array.shape[-1:] != (len(self.inputs),):
            raise GanamInputError(
                f"model {self.response}: expected an array with last axis of {len(self.inputs)} inputs, "
                f"got shape {array.shape}"
            )
        return [array[..., i] for i in range(len(self.inputs))]

    def predict(self, data):
        """Evaluate the model (vectorized).

        Parameters
        ----------
        data : mapping, DataFrame or array
            Input name -> value(s) (broadcastable arrays or scalars), or an array whose last
            axis holds the inputs in order.

        Returns
        -------
        float or numpy.ndarray
            A float for scalar inputs, else an array of the broadcast shape.
        """
        columns = self._columns(data)
        values = evaluate_monomials(columns, self.exponents) @ self.coefficients
        return float(values) if np.ndim(values) == 0 else values

    def gradient(self, data) -> np.ndarray:
        """Partial derivatives dy/dx_i at the given points.

        Returns
        -------
        numpy.ndarray
            Shape ``shape + (l,)``: the last axis follows ``inputs`` (e.g. d/dalpha [1/rad]).
        """
        columns = self._columns(data)
        shape = np.broadcast_shapes(*[np.shape(c) for c in columns])
        result = np.zeros(shape + (len(self.inputs),))
        for i in range(len(self.inputs)):
            lowered, factors = [], []
            for e, value in zip(self.exponents, self.coefficients):
                if e[i] > 0:
                    lowered.append(e[:i] + (e[i] - 1,) + e[i + 1 :])
                    factors.append(value * e[i])
            if lowered:
                result[..., i] = evaluate_monomials(columns, lowered) @ np.asarray(factors)
        return result

    def coefficient_of(self, term: str) -> float:
        """The coefficient of a term by name (0.0 when the model does not hold it)."""
        exponents = parse_term(term, self.inputs)
        return float(self.coefficients[self.exponents.index(exponents)]) if exponents in self.exponents else 0.0

    # ------------------------------------------------------------------ symmetry
    def mirror(
        self, swap: Sequence[str] = ("alpha", "beta"), sign: float = -1.0, response: str | None = None
    ) -> "GanamModel":
        """The model of the mirrored coefficient of a cruciform vehicle (paper eqs. 80, 83).

        Swaps the exponents (and data ranges) of the two variables and multiplies every
        coefficient by ``sign``: CN(alpha, beta) = -CY(beta, alpha) and
        Cn(alpha, beta) = -Cm(beta, alpha). The fit statistics stay (they do not change
        under a sign change); the table's term names are swapped too.

        Parameters
        ----------
        swap : pair of str
            The two inputs to exchange.
        sign : float
            Factor of every coefficient (-1 for the paper's symmetry).
        response : str, optional
            Name of the new model (default ``mirror(<response>)``).
        """
        first, second = swap
        for name in (first, second):
            if name not in self.inputs:
                raise GanamInputError(f"mirror: {name!r} is not an input of {self.response} ({', '.join(self.inputs)})")
        i, j = self.inputs.index(first), self.inputs.index(second)

        def swapped(e):
            e = list(e)
            e[i], e[j] = e[j], e[i]
            return tuple(e)

        def swapped_name(text):
            return term_name(swapped(parse_term(text, self.inputs)), self.inputs)

        ranges = dict(self.ranges)
        if first in self.ranges or second in self.ranges:
            ranges[first], ranges[second] = self.ranges.get(second), self.ranges.get(first)
            ranges = {key: value for key, value in ranges.items() if value is not None}
        name = response or f"mirror({self.response})"
        units = dict(self.units)
        units[name] = units.pop(self.response, "")
        table = [dict(row, term=swapped_name(row["term"])) for row in self.table]
        return GanamModel(
            response=name,
            inputs=self.inputs,
            exponents=[swapped(e) for e in self.exponents],
            coefficients=float(sign) * self.coefficients,
            units=units,
            ranges=ranges,
            n_selected=self.n_selected,
            table=table,
            dependent=[swapped_name(t) for t in self.dependent],
            settings=self.settings,
            statistics=self.statistics,
            source=f"mirror of {self.response}: {first} <-> {second}, sign {float(sign):+g}"
            + (f" ({self.source})" if self.source else ""),
        )

    # ------------------------------------------------------------------ files
    def to_dict(self) -> dict:
        """The model as a JSON-ready dict (the model file's content)."""
        return {
            "format": MODEL_FORMAT,
            "version": MODEL_VERSION,
            "response": self.response,
            "response_unit": self.units.get(self.response, ""),
            "inputs": [
                {
                    "name": name,
                    "unit": self.units.get(name, ""),
                    **({"min": self.ranges[name][0], "max": self.ranges[name][1]} if name in self.ranges else {}),
                }
                for name in self.inputs
            ],
            "terms": [list(e) for e in self.exponents],
            "term_names": self.terms,
            "coefficients": [float(c) for c in self.coefficients],
            "n_selected": self.n_selected,
            "settings": _jsonable(self.settings),
            "statistics": _jsonable(self.statistics),
            "table": _jsonable(self.table),
            "dependent": list(self.dependent),
            "source": self.source,
        }

    @classmethod
    def from_dict(cls, content: Mapping, where: str = "model") -> "GanamModel":
        """Build a model from :meth:`to_dict` output; ``where`` prefixes error messages."""
        if not isinstance(content, Mapping):
            raise GanamInputError(f"{where}: expected a JSON object, got {type(content).__name__}")
        if content.get("format", MODEL_FORMAT) != MODEL_FORMAT:
            raise GanamInputError(f"{where}: format ({shown(content.get('format'))}) is not {MODEL_FORMAT!r}")
        version = content.get("version", MODEL_VERSION)
        if version != MODEL_VERSION:
            raise GanamInputError(f"{where}: unsupported version {shown(version)} (this code reads {MODEL_VERSION})")
        for key in ("response", "inputs", "terms", "coefficients"):
            if key not in content:
                raise GanamInputError(f"{where}: missing key {key!r}")
        inputs_field = content["inputs"]
        if not isinstance(inputs_field, list) or not inputs_field:
            raise GanamInputError(f"{where}: 'inputs' must be a non-empty list")
        inputs, units, ranges = [], {}, {}
        for index, item in enumerate(inputs_field):
            if isinstance(item, str):
                item = {"name": item}
            if not isinstance(item, Mapping) or not isinstance(item.get("name"), str):
                raise GanamInputError(f"{where}: inputs[{index}] needs a 'name'")
            name = item["name"]
            if name in units:  # a second column of the same name would be read as the first's
                raise GanamInputError(f"{where}: inputs[{index}]: {shown_name(name)} is given twice")
            inputs.append(name)
            units[name] = str(item.get("unit", ""))
            if "min" in item or "max" in item:
                try:
                    low, high = float(item["min"]), float(item["max"])
                except (KeyError, TypeError, ValueError):
                    raise GanamInputError(
                        f"{where}: inputs[{index}] ({name}): 'min' and 'max' must both be numbers"
                    ) from None
                ranges[name] = (low, high)
        terms, coefficients = content["terms"], content["coefficients"]
        if not isinstance(terms, list) or not isinstance(coefficients, list):
            raise GanamInputError(f"{where}: 'terms' and 'coefficients' must be lists")
        if len(terms) != len(coefficients):
            raise GanamInputError(f"{where}: {len(terms)} terms but {len(coefficients)} coefficients")
        exponents = []
        for index, term in enumerate(terms):
            if (
                not isinstance(term, list)
                or len(term) != len(inputs)
                or not all(isinstance(p, int) and not isinstance(p, bool) and p >= 0 for p in term)
            ):
                raise GanamInputError(
                    f"{where}: terms[{index}] = {shown(term, True)} must be {len(inputs)} non-negative integers (one per input)"
                )
            exponents.append(tuple(term))
        values = []
        for index, value in enumerate(coefficients):
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise GanamInputError(f"{where}: coefficients[{index}] = {value!r} is not a finite number")
            values.append(float(value))
        response = content["response"]
        if not isinstance(response, str) or not response:
            raise GanamInputError(f"{where}: 'response' must be a non-empty string")
        units[response] = str(content.get("response_unit", ""))
        table = content.get("table", [])
        if not isinstance(table, list) or not all(isinstance(row, Mapping) for row in table):
            raise GanamInputError(f"{where}: 'table' must be a list of objects")
        for index, row in enumerate(table):
            missing = [key for key in TABLE_KEYS if key not in row]
            if missing:
                raise GanamInputError(f"{where}: table[{index}] lacks {', '.join(missing)}")
        try:
            return cls(
                response=response,
                inputs=inputs,
                exponents=exponents,
                coefficients=values,
                units=units,
                ranges=ranges,
                n_selected=content.get("n_selected"),
                table=table,
                dependent=content.get("dependent", []),
                settings=content.get("settings", {}),
                statistics=content.get("statistics", {}),
                source=content.get("source", ""),
            )
        except (TypeError, ValueError) as error:
            raise GanamInputError(f"{where}: {error}") from None

    def to_json(self, path: str | os.PathLike) -> None:
        """Write the model file (see the module docstring for its format)."""
        write_json(self.to_dict(), path)

    @classmethod
    def from_json(cls, path: str | os.PathLike) -> "GanamModel":
        """Read a model file; a malformed file raises :class:`GanamInputError` naming it."""
        return cls.from_dict(read_json(path), where=str(path))


def json_text(content, indent: int = 2, width: int = 150) -> str:
    """Indented JSON; flat lists and objects (and lists of flat lists) that fit in ``width`` stay on one line."""
    content = _jsonable(content)

    def render(value, level: int) -> str:
        if isinstance(value, (dict, list)) and value:
            items = value.items() if isinstance(value, dict) else [(None, item) for item in value]
            nested = [item for _, item in items if isinstance(item, (dict, list)) and item]
            flat = not nested or (
                isinstance(value, list)
                and all(isinstance(item, list) and not any(isinstance(x, (dict, list)) for x in item)
                        for item in nested)
            )
            if flat:
                inline = json.dumps(value, allow_nan=False, separators=(", ", ": "))
                if len(inline) + indent * level <= width:
                    return inline
            pad = " " * (indent * (level + 1))
            parts = [
                pad + (json.dumps(key) + ": " if key is not None else "") + render(item, level + 1)
                for key, item in items
            ]
            opening, closing = ("{", "}") if isinstance(value, dict) else ("[", "]")
            return opening + "\n" + ",\n".join(parts) + "\n" + " " * (indent * level) + closing
        return json.dumps(value, allow_nan=False)

    return render(content, 0)


def write_json(content, path: str | os.PathLike) -> None:
    """Write :func:`json_text` of ``content`` to ``path``."""
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(json_text(content) + "\n")


def read_json(path: str | os.PathLike):
    """Parse a JSON file; a missing or malformed file raises a one-line GanamInputError."""
    try:
        return files.parse_json(files.read_text(path, str(path), files.MAX_JSON_BYTES, missing=": no such file"), str(path))
    except json.JSONDecodeError as error:
        raise GanamInputError(
            f"{path}: not valid JSON (line {error.lineno}, column {error.colno}: {error.msg})"
        ) from None
    except InputError as error:
        raise GanamInputError(str(error)) from None


def _jsonable(value):
    if isinstance(value, Mapping):
        return {str(key): _jsonable(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(item) for item in value]
    if isinstance(value, np.ndarray):
        return [_jsonable(item) for item in value.tolist()]
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.floating,)):
        return float(value)
    return value
