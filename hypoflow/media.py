"""The media that fill the cylinder: what each contributes to the incremental problem.

A medium gives the in-plane stress increment of an increment gradient and extra scalar fields
with their equations: the hypoplastic medium's out-of-plane strain Δε33 with the plane-stress
condition Δσ33 = 0 (docs/model.md §2), and, when nonlocal, the field λ that replaces ‖D‖; the viscous
liquid's pressure with incompressibility.  The
problem (:mod:`hypoflow.problem`) is the same for both.
"""

from __future__ import annotations

from dataclasses import dataclass
from collections.abc import Sequence
from typing import Any, Protocol

import basix.ufl
import dolfinx
import ufl

from hypoflow.algebra import UFL
from hypoflow.model import HypoplasticParameters, strain_rate_norm
from hypoflow.plane import HomogeneousState, kinematics, stress_increment

__all__ = ["Hypoplastic", "Medium", "Viscous"]


class Medium(Protocol):
    name: str

    def extra_fields(self, mesh: dolfinx.mesh.Mesh) -> list[tuple[str, basix.ufl._ElementBase]]:
        """Names and elements of the medium's extra scalar unknowns, in order."""

    def stress(self, grad_du: Any, extras: Sequence[Any]) -> Any:
        """In-plane stress increment (2×2 UFL) for ``∇Δu`` and the extra unknowns."""

    def extra_residuals(self, grad_du: Any, extras: Sequence[Any], tests: Sequence[Any]) -> list[Any]:
        """One integrand (over dx) per extra unknown, linear in its test function."""


def _in_plane(A: Any) -> Any:
    return ufl.as_matrix([[A[0, 0], A[0, 1]], [A[1, 0], A[1, 1]]])


@dataclass
class Hypoplastic:
    """The hypoplastic law of :mod:`hypoflow.model` about the state (σ, e), unchanged.

    ``sigma`` is the 3×3 initial stress and ``e`` the void ratio (UFL: Constants or Functions,
    MPa); ``delta`` regularises ‖D‖ (docs/model.md §1).  The extra unknown Δε33 lives in DG1, the space
    of the strains of P2 displacements, and is fixed by ``Δσ33 = 0`` tested with DG1 (the
    condition holds in the L² sense per cell, pointwise for the P1 part).

    With an internal length ``length > 0`` (ℓ) the medium is the implicit-gradient nonlocal
    variant: in Eq. (3) ‖D‖ is replaced by a continuous field λ (P1, a second extra unknown) with
    ``λ − ℓ² Δλ = √(tr D² + δ²)`` and zero flux on the boundary.  For a homogeneous field
    λ = ‖D‖, so homogeneous states and the Kepler patch test are unchanged; ``length = 0`` is
    exactly the local law (no λ at all).
    """

    sigma: Any
    e: Any
    delta: float
    length: float = 0.0
    params: HypoplasticParameters = HypoplasticParameters()
    name: str = "hypoplastic"

    @classmethod
    def from_state(
        cls, mesh: dolfinx.mesh.Mesh, state: HomogeneousState, delta: float, **kwargs: Any
    ) -> "Hypoplastic":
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
        fields = [("deps33", basix.ufl.element("DG", mesh.basix_cell(), 1))]
        if self.nonlocal_:
            fields.append(("nonlocal_norm", basix.ufl.element("Lagrange", mesh.basix_cell(), 1)))
        return fields

    def increment(self, grad_du: Any, d33: Any, norm: Any = None) -> Any:
        """Full 3×3 ``Δσ`` of Eq. (7); ``norm`` replaces the local ‖D‖ when given."""
        return stress_increment(self.sigma, self.e, grad_du, d33, self.params, UFL, self.delta, norm)

    def full_increment(self, grad_du: Any, extras: Sequence[Any]) -> Any:
        """Full 3×3 ``Δσ`` for ``∇Δu`` and the extra unknowns ([Δε33] or [Δε33, λ])."""
        return self.increment(grad_du, extras[0], extras[1] if self.nonlocal_ else None)

    def local_norm(self, grad_du: Any, d33: Any) -> Any:
        D, _ = kinematics(grad_du, d33, UFL)
        return strain_rate_norm(D, UFL, self.delta)

    def stress(self, grad_du, extras):
        return _in_plane(self.full_increment(grad_du, extras))

    def extra_residuals(self, grad_du, extras, tests):
        residuals = [self.full_increment(grad_du, extras)[2, 2] * tests[0]]
        if self.nonlocal_:
            lam, q = extras[1], tests[1]
            residuals.append(
                (lam - self.local_norm(grad_du, extras[0])) * q
                + self.length**2 * ufl.inner(ufl.grad(lam), ufl.grad(q))
            )
        return residuals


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
