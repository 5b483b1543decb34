"""Iterating Eq. (13) for case A: the step log in both frames, and how long the run lasts.

    ./in-env python3 benchmarks/load_steps.py [--steps 10] [--until-failure]

Prints markdown tables (the README's): the step log of both frames side by side, and, with
--until-failure, for a few meshes and step sizes the step at which the run stops (Newton or an
inadmissible state) and the accumulated boundary travel n d / b there.  Results go to
results/load_steps/ (one run directory per row).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from mpi4py import MPI

from hypoflow.evolution.driver import RunControls
from hypoflow.fe.case import CaseParameters
from hypoflow.studies.run import run
from hypoflow.support.errors import HypoflowError

OUT = Path("results/load_steps")


def step_logs(steps: int) -> dict[str, list[dict]]:
    logs = {}
    for frame in ("paper", "lagrangian"):
        result = run(
            CaseParameters(l_over_b=0.05),
            RunControls(steps=steps, frame=frame),
            OUT / f"case_a_{frame}",
            progress=False,
        )
        result.driver.destroy()
        logs[frame] = result.records
    return logs


def print_logs(logs: dict[str, list[dict]]) -> None:
    print(
        "| step | k paper | k lagrangian | steadiness max paper / lagr. | median paper / lagr. "
        "| e min..max paper | e min..max lagr. | min abs tr σ kPa paper / lagr. | Newton |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    # a frame that stops early (an inadmissible state) has the shorter log: the common steps
    for p, q in zip(logs["paper"], logs["lagrangian"], strict=False):
        print(
            f"| {p['step']} | {p['reduction_coefficient']:.6f} | {q['reduction_coefficient']:.6f} "
            f"| {p['steadiness_max']:.3g} / {q['steadiness_max']:.3g} | "
            f"{p['steadiness_median']:.3g} / {q['steadiness_median']:.3g} | "
            f"{p['void_ratio_min']:.4f}..{p['void_ratio_max']:.4f} | "
            f"{q['void_ratio_min']:.4f}..{q['void_ratio_max']:.4f} | {p['trace_abs_min_kpa']:.2f} "
            f"/ {q['trace_abs_min_kpa']:.2f} | {p['newton_iterations']} / {q['newton_iterations']} "
            "|"
        )


def until_failure(max_steps: int) -> None:
    print(
        "| frame | h | d | l/b | steps done | stopped by | where | n d / b | k at the last step "
        "| steadiness median min (at n d / b) | wall s |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    rows = [
        ("paper", 0.1, 0.01, 0.05),
        ("paper", 0.07, 0.01, 0.05),
        ("paper", 0.05, 0.01, 0.05),
        ("paper", 0.1, 0.005, 0.05),
        ("paper", 0.1, 0.0025, 0.05),
        ("paper", 0.07, 0.005, 0.05),
        ("lagrangian", 0.1, 0.01, 0.05),
        ("lagrangian", 0.07, 0.01, 0.05),
        ("lagrangian", 0.1, 0.005, 0.05),
        ("lagrangian", 0.1, 0.0025, 0.05),
        ("paper", 0.1, 0.01, 0.1),
        ("paper", 0.1, 0.005, 0.1),
        ("paper", 0.1, 0.01, 0.0),
        ("paper", 0.1, 0.0025, 0.0),
    ]
    for frame, h, d, l_over_b in rows:
        p = CaseParameters(h=h, d=d, l_over_b=l_over_b)
        name = OUT / f"failure_{frame}_h{h:g}_d{d:g}_l{l_over_b:g}"
        start = time.perf_counter()
        steps = int(round(max_steps * 0.01 / d))
        try:
            result = run(
                p,
                RunControls(steps=steps, frame=frame, checkpoint_every=steps),
                name,
                progress=False,
            )
            result.driver.destroy()
            done, why, where, log = (
                result.summary["steps"],
                "(reached the step count)",
                "",
                result.records,
            )
        except HypoflowError as exc:
            message = str(exc)
            done = int(message.split("step ")[1].split(":")[0]) - 1
            why = (
                "Newton"
                if "Newton" in message
                else "tr σ ≥ 0"
                if "tr sigma" in message
                else message[:40]
            )
            where = message.split("(x1, x2) = ")[1].split(";")[0] if "(x1, x2)" in message else ""
            log = json.loads((name.with_name(name.name + ".partial") / "steps.json").read_text())
        k = log[-1]["reduction_coefficient"] if log else float("nan")
        calmest = min(log, key=lambda r: r["steadiness_median"]) if log else None
        calm = f"{calmest['steadiness_median']:.3f} ({calmest['step'] * d:.3f})" if calmest else "–"
        wall = MPI.COMM_WORLD.allreduce(time.perf_counter() - start, op=MPI.MAX)
        print(
            f"| {frame} | {h:g} | {d:g} | {l_over_b:g} | {done} | {why} | {where} | {done * d:.3f} "
            f"| {k:.6f} | {calm} | {wall:.1f} |",
            flush=True,
        )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=10)
    parser.add_argument("--until-failure", action="store_true")
    parser.add_argument(
        "--max-steps", type=int, default=100, help="step budget at d = 0.01 (scaled by 0.01/d)"
    )
    args = parser.parse_args()
    print_logs(step_logs(args.steps))
    if args.until_failure:
        print()
        until_failure(args.max_steps)


if __name__ == "__main__":
    main()
