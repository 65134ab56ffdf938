"""Autopilot: FMI 2.0 co-simulation slave (pythonfmu 0.7.0) of the rate-damping autopilot.

The discrete rate-damping loop of SPEC section 10 with its optional notch and its fin actuator.
No control code here: the slave only maps FMI variables onto :mod:`flexvehicle.autopilot` (the
copy bundled into the FMU as ``flexvehicle_autopilot``), the same module the monolithic
closed-loop simulation and the linear analysis use.

Variables
---------
parameters (fixed; applied in exit_initialization_mode)
    ``rate_gain`` (s, 0.05: fin deflection per pitch or yaw rate), ``roll_gain`` (s, 0),
    ``sample_period`` (s, 1e-3), ``notch_frequency`` (Hz, 0 = no notch), ``notch_zero_damping``
    (0.02) and ``notch_pole_damping`` (0.5) (the notch's depth is their ratio, its width
    2 notch_pole_damping notch_frequency), ``actuator_frequency`` (Hz, 30),
    ``actuator_damping`` (0.7), ``fin_limit`` (rad, 20 deg), ``fin_rate_limit`` (rad/s, 300 deg/s).
inputs
    ``imu_p``, ``imu_q``, ``imu_r`` (rad/s): the rate gyro at the vehicle's IMU station.
appended after the outputs (issue 18; the variables above keep their order and value references)
    parameters ``schedule_pressure_1`` .. ``_4`` (Pa, 0: non-decreasing breakpoints),
    ``attitude_gain_1`` .. ``_4`` (1, 0: the outer attitude loop's gain at each breakpoint, linear
    between them, constant beyond; all 0 = no outer loop), ``attitude_washout`` (s, 2; 0 = pure
    integration); inputs ``dynamic_pressure`` (Pa, 0: the schedule's argument, connect the
    vehicle's ``dynamic_pressure``) and ``fin_pitch_injection`` (rad, 0: added to the pitch
    command at the actuator input, for loop-transfer measurements). With the defaults the FMU
    behaves bit for bit as before (see :mod:`flexvehicle.autopilot`).
outputs
    ``fin_pitch``, ``fin_yaw``, ``fin_roll`` (rad): the actuator positions, to connect to the
    vehicle's fin inputs; ``fin_pitch_command``, ``fin_yaw_command``, ``fin_roll_command`` (rad):
    the commands held since the last sample.

Timing: the control law samples the inputs at ``t_k = k sample_period`` (the first sample at
the start time) and holds its command until the next sample (zero-order hold); doStep(t, H)
takes the samples due in [t, t + H) with the inputs set for t and integrates the actuator
between them (exact for the linear actuator, RK4 with the limits). The outputs are the state at
the end of the step: no direct feedthrough (the gyro set at t acts on the fin positions only
after the step), so a loop with the vehicle has no algebraic part. With the communication step
equal to the sample period a master that feeds the fin positions of t_k to the vehicle over
[t_k, t_k + H] holds the actuator position over the step (a zero-order hold of the actuator
output, about half a sample of lag, SPEC section 10); the linear analysis (``flexvehicle ase``)
contains the same hold.

A doStep that would take more than ``flexvehicle.limits.MAX_SAMPLES_PER_STEP`` (1e6) samples is
fmi2Discard (the state stays), like the vehicle's sub-step limit.

Errors (see :mod:`fmi_guard`): an invalid parameter (negative gain, non-positive period,
actuator frequency, damping or limits, a notch at or above the Nyquist frequency) is logged
with status error at exit_initialization_mode, naming it and its value, and every doStep then
returns fmi2Discard; a NaN or infinite gyro input makes that doStep return fmi2Discard naming the
input and value, the state unchanged. FMU state (get/set/serialize) holds the parameters and
the whole autopilot state (notch, held commands, actuator, time to the next sample).
"""

from __future__ import annotations

import dataclasses
import math

from pythonfmu import Fmi2Causality, Fmi2Variability, Real

try:  # the renamed copies bundled in the FMU (build.py)
    from flexvehicle_autopilot import __version__ as _PACKAGE_VERSION
    from flexvehicle_autopilot import autopilot
    from flexvehicle_autopilot.errors import InputError
    from flexvehicle_autopilot.limits import MAX_SAMPLES_PER_STEP
    from flexvehicle_autopilot_guard import GuardedSlave
except ModuleNotFoundError as _error:  # run from the source tree (build.py, tests)
    if _error.name not in ("flexvehicle_autopilot", "flexvehicle_autopilot_guard"):
        raise
    from fmi_guard import GuardedSlave
    from flexvehicle import __version__ as _PACKAGE_VERSION
    from flexvehicle import autopilot
    from flexvehicle.errors import InputError
    from flexvehicle.limits import MAX_SAMPLES_PER_STEP

_DEFAULTS = autopilot.AutopilotParameters()

#: (FMU name, AutopilotParameters field, unit, description) of the parameters.
PARAMETERS = (
    ("rate_gain", "rate_gain_s", "s", "Pitch and yaw rate gain K: fin deflection per gyro rate (>= 0)"),
    ("roll_gain", "roll_gain_s", "s", "Roll rate gain K_p: fin_roll = -K_p imu_p (>= 0)"),
    ("sample_period", "sample_period_s", "s", "Sample period of the control law; commands held between samples"),
    ("notch_frequency", "notch_frequency_hz", "Hz", "Notch centre frequency on the pitch and yaw rates; 0 = no notch"),
    ("notch_zero_damping", "notch_zero_damping", "1", "Damping ratio of the notch zeros (depth = zero / pole damping)"),
    ("notch_pole_damping", "notch_pole_damping", "1", "Damping ratio of the notch poles (width = 2 pole damping f_n)"),
    ("actuator_frequency", "actuator_frequency_hz", "Hz", "Natural frequency of the second-order fin actuator"),
    ("actuator_damping", "actuator_damping", "1", "Damping ratio of the fin actuator"),
    ("fin_limit", "fin_limit_rad", "rad", "Fin deflection limit"),
    ("fin_rate_limit", "fin_rate_limit_rad_s", "rad/s", "Fin rate limit"),
)
#: Appended after the original variables (issue 18; value references follow the outputs, the
#: original variables keep theirs): the outer attitude loop's schedule and washout.
#: (FMU name, AutopilotParameters field, index in the field's tuple or None, unit, description)
OUTER_PARAMETERS = tuple(
    [(f"schedule_pressure_{k + 1}", "schedule_pressure_pa", k, "Pa",
      f"Attitude-gain schedule: dynamic-pressure breakpoint {k + 1} (non-decreasing)")
     for k in range(autopilot.SCHEDULE_POINTS)]
    + [(f"attitude_gain_{k + 1}", "attitude_gain", k, "1",
        f"Attitude gain K_theta at breakpoint {k + 1}: fin rad per rad of attitude (>= 0; all 0 = no outer loop)")
       for k in range(autopilot.SCHEDULE_POINTS)]
    + [("attitude_washout", "attitude_washout_s", None, "s",
        "Washout time constant of the attitude integrators (0 = pure integration)")])
#: (name, description) of the inputs, in autopilot.INPUT_NAMES order.
INPUTS = (
    ("imu_p", "Rate gyro, roll rate at the IMU station"),
    ("imu_q", "Rate gyro, pitch rate at the IMU station"),
    ("imu_r", "Rate gyro, yaw rate at the IMU station"),
    ("dynamic_pressure", "Dynamic pressure of the attitude-gain schedule (connect the vehicle's dynamic_pressure)"),
    ("fin_pitch_injection", "Added to the pitch command at the actuator input (loop-transfer measurement; 0)"),
)
#: The original inputs (registered before the outputs) and the appended ones (after).
_ORIGINAL_INPUTS = INPUTS[:3]
_APPENDED_INPUTS = INPUTS[3:]
#: (name, description) of the outputs, in autopilot.OUTPUT_NAMES order.
OUTPUTS = (
    ("fin_pitch", "Pitch fin deflection (actuator position)"),
    ("fin_yaw", "Yaw fin deflection (actuator position)"),
    ("fin_roll", "Roll fin deflection (actuator position)"),
    ("fin_pitch_command", "Pitch fin command held since the last sample"),
    ("fin_yaw_command", "Yaw fin command held since the last sample"),
    ("fin_roll_command", "Roll fin command held since the last sample"),
)
assert tuple(name for name, _ in INPUTS) == autopilot.INPUT_NAMES
assert tuple(name for name, _ in OUTPUTS) == autopilot.OUTPUT_NAMES

UNITS = {name: unit for name, _, unit, _ in PARAMETERS}
UNITS.update({name: unit for name, _, _, unit, _ in OUTER_PARAMETERS})
UNITS.update({name: "rad/s" for name, _ in _ORIGINAL_INPUTS})
UNITS.update({"dynamic_pressure": "Pa", "fin_pitch_injection": "rad"})
UNITS.update({name: "rad" for name, _ in OUTPUTS})

#: No output depends directly on an input (the actuator and the held command are state).
OUTPUT_DEPENDENCIES = {name: [] for name, _ in OUTPUTS}

#: Scenario A: 10 s with 1 ms communication steps (the sample period).
DEFAULT_EXPERIMENT = {"startTime": 0.0, "stopTime": 10.0, "stepSize": 1.0e-3}

_STATE_FORMAT = "Autopilot/2"  # /2: 16 states (attitude integrators), 5 inputs, outer-loop parameters
_PARAMETER_NAMES = tuple(name for name, _, _, _ in PARAMETERS) + tuple(name for name, *_ in OUTER_PARAMETERS)
_INPUT_NAMES = tuple(name for name, _ in INPUTS)


def _field_values(values: dict) -> dict:
    """AutopilotParameters keyword arguments of FMU parameter values (no validation of ranges)."""
    kwargs = {}
    for name, field, _, _ in PARAMETERS:
        kwargs[field] = float(values[name])
    tuples: dict = {}
    for name, field, index, _, _ in OUTER_PARAMETERS:
        if index is None:
            kwargs[field] = float(values[name])
        else:
            tuples.setdefault(field, [0.0] * autopilot.SCHEDULE_POINTS)[index] = float(values[name])
    kwargs.update({field: tuple(items) for field, items in tuples.items()})
    return kwargs


def autopilot_parameters(values: dict) -> "autopilot.AutopilotParameters":
    """AutopilotParameters of the FMU parameter values; ``InputError`` names a bad FMU parameter."""
    for name in _PARAMETER_NAMES:
        value = values[name]
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
            raise InputError(f"{name} = {value!r} must be a finite number")
    try:
        return autopilot.AutopilotParameters(**_field_values(values))
    except InputError as error:  # the message names the field: say the FMU name
        message = str(error)
        for name, field, _, _ in PARAMETERS:
            message = message.replace(field, name)
        for name, field, index, _, _ in OUTER_PARAMETERS:
            if index is not None:
                message = message.replace(f"{field}[{index}]", name)
        message = message.replace("schedule_pressure_pa", "schedule_pressure_1..4").replace(
            "attitude_gain = ", "attitude_gain_1..4 = ").replace("attitude_washout_s", "attitude_washout")
        raise InputError(message) from None


class Autopilot(GuardedSlave):
    """Discrete rate-damping autopilot with notch filter and second-order fin actuator."""

    author = "flexvehicle developers"
    description = ("Discrete rate-damping autopilot (SPEC section 10): gyro rates through an optional "
                   "notch, gains, zero-order hold at the sample period, limited second-order fin actuator")
    version = _PACKAGE_VERSION
    license = "MIT"
    STATE_FORMAT = _STATE_FORMAT
    REQUIRED_MODULES = ("numpy", "scipy")   # the discretized filters need scipy

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        fixed = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        for name, field, _, text in PARAMETERS:
            setattr(self, name, getattr(_DEFAULTS, field))
            self.register_variable(Real(name, **fixed, setter=self.fixed_parameter_setter(name), description=text))
        for name, text in _ORIGINAL_INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input, description=text))
        for index, (name, text) in enumerate(OUTPUTS):
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        getter=self._output_getter(index), description=text))
        # Appended (issue 18): the original variables keep their order and value references.
        for name, field, index, _, text in OUTER_PARAMETERS:
            default = getattr(_DEFAULTS, field)
            setattr(self, name, default if index is None else default[index])
            self.register_variable(Real(name, **fixed, setter=self.fixed_parameter_setter(name), description=text))
        for name, text in _APPENDED_INPUTS:
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input, description=text))
        self._params = _DEFAULTS
        self._state = autopilot.initial_state()
        self._outputs = autopilot.outputs(self._state).tolist()

    def _output_getter(self, index: int):
        def getter():
            return math.nan if self.problem is not None else self._outputs[index]
        return getter

    # ------------------------------------------------------------------ hooks
    def _parameter_values(self) -> dict:
        return {name: getattr(self, name) for name in _PARAMETER_NAMES}

    def initialize(self) -> None:
        self._params = autopilot_parameters(self._parameter_values())
        self._state = autopilot.initial_state()

    def refresh_outputs(self) -> None:
        self._outputs = autopilot.outputs(self._state).tolist()

    def advance(self, current_time_s: float, step_s: float) -> str | None:
        gyro = [getattr(self, name) for name in _INPUT_NAMES]
        for (name, _), value in zip(INPUTS, gyro):
            if isinstance(value, bool) or not math.isfinite(float(value)):
                return f"doStep at t = {current_time_s!r} s rejected: input {name} = {value!r} is not finite"
        period = self._params.sample_period_s
        if not step_s / period <= MAX_SAMPLES_PER_STEP + 0.5:  # (a doStep of 1e300 s ran for ever)
            return (f"doStep at t = {current_time_s!r} s rejected: an interval of {step_s!r} s would take more "
                    f"than {MAX_SAMPLES_PER_STEP} samples of sample_period = {period!r} s; use shorter intervals "
                    "or a longer sample period")
        try:
            state, _ = autopilot.step(self._state, gyro, self._params, step_s)
        except InputError as error:
            return f"doStep at t = {current_time_s!r} s rejected: {error}"
        if not all(map(math.isfinite, state.tolist())):
            return (f"autopilot state became non-finite in the step from t = {current_time_s!r} s; "
                    "the state stays at the start of the step")
        self._state = state
        self.time_s = current_time_s + step_s
        self.refresh_outputs()
        return None

    def state_dict(self) -> dict:
        return {"parameters": self._parameter_values(),
                "applied": {field: (list(value) if isinstance(value, tuple) else value)
                            for field, value in ((f.name, getattr(self._params, f.name))
                                                 for f in dataclasses.fields(self._params))},
                "state": self._state.tolist(),
                "inputs": [getattr(self, name) for name in _INPUT_NAMES]}

    def load_state_dict(self, state: dict) -> None:
        import numpy as np

        parameters = {name: state["parameters"][name] for name in _PARAMETER_NAMES}
        applied = autopilot.AutopilotParameters(**{field: (tuple(float(v) for v in value) if isinstance(value, list)
                                                           else float(value))
                                                   for field, value in state["applied"].items()})
        vector = np.array(state["state"], dtype=float)
        if vector.shape != (autopilot.STATE_SIZE,):
            raise ValueError(f"autopilot state of shape {vector.shape} does not fit ({autopilot.STATE_SIZE},)")
        inputs = [float(value) for value in state["inputs"]]
        if len(inputs) != len(_INPUT_NAMES):
            raise ValueError(f"autopilot inputs of length {len(inputs)} do not fit ({len(_INPUT_NAMES)},)")
        for name, value in parameters.items():
            setattr(self, name, value)
        self._params, self._state = applied, vector
        for name, value in zip(_INPUT_NAMES, inputs):
            setattr(self, name, value)
