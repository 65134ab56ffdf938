"""The GANAM fit: candidates, orthogonal functions, PSE model selection, coefficients.

This is the procedure of the paper's section 2.9 (after Morelli, 1995) as fixed by SPEC
section 5:

1. candidates: all monomials of total degree <= ``max_order`` (eq. 56), optionally limited per
   variable and edited with ``include``/``exclude``;
2. orthogonal modeling functions in candidate order (eqs. 57-59): for the one-shot ranking
   from the triangular factor of the blocked Householder QR of [X y] (the same functions as
   modified Gram-Schmidt, see :mod:`flexvehicle.ganam.orthogonal`); greedy forward selection by
   Gram-Schmidt with re-orthogonalization;
3. ranking by DERR_j = (p_j' y)^2 / (p_j' p_j) (eq. 51), one-shot or greedy;
4. for n = 1, 2, ... ranked functions: ERR_n = sum of the first n DERR, J_n = y'y - ERR_n,
   MSE_n = J_n / m, OFP_n = k sigma0^2 n / m, PSE_n = MSE_n + OFP_n (eqs. 51-55); the model size
   is the global argmin of PSE, with sigma0^2 Morelli's var(y) (k = 1), the paper's y'y / m, or
   the full model's residual variance (k = 2, Mallows' C_p); or the argmin of the shuffled
   K-fold cross-validated MSE of the least-squares refits of the first n ranked terms;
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

from .candidates import CandidatePlan, Exponents, candidate_plan, closest_name, is_down_closed, monomial_rows, parse_term, term_name
from .errors import GanamInputError
from .model import GanamModel
from .orthogonal import greedy_ranking, oneshot_ranking, scipy_lapack
from .validation import check_seed, nested_least_squares_cv

SIGMA_CHOICES = ("variance", "mean-square", "residual")
SELECTION_CHOICES = ("pse", "cv")
CV_RULE_CHOICES = ("1se", "min")
RANKING_CHOICES = ("oneshot", "greedy")
COEFFICIENT_CHOICES = ("refit", "exact")

#: Default OFP weight k per sigma0^2 choice: Morelli's k = 1 with the conservative bounds,
#: Mallows' Cp (k = 2) with the residual estimate of the noise variance.
DEFAULT_K = {"variance": 1.0, "mean-square": 1.0, "residual": 2.0}

#: Relative floor of the residual estimate (for data that a candidate model fits exactly):
#: sigma0^2 >= RESIDUAL_FLOOR^2 * y'y / m.
RESIDUAL_FLOOR = 1e-10

_TINY = float(np.finfo(float).tiny)


def sigma0_squared(
    y: np.ndarray, sigma: str, residual_sum_squares: float | None = None, degrees_of_freedom: int | None = None
) -> float:
    """The error-variance estimate sigma0^2 of the OFP term (eqs. 54-55).

    Parameters
    ----------
    y : numpy.ndarray
        Response values.
    sigma : {"variance", "mean-square", "residual"}
        ``"variance"``: sum (y - mean)^2 / m (eq. 54, Morelli's sigma_max^2, used with k = 1: a
        deliberately conservative upper bound);
        ``"mean-square"``: y'y / m, which reproduces the paper's Tables 1-7;
        ``"residual"``: the residual sum of squares of the least-squares fit of all candidates
        divided by its degrees of freedom m - n (the unbiased noise-variance estimate; with
        k = 2 PSE is Mallows' C_p divided by m).
    residual_sum_squares : float, optional
        Residual sum of squares of the full candidate model (``"residual"`` only).
    degrees_of_freedom : int, optional
        m minus the number of independent candidates (``"residual"`` only), >= 1.
    """
    y = np.asarray(y, dtype=float)
    if sigma == "variance":
        return float(np.mean((y - y.mean()) ** 2))
    if sigma == "mean-square":
        return float(np.mean(y * y))
    if sigma == "residual":
        if residual_sum_squares is None or degrees_of_freedom is None:
            raise GanamInputError("sigma='residual' needs the full model's residual sum of squares and its degrees of freedom")
        if degrees_of_freedom < 1:
            raise GanamInputError(
                "sigma='residual' needs more data points than independent candidates (no degrees of freedom left)"
            )
        floor = RESIDUAL_FLOOR**2 * float(y @ y) / y.size
        return max(float(residual_sum_squares) / degrees_of_freedom, floor)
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


def _choice(value, choices, name):
    if value not in choices:
        raise GanamInputError(f"{name} must be one of {', '.join(choices)}, got {value!r}")


def _fit_options(k, sigma, ranking, coefficients, selection) -> float:
    _choice(sigma, SIGMA_CHOICES, "sigma")
    _choice(ranking, RANKING_CHOICES, "ranking")
    _choice(coefficients, COEFFICIENT_CHOICES, "coefficients")
    _choice(selection, SELECTION_CHOICES, "selection")
    if k is None:
        return DEFAULT_K[sigma]
    try:
        k = float(k)
    except (TypeError, ValueError):
        raise GanamInputError(f"k must be a positive number, got {k!r}") from None
    if not (math.isfinite(k) and k > 0.0):
        raise GanamInputError(f"k must be a positive number, got {k!r}")
    return k


def _input_names(inputs, response) -> list[str]:
    if isinstance(inputs, str):
        inputs = [name.strip() for name in inputs.split(",")]
    inputs = [str(name) for name in inputs]
    if not inputs:
        raise GanamInputError("inputs: at least one explanatory variable is needed")
    if len(set(inputs)) != len(inputs):
        raise GanamInputError(f"inputs: duplicate names in {', '.join(inputs)}")
    if response in inputs:
        raise GanamInputError(f"response {response!r} is also an input")
    return inputs


def _fit_arrays(data, response: str, inputs: list[str]) -> np.ndarray:
    """Response and inputs stacked (row 0: y, rows 1..l: x), checked: present, numeric, 1-D, same length, finite."""
    columns = _columns(data)
    if isinstance(columns, dict) and response in columns and all(name in columns for name in inputs):
        try:  # the common case in one call: numeric 1-D columns of one length
            stacked = np.array([columns[response]] + [columns[name] for name in inputs], dtype=float)
        except (TypeError, ValueError):
            stacked = None
        if stacked is not None and stacked.ndim == 2 and np.isfinite(stacked).all():
            return stacked
    y = _numeric_column(columns, response, "response")
    variables = [_numeric_column(columns, name, "input") for name in inputs]
    for name, values in zip(inputs, variables):
        if values.shape != y.shape:
            raise GanamInputError(f"column {name!r} has {values.size} rows, response {response!r} has {y.size}")
    stacked = np.vstack([y] + variables)
    if not np.isfinite(stacked).all():
        for name, values in [(response, y)] + list(zip(inputs, variables)):
            _check_finite(name, values)
    return stacked


def _candidate_set(inputs, max_order, max_degree, include, exclude, candidates) -> CandidatePlan:
    if candidates is None:
        return candidate_plan(inputs, max_order, max_degree, include, exclude)
    chosen = []
    for item in candidates:
        exponents = parse_term(item, inputs) if isinstance(item, str) else tuple(int(p) for p in item)
        if len(exponents) != len(inputs) or min(exponents, default=0) < 0:
            raise GanamInputError(f"candidates: {item!r} is not a term of {', '.join(inputs)}")
        if exponents in chosen:
            raise GanamInputError(f"candidates: {term_name(exponents, inputs)!r} given twice")
        chosen.append(exponents)
    if not chosen:
        raise GanamInputError("candidates: the list is empty")
    return CandidatePlan(tuple(chosen), tuple(term_name(e, inputs) for e in chosen), is_down_closed(chosen))


def _least_squares(basis: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Least squares min ||basis' c - y|| by Householder QR (LAPACK dgels); basis is (n, m) C-ordered."""
    n = basis.shape[0]
    solution, info = scipy_lapack().dgels(basis.T, y)[1:]
    if info != 0:  # pragma: no cover - dgels reports an exactly singular triangle
        return np.linalg.lstsq(basis.T, y, rcond=None)[0]
    return solution[:n]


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
    k: float | None = None,
    sigma: str = "variance",
    ranking: str = "oneshot",
    coefficients: str = "refit",
    include: Iterable[str] = (),
    exclude: Iterable[str] = (),
    max_degree: Mapping[str, int] | None = None,
    units: Mapping[str, str] | None = None,
    n_terms: int | None = None,
    selection: str = "pse",
    folds: int = 5,
    seed: int = 0,
    candidates: Sequence | None = None,
    cv_rule: str = "1se",
) -> GanamModel:
    """Fit a global nonlinear aerodynamic model (GANAM) to one response (paper section 2.9).

    Which settings for what:

    - reproduce the paper (Morelli's method): the defaults, ``sigma="variance"`` with k = 1
      (``sigma="mean-square"`` with the paper's k reproduces its Tables 1-7);
    - best prediction from data with independent noise: ``sigma="residual"`` (k = 2: Mallows'
      C_p form of PSE);
    - noisy flight data, or errors that are not independent noise (model error, correlated
      noise): ``selection="cv"`` (K-fold cross-validation of the ranked sequence, which needs
      no noise-variance estimate).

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
    k : float, optional
        OFP weight in PSE = MSE + k sigma0^2 n / m (eq. 53), > 0; default 1, or 2 with
        ``sigma="residual"``.
    sigma : {"variance", "mean-square", "residual"}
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
    selection : {"pse", "cv"}
        Model size at the global PSE minimum (eq. 53), or at the minimum of the K-fold
        cross-validated MSE of the least-squares fits of the first n ranked terms (the table
        gains a ``cv_mse`` column).
    folds, seed : int
        Number of shuffled folds and the seed of the shuffling (``selection="cv"``).
    cv_rule : {"1se", "min"}
        With ``selection="cv"``: the smallest model whose CV-MSE is within one standard error of
        the minimum (the one-standard-error rule, Hastie, Tibshirani and Friedman, *The Elements
        of Statistical Learning*, section 7.10: it guards against fitting the noise of the
        cross-validation itself), or the minimum.
    candidates : sequence, optional
        An explicit candidate list (term names or exponent tuples, in candidate order) instead
        of the one made from ``max_order``, ``max_degree``, ``include`` and ``exclude`` (which
        are then ignored): the place for a candidate filter such as a symmetry declaration.

    Returns
    -------
    GanamModel

    Raises
    ------
    GanamInputError
        Missing or non-numeric columns, NaN or infinite values, fewer points than candidates,
        a constant response or input, or bad options.
    """
    k = _fit_options(k, sigma, ranking, coefficients, selection)
    inputs = _input_names(inputs, response)
    include, exclude = list(include or ()), list(exclude or ())
    if selection == "cv":
        folds, seed = _check_folds(folds), check_seed(seed)
        _choice(cv_rule, CV_RULE_CHOICES, "cv_rule")

    stacked = _fit_arrays(data, response, inputs)
    y, x = stacked[0], stacked[1:]
    m = y.size
    plan = _candidate_set(inputs, max_order, max_degree, include, exclude, candidates)
    candidate_list = plan.candidates
    n_candidates = len(candidate_list)
    if m < n_candidates:
        raise GanamInputError(
            f"{m} data points are fewer than the {n_candidates} candidate terms (lower max_order or exclude terms)"
        )
    lows, highs = stacked.min(axis=1), stacked.max(axis=1)
    y_low, y_high = float(lows[0]), float(highs[0])
    if y_high - y_low <= 1e-13 * max(abs(y_low), abs(y_high), _TINY):
        raise GanamInputError(f"response {response!r} is constant ({y[0]!r}): nothing to fit")
    low, high = lows[1:], highs[1:]
    if not np.all(high > low):
        for name, lo, hi in zip(inputs, low, high):
            if not hi > lo:
                raise GanamInputError(f"input {name!r} is constant ({lo!r}): drop it from the inputs")

    centred = ranking == "oneshot" and plan.down_closed
    magnitude = np.maximum(np.abs(low), np.abs(high))
    if centred:
        centre, scale = (high + low) / 2.0, (high - low) / 2.0
        z = (x - centre[:, None]) / scale[:, None]
    else:
        centre, scale = np.zeros(len(inputs)), magnitude
        z = x / magnitude[:, None]
    rows = monomial_rows(z, candidate_list)
    full_rss = None
    if ranking == "oneshot":
        ranked = oneshot_ranking(rows, y, track=coefficients == "exact")
        full_rss = ranked.residual_sum_squares
    else:
        if sigma == "residual":
            full_rss = _full_residual(rows, y)
        ranked = greedy_ranking(rows, y)  # overwrites rows
        rows = None
    order = ranked.order
    n_ranked = len(order)

    y_sum_squares = float(y @ y)
    deviation = y - y.mean()
    y_centred_squares = float(deviation @ deviation)
    if sigma == "residual" and m <= n_ranked:
        raise GanamInputError(
            f"sigma='residual' needs more data points than the {n_ranked} independent candidates, got {m}"
        )
    if sigma == "variance":
        sigma0_sq = y_centred_squares / m  # eq. (54), as sigma0_squared(y, "variance")
    else:
        sigma0_sq = sigma0_squared(y, sigma, full_rss, m - n_ranked)
    stats = selection_statistics(ranked.derr, y_sum_squares, m, k, sigma0_sq)

    def scaled_basis(exponents):
        """Monomials of the variables divided by their largest magnitude (rows)."""
        if rows is not None and not centred:  # rows hold exactly these monomials
            index = [candidate_list.index(e) for e in exponents]
            return rows[index]
        return monomial_rows(x / magnitude[:, None], exponents)

    ranked_exponents = [candidate_list[j] for j in order]
    cv_mse = None
    if selection == "cv":
        if rows is not None and not centred:
            ranked_basis = rows[order]
        else:  # built in candidate order (each monomial one product), then ranked
            ranked_basis = monomial_rows(x / magnitude[:, None], candidate_list)[order]
        cv_mse, cv_se = nested_least_squares_cv(ranked_basis, y, folds, seed, standard_errors=True)
    if n_terms is not None:
        if isinstance(n_terms, bool) or not isinstance(n_terms, (int, np.integer)) or not 1 <= n_terms <= n_ranked:
            raise GanamInputError(f"n_terms must be an integer in 1..{n_ranked}, got {n_terms!r}")
        n_selected = int(n_terms)
    elif cv_mse is not None:
        best = int(np.argmin(cv_mse))
        if cv_rule == "1se":
            n_selected = int(np.argmax(cv_mse <= cv_mse[best] + cv_se[best])) + 1
        else:
            n_selected = best + 1
    else:
        n_selected = int(np.argmin(stats["pse"])) + 1
    selected = ranked_exponents[:n_selected]

    if coefficients == "exact":
        orthogonal_coefficients = ranked.dots[:n_selected] / ranked.norms_squared[:n_selected]
        over_candidates = ranked.transform[:n_selected].T @ orthogonal_coefficients
        raw = _expand_centred(over_candidates, candidate_list, centre, scale)
        # Drop the rounding-level terms (largest contribution below 1e-13 of the largest |y|).
        floor = 1e-13 * max(abs(y_low), abs(y_high))
        raw = {e: c for e, c in raw.items() if abs(c) * float(np.prod(magnitude ** np.array(e))) > floor}
        rest = [e for e in candidate_list if e in raw and e not in selected]
        extra = sorted(
            (e for e in raw if e not in selected and e not in candidate_list), key=lambda e: (sum(e), [-p for p in e])
        )
        exponents = selected + rest + extra
        term_scale = _term_scale(magnitude, exponents)
        basis = monomial_rows(x / magnitude[:, None], exponents)
        values = np.array([raw.get(e, 0.0) for e in exponents])
        scaled = values * term_scale
    else:
        # Ordinary least squares on the selected monomials, by QR, in the variables divided by
        # their largest magnitude (each such monomial is a constant multiple of the raw one).
        exponents = selected
        term_scale = _term_scale(magnitude, exponents)
        basis = ranked_basis[:n_selected] if cv_mse is not None else scaled_basis(exponents)
        scaled = _least_squares(basis, y)
        values = scaled / term_scale
    residual = y - scaled @ basis
    residual_sum_squares = float(residual @ residual)
    del basis

    names = [plan.names[j] for j in order]
    keys = ["mse", "ofp", "pse", "j_hat", "err"]
    columns = [stats[key].tolist() for key in keys]
    table = [
        {"n": n, "term": name, "mse": a, "ofp": b, "pse": c, "j_hat": d, "err": e}
        for n, name, a, b, c, d, e in zip(range(1, n_ranked + 1), names, *columns)
    ]
    if cv_mse is not None:
        for row, value, spread in zip(table, cv_mse.tolist(), cv_se.tolist()):
            row["cv_mse"], row["cv_se"] = value, spread
    settings = {
        "max_order": int(max_order),
        "max_degree": {str(key): int(value) for key, value in dict(max_degree or {}).items()},
        "k": k,
        "sigma": sigma,
        "ranking": ranking,
        "coefficients": coefficients,
        "selection": selection,
        "include": include,
        "exclude": exclude,
        "n_terms": n_terms,
        "n_candidates": n_candidates,
    }
    if candidates is not None:
        settings["candidates"] = list(plan.names)
    if selection == "cv":
        settings.update(folds=folds, seed=seed, cv_rule=cv_rule)
    chosen = table[n_selected - 1]
    statistics = {
        "m": int(m),
        "y_sum_squares": y_sum_squares,
        "sigma0_squared": sigma0_sq,
        "mse": chosen["mse"],
        "ofp": chosen["ofp"],
        "pse": chosen["pse"],
        "residual_mse": residual_sum_squares / m,
        "residual_rms": math.sqrt(residual_sum_squares / m),
        "residual_max_abs": float(np.max(np.abs(residual))),
        "r_squared": 1.0 - residual_sum_squares / y_centred_squares,
    }
    if full_rss is not None:
        statistics["full_model_residual_mse"] = float(full_rss) / m
    if sigma == "residual":
        statistics["degrees_of_freedom"] = int(m - n_ranked)
    if cv_mse is not None:
        statistics["cv_mse"] = float(cv_mse[n_selected - 1])
    units = dict(units or {})
    return GanamModel._from_fit(
        response=response,
        inputs=inputs,
        exponents=list(exponents),
        coefficients=values,
        units={name: str(units.get(name, "")) for name in inputs + [response]},
        ranges={name: (lo, hi) for name, lo, hi in zip(inputs, low.tolist(), high.tolist())},
        n_selected=n_selected,
        table=table,
        dependent=[plan.names[j] for j in ranked.dependent],
        settings=settings,
        statistics=statistics,
    )


def _term_scale(magnitude: np.ndarray, exponents: Sequence[Exponents]) -> np.ndarray:
    """prod_i magnitude_i^e_i of each term (the raw monomial over the scaled one)."""
    values = magnitude.tolist()
    return np.array([math.prod(v**p for v, p in zip(values, e) if p) for e in exponents])


def _check_folds(folds) -> int:
    if isinstance(folds, bool) or not isinstance(folds, (int, np.integer)) or folds < 2:
        raise GanamInputError(f"folds must be an integer >= 2, got {folds!r}")
    return int(folds)


def _full_residual(rows: np.ndarray, y: np.ndarray) -> float:
    """Residual sum of squares of the least-squares fit of all (independent) candidate rows."""
    return oneshot_ranking(rows, y, track=False).residual_sum_squares


def full_candidate_model(
    data,
    response: str,
    inputs: Sequence[str],
    max_order: int = 3,
    include: Iterable[str] = (),
    exclude: Iterable[str] = (),
    max_degree: Mapping[str, int] | None = None,
    candidates: Sequence | None = None,
    units: Mapping[str, str] | None = None,
    **selection_options,
) -> GanamModel:
    """The least-squares fit of every independent candidate: the model with no selection.

    The reference of a held-out comparison (:func:`flexvehicle.ganam.validation.holdout_report`).
    The options of the selection (``k``, ``sigma``, ``ranking``, ...) are accepted and ignored.
    """
    inputs = _input_names(inputs, response)
    stacked = _fit_arrays(data, response, inputs)
    y, x = stacked[0], stacked[1:]
    plan = _candidate_set(inputs, max_order, max_degree, list(include or ()), list(exclude or ()), candidates)
    if y.size < len(plan.candidates):
        raise GanamInputError(f"{y.size} data points are fewer than the {len(plan.candidates)} candidate terms")
    magnitude = np.maximum(np.abs(x.min(axis=1)), np.abs(x.max(axis=1)))
    if not np.all(magnitude > 0):
        raise GanamInputError("an input is identically zero: drop it from the inputs")
    rows = monomial_rows(x / magnitude[:, None], plan.candidates)
    dependent = set(oneshot_ranking(rows, y, track=False).dependent)
    keep = [j for j in range(len(plan.candidates)) if j not in dependent]
    exponents = [plan.candidates[j] for j in keep]
    term_scale = np.prod(magnitude[None, :] ** np.array(exponents, dtype=float), axis=1)
    values = _least_squares(rows[keep], y) / term_scale
    units = dict(units or {})
    return GanamModel(
        response=response,
        inputs=inputs,
        exponents=exponents,
        coefficients=values,
        units={name: units.get(name, "") for name in inputs + [response]},
        n_selected=len(exponents),
        dependent=[plan.names[j] for j in sorted(dependent)],
        settings={"n_candidates": len(plan.candidates), "selection": "none (all candidates)"},
        source="least squares on every independent candidate",
    )


def ranked_candidates(candidates: Sequence[Exponents], order: Sequence[int]) -> list[Exponents]:
    """The candidates in ranked order."""
    return [candidates[j] for j in order]
