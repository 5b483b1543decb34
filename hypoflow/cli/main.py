"""The ``hypoflow`` command: one subcommand per computation.

Errors in the input or in a solve end the command with one line on stderr naming the option and
its accepted range, and exit status 2 (130 after Ctrl-C); nothing is written before the input and
the output directory are checked (:mod:`hypoflow.support.resultdir`).  Under ``mpirun`` every error is met
by every rank (:mod:`hypoflow.support.collective`); an unexpected one on a single rank aborts the run
rather than leave the others waiting.  ``--json`` prints exactly one strict JSON document.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from hypoflow import __version__
from hypoflow.support import strictjson
from hypoflow.support.errors import HypoflowError, InputError, check_range

__all__ = ["main"]


def _state_argument(text: str) -> tuple[float, float, float, float]:
    parts = text.split(",")
    if len(parts) != 4:
        raise argparse.ArgumentTypeError(
            f"expected SIGMA11_KPA,SIGMA22_KPA,SIGMA12_KPA,VOID_RATIO (got {text!r})"
        )
    try:
        return tuple(float(p) for p in parts)  # type: ignore[return-value]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected four numbers (got {text!r})") from None


def _steady(args: argparse.Namespace) -> int:
    from hypoflow.homogeneous.plane import HomogeneousState
    from hypoflow.homogeneous.steady import (
        check_sigma33_kpa,
        homogeneous_flow,
        paper_initial_state,
        solve_steady_state,
        steady_residual,
    )
    from hypoflow.laws import load_law

    law = load_law(args.law, args.material)
    s33_mpa = check_sigma33_kpa(args.sigma33_kpa) * 1e-3
    steady = solve_steady_state(args.a_over_b, s33_mpa, law=law)
    result = {**steady.as_dict(), "law": law.law, "material": law.material}
    s = steady.state
    trace = s.sigma11_mpa + s.sigma22_mpa + s.sigma33_mpa
    e_c = law.critical_void_ratio(trace)
    result["critical_void_ratio"] = None if e_c is None else float(e_c)
    # Eq. (14) is a state of the KHW law
    result["paper_state_residual"] = (
        steady_residual(paper_initial_state(s33_mpa), args.a_over_b, law)
        if law.law == "khw95"
        else None
    )
    if args.integrate_from is not None:
        s11, s22, s12, e = args.integrate_from
        check_range("strain", args.strain, gt=0.0)
        try:
            start = HomogeneousState(s11 * 1e-3, s22 * 1e-3, s12 * 1e-3, s33_mpa, e)
            end = homogeneous_flow(start, args.a_over_b, args.strain, law, samples=2).states[-1]
        except InputError as exc:
            raise InputError(f"integrate_from: {exc}", "integrate_from") from None
        result["integrated_from"] = [s11, s22, s12, e]
        result["integrated_strain"] = args.strain
        result["integrated_distance"] = max(
            abs(end.sigma11_mpa - steady.state.sigma11_mpa) / abs(s33_mpa),
            abs(end.sigma22_mpa - steady.state.sigma22_mpa) / abs(s33_mpa),
            abs(end.sigma12_mpa - steady.state.sigma12_mpa) / abs(s33_mpa),
            abs(end.void_ratio - steady.state.void_ratio),
        )
    if args.json:
        _print_json(result)
        return 0
    print(
        f"Homogeneous steady state under the Kepler flow, a/b = {args.a_over_b:g}, law {law.law}, material "
        f"{law.material} (docs/model.md §5)"
    )
    print(f"  sigma11 = {s.sigma11_mpa * 1e3:10.4f} kPa  ({s.sigma11_mpa / s33_mpa:.4f} sigma33)")
    print(f"  sigma22 = {s.sigma22_mpa * 1e3:10.4f} kPa  ({s.sigma22_mpa / s33_mpa:.4f} sigma33)")
    print(f"  sigma12 = {s.sigma12_mpa * 1e3:10.4f} kPa  ({s.sigma12_mpa / s33_mpa:.4f} sigma33)")
    print(f"  sigma33 = {s.sigma33_mpa * 1e3:10.4f} kPa")
    print(
        f"  void ratio e = {s.void_ratio:.6f}"
        + (
            ""
            if result["critical_void_ratio"] is None
            else f" (e/e_c(p) = {s.void_ratio / result['critical_void_ratio']:.4f})"
        )
    )
    print(
        f"  residual max|dT/dt|/|sigma33| = {steady.residual:.2e} after {steady.newton_iterations} Newton iterations"
    )
    well_posed = "elliptic" if steady.ellipticity_min_det > 0 else "NOT strongly elliptic"
    print(
        f"  tangent: min_n det A(n)/sigma33^2 = {steady.ellipticity_min_det:.4g} at n = "
        f"{steady.ellipticity_normal_deg:.2f} deg from x1 ({well_posed})"
    )
    if result["paper_state_residual"] is not None:
        print(
            f"  paper's Eq. (14) (1.25, 1.19, 0.7; e = 0.83711): steady residual {result['paper_state_residual']:.3g}"
        )
    if args.integrate_from is not None:
        print(
            f"  flow from {args.integrate_from} over strain {args.strain:g}: "
            f"distance to the steady state {result['integrated_distance']:.2e}"
        )
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors on one line (the usage itself is in ``--help``), and
    negative numbers read as values: ``--sigma33-kpa -1e300``, ``--integrate-from -20,-20,0,0.7``
    (argparse's own rule takes only ``-12`` and ``-1.5``; no option of hypoflow starts with a
    digit, so nothing is lost)."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **{"allow_abbrev": False, **kwargs})
        self._negative_number_matcher = re.compile(r"^-(\.?\d|inf$|nan$)", re.IGNORECASE)

    def error(self, message: str):  # type: ignore[override]
        # before MPI is imported: under mpirun only the first rank says it
        first_rank = os.environ.get("OMPI_COMM_WORLD_RANK", os.environ.get("PMIX_RANK", "0")) == "0"
        self.exit(
            2, f"{self.prog}: error: {message} (see {self.prog} --help)\n" if first_rank else None
        )


_PETSC_PREFIX = "-hypoflow_"


def _split_petsc_options(argv: Sequence[str]) -> tuple[list[str], dict[str, str]]:
    """Take ``-hypoflow_NAME [VALUE]`` out of ``argv`` (before argparse, which would read
    ``-hypoflow_…`` as ``-h``): ``-hypoflow_snes_max_it 40`` → ``{"snes_max_it": "40"}``."""
    rest: list[str] = []
    options: dict[str, str] = {}
    i = 0
    while i < len(argv):
        token = argv[i]
        if token.startswith(_PETSC_PREFIX):
            value = ""
            following = argv[i + 1] if i + 1 < len(argv) else None
            if following is not None and (not following.startswith("-") or _is_number(following)):
                value = following
                i += 1
            options[token[len(_PETSC_PREFIX) :]] = value
        else:
            rest.append(token)
        i += 1
    return rest, options


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _headline(s: dict, as_json: bool, details: str) -> bool:
    """Print the summary as JSON, or the first line of the text report; whether the text goes on
    (False on ranks other than 0 and with --json)."""
    from mpi4py import MPI

    if MPI.COMM_WORLD.rank != 0:
        return False
    if as_json:
        _print_json(s)
        return False
    law = f"{s['law']}, {s['material']}" if s.get("law") else ""
    detail = ", ".join(
        part for part in (law, f"l/b = {s['l_over_b']:g}" if s.get("l_over_b") else "") if part
    )
    medium = s["medium"] + (f" ({detail})" if detail else "")
    print(
        f"{medium} medium, a/b = {s['a_over_b']:g}, r/b = {s['r_over_b']}, {details}: "
        f"{s['dofs']} DOFs on {s['ranks']} rank(s)"
    )
    return True


def _case(values: dict, petsc: dict):
    """The case of the options given: the hypoplastic medium is the regularised one
    (l/b = :data:`DEFAULT_L_OVER_B`) unless ``--l-over-b`` says otherwise; PETSc's options
    checked."""
    from hypoflow.fe.case import CaseParameters
    from hypoflow.fe.solver import check_petsc_options

    values = dict(values)
    if values.get("l_over_b") is None:
        values["l_over_b"] = (
            DEFAULT_L_OVER_B if values.get("medium", "hypoplastic") == "hypoplastic" else 0.0
        )
    params = CaseParameters(**values, petsc_options=petsc)
    check_petsc_options(petsc)
    return params


def _warn(command: str, message: str) -> None:
    if _rank() == 0:
        print(f"hypoflow {command}: warning: {message}", file=sys.stderr)


def _solve(args: argparse.Namespace) -> int:
    from mpi4py import MPI

    from hypoflow.fe.case import solve_case
    from hypoflow.fe.problem import pace
    from hypoflow.support.resultdir import ResultDirectory

    params = _case({name: getattr(args, name) for name in CASE_DEFAULTS}, args.petsc)
    target = None
    if args.out is not None:
        target = ResultDirectory(
            args.out, MPI.COMM_WORLD, command="solve", overwrite=args.overwrite
        )
        target.check()
    case = solve_case(params)
    try:
        if target is not None:
            from hypoflow.output.case_files import write_case

            write_case(case, target)
    finally:
        case.problem.destroy()
    s = case.summary.as_json()
    if params.medium == "hypoplastic" and params.l_over_b == 0:
        _warn(
            "solve",
            f"the local law (--l-over-b 0) loses ellipticity in "
            f"{100 * s['ellipticity_lost_fraction']:.1f} % of the area: k then depends on the mesh "
            f"(--l-over-b {DEFAULT_L_OVER_B:g} is mesh-independent)",
        )
    band = (
        f", h_band = {s['h_band']:g} to {s['band_width']:g} b from the core"
        if s["h_band"] is not None
        else ""
    )
    if not _headline(s, args.json, f"h = {s['h']:g}, h_core = {s['h_core']:g}{band}"):
        return 0
    if s["r_over_b"] is None:
        print(f"  no core; Newton: {s['newton_iterations']} iterations")
        return 0
    print(
        f"  core rotation per step omega = {s['omega']:.6e} for d = {s['d']:g}; perimeter P = {s['perimeter']:.6f}"
    )
    print(
        f"  reduction coefficient k = omega P / (2 pi d) = {s['reduction_coefficient']:.6f}: "
        f"{pace(s['lag_deg_per_cycle'])}"
    )
    krylov = f" ({s['linear_iterations']} GMRES iterations)" if s["solver"] == "iterative" else ""
    print(
        f"  Newton: {s['newton_iterations']} iterations{krylov}, max-norm residuals "
        + ", ".join(f"{r:.1e}" for r in s["newton_residuals"])
    )
    if s["core"] == "frictional":
        print(
            f"  frictional core, delta = {s['wall_friction_deg']:g} deg: open {100 * s['open_fraction']:.1f} %, "
            f"slipping {100 * s['slip_fraction']:.1f} % of the perimeter (the initial traction outside the "
            f"cone on {100 * s['wall_inadmissible_start_fraction']:.1f} %); slip up to "
            f"{s['wall_slip_max_over_d']:.3g} d"
        )
    if s["steadiness_max"] is not None:
        print(
            f"  steadiness max|dsigma~/d~| = {s['steadiness_max']:.4g} (median {s['steadiness_median']:.4g}); "
            f"ellipticity lost in {100 * s['ellipticity_lost_fraction']:.1f} % of the area"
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
    print(f"  wall time {s['wall_s']:.2f} s" + (f"; results in {args.out}" if args.out else ""))
    return 0


#: the internal length l/b of the hypoplastic medium unless --l-over-b is given (the local law,
#: l = 0, is not strongly elliptic at the steady state and its k depends on the mesh)
DEFAULT_L_OVER_B = 0.05

#: the defaults of a case's options (l_over_b None: DEFAULT_L_OVER_B for the hypoplastic medium)
CASE_DEFAULTS = {
    "a_over_b": 1.1,
    "r_over_b": 0.21,
    "medium": "hypoplastic",
    "l_over_b": None,
    "h": 0.1,
    "h_core": None,
    "h_band": None,
    "band_width": None,
    "d": 0.01,
    "initial": "steady",
    "sigma33_kpa": -20.0,
    "delta_over_d": 1e-6,
    "loading": "constant-speed",
    "newton_rtol": 1e-10,
    "newton_atol": 0.0,
    "max_cells": 1_000_000,
    "core": "bonded",
    "wall_friction_deg": None,
    "law": None,
    "material": None,
    "void_ratio0": None,
    "solver": "direct",
}


def _radius(text: str) -> float | None:
    if text.lower() == "none":
        return None
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or 'none' (got {text!r})") from None


def _case_arguments(
    parser: argparse.ArgumentParser, defaults: dict, suppress: bool = False
) -> None:
    """The options of one case (:class:`hypoflow.fe.case.CaseParameters`).  With ``suppress`` an
    option not given is absent from the namespace (a restart must tell given from default)."""

    def add(flag: str, help: str, **kwargs) -> None:
        dest = flag[2:].replace("-", "_")
        if dest not in defaults:  # the caller has its own (e.g. the lists of a sweep)
            return
        default = argparse.SUPPRESS if suppress else defaults[dest]
        shown = (
            defaults[dest]
            if defaults[dest] is not None
            else {
                "l_over_b": f"{DEFAULT_L_OVER_B:g} for the hypoplastic medium",
                "law": LAW_DEFAULT_TEXT,
            }.get(dest, None)
        )
        parser.add_argument(flag, default=default, help=f"{help} (default {shown})", **kwargs)

    add(
        "--a-over-b",
        "ellipse axis ratio a/b: >= 1.001 for the hypoplastic medium from its steady state, "
        ">= 1 otherwise",
        type=float,
    )
    add("--r-over-b", "core radius / b, in (0, 1); 'none': no core", type=_radius)
    add("--medium", "the medium", choices=("hypoplastic", "viscous"))
    add(
        "--l-over-b",
        "internal length l/b of the regularised hypoplastic medium, in [0, 1); 0: the paper's "
        "local law (k then depends on the mesh)",
        type=float,
    )
    add("--h", "bulk element size / b, in (0, (1 - r/b)/2]", type=float)
    add("--h-core", "element size on the core / b, in (0, 2 pi (r/b) / 12]; None: h/4", type=float)
    add(
        "--h-band",
        "element size / b in a band around the core, in (0, h]; None: l/2 when --band-width is given "
        "(docs/model.md §3 Meshes)",
        type=float,
    )
    add(
        "--band-width",
        "width / b of that band from the core, in (0, 1 - r/b); None: no band, or 20 l (at most "
        "0.4) when --h-band is given",
        type=float,
    )
    add("--d", "loading parameter: boundary increment / b, in (0, 1]", type=float)
    add(
        "--initial",
        "initial state: the law's computed steady state, the paper's Eq. (14) literally (KHW law), "
        "or isotropic, sigma = sigma33 I with e = --void-ratio0",
        choices=("steady", "paper", "isotropic"),
    )
    add(
        "--void-ratio0",
        "void ratio of the isotropic start (--initial isotropic), inside the law's domain (vw96: "
        "between e_d and e_i at the pressure)",
        type=float,
    )
    _law_arguments(parser, defaults, add)
    add("--sigma33-kpa", "out-of-plane stress, kPa, in [-100000, -0.01]", type=float)
    add("--delta-over-d", "regularisation of ||D||, relative to d/b, in (0, 0.1]", type=float)
    add(
        "--loading",
        "Eq. (8), or the ideal Kepler condition, Eq. (1)",
        choices=("constant-speed", "kepler"),
    )
    add("--newton-rtol", "stop when max|F| <= rtol max|F0|, in [0, 1)", type=float)
    add(
        "--newton-atol",
        "or when max|F| <= atol, in [0, 1e-6] (the paper: 1e-9 with --newton-rtol 0)",
        type=float,
    )
    add(
        "--solver",
        "the linear solver of the Newton systems: MUMPS LU, or GMRES with a field-split algebraic "
        "multigrid preconditioner (the hypoplastic medium with the bonded core; docs/model.md §4)",
        choices=("direct", "iterative"),
    )
    add(
        "--max-cells",
        "refuse a mesh estimated above this many cells (about 7 unknowns a cell), >= 1",
        type=int,
    )
    add(
        "--core",
        "the interface at the core: bonded (Eq. 9) or frictional contact (docs/model.md §9; the "
        "hypoplastic medium with a core; in 'run' the paper frame)",
        choices=("bonded", "frictional"),
    )
    add(
        "--wall-friction-deg",
        "wall friction angle delta of the frictional core, degrees, in (0, 90)",
        type=float,
    )


#: what --law is when not given
LAW_DEFAULT_TEXT = "the material's law; without --material khw95"


def _law_arguments(
    parser: argparse.ArgumentParser, defaults: dict, add: Callable | None = None
) -> None:
    """--law and --material (docs/model.md §1, §10)."""
    from hypoflow.laws import DEFAULT_MATERIAL, material_names

    packaged = ", ".join(f"{name} ({law})" for name, law in material_names().items())
    law_help = "the constitutive law of the hypoplastic medium: khw95 (the paper's) or vw96 (von Wolffersdorff 1996)"
    material_help = (
        f"its parameter set: {packaged}, or a .toml file of the same form; None: "
        + ", ".join(f"{m} for {law}" for law, m in DEFAULT_MATERIAL.items())
    )
    if add is None:
        parser.add_argument(
            "--law",
            default=defaults["law"],
            choices=("khw95", "vw96"),
            help=f"{law_help} (default {LAW_DEFAULT_TEXT})",
        )
        parser.add_argument("--material", default=None, help=material_help)
        return
    add("--law", law_help, choices=("khw95", "vw96"))
    add("--material", material_help)


def _run(args: argparse.Namespace) -> int:
    from hypoflow.evolution.driver import RunControls
    from hypoflow.fe.solver import check_petsc_options
    from hypoflow.studies.run import restart_parameters, run

    given = {name: getattr(args, name) for name in CASE_DEFAULTS if hasattr(args, name)}
    if args.restart is not None:
        params, frame = restart_parameters(args.restart, given, args.frame)
        params = dataclasses.replace(params, petsc_options=args.petsc)
        check_petsc_options(args.petsc)
    else:
        params = _case({**CASE_DEFAULTS, **given}, args.petsc)
        frame = args.frame or "paper"
    how = dict(steady_tol=args.steady_tol, frame=frame, checkpoint_every=args.checkpoint_every)
    if args.cycles is not None:
        from hypoflow.fe.problem import cycle_steps

        controls = RunControls.for_cycles(
            args.cycles,
            cycle_steps(params.geometry(), params.loading, params.d),
            series_every=args.series_every,
            **how,
        )
    else:
        controls = RunControls(
            steps=args.steps,
            **how,
            **({} if args.series_every is None else {"series_every": args.series_every}),
        )
    result = run(
        params,
        controls,
        args.out,
        restart=args.restart,
        progress=not args.json,
        overwrite=args.overwrite,
        restart_step=args.restart_step,
        track_points=args.track_points,
    )
    result.driver.destroy()
    s = result.summary
    steps = f"{s['steps']} step" + ("" if s["steps"] == 1 else "s")
    if not _headline(s, args.json, f"{s['frame']} frame, {steps} (stopped: {s['stopped']})"):
        return 0
    print("  step        k   Newton  steadiness max   median     e min     e max  min|tr s| kPa")
    for r in result.records:
        steady = (
            ""
            if r["steadiness_max"] is None
            else f"{r['steadiness_max']:14.4g} {r['steadiness_median']:8.4g} {r['void_ratio_min']:9.6f} "
            f"{r['void_ratio_max']:9.6f} {r['trace_abs_min_kpa']:9.3f}"
        )
        print(
            f"  {r['step']:4d} {r['reduction_coefficient']:10.6f} {r['newton_iterations']:6d} {steady}"
        )
    if s.get("critical_ratio_mean") is not None:
        print(
            f"  e/e_c(p) over the state after the last step: min {s['critical_ratio_min']:.4f}, mean "
            f"{s['critical_ratio_mean']:.4f}, max {s['critical_ratio_max']:.4f}"
        )
    print(f"  wall time {s['wall_s']:.2f} s; results in {result.out}")
    return 0


def _float_list(text: str) -> list[float]:
    try:
        return [float(v) for v in _items(text)]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers (got {text!r})"
        ) from None


def _items(text: str) -> list[str]:
    """``a,b,c`` as a list; an empty list or an empty item (``a,,b``, ``a,``) is refused."""
    items = [v.strip() for v in text.split(",")]
    if not text.strip() or any(not v for v in items):
        raise argparse.ArgumentTypeError(
            f"expected comma-separated values without blanks (got {text!r})"
        )
    return items


def _paper(args: argparse.Namespace) -> int:
    from mpi4py import MPI

    from hypoflow.studies.paper import run_paper
    from hypoflow.studies.study import medium_label

    media = args.media
    rows = run_paper(
        args.out,
        media=media,
        l_over_b=args.l_over_b,
        h=args.h,
        points=args.points,
        progress=not args.json,
        overwrite=args.overwrite,
        law=args.law,
        material=args.material,
    )
    if MPI.COMM_WORLD.rank != 0:
        return 0
    if args.json:
        _print_json(rows)
        return 0
    print(
        f"{'case':4} {'medium':22} {'loading':15} {'k':>10} {'core, deg/cycle':>16} {'steadiness max':>15} "
        f"{'Newton':>6} {'DOFs':>7} {'drift Euler':>11} {'drift RK4':>9}"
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
    print(f"results in {args.out}")
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from mpi4py import MPI

    from hypoflow.fe.problem import pace
    from hypoflow.fe.solver import check_petsc_options
    from hypoflow.studies.sweep import run_sweep

    base = {
        name: getattr(args, name) for name in CASE_DEFAULTS if name not in ("a_over_b", "r_over_b")
    }
    if base["l_over_b"] is None:
        base["l_over_b"] = DEFAULT_L_OVER_B if base["medium"] == "hypoplastic" else 0.0
    check_petsc_options(args.petsc)
    rows = run_sweep(
        args.out,
        args.a_over_b,
        args.r_over_b,
        {**base, "petsc_options": args.petsc},
        ranks_per_case=args.ranks_per_case,
        overwrite=args.overwrite,
    )
    if MPI.COMM_WORLD.rank != 0:
        return 0
    if args.json:
        _print_json(rows)
        return 0
    for r in rows:
        k = (
            "failed: " + r["error"]
            if r.get("error")
            else f"k = {r['reduction_coefficient']:.6f}: {pace(r['lag_deg_per_cycle'])}"
        )
        print(f"a/b = {r['a_over_b']:g}, r/b = {r['r_over_b']:g}: {k}")
    print(f"results in {args.out}")
    return 0


def _outputs(
    parser: argparse.ArgumentParser,
    run: Callable[[argparse.Namespace], int],
    out_help: str,
    json_help: str,
    required: bool = True,
) -> None:
    """--out and --json, and the function the subcommand runs."""
    parser.add_argument(
        "--out",
        type=Path,
        required=required,
        default=None,
        help=f"{out_help}; written as OUT.partial and renamed when complete; an existing OUT "
        "must be empty or an earlier hypoflow result",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace OUT if it holds an earlier hypoflow result (never anything else), and "
        "discard an unfinished run's OUT.partial",
    )
    parser.add_argument("--json", action="store_true", help=json_help)
    parser.set_defaults(run=run)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="hypoflow",
        description="Granular flow with a free rigid core under complex loading (Lavrikov 2002).",
    )
    parser.add_argument("--version", action="version", version=f"hypoflow {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    steady = sub.add_parser(
        "steady",
        help="homogeneous steady state under the Kepler flow (docs/model.md §5)",
        description="Stress and void ratio that the homogeneous Kepler flow of the ellipse leaves "
        "unchanged (Newton on the steady equations), and whether the tangent is elliptic there.",
    )
    steady.add_argument(
        "--a-over-b", type=float, default=1.1, help="ellipse axis ratio a/b >= 1.001 (default 1.1)"
    )
    steady.add_argument(
        "--sigma33-kpa",
        type=float,
        default=-20.0,
        help="fixed out-of-plane stress, kPa, in [-100000, -0.01] (default -20)",
    )
    steady.add_argument(
        "--integrate-from",
        type=_state_argument,
        metavar="S11,S22,S12,E",
        help="also integrate the homogeneous flow from this state (kPa, kPa, kPa, void "
        "ratio) and report its distance to the steady state",
    )
    steady.add_argument(
        "--strain",
        type=float,
        default=10.0,
        help="accumulated strain of that integration (default 10)",
    )
    _law_arguments(steady, CASE_DEFAULTS)
    steady.add_argument("--json", action="store_true", help="print one JSON object")
    steady.set_defaults(run=_steady)

    solve = sub.add_parser(
        "solve",
        help="one load step with the free rigid core: k, lead or lag, fields (docs/model.md §2-4)",
        description="One incremental load step of the medium around the free rigid core, from the "
        f"steady state; prints the core's reduction coefficient k. The hypoplastic medium is the "
        f"regularised one (l/b = {DEFAULT_L_OVER_B:g}) unless --l-over-b says otherwise. Extra arguments "
        "-hypoflow_* go to PETSc (e.g. -hypoflow_snes_monitor).",
    )
    _case_arguments(solve, CASE_DEFAULTS)
    _outputs(
        solve,
        _solve,
        "directory for fields, du.png and summary.json",
        "print one JSON object",
        required=False,
    )

    run = sub.add_parser(
        "run",
        help="load steps of Eq. (13) for N steps or C loading cycles, or until steady: state, checkpoints, "
        "time series (docs/model.md §4)",
        description="Iterates the load step, promoting the state after each converged step, with "
        "checkpoints every K steps (the 10 newest kept) and a restart. Defaults as 'solve' (--l-over-b 0, "
        "the local law, stops within a few steps). A run that stops (its state leaves the admissible "
        "range, Newton fails) or is interrupted keeps OUT.partial with its checkpoints, step log and "
        "summary. Extra arguments -hypoflow_* go to PETSc.",
    )
    _case_arguments(run, CASE_DEFAULTS, suppress=True)
    length = run.add_mutually_exclusive_group(required=True)
    length.add_argument(
        "--steps",
        type=int,
        help="total number of steps, in [1, 10000000] (a restarted run continues up to it)",
    )
    length.add_argument(
        "--cycles",
        type=float,
        help="total number of loading cycles, in (0, 1000]; a cycle is one revolution of a boundary "
        "point, P/d steps for Eq. (8) (P the ellipse's perimeter), 2 pi b/d for the Kepler "
        "loading; the total number of steps is rounded up (a restarted run continues up to it)",
    )
    run.add_argument(
        "--steady-tol",
        type=float,
        default=None,
        help="stop once the steadiness max|dsigma~/d~| is below this (> 0)",
    )
    run.add_argument(
        "--frame",
        default=None,
        help="paper: Eq. (13) at fixed points; lagrangian: the mesh moves with the material "
        "(default paper, or the checkpoint's)",
    )
    run.add_argument(
        "--checkpoint-every",
        type=int,
        default=10,
        help="checkpoint every K steps, >= 1 (default 10)",
    )
    run.add_argument(
        "--series-every",
        type=int,
        default=None,
        metavar="K",
        help="a frame of the time series (state.bp, displacement.bp) every K steps, >= 1, and at "
        "the last step (default 1; with --cycles, 100 frames a cycle)",
    )
    run.add_argument(
        "--restart",
        type=Path,
        default=None,
        help="continue from the newest checkpoint (or that of --restart-step) of this run "
        "directory (OUT or OUT.partial)",
    )
    run.add_argument(
        "--track-points",
        type=int,
        default=None,
        metavar="N",
        help="follow N points of the major semi-axis, in [2, 10000], through each step's own field "
        "and through the first step's field frozen (trajectories.png, trajectories.json; paper "
        "frame, not with --restart)",
    )
    run.add_argument(
        "--restart-step",
        type=int,
        default=None,
        metavar="N",
        help="with --restart: continue from the checkpoint of step N instead of the newest "
        "(e.g. when the newest is damaged)",
    )
    _outputs(run, _run, "result directory", "print one JSON object at the end (no progress bar)")

    paper = sub.add_parser(
        "paper",
        help="the study of docs/model.md §6: cases A, B, C per medium, material points over cycles, figures",
        description="Solves cases A, B, C for each medium, follows the points of the major semi-axis "
        "in the steady increment field over the paper's cycles (A: 3 and 15, B: 1, C: 6), compares "
        "the loading conditions (8) and (1) for case A, and writes the table and the figures.",
    )
    paper.add_argument(
        "--media",
        type=_items,
        default=["hypoplastic", "viscous"],
        help="comma-separated, among hypoplastic, viscous (default both)",
    )
    paper.add_argument(
        "--l-over-b",
        type=_float_list,
        default=[DEFAULT_L_OVER_B, 0.0],
        help="comma-separated internal lengths l/b of the hypoplastic medium, each in [0, 1); "
        f"0: the paper's local law (default {DEFAULT_L_OVER_B:g},0)",
    )
    paper.add_argument(
        "--h",
        type=float,
        default=0.1,
        help="bulk element size / b, in (0, 0.3] (case C leaves a gap of 0.6 b) (default 0.1)",
    )
    paper.add_argument(
        "--points",
        type=int,
        default=41,
        help="points on the major semi-axis, in [2, 10000] (default 41)",
    )
    _law_arguments(paper, CASE_DEFAULTS)
    _outputs(paper, _paper, "result directory", "print the table as JSON (no progress bar)")

    sweep = sub.add_parser(
        "sweep",
        help="the map k(a/b, r/b): one load step per case, cases in parallel under mpirun",
        description="Solves one load step for every (a/b, r/b) and writes sweep.csv, sweep.json and a "
        "contour plot of k. Under mpirun the ranks split into groups of --ranks-per-case.",
    )
    sweep.add_argument(
        "--a-over-b", type=_float_list, required=True, help="comma-separated a/b values"
    )
    sweep.add_argument(
        "--r-over-b", type=_float_list, required=True, help="comma-separated r/b values"
    )
    _case_arguments(
        sweep,
        {
            name: value
            for name, value in CASE_DEFAULTS.items()
            if name not in ("a_over_b", "r_over_b")
        },
    )
    sweep.add_argument(
        "--ranks-per-case",
        type=int,
        default=1,
        help="ranks of each group, a divisor of the number of ranks (default 1)",
    )
    _outputs(sweep, _sweep, "result directory", "print the rows as JSON")

    from hypoflow.cli.element import add_element_command

    add_element_command(sub, _outputs)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = _parser()
    rest, petsc = _split_petsc_options(sys.argv[1:] if argv is None else list(argv))
    args = parser.parse_args(rest)
    if petsc and args.command not in ("solve", "run", "sweep"):
        parser.error(f"PETSc options ({_PETSC_PREFIX}...) are for 'solve', 'run' and 'sweep' only")
    args.petsc = petsc
    run: Callable[[argparse.Namespace], int] = args.run
    from hypoflow.support import interrupt

    interrupt.install()
    if getattr(args, "json", False):
        _keep_stdout_for_the_document()
    status = 3
    try:
        status = run(args)
        return status
    except HypoflowError as exc:
        # every rank meets the same error (input checks, broadcast file work, SNES reasons):
        # one prints it, all exit with the same status, none waits for another
        if _rank() == 0:
            if getattr(args, "json", False) and getattr(exc, "summary", None) is not None:
                _print_json(exc.summary)  # what a run did before it stopped
            print(f"hypoflow {args.command}: error: {_in_user_terms(exc)}", file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt:
        if _rank() == 0:
            print(f"hypoflow {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - a defect: one line, and no rank left waiting
        if interrupt.received():  # Ctrl-C inside PETSc arrives as a PETSc error
            if _rank() == 0:
                print(f"hypoflow {args.command}: interrupted", file=sys.stderr)
            _abort_others(130)
            return 130
        if os.environ.get("HYPOFLOW_TRACEBACK"):
            raise
        first_line = (str(exc).splitlines() or [""])[0]
        print(
            f"hypoflow {args.command}: internal error (rank {_rank()}): {type(exc).__name__}: {first_line} "
            "(HYPOFLOW_TRACEBACK=1 shows where; please report it)",
            file=sys.stderr,
        )
        _abort_others(3)
        return 3
    finally:
        _petsc_at_exit(args, status == 0)


#: the parameters whose Python names the messages use, and the options a user typed
_OPTION_NAMES = re.compile(
    r"(?<![-\w])(a_over_b|r_over_b|l_over_b|h_core|h_band|band_width|sigma33_kpa|delta_over_d|"
    r"newton_rtol|newton_atol|max_cells|checkpoint_every|series_every|steady_tol|ranks_per_case|"
    r"integrate_from|restart_step|track_points|wall_friction_deg|void_ratio0)(?![\w])"
)


def _in_user_terms(exc: HypoflowError) -> str:
    """The message with the parameters named as the options the user typed (``a_over_b`` →
    ``--a-over-b``; a one-word parameter, such as ``h``, only in the message of an error about
    it).  Quoted text (the values and paths the user gave, ``'…'``) is left as it is."""
    parameter = getattr(exc, "parameter", None)
    single = (
        re.compile(rf"(?<![-\w/.]){re.escape(parameter)}(?![\w/.])")
        if parameter and "_" not in parameter
        else None
    )

    def rename(text: str) -> str:
        text = _OPTION_NAMES.sub(lambda m: "--" + m.group(1).replace("_", "-"), text)
        return single.sub("--" + parameter, text) if single is not None else text

    parts = re.split(r"('[^']*')", str(exc))
    return "".join(part if i % 2 else rename(part) for i, part in enumerate(parts))


#: the duplicate of stdout that carries the ``--json`` document (None: stdout itself)
_document = None


def _keep_stdout_for_the_document() -> None:
    """With ``--json`` stdout carries the one JSON document only: whatever else writes to file
    descriptor 1 or to ``sys.stdout`` (a PETSc monitor, gmsh, a Fortran library) is sent to
    stderr, and :func:`_print_json` writes to a duplicate of the original stdout."""
    global _document
    sys.stdout.flush()
    _document = os.fdopen(os.dup(1), "w", encoding="utf-8")
    os.dup2(2, 1)


def _print_json(value) -> None:
    """The command's JSON document, strict, on stdout."""
    stream = _document if _document is not None else sys.stdout
    stream.write(strictjson.dumps(value) + "\n")
    stream.flush()


def _abort_others(status: int) -> None:
    """Under mpirun, end every rank: the others may be waiting for this one."""
    if "mpi4py" in sys.modules:
        from mpi4py import MPI

        if MPI.Is_initialized() and not MPI.Is_finalized() and MPI.COMM_WORLD.size > 1:
            sys.stderr.flush()
            MPI.COMM_WORLD.Abort(status)


def _petsc_at_exit(args: argparse.Namespace, succeeded: bool) -> None:
    """After a command that ran: one warning line for each ``-hypoflow_*`` option the user gave
    that no solver read (misspelt?).  PETSc's own list at exit is switched off: it names, over
    several lines, hypoflow's defaults too, for solvers a failed command never built."""
    if "petsc4py.PETSc" not in sys.modules:
        return
    from petsc4py import PETSc

    from hypoflow.fe.solver import unused_petsc_options

    if succeeded:
        for option in unused_petsc_options(args.petsc):
            _warn(args.command, f"PETSc option {option} was not used by any solver (misspelt?)")
    PETSc.Options().setValue("options_left", "0")


def _rank() -> int:
    if "mpi4py" not in sys.modules:
        return 0
    from mpi4py import MPI

    return MPI.COMM_WORLD.rank


if __name__ == "__main__":
    sys.exit(main())
