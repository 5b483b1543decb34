"""Where the state of Eq. (13) lives between steps: the frames of the load-step driver.

``paper``
    Eq. (13) literally: the domain and its points stay fixed, ``σ(x) ← σ(x) + Δσ(x)``.  The
    convective part ``Δu·∇σ`` of the material update is dropped, as in the paper.
``lagrangian``
    The mesh moves with the material by Δu after each step (updated Lagrangian), so the
    quadrature points that carry σ and e are material points and the Jaumann increment of
    Eq. (3) is applied where it belongs.  Outer boundary nodes are put back on their curve
    (radially onto the ellipse, to the nearest point of a user's curve), and a core's nodes move
    with the core's exact rigid motion, the rotation by ω about its centre and its translation
    (docs/model.md §13): the boundary condition keeps boundary material on the boundary, and
    the linear increments ``d τ`` and ``ω (−x2, x1)`` would move it off by O(d²) per step, which
    would inflate the domain step by step.  The cores' geometry moves with them, so an elliptic
    core turns and cores translate.

``core``
    The mesh follows the cores (docs/model.md §13): within a zone around each core its nodes turn
    with the core and move with it, the turn falling logarithmically to rest at the zone's edge,
    and the rest of the mesh (the outer boundary with it) stays where it is.  Each node's place
    is a function of its place at the start and the cores' present placement, so nothing
    accumulates from step to step; edges off the boundary stay straight.  The state stays at the
    mesh's points, as in the paper frame (the convection relative to the mesh is dropped).  A
    disc's turn changes no geometry, so its mesh does not turn (for a single disc the core frame
    is the paper frame); a medium without a state (the liquid) turns the mesh by an ellipse's
    angle modulo 180°, so that the zone is never twisted by more than a quarter turn.

The paper and Lagrangian frames agree for homogeneous states (no gradient to convect); they
differ by the convection of the state's gradients, which is what the driver reports.
"""

from __future__ import annotations

import math
from typing import Literal

import basix
import dolfinx
import numpy as np
import ufl
from mpi4py import MPI

from hypoflow.fe.geometry import OUTER, core_tag
from hypoflow.fe.problem import QUADRATURE_DEGREE
from hypoflow.support.errors import HypoflowError, InputError

__all__ = ["FRAMES", "CoreFollowingMotion", "Frame", "MeshFoldedError", "MeshMotion"]

Frame = Literal["paper", "lagrangian", "core"]
FRAMES: tuple[str, ...] = ("paper", "lagrangian", "core")
#: the zone of the core frame around a core reaches out to this fraction of the distance to the
#: outer boundary, and to half the distance to the next core
ZONE_REACH = 0.9


class MeshFoldedError(HypoflowError):
    """A cell of the moving mesh turned inside out."""


class MeshMotion:
    """Moves the mesh geometry by a P2 field of ``V`` (the mesh is P2 too: nodes coincide)."""

    def __init__(
        self,
        mesh: dolfinx.mesh.Mesh,
        V: dolfinx.fem.FunctionSpace,
        facet_tags: dolfinx.mesh.MeshTags,
        geometry,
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
        self._cores = [
            node_of_block[
                dolfinx.fem.locate_dofs_topological(V, fdim, facet_tags.find(core_tag(i)))
            ]
            for i in range(len(geometry.core_centres()))
        ]
        reference, _ = basix.make_quadrature(basix.CellType.triangle, QUADRATURE_DEGREE)
        self._jacobian = dolfinx.fem.Expression(ufl.JacobianDeterminant(mesh), reference)
        self._midpoint = dolfinx.fem.Expression(
            ufl.SpatialCoordinate(mesh), np.array([[1 / 3, 1 / 3]])
        )

    def move(
        self, du: dolfinx.fem.Function, cores: list[tuple[np.ndarray, float, np.ndarray]]
    ) -> None:
        """x ← x + Δu at every node, outer nodes back on their curve, each core's nodes moved by
        its rigid motion ``(centre, ω, translation)`` exactly; then check that no cell folded
        (collective; raises :class:`MeshFoldedError`)."""
        x = self.mesh.geometry.x
        before = [x[nodes, :2].copy() for nodes in self._cores]
        x[:, :2] += du.x.array.reshape(-1, 2)[self._block_of_node]
        x[self._outer, :2] = self.geometry.project_outer(x[self._outer, :2])
        for nodes, old, (centre, omega, shift) in zip(self._cores, before, cores, strict=True):
            c, s = np.cos(omega), np.sin(omega)
            arm = old - centre
            x[nodes, 0] = centre[0] + shift[0] + c * arm[:, 0] - s * arm[:, 1]
            x[nodes, 1] = centre[1] + shift[1] + s * arm[:, 0] + c * arm[:, 1]
        self.check_orientation()

    def check_orientation(
        self, frame: str = "lagrangian", advice: str = "use the paper frame or fewer steps"
    ) -> None:
        """:class:`MeshFoldedError` if a cell of the moved mesh turned inside out (collective),
        naming the ``frame`` and what to do."""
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
                f"{frame} frame: {count} cell(s) of the moving mesh folded, e.g. at (x1, x2) = "
                f"({x1:.3f}, {x2:.3f}); {advice}"
            )

    def positions(self, into: dolfinx.fem.Function) -> dolfinx.fem.Function:
        """The node coordinates as a function of ``V`` (for checkpoints)."""
        into.x.array.reshape(-1, 2)[self._block_of_node] = self.mesh.geometry.x[:, :2]
        return into

    def set_positions(self, positions: dolfinx.fem.Function) -> None:
        """Put the nodes where ``positions`` says (restart): the exact stored coordinates."""
        self.mesh.geometry.x[:, :2] = positions.x.array.reshape(-1, 2)[self._block_of_node]


class CoreFollowingMotion:
    """The ``core`` frame: the mesh follows the cores (module docstring, docs/model.md §13).

    A node at ``X`` at the start, within the zone of core i (centre ``C`` at the start, the
    core's own nodes within ``inner``, the zone out to ``outer``), goes to
    ``C + s (c − C) + R(s θ) (X − C)`` with ``s = ln(outer/ρ) / ln(outer/inner)`` (1 up to
    ``inner``, 0 from ``outer``; ρ = |X − C|), ``c`` the core's present centre and θ its turn
    since the start (wrapped by ``periods_deg``, the core's symmetry, for a medium without a
    state).  The logarithm spreads the turn evenly: the zone is sheared by θ / ln(outer/inner)
    everywhere, where a linear fall would shear its outer part by up to θ outer/(outer − inner)."""

    def __init__(
        self,
        mesh: dolfinx.mesh.Mesh,
        geometry,
        angles_deg: list[float],
        periods_deg: list[float | None],
        lagrangian: MeshMotion,
    ) -> None:
        self.mesh, self._nodes = mesh, lagrangian
        self.start = mesh.geometry.x[:, :2].copy()
        self.centres = [np.array(c, dtype=float) for c in geometry.core_centres()]
        self.angles_deg = list(angles_deg)
        self.periods_deg = list(periods_deg)
        self.zones = self._zones(geometry)
        self._midpoints = self._interior_midpoints()

    def _interior_midpoints(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(midpoint, end, end) nodes of the edges off the boundary: kept half way between their
        ends, so that cells the map bends stay straight-sided (an affine cell integrates the
        liquid's ∫ div exactly, which keeps the constant pressure a null vector to round-off).
        dolfinx's P2 triangle: nodes 3, 4, 5 on the edges (1, 2), (0, 2), (0, 1)."""
        nodes = self.mesh.geometry.dofmap
        ends = ((1, 2), (0, 2), (0, 1))
        mid = np.concatenate([nodes[:, 3 + e] for e in range(3)])
        first = np.concatenate([nodes[:, a] for a, _ in ends])
        second = np.concatenate([nodes[:, b] for _, b in ends])
        boundary = np.zeros(self.start.shape[0], dtype=bool)
        boundary[self._nodes._outer] = True
        for core in self._nodes._cores:
            boundary[core] = True
        keep = ~boundary[mid]
        mid, index = np.unique(mid[keep], return_index=True)
        return mid, first[keep][index], second[keep][index]

    def _zones(self, geometry) -> list[tuple[float, float]]:
        """(inner, outer) radius of each core's zone: the core's farthest node, and
        :data:`ZONE_REACH` of the way to the outer boundary, at most half way to the next core
        (collective)."""
        x, comm = self.start, self.mesh.comm
        outer = np.asarray(geometry.project_outer(x[self._nodes._outer]))
        zones = []
        for i, (c, nodes) in enumerate(zip(self.centres, self._nodes._cores, strict=True)):
            inner = comm.allreduce(float(np.max(np.hypot(*(x[nodes] - c).T), initial=0.0)), MPI.MAX)
            wall = np.hypot(*(outer - c).T) if outer.size else np.array([np.inf])
            reach = ZONE_REACH * comm.allreduce(float(np.min(wall, initial=np.inf)), MPI.MIN)
            for j, other in enumerate(self.centres):
                if j != i:
                    reach = min(reach, 0.5 * float(np.hypot(*(other - c))))
            if not reach > inner * (1 + 1e-9):
                raise InputError(
                    f"frame 'core': core {i + 1} has no room around it for the mesh to follow it "
                    f"(its zone would reach {reach:.3g} from its centre, the core {inner:.3g}); "
                    "use the lagrangian frame",
                    "frame",
                )
            zones.append((inner * (1 + 1e-9), reach))
        return zones

    def place(self, centres: list[np.ndarray], angles_deg: list[float]) -> None:
        """Put the nodes where the cores' present ``centres`` and ``angles_deg`` say; then check
        that no cell folded (collective; raises :class:`MeshFoldedError`)."""
        x = self.mesh.geometry.x
        x[:, :2] = self.start
        for (inner, outer), start, c, start_angle, angle, period in zip(
            self.zones,
            self.centres,
            centres,
            self.angles_deg,
            angles_deg,
            self.periods_deg,
            strict=True,
        ):
            theta = math.radians(angle - start_angle)
            if period is not None:
                turn = math.radians(period)
                theta = theta - turn * round(theta / turn) if turn else 0.0
            arm = self.start - start
            rho = np.maximum(np.hypot(arm[:, 0], arm[:, 1]), inner)
            s = np.clip(np.log(outer / rho) / np.log(outer / inner), 0.0, 1.0)
            near = s > 0
            cos, sin = np.cos(s[near] * theta), np.sin(s[near] * theta)
            shift = s[near, None] * (np.asarray(c) - start)[None, :]
            x[near, 0] = start[0] + shift[:, 0] + cos * arm[near, 0] - sin * arm[near, 1]
            x[near, 1] = start[1] + shift[:, 1] + sin * arm[near, 0] + cos * arm[near, 1]
        mid, first, second = self._midpoints
        x[mid, :2] = 0.5 * (x[first, :2] + x[second, :2])
        self._nodes.check_orientation(
            "core",
            "the cores have turned or moved further than the mesh made at the start can follow "
            "(a translation of the order of the zone around a core); use the lagrangian frame or "
            "fewer steps",
        )
