"""The C vehicle model (native/runtime/vehicle_*.c) against flexvehicle.dynamics (SPEC section 11).

The C code evaluates the data flexvehicle.runtime_data exports; these tests tie it to the Python
model, so that a change of the physics in one language and not the other fails here: the term
matrices, the right-hand side on 1000 random states and inputs (1e-12 relative), the outputs,
the RK4 step, the FMU adapter (variable table equal to the Python FMU's modelDescription, the
parameter and input checks with the Python FMU's messages, FMU state save/restore bit for bit)
and scenario A rigid and elastic (every recorded output within 1e-10, the divergence time).
"""

from __future__ import annotations

import functools
import math
import struct
import zipfile
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from flexvehicle import dynamics, runtime_data
from flexvehicle.atmosphere import us1976_scalar
from flexvehicle.errors import InputError
from shared_results import scenario_model
from standalone_support import assert_tables_agree

runtime = pytest.importorskip("flexvehicle.runtime.vehicle")
try:
    runtime._functions()
except Exception as error:  # no C compiler: the whole module is skipped with the reason
    pytest.skip(f"C runtime unavailable: {error}", allow_module_level=True)

from flexvehicle.runtime import ModelInstance  # noqa: E402
from flexvehicle.runtime.vehicle import CVehicleModel, vehicle_data, vehicle_resources  # noqa: E402

#: Groups of the state derivative compared with one scale each (a component that is the
#: difference of large terms, e.g. -omega^2 zeta + Q/M, is compared on the scale of its group).
def derivative_groups(layout):
    return {"position": slice(0, 3), "acceleration": slice(3, 6), "quaternion": slice(6, 10),
            "rates": slice(10, 13), "zeta_dot": layout.zeta, "zeta_ddot": layout.zeta_dot,
            "eta_dot": layout.eta, "eta_ddot": layout.eta_dot, "gamma_dot": layout.gamma,
            "gamma_ddot": layout.gamma_dot}


@pytest.fixture(scope="module")
def export_model():
    return runtime_data.build_export_model(modal=modal_6_3())  # the modal analysis it makes itself


@pytest.fixture(scope="module")
def data(export_model):
    return vehicle_data(export_model)


@functools.lru_cache(maxsize=1)
def modal_6_3():
    """The modal analysis build_model makes for every mode count (6 + 3 modes, truncated):
    ``modal_analysis(vehicle_a(), 6, 3, 200)``, the one the C runtime's export computes and caches
    (flexvehicle.runtime.vehicle.export_modal), shared with it and with :func:`export_model`."""
    from flexvehicle.vehicle import vehicle_a

    return runtime.export_modal(vehicle_a(), 200)


def python_model(**options):
    """dynamics.build_model(options), sharing one modal analysis between the tests."""
    options = dynamics.ModelOptions(**options)
    modal = modal_6_3() if options.stiffness_scale == 1.0 else None
    return dynamics.build_model(None, None, options, modal=modal)


def random_case(rng, layout, fins=True):
    """A state and inputs spread over and beyond scenario A's flight."""
    state = np.zeros(layout.size)
    state[0:3] = rng.normal(0.0, 500.0, 3) + (0.0, 0.0, -3000.0)
    attitude = rng.normal(size=4)
    state[6:10] = attitude / np.linalg.norm(attitude)
    a, b, c, d = state[6:10]
    dcm = np.array([[a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (a * c + b * d)],
                    [2 * (a * d + b * c), a * a - b * b + c * c - d * d, 2 * (c * d - a * b)],
                    [2 * (b * d - a * c), 2 * (a * b + c * d), a * a - b * b - c * c + d * d]])
    wind = rng.normal(0.0, 10.0, 3)
    body = rng.uniform(600.0, 1300.0) * np.array([1.0, *rng.normal(0.0, 0.06, 2)])
    state[3:6] = dcm @ body + wind
    state[10:13] = rng.normal(0.0, 0.5, 3)
    n, nt = layout.n_bending, layout.n_torsion
    scale = 1e-3 / (1.0 + np.arange(n))
    state[layout.zeta] = rng.normal(0.0, 1.0, n) * scale
    state[layout.zeta_dot] = rng.normal(0.0, 20.0, n) * scale
    state[layout.eta] = rng.normal(0.0, 1.0, n) * scale
    state[layout.eta_dot] = rng.normal(0.0, 20.0, n) * scale
    state[layout.gamma] = rng.normal(0.0, 1e-3, nt)
    state[layout.gamma_dot] = rng.normal(0.0, 0.3, nt)
    fin = rng.normal(0.0, 0.05, 3) if fins and rng.random() < 0.7 else np.zeros(3)
    inputs = dynamics.FlightInputs(float(rng.uniform(0.0, 1.2e5)), bool(rng.integers(2)),
                                   float(rng.uniform(0.05, 1.3)), float(rng.uniform(280.0, 345.0)),
                                   *wind.tolist(), *fin.tolist())
    return state, inputs


# --------------------------------------------------------------------------- the exported data
def test_data_file_round_trips_and_names_the_build(data, export_model):
    records = runtime_data.decode_records(data)
    assert records["sizes"].tolist() == [6, 3, 200, 2]
    np.testing.assert_array_equal(records["bending_omega"], export_model.modal.bending_omega_rad_s)
    assert records["vehicle_file"] == b"" and records["aero_model_file"] == b""
    # the lift-slope polynomial reproduces the aerodynamic model's CN_alpha and margin
    for mach in (1.5, 3.0, 3.3, 4.9):
        cn_alpha, margin = export_model.aero.lift_slope_and_margin(mach)
        powers = mach ** records["cn_alpha_exponents"]
        assert float(records["cn_alpha_coefficients"] @ powers) == pytest.approx(cn_alpha, rel=1e-14)


def test_corrupt_or_short_data_is_a_clean_error(data, tmp_path):
    cases = {
        "empty": b"",
        "foreign": b"PK\x03\x04" + bytes(60),
        "truncated": data[:len(data) // 2],
        "flipped byte": data[:400] + bytes([data[400] ^ 0xFF]) + data[401:],
        "wrong size in header": data[:16] + struct.pack("<Q", len(data) + 8) + data[24:],
    }
    for label, blob in cases.items():
        with pytest.raises(InputError, match="vehicle data"):
            CVehicleModel(data=blob)  # decode_records or the C parser refuses it
        folder = tmp_path / label.replace(" ", "_")
        folder.mkdir()
        (folder / runtime_data.DATA_FILE_NAME).write_bytes(blob)
        with pytest.raises(Exception, match="vehicle data"):
            ModelInstance("fv_flexible_vehicle_class", folder)
    # a record the C code needs, with a wrong count but a valid checksum: the C parser's own check
    records = runtime_data.vehicle_records(runtime_data.build_export_model(n_elements=60))
    bad = [(name, kind, values[:-1] if name == "bending_mass" else values) for name, kind, values in records]
    blob = runtime_data.encode_records(bad)
    folder = tmp_path / "short_record"
    folder.mkdir()
    (folder / runtime_data.DATA_FILE_NAME).write_bytes(blob)
    with pytest.raises(Exception, match="record bending_mass has the wrong type or size"):
        ModelInstance("fv_flexible_vehicle_class", folder)
    with pytest.raises(Exception, match="vehicle data"):
        ModelInstance("fv_flexible_vehicle_class", tmp_path / "no_such_folder")


def test_vehicle_data_that_is_not_a_plain_file_is_refused_without_waiting(data, tmp_path):
    """The resources' vehicle data is opened non-blocking and checked by its descriptor: a FIFO,
    a folder, a link to /proc/kmsg (a 'regular' file whose reads wait, as root) or a file over
    64 MiB is refused at once (issue 22: regular files only, bounded sizes)."""
    import os
    import threading

    cases = {}
    fifo = tmp_path / "fifo"
    fifo.mkdir()
    os.mkfifo(fifo / runtime_data.DATA_FILE_NAME)
    cases["fifo"] = (fifo, "is not a regular file")
    folder = tmp_path / "folder"
    (folder / runtime_data.DATA_FILE_NAME).mkdir(parents=True)
    cases["folder"] = (folder, "is not a regular file")
    big = tmp_path / "big"
    big.mkdir()
    with open(big / runtime_data.DATA_FILE_NAME, "wb") as handle:
        handle.truncate(64 * 1024 * 1024 + 1)  # sparse
    cases["big"] = (big, "67108865 bytes, more than the 67108864 accepted")
    if os.path.exists("/proc/kmsg") and os.geteuid() == 0:
        kmsg = tmp_path / "kmsg"
        kmsg.mkdir()
        (kmsg / runtime_data.DATA_FILE_NAME).symlink_to("/proc/kmsg")
        # with no kernel message queued the read would wait (EAGAIN); with messages queued it
        # returns data that a 0-byte "regular" file cannot have: refused either way, at once
        cases["kmsg"] = (kmsg, ("cannot be read without waiting (not a plain file)", "changed while it was read"))
    results = {}

    def instantiate():
        for label, (where, _) in cases.items():
            try:
                ModelInstance("fv_flexible_vehicle_class", where)
            except Exception as error:  # noqa: BLE001 -- the message is compared below
                results[label] = str(error)

    worker = threading.Thread(target=instantiate, daemon=True)
    worker.start()
    worker.join(timeout=30.0)
    assert not worker.is_alive(), f"instantiation blocked after {sorted(results)}"
    for label, (where, text) in cases.items():
        assert f"vehicle data {where / runtime_data.DATA_FILE_NAME}" in results[label], (label, results[label])
        texts = (text,) if isinstance(text, str) else text
        assert any(t in results[label] for t in texts), (label, results[label])


# --------------------------------------------------------------------------- matrices, rhs, outputs
#: Thrust misalignment and CG offset (dynamics module docstring): C and Python evaluate them alike.
MISALIGNED = {"thrust_misalignment_pitch_rad": 0.012, "thrust_misalignment_yaw_rad": -0.18, "cg_offset_y_m": 0.004,
              "cg_offset_z_m": -0.011}


@pytest.mark.parametrize("options", [
    {}, {"n_bending_modes": 6, "n_torsion_modes": 3}, {"n_bending_modes": 1, "n_torsion_modes": 0}, MISALIGNED,
    {"elastic": False}, {"axial_force_follower": False}, {"geometric_stiffness": False},
    {"bending_damping_ratio": 0.05, "torsion_damping_ratio": 0.1, "imu_station_m": 5.2},
])
def test_term_matrices_equal_the_python_model(options):
    python = python_model(**options)
    c_model = CVehicleModel(dynamics.ModelOptions(**options))
    expected = python.term_matrices
    actual = c_model.term_matrices()
    assert actual.shape == expected.shape
    scale = np.abs(expected).max(axis=(1, 2), keepdims=True)
    assert np.all(np.abs(actual - expected) <= 1e-14 * np.maximum(scale, 1e-300))
    np.testing.assert_array_equal(actual != 0.0, expected != 0.0)  # the same sparsity


def assert_rhs_agree(python, c_model, rng, n_cases, tolerance=1e-12):
    worst = 0.0
    groups = derivative_groups(python.layout)
    for _ in range(n_cases):
        state, inputs = random_case(rng, python.layout)
        expected = python.rhs(0.0, state, inputs)
        actual = c_model.rhs(0.0, state, inputs)
        for name, block in groups.items():
            if block.stop == block.start:
                continue
            scale = float(np.max(np.abs(expected[block])))
            error = float(np.max(np.abs(actual[block] - expected[block])))
            assert error <= tolerance * scale, (name, error, scale, state.tolist(), inputs)
            worst = max(worst, error / scale)
    return worst


def test_rhs_on_1000_random_states_agrees_with_dynamics():
    """The test that fails when the Python physics changes and the C does not."""
    python = python_model()
    c_model = CVehicleModel()
    worst = assert_rhs_agree(python, c_model, np.random.default_rng(17), 1000)
    assert worst < 1e-12


@pytest.mark.parametrize("options", [
    {"n_bending_modes": 6, "n_torsion_modes": 3}, {"elastic": False}, {"n_bending_modes": 2, "n_torsion_modes": 2},
    {"axial_force_follower": False, "geometric_stiffness": False, "imu_station_m": 9.0},
    MISALIGNED, {"elastic": False, **MISALIGNED}, {"n_bending_modes": 6, "n_torsion_modes": 3, "cg_offset_z_m": -0.02},
])
def test_rhs_agrees_for_the_runtime_options(options):
    python = python_model(**options)
    c_model = CVehicleModel(dynamics.ModelOptions(**options))
    assert_rhs_agree(python, c_model, np.random.default_rng(len(options)), 100)


def test_stiffness_scale_scales_the_modal_stiffness():
    """The C runtime scales omega^2 and psi^2 of the exported modes; Python solves the scaled
    beam again. The shapes are the same up to the eigensolver's accuracy (about 1e-9)."""
    python = python_model(stiffness_scale=2.25)
    c_model = CVehicleModel(dynamics.ModelOptions(stiffness_scale=2.25))
    np.testing.assert_allclose(c_model.term_matrices()[0], python.term_matrices[0], rtol=1e-9, atol=1e-6)
    assert_rhs_agree(python, c_model, np.random.default_rng(3), 50, tolerance=1e-7)


OUTPUT_GROUPS = {"aero_force": ("aero_force_x", "aero_force_y", "aero_force_z"),
                 "aero_moment": ("aero_moment_x", "aero_moment_y", "aero_moment_z"),
                 "imu_a": ("imu_ax", "imu_ay", "imu_az"), "imu_rates": ("imu_p", "imu_q", "imu_r", "p", "q", "r")}


@pytest.mark.parametrize("options", [{}, MISALIGNED])
def test_outputs_agree_with_dynamics(options):
    """Every output within 1e-12 of itself, or of its group (loads and accelerometer components
    are sums of terms of both signs, compared on the scale of the largest component)."""
    python = python_model(**options)
    c_model = CVehicleModel(dynamics.ModelOptions(**options))
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(200):
        state, inputs = random_case(rng, python.layout)
        expected = python.outputs(state, inputs)
        actual = c_model.outputs(state, inputs)
        assert list(actual) == list(expected)  # the same names in the same order (CSV columns)
        for name, value in expected.items():
            group = next((names for names in OUTPUT_GROUPS.values() if name in names), (name,))
            scale = max(max(abs(expected[other]) for other in group), 1e-300)
            error = abs(actual[name] - value) / scale
            assert error <= 1e-12, (name, actual[name], value)
            worst = max(worst, error)
        assert c_model.imu_rates(state) == pytest.approx(python.imu_rates(state), rel=1e-13, abs=1e-15)
    assert worst < 1e-13


def test_rk4_steps_agree_with_dynamics():
    python = python_model()
    c_model = CVehicleModel()
    rng = np.random.default_rng(11)
    for _ in range(20):
        state, inputs = random_case(rng, python.layout)
        expected = state
        for k in range(4):
            expected = python.step(k * 2.5e-4, expected, 2.5e-4, inputs)
        actual = c_model.step(0.0, state, 2.5e-4, inputs, n_steps=4)
        np.testing.assert_allclose(actual, expected, rtol=1e-12, atol=1e-14)


def test_initial_state_and_atmosphere_equal_python():
    c_model = CVehicleModel()
    python = python_model()
    conditions = dynamics.InitialConditions(altitude_m=2500.0, mach=2.2, flight_path_angle_rad=0.1,
                                            heading_rad=-0.4, alpha_rad=0.03, beta_rad=-0.02, roll_rad=0.3,
                                            p_rad_s=0.1, q_rad_s=-0.05, r_rad_s=0.02)
    np.testing.assert_allclose(c_model.initial_state(conditions, 330.0), python.initial_state(conditions, 330.0),
                               rtol=2e-16, atol=1e-17)
    for altitude in (0.0, 1000.0, 11000.0, 15000.0, 25000.0, 50000.0, 80000.0, 84321.5, 86000.0):
        air = us1976_scalar(altitude)
        assert runtime.us1976(altitude) == (air.density, air.speed_of_sound)
    assert all(math.isnan(v) for v in runtime.us1976(-1.0))


@pytest.mark.parametrize("value", [0.02, 2.5e-4, 1.0, 1000.0, 1e16, 1e-7, -0.5, 0.1 + 0.2, 123456.789,
                                   math.nan, math.inf, -math.inf, 1e22, 5e-324, 0.0])
def test_messages_render_floats_as_python_repr(value):
    assert runtime.python_repr(value) == repr(value)


# --------------------------------------------------------------------------- the FMU adapter
@pytest.fixture(scope="module")
def resources():
    return vehicle_resources()


def make_instance(resources, **parameters):
    instance = ModelInstance("fv_flexible_vehicle_class", resources)
    for name, value in parameters.items():
        assert instance.set(name, value) == 0, instance.messages
    return instance


def test_variable_table_equals_the_python_fmu_model_description(fmu_provider, resources):
    path = fmu_provider.path("FlexibleVehicle")
    root = ET.fromstring(zipfile.ZipFile(path).read("modelDescription.xml"))
    kinds = {"Real": 0, "Integer": 1, "Boolean": 2, "String": 3}
    causalities = {"parameter": 0, "input": 2, "output": 3}
    expected = {}
    starts = {}
    for variable in root.iter("ScalarVariable"):
        element = list(variable)[0]
        expected[variable.get("name")] = (int(variable.get("valueReference")), kinds[element.tag],
                                          causalities[variable.get("causality")])
        if element.get("start") is not None:
            starts[variable.get("name")] = element.get("start")
    instance = make_instance(resources)
    assert instance.variables == expected
    for name, start in starts.items():  # the C model's defaults are the Python FMU's start values
        value = instance.get(name)
        if isinstance(value, bool):
            assert value == (start == "true"), name
        elif isinstance(value, str):
            assert value == start, name
        else:
            assert value == pytest.approx(float(start), rel=1e-15), name


FMU_PARAMETERS = {"bending_damping_ratio": 0.02, "torsion_damping_ratio": 0.02, "stiffness_scale": 1.0,
                  "internal_step": 2.5e-4, "altitude0": 1000.0, "mach0": 3.0, "flight_path_angle0": 0.0,
                  "heading0": 0.0, "alpha0": math.radians(1.0), "beta0": math.radians(0.5), "roll0": 0.0,
                  "p0": 0.0, "q0": 0.0, "r0": 0.0, "imu_station": 2.5, "n_bending_modes": 3,
                  "n_torsion_modes": 1, "n_elements": 200, "elastic": True, "axial_force_follower": True,
                  "geometric_stiffness": True, "vehicle_file": "", "aero_model_file": ""}


def python_fmu_message(**changes):
    """The message of fmu/flexiblevehicle_fmu.build_vehicle_model for a parameter set."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fmu"))
    try:
        import flexiblevehicle_fmu
    finally:
        sys.path.pop(0)
    try:
        flexiblevehicle_fmu.build_vehicle_model({**FMU_PARAMETERS, **changes})
    except InputError as error:
        return f"invalid parameter: {error}"
    return None


@pytest.mark.parametrize("changes", [
    {"mach0": 0.001}, {"mach0": math.nan}, {"internal_step": 1e-7}, {"n_bending_modes": 7},
    {"n_torsion_modes": -1}, {"bending_damping_ratio": 1.0}, {"torsion_damping_ratio": -0.1},
    {"stiffness_scale": 0.0}, {"stiffness_scale": 1e7}, {"imu_station": 10.5}, {"altitude0": 90000.0},
    {"alpha0": math.inf}, {"thrust_misalignment_pitch": 0.25}, {"thrust_misalignment_yaw": -0.2000001},
    {"cg_offset_y": -0.3}, {"cg_offset_z": math.inf}, {"cg_offset_z": math.nan},
])
def test_invalid_parameters_give_the_python_fmu_messages(resources, changes):
    expected = python_fmu_message(**changes)
    assert expected is not None
    instance = make_instance(resources, **changes)
    assert instance.enter_initialization(0.0) == 0
    assert instance.exit_initialization() == 3  # FV_ERROR
    assert instance.messages[-1] == ("Error", "logStatusError", expected)
    assert instance.do_step(0.0, 1e-3) == 3
    assert math.isnan(instance.get("alpha"))


def test_build_time_parameters_refuse_other_values(resources):
    instance = make_instance(resources)
    assert instance.set("n_elements", 200) == 0 and instance.set("vehicle_file", " ") == 0
    assert instance.set("n_elements", 100) == 3
    assert "built with n_elements = 200" in instance.last_message()
    assert instance.set("vehicle_file", "other.json") == 3
    assert "vehicle_file = 'other.json' refused" in instance.last_message()
    assert instance.set("aero_model_file", "aero.json") == 3
    assert instance.get("n_elements") == 200 and instance.get("aero_model_file") == ""


def initialized(resources, **parameters):
    instance = make_instance(resources, **parameters)
    instance.enter_initialization(0.0)
    assert instance.exit_initialization() == 0, instance.messages
    return instance


def test_bad_inputs_discard_naming_the_input_and_state_stays(resources):
    instance = initialized(resources)
    before = instance.save_state()
    for name, value, text in (("air_density", math.nan, "input air_density = nan is not finite"),
                              ("wind_east", math.inf, "input wind_east = inf is not finite"),
                              ("speed_of_sound", -3.0, "input speed_of_sound = -3.0 must be > 0"),
                              ("air_density", 0.0, "input air_density = 0.0 must be > 0")):
        instance.set(name, value)
        assert instance.do_step(0.0, 1e-3) == 2  # FV_DISCARD
        assert instance.messages[-1] == ("Discard", "logStatusDiscard", f"doStep at t = 0.0 s rejected: {text}")
        instance.set(name, 1.0 if name != "speed_of_sound" else 336.0)
    instance.set("air_density", 1.1)
    assert instance.do_step(0.0, 300.0) == 2
    assert instance.last_message() == ("doStep at t = 0.0 s rejected: an interval of 300.0 s would take more than "
                                       "1000000 RK4 steps of internal_step = 0.00025 s; use shorter intervals or "
                                       "a longer step")
    assert instance.do_step(0.0, -1.0) == 3 and instance.do_step(math.nan, 1e-3) == 3
    instance.restore_state(before)
    # a state that turns non-finite: discard, the state stays at the start of the step
    # (a thrust of 1e300 N did it before the thrust input was bounded to 1e9 N; a fin deflection does)
    instance.set("fin_pitch", 1e300)
    assert instance.do_step(0.0, 1e-3) == 2
    assert instance.last_message().startswith("state became non-finite in the step from t = 0.0 s (h = 0.001 s)")
    instance.set("fin_pitch", 0.0)
    assert instance.save_state() == before  # state, time and everything else as before the step
    assert instance.set("mach0", 2.0) == 1  # fixed after initialization: warning, ignored
    assert instance.get("mach0") == 3.0


def test_state_save_and_restore_is_bit_exact(resources):
    instance = initialized(resources)
    instance.set("thrust", 9e4)
    instance.set("motor_on", True)
    for n in range(20):
        assert instance.do_step(n * 1e-3, 1e-3) == 0
    saved = instance.save_state()
    outputs = [instance.get(name) for name in ("alpha", "zeta_1", "imu_az", "aero_moment_y")]
    for n in range(20, 40):
        instance.do_step(n * 1e-3, 1e-3)
    first = instance.save_state()
    assert instance.restore_state(saved) == 0
    assert [instance.get(name) for name in ("alpha", "zeta_1", "imu_az", "aero_moment_y")] == outputs
    for n in range(20, 40):
        instance.do_step(n * 1e-3, 1e-3)
    assert instance.save_state() == first
    # a foreign or damaged block is refused
    damaged = bytearray(saved)
    damaged[0] ^= 0xFF
    assert instance.restore_state(bytes(damaged)) == 3


# --------------------------------------------------------------------------- hostile-input parity
@pytest.fixture(scope="module")
def python_vehicle():
    """The Python FlexibleVehicle FMU slave in process (defaults, initialized), and a reset."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fmu"))
    try:
        import flexiblevehicle_fmu
    finally:
        sys.path.pop(0)
    slave = flexiblevehicle_fmu.FlexibleVehicle(instance_name="reference", resources=None)
    slave.setup_experiment(0.0)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    assert slave.problem is None
    start = slave.state_dict()
    by_name = {variable.name: variable for variable in slave.vars.values()}

    def get(name):
        variable = by_name[name]
        with np.errstate(all="ignore"):  # outputs of a non-finite thrust: NaN, as the FMU returns them
            return variable.getter() if variable.getter is not None else getattr(slave, name)

    def reset():
        slave.load_state_dict(start)
        slave.log_queue.clear()
        slave.refresh_outputs()

    return slave, get, reset


def python_output_names():
    return [name for name, (_, kind, causality) in make_instance(vehicle_resources()).variables.items()
            if causality == 3]


@pytest.mark.parametrize("thrust", [-1.0, -1e-300, 1e9 * (1 + 1e-15), 1.5e9, 1e300, -math.inf])
def test_thrust_input_outside_0_to_1e9_n_is_discarded_as_python_does(resources, python_vehicle, thrust):
    """dynamics.check_inputs: thrust within [0, MAX_THRUST_N]; doStep discards naming it, the outputs
    read what the Python FMU's read (the air data that need the air inputs NaN)."""
    slave, get, reset = python_vehicle
    reset()
    slave.thrust = thrust
    instance = initialized(resources)
    before = instance.save_state()
    assert instance.set("thrust", thrust) == 0
    for name in python_output_names():
        expected, actual = get(name), instance.get(name)
        assert (math.isnan(actual) and math.isnan(expected)) or actual == pytest.approx(expected, rel=1e-12,
                                                                                        abs=1e-300), name
    assert slave.do_step(0.0, 1e-3) is False
    assert instance.do_step(0.0, 1e-3) == 2  # FV_DISCARD
    assert instance.messages[-1] == ("Discard", "logStatusDiscard", slave.log_queue[-1].msg)
    if math.isfinite(thrust):
        assert f"input thrust = {thrust:g} N must be within [0, 1e+09] N" in instance.last_message()
    instance.set("thrust", 0.0)
    assert instance.save_state() == before


@pytest.mark.parametrize("thrust", [0.0, -0.0, 1e9])
def test_thrust_input_at_the_bounds_is_flown(resources, thrust):
    instance = initialized(resources)
    instance.set("thrust", thrust)
    assert instance.do_step(0.0, 1e-3) == 0, instance.messages


@pytest.mark.parametrize("offset", [0.0, 1e-7, -4e-7])
def test_zero_airspeed_is_discarded_naming_the_wind_inputs_as_python_does(resources, python_vehicle, offset):
    """A wind equal to the vehicle's inertial velocity (within 1e-6 m/s) is refused before the step."""
    slave, get, reset = python_vehicle
    reset()
    instance = initialized(resources)
    before = instance.save_state()
    wind = [instance.get(name) for name in ("v_north", "v_east", "v_down")]
    wind[0] += offset
    for name, value in zip(("wind_north", "wind_east", "wind_down"), wind):
        instance.set(name, value)
        setattr(slave, name, value)
    assert slave.do_step(0.0, 1e-3) is False
    assert instance.do_step(0.0, 1e-3) == 2
    assert instance.messages[-1] == ("Discard", "logStatusDiscard", slave.log_queue[-1].msg)
    assert instance.last_message().startswith("doStep at t = 0.0 s rejected: the airspeed is zero (the wind inputs "
                                              "wind_north, wind_east, wind_down = 1009.3, 0, 0 m/s")
    for name in ("wind_north", "wind_east", "wind_down"):
        instance.set(name, 0.0)
    assert instance.save_state() == before
    instance.set("wind_north", wind[0] - 2e-6)  # just beyond the threshold: flown in both
    slave.wind_north = wind[0] - 2e-6
    assert slave.do_step(0.0, 1e-3) is not False
    assert instance.do_step(0.0, 1e-3) == 0


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_setting_an_output_of_the_standalone_fmu_is_an_error_in_the_python_fmus_words(standalone_provider,
                                                                                      python_vehicle, version):
    """fmu/fmi_guard.py: setting an output is fmi2Error "<name> (value reference <vr>) cannot be
    set: its causality is output"; the standalone FMU's entry layer says the same."""
    from fmpy import read_model_description

    slave, get, reset = python_vehicle
    reset()
    alpha = next(vr for vr, variable in slave.vars.items() if variable.name == "alpha")
    slave.set_real([alpha], [0.1])
    expected = slave.log_queue[-1].msg
    assert expected == f"alpha (value reference {alpha}) cannot be set: its causality is output"
    path = standalone_provider.path("FlexibleVehicle", version)
    description = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in description.modelVariables}["alpha"]
    expected = expected.replace(f"value reference {alpha})", f"value reference {vr})")  # FMI 3.0: its own
    if version == "2.0":
        from fmu_support import FmuDriver

        assert vr == alpha
        driver = FmuDriver(str(path), instance_name="standalone")
        try:
            assert driver.set("alpha", 0.1) == 3  # fmi2Error
            assert driver.messages[-1][2] == expected
        finally:
            driver.close()
        return
    from fmpy import extract
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi3 import FMU3Slave

    messages = []
    fmu = FMU3Slave(guid=description.guid, unzipDirectory=extract(str(path)),
                    modelIdentifier=description.coSimulation.modelIdentifier, instanceName="standalone")
    fmu.instantiate(loggingOn=True,
                    logMessage=lambda environment, status, category, message: messages.append(message.decode()))
    try:
        with pytest.raises(FMICallException):
            fmu.setFloat64([vr], [0.1])
        assert messages[-1] == expected
    finally:
        fmu.freeInstance()


STATE_OUTPUTS = ("north", "east", "altitude", "v_north", "v_east", "v_down", "p", "q", "r", "zeta_1", "zeta_dot_1",
                 "eta_1", "eta_dot_3", "gamma_1", "gamma_dot_1")


@pytest.mark.parametrize("ratio", [1.4, 0.3, 1.0, 2.0 * (1 + 5e-10), 3.0 * (1 - 5e-10), 2.5, 3.5, 7.0 * (1 + 2e-9),
                                   2.0 + 1e-6])
def test_substep_count_is_python_ceil_with_its_tolerance(resources, ratio):
    """integrate.substep_count: ceil(H / internal_step) sub-steps (a ratio within 1e-9 of a whole
    number counts as it): one doStep of H equals n doSteps of H / n (one sub-step each) bit for bit."""
    from flexvehicle import integrate

    internal = 2.5e-4
    step_s = ratio * internal
    n = integrate.substep_count(step_s, internal, "internal_step")
    assert n == max(1, math.ceil(ratio * (1 - 1e-9)))
    whole = initialized(resources)
    pieces = initialized(resources)
    for instance in (whole, pieces):
        instance.set("thrust", 9e4)
        instance.set("motor_on", True)
    assert whole.do_step(0.0, step_s) == 0
    for k in range(n):
        assert pieces.do_step(k * (step_s / n), step_s / n) == 0
    assert [whole.get(name) for name in STATE_OUTPUTS] == [pieces.get(name) for name in STATE_OUTPUTS]


def test_a_step_of_1_4_internal_steps_equals_the_python_fmu(resources, python_vehicle):
    """H = 1.4 internal_step: two sub-steps of 0.7 (round() took one of 1.4); the C model class and
    the Python FMU agree far closer than the one- and two-sub-step results differ."""
    slave, get, reset = python_vehicle
    reset()
    slave.thrust, slave.motor_on = 9e4, True
    instance = initialized(resources)
    instance.set("thrust", 9e4)
    instance.set("motor_on", True)
    assert slave.do_step(0.0, 3.5e-4) is not False and instance.do_step(0.0, 3.5e-4) == 0
    for name in STATE_OUTPUTS:
        assert instance.get(name) == pytest.approx(get(name), rel=1e-11, abs=1e-16), name


def test_misalignment_parameters_fly_as_the_python_fmu_does(resources):
    """The appended parameters thrust_misalignment_pitch/_yaw, cg_offset_y/_z reach the model
    (ModelOptions of the same names + unit): 20 steps of 1 ms with thrust, every state output as
    the Python FMU's to 1e-10, and different from the aligned flight."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fmu"))
    try:
        import flexiblevehicle_fmu
    finally:
        sys.path.pop(0)
    values = {"thrust_misalignment_pitch": 0.01, "thrust_misalignment_yaw": -0.02, "cg_offset_y": 0.003,
              "cg_offset_z": -0.004}
    slave = flexiblevehicle_fmu.FlexibleVehicle(instance_name="misaligned", resources=None)
    for name, value in values.items():
        setattr(slave, name, value)
    slave.setup_experiment(0.0)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    assert slave.problem is None
    by_name = {variable.name: variable for variable in slave.vars.values()}
    instance, aligned = initialized(resources, **values), initialized(resources)
    assert [instance.get(name) for name in values] == list(values.values())
    for fmu in (instance, aligned):
        fmu.set("thrust", 9e4)
        fmu.set("motor_on", True)
    slave.thrust, slave.motor_on = 9e4, True
    for k in range(20):
        assert slave.do_step(k * 1e-3, 1e-3) is not False
        assert instance.do_step(k * 1e-3, 1e-3) == 0 and aligned.do_step(k * 1e-3, 1e-3) == 0
    for name in ("q", "r", "v_east", "v_down", "zeta_1", "eta_1"):
        expected = by_name[name].getter()
        assert instance.get(name) == pytest.approx(expected, rel=1e-10, abs=1e-15), name
        assert abs(instance.get(name) - aligned.get(name)) > 1e-3 * abs(expected), name
    assert instance.set("cg_offset_z", 0.0) == 1  # fixed after initialization: a warning, ignored
    assert instance.get("cg_offset_z") == -0.004


PATH_OUTPUTS = ("flight_path_angle", "heading")


def test_path_angles_equal_velocity_angles_on_random_and_special_velocities():
    """fv_vehicle_path_angles against flexvehicle.turbulence.velocity_angles (what the Python FMU
    outputs) on 2000 random inertial velocities of scenario A's kind, any direction, and the
    special ones: vertical, at rest, signed zeros, heading at +-pi, tiny and huge."""
    from flexvehicle.turbulence import velocity_angles

    rng = np.random.default_rng(41)
    velocities = [rng.normal(0.0, 1.0, 3) * rng.choice([1.0, 30.0, 1000.0]) for _ in range(1000)]
    velocities += [np.array([rng.uniform(600, 1300), *rng.normal(0.0, 20.0, 2)]) for _ in range(1000)]
    for special in ((0.0, 0.0, 0.0), (0.0, 0.0, -5.0), (0.0, 0.0, 5.0), (-0.0, 0.0, 0.0), (-1.0, 0.0, 0.0),
                    (-1.0, -0.0, 0.0), (-1.0, 1e-300, 0.0), (1e-310, -1e-310, 1e-310), (1e300, 1e300, -1e300),
                    (3.0, 4.0, -0.0), (-700.0, -1e-12, 3.0)):
        velocities.append(np.array(special))
    worst, identical = 0.0, 0
    for v in velocities:
        state = np.concatenate([[1.0, 2.0, -3000.0], v])
        expected = velocity_angles(*v.tolist())
        actual = runtime.path_angles(state)
        identical += actual == expected
        for a, e in zip(actual, expected):
            assert math.copysign(1.0, a) == math.copysign(1.0, e), (v, a, e)  # signed zeros, +-pi alike
            worst = max(worst, abs(a - e) / max(abs(e), 1e-300))
    print(f"path angles, {len(velocities)} velocities: {identical} bit-identical pairs, "
          f"max relative error {worst:.2g}")
    assert worst <= 1e-12


def test_path_outputs_of_the_c_model_class_are_the_state_velocitys(resources):
    """flight_path_angle and heading (value references 103, 104, after every earlier variable):
    velocity_angles of the state's inertial velocity, from initialization mode on, for
    flight_path_angle0 / heading0 set; state only (an input changes nothing); NaN after a bad
    parameter, as every output."""
    from flexvehicle.turbulence import velocity_angles

    for gamma0, heading0 in ((0.0, 0.0), (0.3, 1.2), (-0.5, -2.9), (0.05, math.pi)):
        instance = make_instance(resources, flight_path_angle0=gamma0, heading0=heading0)
        assert (instance.variables["flight_path_angle"], instance.variables["heading"]) == ((103, 0, 3), (104, 0, 3))
        instance.enter_initialization(0.0)
        velocity = [instance.get(name) for name in ("v_north", "v_east", "v_down")]
        assert [instance.get(name) for name in PATH_OUTPUTS] == list(velocity_angles(*velocity))
        assert instance.exit_initialization() == 0
        instance.set("thrust", 9e4)
        for n in range(30):
            assert instance.do_step(n * 1e-3, 1e-3) == 0
            velocity = [instance.get(name) for name in ("v_north", "v_east", "v_down")]
            angles = [instance.get(name) for name in PATH_OUTPUTS]
            expected = velocity_angles(*velocity)
            assert np.allclose(angles, expected, rtol=1e-12, atol=1e-300), (angles, expected)
        # the inertial velocity's angles, not the air's: the path angles at the start are the parameters'
        # (alpha0, beta0 are relative to the air, which moves with no wind here)
        before = [instance.get(name) for name in PATH_OUTPUTS]
        instance.set("wind_north", 40.0)
        instance.set("wind_down", -7.0)
        assert [instance.get(name) for name in PATH_OUTPUTS] == before  # no direct feedthrough
    bad = make_instance(resources, mach0=0.001)
    bad.enter_initialization(0.0)
    assert bad.exit_initialization() == 3
    assert all(math.isnan(bad.get(name)) for name in PATH_OUTPUTS)


def test_path_outputs_start_at_the_initial_flight_path_angle_and_heading(resources):
    instance = make_instance(resources, flight_path_angle0=0.4, heading0=-1.1)
    instance.enter_initialization(0.0)
    assert instance.exit_initialization() == 0
    assert [instance.get(name) for name in PATH_OUTPUTS] == pytest.approx([0.4, -1.1], rel=1e-13)


# --------------------------------------------------------------------------- scenario A
def gauss_seidel_scenario_a(resources, elastic: bool, stop_s: float):
    """Scenario A with the C model class, the Python atmosphere and motor held over 1 ms steps
    (the co-simulation's Gauss-Seidel loop), recorded every 10 ms and at divergence."""
    from flexvehicle.simulate import Environment
    from flexvehicle.thrust import vehicle_a_motor
    from flexvehicle.timegrid import grid_times

    environment = Environment(vehicle_a_motor())
    instance = initialized(resources, elastic=elastic)
    time_at = grid_times(1e-3)
    names = [name for name in instance.variables if instance.variables[name][2] == 3]
    rows = []

    def set_inputs(t):
        inputs = environment.inputs(t, instance.get("altitude"))
        for name, value in zip(("thrust", "motor_on", "air_density", "speed_of_sound"), inputs[:4]):
            instance.set(name, value)

    def record(t):
        rows.append({"time": t, **{name: instance.get(name) for name in names}})

    set_inputs(0.0)
    record(0.0)
    limit = math.radians(10.0)
    n_steps = int(round(stop_s / 1e-3))
    diverged_at = None
    for n in range(1, n_steps + 1):
        t_start, t_next = time_at(n - 1), time_at(n)
        assert instance.do_step(t_start, t_next - t_start) == 0, instance.messages[-1:]
        set_inputs(t_next)
        if abs(instance.get("alpha")) > limit or abs(instance.get("beta")) > limit:
            record(t_next)
            diverged_at = t_next
            break
        if n % 10 == 0:
            record(t_next)
    return rows, diverged_at


def compare_with_monolithic(rows, run):
    from flexvehicle.turbulence import velocity_angles

    table = run.table
    assert len(rows) == len(table)
    # the Python FMU's flight_path_angle and heading: velocity_angles of the state's inertial velocity
    path = np.array([velocity_angles(*v) for v in zip(table["v_north"], table["v_east"], table["v_down"])])
    for name in rows[0]:
        if name in ("flight_path_angle", "heading"):
            expected = path[:, ("flight_path_angle", "heading").index(name)]
        elif name not in table.dtype.names:
            continue
        else:
            expected = table[name]
        actual = np.array([row[name] for row in rows])
        scale = max(float(np.max(np.abs(expected))), 1e-300)
        error = float(np.max(np.abs(actual - expected)))
        assert error <= 1e-10 * scale, (name, error, scale)


@pytest.mark.parametrize("elastic, stop_s", [(True, 10.0), (False, 5.0)])  # rigid: past burn-out
def test_scenario_a_through_the_c_model_class_equals_the_python_fmu(resources, elastic, stop_s):
    """The Python FMU reproduces the monolithic input-hold run bit for bit (tests/test_fmu_vehicle.py);
    the C model class in the same Gauss-Seidel loop agrees with it in every recorded output."""
    from flexvehicle.simulate import scenario_a, simulate

    rows, diverged_at = gauss_seidel_scenario_a(resources, elastic, stop_s)
    options = dynamics.ModelOptions(elastic=elastic)
    run = simulate(scenario_a(), options, input_hold_s=1e-3, stop_s=stop_s, model=scenario_model(None, options))
    compare_with_monolithic(rows, run)
    if elastic:
        assert run.diverged and diverged_at == run.t_end_s
        assert diverged_at == pytest.approx(4.307, abs=5e-4)
    else:
        assert diverged_at is None and not run.diverged


# --------------------------------------------------------------------------- simulate --runtime c
# The Python runs here and in test_scenario_a_through_the_c_model_class_equals_the_python_fmu take
# their model from tests/shared_results.scenario_model: the model simulate builds for itself,
# built once per options for this file (two 200-element modal analyses instead of six).
@pytest.mark.parametrize("elastic", [True, False])
def test_simulate_on_the_c_runtime_gives_the_python_results(elastic):
    """Default mode: atmosphere and thrust at every RK4 stage, the steps split at burn-out."""
    from flexvehicle.simulate import Scenario, scenario_a, simulate

    scenario = Scenario(initial=scenario_a().initial, duration_s=10.0, ignition_time_s=-3.5)  # burn-out at 0.5 s
    options = dynamics.ModelOptions(elastic=elastic)
    python = simulate(scenario, options, stop_s=0.8, model=scenario_model(scenario, options))
    c_run = simulate(scenario, options, stop_s=0.8, runtime="c")
    assert_tables_agree(c_run.table, python.table)
    assert (c_run.diverged, c_run.t_end_s, c_run.reason) == (python.diverged, python.t_end_s, python.reason)
    assert c_run.settings["runtime"] == "c"


def test_simulate_on_the_c_runtime_closed_loop_and_divergence_reason():
    from flexvehicle.autopilot import AutopilotParameters
    from dataclasses import replace

    from flexvehicle.simulate import scenario_a, simulate

    autopilot = AutopilotParameters(rate_gain_s=0.05, sample_period_s=1e-3)
    python = simulate(scenario_a(), stop_s=0.3, autopilot=autopilot, model=scenario_model())
    c_run = simulate(scenario_a(), stop_s=0.3, autopilot=autopilot, runtime="c")
    assert_tables_agree(c_run.table, python.table)
    # a tight alpha limit stops both runs at the same step with the same message
    scenario = replace(scenario_a(), alpha_limit_deg=0.9)
    python = simulate(scenario, stop_s=1.0, model=scenario_model(scenario))
    c_run = simulate(scenario, stop_s=1.0, runtime="c")
    assert python.diverged and (c_run.t_end_s, c_run.reason) == (python.t_end_s, python.reason)
    assert_tables_agree(c_run.table, python.table)


def test_cli_simulate_runtime_c_writes_the_same_csv(tmp_path):
    """``simulate --runtime c`` writes the Python run's CSV and the same files. 40 elements: the
    same code paths (the CLI, the model's export to the C runtime, every output file) without
    the default 200 elements' modal analyses (0.2-0.6 s of CPU each, three of them; 40 elements:
    0.02 s); the default element count flies on the C runtime in the tests above."""
    from flexvehicle.cli import main

    for runtime in ("python", "c"):
        assert main(["simulate", "--elastic", "--stop", "0.1", "--elements", "40", "--runtime", runtime,
                     "--out", str(tmp_path / runtime)]) == 0
    python_lines = (tmp_path / "python" / "elastic.csv").read_text().splitlines()
    c_lines = (tmp_path / "c" / "elastic.csv").read_text().splitlines()
    assert c_lines[0] == python_lines[0] and len(c_lines) == len(python_lines)
    python_values = np.array([[float(v) for v in line.split(",")] for line in python_lines[1:]])
    c_values = np.array([[float(v) for v in line.split(",")] for line in c_lines[1:]])
    scale = np.maximum(np.abs(python_values).max(axis=0), 1e-300)
    assert np.all(np.abs(c_values - python_values) <= 1e-10 * scale)
    assert sorted(p.name for p in (tmp_path / "c").iterdir()) == sorted(p.name for p in (tmp_path / "python").iterdir())


def test_simulate_runtime_c_refuses_what_it_does_not_carry():
    from flexvehicle.simulate import simulate

    with pytest.raises(InputError, match="at most 6 bending modes per plane and 3 torsion modes; the options ask for 7 \\+ 1"):
        simulate(None, dynamics.ModelOptions(n_bending_modes=7), stop_s=0.01, runtime="c")
    with pytest.raises(InputError, match="runtime = 'fortran' must be 'python' or 'c'"):
        simulate(None, stop_s=0.01, runtime="fortran")
    # turbulence and gusts fly on the C runtime too: tests/test_runtime_wind.py


def test_another_vehicle_with_a_fixed_lift_part_and_a_point_part():
    """The export is general: a third lift part with a fixed fraction and a concentrated (point)
    part move the weights and integrals; the C code follows the Python model."""
    from flexvehicle.vehicle import vehicle_a, vehicle_from_dict

    data = vehicle_a().to_dict()
    data["lift_parts"] = [
        {"name": "nose", "shape": "ramp_up", "start_m": 0.0, "end_m": 1.5},
        {"name": "body", "shape": "uniform", "start_m": 1.5, "end_m": 9.4, "fixed_fraction": 0.15},
        {"name": "tail", "shape": "point", "start_m": 9.7, "end_m": 9.7},
    ]
    data["imu_station_m"] = 3.3
    vehicle = vehicle_from_dict(data)
    export = runtime_data.build_export_model(vehicle, None, 120)
    blob = vehicle_data(export)
    for options in ({"n_elements": 120}, {"n_elements": 120, "n_bending_modes": 5, "n_torsion_modes": 2}):
        python = dynamics.build_model(vehicle, None, dynamics.ModelOptions(**options))
        c_model = CVehicleModel(dynamics.ModelOptions(**options), blob)
        assert c_model.lift_part_weights(3.3) == pytest.approx(python.lift_part_weights(3.3), rel=1e-15)
        assert_rhs_agree(python, c_model, np.random.default_rng(9), 100)
    with pytest.raises(InputError, match="n_elements = 200: the data was exported with 120"):
        CVehicleModel(dynamics.ModelOptions(), blob)
