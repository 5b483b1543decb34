"""Result files of a solved case: fields for ParaView, a PNG of Δu, and the summary as JSON.

Everything is written into ``DIR.partial`` and renamed to ``DIR`` once complete
(:class:`hypoflow.support.resultdir.ResultDirectory`), so an interrupted or failed command never
leaves a result directory that looks finished.
"""

from __future__ import annotations

import sys
from pathlib import Path

import dolfinx
import dolfinx.io
import numpy as np
from mpi4py import MPI

from hypoflow.fe.case import SolvedCase
from hypoflow.fe.media import Hypoplastic
from hypoflow.output.extras import ExtraFields
from hypoflow.output.render import ARROWS_ACROSS, RenderError, regular_subset, render_case
from hypoflow.support import strictjson
from hypoflow.support.collective import on_rank0
from hypoflow.support.resultdir import ResultDirectory

__all__ = ["plot_increment", "render_pictures", "write_case", "write_json"]


def render_pictures(render, *args) -> list[Path]:
    """``render(*args)`` (a collective function of :mod:`hypoflow.output.render`); without an X
    server the result files go on without their pictures, with a warning (every rank meets the
    :class:`RenderError` alike)."""
    try:
        return render(*args)
    except RenderError as exc:
        if MPI.COMM_WORLD.rank == 0:
            print(f"hypoflow: warning: no field pictures: {exc}", file=sys.stderr)
        return []


def write_json(path: Path, value) -> None:
    """``value`` as strict JSON in ``path`` (rank 0 only)."""
    Path(path).write_text(strictjson.dumps(value, indent=2) + "\n")


def _fields(case: SolvedCase, du: dolfinx.fem.Function, out: Path) -> None:
    problem = case.problem
    mesh, comm = problem.mesh, problem.mesh.comm
    with dolfinx.io.VTXWriter(comm, out / "du.bp", [du], engine="BP4") as writer:
        writer.write(0.0)
    # stress increment (in-plane, the liquid: its stress) and the extra fields, in DG1
    T1 = dolfinx.fem.functionspace(mesh, ("DG", 1, (2, 2)))
    dsigma = dolfinx.fem.Function(T1, name="dsigma")
    stress = problem.medium.stress(problem.grad_du, problem.extras)
    dsigma.interpolate(dolfinx.fem.Expression(stress, T1.element.interpolation_points()))
    Q1 = dolfinx.fem.functionspace(mesh, ("DG", 1))
    # λ or Δθ as the medium sees them (Δθ on a rough core is an expression of θ_w and ω)
    fields = [(field.name, field) for field in ExtraFields(problem).update()]
    if isinstance(problem.medium, Hypoplastic):  # Δε33, condensed at the points, sampled on DG1
        fields.insert(
            0,
            (
                "deps33",
                dolfinx.fem.Expression(
                    problem.medium.d33(problem.grad_du, problem.extras),
                    Q1.element.interpolation_points(),
                ),
            ),
        )
    extras = []
    for name, field in fields:
        extras.append(dolfinx.fem.Function(Q1, name=name))
        extras[-1].interpolate(field)
    with dolfinx.io.VTXWriter(comm, out / "dsigma.bp", [dsigma, *extras], engine="BP4") as writer:
        writer.write(0.0)
    # the misalignment of each stress with D per cell (docs/model.md §11; NaN where undefined)
    with dolfinx.io.XDMFFile(comm, out / "alignment.xdmf", "w") as xdmf:
        xdmf.write_mesh(mesh)
        for angle in case.alignment.maps.values():
            xdmf.write_function(angle)
    if case.ellipticity is not None:
        with dolfinx.io.XDMFFile(comm, out / "ellipticity.xdmf", "w") as xdmf:
            xdmf.write_mesh(mesh)
            xdmf.write_function(case.ellipticity.min_det)
            xdmf.write_function(case.ellipticity.normal_deg)


def plot_increment(case: SolvedCase, path: Path, du: dolfinx.fem.Function | None = None) -> None:
    """|Δu|/d as colour and Δu as arrows, the core in grey (collective; rank 0 draws)."""
    problem = case.problem
    comm = problem.mesh.comm
    du = problem.increment() if du is None else du
    n_owned = problem.V.dofmap.index_map.size_local
    xy = problem.V.tabulate_dof_coordinates()[:n_owned, :2]
    values = du.x.array.reshape(-1, 2)[:n_owned]
    gathered = comm.gather((xy, values), root=0)
    on_rank0(comm, _draw_increment, case, path, gathered)


def _draw_increment(case: SolvedCase, path: Path, gathered: list) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import MaxNLocator
    from matplotlib.tri import Triangulation

    problem = case.problem
    xy = np.concatenate([part[0] for part in gathered])
    values = np.concatenate([part[1] for part in gathered])
    from matplotlib.path import Path as Curve

    from hypoflow.output.figures import core_outlines, outer_curve

    g = problem.geometry
    # the cores as they are: at the problem's centres (cores that moved), the start's angles
    drawings = core_outlines(g, _placement(problem))
    tri = Triangulation(xy[:, 0], xy[:, 1])
    centroid = xy[tri.triangles].mean(axis=1)
    outer = outer_curve(g)
    masked = ~Curve(outer).contains_points(centroid)
    for core in drawings:
        masked |= Curve(core.outline).contains_points(centroid)
    tri.set_mask(masked)
    speed = np.linalg.norm(values, axis=1) / problem.d
    fig, ax = plt.subplots(figsize=(7, 6.4))
    # round colour levels, so that the colour bar's ticks are round too
    levels = MaxNLocator(nbins=12, steps=[1, 2, 5, 10]).tick_values(
        float(speed.min()), float(speed.max())
    )
    shade = ax.tricontourf(tri, speed, levels=levels, cmap="viridis", extend="neither")
    bar = fig.colorbar(shade, ax=ax, label=r"$|\Delta u| / d$", shrink=0.85)
    bar.set_ticks(levels[:: max(1, len(levels) // 8)])
    # arrows on a regular grid: at the dofs they crowd where the mesh is fine
    pick = regular_subset(xy, ARROWS_ACROSS)
    ax.quiver(
        xy[pick, 0],
        xy[pick, 1],
        values[pick, 0],
        values[pick, 1],
        color="w",
        scale=ARROWS_ACROSS * problem.d,
    )
    ax.plot(outer[:, 0], outer[:, 1], "k", lw=1)
    for core in drawings:
        ax.fill(core.outline[:, 0], core.outline[:, 1], color="0.6")
    s = case.summary
    k = "no core" if s.reduction_coefficient is None else f"k = {s.reduction_coefficient:.5f}"
    ax.set_title(f"{s.medium}, {_domain_text(case)}: {k}")
    ax.set_aspect("equal")
    ax.set_xlabel("x1 / b")
    ax.set_ylabel("x2 / b")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def _placement(problem) -> list[tuple[float, float, float]] | None:
    """The cores at the problem's centres, at their angles at the start (a solved case has not
    turned them)."""
    cores = problem.geometry.cores
    centres = getattr(problem, "centres", None)
    if not cores or centres is None or len(centres) != len(cores):
        return None
    return [
        (float(c[0]), float(c[1]), float(getattr(core, "angle_deg", 0.0)))
        for c, core in zip(centres, cores, strict=True)
    ]


def _domain_text(case: SolvedCase) -> str:
    """The domain and its cores, for a title."""
    p, g = case.parameters, case.problem.geometry
    if p.mesh is not None:
        return f"mesh {Path(p.mesh).name}"
    if p.cores is not None:
        return f"a/b = {g.a_over_b:g}, {len(g.cores)} cores of {Path(p.cores).name}"
    if g.r_over_b is None:
        return f"a/b = {g.a_over_b:g}, no core"
    text = f"a/b = {g.a_over_b:g}, r/b = {g.r_over_b:g}"
    if p.core_shape == "ellipse":
        text += f", elliptic core R = {p.core_aspect:g} at {p.core_angle_deg:g}°"
    return text


def write_case(case: SolvedCase, out: Path | ResultDirectory) -> None:
    """Write ``summary.json``, the fields and ``du.png`` into ``out`` (collective).  ``out`` is
    a path for a new directory, or the :class:`ResultDirectory` the command checked before it
    computed."""
    comm = case.problem.mesh.comm
    target = (
        out if isinstance(out, ResultDirectory) else ResultDirectory(out, comm, command="solve")
    )
    with target as partial:
        du = case.problem.increment()
        _fields(case, du, partial)
        plot_increment(case, partial / "du.png", du)
        render_pictures(render_case, case, partial, du)
        on_rank0(comm, write_json, partial / "summary.json", case.summary.as_json())
