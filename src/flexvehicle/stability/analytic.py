"""Analytic reference cases of the stability analysis (SPEC section 7).

- A uniform free-free beam with two point lift slopes, at the nose and at the tail (a fraction
  ``f_t`` of the total at the tail), no thrust, diverges at
  ``lambda_D = qbar S CN_alpha L^2 / EI = 6 (2 f_t - 1) / (f_t (1 - f_t))`` (all-modes limit;
  11.43 for f_t = 0.7, where one mode gives 11.86 and ten modes 11.51).
- A uniform free-free beam under an end follower thrust, with the axial inertia that balances
  it, loses stability by flutter at ``T L^2 / EI = 109.69`` (Beal, 1965).

This module builds those vehicles (:func:`uniform_beam_vehicle`), a linear aerodynamic model set
made of GANAM polynomials (:func:`linear_aero_model`) and an aerodynamics-free stand-in
(:class:`NoAerodynamics`).
"""

from __future__ import annotations

import math

import numpy as np

from ..aero import MODEL_KEYS, AeroModel
from ..errors import InputError
from ..ganam.model import GanamModel
from ..vehicle import vehicle_from_dict

#: Beal (1965): critical follower load T L^2 / EI of the free-free uniform beam (flutter).
BEAL_FLUTTER_LOAD_PARAMETER = 109.69


def point_lift_divergence_parameter(tail_fraction: float) -> float:
    """lambda_D = qbar S CN_alpha L^2 / EI = 6 (2 f_t - 1) / (f_t (1 - f_t)), 0.5 < f_t < 1."""
    f = float(tail_fraction)
    if not 0.5 < f < 1.0:
        raise InputError(f"tail_fraction = {tail_fraction!r} must be within (0.5, 1) (centre of pressure aft of the CG)")
    return 6.0 * (2.0 * f - 1.0) / (f * (1.0 - f))


def uniform_beam_vehicle(length_m: float = 10.0, diameter_m: float = 0.5, mass_per_length_kg_per_m: float = 100.0,
                         bending_stiffness_n_m2: float = 1.0e7, torsional_stiffness_n_m2: float | None = None,
                         damping_ratio: float = 0.0, name: str = "uniform free-free beam"):
    """A uniform free-free beam with point lift parts at the nose (s = 0) and the tail (s = L).

    The nozzle (thrust) is at the tail, the axial aerodynamic force at the nose, the fins at the
    tail. Torsion: GJ = 0.754 EI unless given, i_x = m (D/2)^2 / 2 (as vehicle A).

    Returns
    -------
    flexvehicle.vehicle.Vehicle
    """
    gj = 0.754 * bending_stiffness_n_m2 if torsional_stiffness_n_m2 is None else torsional_stiffness_n_m2
    data = {
        "name": name,
        "description": "analytic check of SPEC section 7",
        "length_m": length_m,
        "diameter_m": diameter_m,
        "properties": {"kind": "segments", "segments": [{
            "start_m": 0.0, "end_m": length_m,
            "mass_per_length_kg_per_m": mass_per_length_kg_per_m,
            "bending_stiffness_n_m2": bending_stiffness_n_m2,
            "torsional_stiffness_n_m2": gj,
            "torsional_inertia_kg_m": mass_per_length_kg_per_m * (diameter_m / 2.0) ** 2 / 2.0,
        }]},
        "lift_parts": [
            {"name": "nose", "shape": "point", "start_m": 0.0, "end_m": 0.0},
            {"name": "tail", "shape": "point", "start_m": length_m, "end_m": length_m},
        ],
        "fin_station_m": length_m,
        "nozzle_station_m": length_m,
        "axial_force_station_m": 0.0,
        "roll_damping_clp": 0.0,
        "bending_damping_ratio": damping_ratio,
        "torsion_damping_ratio": damping_ratio,
        "motor": {"kind": "constant", "thrust_n": 0.0, "burn_time_s": 1.0},
    }
    return vehicle_from_dict(data)


def _polynomial(response: str, terms: dict) -> GanamModel:
    names = ("alpha", "beta", "mach")
    exponents = [tuple(key) for key in terms] or [(0, 0, 0)]
    coefficients = list(terms.values()) or [0.0]
    return GanamModel(response, names, exponents, coefficients,
                      units={"alpha": "rad", "beta": "rad", "mach": ""},
                      source="flexvehicle.stability.analytic.linear_aero_model")


def linear_aero_model(cn_alpha_per_rad: float, static_margin_calibres: float,
                      axial_force_coefficient: float = 0.0) -> AeroModel:
    """An axisymmetric linear aerodynamic model set built from GANAM polynomials.

    ``CN = CN_alpha alpha``, ``CY = -CN_alpha beta``, ``Cm = -CN_alpha SM alpha``,
    ``Cn = CN_alpha SM beta``, ``Cl = 0``, ``CA`` constant (motor on and off), no Mach
    dependence and no cross-derivatives.
    """
    for name, value in (("cn_alpha_per_rad", cn_alpha_per_rad), ("static_margin_calibres", static_margin_calibres),
                        ("axial_force_coefficient", axial_force_coefficient)):
        if not math.isfinite(value):
            raise InputError(f"{name} = {value!r} must be finite")
    cn, sm = float(cn_alpha_per_rad), float(static_margin_calibres)
    models = {
        "CA_motor_on": _polynomial("CA_motor_on", {(0, 0, 0): float(axial_force_coefficient)}),
        "CA_motor_off": _polynomial("CA_motor_off", {(0, 0, 0): float(axial_force_coefficient)}),
        "CY": _polynomial("CY", {(0, 1, 0): -cn}),
        "CN": _polynomial("CN", {(1, 0, 0): cn}),
        "Cl": _polynomial("Cl", {}),
        "Cm": _polynomial("Cm", {(1, 0, 0): -cn * sm}),
        "Cn": _polynomial("Cn", {(0, 1, 0): cn * sm}),
    }
    assert set(models) == set(MODEL_KEYS)
    return AeroModel(models, vehicle="analytic", description="linear model of flexvehicle.stability.analytic")


class NoAerodynamics:
    """Zero aerodynamic coefficients and a zero lift slope (for structural checks such as Beal's).

    Has the methods of :class:`flexvehicle.aero.AeroModel` that the equations of motion and the
    stability analysis call; the lift-part weights it gives are all zero.
    """

    def coefficients(self, alpha_rad, beta_rad, mach, motor_on):
        """(CA, CY, CN, Cl, Cm, Cn) = 0."""
        return (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

    def derivatives(self, alpha_rad, beta_rad, mach, motor_on) -> np.ndarray:
        """All derivatives zero, shape (6, 3)."""
        return np.zeros((6, 3))

    def lift_slope_and_margin(self, mach):
        """(CN_alpha, SM) = (0, 0)."""
        return (0.0, 0.0)
