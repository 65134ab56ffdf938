"""In-process binding of the C wind field (``native/runtime/wind.c``, SPEC section 13).

:class:`CWindField` mirrors a :class:`flexvehicle.turbulence.WindField` in a C struct, and
:func:`run_recorded` flies the monolithic default mode (``fv_vehicle_run_record``: staged RK4
steps in C, the wind held over each step, then the field advanced by the distance flown) on a
:class:`flexvehicle.runtime.vehicle.CVehicleModel`, recording the rows in C (time, outputs, state,
inputs, wind, path components) so that a ten-second flight is a few calls, not one per row. It
serves the constant wind as well (no field): ``flexvehicle.simulate`` flies every default-mode
C run through it.

Randomness. The C code generates no random numbers: every advance takes five standard normals,
which Python draws from the Python field's own ``numpy.random.Generator(PCG64(seed))`` in
blocks (five per step of a call; the normals do not depend on the state, and a block of ``5 k``
normals is the same stream as ``k`` draws of five). The normals an advance of zero distance
does not consume are kept for the next call, so the C field consumes exactly the stream the
Python field would: the two fly the same field bit for bit. After each call the Python field is
given the C state (:meth:`CWindField.sync`), so its ``path_components`` and ``state_dict`` are
those of the run.
"""

from __future__ import annotations

import ctypes
import functools

import numpy as np

from ..errors import InputError
from ..turbulence import WindField
from .library import library
from .vehicle import N_OUTPUTS, CEnvironment, CVehicleModel, _Environment, _pointer

_D, _I, _P = ctypes.c_double, ctypes.c_int, ctypes.c_void_p
_DP = ctypes.POINTER(ctypes.c_double)


class _WindSettings(ctypes.Structure):  # fv_wind_settings (wind.h)
    _fields_ = [("turbulence", _I), ("sigma", _D * 3), ("length", _D * 3), ("mean", _D * 3),
                ("gust_amplitude", _D), ("gust_length", _D), ("gust_start", _D), ("gust_direction", _I)]


class _WindField(ctypes.Structure):  # fv_wind_field (wind.h)
    _fields_ = [("settings", _WindSettings), ("distance", _D), ("x_u", _D), ("x_v", _D * 2), ("x_w", _D * 2),
                ("scales", _D * 6), ("altitude", _D)]


@functools.lru_cache(maxsize=1)
def _functions() -> ctypes.CDLL:
    lib = library()
    signatures = {
        "fv_wind_scales": (None, [ctypes.POINTER(_WindSettings), _D, _DP]),
        "fv_wind_advance": (_I, [ctypes.POINTER(_WindField), _D, _D, _DP]),
        "fv_wind_path_components": (None, [ctypes.POINTER(_WindField), _DP]),
        "fv_wind_ned": (None, [ctypes.POINTER(_WindField), _D, _D, _DP]),
        "fv_vehicle_record_width": (_I, [_P]),
        "fv_vehicle_run_record": (_I, [_P, ctypes.POINTER(_Environment), ctypes.POINTER(_WindField), _DP, _I,
                                       ctypes.POINTER(_I), _DP, _DP, _DP, _I, _I, _I, _I, _D, _DP, _I,
                                       ctypes.POINTER(_I), ctypes.POINTER(_I)]),
        "fv_vehicle_run_record_loads": (_I, [_P, ctypes.POINTER(_Environment), ctypes.POINTER(_WindField), _DP, _I,
                                             ctypes.POINTER(_I), _DP, _DP, _DP, _I, _I, _I, _I, _D, _P, _I, _DP, _I,
                                             ctypes.POINTER(_I), ctypes.POINTER(_I)]),
    }
    for name, (result, arguments) in signatures.items():
        function = getattr(lib, name)
        function.restype = result
        function.argtypes = arguments
    return lib


def _settings_struct(settings) -> _WindSettings:
    return _WindSettings(int(settings.turbulence), (_D * 3)(*settings.sigma_m_s), (_D * 3)(*settings.length_m),
                         (_D * 3)(*settings.mean_wind_ned_m_s), float(settings.gust_amplitude_m_s),
                         float(settings.gust_length_m), float(settings.gust_start_m), int(settings.gust_direction))


def c_scales(settings, altitude_m: float) -> tuple:
    """``fv_wind_scales``: (sigma_u, sigma_v, sigma_w [m/s], L_u, L_v, L_w [m]) at an altitude
    (:meth:`flexvehicle.turbulence.WindSettings.scales` in C)."""
    out = np.zeros(6)
    _functions().fv_wind_scales(ctypes.byref(_settings_struct(settings.validated())), float(altitude_m), _pointer(out))
    return tuple(out.tolist())


class CWindField:
    """The C twin of a :class:`flexvehicle.turbulence.WindField`, drawing from its generator.

    Parameters
    ----------
    field : flexvehicle.turbulence.WindField
        The Python field: its settings and current state are copied, its ``rng`` supplies the
        normals, and :meth:`sync` writes the C state back into it.
    """

    def __init__(self, field: WindField):
        self.field = field
        self._lib = _functions()
        self.struct = _WindField(_settings_struct(field.settings), 0.0, 0.0, (_D * 2)(), (_D * 2)(), (_D * 6)(), 0.0)
        self._pending = np.zeros(0)
        self.load(field)

    def load(self, field: WindField) -> None:
        """Copy the Python field's state into the C struct."""
        s = self.struct
        s.distance, s.x_u = float(field.distance_m), float(field.x_u)
        s.x_v[0], s.x_v[1] = (float(v) for v in field.x_v)
        s.x_w[0], s.x_w[1] = (float(v) for v in field.x_w)
        for i, value in enumerate(field._scales):
            s.scales[i] = float(value)
        s.altitude = float(field._altitude_m)

    def sync(self) -> None:
        """Write the C state into the Python field (its generator stays where the draws left it)."""
        s, field = self.struct, self.field
        field.distance_m, field.x_u = s.distance, s.x_u
        field.x_v = [s.x_v[0], s.x_v[1]]
        field.x_w = [s.x_w[0], s.x_w[1]]
        field._scales = tuple(s.scales)
        field._altitude_m = s.altitude

    def advance(self, distance_m: float, altitude_m: float, normals) -> int:
        """``fv_wind_advance`` with the given normals (tests); the normals consumed (0 or 5)."""
        n = np.ascontiguousarray(normals, dtype=float)
        if n.size < 5:
            raise ValueError("an advance takes 5 normals")
        return int(self._lib.fv_wind_advance(ctypes.byref(self.struct), float(distance_m), float(altitude_m),
                                             _pointer(n)))

    def path_components(self) -> tuple[float, float, float]:
        out = np.zeros(3)
        self._lib.fv_wind_path_components(ctypes.byref(self.struct), _pointer(out))
        return tuple(out.tolist())

    def ned(self, flight_path_angle_rad: float, heading_rad: float) -> tuple[float, float, float]:
        out = np.zeros(3)
        self._lib.fv_wind_ned(ctypes.byref(self.struct), float(flight_path_angle_rad), float(heading_rad),
                              _pointer(out))
        return tuple(out.tolist())

    def _normals(self, count: int) -> np.ndarray:
        """``count`` normals of the field's stream: the ones left over first, then new draws."""
        pending = self._pending
        if len(pending) >= count:
            return pending
        return np.concatenate((pending, self.field.rng.standard_normal(count - len(pending))))


def record_columns(model: CVehicleModel) -> dict[str, int]:
    """Column of each table name in a row of ``fv_vehicle_run_record`` (vehicle_sim.c)."""
    from .. import dynamics

    columns = {"time": 0}
    for i, name in enumerate(dynamics.OUTPUT_UNITS):
        columns[name] = 1 + i
    base = 1 + N_OUTPUTS
    for j, name in enumerate(model.layout.names[13:]):
        columns[name] = base + 13 + j
    base += model.size
    for i, name in enumerate(("thrust", "motor_on", "air_density", "speed_of_sound", "wind_north", "wind_east",
                              "wind_down", "turbulence_u", "turbulence_v", "turbulence_w")):
        columns[name] = base + i
    return columns


def run_recorded(model: CVehicleModel, environment: CEnvironment, field: "CWindField | None", state, times,
                 first_index: int, record_every: int, last_index: int, limit_rad: float, wind_ned_m_s,
                 loads=None):
    """``fv_vehicle_run_record``: the default-mode steps over the grid ``times`` (grid indices
    ``first_index`` .. ``first_index + len(times) - 1``) with the rows recorded in C.

    Returns the state reached, the steps completed, the reason (:meth:`CVehicleModel.run`'s, and
    4 the field refused an advance, 5 a row could not be recorded), the wind at the end and the
    rows (``(n_rows, width)``, columns :func:`record_columns`). With a field, its normals come
    from the Python field's generator and the Python field is synced. With ``loads`` (a
    :class:`flexvehicle.runtime.vehicle.CLoadModel` of ``model``), ``fv_vehicle_run_record_loads``:
    every row also holds, after the columns of :func:`record_columns`, the internal loads of its
    state and inputs at the load model's stations (``6 * n_stations`` values, station-major in
    :data:`flexvehicle.loads.LOAD_NAMES` order: :meth:`flexvehicle.loads.LoadRecorder.record_block`
    reads them).
    """
    lib = _functions()
    x = model._load(state)
    grid = np.ascontiguousarray(times, dtype=float)
    n_steps = len(grid) - 1
    if field is not None:
        normals = np.ascontiguousarray(field._normals(5 * n_steps))
        struct, n_normals = ctypes.byref(field.struct), len(normals)
    else:
        normals, struct, n_normals = np.zeros(1), None, 0
    wind = np.array(wind_ned_m_s, dtype=float)
    first, last = int(first_index), int(first_index) + n_steps
    max_rows = last // record_every - first // record_every + 2
    width = lib.fv_vehicle_record_width(model._handle)
    used, n_rows, reason = _I(), _I(), _I()
    if loads is None:
        rows = np.empty((max_rows, width))
        done = lib.fv_vehicle_run_record(model._handle, ctypes.byref(environment.struct), struct, _pointer(normals),
                                         n_normals, ctypes.byref(used), _pointer(wind), _pointer(x), _pointer(grid),
                                         n_steps, first, int(record_every), int(last_index), float(limit_rad),
                                         _pointer(rows), max_rows, ctypes.byref(n_rows), ctypes.byref(reason))
    else:
        if loads.model is not model:
            raise InputError("run_recorded: the load model belongs to another C vehicle model")
        n_stations = int(loads.stations_m.size)
        rows = np.empty((max_rows, width + 6 * n_stations))
        done = lib.fv_vehicle_run_record_loads(
            model._handle, ctypes.byref(environment.struct), struct, _pointer(normals), n_normals,
            ctypes.byref(used), _pointer(wind), _pointer(x), _pointer(grid), n_steps, first, int(record_every),
            int(last_index), float(limit_rad), ctypes.addressof(loads._buffer), n_stations, _pointer(rows), max_rows,
            ctypes.byref(n_rows), ctypes.byref(reason))
    if field is not None:
        field._pending = normals[used.value:]
        field.sync()
    return x[:model.size].copy(), int(done), int(reason.value), tuple(wind.tolist()), rows[:n_rows.value]
