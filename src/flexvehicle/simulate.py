"""Monolithic flight simulation: the in-process reference for the FMUs (SPEC sections 4 and 6).

A :class:`Scenario` names the vehicle, the motor, the atmosphere and the initial condition;
:func:`simulate` builds the model, integrates it with fixed-step RK4 and records the derived
outputs. Two ways to feed the environment:

* default: the atmosphere (at the current altitude) and the thrust (at the current time) are
  evaluated at every RK4 stage. A step that contains a thrust breakpoint (ignition, burn-out,
  a table point: :attr:`ThrustCurve.breakpoints_s`) is split there, and the last stage of a
  step (or piece) that ends at a breakpoint sees the thrust just before it, so that the
  delivered impulse keeps the integrator's fourth order (a stage at burn-out that saw the
  motor off would lose ``T h / 6``, an error of first order in h);
* input hold (``input_hold_s = H``): they are evaluated at ``t_n = n H`` from the state at
  ``t_n`` and held over ``[t_n, t_n + H]``, exactly as a co-simulation master feeds the
  FlexibleVehicle FMU, which sub-steps ``H`` with ``ceil(H / step_s)`` RK4 steps. Runs in
  this mode reproduce the FMU bit for bit.

Turbulence and gusts (SPEC section 13, :mod:`flexvehicle.turbulence`; scenario keys
``turbulence``, ``turbulence_seed``, ``turbulence_sigma_m_s``, ``turbulence_length_m``,
``gust_*``): the wind is sampled at the start of every interval (the RK4 step, or the input
hold) and held over it, exactly as the Wind FMU feeds the vehicle through a Gauss-Seidel
master: over each interval the field advances by the airspeed at the interval's start times
its length (length scales at that altitude), and the path-frame components at its end are
turned into NED with the flight path angle and heading of the vehicle's inertial velocity at its
start (state only, as the FlexibleVehicle FMU outputs them; one interval old, 1e-5 rad or so),
the mean wind added. At t = 0 the scenario's flight path angle and heading turn them.
The table gains ``wind_north, wind_east, wind_down`` (the wind held from ``t``) and
``turbulence_u, turbulence_v, turbulence_w`` (the path-frame components, gust included). The
initial alpha0 and beta0 are relative to the whole wind at t = 0. The field is uniform along the
body (no penetration delay; see :mod:`flexvehicle.turbulence` for what that neglects).

The run stops with the reason when ``|alpha|`` or ``|beta|`` exceeds the scenario's limit
(10 deg by default, SPEC section 6) or the state becomes non-finite.

Closed loop (SPEC section 10): ``simulate(..., autopilot=AutopilotParameters(...))`` flies the
vehicle with the discrete autopilot of :mod:`flexvehicle.autopilot`, in input-hold mode (the hold
defaults to the sample period), exchanging exactly as the co-simulation master does with the
Autopilot FMU (neither has direct feedthrough): at ``t_n`` the vehicle receives the actuator
positions the autopilot has at ``t_n`` and holds them over ``[t_n, t_n + H]``, and the autopilot
receives the gyro rates of the vehicle's state at ``t_n`` (``imu_p, imu_q, imu_r`` at the model's
``imu_station_m``) and advances over the same step. The table gains the columns ``fin_pitch``,
``fin_yaw``, ``fin_roll`` (the positions the vehicle holds from ``t``) and
``fin_pitch_command`` etc. (the autopilot's held commands).
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np

from . import aero as aero_module
from . import atmosphere, files
from . import autopilot as autopilot_module
from . import vehicle as vehicle_module
from .constants import RAD_PER_DEG, rad_to_deg
from .dynamics import FlexibleVehicleModel, FlightInputs, InitialConditions, ModelOptions, build_model, output_unit
from .errors import InputError
from .limits import MAX_THRUST_SCALE, check_name, shown
from .integrate import check_step, renormalize_quaternion, rk4_step_across_breakpoints
from .thrust import ThrustCurve
from .timegrid import grid_times, whole_steps
from .turbulence import WindField, WindSettings, check_severity, velocity_angles


@dataclass(frozen=True)
class Scenario:
    """A flight to simulate.

    Attributes
    ----------
    name : str
        Label used in file names and reports.
    initial : InitialConditions
        Initial flight condition (angles in rad).
    duration_s : float
        Simulated time [s].
    vehicle_file : str or None
        Vehicle JSON; None is the embedded vehicle A.
    aero_model_file : str or None
        Aerodynamic model-set JSON; None takes the vehicle's.
    thrust_curve_file : str or None
        Thrust curve (CSV ``time_s,thrust_N`` or RASP .eng); None takes the vehicle's motor.
    thrust_scale : float
        Factor on the thrust curve.
    ignition_time_s : float
        Time of motor ignition [s].
    temperature_offset_k : float
        ISA + dT temperature offset [K].
    alpha_limit_deg : float
        Divergence criterion on ``|alpha|`` and ``|beta|`` [deg].
    wind_ned_m_s : tuple of 3 floats
        Constant (mean) wind in NED [m/s].
    turbulence : int
        Dryden turbulence (SPEC section 13, :mod:`flexvehicle.turbulence`): 0 none, 1 light,
        2 moderate, 3 severe (the JSON file may give the name).
    turbulence_seed : int
        Seed of the turbulence field (>= 0): the same seed gives the same field bit for bit.
    turbulence_sigma_m_s, turbulence_length_m : tuple of 3 floats
        (u, v, w) intensities [m/s] and length scales [m]; 0 = from the severity and the
        altitude (MIL-F-8785C), a positive value overrides.
    gust_amplitude_m_s, gust_length_m, gust_start_m : float
        Discrete "1 - cosine" gust: amplitude v_m [m/s], distance to its peak d_m [m], start
        [m of flown distance].
    gust_direction : int
        Path-frame component of the gust: 1 u, 2 v, 3 w.
    load_stations_m : tuple of floats
        Stations [m] whose internal loads (SPEC section 12, :mod:`flexvehicle.loads`) the run
        records as columns, with the loads envelope over the body; empty (default): none.
    variable_mass : bool
        Burn the propellant (SPEC section 12, :mod:`flexvehicle.propellant`): mass, CG, inertias
        and quasi-steady modes follow the burned fraction, with the variable-mass rigid terms.
        The vehicle needs a ``propellant`` block; the embedded vehicle A becomes
        :func:`flexvehicle.vehicle.vehicle_a_propellant`. False (default): constant mass, the paper.
    thrust_misalignment_pitch_rad, thrust_misalignment_yaw_rad : float
        Angles of the thrust line to the nozzle's axis [rad] (the model options of the same
        names, :class:`flexvehicle.dynamics.ModelOptions`; within [-0.2, 0.2] rad): positive
        pitch tilts the thrust toward body +z (nose up), positive yaw toward +y (nose left).
    cg_offset_y_m, cg_offset_z_m : float
        Lateral offset of the CG from the body axis [m] (model options of the same names;
        within the body radius).
    """

    name: str = "A"
    initial: InitialConditions = field(default_factory=InitialConditions)
    duration_s: float = 10.0
    vehicle_file: str | None = None
    aero_model_file: str | None = None
    thrust_curve_file: str | None = None
    thrust_scale: float = 1.0
    ignition_time_s: float = 0.0
    temperature_offset_k: float = 0.0
    alpha_limit_deg: float = 10.0
    wind_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence: int = 0
    turbulence_seed: int = 0
    turbulence_sigma_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    turbulence_length_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gust_amplitude_m_s: float = 0.0
    gust_length_m: float = 0.0
    gust_start_m: float = 0.0
    gust_direction: int = 3
    load_stations_m: tuple[float, ...] = ()
    variable_mass: bool = False
    thrust_misalignment_pitch_rad: float = 0.0
    thrust_misalignment_yaw_rad: float = 0.0
    cg_offset_y_m: float = 0.0
    cg_offset_z_m: float = 0.0

    def wind_settings(self) -> WindSettings:
        """The scenario's wind: mean wind, turbulence and gust (:class:`WindSettings`)."""
        return WindSettings(turbulence=self.turbulence, seed=self.turbulence_seed,
                            sigma_m_s=tuple(self.turbulence_sigma_m_s), length_m=tuple(self.turbulence_length_m),
                            mean_wind_ned_m_s=tuple(self.wind_ned_m_s), gust_amplitude_m_s=self.gust_amplitude_m_s,
                            gust_length_m=self.gust_length_m, gust_start_m=self.gust_start_m,
                            gust_direction=self.gust_direction)

    def validated(self) -> "Scenario":
        """Return self after checking every value (:class:`InputError` names a bad one)."""
        self.initial.validated()
        for name in ("duration_s", "alpha_limit_deg"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise InputError(f"scenario {name} = {value} must be > 0")
        if not (math.isfinite(self.thrust_scale) and 0.0 <= self.thrust_scale <= MAX_THRUST_SCALE):
            raise InputError(f"scenario thrust_scale = {self.thrust_scale} must be within [0, {MAX_THRUST_SCALE:g}]")
        for name in ("ignition_time_s", "temperature_offset_k"):
            if not math.isfinite(getattr(self, name)):
                raise InputError(f"scenario {name} = {getattr(self, name)} is not finite")
        if len(self.wind_ned_m_s) != 3 or not all(math.isfinite(v) for v in self.wind_ned_m_s):
            raise InputError(f"scenario wind_ned_m_s = {self.wind_ned_m_s} must be 3 finite numbers")
        self.wind_settings().validated(_WIND_NAMES)
        if not isinstance(self.variable_mass, bool):
            raise InputError(f"scenario variable_mass = {self.variable_mass!r} must be true or false")
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v >= 0.0
                   for v in self.load_stations_m):
            raise InputError(f"scenario load_stations_m = {list(self.load_stations_m)} must be stations >= 0 [m]")
        try:
            ModelOptions(**{key: getattr(self, key) for key in MISALIGNMENT_KEYS}).validated()
        except InputError as error:
            raise InputError(f"scenario {error}") from None
        return self


def scenario_a() -> Scenario:
    """The paper's reference flight, scenario A (SPEC section 6).

    Vehicle A at 1000 m, Mach 3.0, level flight heading north, alpha0 = 1.0 deg,
    beta0 = 0.5 deg, rates and elastic coordinates zero, 90 kN for 4 s, 10 s.
    """
    return Scenario(
        name="A",
        initial=InitialConditions(altitude_m=1000.0, mach=3.0, alpha_rad=1.0 * RAD_PER_DEG,
                                  beta_rad=0.5 * RAD_PER_DEG),
        duration_s=10.0,
    )


_INITIAL_KEYS_DEG = {"flight_path_angle_deg", "heading_deg", "alpha_deg", "beta_deg", "roll_deg",
                     "p_deg_s", "q_deg_s", "r_deg_s"}


#: Scenario keys that are model options (thrust misalignment and CG offset, :func:`scenario_options`).
MISALIGNMENT_KEYS = ("thrust_misalignment_pitch_rad", "thrust_misalignment_yaw_rad", "cg_offset_y_m", "cg_offset_z_m")
_SCENARIO_NUMBERS = ("duration_s", "thrust_scale", "ignition_time_s", "temperature_offset_k", "alpha_limit_deg",
                     "gust_amplitude_m_s", "gust_length_m", "gust_start_m") + MISALIGNMENT_KEYS
_SCENARIO_INTEGERS = ("turbulence_seed", "gust_direction")
_SCENARIO_TRIPLES = {"wind_ned_m_s": "[north, east, down] in m/s", "turbulence_sigma_m_s": "[u, v, w] in m/s",
                     "turbulence_length_m": "[u, v, w] in m"}
#: How scenario messages name the WindSettings fields.
_WIND_NAMES = {"turbulence": "scenario turbulence", "seed": "scenario turbulence_seed",
               "sigma_m_s": "scenario turbulence_sigma_m_s", "length_m": "scenario turbulence_length_m",
               "mean_wind_ned_m_s": "scenario wind_ned_m_s", "gust_amplitude_m_s": "scenario gust_amplitude_m_s",
               "gust_length_m": "scenario gust_length_m", "gust_start_m": "scenario gust_start_m",
               "gust_direction": "scenario gust_direction"}
_SCENARIO_FILES = ("vehicle_file", "aero_model_file", "thrust_curve_file")


def _json_type(value) -> str:
    return {bool: "a Boolean", str: "a string", list: "a list", dict: "an object", type(None): "null"}.get(
        type(value), "a number")


def _scenario_number(where: str, key: str, value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where}: {key} = {shown(value)} must be a number, "
                         f"not {_json_type(value)}")
    return float(value)


def load_scenario(path: str | os.PathLike) -> Scenario:
    """Read a scenario from JSON.

    The file holds the :class:`Scenario` fields (every one optional; the defaults are scenario
    A's); ``initial`` holds ``altitude_m``, ``mach``, ``north_m``, ``east_m`` and the angles
    either in radians (``alpha_rad``, ...) or in degrees (``alpha_deg``, ``p_deg_s``, ...).
    Relative file paths are relative to the scenario file. Unknown keys, values of the wrong
    JSON type (a string for a number, ``"wind_ned_m_s": 3``) and out-of-range values are
    :class:`InputError` naming the file, the key and the value. ``examples/scenario_a.json``
    is scenario A written out.
    """
    path = Path(path)
    try:
        data = files.parse_json(files.read_text(path, f"scenario file {path}", files.MAX_JSON_BYTES,
                                               missing=" does not exist"),
                                f"scenario file {path}")
    except FileNotFoundError:
        raise InputError(f"scenario file {path} does not exist") from None
    except IsADirectoryError:
        raise InputError(f"scenario file {path} is a folder") from None
    except UnicodeDecodeError:
        raise InputError(f"scenario file {path} is not UTF-8 text") from None
    except json.JSONDecodeError as error:
        raise InputError(f"scenario file {path}: line {error.lineno}: {error.msg}") from None
    except OSError as error:
        raise InputError(f"scenario file {path}: {error.strerror}") from None
    return scenario_from_data(data, f"scenario file {path}", path.parent)


def scenario_from_data(data, where: str, base_dir) -> Scenario:
    """A :class:`Scenario` from the parsed JSON of a scenario (see :func:`load_scenario`).

    ``where`` begins every message (e.g. ``"scenario file s.json"``); relative file names are
    relative to ``base_dir``. The Monte Carlo configuration embeds a scenario this way.
    """
    if not isinstance(data, dict):
        raise InputError(f"{where}: the top level must be an object")
    data = dict(data)
    known = {f.name for f in fields(Scenario)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise InputError(f"{where}: unknown key {unknown[0]!r} "
                         f"(known: {', '.join(sorted(known))})")
    initial_data = data.pop("initial", {})
    if not isinstance(initial_data, dict):
        raise InputError(f"{where}: initial = {shown(initial_data)} must be an object, "
                         f"not {_json_type(initial_data)}")
    initial_kwargs = {}
    initial_fields = {f.name for f in fields(InitialConditions)}
    for key, value in initial_data.items():
        if key in _INITIAL_KEYS_DEG:
            target = key.replace("_deg_s", "_rad_s").replace("_deg", "_rad")
            number = _scenario_number(where, f"initial.{key}", value) * RAD_PER_DEG
        elif key in initial_fields:
            target, number = key, _scenario_number(where, f"initial.{key}", value)
        else:
            allowed = sorted(set(_INITIAL_KEYS_DEG) | initial_fields)
            raise InputError(f"{where}: unknown initial-condition key {key!r} (known: {', '.join(allowed)})")
        if target in initial_kwargs:
            raise InputError(f"{where}: initial.{key} gives {target} a second time")
        initial_kwargs[target] = number
    if "name" in data and not isinstance(data["name"], str):
        raise InputError(f"{where}: name = {shown(data['name'])} must be a string")
    if "name" in data:
        check_name(data["name"], f"{where}: name")
    for key in _SCENARIO_NUMBERS:
        if key in data:
            data[key] = _scenario_number(where, key, data[key])
    for key in _SCENARIO_FILES:
        if key in data:
            if data[key] is not None and not isinstance(data[key], str):
                raise InputError(f"{where}: {key} = {shown(data[key])} must be a "
                                 "file name (a string) or null")
            data[key] = str((Path(base_dir) / data[key]).resolve()) if data[key] else None
    for key, meaning in _SCENARIO_TRIPLES.items():
        if key in data:
            triple = data[key]
            if not isinstance(triple, list) or len(triple) != 3:
                raise InputError(f"{where}: {key} = {shown(triple)} must be a list of "
                                 f"3 numbers {meaning}")
            data[key] = tuple(_scenario_number(where, key, v) for v in triple)
    for key in _SCENARIO_INTEGERS:
        if key in data:
            value = data[key]
            if isinstance(value, bool) or not isinstance(value, int):
                raise InputError(f"{where}: {key} = {shown(value)} must be an integer, "
                                 f"not {_json_type(value)}")
    if "turbulence" in data:
        value = data["turbulence"]
        if isinstance(value, bool) or not isinstance(value, (int, str)):
            raise InputError(f"{where}: turbulence = {shown(value)} must be 0-3 or one of "
                             "none, light, moderate, severe")
        try:
            data["turbulence"] = check_severity(value, "turbulence")
        except InputError as error:
            raise InputError(f"{where}: {error}") from None
    if "variable_mass" in data and not isinstance(data["variable_mass"], bool):
        raise InputError(f"{where}: variable_mass = {shown(data['variable_mass'])} must be true or "
                         f"false, not {_json_type(data['variable_mass'])}")
    if "load_stations_m" in data:
        stations = data["load_stations_m"]
        if not isinstance(stations, list):
            raise InputError(f"{where}: load_stations_m = {shown(stations)} must be a list of "
                             "stations from the nose in m")
        data["load_stations_m"] = tuple(_scenario_number(where, "load_stations_m", v) for v in stations)
    try:
        scenario = Scenario(initial=InitialConditions(**initial_kwargs), **data).validated()
    except InputError as error:
        raise InputError(f"{where}: {error}") from None
    return scenario


class Environment:
    """Atmosphere and motor as seen by the vehicle: ``inputs(t, altitude_m) -> FlightInputs``.

    Parameters
    ----------
    thrust_curve : ThrustCurve
        Motor thrust against time (scale and ignition time applied by the curve).
    temperature_offset_k : float
        ISA + dT [K].
    wind_ned_m_s : tuple of 3 floats
        Constant wind [m/s].
    """

    def __init__(self, thrust_curve: ThrustCurve, temperature_offset_k: float = 0.0,
                 wind_ned_m_s=(0.0, 0.0, 0.0)):
        self.thrust_curve = thrust_curve
        self.temperature_offset_k = float(temperature_offset_k)
        self.wind_ned_m_s = tuple(float(v) for v in wind_ned_m_s)

    def inputs(self, t_s: float, altitude_m: float, side: int = 0) -> FlightInputs:
        """The vehicle's inputs at time ``t_s`` and altitude ``altitude_m``.

        ``side`` -1 (+1) takes the thrust just before (after) ``t_s``, its limit from the left
        (right), see :meth:`ThrustCurve.thrust_n_scalar`; the motor state follows that thrust.
        """
        _, _, density, speed_of_sound = atmosphere.us1976_scalar(altitude_m, self.temperature_offset_k)
        thrust_n = self.thrust_curve.thrust_n_scalar(t_s, side)
        # FlightInputs(...) without the NamedTuple's Python-level __new__: every field given, the
        # three wind components and the fins at zero
        north, east, down = self.wind_ned_m_s
        return tuple.__new__(FlightInputs, (thrust_n, thrust_n > 0.0, density, speed_of_sound, north, east, down,
                                            0.0, 0.0, 0.0))


def scenario_environment(scenario: Scenario, vehicle) -> Environment:
    """The :class:`Environment` of a scenario (its motor, or the vehicle's)."""
    if scenario.thrust_curve_file:
        curve = ThrustCurve.from_file(scenario.thrust_curve_file)
    else:
        base_dir = Path(vehicle.source_path).parent if vehicle.source_path else None
        curve = ThrustCurve.from_spec(vehicle.motor, base_dir)
    curve = curve.with_options(thrust_scale=scenario.thrust_scale, ignition_time_s=scenario.ignition_time_s)
    return Environment(curve, scenario.temperature_offset_k, scenario.wind_ned_m_s)


def scenario_vehicle_and_aero(scenario: Scenario):
    """The vehicle and the aerodynamic model set of a scenario (the vehicle's when it names none)."""
    vehicle = vehicle_module.load_vehicle(scenario.vehicle_file) if scenario.vehicle_file else vehicle_module.vehicle_a()
    if scenario.aero_model_file:
        aero = aero_module.AeroModel.from_json(scenario.aero_model_file)
    elif vehicle.aero_model_file:
        aero = aero_module.AeroModel.from_json(vehicle.aero_model_file)
    else:
        aero = aero_module.vehicle_a_model()
    return vehicle, aero


def variable_mass_model(scenario: Scenario, options: ModelOptions, n_fractions: int | None = None):
    """The :class:`flexvehicle.propellant.VariableMassModel` of a scenario: its vehicle (the
    embedded vehicle A with its propellant, :func:`flexvehicle.vehicle.vehicle_a_propellant`, when
    the scenario names none), the mass flow from its motor as flown."""
    from . import propellant

    if scenario.vehicle_file:
        vehicle = vehicle_module.load_vehicle(scenario.vehicle_file)
        if vehicle.propellant is None:
            raise InputError(f"variable mass: vehicle file {scenario.vehicle_file} has no propellant block "
                             "(see docs/manual/loads-and-propellant.md)")
    else:
        vehicle = vehicle_module.vehicle_a_propellant()
    aero = aero_module.AeroModel.from_json(scenario.aero_model_file) if scenario.aero_model_file else None
    curve = scenario_environment(scenario, vehicle).thrust_curve
    schedule = propellant.BurnSchedule(curve)
    return propellant.VariableMassModel(vehicle, aero, options, total_impulse_ns=schedule.total_impulse_ns,
                                        n_fractions=n_fractions or propellant.DEFAULT_FRACTIONS)


def scenario_options(scenario: Scenario, options: ModelOptions) -> ModelOptions:
    """The model options with the scenario's thrust misalignment and CG offset
    (:data:`MISALIGNMENT_KEYS`): a non-zero scenario value is taken; the options may carry the
    same value, a different non-zero one is an :class:`InputError` (given twice)."""
    changes = {}
    for key in MISALIGNMENT_KEYS:
        value = float(getattr(scenario, key))
        if value != 0.0:
            current = float(getattr(options, key))
            if current != 0.0 and current != value:
                raise InputError(f"scenario {key} = {value!r} and the model option {key} = {current!r} "
                                 "differ: give it once")
            changes[key] = value
    return replace(options, **changes) if changes else options


def scenario_model(scenario: Scenario, options: ModelOptions) -> FlexibleVehicleModel:
    """Build the vehicle model of a scenario."""
    vehicle = vehicle_module.load_vehicle(scenario.vehicle_file) if scenario.vehicle_file else vehicle_module.vehicle_a()
    aero = aero_module.AeroModel.from_json(scenario.aero_model_file) if scenario.aero_model_file else None
    return build_model(vehicle, aero, options)


#: Columns recorded besides the model's derived outputs.
_EXTRA_COLUMNS = {"time": "s", "thrust": "N", "motor_on": "1", "air_density": "kg/m3", "speed_of_sound": "m/s",
                  "wind_north": "m/s", "wind_east": "m/s", "wind_down": "m/s",
                  "turbulence_u": "m/s", "turbulence_v": "m/s", "turbulence_w": "m/s"}


#: Columns :func:`flight_summary` needs.
_SUMMARY_COLUMNS = ("alpha", "beta", "q", "r", "mach", "dynamic_pressure")


def flight_summary(table: np.ndarray, diverged: bool, t_end_s: float, reason: str) -> dict:
    """Summary of a flight (JSON-ready), the same for monolithic and co-simulation runs.

    Parameters
    ----------
    table : numpy.ndarray
        Structured array with at least ``alpha``, ``beta``, ``q``, ``r`` [rad, rad/s],
        ``mach`` and ``dynamic_pressure`` [Pa]; its last row is the state at ``t_end_s``.
    diverged : bool
        Whether the divergence criterion stopped the run.
    t_end_s : float
        Time reached [s].
    reason : str
        Why the run ended.

    Returns
    -------
    dict
        ``diverged``, ``t_divergence`` [s] (None when it did not diverge), ``reason``,
        ``mach_at_divergence``, ``dynamic_pressure_at_divergence`` [Pa], ``t_end`` [s],
        ``max_abs_alpha``, ``max_abs_beta`` [deg], ``max_abs_q``, ``max_abs_r`` [deg/s],
        ``max_mach``, ``max_dynamic_pressure`` [Pa], and ``units`` naming these units.
    """
    names = table.dtype.names or ()
    missing = [name for name in _SUMMARY_COLUMNS if name not in names]
    if missing:
        raise InputError(f"no flight summary without the columns {', '.join(missing)}")
    last = table[-1]
    return {
        "diverged": bool(diverged),
        "t_divergence": float(t_end_s) if diverged else None,
        "reason": reason,
        "mach_at_divergence": float(last["mach"]) if diverged else None,
        "dynamic_pressure_at_divergence": float(last["dynamic_pressure"]) if diverged else None,
        "t_end": float(t_end_s),
        "max_abs_alpha": float(rad_to_deg(np.max(np.abs(table["alpha"])))),
        "max_abs_beta": float(rad_to_deg(np.max(np.abs(table["beta"])))),
        "max_abs_q": float(rad_to_deg(np.max(np.abs(table["q"])))),
        "max_abs_r": float(rad_to_deg(np.max(np.abs(table["r"])))),
        "max_mach": float(np.max(table["mach"])),
        "max_dynamic_pressure": float(np.max(table["dynamic_pressure"])),
        "units": {
            "t_divergence": "s", "t_end": "s", "dynamic_pressure_at_divergence": "Pa",
            "max_abs_alpha": "deg", "max_abs_beta": "deg", "max_abs_q": "deg/s",
            "max_abs_r": "deg/s", "max_dynamic_pressure": "Pa",
        },
    }


def format_summary(summaries: dict[str, dict]) -> str:
    """A readable table of :func:`flight_summary` results, one column per run."""
    labels = list(summaries)
    rows = [
        ("diverged", lambda s: "yes" if s["diverged"] else "no"),
        ("t_divergence [s]", lambda s: "-" if s["t_divergence"] is None else f"{s['t_divergence']:.4f}"),
        ("Mach at divergence", lambda s: "-" if s["mach_at_divergence"] is None else f"{s['mach_at_divergence']:.4f}"),
        ("qbar at divergence [Pa]", lambda s: "-" if s["dynamic_pressure_at_divergence"] is None
            else f"{s['dynamic_pressure_at_divergence']:.4e}"),
        ("t_end [s]", lambda s: f"{s['t_end']:.4f}"),
        ("max |alpha| [deg]", lambda s: f"{s['max_abs_alpha']:.4f}"),
        ("max |beta| [deg]", lambda s: f"{s['max_abs_beta']:.4f}"),
        ("max |q| [deg/s]", lambda s: f"{s['max_abs_q']:.4f}"),
        ("max |r| [deg/s]", lambda s: f"{s['max_abs_r']:.4f}"),
        ("max Mach", lambda s: f"{s['max_mach']:.4f}"),
        ("max qbar [Pa]", lambda s: f"{s['max_dynamic_pressure']:.4e}"),
    ]
    width = max(len(name) for name, _ in rows)
    columns = [max(12, len(label)) for label in labels]
    lines = [" " * width + "  " + "  ".join(label.rjust(c) for label, c in zip(labels, columns))]
    for name, cell in rows:
        lines.append(name.ljust(width) + "  " + "  ".join(cell(summaries[label]).rjust(c)
                                                        for label, c in zip(labels, columns)))
    for label in labels:
        lines.append(f"{label}: {summaries[label]['reason']}")
    return "\n".join(lines)


@dataclass
class SimulationRun:
    """Result of one simulated flight.

    Attributes
    ----------
    label : str
        e.g. ``"rigid"`` or ``"elastic"``.
    table : numpy.ndarray
        Structured array: ``time`` and every derived output, at the output interval (and at
        the last step).
    units : dict
        Unit of every column.
    diverged : bool
        True when the divergence criterion or a non-finite state stopped the run.
    t_end_s : float
        Time reached [s].
    reason : str
        Why the run ended.
    settings : dict
        Step, output interval, input hold, model options.
    loads_envelope : dict or None
        With load stations: the envelope of the internal loads over the recorded rows
        (:func:`flexvehicle.loads.envelope_table`): ``table`` (structured array, one row per
        envelope station) and ``units``; None without.
    """

    label: str
    table: np.ndarray
    units: dict
    diverged: bool
    t_end_s: float
    reason: str
    settings: dict
    loads_envelope: dict | None = None

    def summary(self) -> dict:
        """Whether and when the run diverged, Mach and qbar then, and maxima; see :func:`flight_summary`."""
        return flight_summary(self.table, self.diverged, self.t_end_s, self.reason)

    def write_csv(self, path) -> None:
        """Write the table as CSV with units in the header."""
        from .results import write_csv

        write_csv(path, self.table, self.units)


def time_grid(step_s: float, stop_s: float, output_interval_s: float, input_hold_s: float | None = None,
              names: dict | None = None) -> tuple[float, int, int, int]:
    """The fixed-step grid of a run; ``InputError`` unless every time is a whole number of steps.

    Parameters
    ----------
    step_s, stop_s, output_interval_s, input_hold_s : float
        As in :func:`simulate` [s].
    names : dict, optional
        How messages name the four values (default: the parameter names); the command line
        passes its options, e.g. ``{"step_s": "--step", ...}``.

    Returns
    -------
    interval_s : float
        The interval between environment updates: the step, or the input hold.
    substeps : int
        RK4 steps per interval.
    n_intervals : int
        Intervals to the stop time.
    record_every : int
        Intervals per recorded row.
    """
    names = {key: key for key in ("step_s", "stop_s", "output_interval_s", "input_hold_s")} | dict(names or {})
    if not (math.isfinite(step_s) and step_s > 0.0):
        raise InputError(f"{names['step_s']} {step_s:g}: must be > 0")
    if not (math.isfinite(stop_s) and stop_s > 0.0):
        raise InputError(f"{names['stop_s']} {stop_s:g}: must be > 0")
    if not (math.isfinite(output_interval_s) and output_interval_s > 0.0):
        raise InputError(f"{names['output_interval_s']} {output_interval_s:g}: must be > 0")
    if input_hold_s is None:
        interval_s, interval_name, substeps = float(step_s), names["step_s"], 1
    else:
        interval_s, interval_name = float(input_hold_s), names["input_hold_s"]
        if not (math.isfinite(interval_s) and interval_s > 0.0):
            raise InputError(f"{interval_name} {interval_s:g}: must be > 0")
        substeps = whole_steps(interval_s, step_s, interval_name, names["step_s"])
    n_intervals = whole_steps(stop_s, interval_s, names["stop_s"], interval_name)
    record_every = whole_steps(output_interval_s, interval_s, names["output_interval_s"], interval_name)
    return interval_s, substeps, n_intervals, record_every


def simulate(
    scenario: Scenario | None = None,
    options: ModelOptions | None = None,
    *,
    step_s: float = 2.5e-4,
    output_interval_s: float = 0.01,
    input_hold_s: float | None = None,
    stop_s: float | None = None,
    label: str | None = None,
    model: FlexibleVehicleModel | None = None,
    progress=None,
    autopilot: "autopilot_module.AutopilotParameters | None" = None,
    runtime: str = "python",
    load_stations_m=None,
    envelope_stations: int = 51,
    variable_mass: bool | None = None,
    burn_fractions: int | None = None,
    variable_model=None,
) -> SimulationRun:
    """Simulate a scenario with fixed-step RK4.

    Parameters
    ----------
    scenario : Scenario, optional
        Scenario A by default.
    options : ModelOptions, optional
        Model options (elastic by default).
    step_s : float
        RK4 step [s] (the internal step in input-hold mode).
    output_interval_s : float
        Recording interval [s]; a whole number of steps (communication steps in input-hold
        mode).
    input_hold_s : float, optional
        Hold the environment inputs over intervals of this length [s] (co-simulation
        communication step); a whole number of steps, each interval is split into
        ``input_hold_s / step_s`` equal RK4 steps.
    stop_s : float, optional
        End time [s], a whole number of steps (of input holds); the scenario's duration by
        default. Times not on the grid raise :class:`InputError` (:func:`time_grid`); the
        recorded times are the grid's decimal values (:mod:`flexvehicle.timegrid`).
    label : str, optional
        Name of the run; ``"elastic"`` or ``"rigid"`` by default.
    model : FlexibleVehicleModel, optional
        A prebuilt model of the scenario (skips the modal analysis).
    progress : ProgressBar, optional
        Updated with the simulated time.
    autopilot : flexvehicle.autopilot.AutopilotParameters, optional
        Close the loop with this autopilot (module docstring); ``input_hold_s`` defaults to its
        sample period.
    runtime : {"python", "c"}
        ``"c"`` steps the vehicle on the standalone C runtime (:mod:`flexvehicle.runtime.vehicle`,
        SPEC section 11): the same equations on the data exported from this model, the default
        mode's staged environment (US 1976 and the thrust curve at every RK4 stage, steps split
        at the thrust breakpoints) in C as well, and the scenario's turbulence and gust
        (:mod:`flexvehicle.runtime.wind`: the field in C, its normals drawn by numpy from the
        same seeded generator, so the same field bit for bit); the results agree with
        ``"python"`` to about 1e-12 and the table, its columns and the summary are the same. The
        internal loads at ``load_stations_m`` and their envelope are computed in C as well
        (``native/runtime/vehicle_loads.c``, equal to :class:`flexvehicle.loads.LoadModel`).
        Variable mass runs on it too (``native/runtime/vehicle_mass.c``: the quasi-steady models
        of the burned fractions exported as ``vm_*`` records, interpolated in C); its internal
        loads are computed in C as well (``fv_vehicle_vm_loads``: the loads of the quasi-steady
        models around the burned fraction, each on its fraction's mass distribution, blended as
        :class:`flexvehicle.loads.LoadRecorder` with ``fractions`` blends them). Variable mass with
        turbulence or a gust in the default mode (no ``input_hold_s``) raises
        :class:`InputError` on ``"c"``.
    load_stations_m : sequence of float, optional
        Record the internal loads (SPEC section 12) at these stations [m] as columns
        ``force_x_at_2.5m``, ``shear_y_at_2.5m``, ... (:func:`flexvehicle.loads.column_names`), and
        their envelope over ``envelope_stations`` stations evenly spread over [0, L] at every
        recorded row (:attr:`SimulationRun.loads_envelope`). The scenario's ``load_stations_m``
        by default; none: the run is exactly the run without loads.
    envelope_stations : int
        Stations of the envelope (>= 2).
    variable_mass : bool, optional
        Burn the propellant (:attr:`Scenario.variable_mass`, whose value is the default); the
        table gains ``burned_fraction``, ``mass``, ``cg_station``, ``inertia_pitch`` and
        ``jet_damping``.
    burn_fractions : int, optional
        Burned fractions of the quasi-steady modes (default 5).
        In the input-hold mode (and the closed loop) the held thrust burns the propellant:
        ``f`` grows by ``T_n H / I_total`` over each hold, linearly inside it.
    variable_model : flexvehicle.propellant.VariableMassModel, optional
        A prebuilt variable-mass model of the scenario (``model`` must then be None: the
        variable-mass run flies the quasi-steady models of this one).

    Returns
    -------
    SimulationRun
    """
    scenario = (scenario or scenario_a()).validated()
    options = scenario_options(scenario, options or ModelOptions())
    if model is not None:
        for key in MISALIGNMENT_KEYS:
            if float(getattr(model.options, key)) != float(getattr(options, key)):
                raise InputError(f"the prebuilt model has {key} = {getattr(model.options, key)!r}, the scenario and "
                                 f"options {getattr(options, key)!r}: build the model with scenario_options()")
    if runtime not in ("python", "c"):
        raise InputError(f"runtime = {runtime!r} must be 'python' or 'c'")
    variable_mass = scenario.variable_mass if variable_mass is None else bool(variable_mass)
    if load_stations_m is None:
        load_stations_m = scenario.load_stations_m
    if runtime == "c" and variable_mass and input_hold_s is None and autopilot is None and scenario.wind_settings().active:
        raise InputError("runtime = 'c' flies turbulence and gusts in the default mode at constant mass only (the "
                         "C-recorded path has no burn): use runtime = 'python', or input_hold_s")
    if variable_mass and model is not None:
        raise InputError("variable mass flies the quasi-steady models of its own VariableMassModel: pass "
                         "variable_model=, not model= (a prebuilt constant-mass model would be ignored)")
    if variable_mass:
        variable_model = variable_model or variable_mass_model(scenario, options, burn_fractions)
        model = variable_model.models[0]
    else:
        variable_model = None
    c_model = None
    if runtime == "c":
        from .dynamics import MAX_BENDING_MODES, MAX_TORSION_MODES
        from .runtime.vehicle import CEnvironment, c_model_for, export_model_for

        n, nt = options.validated().modes
        if n > MAX_BENDING_MODES or nt > MAX_TORSION_MODES:
            raise InputError(f"the C runtime carries at most {MAX_BENDING_MODES} bending modes per plane and "
                             f"{MAX_TORSION_MODES} torsion modes; the options ask for {n} + {nt}")

        if model is None and options.stiffness_scale == 1.0 and variable_model is None:  # one modal analysis
            vehicle, aero = scenario_vehicle_and_aero(scenario)
            export = export_model_for(vehicle, aero, options.n_elements)
            model = build_model(vehicle, export.aero, options, modal=export.modal)
    model = model or scenario_model(scenario, options)
    if runtime == "c":
        from .runtime import RuntimeUnavailable

        try:
            if variable_model is not None:  # the quasi-steady models and the burn in C (vehicle_mass.c)
                from .runtime.vehicle import c_variable_model_for

                c_model = c_variable_model_for(variable_model)
            else:
                c_model = c_model_for(model)
        except RuntimeUnavailable as error:  # no C compiler here: a one-line reason, exit 2
            raise InputError(f"runtime = 'c': {' '.join(str(error).split())}") from None
    label = label or ("elastic" if model.options.elastic else "rigid")
    stop_s = scenario.duration_s if stop_s is None else float(stop_s)
    if autopilot is not None:
        autopilot = autopilot.validated()
        autopilot_state = autopilot_module.initial_state()
        if input_hold_s is None:
            input_hold_s = autopilot.sample_period_s
    interval_s, substeps, n_intervals, record_every = time_grid(step_s, stop_s, output_interval_s,
                                                                input_hold_s)
    check_step(step_s, "step_s")
    environment = scenario_environment(scenario, model.vehicle)
    start_air = atmosphere.us1976_scalar(scenario.initial.altitude_m, scenario.temperature_offset_k)
    wind_settings = scenario.wind_settings()
    field = WindField(wind_settings, scenario.initial.altitude_m) if wind_settings.active else None
    wind_now = tuple(scenario.wind_ned_m_s)
    if field is not None:  # alpha0, beta0 are relative to the whole wind at t = 0
        wind_now = field.ned(scenario.initial.flight_path_angle_rad, scenario.initial.heading_rad)
        environment.wind_ned_m_s = wind_now
    state = model.initial_state(scenario.initial, start_air.speed_of_sound, wind_now)
    limit_rad = scenario.alpha_limit_deg * RAD_PER_DEG

    def with_fins(inputs):
        if autopilot is None:
            return inputs
        pitch, yaw, roll = autopilot_module.outputs(autopilot_state)[:3].tolist()
        return inputs._replace(fin_pitch_rad=pitch, fin_yaw_rad=yaw, fin_roll_rad=roll)

    time_at = grid_times(interval_s)

    rhs = model.rhs
    inputs_at = environment.inputs
    breakpoints = sorted(environment.thrust_curve.breakpoints_s)

    def staged_rhs(t, y, side):
        return rhs(t, y, inputs_at(t, -y[2], side))

    rows = []
    outputs_at = model.outputs if c_model is None else c_model.outputs
    burned = None
    if variable_model is not None:
        from . import propellant as propellant_module

        schedule = propellant_module.BurnSchedule(environment.thrust_curve)
        burned = schedule.fraction
        variable_rhs = variable_model.rhs

        def staged_rhs(t, y, side):  # noqa: F811 (the variable-mass right-hand side)
            return variable_rhs(t, y, inputs_at(t, -y[2], side), burned(t))

        if input_hold_s is not None:  # the held thrust burns the propellant: f grows by T_n H / I_total
            held_fraction = [0.0]

            def burned(t):  # noqa: F811 (the fraction the held thrusts have burned by the current time)
                return held_fraction[0]

    recorder = None
    if len(load_stations_m):
        from . import loads as loads_module

        if variable_model is None:  # on the C runtime the loads are C's too (vehicle_loads.c)
            recorder = loads_module.LoadRecorder(model, load_stations_m, envelope_stations, c_model=c_model)
        else:  # the burn: the quasi-steady models' loads blended (in C on the C runtime: fv_vehicle_vm_loads)
            recorder = loads_module.LoadRecorder(variable_model.models, load_stations_m, envelope_stations,
                                                 fractions=variable_model.fractions, c_model=c_model)

    def record(t, y, inputs):
        if variable_model is None:
            row = outputs_at(y, inputs)
            if recorder is not None:
                recorder.record(t, y, inputs, row)
        else:
            fraction = burned(t)
            row = (variable_model if c_model is None else c_model).outputs(y, inputs, fraction)
            if recorder is not None:
                recorder.record(t, y, inputs, row, burned_fraction=fraction)
        row["time"] = t
        row["thrust"] = inputs.thrust_n
        row["motor_on"] = float(inputs.motor_on)
        row["air_density"] = inputs.air_density_kg_m3
        row["speed_of_sound"] = inputs.speed_of_sound_m_s
        if autopilot is not None:
            for name, value in zip(autopilot_module.OUTPUT_NAMES, autopilot_module.outputs(autopilot_state).tolist()):
                row[name] = value
        if field is not None:
            row["wind_north"], row["wind_east"], row["wind_down"] = environment.wind_ned_m_s
            row["turbulence_u"], row["turbulence_v"], row["turbulence_w"] = field.path_components()
        rows.append(row)
        return row

    t = 0.0
    record(t, state, with_fins(inputs_at(t, -state[2])))
    diverged, reason = False, f"reached the end time {stop_s:g} s"
    wind_only = FlightInputs(0.0, False, 1.0, 1.0, *wind_now)
    c_environment = None if c_model is None else CEnvironment(environment)
    imu_rates = model.imu_rates if c_model is None else c_model.imu_rates
    c_staged = c_environment is not None and input_hold_s is None
    def c_stop_reason(why, n, state, wind_only):
        """Why the C stepper stopped after grid step ``n`` (1 the atmosphere refused the altitude
        of step n + 1: Python's own message; 2 a non-finite state; 3 the angle limit), worded
        as the Python stepper words it."""
        t = time_at(n)
        if why == 1:
            try:
                rk4_step_across_breakpoints(staged_rhs, t, state, time_at(n + 1) - t, breakpoints)
                return f"t = {t:.6g} s: the C atmosphere refused the altitude"
            except InputError as error:
                return f"t = {t:.6g} s: {error}"
        if why == 2:
            return f"state became non-finite at t = {t:.6g} s"
        air = model.air_data(state, wind_only)
        which = "alpha" if abs(air.alpha_rad) >= abs(air.beta_rad) else "beta"
        value = air.alpha_rad if which == "alpha" else air.beta_rad
        return (f"|{which}| = {abs(rad_to_deg(value)):.3f} deg exceeded the limit "
                f"{scenario.alpha_limit_deg:g} deg at t = {t:.6g} s")

    c_rows = []  # rows recorded in C (flexvehicle.runtime.wind.run_recorded), after `rows`
    n = 0
    c_load_columns = []  # with load stations: the load columns of the rows recorded in C
    if c_staged and variable_model is None:
        # the default mode on the C stepper with the rows recorded in C, a call per ~2000 steps,
        # the wind field in C too (its normals drawn from the Python field's generator), and with
        # load stations every row's loads in C as well (the recorder's C load model, its columns
        # and envelope filled from the block: LoadRecorder.record_block)
        from .runtime.wind import CWindField, record_columns, run_recorded

        c_field = None if field is None else CWindField(field)
        c_loads = None if recorder is None else recorder.c_load_model
        chunk = max(1, 2000 // record_every) * record_every
        while n < n_intervals:
            n_end = min(n_intervals, (n // chunk + 1) * chunk)
            state, done, why, wind_now, block = run_recorded(
                c_model, c_environment, c_field, state, [time_at(k) for k in range(n, n_end + 1)], n, record_every,
                n_intervals, limit_rad, wind_now, loads=c_loads)
            environment.wind_ned_m_s = wind_now
            wind_only = FlightInputs(0.0, False, 1.0, 1.0, *wind_now)
            if recorder is not None:  # the loads after the row's columns (run_recorded)
                width = block.shape[1] - 6 * c_loads.stations_m.size
                c_load_columns.append(recorder.record_block(block[:, 0], block[:, width:]))
                block = block[:, :width]
            c_rows.append(block)
            n += done
            t = time_at(n)
            if why in (1, 2, 3):
                diverged, reason = True, c_stop_reason(why, n, state, wind_only)
                break
            if why == 4:  # the field refused the advance: Python's message
                raise InputError(f"t = {t:.6g} s: the wind field refused the distance flown")
            if why == 5:  # the environment refused the recorded state: Python's record raises its error
                record(t, state, with_fins(inputs_at(t, -state[2])))
                raise InputError(f"t = {t:.6g} s: the C environment refused the recorded state")
            if progress is not None:
                progress.update(t)
        c_columns = record_columns(c_model)
    while c_staged and not c_rows and n < n_intervals:  # the default mode on the C stepper: one call per record
        n_end = min(n_intervals, (n // record_every + 1) * record_every)
        state, done, why = c_model.run(c_environment, state, [time_at(k) for k in range(n, n_end + 1)], limit_rad)
        n += done
        t = time_at(n)
        if why in (1, 2, 3):
            diverged, reason = True, c_stop_reason(why, n, state, wind_only)
            if why == 3:
                record(t, state, with_fins(inputs_at(t, -state[2])))
            break
        if n % record_every == 0 or n == n_intervals:
            record(t, state, with_fins(inputs_at(t, -state[2])))
        if progress is not None:
            progress.update(t)
    def autopilot_inputs(rates, state, held):
        """The autopilot's inputs at t_start: the gyro rates and the dynamic pressure its gain
        schedule reads (as the co-simulation connects the vehicle's dynamic_pressure), no injection."""
        return (*rates, model.air_data(state, held).dynamic_pressure_pa, 0.0)

    for n in range(1, 0 if c_staged else n_intervals + 1):
        t_start, t_next = time_at(n - 1), time_at(n)
        if field is not None:  # the field moves with the airspeed, altitude and path angles at t_start
            airspeed_start, altitude_start = model.air_data(state, wind_only).airspeed_m_s, -float(state[2])
            angles_start = velocity_angles(*state[3:6].tolist())
        try:
            if c_model is not None:
                held = with_fins(inputs_at(t_start, -state[2]))
                if autopilot is not None:
                    rates = imu_rates(state) if variable_model is None else imu_rates(state, held_fraction[0])
                    autopilot_state, _ = autopilot_module.step(
                        autopilot_state, autopilot_inputs(rates, state, held), autopilot, t_next - t_start)
                if variable_model is None:
                    state = c_model.step(t_start, state, (t_next - t_start) / substeps, held, n_steps=substeps)
                else:  # as the Python loop below, the substeps in one C call
                    start_fraction = held_fraction[0]
                    rate = held.thrust_n / variable_model.total_impulse_ns if start_fraction < 1.0 else 0.0
                    state = c_model.step(t_start, state, (t_next - t_start) / substeps, held, start_fraction, rate,
                                         n_steps=substeps)
                    held_fraction[0] = min(1.0, start_fraction + rate * (t_next - t_start))
            elif input_hold_s is None:
                state = renormalize_quaternion(rk4_step_across_breakpoints(
                    staged_rhs, t_start, state, t_next - t_start, breakpoints))
            else:
                held = with_fins(inputs_at(t_start, -state[2]))
                if autopilot is not None:
                    rates = (model.imu_rates(state) if variable_model is None
                             else variable_model.model_at(held_fraction[0]).imu_rates(state))
                    autopilot_state, _ = autopilot_module.step(autopilot_state, autopilot_inputs(rates, state, held),
                                                               autopilot, t_next - t_start)
                sub_h = (t_next - t_start) / substeps
                if variable_model is None:
                    for k in range(substeps):
                        state = model.step(t_start + k * sub_h, state, sub_h, held)
                else:
                    start_fraction = held_fraction[0]
                    # burnt out (f = 1): no mass flow, whatever thrust is held
                    rate = held.thrust_n / variable_model.total_impulse_ns if start_fraction < 1.0 else 0.0
                    for k in range(substeps):
                        state = variable_model.step(t_start + k * sub_h, state, sub_h, held,
                                                    start_fraction + rate * (k * sub_h), rate)
                    held_fraction[0] = min(1.0, start_fraction + rate * (t_next - t_start))
        except InputError as error:  # e.g. the altitude left the atmosphere model
            diverged, reason = True, f"t = {t_start:.6g} s: {error}"
            t = t_start
            break
        t = t_next
        if not np.isfinite(state).all():
            diverged, reason = True, f"state became non-finite at t = {t:.6g} s"
            break
        if field is not None:  # the wind at t_next, held over the next interval
            field.advance(airspeed_start * (t_next - t_start), altitude_start)
            wind_now = field.ned(*angles_start)
            environment.wind_ned_m_s = wind_now
            wind_only = FlightInputs(0.0, False, 1.0, 1.0, *wind_now)
        air = model.air_data(state, wind_only)
        if abs(air.alpha_rad) > limit_rad or abs(air.beta_rad) > limit_rad:
            which = "alpha" if abs(air.alpha_rad) >= abs(air.beta_rad) else "beta"
            value = air.alpha_rad if which == "alpha" else air.beta_rad
            diverged = True
            reason = (f"|{which}| = {abs(rad_to_deg(value)):.3f} deg exceeded the limit "
                      f"{scenario.alpha_limit_deg:g} deg at t = {t:.6g} s")
            record(t, state, with_fins(inputs_at(t, -state[2])))
            break
        if n % record_every == 0 or n == n_intervals:
            record(t, state, with_fins(inputs_at(t, -state[2])))
        if progress is not None and n % 200 == 0:
            progress.update(t)
    if progress is not None:
        progress.update(t)

    names = ["time"] + [name for name in rows[0] if name != "time"]
    table = np.array([tuple(row[name] for name in names) for row in rows], dtype=[(name, "f8") for name in names])
    if c_rows:
        block = np.concatenate(c_rows)
        c_table = np.empty(len(block), dtype=table.dtype)
        load_block = np.concatenate(c_load_columns) if c_load_columns else None
        for name in names:
            if name in c_columns:
                c_table[name] = block[:, c_columns[name]]
            else:  # a load column (recorder): computed in C with the row
                c_table[name] = load_block[:, recorder.columns.index(name)]
        table = np.concatenate((table, c_table))
    load_units = dict(recorder.units) if recorder is not None else {}
    if variable_model is not None:
        load_units.update(propellant_module.VARIABLE_MASS_UNITS)
    units = {name: _EXTRA_COLUMNS.get(name) or load_units.get(name)
             or ("rad" if name in autopilot_module.OUTPUT_NAMES else output_unit(name)) for name in names}
    settings = {
        "step_s": step_s, "output_interval_s": time_at(record_every),
        "input_hold_s": input_hold_s, "stop_s": stop_s,
        "options": asdict(model.options), "scenario": scenario.name,
    }
    if variable_model is not None:
        settings["variable_mass"] = {"burn_fractions": len(variable_model.fractions),
                                     "propellant_kg": variable_model.propellant_mass_kg,
                                     "total_impulse_ns": variable_model.total_impulse_ns}
    if autopilot is not None:
        settings["autopilot"] = asdict(autopilot)
    if runtime != "python":
        settings["runtime"] = runtime
    envelope = None
    if recorder is not None:
        settings["load_stations_m"] = recorder.stations_m.tolist()
        envelope = recorder.envelope()
    return SimulationRun(label, table, units, diverged, t, reason, settings, envelope)
