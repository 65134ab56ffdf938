"""The C internal loads (native/runtime/vehicle_loads.c) against flexvehicle.loads (SPEC section 12).

The C code evaluates the force-summation loads from the exported data (runtime_data.load_records
and the modes); these tests tie it to :class:`flexvehicle.loads.LoadModel`: on random states,
inputs and stations (nodes, the ends and points inside elements) every component agrees to
1e-12 of its largest value along the body, for vehicle A and its options (a misaligned thrust
and a lateral CG offset included) and for a vehicle with point lift parts and the nozzle inside the body; the C loads vanish at the free ends themselves;
a bad station or a data file without the load records is a one-line error.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

from flexvehicle import dynamics, loads, runtime_data
from flexvehicle.aero import vehicle_a_model
from flexvehicle.errors import InputError
from flexvehicle.vehicle import vehicle_a, vehicle_from_dict

runtime = pytest.importorskip("flexvehicle.runtime.vehicle")
try:
    runtime._functions()
except Exception as error:  # no C compiler: the whole module is skipped with the reason
    pytest.skip(f"C runtime unavailable: {error}", allow_module_level=True)

from flexvehicle.runtime.vehicle import CVehicleModel  # noqa: E402

from test_runtime_vehicle import random_case  # noqa: E402

#: Python against C: a component's largest difference over its largest value along the body
#: (measured ~1e-14: the same sums in another order).
EQUALITY_TOLERANCE = 1e-12
#: Free-end balance of the C loads (the end sums are the equations of motion's own sums).
END_TOLERANCE = 1e-10


@functools.lru_cache(maxsize=4)
def exported(vehicle, n_elements):
    """The export model (6 + 3 modes) of a vehicle and its data file (one modal analysis each)."""
    export = runtime_data.build_export_model(vehicle, vehicle_a_model() if vehicle else None, n_elements)
    return export, runtime_data.export_vehicle_data(export)


def pair(vehicle=None, n_elements=200, **options):
    """A Python model and its C counterpart on one modal analysis (the export's)."""
    export, data = exported(vehicle, n_elements)
    options = dynamics.ModelOptions(n_elements=n_elements, **options)
    model = dynamics.build_model(export.vehicle, export.aero, options, modal=export.modal)
    return model, CVehicleModel(model.options, data)


@pytest.fixture(scope="module")
def vehicle_a_pair_default():
    return pair()


def random_stations(rng, model, count=12):
    """The ends, two mesh nodes and random stations inside elements."""
    nodes = np.asarray(model.modal.nodes_m)
    length = model.vehicle.length_m
    return np.concatenate([[0.0, length], nodes[[7, len(nodes) // 2]], rng.uniform(0.0, length, count)])


def relative_difference(python_loads, c_loads):
    worst = {}
    for name, a, b in zip(loads.LOAD_NAMES, python_loads, c_loads):
        scale = max(float(np.max(np.abs(a))), 1e-300)
        worst[name] = float(np.max(np.abs(a - b))) / scale
    return worst


def point_part_vehicle():
    """Vehicle A with concentrated lift slopes (a point nose part and fins) and the nozzle at 9.5 m."""
    data = vehicle_a().to_dict()
    data.update(lift_parts=[{"name": "nose", "shape": "point", "start_m": 0.5, "end_m": 0.5},
                            {"name": "body", "shape": "ramp_down", "start_m": 2.0, "end_m": 6.0,
                             "fixed_fraction": 0.1},
                            {"name": "fins", "shape": "point", "start_m": 9.6, "end_m": 9.6}],
                nozzle_station_m=9.5)
    return vehicle_from_dict(data)


@pytest.mark.parametrize("options", [
    dict(),
    dict(n_bending_modes=6, n_torsion_modes=3),
    dict(n_bending_modes=2, n_torsion_modes=2, axial_force_follower=False, geometric_stiffness=False),
    dict(elastic=False),
    dict(thrust_misalignment_pitch_rad=0.01, thrust_misalignment_yaw_rad=-0.004, cg_offset_y_m=0.02,
         cg_offset_z_m=-0.015),
    dict(elastic=False, thrust_misalignment_yaw_rad=0.02, cg_offset_z_m=0.03),
])
def test_c_loads_equal_python_on_random_states_inputs_and_stations(options):
    model, c_model = pair(**options)
    rng = np.random.default_rng(19)
    for _ in range(3):  # three station sets, each on 40 random states and inputs (fins included)
        stations = random_stations(rng, model)
        python_loads, c_loads = loads.LoadModel(model, stations), c_model.load_model(stations)
        for _ in range(40):
            state, inputs = random_case(rng, model.layout)
            worst = relative_difference(python_loads.loads(state, inputs), c_loads.loads(state, inputs))
            assert max(worst.values()) <= EQUALITY_TOLERANCE, worst


def test_c_loads_equal_python_with_point_lift_parts_and_a_fixed_fraction():
    model, c_model = pair(point_part_vehicle(), n_elements=60, n_bending_modes=4, n_torsion_modes=2)
    rng = np.random.default_rng(7)
    stations = np.concatenate([random_stations(rng, model), [0.5, 9.6, 9.5, 2.0, 6.0]])
    python_loads, c_loads = loads.LoadModel(model, stations), c_model.load_model(stations)
    for _ in range(30):
        state, inputs = random_case(rng, model.layout)
        worst = relative_difference(python_loads.loads(state, inputs), c_loads.loads(state, inputs))
        assert max(worst.values()) <= EQUALITY_TOLERANCE, worst
    # the nozzle inside the body: every load lies ahead of the cut at L, all six vanish there
    ends = c_model.load_model([0.0, 3.0, 10.0])
    for _ in range(5):
        state, inputs = random_case(rng, model.layout)
        result = ends.loads(state, inputs)
        for name, values in zip(loads.LOAD_NAMES, result):
            assert values[0] == 0.0
            assert abs(values[-1]) <= END_TOLERANCE * max(abs(values[1]), 1.0), name


def test_c_loads_vanish_at_both_ends_but_the_thrust_at_the_nozzle(vehicle_a_pair_default):
    """As tests/test_loads.py, on the C loads: zero at s = 0; at s = L minus the thrust's axial and
    lateral part (the nozzle is at L, not ahead of that cut), zero moments."""
    model, c_model = vehicle_a_pair_default
    c_loads = c_model.load_model(np.linspace(0.0, 10.0, 21))
    nozzle = model.modal.station_modes(10.0)
    n = model.layout.n_bending
    rng = np.random.default_rng(3)
    for _ in range(10):
        state, inputs = random_case(rng, model.layout)
        result = c_loads.loads(state, inputs)
        slope_z = float(nozzle.dphi[:n] @ state[model.layout.zeta])
        slope_y = float(nozzle.dphi[:n] @ state[model.layout.eta])
        at_end = {"force_x": inputs.thrust_n, "shear_y": -inputs.thrust_n * slope_y,
                  "shear_z": -inputs.thrust_n * slope_z, "torque": 0.0, "bending_y": 0.0, "bending_z": 0.0}
        for name in loads.LOAD_NAMES:
            values = getattr(result, name)
            assert values[0] == 0.0, name
            assert abs(values[-1] + at_end[name]) <= END_TOLERANCE * max(np.max(np.abs(values)), 1.0), name
        assert np.max(np.abs(result.bending_y)) > 1e3  # not trivially zero


def test_exported_mass_and_roll_inertia_are_the_vehicles_on_every_element():
    """element_mass / element_roll_inertia interpolated linearly give m(s), i_x(s) at the Gauss points."""
    export, data = exported(None, 200)
    records = runtime_data.decode_records(data)
    nodes = np.asarray(export.modal.nodes_m)
    xi = records["load_gauss"][:4]
    np.testing.assert_array_equal(records["load_gauss"], np.concatenate([loads._GAUSS_X, loads._GAUSS_W]))
    s = nodes[:-1, None] + np.diff(nodes)[:, None] * xi[None, :]
    for record, function in (("element_mass", export.vehicle.mass_per_length),
                             ("element_roll_inertia", export.vehicle.torsional_inertia)):
        ends = records[record].reshape(-1, 2)
        values = ends[:, :1] + (ends[:, 1:] - ends[:, :1]) * xi[None, :]
        np.testing.assert_allclose(values, function(s), rtol=1e-14, atol=0.0)


@pytest.mark.parametrize("stations, message", [
    ([-0.1], "within \\[0, 10\\] m"), ([10.5], "within \\[0, 10\\] m"), ([float("nan")], "within"),
    (["x"], "must be numbers"),
])
def test_bad_stations_are_refused_in_one_line(vehicle_a_pair_default, stations, message):
    _, c_model = vehicle_a_pair_default
    with pytest.raises(InputError, match=message):
        c_model.load_model(stations)


def test_data_without_the_load_records_refuses_the_loads_only():
    export = runtime_data.build_export_model(n_elements=60)
    records = [r for r in runtime_data.vehicle_records(export)
               if r[0] not in {name for name, _, _ in runtime_data.load_records(export)}]
    c_model = CVehicleModel(dynamics.ModelOptions(n_elements=60), runtime_data.encode_records(records))
    assert c_model.size == 13 + 4 * 3 + 2  # the model itself works
    with pytest.raises(InputError, match="no internal-load records"):
        c_model.load_model([5.0])


# --------------------------------------------------------------------------- simulate --runtime c
def test_simulate_runtime_c_records_the_loads_of_the_python_run():
    """flexvehicle simulate on the C runtime with load stations: the loads columns and the envelope
    are Python's to 1e-10 (measured 2e-15 on this 0.3 s flight)."""
    from flexvehicle.simulate import scenario_a, simulate

    settings = dict(stop_s=0.3, step_s=1e-3, output_interval_s=0.01, load_stations_m=[2.5, 5.0, 7.3],
                    envelope_stations=11)
    options = dynamics.ModelOptions(n_bending_modes=2, n_torsion_modes=1, n_elements=40)
    python_run = simulate(scenario_a(), options, **settings)
    c_run = simulate(scenario_a(), options, runtime="c", **settings)
    assert c_run.table.dtype.names == python_run.table.dtype.names
    assert c_run.units == python_run.units
    for name in python_run.table.dtype.names:
        if "_at_" in name:
            a, b = python_run.table[name], c_run.table[name]
            np.testing.assert_allclose(b, a, rtol=1e-10, atol=1e-10 * max(np.max(np.abs(a)), 1.0), err_msg=name)
    for name in python_run.loads_envelope["table"].dtype.names:
        if not name.startswith("time_"):
            a, b = python_run.loads_envelope["table"][name], c_run.loads_envelope["table"][name]
            np.testing.assert_allclose(b, a, rtol=1e-10, atol=1e-10 * max(np.max(np.abs(a)), 1.0), err_msg=name)
    assert np.max(c_run.table["bending_y_at_5m"] ** 2) > 0.0


def _table_state(table, model, index):
    """The state vector of recorded row ``index`` (the layout's names; ``altitude`` is -down)."""
    names = list(model.layout.names)
    names[2] = "altitude"
    state = np.array([float(table[name][index]) for name in names])
    state[2] = -state[2]
    return state


def test_c_recorded_loads_equal_the_recorder_row_by_row_in_turbulence():
    """The C fast path records every row's loads in C (fv_vehicle_run_record_loads, one call per
    ~2000 steps): its load columns and envelope are exactly what LoadRecorder computes row by row
    (the C loads of each recorded state and inputs, the envelope's maxima and their first times),
    in a turbulent elastic run whose rows span several C calls, and equal the Python run's."""
    from flexvehicle.dynamics import FlightInputs
    from flexvehicle.runtime.vehicle import c_model_for
    from dataclasses import replace

    from flexvehicle.simulate import scenario_a, simulate

    scenario = replace(scenario_a(), turbulence=3, turbulence_seed=11, wind_ned_m_s=(3.0, -2.0, 0.5))
    options = dynamics.ModelOptions(n_bending_modes=3, n_torsion_modes=1, n_elements=40)
    model = dynamics.build_model(options=options)
    settings = dict(stop_s=2.2, step_s=1e-3, output_interval_s=0.01, load_stations_m=[2.5, 6.0],
                    envelope_stations=11, model=model)
    c_run = simulate(scenario, runtime="c", **settings)
    python_run = simulate(scenario, **settings)
    table = c_run.table
    assert len(table) == 221  # 2200 steps: two C calls (2000 steps, then 200)
    recorder = loads.LoadRecorder(model, [2.5, 6.0], 11, c_model=c_model_for(model))
    for i in range(len(table)):
        inputs = FlightInputs(float(table["thrust"][i]), bool(table["motor_on"][i]), float(table["air_density"][i]),
                              float(table["speed_of_sound"][i]), float(table["wind_north"][i]),
                              float(table["wind_east"][i]), float(table["wind_down"][i]))
        row = recorder.record(float(table["time"][i]), _table_state(table, model, i), inputs)
        for name, value in row.items():
            assert table[name][i] == value, (name, i)
    expected = recorder.envelope()["table"]
    for name in expected.dtype.names:
        np.testing.assert_array_equal(c_run.loads_envelope["table"][name], expected[name], err_msg=name)
    assert np.ptp(table["wind_down"]) > 0.1 and np.max(np.abs(table["bending_y_at_6m"])) > 0.0
    for name in recorder.columns:  # and the Python runtime's (1e-10 of the column's range)
        a, b = python_run.table[name], table[name]
        np.testing.assert_allclose(b, a, rtol=1e-10, atol=1e-10 * max(np.max(np.abs(a)), 1.0), err_msg=name)


def test_cli_simulate_runtime_c_writes_the_loads(tmp_path, capsys):
    from flexvehicle.cli import main

    out = tmp_path / "run"
    assert main(["simulate", "--rigid", "--elements", "40", "--stop", "0.05", "--step", "1e-3", "--runtime", "c",
                 "--out", str(out), "--load-stations", "2.5,5"]) == 0
    header = next(path for path in out.rglob("*.csv") if "envelope" not in path.name).read_text().splitlines()[0]
    assert "bending_y_at_5m" in header and "shear_z_at_2.5m" in header
    assert any("envelope" in path.name for path in out.rglob("*.csv"))


# --------------------------------------------------------------------------- the FMU outputs
from test_runtime_vehicle import make_instance, python_fmu_message, python_vehicle, resources  # noqa: E402,F401

LOAD_OUTPUTS = {"shear_y": "shear_y", "shear_z": "shear_z", "bending_moment_y": "bending_y",
                "bending_moment_z": "bending_z", "torque": "torque", "axial_force": "force_x"}
FMU_INPUTS = ("thrust", "motor_on", "air_density", "speed_of_sound", "wind_north", "wind_east", "wind_down",
              "fin_pitch", "fin_yaw", "fin_roll")


def state_of(get, layout):
    """The state vector an FMU reports (the altitude output is -down)."""
    names = list(layout.names)
    names[2] = "altitude"
    state = np.array([get(name) for name in names], dtype=float)
    state[2] = -state[2]
    return state


@functools.lru_cache(maxsize=1)
def fmu_default_model():
    """The Python FMU's model of its default parameters (its own modal analysis, 3 + 1 modes)."""
    return dynamics.build_model(None, None, dynamics.ModelOptions())


def flown_instance(resources, station, inputs, steps=20, **parameters):
    instance = make_instance(resources, load_station=station, **parameters)
    instance.enter_initialization(0.0)
    assert instance.exit_initialization() == 0, instance.messages
    for name, value in zip(FMU_INPUTS, inputs):
        instance.set(name, value)
    for k in range(steps):
        assert instance.do_step(k * 1e-3, 1e-3) == 0
    return instance


@pytest.mark.parametrize("station", [0.0, 1.37, 5.0, 9.4, 10.0])
def test_fmu_load_outputs_are_the_loads_of_its_state_and_inputs(resources, station):
    """The standalone FMU's load outputs at a communication point equal flexvehicle.loads.LoadModel
    on the state it reports and its current inputs (the inputs changed after the last step:
    the outputs follow them, like the other outputs); zero at the nose."""
    inputs = dynamics.FlightInputs(9e4, True, 1.05, 336.0, 3.0, -2.0, 1.0, 0.02, -0.01, 0.005)
    instance = flown_instance(resources, station, inputs)
    instance.set("fin_pitch", -0.03)  # after the step: the loads of the new input
    inputs = inputs._replace(fin_pitch_rad=-0.03)
    model = fmu_default_model()
    expected = loads.LoadModel(model, [station]).loads(state_of(instance.get, model.layout), inputs)
    scale = max(abs(float(getattr(expected, field)[0])) for field in ("shear_z", "bending_y", "force_x"))
    for name, field in LOAD_OUTPUTS.items():
        value = float(getattr(expected, field)[0])
        assert instance.get(name) == pytest.approx(value, rel=1e-9, abs=1e-12 * scale), name
        if station == 0.0:
            assert instance.get(name) == 0.0
    if station == 5.0:
        assert abs(instance.get("bending_moment_y")) > 1e3 and instance.get("axial_force") < 0.0  # compression
    assert instance.get("load_station") == station


def test_python_fmu_load_outputs_equal_the_standalone_fmus(resources, python_vehicle):
    """The Python FMU slave and the C model class, same parameters and steps: the same loads."""
    slave, get, reset = python_vehicle
    reset()
    inputs = (9e4, True, 1.05, 336.0, 3.0, -2.0, 1.0, 0.02, -0.01, 0.005)
    for name, value in zip(FMU_INPUTS, inputs):
        setattr(slave, name, value)
    for k in range(20):
        assert slave.do_step(k * 1e-3, 1e-3) is not False
    slave.refresh_outputs()
    instance = flown_instance(resources, 5.0, inputs)
    for name in LOAD_OUTPUTS:
        assert instance.get(name) == pytest.approx(get(name), rel=1e-9, abs=1e-6), name
    assert get("load_station") == 5.0
    model_state = slave._state
    expected = slave._load_model.loads(model_state, slave._current_inputs())
    assert get("bending_moment_y") == float(expected.bending_y[0])


@pytest.mark.parametrize("value, message", [
    (10.5, "load_station = 10.5 m must be within [0, 10] m (the body)"),
    (-0.5, "load_station = -0.5 m must be within [0, 10] m (the body)"),
    (math.nan, "load_station = nan must be a finite number"),
    (math.inf, "load_station = inf must be a finite number"),
])
def test_bad_load_station_gives_the_python_fmus_message(resources, value, message):
    assert python_fmu_message(load_station=value) == f"invalid parameter: {message}"
    instance = make_instance(resources, load_station=value)
    assert instance.enter_initialization(0.0) == 0
    assert instance.exit_initialization() == 3  # FV_ERROR
    assert instance.messages[-1] == ("Error", "logStatusError", f"invalid parameter: {message}")
    assert math.isnan(instance.get("shear_z"))


def test_load_station_is_fixed_after_initialization(resources):
    instance = flown_instance(resources, 2.5, dynamics.FlightInputs(9e4, True, 1.05, 336.0), steps=2)
    before = instance.get("bending_moment_y")
    assert instance.set("load_station", 7.0) == 1  # FV_WARNING
    assert "load_station = 7.0 ignored: load_station is a fixed parameter" in instance.last_message()
    assert instance.get("load_station") == 2.5 and instance.get("bending_moment_y") == before
    saved = instance.save_state()  # the station is part of the FMU state
    other = flown_instance(resources, 8.0, dynamics.FlightInputs(9e4, True, 1.05, 336.0), steps=1)
    assert other.restore_state(saved) == 0
    assert other.get("load_station") == 2.5 and other.get("bending_moment_y") == before


def test_model_description_declares_the_loads_with_units(fmu_provider):
    import xml.etree.ElementTree as ET
    import zipfile

    root = ET.fromstring(zipfile.ZipFile(fmu_provider.path("FlexibleVehicle")).read("modelDescription.xml"))
    variables = {v.get("name"): v for v in root.iter("ScalarVariable")}
    ordered = [v.get("name") for v in sorted(variables.values(), key=lambda v: int(v.get("valueReference")))]
    at = ordered.index("load_station")  # appended after the misalignment parameters, before the burn's
    assert ordered[at - 1] == "cg_offset_z" and ordered[at:at + 7] == ["load_station", *LOAD_OUTPUTS]
    assert variables["load_station"].get("causality") == "parameter"
    assert variables["load_station"].get("variability") == "fixed"
    assert list(variables["load_station"])[0].get("start") == "5"
    for name, unit in {"load_station": "m", "shear_y": "N", "shear_z": "N", "bending_moment_y": "N.m",
                       "bending_moment_z": "N.m", "torque": "N.m", "axial_force": "N"}.items():
        assert list(variables[name])[0].get("unit") == unit, name
