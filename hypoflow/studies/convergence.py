"""Convergence under refinement: observed order and Richardson extrapolation from three meshes."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

__all__ = ["Extrapolation", "extrapolated_fields", "newton_orders", "richardson"]


@dataclass(frozen=True)
class Extrapolation:
    order: float  # observed p in k(h) = k∞ + C h^p
    value: float  # k∞
    error: float  # |k∞ − k(finest)|, the error estimate of the finest mesh


def richardson(h: list[float], k: list[float]) -> Extrapolation:
    """Fit ``k = k∞ + C h^p`` through three (h, k), h decreasing, not necessarily in constant ratio.

    Needs monotone convergence (the two differences of one sign, the second smaller); raises
    ``ValueError`` otherwise, since then no order can be claimed.
    """
    (h1, h2, h3), (k1, k2, k3) = h, k
    d12, d23 = k1 - k2, k2 - k3
    if d12 == 0 or d23 == 0 or np.sign(d12) != np.sign(d23) or abs(d23) >= abs(d12):
        raise ValueError(f"not in the asymptotic range: differences {d12:.3e}, {d23:.3e}")
    ratio = d12 / d23

    def mismatch(p: float) -> float:
        return (h1**p - h2**p) / (h2**p - h3**p) - ratio

    p = brentq(mismatch, 1e-3, 20.0)
    value = k3 - d23 / ((h2 / h3) ** p - 1)
    return Extrapolation(order=p, value=value, error=abs(value - k3))


def extrapolated_fields(runs: list[dict], key: str = "reduction_coefficient") -> dict:
    """The study record's fields for the last three runs that did not fail (``"failed"`` not in
    them; rows with ``h`` and ``key``): ``order``, ``k_extrapolated``, ``k_error``, or
    ``extrapolation`` saying why none can be claimed; empty with fewer than three runs."""
    good = [r for r in runs if "failed" not in r][-3:]
    if len(good) < 3:
        return {}
    try:
        ex = richardson([r["h"] for r in good], [r[key] for r in good])
    except ValueError as exc:
        return {"extrapolation": str(exc)}
    return {"order": ex.order, "k_extrapolated": ex.value, "k_error": ex.error}


def newton_orders(residuals: list[float], floor: float = 1e-15) -> list[float]:
    """Observed local orders ``log(r_{i+1}/r_i) / log(r_i/r_{i-1})`` of a residual history,
    over the residuals (relative to the first) that are above the round-off ``floor``."""
    r = [x / residuals[0] for x in residuals]
    orders = []
    for a, b, c in zip(r, r[1:], r[2:], strict=False):
        if c > floor and b < a and c < b:
            orders.append(math.log(c / b) / math.log(b / a))
    return orders
