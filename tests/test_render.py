"""Pictures on the mesh (hypoflow.output.render) and the core-angle figure: files that open, of a
sensible size, not blank; the same under `mpirun -n 2`."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from hypoflow.evolution.driver import RunControls
from hypoflow.fe.case import CaseParameters, solve_case
from hypoflow.output.figures import plot_core_angle
from hypoflow.output.render import WINDOW_SIZE, render_case, render_run_state
from hypoflow.studies.run import run

from helpers import script_path

SMALL = dict(h=0.25, h_core=0.08)


def assert_picture(
    path: Path, size: tuple[int, int] | None = WINDOW_SIZE, min_colours: int = 100
) -> None:
    """``path`` is a PNG of ``size`` (width, height) that is not blank."""
    import matplotlib.image

    assert path.is_file(), path
    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[2] in (3, 4), image.shape
    if size is not None:
        assert image.shape[1::-1] == size
    else:
        assert min(image.shape[:2]) > 200
    rgb = image[..., :3]
    assert rgb.std() > 0.05, f"{path.name} looks blank"
    colours = len(np.unique((rgb * 255).astype(np.uint8).reshape(-1, 3), axis=0))
    assert colours > min_colours, f"{path.name}: only {colours} colours"


@pytest.mark.parametrize(
    "medium, l_over_b, names",
    [
        ("viscous", 0.0, ["du_mesh.png", "strain_rate_norm.png"]),
        ("hypoplastic", 0.05, ["du_mesh.png", "strain_rate_norm.png", "ellipticity.png"]),
    ],
)
def test_render_case(tmp_path: Path, medium: str, l_over_b: float, names: list[str]) -> None:
    case = solve_case(CaseParameters(medium=medium, l_over_b=l_over_b, **SMALL))
    try:
        paths = render_case(case, tmp_path)
    finally:
        case.problem.destroy()
    assert [p.name for p in paths] == names
    for path in paths:
        assert_picture(path)


def test_render_run_state(tmp_path: Path) -> None:
    result = run(
        CaseParameters(**SMALL, l_over_b=0.0),
        RunControls(steps=1),
        tmp_path / "run",
        progress=False,
    )
    try:
        paths = render_run_state(result.driver, result.out)
    finally:
        result.driver.destroy()
    assert [p.name for p in paths] == ["void_ratio.png", "trace_sigma.png"]
    for path in paths:
        assert path.parent == result.out
        assert_picture(path)


def test_render_run_state_viscous_has_none(tmp_path: Path) -> None:
    result = run(
        CaseParameters(medium="viscous", **SMALL),
        RunControls(steps=1),
        tmp_path / "run",
        progress=False,
    )
    try:
        assert render_run_state(result.driver, result.out) == []
    finally:
        result.driver.destroy()


@pytest.mark.mpi
def test_render_two_ranks(tmp_path: Path) -> None:
    """Collective, no hang; and the private Xvfb (no DISPLAY) ends with its process."""
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    script = script_path("mpi_render.py")
    done = subprocess.run(
        ["mpirun", "-n", "2", sys.executable, str(script), str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["ranks"] == 2
    names = [Path(p).name for p in report["paths"]]
    assert names == [
        "du_mesh.png",
        "strain_rate_norm.png",
        "ellipticity.png",
        "void_ratio.png",
        "trace_sigma.png",
    ]
    for p in report["paths"]:
        assert_picture(Path(p))
    assert report["xvfb"] is not None
    for _ in range(50):  # SIGTERM on the parent's death: gone (or a zombie) within moments
        status = Path(f"/proc/{report['xvfb']}/status")
        if not status.exists() or "zombie" in status.read_text():
            break
        time.sleep(0.1)
    else:
        pytest.fail(f"Xvfb {report['xvfb']} outlived its process")


def test_plot_core_angle(tmp_path: Path) -> None:
    """Relative angle of synthetic trajectories (frozen fields: 360 (k − 1) per cycle)."""
    results = [
        (SimpleNamespace(core_angle={c: 2 * math.pi * k * c for c in range(1, 7)}), f"k = {k}")
        for k in (0.995, 1.0, 1.004)
    ]
    path = tmp_path / "core_angle.png"
    plot_core_angle(results, path)
    assert_picture(path, size=None, min_colours=20)


def test_stale_display_is_not_used() -> None:
    """A DISPLAY nobody serves is detected (a private Xvfb is started instead of VTK failing)."""
    from hypoflow.output.render import _can_open

    assert not _can_open(":54321")
