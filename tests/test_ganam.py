"""GANAM fitter: candidates, Gram-Schmidt, ranking, PSE selection, coefficients, bad input."""

import re

import numpy as np
import pytest

from flexvehicle.errors import InputError
from flexvehicle.ganam import GanamInputError, candidate_exponents, fit, parse_term, term_name
from flexvehicle.ganam.candidates import is_down_closed, monomial_rows
from flexvehicle.ganam.orthogonal import CHUNK_POINTS, modified_gram_schmidt

INPUTS = ["alpha", "beta", "mach"]


def grid_data(seed=3, noise=1e-3):
    """Vehicle A's 9 x 9 x 18 grid (radians) with a known cubic response plus small noise."""
    alpha, beta, mach = (
        g.ravel()
        for g in np.meshgrid(np.radians(np.linspace(-6, 6, 9)), np.radians(np.linspace(-6, 6, 9)),
                             np.linspace(1.5, 4.9, 18), indexing="ij")
    )
    rng = np.random.default_rng(seed)
    return {"alpha": alpha, "beta": beta, "mach": mach}, rng.standard_normal(alpha.size) * noise


# Known cubic polynomial in three variables (term -> coefficient), on a 9 x 9 x 18 factorial grid
# of symmetric levels in [-1, 1]. It holds, with each odd power, the lower power of the same parity
# (x3 with x3^3), as one-shot ranking in candidate order needs for a term-for-term recovery.
TRUE_CUBIC = {"1": 0.5, "x1": 1.2, "x3": 0.7, "x2^2": -0.3, "x1*x2": 0.4, "x2*x3": -0.8, "x1^2*x3": 0.6, "x3^3": 0.9}
XYZ = ["x1", "x2", "x3"]


def cubic_data(noise=1e-3, seed=11):
    x1, x2, x3 = (
        g.ravel()
        for g in np.meshgrid(np.linspace(-1, 1, 9), np.linspace(-1, 1, 9), np.linspace(-1, 1, 18), indexing="ij")
    )
    data = {"x1": x1, "x2": x2, "x3": x3}
    y = np.zeros(x1.size)
    for term, value in TRUE_CUBIC.items():
        e = parse_term(term, XYZ)
        y += value * x1 ** e[0] * x2 ** e[1] * x3 ** e[2]
    data["y"] = y + noise * np.random.default_rng(seed).standard_normal(x1.size)
    return data


# ----------------------------------------------------------------------------- candidates
def test_candidate_order_is_graded_lexicographic():
    order2 = [term_name(e, INPUTS) for e in candidate_exponents(INPUTS, 2)]
    assert order2 == ["1", "alpha", "beta", "mach", "alpha^2", "alpha*beta", "alpha*mach", "beta^2", "beta*mach", "mach^2"]
    order3 = candidate_exponents(INPUTS, 3)
    assert len(order3) == 20  # SPEC section 5
    assert [term_name(e, INPUTS) for e in order3[10:]] == [
        "alpha^3", "alpha^2*beta", "alpha^2*mach", "alpha*beta^2", "alpha*beta*mach",
        "alpha*mach^2", "beta^3", "beta^2*mach", "beta*mach^2", "mach^3",
    ]
    assert len(candidate_exponents(INPUTS, 5)) == 56
    assert is_down_closed(order3)


def test_per_variable_degree_include_exclude():
    limited = [term_name(e, INPUTS) for e in candidate_exponents(INPUTS, 3, max_degree={"mach": 1})]
    assert "mach^2" not in limited and "alpha*mach^2" not in limited and "alpha^2*mach" in limited
    assert len(limited) == 20 - 4  # mach^2, mach^3, alpha*mach^2, beta*mach^2
    edited = candidate_exponents(INPUTS, 2, include=["alpha^5", "mach*alpha^4"], exclude=["alpha*beta"])
    names = [term_name(e, INPUTS) for e in edited]
    assert names[-2:] == ["alpha^5", "alpha^4*mach"] and "alpha*beta" not in names and len(names) == 11
    assert not is_down_closed(edited)


def test_term_names_round_trip_and_parse_errors():
    for e in candidate_exponents(INPUTS, 4):
        assert parse_term(term_name(e, INPUTS), INPUTS) == e
    assert parse_term("mach*alpha*alpha", INPUTS) == (2, 0, 1)
    with pytest.raises(GanamInputError, match="did you mean 'alpha'"):
        parse_term("alpah^2", INPUTS)
    with pytest.raises(GanamInputError, match="bad factor"):
        parse_term("alpha^^2", INPUTS)


# ----------------------------------------------------------------------------- orthogonality
@pytest.mark.parametrize("m", [500, 3 * CHUNK_POINTS + 17])
def test_gram_schmidt_functions_are_orthogonal_and_span_the_candidates(m):
    rng = np.random.default_rng(m)
    x = np.vstack([rng.uniform(-1, 1, m), rng.uniform(-1, 1, m), rng.uniform(0.3, 1.0, m)])
    candidates = candidate_exponents(INPUTS, 3)
    original = monomial_rows(x, candidates)
    rows = original.copy()
    transform, norms_squared, dependent = modified_gram_schmidt(rows)
    assert not dependent.any()
    unit = rows / np.sqrt(norms_squared)[:, None]
    assert np.max(np.abs(unit @ unit.T - np.eye(len(candidates)))) < 1e-13
    # P = A X with A unit lower triangular (eq. 58): p_j = x_j - sum_{k<j} r_kj p_k.
    assert np.allclose(transform @ original, rows, atol=1e-10 * np.abs(original).max())
    assert np.allclose(np.diag(transform), 1.0) and np.allclose(np.triu(transform, 1), 0.0)
    # eq. (57): p_1 = x_1
    assert np.array_equal(rows[0], original[0])


def test_oneshot_ranking_equals_numpy_qr():
    data, noise = grid_data()
    data["y"] = 17.3 * data["alpha"] - 1.2 * data["alpha"] * data["mach"] - 1.13 * data["beta"] + 0.5 * data["alpha"] ** 3 + noise
    model = fit(data, "y", INPUTS)
    candidates = candidate_exponents(INPUTS, 3)
    matrix = monomial_rows(np.vstack([data[k] for k in INPUTS]), candidates).T
    q, _ = np.linalg.qr(matrix)
    derr_qr = (q.T @ data["y"]) ** 2  # (p'y)^2 / p'p with p = q r_jj
    expected_order = [term_name(candidates[j], INPUTS) for j in np.argsort(-derr_qr, kind="stable")]
    assert [row["term"] for row in model.table] == expected_order
    increments = np.diff([0.0] + [row["err"] for row in model.table])
    assert np.allclose(increments, np.sort(derr_qr)[::-1], rtol=1e-8, atol=1e-12 * derr_qr.max())


# ----------------------------------------------------------------------------- invariants
@pytest.mark.parametrize("ranking", ["oneshot", "greedy"])
@pytest.mark.parametrize("sigma", ["variance", "mean-square"])
def test_table_invariants(ranking, sigma):
    data, noise = grid_data()
    data["y"] = 0.3 + 0.04 * data["mach"] - 0.03 * data["mach"] ** 2 + 2.0 * data["alpha"] ** 2 + 0.01 * noise
    model = fit(data, "y", INPUTS, ranking=ranking, sigma=sigma, k=2.0)
    y = data["y"]
    m = y.size
    table = model.table
    assert len(table) == 20 and [row["n"] for row in table] == list(range(1, 21))
    for row in table:
        assert row["j_hat"] + row["err"] == pytest.approx(y @ y, rel=1e-13)  # J-hat + ERR = y'y
        assert row["ofp"] == pytest.approx(row["n"] * table[0]["ofp"], rel=1e-13)  # OFP_n = n OFP_1
        assert row["pse"] == pytest.approx(row["mse"] + row["ofp"], rel=1e-13)
        assert row["mse"] == pytest.approx(row["j_hat"] / m, rel=1e-13)
    sigma0 = np.var(y) if sigma == "variance" else np.mean(y * y)
    assert table[0]["ofp"] == pytest.approx(2.0 * sigma0 / m, rel=1e-13)
    pse = [row["pse"] for row in table]
    assert model.n_selected == int(np.argmin(pse)) + 1  # the chosen n is the global PSE argmin
    assert model.statistics["pse"] == min(pse)
    errs = [row["err"] for row in table]
    assert np.all(np.diff(errs) >= -1e-12 * errs[-1])  # ERR never decreases
    if ranking == "oneshot":
        assert np.all(np.diff(np.diff([0.0] + errs)) <= 1e-12 * errs[-1])  # DERR descending


# ----------------------------------------------------------------------------- recovery
@pytest.mark.parametrize("ranking", ["oneshot", "greedy"])
@pytest.mark.parametrize("coefficients", ["refit", "exact"])
def test_known_cubic_recovered_term_for_term(ranking, coefficients):
    data = cubic_data()
    model = fit(data, "y", XYZ, ranking=ranking, coefficients=coefficients)
    assert set(model.terms[: model.n_selected]) == set(TRUE_CUBIC)
    # Stated tolerance: every coefficient within 0.005 of the true value at noise 1e-3 (standard
    # errors are about 1e-4); in exact mode the further monomials are below 0.005 too.
    for term, value in TRUE_CUBIC.items():
        assert model.coefficient_of(term) == pytest.approx(value, abs=5e-3), term
    for term in model.terms:
        if term not in TRUE_CUBIC:
            assert abs(model.coefficient_of(term)) < 5e-3, term
    residual = data["y"] - model.predict(data)
    assert np.sqrt(np.mean(residual**2)) < 1.1e-3


def test_exact_coefficients_reproduce_the_table_mse_and_greedy_exact_equals_refit():
    rng = np.random.default_rng(2)
    data = {"x1": rng.uniform(-1, 1, 800), "x2": rng.uniform(-1, 1, 800), "x3": rng.uniform(1.5, 4.9, 800)}
    data["y"] = (1.0 + data["x1"] * data["x3"] - 0.2 * data["x3"] ** 2 + 0.3 * np.sin(2.0 * data["x1"] * data["x2"])
                 + 0.02 * rng.standard_normal(800))
    exact = fit(data, "y", XYZ, coefficients="exact")
    residual = data["y"] - exact.predict(data)
    assert np.mean(residual**2) == pytest.approx(exact.table[exact.n_selected - 1]["mse"], rel=1e-9)
    assert len(exact.terms) > exact.n_selected  # the exact mapping holds further monomials
    greedy_exact = fit(data, "y", XYZ, ranking="greedy", coefficients="exact")
    greedy_refit = fit(data, "y", XYZ, ranking="greedy", coefficients="refit")
    assert greedy_exact.terms == greedy_refit.terms  # the greedy functions span the selected terms only
    assert np.allclose(greedy_exact.coefficients, greedy_refit.coefficients, rtol=1e-9, atol=1e-10)


def test_results_are_in_the_original_variables_whatever_their_scale():
    data = cubic_data()
    model = fit(data, "y", XYZ)
    scaled = dict(data, x1=np.degrees(data["x1"]), x3=data["x3"] * 1000.0)
    other = fit(scaled, "y", XYZ)
    assert other.terms == model.terms
    assert np.allclose(other.predict(scaled), model.predict(data), atol=1e-9)
    assert other.coefficient_of("x1^2*x3") == pytest.approx(model.coefficient_of("x1^2*x3") / np.degrees(1.0) ** 2 / 1e3, rel=1e-9)
    assert [row["err"] for row in other.table] == pytest.approx([row["err"] for row in model.table], rel=1e-9)
    # A shift (e.g. Mach 1.5..4.9 instead of -1..1) leaves the one-shot ranking and its statistics unchanged.
    shifted = fit(dict(data, x3=data["x3"] + 3.2), "y", XYZ)
    assert [row["term"] for row in shifted.table] == [row["term"] for row in model.table]
    assert [row["err"] for row in shifted.table] == pytest.approx([row["err"] for row in model.table], rel=1e-9)


def test_dependent_candidates_are_reported_and_skipped():
    rng = np.random.default_rng(5)
    m = 400
    switch = rng.integers(0, 2, m).astype(float)  # a 0/1 variable: s^2 = s^3 = s
    x = rng.uniform(-1, 1, m)
    data = {"x": x, "s": switch, "y": 1.0 + 2.0 * x + 0.5 * switch - 0.7 * x * switch + 1e-3 * rng.standard_normal(m)}
    for ranking in ("oneshot", "greedy"):
        model = fit(data, "y", ["x", "s"], ranking=ranking)
        assert {"s^2", "s^3", "x*s^2"} <= set(model.dependent)
        assert len(model.table) + len(model.dependent) == 10
        assert all(np.isfinite(row["pse"]) for row in model.table)
        assert set(model.terms) == {"1", "x", "s", "x*s"}
        assert model.coefficient_of("x*s") == pytest.approx(-0.7, abs=1e-3)


def test_per_variable_degree_and_n_terms_in_fit():
    data = cubic_data()
    model = fit(data, "y", XYZ, max_degree={"x3": 1})
    assert model.settings["n_candidates"] == 16 and "x3^3" not in [row["term"] for row in model.table]
    two = fit(data, "y", XYZ, n_terms=2)
    assert two.n_selected == 2 and two.terms == [row["term"] for row in two.table[:2]]


def test_dataframe_input():
    pandas = pytest.importorskip("pandas")
    data = cubic_data()
    frame = pandas.DataFrame(data)
    assert fit(frame, "y", XYZ).terms == fit(data, "y", XYZ).terms


# ----------------------------------------------------------------------------- bad input
N_POINTS = 9 * 9 * 18


@pytest.mark.parametrize(
    "change, kwargs, message",
    [
        (lambda d: d.pop("x2"), {}, "input column 'x2' not in the data"),
        (lambda d: None, {"response": "Y"}, "response column 'Y' not in the data (did you mean 'y'?)"),
        (lambda d: d.update(x3=["0.5"] * (N_POINTS - 1) + ["fast"]), {}, f"column 'x3': non-numeric value 'fast' at row {N_POINTS - 1}"),
        (lambda d: d["y"].__setitem__(17, np.nan), {}, "column 'y': 1 row(s) NaN or infinite (first: row 17"),
        (lambda d: d.update({k: v[:15] for k, v in d.items()}), {}, "15 data points are fewer than the 20 candidate terms"),
        (lambda d: d.update(y=np.full(N_POINTS, 0.25)), {}, "response 'y' is constant"),
        (lambda d: d.update(x3=np.full(N_POINTS, 3.0)), {}, "input 'x3' is constant"),
        (lambda d: None, {"max_order": 0}, "max_order must be >= 1"),
        (lambda d: None, {"k": -1.0}, "k must be a positive number"),
        (lambda d: None, {"sigma": "std"}, "sigma must be one of"),
        (lambda d: None, {"ranking": "stepwise"}, "ranking must be one of"),
        (lambda d: None, {"coefficients": "ols"}, "coefficients must be one of"),
        (lambda d: None, {"exclude": ["x1^4"]}, "exclude: term 'x1^4' is not a candidate"),
        (lambda d: None, {"include": ["x9"]}, "term 'x9': unknown variable 'x9'"),
        (lambda d: d.update(x2=d["x2"][:100]), {}, "column 'x2' has 100 rows"),
    ],
)
def test_bad_input_raises_one_line_input_error(change, kwargs, message):
    data = cubic_data()
    change(data)
    arguments = {"response": "y", "inputs": XYZ, **kwargs}
    with pytest.raises(GanamInputError, match=re.escape(message)) as info:
        fit(data, **arguments)
    assert isinstance(info.value, InputError) and isinstance(info.value, ValueError)
    assert "\n" not in str(info.value)
