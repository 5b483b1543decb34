"""Sand hypoplasticity of von Wolffersdorff (1996) with the compression law of Bauer (1996).

Model: docs/model.md §10, Eqs. (10.1)–(10.7).  Tension is positive, stresses in MPa, and the law
takes an :class:`~hypoflow.laws.algebra.Algebra` as the KHW law does (:mod:`hypoflow.laws.khw95`),
so that the one definition serves UFL forms and NumPy/complex-step evaluation.

The constants are the eight of Herle & Gudehus (1999): the critical friction angle φ_c, the
granular hardness h_s and exponent n of the compression law, the limit void ratios e_d0, e_c0,
e_i0 at zero pressure and the exponents α, β of the density factors.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import numpy as np

from hypoflow.laws.algebra import NUMPY, Algebra
from hypoflow.laws.base import strain_rate_norm
from hypoflow.support.errors import InputError

__all__ = ["VW96"]

#: added to tr T̂*² where it divides tr T̂*³ (Eq. 10.3): at an isotropic stress both vanish and so
#: does their ratio; 1e-30 is far below the round-off of any anisotropic state
_ISOTROPIC_GUARD = 1e-30


@dataclass(frozen=True)
class VW96:
    """The eight constants of docs/model.md §10 (h_s in MPa); the values of each sand are data in
    ``hypoflow/laws/materials/``, read by :func:`hypoflow.laws.load_law`."""

    law: ClassVar[str] = "vw96"
    domain: ClassVar[str] = "e_d(p) < e < e_i(p)"
    phi_c_deg: float
    h_s_mpa: float
    n: float
    e_d0: float
    e_c0: float
    e_i0: float
    alpha: float
    beta: float
    material: str = ""
    source: str = ""

    def __post_init__(self) -> None:
        if not self.barotropy_bracket > 0:
            raise InputError(
                f"material {self.material or 'of vw96'}: the constants make f_b negative (Eq. "
                "10.6: 3 + a² − a√3 ((e_i0 − e_d0)/(e_c0 − e_d0))^α = "
                f"{self.barotropy_bracket:.4g}, must be > 0): isotropic compression would lower "
                "the pressure",
                "material",
            )

    @property
    def barotropy_bracket(self) -> float:
        """``3 + a² − a √3 ((e_i0 − e_d0)/(e_c0 − e_d0))^α``, the bracket of Eq. (10.6); > 0 for
        the packaged sands (5.6–6.8), and f_b has its sign."""
        a = self.a
        return (
            3
            + a**2
            - a * math.sqrt(3) * ((self.e_i0 - self.e_d0) / (self.e_c0 - self.e_d0)) ** self.alpha
        )

    @property
    def a(self) -> float:
        """``a = √3 (3 − sin φ_c) / (2√2 sin φ_c)`` (Eq. 10.4)."""
        s = math.sin(math.radians(self.phi_c_deg))
        return math.sqrt(3) * (3 - s) / (2 * math.sqrt(2) * s)

    @property
    def critical_stress_ratio(self) -> float:
        """``M = 6 sin φ_c / (3 − sin φ_c)``: q/p at the critical state in triaxial compression."""
        s = math.sin(math.radians(self.phi_c_deg))
        return 6 * s / (3 - s)

    def limit_void_ratios(self, trace: Any, alg: Algebra) -> tuple[Any, Any, Any]:
        """``(e_d, e_c, e_i) = (e_d0, e_c0, e_i0) exp[−(−tr T / h_s)^n]`` (Bauer 1996; Eq. 10.5)."""
        factor = alg.exp(-((-trace / self.h_s_mpa) ** self.n))
        return self.e_d0 * factor, self.e_c0 * factor, self.e_i0 * factor

    def barotropy_factor(self, trace: Any, alg: Algebra) -> Any:
        """``f_b`` (Eq. 10.6): chosen so that isotropic compression from ``e_i`` stays on
        ``e_i(p)``.

        ``f_b = (h_s/n) (e_i0/e_c0)^β (1 + e_i)/e_i (−tr T/h_s)^(1−n)
        [3 + a² − a √3 ((e_i0 − e_d0)/(e_c0 − e_d0))^α]^(−1)``.
        """
        _, _, e_i = self.limit_void_ratios(trace, alg)
        return (
            self.h_s_mpa
            / self.n
            * (self.e_i0 / self.e_c0) ** self.beta
            * (1 + e_i)
            / e_i
            * (-trace / self.h_s_mpa) ** (1 - self.n)
            / self.barotropy_bracket
        )

    def objective_stress_rate(
        self, T: Any, e: Any, D: Any, alg: Algebra, delta: float = 0.0, norm: Any = None
    ) -> Any:
        """Jaumann stress rate of Eq. (10.1), 3×3:

        ``T° = f_b f_e / tr T̂² [F² D + a² T̂ tr(T̂ D) + f_d a F (T̂ + T̂*) ‖D‖]``, ``T̂ = T / tr
        T``, ``T̂* = T̂ − I/3``, ``f_e = (e_c/e)^β``, ``f_d = ((e − e_d)/(e_c − e_d))^α``.
        """
        eye = alg.identity()
        trace = alg.tr(T)
        T_hat = T / trace
        T_hat_dev = T_hat - eye / 3
        e_d, e_c, _ = self.limit_void_ratios(trace, alg)
        f_e = (e_c / e) ** self.beta
        f_d = ((e - e_d) / (e_c - e_d)) ** self.alpha
        F = self.stress_function(T_hat_dev, alg)
        a = self.a
        norm_D = strain_rate_norm(D, alg, delta) if norm is None else norm
        return (
            self.barotropy_factor(trace, alg)
            * f_e
            / alg.tr(alg.dot(T_hat, T_hat))
            * (
                F**2 * D
                + a**2 * alg.tr(alg.dot(T_hat, D)) * T_hat
                + f_d * a * F * (T_hat + T_hat_dev) * norm_D
            )
        )

    @staticmethod
    def stress_function(T_hat_dev: Any, alg: Algebra) -> Any:
        """``F`` of Eq. (10.3), the Matsuoka–Nakai critical surface in the deviatoric plane:

        ``F = √(tan²ψ/8 + (2 − tan²ψ)/(2 + √2 tanψ cos 3θ)) − tanψ/(2√2)``,
        ``tan ψ = √3 ‖T̂*‖``, ``cos 3θ = −√6 tr T̂*³ / (tr T̂*²)^(3/2)``.  Only the product
        ``tanψ cos 3θ = −√18 tr T̂*³ / tr T̂*²`` enters, which tends to 0 at an isotropic stress.
        """
        tr_dev2 = alg.tr(alg.dot(T_hat_dev, T_hat_dev))
        tan2_psi = 3 * tr_dev2
        tan_cos = (
            -math.sqrt(18)
            * alg.tr(alg.dot(alg.dot(T_hat_dev, T_hat_dev), T_hat_dev))
            / (tr_dev2 + _ISOTROPIC_GUARD)
        )
        return alg.sqrt(tan2_psi / 8 + (2 - tan2_psi) / (2 + math.sqrt(2) * tan_cos)) - alg.sqrt(
            tan2_psi
        ) / (2 * math.sqrt(2))

    def check_state(self, trace_mpa: float, void_ratio: float, name: str = "void_ratio") -> None:
        """The law is defined for ``e_d(p) < e < e_i(p)`` (``f_d`` is a power of ``e − e_d``)."""
        if not trace_mpa < 0:
            raise InputError(
                f"stress trace must be < 0 (compressive; got {trace_mpa * 1e3:g} kPa)", "sigma"
            )
        e_d, _, e_i = self.limit_void_ratios(trace_mpa, NUMPY)
        if not e_d < void_ratio < e_i:
            label = "void ratio" if name == "void_ratio" else name
            raise InputError(
                f"{label} must be in (e_d, e_i) = ({e_d:.4g}, {e_i:.4g}) at a mean stress of "
                f"{-trace_mpa / 3 * 1e3:g} kPa for {self.material or 'this sand'} (vw96; got "
                f"{void_ratio!r})",
                name,
            )

    def domain_margin(self, trace_mpa: Any, void_ratio: Any) -> Any:
        """``min(e − e_d, e_i − e)/(e_i − e_d)``: f_d is a power of ``e − e_d`` (Eq. 10.2), and
        ``e_i`` bounds every state that compression can reach (Eq. 10.5)."""
        e_d, _, e_i = self.limit_void_ratios(trace_mpa, NUMPY)
        return np.minimum(void_ratio - e_d, e_i - void_ratio) / (e_i - e_d)

    def domain_violation(self, trace_mpa: float, void_ratio: float) -> str:
        e_d, _, e_i = self.limit_void_ratios(trace_mpa, NUMPY)
        nearer = (
            f"e = {void_ratio:.4g} against e_i(p) = {e_i:.4g}"
            if e_i - void_ratio < void_ratio - e_d
            else f"e = {void_ratio:.4g} against e_d(p) = {e_d:.4g}"
        )
        return f"{nearer} at tr sigma = {trace_mpa * 1e3:.4g} kPa"

    def critical_void_ratio(self, trace_mpa: Any) -> Any:
        return self.limit_void_ratios(trace_mpa, NUMPY)[1]

    def stiffness_mpa(self, trace_mpa: float, void_ratio: float) -> float:
        """``3 f_b f_e``: at an isotropic stress ``tr T̂² = 1/3`` and ``F = 1``, so Eq. (10.1)'s
        term linear in D is ``3 f_b f_e D`` (twice a shear modulus)."""
        _, e_c, _ = self.limit_void_ratios(trace_mpa, NUMPY)
        return float(3 * self.barotropy_factor(trace_mpa, NUMPY) * (e_c / void_ratio) ** self.beta)

    def reference_void_ratio(self, trace_mpa: float) -> float:
        """``e_c(p)``: a sheared sand tends to its critical void ratio."""
        return float(self.critical_void_ratio(trace_mpa))

    def constants(self) -> dict[str, Any]:
        return {"law": self.law, **asdict(self)}
