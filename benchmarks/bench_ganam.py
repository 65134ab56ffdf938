#!/usr/bin/env python3
"""Benchmark of the GANAM fit against one numpy.linalg.lstsq on the same candidate matrix.

Cases, all measured in one run (best of several repeats):

- 1458 points x 20 candidates (vehicle A's grid, order 3; target < 5 ms),
- 1e5 and 1e6 points x 20 candidates (time should grow linearly with the points),
- 1e5 points x 56 candidates (order 5).

Each fit (candidates, two-pass Gram-Schmidt, ranking, PSE, least-squares refit) is given as a
ratio to one ``numpy.linalg.lstsq`` of the full m x n candidate matrix (target: within 3x).

Usage: python benchmarks/bench_ganam.py [--json] [--quick]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

from flexvehicle.ganam import fit
from flexvehicle.ganam.candidates import candidate_exponents, monomial_rows

INPUTS = ("alpha", "beta", "mach")


def _data(m: int, seed: int = 7) -> dict:
    rng = np.random.default_rng(seed)
    alpha = rng.uniform(-0.105, 0.105, m)
    beta = rng.uniform(-0.105, 0.105, m)
    mach = rng.uniform(1.5, 4.9, m)
    cn = 17.3014 * alpha - 1.198 * alpha * mach - 1.1288 * beta + 0.8 * alpha * np.hypot(alpha, beta)
    return {"alpha": alpha, "beta": beta, "mach": mach, "CN": cn + 2e-3 * rng.standard_normal(m)}


def _best_of_interleaved(first, second, repeats: int) -> tuple[float, float]:
    """Best times of two functions run alternately (so both see the same machine load)."""
    times_first, times_second = [], []
    for _ in range(repeats):
        for function, times in ((first, times_first), (second, times_second)):
            start = time.perf_counter()
            function()
            times.append(time.perf_counter() - start)
    return min(times_first), min(times_second)


def run(quick: bool = False) -> dict:
    cases = [("fit_1458x20", 1458, 3, 300), ("fit_1e5x20", 100_000, 3, 9), ("fit_1e6x20", 1_000_000, 3, 5),
             ("fit_1e5x56", 100_000, 5, 5)]
    if quick:
        cases = [(name, min(m, 100_000), order, min(repeats, 3)) for name, m, order, repeats in cases]
    results = {}
    for name, m, order, repeats in cases:
        data = _data(m)
        candidates = candidate_exponents(INPUTS, order)
        matrix = np.ascontiguousarray(monomial_rows(np.vstack([data[k] for k in INPUTS]), candidates).T)
        fit_s, lstsq_s = _best_of_interleaved(
            lambda: fit(data, "CN", INPUTS, max_order=order),
            lambda: np.linalg.lstsq(matrix, data["CN"], rcond=None),
            repeats,
        )
        results[name] = {
            "points": m,
            "candidates": len(candidates),
            "fit_ms": 1e3 * fit_s,
            "lstsq_ms": 1e3 * lstsq_s,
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
    print(f"{'case':14s} {'points':>9s} {'cand.':>5s} {'fit [ms]':>10s} {'lstsq [ms]':>11s} {'ratio':>6s} {'us/1000 pts':>12s}")
    for name, row in results.items():
        if not isinstance(row, dict):
            continue
        print(f"{name:14s} {row['points']:9d} {row['candidates']:5d} {row['fit_ms']:10.2f} {row['lstsq_ms']:11.2f} "
              f"{row['ratio_to_lstsq']:6.2f} {row['fit_us_per_1000_points']:12.1f}")
    if "growth_1e5_to_1e6" in results:
        print(f"time 1e6 / 1e5 points: fit {results['growth_1e5_to_1e6']:.2f}, "
              f"lstsq {results['lstsq_growth_1e5_to_1e6']:.2f} (linear: 10)")
    print("targets: 1458-point fit < 5 ms; linear in points; ratio to lstsq < 3")
    return 0


if __name__ == "__main__":
    sys.exit(main())
