"""The media that fill the cylinder: what each contributes to the incremental problem.

A medium gives the in-plane stress increment of an increment gradient and extra scalar fields with
their equations: for the nonlocal hypoplastic medium the field λ that replaces ‖D‖, for the viscous
liquid its pressure with incompressibility.  The hypoplastic medium's out-of-plane strain Δε33 is
not an unknown: the plane-stress condition Δσ33 = 0 fixes it at every point in closed form
(docs/model.md §2), inside the forms.  The problem (:mod:`hypoflow.fe.problem`) is the same for
both.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import basix.ufl
import dolfinx
import ufl

from hypoflow.homogeneous.plane import (
    HomogeneousState,
    kinematics,
    plane_stress_margin,
    plane_stress_root,
    stress_increment,
)
from hypoflow.laws import Law, default_law, strain_rate_norm
from hypoflow.laws.algebra import UFL

__all__ = ["Hypoplastic", "Medium", "Viscous"]


class Medium(Protocol):
    name: str

    def extra_fields(self, mesh: dolfinx.mesh.Mesh) -> list[tuple[str, basix.ufl._ElementBase]]:
        """Names and elements of the medium's extra scalar unknowns, in order."""

    def stress(self, grad_du: Any, extras: Sequence[Any]) -> Any:
        """In-plane stress increment (2×2 UFL) for ``∇Δu`` and the extra unknowns."""

    def extra_residuals(
        self, grad_du: Any, extras: Sequence[Any], tests: Sequence[Any]
    ) -> list[Any]:
        """One integrand (over dx) per extra unknown, linear in its test function."""


def _in_plane(A: Any) -> Any:
    return ufl.as_matrix([[A[0, 0], A[0, 1]], [A[1, 0], A[1, 1]]])


@dataclass
class Hypoplastic:
    """A hypoplastic law of :mod:`hypoflow.laws` (KHW-1995 by default) about the state (σ, e),
    unchanged.

    ``sigma`` is the 3×3 initial stress and ``e`` the void ratio (UFL: Constants or Functions,
    MPa); ``delta`` regularises ‖D‖ (docs/model.md §1).  Δε33 is the closed-form root of
    ``Δσ33 = 0`` at each point where the forms evaluate the law (:meth:`d33`, docs/model.md §2), so
    σ33 keeps its value at every point of the state, to round-off.

    With an internal length ``length > 0`` (ℓ) the medium is the implicit-gradient nonlocal
    variant: in Eq. (3) ‖D‖ is replaced by a continuous field λ (P1, the extra unknown) with
    ``λ − ℓ² Δλ = √(tr D² + δ²)`` and zero flux on the boundary.  For a homogeneous field
    λ = ‖D‖, so homogeneous states and the Kepler patch test are unchanged; ``length = 0`` is
    exactly the local law (no λ at all).
    """

    sigma: Any
    e: Any
    delta: float
    length: float = 0.0
    law: Law = field(default_factory=default_law)
    name: str = "hypoplastic"

    @classmethod
    def from_state(
        cls, mesh: dolfinx.mesh.Mesh, state: HomogeneousState, delta: float, **kwargs: Any
    ) -> Hypoplastic:
        """The medium about a homogeneous state (e.g. the steady state), as mesh Constants."""
        return cls(
            dolfinx.fem.Constant(mesh, state.tensor()),
            dolfinx.fem.Constant(mesh, state.void_ratio),
            delta=delta,
            **kwargs,
        )

    @property
    def nonlocal_(self) -> bool:
        return self.length > 0

    def extra_fields(self, mesh):
        if self.nonlocal_:
            return [("nonlocal_norm", basix.ufl.element("Lagrange", mesh.basix_cell(), 1))]
        return []

    def norm_field(self, extras: Sequence[Any]) -> Any:
        """λ (nonlocal) or None (the local ‖D‖)."""
        return extras[0] if self.nonlocal_ else None

    def d33(self, grad_du: Any, extras: Sequence[Any]) -> Any:
        """Δε33 from ``Δσ33 = 0`` at the point (docs/model.md §2, Eqs. 2.1–2.2): with λ given the
        condition is linear, ``Δε33 = −(α + γλ)/β``; with the local ‖D‖ it is the closed-form
        root."""
        return plane_stress_root(
            self.sigma, self.e, grad_du, self.law, UFL, self.delta, self.norm_field(extras)
        )

    def plane_stress_margin(self) -> Any:
        """``1 − |γ|/|β|`` of the state (UFL): > 0 where Δσ33 = 0 has one root (docs/model.md
        §2)."""
        return plane_stress_margin(self.sigma, self.e, self.law, UFL)

    def increment(self, grad_du: Any, d33: Any, norm: Any = None) -> Any:
        """Full 3×3 ``Δσ`` of Eq. (7) for a given Δε33; ``norm`` replaces the local ‖D‖ when
        given."""
        return stress_increment(self.sigma, self.e, grad_du, d33, self.law, UFL, self.delta, norm)

    def full_increment(self, grad_du: Any, extras: Sequence[Any]) -> Any:
        """Full 3×3 ``Δσ`` for ``∇Δu`` and the extra unknowns ([] or [λ]), Δε33 condensed."""
        return self.increment(grad_du, self.d33(grad_du, extras), self.norm_field(extras))

    def local_norm(self, grad_du: Any, extras: Sequence[Any]) -> Any:
        """‖D‖ = √(tr D² + δ²) of the increment, D33 = Δε33 included."""
        D, _ = kinematics(grad_du, self.d33(grad_du, extras), UFL)
        return strain_rate_norm(D, UFL, self.delta)

    def stress(self, grad_du, extras):
        return _in_plane(self.full_increment(grad_du, extras))

    def extra_residuals(self, grad_du, extras, tests):
        if not self.nonlocal_:
            return []
        lam, q = extras[0], tests[0]
        return [
            (lam - self.local_norm(grad_du, extras)) * q
            + self.length**2 * ufl.inner(ufl.grad(lam), ufl.grad(q))
        ]


@dataclass
class Viscous:
    """Newtonian incompressible liquid, ``σ = −p I + 2η D`` with D read as a rate (Stokes).

    Taylor–Hood: P2 velocity increments and P1 pressure (the extra unknown).
    """

    eta: float = 1.0
    name: str = "viscous"

    def extra_fields(self, mesh):
        return [("pressure", basix.ufl.element("Lagrange", mesh.basix_cell(), 1))]

    def stress(self, grad_du, extras):
        return -extras[0] * ufl.Identity(2) + self.eta * (grad_du + grad_du.T)

    def extra_residuals(self, grad_du, extras, tests):
        return [-ufl.tr(grad_du) * tests[0]]
