"""Shared pytest fixtures."""

from __future__ import annotations

import os

import pytest

from fmu_support import FmuProvider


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
