"""Motor thrust against time: constant burns, CSV tables and RASP ``.eng`` files.

A :class:`ThrustCurve` gives ``thrust_n(t_s)`` [N] and ``motor_on(t_s)`` at flight time t [s],
vectorized over numpy arrays, plus fast scalar paths (``thrust_n_scalar``, ``motor_on_scalar``)
for per-step use. Two options apply to every curve::

    thrust(t) = thrust_scale * curve(t - ignition_time_s)

``motor_on(t)`` is True exactly where ``thrust(t) > 0``: the motor burns (the aerodynamic model
switches the axial-force coefficient between its motor-on and motor-off forms on it).

Sources
-------
- :meth:`ThrustCurve.constant`: ``thrust_n`` for ``0 <= t < burn_time_s`` (of curve time),
  zero before and after. :func:`vehicle_a_motor` is 90 kN for 4 s (SPEC section 6).
- CSV (``.csv``): a header ``time_s,thrust_N`` (also accepted: ``time [s],thrust [N]``, the
  header style of :mod:`flexvehicle.results`), then one ``time,thrust`` row per point; blank
  lines and lines starting with ``#`` are skipped. The table is taken literally: linear
  interpolation between its points, zero before the first and after the last point.
- RASP (``.eng``, the format of thrustcurve.org, RockSim and OpenRocket): comment lines start
  with ``;`` (a ``;`` also ends a data line early), then one header line of seven fields
  ``name diameter_mm length_mm delays propellant_kg total_kg manufacturer``, then
  ``time thrust`` pairs. t = 0: the format leaves the ignition point implicit, so when the first
  point is at t > 0 the curve starts at (0 s, 0 N) and ramps linearly to it, as RASP and
  OpenRocket read these files; a point given at t = 0 is used as it is. Zero after the last point
  (which is normally 0 N).

Tables need strictly increasing, non-negative, finite times and non-negative finite thrusts, at
least two points. A malformed file raises a one-line :class:`InputError` naming the file and the
line.
"""

from __future__ import annotations

import bisect
import csv
import math
import os
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from . import files
from .errors import InputError
from .limits import MAX_THRUST_SCALE, shown, shown_name

#: Vehicle A's motor (SPEC section 6): 90 kN constant thrust from t = 0 to 4 s.
VEHICLE_A_THRUST_N = 90.0e3
VEHICLE_A_BURN_TIME_S = 4.0

_CSV_TIME_HEADERS = {"time_s", "time [s]", "t_s", "t [s]"}
_CSV_THRUST_HEADERS = {"thrust_n", "thrust [n]", "force_n", "force [n]"}


def _finite_float(value, field: str) -> float:
    if isinstance(value, bool):
        raise InputError(f"{field} = {shown(value)} is not a number")
    try:
        number = float(value)
    except (TypeError, ValueError):  # from a vehicle file recognized as one
        raise InputError(f"{field} = {shown(value, True)} is not a number") from None
    except OverflowError:
        number = math.inf
    if not math.isfinite(number):
        raise InputError(f"{field} = {number!r} must be finite")
    return number


class ThrustCurve:
    """Thrust [N] against flight time [s] of one motor.

    Build it with :meth:`constant`, :meth:`from_table`, :meth:`from_file` (CSV or RASP
    ``.eng``), :meth:`from_spec` (the vehicle JSON motor entry) or :func:`vehicle_a_motor`;
    :meth:`with_options` sets the thrust scale and ignition time. Instances are immutable.

    Attributes
    ----------
    kind : str
        ``"constant"`` (a step: on for ``0 <= t' < burn``) or ``"table"`` (linear interpolation).
    time_s, curve_thrust_n : numpy.ndarray
        Curve points before scaling and shifting (read-only). For ``"constant"``:
        ``[0, burn]`` and ``[T, T]``.
    thrust_scale : float
        Factor on the thrust (>= 0).
    ignition_time_s : float
        Flight time of the curve's t = 0 [s].
    source : str
        Where the curve came from (file path or a description).
    """

    __slots__ = ("kind", "time_s", "curve_thrust_n", "thrust_scale", "ignition_time_s",
                 "source", "_times", "_thrusts", "_start_s", "_end_s")

    def __init__(self, kind: str, time_s, thrust_n, *, thrust_scale: float = 1.0,
                 ignition_time_s: float = 0.0, source: str = ""):
        if kind not in ("constant", "table"):
            raise InputError(f"thrust curve kind = {kind!r} must be 'constant' or 'table'")
        times = np.array(time_s, dtype=float)
        thrusts = np.array(thrust_n, dtype=float)
        _check_table(times, thrusts, source or "thrust curve")
        if kind == "constant" and (times.size != 2 or times[0] != 0.0 or thrusts[0] != thrusts[1]):
            raise InputError("a constant thrust curve needs time_s = [0, burn] and equal thrusts")
        scale = _finite_float(thrust_scale, "thrust_scale")
        if not 0.0 <= scale <= MAX_THRUST_SCALE:
            raise InputError(f"thrust_scale = {scale!r} must be within [0, {MAX_THRUST_SCALE:g}]")
        ignition = _finite_float(ignition_time_s, "ignition_time_s")
        times.setflags(write=False)
        thrusts.setflags(write=False)
        set_ = object.__setattr__
        set_(self, "kind", kind)
        set_(self, "time_s", times)
        set_(self, "curve_thrust_n", thrusts)
        set_(self, "thrust_scale", scale)
        set_(self, "ignition_time_s", ignition)
        set_(self, "source", str(source))
        # Plain lists and floats for the scalar path (no numpy call per step).
        set_(self, "_times", [float(t) for t in times])
        set_(self, "_thrusts", [float(f) for f in thrusts])
        set_(self, "_start_s", float(times[0]))
        set_(self, "_end_s", float(times[-1]))

    def __setattr__(self, name, value):
        raise AttributeError("ThrustCurve is immutable; use with_options()")

    def __repr__(self) -> str:
        return (f"ThrustCurve({self.kind!r}, {len(self._times)} points, "
                f"thrust_scale={self.thrust_scale!r}, ignition_time_s={self.ignition_time_s!r}, "
                f"source={self.source!r})")

    def __eq__(self, other) -> bool:
        if not isinstance(other, ThrustCurve):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    __hash__ = None

    # ----------------------------------------------------------------- construction
    @classmethod
    def constant(cls, thrust_n: float, burn_time_s: float, *, thrust_scale: float = 1.0,
                 ignition_time_s: float = 0.0, source: str = "") -> "ThrustCurve":
        """Constant ``thrust_n`` [N] for ``0 <= t' < burn_time_s`` [s] of curve time t'."""
        thrust = _finite_float(thrust_n, "thrust_n")
        burn = _finite_float(burn_time_s, "burn_time_s")
        if thrust < 0.0:
            raise InputError(f"thrust_n = {thrust!r} N must be >= 0")
        if burn <= 0.0:
            raise InputError(f"burn_time_s = {burn!r} s must be > 0")
        return cls("constant", [0.0, burn], [thrust, thrust], thrust_scale=thrust_scale,
                   ignition_time_s=ignition_time_s,
                   source=source or f"constant {thrust:g} N for {burn:g} s")

    @classmethod
    def from_table(cls, time_s, thrust_n, *, source: str = "table", **options) -> "ThrustCurve":
        """A tabulated curve: linear interpolation, zero outside ``[time_s[0], time_s[-1]]``."""
        return cls("table", time_s, thrust_n, source=source, **options)

    @classmethod
    def from_csv(cls, path: str | os.PathLike, **options) -> "ThrustCurve":
        """Read a CSV ``time_s,thrust_N`` file (see the module docstring)."""
        times, thrusts = _read_csv_points(Path(path))
        return cls("table", times, thrusts, source=str(path), **options)

    @classmethod
    def from_eng(cls, path: str | os.PathLike, **options) -> "ThrustCurve":
        """Read a RASP ``.eng`` file; a first point at t > 0 gets (0 s, 0 N) put before it."""
        times, thrusts = _read_eng_points(Path(path))
        return cls("table", times, thrusts, source=str(path), **options)

    @classmethod
    def from_file(cls, path: str | os.PathLike, **options) -> "ThrustCurve":
        """Read a thrust curve file by its suffix: ``.csv`` or ``.eng``."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix == ".csv":
            return cls.from_csv(path, **options)
        if suffix == ".eng":
            return cls.from_eng(path, **options)
        raise InputError(f"thrust curve file {str(path)!r}: unknown suffix {path.suffix!r} "
                         "(expected .csv or .eng)")

    @classmethod
    def from_spec(cls, spec: Mapping, base_dir: str | os.PathLike = ".") -> "ThrustCurve":
        """The motor entry of a vehicle JSON file.

        Parameters
        ----------
        spec : mapping
            ``{"kind": "constant", "thrust_n": T, "burn_time_s": tb}`` or
            ``{"kind": "file", "path": "motor.eng"}`` (relative paths are taken from
            ``base_dir``); both may add ``"thrust_scale"`` and ``"ignition_time_s"``. Other
            keys are refused, so that a misspelt key does not pass unnoticed.
        base_dir : path
            Folder of the vehicle file.
        """
        if not isinstance(spec, Mapping):
            raise InputError(f"motor = {shown(spec)} must be an object with a 'kind'")
        kind = spec.get("kind")
        required = {"constant": {"thrust_n", "burn_time_s"}, "file": {"path"}}
        if kind not in required:
            raise InputError(f"motor.kind = {shown_name(kind) if isinstance(kind, str) else shown(kind)} "
                             "must be 'constant' or 'file'")
        allowed = required[kind] | {"kind", "thrust_scale", "ignition_time_s"}
        for key in spec:
            if key not in allowed:
                raise InputError(f"motor.{key}: unknown key for kind {kind!r} "
                                 f"(allowed: {', '.join(sorted(allowed))})")
        for key in sorted(required[kind]):
            if key not in spec:
                raise InputError(f"motor.{key} is missing (kind {kind!r})")
        options = {key: spec[key] for key in ("thrust_scale", "ignition_time_s") if key in spec}
        if kind == "constant":
            return cls.constant(spec["thrust_n"], spec["burn_time_s"], **options)
        path = spec["path"]
        if not isinstance(path, str) or not path.strip():
            raise InputError(f"motor.path = {shown(path)} must be a file name")
        full = Path(path)
        if not full.is_absolute():
            full = Path(base_dir) / full
        return cls.from_file(full, **options)

    def with_options(self, *, thrust_scale: float | None = None,
                     ignition_time_s: float | None = None) -> "ThrustCurve":
        """The same curve with a new thrust scale and/or ignition time (absolute, not added)."""
        return ThrustCurve(
            self.kind, self.time_s, self.curve_thrust_n,
            thrust_scale=self.thrust_scale if thrust_scale is None else thrust_scale,
            ignition_time_s=self.ignition_time_s if ignition_time_s is None else ignition_time_s,
            source=self.source)

    def to_dict(self) -> dict:
        """JSON-ready description (plain lists and floats); :meth:`from_dict` inverts it."""
        return {"kind": self.kind, "time_s": list(self._times), "thrust_n": list(self._thrusts),
                "thrust_scale": self.thrust_scale, "ignition_time_s": self.ignition_time_s,
                "source": self.source}

    @classmethod
    def from_dict(cls, data: Mapping) -> "ThrustCurve":
        """Rebuild a curve from :meth:`to_dict` output."""
        try:
            return cls(data["kind"], data["time_s"], data["thrust_n"],
                       thrust_scale=data["thrust_scale"], ignition_time_s=data["ignition_time_s"],
                       source=data.get("source", ""))
        except KeyError as error:
            raise InputError(f"thrust curve state: missing {error.args[0]!r}") from None

    # ----------------------------------------------------------------- evaluation
    def thrust_n(self, t_s):
        """Thrust [N] at flight time(s) ``t_s`` [s]; a float for a scalar input."""
        if np.ndim(t_s) == 0:
            return self.thrust_n_scalar(float(t_s))
        local = np.asarray(t_s, dtype=float) - self.ignition_time_s
        inside = (local >= self._start_s) & (local <= self._end_s)
        if self.kind == "constant":
            inside &= local < self._end_s
            value = np.where(inside, self._thrusts[0], 0.0)
        else:
            value = np.where(inside, np.interp(local, self.time_s, self.curve_thrust_n), 0.0)
        return self.thrust_scale * value

    def thrust_n_scalar(self, t_s: float, side: int = 0) -> float:
        """Thrust [N] at one flight time ``t_s`` [s] (pure-Python fast path).

        ``side = -1`` gives the limit from the left (the thrust just before ``t_s``: at the
        burn-out of a constant curve the burning thrust, at ignition zero), ``side = +1`` the
        limit from the right (at the last point of a table zero, where ``side = 0`` gives the
        point's value as the table states it). An integrator step that starts or ends at a
        discontinuity evaluates its first and last stages this way (:attr:`breakpoints_s`).
        """
        local = t_s - self.ignition_time_s
        start, end = self._start_s, self._end_s
        if side < 0:
            if not start < local <= end:  # also NaN
                return 0.0
        elif side > 0 or self.kind == "constant":
            if not start <= local < end:
                return 0.0
        elif not start <= local <= end:
            return 0.0
        if self.kind == "constant":
            return self.thrust_scale * self._thrusts[0]
        times = self._times
        index = bisect.bisect_right(times, local) - 1
        if index >= len(times) - 1:
            return self.thrust_scale * self._thrusts[-1]
        t0, t1 = times[index], times[index + 1]
        f0, f1 = self._thrusts[index], self._thrusts[index + 1]
        return self.thrust_scale * ((f1 - f0) / (t1 - t0) * (local - t0) + f0)

    def motor_on(self, t_s):
        """True where the motor burns (thrust > 0); a bool for a scalar input."""
        if np.ndim(t_s) == 0:
            return self.motor_on_scalar(float(t_s))
        return self.thrust_n(t_s) > 0.0

    def motor_on_scalar(self, t_s: float) -> bool:
        """True if the motor burns (thrust > 0) at one flight time ``t_s`` [s]."""
        return self.thrust_n_scalar(t_s) > 0.0

    # ----------------------------------------------------------------- summary figures
    @property
    def breakpoints_s(self) -> tuple[float, ...]:
        """Flight times [s] where the thrust or its slope may jump: ignition, burn-out and,
        for a table, every point. A fixed-step integrator splits its steps there."""
        return tuple(self.ignition_time_s + t for t in self._times)

    @property
    def burnout_time_s(self) -> float:
        """Flight time [s] after which the thrust stays zero (ignition + last curve point)."""
        return self.ignition_time_s + self._end_s

    @property
    def total_impulse_ns(self) -> float:
        """Total impulse [N s]: the integral of the scaled thrust over time."""
        if self.kind == "constant":
            return self.thrust_scale * self._thrusts[0] * self._end_s
        thrusts, times = self.curve_thrust_n, self.time_s
        areas = 0.5 * (thrusts[1:] + thrusts[:-1]) * np.diff(times)
        return self.thrust_scale * float(np.sum(areas))


def vehicle_a_motor(*, thrust_scale: float = 1.0, ignition_time_s: float = 0.0) -> ThrustCurve:
    """Vehicle A's motor: 90 kN constant thrust for 4 s (SPEC section 6)."""
    return ThrustCurve.constant(VEHICLE_A_THRUST_N, VEHICLE_A_BURN_TIME_S,
                                thrust_scale=thrust_scale, ignition_time_s=ignition_time_s,
                                source="vehicle A motor (90 kN for 4 s)")


# --------------------------------------------------------------------- validation and files
def _check_table(times: np.ndarray, thrusts: np.ndarray, where: str) -> None:
    if times.ndim != 1 or thrusts.shape != times.shape:
        raise InputError(f"{where}: time_s and thrust_n must be 1-D of the same length")
    if times.size < 2:
        raise InputError(f"{where}: a thrust curve needs at least 2 points, got {times.size}")
    if not (np.all(np.isfinite(times)) and np.all(np.isfinite(thrusts))):
        raise InputError(f"{where}: times and thrusts must be finite")
    if times[0] < 0.0:
        raise InputError(f"{where}: time_s = {float(times[0])!r} s must be >= 0")
    steps = np.diff(times)
    if np.any(steps <= 0.0):
        index = int(np.argmax(steps <= 0.0)) + 1
        raise InputError(f"{where}: time_s = {float(times[index])!r} s does not increase "
                         f"(previous {float(times[index - 1])!r} s)")
    if np.any(thrusts < 0.0):
        index = int(np.argmax(thrusts < 0.0))
        raise InputError(f"{where}: thrust_n = {float(thrusts[index])!r} N must be >= 0")


def _read_text(path: Path) -> list[str]:
    return files.read_text(path, f"thrust curve file {str(path)!r}", files.MAX_THRUST_CURVE_BYTES,
                           encoding="utf-8-sig", missing=" does not exist").splitlines()


def _point(path: Path, line_number: int, time_text: str, thrust_text: str,
           previous_time: float | None) -> tuple[float, float]:
    where = f"{path}: line {line_number}"
    values = []
    for name, text, unit in (("time", time_text, "s"), ("thrust", thrust_text, "N")):
        try:
            value = float(text)
        except ValueError:
            raise InputError(f"{where}: {name} {shown(text.strip(), True)} is not a number") from None
        if not math.isfinite(value) or value < 0.0:
            raise InputError(f"{where}: {name} = {value!r} {unit} must be finite and >= 0")
        values.append(value)
    if previous_time is not None and values[0] <= previous_time:
        raise InputError(f"{where}: time = {values[0]!r} s does not increase "
                         f"(previous {previous_time!r} s)")
    return values[0], values[1]


def _read_csv_points(path: Path) -> tuple[list[float], list[float]]:
    lines = _read_text(path)
    times: list[float] = []
    thrusts: list[float] = []
    header_seen = False
    for line_number, row in enumerate(csv.reader(lines), start=1):
        cells = [cell.strip() for cell in row]
        if not any(cells) or cells[0].startswith("#"):
            continue
        if not header_seen:
            names = [cell.lower() for cell in cells]
            if (len(names) != 2 or names[0] not in _CSV_TIME_HEADERS
                    or names[1] not in _CSV_THRUST_HEADERS):
                raise InputError(f"{path}: line {line_number}: the header must be 'time_s,thrust_N' "
                                 f"(it has {len(cells)} cells)")
            header_seen = True
            continue
        if len(cells) != 2:
            raise InputError(f"{path}: line {line_number}: {len(cells)} cells, expected 2 "
                             "(time_s,thrust_N)")
        time, thrust = _point(path, line_number, cells[0], cells[1], times[-1] if times else None)
        times.append(time)
        thrusts.append(thrust)
    if not header_seen:
        raise InputError(f"{path}: no header 'time_s,thrust_N' (empty file)")
    if len(times) < 2:
        raise InputError(f"{path}: a thrust curve needs at least 2 points, got {len(times)}")
    return times, thrusts


def eng_propellant_kg(path) -> float:
    """The propellant mass [kg] of a RASP ``.eng`` file's header (its fifth field).

    The header is the first line with fields (after ``;`` comments); the data points are not
    read. :class:`InputError` for a header without 7 fields or with a non-numeric, non-positive
    mass.
    """
    path = Path(path)
    for line_number, line in enumerate(_read_text(path), start=1):
        fields = line.split(";", 1)[0].split()
        if not fields:
            continue
        if len(fields) != 7:
            raise InputError(f"{path}: line {line_number}: RASP header has {len(fields)} fields, expected 7 "
                             "(name diameter_mm length_mm delays propellant_kg total_kg manufacturer)")
        try:
            mass = float(fields[4])
        except ValueError:
            raise InputError(f"{path}: line {line_number}: header propellant_kg = {shown(fields[4])} "
                             "is not a number") from None
        if not (math.isfinite(mass) and mass > 0.0):
            raise InputError(f"{path}: line {line_number}: header propellant_kg = {fields[4]} must be > 0")
        return mass
    raise InputError(f"{path}: no RASP header line (empty file)")


def _read_eng_points(path: Path) -> tuple[list[float], list[float]]:
    lines = _read_text(path)
    times: list[float] = []
    thrusts: list[float] = []
    header_seen = False
    for line_number, line in enumerate(lines, start=1):
        fields = line.split(";", 1)[0].split()
        if not fields:
            continue
        if not header_seen:
            if len(fields) != 7:
                raise InputError(f"{path}: line {line_number}: RASP header has {len(fields)} "
                                 "fields, expected 7 (name diameter_mm length_mm delays "
                                 "propellant_kg total_kg manufacturer)")
            for index, name in ((1, "diameter_mm"), (2, "length_mm"), (4, "propellant_kg"),
                                (5, "total_kg")):
                try:
                    float(fields[index])
                except ValueError:
                    raise InputError(f"{path}: line {line_number}: header {name} = {shown(fields[index])} "
                                     "is not a number") from None
            header_seen = True
            continue
        if len(fields) != 2:
            raise InputError(f"{path}: line {line_number}: {len(fields)} fields, expected 2 "
                             "(time thrust)")
        time, thrust = _point(path, line_number, fields[0], fields[1],
                              times[-1] if times else None)
        times.append(time)
        thrusts.append(thrust)
    if not header_seen:
        raise InputError(f"{path}: no RASP header line (empty file)")
    if not times:
        raise InputError(f"{path}: no data points after the header")
    if times[0] > 0.0:
        times.insert(0, 0.0)
        thrusts.insert(0, 0.0)
    if len(times) < 2:
        raise InputError(f"{path}: a thrust curve needs at least 2 points, got {len(times)}")
    return times, thrusts
