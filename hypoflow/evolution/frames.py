"""Where the state of Eq. (13) lives between steps: the two frames of the load-step driver.

``paper``
    Eq. (13) literally: the domain and its points stay fixed, ``σ(x) ← σ(x) + Δσ(x)``.  The
    convective part ``Δu·∇σ`` of the material update is dropped, as in the paper.
``lagrangian``
    The mesh moves with the material by Δu after each step (updated Lagrangian), so the
    quadrature points that carry σ and e are material points and the Jaumann increment of
    Eq. (3) is applied where it belongs.  Boundary nodes are put back on their curves (radially
    onto the ellipse and onto the core's circle): the boundary condition keeps boundary material
    on the boundary, and the linear increment ``d τ`` (or ``ω (−x2, x1)``) would move it off by
    O(d²) per step, which would inflate the domain step by step.

The two frames agree for homogeneous states (no gradient to convect); they differ by the
convection of the state's gradients, which is what the driver reports.
"""

from __future__ import annotations

from typing import Literal

import basix
import dolfinx
import numpy as np
import ufl

from hypoflow.fe.geometry import CORE, OUTER, EllipseWithCore
from hypoflow.fe.problem import QUADRATURE_DEGREE
from hypoflow.support.errors import HypoflowError

__all__ = ["FRAMES", "Frame", "MeshFoldedError", "MeshMotion"]

Frame = Literal["paper", "lagrangian"]
FRAMES: tuple[str, ...] = ("paper", "lagrangian")


class MeshFoldedError(HypoflowError):
    """A cell of the moving mesh turned inside out."""


class MeshMotion:
    """Moves the mesh geometry by a P2 field of ``V`` (the mesh is P2 too: nodes coincide)."""

    def __init__(
        self,
        mesh: dolfinx.mesh.Mesh,
        V: dolfinx.fem.FunctionSpace,
        facet_tags: dolfinx.mesh.MeshTags,
        geometry: EllipseWithCore,
    ) -> None:
        if mesh.geometry.cmap.degree != V.element.basix_element.degree:
            raise ValueError("the mesh and the displacement space must have the same degree")
        self.mesh, self.V, self.geometry = mesh, V, geometry
        # the two dofmaps share the element layout cell by cell, so matching them cell by cell
        # maps every geometry node (owned or ghost) to its displacement block
        self._block_of_node = np.empty(mesh.geometry.x.shape[0], dtype=np.int64)
        self._block_of_node[mesh.geometry.dofmap.ravel()] = V.dofmap.list.ravel()
        fdim = mesh.topology.dim - 1
        mesh.topology.create_connectivity(fdim, mesh.topology.dim)
        node_of_block = np.empty(
            V.dofmap.index_map.size_local + V.dofmap.index_map.num_ghosts, dtype=np.int64
        )
        node_of_block[V.dofmap.list.ravel()] = mesh.geometry.dofmap.ravel()
        self._outer = node_of_block[
            dolfinx.fem.locate_dofs_topological(V, fdim, facet_tags.find(OUTER))
        ]
        self._core = (
            node_of_block[dolfinx.fem.locate_dofs_topological(V, fdim, facet_tags.find(CORE))]
            if geometry.r_over_b is not None
            else np.empty(0, dtype=np.int64)
        )
        reference, _ = basix.make_quadrature(basix.CellType.triangle, QUADRATURE_DEGREE)
        self._jacobian = dolfinx.fem.Expression(ufl.JacobianDeterminant(mesh), reference)
        self._midpoint = dolfinx.fem.Expression(
            ufl.SpatialCoordinate(mesh), np.array([[1 / 3, 1 / 3]])
        )

    def move(self, du: dolfinx.fem.Function) -> None:
        """x ← x + Δu at every node, boundary nodes back on their curves; then check that no
        cell folded (collective; raises :class:`MeshFoldedError`)."""
        x = self.mesh.geometry.x
        x[:, :2] += du.x.array.reshape(-1, 2)[self._block_of_node]
        g = self.geometry
        outer = x[self._outer, :2]
        outer /= np.sqrt((outer[:, 0] / g.a) ** 2 + (outer[:, 1] / g.b) ** 2)[:, None]
        x[self._outer, :2] = outer
        if self._core.size:
            core = x[self._core, :2]
            x[self._core, :2] = core * (g.r / np.hypot(core[:, 0], core[:, 1]))[:, None]
        self._check_orientation()

    def _check_orientation(self) -> None:
        mesh = self.mesh
        cells = np.arange(mesh.topology.index_map(mesh.topology.dim).size_local, dtype=np.int32)
        detJ = self._jacobian.eval(mesh, cells).reshape(len(cells), -1).min(axis=1)
        folded = np.flatnonzero(detJ <= 0)
        where = (
            self._midpoint.eval(mesh, cells[folded[:1]]).reshape(-1, 2)
            if folded.size
            else np.empty((0, 2))
        )
        reports = [r for r in mesh.comm.allgather((int(folded.size), where.tolist())) if r[0]]
        if reports:
            count = sum(r[0] for r in reports)
            x1, x2 = reports[0][1][0]
            raise MeshFoldedError(
                f"lagrangian frame: {count} cell(s) of the moving mesh folded, e.g. at (x1, x2) = "
                f"({x1:.3f}, {x2:.3f}); use the paper frame or fewer steps"
            )

    def positions(self, into: dolfinx.fem.Function) -> dolfinx.fem.Function:
        """The node coordinates as a function of ``V`` (for checkpoints)."""
        into.x.array.reshape(-1, 2)[self._block_of_node] = self.mesh.geometry.x[:, :2]
        return into

    def set_positions(self, positions: dolfinx.fem.Function) -> None:
        """Put the nodes where ``positions`` says (restart): the exact stored coordinates."""
        self.mesh.geometry.x[:, :2] = positions.x.array.reshape(-1, 2)[self._block_of_node]
