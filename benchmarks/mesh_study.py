"""Mesh study of one load step for the study cases (docs/model.md §6): k, lag, Newton, DOFs, wall
time, ellipticity lost; writes CSV and a Markdown table (the README's).

    ./in-env python3 benchmarks/mesh_study.py --out results/mesh_study
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from hypoflow.fe.case import STUDY_CASES, CaseParameters, solve_case
from hypoflow.support.errors import ConvergenceError

COLUMNS = [
    "case",
    "medium",
    "h",
    "h_core",
    "dofs",
    "reduction_coefficient",
    "lag_deg_per_cycle",
    "newton_iterations",
    "wall_s",
    "ellipticity_lost_fraction",
    "steadiness_max",
    "steadiness_median",
]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--h", type=float, nargs="+", default=[0.1, 0.07, 0.05, 0.035, 0.025])
    parser.add_argument("--cases", nargs="+", default=list(STUDY_CASES))
    parser.add_argument("--media", nargs="+", default=["viscous", "hypoplastic"])
    parser.add_argument("--out", type=Path, default=Path("results/mesh_study"))
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in args.cases:
        a_over_b, r_over_b = STUDY_CASES[name]
        for medium in args.media:
            for h in args.h:
                params = CaseParameters(
                    a_over_b=a_over_b,
                    r_over_b=r_over_b,
                    medium=medium,
                    h=h,
                    h_core=h / 4,
                    l_over_b=0.0,
                )
                try:
                    s = solve_case(params).summary.as_json()
                except ConvergenceError as exc:
                    s = {"h": h, "h_core": h / 4, "newton_iterations": f"failed: {str(exc)[:60]}"}
                row = {"case": name, "medium": medium, **{k: s.get(k) for k in COLUMNS[2:]}}
                rows.append(row)
                print(row, flush=True)
    with open(args.out / "mesh_study.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)

    def fmt(v, spec):
        return "–" if v is None or isinstance(v, str) else format(v, spec)

    lines = [
        "| case | medium | h / h_core | DOFs | k | lag °/cycle | Newton it. | wall s | "
        "ellipticity lost | steadiness max / median |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['case']} | {r['medium']} | {r['h']:g} / {r['h_core']:g} | {fmt(r['dofs'], 'd')} "
            f"| {fmt(r['reduction_coefficient'], '.6f')} | {fmt(r['lag_deg_per_cycle'], '+.3f')} | "
            f"{r['newton_iterations']} | {fmt(r['wall_s'], '.1f')} | "
            f"{fmt(r['ellipticity_lost_fraction'] and 100 * r['ellipticity_lost_fraction'], '.1f')}"
            f"{'' if r['ellipticity_lost_fraction'] is None else ' %'} | "
            f"{fmt(r['steadiness_max'], '.3g')} / {fmt(r['steadiness_median'], '.3g')} |"
        )
    (args.out / "mesh_study.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
