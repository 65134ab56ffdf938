"""GANAM against the paper: Tables 1-7 arithmetic, the synthetic vehicle A database, the F-16 tables."""

import csv
from pathlib import Path

import numpy as np
import pytest

from flexvehicle.aero import MODEL_KEYS, vehicle_a_model
from flexvehicle.ganam import fit, selection_statistics, sigma0_squared
from flexvehicle.ganam.dataio import CsvTable, fit_columns
from flexvehicle.ganam.synthetic import NOISE_STD, PAPER_K, residual, vehicle_a_synthetic_database

ROOT = Path(__file__).resolve().parent.parent
INPUTS = ["alpha", "beta", "mach"]
M_PAPER = 1458

# The paper's k per table (SPEC section 5). Two are not exact in the paper: SPEC's k = 0.8 for C_X
# reproduces Table 1's OFP column to one unit of the last digit, k = 0.802 reproduces every row;
# Table 2 (motor off) states none, and only k = 0.9455 reproduces its OFP column.
K_OF_TABLE = {"CA_motor_on": 0.802, "CA_motor_off": 0.9455, "CY": 2.0, "CN": 2.0, "Cl": 50.0, "Cm": 10.0, "Cn": 10.0}
# Printing errors of the paper's tables: (model, n, column) whose printed value breaks the arithmetic.
KNOWN_TYPOS = {("CA_motor_off", 10, "mse"), ("CN", 6, "pse"), ("Cm", 9, "mse"), ("Cm", 10, "mse")}


@pytest.mark.parametrize("key", MODEL_KEYS)
def test_mean_square_sigma_with_the_papers_k_reproduces_the_table_arithmetic(key):
    table = vehicle_a_model().models[key].table
    assert len(table) == 10
    y_sum_squares = table[0]["j_hat"] + table[0]["err"]
    derr = np.diff([0.0] + [row["err"] for row in table])
    # sigma0^2 = y'y / m ("mean-square"), so OFP_1 = k (y'y / m) / m.
    sigma0 = sigma0_squared(np.full(M_PAPER, np.sqrt(y_sum_squares / M_PAPER)), "mean-square")
    assert sigma0 == pytest.approx(y_sum_squares / M_PAPER, rel=1e-12)
    ours = selection_statistics(derr, y_sum_squares, M_PAPER, K_OF_TABLE[key], sigma0)
    half_unit = 0.5e-6 + 1e-9  # the tables print 6 decimals
    for i, row in enumerate(table):
        for column in ("ofp", "mse", "pse"):
            if (key, row["n"], column) in KNOWN_TYPOS:
                assert abs(ours[column][i] - row[column]) > 1e-6  # really a typo
                continue
            tolerance = 3 * half_unit if column == "pse" else half_unit + 2 * half_unit / M_PAPER * 1e3
            assert ours[column][i] == pytest.approx(row[column], abs=tolerance), (key, row["n"], column)
        # J-hat + ERR = y'y holds in the printed tables to about 1e-8 relative.
        assert ours["j_hat"][i] == pytest.approx(row["j_hat"], abs=2e-6 + 2e-8 * y_sum_squares)


def test_specs_k_for_cx_reproduces_table_1_to_the_last_digit():
    table = vehicle_a_model().models["CA_motor_on"].table
    y_sum_squares = table[0]["j_hat"] + table[0]["err"]
    assert vehicle_a_model().models["CA_motor_on"].settings["k"] == 0.8
    ofp = selection_statistics(np.zeros(10), y_sum_squares, M_PAPER, 0.8, y_sum_squares / M_PAPER)["ofp"]
    assert np.allclose(ofp, [row["ofp"] for row in table], rtol=0, atol=1.5e-6)


def test_fit_ofp_with_mean_square_sigma():
    data = vehicle_a_synthetic_database()
    columns = {"alpha": np.radians(data["alpha_deg"]), "beta": np.radians(data["beta_deg"]), "mach": data["mach"]}
    model = fit({**columns, "CY": data["CY"]}, "CY", INPUTS, k=2.0, sigma="mean-square")
    y = data["CY"]
    assert model.table[0]["ofp"] == pytest.approx(2.0 * (y @ y / y.size) / y.size, rel=1e-13)


# ----------------------------------------------------------------------------- synthetic database
@pytest.fixture(scope="module")
def synthetic():
    data = vehicle_a_synthetic_database()
    columns = {"alpha": np.radians(data["alpha_deg"]), "beta": np.radians(data["beta_deg"]), "mach": data["mach"]}
    return data, {**columns, **{key: data[key] for key in MODEL_KEYS}}


def test_synthetic_database_shape_and_determinism(synthetic):
    data, _ = synthetic
    assert data["mach"].size == 9 * 9 * 18 == M_PAPER
    assert np.array_equal(np.unique(data["alpha_deg"]), np.linspace(-6, 6, 9))
    assert np.array_equal(np.unique(data["beta_deg"]), np.linspace(-6, 6, 9))
    assert np.allclose(np.unique(data["mach"]), np.linspace(1.5, 4.9, 18))
    again = vehicle_a_synthetic_database()
    assert all(np.array_equal(data[key], again[key]) for key in data)
    other_seed = vehicle_a_synthetic_database(seed=1)
    assert not np.array_equal(data["CN"], other_seed["CN"])
    clean = vehicle_a_synthetic_database(noise=False)
    noise = data["CN"] - clean["CN"]
    assert np.std(noise) == pytest.approx(NOISE_STD["CN"], rel=0.1)
    assert np.array_equal(data["CA"], data["CA_motor_off"])


def test_synthetic_residuals_keep_the_cruciform_symmetry():
    rng = np.random.default_rng(0)
    a, b, m = rng.uniform(-0.1, 0.1, 30), rng.uniform(-0.1, 0.1, 30), rng.uniform(1.5, 4.9, 30)
    assert np.allclose(residual("CN", a, b, m), -residual("CY", b, a, m))
    assert np.allclose(residual("Cn", a, b, m), -residual("Cm", b, a, m))
    assert np.allclose(residual("Cl", a, b, m), -residual("Cl", b, a, m))


def test_example_csv_is_the_generators_output():
    table = CsvTable(ROOT / "examples" / "vehicle_a_synthetic_aero.csv")
    with open(ROOT / "examples" / "vehicle_a_synthetic_aero.csv") as handle:
        assert "SYNTHETIC" in handle.readline()
    data = vehicle_a_synthetic_database()
    for name in table.names:
        assert np.allclose(table.column(name), data[name], rtol=1e-9, atol=1e-12), name


@pytest.mark.parametrize("key", MODEL_KEYS)
def test_fitting_the_synthetic_database_recovers_the_papers_terms(synthetic, key):
    _, columns = synthetic
    model = fit(columns, key, INPUTS)  # defaults: sigma0^2 = variance, k = 1, one-shot, refit
    published = vehicle_a_model().models[key]
    assert set(model.terms) == set(published.terms)
    truth = published.predict(columns)
    deviation = np.max(np.abs(model.predict(columns) - truth))
    # The fit differs from the paper's model by no more than the documented residual does.
    assert deviation <= np.max(np.abs(residual(key, columns["alpha"], columns["beta"], columns["mach"]))) + 4 * NOISE_STD[key]
    if not key.startswith("CA"):
        for term, value in zip(published.terms, published.coefficients):
            assert model.coefficient_of(term) == pytest.approx(value, rel=0.01), term


@pytest.mark.parametrize("key", ["CY", "CN", "Cl", "Cm", "Cn"])
def test_the_papers_settings_recover_the_papers_terms_too(synthetic, key):
    _, columns = synthetic
    model = fit(columns, key, INPUTS, k=PAPER_K[key], sigma="mean-square")
    assert set(model.terms) == set(vehicle_a_model().models[key].terms)


def test_synthetic_pitch_and_yaw_fits_are_mirrors(synthetic):
    _, columns = synthetic
    cm = fit(columns, "Cm", INPUTS)
    cn = fit(columns, "Cn", INPUTS)
    mirrored = cm.mirror(response="Cn")
    for term in cn.terms:
        assert mirrored.coefficient_of(term) == pytest.approx(cn.coefficient_of(term), rel=2e-3, abs=0.05)


# ----------------------------------------------------------------------------- F-16
@pytest.mark.parametrize("name, response", [("cx_alpha_elevator.csv", "CX"), ("cm_alpha_elevator.csv", "Cm")])
def test_f16_fit_gives_a_sensible_model(name, response):
    table = CsvTable(ROOT / "examples" / "f16" / name)
    data, inputs, _ = fit_columns(table, ["alpha_deg", "elevator_deg"], [response])
    assert inputs == ["alpha", "elevator"] and len(table) == 60
    model = fit(data, response, inputs)
    y = data[response]
    fitted = model.predict(data)
    assert model.statistics["r_squared"] > 0.9
    assert np.max(np.abs(fitted - y)) < 0.1  # the table's values span about 0.3 (CX) and 0.6 (Cm)
    grid_alpha = np.radians(np.linspace(-10, 45, 56))
    if response == "Cm":
        # Elevator power: trailing edge down (positive) pitches the nose down everywhere.
        for elevator_deg in (-20, 0, 20):
            slope = model.gradient({"alpha": grid_alpha, "elevator": np.radians(elevator_deg)})[:, 1]
            assert np.all(slope < 0)
    else:
        # CX grows with alpha at small angles (the lift vector tilts forward), as in the table.
        slope = model.gradient({"alpha": np.radians(np.linspace(-5, 15, 11)), "elevator": 0.0})[:, 0]
        assert np.all(slope > 0)


def test_f16_csv_source_is_noted():
    readme = (ROOT / "examples" / "f16" / "README.md").read_text()
    assert "NASA TP-1538" in readme and "Stevens" in readme
    with open(ROOT / "examples" / "f16" / "cx_alpha_elevator.csv") as handle:
        assert next(csv.reader(handle)) == ["alpha_deg", "elevator_deg", "CX"]
