"""Bad input, across the subcommands: exit status 2, one line on stderr that names the option (the
wording is the command's own), no traceback, nothing on stdout, and the output area exactly as it
was (listed before and after).

The area holds what a user's results directory holds: a folder of their own files, a file, an
earlier hypoflow result and a failed run's ``OUT.partial`` with its checkpoints.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from hypoflow.support.resultdir import MARKER

from helpers.cli_run import assert_one_line_error, error_lines, hypoflow, listing

OUT_REQUIRED = {"run", "paper", "sweep"}

#: the PETSc options' prefix, which a refusal of them names
PETSC = "-hypoflow_"

#: an element test that the law of its material takes (vw96, the sand with limit void ratios)
ELEMENT = ["element", "--material", "karlsruhe", "--test", "triaxial", "--strain", "0.2"]

BAD_INPUT = [
    # steady
    (["steady", "--a-over-b", "0.9"], "--a-over-b"),
    (["steady", "--a-over-b", "1"], "--a-over-b"),
    (["steady", "--a-over-b", "1.00001"], "--a-over-b"),
    (["steady", "--a-over-b", "nan"], "--a-over-b"),
    (["steady", "--a-over-b", "x"], "--a-over-b"),
    (["steady", "--sigma33-kpa", "5"], "--sigma33-kpa"),
    (["steady", "--sigma33-kpa", "-1e300"], "--sigma33-kpa"),
    (["steady", "--integrate-from", "30,16,4,0.6"], "--integrate-from"),
    (["steady", "--integrate-from", "-20,-20,0,0.95"], "--integrate-from"),
    (["steady", "--integrate-from", "-20,-20,0,-0.1"], "--integrate-from"),
    (["steady", "--integrate-from", "1,2"], "--integrate-from"),
    (["steady", "--strain", "0", "--integrate-from", "-20,-20,0,0.7"], "--strain"),
    (["steady", "-hypoflow_snes_monitor"], PETSC),
    # solve
    (["solve", "--a-over-b", "0.9"], "--a-over-b"),
    (["solve", "--r-over-b", "1"], "--r-over-b"),
    (["solve", "--h", "0"], "--h"),
    (["solve", "--h", "0.001"], "--max-cells"),
    (["solve", "--h-core", "0.2"], "--h-core"),
    (["solve", "--d", "0"], "--d"),
    (["solve", "--d", "1e308"], "--d"),
    (["solve", "--delta-over-d", "1e300"], "--delta-over-d"),
    (["solve", "--sigma33-kpa", "-1e300"], "--sigma33-kpa"),
    (["solve", "--medium", "sand"], "--medium"),
    (["solve", "--l-over-b", "1.5"], "--l-over-b"),
    (["solve", "--medium", "viscous", "--l-over-b", "0.1"], "--l-over-b"),
    (["solve", "--newton-rtol", "0"], "--newton-rtol"),
    (["solve", "--max-cells", "0"], "--max-cells"),
    (["solve", "-hypoflow_snes_type", "bogus"], "-hypoflow_snes_type"),
    (["solve", "-hypoflow_snes_max_it", "abc"], "-hypoflow_snes_max_it"),
    (["solve", "-hypoflow_pc_type", "nope"], "-hypoflow_pc_type"),
    (["solve", "-snes_monitor"], "-snes_monitor"),
    (["solve", "--out", "mydata"], "--out"),
    (["solve", "--out", "mydata", "--overwrite"], "--out"),
    (["solve", "--out", "afile.txt"], "--out"),
    (["solve", "--out", "afile.txt/x"], "--out"),
    (["solve", "--out", "earlier"], "--out"),
    (["solve", "--out", "mydata/.."], "--out"),
    (["solve", "--out", "."], "--out"),
    (["solve", "--out", "/proc/hypoflow"], "--out"),
    # run
    (["run", "--steps", "0"], "--steps"),
    (["run", "--steps", "x"], "--steps"),
    (["run", "--steps", "2", "--a-over-b", "1"], "--a-over-b"),
    (["run", "--steps", "2", "--frame", "eulerian"], "--frame"),
    (["run", "--steps", "2", "--checkpoint-every", "0"], "--checkpoint-every"),
    (["run", "--steps", "2", "--steady-tol", "-1"], "--steady-tol"),
    (["run", "--steps", "2", "--restart", "nowhere"], "restart"),
    (["run", "--steps", "2", "--out", "unfinished"], "--out"),
    (["run", "--steps", "2", "--out", "earlier"], "--out"),
    # paper
    (["paper", "--medium", ""], "--medium"),
    (["paper", "--medium", "viscous,"], "--medium"),
    (["paper", "--medium", "sand"], "--medium"),
    (["paper", "--medium", "viscous,viscous"], "--medium"),
    (["paper", "--l-over-b", "0.05,0.05"], "--l-over-b"),
    (["paper", "--l-over-b", "1.5"], "--l-over-b"),
    (["paper", "--h", "0.35"], "--h"),  # case C's gap holds no two such elements
    (["paper", "--points", "1"], "--points"),
    (["paper", "--points", "100000000"], "--points"),
    # sweep
    (["sweep", "--a-over-b", "1.1,,1.2", "--r-over-b", "0.2"], "--a-over-b"),
    (["sweep", "--a-over-b", "1.1,1.1", "--r-over-b", "0.2"], "--a-over-b"),
    (["sweep", "--a-over-b", "1.1", "--r-over-b", "0.2", "--h", "0"], "--h"),
    (["sweep", "--a-over-b", "1.1", "--r-over-b", "0.2,0.95"], "r/b = 0.95"),
    (["sweep", "--a-over-b", "x", "--r-over-b", "0.2"], "--a-over-b"),
    (
        ["sweep", "--a-over-b", "1.1", "--r-over-b", "0.2", "--ranks-per-case", "3"],
        "--ranks-per-case",
    ),
    (
        ["sweep", "--a-over-b", "1.1", "--r-over-b", "0.2", "-hypoflow_ksp_type", "nokrylov"],
        "-hypoflow_ksp_type",
    ),
    # the law and its material (docs/model.md §10)
    (["steady", "--law", "mohr"], "--law"),
    (["steady", "--law", "vw96", "--material", "lavrikov2002"], "--material"),
    (["steady", "--material", "missing.toml"], "--material"),
    (["steady", "--material", "afile.txt"], "--material"),
    (["solve", "--material", "nosuch"], "--material"),
    (["solve", "--law", "vw96", "--initial", "paper"], "--initial"),
    (["solve", "--law", "vw96", "--initial", "isotropic"], "--void-ratio0"),
    (["solve", "--law", "vw96", "--initial", "isotropic", "--void-ratio0", "0.3"], "--void-ratio0"),
    (["solve", "--initial", "isotropic", "--void-ratio0", "0"], "--void-ratio0"),
    (["solve", "--void-ratio0", "0.7"], "--void-ratio0"),
    (["solve", "--medium", "viscous", "--law", "vw96"], "--law"),
    (
        ["run", "--steps", "1", "--law", "vw96", "--initial", "isotropic", "--void-ratio0", "0.99"],
        "--void-ratio0",
    ),
    (["paper", "--law", "vw96", "--material", "lavrikov2002"], "--material"),
    (
        [
            "sweep",
            "--a-over-b",
            "1.1",
            "--r-over-b",
            "0.2",
            "--law",
            "vw96",
            "--material",
            "toyoura.toml",
        ],
        "--material",
    ),
    # element: the start under the case's names
    (ELEMENT + ["--void-ratio0", "0.45"], "--void-ratio0"),
    (ELEMENT + ["--void-ratio0", "0.6", "--sigma33-kpa", "100"], "--sigma33-kpa"),
    # the command itself
    ([], "COMMAND"),
    (["unknown"], "unknown"),
]


@pytest.fixture
def area(tmp_path: Path) -> Path:
    """A user's results folder: their own files, an earlier result, a failed run's checkpoints."""
    area = tmp_path / "area"
    (area / "mydata").mkdir(parents=True)
    (area / "mydata" / "thesis.txt").write_text("two years of work\n")
    (area / "afile.txt").write_text("notes\n")
    (area / "earlier").mkdir()
    (area / "earlier" / MARKER).write_text('{"command": "solve"}\n')
    (area / "earlier" / "summary.json").write_text("{}\n")
    checkpoints = area / "unfinished.partial" / "checkpoints"
    checkpoints.mkdir(parents=True)
    (area / "unfinished.partial" / MARKER).write_text('{"command": "run"}\n')
    (checkpoints / "manifest.json").write_text(json.dumps({"checkpoints": [0]}))
    return area


@pytest.mark.parametrize(
    ("args", "name"), BAD_INPUT, ids=[" ".join(a) or "(none)" for a, _ in BAD_INPUT]
)
def test_bad_input(args: list[str], name: str, area: Path) -> None:
    if args and args[0] in OUT_REQUIRED and "--out" not in args:
        args = [*args, "--out", "new"]
    before = listing(area)
    names_the_option(assert_one_line_error(hypoflow(*args, cwd=area, timeout=120), name), name)
    assert listing(area) == before


def names_the_option(line: str, name: str) -> None:
    """``name`` in ``line`` as a whole option (``--h``, not the start of ``--h-core``)."""
    assert re.search(re.escape(name) + r"(?![\w-])", line), line


def test_json_error_is_not_on_stdout(area: Path) -> None:
    """With --json a refusal still prints nothing on stdout: stdout is for the one document."""
    assert_one_line_error(hypoflow("solve", "--h", "0", "--json", cwd=area, timeout=120), "--h")


def test_at_least_thirty_probes() -> None:
    assert len(BAD_INPUT) >= 30 and len({tuple(a) for a, _ in BAD_INPUT}) == len(BAD_INPUT)


# Under mpirun an error on rank 0 alone used to leave rank 1 in a barrier: each of these must end,
# on every rank, with hypoflow's one line (mpirun adds its own banner about the exit status).
MPI_BAD_INPUT = [
    (
        ["solve", "--medium", "viscous", "--h", "0.3", "--out", "afile.txt"],
        "--out",
    ),
    (["solve", "--medium", "viscous", "--h", "0.3", "--out", "mydata"], "--out"),
    (
        ["run", "--medium", "viscous", "--h", "0.3", "--steps", "1", "--out", "afile.txt"],
        "--out",
    ),
    (["run", "--h", "0.3", "--steps", "1", "--out", "unfinished"], "--out"),
    (
        [
            "sweep",
            "--a-over-b",
            "1.1",
            "--r-over-b",
            "0.2",
            "--medium",
            "viscous",
            "--h",
            "0.3",
            "--out",
            "afile.txt",
        ],
        "--out",
    ),
    (["paper", "--medium", "viscous", "--h", "0.3", "--out", "earlier"], "--out"),
    (["solve", "--h", "0.3", "-hypoflow_snes_type", "bogus"], "-hypoflow_snes_type"),
]


@pytest.mark.mpi
@pytest.mark.parametrize(
    ("args", "name"), MPI_BAD_INPUT, ids=[" ".join(a[:1] + a[-2:]) for a, _ in MPI_BAD_INPUT]
)
def test_bad_input_under_mpirun_ends(args: list[str], name: str, area: Path) -> None:
    before = listing(area)
    run = hypoflow(*args, cwd=area, mpi=2, timeout=120)
    assert run.returncode != 0
    lines = error_lines(run)
    assert len(lines) == 1 and name in lines[0], run.stderr[-2000:]
    assert "Traceback" not in run.stderr
    assert listing(area) == before
