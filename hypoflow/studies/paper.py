"""`hypoflow paper`: cases A, B, C of docs/model.md §6 for each medium, with their material points.

Writes into ``OUT.partial`` (renamed to ``OUT`` at the end): ``results.json``/``results.csv`` (a
row per case, medium and loading), per case and medium ``trajectories_<case>_<medium>.png``
(``<medium>``: ``hypoplastic-l0.05``, ``hypoplastic-local``, ``viscous``), the fields of case A
for ParaView with its ``du.png`` (``fields_A_<medium>/``), ``core_angle.png`` and ``loading_A.png``
(condition (8) against the ideal Kepler condition (1), same mesh and core).  Every case is checked
before any work; a case whose solve fails is a row with its error, and the others go on.
"""

from __future__ import annotations

import csv
import time
from collections.abc import Sequence
from pathlib import Path

from mpi4py import MPI

from hypoflow.evolution.trajectories import INTEGRATORS
from hypoflow.fe.case import DEFAULT_CORE_ASPECT, STUDY_CASES, solve_case
from hypoflow.output.case_files import write_case
from hypoflow.output.figures import plot_core_angle, plot_trajectories
from hypoflow.studies.study import (
    MEDIA,
    PAPER_CYCLES,
    case_parameters,
    follow_points,
    media_variants,
    medium_label,
    medium_tag,
    solve_columns,
)
from hypoflow.support import strictjson
from hypoflow.support.collective import on_rank0
from hypoflow.support.errors import HypoflowError, InputError, check_range
from hypoflow.support.resultdir import ResultDirectory

__all__ = ["run_paper", "write_table"]


def write_table(rows: Sequence[dict], directory: Path, name: str) -> None:
    """``name.json`` and ``name.csv`` of ``rows`` (the union of their keys as columns; rank 0)."""
    columns: list[str] = []
    for row in rows:
        columns += [k for k in row if k not in columns]
    (directory / f"{name}.json").write_text(strictjson.dumps(list(rows), indent=1) + "\n")
    with open(directory / f"{name}.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: "" if row.get(k) is None else row[k] for k in columns})


def run_paper(
    out: Path,
    media: Sequence[str] = MEDIA,
    l_over_b: Sequence[float] = (0.05, 0.0),
    h: float = 0.1,
    points: int = 41,
    comm: MPI.Comm = MPI.COMM_WORLD,
    progress: bool = True,
    overwrite: bool = False,
    law: str = "khw95",
    material: str | None = None,
    core_shape: str = "circle",
    core_aspect: float | None = None,
    core_angle_deg: float = 0.0,
) -> list[dict]:
    """The study (collective); returns the table's rows.  The hypoplastic medium is solved for each
    internal length in ``l_over_b`` (0: the paper's local law), with the law ``law`` and its
    ``material``.  The points are followed twice: with the paper's explicit Euler and with RK4
    (columns ``…_euler``, ``…_rk4``; both figures).  Each case's core is the disc of its r/b, or
    an ellipse of aspect ``core_aspect`` with r/b its long semi-axis, turned by
    ``core_angle_deg`` (``core_shape`` "ellipse", docs/model.md §13).  Every case and ``out`` are
    checked before any work."""
    check_range("points", points, ge=2, le=10_000)
    choices = media_variants(media, l_over_b)
    shape = dict(core_shape=core_shape, core_aspect=core_aspect, core_angle_deg=core_angle_deg)
    core = _core_label(core_shape, core_aspect, core_angle_deg)
    plan = [
        (name, choice, loading)
        for name in STUDY_CASES
        for choice in choices
        for loading in (("constant-speed", "kepler") if name == "A" else ("constant-speed",))
    ]
    parameters = {}
    for item in plan:
        try:
            parameters[item] = case_parameters(
                STUDY_CASES[item[0]],
                item[1],
                law=law,
                material=material,
                h=h,
                loading=item[2],
                **shape,
            )
        except InputError as exc:
            raise InputError(
                f"case {item[0]}, {medium_label(item[1])}: {exc}", exc.parameter
            ) from None
    target = ResultDirectory(out, comm, command="paper", overwrite=overwrite)
    target.check()
    rows: list[dict] = []
    angles = []
    loading_figure = []
    with target as partial:
        for name in STUDY_CASES:
            figures = []
            for case_name, choice, loading in plan:
                if case_name != name:
                    continue
                p = parameters[(case_name, choice, loading)]
                law = f" ({p.law}, {p.material_name})" if p.granular and p.law != "khw95" else ""
                label = f"{name}{core}, {medium_label(choice)}{law}" + (
                    ", Kepler loading (1)" if loading == "kepler" else ""
                )
                start = time.perf_counter()
                try:
                    case = solve_case(p, comm)
                except HypoflowError as exc:
                    rows.append(
                        {
                            "case": name,
                            "medium": p.medium,
                            "l_over_b": p.l_over_b,
                            "loading": loading,
                            "error": str(exc),
                        }
                    )
                    continue
                try:
                    results = {
                        integrator: follow_points(
                            case,
                            PAPER_CYCLES[name],
                            points=points,
                            integrator=integrator,
                            progress=progress,
                        )
                        for integrator in INTEGRATORS
                    }
                    if name == "A" and loading == "constant-speed":
                        write_case(case, partial / f"fields_A_{medium_tag(choice)}")
                finally:
                    case.problem.destroy()
                g = p.geometry()
                summary = case.summary.as_json()
                row = {"case": name, **solve_columns(summary)}
                row.update({key: summary[key] for key in shape if core})
                for result in results.values():
                    row.update(result.table_row(g.a, g.b))
                row.update(wall_s=time.perf_counter() - start, error=None)
                rows.append(row)
                title = f"{label}: k = {row['reduction_coefficient']:.4f}"
                panels = [(results[i], g, f"{title} ({i})") for i in INTEGRATORS]
                if loading == "constant-speed":
                    figures.append((choice, panels))
                    angles.append((results["rk4"], label))
                if name == "A":
                    loading_figure.append(panels[-1])
            for choice, panels in figures:
                on_rank0(
                    comm,
                    plot_trajectories,
                    panels,
                    partial / f"trajectories_{name}_{medium_tag(choice)}.png",
                )
        on_rank0(comm, _write_study, rows, angles, loading_figure, partial)
    return rows


def _core_label(core_shape: str, core_aspect: float | None, core_angle_deg: float) -> str:
    """The cases' core in the figures' labels: nothing for the study's disc."""
    if core_shape != "ellipse":
        return ""
    return f", elliptic core R = {core_aspect or DEFAULT_CORE_ASPECT:g} at {core_angle_deg:g}°"


def _write_study(rows: list[dict], angles: list, loading_figure: list, partial: Path) -> None:
    write_table(rows, partial, "results")
    plot_core_angle(angles, partial / "core_angle.png")
    if loading_figure:
        plot_trajectories(loading_figure, partial / "loading_A.png", columns=2)  # RK4 paths
