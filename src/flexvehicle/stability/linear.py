"""Linearized dynamics with the speed held: Jacobian, eigenvalues, divergence and flutter.

The speed-held system (SPEC section 7)
--------------------------------------
At a straight-flight operating point (:class:`~flexvehicle.stability.OperatingPoint`) with
gravity off, the loads depend on the body velocity, the rates and the elastic state only, not
on the position or the attitude. Holding the airspeed ``V = M a`` leaves the reduced state::

    z = (v, w, p, q, r, zeta_1..n, zeta_dot_1..n, eta_1..n, eta_dot_1..n, gamma_1..nt, gamma_dot_1..nt)

with ``u = sqrt(V^2 - v^2 - w^2)``. Its nonlinear dynamics come from
:meth:`flexvehicle.dynamics.FlexibleVehicleModel.rhs` itself, evaluated at the identity attitude
(body axes = inertial axes at that instant): ``dv/dt = a_y - (r u - p w)`` and
``dw/dt = a_z - (p v - q u)`` (eq. 26 in body axes, ``a`` the inertial acceleration of the
right-hand side less gravity), and the rate and elastic derivatives as the right-hand side gives
them. :class:`SpeedHeldSystem` is that map; the time-domain method integrates it and this
module linearizes it. With ``rigid=False`` only the elastic states are kept, the rigid motion
held at straight flight (for structural checks such as Beal's follower-force problem, whose
rigid modes are neutral).

Jacobian
--------
Central differences of the nonlinear map at ``z = 0``, with per-state steps ``h_j = delta s_j``
(``s_j``: V for v, w and the elastic rates, V / L for the body rates, L for the bending
coordinates, 1 rad for the twists, V / L for the twist rates). Every Jacobian is computed at
``delta`` and ``2 delta`` (default ``delta = 1e-6``); their largest column-wise relative
difference is the reported ``jacobian_consistency`` (truncation error is O(delta^2), round-off
O(eps / delta) relative to the columns). If it exceeds :data:`CONSISTENCY_TOLERANCE`, the steps
``1e-4`` and ``1e-8`` are tried and the most consistent pair is kept.

Stability boundaries
--------------------
The growth margin is the largest real part of the eigenvalues less ``1e-7`` times the largest
modulus (so that round-off around neutral undamped modes is not read as instability). The
boundary parameter (dynamic pressure by default, or thrust) is scanned geometrically (ratio
1.15), and the first sign change of the margin is refined with Brent's method to a relative
1e-7. The eigenvalue that crosses decides: real -> static divergence (a real eigenvalue through
zero), complex -> flutter (a pair into the right half-plane), with its frequency at onset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from .operating_point import OperatingPoint

#: Default relative finite-difference step of the Jacobian.
DEFAULT_RELATIVE_STEP = 1.0e-6
#: Largest acceptable relative difference between the Jacobians at delta and 2 delta.
CONSISTENCY_TOLERANCE = 1.0e-6
#: Real parts below this fraction of the largest eigenvalue modulus count as neutral.
NEUTRAL_TOLERANCE = 1.0e-7
#: Geometric step of the boundary scan.
SCAN_RATIO = 1.15
#: An eigenvalue with |Im| below this fraction of max(1, |lambda|) is real.
REAL_TOLERANCE = 1.0e-9


class SpeedHeldSystem:
    """The nonlinear speed-held dynamics ``dz/dt = f(z)`` of a model at an operating point.

    Parameters
    ----------
    model : flexvehicle.dynamics.FlexibleVehicleModel
        Built with the analysis options (:func:`~flexvehicle.stability.analysis_options`);
        gravity is removed here in any case.
    point : OperatingPoint
        Mach number, dynamic pressure (> 0), thrust and reference altitude.
    rigid : bool
        Keep the rigid states (v, w, p, q, r); False keeps the elastic states only.

    Attributes
    ----------
    names : tuple of str
        Names of the reduced states.
    scales : numpy.ndarray
        Characteristic size of every state (see the module docstring).
    size : int
    """

    def __init__(self, model, point: OperatingPoint, rigid: bool = True):
        if not point.dynamic_pressure_pa > 0.0:
            raise InputError(f"dynamic_pressure_pa = {point.dynamic_pressure_pa} must be > 0 for the dynamic analysis")
        self.model = model
        self.point = point
        self.rigid = bool(rigid)
        self.inputs = point.inputs()
        self.airspeed_m_s = point.airspeed_m_s
        layout = model.layout
        self.layout = layout
        self._template = np.zeros(layout.size)
        self._template[6] = 1.0
        self._template[3] = self.airspeed_m_s
        self._gravity = float(model.gravity_m_s2)
        n, nt = layout.n_bending, layout.n_torsion
        length = float(model.vehicle.length_m)
        speed = self.airspeed_m_s
        elastic_scales = np.concatenate([
            np.full(n, length), np.full(n, speed), np.full(n, length), np.full(n, speed),
            np.full(nt, 1.0), np.full(nt, speed / length),
        ])
        elastic_names = layout.names[13:]
        if self.rigid:
            self.names = ("v", "w", "p", "q", "r") + tuple(elastic_names)
            self.scales = np.concatenate([[speed, speed, speed / length, speed / length, speed / length], elastic_scales])
        else:
            self.names = tuple(elastic_names)
            self.scales = elastic_scales
        self.size = len(self.names)

    def full_state(self, z) -> np.ndarray:
        """The full state vector (identity attitude, origin) of a reduced state."""
        x = self._template.copy()
        if self.rigid:
            v, w = float(z[0]), float(z[1])
            x[3:6] = (math.sqrt(max(self.airspeed_m_s**2 - v * v - w * w, 0.0)), v, w)
            x[10:13] = z[2:5]
            x[13:] = z[5:]
        else:
            x[13:] = z
        return x

    def rhs(self, z) -> np.ndarray:
        """dz/dt of the speed-held vehicle (from ``model.rhs``)."""
        x = self.full_state(z)
        dx = self.model.rhs(0.0, x, self.inputs)
        if not self.rigid:
            return dx[13:].copy()
        u, v, w = x[3], x[4], x[5]
        p, q, r = x[10], x[11], x[12]
        dz = np.empty(self.size)
        dz[0] = dx[4] - (r * u - p * w)
        dz[1] = dx[5] - self._gravity - (p * v - q * u)
        dz[2:5] = dx[10:13]
        dz[5:] = dx[13:]
        return dz

    def jacobian(self, relative_step: float = DEFAULT_RELATIVE_STEP) -> np.ndarray:
        """Central-difference Jacobian at z = 0 with steps ``relative_step * scales``."""
        size = self.size
        jac = np.empty((size, size))
        z = np.zeros(size)
        for j in range(size):
            h = relative_step * self.scales[j]
            z[j] = h
            plus = self.rhs(z)
            z[j] = -h
            minus = self.rhs(z)
            z[j] = 0.0
            jac[:, j] = (plus - minus) / (2.0 * h)
        return jac


def jacobian_consistency(first: np.ndarray, second: np.ndarray) -> float:
    """Largest column-wise relative difference of two Jacobians (columns of zero norm skipped)."""
    norms = np.max(np.abs(first), axis=0)
    difference = np.max(np.abs(first - second), axis=0)
    used = norms > 0.0
    return float(np.max(difference[used] / norms[used])) if np.any(used) else 0.0


def checked_jacobian(system: SpeedHeldSystem, relative_step: float = DEFAULT_RELATIVE_STEP):
    """Jacobian at ``relative_step`` checked against the one at twice the step.

    Returns
    -------
    jacobian : numpy.ndarray
    step : float
        The relative step used.
    consistency : float
        Relative difference to the Jacobian at twice the step.
    """
    best = None
    for step in (relative_step, 1.0e-4, 1.0e-8):
        first = system.jacobian(step)
        consistency = jacobian_consistency(first, system.jacobian(2.0 * step))
        if best is None or consistency < best[2]:
            best = (first, step, consistency)
        if consistency <= CONSISTENCY_TOLERANCE:
            break
    return best


def growth_margin(eigenvalues: np.ndarray) -> float:
    """Largest real part less NEUTRAL_TOLERANCE times the largest modulus [1/s]."""
    if eigenvalues.size == 0:
        return -math.inf
    return float(np.max(eigenvalues.real) - NEUTRAL_TOLERANCE * np.max(np.abs(eigenvalues)))


@dataclass(frozen=True, eq=False)
class LinearizedSystem:
    """The speed-held system linearized at an operating point.

    Attributes
    ----------
    point : OperatingPoint
    names : tuple of str
        Reduced state names, the rows and columns of ``jacobian``.
    jacobian : numpy.ndarray
    eigenvalues : numpy.ndarray (complex)
        Sorted by descending real part.
    relative_step : float
        Finite-difference step used (relative to the state scales).
    jacobian_consistency : float
        Relative difference to the Jacobian at twice the step.
    equilibrium_residual : float
        max |f(0) / scale| [1/s]: how far z = 0 is from an equilibrium (0 for a symmetric
        vehicle; a model with, e.g., Cm_0 != 0 is linearized about a point that is not trimmed).
    """

    point: OperatingPoint
    names: tuple
    jacobian: np.ndarray
    eigenvalues: np.ndarray
    relative_step: float
    jacobian_consistency: float
    equilibrium_residual: float

    @property
    def growth_margin(self) -> float:
        """:func:`growth_margin` of the eigenvalues [1/s]."""
        return growth_margin(self.eigenvalues)

    @property
    def stable(self) -> bool:
        """True when no eigenvalue lies in the right half-plane (beyond the neutral tolerance)."""
        return self.growth_margin <= 0.0


def linearize(model, point: OperatingPoint, rigid: bool = True, check: bool = True,
              relative_step: float = DEFAULT_RELATIVE_STEP) -> LinearizedSystem:
    """Jacobian and eigenvalues of the speed-held system at ``point`` (SPEC section 7).

    Parameters
    ----------
    model : FlexibleVehicleModel
    point : OperatingPoint
    rigid : bool
        Keep the rigid states (True) or the elastic ones only.
    check : bool
        Compute the consistency against twice the step (and retry other steps if needed);
        False computes a single Jacobian (consistency reported as nan).
    relative_step : float
    """
    system = SpeedHeldSystem(model, point, rigid)
    if check:
        jac, step, consistency = checked_jacobian(system, relative_step)
    else:
        jac, step, consistency = system.jacobian(relative_step), relative_step, math.nan
    eigenvalues = np.linalg.eigvals(jac)
    eigenvalues = eigenvalues[np.argsort(-eigenvalues.real, kind="stable")]
    residual = float(np.max(np.abs(system.rhs(np.zeros(system.size)) / system.scales))) if system.size else 0.0
    return LinearizedSystem(point, system.names, jac, eigenvalues, float(step), float(consistency), residual)


def eigenvalues_along(model, point: OperatingPoint, values, parameter: str = "dynamic_pressure_pa",
                      rigid: bool = True) -> np.ndarray:
    """Eigenvalues of the speed-held system along values of one parameter.

    Returns
    -------
    numpy.ndarray, complex, shape (len(values), size)
        Each row sorted by descending real part.
    """
    rows = [linearize(model, point.with_value(parameter, float(value)), rigid, check=False).eigenvalues
            for value in values]
    return np.array(rows)


@dataclass(frozen=True)
class EigenBoundary:
    """First loss of stability of the linearized speed-held system along a parameter.

    Attributes
    ----------
    parameter : str
        ``"dynamic_pressure_pa"`` or ``"thrust_n"`` (or another OperatingPoint field).
    value : float
        The critical value (qbar_D [Pa] or T [N]); 0 if the system is unstable at the scan's
        lower end already (``unstable_at_start``), ``inf`` if stable up to the upper end.
    kind : str
        ``"divergence"`` (a real eigenvalue through zero), ``"flutter"`` (a complex pair into
        the right half-plane) or ``"none"``.
    frequency_hz : float
        |Im lambda| / 2 pi of the crossing eigenvalue at onset (0 for divergence).
    eigenvalue : complex
        The crossing eigenvalue just beyond the boundary.
    unstable_at_start : bool
    jacobian_consistency : float
        Of the Jacobian at the boundary.
    point : OperatingPoint
        The operating point at the boundary.
    """

    parameter: str
    value: float
    kind: str
    frequency_hz: float
    eigenvalue: complex
    unstable_at_start: bool
    jacobian_consistency: float
    point: OperatingPoint


def _classify(eigenvalues: np.ndarray) -> tuple[str, float, complex]:
    index = int(np.argmax(eigenvalues.real))
    value = complex(eigenvalues[index])
    if abs(value.imag) <= REAL_TOLERANCE * max(1.0, abs(value)):
        return "divergence", 0.0, value
    return "flutter", abs(value.imag) / (2.0 * math.pi), value


def eigen_boundary(model, point: OperatingPoint, parameter: str = "dynamic_pressure_pa",
                   lower: float | None = None, upper: float | None = None, rigid: bool = True,
                   scan_ratio: float = SCAN_RATIO) -> EigenBoundary:
    """Lowest value of ``parameter`` where the speed-held system becomes unstable.

    Parameters
    ----------
    model : FlexibleVehicleModel
    point : OperatingPoint
        The other parameters of the operating point (its value of ``parameter`` is ignored).
    parameter : str
        ``"dynamic_pressure_pa"`` (default; divergence and flutter pressure) or ``"thrust_n"``
        (critical follower thrust), or any other numeric OperatingPoint field.
    lower, upper : float, optional
        Scan range; defaults 1e4 to 1e8 Pa for the dynamic pressure, 1 N to 1e8 N for the
        thrust.
    rigid : bool
        Keep the rigid states (see :class:`SpeedHeldSystem`).
    scan_ratio : float
        Geometric step of the scan (> 1).
    """
    from scipy.optimize import brentq

    defaults = {"dynamic_pressure_pa": (1.0e4, 1.0e8), "thrust_n": (1.0, 1.0e8)}
    low_default, high_default = defaults.get(parameter, (None, None))
    lower = low_default if lower is None else float(lower)
    upper = high_default if upper is None else float(upper)
    if lower is None or upper is None or not (0.0 < lower < upper and math.isfinite(upper)):
        raise InputError(f"eigen_boundary: need 0 < lower < upper for {parameter}, got {lower!r}, {upper!r}")
    if not (math.isfinite(scan_ratio) and scan_ratio > 1.0):
        raise InputError(f"scan_ratio = {scan_ratio!r} must be > 1")

    def system_at(value):
        return linearize(model, point.with_value(parameter, value), rigid, check=False)

    def margin(value):
        return system_at(value).growth_margin

    def finish(value, unstable_at_start):
        beyond = system_at(value * (1.0 + 1.0e-6))
        kind, frequency, eigenvalue = _classify(beyond.eigenvalues)
        at = linearize(model, point.with_value(parameter, value), rigid, check=True)
        reported = 0.0 if unstable_at_start else float(value)
        return EigenBoundary(parameter, reported, kind, frequency, eigenvalue, unstable_at_start,
                             at.jacobian_consistency, at.point)

    previous, previous_margin = lower, margin(lower)
    if previous_margin > 0.0:
        return finish(lower, True)
    value = lower
    while value < upper:
        value = min(value * scan_ratio, upper)
        current = margin(value)
        if current > 0.0:
            root = brentq(margin, previous, value, xtol=1e-300, rtol=1e-7)
            # Brent returns a point within the tolerance on either side; report the stable side.
            return finish(root, False)
        previous, previous_margin = value, current
    at = linearize(model, point.with_value(parameter, upper), rigid, check=True)
    return EigenBoundary(parameter, math.inf, "none", math.nan, complex(math.nan, math.nan), False,
                         at.jacobian_consistency, at.point)
