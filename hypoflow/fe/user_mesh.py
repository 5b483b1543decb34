"""A user's domain from a gmsh file (``--mesh FILE``): any smooth closed outer boundary, driven as
on the ellipse (docs/model.md §3, Eq. 8: the increment d τ along the boundary's own unit
counter-clockwise tangent τ, zero normal increment), with any number of free rigid cores inside
(Eqs. 9–10 for each).

The file is a gmsh ``.msh`` or a ``.geo`` that gmsh meshes, with physical groups naming the parts:
a 2D group (or several) for the medium, the 1D group ``outer`` for the driven boundary and one
1D group per core, named ``core`` or ``core1``, ``core2``, … (any name starting with ``core``;
cores are numbered in the natural order of their names and tagged
:func:`~hypoflow.fe.geometry.core_tag`).

:meth:`UserMesh.domain` reads the file on every rank alike and checks it (one-line
:class:`~hypoflow.support.errors.InputError` naming ``mesh`` on bad input, never a traceback), and
describes the boundary from its nodes: the outer curve as a periodic cubic spline (its tangent is
the loading's τ, its curvature the polar medium's wall rotation, docs/model.md §12), each core's
outline, area and centroid.  :meth:`UserMesh.build` makes the DOLFINx mesh with the facet tags of
the built-in domain (:data:`~hypoflow.fe.geometry.OUTER`, ``core_tag(i)``).  When the outer curve is
the origin-centred ellipse, the ellipse's own formulas are used, so that a user mesh of the
built-in domain is loaded exactly as the built-in one is.
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

import dolfinx
import numpy as np
from mpi4py import MPI
from scipy.interpolate import CubicSpline
from scipy.spatial import cKDTree

from hypoflow.fe.geometry import (
    OUTER,
    _stdout_to_stderr,
    core_tag,
    ellipse_perimeter,
    gmsh_model,
    outer_curvature,
    outer_tangent,
    partitioner,
)
from hypoflow.support.errors import InputError

__all__ = ["MEDIUM", "CoreOutline", "UserDomain", "UserMesh"]

MEDIUM = 1  #: cell tag of the medium (every cell of every 2D group)

_SUFFIXES = (".msh", ".geo")
_ELLIPSE_TOLERANCE = 1e-9  # every outer node on x1²/a² + x2²/b² = 1 to this, relative
_CORNER_DEGREES = 30.0  # a turn above this at a node of the outer polygon ...
_CORNER_OVER_MEDIAN = 3.0  # ... and above this many times the median turn is a corner
_NEWTON_STEPS = 8
_GAUSS3 = np.polynomial.legendre.leggauss(3)
_GAUSS5 = np.polynomial.legendre.leggauss(5)
_CACHE: dict[tuple[Any, ...], UserDomain] = {}


@dataclass(frozen=True)
class CoreOutline:
    """One rigid core: its facet tag, its group's name and the closed curve of its boundary."""

    tag: int
    name: str
    centre: tuple[float, float]  # area centroid of the region the curve encloses
    area: float
    outline: np.ndarray  # (n, 2), counter-clockwise, the first node not repeated

    @property
    def r_equivalent(self) -> float:
        """The radius of the disc of the same area (the built-in core's r for a circle)."""
        return math.sqrt(self.area / math.pi)


@dataclass(frozen=True, eq=False)
class UserDomain:
    """What the problem needs of a user's domain, computed from the mesh's boundary nodes
    (picklable, identical on every rank)."""

    path: str
    b: float  # the length unit: 1.0 (lengths in the mesh's own units)
    outer_nodes: np.ndarray  # (n, 2) counter-clockwise, P2 midpoints included, in order
    cores: tuple[CoreOutline, ...]
    ellipse: tuple[float, float] | None  # (a, b) of x1²/a² + x2²/b² = 1, or None
    cells: int = 0  # the medium's triangles

    def core_centres(self) -> list[tuple[float, float]]:
        """The cores' centres (their area centroids): the points they turn about."""
        return [c.centre for c in self.cores]

    def estimated_cells(self) -> int:
        """The mesh's cells (known: the file holds them)."""
        return self.cells

    def check_cells(self, max_cells: int) -> None:
        """:class:`InputError` if the mesh has more than ``max_cells`` cells."""
        if self.cells > max_cells:
            raise InputError(
                f"max_cells: mesh file '{self.path}' has {self.cells:,} cells, above the cap of "
                f"{max_cells:,}; raise max_cells if the machine holds that many",
                "max_cells",
            )

    @property
    def perimeter(self) -> float:
        """The exact ellipse perimeter, else the length of the periodic spline (the P of the
        cycle's steps, docs/model.md §6)."""
        if self.ellipse is not None:
            return ellipse_perimeter(*self.ellipse)
        return self._spline_length

    @property
    def r_over_b(self) -> float | None:
        """The first core's equivalent radius over b (None without cores)."""
        return None if not self.cores else self.cores[0].r_equivalent / self.b

    def outer_tangent(self, x: np.ndarray) -> np.ndarray:
        """Unit counter-clockwise tangent τ of the outer curve (Eq. 8) at the curve point nearest
        each column of ``x`` (shape (2 or 3, n)) → (2, n); for the ellipse the built-in formula
        (:func:`hypoflow.fe.geometry.outer_tangent`), bit for bit."""
        if self.ellipse is not None:
            return outer_tangent(x, *self.ellipse)
        t = self._nearest_parameter(np.asarray(x)[:2].T)
        d1 = self._spline(t, 1)
        return (d1 / np.linalg.norm(d1, axis=1)[:, None]).T

    def outer_curvature(self, x: np.ndarray) -> np.ndarray:
        """Curvature (positive where the curve is convex) at the nearest curve point → (n,); for
        the ellipse :func:`hypoflow.fe.geometry.outer_curvature`."""
        if self.ellipse is not None:
            return outer_curvature(x, *self.ellipse)
        t = self._nearest_parameter(np.asarray(x)[:2].T)
        d1, d2 = self._spline(t, 1), self._spline(t, 2)
        cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
        return cross / np.linalg.norm(d1, axis=1) ** 3

    def project_outer(self, points: np.ndarray) -> np.ndarray:
        """The nearest points on the outer curve, (n, 2) → (n, 2): for the ellipse the radial
        scaling the Lagrangian frame puts boundary nodes back with (hypoflow.evolution.frames)."""
        points = np.asarray(points, dtype=float)
        if self.ellipse is not None:
            a, b = self.ellipse
            return points / np.sqrt((points[:, 0] / a) ** 2 + (points[:, 1] / b) ** 2)[:, None]
        return self._spline(self._nearest_parameter(points[:, :2]))

    # -- the periodic spline through the outer nodes, in chord-length parameter
    @functools.cached_property
    def _parameter(self) -> np.ndarray:
        closed = np.vstack([self.outer_nodes, self.outer_nodes[:1]])
        return np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(closed, axis=0), axis=1))])

    @functools.cached_property
    def _spline(self) -> CubicSpline:
        closed = np.vstack([self.outer_nodes, self.outer_nodes[:1]])
        return CubicSpline(self._parameter, closed, axis=0, bc_type="periodic")

    @functools.cached_property
    def _tree(self) -> cKDTree:
        return cKDTree(self.outer_nodes)

    @functools.cached_property
    def _spline_length(self) -> float:
        """∫ |c'(t)| dt, 5-point Gauss on every interval (the spline's own length, not the
        chords')."""
        s, w = _GAUSS5
        t0, t1 = self._parameter[:-1, None], self._parameter[1:, None]
        t = 0.5 * (t0 + t1) + 0.5 * (t1 - t0) * s
        speed = np.linalg.norm(self._spline(t.ravel(), 1), axis=1).reshape(t.shape)
        return float(np.sum(0.5 * (t1 - t0) * speed * w))

    def _nearest_parameter(self, points: np.ndarray) -> np.ndarray:
        """The spline parameter nearest each point: from the nearest node, Newton on
        c'(t)·(c(t) − x) = 0, falling back to Gauss–Newton where the curve bends towards the
        point nearly as much as it is away (deep inside), every step at most one node spacing."""
        _, nearest = self._tree.query(points)
        t = self._parameter[nearest]
        longest = float(np.max(np.diff(self._parameter)))
        for _ in range(_NEWTON_STEPS):
            r = self._spline(t) - points
            d1, d2 = self._spline(t, 1), self._spline(t, 2)
            speed2 = np.sum(d1 * d1, axis=1)
            slope = np.sum(d2 * r, axis=1) + speed2
            slope = np.where(slope > 0.1 * speed2, slope, speed2)
            t = t - np.clip(np.sum(d1 * r, axis=1) / slope, -longest, longest)
        return np.mod(t, self._parameter[-1])


@dataclass(frozen=True)
class UserMesh:
    """A user's gmsh file (``.msh``, or ``.geo`` that gmsh meshes), with second-order geometry."""

    path: Path
    order: int = 2

    def __post_init__(self) -> None:
        object.__setattr__(self, "path", Path(self.path))
        if self.order not in (1, 2):
            raise InputError(f"mesh order must be 1 or 2 (got {self.order!r})", "mesh")

    def domain(self) -> UserDomain:
        """The checked domain (rank-local: every rank reads the file and refuses it alike),
        cached on the file's resolved path, modification time and size."""
        path = self.path
        if path.suffix not in _SUFFIXES:
            _refuse(path, f"not a gmsh file (accepted: {', '.join(_SUFFIXES)})")
        try:
            stat = path.resolve().stat()
            with path.open("rb") as f:
                f.read(1)
        except OSError as exc:
            _refuse(path, f"cannot be read ({exc.strerror or exc.__class__.__name__})")
        key = (str(path.resolve()), stat.st_mtime_ns, stat.st_size, self.order)
        if key not in _CACHE:
            with gmsh_model("user_mesh") as gmsh:
                _load(gmsh, path, self.order)
                raw = _read_boundary(gmsh)
            _CACHE[key] = _domain(path, raw)
        return _CACHE[key]

    def build(
        self, comm: MPI.Comm = MPI.COMM_WORLD
    ) -> tuple[dolfinx.mesh.Mesh, dolfinx.mesh.MeshTags, dolfinx.mesh.MeshTags]:
        """Mesh, cell tags (:data:`MEDIUM`) and facet tags (:data:`OUTER`, ``core_tag(i)``),
        collectively; the file is checked on every rank first (:meth:`domain`), so that a refusal
        is every rank's and none waits for rank 0."""
        from dolfinx.io import gmshio

        domain = self.domain()
        with gmsh_model("user_mesh") as gmsh:
            failure = None
            if comm.rank == 0:
                try:  # the file changed since it was checked: still every rank's refusal
                    _load(gmsh, self.path, self.order)
                    _retag(gmsh, domain)
                except InputError as exc:
                    failure = str(exc)
            failure = comm.bcast(failure, root=0)
            if failure is not None:
                raise InputError(failure, "mesh")
            return gmshio.model_to_mesh(gmsh.model, comm, 0, gdim=2, partitioner=partitioner())[:3]


# -- gmsh
def _load(gmsh, path: Path, order: int) -> None:
    """Read ``path`` into the current model, mesh a ``.geo`` and set the geometry's order (a
    first-order ``.msh`` too); gmsh's failure as one line.  gmsh's stdout goes to stderr (the
    command's stdout is its report)."""
    doing = "read"
    try:
        with _stdout_to_stderr():
            gmsh.merge(str(path))
            if path.suffix == ".geo":
                doing = "mesh"
                gmsh.model.mesh.generate(2)
            orders = [
                gmsh.model.mesh.getElementProperties(t)[2]
                for t in gmsh.model.mesh.getElementTypes(2)
            ]
            if orders and set(orders) != {order}:
                doing = "set the order of"
                gmsh.model.mesh.setOrder(order)
    except Exception as exc:  # gmsh raises plain Exception with its last error
        line = (str(exc).strip().splitlines() or [exc.__class__.__name__])[0]
        _refuse(path, f"gmsh cannot {doing} it ({line})")


@dataclass
class _Raw:
    """What the checks need from gmsh: node coordinates by tag, the corners of the medium's
    cells, and each 1D group's curves and facets (rows v0, v1, midpoint or -1)."""

    xy: np.ndarray
    triangles: np.ndarray
    other_cells: int
    curves: dict[str, list[int]]
    facets: dict[str, np.ndarray]


def _groups(gmsh) -> dict[int, list[tuple[str, list[int]]]]:
    found: dict[int, list[tuple[str, list[int]]]] = {}
    for dim, tag in gmsh.model.getPhysicalGroups():
        name = gmsh.model.getPhysicalName(dim, tag)
        entities = [int(e) for e in gmsh.model.getEntitiesForPhysicalGroup(dim, tag)]
        found.setdefault(dim, []).append((name, entities))
    return found


def _curve_groups(groups: dict[int, list[tuple[str, list[int]]]]) -> dict[str, list[int]]:
    """The 1D groups' curves by name (two groups of one name are one)."""
    curves: dict[str, list[int]] = {}
    for name, entities in groups.get(1, []):
        curves.setdefault(name, []).extend(e for e in entities if e not in curves.get(name, []))
    return curves


def _read_boundary(gmsh) -> _Raw:
    tags, coords, _ = gmsh.model.mesh.getNodes()
    xy = np.zeros((int(tags.max()) + 1 if len(tags) else 1, 2))
    xy[tags.astype(int)] = coords.reshape(-1, 3)[:, :2]
    groups = _groups(gmsh)
    surfaces = sorted({e for _, entities in groups.get(2, []) for e in entities})
    triangles, other = [], 0
    for e in surfaces:
        for kind, _, nodes in zip(*gmsh.model.mesh.getElements(2, e), strict=True):
            *_, count, _, corners = gmsh.model.mesh.getElementProperties(kind)
            if corners != 3:
                other += len(nodes) // count
                continue
            triangles.append(nodes.reshape(-1, count)[:, :3].astype(int))
    curves, facets = _curve_groups(groups), {}
    for name, entities in curves.items():
        rows = []
        for e in entities:
            for kind, _, nodes in zip(*gmsh.model.mesh.getElements(1, e), strict=True):
                count = gmsh.model.mesh.getElementProperties(kind)[3]
                lines = nodes.reshape(-1, count).astype(int)
                mid = lines[:, 2] if count >= 3 else np.full(len(lines), -1)
                rows.append(np.column_stack([lines[:, 0], lines[:, 1], mid]))
        facets[name] = np.vstack(rows) if rows else np.zeros((0, 3), dtype=int)
    cells = np.vstack(triangles) if triangles else np.zeros((0, 3), dtype=int)
    return _Raw(xy, cells, other, curves, facets)


def _retag(gmsh, domain: UserDomain) -> None:
    """The groups renumbered as the problem knows them: every 2D group → :data:`MEDIUM`,
    ``outer`` → :data:`OUTER`, each core → its tag; no other group (model_to_mesh reads them)."""
    groups = _groups(gmsh)
    medium = sorted({e for _, entities in groups.get(2, []) for e in entities})
    curves = _curve_groups(groups)
    gmsh.model.removePhysicalGroups()
    gmsh.model.addPhysicalGroup(2, medium, tag=MEDIUM, name="medium")
    gmsh.model.addPhysicalGroup(1, curves["outer"], tag=OUTER, name="outer")
    for core in domain.cores:
        gmsh.model.addPhysicalGroup(1, curves[core.name], tag=core.tag, name=core.name)


# -- the checks and the description
def _refuse(path: Path | str, what: str) -> NoReturn:
    raise InputError(f"mesh file {str(path)!r}: {what}", "mesh")


def _natural(name: str) -> list[Any]:
    """Sort key: ``core2`` before ``core10``."""
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", name)]


def _domain(path: Path, raw: _Raw) -> UserDomain:
    if not len(raw.triangles):
        _refuse(path, "no 2D physical group with cells (accepted: the medium as a 2D group)")
    if raw.other_cells:
        _refuse(path, f"{raw.other_cells} cells are not triangles (accepted: triangles)")
    cores = _check_names(path, raw)
    _check_overlaps(path, raw)
    loops = {name: _loop(path, name, raw.facets[name]) for name in ["outer", *cores]}
    _check_boundary(path, raw)
    quadratic = bool(np.all(loops["outer"][1] >= 0))
    outer = _ccw(_nodes(raw.xy, loops["outer"]), quadratic)
    _check_smooth(path, raw.xy[loops["outer"][0]])
    outlines = []
    for i, name in enumerate(cores):
        nodes = _ccw(_nodes(raw.xy, loops[name]), quadratic)
        area, centre = _area_centroid(nodes, quadratic)
        outlines.append(CoreOutline(core_tag(i), name, centre, area, nodes))
    _check_inside(path, outer, outlines)
    return UserDomain(
        str(path), 1.0, outer, tuple(outlines), _ellipse(outer), cells=len(raw.triangles)
    )


def _check_names(path: Path, raw: _Raw) -> list[str]:
    """The 1D groups are ``outer`` and cores, each named once; the cores in natural order."""
    names = list(raw.curves)
    for name in names:
        if name != "outer" and not name.startswith("core"):
            _refuse(
                path,
                f"1D physical group {name!r} is neither the outer boundary nor a core "
                "(accepted: 'outer' and names starting with 'core')",
            )
    if "outer" not in names:
        _refuse(
            path,
            "no 1D physical group named 'outer' (accepted: the driven outer boundary as the "
            "group 'outer', each core as a group 'core', 'core1', 'core2', ...)",
        )
    return sorted((n for n in names if n != "outer"), key=_natural)


def _check_overlaps(path: Path, raw: _Raw) -> None:
    """No curve and no facet in two groups (a boundary is driven or a core's, not both)."""
    owner: dict[int, str] = {}
    for name, curves in raw.curves.items():
        for c in curves:
            if owner.setdefault(c, name) != name:
                _refuse(
                    path,
                    f"curve {c} is in both {owner[c]!r} and {name!r} (accepted: each boundary "
                    "curve in one group)",
                )
    seen: dict[tuple[int, int], str] = {}
    for name, facets in raw.facets.items():
        for v0, v1 in np.sort(facets[:, :2], axis=1).tolist():
            if seen.setdefault((v0, v1), name) != name:
                x = raw.xy[[v0, v1]].mean(axis=0)
                _refuse(
                    path,
                    f"a facet at ({x[0]:.4g}, {x[1]:.4g}) is in both {seen[(v0, v1)]!r} and "
                    f"{name!r} (accepted: each boundary facet in one group)",
                )


def _loop(path: Path, name: str, facets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The group's vertices in order along its one closed loop, and the midpoint (or -1) of the
    facet that follows each; refused unless every vertex has two facets and all are connected."""
    accepted = "(accepted: 'outer' and each core one closed curve)"
    if len(facets) < 3:
        _refuse(path, f"{name!r} has {len(facets)} facets, not a closed loop {accepted}")
    ends = facets[:, :2]
    vertices, counts = np.unique(ends, return_counts=True)
    if np.any(counts != 2):
        _refuse(
            path,
            f"{name!r} is not a closed loop ({int(np.sum(counts == 1))} open ends, "
            f"{int(np.sum(counts > 2))} branch points) {accepted}",
        )
    touching: dict[int, list[int]] = {}
    for k, (v0, v1) in enumerate(ends.tolist()):
        touching.setdefault(v0, []).append(k)
        touching.setdefault(v1, []).append(k)
    order, mids, k, v = [], [], 0, int(ends[0, 0])
    visited = np.zeros(len(facets), dtype=bool)
    while not visited[k]:
        visited[k] = True
        v0, v1, mid = facets[k].tolist()
        order.append(v)
        mids.append(mid)
        v = v1 if v0 == v else v0
        k = touching[v][1] if touching[v][0] == k else touching[v][0]
    if not visited.all():
        _refuse(path, f"{name!r} is more than one closed loop {accepted}")
    return np.array(order), np.array(mids)


def _nodes(xy: np.ndarray, loop: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """The loop's geometry nodes in order: each vertex, then the midpoint of the facet after."""
    vertices, mids = loop
    if np.any(mids < 0):
        return xy[vertices]
    return np.column_stack([xy[vertices], xy[mids]]).reshape(-1, 2)


def _check_boundary(path: Path, raw: _Raw) -> None:
    """The mesh's boundary (the facets of one cell) is exactly the groups' facets."""
    edges = np.sort(np.vstack([raw.triangles[:, [i, (i + 1) % 3]] for i in range(3)]), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    boundary = {tuple(e) for e in unique[counts == 1].tolist()}
    grouped = {
        tuple(e): name
        for name, facets in raw.facets.items()
        for e in np.sort(facets[:, :2], axis=1).tolist()
    }
    free = sorted(boundary - grouped.keys())
    if free:
        x = raw.xy[list(free[0])].mean(axis=0)
        _refuse(
            path,
            f"{len(free)} boundary facets (one at ({x[0]:.4g}, {x[1]:.4g})) are in no group "
            "(accepted: every boundary facet in 'outer' or a core's group)",
        )
    inner = sorted(grouped.keys() - boundary)
    if inner:
        x = raw.xy[list(inner[0])].mean(axis=0)
        _refuse(
            path,
            f"{len(inner)} facets of {grouped[inner[0]]!r} (one at ({x[0]:.4g}, {x[1]:.4g})) "
            "are not on the mesh's boundary (accepted: groups of boundary facets only)",
        )


def _check_smooth(path: Path, vertices: np.ndarray) -> None:
    """Refuse a corner of the outer curve: a corner has no tangent for the loading (Eq. 8).  The
    first-order polygon of a smooth curve turns by about 2π/N at each of its N vertices, so a
    corner is a turn above 30° that is also above 3 times the median turn."""
    incoming = vertices - np.roll(vertices, 1, axis=0)
    outgoing = np.roll(vertices, -1, axis=0) - vertices
    cross = incoming[:, 0] * outgoing[:, 1] - incoming[:, 1] * outgoing[:, 0]
    turn = np.degrees(np.abs(np.arctan2(cross, np.sum(incoming * outgoing, axis=1))))
    median = float(np.median(turn))
    worst = int(np.argmax(turn))
    if turn[worst] > max(_CORNER_DEGREES, _CORNER_OVER_MEDIAN * median):
        x = vertices[worst]
        _refuse(
            path,
            f"'outer' has a corner at ({x[0]:.4g}, {x[1]:.4g}) (the boundary turns by "
            f"{turn[worst]:.0f} degrees there, {median:.1f} at the median node): a corner has "
            "no tangent for the loading (accepted: a smooth closed outer curve)",
        )


def _check_inside(path: Path, outer: np.ndarray, cores: list[CoreOutline]) -> None:
    """Every core within the outer curve, no two cores' regions overlapping."""
    for core in cores:
        if not np.all(_inside(core.outline, outer)):
            _refuse(
                path,
                f"{core.name!r} is not inside 'outer' (accepted: cores within the outer curve)",
            )
    for i, first in enumerate(cores):
        for second in cores[i + 1 :]:
            if np.any(_inside(second.outline, first.outline)) or np.any(
                _inside(first.outline, second.outline)
            ):
                _refuse(
                    path,
                    f"{first.name!r} and {second.name!r} overlap (accepted: cores apart, each "
                    "surrounded by the medium)",
                )


def _inside(points: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Points strictly inside the polygon (even–odd rule, ray along +x1)."""
    x, y = points[:, :1], points[:, 1:2]
    x0, y0 = polygon[:, 0], polygon[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    straddles = (y0 > y) != (y1 > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        crossing = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return np.sum(straddles & (x < crossing), axis=1) % 2 == 1


def _segments(nodes: np.ndarray, quadratic: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The loop's pieces (start, midpoint, end): of the P2 node sequence (vertex, midpoint, …),
    or the chords of a first-order one with their midpoints."""
    closed = np.vstack([nodes, nodes[:1]])
    if not quadratic:
        return closed[:-1], 0.5 * (closed[:-1] + closed[1:]), closed[1:]
    return closed[:-1:2], closed[1::2], closed[2::2]


def _area_centroid(nodes: np.ndarray, quadratic: bool) -> tuple[float, tuple[float, float]]:
    """Area and centroid of the region the curve bounds, by Green's theorem on its quadratic
    pieces (3-point Gauss is exact for them): A = ½∮ x1 dx2 − x2 dx1, A x̄1 = ½∮ x1² dx2,
    A x̄2 = −½∮ x2² dx1."""
    start, mid, end = _segments(nodes, quadratic)
    s, w = _GAUSS3
    s = 0.5 * (s + 1.0)
    shape = [(1 - s) * (1 - 2 * s), s * (2 * s - 1), 4 * s * (1 - s)]
    slope = [4 * s - 3, 4 * s - 1, 4 - 8 * s]
    points = [start, end, mid]
    x = sum(p[:, None, :] * n[None, :, None] for p, n in zip(points, shape, strict=True))
    dx = sum(p[:, None, :] * n[None, :, None] for p, n in zip(points, slope, strict=True))
    weight = 0.5 * w[None, :]
    area = float(np.sum(weight * 0.5 * (x[..., 0] * dx[..., 1] - x[..., 1] * dx[..., 0])))
    m1 = float(np.sum(weight * 0.5 * x[..., 0] ** 2 * dx[..., 1]))
    m2 = float(np.sum(weight * -0.5 * x[..., 1] ** 2 * dx[..., 0]))
    return area, (m1 / area, m2 / area)


def _ccw(nodes: np.ndarray, quadratic: bool) -> np.ndarray:
    """The loop counter-clockwise (positive signed area), starting at its first node."""
    if _area_centroid(nodes, quadratic)[0] >= 0:
        return nodes
    # reversed, the P2 sequence v0 m0 v1 … m_last starts at a midpoint: start at v0 again
    return np.roll(nodes[::-1], 1, axis=0)


def _ellipse(nodes: np.ndarray) -> tuple[float, float] | None:
    """(a, b) when every node is on the origin-centred ellipse x1²/a² + x2²/b² = 1 to 1e-9: the
    least-squares fit, rounded to 12 digits (so the built-in a = 1.1 is read as 1.1, and the
    built-in formulas give the built-in loading bit for bit), then checked."""
    squares = nodes**2
    (p, q), *_ = np.linalg.lstsq(squares, np.ones(len(nodes)), rcond=None)
    if not (p > 0 and q > 0):
        return None
    a, b = (float(f"{v:.12g}") for v in (1 / math.sqrt(p), 1 / math.sqrt(q)))
    residual = np.abs(squares[:, 0] / a**2 + squares[:, 1] / b**2 - 1.0)
    return (a, b) if float(np.max(residual)) <= _ELLIPSE_TOLERANCE else None
