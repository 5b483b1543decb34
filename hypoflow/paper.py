"""`hypoflow paper`: cases A, B, C of spec §6 for each medium, with their material points.

Writes into ``OUT.partial`` (renamed to ``OUT`` at the end): ``results.json``/``results.csv`` (a
row per case, medium and loading), per case and medium ``trajectories_<case>_<medium>.png``, the
fields of case A for ParaView with its ``du.png`` (``fields_A_<medium>/``), ``core_angle.png`` and
``loading_A.png`` (condition (8) against the ideal Kepler condition (1), same mesh and core).
A case that fails is a row with its error; the others go on.
"""

from __future__ import annotations

import csv
import json
import shutil
import time
from collections.abc import Sequence
from pathlib import Path

from mpi4py import MPI

from hypoflow.case import STUDY_CASES, solve_case
from hypoflow.errors import HypoflowError
from hypoflow.figures import plot_core_angle, plot_trajectories
from hypoflow.output import write_case
from hypoflow.study import MEDIA, PAPER_CYCLES, case_parameters, follow_points
from hypoflow.trajectories import Integrator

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
              points: int = 41, integrator: Integrator = "euler", comm: MPI.Comm = MPI.COMM_WORLD,
              progress: bool = True) -> list[dict]:
    """The study (collective); returns the table's rows."""
    for medium in media:
        case_parameters(STUDY_CASES["A"], medium, l_over_b, h=h)  # every input checked before any work
    out = Path(out)
    partial = out.with_name(out.name + ".partial")
    if comm.rank == 0:
        shutil.rmtree(partial, ignore_errors=True)
        partial.mkdir(parents=True)
    comm.barrier()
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
                    result = follow_points(case, PAPER_CYCLES[name], points=points, integrator=integrator,
                                           progress=progress)
                    if name == "A" and loading == "constant-speed":
                        write_case(case, partial / f"fields_A_{medium}")
                finally:
                    case.problem.destroy()
                row = {"case": name, **result.table_row(), "wall_s": time.perf_counter() - start, "error": None}
                rows.append(row)
                title = f"{label}: k = {row['reduction_coefficient']:.4f}"
                if loading == "constant-speed":
                    figures.append((medium, (result, p.geometry(), title)))
                    angles.append((result, label))
                if name == "A":
                    loading_figure.append((result, p.geometry(), title))
        if comm.rank == 0:
            for medium, panel in figures:
                plot_trajectories([panel], partial / f"trajectories_{name}_{medium}.png")
    if comm.rank == 0:
        write_table(rows, partial, "results")
        plot_core_angle(angles, partial / "core_angle.png")
        if loading_figure:
            plot_trajectories(loading_figure, partial / "loading_A.png", columns=2)
        shutil.rmtree(out, ignore_errors=True)
        partial.rename(out)
    comm.barrier()
    return rows
