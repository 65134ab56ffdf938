"""The paper's Table 9: divergence dynamic pressure of vehicle A, ours by every method.

The paper lists 1.149e6 N/m^2 (Elyada, 1989), 1.087e6 (Haddadpour, 2006) and 1.013e6 (the paper)
for test case A. :func:`table9` computes, at one Mach number (3.3 by default), thrust and
reference altitude:

- ``quasi_static``: coupled quasi-static divergence (pitch and yaw with the cross-derivatives),
- ``eigen``: linearized speed-held dynamics (a real eigenvalue through zero, or flutter),
- ``time_domain``: bisection on nonlinear runs,
- ``one_mode``: the closed form with the first bending mode,
- ``single_plane``: quasi-static with the cross-derivatives ignored (Elyada's approach),
- ``paper_diagonal``: coupled quasi-static with the paper's diagonal modal matrices (eq. 37),

plus the rigid static margin and the Mach number where the rigid vehicle loses coupled static
stability.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..dynamics import ModelOptions, build_model
from ..errors import InputError
from .linear import eigen_boundary
from .operating_point import OperatingPoint, analysis_options, check_mach
from .quasi_static import one_mode_divergence, quasi_static_divergence, rigid_stability_lost_mach
from .time_domain import time_domain_divergence

#: The paper's Table 9 [Pa].
PUBLISHED_Q_DIV_PA = {"Elyada (1989)": 1.149e6, "Haddadpour (2006)": 1.087e6, "paper": 1.013e6}
#: The case the published values are for: the embedded vehicle A, stiffness as given, Mach 3.3,
#: no thrust.
PUBLISHED_CASE = {"vehicle": "vehicle A (embedded)", "stiffness_scale": 1.0, "mach": 3.3, "thrust": 0.0}

#: Methods of :func:`table9` (the three main ones; the variants come with ``quasi_static``).
TABLE9_METHODS = ("quasi_static", "eigen", "time_domain")

#: The entries of ``q_div``, in print order.
Q_DIV_KEYS = ("quasi_static", "eigen", "time_domain", "one_mode", "single_plane", "paper_diagonal")

_LABELS = {
    "quasi_static": "quasi-static, coupled pitch-yaw",
    "eigen": "eigenvalues, speed held",
    "time_domain": "time domain (bisection)",
    "one_mode": "quasi-static, one mode (closed form)",
    "single_plane": "quasi-static, single plane (Elyada)",
    "paper_diagonal": "quasi-static, paper's diagonal matrices",
}


def _finite_or_none(value):
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def _jsonable(value):
    """Floats made finite-or-None, recursively through lists and dicts."""
    if isinstance(value, dict):
        return {key: _jsonable(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(item) for item in value]
    if isinstance(value, float):
        return _finite_or_none(value)
    return value


@dataclass
class Table9:
    """Result of :func:`table9` (SI units: pressures in Pa, margins in calibres).

    Attributes
    ----------
    mach, altitude_m, thrust_n : float
    n_bending_modes, n_torsion_modes : int
    q_div : dict of str to float or None
        Keys of :data:`Q_DIV_KEYS`; None for a method not run; ``inf`` when stable up to the
        search limit, 0 when unstable at vanishing dynamic pressure.
    details : dict
        Mechanism and kind of each boundary, eigenvalue frequency, Jacobian consistency,
        time-domain bracket.
    rigid_static_margin : float
    rigid_coupled_stability_lost_mach : float
    vehicle_name : str
    vehicle_embedded : bool
        Whether the vehicle is the embedded vehicle A (the published values are for it alone).
    stiffness_scale : float
        The factor on EI and GJ of the run.
    """

    mach: float
    altitude_m: float
    thrust_n: float
    n_bending_modes: int
    n_torsion_modes: int
    q_div: dict = field(default_factory=dict)
    details: dict = field(default_factory=dict)
    rigid_static_margin: float = math.nan
    rigid_coupled_stability_lost_mach: float = math.nan
    vehicle_name: str = "vehicle A"
    vehicle_embedded: bool = True
    stiffness_scale: float = 1.0

    @property
    def differences_from_published_case(self) -> list:
        """How this case differs from the published one (empty: it is the published case)."""
        differences = []
        if not self.vehicle_embedded:
            differences.append(f"vehicle {self.vehicle_name!r}")
        if self.stiffness_scale != PUBLISHED_CASE["stiffness_scale"]:
            differences.append(f"stiffness scale {self.stiffness_scale:g}")
        if not math.isclose(self.mach, PUBLISHED_CASE["mach"], rel_tol=1e-9):
            differences.append(f"Mach {self.mach:g}")
        if self.thrust_n != PUBLISHED_CASE["thrust"]:
            differences.append(f"thrust {self.thrust_n:g} N")
        return differences

    @property
    def matches_published_case(self) -> bool:
        """Whether this is the case of the published values (embedded vehicle A, stiffness
        scale 1, Mach 3.3, no thrust)."""
        return not self.differences_from_published_case

    def to_dict(self) -> dict:
        """JSON-ready summary (non-finite values as null), with a ``units`` entry."""
        return {
            "vehicle": self.vehicle_name,
            "vehicle_embedded": self.vehicle_embedded,
            "stiffness_scale": self.stiffness_scale,
            "mach": self.mach,
            "altitude": self.altitude_m,
            "thrust": self.thrust_n,
            "n_bending_modes": self.n_bending_modes,
            "n_torsion_modes": self.n_torsion_modes,
            "q_div": {key: _finite_or_none(self.q_div.get(key)) for key in Q_DIV_KEYS},
            "published_q_div": dict(PUBLISHED_Q_DIV_PA) if self.matches_published_case else None,
            "published_case": dict(PUBLISHED_CASE),
            "published_case_matches": self.matches_published_case,
            "rigid_static_margin": _finite_or_none(self.rigid_static_margin),
            "rigid_coupled_stability_lost_mach": _finite_or_none(self.rigid_coupled_stability_lost_mach),
            "details": _jsonable(self.details),
            "units": {
                "q_div": "Pa", "published_q_div": "Pa", "altitude": "m", "thrust": "N",
                "rigid_static_margin": "calibres (D)", "rigid_coupled_stability_lost_mach": "1",
                "mach": "1", "details.eigen_frequency": "Hz", "details.time_domain_bracket": "Pa",
                "details.quasi_static_complex_crossing": "Pa",
            },
        }

    def format(self) -> str:
        """The comparison as a readable table."""
        lines = [
            f"Table 9: divergence dynamic pressure, {self.vehicle_name}, Mach {self.mach:g}, thrust "
            f"{self.thrust_n:g} N, stiffness scale {self.stiffness_scale:g}, "
            f"{self.n_bending_modes} bending modes per plane, altitude {self.altitude_m:g} m (speed of sound)",
            f"  {'source':46s} {'q_div [N/m^2]':>14s}",
        ]
        differences = self.differences_from_published_case
        if differences:
            lines.append(f"  (published values not shown: they are for the embedded vehicle A at Mach "
                         f"{PUBLISHED_CASE['mach']:g}, stiffness scale 1, without thrust; this case differs: "
                         f"{', '.join(differences)})")
        else:
            for source, value in PUBLISHED_Q_DIV_PA.items():
                lines.append(f"  {'published: ' + source:46s} {value:14.4e}")
        for key in Q_DIV_KEYS:
            value = self.q_div.get(key)
            text = "(not run)" if value is None else ("stable" if math.isinf(value) else f"{value:.4e}")
            note = ""
            if key == "eigen" and value is not None:
                note = f"  {self.details.get('eigen_kind', '')}"
                if self.details.get("eigen_kind") == "flutter":
                    note += f" at {self.details.get('eigen_frequency', math.nan):.3g} Hz"
            if key == "time_domain" and value is not None:
                note = f"  {self.details.get('time_domain_kind', '')}"
            lines.append(f"  {'ours: ' + _LABELS[key]:46s} {text:>14s}{note}")
        crossing = self.details.get("quasi_static_complex_crossing")
        if crossing is not None and math.isfinite(crossing):
            lines.append(f"  a complex pair of the effective stiffness crosses zero real part at {crossing:.4e} N/m^2 "
                         "(not static divergence: see the eigenvalue analysis)")
        lines.append(f"  rigid static margin {self.rigid_static_margin:.4f} D; rigid vehicle loses coupled static "
                     f"stability at Mach {self.rigid_coupled_stability_lost_mach:.4f}")
        return "\n".join(lines)


def table9(vehicle=None, aero=None, *, mach: float = 3.3, altitude_m: float = 0.0, thrust_n: float = 0.0,
           options: ModelOptions | None = None, methods=TABLE9_METHODS, progress=None) -> Table9:
    """Compute the Table 9 comparison (see the module docstring).

    Parameters
    ----------
    vehicle : flexvehicle.vehicle.Vehicle, optional
        Vehicle A by default.
    aero : flexvehicle.aero.AeroModel, optional
        The vehicle's model (vehicle A's, eqs. 77-83) by default.
    mach, altitude_m, thrust_n : float
        Operating point: Mach number, reference altitude of the speed of sound [m], thrust [N].
    options : ModelOptions, optional
        Modes, damping, stiffness scale; :func:`analysis_options` is applied (gravity off,
        axial-load terms only with thrust).
    methods : sequence of str
        Subset of :data:`TABLE9_METHODS`.
    progress : ProgressBar, optional
        Updated with the stages done (quasi-static, eigenvalues, each time-domain run).
    """
    mach = check_mach(mach)
    methods = tuple(methods)
    unknown = [method for method in methods if method not in TABLE9_METHODS]
    if unknown or not methods:
        raise InputError(f"methods = {list(methods)!r}: each must be one of {', '.join(TABLE9_METHODS)}")
    options = analysis_options(options, thrust_n)
    OperatingPoint(mach, 0.0, thrust_n, altitude_m)  # validates
    model = build_model(vehicle, aero, options)
    n, nt = options.modes
    from ..vehicle import vehicle_a

    reference = vehicle_a()
    result = Table9(mach, float(altitude_m), float(thrust_n), n, nt,
                    vehicle_name=(vehicle or reference).name,
                    vehicle_embedded=vehicle is None or vehicle == reference,
                    stiffness_scale=float(options.stiffness_scale))
    result.q_div = {key: None for key in Q_DIV_KEYS}
    result.rigid_static_margin = float(model.aero.lift_slope_and_margin(mach)[1])
    ranges = getattr(model.aero, "validity_ranges", lambda: {})()
    mach_range = ranges.get("mach", (min(0.5, mach), max(10.0, 2.0 * mach)))
    result.rigid_coupled_stability_lost_mach = rigid_stability_lost_mach(model.aero, mach_range, coupled=True,
                                                                         motor_on=thrust_n > 0.0)
    done = 0

    def step(count=1):
        nonlocal done
        done += count
        if progress is not None:
            progress.update(done)

    guess = None
    if "quasi_static" in methods:
        coupled = quasi_static_divergence(model, mach, thrust_n, coupled=True)
        result.q_div["quasi_static"] = coupled.dynamic_pressure_pa
        result.details["quasi_static_mechanism"] = coupled.mechanism
        result.details["quasi_static_complex_crossing"] = coupled.complex_crossing_pa
        result.q_div["single_plane"] = quasi_static_divergence(model, mach, thrust_n, coupled=False).dynamic_pressure_pa
        result.q_div["one_mode"] = one_mode_divergence(model, mach, thrust_n) if n else None
        diagonal = model.with_options(paper_diagonal=True)
        result.q_div["paper_diagonal"] = quasi_static_divergence(diagonal, mach, thrust_n).dynamic_pressure_pa
        guess = coupled.dynamic_pressure_pa
        step()
    if "eigen" in methods:
        boundary = eigen_boundary(model, OperatingPoint(mach, 1.0, thrust_n, altitude_m))
        result.q_div["eigen"] = boundary.value
        result.details.update(eigen_kind=boundary.kind, eigen_frequency=float(boundary.frequency_hz),
                              jacobian_consistency=boundary.jacobian_consistency)
        if guess is None or not (math.isfinite(guess) and guess > 0.0):
            guess = boundary.value
        step()
    if "time_domain" in methods:
        if guess is None or not (math.isfinite(guess) and guess > 0.0):
            guess = 1.0e6
        start = done
        boundary = time_domain_divergence(model, mach, guess, thrust_n, altitude_m,
                                          progress=lambda runs: progress.update(start + runs) if progress else None)
        done = start + len(boundary.runs)
        result.q_div["time_domain"] = boundary.dynamic_pressure_pa
        result.details.update(time_domain_kind=boundary.kind, time_domain_bracket=list(boundary.bracket_pa),
                              time_domain_runs=len(boundary.runs))
    return result
