"""The domain (docs/model.md §3): the ellipse x1²/a² + x2²/b² ≤ 1 minus the concentric core disc of radius r.

One definition, built with the gmsh Python API on rank 0 and distributed by
:mod:`dolfinx.io.gmshio`.  The element size grows from ``h_core`` on the core to ``h`` in the bulk
(linear over ``grading_length``); ``order=2`` gives curved, second-order geometry.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import dolfinx
import numpy as np
from mpi4py import MPI
from scipy.special import ellipe

from hypoflow.errors import InputError, check_finite, check_range

__all__ = [
    "CORE",
    "OUTER",
    "EllipseWithCore",
    "build_mesh",
    "ellipse_perimeter",
    "outer_tangent",
]

OUTER = 1  #: facet tag of the outer boundary (the ellipse)
CORE = 2  #: facet tag of the core's boundary (the circle)

_MIN_ELEMENTS_AROUND_CORE = 12
_MIN_ELEMENTS_ACROSS_GAP = 2
_CELLS_PER_H2 = 2.45


def ellipse_perimeter(a: float, b: float) -> float:
    """Exact perimeter ``P = 4a E(m)``, ``m = 1 − b²/a²``, E the complete elliptic integral."""
    a, b = max(a, b), min(a, b)
    return 4.0 * a * float(ellipe(1.0 - (b / a) ** 2))


def outer_tangent(x: np.ndarray, a: float, b: float) -> np.ndarray:
    """Unit counter-clockwise tangent of the ellipse family through ``x`` (shape (2 or 3, n)).

    Proportional to ``(−a² x2, b² x1)`` (Eq. 8); on the outer boundary it is the tangent.
    """
    t = np.vstack([-(a**2) * x[1], b**2 * x[0]])
    return t / np.linalg.norm(t, axis=0)


@dataclass(frozen=True)
class EllipseWithCore:
    """Geometry and mesh parameters, lengths in units of b (b = 1 by default)."""

    a_over_b: float
    r_over_b: float | None  # None: no core (the full ellipse, for the Kepler patch test)
    h: float = 0.1
    h_core: float | None = None  # default h/4
    b: float = 1.0
    order: int = 2
    grading_length: float | None = None  # default: half the gap b − r

    def __post_init__(self) -> None:
        check_range("a_over_b", self.a_over_b, ge=1.0)
        check_range("b", self.b, gt=0.0)
        if self.r_over_b is not None:
            check_range("r_over_b", self.r_over_b, gt=0.0, lt=1.0)
        gap = self.b - self.r
        check_finite("h", self.h)
        if not 0 < self.h <= gap / _MIN_ELEMENTS_ACROSS_GAP:
            raise InputError(
                f"h must be in (0, {gap / _MIN_ELEMENTS_ACROSS_GAP:.4g}] (at least "
                f"{_MIN_ELEMENTS_ACROSS_GAP} elements across the gap b - r) (got {self.h:g})", "h"
            )
        if self.r_over_b is not None:
            check_finite("h_core", self.core_size)
            resolve = 2 * math.pi * self.r / _MIN_ELEMENTS_AROUND_CORE
            if not 0 < self.core_size <= resolve:
                raise InputError(
                    f"h_core must be in (0, {resolve:.4g}] to resolve the core (at least "
                    f"{_MIN_ELEMENTS_AROUND_CORE} elements around it) (got {self.core_size:g})", "h_core"
                )
        if self.order not in (1, 2):
            raise InputError(f"order must be 1 or 2 (got {self.order!r})", "order")

    @property
    def a(self) -> float:
        return self.a_over_b * self.b

    @property
    def r(self) -> float:
        return 0.0 if self.r_over_b is None else self.r_over_b * self.b

    @property
    def core_size(self) -> float:
        return self.h / 4 if self.h_core is None else self.h_core

    @property
    def perimeter(self) -> float:
        return ellipse_perimeter(self.a, self.b)

    def size_at(self, rho: np.ndarray) -> np.ndarray:
        """The element size the mesh asks for at distance ``rho`` from the centre: ``h_core``
        on the core, growing linearly to ``h`` over the grading length (the gmsh field)."""
        if self.r_over_b is None:
            return np.full_like(rho, self.h)
        grading = self.grading_length if self.grading_length is not None else 0.5 * (self.b - self.r)
        t = np.clip((rho - self.r) / grading, 0.0, 1.0)
        return self.core_size + t * (self.h - self.core_size)

    def estimated_cells(self) -> int:
        """Triangles the mesh will have, to about 10 %, before it is built: ``∫ dA / h(x)²``
        times the cells per ``h²`` that gmsh makes (2.45, measured on the
        study's meshes), by quadrature in elliptic polar coordinates."""
        radius = np.linspace(0.0, 1.0, 801)[1:]
        angle = np.linspace(0.0, 2 * np.pi, 721)[:-1]
        R, A = np.meshgrid(0.5 * (radius[1:] + radius[:-1]), angle)
        x1, x2 = self.a * R * np.cos(A), self.b * R * np.sin(A)
        rho = np.hypot(x1, x2)
        inside = rho >= self.r
        jacobian = self.a * self.b * R * (radius[1] - radius[0]) * (angle[1] - angle[0])
        density = np.where(inside, 1.0 / self.size_at(rho) ** 2, 0.0)
        estimate = _CELLS_PER_H2 * float(np.sum(density * jacobian))
        return int(round(min(estimate, 1e18)))  # an absurdly small h must not overflow the count


def build_mesh(geometry: EllipseWithCore, comm: MPI.Comm = MPI.COMM_WORLD):
    """Mesh, cell tags and facet tags (:data:`OUTER`, :data:`CORE`) of ``geometry``."""
    import gmsh
    from dolfinx.io import gmshio

    initialised_here = not gmsh.isInitialized()
    if initialised_here:
        gmsh.initialize(interruptible=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.model.add("ellipse_with_core")
    try:
        if comm.rank == 0:
            _define(geometry, gmsh)
        # ghost cells around each rank's cells, down to those sharing a vertex: a material point
        # within a step (d << h) of a rank's cells is in one of its local cells
        # (hypoflow.trajectories)
        partitioner = dolfinx.mesh.create_cell_partitioner(dolfinx.mesh.GhostMode.shared_vertex)
        return gmshio.model_to_mesh(gmsh.model, comm, 0, gdim=2, partitioner=partitioner)[:3]
    finally:
        gmsh.model.remove()
        if initialised_here:
            gmsh.finalize()


def _define(g: EllipseWithCore, gmsh) -> None:
    occ = gmsh.model.occ
    outer = occ.addDisk(0.0, 0.0, 0.0, g.a, g.b)
    if g.r_over_b is not None:
        core = occ.addDisk(0.0, 0.0, 0.0, g.r, g.r)
        (surface,), _ = occ.cut([(2, outer)], [(2, core)])
        surface_tag = surface[1]
    else:
        surface_tag = outer
    occ.synchronize()
    curves = [c[1] for c in gmsh.model.getBoundary([(2, surface_tag)], oriented=False)]
    outer_curves, core_curves = [], []
    for c in curves:
        # the core's curves reach out to r, the outer ones to a > r
        xmin, _, _, xmax, _, _ = gmsh.model.getBoundingBox(1, c)
        on_core = g.r_over_b is not None and max(abs(xmin), abs(xmax)) < 0.5 * (g.r + g.a)
        (core_curves if on_core else outer_curves).append(c)
    gmsh.model.addPhysicalGroup(2, [surface_tag], tag=1, name="medium")
    gmsh.model.addPhysicalGroup(1, outer_curves, tag=OUTER, name="outer")
    if core_curves:
        gmsh.model.addPhysicalGroup(1, core_curves, tag=CORE, name="core")

    gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
    gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
    if core_curves:
        distance = gmsh.model.mesh.field.add("Distance")
        gmsh.model.mesh.field.setNumbers(distance, "CurvesList", core_curves)
        gmsh.model.mesh.field.setNumber(distance, "Sampling", 200)
        threshold = gmsh.model.mesh.field.add("Threshold")
        gmsh.model.mesh.field.setNumber(threshold, "InField", distance)
        gmsh.model.mesh.field.setNumber(threshold, "SizeMin", g.core_size)
        gmsh.model.mesh.field.setNumber(threshold, "SizeMax", g.h)
        gmsh.model.mesh.field.setNumber(threshold, "DistMin", 0.0)
        grading = g.grading_length if g.grading_length is not None else 0.5 * (g.b - g.r)
        gmsh.model.mesh.field.setNumber(threshold, "DistMax", grading)
        gmsh.model.mesh.field.setAsBackgroundMesh(threshold)
    else:
        gmsh.option.setNumber("Mesh.MeshSizeMin", g.h)
        gmsh.option.setNumber("Mesh.MeshSizeMax", g.h)
    gmsh.model.mesh.generate(2)
    gmsh.model.mesh.setOrder(g.order)
