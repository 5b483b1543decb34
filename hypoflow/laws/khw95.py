"""The hypoplastic law with internal variables (Kolymbas, Herle & von Wolffersdorff 1995).

Model: ``docs/model.md`` §1, Eqs. (3)–(5) of Lavrikov (2002).  Tension is positive, stresses
are in MPa, and the law takes an :class:`~hypoflow.laws.algebra.Algebra` so that the one definition
serves UFL forms and NumPy evaluation alike.

Decisions on the printed equations (docs/model.md §1):

* the first term of Eq. (3) is ``C1 tr(T+S) D`` (the printed text lacks the ``D``);
* ``p0`` is used as −0.729 MPa (printed 0.729) so that ``p/p0 > 0`` for compressive ``p = tr T``;
* ``‖D‖`` is regularised as ``√(tr D² + δ²)``; ``δ = 0`` is the law exactly as printed.  With
  ``δ = 0`` the law is positively homogeneous of degree one in ``D`` (rate independence).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

from hypoflow.laws.algebra import NUMPY, Algebra
from hypoflow.laws.base import deviator, strain_rate_norm
from hypoflow.support.errors import InputError

__all__ = ["KHW95"]


@dataclass(frozen=True)
class KHW95:
    """Constants of Eqs. (3)–(5); stresses in MPa (docs/model.md §1 table).  The values are data:
    ``hypoflow/laws/materials/lavrikov2002.toml``, read by :func:`hypoflow.laws.load_law`."""

    law: ClassVar[str] = "khw95"
    domain: ClassVar[str] = "tr(sigma + S) < 0"
    C1: float
    C2: float
    C3: float
    C4: float
    C5: float
    C6: float
    pr_mpa: float
    p0_mpa: float
    s0_mpa: float
    alpha: float
    beta: float
    er: float
    e0: float
    material: str = "lavrikov2002"
    source: str = ""

    @property
    def k_mpa(self) -> float:
        """``k = −s0 / [(pr/p0)^β ln((1+er)/(1+e0))]`` (Eq. 5): makes ``s(pr, er) = 0``."""
        return -self.s0_mpa / (
            (self.pr_mpa / self.p0_mpa) ** self.beta * math.log((1 + self.er) / (1 + self.e0))
        )

    def back_stress(self, p: Any, e: Any, alg: Algebra) -> Any:
        """Scalar back stress ``s(p, e)`` of Eq. (5); ``S = s I``.

        ``s = [s0 + k (p/p0)^β ln((1+e)/(1+e0))] (p/p0)^α``, ``p = tr T`` (MPa, negative).
        """
        ratio = p / self.p0_mpa
        return (
            self.s0_mpa + self.k_mpa * ratio**self.beta * alg.ln((1 + e) / (1 + self.e0))
        ) * ratio**self.alpha

    def trace_with_back_stress(self, trace: Any, e: Any, alg: Algebra) -> Any:
        """``tr(T + S) = tr T + 3 s``: the law divides by it (Eq. 3), so it must be negative."""
        return trace + 3 * self.back_stress(trace, e, alg)

    def objective_stress_rate(
        self, T: Any, e: Any, D: Any, alg: Algebra, delta: float = 0.0, norm: Any = None
    ) -> Any:
        """Jaumann stress rate ``T° = H(T, e; D)`` of Eq. (3), 3×3.

        ``T° = C1 tr(T+S) D + C2 [tr((T+S) D) / tr(T+S)] (T+S)
        + [(C3 T² + C4 T*²) / tr T + (C5 T³ + C6 T*³) / tr T²] ‖D‖``.
        """
        eye = alg.identity()
        trT = alg.tr(T)
        TS = T + self.back_stress(trT, e, alg) * eye
        trTS = alg.tr(TS)
        Td = deviator(T, alg)
        T2 = alg.dot(T, T)
        Td2 = alg.dot(Td, Td)
        nonlinear = (self.C3 * T2 + self.C4 * Td2) / trT + (
            self.C5 * alg.dot(T2, T) + self.C6 * alg.dot(Td2, Td)
        ) / alg.tr(T2)
        return (
            self.C1 * trTS * D
            + self.C2 * alg.tr(alg.dot(TS, D)) / trTS * TS
            + nonlinear * (strain_rate_norm(D, alg, delta) if norm is None else norm)
        )

    def check_state(self, trace_mpa: float, void_ratio: float, name: str = "void_ratio") -> None:
        """The law divides by ``tr(T + S)``: it is defined only where that is negative."""
        label = "void ratio" if name == "void_ratio" else name
        if not void_ratio > 0:
            raise InputError(f"{label} must be > 0 (got {void_ratio!r})", name)
        tr_ts = self.trace_with_back_stress(trace_mpa, void_ratio, NUMPY)
        if not tr_ts < 0:
            raise InputError(
                f"{label} {void_ratio:g} is too loose for a stress of trace {trace_mpa * 1e3:g} "
                f"kPa: the law needs tr(σ + S) < 0, with its back stress S (got {tr_ts * 1e3:+g} "
                "kPa)",
                name,
            )

    def domain_margin(self, trace_mpa: Any, void_ratio: Any) -> Any:
        """``−tr(T + S)/|tr T|``: the law divides by ``tr(T + S)`` (Eq. 3)."""
        return -self.trace_with_back_stress(trace_mpa, void_ratio, NUMPY) / abs(trace_mpa)

    def domain_violation(self, trace_mpa: float, void_ratio: float) -> str:
        tr_ts = self.trace_with_back_stress(trace_mpa, void_ratio, NUMPY)
        return (
            f"tr(sigma + S) = {tr_ts * 1e3:+.4g} kPa at e = {void_ratio:.4g}, tr sigma = "
            f"{trace_mpa * 1e3:.4g} kPa"
        )

    def critical_void_ratio(self, trace_mpa: Any) -> None:
        """None: the KHW law has no critical state (its void ratio is not bounded)."""
        return None

    def stiffness_mpa(self, trace_mpa: float, void_ratio: float) -> float:
        """``|C1 tr σ|``: the modulus of the term linear in D (twice a shear modulus); the back
        stress is left out (|3s| is about 1e-3 of |tr σ| at the steady state of the study)."""
        return abs(self.C1 * trace_mpa)

    def reference_void_ratio(self, trace_mpa: float) -> float:
        """0.7, between the two reference void ratios of Eq. (5) (e0 = 0.54, er = 0.73)."""
        return 0.7

    def constants(self) -> dict[str, Any]:
        return {"law": self.law, **asdict(self)}
