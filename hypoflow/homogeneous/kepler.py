"""The ideal loading of the ellipse, the homogeneous Kepler flow (docs/model.md §3, Eq. 1)."""

from __future__ import annotations

import numpy as np

from hypoflow.support.errors import check_range

__all__ = ["kepler_velocity", "kepler_velocity_gradient"]


def kepler_velocity_gradient(a_over_b: float, c: float = 1.0) -> np.ndarray:
    """``∇v`` of the Kepler flow ``v = c (−(a/b) x2, (b/a) x1)`` (Eq. 1).

    Its streamlines are the ellipses ``x1²/a² + x2²/b² = const``; ``D11 = D22 = 0`` and
    ``D12 = (c/2)(b/a − a/b)``, so for ``a > b`` the flow is a pure shear plus a spin.
    """
    ab = check_range("a_over_b", a_over_b, ge=1.0)
    return c * np.array([[0.0, -ab], [1.0 / ab, 0.0]])


def kepler_velocity(x: np.ndarray, a_over_b: float, c: float = 1.0) -> np.ndarray:
    """The Kepler field at points ``x`` of shape (..., 2 or 3): ``v = c (−(a/b) x2, (b/a) x1)``."""
    x = np.asarray(x)
    return np.einsum("ij,...j->...i", kepler_velocity_gradient(a_over_b, c), x[..., :2])
