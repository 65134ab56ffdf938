"""Tests of flexvehicle.vehicle: the vehicle A data, lift-part shapes, loading and validation."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
from scipy.integrate import quad

from flexvehicle.errors import InputError
from flexvehicle.vehicle import LiftPart, Vehicle, load_vehicle, vehicle_a, vehicle_from_dict

EI0_N_M2 = 5.72e7


def vehicle_a_dict() -> dict:
    return vehicle_a().to_dict()


# ---------------------------------------------------------------------------------------------
# Vehicle A (SPEC section 6)
# ---------------------------------------------------------------------------------------------


def test_vehicle_a_geometry_and_stations():
    vehicle = vehicle_a()
    assert isinstance(vehicle, Vehicle)
    assert vehicle.length_m == 10.0 and vehicle.diameter_m == 0.5
    assert vehicle.reference_area_m2 == pytest.approx(0.19635, rel=1e-4)
    assert (vehicle.fin_station_m, vehicle.nozzle_station_m, vehicle.axial_force_station_m) == (9.7, 10.0, 0.0)
    assert vehicle.roll_damping_clp == -8.0
    assert vehicle.bending_damping_ratio == vehicle.torsion_damping_ratio == 0.02
    assert vehicle.motor == {"kind": "constant", "thrust_n": 90000.0, "burn_time_s": 4.0}
    assert vehicle.aero_model_file is None
    assert vehicle.source_path.endswith("vehicle_a.json")
    assert vehicle_a() is vehicle  # cached


def test_vehicle_a_distributed_properties():
    vehicle = vehicle_a()
    stations = np.array([0.0, 0.7, 1.49, 2.0, 3.99, 4.01, 9.0, 9.5, 10.0])
    mass = np.array([80, 80, 80, 100, 100, 120, 120, 135, 135], dtype=float)
    ei_factor = np.array([0.35, 0.35, 0.35, 1, 1, 1, 1, 0.8, 0.8])
    np.testing.assert_allclose(vehicle.mass_per_length(stations), mass)
    np.testing.assert_allclose(vehicle.bending_stiffness(stations), ei_factor * EI0_N_M2, rtol=1e-12)
    np.testing.assert_allclose(vehicle.torsional_stiffness(stations), 0.754 * ei_factor * EI0_N_M2, rtol=1e-12)
    np.testing.assert_allclose(vehicle.torsional_inertia(stations), mass * 0.25**2 / 2, rtol=1e-12)


def test_vehicle_a_lift_parts_and_breakpoints():
    vehicle = vehicle_a()
    nose, fins = vehicle.lift_parts
    assert (nose.shape, nose.start_m, nose.end_m, nose.fixed_fraction) == ("ramp_up", 0.0, 1.5, None)
    assert (fins.shape, fins.start_m, fins.end_m, fins.fixed_fraction) == ("uniform", 9.4, 10.0, None)
    assert nose.centroid_m == pytest.approx(1.0)
    assert fins.centroid_m == pytest.approx(9.7)
    assert vehicle.free_lift_parts == (nose, fins)
    np.testing.assert_allclose(vehicle.breakpoints(), [0.0, 1.5, 4.0, 9.4, 9.7, 10.0])


@pytest.mark.parametrize("shape, centroid_fraction", [("ramp_up", 2 / 3), ("ramp_down", 1 / 3), ("uniform", 0.5)])
def test_lift_shapes_have_unit_integral_and_stated_centroid(shape, centroid_fraction):
    part = LiftPart("p", shape, 2.0, 5.0)
    integral = quad(lambda s: float(part.density(s)), 2.0, 5.0)[0]
    first_moment = quad(lambda s: s * float(part.density(s)), 2.0, 5.0)[0]
    assert integral == pytest.approx(1.0, rel=1e-12)
    assert first_moment == pytest.approx(2.0 + 3.0 * centroid_fraction, rel=1e-12)
    assert part.centroid_m == pytest.approx(first_moment, rel=1e-12)
    np.testing.assert_array_equal(part.density([0.0, 1.999, 5.001, 9.0]), 0.0)


def test_ramp_up_is_the_papers_nose_shape():
    nose = vehicle_a().lift_parts[0]
    s = np.linspace(0.0, 1.5, 7)
    np.testing.assert_allclose(nose.density(s), 2.0 * s / 1.5**2)


# ---------------------------------------------------------------------------------------------
# Round trips, files and paths
# ---------------------------------------------------------------------------------------------


def test_to_dict_round_trips_and_is_json():
    vehicle = vehicle_a()
    data = json.loads(json.dumps(vehicle.to_dict()))
    again = vehicle_from_dict(data)
    assert again == vehicle
    assert hash(again) == hash(vehicle)
    assert again.source_path is None


def test_load_vehicle_round_trip_through_a_file(tmp_path):
    path = tmp_path / "copy.json"
    path.write_text(json.dumps(vehicle_a().to_dict()))
    loaded = load_vehicle(path)
    assert loaded == vehicle_a()
    assert loaded.source_path == str(path.resolve())


def test_tabulated_stations_interpolate_linearly():
    data = vehicle_a_dict()
    data["properties"] = {
        "kind": "stations",
        "station_m": [0.0, 4.0, 10.0],
        "mass_per_length_kg_per_m": [80.0, 120.0, 60.0],
        "bending_stiffness_n_m2": [1e7, 5e7, 2e7],
        "torsional_stiffness_n_m2": [1e7, 4e7, 2e7],
        "torsional_inertia_kg_m": [2.0, 4.0, 3.0],
    }
    vehicle = vehicle_from_dict(data)
    np.testing.assert_allclose(vehicle.mass_per_length([0.0, 2.0, 4.0, 7.0, 10.0]), [80, 100, 120, 90, 60])
    np.testing.assert_allclose(vehicle.bending_stiffness([1.0, 7.0]), [2e7, 3.5e7])
    np.testing.assert_allclose(vehicle.torsional_inertia([5.0]), [4.0 - 1.0 / 6.0])
    np.testing.assert_allclose(vehicle.breakpoints(), [0.0, 1.5, 4.0, 9.4, 9.7, 10.0])
    assert vehicle_from_dict(vehicle.to_dict()) == vehicle


def test_motor_file_and_aero_model_paths_resolve_relative_to_the_vehicle_file(tmp_path):
    (tmp_path / "motors").mkdir()
    motor = tmp_path / "motors" / "m.eng"
    motor.write_text("; test motor\n")
    aero = tmp_path / "aero.json"
    aero.write_text("{}")
    data = vehicle_a_dict()
    data["motor"] = {"kind": "file", "path": "motors/m.eng"}
    data["aero_model_file"] = "aero.json"
    path = tmp_path / "vehicle.json"
    path.write_text(json.dumps(data))
    vehicle = load_vehicle(path)
    assert vehicle.motor == {"kind": "file", "path": str(motor.resolve())}
    assert vehicle.aero_model_file == str(aero.resolve())
    # resolved paths survive a round trip from anywhere
    assert vehicle_from_dict(vehicle.to_dict(), base_dir="/") == vehicle
    # vehicle_from_dict resolves against base_dir
    assert vehicle_from_dict(data, base_dir=tmp_path).aero_model_file == str(aero.resolve())


def test_load_vehicle_reports_missing_file_and_bad_json(tmp_path):
    with pytest.raises(InputError, match="not found"):
        load_vehicle(tmp_path / "absent.json")
    bad = tmp_path / "bad.json"
    bad.write_text('{"name": "x",\n "length_m": }')
    with pytest.raises(InputError, match=r"not valid JSON.*line 2"):
        load_vehicle(bad)


def test_errors_from_a_file_name_the_file(tmp_path):
    data = vehicle_a_dict()
    data["length_m"] = -1.0
    path = tmp_path / "v.json"
    path.write_text(json.dumps(data))
    with pytest.raises(InputError) as info:
        load_vehicle(path)
    message = str(info.value)
    assert "v.json" in message and "length_m" in message and "-1.0" in message
    assert "\n" not in message


# ---------------------------------------------------------------------------------------------
# Validation: every error names the field and the value
# ---------------------------------------------------------------------------------------------


def _set(path, value):
    def mutate(data):
        target = data
        for key in path[:-1]:
            target = target[key]
        target[path[-1]] = value

    return mutate


def _delete(path):
    def mutate(data):
        target = data
        for key in path[:-1]:
            target = target[key]
        del target[path[-1]]

    return mutate


SEG = ("properties", "segments")

INVALID = [
    # (mutation, substrings the message must contain)
    (_set(("length_m",), 0.0), ["length_m", "0.0", "positive"]),
    (_set(("diameter_m",), -0.5), ["diameter_m", "-0.5", "positive"]),
    (_set(("length_m",), "ten"), ["length_m", '"ten"', "number"]),
    (_set(("length_m",), True), ["length_m", "true", "number"]),
    (_set(("diameter_m",), float("nan")), ["diameter_m", "nan", "finite"]),
    (_set(("name",), ""), ["name", "empty"]),
    (_set(("name",), 3), ["name", "3", "string"]),
    (_set(("colour",), "red"), ["colour", "a string of 3 characters", "unknown key"]),  # not yet a vehicle file
    (_delete(("fin_station_m",)), ["fin_station_m", "missing"]),
    (_set(SEG + (1, "mass_per_length_kg_per_m"), -100.0), ["segments[1].mass_per_length_kg_per_m", "-100.0", "positive"]),
    (_set(SEG + (0, "bending_stiffness_n_m2"), 0.0), ["segments[0].bending_stiffness_n_m2", "0.0", "positive"]),
    (_set(SEG + (2, "torsional_stiffness_n_m2"), -1.0), ["segments[2].torsional_stiffness_n_m2", "-1.0", "positive"]),
    (_set(SEG + (3, "torsional_inertia_kg_m"), 0), ["segments[3].torsional_inertia_kg_m", "0", "positive"]),
    (_set(SEG + (0, "thickness"), 1.0), ["segments[0].thickness", "unknown key"]),
    (_delete(SEG + (0, "torsional_inertia_kg_m")), ["segments[0].torsional_inertia_kg_m", "missing"]),
    (_set(SEG + (2, "start_m"), 4.5), ["segments[2].start_m", "4.5", "gap"]),
    (_set(SEG + (2, "start_m"), 3.5), ["segments[2].start_m", "3.5", "overlaps"]),
    (_set(SEG + (0, "start_m"), 0.5), ["segments[0].start_m", "0.5", "nose"]),
    (_set(SEG + (3, "end_m"), 9.9), ["segments[3].end_m", "9.9", "cover the length"]),
    (_set(SEG + (3, "end_m"), 10.5), ["segments[3].end_m", "10.5", "outside [0, 10]"]),
    (_set(SEG + (1, "end_m"), 1.5), ["segments[1].end_m", "1.5", "greater than start_m"]),
    (_set(SEG, []), ["properties.segments", "[]", "non-empty"]),
    (_set(("properties", "kind"), "spline"), ["properties.kind", "spline", "segments"]),
    (_set(("fin_station_m",), 10.2), ["fin_station_m", "10.2", "outside [0, 10]"]),
    (_set(("nozzle_station_m",), -0.1), ["nozzle_station_m", "-0.1", "outside"]),
    (_set(("axial_force_station_m",), 11.0), ["axial_force_station_m", "11.0", "outside"]),
    (_set(("lift_parts", 0, "end_m"), 12.0), ["lift_parts[0].end_m", "12.0", "outside"]),
    (_set(("lift_parts", 0, "start_m"), 2.0), ["lift_parts[0].end_m", "1.5", "greater than start_m"]),
    (_set(("lift_parts", 1, "shape"), "triangle"), ["lift_parts[1].shape", "triangle", "ramp_up"]),
    (_set(("lift_parts", 1, "name"), "nose"), ["lift_parts[1].name", "nose", "duplicate"]),
    (_set(("lift_parts", 1, "fixed_fraction"), 0.6), ["lift_parts", "nose", "exactly two"]),
    (_set(("lift_parts", 1, "fixed_fraction"), "half"), ["lift_parts[1].fixed_fraction", "half", "number"]),
    (_set(("lift_parts", 0, "area"), 1.0), ["lift_parts[0].area", "unknown key"]),
    (_set(("lift_parts",), []), ["lift_parts", "[]", "non-empty"]),
    (_set(("roll_damping_clp",), 2.0), ["roll_damping_clp", "2.0", "<= 0"]),
    (_set(("bending_damping_ratio",), 1.5), ["bending_damping_ratio", "1.5", "[0, 1)"]),
    (_set(("torsion_damping_ratio",), -0.01), ["torsion_damping_ratio", "-0.01", "[0, 1)"]),
    (_set(("motor",), {"kind": "solid"}), ["motor.kind", "solid", "constant"]),
    (_set(("motor",), {"thrust_n": 1.0}), ["motor.kind", "missing"]),
    (_set(("motor", "thrust_n"), -5.0), ["motor.thrust_n", "-5.0", ">= 0"]),
    (_set(("motor", "burn_time_s"), 0.0), ["motor.burn_time_s", "0.0", "positive"]),
    (_set(("motor", "isp_s"), 250.0), ["motor.isp_s", "250.0", "unknown key"]),
    (_set(("motor",), {"kind": "file", "path": "no_such_motor.eng"}), ["motor.path", "no_such_motor.eng", "not found"]),
    (_set(("motor",), {"kind": "file", "path": "motor.txt"}), ["motor.path", "motor.txt", ".eng"]),
    (_set(("motor",), "90 kN"), ["motor", "90 kN", "object"]),
    (_set(("aero_model_file",), "missing_model.json"), ["aero_model_file", "missing_model.json", "not found"]),
    (_set(("aero_model_file",), 7), ["aero_model_file", "7", "string"]),
]


@pytest.mark.parametrize("mutate, expected", INVALID)
def test_validation_names_field_and_value(mutate, expected, tmp_path):
    data = copy.deepcopy(vehicle_a_dict())
    mutate(data)
    with pytest.raises(InputError) as info:
        vehicle_from_dict(data, base_dir=tmp_path)
    message = str(info.value)
    for text in expected:
        assert text in message, f"{text!r} not in {message!r}"
    assert "\n" not in message


def test_two_free_parts_with_the_same_centroid_are_rejected():
    data = vehicle_a_dict()
    data["lift_parts"] = [
        {"name": "a", "shape": "uniform", "start_m": 2.0, "end_m": 4.0},
        {"name": "b", "shape": "uniform", "start_m": 1.0, "end_m": 5.0},
    ]
    with pytest.raises(InputError, match=r"lift_parts.*\"a\", \"b\".*same centroid"):
        vehicle_from_dict(data)


def test_more_parts_with_fixed_fractions_are_accepted():
    data = vehicle_a_dict()
    data["lift_parts"].append(
        {"name": "canard", "shape": "ramp_down", "start_m": 3.0, "end_m": 3.5, "fixed_fraction": 0.05}
    )
    vehicle = vehicle_from_dict(data)
    assert [part.name for part in vehicle.free_lift_parts] == ["nose", "fins"]
    assert vehicle.lift_parts[2].fixed_fraction == 0.05
    assert vehicle.lift_parts[2].centroid_m == pytest.approx(3.0 + 0.5 / 3)
    assert 3.0 in vehicle.breakpoints() and 3.5 in vehicle.breakpoints()


@pytest.mark.parametrize(
    "mutate, expected",
    [
        (_set(("properties", "station_m"), [0.0, 5.0, 4.0]), ["station_m[2]", "4.0", "increasing"]),
        (_set(("properties", "station_m"), [0.0, 5.0, 9.0]), ["station_m[2]", "9.0", "end at length_m"]),
        (_set(("properties", "station_m"), [1.0, 5.0, 10.0]), ["station_m[0]", "1.0", "nose"]),
        (_set(("properties", "station_m"), [0.0]), ["properties.station_m", "[0.0]", "at least 2"]),
        (_set(("properties", "mass_per_length_kg_per_m"), [1.0, 2.0]), ["mass_per_length_kg_per_m", "3 values"]),
        (_set(("properties", "bending_stiffness_n_m2"), [1.0, -2.0, 3.0]), ["bending_stiffness_n_m2[1]", "-2.0", "positive"]),
        (_set(("properties", "segments"), []), ["properties.segments", "unknown key"]),
    ],
)
def test_tabulated_station_validation(mutate, expected):
    data = vehicle_a_dict()
    data["properties"] = {
        "kind": "stations",
        "station_m": [0.0, 5.0, 10.0],
        "mass_per_length_kg_per_m": [100.0, 100.0, 100.0],
        "bending_stiffness_n_m2": [5e7, 5e7, 5e7],
        "torsional_stiffness_n_m2": [4e7, 4e7, 4e7],
        "torsional_inertia_kg_m": [3.0, 3.0, 3.0],
    }
    mutate(data)
    with pytest.raises(InputError) as info:
        vehicle_from_dict(data)
    for text in expected:
        assert text in str(info.value), f"{text!r} not in {str(info.value)!r}"


def test_input_error_is_a_value_error_and_top_level_must_be_an_object():
    with pytest.raises(ValueError, match="must be a JSON object"):
        vehicle_from_dict([1, 2, 3])
    assert math.isclose(vehicle_a().reference_area_m2, math.pi * 0.25 / 4)
