"""Cross-validation and held-out error of GANAM fits.

- :func:`kfold_indices` -- shuffled K folds with a seed (databases are usually sorted by Mach,
  so unshuffled folds would extrapolate in Mach),
- :func:`nested_least_squares_cv` -- the K-fold cross-validated mean squared error of the
  least-squares fits of the first 1, 2, ..., N terms of a ranked sequence (``selection="cv"`` of
  :func:`flexvehicle.ganam.fit`), all sizes from one QR per fold,
- :func:`holdout_split` and :func:`holdout_report` -- the held-out RMS error of the selected
  model next to that of the full candidate model (``flexvehicle fit --holdout``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np

from .errors import GanamInputError
from .orthogonal import DEPENDENCE_TOLERANCE, scipy_lapack, triangular_factor


def _positive_int(value, name: str, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise GanamInputError(f"{name} must be an integer >= {low}, got {value!r}")
    return int(value)


def check_seed(seed) -> int:
    """The seed as an int (>= 0); anything else raises GanamInputError."""
    return _positive_int(seed, "seed", 0)


def _fold_permutation(m: int, folds: int, seed: int) -> tuple[np.ndarray, list[int]]:
    folds = _positive_int(folds, "folds", 2)
    if folds > m:
        raise GanamInputError(f"folds = {folds} exceeds the {m} data points")
    permutation = np.random.default_rng(check_seed(seed)).permutation(m)
    bounds = [len(part) for part in np.array_split(np.empty(m), folds)]
    return permutation, np.concatenate([[0], np.cumsum(bounds)]).tolist()


def kfold_indices(m: int, folds: int, seed: int = 0) -> list[np.ndarray]:
    """Shuffled K-fold test sets: consecutive parts of a random permutation of the points.

    Parameters
    ----------
    m : int
        Number of data points.
    folds : int
        Number of folds, 2 <= folds <= m.
    seed : int
        Seed of the permutation (``numpy.random.default_rng(seed)``; same seed, same folds).

    Returns
    -------
    list of numpy.ndarray
        Sorted test indices of each fold; sizes differ by at most one.
    """
    permutation, bounds = _fold_permutation(m, folds, seed)
    return [np.sort(permutation[start:stop]) for start, stop in zip(bounds[:-1], bounds[1:])]


def nested_least_squares_cv(
    basis: np.ndarray,
    y: np.ndarray,
    folds: int = 5,
    seed: int = 0,
    test_sets: Sequence[np.ndarray] | None = None,
    standard_errors: bool = False,
):
    """K-fold cross-validated MSE of the least-squares fits of the first n ranked terms, n = 1..N.

    Each fold's rows of [B y] are factorized once (Householder QR, columns in ranked order); the
    triangular factor of a training set (all folds but one) is the factor of the stacked factors
    of its folds, so the whole cross-validation costs about one QR of the data. The
    least-squares coefficients of the first n columns solve R[:n, :n] c = R[:n, y]; since the
    inverse of a leading block of a triangular matrix is the leading block of its inverse, all
    N solutions are the columns of one triangular matrix.

    Parameters
    ----------
    basis : numpy.ndarray, shape (N, m)
        The ranked terms (rows) at every data point.
    y : numpy.ndarray, shape (m,)
        Response.
    folds, seed : int
        See :func:`kfold_indices`.
    test_sets : sequence of index arrays, optional
        Use these folds (a partition of the points) instead.

    standard_errors : bool
        Also return the standard error of each mean (the standard deviation of the points'
        squared errors over sqrt(m)).

    Returns
    -------
    numpy.ndarray, shape (N,)
        Mean over all points of the squared prediction error on the fold that left the point
        out; a size whose first n terms are dependent on some training set gets ``inf``.
    numpy.ndarray, shape (N,)
        Its standard errors (only with ``standard_errors``).
    """
    n_terms, m = basis.shape
    if test_sets is None:  # the folds of kfold_indices, as column slices of one shuffled copy
        permutation, bounds = _fold_permutation(m, folds, seed)
        basis, y = basis[:, permutation], y[permutation]
        test_sets = [slice(start, stop) for start, stop in zip(bounds[:-1], bounds[1:])]
    width = n_terms + 1
    lapack = scipy_lapack()
    parts = []
    for test in test_sets:
        rows = basis[:, test]
        parts.append((test, rows, triangular_factor(rows, y[test]), np.einsum("ij,ij->i", rows, rows)))
    total_norms = sum(part[3] for part in parts)
    upper = np.triu(np.ones((n_terms, n_terms)))
    squared_error = np.zeros(n_terms)
    fourth_power = np.zeros(n_terms)  # sum of squared squared errors, for the standard errors
    for index, (test, rows, _, fold_norms) in enumerate(parts):
        stacked = np.vstack([part[2] for other, part in enumerate(parts) if other != index])
        r = np.triu(lapack.dgeqrf(np.asfortranarray(stacked), overwrite_a=1)[0][:width])
        scale = np.sqrt(np.maximum(total_norms - fold_norms, 0.0))
        diagonal = np.abs(np.diagonal(r)[:n_terms])
        small = (diagonal <= DEPENDENCE_TOLERANCE * scale) | (diagonal == 0.0)
        usable = int(np.argmax(small)) if small.any() else n_terms
        squared_error[usable:] = np.inf
        if usable == 0:
            continue
        inverse, info = lapack.dtrtri(r[:usable, :usable], lower=0)
        solutions = np.cumsum(inverse * r[:usable, n_terms][None, :], axis=1) * upper[:usable, :usable]
        predicted = rows[:usable].T @ solutions
        point_errors = (predicted - y[test][:, None]) ** 2
        squared_error[:usable] += np.sum(point_errors, axis=0)
        if standard_errors:
            fourth_power[:usable] += np.sum(point_errors**2, axis=0)
    mean = squared_error / m
    if not standard_errors:
        return mean
    with np.errstate(invalid="ignore"):
        spread = np.sqrt(np.maximum(fourth_power / m - mean**2, 0.0) / m)
    return mean, np.where(np.isfinite(mean), spread, np.inf)


def holdout_split(m: int, fraction: float, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A shuffled split into training and held-out indices (``round(fraction m)`` held out, at least 1).

    Raises
    ------
    GanamInputError
        Unless 0 < fraction < 1.
    """
    try:
        fraction = float(fraction)
    except (TypeError, ValueError):
        raise GanamInputError(f"holdout fraction must be a number between 0 and 1, got {fraction!r}") from None
    if not (math.isfinite(fraction) and 0.0 < fraction < 1.0):
        raise GanamInputError(f"holdout fraction must be between 0 and 1 (exclusive), got {fraction!r}")
    permutation = np.random.default_rng(check_seed(seed)).permutation(m)
    held = min(max(1, int(round(fraction * m))), m - 1)
    return np.sort(permutation[held:]), np.sort(permutation[:held])


def _subset(data: Mapping, names: Sequence[str], index: np.ndarray) -> dict:
    return {name: np.asarray(data[name], dtype=float)[index] for name in names}


def holdout_report(
    data: Mapping,
    response: str,
    inputs: Sequence[str],
    fraction: float | None = None,
    holdout_folds: int | None = None,
    holdout_seed: int = 0,
    **fit_options,
) -> dict:
    """Held-out RMS error of a fit: the selected model against the full candidate model.

    The data are split once (``fraction`` held out) or in ``holdout_folds`` shuffled folds; on each
    training part the fit is repeated with ``fit_options`` and, for comparison, all candidates
    are fitted by least squares (the full candidate model: no selection). Errors are collected
    on the held-out points only.

    Parameters
    ----------
    data : mapping
        Column name -> 1-D array, as for :func:`flexvehicle.ganam.fit`.
    response : str
    inputs : sequence of str
    fraction : float, optional
        Held-out share, 0 < fraction < 1 (one split).
    holdout_folds : int, optional
        Number of folds instead (every point held out once).
    holdout_seed : int
        Seed of the shuffling.
    **fit_options
        Passed to :func:`flexvehicle.ganam.fit` (``max_order``, ``sigma``, ``selection``, ...).

    Returns
    -------
    dict
        ``method`` ("holdout" or "kfold"), ``fraction`` or ``folds``, ``seed``, ``n_test``
        (held-out points counted), ``rms_selected``, ``rms_full``, ``ratio`` (selected / full),
        ``n_terms_selected`` (terms per split), ``n_candidates``.
    """
    from .fit import fit, full_candidate_model

    folds, seed = holdout_folds, holdout_seed
    if (fraction is None) == (folds is None):
        raise GanamInputError("give either a holdout fraction or a number of folds")
    y = np.asarray(data[response], dtype=float) if response in data else None
    if y is None:
        raise GanamInputError(f"response column {response!r} not in the data")
    m = y.size
    if fraction is not None:
        train, test = holdout_split(m, fraction, seed)
        splits = [(train, test)]
    else:
        splits = []
        for test in kfold_indices(m, folds, seed):
            train = np.setdiff1d(np.arange(m), test, assume_unique=True)
            splits.append((train, test))
    names = list(inputs) + [response]
    selected_sq, full_sq, counted, sizes, n_candidates = 0.0, 0.0, 0, [], 0
    for train, test in splits:
        training, testing = _subset(data, names, train), _subset(data, names, test)
        model = fit(training, response, inputs, **fit_options)
        full = full_candidate_model(training, response, inputs, **fit_options)
        truth = testing[response]
        selected_sq += float(np.sum((model.predict(testing) - truth) ** 2))
        full_sq += float(np.sum((full.predict(testing) - truth) ** 2))
        counted += truth.size
        sizes.append(len(model.terms))
        n_candidates = model.settings["n_candidates"]
    rms_selected, rms_full = math.sqrt(selected_sq / counted), math.sqrt(full_sq / counted)
    report = {
        "method": "holdout" if fraction is not None else "kfold",
        "seed": int(seed),
        "n_test": counted,
        "rms_selected": rms_selected,
        "rms_full": rms_full,
        "ratio": rms_selected / rms_full if rms_full > 0 else math.inf,
        "n_terms_selected": sizes,
        "n_candidates": n_candidates,
    }
    report["fraction" if fraction is not None else "folds"] = fraction if fraction is not None else int(folds)
    return report
