"""What every constitutive law shares: the kinematic pieces and the frame the rates live in.

A law (:mod:`hypoflow.laws.khw95`, :mod:`hypoflow.laws.vw96`) is a frozen dataclass of its constants
with one method that matters, ``objective_stress_rate(T, e, D, alg, delta, norm)``: the Jaumann rate
of the Cauchy stress.  Everything else that hypoflow computes about a law, the stress increment in
the fixed frame, the plane reduction, the tangent, the acoustic tensor and the steady state, is
built here and in :mod:`hypoflow.homogeneous.plane` and :mod:`hypoflow.homogeneous.steady` from that
one method, for either :class:`~hypoflow.laws.algebra.Algebra` (docs/model.md §1, §10).

Both laws are of the form ``T° = L(T, e) : D + N(T, e) ‖D‖``: linear in ``D`` apart from one
term proportional to ``‖D‖``.  The plane-stress condensation (docs/model.md §2) relies on that,
and ``norm`` replaces ``‖D‖`` there (the nonlocal medium passes its field λ).
"""

from __future__ import annotations

from typing import Any, ClassVar, Protocol

from hypoflow.laws.algebra import Algebra

__all__ = [
    "Law",
    "StressRate",
    "deviator",
    "incremental_stress",
    "strain_rate_norm",
    "strain_rate_norm_squared",
    "void_ratio_rate",
]


class StressRate(Protocol):
    """What the frame of the rates needs of a response (Eq. 3): a law, or a law seen through
    the intergranular strain at one state of it (:mod:`hypoflow.laws.intergranular`)."""

    def objective_stress_rate(
        self, T: Any, e: Any, D: Any, alg: Algebra, delta: float = 0.0, norm: Any = None
    ) -> Any:
        """Jaumann stress rate ``T° = H(T, e; D)`` (3×3, MPa); ``norm`` replaces ``‖D‖`` when
        given."""


class Law(StressRate, Protocol):
    """The common signature of the laws (docs/model.md §10)."""

    law: ClassVar[str]  # "khw95", "vw96"
    domain: ClassVar[str]  # the law's domain in words, for messages
    material: str  # the name of the parameter set (a packaged name, or the path of the user's file)

    def check_state(self, trace_mpa: float, void_ratio: float, name: str = "void_ratio") -> None:
        """Raise :class:`~hypoflow.support.errors.InputError` (naming the parameter ``name``)
        outside the law's domain."""

    def domain_margin(self, trace_mpa: Any, void_ratio: Any) -> Any:
        """A dimensionless number > 0 inside the law's domain, ≤ 0 (or NaN) outside (NumPy
        arrays)."""

    def domain_violation(self, trace_mpa: float, void_ratio: float) -> str:
        """In words, where a state stands against the domain (e.g. ``e = 0.9582 against e_i(p) =
        0.9572``)."""

    def critical_void_ratio(self, trace_mpa: Any) -> Any:
        """``e_c(tr T)`` for a law with a critical state (NumPy), else None."""

    def stiffness_mpa(self, trace_mpa: float, void_ratio: float) -> float:
        """The modulus of the term linear in D at an isotropic state of trace ``trace_mpa``
        (MPa)."""

    def reference_void_ratio(self, trace_mpa: float) -> float:
        """A void ratio inside the domain at ``trace_mpa``, where searches for steady states
        start."""

    def constants(self) -> dict[str, Any]:
        """The parameter set as data: law, material, source and the constants."""


def deviator(T: Any, alg: Algebra) -> Any:
    """``T* = T − (tr T / 3) I``."""
    return T - alg.tr(T) / 3 * alg.identity()


def strain_rate_norm_squared(D: Any, alg: Algebra, delta: float = 0.0) -> Any:
    """``‖D‖² = tr D² + δ²`` (docs/model.md §1)."""
    return alg.tr(alg.dot(D, D)) + delta**2


def strain_rate_norm(D: Any, alg: Algebra, delta: float = 0.0) -> Any:
    """``‖D‖ = √(tr D² + δ²)``: the regularised norm of docs/model.md §1 (``δ = 0``: exact)."""
    return alg.sqrt(strain_rate_norm_squared(D, alg, delta))


def incremental_stress(
    T: Any,
    e: Any,
    D: Any,
    W: Any,
    law: StressRate,
    alg: Algebra,
    delta: float = 0.0,
    norm: Any = None,
) -> Any:
    """Stress increment in the fixed frame, ``Δσ = H(σ, e; D) + W σ − σ W`` (Eqs. 3, 7).

    ``D`` and ``W`` are the symmetric and skew parts of the increment gradient (3×3), read as
    increments per load step: ``Ṫ = T° + W T − T W`` is the Jaumann rate solved for ``Ṫ``.
    """
    return law.objective_stress_rate(T, e, D, alg, delta, norm) + alg.dot(W, T) - alg.dot(T, W)


def void_ratio_rate(e: Any, D: Any, alg: Algebra) -> Any:
    """``ė = (1 + e) tr D`` (Eq. 4): incompressible grains; as an increment, ``Δe = (1 + e) tr
    D``."""
    return (1 + e) * alg.tr(D)
