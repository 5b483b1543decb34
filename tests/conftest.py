"""Shared fixtures: the default constants and states used by several tests."""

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
