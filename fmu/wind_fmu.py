"""Wind: FMI 2.0 co-simulation slave (pythonfmu 0.7.0) of the turbulence and gust field.

The air the vehicle flies through (SPEC section 13): mean wind, Dryden turbulence
(MIL-F-8785C / MIL-HDBK-1797) and a discrete "1 - cosine" gust. No physics here: the slave
only maps FMI variables onto :class:`flexvehicle.turbulence.WindField` (the copy bundled into
the FMU as ``flexvehicle_wind``). Variable names are exactly SPEC section 13's.

Variables
---------
parameters (fixed; applied in exit_initialization_mode)
    ``turbulence`` (Integer: 0 none, 1 light, 2 moderate, 3 severe; 0), ``seed`` (Integer >= 0;
    0), ``sigma_u``, ``sigma_v``, ``sigma_w`` (m/s; 0 = from the severity and altitude, > 0
    overrides), ``length_u``, ``length_v``, ``length_w`` (m; 0 = from the altitude),
    ``mean_wind_north``, ``mean_wind_east``, ``mean_wind_down`` (m/s), ``gust_amplitude`` (m/s,
    0: no gust), ``gust_length`` (m, the distance d_m to the gust's peak), ``gust_start`` (m of
    flown distance), ``gust_direction`` (Integer: 1 u, 2 v, 3 w; 3).
inputs
    ``airspeed`` (m/s), ``altitude`` (m), ``flight_path_angle``, ``heading`` (rad), from the
    vehicle (FlexibleVehicle's outputs of those names).
outputs
    ``wind_north``, ``wind_east``, ``wind_down`` (m/s, to the vehicle's inputs of those names)
    and ``turbulence_u``, ``turbulence_v``, ``turbulence_w`` (m/s, the path-frame components,
    gust included).

Timing: the field is a function of the flown distance. doStep(t, H) advances it by
``airspeed * H`` with the length scales at the ``altitude`` input, and turns the path-frame
components into NED with the ``flight_path_angle`` and ``heading`` inputs, all three held over
the step (the values set at t). So every output depends on the FMU's state only (no direct
feedthrough, declared in ModelStructure): the NED wind at t + H uses the path angles of t, one
communication step old (the angles change by about 1e-5 rad per millisecond in these flights).
That keeps the loop vehicle -> Wind -> vehicle free of an algebraic part although the vehicle's
``airspeed`` responds to its wind inputs, and a Gauss-Seidel master then gives the vehicle the
wind of the current communication point (the monolithic simulation does exactly the same,
:mod:`flexvehicle.simulate`). In initialization mode the NED outputs use the current angle
inputs. The field starts from its stationary distribution at the altitude input of
exit_initialization_mode. The same parameters and inputs give the same outputs bit for bit
(``seed``).

Errors (see :mod:`fmi_guard`): an invalid parameter is logged with status error at
exit_initialization_mode, naming it and its value, and every doStep then returns
fmi2Discard with that message; a NaN or infinite input, or a negative airspeed, makes that doStep
return fmi2Discard naming the input and value, and leaves the field unchanged. FMU state holds
everything (parameters, the field's distance, process states and random generator).
"""

from __future__ import annotations

import math

from pythonfmu import Fmi2Causality, Fmi2Variability, Integer, Real

try:  # the copies bundled in the FMU (build.py)
    from flexvehicle_wind import __version__ as _PACKAGE_VERSION
    from flexvehicle_wind.errors import InputError
    from flexvehicle_wind.turbulence import WindField, WindSettings
    from flexvehicle_wind_guard import GuardedSlave
except ModuleNotFoundError as _error:  # run from the source tree (build.py, tests)
    if _error.name not in ("flexvehicle_wind", "flexvehicle_wind_guard"):
        raise
    from fmi_guard import GuardedSlave
    from flexvehicle import __version__ as _PACKAGE_VERSION
    from flexvehicle.errors import InputError
    from flexvehicle.turbulence import WindField, WindSettings

#: (name, start, unit, description) of the Real parameters.
REAL_PARAMETERS = (
    ("sigma_u", 0.0, "m/s", "Intensity of u (along the velocity); 0: from turbulence and altitude"),
    ("sigma_v", 0.0, "m/s", "Intensity of v (horizontal, right); 0: from turbulence and altitude"),
    ("sigma_w", 0.0, "m/s", "Intensity of w (vertical plane, down); 0: from turbulence and altitude"),
    ("length_u", 0.0, "m", "Length scale L_u; 0: MIL-F-8785C at the altitude"),
    ("length_v", 0.0, "m", "Length scale L_v; 0: MIL-F-8785C at the altitude"),
    ("length_w", 0.0, "m", "Length scale L_w; 0: MIL-F-8785C at the altitude"),
    ("mean_wind_north", 0.0, "m/s", "Mean wind, north component"),
    ("mean_wind_east", 0.0, "m/s", "Mean wind, east component"),
    ("mean_wind_down", 0.0, "m/s", "Mean wind, down component"),
    ("gust_amplitude", 0.0, "m/s", "Discrete 1-cosine gust amplitude v_m (0: no gust)"),
    ("gust_length", 0.0, "m", "Distance d_m from the gust's start to its peak"),
    ("gust_start", 0.0, "m", "Flown distance at which the gust begins"),
)
#: (name, start, description) of the Integer parameters.
INTEGER_PARAMETERS = (
    ("turbulence", 0, "Dryden turbulence: 0 none, 1 light, 2 moderate, 3 severe (MIL-F-8785C)"),
    ("seed", 0, "Seed of the turbulence field (>= 0): the same seed gives the same field"),
    ("gust_direction", 3, "Path-frame component of the gust: 1 u, 2 v, 3 w"),
)
#: (name, start, unit, description) of the inputs.
REAL_INPUTS = (
    ("airspeed", 1000.0, "m/s", "Airspeed of the vehicle (advances the field)"),
    ("altitude", 1000.0, "m", "Altitude of the vehicle (length scales and intensities)"),
    ("flight_path_angle", 0.0, "rad", "Flight path angle of the vehicle (orients the path frame)"),
    ("heading", 0.0, "rad", "Heading of the vehicle (orients the path frame)"),
)
#: (name, unit, description) of the outputs.
OUTPUT_VARIABLES = (
    ("wind_north", "m/s", "Wind velocity, north (mean + turbulence + gust)"),
    ("wind_east", "m/s", "Wind velocity, east (mean + turbulence + gust)"),
    ("wind_down", "m/s", "Wind velocity, down (mean + turbulence + gust)"),
    ("turbulence_u", "m/s", "Turbulence + gust along the velocity (path frame u)"),
    ("turbulence_v", "m/s", "Turbulence + gust, horizontal to the right (path frame v)"),
    ("turbulence_w", "m/s", "Turbulence + gust in the vertical plane, down (path frame w)"),
)
OUTPUTS = tuple(name for name, _, _ in OUTPUT_VARIABLES)

UNITS = {name: unit for name, _, unit, _ in REAL_PARAMETERS}
UNITS.update({name: unit for name, _, unit, _ in REAL_INPUTS})
UNITS.update({name: unit for name, unit, _ in OUTPUT_VARIABLES})

#: Every output is a function of the state (the angles are held from the last doStep): no feedthrough.
OUTPUT_DEPENDENCIES = {name: [] for name in OUTPUTS}

DEFAULT_EXPERIMENT = {"startTime": 0.0, "stopTime": 10.0, "stepSize": 1.0e-3}

_STATE_FORMAT = "Wind/1"
_PARAMETERS = tuple(p[0] for p in REAL_PARAMETERS) + tuple(p[0] for p in INTEGER_PARAMETERS)
_INPUTS = tuple(p[0] for p in REAL_INPUTS)
#: How messages name the WindSettings fields (the FMU's parameters).
_NAMES = {"turbulence": "turbulence", "seed": "seed", "sigma_m_s": "(sigma_u, sigma_v, sigma_w)",
          "length_m": "(length_u, length_v, length_w)",
          "mean_wind_ned_m_s": "(mean_wind_north, mean_wind_east, mean_wind_down)",
          "gust_amplitude_m_s": "gust_amplitude", "gust_length_m": "gust_length", "gust_start_m": "gust_start",
          "gust_direction": "gust_direction"}


def wind_settings(parameters: dict) -> WindSettings:
    """The :class:`WindSettings` of a parameter set; ``InputError`` names a bad parameter."""
    for name, _, _, _ in REAL_PARAMETERS:
        value = parameters[name]
        if isinstance(value, bool) or not math.isfinite(float(value)):
            raise InputError(f"{name} = {value!r} must be a finite number")
    for name in ("sigma_u", "sigma_v", "sigma_w", "length_u", "length_v", "length_w"):
        if float(parameters[name]) < 0.0:
            raise InputError(f"{name} = {parameters[name]!r} must be >= 0 (0: from turbulence and altitude)")
    return WindSettings(
        turbulence=int(parameters["turbulence"]), seed=int(parameters["seed"]),
        sigma_m_s=tuple(float(parameters[n]) for n in ("sigma_u", "sigma_v", "sigma_w")),
        length_m=tuple(float(parameters[n]) for n in ("length_u", "length_v", "length_w")),
        mean_wind_ned_m_s=tuple(float(parameters[n]) for n in ("mean_wind_north", "mean_wind_east", "mean_wind_down")),
        gust_amplitude_m_s=float(parameters["gust_amplitude"]), gust_length_m=float(parameters["gust_length"]),
        gust_start_m=float(parameters["gust_start"]), gust_direction=int(parameters["gust_direction"]),
    ).validated(_NAMES)


class Wind(GuardedSlave):
    """Mean wind, Dryden turbulence and a 1-cosine gust along the vehicle's path (SPEC section 13)."""

    author = "flexvehicle developers"
    description = ("Atmospheric turbulence (Dryden, MIL-F-8785C / MIL-HDBK-1797) and the discrete "
                   "1-cosine gust along the vehicle's path, as NED wind for the flexible vehicle")
    version = _PACKAGE_VERSION
    license = "MIT"
    STATE_FORMAT = _STATE_FORMAT

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        fixed = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        for name, start, _, text in REAL_PARAMETERS:
            setattr(self, name, start)
            self.register_variable(Real(name, **fixed, setter=self.fixed_parameter_setter(name), description=text))
        for name, start, text in INTEGER_PARAMETERS:
            setattr(self, name, start)
            self.register_variable(Integer(name, **fixed, setter=self.fixed_parameter_setter(name), description=text))
        for name, start, _, text in REAL_INPUTS:
            setattr(self, name, start)
            self.register_variable(Real(name, causality=Fmi2Causality.input, description=text))
        for name, _, text in OUTPUT_VARIABLES:
            self.register_variable(Real(name, causality=Fmi2Causality.output, getter=self._output_getter(name),
                                        description=text))
        self._field: WindField | None = None
        self._field_parameters = None
        self._angles: tuple[float, float] | None = None  # held over the last step

    def _parameters(self) -> dict:
        return {name: getattr(self, name) for name in _PARAMETERS}

    def _ensure_field(self) -> None:
        """The field of the current parameters (rebuilt when they changed before initialization)."""
        parameters = self._parameters()
        if self._field is not None and parameters == self._field_parameters:
            return
        self._field = WindField(wind_settings(parameters), self._altitude_input())
        self._field_parameters = parameters

    def _altitude_input(self) -> float:
        altitude = float(self.altitude)
        if not math.isfinite(altitude):
            raise InputError(f"input altitude = {altitude!r} m is not finite")
        return altitude

    def _output_getter(self, name: str):
        index = OUTPUTS.index(name)

        def getter():
            if self.problem is not None:
                return math.nan
            if not self.initialized:  # initialization mode: the field of the current parameters
                try:
                    self._ensure_field()
                except ValueError as error:  # reported again by exitInitializationMode
                    self.log_error(f"invalid parameter: {error}")
                    return math.nan
            if self._field is None:
                return math.nan
            if index >= 3:
                return self._field.path_components()[index - 3]
            gamma, chi = self._angles if self._angles is not None else (float(self.flight_path_angle),
                                                                        float(self.heading))
            if not (math.isfinite(gamma) and math.isfinite(chi)):
                return math.nan
            return self._field.ned(gamma, chi)[index]
        return getter

    def initialize(self) -> None:
        self._field = None
        self._angles = None
        self._ensure_field()
        gamma, chi = float(self.flight_path_angle), float(self.heading)
        if not (math.isfinite(gamma) and math.isfinite(chi)):
            raise InputError(f"inputs flight_path_angle = {gamma!r}, heading = {chi!r} rad must be finite")
        self._angles = (gamma, chi)

    def advance(self, current_time_s: float, step_s: float) -> str | None:
        if self._field is None:
            return "doStep before a successful initialization"
        for name in _INPUTS:
            value = float(getattr(self, name))
            if not math.isfinite(value):
                return f"doStep at t = {current_time_s!r} s rejected: input {name} = {value!r} is not finite"
        if float(self.airspeed) < 0.0:
            return f"doStep at t = {current_time_s!r} s rejected: input airspeed = {self.airspeed!r} m/s must be >= 0"
        self._field.advance(float(self.airspeed) * step_s, float(self.altitude))
        self._angles = (float(self.flight_path_angle), float(self.heading))
        self.time_s = current_time_s + step_s
        return None

    def state_dict(self) -> dict:
        return {"parameters": self._parameters(), "field_parameters": self._field_parameters,
                "inputs": {name: float(getattr(self, name)) for name in _INPUTS},
                "field": None if self._field is None else self._field.state_dict(),
                "angles": None if self._angles is None else list(self._angles)}

    def load_state_dict(self, state: dict) -> None:
        parameters = {name: state["parameters"][name] for name in _PARAMETERS}
        inputs = {name: float(state["inputs"][name]) for name in _INPUTS}
        field = None
        if state["field"] is not None:
            field = WindField(wind_settings(state["field_parameters"]), inputs["altitude"])
            field.load_state_dict(state["field"])
        for name, value in {**parameters, **inputs}.items():
            setattr(self, name, value)
        angles = None if state["angles"] is None else (float(state["angles"][0]), float(state["angles"][1]))
        self._field, self._field_parameters, self._angles = field, state["field_parameters"], angles
