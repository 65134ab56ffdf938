#!/usr/bin/env python3
"""Benchmark of the GANAM fit against a plain numpy version and one numpy.linalg.lstsq.

Cases, all measured in one run (best of several repeats, the three methods run alternately,
BLAS on one thread):

- 60 points x 10 candidates (the F-16 CX table: alpha, elevator, order 3),
- 1458 points x 20 candidates (vehicle A's grid, order 3),
- 1e5 and 1e6 points x 20 candidates (time should grow as lstsq's),
- 1e5 points x 56 candidates (order 5).

Each fit (input checks, candidates, blocked Householder QR of [X y], ranking, PSE, least-squares
refit, statistics table) is given as a ratio to the plain numpy Householder-QR implementation of
the same one-shot algorithm (``ganam_reference.py``; target <= 1) and to one
``numpy.linalg.lstsq`` of the full m x n candidate matrix (target <= 2 at 1458 points).

Usage: python benchmarks/bench_ganam.py [--json] [--quick]
"""

from __future__ import annotations

import os

for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ganam_reference import householder_oneshot_fit  # noqa: E402

from flexvehicle.ganam import fit  # noqa: E402
from flexvehicle.ganam.candidates import candidate_exponents, monomial_rows  # noqa: E402
from flexvehicle.ganam.dataio import CsvTable, fit_columns  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent

INPUTS = ("alpha", "beta", "mach")


def _data(m: int, seed: int = 7) -> dict:
    rng = np.random.default_rng(seed)
    alpha = rng.uniform(-0.105, 0.105, m)
    beta = rng.uniform(-0.105, 0.105, m)
    mach = rng.uniform(1.5, 4.9, m)
    cn = 17.3014 * alpha - 1.198 * alpha * mach - 1.1288 * beta + 0.8 * alpha * np.hypot(alpha, beta)
    return {"alpha": alpha, "beta": beta, "mach": mach, "CN": cn + 2e-3 * rng.standard_normal(m)}


def _best_of_interleaved(functions, repeats: int) -> list[float]:
    """Best time of each function, all run alternately (so all see the same machine load)."""
    best = [float("inf")] * len(functions)
    for _ in range(repeats):
        for index, function in enumerate(functions):
            start = time.perf_counter()
            function()
            best[index] = min(best[index], time.perf_counter() - start)
    return best


def _f16_cx() -> dict:
    table = CsvTable(ROOT / "examples" / "f16" / "cx_alpha_elevator.csv")
    data, _, _ = fit_columns(table, ["alpha_deg", "elevator_deg"], ["CX"])
    return data


def run(quick: bool = False) -> dict:
    try:
        from threadpoolctl import threadpool_limits  # the env variables above already ask for one thread
    except ImportError:  # pragma: no cover
        from contextlib import nullcontext as threadpool_limits

    cases = [("fit_60x10", 60, 3, 3000), ("fit_1458x20", 1458, 3, 500), ("fit_1e5x20", 100_000, 3, 11),
             ("fit_1e6x20", 1_000_000, 3, 5), ("fit_1e5x56", 100_000, 5, 5)]
    if quick:
        cases = [(name, min(m, 100_000), order, min(repeats, 3)) for name, m, order, repeats in cases]
    results = {}
    with threadpool_limits(1):
        for name, m, order, repeats in cases:
            if m == 60:
                data, inputs, response = _f16_cx(), ["alpha", "elevator"], "CX"
            else:
                data, inputs, response = _data(m), list(INPUTS), "CN"
            candidates = candidate_exponents(inputs, order)
            matrix = np.ascontiguousarray(monomial_rows(np.vstack([data[k] for k in inputs]), candidates).T)
            fit_s, reference_s, lstsq_s = _best_of_interleaved([
                lambda: fit(data, response, inputs, max_order=order),
                lambda: householder_oneshot_fit(data, response, inputs, max_order=order),
                lambda: np.linalg.lstsq(matrix, data[response], rcond=None),
            ], repeats)
            results[name] = {
                "points": m,
                "candidates": len(candidates),
                "fit_ms": 1e3 * fit_s,
                "householder_reference_ms": 1e3 * reference_s,
                "lstsq_ms": 1e3 * lstsq_s,
                "ratio_to_reference": fit_s / reference_s,
                "ratio_to_lstsq": fit_s / lstsq_s,
                "fit_us_per_1000_points": 1e6 * fit_s / m * 1000,
            }
    if not quick:
        results["growth_1e5_to_1e6"] = results["fit_1e6x20"]["fit_ms"] / results["fit_1e5x20"]["fit_ms"]
        results["lstsq_growth_1e5_to_1e6"] = results["fit_1e6x20"]["lstsq_ms"] / results["fit_1e5x20"]["lstsq_ms"]
    return results


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="GANAM fit benchmark")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quick", action="store_true", help="smaller cases (a smoke run)")
    args = parser.parse_args(argv)
    results = run(quick=args.quick)
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    print(f"{'case':12s} {'points':>9s} {'cand.':>5s} {'fit [ms]':>10s} {'numpy QR [ms]':>13s} {'lstsq [ms]':>11s} "
          f"{'fit/numpy':>9s} {'fit/lstsq':>9s}")
    for name, row in results.items():
        if not isinstance(row, dict):
            continue
        print(f"{name:12s} {row['points']:9d} {row['candidates']:5d} {row['fit_ms']:10.3f} "
              f"{row['householder_reference_ms']:13.3f} {row['lstsq_ms']:11.3f} {row['ratio_to_reference']:9.2f} "
              f"{row['ratio_to_lstsq']:9.2f}")
    if "growth_1e5_to_1e6" in results:
        print(f"time 1e6 / 1e5 points: fit {results['growth_1e5_to_1e6']:.2f}, "
              f"lstsq {results['lstsq_growth_1e5_to_1e6']:.2f} (linear: 10)")
    print("targets: fit/numpy <= 1 at every size; fit/lstsq <= 2 at 1458 points; growth 1e5 -> 1e6 <= lstsq's")
    return 0


if __name__ == "__main__":
    sys.exit(main())
