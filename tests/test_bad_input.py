"""Bad input, across the subcommands: exit status 2, one line on stderr that names the option, no
traceback, nothing on stdout, and the output area exactly as it was (listed before and after).

The area holds what a user's results directory holds: a folder of their own files, a file, an
earlier hypoflow result and a failed run's ``OUT.partial`` with its checkpoints.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hypoflow.support.resultdir import MARKER

from helpers.cli_run import assert_one_line_error, error_lines, hypoflow, listing

OUT_REQUIRED = {"run", "paper", "sweep"}

BAD_INPUT = [
    # steady
    (["steady", "--a-over-b", "0.9"], "--a-over-b"),
    (["steady", "--a-over-b", "1"], "--a-over-b must be in [1.001"),
    (["steady", "--a-over-b", "1.00001"], "--a-over-b must be in [1.001"),
    (["steady", "--a-over-b", "nan"], "--a-over-b"),
    (["steady", "--a-over-b", "x"], "--a-over-b"),
    (["steady", "--sigma33-kpa", "5"], "--sigma33-kpa"),
    (["steady", "--sigma33-kpa", "-1e300"], "--sigma33-kpa must be in [-100000, -0.01]"),
    (["steady", "--integrate-from", "30,16,4,0.6"], "--integrate-from: stress trace"),
    (
        ["steady", "--integrate-from", "-20,-20,0,0.95"],
        "--integrate-from: void ratio 0.95 is too loose",
    ),
    (["steady", "--integrate-from", "-20,-20,0,-0.1"], "--integrate-from: void ratio must be > 0"),
    (["steady", "--integrate-from", "1,2"], "--integrate-from"),
    (["steady", "--strain", "0", "--integrate-from", "-20,-20,0,0.7"], "--strain"),
    (["steady", "-hypoflow_snes_monitor"], "PETSc options"),
    # solve
    (["solve", "--a-over-b", "0.9"], "--a-over-b"),
    (["solve", "--r-over-b", "1"], "--r-over-b"),
    (["solve", "--h", "0"], "--h must"),
    (["solve", "--h", "0.001"], "--max-cells"),
    (["solve", "--h-core", "0.2"], "--h-core"),
    (["solve", "--d", "0"], "--d must"),
    (["solve", "--d", "1e308"], "--d must be in (0, 1]"),
    (["solve", "--delta-over-d", "1e300"], "--delta-over-d"),
    (["solve", "--sigma33-kpa", "-1e300"], "--sigma33-kpa"),
    (["solve", "--medium", "sand"], "--medium"),
    (["solve", "--l-over-b", "1.5"], "--l-over-b"),
    (
        ["solve", "--medium", "viscous", "--l-over-b", "0.1"],
        "--l-over-b applies to the hypoplastic medium",
    ),
    (["solve", "--newton-rtol", "0"], "--newton-rtol and --newton-atol"),
    (["solve", "--max-cells", "0"], "--max-cells"),
    (["solve", "-hypoflow_snes_type", "bogus"], "-hypoflow_snes_type bogus"),
    (["solve", "-hypoflow_snes_max_it", "abc"], "-hypoflow_snes_max_it abc"),
    (["solve", "-hypoflow_pc_type", "nope"], "-hypoflow_pc_type nope"),
    (["solve", "-snes_monitor"], "unrecognized arguments"),
    (["solve", "--out", "mydata"], "--out 'mydata' exists and is not a hypoflow result"),
    (
        ["solve", "--out", "mydata", "--overwrite"],
        "--out 'mydata' exists and is not a hypoflow result",
    ),
    (["solve", "--out", "afile.txt"], "is a file, not a directory"),
    (["solve", "--out", "afile.txt/x"], "is a file, not a directory"),
    (["solve", "--out", "earlier"], "add --overwrite"),
    (["solve", "--out", "mydata/.."], "--out must name a result directory"),
    (["solve", "--out", "."], "--out must name a result directory"),
    (["solve", "--out", "/proc/hypoflow"], "--out '/proc/hypoflow': cannot write"),
    # run
    (["run", "--steps", "0"], "--steps must"),
    (["run", "--steps", "x"], "--steps"),
    (["run", "--steps", "2", "--a-over-b", "1"], "--a-over-b must be in [1.001"),
    (["run", "--steps", "2", "--frame", "eulerian"], "frame must"),
    (["run", "--steps", "2", "--checkpoint-every", "0"], "--checkpoint-every"),
    (["run", "--steps", "2", "--steady-tol", "-1"], "--steady-tol"),
    (["run", "--steps", "2", "--restart", "nowhere"], "restart: no checkpoint"),
    (["run", "--steps", "2", "--out", "unfinished"], "--restart"),
    (["run", "--steps", "2", "--out", "earlier"], "add --overwrite"),
    # paper
    (["paper", "--media", ""], "argument --media: expected comma-separated values without blanks"),
    (
        ["paper", "--media", "viscous,"],
        "argument --media: expected comma-separated values without blanks",
    ),
    (["sweep", "--a-over-b", "1.1,,1.2", "--r-over-b", "0.2"], "argument --a-over-b"),
    (["paper", "--media", "sand"], "--media must be among"),
    (["paper", "--media", "viscous,viscous"], "--media lists a medium twice"),
    (["paper", "--l-over-b", "0.05,0.05"], "--l-over-b lists a value twice"),
    (["paper", "--l-over-b", "1.5"], "--l-over-b"),
    (["paper", "--h", "0.35"], "--h must"),  # case C's gap holds no two such elements
    (["paper", "--points", "1"], "--points"),
    (["paper", "--points", "100000000"], "--points must be in [2, 10000]"),
    # sweep
    (["sweep", "--a-over-b", "1.1,1.1", "--r-over-b", "0.2"], "--a-over-b lists a value twice"),
    (["sweep", "--a-over-b", "1.1", "--r-over-b", "0.2", "--h", "0"], "--h must"),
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
    (
        ["steady", "--law", "vw96", "--material", "lavrikov2002"],
        "--material 'lavrikov2002' is for law khw95",
    ),
    (["steady", "--material", "missing.toml"], "--material file 'missing.toml' does not exist"),
    (["steady", "--material", "afile.txt"], "--material must be one of"),
    (["solve", "--material", "nosuch"], "--material must be one of"),
    (["solve", "--law", "vw96", "--initial", "paper"], "--initial 'paper' is Eq. (14)"),
    (["solve", "--law", "vw96", "--initial", "isotropic"], "--void-ratio0 is required"),
    (
        ["solve", "--law", "vw96", "--initial", "isotropic", "--void-ratio0", "0.3"],
        "--void-ratio0 must be in (e_d, e_i)",
    ),
    (["solve", "--initial", "isotropic", "--void-ratio0", "0"], "--void-ratio0 must be > 0"),
    (["solve", "--void-ratio0", "0.7"], "--void-ratio0 applies to initial 'isotropic' only"),
    (["solve", "--medium", "viscous", "--law", "vw96"], "--law"),
    (
        ["run", "--steps", "1", "--law", "vw96", "--initial", "isotropic", "--void-ratio0", "0.99"],
        "--void-ratio0 must be in",
    ),
    (
        ["paper", "--law", "vw96", "--material", "lavrikov2002"],
        "--material 'lavrikov2002' is for law khw95",
    ),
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
        "--material file",
    ),
    # the command itself
    ([], "COMMAND"),
    (["unknown"], "invalid choice"),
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
    assert_one_line_error(hypoflow(*args, cwd=area, timeout=120), name)
    assert listing(area) == before


def test_json_error_is_not_on_stdout(area: Path) -> None:
    """With --json a refusal still prints nothing on stdout: stdout is for the one document."""
    assert_one_line_error(
        hypoflow("solve", "--h", "0", "--json", cwd=area, timeout=120), "--h must"
    )


def test_at_least_thirty_probes() -> None:
    assert len(BAD_INPUT) >= 30 and len({tuple(a) for a, _ in BAD_INPUT}) == len(BAD_INPUT)


# Under mpirun an error on rank 0 alone used to leave rank 1 in a barrier: each of these must end,
# on every rank, with hypoflow's one line (mpirun adds its own banner about the exit status).
MPI_BAD_INPUT = [
    (
        ["solve", "--medium", "viscous", "--h", "0.3", "--out", "afile.txt"],
        "is a file, not a directory",
    ),
    (["solve", "--medium", "viscous", "--h", "0.3", "--out", "mydata"], "not a hypoflow result"),
    (
        ["run", "--medium", "viscous", "--h", "0.3", "--steps", "1", "--out", "afile.txt"],
        "is a file",
    ),
    (["run", "--h", "0.3", "--steps", "1", "--out", "unfinished"], "--restart"),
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
        "is a file",
    ),
    (["paper", "--media", "viscous", "--h", "0.3", "--out", "earlier"], "add --overwrite"),
    (["solve", "--h", "0.3", "-hypoflow_snes_type", "bogus"], "-hypoflow_snes_type bogus"),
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
