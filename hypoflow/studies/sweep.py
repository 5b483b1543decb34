"""`hypoflow sweep`: the map k(a/b, r/b), one load step per case.

Under mpirun the communicator is split into groups of ``ranks_per_case`` ranks; group g solves
cases g, g + G, g + 2G, … on its own communicator, and the rows meet on rank 0.  A case that fails
(Newton) is a row with its error, and the sweep goes on; every case's input is checked before any
work.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path

from mpi4py import MPI

from hypoflow.fe.case import DEFAULT_CORE_ASPECT, DEFAULT_D50_OVER_B, CaseParameters, solve_case
from hypoflow.output.figures import plot_sweep
from hypoflow.studies.paper import write_table
from hypoflow.support.collective import on_rank0
from hypoflow.support.errors import HypoflowError, InputError
from hypoflow.support.resultdir import ResultDirectory

__all__ = ["run_sweep", "sweep_rows"]


def sweep_cases(
    a_over_b: Sequence[float], r_over_b: Sequence[float], base: dict
) -> dict[tuple, CaseParameters]:
    """The parameters of every (a/b, r/b), all checked before any work: a value listed twice,
    or a case the geometry or the law refuses, is an :class:`InputError` naming it."""
    for name, values in (("a_over_b", a_over_b), ("r_over_b", r_over_b)):
        if len(set(values)) < len(values):
            raise InputError(
                f"{name} lists a value twice (got {', '.join(f'{v:g}' for v in values)})", name
            )
    cases = {}
    for a, r in itertools.product(a_over_b, r_over_b):
        try:
            cases[(a, r)] = CaseParameters(a_over_b=a, r_over_b=r, **base)
        except InputError as exc:
            raise InputError(f"case a/b = {a:g}, r/b = {r:g}: {exc}", exc.parameter) from None
    return cases


def sweep_rows(
    a_over_b: Sequence[float],
    r_over_b: Sequence[float],
    base: dict,
    comm: MPI.Comm = MPI.COMM_WORLD,
    ranks_per_case: int = 1,
) -> list[dict]:
    """One row per (a/b, r/b), sorted, on every rank (collective)."""
    if not 1 <= ranks_per_case <= comm.size or comm.size % ranks_per_case:
        raise InputError(
            f"ranks_per_case must divide the number of ranks {comm.size} (got {ranks_per_case})",
            "ranks_per_case",
        )
    parameters = sweep_cases(a_over_b, r_over_b, base)
    groups = comm.size // ranks_per_case
    group = comm.rank // ranks_per_case
    sub = comm.Split(group, comm.rank)
    cases = list(parameters)
    mine = []
    try:
        for a, r in cases[group::groups]:
            row = {"a_over_b": a, "r_over_b": r}
            try:
                case = solve_case(parameters[(a, r)], sub)
            except HypoflowError as exc:
                row.update(reduction_coefficient=None, error=str(exc))
            else:
                s = case.summary.as_json()
                case.problem.destroy()
                row.update(
                    {
                        k: s[k]
                        for k in (
                            "medium",
                            "l_over_b",
                            "loading",
                            "core_shape",
                            "core_aspect",
                            "core_angle_deg",
                            "core",
                            "wall_friction_deg",
                            "reduction_coefficient",
                            "lag_deg_per_cycle",
                            "newton_iterations",
                            "steadiness_max",
                            "steadiness_median",
                            "slip_fraction",
                            "open_fraction",
                            "dofs",
                            "ranks",
                            "wall_s",
                        )
                    },
                    error=None,
                )
            if sub.rank == 0:
                mine.append(row)
    finally:
        sub.Free()
    rows = [row for part in comm.allgather(mine) for row in part]
    return sorted(rows, key=lambda row: (row["a_over_b"], row["r_over_b"]))


def run_sweep(
    out: Path,
    a_over_b: Sequence[float],
    r_over_b: Sequence[float],
    base: dict,
    comm: MPI.Comm = MPI.COMM_WORLD,
    ranks_per_case: int = 1,
    overwrite: bool = False,
) -> list[dict]:
    """The rows, ``sweep.csv``/``sweep.json`` and ``sweep.png`` in ``out`` (checked first,
    written at the end)."""
    sweep_cases(a_over_b, r_over_b, base)
    target = ResultDirectory(out, comm, command="sweep", overwrite=overwrite)
    target.check()
    rows = sweep_rows(a_over_b, r_over_b, base, comm, ranks_per_case)
    with target as partial:
        on_rank0(comm, _write_sweep, rows, base, partial)
    return rows


def _write_sweep(rows: list[dict], base: dict, partial: Path) -> None:
    write_table(rows, partial, "sweep")
    medium = base.get("medium", "hypoplastic") + (
        f", l/b = {base['l_over_b']:g}" if base.get("l_over_b") else ""
    )
    if base.get("medium") == "polar":
        medium += f", d50/b = {base.get('d50_over_b') or DEFAULT_D50_OVER_B:g}"
    if base.get("core_shape") == "ellipse":
        aspect = base.get("core_aspect") or DEFAULT_CORE_ASPECT
        medium += f", elliptic core R = {aspect:g} at {base.get('core_angle_deg', 0.0):g}°"
    if base.get("core") == "frictional":
        medium += f", frictional core δ = {base['wall_friction_deg']:g}°"
    plot_sweep(rows, partial / "sweep.png", f"k(a/b, r/b): {medium}, h = {base.get('h', 0.1):g}")
