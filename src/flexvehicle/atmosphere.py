"""U.S. Standard Atmosphere 1976 from 0 to 86 km geometric altitude, with an ISA + dT option.

The model is written from the standard's own layer table (U.S. Standard Atmosphere 1976,
NOAA-S/T 76-1562, Table 4): seven layers of linear molecular-scale temperature in geopotential
altitude H, hydrostatic pressure in each layer, ideal gas. Constants are the standard's:
R* = 8.31432 J/(mol K), M0 = 28.9644e-3 kg/mol, g0 = 9.80665 m/s^2, r0 = 6356766 m,
gamma = 1.4.

- Geopotential altitude: H = r0 Z / (r0 + Z) for the geometric altitude Z.
- Molecular-scale temperature in layer b: T_M = T_b + L_b (H - H_b).
- Pressure: P = P_b (T_b / T_M)^(g0 M0 / (R* L_b)) for L_b != 0,
  P = P_b exp(-g0 M0 (H - H_b) / (R* T_b)) for L_b = 0. The base values T_b, P_b are
  computed from T_0 = 288.15 K, P_0 = 101325 Pa and the lapse rates, so the profile is continuous
  at every layer boundary (and reproduces the standard's tabulated P_b: 22632.06 Pa at 11 km',
  5474.889 Pa at 20 km', ...).
- From 80 to 86 km the mean molar mass falls slightly (dissociation of O2): M = M0 (M/M0)(Z),
  with the ratio linearly interpolated in the standard's Table 8 (0.5 km steps, 1.000000 at
  80 km to 0.999579 at 86 km). The kinetic temperature is T = T_M (M/M0), which gives the
  standard's 186.87 K at 86 km (T_M = 186.946 K). Below 80 km M = M0 and T = T_M.
- Density rho = P M / (R* T), speed of sound a = sqrt(gamma R* T / M).

ISA + dT (``temperature_offset_k``): the day is warmer or colder than standard by dT at every
altitude, with the standard pressure profile kept (so the altitude is the pressure altitude):
P is unchanged, T = T_std + dT, and density and speed of sound follow from that P and T with the
same ideal-gas relations. dT = 0 is the standard atmosphere exactly.

Two entry points: :func:`us1976` (numpy arrays or floats, vectorized) and :func:`us1976_scalar`
(one float, pure-Python math, a few microseconds; the FMU calls it once per step). A float given
to :func:`us1976` takes the scalar path, so both give bit-identical results for a float.

Outside 0 <= Z <= 86000 m, or for NaN/infinite input, both raise :class:`InputError`.
"""

from __future__ import annotations

import bisect
import math
from typing import NamedTuple

import numpy as np

from .errors import InputError

#: Universal gas constant of the 1976 standard [J/(mol K)].
GAS_CONSTANT_J_MOL_K = 8.31432
#: Sea-level mean molar mass of air [kg/mol].
MOLAR_MASS_SEA_LEVEL_KG_MOL = 28.9644e-3
#: Standard gravity at sea level, defining the geopotential metre [m/s^2].
GRAVITY_SEA_LEVEL_M_S2 = 9.80665
#: Effective Earth radius for the geometric/geopotential conversion [m].
EARTH_RADIUS_M = 6356766.0
#: Ratio of specific heats of air.
HEAT_CAPACITY_RATIO = 1.4
#: Sea-level temperature [K] and pressure [Pa].
SEA_LEVEL_TEMPERATURE_K = 288.15
SEA_LEVEL_PRESSURE_PA = 101325.0

#: Layer table: base geopotential altitude H_b [m'] and molecular-temperature lapse rate
#: L_b [K/m'] of the seven layers (1976 standard, Table 4).
LAYER_BASE_GEOPOTENTIAL_M = (0.0, 11000.0, 20000.0, 32000.0, 47000.0, 51000.0, 71000.0)
LAYER_LAPSE_RATE_K_M = (-6.5e-3, 0.0, 1.0e-3, 2.8e-3, 0.0, -2.8e-3, -2.0e-3)

#: Valid geometric altitude range [m].
MIN_ALTITUDE_M = 0.0
MAX_ALTITUDE_M = 86000.0

#: The temperature offset of ISA + dT is limited to +-100 K (real days stay within +-60 K).
MAX_TEMPERATURE_OFFSET_K = 100.0

#: Table 8 of the standard: molar-mass ratio M/M0 against geometric altitude, 80-86 km.
MOLAR_MASS_RATIO_ALTITUDE_M = tuple(80000.0 + 500.0 * i for i in range(13))
MOLAR_MASS_RATIO = (1.000000, 0.999996, 0.999989, 0.999971, 0.999941, 0.999909, 0.999870,
                    0.999829, 0.999786, 0.999741, 0.999694, 0.999641, 0.999579)

_HYDROSTATIC_CONSTANT = GRAVITY_SEA_LEVEL_M_S2 * MOLAR_MASS_SEA_LEVEL_KG_MOL / GAS_CONSTANT_J_MOL_K


def _layer_base_values() -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Base temperature T_b [K] and pressure P_b [Pa] of each layer, from T_0, P_0 and L_b."""
    temperatures = [SEA_LEVEL_TEMPERATURE_K]
    pressures = [SEA_LEVEL_PRESSURE_PA]
    for index in range(len(LAYER_BASE_GEOPOTENTIAL_M) - 1):
        thickness = LAYER_BASE_GEOPOTENTIAL_M[index + 1] - LAYER_BASE_GEOPOTENTIAL_M[index]
        lapse = LAYER_LAPSE_RATE_K_M[index]
        t_base, p_base = temperatures[-1], pressures[-1]
        t_top = t_base + lapse * thickness
        if lapse == 0.0:
            p_top = p_base * math.exp(-_HYDROSTATIC_CONSTANT * thickness / t_base)
        else:
            p_top = p_base * (t_base / t_top) ** (_HYDROSTATIC_CONSTANT / lapse)
        temperatures.append(t_top)
        pressures.append(p_top)
    return tuple(temperatures), tuple(pressures)


#: Base molecular-scale temperature [K] and pressure [Pa] of each layer (derived, continuous).
LAYER_BASE_TEMPERATURE_K, LAYER_BASE_PRESSURE_PA = _layer_base_values()
# Pressure exponent g0 M0 / (R* L_b) of each layer (0 for the isothermal layers, unused there).
_LAYER_EXPONENT = tuple(_HYDROSTATIC_CONSTANT / lapse if lapse else 0.0
                        for lapse in LAYER_LAPSE_RATE_K_M)

# Per layer (H_b, L_b, T_b, P_b, exponent) in one tuple for the scalar path, and the speed of
# sound's constant gamma R* (its product is the first the formula forms, so the same bits).
_LAYERS = tuple(zip(LAYER_BASE_GEOPOTENTIAL_M, LAYER_LAPSE_RATE_K_M, LAYER_BASE_TEMPERATURE_K,
                    LAYER_BASE_PRESSURE_PA, _LAYER_EXPONENT))
_GAMMA_GAS_CONSTANT = HEAT_CAPACITY_RATIO * GAS_CONSTANT_J_MOL_K
_RATIO_START_M = MOLAR_MASS_RATIO_ALTITUDE_M[0]

_H_BASE = np.array(LAYER_BASE_GEOPOTENTIAL_M)
_LAPSE = np.array(LAYER_LAPSE_RATE_K_M)
_T_BASE = np.array(LAYER_BASE_TEMPERATURE_K)
_P_BASE = np.array(LAYER_BASE_PRESSURE_PA)
_EXPONENT = np.array(_LAYER_EXPONENT)
_ISOTHERMAL = _LAPSE == 0.0
_RATIO_Z = np.array(MOLAR_MASS_RATIO_ALTITUDE_M)
_RATIO = np.array(MOLAR_MASS_RATIO)


class Atmosphere(NamedTuple):
    """Air properties at one altitude (floats) or at many (arrays of the input's shape).

    Attributes
    ----------
    temperature : float or numpy.ndarray
        Kinetic temperature [K] (standard + dT).
    pressure : float or numpy.ndarray
        Static pressure [Pa].
    density : float or numpy.ndarray
        Density [kg/m^3].
    speed_of_sound : float or numpy.ndarray
        Speed of sound [m/s].
    """

    temperature: float | np.ndarray
    pressure: float | np.ndarray
    density: float | np.ndarray
    speed_of_sound: float | np.ndarray


def geopotential_altitude_m(altitude_m):
    """Geopotential altitude H = r0 Z / (r0 + Z) [m'] of the geometric altitude Z [m]."""
    return EARTH_RADIUS_M * altitude_m / (EARTH_RADIUS_M + altitude_m)


def geometric_altitude_m(geopotential_m):
    """Geometric altitude Z = r0 H / (r0 - H) [m] of the geopotential altitude H [m']."""
    return EARTH_RADIUS_M * geopotential_m / (EARTH_RADIUS_M - geopotential_m)


def _check_temperature_offset(temperature_offset_k) -> float:
    try:
        offset = float(temperature_offset_k)
    except (TypeError, ValueError):
        raise InputError(f"temperature_offset_k = {temperature_offset_k!r} is not a number") \
            from None
    if not math.isfinite(offset) or abs(offset) > MAX_TEMPERATURE_OFFSET_K:
        raise InputError(f"temperature_offset_k = {offset!r} K must be finite and within "
                         f"+-{MAX_TEMPERATURE_OFFSET_K:g} K")
    return offset


def _altitude_error(value) -> InputError:
    return InputError(f"altitude_m = {value!r} m is outside the U.S. Standard Atmosphere 1976 "
                      f"range [{MIN_ALTITUDE_M:g}, {MAX_ALTITUDE_M:g}] m")


def us1976_scalar(altitude_m: float, temperature_offset_k: float = 0.0) -> Atmosphere:
    """U.S. Standard Atmosphere 1976 at one geometric altitude (fast scalar path).

    Parameters
    ----------
    altitude_m : float
        Geometric altitude Z [m], 0 <= Z <= 86000.
    temperature_offset_k : float
        ISA + dT temperature offset [K] (pressure unchanged); within +-100 K.

    Returns
    -------
    Atmosphere
        Floats: temperature [K], pressure [Pa], density [kg/m^3], speed of sound [m/s].

    Raises
    ------
    InputError
        For a NaN, infinite or out-of-range altitude, or a bad temperature offset.
    """
    z = float(altitude_m)
    if not MIN_ALTITUDE_M <= z <= MAX_ALTITUDE_M:  # also rejects NaN
        raise _altitude_error(z)
    offset = (_check_temperature_offset(temperature_offset_k)
              if temperature_offset_k != 0.0 else 0.0)
    h = EARTH_RADIUS_M * z / (EARTH_RADIUS_M + z)
    h_base, lapse, t_base, p_base, exponent = _LAYERS[bisect.bisect_right(LAYER_BASE_GEOPOTENTIAL_M, h) - 1]
    t_molecular = t_base + lapse * (h - h_base)
    if lapse == 0.0:
        pressure = p_base * math.exp(-_HYDROSTATIC_CONSTANT * (h - h_base) / t_base)
    else:
        pressure = p_base * math.pow(t_base / t_molecular, exponent)
    if z > _RATIO_START_M:
        index = min(int((z - _RATIO_START_M) // 500.0), len(MOLAR_MASS_RATIO) - 2)
        fraction = (z - MOLAR_MASS_RATIO_ALTITUDE_M[index]) / 500.0
        ratio = MOLAR_MASS_RATIO[index] + fraction * (MOLAR_MASS_RATIO[index + 1]
                                                      - MOLAR_MASS_RATIO[index])
    else:
        ratio = 1.0
    temperature = t_molecular * ratio + offset
    molar_mass = MOLAR_MASS_SEA_LEVEL_KG_MOL * ratio
    density = pressure * molar_mass / (GAS_CONSTANT_J_MOL_K * temperature)
    speed_of_sound = math.sqrt(_GAMMA_GAS_CONSTANT * temperature / molar_mass)
    # Atmosphere(...) without the NamedTuple's Python-level __new__ (every field given)
    return tuple.__new__(Atmosphere, (temperature, pressure, density, speed_of_sound))


def us1976(altitude_m, temperature_offset_k: float = 0.0) -> Atmosphere:
    """U.S. Standard Atmosphere 1976 at geometric altitude(s), vectorized.

    Parameters
    ----------
    altitude_m : float or array_like
        Geometric altitude Z [m], every value in 0 <= Z <= 86000.
    temperature_offset_k : float
        ISA + dT temperature offset [K]: temperature + dT at the standard pressure; density
        and speed of sound from that pressure and temperature. Within +-100 K.

    Returns
    -------
    Atmosphere
        temperature [K], pressure [Pa], density [kg/m^3], speed of sound [m/s]: floats for a
        scalar input (computed by :func:`us1976_scalar`), else arrays of the input's shape.

    Raises
    ------
    InputError
        If any altitude is NaN, infinite or outside [0, 86000] m, or the offset is bad.
    """
    if np.ndim(altitude_m) == 0:
        try:
            scalar = float(altitude_m)
        except (TypeError, ValueError):
            raise InputError(f"altitude_m = {altitude_m!r} is not a number") from None
        return us1976_scalar(scalar, temperature_offset_k)
    try:
        z = np.asarray(altitude_m, dtype=float)
    except (TypeError, ValueError):
        raise InputError("altitude_m holds values that are not numbers") from None
    bad = ~((z >= MIN_ALTITUDE_M) & (z <= MAX_ALTITUDE_M))  # NaN compares False
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        raise _altitude_error(float(z[index]))
    offset = _check_temperature_offset(temperature_offset_k)
    h = EARTH_RADIUS_M * z / (EARTH_RADIUS_M + z)
    layer = np.searchsorted(_H_BASE, h, side="right") - 1
    dh = h - _H_BASE[layer]
    t_base = _T_BASE[layer]
    t_molecular = t_base + _LAPSE[layer] * dh
    pressure = _P_BASE[layer] * np.where(
        _ISOTHERMAL[layer],
        np.exp(-_HYDROSTATIC_CONSTANT * dh / t_base),
        np.power(t_base / t_molecular, _EXPONENT[layer]),
    )
    ratio = np.interp(z, _RATIO_Z, _RATIO)  # 1.0 below 80 km
    temperature = t_molecular * ratio + offset
    molar_mass = MOLAR_MASS_SEA_LEVEL_KG_MOL * ratio
    density = pressure * molar_mass / (GAS_CONSTANT_J_MOL_K * temperature)
    speed_of_sound = np.sqrt(HEAT_CAPACITY_RATIO * GAS_CONSTANT_J_MOL_K * temperature / molar_mass)
    return Atmosphere(temperature, pressure, density, speed_of_sound)
