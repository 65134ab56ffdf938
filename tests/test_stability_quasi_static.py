"""Quasi-static stability of vehicle A against SPEC section 6's reference figures, the one-mode
closed form against the general solve, the static solve against model.rhs (a consistency
check of one model, not an independent one), and made-up models whose stiffness matrix has a
complex pair (Cm_beta Cn_alpha > 0)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexvehicle.dynamics import FlightInputs, ModelOptions, build_model
from flexvehicle.errors import InputError
from flexvehicle.stability import (
    analysis_options,
    effective_static_margin,
    one_mode_divergence,
    quasi_static_divergence,
    rigid_stability_lost_mach,
    static_derivatives,
)
from flexvehicle.stability.quasi_static import rigid_derivatives

MACH = 3.3


@pytest.fixture(scope="module")
def models():
    """Vehicle A with 1, 3 and 6 bending modes, analysis options without thrust."""
    return {n: build_model(None, None, analysis_options(ModelOptions(n_bending_modes=n))) for n in (1, 3, 6)}


def test_analysis_options_switch_the_axial_load_terms_with_the_thrust():
    off = analysis_options(ModelOptions(), 0.0)
    on = analysis_options(ModelOptions(), 9.0e4)
    assert (off.axial_force_follower, off.geometric_stiffness, off.gravity) == (False, False, False)
    assert (on.axial_force_follower, on.geometric_stiffness, on.gravity) == (True, True, False)
    with pytest.raises(InputError, match="thrust_n = -1"):
        analysis_options(ModelOptions(), -1.0)


def test_rigid_static_margin_and_stiffness_matrix_of_vehicle_a(models):
    rigid = static_derivatives(models[3], MACH, 0.0)
    k, c = 105.8426 - 23.52 * MACH, 13.2895  # SPEC section 6
    np.testing.assert_allclose(rigid.stiffness_matrix, [[k, c], [c, k]], rtol=1e-12)
    np.testing.assert_allclose(rigid.effective, rigid.rigid, rtol=0, atol=0)
    assert rigid.static_margin_pitch == pytest.approx(2.115, abs=5e-4)
    assert rigid.static_margin_yaw == pytest.approx(rigid.static_margin_pitch, rel=1e-12)
    assert rigid.coupled_stiffness == pytest.approx(k - c, rel=1e-12)


def test_rigid_vehicle_loses_coupled_static_stability_at_mach_3_935(models):
    aero = models[3].aero
    assert rigid_stability_lost_mach(aero, (1.5, 4.9)) == pytest.approx(3.935, abs=5e-4)
    # single plane: -Cm_alpha = 0 at M = 105.8426 / 23.52 = 4.5001
    assert rigid_stability_lost_mach(aero, (1.5, 4.9), coupled=False) == pytest.approx(105.8426 / 23.52, rel=1e-9)
    assert math.isnan(rigid_stability_lost_mach(aero, (1.5, 3.0)))


@pytest.mark.parametrize("n_modes, expected, tolerance", [(1, 1.061e6, 0.002), (3, 1.021e6, 0.002), (6, 1.013e6, 0.002)])
def test_coupled_quasi_static_divergence_matches_the_spec(models, n_modes, expected, tolerance):
    boundary = quasi_static_divergence(models[n_modes], MACH)
    assert boundary.mechanism == "vehicle"
    assert boundary.dynamic_pressure_pa == pytest.approx(expected, rel=tolerance)
    # the smallest eigenvalue of K_eff vanishes there, the combined alpha = beta direction
    at = static_derivatives(models[n_modes], MACH, boundary.dynamic_pressure_pa)
    assert abs(at.coupled_stiffness) < 1e-7
    direction = np.linalg.eig(at.stiffness_matrix)[1][:, np.argmin(np.linalg.eigvals(at.stiffness_matrix))]
    assert abs(direction[0]) == pytest.approx(abs(direction[1]), rel=1e-9)


def test_single_plane_divergence_is_where_the_effective_static_margin_vanishes(models):
    boundary = quasi_static_divergence(models[3], MACH, coupled=False)
    assert boundary.dynamic_pressure_pa == pytest.approx(2.02e6, rel=0.005)
    at = static_derivatives(models[3], MACH, boundary.dynamic_pressure_pa)
    assert abs(at.static_margin_pitch) < 1e-8
    assert abs(at.static_margin_yaw) < 1e-8
    assert at.cn_alpha > 0.0


def test_effective_static_margin_falls_with_dynamic_pressure(models):
    curves = effective_static_margin(models[3], MACH, np.linspace(0.0, 2.5e6, 11))
    assert curves["static_margin_pitch"][0] == pytest.approx(2.1147, abs=1e-4)
    assert np.all(np.diff(curves["static_margin_pitch"]) < 0.0)
    np.testing.assert_allclose(curves["static_margin_yaw"], curves["static_margin_pitch"], rtol=1e-10)
    # the coupled stiffness is the single-plane stiffness less the cross-derivative c
    np.testing.assert_allclose(curves["coupled_stiffness"], curves["pitch_stiffness"] - 13.2895, rtol=1e-10)


@pytest.mark.parametrize("thrust_n", [0.0, 9.0e4])
@pytest.mark.parametrize("coupled", [True, False])
def test_one_mode_closed_form_equals_the_general_solve(thrust_n, coupled):
    model = build_model(None, None, analysis_options(ModelOptions(n_bending_modes=1), thrust_n))
    general = quasi_static_divergence(model, MACH, thrust_n, coupled=coupled).dynamic_pressure_pa
    assert one_mode_divergence(model, MACH, thrust_n, coupled=coupled) == pytest.approx(general, rel=1e-9)


def test_one_mode_closed_form_without_thrust_is_the_papers_value(models):
    assert one_mode_divergence(models[3], MACH) == pytest.approx(1.061e6, rel=0.002)


def test_thrust_moves_the_quasi_static_divergence(models):
    thrusted = build_model(None, None, analysis_options(ModelOptions(n_bending_modes=3), 9.0e4))
    without = quasi_static_divergence(models[3], MACH).dynamic_pressure_pa
    with_thrust = quasi_static_divergence(thrusted, MACH, 9.0e4).dynamic_pressure_pa
    assert with_thrust < without  # follower thrust and compression soften the vehicle
    assert with_thrust == pytest.approx(without, rel=0.05)


def test_paper_diagonal_matrices_change_the_result_and_agree_with_one_mode():
    full = build_model(None, None, analysis_options(ModelOptions(n_bending_modes=3)))
    diagonal = full.with_options(paper_diagonal=True)
    q_full = quasi_static_divergence(full, MACH).dynamic_pressure_pa
    q_diagonal = quasi_static_divergence(diagonal, MACH).dynamic_pressure_pa
    assert abs(q_diagonal / q_full - 1.0) > 0.005
    one = build_model(None, None, analysis_options(ModelOptions(n_bending_modes=1)))
    assert quasi_static_divergence(one.with_options(paper_diagonal=True), MACH).dynamic_pressure_pa == pytest.approx(
        quasi_static_divergence(one, MACH).dynamic_pressure_pa, rel=1e-12)


@pytest.mark.parametrize("scale", [0.5, 2.0, 3.0])
def test_divergence_pressure_scales_with_the_stiffness_without_thrust(models, scale):
    scaled = build_model(None, None, analysis_options(ModelOptions(n_bending_modes=3, stiffness_scale=scale)))
    for coupled in (True, False):
        reference = quasi_static_divergence(models[3], MACH, coupled=coupled).dynamic_pressure_pa
        assert quasi_static_divergence(scaled, MACH, coupled=coupled).dynamic_pressure_pa == pytest.approx(
            scale * reference, rel=1e-8)


def test_unstable_rigid_vehicle_diverges_at_zero_pressure(models):
    boundary = quasi_static_divergence(models[3], 4.0)
    assert (boundary.dynamic_pressure_pa, boundary.mechanism) == (0.0, "rigid")


def test_effective_derivatives_agree_with_a_static_solve_through_the_models_own_rhs(models):
    """Consistency of two paths through the same model: the static solve of the term matrices
    against a static deformation found with model.rhs (finite differences), read in My and Mz.
    Not independent of the term matrices (the guard of the right-hand side itself is
    tests/test_dynamics_quadrature.py)."""
    model = models[3]
    layout = model.layout
    qbar = 0.8e6
    a = 340.2941077869353
    speed = MACH * a
    inputs = FlightInputs(0.0, False, 2.0 * qbar / speed**2, a)
    alpha = 1.0e-6

    def state(alpha_rad, beta_rad, elastic):
        x = np.zeros(layout.size)
        x[6] = 1.0
        x[3:6] = speed * np.array([math.cos(alpha_rad) * math.cos(beta_rad), math.sin(beta_rad),
                                   math.sin(alpha_rad) * math.cos(beta_rad)])
        x[13:] = elastic
        return x

    rows = np.r_[layout.zeta_dot, layout.eta_dot]   # elastic accelerations
    cols = np.r_[layout.zeta, layout.eta]          # elastic displacements
    for alpha_rad, beta_rad, column in ((alpha, 0.0, 0), (0.0, alpha, 1)):
        base = model.rhs(0.0, state(alpha_rad, beta_rad, 0.0), inputs)[rows]
        stiffness = np.zeros((len(rows), len(cols)))
        for k, col in enumerate(cols):
            elastic = np.zeros(layout.size - 13)
            elastic[col - 13] = 1e-6
            stiffness[:, k] = (model.rhs(0.0, state(alpha_rad, beta_rad, elastic), inputs)[rows] - base) / 1e-6
        deflection = np.zeros(layout.size - 13)
        deflection[cols - 13] = np.linalg.solve(stiffness, -base)
        derivative = model.rhs(0.0, state(alpha_rad, beta_rad, deflection), inputs)
        assert np.max(np.abs(derivative[rows])) < 1e-9 * np.max(np.abs(stiffness))
        qsd = qbar * model.reference_area_m2 * model.reference_length_m
        cm = derivative[11] * model.inertia_pitch_kg_m2 / qsd
        cn = derivative[12] * model.inertia_pitch_kg_m2 / qsd
        expected = static_derivatives(model, MACH, qbar).effective
        angle = alpha_rad or beta_rad
        assert cm / angle == pytest.approx(expected[2, column], rel=1e-5, abs=1e-5)
        assert cn / angle == pytest.approx(expected[3, column], rel=1e-5, abs=1e-5)


def test_rigid_derivatives_fall_back_to_central_differences(models):
    class CoefficientsOnly:
        def __init__(self, aero):
            self.aero = aero

        def coefficients(self, *args):
            return self.aero.coefficients(*args)

    analytic = rigid_derivatives(models[3].aero, MACH)
    numeric = rigid_derivatives(CoefficientsOnly(models[3].aero), MACH)
    np.testing.assert_allclose(numeric, analytic, rtol=1e-8, atol=1e-8)
    assert analytic[2, 1] == pytest.approx(13.2895) and analytic[3, 0] == pytest.approx(-13.2895)


def test_bad_arguments_are_input_errors(models):
    with pytest.raises(InputError, match="mach"):
        quasi_static_divergence(models[3], -1.0)
    with pytest.raises(InputError, match="dynamic_pressure_pa"):
        static_derivatives(models[3], MACH, float("nan"))
    with pytest.raises(InputError, match="mach_range"):
        rigid_stability_lost_mach(models[3].aero, (3.0, 2.0))


# ---------------------------------------------------------------------------------------------
# Made-up aerodynamic models with Cm_beta Cn_alpha > 0: K_eff need not be symmetric
# ---------------------------------------------------------------------------------------------
def made_up_aero(cm_beta, cn_alpha, yaw_factor=1.0):
    """Vehicle A's printed models with the cross-derivatives replaced and Cn's beta terms scaled."""
    from flexvehicle.aero import AeroModel, vehicle_a_model

    content = vehicle_a_model().to_dict()
    models = content["models"]
    for key, name, value in (("Cm", "beta", cm_beta), ("Cn", "alpha", cn_alpha)):
        models[key]["coefficients"][models[key]["term_names"].index(name)] = value
    for name in ("beta", "beta*mach"):
        index = models["Cn"]["term_names"].index(name)
        models["Cn"]["coefficients"][index] *= yaw_factor
    return AeroModel.from_dict(content)


def made_up_model(n_modes, **aero):
    return build_model(None, made_up_aero(**aero), analysis_options(ModelOptions(n_bending_modes=n_modes)))


def test_a_complex_pair_crossing_is_reported_apart_from_static_divergence(models):
    """Cm_beta = Cn_alpha = +13.2895: K_eff = [[k - e, c], [-c, k - e]] has eigenvalues k - e +- i c.

    Their real part goes through zero where the single-plane stiffness does (the elastic loss e
    is the same in both planes), but det = (k - e)^2 + c^2 never vanishes: no static divergence
    of the vehicle, only the modal one at a higher pressure.
    """
    model = made_up_model(3, cm_beta=13.2895, cn_alpha=13.2895)
    rigid = static_derivatives(model, MACH, 0.0)
    k = 105.8426 - 23.52 * MACH
    np.testing.assert_allclose(rigid.stiffness_matrix, [[k, 13.2895], [-13.2895, k]], rtol=1e-12)
    assert rigid.has_complex_pair
    boundary = quasi_static_divergence(model, MACH)
    single_plane = quasi_static_divergence(model, MACH, coupled=False).dynamic_pressure_pa
    assert single_plane == pytest.approx(quasi_static_divergence(models[3], MACH, coupled=False).dynamic_pressure_pa,
                                         rel=1e-9)
    assert boundary.complex_crossing_pa == pytest.approx(single_plane, rel=1e-8)
    assert boundary.dynamic_pressure_pa > 1.5 * boundary.complex_crossing_pa
    # beyond the complex crossing the determinant is still positive: the margin does not vanish
    after = static_derivatives(model, MACH, 1.2 * boundary.complex_crossing_pa)
    assert after.has_complex_pair and after.coupled_stiffness < 0.0
    assert after.stiffness_determinant > 0.0 and after.margin() > 0.0
    # what stops the scan is the loss of the modal static stiffness (deformation at fixed attitude)
    # (3.5e7 Pa; the modal stiffness does not depend on the cross-derivatives: vehicle A's own
    # modal stiffness is lost at the same pressure)
    assert boundary.mechanism == "modal"
    for vehicle_model in (model, models[3]):
        below = static_derivatives(vehicle_model, MACH, boundary.dynamic_pressure_pa * (1 - 1e-6))
        above = static_derivatives(vehicle_model, MACH, boundary.dynamic_pressure_pa * (1 + 1e-6))
        assert below.modal_divergence_margin_s2 > 0.0 > above.modal_divergence_margin_s2
    # the one-mode closed form knows it too: only the modal root remains
    one = made_up_model(1, cm_beta=13.2895, cn_alpha=13.2895)
    assert one_mode_divergence(one, MACH) == pytest.approx(quasi_static_divergence(one, MACH).dynamic_pressure_pa,
                                                           rel=1e-9)


def test_real_eigenvalue_through_zero_with_cross_derivatives_of_equal_sign():
    """Cm_beta = Cn_alpha = +3 with a yaw stiffness twice the pitch stiffness: real eigenvalues.

    K_eff = [[k - e, 3], [-3, 2 k - e]] keeps real eigenvalues ((2k - k)^2 > 4 * 9) and
    diverges where det = (k - e)(2 k - e) + 9 = 0, between the pitch plane's single-plane
    boundary (k = e) and the yaw plane's (2 k = e).
    """
    model = made_up_model(3, cm_beta=3.0, cn_alpha=3.0, yaw_factor=2.0)
    k = 105.8426 - 23.52 * MACH
    rigid = static_derivatives(model, MACH, 0.0)
    np.testing.assert_allclose(rigid.stiffness_matrix, [[k, 3.0], [-3.0, 2 * k]], rtol=1e-12)
    assert not rigid.has_complex_pair
    boundary = quasi_static_divergence(model, MACH)
    assert boundary.mechanism == "vehicle" and math.isinf(boundary.complex_crossing_pa)
    at = static_derivatives(model, MACH, boundary.dynamic_pressure_pa)
    assert not at.has_complex_pair
    assert abs(at.stiffness_determinant) < 1e-7 * np.max(np.abs(at.stiffness_matrix)) ** 2
    loss = k - at.stiffness_matrix[0, 0]  # the elastic loss e, the same in both planes
    assert at.stiffness_matrix[1, 1] == pytest.approx(2 * k - loss, rel=1e-9)
    assert (k - loss) * (2 * k - loss) + 9.0 == pytest.approx(0.0, abs=1e-7)
    pitch_plane = quasi_static_divergence(model, MACH, coupled=False).dynamic_pressure_pa
    assert pitch_plane < boundary.dynamic_pressure_pa < 1.2 * pitch_plane  # 2.023e6 < 2.048e6
    # one mode: the closed form (smallest real eigenvalue of K_rigid) equals the general solve
    one = made_up_model(1, cm_beta=3.0, cn_alpha=3.0, yaw_factor=2.0)
    assert one_mode_divergence(one, MACH) == pytest.approx(quasi_static_divergence(one, MACH).dynamic_pressure_pa,
                                                           rel=1e-9)


def test_table9_reports_the_complex_crossing_apart():
    from flexvehicle.stability import table9

    result = table9(aero=made_up_aero(cm_beta=13.2895, cn_alpha=13.2895), methods=("quasi_static",),
                    options=ModelOptions(n_bending_modes=3))
    assert result.details["quasi_static_complex_crossing"] == pytest.approx(2.0226e6, rel=1e-3)
    assert result.q_div["quasi_static"] > 3e7
    assert "complex pair of the effective stiffness crosses zero real part at 2.0226e+06" in result.format()
    assert result.to_dict()["details"]["quasi_static_complex_crossing"] == pytest.approx(2.0226e6, rel=1e-3)
    vehicle_a_result = table9(methods=("quasi_static",))
    assert math.isinf(vehicle_a_result.details["quasi_static_complex_crossing"])
    assert "complex pair" not in vehicle_a_result.format()
