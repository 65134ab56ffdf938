"""Equations of motion of the flexible vehicle (SPEC section 4; paper eqs. 20-37 and 60-76).

The vehicle is a rigid 6-DOF body (NED position, inertial velocity, Euler parameters, body
rates) with, in mean axes, ``n`` free-free bending modes in each of the two lateral planes and
``n_t`` torsion modes. Everything the right-hand side needs is precomputed by
:class:`FlexibleVehicleModel`; :meth:`FlexibleVehicleModel.rhs` is a pure function of
``(t, state, inputs)`` for fixed parameters.

Loads (SPEC section 4)
----------------------
* Global aerodynamics from the GANAM model at the CG's (alpha, beta, Mach) (eqs. 77-83):
  ``Fx = -qbar S CA``, ``Fy = qbar S CY``, ``Fz = -qbar S CN``, moments ``qbar S D (Cl, Cm, Cn)``.
* Strip-theory increments: the distributed load ``f_z(s) = -qbar S c_na(s) alpha(s)`` with the
  local angle (eq. 36, yaw-rate sign corrected)::

      alpha(s) = alpha + d(delta_z)/ds + (d(delta_z)/dt) / V - q x(s) / V
      beta(s)  = beta  + d(delta_y)/ds + (d(delta_y)/dt) / V + r x(s) / V

  whose part beyond the rigid (alpha, beta) is added to the rigid-body forces and moments
  (``dFz = int f_z' ds``, ``dMy = -int x f_z' ds``, ``dFy = int f_y' ds``, ``dMz = int x f_y' ds``)
  and whose whole is the generalized force of the bending modes (eqs. 17-18, 34-35).
  The lift-slope distribution ``c_na(s) = sum_p w_p g_p(s)`` [1/(m rad)] has its part weights
  set at every call from the aerodynamic model's CN_alpha(M) and static margin SM(M)
  (SPEC section 6), so that strip theory and the global model agree at the current Mach number.
* Follower thrust ``T`` at the nozzle along the deformed tangent, and (option
  ``axial_force_follower``) the axial aerodynamic force at its station, with their moment arms
  and generalized forces; geometric stiffness of the axial load (option ``geometric_stiffness``)
  from d'Alembert equilibrium with the axial inertia.
* Fin roll damping ``Mx = qbar S D Clp (p + sum gamma_dot_j theta_j(s_fin)) D / (2 V)``; the roll
  moment and the damping load the torsion modes at the fin station.
* Fin control (SPEC section 10; inputs ``fin_pitch``, ``fin_yaw``, ``fin_roll`` [rad]): a point
  force at the fin station, ``F_z = -qbar S CN_delta fin_pitch``, ``F_y = qbar S CY_delta fin_yaw``,
  with moments ``My = -x(s_fin) F_z``, ``Mz = x(s_fin) F_y`` about the CG and generalized forces
  ``phi_i(s_fin) F_z`` and ``phi_i(s_fin) F_y`` (the "tail-wags-dog" path), and a roll moment
  ``qbar S D Cl_delta fin_roll`` that joins the fin roll moment (rigid roll and torsion at the fin
  station). The derivatives are the vehicle data's ``fin_*_delta_per_rad``. With the fins at zero
  none of this is evaluated: every result is bit for bit that of the model without fins.
* Gravity along +z of the NED frame.

Thrust misalignment and CG offset (options ``thrust_misalignment_pitch_rad`` = delta_p,
``thrust_misalignment_yaw_rad`` = delta_y, ``cg_offset_y_m`` = y_c, ``cg_offset_z_m`` = z_c;
beyond the paper, for the dispersions of SPEC section 13). The thrust line is tilted from the
nozzle's axis by two angles, those of its projections on the nozzle frame's x-z and x-y planes,
so that its unit direction in the nozzle frame is::

    d = (1, tan delta_y, tan delta_p) / sqrt(1 + tan^2 delta_p + tan^2 delta_y)

(one angle alone gives exactly ``(cos delta, sin delta)``: axial ``T cos delta``, lateral
``T sin delta``). The nozzle frame turns with the deflected tangent, so the force at the
nozzle is, to first order in the slopes as SPEC section 4's follower term::

    F_T = T (d_x, d_y - d_x d(delta_y)/ds(s_T), d_z - d_x d(delta_z)/ds(s_T))

(neglected: the axial change ``T (d_y delta_y' + d_z delta_z')``, a product of the small
misalignment and the small slope, as the follower term neglects ``T (1 - cos slope)``). Hence
the follower terms of SPEC section 4 take the coefficient ``T d_x`` instead of ``T`` (rigid
lateral force, moment with the nozzle deflection, generalized forces
``-T d_x phi_i'(s_T) zeta`` and the geometric stiffness of the axial load ``T d_x``), and the
lateral components act at the nozzle like the fin force (``x_n = s_cg - s_T`` < 0)::

    F_y += T d_y,  F_z += T d_z,  M_y -= x_n T d_z,  M_z += x_n T d_y,
    Q_zeta_i += phi_i(s_T) T d_z,  Q_eta_i += phi_i(s_T) T d_y

so a pitch misalignment alone gives ``F_z = T sin delta_p`` and the nose-up moment
``M_y = T l_n sin delta_p`` with the arm ``l_n = s_T - s_cg``; a yaw misalignment is its mirror
(``F_y = T sin delta_y``, ``M_z = -T l_n sin delta_y``). The roll moment of the lateral
components about the deflected nozzle (deflection times misalignment) is neglected.

A lateral CG offset puts the CG (and the mass line: every mass element moves by the same
(y_c, z_c), so the inertias about the CG, the modes and the mean axes are unchanged) beside the
body axis on which the aerodynamic, thrust and fin loads act. The axial force along the axis,
``F_x = T d_x + Fx_aero`` (thrust and axial aerodynamic force), then has the arm
``(-y_c, -z_c)`` about the CG: ``M_y -= z_c F_x``, ``M_z += y_c F_x`` (a CG below the axis,
z_c > 0, and a forward thrust pitch the nose down: ``-T z_c``). Neglected, and said so in the
manual: the roll moment of the lateral loads about the offset CG (``-y_c F_z + z_c F_y``: the
offset times the small lateral forces; it would also need the torque distribution on the
structure), the change of the air data by ``omega x r_c`` (1e-5 rad), and the products of
inertia of an offset mass line (its inertias about the CG are those of the axisymmetric line).
Gravity acts at the CG (no moment); the GANAM moments are about the CG station on the axis and
the normal and side forces' arms about the offset CG differ only by the neglected roll part. An
axial CG shift is not an option: it changes the mass distribution, hence the modes; give it
through the vehicle data (the mass distribution of the vehicle file). With all four values
zero none of this is evaluated and every result is bit for bit that of the model without them.

Rigid body: ``m dV_I/dt = C_B^I F_B + m g`` (eqs. 26, 60-66) and
``I domega/dt + omega x (I omega) = M_B`` with ``I = diag(I_x, I, I)`` about the CG. The paper's
second-order elastic inertia terms of eqs. (23)-(25) (products of modal coordinates with the
rates) are neglected, as SPEC section 4 says. Elastic modes (eqs. 20-22, the typo
"2 p p_dot_i" read as ``2 p eta_dot_i``)::

    zeta_dd + 2 mu w zeta_d + 2 p eta_d + (w^2 - p^2 - q^2) zeta + (q r + p_dot) eta = Q_zeta / M
    eta_dd  + 2 mu w eta_d  - 2 p zeta_d + (w^2 - p^2 - r^2) eta + (q r - p_dot) zeta = Q_eta / M
    gamma_dd + 2 nu psi gamma_d + (psi^2 - p^2 - (q^2 + r^2)/2) gamma = Q_gamma / J

How a call is organised
-----------------------
Every elastic and strip-theory term is a scalar coefficient (``qbar S w_p``, ``qbar S w_p / V``,
``T``, ``Fx``, ``p``, ``p^2 + q^2``, ...) times a constant matrix times the vector
``y = [zeta, zeta_d, eta, eta_d, gamma, gamma_d, alpha, beta, q, r, 1]``. The constant matrices
are stacked once (:attr:`FlexibleVehicleModel.term_matrices`); a call forms the coefficient
vector ``c`` and evaluates ``c @ (stack @ y)``: the modal accelerations and the four strip and
follower increments (Fy, Fz, My, Mz) in two small matrix products.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from . import aero as aero_module
from . import quaternion as quat
from . import structure
from . import vehicle as vehicle_module
from .constants import STANDARD_GRAVITY_M_S2
from .errors import InputError
from .limits import MAX_THRUST_N
from .integrate import renormalize_quaternion, rk4_step

#: Largest thrust misalignment angle accepted [rad] (11.5 deg: a misalignment, not thrust vectoring).
MAX_THRUST_MISALIGNMENT_RAD = 0.2

#: Largest mode counts the FMU interface carries (SPEC section 8).
MAX_BENDING_MODES = 6
MAX_TORSION_MODES = 3


# ---------------------------------------------------------------------------------------------
# State layout
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class StateLayout:
    """Names and positions of the state vector (SPEC section 4), length ``13 + 4 n + 2 n_t``.

    Order: ``north, east, down`` [m] (NED position), ``v_north, v_east, v_down`` [m/s] (inertial
    velocity), ``quat_a .. quat_d`` (Euler parameters), ``p, q, r`` [rad/s], then
    ``zeta_1..n`` [m], ``zeta_dot_1..n`` [m/s] (pitch-plane bending, deflection along +z),
    ``eta_1..n``, ``eta_dot_1..n`` (yaw plane, along +y), ``gamma_1..n_t`` [rad],
    ``gamma_dot_1..n_t`` [rad/s] (torsion). Modal coordinates are nose deflections (modes have
    unit nose value) in metres, or nose twist in radians.
    """

    n_bending: int = 0
    n_torsion: int = 0

    POSITION = slice(0, 3)
    VELOCITY = slice(3, 6)
    QUATERNION = slice(6, 10)
    RATES = slice(10, 13)
    RIGID_SIZE = 13

    @property
    def size(self) -> int:
        """Length of the state vector."""
        return 13 + 4 * self.n_bending + 2 * self.n_torsion

    def _block(self, index: int, length: int) -> slice:
        start = 13 + index * self.n_bending
        return slice(start, start + length)

    @property
    def zeta(self) -> slice:
        return self._block(0, self.n_bending)

    @property
    def zeta_dot(self) -> slice:
        return self._block(1, self.n_bending)

    @property
    def eta(self) -> slice:
        return self._block(2, self.n_bending)

    @property
    def eta_dot(self) -> slice:
        return self._block(3, self.n_bending)

    @property
    def gamma(self) -> slice:
        start = 13 + 4 * self.n_bending
        return slice(start, start + self.n_torsion)

    @property
    def gamma_dot(self) -> slice:
        start = 13 + 4 * self.n_bending + self.n_torsion
        return slice(start, start + self.n_torsion)

    @property
    def names(self) -> tuple[str, ...]:
        """Name of every state element, in order."""
        rigid = ("north", "east", "down", "v_north", "v_east", "v_down",
                 "quat_a", "quat_b", "quat_c", "quat_d", "p", "q", "r")
        n, nt = self.n_bending, self.n_torsion
        modes = [f"{base}_{i + 1}" for base in ("zeta", "zeta_dot", "eta", "eta_dot") for i in range(n)]
        torsion = [f"{base}_{j + 1}" for base in ("gamma", "gamma_dot") for j in range(nt)]
        return rigid + tuple(modes) + tuple(torsion)

    @property
    def units(self) -> dict[str, str]:
        """Unit of every state element."""
        units = {"north": "m", "east": "m", "down": "m"}
        return {name: units.get(name) or output_unit(name) for name in self.names}

    def unpack(self, state) -> dict[str, np.ndarray]:
        """Views of the state by block: position, velocity, quaternion, rates, zeta, ..."""
        state = np.asarray(state)
        return {
            "position": state[self.POSITION],
            "velocity": state[self.VELOCITY],
            "quaternion": state[self.QUATERNION],
            "rates": state[self.RATES],
            "zeta": state[self.zeta],
            "zeta_dot": state[self.zeta_dot],
            "eta": state[self.eta],
            "eta_dot": state[self.eta_dot],
            "gamma": state[self.gamma],
            "gamma_dot": state[self.gamma_dot],
        }


#: Units of the derived outputs of :meth:`FlexibleVehicleModel.outputs` (SPEC section 8).
OUTPUT_UNITS = {
    "north": "m", "east": "m", "altitude": "m",
    "v_north": "m/s", "v_east": "m/s", "v_down": "m/s",
    "u": "m/s", "v": "m/s", "w": "m/s",
    "p": "rad/s", "q": "rad/s", "r": "rad/s",
    "quat_a": "1", "quat_b": "1", "quat_c": "1", "quat_d": "1",
    "roll": "rad", "pitch": "rad", "yaw": "rad",
    "alpha": "rad", "beta": "rad", "mach": "1",
    "dynamic_pressure": "Pa", "airspeed": "m/s",
    "nose_deflection_y": "m", "nose_deflection_z": "m", "nose_twist": "rad",
    "static_margin": "1",
    "aero_force_x": "N", "aero_force_y": "N", "aero_force_z": "N",
    "aero_moment_x": "N.m", "aero_moment_y": "N.m", "aero_moment_z": "N.m",
    "imu_p": "rad/s", "imu_q": "rad/s", "imu_r": "rad/s",
    "imu_ax": "m/s2", "imu_ay": "m/s2", "imu_az": "m/s2",
}


def output_unit(name: str) -> str:
    """Unit of a derived output or state element name (modal coordinates included)."""
    if name in OUTPUT_UNITS:
        return OUTPUT_UNITS[name]
    if name.startswith(("zeta_dot_", "eta_dot_")):
        return "m/s"
    if name.startswith(("zeta_", "eta_")):
        return "m"
    if name.startswith("gamma_dot_"):
        return "rad/s"
    if name.startswith("gamma_"):
        return "rad"
    raise KeyError(name)


# ---------------------------------------------------------------------------------------------
# Inputs, options, initial conditions
# ---------------------------------------------------------------------------------------------
class FlightInputs(NamedTuple):
    """The inputs the environment feeds the vehicle (the FlexibleVehicle FMU's inputs).

    Attributes
    ----------
    thrust_n : float
        Motor thrust [N], along the deformed tangent at the nozzle (tilted from it by the
        options' thrust misalignment, if any).
    motor_on : bool
        Selects the motor-on or motor-off axial-force model (eqs. 77-78).
    air_density_kg_m3 : float
        Air density [kg/m^3].
    speed_of_sound_m_s : float
        Speed of sound [m/s].
    wind_north_m_s, wind_east_m_s, wind_down_m_s : float
        Wind velocity in the NED frame [m/s].
    fin_pitch_rad, fin_yaw_rad, fin_roll_rad : float
        Equivalent fin deflections of the cruciform tail [rad] (SPEC section 10): positive
        ``fin_pitch`` pushes the tail up (nose down), positive ``fin_yaw`` pushes the tail
        toward +y (nose left), positive ``fin_roll`` rolls right.
    """

    thrust_n: float
    motor_on: bool
    air_density_kg_m3: float
    speed_of_sound_m_s: float
    wind_north_m_s: float = 0.0
    wind_east_m_s: float = 0.0
    wind_down_m_s: float = 0.0
    fin_pitch_rad: float = 0.0
    fin_yaw_rad: float = 0.0
    fin_roll_rad: float = 0.0


def check_inputs(inputs: FlightInputs, names=FlightInputs._fields) -> None:
    """Raise :class:`InputError` naming the first input that is non-finite or impossible.

    Parameters
    ----------
    inputs : FlightInputs
    names : sequence of str, optional
        The names to use in the message, one per field (e.g. the FMU's variable names).
    """
    for name, value in zip(names, inputs):
        if not isinstance(value, (bool, np.bool_)) and not math.isfinite(float(value)):
            raise InputError(f"input {name} = {value} is not finite")
    if not 0.0 <= inputs.thrust_n <= MAX_THRUST_N:  # a motor file refuses negative thrust too
        raise InputError(f"input {names[0]} = {inputs.thrust_n:g} N must be within [0, {MAX_THRUST_N:g}] N")
    if not inputs.air_density_kg_m3 > 0.0:
        raise InputError(f"input {names[2]} = {inputs.air_density_kg_m3} must be > 0")
    if not inputs.speed_of_sound_m_s > 0.0:
        raise InputError(f"input {names[3]} = {inputs.speed_of_sound_m_s} must be > 0")


@dataclass(frozen=True)
class ModelOptions:
    """Modelling choices of :class:`FlexibleVehicleModel`.

    Attributes
    ----------
    elastic : bool
        False gives the rigid vehicle from the same code: no elastic states, the strip-theory
        rate terms (pitch and yaw damping) kept.
    n_bending_modes, n_torsion_modes : int
        Modes per bending plane and torsion modes (ignored when ``elastic`` is False).
    bending_damping_ratio, torsion_damping_ratio : float or None
        Modal damping ratios mu_i, nu_j; None takes the vehicle file's values.
    stiffness_scale : float
        Factor on EI and GJ.
    n_elements : int
        Finite elements of the modal analysis.
    paper_diagonal : bool
        Use only the diagonals of the modal coupling matrices (the paper's I_1..I_6, eq. 37)
        instead of the full matrices.
    axial_force_follower : bool
        The axial aerodynamic force acts as a follower force at its station (moment arm and
        generalized forces); otherwise it acts along the body x axis at the CG.
    geometric_stiffness : bool
        Geometric stiffness of the axial load of thrust, axial aerodynamic force and axial
        inertia (SPEC section 4).
    gravity : bool
        Gravity on (off in the stability analysis).
    imu_station_m : float or None
        Station of the inertial sensors [m] (SPEC section 10); None takes the vehicle data's.
    thrust_misalignment_pitch_rad, thrust_misalignment_yaw_rad : float
        Angles [rad] of the thrust line to the nozzle's (deflected) axis, projected on the
        body's x-z and x-y planes: positive pitch tilts the thrust toward +z (a nose-up moment
        for a nozzle aft of the CG), positive yaw toward +y (nose left). Within
        [-0.2, 0.2] rad (see the module docstring, "Thrust misalignment and CG offset").
    cg_offset_y_m, cg_offset_z_m : float
        Lateral offset [m] of the CG (and the mass line) from the body axis on which the
        aerodynamic, thrust and fin loads act, along body y and z; within the body radius.
    """

    elastic: bool = True
    n_bending_modes: int = 3
    n_torsion_modes: int = 1
    bending_damping_ratio: float | None = None
    torsion_damping_ratio: float | None = None
    stiffness_scale: float = 1.0
    n_elements: int = 200
    paper_diagonal: bool = False
    axial_force_follower: bool = True
    geometric_stiffness: bool = True
    gravity: bool = True
    imu_station_m: float | None = None
    thrust_misalignment_pitch_rad: float = 0.0
    thrust_misalignment_yaw_rad: float = 0.0
    cg_offset_y_m: float = 0.0
    cg_offset_z_m: float = 0.0

    def validated(self) -> "ModelOptions":
        """Return self after checking every value; :class:`InputError` names a bad one."""
        for name in ("n_bending_modes", "n_torsion_modes", "n_elements"):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value:
                raise InputError(f"{name} = {value!r} must be an integer")
        if not 0 <= self.n_bending_modes <= 20:
            raise InputError(f"n_bending_modes = {self.n_bending_modes} must be within 0..20")
        if not 0 <= self.n_torsion_modes <= 10:
            raise InputError(f"n_torsion_modes = {self.n_torsion_modes} must be within 0..10")
        if self.n_elements < 10:
            raise InputError(f"n_elements = {self.n_elements} must be at least 10")
        structure.check_element_count(self.n_elements)
        for name in ("bending_damping_ratio", "torsion_damping_ratio"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and 0.0 <= value < 1.0):
                raise InputError(f"{name} = {value} must be within [0, 1)")
        if not (math.isfinite(self.stiffness_scale) and self.stiffness_scale > 0.0):
            raise InputError(f"stiffness_scale = {self.stiffness_scale} must be > 0")
        structure.check_stiffness_scale(self.stiffness_scale)
        if self.imu_station_m is not None and not math.isfinite(self.imu_station_m):
            raise InputError(f"imu_station_m = {self.imu_station_m} must be finite")
        for name in ("thrust_misalignment_pitch_rad", "thrust_misalignment_yaw_rad"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
                    math.isfinite(value) and abs(value) <= MAX_THRUST_MISALIGNMENT_RAD):
                raise InputError(f"{name} = {value!r} must be within [-{MAX_THRUST_MISALIGNMENT_RAD:g}, "
                                 f"{MAX_THRUST_MISALIGNMENT_RAD:g}] rad (a misalignment, not thrust vectoring)")
        for name in ("cg_offset_y_m", "cg_offset_z_m"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InputError(f"{name} = {value!r} must be a finite number [m]")
        return self

    @property
    def modes(self) -> tuple[int, int]:
        """(bending modes per plane, torsion modes) actually carried."""
        if not self.elastic:
            return 0, 0
        return int(self.n_bending_modes), int(self.n_torsion_modes)


#: Accepted initial Mach numbers: the air-data angles and the rate terms divide by the
#: airspeed, so it must stay well above zero (0.01 is 3.4 m/s at sea level); 30 is far beyond
#: any aerodynamic model of this kind.
MACH_RANGE = (0.01, 30.0)


@dataclass(frozen=True)
class InitialConditions:
    """Initial flight condition (SPEC section 6, scenario A).

    The flight path angle and heading are those of the air-relative velocity, ``roll_rad`` is
    the bank angle of the velocity axes about the velocity; the body attitude is the
    velocity-axis attitude followed by the wind-to-body rotation
    (:func:`flexvehicle.quaternion.from_flight_angles`), which gives alpha, beta, the flight
    path angle and the heading exactly for any values (for flight path angle 0 and roll 0:
    ``yaw = heading - beta``, ``pitch = alpha``). The speed is
    ``mach0`` times the speed of sound given to :meth:`FlexibleVehicleModel.initial_state`.
    Elastic coordinates start at zero.
    """

    altitude_m: float = 1000.0
    mach: float = 3.0
    flight_path_angle_rad: float = 0.0
    heading_rad: float = 0.0
    alpha_rad: float = 0.0
    beta_rad: float = 0.0
    roll_rad: float = 0.0
    p_rad_s: float = 0.0
    q_rad_s: float = 0.0
    r_rad_s: float = 0.0
    north_m: float = 0.0
    east_m: float = 0.0

    def validated(self) -> "InitialConditions":
        """Return self after checking that every value is finite and the speed positive."""
        for name, value in self.__dict__.items():
            if not math.isfinite(float(value)):
                raise InputError(f"initial condition {name} = {value} is not finite")
        low, high = MACH_RANGE
        if not low <= self.mach <= high:
            raise InputError(f"initial condition mach = {self.mach!r} must be within [{low:g}, {high:g}]")
        return self


# ---------------------------------------------------------------------------------------------
# The model
# ---------------------------------------------------------------------------------------------
class AirData(NamedTuple):
    """Air-relative flight condition at the CG."""

    u_m_s: float
    v_m_s: float
    w_m_s: float
    airspeed_m_s: float
    alpha_rad: float
    beta_rad: float
    mach: float
    dynamic_pressure_pa: float


@dataclass
class FlexibleVehicleModel:
    """The flexible vehicle's parameters, precomputed for fast right-hand-side calls.

    Build it with :func:`build_model`. Attributes are read-only by convention: the model is a
    parameter set, and :meth:`rhs` has no side effects.
    """

    vehicle: object
    aero: object
    modal: object
    options: ModelOptions
    layout: StateLayout = field(init=False)

    def __post_init__(self):
        n, nt = self.options.modes
        self.layout = StateLayout(n, nt)
        modal = self.modal
        vehicle = self.vehicle
        self.mass_kg = float(modal.mass_kg)
        self.cg_station_m = float(modal.cg_station_m)
        self.inertia_roll_kg_m2 = float(modal.inertia_roll_kg_m2)
        self.inertia_pitch_kg_m2 = float(modal.inertia_pitch_kg_m2)
        self.reference_area_m2 = float(vehicle.reference_area_m2)
        self.reference_length_m = float(vehicle.diameter_m)
        self.gravity_m_s2 = STANDARD_GRAVITY_M_S2 if self.options.gravity else 0.0
        self.roll_damping_clp = float(vehicle.roll_damping_clp)
        self._init_lift_parts()
        self._init_term_matrices()
        self._init_fins_and_sensors()
        self._init_misalignment()

    # -- lift-slope distribution ---------------------------------------------------------------
    def _init_lift_parts(self):
        parts = tuple(self.vehicle.lift_parts)
        free = [index for index, part in enumerate(parts) if part.fixed_fraction is None]
        if len(free) != 2:
            raise InputError(f"lift_parts: exactly two parts need a free weight, found {len(free)}")
        self.lift_parts = parts
        self._free_parts = tuple(free)
        self._fixed = tuple((index, float(part.fixed_fraction)) for index, part in enumerate(parts)
                            if part.fixed_fraction is not None)
        self._fixed_fraction_sum = sum(fraction for _, fraction in self._fixed)
        self._fixed_centroid_moment = sum(fraction * parts[index].centroid_m for index, fraction in self._fixed)
        self._centroid_1 = parts[free[0]].centroid_m
        self._centroid_2 = parts[free[1]].centroid_m
        # the per-call constants of lift_part_weights, formed once (the same operations)
        self._free_fraction = 1.0 - self._fixed_fraction_sum
        self._centroid_span = self._centroid_2 - self._centroid_1

    def lift_part_weights(self, mach: float) -> list[float]:
        """Weights w_p [1/rad] of the lift-shape parts at a Mach number (SPEC section 6).

        The weights sum to CN_alpha(M) and put the centre of pressure at
        ``s_cg + SM(M) D``, both from the aerodynamic model's linear derivatives; parts with a
        fixed fraction keep ``fraction * CN_alpha``, the two free parts take the rest.
        """
        cn_alpha, static_margin = self.aero.lift_slope_and_margin(mach)
        cp_station = self.cg_station_m + static_margin * self.reference_length_m
        free_total = cn_alpha * self._free_fraction
        free_moment = cn_alpha * (cp_station - self._fixed_centroid_moment)
        w2 = (free_moment - free_total * self._centroid_1) / self._centroid_span
        weights = [0.0] * len(self.lift_parts)
        first, second = self._free_parts
        weights[first] = free_total - w2
        weights[second] = w2
        for index, fraction in self._fixed:
            weights[index] = fraction * cn_alpha
        return weights

    # -- constant matrices ---------------------------------------------------------------------
    def _init_term_matrices(self):
        n, nt = self.layout.n_bending, self.layout.n_torsion
        modal = self.modal
        options = self.options
        vehicle = self.vehicle
        P = len(self.lift_parts)
        if n or nt:
            omega = np.asarray(modal.bending_omega_rad_s[:n], dtype=float)
            gen_mass = np.asarray(modal.bending_generalized_mass_kg[:n], dtype=float)
            psi = np.asarray(modal.torsion_omega_rad_s[:nt], dtype=float)
            gen_inertia = np.asarray(modal.torsion_generalized_inertia_kg_m2[:nt], dtype=float)
        else:
            omega = gen_mass = psi = gen_inertia = np.zeros(0)
        mu = vehicle.bending_damping_ratio if options.bending_damping_ratio is None else options.bending_damping_ratio
        nu = vehicle.torsion_damping_ratio if options.torsion_damping_ratio is None else options.torsion_damping_ratio
        self.bending_damping_ratio = float(mu)
        self.torsion_damping_ratio = float(nu)
        inv_mass = 1.0 / gen_mass if n else np.zeros(0)

        # Output rows and input columns of every term matrix.
        self.n_out = 2 * n + nt + 4
        rz, re, rg = np.arange(n), n + np.arange(n), 2 * n + np.arange(nt)
        r_fy, r_fz, r_my, r_mz = 2 * n + nt, 2 * n + nt + 1, 2 * n + nt + 2, 2 * n + nt + 3
        cz, czd, ce, ced = np.arange(n), n + np.arange(n), 2 * n + np.arange(n), 3 * n + np.arange(n)
        cg, cgd = 4 * n + np.arange(nt), 4 * n + nt + np.arange(nt)
        c_alpha, c_beta, c_q, c_r, c_one = 4 * n + 2 * nt + np.arange(5)
        self.n_y = 4 * n + 2 * nt + 5
        shape = (self.n_out, self.n_y)

        def diagonal_only(matrix):
            return np.diag(np.diag(matrix)) if options.paper_diagonal else matrix

        def block(matrix, rows, cols, values):
            matrix[np.ix_(rows, cols)] += values

        terms = []
        # 0: structure (coefficient 1)
        structure = np.zeros(shape)
        block(structure, rz, cz, -np.diag(omega ** 2))
        block(structure, rz, czd, -np.diag(2.0 * mu * omega))
        block(structure, re, ce, -np.diag(omega ** 2))
        block(structure, re, ced, -np.diag(2.0 * mu * omega))
        block(structure, rg, cg, -np.diag(psi ** 2))
        block(structure, rg, cgd, -np.diag(2.0 * nu * psi))
        terms.append(structure)

        # lift parts: stiffness terms (coefficient qbar S w_p), then rate terms (qbar S w_p / V)
        part_data = [modal.part_integrals(part) for part in self.lift_parts]
        for pi_ in part_data:
            A = diagonal_only(np.asarray(pi_.phi_dphi, dtype=float).reshape(n, n))
            b = np.asarray(pi_.phi, dtype=float)
            dphi = np.asarray(pi_.dphi, dtype=float)
            x_dphi = np.asarray(pi_.x_dphi, dtype=float)
            term = np.zeros(shape)
            block(term, rz, cz, -inv_mass[:, None] * A)
            block(term, re, ce, -inv_mass[:, None] * A)
            term[rz, c_alpha] = -inv_mass * b
            term[re, c_beta] = -inv_mass * b
            term[r_fz, cz] = -dphi
            term[r_fy, ce] = -dphi
            term[r_my, cz] = x_dphi
            term[r_mz, ce] = -x_dphi
            terms.append(term)
        for pi_ in part_data:
            B = diagonal_only(np.asarray(pi_.phi_phi, dtype=float).reshape(n, n))
            phi = np.asarray(pi_.phi, dtype=float)
            x_phi = np.asarray(pi_.x_phi, dtype=float)
            term = np.zeros(shape)
            block(term, rz, czd, -inv_mass[:, None] * B)
            block(term, re, ced, -inv_mass[:, None] * B)
            term[rz, c_q] = inv_mass * x_phi
            term[re, c_r] = -inv_mass * x_phi
            term[r_fz, czd] = -phi
            term[r_fz, c_q] = float(pi_.x)
            term[r_my, czd] = x_phi
            term[r_my, c_q] = -float(pi_.xx)
            term[r_fy, ced] = -phi
            term[r_fy, c_r] = -float(pi_.x)
            term[r_mz, ced] = -x_phi
            term[r_mz, c_r] = -float(pi_.xx)
            terms.append(term)

        # follower forces: thrust at the nozzle (coefficient T), axial aero force (coefficient Fx)
        def follower_term(station_m, follower, geometric):
            term = np.zeros(shape)
            if n == 0:
                return term
            phi_s, dphi_s = (np.asarray(v, dtype=float)[:, 0] for v in modal.bending_at(np.array([station_m])))
            x_s = self.cg_station_m - station_m
            coupling = np.zeros((n, n))
            if follower:
                coupling += np.outer(phi_s, dphi_s)
                term[r_fz, cz] = -dphi_s
                term[r_fy, ce] = -dphi_s
                term[r_my, cz] = phi_s + x_s * dphi_s
                term[r_mz, ce] = -(phi_s + x_s * dphi_s)
            if geometric:
                coupling += np.asarray(modal.geometric_stiffness(modal.unit_axial_load(station_m)), dtype=float)
            coupling = diagonal_only(coupling)
            block(term, rz, cz, -inv_mass[:, None] * coupling)
            block(term, re, ce, -inv_mass[:, None] * coupling)
            return term

        terms.append(follower_term(vehicle.nozzle_station_m, True, options.geometric_stiffness))
        terms.append(follower_term(vehicle.axial_force_station_m, options.axial_force_follower,
                                   options.geometric_stiffness))

        # gyroscopic coupling of the modes (coefficients p, p^2+q^2, p^2+r^2, qr+p_dot, qr-p_dot,
        # p^2+(q^2+r^2)/2)
        eye_n = np.eye(n)
        gyro_p = np.zeros(shape)
        block(gyro_p, rz, ced, -2.0 * eye_n)
        block(gyro_p, re, czd, 2.0 * eye_n)
        gyro_pq = np.zeros(shape)
        block(gyro_pq, rz, cz, eye_n)
        gyro_pr = np.zeros(shape)
        block(gyro_pr, re, ce, eye_n)
        gyro_plus = np.zeros(shape)
        block(gyro_plus, rz, ce, -eye_n)
        gyro_minus = np.zeros(shape)
        block(gyro_minus, re, cz, -eye_n)
        gyro_torsion = np.zeros(shape)
        block(gyro_torsion, rg, cg, np.eye(nt))
        terms += [gyro_p, gyro_pq, gyro_pr, gyro_plus, gyro_minus, gyro_torsion]

        # torsion forcing: the roll moment at the fins (coefficient Mx_total)
        if nt:
            theta_fin = np.asarray(modal.torsion_at(np.array([vehicle.fin_station_m])), dtype=float)[:, 0]
            theta_nose = np.asarray(modal.torsion_at(np.array([0.0])), dtype=float)[:, 0]
        else:
            theta_fin = theta_nose = np.zeros(0)
        self.theta_fin = theta_fin
        self._theta_fin_list = theta_fin.tolist()
        self._gamma_dot_start = self.layout.gamma_dot.start
        self.theta_nose = theta_nose
        roll_forcing = np.zeros(shape)
        roll_forcing[rg, c_one] = theta_fin / gen_inertia if nt else 0.0
        terms.append(roll_forcing)

        self.n_parts = P
        self._thrust_term = 1 + 2 * P
        self.term_matrices = np.array(terms)  # (K, n_out, n_y)
        self._n_terms = len(terms)
        # The right-hand side evaluates the same terms with their rows placed where the elastic
        # derivative wants them ([zeta_d, zeta_dd, eta_d, eta_dd, gamma_d, gamma_dd], then the four
        # increments), and with the kinematic identities zeta_d = d(zeta)/dt added to the
        # structure term, so that one product gives the whole elastic derivative.
        n_el = 4 * n + 2 * nt
        placed_rows = np.concatenate([n + np.arange(n), 3 * n + np.arange(n), 4 * n + nt + np.arange(nt),
                                      n_el + np.arange(4)]).astype(int)
        placed = np.zeros((self._n_terms, n_el + 4, self.n_y))
        placed[:, placed_rows, :] = self.term_matrices
        placed[0, np.arange(n), czd] = 1.0
        placed[0, 2 * n + np.arange(n), ced] = 1.0
        placed[0, 4 * n + np.arange(nt), cgd] = 1.0
        self._n_rows = n_el + 4
        self._n_elastic = n_el
        self._stack = placed.reshape(-1, self.n_y)
        if n:
            phi_nose, _ = modal.bending_at(np.array([0.0]))
            self.phi_nose = np.asarray(phi_nose, dtype=float)[:, 0]
        else:
            self.phi_nose = np.zeros(0)

    def _init_fins_and_sensors(self):
        """Fin control data and the mode values at the fin and sensor stations (SPEC section 10)."""
        vehicle, modal, layout = self.vehicle, self.modal, self.layout
        n, nt = layout.n_bending, layout.n_torsion
        self.fin_cn_delta = float(vehicle.fin_cn_delta_per_rad)
        self.fin_cy_delta = float(vehicle.fin_cy_delta_per_rad)
        self.fin_cl_delta = float(vehicle.fin_cl_delta_per_rad)
        self.fin_arm_m = self.cg_station_m - float(vehicle.fin_station_m)
        imu = vehicle.imu_station_m if self.options.imu_station_m is None else self.options.imu_station_m
        if not 0.0 <= imu <= vehicle.length_m:
            raise InputError(f"imu_station_m = {imu} m must be within [0, {vehicle.length_m:g}] m (the body)")
        self.imu_station_m = float(imu)
        self.imu_arm_m = self.cg_station_m - self.imu_station_m
        at_imu = modal.station_modes(self.imu_station_m)
        self.phi_fin = np.array(modal.at_fin.phi[:n], dtype=float)
        self.phi_imu = np.array(at_imu.phi[:n], dtype=float)
        self.dphi_imu = np.array(at_imu.dphi[:n], dtype=float)
        self.theta_imu = np.array(at_imu.theta[:nt], dtype=float)
        gen_mass = np.asarray(modal.bending_generalized_mass_kg[:n], dtype=float)
        self._fin_modal_gain = self.phi_fin / gen_mass if n else np.zeros(0)

    def _init_misalignment(self):
        """Thrust direction in the nozzle frame and the CG offset (module docstring)."""
        options, vehicle, modal = self.options, self.vehicle, self.modal
        n = self.layout.n_bending
        tan_pitch = math.tan(float(options.thrust_misalignment_pitch_rad))
        tan_yaw = math.tan(float(options.thrust_misalignment_yaw_rad))
        norm = math.sqrt(1.0 + tan_pitch * tan_pitch + tan_yaw * tan_yaw)
        #: (d_x, d_y, d_z): unit thrust direction in the nozzle frame; (1, 0, 0) when aligned
        self.thrust_direction = (1.0 / norm, tan_yaw / norm, tan_pitch / norm)
        self.thrust_misaligned = tan_pitch != 0.0 or tan_yaw != 0.0
        self.nozzle_arm_m = self.cg_station_m - float(vehicle.nozzle_station_m)
        at_nozzle = modal.station_modes(float(vehicle.nozzle_station_m))
        gen_mass = np.asarray(modal.bending_generalized_mass_kg[:n], dtype=float)
        self._nozzle_modal_gain = (np.array(at_nozzle.phi[:n], dtype=float) / gen_mass) if n else np.zeros(0)
        radius = 0.5 * float(vehicle.diameter_m)
        for name in ("cg_offset_y_m", "cg_offset_z_m"):
            value = float(getattr(options, name))
            if not abs(value) <= radius:
                raise InputError(f"{name} = {value!r} m lies outside the body (radius {radius:g} m)")
        self.cg_offset_m = (float(options.cg_offset_y_m), float(options.cg_offset_z_m))
        self.cg_offset = self.cg_offset_m != (0.0, 0.0)

    def thrust_loads(self, thrust_n: float, y) -> tuple[float, float, float, float]:
        """Lateral force and moment of the thrust in body axes about the CG ``(F_y, F_z, M_y, M_z)``
        [N, N m]: the follower terms along the deflected tangent (scaled by ``d_x``), the
        misalignment's lateral components at the nozzle and the axial thrust's arm about an
        offset CG (module docstring); ``y`` is the term matrices' vector."""
        dx, dy, dz = self.thrust_direction
        axial = thrust_n * dx
        fy, fz, my, mz = (axial * (self.term_matrices[self._thrust_term, -4:] @ y)).tolist()
        if self.thrust_misaligned:
            lateral_y, lateral_z = thrust_n * dy, thrust_n * dz
            fy += lateral_y
            fz += lateral_z
            my -= self.nozzle_arm_m * lateral_z
            mz += self.nozzle_arm_m * lateral_y
        if self.cg_offset:
            my -= self.cg_offset_m[1] * axial
            mz += self.cg_offset_m[0] * axial
        return fy, fz, my, mz

    def fin_loads(self, qbar_pa: float, inputs: "FlightInputs") -> tuple[float, float, float]:
        """Fin control loads ``(F_y, F_z, M_x)`` [N, N, N m] at a dynamic pressure (SPEC section 10).

        ``F_z = -qbar S CN_delta fin_pitch``, ``F_y = qbar S CY_delta fin_yaw`` act at the fin
        station; ``M_x = qbar S D Cl_delta fin_roll``.
        """
        qs = qbar_pa * self.reference_area_m2
        return (qs * self.fin_cy_delta * inputs.fin_yaw_rad, -qs * self.fin_cn_delta * inputs.fin_pitch_rad,
                qs * self.reference_length_m * self.fin_cl_delta * inputs.fin_roll_rad)

    def imu_rates(self, state) -> tuple[float, float, float]:
        """Rate-gyro outputs ``(p_imu, q_imu, r_imu)`` [rad/s] at the sensor station (SPEC section 10).

        The rotation rate of the local cross-section: ``p + sum gamma_dot_j theta_j(s_imu)``,
        ``q + sum zeta_dot_i phi_i'(s_imu)``, ``r - sum eta_dot_i phi_i'(s_imu)``.
        """
        state = np.asarray(state, dtype=float)
        layout = self.layout
        p, q, r = state[10:13].tolist()
        if layout.n_bending:
            q += float(self.dphi_imu @ state[layout.zeta_dot])
            r -= float(self.dphi_imu @ state[layout.eta_dot])
        if layout.n_torsion:
            p += float(self.theta_imu @ state[layout.gamma_dot])
        return p, q, r

    # -- evaluation ----------------------------------------------------------------------------
    def air_data(self, state, inputs: FlightInputs) -> AirData:
        """Air-relative velocity, alpha, beta, Mach number and dynamic pressure at the CG."""
        x = state[:10].tolist() if isinstance(state, np.ndarray) else list(state[:10])
        return self._air_data(x, inputs)

    @staticmethod
    def _air_data(x, inputs):
        a, b, c, d = x[6], x[7], x[8], x[9]
        vn = x[3] - inputs.wind_north_m_s
        ve = x[4] - inputs.wind_east_m_s
        vd = x[5] - inputs.wind_down_m_s
        # v_body = C_B^I^T v_inertial (eq. 61 transposed); each product of two Euler parameters
        # is formed once and used in the two elements that hold it
        aa, bb, cc, dd = a * a, b * b, c * c, d * d
        ab, ac, ad, bc, bd, cd = a * b, a * c, a * d, b * c, b * d, c * d
        u = (aa + bb - cc - dd) * vn + 2.0 * (ad + bc) * ve + 2.0 * (bd - ac) * vd
        v = 2.0 * (bc - ad) * vn + (aa - bb + cc - dd) * ve + 2.0 * (ab + cd) * vd
        w = 2.0 * (ac + bd) * vn + 2.0 * (cd - ab) * ve + (aa - bb - cc + dd) * vd
        speed = math.sqrt(u * u + v * v + w * w)
        alpha = math.atan2(w, u)
        beta = math.asin(v / speed) if speed > 0.0 else 0.0
        mach = speed / inputs.speed_of_sound_m_s
        qbar = 0.5 * inputs.air_density_kg_m3 * speed * speed
        # AirData(...) without the NamedTuple's Python-level __new__ (every field given)
        return tuple.__new__(AirData, (u, v, w, speed, alpha, beta, mach, qbar))

    def _loads(self, x_list, state, inputs):
        """Air data, rigid-body forces and moments, p_dot, the elastic derivative (with the four
        increments Fy, Fz, My, Mz last), the vector y of the term matrices, and Fx."""
        air = self._air_data(x_list, inputs)
        _, _, _, speed, alpha, beta, mach, qbar = air
        p, q, r = x_list[10], x_list[11], x_list[12]
        ca, cy, cn, cl, cm, cnn = self.aero.coefficients(alpha, beta, mach, inputs.motor_on)
        reference_length = self.reference_length_m
        qs = qbar * self.reference_area_m2
        qsd = qs * reference_length
        fx_aero = -qs * ca
        twist_rate_fin = 0.0
        theta_fin_list = self._theta_fin_list  # empty without torsion modes
        if theta_fin_list:
            first = self._gamma_dot_start
            for j, theta in enumerate(theta_fin_list):
                twist_rate_fin += theta * float(state[first + j])
        inv_speed = 1.0 / speed
        roll_damping = qsd * self.roll_damping_clp * (p + twist_rate_fin) * reference_length * 0.5 * inv_speed
        mx = qsd * cl + roll_damping
        fins = inputs.fin_pitch_rad != 0.0 or inputs.fin_yaw_rad != 0.0 or inputs.fin_roll_rad != 0.0
        if fins:
            fin_fy, fin_fz, fin_mx = self.fin_loads(qbar, inputs)
            mx += fin_mx
        p_dot = mx / self.inertia_roll_kg_m2
        thrust_axial = inputs.thrust_n * self.thrust_direction[0]
        pp, qq, rr, qr = p * p, q * q, r * r, q * r
        # the coefficient of every term matrix, in their order: 1, qbar S w_p, qbar S w_p / V
        # (formed as (qbar S w_p) (1 / V)), T d_x, Fx, then the gyroscopic ones and Mx
        coefficients = [1.0]
        rate_coefficients = []
        for weight in self.lift_part_weights(mach):
            qs_weight = qs * weight
            coefficients.append(qs_weight)
            rate_coefficients.append(qs_weight * inv_speed)
        coefficients += rate_coefficients
        coefficients += (thrust_axial, fx_aero, p, pp + qq, pp + rr, qr + p_dot, qr - p_dot, pp + 0.5 * (qq + rr), mx)
        n_el = self._n_elastic
        y = np.empty(self.n_y)
        y[:n_el] = state[13:]
        y[n_el] = alpha
        y[n_el + 1] = beta
        y[n_el + 2] = q
        y[n_el + 3] = r
        y[n_el + 4] = 1.0
        # c @ (stack @ y) as ndarray.dot: the same BLAS matrix-vector products as the @ operator
        # (the same bits), without the matmul ufunc's dispatch
        out = np.asarray(coefficients).dot(self._stack.dot(y).reshape(self._n_terms, self._n_rows))
        d_fy, d_fz, d_my, d_mz = out[-4:].tolist()
        if fins:  # the fin force at its station: rigid body (moment arm x(s_fin)) and modes
            d_fy += fin_fy
            d_fz += fin_fz
            d_my, d_mz = self._add_lateral_point_force(out, d_my, d_mz, fin_fy, fin_fz, self.fin_arm_m,
                                                       self._fin_modal_gain)
        if self.thrust_misaligned:  # the thrust's lateral components at the nozzle: rigid body and modes
            _, dy, dz = self.thrust_direction
            thrust_fy, thrust_fz = inputs.thrust_n * dy, inputs.thrust_n * dz
            d_fy += thrust_fy
            d_fz += thrust_fz
            d_my, d_mz = self._add_lateral_point_force(out, d_my, d_mz, thrust_fy, thrust_fz, self.nozzle_arm_m,
                                                       self._nozzle_modal_gain)
        fx = thrust_axial + fx_aero
        if self.cg_offset:  # the axial loads act on the body axis, (-y_cg, -z_cg) from the CG
            d_my -= self.cg_offset_m[1] * fx
            d_mz += self.cg_offset_m[0] * fx
        forces = (fx, qs * cy + d_fy, -qs * cn + d_fz)
        moments = (mx, qsd * cm + d_my, qsd * cnn + d_mz)
        return air, forces, moments, p_dot, out, y, fx_aero

    def _add_lateral_point_force(self, out, my_n_m, mz_n_m, fy_n, fz_n, arm_m, modal_gain):
        """A lateral force (``fy_n``, ``fz_n``) [N] at one station (a fin, the nozzle): its
        generalized forces ``modal_gain * F`` (the mode values there over the generalized masses,
        1/kg) added to the modal rows of ``out`` in place, and the moments about the CG
        ``(my_n_m - arm_m fz_n, mz_n_m + arm_m fy_n)`` [N m] returned (``arm_m`` = x of the
        station [m])."""
        n = self.layout.n_bending
        if n:
            out[n:2 * n] += fz_n * modal_gain
            out[3 * n:4 * n] += fy_n * modal_gain
        return my_n_m - arm_m * fz_n, mz_n_m + arm_m * fy_n

    def rhs(self, t: float, state: np.ndarray, inputs: FlightInputs) -> np.ndarray:
        """Time derivative of the state (SPEC section 4).

        Parameters
        ----------
        t : float
            Time [s] (the equations are autonomous; kept for the integrator contract).
        state : numpy.ndarray, shape (layout.size,)
            State vector, see :class:`StateLayout`.
        inputs : FlightInputs
            Thrust, motor state, air density, speed of sound and wind, held by the caller.

        Returns
        -------
        numpy.ndarray, shape (layout.size,)
        """
        x = state[:13].tolist()
        _, forces, moments, p_dot, out, _, _ = self._loads(x, state, inputs)
        return self._derivative(x, forces, moments, p_dot, out)

    def _derivative(self, x, forces, moments, p_dot, out):
        """The state derivative from the loads of :meth:`_loads` (rigid body, kinematics, modes);
        ``x`` holds the state's first 13 entries as floats (its velocity, ``x[3:6]``, is the
        position's derivative)."""
        a, b, c, d = x[6], x[7], x[8], x[9]
        p, q, r = x[10], x[11], x[12]
        fx, fy, fz = forces
        _, my, mz = moments
        inv_m = 1.0 / self.mass_kg
        # C_B^I F_B / m + g (eqs. 60, 64); each product of two Euler parameters formed once
        aa, bb, cc, dd = a * a, b * b, c * c, d * d
        ab, ac, ad, bc, bd, cd = a * b, a * c, a * d, b * c, b * d, c * d
        accel_north = ((aa + bb - cc - dd) * fx + 2.0 * (bc - ad) * fy + 2.0 * (ac + bd) * fz) * inv_m
        accel_east = (2.0 * (ad + bc) * fx + (aa - bb + cc - dd) * fy + 2.0 * (cd - ab) * fz) * inv_m
        accel_down = (2.0 * (bd - ac) * fx + 2.0 * (ab + cd) * fy + (aa - bb - cc + dd) * fz) * inv_m
        accel_down += self.gravity_m_s2
        inertia = self.inertia_pitch_kg_m2
        delta_inertia = self.inertia_roll_kg_m2 - inertia
        q_dot = (my - delta_inertia * p * r) / inertia
        r_dot = (mz + delta_inertia * p * q) / inertia
        # velocity (the position's derivative), acceleration, quaternion rate, angular
        # acceleration, then the elastic derivative: one array
        rigid = [x[3], x[4], x[5], accel_north, accel_east, accel_down,
                 -0.5 * (b * p + c * q + d * r), 0.5 * (a * p + c * r - d * q),
                 0.5 * (a * q - b * r + d * p), 0.5 * (a * r + b * q - c * p),
                 p_dot, q_dot, r_dot]
        return np.concatenate((rigid, out[:-4]))

    def outputs(self, state: np.ndarray, inputs: FlightInputs) -> dict[str, float]:
        """Derived outputs of SPEC section 8 for a state (the FMU's outputs).

        Returns a dict with position (``north``, ``east``, ``altitude``), inertial velocity,
        body velocity ``u, v, w``, rates, quaternion, Euler angles ``roll, pitch, yaw``, air
        data (``alpha, beta, mach, dynamic_pressure, airspeed``), the modal coordinates of the
        modes carried, ``nose_deflection_y/z`` [m], ``nose_twist`` [rad], ``static_margin``
        (rigid, calibres), and the aerodynamic loads in body axes about the CG
        (``aero_force_x/y/z`` [N], ``aero_moment_x/y/z`` [N m]: global model, strip-theory
        increments, fin roll damping and fin control loads; thrust excluded), and the inertial
        sensors at ``imu_station_m`` (SPEC section 10): the rate gyro ``imu_p, imu_q, imu_r``
        [rad/s] (:meth:`imu_rates`) and the accelerometer ``imu_ax, imu_ay, imu_az`` [m/s^2],
        the specific force (non-gravitational acceleration) of the station in body axes::

            imu_ax = F_x / m - (q^2 + r^2) x
            imu_ay = F_y / m + (r_dot + p q) x + sum phi_i(s_imu) eta_dd_i
            imu_az = F_z / m + (p r - q_dot) x + sum phi_i(s_imu) zeta_dd_i

        with ``x = s_cg - s_imu``, ``F`` every non-gravitational force (aerodynamics, thrust,
        fins). The small rotation of the sensor axes by the local slope and the Coriolis terms
        of the elastic velocities are neglected (second order).
        """
        state = np.asarray(state, dtype=float)
        x = state[:13].tolist()
        air, forces, moments, p_dot, out, y, fx_aero = self._loads(x, state, inputs)
        derivative = self._derivative(x, forces, moments, p_dot, out)
        layout = self.layout
        yaw, pitch, roll = quat.to_euler_321(x[6:10])
        n = layout.n_bending
        result = {
            "north": x[0], "east": x[1], "altitude": -x[2],
            "v_north": x[3], "v_east": x[4], "v_down": x[5],
            "u": air.u_m_s, "v": air.v_m_s, "w": air.w_m_s,
            "p": x[10], "q": x[11], "r": x[12],
            "quat_a": x[6], "quat_b": x[7], "quat_c": x[8], "quat_d": x[9],
            "roll": roll, "pitch": pitch, "yaw": yaw,
            "alpha": air.alpha_rad, "beta": air.beta_rad, "mach": air.mach,
            "dynamic_pressure": air.dynamic_pressure_pa, "airspeed": air.airspeed_m_s,
        }
        for name, value in zip(layout.names[13:], state[13:].tolist()):
            result[name] = value
        result["nose_deflection_z"] = float(self.phi_nose @ state[layout.zeta]) if n else 0.0
        result["nose_deflection_y"] = float(self.phi_nose @ state[layout.eta]) if n else 0.0
        result["nose_twist"] = float(self.theta_nose @ state[layout.gamma]) if layout.n_torsion else 0.0
        result["static_margin"] = self.aero.lift_slope_and_margin(air.mach)[1]
        # the loads without the thrust's lateral force and moments
        thrust_fy, thrust_fz, thrust_my, thrust_mz = self.thrust_loads(inputs.thrust_n, y)
        result["aero_force_x"] = fx_aero
        result["aero_force_y"] = forces[1] - thrust_fy
        result["aero_force_z"] = forces[2] - thrust_fz
        result["aero_moment_x"] = moments[0]
        result["aero_moment_y"] = moments[1] - thrust_my
        result["aero_moment_z"] = moments[2] - thrust_mz
        result["imu_p"], result["imu_q"], result["imu_r"] = self.imu_rates(state)
        p, q, r = x[10], x[11], x[12]
        q_dot, r_dot = float(derivative[11]), float(derivative[12])
        arm = self.imu_arm_m
        inv_m = 1.0 / self.mass_kg
        result["imu_ax"] = forces[0] * inv_m - (q * q + r * r) * arm
        result["imu_ay"] = forces[1] * inv_m + (r_dot + p * q) * arm
        result["imu_az"] = forces[2] * inv_m + (p * r - q_dot) * arm
        if n:
            result["imu_ay"] += float(self.phi_imu @ derivative[layout.eta_dot])
            result["imu_az"] += float(self.phi_imu @ derivative[layout.zeta_dot])
        return result

    def initial_state(self, conditions: InitialConditions, speed_of_sound_m_s: float,
                      wind_ned_m_s=(0.0, 0.0, 0.0)) -> np.ndarray:
        """The state vector of an initial flight condition (elastic coordinates zero).

        Parameters
        ----------
        conditions : InitialConditions
        speed_of_sound_m_s : float
            Speed of sound at the initial altitude [m/s]; the airspeed is ``mach * a``.
        wind_ned_m_s : sequence of 3 floats
            Wind in NED [m/s]; the inertial velocity is the air-relative velocity plus wind.
        """
        conditions = conditions.validated()
        if not (math.isfinite(speed_of_sound_m_s) and speed_of_sound_m_s > 0.0):
            raise InputError(f"speed_of_sound_m_s = {speed_of_sound_m_s} must be > 0")
        speed = conditions.mach * speed_of_sound_m_s
        gamma, chi = conditions.flight_path_angle_rad, conditions.heading_rad
        state = np.zeros(self.layout.size)
        state[0:3] = (conditions.north_m, conditions.east_m, -conditions.altitude_m)
        state[3:6] = (
            speed * math.cos(gamma) * math.cos(chi) + wind_ned_m_s[0],
            speed * math.cos(gamma) * math.sin(chi) + wind_ned_m_s[1],
            -speed * math.sin(gamma) + wind_ned_m_s[2],
        )
        state[6:10] = quat.from_flight_angles(chi, gamma, conditions.roll_rad,
                                              conditions.alpha_rad, conditions.beta_rad)
        state[10:13] = (conditions.p_rad_s, conditions.q_rad_s, conditions.r_rad_s)
        return state

    def step(self, t: float, state: np.ndarray, h: float, inputs: FlightInputs) -> np.ndarray:
        """One RK4 step of length ``h`` [s] with the inputs held, quaternion renormalized.

        This is the step the FlexibleVehicle FMU takes ``ceil(H / internal_step)`` times per
        communication step ``H``, and the monolithic simulation in its input-hold mode.
        """
        rhs = self.rhs
        new_state = rk4_step(lambda time, y: rhs(time, y, inputs), t, state, h)
        return renormalize_quaternion(new_state, self.layout.QUATERNION)

    def with_options(self, **changes) -> "FlexibleVehicleModel":
        """A model with some options changed (reuses the vehicle and aerodynamic model)."""
        return build_model(self.vehicle, self.aero, replace(self.options, **changes))


def build_model(vehicle=None, aero=None, options: ModelOptions | None = None, modal=None) -> FlexibleVehicleModel:
    """Build a :class:`FlexibleVehicleModel`: modal analysis and every constant matrix.

    Parameters
    ----------
    vehicle : flexvehicle.vehicle.Vehicle, optional
        Vehicle data; the embedded vehicle A by default.
    aero : flexvehicle.aero.AeroModel, optional
        Aerodynamic model set; the vehicle's ``aero_model_file``, or the embedded vehicle A
        model (the paper's eqs. 77-83) when the vehicle names none.
    options : ModelOptions, optional
    modal : flexvehicle.structure.ModalModel, optional
        A modal model to reuse (it must carry at least the modes the options ask for and the
        same stiffness scale); computed when omitted, always with at least
        :data:`MAX_BENDING_MODES` + :data:`MAX_TORSION_MODES` modes, then truncated.
    """
    options = (options or ModelOptions()).validated()
    if vehicle is None:
        vehicle = vehicle_module.vehicle_a()
    if aero is None:
        aero = (aero_module.AeroModel.from_json(vehicle.aero_model_file) if vehicle.aero_model_file
                else aero_module.vehicle_a_model())
    n, nt = options.modes
    if modal is None:
        # Always the largest mode counts of the FMU interface, truncated below: the eigensolver
        # returns slightly different vectors (1e-9 relative) for different subset sizes, and a
        # model's modes must not depend on how many of them it carries (the C runtime exports
        # the 6 + 3 modes once and carries any number of them: SPEC section 11).
        modal = structure.modal_analysis(vehicle, n_bending=max(n, MAX_BENDING_MODES),
                                         n_torsion=max(nt, MAX_TORSION_MODES),
                                         n_elements=options.n_elements,
                                         stiffness_scale=options.stiffness_scale)
    if modal.n_bending < n or modal.n_torsion < nt:
        raise InputError(f"modal model carries {modal.n_bending} + {modal.n_torsion} modes, "
                         f"the options ask for {n} + {nt}")
    if (modal.n_bending, modal.n_torsion) != (n, nt):
        modal = modal.truncated(n, nt)
    return FlexibleVehicleModel(vehicle, aero, modal, options)
