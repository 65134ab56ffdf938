"""Quasi-static aeroelastic stiffness, effective static margin and divergence (SPEC section 7).

For rigid angles (alpha, beta) with the rates zero, the static modal equations of both bending
planes are (SPEC section 4, eqs. 20-21 and 34-37 at rest; mean axes remove the inertia relief)::

    0 = S_ee(qbar) x_e + qbar S A_ea (alpha, beta)

with ``x_e = (zeta, eta)``, ``S_ee = -diag(w^2) - qbar S sum_p w_p A_p / M - (T C_T + Fx C_D) / M``
(structure, aerodynamic stiffness of the deformation, follower and geometric-stiffness terms of
the thrust T and of the axial force Fx = -qbar S CA), and ``A_ea`` the generalized forces of the
rigid angles. These are the rows of the elastic accelerations of
:attr:`flexvehicle.dynamics.FlexibleVehicleModel.term_matrices`, taken with the static
coefficients (structure 1, lift-part stiffness ``qbar S w_p``, thrust ``T``, axial force ``Fx``;
rate, gyroscopic and roll terms vanish at the operating point). The deformation per angle,
``x_e = -qbar S S_ee^-1 A_ea (alpha, beta)``, loads the body through the strip-theory and
follower increments (rows dFy, dFz, dMy, dMz of the same matrices), which are added to the
global model's derivatives at ``alpha = beta = 0``: the effective derivatives of the deformed
vehicle, e.g. ``Cm_alpha,eff = Cm_alpha + dMy / (qbar S D alpha)``.

Static stiffness in the rotation angles (pitch theta = alpha, yaw psi = -beta), per qbar S D::

    K_eff = [[-Cm_alpha,  Cm_beta],
             [-Cn_alpha,  Cn_beta]]      (effective derivatives)

which for vehicle A's printed models is ``[[k, c], [c, k]]``, k = 105.8426 - 23.52 M less the
elastic loss, c = 13.2895 (SPEC section 6). Coupled divergence: a real eigenvalue of K_eff
goes through zero, i.e. ``det K_eff = 0`` (for vehicle A in the combined alpha = beta
direction, where only k - c is left). K_eff need not be symmetric: when
``Cm_beta Cn_alpha > 0`` (cross-derivatives of equal sign) it can have a complex pair
``k +- i c``, whose real part going through zero is not static divergence (``det`` stays
``k^2 + c^2 > 0``; the loss is of a circulatory, oscillatory kind that only the dynamic
analysis can judge); that crossing is reported separately
(:attr:`QuasiStaticDivergence.complex_crossing_pa`). Single-plane divergence
(cross-derivatives ignored, Elyada's approach): a diagonal entry reaches zero, which is
SM_eff = 0. The divergence is also reported when the modal static stiffness ``-S_ee`` loses
a real eigenvalue through zero first (``det(-S_ee) = 0``: divergence of the deformation at
fixed attitude).

Effective static margins (calibres): pitch ``SM = -Cm_alpha,eff / CN_alpha,eff``, yaw
``SM = Cn_beta,eff / (-CY_beta,eff)``; both are the rigid SM = -Cm_alpha / CN_alpha at qbar = 0.

Torsion does not enter: at straight flight it is loaded only by the roll moment, whose
derivatives in alpha and beta vanish there, and it does not feed back into pitch and yaw.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .operating_point import check_mach, check_thrust

#: Default upper end [Pa] of the dynamic-pressure search.
DEFAULT_MAX_DYNAMIC_PRESSURE_PA = 1.0e9
#: Geometric step of the dynamic-pressure scan that brackets the first loss of stiffness.
SCAN_RATIO = 1.2
#: Lowest non-zero dynamic pressure of the scan [Pa].
SCAN_START_PA = 1.0e2


def rigid_derivatives(aero, mach: float, motor_on: bool = False) -> np.ndarray:
    """d(CY, CN, Cm, Cn) / d(alpha, beta) [1/rad] of the global model at alpha = beta = 0.

    Uses ``aero.derivatives`` (the GANAM models' analytic gradient); an aerodynamic model
    without that method is differentiated numerically (central differences, step 1e-6 rad).

    Returns
    -------
    numpy.ndarray, shape (4, 2)
        Rows CY, CN, Cm, Cn; columns alpha, beta.
    """
    derivatives = getattr(aero, "derivatives", None)
    if derivatives is not None:
        full = np.asarray(derivatives(0.0, 0.0, mach, motor_on), dtype=float)
        return full[1:6, :2][[0, 1, 3, 4]]
    step = 1.0e-6
    plus_a = np.asarray(aero.coefficients(step, 0.0, mach, motor_on), dtype=float)
    minus_a = np.asarray(aero.coefficients(-step, 0.0, mach, motor_on), dtype=float)
    plus_b = np.asarray(aero.coefficients(0.0, step, mach, motor_on), dtype=float)
    minus_b = np.asarray(aero.coefficients(0.0, -step, mach, motor_on), dtype=float)
    full = np.stack([(plus_a - minus_a), (plus_b - minus_b)], axis=1) / (2.0 * step)
    return full[[1, 2, 4, 5]]


def rotation_stiffness(derivatives: np.ndarray) -> np.ndarray:
    """Static stiffness matrix in the rotation angles (theta = alpha, psi = -beta), per qbar S D.

    ``K = [[-Cm_alpha, Cm_beta], [-Cn_alpha, Cn_beta]]`` from derivative rows (CY, CN, Cm, Cn).
    """
    cm, cn = derivatives[2], derivatives[3]
    return np.array([[-cm[0], cm[1]], [-cn[0], cn[1]]])


def smallest_stiffness(matrix: np.ndarray) -> float:
    """Smallest real part of the eigenvalues of a 2 x 2 stiffness matrix."""
    return float(np.min(np.linalg.eigvals(matrix).real))


#: Relative size |Im lambda| / max |lambda| below which an eigenvalue counts as real (a repeated
#: eigenvalue of an axisymmetric vehicle splits into a pair with an imaginary part of round-off).
REAL_EIGENVALUE_TOLERANCE = 1e-9


def _real_mask(values: np.ndarray) -> np.ndarray:
    scale = float(np.max(np.abs(values))) if values.size else 0.0
    return np.abs(values.imag) <= REAL_EIGENVALUE_TOLERANCE * scale


def divergence_margin(eigenvalues) -> float:
    """A margin whose zero is a real eigenvalue through zero, not a complex pair's real part.

    The smallest of the real eigenvalues and of the moduli of the complex ones: the smallest
    eigenvalue while all are real, the modulus of a complex pair (> 0 whatever its real part),
    negative once a real eigenvalue has gone through zero. It is continuous where two real
    eigenvalues merge into a complex pair at a positive value, and changes sign only where a
    real eigenvalue goes through zero (``det = 0``; two at once for the repeated eigenvalues of
    an axisymmetric vehicle without cross-derivatives, where ``det`` itself only touches zero).
    Eigenvalues with ``|Im| <= 1e-9 max |lambda|`` count as real.

    Parameters
    ----------
    eigenvalues : array_like
        All eigenvalues of a real matrix (complex ones in conjugate pairs).
    """
    values = np.asarray(eigenvalues, dtype=complex)
    if values.size == 0:
        return math.inf
    real = _real_mask(values)
    candidates = np.concatenate([values.real[real], np.abs(values[~real])])
    return float(np.min(candidates))


@dataclass(frozen=True, eq=False)
class StaticDerivatives:
    """Effective static aerodynamics of the deformed vehicle at one (M, qbar, T).

    Attributes
    ----------
    mach, dynamic_pressure_pa, thrust_n : float
    rigid, effective : numpy.ndarray, shape (4, 2)
        d(CY, CN, Cm, Cn)/d(alpha, beta) [1/rad]: global model, and global model plus the
        increments of the static deformation.
    stiffness_matrix : numpy.ndarray, shape (2, 2)
        K_eff in the rotation angles, per qbar S D (see the module docstring).
    modal_deflection_m_per_rad : numpy.ndarray, shape (2 n, 2)
        d(zeta_1..n, eta_1..n)/d(alpha, beta) [m/rad] of the static deformation.
    modal_stiffness_min_s2 : float
        Smallest real part of the eigenvalues of the modal static stiffness -S_ee [1/s^2]
        (positive while the deformation at fixed attitude is stable).
    modal_divergence_margin_s2 : float
        :func:`divergence_margin` of the eigenvalues of -S_ee [1/s^2]: its zero is a real
        eigenvalue through zero (``det(-S_ee) = 0``), the modal static divergence.
    """

    mach: float
    dynamic_pressure_pa: float
    thrust_n: float
    rigid: np.ndarray
    effective: np.ndarray
    stiffness_matrix: np.ndarray
    modal_deflection_m_per_rad: np.ndarray
    modal_stiffness_min_s2: float
    modal_divergence_margin_s2: float = math.inf

    @property
    def stiffness_eigenvalues(self) -> np.ndarray:
        """Eigenvalues of K_eff, ascending by real part (complex if K_eff is not symmetric)."""
        values = np.linalg.eigvals(self.stiffness_matrix)
        values = values[np.argsort(values.real)]
        return values.real if np.all(values.imag == 0.0) else values

    @property
    def coupled_stiffness(self) -> float:
        """Smallest real part of the eigenvalues of K_eff (per qbar S D).

        The smallest eigenvalue when they are real; the common real part of a complex pair.
        """
        return smallest_stiffness(self.stiffness_matrix)

    @property
    def has_complex_pair(self) -> bool:
        """True when K_eff has a complex pair (possible when Cm_beta,eff Cn_alpha,eff > 0)."""
        return not bool(np.all(_real_mask(np.linalg.eigvals(self.stiffness_matrix))))

    @property
    def stiffness_determinant(self) -> float:
        """det K_eff (per (qbar S D)^2); it vanishes at coupled static divergence."""
        return float(np.linalg.det(self.stiffness_matrix))

    @property
    def coupled_divergence_margin(self) -> float:
        """:func:`divergence_margin` of K_eff: zero where a real eigenvalue goes through zero."""
        return divergence_margin(np.linalg.eigvals(self.stiffness_matrix))

    @property
    def pitch_stiffness(self) -> float:
        """-Cm_alpha,eff [1/rad] (the single-plane pitch stiffness per qbar S D)."""
        return float(self.stiffness_matrix[0, 0])

    @property
    def yaw_stiffness(self) -> float:
        """Cn_beta,eff [1/rad] (the single-plane yaw stiffness per qbar S D)."""
        return float(self.stiffness_matrix[1, 1])

    @property
    def cn_alpha(self) -> float:
        """CN_alpha,eff [1/rad]."""
        return float(self.effective[1, 0])

    @property
    def cy_beta(self) -> float:
        """CY_beta,eff [1/rad]."""
        return float(self.effective[0, 1])

    @property
    def static_margin_pitch(self) -> float:
        """SM_eff of the pitch plane, -Cm_alpha,eff / CN_alpha,eff [calibres]."""
        return _ratio(-self.effective[2, 0], self.effective[1, 0])

    @property
    def static_margin_yaw(self) -> float:
        """SM_eff of the yaw plane, Cn_beta,eff / (-CY_beta,eff) [calibres]."""
        return _ratio(self.effective[3, 1], -self.effective[0, 1])

    def margin(self, coupled: bool = True) -> float:
        """The static stability margin whose zero is divergence.

        Coupled: :attr:`coupled_divergence_margin` (the smallest eigenvalue of K_eff while
        they are real; zero only where a real eigenvalue goes through zero, not where a
        complex pair's real part does); single-plane: the smaller of the pitch and yaw
        stiffnesses. Negative whenever the modal static stiffness has lost a real eigenvalue.
        """
        if not self.modal_divergence_margin_s2 > 0.0:
            return -1.0
        if coupled:
            return self.coupled_divergence_margin
        return min(self.pitch_stiffness, self.yaw_stiffness)


def _ratio(numerator: float, denominator: float) -> float:
    return float(numerator / denominator) if denominator != 0.0 else math.nan


class _StaticSystem:
    """The static rows and columns of a model's term matrices (built once per model)."""

    def __init__(self, model):
        n, nt = model.layout.n_bending, model.layout.n_torsion
        P = model.n_parts
        terms = model.term_matrices
        rows_e = np.arange(2 * n)
        cols_e = np.concatenate([np.arange(n), 2 * n + np.arange(n)])
        cols_angle = 4 * n + 2 * nt + np.arange(2)
        rows_inc = model.n_out - 4 + np.arange(4)
        stiffness_terms = [0] + list(range(1, P + 1)) + [2 * P + 1, 2 * P + 2]
        picked = terms[stiffness_terms]
        self.model = model
        self.n = n
        self.n_parts = P
        self.ee = picked[:, rows_e][:, :, cols_e]         # (P + 3, 2n, 2n)
        self.ie = picked[:, rows_inc][:, :, cols_e]       # (P + 3, 4, 2n)
        self.ea = terms[1:P + 1][:, rows_e][:, :, cols_angle]  # (P, 2n, 2)
        self.area_m2 = model.reference_area_m2
        self.length_m = model.reference_length_m

    def derivatives(self, mach: float, dynamic_pressure_pa: float, thrust_n: float) -> StaticDerivatives:
        model = self.model
        motor_on = thrust_n > 0.0
        aero = model.aero
        weights = np.asarray(model.lift_part_weights(mach), dtype=float)
        qs = dynamic_pressure_pa * self.area_m2
        ca = float(aero.coefficients(0.0, 0.0, mach, motor_on)[0])
        coefficients = np.concatenate([[1.0], qs * weights, [thrust_n, -qs * ca]])
        rigid = rigid_derivatives(aero, mach, motor_on)
        if self.n == 0:
            effective = rigid.copy()
            deflection = np.zeros((0, 2))
            modal_min = modal_margin = math.inf
        else:
            s_ee = np.tensordot(coefficients, self.ee, axes=1)
            s_ie = np.tensordot(coefficients, self.ie, axes=1)
            a_ea = np.tensordot(weights, self.ea, axes=1)
            modal_eigenvalues = np.linalg.eigvals(-s_ee)
            modal_min = float(np.min(modal_eigenvalues.real))
            modal_margin = divergence_margin(modal_eigenvalues)
            try:
                xi = -np.linalg.solve(s_ee, a_ea)  # deflection per rad per (qbar S)
            except np.linalg.LinAlgError:
                xi = np.full_like(a_ea, np.nan)
                modal_min = modal_margin = 0.0
            increments = s_ie @ xi  # d(Fy, Fz, My, Mz)/d(alpha, beta) per (qbar S)
            elastic = np.array([increments[0], -increments[1], increments[2] / self.length_m,
                                increments[3] / self.length_m])
            effective = rigid + elastic
            deflection = qs * xi
        return StaticDerivatives(
            mach=float(mach), dynamic_pressure_pa=float(dynamic_pressure_pa), thrust_n=float(thrust_n),
            rigid=rigid, effective=effective, stiffness_matrix=rotation_stiffness(effective),
            modal_deflection_m_per_rad=deflection, modal_stiffness_min_s2=modal_min,
            modal_divergence_margin_s2=modal_margin,
        )


def _system(model) -> _StaticSystem:
    cached = getattr(model, "_flexvehicle_static_system", None)
    if cached is None:
        cached = _StaticSystem(model)
        try:
            model._flexvehicle_static_system = cached
        except AttributeError:  # pragma: no cover - slotted models
            pass
    return cached


def static_derivatives(model, mach: float, dynamic_pressure_pa: float, thrust_n: float = 0.0) -> StaticDerivatives:
    """Effective static derivatives and stiffness of the deformed vehicle (SPEC section 7).

    Parameters
    ----------
    model : flexvehicle.dynamics.FlexibleVehicleModel
        Built with the options of the analysis (see
        :func:`flexvehicle.stability.analysis_options`); ``paper_diagonal`` and the mode count
        act through its matrices.
    mach : float
        Mach number [-].
    dynamic_pressure_pa : float
        qbar [Pa], >= 0.
    thrust_n : float
        Thrust [N] (follower force at the nozzle; motor-on CA when > 0).

    Returns
    -------
    StaticDerivatives
    """
    mach = check_mach(mach)
    thrust_n = check_thrust(thrust_n)
    if not (math.isfinite(dynamic_pressure_pa) and dynamic_pressure_pa >= 0.0):
        raise InputError(f"dynamic_pressure_pa = {dynamic_pressure_pa!r} must be a finite number >= 0")
    return _system(model).derivatives(mach, float(dynamic_pressure_pa), thrust_n)


def effective_static_margin(model, mach: float, dynamic_pressures_pa, thrust_n: float = 0.0) -> dict:
    """SM_eff of both planes and the stiffnesses along a list of dynamic pressures.

    Returns
    -------
    dict of numpy.ndarray
        ``dynamic_pressure`` [Pa], ``static_margin_pitch``, ``static_margin_yaw`` [calibres],
        ``pitch_stiffness``, ``coupled_stiffness`` [1/rad, per qbar S D] and
        ``modal_stiffness_min`` [1/s^2].
    """
    values = np.asarray(dynamic_pressures_pa, dtype=float)
    rows = [static_derivatives(model, mach, float(q), thrust_n) for q in values]
    return {
        "dynamic_pressure": values,
        "static_margin_pitch": np.array([r.static_margin_pitch for r in rows]),
        "static_margin_yaw": np.array([r.static_margin_yaw for r in rows]),
        "pitch_stiffness": np.array([r.pitch_stiffness for r in rows]),
        "coupled_stiffness": np.array([r.coupled_stiffness for r in rows]),
        "modal_stiffness_min": np.array([r.modal_stiffness_min_s2 for r in rows]),
    }


@dataclass(frozen=True)
class QuasiStaticDivergence:
    """Where the effective static stiffness first vanishes.

    Attributes
    ----------
    dynamic_pressure_pa : float
        qbar_D [Pa]: 0 when the vehicle is already statically unstable at qbar -> 0 (rigid
        instability), ``inf`` when no loss was found up to the search limit.
    mechanism : str
        ``"vehicle"`` (a real eigenvalue of K_eff through zero, det K_eff = 0), ``"modal"``
        (the modal static stiffness loses a real eigenvalue first), ``"rigid"`` (a real
        eigenvalue of K_eff is not positive at qbar = 0) or ``"none"``.
    mach, thrust_n : float
    coupled : bool
        True for the coupled analysis, False for the single-plane one.
    n_bending_modes : int
    complex_crossing_pa : float
        Coupled analysis only: the lowest qbar [Pa] below ``dynamic_pressure_pa`` (and the
        search limit) where a complex pair of K_eff has its real part go through zero (0 when
        it is not positive at qbar = 0); ``inf`` when that does not happen. Not static
        divergence: judge it with the eigenvalue or time-domain analysis.
    """

    dynamic_pressure_pa: float
    mechanism: str
    mach: float
    thrust_n: float
    coupled: bool
    n_bending_modes: int
    complex_crossing_pa: float = math.inf


def quasi_static_divergence(model, mach: float, thrust_n: float = 0.0, coupled: bool = True,
                            max_dynamic_pressure_pa: float = DEFAULT_MAX_DYNAMIC_PRESSURE_PA) -> QuasiStaticDivergence:
    """Divergence dynamic pressure of the quasi-static analysis (SPEC section 7).

    The margin (:meth:`StaticDerivatives.margin`) is evaluated at qbar = 0 and on a geometric
    scan from 100 Pa (ratio 1.2) up to ``max_dynamic_pressure_pa``; the first sign change is
    refined with Brent's method to a relative 1e-10. The coupled margin vanishes only where a
    real eigenvalue of K_eff goes through zero (det K_eff = 0); a complex pair whose real part
    goes through zero on the way is refined the same way and reported as
    ``complex_crossing_pa``.

    Parameters
    ----------
    model : FlexibleVehicleModel
    mach : float
    thrust_n : float
    coupled : bool
        True: pitch and yaw together with the cross-derivatives; False: single-plane
        (cross-derivatives ignored, divergence at SM_eff = 0).
    max_dynamic_pressure_pa : float
        Upper end of the search [Pa].
    """
    from scipy.optimize import brentq

    mach = check_mach(mach)
    thrust_n = check_thrust(thrust_n)
    system = _system(model)
    n = model.layout.n_bending

    def margin(q):
        return system.derivatives(mach, q, thrust_n).margin(coupled)

    def real_part(q):
        return system.derivatives(mach, q, thrust_n).coupled_stiffness

    complex_crossing = math.inf

    def result(q, mechanism):
        return QuasiStaticDivergence(float(q), mechanism, mach, thrust_n, bool(coupled), n,
                                     complex_crossing if coupled else math.inf)

    start = system.derivatives(mach, 0.0, thrust_n)
    if not start.margin(coupled) > 0.0:
        return result(0.0, "rigid")
    if coupled and not start.coupled_stiffness > 0.0:
        complex_crossing = 0.0  # a complex pair with a real part <= 0 already at qbar = 0
    low, low_margin, low_real = 0.0, start.margin(coupled), start.coupled_stiffness
    q = SCAN_START_PA
    while q <= max_dynamic_pressure_pa * SCAN_RATIO:
        q_eval = min(q, max_dynamic_pressure_pa)
        at = system.derivatives(mach, q_eval, thrust_n)
        value = at.margin(coupled)
        if not value > 0.0:
            root = brentq(margin, low, q_eval, xtol=1e-300, rtol=1e-10) if low_margin > 0.0 else low
            at = system.derivatives(mach, root * (1.0 + 1e-8), thrust_n)
            return result(root, "modal" if not at.modal_divergence_margin_s2 > 0.0 else "vehicle")
        if coupled and math.isinf(complex_crossing) and low_real > 0.0 and not at.coupled_stiffness > 0.0:
            complex_crossing = float(brentq(real_part, low, q_eval, xtol=1e-300, rtol=1e-10))
        low, low_margin, low_real = q_eval, value, at.coupled_stiffness
        if q_eval >= max_dynamic_pressure_pa:
            break
        q *= SCAN_RATIO
    return result(math.inf, "none")


def one_mode_divergence(model, mach: float, thrust_n: float = 0.0, coupled: bool = True) -> float:
    """Closed-form quasi-static divergence pressure with the first bending mode only [Pa].

    With one mode per plane (modal integrals of c_na = sum_p w_p g_p, eq. 37:
    ``I_phi = int c_na phi``, ``I_pd = int c_na phi phi'``, ``I_xd = int c_na x phi'``; modal
    stiffness ``K_1 = M_1 w_1^2``; thrust terms ``c_T = phi_T phi'_T + G_T`` (follower and
    geometric stiffness) and moment arm ``m_T = phi_T + x_T phi'_T`` at the nozzle; the same
    ``c_D``, ``m_D`` for the axial force Fx = -qbar S CA at s_D when those options are on)::

        K_eff(qbar) = K_rigid + e(qbar) I,
        e(qbar) = I_phi (qbar S I_xd + T m_T + Fx m_D) / (D (K_1 + qbar S I_pd + T c_T + Fx c_D))

    the elastic loss being the same in both planes (axisymmetric vehicle). With ``lambda`` the
    smallest eigenvalue of K_rigid (coupled) or the smaller of -Cm_alpha and Cn_beta
    (single-plane), ``lambda + e = 0`` and the modal stiffness ``K_1 + ... = 0`` are linear in
    qbar (a complex pair of K_rigid stays complex, ``det(K_rigid + e I) > 0``: then only the
    modal root is a static divergence)::

        qbar S = -(lambda D (K_1 + T c_T) + I_phi T m_T)
                 / (lambda D (I_pd - CA c_D) + I_phi (I_xd - CA m_D))
        qbar S = -(K_1 + T c_T) / (I_pd - CA c_D)

    and qbar_D is the smaller positive root (0 if the vehicle is unstable at qbar = 0, ``inf``
    if neither root is positive). Without thrust the first gives
    ``qbar_D = -lambda D K_1 / (S (lambda D I_pd + I_phi I_xd))``.

    Parameters
    ----------
    model : FlexibleVehicleModel
        Any mode count >= 1 (only the first mode is used); its options say whether the
        axial-force follower and the geometric stiffness are on.
    mach, thrust_n : float
    coupled : bool
    """
    mach = check_mach(mach)
    thrust_n = check_thrust(thrust_n)
    modal = model.modal
    if modal.n_bending < 1:
        raise InputError("one_mode_divergence: the model carries no bending mode")
    options = model.options
    motor_on = thrust_n > 0.0
    weights = model.lift_part_weights(mach)
    i_phi = i_pd = i_xd = 0.0
    for part, weight in zip(model.lift_parts, weights):
        integrals = modal.part_integrals(part)
        i_phi += weight * float(integrals.phi[0])
        i_pd += weight * float(integrals.phi_dphi[0, 0])
        i_xd += weight * float(integrals.x_dphi[0])
    k1 = float(modal.bending_generalized_mass_kg[0] * modal.bending_omega_rad_s[0] ** 2)
    vehicle = model.vehicle

    def station_terms(station_m, follower):
        phi, dphi = (float(v[0, 0]) for v in modal.bending_at(np.array([station_m])))
        x = model.cg_station_m - station_m
        coupling = phi * dphi if follower else 0.0
        if options.geometric_stiffness:
            coupling += float(modal.geometric_stiffness(modal.unit_axial_load(station_m))[0, 0])
        arm = phi + x * dphi if follower else 0.0
        return coupling, arm

    c_t, m_t = station_terms(vehicle.nozzle_station_m, True)
    c_d, m_d = station_terms(vehicle.axial_force_station_m, options.axial_force_follower)
    ca = float(model.aero.coefficients(0.0, 0.0, mach, motor_on)[0])
    rigid = rotation_stiffness(rigid_derivatives(model.aero, mach, motor_on))
    lam = smallest_stiffness(rigid) if coupled else float(min(rigid[0, 0], rigid[1, 1]))
    complex_pair = coupled and not bool(np.all(_real_mask(np.linalg.eigvals(rigid))))
    d = model.reference_length_m
    area = model.reference_area_m2
    modal_0 = k1 + thrust_n * c_t
    if not modal_0 > 0.0 or (not complex_pair and not lam * d * modal_0 + i_phi * thrust_n * m_t > 0.0):
        return 0.0
    roots = []
    slope_vehicle = lam * d * (i_pd - ca * c_d) + i_phi * (i_xd - ca * m_d)
    if slope_vehicle != 0.0 and not complex_pair:
        roots.append(-(lam * d * modal_0 + i_phi * thrust_n * m_t) / slope_vehicle)
    slope_modal = i_pd - ca * c_d
    if slope_modal != 0.0:
        roots.append(-modal_0 / slope_modal)
    positive = [root / area for root in roots if root > 0.0]
    return min(positive) if positive else math.inf


def rigid_stability_lost_mach(aero, mach_range=(1.5, 4.9), coupled: bool = True, motor_on: bool = False,
                              n_scan: int = 200) -> float:
    """Lowest Mach number in ``mach_range`` where the rigid vehicle loses static stability.

    Coupled: the smallest eigenvalue of the rigid K (cross-derivatives included) reaches zero
    (Mach 3.935 for vehicle A's printed models); single-plane: -Cm_alpha or Cn_beta does.
    Returns ``nan`` when the vehicle stays stable over the range, and the range's lower end when
    it is unstable there already.
    """
    from scipy.optimize import brentq

    low, high = (float(v) for v in mach_range)
    if not (0.0 < low < high and math.isfinite(high)):
        raise InputError(f"mach_range = {mach_range!r} must be (low, high) with 0 < low < high")

    def margin(mach):
        rigid = rotation_stiffness(rigid_derivatives(aero, mach, motor_on))
        return smallest_stiffness(rigid) if coupled else float(min(rigid[0, 0], rigid[1, 1]))

    machs = np.linspace(low, high, n_scan)
    values = [margin(m) for m in machs]
    if not values[0] > 0.0:
        return low
    for m0, m1, v0, v1 in zip(machs[:-1], machs[1:], values[:-1], values[1:]):
        if not v1 > 0.0:
            return float(brentq(margin, m0, m1, xtol=1e-12)) if v0 > 0.0 else float(m0)
    return math.nan
