"""Runs in loading cycles (`run --cycles`), the points followed through the evolving field
(`--track-points`), and what a run that stops says about where and why (docs/model.md §7)."""

from __future__ import annotations

import csv
import json
import math

import pytest
from test_checkpoint import series_steps

from helpers.cli_run import assert_one_line_error, hypoflow

COARSE = ["--h", "0.25"]  # case A, l/b = 0.05 (run's default), d = 0.01: 660.1 steps a cycle


def test_cycles_track_points_and_the_core_angle(tmp_path) -> None:
    run = hypoflow(
        "run",
        *COARSE,
        "--cycles",
        "0.01",
        "--track-points",
        "6",
        "--out",
        "run",
        "--json",
        cwd=tmp_path,
    )
    assert run.returncode == 0, run.stderr
    s = json.loads(run.stdout)
    assert s["steps"] == math.ceil(0.01 * s["steps_per_cycle"]) == 7 and s["stopped"] == "cycles"
    assert (
        s["travel_over_b"] == pytest.approx(7 * 0.01)
        and s["cycles_completed"] == 0
        and s["cycles"] == 0.01
    )
    assert s["sigma33_drift"] <= 1e-8  # plane stress at every point (docs/model.md §2)
    records = json.loads((tmp_path / "run" / "steps.json").read_text())
    boundary = 2 * math.pi * 7 / s["steps_per_cycle"]
    angles = s["core_angle_relative_deg"]
    assert angles["evolving"] == pytest.approx(
        math.degrees(sum(r["omega"] for r in records) - boundary), rel=1e-12
    )
    assert angles["frozen_first_step"] == pytest.approx(
        math.degrees(7 * records[0]["omega"] - boundary), rel=1e-12
    )
    points = json.loads((tmp_path / "run" / "trajectories.json").read_text())
    assert points["points"] == 6 and points["steps"] == 7
    # the tracers turned the core by the same ω as the step log, step by step or frozen
    assert points["evolving"]["core_angle_end_rad"] == pytest.approx(
        sum(r["omega"] for r in records), rel=1e-12
    )
    assert points["frozen_first_step"]["core_angle_end_rad"] == pytest.approx(
        7 * records[0]["omega"], rel=1e-12
    )
    moved = [
        abs(e[0] - f[0]) + abs(e[1] - f[1])
        for e, f in zip(points["evolving"]["end"], points["frozen_first_step"]["end"], strict=True)
    ]
    assert max(moved) > 1e-6  # the state evolved: the fields differ
    for name in ("trajectories.png", "core_angle.png", "steadiness.png"):
        assert (tmp_path / "run" / name).stat().st_size > 1000
    # with --cycles: 100 frames of the time series a cycle, i.e. every 6th step here, and the last
    assert series_steps(tmp_path / "run" / "state.bp") == [0.0, 6.0, 7.0]


@pytest.mark.slow
def test_series_every(tmp_path) -> None:
    """Frames every K steps and at the last; a restart from a checkpoint between frames adds none
    (the series is the uninterrupted run's)."""
    run = hypoflow(
        "run",
        *COARSE,
        "--steps",
        "5",
        "--series-every",
        "2",
        "--out",
        "run",
        "--json",
        cwd=tmp_path,
    )
    assert run.returncode == 0, run.stderr
    assert series_steps(tmp_path / "run" / "displacement.bp") == [0.0, 2.0, 4.0, 5.0]
    whole = hypoflow(
        "run",
        *COARSE,
        "--steps",
        "4",
        "--series-every",
        "3",
        "--checkpoint-every",
        "2",
        "--out",
        "whole",
        "--json",
        cwd=tmp_path,
    )
    assert whole.returncode == 0, whole.stderr
    again = hypoflow(
        "run",
        "--steps",
        "4",
        "--series-every",
        "3",
        "--restart",
        "whole",
        "--restart-step",
        "2",
        "--out",
        "again",
        "--json",
        cwd=tmp_path,
    )
    assert again.returncode == 0, again.stderr
    for name in ("whole", "again"):
        assert series_steps(tmp_path / name / "displacement.bp") == [0.0, 3.0, 4.0], name


def test_a_stop_names_the_point_and_its_path(tmp_path) -> None:
    """h = 0.2: the wall layer loosens until the plane-stress condition has no unique root (step
    15); the summary of the steps done, with that point's path, is in OUT.partial and on --json."""
    run = hypoflow("run", "--h", "0.2", "--steps", "40", "--out", "run", "--json", cwd=tmp_path)
    assert run.returncode == 2
    line = run.stderr.splitlines()[-1]
    assert "the plane-stress condition has no unique root" in line and "(there, step " in line
    s = json.loads(run.stdout)
    assert s == json.loads((tmp_path / "run.partial" / "summary.json").read_text())
    stop = s["stop"]
    assert (
        s["stopped"] == "error"
        and stop["quantity"] == "plane_stress_margin"
        and stop["step"] == s["steps"] + 1
    )
    x1, x2 = stop["point"]
    assert abs(math.hypot(x1, x2) - 0.21) < 0.03  # at the core's wall
    path = stop["path"]
    assert [r["step"] for r in path] == list(range(0, s["steps"] + 1))
    assert path[-1]["plane_stress_margin"] <= 0 < path[0]["plane_stress_margin"]
    assert path[-1]["void_ratio"] > path[0]["void_ratio"]  # the point loosened on the way
    with open(tmp_path / "run.partial" / "steps.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == s["steps"]
    assert float(rows[-1]["stop_void_ratio"]) == pytest.approx(path[-1]["void_ratio"], rel=1e-12)


@pytest.mark.parametrize(
    "args, name",
    [
        (["--cycles", "0"], "--cycles"),
        (["--cycles", "5000"], "--cycles"),
        (["--steps", "2", "--series-every", "0"], "--series-every"),
        (["--cycles", "1", "--steps", "3"], "--cycles"),
        (["--steps", "2", "--track-points", "1"], "--track-points"),
        (["--steps", "2", "--track-points", "5", "--frame", "lagrangian"], "--track-points"),
    ],
)
def test_bad_cycles_and_tracking(tmp_path, args, name) -> None:
    line = assert_one_line_error(hypoflow("run", *COARSE, *args, "--out", "x", cwd=tmp_path), name)
    assert not (tmp_path / "x").exists() and not (tmp_path / "x.partial").exists(), line


def test_a_long_run_keeps_its_newest_checkpoints(tmp_path) -> None:
    """Each checkpoint holds the step log up to its step: a run keeps the newest KEEP_CHECKPOINTS
    (listed in the manifest, the others removed), and restarts from the newest."""
    from hypoflow.evolution.checkpoint import KEEP_CHECKPOINTS

    steps = KEEP_CHECKPOINTS + 2
    run = hypoflow(
        "run",
        *COARSE,
        "--medium",
        "viscous",
        "--steps",
        str(steps),
        "--checkpoint-every",
        "1",
        "--out",
        "run",
        "--json",
        cwd=tmp_path,
    )
    assert run.returncode == 0, run.stderr
    checkpoints = tmp_path / "run" / "checkpoints"
    kept = json.loads((checkpoints / "manifest.json").read_text())["checkpoints"]
    assert kept == list(range(steps - KEEP_CHECKPOINTS + 1, steps + 1))
    assert sorted(p.name for p in checkpoints.glob("step_*")) == [f"step_{s:06d}" for s in kept]
    more = hypoflow(
        "run",
        "--steps",
        str(steps + 1),
        "--restart",
        "run",
        "--out",
        "more",
        "--json",
        cwd=tmp_path,
    )
    assert more.returncode == 0, more.stderr
    assert json.loads(more.stdout)["steps"] == steps + 1


def test_restart_in_cycles(tmp_path) -> None:
    """--cycles counts from the start of the run: too few is refused naming --cycles; the message
    of a stopped cycles run continues it with --cycles."""
    assert (
        hypoflow("run", *COARSE, "--steps", "3", "--out", "run", "--json", cwd=tmp_path).returncode
        == 0
    )
    line = assert_one_line_error(
        hypoflow("run", "--cycles", "0.001", "--restart", "run", "--out", "more", cwd=tmp_path),
        "--cycles",
    )
    assert "count from the start" in line and not (tmp_path / "more").exists()
    done = hypoflow(
        "run", "--cycles", "0.008", "--restart", "run", "--out", "more", "--json", cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr
    s = json.loads(done.stdout)
    assert (
        s["steps"] == math.ceil(0.008 * s["steps_per_cycle"])
        and s["stopped"] == "cycles"
        and s["cycles"] == 0.008
    )
