"""The reduction coefficient k against the orientation φ of an elliptic core in the sand.

docs/results.md "Elliptic cores in the sand: k(φ)": k(φ) of an elliptic core (docs/model.md
§13) for the regularised and the polar medium and, for comparison, the viscous liquid.

    ./in-env python3 benchmarks/core_shape_sand.py --out results/core_shape_sand [--cases A C] \
        [--angles 0 15 ... 165] [--aspect 2] [--media regularised polar-khw95 polar-vw96 viscous] \
        [--families circle long area] [--loading constant-speed|kepler] [--resume]

One load step per row (hypoflow.fe.case.solve_case, from the steady state, the case's default
mesh), the core of aspect R = long / short semi-axis with its long axis at φ from x1. Three
families of a case (a/b, r/b): ``circle``, the study's disc of radius r (the reference: k does
not depend on φ, one row at φ = 0); ``long``, the ellipse whose long semi-axis is r (short r/R);
``area``, the ellipse of the disc's area, long semi-axis r √R (short r/√R). The ellipse is the same
under φ → φ + 180°, so φ = 0, 15, …, 165 covers every orientation.

For each (case, medium, family) of ellipses: k's least and greatest value and where, the
amplitude max − min, and the least-squares fit k(φ) ≈ k0 + k2 cos(2φ − 2φ*) (Jeffery's shape),
with its residual; the harmonic mean 1/⟨1/k⟩ over φ, the mean rate of a core that turns through
the orientations at the rate k(φ) (the time for a half turn is ∫ dφ / k); whether k < 0 or k
near 0 anywhere (a fixed point of the orbit, stable where dk/dφ < 0).

Writes into OUT: ``core_shape_sand.json`` (every row and every fit; rewritten after each solve,
so ``--resume`` continues a run that was stopped) and ``core_shape_sand.md`` (the tables that
are printed). Seconds are wall seconds of the whole solve_case (mesh, steady state, Newton) on
one rank; the first solve of a medium includes its forms' compilation.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np
from mpi4py import MPI

from hypoflow.fe.case import STUDY_CASES, CaseParameters, solve_case
from hypoflow.support.errors import HypoflowError

#: label → the fields of CaseParameters that make the medium
MEDIA: dict[str, dict] = {
    "regularised": {"medium": "hypoplastic"},
    "polar-khw95": {"medium": "polar"},
    "polar-vw96": {"medium": "polar", "law": "vw96"},
    "viscous": {"medium": "viscous"},
}

FAMILIES = ("circle", "long", "area")
FAMILY_TEXT = {
    "circle": "circle R = 1, radius r",
    "long": "R = {R:g}, long semi-axis r",
    "area": "R = {R:g}, the circle's area (long semi-axis r √R)",
}

#: |k| below this is "near 0": the core would turn less than 18° a cycle
NEAR_ZERO = 0.05


def geometry(case: str, family: str, aspect: float) -> dict:
    """The core's fields of CaseParameters for a family of a case."""
    a_over_b, r_over_b = STUDY_CASES[case]
    if family == "circle":
        return {"a_over_b": a_over_b, "r_over_b": r_over_b, "core_shape": "circle"}
    long = r_over_b if family == "long" else r_over_b * math.sqrt(aspect)
    return {
        "a_over_b": a_over_b,
        "r_over_b": long,
        "core_shape": "ellipse",
        "core_aspect": aspect,
    }


def measure(case: str, medium: str, family: str, aspect: float, phi: float, loading: str) -> dict:
    """One row: one load step of the case with the core at φ (collective)."""
    fields = {**geometry(case, family, aspect), "core_angle_deg": phi, **MEDIA[medium]}
    fields["loading"] = loading
    row = {**fields, "case": case, "configuration": medium, "family": family, "phi_deg": phi}
    start = time.perf_counter()
    try:
        solved = solve_case(CaseParameters(**fields))
    except HypoflowError as exc:
        return {**row, "failed": str(exc)[:300], "wall_s": time.perf_counter() - start}
    wall = MPI.COMM_WORLD.allreduce(time.perf_counter() - start, op=MPI.MAX)
    s = solved.summary
    row.update(
        k=s.reduction_coefficient,
        lag_deg_per_cycle=s.lag_deg_per_cycle,
        omega=s.omega,
        rotation_rate=s.rotation_rate,
        newton_iterations=s.newton_iterations,
        converged=s.converged,
        dofs=s.dofs,
        cells=s.cells,
        h=s.h,
        h_core=s.h_core,
        ellipticity_lost_fraction=s.ellipticity_lost_fraction,
        wall_s=wall,
    )
    solved.problem.destroy()
    return row


def jeffery_fit(phi_deg: np.ndarray, k: np.ndarray) -> dict:
    """Least squares k ≈ k0 + k2 cos(2φ − 2φ*), k2 ≥ 0, φ* in [0, 180): the orientation of the
    greatest k; and the residual (rms and largest).  Then with the next harmonic, k ≈ k0 +
    k2 cos(2φ − 2φ*) + k4 cos(4φ − 4φ4) (``with_4phi``), φ4 in [0, 90)."""
    two = np.radians(2 * phi_deg)
    A = np.column_stack([np.ones_like(two), np.cos(two), np.sin(two)])
    (k0, c, s), *_ = np.linalg.lstsq(A, k, rcond=None)
    residual = k - A @ np.array([k0, c, s])
    fit = {
        "k0": float(k0),
        "k2": float(math.hypot(c, s)),
        "phi_star_deg": float(math.degrees(0.5 * math.atan2(s, c)) % 180.0),
        "residual_rms": float(np.sqrt(np.mean(residual**2))),
        "residual_max": float(np.max(np.abs(residual))),
    }
    if len(k) >= 6:
        A4 = np.column_stack([A, np.cos(2 * two), np.sin(2 * two)])
        x, *_ = np.linalg.lstsq(A4, k, rcond=None)
        residual = k - A4 @ x
        fit["with_4phi"] = {
            "k0": float(x[0]),
            "k2": float(math.hypot(x[1], x[2])),
            "phi_star_deg": float(math.degrees(0.5 * math.atan2(x[2], x[1])) % 180.0),
            "k4": float(math.hypot(x[3], x[4])),
            "phi4_deg": float(math.degrees(0.25 * math.atan2(x[4], x[3])) % 90.0),
            "residual_rms": float(np.sqrt(np.mean(residual**2))),
            "residual_max": float(np.max(np.abs(residual))),
        }
    return fit


def asymmetry(phi_deg: np.ndarray, k: np.ndarray) -> float | None:
    """max |k(φ) − k(180° − φ)| / 2 over the pairs solved: the part of k(φ) that is not even
    about φ = 0 (zero for the liquid, whose field only changes sign with the loading's sense)."""
    values = dict(zip(np.round(phi_deg % 180.0, 9), k, strict=True))
    pairs = [
        abs(v - values[m]) / 2
        for p, v in values.items()
        if (m := round((180.0 - p) % 180.0, 9)) in values
    ]
    return float(max(pairs)) if pairs else None


def _key(r: dict) -> tuple:
    return r["case"], r["configuration"], r["family"]


def analyse(rows: list[dict]) -> list[dict]:
    """One entry per (case, medium, family) of ellipses with every φ solved."""
    out = []
    groups = sorted(
        {(r["case"], r["configuration"], r["family"]) for r in rows if r["family"] != "circle"}
    )
    for case, medium, family in groups:
        sel = sorted(
            (r for r in rows if _key(r) == (case, medium, family)),
            key=lambda r: r["phi_deg"],
        )
        good = [r for r in sel if r.get("k") is not None]
        entry = {"case": case, "configuration": medium, "family": family, "solved": len(good)}
        entry["failed_phi_deg"] = [r["phi_deg"] for r in sel if r.get("k") is None]
        if len(good) >= 4:
            phi = np.array([r["phi_deg"] for r in good])
            k = np.array([r["k"] for r in good])
            circle = next(
                (
                    r["k"]
                    for r in rows
                    if (r["case"], r["configuration"], r["family"]) == (case, medium, "circle")
                    and r.get("k") is not None
                ),
                None,
            )
            fit = jeffery_fit(phi, k)
            i_min, i_max = int(np.argmin(k)), int(np.argmax(k))
            # the slope at the fit's least |k|: a lock there would be stable where dk/dφ < 0
            entry.update(
                k_min=float(k[i_min]),
                phi_min_deg=float(phi[i_min]),
                k_max=float(k[i_max]),
                phi_max_deg=float(phi[i_max]),
                amplitude=float(k[i_max] - k[i_min]),
                k_mean=float(np.mean(k)),
                k_harmonic=float(1.0 / np.mean(1.0 / k)) if np.all(k > 0) else None,
                k_circle=circle,
                any_negative=bool(np.any(k < 0)),
                any_near_zero=bool(np.any(np.abs(k) < NEAR_ZERO)),
                asymmetry=asymmetry(phi, k),
                fit=fit,
                newton_iterations=[r["newton_iterations"] for r in good],
                wall_s_mean=float(np.mean([r["wall_s"] for r in good])),
                dofs=sorted({r["dofs"] for r in good}),
            )
        out.append(entry)
    by_key = {(e["case"], e["family"], e["configuration"]): e for e in out}
    for e in out:
        liquid = by_key.get((e["case"], e["family"], "viscous"))
        if e["configuration"] != "viscous" and "amplitude" in e and "amplitude" in (liquid or {}):
            e["amplitude_over_liquid"] = e["amplitude"] / liquid["amplitude"]
    return out


def markdown(rows: list[dict], fits: list[dict], aspect: float) -> str:
    lines = []
    for case in sorted({r["case"] for r in rows}):
        a, r_ = STUDY_CASES[case]
        for family in ("long", "area"):
            present = {x["configuration"] for x in rows if x["case"] == case}
            media = [m for m in MEDIA if m in present]
            phis = sorted(
                {x["phi_deg"] for x in rows if (x["case"], x["family"]) == (case, family)}
            )
            if not phis:
                continue
            text = FAMILY_TEXT[family].format(R=aspect)
            lines += [
                "",
                f"Case {case} (a/b {a:g}, r/b {r_:g}), {text}: k (Newton it.)",
                "",
                "| φ° | " + " | ".join(media) + " |",
                "|---|" + "---|" * len(media),
            ]

            def cell(case, medium, family, phi):
                for x in rows:
                    key = (x["case"], x["configuration"], x["family"], x["phi_deg"])
                    if key == (case, medium, family, phi):
                        if x.get("k") is None:
                            return "failed"
                        return f"{x['k']:.5f} ({x['newton_iterations']})"
                return "–"

            circle = "| circle R = 1 | " + " | ".join(cell(case, m, "circle", 0.0) for m in media)
            lines.append(circle + " |")
            for phi in phis:
                row = " | ".join(cell(case, m, family, phi) for m in media)
                lines.append(f"| {phi:g} | {row} |")
    lines += [
        "",
        "Fits k ≈ k0 + k2 cos(2φ − 2φ*); amplitude = max − min of the measured k",
        "",
        "| case | family | medium | k circle | k min (φ°) | k max (φ°) | amplitude | amp./liquid "
        "| 1/⟨1/k⟩ | k0 | k2 | φ*° | residual rms / max | k4 (φ4°), residual rms | odd part "
        "| k<0 | k≈0 | s/solve |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for e in fits:
        if "fit" not in e:
            lines.append(f"| {e['case']} | {e['family']} | {e['configuration']} | too few solved |")
            continue
        f = e["fit"]
        kc = f"{e['k_circle']:.5f}" if e["k_circle"] is not None else "–"
        ratio = f"{e['amplitude_over_liquid']:.3f}" if "amplitude_over_liquid" in e else "–"
        kh = f"{e['k_harmonic']:.5f}" if e["k_harmonic"] is not None else "–"
        w = f.get("with_4phi")
        f4 = f"{w['k4']:.1e} ({w['phi4_deg']:.1f}), {w['residual_rms']:.1e}" if w else "–"
        odd = f"{e['asymmetry']:.1e}" if e["asymmetry"] is not None else "–"
        lines.append(
            f"| {e['case']} | {e['family']} | {e['configuration']} | {kc} | {e['k_min']:.5f} "
            f"({e['phi_min_deg']:g}) | {e['k_max']:.5f} ({e['phi_max_deg']:g}) | "
            f"{e['amplitude']:.5f} | {ratio} | {kh} | {f['k0']:.5f} | {f['k2']:.5f} | "
            f"{f['phi_star_deg']:.1f} | {f['residual_rms']:.1e} / {f['residual_max']:.1e} | "
            f"{f4} | {odd} | "
            f"{'yes' if e['any_negative'] else 'no'} | {'yes' if e['any_near_zero'] else 'no'} | "
            f"{e['wall_s_mean']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("results/core_shape_sand"))
    parser.add_argument("--cases", nargs="+", default=["A", "C"], choices=list(STUDY_CASES))
    parser.add_argument(
        "--angles", type=float, nargs="+", default=[15.0 * i for i in range(12)], metavar="DEG"
    )
    parser.add_argument("--aspect", type=float, default=2.0, help="the core's aspect R")
    parser.add_argument("--media", nargs="+", default=list(MEDIA), choices=list(MEDIA))
    parser.add_argument("--families", nargs="+", default=list(FAMILIES), choices=FAMILIES)
    parser.add_argument(
        "--loading",
        default="constant-speed",
        choices=["constant-speed", "kepler"],
        help="the outer boundary's loading (kepler: the homogeneous flow, Jeffery's setting)",
    )
    parser.add_argument("--resume", action="store_true", help="keep the rows of OUT's JSON")
    args = parser.parse_args()
    comm = MPI.COMM_WORLD
    path = args.out / "core_shape_sand.json"
    rows: list[dict] = []
    before = 0.0  # the seconds of the run resumed
    if args.resume and path.exists():
        previous = json.loads(path.read_text())
        rows = [r for r in previous["rows"] if r.get("k") is not None]
        before = previous.get("wall_s_total", 0.0)
    done = {(r["case"], r["configuration"], r["family"], r["phi_deg"]) for r in rows}
    if comm.rank == 0:
        args.out.mkdir(parents=True, exist_ok=True)
    started = time.perf_counter()
    for case in args.cases:
        for medium in args.media:
            for family in args.families:
                for phi in [0.0] if family == "circle" else args.angles:
                    if (case, medium, family, phi) in done:
                        continue
                    row = measure(case, medium, family, args.aspect, phi, args.loading)
                    rows.append(row)
                    if comm.rank == 0:
                        k = row.get("k")
                        print(
                            f"{case} {medium:12s} {family:6s} φ={phi:5.1f}  "
                            + (f"k={k:.6f}" if k is not None else "failed")
                            + f"  it={row.get('newton_iterations')}  {row['wall_s']:.2f} s",
                            flush=True,
                        )
                        meta = {
                            "aspect": args.aspect,
                            "wall_s_total": before + time.perf_counter() - started,
                        }
                        path.write_text(json.dumps({**meta, "rows": rows}, indent=1))
    fits = analyse(rows)
    if comm.rank == 0:
        meta = {"aspect": args.aspect, "wall_s_total": before + time.perf_counter() - started}
        path.write_text(json.dumps({**meta, "rows": rows, "fits": fits}, indent=1))
        table = markdown(rows, fits, args.aspect)
        (args.out / "core_shape_sand.md").write_text(table)
        print(table)


if __name__ == "__main__":
    main()
