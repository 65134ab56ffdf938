"""Shared pytest fixtures."""

from __future__ import annotations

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
