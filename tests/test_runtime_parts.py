"""The standalone C runtime's ThrustAtmosphere and Autopilot models against the Python ones.

Everything runs through the in-process binding (:class:`flexvehicle.runtime.ModelInstance`, no
FMI layer). The references are the Python FMU slaves themselves (``fmu/*_fmu.py``, constructed
in process: they are plain Python objects, pythonfmu's binary is not involved), the physics
modules they call (:mod:`flexvehicle.atmosphere`, :mod:`flexvehicle.thrust`,
:mod:`flexvehicle.autopilot`), and the built Python FMUs run by fmpy in a subprocess
(``tests/fmu_support.py``). Equality is asked to 1e-12 relative; the figures measured are
printed (``pytest -s``) and reported in docs/manual/standalone-runtime-parts.md.
"""

from __future__ import annotations

import math
import os
import struct
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from flexvehicle.atmosphere import us1976
from flexvehicle.errors import InputError
from flexvehicle.thrust import ThrustCurve, vehicle_a_motor

try:
    from flexvehicle.runtime import ModelInstance, RuntimeUnavailable
    ModelInstance("fv_thrust_atmosphere_class").close()
except Exception as _error:  # noqa: BLE001 -- no C compiler here
    pytest.skip(f"the C runtime is not available: {_error}", allow_module_level=True)

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT / "fmu") not in sys.path:
    sys.path.insert(0, str(ROOT / "fmu"))

from thrustatmosphere_fmu import ThrustAtmosphere as PythonThrustAtmosphere  # noqa: E402

TA_CLASS = "fv_thrust_atmosphere_class"
AP_CLASS = "fv_autopilot_class"
RTOL = 1e-12
TA_OUTPUTS = ("thrust", "air_density", "speed_of_sound", "air_pressure", "air_temperature")
CAUSALITY = {0: "parameter", 1: "parameter", 2: "input", 3: "output"}
TYPE = {0: "Real", 1: "Integer", 2: "Boolean", 3: "String"}

ENG_TEXT = """; made-up test motor
T100 29 124 6-10-14 0.0625 0.1225 Test
0.05 120.0
0.50 100.0   ; mid burn
1.00 80.0

1.20 0.0
"""
CSV_TEXT = "time_s,thrust_N\n# comment\n0.0,0.0\n0.1,1000\n\n1.0,1000.5\n1.5,3\n"


def relative_error(actual, expected) -> float:
    """max |a - e| / |e| over arrays (|e| = 0 counts as 1e-300: a 0 must be met exactly)."""
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    both_nan = np.isnan(actual) & np.isnan(expected)
    scale = np.maximum(np.abs(expected), 1e-300)
    errors = np.where(both_nan, 0.0, np.abs(actual - expected) / scale)
    errors = np.where(np.isnan(errors), np.inf, errors)
    return float(np.max(errors)) if errors.size else 0.0


def c_model(symbol, parameters=None, resource_dir=None, start_time=0.0, inputs=None):
    """A C instance initialized like an FMU: enter, parameters and inputs, exit."""
    model = ModelInstance(symbol, resource_dir)
    model.enter_initialization(start_time)
    for name, value in (parameters or {}).items():
        assert model.set(name, value) == 0, model.last_message()
    for name, value in (inputs or {}).items():
        model.set(name, value)
    model.exit_status = model.exit_initialization()
    return model


def python_slave(cls, parameters=None, resources=None, start_time=0.0, inputs=None):
    """The Python FMU slave in process, driven as pythonfmu drives it."""
    slave = cls(instance_name="reference", resources=resources)
    slave.setup_experiment(start_time)
    slave.enter_initialization_mode()
    for name, value in {**(parameters or {}), **(inputs or {})}.items():
        setter = slave.vars[_vr(slave, name)].setter
        if setter is not None:
            setter(value)
        else:
            setattr(slave, name, value)
    slave.exit_initialization_mode()
    return slave


def _vr(slave, name):
    return next(vr for vr, variable in slave.vars.items() if variable.name == name)


def set_python(slave, name, value):
    variable = slave.vars[_vr(slave, name)]
    if variable.setter is not None:
        variable.setter(value)
    else:
        setattr(slave, name, value)


def get_python(slave, name):
    variable = slave.vars[_vr(slave, name)]
    return variable.getter() if variable.getter is not None else getattr(slave, name)


def python_messages(slave):
    return [entry.msg for entry in slave.log_queue]


# ============================================================================ variable tables
@pytest.mark.parametrize("name, symbol", [("ThrustAtmosphere", TA_CLASS), ("Autopilot", AP_CLASS)])
def test_variable_tables_equal_the_python_model_descriptions(fmu_provider, name, symbol):
    from fmpy import read_model_description

    description = read_model_description(str(fmu_provider.path(name)))
    expected = {v.name: (v.valueReference, v.type, v.causality) for v in description.modelVariables}
    with ModelInstance(symbol) as model:
        actual = {n: (vr, TYPE[t], CAUSALITY[c]) for n, (vr, t, c) in model.variables.items()}
        assert model.model_identifier == name
    assert actual == expected


# ============================================================================ atmosphere
ALTITUDES = np.concatenate([
    np.random.default_rng(17).uniform(0.0, 86000.0, 1500),
    [0.0, 1e-9, 10999.999, 11000.0, 11019.1, 20000.0, 20063.1, 32161.9, 47350.1, 51412.5,
     71802.0, 79999.99, 80000.0, 80000.01, 80250.0, 80500.0, 85500.0, 85999.999, 86000.0],
])
OFFSETS = (-100.0, -37.5, 0.0, 15.0, 100.0)


def c_atmosphere(model, altitude_m):
    status = model.set("altitude", float(altitude_m))
    return status, [model.get(name) for name in TA_OUTPUTS[1:]]


@pytest.mark.parametrize("offset", OFFSETS)
def test_atmosphere_equals_us1976(offset):
    expected = us1976(ALTITUDES, offset)
    with c_model(TA_CLASS, {"temperature_offset": offset}) as model:
        actual = np.array([c_atmosphere(model, z)[1] for z in ALTITUDES])
    errors = {name: relative_error(actual[:, k], getattr(expected, field))
              for k, (name, field) in enumerate((("air_density", "density"),
                                                  ("speed_of_sound", "speed_of_sound"),
                                                  ("air_pressure", "pressure"),
                                                  ("air_temperature", "temperature")))}
    print(f"atmosphere dT = {offset:+g} K, {ALTITUDES.size} altitudes: max relative error {errors}")
    assert max(errors.values()) <= RTOL, errors


@pytest.mark.parametrize("altitude", [-0.5, 86000.001, 1e300, math.inf, -math.inf, math.nan])
def test_atmosphere_out_of_range_is_a_discard_naming_the_value_as_python_does(altitude):
    with pytest.raises(InputError) as python_error:
        us1976(altitude)
    reference = python_slave(PythonThrustAtmosphere)
    set_python(reference, "altitude", altitude)
    with c_model(TA_CLASS) as model:
        status, air = c_atmosphere(model, altitude)
        assert status == 2  # FV_DISCARD
        assert model.messages[-1][:2] == ("Discard", "logStatusDiscard")
        assert model.last_message() == f"input altitude = {altitude!r} m rejected: {python_error.value}"
        assert model.last_message() == python_messages(reference)[-1]
        assert all(math.isnan(value) for value in air)
        assert model.get("thrust") == 90e3  # thrust stays valid
        time_before = model.save_state()
        assert model.do_step(0.0, 1e-3) == 2 and model.last_message() == python_messages(reference)[-1]
        assert model.save_state() == time_before  # a refused step changes nothing
        assert c_atmosphere(model, 1000.0)[0] == 0 and model.do_step(0.0, 1e-3) == 0


@pytest.mark.parametrize("offset", [100.5, -250.0, math.inf, math.nan])
def test_bad_temperature_offset_is_an_error_at_exit_initialization_as_python(offset):
    reference = python_slave(PythonThrustAtmosphere, {"temperature_offset": offset})
    with c_model(TA_CLASS, {"temperature_offset": offset}) as model:
        assert model.exit_status == 3
        assert model.messages[-1][:2] == ("Error", "logStatusError")
        assert model.last_message() == python_messages(reference)[-1]
        assert model.last_message().startswith(f"invalid parameter: temperature_offset = {offset!r} K")
        assert math.isnan(model.get("air_density")) and math.isnan(model.get("thrust"))
        assert model.get("motor_on") is False
        assert model.do_step(0.0, 1e-3) == 3 and model.last_message() == python_messages(reference)[-1]


# ============================================================================ thrust
def c_thrust_at(model, time_s):
    """Thrust and motor_on of the C model at flight time t (one doStep from 0 to 0 + t)."""
    assert model.do_step(0.0, time_s) == 0, model.last_message()
    return model.get("thrust"), model.get("motor_on")


def sample_times(curve, rng, count=400):
    """Random times over the burn and around it, plus every breakpoint and its neighbours."""
    end = curve.burnout_time_s
    times = list(rng.uniform(0.0, end + 1.0, count))
    for point in curve.breakpoints_s:
        times += [point, np.nextafter(point, -np.inf), np.nextafter(point, np.inf)]
    return [t for t in times if t >= 0.0]


@pytest.fixture()
def motor_files(tmp_path):
    csv_path = tmp_path / "motor.csv"
    csv_path.write_text(CSV_TEXT, encoding="utf-8")
    eng_path = tmp_path / "motor.eng"
    eng_path.write_text(ENG_TEXT, encoding="utf-8")
    return {"csv": csv_path, "eng": eng_path}


@pytest.mark.parametrize("source", ["embedded", "csv", "eng"])
@pytest.mark.parametrize("scale, ignition", [(1.0, 0.0), (0.75, 0.35)])
def test_thrust_equals_thrust_curve_at_random_times_and_breakpoints(motor_files, source, scale, ignition):
    if source == "embedded":
        name, curve = "", vehicle_a_motor()
    else:
        name, curve = str(motor_files[source]), ThrustCurve.from_file(motor_files[source])
    curve = curve.with_options(thrust_scale=scale, ignition_time_s=ignition)
    times = sample_times(curve, np.random.default_rng(3))
    parameters = {"thrust_curve_file": name, "thrust_scale": scale, "ignition_time": ignition}
    with c_model(TA_CLASS, parameters) as model:
        assert model.exit_status == 0, model.last_message()
        actual = [c_thrust_at(model, t) for t in times]
    expected_thrust = [curve.thrust_n_scalar(0.0 + t) for t in times]
    error = relative_error([a for a, _ in actual], expected_thrust)
    print(f"thrust {source} scale {scale} ignition {ignition}: {len(times)} times, max relative error {error:.3g}")
    assert error <= RTOL
    assert [on for _, on in actual] == [curve.motor_on_scalar(0.0 + t) for t in times]
    # one-sided at the breakpoints exactly as Python: a constant burn is off at its end, a table
    # keeps its last point's value there
    assert any(t in curve.breakpoints_s for t in times)


def test_thrust_start_time_is_the_time_of_the_first_outputs(motor_files):
    curve = ThrustCurve.from_file(motor_files["eng"])
    for start in (0.0, 0.05, 0.5, 1.2, 7.0):
        with c_model(TA_CLASS, {"thrust_curve_file": str(motor_files["eng"])}, start_time=start) as model:
            assert model.get("thrust") == curve.thrust_n_scalar(start)


def test_curve_files_are_found_in_the_resources_folder_and_through_file_uris(motor_files, tmp_path, monkeypatch):
    curve = ThrustCurve.from_file(motor_files["eng"])
    monkeypatch.chdir(tmp_path.parent)  # the bare name is not in the working directory
    for name, resources in ((motor_files["eng"].name, tmp_path),
                            (motor_files["eng"].as_uri(), None),
                            ("file://" + str(motor_files["eng"]).replace("motor", "mo%74or"), None)):
        with c_model(TA_CLASS, {"thrust_curve_file": name}, resource_dir=resources) as model:
            assert model.exit_status == 0, model.last_message()
            assert c_thrust_at(model, 0.3)[0] == curve.thrust_n_scalar(0.3)


BAD_FILES = {  # file name: content (bytes)
    "empty.csv": b"",
    "only_comments.eng": b"; only comments\n",
    "header.csv": b"time,force\n0,1\n1,0\n",
    "one_point.csv": b"time_s,thrust_N\n0,1\n",
    "word.csv": b"time_s,thrust_N\n0,1\n1,abc\n",
    "quoted.csv": b'time_s,thrust_N\n"0","1"\n1,"a""b"\n',
    "cells.csv": b"time_s,thrust_N\n0,1\n0.5,2,3\n",
    "negative.csv": b"time_s,thrust_N\n0,1\n1,-2\n",
    "decreasing.csv": b"time_s,thrust_N\n0,1\n1,2\n1,3\n",
    "nan.csv": b"time_s,thrust_N\n0,1\n1,nan\n",
    "infinite.csv": b"time_s,thrust_N\n0,1\n1e400,2\n",
    "negative_time.csv": b"time_s,thrust_N\n-1,1\n1,2\n",
    "nul.csv": b"time_s,thrust_N\n0,1\n1,2\x00\n",
    "unicode.csv": "time_s,thrust_N\n0,1\n1,\u00e9t\u00e9\u00a0x\n".encode(),
    "bom_only_one_point.csv": b"\xef\xbb\xbftime_s,thrust_N\n0,1\n",
    "not_utf8.csv": b"time_s,thrust_N\n0,1\n\xff\xfe\n",
    "wrong_header.eng": b"M 1 2 0 0.1\n0.1 5\n",
    "header_word.eng": b"M wide 2 0 0.1 0.2 X\n0.1 5\n",
    "no_points.eng": b"M 1 2 0 0.1 0.2 X\n",
    "fields.eng": b"M 1 2 0 0.1 0.2 X\n0.1 5\n0.2\n",
    "decreasing.eng": b"; c\nM 1 2 0 0.1 0.2 X\n0.1 5\n0.05 4\n",
    "word.eng": b"M 1 2 0 0.1 0.2 X\n0.1 five\n",
    "single.eng": b"M 1 2 0 0.1 0.2 X\n0 5\n",
    "suffix.txt": b"time_s,thrust_N\n0,1\n1,0\n",
}


def _bad_path(tmp_path, kind):
    if kind in BAD_FILES:
        path = tmp_path / kind
        path.write_bytes(BAD_FILES[kind])
    elif kind == "missing":
        path = tmp_path / "missing.csv"
    elif kind == "folder":
        path = tmp_path / "folder.csv"
        path.mkdir()
    elif kind == "fifo":
        path = tmp_path / "pipe.eng"
        os.mkfifo(path)
    elif kind == "too_big":
        path = tmp_path / "big.csv"
        with open(path, "wb") as handle:
            handle.truncate(16 * 1024 * 1024 + 1)
    else:
        raise AssertionError(kind)
    return path


@pytest.mark.parametrize("kind", sorted(BAD_FILES) + ["missing", "folder", "fifo", "too_big"])
def test_bad_thrust_files_give_the_python_messages(tmp_path, kind):
    path = _bad_path(tmp_path, kind)
    name = str(path)
    reference = python_slave(PythonThrustAtmosphere, {"thrust_curve_file": name})
    expected = python_messages(reference)
    assert expected and expected[-1].startswith(f"invalid parameter: thrust_curve_file = {name!r}: ")
    with c_model(TA_CLASS, {"thrust_curve_file": name}) as model:  # a FIFO must not block here
        assert model.exit_status == 3
        assert model.messages[-1][:2] == ("Error", "logStatusError")
        assert model.last_message() == expected[-1]
        assert math.isnan(model.get("thrust")) and model.get("motor_on") is False
        assert model.do_step(0.0, 1e-3) == 3 and model.last_message() == expected[-1]


@pytest.mark.parametrize("parameter, value", [
    ("thrust_scale", -1.0), ("thrust_scale", math.nan), ("thrust_scale", math.inf),
    ("thrust_scale", 100.00000000000001), ("thrust_scale", 1e300),  # limits.MAX_THRUST_SCALE = 100
    ("ignition_time", math.inf), ("ignition_time", -math.inf), ("ignition_time", math.nan),
])
def test_bad_thrust_options_are_named_as_python_names_them(parameter, value):
    reference = python_slave(PythonThrustAtmosphere, {parameter: value})
    with c_model(TA_CLASS, {parameter: value}) as model:
        assert model.exit_status == 3
        assert model.last_message() == python_messages(reference)[-1]
        assert model.last_message().startswith(f"invalid parameter: {parameter} = {value!r}")


def test_thrust_scale_100_is_accepted_as_python_accepts_it():
    reference = python_slave(PythonThrustAtmosphere, {"thrust_scale": 100.0})
    assert reference.problem is None
    with c_model(TA_CLASS, {"thrust_scale": 100.0}) as model:
        assert model.exit_status == 0 and model.do_step(0.0, 1e-3) == 0
        reference.do_step(0.0, 1e-3)
        assert model.get("thrust") == get_python(reference, "thrust") == 100.0 * 90e3


# ============================================================================ autopilot
from flexvehicle import autopilot  # noqa: E402
from autopilot_fmu import OUTER_PARAMETERS as AP_OUTER_TABLE, OUTPUTS as AP_OUTPUT_TABLE  # noqa: E402
from autopilot_fmu import PARAMETERS as AP_PARAMETER_TABLE  # noqa: E402
from autopilot_fmu import Autopilot as PythonAutopilot, autopilot_parameters  # noqa: E402

AP_OUTPUTS = tuple(name for name, _ in AP_OUTPUT_TABLE)
GYRO = ("imu_p", "imu_q", "imu_r")
AP_INPUTS = autopilot.INPUT_NAMES  # the gyro, dynamic_pressure, fin_pitch_injection
#: An outer loop over vehicle A's dynamic pressures along scenario A (~2e5 .. 1e6 Pa).
SCHEDULE = {"schedule_pressure_1": 2.0e5, "schedule_pressure_2": 4.0e5, "schedule_pressure_3": 4.0e5,
            "schedule_pressure_4": 8.0e5, "attitude_gain_1": 0.0, "attitude_gain_2": 0.6, "attitude_gain_3": 1.1,
            "attitude_gain_4": 1.8}

AUTOPILOT_CASES = {  # name: (parameters, gyro amplitude [rad/s], step sizes cycled [s], steps)
    # (the limited cases are few steps: the Python RK4 sub-steps of 0.1 ms cost ~0.1 ms each)
    # The outer-loop cases also sweep dynamic_pressure across the schedule (below, at, between and
    # beyond the breakpoints, the equal pair included) and inject into the pitch actuator input.
    "defaults": ({}, 0.5, [1e-3], 2500),
    "outer_washout": ({**SCHEDULE, "attitude_washout": 0.05, "notch_frequency": 60.0}, 0.5, [1e-3], 1500),
    "outer_integrator": ({**SCHEDULE, "attitude_washout": 0.0}, 0.3, [1e-3, 2.2e-3, 4e-4], 1200),
    "outer_limits": ({**SCHEDULE, "attitude_washout": 0.4, "sample_period": 2e-3, "fin_rate_limit": 2.0,
                      "notch_frequency": 45.0}, 8.0, [1e-3, 3e-3], 300),
    "notch_roll": ({"notch_frequency": 60.0, "roll_gain": 0.02}, 2.0, [1e-3], 600),
    "limits_substeps": ({"notch_frequency": 45.0, "roll_gain": 0.05}, 20.0, [2.5e-4, 2.7e-3, 1e-3], 400),
    "slow_sampling": ({"notch_frequency": 45.0, "sample_period": 2e-3, "fin_rate_limit": 2.0},
                      8.0, [1e-3, 3e-4, 5e-3], 300),
    "no_notch_limits": ({"rate_gain": 0.2, "actuator_frequency": 12.0, "actuator_damping": 0.45,
                         "fin_limit": 0.1}, 6.0, [7e-4, 1.3e-3], 400),
}


def gyro_sequence(rng, amplitude, count):
    t = np.arange(count) * 1e-3
    smooth = np.stack([np.sin(7 * t), np.sin(40 * t + 1), np.cos(55 * t)], axis=1)
    steps = np.repeat(rng.standard_normal((count // 50 + 1, 3)), 50, axis=0)[:count]  # jumps: rate limits
    return amplitude * (smooth + 0.3 * rng.standard_normal((count, 3)) + 0.5 * steps)


def input_sequence(rng, amplitude, count, outer: bool):
    """The 5 inputs: the gyro; without the outer loop dynamic pressure and injection 0, with it a
    dynamic pressure ramp over the schedule (0 .. 1e6 Pa, held at the breakpoints for a while)
    and a multisine-like injection [rad] switched on and off."""
    gyro = gyro_sequence(rng, amplitude, count)
    if not outer:
        return np.hstack([gyro, np.zeros((count, 2))])
    ramp = np.linspace(0.0, 1.0e6, count)
    for breakpoint in (2.0e5, 4.0e5, 8.0e5):  # stretches exactly on a breakpoint
        near = np.abs(ramp - breakpoint) < 2.5e4
        ramp[near] = breakpoint
    t = np.arange(count) * 1e-3
    injection = 0.01 * (np.sin(2 * np.pi * 13 * t) + 0.5 * np.sin(2 * np.pi * 37 * t + 0.3))
    injection[(np.arange(count) // 100) % 3 == 0] = 0.0
    return np.hstack([gyro, ramp[:, None], injection[:, None]])


def ap_parameter_values(parameters) -> dict:
    """Every FMU parameter of the Autopilot: the defaults, updated by ``parameters``."""
    defaults = autopilot.AutopilotParameters()
    values = {name: getattr(defaults, field) for name, field, _, _ in AP_PARAMETER_TABLE}
    for name, field, index, _, _ in AP_OUTER_TABLE:
        values[name] = getattr(defaults, field) if index is None else getattr(defaults, field)[index]
    values.update(parameters)
    return values


def run_c_autopilot(parameters, inputs, steps):
    with c_model(AP_CLASS, parameters) as model:
        assert model.exit_status == 0, model.last_message()
        t, rows = 0.0, []
        for k, values in enumerate(inputs):
            for name, value in zip(AP_INPUTS, values):
                assert model.set(name, float(value)) == 0
            dt = steps[k % len(steps)]
            assert model.do_step(t, dt) == 0, model.last_message()
            rows.append([model.get(name) for name in AP_OUTPUTS])
            t += dt
    return np.array(rows)


def run_python_autopilot(parameters, inputs, steps):
    """flexvehicle.autopilot.step itself, with the FMU's parameter mapping."""
    params = autopilot_parameters(ap_parameter_values(parameters))
    state, rows = autopilot.initial_state(), []
    for k, values in enumerate(inputs):
        state, outputs = autopilot.step(state, [float(v) for v in values], params, steps[k % len(steps)])
        rows.append(outputs.tolist())
    return np.array(rows), params


def channel_errors(actual, expected):
    """Per output: max |c - p| over the run / max |p| over the run (0 where both stay 0)."""
    errors = {}
    for k, name in enumerate(AP_OUTPUTS):
        scale = np.max(np.abs(expected[:, k]))
        difference = np.max(np.abs(actual[:, k] - expected[:, k]))
        errors[name] = float(difference / scale) if scale > 0 else float(difference)
    return errors


@pytest.mark.parametrize("case", sorted(AUTOPILOT_CASES))
def test_autopilot_equals_flexvehicle_autopilot_step_for_step(case):
    parameters, amplitude, steps, count = AUTOPILOT_CASES[case]
    outer = case.startswith("outer")
    inputs = input_sequence(np.random.default_rng(len(case)), amplitude, count, outer)
    actual = run_c_autopilot(parameters, inputs, steps)
    expected, params = run_python_autopilot(parameters, inputs, steps)
    errors = channel_errors(actual, expected)
    exact = int(np.sum(np.all(actual == expected, axis=1)))
    print(f"autopilot {case}: {len(inputs)} steps, {exact} bit-identical, max relative error "
          + ", ".join(f"{name} {value:.2g}" for name, value in errors.items()))
    assert max(errors.values()) <= RTOL, errors
    # the held commands come from the notch, the attitude integrators and the gains alone (not the
    # actuator): the same operations, the same bits
    np.testing.assert_array_equal(actual[:, 3:], expected[:, 3:])
    if outer:  # the outer loop acted: the commands differ from the rate law's alone
        rate_only, _ = run_python_autopilot({k: v for k, v in parameters.items() if not k.startswith("attitude_g")},
                                            inputs, steps)
        assert np.max(np.abs(expected[:, 3] - rate_only[:, 3])) > 1e-3 * np.max(np.abs(expected[:, 3]))
    if case in ("limits_substeps", "no_notch_limits", "outer_limits"):  # the position limit was reached and held
        assert np.max(np.abs(expected[:, :3])) == params.fin_limit_rad
        assert np.max(np.abs(actual[:, :3])) == params.fin_limit_rad


def test_autopilot_samples_at_multiples_of_the_period_and_holds():
    """A gyro step at t = 0 with sample_period 2 ms and 0.5 ms communication steps: the command
    changes at the step that starts at 0 and at no other; a new gyro value set at 1 ms is read
    by the sample at 2 ms, not earlier."""
    with c_model(AP_CLASS, {"sample_period": 2e-3, "rate_gain": 0.1}) as model:
        commands = []
        t = 0.0
        for k in range(12):
            model.set("imu_q", 1.0 if k < 2 else 3.0)
            model.do_step(t, 5e-4)
            commands.append(model.get("fin_pitch_command"))
            t = (k + 1) * 5e-4
    assert commands[:4] == [0.1] * 4  # sampled at 0, held to 2 ms
    assert commands[4:8] == [0.1 * 3.0] * 4  # the value set at 1 ms, sampled at 2 ms
    assert commands[8:] == [0.1 * 3.0] * 4


@pytest.mark.parametrize("name, value", [
    ("rate_gain", -0.1), ("roll_gain", math.nan), ("sample_period", 0.0), ("sample_period", -1e-3),
    ("sample_period", 9.99e-07), ("sample_period", 1e-300),  # limits.MIN_SAMPLE_PERIOD_S = 1e-6
    ("notch_frequency", 500.0), ("notch_frequency", 812.5), ("notch_frequency", -1.0),
    ("notch_zero_damping", -0.1), ("notch_pole_damping", 0.0), ("actuator_frequency", math.inf),
    ("actuator_damping", 0.0), ("fin_limit", -0.2), ("fin_rate_limit", 0.0),
    ("schedule_pressure_1", -1.0), ("schedule_pressure_3", math.nan), ("schedule_pressure_4", 5.0),
    ("attitude_gain_2", -0.5), ("attitude_gain_4", math.inf), ("attitude_washout", -2.0),
    ("attitude_washout", math.nan),
])
def test_autopilot_invalid_parameters_are_errors_named_as_python_names_them(name, value):
    if name == "schedule_pressure_4":  # below the breakpoint before it: not non-decreasing
        reference = python_slave(PythonAutopilot, {"schedule_pressure_3": 10.0, name: value})
        expected = python_messages(reference)
        assert expected[-1] == ("invalid parameter: schedule_pressure_1..4 = (0.0, 0.0, 10.0, 5.0) "
                                "must be non-decreasing")
        with c_model(AP_CLASS, {"schedule_pressure_3": 10.0, name: value}) as model:
            assert model.exit_status == 3 and model.last_message() == expected[-1]
        return
    reference = python_slave(PythonAutopilot, {name: value})
    expected = python_messages(reference)
    assert expected and expected[-1].startswith("invalid parameter: ")
    with c_model(AP_CLASS, {name: value}) as model:
        assert model.exit_status == 3
        assert model.messages[-1][:2] == ("Error", "logStatusError")
        assert model.last_message() == expected[-1]
        assert f"{name} = {value!r}" in model.last_message()
        assert all(math.isnan(model.get(output)) for output in AP_OUTPUTS)
        assert model.do_step(0.0, 1e-3) == 3 and model.last_message() == expected[-1]


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("gyro", AP_INPUTS)
def test_autopilot_non_finite_input_is_discarded_and_changes_nothing(gyro, value):
    reference = python_slave(PythonAutopilot)
    with c_model(AP_CLASS) as model:
        for step in range(5):
            model.set("imu_q", 0.3)
            model.do_step(step * 1e-3, 1e-3)
        before = model.save_state()
        assert model.set(gyro, value) == 2
        assert model.messages[-1][:2] == ("Discard", "logStatusDiscard")
        assert f"input {gyro} = {value!r}" in model.last_message()
        set_python(reference, gyro, value)
        reference.do_step(5e-3, 1e-3)
        assert model.do_step(5e-3, 1e-3) == 2
        assert model.last_message() == python_messages(reference)[-1]
        after = model.save_state()
        # only the input itself changed in the block
        assert len(after) == len(before) and after != before
        assert model.set(gyro, 0.0) == 0 and model.set("imu_q", 0.3) == 0
        assert model.save_state() == before
        assert model.do_step(5e-3, 1e-3) == 0


@pytest.mark.parametrize("period, step", [(1e-3, 1000.0006), (1e-3, 1e300), (1e-6, 1.1), (2e-3, 5e6)])
def test_autopilot_do_step_of_more_than_1e6_samples_is_discarded_as_python_does(period, step):
    """limits.MAX_SAMPLES_PER_STEP: a doStep that would take more than 1e6 samples is refused at
    once (it ran for ever at 1e300 s) in the Python and the C Autopilot alike; the state stays."""
    reference = python_slave(PythonAutopilot, {"sample_period": period})
    with c_model(AP_CLASS, {"sample_period": period}) as model:
        assert model.exit_status == 0
        before = model.save_state()
        assert reference.do_step(0.0, step) is False
        assert model.do_step(0.0, step) == 2
        assert model.messages[-1] == ("Discard", "logStatusDiscard", python_messages(reference)[-1])
        assert model.last_message() == (f"doStep at t = 0.0 s rejected: an interval of {step!r} s would take "
                                        f"more than 1000000 samples of sample_period = {period!r} s; use shorter "
                                        "intervals or a longer sample period")
        assert model.save_state() == before
        assert model.do_step(0.0, 1e5 * period) == 0  # 1e5 samples: flown


def test_fixed_parameters_set_after_initialization_are_ignored_with_a_warning():
    for symbol, cls, name, value in ((AP_CLASS, PythonAutopilot, "rate_gain", 0.3),
                                     (TA_CLASS, PythonThrustAtmosphere, "thrust_scale", 2.0),
                                     (TA_CLASS, PythonThrustAtmosphere, "thrust_curve_file", "x.csv")):
        reference = python_slave(cls)
        set_python(reference, name, value)
        with c_model(symbol) as model:
            before = model.get(name)
            assert model.set(name, value) == 1
            assert model.messages[-1][:2] == ("Warning", "logStatusWarning")
            assert model.last_message() == python_messages(reference)[-1]
            assert model.get(name) == before


# ============================================================================ FMU state
def _bits(values):
    return struct.pack(f"{len(values)}d", *values)


def _run_ta(model, start_step, altitudes, dt=1e-3):
    rows = []
    for k, altitude in enumerate(altitudes, start=start_step):
        model.set("altitude", float(altitude))
        rows.append(_bits([model.get(name) for name in TA_OUTPUTS]) + bytes([model.get("motor_on")]))
        assert model.do_step(k * dt, dt) == 0
    rows.append(_bits([model.get(name) for name in TA_OUTPUTS]))
    return rows


def _run_ap(model, start_step, gyro, dt=1e-3):
    rows = []
    for k, values in enumerate(gyro, start=start_step):
        for name, value in zip(AP_INPUTS, values):
            model.set(name, float(value))
        assert model.do_step(k * dt, dt) == 0
        rows.append(_bits([model.get(name) for name in AP_OUTPUTS]))
    return rows


def test_thrust_atmosphere_state_restores_bit_for_bit_also_in_a_new_instance(motor_files):
    altitudes = np.random.default_rng(5).uniform(0.0, 30000.0, 1600)
    parameters = {"thrust_curve_file": str(motor_files["eng"]), "thrust_scale": 1.3, "ignition_time": 0.1,
                  "temperature_offset": -12.0}
    with c_model(TA_CLASS, parameters) as model, c_model(TA_CLASS) as other:
        _run_ta(model, 0, altitudes[:400])
        saved = model.save_state()
        first = _run_ta(model, 400, altitudes[400:])
        assert model.restore_state(saved) == 0
        assert _run_ta(model, 400, altitudes[400:]) == first
        # a fresh instance (vehicle A's motor) takes the block and reads the curve file again
        assert other.restore_state(saved) == 0
        assert other.get("thrust_curve_file") == str(motor_files["eng"])
        assert _run_ta(other, 400, altitudes[400:]) == first
        # and back to vehicle A with the block of a fresh instance
        with ModelInstance(TA_CLASS) as fresh:
            assert model.restore_state(fresh.save_state()) == 0
            assert model.get("thrust") == 90e3
        # a curve file changed since the state was saved: the block is refused, with a message
        motor_files["eng"].write_text(ENG_TEXT.replace("100.0", "101.0"), encoding="utf-8")
        with ModelInstance(TA_CLASS) as third:
            assert third.restore_state(saved) == 3
            assert "has changed since the state was saved" in third.last_message()
            assert math.isnan(third.get("thrust"))


@pytest.mark.parametrize("outer", [False, True])
def test_autopilot_state_restores_bit_for_bit_also_in_a_new_instance(outer):
    gyro = input_sequence(np.random.default_rng(9), 3.0, 900, outer)
    parameters = {"notch_frequency": 55.0, "roll_gain": 0.03, "fin_rate_limit": 3.0}
    if outer:  # the attitude integrators and the 5 inputs are in the block too
        parameters.update(SCHEDULE, attitude_washout=0.3)
    with c_model(AP_CLASS, parameters) as model, ModelInstance(AP_CLASS) as other:
        _run_ap(model, 0, gyro[:300])
        saved = model.save_state()
        first = _run_ap(model, 300, gyro[300:])
        assert model.restore_state(saved) == 0
        assert _run_ap(model, 300, gyro[300:]) == first
        assert other.restore_state(saved) == 0
        assert other.get("notch_frequency") == 55.0
        assert other.get("attitude_washout") == (0.3 if outer else 2.0)
        assert _run_ap(other, 300, gyro[300:]) == first


# ============================================================================ beside the built Python FMUs
FMU_RUN_SNIPPET = textwrap.dedent("""
    driver = FmuDriver(ARGS["fmu"])
    status = driver.initialize(0.0, ARGS["parameters"])
    rows = []
    t = 0.0
    for k, inputs in enumerate(ARGS["inputs"]):
        for name, value in inputs.items():
            driver.set(name, value)
        before = driver.get_many(ARGS["outputs"])
        step_status = driver.do_step(t, ARGS["dt"])
        after = driver.get_many(ARGS["outputs"])
        rows.append([step_status, [before[n] for n in ARGS["outputs"]], [after[n] for n in ARGS["outputs"]]])
        t = (k + 1) * ARGS["dt"]
    driver.close()
    emit({"status": status, "rows": rows})
""")


def _c_run(symbol, parameters, inputs, outputs, dt):
    rows = []
    with c_model(symbol, parameters) as model:
        assert model.exit_status == 0, model.last_message()
        t = 0.0
        for k, values in enumerate(inputs):
            for name, value in values.items():
                model.set(name, value)
            before = [model.get(n) for n in outputs]
            status = model.do_step(t, dt)
            rows.append([status, before, [model.get(n) for n in outputs]])
            t = (k + 1) * dt
    return rows


def _compare_runs(c_rows, python_rows, outputs, label):
    assert [row[0] for row in c_rows] == [row[0] for row in python_rows]
    worst = {}
    for index, name in enumerate(outputs):
        for phase in (1, 2):
            actual = np.array([float(row[phase][index]) for row in c_rows])
            expected = np.array([float(row[phase][index]) for row in python_rows])
            scale = np.max(np.abs(expected))
            error = np.max(np.abs(actual - expected)) / scale if scale > 0 else np.max(np.abs(actual - expected))
            worst[name] = max(worst.get(name, 0.0), float(error))
    print(f"{label}: {len(c_rows)} steps beside the Python FMU, max relative error "
          + ", ".join(f"{name} {value:.2g}" for name, value in worst.items()))
    return worst


def test_thrust_atmosphere_runs_beside_the_python_fmu_with_equal_outputs(fmu_provider, motor_files):
    from fmu_support import run_snippet

    dt = 1e-3
    altitudes = np.cumsum(np.random.default_rng(11).normal(20.0, 30.0, 1800)) + 500.0
    inputs = [{"altitude": float(a)} for a in altitudes]
    parameters = {"thrust_curve_file": str(motor_files["csv"]), "thrust_scale": 1.1, "ignition_time": 0.05,
                  "temperature_offset": 8.0}
    outputs = list(TA_OUTPUTS) + ["motor_on"]
    python = run_snippet(FMU_RUN_SNIPPET, {"fmu": str(fmu_provider.path("ThrustAtmosphere")), "parameters": parameters,
                                           "inputs": inputs, "outputs": outputs, "dt": dt})
    assert python["status"] == 0
    c_rows = _c_run(TA_CLASS, parameters, inputs, outputs, dt)
    worst = _compare_runs(c_rows, python["rows"], outputs, "ThrustAtmosphere")
    assert max(worst.values()) <= RTOL
    assert any(row[2][-1] for row in c_rows) and not all(row[2][-1] for row in c_rows)  # the burn ends


@pytest.mark.parametrize("outer", [False, True])
def test_autopilot_runs_beside_the_python_fmu_with_equal_outputs(fmu_provider, outer):
    from fmu_support import run_snippet

    dt = 1e-3
    values = input_sequence(np.random.default_rng(13), 3.0, 600, outer)
    inputs = [dict(zip(AP_INPUTS if outer else GYRO, map(float, row))) for row in values]
    parameters = {"notch_frequency": 50.0, "roll_gain": 0.02, "fin_rate_limit": 4.0}
    if outer:
        parameters.update(SCHEDULE, attitude_washout=0.1)
    python = run_snippet(FMU_RUN_SNIPPET, {"fmu": str(fmu_provider.path("Autopilot")), "parameters": parameters,
                                           "inputs": inputs, "outputs": list(AP_OUTPUTS), "dt": dt})
    assert python["status"] == 0
    c_rows = _c_run(AP_CLASS, parameters, inputs, list(AP_OUTPUTS), dt)
    worst = _compare_runs(c_rows, python["rows"], list(AP_OUTPUTS), "Autopilot")
    assert max(worst.values()) <= RTOL


# ============================================================================ random thrust files
_TOKENS = ["0", "1", "0.5", "2.25", "-3", "1e3", "1_0", "_1", "1__0", ".5", "5.", "nan", "inf", "-inf", "abc",
           "1e", "0x10", " ", "  ", "\t", "\u00a0", "\u2003", ",", ",", '"', '"1"', "#", ";", ";c", "\r", "\n",
           "\r\n", "\x0b", "\x0c", "\x1c", "\x85", "\u2028", "time_s", "thrust_N", "TIME [S]", "Thrust [N]",
           "\x00", "\u00e9", "+2", "1e400", "\x1f"]


def _random_curve_file(rng, kind) -> bytes:
    lines = []
    if rng.random() < 0.8:
        lines.append(rng.choice(["time_s,thrust_N", "Time_S , Thrust_N", "t [s],force [N]", "time,force", "# c"]
                                if kind == "csv" else
                                ["M 29 124 6-10 0.06 0.12 Test", "M 29 124 6 0.06 0.12", "M x 1 2 3 4 5 ; c", ";c"]))
    t = 0.0
    for _ in range(rng.randint(0, 6)):
        if rng.random() < 0.6:
            t += rng.choice([0.1, 0.25, 0.0, -0.1, 0.5])
            separator = "," if kind == "csv" else rng.choice([" ", "\t", "  "])
            lines.append(f"{t:g}{separator}{rng.choice(['0', '10', '100.5', '3e2', '-1', '7'])}")
        else:
            lines.append("".join(rng.choice(_TOKENS) for _ in range(rng.randint(0, 5))))
    newline = rng.choice(["\n", "\r\n", "\r"])
    data = (newline.join(lines) + (newline if rng.random() < 0.7 else "")).encode()
    if rng.random() < 0.1:
        data = b"\xef\xbb\xbf" + data
    if rng.random() < 0.05:
        cut = rng.randint(0, len(data))
        data = data[:cut] + b"\xff" + data[cut:]
    return data


def test_random_thrust_files_are_read_or_refused_exactly_as_python_does(tmp_path):
    """300 files from a grammar of numbers, words, separators, quotes, comments, Unicode spaces and
    line breaks, NULs, BOMs and bad UTF-8: the same message, or the same curve."""
    import random

    rng = random.Random(2026)
    read = 0
    for case in range(300):
        kind = rng.choice(["csv", "eng"])
        path = tmp_path / f"f{case}.{kind}"
        path.write_bytes(_random_curve_file(rng, kind))
        reference = python_slave(PythonThrustAtmosphere, {"thrust_curve_file": str(path)})
        with c_model(TA_CLASS, {"thrust_curve_file": str(path)}) as model:
            assert [message for _, _, message in model.messages] == python_messages(reference), path.read_bytes()
            if not model.messages:
                read += 1
                curve = ThrustCurve.from_file(path)
                times = list(curve.time_s) + list(0.5 * (curve.time_s[1:] + curve.time_s[:-1]))
                assert [c_thrust_at(model, float(t))[0] for t in times] == [curve.thrust_n_scalar(float(t)) for t in times]
    assert read > 0


# ============================================================================ the pure C functions
from flexvehicle.runtime import parts  # noqa: E402


def test_c_us1976_equals_python_on_random_altitudes_and_offsets_and_refuses_alike():
    rng = np.random.default_rng(21)
    altitudes, offsets = rng.uniform(0.0, 86000.0, 3000), rng.uniform(-100.0, 100.0, 3000)
    actual = np.array([parts.us1976(z, d) for z, d in zip(altitudes, offsets)])
    expected = np.array([us1976(float(z), float(d)) for z, d in zip(altitudes, offsets)])
    assert relative_error(actual, expected) <= RTOL
    assert np.array_equal(actual, expected)  # the same operations: the same doubles
    for z, d in ((-1.0, 0.0), (86000.5, 0.0), (math.nan, 0.0), (100.0, 100.01), (100.0, -math.inf)):
        with pytest.raises(InputError) as python_error:
            us1976(z, d)
        with pytest.raises(InputError) as c_error:
            parts.us1976(z, d)
        assert str(c_error.value) == str(python_error.value)


def test_c_thrust_curve_one_sided_values_equal_python(motor_files):
    for curve, c_curve in ((vehicle_a_motor(thrust_scale=0.5, ignition_time_s=0.2),
                            parts.ThrustCurveC.vehicle_a(0.5, 0.2)),
                           (ThrustCurve.from_file(motor_files["eng"]).with_options(ignition_time_s=0.1),
                            parts.ThrustCurveC.from_file(motor_files["eng"], 1.0, 0.1)),
                           (ThrustCurve.from_file(motor_files["csv"]), parts.ThrustCurveC.from_file(motor_files["csv"]))):
        times = sample_times(curve, np.random.default_rng(1), 200) + [math.nan, -1.0]
        for side in (-1, 0, 1):
            assert [c_curve.thrust_n(t, side) for t in times] == [curve.thrust_n_scalar(t, side) for t in times]


def _random_autopilot_state(rng, params):
    limit, rate_limit = params.fin_limit_rad, params.fin_rate_limit_rad_s
    state = np.zeros(autopilot.STATE_SIZE)
    if params.notch_on:
        state[0:4] = rng.normal(0.0, 0.5, 4)
    state[4:7] = rng.uniform(-1.5 * limit, 1.5 * limit, 3) * rng.choice([0.01, 1.0])
    state[7:13:2] = rng.uniform(-limit, limit, 3) * rng.choice([0.01, 0.9, 1.0])
    state[8:13:2] = rng.uniform(-rate_limit, rate_limit, 3) * rng.choice([0.01, 0.5, 1.0])
    period = params.sample_period_s
    state[13] = rng.choice([0.0, 1e-15, 0.5e-9 * period, period * rng.uniform(), period])
    state[14:16] = rng.normal(0.0, rng.choice([1e-3, 0.05, 0.5]), 2) * rng.choice([0.0, 1.0])
    return state


def _random_schedule(rng):
    """Random non-decreasing breakpoints (equal pairs and a zero start among them) and gains."""
    pressures = np.sort(rng.choice([0.0, 1e4, 1e5, 3e5, 3e5, 6e5, 1e6], 4, replace=True))
    if rng.random() < 0.3:
        pressures = np.sort(rng.uniform(0.0, 1e6, 4))
    gains = rng.choice([0.0, 0.2, 1.0, 2.5], 4) * (rng.random() < 0.8)
    return tuple(float(p) for p in pressures), tuple(float(g) for g in gains)


def test_c_autopilot_step_equals_python_on_random_states_inputs_and_steps():
    """400 random states (notch, held commands, fins anywhere up to their limits and rates, any
    time to the next sample) and random gyro and step lengths (0, round-off, parts of a period,
    several periods). Error per component relative to its scale: the gyro amplitude for the notch
    states, the fin limit for commands and positions, the rate limit for rates, the period for the
    time to the sample."""
    rng = np.random.default_rng(33)
    worst, outer_steps = 0.0, 0
    for case in range(600):
        pressures, gains = _random_schedule(rng)
        params = autopilot.AutopilotParameters(
            rate_gain_s=rng.choice([0.0, 0.05, 0.3]), roll_gain_s=rng.choice([0.0, 0.02]),
            sample_period_s=rng.choice([1e-3, 2e-3, 5e-4]), notch_frequency_hz=rng.choice([0.0, 40.0, 120.0]),
            actuator_frequency_hz=rng.choice([30.0, 12.0]), actuator_damping=rng.choice([0.7, 0.4, 1.3]),
            schedule_pressure_pa=pressures, attitude_gain=gains,
            attitude_washout_s=float(rng.choice([0.0, 0.01, 0.5, 2.0])))
        state = _random_autopilot_state(rng, params)
        gyro = rng.normal(0.0, rng.choice([0.1, 3.0, 30.0]), 3)
        if rng.random() < 0.25:  # the gyro alone (dynamic pressure and injection 0)
            inputs = gyro
        else:  # a dynamic pressure anywhere on the schedule, on a breakpoint, or beyond; an injection
            qbar = float(rng.choice([rng.uniform(0.0, 1.2e6), pressures[rng.integers(4)], 0.0, 2e6]))
            injection = float(rng.choice([0.0, rng.normal(0.0, 0.02), rng.normal(0.0, 1.0)]))
            inputs = np.concatenate([gyro, [qbar, injection]])
        outer_steps += params.outer_loop_on and len(inputs) == 5
        period = params.sample_period_s
        dt = float(rng.choice([0.0, 1e-12, period / 3, period, 2.5 * period, rng.uniform(0, 4 * period)]))
        expected, expected_outputs = autopilot.step(state, inputs, params, dt)
        actual, actual_outputs = parts.autopilot_step(state, inputs, params, dt)
        gyro_scale = max(1.0, float(np.max(np.abs(gyro))))
        scale = np.array([gyro_scale] * 4 + [params.fin_limit_rad] * 3
                         + [params.fin_limit_rad, params.fin_rate_limit_rad_s] * 3 + [period]
                         + [max(1e-3, float(np.max(np.abs(expected[14:16]))))] * 2)
        error = float(np.max(np.abs(actual - expected) / np.maximum(np.abs(expected), scale)))
        worst = max(worst, error)
        assert error <= RTOL, (case, state.tolist(), list(inputs), params, dt, actual - expected)
        # the notch, the attitude integrators and the commands: the same operations, the same bits
        np.testing.assert_array_equal(actual[list(range(7)) + [14, 15]], expected[list(range(7)) + [14, 15]])
        np.testing.assert_array_equal(actual_outputs, np.concatenate([actual[7:13:2], actual[4:7]]))
    assert outer_steps > 200
    print(f"autopilot step, 600 random states ({outer_steps} with the outer loop and the 5 inputs): "
          f"max relative error {worst:.3g}")


def test_c_scheduled_attitude_gain_equals_python():
    """On and between the breakpoints, below and beyond them, equal breakpoints (the later gain
    from there on), random schedules: the same doubles."""
    rng = np.random.default_rng(8)
    schedules = [((1e5, 2e5, 2e5, 5e5), (0.1, 0.4, 1.0, 0.7)), ((0.0, 0.0, 0.0, 0.0), (0.3, 0.5, 0.9, 1.1)),
                 ((3e5,) * 4, (0.0, 0.0, 2.0, 2.0))] + [_random_schedule(rng) for _ in range(40)]
    for pressures, gains in schedules:
        params = autopilot.AutopilotParameters(schedule_pressure_pa=pressures, attitude_gain=gains)
        qbars = list(pressures) + [0.0, -1.0, 2e6, math.nextafter(pressures[1], 0.0),
                                   math.nextafter(pressures[2], math.inf)] + rng.uniform(0.0, 1.2e6, 50).tolist()
        assert [parts.scheduled_attitude_gain(params, q) for q in qbars] == \
            [autopilot.scheduled_attitude_gain(params, q) for q in qbars]


@pytest.mark.parametrize("field, value", [("rate_gain_s", -1.0), ("sample_period_s", 0.0), ("sample_period_s", 5e-7),
                                          ("notch_frequency_hz", 700.0), ("notch_pole_damping", -0.5),
                                          ("fin_rate_limit_rad_s", math.inf), ("actuator_damping", math.nan),
                                          ("schedule_pressure_pa", (0.0, -1.0, 0.0, 0.0)),
                                          ("schedule_pressure_pa", (0.0, math.inf, 0.0, 0.0)),
                                          ("schedule_pressure_pa", (1e5, 3e5, 2e5, 4.5e5)),
                                          ("attitude_gain", (0.0, 0.0, 0.0, -0.25)),
                                          ("attitude_gain", (math.nan, 0.0, 0.0, 0.0)),
                                          ("attitude_washout_s", -1e-3), ("attitude_washout_s", -math.inf)])
def test_c_autopilot_validation_messages_equal_python(field, value):
    from types import SimpleNamespace

    values = {f: getattr(autopilot.AutopilotParameters(), f) for f in autopilot.AutopilotParameters.__dataclass_fields__}
    values[field] = value
    with pytest.raises(InputError) as python_error:
        autopilot.AutopilotParameters(**values)
    with pytest.raises(InputError) as c_error:
        parts.autopilot_validate(SimpleNamespace(**values))
    assert str(c_error.value) == str(python_error.value)


@pytest.mark.skipif(not os.path.exists("/proc/kmsg"), reason="no /proc/kmsg here")
def test_a_link_to_proc_kmsg_named_like_a_curve_file_is_refused_without_blocking(tmp_path):
    """/proc/kmsg is a 'regular' file of size 0 whose reads wait for kernel messages. The C and
    flexvehicle.files keep the descriptor non-blocking while they read, so both answer at once,
    in the same words (EAGAIN: 'cannot be read without waiting', or EACCES when not root)."""
    import threading

    link = tmp_path / "motor.csv"
    link.symlink_to("/proc/kmsg")
    result = {}

    def initialize():
        reference = python_slave(PythonThrustAtmosphere, {"thrust_curve_file": str(link)})
        result["python"] = python_messages(reference)[-1]
        with c_model(TA_CLASS, {"thrust_curve_file": str(link)}) as model:
            result["status"], result["message"] = model.exit_status, model.last_message()

    worker = threading.Thread(target=initialize, daemon=True)
    worker.start()
    worker.join(timeout=20.0)
    assert not worker.is_alive(), "reading /proc/kmsg blocked"
    assert result["status"] == 3
    assert result["message"].startswith(f"invalid parameter: thrust_curve_file = {str(link)!r}: "
                                        f"thrust curve file {str(link)!r}: ")
    assert result["message"] == result["python"]
    if os.geteuid() == 0:  # root may open it: the read would wait
        assert result["message"].endswith(": cannot be read without waiting (not a plain file)")


# ============================================================================ Python's text rules in C
def test_c_repr_format_and_float_follow_python():
    """pyrepr.c: repr(float) and format(x, 'g') on 12000 random doubles (random bit patterns,
    decimals) and the edge values; float() on 3000 random numeric-looking strings. Every message
    the C logs uses them."""
    import ctypes
    import random

    from flexvehicle.runtime import library

    lib = library()
    lib.fv_repr_double.argtypes = lib.fv_format_g.argtypes = [ctypes.c_double, ctypes.c_char_p, ctypes.c_size_t]
    lib.fv_parse_float.argtypes = [ctypes.c_char_p, ctypes.c_size_t, ctypes.POINTER(ctypes.c_double)]
    buffer = ctypes.create_string_buffer(64)
    rng = random.Random(7)
    values = [struct.unpack("d", struct.pack("Q", rng.getrandbits(64)))[0] for _ in range(8000)]
    values += [round(rng.uniform(-1e4, 1e4), rng.randint(0, 7)) for _ in range(4000)]
    values += [10.0 ** k for k in range(-323, 308)] + [5e-324, 2.2250738585072014e-308, 1.7976931348623157e308,
                                                      0.1 + 0.2, 1e16, 1e15, 9.999999999999999e15, -0.0, 0.0]
    for value in values:
        lib.fv_repr_double(value, buffer, 64)
        assert buffer.value.decode() == repr(value)
        lib.fv_format_g(value, buffer, 64)
        assert math.isnan(value) or buffer.value.decode() == format(value, "g")
    pieces = ["1", "0", "9", "_", ".", "e", "E", "+", "-", "inf", "nan", "Infinity", "x", " "]
    parsed = 0
    for _ in range(3000):
        text = "".join(rng.choice(pieces) for _ in range(rng.randint(1, 7)))
        result = ctypes.c_double()
        status = lib.fv_parse_float(text.encode(), len(text.encode()), ctypes.byref(result))
        try:
            expected = float(text) if text == text.strip() else None
        except ValueError:
            expected = None
        if expected is None:
            assert status != 0 or text != text.strip(), text
        else:
            parsed += 1
            assert status == 0 and (result.value == expected or (math.isnan(expected) and math.isnan(result.value))), text
    assert parsed > 100
