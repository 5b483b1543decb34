"""Every script in demos/ runs to completion in a scratch directory, serially and on 2 ranks, and
writes its pictures into the folder HYPOFLOW_DEMO_OUTPUT names (demos/_output.py), nothing into
the checkout or the working directory."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

DEMOS = sorted((Path(__file__).parents[1] / "demos").glob("demo_*.py"))


def _run(command: list[str], cwd: Path) -> None:
    output = cwd / "output"
    # no bytecode next to demos/_output.py: the run leaves the checkout as it was
    env = {**os.environ, "HYPOFLOW_DEMO_OUTPUT": str(output), "PYTHONDONTWRITEBYTECODE": "1"}
    run = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-4000:]
    assert any(output.glob("*.png")), "a demo should leave its figure in its output folder"
    assert [p.name for p in cwd.iterdir()] == ["output"], "a demo writes nothing else"


@pytest.mark.demo
@pytest.mark.parametrize("demo", DEMOS, ids=[d.stem for d in DEMOS])
def test_demo_runs(demo: Path, tmp_path: Path) -> None:
    _run([sys.executable, str(demo)], tmp_path)


@pytest.mark.demo
@pytest.mark.mpi
@pytest.mark.parametrize("demo", DEMOS, ids=[d.stem for d in DEMOS])
def test_demo_runs_on_two_ranks(demo: Path, tmp_path: Path) -> None:
    _run(["mpirun", "-n", "2", sys.executable, str(demo)], tmp_path)


def test_demos_exist() -> None:
    assert DEMOS, "demos/ has no demo_*.py"
