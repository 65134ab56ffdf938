#!/usr/bin/env python3
"""GANAM against its peers: held-out prediction error and speed on the same candidates.

Peers (``pip install -e ".[bench]"``): sysidentpy (FROLS with aic, bic and lilc; its ERR
routine with the PSE rule of ``sigma="residual"``), scikit-learn (orthogonal matching pursuit
with the same PSE rule, LassoCV with shuffled 5-fold cross-validation, LassoLarsIC with BIC), a
least-squares fit of every candidate, and the plain numpy Householder-QR version of GANAM's
one-shot algorithm (``ganam_reference.py``). Every method sees the same candidates: all
monomials of total degree <= 3 of the inputs centred and scaled to [-1, 1] (the Lasso methods
standardize them, as their documentation asks).

Data sets:

- ``f16``: the F-16 wind-tunnel tables CX and Cm (60 points; alpha, elevator): leave-one-out
  RMS error against the table values;
- ``grid``: the synthetic vehicle A database (1458 points, seeded noise): RMS error against the
  noise-free truth at 20,000 fresh random points of the same domain;
- ``random1e5``: 1e5 random points from the same truth and noise, same test points.

For each method: the number of terms, whether the selected terms are exactly the paper's
(synthetic data only), the held-out RMS error, its ratio to the best peer's, the fit time
(best of several runs, all methods run alternately in one process, BLAS on one thread) and
its ratio to one ``numpy.linalg.lstsq`` of the full candidate matrix.

Usage: python benchmarks/bench_ganam_peers.py [--json] [--quick] [--markdown]
"""

from __future__ import annotations

import os

for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import argparse  # noqa: E402
import gc  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ganam_reference import householder_oneshot_fit, monomials  # noqa: E402

from flexvehicle.aero import vehicle_a_model  # noqa: E402
from flexvehicle.ganam import fit  # noqa: E402
from flexvehicle.ganam.candidates import candidate_exponents, monomial_rows, term_name  # noqa: E402
from flexvehicle.ganam.dataio import CsvTable, fit_columns  # noqa: E402
from flexvehicle.ganam.synthetic import RESPONSES, vehicle_a_random_points, vehicle_a_synthetic_database  # noqa: E402
from flexvehicle.ganam.synthetic import vehicle_a_truth  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
ORDER = 3
GANAM_METHODS = ("ganam defaults (paper)", "ganam sigma=residual", "ganam selection=cv", "ganam sigma=residual greedy")
SELECTING_PEERS = ("FROLS aic", "FROLS bic", "FROLS lilc", "sysidentpy ERR + PSE(Cp)", "OMP + PSE(Cp)",
                   "LassoCV", "LassoLarsIC bic")
REFERENCES = ("numpy Householder (defaults)", "lstsq all candidates")


# ----------------------------------------------------------------------------- candidates
class Candidates:
    """Centred and scaled monomials of total degree <= ORDER; the affine map is fixed by ``x_fit``."""

    def __init__(self, inputs, x_fit):
        self.inputs = list(inputs)
        self.exponents = candidate_exponents(self.inputs, ORDER)
        self.names = [term_name(e, self.inputs) for e in self.exponents]
        low, high = x_fit.min(axis=1), x_fit.max(axis=1)
        self.centre, self.scale = (high + low) / 2, (high - low) / 2

    def matrix(self, x):
        """(m, n) matrix, column 0 the constant."""
        z = (x - self.centre[:, None]) / self.scale[:, None]
        return np.ascontiguousarray(monomial_rows(z, self.exponents).T)


def _cp_size(rss_path, m, n_full, rss_full):
    """Model size at the minimum of RSS_n/m + 2 sigma^2 n/m, sigma^2 = RSS_full / (m - n_full)."""
    sigma2 = rss_full / max(m - n_full, 1)
    n = np.arange(1, len(rss_path) + 1)
    return int(np.argmin(np.asarray(rss_path) / m + 2.0 * sigma2 * n / m)) + 1


# ----------------------------------------------------------------------------- peers
def _frols(criterion):
    from sysidentpy.model_structure_selection import FROLS
    from sysidentpy.parameter_estimation import LeastSquares

    def run(z, y):
        model = FROLS(order_selection=True, info_criteria=criterion, n_info_values=z.shape[1], ylag=1, xlag=1,
                      estimator=LeastSquares(), model_type="NFIR")
        model.max_lag = 0  # static regression: no lags
        target = y.reshape(-1, 1)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            from sysidentpy.model_structure_selection.ofr_base import get_min_info_value

            values = model.information_criterion(z, target)
            size = int(get_min_info_value(values))
            _, piv, psi = model.error_reduction_ratio(z, target, size)
        piv = np.asarray(piv, dtype=int)[:size]
        theta = np.linalg.lstsq(z[:, piv], y, rcond=None)[0]
        return piv, theta

    return run


def _sysidentpy_err_cp(z, y):
    from sysidentpy.model_structure_selection import FROLS
    from sysidentpy.parameter_estimation import LeastSquares

    model = FROLS(order_selection=False, n_terms=z.shape[1], ylag=1, xlag=1, estimator=LeastSquares(),
                  model_type="NFIR")
    model.max_lag = 0
    err, piv, _ = model.error_reduction_ratio(z, y.reshape(-1, 1), z.shape[1])
    piv = np.asarray(piv, dtype=int)
    m, n = z.shape
    yy = float(y @ y)
    rss_path = yy * (1.0 - np.cumsum(np.asarray(err, dtype=float)))
    rss_full = float(np.sum((y - z @ np.linalg.lstsq(z, y, rcond=None)[0]) ** 2))
    size = _cp_size(rss_path, m, n, rss_full)
    theta = np.linalg.lstsq(z[:, piv[:size]], y, rcond=None)[0]
    return piv[:size], theta


def _omp_cp(z, y):
    from sklearn.linear_model import orthogonal_mp

    norms = np.linalg.norm(z, axis=0)
    unit = z / norms
    m, n = z.shape
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        path = orthogonal_mp(unit, y, n_nonzero_coefs=n, return_path=True)
    path = path.reshape(n, -1)
    residuals = y[:, None] - unit @ path
    rss_path = np.sum(residuals**2, axis=0)
    size = _cp_size(rss_path, m, n, float(rss_path[-1]) if path.shape[1] == n else
                    float(np.sum((y - z @ np.linalg.lstsq(z, y, rcond=None)[0]) ** 2)))
    size = min(size, path.shape[1])
    piv = np.flatnonzero(path[:, size - 1])
    theta = np.linalg.lstsq(z[:, piv], y, rcond=None)[0]
    return piv, theta


def _lasso(kind):
    def run(z, y):
        from sklearn.linear_model import LassoCV, LassoLarsIC
        from sklearn.model_selection import KFold

        features = z[:, 1:]
        mean, std = features.mean(axis=0), features.std(axis=0)
        standard = (features - mean) / std
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            if kind == "cv":
                model = LassoCV(cv=KFold(5, shuffle=True, random_state=0), max_iter=20000).fit(standard, y)
            else:
                model = LassoLarsIC(criterion="bic").fit(standard, y)
        slopes = model.coef_ / std
        intercept = model.intercept_ - float(slopes @ mean)
        theta_full = np.concatenate([[intercept], slopes])
        piv = np.concatenate([[0], 1 + np.flatnonzero(model.coef_)])
        return piv, theta_full[piv]

    return run


def _lstsq_all(z, y):
    return np.arange(z.shape[1]), np.linalg.lstsq(z, y, rcond=None)[0]


PEERS = {
    "FROLS aic": _frols("aic"),
    "FROLS bic": _frols("bic"),
    "FROLS lilc": _frols("lilc"),
    "sysidentpy ERR + PSE(Cp)": _sysidentpy_err_cp,
    "OMP + PSE(Cp)": _omp_cp,
    "LassoCV": _lasso("cv"),
    "LassoLarsIC bic": _lasso("bic"),
    "lstsq all candidates": _lstsq_all,
}
GANAM_OPTIONS = {
    "ganam defaults (paper)": {},
    "ganam sigma=residual": {"sigma": "residual"},
    "ganam selection=cv": {"selection": "cv"},
    "ganam sigma=residual greedy": {"sigma": "residual", "ranking": "greedy"},
}


# ----------------------------------------------------------------------------- one method
class Method:
    """Fit on (data, response) and predict; all methods share the interface."""

    def __init__(self, name, inputs, candidates):
        self.name, self.inputs, self.candidates = name, list(inputs), candidates

    def fit(self, data, response):
        """Returns (selected term names, predictor of a data mapping)."""
        if self.name in GANAM_OPTIONS:
            model = fit(data, response, self.inputs, max_order=ORDER, **GANAM_OPTIONS[self.name])
            return model.terms, model.predict
        if self.name == "numpy Householder (defaults)":
            exponents, coefficients = householder_oneshot_fit(data, response, self.inputs, ORDER)

            def predict(points):
                x = np.vstack([np.asarray(points[name], dtype=float) for name in self.inputs])
                return np.column_stack(monomials(x, exponents, ORDER)) @ coefficients

            return [term_name(e, self.inputs) for e in exponents], predict
        x = np.vstack([data[name] for name in self.inputs])
        piv, theta = PEERS[self.name](self.candidates.matrix(x), np.asarray(data[response], dtype=float))

        def predict(points):
            xp = np.vstack([np.asarray(points[name], dtype=float) for name in self.inputs])
            return self.candidates.matrix(xp)[:, piv] @ theta

        return [self.candidates.names[j] for j in piv], predict

    def time_fit(self, data, response):
        """The fit's cost alone (peers: on the prebuilt candidate matrix), garbage collection off as in timeit."""  # noqa: E501
        if self.name in GANAM_OPTIONS or self.name == "numpy Householder (defaults)":
            def work():
                self.fit(data, response)
        else:
            x = np.vstack([data[name] for name in self.inputs])
            z, y = self.candidates.matrix(x), np.asarray(data[response], dtype=float)

            def work():
                PEERS[self.name](z, y)
        gc.disable()
        try:
            start = time.perf_counter()
            work()
            return time.perf_counter() - start
        finally:
            gc.enable()


def _timings(methods, data, response, repeats, z_full):
    """Best time of each method, all run alternately, and of one lstsq of the full matrix."""
    y = np.asarray(data[response], dtype=float)
    best = {method.name: math.inf for method in methods}
    spent = {method.name: 0.0 for method in methods}
    best_lstsq = math.inf
    order_rng = np.random.default_rng(0)
    for _ in range(repeats):
        start = time.perf_counter()
        np.linalg.lstsq(z_full, y, rcond=None)
        best_lstsq = min(best_lstsq, time.perf_counter() - start)
        gc.collect()  # once per round, outside the timed calls
        # A new random order each round: no method always runs after the same one (a method that
        # follows a heavy peer pays for refilling the caches).
        for index in order_rng.permutation(len(methods)):
            method = methods[index]
            if spent[method.name] > 1.5:  # slow methods: their best of the runs so far
                continue
            elapsed = method.time_fit(data, response)
            spent[method.name] += elapsed
            best[method.name] = min(best[method.name], elapsed)
    return best, best_lstsq


# ----------------------------------------------------------------------------- data sets
def _f16_sets():
    for file, response in (("cx_alpha_elevator.csv", "CX"), ("cm_alpha_elevator.csv", "Cm")):
        table = CsvTable(ROOT / "examples" / "f16" / file)
        data, inputs, _ = fit_columns(table, ["alpha_deg", "elevator_deg"], [response])
        yield response, data, inputs


def _test_points(m=20_000, seed=99):
    points = vehicle_a_random_points(m, seed=seed, noise=False)
    return {name: points[name] for name in ("alpha", "beta", "mach")}


def run(quick: bool = False, only: str | None = None) -> dict:
    try:
        from threadpoolctl import threadpool_limits  # the env variables above already ask for one thread
    except ImportError:  # pragma: no cover
        from contextlib import nullcontext as threadpool_limits

    method_names = list(GANAM_METHODS) + list(REFERENCES) + list(SELECTING_PEERS)
    results = {"rows": [], "summary": []}
    with threadpool_limits(1):
        sets = []
        if only in (None, "f16"):
            for response, data, inputs in _f16_sets():
                sets.append(("f16", response, data, inputs, None))
        grid_columns = vehicle_a_synthetic_database()
        grid = {"alpha": np.radians(grid_columns["alpha_deg"]), "beta": np.radians(grid_columns["beta_deg"]),
                "mach": grid_columns["mach"], **{key: grid_columns[key] for key in RESPONSES}}
        test = _test_points(5000 if quick else 20_000)
        responses = ("CY", "Cm") if quick else RESPONSES
        if only in (None, "grid"):
            for response in responses:
                sets.append(("grid", response, grid, ["alpha", "beta", "mach"], test))
        if only in (None, "random1e5"):
            random = vehicle_a_random_points(20_000 if quick else 100_000, seed=7)
            for response in responses:
                sets.append(("random1e5", response, random, ["alpha", "beta", "mach"], test))
        for name, response, data, inputs, test_points in sets:
            print(f"bench_ganam_peers: {name} {response}", file=sys.stderr, flush=True)
            x = np.vstack([data[k] for k in inputs])
            candidates = Candidates(inputs, x)
            methods = [Method(method, inputs, candidates) for method in method_names]
            m = x.shape[1]
            repeats = 3 if quick else (26 if m <= 100 else 13 if m <= 2000 else 3)
            times, lstsq_s = _timings(methods, data, response, repeats, candidates.matrix(x))
            paper_terms = set(vehicle_a_model().models[response].terms) if name != "f16" else None
            rows = []
            for method in methods:
                terms, predict = method.fit(data, response)
                if test_points is None:  # leave-one-out against the table values
                    y = np.asarray(data[response], dtype=float)
                    errors = []
                    for i in range(m):
                        keep = np.arange(m) != i
                        _, loo_predict = method.fit({k: np.asarray(v)[keep] for k, v in data.items()}, response)
                        errors.append(float(loo_predict({k: np.asarray(v)[i:i + 1] for k, v in data.items()})[0]) - y[i])
                    rms = float(np.sqrt(np.mean(np.square(errors))))
                else:
                    truth = vehicle_a_truth(response, test_points["alpha"], test_points["beta"], test_points["mach"])
                    rms = float(np.sqrt(np.mean((predict(test_points) - truth) ** 2)))
                rows.append({
                    "data": name, "response": response, "method": method.name, "m": m, "n_terms": len(terms),
                    "terms": terms, "paper_terms": None if paper_terms is None else set(terms) == paper_terms,
                    "rms": rms, "time_ms": 1e3 * times[method.name], "lstsq_ms": 1e3 * lstsq_s,
                    "time_over_lstsq": times[method.name] / lstsq_s,
                })
            best_peer = min(row["rms"] for row in rows if row["method"] in SELECTING_PEERS + ("lstsq all candidates",))
            fastest_selecting_peer = min(row["time_ms"] for row in rows if row["method"] in SELECTING_PEERS)
            for row in rows:
                row["rms_over_best_peer"] = row["rms"] / best_peer
            by_method = {row["method"]: row for row in rows}
            results["rows"].extend(rows)
            results["summary"].append({
                "data": name, "response": response, "best_peer_rms": best_peer,
                "residual_over_best_peer": by_method["ganam sigma=residual"]["rms_over_best_peer"],
                "cv_over_best_peer": by_method["ganam selection=cv"]["rms_over_best_peer"],
                "defaults_over_best_peer": by_method["ganam defaults (paper)"]["rms_over_best_peer"],
                "defaults_paper_terms": by_method["ganam defaults (paper)"]["paper_terms"],
                "residual_time_over_fastest_selecting_peer": by_method["ganam sigma=residual"]["time_ms"] / fastest_selecting_peer,
                "cv_time_over_fastest_selecting_peer": by_method["ganam selection=cv"]["time_ms"] / fastest_selecting_peer,
            })
    return results


def _markdown(results) -> str:
    lines = ["| data | response | method | terms | paper terms | held-out RMS | / best peer | time [ms] | / lstsq |",
             "| --- | --- | --- | ---: | :---: | ---: | ---: | ---: | ---: |"]
    for row in results["rows"]:
        paper = "" if row["paper_terms"] is None else ("yes" if row["paper_terms"] else "no")
        lines.append(f"| {row['data']} | {row['response']} | {row['method']} | {row['n_terms']} | {paper} | "
                     f"{row['rms']:.3e} | {row['rms_over_best_peer']:.2f} | {row['time_ms']:.3g} | "
                     f"{row['time_over_lstsq']:.2f} |")
    return "\n".join(lines)


def _summary_markdown(results) -> str:
    lines = ["| data | response | best peer RMS | residual / best | cv / best | defaults / best | defaults = paper terms "
             "| residual time / fastest selecting peer | cv time / fastest |",
             "| --- | --- | ---: | ---: | ---: | ---: | :---: | ---: | ---: |"]
    for row in results["summary"]:
        paper = "" if row["defaults_paper_terms"] is None else ("yes" if row["defaults_paper_terms"] else "no")
        lines.append(f"| {row['data']} | {row['response']} | {row['best_peer_rms']:.3e} | "
                     f"{row['residual_over_best_peer']:.3f} | {row['cv_over_best_peer']:.3f} | "
                     f"{row['defaults_over_best_peer']:.2f} | {paper} | "
                     f"{row['residual_time_over_fastest_selecting_peer']:.2f} | {row['cv_time_over_fastest_selecting_peer']:.2f} |")
    return "\n".join(lines)


SHORT = {
    "ganam defaults (paper)": "defaults", "ganam sigma=residual": "residual", "ganam selection=cv": "cv",
    "ganam sigma=residual greedy": "residual greedy", "numpy Householder (defaults)": "numpy QR",
    "lstsq all candidates": "lstsq all", "FROLS aic": "FROLS aic", "FROLS bic": "FROLS bic", "FROLS lilc": "FROLS lilc",
    "sysidentpy ERR + PSE(Cp)": "ERR+Cp", "OMP + PSE(Cp)": "OMP+Cp", "LassoCV": "LassoCV",
    "LassoLarsIC bic": "LassoLarsIC",
}


def readme_tables(results) -> str:
    """The README's two tables: held-out RMS over the best peer's, and times over one lstsq."""
    methods = [name for name in SHORT if name != "numpy Householder (defaults)"]
    head = "| data | response | best peer: RMS | " + " | ".join(SHORT[m] for m in methods) + " |"
    lines = [head, "| --- | --- | --- | " + " | ".join("---:" for _ in methods) + " |"]
    groups = {}
    for row in results["rows"]:
        groups.setdefault((row["data"], row["response"]), {})[row["method"]] = row
    for (data, response), rows in groups.items():
        peers = [rows[m] for m in SELECTING_PEERS + ("lstsq all candidates",)]
        best = min(peers, key=lambda row: row["rms"])
        cells = []
        for method in methods:
            row = rows[method]
            text = f"{row['rms_over_best_peer']:.2f}"
            if method == "ganam defaults (paper)" and row["paper_terms"]:
                text += " (paper's terms)"
            cells.append(text)
        lines.append(f"| {data} | {response} | {SHORT[best['method']]}: {best['rms']:.3g} | " + " | ".join(cells) + " |")
    lines += ["", "| method | " + " | ".join(f"{data} (m = {rows_m})" for data, rows_m in _sizes(results)) + " |",
              "| --- | " + " | ".join("---:" for _ in _sizes(results)) + " |"]
    for method in SHORT:
        cells = []
        for data, _ in _sizes(results):
            rows = [row for row in results["rows"] if row["data"] == data and row["method"] == method]
            ms = float(np.median([row["time_ms"] for row in rows]))
            ratio = float(np.median([row["time_over_lstsq"] for row in rows]))
            cells.append(f"{ms:.3g} ms ({ratio:.2g} x)")
        lines.append(f"| {SHORT[method]} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _sizes(results):
    seen = {}
    for row in results["rows"]:
        seen.setdefault(row["data"], row["m"])
    return list(seen.items())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="GANAM against sysidentpy, scikit-learn and numpy")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quick", action="store_true", help="fewer responses and points (a smoke run)")
    parser.add_argument("--only", choices=("f16", "grid", "random1e5"), help="one data set")
    parser.add_argument("--markdown", metavar="RESULTS.json", help="print the README tables of a saved --json run")
    args = parser.parse_args(argv)
    if args.markdown:
        with open(args.markdown, encoding="utf-8") as handle:
            print(readme_tables(json.load(handle)))
        return 0
    try:
        import sklearn  # noqa: F401
        import sysidentpy  # noqa: F401
    except ImportError as error:
        print(f"bench_ganam_peers: {error.name} is missing: pip install -e \".[bench]\"", file=sys.stderr)
        return 2
    results = run(quick=args.quick, only=args.only)
    if args.json:
        print(json.dumps(results, indent=2, default=list))
        return 0
    print(_markdown(results))
    print()
    print(_summary_markdown(results))
    print()
    print("targets: sigma=residual (or selection=cv) within 10 % of the best peer everywhere (ratio <= 1.10) and "
          "no slower than any selecting peer (time ratio <= 1); defaults = the paper's terms")
    return 0


if __name__ == "__main__":
    sys.exit(main())
