"""GanamModel: evaluation, gradient, equation, JSON round trip, mirror, malformed files."""

import json
import re

import numpy as np
import pytest

from flexvehicle.aero import MODEL_KEYS, vehicle_a_model
from flexvehicle.ganam import GanamInputError, GanamModel, fit
from flexvehicle.ganam.report import table_markdown, write_table_csv

INPUTS = ["alpha", "beta", "mach"]


def paper(key):
    return vehicle_a_model().models[key]


def test_predict_is_the_printed_polynomial():
    rng = np.random.default_rng(0)
    a, b, m = rng.uniform(-0.1, 0.1, 50), rng.uniform(-0.1, 0.1, 50), rng.uniform(1.5, 4.9, 50)
    cy = paper("CY").predict({"alpha": a, "beta": b, "mach": m})
    assert np.allclose(cy, -17.3014 * b + 1.1288 * a + 1.1980 * b * m, rtol=0, atol=1e-14)  # eq. (79)
    ca = paper("CA_motor_on").predict(np.column_stack([a, b, m]))  # array form, inputs in order
    assert np.allclose(ca, 0.2650 + 0.0402 * m + 0.0032 * m**3 - 0.0285 * m**2, rtol=0, atol=1e-14)  # eq. (77)
    assert isinstance(paper("Cl").predict({"alpha": 0.05, "beta": 0.02, "mach": 3.0}), float)
    assert paper("Cl").predict({"alpha": 0.05, "beta": 0.02, "mach": 3.0}) == pytest.approx(5.6289 * (0.05**2 - 0.02**2))


def test_gradient_matches_finite_differences():
    rng = np.random.default_rng(1)
    point = {"alpha": rng.uniform(-0.1, 0.1, 7), "beta": rng.uniform(-0.1, 0.1, 7), "mach": rng.uniform(1.5, 4.9, 7)}
    data = {"alpha": point["alpha"], "beta": point["beta"], "mach": point["mach"]}
    data["y"] = 0.0
    for key in MODEL_KEYS:
        model = paper(key)
        gradient = model.gradient(point)
        assert gradient.shape == (7, 3)
        for i, name in enumerate(INPUTS):
            step = 1e-6
            up = dict(point, **{name: point[name] + step})
            down = dict(point, **{name: point[name] - step})
            numeric = (model.predict(up) - model.predict(down)) / (2 * step)
            assert np.allclose(gradient[:, i], numeric, rtol=1e-6, atol=1e-7), (key, name)
    # Cm: dCm/dalpha = -105.8426 + 23.52 M (eq. 82)
    assert paper("Cm").gradient({"alpha": 0.0, "beta": 0.0, "mach": 3.3})[0] == pytest.approx(-105.8426 + 23.52 * 3.3)


def test_equation_text():
    assert paper("CA_motor_on").equation() == "CA_motor_on = 0.2650 + 0.0402 mach + 0.0032 mach^3 - 0.0285 mach^2"
    assert paper("CN").equation() == "CN = 17.3014 alpha - 1.1980 alpha*mach - 1.1288 beta"
    assert paper("Cm").equation(digits=2) == "Cm = -105.84 alpha + 23.52 alpha*mach + 13.29 beta"


@pytest.mark.parametrize("key", MODEL_KEYS)
def test_paper_models_round_trip_through_json(tmp_path, key):
    model = paper(key)
    path = tmp_path / f"{key}.json"
    model.to_json(path)
    content = json.loads(path.read_text())
    assert content["format"] == "flexvehicle.ganam-model" and content["version"] == 1
    assert [i["name"] for i in content["inputs"]] == INPUTS and content["inputs"][0]["unit"] == "rad"
    assert content["inputs"][2]["min"] == 1.5 and content["inputs"][2]["max"] == 4.9
    again = GanamModel.from_json(path)
    assert again.terms == model.terms and again.exponents == model.exponents
    assert np.array_equal(again.coefficients, model.coefficients)
    assert again.table == model.table and again.n_selected == model.n_selected
    assert again.ranges == model.ranges and again.units == model.units
    assert again.statistics == model.statistics and again.settings == model.settings
    assert again.equation() == model.equation()


def test_fitted_model_round_trips_with_its_statistics(tmp_path):
    rng = np.random.default_rng(4)
    data = {"alpha": rng.uniform(-0.1, 0.1, 500), "beta": rng.uniform(-0.1, 0.1, 500), "mach": rng.uniform(1.5, 4.9, 500)}
    data["CN"] = paper("CN").predict(data) + 1e-3 * rng.standard_normal(500)
    model = fit(data, "CN", INPUTS, units={"alpha": "rad", "beta": "rad", "mach": "1"})
    model.to_json(tmp_path / "cn.json")
    again = GanamModel.from_json(tmp_path / "cn.json")
    assert np.allclose(again.predict(data), model.predict(data), rtol=0, atol=0)
    assert again.statistics["m"] == 500 and again.statistics["pse"] == model.statistics["pse"]
    assert again.ranges["mach"] == (float(data["mach"].min()), float(data["mach"].max()))
    assert again.settings["sigma"] == "variance" and again.settings["n_candidates"] == 20


def test_mirror_gives_the_papers_cn_from_cy_and_cn_from_cm():
    cn = paper("CY").mirror(("alpha", "beta"), sign=-1.0, response="CN")
    assert sorted(zip(cn.terms, cn.coefficients)) == sorted(zip(paper("CN").terms, paper("CN").coefficients))
    yaw = paper("Cm").mirror(response="Cn")
    assert sorted(zip(yaw.terms, yaw.coefficients)) == sorted(zip(paper("Cn").terms, paper("Cn").coefficients))
    assert [row["term"] for row in yaw.table[:3]] == ["beta", "beta*mach", "alpha"]  # paper Table 7's order
    rng = np.random.default_rng(2)
    a, b, m = rng.uniform(-0.1, 0.1, 20), rng.uniform(-0.1, 0.1, 20), rng.uniform(1.5, 4.9, 20)
    mirrored = cn.predict({"alpha": a, "beta": b, "mach": m})
    assert np.allclose(mirrored, -paper("CY").predict({"alpha": b, "beta": a, "mach": m}), atol=1e-14)
    twice = paper("CY").mirror().mirror()
    assert twice.terms == paper("CY").terms and np.array_equal(twice.coefficients, paper("CY").coefficients)
    with pytest.raises(GanamInputError, match="'gamma' is not an input"):
        paper("CY").mirror(("alpha", "gamma"))


def test_report_table_markdown_and_csv(tmp_path):
    model = paper("CY")
    text = table_markdown(model, rows=5)
    assert "| N | Term | MSE | OFP | PSE | J-hat | ERR |" in text
    assert "| **3** | **`beta*mach`** | **0.024507** | **0.005821** | **0.030329** |" in text
    assert text.count("\n| ") == 7  # heading, separator and 5 rows
    write_table_csv(model, tmp_path / "cy.csv")
    lines = (tmp_path / "cy.csv").read_text().splitlines()
    assert lines[0] == "n,term,mse,ofp,pse,j_hat,err" and len(lines) == 11
    assert lines[1].split(",")[:3] == ["1", "beta", "0.053009"]


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda c: c.pop("terms"), "missing key 'terms'"),
        (lambda c: c["coefficients"].append(1.0), "3 terms but 4 coefficients"),
        (lambda c: c["terms"].__setitem__(0, [0, 1]), "terms[0] = [0, 1] must be 3 non-negative integers"),
        (lambda c: c["terms"].__setitem__(0, [0, -1, 0]), "must be 3 non-negative integers"),
        (lambda c: c["coefficients"].__setitem__(1, "big"), "coefficients[1] = 'big' is not a finite number"),
        (lambda c: c.update(format="something-else"), "format (a string of 14 characters) is not 'flexvehicle.ganam-model'"),
        (lambda c: c.update(version=7), "unsupported version 7"),
        (lambda c: c["inputs"][0].pop("max"), "inputs[0] (alpha): 'min' and 'max' must both be numbers"),
    ],
)
def test_malformed_model_file_names_file_and_problem(tmp_path, edit, message):
    content = paper("CY").to_dict()
    edit(content)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(content))
    with pytest.raises(GanamInputError, match=re.escape(message)) as info:
        GanamModel.from_json(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_unreadable_model_files(tmp_path):
    with pytest.raises(GanamInputError, match="no such file"):
        GanamModel.from_json(tmp_path / "absent.json")
    (tmp_path / "broken.json").write_text('{"format": ')
    with pytest.raises(GanamInputError, match=r"broken.json: not valid JSON \(line 1"):
        GanamModel.from_json(tmp_path / "broken.json")
