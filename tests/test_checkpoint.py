"""Damaged checkpoints are one-line errors, never hangs; restarted runs keep complete time series.

The damage tests restart (``hypoflow run --restart``) from a copy of one 3-step run whose
checkpoint or manifest was truncated or edited; each subprocess has a timeout, so a hang fails.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from hypoflow.evolution.checkpoint import CheckpointStore
from hypoflow.evolution.driver import RunControls
from hypoflow.fe.case import CaseParameters
from hypoflow.studies.run import run
from hypoflow.support.errors import InputError, Interrupted
from hypoflow.support.interrupt import StopBetweenSteps

from helpers.cli_run import hypoflow as run_hypoflow
from helpers.run_state import sorted_final_state

RUN_CASE = ["--h", "0.2"]  # as tests/test_cli.py
TIMEOUT = 120  # s: a restart that hangs fails the test instead of the suite


def hypoflow(*args: str, mpi: int | None = None):
    return run_hypoflow(*args, mpi=mpi or 0, timeout=TIMEOUT)


@pytest.fixture(scope="module")
def three_steps(tmp_path_factory) -> Path:
    """A finished run of 3 steps with checkpoints 0, 1, 2, 3."""
    out = tmp_path_factory.mktemp("checkpoints") / "run"
    first = hypoflow(
        "run", *RUN_CASE, "--steps", "3", "--checkpoint-every", "1", "--out", str(out), "--json"
    )
    assert first.returncode == 0, first.stderr
    return out


@pytest.fixture
def damaged(three_steps, tmp_path) -> Path:
    """A copy of the 3-step run, to damage."""
    copy = tmp_path / "run"
    shutil.copytree(three_steps, copy)
    return copy


def restart_error(out: Path, mpi: int | None = None) -> str:
    """The one line of a restart from ``out`` that must fail: exit 2, no traceback, no files."""
    target = out.with_name("continued")
    result = hypoflow("run", "--steps", "5", "--restart", str(out), "--out", str(target), mpi=mpi)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    if mpi:  # mpirun may add its own note on the ranks' exit status
        lines = [line for line in lines if line.startswith("hypoflow")]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("hypoflow run: error: restart: ")
    assert not target.exists() and not target.with_name("continued.partial").exists()
    return lines[0]


def truncate(path: Path, size: int = 1024) -> None:
    with open(path, "r+b") as f:
        f.truncate(size)


def test_manifest_records_every_file(three_steps) -> None:
    manifest = json.loads((three_steps / "checkpoints" / "manifest.json").read_text())
    assert manifest["checkpoints"] == [0, 1, 2, 3]
    assert set(manifest["files"]) == {
        "mesh.bp",
        "step_000000",
        "step_000001",
        "step_000002",
        "step_000003",
    }
    for name, records in manifest["files"].items():
        on_disk = {
            p.relative_to(three_steps / "checkpoints" / name).as_posix()
            for p in (three_steps / "checkpoints" / name).rglob("*")
            if p.is_file()
        }
        assert set(records) == on_disk
        assert "data.0" in records or "state.bp/data.0" in records


def test_truncated_state_names_file_and_usable_step(damaged) -> None:
    data = damaged / "checkpoints" / "step_000003" / "state.bp" / "data.0"
    recorded = data.stat().st_size
    truncate(data)
    line = restart_error(damaged)
    assert (
        f"checkpoint step 3 in {damaged}/checkpoints is damaged (state.bp/data.0 has 1024 bytes, "
        f"{recorded} recorded); step 2 is intact: restart from it with --restart-step 2"
    ) in line


def test_corrupted_bytes_same_size_are_found(damaged) -> None:
    data = damaged / "checkpoints" / "step_000003" / "state.bp" / "data.0"
    raw = bytearray(data.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    data.write_bytes(bytes(raw))
    line = restart_error(damaged)
    assert (
        "state.bp/data.0 differs from its recorded checksum" in line and "--restart-step 2" in line
    )


def test_newest_two_damaged_names_the_intact_one(damaged) -> None:
    for step in (2, 3):
        truncate(damaged / "checkpoints" / f"step_00000{step}" / "state.bp" / "data.0")
    (damaged / "checkpoints" / "step_000002" / "log.json").unlink()
    line = restart_error(damaged)
    assert (
        "checkpoint step 3" in line
        and "step 1 is intact: restart from it with --restart-step 1" in line
    )


@pytest.mark.mpi
def test_truncated_state_under_two_ranks(damaged) -> None:
    truncate(damaged / "checkpoints" / "step_000003" / "state.bp" / "data.0")
    line = restart_error(damaged, mpi=2)
    assert "state.bp/data.0 has 1024 bytes" in line and "--restart-step 2" in line


def test_truncated_mesh_no_checkpoint_usable(damaged) -> None:
    truncate(damaged / "checkpoints" / "mesh.bp" / "data.0")
    line = restart_error(damaged)
    assert "the mesh of the checkpoints" in line and "mesh.bp/data.0 has 1024 bytes" in line
    assert "no checkpoint is usable" in line


@pytest.mark.mpi
def test_truncated_mesh_under_two_ranks(damaged) -> None:
    truncate(damaged / "checkpoints" / "mesh.bp" / "data.0")
    assert "no checkpoint is usable" in restart_error(damaged, mpi=2)


def _edit(manifest: dict, **changes) -> dict:
    edited = {k: v for k, v in manifest.items() if changes.get(k, 0) is not None}
    edited.update({k: v for k, v in changes.items() if v is not None})
    return edited


TEXT_DAMAGE = {
    "truncated": (lambda text: text[: len(text) // 2], "is damaged (not JSON"),
    "not json": (lambda text: "checkpoints: 0, 1\n", "is damaged (not JSON"),
    "a list": (lambda text: "[0, 1, 2]", "is damaged (not a JSON object"),
    "binary": (lambda text: "\udcff", "cannot read"),
}
MANIFEST_DAMAGE = {
    "no checkpoints": (lambda m: _edit(m, checkpoints=None), "is damaged (no key 'checkpoints')"),
    "no parameters": (lambda m: _edit(m, parameters=None), "is damaged (no key 'parameters')"),
    "no frame": (
        lambda m: _edit(m, parameters={"case": m["parameters"]["case"]}),
        "'frame' (a string)",
    ),
    "case not a dict": (
        lambda m: _edit(m, parameters={"case": [], "frame": "paper"}),
        "'case' (an object)",
    ),
    "ranks a string": (lambda m: _edit(m, ranks="1"), "'ranks' must be an integer >= 1 (got '1')"),
    "ranks zero": (lambda m: _edit(m, ranks=0), "'ranks' must be an integer >= 1 (got 0)"),
    "steps not a list": (lambda m: _edit(m, checkpoints="0,1"), "'checkpoints' must be a list"),
    "steps not ints": (lambda m: _edit(m, checkpoints=[0, 1.5]), "'checkpoints' must be a list"),
    "steps unordered": (
        lambda m: _edit(m, checkpoints=[0, 2, 1, 3]),
        "'checkpoints' must be increasing",
    ),
    "files wrong": (lambda m: _edit(m, files={"mesh.bp": {"data.0": "big"}}), "'files' must map"),
    "no step": (
        lambda m: _edit(m, checkpoints=[0, 1, 2, 3, 9]),
        "checkpoint step 9 in {run}/checkpoints is damaged (step_000009 does not exist); step 3 "
        "is intact",
    ),
    "empty": (lambda m: _edit(m, checkpoints=[]), "has no complete checkpoint"),
}


@pytest.mark.parametrize("case", [*TEXT_DAMAGE, *MANIFEST_DAMAGE])
def test_damaged_manifest_one_line(damaged, case) -> None:
    path = damaged / "checkpoints" / "manifest.json"
    text = path.read_text()
    if case in TEXT_DAMAGE:
        change, expected = TEXT_DAMAGE[case]
        path.write_bytes(change(text).encode("utf-8", "surrogateescape"))
    else:
        change, expected = MANIFEST_DAMAGE[case]
        path.write_text(json.dumps(change(json.loads(text))))
    line = restart_error(damaged)
    assert expected.format(run=damaged) in line, line
    if "JSON" in expected or "must" in expected or "no key" in expected:
        assert f"{path} is damaged" in line


def test_old_checkpoints_unverified_but_readable(damaged, tmp_path) -> None:
    """A manifest without file records (written before them) is read as it is."""
    path = damaged / "checkpoints" / "manifest.json"
    manifest = json.loads(path.read_text())
    del manifest["files"]
    path.write_text(json.dumps(manifest))
    result = hypoflow(
        "run", "--steps", "4", "--restart", str(damaged), "--out", str(tmp_path / "more"), "--json"
    )
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["steps"] == 4
    (damaged / "checkpoints" / "step_000003" / "state.bp" / "data.0").unlink()
    assert "(state.bp/data.0 is missing); step 2 is intact" in restart_error(damaged)
    shutil.rmtree(damaged / "checkpoints" / "step_000003")
    assert "(step_000003 does not exist); step 2 is intact" in restart_error(damaged)


def test_restart_step_continues_from_an_earlier_checkpoint(damaged, tmp_path) -> None:
    """run(restart_step=2) (``--restart-step 2``) restarts from step 2 past a damaged step 3,
    and reproduces the uninterrupted run."""
    truncate(damaged / "checkpoints" / "step_000003" / "state.bp" / "data.0")
    p = CaseParameters(h=0.2, l_over_b=0.05)
    controls = RunControls(steps=3, checkpoint_every=1)
    with pytest.raises(InputError, match="no checkpoint of step 7 .*its checkpoints: 0, 1, 2, 3"):
        run(p, controls, tmp_path / "x", restart=damaged, restart_step=7, progress=False)
    with pytest.raises(InputError, match="restart_step needs restart"):
        run(p, controls, tmp_path / "x", restart_step=2, progress=False)
    again = run(p, controls, tmp_path / "again", restart=damaged, restart_step=2, progress=False)
    again.driver.destroy()

    def clean(records: list[dict]) -> list[dict]:
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in records]

    original = json.loads((damaged / "steps.json").read_text())
    assert clean(again.records) == clean(original)
    assert read_series(tmp_path / "again" / "state.bp") == read_series(damaged / "state.bp")
    store = CheckpointStore.open(tmp_path / "again" / "checkpoints", MPI.COMM_WORLD)
    assert store.manifest["checkpoints"] == [2, 3]


# -- time series after a restart


def read_series(path: Path) -> list[dict]:
    """Every step of a BP file (adios2): {variable: all its blocks' values, concatenated}."""
    os.environ.setdefault("ADIOS2_ALWAYS_USE_MPI", "1")
    import adios2

    b = adios2.bindings
    adios = b.ADIOS()  # without MPI
    io = adios.DeclareIO("read")
    io.SetEngine("BP4")
    reader = io.Open(str(path), b.Mode.Read)
    steps = []
    types = {"double": np.float64, "int64_t": np.int64, "uint32_t": np.uint32, "uint8_t": np.uint8}
    while reader.BeginStep() == b.StepStatus.OK:
        step = {}
        for name in io.AvailableVariables():
            var = io.InquireVariable(name)
            dtype = types[var.Type()]
            if var.ShapeID() == b.ShapeID.LocalArray or (
                var.SingleValue() and var.ShapeID() == b.ShapeID.GlobalArray
            ):
                parts = []
                for i, info in enumerate(reader.BlocksInfo(name, reader.CurrentStep())):
                    var.SetBlockSelection(i)
                    count = [int(c) for c in info["Count"].split(",")] if info["Count"] else [1]
                    data = np.empty([1] if var.SingleValue() else count, dtype)
                    reader.Get(var, data, b.Mode.Sync)
                    parts.append(data)
                step[name] = np.concatenate(parts).tolist()
            else:
                shape = var.Shape()
                if shape:
                    var.SetSelection([[0] * len(shape), shape])
                data = np.empty(shape or [1], dtype)
                reader.Get(var, data, b.Mode.Sync)
                step[name] = data.tolist()
        steps.append(step)
        reader.EndStep()
    attributes = {name: io.InquireAttribute(name).DataString() for name in io.AvailableAttributes()}
    reader.Close()
    return [attributes, *steps]


def assert_same_series(a: Path, b: Path) -> None:
    """Same attributes, steps, times and values (to round-off: 1e-12 relative)."""
    first, second = read_series(a), read_series(b)
    assert first[0] == second[0]  # the attributes (vtk.xml)
    assert [s["step"] for s in first[1:]] == [s["step"] for s in second[1:]]
    for x, y in zip(first[1:], second[1:], strict=True):
        assert x.keys() == y.keys()
        for name in x:
            np.testing.assert_allclose(
                np.asarray(y[name]),
                np.asarray(x[name]),
                rtol=1e-12,
                atol=1e-15,
                err_msg=f"{b}: step {x['step']}, {name}",
            )


@pytest.mark.slow
@pytest.mark.parametrize("frame", ["paper", "lagrangian"])
def test_series_after_restart_equal_uninterrupted(tmp_path, frame) -> None:
    """2 steps + restart + 2 = 4 steps, step for step, for a restart into the same directory,
    into another one and in place (``OUT.partial``, as after a failed run); in the Lagrangian
    frame the geometry of every step is that of the step."""
    p = CaseParameters(h=0.2, l_over_b=0.05)

    def controls(steps: int) -> RunControls:
        return RunControls(steps=steps, frame=frame, checkpoint_every=2)

    for name, steps, restart in (
        ("whole", 4, None),
        ("half", 2, None),
        ("other", 4, "half"),
        ("half", 4, "half"),
    ):
        result = run(
            p,
            controls(steps),
            tmp_path / name,
            restart=None if restart is None else tmp_path / restart,
            progress=False,
            overwrite=name == restart,
        )
        result.driver.destroy()
    # in place: a run directory whose series went beyond its newest checkpoint (steps 0..4,
    # checkpoint 2), as a run that failed after step 4 leaves it
    partial = tmp_path / "failed.partial"
    shutil.copytree(tmp_path / "whole", partial)
    shutil.rmtree(partial / "checkpoints" / "step_000004")
    manifest = json.loads((partial / "checkpoints" / "manifest.json").read_text())
    manifest["checkpoints"] = [0, 2]
    (partial / "checkpoints" / "manifest.json").write_text(json.dumps(manifest))
    result = run(p, controls(4), tmp_path / "failed", restart=partial, progress=False)
    result.driver.destroy()
    whole = read_series(tmp_path / "whole" / "displacement.bp")
    assert [s["step"] for s in whole[1:]] == [[0.0], [1.0], [2.0], [3.0], [4.0]]
    for name in ("half", "other", "failed"):
        assert sorted(f.name for f in (tmp_path / name).iterdir() if f.suffix == ".bp") == [
            "displacement.bp",
            "state.bp",
        ]
        for series in ("displacement.bp", "state.bp"):
            assert_same_series(tmp_path / "whole" / series, tmp_path / name / series)
    geometry = [np.asarray(s["geometry"]) for s in whole[1:]]
    assert (np.abs(geometry[4] - geometry[0]).max() > 1e-6) == (frame == "lagrangian")


def series_steps(path: Path) -> list[float]:
    return [s["step"][0] for s in read_series(path)[1:]]


def test_damaged_earlier_series_is_a_warning_not_a_hang(damaged, tmp_path) -> None:
    """A truncated displacement.bp of the run restarted from: the new series starts at the
    checkpoint (one warning line); state.bp, intact, is complete."""
    truncate(damaged / "displacement.bp" / "data.0")
    result = hypoflow(
        "run", "--steps", "4", "--restart", str(damaged), "--out", str(tmp_path / "more"), "--json"
    )
    assert result.returncode == 0, result.stderr
    (line,) = result.stderr.splitlines()
    assert (
        line.startswith("hypoflow: warning: the earlier series") and "data.0 has 1024 bytes" in line
    )
    assert "holds steps 3 on only" in line
    assert series_steps(tmp_path / "more" / "displacement.bp") == [3.0, 4.0]
    assert series_steps(tmp_path / "more" / "state.bp") == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert not [
        f for f in (tmp_path / "more").iterdir() if ".segment" in f.name or ".merging" in f.name
    ]


@pytest.mark.mpi
def test_series_after_restart_on_two_ranks(three_steps, tmp_path) -> None:
    """A serial run continued under mpirun -n 2: the series has every step, the earlier ones as
    written (one block), the new one in two blocks."""
    result = hypoflow(
        "run",
        "--steps",
        "4",
        "--restart",
        str(three_steps),
        "--out",
        str(tmp_path / "more"),
        "--json",
        mpi=2,
    )
    assert result.returncode == 0, result.stderr
    for name in ("displacement.bp", "state.bp"):
        earlier, merged = read_series(three_steps / name), read_series(tmp_path / "more" / name)
        assert [s["step"] for s in merged[1:]] == [[0.0], [1.0], [2.0], [3.0], [4.0]]
        assert merged[1:5] == earlier[1:5]
        assert merged[5]["NumberOfNodes"] != earlier[4]["NumberOfNodes"]  # one entry per rank


def test_restart_step_flag(damaged, tmp_path) -> None:
    """``hypoflow run --restart OUT --restart-step 2`` past a damaged step 3."""
    truncate(damaged / "checkpoints" / "step_000003" / "state.bp" / "data.0")
    more = tmp_path / "more"
    result = hypoflow(
        "run",
        "--steps",
        "4",
        "--restart",
        str(damaged),
        "--restart-step",
        "2",
        "--out",
        str(more),
        "--json",
    )
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["steps"] == 4
    # the run's --checkpoint-every 1 goes on
    manifest = json.loads((more / "checkpoints" / "manifest.json").read_text())
    assert manifest["checkpoints"] == [2, 3, 4]
    assert series_steps(more / "displacement.bp") == [0.0, 1.0, 2.0, 3.0, 4.0]


def test_series_after_a_killed_restart(tmp_path, monkeypatch) -> None:
    """A restart in place that was killed before it merged its series leaves NAME.segment.bp;
    the next restart in place (from a later checkpoint) folds it in: no step is missing."""
    p = CaseParameters(h=0.2, l_over_b=0.05)

    def controls(steps: int) -> RunControls:
        return RunControls(steps=steps, checkpoint_every=2)

    whole = run(p, controls(5), tmp_path / "whole", progress=False)
    whole.driver.destroy()
    half = run(p, controls(2), tmp_path / "half", progress=False)
    half.driver.destroy()
    out, partial = tmp_path / "run", tmp_path / "run.partial"
    (tmp_path / "half").rename(partial)
    import hypoflow.output.series

    with monkeypatch.context() as m:  # killed: steps 2..5 stay in the segment, unmerged
        m.setattr(hypoflow.output.series.TimeSeries, "_merge", lambda self, name: None)
        killed = run(p, controls(5), out, restart=partial, progress=False)
        killed.driver.destroy()
    out.rename(partial)
    assert series_steps(partial / "displacement.bp") == [0.0, 1.0, 2.0]
    assert series_steps(partial / "displacement.segment.bp") == [2.0, 3.0, 4.0, 5.0]
    manifest = json.loads((partial / "checkpoints" / "manifest.json").read_text())
    manifest["checkpoints"] = [0, 2, 4]  # killed after the checkpoint of step 4
    (partial / "checkpoints" / "manifest.json").write_text(json.dumps(manifest))
    again = run(p, controls(5), out, restart=partial, progress=False)
    again.driver.destroy()
    for series in ("displacement.bp", "state.bp"):
        assert_same_series(tmp_path / "whole" / series, out / series)
    assert sorted(f.name for f in out.iterdir() if f.suffix == ".bp") == [
        "displacement.bp",
        "state.bp",
    ]


# -- checkpoints change nothing; a restart continues as the uninterrupted run


def without_timings(records: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in records]


@pytest.mark.slow
def test_checkpoints_change_nothing_and_an_interrupted_run_continues_exactly(
    tmp_path, monkeypatch
) -> None:
    """Case A, 6 steps (``reuse``, warm starts and the kept factorisation): checkpoints every step
    and every 3 give the same steps bit for bit, and so does a run interrupted after step 2 (off
    that schedule) and restarted: each checkpoint holds where the next step's Newton starts."""
    p = CaseParameters(h=0.2, l_over_b=0.05)

    def go(name: str, every: int, restart: Path | None = None) -> list[dict]:
        result = run(
            p,
            RunControls(steps=6, checkpoint_every=every),
            tmp_path / name,
            restart=restart,
            progress=False,
        )
        result.driver.destroy()
        return without_timings(result.records)

    every1, every3 = go("every1", 1), go("every3", 3)
    assert every1 == every3
    asked = []

    def after_step_two(self, comm) -> bool:
        asked.append(1)
        return len(asked) == 2

    with monkeypatch.context() as m:
        m.setattr(StopBetweenSteps, "requested", after_step_two)
        with pytest.raises(Interrupted, match=r"interrupted \(SIGINT\) after step 2"):
            go("cut", 3)
    manifest = json.loads((tmp_path / "cut.partial" / "checkpoints" / "manifest.json").read_text())
    assert manifest["checkpoints"] == [0, 2]
    assert go("cut", 3, restart=tmp_path / "cut.partial") == every3
    final = sorted_final_state(tmp_path / "every3")
    for name in ("every1", "cut"):
        assert np.array_equal(sorted_final_state(tmp_path / name), final)
    assert read_series(tmp_path / "cut" / "displacement.bp") == read_series(
        tmp_path / "every3" / "displacement.bp"
    )


@pytest.mark.slow
def test_restart_keeps_the_runs_options_and_checkpoints(tmp_path) -> None:
    """``run --restart R --out R --overwrite`` without the run's options: the checkpoints, the
    series and the steadiness stop go on as the run was started, and R's earlier checkpoints stay
    (the newest 10 of the run)."""
    out = tmp_path / "run"
    started = ["--checkpoint-every", "2", "--series-every", "2", "--steady-tol", "1e-9"]
    first = hypoflow("run", *RUN_CASE, "--steps", "3", *started, "--out", str(out), "--json")
    assert first.returncode == 0, first.stderr
    manifest = out / "checkpoints" / "manifest.json"
    assert json.loads(manifest.read_text())["checkpoints"] == [0, 2, 3]
    more = hypoflow(
        "run", "--restart", str(out), "--out", str(out), "--overwrite", "--steps", "6", "--json"
    )
    assert more.returncode == 0, more.stderr
    assert json.loads(more.stdout)["steady_tol"] == 1e-9
    record = json.loads(manifest.read_text())
    assert record["checkpoints"] == [0, 2, 3, 4, 6]
    assert record["parameters"]["controls"] == {
        "checkpoint_every": 2,
        "series_every": 2,
        "steady_tol": 1e-9,
    }
    assert sorted(d.name for d in (out / "checkpoints").iterdir() if d.is_dir()) == [
        "mesh.bp",
        *(f"step_{s:06d}" for s in (0, 2, 3, 4, 6)),
    ]
    assert series_steps(out / "displacement.bp") == [0.0, 2.0, 3.0, 4.0, 6.0]
    # given anew, an option is the restart's
    again = hypoflow(
        "run", "--restart", str(out), "--out", str(tmp_path / "again"), "--steps", "7",
        "--checkpoint-every", "5", "--json",
    )  # fmt: skip
    assert again.returncode == 0, again.stderr
    controls = json.loads((tmp_path / "again" / "checkpoints" / "manifest.json").read_text())
    assert controls["checkpoints"] == [6, 7]
    assert controls["parameters"]["controls"]["checkpoint_every"] == 5
