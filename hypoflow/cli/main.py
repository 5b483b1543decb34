"""The ``hypoflow`` command: one subcommand per computation.

Errors in the input or in a solve end the command with one line on stderr naming the option and
its accepted range, and exit status 2; nothing is written before the input and the output
directory are checked (:mod:`hypoflow.support.resultdir`).  SIGINT and SIGTERM, in any phase from
the start of :func:`main` to its end, are one line (``interrupted (SIGINT)``) and exit status 130
or 143 (:mod:`hypoflow.support.interrupt`).  Under ``mpirun`` every
error is met by every rank (:mod:`hypoflow.support.collective`); an unexpected one on a single
rank aborts the run rather than leave the others waiting.  ``--json`` prints exactly one strict
JSON document.  The options are in :mod:`hypoflow.cli.parser`, the text reports in
:mod:`hypoflow.cli.report`.

The finite-element stack (dolfinx, PETSc, MPI) takes seconds to load: each command imports what
it needs itself, so that ``--help``, ``--version`` and a refused option answer at once.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import os
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from hypoflow.cli import report
from hypoflow.cli.parser import (
    DEFAULT_SAMPLES,
    MAX_INTEGRATED_STRAIN,
    MAX_SAMPLES,
    PAPER_CORE_OPTIONS,
    PETSC_COMMANDS,
    PETSC_PREFIX,
    build_parser,
    in_option_terms,
    is_number,
    launch_rank,
    option_names,
    petsc_option_warnings,
    split_petsc_options,
)
from hypoflow.homogeneous.element import (
    MAX_CYCLES,
    SAMPLES_PER_CYCLE,
    check_element_inputs,
    element_test,
)
from hypoflow.laws import load_intergranular, load_law
from hypoflow.output.element_figures import plot_element
from hypoflow.support import interrupt, strictjson
from hypoflow.support.errors import HypoflowError, InputError, Interrupted, check_range

if TYPE_CHECKING:
    from hypoflow.fe.case import CaseParameters

__all__ = ["main"]


# --- stdout for the JSON document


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


def _print_json(value: object) -> None:
    """The command's JSON document, strict, on stdout."""
    stream = _document if _document is not None else sys.stdout
    stream.write(strictjson.dumps(value) + "\n")
    stream.flush()


def _output(args: argparse.Namespace, document: object, text: Callable[[], None]) -> int:
    """The one way a command prints its result: on rank 0 only (every rank computes it under
    ``mpirun``), the JSON document with ``--json``, else the text report; exit status 0."""
    if launch_rank() == 0:
        if args.json:
            _print_json(document)
        else:
            text()
    return 0


def _warn(command: str, message: str) -> None:
    if launch_rank() == 0:
        print(f"hypoflow {command}: warning: {message}", file=sys.stderr)


def _warn_mesh(command: str, params) -> None:
    """The warning of a mesh coarser than ℓ/2 where the regularised medium is sheared
    (:meth:`hypoflow.fe.case.CaseParameters.mesh_warning`)."""
    if (message := params.mesh_warning()) is not None:
        _warn(command, message)


# --- the commands


def _steady(args: argparse.Namespace) -> int:
    # scipy (0.6 s) loads for the commands that solve
    from hypoflow.homogeneous.steady import check_sigma33_kpa, solve_steady_state, steady_residual
    from hypoflow.homogeneous.steady import paper_initial_state as paper_state

    law = load_law(args.law, args.material)
    s33_mpa = check_sigma33_kpa(args.sigma33_kpa) * 1e-3
    steady = solve_steady_state(args.a_over_b, s33_mpa, law=law)
    result = {**steady.as_dict(), "law": law.law, "material": law.material}
    s = steady.state
    e_c = law.critical_void_ratio(s.sigma11_mpa + s.sigma22_mpa + s.sigma33_mpa)
    result["critical_void_ratio"] = None if e_c is None else float(e_c)
    # Eq. (14) is a state of the KHW law
    result["paper_state_residual"] = (
        steady_residual(paper_state(s33_mpa), args.a_over_b, law) if law.law == "khw95" else None
    )
    if args.integrate_from is not None:
        result.update(_integrated(args, steady, law))
    return _output(args, result, lambda: report.print_steady(steady, result, args.integrate_from))


def _integrated(args: argparse.Namespace, steady, law) -> dict:
    """The homogeneous flow from ``--integrate-from`` over ``--strain``, and how near the
    steady state it ends (the largest difference, stresses relative to |sigma33|)."""
    # scipy (0.6 s) loads for the commands that solve
    from hypoflow.homogeneous.plane import HomogeneousState
    from hypoflow.homogeneous.steady import homogeneous_flow

    s11, s22, s12, e = args.integrate_from
    s33_mpa = steady.state.sigma33_mpa
    check_range("strain", args.strain, gt=0.0, le=MAX_INTEGRATED_STRAIN)
    try:
        start = HomogeneousState(s11 * 1e-3, s22 * 1e-3, s12 * 1e-3, s33_mpa, e)
        end = homogeneous_flow(start, args.a_over_b, args.strain, law, samples=2).states[-1]
    except (InputError, ArithmeticError) as exc:  # a state the law refuses, or the flow failed
        raise InputError(
            f"integrate_from: the flow from it over --strain {args.strain:g} fails: {exc}",
            "integrate_from",
        ) from None
    return {
        "integrated_from": [s11, s22, s12, e],
        "integrated_strain": args.strain,
        "integrated_distance": max(
            abs(end.sigma11_mpa - steady.state.sigma11_mpa) / abs(s33_mpa),
            abs(end.sigma22_mpa - steady.state.sigma22_mpa) / abs(s33_mpa),
            abs(end.sigma12_mpa - steady.state.sigma12_mpa) / abs(s33_mpa),
            abs(end.void_ratio - steady.state.void_ratio),
        ),
    }


def _given_case(args: argparse.Namespace, skip: Sequence[str] = ()) -> dict:
    """The case options given (the others are absent: :class:`CaseParameters` has the
    defaults), but those in ``skip`` (the lists of a sweep)."""
    # the finite-element stack (dolfinx, PETSc, MPI) loads for the commands that use it
    from hypoflow.fe.case import CaseParameters

    names = {item.name for item in dataclasses.fields(CaseParameters)} - set(skip)
    return {name: value for name, value in vars(args).items() if name in names}


def case_parameters(args: argparse.Namespace) -> CaseParameters:
    """The case of the options given, the same as :class:`CaseParameters` from Python with the
    same arguments; PETSc's options checked."""
    # the finite-element stack (dolfinx, PETSc, MPI) loads for the commands that use it
    from hypoflow.fe.case import CaseParameters
    from hypoflow.fe.solver import check_petsc_options

    params = CaseParameters(**_given_case(args), petsc_options=args.petsc)
    check_petsc_options(args.petsc)
    return params


def _solve(args: argparse.Namespace) -> int:
    # the finite-element stack (dolfinx, PETSc, MPI) loads for the commands that use it
    from mpi4py import MPI

    from hypoflow.fe.case import DEFAULT_L_OVER_B, solve_case
    from hypoflow.output.case_files import write_case
    from hypoflow.support.resultdir import ResultDirectory

    params = case_parameters(args)
    target = None
    if args.out is not None:
        target = ResultDirectory(
            args.out, MPI.COMM_WORLD, command="solve", overwrite=args.overwrite
        )
        target.check()
    case = solve_case(params)
    try:
        if target is not None:
            write_case(case, target)
    finally:
        case.problem.destroy()
    s = case.summary.as_json()
    _warn_mesh("solve", params)
    if params.medium == "hypoplastic" and params.l_over_b == 0:
        _warn(
            "solve",
            f"the local law (--l-over-b 0) loses ellipticity in "
            f"{100 * s['ellipticity_lost_fraction']:.1f} % of the area: k then depends on the mesh "
            f"(--l-over-b {DEFAULT_L_OVER_B:g} is mesh-independent)",
        )
    return _output(args, s, lambda: report.print_solve(s, args.out))


def _run(args: argparse.Namespace) -> int:
    # the finite-element stack (dolfinx, PETSc, MPI) loads for the commands that use it
    from hypoflow.studies.run import run

    params, controls = _run_case(args)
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
    if args.restart is None:  # a restart's mesh is its checkpoint's, warned of when it began
        _warn_mesh("run", params)
    return _output(
        args, result.summary, lambda: report.print_run(result.summary, result.records, result.out)
    )


def _run_case(args: argparse.Namespace):
    """The case and the controls of a run: those given, or a restart's checkpoint's."""
    # the finite-element stack (dolfinx, PETSc, MPI) loads for the commands that use it
    from hypoflow.evolution.driver import RunControls
    from hypoflow.fe.problem import cycle_steps
    from hypoflow.fe.solver import check_petsc_options
    from hypoflow.studies.run import restart_controls, restart_parameters

    given = {
        "checkpoint_every": args.checkpoint_every,
        "series_every": args.series_every,
        "steady_tol": args.steady_tol,
    }
    if args.restart is not None:
        # the run's case, PETSc options and controls, but those the restart gives anew
        params, frame = restart_parameters(args.restart, _given_case(args), args.frame)
        if args.petsc:
            params = dataclasses.replace(params, petsc_options=args.petsc)
        check_petsc_options(params.petsc_options)
        given = restart_controls(args.restart, given)
    else:
        params = case_parameters(args)
        frame = args.frame or params.default_frame
    how = {name: value for name, value in given.items() if value is not None}
    series_every = how.pop("series_every", None)
    if args.cycles is not None:
        controls = RunControls.for_cycles(
            args.cycles,
            cycle_steps(params.geometry(), params.loading, params.d),
            series_every=series_every,
            frame=frame,
            **how,
        )
    else:
        every = {} if series_every is None else {"series_every": series_every}
        controls = RunControls(steps=args.steps, frame=frame, **how, **every)
    return params, controls


def _paper(args: argparse.Namespace) -> int:
    # the finite-element stack (dolfinx, PETSc, MPI) loads for the commands that use it

    from hypoflow.studies.paper import run_paper

    for name in ("cores", "mesh"):
        if getattr(args, name) is not None:
            raise InputError(
                f"'--{name}' does not apply to paper: its cases A, B, C are one centred core "
                "each, of their r/b (their shape: --core-shape, --core-aspect, --core-angle); "
                "solve, run and sweep take it",
                name,
            )
    shape = {name: getattr(args, name) for name in PAPER_CORE_OPTIONS if hasattr(args, name)}
    rows = run_paper(
        args.out,
        media=args.media,
        l_over_b=args.l_over_b,
        h=args.h,
        points=args.points,
        progress=not args.json,
        overwrite=args.overwrite,
        law=args.law,
        material=args.material,
        **shape,
    )
    return _output(args, rows, lambda: report.print_paper(rows, args.out))


def _sweep(args: argparse.Namespace) -> int:
    # the finite-element stack (dolfinx, PETSc, MPI) loads for the commands that use it

    from hypoflow.fe.solver import check_petsc_options
    from hypoflow.studies.sweep import run_sweep

    check_petsc_options(args.petsc)
    rows = run_sweep(
        args.out,
        args.a_over_b,
        args.r_over_b,
        {**_given_case(args, skip=("a_over_b", "r_over_b")), "petsc_options": args.petsc},
        ranks_per_case=args.ranks_per_case,
        overwrite=args.overwrite,
    )
    return _output(args, rows, lambda: report.print_sweep(rows, args.out))


def _element(args: argparse.Namespace) -> int:
    """Every input checked before any work and before OUT is touched (docs/element_tests.md)."""
    # MPI (the result directory) loads for the commands that use it
    from mpi4py import MPI

    from hypoflow.support.collective import on_rank0
    from hypoflow.support.resultdir import ResultDirectory

    law = load_law(args.law, args.material)
    cycles, strain = _element_path(args)
    check_element_inputs(law, args.test, args.e0, args.sigma0_kpa, strain, args.tol, cycles)
    samples = args.samples
    if samples is None:
        samples = SAMPLES_PER_CYCLE * cycles + 1 if cycles else DEFAULT_SAMPLES
    check_range("samples", samples, ge=2, le=MAX_SAMPLES)
    intergranular = load_intergranular(args.material, law) if args.intergranular else None
    if args.h0 is not None and intergranular is None:
        raise InputError("h0 is the initial intergranular strain: it needs --intergranular", "h0")
    target = None
    if args.out is not None:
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
    if target is not None:
        with target as partial:
            on_rank0(target.comm, _write_element, result, law, partial)
    return _output(
        args,
        result.document(),
        lambda: report.print_element(result, law, args.sigma0_kpa, args.out),
    )


def _element_path(args: argparse.Namespace) -> tuple[int, float]:
    """``(cycles, strain)``: a monotonic test to ``--strain`` (cycles 0), or ``--cycles`` of
    ``--amplitude``."""
    if args.cycles is None:
        if args.amplitude is not None:
            raise InputError(
                "amplitude is for a cyclic test: give --cycles N too (or --strain for a "
                "monotonic one)",
                "amplitude",
            )
        if args.strain is None:
            raise InputError(
                "strain is required (or --cycles N --amplitude X for a cyclic test)", "strain"
            )
        return 0, args.strain
    if args.strain is not None:
        raise InputError(
            "strain is the end of a monotonic test: a cyclic test (--cycles) takes --amplitude "
            "instead",
            "strain",
        )
    if args.amplitude is None:
        raise InputError("amplitude is required with --cycles", "amplitude")
    if args.cycles < 1:
        raise InputError(
            f"cycles must be an integer in [1, {MAX_CYCLES}] (got {args.cycles!r})", "cycles"
        )
    return args.cycles, args.amplitude


def _write_element(result, law, directory: Path) -> None:
    """element.json, element.csv and the plots of an element test (rank 0)."""
    (directory / "element.json").write_text(strictjson.dumps(result.document(), indent=1) + "\n")
    with open(directory / "element.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(result.rows[0]))
        writer.writeheader()
        for row in result.rows:
            writer.writerow({k: repr(v) for k, v in row.items()})
    plot_element([result], law, directory)


#: what each command runs
COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {
    "steady": _steady,
    "solve": _solve,
    "run": _run,
    "paper": _paper,
    "sweep": _sweep,
    "element": _element,
}


# --- dispatch, errors, exit


def parse(argv: Sequence[str]) -> argparse.Namespace:
    """The command line as a namespace; ``petsc`` holds the ``-hypoflow_*`` options and
    ``options`` the spelling of the command's options."""
    parser = build_parser()
    rest, petsc = split_petsc_options(argv)
    args = parser.parse_args(rest)
    if petsc and args.command not in PETSC_COMMANDS:
        parser.error(f"PETSc options ({PETSC_PREFIX}...) are for 'solve', 'run' and 'sweep' only")
    args.petsc = petsc
    args.options = option_names(parser.commands[args.command])
    for warning in petsc_option_warnings(argv):
        _warn(args.command, warning)
    return args


def main(argv: Sequence[str] | None = None) -> int:
    # the one handler of SIGINT and SIGTERM, from the first moment (the module loads no MPI)
    interrupt.install()
    try:
        args = parse(sys.argv[1:] if argv is None else list(argv))
    except KeyboardInterrupt:
        _say_interrupted("")
        return interrupt.exit_status()
    if getattr(args, "json", False):
        _keep_stdout_for_the_document()
    status = 3
    try:
        status = COMMANDS[args.command](args)
        # a signal whose KeyboardInterrupt a library swallowed (an import, a Fortran callback)
        interrupt.check()
        return status
    except HypoflowError as exc:
        # every rank meets the same error (input checks, broadcast file work, SNES reasons):
        # one prints it, all exit with the same status, none waits for another
        if launch_rank() == 0:
            if getattr(args, "json", False) and getattr(exc, "summary", None) is not None:
                _print_json(exc.summary)  # what a run did before it stopped
            message = in_option_terms(str(exc), args.options, getattr(exc, "parameter", None))
            kind = "" if isinstance(exc, Interrupted) else "error: "
            print(f"hypoflow {args.command}: {kind}{message}", file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt:
        # raised where the signal landed, outside a place where every rank agrees on it: under
        # mpirun the others may be waiting for this rank
        _say_interrupted(args.command)
        _abort_others(interrupt.exit_status())
        return interrupt.exit_status()
    except Exception as exc:  # a defect: one line, and no rank left waiting
        user_option = _user_petsc_error(args, exc)
        return _defect(args.command, exc) if user_option is None else user_option
    finally:
        _petsc_at_exit(args, status == 0)


def _user_petsc_error(args: argparse.Namespace, exc: Exception) -> int | None:
    """A PETSc error in setting up or running a solver that names one of the user's
    ``-hypoflow_*`` options, or its value, is bad input: one line naming the option, exit status
    2, every rank ended (the others may wait in the solver).  None: not such an error.  Most are
    refused before any work (:func:`hypoflow.fe.solver.check_petsc_options`); these are those
    PETSc meets only on the solver's own matrices."""
    if not getattr(args, "petsc", None) or "petsc4py.PETSc" not in sys.modules:
        return None
    # already loaded by the command: no cost
    from petsc4py import PETSc

    from hypoflow.support import interrupt

    if not isinstance(exc, PETSc.Error) or interrupt.received():
        return None
    text = str(exc)
    key = next(
        (key for key in args.petsc if re.search(_whole(f"{PETSC_PREFIX}{key}"), text)), None
    ) or next(
        (
            key
            for key, value in args.petsc.items()
            if value and not is_number(value) and re.search(_whole(value), text)
        ),
        None,
    )
    if key is None:
        return None
    if launch_rank() == 0:
        reason = text.splitlines()[-1].removeprefix("[0] ").strip()
        value = args.petsc[key]
        shown = f"{PETSC_PREFIX}{key}" + (f" {value}" if value else "")
        print(f"hypoflow {args.command}: error: PETSc option {shown}: {reason}", file=sys.stderr)
    _abort_others(2)
    return 2


def _whole(text: str) -> str:
    """``text`` as a whole word or option."""
    return rf"(?<![\w-]){re.escape(text)}(?![\w-])"


def _say_interrupted(command: str) -> None:
    if launch_rank() == 0:
        name = f"hypoflow {command}" if command else "hypoflow"
        print(f"{name}: interrupted ({interrupt.signal_name()})", file=sys.stderr)


def _defect(command: str, exc: Exception) -> int:
    """An unexpected exception: one line (or the traceback with HYPOFLOW_TRACEBACK), and every
    rank ended; Ctrl-C inside PETSc arrives as a PETSc error."""
    if interrupt.received():
        _say_interrupted(command)
        _abort_others(interrupt.exit_status())
        return interrupt.exit_status()
    if os.environ.get("HYPOFLOW_TRACEBACK"):
        raise exc
    first_line = (str(exc).splitlines() or [""])[0]
    print(
        f"hypoflow {command}: internal error (rank {launch_rank()}): {type(exc).__name__}: "
        f"{first_line} (HYPOFLOW_TRACEBACK=1 shows where; please report it)",
        file=sys.stderr,
    )
    _abort_others(3)
    return 3


def _abort_others(status: int) -> None:
    """Under mpirun, end every rank: the others may be waiting for this one."""
    if "mpi4py.MPI" in sys.modules:
        from mpi4py import MPI  # already loaded: no cost

        if MPI.Is_initialized() and not MPI.Is_finalized() and MPI.COMM_WORLD.size > 1:
            sys.stderr.flush()
            MPI.COMM_WORLD.Abort(status)


def _petsc_at_exit(args: argparse.Namespace, succeeded: bool) -> None:
    """After a command that ran: one warning line for each ``-hypoflow_*`` option the user gave
    that no solver read (misspelt?).  PETSc's own list at exit is switched off: it names, over
    several lines, hypoflow's defaults too, for solvers a failed command never built."""
    if "petsc4py.PETSc" not in sys.modules:
        return
    # already loaded by the command: no cost
    from petsc4py import PETSc

    from hypoflow.fe.solver import unused_petsc_options

    if succeeded:
        for option in unused_petsc_options(args.petsc):
            _warn(args.command, f"PETSc option {option} was not used by any solver (misspelt?)")
    PETSc.Options().setValue("options_left", "0")


if __name__ == "__main__":
    sys.exit(main())
