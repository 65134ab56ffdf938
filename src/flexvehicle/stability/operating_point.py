"""The straight-flight operating point of the stability analysis (SPEC section 7).

Every stability method looks at the vehicle in straight flight at ``alpha = beta = 0``, rates and
elastic coordinates zero, gravity off, the speed held: ``V = M a(altitude)`` with the speed of
sound of the U.S. Standard Atmosphere 1976 at a reference altitude (sea level by default), and
the dynamic pressure ``qbar`` set through the air density ``rho = 2 qbar / V^2``. The quasi-static
method needs only ``(M, qbar, T)``; the eigenvalue and time-domain methods also depend on ``V``
(pitch damping and the normal-force lag scale with ``1 / V``).

Axial-load terms (SPEC section 4): with the speed held the axial equilibrium is undefined, so the
follower action of the axial aerodynamic force and the geometric stiffness of the axial load are
off unless a thrust is given; :func:`analysis_options` applies that rule.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ..atmosphere import us1976_scalar
from ..dynamics import MACH_RANGE, FlightInputs, ModelOptions
from ..errors import InputError


def analysis_options(options: ModelOptions | None = None, thrust_n: float = 0.0) -> ModelOptions:
    """Model options for a stability analysis at thrust ``thrust_n`` [N].

    Gravity is always off. Without thrust (``thrust_n == 0``) the axial-force follower and the
    geometric stiffness are switched off (SPEC sections 4 and 7); with a thrust they stay as
    given (on by default).

    Parameters
    ----------
    options : ModelOptions, optional
        The options to start from (defaults: 3 bending modes per plane, 1 torsion mode).
    thrust_n : float
        Thrust [N], >= 0.
    """
    options = options or ModelOptions()
    thrust_n = check_thrust(thrust_n)
    changes = {"gravity": False}
    if thrust_n == 0.0:
        changes.update(axial_force_follower=False, geometric_stiffness=False)
    return replace(options, **changes).validated()


#: Largest thrust [N] of an analysis: 30 times a Saturn V first stage; beyond it the axial-load
#: terms only overflow.
MAX_THRUST_N = 1.0e9


def check_thrust(thrust_n: float) -> float:
    """Return ``thrust_n`` as a float after checking it is finite and >= 0."""
    if isinstance(thrust_n, bool) or not isinstance(thrust_n, (int, float)) or not math.isfinite(thrust_n):
        raise InputError(f"thrust_n = {thrust_n!r} must be a finite number")
    if thrust_n < 0.0:
        raise InputError(f"thrust_n = {thrust_n} must be >= 0")
    if thrust_n > MAX_THRUST_N:
        raise InputError(f"thrust_n = {thrust_n:g} N must be at most {MAX_THRUST_N:g} N")
    return float(thrust_n)


def check_mach(mach: float) -> float:
    """Return ``mach`` as a float after checking it is finite and within :data:`MACH_RANGE`."""
    if isinstance(mach, bool) or not isinstance(mach, (int, float)) or not (math.isfinite(mach) and mach > 0.0):
        raise InputError(f"mach = {mach!r} must be a finite number > 0")
    low, high = MACH_RANGE
    if not low <= mach <= high:
        raise InputError(f"mach = {mach!r} must be within [{low:g}, {high:g}]")
    return float(mach)


@dataclass(frozen=True)
class OperatingPoint:
    """Straight flight with the speed held: Mach number, dynamic pressure, thrust, altitude.

    Attributes
    ----------
    mach : float
        Mach number M [-], > 0.
    dynamic_pressure_pa : float
        qbar [Pa], >= 0 (the methods that integrate or linearize need > 0).
    thrust_n : float
        Thrust T [N] at the nozzle (follower force), >= 0; the motor-on axial-force model is
        used when T > 0.
    altitude_m : float
        Reference altitude [m] for the speed of sound (sea level by default).
    """

    mach: float
    dynamic_pressure_pa: float
    thrust_n: float = 0.0
    altitude_m: float = 0.0

    def __post_init__(self):
        check_mach(self.mach)
        q = self.dynamic_pressure_pa
        if isinstance(q, bool) or not isinstance(q, (int, float)) or not (math.isfinite(q) and q >= 0.0):
            raise InputError(f"dynamic_pressure_pa = {q!r} must be a finite number >= 0")
        check_thrust(self.thrust_n)
        if not (isinstance(self.altitude_m, (int, float)) and math.isfinite(self.altitude_m)):
            raise InputError(f"altitude_m = {self.altitude_m!r} must be a finite number")
        us1976_scalar(float(self.altitude_m))  # raises InputError outside 0..86 km

    @property
    def speed_of_sound_m_s(self) -> float:
        """Speed of sound a [m/s] at the reference altitude (US 1976)."""
        return float(us1976_scalar(float(self.altitude_m)).speed_of_sound)

    @property
    def airspeed_m_s(self) -> float:
        """V = M a [m/s]."""
        return self.mach * self.speed_of_sound_m_s

    @property
    def air_density_kg_m3(self) -> float:
        """rho = 2 qbar / V^2 [kg/m^3]."""
        return 2.0 * self.dynamic_pressure_pa / self.airspeed_m_s**2

    @property
    def motor_on(self) -> bool:
        """True when a thrust is given (selects the motor-on CA model, eq. 77)."""
        return self.thrust_n > 0.0

    def inputs(self) -> FlightInputs:
        """The FlightInputs of this point (no wind)."""
        return FlightInputs(float(self.thrust_n), self.motor_on, self.air_density_kg_m3, self.speed_of_sound_m_s)

    def with_value(self, parameter: str, value: float) -> "OperatingPoint":
        """A copy with ``dynamic_pressure_pa``, ``thrust_n``, ``mach`` or ``altitude_m`` changed."""
        if parameter not in ("dynamic_pressure_pa", "thrust_n", "mach", "altitude_m"):
            raise InputError(f"parameter = {parameter!r} must be dynamic_pressure_pa, thrust_n, mach or altitude_m")
        return replace(self, **{parameter: float(value)})
