"""The media that fill the cylinder: what each contributes to the incremental problem.

A medium gives the in-plane stress increment of an increment gradient and one extra scalar
field with its equation: the hypoplastic medium's out-of-plane strain Δε33 with the plane-stress
condition Δσ33 = 0 (spec §2), the viscous liquid's pressure with incompressibility.  The
problem (:mod:`hypoflow.problem`) is the same for both.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import basix.ufl
import dolfinx
import ufl

from hypoflow.algebra import UFL
from hypoflow.model import HypoplasticParameters
from hypoflow.plane import HomogeneousState, stress_increment

__all__ = ["Hypoplastic", "Medium", "Viscous"]


class Medium(Protocol):
    name: str

    def extra_element(self, mesh: dolfinx.mesh.Mesh) -> basix.ufl._ElementBase:
        """Element of the extra scalar unknown."""

    def stress(self, grad_du: Any, extra: Any) -> Any:
        """In-plane stress increment (2×2 UFL) for ``∇Δu`` and the extra unknown."""

    def extra_residual(self, grad_du: Any, extra: Any) -> Any:
        """The scalar expression the extra equation sets to zero (tested with a scalar q)."""


def _in_plane(A: Any) -> Any:
    return ufl.as_matrix([[A[0, 0], A[0, 1]], [A[1, 0], A[1, 1]]])


@dataclass
class Hypoplastic:
    """The hypoplastic law of :mod:`hypoflow.model` about the state (σ, e), unchanged.

    ``sigma`` is the 3×3 initial stress and ``e`` the void ratio (UFL: Constants or Functions,
    MPa); ``delta`` regularises ‖D‖ (spec §1).  The extra unknown Δε33 lives in DG1, the space
    of the strains of P2 displacements, and is fixed by ``Δσ33 = 0`` tested with DG1 (the
    condition holds in the L² sense per cell, pointwise for the P1 part).
    """

    sigma: Any
    e: Any
    delta: float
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

    def extra_element(self, mesh):
        return basix.ufl.element("DG", mesh.basix_cell(), 1)

    def increment(self, grad_du: Any, d33: Any) -> Any:
        """Full 3×3 ``Δσ`` of Eq. (7)."""
        return stress_increment(self.sigma, self.e, grad_du, d33, self.params, UFL, self.delta)

    def stress(self, grad_du, extra):
        return _in_plane(self.increment(grad_du, extra))

    def extra_residual(self, grad_du, extra):
        return self.increment(grad_du, extra)[2, 2]


@dataclass
class Viscous:
    """Newtonian incompressible liquid, ``σ = −p I + 2η D`` with D read as a rate (Stokes).

    Taylor–Hood: P2 velocity increments and P1 pressure (the extra unknown).
    """

    eta: float = 1.0
    name: str = "viscous"

    def extra_element(self, mesh):
        return basix.ufl.element("Lagrange", mesh.basix_cell(), 1)

    def stress(self, grad_du, extra):
        return -extra * ufl.Identity(2) + self.eta * (grad_du + grad_du.T)

    def extra_residual(self, grad_du, extra):
        return -ufl.tr(grad_du)
