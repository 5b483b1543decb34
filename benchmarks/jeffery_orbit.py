"""The liquid turns an elliptic core along the Jeffery orbit (docs/model.md §13, Eq. 13.1;
docs/verification.md "The Jeffery orbit of a run"): one loading cycle in the core frame at
several d, beside Eq. (13.1) integrated as an ODE.

    ./in-env python3 benchmarks/jeffery_orbit.py --json results/jeffery_orbit.json

A small core (r/b 0.025, aspect 2, the long axis along x1 at the start) in the Kepler flow of the
liquid.  The run's φ after each step is an explicit (Euler) integration of the core's rate,
which at this r/b is Eq. (13.1) to the confinement gap of the one-step table; the largest
deviation along the cycle and the deviation at its end give the order in d.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from hypoflow.fe.case import CaseParameters
from hypoflow.studies.orbit import liquid_orbit


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--r-over-b", type=float, default=0.025)
    parser.add_argument("--aspect", type=float, default=2.0)
    parser.add_argument("--d", type=float, nargs="+", default=[0.04, 0.02, 0.01])
    parser.add_argument("--h", type=float, default=0.1)
    parser.add_argument("--divisor", type=float, default=12.0, help="h_core = r / DIVISOR")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    rows = []
    for d in args.d:
        start = time.perf_counter()
        p = CaseParameters(
            medium="viscous",
            loading="kepler",
            core_shape="ellipse",
            core_aspect=args.aspect,
            r_over_b=args.r_over_b,
            h=args.h,
            h_core=args.r_over_b / args.divisor,
            d=d,
        )
        orbit = liquid_orbit(p)
        rows.append(
            {
                "d": d,
                "steps": len(orbit.phi) - 1,
                "dofs": orbit.dofs,
                "phi_end_deg": math.degrees(orbit.phi[-1]),
                "phi_exact_end_deg": math.degrees(orbit.exact[-1]),
                "end_deviation_deg": math.degrees(orbit.end_deviation),
                "largest_deviation_deg": math.degrees(orbit.largest_deviation),
                "wall_s": time.perf_counter() - start,
            }
        )
    print(
        "| d | steps | φ end (run) ° | φ end (Eq. 13.1) ° | deviation at the end ° | "
        "largest deviation ° | order (largest) | s |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for i, r in enumerate(rows):
        order = "–"
        if i:
            before = rows[i - 1]
            ratio = before["largest_deviation_deg"] / r["largest_deviation_deg"]
            order = f"{math.log(ratio) / math.log(before['d'] / r['d']):.2f}"
        print(
            f"| {r['d']:g} | {r['steps']} | {r['phi_end_deg']:.5f} | "
            f"{r['phi_exact_end_deg']:.5f} | {r['end_deviation_deg']:+.2e} | "
            f"{r['largest_deviation_deg']:.2e} | {order} | {r['wall_s']:.0f} |"
        )
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(
            json.dumps({"arguments": vars(args) | {"json": str(args.json)}, "rows": rows}, indent=1)
            + "\n"
        )


if __name__ == "__main__":
    main()
