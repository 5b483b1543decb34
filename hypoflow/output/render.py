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

__all__ = ["RenderError", "render_case", "render_run_state"]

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
    """One PNG: a scalar field over the gathered mesh, with its colour bar and title."""

    filename: str
    pieces: list[_Piece]
    scalars: str
    bar_title: str
    title: str
    cmap: str = "viridis"
    clim: tuple[float, float] | None = None
    above_color: str | None = None  # colour of the values above clim (shown beside the bar)
    arrows: tuple[np.ndarray, np.ndarray] | None = None  # points, vectors
    outline_where: str | None = None  # cell array: draw the outline of the cells where it is > 0
    log_scale: bool = False
    robust: bool = False  # colours over the 1st-99th percentile, beyond them above/below colours


def _font_file() -> str | None:
    """A TrueType font with Greek letters and ‖ (VTK's own fonts have neither): matplotlib's
    DejaVu Sans; None (VTK's Arial) if it cannot be found."""
    try:
        from matplotlib import font_manager

        return font_manager.findfont("DejaVu Sans", fallback_to_default=False)
    except Exception:  # only the look of the text depends on it
        return None


def _use_font(prop, font_file: str | None) -> None:
    import vtk

    if font_file is not None:
        prop.SetFontFamily(vtk.VTK_FONT_FILE)
        prop.SetFontFile(font_file)


def _draw(picture: _Picture, boundary: np.ndarray, directory: Path) -> Path:
    import pyvista as pv

    ensure_display()
    font_file = _font_file()
    grid = _grid(picture.pieces)
    surface = grid.extract_surface(nonlinear_subdivision=3)
    width = float(np.ptp(surface.points[:, 0]))
    plotter = pv.Plotter(off_screen=True, window_size=list(WINDOW_SIZE))
    try:
        plotter.set_background("white")
        bar = dict(
            title=picture.bar_title,
            color="black",
            vertical=True,
            position_x=0.84,
            position_y=0.12,
            width=0.07,
            height=0.76,
            title_font_size=22,
            label_font_size=18,
            n_labels=6,
            fmt="%.3g",
        )
        clim, above, below = picture.clim, picture.above_color, None
        if picture.robust:
            values = surface[picture.scalars]
            low, high = np.percentile(values, [1, 99])
            if high > low:
                clim = (float(low), float(high))
                if values.max() > high:
                    above = "#ff00ff"
                if values.min() < low:
                    below = "#00ffff"
        if above is not None:
            bar["above_label"] = "above"
        if below is not None:
            bar["below_label"] = "below"
        plotter.add_mesh(
            surface,
            scalars=picture.scalars,
            cmap=picture.cmap,
            clim=clim,
            above_color=above,
            below_color=below,
            scalar_bar_args=bar,
            log_scale=picture.log_scale,
            show_edges=False,
            lighting=False,
        )
        for scalar_bar in plotter.scalar_bars.values():
            _use_font(scalar_bar.GetTitleTextProperty(), font_file)
            _use_font(scalar_bar.GetLabelTextProperty(), font_file)
            _use_font(scalar_bar.GetAnnotationTextProperty(), font_file)
        if picture.outline_where is not None:
            marked = grid.threshold(0.5, scalars=picture.outline_where)
            if marked.n_cells:
                edges = marked.extract_surface(nonlinear_subdivision=3).extract_feature_edges(
                    boundary_edges=True,
                    feature_edges=False,
                    manifold_edges=False,
                    non_manifold_edges=False,
                )
                edges.points[:, 2] = 0.5 * _LIFT
                plotter.add_mesh(edges, color="black", line_width=1.5)
        if picture.arrows is not None:
            points, vectors = picture.arrows
            cloud = pv.PolyData(np.column_stack([points[:, :2], np.full(len(points), 0.2 * _LIFT)]))
            cloud["vectors"] = vectors
            longest = float(np.linalg.norm(vectors, axis=1).max()) or 1.0
            glyphs = cloud.glyph(
                orient="vectors",
                scale="vectors",
                factor=0.9 * width / ARROWS_ACROSS / longest,
                geom=pv.Arrow(tip_length=0.35, tip_radius=0.12, shaft_radius=0.04),
            )
            plotter.add_mesh(glyphs, color="white", lighting=False)
        plotter.add_mesh(_lines(boundary), color="black", line_width=2.5)
        plotter.add_text(
            picture.title, position="upper_edge", font_size=11, color="black", font_file=font_file
        )
        plotter.view_xy()
        plotter.enable_parallel_projection()
        plotter.reset_camera(bounds=surface.bounds)
        plotter.camera.zoom(1.25)
        shift = np.array([0.12 * width, 0.0, 0.0])  # room for the colour bar on the right
        plotter.camera.focal_point = np.array(plotter.camera.focal_point) + shift
        plotter.camera.position = np.array(plotter.camera.position) + shift
        path = Path(directory) / picture.filename
        plotter.screenshot(str(path))
    finally:
        plotter.close()
    return path


def _regular_subset(points: np.ndarray, across: int) -> np.ndarray:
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
    case = f"case {names[0]}, " if names else ""
    nonlocal_ = p.medium == "hypoplastic" and p.l_over_b
    medium = p.medium + (f", ℓ/b = {p.l_over_b:g}" if nonlocal_ else "")
    r_over_b = "none" if p.r_over_b is None else format(p.r_over_b, "g")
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

    ellipticity_piece = None
    if case.ellipticity is not None:
        min_det = case.ellipticity.min_det
        cells = np.arange(_owned_cells(mesh), dtype=np.int32)
        det = min_det.x.array[min_det.function_space.dofmap.list[cells, 0]]
        ellipticity_piece = _mesh_piece(mesh, min_det=det, lost=(det <= 0).astype(float))

    gathered = _gather(
        comm, (du_piece, arrows, norm_piece, ellipticity_piece, _boundary_lines(mesh))
    )

    def draw() -> list[Path]:
        du_pieces, arrow_parts, norm_pieces, ell_pieces, lines = zip(*gathered, strict=True)
        boundary = np.concatenate(lines)
        points = np.concatenate([a[0] for a in arrow_parts])
        vectors = np.concatenate([a[1] for a in arrow_parts])
        pick = _regular_subset(points[:, :2], ARROWS_ACROSS)
        pictures = [
            _Picture(
                "du_mesh.png",
                list(du_pieces),
                "speed",
                "|Δu| / d",
                f"increment |Δu|/d, arrows Δu\n{label}{k_text}",
                arrows=(points[pick], vectors[pick]),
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
            det = np.concatenate([p.cell_data["min_det"] for p in ell_pieces])
            # centred at 0 with the lost side in full: clipped at the most negative value (the
            # positive values are often 10-100 times larger and would wash the lost region out)
            bound = float(-det.min()) if det.min() < 0 else float(np.median(det))
            bound = bound or 1.0
            clipped = det.max() > bound
            lost = case.ellipticity.lost_fraction
            title = (
                f"ellipticity, per cell min over n of det A(n)/σ33²: red < 0 lost "
                f"(outlined), lost area {100 * lost:.3g} %\n{label}{k_text}"
            )
            if clipped:
                title += f"\ncolours clipped at +{bound:.3g} (largest value {det.max():.3g})"
            pictures.append(
                _Picture(
                    "ellipticity.png",
                    list(ell_pieces),
                    "min_det",
                    "min det A / σ33²",
                    title,
                    cmap="RdBu",
                    clim=(-bound, bound),
                    outline_where="lost",
                    above_color="#052060" if clipped else None,
                )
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
    where = f"step {driver.step_index}, {driver.frame} frame\n{_case_label(driver.parameters)}"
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
            ),
            _Picture(
                "trace_sigma.png",
                list(pieces),
                "trace",
                "tr σ, kPa",
                f"tr σ, kPa (< 0: compression), {where}{_extremes(pieces, 'trace')}",
                robust=True,
            ),
        ]
        return [_draw(p, boundary, directory) for p in pictures]

    return _drawn(comm, draw)
