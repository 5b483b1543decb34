"""What a command may replace or remove where its results go (hypoflow.support.resultdir), and a run
that the user stops with Ctrl-C."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mpi4py import MPI

from hypoflow.support.errors import InputError
from hypoflow.support.resultdir import MARKER, ResultDirectory, is_result

from helpers.cli_run import assert_one_line_error, hypoflow, listing

VISCOUS = ["--medium", "viscous", "--h", "0.3"]
TOP = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_overwrite_replaces_the_earlier_result_only(tmp_path: Path) -> None:
    (tmp_path / "neighbour.txt").write_text("keep me\n")
    first = hypoflow("solve", *VISCOUS, "--out", "r", "--json", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    assert (
        is_result(tmp_path / "r")
        and json.loads((tmp_path / "r" / MARKER).read_text())["command"] == "solve"
    )
    before = listing(tmp_path)
    assert_one_line_error(
        hypoflow("solve", *VISCOUS, "--out", "r", cwd=tmp_path), "add --overwrite"
    )
    assert listing(tmp_path) == before
    again = hypoflow(
        "solve", *VISCOUS, "--d", "0.02", "--out", "r", "--overwrite", "--json", cwd=tmp_path
    )
    assert again.returncode == 0, again.stderr
    assert json.loads((tmp_path / "r" / "summary.json").read_text())["d"] == 0.02
    assert (tmp_path / "neighbour.txt").read_text() == "keep me\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["neighbour.txt", "r"]


@pytest.mark.slow
def test_overwrite_refuses_a_result_the_user_added_files_to(tmp_path: Path) -> None:
    """--overwrite replaces what hypoflow wrote, never a file someone put into the result since."""
    assert hypoflow("solve", *VISCOUS, "--out", "r", "--json", cwd=tmp_path).returncode == 0
    (tmp_path / "r" / "du.bp" / "my_notes.txt").write_text("mine\n")
    before = listing(tmp_path)
    line = assert_one_line_error(
        hypoflow("solve", *VISCOUS, "--out", "r", "--overwrite", cwd=tmp_path),
        "holds files hypoflow did not write",
    )
    assert "du.bp/my_notes.txt" in line
    assert listing(tmp_path) == before


def test_symbolic_link_is_refused(tmp_path: Path) -> None:
    assert hypoflow("solve", *VISCOUS, "--out", "r", "--json", cwd=tmp_path).returncode == 0
    (tmp_path / "link").symlink_to(tmp_path / "r")
    before = listing(tmp_path)
    assert_one_line_error(
        hypoflow("solve", *VISCOUS, "--out", "link", "--overwrite", cwd=tmp_path),
        "is a symbolic link",
    )
    assert listing(tmp_path) == before


def test_restart_into_the_same_result_needs_overwrite(tmp_path: Path) -> None:
    assert (
        hypoflow("run", *VISCOUS, "--steps", "1", "--out", "r", "--json", cwd=tmp_path).returncode
        == 0
    )
    before = listing(tmp_path)
    assert_one_line_error(
        hypoflow("run", "--steps", "2", "--restart", "r", "--out", "r", cwd=tmp_path),
        "add --overwrite",
    )
    assert listing(tmp_path) == before


def test_unused_petsc_option_is_named_on_success(tmp_path: Path) -> None:
    run = hypoflow("solve", *VISCOUS, "--json", "-hypoflow_snes_monitr", cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert run.stderr.splitlines() == [
        "hypoflow solve: warning: PETSc option -hypoflow_snes_monitr was not used "
        "by any solver (misspelt?)"
    ]
    json.loads(run.stdout)


def test_a_complete_result_named_partial_is_kept(tmp_path: Path) -> None:
    """A finished result under the name OUT.partial (a user's, or one whose rename was refused)
    is not debris: writing OUT does not remove it without --overwrite."""
    assert (
        hypoflow("solve", *VISCOUS, "--out", "keep.partial", "--json", cwd=tmp_path).returncode == 0
    )
    before = listing(tmp_path)
    assert_one_line_error(
        hypoflow("solve", *VISCOUS, "--out", "keep", cwd=tmp_path),
        "holds a complete hypoflow result that was not renamed",
    )
    assert listing(tmp_path) == before


@pytest.mark.slow
def test_a_partial_being_written_is_not_touched(tmp_path: Path) -> None:
    """Another command holds the lock of OUT.partial: a second command into OUT is refused."""
    from hypoflow.support.resultdir import _lock

    partial = tmp_path / "busy.partial"
    partial.mkdir()
    (partial / MARKER).write_text('{"command": "solve"}\n')
    fd = _lock(partial)
    try:
        before = listing(tmp_path)
        assert_one_line_error(
            hypoflow("solve", *VISCOUS, "--out", "busy", cwd=tmp_path),
            "is being written by another hypoflow command",
        )
        assert listing(tmp_path) == before
    finally:
        import os

        os.close(fd)
    assert hypoflow("solve", *VISCOUS, "--out", "busy", "--json", cwd=tmp_path).returncode == 0
    assert not (tmp_path / "busy" / ".hypoflow-lock").exists()


def test_messages_keep_the_users_words(tmp_path: Path) -> None:
    """Option names are translated (a_over_b -> --a-over-b), never inside a path the user typed."""
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "f").write_text("x\n")
    line = assert_one_line_error(
        hypoflow("solve", *VISCOUS, "--out", "out", cwd=tmp_path), "not a hypoflow result"
    )
    assert line.startswith("hypoflow solve: error: --out 'out' exists")


def test_a_checkpoint_case_edited_by_hand_is_one_line(tmp_path: Path) -> None:
    assert (
        hypoflow("run", *VISCOUS, "--steps", "1", "--out", "r", "--json", cwd=tmp_path).returncode
        == 0
    )
    manifest = tmp_path / "r" / "checkpoints" / "manifest.json"
    data = json.loads(manifest.read_text())
    data["parameters"]["case"]["bogus"] = 1
    manifest.write_text(json.dumps(data))
    assert_one_line_error(
        hypoflow("run", "--steps", "2", "--restart", "r", "--out", "s", cwd=tmp_path),
        "unknown keys: bogus",
    )


def test_empty_directory_is_used(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    assert hypoflow("solve", *VISCOUS, "--out", "empty", "--json", cwd=tmp_path).returncode == 0
    assert (tmp_path / "empty" / "summary.json").is_file()


def test_failed_run_keeps_its_checkpoints_until_told(tmp_path: Path) -> None:
    """d = 0.05 b puts the stress near the core into tension at step 1, a stop of the physics:
    OUT.partial keeps the step-0 checkpoint, no command to continue is offered (it would stop
    there again); running again into OUT is refused and says how to go on."""
    failed = hypoflow(
        "run", "--h", "0.2", "--d", "0.05", "--steps", "2", "--out", "run", cwd=tmp_path
    )
    last = failed.stderr.splitlines()[-1]
    assert failed.returncode == 2 and "so none is offered" in last and "continue with" not in last
    assert json.loads((tmp_path / "run.partial" / "summary.json").read_text())["resumable"] is False
    before = listing(tmp_path)
    line = assert_one_line_error(
        hypoflow("run", "--h", "0.2", "--steps", "2", "--out", "run", cwd=tmp_path), "--overwrite"
    )
    assert "run.partial" in line and "physics stopped" in line
    assert listing(tmp_path) == before


@pytest.mark.parametrize("where", ["checkout", "cwd", "home"])
def test_directories_that_contain_what_matters_are_refused(
    where: str, tmp_path: Path, monkeypatch
) -> None:
    monkeypatch.chdir(tmp_path)
    target = {"checkout": TOP, "cwd": tmp_path.parent, "home": Path.home()}[where]
    with pytest.raises(InputError, match="would contain"):
        ResultDirectory(target, MPI.COMM_WORLD, command="solve", overwrite=True).check()
    ResultDirectory(tmp_path / "fine", MPI.COMM_WORLD, command="solve").check()


@pytest.mark.slow
def test_ctrl_c_stops_a_run_cleanly_and_it_restarts(tmp_path: Path) -> None:
    """SIGINT during a run: exit 130, one line with the restart command, the step log and the
    checkpoints kept in OUT.partial; the restart finishes the run."""
    command = [
        sys.executable,
        "-m",
        "hypoflow",
        "run",
        "--h",
        "0.25",
        "--steps",
        "200",
        "--checkpoint-every",
        "1",
        "--out",
        "run",
    ]
    process = subprocess.Popen(
        command, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    checkpoint = tmp_path / "run.partial" / "checkpoints" / "step_000002"
    deadline = time.monotonic() + 120
    while not checkpoint.is_dir() and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.1)
    assert checkpoint.is_dir(), "the run did not reach step 2"
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr[-2000:]
    last = stderr.splitlines()[-1]
    assert (
        last.startswith("hypoflow run: interrupted (SIGINT) after step ") and "--restart" in last
    ), stderr[-2000:]
    assert "Traceback" not in stderr
    partial = tmp_path / "run.partial"
    steps_logged = len((partial / "steps.csv").read_text().splitlines()) - 1
    manifest = json.loads((partial / "checkpoints" / "manifest.json").read_text())
    assert steps_logged >= 2 and manifest["checkpoints"][-1] >= 2
    done = hypoflow(
        "run",
        "--steps",
        str(steps_logged + 1),
        "--restart",
        "run.partial",
        "--out",
        "run",
        "--json",
        cwd=tmp_path,
    )
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["steps"] == steps_logged + 1
    assert not partial.exists() and is_result(tmp_path / "run")
