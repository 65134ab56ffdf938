"""ThrustAtmosphere: FMI 2.0 co-simulation slave (pythonfmu 0.7.0) for the motor and the air.

The environment of the flexible vehicle (SPEC section 8): thrust and motor state against time,
and the U.S. Standard Atmosphere 1976 (ISA + dT) at the vehicle's altitude. No physics here: the
slave only maps FMI variables onto :mod:`flexvehicle.atmosphere` and :mod:`flexvehicle.thrust`
(the copy bundled into the FMU as ``flexvehicle_thrustatmosphere``).

Variables
---------
parameters (fixed; applied in exit_initialization_mode)
    ``thrust_curve_file`` (String; empty = vehicle A motor, 90 kN for 4 s; a CSV
    ``time_s,thrust_N`` or RASP ``.eng`` file; absolute, ``file:`` URI, or relative to the
    host's working directory, else to the FMU's resources folder), ``thrust_scale`` (1.0, >= 0),
    ``ignition_time`` (s, 0), ``temperature_offset`` (K, 0, within +-100 K).
input
    ``altitude`` (m, geometric, 0..86000).
outputs
    ``thrust`` (N), ``motor_on`` (Boolean, thrust > 0), ``air_density`` (kg/m3),
    ``speed_of_sound`` (m/s), ``air_pressure`` (Pa), ``air_temperature`` (K).

Timing: the outputs are direct functions of the current time t and of the current
``altitude`` input (direct feedthrough, declared in ``OUTPUT_DEPENDENCIES``): set the
altitude at t_n, read the outputs for t_n, step the vehicle over [t_n, t_n + h], then step this
FMU, which moves its time to t_n + h. The outputs are valid right after initialization
(t = the start time given to fmi2SetupExperiment, 0 if none).

FMU state (fmi2Get/SetFMUstate, fmi2(De)SerializeFMUstate) holds everything: the time, the
altitude, the raw parameters, the applied curve (as lists) and temperature offset, and any
pending problem; outputs are recomputed from it, so a restored state reproduces them bit for bit.

Error handling follows :mod:`fmi_guard` (pythonfmu 0.7.0 cannot return fmi2Error; an exception
in a callback is fatal and can crash the host):

- an invalid parameter (unreadable or malformed thrust file, negative or non-finite
  thrust_scale, non-finite ignition_time, bad temperature_offset) is logged at
  exit_initialization_mode with status error, naming the parameter and value (the call itself
  returns fmi2OK); from then on every output is NaN (motor_on False) and every doStep returns
  fmi2Discard with the same message;
- a NaN, infinite or out-of-range altitude input is logged (status error) when set, naming
  ``altitude`` and the value; the four air outputs read NaN, and doStep returns fmi2Discard
  with the message until a valid altitude is set (thrust and motor_on stay valid);
- a parameter set after initialization is ignored with a warning (they are fixed);
- an unexpected internal error (also a host asking for a value reference that does not
  exist) is logged (status error) and the call returns a neutral value (NaN, False, "", an
  unchanged state); in do_step it gives fmi2Discard.

Python hosts: pythonfmu 0.7.0's library can crash the host process at exit (a double free in
its library destructor); ``tests/fmu_support.py`` (``release_pythonfmu_libraries``) explains
it and shows the workaround.
"""

from __future__ import annotations

import math
import os
import urllib.parse
import urllib.request
from pathlib import Path

from pythonfmu import Boolean, Fmi2Causality, Fmi2Variability, Real, String

try:  # the copy of fmu/fmi_guard.py bundled in the FMU (build.py)
    from flexvehicle_thrustatmosphere_guard import GuardedSlave
except ModuleNotFoundError as _error:  # run from the source tree
    if _error.name != "flexvehicle_thrustatmosphere_guard":
        raise
    from fmi_guard import GuardedSlave

try:  # the renamed copy bundled in the FMU (build.py)
    from flexvehicle_thrustatmosphere import __version__ as _PACKAGE_VERSION
    from flexvehicle_thrustatmosphere.atmosphere import us1976_scalar
    from flexvehicle_thrustatmosphere.errors import InputError
    from flexvehicle_thrustatmosphere.limits import MAX_THRUST_SCALE
    from flexvehicle_thrustatmosphere.thrust import ThrustCurve, vehicle_a_motor
except ModuleNotFoundError as _error:  # run from the source tree (build.py, tests)
    if _error.name != "flexvehicle_thrustatmosphere":
        raise
    from flexvehicle import __version__ as _PACKAGE_VERSION
    from flexvehicle.atmosphere import us1976_scalar
    from flexvehicle.errors import InputError
    from flexvehicle.limits import MAX_THRUST_SCALE
    from flexvehicle.thrust import ThrustCurve, vehicle_a_motor

#: The physics package this module uses (the bundled copy inside a built FMU).
PHYSICS_PACKAGE = us1976_scalar.__module__.rsplit(".", 1)[0]

#: Unit of every Real variable (build.py writes them into modelDescription.xml).
UNITS = {
    "thrust_scale": "1",
    "ignition_time": "s",
    "temperature_offset": "K",
    "altitude": "m",
    "thrust": "N",
    "air_density": "kg/m3",
    "speed_of_sound": "m/s",
    "air_pressure": "Pa",
    "air_temperature": "K",
}

#: Inputs each output depends on directly within a communication point (build.py writes them
#: as ModelStructure/Outputs dependencies); an empty list: no direct feedthrough.
OUTPUT_DEPENDENCIES = {
    "thrust": [],
    "motor_on": [],
    "air_density": ["altitude"],
    "speed_of_sound": ["altitude"],
    "air_pressure": ["altitude"],
    "air_temperature": ["altitude"],
}

#: DefaultExperiment of modelDescription.xml: scenario A's 10 s with 1 ms communication steps.
DEFAULT_EXPERIMENT = {"startTime": 0.0, "stopTime": 10.0, "stepSize": 1.0e-3}

_STATE_FORMAT = "ThrustAtmosphere/2"
_PARAMETERS = ("thrust_curve_file", "thrust_scale", "ignition_time", "temperature_offset")
_AIR_OUTPUTS = ("air_density", "speed_of_sound", "air_pressure", "air_temperature")
_NAN = math.nan


class ThrustAtmosphere(GuardedSlave):
    """Thrust curve and U.S. Standard Atmosphere 1976 as an FMI 2.0 co-simulation slave."""

    author = "flexvehicle developers"
    description = ("Motor thrust against time and U.S. Standard Atmosphere 1976 (ISA + dT) "
                   "at the input altitude, for the flexible vehicle")
    version = _PACKAGE_VERSION
    license = "MIT"
    STATE_FORMAT = _STATE_FORMAT

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        # Parameters as set by the host; applied (validated) in initialize.
        self.thrust_curve_file = ""
        self.thrust_scale = 1.0
        self.ignition_time = 0.0
        self.temperature_offset = 0.0
        # Input.
        self.altitude = 0.0
        # Outputs (refreshed from time and altitude by refresh_outputs).
        self.thrust = 0.0
        self.motor_on = False
        self.air_density = _NAN
        self.speed_of_sound = _NAN
        self.air_pressure = _NAN
        self.air_temperature = _NAN
        # Internal state.
        self._curve = vehicle_a_motor()
        self._temperature_offset_k = 0.0
        self._input_problem: str | None = None

        fixed = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        self.register_variable(String(
            "thrust_curve_file", **fixed, setter=self.fixed_parameter_setter("thrust_curve_file"),
            description="Thrust curve file (CSV time_s,thrust_N or RASP .eng); "
                        "empty: vehicle A motor, 90 kN for 4 s"))
        self.register_variable(Real(
            "thrust_scale", **fixed, setter=self.fixed_parameter_setter("thrust_scale"),
            description="Factor on the thrust curve (>= 0)"))
        self.register_variable(Real(
            "ignition_time", **fixed, setter=self.fixed_parameter_setter("ignition_time"),
            description="Time of the thrust curve's t = 0"))
        self.register_variable(Real(
            "temperature_offset", **fixed, setter=self.fixed_parameter_setter("temperature_offset"),
            description="ISA + dT temperature offset (pressure altitude kept)"))
        self.register_variable(Real(
            "altitude", causality=Fmi2Causality.input, setter=self._set_altitude,
            description="Geometric altitude, 0 to 86000 m"))
        for name, text in (
                ("thrust", "Motor thrust along the body axis"),
                ("air_density", "Air density"),
                ("speed_of_sound", "Speed of sound"),
                ("air_pressure", "Static air pressure"),
                ("air_temperature", "Air temperature")):
            self.register_variable(Real(name, causality=Fmi2Causality.output, description=text))
        self.register_variable(Boolean("motor_on", causality=Fmi2Causality.output,
                                       description="True while the motor burns (thrust > 0)"))
        self.refresh_outputs()

    def _set_altitude(self, value: float) -> None:
        self.altitude = value
        self.refresh_outputs()
        if self._input_problem is not None and self.problem is None:
            self.log_error(self._input_problem)

    # ------------------------------------------------------------------ hooks
    def initialize(self) -> None:
        """Validate the parameters and build the curve (ValueError names a bad one)."""
        scale = float(self.thrust_scale)
        if not (math.isfinite(scale) and 0.0 <= scale <= MAX_THRUST_SCALE):
            raise InputError(f"thrust_scale = {scale!r} must be finite and within [0, {MAX_THRUST_SCALE:g}]")
        ignition = float(self.ignition_time)
        if not math.isfinite(ignition):
            raise InputError(f"ignition_time = {ignition!r} s must be finite")
        offset = float(self.temperature_offset)
        try:
            us1976_scalar(0.0, offset)
        except InputError as error:
            raise InputError(f"temperature_offset = {offset!r} K: {error}") from None
        name = str(self.thrust_curve_file).strip()
        if name:
            try:
                curve = ThrustCurve.from_file(self._resolve_file(name))
            except InputError as error:
                raise InputError(f"thrust_curve_file = {name!r}: {error}") from None
        else:
            curve = vehicle_a_motor()
        self._curve = curve.with_options(thrust_scale=scale, ignition_time_s=ignition)
        self._temperature_offset_k = offset

    def _resolve_file(self, name: str) -> Path:
        if name.lower().startswith("file:"):
            return Path(urllib.request.url2pathname(urllib.parse.urlparse(name).path))
        path = Path(os.path.expanduser(name))
        if path.is_absolute() or path.exists() or not self.resources:
            return path
        bundled = Path(self.resources) / path
        return bundled if bundled.exists() else path

    def refresh_outputs(self) -> None:
        """Outputs from the current time and altitude (direct feedthrough)."""
        if self.problem is not None:
            self.thrust, self.motor_on = _NAN, False
            for name in _AIR_OUTPUTS:
                setattr(self, name, _NAN)
            return
        self.thrust = self._curve.thrust_n_scalar(self.time_s)
        self.motor_on = self._curve.motor_on_scalar(self.time_s)
        try:
            air = us1976_scalar(self.altitude, self._temperature_offset_k)
        except InputError as error:
            self._input_problem = f"input altitude = {self.altitude!r} m rejected: {error}"
            for name in _AIR_OUTPUTS:
                setattr(self, name, _NAN)
            return
        self._input_problem = None
        self.air_density = air.density
        self.speed_of_sound = air.speed_of_sound
        self.air_pressure = air.pressure
        self.air_temperature = air.temperature

    def advance(self, current_time_s: float, step_s: float) -> str | None:
        if self._input_problem is not None:
            return self._input_problem
        self.time_s = current_time_s + step_s
        self.refresh_outputs()
        return None

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        super().setup_experiment(start_time, stop_time, tolerance)
        try:
            self.refresh_outputs()
        except Exception as error:  # noqa: BLE001
            self._guard("setup_experiment", error)

    def exit_initialization_mode(self):
        super().exit_initialization_mode()
        if self._input_problem is not None and self.problem is None:
            self.log_error(self._input_problem)

    def state_dict(self) -> dict:
        return {
            "altitude": float(self.altitude),
            "parameters": {name: getattr(self, name) for name in _PARAMETERS},
            "curve": self._curve.to_dict(),
            "temperature_offset_k": self._temperature_offset_k,
        }

    def load_state_dict(self, state: dict) -> None:
        # Parse everything first, so that a malformed state changes nothing.
        curve = ThrustCurve.from_dict(state["curve"])
        parameters = {name: state["parameters"][name] for name in _PARAMETERS}
        altitude = float(state["altitude"])
        offset = float(state["temperature_offset_k"])
        self.altitude = altitude
        for name, value in parameters.items():
            setattr(self, name, value)
        self._curve, self._temperature_offset_k = curve, offset
