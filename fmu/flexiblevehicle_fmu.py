"""FlexibleVehicle: FMI 2.0 co-simulation slave (pythonfmu 0.7.0) of the flexible vehicle.

The slave only maps FMI variables onto :mod:`flexvehicle.dynamics` (the copy bundled into the
FMU as ``flexvehicle_flexiblevehicle``): no physics is written here. Variable names are those
of SPEC section 8.

Variables
---------
parameters (fixed; applied in exit_initialization_mode)
    ``elastic`` (Boolean, true), ``n_bending_modes`` (0..6, 3), ``n_torsion_modes`` (0..3, 1),
    ``bending_damping_ratio``, ``torsion_damping_ratio`` (0.02), ``stiffness_scale`` (1, scales
    EI and GJ), ``internal_step`` (s, 2.5e-4: the RK4 sub-step inside doStep),
    ``altitude0`` (m), ``mach0``, ``flight_path_angle0``, ``heading0``, ``alpha0``, ``beta0``,
    ``roll0`` (rad), ``p0``, ``q0``, ``r0`` (rad/s) -- scenario A by default --,
    ``vehicle_file``, ``aero_model_file`` (String; empty = the embedded vehicle A and its model),
    and the modelling options ``axial_force_follower``, ``geometric_stiffness`` (Boolean, true)
    and ``n_elements`` (Integer, 200), and ``imu_station`` (m from the nose, 2.5: the station of
    the rate gyro and accelerometer, SPEC section 10). The initial airspeed is ``mach0`` times the speed of sound
    of the U.S. Standard Atmosphere 1976 at ``altitude0``. Appended after the outputs (so the
    earlier value references stand): ``thrust_misalignment_pitch``, ``thrust_misalignment_yaw``
    (rad, within [-0.2, 0.2]: the thrust line's angles to the nozzle axis) and ``cg_offset_y``,
    ``cg_offset_z`` (m, within the body radius: the CG beside the body axis), 0 by default
    (:mod:`flexvehicle.dynamics`, "Thrust misalignment and CG offset").
inputs
    ``thrust`` (N), ``motor_on`` (Boolean), ``air_density`` (kg/m3), ``speed_of_sound`` (m/s),
    ``wind_north``, ``wind_east``, ``wind_down`` (m/s), ``fin_pitch``, ``fin_yaw``, ``fin_roll``
    (rad, the equivalent fin deflections of SPEC section 10; 0 = the unguided vehicle).
outputs (valid from initialization mode on, for the parameters set so far; ``flight_path_angle``
    and ``heading`` (rad, of the inertial velocity, state only: SPEC section 13, for the Wind FMU)
    come last, after every earlier variable, so the earlier value references are unchanged)
    position, velocities, rates, quaternion, Euler angles, air data, the modal coordinates
    ``zeta_1..6``, ``zeta_dot_1..6``, ``eta_1..6``, ``eta_dot_1..6``, ``gamma_1..3``,
    ``gamma_dot_1..3`` (modes not carried read 0), nose deflections and twist, the rigid static
    margin, the aerodynamic loads, and the inertial sensors at ``imu_station``: rate gyro
    ``imu_p``, ``imu_q``, ``imu_r`` (rad/s, rotation rate of the local cross-section) and
    accelerometer ``imu_ax``, ``imu_ay``, ``imu_az`` (m/s2, specific force in body axes with the
    elastic accelerations) (:meth:`flexvehicle.dynamics.FlexibleVehicleModel.outputs`).
internal loads (SPEC section 12; appended after the misalignment parameters)
    the fixed parameter ``load_station`` (m from the nose, 5.0: the middle of vehicle A; refused
    outside [0, L] or non-finite, like ``imu_station``), then the outputs ``shear_y``, ``shear_z``
    (N), ``bending_moment_y``, ``bending_moment_z``, ``torque`` (N.m) and ``axial_force`` (N,
    tension positive) at that station: the force-summation loads of
    :class:`flexvehicle.loads.LoadModel` (resultants in body axes of every load on the part of the
    body ahead of the cut), of the state and the current inputs like the other outputs, so they
    depend on every input. ``load_station`` is fixed after initialization (its integrals over
    [0, s) are precomputed with the model); loads at several stations: several instances, or
    ``flexvehicle simulate --load-stations``. With ``variable_mass`` the loads of the burning
    vehicle at the burned fraction: those of the quasi-steady models around it blended
    (:class:`flexvehicle.loads.BurnLoadModel`, as ``flexvehicle simulate --variable-mass
    --load-stations`` records them).
propellant burn (SPEC section 12; appended last, after every earlier variable)
    the fixed parameters ``variable_mass`` (Boolean, false: the paper's constant mass; true: the
    propellant burns, :class:`flexvehicle.propellant.VariableMassModel`, the embedded vehicle being
    vehicle A with its propellant) and ``total_impulse`` (N.s, the motor's I_total for the mass
    flow m_dot = -m_p0 thrust / I_total; vehicle A's motor, 3.6e5, by default), then the outputs
    ``mass`` (kg) and ``burned_fraction`` (delivered impulse / ``total_impulse``; 0 at constant mass).
    With ``variable_mass`` the delivered impulse is integrated with the state in every RK4 step
    (:meth:`flexvehicle.propellant.VariableMassModel.step_with_impulse`) and is part of the FMU state.

Timing: doStep(t, H) holds the inputs over [t, t + H] and takes ``ceil(H / internal_step)``
equal RK4 steps (:meth:`FlexibleVehicleModel.step`), exactly as the monolithic simulation does
in its input-hold mode. The outputs are functions of the state and of the current inputs, as
the monolithic simulation records them: the state outputs (position, velocities, attitude,
rates, modal coordinates; ``altitude``, the one the loop feeds back) depend on the state only,
the air data (``u, v, w, airspeed, alpha, beta``: wind; ``mach``, ``static_margin``: speed of
sound; ``dynamic_pressure``: density) and the aerodynamic loads (every input but ``thrust``,
``motor_on`` choosing CA) also on the inputs set at this communication point, declared as their
dependencies in ModelStructure. So a row recorded at the burn-out time holds one motor state:
the aerodynamic loads of the motor-off CA beside the motor-off ``thrust`` and ``motor_on``
inputs (with the inputs held over the last step they were the motor-on loads). The fin control
loads join the aerodynamic loads (``aero_force_z`` and ``aero_moment_y`` depend on ``fin_pitch``,
``aero_force_y`` and ``aero_moment_z`` on ``fin_yaw``, ``aero_moment_x`` on ``fin_roll``); the
accelerometer ``imu_ax, imu_ay, imu_az`` depends on every input, the rate gyro ``imu_p, imu_q,
imu_r`` on the state only, so a loop from the gyro through an autopilot back to the fins has no
algebraic part. The outputs are valid right after initialization.

Errors (see :mod:`fmi_guard`: pythonfmu 0.7.0 cannot return fmi2Error): an invalid parameter is
logged with status error at exit_initialization_mode, naming it and its value, and every doStep
then returns fmi2Discard with that message; a NaN, infinite or impossible input (density or
speed of sound <= 0) makes that doStep return fmi2Discard naming the input and value; a state
that turns non-finite makes the doStep return fmi2Discard and leaves the state at the start of
the step. FMU state (get/set/serialize) holds the whole internal state: parameters, the state
vector, the time and the held inputs; a rolled-back step reproduces the original bit for bit.
"""

from __future__ import annotations

import dataclasses
import math

from pythonfmu import Boolean, Fmi2Causality, Fmi2Variability, Integer, Real, String

try:  # the renamed copies bundled in the FMU (build.py)
    from flexvehicle_flexiblevehicle import __version__ as _PACKAGE_VERSION
    from flexvehicle_flexiblevehicle import aero, dynamics, integrate, loads, propellant, thrust, vehicle
    from flexvehicle_flexiblevehicle.atmosphere import us1976_scalar
    from flexvehicle_flexiblevehicle.errors import InputError
    from flexvehicle_flexiblevehicle.turbulence import velocity_angles
    from flexvehicle_flexiblevehicle_guard import GuardedSlave
except ModuleNotFoundError as _error:  # run from the source tree (build.py, tests)
    if _error.name not in ("flexvehicle_flexiblevehicle", "flexvehicle_flexiblevehicle_guard"):
        raise
    from fmi_guard import GuardedSlave
    from flexvehicle import __version__ as _PACKAGE_VERSION
    from flexvehicle import aero, dynamics, integrate, loads, propellant, thrust, vehicle
    from flexvehicle.atmosphere import us1976_scalar
    from flexvehicle.errors import InputError
    from flexvehicle.turbulence import velocity_angles

_DEG = math.pi / 180.0
#: Default initial altitude (scenario A) [m]. The default air-data inputs are the U.S. Standard
#: Atmosphere 1976 there, so that the FMU used standalone starts at mach0; modelDescription start
#: values are fixed numbers, computed here at build time from this default, and rounded to the
#: 16 significant digits pythonfmu writes so that the XML and the FMU's own defaults agree exactly.
ALTITUDE0_DEFAULT_M = 1000.0
_AIR_AT_ALTITUDE0 = us1976_scalar(ALTITUDE0_DEFAULT_M)
_DENSITY_AT_ALTITUDE0 = float(f"{_AIR_AT_ALTITUDE0.density:.16g}")
_SPEED_OF_SOUND_AT_ALTITUDE0 = float(f"{_AIR_AT_ALTITUDE0.speed_of_sound:.16g}")

#: (name, start, unit, description) of the Real parameters; the start values are scenario A.
REAL_PARAMETERS = (
    ("bending_damping_ratio", 0.02, "1", "Modal damping ratio of the bending modes"),
    ("torsion_damping_ratio", 0.02, "1", "Modal damping ratio of the torsion modes"),
    ("stiffness_scale", 1.0, "1", "Factor on EI and GJ"),
    ("internal_step", 2.5e-4, "s", "RK4 sub-step inside doStep"),
    ("altitude0", ALTITUDE0_DEFAULT_M, "m", "Initial altitude"),
    ("mach0", 3.0, "1", "Initial Mach number (standard-day speed of sound at altitude0)"),
    ("flight_path_angle0", 0.0, "rad", "Initial flight path angle of the air-relative velocity"),
    ("heading0", 0.0, "rad", "Initial heading of the air-relative velocity"),
    ("alpha0", 1.0 * _DEG, "rad", "Initial angle of attack"),
    ("beta0", 0.5 * _DEG, "rad", "Initial sideslip angle"),
    ("roll0", 0.0, "rad", "Initial bank angle of the velocity axes about the air-relative velocity"),
    ("p0", 0.0, "rad/s", "Initial roll rate"),
    ("q0", 0.0, "rad/s", "Initial pitch rate"),
    ("r0", 0.0, "rad/s", "Initial yaw rate"),
    ("imu_station", 2.5, "m", "Station of the rate gyro and accelerometer, from the nose"),
)
INTEGER_PARAMETERS = (
    ("n_bending_modes", 3, "Bending modes per plane (0..6)"),
    ("n_torsion_modes", 1, "Torsion modes (0..3)"),
    ("n_elements", 200, "Finite elements of the modal analysis"),
)
BOOLEAN_PARAMETERS = (
    ("elastic", True, "Elastic vehicle (false: rigid, same code without modes)"),
    ("axial_force_follower", True, "Axial aerodynamic force as a follower force at its station"),
    ("geometric_stiffness", True, "Geometric stiffness of the axial load"),
)
STRING_PARAMETERS = (
    ("vehicle_file", "Vehicle JSON; empty: the embedded vehicle A"),
    ("aero_model_file", "Aerodynamic model-set JSON; empty: the vehicle's (vehicle A: eqs. 77-83)"),
)
#: (name, start, unit, description) of the Real inputs, in FlightInputs order (motor_on apart).
REAL_INPUTS = (
    ("thrust", 0.0, "N", "Motor thrust, along the deformed tangent at the nozzle"),
    ("air_density", _DENSITY_AT_ALTITUDE0, "kg/m3", "Air density (default: US 1976 at the default altitude0)"),
    ("speed_of_sound", _SPEED_OF_SOUND_AT_ALTITUDE0, "m/s", "Speed of sound (default: US 1976 at the default altitude0)"),
    ("wind_north", 0.0, "m/s", "Wind velocity, north component"),
    ("wind_east", 0.0, "m/s", "Wind velocity, east component"),
    ("wind_down", 0.0, "m/s", "Wind velocity, down component"),
    ("fin_pitch", 0.0, "rad", "Pitch fin deflection (positive: tail force up, nose down)"),
    ("fin_yaw", 0.0, "rad", "Yaw fin deflection (positive: tail force toward +y, nose left)"),
    ("fin_roll", 0.0, "rad", "Roll fin deflection (positive: rolls right)"),
)
#: The FMU's names of the FlightInputs fields, for messages.
INPUT_NAMES = ("thrust", "motor_on", "air_density", "speed_of_sound", "wind_north", "wind_east", "wind_down",
               "fin_pitch", "fin_yaw", "fin_roll")

_MODAL_OUTPUTS = tuple(
    [f"{base}_{i + 1}" for base in ("zeta", "zeta_dot", "eta", "eta_dot") for i in range(dynamics.MAX_BENDING_MODES)]
    + [f"{base}_{j + 1}" for base in ("gamma", "gamma_dot") for j in range(dynamics.MAX_TORSION_MODES)]
)
_MODAL_OUTPUT_SET = frozenset(_MODAL_OUTPUTS)
#: Outputs taken from the air data alone (FlexibleVehicleModel.air_data), by AirData field.
_AIR_DATA_OUTPUTS = {"u": "u_m_s", "v": "v_m_s", "w": "w_m_s", "airspeed": "airspeed_m_s",
                     "alpha": "alpha_rad", "beta": "beta_rad", "mach": "mach",
                     "dynamic_pressure": "dynamic_pressure_pa"}
#: Rate-gyro outputs, by position in FlexibleVehicleModel.imu_rates (cheap: no loads).
_GYRO_OUTPUTS = {"imu_p": 0, "imu_q": 1, "imu_r": 2}
#: Outputs appended after every earlier variable (SPEC section 13), so that the value
#: references of the earlier ones stay unchanged: the flight path angle and heading of the
#: inertial velocity (state only), which orient the Wind FMU's path frame.
PATH_OUTPUTS = ("flight_path_angle", "heading")
#: The internal-load station (SPEC section 12), appended after every earlier variable: (name,
#: start, unit, description). Fixed like imu_station; 5 m is the middle of vehicle A (L = 10 m,
#: 0.37 m ahead of its CG), where its bending moment is near its largest.
LOAD_STATION_PARAMETER = ("load_station", 5.0, "m",
                          "Station of the internal-load outputs, from the nose (0 <= load_station <= L)")
#: The internal loads at load_station (flexvehicle.loads.LoadModel, force summation), appended
#: after load_station: FMU name -> (InternalLoads field, unit, description). Resultants, in body
#: axes, of every load on the part of the body ahead of the cut (the forward part).
LOAD_OUTPUTS = {
    "shear_y": ("shear_y", "N", "Internal shear force along body y at load_station (resultant on the forward part)"),
    "shear_z": ("shear_z", "N", "Internal shear force along body z at load_station (resultant on the forward part)"),
    "bending_moment_y": ("bending_y", "N.m",
                         "Internal bending moment about body y (pitch plane) at load_station (on the forward part)"),
    "bending_moment_z": ("bending_z", "N.m",
                         "Internal bending moment about body z (yaw plane) at load_station (on the forward part)"),
    "torque": ("torque", "N.m", "Internal torque about body x at load_station (on the forward part)"),
    "axial_force": ("force_x", "N",
                    "Internal axial force at load_station: resultant along body x on the forward part "
                    "(positive: tension, negative: compression)"),
}
#: Real parameters appended after every earlier variable (value references of the earlier ones
#: unchanged): thrust misalignment and lateral CG offset, the model options of the same names
#: with the unit suffix (:class:`flexvehicle.dynamics.ModelOptions`); 0 = none.
MISALIGNMENT_PARAMETERS = (
    ("thrust_misalignment_pitch", "thrust_misalignment_pitch_rad", "rad",
     "Thrust line's angle to the nozzle axis, pitch plane (positive: toward +z, nose up)"),
    ("thrust_misalignment_yaw", "thrust_misalignment_yaw_rad", "rad",
     "Thrust line's angle to the nozzle axis, yaw plane (positive: toward +y, nose left)"),
    ("cg_offset_y", "cg_offset_y_m", "m", "Lateral offset of the CG from the body axis along y"),
    ("cg_offset_z", "cg_offset_z_m", "m", "Lateral offset of the CG from the body axis along z"),
)

#: Variables of the propellant burn (SPEC section 12), appended after every earlier variable in
#: this order: the parameters ``variable_mass`` (Boolean, false: the paper's constant mass) and
#: ``total_impulse`` [N.s] (the motor's I_total, for the mass flow m_dot = m_p0 T / I_total; the
#: embedded vehicle A motor's by default), then the outputs ``mass`` [kg] and ``burned_fraction``.
VARIABLE_MASS_PARAMETERS = ("variable_mass", "total_impulse")
VARIABLE_MASS_OUTPUTS = ("mass", "burned_fraction")
#: The embedded vehicle A motor's total impulse [N s] (90 kN for 4 s): total_impulse's start.
TOTAL_IMPULSE_DEFAULT_NS = float(thrust.vehicle_a_motor().total_impulse_ns)
#: Every output, in modelDescription order (LOAD_OUTPUTS after the load_station parameter, then
#: VARIABLE_MASS_OUTPUTS after the burn's parameters).
OUTPUTS = tuple(dynamics.OUTPUT_UNITS) + _MODAL_OUTPUTS + PATH_OUTPUTS + tuple(LOAD_OUTPUTS) + VARIABLE_MASS_OUTPUTS

UNITS = {name: unit for name, _, unit, _ in REAL_PARAMETERS}
UNITS.update({name: unit for name, _, unit, _ in REAL_INPUTS})
UNITS.update({name: dynamics.output_unit(name) for name in OUTPUTS if name not in PATH_OUTPUTS
              and name not in LOAD_OUTPUTS and name not in VARIABLE_MASS_OUTPUTS})
UNITS.update({name: "rad" for name in PATH_OUTPUTS})
UNITS.update({name: unit for name, _, unit, _ in MISALIGNMENT_PARAMETERS})
UNITS[LOAD_STATION_PARAMETER[0]] = LOAD_STATION_PARAMETER[2]
UNITS.update({name: unit for name, (_, unit, _) in LOAD_OUTPUTS.items()})
UNITS.update({"total_impulse": "N.s", "mass": "kg", "burned_fraction": "1"})

_WIND = ["wind_north", "wind_east", "wind_down"]
#: Inputs each output depends on within a communication point (state outputs: none).
OUTPUT_DEPENDENCIES = {name: [] for name in OUTPUTS}
OUTPUT_DEPENDENCIES.update({name: list(_WIND) for name in ("u", "v", "w", "airspeed", "alpha", "beta")})
OUTPUT_DEPENDENCIES.update({name: ["speed_of_sound"] + _WIND for name in ("mach", "static_margin")})
OUTPUT_DEPENDENCIES["dynamic_pressure"] = ["air_density"] + _WIND
OUTPUT_DEPENDENCIES.update({name: ["motor_on", "air_density", "speed_of_sound"] + _WIND for name in OUTPUTS
                            if name.startswith(("aero_force_", "aero_moment_"))})
#: The fin control loads (SPEC section 10) join the aerodynamic loads they act on; the
#: accelerometer's specific force depends on every input (the gyro on the state only).
for _name, _fin in (("aero_force_y", "fin_yaw"), ("aero_force_z", "fin_pitch"), ("aero_moment_x", "fin_roll"),
                    ("aero_moment_y", "fin_pitch"), ("aero_moment_z", "fin_yaw")):
    OUTPUT_DEPENDENCIES[_name] = OUTPUT_DEPENDENCIES[_name] + [_fin]
OUTPUT_DEPENDENCIES.update({name: [input_name for input_name in INPUT_NAMES]
                            for name in ("imu_ax", "imu_ay", "imu_az")})
#: The internal loads hold the aerodynamic, thrust, fin and inertial loads: every input.
OUTPUT_DEPENDENCIES.update({name: list(INPUT_NAMES) for name in LOAD_OUTPUTS})

#: Scenario A: 10 s with 1 ms communication steps.
DEFAULT_EXPERIMENT = {"startTime": 0.0, "stopTime": 10.0, "stepSize": 1.0e-3}

_STATE_FORMAT = "FlexibleVehicle/2"
_PARAMETERS = (tuple(p[0] for p in REAL_PARAMETERS) + tuple(p[0] for p in INTEGER_PARAMETERS)
               + tuple(p[0] for p in BOOLEAN_PARAMETERS) + tuple(p[0] for p in STRING_PARAMETERS)
               + tuple(p[0] for p in MISALIGNMENT_PARAMETERS) + (LOAD_STATION_PARAMETER[0],)
               + VARIABLE_MASS_PARAMETERS)


def build_vehicle_model(parameters: dict):
    """The model and initial state of a parameter set; ``InputError`` names a bad parameter.

    Parameters
    ----------
    parameters : dict
        Values of every FMU parameter by name.

    Returns
    -------
    (FlexibleVehicleModel or flexvehicle.propellant.VariableMassModel, numpy.ndarray)
        With ``variable_mass``, the quasi-steady models of the vehicle's propellant burn (the
        embedded vehicle A with its propellant block when ``vehicle_file`` is empty).
    """
    for name in [p[0] for p in REAL_PARAMETERS] + [p[0] for p in MISALIGNMENT_PARAMETERS]:
        value = parameters.get(name, 0.0)  # a state saved before the misalignment parameters: 0
        if isinstance(value, bool) or not math.isfinite(float(value)):
            raise InputError(f"{name} = {value!r} must be a finite number")
    total_impulse = parameters.get("total_impulse", TOTAL_IMPULSE_DEFAULT_NS)
    if isinstance(total_impulse, bool) or not (math.isfinite(float(total_impulse)) and float(total_impulse) > 0.0):
        raise InputError(f"total_impulse = {total_impulse!r} N.s must be > 0 (and finite): the motor's total impulse")
    integrate.check_step(parameters["internal_step"], "internal_step")
    low, high = dynamics.MACH_RANGE  # the range InitialConditions checks, named as the parameter
    if not low <= float(parameters["mach0"]) <= high:
        raise InputError(f"mach0 = {parameters['mach0']!r} must be within [{low:g}, {high:g}]")
    if not 0 <= int(parameters["n_bending_modes"]) <= dynamics.MAX_BENDING_MODES:
        raise InputError(f"n_bending_modes = {parameters['n_bending_modes']!r} must be within "
                         f"0..{dynamics.MAX_BENDING_MODES}")
    if not 0 <= int(parameters["n_torsion_modes"]) <= dynamics.MAX_TORSION_MODES:
        raise InputError(f"n_torsion_modes = {parameters['n_torsion_modes']!r} must be within "
                         f"0..{dynamics.MAX_TORSION_MODES}")
    imu_station = float(parameters["imu_station"])
    options = dynamics.ModelOptions(
        elastic=bool(parameters["elastic"]),
        n_bending_modes=int(parameters["n_bending_modes"]),
        n_torsion_modes=int(parameters["n_torsion_modes"]),
        bending_damping_ratio=float(parameters["bending_damping_ratio"]),
        torsion_damping_ratio=float(parameters["torsion_damping_ratio"]),
        stiffness_scale=float(parameters["stiffness_scale"]),
        n_elements=int(parameters["n_elements"]),
        axial_force_follower=bool(parameters["axial_force_follower"]),
        geometric_stiffness=bool(parameters["geometric_stiffness"]),
        imu_station_m=imu_station,
    ).validated()  # before any file is read
    vehicle_file = str(parameters["vehicle_file"]).strip()
    aero_file = str(parameters["aero_model_file"]).strip()
    variable_mass = bool(parameters.get("variable_mass", False))
    try:
        vehicle_data = (vehicle.load_vehicle(vehicle_file) if vehicle_file
                        else vehicle.vehicle_a_propellant() if variable_mass else vehicle.vehicle_a())
    except InputError as error:
        raise InputError(f"vehicle_file = {vehicle_file!r}: {error}") from None
    if variable_mass and vehicle_data.propellant is None:
        raise InputError(f"variable_mass = True: vehicle_file = {vehicle_file!r} has no propellant block "
                         "(docs/manual/loads-and-propellant.md)")
    try:
        aero_model = aero.AeroModel.from_json(aero_file) if aero_file else None
    except InputError as error:
        raise InputError(f"aero_model_file = {aero_file!r}: {error}") from None
    if not 0.0 <= imu_station <= vehicle_data.length_m:
        raise InputError(f"imu_station = {imu_station!r} m must be within [0, {vehicle_data.length_m:g}] m (the body)")
    limit = dynamics.MAX_THRUST_MISALIGNMENT_RAD
    radius = 0.5 * float(vehicle_data.diameter_m)
    misalignment = {}
    for name, option, _, _ in MISALIGNMENT_PARAMETERS:
        value = float(parameters.get(name, 0.0))
        if option.startswith("thrust") and not abs(value) <= limit:
            raise InputError(f"{name} = {value!r} rad must be within [-{limit:g}, {limit:g}] rad "
                             "(a misalignment, not thrust vectoring)")
        if option.startswith("cg") and not abs(value) <= radius:
            raise InputError(f"{name} = {value!r} m lies outside the body (radius {radius:g} m)")
        misalignment[option] = value
    options = dataclasses.replace(options, **misalignment)
    load_station = check_load_station(parameters, vehicle_data.length_m)
    if variable_mass:
        model = propellant.VariableMassModel(vehicle_data, aero_model, options,
                                             total_impulse_ns=float(total_impulse))
    else:
        model = dynamics.build_model(vehicle_data, aero_model, options)
    conditions = dynamics.InitialConditions(
        altitude_m=float(parameters["altitude0"]), mach=float(parameters["mach0"]),
        flight_path_angle_rad=float(parameters["flight_path_angle0"]),
        heading_rad=float(parameters["heading0"]), alpha_rad=float(parameters["alpha0"]),
        beta_rad=float(parameters["beta0"]), roll_rad=float(parameters["roll0"]),
        p_rad_s=float(parameters["p0"]), q_rad_s=float(parameters["q0"]), r_rad_s=float(parameters["r0"]))
    try:
        speed_of_sound = us1976_scalar(conditions.altitude_m).speed_of_sound
    except InputError as error:
        raise InputError(f"altitude0 = {conditions.altitude_m!r} m: {error}") from None
    del load_station  # checked here with the others; the FMU builds its LoadModel from the model
    return model, model.initial_state(conditions, speed_of_sound)


def check_load_station(parameters: dict, length_m: float) -> float:
    """The ``load_station`` parameter [m], finite and within [0, L]; ``InputError`` names it."""
    name = LOAD_STATION_PARAMETER[0]
    value = parameters.get(name, LOAD_STATION_PARAMETER[1])
    if isinstance(value, bool) or not math.isfinite(float(value)):
        raise InputError(f"{name} = {value!r} must be a finite number")
    value = float(value)
    if not 0.0 <= value <= length_m:
        raise InputError(f"{name} = {value!r} m must be within [0, {length_m:g}] m (the body)")
    return value


class FlexibleVehicle(GuardedSlave):
    """The flexible flight vehicle (rigid 6-DOF, bending in two planes, torsion), RK4 inside doStep."""

    author = "flexvehicle developers"
    description = ("Flexible supersonic flight vehicle: rigid 6-DOF with quaternions, free-free "
                   "bending in two planes and torsion, GANAM aerodynamics with strip-theory "
                   "increments, follower thrust; RK4 sub-steps inside doStep")
    version = _PACKAGE_VERSION
    license = "MIT"
    STATE_FORMAT = _STATE_FORMAT
    REQUIRED_MODULES = ("numpy", "scipy")   # the modal analysis needs scipy

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        fixed = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        for name, start, _, text in REAL_PARAMETERS:
            setattr(self, name, start)
            self.register_variable(Real(name, **fixed, setter=self.fixed_parameter_setter(name), description=text))
        for name, start, text in INTEGER_PARAMETERS:
            setattr(self, name, start)
            self.register_variable(Integer(name, **fixed, setter=self.fixed_parameter_setter(name), description=text))
        for name, start, text in BOOLEAN_PARAMETERS:
            setattr(self, name, start)
            self.register_variable(Boolean(name, **fixed, setter=self.fixed_parameter_setter(name), description=text))
        for name, text in STRING_PARAMETERS:
            setattr(self, name, "")
            self.register_variable(String(name, **fixed, setter=self.fixed_parameter_setter(name), description=text))
        for name, start, _, text in REAL_INPUTS:
            setattr(self, name, start)
            self.register_variable(Real(name, causality=Fmi2Causality.input, description=text))
        self.motor_on = False
        self.register_variable(Boolean("motor_on", causality=Fmi2Causality.input,
                                       description="Motor burning: selects the motor-on axial-force model"))
        # PATH_OUTPUTS after every earlier variable; the load and burn outputs further down
        for name in OUTPUTS[:len(OUTPUTS) - len(LOAD_OUTPUTS) - len(VARIABLE_MASS_OUTPUTS)]:
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        getter=self._output_getter(name), description=_describe(name)))
        for name, _, _, text in MISALIGNMENT_PARAMETERS:  # appended after the outputs
            setattr(self, name, 0.0)
            self.register_variable(Real(name, **fixed, setter=self.fixed_parameter_setter(name), description=text))
        # appended after every earlier variable: the load station, then the loads at it
        name, start, _, text = LOAD_STATION_PARAMETER
        setattr(self, name, start)
        self.register_variable(Real(name, **fixed, setter=self.fixed_parameter_setter(name), description=text))
        for name, (_, _, text) in LOAD_OUTPUTS.items():
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        getter=self._output_getter(name), description=text))
        # the propellant burn (SPEC section 12), appended after every earlier variable
        self.variable_mass = False
        self.register_variable(Boolean("variable_mass", **fixed, setter=self.fixed_parameter_setter("variable_mass"),
                                       description="Burn the propellant: mass, CG, inertias and quasi-steady modes "
                                                   "follow the burned fraction (false: the paper's constant mass)"))
        self.total_impulse = TOTAL_IMPULSE_DEFAULT_NS
        self.register_variable(Real("total_impulse", **fixed, setter=self.fixed_parameter_setter("total_impulse"),
                                    description="Total impulse of the motor whose thrust is the input (the mass "
                                                "flow is m_p0 thrust / total_impulse); default: vehicle A's motor; "
                                                "set it for another motor or thrust scale"))
        for name in VARIABLE_MASS_OUTPUTS:
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        getter=self._output_getter(name), description=_describe(name)))
        self._load_model = None
        self._loads = None
        self._model = None
        self._impulse = 0.0  # N s delivered since the start (variable mass: part of the integrated state)
        self._model_parameters = None
        self._state_index: dict[str, int] = {}
        self._state = None
        self._held_inputs = None
        self._outputs: dict | None = None
        self._air = None
        self._outputs_inputs = None

    # ------------------------------------------------------------------ inputs and outputs
    def _current_inputs(self):
        return dynamics.FlightInputs(self.thrust, bool(self.motor_on), self.air_density, self.speed_of_sound,
                                     self.wind_north, self.wind_east, self.wind_down,
                                     self.fin_pitch, self.fin_yaw, self.fin_roll)

    def _output_getter(self, name: str):
        def getter():
            if self.problem is not None:
                return math.nan
            if not self.initialized:  # initialization mode: the outputs of the current parameters
                try:
                    self._ensure_model()
                except ValueError as error:  # reported again by exitInitializationMode
                    self.log_error(f"invalid parameter: {error}")
                    return math.nan
            index = self._state_index.get(name)
            if index is not None:  # a state element: no need to evaluate the loads
                return -float(self._state[2]) if name == "altitude" else float(self._state[index])
            if name in _MODAL_OUTPUT_SET:  # a mode this model does not carry (carried ones are state)
                return 0.0
            if name in PATH_OUTPUTS:  # of the inertial velocity: state only
                if self._state is None:
                    return 0.0
                return velocity_angles(*self._state[3:6].tolist())[PATH_OUTPUTS.index(name)]
            if self._outputs_inputs != self._current_inputs():  # an input changed since
                self.refresh_outputs()
            if name in _AIR_DATA_OUTPUTS and self._state is not None:  # cheap: no loads either
                return getattr(self._air_data(), _AIR_DATA_OUTPUTS[name])
            if name in _GYRO_OUTPUTS and self._state is not None:  # linear in the state
                return self._gyro_model().imu_rates(self._state)[_GYRO_OUTPUTS[name]]
            if name in LOAD_OUTPUTS:  # the internal loads at load_station (one LoadModel evaluation)
                if self._state is None or self._load_model is None:
                    return 0.0
                if self._loads is None:
                    if self._variable():  # the quasi-steady models' loads at the burned fraction
                        self._loads = self._load_model.loads(self._state, self._output_inputs(),
                                                             self._model.fraction_of_impulse(self._impulse))
                    else:
                        self._loads = self._load_model.loads(self._state, self._output_inputs())
                return float(getattr(self._loads, LOAD_OUTPUTS[name][0])[0])
            if self._outputs is None:
                self._outputs = self._compute_outputs()
            return self._outputs.get(name, 0.0)
        return getter

    def _output_inputs(self):
        """The inputs the outputs are computed with: the current ones (see the module docstring)."""
        inputs = self._current_inputs()
        try:
            dynamics.check_inputs(inputs, INPUT_NAMES)
        except InputError:  # the air-data outputs read NaN until the inputs are valid
            inputs = inputs._replace(air_density_kg_m3=math.nan, speed_of_sound_m_s=math.nan)
        return inputs

    def _air_data(self):
        if self._air is None:
            self._air = self._model.air_data(self._state, self._output_inputs())
        return self._air

    def _variable(self) -> bool:
        return isinstance(self._model, propellant.VariableMassModel)

    def _gyro_model(self):
        """The (quasi-steady) model whose sensor modes the rate gyro reads."""
        if self._variable():
            return self._model.model_at(self._model.fraction_of_impulse(self._impulse))
        return self._model

    def _compute_outputs(self) -> dict:
        """Outputs of the state with the current inputs (empty before initialization)."""
        if self._model is None or self._state is None:
            return {}
        if self._variable():
            return self._model.outputs(self._state, self._output_inputs(),
                                       self._model.fraction_of_impulse(self._impulse))
        result = self._model.outputs(self._state, self._output_inputs())
        result["mass"], result["burned_fraction"] = self._model.mass_kg, 0.0
        return result

    def refresh_outputs(self) -> None:
        self._outputs = None
        self._air = None
        self._loads = None
        self._outputs_inputs = self._current_inputs()

    # ------------------------------------------------------------------ hooks
    def _parameters(self) -> dict:
        return {name: getattr(self, name) for name in _PARAMETERS}

    def initialize(self) -> None:
        self._ensure_model()

    def _ensure_model(self) -> None:
        """Model and initial state of the current parameters (rebuilt when they changed)."""
        parameters = self._parameters()
        if self._model is not None and parameters == self._model_parameters:
            return
        self._model, self._state = build_vehicle_model(parameters)
        self._model_parameters = parameters
        self._impulse = 0.0
        self._build_load_model()
        self._held_inputs = None
        self.refresh_outputs()
        self._index_state()

    def _build_load_model(self) -> None:
        """The internal loads at the model parameters' load_station (its integrals precomputed)."""
        station = float(self._model_parameters[LOAD_STATION_PARAMETER[0]])
        # variable mass: the LoadModel of every quasi-steady model, blended at the burned fraction
        # (loads.BurnLoadModel, as LoadRecorder with fractions)
        self._load_model = (loads.BurnLoadModel(self._model.models, self._model.fractions, [station])
                            if self._variable() else loads.LoadModel(self._model, [station]))
        self._loads = None

    def _index_state(self) -> None:
        """Outputs that are state elements, by position in the state vector."""
        names = list(self._model.layout.names)
        names[2] = "altitude"
        self._state_index = {name: index for index, name in enumerate(names) if name in OUTPUTS}

    def advance(self, current_time_s: float, step_s: float) -> str | None:
        if self._model is None:
            return "doStep before a successful initialization"
        inputs = self._current_inputs()
        try:
            dynamics.check_inputs(inputs, INPUT_NAMES)
        except InputError as error:
            return f"doStep at t = {current_time_s!r} s rejected: {error}"
        try:
            n_substeps = integrate.substep_count(step_s, self.internal_step, "internal_step")
        except InputError as error:
            return f"doStep at t = {current_time_s!r} s rejected: {error}"
        h = step_s / n_substeps
        state = self._state
        step = self._model.step
        zero_airspeed = (f"doStep at t = {current_time_s!r} s rejected: the airspeed is zero (the wind inputs "
                         f"wind_north, wind_east, wind_down = {inputs.wind_north_m_s:g}, {inputs.wind_east_m_s:g}, "
                         f"{inputs.wind_down_m_s:g} m/s equal the vehicle's velocity); the air data divide by it")
        if not self._model.air_data(state, inputs).airspeed_m_s > 1e-6:  # m/s
            return zero_airspeed
        impulse = self._impulse
        try:
            if self._variable():  # the delivered impulse integrated with the state (SPEC section 12)
                step_with_impulse = self._model.step_with_impulse
                for k in range(n_substeps):
                    state, impulse = step_with_impulse(current_time_s + k * h, state, impulse, h, inputs)
            else:
                for k in range(n_substeps):
                    state = step(current_time_s + k * h, state, h, inputs)
        except ZeroDivisionError:  # the airspeed passed through zero inside the step
            return zero_airspeed
        if not all(map(math.isfinite, state.tolist())):
            return (f"state became non-finite in the step from t = {current_time_s!r} s "
                    f"(h = {step_s!r} s); the state stays at the start of the step")
        self._state = state
        self._impulse = impulse
        self._held_inputs = inputs
        self.time_s = current_time_s + step_s
        self.refresh_outputs()
        return None

    def state_dict(self) -> dict:
        return {
            "parameters": self._parameters(),
            "model_parameters": self._model_parameters,
            "state": None if self._state is None else self._state.tolist(),
            "impulse": self._impulse,
            "held_inputs": None if self._held_inputs is None else list(self._held_inputs),
            "inputs": list(self._current_inputs()),
        }

    def load_state_dict(self, state: dict) -> None:
        import numpy as np

        parameters = {name: state["parameters"].get(name, 0.0) for name in _PARAMETERS}
        model_parameters = state["model_parameters"]
        vector = None if state["state"] is None else np.array(state["state"], dtype=float)
        held = None if state["held_inputs"] is None else dynamics.FlightInputs(*state["held_inputs"])
        inputs = dynamics.FlightInputs(*state["inputs"])
        model = self._model
        if model_parameters is not None and model_parameters != self._model_parameters:
            model, _ = build_vehicle_model(model_parameters)
        if vector is not None and (model is None or len(vector) != model.layout.size):
            raise ValueError(f"state vector of length {len(vector)} does not fit the model")
        for name, value in parameters.items():
            setattr(self, name, value)
        self._model, self._model_parameters = model, model_parameters
        self._state, self._held_inputs = vector, held
        self._impulse = float(state.get("impulse", 0.0))
        if model is not None:
            self._index_state()
            self._build_load_model()
        self.refresh_outputs()
        for name, value in zip(INPUT_NAMES, inputs):
            setattr(self, name, value)


def _describe(name: str) -> str:
    """Description of an output variable."""
    texts = {
        "north": "Position north of the origin", "east": "Position east of the origin",
        "altitude": "Altitude (-down)", "v_north": "Inertial velocity, north",
        "v_east": "Inertial velocity, east", "v_down": "Inertial velocity, down",
        "u": "Air-relative velocity, body x", "v": "Air-relative velocity, body y",
        "w": "Air-relative velocity, body z", "p": "Roll rate", "q": "Pitch rate", "r": "Yaw rate",
        "quat_a": "Euler parameter a (scalar)", "quat_b": "Euler parameter b",
        "quat_c": "Euler parameter c", "quat_d": "Euler parameter d",
        "roll": "Roll angle (3-2-1)", "pitch": "Pitch angle (3-2-1)", "yaw": "Yaw angle (3-2-1)",
        "alpha": "Angle of attack at the CG", "beta": "Sideslip angle at the CG",
        "mach": "Mach number", "dynamic_pressure": "Dynamic pressure", "airspeed": "Airspeed",
        "nose_deflection_y": "Elastic nose deflection along +y",
        "nose_deflection_z": "Elastic nose deflection along +z",
        "nose_twist": "Elastic twist of the nose",
        "static_margin": "Rigid static margin in calibres at the current Mach number",
        "imu_p": "Rate gyro at imu_station: roll rate of the local cross-section",
        "imu_q": "Rate gyro at imu_station: pitch rate of the local cross-section (rigid + bending slope rate)",
        "imu_r": "Rate gyro at imu_station: yaw rate of the local cross-section (rigid + bending slope rate)",
        "flight_path_angle": "Flight path angle of the inertial velocity (positive up; orients a Wind FMU)",
        "heading": "Heading of the inertial velocity, from north toward east (orients a Wind FMU)",
        "mass": "Vehicle mass (variable_mass: less the burned propellant)",
        "burned_fraction": "Burned fraction of the propellant: delivered impulse / total_impulse (0 with constant mass)",
        "imu_ax": "Accelerometer at imu_station: specific force, body x",
        "imu_ay": "Accelerometer at imu_station: specific force, body y (incl. elastic acceleration)",
        "imu_az": "Accelerometer at imu_station: specific force, body z (incl. elastic acceleration)",
    }
    if name in texts:
        return texts[name]
    if name.startswith("aero_force_"):
        return f"Aerodynamic force, body {name[-1]} (global model, strip increments, fin control)"
    if name.startswith("aero_moment_"):
        return f"Aerodynamic moment about the CG, body {name[-1]} (incl. fin roll damping and fin control)"
    base, index = name.rsplit("_", 1)
    kinds = {"zeta": "pitch-plane bending coordinate (nose deflection)",
             "zeta_dot": "rate of the pitch-plane bending coordinate",
             "eta": "yaw-plane bending coordinate (nose deflection)",
             "eta_dot": "rate of the yaw-plane bending coordinate",
             "gamma": "torsion coordinate (nose twist)", "gamma_dot": "rate of the torsion coordinate"}
    return f"Mode {index}: {kinds[base]} (0 when the mode is not carried)"
