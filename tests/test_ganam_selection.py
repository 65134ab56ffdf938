"""GANAM beyond Morelli's defaults: sigma="residual" (Mallows' C_p), selection="cv", held-out
reports, the blocked Householder QR against numpy and Gram-Schmidt, explicit candidate lists."""

import re
from pathlib import Path

import numpy as np
import pytest

from flexvehicle.aero import vehicle_a_model
from flexvehicle.ganam import (
    GanamInputError, candidate_exponents, fit, full_candidate_model, holdout_report, kfold_indices, load_database,
    parse_term, term_name,
)
from flexvehicle.ganam.candidates import monomial_rows
from flexvehicle.ganam.orthogonal import QR_BLOCK_POINTS, gram_schmidt_ranking, oneshot_ranking, triangular_factor
from flexvehicle.ganam.report import table_markdown
from flexvehicle.ganam.synthetic import vehicle_a_random_points
from flexvehicle.ganam.validation import holdout_split, nested_least_squares_cv

ROOT = Path(__file__).resolve().parent.parent
XYZ = ["x1", "x2", "x3"]
# A cubic in three variables: the terms a one-shot ranking in candidate order can recover.
TRUE = {"1": 0.5, "x1": 1.2, "x3": 0.7, "x2^2": -0.3, "x1*x2": 0.4, "x2*x3": -0.8, "x1^2*x3": 0.6, "x3^3": 0.9}
NOISE = 0.05


def polynomial(points):
    y = np.zeros(np.shape(points["x1"]))
    for term, value in TRUE.items():
        e = parse_term(term, XYZ)
        y = y + value * points["x1"] ** e[0] * points["x2"] ** e[1] * points["x3"] ** e[2]
    return y


def grid(levels=(9, 9, 18)):
    axes = [np.linspace(-1, 1, n) for n in levels]
    return dict(zip(XYZ, (g.ravel() for g in np.meshgrid(*axes, indexing="ij"))))


# ----------------------------------------------------------------------------- sigma = residual
def test_residual_sigma_recovers_the_true_terms_and_predicts_like_the_true_model():
    data = grid()
    rng = np.random.default_rng(21)
    data["y"] = polynomial(data) + NOISE * rng.standard_normal(data["x1"].size)
    model = fit(data, "y", XYZ, sigma="residual")
    assert model.settings["k"] == 2.0  # Mallows' C_p form
    selected = set(model.terms)
    # C_p keeps every true term; a null candidate enters with probability P(chi2_1 > 2) = 0.16.
    assert set(TRUE) <= selected and len(selected) <= len(TRUE) + 4
    for term, value in TRUE.items():
        assert model.coefficient_of(term) == pytest.approx(value, abs=0.02)  # standard errors about 0.004
    # sigma^2 is the full model's residual variance with m - n degrees of freedom.
    m = data["y"].size
    full = full_candidate_model(data, "y", XYZ)
    rss = float(np.sum((data["y"] - full.predict(data)) ** 2))
    assert model.statistics["degrees_of_freedom"] == m - 20
    assert model.statistics["sigma0_squared"] == pytest.approx(rss / (m - 20), rel=1e-9)
    assert model.statistics["sigma0_squared"] == pytest.approx(NOISE**2, rel=0.1)
    # Held out: fresh noisy points; the error is within 3 % of the true polynomial's (the noise).
    test = dict(zip(XYZ, np.random.default_rng(5).uniform(-1, 1, (3, 40_000))))
    observed = polynomial(test) + NOISE * np.random.default_rng(6).standard_normal(40_000)
    ours = np.sqrt(np.mean((model.predict(test) - observed) ** 2))
    true_model = np.sqrt(np.mean((polynomial(test) - observed) ** 2))
    assert ours <= 1.03 * true_model


def test_residual_sigma_beats_the_defaults_on_the_synthetic_grid_held_out():
    """The paper's defaults stop at the paper's terms; the residual estimate keeps the crossflow terms."""
    columns = load_database(ROOT / "examples" / "vehicle_a_synthetic_aero.csv")
    test = vehicle_a_random_points(4000, seed=3, noise=False)
    for key in ("CN", "Cm"):
        default = fit(columns, key, ["alpha", "beta", "mach"])
        residual = fit(columns, key, ["alpha", "beta", "mach"], sigma="residual")
        assert set(default.terms) == set(vehicle_a_model().models[key].terms)
        error = {name: np.sqrt(np.mean((m.predict(test) - test[key]) ** 2)) for name, m in
                 (("default", default), ("residual", residual))}
        assert error["residual"] < 0.3 * error["default"], error


def test_residual_sigma_needs_degrees_of_freedom():
    data = {"x": np.linspace(-1.0, 1.0, 4), "y": np.array([0.3, -0.1, 0.4, 0.9])}  # 4 points, 4 candidates
    with pytest.raises(GanamInputError, match="sigma='residual' needs more data points than the 4 independent"):
        fit(data, "y", ["x"], max_order=3, sigma="residual")
    assert fit(data, "y", ["x"], max_order=3).n_selected >= 1  # Morelli's bound needs no degrees of freedom


def test_exact_polynomial_with_residual_sigma_stays_finite():
    data = grid()
    data["y"] = polynomial(data)  # no noise: the full model's residual is round-off
    model = fit(data, "y", XYZ, sigma="residual")
    assert model.statistics["sigma0_squared"] > 0.0
    assert set(TRUE) <= set(model.terms)
    assert np.max(np.abs(model.predict(data) - data["y"])) < 1e-10


# ----------------------------------------------------------------------------- cross-validation
def test_folds_are_shuffled_partitions_and_deterministic():
    folds = kfold_indices(1000, 5, seed=4)
    assert [len(f) for f in folds] == [200] * 5
    assert np.array_equal(np.sort(np.concatenate(folds)), np.arange(1000))
    again = kfold_indices(1000, 5, seed=4)
    assert all(np.array_equal(a, b) for a, b in zip(folds, again))
    other = kfold_indices(1000, 5, seed=5)
    assert not all(np.array_equal(a, b) for a, b in zip(folds, other))
    for fold in folds:  # shuffled: every fold spans the (Mach-sorted) database, not a block
        assert fold.min() < 50 and fold.max() > 950
        assert not np.array_equal(fold, np.arange(fold[0], fold[0] + fold.size))
    with pytest.raises(GanamInputError, match="folds must be an integer >= 2"):
        kfold_indices(10, 1)
    with pytest.raises(GanamInputError, match="exceeds the 3 data points"):
        kfold_indices(3, 5)


def test_nested_cv_equals_brute_force_least_squares():
    rng = np.random.default_rng(8)
    basis = rng.standard_normal((6, 300))
    y = basis[0] - 0.5 * basis[2] + 0.1 * rng.standard_normal(300)
    folds = kfold_indices(300, 4, seed=1)
    ours = nested_least_squares_cv(basis, y, test_sets=folds)
    expected = np.zeros(6)
    for test in folds:
        train = np.setdiff1d(np.arange(300), test)
        for n in range(1, 7):
            c = np.linalg.lstsq(basis[:n, train].T, y[train], rcond=None)[0]
            expected[n - 1] += np.sum((basis[:n, test].T @ c - y[test]) ** 2)
    assert np.allclose(ours, expected / 300, rtol=1e-10)


def test_cv_selection_is_deterministic_and_picks_the_cv_minimum():
    data = grid()
    data["y"] = polynomial(data) + NOISE * np.random.default_rng(2).standard_normal(data["x1"].size)
    first = fit(data, "y", XYZ, selection="cv", seed=3)
    second = fit(data, "y", XYZ, selection="cv", seed=3)
    cv = [row["cv_mse"] for row in first.table]
    assert cv == [row["cv_mse"] for row in second.table] and first.terms == second.terms
    se = [row["cv_se"] for row in first.table]
    best = int(np.argmin(cv))
    assert first.n_selected == min(n for n in range(1, 21) if cv[n - 1] <= cv[best] + se[best])
    minimum = fit(data, "y", XYZ, selection="cv", seed=3, cv_rule="min")
    assert minimum.n_selected == best + 1 >= first.n_selected
    assert first.settings["folds"] == 5 and first.settings["seed"] == 3 and first.settings["cv_rule"] == "1se"
    other = fit(data, "y", XYZ, selection="cv", seed=4)
    assert [row["cv_mse"] for row in other.table] != cv
    assert set(TRUE) <= set(first.terms)
    # CV estimates the prediction error: at the selected size about the noise variance.
    assert first.statistics["cv_mse"] == pytest.approx(NOISE**2, rel=0.15)
    markdown = table_markdown(first)
    assert "CV-MSE" in markdown and "orthogonal-function model" in markdown


@pytest.mark.parametrize("kwargs, message", [
    ({"selection": "loo"}, "selection must be one of pse, cv"),
    ({"selection": "cv", "folds": 1}, "folds must be an integer >= 2"),
    ({"selection": "cv", "seed": -1}, "seed must be an integer >= 0"),
    ({"selection": "cv", "cv_rule": "2se"}, "cv_rule must be one of 1se, min"),
    ({"sigma": "residual", "k": 0.0}, "k must be a positive number"),
])
def test_bad_selection_options(kwargs, message):
    data = grid()
    data["y"] = polynomial(data)
    with pytest.raises(GanamInputError, match=re.escape(message)):
        fit(data, "y", XYZ, **kwargs)


# ----------------------------------------------------------------------------- held-out report
def test_holdout_report_matches_an_independent_split():
    data = grid()
    data["y"] = polynomial(data) + NOISE * np.random.default_rng(9).standard_normal(data["x1"].size)
    report = holdout_report(data, "y", XYZ, fraction=0.2, holdout_seed=1, sigma="residual")
    train, test = holdout_split(data["y"].size, 0.2, seed=1)
    assert report["n_test"] == test.size == round(0.2 * data["y"].size)
    assert np.intersect1d(train, test).size == 0 and train.size + test.size == data["y"].size
    training = {k: v[train] for k, v in data.items()}
    model = fit(training, "y", XYZ, sigma="residual")

    def design(index):
        return np.column_stack([np.prod([data[n][index] ** p for n, p in zip(XYZ, e)], axis=0)
                                for e in candidate_exponents(XYZ, 3)])

    coefficients = np.linalg.lstsq(design(train), training["y"], rcond=None)[0]
    test_matrix = design(test)
    rms_full = np.sqrt(np.mean((test_matrix @ coefficients - data["y"][test]) ** 2))
    rms_selected = np.sqrt(np.mean((model.predict({k: v[test] for k, v in data.items()}) - data["y"][test]) ** 2))
    assert report["rms_full"] == pytest.approx(rms_full, rel=1e-9)
    assert report["rms_selected"] == pytest.approx(rms_selected, rel=1e-12)
    assert report["rms_selected"] < report["rms_full"]  # 8 true terms of 20: the selection helps
    kfold = holdout_report(data, "y", XYZ, holdout_folds=4, holdout_seed=1)
    assert kfold["n_test"] == data["y"].size and len(kfold["n_terms_selected"]) == 4
    with pytest.raises(GanamInputError, match="between 0 and 1"):
        holdout_report(data, "y", XYZ, fraction=1.0)
    with pytest.raises(GanamInputError, match="either a holdout fraction or a number of folds"):
        holdout_report(data, "y", XYZ)


# ----------------------------------------------------------------------------- QR and Gram-Schmidt
def test_blocked_householder_factor_equals_numpy_qr():
    rng = np.random.default_rng(1)
    m = 3 * QR_BLOCK_POINTS + 17
    rows = monomial_rows(rng.uniform(-1, 1, (3, m)), candidate_exponents(XYZ, 3))
    y = rng.standard_normal(m)
    ours = triangular_factor(rows, y)
    reference = np.linalg.qr(np.column_stack([rows.T, y]), mode="r")
    assert np.allclose(np.abs(ours), np.abs(reference), rtol=0, atol=1e-12 * np.abs(reference).max())
    assert np.allclose(ours.T @ ours, reference.T @ reference, rtol=1e-12, atol=1e-9)
    assert np.array_equal(ours, np.triu(ours))


def test_oneshot_ranking_agrees_with_householder_and_gram_schmidt_at_1e5_points():
    """And the extra C_l terms of the one-shot ranking at 1e5 random points are not round-off."""
    data = vehicle_a_random_points(100_000, seed=5)
    inputs = ["alpha", "beta", "mach"]
    x = np.vstack([data[k] for k in inputs])
    low, high = x.min(axis=1), x.max(axis=1)
    z = (x - ((high + low) / 2)[:, None]) / ((high - low) / 2)[:, None]
    candidates = candidate_exponents(inputs, 3)
    rows = monomial_rows(z, candidates)
    y = data["Cl"]
    ranked = oneshot_ranking(rows, y, track=False)
    r = np.linalg.qr(np.column_stack([rows.T, y]), mode="r")  # LAPACK Householder, one block
    derr_householder = r[:20, 20] ** 2
    assert ranked.order == np.argsort(-derr_householder, kind="stable").tolist()
    assert np.allclose(ranked.derr, derr_householder[ranked.order], rtol=1e-9, atol=1e-13 * y @ y)
    reference = gram_schmidt_ranking(rows.copy(), y, track=False)
    assert reference.order == ranked.order
    assert np.allclose(reference.derr, ranked.derr, rtol=1e-9, atol=1e-13 * y @ y)
    # The constant's DERR is m mean(y)^2 exactly: a sampling correlation of alpha^2 - beta^2 with
    # the earlier candidates, whose DERR is O(var(y)) at any m, as is Morelli's per-term bound.
    position = ranked.order.index(0)
    assert ranked.derr[position] == pytest.approx(y.size * y.mean() ** 2, rel=1e-9)
    model = fit(data, "Cl", inputs)
    noise_free = fit(dict(data, Cl=vehicle_a_random_points(100_000, seed=5, noise=False)["Cl"]), "Cl", inputs)
    paper = set(vehicle_a_model().models["Cl"].terms)
    extra = set(model.terms) - paper
    assert paper <= set(model.terms) and extra  # extra terms at this seed ...
    assert set(noise_free.terms) == set(model.terms)  # ... from the points, not from the noise
    greedy = fit(data, "Cl", inputs, ranking="greedy")
    assert set(greedy.terms) == paper  # greedy re-orthogonalizes after each pick
    # The extra terms carry almost nothing: both models agree to a small part of the noise.
    difference = model.predict(data) - greedy.predict(data)
    assert np.sqrt(np.mean(difference**2)) < 0.2 * 2e-4


# ----------------------------------------------------------------------------- candidate lists
def test_explicit_candidate_list_is_an_input():
    data = grid()
    data["y"] = polynomial(data) + 1e-3 * np.random.default_rng(0).standard_normal(data["x1"].size)
    kept = [term_name(e, XYZ) for e in candidate_exponents(XYZ, 3) if term_name(e, XYZ) != "x1*x2"]
    explicit = fit(data, "y", XYZ, candidates=kept)
    excluded = fit(data, "y", XYZ, exclude=["x1*x2"])
    assert explicit.terms == excluded.terms and np.allclose(explicit.coefficients, excluded.coefficients)
    assert explicit.settings["candidates"] == kept
    with pytest.raises(GanamInputError, match="given twice"):
        fit(data, "y", XYZ, candidates=["x1", "x1"])
    with pytest.raises(GanamInputError, match="unknown variable 'x9'"):
        fit(data, "y", XYZ, candidates=["x1", "x9"])


def test_cached_candidate_sets_keep_their_checks():
    assert len(candidate_exponents(XYZ, 3)) == 20
    for bad in (True, 3.0):
        with pytest.raises(GanamInputError, match="max_order must be an integer"):
            candidate_exponents(XYZ, bad)
    with pytest.raises(GanamInputError, match=r"max_degree\['x1'\] must be an integer"):
        candidate_exponents(XYZ, 3, max_degree={"x1": True})


# ----------------------------------------------------------------------------- README example
def test_the_manual_python_example_runs_as_written(monkeypatch):
    readme = (ROOT / "docs" / "manual" / "fit.md").read_text()
    blocks = [b for b in re.findall(r"```python\n(.*?)```", readme, flags=re.S) if "load_database" in b]
    assert blocks, "the manual shows a ganam.fit example with load_database"
    monkeypatch.chdir(ROOT)
    namespace = {}
    exec(compile(blocks[0], "docs/manual/fit.md", "exec"), namespace)
    model = namespace["model"]
    assert set(model.terms) == set(vehicle_a_model().models["CN"].terms)


def test_load_database_reads_comments_and_degrees():
    data = load_database(ROOT / "examples" / "vehicle_a_synthetic_aero.csv")
    assert {"alpha", "beta", "mach", "CN"} <= set(data) and "alpha_deg" not in data
    assert np.max(np.abs(data["alpha"])) == pytest.approx(np.radians(6.0))
    assert data["mach"].size == 1458


def test_table_says_which_model_its_mse_belongs_to():
    data = grid()
    data["y"] = polynomial(data) + NOISE * np.random.default_rng(12).standard_normal(data["x1"].size)
    model = fit(data, "y", XYZ, exclude=["x3^3"])  # the refit of the selected monomials differs from the table model
    text = table_markdown(model)
    assert "of the orthogonal-function model of the first N ranked functions" in text
    residual_mse = np.mean((model.predict(data) - data["y"]) ** 2)
    assert model.statistics["residual_mse"] == pytest.approx(residual_mse, rel=1e-12)
    assert (f"Reported model (least-squares refit of the selected monomials): residual MSE "
            f"{model.statistics['residual_mse']:.6g}") in text
    assert f"(table MSE at n = {model.n_selected}: {model.statistics['mse']:.6g})" in text


def test_cv_standard_errors_are_those_of_the_pointwise_squared_errors():
    rng = np.random.default_rng(4)
    basis = rng.standard_normal((4, 200))
    y = basis[1] + 0.3 * rng.standard_normal(200)
    folds = kfold_indices(200, 5, seed=0)
    mean, se = nested_least_squares_cv(basis, y, test_sets=folds, standard_errors=True)
    for n in range(1, 5):
        errors = np.empty(200)
        for test in folds:
            train = np.setdiff1d(np.arange(200), test)
            c = np.linalg.lstsq(basis[:n, train].T, y[train], rcond=None)[0]
            errors[test] = (basis[:n, test].T @ c - y[test]) ** 2
        assert mean[n - 1] == pytest.approx(errors.mean(), rel=1e-10)
        assert se[n - 1] == pytest.approx(errors.std() / np.sqrt(200), rel=1e-8)
