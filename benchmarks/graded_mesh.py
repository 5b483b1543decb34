"""Uniform against graded meshes at equal error (docs/model.md §3 "Meshes", docs/results.md "Graded
meshes"): k of case A and its DOFs.

    ./in-env python3 benchmarks/graded_mesh.py --l-over-b 0.05 --reference 1.00706486
    ./in-env python3 benchmarks/graded_mesh.py --l-over-b 0.01 --uniform 0.05 0.035 0.025 \\
        --graded 0.05/0.005/0.2 0.035/0.0035/0.2 0.05/0.005/0.4

Uniform meshes are ``--h H`` with the core's size H/4 (the study's meshes); graded ones are
``H/H_BAND/W``: bulk H, the band of width W around the core at H_BAND (docs/model.md §3
"Meshes").  The error is |k − reference|, the reference a k converged by Richardson on finer
meshes (docs/results.md "Graded meshes"); without ``--reference`` the finest uniform mesh's k.
"""

from __future__ import annotations

import argparse
import json

from hypoflow.fe.case import CaseParameters, solve_case


def _k(params: CaseParameters) -> dict:
    case = solve_case(params)
    s = case.summary.as_json()
    case.problem.destroy()
    return {
        "h": s["h"],
        "h_band": s["h_band"],
        "band_width": s["band_width"],
        "dofs": s["dofs"],
        "k": s["reduction_coefficient"],
        "solver": s["solver"],
        "wall_s": s["wall_s"],
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--l-over-b", type=float, default=0.05)
    parser.add_argument(
        "--uniform", type=float, nargs="*", default=[0.07, 0.05, 0.035, 0.025, 0.0175]
    )
    parser.add_argument(
        "--graded",
        nargs="*",
        default=[
            "0.07/0.025/0.2",
            "0.05/0.025/0.2",
            "0.05/0.025/0.4",
            "0.05/0.0125/0.2",
            "0.035/0.0175/0.2",
            "0.035/0.0125/0.4",
        ],
    )
    parser.add_argument("--reference", type=float, default=None)
    parser.add_argument("--solver", default="direct", choices=("direct", "iterative"))
    args = parser.parse_args()
    rows = []
    for h in args.uniform:
        rows.append(
            {
                "mesh": "uniform",
                **_k(
                    CaseParameters(
                        h=h,
                        h_core=h / 4,
                        l_over_b=args.l_over_b,
                        solver=args.solver,
                        max_cells=5_000_000,
                    )
                ),
            }
        )
        print(json.dumps(rows[-1]), flush=True)
    for spec in args.graded:
        h, h_band, width = (float(x) for x in spec.split("/"))
        rows.append(
            {
                "mesh": "graded",
                **_k(
                    CaseParameters(
                        h=h,
                        h_core=h / 4,
                        h_band=h_band,
                        band_width=width,
                        l_over_b=args.l_over_b,
                        solver=args.solver,
                        max_cells=5_000_000,
                    )
                ),
            }
        )
        print(json.dumps(rows[-1]), flush=True)
    reference = (
        args.reference
        if args.reference is not None
        else min((r for r in rows if r["mesh"] == "uniform"), key=lambda r: r["h"])["k"]
    )
    print(f"\nreference k = {reference:.10f}\n")
    print("| mesh | h | h_band | band width | DOFs | k | error |")
    print("|---|---|---|---|---|---|---|")
    for r in sorted(rows, key=lambda r: r["dofs"]):
        band = f"{r['h_band']:g} | {r['band_width']:g}" if r["h_band"] is not None else "– | –"
        print(
            f"| {r['mesh']} | {r['h']:g} | {band} | {r['dofs']:,} | {r['k']:.10f} | "
            f"{abs(r['k'] - reference):.2e} |"
        )


if __name__ == "__main__":
    main()
