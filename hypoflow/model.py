"""The hypoplastic law with internal variables (Kolymbas, Herle & von Wolffersdorff 1995).

Model: ``docs/model.md`` §1, Eqs. (3)–(5) of Lavrikov (2002).  Tension is positive, stresses
are in MPa, and every function here takes an :class:`~hypoflow.algebra.Algebra` so that the one
definition serves UFL forms and NumPy evaluation alike.

Decisions on the printed equations (docs/model.md §1):

* the first term of Eq. (3) is ``C1 tr(T+S) D`` (the printed text lacks the ``D``);
* ``p0`` is used as −0.729 MPa (printed 0.729) so that ``p/p0 > 0`` for compressive ``p = tr T``;
* ``‖D‖`` is regularised as ``√(tr D² + δ²)``; ``δ = 0`` is the law exactly as printed.  With
  ``δ = 0`` the law is positively homogeneous of degree one in ``D`` (rate independence).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from hypoflow.algebra import Algebra

__all__ = [
    "HypoplasticParameters",
    "back_stress",
    "deviator",
    "incremental_stress",
    "objective_stress_rate",
    "strain_rate_norm",
    "strain_rate_norm_squared",
    "void_ratio_rate",
]


@dataclass(frozen=True)
class HypoplasticParameters:
    """Constants of Eqs. (3)–(5); stresses in MPa (docs/model.md §1 table)."""

    C1: float = -103.01
    C2: float = -197.61
    C3: float = 37.24
    C4: float = 1572.92
    C5: float = -394.69
    C6: float = -1265.66
    pr_mpa: float = -0.5
    p0_mpa: float = -0.729
    s0_mpa: float = -0.149
    alpha: float = 0.6
    beta: float = 0.1
    er: float = 0.73
    e0: float = 0.54

    @property
    def k_mpa(self) -> float:
        """``k = −s0 / [(pr/p0)^β ln((1+er)/(1+e0))]`` (Eq. 5): makes ``s(pr, er) = 0``."""
        return -self.s0_mpa / (
            (self.pr_mpa / self.p0_mpa) ** self.beta * math.log((1 + self.er) / (1 + self.e0))
        )


def back_stress(p: Any, e: Any, params: HypoplasticParameters, alg: Algebra) -> Any:
    """Scalar back stress ``s(p, e)`` of Eq. (5); ``S = s I``.

    ``s = [s0 + k (p/p0)^β ln((1+e)/(1+e0))] (p/p0)^α``, ``p = tr T`` (MPa, negative).
    """
    ratio = p / params.p0_mpa
    return (
        params.s0_mpa + params.k_mpa * ratio**params.beta * alg.ln((1 + e) / (1 + params.e0))
    ) * ratio**params.alpha


def deviator(T: Any, alg: Algebra) -> Any:
    """``T* = T − (tr T / 3) I``."""
    return T - alg.tr(T) / 3 * alg.identity()


def strain_rate_norm_squared(D: Any, alg: Algebra, delta: float = 0.0) -> Any:
    """``‖D‖² = tr D² + δ²`` (docs/model.md §1)."""
    return alg.tr(alg.dot(D, D)) + delta**2


def strain_rate_norm(D: Any, alg: Algebra, delta: float = 0.0) -> Any:
    """``‖D‖ = √(tr D² + δ²)``: the regularised norm of docs/model.md §1 (``δ = 0``: exact)."""
    return alg.sqrt(strain_rate_norm_squared(D, alg, delta))


def objective_stress_rate(
    T: Any,
    e: Any,
    D: Any,
    params: HypoplasticParameters,
    alg: Algebra,
    delta: float = 0.0,
    norm: Any = None,
) -> Any:
    """Jaumann stress rate ``T° = H(T, e; D)`` of Eq. (3), 3×3.

    ``T° = C1 tr(T+S) D + C2 [tr((T+S) D) / tr(T+S)] (T+S)
    + [(C3 T² + C4 T*²) / tr T + (C5 T³ + C6 T*³) / tr T²] ‖D‖``.

    ``norm`` replaces ``‖D‖`` when given (the nonlocal medium passes its field λ there); by
    default it is :func:`strain_rate_norm` of ``D``.
    """
    I = alg.identity()
    trT = alg.tr(T)
    TS = T + back_stress(trT, e, params, alg) * I
    trTS = alg.tr(TS)
    Td = deviator(T, alg)
    T2 = alg.dot(T, T)
    Td2 = alg.dot(Td, Td)
    nonlinear = (params.C3 * T2 + params.C4 * Td2) / trT + (
        params.C5 * alg.dot(T2, T) + params.C6 * alg.dot(Td2, Td)
    ) / alg.tr(T2)
    return (
        params.C1 * trTS * D
        + params.C2 * alg.tr(alg.dot(TS, D)) / trTS * TS
        + nonlinear * (strain_rate_norm(D, alg, delta) if norm is None else norm)
    )


def incremental_stress(
    T: Any,
    e: Any,
    D: Any,
    W: Any,
    params: HypoplasticParameters,
    alg: Algebra,
    delta: float = 0.0,
    norm: Any = None,
) -> Any:
    """Stress increment in the fixed frame, ``Δσ = H(σ, e; D) + W σ − σ W`` (Eqs. 3, 7).

    ``D`` and ``W`` are the symmetric and skew parts of the increment gradient (3×3), read as
    increments per load step: ``Ṫ = T° + W T − T W`` is the Jaumann rate solved for ``Ṫ``.
    """
    return objective_stress_rate(T, e, D, params, alg, delta, norm) + alg.dot(W, T) - alg.dot(T, W)


def void_ratio_rate(e: Any, D: Any, alg: Algebra) -> Any:
    """``ė = (1 + e) tr D`` (Eq. 4); as an increment, ``Δe = (1 + e) tr D``."""
    return (1 + e) * alg.tr(D)
