"""Jeffery's law for a rigid elliptic core in the viscous liquid (docs/model.md §13, docs/
verification.md "Elliptic cores: Jeffery's law"): k measured against k exact, the gap, its mesh
independence and its order in r/b.

    ./in-env python3 benchmarks/jeffery.py --json results/jeffery.json

One load step of the Kepler loading (a/b = 1.1 by default), the liquid, the single centred core
of aspect R = long / short at the angle φ of its long axis from x1, r/b its long semi-axis, h_core
= r / DIVISOR.  The Kepler flow per step is homogeneous, v = (d/b)(−(a/b) x2, (b/a) x1): D11 = D22
= 0, D12 = (d/b)(b/a − a/b)/2, and its rotation ω_f = (d/b)(b/a + a/b)/2.  Jeffery (1922): a rigid
ellipse in an unbounded linear flow turns at

    dφ/dt = ω_f + (R² − 1)/(R² + 1) (D12 cos 2φ − ½ (D11 − D22) sin 2φ),

so k exact = that rate per step times cycle_steps / 2π.  The gap k − k exact is the finite
domain's (the core's disturbance reaches the driven boundary) plus the mesh's; the refinement
column (R = 2, φ = 0: h_core r/12, r/24, r/48 on the bulk h, then r/48 on a finer bulk) and the
order of the gap in r/b (on the finer meshes) separate them.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

from hypoflow.fe.case import CaseParameters, solve_case
from hypoflow.homogeneous.jeffery import jeffery_rate
from hypoflow.homogeneous.kepler import kepler_velocity_gradient


def jeffery_k(a_over_b: float, aspect: float, angle_deg: float, d: float, cycle_steps: float):
    """k of Jeffery's law (Eq. 13.1) for the Kepler loading of the ellipse a/b (b = 1)."""
    rate = jeffery_rate(math.radians(angle_deg), aspect, kepler_velocity_gradient(a_over_b, d))
    return rate * cycle_steps / (2.0 * math.pi)


def measure(
    a_over_b: float, aspect: float, angle_deg: float, r_over_b: float, h: float, divisor: float
) -> dict:
    """One solve: k measured and exact, the gap, the DOFs."""
    circle = aspect == 1.0
    params = CaseParameters(
        a_over_b=a_over_b,
        r_over_b=r_over_b,
        medium="viscous",
        loading="kepler",
        core_shape="circle" if circle else "ellipse",
        core_aspect=None if circle else aspect,
        core_angle_deg=angle_deg,
        h=h,
        h_core=r_over_b / divisor,
    )
    case = solve_case(params)
    s = case.summary
    exact = jeffery_k(a_over_b, aspect, angle_deg, s.d, case.problem.cycle_steps)
    case.problem.destroy()
    return {
        "aspect": aspect,
        "angle_deg": angle_deg,
        "r_over_b": r_over_b,
        "h": h,
        "h_core": params.h_core,
        "divisor": divisor,
        "k": s.reduction_coefficient,
        "k_exact": exact,
        "gap": s.reduction_coefficient - exact,
        "dofs": s.dofs,
        "wall_s": s.wall_s,
    }


def order_fit(r: list[float], gaps: list[float]) -> dict:
    """The local orders of |gap| between neighbouring r/b, and the least-squares order of all."""
    r_arr, g_arr = np.asarray(r), np.abs(np.asarray(gaps))
    local = [
        math.log(g_arr[i] / g_arr[i + 1]) / math.log(r_arr[i] / r_arr[i + 1])
        for i in range(len(r) - 1)
    ]
    slope, _ = np.polyfit(np.log(r_arr), np.log(g_arr), 1)
    return {"local": local, "fit": float(slope)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--a-over-b", type=float, default=1.1)
    parser.add_argument("--aspects", type=float, nargs="+", default=[1.0, 1.5, 2.0, 4.0])
    parser.add_argument("--angles", type=float, nargs="+", default=[0.0, 30.0, 60.0, 90.0, 135.0])
    parser.add_argument("--r-over-b", type=float, nargs="+", default=[0.025, 0.0125, 0.00625])
    parser.add_argument("--h", type=float, default=0.1, help="bulk element size / b")
    parser.add_argument("--divisor", type=float, default=24.0, help="h_core = r / DIVISOR")
    parser.add_argument(
        "--refine", type=float, nargs="+", default=[12.0, 24.0, 48.0], help="R = 2, φ = 0"
    )
    parser.add_argument(
        "--order-divisor", type=float, default=48.0, help="h_core = r / this for the order fit"
    )
    parser.add_argument("--order-h", type=float, default=0.05, help="bulk h for the order fit")
    parser.add_argument("--json", type=Path, default=Path("results/jeffery.json"))
    args = parser.parse_args()

    rows = []
    for aspect in args.aspects:
        # the circle's k does not depend on φ: one orientation is enough
        angles = args.angles[:1] if aspect == 1.0 else args.angles
        for angle in angles:
            for r in args.r_over_b:
                rows.append(measure(args.a_over_b, aspect, angle, r, args.h, args.divisor))
                print(json.dumps(rows[-1]), flush=True)
    refine = {}
    for r in args.r_over_b:
        refine[r] = []
        for divisor in args.refine:
            same = [
                x
                for x in rows
                if x["aspect"] == 2.0 and x["angle_deg"] == 0 and x["r_over_b"] == r
                if x["divisor"] == divisor
            ]
            m = same[0] if same else measure(args.a_over_b, 2.0, 0.0, r, args.h, divisor)
            refine[r].append(m)
            print(json.dumps(m), flush=True)
        # and the bulk refined too: h_core r/order_divisor on the order fit's bulk h
        refine[r].append(measure(args.a_over_b, 2.0, 0.0, r, args.order_h, args.order_divisor))
        print(json.dumps(refine[r][-1]), flush=True)
    # the order of the gap in r/b, R = 2 every φ, on the finer core mesh
    orders = {}
    for angle in args.angles:
        ms = []
        for r in args.r_over_b:
            done = [
                m
                for m in refine.get(r, [])
                if angle == 0 and m["divisor"] == args.order_divisor and m["h"] == args.order_h
            ]
            ms.append(
                done[0]
                if done
                else measure(args.a_over_b, 2.0, angle, r, args.order_h, args.order_divisor)
            )
        orders[angle] = {
            "gaps": [m["gap"] for m in ms],
            **order_fit(args.r_over_b, [m["gap"] for m in ms]),
        }
        print(json.dumps({"angle_deg": angle, **orders[angle]}), flush=True)

    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(
        json.dumps(
            {
                "rows": rows,
                "refine": {str(r): v for r, v in refine.items()},
                "orders": {str(a): v for a, v in orders.items()},
            },
            indent=1,
        )
        + "\n"
    )

    head = " · ".join(f"r/{d:g}" for d in args.refine)
    head += f" · r/{args.order_divisor:g} with h {args.order_h:g}"
    lines = [
        f"| R | φ ° | r/b | k measured | k exact | gap | DOFs | gap at h_core {head} |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for x in rows:
        extra = "–"
        if x["aspect"] == 2.0 and x["angle_deg"] == 0 and x["r_over_b"] in refine:
            extra = " · ".join(f"{m['gap']:+.2e}" for m in refine[x["r_over_b"]])
        lines.append(
            f"| {x['aspect']:g} | {x['angle_deg']:g} | {x['r_over_b']:g} | {x['k']:.8f} | "
            f"{x['k_exact']:.8f} | {x['gap']:+.2e} | {x['dofs']:,} | {extra} |"
        )
    lines += [
        "",
        f"Order of |gap| in r/b, R = 2, h = {args.order_h:g}, h_core = r/{args.order_divisor:g}:",
        "",
        "| φ ° | "
        + " | ".join(f"gap at r/b {r:g}" for r in args.r_over_b)
        + " | local orders | fitted order |",
        "|---|" + "---|" * (len(args.r_over_b) + 2),
    ]
    for angle, o in orders.items():
        lines.append(
            f"| {angle:g} | "
            + " | ".join(f"{g:+.2e}" for g in o["gaps"])
            + f" | {', '.join(f'{p:.2f}' for p in o['local'])} | {o['fit']:.2f} |"
        )
    print("\n".join(lines))


if __name__ == "__main__":
    main()
