"""The C internal loads (native/runtime/vehicle_loads.c) against flexvehicle.loads (SPEC section 12).

The C code evaluates the force-summation loads from the exported data (runtime_data.load_records
and the modes); these tests tie it to :class:`flexvehicle.loads.LoadModel`: on random states,
inputs and stations (nodes, the ends and points inside elements) every component agrees to
1e-12 of its largest value along the body, for vehicle A and its options and for a vehicle with
point lift parts and the nozzle inside the body; the C loads vanish at the free ends themselves;
a bad station or a data file without the load records is a one-line error.
"""

from __future__ import annotations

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


def pair(vehicle=None, n_elements=200, **options):
    """A Python model and its C counterpart on one modal analysis (the export's)."""
    export = runtime_data.build_export_model(vehicle, vehicle_a_model() if vehicle else None, n_elements)
    options = dynamics.ModelOptions(n_elements=n_elements, **options)
    model = dynamics.build_model(export.vehicle, export.aero, options, modal=export.modal)
    return model, CVehicleModel(model.options, runtime_data.export_vehicle_data(export))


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
    export = runtime_data.build_export_model(n_elements=200)
    records = runtime_data.decode_records(runtime_data.export_vehicle_data(export))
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


def test_cli_simulate_runtime_c_writes_the_loads(tmp_path, capsys):
    from flexvehicle.cli import main

    out = tmp_path / "run"
    assert main(["simulate", "--rigid", "--stop", "0.05", "--step", "1e-3", "--runtime", "c", "--out", str(out),
                 "--load-stations", "2.5,5"]) == 0
    header = next(path for path in out.rglob("*.csv") if "envelope" not in path.name).read_text().splitlines()[0]
    assert "bending_y_at_5m" in header and "shear_z_at_2.5m" in header
    assert any("envelope" in path.name for path in out.rglob("*.csv"))
