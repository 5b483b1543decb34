"""The frictional core (docs/model.md §9): k of case A (ℓ/b = 0.05) for wall friction
angles δ (80°: the sticking limit) on three meshes (h_core = h/4) with the observed order and a
Richardson estimate, beside the bonded core; the wall's open and slipping fractions, the slip, the
traction jump and Newton's iterations; and, on one mesh, how k depends on the load step d (the first
step also relaxes the initial traction outside the friction cone, which does not scale with d).

    ./in-env python3 benchmarks/interface_study.py --out results/interface_study
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from hypoflow.fe.case import CaseParameters, solve_case
from hypoflow.fe.problem import INTERFACE_KEYS
from hypoflow.studies.convergence import extrapolated_fields
from hypoflow.support.errors import ConvergenceError

KEYS = (
    "h",
    "dofs",
    "reduction_coefficient",
    "newton_iterations",
    "wall_s",
    *INTERFACE_KEYS,
    "core_moment",
    "d",
)


def solve(h: float, delta: float | None, d: float = 0.01) -> dict:
    core = {"core": "frictional", "wall_friction_deg": delta} if delta is not None else {}
    params = CaseParameters(h=h, h_core=h / 4, l_over_b=0.05, d=d, **core)
    try:
        case = solve_case(params)
    except ConvergenceError as exc:
        return {"h": h, "d": d, "failed": str(exc)[:160]}
    case.problem.destroy()
    s = case.summary.as_json()
    return {k: s[k] for k in KEYS}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--h", type=float, nargs="+", default=[0.2, 0.1, 0.05])
    parser.add_argument("--delta", type=float, nargs="+", default=[20.0, 30.0, 40.0, 80.0])
    parser.add_argument("--d-study", type=float, nargs="+", default=[0.005, 0.01, 0.02])
    parser.add_argument("--d-study-h", type=float, default=0.1)
    parser.add_argument("--out", type=Path, default=Path("results/interface_study"))
    parser.add_argument(
        "--table", type=Path, help="only print the Markdown tables of this study.json"
    )
    args = parser.parse_args()
    if args.table:
        print(tables(json.loads(args.table.read_text())))
        return
    args.out.mkdir(parents=True, exist_ok=True)
    study: dict = {"meshes": [], "d_study": []}
    for delta in [None, *args.delta]:
        runs = []
        for h in args.h:
            runs.append(solve(h, delta))
            print(delta, runs[-1], flush=True)
        record = {"wall_friction_deg": delta, "runs": runs, **extrapolated_fields(runs)}
        study["meshes"].append(record)
        (args.out / "study.json").write_text(json.dumps(study, indent=1))
    for delta in [value for value in args.delta if value < 80]:  # δ = 80° is the bonded limit
        for d in args.d_study:
            study["d_study"].append({"wall_friction_deg": delta, **solve(args.d_study_h, delta, d)})
            print(study["d_study"][-1], flush=True)
        (args.out / "study.json").write_text(json.dumps(study, indent=1))
    (args.out / "study.md").write_text(tables(study) + "\n")
    print(tables(study))


def _delta(value: float | None) -> str:
    return "bonded" if value is None else f"{value:g}°"


def tables(study: dict) -> str:
    lines = [
        "| core | k on h = … (Newton it.) | order | k extrapolated ± error | lag °/cycle | open, "
        "slipping, outside the cone at the start (finest) | slip max/d, jump RMS kPa (finest) |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in study["meshes"]:
        runs = "<br>".join(
            f"{run['h']:g}: "
            + (
                f"{run['reduction_coefficient']:.7f} ({run['newton_iterations']})"
                if "failed" not in run
                else "failed"
            )
            for run in r["runs"]
        )
        if "k_extrapolated" in r:
            k, err = r["k_extrapolated"], r["k_error"]
            middle = f"{r['order']:.2f} | {k:.6f} ± {err:.1e} | {360 * (1 - k):+.3f}"
        else:
            middle = f"– | {r.get('extrapolation', 'too few meshes')} | –"
        finest = next((run for run in reversed(r["runs"]) if "failed" not in run), None)
        if finest is None or finest["open_fraction"] is None:
            wall = "– | –"
        else:
            wall = (
                f"{finest['open_fraction']:.3f}, {finest['slip_fraction']:.3f}, "
                f"{finest['wall_inadmissible_start_fraction']:.3f} | "
                f"{finest['wall_slip_max_over_d']:.4f}, "
                f"{finest['wall_traction_change_rms_kpa']:.2f}"
            )
        lines.append(f"| {_delta(r['wall_friction_deg'])} | {runs} | {middle} | {wall} |")
    if study.get("d_study"):
        lines += [
            "",
            "| δ | d | k | Newton it. | slipping | slip max/d | jump RMS kPa |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in study["d_study"]:
            if "failed" in r:
                lines.append(f"| {_delta(r['wall_friction_deg'])} | {r['d']:g} | failed | | | | |")
                continue
            lines.append(
                f"| {_delta(r['wall_friction_deg'])} | {r['d']:g} | "
                f"{r['reduction_coefficient']:.7f} | {r['newton_iterations']} | "
                f"{r['slip_fraction']:.3f} | {r['wall_slip_max_over_d']:.4f} | "
                f"{r['wall_traction_change_rms_kpa']:.2f} |"
            )
    return "\n".join(lines)


if __name__ == "__main__":
    main()
