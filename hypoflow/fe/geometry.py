"""The domain (docs/model.md §3): the ellipse x1²/a² + x2²/b² ≤ 1 minus the concentric core disc of
radius r.

One definition, built with the gmsh Python API on rank 0 and distributed by
:mod:`dolfinx.io.gmshio`.  The element size grows from ``h_core`` on the core to ``h`` in the bulk
(linear over ``grading_length``); a band of width ``band_width`` around the core can be meshed at
``h_band`` throughout, the size growing to ``h`` beyond it over the same length (docs/model.md §3
"Meshes"); ``order=2`` gives curved, second-order geometry.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import math
import os
import sys
from collections.abc import Iterator
from dataclasses import dataclass

import dolfinx
import numpy as np
from mpi4py import MPI
from scipy.special import ellipe

from hypoflow.support.errors import InputError, check_finite, check_range

__all__ = [
    "CORE",
    "OUTER",
    "core_tag",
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


def core_tag(i: int) -> int:
    """Facet tag of core ``i`` (0-based) of a domain with several cores: ``CORE + i``, so that the
    single core of the built-in domain keeps :data:`CORE`."""
    return CORE + i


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


def outer_curvature(x: np.ndarray, a: float, b: float) -> np.ndarray:
    """Curvature of the ellipse ``x1²/a² + x2²/b² = 1`` at its points ``x`` (shape (2 or 3, n)):
    ``a⁴ b⁴ / (a⁴ x2² + b⁴ x1²)^{3/2}``, 1/b on a circle.  A line element carried along it at
    speed d turns by d times this (the polar medium's rough outer wall, docs/model.md §12)."""
    return (a * b) ** 4 / (a**4 * x[1] ** 2 + b**4 * x[0] ** 2) ** 1.5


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
    h_band: float | None = None  # element size in the band around the core (None: no band)
    band_width: float = 0.0  # its width, from the core outwards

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
                f"{_MIN_ELEMENTS_ACROSS_GAP} elements across the gap b - r) (got {self.h:g})",
                "h",
            )
        if self.r_over_b is not None:
            check_finite("h_core", self.core_size)
            resolve = 2 * math.pi * self.r / _MIN_ELEMENTS_AROUND_CORE
            if not 0 < self.core_size <= resolve:
                raise InputError(
                    f"h_core must be in (0, {resolve:.4g}] to resolve the core (at least "
                    f"{_MIN_ELEMENTS_AROUND_CORE} elements around it) (got {self.core_size:g})",
                    "h_core",
                )
        if self.h_band is not None or self.band_width != 0.0:
            self._check_band(gap)
        if self.order not in (1, 2):
            raise InputError(f"order must be 1 or 2 (got {self.order!r})", "order")

    def _check_band(self, gap: float) -> None:
        if self.r_over_b is None:
            raise InputError(
                "h_band and band_width need a core (the band lies around it)", "h_band"
            )
        if self.h_band is None:
            raise InputError(
                f"band_width = {self.band_width:g} needs h_band, the element size in the band",
                "h_band",
            )
        check_finite("h_band", self.h_band)
        if not 0 < self.h_band <= self.h:
            raise InputError(
                f"h_band must be in (0, h] = (0, {self.h:g}] (got {self.h_band:g})", "h_band"
            )
        check_finite("band_width", self.band_width)
        if not 0 < self.band_width < gap:
            raise InputError(
                f"band_width must be in (0, b - r) = (0, {gap:.4g}) (got {self.band_width:g})",
                "band_width",
            )

    @property
    def grading(self) -> float:
        """The length over which the size grows to ``h`` (default half the gap b − r)."""
        return self.grading_length if self.grading_length is not None else 0.5 * (self.b - self.r)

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
        on the core, growing linearly to ``h`` over the grading length; with a band, the smaller
        of that and ``h_band`` out to ``band_width``, growing to ``h`` over the grading length
        beyond (the gmsh fields of :func:`build_mesh`)."""
        if self.r_over_b is None:
            return np.full_like(rho, self.h)
        size = _threshold(rho - self.r, self.core_size, self.h, 0.0, self.grading)
        if self.h_band is not None:
            size = np.minimum(
                size,
                _threshold(
                    rho - self.r,
                    self.h_band,
                    self.h,
                    self.band_width,
                    self.band_width + self.grading,
                ),
            )
        return size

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
        # the quadrature's rings (1/800 of the radius) do not see a layer finer than themselves
        # on the core: bound it below by the graded layer's own integral, 2π r ∫ ds / h(s)²
        # = 2π r G / (h h_core) over the grading length G
        if self.r_over_b is not None:
            layer = 2 * np.pi * self.r * self.grading / (self.h * self.core_size)
            estimate = max(estimate, _CELLS_PER_H2 * layer)
        return int(round(min(estimate, 1e18)))  # an absurdly small h must not overflow the count

    def check_cells(self, max_cells: int) -> None:
        """:class:`InputError` if the mesh is estimated above ``max_cells``
        (:meth:`estimated_cells`), naming the size that makes it so: ``h_band`` or ``h_core``
        when that one at its largest would fit, with the smallest value that fits; else ``h``
        (``max_cells`` names the cap)."""
        cells = self.estimated_cells()
        if cells <= max_cells:
            return
        for name, largest in self._refinements():
            if self._fits(name, largest, max_cells):
                value = getattr(self, name) if name != "h_core" else self.core_size
                lowest = self._smallest_fitting(name, value, largest, max_cells)
                raise InputError(
                    f"{name} must be in [{lowest:.3g}, {largest:.4g}] with h = {self.h:g} and "
                    f"max_cells = {max_cells:,} ({name} = {value:g} would make about "
                    f"{_count(cells)} cells, about 7 unknowns a cell; raise max_cells if the "
                    "machine holds more)",
                    name,
                )
        raise InputError(
            f"max_cells: h = {self.h:g} and h_core = {self.core_size:g} would make about "
            f"{_count(cells)} cells, above the cap of {max_cells:,} (about 7 unknowns a cell); "
            "raise max_cells if the machine holds that many",
            "max_cells",
        )

    def _refinements(self) -> list[tuple[str, float]]:
        """The sizes finer than h, each with its largest accepted value."""
        found = []
        if self.h_band is not None:
            found.append(("h_band", self.h))
        if self.r_over_b is not None:
            found.append(("h_core", 2 * math.pi * self.r / _MIN_ELEMENTS_AROUND_CORE))
        return found

    def _fits(self, name: str, value: float, max_cells: int) -> bool:
        return dataclasses.replace(self, **{name: value}).estimated_cells() <= max_cells

    def _smallest_fitting(self, name: str, low: float, high: float, max_cells: int) -> float:
        """The smallest value of ``name`` in [low, high] whose mesh fits (the estimate falls
        as a size grows), by bisection in log(size) to 1 % (the estimate is good to 10 %)."""
        low = max(low, high * 1e-8)
        while math.log(high / low) > 1e-2:
            middle = math.sqrt(low * high)
            if self._fits(name, middle, max_cells):
                high = middle
            else:
                low = middle
        return high


def _count(cells: int) -> str:
    """A count of cells as read: digits grouped, or a power of ten past a billion."""
    return f"{cells:,}" if cells < 1e9 else f"{cells:.1e}"


def _threshold(
    distance: np.ndarray, size_min: float, size_max: float, dist_min: float, dist_max: float
) -> np.ndarray:
    """gmsh's Threshold field: ``size_min`` up to ``dist_min``, linear to ``size_max`` at
    ``dist_max``."""
    t = np.clip((distance - dist_min) / (dist_max - dist_min), 0.0, 1.0)
    return size_min + t * (size_max - size_min)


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
            # gmsh's mesher prints some of its complaints with printf, past General.Terminal:
            # stdout is the command's (its report or its one JSON document)
            with _stdout_to_stderr():
                _define(geometry, gmsh)
        # ghost cells around each rank's cells, down to those sharing a vertex: a material point
        # within a step (d << h) of a rank's cells is in one of its local cells
        # (hypoflow.evolution.trajectories)
        partitioner = dolfinx.mesh.create_cell_partitioner(dolfinx.mesh.GhostMode.shared_vertex)
        return gmshio.model_to_mesh(gmsh.model, comm, 0, gdim=2, partitioner=partitioner)[:3]
    finally:
        gmsh.model.remove()
        if initialised_here:
            gmsh.finalize()


@contextlib.contextmanager
def _stdout_to_stderr() -> Iterator[None]:
    """File descriptor 1 sent to 2 for the duration (what C and C++ code print included)."""
    sys.stdout.flush()
    saved = os.dup(1)
    try:
        os.dup2(2, 1)
        yield
    finally:
        sys.stdout.flush()
        _libc_flush()
        os.dup2(saved, 1)
        os.close(saved)


def _libc_flush() -> None:
    """Flush C's stdio buffers, so that what C code printed leaves before fd 1 is restored."""
    try:
        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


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
        sizes = [_threshold_field(gmsh, distance, g.core_size, g.h, 0.0, g.grading)]
        if g.h_band is not None:
            sizes.append(
                _threshold_field(
                    gmsh, distance, g.h_band, g.h, g.band_width, g.band_width + g.grading
                )
            )
        smallest = gmsh.model.mesh.field.add("Min")
        gmsh.model.mesh.field.setNumbers(smallest, "FieldsList", sizes)
        gmsh.model.mesh.field.setAsBackgroundMesh(smallest)
    else:
        gmsh.option.setNumber("Mesh.MeshSizeMin", g.h)
        gmsh.option.setNumber("Mesh.MeshSizeMax", g.h)
    gmsh.model.mesh.generate(2)
    gmsh.model.mesh.setOrder(g.order)


def _threshold_field(
    gmsh, distance: int, size_min: float, size_max: float, dist_min: float, dist_max: float
) -> int:
    """The gmsh field of :func:`_threshold` on the distance field ``distance``."""
    field = gmsh.model.mesh.field.add("Threshold")
    gmsh.model.mesh.field.setNumber(field, "InField", distance)
    for name, value in (
        ("SizeMin", size_min),
        ("SizeMax", size_max),
        ("DistMin", dist_min),
        ("DistMax", dist_max),
    ):
        gmsh.model.mesh.field.setNumber(field, name, value)
    return field
