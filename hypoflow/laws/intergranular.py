"""The intergranular strain of Niemunis & Herle (1997), generic over the laws of hypoflow.

A. Niemunis, I. Herle, "Hypoplastic model for cohesionless soils with elastic strain range",
*Mechanics of Cohesive-Frictional Materials* 2, 279–299, 1997.  Available in element tests only
(docs/element_tests.md, "Intergranular strain"; docs/model.md §10): the core problem does not
carry the state variable ``h``.

Both laws of hypoflow have the form ``T° = L(T, e) : D + N(T, e) ‖D‖`` (docs/model.md §1, §10).
The intergranular strain ``h`` (a symmetric strain tensor, tension positive like ``D``) adds a
small-strain memory to such a law.  With ``ρ = ‖h‖/R`` and ``ĥ = h/‖h‖`` (``ĥ = 0`` at ``h = 0``)
the stress rate is ``T° = M : D`` (equations (IG.1)–(IG.3) of docs/element_tests.md)::

    ĥ:D > 0:  M:D = [ρ^χ m_T + (1 − ρ^χ) m_R] L:D + ρ^χ (1 − m_T) (L:ĥ)(ĥ:D) + ρ^χ N (ĥ:D)
    ĥ:D ≤ 0:  M:D = [ρ^χ m_T + (1 − ρ^χ) m_R] L:D + ρ^χ (m_R − m_T) (L:ĥ)(ĥ:D)

and ``h`` evolves by its Jaumann rate ``h° = ḣ − W h + h W`` (IG.4)::

    ĥ:D > 0:  h° = (I − ĥ⊗ĥ ρ^β_r) : D = D − ρ^β_r (ĥ:D) ĥ
    ĥ:D ≤ 0:  h° = D

``L:X`` and ``N`` are read off the base law's one definition: ``L:X`` is its rate with ``‖D‖``
replaced by 0, ``N`` its rate for ``D = 0`` with ``‖D‖`` replaced by 1.  The branch is chosen on
the real part of ``ĥ:D``, and ``‖h‖ = √(tr h²)`` (no abs, no conjugate), so that the complex
step differentiates the response within a branch exactly.  NumPy only (the branch is a Python
``if``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hypoflow.laws.algebra import Algebra
from hypoflow.laws.base import Law

__all__ = ["CONSTANTS", "Intergranular"]

#: the five constants, in the order of the material files' [intergranular] table
CONSTANTS = ("R", "m_R", "m_T", "beta_r", "chi")


@dataclass(frozen=True)
class Intergranular:
    """A base law of the form ``L:D + N‖D‖`` with the intergranular strain of Niemunis & Herle
    (1997): the elastic range ``R`` (a strain), the stiffness multipliers ``m_R`` (after a
    reversal, and at ``h = 0``) and ``m_T`` (after a 90° turn), and the exponents ``β_r`` (of the
    evolution) and ``χ`` (of the interpolation).  The values of each sand are data in the
    ``[intergranular]`` table of ``hypoflow/laws/materials/``, read by
    :func:`hypoflow.laws.load_intergranular`."""

    law: Law
    R: float
    m_R: float
    m_T: float
    beta_r: float
    chi: float

    def magnitude(self, h: Any, alg: Algebra) -> tuple[Any, Any]:
        """``(ρ, ĥ)``: ``ρ = √(tr h²)/R`` and ``ĥ = h/√(tr h²)``, both 0 at ``h = 0``."""
        norm_squared = alg.tr(alg.dot(h, h))
        if np.real(norm_squared) == 0:
            return 0.0 * norm_squared, 0 * h
        norm = alg.sqrt(norm_squared)
        return norm / self.R, h / norm

    def objective_stress_rate(self, T: Any, e: Any, h: Any, D: Any, alg: Algebra) -> Any:
        """``T° = M(T, e, h) : D`` (IG.1)–(IG.3), 3×3 (MPa); ``L`` and ``N`` from the base law."""
        rho, h_hat = self.magnitude(h, alg)
        rho_chi = rho**self.chi
        L_D = self.law.objective_stress_rate(T, e, D, alg, norm=0.0)
        L_h = self.law.objective_stress_rate(T, e, h_hat, alg, norm=0.0)
        h_D = alg.tr(alg.dot(h_hat, D))
        rate = (rho_chi * self.m_T + (1 - rho_chi) * self.m_R) * L_D
        if np.real(h_D) > 0:
            N = self.law.objective_stress_rate(T, e, 0 * alg.identity(), alg, norm=1.0)
            return rate + rho_chi * ((1 - self.m_T) * L_h + N) * h_D
        return rate + rho_chi * (self.m_R - self.m_T) * L_h * h_D

    def intergranular_strain_rate(self, h: Any, D: Any, alg: Algebra) -> Any:
        """The Jaumann rate ``h°`` (IG.4): ``D − ρ^β_r (ĥ:D) ĥ`` while loading (``ĥ:D > 0``), which
        keeps ``‖h‖ ≤ R`` (``d‖h‖/dt = (1 − ρ^β_r) ĥ:D``), and ``D`` otherwise."""
        rho, h_hat = self.magnitude(h, alg)
        h_D = alg.tr(alg.dot(h_hat, D))
        if np.real(h_D) > 0:
            return D - rho**self.beta_r * h_D * h_hat
        return D

    def intergranular_strain_increment(self, h: Any, D: Any, W: Any, alg: Algebra) -> Any:
        """``ḣ = h° + W h − h W``: the rate in the fixed frame, ``h`` carried by the spin as the
        stress is (:func:`hypoflow.laws.incremental_stress`)."""
        return self.intergranular_strain_rate(h, D, alg) + alg.dot(W, h) - alg.dot(h, W)

    def at(self, h: Any) -> _AtIntergranularStrain:
        """The response at a fixed ``h`` with the base law's signature ``(T, e, D, alg)``, for
        :func:`hypoflow.laws.incremental_stress` and the complex-step tangent in ``D``."""
        return _AtIntergranularStrain(self, h)

    def mobilised(self, direction: np.ndarray) -> np.ndarray:
        """``h = R X/‖X‖``: fully mobilised (``ρ = 1``) along the strain direction ``X``, the state
        that a long monotonic stretching along ``X`` leaves."""
        return self.R * direction / math.sqrt(float(np.trace(direction @ direction)))

    def constants(self) -> dict[str, float]:
        return {name: getattr(self, name) for name in CONSTANTS}


@dataclass(frozen=True)
class _AtIntergranularStrain:
    """:class:`Intergranular` at one ``h``: an ``objective_stress_rate(T, e, D, alg)``."""

    intergranular: Intergranular
    h: Any

    def objective_stress_rate(
        self, T: Any, e: Any, D: Any, alg: Algebra, delta: float = 0.0, norm: Any = None
    ) -> Any:
        # the response is piecewise linear in D, not L:D + N‖D‖: there is no ‖D‖ to regularise
        # or to replace
        if delta != 0.0 or norm is not None:
            raise ValueError(
                "the intergranular strain response has no ‖D‖ term: delta and norm do not apply"
            )
        return self.intergranular.objective_stress_rate(T, e, self.h, D, alg)
