"""Monte Carlo flights: dispersions, turbulence and the probability of divergence (SPEC section 13).

A configuration (JSON, :func:`load_config`) names a scenario (:mod:`flexvehicle.simulate`), the
model (elastic or rigid, modes), optionally the autopilot (SPEC section 10), the simulation
settings and the runtime, and a set of *dispersions*: each a distribution on a named quantity
(:data:`QUANTITIES`) -- ``normal`` (``mean``, ``std``), ``truncated_normal`` (``mean``, ``std``,
``low``, ``high``), ``uniform`` (``low``, ``high``) or, for the integer turbulence severity,
``choice`` (``values``, optional ``weights``).

Seeds. Run ``i`` draws its inputs from its own ``numpy.random.SeedSequence``: the i-th child of
``SeedSequence(seed).spawn(N)`` (built directly as ``SeedSequence(seed, spawn_key=(i,))``,
which is that child, so it does not depend on N). Its dispersions are drawn in the order of
the configuration from ``Generator(PCG64(child))``, and its turbulence field gets the seed
``child.generate_state(1, uint32)[0]`` (written to the results, so a single run can be flown
again with ``flexvehicle simulate``). A run is then a pure function of (configuration, seed,
i): the results are the same bit for bit for any number of workers, on any machine of the
same platform, in any order, and a rerun with the same seed resumes where an interrupted one
stopped (:func:`run_montecarlo`).

Outcomes per run (:data:`OUTCOME_UNITS`): whether it diverged (the scenario's |alpha| or |beta|
limit, or a non-finite state; a run that ends because the altitude left the atmosphere model,
below ground or above 86 km, is ``left_atmosphere`` instead), the time, Mach number and dynamic pressure of divergence, the
maxima of |alpha|, |beta|, Mach number and nose deflection, and for closed-loop runs whether a
bending coordinate grew (:func:`flexvehicle.closed_loop.bending_growth`), and the maximum
bending moment ``max_bending_moment`` [N m] with its station ``max_bending_moment_station``: the
largest resultant ``sqrt(M_y^2 + M_z^2)`` of the force-summation internal loads (SPEC section 12,
:mod:`flexvehicle.loads`) over every recorded row, at :data:`BENDING_STATIONS` stations evenly
spread over the body (every tenth of L, the ends included) and at the scenario's
``load_stations_m`` when it gives any (the runs record the loads as ``flexvehicle simulate
--load-stations`` does, on the runtime of the configuration).

Runtime. ``"runtime": "python"`` flies :func:`flexvehicle.simulate.simulate`; ``"c"`` flies the
same function on the in-process C runtime (``flexvehicle simulate --runtime c``, SPEC section 11:
the vehicle's right-hand side, RK4, atmosphere and thrust in C, about 40x faster), exported from
the same drawn model (aerodynamic scale factors and stiffness scale included), turbulence and
gust included (:mod:`flexvehicle.runtime.wind`: the field in C, its normals drawn by numpy from
the run's seeded generator, so a run's field is the same on both runtimes). A scenario with
``variable_mass`` is refused on either runtime when the configuration is read: the drawn
dispersions apply to the constant-mass model (``flexvehicle simulate --variable-mass`` flies the
burn on both runtimes). The internal loads of the bending-moment outcome are computed in C on the
``"c"`` runtime (``native/runtime/vehicle_loads.c``, equal to Python's to ~1e-14).

Thrust misalignment and CG offset (``thrust_misalignment_pitch_rad``,
``thrust_misalignment_yaw_rad``, ``cg_offset_y_m``, ``cg_offset_z_m``): the scenario keys and
model options of the same names (:mod:`flexvehicle.dynamics`, "Thrust misalignment and CG
offset"), so a drawn value flies on both runtimes and a run can be flown again with
``flexvehicle simulate`` from its recorded inputs. A distribution of the CG offset must stay
within the body radius of the scenario's vehicle (checked when the configuration is read).
"""

from __future__ import annotations

import csv
import functools
import hashlib
import json
import math
import os
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from . import files
from .constants import RAD_PER_DEG
from .errors import InputError

#: The distributions and their parameters.
DISTRIBUTIONS = {
    "normal": ("mean", "std"),
    "truncated_normal": ("mean", "std", "low", "high"),
    "uniform": ("low", "high"),
    "choice": ("values",),
}
_OPTIONAL = {"choice": ("weights",)}


@dataclass(frozen=True)
class Quantity:
    """A quantity a dispersion can act on.

    Attributes
    ----------
    unit : str
        Unit of the drawn value (as written in the configuration and the results).
    low, high : float
        Range of valid values (inclusive unless ``open_low``/``open_high``).
    description : str
    integer : bool
        Only ``choice`` of integers (the turbulence severity).
    """

    unit: str
    low: float = -math.inf
    high: float = math.inf
    description: str = ""
    integer: bool = False
    open_low: bool = False
    open_high: bool = False

    def check(self, name: str, value: float) -> None:
        below = value <= self.low if self.open_low else value < self.low
        above = value >= self.high if self.open_high else value > self.high
        if below or above or not math.isfinite(value):
            left, right = "(" if self.open_low else "[", ")" if self.open_high else "]"
            raise InputError(f"{name} = {value!r} lies outside its range {left}{self.low:g}, {self.high:g}{right}")


#: Every quantity that can be dispersed, by its name in the configuration.
QUANTITIES: dict[str, Quantity] = {
    "thrust_scale": Quantity("1", 0.0, math.inf, "factor on the thrust curve"),
    "ignition_time_s": Quantity("s", -math.inf, math.inf, "motor ignition time"),
    "temperature_offset_k": Quantity("K", -100.0, 100.0, "ISA + dT"),
    "initial.altitude_m": Quantity("m", 0.0, 86000.0, "initial altitude"),
    "initial.mach": Quantity("1", 0.01, 30.0, "initial Mach number"),
    "initial.alpha_deg": Quantity("deg", -90.0, 90.0, "initial angle of attack"),
    "initial.beta_deg": Quantity("deg", -90.0, 90.0, "initial sideslip angle"),
    "initial.roll_deg": Quantity("deg", -180.0, 180.0, "initial bank angle of the velocity axes"),
    "initial.flight_path_angle_deg": Quantity("deg", -90.0, 90.0, "initial flight path angle"),
    "initial.heading_deg": Quantity("deg", -360.0, 360.0, "initial heading"),
    "initial.p_deg_s": Quantity("deg/s", description="initial roll rate"),
    "initial.q_deg_s": Quantity("deg/s", description="initial pitch rate"),
    "initial.r_deg_s": Quantity("deg/s", description="initial yaw rate"),
    "stiffness_scale": Quantity("1", 0.0, math.inf, "factor on EI and GJ (modal stiffness)", open_low=True),
    "bending_damping_ratio": Quantity("1", 0.0, 1.0, "modal damping of the bending modes", open_high=True),
    "torsion_damping_ratio": Quantity("1", 0.0, 1.0, "modal damping of the torsion modes", open_high=True),
    "aero.CA_scale": Quantity("1", 0.0, math.inf, "factor on the axial-force coefficient CA"),
    "aero.CN_CY_scale": Quantity("1", 0.0, math.inf, "factor on the normal- and side-force coefficients",
                                 open_low=True),
    "aero.Cm_Cn_scale": Quantity("1", 0.0, math.inf, "factor on the pitching- and yawing-moment coefficients",
                                 open_low=True),
    "aero.Cl_scale": Quantity("1", 0.0, math.inf, "factor on the rolling-moment coefficient"),
    "wind_north_m_s": Quantity("m/s", description="mean wind, north"),
    "wind_east_m_s": Quantity("m/s", description="mean wind, east"),
    "wind_down_m_s": Quantity("m/s", description="mean wind, down"),
    "turbulence": Quantity("1", 0, 3, "Dryden severity: 0 none, 1 light, 2 moderate, 3 severe", integer=True),
    "gust_amplitude_m_s": Quantity("m/s", description="1-cosine gust amplitude"),
    "gust_length_m": Quantity("m", 0.0, math.inf, "distance to the gust's peak", open_low=True),
    "gust_start_m": Quantity("m", 0.0, math.inf, "flown distance at the gust's start"),
    "thrust_misalignment_pitch_rad": Quantity("rad", -0.2, 0.2, "thrust line's angle to the nozzle axis, pitch "
                                              "plane (positive: toward +z, nose up)"),
    "thrust_misalignment_yaw_rad": Quantity("rad", -0.2, 0.2, "thrust line's angle to the nozzle axis, yaw plane "
                                            "(positive: toward +y, nose left)"),
    "cg_offset_y_m": Quantity("m", description="lateral CG offset from the body axis along y (within the body radius)"),
    "cg_offset_z_m": Quantity("m", description="lateral CG offset from the body axis along z (within the body radius)"),
    "autopilot.rate_gain_s": Quantity("s", 0.0, math.inf, "autopilot pitch and yaw rate gain K"),
    "autopilot.roll_gain_s": Quantity("s", 0.0, math.inf, "autopilot roll rate gain"),
}

#: Outcome columns of a run and their units.
OUTCOME_UNITS = {
    "diverged": "1", "t_divergence": "s", "mach_at_divergence": "1", "dynamic_pressure_at_divergence": "Pa",
    "t_end": "s", "max_abs_alpha": "deg", "max_abs_beta": "deg", "max_mach": "1",
    "max_nose_deflection": "m", "bending_grew": "1", "left_atmosphere": "1",
    "max_bending_moment": "N.m", "max_bending_moment_station": "m",
}
#: Stations of the bending-moment outcome, evenly spread over [0, L] (with the scenario's
#: load_stations_m): every tenth of the body.
BENDING_STATIONS = 11
#: Keys of the configuration file.
CONFIG_KEYS = ("description", "scenario", "model", "autopilot", "simulation", "turbulence_seed", "dispersions")
_MODEL_KEYS = ("elastic", "n_bending_modes", "n_torsion_modes", "n_elements", "imu_station_m",
               "bending_damping_ratio", "torsion_damping_ratio", "stiffness_scale")
_SIMULATION_DEFAULTS = {"runtime": "python", "step_s": 5e-4, "output_interval_s": 2e-3, "input_hold_s": None,
                        "duration_s": None}
RUNTIMES = ("python", "c")


@dataclass(frozen=True)
class Dispersion:
    """A distribution on a quantity (:data:`QUANTITIES`)."""

    quantity: str
    distribution: str
    parameters: tuple  # ((name, value), ...)

    def parameter(self, name: str, default=None):
        return dict(self.parameters).get(name, default)

    def sample(self, rng: np.random.Generator):
        """One value drawn from ``rng`` (a fixed number of draws per distribution)."""
        p = dict(self.parameters)
        kind = self.distribution
        if kind == "normal":
            return float(p["mean"] + p["std"] * rng.standard_normal())
        if kind == "uniform":
            return float(p["low"] + (p["high"] - p["low"]) * rng.random())
        if kind == "truncated_normal":  # inverse-CDF sampling: one uniform draw per value
            from scipy.stats import norm

            a, b = (p["low"] - p["mean"]) / p["std"], (p["high"] - p["mean"]) / p["std"]
            lo, hi = norm.cdf(a), norm.cdf(b)
            u = lo + (hi - lo) * rng.random()
            return float(min(max(p["mean"] + p["std"] * norm.ppf(u), p["low"]), p["high"]))
        if kind == "choice":
            values = list(p["values"])
            weights = p.get("weights")
            probabilities = None if weights is None else np.asarray(weights, float) / float(np.sum(weights))
            value = values[int(rng.choice(len(values), p=probabilities))]
            return int(value) if QUANTITIES[self.quantity].integer else float(value)
        raise AssertionError(kind)

    def support(self) -> tuple[float, float]:
        """(lowest, highest) value the distribution can give (normal: mean +- 8 std)."""
        p = dict(self.parameters)
        if self.distribution == "normal":
            return p["mean"] - 8 * p["std"], p["mean"] + 8 * p["std"]
        if self.distribution == "choice":
            return min(p["values"]), max(p["values"])
        return p["low"], p["high"]


@dataclass(frozen=True)
class MonteCarloConfig:
    """A parsed, checked Monte Carlo configuration (:func:`load_config`)."""

    scenario: object
    model_options: object
    autopilot: object | None
    dispersions: tuple
    runtime: str = "python"
    step_s: float = 5e-4
    output_interval_s: float = 2e-3
    input_hold_s: float | None = None
    stop_s: float = 10.0
    turbulence_seed: object = "per_run"
    description: str = ""
    source: str = ""

    def digest(self) -> str:
        """SHA-256 of everything that decides the runs (names the configuration in the output folder)."""
        from .simulate import MISALIGNMENT_KEYS

        scenario = asdict(self.scenario)
        model = asdict(self.model_options)
        for key, default in (("load_stations_m", ()), ("variable_mass", False)):  # added later (SPEC 12):
            if scenario.get(key) == default:  # left out, so the digests of earlier configurations stand
                scenario.pop(key)
        for key in MISALIGNMENT_KEYS:  # added later: left out at zero for the same reason
            for fields_ in (scenario, model):
                if fields_.get(key) == 0.0:
                    fields_.pop(key)
        data = {"scenario": scenario, "model": model,
                "autopilot": None if self.autopilot is None else asdict(self.autopilot),
                "dispersions": [[d.quantity, d.distribution, [list(x) if isinstance(x, tuple) else x
                                                             for x in d.parameters]] for d in self.dispersions],
                "runtime": self.runtime, "step_s": self.step_s, "output_interval_s": self.output_interval_s,
                "input_hold_s": self.input_hold_s, "stop_s": self.stop_s,
                "turbulence_seed": self.turbulence_seed, "format": 1}
        text = json.dumps(data, sort_keys=True, default=str)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()

    @property
    def input_names(self) -> list[str]:
        """Result columns of the drawn inputs: each dispersion, then the turbulence seed."""
        names = [d.quantity for d in self.dispersions]
        if self.turbulence_seed == "per_run":
            names.append("turbulence_seed")
        return names


# ---------------------------------------------------------------------------------------------
# Configuration
# ---------------------------------------------------------------------------------------------
def _number(where: str, name: str, value, *, positive=False, allow_none=False) -> float | None:
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{where}: {name} = {json.dumps(value)} must be a finite number")
    if positive and not value > 0.0:
        raise InputError(f"{where}: {name} = {value!r} must be > 0")
    return float(value)


def parse_dispersion(where: str, name: str, spec) -> Dispersion:
    """One dispersion from its JSON object; :class:`InputError` names the problem in one line."""
    if name not in QUANTITIES:
        raise InputError(f"{where}: dispersions: unknown quantity {name!r} (known: {', '.join(QUANTITIES)})")
    label = f"{where}: dispersions.{name}"
    if not isinstance(spec, dict):
        raise InputError(f"{label} must be an object such as {{\"distribution\": \"normal\", \"mean\": 1, \"std\": 0.1}}")
    kind = spec.get("distribution")
    if kind not in DISTRIBUTIONS:
        raise InputError(f"{label}: distribution = {json.dumps(kind)} must be one of {', '.join(DISTRIBUTIONS)}")
    quantity = QUANTITIES[name]
    needed = DISTRIBUTIONS[kind]
    allowed = set(needed) | set(_OPTIONAL.get(kind, ())) | {"distribution"}
    unknown = sorted(set(spec) - allowed)
    if unknown:
        raise InputError(f"{label}: unknown key {unknown[0]!r} for a {kind} distribution "
                         f"(it takes {', '.join(needed + _OPTIONAL.get(kind, ()))})")
    missing = [key for key in needed if key not in spec]
    if missing:
        raise InputError(f"{label}: a {kind} distribution needs {', '.join(needed)} (missing {missing[0]})")
    if quantity.integer and kind != "choice":
        raise InputError(f"{label}: {name} is an integer level; use a choice distribution "
                         "(\"values\": [1, 2, 3], optional \"weights\")")
    parameters = {}
    if kind == "choice":
        values = spec["values"]
        if not isinstance(values, list) or not values:
            raise InputError(f"{label}: values = {json.dumps(values)} must be a non-empty list")
        for value in values:
            _number(label, "values", value)
            if quantity.integer and (isinstance(value, float) and not value.is_integer()):
                raise InputError(f"{label}: values = {json.dumps(values)} must be integers")
            quantity.check(f"{label}: value", float(value))
        parameters["values"] = tuple(int(v) if quantity.integer else float(v) for v in values)
        if "weights" in spec:
            weights = spec["weights"]
            if not isinstance(weights, list) or len(weights) != len(values):
                raise InputError(f"{label}: weights = {json.dumps(weights)} must be a list of {len(values)} numbers")
            weights = [_number(label, "weights", w) for w in weights]
            if min(weights) < 0.0 or sum(weights) <= 0.0:
                raise InputError(f"{label}: weights = {json.dumps(spec['weights'])} must be >= 0 with a positive sum")
            parameters["weights"] = tuple(weights)
    else:
        for key in needed:
            parameters[key] = _number(label, key, spec[key], positive=(key == "std"))
        if kind in ("uniform", "truncated_normal") and not parameters["low"] < parameters["high"]:
            raise InputError(f"{label}: low = {parameters['low']!r} must be below high = {parameters['high']!r}")
        if kind == "truncated_normal" and not parameters["low"] <= parameters["mean"] <= parameters["high"]:
            raise InputError(f"{label}: mean = {parameters['mean']!r} must lie within [low, high]")
    dispersion = Dispersion(name, kind, tuple(parameters.items()))
    low, high = dispersion.support()
    try:
        quantity.check(name, low)
        quantity.check(name, high)
    except InputError:
        what = "can draw" if kind == "normal" else "reaches"
        unit = "" if quantity.unit == "1" else f" {quantity.unit}"
        raise InputError(f"{label}: the {kind} distribution {what} values from {low:g} to {high:g}{unit}, "
                         f"outside the range of {name}"
                         f" [{quantity.low:g}, {quantity.high:g}]; use a truncated_normal") from None
    return dispersion


def config_from_data(data, where: str, base_dir) -> MonteCarloConfig:
    """A :class:`MonteCarloConfig` from parsed JSON (see :func:`load_config`)."""
    from .autopilot import AutopilotParameters
    from .dynamics import ModelOptions
    from .simulate import load_scenario, scenario_a, scenario_from_data

    if not isinstance(data, dict):
        raise InputError(f"{where}: the top level must be an object")
    unknown = sorted(set(data) - set(CONFIG_KEYS))
    if unknown:
        raise InputError(f"{where}: unknown key {unknown[0]!r} (known: {', '.join(CONFIG_KEYS)})")
    scenario_spec = data.get("scenario", None)
    if scenario_spec is None:
        scenario = scenario_a()
    elif isinstance(scenario_spec, str):
        scenario = load_scenario(Path(base_dir) / scenario_spec)
    elif isinstance(scenario_spec, dict):
        scenario = scenario_from_data(scenario_spec, f"{where}: scenario", base_dir)
    else:
        raise InputError(f"{where}: scenario = {json.dumps(scenario_spec)} must be a scenario file name or an object")

    model = data.get("model", {}) or {}
    if not isinstance(model, dict):
        raise InputError(f"{where}: model = {json.dumps(model)} must be an object")
    bad = sorted(set(model) - set(_MODEL_KEYS))
    if bad:
        raise InputError(f"{where}: model: unknown key {bad[0]!r} (known: {', '.join(_MODEL_KEYS)})")
    if "elastic" in model and not isinstance(model["elastic"], bool):
        raise InputError(f"{where}: model.elastic = {json.dumps(model['elastic'])} must be true or false")
    for key in ("n_bending_modes", "n_torsion_modes", "n_elements"):
        if key in model and (isinstance(model[key], bool) or not isinstance(model[key], int)):
            raise InputError(f"{where}: model.{key} = {json.dumps(model[key])} must be an integer")
    for key in ("imu_station_m", "bending_damping_ratio", "torsion_damping_ratio", "stiffness_scale"):
        if key in model:
            _number(where, f"model.{key}", model[key], allow_none=True)
    try:
        options = ModelOptions(**model).validated()
    except InputError as error:
        raise InputError(f"{where}: model: {error}") from None

    autopilot = None
    autopilot_spec = data.get("autopilot")
    if autopilot_spec is not None:
        if not isinstance(autopilot_spec, dict):
            raise InputError(f"{where}: autopilot = {json.dumps(autopilot_spec)} must be an object or null")
        known = set(AutopilotParameters.__dataclass_fields__)
        bad = sorted(set(autopilot_spec) - known)
        if bad:
            raise InputError(f"{where}: autopilot: unknown key {bad[0]!r} (known: {', '.join(sorted(known))})")
        for key, value in autopilot_spec.items():
            _number(where, f"autopilot.{key}", value)
        try:
            autopilot = AutopilotParameters(**autopilot_spec)
        except InputError as error:
            raise InputError(f"{where}: autopilot: {error}") from None

    simulation = dict(_SIMULATION_DEFAULTS)
    simulation_spec = data.get("simulation", {}) or {}
    if not isinstance(simulation_spec, dict):
        raise InputError(f"{where}: simulation = {json.dumps(simulation_spec)} must be an object")
    bad = sorted(set(simulation_spec) - set(_SIMULATION_DEFAULTS))
    if bad:
        raise InputError(f"{where}: simulation: unknown key {bad[0]!r} (known: {', '.join(_SIMULATION_DEFAULTS)})")
    simulation.update(simulation_spec)
    if simulation["runtime"] not in RUNTIMES:
        raise InputError(f"{where}: simulation.runtime = {json.dumps(simulation['runtime'])} must be one of "
                         f"{', '.join(RUNTIMES)}")
    step_s = _number(where, "simulation.step_s", simulation["step_s"], positive=True)
    interval_s = _number(where, "simulation.output_interval_s", simulation["output_interval_s"], positive=True)
    hold_s = _number(where, "simulation.input_hold_s", simulation["input_hold_s"], positive=True, allow_none=True)
    stop_s = _number(where, "simulation.duration_s", simulation["duration_s"], positive=True, allow_none=True)
    stop_s = scenario.duration_s if stop_s is None else stop_s

    seed_spec = data.get("turbulence_seed", "per_run")
    if seed_spec != "per_run" and (isinstance(seed_spec, bool) or not isinstance(seed_spec, int) or seed_spec < 0):
        raise InputError(f"{where}: turbulence_seed = {json.dumps(seed_spec)} must be \"per_run\" (default: each run "
                         "its own field) or an integer >= 0 (the same field in every run)")

    spec = data.get("dispersions", {})
    if not isinstance(spec, dict):
        raise InputError(f"{where}: dispersions = {json.dumps(spec)} must be an object of quantity: distribution")
    dispersions = tuple(parse_dispersion(where, name, value) for name, value in spec.items())
    if autopilot is None:
        for dispersion in dispersions:
            if dispersion.quantity.startswith("autopilot."):
                raise InputError(f"{where}: dispersions.{dispersion.quantity} needs an \"autopilot\" section")
    # the propellant burn (SPEC section 12): the runs fly the drawn constant-mass model on either
    # runtime (the internal loads are an outcome on both)
    if scenario.variable_mass:
        raise InputError(f"{where}: the Monte Carlo runs fly constant mass only (the dispersions apply to the "
                         "constant-mass model); the scenario has variable_mass: remove it")
    if scenario.load_stations_m:  # on the body, distinct: refused now, not in every run
        from . import vehicle as vehicle_module
        from .loads import check_stations

        length_m = (vehicle_module.load_vehicle(scenario.vehicle_file) if scenario.vehicle_file
                    else vehicle_module.vehicle_a()).length_m
        try:
            stations = check_stations(scenario.load_stations_m, length_m)
        except InputError as error:
            raise InputError(f"{where}: scenario.load_stations_m: {error}") from None
        if len(set(stations.tolist())) != stations.size:
            raise InputError(f"{where}: scenario.load_stations_m = {stations.tolist()}: a station is given twice")
    offsets = [d for d in dispersions if d.quantity in ("cg_offset_y_m", "cg_offset_z_m")]
    if offsets:  # the model refuses a CG outside the body: say so now, not in run 517
        from .simulate import scenario_vehicle_and_aero

        radius = 0.5 * float(scenario_vehicle_and_aero(scenario)[0].diameter_m)
        for dispersion in offsets:
            low, high = dispersion.support()
            if not (-radius <= low and high <= radius):
                what = "can draw" if dispersion.distribution == "normal" else "reaches"
                raise InputError(f"{where}: dispersions.{dispersion.quantity}: the {dispersion.distribution} "
                                 f"distribution {what} values from {low:g} to {high:g} m, outside the body radius "
                                 f"{radius:g} m; use a truncated_normal")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise InputError(f"{where}: description must be a string")
    config = MonteCarloConfig(scenario=scenario, model_options=options, autopilot=autopilot, dispersions=dispersions,
                              runtime=simulation["runtime"], step_s=step_s, output_interval_s=interval_s,
                              input_hold_s=hold_s, stop_s=stop_s, turbulence_seed=seed_spec,
                              description=description, source=where)
    _check_grid(config, where)
    return config


def _check_grid(config: MonteCarloConfig, where: str) -> None:
    from .integrate import check_step
    from .simulate import time_grid

    hold = config.input_hold_s
    if hold is None and config.autopilot is not None:
        hold = config.autopilot.sample_period_s
    try:
        check_step(config.step_s, "simulation.step_s")
        time_grid(config.step_s, config.stop_s, config.output_interval_s, hold,
                  names={"step_s": "simulation.step_s", "stop_s": "simulation.duration_s",
                         "output_interval_s": "simulation.output_interval_s", "input_hold_s": "simulation.input_hold_s"})
    except InputError as error:
        raise InputError(f"{where}: {error}") from None


def load_config(path) -> MonteCarloConfig:
    """Read and check a Monte Carlo configuration (JSON).

    Keys (all optional but ``dispersions`` is the point): ``description``; ``scenario`` (a
    scenario file name relative to this file, or the scenario's keys inline; scenario A by
    default); ``model`` (:class:`flexvehicle.dynamics.ModelOptions` fields: ``elastic``,
    ``n_bending_modes``, ...); ``autopilot`` (:class:`flexvehicle.autopilot.AutopilotParameters`
    fields, or null for the open loop); ``simulation`` (``runtime`` "python" or "c",
    ``step_s`` 5e-4, ``output_interval_s`` 2e-3, ``input_hold_s``, ``duration_s``: the
    scenario's by default); ``turbulence_seed`` ("per_run" or an integer); ``dispersions``
    (quantity name -> distribution object). Every problem is one :class:`InputError` line
    naming the file, the key and the value.
    """
    path = Path(path)
    where = f"config {path}"
    try:
        data = files.parse_json(files.read_text(path, where, files.MAX_JSON_BYTES, missing=" does not exist"), where)
    except FileNotFoundError:
        raise InputError(f"{where} does not exist") from None
    except IsADirectoryError:
        raise InputError(f"{where} is a folder") from None
    except UnicodeDecodeError:
        raise InputError(f"{where} is not UTF-8 text") from None
    except json.JSONDecodeError as error:
        raise InputError(f"{where}: line {error.lineno}: {error.msg}") from None
    except OSError as error:
        raise InputError(f"{where}: {error.strerror}") from None
    return config_from_data(data, where, path.parent)


# ---------------------------------------------------------------------------------------------
# One run
# ---------------------------------------------------------------------------------------------
def run_seed_sequence(master_seed: int, index: int) -> np.random.SeedSequence:
    """Run ``index``'s seed sequence: ``SeedSequence(master_seed).spawn(N)[index]`` for any N > index."""
    return np.random.SeedSequence(master_seed, spawn_key=(index,))


def draw_inputs(config: MonteCarloConfig, master_seed: int, index: int) -> dict:
    """The drawn inputs of run ``index`` (name -> value, in :attr:`MonteCarloConfig.input_names` order)."""
    sequence = run_seed_sequence(master_seed, index)
    rng = np.random.Generator(np.random.PCG64(sequence))
    values = {d.quantity: d.sample(rng) for d in config.dispersions}
    if config.turbulence_seed == "per_run":
        values["turbulence_seed"] = int(sequence.generate_state(1, np.uint32)[0])
    return values


#: Modal analyses by (vehicle file, bending modes, torsion modes, elements), per process. The run
#: driver computes the one it needs once and installs it in every worker (local or Dask), so
#: that every run uses the same bits: an eigen-solution's last bits depend on the BLAS threads
#: of the process that computes it.
_MODALS: dict = {}


def _modal_key(vehicle_file, n_bending, n_torsion, n_elements) -> tuple:
    return (vehicle_file, max(int(n_bending), 1), max(int(n_torsion), 1), int(n_elements))


def _base_modal(vehicle_file, n_bending, n_torsion, n_elements):
    from . import structure
    from .stability.sweeps import _vehicle_and_aero

    key = _modal_key(vehicle_file, n_bending, n_torsion, n_elements)
    if key not in _MODALS:
        vehicle, _ = _vehicle_and_aero(vehicle_file, None)
        _MODALS[key] = structure.modal_analysis(vehicle, n_bending=key[1], n_torsion=key[2], n_elements=key[3],
                                                stiffness_scale=1.0)
    return _MODALS[key]


def install_modal(shared) -> None:
    """Install ``(key, modal)`` computed by the driver (see :data:`_MODALS`), and for the C
    runtime ``(key, modal, (vehicle, n_elements, export_modal))``: the C export's modal analysis
    (:func:`flexvehicle.runtime.vehicle.install_export_modal`)."""
    if shared is not None:
        key, modal, *export = shared
        if _MODALS.get(key) is not modal:
            _MODALS[key] = modal
            _model.cache_clear()
        if export:
            from .runtime.vehicle import install_export_modal

            install_export_modal(*export[0])


def scaled_modal(modal, stiffness_scale: float):
    """The modal model with EI and GJ scaled by ``stiffness_scale``: the same shapes, the
    frequencies times ``sqrt(stiffness_scale)`` (exact for a uniform scale; SPEC section 11)."""
    from .structure import ModalModel, check_stiffness_scale

    check_stiffness_scale(stiffness_scale)
    root = math.sqrt(stiffness_scale / modal.stiffness_scale)
    return ModalModel(vehicle=modal.vehicle, mesh=modal._mesh, stiffness_scale=stiffness_scale,  # noqa: SLF001
                      bending_dofs=modal._bending_dofs, bending_omega_rad_s=modal.bending_omega_rad_s * root,  # noqa: SLF001
                      torsion_dofs=modal._torsion_dofs, torsion_omega_rad_s=modal.torsion_omega_rad_s * root)  # noqa: SLF001


def scaled_aero(aero, scales: dict):
    """The aerodynamic model set with coefficients scaled: ``CA`` (both motor states) by
    ``aero.CA_scale``, ``CN`` and ``CY`` by ``aero.CN_CY_scale``, ``Cm`` and ``Cn`` by
    ``aero.Cm_Cn_scale``, ``Cl`` by ``aero.Cl_scale`` (the lift-slope distribution follows,
    since it is set from the model's CN_alpha and static margin)."""
    from .aero import AeroModel
    from .ganam.model import GanamModel

    factors = {"CA_motor_on": scales.get("aero.CA_scale", 1.0), "CA_motor_off": scales.get("aero.CA_scale", 1.0),
               "CN": scales.get("aero.CN_CY_scale", 1.0), "CY": scales.get("aero.CN_CY_scale", 1.0),
               "Cm": scales.get("aero.Cm_Cn_scale", 1.0), "Cn": scales.get("aero.Cm_Cn_scale", 1.0),
               "Cl": scales.get("aero.Cl_scale", 1.0)}
    models = {}
    for key, model in aero.models.items():
        models[key] = GanamModel(model.response, model.inputs, model.exponents, model.coefficients * factors[key],
                                 units=model.units, ranges=model.ranges, n_selected=model.n_selected,
                                 source=f"{model.source} scaled by {factors[key]!r}".strip())
    return AeroModel(models, vehicle=aero.vehicle, description=f"{aero.description} (dispersed)")


@functools.lru_cache(maxsize=8)
def _model(vehicle_file, aero_model_file, options, aero_scales: tuple):
    from .dynamics import build_model
    from .stability.sweeps import _vehicle_and_aero

    vehicle, aero = _vehicle_and_aero(vehicle_file, aero_model_file)
    if aero is None:
        from . import aero as aero_module

        aero = (aero_module.AeroModel.from_json(vehicle.aero_model_file) if vehicle.aero_model_file
                else aero_module.vehicle_a_model())
    if aero_scales:
        aero = scaled_aero(aero, dict(aero_scales))
    n, nt = options.modes
    modal = scaled_modal(_base_modal(vehicle_file, n, nt, options.n_elements), options.stiffness_scale)
    return build_model(vehicle, aero, options, modal=modal)


def apply_inputs(config: MonteCarloConfig, values: dict):
    """(scenario, model options, autopilot, aero scales) of a run with the drawn ``values``."""
    scenario, options, autopilot = config.scenario, config.model_options, config.autopilot
    initial = {}
    scenario_changes = {}
    option_changes = {}
    autopilot_changes = {}
    aero_scales = []
    wind = list(scenario.wind_ned_m_s)
    for name, value in values.items():
        if name.startswith("initial."):
            key = name[len("initial."):]
            if key.endswith("_deg_s"):
                initial[key.replace("_deg_s", "_rad_s")] = value * RAD_PER_DEG
            elif key.endswith("_deg"):
                initial[key.replace("_deg", "_rad")] = value * RAD_PER_DEG
            else:
                initial[key] = value
        elif name in ("stiffness_scale", "bending_damping_ratio", "torsion_damping_ratio"):
            option_changes[name] = value
        elif name.startswith("aero."):
            aero_scales.append((name, value))
        elif name.startswith("autopilot."):
            autopilot_changes[name[len("autopilot."):]] = value
        elif name.startswith("wind_") and name.endswith("_m_s"):
            wind[("wind_north_m_s", "wind_east_m_s", "wind_down_m_s").index(name)] = value
        else:
            scenario_changes[name] = value
    if config.turbulence_seed != "per_run":
        scenario_changes["turbulence_seed"] = int(config.turbulence_seed)
    scenario = replace(scenario, initial=replace(scenario.initial, **initial), wind_ned_m_s=tuple(wind),
                       **scenario_changes).validated()
    options = replace(options, **option_changes).validated()
    from .simulate import scenario_options

    options = scenario_options(scenario, options)  # the drawn misalignment and CG offset
    if autopilot is not None and autopilot_changes:
        autopilot = replace(autopilot, **autopilot_changes).validated()
    return scenario, options, autopilot, tuple(sorted(aero_scales))


def runtime_simulator(name: str):
    """The flight simulator of a runtime (module docstring); ``InputError`` when it is missing."""
    if name == "python":
        from .simulate import simulate

        return simulate
    if name == "c":
        from .runtime import RuntimeUnavailable, library_path
        from .simulate import simulate

        try:
            library_path()  # built (or found in the cache) here, before any worker starts
        except RuntimeUnavailable as error:
            raise InputError(f"simulation.runtime \"c\": {' '.join(str(error).split())}") from None
        return functools.partial(simulate, runtime="c")
    raise InputError(f"simulation.runtime = {name!r} must be one of {', '.join(RUNTIMES)}")


def evaluate_run(task, shared=None) -> dict:
    """Fly run ``index`` of a configuration; a dict of its drawn inputs and outcomes (pure).

    ``task`` is ``(config, master_seed, index)``. Keys: ``run``, the input names, then
    :data:`OUTCOME_UNITS`, ``reason`` and ``elapsed_s`` (wall time, not part of the results'
    identity).
    """
    config, master_seed, index = task
    install_modal(shared)  # on Dask, the driver's modal analysis arrives with the task
    start = time.perf_counter()
    values = draw_inputs(config, master_seed, index)
    scenario, options, autopilot, aero_scales = apply_inputs(config, values)
    simulator = runtime_simulator(config.runtime)
    kwargs = dict(step_s=config.step_s, output_interval_s=config.output_interval_s, input_hold_s=config.input_hold_s,
                  stop_s=config.stop_s, autopilot=autopilot, label=f"run {index}")
    kwargs["model"] = _model(scenario.vehicle_file, scenario.aero_model_file, options, aero_scales)
    # the bending-moment outcome: the loads at the scenario's stations (the body's middle if none)
    # and their envelope over BENDING_STATIONS stations covering the body
    length_m = kwargs["model"].vehicle.length_m
    kwargs["load_stations_m"] = tuple(scenario.load_stations_m) or (0.5 * length_m,)
    kwargs["envelope_stations"] = BENDING_STATIONS
    run = simulator(scenario, options, **kwargs)
    bending_moment, bending_station = max_bending_moment(run)
    summary = run.summary()
    table = run.table
    names = table.dtype.names
    if "nose_deflection_y" in names:
        deflection = float(np.max(np.hypot(table["nose_deflection_y"], table["nose_deflection_z"])))
    else:
        deflection = math.nan
    bending_grew = math.nan
    if autopilot is not None and options.elastic:
        from .closed_loop import bending_growth

        bending_grew = float(bending_growth(table)["any_grew"])
    # the simulator stops with "diverged" also when the environment refuses the state (the
    # altitude below ground or above 86 km): that is not a divergence, it is its own outcome
    divergence = summary["diverged"] and ("exceeded the limit" in run.reason or "non-finite" in run.reason)
    left_atmosphere = summary["diverged"] and not divergence
    if left_atmosphere:
        summary.update(t_divergence=None, mach_at_divergence=None, dynamic_pressure_at_divergence=None)
    result = {"run": index, **values,
              "diverged": float(divergence),
              "t_divergence": math.nan if summary["t_divergence"] is None else summary["t_divergence"],
              "mach_at_divergence": math.nan if summary["mach_at_divergence"] is None else summary["mach_at_divergence"],
              "dynamic_pressure_at_divergence": (math.nan if summary["dynamic_pressure_at_divergence"] is None
                                                 else summary["dynamic_pressure_at_divergence"]),
              "t_end": summary["t_end"], "max_abs_alpha": summary["max_abs_alpha"],
              "max_abs_beta": summary["max_abs_beta"], "max_mach": summary["max_mach"],
              "max_nose_deflection": deflection, "bending_grew": bending_grew,
              "left_atmosphere": float(left_atmosphere), "max_bending_moment": bending_moment,
              "max_bending_moment_station": bending_station,
              "reason": summary["reason"], "elapsed_s": time.perf_counter() - start}
    return result


def max_bending_moment(run) -> tuple[float, float]:
    """(largest resultant bending moment [N m], its station [m]) of a run that recorded loads: over
    its recorded rows, at its load stations (the ``bending_y_at_..``, ``bending_z_at_..`` columns)
    and its envelope stations (:attr:`flexvehicle.simulate.SimulationRun.loads_envelope`)."""
    table = run.table
    envelope = run.loads_envelope["table"]
    index = int(np.argmax(envelope["max_bending"]))
    best, station = float(envelope["max_bending"][index]), float(envelope["station"][index])
    for value in run.settings["load_stations_m"]:
        moment = float(np.max(np.hypot(table[f"bending_y_at_{value:g}m"], table[f"bending_z_at_{value:g}m"])))
        if moment > best:
            best, station = moment, float(value)
    return best, station


# ---------------------------------------------------------------------------------------------
# Statistics
# ---------------------------------------------------------------------------------------------
def clopper_pearson(successes: int, trials: int, confidence: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper-Pearson) two-sided interval of a binomial proportion.

    ``[B(a/2; k, n - k + 1), B(1 - a/2; k + 1, n - k)]`` with B the beta quantile, 0 and 1 at
    the ends (k = 0, k = n).
    """
    from scipy.stats import beta

    if trials <= 0:
        return 0.0, 1.0
    alpha = 1.0 - confidence
    low = 0.0 if successes == 0 else float(beta.ppf(alpha / 2, successes, trials - successes + 1))
    high = 1.0 if successes == trials else float(beta.ppf(1 - alpha / 2, successes + 1, trials - successes))
    return low, high


def _spearman(x, y) -> float:
    from scipy.stats import spearmanr

    x, y = np.asarray(x, float), np.asarray(y, float)
    keep = np.isfinite(x) & np.isfinite(y)
    if keep.sum() < 3 or np.ptp(x[keep]) == 0.0 or np.ptp(y[keep]) == 0.0:
        return math.nan
    return float(spearmanr(x[keep], y[keep]).statistic)


def logistic_fit(x: np.ndarray, y: np.ndarray, ridge: float = 1e-3, iterations: int = 50) -> np.ndarray:
    """Coefficients of ``P(y = 1) = 1 / (1 + exp(-(b0 + b . z)))`` on standardized inputs ``z``
    (Newton-Raphson / IRLS with a small ridge so that separable data stay finite); returns
    ``b`` (no intercept), one per column: the change in log-odds per standard deviation."""
    x = np.asarray(x, float)
    std = x.std(axis=0)
    std[std == 0.0] = 1.0
    z = np.column_stack([np.ones(len(x)), (x - x.mean(axis=0)) / std])
    beta = np.zeros(z.shape[1])
    penalty = ridge * np.eye(z.shape[1])
    penalty[0, 0] = 0.0
    for _ in range(iterations):
        p = 1.0 / (1.0 + np.exp(-np.clip(z @ beta, -30, 30)))
        gradient = z.T @ (y - p) - penalty @ beta
        hessian = (z * (p * (1 - p))[:, None]).T @ z + penalty
        step = np.linalg.solve(hessian + 1e-12 * np.eye(len(beta)), gradient)
        beta += step
        if np.max(np.abs(step)) < 1e-10:
            break
    return beta[1:]


def summarize(rows: list[dict], config: MonteCarloConfig, master_seed: int) -> dict:
    """The summary of finished runs (JSON-ready): probability of divergence with its
    Clopper-Pearson 95 % interval, its convergence against N, outcome statistics and the inputs
    ranked by influence (Spearman rank correlation with divergence and with max |alpha|, and
    a logistic fit of divergence on the standardized inputs)."""
    rows = sorted(rows, key=lambda row: row["run"])
    n = len(rows)
    diverged = np.array([row["diverged"] for row in rows], dtype=float)
    k = int(diverged.sum())
    low, high = clopper_pearson(k, n)
    cumulative = np.cumsum(diverged)
    counts = np.arange(1, n + 1)
    marks = sorted(set(np.unique(np.geomspace(1, n, num=min(n, 40)).astype(int)).tolist() + [n])) if n else []
    convergence = [{"n": int(m), "probability": float(cumulative[m - 1] / m),
                    "ci95": list(clopper_pearson(int(cumulative[m - 1]), int(m)))} for m in marks]
    influence = []
    inputs = [name for name in config.input_names if name != "turbulence_seed"]
    max_alpha = np.array([row["max_abs_alpha"] for row in rows], dtype=float)
    matrix = np.array([[row[name] for name in inputs] for row in rows], dtype=float) if inputs and n else None
    coefficients = None
    if matrix is not None and 0 < k < n and n >= len(inputs) + 2:
        coefficients = logistic_fit(matrix, diverged)
    for column, name in enumerate(inputs):
        values = matrix[:, column] if matrix is not None else np.array([])
        entry = {"input": name, "unit": QUANTITIES[name].unit,
                 "rank_correlation_diverged": _spearman(values, diverged) if 0 < k < n else math.nan,
                 "rank_correlation_max_abs_alpha": _spearman(values, max_alpha),
                 "logistic_coefficient": math.nan if coefficients is None else float(coefficients[column])}
        influence.append(entry)

    def influence_key(entry):
        primary = entry["rank_correlation_diverged"]
        if not math.isfinite(primary):
            primary = entry["rank_correlation_max_abs_alpha"]
        return -abs(primary) if math.isfinite(primary) else 0.0

    influence.sort(key=influence_key)
    times = np.array([row["t_divergence"] for row in rows], dtype=float)
    machs = np.array([row["mach_at_divergence"] for row in rows], dtype=float)

    def stats(values):
        values = values[np.isfinite(values)]
        if not values.size:
            return None
        return {"mean": float(values.mean()), "std": float(values.std()), "min": float(values.min()),
                "p05": float(np.percentile(values, 5)), "median": float(np.median(values)),
                "p95": float(np.percentile(values, 95)), "max": float(values.max())}

    elapsed = [row["elapsed_s"] for row in rows if math.isfinite(row.get("elapsed_s", math.nan))]
    summary = {
        "runs": n, "seed": master_seed, "diverged": k,
        "probability_of_divergence": (k / n) if n else math.nan,
        "ci95_clopper_pearson": [low, high],
        "convergence": convergence,
        "t_divergence_s": stats(times), "mach_at_divergence": stats(machs),
        "max_abs_alpha_deg": stats(max_alpha),
        "max_nose_deflection_m": stats(np.array([row["max_nose_deflection"] for row in rows], dtype=float)),
        "max_bending_moment_n_m": stats(np.array([row.get("max_bending_moment", math.nan) for row in rows],
                                                 dtype=float)),
        "influence": influence,
        # |rank correlation| below this is not distinguishable from zero (5 % level, large-N)
        "rank_correlation_noise_level": 1.96 / math.sqrt(n - 1) if n > 1 else math.nan,
        "elastic": bool(config.model_options.elastic), "closed_loop": config.autopilot is not None,
        "runtime": config.runtime, "step_s": config.step_s, "stop_s": config.stop_s,
        "config_digest": config.digest(),
        "cost_per_run_s": float(np.mean(elapsed)) if elapsed else None,
        "runs_timed": len(elapsed),
    }
    summary["left_atmosphere"] = int(sum(row["left_atmosphere"] for row in rows))
    if config.autopilot is not None and config.model_options.elastic:
        grew = np.array([row["bending_grew"] for row in rows], dtype=float)
        summary["bending_grew"] = int(np.nansum(grew))
    return summary


def format_summary(summary: dict, description: str = "") -> str:
    """A readable summary of :func:`summarize`."""
    low, high = summary["ci95_clopper_pearson"]
    lines = []
    if description:
        lines.append(description)
    lines.append(f"{summary['runs']} runs ({'elastic' if summary['elastic'] else 'rigid'} vehicle, "
                 f"{'closed loop' if summary['closed_loop'] else 'open loop'}, {summary['runtime']} runtime, "
                 f"RK4 step {summary['step_s']:g} s, {summary['stop_s']:g} s, seed {summary['seed']})")
    lines.append(f"diverged: {summary['diverged']} of {summary['runs']}: P = {summary['probability_of_divergence']:.4f}, "
                 f"95 % Clopper-Pearson interval [{low:.4f}, {high:.4f}]")
    for key, label, unit in (("t_divergence_s", "time of divergence", "s"), ("mach_at_divergence", "Mach at divergence", ""),
                             ("max_abs_alpha_deg", "max |alpha|", "deg"),
                             ("max_nose_deflection_m", "max nose deflection", "m"),
                             ("max_bending_moment_n_m", "max bending moment", "N m")):
        s = summary.get(key)
        if s:
            lines.append(f"{label}: median {s['median']:.4g} {unit} (5-95 %: {s['p05']:.4g} - {s['p95']:.4g})".replace("  ", " "))
    if summary.get("left_atmosphere"):
        lines.append(f"ended below ground or above the atmosphere (not counted as divergence): "
                     f"{summary['left_atmosphere']} runs")
    if "bending_grew" in summary:
        lines.append(f"bending coordinate grew (closed loop): {summary['bending_grew']} runs")
    if summary["influence"]:
        lines.append("inputs by influence (Spearman rank correlation with divergence / with max |alpha|; "
                     "logistic coefficient per std; |rank correlation| < "
                     f"{summary['rank_correlation_noise_level']:.2f} is within the noise of {summary['runs']} runs):")
        for entry in summary["influence"]:
            def cell(value):
                return "   -  " if not math.isfinite(value) else f"{value:+.3f}"
            lines.append(f"  {entry['input']:<28s} {cell(entry['rank_correlation_diverged'])}  "
                         f"{cell(entry['rank_correlation_max_abs_alpha'])}  {cell(entry['logistic_coefficient'])}")
    if summary.get("cost_per_run_s"):
        lines.append(f"cost per run: {summary['cost_per_run_s']:.2f} s (wall, {summary['runs_timed']} runs of this session)")
    return "\n".join(lines)


# ---------------------------------------------------------------------------------------------
# Results on disk: streamed CSV, resume
# ---------------------------------------------------------------------------------------------
RESULTS_CSV = "runs.csv"
MANIFEST = "montecarlo.json"


def result_columns(config: MonteCarloConfig) -> list[str]:
    """Columns of ``runs.csv``: run, the drawn inputs, the outcomes, reason."""
    return ["run"] + config.input_names + list(OUTCOME_UNITS) + ["reason"]


def column_units(config: MonteCarloConfig) -> dict:
    units = {"run": "1", "reason": ""}
    units.update({name: QUANTITIES[name].unit for name in config.input_names if name in QUANTITIES})
    units["turbulence_seed"] = "1"
    units.update(OUTCOME_UNITS)
    return units


def _cell(value) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, (bool, np.bool_)):
        return "1" if value else "0"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    value = float(value)
    return "nan" if math.isnan(value) else repr(value)


def _header(config) -> list[str]:
    units = column_units(config)
    return [f"{name} [{units[name]}]" if units.get(name) else name for name in result_columns(config)]


def read_results(path: Path, config: MonteCarloConfig) -> list[dict]:
    """The finished runs in ``runs.csv`` (a torn last line from a killed run is ignored)."""
    if not path.is_file():
        return []
    columns = result_columns(config)
    rows = {}
    with open(path, newline="", encoding="utf-8") as handle:
        text = handle.read()
    lines = text.split("\n")
    if lines and lines[-1] != "":  # no newline at the end: the last row may be torn
        lines = lines[:-1]
    reader = csv.reader(line for line in lines if line)
    header = next(reader, None)
    if header != _header(config):
        raise InputError(f"{path}: its columns are not those of this configuration; give another --out")
    for cells in reader:
        if len(cells) != len(columns):
            continue
        row = {}
        for name, cell in zip(columns, cells):
            if name == "reason":
                row[name] = cell
            elif name in ("run", "turbulence_seed") or (name in QUANTITIES and QUANTITIES[name].integer):
                row[name] = int(cell)
            else:
                row[name] = float(cell)
        rows[row["run"]] = row
    return list(rows.values())


def prepare_output(out: Path, config: MonteCarloConfig, master_seed: int) -> list[dict]:
    """Create the output folder or check that it holds runs of this configuration and seed;
    returns the runs already finished there (resume)."""
    from .output import MARKER, check_output_dir

    check_output_dir(out)
    manifest_path = out / MANIFEST
    identity = {"config_digest": config.digest(), "seed": master_seed, "format": 1}
    if out.is_dir() and manifest_path.is_file():
        try:
            manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            raise InputError(f"--out {out}: {MANIFEST} is unreadable; give another --out") from None
        if {key: manifest.get(key) for key in identity} != identity:
            other = "seed" if manifest.get("config_digest") == identity["config_digest"] else "configuration"
            raise InputError(f"--out {out}: holds the runs of another {other} (seed {manifest.get('seed')}); "
                             "give another --out, or the same configuration and --seed to resume")
        return read_results(out / RESULTS_CSV, config)
    if out.is_dir() and any(item.name != MARKER for item in out.iterdir()):
        raise InputError(f"--out {out}: holds results of another command; give another --out")
    out.mkdir(parents=True, exist_ok=True)
    (out / MARKER).write_text(json.dumps({"written_by": "flexvehicle montecarlo"}) + "\n", encoding="utf-8")
    manifest = {**identity, "source": config.source, "description": config.description,
                "columns": result_columns(config)}
    _atomic_write(manifest_path, json.dumps(manifest, indent=2) + "\n")
    return []


def _atomic_write(path: Path, text: str) -> None:
    temporary = path.with_name(f".{path.name}.partial-{os.getpid()}")
    temporary.write_text(text, encoding="utf-8")
    os.replace(temporary, path)


class ResultWriter:
    """Appends finished runs to ``runs.csv`` (one flushed line per run)."""

    def __init__(self, path: Path, config: MonteCarloConfig):
        self.columns = result_columns(config)
        new = not path.is_file() or path.stat().st_size == 0
        if not new:  # drop a torn last line before appending
            data = path.read_bytes()
            if data and not data.endswith(b"\n"):
                path.write_bytes(data[: data.rfind(b"\n") + 1])
        self.handle = open(path, "a", newline="", encoding="utf-8")
        self.writer = csv.writer(self.handle, lineterminator="\n")
        if new:
            self.writer.writerow(_header(config))
            self.handle.flush()

    def write(self, row: dict) -> None:
        self.writer.writerow([_cell(row[name]) for name in self.columns])
        self.handle.flush()

    def close(self) -> None:
        self.handle.close()


def write_sorted_results(out: Path, config: MonteCarloConfig, rows: list[dict]) -> list[str]:
    """Rewrite ``runs.csv`` in run order (the same bytes for any worker count) and, when pyarrow
    is installed, ``runs.parquet``; returns the files written."""
    rows = sorted(rows, key=lambda row: row["run"])
    columns = result_columns(config)
    lines = [",".join(_csv_quote(h) for h in _header(config))]
    lines += [",".join(_csv_quote(_cell(row[name])) for name in columns) for row in rows]
    _atomic_write(out / RESULTS_CSV, "\n".join(lines) + "\n")
    written = [RESULTS_CSV]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        return written
    table = pa.table({name: [row[name] for row in rows] for name in columns})
    units = column_units(config)
    table = table.replace_schema_metadata({"units": json.dumps({n: units.get(n, "") for n in columns}),
                                           "config_digest": config.digest()})
    temporary = out / f".runs.parquet.partial-{os.getpid()}"
    pq.write_table(table, temporary)
    os.replace(temporary, out / "runs.parquet")
    written.append("runs.parquet")
    return written


def _csv_quote(text: str) -> str:
    if any(c in text for c in ',"\n'):
        return '"' + text.replace('"', '""') + '"'
    return text


@dataclass
class MonteCarloResult:
    """What :func:`run_montecarlo` did."""

    rows: list
    summary: dict
    resumed: int = 0
    computed: int = 0
    files: list = field(default_factory=list)


def run_montecarlo(config: MonteCarloConfig, runs: int, out, *, seed: int = 0, workers: int | None = None,
                   client=None, progress: bool = True, plots: bool = True) -> MonteCarloResult:
    """Fly runs ``0 .. runs - 1`` of a configuration, streaming each finished run to ``out/runs.csv``.

    Runs already in ``out`` (same configuration and seed) are kept and not flown again, so an
    interrupted call resumes, and a larger ``runs`` extends a finished set. At the end the CSV
    is rewritten in run order (plus ``runs.parquet`` with pyarrow), and ``summary.json`` and the
    plots are written. On Ctrl-C the finished runs stay in ``runs.csv`` (the running ones are
    allowed to finish) and KeyboardInterrupt propagates.

    Parameters
    ----------
    config : MonteCarloConfig
    runs : int
        Number of runs N (>= 1).
    out : path
        Output folder (created; or one of an earlier call with this configuration and seed).
    seed : int
        Master seed (>= 0).
    workers, client
        As :func:`flexvehicle.stability.sweeps.map_tasks`: local processes or a Dask client.
    progress : bool
        Progress bar on standard error.
    plots : bool
        Write the PNG plots.
    """
    from .progress import ProgressBar
    from .stability.sweeps import check_workers, map_tasks

    if isinstance(runs, bool) or not isinstance(runs, (int, np.integer)) or runs < 1:
        raise InputError(f"--runs {runs!r}: must be a positive integer")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"--seed {seed!r}: must be an integer >= 0")
    check_workers(workers)
    runtime_simulator(config.runtime)  # a missing runtime fails before any work
    out = Path(out)
    done = {row["run"]: row for row in prepare_output(out, config, int(seed))}
    resumed = sum(1 for index in done if index < runs)
    todo = [index for index in range(runs) if index not in done]
    tasks = [(config, int(seed), index) for index in todo]
    timed = []

    n, nt = config.model_options.modes  # the modal analysis once, here, installed in every worker
    key = _modal_key(config.scenario.vehicle_file, n, nt, config.model_options.n_elements)
    shared = (key, _base_modal(*key))
    if config.runtime == "c":  # and the C export's (6 + 3 modes), for Dask workers' other BLAS threads
        from .runtime.vehicle import export_modal
        from .stability.sweeps import _vehicle_and_aero

        vehicle = _vehicle_and_aero(config.scenario.vehicle_file, None)[0]
        n_elements = config.model_options.n_elements
        shared = shared + ((vehicle, n_elements, export_modal(vehicle, n_elements)),)

    writer = ResultWriter(out / RESULTS_CSV, config)
    bar = ProgressBar(runs, "montecarlo", enabled=progress)
    bar.update(resumed)
    try:
        for count, (_, row) in enumerate(map_tasks(evaluate_run, tasks, workers, client, shared=shared,
                                                   install=install_modal), start=1):
            writer.write(row)
            done[row["run"]] = row
            timed.append(row["run"])
            bar.update(resumed + count)
    finally:
        writer.close()
        bar.close()
    rows = [done[index] for index in range(runs)]
    timed_set = set(timed)
    for row in rows:  # wall time only for the runs of this call
        if row["run"] not in timed_set:
            row["elapsed_s"] = math.nan
    summary = summarize(rows, config, int(seed))
    summary["resumed"] = resumed
    files_written = write_sorted_results(out, config, list(done.values()))
    _atomic_write(out / "summary.json", json.dumps(_json_ready(summary), indent=2) + "\n")
    files_written.append("summary.json")
    if plots:
        from .plots.montecarlo import plot_montecarlo

        files_written += plot_montecarlo(rows, summary, config, out)
    return MonteCarloResult(rows, summary, resumed, len(timed), files_written)


def _json_ready(value):
    if isinstance(value, dict):
        return {key: _json_ready(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_ready(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value
