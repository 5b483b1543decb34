"""The alignment hypothesis (docs/model.md §11, docs/results.md "The alignment hypothesis"): the
core's lead or lag, k − 1, against the mean misalignment of the stress and the stretching, for the
study's cases and every medium.

    ./in-env python3 benchmarks/alignment.py --out results/alignment [--h 0.1] [--cases A B C] \
        [--only viscous KHW ...] [--table results/alignment/alignment.json]

One load step per case and configuration (hypoflow.fe.case.solve_case, the first step from the
configuration's initial state; for the ``run_steps`` rows the last step of a run of that many),
measured by hypoflow.fe.alignment (angles in degrees, [0, 90]).
Writes into OUT: ``alignment.json`` (every number), ``alignment.md`` (the table that is
printed), ``alignment.png`` (k − 1 against the area-mean misalignment of the state, of the stress
after the step and of the increment, one marker per configuration).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import tempfile
from pathlib import Path

import numpy as np
from mpi4py import MPI

from hypoflow.evolution.driver import RunControls
from hypoflow.fe.alignment import alignment_map
from hypoflow.fe.case import (
    STUDY_CASES,
    CaseParameters,
    initial_state,
    make_problem,
    solve_case,
    summarise,
)
from hypoflow.fe.geometry import build_mesh
from hypoflow.homogeneous.plane import HomogeneousState
from hypoflow.studies.run import run
from hypoflow.support.errors import HypoflowError

#: label → the fields of CaseParameters that make the configuration (besides the case and h):
#: one line a medium.  ``state_turned_deg`` (this benchmark's, not a case parameter) turns the
#: in-plane initial stress by that angle: the same invariants, hence the same law's moduli, with
#: other principal axes; it separates the alignment from the anisotropy of the state.  The vW96
#: starts are isotropic at σ33 = −20 kPa, with void ratios near the critical (loose) and the
#: densest (dense) of Karlsruhe sand there (e_c ≈ 0.81, e_d ≈ 0.51 at a mean pressure of 20 kPa
#: from e_c0 = 0.84, e_d0 = 0.53 by Bauer's law).
CONFIGURATIONS: dict[str, dict] = {
    "viscous": {"medium": "viscous"},
    "KHW local": {"l_over_b": 0.0},
    "KHW ℓ/b=0.05": {"l_over_b": 0.05},
    # the same law from an isotropic start at the steady void ratio (docs/model.md §5): an
    # isotropic tensor function of D about σ = pI is coaxial with D, so this is a coaxial sand
    "KHW isotropic ℓ/b=0.05": {"initial": "isotropic", "void_ratio0": 0.767, "l_over_b": 0.05},
    "KHW paper state ℓ/b=0.05": {"initial": "paper", "l_over_b": 0.05},
    "KHW steady turned 45° ℓ/b=0.05": {"l_over_b": 0.05, "state_turned_deg": 45.0},
    "KHW steady turned 90° ℓ/b=0.05": {"l_over_b": 0.05, "state_turned_deg": 90.0},
    "vW96 loose ℓ/b=0.05": {
        "law": "vw96",
        "material": "karlsruhe",
        "initial": "isotropic",
        "void_ratio0": 0.80,
        "l_over_b": 0.05,
    },
    "vW96 dense ℓ/b=0.05": {
        "law": "vw96",
        "material": "karlsruhe",
        "initial": "isotropic",
        "void_ratio0": 0.56,
        "l_over_b": 0.05,
    },
    "vW96 steady ℓ/b=0.05": {"law": "vw96", "material": "karlsruhe", "l_over_b": 0.05},
    "vW96 steady local": {"law": "vw96", "material": "karlsruhe", "l_over_b": 0.0},
    # an isotropic start is coaxial by construction (a law about σ = pI combines I and D only):
    # the density's part is measured after 30 steps of a run, once the state has axes of its own
    **{
        f"{name} ℓ/b=0.05, after 30 steps": {**fields, "l_over_b": 0.05, "run_steps": 30}
        for name, fields in {
            "KHW isotropic": {"initial": "isotropic", "void_ratio0": 0.767},
            "vW96 loose": {
                "law": "vw96",
                "material": "karlsruhe",
                "initial": "isotropic",
                "void_ratio0": 0.80,
            },
            "vW96 dense": {
                "law": "vw96",
                "material": "karlsruhe",
                "initial": "isotropic",
                "void_ratio0": 0.56,
            },
        }.items()
    },
}

ANGLE_KEYS = ("state", "stress", "increment")


def measure(case: str, label: str, fields: dict, h: float) -> dict:
    """One row: the case's k and the alignment means (collective)."""
    a_over_b, r_over_b = STUDY_CASES[case]
    row = {"case": case, "configuration": label, "h": h, **fields}
    fields = dict(fields)
    turned = fields.pop("state_turned_deg", None)
    steps = fields.pop("run_steps", None)
    try:
        params = CaseParameters(a_over_b=a_over_b, r_over_b=r_over_b, h=h, h_core=h / 4, **fields)
        if steps is not None:
            problem, s = run_steps(params, steps)
            m = alignment_map(problem)  # the run's summary keeps the means only
        elif turned is None:
            solved = solve_case(params)
            problem, s, m = solved.problem, solved.summary.as_json(), solved.alignment
        else:
            problem, s, m = solve_turned(params, turned)
    except HypoflowError as exc:
        return {**row, "failed": str(exc)[:200]}
    k = s["reduction_coefficient"]
    row.update(
        dofs=s["dofs"],
        cells=s["cells"],
        newton_iterations=s["newton_iterations"],
        k=k,
        k_minus_1=k - 1,
        lag_deg_per_cycle=s["lag_deg_per_cycle"],
        ellipticity_lost_fraction=s["ellipticity_lost_fraction"],
        threshold=m.threshold,
    )
    for name in ANGLE_KEYS:
        row[f"{name}_deg"] = m.area_mean_deg.get(name)
        row[f"{name}_weighted_deg"] = m.weighted_mean_deg.get(name)
        row[f"{name}_defined_fraction"] = m.defined_fraction.get(name)
    problem.destroy()
    return row


def run_steps(params: CaseParameters, steps: int) -> tuple:
    """The problem of the last of ``steps`` load steps of a run (the state evolving, Eq. 13) and
    the run's summary, whose k is that step's (collective)."""
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(MPI.COMM_WORLD.bcast(tmp if MPI.COMM_WORLD.rank == 0 else None)) / "run"
        result = run(
            params,
            RunControls(steps=steps, checkpoint_every=steps, series_every=steps),
            out,
            progress=False,
        )
    return result.driver.problem, result.summary


def turn(state: HomogeneousState, deg: float) -> HomogeneousState:
    """``state`` with its in-plane stress turned by ``deg`` about x3: R σ Rᵀ, σ33 and e kept."""
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    R = np.array([[c, -s], [s, c]])
    sigma = R @ state.tensor()[:2, :2] @ R.T
    return HomogeneousState(
        sigma[0, 0], sigma[1, 1], sigma[0, 1], state.sigma33_mpa, state.void_ratio
    )


def solve_turned(params: CaseParameters, deg: float) -> tuple:
    """solve_case's step, from the case's initial state turned by ``deg`` (collective)."""
    mesh, _, facets = build_mesh(params.geometry(), MPI.COMM_WORLD)
    problem = make_problem(params, mesh, facets, turn(initial_state(params), deg))
    summary, _, alignment = summarise(params, problem, problem.solve())
    return problem, summary.as_json(), alignment


def _f(value, digits: int = 2) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def table(rows: list[dict]) -> str:
    """One row per case and configuration: k − 1, then the area mean / ‖D*‖-weighted mean of each
    angle (degrees) and the defined fraction of the area of the increment's angle."""
    lines = [
        "| case | configuration | h (DOFs) | k − 1 | lag °/cycle | σ⁰ vs D: area / ‖D*‖-wt (°) | "
        "σ⁰+Δσ vs D (°) | Δσ vs D (°) | defined: σ⁰+Δσ / Δσ |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        head = f"| {r['case']} | {r['configuration']} | {r['h']:g}"
        if "failed" in r:
            lines.append(f"{head} | failed: {r['failed'][:80]} | | | | | | |")
            continue
        angles = " | ".join(
            f"{_f(r[f'{n}_deg'])} / {_f(r[f'{n}_weighted_deg'])}" for n in ANGLE_KEYS
        )
        lines.append(
            f"{head} ({r['dofs']:,}) | {r['k_minus_1']:+.3e} | {r['lag_deg_per_cycle']:+.3f} | "
            f"{angles} | {_f(r['stress_defined_fraction'], 3)} / "
            f"{_f(r['increment_defined_fraction'], 3)} |"
        )
    return "\n".join(lines)


def plot(rows: list[dict], path: Path) -> None:
    """k − 1 against the area-mean misalignment with D of the state σ⁰, of the stress after the
    step σ⁰+Δσ and of the increment Δσ (a panel each; a configuration is absent from a panel where
    its angle is undefined: the liquid and isotropic starts have no σ⁰ axes); colour the
    configuration, marker the case."""
    from hypoflow.output.figures import _pyplot

    plt = _pyplot()
    labels = list(dict.fromkeys(r["configuration"] for r in rows))
    palette = plt.get_cmap("tab20")  # 10 colours would repeat among the configurations
    colours = {label: palette(i % 20) for i, label in enumerate(labels)}
    markers = {"A": "o", "B": "s", "C": "^"}
    titles = {
        "state": "state σ⁰ vs D",
        "stress": "stress after the step σ⁰+Δσ vs D",
        "increment": "increment Δσ vs D",
    }
    fig, axes = plt.subplots(1, len(ANGLE_KEYS), figsize=(14, 4.8), sharey=True)
    for ax, name in zip(axes, ANGLE_KEYS, strict=True):
        for r in rows:
            if "failed" in r or r[f"{name}_deg"] is None:
                continue
            ax.plot(
                r[f"{name}_deg"],
                r["k_minus_1"],
                markers.get(r["case"], "x"),
                color=colours[r["configuration"]],
                ms=8,
                mec="k",
                mew=0.5,
            )
            ax.annotate(
                r["case"],
                (r[f"{name}_deg"], r["k_minus_1"]),
                textcoords="offset points",
                xytext=(5, 3),
                fontsize=7,
            )
        ax.axhline(0.0, color="0.5", lw=0.8)
        ax.set_xlim(-3, 93)
        ax.set_xlabel("area-mean misalignment (°)")
        ax.set_title(titles[name], fontsize=9)
        ax.set_yscale("symlog", linthresh=1e-3)
    axes[0].set_ylabel("k − 1  (> 0: the core leads)")
    for label in labels:
        axes[-1].plot([], [], "o", color=colours[label], label=label)
    fig.legend(
        *axes[-1].get_legend_handles_labels(),
        fontsize=7,
        loc="center left",
        bbox_to_anchor=(1.0, 0.5),
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110, bbox_inches="tight")
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--h", type=float, default=0.1)
    parser.add_argument("--cases", nargs="+", default=list(STUDY_CASES), choices=list(STUDY_CASES))
    parser.add_argument(
        "--only", nargs="+", help="configurations whose label contains one of these"
    )
    parser.add_argument("--out", type=Path, default=Path("results/alignment"))
    parser.add_argument(
        "--table", nargs="+", type=Path, help="only print the table of these alignment.json"
    )
    args = parser.parse_args()
    if args.table:
        print(table([r for path in args.table for r in json.loads(path.read_text())]))
        return
    root = MPI.COMM_WORLD.rank == 0
    known = {f.name for f in dataclasses.fields(CaseParameters)}
    chosen = {
        label: fields
        for label, fields in CONFIGURATIONS.items()
        if not args.only or any(word in label for word in args.only)
    }
    if root:
        args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for case in args.cases:
        for label, fields in chosen.items():
            missing = sorted(set(fields) - known - {"state_turned_deg", "run_steps"})
            if missing:
                if root:
                    print(
                        f"{case} {label}: skipped, CaseParameters has no {', '.join(missing)}",
                        flush=True,
                    )
                continue
            rows.append(measure(case, label, fields, args.h))
            if root:
                print(json.dumps(rows[-1]), flush=True)
                (args.out / "alignment.json").write_text(json.dumps(rows, indent=1) + "\n")
    if root:
        text = table(rows)
        (args.out / "alignment.md").write_text(text + "\n")
        plot(rows, args.out / "alignment.png")
        print(text)


if __name__ == "__main__":
    main()
