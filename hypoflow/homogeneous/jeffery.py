"""Jeffery's law: a rigid ellipse turning in a homogeneous linear flow of a viscous liquid
(Jeffery 1922; docs/model.md §13, Eq. 13.1).

A rigid ellipse of aspect R (long / short semi-axis) in the unbounded linear flow ``v = L x``
turns at

    dφ/dt = ω_f + (R² − 1)/(R² + 1) (D12 cos 2φ − ½ (D11 − D22) sin 2φ)      (13.1)

with φ the long axis's angle from x1, ``D`` the symmetric part of ``L`` and
``ω_f = (L21 − L12)/2`` the flow's own rotation rate; for R = 1 the disc turns with the flow.
The exact check of a small core in the Kepler flow of the liquid, and the orbit φ(t) of a run.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

from hypoflow.support.errors import check_range

__all__ = ["jeffery_orbit", "jeffery_rate"]


def jeffery_rate(phi: float | np.ndarray, aspect: float, L: np.ndarray) -> float | np.ndarray:
    """dφ/dt of Eq. (13.1), in the units of ``L`` (per step, for the step's ``L``)."""
    check_range("core_aspect", aspect, ge=1.0)
    D = 0.5 * (L + L.T)
    spin = 0.5 * (L[1, 0] - L[0, 1])
    shape = (aspect**2 - 1) / (aspect**2 + 1)
    return spin + shape * (D[0, 1] * np.cos(2 * phi) - 0.5 * (D[0, 0] - D[1, 1]) * np.sin(2 * phi))


def jeffery_orbit(phi0: float, aspect: float, L: np.ndarray, times: np.ndarray) -> np.ndarray:
    """φ(t) of Eq. (13.1) from φ(0) = ``phi0`` at ``times`` (radians, unwrapped), to 1e-12."""
    times = np.asarray(times, dtype=float)
    solution = solve_ivp(
        lambda _, y: [jeffery_rate(y[0], aspect, L)],
        (0.0, float(times.max(initial=0.0))),
        [float(phi0)],
        t_eval=times,
        rtol=1e-12,
        atol=1e-14 * max(1.0, abs(phi0) + 2 * math.pi),
        method="DOP853",
    )
    return solution.y[0]
