"""Candidate modeling functions of GANAM: multivariate monomials and their names (paper eq. 56).

A term is an exponent tuple ``(e_1, ..., e_l)``, one exponent per explanatory variable, in the
order of ``inputs``. Its name is the string used everywhere in flexvehicle: ``1`` for the
constant, otherwise the factors ``name`` or ``name^e`` joined by ``*`` in the order of the inputs,
e.g. ``alpha^2*mach``.

The default candidate set holds every monomial of total degree <= ``max_order``, ordered by total
degree and then lexicographically with the first input varying slowest (SPEC section 5): for
``(alpha, beta, mach)`` and order 2 that is ``1, alpha, beta, mach, alpha^2, alpha*beta,
alpha*mach, beta^2, beta*mach, mach^2`` (20 candidates for order 3).
"""

from __future__ import annotations

import difflib
import functools
import itertools
import re
from collections.abc import Iterable, Mapping, Sequence
from typing import NamedTuple

import numpy as np

from ..limits import MAX_CANDIDATES, MAX_TERM_EXPONENT, shown_name
from .errors import GanamInputError

Exponents = tuple[int, ...]

_FACTOR = re.compile(r"^\s*(?P<name>[A-Za-z_][A-Za-z0-9_]*)\s*(\^\s*(?P<power>\d+))?\s*$")


def term_name(exponents: Sequence[int], inputs: Sequence[str]) -> str:
    """The name of a monomial, e.g. ``alpha^2*mach`` (``1`` for the constant).

    Parameters
    ----------
    exponents : sequence of int
        One non-negative exponent per input.
    inputs : sequence of str
        Names of the explanatory variables, in the order of ``exponents``.
    """
    factors = []
    for name, power in zip(inputs, exponents):
        if power == 1:
            factors.append(name)
        elif power > 1:
            factors.append(f"{name}^{int(power)}")
    return "*".join(factors) if factors else "1"


def parse_term(text: str, inputs: Sequence[str]) -> Exponents:
    """The exponent tuple of a term name such as ``alpha^2*mach`` (factors in any order).

    Repeated factors multiply (``alpha*alpha`` is ``alpha^2``); ``1`` is the constant.

    Raises
    ------
    GanamInputError
        For an unknown variable or a malformed factor.
    """
    exponents = [0] * len(inputs)
    stripped = str(text).strip()
    if stripped == "1":
        return tuple(exponents)
    if not stripped:
        raise GanamInputError("empty term name")
    for factor in stripped.split("*"):
        match = _FACTOR.match(factor)
        if not match:
            raise GanamInputError(f"term {text!r}: bad factor {factor.strip()!r} (use e.g. alpha^2*mach)")
        name = match.group("name")
        if name not in inputs:
            raise GanamInputError(f"term {text!r}: unknown variable {name!r}{_suggestion(name, inputs)}")
        position = list(inputs).index(name)
        power = match.group("power") or "1"
        if len(power) > 3 or exponents[position] + int(power) > MAX_TERM_EXPONENT:
            raise GanamInputError(f"term {shown_name(text)}: an exponent of {name} above the limit of "
                                  f"{MAX_TERM_EXPONENT}")
        exponents[position] += int(power)
    return tuple(exponents)


def closest_name(name: str, choices: Iterable[str]) -> str | None:
    """The choice that ``name`` most likely misspells (case-insensitive), or None."""
    choices = [str(choice) for choice in choices]
    folded = {choice.lower(): choice for choice in choices}
    if name.lower() in folded:
        return folded[name.lower()]
    close = difflib.get_close_matches(name.lower(), list(folded), n=1, cutoff=0.6)
    if close:
        return folded[close[0]]
    lowered = name.lower()
    prefixed = [
        choice for key, choice in folded.items() if len(key) >= 2 and (lowered.startswith(key) or key.startswith(lowered))
    ]
    return max(prefixed, key=len) if prefixed else None


def _suggestion(name: str, choices: Iterable[str]) -> str:
    choices = list(choices)
    close = closest_name(name, choices)
    return f" (did you mean {close!r}?)" if close else f" (inputs: {', '.join(choices)})"


def graded_exponents(n_inputs: int, max_order: int) -> list[Exponents]:
    """All exponent tuples of total degree <= ``max_order``, by degree, then lexicographically.

    Within one degree the tuples are in descending lexicographic order, so the first input
    varies slowest: ``(2,0,0), (1,1,0), (1,0,1), (0,2,0), (0,1,1), (0,0,2)``.
    """
    result: list[Exponents] = []
    for degree in range(max_order + 1):
        level = [e for e in itertools.product(range(degree, -1, -1), repeat=n_inputs) if sum(e) == degree]
        result.extend(sorted(level, reverse=True))
    return result


class CandidatePlan(NamedTuple):
    """A candidate set with what the fit needs of it, computed once per set of options."""

    candidates: tuple  #: exponent tuples in candidate order
    names: tuple  #: their names (:func:`term_name`)
    down_closed: bool  #: :func:`is_down_closed`


@functools.lru_cache(maxsize=256)
def _cached_plan(inputs, max_order, max_degree, include, exclude) -> CandidatePlan:
    candidates = tuple(_candidate_exponents(inputs, max_order, dict(max_degree), include, exclude))
    return CandidatePlan(candidates, tuple(term_name(e, inputs) for e in candidates), is_down_closed(candidates))


def candidate_plan(
    inputs: Sequence[str],
    max_order: int,
    max_degree: Mapping[str, int] | None = None,
    include: Iterable[str] = (),
    exclude: Iterable[str] = (),
) -> CandidatePlan:
    """:func:`candidate_exponents` with the names and :func:`is_down_closed`, cached per options.

    The same checks run on first use of a set of options (an error is never cached).
    """
    key = (tuple(inputs), max_order, tuple(dict(max_degree or {}).items()), tuple(include), tuple(exclude))
    # Cache only exact ints (True == 1 and 3.0 == 3 would share a key but must fail the checks).
    exact = type(max_order) is int and all(type(v) is int for _, v in key[2])
    try:
        hash(key)
    except TypeError:  # an unhashable option value: the checks report it
        exact = False
    return _cached_plan(*key) if exact else _cached_plan.__wrapped__(*key)


def candidate_exponents(
    inputs: Sequence[str],
    max_order: int,
    max_degree: Mapping[str, int] | None = None,
    include: Iterable[str] = (),
    exclude: Iterable[str] = (),
) -> list[Exponents]:
    """The candidate monomials of a fit (paper eq. 56 generalized to ``l`` variables).

    Parameters
    ----------
    inputs : sequence of str
        Explanatory variables.
    max_order : int
        Maximum total degree (>= 1).
    max_degree : mapping, optional
        Maximum exponent of single variables, e.g. ``{"mach": 2}``.
    include : iterable of str
        Extra candidate terms (e.g. ``alpha^5`` beyond ``max_order``), appended after the
        graded set in the order given; terms already present are ignored.
    exclude : iterable of str
        Terms removed from the candidate set.

    Returns
    -------
    list of tuple
        Exponent tuples in candidate order.
    """
    return list(candidate_plan(inputs, max_order, max_degree, tuple(include), tuple(exclude)).candidates)


def _candidate_exponents(
    inputs: Sequence[str],
    max_order: int,
    max_degree: Mapping[str, int] | None = None,
    include: Iterable[str] = (),
    exclude: Iterable[str] = (),
) -> list[Exponents]:
    """Uncached body of :func:`candidate_exponents` (same parameters): validate, then build the list."""
    if isinstance(max_order, bool) or not isinstance(max_order, (int, np.integer)):
        raise GanamInputError(f"max_order must be an integer >= 1, got {max_order!r}")
    if max_order < 1:
        raise GanamInputError(f"max_order must be >= 1, got {max_order}")
    if max_order > MAX_TERM_EXPONENT:
        raise GanamInputError(f"max_order must be at most {MAX_TERM_EXPONENT} (the largest exponent of "
                              f"an aerodynamic model), got {max_order}")
    limits = [int(max_order)] * len(inputs)
    for name, limit in dict(max_degree or {}).items():
        if name not in inputs:
            raise GanamInputError(f"max_degree: unknown variable {name!r}{_suggestion(name, inputs)}")
        if isinstance(limit, bool) or not isinstance(limit, (int, np.integer)) or limit < 0:
            raise GanamInputError(f"max_degree[{name!r}] must be an integer >= 0, got {limit!r}")
        limits[list(inputs).index(name)] = int(limit)
    # counted before anything is built: max_order 100000 would build 1.7e14 tuples
    if _bounded_count(limits, int(max_order)) > MAX_CANDIDATES:
        raise GanamInputError(f"max_order {max_order} with {len(inputs)} inputs gives more than "
                              f"{MAX_CANDIDATES} candidate terms; lower max_order or max_degree")
    include = tuple(include)
    if len(include) > MAX_CANDIDATES:
        raise GanamInputError(f"include: {len(include)} terms, more than the limit of {MAX_CANDIDATES}")
    candidates = [e for e in graded_exponents(len(inputs), int(max_order)) if all(p <= q for p, q in zip(e, limits))]
    present = set(candidates)
    for text in include:
        exponents = parse_term(text, inputs)
        if exponents not in present:
            candidates.append(exponents)
            present.add(exponents)
    for text in exclude:
        exponents = parse_term(text, inputs)
        if exponents not in present:
            raise GanamInputError(f"exclude: term {text!r} is not a candidate")
        candidates.remove(exponents)
        present.discard(exponents)
    if not candidates:
        raise GanamInputError("no candidate terms left after exclude")
    return candidates


def _bounded_count(limits: Sequence[int], max_order: int) -> int:
    """Number of exponent tuples with ``e_i <= limits[i]`` and total degree <= ``max_order``,
    counted by degree (a table of at most ``MAX_CANDIDATES + 1`` per entry), not built."""
    counts = [1] + [0] * max_order  # counts[d]: tuples of the variables so far with degree d
    for limit in limits:
        new = [0] * (max_order + 1)
        running = 0
        for degree in range(max_order + 1):
            running += counts[degree]
            if degree - limit - 1 >= 0:
                running -= counts[degree - limit - 1]
            new[degree] = running
        counts = new
    return sum(counts)


def is_down_closed(candidates: Sequence[Exponents]) -> bool:
    """True when every divisor of each candidate comes earlier in the list.

    For such a set an affine change of each variable (centring and scaling) leaves the span of
    every leading sub-list unchanged, so the modified Gram-Schmidt functions, and with them the
    ranking, are the same as in the original variables.
    """
    seen: set[Exponents] = set()
    for exponents in candidates:
        for index, power in enumerate(exponents):
            if power > 0:
                divisor = exponents[:index] + (power - 1,) + exponents[index + 1 :]
                if divisor not in seen:
                    return False
        seen.add(tuple(exponents))
    return True


@functools.lru_cache(maxsize=256)
def _monomial_recipe(candidates: tuple) -> tuple:
    """For each candidate: (index of a built divisor or -1, index of the variable to multiply by)."""
    recipe = []
    built: dict[Exponents, int] = {}
    for j, exponents in enumerate(candidates):
        step = (-1, -1)
        for index, power in enumerate(exponents):
            if power > 0:
                divisor = exponents[:index] + (power - 1,) + exponents[index + 1 :]
                if divisor in built:
                    step = (built[divisor], index)
                    break
        recipe.append(step)
        built[exponents] = j
    return tuple(recipe)


def monomial_rows(variables: np.ndarray, candidates: Sequence[Exponents]) -> np.ndarray:
    """The candidate matrix in row form: row ``j`` is monomial ``j`` at every data point.

    Each monomial is one product of an earlier one and a variable where the candidate set
    allows (the recipe is cached per candidate set).

    Parameters
    ----------
    variables : numpy.ndarray, shape (l, m)
        The explanatory variables, one row per variable.
    candidates : sequence of tuple
        Exponent tuples.

    Returns
    -------
    numpy.ndarray, shape (n, m)
        C-contiguous, so that each candidate is one contiguous row (the layout of the
        row-oriented Gram-Schmidt in :mod:`flexvehicle.ganam.orthogonal`).
    """
    candidates = tuple(tuple(e) for e in candidates)
    rows = np.empty((len(candidates), variables.shape[1]))
    for j, (parent, index) in enumerate(_monomial_recipe(candidates)):
        if parent >= 0:
            np.multiply(rows[parent], variables[index], out=rows[j])
        else:
            rows[j] = 1.0
            for index, power in enumerate(candidates[j]):
                for _ in range(power):
                    rows[j] *= variables[index]
    return rows


def evaluate_monomials(columns: Sequence[np.ndarray], exponents: Sequence[Exponents]) -> np.ndarray:
    """Monomials at points given as broadcastable arrays; result shape ``shape + (n_terms,)``."""
    arrays = np.broadcast_arrays(*[np.asarray(c, dtype=float) for c in columns])
    shape = arrays[0].shape
    max_power = [max((e[i] for e in exponents), default=0) for i in range(len(arrays))]
    powers = []
    for array, top in zip(arrays, max_power):
        table = [np.ones(shape)]
        for _ in range(top):
            table.append(table[-1] * array)
        powers.append(table)
    out = np.empty(shape + (len(exponents),))
    for j, e in enumerate(exponents):
        value = np.ones(shape)
        for i, power in enumerate(e):
            if power:
                value = value * powers[i][power]
        out[..., j] = value
    return out
