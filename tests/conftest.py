"""Shared pytest fixtures."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from fmu_support import FmuProvider

#: Where this session's processes keep compiled bytecode: the workers, and every Python the
#: tests start (CLI runs, fmpy hosts, the FMUs' interpreters) through the inherited environment.
BYTECODE_CACHE = Path(__file__).resolve().parent.parent / ".pytest_cache" / "pycache"


def _cache_bytecode() -> None:
    """Let the tests' Pythons cache bytecode, outside the source tree.

    Some environments set ``PYTHONDONTWRITEBYTECODE=1`` (the machines this project is developed on do): then every
    Python the tests start (about 300) compiles the project's modules again, 0.1 s each, and
    pytest rewrites the test modules in every worker at every run. With the variable removed and
    ``PYTHONPYCACHEPREFIX`` set, the bytecode goes to ``.pytest_cache/pycache`` (ignored by git),
    not into ``__pycache__`` folders beside the sources (nor into an FMU's resources: the build
    leaves those out anyway). An explicit ``PYTHONPYCACHEPREFIX`` is kept."""
    os.environ.pop("PYTHONDONTWRITEBYTECODE", None)
    os.environ.setdefault("PYTHONPYCACHEPREFIX", str(BYTECODE_CACHE))
    sys.dont_write_bytecode = False
    sys.pycache_prefix = os.environ["PYTHONPYCACHEPREFIX"]


_cache_bytecode()


def _one_blas_thread_per_worker() -> None:
    """Run the BLAS of every worker and of every process it starts on one thread.

    ``-n auto`` already puts one worker on each core; OpenBLAS's own threads on top of that (two
    per process on 2 cores) spin against the other worker and made the dense linear algebra
    (GANAM fits of 1e5 points, the stability Jacobians) cost several times its single-thread CPU.
    The modal analysis runs on one thread anyway (``flexvehicle.structure.one_blas_thread``), so
    no result depends on this. A value already set is kept."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


_one_blas_thread_per_worker()


@pytest.fixture(scope="session")
def fmu_provider(tmp_path_factory) -> FmuProvider:
    """Built FMUs: ``build/*.fmu`` when up to date with the sources, else built once per session."""
    return FmuProvider(tmp_path_factory.mktemp("fmus"))


@pytest.fixture(scope="session")
def thrust_atmosphere_fmu(fmu_provider) -> str:
    """Path of an up-to-date ThrustAtmosphere.fmu."""
    return str(fmu_provider.path("ThrustAtmosphere"))


@pytest.fixture(scope="session")
def standalone_provider(fmu_provider, tmp_path_factory):
    """Up-to-date standalone (C runtime) FMUs: tests/standalone_support.StandaloneProvider."""
    from standalone_support import StandaloneProvider

    return StandaloneProvider(fmu_provider, tmp_path_factory.mktemp("standalone"))


#: Environment variables that set the BLAS and OpenMP thread counts (and one malloc setting)
#: of every process started afterwards.
_THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MALLOC_TRIM_THRESHOLD_")


@pytest.fixture(autouse=True)
def _restore_the_thread_environment():
    """Dask's ``LocalCluster`` sets ``OMP_NUM_THREADS=1`` (and MKL's, OpenBLAS's) in this process's
    environment and leaves them set: every subprocess started later (an FMU in fmpy, a C host)
    then runs single-threaded BLAS, whose rounding in the modal eigensolver differs from this
    process's in the 9th digit, and the FMU-against-model tests fail. Serially those tests ran
    before the Dask test; under pytest-xdist a file may run after it in the same worker. So the
    variables are put back after every test."""
    saved = {name: os.environ.get(name) for name in _THREAD_VARIABLES}
    yield
    for name, value in saved.items():
        if value is None:
            os.environ.pop(name, None)
        else:
            os.environ[name] = value


@pytest.fixture(scope="session")
def shared_results(tmp_path_factory):
    """Results computed once per test session and shared by the pytest-xdist workers:
    tests/shared_results.SharedResults in the session's temporary folder (the workers' common
    parent folder under xdist, this session's own folder without it)."""
    from shared_results import SharedResults

    base = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        base = base.parent          # .../pytest-N, shared by popen-gw0, popen-gw1, ... of this session
    return SharedResults(base / "shared-results")


#: The test files that cost most, slowest first (wall seconds of each file in a whole run on 2
#: cores, measured 2026-12-20; remeasure with ``pytest --durations=0`` when they change much). The
#: workers of ``-n auto --dist loadfile --no-loadscope-reorder`` take files in collection order,
#: so with the slow files first the last files handed out are short ones and both workers finish
#: within a second or two of each other; a file not listed keeps its place after these.
SLOWEST_FIRST = (
    "test_native_host.py", "test_docs.py", "test_cli_hardening.py", "test_standalone_fmu.py",
    "test_cli_ase.py", "test_fmu_variable_mass.py", "test_example_fmpy.py", "test_simulate.py",
    "test_cli_cosim.py", "test_new_user.py", "test_build.py", "test_runtime_vehicle.py",
    "test_cosim_closed_loop.py", "test_cli_stability.py", "test_untrusted_input.py",
    "test_native_libcosim.py", "test_montecarlo.py", "test_runtime_variable_mass.py",
    "test_runtime_parts.py", "test_fmu_vehicle.py", "test_cosim.py", "test_stability_time_domain.py",
    "test_cli_simulate_closed_loop.py", "test_fmu_wind.py", "test_hostile_input.py",
    "test_standalone_equality.py",
)


def pytest_collection_modifyitems(session, config, items):
    """Put the files of :data:`SLOWEST_FIRST` first, in that order (a stable sort: the tests
    within a file, and the other files, keep their order)."""
    rank = {name: position for position, name in enumerate(SLOWEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
