"""MUMPS against the iterative solver on growing meshes, 1 and 2 ranks (docs/model.md §4 "Linear
solvers", benchmarks/README.md).

    ./in-env python3 benchmarks/linear_solvers.py [--h 0.0205 0.0105] [--ranks 1 2] \
        [--l-over-b 0.05]
    ./in-env python3 benchmarks/linear_solvers.py --h 0.0052 --solvers iterative --ranks 1 2

One `hypoflow solve` step of case A (from the steady state, from zero) per mesh, solver and rank
count, each in a process of its own (`mpirun -n R` of this script with ``--one``), so that the
peak memory is that configuration's: ``solve_mb`` is the growth of the resident memory from just
before the solve to its peak during the solve (Linux's VmHWM, reset before it), summed over the
ranks: the factors, or the multigrid hierarchy and the Krylov basis, with what the Newton
iterations allocate; ``process_mb`` the processes' peak over their life.
Seconds are the slowest rank's time in SNESSolve.  The configurations alternate within a mesh, so
that the machine's load falls on both solvers alike; run it alone on the machine.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path


def _status_mb(field: str) -> float:
    """``VmRSS`` (resident now) or ``VmHWM`` (its peak) of this process, MB."""
    with open("/proc/self/status") as status:
        line = next(line for line in status if line.startswith(field + ":"))
    return int(line.split()[1]) / 1e3


def _reset_peak() -> None:
    """Start the peak resident memory (VmHWM) afresh: Linux does so on "5" to clear_refs."""
    with open("/proc/self/clear_refs", "w") as clear:
        clear.write("5")


def one(h: float, solver: str, l_over_b: float, petsc: str = "") -> dict:
    """The solve of one configuration in this process (collective); the record on rank 0."""
    from mpi4py import MPI
    from petsc4py import PETSc

    from hypoflow.fe.case import CaseParameters, initial_state, make_problem, summarise
    from hypoflow.fe.geometry import build_mesh

    comm = MPI.COMM_WORLD
    PETSc.Log.begin()
    options = dict(item.split("=", 1) for item in petsc.split(",") if item)
    p = CaseParameters(
        h=h,
        h_core=h / 4,
        l_over_b=l_over_b,
        solver=solver,
        max_cells=10_000_000,
        petsc_options=options,
    )
    mesh, _, facets = build_mesh(p.geometry(), comm)
    problem = make_problem(p, mesh, facets, initial_state(p))
    comm.Barrier()
    process_mb = _status_mb("VmHWM")  # the mesh's generation, the forms' compilation
    _reset_peak()
    before_mb = _status_mb("VmRSS")
    start = time.perf_counter()
    result = problem.solve()
    wall = comm.allreduce(time.perf_counter() - start, op=MPI.MAX)
    peak_mb = _status_mb("VmHWM")
    summary = summarise(p, problem, result)[0].as_json()
    snes_s = comm.allreduce(PETSc.Log.Event("SNESSolve").getPerfInfo()["time"], op=MPI.MAX)
    record = {
        "h": h,
        "solver": summary["solver"],
        "requested": solver,
        "petsc": petsc,
        "ranks": comm.size,
        "dofs": summary["dofs"],
        "k": summary["reduction_coefficient"],
        "newton_iterations": summary["newton_iterations"],
        "linear_iterations": summary["linear_iterations"],
        "snes_s": snes_s,
        "solve_wall_s": wall,
        "solve_mb": comm.allreduce(peak_mb - before_mb),
        "process_mb": comm.allreduce(max(peak_mb, process_mb)),
    }
    problem.destroy()
    return record


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--h", type=float, nargs="+", default=[0.0205, 0.0105])
    parser.add_argument(
        "--solvers", nargs="+", default=["direct", "iterative"], choices=("direct", "iterative")
    )
    parser.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--l-over-b", type=float, default=0.05)
    parser.add_argument(
        "--petsc", default="", help="PETSc options of every run, KEY=VALUE,... (without -hypoflow_)"
    )
    parser.add_argument("--out", type=Path, default=Path("results/linear_solvers.json"))
    parser.add_argument("--one", nargs=2, metavar=("H", "SOLVER"), help=argparse.SUPPRESS)
    parser.add_argument("--table", type=Path, help="only print the Markdown table of this JSON")
    args = parser.parse_args()
    if args.one:
        record = one(float(args.one[0]), args.one[1], args.l_over_b, args.petsc)
        from mpi4py import MPI

        if MPI.COMM_WORLD.rank == 0:
            print("RECORD " + json.dumps(record), flush=True)
        return
    if args.table:
        print(table(json.loads(args.table.read_text())))
        return
    records = []
    for h in args.h:
        for ranks in args.ranks:
            for solver in args.solvers:
                command = [
                    "mpirun",
                    "-n",
                    str(ranks),
                    sys.executable,
                    __file__,
                    "--one",
                    str(h),
                    solver,
                    "--l-over-b",
                    str(args.l_over_b),
                    "--petsc",
                    args.petsc,
                ]
                run = subprocess.run(command, capture_output=True, text=True)
                lines = [line for line in run.stdout.splitlines() if line.startswith("RECORD ")]
                if run.returncode or not lines:
                    record = {
                        "h": h,
                        "requested": solver,
                        "ranks": ranks,
                        "failed": run.stderr.strip()[-300:],
                    }
                else:
                    record = json.loads(lines[-1][len("RECORD ") :])
                records.append(record)
                print(json.dumps(record), flush=True)
                args.out.parent.mkdir(parents=True, exist_ok=True)
                args.out.write_text(json.dumps(records, indent=1))
    print(table(records))


def table(records: list[dict]) -> str:
    """Per mesh and solver: iterations, seconds and memory on each rank count, with the speed-up
    and memory per DOF."""
    lines = [
        "| h | DOFs | solver | ranks | Newton | GMRES / Newton | k | SNESSolve s | speed-up | "
        "solve MB | solve kB / DOF | process MB |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    serial = {
        (r["h"], r["requested"]): r["snes_s"]
        for r in records
        if "failed" not in r and r["ranks"] == 1
    }
    for r in records:
        if "failed" in r:
            lines.append(
                f"| {r['h']:g} | | {r['requested']} | {r['ranks']} | failed: {r['failed'][-120:]} "
                "| | | | | | | |"
            )
            continue
        gmres = (
            f"{r['linear_iterations'] / r['newton_iterations']:.1f}"
            if r["solver"] == "iterative"
            else "–"
        )
        base = serial.get((r["h"], r["requested"]))
        speedup = f"{base / r['snes_s']:.2f}" if base and r["ranks"] > 1 else "–"
        lines.append(
            f"| {r['h']:g} | {r['dofs']:,} | {r['solver']} | {r['ranks']} | "
            f"{r['newton_iterations']} | {gmres} | {r['k']:.7f} | {r['snes_s']:.2f} | {speedup} | "
            f"{r['solve_mb']:,.0f} | {1e3 * r['solve_mb'] / r['dofs']:.2f} | "
            f"{r['process_mb']:,.0f} |"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    main()
