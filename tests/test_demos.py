"""Every script in demos/ runs to completion (serial), in a scratch directory."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

DEMOS = sorted((Path(__file__).parents[1] / "demos").glob("demo_*.py"))


@pytest.mark.demo
@pytest.mark.parametrize("demo", DEMOS, ids=[d.stem for d in DEMOS])
def test_demo_runs(demo: Path, tmp_path: Path) -> None:
    run = subprocess.run([sys.executable, str(demo)], cwd=tmp_path, capture_output=True, text=True,
                         timeout=900)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-4000:]
    assert any(tmp_path.glob("*.png")), "a demo should leave its figure"


def test_demos_exist() -> None:
    assert DEMOS, "demos/ has no demo_*.py"
