"""The converged study (docs/model.md §7, docs/results.md): k of the nonlocal hypoplastic medium for
cases A, B, C and internal lengths ℓ/b on a sequence of meshes, with the observed order and a
Richardson estimate.

    ./in-env python3 benchmarks/regularised_study.py --out results/regularised_study
    ./in-env python3 benchmarks/regularised_study.py --law vw96 --material karlsruhe \
        --l-over-b 0.05 --h 0.1 0.07 0.05 0.035 --out results/regularised_study_vw96

On graded meshes (docs/model.md §3 "Meshes": a band of width W around the core meshed at h_band = F
h, the whole family refined together, so that Richardson's h is any of its sizes):

    ./in-env python3 benchmarks/regularised_study.py --l-over-b 0.005 --h 0.07 0.05 0.035 \
        --band-width 0.2 --h-band-over-h 0.05 --solver iterative --out results/kl_0005
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from hypoflow.fe.case import STUDY_CASES, CaseParameters, solve_case
from hypoflow.studies.convergence import extrapolated_fields
from hypoflow.support.errors import ConvergenceError


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--h", type=float, nargs="+", default=[0.1, 0.07, 0.05, 0.035, 0.025])
    parser.add_argument("--l-over-b", type=float, nargs="+", default=[0.1, 0.05, 0.02])
    parser.add_argument("--cases", nargs="+", default=list(STUDY_CASES))
    parser.add_argument("--initial", default="steady")
    parser.add_argument("--law", default="khw95")
    parser.add_argument("--material", default=None)
    parser.add_argument("--out", type=Path, default=Path("results/regularised_study"))
    parser.add_argument(
        "--band-width", type=float, default=None, help="graded meshes: the band's width / b"
    )
    parser.add_argument(
        "--h-band-over-h", type=float, default=None, help="graded meshes: h_band / h"
    )
    parser.add_argument("--solver", default="direct", choices=("direct", "iterative"))
    parser.add_argument("--max-cells", type=int, default=3_000_000)
    parser.add_argument(
        "--table", nargs="+", type=Path, help="only print the Markdown table of these study.json"
    )
    args = parser.parse_args()
    if (args.band_width is None) != (args.h_band_over_h is None):
        parser.error("--band-width and --h-band-over-h go together")
    if args.table:
        print(table([r for path in args.table for r in json.loads(path.read_text())]))
        return
    args.out.mkdir(parents=True, exist_ok=True)
    records = []
    for name in args.cases:
        a_over_b, r_over_b = STUDY_CASES[name]
        for ell in args.l_over_b:
            runs = []
            for h in args.h:
                band = (
                    {}
                    if args.band_width is None
                    else {"h_band": args.h_band_over_h * h, "band_width": args.band_width}
                )
                params = CaseParameters(
                    a_over_b=a_over_b,
                    r_over_b=r_over_b,
                    h=h,
                    h_core=h / 4,
                    **band,
                    l_over_b=ell,
                    initial=args.initial,
                    law=args.law,
                    material=args.material,
                    solver=args.solver,
                    max_cells=args.max_cells,
                )
                try:
                    solved = solve_case(params)
                    s = solved.summary.as_json()
                    runs.append(
                        {
                            k: s[k]
                            for k in (
                                "h",
                                "h_band",
                                "band_width",
                                "dofs",
                                "reduction_coefficient",
                                "newton_iterations",
                                "linear_iterations",
                                "solver",
                                "wall_s",
                                "steadiness_max",
                                "steadiness_median",
                                "ellipticity_lost_fraction",
                            )
                        }
                    )
                    solved.problem.destroy()
                except ConvergenceError as exc:
                    runs.append({"h": h, "failed": str(exc)[:120]})
                print(name, ell, runs[-1], flush=True)
            record = {
                "case": name,
                "law": params.law,
                "material": params.material_name,
                "l_over_b": ell,
                "runs": runs,
                **extrapolated_fields(runs),
            }
            records.append(record)
            print(json.dumps({k: v for k, v in record.items() if k != "runs"}), flush=True)
            (args.out / "study.json").write_text(json.dumps(records, indent=1))
    (args.out / "study.md").write_text(table(records) + "\n")


def table(records: list[dict]) -> str:
    """One row per case and ℓ: k on each mesh (h, or h/h_band on a graded mesh), the observed order
    and the extrapolated k."""
    lines = [
        "| case | law | ℓ/b | k on h = … (DOFs, Newton it., s) | order | k extrapolated ± error | "
        "lag °/cycle |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in records:
        runs = "<br>".join(
            f"{run['h']:g}"
            + (f"/{run['h_band']:g}" if run.get("h_band") else "")
            + ": "
            + (
                f"{run['reduction_coefficient']:.7f} ({run['dofs']}, {run['newton_iterations']}, "
                f"{run['wall_s']:.1f})"
                if "failed" not in run
                else "failed"
            )
            for run in r["runs"]
        )
        if "k_extrapolated" in r:
            k, err = r["k_extrapolated"], r["k_error"]
            tail = f"{r['order']:.2f} | {k:.6f} ± {err:.1e} | {360 * (1 - k):+.3f}"
        else:
            tail = f"– | {r.get('extrapolation', 'too few meshes')} | –"
        law = f"{r.get('law', 'khw95')} ({r.get('material', 'lavrikov2002')})"
        lines.append(f"| {r['case']} | {law} | {r['l_over_b']:g} | {runs} | {tail} |")
    return "\n".join(lines)


if __name__ == "__main__":
    main()
