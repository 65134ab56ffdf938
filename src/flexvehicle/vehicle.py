"""Vehicle data: geometry, distributed structural properties, lift shape, stations, motor.

A vehicle is described by a JSON file (schema below) and held as a frozen :class:`Vehicle`.
:func:`load_vehicle` reads and validates a file, :func:`vehicle_from_dict` validates a
dictionary, :func:`vehicle_a` returns the embedded reference vehicle A of SPEC section 6
(``data/vehicle_a.json``, a reconstruction: the paper's Fig. 3 data are not in its text).

Every validation error is an :class:`~flexvehicle.errors.InputError` whose one-line message
names the field (a dotted path such as ``properties.segments[2].end_m``) and the value.

JSON schema
-----------
Structural stations ``s`` are measured from the nose tip, positive aft, ``s`` in [0, L] [m].

.. code-block:: text

    {
      "name": "vehicle A",                       string, required
      "description": "...",                      string, optional
      "length_m": 10.0,                          L > 0
      "diameter_m": 0.5,                         D > 0 (reference area pi D^2 / 4, length D)
      "properties": {                            distributed properties, one of two kinds:
        "kind": "segments",                      piecewise constant; the segments must cover
        "segments": [                            [0, L] without gaps or overlaps, in order
          {"start_m": 0.0, "end_m": 1.5,
           "mass_per_length_kg_per_m": 80.0,     m(s) > 0            [kg/m]
           "bending_stiffness_n_m2": 2.002e7,    EI(s) > 0 (both planes) [N m^2]
           "torsional_stiffness_n_m2": 1.5e7,    GJ(s) > 0           [N m^2]
           "torsional_inertia_kg_m": 2.5},       i_x(s) > 0, roll inertia per length [kg m]
          ...]
      }  or {
        "kind": "stations",                      tabulated, linear between stations;
        "station_m": [0.0, ..., 10.0],           strictly increasing from 0 to L
        "mass_per_length_kg_per_m": [...],       one value per station, each > 0
        "bending_stiffness_n_m2": [...],
        "torsional_stiffness_n_m2": [...],
        "torsional_inertia_kg_m": [...]
      },
      "lift_parts": [                            lift-slope shape parts (SPEC section 6)
        {"name": "nose", "shape": "ramp_up", "start_m": 0.0, "end_m": 1.5},
        {"name": "fins", "shape": "uniform", "start_m": 9.4, "end_m": 10.0},
        {"name": "...", "shape": "...", "start_m": .., "end_m": .., "fixed_fraction": 0.1},
        {"name": "tail", "shape": "point", "start_m": 10.0, "end_m": 10.0}
      ],                                         exactly two parts without fixed_fraction
      "fin_station_m": 9.7,                      fin station: roll damping, control loads
      "fin_cn_delta_per_rad": 2.0,               optional, fin control derivatives (SPEC 10):
      "fin_cy_delta_per_rad": 2.0,               CN, CY per rad of fin_pitch, fin_yaw and Cl per
      "fin_cl_delta_per_rad": 0.5,               rad of fin_roll; default vehicle A's values
      "imu_station_m": 2.5,                      optional, sensor station (default min(2.5, L))
      "nozzle_station_m": 10.0,                  thrust station s_T
      "axial_force_station_m": 0.0,              axial aerodynamic force station s_D
      "roll_damping_clp": -8.0,                  Clp <= 0 [1/rad]
      "bending_damping_ratio": 0.02,             mu_i, in [0, 1)
      "torsion_damping_ratio": 0.02,             nu_j, in [0, 1)
      "motor": {"kind": "constant", "thrust_n": 90000.0, "burn_time_s": 4.0}
            or {"kind": "file", "path": "motor.eng"},   CSV time_s,thrust_N or RASP .eng
      "aero_model_file": "",                     "" = embedded vehicle A model, or a path
      "propellant": {                            optional (SPEC section 12): the propellant
        "start_m": 4.0, "end_m": 9.4,            stations the grain occupies, start < end
        "mass_kg": 143.0,                        m_p0 > 0, included in m(s) above (loaded vehicle);
                                                 or "motor": the propellant mass of the RASP .eng
                                                 header of the motor file
        "regression": "uniform",                 "uniform" (default), "from_forward_end" or
                                                 "from_aft_end": how the grain's mass per length
                                                 falls as it burns
        "radius_of_gyration_m": 0.177}           optional roll radius of gyration of the grain
                                                 (default D / (2 sqrt 2), a solid cylinder)
    }

Paths (motor file, aero model file) are relative to the folder of the vehicle file (or to
``base_dir`` for :func:`vehicle_from_dict`) and are stored resolved to absolute paths; their
existence is checked.

Lift-part shapes ``g(s)`` [1/m] have unit integral on [start, end] and vanish outside:
``ramp_up`` g = 2 (s - start) / l^2 (centroid at 2/3 of the part), ``ramp_down``
g = 2 (end - s) / l^2 (centroid at 1/3), ``uniform`` g = 1 / l (centroid at 1/2), with
l = end - start. ``point`` is a concentrated lift slope at the station ``start_m = end_m``
(a Dirac density of unit weight, centroid at the station; it is meant for analytic checks such as
SPEC section 7's free-free beam with point lift slopes at nose and tail): its modal integrals
are the mode values at the station, and :meth:`LiftPart.density` reads zero everywhere, since
a Dirac density has no finite value to plot or tabulate. The lift-slope distribution is c_na(s) = sum_p w_p g_p(s) [1/(m rad)]; the
equations of motion hold the weights of the parts with a ``fixed_fraction`` at
``fixed_fraction * CN_alpha(M)`` and solve the two free weights from CN_alpha(M) and the centre
of pressure (SPEC section 6; the paper's eq. 37 integrals are built on it).
"""

from __future__ import annotations

import copy
import functools
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import files
from .errors import InputError
from .limits import check_name, check_text, shown

#: Names of the four distributed properties, in the order of :class:`PropertyTable` fields.
PROPERTY_KEYS = (
    "mass_per_length_kg_per_m",
    "bending_stiffness_n_m2",
    "torsional_stiffness_n_m2",
    "torsional_inertia_kg_m",
)

#: Lift-part shapes and the position of their centroid as a fraction of the part length.
LIFT_SHAPES = {"ramp_up": 2.0 / 3.0, "ramp_down": 1.0 / 3.0, "uniform": 0.5, "point": 0.0}

#: Motor file suffixes understood by :mod:`flexvehicle.thrust`.
MOTOR_FILE_SUFFIXES = (".csv", ".eng")

_TOP_LEVEL_REQUIRED = (
    "name",
    "length_m",
    "diameter_m",
    "properties",
    "lift_parts",
    "fin_station_m",
    "nozzle_station_m",
    "axial_force_station_m",
    "roll_damping_clp",
    "bending_damping_ratio",
    "torsion_damping_ratio",
    "motor",
)
_TOP_LEVEL_OPTIONAL = ("description", "aero_model_file", "fin_cn_delta_per_rad", "fin_cy_delta_per_rad",
                       "fin_cl_delta_per_rad", "imu_station_m", "propellant")

#: Grain regression models of the ``propellant`` block (SPEC section 12).
PROPELLANT_REGRESSIONS = ("uniform", "from_forward_end", "from_aft_end")

#: Defaults of the optional control and sensor fields: vehicle A's reconstruction (SPEC section 10).
FIN_CONTROL_DEFAULTS = {"fin_cn_delta_per_rad": 2.0, "fin_cy_delta_per_rad": 2.0, "fin_cl_delta_per_rad": 0.5}
IMU_STATION_DEFAULT_M = 2.5

#: Range of every positive quantity of a vehicle file (lengths, m, EI, GJ, i_x, burn time) in SI
#: units: wide enough for any flight vehicle, narrow enough that the finite-element matrices
#: neither overflow nor underflow.
POSITIVE_RANGE = (1.0e-9, 1.0e15)

#: Relative tolerance (of L) for "the same station" (segment joints, ends of the body).
STATION_TOLERANCE = 1e-9

_DATA_DIR = Path(__file__).resolve().parent / "data"
VEHICLE_A_PATH = _DATA_DIR / "vehicle_a.json"


# ---------------------------------------------------------------------------------------------
# Data classes
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class LiftPart:
    """One part of the lift-slope shape: a unit-integral density g(s) [1/m] on [start, end].

    Attributes
    ----------
    name : str
        Unique name of the part (``"nose"``, ``"fins"``).
    shape : str
        ``"ramp_up"``, ``"ramp_down"``, ``"uniform"`` or ``"point"`` (see the module docstring).
    start_m, end_m : float
        Stations [m] of the part's ends, 0 <= start < end <= L; for a ``"point"`` part both
        are the station of the concentrated lift slope.
    fixed_fraction : float or None
        Share of CN_alpha held constant; None for the two free parts whose weights the
        equations of motion solve from CN_alpha(M) and the centre of pressure.
    """

    name: str
    shape: str
    start_m: float
    end_m: float
    fixed_fraction: float | None = None

    @property
    def length_m(self) -> float:
        """Length of the part l = end - start [m]."""
        return self.end_m - self.start_m

    @property
    def is_point(self) -> bool:
        """True for a concentrated lift slope (shape ``"point"``) at ``start_m``."""
        return self.shape == "point"

    @property
    def centroid_m(self) -> float:
        """Station of the centroid of g(s), int s g ds [m] (g has unit integral)."""
        return self.start_m + LIFT_SHAPES[self.shape] * self.length_m

    def density(self, s_m) -> np.ndarray:
        """The shape g(s) [1/m]: unit integral on [start, end], zero outside.

        Parameters
        ----------
        s_m : float or array_like
            Stations [m].

        Returns
        -------
        numpy.ndarray
            g at the stations (same shape as ``s_m``), ends included; zeros for a ``"point"``
            part (a Dirac density has no finite value).
        """
        s = np.asarray(s_m, dtype=float)
        length = self.length_m
        if self.shape == "point":
            return np.zeros_like(s)
        if self.shape == "ramp_up":
            g = 2.0 * (s - self.start_m) / length**2
        elif self.shape == "ramp_down":
            g = 2.0 * (self.end_m - s) / length**2
        else:
            g = np.full_like(s, 1.0 / length)
        inside = (s >= self.start_m) & (s <= self.end_m)
        return np.where(inside, g, 0.0)

    def to_dict(self) -> dict:
        """JSON-able description (the ``lift_parts`` entry of the vehicle file)."""
        data = {"name": self.name, "shape": self.shape, "start_m": self.start_m, "end_m": self.end_m}
        if self.fixed_fraction is not None:
            data["fixed_fraction"] = self.fixed_fraction
        return data


@dataclass(frozen=True)
class Propellant:
    """The propellant of the motor (SPEC section 12), part of the loaded vehicle's m(s).

    Attributes
    ----------
    start_m, end_m : float
        Stations [m] of the grain's ends, start < end.
    mass_kg : float
        Propellant mass m_p0 [kg], spread evenly over [start, end] in the loaded vehicle.
    regression : str
        How the remaining mass per length follows the burned fraction f: ``"uniform"``
        (``(1 - f) m_p0 / l`` over the grain), ``"from_forward_end"`` (the grain ahead of
        ``start + f l`` is gone, the rest full) or ``"from_aft_end"`` (the grain aft of
        ``end - f l`` is gone).
    radius_of_gyration_m : float
        Roll radius of gyration k of the grain: its roll inertia per length is ``k^2`` times its
        mass per length.
    """

    start_m: float
    end_m: float
    mass_kg: float
    regression: str = "uniform"
    radius_of_gyration_m: float = 0.0

    @property
    def length_m(self) -> float:
        return self.end_m - self.start_m

    @property
    def density_kg_per_m(self) -> float:
        """Mass per length of the full grain m_p0 / l [kg/m]."""
        return self.mass_kg / self.length_m

    def burned_interval(self, burned_fraction: float) -> tuple[float, float, float]:
        """(start, end, mass per length) of the burned propellant at a burned fraction: the
        mass per length to take away over [start, end]."""
        f = float(burned_fraction)
        if self.regression == "uniform":
            return self.start_m, self.end_m, f * self.density_kg_per_m
        if self.regression == "from_forward_end":
            return self.start_m, self.start_m + f * self.length_m, self.density_kg_per_m
        return self.end_m - f * self.length_m, self.end_m, self.density_kg_per_m

    def burned_density(self, s_m, burned_fraction: float) -> np.ndarray:
        """Burned propellant mass per length [kg/m] at stations (zero outside the burned part;
        at the burned part's ends the value aft of the point, like a segment table)."""
        s = np.asarray(s_m, dtype=float)
        start, end, density = self.burned_interval(burned_fraction)
        if end <= start:
            return np.zeros_like(s)
        at_end = end >= self.end_m
        inside = (s >= start) & ((s < end) | (at_end & (s <= end)))
        return np.where(inside, density, 0.0)

    def to_dict(self) -> dict:
        return {"start_m": self.start_m, "end_m": self.end_m, "mass_kg": self.mass_kg,
                "regression": self.regression, "radius_of_gyration_m": self.radius_of_gyration_m}


@dataclass(frozen=True)
class PropertyTable:
    """The distributed structural properties along the body.

    Attributes
    ----------
    kind : str
        ``"segments"``: piecewise constant, ``stations_m`` are the segment boundaries and each
        value tuple has one entry per segment. ``"stations"``: tabulated, linear between the
        stations, one value per station.
    stations_m : tuple of float
        Segment boundaries or table stations [m], from 0 to L, strictly increasing.
    mass_per_length_kg_per_m, bending_stiffness_n_m2, torsional_stiffness_n_m2,
    torsional_inertia_kg_m : tuple of float
        m [kg/m], EI [N m^2], GJ [N m^2], i_x [kg m].
    """

    kind: str
    stations_m: tuple
    mass_per_length_kg_per_m: tuple
    bending_stiffness_n_m2: tuple
    torsional_stiffness_n_m2: tuple
    torsional_inertia_kg_m: tuple

    def evaluate(self, key: str, s_m) -> np.ndarray:
        """Value of property ``key`` (one of :data:`PROPERTY_KEYS`) at stations ``s_m``.

        Piecewise-constant data take, at a segment boundary, the value of the segment aft of
        it (the last segment at s = L). Stations outside [0, L] get the value at the nearer end.
        """
        s = np.asarray(s_m, dtype=float)
        stations = np.asarray(self.stations_m)
        values = np.asarray(getattr(self, key))
        if self.kind == "stations":
            return np.interp(s, stations, values)
        index = np.searchsorted(stations, s, side="right") - 1
        index = np.clip(index, 0, len(values) - 1)
        return values[index]

    def to_dict(self) -> dict:
        """JSON-able description (the ``properties`` entry of the vehicle file)."""
        if self.kind == "stations":
            data = {"kind": "stations", "station_m": list(self.stations_m)}
            for key in PROPERTY_KEYS:
                data[key] = list(getattr(self, key))
            return data
        segments = []
        for index in range(len(self.stations_m) - 1):
            segment = {"start_m": self.stations_m[index], "end_m": self.stations_m[index + 1]}
            for key in PROPERTY_KEYS:
                segment[key] = getattr(self, key)[index]
            segments.append(segment)
        return {"kind": "segments", "segments": segments}


@dataclass(frozen=True)
class Vehicle:
    """A validated flexible vehicle (build it with :func:`load_vehicle` or
    :func:`vehicle_from_dict`).

    Attributes
    ----------
    name : str
    length_m, diameter_m : float
        L and D [m].
    properties : PropertyTable
        m(s), EI(s), GJ(s), i_x(s); use the methods below to evaluate them.
    lift_parts : tuple of LiftPart
    fin_station_m, nozzle_station_m, axial_force_station_m : float
        s_fin, s_T, s_D [m].
    roll_damping_clp : float
        Clp [1/rad] (with the non-dimensional rate p D / (2 V)).
    bending_damping_ratio, torsion_damping_ratio : float
        Modal damping ratios mu_i, nu_j.
    motor : dict
        ``{"kind": "constant", "thrust_n", "burn_time_s"}`` or ``{"kind": "file", "path"}``
        (absolute path). Treat it as read-only.
    aero_model_file : str or None
        Absolute path of the aerodynamic model JSON, None for the embedded vehicle A model.
    source_path : str or None
        The file the vehicle was read from (not compared, not written by :meth:`to_dict`).
    description : str
    fin_cn_delta_per_rad, fin_cy_delta_per_rad, fin_cl_delta_per_rad : float
        Fin control derivatives [1/rad] (SPEC section 10): CN per rad of ``fin_pitch``, CY per
        rad of ``fin_yaw``, Cl per rad of ``fin_roll``; the force acts at ``fin_station_m``.
    imu_station_m : float
        Station of the rate gyro and accelerometer [m] (SPEC section 10).
    propellant : Propellant or None
        The motor's propellant (SPEC section 12); None: a constant-mass vehicle.
    burned_fraction : float
        Burned fraction f of the propellant in [0, 1] that :meth:`mass_per_length` and
        :meth:`torsional_inertia` describe (0: the loaded vehicle of the file); set it with
        :meth:`at_burned_fraction`.
    """

    name: str
    length_m: float
    diameter_m: float
    properties: PropertyTable
    lift_parts: tuple
    fin_station_m: float
    nozzle_station_m: float
    axial_force_station_m: float
    roll_damping_clp: float
    bending_damping_ratio: float
    torsion_damping_ratio: float
    motor: dict = field(hash=False)
    aero_model_file: str | None = None
    source_path: str | None = field(default=None, compare=False)
    description: str = ""
    fin_cn_delta_per_rad: float = FIN_CONTROL_DEFAULTS["fin_cn_delta_per_rad"]
    fin_cy_delta_per_rad: float = FIN_CONTROL_DEFAULTS["fin_cy_delta_per_rad"]
    fin_cl_delta_per_rad: float = FIN_CONTROL_DEFAULTS["fin_cl_delta_per_rad"]
    imu_station_m: float = IMU_STATION_DEFAULT_M
    propellant: Propellant | None = None
    burned_fraction: float = 0.0

    def at_burned_fraction(self, burned_fraction: float) -> "Vehicle":
        """The vehicle with a burned fraction f of its propellant gone (f in [0, 1])."""
        from dataclasses import replace

        if self.propellant is None:
            raise InputError(f"vehicle {self.name!r} has no propellant block: no burned fraction")
        f = float(burned_fraction)
        if not (math.isfinite(f) and 0.0 <= f <= 1.0):
            raise InputError(f"burned fraction {burned_fraction!r} must be within [0, 1]")
        return replace(self, burned_fraction=f)

    @property
    def reference_area_m2(self) -> float:
        """Aerodynamic reference area S = pi D^2 / 4 [m^2]."""
        return math.pi * self.diameter_m**2 / 4.0

    @property
    def free_lift_parts(self) -> tuple:
        """The two lift parts without a fixed fraction (their weights are solved for)."""
        return tuple(part for part in self.lift_parts if part.fixed_fraction is None)

    def mass_per_length(self, s_m) -> np.ndarray:
        """m(s) [kg/m] at stations ``s_m`` [m] (vectorized), less the burned propellant."""
        values = self.properties.evaluate("mass_per_length_kg_per_m", s_m)
        if self.propellant is None or self.burned_fraction == 0.0:
            return values
        return values - self.propellant.burned_density(s_m, self.burned_fraction)

    def bending_stiffness(self, s_m) -> np.ndarray:
        """EI(s) [N m^2], the same in both bending planes."""
        return self.properties.evaluate("bending_stiffness_n_m2", s_m)

    def torsional_stiffness(self, s_m) -> np.ndarray:
        """GJ(s) [N m^2]."""
        return self.properties.evaluate("torsional_stiffness_n_m2", s_m)

    def torsional_inertia(self, s_m) -> np.ndarray:
        """i_x(s) [kg m]: roll moment of inertia per unit length (rho J of eq. 7), less the
        burned propellant's (k^2 times its mass per length)."""
        values = self.properties.evaluate("torsional_inertia_kg_m", s_m)
        if self.propellant is None or self.burned_fraction == 0.0:
            return values
        k = self.propellant.radius_of_gyration_m
        return values - k * k * self.propellant.burned_density(s_m, self.burned_fraction)

    def breakpoints(self) -> np.ndarray:
        """Stations [m] that must be finite-element nodes, sorted and unique.

        The body ends, every property segment boundary or table station, the ends of every
        lift part, and the fin, nozzle and axial-force stations: between two of them every
        property and lift shape is a polynomial of degree <= 1, so Gauss quadrature on each
        element is exact.
        """
        stations = [0.0, self.length_m, self.fin_station_m, self.nozzle_station_m, self.axial_force_station_m]
        stations.extend(self.properties.stations_m)
        for part in self.lift_parts:
            stations.extend((part.start_m, part.end_m))
        if self.propellant is not None:  # the grain's ends and the burn front
            stations.extend((self.propellant.start_m, self.propellant.end_m))
            if self.burned_fraction > 0.0:
                stations.extend(self.propellant.burned_interval(self.burned_fraction)[:2])
        stations = np.sort(np.asarray(stations, dtype=float))
        tolerance = STATION_TOLERANCE * self.length_m
        unique = [stations[0]]
        for station in stations[1:]:
            if station - unique[-1] > tolerance:
                unique.append(station)
        unique[0] = 0.0
        unique[-1] = self.length_m
        return np.asarray(unique)

    def to_dict(self) -> dict:
        """JSON-able description that :func:`vehicle_from_dict` turns back into an equal vehicle."""
        data = {"name": self.name}
        if self.description:
            data["description"] = self.description
        data.update(
            {
                "length_m": self.length_m,
                "diameter_m": self.diameter_m,
                "properties": self.properties.to_dict(),
                "lift_parts": [part.to_dict() for part in self.lift_parts],
                "fin_station_m": self.fin_station_m,
                "nozzle_station_m": self.nozzle_station_m,
                "axial_force_station_m": self.axial_force_station_m,
                "roll_damping_clp": self.roll_damping_clp,
                "bending_damping_ratio": self.bending_damping_ratio,
                "torsion_damping_ratio": self.torsion_damping_ratio,
                "motor": dict(self.motor),
                "aero_model_file": self.aero_model_file or "",
                "fin_cn_delta_per_rad": self.fin_cn_delta_per_rad,
                "fin_cy_delta_per_rad": self.fin_cy_delta_per_rad,
                "fin_cl_delta_per_rad": self.fin_cl_delta_per_rad,
                "imu_station_m": self.imu_station_m,
            }
        )
        if self.propellant is not None:
            data["propellant"] = self.propellant.to_dict()
        return data


# ---------------------------------------------------------------------------------------------
# Loading and validation
# ---------------------------------------------------------------------------------------------


def load_vehicle(path) -> Vehicle:
    """Read and validate a vehicle JSON file.

    Parameters
    ----------
    path : str or path-like
        The vehicle file; relative paths inside it are taken from its folder.

    Returns
    -------
    Vehicle

    Raises
    ------
    InputError
        File missing or unreadable, not JSON, or any field invalid (the message names the
        file, the field and the value).
    """
    path = Path(path)
    what = f"vehicle file {str(path)!r}"
    text = files.read_text(path, what, files.MAX_JSON_BYTES)
    try:
        data = files.parse_json(text, what)
    except json.JSONDecodeError as error:
        raise InputError(
            f"vehicle file {str(path)!r}: not valid JSON: {error.msg} at line {error.lineno} column {error.colno}"
        ) from None
    resolved = path.resolve()
    return _build_vehicle(data, resolved.parent, f"vehicle file {str(path)!r}", str(resolved))


def vehicle_from_dict(data: dict, base_dir=None) -> Vehicle:
    """Validate a vehicle description (the JSON schema of the module docstring).

    Parameters
    ----------
    data : dict
        The description.
    base_dir : str or path-like, optional
        Folder that relative motor and aero-model paths are taken from (default: the current
        working directory).

    Returns
    -------
    Vehicle

    Raises
    ------
    InputError
        Any field invalid; the message names the field and the value.
    """
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    return _build_vehicle(data, base.resolve(), "vehicle", None)


#: Vehicle A's description, read when the module is imported: a bundled copy of the package
#: (inside an FMU) keeps working after its files are removed, e.g. when a host frees the
#: instance that extracted them while another instance still runs.
_VEHICLE_A_DATA = json.loads(VEHICLE_A_PATH.read_text(encoding="utf-8"))


VEHICLE_A_PROPELLANT_PATH = _DATA_DIR / "vehicle_a_propellant.json"
#: Read at import like :data:`_VEHICLE_A_DATA`: a FlexibleVehicle FMU whose first instance's
#: extracted files are gone (flexcosim's second run, a host that re-extracts) still builds it.
_VEHICLE_A_PROPELLANT_DATA = json.loads(VEHICLE_A_PROPELLANT_PATH.read_text(encoding="utf-8"))


def vehicle_a_propellant() -> Vehicle:
    """Vehicle A with its propellant (SPEC section 12): the printed vehicle A, loaded, with a
    143 kg grain (13.0 % of 1099 kg) over the motor section [4.0, 9.4] m, burning uniformly.
    At burned fraction 0 its mass distribution is vehicle A's."""
    path = VEHICLE_A_PROPELLANT_PATH
    return _build_vehicle(copy.deepcopy(_VEHICLE_A_PROPELLANT_DATA), path.parent, f"vehicle file {str(path)!r}",
                          str(path))


@functools.lru_cache(maxsize=1)
def vehicle_a() -> Vehicle:
    """The embedded reference vehicle A (SPEC section 6, a reconstruction), cached."""
    return _build_vehicle(copy.deepcopy(_VEHICLE_A_DATA), VEHICLE_A_PATH.parent,
                          f"vehicle file {str(VEHICLE_A_PATH)!r}", str(VEHICLE_A_PATH))


class _Context:
    """Builds error messages ``<source>: field '<path>' = <value>: <reason>``."""

    def __init__(self, source: str):
        self.source = source
        #: True once the top level has exactly a vehicle file's keys: only then are values
        #: shown (a credentials file named as a vehicle file must not be printed).
        self.recognized = False

    def fail(self, field_path: str, value, reason: str):
        raise InputError(f"{self.source}: field {field_path!r} = {_show(value, self.recognized)}: {reason}")

    def object(self, value, field_path: str, required, optional=()) -> dict:
        if not isinstance(value, dict):
            self.fail(field_path, value, "must be a JSON object")
        allowed = set(required) | set(optional)
        for key in value:
            if key not in allowed:
                where = f"{field_path}.{key}" if field_path else key
                self.fail(where, value[key], f"unknown key (allowed: {', '.join(sorted(allowed))})")
        for key in required:
            if key not in value:
                where = f"{field_path}.{key}" if field_path else key
                raise InputError(f"{self.source}: field {where!r} is missing")
        return value

    def number(self, value, field_path: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(field_path, value, "must be a number")
        try:
            number = float(value)
        except OverflowError:
            number = math.inf
        if not math.isfinite(number):
            self.fail(field_path, value, "must be finite")
        return number

    def positive(self, value, field_path: str) -> float:
        number = self.number(value, field_path)
        if number <= 0.0:
            self.fail(field_path, value, "must be positive")
        low, high = POSITIVE_RANGE
        if not low <= number <= high:
            self.fail(field_path, value, f"must be within [{low:g}, {high:g}] (SI units)")
        return number

    def string(self, value, field_path: str, allow_empty: bool = False) -> str:
        if not isinstance(value, str):
            self.fail(field_path, value, "must be a string")
        if not allow_empty and not value.strip():
            self.fail(field_path, value, "must not be empty")
        return value

    def station(self, value, field_path: str, length_m: float) -> float:
        station = self.number(value, field_path)
        tolerance = STATION_TOLERANCE * length_m
        if station < -tolerance or station > length_m + tolerance:
            self.fail(field_path, value, f"station outside [0, {length_m:g}] m")
        return min(max(station, 0.0), length_m)


def _show(value, recognized: bool = True) -> str:
    """The value in a message: as JSON, cut to 60 characters, in a file recognized as a vehicle
    file; else only a number (cut) or the type and size (:func:`flexvehicle.limits.shown`), since
    a file named as a vehicle file may be any JSON file and its content is not to be printed."""
    if recognized and isinstance(value, str):
        text = json.dumps(value)
        return text if len(text) <= 60 else text[:57] + "..."
    return shown(value, recognized)


def _build_vehicle(data, base_dir: Path, source: str, source_path: str | None) -> Vehicle:
    ctx = _Context(source)
    ctx.object(data, "", _TOP_LEVEL_REQUIRED, _TOP_LEVEL_OPTIONAL)
    ctx.recognized = True
    name = check_name(ctx.string(data["name"], "name"), f"{source}: field 'name'")
    description = check_text(ctx.string(data.get("description", ""), "description", allow_empty=True),
                             f"{source}: field 'description'")
    length_m = ctx.positive(data["length_m"], "length_m")
    diameter_m = ctx.positive(data["diameter_m"], "diameter_m")
    properties = _build_properties(ctx, data["properties"], length_m)
    lift_parts = _build_lift_parts(ctx, data["lift_parts"], length_m)
    fin_station_m = ctx.station(data["fin_station_m"], "fin_station_m", length_m)
    nozzle_station_m = ctx.station(data["nozzle_station_m"], "nozzle_station_m", length_m)
    axial_force_station_m = ctx.station(data["axial_force_station_m"], "axial_force_station_m", length_m)
    roll_damping_clp = ctx.number(data["roll_damping_clp"], "roll_damping_clp")
    if roll_damping_clp > 0.0:
        ctx.fail("roll_damping_clp", data["roll_damping_clp"], "must be <= 0 (a damping derivative)")
    ratios = {}
    for key in ("bending_damping_ratio", "torsion_damping_ratio"):
        ratio = ctx.number(data[key], key)
        if not 0.0 <= ratio < 1.0:
            ctx.fail(key, data[key], "must be in [0, 1)")
        ratios[key] = ratio
    motor = _build_motor(ctx, data["motor"], base_dir)
    aero_model_file = _build_aero_model_file(ctx, data.get("aero_model_file", ""), base_dir)
    control = {key: ctx.number(data.get(key, default), key) for key, default in FIN_CONTROL_DEFAULTS.items()}
    imu_station_m = ctx.station(data.get("imu_station_m", min(IMU_STATION_DEFAULT_M, length_m)), "imu_station_m",
                                length_m)
    return Vehicle(
        name=name,
        length_m=length_m,
        diameter_m=diameter_m,
        properties=properties,
        lift_parts=lift_parts,
        fin_station_m=fin_station_m,
        nozzle_station_m=nozzle_station_m,
        axial_force_station_m=axial_force_station_m,
        roll_damping_clp=roll_damping_clp,
        bending_damping_ratio=ratios["bending_damping_ratio"],
        torsion_damping_ratio=ratios["torsion_damping_ratio"],
        motor=motor,
        aero_model_file=aero_model_file,
        source_path=source_path,
        description=description,
        imu_station_m=imu_station_m,
        propellant=_build_propellant(ctx, data["propellant"], length_m, diameter_m, properties, motor)
        if "propellant" in data else None,
        **control,
    )


def _build_propellant(ctx: _Context, value, length_m: float, diameter_m: float, properties,
                      motor: dict) -> Propellant:
    """The ``propellant`` block: stations, mass, regression; the dry vehicle must keep m > 0."""
    ctx.object(value, "propellant", ("start_m", "end_m", "mass_kg"), ("regression", "radius_of_gyration_m"))
    start = ctx.station(value["start_m"], "propellant.start_m", length_m)
    end = ctx.station(value["end_m"], "propellant.end_m", length_m)
    if not end > start:
        ctx.fail("propellant.end_m", value["end_m"], f"must be greater than propellant.start_m = {start:g}")
    if value["mass_kg"] == "motor":
        if motor.get("kind") != "file" or not str(motor.get("path", "")).lower().endswith(".eng"):
            ctx.fail("propellant.mass_kg", "motor", "\"motor\" needs a RASP .eng motor file (its header gives "
                     "the propellant mass)")
        from .thrust import eng_propellant_kg

        mass = eng_propellant_kg(motor["path"])
    else:
        mass = ctx.positive(value["mass_kg"], "propellant.mass_kg")
    regression = value.get("regression", "uniform")
    if regression not in PROPELLANT_REGRESSIONS:
        ctx.fail("propellant.regression", regression, f"must be one of {', '.join(PROPELLANT_REGRESSIONS)}")
    if "radius_of_gyration_m" in value:
        k = ctx.number(value["radius_of_gyration_m"], "propellant.radius_of_gyration_m")
        if not 0.0 <= k <= diameter_m / 2.0:
            ctx.fail("propellant.radius_of_gyration_m", value["radius_of_gyration_m"],
                     f"must be within [0, D/2 = {diameter_m / 2.0:g}] m")
    else:
        k = diameter_m / (2.0 * math.sqrt(2.0))
    propellant = Propellant(start, end, mass, regression, k)
    # the dry vehicle (everything burned) must keep a positive mass and roll inertia per length
    nodes = np.unique(np.concatenate([[start, end], [t for t in properties.stations_m if start < t < end]]))
    probe = np.concatenate([nodes, 0.5 * (nodes[1:] + nodes[:-1])])
    dry_mass = properties.evaluate("mass_per_length_kg_per_m", probe) - propellant.density_kg_per_m
    inside = (probe >= start) & (probe < end) if end < length_m else (probe >= start)
    if np.any(dry_mass[inside] <= 0.0):
        where = float(probe[inside][np.argmin(dry_mass[inside])])
        ctx.fail("propellant.mass_kg", value["mass_kg"],
                 f"the grain's {propellant.density_kg_per_m:.6g} kg/m exceeds the vehicle's mass per length "
                 f"at s = {where:g} m (the burned-out vehicle would have m <= 0)")
    dry_inertia = properties.evaluate("torsional_inertia_kg_m", probe) - k * k * propellant.density_kg_per_m
    if np.any(dry_inertia[inside] <= 0.0):
        ctx.fail("propellant.radius_of_gyration_m", value.get("radius_of_gyration_m", k),
                 "the grain's roll inertia exceeds the vehicle's i_x (the burned-out vehicle would have i_x <= 0)")
    return propellant


def _build_properties(ctx: _Context, value, length_m: float) -> PropertyTable:
    if not isinstance(value, dict):
        ctx.fail("properties", value, "must be a JSON object")
    kind = value.get("kind")
    if kind == "segments":
        return _build_segments(ctx, value, length_m)
    if kind == "stations":
        return _build_stations(ctx, value, length_m)
    if "kind" not in value:
        raise InputError(f"{ctx.source}: field 'properties.kind' is missing")
    ctx.fail("properties.kind", kind, "must be 'segments' or 'stations'")


def _build_segments(ctx: _Context, value: dict, length_m: float) -> PropertyTable:
    ctx.object(value, "properties", ("kind", "segments"))
    segments = value["segments"]
    if not isinstance(segments, list) or not segments:
        ctx.fail("properties.segments", segments, "must be a non-empty list of segments")
    tolerance = STATION_TOLERANCE * length_m
    boundaries = []
    columns = {key: [] for key in PROPERTY_KEYS}
    for index, segment in enumerate(segments):
        where = f"properties.segments[{index}]"
        ctx.object(segment, where, ("start_m", "end_m") + PROPERTY_KEYS)
        start = ctx.station(segment["start_m"], f"{where}.start_m", length_m)
        end = ctx.station(segment["end_m"], f"{where}.end_m", length_m)
        if end <= start + tolerance:
            ctx.fail(f"{where}.end_m", segment["end_m"], f"must be greater than start_m = {start:g}")
        if index == 0:
            if start > tolerance:
                ctx.fail(f"{where}.start_m", segment["start_m"], "the first segment must start at the nose (0 m)")
            boundaries.append(0.0)
        else:
            previous_end = boundaries[-1]
            if abs(start - previous_end) > tolerance:
                reason = "gap after" if start > previous_end else "overlaps"
                ctx.fail(
                    f"{where}.start_m",
                    segment["start_m"],
                    f"segments do not cover the length: {reason} the previous segment ending at {previous_end:g} m",
                )
        boundaries.append(end)
        for key in PROPERTY_KEYS:
            columns[key].append(ctx.positive(segment[key], f"{where}.{key}"))
    if abs(boundaries[-1] - length_m) > tolerance:
        last = len(segments) - 1
        ctx.fail(
            f"properties.segments[{last}].end_m",
            segments[last]["end_m"],
            f"segments do not cover the length: the last segment must end at length_m = {length_m:g}",
        )
    boundaries[-1] = length_m
    return PropertyTable("segments", tuple(boundaries), *(tuple(columns[key]) for key in PROPERTY_KEYS))


def _build_stations(ctx: _Context, value: dict, length_m: float) -> PropertyTable:
    ctx.object(value, "properties", ("kind", "station_m") + PROPERTY_KEYS)
    tolerance = STATION_TOLERANCE * length_m
    raw_stations = value["station_m"]
    if not isinstance(raw_stations, list) or len(raw_stations) < 2:
        ctx.fail("properties.station_m", raw_stations, "must be a list of at least 2 stations")
    stations = []
    for index, raw in enumerate(raw_stations):
        station = ctx.station(raw, f"properties.station_m[{index}]", length_m)
        if stations and station <= stations[-1] + tolerance:
            ctx.fail(f"properties.station_m[{index}]", raw, "stations must be strictly increasing")
        stations.append(station)
    if stations[0] > tolerance:
        ctx.fail("properties.station_m[0]", raw_stations[0], "the table must start at the nose (0 m)")
    if abs(stations[-1] - length_m) > tolerance:
        ctx.fail(
            f"properties.station_m[{len(stations) - 1}]",
            raw_stations[-1],
            f"the table must end at length_m = {length_m:g}",
        )
    stations[0], stations[-1] = 0.0, length_m
    columns = []
    for key in PROPERTY_KEYS:
        raw_values = value[key]
        if not isinstance(raw_values, list) or len(raw_values) != len(stations):
            ctx.fail(f"properties.{key}", raw_values, f"must be a list of {len(stations)} values (one per station)")
        columns.append(tuple(ctx.positive(raw, f"properties.{key}[{index}]") for index, raw in enumerate(raw_values)))
    return PropertyTable("stations", tuple(stations), *columns)


def _build_lift_parts(ctx: _Context, value, length_m: float) -> tuple:
    if not isinstance(value, list) or not value:
        ctx.fail("lift_parts", value, "must be a non-empty list of parts")
    tolerance = STATION_TOLERANCE * length_m
    parts = []
    for index, raw in enumerate(value):
        where = f"lift_parts[{index}]"
        ctx.object(raw, where, ("name", "shape", "start_m", "end_m"), ("fixed_fraction",))
        name = ctx.string(raw["name"], f"{where}.name")
        if any(part.name == name for part in parts):
            ctx.fail(f"{where}.name", name, "duplicate part name")
        shape = raw["shape"]
        if shape not in LIFT_SHAPES:
            ctx.fail(f"{where}.shape", shape, f"must be one of {', '.join(LIFT_SHAPES)}")
        start = ctx.station(raw["start_m"], f"{where}.start_m", length_m)
        end = ctx.station(raw["end_m"], f"{where}.end_m", length_m)
        if shape == "point":
            if abs(end - start) > tolerance:
                ctx.fail(f"{where}.end_m", raw["end_m"], f"a point part must end where it starts (start_m = {start:g})")
            end = start
        elif end <= start + tolerance:
            ctx.fail(f"{where}.end_m", raw["end_m"], f"must be greater than start_m = {start:g}")
        fixed = raw.get("fixed_fraction")
        if fixed is not None:
            fixed = ctx.number(fixed, f"{where}.fixed_fraction")
        parts.append(LiftPart(name=name, shape=shape, start_m=start, end_m=end, fixed_fraction=fixed))
    free = [part for part in parts if part.fixed_fraction is None]
    if len(free) != 2:
        names = [part.name for part in free]
        ctx.fail(
            "lift_parts",
            names,
            f"exactly two parts must be free (without fixed_fraction), found {len(free)}",
        )
    if abs(free[0].centroid_m - free[1].centroid_m) <= 1e-6 * length_m:
        ctx.fail(
            "lift_parts",
            [part.name for part in free],
            f"the two free parts have the same centroid ({free[0].centroid_m:g} m); "
            "their weights cannot be solved from the centre of pressure",
        )
    return tuple(parts)


def _resolve_existing(ctx: _Context, raw: str, field_path: str, base_dir: Path) -> str:
    path = Path(os.path.expanduser(raw))
    if not path.is_absolute():
        path = base_dir / path
    path = path.resolve()
    if not path.exists():
        ctx.fail(field_path, raw, f"file not found (resolved to {str(path)!r})")
    try:
        files.regular_file_size(path, f"file {str(path)!r}")
    except InputError as error:
        ctx.fail(field_path, raw, str(error))
    return str(path)


def _build_motor(ctx: _Context, value, base_dir: Path) -> dict:
    if not isinstance(value, dict):
        ctx.fail("motor", value, "must be a JSON object")
    kind = value.get("kind")
    if kind == "constant":
        ctx.object(value, "motor", ("kind", "thrust_n", "burn_time_s"))
        thrust_n = ctx.number(value["thrust_n"], "motor.thrust_n")
        if thrust_n < 0.0:
            ctx.fail("motor.thrust_n", value["thrust_n"], "must be >= 0")
        burn_time_s = ctx.positive(value["burn_time_s"], "motor.burn_time_s")
        return {"kind": "constant", "thrust_n": thrust_n, "burn_time_s": burn_time_s}
    if kind == "file":
        ctx.object(value, "motor", ("kind", "path"))
        raw = ctx.string(value["path"], "motor.path")
        if Path(raw).suffix.lower() not in MOTOR_FILE_SUFFIXES:
            ctx.fail("motor.path", raw, "must be a .csv (time_s,thrust_N) or RASP .eng file")
        return {"kind": "file", "path": _resolve_existing(ctx, raw, "motor.path", base_dir)}
    if "kind" not in value:
        raise InputError(f"{ctx.source}: field 'motor.kind' is missing")
    ctx.fail("motor.kind", kind, "must be 'constant' or 'file'")


def _build_aero_model_file(ctx: _Context, value, base_dir: Path) -> str | None:
    raw = ctx.string(value, "aero_model_file", allow_empty=True)
    if not raw.strip():
        return None
    return _resolve_existing(ctx, raw, "aero_model_file", base_dir)
