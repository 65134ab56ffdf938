"""Orthogonal modeling functions and their ranking (paper eqs. 50-51, 57-59).

The candidate matrix is held in row form, ``X[j]`` being candidate ``j`` at all ``m`` points,
so that the row-oriented modified Gram-Schmidt projects one function out of all later
candidates with one matrix-vector product and one rank-one update.

Both rankings return the same :class:`Ranking`: the orthogonal functions in ranked order, each
written as a combination of the original candidates (``transform``), their DERR values and the
candidates found dependent.

- :func:`oneshot_ranking` -- orthogonalize in candidate order (eqs. 57-59), then rank by
  DERR_j = (p_j' y)^2 / (p_j' p_j), descending (Morelli's one-shot ranking). The functions
  orthogonalized in candidate order are the columns of Q of the QR factorization X = Q R,
  scaled, p_j = r_jj q_j, so the ranking needs only the triangular factor of [X y]
  (:func:`triangular_factor`, Householder QR in cache-sized blocks): p_j' p_j = r_jj^2,
  p_j' y = r_jj r_jy, DERR_j = r_jy^2, and the residual of the full candidate model is r_yy^2.
  :func:`modified_gram_schmidt` (the paper's form, two passes) computes the same functions
  explicitly; the tests check one against the other.
- :func:`greedy_ranking` -- forward selection: pick the candidate of largest DERR, project it out
  of all remaining candidates, repeat.

Dependent candidates (squared norm after orthogonalization at most
``DEPENDENCE_TOLERANCE**2`` times their original squared norm) are set to zero, reported and
never divided by.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

def scipy_lapack():
    """scipy.linalg.lapack, imported on first use.

    Imported lazily so that importing the fitter (e.g. ``flexvehicle fit`` before it has checked
    that a database fits in memory) does not load scipy's BLAS: under a tight address-space
    limit its initialization does not return.
    """
    from scipy.linalg import lapack

    return lapack


#: Relative norm below which an orthogonalized candidate counts as dependent on earlier ones.
DEPENDENCE_TOLERANCE = 1e-10

#: Points per block of the cache-blocked sweeps (4096 points x 20 candidates = 0.66 MB).
CHUNK_POINTS = 4096

#: Points per block of the blocked Householder QR (:func:`triangular_factor`).
QR_BLOCK_POINTS = 4096


@dataclass
class Ranking:
    """Orthogonal modeling functions in ranked order.

    Attributes
    ----------
    order : list of int
        Candidate index of each ranked function (dependent candidates left out).
    derr : numpy.ndarray
        DERR of each ranked function, (p' y)^2 / (p' p) (eq. 51).
    dots : numpy.ndarray or None
        p' y of each ranked function.
    norms_squared : numpy.ndarray or None
        p' p of each ranked function.
    transform : numpy.ndarray, shape (n_ranked, n_candidates), or None
        Row ``i`` holds the coefficients of ranked function ``i`` over the candidates:
        p_i = sum_j transform[i, j] x_j (the inverse of Morelli's unit triangular R).
    dependent : list of int
        Candidate indices found dependent on the others.
    residual_sum_squares : float or None
        Residual sum of squares of the least-squares fit of all independent candidates
        (r_yy^2; set by :func:`oneshot_ranking`).
    """

    order: list[int]
    derr: np.ndarray
    dots: np.ndarray | None
    norms_squared: np.ndarray | None
    transform: np.ndarray | None
    dependent: list[int] = field(default_factory=list)
    residual_sum_squares: float | None = None


def modified_gram_schmidt(rows: np.ndarray, tolerance: float = DEPENDENCE_TOLERANCE, track: bool = True):
    """Orthogonalize candidate rows in their order: modified Gram-Schmidt, then one more pass.

    Pass 1 is the row-oriented modified Gram-Schmidt of eqs. (57)-(59): p_1 = x_1 and, for each
    j, the coefficients r_jk = p_j' x_k / p_j' p_j of all later rows k at once, then
    x_k <- x_k - r_jk p_j. For large ``m`` each step is one cache-blocked sweep that also
    accumulates the coefficients of the next step. Pass 2 re-orthogonalizes once
    (Giraud and Langou, 2002): since pass 1 leaves the functions orthogonal to about
    eps cond(X), the second pass p_j <- p_j - sum_{k<j} (p_k' p_j / p_k' p_k) p_k can use the
    Gram matrix of pass 1 in block form (a second-order difference from a sequential sweep)
    and restores orthogonality to working precision.

    Parameters
    ----------
    rows : numpy.ndarray, shape (n, m)
        Candidate rows, C-contiguous; overwritten with the orthogonal functions.
    tolerance : float
        Relative norm below which a row is dependent.
    track : bool
        Accumulate ``transform`` (needed for the exact coefficient mapping only).

    Returns
    -------
    transform : numpy.ndarray, shape (n, n), or None
        Lower unit-triangular A with P = A X (zero rows for dependent candidates); None when
        ``track`` is false.
    norms_squared : numpy.ndarray
        p_j' p_j (zero for dependent candidates).
    dependent : numpy.ndarray of bool
    """
    n, m = rows.shape
    original = np.einsum("ij,ij->i", rows, rows)
    threshold = tolerance**2 * original
    transform = np.eye(n)
    dependent = np.zeros(n, dtype=bool)

    def retire(j):
        dependent[j] = True
        rows[j] = 0.0
        transform[j] = 0.0  # harmless when not tracked

    if m <= 2 * CHUNK_POINTS:
        from scipy.linalg.blas import dger  # in-place rank-one update (BLAS level 2)

        for j in range(n):
            pj = rows[j]
            norm2 = float(pj @ pj)
            if norm2 <= threshold[j] or norm2 == 0.0:
                retire(j)
                continue
            if j + 1 < n:
                later = rows[j + 1 :]
                coefficients = (later @ pj) / norm2
                updated = dger(-1.0, pj, coefficients, a=later.T, overwrite_a=1)
                if not np.shares_memory(updated, later):  # pragma: no cover - BLAS made a copy
                    later[...] = updated.T
                if track:
                    transform[j + 1 :] -= coefficients[:, None] * transform[j]
    else:
        norm2 = float(rows[0] @ rows[0])
        if norm2 <= threshold[0] or norm2 == 0.0:
            retire(0)
            coefficients = None
        else:
            coefficients = (rows[1:] @ rows[0]) / norm2
        for j in range(n - 1):
            rest = n - j - 2
            next_dots = np.zeros(rest)
            next_norm2 = 0.0
            for start in range(0, m, CHUNK_POINTS):
                stop = min(start + CHUNK_POINTS, m)
                block = rows[j + 1 :, start:stop]
                if coefficients is not None:
                    block -= coefficients[:, None] * rows[j, start:stop]
                head = block[0]
                next_norm2 += float(head @ head)
                if rest:
                    next_dots += block[1:] @ head
            if coefficients is not None and track:
                transform[j + 1 :] -= coefficients[:, None] * transform[j]
            if next_norm2 <= threshold[j + 1] or next_norm2 == 0.0:
                retire(j + 1)
                coefficients = None
            else:
                coefficients = next_dots / next_norm2

    # Pass 2: re-orthogonalize once, in block form.
    gram = rows @ rows.T
    diagonal = np.diag(gram).copy()
    safe = np.where(dependent, 1.0, diagonal)
    upper = np.triu(gram, 1) / safe[:, None]
    upper[dependent] = 0.0
    correction = np.ascontiguousarray(upper.T)
    block_points = max(CHUNK_POINTS, 4 * CHUNK_POINTS * 20 // max(n, 1))
    for start in range(0, m, block_points):
        stop = min(start + block_points, m)
        rows[:, start:stop] -= correction @ rows[:, start:stop]
    if track:
        transform -= correction @ transform
    norms_squared = np.einsum("ij,ij->i", rows, rows)
    newly = (~dependent) & ((norms_squared <= threshold) | (norms_squared == 0.0))
    for j in np.flatnonzero(newly):
        retire(j)
    norms_squared[dependent] = 0.0
    return (transform if track else None), norms_squared, dependent


def triangular_factor(rows: np.ndarray, y: np.ndarray, block_points: int = QR_BLOCK_POINTS) -> np.ndarray:
    """The triangular factor R of the m x (n + 1) matrix [X y] by Householder QR.

    For more than two blocks of points the factorization is blocked (TSQR): each block of
    ``block_points`` rows is factorized by LAPACK's dgeqrf while it sits in cache, and the
    stacked triangular factors are factorized once more. Each step is an orthogonal
    transformation, so the result is the R of one Householder QR of the whole matrix (up to the
    signs of its rows) with the same backward stability.

    Parameters
    ----------
    rows : numpy.ndarray, shape (n, m)
        Candidate rows (not modified).
    y : numpy.ndarray, shape (m,)
        Response.
    block_points : int
        Rows of [X y] per block.

    Returns
    -------
    numpy.ndarray, shape (n + 1, n + 1)
        Upper triangular (rows beyond ``m`` are zero).
    """
    n, m = rows.shape
    width = n + 1

    below = _below_diagonal(width)
    dgeqrf = scipy_lapack().dgeqrf

    def factor(start: int, stop: int) -> np.ndarray:
        block = np.empty((stop - start, width), order="F")
        block[:, :n] = rows[:, start:stop].T
        block[:, n] = y[start:stop]
        packed = dgeqrf(block, overwrite_a=1)[0]
        if packed.shape[0] < width:  # fewer points than columns: zero rows below
            packed = np.vstack([packed, np.zeros((width - packed.shape[0], width))])
        top = packed[:width]
        top[below] = 0.0  # the Householder vectors
        return top

    if m <= 2 * block_points:
        return factor(0, m)
    parts = [factor(start, min(start + block_points, m)) for start in range(0, m, block_points)]
    top = dgeqrf(np.asfortranarray(np.vstack(parts)), overwrite_a=1)[0][:width]
    top[below] = 0.0
    return top


@functools.lru_cache(maxsize=64)
def _below_diagonal(width: int) -> np.ndarray:
    mask = np.tril(np.ones((width, width), dtype=bool), -1)
    mask.flags.writeable = False
    return mask


def oneshot_ranking(
    rows: np.ndarray, y: np.ndarray, tolerance: float = DEPENDENCE_TOLERANCE, track: bool = True
) -> Ranking:
    """Morelli's one-shot ranking: orthogonalize in candidate order, sort by DERR.

    The functions are those of modified Gram-Schmidt in candidate order (eqs. 57-59), obtained
    from the triangular factor of [X y] (:func:`triangular_factor`): p_j' p_j = r_jj^2,
    p_j' y = r_jj r_jy. A candidate with r_jj^2 at most ``tolerance**2`` times x_j' x_j is
    dependent on the earlier ones: its column is removed from R and the small (n + 1) x n
    remainder re-triangularized (which is the factor of [X y] without that column), so later
    candidates are orthogonalized against the independent ones only, as in Gram-Schmidt.

    Parameters
    ----------
    rows : numpy.ndarray, shape (n, m)
        Candidate rows (not modified).
    y : numpy.ndarray, shape (m,)
        Response.
    tolerance : float
        Relative norm below which a candidate is dependent.
    track : bool
        Keep the functions' coefficients over the candidates (``Ranking.transform``).

    Returns
    -------
    Ranking
        Ties in DERR keep the candidate order; ``transform``, ``dots`` and ``norms_squared`` are
        None unless ``track``.
    """
    n = rows.shape[0]
    r = triangular_factor(rows, y)
    threshold = tolerance**2 * np.einsum("ij,ij->i", rows, rows)
    keep = np.arange(n)
    dependent_list: list[int] = []
    while True:
        diagonal_sq = np.diagonal(r)[: keep.size] ** 2
        independent = diagonal_sq > threshold[keep] if dependent_list else diagonal_sq > threshold
        if independent.all():
            break
        first = int(np.argmin(independent))
        dependent_list.append(int(keep[first]))
        keep = np.delete(keep, first)
        r = np.linalg.qr(np.delete(r, first, axis=1), mode="r")
    size = keep.size
    diagonal = np.diagonal(r)[:size]
    column_y = r[:size, size]
    derr_kept = column_y * column_y
    ranked = np.argsort(-derr_kept, kind="stable")
    transform = dots = norms_squared = None
    if track:
        inverse = scipy_lapack().dtrtri(np.ascontiguousarray(r[:size, :size]), lower=0)[0]
        transform = np.zeros((size, n))
        transform[:, keep] = (inverse * diagonal).T
        transform = transform[ranked]
        dots, norms_squared = (diagonal * column_y)[ranked], (diagonal * diagonal)[ranked]
    return Ranking(
        order=keep[ranked].tolist(),
        derr=derr_kept[ranked],
        dots=dots,
        norms_squared=norms_squared,
        transform=transform,
        dependent=sorted(dependent_list),
        residual_sum_squares=float(r[size, size] ** 2),
    )


def gram_schmidt_ranking(
    rows: np.ndarray, y: np.ndarray, tolerance: float = DEPENDENCE_TOLERANCE, track: bool = True
) -> Ranking:
    """The one-shot ranking by explicit two-pass modified Gram-Schmidt (the paper's eqs. 57-59).

    Same result as :func:`oneshot_ranking` (to round-off); kept as the reference form.

    Parameters
    ----------
    rows : numpy.ndarray, shape (n, m)
        Candidate rows; overwritten with the orthogonal functions.
    y : numpy.ndarray, shape (m,)
        Response.
    """
    transform, norms_squared, dependent = modified_gram_schmidt(rows, tolerance, track)
    dots = rows @ y
    independent = np.flatnonzero(~dependent)
    derr = np.zeros(len(dots))
    derr[independent] = dots[independent] ** 2 / norms_squared[independent]
    order = independent[np.argsort(-derr[independent], kind="stable")]
    return Ranking(
        order=[int(j) for j in order],
        derr=derr[order],
        dots=dots[order],
        norms_squared=norms_squared[order],
        transform=transform[order] if track else None,
        dependent=[int(j) for j in np.flatnonzero(dependent)],
    )


def greedy_ranking(rows: np.ndarray, y: np.ndarray, tolerance: float = DEPENDENCE_TOLERANCE) -> Ranking:
    """Greedy forward selection: re-orthogonalize the remaining candidates after each pick.

    At each step the remaining candidates are orthogonal to the functions already picked; the
    one of largest DERR is picked, re-orthogonalized once against the picked functions (second
    pass) and projected out of all remaining candidates.

    Parameters
    ----------
    rows : numpy.ndarray, shape (n, m)
        Candidate rows; overwritten (rows are permuted into ranked order).
    y : numpy.ndarray, shape (m,)
        Response.
    """
    n, m = rows.shape
    threshold = tolerance**2 * np.einsum("ij,ij->i", rows, rows)
    transform = np.eye(n)
    position = np.arange(n)  # candidate index held in each row
    active = n  # rows [step, active) are still candidates
    picked_norms = np.zeros(n)
    derr, dots, dependent = [], [], []

    def swap(a, b):
        if a != b:
            rows[[a, b]] = rows[[b, a]]
            transform[[a, b]] = transform[[b, a]]
            position[[a, b]] = position[[b, a]]
            threshold[[a, b]] = threshold[[b, a]]

    step = 0
    while step < active:
        remaining = rows[step:active]
        norms2 = np.einsum("ij,ij->i", remaining, remaining)
        gone = np.flatnonzero((norms2 <= threshold[step:active]) | (norms2 == 0.0))
        for offset in sorted(gone, reverse=True):
            active -= 1
            swap(step + int(offset), active)
            dependent.append(int(position[active]))
            rows[active] = 0.0
            transform[active] = 0.0
        if gone.size:
            continue
        values = (remaining @ y) ** 2 / norms2
        pick = step + int(np.argmax(values))
        swap(step, pick)
        head = rows[step]
        if step:
            back = (rows[:step] @ head) / picked_norms[:step]
            head -= back @ rows[:step]
            transform[step] -= back @ transform[:step]
        norm2 = float(head @ head)
        picked_norms[step] = norm2
        dot = float(head @ y)
        dots.append(dot)
        derr.append(dot * dot / norm2)
        if step + 1 < active:
            coefficients = (rows[step + 1 : active] @ head) / norm2
            rows[step + 1 : active] -= coefficients[:, None] * head
            transform[step + 1 : active] -= coefficients[:, None] * transform[step]
        step += 1
    return Ranking(
        order=[int(j) for j in position[:step]],
        derr=np.asarray(derr),
        dots=np.asarray(dots),
        norms_squared=picked_norms[:step].copy(),
        transform=transform[:step].copy(),
        dependent=sorted(dependent),
    )
