"""A plain numpy implementation of GANAM's one-shot algorithm, the speed reference of the benchmarks.

Same steps as :func:`flexvehicle.ganam.fit` with the defaults (candidates of total degree
<= max_order in graded order, variables centred and scaled to [-1, 1], orthogonal functions in
candidate order, DERR ranking, PSE = MSE + k var(y) n / m, least-squares refit of the selected
raw monomials), written the obvious way: the candidate matrix from tables of powers,
``numpy.linalg.qr`` of
[X y] (Householder) for the ranking, ``numpy.linalg.lstsq`` for the refit. No input checks.
"""

from __future__ import annotations

import itertools

import numpy as np


def graded_exponents(n_inputs: int, max_order: int) -> list[tuple[int, ...]]:
    exponents = []
    for degree in range(max_order + 1):
        level = [e for e in itertools.product(range(degree + 1), repeat=n_inputs) if sum(e) == degree]
        exponents.extend(sorted(level, reverse=True))
    return exponents


def monomials(x, exponents, max_order):
    """Columns prod_i x_i^e_i from tables of powers x_i^0 .. x_i^max_order."""
    tables = []
    for row in x:
        table = [np.ones_like(row)]
        for _ in range(max_order):
            table.append(table[-1] * row)
        tables.append(table)
    columns = []
    for e in exponents:
        column = tables[0][e[0]]
        for table, power in zip(tables[1:], e[1:]):
            column = column * table[power]
        columns.append(column)
    return columns


def householder_oneshot_fit(data, response, inputs, max_order=3, k=1.0):
    """(selected exponent tuples, raw coefficients) of the one-shot GANAM fit."""
    y = np.asarray(data[response], dtype=float)
    x = np.vstack([np.asarray(data[name], dtype=float) for name in inputs])
    low, high = x.min(axis=1), x.max(axis=1)
    z = (x - (high + low)[:, None] / 2) / ((high - low)[:, None] / 2)
    exponents = graded_exponents(len(inputs), max_order)
    matrix = np.column_stack(monomials(z, exponents, max_order) + [y])
    r = np.linalg.qr(matrix, mode="r")
    n, m = len(exponents), y.size
    derr = r[:n, n] ** 2
    order = np.argsort(-derr, kind="stable")
    pse = (y @ y - np.cumsum(derr[order])) / m + k * np.var(y) * np.arange(1, n + 1) / m
    selected = order[: int(np.argmin(pse)) + 1]
    raw = np.column_stack(monomials(x, [exponents[j] for j in selected], max_order))
    coefficients = np.linalg.lstsq(raw, y, rcond=None)[0]
    return [exponents[j] for j in selected], coefficients
