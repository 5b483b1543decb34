"""Small numerical tools for homogeneous states: complex-step derivatives."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["complex_step_jacobian"]

_STEP = 1e-30  # complex step: no subtraction, so the derivative is exact to round-off


def complex_step_jacobian(
    f: Callable[[np.ndarray], np.ndarray], x: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Value and Jacobian ``∂f_i/∂x_j`` of a real-analytic ``f`` at real ``x``.

    ``f`` must accept complex input and must not use ``abs``, ``conj`` or comparisons on it.
    """
    x = np.asarray(x, dtype=float)
    value = np.real(f(x.astype(complex)))
    jac = np.empty(value.shape + x.shape)
    for j in range(x.size):
        xj = x.astype(complex)
        xj.flat[j] += 1j * _STEP
        jac[(...,) + np.unravel_index(j, x.shape)] = np.imag(f(xj)) / _STEP
    return value, jac
