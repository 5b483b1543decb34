"""Cost of a load step of a run (docs/model.md §4 "Cost of a step"): the ``fresh`` scheme (Newton
from zero, a numeric LU factorisation at every iteration) against ``reuse`` (the default: Newton
from the last step's increment, GMRES preconditioned by a kept LU factorisation), side by side in
one run.

Case A (a/b 1.1, r/b 0.21), regularised hypoplastic medium ℓ/b = 0.05, d = 0.01, paper frame.
For each mesh one driver per scheme on the same mesh; one warm-up step each (JIT, MUMPS'
analysis, the first step, which both start from zero), then the schemes' steps interleaved (step
n of one scheme, then of the other), so that the load of a shared machine falls on both alike.
Case A at d = 0.01 reaches tension beside the core at step 15 (h = 0.1; docs/results.md "How
long a run lasts"), so the default is 12 measured steps after the warm-up.

Counts come from PETSc's event log (MatLUFactorNum / MatLUFactorSym / KSPSolve), not from
hypoflow, per step and rank.  Seconds are the slowest rank's wall time of ``driver.step()``.

    ./in-env python3 benchmarks/step_cost.py
    ./in-env mpirun -n 2 python3 benchmarks/step_cost.py
    ./in-env python3 benchmarks/step_cost.py --h 0.1 --steps 12 --json results/step_cost.json

``--warm-fresh`` adds a third column, the ``fresh`` factorisation with the warm start, which
separates what the warm start gains from what the kept factorisation gains.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

from petsc4py import PETSc

PETSc.Log.begin()  # before any PETSc work, so that every event is counted

from mpi4py import MPI  # noqa: E402

from hypoflow.evolution.driver import LoadStepDriver  # noqa: E402
from hypoflow.fe.case import CaseParameters  # noqa: E402
from hypoflow.fe.geometry import build_mesh  # noqa: E402
from hypoflow.support.errors import HypoflowError  # noqa: E402

EVENTS = ("MatLUFactorNum", "MatLUFactorSym", "SNESFunctionEval", "SNESJacobianEval", "MatSolve")


def counts() -> dict[str, int]:
    return {name: PETSc.Log.Event(name).getPerfInfo()["count"] for name in EVENTS}


def timed_step(driver: LoadStepDriver, comm: MPI.Comm) -> dict:
    before, wall, cpu = counts(), time.perf_counter(), time.process_time()
    record = driver.step()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    after = counts()
    newton = driver.last.newton
    return dict(
        k=record.reduction_coefficient,
        newton=record.newton_iterations,
        gmres=newton.linear_iterations,
        cold=newton.cold,
        wall=comm.allreduce(wall, op=MPI.MAX),
        cpu=comm.allreduce(cpu, op=MPI.MAX),
        **{name: after[name] - before[name] for name in EVENTS},
    )


def measure(
    h: float, steps: int, d: float, l_over_b: float, variants: list[str], comm: MPI.Comm
) -> dict:
    base = dict(h=h, d=d, l_over_b=l_over_b)
    mesh, _, facets = build_mesh(CaseParameters(**base).geometry(), comm)
    drivers = {}
    for variant in variants:
        scheme = "fresh" if variant.startswith("fresh") else "reuse"
        drivers[variant] = LoadStepDriver(
            CaseParameters(**base, newton_scheme=scheme), mesh, facets, "paper"
        )
        if variant == "fresh+warm":
            drivers[variant].warm_start = True
    rows: dict[str, list[dict]] = {v: [] for v in variants}
    warmup = {v: timed_step(drv, comm) for v, drv in drivers.items()}
    stopped = None
    for _ in range(steps):
        try:
            for variant, driver in drivers.items():
                rows[variant].append(timed_step(driver, comm))
        except HypoflowError as exc:  # collective: every rank stops here
            stopped = str(exc).splitlines()[0][:160]
            break
    n = min(len(r) for r in rows.values())
    dofs = drivers[variants[0]].problem.dofs
    for driver in drivers.values():
        driver.destroy()
    summary = {}
    for variant in variants:
        r = rows[variant][:n]
        summary[variant] = dict(
            s_per_step=statistics.fmean(x["wall"] for x in r) if r else None,
            s_per_step_median=statistics.median(x["wall"] for x in r) if r else None,
            cpu_s_per_step=statistics.fmean(x["cpu"] for x in r) if r else None,
            numeric_lu_per_step=statistics.fmean(x["MatLUFactorNum"] for x in r) if r else None,
            symbolic_lu_per_step=statistics.fmean(x["MatLUFactorSym"] for x in r) if r else None,
            newton_per_step=statistics.fmean(x["newton"] for x in r) if r else None,
            gmres_per_step=statistics.fmean(x["gmres"] for x in r) if r else None,
            residual_evals_per_step=statistics.fmean(x["SNESFunctionEval"] for x in r)
            if r
            else None,
            jacobians_per_step=statistics.fmean(x["SNESJacobianEval"] for x in r) if r else None,
            warmup=warmup[variant],
            steps=r,
        )
    k_difference = (
        max(
            (
                abs(a["k"] - b["k"])
                for a, b in zip(rows["fresh"][:n], rows["reuse"][:n], strict=True)
            ),
            default=None,
        )
        if {"fresh", "reuse"} <= set(variants)
        else None
    )
    return dict(
        h=h,
        dofs=dofs,
        ranks=comm.size,
        steps_measured=n,
        stopped=stopped,
        d=d,
        l_over_b=l_over_b,
        max_k_difference_fresh_reuse=k_difference,
        schemes=summary,
    )


def print_table(results: list[dict]) -> None:
    print(
        "| h | DOFs | ranks | scheme | s/step (mean, median) | cpu s/step | numeric LU/step | "
        "symbolic LU/step | Newton it./step | GMRES it./step | fresh/this, s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for res in results:
        fresh = res["schemes"].get("fresh", {}).get("s_per_step")
        for name, s in res["schemes"].items():
            if s["s_per_step"] is None:
                continue
            ratio = f"{fresh / s['s_per_step']:.2f}" if fresh else "–"
            print(
                f"| {res['h']:g} | {res['dofs']:,} | {res['ranks']} | {name} | "
                f"{s['s_per_step']:.3f}, {s['s_per_step_median']:.3f} | {s['cpu_s_per_step']:.3f} "
                f"| {s['numeric_lu_per_step']:.2f} | {s['symbolic_lu_per_step']:.2f} | "
                f"{s['newton_per_step']:.2f} | {s['gmres_per_step']:.1f} | {ratio} |"
            )
    for res in results:
        note = f"; stopped early: {res['stopped']}" if res["stopped"] else ""
        print(
            f"h = {res['h']:g}: {res['steps_measured']} steps measured after 1 warm-up step, max "
            f"|k_fresh - k_reuse| = {res['max_k_difference_fresh_reuse']:.2e}{note}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--h", type=float, nargs="+", default=[0.1, 0.05])
    parser.add_argument(
        "--steps", type=int, default=12, help="measured steps after the warm-up step"
    )
    parser.add_argument("--d", type=float, default=0.01)
    parser.add_argument("--l-over-b", type=float, default=0.05)
    parser.add_argument(
        "--warm-fresh", action="store_true", help="also the fresh scheme with the warm start"
    )
    parser.add_argument("--json", type=Path, help="write the per-step numbers here")
    args = parser.parse_args()
    comm = MPI.COMM_WORLD
    variants = ["fresh", "reuse"] + (["fresh+warm"] if args.warm_fresh else [])
    results = [measure(h, args.steps, args.d, args.l_over_b, variants, comm) for h in args.h]
    if comm.rank == 0:
        print_table(results)
        if args.json:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    main()
