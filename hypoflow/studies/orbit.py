"""The orbit of an elliptic core in the liquid against Jeffery's law (docs/model.md §13,
Eq. 13.1): a run in the core frame, step by step, beside Eq. (13.1) integrated as an ODE."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hypoflow.evolution.driver import LoadStepDriver
from hypoflow.fe.case import CaseParameters
from hypoflow.homogeneous.jeffery import jeffery_orbit
from hypoflow.homogeneous.kepler import kepler_velocity_gradient
from hypoflow.support.errors import InputError

__all__ = ["Orbit", "liquid_orbit"]


@dataclass(frozen=True)
class Orbit:
    """φ after each step (radians, from the start) of the run and of Eq. (13.1)."""

    phi: np.ndarray
    exact: np.ndarray
    dofs: int

    @property
    def largest_deviation(self) -> float:
        return float(np.abs(self.phi - self.exact).max())

    @property
    def end_deviation(self) -> float:
        return float(self.phi[-1] - self.exact[-1])


def liquid_orbit(p: CaseParameters, cycles: float = 1.0) -> Orbit:
    """Run ``p`` (the liquid under the Kepler loading, one elliptic core at the centre) for
    ``cycles`` loading cycles in the core frame (collective), beside Eq. (13.1) with the step's
    ``L`` of one step, from the same start."""
    if p.medium != "viscous" or p.loading != "kepler" or p.cores is not None or p.mesh:
        raise InputError(
            "the Jeffery orbit is the liquid's (medium viscous) under the Kepler loading, with "
            "the single centred core",
            "medium",
        )
    mesh, _, facets = p.build_mesh()
    driver = LoadStepDriver(p, mesh, facets, "core")
    try:
        steps = math.ceil(cycles * driver.problem.cycle_steps - 1e-9)
        phi = [math.radians(p.core_angle_deg)]
        phi += [math.radians(driver.step().core_angle_deg) for _ in range(steps)]
        dofs = driver.problem.dofs
    finally:
        driver.destroy()
    L = kepler_velocity_gradient(p.a_over_b, p.d / p.geometry().b)
    exact = jeffery_orbit(phi[0], p.core_aspect, L, np.arange(steps + 1.0))
    return Orbit(np.array(phi), exact, dofs)
