"""The "point" lift shape (vehicle data and modal integrals) and the analytic point-lift beam
divergence of SPEC section 7."""

from __future__ import annotations

import numpy as np
import pytest

from flexvehicle.dynamics import ModelOptions, build_model
from flexvehicle.errors import InputError
from flexvehicle.stability import (
    analysis_options,
    linear_aero_model,
    point_lift_divergence_parameter,
    quasi_static_divergence,
    uniform_beam_vehicle,
)
from flexvehicle.structure import modal_analysis
from flexvehicle.vehicle import LiftPart, vehicle_from_dict

LENGTH_M, DIAMETER_M, MASS_KG_M, EI_N_M2 = 10.0, 0.5, 100.0, 1.0e7
CN_ALPHA = 10.0


def beam_data(parts):
    vehicle = uniform_beam_vehicle(LENGTH_M, DIAMETER_M, MASS_KG_M, EI_N_M2)
    data = vehicle.to_dict()
    data["lift_parts"] = parts
    return data


def test_point_part_has_its_station_as_centroid_and_no_finite_density():
    part = LiftPart("tail", "point", 7.5, 7.5)
    assert part.is_point
    assert part.centroid_m == 7.5
    assert part.length_m == 0.0
    np.testing.assert_array_equal(part.density([0.0, 7.5, 9.0]), 0.0)


def test_point_parts_validate_and_round_trip():
    vehicle = uniform_beam_vehicle(LENGTH_M, DIAMETER_M, MASS_KG_M, EI_N_M2)
    nose, tail = vehicle.lift_parts
    assert (nose.shape, nose.start_m, nose.end_m) == ("point", 0.0, 0.0)
    assert (tail.shape, tail.start_m, tail.end_m) == ("point", LENGTH_M, LENGTH_M)
    assert vehicle_from_dict(vehicle.to_dict()) == vehicle
    assert 0.0 in vehicle.breakpoints() and LENGTH_M in vehicle.breakpoints()


def test_a_point_part_must_end_where_it_starts():
    data = beam_data([
        {"name": "nose", "shape": "point", "start_m": 0.0, "end_m": 0.5},
        {"name": "tail", "shape": "point", "start_m": 10.0, "end_m": 10.0},
    ])
    with pytest.raises(InputError, match=r"lift_parts\[0\]\.end_m.*0\.5.*point part must end where it starts"):
        vehicle_from_dict(data)


def test_point_and_distributed_parts_mix():
    data = beam_data([
        {"name": "nose", "shape": "ramp_up", "start_m": 0.0, "end_m": 1.5},
        {"name": "fin", "shape": "point", "start_m": 9.0, "end_m": 9.0},
    ])
    vehicle = vehicle_from_dict(data)
    assert vehicle.free_lift_parts[1].centroid_m == 9.0
    assert 9.0 in vehicle.breakpoints()


def test_point_part_integrals_are_the_mode_values_at_the_station():
    vehicle = uniform_beam_vehicle(LENGTH_M, DIAMETER_M, MASS_KG_M, EI_N_M2)
    modal = modal_analysis(vehicle, n_bending=4, n_torsion=1, n_elements=100)
    station = 3.7  # not a mesh node: Hermite interpolation inside an element
    integrals = modal.part_integrals(LiftPart("p", "point", station, station))
    phi, dphi = (v[:, 0] for v in modal.bending_at(station))
    x = modal.cg_station_m - station
    assert integrals.x == pytest.approx(x) and integrals.xx == pytest.approx(x * x)
    np.testing.assert_allclose(integrals.phi, phi, rtol=1e-14)
    np.testing.assert_allclose(integrals.dphi, dphi, rtol=1e-14)
    np.testing.assert_allclose(integrals.x_phi, x * phi, rtol=1e-14)
    np.testing.assert_allclose(integrals.x_dphi, x * dphi, rtol=1e-14)
    np.testing.assert_allclose(integrals.phi_phi, np.outer(phi, phi), rtol=1e-14)
    np.testing.assert_allclose(integrals.phi_dphi, np.outer(phi, dphi), rtol=1e-14)


def test_a_narrow_uniform_part_tends_to_the_point_part():
    vehicle = uniform_beam_vehicle(LENGTH_M, DIAMETER_M, MASS_KG_M, EI_N_M2)
    modal = modal_analysis(vehicle, n_bending=3, n_torsion=1, n_elements=100)
    point = modal.part_integrals(LiftPart("p", "point", 3.3, 3.3))
    narrow = modal.part_integrals(LiftPart("u", "uniform", 3.3 - 1e-3, 3.3 + 1e-3))
    for name in ("phi", "dphi", "x_dphi", "phi_phi", "phi_dphi"):
        expected = getattr(point, name)
        np.testing.assert_allclose(getattr(narrow, name), expected, rtol=0, atol=1e-5 * np.max(np.abs(expected)))


def divergence_parameter(tail_fraction, n_modes):
    vehicle = uniform_beam_vehicle(LENGTH_M, DIAMETER_M, MASS_KG_M, EI_N_M2)
    aero = linear_aero_model(CN_ALPHA, (tail_fraction - 0.5) * LENGTH_M / DIAMETER_M)
    model = build_model(vehicle, aero, analysis_options(ModelOptions(n_bending_modes=n_modes, n_torsion_modes=0)))
    weights = model.lift_part_weights(2.0)
    assert weights[1] == pytest.approx(tail_fraction * CN_ALPHA, rel=1e-12)  # fraction f_t at the tail
    boundary = quasi_static_divergence(model, 2.0)
    assert boundary.mechanism == "vehicle"
    return boundary.dynamic_pressure_pa * vehicle.reference_area_m2 * CN_ALPHA * LENGTH_M**2 / EI_N_M2


@pytest.mark.parametrize("tail_fraction", [0.6, 0.7, 0.8])
def test_point_lift_beam_divergence_matches_the_analytic_value(tail_fraction):
    exact = point_lift_divergence_parameter(tail_fraction)
    assert divergence_parameter(tail_fraction, 20) == pytest.approx(exact, rel=0.01)


def test_point_lift_beam_convergence_figures_of_the_spec():
    assert point_lift_divergence_parameter(0.7) == pytest.approx(11.43, abs=0.005)
    assert divergence_parameter(0.7, 3) == pytest.approx(11.86, abs=0.005)
    assert divergence_parameter(0.7, 10) == pytest.approx(11.51, abs=0.005)


def test_point_lift_divergence_parameter_rejects_a_forward_centre_of_pressure():
    with pytest.raises(InputError, match="tail_fraction"):
        point_lift_divergence_parameter(0.4)
