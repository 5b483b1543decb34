"""How far the evolving medium goes through the loading cycles, and what stops it (docs/results.md
"Through the loading cycles").

    ./in-env python3 benchmarks/cycles.py [--cycles 15] [--d 0.005] [--only bonded-l0.05 ...]

Each configuration is one `hypoflow run --cycles N --json` into results/cycles/NAME (the command
is printed, so any row can be rerun by hand).  Prints a markdown table: configuration → steps,
boundary travel n d / b and cycles reached → why it stopped (the quantity, the point, and that
point's state at its last step: tr σ, e, tr D/(d/b), the plane-stress margin) → k at the end,
the core's angle relative to the loading (evolving, and the first step's frozen), steadiness.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import subprocess
import sys
import time
from pathlib import Path

OUT = Path("results/cycles")

#: name → extra options of `hypoflow run` (case A, h = 0.1)
CONFIGURATIONS: dict[str, list[str]] = {
    "bonded-l0.05": ["--l-over-b", "0.05"],
    "bonded-l0.02": ["--l-over-b", "0.02"],
    "bonded-l0.05-sigma33-100": ["--l-over-b", "0.05", "--sigma33-kpa", "-100"],
    "bonded-l0.05-lagrangian": ["--l-over-b", "0.05", "--frame", "lagrangian"],
    "bonded-l0.05-hcore0.0125": ["--l-over-b", "0.05", "--h-core", "0.0125"],
    "bonded-l0.05-d0.0025": ["--l-over-b", "0.05", "--d", "0.0025"],
    "bonded-l0.05-d0.01": ["--l-over-b", "0.05", "--d", "0.01"],
    "no-core-l0.05": ["--l-over-b", "0.05", "--r-over-b", "none"],
    **{
        f"frictional{delta}-l{l_over_b}": [
            "--l-over-b",
            l_over_b,
            "--core",
            "frictional",
            "--wall-friction-deg",
            delta,
        ]
        for l_over_b in ("0.05", "0.02")
        for delta in ("20", "30", "40")
    },
    # the second law (docs/model.md §10), Karlsruhe sand: from its steady state, and from a dense
    # and a loose isotropic start (σ = σ33 I; e_d, e_c, e_i = 0.509, 0.807, 0.961 there)
    **{
        f"vw96-{name}": ["--law", "vw96", "--material", "karlsruhe", "--l-over-b", "0.05", *options]
        for name, options in {
            "bonded": [],
            "frictional30": ["--core", "frictional", "--wall-friction-deg", "30"],
            "no-core": ["--r-over-b", "none"],
            "dense": ["--initial", "isotropic", "--void-ratio0", "0.60"],
            "loose": ["--initial", "isotropic", "--void-ratio0", "0.90"],
        }.items()
    },
}


def run_one(name: str, options: list[str], cycles: float, d: float, extra: list[str]) -> dict:
    out = OUT / name
    # the configuration's own options after the common ones: argparse keeps the last one given
    command = [
        sys.executable,
        "-m",
        "hypoflow",
        "run",
        "--d",
        str(d),
        *options,
        "--cycles",
        str(cycles),
        "--checkpoint-every",
        "200",
        "--out",
        str(out),
        "--overwrite",
        "--json",
        *extra,
    ]
    print("  $", shlex.join(["hypoflow", *command[3:]]), file=sys.stderr, flush=True)
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True)
    wall = time.perf_counter() - start
    try:
        summary = json.loads(done.stdout)
    except json.JSONDecodeError:
        return {
            "name": name,
            "error": (done.stderr.strip().splitlines() or ["no output"])[-1],
            "wall_s": wall,
        }
    summary["name"], summary["wall_s_total"] = name, wall
    return summary


def cause(s: dict) -> str:
    stop = s.get("stop")
    if s.get("stopped") != "error" or not stop:
        return s.get("stopped", "?")
    if not stop.get("path"):
        return stop["kind"]
    last = stop["path"][-1]
    x1, x2 = stop["point"]
    angle = math.degrees(math.atan2(x2, x1))
    return (
        f"{stop['quantity']} at r = {math.hypot(x1, x2):.3f}, {angle:.0f}°: tr σ "
        f"{last['trace_kpa']:.1f} kPa, e {last['void_ratio']:.3f}, tr D/(d/b) "
        f"{last['trace_d_over_d']:+.2f}, margin {last['plane_stress_margin']:.2f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cycles", type=float, default=15.0)
    parser.add_argument("--d", type=float, default=0.005)
    parser.add_argument("--only", nargs="*", default=None, help="configuration names")
    args, extra = parser.parse_known_args()
    names = args.only or list(CONFIGURATIONS)
    rows = [run_one(name, CONFIGURATIONS[name], args.cycles, args.d, extra) for name in names]
    print(f"\nd = {args.d:g}, up to {args.cycles:g} cycles\n")
    print(
        "| configuration | steps | n d / b | cycles | stopped: why | k last | core − boundary, "
        "evolving / frozen (°) | steadiness median last | s/step (with start-up) |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for s in rows:
        if "steps" not in s:
            print(f"| {s['name']} | | | | {s['error']} | | | | |")
            continue
        angles = s.get("core_angle_relative_deg") or {}
        k = s.get("reduction_coefficient") if s.get("r_over_b") is not None else None
        turned = (
            f"{angles['evolving']:+.3f} / {angles['frozen_first_step']:+.3f}" if angles else "–"
        )
        median = s.get("steadiness_median")
        per_step = s["wall_s_total"] / max(s["steps"], 1)
        print(
            f"| {s['name']} | {s['steps']} | {s['travel_over_b']:.3f} | "
            f"{s['steps'] / s['steps_per_cycle']:.3f} | {cause(s)} | "
            f"{'–' if k is None else f'{k:.6f}'} | {turned} | "
            f"{median if median is None else f'{median:.3g}'} | {per_step:.3f} |"
        )
    (OUT / "table.json").write_text(json.dumps(rows, indent=1, default=str) + "\n")


if __name__ == "__main__":
    main()
