"""The domain (docs/model.md §3): the ellipse x1²/a² + x2²/b² ≤ 1 minus its rigid cores.

The study's core is the concentric disc of radius r; a core may also be an ellipse of aspect R
turned by φ0 (:class:`Core`, docs/model.md §13), and there may be several, placed anywhere inside
(each its own facet tag, :func:`core_tag`).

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
from typing import Any

import dolfinx
import numpy as np
from mpi4py import MPI
from scipy.special import ellipe

from hypoflow.support.errors import InputError, check_finite, check_range

__all__ = [
    "CORE",
    "CORE_SHAPES",
    "OUTER",
    "Core",
    "EllipseWithCore",
    "build_mesh",
    "check_placement",
    "core_tag",
    "ellipse_perimeter",
    "gmsh_model",
    "narrowest_gap",
    "outer_tangent",
    "partitioner",
]

OUTER = 1  #: facet tag of the outer boundary (the ellipse)
CORE = 2  #: facet tag of the (first) core's boundary

#: the shapes of a built-in core: the study's disc, or an ellipse of aspect R ≥ 1
CORE_SHAPES: tuple[str, ...] = ("circle", "ellipse")


def core_tag(i: int) -> int:
    """The facet tag of core ``i`` (0-based): :data:`CORE` for the first, then 3, 4, …"""
    return CORE + i


#: the longest core accepted: beyond it the short axis is thinner than the elements resolve
MAX_CORE_ASPECT = 20.0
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


def outer_curvature(x: np.ndarray, a: float, b: float) -> np.ndarray:
    """Curvature of the ellipse ``x1²/a² + x2²/b² = 1`` at its points ``x`` (shape (2 or 3, n)):
    ``a⁴ b⁴ / (a⁴ x2² + b⁴ x1²)^{3/2}``, 1/b on a circle.  A line element carried along it at
    speed d turns by d times this (the polar medium's rough outer wall, docs/model.md §12)."""
    return (a * b) ** 4 / (a**4 * x[1] ** 2 + b**4 * x[0] ** 2) ** 1.5


@dataclass(frozen=True)
class Core:
    """A rigid core of elliptic section (docs/model.md §13), lengths in units of b: long
    semi-axis ``r_over_b``, short semi-axis ``r_over_b / aspect`` (``aspect`` R ≥ 1; R = 1 is the
    disc of radius r), the long axis at ``angle_deg`` φ0 from x1, centred at ``centre``."""

    r_over_b: float
    aspect: float = 1.0
    angle_deg: float = 0.0
    centre: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        check_range("r_over_b", self.r_over_b, gt=0.0, lt=1.0)
        check_range("core_aspect", self.aspect, ge=1.0, le=MAX_CORE_ASPECT)
        check_range("core_angle_deg", self.angle_deg, ge=-360.0, le=360.0)
        for x in self.centre:
            check_finite("centre", x)

    @property
    def circular(self) -> bool:
        return self.aspect == 1.0

    def semi_axes(self, b: float = 1.0) -> tuple[float, float]:
        """(long, short) semi-axes."""
        return self.r_over_b * b, self.r_over_b * b / self.aspect

    def perimeter(self, b: float = 1.0) -> float:
        return ellipse_perimeter(*self.semi_axes(b))

    def outline(self, b: float = 1.0, n: int = 256, angle_deg: float | None = None) -> np.ndarray:
        """(n, 2) points of the core's boundary, counter-clockwise; at its own angle or at
        ``angle_deg`` (a core that has turned)."""
        t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
        long, short = self.semi_axes(b)
        phi = math.radians(self.angle_deg if angle_deg is None else angle_deg)
        c, s = math.cos(phi), math.sin(phi)
        x, y = long * np.cos(t), short * np.sin(t)
        return np.column_stack(
            [self.centre[0] * b + c * x - s * y, self.centre[1] * b + s * x + c * y]
        )

    def distance(self, x: np.ndarray, b: float = 1.0) -> np.ndarray:
        """Approximate distance of the points ``x`` (shape (2, n)) from the core's boundary,
        negative inside: the distance from the centre less the core's radius in that direction
        (exact for the disc; for mesh estimates)."""
        dx, dy = x[0] - self.centre[0] * b, x[1] - self.centre[1] * b
        rho = np.hypot(dx, dy)
        theta = np.arctan2(dy, dx) - math.radians(self.angle_deg)
        long, short = self.semi_axes(b)
        radius = long * short / np.hypot(short * np.cos(theta), long * np.sin(theta))
        return rho - radius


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
    # the single centred core's shape (docs/model.md §13): r_over_b is its long semi-axis
    core_aspect: float = 1.0
    core_angle_deg: float = 0.0
    # several cores anywhere inside (docs/model.md §13); r_over_b is then the largest one's
    placed_cores: tuple[Core, ...] = ()

    def __post_init__(self) -> None:
        check_range("a_over_b", self.a_over_b, ge=1.0)
        check_range("b", self.b, gt=0.0)
        if self.placed_cores:
            if self.r_over_b is not None:
                raise InputError(
                    "r_over_b: give the core's size or placed cores, not both", "r_over_b"
                )
            object.__setattr__(self, "r_over_b", max(c.r_over_b for c in self.placed_cores))
            check_placement(self.placed_cores, self.a_over_b, self.b)
        elif self.r_over_b is not None:
            check_range("r_over_b", self.r_over_b, gt=0.0, lt=1.0)
        gap = self.narrowest_gap
        check_finite("h", self.h)
        across = "b - r" if self._study_core else "between the boundaries"
        if not 0 < self.h <= gap / _MIN_ELEMENTS_ACROSS_GAP:
            raise InputError(
                f"h must be in (0, {gap / _MIN_ELEMENTS_ACROSS_GAP:.4g}] (at least "
                f"{_MIN_ELEMENTS_ACROSS_GAP} elements across the gap {across}) (got {self.h:g})",
                "h",
            )
        if self.r_over_b is not None:
            check_finite("h_core", self.core_size)
            resolve = min(c.perimeter(self.b) for c in self.cores) / _MIN_ELEMENTS_AROUND_CORE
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
            across = "b - r" if self._study_core else "between the boundaries"
            raise InputError(
                f"band_width must be in (0, {across}) = (0, {gap:.4g}) (got {self.band_width:g})",
                "band_width",
            )

    @property
    def _study_core(self) -> bool:
        """The paper's geometry: at most one core, at the centre."""
        return not self.placed_cores

    @property
    def cores(self) -> tuple[Core, ...]:
        """The rigid cores, in the order of their facet tags (:func:`core_tag`)."""
        if self.placed_cores:
            return self.placed_cores
        if self.r_over_b is None:
            return ()
        return (Core(self.r_over_b, self.core_aspect, self.core_angle_deg),)

    @property
    def narrowest_gap(self) -> float:
        """The narrowest medium between the boundaries (:func:`narrowest_gap`)."""
        return narrowest_gap(self.a_over_b, self.cores, self.b)

    def core_centres(self) -> list[tuple[float, float]]:
        """The cores' centres, in the mesh's lengths (the points they turn about)."""
        return [(c.centre[0] * self.b, c.centre[1] * self.b) for c in self.cores]

    # -- the outer boundary, as the problem and the moving mesh see it (docs/model.md Eq. 8)
    def outer_tangent(self, x: np.ndarray) -> np.ndarray:
        return outer_tangent(x, self.a, self.b)

    def outer_curvature(self, x: np.ndarray) -> np.ndarray:
        return outer_curvature(x, self.a, self.b)

    def project_outer(self, points: np.ndarray) -> np.ndarray:
        """Points (n, 2) put back on the ellipse, radially (its own radius)."""
        return (
            points / np.sqrt((points[:, 0] / self.a) ** 2 + (points[:, 1] / self.b) ** 2)[:, None]
        )

    @property
    def grading(self) -> float:
        """The length over which the size grows to ``h`` (default half the gap b − r)."""
        return self.grading_length if self.grading_length is not None else 0.5 * self.narrowest_gap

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

    def size_at(self, distance: np.ndarray) -> np.ndarray:
        """The element size the mesh asks for at ``distance`` from the nearest core: ``h_core``
        on the core, growing linearly to ``h`` over the grading length; with a band, the smaller
        of that and ``h_band`` out to ``band_width``, growing to ``h`` over the grading length
        beyond (the gmsh fields of :func:`build_mesh`)."""
        if self.r_over_b is None:
            return np.full_like(distance, self.h)
        size = _threshold(distance, self.core_size, self.h, 0.0, self.grading)
        if self.h_band is not None:
            size = np.minimum(
                size,
                _threshold(
                    distance,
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
        x = np.stack([self.a * R * np.cos(A), self.b * R * np.sin(A)])
        distance = self._core_distance(x)
        jacobian = self.a * self.b * R * (radius[1] - radius[0]) * (angle[1] - angle[0])
        density = np.where(distance >= 0, 1.0 / self.size_at(distance) ** 2, 0.0)
        estimate = _CELLS_PER_H2 * float(np.sum(density * jacobian))
        # the quadrature's rings (1/800 of the radius) do not see a layer finer than themselves
        # on a core: bound it below by the graded layers' own integral, P ∫ ds / h(s)²
        # = P G / (h h_core) over the grading length G, P the cores' perimeters
        if self.r_over_b is not None:
            perimeters = sum(c.perimeter(self.b) for c in self.cores)
            layer = perimeters * self.grading / (self.h * self.core_size)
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
            perimeter = min(c.perimeter(self.b) for c in self.cores)
            found.append(("h_core", perimeter / _MIN_ELEMENTS_AROUND_CORE))
        return found

    def _core_distance(self, x: np.ndarray) -> np.ndarray:
        """Distance of the points ``x`` (2, n…) from the nearest core (:meth:`Core.distance`);
        the distance from the centre less r for the study's disc."""
        if self.r_over_b is None:
            return np.full(x.shape[1:], np.inf)
        if self._study_core and self.core_aspect == 1.0:
            return np.hypot(x[0], x[1]) - self.r
        return np.min([c.distance(x, self.b) for c in self.cores], axis=0)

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


#: a gap below this, / b, is a core touching the ellipse or another core
_TOUCHING = 1e-9


def check_placement(
    cores: tuple[Core, ...], a_over_b: float, b: float = 1.0, source: str | None = None
) -> None:
    """Every core inside the ellipse x1²/a² + x2²/b² = 1 and apart from the others:
    :class:`InputError` naming ``cores`` and the core(s) that are not (``source``: the file that
    placed them)."""
    where = "cores: " + ("" if source is None else f"'{source}', ")
    for i, core in enumerate(cores):
        if _outer_gap(a_over_b * b, b, core) <= _TOUCHING * b:
            raise InputError(
                f"{where}core {i + 1} (centre {list(core.centre)}, r/b {core.r_over_b:g}) reaches "
                f"the outer ellipse (a/b {a_over_b:g}); each core must lie inside it, apart from "
                "it",
                "cores",
            )
        for j in range(i):
            if _cores_gap(core, cores[j], b) <= _TOUCHING * b:
                raise InputError(
                    f"{where}core {j + 1} and core {i + 1} overlap or touch; each core needs a gap "
                    "around it",
                    "cores",
                )


def narrowest_gap(a_over_b: float, cores: tuple[Core, ...], b: float = 1.0) -> float:
    """The narrowest medium between the ellipse and the ``cores`` and between the cores: b − r
    for a single centred disc; else sampled at 256 points of each core."""
    if not cores:
        return b
    if len(cores) == 1 and cores[0].circular and cores[0].centre == (0.0, 0.0):
        return b - cores[0].r_over_b * b
    gaps = [_outer_gap(a_over_b * b, b, c) for c in cores]
    gaps += [_cores_gap(c, other, b) for i, c in enumerate(cores) for other in cores[:i]]
    return min(gaps)


def _outer_gap(a: float, b: float, core: Core) -> float:
    """The gap between ``core`` and the ellipse, along the ellipse's own radius."""
    x = core.outline(b)
    return b * (1.0 - float(np.max(np.hypot(x[:, 0] / a, x[:, 1] / b))))


def _cores_gap(one: Core, other: Core, b: float) -> float:
    """The distance between two cores' boundaries, sampled (negative when they overlap)."""
    x, y = one.outline(b), other.outline(b)
    inside = np.any(other.distance(x.T, b) < 0) or np.any(one.distance(y.T, b) < 0)
    gap = float(np.min(np.hypot(*(x[:, None, :] - y[None, :, :]).transpose(2, 0, 1))))
    return -gap if inside else gap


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
    """Mesh, cell tags and facet tags (:data:`OUTER`, :func:`core_tag`) of ``geometry``."""
    from dolfinx.io import gmshio

    with gmsh_model("ellipse_with_core") as gmsh:
        if comm.rank == 0:
            # gmsh's mesher prints some of its complaints with printf, past General.Terminal:
            # stdout is the command's (its report or its one JSON document)
            with _stdout_to_stderr():
                _define(geometry, gmsh)
        return gmshio.model_to_mesh(gmsh.model, comm, 0, gdim=2, partitioner=partitioner())[:3]


def partitioner():
    """Ghost cells around each rank's cells, down to those sharing a vertex: a material point
    within a step (d << h) of a rank's cells is in one of its local cells
    (hypoflow.evolution.trajectories)."""
    return dolfinx.mesh.create_cell_partitioner(dolfinx.mesh.GhostMode.shared_vertex)


@contextlib.contextmanager
def gmsh_model(name: str) -> Iterator[Any]:
    """gmsh with a model ``name`` of its own, quiet, initialised and finalised here unless it
    was already."""
    import gmsh

    initialised_here = not gmsh.isInitialized()
    if initialised_here:
        gmsh.initialize(interruptible=False)
    gmsh.option.setNumber("General.Terminal", 0)
    gmsh.model.add(name)
    try:
        yield gmsh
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
    cores = []
    for core in g.cores:
        (cx, cy), (long, short) = core.centre, core.semi_axes(g.b)
        tag = occ.addDisk(cx * g.b, cy * g.b, 0.0, long, short)
        if not core.circular:  # a disc has no orientation: its mesh does not depend on φ0
            occ.rotate(
                [(2, tag)], cx * g.b, cy * g.b, 0.0, 0.0, 0.0, 1.0, math.radians(core.angle_deg)
            )
        cores.append((2, tag))
    if cores:
        (surface,), _ = occ.cut([(2, outer)], cores)
        surface_tag = surface[1]
    else:
        surface_tag = outer
    occ.synchronize()
    curves = [c[1] for c in gmsh.model.getBoundary([(2, surface_tag)], oriented=False)]
    outer_curves, core_curves = [], [[] for _ in g.cores]
    for c in curves:
        # a curve is a core's when a point of it is on that core's boundary
        low, high = gmsh.model.getParametrizationBounds(1, c)
        point = np.array(gmsh.model.getValue(1, c, [0.5 * (low[0] + high[0])])[:2])[:, None]
        owner = [
            i for i, core in enumerate(g.cores) if abs(core.distance(point, g.b)[0]) < 1e-6 * g.b
        ]
        (core_curves[owner[0]] if owner else outer_curves).append(c)
    gmsh.model.addPhysicalGroup(2, [surface_tag], tag=1, name="medium")
    gmsh.model.addPhysicalGroup(1, outer_curves, tag=OUTER, name="outer")
    for i, found in enumerate(core_curves):
        name = "core" if len(core_curves) == 1 else f"core{i + 1}"
        gmsh.model.addPhysicalGroup(1, found, tag=core_tag(i), name=name)
    core_curves = [c for found in core_curves for c in found]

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
