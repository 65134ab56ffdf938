"""The GANAM fit: candidates, orthogonal functions, PSE model selection, coefficients.

This is the procedure of the paper's section 2.9 (after Morelli, 1995) as fixed by SPEC
section 5:

1. candidates: all monomials of total degree <= ``max_order`` (eq. 56), optionally limited per
   variable and edited with ``include``/``exclude``;
2. orthogonal modeling functions by modified Gram-Schmidt in two passes (eqs. 57-59);
3. ranking by DERR_j = (p_j' y)^2 / (p_j' p_j) (eq. 51), one-shot or greedy;
4. for n = 1, 2, ... ranked functions: ERR_n = sum of the first n DERR, J_n = y'y - ERR_n,
   MSE_n = J_n / m, OFP_n = k sigma0^2 n / m, PSE_n = MSE_n + OFP_n (eqs. 51-55); the model size
   is the global argmin of PSE;
5. coefficients of the selected terms in the original variables: ordinary least squares on the
   raw monomials (``"refit"``, as the paper reports eqs. 77-83) or Morelli's exact mapping of the
   orthogonal-function coefficients back to monomials (``"exact"``).

Variables are scaled to [-1, 1] inside for conditioning: centred and scaled when the candidate
set is closed under division and the ranking is one-shot (then the Gram-Schmidt functions, hence
the ranking, are those of the original variables), divided by their largest magnitude otherwise
(which changes nothing but the conditioning). Results are always in the original variables.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from .candidates import Exponents, candidate_exponents, closest_name, is_down_closed, monomial_rows, term_name
from .errors import GanamInputError
from .model import GanamModel
from .orthogonal import greedy_ranking, oneshot_ranking

SIGMA_CHOICES = ("variance", "mean-square")
RANKING_CHOICES = ("oneshot", "greedy")
COEFFICIENT_CHOICES = ("refit", "exact")


def sigma0_squared(y: np.ndarray, sigma: str) -> float:
    """The error-variance estimate sigma0^2 of the OFP term (eqs. 54-55).

    Parameters
    ----------
    y : numpy.ndarray
        Response values.
    sigma : {"variance", "mean-square"}
        ``"variance"``: sum (y - mean)^2 / m (eq. 54, Morelli's default with k = 1);
        ``"mean-square"``: y'y / m, which reproduces the paper's Tables 1-7.
    """
    y = np.asarray(y, dtype=float)
    if sigma == "variance":
        return float(np.mean((y - y.mean()) ** 2))
    if sigma == "mean-square":
        return float(np.mean(y * y))
    raise GanamInputError(f"sigma must be one of {', '.join(SIGMA_CHOICES)}, got {sigma!r}")


def selection_statistics(derr: Sequence[float], y_sum_squares: float, m: int, k: float, sigma0_sq: float) -> dict:
    """Cumulative statistics of the ranked functions (eqs. 51-53).

    Parameters
    ----------
    derr : sequence of float
        DERR of the ranked functions, in ranked order.
    y_sum_squares : float
        y'y.
    m : int
        Number of data points.
    k : float
        OFP weight.
    sigma0_sq : float
        sigma0^2 (see :func:`sigma0_squared`).

    Returns
    -------
    dict of numpy.ndarray
        ``n, err, j_hat, mse, ofp, pse``, element ``i`` for the first ``i + 1`` functions.
    """
    derr = np.asarray(derr, dtype=float)
    n = np.arange(1, len(derr) + 1)
    err = np.cumsum(derr)
    j_hat = y_sum_squares - err
    mse = j_hat / m
    ofp = k * sigma0_sq * n / m
    return {"n": n, "err": err, "j_hat": j_hat, "mse": mse, "ofp": ofp, "pse": mse + ofp}


def _columns(data) -> Mapping:
    if hasattr(data, "columns") and hasattr(data, "__getitem__"):
        return {str(name): data[name] for name in data.columns}
    if isinstance(data, Mapping):
        return data
    raise GanamInputError(
        f"data must be a mapping of column name to 1-D array or a DataFrame, got {type(data).__name__}"
    )


def _numeric_column(columns: Mapping, name: str, role: str) -> np.ndarray:
    if name not in columns:
        available = [str(key) for key in columns]
        close = closest_name(name, available)
        hint = f" (did you mean {close!r}?)" if close else f" (columns: {', '.join(available)})"
        raise GanamInputError(f"{role} column {name!r} not in the data{hint}")
    raw = columns[name]
    try:
        values = np.asarray(raw, dtype=float)
    except (TypeError, ValueError):
        items = list(np.ravel(np.asarray(raw, dtype=object)))
        for index, item in enumerate(items):
            try:
                float(item)
            except (TypeError, ValueError):
                raise GanamInputError(f"column {name!r}: non-numeric value {item!r} at row {index}") from None
        raise GanamInputError(f"column {name!r}: not numeric") from None
    if values.ndim != 1:
        raise GanamInputError(f"column {name!r} must be 1-D, got shape {values.shape}")
    return values


def _check_finite(name: str, values: np.ndarray) -> None:
    bad = ~np.isfinite(values)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise GanamInputError(
            f"column {name!r}: {int(bad.sum())} row(s) NaN or infinite (first: row {first}, value {values[first]!r})"
        )


def _expand_centred(
    coefficients: np.ndarray, candidates: Sequence[Exponents], centre: np.ndarray, scale: np.ndarray
) -> dict[Exponents, float]:
    """Rewrite sum_j c_j prod_i ((x_i - centre_i) / scale_i)^e_ij as raw monomials in x."""
    result: dict[Exponents, float] = {}
    for value, exponents in zip(coefficients, candidates):
        if value == 0.0:
            continue
        partial: dict[Exponents, float] = {(): float(value)}
        for index, power in enumerate(exponents):
            factors = [
                math.comb(power, a) * (-centre[index]) ** (power - a) / scale[index] ** power for a in range(power + 1)
            ]
            partial = {key + (a,): c * f for key, c in partial.items() for a, f in enumerate(factors) if f != 0.0}
        for key, c in partial.items():
            result[key] = result.get(key, 0.0) + c
    return result


def fit(
    data,
    response: str,
    inputs: Sequence[str],
    max_order: int = 3,
    k: float = 1.0,
    sigma: str = "variance",
    ranking: str = "oneshot",
    coefficients: str = "refit",
    include: Iterable[str] = (),
    exclude: Iterable[str] = (),
    max_degree: Mapping[str, int] | None = None,
    units: Mapping[str, str] | None = None,
    n_terms: int | None = None,
) -> GanamModel:
    """Fit a global nonlinear aerodynamic model (GANAM) to one response (paper section 2.9).

    Parameters
    ----------
    data : mapping or pandas.DataFrame
        Column name -> 1-D array; must hold ``response`` and every input.
    response : str
        Column of the dependent variable y (e.g. ``"CN"``).
    inputs : sequence of str
        Explanatory variables x_1..x_l, in the order used for term names (e.g. alpha, beta, mach;
        angles in radians).
    max_order : int
        Maximum total degree of the candidate monomials (eq. 56), >= 1.
    k : float
        OFP weight in PSE = MSE + k sigma0^2 n / m (eq. 53), > 0.
    sigma : {"variance", "mean-square"}
        sigma0^2 estimate, see :func:`sigma0_squared`.
    ranking : {"oneshot", "greedy"}
        Morelli's one-shot DERR ranking, or greedy forward selection.
    coefficients : {"refit", "exact"}
        Least squares on the raw monomials of the selected terms, or the exact mapping of the
        orthogonal-function fit (which may hold further monomials, every candidate up to the
        last selected one in one-shot order; it reproduces the table's MSE exactly).
    include, exclude : iterable of str
        Extra candidate terms and candidates to drop (names like ``alpha^2*mach``).
    max_degree : mapping, optional
        Per-variable maximum exponent, e.g. ``{"mach": 2}``.
    units : mapping, optional
        Unit of each input and of the response, stored in the model file.
    n_terms : int, optional
        Keep this many ranked terms instead of the PSE argmin (e.g. to drop a term by hand as
        the paper does for C_l).

    Returns
    -------
    GanamModel

    Raises
    ------
    GanamInputError
        Missing or non-numeric columns, NaN or infinite values, fewer points than candidates,
        a constant response or input, or bad options.
    """
    if sigma not in SIGMA_CHOICES:
        raise GanamInputError(f"sigma must be one of {', '.join(SIGMA_CHOICES)}, got {sigma!r}")
    if ranking not in RANKING_CHOICES:
        raise GanamInputError(f"ranking must be one of {', '.join(RANKING_CHOICES)}, got {ranking!r}")
    if coefficients not in COEFFICIENT_CHOICES:
        raise GanamInputError(f"coefficients must be one of {', '.join(COEFFICIENT_CHOICES)}, got {coefficients!r}")
    try:
        k = float(k)
    except (TypeError, ValueError):
        raise GanamInputError(f"k must be a positive number, got {k!r}") from None
    if not (math.isfinite(k) and k > 0.0):
        raise GanamInputError(f"k must be a positive number, got {k!r}")
    if isinstance(inputs, str):
        inputs = [name.strip() for name in inputs.split(",")]
    inputs = [str(name) for name in inputs]
    if not inputs:
        raise GanamInputError("inputs: at least one explanatory variable is needed")
    if len(set(inputs)) != len(inputs):
        raise GanamInputError(f"inputs: duplicate names in {', '.join(inputs)}")
    if response in inputs:
        raise GanamInputError(f"response {response!r} is also an input")
    include, exclude = list(include or ()), list(exclude or ())

    columns = _columns(data)
    y = _numeric_column(columns, response, "response")
    variables = [_numeric_column(columns, name, "input") for name in inputs]
    for name, values in zip(inputs, variables):
        if values.shape != y.shape:
            raise GanamInputError(f"column {name!r} has {values.size} rows, response {response!r} has {y.size}")
    for name, values in [(response, y)] + list(zip(inputs, variables)):
        _check_finite(name, values)
    m = y.size

    candidates = candidate_exponents(inputs, max_order, max_degree, include, exclude)
    if m < len(candidates):
        raise GanamInputError(
            f"{m} data points are fewer than the {len(candidates)} candidate terms (lower max_order or exclude terms)"
        )
    if np.ptp(y) <= 1e-13 * max(float(np.max(np.abs(y))), np.finfo(float).tiny):
        raise GanamInputError(f"response {response!r} is constant ({y[0]!r}): nothing to fit")
    x = np.vstack(variables)
    low, high = x.min(axis=1), x.max(axis=1)
    for name, lo, hi in zip(inputs, low, high):
        if not hi > lo:
            raise GanamInputError(f"input {name!r} is constant ({lo!r}): drop it from the inputs")

    centred = ranking == "oneshot" and is_down_closed(candidates)
    magnitude = np.maximum(np.abs(low), np.abs(high))
    if centred:
        centre, scale = (high + low) / 2.0, (high - low) / 2.0
    else:
        centre, scale = np.zeros(len(inputs)), magnitude
    z = (x - centre[:, None]) / scale[:, None]
    rows = monomial_rows(z, candidates)
    if ranking == "oneshot":
        ranked = oneshot_ranking(rows, y, track=coefficients == "exact")
    else:
        ranked = greedy_ranking(rows, y)
    del rows

    y_sum_squares = float(y @ y)
    sigma0_sq = sigma0_squared(y, sigma)
    stats = selection_statistics(ranked.derr, y_sum_squares, m, k, sigma0_sq)
    n_ranked = len(ranked.order)
    if n_terms is None:
        n_selected = int(np.argmin(stats["pse"])) + 1
    else:
        if isinstance(n_terms, bool) or not isinstance(n_terms, (int, np.integer)) or not 1 <= n_terms <= n_ranked:
            raise GanamInputError(f"n_terms must be an integer in 1..{n_ranked}, got {n_terms!r}")
        n_selected = int(n_terms)
    selected = [candidates[j] for j in ranked.order[:n_selected]]

    if coefficients == "exact":
        orthogonal_coefficients = ranked.dots[:n_selected] / ranked.norms_squared[:n_selected]
        over_candidates = ranked.transform[:n_selected].T @ orthogonal_coefficients
        raw = _expand_centred(over_candidates, candidates, centre, scale)
        # Drop the rounding-level terms (largest contribution below 1e-13 of the largest |y|).
        floor = 1e-13 * float(np.max(np.abs(y)))
        raw = {e: c for e, c in raw.items() if abs(c) * float(np.prod(magnitude ** np.array(e))) > floor}
        rest = [e for e in candidates if e in raw and e not in selected]
        extra = sorted(
            (e for e in raw if e not in selected and e not in candidates), key=lambda e: (sum(e), [-p for p in e])
        )
        exponents = selected + rest + extra
        term_scale = np.array([np.prod(magnitude ** np.array(e)) for e in exponents])
        basis = monomial_rows(x / magnitude[:, None], exponents)
        values = np.array([raw.get(e, 0.0) for e in exponents])
        scaled = values * term_scale
    else:
        # Ordinary least squares on the selected monomials, by QR, in the variables divided by
        # their largest magnitude (each such monomial is a constant multiple of the raw one).
        exponents = selected
        term_scale = np.array([np.prod(magnitude ** np.array(e)) for e in exponents])
        basis = monomial_rows(x / magnitude[:, None], exponents)
        q, r = np.linalg.qr(basis.T)
        scaled = np.linalg.solve(r, q.T @ y)
        values = scaled / term_scale
    residual = y - scaled @ basis
    del basis

    names = [term_name(e, inputs) for e in ranked_candidates(candidates, ranked.order)]
    table = [
        {
            "n": int(stats["n"][i]),
            "term": names[i],
            "mse": float(stats["mse"][i]),
            "ofp": float(stats["ofp"][i]),
            "pse": float(stats["pse"][i]),
            "j_hat": float(stats["j_hat"][i]),
            "err": float(stats["err"][i]),
        }
        for i in range(n_ranked)
    ]
    units = dict(units or {})
    model = GanamModel(
        response=response,
        inputs=inputs,
        exponents=exponents,
        coefficients=values,
        units={name: units.get(name, "") for name in inputs + [response]},
        ranges={name: (float(lo), float(hi)) for name, lo, hi in zip(inputs, low, high)},
        n_selected=n_selected,
        table=table,
        dependent=[term_name(candidates[j], inputs) for j in ranked.dependent],
        settings={
            "max_order": int(max_order),
            "max_degree": {str(key): int(value) for key, value in dict(max_degree or {}).items()},
            "k": k,
            "sigma": sigma,
            "ranking": ranking,
            "coefficients": coefficients,
            "include": include,
            "exclude": exclude,
            "n_terms": n_terms,
            "n_candidates": len(candidates),
        },
    )
    model.statistics = {
        "m": int(m),
        "y_sum_squares": y_sum_squares,
        "sigma0_squared": sigma0_sq,
        "mse": table[n_selected - 1]["mse"],
        "ofp": table[n_selected - 1]["ofp"],
        "pse": table[n_selected - 1]["pse"],
        "residual_mse": float(np.mean(residual**2)),
        "residual_rms": float(np.sqrt(np.mean(residual**2))),
        "residual_max_abs": float(np.max(np.abs(residual))),
        "r_squared": float(1.0 - np.sum(residual**2) / np.sum((y - y.mean()) ** 2)),
    }
    return model


def ranked_candidates(candidates: Sequence[Exponents], order: Sequence[int]) -> list[Exponents]:
    """The candidates in ranked order."""
    return [candidates[j] for j in order]
