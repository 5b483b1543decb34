"""`hypoflow paper`: cases A, B, C of docs/model.md §6 for each medium, with their material points.

Writes into ``OUT.partial`` (renamed to ``OUT`` at the end): ``results.json``/``results.csv`` (a
row per case, medium and loading), per case and medium ``trajectories_<case>_<medium>.png``, the
fields of case A for ParaView with its ``du.png`` (``fields_A_<medium>/``), ``core_angle.png`` and
``loading_A.png`` (condition (8) against the ideal Kepler condition (1), same mesh and core).
A case that fails is a row with its error; the others go on.
"""

from __future__ import annotations

import csv
import json
import time
from collections.abc import Sequence
from pathlib import Path

from mpi4py import MPI

from hypoflow.case import STUDY_CASES, solve_case
from hypoflow.errors import HypoflowError
from hypoflow.figures import plot_core_angle, plot_trajectories
from hypoflow.output import partial_directory, publish, write_case
from hypoflow.study import MEDIA, PAPER_CYCLES, case_parameters, follow_points, solve_columns
from hypoflow.trajectories import INTEGRATORS

__all__ = ["run_paper", "write_table"]


def write_table(rows: Sequence[dict], directory: Path, name: str) -> None:
    """``name.json`` and ``name.csv`` of ``rows`` (the union of their keys as columns; rank 0)."""
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    (directory / f"{name}.json").write_text(json.dumps(list(rows), indent=1) + "\n")
    with open(directory / f"{name}.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: "" if row.get(k) is None else row[k] for k in columns})


def _label(medium: str, l_over_b: float) -> str:
    return f"nonlocal l/b = {l_over_b:g}" if medium == "nonlocal" else medium


def run_paper(out: Path, media: Sequence[str] = MEDIA, l_over_b: float = 0.05, h: float = 0.1,
              points: int = 41, comm: MPI.Comm = MPI.COMM_WORLD,
              progress: bool = True) -> list[dict]:
    """The study (collective); returns the table's rows.  The points are followed twice: with the
    paper's explicit Euler and with RK4 (columns ``…_euler``, ``…_rk4``; both figures)."""
    for medium in media:
        case_parameters(STUDY_CASES["A"], medium, l_over_b, h=h)  # every input checked before any work
    partial = partial_directory(out, comm)
    rows: list[dict] = []
    angles = []
    loading_figure = []
    for name, geometry_ratios in STUDY_CASES.items():
        figures = []
        for medium in media:
            loadings = ("constant-speed", "kepler") if name == "A" else ("constant-speed",)
            for loading in loadings:
                p = case_parameters(geometry_ratios, medium, l_over_b, h=h, loading=loading)
                label = f"{name}, {_label(medium, l_over_b)}" + (", Kepler loading (1)" if loading == "kepler" else "")
                start = time.perf_counter()
                try:
                    case = solve_case(p, comm)
                except HypoflowError as exc:
                    rows.append({"case": name, "medium": medium, "loading": loading, "error": str(exc)})
                    continue
                try:
                    results = {integrator: follow_points(case, PAPER_CYCLES[name], points=points,
                                                         integrator=integrator, progress=progress)
                               for integrator in INTEGRATORS}
                    if name == "A" and loading == "constant-speed":
                        write_case(case, partial / f"fields_A_{medium}")
                finally:
                    case.problem.destroy()
                g = p.geometry()
                row = {"case": name, **solve_columns(case.summary)}
                for result in results.values():
                    row.update(result.table_row(g.a, g.b))
                row.update(wall_s=time.perf_counter() - start, error=None)
                rows.append(row)
                title = f"{label}: k = {row['reduction_coefficient']:.4f}"
                panels = [(results[i], g, f"{title} ({i})") for i in INTEGRATORS]
                if loading == "constant-speed":
                    figures.append((medium, panels))
                    angles.append((results["rk4"], label))
                if name == "A":
                    loading_figure.append(panels[-1])
        if comm.rank == 0:
            for medium, panels in figures:
                plot_trajectories(panels, partial / f"trajectories_{name}_{medium}.png")
    if comm.rank == 0:
        write_table(rows, partial, "results")
        plot_core_angle(angles, partial / "core_angle.png")
        if loading_figure:
            plot_trajectories(loading_figure, partial / "loading_A.png", columns=2)  # RK4 paths
        publish(partial, Path(out))
    comm.barrier()
    return rows
