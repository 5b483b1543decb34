"""Small numerical tools for homogeneous states: complex-step derivatives and scalar Newton."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["complex_step_jacobian", "scalar_newton"]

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


def scalar_newton(
    f: Callable[[complex], complex], x0: float, *, tol: float, max_iter: int = 50
) -> float:
    """Root of a real-analytic scalar ``f`` by Newton with complex-step derivatives.

    Converged when the update is below ``tol``; raises ``ArithmeticError`` otherwise.
    """
    x = float(x0)
    for _ in range(max_iter):
        fx = f(x + 1j * _STEP)
        dfdx = np.imag(fx) / _STEP
        if not np.isfinite(dfdx) or dfdx == 0.0:
            break
        dx = -np.real(fx) / dfdx
        x += dx
        if abs(dx) <= tol:
            return x
    raise ArithmeticError(f"scalar Newton did not converge from x0 = {x0!r}")
