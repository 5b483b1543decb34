"""Shared fixtures: the default constants and states used by several tests; the ``slow`` marker
on every test that starts ``mpirun``."""

from __future__ import annotations

import numpy as np
import pytest

from hypoflow.homogeneous.plane import HomogeneousState
from hypoflow.laws import KHW95, default_law


@pytest.fixture(scope="session")
def params() -> KHW95:
    return default_law()


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20021106)


@pytest.fixture(scope="session")
def anisotropic_state() -> HomogeneousState:
    """An admissible, anisotropic stress state (MPa) that is not steady: exercises every term."""
    return HomogeneousState(-0.031, -0.018, -0.007, -0.022, 0.68)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    # a test under mpirun starts the stack anew on two ranks (the demos' took 11-40 s, the serial
    # = parallel checks about 20 s), so every mpi test is slow without repeating the marker
    for item in items:
        if item.get_closest_marker("mpi"):
            item.add_marker(pytest.mark.slow)
