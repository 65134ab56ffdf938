"""Thrust curves: constant, CSV and RASP .eng sources, options, scalar paths, errors."""

import json
import math

import numpy as np
import pytest

from flexvehicle.errors import InputError
from flexvehicle.thrust import ThrustCurve, vehicle_a_motor

ENG_TEXT = """; Aerotech-like test motor (made up for the test)
; name dia len delays prop total maker
T100 29 124 6-10-14 0.0625 0.1225 Test
0.05 120.0
0.50 100.0   ; mid burn
1.00 80.0

1.20 0.0
"""


def write(path, text):
    path.write_text(text, encoding="utf-8")
    return path


def test_vehicle_a_motor_is_90_kn_for_4_s():
    motor = vehicle_a_motor()
    t = np.array([-0.1, 0.0, 1e-9, 2.0, 3.999999, 4.0, 4.5, 100.0])
    np.testing.assert_array_equal(motor.thrust_n(t), [0, 9e4, 9e4, 9e4, 9e4, 0, 0, 0])
    np.testing.assert_array_equal(motor.motor_on(t), [False, True, True, True, True, False,
                                                      False, False])
    assert motor.total_impulse_ns == 360e3
    assert motor.burnout_time_s == 4.0


def test_constant_curve_options_scale_and_shift():
    curve = ThrustCurve.constant(1000.0, 2.0, thrust_scale=1.5, ignition_time_s=0.5)
    assert curve.thrust_n(0.49) == 0.0
    assert curve.thrust_n(0.5) == 1500.0
    assert curve.thrust_n(2.49) == 1500.0
    assert curve.thrust_n(2.5) == 0.0
    assert curve.total_impulse_ns == pytest.approx(3000.0)
    assert curve.burnout_time_s == 2.5
    assert curve.with_options(thrust_scale=0.0).motor_on(1.0) is False


def test_csv_curve_interpolates_linearly_and_is_zero_outside(tmp_path):
    path = write(tmp_path / "motor.csv",
                 "time_s,thrust_N\n# comment\n0.0,0.0\n0.1,1000\n\n1.0,1000\n1.5,0\n")
    curve = ThrustCurve.from_file(path)
    assert curve.kind == "table" and curve.source == str(path)
    t = np.array([-0.5, 0.0, 0.05, 0.1, 0.55, 1.25, 1.5, 1.6])
    np.testing.assert_allclose(curve.thrust_n(t), [0, 0, 500, 1000, 1000, 500, 0, 0])
    np.testing.assert_array_equal(curve.motor_on(t), [False, False, True, True, True, True,
                                                      False, False])
    # Trapezoid area: 0.5*0.1*1000 + 0.9*1000 + 0.5*0.5*1000.
    assert curve.total_impulse_ns == pytest.approx(50 + 900 + 250)


def test_csv_zero_after_the_last_point_even_if_nonzero(tmp_path):
    path = write(tmp_path / "m.csv", "time [s],thrust [N]\n0.2,500\n0.4,700\n")
    curve = ThrustCurve.from_csv(path)
    assert curve.thrust_n(0.1) == 0.0  # before the first point: taken literally
    assert curve.thrust_n(0.3) == pytest.approx(600.0)
    assert curve.thrust_n(0.4) == 700.0
    assert curve.thrust_n(0.400001) == 0.0


def test_eng_curve_ramps_from_zero_at_t0(tmp_path):
    curve = ThrustCurve.from_file(write(tmp_path / "T100.eng", ENG_TEXT))
    np.testing.assert_array_equal(curve.time_s, [0.0, 0.05, 0.5, 1.0, 1.2])
    np.testing.assert_array_equal(curve.curve_thrust_n, [0.0, 120.0, 100.0, 80.0, 0.0])
    assert curve.thrust_n(0.025) == pytest.approx(60.0)
    assert curve.thrust_n(0.75) == pytest.approx(90.0)
    assert curve.thrust_n(1.1) == pytest.approx(40.0)
    assert curve.thrust_n(1.3) == 0.0
    assert curve.motor_on(0.0) is False and curve.motor_on(0.01) is True
    expected = 0.5 * 0.05 * 120 + 0.45 * 110 + 0.5 * 90 + 0.5 * 0.2 * 80
    assert curve.total_impulse_ns == pytest.approx(expected)


def test_eng_point_at_t0_is_used_as_given(tmp_path):
    curve = ThrustCurve.from_eng(write(tmp_path / "a.eng", "A 18 70 0 0.01 0.02 X\n0 10\n1 0\n"))
    np.testing.assert_array_equal(curve.time_s, [0.0, 1.0])
    assert curve.thrust_n(0.0) == 10.0 and curve.motor_on(0.0) is True


def test_scale_and_ignition_apply_to_files(tmp_path):
    path = write(tmp_path / "m.csv", "time_s,thrust_N\n0,100\n1,300\n")
    base = ThrustCurve.from_file(path)
    moved = ThrustCurve.from_file(path, thrust_scale=2.0, ignition_time_s=3.0)
    t = np.linspace(-1.0, 6.0, 71)
    np.testing.assert_allclose(moved.thrust_n(t), 2.0 * base.thrust_n(t - 3.0), rtol=1e-15)
    assert moved.total_impulse_ns == pytest.approx(2.0 * base.total_impulse_ns)
    assert moved.burnout_time_s == 4.0


def test_scalar_path_matches_vector_path(tmp_path):
    curves = [vehicle_a_motor(ignition_time_s=0.25, thrust_scale=0.7),
              ThrustCurve.from_eng(write(tmp_path / "T.eng", ENG_TEXT), ignition_time_s=-0.1)]
    t = np.concatenate([np.linspace(-1.0, 6.0, 1401), [0.0, 0.05, 1.2, 4.25]])
    for curve in curves:
        vector = curve.thrust_n(t)
        scalar = np.array([curve.thrust_n_scalar(float(x)) for x in t])
        np.testing.assert_array_equal(vector, scalar)
        np.testing.assert_array_equal(curve.motor_on(t),
                                      [curve.motor_on_scalar(float(x)) for x in t])
        assert type(curve.thrust_n(1.0)) is float and type(curve.motor_on(1.0)) is bool
    assert curves[0].thrust_n_scalar(math.nan) == 0.0


def test_from_spec_constant_and_file(tmp_path):
    constant = ThrustCurve.from_spec({"kind": "constant", "thrust_n": 90e3, "burn_time_s": 4.0})
    reference = vehicle_a_motor().to_dict()
    assert {k: v for k, v in constant.to_dict().items() if k != "source"} == {
        k: v for k, v in reference.items() if k != "source"}
    assert constant.thrust_n(3.9) == 9e4 and constant.thrust_n(4.0) == 0.0
    write(tmp_path / "motor.eng", ENG_TEXT)
    spec = json.loads('{"kind": "file", "path": "motor.eng", "thrust_scale": 3, '
                      '"ignition_time_s": 1.0}')
    curve = ThrustCurve.from_spec(spec, base_dir=tmp_path)
    assert curve.thrust_n(1.75) == pytest.approx(3 * 90.0)
    absolute = ThrustCurve.from_spec({"kind": "file", "path": str(tmp_path / "motor.eng")})
    assert absolute.thrust_n(0.75) == pytest.approx(90.0)


@pytest.mark.parametrize("spec, match", [
    ({"kind": "rocket"}, "motor.kind"),
    ({"thrust_n": 1.0}, "motor.kind"),
    ({"kind": "constant", "thrust_n": 1.0}, "motor.burn_time_s is missing"),
    ({"kind": "constant", "thrust_n": 1.0, "burn_time_s": 1.0, "burn_time": 2.0},
     "motor.burn_time: unknown key"),
    ({"kind": "constant", "thrust_n": -5.0, "burn_time_s": 1.0}, "thrust_n = -5.0"),
    ({"kind": "constant", "thrust_n": 5.0, "burn_time_s": 0.0}, "burn_time_s = 0.0"),
    ({"kind": "constant", "thrust_n": "lots", "burn_time_s": 1.0}, "thrust_n = 'lots'"),
    ({"kind": "constant", "thrust_n": 5.0, "burn_time_s": 1.0, "thrust_scale": -1},
     "thrust_scale = -1.0"),
    ({"kind": "constant", "thrust_n": 5.0, "burn_time_s": 1.0, "ignition_time_s": math.nan},
     "ignition_time_s = nan"),
    ({"kind": "file"}, "motor.path is missing"),
    ({"kind": "file", "path": ""}, "motor.path"),
    ({"kind": "file", "path": "missing.csv"}, "missing.csv' does not exist"),
    ({"kind": "file", "path": "motor.txt"}, "unknown suffix '.txt'"),
    ("constant", "must be an object"),
])
def test_from_spec_errors(tmp_path, spec, match):
    with pytest.raises(InputError, match=match):
        ThrustCurve.from_spec(spec, base_dir=tmp_path)


@pytest.mark.parametrize("text, match", [
    ("", "no header"),
    ("time,force\n0,1\n1,0\n", "line 1: the header must be 'time_s,thrust_N'"),
    ("time_s,thrust_N\n0,1\n", "at least 2 points, got 1"),
    ("time_s,thrust_N\n0,1\n1,abc\n", "line 3: thrust 'abc' is not a number"),
    ("time_s,thrust_N\n0,1\n1\n", "line 3: 1 cells, expected 2"),
    ("time_s,thrust_N\n0,1\n0.5,2,3\n", "line 3: 3 cells"),
    ("time_s,thrust_N\n0,1\n1,-2\n", "line 3: thrust = -2.0 N must be finite and >= 0"),
    ("time_s,thrust_N\n0,1\n1,2\n1,3\n", "line 4: time = 1.0 s does not increase"),
    ("time_s,thrust_N\n0,1\n1,nan\n", "line 3: thrust = nan N"),
    ("time_s,thrust_N\n-1,1\n1,2\n", "line 2: time = -1.0 s"),
])
def test_malformed_csv_files(tmp_path, text, match):
    path = write(tmp_path / "bad.csv", text)
    with pytest.raises(InputError, match=match) as error:
        ThrustCurve.from_file(path)
    message = str(error.value)
    assert str(path) in message and "\n" not in message


@pytest.mark.parametrize("text, match", [
    ("; only comments\n", "no RASP header"),
    ("M 1 2 0 0.1\n0.1 5\n", "line 1: RASP header has 5 fields, expected 7"),
    ("M wide 2 0 0.1 0.2 X\n0.1 5\n", "line 1: header diameter_mm = a string of 4 characters is not a number"),
    ("M 1 2 0 0.1 0.2 X\n", "no data points"),
    ("M 1 2 0 0.1 0.2 X\n0.1 5\n0.2\n", "line 3: 1 fields, expected 2"),
    ("; c\nM 1 2 0 0.1 0.2 X\n0.1 5\n0.05 4\n", "line 4: time = 0.05 s does not increase"),
    ("M 1 2 0 0.1 0.2 X\n0.1 five\n", "line 2: thrust 'five' is not a number"),
    ("M 1 2 0 0.1 0.2 X\n0 5\n", "at least 2 points, got 1"),
])
def test_malformed_eng_files(tmp_path, text, match):
    path = write(tmp_path / "bad.eng", text)
    with pytest.raises(InputError, match=match) as error:
        ThrustCurve.from_file(path)
    assert str(path) in str(error.value) and "\n" not in str(error.value)


def test_missing_and_unreadable_files(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        ThrustCurve.from_file(tmp_path / "nope.eng")
    (tmp_path / "dir.csv").mkdir()
    with pytest.raises(InputError, match="is a folder"):
        ThrustCurve.from_file(tmp_path / "dir.csv")
    (tmp_path / "binary.csv").write_bytes(b"\xff\xfe\x00garbage")
    with pytest.raises(InputError, match="cannot be read"):
        ThrustCurve.from_file(tmp_path / "binary.csv")


def test_table_validation():
    with pytest.raises(InputError, match="does not increase"):
        ThrustCurve.from_table([0.0, 1.0, 1.0], [1.0, 2.0, 3.0])
    with pytest.raises(InputError, match="same length"):
        ThrustCurve.from_table([0.0, 1.0], [1.0])
    with pytest.raises(InputError, match="finite"):
        ThrustCurve.from_table([0.0, math.inf], [1.0, 1.0])
    with pytest.raises(InputError, match="thrust_n = -1.0"):
        ThrustCurve.from_table([0.0, 1.0], [1.0, -1.0])


def test_dict_round_trip_is_json_and_exact(tmp_path):
    curve = ThrustCurve.from_eng(write(tmp_path / "T.eng", ENG_TEXT), thrust_scale=1 / 3,
                                 ignition_time_s=0.1)
    data = json.loads(json.dumps(curve.to_dict()))
    again = ThrustCurve.from_dict(data)
    assert again == curve
    t = np.linspace(0.0, 2.0, 201)
    np.testing.assert_array_equal(again.thrust_n(t), curve.thrust_n(t))
    with pytest.raises(InputError, match="missing 'kind'"):
        ThrustCurve.from_dict({"time_s": [0, 1]})


def test_curves_are_immutable():
    motor = vehicle_a_motor()
    with pytest.raises(AttributeError):
        motor.thrust_scale = 2.0
    with pytest.raises(ValueError):
        motor.time_s[0] = 1.0
