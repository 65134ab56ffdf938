"""Parameter sweeps of the divergence pressure, in parallel on local processes or on Dask.

A :class:`StabilityCase` names everything one analysis needs (vehicle and aerodynamic model
files, Mach number, altitude, thrust, modes, stiffness scale, damping, methods); every field is
a sweep parameter. :func:`sweep` runs the grid of all combinations of the values given,
:func:`run_cases` any list of cases:

- ``workers=None`` (default): local processes, one per core (``os.cpu_count()``), with the
  ``fork`` start method where the platform has it (the models are then built once in this
  process and inherited by the workers); ``workers=1`` runs serially in this process;
- ``client=``: a ``dask.distributed.Client`` runs the same cases on its cluster (install the
  ``dask`` extra, ``pip install .[dask]``).

Progress (cases done) goes to a :class:`flexvehicle.progress.ProgressBar` on standard error.
Every case is evaluated by the pure function :func:`evaluate_case`, which builds (and caches per
process) the model, so the three ways give identical numbers.
"""

from __future__ import annotations

import functools
import itertools
import math
import multiprocessing
import os
import time
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Mapping, Sequence

import numpy as np

from ..dynamics import ModelOptions, build_model
from ..errors import InputError
from .operating_point import OperatingPoint, analysis_options, check_mach, check_thrust

#: Methods a case can run. ``quasi_static`` is the coupled analysis; ``single_plane`` ignores
#: the cross-derivatives; ``one_mode`` is the closed form; ``eigen`` the linearized dynamics;
#: ``time_domain`` the nonlinear runs.
METHODS = ("quasi_static", "single_plane", "one_mode", "eigen", "time_domain")

#: Units of the numeric result fields of :func:`evaluate_case`.
RESULT_UNITS = {
    "q_div_quasi_static": "Pa", "q_div_single_plane": "Pa", "q_div_one_mode": "Pa",
    "q_div_eigen": "Pa", "eigen_frequency": "Hz", "q_div_time_domain": "Pa",
    "q_complex_crossing_quasi_static": "Pa",
    "rigid_static_margin": "calibres", "elapsed": "s", "jacobian_consistency": "1",
    "altitude_m": "m", "thrust_n": "N", "mach": "1", "stiffness_scale": "1",
}


@dataclass(frozen=True)
class StabilityCase:
    """One stability analysis (every field can be swept).

    Attributes
    ----------
    mach : float
        Mach number.
    altitude_m : float
        Reference altitude of the speed of sound [m] (sea level by default).
    thrust_n : float
        Thrust [N]; the axial-load terms are on only when it is > 0.
    n_bending_modes, n_torsion_modes : int
    stiffness_scale : float
        Factor on EI and GJ.
    paper_diagonal : bool
        The paper's diagonal modal matrices.
    bending_damping_ratio, torsion_damping_ratio : float or None
        None takes the vehicle's values.
    n_elements : int
    vehicle_file, aero_model_file : str or None
        None: vehicle A and its (or the vehicle's) aerodynamic model.
    methods : tuple of str
        Subset of :data:`METHODS`.
    time_tolerance : float
        Relative bracket of the time-domain bisection.
    burned_fraction : float or None
        Analyse the vehicle with this fraction of its propellant burned (SPEC section 12): the
        vehicle file's ``propellant`` block, or vehicle A with its propellant
        (:func:`flexvehicle.vehicle.vehicle_a_propellant`) when ``vehicle_file`` is None. None
        (default): the vehicle as given, vehicle A the printed constant-mass one.
    """

    mach: float = 3.3
    altitude_m: float = 0.0
    thrust_n: float = 0.0
    n_bending_modes: int = 3
    n_torsion_modes: int = 1
    stiffness_scale: float = 1.0
    paper_diagonal: bool = False
    bending_damping_ratio: float | None = None
    torsion_damping_ratio: float | None = None
    n_elements: int = 200
    vehicle_file: str | None = None
    aero_model_file: str | None = None
    methods: tuple = ("quasi_static", "eigen")
    time_tolerance: float = 0.01
    burned_fraction: float | None = None

    def validated(self) -> "StabilityCase":
        """Return self after checking the values (:class:`InputError` names a bad one)."""
        check_mach(self.mach)
        check_thrust(self.thrust_n)
        OperatingPoint(self.mach, 0.0, self.thrust_n, self.altitude_m)
        unknown = [method for method in self.methods if method not in METHODS]
        if unknown or not self.methods:
            raise InputError(f"methods = {list(self.methods)!r}: each must be one of {', '.join(METHODS)}")
        self.model_options().validated()
        if self.burned_fraction is not None and not (isinstance(self.burned_fraction, (int, float))
                                                     and not isinstance(self.burned_fraction, bool)
                                                     and 0.0 <= self.burned_fraction <= 1.0):
            raise InputError(f"burned_fraction = {self.burned_fraction!r} must be within [0, 1]")
        return self

    def model_options(self) -> ModelOptions:
        """The model options of the case (:func:`analysis_options` applied)."""
        return analysis_options(ModelOptions(
            n_bending_modes=self.n_bending_modes, n_torsion_modes=self.n_torsion_modes,
            bending_damping_ratio=self.bending_damping_ratio, torsion_damping_ratio=self.torsion_damping_ratio,
            stiffness_scale=self.stiffness_scale, n_elements=self.n_elements, paper_diagonal=self.paper_diagonal,
        ), self.thrust_n)


@functools.lru_cache(maxsize=16)
def _vehicle_and_aero(vehicle_file, aero_model_file):
    from ..aero import AeroModel
    from ..vehicle import load_vehicle, vehicle_a

    vehicle = load_vehicle(vehicle_file) if vehicle_file else vehicle_a()
    aero = AeroModel.from_json(aero_model_file) if aero_model_file else None
    return vehicle, aero


@functools.lru_cache(maxsize=32)
def case_model(vehicle_file, aero_model_file, options: ModelOptions, burned_fraction: float | None = None):
    """The model of a case (cached per process); with a burned fraction, the vehicle with that
    fraction of its propellant gone (vehicle A: its propellant variant)."""
    vehicle, aero = _vehicle_and_aero(vehicle_file, aero_model_file)
    if burned_fraction is not None:
        from ..vehicle import vehicle_a_propellant

        loaded = vehicle if vehicle_file else vehicle_a_propellant()
        vehicle = loaded.at_burned_fraction(float(burned_fraction))
    return build_model(vehicle, aero, options)


def case_model_key(case: StabilityCase) -> tuple:
    """The arguments of :func:`case_model` for a case, the burned fraction included (None too:
    ``lru_cache`` keys a call by its arguments as written, so the models that :func:`run_cases`
    builds before forking serve its workers only when both call it with this same tuple)."""
    return (case.vehicle_file, case.aero_model_file, case.model_options(), case.burned_fraction)


def evaluate_case(case: StabilityCase) -> dict:
    """Run the methods of one case; a JSON-ready dict of the results (pure function).

    Keys: the case's fields, ``q_div_<method>`` [Pa] for each method run (``inf`` when stable
    up to the search limit, 0 when unstable at vanishing dynamic pressure), ``quasi_static_mechanism``,
    ``q_complex_crossing_quasi_static`` [Pa] (a complex pair of the effective stiffness crossing
    zero real part; ``inf`` when none, see :class:`QuasiStaticDivergence`),
    ``eigen_kind`` and ``eigen_frequency`` [Hz], ``jacobian_consistency``, ``time_domain_kind``,
    ``rigid_static_margin`` [calibres] and ``elapsed`` [s].
    """
    from .linear import eigen_boundary
    from .quasi_static import one_mode_divergence, quasi_static_divergence
    from .time_domain import time_domain_divergence

    case = case.validated()
    start = time.perf_counter()
    model = case_model(*case_model_key(case))
    result = {f.name: getattr(case, f.name) for f in fields(case)}
    result["methods"] = list(case.methods)
    result["rigid_static_margin"] = float(model.aero.lift_slope_and_margin(case.mach)[1])
    guess = None
    if "quasi_static" in case.methods:
        boundary = quasi_static_divergence(model, case.mach, case.thrust_n, coupled=True)
        result["q_div_quasi_static"] = boundary.dynamic_pressure_pa
        result["quasi_static_mechanism"] = boundary.mechanism
        result["q_complex_crossing_quasi_static"] = boundary.complex_crossing_pa
        guess = boundary.dynamic_pressure_pa
    if "single_plane" in case.methods:
        result["q_div_single_plane"] = quasi_static_divergence(model, case.mach, case.thrust_n,
                                                               coupled=False).dynamic_pressure_pa
    if "one_mode" in case.methods:
        result["q_div_one_mode"] = one_mode_divergence(model, case.mach, case.thrust_n)
    if "eigen" in case.methods:
        point = OperatingPoint(case.mach, 1.0, case.thrust_n, case.altitude_m)
        boundary = eigen_boundary(model, point)
        result["q_div_eigen"] = boundary.value
        result["eigen_kind"] = boundary.kind
        result["eigen_frequency"] = boundary.frequency_hz
        result["jacobian_consistency"] = boundary.jacobian_consistency
        if boundary.kind != "none" and boundary.value > 0.0:
            guess = boundary.value
    if "time_domain" in case.methods:
        if guess is None or not (math.isfinite(guess) and guess > 0.0):
            guess = quasi_static_divergence(model, case.mach, case.thrust_n).dynamic_pressure_pa
        if not (math.isfinite(guess) and guess > 0.0):
            guess = 1.0e6
        boundary = time_domain_divergence(model, case.mach, guess, case.thrust_n, case.altitude_m,
                                          tolerance=case.time_tolerance)
        result["q_div_time_domain"] = boundary.dynamic_pressure_pa
        result["time_domain_kind"] = boundary.kind
    result["elapsed"] = time.perf_counter() - start
    return result


def _local_context():
    methods = multiprocessing.get_all_start_methods()
    return multiprocessing.get_context("fork" if "fork" in methods else None)


def check_workers(workers) -> int | None:
    """``workers`` after checking it is None or a positive integer (:class:`InputError`)."""
    if workers is not None and (isinstance(workers, bool) or int(workers) != workers or workers < 1):
        raise InputError(f"workers = {workers!r} must be a positive integer")
    return None if workers is None else int(workers)


def _worker_start() -> None:
    """In each worker process: Ctrl-C is the parent's to handle (it ends the workers); a
    KeyboardInterrupt in every worker made "Exception ignored in threading._shutdown" tracebacks."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _install_in_worker(install, shared) -> None:
    _worker_start()
    if install is not None:
        install(shared)


def map_tasks(function, items: Sequence, workers: int | None = None, client=None, prepare=None,
              shared=None, install=None):
    """Evaluate ``function(item)`` for every item serially, on local processes or on Dask.

    The engine of :func:`run_cases` and of :mod:`flexvehicle.montecarlo`: a generator of
    ``(position, result)`` in the order the tasks finish (results are pure functions of their
    item, so the way they are computed does not change them).

    Parameters
    ----------
    function : callable
        A picklable top-level function of one item.
    items : sequence
        Picklable task descriptions.
    workers : int, optional
        Local processes (default: one per core, ``os.cpu_count()``), with the ``fork`` start
        method where the platform has it; 1 runs serially in this process.
    client : dask.distributed.Client, optional
        Run on this Dask client instead of local processes.
    prepare : callable, optional
        Called once in this process before forking local workers (e.g. to build and cache the
        models that the forked workers then inherit).
    shared, install : object and callable, optional
        Data every worker needs, computed once here (e.g. a modal analysis, whose last bits
        depend on the BLAS threads of the process that computes it): ``install(shared)`` runs
        once in each local worker process (and here when serial); on Dask, ``shared`` is
        scattered to every worker once and passed to ``function`` as its keyword ``shared``,
        which then installs it itself.

    Notes
    -----
    Local workers ignore SIGINT: on Ctrl-C (a KeyboardInterrupt in this process), SIGTERM or an
    error the workers are ended and the generator is closed; the caller keeps every result it
    has received.
    """
    workers = check_workers(workers)
    if client is not None:
        from dask.distributed import as_completed

        extra = {}
        if shared is not None:
            # hash=False: a key of its own, so that a second map on the same client with equal data
            # does not share the first's key (released when the first ends: "lost dependencies")
            extra["shared"] = client.scatter(shared, broadcast=True, hash=False)
        futures = client.map(function, list(items), pure=False, **extra)
        index = {future.key: position for position, future in enumerate(futures)}
        try:
            for future in as_completed(futures):
                yield index[future.key], future.result()
        finally:
            client.cancel([future for future in futures if not future.done()])
        return
    n_workers = (os.cpu_count() or 1) if workers is None else workers
    n_workers = min(n_workers, len(items))
    if n_workers <= 1:
        if install is not None:
            install(shared)
        for position, item in enumerate(items):
            yield position, function(item)
        return
    from concurrent.futures import ProcessPoolExecutor, as_completed

    context = _local_context()
    if prepare is not None and context.get_start_method() == "fork":
        prepare()
    pool = ProcessPoolExecutor(max_workers=n_workers, mp_context=context, initializer=_install_in_worker,
                               initargs=(install, shared))
    try:
        futures = {pool.submit(function, item): position for position, item in enumerate(items)}
        for future in as_completed(futures):
            yield futures[future], future.result()
    except BaseException:  # Ctrl-C, SIGTERM, an error, a closed generator: end the workers, do not wait
        for process in list((getattr(pool, "_processes", None) or {}).values()):
            process.terminate()
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown()


def run_cases(cases: Sequence[StabilityCase], workers: int | None = None, client=None,
              progress: bool = True, label: str = "stability sweep") -> list[dict]:
    """Evaluate cases serially, on local processes or on a Dask cluster; results in case order.

    Parameters
    ----------
    cases : sequence of StabilityCase
    workers : int, optional
        Local processes (default: one per core); 1 runs serially in this process.
    client : dask.distributed.Client, optional
        Run on this Dask client instead of local processes.
    progress : bool
        Draw a progress bar on standard error.
    label : str
        Progress-bar label.
    """
    from ..progress import ProgressBar

    cases = [case.validated() for case in cases]
    check_workers(workers)

    def prepare():  # build the models once here: the forked workers inherit the cache
        for key in dict.fromkeys(case_model_key(c) for c in cases):  # evaluate_case's keys exactly
            case_model(*key)

    bar = ProgressBar(len(cases), label, enabled=progress)
    results: list = [None] * len(cases)
    try:
        for done, (position, result) in enumerate(map_tasks(evaluate_case, cases, workers, client, prepare),
                                                   start=1):
            results[position] = result
            bar.update(done)
    finally:
        bar.close()
    return results


@dataclass
class SweepResult:
    """Cases and results of a sweep.

    Attributes
    ----------
    parameters : tuple of str
        The swept fields, in grid order.
    cases : list of StabilityCase
    results : list of dict
        :func:`evaluate_case` output per case.
    """

    parameters: tuple
    cases: list
    results: list = field(default_factory=list)

    def column(self, name: str) -> np.ndarray:
        """One result field over the cases (nan where a case has no value)."""
        values = [result.get(name, math.nan) for result in self.results]
        try:
            return np.asarray(values, dtype=float)
        except (TypeError, ValueError):
            return np.asarray(values, dtype=object)

    def table(self) -> tuple[np.ndarray, dict]:
        """Structured array of the swept parameters and the numeric results, and their units."""
        numeric = [name for name in ("q_div_quasi_static", "q_div_single_plane", "q_div_one_mode", "q_div_eigen",
                                     "eigen_frequency", "q_div_time_domain", "rigid_static_margin", "elapsed")
                   if any(name in result for result in self.results)]
        names = list(self.parameters) + [name for name in numeric if name not in self.parameters]
        dtype = []
        for name in names:
            sample = getattr(self.cases[0], name, None) if name in self.parameters else 0.0
            dtype.append((name, "f8" if isinstance(sample, (int, float)) or sample is None else "U200"))
        table = np.zeros(len(self.results), dtype=dtype)
        for row, (case, result) in enumerate(zip(self.cases, self.results)):
            for name, kind in dtype:
                value = getattr(case, name) if name in self.parameters else result.get(name, math.nan)
                if kind == "f8":
                    table[row][name] = math.nan if value is None else float(value)
                else:
                    table[row][name] = str(value)
        units = {name: RESULT_UNITS.get(name, "") for name in names}
        return table, units

    def write_csv(self, path) -> None:
        """Write :meth:`table` as CSV with units in the header."""
        from ..results import write_csv

        table, units = self.table()
        write_csv(path, table, units)


def sweep(base: StabilityCase, parameters: Mapping[str, Sequence], *, workers: int | None = None, client=None,
          progress: bool = True, label: str = "stability sweep") -> SweepResult:
    """Divergence pressure over the grid of all combinations of parameter values.

    Parameters
    ----------
    base : StabilityCase
        Values of the parameters that are not swept.
    parameters : mapping of str to sequence
        Field name of :class:`StabilityCase` -> values, e.g. ``{"mach": np.linspace(2, 4, 20)}``
        or ``{"stiffness_scale": [0.5, 1, 2], "thrust_n": [0, 9e4]}``.
    workers, client, progress, label
        See :func:`run_cases`.

    Returns
    -------
    SweepResult

    Examples
    --------
    >>> from flexvehicle.stability import StabilityCase, sweep
    >>> result = sweep(StabilityCase(methods=("quasi_static",)), {"mach": [3.0, 3.3]}, workers=1,
    ...                progress=False)
    >>> result.column("q_div_quasi_static").round(-4).tolist()
    [1460000.0, 1020000.0]
    """
    names = tuple(parameters)
    known = {f.name for f in fields(StabilityCase)}
    for name in names:
        if name not in known:
            raise InputError(f"sweep parameter {name!r} is not a StabilityCase field ({', '.join(sorted(known))})")
    value_lists = []
    for name in names:
        values = list(np.asarray(parameters[name]).tolist()) if not isinstance(parameters[name], (list, tuple)) \
            else list(parameters[name])
        if not values:
            raise InputError(f"sweep parameter {name!r} has no values")
        value_lists.append(values)
    cases = [replace(base, **dict(zip(names, combination))) for combination in itertools.product(*value_lists)]
    results = run_cases(cases, workers=workers, client=client, progress=progress, label=label)
    return SweepResult(names, cases, results)


def case_dict(case: StabilityCase) -> dict:
    """The case as a JSON-ready dict."""
    data = asdict(case)
    data["methods"] = list(case.methods)
    return data
