"""`hypoflow sweep`: the map k(a/b, r/b), one load step per case.

Under mpirun the communicator is split into groups of ``ranks_per_case`` ranks; group g solves
cases g, g + G, g + 2G, … on its own communicator, and the rows meet on rank 0.  A case that fails
(its input, or Newton) is a row with its error; the sweep goes on.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from pathlib import Path

from mpi4py import MPI

from hypoflow.case import CaseParameters, solve_case
from hypoflow.errors import HypoflowError, InputError
from hypoflow.figures import plot_sweep
from hypoflow.output import partial_directory, publish
from hypoflow.paper import write_table

__all__ = ["run_sweep", "sweep_rows"]


def sweep_rows(a_over_b: Sequence[float], r_over_b: Sequence[float], base: dict,
               comm: MPI.Comm = MPI.COMM_WORLD, ranks_per_case: int = 1) -> list[dict]:
    """One row per (a/b, r/b), sorted, on every rank (collective)."""
    if not 1 <= ranks_per_case <= comm.size or comm.size % ranks_per_case:
        raise InputError(f"ranks_per_case must divide the number of ranks {comm.size} (got {ranks_per_case})")
    groups = comm.size // ranks_per_case
    group = comm.rank // ranks_per_case
    sub = comm.Split(group, comm.rank)
    cases = list(itertools.product(a_over_b, r_over_b))
    mine = []
    try:
        for a, r in cases[group::groups]:
            row = {"a_over_b": a, "r_over_b": r}
            try:
                case = solve_case(CaseParameters(a_over_b=a, r_over_b=r, **base), sub)
            except HypoflowError as exc:
                row.update(reduction_coefficient=None, error=str(exc))
            else:
                s = case.summary
                case.problem.destroy()
                row.update({k: s[k] for k in ("medium", "l_over_b", "loading", "reduction_coefficient",
                                              "lag_deg_per_cycle", "newton_iterations", "steadiness_max",
                                              "steadiness_median", "dofs", "ranks", "wall_s")}, error=None)
            if sub.rank == 0:
                mine.append(row)
    finally:
        sub.Free()
    rows = [row for part in comm.allgather(mine) for row in part]
    return sorted(rows, key=lambda row: (row["a_over_b"], row["r_over_b"]))


def run_sweep(out: Path, a_over_b: Sequence[float], r_over_b: Sequence[float], base: dict,
              comm: MPI.Comm = MPI.COMM_WORLD, ranks_per_case: int = 1) -> list[dict]:
    """The rows, ``sweep.csv``/``sweep.json`` and ``sweep.png`` in ``out`` (written at the end)."""
    rows = sweep_rows(a_over_b, r_over_b, base, comm, ranks_per_case)
    partial = partial_directory(out, comm)
    if comm.rank == 0:
        write_table(rows, partial, "sweep")
        medium = base.get("medium", "hypoplastic") + (f", l/b = {base['l_over_b']:g}" if base.get("l_over_b") else "")
        plot_sweep(rows, partial / "sweep.png", f"k(a/b, r/b): {medium}, h = {base.get('h', 0.1):g}")
        publish(partial, Path(out))
    comm.barrier()
    return rows
