"""A SYNTHETIC aerodynamic database of vehicle A, to exercise and check the GANAM fitter.

The paper fits its models to a CFD database that is not published. This module makes a
stand-in of the same shape -- 9 alpha x 9 beta x 18 Mach points, m = 1458 (paper Table 8 text),
alpha and beta from -6 to +6 deg in 1.5 deg steps, Mach 1.5 to 4.9 in steps of 0.2 -- from:

1. the paper's models, eqs. (77)-(83) (:func:`flexvehicle.aero.vehicle_a_model`), plus
2. a documented nonlinear residual, outside the cubic polynomial space, built from the total
   angle sigma = sqrt(alpha^2 + beta^2) [rad] and the polar angle phi = atan2(beta, alpha):

   ==============  =====================================================================
   coefficient     residual added
   ==============  =====================================================================
   CA (on, off)    +0.3 sigma^2 / sqrt(M^2 - 1)      (induced axial force, Mach-damped)
   CY              -0.8 beta sigma                    (crossflow drag, Jorgensen type)
   CN              +0.8 alpha sigma                   (crossflow drag)
   Cl              +0.1 sigma^2 sin(4 phi)            (cruciform induced roll)
   Cm              -4.0 alpha sigma                   (crossflow load aft of the CG)
   Cn              +4.0 beta sigma                    (crossflow load aft of the CG)
   ==============  =====================================================================

   The residuals keep the cruciform symmetry of the paper's models: CN(alpha, beta) =
   -CY(beta, alpha), Cn(alpha, beta) = -Cm(beta, alpha), Cl(alpha, beta) = -Cl(beta, alpha);
3. seeded Gaussian noise (numpy ``default_rng(seed)``), standard deviation
   :data:`NOISE_STD` per coefficient.

Fitted with the paper's settings (sigma0^2 = mean square, the paper's k per coefficient,
:data:`PAPER_K`) the database gives back the paper's terms; it is synthetic and says so in its
name, header comment and README.
"""

from __future__ import annotations

import numpy as np

ALPHA_DEG = np.linspace(-6.0, 6.0, 9)
BETA_DEG = np.linspace(-6.0, 6.0, 9)
MACH = np.linspace(1.5, 4.9, 18)
DEFAULT_SEED = 1458
RESPONSES = ("CA_motor_on", "CA_motor_off", "CY", "CN", "Cl", "Cm", "Cn")

#: Standard deviation of the seeded noise of each coefficient.
NOISE_STD = {
    "CA_motor_on": 2e-4,
    "CA_motor_off": 2e-4,
    "CY": 2e-3,
    "CN": 2e-3,
    "Cl": 2e-4,
    "Cm": 1e-2,
    "Cn": 1e-2,
}

#: The OFP weight k of the paper's Tables 1-7 (with sigma0^2 = y'y / m). Table 2 (CA motor-off)
#: does not state it; 0.9455 reproduces its OFP column.
PAPER_K = {"CA_motor_on": 0.8, "CA_motor_off": 0.9455, "CY": 2.0, "CN": 2.0, "Cl": 50.0, "Cm": 10.0, "Cn": 10.0}


def residual(name: str, alpha_rad, beta_rad, mach):
    """The documented nonlinear residual added to the paper's model ``name`` (see module doc)."""
    alpha_rad, beta_rad, mach = np.broadcast_arrays(*[np.asarray(v, dtype=float) for v in (alpha_rad, beta_rad, mach)])
    total = np.hypot(alpha_rad, beta_rad)
    if name in ("CA_motor_on", "CA_motor_off"):
        return 0.3 * total**2 / np.sqrt(mach**2 - 1.0)
    if name == "CY":
        return -0.8 * beta_rad * total
    if name == "CN":
        return 0.8 * alpha_rad * total
    if name == "Cl":
        return 0.1 * total**2 * np.sin(4.0 * np.arctan2(beta_rad, alpha_rad))
    if name == "Cm":
        return -4.0 * alpha_rad * total
    if name == "Cn":
        return 4.0 * beta_rad * total
    raise KeyError(name)


def vehicle_a_synthetic_database(seed: int = DEFAULT_SEED, noise: bool = True, with_residual: bool = True) -> dict:
    """The synthetic vehicle A database as columns.

    Parameters
    ----------
    seed : int
        Seed of the noise generator.
    noise, with_residual : bool
        Switch the noise and the nonlinear residual off (for checks).

    Returns
    -------
    dict of str to numpy.ndarray
        ``alpha_deg``, ``beta_deg``, ``mach`` and the seven coefficients
        ``CA_motor_on, CA_motor_off, CY, CN, Cl, Cm, Cn``, plus ``CA`` (= ``CA_motor_off``, the
        power-off axial force, so that a fit of ``--responses CA,...`` works), 1458 rows with
        Mach varying slowest, then alpha, then beta.
    """
    from ..aero import vehicle_a_model

    mach, alpha_deg, beta_deg = (grid.ravel() for grid in np.meshgrid(MACH, ALPHA_DEG, BETA_DEG, indexing="ij"))
    alpha, beta = np.radians(alpha_deg), np.radians(beta_deg)
    aero = vehicle_a_model()
    rng = np.random.default_rng(seed)
    columns = {"alpha_deg": alpha_deg, "beta_deg": beta_deg, "mach": mach}
    data = {"alpha": alpha, "beta": beta, "mach": mach}
    for name in RESPONSES:
        values = np.asarray(aero.models[name].predict(data), dtype=float)
        if with_residual:
            values = values + residual(name, alpha, beta, mach)
        draw = rng.standard_normal(values.size)
        if noise:
            values = values + NOISE_STD[name] * draw
        columns[name] = values
    columns["CA"] = columns["CA_motor_off"].copy()
    return columns


HEADER_COMMENT = (
    "SYNTHETIC vehicle A aerodynamic database (not CFD): the paper's models eqs. (77)-(83) "
    "+ documented nonlinear residual + seeded noise; see flexvehicle/ganam/synthetic.py"
)


def vehicle_a_truth(name: str, alpha_rad, beta_rad, mach) -> np.ndarray:
    """The noise-free synthetic coefficient ``name``: the paper's model plus :func:`residual`."""
    from ..aero import vehicle_a_model

    key = "CA_motor_off" if name == "CA" else name
    model = vehicle_a_model().models[key]
    values = np.asarray(model.predict({"alpha": alpha_rad, "beta": beta_rad, "mach": mach}), dtype=float)
    return values + residual(key, alpha_rad, beta_rad, mach)


def vehicle_a_random_points(m: int, seed: int = DEFAULT_SEED, noise: bool = True) -> dict:
    """``m`` points drawn uniformly over the synthetic database's domain, with the same truth and noise.

    Returns
    -------
    dict of str to numpy.ndarray
        ``alpha``, ``beta`` [rad], ``mach`` and the seven coefficients of :data:`RESPONSES`.
    """
    rng = np.random.default_rng(seed)
    alpha = np.radians(rng.uniform(ALPHA_DEG[0], ALPHA_DEG[-1], m))
    beta = np.radians(rng.uniform(BETA_DEG[0], BETA_DEG[-1], m))
    mach = rng.uniform(MACH[0], MACH[-1], m)
    columns = {"alpha": alpha, "beta": beta, "mach": mach}
    for name in RESPONSES:
        values = vehicle_a_truth(name, alpha, beta, mach)
        draw = rng.standard_normal(m)
        columns[name] = values + NOISE_STD[name] * draw if noise else values
    return columns
