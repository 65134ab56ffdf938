"""In-process binding of the C vehicle model (``native/runtime/vehicle_*.c``), no FMI in between.

:func:`vehicle_data` exports a model's constants (:mod:`flexvehicle.runtime_data`);
:class:`CVehicleModel` hands those bytes to the C code (from memory) and calls its right-hand
side, RK4 step, outputs and initial state with the arguments of
:class:`flexvehicle.dynamics.FlexibleVehicleModel`, so that tests compare the two and
``flexvehicle simulate --runtime c`` runs on it. :func:`vehicle_resources` writes the data file
into a cache folder laid out like an FMU's ``resources`` (for
``ModelInstance("fv_flexible_vehicle_class", folder)``, the FMU adapter itself).
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import math
import os
import tempfile
from pathlib import Path

import numpy as np

from .. import dynamics, runtime_data, structure
from .. import vehicle as vehicle_module
from ..errors import InputError
from .library import _cache_root, library

_D, _I, _P = ctypes.c_double, ctypes.c_int, ctypes.c_void_p
_DP = ctypes.POINTER(ctypes.c_double)
#: Sizes of the C arrays (vehicle.h).
MAX_STATE = 13 + 4 * dynamics.MAX_BENDING_MODES + 2 * dynamics.MAX_TORSION_MODES
N_OUTPUTS = 40
_LATER_OUTPUTS = ("nose_deflection_z", "nose_deflection_y", "nose_twist", "static_margin", "aero_force_x",
                  "aero_force_y", "aero_force_z", "aero_moment_x", "aero_moment_y", "aero_moment_z", "imu_p",
                  "imu_q", "imu_r", "imu_ax", "imu_ay", "imu_az")


class _Options(ctypes.Structure):
    _fields_ = [("n", _I), ("nt", _I), ("bending_damping", _D), ("torsion_damping", _D),
                ("stiffness_scale", _D), ("imu_station", _D), ("axial_force_follower", _I),
                ("geometric_stiffness", _I), ("thrust_misalignment_pitch", _D), ("thrust_misalignment_yaw", _D),
                ("cg_offset_y", _D), ("cg_offset_z", _D)]


class _Inputs(ctypes.Structure):
    _fields_ = [("thrust", _D), ("motor_on", _I), ("air_density", _D), ("speed_of_sound", _D),
                ("wind_north", _D), ("wind_east", _D), ("wind_down", _D), ("fin_pitch", _D),
                ("fin_yaw", _D), ("fin_roll", _D)]


class _Conditions(ctypes.Structure):
    _fields_ = [(name, _D) for name in ("altitude", "mach", "flight_path_angle", "heading", "alpha", "beta",
                                        "roll", "p", "q", "r", "north", "east")]


class _ThrustCurve(ctypes.Structure):  # fv_thrust_curve (thrust.h)
    _fields_ = [("is_table", _I), ("n_points", ctypes.c_size_t), ("time_s", _DP), ("thrust_n", _DP),
                ("constant_thrust_n", _D), ("start_s", _D), ("end_s", _D), ("thrust_scale", _D),
                ("ignition_time_s", _D)]


class _Environment(ctypes.Structure):
    _fields_ = [("thrust", _ThrustCurve), ("temperature_offset", _D), ("wind", _D * 3),
                ("breakpoints", _DP), ("n_breakpoints", _I), ("variable_mass", _P)]


class CEnvironment:
    """:class:`flexvehicle.simulate.Environment` for the C stepper (US 1976 + dT, motor, wind)."""

    def __init__(self, environment):
        from ..atmosphere import _check_temperature_offset

        curve = environment.thrust_curve
        _check_temperature_offset(environment.temperature_offset_k)  # the message Python gives
        self._times = np.ascontiguousarray(curve.time_s, dtype=float)
        self._thrusts = np.ascontiguousarray(curve.curve_thrust_n, dtype=float)
        self._breakpoints = np.ascontiguousarray(sorted(curve.breakpoints_s), dtype=float)
        self.struct = _Environment(
            _ThrustCurve(0 if curve.kind == "constant" else 1, len(self._times),
                         _pointer(self._times) if curve.kind != "constant" else None,
                         _pointer(self._thrusts) if curve.kind != "constant" else None,
                         float(self._thrusts[0]), float(self._times[0]), float(self._times[-1]),
                         float(curve.thrust_scale), float(curve.ignition_time_s)),
            float(environment.temperature_offset_k), (_D * 3)(*environment.wind_ned_m_s),
            _pointer(self._breakpoints), len(self._breakpoints), None)


@functools.lru_cache(maxsize=1)
def _functions() -> ctypes.CDLL:
    lib = library()
    signatures = {
        "fv_vehicle_model_new": (_P, [ctypes.c_char_p, ctypes.c_size_t, ctypes.POINTER(_Options),
                                      ctypes.c_char_p, ctypes.c_size_t]),
        "fv_vehicle_model_free": (None, [_P]),
        "fv_vehicle_model_size": (_I, [_P]),
        "fv_vehicle_model_term_count": (_I, [_P]),
        "fv_vehicle_model_term_matrices": (None, [_P, _DP]),
        "fv_vehicle_rhs": (None, [_P, _DP, ctypes.POINTER(_Inputs), _DP]),
        "fv_vehicle_step": (None, [_P, _DP, _D, ctypes.POINTER(_Inputs)]),
        "fv_vehicle_steps": (None, [_P, _DP, _D, _I, ctypes.POINTER(_Inputs)]),
        "fv_vehicle_outputs": (None, [_P, _DP, ctypes.POINTER(_Inputs), _DP]),
        "fv_vehicle_imu_rates": (None, [_P, _DP, _DP]),
        "fv_vehicle_path_angles": (None, [_DP, _DP]),
        "fv_vehicle_initial_state": (None, [_P, ctypes.POINTER(_Conditions), _D, _DP]),
        "fv_vehicle_lift_part_weights": (None, [_P, _D, _DP]),
        "fv_vehicle_us1976": (_I, [_D, _D, _DP, _DP]),
        "fv_vehicle_repr": (None, [ctypes.c_char_p, ctypes.c_size_t, _D]),
        "fv_vehicle_run": (_I, [_P, ctypes.POINTER(_Environment), _DP, _DP, _I, _D, ctypes.POINTER(_I)]),
        "fv_vehicle_load_station_size": (ctypes.c_size_t, []),
        "fv_vehicle_load_station_setup": (_I, [_P, _D, _P, ctypes.c_char_p, ctypes.c_size_t]),
        "fv_vehicle_loads": (None, [_P, _P, _I, _DP, ctypes.POINTER(_Inputs), _DP]),
        "fv_vehicle_vm_new": (_P, [ctypes.c_char_p, ctypes.c_size_t, ctypes.POINTER(_Options), _D,
                                   ctypes.c_char_p, ctypes.c_size_t]),
        "fv_vehicle_vm_free": (None, [_P]),
        "fv_vehicle_vm_size": (_I, [_P]),
        "fv_vehicle_vm_fraction_count": (_I, [_P]),
        "fv_vehicle_vm_rhs": (None, [_P, _DP, ctypes.POINTER(_Inputs), _D, _D, _DP]),
        "fv_vehicle_vm_steps": (None, [_P, _DP, _D, _D, _I, ctypes.POINTER(_Inputs), _D, _D]),
        "fv_vehicle_vm_outputs": (None, [_P, _DP, ctypes.POINTER(_Inputs), _D, _DP]),
        "fv_vehicle_vm_imu_rates": (None, [_P, _DP, _D, _DP]),
        "fv_vehicle_vm_run": (_I, [_P, ctypes.POINTER(_Environment), _DP, _DP, _I, _D, ctypes.POINTER(_I)]),
        "fv_vehicle_impulse_ns": (_D, [ctypes.POINTER(_ThrustCurve), _D]),
        "fv_vehicle_vm_load_stations_size": (ctypes.c_size_t, [_P, _I]),
        "fv_vehicle_vm_load_stations_setup": (_I, [_P, _DP, _I, _P, ctypes.c_char_p, ctypes.c_size_t]),
        "fv_vehicle_vm_loads": (None, [_P, _P, _I, _DP, ctypes.POINTER(_Inputs), _D, _DP]),
    }
    for name, (result, arguments) in signatures.items():
        function = getattr(lib, name)
        function.restype = result
        function.argtypes = arguments
    return lib


def vehicle_data(model: dynamics.FlexibleVehicleModel | None = None, *, vehicle_file: str = "",
                 aero_model_file: str = "") -> bytes:
    """The data file's bytes of a model built for export (vehicle A by default).

    ``model`` must carry the largest mode counts (:func:`flexvehicle.runtime_data.build_export_model`);
    without it the default export of vehicle A is built (and cached).
    """
    if model is None:
        return _default_vehicle_data()
    return runtime_data.export_vehicle_data(model, vehicle_file=vehicle_file, aero_model_file=aero_model_file)


@functools.lru_cache(maxsize=1)
def _default_vehicle_data() -> bytes:
    return runtime_data.export_vehicle_data(runtime_data.build_export_model())


def vehicle_resources(data: bytes | None = None) -> Path:
    """A folder holding ``vehicle.fvd`` with ``data`` (an FMU's ``resources``), cached by content."""
    data = _default_vehicle_data() if data is None else data
    folder = _cache_root() / f"vehicle-{hashlib.sha256(data).hexdigest()[:16]}"
    target = folder / runtime_data.DATA_FILE_NAME
    if not target.is_file():
        folder.mkdir(parents=True, exist_ok=True)
        handle, partial = tempfile.mkstemp(prefix=".data-", dir=folder)
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
        os.replace(partial, target)
    return folder


def _inputs(inputs: dynamics.FlightInputs) -> _Inputs:
    return _Inputs(float(inputs.thrust_n), 1 if inputs.motor_on else 0, float(inputs.air_density_kg_m3),
                   float(inputs.speed_of_sound_m_s), float(inputs.wind_north_m_s), float(inputs.wind_east_m_s),
                   float(inputs.wind_down_m_s), float(inputs.fin_pitch_rad), float(inputs.fin_yaw_rad),
                   float(inputs.fin_roll_rad))


def _pointer(array: np.ndarray):
    return array.ctypes.data_as(_DP)


class CVehicleModel:
    """The C model of a parameter set: the counterpart of a FlexibleVehicleModel.

    Parameters
    ----------
    options : flexvehicle.dynamics.ModelOptions, optional
        Run-time options (modes up to 6 + 3, damping, stiffness scale, sensor station, axial
        options); ``n_elements`` must be the exported one; ``paper_diagonal`` and
        ``gravity = False`` are not part of the C runtime.
    data : bytes, optional
        The exported data (:func:`vehicle_data`); vehicle A by default.

    Raises
    ------
    InputError
        When the C code refuses the data or the options.
    """

    def __init__(self, options: dynamics.ModelOptions | None = None, data: bytes | None = None):
        options = (options or dynamics.ModelOptions()).validated()
        if options.paper_diagonal or not options.gravity:
            raise InputError("the C runtime carries neither paper_diagonal nor gravity = False")
        data = _default_vehicle_data() if data is None else bytes(data)
        records = runtime_data.decode_records(data)
        built_elements = int(records["sizes"][2])
        if options.n_elements != built_elements:
            raise InputError(f"n_elements = {options.n_elements}: the data was exported with {built_elements}")
        damping = records["damping"]
        n, nt = options.modes
        imu = float(records["stations"][3]) if options.imu_station_m is None else float(options.imu_station_m)
        self.options = options
        self.layout = dynamics.StateLayout(n, nt)
        c_options = _Options(
            n, nt,
            float(damping[0] if options.bending_damping_ratio is None else options.bending_damping_ratio),
            float(damping[1] if options.torsion_damping_ratio is None else options.torsion_damping_ratio),
            float(options.stiffness_scale), imu,
            1 if options.axial_force_follower else 0, 1 if options.geometric_stiffness else 0,
            float(options.thrust_misalignment_pitch_rad), float(options.thrust_misalignment_yaw_rad),
            float(options.cg_offset_y_m), float(options.cg_offset_z_m))
        self._lib = _functions()
        self._c_options = c_options
        error = ctypes.create_string_buffer(1024)
        self._data = data
        self._handle = self._lib.fv_vehicle_model_new(data, len(data), ctypes.byref(c_options), error, len(error))
        if not self._handle:
            raise InputError(f"C vehicle model: {error.value.decode('utf-8', 'replace')}")
        self.size = self._lib.fv_vehicle_model_size(self._handle)
        self.n_terms = self._lib.fv_vehicle_model_term_count(self._handle)
        self._state = np.zeros(MAX_STATE)
        self._derivative = np.zeros(MAX_STATE)
        self._outputs = np.zeros(N_OUTPUTS)

    def close(self) -> None:
        if getattr(self, "_handle", None):
            self._lib.fv_vehicle_model_free(self._handle)
            self._handle = None

    def __del__(self):
        try:
            self.close()
        except Exception:  # interpreter shutdown
            pass

    def _load(self, state) -> np.ndarray:
        state = np.asarray(state, dtype=float)
        if state.shape != (self.size,):
            raise ValueError(f"state of shape {state.shape}; the model has {self.size} elements")
        self._state[:self.size] = state
        return self._state

    def rhs(self, t: float, state, inputs: dynamics.FlightInputs) -> np.ndarray:
        """Time derivative of the state (:meth:`FlexibleVehicleModel.rhs`)."""
        x = self._load(state)
        c_inputs = _inputs(inputs)
        self._lib.fv_vehicle_rhs(self._handle, _pointer(x), ctypes.byref(c_inputs), _pointer(self._derivative))
        return self._derivative[:self.size].copy()

    def step(self, t: float, state, h: float, inputs: dynamics.FlightInputs, n_steps: int = 1) -> np.ndarray:
        """``n_steps`` RK4 steps of ``h`` with the inputs held (:meth:`FlexibleVehicleModel.step`)."""
        x = self._load(state)
        c_inputs = _inputs(inputs)
        self._lib.fv_vehicle_steps(self._handle, _pointer(x), float(h), int(n_steps), ctypes.byref(c_inputs))
        return x[:self.size].copy()

    def outputs(self, state, inputs: dynamics.FlightInputs) -> dict[str, float]:
        """The derived outputs (:meth:`FlexibleVehicleModel.outputs`), modal coordinates included."""
        x = self._load(state)
        c_inputs = _inputs(inputs)
        self._lib.fv_vehicle_outputs(self._handle, _pointer(x), ctypes.byref(c_inputs), _pointer(self._outputs))
        result = dict(zip(dynamics.OUTPUT_UNITS, self._outputs.tolist()))
        ordered = {name: result[name] for name in list(dynamics.OUTPUT_UNITS)[:24]}
        for name, value in zip(self.layout.names[13:], x[13:self.size].tolist()):
            ordered[name] = value
        for name in _LATER_OUTPUTS:  # the order of FlexibleVehicleModel.outputs (CSV columns)
            ordered[name] = result[name]
        return ordered

    def run(self, environment: CEnvironment, state, times, limit_rad: float) -> tuple[np.ndarray, int, int]:
        """Staged RK4 steps over the grid ``times`` (the monolithic default mode, in C).

        Returns the state reached, the number of steps completed and why the run stopped (0 all
        steps done, 1 the altitude left the atmosphere model (state at the start of that step),
        2 the state turned non-finite, 3 |alpha| or |beta| beyond ``limit_rad``).
        """
        x = self._load(state)
        grid = np.ascontiguousarray(times, dtype=float)
        reason = _I()
        done = self._lib.fv_vehicle_run(self._handle, ctypes.byref(environment.struct), _pointer(x),
                                        _pointer(grid), len(grid) - 1, float(limit_rad), ctypes.byref(reason))
        return x[:self.size].copy(), int(done), int(reason.value)

    def imu_rates(self, state) -> tuple[float, float, float]:
        x = self._load(state)
        rates = np.zeros(3)
        self._lib.fv_vehicle_imu_rates(self._handle, _pointer(x), _pointer(rates))
        return tuple(rates.tolist())

    def lift_part_weights(self, mach: float) -> list[float]:
        weights = np.zeros(8)
        self._lib.fv_vehicle_lift_part_weights(self._handle, float(mach), _pointer(weights))
        return weights[:len(runtime_data.decode_records(self._data)["part_fixed"])].tolist()

    def term_matrices(self) -> np.ndarray:
        """The assembled term matrices (K, n_out, n_y): :attr:`FlexibleVehicleModel.term_matrices`."""
        n, nt = self.layout.n_bending, self.layout.n_torsion
        shape = (self.n_terms, 2 * n + nt + 4, 4 * n + 2 * nt + 5)
        out = np.zeros(shape)
        self._lib.fv_vehicle_model_term_matrices(self._handle, _pointer(out))
        return out

    def load_model(self, stations_m) -> "CLoadModel":
        """The internal loads at fixed stations on the C runtime (:class:`flexvehicle.loads.LoadModel`)."""
        return CLoadModel(self, stations_m)

    def initial_state(self, conditions: dynamics.InitialConditions, speed_of_sound_m_s: float) -> np.ndarray:
        """:meth:`FlexibleVehicleModel.initial_state` without wind."""
        c = conditions.validated()
        c_conditions = _Conditions(c.altitude_m, c.mach, c.flight_path_angle_rad, c.heading_rad, c.alpha_rad,
                                   c.beta_rad, c.roll_rad, c.p_rad_s, c.q_rad_s, c.r_rad_s, c.north_m, c.east_m)
        state = np.zeros(MAX_STATE)
        self._lib.fv_vehicle_initial_state(self._handle, ctypes.byref(c_conditions), float(speed_of_sound_m_s),
                                           _pointer(state))
        return state[:self.size].copy()


class CLoadModel:
    """Force-summation internal loads at fixed stations, computed by ``native/runtime/vehicle_loads.c``
    (SPEC section 12): the counterpart of :class:`flexvehicle.loads.LoadModel` with the same
    :meth:`loads` (an :class:`flexvehicle.loads.InternalLoads` of arrays over the stations).

    Parameters
    ----------
    model : CVehicleModel
    stations_m : array_like
        Cut stations [m] in [0, L] (checked as :func:`flexvehicle.loads.check_stations` does).
    """

    def __init__(self, model: CVehicleModel, stations_m):
        from ..loads import check_stations

        records = runtime_data.decode_records(model._data)
        self.model = model
        self.stations_m = check_stations(stations_m, float(records["reference"][2]))
        lib = model._lib
        size = int(lib.fv_vehicle_load_station_size())
        self._buffer = ctypes.create_string_buffer(size * self.stations_m.size)
        base = ctypes.addressof(self._buffer)
        error = ctypes.create_string_buffer(512)
        for k, station in enumerate(self.stations_m.tolist()):
            if lib.fv_vehicle_load_station_setup(model._handle, station, base + k * size, error, len(error)) != 0:
                raise InputError(f"C internal loads at {station:g} m: {error.value.decode('utf-8', 'replace')}")
        self._out = np.zeros(6 * self.stations_m.size)

    def loads(self, state, inputs: dynamics.FlightInputs):
        """Internal loads at the stations (:meth:`flexvehicle.loads.LoadModel.loads`)."""
        from ..loads import InternalLoads

        model = self.model
        x = model._load(state)
        c_inputs = _inputs(inputs)
        model._lib.fv_vehicle_loads(model._handle, ctypes.addressof(self._buffer), self.stations_m.size, _pointer(x),
                                    ctypes.byref(c_inputs), _pointer(self._out))
        table = self._out.reshape(self.stations_m.size, 6)
        return InternalLoads(*(table[:, c].copy() for c in range(6)))


def us1976(altitude_m: float, temperature_offset_k: float = 0.0) -> tuple[float, float]:
    """(density, speed of sound) of the C atmosphere helper; ``math.nan`` pair out of range."""
    density, speed = _D(), _D()
    if _functions().fv_vehicle_us1976(float(altitude_m), float(temperature_offset_k), ctypes.byref(density),
                                      ctypes.byref(speed)) != 0:
        return math.nan, math.nan
    return density.value, speed.value


def path_angles(state) -> tuple[float, float]:
    """``fv_vehicle_path_angles``: (flight path angle, heading) [rad] of the inertial velocity
    ``state[3:6]`` (the FlexibleVehicle FMU's outputs; :func:`flexvehicle.turbulence.velocity_angles`)."""
    x = np.ascontiguousarray(np.asarray(state, dtype=float)[:6])
    if x.shape != (6,):
        raise InputError(f"a vehicle state has at least 6 elements, not {x.size}")
    angles = np.zeros(2)
    _functions().fv_vehicle_path_angles(_pointer(x), _pointer(angles))
    return float(angles[0]), float(angles[1])


def python_repr(value: float) -> str:
    """The C code's rendering of a float in messages (meant to equal Python's ``repr``)."""
    buffer = ctypes.create_string_buffer(64)
    _functions().fv_vehicle_repr(buffer, len(buffer), float(value))
    return buffer.value.decode()


@functools.lru_cache(maxsize=4)
def _export_modal(vehicle, n_elements: int):
    """The export model's modal analysis (6 + 3 modes, stiffness scale 1): it depends on the
    vehicle and the mesh only, so runs that change only the aerodynamic model share it."""
    return structure.modal_analysis(vehicle, n_bending=dynamics.MAX_BENDING_MODES,
                                    n_torsion=dynamics.MAX_TORSION_MODES, n_elements=n_elements,
                                    stiffness_scale=1.0)


#: Export modal analyses computed elsewhere (a Monte Carlo driver's, shipped to Dask workers whose
#: single-threaded BLAS would give other last bits): (vehicle, n_elements) -> ModalModel.
_INSTALLED_EXPORT_MODALS: dict = {}


def export_modal(vehicle, n_elements: int = 200):
    """The export model's modal analysis of a vehicle (6 + 3 modes, stiffness scale 1): the
    installed one (:func:`install_export_modal`) or computed here (cached)."""
    installed = _INSTALLED_EXPORT_MODALS.get((vehicle, int(n_elements)))
    return installed if installed is not None else _export_modal(vehicle, int(n_elements))


def install_export_modal(vehicle, n_elements: int, modal) -> None:
    """Use ``modal`` as the export modal analysis of ``vehicle`` (so that every process of a
    Monte Carlo set flies the same exported data bit for bit, whatever its BLAS threads)."""
    key = (vehicle, int(n_elements))
    if _INSTALLED_EXPORT_MODALS.get(key) is not modal:
        _INSTALLED_EXPORT_MODALS[key] = modal
        _export_for.cache_clear()
        _export_data_for.cache_clear()


@functools.lru_cache(maxsize=4)
def _export_for(vehicle, aero, n_elements: int) -> dynamics.FlexibleVehicleModel:
    if vehicle is None:
        vehicle = vehicle_module.vehicle_a()
    return runtime_data.build_export_model(vehicle, aero, n_elements, modal=export_modal(vehicle, n_elements))


def export_model_for(vehicle, aero, n_elements: int = 200) -> dynamics.FlexibleVehicleModel:
    """The export model (6 + 3 modes, stiffness scale 1) of a vehicle and aerodynamic model (cached)."""
    return _export_for(vehicle, aero, int(n_elements))


@functools.lru_cache(maxsize=4)
def _export_data_for(vehicle, aero, n_elements: int) -> bytes:
    return vehicle_data(_export_for(vehicle, aero, n_elements))


def c_model_for(model: dynamics.FlexibleVehicleModel) -> CVehicleModel:
    """The C counterpart of a Python model: its vehicle, aerodynamic model and options."""
    return CVehicleModel(model.options, _export_data_for(model.vehicle, model.aero, int(model.options.n_elements)))


# ---------------------------------------------------------------------------------------------
# Variable mass (SPEC section 12): native/runtime/vehicle_mass.c
# ---------------------------------------------------------------------------------------------
#: The outputs of :meth:`flexvehicle.propellant.VariableMassModel.outputs` beyond the constant-mass ones.
VARIABLE_MASS_OUTPUTS = ("burned_fraction", "mass", "cg_station", "inertia_pitch", "jet_damping")


class CVariableMassModel(CVehicleModel):
    """The C counterpart of a :class:`flexvehicle.propellant.VariableMassModel`.

    Parameters
    ----------
    options : flexvehicle.dynamics.ModelOptions, optional
        As :class:`CVehicleModel`.
    data : bytes
        Exported data with the ``vm_*`` records (:func:`variable_mass_data`).
    total_impulse_ns : float
        ``I_total`` of the motor as flown [N s].

    The constant-mass methods of :class:`CVehicleModel` are those of the data's constant-mass
    records; the methods below take the burned fraction.
    """

    def __init__(self, options: dynamics.ModelOptions | None = None, data: bytes | None = None, *,
                 total_impulse_ns: float):
        if data is None:
            raise InputError("variable mass: give the exported data with the vm_* records")
        super().__init__(options, data)
        error = ctypes.create_string_buffer(1024)
        self.total_impulse_ns = float(total_impulse_ns)
        self._vm = self._lib.fv_vehicle_vm_new(self._data, len(self._data), ctypes.byref(self._c_options),
                                               self.total_impulse_ns, error, len(error))
        if not self._vm:
            raise InputError(f"C vehicle model: {error.value.decode('utf-8', 'replace')}")
        self.n_fractions = self._lib.fv_vehicle_vm_fraction_count(self._vm)
        self._vm_outputs = np.zeros(N_OUTPUTS + len(VARIABLE_MASS_OUTPUTS))

    def close(self) -> None:
        if getattr(self, "_vm", None):
            self._lib.fv_vehicle_vm_free(self._vm)
            self._vm = None
        super().close()

    def rhs(self, t: float, state, inputs: dynamics.FlightInputs, burned_fraction: float = 0.0,
            burn_rate_per_s: float | None = None) -> np.ndarray:
        """:meth:`flexvehicle.propellant.VariableMassModel.rhs`."""
        x = self._load(state)
        rate = math.nan if burn_rate_per_s is None else float(burn_rate_per_s)
        self._lib.fv_vehicle_vm_rhs(self._vm, _pointer(x), ctypes.byref(_inputs(inputs)), float(burned_fraction),
                                    rate, _pointer(self._derivative))
        return self._derivative[:self.size].copy()

    def step(self, t: float, state, h: float, inputs: dynamics.FlightInputs, burned_fraction: float = 0.0,
             burn_rate_per_s: float = 0.0, n_steps: int = 1) -> np.ndarray:
        """``n_steps`` RK4 steps of ``h`` from ``t``, the k-th as
        ``VariableMassModel.step(t + k h, state, h, inputs, f + rate k h, rate)``."""
        x = self._load(state)
        self._lib.fv_vehicle_vm_steps(self._vm, _pointer(x), float(t), float(h), int(n_steps),
                                      ctypes.byref(_inputs(inputs)), float(burned_fraction), float(burn_rate_per_s))
        return x[:self.size].copy()

    def outputs(self, state, inputs: dynamics.FlightInputs, burned_fraction: float = 0.0) -> dict[str, float]:
        """:meth:`flexvehicle.propellant.VariableMassModel.outputs`."""
        x = self._load(state)
        values = self._vm_outputs
        self._lib.fv_vehicle_vm_outputs(self._vm, _pointer(x), ctypes.byref(_inputs(inputs)), float(burned_fraction),
                                        _pointer(values))
        result = dict(zip(dynamics.OUTPUT_UNITS, values[:N_OUTPUTS].tolist()))
        ordered = {name: result[name] for name in list(dynamics.OUTPUT_UNITS)[:24]}
        for name, value in zip(self.layout.names[13:], x[13:self.size].tolist()):
            ordered[name] = value
        for name in _LATER_OUTPUTS:
            ordered[name] = result[name]
        ordered.update(zip(VARIABLE_MASS_OUTPUTS, values[N_OUTPUTS:].tolist()))
        return ordered

    def imu_rates(self, state, burned_fraction: float = 0.0) -> tuple[float, float, float]:
        x = self._load(state)
        rates = np.zeros(3)
        self._lib.fv_vehicle_vm_imu_rates(self._vm, _pointer(x), float(burned_fraction), _pointer(rates))
        return tuple(rates.tolist())

    @property
    def fractions(self) -> list[float]:
        """The burned fractions of the quasi-steady models (the data's ``vm_fractions``)."""
        return runtime_data.decode_records(self._data)["vm_fractions"].tolist()

    def variable_load_model(self, stations_m) -> "CVariableMassLoadModel":
        """The internal loads of the burning vehicle at fixed stations on the C runtime
        (:class:`flexvehicle.loads.LoadRecorder` with ``fractions``)."""
        return CVariableMassLoadModel(self, stations_m)

    def run(self, environment: CEnvironment, state, times, limit_rad: float) -> tuple[np.ndarray, int, int]:
        """:meth:`CVehicleModel.run` with the propellant burning at ``f(t) = impulse(t) / I_total``."""
        x = self._load(state)
        grid = np.ascontiguousarray(times, dtype=float)
        reason = _I()
        done = self._lib.fv_vehicle_vm_run(self._vm, ctypes.byref(environment.struct), _pointer(x),
                                           _pointer(grid), len(grid) - 1, float(limit_rad), ctypes.byref(reason))
        return x[:self.size].copy(), int(done), int(reason.value)


class CVariableMassLoadModel:
    """Force-summation internal loads of the burning vehicle at fixed stations, computed by
    ``fv_vehicle_vm_loads`` (``native/runtime/vehicle_mass.c``, SPEC section 12): the C
    :class:`flexvehicle.runtime.vehicle.CLoadModel` of every quasi-steady model (each with its
    fraction's m(s) and i_x(s), the data's ``vm_element_mass`` and ``vm_element_roll_inertia``),
    and the loads of the two around the burned fraction blended linearly, the fraction clipped to
    [0, 1]: :meth:`flexvehicle.loads.LoadRecorder.loads` with ``fractions``.

    Parameters
    ----------
    model : CVariableMassModel
    stations_m : array_like
        Cut stations [m] in [0, L].
    """

    def __init__(self, model: CVariableMassModel, stations_m):
        from ..loads import check_stations

        records = runtime_data.decode_records(model._data)
        self.model = model
        self.stations_m = check_stations(stations_m, float(records["reference"][2]))
        lib = model._lib
        k = self.stations_m.size
        self._stations = np.ascontiguousarray(self.stations_m, dtype=float)
        self._buffer = ctypes.create_string_buffer(int(lib.fv_vehicle_vm_load_stations_size(model._vm, k)))
        error = ctypes.create_string_buffer(512)
        if lib.fv_vehicle_vm_load_stations_setup(model._vm, _pointer(self._stations), k,
                                                 ctypes.addressof(self._buffer), error, len(error)) != 0:
            raise InputError(f"C internal loads of the burn: {error.value.decode('utf-8', 'replace')}")
        self._out = np.zeros(6 * k)

    def loads(self, state, inputs: dynamics.FlightInputs, burned_fraction: float = 0.0):
        """Internal loads at the stations at ``burned_fraction`` (an :class:`flexvehicle.loads.InternalLoads`)."""
        from ..loads import InternalLoads

        model = self.model
        x = model._load(state)
        model._lib.fv_vehicle_vm_loads(model._vm, ctypes.addressof(self._buffer), self.stations_m.size, _pointer(x),
                                       ctypes.byref(_inputs(inputs)), float(burned_fraction), _pointer(self._out))
        table = self._out.reshape(self.stations_m.size, 6)
        return InternalLoads(*(table[:, c].copy() for c in range(6)))


def impulse_ns(environment: CEnvironment, t_s: float) -> float:
    """``fv_vehicle_impulse_ns``: the impulse [N s] the environment's motor has delivered by ``t_s``."""
    return float(_functions().fv_vehicle_impulse_ns(ctypes.byref(environment.struct.thrust), float(t_s)))


@functools.lru_cache(maxsize=4)
def _variable_mass_data_for(vehicle, aero, n_elements: int, n_fractions: int) -> bytes:
    loaded = vehicle.at_burned_fraction(0.0)
    base = runtime_data.vehicle_records(_export_for(loaded, aero, n_elements))
    records = base + runtime_data.variable_mass_records(loaded, aero, n_elements, n_fractions, base_records=base)
    return runtime_data.encode_records(records)


def variable_mass_data(vehicle, aero, n_elements: int = 200, n_fractions: int | None = None) -> bytes:
    """The data file of a vehicle with a propellant block: its loaded (burned fraction 0)
    constant-mass records and the ``vm_*`` records (:func:`flexvehicle.runtime_data.variable_mass_records`), cached."""
    from .. import propellant

    return _variable_mass_data_for(vehicle, aero, int(n_elements), int(n_fractions or propellant.DEFAULT_FRACTIONS))


def c_variable_model_for(variable_model) -> CVariableMassModel:
    """The C counterpart of a :class:`flexvehicle.propellant.VariableMassModel`."""
    data = variable_mass_data(variable_model.vehicle, variable_model.aero, int(variable_model.options.n_elements),
                              len(variable_model.fractions))
    return CVariableMassModel(variable_model.options, data, total_impulse_ns=variable_model.total_impulse_ns)
