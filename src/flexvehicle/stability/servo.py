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
pitch command the controller computes (closed loop ``1 + L = 0``). The loop is a discrete
python-control state-space system (:meth:`ServoLoop.loop_system`); its frequency response on the
unit circle ``z = exp(j 2 pi f T)`` up to the Nyquist frequency, every gain and phase crossover
(``control.stability_margins(..., returnall=True)`` on that response) and the balanced disk
margins (``control.disk_margins``) come from python-control (:func:`loop_crossings`).

Rigid-body margins come from the rigid-only loop (:meth:`ServoLoop.rigid_only`: the same
actuator, holds, delays, notch and law around the rigid rows of the plant, the elastic states
removed), over the whole frequency axis. Structural margins come from the full loop, one band
per bending mode between the geometric means of neighbouring mode frequencies (the first from
half the first pitch bending frequency ``f_1``, the last up to Nyquist). In each band (SPEC
section 10): the gain margin ``-20 log10 |L|`` at the phase crossover (``L`` real negative)
closest to ``|L| = 1``; the phase margin at the gain crossover (``|L| = 1``) whose angle is
closest to -180 deg, reported as the distance to -180 deg (>= 0; python-control's signed value
is kept in :class:`LoopCrossings`); and the worst disk margin. A margin is ``None``
("undefined") where the loop does not cross in that band. A bending mode is
*gain-stabilized* when ``|L| < 1`` throughout its band (its requirement is on the gain margin)
and *phase-stabilized* when ``|L|`` reaches 1 there (its requirement is on the phase margin).
This is stricter than "``|L| < 1`` at its phase crossovers": a mode whose peak exceeds unity
between phase crossovers relies on its phase and is labelled phase-stabilized.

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
#: Rigid-body states of the reduced (speed-held) state vector.
RIGID_STATES = ("v", "w", "p", "q", "r")
#: Scan of the critical gain [s]: start, geometric ratio, end.
GAIN_SCAN_START_S = 1.0e-4
GAIN_SCAN_RATIO = 1.2
GAIN_SCAN_END_S = 100.0
#: Frequency points of the loop response: log-spaced from MIN_FREQUENCY_HZ to Nyquist, plus
#: RESONANCE_POINTS around every lightly damped pole of the loop (:func:`loop_frequencies`).
FREQUENCY_POINTS = 300
RESONANCE_POINTS = 30
#: Poles below this damping ratio get their own cluster of frequencies.
RESONANCE_DAMPING = 0.35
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

    def rigid_only(self) -> "VehiclePlant":
        """The rigid-body part of the plant: the elastic states removed (truncated), no modes.

        The rigid rows and columns of ``A``, rows of ``B`` and columns of ``C`` (the gyro then reads
        the rigid rates): the loop of SPEC section 10's rigid-body margins.
        """
        keep = [k for k, name in enumerate(self.names) if name in RIGID_STATES]
        index = np.array(keep)
        return _replace(self, names=tuple(self.names[k] for k in keep), scales=self.scales[index],
                        a=self.a[np.ix_(index, index)], b=self.b[index], c=self.c[:, index], n_bending=0,
                        n_torsion=0)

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
        # Controller (notch, attitude integrators, law) restricted to the closed channels: the part
        # proportional to the rate gain (at unit gain, with the roll row) and the attitude part of
        # the outer loop at the point's scheduled gain (autopilot.controller_state_space).
        qbar = float(plant.point.dynamic_pressure_pa)
        ac, bc, cc, dc = autopilot.controller_state_space(params.replace(rate_gain_s=1.0), qbar)
        _, _, cc0, dc0 = autopilot.controller_state_space(params.replace(rate_gain_s=0.0, roll_gain_s=0.0), qbar)
        notch_size = 2 if params.notch_on else 0
        attitude_on = ac.shape[0] > 2 * notch_size
        keep_states, kinds = [], []
        for index, channel in enumerate(("pitch", "yaw")):
            if channel in self.channels:
                start = index * notch_size
                keep_states.extend(range(start, start + notch_size))
                kinds.extend(["notch"] * notch_size)
        for index, channel in enumerate(("pitch", "yaw")):
            if attitude_on and channel in self.channels:
                keep_states.append(2 * notch_size + index)
                kinds.append("attitude")
        rows = [FIN_CHANNELS.index(c) for c in self.channels]
        self._ac = ac[np.ix_(keep_states, keep_states)]
        self._bc = bc[keep_states, :]
        self._controller_kinds = kinds
        self.attitude_gain = autopilot.scheduled_attitude_gain(params, qbar)
        # The rate gain scales the pitch and yaw rows of the rate part, the roll row keeps roll_gain_s.
        self._rate_rows = np.array([c in ("pitch", "yaw") for c in self.channels])
        self._cc = (cc - cc0)[np.ix_(rows, keep_states)]
        self._dc = (dc - dc0)[rows, :]
        self._cc_attitude = cc0[np.ix_(rows, keep_states)]
        self._dc_attitude = dc0[rows, :]
        self._cy = np.hstack([np.zeros((3, na)), plant.c])  # gyro from [x_a, z]
        nc = self._ac.shape[0]
        nd = m * self.command_delay_samples
        self.size = na + nv + nc + nd
        self.state_kinds = ["actuator"] * na + ["vehicle"] * nv + kinds + ["delay"] * nd

    def with_imu_station(self, station_m: float) -> "ServoLoop":
        """The same loop with the gyro at another station (the discretization is reused)."""
        new = copy.copy(self)
        new.plant = self.plant.with_imu_station(station_m)
        new._cy = np.hstack([np.zeros((3, self._na)), new.plant.c])
        new._modal_cache = None
        return new

    def rigid_only(self) -> "ServoLoop":
        """The same loop (actuator, holds, delays, notch, law) around the rigid-only plant."""
        return ServoLoop(self.plant.rigid_only(), self.params, self.channels, self.communication_step_s,
                         self.command_delay_samples)

    def loop_system(self, rate_gain: float):
        """The broken loop ``L`` as a discrete python-control state-space system (sample period T).

        Input: the pitch actuator command injected at the break [rad]; output: ``-`` the pitch
        command the law computes [rad] (negative feedback convention, closed loop ``1 + L = 0``).
        States: actuator, vehicle, notch and delay states over one sample period.
        """
        import control

        a, b, c = self.open_loop(rate_gain)
        names = ([f"actuator_{k}" for k in range(self._na)] + list(self.plant.names)
                 + [f"{kind}_{k}" for k, kind in enumerate(self._controller_kinds)]
                 + [f"delay_{k}" for k in range(self.size - self._na - self._nv - self._ac.shape[0])])
        return control.ss(a, b, -c, np.zeros((1, 1)), dt=self.params.sample_period_s,
                          inputs=["fin_pitch_command_in"], outputs=["minus_fin_pitch_command"], states=names,
                          name="L")

    # -- matrices ----------------------------------------------------------------------------
    def _law(self, rate_gain: float):
        scale = np.where(self._rate_rows, rate_gain, 1.0)[:, None]
        return self._cc * scale + self._cc_attitude, self._dc * scale + self._dc_attitude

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
        for kind in ("notch", "attitude"):
            index = [k for k, name in enumerate(self._controller_kinds) if name == kind]
            if index:
                block = np.linalg.eigvals(self._ac[np.ix_(index, index)])  # block triangular
                roots.extend(block)
                labels.extend([kind] * len(block))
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
@dataclass(frozen=True, eq=False)
class LoopCrossings:
    """Frequency response and every crossing of a loop ``L``, from python-control.

    ``control.frequency_response`` of the loop's state-space system on the unit circle, then
    ``control.stability_margins(..., returnall=True)`` on that response (the FRD method, which
    refines each crossing between grid points) and ``control.disk_margins(..., returnall=True)``
    (balanced disk margin, skew 0, at every grid frequency).

    Attributes
    ----------
    frequencies_hz : numpy.ndarray
    response : numpy.ndarray (complex)
        ``L(exp(j 2 pi f T))``.
    phase_crossovers_hz : numpy.ndarray
        Frequencies where ``L`` is real and negative [Hz].
    phase_crossover_gain_margin_db : numpy.ndarray
        ``-20 log10 |L|`` at each [dB] (negative where ``|L| > 1``).
    gain_crossovers_hz : numpy.ndarray
        Frequencies where ``|L| = 1`` [Hz].
    gain_crossover_phase_deg : numpy.ndarray
        python-control's signed phase margin at each, ``angle(L) - (-180)`` wrapped to
        [-180, 180) [deg]; its magnitude is the distance to -180 deg.
    disk_alpha, disk_gain_margin_db, disk_phase_margin_deg : numpy.ndarray or None
        Balanced disk margin and its gain [dB] and phase [deg] margins at every frequency.
    """

    frequencies_hz: np.ndarray
    response: np.ndarray
    phase_crossovers_hz: np.ndarray
    phase_crossover_gain_margin_db: np.ndarray
    gain_crossovers_hz: np.ndarray
    gain_crossover_phase_deg: np.ndarray
    disk_alpha: np.ndarray | None = None
    disk_gain_margin_db: np.ndarray | None = None
    disk_phase_margin_deg: np.ndarray | None = None


def loop_frequencies(system, n_log: int = FREQUENCY_POINTS, n_resonance: int = RESONANCE_POINTS,
                     low_hz: float = MIN_FREQUENCY_HZ) -> np.ndarray:
    """Frequency grid [Hz] of a discrete loop: log-spaced up to just below Nyquist plus a cluster
    of ``n_resonance`` points over ``f (1 +- 4 zeta) +- 0.5 %`` around every pole of damping
    ratio below :data:`RESONANCE_DAMPING` (``s = ln(z) / T``), where the response turns fastest.
    """
    period = float(system.dt)
    nyquist = 0.5 / period
    top = nyquist * (1.0 - 1e-9)
    parts = [np.geomspace(low_hz, top, int(n_log))]
    for z in np.atleast_1d(system.poles()):
        if z == 0 or z.imag <= 0.0:
            continue
        s = complex(np.log(z)) / period
        frequency, damping = abs(s.imag) / (2.0 * math.pi), -s.real / abs(s)
        if damping < RESONANCE_DAMPING and low_hz < frequency < top:
            width = (4.0 * max(damping, 0.0) + 0.005) * frequency
            parts.append(np.linspace(max(low_hz, frequency - width), min(top, frequency + width), int(n_resonance)))
    grid = np.unique(np.concatenate(parts))
    return grid[np.concatenate([[True], np.diff(grid) > 1e-9 * grid[1:]])]


def loop_crossings(system, frequencies_hz=None, disk: bool = True) -> LoopCrossings:
    """Frequency response, crossings and disk margins of a SISO loop (python-control).

    Parameters
    ----------
    system : control.StateSpace or control.TransferFunction
        The loop ``L`` (negative feedback convention), discrete with sample period ``dt``.
    frequencies_hz : array_like, optional
        Grid below the Nyquist frequency [Hz]; crossings are refined between its points.
        Default :func:`loop_frequencies`.
    disk : bool
        Also the disk margins at every grid frequency.
    """
    import warnings

    import control

    if frequencies_hz is None:
        frequencies_hz = loop_frequencies(system)
    frequencies_hz = np.asarray(frequencies_hz, dtype=float)
    omega = 2.0 * math.pi * frequencies_hz
    response = np.asarray(control.frequency_response(system, omega).complex, dtype=complex).reshape(-1)
    with np.errstate(divide="ignore", invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        gm, pm, _, w180, wc, _ = control.stability_margins(control.frd(response, omega), returnall=True)
        gm_db = 20.0 * np.log10(np.asarray(gm, dtype=float))
    alpha = dgm = dpm = None
    if disk:
        with np.errstate(divide="ignore", invalid="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            alpha, dgm, dpm = (np.asarray(x, dtype=float) for x in control.disk_margins(system, omega, returnall=True))
    return LoopCrossings(frequencies_hz, response, np.asarray(w180, dtype=float) / (2.0 * math.pi), gm_db,
                         np.asarray(wc, dtype=float) / (2.0 * math.pi), np.asarray(pm, dtype=float), alpha, dgm, dpm)


@dataclass(frozen=True)
class BandMargins:
    """Margins of the loop in one frequency band.

    Attributes
    ----------
    name : str
        ``"rigid"`` or ``"bending i"``.
    plane : str
    frequency_hz : float
        The band's mode frequency (open-loop damped frequency; nan for the rigid loop).
    band_hz : tuple of float
    gain_margin_db : float or None
        ``-20 log10 |L|`` at the phase crossover (``L`` real negative) closest to ``|L| = 1``;
        None if the band has none. Negative where ``|L| > 1`` there.
    phase_crossover_hz : float or None
    phase_margin_deg : float or None
        Distance of ``angle(L)`` from -180 deg at the gain crossover (``|L| = 1``) whose angle is
        closest to -180 deg (the one closest to the point -1); None if none in the band.
    crossover_hz : float or None
        Gain crossover frequency of the phase margin.
    stabilization : str or None
        ``"gain"`` (``|L| < 1`` throughout the band) or ``"phase"`` (``|L|`` reaches 1: the mode
        relies on its phase); None for the rigid loop.
    peak_gain_db : float
        Largest ``20 log10 |L|`` on the band's grid [dB].
    disk_gain_margin_db, disk_phase_margin_deg : float or None
        Balanced disk margins (python-control), worst over the band.
    disk_margin_hz : float or None
        Frequency of that worst disk margin.
    """

    name: str
    plane: str
    frequency_hz: float
    band_hz: tuple
    gain_margin_db: float | None
    phase_crossover_hz: float | None
    phase_margin_deg: float | None
    crossover_hz: float | None
    stabilization: str | None = None
    peak_gain_db: float = math.nan
    disk_gain_margin_db: float | None = None
    disk_phase_margin_deg: float | None = None
    disk_margin_hz: float | None = None


def band_margins(crossings: LoopCrossings, band: tuple, name: str, plane: str, frequency_hz: float,
                 structural: bool = True) -> BandMargins:
    """Gain, phase and disk margins of a loop in ``band`` = (low, high) [Hz] (SPEC section 10).

    The gain margin at the band's phase crossover closest to ``|L| = 1``, the phase margin at its
    gain crossover closest to -180 deg (reported as the distance, >= 0); ``structural`` bands
    are labelled gain- or phase-stabilized.
    """
    low, high = float(band[0]), float(band[1])

    def within(values):
        return (values >= low) & (values <= high)

    gain_margin = phase_crossover = phase_margin = crossover = None
    inside = within(crossings.phase_crossovers_hz)
    if np.any(inside):
        values, at = crossings.phase_crossover_gain_margin_db[inside], crossings.phase_crossovers_hz[inside]
        k = int(np.argmin(np.abs(values)))
        gain_margin, phase_crossover = float(values[k]), float(at[k])
    inside = within(crossings.gain_crossovers_hz)
    if np.any(inside):
        values, at = crossings.gain_crossover_phase_deg[inside], crossings.gain_crossovers_hz[inside]
        k = int(np.argmin(np.abs(values)))
        phase_margin, crossover = float(abs(values[k])), float(at[k])
    grid = within(crossings.frequencies_hz)
    peak = -math.inf
    if np.any(grid):
        largest = float(np.max(np.abs(crossings.response[grid])))
        peak = 20.0 * math.log10(largest) if largest > 0.0 else -math.inf  # K = 0: L = 0
    stabilization = None
    if structural:
        stabilization = "phase" if (peak >= 0.0 or crossover is not None
                                    or (gain_margin is not None and gain_margin <= 0.0)) else "gain"
    disk_gm = disk_pm = disk_hz = None
    if crossings.disk_alpha is not None and np.any(grid):
        alpha = np.where(grid, crossings.disk_alpha, np.inf)
        k = int(np.argmin(alpha))
        disk_gm, disk_pm = float(crossings.disk_gain_margin_db[k]), float(crossings.disk_phase_margin_deg[k])
        disk_hz = float(crossings.frequencies_hz[k])
    return BandMargins(name, plane, frequency_hz, (low, high), gain_margin, phase_crossover, phase_margin, crossover,
                       stabilization, peak, disk_gm, disk_pm, disk_hz)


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
        L on ``frequencies_hz`` (python-control's frequency response of the loop system).
    jacobian_consistency : float
    rigid_loop_response : numpy.ndarray (complex) or None
        The rigid-only loop on ``frequencies_hz``.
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
    rigid_loop_response: np.ndarray | None = field(default=None, repr=False)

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
                       "phase_crossover_hz": number(band.phase_crossover_hz), "stabilization": band.stabilization,
                       "peak_gain_db": number(band.peak_gain_db),
                       "disk_gain_margin_db": number(band.disk_gain_margin_db),
                       "disk_phase_margin_deg": number(band.disk_phase_margin_deg),
                       "disk_margin_hz": number(band.disk_margin_hz)} for k, band in enumerate(self.modes)],
            "rigid": {"source": "rigid-only loop (elastic states removed)",
                      "peak_gain_db": number(self.rigid.peak_gain_db),
                      "disk_gain_margin_db": number(self.rigid.disk_gain_margin_db),
                      "disk_phase_margin_deg": number(self.rigid.disk_phase_margin_deg),
                      "disk_margin_hz": number(self.rigid.disk_margin_hz)},
            "phase_margin_convention": "distance of angle(L) from -180 deg at the gain crossover closest to -1",
            "closed_loop_eigenvalues": self.closed_loop_table(),
            "jacobian_consistency": number(self.jacobian_consistency),
        }
        return result


def analyse_loop(loop: ServoLoop, n_frequencies: int = FREQUENCY_POINTS, with_critical: bool = True,
                 with_roots: bool = True, with_rigid: bool = True, with_disk: bool = True) -> ServoAnalysis:
    """Margins, closed-loop roots and critical gain of a :class:`ServoLoop` at its rate gain.

    The full loop and the rigid-only loop (:meth:`ServoLoop.rigid_only`) are built as
    python-control state-space systems (:meth:`ServoLoop.loop_system`); their frequency
    responses, crossings and disk margins come from python-control (:func:`loop_crossings`).
    Rigid margins: every crossing of the rigid-only loop up to the Nyquist frequency. Structural
    margins: the full loop's crossings in each bending mode's band (from half the first mode's
    frequency, between geometric means of neighbouring modes, the last up to Nyquist).
    ``with_roots=False`` skips the labelling of the closed-loop roots (their values are kept);
    ``with_rigid`` and ``with_disk`` switch off the rigid-only loop and the disk margins.
    """
    params, plant = loop.params, loop.plant
    gain = params.rate_gain_s
    nyquist = 0.5 / params.sample_period_s
    system = loop.loop_system(gain)
    frequencies = loop_frequencies(system, int(n_frequencies))
    full = loop_crossings(system, frequencies, disk=with_disk)
    mode_hz = plant.bending_frequencies_hz("pitch")
    first = mode_hz[0] if len(mode_hz) else nyquist
    rigid_crossings = None
    if with_rigid:
        rigid_crossings = loop_crossings(loop.rigid_only().loop_system(gain), frequencies, disk=with_disk)
        rigid = band_margins(rigid_crossings, (0.0, nyquist), "rigid", "pitch", math.nan, structural=False)
    else:
        rigid = BandMargins("rigid", "pitch", math.nan, (0.0, nyquist), None, None, None, None)
    modes = []
    for i, f_i in enumerate(mode_hz):
        low = RIGID_BAND_FRACTION * first if i == 0 else math.sqrt(mode_hz[i - 1] * f_i)
        high = math.sqrt(f_i * mode_hz[i + 1]) if i + 1 < len(mode_hz) else nyquist
        modes.append(band_margins(full, (min(low, nyquist), min(high, nyquist)), f"bending {i + 1}", "pitch",
                                  float(f_i)))
    if with_roots:
        roots, labels = loop.track(gain)
    else:
        roots = np.linalg.eigvals(loop.closed_loop_matrix(gain))
        labels = ["unlabelled"] * len(roots)
    stable = bool(np.max(np.abs(roots)) < 1.0)
    critical = critical_gain(loop) if with_critical else CriticalGain(math.nan, "not computed", None, math.nan, complex(math.nan))
    return ServoAnalysis(plant.point, params, plant.imu_station_m, loop.channels, loop.communication_step_s,
                         loop.command_delay_samples, rigid,
                         modes, critical, roots, labels, stable, frequencies, full.response, plant.jacobian_consistency,
                         None if rigid_crossings is None else rigid_crossings.response)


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
        result = analyse_loop(loop, n_frequencies=300, with_critical=with_critical, with_roots=False,
                              with_rigid=False, with_disk=False)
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


# ---------------------------------------------------------------------------------------------
# Requirements
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class MarginRequirements:
    """Stability-margin requirements (the usual flight-control practice; configurable).

    Attributes
    ----------
    rigid_gain_margin_db, rigid_phase_margin_deg : float
        Rigid-body loop (default 6 dB and 45 deg).
    structural_gain_margin_db : float
        A gain-stabilized bending mode (default 8 dB).
    structural_phase_margin_deg : float
        A phase-stabilized bending mode (default 60 deg).
    """

    rigid_gain_margin_db: float = 6.0
    rigid_phase_margin_deg: float = 45.0
    structural_gain_margin_db: float = 8.0
    structural_phase_margin_deg: float = 60.0

    def __post_init__(self):
        for name in ("rigid_gain_margin_db", "rigid_phase_margin_deg", "structural_gain_margin_db",
                     "structural_phase_margin_deg"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise InputError(f"{name} = {value!r} must be a finite number >= 0")


def requirement_rows(analysis: "ServoAnalysis", requirements: MarginRequirements | None = None) -> list[dict]:
    """Each margin of ``analysis`` against ``requirements``: one row per checked margin.

    Rigid loop: its gain margin and its phase margin (a loop that never crosses ``|L| = 1`` or
    -180 deg has an infinite margin: pass, said in ``note``). A gain-stabilized mode: its gain
    margin, or ``-peak |L|`` of its band when the band has no phase crossover (a lower bound of the
    gain margin). A phase-stabilized mode: its phase margin.

    Returns
    -------
    list of dict
        ``band``, ``stabilization``, ``margin`` ("gain" or "phase"), ``value`` (dB or deg, None
        when infinite), ``required``, ``unit``, ``frequency_hz``, ``passed`` (bool), ``note``.
    """
    requirements = requirements or MarginRequirements()
    rows = []

    def row(band, stabilization, margin, value, required, unit, frequency, note=""):
        passed = True if value is None else bool(value >= required)
        rows.append({"band": band, "stabilization": stabilization, "margin": margin, "value": value,
                     "required": required, "unit": unit, "frequency_hz": frequency, "passed": passed, "note": note})

    rigid = analysis.rigid
    row("rigid", None, "gain", rigid.gain_margin_db, requirements.rigid_gain_margin_db, "dB", rigid.phase_crossover_hz,
        "" if rigid.gain_margin_db is not None else "no -180 deg crossing: infinite")
    row("rigid", None, "phase", rigid.phase_margin_deg, requirements.rigid_phase_margin_deg, "deg", rigid.crossover_hz,
        "" if rigid.phase_margin_deg is not None else "|L| < 1 throughout: infinite")
    for band in analysis.modes:
        if band.stabilization == "gain":
            if band.gain_margin_db is not None:
                row(band.name, "gain", "gain", band.gain_margin_db, requirements.structural_gain_margin_db, "dB",
                    band.phase_crossover_hz)
            else:
                bound = None if not math.isfinite(band.peak_gain_db) else -band.peak_gain_db
                row(band.name, "gain", "gain", bound, requirements.structural_gain_margin_db, "dB", None,
                    "no -180 deg crossing in the band: -peak |L| (a lower bound)")
        else:
            if band.phase_margin_deg is not None:
                row(band.name, "phase", "phase", band.phase_margin_deg, requirements.structural_phase_margin_deg,
                    "deg", band.crossover_hz)
            else:
                rows.append({"band": band.name, "stabilization": "phase", "margin": "phase", "value": None,
                             "required": requirements.structural_phase_margin_deg, "unit": "deg",
                             "frequency_hz": None, "passed": False,
                             "note": "|L| >= 1 across the band: no gain crossover to measure"})
    return rows


# ---------------------------------------------------------------------------------------------
# The stable gain window
# ---------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class GainWindow:
    """The stable window [K_min, K_max] of the rate gain at an operating point.

    Attributes
    ----------
    k_min_s, k_max_s : float
        Bounds [s] of the first interval of K >= 0 on which every closed-loop root lies inside the
        unit circle (K_min = 0 when the open loop is stable; K_max = inf when stable up to
        :data:`GAIN_SCAN_END_S`); nan when no gain up to it is stable.
    lower_mode, upper_mode : str
        The root that is unstable just below K_min (``"none"`` at K_min = 0) and the one that
        leaves the unit circle at K_max (followed from K = 0, :meth:`ServoLoop.track`).
    lower_frequency_hz, upper_frequency_hz : float
        Their frequencies there.
    """

    k_min_s: float
    k_max_s: float
    lower_mode: str
    upper_mode: str
    lower_frequency_hz: float
    upper_frequency_hz: float

    @property
    def empty(self) -> bool:
        """True when no rate gain stabilizes the loop."""
        return not math.isfinite(self.k_min_s)

    def contains(self, rate_gain_s: float) -> bool:
        """True when ``rate_gain_s`` lies inside the window."""
        return (not self.empty) and self.k_min_s <= rate_gain_s < self.k_max_s


def _unstable_root(loop: ServoLoop, gain: float) -> tuple[str, float]:
    roots, labels = loop.track(gain)
    k = int(np.argmax(np.abs(roots)))
    return labels[k], abs(np.angle(roots[k])) / (2.0 * math.pi * loop.params.sample_period_s)


def stable_window(loop: ServoLoop) -> GainWindow:
    """[K_min, K_max] of the rate gain, following the closed-loop spectral radius from K = 0.

    A geometric scan in K from :data:`GAIN_SCAN_START_S` (ratio :data:`GAIN_SCAN_RATIO`) to
    :data:`GAIN_SCAN_END_S` finds the first stable interval, each end refined with Brent's method;
    the mode bounding each end is the root outside the unit circle just beyond it, followed from
    K = 0. Windows narrower than the scan ratio may be missed (said in the docs).
    """
    from scipy.optimize import brentq

    def margin(gain):
        return loop.spectral_radius(gain) - 1.0

    if margin(0.0) < 0.0:
        critical = critical_gain(loop)
        return GainWindow(0.0, critical.rate_gain_s, "none", critical.mode, math.nan, critical.frequency_hz)
    previous, gain = 0.0, GAIN_SCAN_START_S
    low = None
    while gain <= GAIN_SCAN_END_S:
        if margin(gain) < 0.0:
            low = brentq(margin, previous, gain, xtol=1e-12, rtol=1e-9)
            break
        previous, gain = gain, gain * GAIN_SCAN_RATIO
    if low is None:
        mode, frequency = _unstable_root(loop, GAIN_SCAN_END_S)
        return GainWindow(math.nan, math.nan, mode, mode, frequency, frequency)
    lower_mode, lower_frequency = _unstable_root(loop, low * (1.0 - 1e-6))
    previous = gain
    high = math.inf
    while gain <= GAIN_SCAN_END_S:
        if margin(gain) >= 0.0:
            high = brentq(margin, previous, gain, xtol=1e-12, rtol=1e-9)
            break
        previous, gain = gain, gain * GAIN_SCAN_RATIO
    upper_mode, upper_frequency = ("none", math.nan)
    if math.isfinite(high):
        upper_mode, upper_frequency = _unstable_root(loop, high * (1.0 + 1e-6))
    return GainWindow(float(low), float(high), lower_mode, upper_mode, lower_frequency, upper_frequency)


def window_sweep(points, params: autopilot.AutopilotParameters, imu_station_m: float | None = None,
                 loops="pitch", vehicle=None, n_bending_modes: int = 3, n_torsion_modes: int = 1,
                 progress=None) -> list[dict]:
    """Stable window and margins at the rate gain at each operating point (one modal analysis).

    Parameters
    ----------
    points : sequence of OperatingPoint
    params : AutopilotParameters
        The rate gain of the margins.
    progress : callable, optional
        Called with the number of points done.

    Returns
    -------
    list of dict
        Per point: ``mach``, ``altitude_m``, ``dynamic_pressure_pa``, ``thrust_n``, ``k_min_s``,
        ``k_max_s``, ``lower_mode``, ``upper_mode``, ``stable_at_gain``, ``rigid_gain_margin_db``,
        ``rigid_phase_margin_deg``, ``mode1_gain_margin_db``, ``mode1_phase_margin_deg``,
        ``mode1_stabilization`` (None where undefined).
    """
    from ..dynamics import ModelOptions, build_model
    from .operating_point import analysis_options

    modal = None
    rows = []
    for k, point in enumerate(points):
        options = analysis_options(ModelOptions(n_bending_modes=n_bending_modes, n_torsion_modes=n_torsion_modes),
                                   point.thrust_n)
        model = build_model(vehicle, None, options, modal=modal)
        modal = model.modal
        loop = ServoLoop(vehicle_plant(model, point, imu_station_m), params, loops)
        window = stable_window(loop)
        result = analyse_loop(loop, with_critical=False, with_roots=False, with_disk=False)
        mode1 = result.modes[0] if result.modes else None
        rows.append({
            "mach": point.mach, "altitude_m": point.altitude_m, "dynamic_pressure_pa": point.dynamic_pressure_pa,
            "thrust_n": point.thrust_n, "k_min_s": window.k_min_s, "k_max_s": window.k_max_s,
            "lower_mode": window.lower_mode, "upper_mode": window.upper_mode,
            "stable_at_gain": bool(result.closed_loop_stable),
            "rigid_gain_margin_db": result.rigid.gain_margin_db, "rigid_phase_margin_deg": result.rigid.phase_margin_deg,
            "mode1_gain_margin_db": None if mode1 is None else mode1.gain_margin_db,
            "mode1_phase_margin_deg": None if mode1 is None else mode1.phase_margin_deg,
            "mode1_stabilization": None if mode1 is None else mode1.stabilization,
        })
        if progress is not None:
            progress(k + 1)
    return rows


def trajectory_points(times_s, vehicle=None) -> list[OperatingPoint]:
    """Operating points along scenario A's rigid-vehicle flight at ``times_s`` [s]: Mach, dynamic
    pressure, altitude and thrust from :func:`flexvehicle.simulate.simulate` (10 ms output)."""
    from ..dynamics import ModelOptions
    from ..simulate import scenario_a, simulate

    times = np.asarray(sorted(float(t) for t in times_s))
    if times.size == 0 or times[0] < 0.0 or times[-1] > 10.0:
        raise InputError(f"sweep times {times.tolist()} must lie within scenario A's 0..10 s")
    run = simulate(scenario_a(), ModelOptions(elastic=False), stop_s=max(float(times[-1]), 0.01),
                   output_interval_s=0.01, step_s=1e-3)
    table = run.table
    points = []
    for t in times:
        k = int(np.argmin(np.abs(table["time"] - t)))
        points.append(OperatingPoint(float(table["mach"][k]), float(table["dynamic_pressure"][k]),
                                     float(table["thrust"][k]), float(table["altitude"][k])))
    return points


# ---------------------------------------------------------------------------------------------
# Linear models out
# ---------------------------------------------------------------------------------------------
#: Formats of :func:`export_linear_models`, by file suffix.
EXPORT_FORMATS = (".npz", ".mat")


def state_unit(name: str) -> str:
    """SI unit of a reduced state, an actuator, notch or delay state of the loop."""
    if name in ("v", "w"):
        return "m/s"
    if name in ("p", "q", "r"):
        return "rad/s"
    if name.startswith(("zeta_dot_", "eta_dot_")):
        return "m/s"
    if name.startswith(("zeta_", "eta_")):
        return "m"
    if name.startswith("gamma_dot_"):
        return "rad/s"
    if name.startswith("gamma_"):
        return "rad"
    if name.startswith("actuator_"):
        return "rad, rad/s (position, rate of each channel)"
    return "rad/s" if name.startswith("notch_") else "rad"


def linear_models(loop: ServoLoop) -> dict:
    """The plant and the broken loop as arrays and names (what :func:`export_linear_models` writes).

    ``plant_*``: the continuous speed-held vehicle ``dz/dt = A z + B delta``, ``y = C z + D delta``
    (fins in, gyro out); ``loop_*``: the discrete loop ``L`` at the rate gain
    (:meth:`ServoLoop.loop_system`, sample time ``loop_dt``), input the pitch command at the
    actuator input, output minus the pitch command (negative feedback: closed loop 1 + L = 0).
    """
    plant = loop.plant
    system = loop.loop_system(loop.params.rate_gain_s)
    loop_states = list(system.state_labels)
    point = plant.point
    return {
        "plant_A": plant.a, "plant_B": plant.b, "plant_C": plant.c, "plant_D": np.zeros((3, 3)),
        "plant_states": list(plant.names), "plant_state_units": [state_unit(n) for n in plant.names],
        "plant_inputs": ["fin_pitch", "fin_yaw", "fin_roll"], "plant_input_units": ["rad"] * 3,
        "plant_outputs": ["imu_p", "imu_q", "imu_r"], "plant_output_units": ["rad/s"] * 3,
        "loop_A": system.A, "loop_B": system.B, "loop_C": system.C, "loop_D": system.D,
        "loop_dt": float(system.dt), "loop_states": loop_states,
        "loop_state_units": [state_unit(n) for n in loop_states],
        "loop_inputs": list(system.input_labels), "loop_input_units": ["rad"],
        "loop_outputs": list(system.output_labels), "loop_output_units": ["rad"],
        "mach": point.mach, "dynamic_pressure_pa": point.dynamic_pressure_pa, "altitude_m": point.altitude_m,
        "thrust_n": point.thrust_n, "imu_station_m": plant.imu_station_m,
        "rate_gain_s": loop.params.rate_gain_s, "sample_period_s": loop.params.sample_period_s,
        "closed_channels": list(loop.channels), "communication_step_s": loop.communication_step_s,
        "command_delay_samples": loop.command_delay_samples,
    }


def export_linear_models(loop: ServoLoop, path) -> None:
    """Write :func:`linear_models` to ``path`` (``.npz`` with numpy, ``.mat`` with scipy.io).

    Names are string arrays (cell arrays of char in MATLAB). Written to a temporary file first
    and renamed, so a failure leaves no half-written file. Loading into python-control::

        d = numpy.load("ase.npz")
        L = control.ss(d["loop_A"], d["loop_B"], d["loop_C"], d["loop_D"], float(d["loop_dt"]))
        print(control.stability_margins(L))   # or scipy.io.loadmat("ase.mat") for the .mat
    """
    import os
    import tempfile
    from pathlib import Path

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in EXPORT_FORMATS:
        raise InputError(f"export file {str(path)!r} must end in {' or '.join(EXPORT_FORMATS)}")
    data = linear_models(loop)
    arrays = {key: (np.array(value, dtype=object if suffix == ".mat" else str) if isinstance(value, list)
                    else np.asarray(value)) for key, value in data.items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(suffix=suffix, dir=path.parent, prefix=".export-")
    os.close(handle)
    try:
        if suffix == ".npz":
            with open(temporary, "wb") as stream:
                np.savez(stream, **arrays)
        else:
            from scipy.io import savemat

            savemat(temporary, arrays)
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise


def closed_loop_boundary(model, point: OperatingPoint, params: autopilot.AutopilotParameters,
                         imu_station_m: float | None = None, loops="pitch", maximum_pa: float = 4.0e6,
                         step_ratio: float = 1.05) -> dict:
    """The dynamic pressure at which the closed loop first loses stability, at fixed Mach.

    Starting from ``point`` (which must be closed-loop stable), the dynamic pressure is raised in
    geometric steps of ``step_ratio`` (the vehicle relinearized, the scheduled attitude gain
    re-evaluated at each) until the spectral radius reaches 1, then refined by bisection to 0.1 %.

    Returns
    -------
    dict
        ``dynamic_pressure_pa`` (inf if stable up to ``maximum_pa``; nan if unstable at the
        start), ``mode`` (the root that leaves the unit circle), ``frequency_hz``.
    """
    import dataclasses

    def loop_at(qbar):
        here = dataclasses.replace(point, dynamic_pressure_pa=float(qbar))
        return ServoLoop(vehicle_plant(model, here, imu_station_m), params, loops)

    def radius(qbar):
        return loop_at(qbar).spectral_radius(params.rate_gain_s)

    start = float(point.dynamic_pressure_pa)
    if radius(start) >= 1.0:
        return {"dynamic_pressure_pa": math.nan, "mode": "unstable at the start", "frequency_hz": math.nan}
    low, high = start, start * step_ratio
    while high <= maximum_pa and radius(high) < 1.0:
        low, high = high, high * step_ratio
    if high > maximum_pa:
        return {"dynamic_pressure_pa": math.inf, "mode": "none", "frequency_hz": math.nan}
    while high - low > 1e-3 * low:
        middle = 0.5 * (low + high)
        low, high = (middle, high) if radius(middle) < 1.0 else (low, middle)
    mode, frequency = _unstable_root(loop_at(high), params.rate_gain_s)
    return {"dynamic_pressure_pa": float(high), "mode": mode, "frequency_hz": float(frequency)}
