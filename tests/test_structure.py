"""Tests of flexvehicle.structure: free-free FE modes against analytic results and invariants."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import simpson

from flexvehicle.errors import InputError
from flexvehicle.structure import ModalModel, PartIntegrals, mesh_nodes, modal_analysis
from flexvehicle.vehicle import LiftPart, vehicle_a, vehicle_from_dict

BETA_L = np.array([4.7300408, 7.8532046, 10.9956078, 14.1371655])  # SPEC section 3

# uniform test beam
LENGTH_M, MASS_KG_M, EI_N_M2, GJ_N_M2, IX_KG_M = 2.0, 3.0, 5.0, 7.0, 0.2


def uniform_vehicle(parts=None, properties=None, **stations):
    data = {
        "name": "uniform beam",
        "length_m": LENGTH_M,
        "diameter_m": 0.1,
        "properties": properties
        or {
            "kind": "segments",
            "segments": [
                {
                    "start_m": 0.0,
                    "end_m": LENGTH_M,
                    "mass_per_length_kg_per_m": MASS_KG_M,
                    "bending_stiffness_n_m2": EI_N_M2,
                    "torsional_stiffness_n_m2": GJ_N_M2,
                    "torsional_inertia_kg_m": IX_KG_M,
                }
            ],
        },
        "lift_parts": parts
        or [
            {"name": "nose", "shape": "ramp_up", "start_m": 0.0, "end_m": 0.3},
            {"name": "tail", "shape": "uniform", "start_m": 1.8, "end_m": 2.0},
        ],
        "fin_station_m": stations.get("fin", 1.9),
        "nozzle_station_m": stations.get("nozzle", 2.0),
        "axial_force_station_m": stations.get("axial", 0.0),
        "roll_damping_clp": -8.0,
        "bending_damping_ratio": 0.02,
        "torsion_damping_ratio": 0.02,
        "motor": {"kind": "constant", "thrust_n": 1.0, "burn_time_s": 1.0},
    }
    return vehicle_from_dict(data)


def analytic_bending_omega(n):
    return BETA_L[:n] ** 2 * np.sqrt(EI_N_M2 / (MASS_KG_M * LENGTH_M**4))


def analytic_torsion_omega(n):
    return np.arange(1, n + 1) * np.pi / LENGTH_M * np.sqrt(GJ_N_M2 / IX_KG_M)


@pytest.fixture(scope="module")
def uniform_model():
    return modal_analysis(uniform_vehicle(), n_bending=4, n_torsion=3, n_elements=100)


@pytest.fixture(scope="module")
def model_a():
    return modal_analysis(vehicle_a(), n_bending=6, n_torsion=3, n_elements=200)


def fine_grid(start, end, n=20001):
    return np.linspace(start, end, n)


# ---------------------------------------------------------------------------------------------
# Uniform beam and rod: analytic frequencies and convergence
# ---------------------------------------------------------------------------------------------


def test_uniform_free_free_beam_frequencies(uniform_model):
    np.testing.assert_allclose(uniform_model.bending_omega_rad_s, analytic_bending_omega(4), rtol=1e-4)
    np.testing.assert_allclose(
        uniform_model.bending_frequency_hz, uniform_model.bending_omega_rad_s / (2 * np.pi), rtol=1e-14
    )


def test_bending_frequencies_converge_at_fourth_order():
    exact = analytic_bending_omega(4)
    errors = [
        np.abs(modal_analysis(uniform_vehicle(), 4, 0, n_elements=n).bending_omega_rad_s / exact - 1.0)
        for n in (8, 16, 32)
    ]
    for coarse, fine in zip(errors[:-1], errors[1:]):
        assert np.all(fine < coarse / 10.0)  # Hermite cubics: error ~ h^4 (ratio 16)


def test_uniform_rod_torsion_frequencies_and_convergence():
    exact = analytic_torsion_omega(3)
    errors = []
    for n in (25, 50, 100):
        model = modal_analysis(uniform_vehicle(), 0, 3, n_elements=n)
        errors.append(np.abs(model.torsion_omega_rad_s / exact - 1.0))
    np.testing.assert_array_less(errors[-1], 1e-3)
    for coarse, fine in zip(errors[:-1], errors[1:]):
        assert np.all(fine < coarse / 3.0)  # linear elements: error ~ h^2 (ratio 4)


def test_stiffness_scale_scales_frequencies_with_its_square_root():
    base = modal_analysis(uniform_vehicle(), 3, 2, 60)
    stiff = modal_analysis(uniform_vehicle(), 3, 2, 60, stiffness_scale=2.25)
    np.testing.assert_allclose(stiff.bending_omega_rad_s, 1.5 * base.bending_omega_rad_s, rtol=1e-9)
    np.testing.assert_allclose(stiff.torsion_omega_rad_s, 1.5 * base.torsion_omega_rad_s, rtol=1e-9)
    np.testing.assert_allclose(stiff.phi_q, base.phi_q, atol=1e-9)
    np.testing.assert_allclose(stiff.bending_generalized_mass_kg, base.bending_generalized_mass_kg, rtol=1e-7)


def test_uniform_beam_generalized_mass_is_a_quarter_of_the_mass():
    # free-free uniform beam: phi(0)^2 = 4 for unit mean square, so M_i = m L / 4 exactly
    model = modal_analysis(uniform_vehicle(), 4, 2, 100)
    np.testing.assert_allclose(model.bending_generalized_mass_kg, MASS_KG_M * LENGTH_M / 4.0, rtol=1e-5)
    # rod: theta = cos(n pi s / L), J = i_x L / 2
    np.testing.assert_allclose(model.torsion_generalized_inertia_kg_m2, IX_KG_M * LENGTH_M / 2.0, rtol=1e-3)


# ---------------------------------------------------------------------------------------------
# Mode invariants
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["uniform", "vehicle_a"])
def test_mean_axis_orthogonality(which, uniform_model, model_a):
    model = uniform_model if which == "uniform" else model_a
    w = model.quadrature_weights_m * model.mass_per_length_q
    x = model.cg_station_m - model.quadrature_s_m
    scale = np.abs(model.phi_q) @ w
    np.testing.assert_array_less(np.abs(model.phi_q @ w) / scale, 1e-10)
    np.testing.assert_array_less(np.abs(model.phi_q @ (w * x)) / (scale * model.vehicle.length_m), 1e-10)
    # modes are mutually orthogonal (eq. 6) and J-orthogonal in torsion (eq. 8)
    gram = (model.phi_q * w) @ model.phi_q.T
    off = gram - np.diag(np.diag(gram))
    assert np.max(np.abs(off)) < 1e-9 * np.max(np.diag(gram))
    np.testing.assert_allclose(np.diag(gram), model.bending_generalized_mass_kg, rtol=1e-12)
    # torsion modes are orthogonal to the rigid roll mode
    ix_q = model.vehicle.torsional_inertia(model.quadrature_s_m) * model.quadrature_weights_m
    np.testing.assert_array_less(np.abs(model.theta_q @ ix_q) / (np.abs(model.theta_q) @ ix_q), 1e-10)


def test_nose_normalization(model_a):
    phi, _ = model_a.bending_at(0.0)
    np.testing.assert_allclose(phi[:, 0], 1.0, rtol=0, atol=1e-13)
    np.testing.assert_allclose(model_a.torsion_at(0.0)[:, 0], 1.0, rtol=0, atol=1e-13)
    assert phi.shape == (6, 1) and model_a.torsion_at([0.0, 5.0]).shape == (3, 2)


def test_slopes_match_a_finite_difference_of_the_modes(model_a):
    s = np.linspace(0.013, 9.987, 137)
    step = 1e-5
    _, slope = model_a.bending_at(s)
    plus, _ = model_a.bending_at(s + step)
    minus, _ = model_a.bending_at(s - step)
    difference = (plus - minus) / (2 * step)
    scale = np.max(np.abs(slope), axis=1, keepdims=True)
    np.testing.assert_array_less(np.abs(difference - slope) / scale, 1e-6)
    # the slopes at the Gauss points agree with bending_at
    _, slope_q = model_a.bending_at(model_a.quadrature_s_m)
    np.testing.assert_allclose(model_a.dphi_q, slope_q, rtol=1e-12, atol=1e-12)


def test_generalized_masses_against_brute_force_quadrature(model_a):
    s = fine_grid(0.0, 10.0, 40001)
    phi, _ = model_a.bending_at(s)
    theta = model_a.torsion_at(s)
    vehicle = model_a.vehicle
    # integrate piecewise between property breakpoints (data jump there)
    m_total = np.zeros(model_a.n_bending)
    j_total = np.zeros(model_a.n_torsion)
    for a, b in zip(vehicle.breakpoints()[:-1], vehicle.breakpoints()[1:]):
        piece = fine_grid(a, b, 8001)
        mid = 0.5 * (a + b)
        p, _ = model_a.bending_at(piece)
        t = model_a.torsion_at(piece)
        m_total += simpson(vehicle.mass_per_length(mid) * p**2, x=piece, axis=1)
        j_total += simpson(vehicle.torsional_inertia(mid) * t**2, x=piece, axis=1)
    np.testing.assert_allclose(model_a.bending_generalized_mass_kg, m_total, rtol=1e-7)
    np.testing.assert_allclose(model_a.torsion_generalized_inertia_kg_m2, j_total, rtol=1e-7)
    assert phi.shape == (6, s.size) and theta.shape == (3, s.size)


# ---------------------------------------------------------------------------------------------
# Vehicle A (SPEC section 6)
# ---------------------------------------------------------------------------------------------


def test_vehicle_a_mass_properties(model_a):
    assert model_a.mass_kg == pytest.approx(1099.0, rel=1e-12)
    assert model_a.cg_station_m == pytest.approx(5.373, abs=5e-4)
    assert model_a.inertia_pitch_kg_m2 == pytest.approx(8672.0, abs=0.5)
    assert model_a.inertia_roll_kg_m2 == pytest.approx(34.34375, rel=1e-12)
    # exact values of the piecewise-constant data
    first_moment = 80 * 1.5**2 / 2 + 100 * (4**2 - 1.5**2) / 2 + 120 * (9.4**2 - 4**2) / 2 + 135 * (10**2 - 9.4**2) / 2
    assert model_a.cg_station_m == pytest.approx(first_moment / 1099.0, rel=1e-12)


def test_vehicle_a_frequencies_reference_fe():
    model = modal_analysis(vehicle_a(), n_bending=3, n_torsion=1, n_elements=400)
    np.testing.assert_allclose(model.bending_frequency_hz, [25.85, 70.02, 131.14], rtol=3e-4)
    assert model.torsion_frequency_hz[0] == pytest.approx(178.7, rel=3e-4)


def test_vehicle_a_mesh_has_nodes_at_every_breakpoint(model_a):
    nodes = model_a.nodes_m
    assert len(nodes) == 201 and model_a.n_elements == 200
    for station in vehicle_a().breakpoints():
        assert np.min(np.abs(nodes - station)) < 1e-12
    assert model_a.quadrature_s_m.shape == (800,)
    assert model_a.quadrature_weights_m.sum() == pytest.approx(10.0, rel=1e-14)


def test_tabulated_linear_properties_are_integrated_exactly():
    properties = {
        "kind": "stations",
        "station_m": [0.0, LENGTH_M],
        "mass_per_length_kg_per_m": [2.0, 6.0],
        "bending_stiffness_n_m2": [5.0, 5.0],
        "torsional_stiffness_n_m2": [7.0, 7.0],
        "torsional_inertia_kg_m": [0.1, 0.3],
    }
    model = modal_analysis(uniform_vehicle(properties=properties), 2, 1, 7)
    # m(s) = 2 + 2 s on [0, 2]: mass 8, first moment 28/3
    assert model.mass_kg == pytest.approx(8.0, rel=1e-14)
    assert model.cg_station_m == pytest.approx((4.0 + 16.0 / 3.0) / 8.0, rel=1e-14)
    cg = model.cg_station_m
    # I = int m s^2 ds - mass s_cg^2 with int (2 s^2 + 2 s^3) ds = 16/3 + 8
    assert model.inertia_pitch_kg_m2 == pytest.approx(16.0 / 3.0 + 8.0 - 8.0 * cg**2, rel=1e-12)
    assert model.inertia_roll_kg_m2 == pytest.approx(0.4, rel=1e-14)


# ---------------------------------------------------------------------------------------------
# Modal integrals for the equations of motion
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("part_index", [0, 1])
def test_part_integrals_against_brute_force(model_a, part_index):
    part = model_a.vehicle.lift_parts[part_index]
    result = model_a.part_integrals(part)
    assert isinstance(result, PartIntegrals)
    s = fine_grid(part.start_m, part.end_m)
    g = part.density(s)
    x = model_a.cg_station_m - s
    phi, dphi = model_a.bending_at(s)

    def integral(values):
        return simpson(values, x=s, axis=-1)

    assert integral(g) == pytest.approx(1.0, rel=1e-9)  # a unit-integral shape
    assert result.x == pytest.approx(model_a.cg_station_m - part.centroid_m, rel=1e-12)
    assert result.xx == pytest.approx(integral(g * x**2), rel=1e-9)
    for name, expected in (
        ("phi", integral(g * phi)),
        ("x_phi", integral(g * x * phi)),
        ("dphi", integral(g * dphi)),
        ("x_dphi", integral(g * x * dphi)),
        ("phi_phi", integral(g * phi[:, None, :] * phi[None, :, :])),
        ("phi_dphi", integral(g * phi[:, None, :] * dphi[None, :, :])),
    ):
        actual = getattr(result, name)
        assert actual.shape == expected.shape
        np.testing.assert_allclose(actual, expected, rtol=0, atol=1e-7 * np.max(np.abs(expected)), err_msg=name)
    assert model_a.part_integrals(part) is result  # cached


def test_part_integrals_of_a_part_that_is_not_a_mesh_node(model_a):
    part = LiftPart("odd", "ramp_down", 2.013, 3.377)
    result = model_a.part_integrals(part)
    s = fine_grid(part.start_m, part.end_m)
    phi, dphi = model_a.bending_at(s)
    g = part.density(s)
    np.testing.assert_allclose(result.phi_dphi, simpson(g * phi[:, None] * dphi[None], x=s, axis=-1), atol=1e-8)
    assert result.x == pytest.approx(model_a.cg_station_m - part.centroid_m, rel=1e-12)


def test_geometric_stiffness_of_a_uniform_unit_load(model_a):
    stiffness = model_a.geometric_stiffness(np.ones_like(model_a.quadrature_s_m))
    s = fine_grid(0.0, 10.0, 100001)
    _, dphi = model_a.bending_at(s)
    expected = simpson(dphi[:, None, :] * dphi[None, :, :], x=s, axis=-1)
    np.testing.assert_allclose(stiffness, expected, rtol=0, atol=1e-8 * np.max(np.abs(expected)))
    np.testing.assert_allclose(stiffness, stiffness.T, rtol=1e-13)
    assert np.all(np.linalg.eigvalsh(stiffness) > 0)
    with pytest.raises(ValueError, match="shape"):
        model_a.geometric_stiffness(np.ones(5))


def test_unit_axial_load_of_a_uniform_beam():
    model = modal_analysis(uniform_vehicle(), 2, 1, 40)
    s = model.quadrature_s_m
    np.testing.assert_allclose(model.unit_axial_load(LENGTH_M), -s / LENGTH_M, atol=1e-14)  # tail thrust
    np.testing.assert_allclose(model.unit_axial_load(0.0), 1.0 - s / LENGTH_M, atol=1e-14)  # nose force
    middle = model.unit_axial_load(1.0)
    np.testing.assert_allclose(middle, (s > 1.0) - s / LENGTH_M, atol=1e-14)


def test_unit_axial_load_of_vehicle_a_is_in_equilibrium(model_a):
    s = model_a.quadrature_s_m
    tail = model_a.unit_axial_load(10.0)
    nose = model_a.unit_axial_load(0.0)
    # free ends carry no axial force; just ahead of the nozzle it carries the whole thrust
    assert tail[0] == pytest.approx(0.0, abs=1e-3) and tail[-1] == pytest.approx(-1.0, abs=1e-3)
    assert nose[0] == pytest.approx(1.0, abs=1e-3) and nose[-1] == pytest.approx(0.0, abs=1e-3)
    # dN/ds = -m(s)/m away from the load station
    slope = np.gradient(tail, s)
    interior = (s > 0.1) & (s < 9.9) & (np.abs(s - 1.5) > 0.1) & (np.abs(s - 4.0) > 0.1) & (np.abs(s - 9.4) > 0.1)
    np.testing.assert_allclose(slope[interior], -model_a.mass_per_length_q[interior] / 1099.0, rtol=1e-6)
    # a thrust compresses: the geometric stiffness of T N(s) lowers the modal stiffness
    softening = model_a.geometric_stiffness(9e4 * tail)
    assert np.all(np.diag(softening) < 0)


def test_station_values_and_slopes(model_a):
    for station, values in (
        (9.7, model_a.at_fin),
        (10.0, model_a.station_modes(10.0)),
        (0.0, model_a.station_modes(0.0)),
    ):
        phi, dphi = model_a.bending_at(station)
        assert values.station_m == station
        np.testing.assert_array_equal(values.phi, phi[:, 0])
        np.testing.assert_array_equal(values.dphi, dphi[:, 0])
        np.testing.assert_array_equal(values.theta, model_a.torsion_at(station)[:, 0])
    # free end of a free-free beam: the first mode's tail deflection has the opposite sign of
    # the first mode's nose deflection, the torsion mode twists the tail against the nose
    nozzle = model_a.station_modes(10.0)
    assert nozzle.phi[0] > 0 and nozzle.theta[0] < 0


def test_truncated_keeps_the_first_modes(model_a):
    small = model_a.truncated(3, 1)
    assert isinstance(small, ModalModel)
    assert (small.n_bending, small.n_torsion) == (3, 1)
    np.testing.assert_array_equal(small.bending_omega_rad_s, model_a.bending_omega_rad_s[:3])
    np.testing.assert_array_equal(small.phi_q, model_a.phi_q[:3])
    np.testing.assert_array_equal(small.theta_q, model_a.theta_q[:1])
    part = model_a.vehicle.lift_parts[0]
    np.testing.assert_allclose(small.part_integrals(part).phi_dphi, model_a.part_integrals(part).phi_dphi[:3, :3])
    direct = modal_analysis(vehicle_a(), 3, 1, 200)
    np.testing.assert_allclose(direct.bending_frequency_hz, small.bending_frequency_hz, rtol=1e-10)
    np.testing.assert_allclose(direct.phi_q, small.phi_q, atol=1e-8)
    with pytest.raises(InputError, match="n_bending = 7"):
        model_a.truncated(7, 1)


def test_arrays_are_read_only(model_a):
    with pytest.raises(ValueError):
        model_a.phi_q[0, 0] = 2.0


# ---------------------------------------------------------------------------------------------
# Mesh and argument errors
# ---------------------------------------------------------------------------------------------


def test_mesh_nodes_spread_elements_evenly():
    nodes = mesh_nodes([0.0, 1.0, 1.1, 4.0], 40)
    assert len(nodes) == 41 and nodes[0] == 0.0 and nodes[-1] == 4.0
    for station in (1.0, 1.1):
        assert np.min(np.abs(nodes - station)) < 1e-15
    lengths = np.diff(nodes)
    assert np.all(lengths > 0) and lengths.max() <= 0.11
    with pytest.raises(InputError, match="n_elements = 2"):
        mesh_nodes([0.0, 1.0, 1.1, 4.0], 2)


@pytest.mark.parametrize(
    "kwargs, expected",
    [
        ({"n_bending": -1}, "n_bending = -1"),
        ({"n_torsion": 2.5}, "n_torsion = 2.5"),
        ({"n_elements": 0}, "n_elements = 0"),
        ({"n_elements": 3}, "n_elements = 3"),
        ({"stiffness_scale": 0.0}, "stiffness_scale = 0.0"),
        ({"stiffness_scale": float("inf")}, "stiffness_scale = inf"),
        ({"n_bending": 500, "n_elements": 10}, "n_bending = 500"),
    ],
)
def test_modal_analysis_argument_errors(kwargs, expected):
    with pytest.raises(InputError, match=expected):
        modal_analysis(vehicle_a(), **kwargs)


def test_station_outside_the_body_is_an_error(model_a):
    with pytest.raises(InputError, match="station 10.5"):
        model_a.bending_at([1.0, 10.5])
    with pytest.raises(InputError, match="station -1"):
        model_a.torsion_at(-1.0)
    with pytest.raises(InputError, match="station 12"):
        model_a.unit_axial_load(12.0)


def test_zero_modes_give_empty_arrays():
    model = modal_analysis(vehicle_a(), 0, 0, 50)
    assert model.phi_q.shape == (0, 200) and model.theta_q.shape == (0, 200)
    assert model.mass_kg == pytest.approx(1099.0)
    assert model.geometric_stiffness(np.ones(200)).shape == (0, 0)


def test_modes_do_not_depend_on_the_blas_thread_count(monkeypatch):
    """The eigensolver runs on one BLAS thread (structure.one_blas_thread), so the modes are the
    same bits whatever the process's thread count; measured without it, 1 and 2 threads differed
    by 1e-8 in the mode slopes of vehicle A."""
    threadpoolctl = pytest.importorskip("threadpoolctl")

    def analysis_bits():
        modal = modal_analysis(vehicle_a(), n_bending=3, n_torsion=1, n_elements=200)
        return [np.asarray(getattr(modal, name)).tobytes() for name in
                ("bending_omega_rad_s", "torsion_omega_rad_s", "phi_q", "dphi_q")]

    results = []
    for threads in (1, 2):
        with threadpoolctl.threadpool_limits(limits=threads, user_api="blas"):
            results.append(analysis_bits())
    assert results[0] == results[1]


def test_without_threadpoolctl_the_analysis_still_runs(monkeypatch):
    """A Python FMU in a host whose Python lacks threadpoolctl: the analysis runs on the BLAS's
    own threads (same modes to round-off), it does not fail."""
    import sys

    from flexvehicle import structure

    pinned = modal_analysis(vehicle_a(), n_bending=2, n_torsion=1, n_elements=60)
    monkeypatch.setitem(sys.modules, "threadpoolctl", None)  # import threadpoolctl -> ImportError
    assert structure.one_blas_thread().__class__.__name__ == "nullcontext"
    unpinned = modal_analysis(vehicle_a(), n_bending=2, n_torsion=1, n_elements=60)
    np.testing.assert_allclose(unpinned.bending_omega_rad_s, pinned.bending_omega_rad_s, rtol=1e-12)
    np.testing.assert_allclose(unpinned.phi_q, pinned.phi_q, rtol=0, atol=1e-7)
