"""Vehicle A's aerodynamic model set (the paper's eqs. 77-83) and the AeroModel contract."""

import json
import math
import re

import numpy as np
import pytest
from scipy.optimize import brentq

from flexvehicle.aero import MODEL_KEYS, AeroModel, vehicle_a_model, vehicle_a_model_path
from flexvehicle.errors import InputError


def printed(alpha, beta, mach, motor_on):
    """The paper's eqs. (77)-(83) typed from the paper (alpha, beta in radians)."""
    if motor_on:
        ca = 0.2650 + 0.0402 * mach + 0.0032 * mach**3 - 0.0285 * mach**2  # (77)
    else:
        ca = 0.3757 + 0.1323 * mach + 0.0087 * mach**3 - 0.0762 * mach**2  # (78)
    cy = -17.3014 * beta + 1.1288 * alpha + 1.1980 * beta * mach  # (79)
    cn = 17.3014 * alpha - 1.1980 * alpha * mach - 1.1288 * beta  # (80), the paper's C_Z
    cl = 5.6289 * alpha**2 - 5.6289 * beta**2  # (81)
    cm = -105.8426 * alpha + 23.5200 * alpha * mach + 13.2895 * beta  # (82)
    cn_yaw = 105.8426 * beta - 23.5200 * beta * mach - 13.2895 * alpha  # (83)
    return ca, cy, cn, cl, cm, cn_yaw


@pytest.mark.parametrize("motor_on", [True, False])
def test_coefficients_are_the_papers_equations(motor_on):
    aero = vehicle_a_model()
    rng = np.random.default_rng(7)
    for alpha, beta, mach in zip(rng.uniform(-0.1, 0.1, 40), rng.uniform(-0.1, 0.1, 40), rng.uniform(1.5, 4.9, 40)):
        values = aero.coefficients(float(alpha), float(beta), float(mach), motor_on)
        assert isinstance(values, tuple) and len(values) == 6 and all(isinstance(v, float) for v in values)
        assert np.allclose(values, printed(alpha, beta, mach, motor_on), rtol=1e-13, atol=1e-15)
    vector = aero.predict(rng.uniform(-0.1, 0.1, 5), 0.01, np.linspace(2, 4, 5), motor_on)
    assert vector.shape == (5, 6)


def test_motor_state_switches_only_the_axial_force():
    aero = vehicle_a_model()
    on, off = aero.coefficients(0.02, -0.01, 3.0, True), aero.coefficients(0.02, -0.01, 3.0, False)
    assert on[1:] == off[1:]
    assert on[0] == pytest.approx(0.2650 + 0.0402 * 3 + 0.0032 * 27 - 0.0285 * 9)
    assert off[0] == pytest.approx(0.3757 + 0.1323 * 3 + 0.0087 * 27 - 0.0762 * 9)


def test_derivatives_match_finite_differences():
    aero = vehicle_a_model()
    point = (0.03, -0.02, 3.1)
    for motor_on in (True, False):
        jacobian = aero.derivatives(*point, motor_on)
        assert jacobian.shape == (6, 3)
        for j in range(3):
            step = 1e-6
            up, down = list(point), list(point)
            up[j] += step
            down[j] -= step
            numeric = (np.array(aero.coefficients(*up, motor_on)) - np.array(aero.coefficients(*down, motor_on))) / (2 * step)
            assert np.allclose(jacobian[:, j], numeric, rtol=1e-7, atol=1e-7)


def test_lift_slope_and_static_margin_at_mach_3_3():
    cn_alpha, margin = vehicle_a_model().lift_slope_and_margin(3.3)
    assert cn_alpha == pytest.approx(13.348, abs=5e-4)  # SPEC section 6
    assert margin == pytest.approx(2.115, abs=5e-4)  # calibres
    jacobian = vehicle_a_model().derivatives(0.0, 0.0, 3.3, True)
    assert margin == pytest.approx(-jacobian[4, 0] / jacobian[2, 0], rel=1e-14)
    # The paper's rigid static margin "about 2.12 D" (section 4).
    assert round(margin, 2) == pytest.approx(2.11, abs=0.011)


def test_coupled_pitch_yaw_stiffness_vanishes_at_mach_3_935():
    aero = vehicle_a_model()

    def stiffness(mach):
        # Restoring moments per rotation: pitch theta -> alpha = theta; yaw psi -> beta = -psi.
        jac = aero.derivatives(0.0, 0.0, mach, False)
        cm_alpha, cm_beta, cn_alpha, cn_beta = jac[4, 0], jac[4, 1], jac[5, 0], jac[5, 1]
        return np.array([[-cm_alpha, cm_beta], [-cn_alpha, cn_beta]])

    matrix = stiffness(3.0)
    assert matrix[0, 1] == pytest.approx(13.2895) and matrix[1, 0] == pytest.approx(13.2895)
    assert matrix[0, 0] == pytest.approx(105.8426 - 23.52 * 3.0) and matrix[1, 1] == pytest.approx(matrix[0, 0])
    smallest = brentq(lambda mach: np.linalg.eigvalsh(stiffness(mach)).min(), 2.0, 4.9, xtol=1e-12)
    assert smallest == pytest.approx(3.935, abs=5e-4)  # k - c = 0 (SPEC section 6)
    assert smallest == pytest.approx((105.8426 - 13.2895) / 23.52, rel=1e-9)
    # Single-plane static margin vanishes later, at k = 0.
    zero_margin = brentq(lambda mach: aero.lift_slope_and_margin(mach)[1], 2.0, 4.9)
    assert zero_margin == pytest.approx(105.8426 / 23.52, rel=1e-9)


def test_model_set_round_trip(tmp_path):
    aero = vehicle_a_model()
    aero.to_json(tmp_path / "aero.json")
    content = json.loads((tmp_path / "aero.json").read_text())
    assert content["format"] == "flexvehicle.aero-model-set" and content["version"] == 1
    assert sorted(content["models"]) == sorted(MODEL_KEYS)
    again = AeroModel.from_json(tmp_path / "aero.json")
    for key in MODEL_KEYS:
        assert again.models[key].terms == aero.models[key].terms
        assert np.array_equal(again.models[key].coefficients, aero.models[key].coefficients)
    assert again.coefficients(0.01, 0.02, 2.5, True) == aero.coefficients(0.01, 0.02, 2.5, True)
    assert vehicle_a_model() is vehicle_a_model()  # cached
    assert vehicle_a_model_path().name == "aero_vehicle_a.json"
    ranges = aero.validity_ranges()
    assert ranges["alpha"] == pytest.approx((-math.radians(6), math.radians(6))) and ranges["mach"] == (1.5, 4.9)


def _edited(tmp_path, edit):
    content = json.loads(vehicle_a_model_path().read_text())
    edit(content)
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(content))
    return path


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda c: c["models"].pop("Cn"), "missing model(s) Cn"),
        (lambda c: c["models"].update(CX=c["models"]["CY"]), "unknown model(s) CX"),
        (lambda c: c.update(format="x"), "format (a string of 1 character) is not 'flexvehicle.aero-model-set'"),
        (lambda c: c.update(version=2), "unsupported version 2"),
        (lambda c: c["models"]["CY"]["inputs"][0].update(unit="deg"), "model CY: input 'alpha' has unit 'deg', expected 'rad'"),
        (lambda c: c["models"]["CY"]["inputs"][0].update(name="gamma"), "model CY: input 'gamma' is not one of alpha, beta, mach"),
        (lambda c: c["models"]["Cm"]["coefficients"].pop(), "model Cm: 3 terms but 2 coefficients"),
        (lambda c: c.pop("models"), "'models' must be an object"),
    ],
)
def test_malformed_model_set_names_file_and_problem(tmp_path, edit, message):
    path = _edited(tmp_path, edit)
    with pytest.raises(InputError, match=re.escape(message)) as info:
        AeroModel.from_json(path)
    assert str(path) in str(info.value) and "\n" not in str(info.value)


def test_unreadable_model_set(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        AeroModel.from_json(tmp_path / "none.json")
    (tmp_path / "bad.json").write_text("[1, 2,")
    with pytest.raises(InputError, match="not valid JSON"):
        AeroModel.from_json(tmp_path / "bad.json")
    (tmp_path / "list.json").write_text("[1, 2]")
    with pytest.raises(InputError, match="expected a JSON object"):
        AeroModel.from_json(tmp_path / "list.json")
