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
    ("ignition_time", math.inf), ("ignition_time", -math.inf), ("ignition_time", math.nan),
])
def test_bad_thrust_options_are_named_as_python_names_them(parameter, value):
    reference = python_slave(PythonThrustAtmosphere, {parameter: value})
    with c_model(TA_CLASS, {parameter: value}) as model:
        assert model.exit_status == 3
        assert model.last_message() == python_messages(reference)[-1]
        assert model.last_message().startswith(f"invalid parameter: {parameter} = {value!r}")
