"""Atmospheric turbulence (Dryden) and the discrete "1 - cosine" gust (SPEC section 13).

Dryden model
------------
The form of MIL-F-8785C (Military Specification, Flying Qualities of Piloted Airplanes, 1980,
section 3.7.2, eqs. for the Dryden form) and MIL-HDBK-1797 (1997, section 4.9.1 / appendix
"atmospheric disturbances"): three velocity components of a frozen, homogeneous field in the
mean flight-path frame -- ``u`` along the air-relative velocity, ``v`` horizontal (to the
right), ``w`` in the vertical plane (down for level flight) -- with the one-sided spatial power
spectral densities (``W`` the spatial frequency [rad/m]; each integrates to ``sigma^2`` over
``0 <= W < inf``)::

    Phi_u(W) = sigma_u^2 (2 L_u / pi) / (1 + (L_u W)^2)
    Phi_v(W) = sigma_v^2 (L_v / pi) (1 + 3 (L_v W)^2) / (1 + (L_v W)^2)^2      (Phi_w likewise)

i.e. the correlation functions ``R_u(x) = sigma_u^2 exp(-x / L_u)`` and
``R_v(x) = sigma_v^2 (1 - x / (2 L_v)) exp(-x / L_v)``. The vehicle flies through the field at
its airspeed ``V`` (Taylor's frozen-field hypothesis): the temporal frequency is ``omega = V W``
and the one-sided temporal density in Hz is ``Phi(2 pi f / V) 2 pi / V``
(:func:`dryden_psd_hz`).

Intensities and length scales (:func:`dryden_scales`), as MIL-F-8785C gives them, the altitude
``h`` in ft (clipped at 10 ft):

* low altitude, ``h <= 1000 ft``: ``L_w = h``, ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2``
  (Fig. 10); ``sigma_w = 0.1 W_20``, ``sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4``
  (Fig. 11), with the wind speed at 20 ft ``W_20`` = 15, 30, 45 kt for light, moderate, severe
  turbulence (sec. 3.7.2.2);
* medium/high altitude, ``h >= 2000 ft``: ``L_u = L_v = L_w = 1750 ft`` (sec. 3.7.2.1) and
  ``sigma_u = sigma_v = sigma_w`` from the probability-of-exceedance chart (Fig. 7) on the
  curves 1e-2 (light), 1e-3 (moderate) and 1e-5 (severe), linearly interpolated in altitude
  (the chart's values as JSBSim's ``FGWinds`` tabulates them, which reproduce the figure);
* between 1000 and 2000 ft every length and intensity is interpolated linearly between the
  low-altitude value at 1000 ft and the medium/high-altitude value at 2000 ft.

Generation
----------
Filtered white noise, discretized *exactly* at whatever step is used: the field is advanced by
the distance flown, ``dx = V dt``, and each component is a Gauss-Markov process whose samples
have exactly the correlation of the continuous field at the sample spacing, so the variance is
``sigma^2`` and the spectrum is the Dryden one (aliased about the sampling frequency, which is
far above the vehicle's band at the simulation's steps) for any step and any airspeed history.
``u`` is first order, ``x_{k+1} = e x_k + sqrt(1 - e^2) n_k`` with ``e = exp(-dx / L_u)``; ``v``
and ``w`` are second order with the Jordan-block transition
``exp(-s) [[1, s], [0, 1]]`` (``s = dx / L``) of a normalized two-element state (the output
first) whose stationary covariance ``P = [[1, -1/2], [-1/2, 1]]`` reproduces ``R_v`` (the
output's correlation ``[1, s] exp(-s) P [1, 0]^T = (1 - s/2) exp(-s)``), and the driving noise covariance ``P - Phi P Phi^T`` (closed form below, no
cancellation for small ``s``). The normalized processes have unit variance; the outputs are
``sigma(h)`` times them, so the intensity follows the altitude. The initial state is drawn
from the stationary distribution: the field is statistically stationary from ``t = 0``.
Randomness: ``numpy.random.Generator(PCG64(seed))``, five standard normals per advance (u, then
two for v, two for w) after five for the initial state, so a seed fixes the field bit for bit.

Discrete gust (MIL-F-8785C sec. 3.7.3, MIL-HDBK-1797): ``v(x) = (v_m / 2)(1 - cos(pi x / d_m))``
for ``0 <= x <= 2 d_m`` of flown distance after the gust start, zero elsewhere, added to one
path-frame component (1 = u, 2 = v, 3 = w).

Limitations (say them with every result): the field is uniform along the body -- the whole
vehicle sees the gust velocity of its CG at the same instant, with no penetration delay between
nose and tail. That neglects the distributed excitation of the bending modes by a gust front
crossing the 10 m body (at Mach 3 it takes about 10 ms, a third of a period of bending mode 1),
the pitch and yaw rates induced by the gradient of the field along the body (the Dryden
rotary components ``p_g, q_g, r_g`` are not generated), and the lag of the tail's angle of
attack behind the nose's. For this vehicle the rigid-body and quasi-static elastic response,
which drive divergence, are well represented; the direct gust excitation of the bending modes is
not.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from .errors import InputError

FT_M = 0.3048
KNOT_M_S = 1852.0 / 3600.0

#: Severity levels of the ``turbulence`` parameter.
SEVERITIES = {0: "none", 1: "light", 2: "moderate", 3: "severe"}
SEVERITY_BY_NAME = {name: level for level, name in SEVERITIES.items()}
#: MIL-F-8785C sec. 3.7.2.2: wind speed at 20 ft for light, moderate, severe turbulence [kt].
_WIND_20FT_KT = {1: 15.0, 2: 30.0, 3: 45.0}
#: MIL-F-8785C Fig. 7, altitudes [ft] of the probability-of-exceedance chart.
_POE_ALTITUDES_FT = (500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0, 55000.0,
                     65000.0, 75000.0, 80000.0)
#: MIL-F-8785C Fig. 7: sigma [ft/s] on the curves 1e-2 (light), 1e-3 (moderate), 1e-5 (severe).
_POE_SIGMA_FT_S = {
    1: (6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0),
    2: (8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0),
    3: (15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1),
}
#: Medium/high-altitude length scale, MIL-F-8785C sec. 3.7.2.1 [ft].
_HIGH_ALTITUDE_LENGTH_FT = 1750.0
_LOW_ALTITUDE_FT = 1000.0
_HIGH_ALTITUDE_FT = 2000.0
_MIN_ALTITUDE_FT = 10.0
#: Components and the gust directions that name them.
COMPONENTS = ("u", "v", "w")


@dataclass(frozen=True)
class DrydenScales:
    """Intensities [m/s] and length scales [m] of the three components."""

    sigma_u_m_s: float
    sigma_v_m_s: float
    sigma_w_m_s: float
    length_u_m: float
    length_v_m: float
    length_w_m: float

    @property
    def sigmas(self) -> tuple[float, float, float]:
        return self.sigma_u_m_s, self.sigma_v_m_s, self.sigma_w_m_s

    @property
    def lengths(self) -> tuple[float, float, float]:
        return self.length_u_m, self.length_v_m, self.length_w_m


def check_severity(severity, name: str = "turbulence") -> int:
    """The severity level 0..3 (an integer or one of ``none, light, moderate, severe``)."""
    if isinstance(severity, str) and severity.strip().lower() in SEVERITY_BY_NAME:
        return SEVERITY_BY_NAME[severity.strip().lower()]
    if isinstance(severity, bool) or not isinstance(severity, (int, np.integer, float)) or severity not in SEVERITIES:
        raise InputError(f"{name} = {severity!r} must be 0 (none), 1 (light), 2 (moderate) or 3 (severe)")
    return int(severity)


def _low_altitude(h_ft: float, severity: int) -> tuple[float, float, float, float]:
    """(sigma_u, sigma_w [ft/s], L_u, L_w [ft]) of the low-altitude model at h [ft]."""
    factor = 0.177 + 0.000823 * h_ft
    sigma_w = 0.1 * _WIND_20FT_KT.get(severity, 0.0) * KNOT_M_S / FT_M
    return sigma_w / factor ** 0.4, sigma_w, h_ft / factor ** 1.2, h_ft


def _high_altitude(h_ft: float, severity: int) -> tuple[float, float]:
    """(sigma [ft/s], L [ft]) of the medium/high-altitude model at h [ft]."""
    if severity == 0:
        return 0.0, _HIGH_ALTITUDE_LENGTH_FT
    return _interpolate(h_ft, _POE_ALTITUDES_FT, _POE_SIGMA_FT_S[severity]), _HIGH_ALTITUDE_LENGTH_FT


def _interpolate(x: float, xs: tuple, ys: tuple) -> float:
    """Piecewise-linear interpolation, constant beyond the ends (``numpy.interp`` for a scalar)."""
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    i = bisect.bisect_right(xs, x) - 1
    return ys[i] + (x - xs[i]) * (ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i])


def dryden_scales(altitude_m: float, severity: int) -> DrydenScales:
    """Dryden intensities and length scales at an altitude (MIL-F-8785C; module docstring).

    Parameters
    ----------
    altitude_m : float
        Altitude above ground [m] (below 10 ft taken as 10 ft).
    severity : int
        0 none, 1 light, 2 moderate, 3 severe. With 0 the intensities are zero and the lengths
        are still those of the altitude (for user-given intensities).

    Returns
    -------
    DrydenScales
    """
    severity = check_severity(severity)
    if not math.isfinite(altitude_m):
        raise InputError(f"altitude = {altitude_m!r} m is not finite")
    return DrydenScales(*_scales_tuple(altitude_m, severity))


def _scales_tuple(altitude_m: float, severity: int) -> tuple:
    """(sigma_u, sigma_v, sigma_w [m/s], L_u, L_v, L_w [m]) of :func:`dryden_scales`, unchecked."""
    h_ft = max(altitude_m / FT_M, _MIN_ALTITUDE_FT)
    if h_ft <= _LOW_ALTITUDE_FT:
        su, sw, lu, lw = _low_altitude(h_ft, severity)
        values = (su, su, sw, lu, lu, lw)
    elif h_ft >= _HIGH_ALTITUDE_FT:
        sigma, length = _high_altitude(h_ft, severity)
        values = (sigma, sigma, sigma, length, length, length)
    else:
        su, sw, lu, lw = _low_altitude(_LOW_ALTITUDE_FT, severity)
        sigma, length = _high_altitude(_HIGH_ALTITUDE_FT, severity)
        low = (su, su, sw, lu, lu, lw)
        fraction = (h_ft - _LOW_ALTITUDE_FT) / (_HIGH_ALTITUDE_FT - _LOW_ALTITUDE_FT)
        values = tuple(a + fraction * (b - a) for a, b in zip(low, (sigma,) * 3 + (length,) * 3))
    return tuple(value * FT_M for value in values)


def dryden_psd(component: str, spatial_frequency_rad_m, sigma_m_s: float, length_m: float):
    """One-sided spatial PSD of a Dryden component [(m/s)^2 / (rad/m)] (module docstring).

    ``component`` is ``"u"`` (longitudinal) or ``"v"``/``"w"`` (transverse).
    """
    big_w = np.asarray(spatial_frequency_rad_m, dtype=float)
    lw2 = (length_m * big_w) ** 2
    if component == "u":
        return sigma_m_s ** 2 * (2.0 * length_m / math.pi) / (1.0 + lw2)
    if component in ("v", "w"):
        return sigma_m_s ** 2 * (length_m / math.pi) * (1.0 + 3.0 * lw2) / (1.0 + lw2) ** 2
    raise InputError(f"component = {component!r} must be one of u, v, w")


def dryden_psd_hz(component: str, frequency_hz, sigma_m_s: float, length_m: float, airspeed_m_s: float):
    """One-sided temporal PSD [(m/s)^2/Hz] seen at airspeed ``V``: ``Phi(2 pi f / V) 2 pi / V``."""
    scale = 2.0 * math.pi / airspeed_m_s
    return dryden_psd(component, np.asarray(frequency_hz, dtype=float) * scale, sigma_m_s, length_m) * scale


def one_minus_cosine(distance_m, amplitude_m_s: float, length_m: float, start_m: float = 0.0):
    """The discrete gust ``(v_m / 2)(1 - cos(pi x / d_m))`` for ``0 <= x <= 2 d_m``, else 0.

    ``x = distance - start`` [m of flown distance]; ``d_m = length_m`` is the distance to the
    peak (the gust is ``2 d_m`` long).
    """
    x = np.asarray(distance_m, dtype=float) - start_m
    if length_m <= 0.0:
        return np.zeros_like(x)[()]
    inside = (x >= 0.0) & (x <= 2.0 * length_m)
    return np.where(inside, 0.5 * amplitude_m_s * (1.0 - np.cos(math.pi * x / length_m)), 0.0)[()]


def path_to_ned(flight_path_angle_rad: float, heading_rad: float, u: float, v: float, w: float):
    """Path-frame components ``(u, v, w)`` as NED components.

    ``u`` along the velocity of flight path angle ``gamma`` (positive up) and heading ``chi``,
    ``v`` horizontal to the right, ``w`` in the vertical plane, down for level flight::

        e_u = (cos g cos c, cos g sin c, -sin g), e_v = (-sin c, cos c, 0),
        e_w = (sin g cos c, sin g sin c, cos g)
    """
    cg, sg = math.cos(flight_path_angle_rad), math.sin(flight_path_angle_rad)
    cc, sc = math.cos(heading_rad), math.sin(heading_rad)
    return (cg * cc * u - sc * v + sg * cc * w,
            cg * sc * u + cc * v + sg * sc * w,
            -sg * u + cg * w)


def velocity_angles(v_north: float, v_east: float, v_down: float) -> tuple[float, float]:
    """(flight path angle, heading) [rad] of a velocity in NED (heading in (-pi, pi])."""
    return math.atan2(-v_down, math.hypot(v_north, v_east)), math.atan2(v_east, v_north)


def _first_order_gain(s: float) -> tuple[float, float]:
    """(e, sqrt(1 - e^2)) of the first-order process over ``s = dx / L``."""
    return math.exp(-s), math.sqrt(-math.expm1(-2.0 * s))


def _second_order_factors(s: float) -> tuple[float, float, float, float]:
    """(e, l11, l21, l22): transition factor ``exp(-s)`` and the Cholesky factor of the noise
    covariance ``Q = P - Phi P Phi^T`` of the normalized transverse process over ``s = dx / L``::

        Q11 = g + e^2 (s - s^2),  Q12 = -g / 2 - e^2 s,  Q22 = g,   g = 1 - e^2
    """
    e = math.exp(-s)
    e2 = e * e
    g = -math.expm1(-2.0 * s)
    q11 = g + e2 * (s - s * s)
    q12 = -0.5 * g - e2 * s
    q22 = g
    l11 = math.sqrt(q11)
    l21 = q12 / l11
    l22 = math.sqrt(max(q22 - l21 * l21, 0.0))
    return e, l11, l21, l22


@dataclass(frozen=True)
class WindSettings:
    """Turbulence, discrete gust and mean wind of a flight (the Wind FMU's parameters).

    Attributes
    ----------
    turbulence : int
        0 none, 1 light, 2 moderate, 3 severe.
    seed : int
        Seed of the field (>= 0).
    sigma_m_s : tuple of 3 floats
        (sigma_u, sigma_v, sigma_w) [m/s]; 0 = from severity and altitude, > 0 overrides.
    length_m : tuple of 3 floats
        (L_u, L_v, L_w) [m]; 0 = from the altitude, > 0 overrides.
    mean_wind_ned_m_s : tuple of 3 floats
        Mean wind in NED [m/s].
    gust_amplitude_m_s : float
        v_m [m/s] (0: no gust).
    gust_length_m : float
        d_m, distance to the gust's peak [m] (> 0 with a gust).
    gust_start_m : float
        Flown distance where the gust begins [m].
    gust_direction : int
        Path-frame component of the gust: 1 u, 2 v, 3 w.
    """

    turbulence: int = 0
    seed: int = 0
    sigma_m_s: tuple = (0.0, 0.0, 0.0)
    length_m: tuple = (0.0, 0.0, 0.0)
    mean_wind_ned_m_s: tuple = (0.0, 0.0, 0.0)
    gust_amplitude_m_s: float = 0.0
    gust_length_m: float = 0.0
    gust_start_m: float = 0.0
    gust_direction: int = 3

    def __post_init__(self):
        if isinstance(self.turbulence, str) and self.turbulence.strip().lower() in SEVERITY_BY_NAME:
            object.__setattr__(self, "turbulence", SEVERITY_BY_NAME[self.turbulence.strip().lower()])
        for name in ("sigma_m_s", "length_m", "mean_wind_ned_m_s"):
            object.__setattr__(self, name, tuple(getattr(self, name)))

    def validated(self, names: dict | None = None) -> "WindSettings":
        """Return self after checking every value; ``names`` maps fields to message names."""
        names = names or {}
        check_severity(self.turbulence, names.get("turbulence", "turbulence"))
        seed_name = names.get("seed", "seed")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise InputError(f"{seed_name} = {self.seed!r} must be an integer >= 0")
        for field_name, count in (("sigma_m_s", 3), ("length_m", 3), ("mean_wind_ned_m_s", 3)):
            values = getattr(self, field_name)
            label = names.get(field_name, field_name)
            if len(values) != count or not all(isinstance(v, (int, float, np.floating, np.integer))
                                               and not isinstance(v, bool) and math.isfinite(v) for v in values):
                raise InputError(f"{label} = {list(values)!r} must be {count} finite numbers")
            if field_name != "mean_wind_ned_m_s" and any(v < 0.0 for v in values):
                raise InputError(f"{label} = {list(values)!r} must be >= 0 (0 = from severity and altitude)")
        for field_name in ("gust_amplitude_m_s", "gust_length_m", "gust_start_m"):
            value = getattr(self, field_name)
            if isinstance(value, bool) or not math.isfinite(value):
                raise InputError(f"{names.get(field_name, field_name)} = {value!r} must be a finite number")
        if self.gust_length_m < 0.0:
            raise InputError(f"{names.get('gust_length_m', 'gust_length_m')} = {self.gust_length_m!r} must be >= 0")
        if self.gust_amplitude_m_s != 0.0 and not self.gust_length_m > 0.0:
            raise InputError(f"{names.get('gust_length_m', 'gust_length_m')} = {self.gust_length_m!r} must be > 0 "
                             "with a gust amplitude")
        if self.gust_direction not in (1, 2, 3) or isinstance(self.gust_direction, bool):
            raise InputError(f"{names.get('gust_direction', 'gust_direction')} = {self.gust_direction!r} must be "
                             "1 (u), 2 (v) or 3 (w)")
        return self

    @property
    def active(self) -> bool:
        """True when the field varies (turbulence or a gust); False: only the mean wind."""
        return bool(self.turbulence) or any(v > 0.0 for v in self.sigma_m_s) or self.gust_amplitude_m_s != 0.0

    def scales(self, altitude_m: float) -> DrydenScales:
        """Intensities and lengths at an altitude, the positive overrides applied."""
        if not math.isfinite(altitude_m):
            raise InputError(f"altitude = {altitude_m!r} m is not finite")
        return DrydenScales(*self._scales_tuple(altitude_m))

    def _scales_tuple(self, altitude_m: float) -> tuple:
        overrides = tuple(self.sigma_m_s) + tuple(self.length_m)
        if all(v > 0.0 for v in overrides):
            return tuple(float(v) for v in overrides)
        base = _scales_tuple(altitude_m, int(self.turbulence))
        return tuple(float(o) if o > 0.0 else b for o, b in zip(overrides, base))


class WindField:
    """The wind a vehicle meets along its path: mean wind + Dryden turbulence + discrete gust.

    Usage (what the monolithic simulation and the Wind FMU do at each communication step)::

        field = WindField(settings, altitude0_m)
        wind_ned = field.ned(flight_path_angle, heading, altitude)   # at t_n
        ...                                                           # the vehicle steps
        field.advance(airspeed * h, altitude)                         # to t_n + h

    Attributes
    ----------
    distance_m : float
        Flown (air-relative) distance since the start [m].
    """

    def __init__(self, settings: WindSettings, altitude_m: float = 0.0):
        self.settings = settings = settings.validated()
        self.rng = np.random.Generator(np.random.PCG64(int(settings.seed)))
        self.distance_m = 0.0
        n = self.rng.standard_normal(5).tolist()
        # stationary start: x_u ~ N(0, 1), (x, L x') ~ N(0, [[1, -1/2], [-1/2, 1]])
        half_root3 = 0.5 * math.sqrt(3.0)
        self.x_u = n[0]
        self.x_v = [n[1], -0.5 * n[1] + half_root3 * n[2]]
        self.x_w = [n[3], -0.5 * n[3] + half_root3 * n[4]]
        if not math.isfinite(altitude_m):
            raise InputError(f"altitude = {altitude_m!r} m is not finite")
        self._scales = settings._scales_tuple(altitude_m)
        self._altitude_m = altitude_m

    def advance(self, distance_m: float, altitude_m: float) -> None:
        """Advance the field by ``distance_m`` [m] of flown distance (>= 0), lengths at ``altitude_m``."""
        if not (math.isfinite(distance_m) and distance_m >= 0.0):
            raise InputError(f"flown distance increment = {distance_m!r} m must be finite and >= 0")
        if altitude_m != self._altitude_m:
            if not math.isfinite(altitude_m):
                raise InputError(f"altitude = {altitude_m!r} m is not finite")
            self._scales = self.settings._scales_tuple(altitude_m)
            self._altitude_m = altitude_m
        if distance_m > 0.0:
            lu, lv, lw = self._scales[3:]
            n = self.rng.standard_normal(5).tolist()
            e, root = _first_order_gain(distance_m / lu)
            self.x_u = e * self.x_u + root * n[0]
            for state, length, n1, n2 in ((self.x_v, lv, n[1], n[2]), (self.x_w, lw, n[3], n[4])):
                s = distance_m / length
                e, l11, l21, l22 = _second_order_factors(s)
                x1, x2 = state
                state[0] = e * (x1 + s * x2) + l11 * n1
                state[1] = e * x2 + l21 * n1 + l22 * n2
        self.distance_m += distance_m

    def turbulence(self) -> tuple[float, float, float]:
        """Dryden components (u, v, w) [m/s] in the path frame at the current distance (no gust)."""
        su, sv, sw = self._scales[:3]
        return su * self.x_u, sv * self.x_v[0], sw * self.x_w[0]

    def path_components(self) -> tuple[float, float, float]:
        """Turbulence plus the discrete gust, (u, v, w) [m/s] in the path frame."""
        components = list(self.turbulence())
        settings = self.settings
        if settings.gust_amplitude_m_s != 0.0:
            components[settings.gust_direction - 1] += float(one_minus_cosine(
                self.distance_m, settings.gust_amplitude_m_s, settings.gust_length_m, settings.gust_start_m))
        return tuple(components)

    def ned(self, flight_path_angle_rad: float, heading_rad: float) -> tuple[float, float, float]:
        """The total wind in NED [m/s]: mean wind plus the path-frame components rotated."""
        north, east, down = path_to_ned(flight_path_angle_rad, heading_rad, *self.path_components())
        mean = self.settings.mean_wind_ned_m_s
        return mean[0] + north, mean[1] + east, mean[2] + down

    def state_dict(self) -> dict:
        """The whole state (for FMU get/set state): distance, process states and the generator's."""
        return {"distance_m": self.distance_m, "x_u": self.x_u, "x_v": list(self.x_v), "x_w": list(self.x_w),
                "rng": self.rng.bit_generator.state, "scales": list(self._scales) + [self._altitude_m]}

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`."""
        self.distance_m = float(state["distance_m"])
        self.x_u = float(state["x_u"])
        self.x_v = [float(v) for v in state["x_v"]]
        self.x_w = [float(v) for v in state["x_w"]]
        self.rng.bit_generator.state = state["rng"]
        self._scales = tuple(float(v) for v in state["scales"][:6])
        self._altitude_m = float(state["scales"][6])
