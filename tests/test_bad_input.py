"""Bad input, across the subcommands: exit status 2, one line on stderr that names the option (the
wording is the command's own), no traceback, nothing on stdout, and the output area exactly as it
was (listed before and after).

The area holds what a user's results directory holds: a folder of their own files, a file, an
earlier hypoflow result and a failed run's ``OUT.partial`` with its checkpoints.
"""

from __future__ import annotations

import errno
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from hypoflow.laws.materials import DEFAULT_MATERIAL, MATERIALS_DIR
from hypoflow.support.diskspace import is_no_space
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
    (["solve", "--medium", "polar", "--l-over-b", "0.1"], "--l-over-b"),
    (["solve", "--medium", "polar", "--d50-over-b", "0"], "--d50-over-b"),
    (["solve", "--medium", "polar", "--d50-over-b", "0.2"], "--d50-over-b"),
    (["solve", "--d50-over-b", "0.005"], "--d50-over-b"),
    (["solve", "--wall-rotation", "free"], "--wall-rotation"),
    (["solve", "--wall-rotation", "sticky", "--medium", "polar"], "--wall-rotation"),
    (["solve", "--coupling", "micropolar"], "--coupling"),
    (["solve", "--medium", "polar", "--solver", "iterative"], "--solver"),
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
    (["paper", "--medium", "polar,polar"], "--medium"),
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
    # a material's constants: each within its range, the KHW constants' coupling, the steady
    # state that every computation starts from (files of the area fixture)
    (["steady", "--material", "no_limit_state.toml"], "--material"),
    (["steady", "--material", "steep_back_stress.toml"], "--material"),
    (["solve", "--material", "no_steady_state.toml"], "--material"),
    (["steady", "--material", "soft_isotropic.toml"], "--material"),
    (["steady", "--material", "flat_sand.toml"], "--material"),
    (
        [
            "element",
            "--material",
            "jumpy_intergranular.toml",
            "--test",
            "triaxial",
            "--strain",
            "0.2",
            "--void-ratio0",
            "0.7",
            "--intergranular",
        ],
        "--material",
    ),
    # PETSc options that PETSc reads only when it sets a solver up
    (["solve", "-hypoflow_pc_fieldsplit_type", "bogus"], "-hypoflow_pc_fieldsplit_type"),
    (
        ["solve", "-hypoflow_pc_factor_mat_solver_type", "bogus"],
        "-hypoflow_pc_factor_mat_solver_type",
    ),
    (["solve", "-hypoflow_fieldsplit_0_pc_type", "nope"], "-hypoflow_fieldsplit_0_pc_type"),
    (["solve", "-hypoflow_mat_mumps_icntl_14", "abc"], "-hypoflow_mat_mumps_icntl_14"),
    # read well, but no solver can be set up with it: met in the solve, named all the same
    (["solve", "--h", "0.3", "-hypoflow_pc_type", "fieldsplit"], "-hypoflow_pc_type"),
    # sizes where the computation does not work: each refused naming itself, with its range
    (["solve", "--d", "1e-300"], "--d"),
    (["solve", "--delta-over-d", "1e-300"], "--delta-over-d"),
    (["solve", "--h-core", "1e-300"], "--h-core"),
    (["solve", "--h-core", "1e-300", "--max-cells", "4000000"], "--h-core"),
    (["solve", "--h-band", "0.0001", "--band-width", "0.01"], "--h-band"),
    (["steady", "--strain", "1e308", "--integrate-from", "-20,-20,0,0.7"], "--strain"),
    # element: the start under the case's names
    (ELEMENT + ["--void-ratio0", "0.45"], "--void-ratio0"),
    (ELEMENT + ["--void-ratio0", "0.6", "--sigma33-kpa", "100"], "--sigma33-kpa"),
    # the command itself
    ([], "COMMAND"),
    (["unknown"], "unknown"),
    # the cores' shape, several cores and the user's mesh (docs/model.md §13)
    (["solve", "--core-shape", "ellipse", "--core-aspect", "0.5"], "--core-aspect"),
    (["solve", "--core-shape", "ellipse", "--core-aspect", "30"], "--core-aspect"),
    (["solve", "--core-aspect", "2"], "--core-aspect"),
    (["solve", "--core-shape", "ellipse", "--core-angle", "400"], "--core-angle"),
    (["solve", "--cores", "missing.toml"], "--cores"),
    (["solve", "--cores", "afile.txt"], "--cores"),
    (["solve", "--cores", "outside.toml"], "--cores"),
    (["solve", "--cores", "overlapping.toml"], "--cores"),
    (["solve", "--cores", "no_radius.toml"], "--cores"),
    (["solve", "--cores", "two_cores.toml", "--r-over-b", "0.3"], "--r-over-b"),
    (["solve", "--mesh", "missing.msh"], "--mesh"),
    (["solve", "--mesh", "afile.txt"], "--mesh"),
    (["solve", "--mesh", "stadium.geo", "--h", "0.05"], "--h"),
    (["solve", "--mesh", "stadium.geo", "--loading", "kepler"], "--loading"),
    (["run", "--steps", "2", "--frame", "paper", "--core-shape", "ellipse"], "--frame"),
    (
        ["solve", "--core", "frictional", "--wall-friction-deg", "20", "--cores", "two_cores.toml"],
        "--cores",
    ),
    (["solve", "--core-motion", "spin"], "--core-motion"),
    (["paper", "--cores", "two_cores.toml"], "--cores"),
    (["paper", "--mesh", "stadium.geo"], "--mesh"),
    (["paper", "--core-shape", "ellipse", "--core-aspect", "30"], "--core-aspect"),
    (["sweep", "--a-over-b", "1.1", "--r-over-b", "0.2", "--core-angle", "400"], "--core-angle"),
]

#: files placing cores (hypoflow/fe/placement.py), each but the last wrong in one way
CORE_FILES = {
    "outside.toml": "[[core]]\ncentre = [1.0, 0.0]\nr_over_b = 0.15\n",
    "overlapping.toml": (
        "[[core]]\ncentre = [0.1, 0.0]\nr_over_b = 0.15\n"
        "[[core]]\ncentre = [-0.1, 0.0]\nr_over_b = 0.15\n"
    ),
    "no_radius.toml": "[[core]]\ncentre = [0.4, 0.0]\n",
    "two_cores.toml": (
        "[[core]]\ncentre = [0.45, 0.0]\nr_over_b = 0.15\naspect = 2.0\nangle_deg = 30.0\n"
        "[[core]]\ncentre = [-0.45, 0.0]\nr_over_b = 0.15\naspect = 2.0\nangle_deg = 30.0\n"
    ),
}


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
    for name, text in CORE_FILES.items():
        (area / name).write_text(text)
    shutil.copy(
        Path(__file__).parents[1] / "meshes" / "stadium_two_cores.geo", area / "stadium.geo"
    )
    for name, law, changes in BAD_MATERIALS:
        text = (MATERIALS_DIR / f"{DEFAULT_MATERIAL[law]}.toml").read_text()
        for line, value in changes.items():
            text, count = re.subn(rf"(?m)^{line} = .*$", f"{line} = {value}", text)
            assert count == 1, line
        (area / name).write_text(text)
    return area


#: materials a user may write, each wrong in one way: (file, law, {constant: value})
BAD_MATERIALS = [
    # without the terms in ||D|| the law is linear in D: no limit state, no steady state
    ("no_limit_state.toml", "khw95", {"C3": 0.0, "C4": 0.0, "C5": 0.0, "C6": 0.0}),
    # the back stress's exponent: (p/p0)^alpha overflows
    ("steep_back_stress.toml", "khw95", {"alpha": -1e6}),
    # each constant in range, but the steady equations cannot be solved
    ("no_steady_state.toml", "khw95", {"alpha": 0.0, "s0_mpa": -900.0}),
    # isotropic compression would soften: 3 C1 + C2 > -|C3 + C5|/sqrt(3)
    ("soft_isotropic.toml", "khw95", {"C1": -1.0, "C2": -1.0}),
    ("flat_sand.toml", "vw96", {"phi_c_deg": 1.0}),
    ("jumpy_intergranular.toml", "vw96", {"chi": 500.0}),
]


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


@pytest.mark.skipif(
    os.geteuid() != 0 or shutil.which("setpriv") is None, reason="needs root to become another"
)
def test_unwritable_out_is_refused_alike_for_any_user() -> None:
    """OUT in the proc filesystem: the same line, exit 2, for root (whom ``os.access`` lets write
    anywhere) and for an ordinary user; from a directory every user may enter."""
    args = ("solve", "--medium", "viscous", "--h", "0.3", "--out", "/proc/hypoflow")
    as_root = hypoflow(*args, cwd="/", timeout=120)
    as_user = subprocess.run(
        ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups", sys.executable]
        + ["-m", "hypoflow", *args],
        capture_output=True,
        text=True,
        cwd="/",
        timeout=120,
        env={**os.environ, "HOME": "/tmp"},
    )
    line = assert_one_line_error(as_root, "--out")
    assert assert_one_line_error(as_user, "--out") == line


@pytest.mark.slow
@pytest.mark.skipif(os.geteuid() != 0, reason="mounting a small tmpfs needs root")
def test_full_disk_stops_a_run_resumably(tmp_path: Path) -> None:
    """A run on a 2 MB device: one line naming the full device, exit 2, the last good checkpoint
    kept and the command that continues it; no abort from ADIOS2, nothing on stdout."""
    device = tmp_path / "small"
    device.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2m", "tmpfs", str(device)])
    if mounted.returncode != 0:
        pytest.skip("tmpfs cannot be mounted here")
    try:
        run = hypoflow("run", "--out", str(device / "x"), "--h", "0.2", "--steps", "20")
        assert run.returncode == 2, run.stderr[-3000:]
        assert "Traceback" not in run.stderr and "ADIOS2" not in run.stderr
        (line,) = error_lines(run)
        assert "no space left on device" in line and "continue with: hypoflow run --restart" in line
        assert run.stdout == ""
        manifest = json.loads((device / "x.partial" / "checkpoints" / "manifest.json").read_text())
        assert manifest["checkpoints"] and all(
            (device / "x.partial" / "checkpoints" / f"step_{n:06d}" / "log.json").is_file()
            for n in manifest["checkpoints"]
        )
    finally:
        subprocess.run(["umount", str(device)])


def test_adios2_full_disk_is_recognised() -> None:
    """The text of ADIOS2's exception on a full device, and the OS's errors."""
    adios2 = RuntimeError(
        "[ADIOS2 EXCEPTION] <Toolkit> <transport::file::FilePOSIX> <Write> : couldn't write to "
        "file x.bp/data.0 : errno = 28: No space left on device"
    )
    assert is_no_space(adios2) and is_no_space(OSError(errno.ENOSPC, "No space left on device"))
    assert not is_no_space(RuntimeError("errno = 2: No such file")) and not is_no_space(
        OSError(errno.EACCES, "Permission denied")
    )


def test_what_gmsh_prints_goes_to_stderr() -> None:
    """C code's printf during meshing goes to stderr: stdout is for the report or the document."""
    script = (
        "import ctypes, sys\n"
        "from hypoflow.fe.geometry import _stdout_to_stderr\n"
        "with _stdout_to_stderr():\n"
        "    ctypes.CDLL(None).printf(b'impossible\\n')\n"
        "    print('python too')\n"
        "print('after')\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout == "after\n"
    assert "impossible" in done.stderr and "python too" in done.stderr
