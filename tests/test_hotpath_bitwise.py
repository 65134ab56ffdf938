"""The right-hand side's cheaper forms give the same bits as the plain ones they replace.

The hot path (:meth:`flexvehicle.dynamics.FlexibleVehicleModel.rhs`, the staged RK4 of
:func:`flexvehicle.integrate.rk4_step_across_breakpoints`) was made cheaper with every result
bit for bit unchanged (``benchmarks/bench_python_rhs.py`` hashes whole runs against a base
checkout). Two of its rewrites rest on facts checked here on this machine's numpy and BLAS:

* ``ndarray.dot`` gives the bits of the ``@`` operator for the term matrices' products (both call
  the same BLAS matrix-vector product);
* the staged RK4 step (``_rk4_piece``, the stages' sides given directly) equals :func:`rk4_step`
  with the wrapper that picked the side from the stage time, which it replaced.
"""

from __future__ import annotations

import numpy as np
import pytest

from flexvehicle.integrate import rk4_step, rk4_step_across_breakpoints


@pytest.mark.parametrize("n_bending, n_torsion, n_parts", [(0, 0, 2), (3, 1, 2), (6, 3, 2), (4, 2, 3), (1, 0, 4)])
def test_dot_gives_the_bits_of_matmul_for_the_term_matrix_shapes(n_bending, n_torsion, n_parts):
    rng = np.random.default_rng(n_bending * 100 + n_torsion * 10 + n_parts)
    n_terms = 1 + 2 * n_parts + 2 + 6 + 1
    n_rows = 4 * n_bending + 2 * n_torsion + 4
    n_y = 4 * n_bending + 2 * n_torsion + 5
    for _ in range(200):
        stack = rng.standard_normal((n_terms * n_rows, n_y)) * 10.0 ** rng.uniform(-6, 6, (n_terms * n_rows, n_y))
        stack[rng.random(stack.shape) < 0.6] = 0.0  # the term matrices are sparse
        y = rng.standard_normal(n_y) * 10.0 ** rng.uniform(-4, 2, n_y)
        coefficients = (rng.standard_normal(n_terms) * 10.0 ** rng.uniform(-3, 6, n_terms)).tolist()
        product = stack @ y
        assert stack.dot(y).tobytes() == product.tobytes()
        terms = product.reshape(n_terms, n_rows)
        expected = np.asarray(coefficients) @ terms
        assert np.asarray(coefficients).dot(terms).tobytes() == expected.tobytes()
        quaternion = rng.standard_normal(4)
        assert float(quaternion.dot(quaternion)) == float(quaternion @ quaternion)


def test_staged_step_equals_rk4_step_with_the_side_picking_wrapper():
    """The step of rk4_step_across_breakpoints, against the form it replaced: rk4_step on a
    wrapper that called fun(start_time, y, +1) before a quarter of the piece, fun(end_time,
    y, -1) after three quarters and fun(t, y, 0) between, one piece per breakpoint inside."""
    rng = np.random.default_rng(5)
    matrix = rng.standard_normal((5, 5))
    calls = []

    def fun(t, y, side):
        calls.append((t, side))
        return matrix @ y * (1.0 + 0.1 * side) + np.sin(t)

    def reference(t, y, h, breakpoints):
        t_end, tolerance = t + h, 1e-9 * abs(h)
        nearby = [b for b in breakpoints if t - tolerance <= b <= t_end + tolerance]
        ends = [b for b in nearby if t + tolerance < b < t_end - tolerance] + [t_end]
        at_end = [b for b in nearby if abs(b - t_end) <= tolerance]
        end_times = ends[:-1] + [at_end[0] if at_end else t_end]
        at_start = [b for b in nearby if abs(b - t) <= tolerance]
        start, start_time = t, (at_start[0] if at_start else t)
        for piece_end, evaluation_time in zip(ends, end_times):
            early, late = start + 0.25 * (piece_end - start), start + 0.75 * (piece_end - start)

            def piece(time, state, start_time=start_time, evaluation_time=evaluation_time, early=early, late=late):
                if time > late:
                    return fun(evaluation_time, state, -1)
                if time < early:
                    return fun(start_time, state, 1)
                return fun(time, state, 0)

            y = rk4_step(piece, start, y, piece_end - start)
            start = start_time = piece_end
        return y

    breakpoints = [0.5, 0.5 + 1e-4, 1.0, 2.0]
    for t, h in [(0.1, 0.01), (0.499, 0.002), (0.4999, 0.0001), (0.5, 0.001), (0.99, 0.01), (1.0, 2.5e-4),
                 (1.999, 0.001), (0.3 + 0.1 * rng.random(), 0.5)]:
        y = rng.standard_normal(5)
        calls.clear()
        new = rk4_step_across_breakpoints(fun, t, y, h, breakpoints)
        new_calls = list(calls)
        calls.clear()
        old = reference(t, y, h, breakpoints)
        assert new.tobytes() == old.tobytes()
        assert new_calls == calls  # the same stages: times and sides
