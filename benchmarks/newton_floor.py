"""Where the time of one load step goes (benchmarks/README.md): a Newton iteration against its
floor.

    ./in-env python3 benchmarks/newton_floor.py [--h 0.041 0.0205 0.0105] [--l-over-b 0.05]
    ./in-env python3 benchmarks/newton_floor.py --h 0.0205 --mumps "" icntl_7=5 icntl_7=0 \
        "icntl_35=1,cntl_7=1e-10" icntl_14=50
    ./in-env mpirun -n 2 python3 benchmarks/newton_floor.py --h 0.0205

One `hypoflow solve` step (case A, from the steady state, the problem built and solved from zero
as `solve_case` does), with PETSc's event log.  The floor of a Newton iteration is one Jacobian
assembly plus one numeric LU factorisation of the same system; the table gives the iteration's
cost against it, with the symbolic factorisation (once per problem) spread over the solve's
iterations and without it, and what else the step pays for: the residuals and the triangular
solves.  ``--mumps`` runs each variant of MUMPS' options (``KEY=VALUE,...`` of
``-mat_mumps_*``; ``""`` the defaults) on each mesh; MUMPS' own memory is its INFOG(22), the
factorisation's storage summed over the ranks.  Times are the slowest rank's (PETSc's max over
ranks), seconds.
"""

from __future__ import annotations

import argparse
import json
import time

from mpi4py import MPI
from petsc4py import PETSc

from hypoflow.fe.case import CaseParameters, solve_case

EVENTS = (
    "SNESSolve",
    "SNESJacobianEval",
    "SNESFunctionEval",
    "MatLUFactorSym",
    "MatLUFactorNum",
    "MatSolve",
    "KSPSolve",
    "PCSetUp",
)


def _events() -> dict[str, dict[str, float]]:
    comm = MPI.COMM_WORLD
    out = {}
    for name in EVENTS:
        info = PETSc.Log.Event(name).getPerfInfo()
        out[name] = {
            "count": int(info["count"]),
            "time": comm.allreduce(float(info["time"]), op=MPI.MAX),
        }
    return out


def _mumps_options(variant: str) -> dict[str, str]:
    """``"icntl_7=5,cntl_7=1e-10"`` → ``{"mat_mumps_icntl_7": "5", "mat_mumps_cntl_7":
    "1e-10"}``."""
    pairs = [item.split("=", 1) for item in variant.split(",") if item]
    return {f"mat_mumps_{key}": value for key, value in pairs}


def measure(h: float, l_over_b: float, variant: str = "") -> dict:
    """One solve of case A at element size h with MUMPS' options ``variant``, and the log of what
    it cost (collective)."""
    comm = MPI.COMM_WORLD
    options = _mumps_options(variant)
    before = _events()
    start = time.perf_counter()
    case = solve_case(CaseParameters(h=h, h_core=h / 4, l_over_b=l_over_b, petsc_options=options))
    wall = comm.allreduce(time.perf_counter() - start, op=MPI.MAX)
    after = _events()
    s = case.summary.as_json()
    factors = case.problem.problem.snes.getKSP().getPC().getFactorMatrix()
    mumps_mb = float(factors.getMumpsInfog(22))
    case.problem.destroy()
    for key in options:  # the options database is the process's: the next variant starts clean
        PETSc.Options().delValue("hypoflow_" + key)
    spent = {
        name: {key: after[name][key] - before[name][key] for key in ("count", "time")}
        for name in EVENTS
    }
    its = s["newton_iterations"]
    jacobian, numeric = spent["SNESJacobianEval"], spent["MatLUFactorNum"]
    # the Newton system's numeric factorisations: one per iteration from zero
    per_numeric = numeric["time"] / max(numeric["count"], 1)
    floor = jacobian["time"] / max(jacobian["count"], 1) + per_numeric
    iteration = spent["SNESSolve"]["time"] / max(its, 1)
    without_symbolic = (spent["SNESSolve"]["time"] - spent["MatLUFactorSym"]["time"]) / max(its, 1)
    return {
        "h": h,
        "mumps": variant,
        "dofs": s["dofs"],
        "ranks": comm.size,
        "newton_iterations": its,
        "k": s["reduction_coefficient"],
        "wall_s": wall,
        "snes_s": spent["SNESSolve"]["time"],
        "iteration_s": iteration,
        "floor_s": floor,
        "iteration_over_floor": iteration / floor,
        "iteration_over_floor_without_symbolic": without_symbolic / floor,
        "mumps_mb": mumps_mb,
        "events": spent,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--h", type=float, nargs="+", default=[0.041, 0.0205, 0.0105])
    parser.add_argument("--l-over-b", type=float, default=0.05)
    parser.add_argument(
        "--mumps", nargs="+", default=[""], help="variants of MUMPS' options, KEY=VALUE,..."
    )
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    PETSc.Log.begin()
    rows = [measure(h, args.l_over_b, variant) for h in args.h for variant in args.mumps]
    if MPI.COMM_WORLD.rank:
        return
    if args.json:
        print(json.dumps(rows, indent=1))
        return
    print(
        "| h | DOFs | ranks | MUMPS options | Newton | k | s/iteration | floor (Jacobian + "
        "numeric LU) | ratio (without symbolic) | symbolic LU (count, s) | numeric LU (count, s) "
        "| residuals (count, s) | triangular solves (count, s) | MUMPS MB | solve wall s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        e = r["events"]

        def cell(name: str, e: dict = e) -> str:
            return f"{e[name]['count']}, {e[name]['time']:.3f}"

        print(
            f"| {r['h']:g} | {r['dofs']:,} | {r['ranks']} | {r['mumps'] or 'defaults'} | "
            f"{r['newton_iterations']} | {r['k']:.7f} | {r['iteration_s']:.3f} | "
            f"{r['floor_s']:.3f} | {r['iteration_over_floor']:.2f} "
            f"({r['iteration_over_floor_without_symbolic']:.2f}) | {cell('MatLUFactorSym')} | "
            f"{cell('MatLUFactorNum')} | {cell('SNESFunctionEval')} | {cell('MatSolve')} | "
            f"{r['mumps_mb']:,.0f} | {r['wall_s']:.2f} |"
        )


if __name__ == "__main__":
    main()
