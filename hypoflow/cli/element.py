"""``hypoflow element``: the element tests of :mod:`hypoflow.homogeneous.element` from the command line.

Every input is checked before any work and before OUT is touched; a refusal, or a path that
leaves the law's domain, is one line naming the option (exit 2) and leaves no OUT behind.
"""

from __future__ import annotations

import argparse
import csv
import re
import sys
from collections.abc import Callable
from pathlib import Path

from hypoflow.support.errors import InputError, check_range

__all__ = ["add_element_command"]

DEFAULT_LAW = "vw96"
DEFAULT_SAMPLES = 101
MAX_SAMPLES = 100_000

# the library's parameter names of more than one word as the options a user typed; the command
# itself renames a one-word parameter (--e0, --strain, --tol, ...) in the message of its error only,
# which leaves words such as "test" or "law" alone elsewhere
_OPTIONS = re.compile(r"(?<![-\w])(sigma0_kpa)(?![\w])")


def add_element_command(subparsers, outputs: Callable[..., None]) -> None:
    """Register ``element`` on ``subparsers``; ``outputs`` adds --out/--overwrite/--json (cli.py)."""
    from hypoflow.homogeneous.element import (
        H0,
        MAX_CYCLES,
        MAX_STRAIN,
        P_MAX_KPA,
        SAMPLES_PER_CYCLE,
        SIGMA0_KPA_RANGE,
        STRAIN_MIN,
        TESTS,
        TOL_MAX,
        TOL_MIN,
    )

    maxima = ", ".join(f"{test} {value:g}" for test, value in MAX_STRAIN.items())
    parser = subparsers.add_parser(
        "element",
        help="element tests of a law: oedometer, drained triaxial, isotropic, isochoric simple shear",
        description="One homogeneous material point loaded from the isotropic state sigma0*I with void ratio e0 "
        "under mixed strain/stress control (docs/element_tests.md): oedometer (eps11 to -STRAIN, eps22 = eps33 = "
        "0), triaxial (drained compression, sigma22 = sigma33 = sigma0, eps11 to -STRAIN), isotropic (eps11 = "
        "eps22 = eps33 = -STRAIN/3, volumetric strain -STRAIN), isochoric-shear (constant-volume simple shear "
        f"to gamma = STRAIN). With --cycles N --amplitude X the controlled strain cycles N times about the start "
        f"(0, X, -X, ..., X, -X, 0). --intergranular adds the intergranular strain of Niemunis & Herle (1997) "
        f"(element tests only). Prints the final state, or the table with --json; OUT gets element.csv, "
        f"element.json and four plots (five for a cyclic test). A path stops with an error where it leaves the "
        f"law's domain or where p passes {P_MAX_KPA:g} kPa.",
    )
    parser.add_argument(
        "--law",
        default=None,
        choices=("khw95", "vw96"),
        help=f"constitutive law: khw95 (Kolymbas, Herle & von Wolffersdorff 1995) or vw96 (von "
        f"Wolffersdorff 1996 with Bauer's compression law) (default: the material's law; with no "
        f"material {DEFAULT_LAW}, the sand law with limit void ratios)",
    )
    parser.add_argument(
        "--material",
        default=None,
        help="a packaged parameter set (hypoflow/laws/materials/: karlsruhe, toyoura, hochstetten for "
        "vw96; lavrikov2002 for khw95) or a .toml file of the same form (default: the law's own, "
        "karlsruhe for vw96, lavrikov2002 for khw95)",
    )
    parser.add_argument("--test", required=True, choices=TESTS, help="the element test")
    parser.add_argument(
        "--e0",
        type=float,
        required=True,
        help="initial void ratio, inside the law's domain at sigma0 (vw96: between e_d and e_i)",
    )
    parser.add_argument(
        "--sigma0-kpa",
        type=float,
        default=-100.0,
        help=f"initial isotropic stress, kPa, in [{SIGMA0_KPA_RANGE[0]:g}, {SIGMA0_KPA_RANGE[1]:g}] "
        "(compression negative; default -100)",
    )
    parser.add_argument(
        "--strain",
        type=float,
        default=None,
        help=f"the controlled strain reached (-eps11, -eps_v or gamma), at least {STRAIN_MIN:g} "
        f"and at most: {maxima} (required unless --cycles)",
    )
    parser.add_argument(
        "--cycles",
        type=int,
        default=None,
        help=f"a cyclic test: the number of strain cycles about the start, in [1, {MAX_CYCLES}], "
        "with --amplitude instead of --strain",
    )
    parser.add_argument(
        "--amplitude",
        type=float,
        default=None,
        help=f"the amplitude of the controlled strain in a cyclic test, at least {STRAIN_MIN:g} "
        "and at most the test's --strain maximum (e.g. 1e-3)",
    )
    parser.add_argument(
        "--intergranular",
        action="store_true",
        help="add the intergranular strain of Niemunis & Herle (1997), with the constants of the "
        "material's [intergranular] table (packaged: karlsruhe, toyoura, hochstetten); element tests "
        "only",
    )
    parser.add_argument(
        "--h0",
        choices=H0,
        default=None,
        help="the initial intergranular strain (with --intergranular): zero (stiffness m_R L in "
        "every direction; the default), loading (fully mobilised along the first leg's stretching: "
        "the law's own response at the start), isotropic (fully mobilised along -I: after isotropic "
        "consolidation)",
    )
    parser.add_argument(
        "--tol",
        type=float,
        default=1e-6,
        help=f"integration tolerance (rtol; atol scaled per component), in [{TOL_MIN:g}, {TOL_MAX:g}] "
        "(default 1e-6)",
    )
    parser.add_argument(
        "--samples",
        type=int,
        default=None,
        help=f"rows of the table, evenly spaced along the path of the controlled strain, in [2, "
        f"{MAX_SAMPLES}] (default {DEFAULT_SAMPLES}, or {SAMPLES_PER_CYCLE} per cycle and one for "
        "a cyclic test)",
    )
    # --json's document must go through the running cli module's printer, which holds the real
    # stdout (fd 1 is sent to stderr then); that module is __main__ under `python -m hypoflow.cli.main`
    cli = sys.modules[outputs.__module__]
    outputs(
        parser,
        lambda args: _element(args, cli._print_json),
        "directory for element.csv, element.json and the four plots",
        "print the summary and the table as one JSON document",
        required=False,
    )


def _in_option_terms(exc: InputError) -> InputError:
    parts = re.split(r"('[^']*')", str(exc))
    text = "".join(
        part if i % 2 else _OPTIONS.sub(lambda m: "--" + m.group(1).replace("_", "-"), part)
        for i, part in enumerate(parts)
    )
    return InputError(text, exc.parameter)


def _element(args: argparse.Namespace, print_json: Callable[[object], None]) -> int:
    from hypoflow.homogeneous.element import (
        MAX_CYCLES,
        SAMPLES_PER_CYCLE,
        check_element_inputs,
        element_test,
    )
    from hypoflow.laws import load_intergranular, load_law

    try:
        law = load_law(args.law or (None if args.material else DEFAULT_LAW), args.material)
        cycles = 0
        if args.cycles is not None:
            if args.strain is not None:
                raise InputError(
                    "strain is the end of a monotonic test: a cyclic test (--cycles) takes "
                    "--amplitude instead",
                    "strain",
                )
            if args.amplitude is None:
                raise InputError("amplitude is required with --cycles", "amplitude")
            cycles, strain = args.cycles, args.amplitude
            if cycles < 1:
                raise InputError(
                    f"cycles must be an integer in [1, {MAX_CYCLES}] (got {cycles!r})", "cycles"
                )
        elif args.amplitude is not None:
            raise InputError(
                "amplitude is for a cyclic test: give --cycles N too (or --strain for a monotonic one)",
                "amplitude",
            )
        elif args.strain is None:
            raise InputError(
                "strain is required (or --cycles N --amplitude X for a cyclic test)", "strain"
            )
        else:
            strain = args.strain
        check_element_inputs(law, args.test, args.e0, args.sigma0_kpa, strain, args.tol, cycles)
        samples = (
            args.samples
            if args.samples is not None
            else (SAMPLES_PER_CYCLE * cycles + 1 if cycles else DEFAULT_SAMPLES)
        )
        check_range("samples", samples, ge=2, le=MAX_SAMPLES)
        intergranular = load_intergranular(args.material, law) if args.intergranular else None
        if args.h0 is not None and intergranular is None:
            raise InputError(
                "h0 is the initial intergranular strain: it needs --intergranular", "h0"
            )
        target = None
        if args.out is not None:
            from mpi4py import MPI

            from hypoflow.support.resultdir import ResultDirectory

            target = ResultDirectory(
                args.out, MPI.COMM_WORLD, command="element", overwrite=args.overwrite
            )
            target.check()
        result = element_test(
            law,
            args.test,
            args.e0,
            args.sigma0_kpa * 1e-3,
            strain,
            args.tol,
            samples=samples,
            cycles=cycles,
            intergranular=intergranular,
            h0=args.h0 or "zero",
        )
    except InputError as exc:
        raise _in_option_terms(exc) from None
    if target is not None:
        from hypoflow.support.collective import on_rank0

        with target as partial:
            on_rank0(target.comm, _write, result, law, partial)
    if args.json:
        print_json(result.document())
        return 0
    last = result.rows[-1]
    path = (
        f"{cycles} cycle{'s' if cycles > 1 else ''} of amplitude {strain:g}"
        if cycles
        else f"strain {strain:g}"
    )
    print(
        f"{args.test} test, {law.law} ({law.material}), e0 = {args.e0:g}, sigma0 = {args.sigma0_kpa:g} kPa, "
        f"{path}: {result.steps} steps, {result.evaluations} evaluations, "
        f"{result.newton_iterations} Newton iterations (tol {args.tol:g})"
    )
    if intergranular is not None:
        constants = ", ".join(f"{k} = {v:g}" for k, v in intergranular.constants().items())
        print(
            f"  intergranular strain (Niemunis & Herle 1997): {constants}; h0 = {result.h0}; final "
            f"rho = |h|/R = {last['h_norm_over_R']:.6f}"
        )
    if cycles:
        p = [row["p_kpa"] for row in result.rows]
        every = (len(p) - 1) / cycles
        if every == int(every):
            ends = p[:: int(every)]
            print(
                f"  p at the end of each cycle: {', '.join(f'{x:.4g}' for x in ends)} kPa (mean change per cycle "
                f"{(ends[-1] - ends[0]) / cycles:.4g} kPa)"
            )
    final = (
        f"  final: p = {last['p_kpa']:.6g} kPa, q = {last['q_kpa']:.6g} kPa, q/p = "
        f"{last['q_kpa'] / last['p_kpa']:.5f}, phi_mob = {last['phi_mob_deg']:.3f} deg, e = {last['e']:.6f}"
    )
    if "e_c" in last:
        final += (
            f" (e_c(p) = {last['e_c']:.6f}); M = {law.critical_stress_ratio:.5f} "
            f"(phi_c = {law.phi_c_deg:g} deg)"
        )
    print(final)
    if args.out is not None:
        print(f"  results in {args.out}")
    return 0


def _write(result, law, directory: Path) -> None:
    from hypoflow.output.element_figures import plot_element
    from hypoflow.support import strictjson

    (directory / "element.json").write_text(strictjson.dumps(result.document(), indent=1) + "\n")
    with open(directory / "element.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(result.rows[0]))
        writer.writeheader()
        for row in result.rows:
            writer.writerow({k: repr(v) for k, v in row.items()})
    plot_element([result], law, directory)
