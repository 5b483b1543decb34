"""SIGINT and SIGTERM in every phase of a command (README "What each writes",
hypoflow.support.interrupt): exit 128 + the signal, one line on stderr, the files a restart needs
kept, and ``--restart`` with the same ``--steps`` completing the run.  SIGKILL alike: the step log
and the summary are written with each checkpoint.

The signal comes at a named phase, sent by the process to itself (``HYPOFLOW_SIGNAL_AT``), not
after a guessed time."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from hypoflow.support.resultdir import is_result

#: a short run: 3 steps of case A on a coarse mesh
RUN = ["run", "--h", "0.2", "--steps", "3", "--out", "run", "--json"]


def _hypoflow_at(phase: str, sig: str, *args: str, cwd: Path) -> subprocess.CompletedProcess:
    """``hypoflow ARGS`` that sends itself ``sig`` when it reaches ``phase``."""
    return subprocess.run(
        [sys.executable, "-m", "hypoflow", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=600,
        env={**os.environ, "HYPOFLOW_SIGNAL_AT": f"{phase}:{sig}"},
    )


def _status(sig: str) -> int:
    """The exit status of a command the signal ``sig`` stopped: 128 + its number (130, 143), or
    the negative number of a signal the process could not handle (SIGKILL)."""
    number = int(signal.Signals[sig])
    return -number if sig == "SIGKILL" else 128 + number


def _finish(tmp_path: Path) -> dict:
    """``--restart run.partial`` with the same ``--steps``: it completes the run into ``run``."""
    done = subprocess.run(
        [sys.executable, "-m", "hypoflow", *RUN, "--restart", "run.partial"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert not (tmp_path / "run.partial").exists() and is_result(tmp_path / "run")
    summary = json.loads(done.stdout)
    assert summary["steps"] == 3 and summary["stopped"] == "steps"
    for name in ("steps.csv", "steps.json", "summary.json", "void_ratio.png", "trace_sigma.png"):
        assert (tmp_path / "run" / name).is_file(), name
    return summary


@pytest.mark.parametrize(
    "phase, sig",
    [("setup", "SIGINT"), ("setup", "SIGTERM"), ("steady-state", "SIGINT")],
)
def test_a_signal_during_set_up_keeps_nothing(tmp_path, phase, sig) -> None:
    """Before the first checkpoint: one line, nothing kept, nothing from f2py or LSODA."""
    done = _hypoflow_at(phase, sig, *RUN, cwd=tmp_path)
    assert done.returncode == _status(sig), done.stderr[-2000:]
    assert done.stderr.splitlines() == [f"hypoflow run: interrupted ({sig})"], done.stderr
    assert done.stdout == ""
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
@pytest.mark.parametrize(
    "phase, sig, where",
    [
        ("step-2", "SIGTERM", "after step 2"),  # SIGINT mid-run: tests/test_resultdir.py
        ("final", "SIGINT", "while writing the final files"),
        ("final", "SIGTERM", "while writing the final files"),
        ("render", "SIGINT", "while writing the final files"),
    ],
)
def test_a_signal_in_a_run_keeps_what_restarts_it(tmp_path, phase, sig, where) -> None:
    """Mid-run, or after the last step while the final files are written: one line naming the
    signal, the phase and the command that continues or finishes the run; the checkpoints, step
    log and summary kept; that command (the same --steps) completes the run."""
    done = _hypoflow_at(phase, sig, *RUN, cwd=tmp_path)
    assert done.returncode == _status(sig), done.stderr[-2000:]
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith(f"hypoflow run: interrupted ({sig}) {where}; "), lines[0]
    verb = "continue" if phase.startswith("step") else "finish"
    assert f"{verb} with: hypoflow run --restart " in lines[0] and "--steps 3" in lines[0]
    partial = tmp_path / "run.partial"
    summary = json.loads((partial / "summary.json").read_text())
    assert summary == json.loads(done.stdout) and summary["stopped"] == "interrupted"
    steps = 2 if phase.startswith("step") else 3
    assert summary["steps"] == steps
    assert len((partial / "steps.csv").read_text().splitlines()) == 1 + steps
    manifest = json.loads((partial / "checkpoints" / "manifest.json").read_text())
    assert manifest["checkpoints"][-1] == steps
    assert not (tmp_path / "run").exists()
    _finish(tmp_path)


@pytest.mark.slow
def test_sigkill_after_the_last_step_loses_nothing(tmp_path) -> None:
    """SIGKILL while the final files are written: the step log and summary of the last
    checkpoint are there (``stopped: running``), and the restart with the same --steps finishes
    the run with the summary of the uninterrupted one."""
    done = _hypoflow_at("final", "SIGKILL", *RUN, cwd=tmp_path)
    assert done.returncode == _status("SIGKILL"), done.stderr[-2000:]
    partial = tmp_path / "run.partial"
    kept = json.loads((partial / "summary.json").read_text())
    assert kept["stopped"] == "running" and kept["steps"] == 3
    assert len((partial / "steps.csv").read_text().splitlines()) == 1 + 3
    finished = _finish(tmp_path)
    whole = subprocess.run(
        [sys.executable, "-m", "hypoflow", *RUN[:-3], "--out", "whole", "--json"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=600,
    )
    assert whole.returncode == 0, whole.stderr[-2000:]
    expected = json.loads(whole.stdout)
    for key in ("wall_s", "restarted_from"):
        finished.pop(key), expected.pop(key)
    assert finished == expected


@pytest.mark.slow
def test_a_signal_while_a_solve_renders(tmp_path) -> None:
    """``solve --out`` interrupted while it draws: one line, exit 130, no result published."""
    done = _hypoflow_at("render", "SIGINT", "solve", "--h", "0.2", "--out", "a", cwd=tmp_path)
    assert done.returncode == 130, done.stderr[-2000:]
    assert done.stderr.splitlines() == ["hypoflow solve: interrupted (SIGINT) while rendering"]
    assert list(tmp_path.iterdir()) == []
