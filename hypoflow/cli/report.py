"""What each command prints as text (on rank 0; ``--json`` prints the document instead).

The printers of the finite-element commands import what they share with the library
(:func:`hypoflow.fe.problem.pace`) from modules their command has loaded already; imported at
the top they would load dolfinx for ``steady`` and ``element`` too.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from hypoflow.laws import Law

__all__ = [
    "print_element",
    "print_paper",
    "print_run",
    "print_solve",
    "print_steady",
    "print_sweep",
]


def print_steady(steady, result: dict, integrate_from: Sequence[float] | None) -> None:
    """The steady state of docs/model.md §5 (``steady`` a
    :class:`~hypoflow.homogeneous.steady.SteadyState`), with what ``result``, the document of
    ``hypoflow steady --json``, adds to it."""
    s = steady.state
    s33_mpa = s.sigma33_mpa
    print(
        f"Homogeneous steady state under the Kepler flow, a/b = {steady.a_over_b:g}, law "
        f"{result['law']}, material {result['material']} (docs/model.md §5)"
    )
    for name, value in (
        ("sigma11", s.sigma11_mpa),
        ("sigma22", s.sigma22_mpa),
        ("sigma12", s.sigma12_mpa),
    ):
        print(f"  {name} = {value * 1e3:10.4f} kPa  ({value / s33_mpa:.4f} sigma33)")
    print(f"  sigma33 = {s33_mpa * 1e3:10.4f} kPa")
    e_c = result["critical_void_ratio"]
    print(
        f"  void ratio e = {s.void_ratio:.6f}"
        + ("" if e_c is None else f" (e/e_c(p) = {s.void_ratio / e_c:.4f})")
    )
    print(
        f"  residual max|dT/dt|/|sigma33| = {steady.residual:.2e} after "
        f"{steady.newton_iterations} Newton iterations"
    )
    well_posed = "elliptic" if steady.ellipticity_min_det > 0 else "NOT strongly elliptic"
    print(
        f"  tangent: min_n det A(n)/sigma33^2 = {steady.ellipticity_min_det:.4g} at n = "
        f"{steady.ellipticity_normal_deg:.2f} deg from x1 ({well_posed})"
    )
    if result["paper_state_residual"] is not None:
        print(
            "  paper's Eq. (14) (1.25, 1.19, 0.7; e = 0.83711): steady residual "
            f"{result['paper_state_residual']:.3g}"
        )
    if integrate_from is not None:
        print(
            f"  flow from {integrate_from} over strain {result['integrated_strain']:g}: "
            f"distance to the steady state {result['integrated_distance']:.2e}"
        )


def _headline(s: dict, details: str) -> None:
    """The first line of a case's report: the medium, the case, the mesh."""
    law = f"{s['law']}, {s['material']}" if s.get("law") else ""
    detail = ", ".join(
        part for part in (law, f"l/b = {s['l_over_b']:g}" if s.get("l_over_b") else "") if part
    )
    medium = s["medium"] + (f" ({detail})" if detail else "")
    print(f"{medium} medium, {_domain(s)}, {details}: {s['dofs']} DOFs on {s['ranks']} rank(s)")


def _domain(s: dict) -> str:
    """The domain in words: the ellipse and its core's shape, the cores' file, or the mesh's."""
    if s.get("mesh"):
        return f"mesh '{s['mesh']}'"
    where = f"a/b = {s['a_over_b']:g}"
    if s.get("cores"):
        return f"{where}, cores of '{s['cores']}'"
    where += f", r/b = {s['r_over_b']}"
    if s.get("core_shape") == "ellipse":
        aspect, angle = s["core_aspect"], s["core_angle_deg"]
        where += f" (ellipse, aspect {aspect:g}, long axis at {angle:g}° from x1)"
    return where


def print_solve(s: dict, out: Path | None) -> None:
    """One load step (docs/model.md §2-4, §9, §11), from its summary."""
    from hypoflow.fe.problem import pace

    band = (
        f", h_band = {s['h_band']:g} to {s['band_width']:g} b from the core"
        if s["h_band"] is not None
        else ""
    )
    mesh = "" if s["h_core"] is None else f"h = {s['h']:g}, h_core = {s['h_core']:g}{band}"
    _headline(s, mesh or f"{s['cells']} cells")
    if s["r_over_b"] is None:
        print(f"  no core; Newton: {s['newton_iterations']} iterations")
        return
    print(
        f"  core rotation per step omega = {s['omega']:.6e} for d = {s['d']:g}; perimeter P = "
        f"{s['perimeter']:.6f}"
    )
    print(
        f"  reduction coefficient k = omega P / (2 pi d) = {s['reduction_coefficient']:.6f}: "
        f"{pace(s['lag_deg_per_cycle'])}; rotation rate omega b/d = {s['rotation_rate']:.6f}"
    )
    cores = s["each_core"] or []
    for i, core in enumerate(cores if len(cores) > 1 else []):
        t1, t2 = core["translation"]
        print(
            f"  core {i + 1} at ({core['centre'][0]:.4g}, {core['centre'][1]:.4g}): omega = "
            f"{core['omega']:.6e}, k = {core['reduction_coefficient']:.6f}, translation "
            f"({t1:.3e}, {t2:.3e}) per step"
        )
    krylov = f" ({s['linear_iterations']} GMRES iterations)" if s["solver"] == "iterative" else ""
    print(
        f"  Newton: {s['newton_iterations']} iterations{krylov}, max-norm residuals "
        + ", ".join(f"{r:.1e}" for r in s["newton_residuals"])
    )
    if s["core"] == "frictional":
        _print_wall(s)
    if s["steadiness_max"] is not None:
        print(
            f"  steadiness max|dsigma~/d~| = {s['steadiness_max']:.4g} (median "
            f"{s['steadiness_median']:.4g}); ellipticity lost in "
            f"{100 * s['ellipticity_lost_fraction']:.1f} % of the area"
        )
    angles = s["alignment_deg"]
    shown = ", ".join(
        f"{label} {'undefined' if angles.get(key) is None else f'{angles[key]:.2f}°'}"
        for key, label in (
            ("state", "state"),
            ("stress", "after the step"),
            ("increment", "increment"),
        )
    )
    print(f"  misalignment of the stress with D (area means, docs/model.md §11): {shown}")
    print(f"  wall time {s['wall_s']:.2f} s" + (f"; results in {out}" if out else ""))


def _print_wall(s: dict) -> None:
    """The frictional core's contact (docs/model.md §9)."""
    print(
        f"  frictional core, delta = {s['wall_friction_deg']:g} deg: open "
        f"{100 * s['open_fraction']:.1f} %, slipping {100 * s['slip_fraction']:.1f} % of the "
        "perimeter (the initial traction outside the cone on "
        f"{100 * s['wall_inadmissible_start_fraction']:.1f} %); slip up to "
        f"{s['wall_slip_max_over_d']:.3g} d"
    )


def print_run(s: dict, records: Sequence[dict], out: Path) -> None:
    """A run's summary and its step log (docs/model.md §4)."""
    steps = f"{s['steps']} step" + ("" if s["steps"] == 1 else "s")
    _headline(s, f"{s['frame']} frame, {steps} (stopped: {s['stopped']})")
    print("  step        k   Newton  steadiness max   median     e min     e max  min|tr s| kPa")
    for r in records:
        steady = (
            ""
            if r["steadiness_max"] is None
            else f"{r['steadiness_max']:14.4g} {r['steadiness_median']:8.4g} "
            f"{r['void_ratio_min']:9.6f} {r['void_ratio_max']:9.6f} {r['trace_abs_min_kpa']:9.3f}"
        )
        print(
            f"  {r['step']:4d} {r['reduction_coefficient']:10.6f} {r['newton_iterations']:6d} "
            f"{steady}"
        )
    if s.get("critical_ratio_mean") is not None:
        print(
            f"  e/e_c(p) over the state after the last step: min {s['critical_ratio_min']:.4f}, "
            f"mean {s['critical_ratio_mean']:.4f}, max {s['critical_ratio_max']:.4f}"
        )
    print(f"  wall time {s['wall_s']:.2f} s; results in {out}")


def print_paper(rows: Sequence[dict], out: Path) -> None:
    """The study's table (docs/model.md §6)."""
    from hypoflow.studies.study import medium_label

    print(
        f"{'case':4} {'medium':22} {'loading':15} {'k':>10} {'core, deg/cycle':>16} "
        f"{'steadiness max':>15} {'Newton':>6} {'DOFs':>7} {'drift Euler':>11} {'drift RK4':>9}"
    )
    for r in rows:
        medium = medium_label((r["medium"], r.get("l_over_b") or 0.0))
        if r.get("error"):
            print(f"{r['case']:4} {medium:22} {r['loading']:15} failed: {r['error']}")
            continue
        steadiness = "-" if r["steadiness_max"] is None else f"{r['steadiness_max']:.4g}"
        lag = r["lag_deg_per_cycle"]
        core = f"{'lags' if lag > 0 else 'leads'} {abs(lag):.3f}"
        print(
            f"{r['case']:4} {medium:22} {r['loading']:15} {r['reduction_coefficient']:10.6f} "
            f"{core:>16} {steadiness:>15} {r['newton_iterations']:6d} {r['dofs']:7d} "
            f"{r['radial_drift_euler']:11.4f} {r['radial_drift_rk4']:9.2e}"
        )
    print(f"results in {out}")


def print_sweep(rows: Sequence[dict], out: Path) -> None:
    """k of every (a/b, r/b)."""
    from hypoflow.fe.problem import pace

    for r in rows:
        k = (
            "failed: " + r["error"]
            if r.get("error")
            else f"k = {r['reduction_coefficient']:.6f}: {pace(r['lag_deg_per_cycle'])}"
        )
        print(f"a/b = {r['a_over_b']:g}, r/b = {r['r_over_b']:g}: {k}")
    print(f"results in {out}")


def print_element(result, law: Law, sigma0_kpa: float, out: Path | None) -> None:
    """An element test's final state (docs/element_tests.md); ``result`` an
    :class:`~hypoflow.homogeneous.element.ElementResult`, ``sigma0_kpa`` the stress as given."""
    last = result.rows[-1]
    cycles, strain = result.cycles, result.strain
    path = (
        f"{cycles} cycle{'s' if cycles > 1 else ''} of amplitude {strain:g}"
        if cycles
        else f"strain {strain:g}"
    )
    print(
        f"{result.test} test, {law.law} ({law.material}), e0 = {result.e0:g}, sigma0 = "
        f"{sigma0_kpa:g} kPa, {path}: {result.steps} steps, {result.evaluations} evaluations, "
        f"{result.newton_iterations} Newton iterations (tol {result.tol:g})"
    )
    if result.intergranular is not None:
        constants = ", ".join(f"{k} = {v:g}" for k, v in result.intergranular.items())
        print(
            f"  intergranular strain (Niemunis & Herle 1997): {constants}; h0 = {result.h0}; "
            f"final rho = |h|/R = {last['h_norm_over_R']:.6f}"
        )
    if cycles:
        _print_cycle_ends([row["p_kpa"] for row in result.rows], cycles)
    final = (
        f"  final: p = {last['p_kpa']:.6g} kPa, q = {last['q_kpa']:.6g} kPa, q/p = "
        f"{last['q_kpa'] / last['p_kpa']:.5f}, phi_mob = {last['phi_mob_deg']:.3f} deg, e = "
        f"{last['e']:.6f}"
    )
    if "e_c" in last:
        final += (
            f" (e_c(p) = {last['e_c']:.6f}); M = {law.critical_stress_ratio:.5f} "
            f"(phi_c = {law.phi_c_deg:g} deg)"
        )
    print(final)
    if out is not None:
        print(f"  results in {out}")


def _print_cycle_ends(p: Sequence[float], cycles: int) -> None:
    """The mean stress at the end of each cycle, when the table has a row there."""
    every = (len(p) - 1) / cycles
    if every != int(every):
        return
    ends = p[:: int(every)]
    print(
        f"  p at the end of each cycle: {', '.join(f'{x:.4g}' for x in ends)} kPa (mean change "
        f"per cycle {(ends[-1] - ends[0]) / cycles:.4g} kPa)"
    )
