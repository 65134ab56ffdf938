"""Aerodynamic symmetry: which polynomial terms each coefficient of a symmetric vehicle may have.

A vehicle that is its own mirror image in a plane through its axis has coefficients that are
even or odd functions of the flow angles and rates. For the body planes (SPEC section 2: x
forward, y right, z down):

===========================  ===========================  ===========================
reflection                   variables that change sign   coefficients that change sign
===========================  ===========================  ===========================
x-z plane (y -> -y)          beta, p, r, fin_yaw,         CY, Cl, Cn
                             fin_roll (rudder, aileron)
x-y plane (z -> -z)          alpha, p, q, fin_pitch,      CN, Cl, Cm
                             fin_roll (elevator, aileron)
===========================  ===========================  ===========================

(forces are vectors; moments and rates are pseudo-vectors, so a reflection in the x-z plane
maps (L, M, N) to (-L, M, -N) and (p, q, r) to (-p, q, -r).) Mach number and the axial force
CA change under neither. A monomial prod x_i^e_i changes sign under a reflection when the
exponents of its sign-changing variables add up to an odd number; the coefficient may have the
term only if the term changes sign exactly when the coefficient does.

Declared symmetries (:data:`SYMMETRIES`)
----------------------------------------
``"none"``
    No restriction.
``"cruciform"``
    Symmetric about both body planes, x-z and x-y. In alpha, beta and Mach:

    - CN, Cm: odd in alpha, even in beta (alpha, alpha*mach, alpha^3, alpha*beta^2, ...);
    - CY, Cn: odd in beta, even in alpha;
    - CA: even in both (1, mach, alpha^2, beta^2, ...);
    - Cl: odd in alpha *and* odd in beta (alpha*beta, alpha*beta*mach, alpha^3*beta, ...),
      since both reflections reverse a rolling moment.

Cl and the roll angle. A cruciform with four identical fins has, beyond the two mirror planes,
the 90 deg roll symmetry. With the total incidence sigma and the aerodynamic roll angle phi
(alpha = sigma cos phi, beta = sigma sin phi) a rolling moment must then repeat every 90 deg and
reverse at every mirror plane: Cl ~ sigma^4 sin(4 phi) ~ alpha^3 beta - alpha beta^3 (the induced
roll of cruciform missiles), so the alpha*beta term (~ sin 2 phi) is excluded as well. That is a
relation between two coefficients, not a restriction to terms; the declaration keeps
``alpha*beta`` (it belongs to a vehicle with two different planes of symmetry) and the check
reports what no vehicle with the two mirror planes can have. The same roll symmetry relates the
two planes (CN(alpha, beta) = -CY(beta, alpha), Cn(alpha, beta) = -Cm(beta, alpha):
:meth:`flexvehicle.ganam.GanamModel.mirror`), another relation, not a term rule.

Vehicle A's printed models (the paper's eqs. 77-83) break the body-plane symmetry in exactly
the cross terms: CY ~ alpha, CN ~ beta, Cm ~ beta, Cn ~ alpha, and Cl = 5.6289 (alpha^2 -
beta^2), which is even in both angles. They are exactly symmetric about the two *diagonal*
planes instead (alpha <-> beta with the paper's mirror operation, and (alpha, beta) ->
(-beta, -alpha)): in axes rolled by 45 deg the set is that of a vehicle with two mirror planes
whose stiffnesses differ (k + c and k - c in pitch-yaw, the cross-derivative c = 13.29), and Cl
becomes 11.26 alpha' beta', the term such a vehicle may have. A cruciform with identical fin
pairs has the same stiffness in every plane, so it cannot have c != 0 in any roll orientation.
:func:`symmetric_variant` removes the breaking terms; vehicle A's symmetric variant ships as
``data/aero_vehicle_a_symmetric.json`` (:func:`vehicle_a_symmetric_model_path`).

Fitting: :func:`symmetric_fit` (``flexvehicle fit --symmetry cruciform``) is
:func:`flexvehicle.ganam.fit` on the candidates :func:`symmetric_candidates` keeps.

Command line: ``python -m flexvehicle.symmetry AERO.json [--symmetry cruciform] [--json]``
lists the terms of a model set (or of one GANAM model file) that break the symmetry; exit 1 if
there are any, 2 on bad input.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from .ganam.candidates import parse_term, term_name
from .ganam.errors import GanamInputError

SYMMETRIES = ("none", "cruciform")
#: The reflections of the "cruciform" declaration, in the order of the parity pairs below.
PLANES = ("x-z plane", "x-y plane")
#: Sign of each known variable under the reflections of :data:`PLANES`.
VARIABLE_PARITY = {
    "alpha": (1, -1), "beta": (-1, 1), "mach": (1, 1),
    "p": (-1, -1), "q": (1, -1), "r": (-1, 1),
    "fin_pitch": (1, -1), "fin_yaw": (-1, 1), "fin_roll": (-1, -1),
    "elevator": (1, -1), "rudder": (-1, 1), "aileron": (-1, -1),
}
#: Sign of each known coefficient under the reflections of :data:`PLANES` (the paper's C_X and
#: C_Z are our CA and CN).
COEFFICIENT_PARITY = {
    "CA": (1, 1), "CA_motor_on": (1, 1), "CA_motor_off": (1, 1), "CX": (1, 1),
    "CY": (-1, 1), "CN": (1, -1), "CZ": (1, -1),
    "Cl": (-1, -1), "Cm": (1, -1), "Cn": (-1, 1),
}
_SYMMETRIC_DATA_FILE = Path(__file__).resolve().parent / "data" / "aero_vehicle_a_symmetric.json"


@dataclass(frozen=True)
class SymmetryViolation:
    """A term of a model that the declared symmetry forbids.

    Attributes
    ----------
    response, term : str
        The coefficient and the term (e.g. ``Cm``, ``beta``).
    coefficient : float
        Its coefficient in the model.
    planes : tuple of str
        The reflections it breaks (:data:`PLANES`).
    max_contribution : float or None
        Largest |coefficient * term| over the model's data ranges (None without ranges).
    """

    response: str
    term: str
    coefficient: float
    planes: tuple[str, ...]
    max_contribution: float | None = None

    def __str__(self) -> str:
        size = f", up to {self.max_contribution:.4g} over the data range" if self.max_contribution is not None else ""
        return (f"{self.response}: {self.coefficient:+.6g} {self.term} breaks the symmetry about the "
                f"{' and the '.join(self.planes)}{size}")


def _check_symmetry(symmetry: str) -> str:
    if symmetry not in SYMMETRIES:
        raise GanamInputError(f"symmetry {symmetry!r} must be one of {', '.join(SYMMETRIES)}")
    return symmetry


def coefficient_parity(response: str) -> tuple[int, int]:
    """Signs of a coefficient under the reflections of :data:`PLANES`; ``GanamInputError`` if unknown."""
    try:
        return COEFFICIENT_PARITY[response]
    except KeyError:
        raise GanamInputError(f"symmetry: no known parity for the coefficient {response!r} "
                              f"(known: {', '.join(COEFFICIENT_PARITY)})") from None


def variable_parity(name: str) -> tuple[int, int]:
    """Signs of a variable under the reflections of :data:`PLANES`; ``GanamInputError`` if unknown."""
    try:
        return VARIABLE_PARITY[name]
    except KeyError:
        raise GanamInputError(f"symmetry: no known parity for the variable {name!r} "
                              f"(known: {', '.join(VARIABLE_PARITY)})") from None


def broken_planes(response: str, exponents: Sequence[int], inputs: Sequence[str],
                  symmetry: str = "cruciform") -> tuple[str, ...]:
    """The reflections of ``symmetry`` that forbid the term ``exponents`` in ``response``.

    Returns an empty tuple when the term is allowed (always for ``"none"``).
    """
    if _check_symmetry(symmetry) == "none":
        return ()
    wanted = coefficient_parity(response)
    signs = [1, 1]
    for name, power in zip(inputs, exponents):
        if power:
            parity = variable_parity(name)
            for k in range(2):
                if parity[k] < 0 and power % 2:
                    signs[k] = -signs[k]
    return tuple(plane for plane, sign, want in zip(PLANES, signs, wanted) if sign != want)


def symmetric_candidates(response: str, inputs: Sequence[str], candidates: Iterable[Sequence[int]],
                         symmetry: str = "cruciform", include: Iterable[str] = ()) -> list[tuple[int, ...]]:
    """The candidates ``response`` may have under ``symmetry``, in their order.

    Parameters
    ----------
    response : str
        The coefficient (a key of :data:`COEFFICIENT_PARITY`).
    inputs : sequence of str
        Explanatory variables (keys of :data:`VARIABLE_PARITY`).
    candidates : iterable of exponent tuples
        The candidate set (:func:`flexvehicle.ganam.candidate_exponents`).
    include : iterable of str
        Terms the user asked for explicitly: one that breaks the symmetry is an error.

    Raises
    ------
    GanamInputError
        An unknown coefficient or variable, an included term that breaks the symmetry, or no
        candidate left.
    """
    candidates = [tuple(e) for e in candidates]
    if _check_symmetry(symmetry) == "none":
        return candidates
    for text in include:
        planes = broken_planes(response, parse_term(text, inputs), inputs, symmetry)
        if planes:
            raise GanamInputError(f"include: term {text!r} breaks the {symmetry} symmetry of {response} "
                                  f"(about the {' and the '.join(planes)})")
    kept = [e for e in candidates if not broken_planes(response, e, inputs, symmetry)]
    if not kept:
        raise GanamInputError(f"no candidate term of {response} conforms to the {symmetry} symmetry "
                              "(raise max_order)")
    return kept


def symmetric_options(response: str, inputs: Sequence[str], symmetry: str = "cruciform", **options) -> dict:
    """Fit ``options`` whose ``exclude`` also drops every candidate that ``symmetry`` forbids.

    The candidate set that :func:`flexvehicle.ganam.fit` would make from ``max_order``,
    ``max_degree``, ``include`` and ``exclude`` is restricted with :func:`symmetric_candidates`
    (an included term that breaks the symmetry is an error).
    """
    from .ganam.candidates import candidate_exponents

    if _check_symmetry(symmetry) == "none":
        return dict(options)
    include, exclude = list(options.get("include") or ()), list(options.get("exclude") or ())
    candidates = candidate_exponents(list(inputs), options.get("max_order", 3), options.get("max_degree"), include,
                                     exclude)
    kept = set(symmetric_candidates(response, inputs, candidates, symmetry, include))
    removed = [term_name(e, inputs) for e in candidates if e not in kept]
    return {**options, "exclude": exclude + removed}


def with_symmetry(function, symmetry: str = "cruciform"):
    """``function(data, response, inputs, *args, **fit_options)`` on the conforming candidates only.

    For functions that take :func:`flexvehicle.ganam.fit`'s options, such as
    :func:`flexvehicle.ganam.holdout_report`.
    """
    def restricted(data, response, inputs, *args, **options):
        if isinstance(inputs, str):
            inputs = [name.strip() for name in inputs.split(",")]
        inputs = [str(name) for name in inputs]
        return function(data, response, inputs, *args, **symmetric_options(response, inputs, symmetry, **options))

    return restricted


def symmetric_fit(data, response: str, inputs: Sequence[str], symmetry: str = "cruciform", **options):
    """:func:`flexvehicle.ganam.fit` with the candidates restricted to what ``symmetry`` allows.

    The candidates that break the symmetry are excluded (:func:`symmetric_options`), then
    ``fit`` runs with its other ``options`` unchanged. The model's settings record
    ``symmetry`` and the terms it removed (``symmetry_excluded``); ``n_candidates`` is the
    restricted count.

    Parameters
    ----------
    data, response, inputs, **options
        As for :func:`flexvehicle.ganam.fit`.
    symmetry : {"none", "cruciform"}
    """
    from .ganam import fit

    if isinstance(inputs, str):
        inputs = [name.strip() for name in inputs.split(",")]
    inputs = [str(name) for name in inputs]
    if _check_symmetry(symmetry) == "none":
        return fit(data, response, inputs, **options)
    exclude = list(options.get("exclude") or ())
    restricted = symmetric_options(response, inputs, symmetry, **options)
    model = fit(data, response, inputs, **restricted)
    model.settings.update(exclude=exclude, symmetry=symmetry, symmetry_excluded=restricted["exclude"][len(exclude):])
    return model


def check_model(model, symmetry: str = "cruciform", response: str | None = None) -> list[SymmetryViolation]:
    """The terms of one :class:`~flexvehicle.ganam.GanamModel` that ``symmetry`` forbids.

    ``response`` names the coefficient when the model's own response name is not a known one
    (e.g. a model-set key).
    """
    name = response or model.response
    violations = []
    for exponents, coefficient in zip(model.exponents, model.coefficients):
        planes = broken_planes(name, exponents, model.inputs, symmetry)
        if planes:
            size = None
            if all(variable in model.ranges for variable, power in zip(model.inputs, exponents) if power):
                size = abs(float(coefficient)) * math.prod(
                    max(abs(model.ranges[variable][0]), abs(model.ranges[variable][1])) ** power
                    for variable, power in zip(model.inputs, exponents) if power)
            violations.append(SymmetryViolation(name, term_name(exponents, model.inputs), float(coefficient),
                                                planes, size))
    return violations


def _model_set(source):
    """An AeroModel, or {name: GanamModel} for a single model file, from a path, dict or object."""
    from .aero import AERO_FORMAT, AeroModel
    from .ganam.model import GanamModel, read_json

    if isinstance(source, AeroModel):
        return source.models
    if isinstance(source, GanamModel):
        return {source.response: source}
    where = "aero model"
    if not isinstance(source, Mapping):
        where = str(source)
        source = read_json(source)
    if isinstance(source, Mapping) and source.get("format") == AERO_FORMAT:
        return AeroModel.from_dict(source, where=where).models
    model = GanamModel.from_dict(source, where=where)
    return {model.response: model}


def check_model_set(source, symmetry: str = "cruciform") -> dict[str, list[SymmetryViolation]]:
    """The terms of every model of a set that ``symmetry`` forbids, by coefficient.

    Parameters
    ----------
    source : AeroModel, GanamModel, dict or path
        A model set (``flexvehicle.aero-model-set``) or one GANAM model, as an object, its
        JSON content or a file.
    """
    return {key: check_model(model, symmetry, response=key) for key, model in _model_set(source).items()}


def symmetric_variant(model_set, symmetry: str = "cruciform", description: str | None = None):
    """The model set with every term that ``symmetry`` forbids removed (not refitted).

    Parameters
    ----------
    model_set : AeroModel or path
    symmetry : str
    description : str, optional
        Of the new set (default: says what was removed).

    Returns
    -------
    AeroModel
    """
    from .aero import AeroModel
    from .ganam.model import GanamModel

    if not isinstance(model_set, AeroModel):
        model_set = AeroModel.from_json(model_set)
    models, removed = {}, []
    for key, model in model_set.models.items():
        keep = [i for i, e in enumerate(model.exponents) if not broken_planes(key, e, model.inputs, symmetry)]
        dropped = [model.terms[i] for i in range(len(model.exponents)) if i not in keep]
        removed += [f"{key}: {term}" for term in dropped]
        models[key] = GanamModel(
            response=model.response, inputs=model.inputs, exponents=[model.exponents[i] for i in keep],
            coefficients=[model.coefficients[i] for i in keep], units=model.units, ranges=model.ranges,
            n_selected=len(keep), settings=dict(model.settings, symmetry=symmetry),
            source=(f"{model.source}; terms breaking the {symmetry} symmetry removed ({', '.join(dropped)}), "
                    "the others unchanged (not refitted)" if dropped else model.source),
        )
    text = description or (f"{model_set.description} -- {symmetry} variant: removed "
                           f"{', '.join(removed) if removed else 'nothing'}")
    return AeroModel(models, vehicle=model_set.vehicle, description=text)


def vehicle_a_symmetric_model_path() -> Path:
    """The shipped symmetric variant of vehicle A's model set (usable as ``aero_model_file``)."""
    return _SYMMETRIC_DATA_FILE


def vehicle_a_symmetric_model():
    """Vehicle A's model set without the terms that break the cruciform symmetry."""
    from .aero import AeroModel

    return AeroModel.from_json(_SYMMETRIC_DATA_FILE)


def format_violations(violations: Mapping[str, Sequence[SymmetryViolation]], symmetry: str) -> list[str]:
    """Readable lines: one per breaking term, or one saying that every term conforms."""
    lines = [str(v) for items in violations.values() for v in items]
    if not lines:
        return [f"every term conforms to the {symmetry} symmetry"]
    return lines


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m flexvehicle.symmetry``: the terms of a model file that break a symmetry."""
    import argparse
    import json
    import sys

    from .errors import InputError

    parser = argparse.ArgumentParser(prog="python -m flexvehicle.symmetry",
                                     description="list the terms of an aero model set (or GANAM model) JSON "
                                                 "that break a declared symmetry; exit 1 if there are any")
    parser.add_argument("model", metavar="MODEL.json")
    parser.add_argument("--symmetry", choices=SYMMETRIES[1:], default="cruciform")
    parser.add_argument("--json", action="store_true", help="print the violations as JSON")
    args = parser.parse_args(argv)
    try:
        violations = check_model_set(args.model, args.symmetry)
    except (InputError, OSError, ValueError) as error:
        print(f"{parser.prog}: error: {error}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps({key: [dict(term=v.term, coefficient=v.coefficient, planes=list(v.planes),
                                     max_contribution=v.max_contribution) for v in items]
                          for key, items in violations.items()}, indent=2))
    else:
        print("\n".join(format_violations(violations, args.symmetry)))
    return 1 if any(violations.values()) else 0


if __name__ == "__main__":
    raise SystemExit(main())
