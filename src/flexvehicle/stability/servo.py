"""Closed-loop aeroservoelastic stability: the rate-damping autopilot on the flexible vehicle (SPEC section 10).

The loop
--------
At a speed-held straight-flight operating point (:class:`~flexvehicle.stability.OperatingPoint`,
gravity off, as the rest of the stability module) the vehicle is linearized with its fin inputs
and gyro outputs (:func:`vehicle_plant`)::

    dz/dt = A z + B delta,      y = C z,     delta = (fin_pitch, fin_yaw, fin_roll),
                                             y = (p_imu, q_imu, r_imu)

``A`` is the Jacobian of :class:`~flexvehicle.stability.SpeedHeldSystem`, ``B`` the
(central-difference, exact for these linear loads) derivative of its right-hand side with
respect to the fin deflections, and ``C`` the gyro of SPEC section 10 at the IMU station
(``q_imu = q + sum phi_i'(s_imu) zeta_dot_i``, ``r_imu = r - sum phi_i'(s_imu) eta_dot_i``,
``p_imu = p + sum theta_j(s_imu) gamma_dot_j``) from the Hermite interpolation of the modes.

The autopilot (:mod:`flexvehicle.autopilot`) samples ``y`` at ``t_k = k T`` and holds its commands
(zero-order hold); the second-order fin actuator follows the held command in continuous time.
The delays are those of the co-simulation (:class:`~flexcosim.master.Master`): every FMU steps
from ``t_n`` with the inputs of ``t_n``, so the vehicle holds the fin position it received at
``t_n`` (the autopilot's output at ``t_n``) over its communication step ``h``, while the
actuator inside the Autopilot FMU moves on. Over one step ``h`` the actuator-vehicle pair is
therefore the exact map::

    x_a(t_n + h) = Phi_a(h) x_a + Gamma_a(h) u_k           (command held)
    z(t_n + h)   = Phi_v(h) z + Gamma_v(h) C_a x_a(t_n)      (fin position held)

composed ``N = T / h`` times for one sample period. With ``h = T`` (the default, the SSP's
communication step equal to the sample period) the vehicle sees, over each sample period, the
fin position of its start; ``communication_step_s = 0`` is the continuous connection (an actuator
integrated together with the vehicle; ``N -> infinity``), the "without delay" case of
SPEC section 10. Computation takes no time in either case (the command from the sample at
``t_k`` acts from ``t_k``); ``command_delay_samples = k`` adds a computational delay ``z^-k`` on the
commands. SPEC section 10's "one-sample delay" figures are those of ``z^-1`` with the continuous
connection; the co-simulation's hold of the fin position is a zero-order hold of the actuator
output, about half a sample of lag, and its K_crit lies between the two (0.1435 s against 0.124
and 0.165 s for the gyro at 1.0 m). ``tests/test_stability_servo.py`` emulates the co-simulation's
exchange step by step and finds the growth rate of the hold loop.

Margins
-------
The loop is broken at the pitch actuator input; the yaw (and roll) loops are closed or open as
``channels`` says (default: the pitch loop alone, as SPEC's reference figures). With the negative
feedback convention ``L(z) = -G(z)``, ``G`` the transfer from the injected pitch command to the
pitch command the controller computes (closed loop ``1 + L = 0``), evaluated on the unit circle
``z = exp(j 2 pi f T)`` up to the Nyquist frequency. The frequency axis is split into bands: the
rigid band below half the first pitch bending frequency ``f_1`` of the open-loop vehicle, and
one band per bending mode between the geometric means of neighbouring mode frequencies (the last
up to the Nyquist frequency). In each band: the gain margin ``-20 log10 |L|`` at the phase
crossovers (``L`` real and negative; the smallest), the phase margin ``angle(-L)`` at the gain
crossovers (``|L| = 1``; the smallest) and the crossover frequency. A margin is ``None``
("undefined") where the loop does not cross in that band; a gain-stabilized mode (``|L| < 1``
throughout) has no phase margin.

Critical gain
-------------
The closed loop ``X_{k+1} = A_cl(K) X_k`` (actuator, vehicle, notch states) is scanned in the
rate gain K (geometric steps from :data:`GAIN_SCAN_START_S`) for the spectral radius reaching 1,
refined with Brent's method. The root that leaves the unit circle is identified by following
every root from K = 0, where the closed loop is block triangular and each root belongs to the
actuator, the notch or a vehicle mode (labelled by its eigenvector: rigid, bending i, torsion j),
with a distance-matching continuation in K (steps refined where the matching is ambiguous): the
unstable root of the tail-wags-dog loop moves well away from the in-vacuo frequency.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np

from .. import autopilot
from ..errors import InputError
from ..limits import MAX_HOLD_SUBSTEPS
from .linear import DEFAULT_RELATIVE_STEP, SpeedHeldSystem, checked_jacobian
from .operating_point import OperatingPoint

#: Fin channels and gyro axes, in the order of the plant's inputs and outputs.
FIN_CHANNELS = ("pitch", "yaw", "roll")
GYRO_AXES = ("p", "q", "r")
#: Loop configurations: the closed channels (the pitch loop is always the broken one).
LOOPS = {"pitch": ("pitch",), "pitch-yaw": ("pitch", "yaw"), "all": ("pitch", "yaw", "roll")}
#: Fin deflection step of the input-matrix central difference [rad] (the loads are linear).
FIN_STEP_RAD = 1.0e-4
#: Scan of the critical gain [s]: start, geometric ratio, end.
GAIN_SCAN_START_S = 1.0e-4
GAIN_SCAN_RATIO = 1.2
GAIN_SCAN_END_S = 100.0
#: Frequency points of the loop response (log-spaced from MIN_FREQUENCY_HZ to Nyquist).
FREQUENCY_POINTS = 4000
MIN_FREQUENCY_HZ = 0.02
#: The rigid band ends at this fraction of the first bending frequency.
RIGID_BAND_FRACTION = 0.5
#: Continuation steps of the root following from K = 0.
TRACK_STEPS = 60


def reference_point(mach: float = 3.0, altitude_m: float = 1000.0, thrust_n: float = 0.0) -> OperatingPoint:
    """The operating point of a flight at ``mach`` and ``altitude_m`` in the US 1976 atmosphere.

    The dynamic pressure is ``rho(h) V^2 / 2`` with ``V = M a(h)`` (scenario A at t = 0:
    Mach 3.0, 1000 m, thrust 90 kN).
    """
    from ..atmosphere import us1976_scalar
    from .operating_point import check_mach

    mach = check_mach(mach)
    if isinstance(altitude_m, bool) or not isinstance(altitude_m, (int, float)) or not math.isfinite(altitude_m):
        raise InputError(f"altitude_m = {altitude_m!r} must be a finite number")
    air = us1976_scalar(float(altitude_m))
    speed = mach * float(air.speed_of_sound)
    return OperatingPoint(mach, 0.5 * float(air.density) * speed * speed, thrust_n, float(altitude_m))


# ---------------------------------------------------------------------------------------------
# The vehicle with fins and gyro
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class VehiclePlant:
    """The speed-held vehicle linearized with its fin inputs and gyro outputs (continuous time).

    Attributes
    ----------
    point : OperatingPoint
    names : tuple of str
        Reduced state names (:class:`~flexvehicle.stability.SpeedHeldSystem`).
    scales : numpy.ndarray
        Characteristic size of every state.
    a : numpy.ndarray, (n, n)
        Jacobian [1/s].
    b : numpy.ndarray, (n, 3)
        Derivative of dz/dt by (fin_pitch, fin_yaw, fin_roll) [per rad].
    c : numpy.ndarray, (3, n)
        Gyro (p_imu, q_imu, r_imu) at ``imu_station_m``.
    imu_station_m : float
    modal : flexvehicle.structure.ModalModel
        For the gyro at other stations.
    n_bending, n_torsion : int
    jacobian_consistency : float
    """

    point: OperatingPoint
    names: tuple
    scales: np.ndarray
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    imu_station_m: float
    modal: object
    n_bending: int
    n_torsion: int
    jacobian_consistency: float = math.nan

    def with_imu_station(self, station_m: float) -> "VehiclePlant":
        """The same plant with the gyro at another station [m]."""
        station_m = _station(station_m, self.modal)
        return _replace(self, c=gyro_matrix(self.names, self.modal, station_m, self.n_bending, self.n_torsion),
                        imu_station_m=station_m)

    def mode_shares(self, vector: np.ndarray) -> dict:
        """Share of each state group in a (scaled) eigenvector: rigid, bending i (pitch/yaw), torsion j."""
        weights = np.abs(np.asarray(vector)) / self.scales
        weights = weights**2
        total = float(weights.sum()) or 1.0
        index = {name: k for k, name in enumerate(self.names)}
        shares = {"rigid": sum(weights[index[name]] for name in ("v", "w", "p", "q", "r") if name in index) / total}
        for i in range(1, self.n_bending + 1):
            shares[("bending", i, "pitch")] = (weights[index[f"zeta_{i}"]] + weights[index[f"zeta_dot_{i}"]]) / total
            shares[("bending", i, "yaw")] = (weights[index[f"eta_{i}"]] + weights[index[f"eta_dot_{i}"]]) / total
        for j in range(1, self.n_torsion + 1):
            shares[("torsion", j)] = (weights[index[f"gamma_{j}"]] + weights[index[f"gamma_dot_{j}"]]) / total
        return shares

    def label(self, vector: np.ndarray) -> tuple[str, str | None]:
        """Label ``("rigid" | "bending i" | "torsion j", plane or None)`` of a plant eigenvector."""
        shares = self.mode_shares(vector)
        groups: dict = {"rigid": shares["rigid"]}
        for key, value in shares.items():
            if key != "rigid" and key[0] == "bending":
                groups[f"bending {key[1]}"] = groups.get(f"bending {key[1]}", 0.0) + value
            elif key != "rigid":
                groups[f"torsion {key[1]}"] = value
        best = max(groups, key=groups.get)
        plane = None
        if best.startswith("bending"):
            i = int(best.split()[1])
            pitch, yaw = shares[("bending", i, "pitch")], shares[("bending", i, "yaw")]
            plane = "pitch" if pitch >= yaw else "yaw"
        elif best == "rigid":
            index = {name: k for k, name in enumerate(self.names)}
            w = (np.abs(np.asarray(vector)) / self.scales) ** 2
            pitch = w[index["w"]] + w[index["q"]]
            yaw = w[index["v"]] + w[index["r"]]
            roll = w[index["p"]]
            plane = ("pitch", "yaw", "roll")[int(np.argmax([pitch, yaw, roll]))]
        return best, plane

    def bending_frequencies_hz(self, plane: str = "pitch") -> np.ndarray:
        """Damped frequencies |Im lambda| / 2 pi of the open-loop bending modes of a plane [Hz].

        For each mode i the eigenvalue (Im > 0) whose eigenvector has the largest share of that
        plane's mode i.
        """
        eigenvalues, vectors = np.linalg.eig(self.a)
        upper = [k for k in range(len(eigenvalues)) if eigenvalues[k].imag > 0.0]
        result = []
        for i in range(1, self.n_bending + 1):
            best = max(upper, key=lambda k: self.mode_shares(vectors[:, k])[("bending", i, plane)])
            result.append(abs(eigenvalues[best].imag) / (2.0 * math.pi))
        return np.array(result)


def _replace(plant: VehiclePlant, **changes) -> VehiclePlant:
    new = copy.copy(plant)
    for name, value in changes.items():
        object.__setattr__(new, name, value)
    return new


def _station(station_m, modal) -> float:
    if isinstance(station_m, bool) or not isinstance(station_m, (int, float, np.floating)) or not math.isfinite(station_m):
        raise InputError(f"imu_station_m = {station_m!r} must be a finite number")
    length = float(modal.vehicle.length_m)
    if not 0.0 <= float(station_m) <= length:
        raise InputError(f"imu_station_m = {station_m} m must be within [0, {length:g}] m (the body)")
    return float(station_m)


def gyro_matrix(names, modal, station_m: float, n_bending: int, n_torsion: int) -> np.ndarray:
    """Rows ``(p_imu, q_imu, r_imu)`` of the gyro at ``station_m`` on the reduced state ``names``."""
    index = {name: k for k, name in enumerate(names)}
    at = modal.station_modes(station_m)
    c = np.zeros((3, len(names)))
    c[0, index["p"]] = c[1, index["q"]] = c[2, index["r"]] = 1.0
    for i in range(n_bending):
        c[1, index[f"zeta_dot_{i + 1}"]] = at.dphi[i]
        c[2, index[f"eta_dot_{i + 1}"]] = -at.dphi[i]
    for j in range(n_torsion):
        c[0, index[f"gamma_dot_{j + 1}"]] = at.theta[j]
    return c


def _fin_inputs(inputs, channel: str, value: float):
    field_name = f"fin_{channel}_rad"
    if field_name not in type(inputs)._fields:
        raise InputError("this flexvehicle.dynamics has no fin inputs (SPEC section 10): "
                         f"FlightInputs lacks {field_name}")
    return inputs._replace(**{field_name: value})


def vehicle_plant(model, point: OperatingPoint, imu_station_m: float | None = None,
                  relative_step: float = DEFAULT_RELATIVE_STEP) -> VehiclePlant:
    """Linearize the speed-held vehicle with its fin inputs and gyro outputs at ``point``.

    Parameters
    ----------
    model : FlexibleVehicleModel
        Built with :func:`~flexvehicle.stability.analysis_options`.
    point : OperatingPoint
    imu_station_m : float, optional
        Gyro station [m]; default the model's (``imu_station_m`` of the vehicle data or options).
    relative_step : float
        Relative step of the Jacobian (checked against twice the step).
    """
    system = SpeedHeldSystem(model, point, rigid=True)
    jac, _, consistency = checked_jacobian(system, relative_step)
    base_inputs = system.inputs
    b = np.empty((system.size, 3))
    zero = np.zeros(system.size)
    probe = copy.copy(system)
    for column, channel in enumerate(FIN_CHANNELS):
        probe.inputs = _fin_inputs(base_inputs, channel, FIN_STEP_RAD)
        plus = probe.rhs(zero)
        probe.inputs = _fin_inputs(base_inputs, channel, -FIN_STEP_RAD)
        minus = probe.rhs(zero)
        b[:, column] = (plus - minus) / (2.0 * FIN_STEP_RAD)
    if imu_station_m is None:
        imu_station_m = getattr(model, "imu_station_m", None)
        if imu_station_m is None:
            imu_station_m = float(getattr(model.vehicle, "imu_station_m", 2.5))
    modal = model.modal
    station = _station(imu_station_m, modal)
    n, nt = model.layout.n_bending, model.layout.n_torsion
    c = gyro_matrix(system.names, modal, station, n, nt)
    return VehiclePlant(point, tuple(system.names), np.asarray(system.scales, dtype=float), jac, b, c,
                        station, modal, n, nt, float(consistency))


# ---------------------------------------------------------------------------------------------
# The discrete loop
# ---------------------------------------------------------------------------------------------
def _channels(loops) -> tuple:
    if isinstance(loops, str):
        if loops not in LOOPS:
            raise InputError(f"loops = {loops!r} must be one of {', '.join(LOOPS)}")
        return LOOPS[loops]
    channels = tuple(loops)
    if not channels or channels[0] != "pitch" or any(c not in FIN_CHANNELS for c in channels) \
            or len(set(channels)) != len(channels):
        raise InputError(f"loops = {loops!r}: closed channels must start with 'pitch' and be among {FIN_CHANNELS}")
    return tuple(c for c in FIN_CHANNELS if c in channels)


def _hold_substeps(params: autopilot.AutopilotParameters, communication_step_s) -> int:
    """Number N of vehicle hold steps per sample period (0 = continuous connection)."""
    if communication_step_s is None:
        return 1
    if isinstance(communication_step_s, bool) or not isinstance(communication_step_s, (int, float)) \
            or not math.isfinite(communication_step_s) or communication_step_s < 0.0:
        raise InputError(f"communication_step_s = {communication_step_s!r} must be a number >= 0")
    if communication_step_s == 0.0:
        return 0
    ratio = params.sample_period_s / communication_step_s
    if not ratio <= MAX_HOLD_SUBSTEPS:  # 1e-300 s: 1e297 hold steps per sample ran forever
        raise InputError(f"communication_step_s = {communication_step_s!r} is more than {MAX_HOLD_SUBSTEPS} "
                         f"steps per sample period {params.sample_period_s!r} s")
    substeps = round(ratio)
    if substeps < 1 or abs(ratio - substeps) > 1e-9 * ratio:
        raise InputError(f"communication_step_s = {communication_step_s!r} must divide sample_period_s = "
                         f"{params.sample_period_s!r} a whole number of times")
    return int(substeps)


class ServoLoop:
    """The sampled closed loop of autopilot, actuator and vehicle (module docstring).

    Parameters
    ----------
    plant : VehiclePlant
    params : AutopilotParameters
        The rate gain is the scanned/scaled one; the roll gain is used when the roll loop is
        closed.
    loops : str or tuple
        ``"pitch"`` (default), ``"pitch-yaw"`` or ``"all"``: the closed channels.
    communication_step_s : float or None
        Step over which the vehicle holds the fin positions; None = the sample period (the
        co-simulation's delay), 0 = continuous connection (no hold).

    Attributes
    ----------
    channels : tuple of str
    hold_substeps : int
    phi, gamma : numpy.ndarray
        Actuator-vehicle map over one sample period (state ``[x_a, z]``, input the commands).
    state_kinds : list of str
        ``"actuator"``, ``"vehicle"`` or ``"notch"`` for every closed-loop state.
    """

    def __init__(self, plant: VehiclePlant, params: autopilot.AutopilotParameters, loops="pitch",
                 communication_step_s: float | None = None, command_delay_samples: int = 0):
        if isinstance(command_delay_samples, bool) or not isinstance(command_delay_samples, (int, np.integer)) \
                or not 0 <= command_delay_samples <= 10:
            raise InputError(f"command_delay_samples = {command_delay_samples!r} must be an integer within 0..10")
        self.command_delay_samples = int(command_delay_samples)
        self.plant = plant
        self.params = params
        self.channels = _channels(loops)
        self.hold_substeps = _hold_substeps(params, communication_step_s)
        self.communication_step_s = (params.sample_period_s if communication_step_s is None
                                     else float(communication_step_s))
        period = params.sample_period_s
        m = len(self.channels)
        columns = [FIN_CHANNELS.index(c) for c in self.channels]
        aa, ba, ca, _ = autopilot.actuator_state_space(params, channels=m)
        av, bv = plant.a, plant.b[:, columns]
        na, nv = aa.shape[0], av.shape[0]
        self._na, self._nv = na, nv
        if self.hold_substeps == 0:
            a_cont = np.zeros((na + nv, na + nv))
            a_cont[:na, :na] = aa
            a_cont[na:, :na] = bv @ ca
            a_cont[na:, na:] = av
            b_cont = np.vstack([ba, np.zeros((nv, m))])
            self.phi, self.gamma = autopilot.zero_order_hold(a_cont, b_cont, period)
        else:
            h = period / self.hold_substeps
            phi_a, gamma_a = autopilot.zero_order_hold(aa, ba, h)
            phi_v, gamma_v = autopilot.zero_order_hold(av, bv, h)
            step_map = np.zeros((na + nv, na + nv))
            step_map[:na, :na] = phi_a
            step_map[na:, :na] = gamma_v @ ca
            step_map[na:, na:] = phi_v
            step_input = np.vstack([gamma_a, np.zeros((nv, m))])
            phi, gamma = np.eye(na + nv), np.zeros((na + nv, m))
            for _ in range(self.hold_substeps):
                phi, gamma = step_map @ phi, step_map @ gamma + step_input
            self.phi, self.gamma = phi, gamma
        self._actuator_eigenvalues = np.exp(np.linalg.eigvals(aa) * period)
        # Controller (notch + law) at unit rate gain, restricted to the closed channels.
        unit = params.replace(rate_gain_s=1.0)
        ac, bc, cc, dc = autopilot.controller_state_space(unit)
        notch_size = ac.shape[0] // 2
        keep_states = []
        for channel in ("pitch", "yaw"):
            if channel in self.channels:
                start = (0 if channel == "pitch" else notch_size)
                keep_states.extend(range(start, start + notch_size))
        rows = [FIN_CHANNELS.index(c) for c in self.channels]
        self._ac = ac[np.ix_(keep_states, keep_states)]
        self._bc = bc[keep_states, :]
        cc = cc[np.ix_(rows, keep_states)]
        dc = dc[rows, :]
        # The rate gain scales the pitch and yaw rows, the roll row keeps roll_gain_s.
        self._rate_rows = np.array([c in ("pitch", "yaw") for c in self.channels])
        self._cc, self._dc = cc, dc
        self._cy = np.hstack([np.zeros((3, na)), plant.c])  # gyro from [x_a, z]
        nc = self._ac.shape[0]
        nd = m * self.command_delay_samples
        self.size = na + nv + nc + nd
        self.state_kinds = ["actuator"] * na + ["vehicle"] * nv + ["notch"] * nc + ["delay"] * nd

    def with_imu_station(self, station_m: float) -> "ServoLoop":
        """The same loop with the gyro at another station (the discretization is reused)."""
        new = copy.copy(self)
        new.plant = self.plant.with_imu_station(station_m)
        new._cy = np.hstack([np.zeros((3, self._na)), new.plant.c])
        new._modal_cache = None
        return new

    # -- matrices ----------------------------------------------------------------------------
    def _law(self, rate_gain: float):
        scale = np.where(self._rate_rows, rate_gain, 1.0)[:, None]
        return self._cc * scale, self._dc * scale

    def _pieces(self, rate_gain: float):
        """``A0`` (everything but the actuator input), ``S`` (actuator inputs from the state), ``G``."""
        cc, dc = self._law(rate_gain)
        n_p, nc, m, delay = self._na + self._nv, self._ac.shape[0], len(self.channels), self.command_delay_samples
        plant, notch, chain = slice(0, n_p), slice(n_p, n_p + nc), n_p + nc
        commands = np.zeros((m, self.size))  # the commands the law computes at t_k
        commands[:, plant] = dc @ self._cy
        commands[:, notch] = cc
        a0 = np.zeros((self.size, self.size))
        a0[plant, plant] = self.phi
        a0[notch, plant] = self._bc @ self._cy
        a0[notch, notch] = self._ac
        if delay:
            a0[chain:chain + m, :] = commands
            for j in range(1, delay):
                a0[chain + j * m:chain + (j + 1) * m, chain + (j - 1) * m:chain + j * m] = np.eye(m)
            actuator_inputs = np.zeros((m, self.size))
            actuator_inputs[:, chain + (delay - 1) * m:] = np.eye(m)
        else:
            actuator_inputs = commands
        gamma = np.zeros((self.size, m))
        gamma[plant] = self.gamma
        return a0, actuator_inputs, gamma

    def closed_loop_matrix(self, rate_gain: float) -> np.ndarray:
        """``A_cl(K)``: the closed-loop map over one sample period at rate gain ``K`` [s]."""
        a0, inputs, gamma = self._pieces(rate_gain)
        return a0 + gamma @ inputs

    def open_loop(self, rate_gain: float):
        """``(A, B, C)`` of the loop broken at the pitch actuator input (pitch command in and out)."""
        a0, inputs, gamma = self._pieces(rate_gain)
        return a0 + gamma[:, 1:] @ inputs[1:], gamma[:, :1], inputs[:1]

    def _modal_open_loop(self, rate_gain: float):
        """Poles and residues of the broken loop at ``rate_gain`` (cached for the last gain)."""
        cached = getattr(self, "_modal_cache", None)
        if cached is not None and cached[0] == rate_gain:
            return cached[1]
        a, b, c = self.open_loop(rate_gain)
        eigenvalues, vectors = np.linalg.eig(a)
        if np.linalg.cond(vectors) < 1e10:
            residues = (c @ vectors)[0] * np.linalg.solve(vectors, b)[:, 0]
            result = ("modal", eigenvalues, residues)
        else:  # pragma: no cover - defective matrices
            result = ("direct", a, (b, c))
        self._modal_cache = (rate_gain, result)
        return result

    def loop_response(self, frequency_hz, rate_gain: float) -> np.ndarray:
        """``L(exp(j 2 pi f T))`` of the broken pitch loop (negative feedback convention)."""
        z = np.exp(1j * 2.0 * math.pi * np.atleast_1d(np.asarray(frequency_hz, dtype=float)) * self.params.sample_period_s)
        kind, first, second = self._modal_open_loop(rate_gain)
        if kind == "modal":
            response = (second[None, :] / (z[:, None] - first[None, :])).sum(axis=1)
        else:  # pragma: no cover
            b, c = second
            eye = np.eye(first.shape[0])
            response = np.array([(c @ np.linalg.solve(zk * eye - first, b))[0, 0] for zk in z])
        return -response

    def spectral_radius(self, rate_gain: float) -> float:
        """Largest closed-loop eigenvalue modulus at rate gain ``K``."""
        return float(np.max(np.abs(np.linalg.eigvals(self.closed_loop_matrix(rate_gain)))))

    # -- roots at K = 0 and their continuation --------------------------------------------------
    def open_loop_roots(self) -> tuple[np.ndarray, list]:
        """Closed-loop roots at K = 0 with their labels (the loop is block triangular there).

        With a roll loop closed at ``roll_gain_s > 0`` the roll channel is not open at K = 0;
        its roots are then taken from the matrix and labelled by their dominant block.
        """
        period = self.params.sample_period_s
        eigenvalues, vectors = np.linalg.eig(self.plant.a)
        roots = list(np.exp(eigenvalues * period))
        labels = [self.plant.label(vectors[:, k])[0] for k in range(len(eigenvalues))]
        roots.extend(self._actuator_eigenvalues)
        labels.extend(["actuator"] * len(self._actuator_eigenvalues))
        if self._ac.size:
            notch_roots = np.linalg.eigvals(self._ac)
            roots.extend(notch_roots)
            labels.extend(["notch"] * len(notch_roots))
        n_delay = len(self.channels) * self.command_delay_samples
        roots.extend([0.0] * n_delay)
        labels.extend(["delay"] * n_delay)
        roots = np.array(roots, dtype=complex)
        if "roll" in self.channels and self.params.roll_gain_s > 0.0:
            # Not block triangular at K = 0: match the labels onto the true roots.
            true = np.linalg.eigvals(self.closed_loop_matrix(0.0))
            order = _match(roots, true)
            roots = true[order]
        return roots, labels

    def track(self, rate_gain: float, steps: int = TRACK_STEPS):
        """Closed-loop roots at ``rate_gain`` with labels, followed from K = 0.

        Returns
        -------
        roots : numpy.ndarray (complex)
        labels : list of str
        """
        roots, labels = self.open_loop_roots()
        codes = np.unique(labels, return_inverse=True)[1]
        different = codes[:, None] != codes[None, :]
        gains = np.linspace(0.0, float(rate_gain), int(steps) + 1)
        for k0, k1 in zip(gains[:-1], gains[1:]):
            roots = self._continue(k0, k1, roots, different, depth=0)
        return roots, labels

    def _continue(self, k0: float, k1: float, roots: np.ndarray, different: np.ndarray, depth: int) -> np.ndarray:
        """Roots at ``k1`` in the order of ``roots`` (at ``k0``), halving the step where a root could
        be confused with one of another label (roots of the same label may swap harmlessly)."""
        new = np.linalg.eigvals(self.closed_loop_matrix(k1))
        order = _match(roots, new)
        matched = new[order]
        moved = np.abs(matched - roots)
        distances = np.abs(roots[:, None] - matched[None, :])
        distances[~different] = np.inf
        second = distances.min(axis=1)
        ambiguous = np.any((moved > 0.3 * second) & (moved > 1e-9))
        if ambiguous and depth < 8:
            middle = 0.5 * (k0 + k1)
            roots = self._continue(k0, middle, roots, different, depth + 1)
            return self._continue(middle, k1, roots, different, depth + 1)
        return matched


def _match(previous: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Index into ``current`` for every root of ``previous`` (minimum total distance)."""
    from scipy.optimize import linear_sum_assignment

    cost = np.abs(previous[:, None] - current[None, :])
    rows, columns = linear_sum_assignment(cost)
    order = np.empty(len(previous), dtype=int)
    order[rows] = columns
    return order


# ---------------------------------------------------------------------------------------------
# Margins and the critical gain
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class BandMargins:
    """Margins of the loop in one frequency band.

    Attributes
    ----------
    name : str
        ``"rigid"`` or ``"bending i"``.
    plane : str
    frequency_hz : float
        The band's mode frequency (open-loop damped frequency; nan for the rigid band).
    band_hz : tuple of float
    gain_margin_db : float or None
        ``-20 log10 |L|`` at the most critical phase crossover, None if none in the band.
    phase_crossover_hz : float or None
    phase_margin_deg : float or None
        ``angle(-L)`` at the most critical gain crossover, None if none.
    crossover_hz : float or None
        Gain crossover frequency of the phase margin.
    """

    name: str
    plane: str
    frequency_hz: float
    band_hz: tuple
    gain_margin_db: float | None
    phase_crossover_hz: float | None
    phase_margin_deg: float | None
    crossover_hz: float | None


def _refine(function, low: float, high: float) -> float:
    from scipy.optimize import brentq

    return float(brentq(function, low, high, xtol=1e-9, rtol=1e-10))


def band_margins(loop: ServoLoop, rate_gain: float, frequencies_hz: np.ndarray, response: np.ndarray,
                 band: tuple, name: str, plane: str, frequency_hz: float) -> BandMargins:
    """Gain and phase margins of ``L`` in ``band`` (module docstring)."""
    low, high = band
    inside = (frequencies_hz >= low) & (frequencies_hz <= high)
    f, resp = frequencies_hz[inside], response[inside]
    gain_margin = phase_crossover = phase_margin = crossover = None
    if len(f) >= 2:
        def at(value):
            return complex(loop.loop_response(value, rate_gain)[0])

        magnitude = np.log(np.abs(resp))
        for k in np.nonzero(np.sign(magnitude[:-1]) != np.sign(magnitude[1:]))[0]:
            fc = _refine(lambda x: math.log(abs(at(x))), f[k], f[k + 1])
            margin = math.degrees(np.angle(-at(fc)))
            if phase_margin is None or margin < phase_margin:
                phase_margin, crossover = margin, fc
        imag = resp.imag
        for k in np.nonzero(np.sign(imag[:-1]) != np.sign(imag[1:]))[0]:
            if resp[k].real >= 0.0 and resp[k + 1].real >= 0.0:
                continue
            fp = _refine(lambda x: at(x).imag, f[k], f[k + 1])
            value = at(fp)
            if value.real >= 0.0:
                continue
            margin = -20.0 * math.log10(abs(value))
            if gain_margin is None or margin < gain_margin:
                gain_margin, phase_crossover = margin, fp
    return BandMargins(name, plane, frequency_hz, (float(low), float(high)), gain_margin, phase_crossover,
                       phase_margin, crossover)


@dataclass(frozen=True)
class CriticalGain:
    """First loss of closed-loop stability along the rate gain.

    Attributes
    ----------
    rate_gain_s : float
        K_crit [s] (0 if unstable at K = 0, inf if stable up to :data:`GAIN_SCAN_END_S`).
    mode : str
        Label of the root that leaves the unit circle (``"bending 1"``, ``"rigid"``,
        ``"actuator"``, ``"notch"``, ``"torsion 1"``, ...; ``"none"``).
    plane : str or None
        Its plane (from the vehicle part of its eigenvector at K_crit).
    frequency_hz : float
        ``|angle(z)| / (2 pi T)`` of that root at K_crit.
    root : complex
    """

    rate_gain_s: float
    mode: str
    plane: str | None
    frequency_hz: float
    root: complex


def critical_gain(loop: ServoLoop) -> CriticalGain:
    """K_crit at which a closed-loop root first leaves the unit circle, and its mode."""
    from scipy.optimize import brentq

    def margin(gain):
        return loop.spectral_radius(gain) - 1.0

    period = loop.params.sample_period_s
    if margin(0.0) >= 0.0:
        roots, labels = loop.open_loop_roots()
        k = int(np.argmax(np.abs(roots)))
        return CriticalGain(0.0, labels[k], None, abs(np.angle(roots[k])) / (2 * math.pi * period), complex(roots[k]))
    previous = 0.0
    gain = GAIN_SCAN_START_S
    found = None
    while gain <= GAIN_SCAN_END_S:
        if margin(gain) >= 0.0:
            found = brentq(margin, previous, gain, xtol=1e-12, rtol=1e-9)
            break
        previous, gain = gain, gain * GAIN_SCAN_RATIO
    if found is None:
        return CriticalGain(math.inf, "none", None, math.nan, complex(math.nan, math.nan))
    beyond = found * (1.0 + 1e-6) + 1e-12
    roots, labels = loop.track(beyond)
    k = int(np.argmax(np.abs(roots)))
    root = complex(roots[k])
    plane = _root_plane(loop, beyond, root)
    return CriticalGain(float(found), labels[k], plane, abs(np.angle(root)) / (2.0 * math.pi * period), root)


def _root_plane(loop: ServoLoop, gain: float, root: complex) -> str | None:
    eigenvalues, vectors = np.linalg.eig(loop.closed_loop_matrix(gain))
    k = int(np.argmin(np.abs(eigenvalues - root)))
    vehicle = vectors[loop._na:loop._na + loop._nv, k]
    if not np.any(vehicle):
        return None
    return loop.plant.label(vehicle)[1]


@dataclass(frozen=True, eq=False)
class ServoAnalysis:
    """Result of :func:`servo_analysis` (see :meth:`to_dict` for the JSON form).

    Attributes
    ----------
    point : OperatingPoint
    params : AutopilotParameters
    imu_station_m : float
    loops : tuple of str
    communication_step_s : float
    command_delay_samples : int
    rigid : BandMargins
    modes : list of BandMargins
    critical : CriticalGain
    closed_loop_roots : numpy.ndarray (complex)
        At the rate gain, z-plane.
    closed_loop_labels : list of str
    closed_loop_stable : bool
    frequencies_hz : numpy.ndarray
    loop_response : numpy.ndarray (complex)
        L on ``frequencies_hz``.
    jacobian_consistency : float
    """

    point: OperatingPoint
    params: autopilot.AutopilotParameters
    imu_station_m: float
    loops: tuple
    communication_step_s: float
    command_delay_samples: int
    rigid: BandMargins
    modes: list
    critical: CriticalGain
    closed_loop_roots: np.ndarray
    closed_loop_labels: list
    closed_loop_stable: bool
    frequencies_hz: np.ndarray = field(repr=False)
    loop_response: np.ndarray = field(repr=False)
    jacobian_consistency: float = math.nan

    def closed_loop_table(self) -> list[dict]:
        """The closed-loop roots: label, z, and the equivalent s = ln(z) / T (frequency, damping)."""
        period = self.params.sample_period_s
        rows = []
        for root, label in sorted(zip(self.closed_loop_roots, self.closed_loop_labels), key=lambda item: -abs(item[0])):
            root = complex(root)
            if root == 0:
                s = complex(-math.inf, 0.0)
            else:
                s = complex(np.log(root)) / period
            magnitude = abs(s)
            rows.append({
                "label": label, "z_real": root.real, "z_imag": root.imag, "modulus": abs(root),
                "frequency_hz": abs(s.imag) / (2.0 * math.pi) if math.isfinite(s.real) else None,
                "damping_ratio": (-s.real / magnitude) if math.isfinite(s.real) and magnitude > 0 else None,
            })
        return rows

    def to_dict(self) -> dict:
        """The JSON object of ``flexvehicle ase --json`` (issue 11's shape, then details)."""
        def number(value):
            return None if value is None or not math.isfinite(value) else float(value)

        result = {
            "mach": self.point.mach,
            "dynamic_pressure": self.point.dynamic_pressure_pa,
            "imu_station": self.imu_station_m,
            "rate_gain": self.params.rate_gain_s,
            "rigid": {"gain_margin_db": number(self.rigid.gain_margin_db),
                      "phase_margin_deg": number(self.rigid.phase_margin_deg),
                      "crossover_hz": number(self.rigid.crossover_hz)},
            "modes": [{"mode": k + 1, "plane": band.plane, "frequency_hz": number(band.frequency_hz),
                       "gain_margin_db": number(band.gain_margin_db),
                       "phase_margin_deg": number(band.phase_margin_deg)} for k, band in enumerate(self.modes)],
            "critical_rate_gain": number(self.critical.rate_gain_s),
            "critical_mode": self.critical.mode,
            "closed_loop_stable": bool(self.closed_loop_stable),
        }
        result["details"] = {
            "altitude_m": self.point.altitude_m,
            "thrust_n": self.point.thrust_n,
            "airspeed_m_s": self.point.airspeed_m_s,
            "loops": list(self.loops),
            "sample_period_s": self.params.sample_period_s,
            "communication_step_s": self.communication_step_s,
            "command_delay_samples": self.command_delay_samples,
            "notch_frequency_hz": self.params.notch_frequency_hz or None,
            "critical_frequency_hz": number(self.critical.frequency_hz),
            "critical_plane": self.critical.plane,
            "rigid_phase_crossover_hz": number(self.rigid.phase_crossover_hz),
            "modes": [{"mode": k + 1, "band_hz": list(band.band_hz), "crossover_hz": number(band.crossover_hz),
                       "phase_crossover_hz": number(band.phase_crossover_hz)} for k, band in enumerate(self.modes)],
            "closed_loop_eigenvalues": self.closed_loop_table(),
            "jacobian_consistency": number(self.jacobian_consistency),
        }
        return result


def analyse_loop(loop: ServoLoop, n_frequencies: int = FREQUENCY_POINTS, with_critical: bool = True,
                 with_roots: bool = True) -> ServoAnalysis:
    """Margins, closed-loop roots and critical gain of a :class:`ServoLoop` at its rate gain.

    ``with_roots=False`` skips the labelling of the closed-loop roots (their values are kept).
    """
    params, plant = loop.params, loop.plant
    gain = params.rate_gain_s
    nyquist = 0.5 / params.sample_period_s
    frequencies = np.geomspace(MIN_FREQUENCY_HZ, nyquist * (1.0 - 1e-9), int(n_frequencies))
    response = loop.loop_response(frequencies, gain)
    mode_hz = plant.bending_frequencies_hz("pitch")
    first = mode_hz[0] if len(mode_hz) else nyquist
    rigid = band_margins(loop, gain, frequencies, response, (0.0, min(RIGID_BAND_FRACTION * first, nyquist)),
                         "rigid", "pitch", math.nan)
    modes = []
    for i, f_i in enumerate(mode_hz):
        low = RIGID_BAND_FRACTION * first if i == 0 else math.sqrt(mode_hz[i - 1] * f_i)
        high = math.sqrt(f_i * mode_hz[i + 1]) if i + 1 < len(mode_hz) else nyquist
        modes.append(band_margins(loop, gain, frequencies, response, (min(low, nyquist), min(high, nyquist)),
                                  f"bending {i + 1}", "pitch", float(f_i)))
    if with_roots:
        roots, labels = loop.track(gain)
    else:
        roots = np.linalg.eigvals(loop.closed_loop_matrix(gain))
        labels = ["unlabelled"] * len(roots)
    stable = bool(np.max(np.abs(roots)) < 1.0)
    critical = critical_gain(loop) if with_critical else CriticalGain(math.nan, "not computed", None, math.nan, complex(math.nan))
    return ServoAnalysis(plant.point, params, plant.imu_station_m, loop.channels, loop.communication_step_s,
                         loop.command_delay_samples, rigid,
                         modes, critical, roots, labels, stable, frequencies, response, plant.jacobian_consistency)


def servo_analysis(model, point: OperatingPoint, params: autopilot.AutopilotParameters | None = None,
                   imu_station_m: float | None = None, loops="pitch", communication_step_s: float | None = None,
                   command_delay_samples: int = 0, plant: VehiclePlant | None = None) -> ServoAnalysis:
    """Closed-loop aeroservoelastic analysis at an operating point (SPEC section 10).

    Parameters
    ----------
    model : FlexibleVehicleModel
        Built with :func:`~flexvehicle.stability.analysis_options` for the point's thrust.
    point : OperatingPoint
    params : AutopilotParameters, optional
    imu_station_m : float, optional
        Gyro station [m] (default: the model's).
    loops : str
        ``"pitch"``, ``"pitch-yaw"`` or ``"all"``.
    communication_step_s : float, optional
        None: the vehicle holds the fin positions over the sample period (the co-simulation's
        fin-position hold); 0: continuous connection.
    command_delay_samples : int
        Whole samples between the gyro sample and the command reaching the actuator
        (a computational delay ``z^-k``; 0 in the co-simulation).
    plant : VehiclePlant, optional
        A plant already linearized at ``point`` (its gyro moved to ``imu_station_m`` if given).
    """
    params = params or autopilot.AutopilotParameters()
    if plant is None:
        plant = vehicle_plant(model, point, imu_station_m)
    elif imu_station_m is not None:
        plant = plant.with_imu_station(imu_station_m)
    loop = ServoLoop(plant, params, loops, communication_step_s, command_delay_samples)
    return analyse_loop(loop)


def station_sweep(plant: VehiclePlant, params: autopilot.AutopilotParameters, stations_m, loops="pitch",
                  communication_step_s: float | None = None, command_delay_samples: int = 0,
                  with_critical: bool = True) -> dict:
    """Mode-1 margins and the critical gain against the gyro station (one linearization).

    Returns
    -------
    dict of numpy.ndarray
        ``station_m``, ``mode1_gain_margin_db`` and ``mode1_phase_margin_deg`` (nan where
        undefined), ``critical_rate_gain_s``, ``critical_mode`` (list of str),
        ``mode1_slope_per_m`` (phi_1'(s)).
    """
    stations = np.asarray(stations_m, dtype=float)
    out = {"station_m": stations, "mode1_gain_margin_db": np.full(len(stations), np.nan),
           "mode1_phase_margin_deg": np.full(len(stations), np.nan),
           "critical_rate_gain_s": np.full(len(stations), np.nan), "critical_mode": []}
    base = ServoLoop(plant, params, loops, communication_step_s, command_delay_samples)
    for k, station in enumerate(stations):
        loop = base.with_imu_station(float(station))
        result = analyse_loop(loop, n_frequencies=1500, with_critical=with_critical, with_roots=False)
        band = result.modes[0] if result.modes else None
        if band is not None and band.gain_margin_db is not None:
            out["mode1_gain_margin_db"][k] = band.gain_margin_db
        if band is not None and band.phase_margin_deg is not None:
            out["mode1_phase_margin_deg"][k] = band.phase_margin_deg
        out["critical_rate_gain_s"][k] = result.critical.rate_gain_s
        out["critical_mode"].append(result.critical.mode)
    _, slopes = plant.modal.bending_at(stations)
    out["mode1_slope_per_m"] = slopes[0] if plant.n_bending else np.zeros(len(stations))
    return out


def scenario_a_critical_gain(imu_station_m: float = 2.5, notch_frequency_hz: float = 0.0,
                             thrust_n: float = 90.0e3, sample_period_s: float = 1.0e-3,
                             communication_step_s: float | None = None, command_delay_samples: int = 0, vehicle=None,
                             n_bending_modes: int = 3, n_torsion_modes: int = 1, **autopilot_changes) -> CriticalGain:
    """K_crit of the pitch loop at scenario A's t = 0 condition (Mach 3.0, 1000 m, thrust on).

    For the nonlinear check through the FMUs (0.7 K_crit decays, 1.4 K_crit grows). The
    delay is the co-simulation's (fin positions held over the sample period) unless
    ``communication_step_s`` says otherwise.
    """
    from ..dynamics import ModelOptions, build_model
    from .operating_point import analysis_options

    point = reference_point(3.0, 1000.0, thrust_n)
    options = analysis_options(ModelOptions(n_bending_modes=n_bending_modes, n_torsion_modes=n_torsion_modes), thrust_n)
    model = build_model(vehicle, None, options)
    params = autopilot.AutopilotParameters(sample_period_s=sample_period_s, notch_frequency_hz=notch_frequency_hz,
                                           **autopilot_changes)
    plant = vehicle_plant(model, point, imu_station_m)
    return critical_gain(ServoLoop(plant, params, "pitch", communication_step_s, command_delay_samples))
