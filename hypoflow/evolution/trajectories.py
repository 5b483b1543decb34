"""Material points carried by the steady increment field (docs/model.md §6): directional mass
transfer.

As the paper does, the increment Δu of a solved load step is taken as the steady flow, one load step
per integration step: ``x_{n+1} = x_n + Δu(x_n)`` (explicit Euler, the paper's), or the classical
RK4 on ``dx/dn = Δu(x)``.  The field is given per unit of the loading parameter, ``U = Δu / d``, so
the step size d is a parameter of the integration (Δu is linear in d for the liquid, and homogeneous
of degree 1 for the rate-independent law with δ ∝ d).

Points are distributed: each rank integrates the points in its own cells.  They are located once
per evaluation for the whole array (bounding-box collisions, then colliding cells) and the field is
evaluated in one ``Function.eval`` call; a point that leaves the rank's cells is handed to its new
owner with ``dolfinx.cpp.geometry.determine_point_ownership``.  Boundaries:

- a point that steps into the core becomes part of it and then turns rigidly with it, by ω per step;
- a point that steps out through the ellipse is put back on it (the boundary condition keeps
  boundary material on the boundary; Euler's chord leaves it by O(d²) per step): counted;
- a point that ends up nowhere (neither) is *lost*: frozen, counted and reported, never dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import dolfinx
import dolfinx.cpp.geometry
import dolfinx.geometry
import numpy as np

from hypoflow.fe.geometry import EllipseWithCore
from hypoflow.support.errors import InputError

__all__ = [
    "INTEGRATORS",
    "Integrator",
    "PointCounts",
    "Tracers",
    "TrajectoryResult",
    "major_semi_axis_points",
]

#: how far outside the P2 mesh a point on the exact ellipse or circle may be (the P2 geometry's
#: deviation from the curves is below 1e-4 b for h <= 0.2 b)
BOUNDARY_TOLERANCE = 1e-3

Integrator = Literal["euler", "rk4"]
INTEGRATORS: tuple[str, ...] = ("euler", "rk4")


def major_semi_axis_points(geometry: EllipseWithCore, count: int) -> np.ndarray:
    """``count`` points evenly on the major semi-axis x1 ∈ [r, a], x2 = 0 (docs/model.md §6), ends
    included."""
    # the core's edge on the x1 axis: r for the disc, the elliptic core's radius along x1
    start = -float(geometry.cores[0].distance(np.zeros((2, 1)))[0]) if geometry.cores else 0.0
    x = np.zeros((count, 2))
    x[:, 0] = np.linspace(start, geometry.a, count)
    return x


@dataclass
class PointCounts:
    """What happened at the boundaries, over all ranks (since the start)."""

    captured_by_core: int = 0
    put_back_on_boundary: int = 0  # step-events, not points
    lost: int = 0


@dataclass
class _Owned:
    """This rank's points."""

    ids: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int64))
    x: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))
    cells: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=np.int32))
    on_core: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=bool))
    lost: np.ndarray = field(default_factory=lambda: np.empty(0, dtype=bool))

    def take(self, keep: np.ndarray) -> _Owned:
        return _Owned(
            self.ids[keep], self.x[keep], self.cells[keep], self.on_core[keep], self.lost[keep]
        )

    @staticmethod
    def join(parts: list[_Owned]) -> _Owned:
        return _Owned(
            *(
                np.concatenate([getattr(p, f) for p in parts])
                for f in ("ids", "x", "cells", "on_core", "lost")
            )
        )


class Tracers:
    """Points moved by ``d · unit_field`` per step (collective: every rank calls every method).

    ``unit_field`` is Δu/d (P2); ``omega_per_unit_d`` the core's rotation per step divided by d;
    ``points`` (N×2) the initial positions, the same on every rank.
    """

    def __init__(
        self,
        unit_field: dolfinx.fem.Function,
        geometry: EllipseWithCore,
        points: np.ndarray,
        d: float,
        omega_per_unit_d: float = 0.0,
        integrator: Integrator = "euler",
    ) -> None:
        if integrator not in INTEGRATORS:
            raise InputError(
                f"integrator must be one of {', '.join(INTEGRATORS)} (got {integrator!r})"
            )
        if not d > 0:
            raise InputError(f"d must be in (0, inf) (got {d})")
        self.field, self.geometry, self.integrator = unit_field, geometry, integrator
        self.d, self.omega = d, omega_per_unit_d * d
        self.mesh = unit_field.function_space.mesh
        self.comm = self.mesh.comm
        tdim = self.mesh.topology.dim
        self._n_owned_cells = self.mesh.topology.index_map(tdim).size_local
        n_local = self._n_owned_cells + self.mesh.topology.index_map(tdim).num_ghosts
        self._tree = dolfinx.geometry.bb_tree(self.mesh, tdim, np.arange(n_local, dtype=np.int32))
        self._midpoints = dolfinx.geometry.create_midpoint_tree(
            self.mesh, tdim, np.arange(n_local, dtype=np.int32)
        )
        self.count = len(points)
        self.steps = 0
        self.core_angle = 0.0
        self.counts = PointCounts()
        points = np.asarray(points, dtype=float).reshape(-1, 2)
        share = np.array_split(np.arange(self.count), self.comm.size)[self.comm.rank]
        self._own, unfound = self._distribute(
            _Owned(
                share,
                points[share],
                np.full(len(share), -1, np.int32),
                np.zeros(len(share), bool),
                np.zeros(len(share), bool),
            )
        )
        self._settle_unfound(unfound)

    # -- locating
    @staticmethod
    def _xyz(x: np.ndarray) -> np.ndarray:
        return np.hstack([x, np.zeros((len(x), 1))])

    def _most_inside(
        self, x: np.ndarray, offsets: np.ndarray, links: np.ndarray, which: np.ndarray
    ) -> np.ndarray:
        """For the points ``which``, the one of their listed cells with the largest least
        barycentric coordinate (of its vertices' triangle): the cell that contains the point, or
        the nearest when none does.  Vectorised over all pairs."""
        counts = offsets[which + 1] - offsets[which]
        starts = np.cumsum(counts) - counts
        pairs = np.arange(counts.sum())
        group = np.repeat(np.arange(len(which)), counts)
        candidates = links[np.repeat(offsets[which], counts) + pairs - np.repeat(starts, counts)]
        vertices = self.mesh.geometry.x[self.mesh.geometry.dofmap[candidates, :3], :2]  # (m, 3, 2)
        e1, e2 = vertices[:, 1] - vertices[:, 0], vertices[:, 2] - vertices[:, 0]
        rel = x[which][group] - vertices[:, 0]
        det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
        l1 = (rel[:, 0] * e2[:, 1] - rel[:, 1] * e2[:, 0]) / det
        l2 = (e1[:, 0] * rel[:, 1] - e1[:, 1] * rel[:, 0]) / det
        inside = np.minimum(np.minimum(l1, l2), 1 - l1 - l2)
        order = np.lexsort((-inside, group))
        return candidates[order[starts]]

    def _local_cells(self, x: np.ndarray) -> np.ndarray:
        """The local cell (owned or ghost) of each point, or -1 if it is in none, for the whole
        array at once: bounding-box collisions, then the colliding cells.  Where several cells
        collide (a point near an edge: the test is on each cell's node hull, which for a P2 cell
        exceeds the cell) the one the point is most inside, so that serial and parallel runs pick
        the same.  A point just outside the curved P2 boundary (within ``BOUNDARY_TOLERANCE`` of
        the ellipse or the circle: put back on the exact curve) gets the nearest of its
        bounding-box candidates, or the closest cell."""
        if len(x) == 0:
            return np.empty(0, dtype=np.int32)
        xyz = self._xyz(x)
        candidates = dolfinx.geometry.compute_collisions_points(self._tree, xyz)
        colliding = dolfinx.geometry.compute_colliding_cells(self.mesh, candidates, xyz)
        offsets, links = colliding.offsets, colliding.array
        counts = offsets[1:] - offsets[:-1]
        cells = np.full(len(x), -1, dtype=np.int32)
        cells[counts == 1] = links[offsets[:-1][counts == 1]]
        several = np.flatnonzero(counts > 1)
        if several.size:
            cells[several] = self._most_inside(x, offsets, links, several)
        near = (cells < 0) & self._near_boundary(x)
        boxed = near & (candidates.offsets[1:] > candidates.offsets[:-1])
        if boxed.any():
            cells[boxed] = self._most_inside(
                x, candidates.offsets, candidates.array, np.flatnonzero(boxed)
            )
        unboxed = near & ~boxed
        if unboxed.any():
            cells[unboxed] = dolfinx.geometry.compute_closest_entity(
                self._tree, self._midpoints, self.mesh, xyz[unboxed]
            )
        return cells

    def _near_boundary(self, x: np.ndarray) -> np.ndarray:
        g = self.geometry
        near = np.abs(np.sqrt((x[:, 0] / g.a) ** 2 + (x[:, 1] / g.b) ** 2) - 1) < BOUNDARY_TOLERANCE
        for core in g.cores:
            near |= np.abs(core.distance(x.T, g.b)) < BOUNDARY_TOLERANCE
        return near

    def _distribute(self, moving: _Owned) -> tuple[_Owned, _Owned]:
        """Hand ``moving`` points to the ranks whose cells contain them (collective); returns the
        points this rank now owns (with their cells) and, on every rank, its unfound ones."""
        ownership = dolfinx.cpp.geometry.determine_point_ownership(
            self.mesh._cpp_object, self._xyz(moving.x), BOUNDARY_TOLERANCE
        )
        owner = np.asarray(ownership.src_owner)
        # the received points come grouped by sender, each group in the sender's order: the
        # ids (and flags) travel alongside by allgather
        sent = self.comm.allgather((owner, moving.ids, moving.on_core, moving.lost))
        sources = np.asarray(ownership.dest_owners)
        received = _Owned(
            np.empty(len(sources), np.int64),
            np.asarray(ownership.dest_points)[:, :2].copy(),
            np.asarray(ownership.dest_cells, dtype=np.int32),
            np.zeros(len(sources), bool),
            np.zeros(len(sources), bool),
        )
        for source in np.unique(sources):
            their_owner, ids, on_core, lost = sent[source]
            mine = their_owner == self.comm.rank
            received.ids[sources == source] = ids[mine]
            received.on_core[sources == source] = on_core[mine]
            received.lost[sources == source] = lost[mine]
        return received, moving.take(owner < 0)

    def _settle_unfound(self, unfound: _Owned) -> None:
        """Points no rank's cells contain: in the core, or lost (they stay on the rank that had
        them)."""
        inside_core = self._in_core(unfound.x)
        unfound.on_core |= inside_core
        newly_lost = ~unfound.on_core & ~unfound.lost
        unfound.lost |= newly_lost
        self.counts.captured_by_core += self.comm.allreduce(int(inside_core.sum()))
        self.counts.lost += self.comm.allreduce(int(newly_lost.sum()))
        self._own = _Owned.join([self._own, unfound])

    def _in_core(self, x: np.ndarray) -> np.ndarray:
        inside = np.zeros(len(x), dtype=bool)
        for core in self.geometry.cores:  # the cores of the field's (first step's) mesh
            inside |= core.distance(x.T, self.geometry.b) < 0
        return inside

    # -- stepping
    def _velocity(self, x: np.ndarray, cells: np.ndarray | None = None) -> np.ndarray:
        """``d U(x)`` (collective when ``cells`` is not given: an RK4 stage point may lie in another
        rank's cells, beyond this rank's ghosts; its owner evaluates it)."""
        if cells is not None:
            return self.d * self.field.eval(self._xyz(x), cells) if len(x) else np.empty((0, 2))
        cells = self._local_cells(x)
        elsewhere = cells < 0
        values = np.empty((len(x), 2))
        if (~elsewhere).any():
            values[~elsewhere] = self.field.eval(self._xyz(x[~elsewhere]), cells[~elsewhere])
        if self.comm.allreduce(int(elsewhere.sum())):
            values[elsewhere] = self._remote_values(x[elsewhere])
        return self.d * values

    def _remote_values(self, x: np.ndarray) -> np.ndarray:
        """U at points of other ranks' cells, evaluated by their owners (collective); a point no
        rank's cell holds is extrapolated from the closest local cell."""
        ownership = dolfinx.cpp.geometry.determine_point_ownership(
            self.mesh._cpp_object, self._xyz(x), BOUNDARY_TOLERANCE
        )
        owner = np.asarray(ownership.src_owner)
        sources = np.asarray(ownership.dest_owners)
        theirs = np.asarray(ownership.dest_points)
        evaluated = (
            self.field.eval(theirs, np.asarray(ownership.dest_cells, dtype=np.int32)).reshape(-1, 2)
            if len(theirs)
            else np.empty((0, 2))
        )
        # the owners received each rank's points in that rank's order: they answer in it
        answers = self.comm.alltoall([evaluated[sources == rank] for rank in range(self.comm.size)])
        values = np.empty((len(x), 2))
        for rank, answer in enumerate(answers):
            values[owner == rank] = answer
        nowhere = owner < 0
        if nowhere.any():
            closest = dolfinx.geometry.compute_closest_entity(
                self._tree, self._midpoints, self.mesh, self._xyz(x[nowhere])
            )
            values[nowhere] = self.field.eval(self._xyz(x[nowhere]), closest)
        return values

    def step(self) -> None:
        """One load step for every point (collective)."""
        own = self._own
        free = ~own.on_core & ~own.lost
        x = own.x[free]
        if self.integrator == "euler":
            x_new = x + self._velocity(x, own.cells[free])
        else:
            k1 = self._velocity(x, own.cells[free])
            k2 = self._velocity(x + 0.5 * k1)
            k3 = self._velocity(x + 0.5 * k2)
            k4 = self._velocity(x + k3)
            x_new = x + (k1 + 2 * k2 + 2 * k3 + k4) / 6
        c, s = math.cos(self.omega), math.sin(self.omega)
        core = own.on_core
        own.x[core] = own.x[core] @ np.array([[c, s], [-s, c]])  # x ← R(ω) x, rows are points
        own.x[free] = self._put_back(x_new)
        self.core_angle += self.omega
        self.steps += 1
        self._rehome(free)

    def _put_back(self, x: np.ndarray) -> np.ndarray:
        g = self.geometry
        scale = np.sqrt((x[:, 0] / g.a) ** 2 + (x[:, 1] / g.b) ** 2)
        outside = scale > 1.0
        self.counts.put_back_on_boundary += self.comm.allreduce(int(outside.sum()))
        x[outside] /= scale[outside, None]
        return x

    def _rehome(self, moved: np.ndarray) -> None:
        """Cells of the moved points; into the core; to other ranks (collective)."""
        own = self._own
        idx = np.flatnonzero(moved)
        into_core = self._in_core(own.x[idx])
        own.on_core[idx[into_core]] = True
        self.counts.captured_by_core += self.comm.allreduce(int(into_core.sum()))
        idx = idx[~into_core]
        # a step (d << h) moves a point at most into a ghost cell: its owner takes it over; one
        # that is in no local cell (further, or outside) goes through determine_point_ownership
        cells = self._local_cells(own.x[idx])
        own.cells[idx] = cells
        to_owner = np.zeros(len(own.ids), dtype=bool)
        to_owner[idx[cells >= self._n_owned_cells]] = True
        astray = np.zeros(len(own.ids), dtype=bool)
        astray[idx[cells < 0]] = True
        if self.comm.allreduce(int(to_owner.sum() + astray.sum())) == 0:
            return
        ghost_owner = self.mesh.topology.index_map(self.mesh.topology.dim).owners
        destination = ghost_owner[own.cells[to_owner] - self._n_owned_cells]
        outgoing, lost_track = own.take(to_owner), own.take(astray)
        self._own = own.take(~(to_owner | astray))
        parcels = [outgoing.take(destination == rank) for rank in range(self.comm.size)]
        arrived = _Owned.join([*self.comm.alltoall(parcels), _Owned()])
        arrived.cells = self._local_cells(arrived.x)
        found, unfound = self._distribute(lost_track)
        self._own = _Owned.join([self._own, arrived, found])
        self._settle_unfound(unfound)

    def advance(self, steps: int) -> None:
        for _ in range(steps):
            self.step()

    # -- reading
    def positions(self) -> np.ndarray:
        """All N positions in their initial order, on every rank (collective)."""
        parts = self.comm.allgather((self._own.ids, self._own.x))
        x = np.empty((self.count, 2))
        for ids, values in parts:
            x[ids] = values
        return x

    def flags(self) -> tuple[np.ndarray, np.ndarray]:
        """(on_core, lost) for all N points, in their initial order (collective)."""
        parts = self.comm.allgather((self._own.ids, self._own.on_core, self._own.lost))
        on_core, lost = np.zeros(self.count, bool), np.zeros(self.count, bool)
        for ids, c, lo in parts:
            on_core[ids], lost[ids] = c, lo
        return on_core, lost


@dataclass
class TrajectoryResult:
    """Points followed in one solved case: snapshots at whole cycles and sampled paths."""

    summary: dict
    initial: np.ndarray  # (N, 2)
    snapshots: dict[int, np.ndarray]  # cycle -> (N, 2)
    core_angle: dict[int, float]  # cycle -> the core's angle, rad
    paths: np.ndarray  # (samples, N, 2)
    counts: PointCounts
    integrator: str
    steps: int
    trajectory_wall_s: float
    on_core: np.ndarray  # (N,) points that ended in the core

    def radial_drift(self, a: float, b: float) -> float:
        """Largest change of a point's elliptic radius √(x1²/a² + x2²/b²) from its start to the
        last snapshot: 0 for exact orbits of the Kepler flow; Euler's chords spiral outward."""

        def radius(x: np.ndarray) -> np.ndarray:
            return np.sqrt((x[:, 0] / a) ** 2 + (x[:, 1] / b) ** 2)

        free = ~self.on_core
        last = self.snapshots[max(self.snapshots)]
        return (
            float(np.abs(radius(last[free]) - radius(self.initial[free])).max())
            if free.any()
            else 0.0
        )

    def table_row(self, a: float, b: float) -> dict:
        """The trajectory columns of the study's table, suffixed by the integrator."""
        suffix = f"_{self.integrator}"
        return {
            f"{key}{suffix}": value
            for key, value in {
                "cycles": max(self.snapshots),
                "steps": self.steps,
                "points": len(self.initial),
                "captured_by_core": self.counts.captured_by_core,
                "put_back_on_boundary": self.counts.put_back_on_boundary,
                "lost": self.counts.lost,
                "radial_drift": self.radial_drift(a, b),
                "trajectory_wall_s": self.trajectory_wall_s,
            }.items()
        }
