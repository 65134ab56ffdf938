"""Linearized speed-held dynamics: Jacobian against analytic entries, vehicle A's eigenvalue
divergence, Beal's follower-force flutter, and the high-speed limit of the point-lift beam."""

from __future__ import annotations

import numpy as np
import pytest

from flexvehicle.dynamics import ModelOptions, build_model
from flexvehicle.errors import InputError
from flexvehicle.stability import (
    BEAL_FLUTTER_LOAD_PARAMETER,
    NoAerodynamics,
    OperatingPoint,
    SpeedHeldSystem,
    analysis_options,
    eigen_boundary,
    eigenvalues_along,
    linear_aero_model,
    linearize,
    quasi_static_divergence,
    uniform_beam_vehicle,
)

MACH = 3.3
SEA_LEVEL_SPEED_OF_SOUND = 340.2941077869353


@pytest.fixture(scope="module")
def model_a():
    return build_model(None, None, analysis_options(ModelOptions(n_bending_modes=3)))


def test_operating_point_holds_the_speed_and_sets_the_density():
    point = OperatingPoint(MACH, 1.0e6)
    assert point.airspeed_m_s == pytest.approx(1123.0, abs=0.05)  # SPEC section 6
    assert 0.5 * point.air_density_kg_m3 * point.airspeed_m_s**2 == pytest.approx(1.0e6, rel=1e-14)
    assert OperatingPoint(MACH, 1.0e6, altitude_m=1000.0).speed_of_sound_m_s == pytest.approx(336.43, abs=0.01)
    for kwargs, match in (({"mach": 0.0}, "mach"), ({"dynamic_pressure_pa": -1.0}, "dynamic_pressure_pa"),
                          ({"thrust_n": -5.0}, "thrust_n"), ({"altitude_m": 1.0e6}, "altitude")):
        arguments = {"mach": MACH, "dynamic_pressure_pa": 1.0e6, **kwargs}
        with pytest.raises(InputError, match=match):
            OperatingPoint(**arguments)


def test_rigid_jacobian_entries_are_the_analytic_stability_derivatives():
    rigid = build_model(None, None, analysis_options(ModelOptions(elastic=False)))
    qbar = 1.0e6
    lin = linearize(rigid, OperatingPoint(MACH, qbar))
    assert lin.names == ("v", "w", "p", "q", "r")
    speed = MACH * SEA_LEVEL_SPEED_OF_SOUND
    qs = qbar * rigid.reference_area_m2
    qsd = qs * rigid.reference_length_m
    index = {name: k for k, name in enumerate(lin.names)}
    jac = lin.jacobian
    # Cm_alpha = -105.8426 + 23.52 M, alpha = w / V
    assert jac[index["q"], index["w"]] == pytest.approx(qsd * (-105.8426 + 23.52 * MACH) / (rigid.inertia_pitch_kg_m2 * speed), rel=1e-8)
    # cross-derivative Cm_beta = +13.2895, beta = v / V
    assert jac[index["q"], index["v"]] == pytest.approx(qsd * 13.2895 / (rigid.inertia_pitch_kg_m2 * speed), rel=1e-8)
    # normal force: dw/dt = -qS CN_alpha alpha / m
    assert jac[index["w"], index["w"]] == pytest.approx(-qs * (17.3014 - 1.198 * MACH) / (rigid.mass_kg * speed), rel=1e-8)
    assert lin.jacobian_consistency < 1e-9
    assert lin.equilibrium_residual == 0.0


def test_vehicle_a_eigenvalue_divergence_matches_the_spec(model_a):
    boundary = eigen_boundary(model_a, OperatingPoint(MACH, 1.0))
    assert boundary.kind == "divergence"
    assert boundary.frequency_hz == 0.0
    assert boundary.value == pytest.approx(1.083e6, rel=0.002)
    assert boundary.jacobian_consistency < 1e-8
    below = linearize(model_a, OperatingPoint(MACH, 0.995 * boundary.value))
    above = linearize(model_a, OperatingPoint(MACH, 1.005 * boundary.value))
    assert below.stable and not above.stable
    crossing = above.eigenvalues[0]
    assert crossing.imag == 0.0 and crossing.real > 0.0
    # the determinant of the Jacobian changes sign: one real eigenvalue went through zero
    assert np.sign(np.linalg.det(below.jacobian)) == -np.sign(np.linalg.det(above.jacobian))


def test_eigenvalue_divergence_lies_above_the_quasi_static_one(model_a):
    eigen = eigen_boundary(model_a, OperatingPoint(MACH, 1.0)).value
    quasi = quasi_static_divergence(model_a, MACH).dynamic_pressure_pa
    assert 1.0 < eigen / quasi < 1.1


def test_six_mode_eigenvalue_divergence():
    model = build_model(None, None, analysis_options(ModelOptions(n_bending_modes=6)))
    assert eigen_boundary(model, OperatingPoint(MACH, 1.0)).value == pytest.approx(1.074e6, rel=0.002)


def test_rigidly_unstable_vehicle_diverges_at_the_start_of_the_scan(model_a):
    boundary = eigen_boundary(model_a, OperatingPoint(4.0, 1.0))
    assert boundary.unstable_at_start and boundary.value == 0.0 and boundary.kind == "divergence"


def test_beal_follower_force_flutter():
    length, stiffness = 10.0, 1.0e7
    vehicle = uniform_beam_vehicle(length, 0.5, 100.0, stiffness, damping_ratio=0.0)
    options = analysis_options(ModelOptions(n_bending_modes=8, n_torsion_modes=0), thrust_n=1.0)
    assert options.geometric_stiffness
    model = build_model(vehicle, NoAerodynamics(), options)
    boundary = eigen_boundary(model, OperatingPoint(2.0, 1.0e3), parameter="thrust_n", lower=1.0e4, upper=1.0e8,
                              rigid=False)
    assert boundary.kind == "flutter"
    assert boundary.value * length**2 / stiffness == pytest.approx(BEAL_FLUTTER_LOAD_PARAMETER, rel=0.01)
    # flutter: the first two bending frequencies have merged, between their free-free values
    free = model.modal.bending_frequency_hz
    assert free[0] < boundary.frequency_hz < free[1]
    # without the geometric stiffness of the axial inertia the critical load is different
    follower_only = build_model(vehicle, NoAerodynamics(), analysis_options(
        ModelOptions(n_bending_modes=8, n_torsion_modes=0, geometric_stiffness=False), thrust_n=1.0))
    other = eigen_boundary(follower_only, OperatingPoint(2.0, 1.0e3), parameter="thrust_n", lower=1.0e4,
                           upper=1.0e8, rigid=False)
    assert abs(other.value * length**2 / stiffness / BEAL_FLUTTER_LOAD_PARAMETER - 1.0) > 0.05


def test_point_lift_beam_eigenvalue_divergence_tends_to_the_quasi_static_one_at_high_speed():
    """The manoeuvre-margin effect vanishes like 1 / V^2 at fixed dynamic pressure."""
    vehicle = uniform_beam_vehicle(10.0, 0.5, 100.0, 1.0e7, damping_ratio=0.02)
    model = build_model(vehicle, linear_aero_model(10.0, 4.0),
                        analysis_options(ModelOptions(n_bending_modes=6, n_torsion_modes=0)))
    quasi = quasi_static_divergence(model, 3.0).dynamic_pressure_pa
    excess = [eigen_boundary(model, OperatingPoint(mach, 1.0), lower=1e3).value / quasi - 1.0 for mach in (3.0, 30.0)]
    assert excess[0] > 0.0 and excess[1] > 0.0
    assert excess[0] / excess[1] == pytest.approx(100.0, rel=0.05)


def test_speed_held_system_keeps_the_speed_and_is_at_equilibrium(model_a):
    system = SpeedHeldSystem(model_a, OperatingPoint(MACH, 1.0e6))
    z = np.zeros(system.size)
    np.testing.assert_array_equal(system.rhs(z), 0.0)
    z[0], z[1] = 10.0, -20.0
    x = system.full_state(z)
    assert np.linalg.norm(x[3:6]) == pytest.approx(system.airspeed_m_s, rel=1e-15)
    assert system.names[:5] == ("v", "w", "p", "q", "r")
    with pytest.raises(InputError, match="dynamic_pressure_pa"):
        SpeedHeldSystem(model_a, OperatingPoint(MACH, 0.0))


def test_eigenvalues_along_the_dynamic_pressure(model_a):
    values = eigenvalues_along(model_a, OperatingPoint(MACH, 1.0), [0.5e6, 1.0e6, 1.2e6])
    assert values.shape == (3, 5 + 4 * 3 + 2)
    assert np.all(values[:2].real.max(axis=1) < 0.0) and values[2].real.max() > 0.0
    # conjugate pairs
    for row in values:
        np.testing.assert_allclose(np.sort_complex(row), np.sort_complex(row.conj()), rtol=1e-9, atol=1e-9)


def test_eigen_boundary_argument_errors(model_a):
    with pytest.raises(InputError, match="lower < upper"):
        eigen_boundary(model_a, OperatingPoint(MACH, 1.0), lower=1e6, upper=1e5)
    with pytest.raises(InputError, match="scan_ratio"):
        eigen_boundary(model_a, OperatingPoint(MACH, 1.0), scan_ratio=1.0)
    with pytest.raises(InputError, match="parameter"):
        eigen_boundary(model_a, OperatingPoint(MACH, 1.0), parameter="density", lower=1.0, upper=2.0)
