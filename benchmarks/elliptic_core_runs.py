"""An elliptic core (R = 2) turning in the sand over the loading cycles, against the liquid
(docs/results.md "Elliptic cores in the sand: runs").

    ./in-env python3 benchmarks/elliptic_core_runs.py [--angles 0 90] [--only polar-vw96 ...]
        [--max-wall 600]

Each configuration is one `hypoflow run --core-shape ellipse --core-aspect 2 --core-angle φ0
--cycles C --json` of case A (a/b 1.1, r/b 0.21 the long semi-axis, d 0.01) into
results/elliptic_core_runs/NAME-phiφ0, in the core frame (the default of an elliptic core); the
command is printed so any row can be rerun by hand.  A run that takes longer than --max-wall
seconds is interrupted (SIGINT) and read from its OUT.partial.  From the step log: the core's
orientation φ (`core_angle_deg`) against the boundary travel n d / b, k of each step, the
rotation rate dφ/dstep over the first orientation period (180°, or what the run reached), whether
the rate stays near zero for many steps (locked) or turns negative (reversed), φ after each
cycle, and k when φ (mod 180°) passes 0, 45, 90, 135° against the first-step k of a fresh
`hypoflow solve --core-angle φ` (the difference is the state's memory).
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

OUT = Path("results/elliptic_core_runs")

CASE = ["--a-over-b", "1.1", "--r-over-b", "0.21", "--d", "0.01"]
CORE = ["--core-shape", "ellipse", "--core-aspect", "2"]

#: name → (extra options, cycles asked for)
CONFIGURATIONS: dict[str, tuple[list[str], float]] = {
    "viscous": (["--medium", "viscous"], 2.0),
    "khw95-regularised": (["--medium", "hypoplastic", "--law", "khw95"], 2.0),
    "vw96-regularised": (["--medium", "hypoplastic", "--law", "vw96"], 2.0),
    "polar-vw96": (["--medium", "polar", "--law", "vw96"], 1.5),
}

#: orientations (degrees) at which the run's k is compared with a fresh one-step k
PROBES = (0.0, 45.0, 90.0, 135.0)

#: a rate below this fraction of the uniform one (360° k=1 per cycle) counts as "near zero"
LOCK_FRACTION = 0.05
#: ... for at least this many consecutive steps to count as locked
LOCK_STEPS = 20


def hypoflow(args: list[str], max_wall: float | None = None) -> tuple[dict | None, str, float]:
    command = [sys.executable, "-m", "hypoflow", *args]
    print("  $", shlex.join(["hypoflow", *args]), file=sys.stderr, flush=True)
    start = time.perf_counter()
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        stdout, stderr = process.communicate(timeout=max_wall)
    except subprocess.TimeoutExpired:
        process.send_signal(signal.SIGINT)
        try:
            stdout, stderr = process.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            process.kill()
            stdout, stderr = process.communicate()
        stderr += "\n(interrupted after --max-wall)"
    wall = time.perf_counter() - start
    try:
        summary = json.loads(stdout)
    except json.JSONDecodeError:
        summary = None
    return summary, stderr, wall


def fresh_k(options: list[str], angle: float) -> float | None:
    summary, stderr, _ = hypoflow(
        ["solve", *CASE, *CORE, "--core-angle", f"{angle:g}", *options, "--json"]
    )
    if summary is None:
        print(stderr.strip().splitlines()[-1:] or ["no output"], file=sys.stderr)
        return None
    return summary["reduction_coefficient"]


def read_log(out: Path) -> tuple[list[dict], dict | None]:
    for directory in (out, out.with_name(out.name + ".partial")):
        if (directory / "steps.json").exists():
            steps = json.loads((directory / "steps.json").read_text())
            summary_file = directory / "summary.json"
            summary = json.loads(summary_file.read_text()) if summary_file.exists() else None
            return steps, summary
    return [], None


def stop_reason(summary: dict | None, stderr: str) -> str:
    if summary is None:
        lines = [line for line in stderr.strip().splitlines() if line.strip()]
        return lines[-1] if lines else "no output"
    stopped = summary.get("stopped", "?")
    stop = summary.get("stop")
    if stopped != "error" or not stop:
        return stopped
    text = stop.get("kind", "error")
    if stop.get("quantity"):
        text += f": {stop['quantity']}"
    if stop.get("point"):
        x1, x2 = stop["point"]
        text += f" at r = {math.hypot(x1, x2):.3f}, {math.degrees(math.atan2(x2, x1)):.0f}°"
    if stop.get("message"):
        text += f" ({stop['message']})"
    return text


def analyse(steps: list[dict], phi0: float, steps_per_cycle: float, d: float) -> dict:
    angles = [phi0] + [s["core_angle_deg"] for s in steps]
    rates = [b - a for a, b in zip(angles[:-1], angles[1:], strict=True)]  # degrees a step
    uniform = 360.0 / steps_per_cycle  # the rate of k = 1
    # the first orientation period: until the core has turned 180° from φ0 (an R = 2 ellipse
    # is the same after half a turn)
    period = len(rates)
    for n, angle in enumerate(angles[1:], start=1):
        if abs(angle - phi0) >= 180.0:
            period = n
            break
    window = rates[:period]
    full = bool(rates) and abs(angles[period] - phi0) >= 180.0
    locked_run, longest = 0, 0
    for rate in rates:
        locked_run = locked_run + 1 if abs(rate) < LOCK_FRACTION * uniform else 0
        longest = max(longest, locked_run)
    reversed_steps = [n for n, rate in enumerate(rates, start=1) if rate < 0.0]
    after_cycle = {}
    for c in (1, 2):
        n = round(c * steps_per_cycle)
        if n <= len(steps):
            after_cycle[c] = angles[n]
    # the run's k where φ (mod 180°) passes each probe: step j + 1 starts at angles[j] and ends
    # at angles[j + 1]; its k belongs to its start, so k is interpolated between ks[j] and
    # ks[j + 1] at the probe
    crossings: dict[float, list[dict]] = {p: [] for p in PROBES}
    ks = [s["reduction_coefficient"] for s in steps]
    for j in range(len(steps)):
        a, b = angles[j], angles[j + 1]
        if a == b:
            continue
        lo, hi = min(a, b), max(a, b)
        for p in PROBES:
            target = p + 180.0 * math.ceil((lo - p) / 180.0)
            if not (lo <= target < hi):
                continue
            t = (target - a) / (b - a)
            k_next = ks[j + 1] if j + 1 < len(ks) else ks[j]
            crossings[p].append(
                {
                    "step": j + 1,
                    "phi": target,
                    "travel_over_b": (j + t) * d,
                    "k": ks[j] + t * (k_next - ks[j]),
                }
            )
    return {
        "steps": len(steps),
        "turned_deg": angles[-1] - phi0,
        "rate_uniform_deg": uniform,
        "period_steps": period,
        "period_complete": full,
        "rate_min_deg": min(window) if window else None,
        "rate_max_deg": max(window) if window else None,
        "rate_mean_deg": sum(window) / len(window) if window else None,
        "rate_min_all_deg": min(rates) if rates else None,
        "rate_max_all_deg": max(rates) if rates else None,
        "longest_near_zero_steps": longest,
        "locked": longest >= LOCK_STEPS,
        "reversed_steps": len(reversed_steps),
        "first_reversed_step": reversed_steps[0] if reversed_steps else None,
        "phi_after_cycle": after_cycle,
        "k_at_probes": {f"{p:g}": crossings[p] for p in PROBES},
        "series": [
            {
                "step": s["step"],
                "travel_over_b": s["step"] * d,
                "core_angle_deg": s["core_angle_deg"],
                "k": s["reduction_coefficient"],
                "omega": s["omega"],
            }
            for s in steps
        ],
    }


def run_one(name: str, phi0: float, max_wall: float, analyse_only: bool = False) -> dict:
    options, cycles = CONFIGURATIONS[name]
    out = OUT / f"{name}-phi{phi0:g}"
    args = [
        "run",
        *CASE,
        *CORE,
        "--core-angle",
        f"{phi0:g}",
        *options,
        "--cycles",
        f"{cycles:g}",
        "--series-every",
        "100000",
        "--checkpoint-every",
        "100000",
        "--out",
        str(out),
        "--overwrite",
        "--json",
    ]
    record = OUT / f"{out.name}.run.json"
    if analyse_only and record.exists():
        summary, stderr, wall = json.loads(record.read_text())
    else:
        summary, stderr, wall = hypoflow(args, max_wall)
        record.write_text(json.dumps([summary, stderr, wall]) + "\n")
    steps, partial_summary = read_log(out)
    summary = summary or partial_summary
    steps_per_cycle = (summary or {}).get("steps_per_cycle") or 660.1085094137696
    row = {
        "name": name,
        "phi0": phi0,
        "cycles_asked": cycles,
        "command": shlex.join(["hypoflow", *args]),
        "wall_s": wall,
        "stop": stop_reason(summary, stderr),
        "steps_per_cycle": steps_per_cycle,
        "stderr_tail": stderr.strip().splitlines()[-5:],
    }
    row.update(analyse(steps, phi0, steps_per_cycle, 0.01))
    row["cycles_done"] = row["steps"] / steps_per_cycle
    return row


def fmt(x: float | None, spec: str = ".4f") -> str:
    return "–" if x is None else format(x, spec)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--angles", type=float, nargs="*", default=[0.0], help="φ0, degrees")
    parser.add_argument("--only", nargs="*", default=None, help="configuration names")
    parser.add_argument("--max-wall", type=float, default=900.0, help="seconds a run")
    parser.add_argument("--no-fresh", action="store_true", help="skip the one-step k(φ)")
    parser.add_argument(
        "--analyse-only", action="store_true", help="read the runs already in results/"
    )
    args = parser.parse_args()
    names = args.only or list(CONFIGURATIONS)
    OUT.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    rows = [
        run_one(name, phi0, args.max_wall, args.analyse_only)
        for phi0 in args.angles
        for name in names
    ]
    fresh: dict[str, dict[str, float | None]] = {}
    fresh_file = OUT / "fresh.json"
    if args.analyse_only and fresh_file.exists():
        fresh = json.loads(fresh_file.read_text())
    elif not args.no_fresh:
        for name in names:
            fresh[name] = {f"{p:g}": fresh_k(CONFIGURATIONS[name][0], p) for p in PROBES}
        fresh_file.write_text(json.dumps(fresh, indent=1) + "\n")

    print("\ncase A (a/b 1.1, r/b 0.21), elliptic core R = 2, d = 0.01, core frame\n")
    print(
        "| configuration | φ0 | steps | cycles | stop | φ after cycle 1 / 2 (°) | turned (°) | "
        "rate min / max / mean (°/step) over | min rate / uniform | locked? | reversed? | "
        "wall (s) |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        after = r["phi_after_cycle"]
        cyc = " / ".join(fmt(after.get(c), ".1f") for c in (1, 2))
        over = (
            f"180° ({r['period_steps']} steps)"
            if r["period_complete"]
            else f"{r['turned_deg']:.1f}° reached"
        )
        rate = (
            f"{fmt(r['rate_min_deg'])} / {fmt(r['rate_max_deg'])} / "
            f"{fmt(r['rate_mean_deg'])}, {over}"
        )
        locked = "no"
        if r["locked"]:
            locked = f"yes ({r['longest_near_zero_steps']} steps)"
        rev = "no" if not r["reversed_steps"] else f"{r['reversed_steps']} steps"
        print(
            f"| {r['name']} | {r['phi0']:g} | {r['steps']} | {r['cycles_done']:.3f} | "
            f"{r['stop']} | {cyc} | {r['turned_deg']:.1f} | {rate} | "
            f"{fmt(r['rate_min_all_deg'] / r['rate_uniform_deg'], '.3f')} | {locked} | {rev} | "
            f"{r['wall_s']:.0f} |"
        )
    print(f"\nuniform rate (k = 1): {360.0 / rows[0]['steps_per_cycle']:.4f} °/step\n")
    if fresh:
        print("k when the core passes φ (run, first passes) against a fresh one-step k at φ\n")
        print("| configuration | φ0 | φ | fresh k | run k at passes (travel n d / b) |")
        print("|---|---|---|---|---|")
        for r in rows:
            for p in PROBES:
                passes = r["k_at_probes"][f"{p:g}"][:4]
                text = ", ".join(f"{c['k']:.5f} ({c['travel_over_b']:.2f})" for c in passes)
                print(
                    f"| {r['name']} | {r['phi0']:g} | {p:g} | "
                    f"{fmt(fresh[r['name']][f'{p:g}'], '.5f')} | {text or '–'} |"
                )
    total = time.perf_counter() - start
    print(f"\ntotal wall time {total:.0f} s")
    (OUT / "table.json").write_text(
        json.dumps({"rows": rows, "fresh": fresh, "wall_s": total}, indent=1) + "\n"
    )


if __name__ == "__main__":
    main()
