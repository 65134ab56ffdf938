"""The C runtime's environment and controller functions, called in process (:mod:`ctypes`).

Thin bindings of the pure C functions behind the standalone ThrustAtmosphere and Autopilot FMUs
(``native/runtime/atmosphere.c``, ``thrust.c``, ``autopilot.c``), for tests that compare them
with :mod:`flexvehicle.atmosphere`, :mod:`flexvehicle.thrust` and :mod:`flexvehicle.autopilot` on
inputs no FMU call sequence reaches (random autopilot states, any step), and for tools that want
the C numbers. Errors are :class:`~flexvehicle.errors.InputError` with the C message (the same
text the Python raises).
"""

from __future__ import annotations

import ctypes
import os
from dataclasses import fields

import numpy as np

from ..atmosphere import Atmosphere
from ..autopilot import INPUT_NAMES, SCHEDULE_POINTS, STATE_SIZE, AutopilotParameters
from ..errors import InputError
from .library import library

_MESSAGE_SIZE = 2048


class _Atmosphere(ctypes.Structure):
    _fields_ = [("temperature_k", ctypes.c_double), ("pressure_pa", ctypes.c_double),
                ("density_kg_m3", ctypes.c_double), ("speed_of_sound_m_s", ctypes.c_double)]


#: AutopilotParameters' tuple fields (the schedule): arrays of SCHEDULE_POINTS doubles in C.
_TUPLE_FIELDS = ("schedule_pressure_pa", "attitude_gain")


class _Parameters(ctypes.Structure):
    _fields_ = [(f.name, ctypes.c_double * SCHEDULE_POINTS if f.name in _TUPLE_FIELDS else ctypes.c_double)
                for f in fields(AutopilotParameters)]


class _Cache(ctypes.Structure):
    _fields_ = [("valid", ctypes.c_int), ("frequency_hz", ctypes.c_double), ("damping", ctypes.c_double),
                ("dt", ctypes.c_double), ("phi", ctypes.c_double * 4), ("gamma", ctypes.c_double * 2)]


class _Curve(ctypes.Structure):
    _fields_ = [("is_table", ctypes.c_int), ("n_points", ctypes.c_size_t),
                ("time_s", ctypes.POINTER(ctypes.c_double)), ("thrust_n", ctypes.POINTER(ctypes.c_double)),
                ("constant_thrust_n", ctypes.c_double), ("start_s", ctypes.c_double), ("end_s", ctypes.c_double),
                ("thrust_scale", ctypes.c_double), ("ignition_time_s", ctypes.c_double)]


_DOUBLES = ctypes.POINTER(ctypes.c_double)


def _functions():
    lib = library()
    if not getattr(lib, "_fv_parts_ready", False):
        lib.fv_us1976.argtypes = [ctypes.c_double, ctypes.c_double, ctypes.POINTER(_Atmosphere), ctypes.c_char_p,
                                  ctypes.c_size_t]
        lib.fv_autopilot_step.argtypes = [_DOUBLES, _DOUBLES, ctypes.c_int, ctypes.POINTER(_Parameters),
                                          ctypes.c_double, ctypes.POINTER(_Cache), ctypes.c_char_p, ctypes.c_size_t]
        lib.fv_autopilot_scheduled_gain.argtypes = [ctypes.POINTER(_Parameters), ctypes.c_double]
        lib.fv_autopilot_scheduled_gain.restype = ctypes.c_double
        lib.fv_autopilot_validate.argtypes = [ctypes.POINTER(_Parameters), ctypes.c_void_p, ctypes.c_char_p,
                                              ctypes.c_size_t]
        lib.fv_autopilot_outputs.argtypes = [_DOUBLES, _DOUBLES]
        lib.fv_thrust_curve_read_file.argtypes = [ctypes.c_char_p, ctypes.POINTER(_Curve), ctypes.c_char_p,
                                                  ctypes.c_size_t]
        lib.fv_thrust_curve_vehicle_a.argtypes = [ctypes.POINTER(_Curve), ctypes.c_double, ctypes.c_double]
        lib.fv_thrust_curve_free.argtypes = [ctypes.POINTER(_Curve)]
        lib.fv_thrust_n.argtypes = [ctypes.POINTER(_Curve), ctypes.c_double, ctypes.c_int]
        lib.fv_thrust_n.restype = ctypes.c_double
        lib._fv_parts_ready = True
    return lib


def us1976(altitude_m: float, temperature_offset_k: float = 0.0) -> Atmosphere:
    """``fv_us1976``: the C twin of :func:`flexvehicle.atmosphere.us1976_scalar` (floats)."""
    air = _Atmosphere()
    message = ctypes.create_string_buffer(_MESSAGE_SIZE)
    if _functions().fv_us1976(float(altitude_m), float(temperature_offset_k), ctypes.byref(air), message,
                              _MESSAGE_SIZE) != 0:
        raise InputError(message.value.decode())
    return Atmosphere(air.temperature_k, air.pressure_pa, air.density_kg_m3, air.speed_of_sound_m_s)


def _parameters(params) -> _Parameters:
    values = []
    for f in fields(AutopilotParameters):
        value = getattr(params, f.name)
        if f.name in _TUPLE_FIELDS:
            values.append((ctypes.c_double * SCHEDULE_POINTS)(*(float(v) for v in value)))
        else:
            values.append(float(value))
    return _Parameters(*values)


def autopilot_validate(params) -> None:
    """``fv_autopilot_validate`` of an object with AutopilotParameters' fields (not validated by
    Python first: a ``types.SimpleNamespace`` will do); raises InputError with the C message."""
    message = ctypes.create_string_buffer(_MESSAGE_SIZE)
    c_params = _parameters(params)
    if _functions().fv_autopilot_validate(ctypes.byref(c_params), None, message, _MESSAGE_SIZE) != 0:
        raise InputError(message.value.decode())


def autopilot_step(state, inputs, params: AutopilotParameters, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``fv_autopilot_step``: the C twin of :func:`flexvehicle.autopilot.step` (no cache).

    ``inputs``: the gyro rates alone (3) or all :data:`flexvehicle.autopilot.INPUT_NAMES` (5).
    """
    lib = _functions()
    vector = np.array(state, dtype=float)
    if vector.shape != (STATE_SIZE,):
        raise InputError(f"autopilot state has shape {vector.shape}, expected ({STATE_SIZE},)")
    c_state = (ctypes.c_double * STATE_SIZE)(*vector.tolist())
    values = [float(v) for v in inputs]
    c_inputs = (ctypes.c_double * max(len(values), len(INPUT_NAMES)))(*values)
    message = ctypes.create_string_buffer(_MESSAGE_SIZE)
    if lib.fv_autopilot_step(c_state, c_inputs, len(values), ctypes.byref(_parameters(params)), float(dt), None,
                             message, _MESSAGE_SIZE) != 0:
        raise InputError(message.value.decode())
    outputs = (ctypes.c_double * 6)()
    lib.fv_autopilot_outputs(c_state, outputs)
    return np.array(c_state[:]), np.array(outputs[:])


def scheduled_attitude_gain(params: AutopilotParameters, dynamic_pressure_pa: float) -> float:
    """``fv_autopilot_scheduled_gain``: the C twin of :func:`flexvehicle.autopilot.scheduled_attitude_gain`."""
    return _functions().fv_autopilot_scheduled_gain(ctypes.byref(_parameters(params)), float(dynamic_pressure_pa))


class ThrustCurveC:
    """A thrust curve read or built by ``thrust.c`` (the C twin of :class:`flexvehicle.thrust.ThrustCurve`).

    Use :meth:`from_file` or :meth:`vehicle_a`; :meth:`thrust_n` evaluates it.
    """

    def __init__(self):
        self._curve = _Curve()
        self._lib = _functions()

    @classmethod
    def from_file(cls, path: str | os.PathLike, thrust_scale: float = 1.0,
                  ignition_time_s: float = 0.0) -> "ThrustCurveC":
        curve = cls()
        message = ctypes.create_string_buffer(_MESSAGE_SIZE)
        if curve._lib.fv_thrust_curve_read_file(os.fsencode(os.fspath(path)), ctypes.byref(curve._curve), message,
                                                 _MESSAGE_SIZE) != 0:
            raise InputError(message.value.decode())
        curve._curve.thrust_scale = float(thrust_scale)
        curve._curve.ignition_time_s = float(ignition_time_s)
        return curve

    @classmethod
    def vehicle_a(cls, thrust_scale: float = 1.0, ignition_time_s: float = 0.0) -> "ThrustCurveC":
        curve = cls()
        curve._lib.fv_thrust_curve_vehicle_a(ctypes.byref(curve._curve), float(thrust_scale), float(ignition_time_s))
        return curve

    def thrust_n(self, t_s: float, side: int = 0) -> float:
        """Thrust [N] at flight time ``t_s`` [s]; ``side`` as ``ThrustCurve.thrust_n_scalar``."""
        return self._lib.fv_thrust_n(ctypes.byref(self._curve), float(t_s), int(side))

    @property
    def time_s(self) -> np.ndarray:
        if not self._curve.is_table:
            return np.array([self._curve.start_s, self._curve.end_s])
        return np.ctypeslib.as_array(self._curve.time_s, (self._curve.n_points,)).copy()

    def __del__(self):
        try:
            self._lib.fv_thrust_curve_free(ctypes.byref(self._curve))
        except Exception:  # noqa: BLE001 -- interpreter shutdown
            pass
