"""Result files of a solved case: fields for ParaView, a PNG of Δu, and the summary as JSON.

Everything is written into ``DIR.partial`` and renamed to ``DIR`` once complete, so an
interrupted or failed run never leaves a result directory that looks finished.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import dolfinx
import dolfinx.io
import numpy as np

from hypoflow.case import SolvedCase

__all__ = ["partial_directory", "plot_increment", "publish", "write_case"]


def partial_directory(out: Path, comm, keep: bool = False) -> Path:
    """``OUT.partial``, made empty (unless ``keep``) before anything is written (collective)."""
    partial = Path(out).with_name(Path(out).name + ".partial")
    if comm.rank == 0 and not keep:
        shutil.rmtree(partial, ignore_errors=True)
        partial.mkdir(parents=True)
    comm.barrier()
    return partial


def publish(partial: Path, out: Path) -> None:
    """``OUT.partial`` becomes ``OUT``, replacing it (rank 0 only)."""
    shutil.rmtree(out, ignore_errors=True)
    Path(partial).rename(out)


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
    extras = []
    for field in problem.extras:
        extras.append(dolfinx.fem.Function(Q1, name=field.name))
        extras[-1].interpolate(field)
    with dolfinx.io.VTXWriter(comm, out / "dsigma.bp", [dsigma, *extras], engine="BP4") as writer:
        writer.write(0.0)
    if case.ellipticity is not None:
        with dolfinx.io.XDMFFile(comm, out / "ellipticity.xdmf", "w") as xdmf:
            xdmf.write_mesh(mesh)
            xdmf.write_function(case.ellipticity.min_det)
            xdmf.write_function(case.ellipticity.normal_deg)


def plot_increment(case: SolvedCase, path: Path, du: dolfinx.fem.Function | None = None) -> None:
    """|Δu|/d as colour and Δu as arrows, the core in grey (collective; rank 0 draws)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.tri import Triangulation

    problem = case.problem
    comm = problem.mesh.comm
    du = problem.increment() if du is None else du
    n_owned = problem.V.dofmap.index_map.size_local
    xy = problem.V.tabulate_dof_coordinates()[:n_owned, :2]
    values = du.x.array.reshape(-1, 2)[:n_owned]
    gathered = comm.gather((xy, values), root=0)
    if comm.rank != 0:
        return
    xy = np.concatenate([part[0] for part in gathered])
    values = np.concatenate([part[1] for part in gathered])
    g = problem.geometry
    tri = Triangulation(xy[:, 0], xy[:, 1])
    centroid = xy[tri.triangles].mean(axis=1)
    inside_core = np.hypot(centroid[:, 0], centroid[:, 1]) < g.r
    outside = (centroid[:, 0] / g.a) ** 2 + (centroid[:, 1] / g.b) ** 2 > 1
    tri.set_mask(inside_core | outside)
    speed = np.linalg.norm(values, axis=1) / problem.d
    fig, ax = plt.subplots(figsize=(7, 6.4))
    shade = ax.tricontourf(tri, speed, levels=30, cmap="viridis")
    fig.colorbar(shade, ax=ax, label=r"$|\Delta u| / d$")
    step = max(1, len(xy) // 600)
    ax.quiver(xy[::step, 0], xy[::step, 1], values[::step, 0], values[::step, 1], color="w", scale=30 * problem.d)
    t = np.linspace(0, 2 * np.pi, 200)
    ax.plot(g.a * np.cos(t), g.b * np.sin(t), "k", lw=1)
    ax.fill(g.r * np.cos(t), g.r * np.sin(t), color="0.6")
    s = case.summary
    ax.set_title(f"{s['medium']}, a/b = {g.a_over_b:g}, r/b = {g.r_over_b:g}: k = {s['reduction_coefficient']:.5f}")
    ax.set_aspect("equal")
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def write_case(case: SolvedCase, out: Path) -> None:
    """Write ``summary.json``, the fields and ``du.png`` into ``out`` (collective)."""
    comm = case.problem.mesh.comm
    partial = partial_directory(out, comm)
    du = case.problem.increment()
    _fields(case, du, partial)
    plot_increment(case, partial / "du.png", du)
    if comm.rank == 0:
        (partial / "summary.json").write_text(json.dumps(case.summary, indent=2) + "\n")
        publish(partial, Path(out))
    comm.barrier()
