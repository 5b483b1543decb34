"""Pictures of fields on the finite-element mesh itself, drawn with pyvista off screen.

:func:`render_case` draws a solved case (``hypoflow solve --out``): the increment |Δu|/d with
arrows, the regularised norm ‖D‖ of the increment (λ for the nonlocal medium: where the shear
bands are) and the ellipticity map (hypoplastic media).  :func:`render_run_state` draws the state
at the end of a run (``hypoflow run``): void ratio e and tr σ.  Both are collective: every rank
sends its owned cells (points, cells, values) to rank 0, which draws; every rank gets the paths.

Headless rendering.  The stack's VTK (Debian's 9.3) has only the X (GLX) render window: no
EGL or OSMesa build, so ``off_screen`` still needs an X server.  Without ``DISPLAY`` the
drawing rank starts its own ``Xvfb`` once (``-displayfd``: Xvfb picks a free display, so
concurrent runs do not collide), which receives SIGTERM when the process ends (PDEATHSIG);
``pyvista.start_xvfb()`` is not used because it always takes display :99, sleeps 3 s and
leaves the server running after the process.

The core hole and the ellipse are drawn as the mesh's exterior facets (second-order, curved).
"""

from __future__ import annotations

import ctypes
import os
import select
import shutil
import signal
import subprocess
import tempfile
import textwrap
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import dolfinx
import dolfinx.plot
import numpy as np
import ufl
from mpi4py import MPI

from hypoflow.fe.case import STUDY_CASES, CaseParameters, SolvedCase
from hypoflow.fe.media import Hypoplastic
from hypoflow.support import interrupt
from hypoflow.support.collective import on_rank0
from hypoflow.support.errors import HypoflowError

if TYPE_CHECKING:
    from hypoflow.evolution.driver import LoadStepDriver

__all__ = ["RenderError", "render_case", "render_run_state", "render_stopped_state"]

#: pixels of every picture
WINDOW_SIZE = (1200, 1000)
#: height above the plane z = 0 of the outlines (over the field and the arrows' thickness)
_LIFT = 0.05
#: arrows on a regular grid of this many points across the width
ARROWS_ACROSS = 24


class RenderError(HypoflowError):
    """A picture could not be drawn (no X server could be started, VTK failed)."""


def _render_failed(message: str) -> RenderError:
    return RenderError(f"rendering failed: {message}")


# -- a display for VTK ------------------------------------------------------------------------

_xvfb: subprocess.Popen | None = None


def _die_with_parent() -> None:  # runs in the child between fork and exec
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG


def _can_open(display: str) -> bool:
    """Whether Xlib can connect to ``display`` (a stale DISPLAY would make VTK fail)."""
    try:
        xlib = ctypes.CDLL("libX11.so.6")
    except OSError:
        return True  # let VTK try and report
    xlib.XOpenDisplay.restype = ctypes.c_void_p
    xlib.XOpenDisplay.argtypes = [ctypes.c_char_p]
    xlib.XCloseDisplay.argtypes = [ctypes.c_void_p]
    handle = xlib.XOpenDisplay(display.encode())
    if not handle:
        return False
    xlib.XCloseDisplay(handle)
    return True


def ensure_display(timeout: float = 20.0) -> str:
    """An X display for VTK's render window: ``DISPLAY`` if set and reachable, else a private
    ``Xvfb`` started now (once per process), which ends with the process; ``DISPLAY`` is set to
    it.  Returns the display's name."""
    global _xvfb
    if os.environ.get("DISPLAY") and _can_open(os.environ["DISPLAY"]):
        return os.environ["DISPLAY"]
    executable = shutil.which("Xvfb")
    if executable is None:
        raise RenderError("no X display (DISPLAY is unset) and no Xvfb to start one: install xvfb")
    read, write = os.pipe()
    log = tempfile.TemporaryFile()  # Xvfb's messages: a pipe nobody reads would block it
    try:
        _xvfb = subprocess.Popen(
            [
                executable,
                "-displayfd",
                str(write),
                "-screen",
                "0",
                "1600x1400x24",
                "-nolisten",
                "tcp",
                "-noreset",
            ],
            pass_fds=(write,),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=log,
            preexec_fn=_die_with_parent,
            # its own process group: a terminal's Ctrl-C interrupts hypoflow, which then stops
            # drawing (hypoflow.support.interrupt), and does not pull the display from under VTK
            start_new_session=True,
        )
    finally:
        os.close(write)
    number = b""
    try:
        while not number.endswith(b"\n"):
            ready, _, _ = select.select([read], [], [], timeout)
            chunk = os.read(read, 16) if ready else b""
            if not chunk:
                break
            number += chunk
    finally:
        os.close(read)
    if not number.strip().isdigit():
        _xvfb.kill()
        _xvfb.wait()
        _xvfb = None
        log.seek(0)
        message = log.read().decode(errors="replace").strip().splitlines()[-3:]
        log.close()
        raise RenderError(f"Xvfb did not start within {timeout:g} s: {' / '.join(message)}")
    log.close()
    os.environ["DISPLAY"] = f":{number.decode().strip()}"
    return os.environ["DISPLAY"]


# -- the pieces of every rank, gathered on rank 0 ------------------------------------------------


@dataclass
class _Piece:
    """VTK arrays of this rank's owned cells, with point or cell values."""

    topology: np.ndarray  # (cells, 1 + nodes): VTK's count-prefixed connectivity
    cell_types: np.ndarray
    x: np.ndarray  # (points, 3)
    point_data: dict[str, np.ndarray] = field(default_factory=dict)
    cell_data: dict[str, np.ndarray] = field(default_factory=dict)


def _owned_cells(mesh: dolfinx.mesh.Mesh) -> int:
    return mesh.topology.index_map(mesh.topology.dim).size_local


def _space_piece(V: dolfinx.fem.FunctionSpace, **point_data: np.ndarray) -> _Piece:
    """The owned cells of a Lagrange space on its dof coordinates; ``point_data`` by local dof."""
    topology, cell_types, x = dolfinx.plot.vtk_mesh(V)
    n = _owned_cells(V.mesh)
    point_data = {name: np.asarray(values) for name, values in point_data.items()}
    return _Piece(topology.reshape(n, -1), cell_types, x, point_data=point_data)


def _mesh_piece(mesh: dolfinx.mesh.Mesh, **cell_data: np.ndarray) -> _Piece:
    """The owned cells of the mesh on its (curved) geometry; ``cell_data`` by owned cell."""
    topology, cell_types, x = dolfinx.plot.vtk_mesh(mesh)
    n = _owned_cells(mesh)
    cell_data = {name: np.asarray(values) for name, values in cell_data.items()}
    return _Piece(topology.reshape(n, -1), cell_types, x, cell_data=cell_data)


def _boundary_lines(mesh: dolfinx.mesh.Mesh) -> np.ndarray:
    """This rank's exterior facets (outer ellipse and core), as polylines through the facet's
    geometry nodes: (facets, nodes, 3), the midside node of a curved facet in the middle."""
    tdim = mesh.topology.dim
    mesh.topology.create_connectivity(tdim - 1, tdim)
    facets = dolfinx.mesh.exterior_facet_indices(mesh.topology)
    n_owned = mesh.topology.index_map(tdim - 1).size_local
    facets = facets[facets < n_owned].astype(np.int32)
    nodes = dolfinx.cpp.mesh.entities_to_geometry(mesh._cpp_object, tdim - 1, facets, False)
    if nodes.shape[1] == 3:  # dolfinx orders an edge's nodes (v0, v1, midpoint)
        nodes = nodes[:, [0, 2, 1]]
    return mesh.geometry.x[nodes]


def _grid(pieces: list[_Piece]):
    """One pyvista grid of every rank's piece (rank 0).  Pieces with cell data only are on the
    mesh's geometry: their points shared by ranks are merged, so that the grid is connected
    across the partition (outlines of cell sets have no seams)."""
    import pyvista as pv

    offset, topologies, xs = 0, [], []
    for piece in pieces:
        t = piece.topology.copy()
        t[:, 1:] += offset
        topologies.append(t)
        xs.append(piece.x)
        offset += len(piece.x)
    topology, x = np.concatenate(topologies), np.concatenate(xs)
    if len(pieces) > 1 and not pieces[0].point_data:
        scale = float(np.abs(x).max()) or 1.0
        x, inverse = np.unique(np.round(x / scale, 10), axis=0, return_inverse=True)
        x = x * scale
        topology[:, 1:] = inverse.reshape(-1)[topology[:, 1:]]
    grid = pv.UnstructuredGrid(topology.ravel(), np.concatenate([p.cell_types for p in pieces]), x)
    for name in pieces[0].point_data:
        grid.point_data[name] = np.concatenate([p.point_data[name] for p in pieces])
    for name in pieces[0].cell_data:
        grid.cell_data[name] = np.concatenate([p.cell_data[name] for p in pieces])
    return grid


def _lines(segments: np.ndarray):
    import pyvista as pv

    n, k, _ = segments.shape
    cells = np.hstack([np.full((n, 1), k), np.arange(n * k).reshape(n, k)]).ravel()
    points = segments.reshape(-1, 3).copy()
    points[:, 2] = _LIFT  # in front of the surface (z = 0), seen from +z
    return pv.PolyData(points, lines=cells)


# -- drawing (rank 0) ---------------------------------------------------------------------------


@dataclass
class _Picture:
    """One PNG: a scalar field over the gathered mesh, with its colour bar, axes and title."""

    filename: str
    pieces: list[_Piece]
    scalars: str
    bar_title: str
    title: str
    cmap: str = "viridis"
    clim: tuple[float, float] | None = None
    above_color: str | None = None  # colour of the values above clim (the bar's end)
    arrows: tuple[np.ndarray, np.ndarray] | None = None  # points, vectors
    outline_where: str | None = None  # cell array: draw the outline of the cells where it is > 0
    log_scale: bool = False
    robust: bool = False  # colours over the 1st-99th percentile, beyond them above/below colours
    edges: bool = False  # draw the cells' (curved) edges
    mark: tuple[float, float] | None = None  # a point to mark (where a run stopped)


#: the largest mesh whose cells' edges are drawn (beyond, they would only darken the picture)
MAX_EDGES_CELLS = 20_000
#: the PNG's resolution; WINDOW_SIZE / DPI is the figure's size in inches
DPI = 150
#: the field's image, in pixels along the domain's height (drawn by VTK, placed by matplotlib)
_IMAGE_HEIGHT = 1400
#: room around the domain, as a fraction of its size (the outline's width must not be cut)
_PAD = 0.02


def _colour_range(picture: _Picture, values: np.ndarray):
    """``(clim, above, below)``: the colour limits and the colours of the values beyond them."""
    clim, above, below = picture.clim, picture.above_color, None
    if picture.log_scale:
        values = values[values > 0]
    if clim is None:
        clim = (float(values.min()), float(values.max()))
    if picture.robust:
        low, high = np.percentile(values, [1, 99])
        if high - low > 1e-9 * max(abs(low), abs(high)):  # not a constant field
            clim = (float(low), float(high))
            above = "#ff00ff" if values.max() > high else None
            below = "#00ffff" if values.min() < low else None
    if clim[1] - clim[0] <= 1e-9 * max(abs(clim[0]), abs(clim[1])):
        # a constant field (to round-off): one colour, a bar of some width around it
        middle = 0.5 * (clim[0] + clim[1])
        pad = abs(middle) * 0.01 or 1.0
        clim = (middle - pad, middle + pad)
    return clim, above, below


def _field_image(
    picture: _Picture, grid, boundary: np.ndarray, clim, above, below, extent
) -> np.ndarray:
    """The field drawn by VTK over exactly ``extent`` (x0, x1, y0, y1), as RGB pixels."""
    import pyvista as pv

    surface = grid.extract_surface(nonlinear_subdivision=3)
    (x0, x1, y0, y1) = extent
    height = _IMAGE_HEIGHT
    width = int(round(height * (x1 - x0) / (y1 - y0)))
    plotter = pv.Plotter(off_screen=True, window_size=[width, height])
    try:
        plotter.set_background("white")
        plotter.add_mesh(
            surface,
            scalars=picture.scalars,
            cmap=picture.cmap,
            clim=clim,
            above_color=above,
            below_color=below,
            log_scale=picture.log_scale,
            show_scalar_bar=False,
            show_edges=False,
            lighting=False,
        )
        if picture.edges and grid.n_cells <= MAX_EDGES_CELLS:
            # each cell on its own: all its (curved) edges are boundary edges
            edges = (
                grid.separate_cells()
                .extract_surface(nonlinear_subdivision=2)
                .extract_feature_edges(
                    boundary_edges=True,
                    feature_edges=False,
                    manifold_edges=False,
                    non_manifold_edges=False,
                )
            )
            edges.points[:, 2] = 0.3 * _LIFT
            plotter.add_mesh(edges, color="#404040", line_width=1.0, opacity=0.6)
        if picture.outline_where is not None:
            marked = grid.threshold(0.5, scalars=picture.outline_where)
            if marked.n_cells:
                outline = marked.extract_surface(nonlinear_subdivision=3).extract_feature_edges(
                    boundary_edges=True,
                    feature_edges=False,
                    manifold_edges=False,
                    non_manifold_edges=False,
                )
                outline.points[:, 2] = 0.5 * _LIFT
                plotter.add_mesh(outline, color="black", line_width=2.0)
        if picture.arrows is not None:
            points, vectors = picture.arrows
            cloud = pv.PolyData(np.column_stack([points[:, :2], np.full(len(points), 0.2 * _LIFT)]))
            cloud["vectors"] = vectors
            longest = float(np.linalg.norm(vectors, axis=1).max()) or 1.0
            glyphs = cloud.glyph(
                orient="vectors",
                scale="vectors",
                factor=0.9 * (x1 - x0) / ARROWS_ACROSS / longest,
                geom=pv.Arrow(tip_length=0.35, tip_radius=0.12, shaft_radius=0.04),
            )
            plotter.add_mesh(glyphs, color="white", lighting=False)
        plotter.add_mesh(_lines(boundary), color="black", line_width=3.0)
        plotter.enable_parallel_projection()
        centre = np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.0])
        plotter.camera.focal_point = centre
        plotter.camera.position = centre + np.array([0.0, 0.0, 10.0])
        plotter.camera.up = (0.0, 1.0, 0.0)
        plotter.camera.parallel_scale = 0.5 * (y1 - y0)  # the window's half height, exactly
        plotter.reset_camera_clipping_range()
        return np.asarray(plotter.screenshot(return_img=True))
    finally:
        plotter.close()


def field_figure(picture: _Picture, image: np.ndarray, extent, clim, above, below):
    """The matplotlib figure of a field's image: axes x1/b and x2/b (the length scale), the colour
    bar with round ticks (1, 2, 5 times the decades on a log scale), the title above; the figure
    WINDOW_SIZE[0] pixels wide at DPI and as high as the domain's aspect needs, without margins
    beyond the labels."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.colors as mcolors
    import matplotlib.pyplot as plt
    from matplotlib import ticker

    cmap = plt.get_cmap(picture.cmap).copy()
    extend = {(False, False): "neither", (True, False): "max", (False, True): "min"}.get(
        (above is not None, below is not None), "both"
    )
    if above is not None:
        cmap.set_over(above)
    if below is not None:
        cmap.set_under(below)
    norm = mcolors.LogNorm(*clim) if picture.log_scale else mcolors.Normalize(*clim)
    # inches: the axes' labels on the left and below, the colour bar and its label on the right
    width = WINDOW_SIZE[0] / DPI
    left, bottom, right, gap, bar_width = 0.8, 0.6, 1.35, 0.25, 0.22
    axes_width = width - left - right
    axes_height = axes_width * (extent[3] - extent[2]) / (extent[1] - extent[0])
    title_height = 0.2 + 0.165 * (picture.title.count("\n") + 1)
    height = bottom + axes_height + title_height
    fig = plt.figure(figsize=(width, height), dpi=DPI)
    ax = fig.add_axes((left / width, bottom / height, axes_width / width, axes_height / height))
    ax.imshow(image, extent=extent, origin="upper", interpolation="antialiased")
    ax.set_aspect("equal")
    ax.set_xlabel("x1 / b")
    ax.set_ylabel("x2 / b")
    ax.set_title(picture.title, fontsize=8.5, loc="left")
    if picture.mark is not None:
        ax.plot(*picture.mark, "x", color="red", ms=12, mew=2.5, label="where the run stopped")
        ax.legend(loc="lower left", fontsize=9, framealpha=0.85)
    cax = fig.add_axes(
        (
            (left + axes_width + gap) / width,
            bottom / height,
            bar_width / width,
            axes_height / height,
        )
    )
    bar = fig.colorbar(matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap), cax=cax, extend=extend)
    if picture.log_scale:
        cax.yaxis.set_major_locator(ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
        cax.yaxis.set_major_formatter(ticker.FuncFormatter(lambda v, _: f"{v:g}"))
        cax.yaxis.set_minor_formatter(ticker.NullFormatter())
    bar.set_label(picture.bar_title)
    return fig


def _save(fig, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=DPI)
    plt.close(fig)


def _draw(picture: _Picture, boundary: np.ndarray, directory: Path) -> Path:
    ensure_display()
    grid = _grid(picture.pieces)
    values = np.asarray(
        grid.point_data[picture.scalars]
        if picture.scalars in grid.point_data
        else grid.cell_data[picture.scalars]
    )
    clim, above, below = _colour_range(picture, values)
    low, high = (
        boundary[..., :2].reshape(-1, 2).min(axis=0),
        boundary[..., :2].reshape(-1, 2).max(axis=0),
    )
    pad = _PAD * float(np.max(high - low))
    extent = (low[0] - pad, high[0] + pad, low[1] - pad, high[1] + pad)
    image = _field_image(picture, grid, boundary, clim, above, below, extent)
    path = Path(directory) / picture.filename
    _save(field_figure(picture, image, extent, clim, above, below), path)
    return path


def regular_subset(points: np.ndarray, across: int) -> np.ndarray:
    """Indices of the points nearest to the nodes of a square grid of ``across`` nodes over the
    points' width (grid nodes with no point within half a spacing are skipped)."""
    from scipy.spatial import cKDTree

    low, high = points.min(axis=0), points.max(axis=0)
    spacing = (high[0] - low[0]) / across
    gx = np.arange(low[0] + spacing / 2, high[0], spacing)
    gy = np.arange(low[1] + spacing / 2, high[1], spacing)
    nodes = np.stack(np.meshgrid(gx, gy), axis=-1).reshape(-1, 2)
    distance, nearest = cKDTree(points).query(nodes)
    return np.unique(nearest[distance < spacing / 2])


def _gather(comm: MPI.Comm, item: Any) -> list | None:
    return comm.gather(item, root=0)


def _case_label(p: CaseParameters) -> str:
    names = [n for n, (a, r) in STUDY_CASES.items() if (a, r) == (p.a_over_b, p.r_over_b)]
    study_core = p.cores is None and p.mesh is None and p.core_shape == "circle"
    case = f"case {names[0]}, " if names and study_core else ""
    nonlocal_ = p.medium == "hypoplastic" and p.l_over_b
    medium = p.medium + (f", ℓ/b = {p.l_over_b:g}" if nonlocal_ else "")
    if p.medium == "polar":
        medium += f", d50/b = {p.d50_over_b:g}, {p.coupling}, {p.wall_rotation} walls"
    if p.mesh is not None:
        return f"mesh {Path(p.mesh).name}, {medium}"
    if p.cores is not None:
        return f"a/b = {p.a_over_b:g}, cores of {Path(p.cores).name}, {medium}, h = {p.h:g}"
    r_over_b = "none" if p.r_over_b is None else format(p.r_over_b, "g")
    if p.core_shape == "ellipse":
        r_over_b += f", elliptic core R = {p.core_aspect:g} at {p.core_angle_deg:g}°"
    return f"{case}a/b = {p.a_over_b:g}, r/b = {r_over_b}, {medium}, h = {p.h:g}"


def _interpolated(expr: Any, V: dolfinx.fem.FunctionSpace) -> dolfinx.fem.Function:
    f = dolfinx.fem.Function(V)
    f.interpolate(dolfinx.fem.Expression(expr, V.element.interpolation_points()))
    f.x.scatter_forward()
    return f


def _strain_rate_norm(case: SolvedCase) -> tuple[dolfinx.fem.Function, str, str]:
    """‖D‖ of the increment (the hypoplastic medium's, with Δε33 and δ), or λ (nonlocal),
    over d/b, on P2 (λ, exact) or DG2; the colour bar's title and the title's description."""
    problem = case.problem
    medium = problem.medium
    scale = problem.d / problem.geometry.b
    mesh = problem.mesh
    if isinstance(medium, Hypoplastic) and medium.nonlocal_:
        V = dolfinx.fem.functionspace(mesh, ("Lagrange", 2))
        return (
            _interpolated(problem.extras[0] / scale, V),
            "λ / (d/b)",
            "nonlocal norm λ of the increment (λ − ℓ²Δλ = ‖D‖)",
        )
    V = dolfinx.fem.functionspace(mesh, ("DG", 2))
    if isinstance(medium, Hypoplastic):
        norm = medium.local_norm(problem.grad_du, problem.extras)  # with D33 and δ
        what = "‖D‖ = √(tr D² + δ²) of the increment (D33 = Δε33 included)"
    else:
        D = ufl.sym(problem.grad_du)
        norm = ufl.sqrt(ufl.inner(D, D))
        what = "‖D‖ = √(tr D²) of the increment"
    return _interpolated(norm / scale, V), "‖D‖ / (d/b)", what


def render_case(
    case: SolvedCase, directory: Path, du: dolfinx.fem.Function | None = None
) -> list[Path]:
    """PNGs of a solved case on its mesh, in ``directory`` (collective; rank 0 draws, every rank
    returns the paths):

    * ``du_mesh.png``: |Δu|/d on the P2 mesh, Δu as arrows;
    * ``strain_rate_norm.png``: ‖D‖/(d/b) of the increment (the medium's regularised norm, with
      Δε33), or λ/(d/b) for the nonlocal medium (where the shear bands are), log scale;
    * ``ellipticity.png`` (hypoplastic media only): per cell min det A/σ33², a diverging map
      centred at 0 (red: lost), the lost cells outlined.

    ``du`` is ``case.problem.increment()`` if already computed.  Raises :class:`RenderError`
    on every rank if drawing fails."""
    problem = case.problem
    mesh, comm = problem.mesh, problem.mesh.comm
    label = _case_label(case.parameters)
    k = case.summary.reduction_coefficient
    k_text = f", k = {k:.5f}" if k is not None else ""

    du = problem.increment() if du is None else du
    du.x.scatter_forward()
    values = du.x.array.reshape(-1, 2)
    speed = np.linalg.norm(values, axis=1) / problem.d
    n_owned = problem.V.dofmap.index_map.size_local
    x_owned = problem.V.tabulate_dof_coordinates()[:n_owned]
    arrows = (x_owned, np.hstack([values[:n_owned] / problem.d, np.zeros((n_owned, 1))]))
    du_piece = _space_piece(problem.V, speed=speed)

    norm, norm_name, norm_what = _strain_rate_norm(case)
    norm_piece = _space_piece(norm.function_space, norm=np.maximum(norm.x.array, 1e-12))

    ellipticity_piece, long_waves, lost_area = None, None, None
    if case.ellipticity is not None:
        ellipticity, long_waves = _ellipticity_shown(case)
        lost_area = ellipticity.lost_fraction
        cells = np.arange(_owned_cells(mesh), dtype=np.int32)
        min_det = ellipticity.min_det
        det = min_det.x.array[min_det.function_space.dofmap.list[cells, 0]]
        short = case.ellipticity.min_det
        short_det = short.x.array[short.function_space.dofmap.list[cells, 0]]
        ellipticity_piece = _mesh_piece(
            mesh, min_det=det, lost=(det <= 0).astype(float), short_det=short_det
        )

    gathered = _gather(
        comm, (du_piece, arrows, norm_piece, ellipticity_piece, _boundary_lines(mesh))
    )

    def draw() -> list[Path]:
        du_pieces, arrow_parts, norm_pieces, ell_pieces, lines = zip(*gathered, strict=True)
        boundary = np.concatenate(lines)
        points = np.concatenate([a[0] for a in arrow_parts])
        vectors = np.concatenate([a[1] for a in arrow_parts])
        pick = regular_subset(points[:, :2], ARROWS_ACROSS)
        pictures = [
            _Picture(
                "du_mesh.png",
                list(du_pieces),
                "speed",
                "|Δu| / d",
                f"increment |Δu|/d, arrows Δu, {_edges_note(du_pieces)}\n{label}{k_text}",
                arrows=(points[pick], vectors[pick]),
                edges=True,
            ),
            _Picture(
                "strain_rate_norm.png",
                list(norm_pieces),
                "norm",
                f"{norm_name}, log",
                f"{norm_what}, over d/b\n{label}{k_text}",
                cmap="magma",
                log_scale=True,
            ),
        ]
        if ell_pieces[0] is not None:
            pictures.append(
                _ellipticity_picture(list(ell_pieces), long_waves, lost_area, label + k_text)
            )
        return [_draw(p, boundary, directory) for p in pictures]

    return _drawn(comm, draw)


def _drawn(comm: MPI.Comm, draw) -> list[Path]:
    """``draw()`` on rank 0 with SIGINT and SIGTERM deferred to its end (VTK swallows the
    ``KeyboardInterrupt`` raised inside its imports and draws on without the module), then the
    interruption raised on every rank (collective; a second signal stops at once)."""
    with interrupt.Deferred(check_at_exit=False):
        interrupt.phase("render")
        paths = on_rank0(comm, draw, failure=_render_failed)
    interrupt.check("while rendering", comm)
    return paths


def _edges_note(pieces) -> str:
    cells = sum(len(p.topology) for p in pieces)
    if cells <= MAX_EDGES_CELLS:
        return f"the mesh's {cells:,} cells drawn"
    return f"{cells:,} cells (too many to draw)"


def _ellipticity_shown(case: SolvedCase):
    """The ellipticity map that decides well-posedness (collective): the case's for the local
    law; for the regularised medium, whose short-wave tangent (λ held) is elliptic by
    construction, the long-wave one (docs/model.md §7), and True."""
    from hypoflow.fe.diagnostics import ellipticity_map

    medium = case.problem.medium
    if not (isinstance(medium, Hypoplastic) and medium.nonlocal_):
        return case.ellipticity, False
    sigma33 = case.parameters.sigma33_kpa * 1e-3
    return ellipticity_map(case.problem, sigma33, long_waves=True), True


def _ellipticity_picture(
    pieces: list[_Piece], long_waves: bool, lost_area: float, label: str
) -> _Picture:
    """Per cell min over n of det A(n)/σ33², a diverging map centred at 0 (red: lost), the lost
    cells outlined; for the regularised medium the long-wave map, with the short-wave range."""
    det = np.concatenate([p.cell_data["min_det"] for p in pieces])
    # centred at 0 with the lost side in full: clipped at the most negative value (the positive
    # values are often 10-100 times larger and would wash the lost region out)
    bound = float(-det.min()) if det.min() < 0 else float(np.median(det))
    bound = bound or 1.0
    clipped = det.max() > bound
    lost = 100 * lost_area
    if long_waves:
        short = np.concatenate([p.cell_data["short_det"] for p in pieces])
        title = (
            "ellipticity for long waves (≫ ℓ: the local tangent, ‖D‖ of the increment), per cell "
            f"min over n of det A(n)/σ33²;\nred < 0 (outlined, {lost:.3g} % of the area): "
            "unstable for waves longer than about 100 ℓ, so ℓ decides there;\nshort waves "
            f"(λ held): min det A/σ33² = {short.min():.4g} to {short.max():.4g}, elliptic "
            f"everywhere\n{label}"
        )
    else:
        title = (
            "ellipticity, per cell min over n of det A(n)/σ33²: red < 0 lost (outlined, "
            f"{lost:.3g} % of the area)\n{label}"
        )
    if clipped:
        title += f"\ncolours clipped at +{bound:.3g} (largest value {det.max():.3g})"
    return _Picture(
        "ellipticity.png",
        pieces,
        "min_det",
        "min det A / σ33²" + (" (long waves)" if long_waves else ""),
        title,
        cmap="RdBu",
        clim=(-bound, bound),
        outline_where="lost",
        above_color="#052060" if clipped else None,
    )


def _extremes(pieces: list[_Piece], name: str) -> str:
    values = np.concatenate([p.point_data[name] for p in pieces])
    return (
        f"\ncolours: 1st to 99th percentile; all values {values.min():.4g} to {values.max():.4g}"
        " (DG1 projection)"
    )


def render_run_state(driver: LoadStepDriver, directory: Path) -> list[Path]:
    """PNGs of the state at the driver's current step, in ``directory`` (collective; rank 0 draws,
    every rank returns the paths): ``void_ratio.png`` (e) and ``trace_sigma.png`` (tr σ, kPa), the
    quadrature state L²-projected onto DG1 (:class:`hypoflow.evolution.state.StateProjection`), on
    the current mesh (moved, in the Lagrangian frame).  The viscous medium has no state: returns
    ``[]``.  Raises :class:`RenderError` on every rank if drawing fails."""
    where = f"step {driver.step_index}, {driver.frame} frame"
    return _render_state(driver, directory, where)


def render_stopped_state(driver: LoadStepDriver, directory: Path, summary: dict) -> list[Path]:
    """The pictures of :func:`render_run_state` for a run that stopped on an error (``summary``
    of the steps done, ``stopped`` "error"): the last state it reached, the point where it
    stopped marked (an inadmissible state's, ``summary["stop"]["point"]``), the error in the
    title; what a user needs to see to understand the stop.  ``[]`` for any other stop
    (an interrupted run is left alone)."""
    if summary.get("stopped") != "error":
        return []
    stop = summary.get("stop") or {}
    point = stop.get("point")
    mark = (float(point[0]), float(point[1])) if point else None
    # the error's own sentence, on lines as wide as the title's others
    error = textwrap.fill(str(summary.get("error", "")).split(";")[0], 115, max_lines=3)
    where = (
        f"the last state, step {driver.step_index}, {driver.frame} frame: the run stopped in step "
        f"{stop.get('step', driver.step_index + 1)}\n{error}"
    )
    return _render_state(driver, directory, where, mark)


def _render_state(
    driver: LoadStepDriver,
    directory: Path,
    where: str,
    mark: tuple[float, float] | None = None,
) -> list[Path]:
    if driver.state is None:
        return []
    from hypoflow.evolution.state import StateProjection

    projection = StateProjection(driver.state)
    try:
        sigma_kpa, void_ratio = projection.update()
        sigma_kpa.x.scatter_forward()
        void_ratio.x.scatter_forward()
        s = sigma_kpa.x.array.reshape(-1, 4)  # sigma11, sigma22, sigma12, sigma33
        trace = s[:, 0] + s[:, 1] + s[:, 3]
        piece = _space_piece(void_ratio.function_space, e=void_ratio.x.array.copy(), trace=trace)
    finally:
        projection.destroy()
    mesh, comm = driver.mesh, driver.comm
    where = f"{where}\n{_case_label(driver.parameters)}"
    gathered = _gather(comm, (piece, _boundary_lines(mesh)))

    def draw() -> list[Path]:
        pieces, lines = zip(*gathered, strict=True)
        boundary = np.concatenate(lines)
        pictures = [
            _Picture(
                "void_ratio.png",
                list(pieces),
                "e",
                "e",
                f"void ratio e, {where}{_extremes(pieces, 'e')}",
                robust=True,
                mark=mark,
            ),
            _Picture(
                "trace_sigma.png",
                list(pieces),
                "trace",
                "tr σ, kPa",
                f"tr σ, kPa (< 0: compression), {where}{_extremes(pieces, 'trace')}",
                robust=True,
                mark=mark,
            ),
        ]
        return [_draw(p, boundary, directory) for p in pictures]

    return _drawn(comm, draw)
