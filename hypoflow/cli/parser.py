"""The options of the ``hypoflow`` command and their parsers, one vocabulary for all commands.

An option's destination is the library's name of the parameter (``a_over_b``, ``e0``,
``media``); the option is the user's spelling of it (``--a-over-b``, ``--void-ratio0``,
``--medium``), and :func:`in_option_terms` turns the one into the other in messages and help.
A case's options come from :class:`hypoflow.fe.case.CaseParameters`, their defaults included.
An old spelling of a renamed option is still accepted for one release, with one warning.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import sys
import types
import typing
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from hypoflow import __version__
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
from hypoflow.laws import DEFAULT_MATERIAL, LAWS, material_names

__all__ = [
    "DEFAULT_SAMPLES",
    "MAX_INTEGRATED_STRAIN",
    "MAX_SAMPLES",
    "PETSC_COMMANDS",
    "PETSC_PREFIX",
    "CommandParser",
    "build_parser",
    "in_option_terms",
    "is_number",
    "launch_rank",
    "option_names",
    "petsc_option_warnings",
    "split_petsc_options",
]

#: the rows of an element test's table unless --samples says otherwise, and at most
DEFAULT_SAMPLES = 101
MAX_SAMPLES = 100_000

#: the largest --strain of ``steady --integrate-from``: the flow reaches the steady state within a
#: strain of about 10, and LSODA still ends there from 1e15 (measured; by 1e30 it loses the state)
MAX_INTEGRATED_STRAIN = 1e12

#: the prefix of the options that go to PETSc, and the commands that take them
PETSC_PREFIX = "-hypoflow_"
PETSC_COMMANDS = ("solve", "run", "sweep")

#: the rule for --law and --material, the same in every command (docs/model.md §10)
LAW_DEFAULT_TEXT = "the material's law; khw95 without --material"
MATERIAL_DEFAULT_TEXT = "the law's own: " + ", ".join(
    f"{material} for {law}" for law, material in DEFAULT_MATERIAL.items()
)


def launch_rank() -> int:
    """This process's rank: MPI's once mpi4py is loaded, else the launcher's (Open MPI, PMIx), so
    that what is said before MPI starts is said once under ``mpirun``."""
    if "mpi4py.MPI" in sys.modules:
        from mpi4py import MPI  # already loaded: no cost

        return MPI.COMM_WORLD.rank
    return int(os.environ.get("OMPI_COMM_WORLD_RANK", os.environ.get("PMIX_RANK", "0")))


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors on one line (the usage itself is in ``--help``), and
    negative numbers read as values: ``--sigma33-kpa -1e300``, ``--integrate-from -20,-20,0,0.7``
    (argparse's own rule takes only ``-12`` and ``-1.5``; no option of hypoflow starts with a
    digit, so nothing is lost).  ``options`` adds the options when the parser is first used, so
    that a command's options (some of them from the finite-element layer) are built only for
    that command."""

    def __init__(
        self, *args, options: Callable[[argparse.ArgumentParser], None] | None = None, **kwargs
    ) -> None:
        super().__init__(*args, **{"allow_abbrev": False, **kwargs})
        self._negative_number_matcher = re.compile(r"^-(\.?\d|inf$|nan$)", re.IGNORECASE)
        self._add_options = options

    def complete(self) -> argparse.ArgumentParser:
        """The parser with all its options."""
        if self._add_options is not None:
            add, self._add_options = self._add_options, None
            add(self)
        return self

    def parse_known_args(self, args=None, namespace=None):  # type: ignore[override]
        self.complete()
        return super().parse_known_args(args, namespace)

    def format_help(self) -> str:
        self.complete()
        return super().format_help()

    def error(self, message: str):  # type: ignore[override]
        self.exit(
            2,
            f"{self.prog}: error: {message} (see {self.prog} --help)\n"
            if launch_rank() == 0
            else None,
        )


class CommandParser(_Parser):
    """The ``hypoflow`` parser; :attr:`commands` holds each subcommand's parser."""

    def __init__(self) -> None:
        super().__init__(
            prog="hypoflow",
            description="Granular flow with a free rigid core under complex loading "
            "(Lavrikov 2002).",
        )
        self.add_argument("--version", action="version", version=f"hypoflow {__version__}")
        self._subcommands = self.add_subparsers(
            dest="command", required=True, metavar="COMMAND", parser_class=_Parser
        )
        self.commands: dict[str, _Parser] = {}

    def add_command(
        self, name: str, options: Callable[[argparse.ArgumentParser], None], **kwargs
    ) -> None:
        self.commands[name] = self._subcommands.add_parser(name, options=options, **kwargs)


class _Renamed(argparse.Action):
    """Stores the value; an old spelling of the option, one of ``old_spellings``, still works
    for one release and says once (on one rank) which spelling replaces it."""

    def __init__(self, option_strings, dest, old_spellings: Sequence[str] = (), **kwargs) -> None:
        super().__init__(option_strings, dest, **kwargs)
        self.old_spellings = tuple(old_spellings)
        self._warned = False

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        if option_string in self.old_spellings and not self._warned:
            self._warned = True
            if launch_rank() == 0:
                print(
                    f"hypoflow: warning: {option_string} is deprecated; use "
                    f"{self.option_strings[0]}",
                    file=sys.stderr,
                )
        setattr(namespace, self.dest, values)


def _add_renamed(
    parser: argparse.ArgumentParser, option: str, old: str, help: str, **kwargs
) -> None:
    """``option``, also accepted as its deprecated spelling ``old``."""
    parser.add_argument(
        option,
        old,
        action=_Renamed,
        old_spellings=(old,),
        help=f"{help}; {old} is its deprecated spelling",
        **kwargs,
    )


# --- the messages in the user's terms


def option_names(parser: argparse.ArgumentParser) -> dict[str, str]:
    """The parser's destinations (the library's parameter names) and their options' spelling."""
    return {
        action.dest: action.option_strings[0]
        for action in parser._actions
        if action.option_strings and action.option_strings[0].startswith("--")
    }


def in_option_terms(text: str, options: Mapping[str, str], parameter: str | None = None) -> str:
    """``text`` with the library's parameter names spelt as the ``options`` (``a_over_b`` →
    ``--a-over-b``, ``e0`` → ``--void-ratio0``): a name of several words everywhere, a one-word
    name (``h``, ``e0``) only as the ``parameter`` of the error it is about, so that words such
    as "test" or "law" stay words.  Quoted text (the values and paths the user gave, ``'…'``) is
    left as it is."""
    names = [name for name in options if "_" in name]
    if parameter in options and "_" not in parameter:
        names.append(parameter)
    if not names:
        return text
    pattern = re.compile(
        r"(?<![-\w/.])(" + "|".join(map(re.escape, sorted(names, key=len, reverse=True))) + r")"
        r"(?![\w/.])"
    )
    parts = re.split(r"('[^']*')", text)
    return "".join(
        part if i % 2 else pattern.sub(lambda m: options[m.group(1)], part)
        for i, part in enumerate(parts)
    )


# --- the text of an option's value


def split_petsc_options(argv: Sequence[str]) -> tuple[list[str], dict[str, str]]:
    """Take ``-hypoflow_NAME [VALUE]`` out of ``argv`` (before argparse, which would read
    ``-hypoflow_…`` as ``-h``): ``-hypoflow_snes_max_it 40`` → ``{"snes_max_it": "40"}``."""
    rest, options, _ = _petsc_tokens(argv)
    return rest, options


def petsc_option_warnings(argv: Sequence[str]) -> list[str]:
    """What is doubtful in the ``-hypoflow_*`` options of ``argv``, one sentence each: an option
    given twice (PETSc, like hypoflow, takes the last value), and one given without a value that
    PETSc reads as a value (a type, a count, a tolerance, a MUMPS control): PETSc then ignores it
    and keeps its default, without a word."""
    _, options, given = _petsc_tokens(argv)
    warnings = []
    for key, values in given.items():
        option = f"{PETSC_PREFIX}{key}"
        if len(values) > 1:
            shown = ", ".join(repr(v) if v else "(no value)" for v in values)
            warnings.append(
                f"PETSc option {option} is given {len(values)} times ({shown}): the "
                f"last, {options[key] or '(no value)'}, is used"
            )
        if options[key] == "" and _TAKES_A_VALUE.search(key):
            warnings.append(
                f"PETSc option {option} is given without a value: PETSc ignores it and keeps "
                "its default"
            )
    return warnings


#: the options PETSc reads as a value rather than as a flag: a type, a count or limit, a tolerance
#: or factor, a MUMPS control (flags: the monitors, views, converged_reason, …)
_TAKES_A_VALUE = re.compile(
    r"(_type|_it|_its|tol|_restart|_levels|_fill|_threshold|_damping|_maxstep|_max|_min"
    r"|_(?:icntl|cntl)_\d+|_side|_ordering)$"
)


def _petsc_tokens(argv: Sequence[str]) -> tuple[list[str], dict[str, str], dict[str, list[str]]]:
    """``(rest, options, given)``: the arguments but the PETSc options, each option's last value,
    and every value each was given, in order."""
    rest: list[str] = []
    given: dict[str, list[str]] = {}
    i = 0
    while i < len(argv):
        token = argv[i]
        if token.startswith(PETSC_PREFIX):
            value = ""
            following = argv[i + 1] if i + 1 < len(argv) else None
            if following is not None and (not following.startswith("-") or is_number(following)):
                value = following
                i += 1
            given.setdefault(token[len(PETSC_PREFIX) :], []).append(value)
        else:
            rest.append(token)
        i += 1
    return rest, {key: values[-1] for key, values in given.items()}, given


def is_number(text: str) -> bool:
    """Whether ``text`` reads as a number (a negative one is a value, not an option)."""
    try:
        float(text)
    except ValueError:
        return False
    return True


def _state(text: str) -> tuple[float, float, float, float]:
    parts = text.split(",")
    if len(parts) != 4:
        raise argparse.ArgumentTypeError(
            f"expected SIGMA11_KPA,SIGMA22_KPA,SIGMA12_KPA,VOID_RATIO (got {text!r})"
        )
    try:
        return tuple(float(p) for p in parts)  # type: ignore[return-value]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected four numbers (got {text!r})") from None


def _radius(text: str) -> float | None:
    if text.lower() == "none":
        return None
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number or 'none' (got {text!r})") from None


#: how the text of a case option is read when its type alone does not say
_CASE_ARGUMENT_TYPES: dict[str, Callable[[str], object]] = {"r_over_b": _radius}


def _items(text: str) -> list[str]:
    """``a,b,c`` as a list; an empty list or an empty item (``a,,b``, ``a,``) is refused."""
    items = [v.strip() for v in text.split(",")]
    if not text.strip() or any(not v for v in items):
        raise argparse.ArgumentTypeError(
            f"expected comma-separated values without blanks (got {text!r})"
        )
    return items


def _float_list(text: str) -> list[float]:
    try:
        return [float(v) for v in _items(text)]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated numbers (got {text!r})"
        ) from None


# --- options shared by several commands


def _law_options(parser: argparse.ArgumentParser, default: object = None) -> None:
    """--law and --material (docs/model.md §1, §10), the same rule in every command; ``default``
    SUPPRESS leaves an option not given out of the namespace."""
    packaged = ", ".join(f"{name} ({law})" for name, law in material_names().items())
    parser.add_argument(
        "--law",
        default=default,
        choices=tuple(LAWS),
        help="the constitutive law: khw95 (Kolymbas, Herle & von Wolffersdorff 1995, the "
        "paper's) or vw96 (von Wolffersdorff 1996 with Bauer's compression law) (default "
        f"{LAW_DEFAULT_TEXT})",
    )
    parser.add_argument(
        "--material",
        default=default,
        help=f"its parameter set: {packaged}, or a .toml file of the same form (default "
        f"{MATERIAL_DEFAULT_TEXT})",
    )


#: the case options ``hypoflow paper`` takes: the shape of each case's core
PAPER_CORE_OPTIONS = ("core_shape", "core_aspect", "core_angle_deg")


def _case_options(
    parser: argparse.ArgumentParser,
    skip: Sequence[str] = (),
    only: Sequence[str] | None = None,
    laws: bool = True,
) -> None:
    """The options of one case, one per field of :class:`~hypoflow.fe.case.CaseParameters` with a
    help text (``only`` those, if given), and --law/--material (unless ``laws`` is false).  An
    option not given is absent from the namespace: the class has the defaults, and a restart
    must tell given from default."""
    # the finite-element layer (dolfinx, 1.5 s) loads here, for the case commands only
    from hypoflow.fe.case import CaseParameters

    hints = typing.get_type_hints(CaseParameters)
    options = [item for item in dataclasses.fields(CaseParameters) if "help" in item.metadata]
    spelling = {item.name: item.metadata.get("option", _spelt(item.name)) for item in options}
    for item in options:
        if item.name not in skip and (only is None or item.name in only):
            _case_option(parser, item, hints[item.name], spelling)
    if laws:
        _law_options(parser, default=argparse.SUPPRESS)


def _spelt(name: str) -> str:
    return "--" + name.replace("_", "-")


def _case_option(
    parser: argparse.ArgumentParser,
    item: dataclasses.Field,
    hint: object,
    spelling: Mapping[str, str],
) -> None:
    """The option of one field, its help in the options' spelling."""
    kwargs: dict[str, object] = {}
    if "choices" in item.metadata:
        kwargs["choices"] = item.metadata["choices"]
    else:
        kwargs["type"] = _CASE_ARGUMENT_TYPES.get(item.name, _value_type(hint))
    default = item.metadata.get("default_text", item.default)
    if isinstance(default, float):
        default = f"{default:g}"
    parser.add_argument(
        spelling[item.name],
        dest=item.name,
        default=argparse.SUPPRESS,
        help=in_option_terms(f"{item.metadata['help']} (default {default})", spelling),
        **kwargs,
    )


def _value_type(hint: object) -> Callable[[str], object]:
    """``float`` for ``float`` and ``float | None`` (None is the default, not a value to type)."""
    if isinstance(hint, types.UnionType):
        (hint,) = (arg for arg in typing.get_args(hint) if arg is not type(None))
    return hint if hint in (float, int) else str  # type: ignore[return-value]


def _outputs(
    parser: argparse.ArgumentParser, out_help: str, json_help: str, required: bool = True
) -> None:
    """--out, --overwrite and --json."""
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


# --- the commands


def _steady_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--a-over-b", type=float, default=1.1, help="ellipse axis ratio a/b >= 1.001 (default 1.1)"
    )
    parser.add_argument(
        "--sigma33-kpa",
        type=float,
        default=-20.0,
        help="fixed out-of-plane stress, kPa, in [-100000, -0.01] (default -20)",
    )
    parser.add_argument(
        "--integrate-from",
        type=_state,
        metavar="S11,S22,S12,E",
        help="also integrate the homogeneous flow from this state (kPa, kPa, kPa, void "
        "ratio) and report its distance to the steady state",
    )
    parser.add_argument(
        "--strain",
        type=float,
        default=10.0,
        help=f"accumulated strain of that integration, in (0, {MAX_INTEGRATED_STRAIN:g}] "
        "(default 10)",
    )
    _law_options(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _solve_options(parser: argparse.ArgumentParser) -> None:
    _case_options(parser)
    _outputs(
        parser,
        "directory for fields, du.png and summary.json",
        "print one JSON object",
        required=False,
    )


def _run_options(parser: argparse.ArgumentParser) -> None:
    _case_options(parser)
    length = parser.add_mutually_exclusive_group(required=True)
    length.add_argument(
        "--steps",
        type=int,
        help="total number of steps, in [1, 10000000] (a restarted run continues up to it)",
    )
    length.add_argument(
        "--cycles",
        type=float,
        help="total number of loading cycles, in (0, 1000]; a cycle is one revolution of a "
        "boundary point, P/d steps for Eq. (8) (P the ellipse's perimeter), 2 pi b/d for the "
        "Kepler loading; the total number of steps is rounded up (a restarted run continues up "
        "to it)",
    )
    parser.add_argument(
        "--steady-tol",
        type=float,
        default=None,
        help="stop once the steadiness max|dsigma~/d~| is below this (> 0) (default: no such stop)",
    )
    parser.add_argument(
        "--frame",
        default=None,
        choices=("paper", "lagrangian", "core"),
        help="paper: Eq. (13) at fixed points; lagrangian: the mesh moves with the material; "
        "core: the mesh follows the cores, the state at its points (docs/model.md §13) (default "
        "paper, core for cores that are not discs or that translate, or the checkpoint's)",
    )
    parser.add_argument(
        "--checkpoint-every",
        type=int,
        default=None,
        help="checkpoint every K steps, >= 1 (default 10; after --restart the run's own, as "
        "--series-every and --steady-tol)",
    )
    parser.add_argument(
        "--series-every",
        type=int,
        default=None,
        metavar="K",
        help="a frame of the time series (state.bp, displacement.bp) every K steps, >= 1, and at "
        "the last step (default 1; with --cycles, 100 frames a cycle)",
    )
    _restart_options(parser)
    _outputs(parser, "result directory", "print one JSON object at the end (no progress bar)")


def _restart_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--restart",
        type=Path,
        default=None,
        help="continue from the newest checkpoint (or that of --restart-step) of this run "
        "directory (OUT or OUT.partial)",
    )
    parser.add_argument(
        "--track-points",
        type=int,
        default=None,
        metavar="N",
        help="follow N points of the major semi-axis, in [2, 10000], through each step's own "
        "field and through the first step's field frozen (trajectories.png, trajectories.json; "
        "paper frame, not with --restart)",
    )
    parser.add_argument(
        "--restart-step",
        type=int,
        default=None,
        metavar="N",
        help="with --restart: continue from the checkpoint of step N instead of the newest "
        "(e.g. when the newest is damaged)",
    )


def _paper_options(parser: argparse.ArgumentParser) -> None:
    # the default internal length is the case's (the finite-element layer loads for paper only)
    from hypoflow.fe.case import DEFAULT_L_OVER_B

    _add_renamed(
        parser,
        "--medium",
        "--media",
        dest="media",
        type=_items,
        default=["hypoplastic", "viscous"],
        metavar="MEDIUM[,MEDIUM]",
        help="the media, comma-separated, among hypoplastic, viscous, polar (default "
        "hypoplastic,viscous)",
    )
    parser.add_argument(
        "--l-over-b",
        type=_float_list,
        default=[DEFAULT_L_OVER_B, 0.0],
        help="comma-separated internal lengths l/b of the hypoplastic medium, each in [0, 1); "
        f"0: the paper's local law (default {DEFAULT_L_OVER_B:g},0)",
    )
    parser.add_argument(
        "--h",
        type=float,
        default=0.1,
        help="bulk element size / b, in (0, 0.3] (case C leaves a gap of 0.6 b) (default 0.1)",
    )
    parser.add_argument(
        "--points",
        type=int,
        default=41,
        help="points on the major semi-axis, in [2, 10000] (default 41)",
    )
    _case_options(parser, only=PAPER_CORE_OPTIONS, laws=False)
    # the cases are one centred core each: a file of cores or a mesh is refused in one line
    for name in ("--cores", "--mesh"):
        parser.add_argument(name, default=None, help=argparse.SUPPRESS)
    _law_options(parser)
    _outputs(parser, "result directory", "print the table as JSON (no progress bar)")


def _sweep_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--a-over-b", type=_float_list, required=True, help="comma-separated a/b values"
    )
    parser.add_argument(
        "--r-over-b", type=_float_list, required=True, help="comma-separated r/b values"
    )
    _case_options(parser, skip=("a_over_b", "r_over_b"))
    parser.add_argument(
        "--ranks-per-case",
        type=int,
        default=1,
        help="ranks of each group, a divisor of the number of ranks (default 1)",
    )
    _outputs(parser, "result directory", "print the rows as JSON")


def _element_options(parser: argparse.ArgumentParser) -> None:
    """The element test (docs/element_tests.md); its start σ = sigma33 I, e = void_ratio0 is the
    case's isotropic start, under the same names."""
    _law_options(parser)
    parser.add_argument("--test", required=True, choices=TESTS, help="the element test")
    _add_renamed(
        parser,
        "--void-ratio0",
        "--e0",
        dest="e0",
        type=float,
        required=True,
        metavar="VOID_RATIO0",
        help="initial void ratio, inside the law's domain at the initial stress (vw96: between "
        "e_d and e_i)",
    )
    _add_renamed(
        parser,
        "--sigma33-kpa",
        "--sigma0-kpa",
        dest="sigma0_kpa",
        type=float,
        default=-100.0,
        metavar="SIGMA33_KPA",
        help="the initial isotropic stress sigma0 = sigma11 = sigma22 = sigma33, kPa, in "
        f"[{SIGMA0_KPA_RANGE[0]:g}, {SIGMA0_KPA_RANGE[1]:g}] (compression negative; default -100)",
    )
    _element_path_options(parser)
    _element_intergranular_options(parser)
    parser.add_argument(
        "--tol",
        type=float,
        default=1e-6,
        help=f"integration tolerance (rtol; atol scaled per component), in [{TOL_MIN:g}, "
        f"{TOL_MAX:g}] (default 1e-6)",
    )
    parser.add_argument(
        "--samples",
        type=int,
        default=None,
        help=f"rows of the table, evenly spaced along the path of the controlled strain, in [2, "
        f"{MAX_SAMPLES}] (default {DEFAULT_SAMPLES}, or {SAMPLES_PER_CYCLE} per cycle and one "
        "for a cyclic test)",
    )
    _outputs(
        parser,
        "directory for element.csv, element.json and the four plots",
        "print the summary and the table as one JSON document",
        required=False,
    )


def _element_path_options(parser: argparse.ArgumentParser) -> None:
    maxima = ", ".join(f"{test} {value:g}" for test, value in MAX_STRAIN.items())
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


def _element_intergranular_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--intergranular",
        action="store_true",
        help="add the intergranular strain of Niemunis & Herle (1997), with the constants of the "
        "material's [intergranular] table (packaged: karlsruhe, toyoura, hochstetten); element "
        "tests only",
    )
    parser.add_argument(
        "--h0",
        choices=H0,
        default=None,
        help="the initial intergranular strain (with --intergranular): zero (stiffness m_R L in "
        "every direction; the default), loading (fully mobilised along the first leg's "
        "stretching: the law's own response at the start), isotropic (fully mobilised along -I: "
        "after isotropic consolidation)",
    )


_ELEMENT_DESCRIPTION = (
    "One homogeneous material point loaded from the isotropic state sigma0 I (sigma0 = "
    "--sigma33-kpa) with void ratio --void-ratio0 under mixed strain/stress control "
    "(docs/element_tests.md): oedometer (eps11 to -STRAIN, eps22 = eps33 = 0), triaxial "
    "(drained compression, sigma22 = sigma33 = sigma0, eps11 to -STRAIN), isotropic (eps11 = "
    "eps22 = eps33 = -STRAIN/3, volumetric strain -STRAIN), isochoric-shear (constant-volume "
    "simple shear to gamma = STRAIN). With --cycles N --amplitude X the controlled strain "
    "cycles N times about the start (0, X, -X, ..., X, -X, 0). --intergranular adds the "
    "intergranular strain of Niemunis & Herle (1997) (element tests only). The law and its "
    "material are chosen as in every command: the material's law, khw95 (lavrikov2002) "
    "without --material; the sands with limit void ratios and intergranular constants are "
    "vw96's (--material karlsruhe, toyoura or hochstetten). Prints the final state, or the "
    "table with --json; OUT gets element.csv, element.json and four plots (five for a cyclic "
    "test). A path stops with an error where it leaves the law's domain or where p passes "
    "{p_max:g} kPa."
)


def build_parser() -> CommandParser:
    """The ``hypoflow`` parser; each command's options are added when that command is parsed."""
    parser = CommandParser()
    parser.add_command(
        "steady",
        _steady_options,
        help="homogeneous steady state under the Kepler flow (docs/model.md §5)",
        description="Stress and void ratio that the homogeneous Kepler flow of the ellipse leaves "
        "unchanged (Newton on the steady equations), and whether the tangent is elliptic there.",
    )
    parser.add_command(
        "solve",
        _solve_options,
        help="one load step with the free rigid core: k, lead or lag, fields (docs/model.md §2-4)",
        description="One incremental load step of the medium around the free rigid core, from "
        "the steady state; prints the core's reduction coefficient k. The hypoplastic medium is "
        "the regularised one (its internal length: --l-over-b); --l-over-b 0 is the paper's "
        "local law. "
        "Extra arguments -hypoflow_* go to PETSc (e.g. -hypoflow_snes_monitor).",
    )
    parser.add_command(
        "run",
        _run_options,
        help="load steps of Eq. (13) for N steps or C loading cycles, or until steady: state, "
        "checkpoints, time series (docs/model.md §4)",
        description="Iterates the load step, promoting the state after each converged step, "
        "with checkpoints every K steps (the 10 newest kept) and a restart. The case's options "
        "and their defaults are those of 'solve' (the regularised hypoplastic medium); a restart "
        "continues the checkpoint's case and refuses a case option that differs from it. A run "
        "that stops (its state leaves the admissible range, Newton fails) or is interrupted "
        "keeps OUT.partial with its checkpoints, step log and summary. Extra arguments "
        "-hypoflow_* go to PETSc.",
    )
    parser.add_command(
        "paper",
        _paper_options,
        help="the study of docs/model.md §6: cases A, B, C per medium, material points over "
        "cycles, figures",
        description="Solves cases A, B, C for each medium, follows the points of the major "
        "semi-axis in the steady increment field over the paper's cycles (A: 3 and 15, B: 1, C: "
        "6), compares the loading conditions (8) and (1) for case A, and writes the table and "
        "the figures.",
    )
    parser.add_command(
        "sweep",
        _sweep_options,
        help="the map k(a/b, r/b): one load step per case, cases in parallel under mpirun",
        description="Solves one load step for every (a/b, r/b) and writes sweep.csv, sweep.json "
        "and a contour plot of k. Under mpirun the ranks split into groups of --ranks-per-case.",
    )
    parser.add_command(
        "element",
        _element_options,
        help="element tests of a law: oedometer, drained triaxial, isotropic, isochoric simple "
        "shear",
        description=_ELEMENT_DESCRIPTION.format(p_max=P_MAX_KPA),
    )
    return parser
