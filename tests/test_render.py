"""Pictures on the mesh (hypoflow.output.render) and the core-angle figure: files that open, of a
sensible size, not blank, with axes in x1/b and x2/b and colour bars of round ticks; the
regularised medium's ellipticity shows its long-wave map, not the constant short-wave one; the
same under `mpirun -n 2`."""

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
from hypoflow.output import render
from hypoflow.output.figures import plot_core_angle
from hypoflow.output.render import WINDOW_SIZE, render_case, render_run_state
from hypoflow.studies.run import run

from helpers import script_path

SMALL = dict(h=0.25, h_core=0.08)


#: the width of the pictures on the mesh; their height follows the domain's aspect
FIELD_WIDTH = (WINDOW_SIZE[0], None)


def assert_picture(
    path: Path, size: tuple[int, int | None] | None = FIELD_WIDTH, min_colours: int = 100
) -> None:
    """``path`` is a PNG of ``size`` (width, height; a height of None: any) that is not
    blank."""
    import matplotlib.image

    assert path.is_file(), path
    image = matplotlib.image.imread(path)
    assert image.ndim == 3 and image.shape[2] in (3, 4), image.shape
    if size is not None:
        assert image.shape[1] == size[0]
        assert size[1] is None or image.shape[0] == size[1]
        assert 200 < image.shape[0] < 2 * size[0]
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
def test_render_case(tmp_path: Path, drawn, medium: str, l_over_b: float, names: list[str]) -> None:
    case = solve_case(CaseParameters(medium=medium, l_over_b=l_over_b, **SMALL))
    try:
        paths = render_case(case, tmp_path)
    finally:
        case.problem.destroy()
    assert [p.name for p in paths] == names
    pictures, figures = drawn
    assert [name for name, _ in figures] == names
    for path, (_, fig) in zip(paths, figures, strict=True):
        assert_picture(path)
        assert_field_axes(fig)
    (du,) = [p for p in pictures if p.filename == "du_mesh.png"]
    assert du.edges and "cells drawn" in du.title  # the mesh is shown
    if medium == "hypoplastic":
        (ellipticity,) = [p for p in pictures if p.filename == "ellipticity.png"]
        det = np.concatenate([piece.cell_data["min_det"] for piece in ellipticity.pieces])
        short = np.concatenate([piece.cell_data["short_det"] for piece in ellipticity.pieces])
        # the short-wave determinant of the regularised medium is one number (λ held, §7); the
        # picture is the long-wave map, lost in part of the area
        assert np.ptp(short) <= 1e-6 * abs(short.max()) and short.min() > 0
        assert det.min() < 0 < det.max() and np.ptp(det) > 100
        assert "long waves" in ellipticity.title and "short waves" in ellipticity.title


@pytest.fixture
def drawn(monkeypatch):
    """The pictures :mod:`hypoflow.output.render` draws and its matplotlib figures, kept open."""
    import matplotlib.pyplot as plt

    pictures, figures = [], []
    draw = render._draw

    def recording_draw(picture, boundary, directory):
        pictures.append(picture)
        return draw(picture, boundary, directory)

    def keeping_save(fig, path):
        figures.append((path.name, fig))
        fig.savefig(path, dpi=render.DPI)

    monkeypatch.setattr(render, "_draw", recording_draw)
    monkeypatch.setattr(render, "_save", keeping_save)
    yield pictures, figures
    plt.close("all")


def assert_round_ticks(values, log: bool = False) -> None:
    """Tick values a reader can read: on a linear scale the multiples of one step of 1, 2, 2.5
    or 5 times a power of ten; on a log scale 1, 2 or 5 times a power of ten."""
    values = np.asarray(values, dtype=float)
    assert len(values) >= 2, values

    def mantissa(v: float) -> float:
        return round(abs(v) / 10 ** math.floor(math.log10(abs(v))), 9)

    if log:
        assert all(mantissa(v) in (1.0, 2.0, 5.0) for v in values), values
        return
    steps = np.diff(values)
    assert np.allclose(steps, steps[0], rtol=1e-9), values
    assert mantissa(steps[0]) in (1.0, 2.0, 2.5, 5.0), values
    assert np.allclose(values / steps[0], np.round(values / steps[0]), atol=1e-6), values


def assert_field_axes(fig) -> None:
    """The field's axes (x1/b, x2/b, equal aspect) and its colour bar, ticks round."""
    ax, bar = fig.axes
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x1 / b", "x2 / b")
    assert ax.get_aspect() == 1.0
    assert_round_ticks([t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]])
    assert bar.get_ylabel()
    low, high = sorted(bar.get_ylim())
    log = bar.get_yscale() == "log"
    ticks = [t for t in bar.get_yticks() if low * (1 - 1e-9) <= t <= high * (1 + 1e-9)]
    if not log:
        ticks = [t for t in bar.get_yticks() if low - 1e-9 * abs(high) <= t <= high]
    assert_round_ticks(ticks, log=log)
    shown = {label.get_position()[1]: label.get_text() for label in bar.get_yticklabels()}
    for tick in ticks:  # each labelled with its value in full (no '%.3g' of an unround one)
        text = shown[tick].replace("\u2212", "-")
        if text and "$" not in text:
            assert float(text) == pytest.approx(tick, rel=1e-9, abs=1e-12), (text, tick)


def test_render_run_state(tmp_path: Path, drawn) -> None:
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
    for path, (_, fig) in zip(paths, drawn[1][-2:], strict=True):  # run() drew its own too
        assert path.parent == result.out
        assert_picture(path)
        assert_field_axes(fig)


def test_failed_run_draws_its_last_state(tmp_path: Path, drawn) -> None:
    """A run that stops on an error (d = 0.05 b: tension near the core in step 1) leaves the
    pictures of its last state in OUT.partial, the stopping point marked."""
    from hypoflow.support.errors import HypoflowError

    with pytest.raises(HypoflowError) as stopped:
        run(CaseParameters(**SMALL, d=0.05), RunControls(steps=3), tmp_path / "run", progress=False)
    point = stopped.value.summary["stop"]["point"]
    partial = tmp_path / "run.partial"
    pictures, figures = drawn
    assert [name for name, _ in figures] == ["void_ratio.png", "trace_sigma.png"]
    for picture, (name, fig) in zip(pictures, figures, strict=True):
        assert_picture(partial / name)
        assert_field_axes(fig)
        assert "the run stopped in step 1" in picture.title
        assert picture.mark == pytest.approx(tuple(point[:2]))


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


@pytest.fixture
def kept_figures(monkeypatch):
    """The matplotlib figures the plotting functions make, kept open after they save them."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.close("all")
    monkeypatch.setattr(plt, "close", lambda *args: None)
    yield lambda: [plt.figure(n) for n in plt.get_fignums()]
    monkeypatch.undo()
    plt.close("all")


def test_core_angle_says_it_is_frozen(tmp_path: Path, kept_figures) -> None:
    """paper's core_angle.png extrapolates the first step's field: its title says so; legends
    are readable (>= 9 pt)."""
    results = [(SimpleNamespace(core_angle={c: 2 * math.pi * 1.004 * c for c in range(1, 7)}), "k")]
    plot_core_angle(results, tmp_path / "core_angle.png")
    (fig,) = kept_figures()
    (ax,) = fig.axes
    assert "extrapolated" in ax.get_title() and "frozen" in ax.get_title()
    assert min(t.get_fontsize() for t in ax.get_legend().get_texts()) >= 9


def test_trajectories_draw_few_paths(tmp_path: Path, kept_figures) -> None:
    """41 points over many steps: at most 9 paths drawn (the domain stays white), axes in
    x1/b, x2/b, legend >= 9 pt."""
    from hypoflow.fe.geometry import EllipseWithCore
    from hypoflow.output.figures import MAX_PATHS, plot_trajectories

    g = EllipseWithCore(1.1, 0.21)
    t = np.linspace(0, 2 * np.pi * 3, 2000)[:, None]
    radius = np.linspace(0.22, 1.0, 41)[None, :]
    paths = np.stack([1.1 * radius * np.cos(t), radius * np.sin(t)], axis=-1)
    result = SimpleNamespace(
        paths=paths,
        initial=paths[0],
        snapshots={3: paths[-1]},
        core_angle={3: 2 * math.pi * 3.01},
    )
    plot_trajectories([(result, g, "synthetic")], tmp_path / "trajectories.png")
    (fig,) = kept_figures()
    (ax,) = fig.axes
    long_lines = [line for line in ax.get_lines() if len(line.get_xdata()) == len(t)]
    assert 2 <= len(long_lines) <= MAX_PATHS
    assert (ax.get_xlabel(), ax.get_ylabel()) == ("x1 / b", "x2 / b")
    assert min(t.get_fontsize() for t in ax.get_legend().get_texts()) >= 9


def test_compression_axis_in_kpa(tmp_path: Path, kept_figures) -> None:
    """e against log p: the p axis labelled in plain kPa values (20, 50, 100), not 2×10¹."""
    from hypoflow.homogeneous.element import element_test
    from hypoflow.laws import load_law
    from hypoflow.output.element_figures import plot_element

    law = load_law("vw96", "karlsruhe")
    plot_element([element_test(law, "oedometer", 0.82, -0.1, 0.05)], law, tmp_path)
    compression = [f for f in kept_figures() if "p = " in f.axes[0].get_xlabel()]
    ax = compression[0].axes[0]
    assert ax.get_xscale() == "log"
    compression[0].canvas.draw()
    labels = [t.get_text() for t in ax.get_xticklabels() if t.get_text()]
    assert len(labels) >= 2 and all("^" not in x and "times" not in x for x in labels), labels
    low, high = ax.get_xlim()
    shown = [v for v in ax.get_xticks() if low <= v <= high]
    assert_round_ticks(shown, log=True)
    for fig in kept_figures():
        legend = fig.axes[0].get_legend()
        assert legend is None or min(t.get_fontsize() for t in legend.get_texts()) >= 9


def test_sweep_ticks_are_round(tmp_path: Path, kept_figures) -> None:
    """k(a/b, r/b): the colour bar's ticks are round (levels at steps of 1, 2 or 5)."""
    from hypoflow.output.figures import plot_sweep

    rows = [
        {"a_over_b": a, "r_over_b": r, "reduction_coefficient": 1 + 0.3 * (a - 1) ** 1.3 / r}
        for a in (1.05, 1.1, 1.2, 1.3)
        for r in (0.15, 0.21, 0.3, 0.4)
    ]
    plot_sweep(rows, tmp_path / "sweep.png", "synthetic")
    (fig,) = kept_figures()
    bar = fig.axes[1]
    low, high = bar.get_ylim()
    assert_round_ticks([t for t in bar.get_yticks() if low <= t <= high])


# --- the cores as they are (docs/model.md §13): elliptic, several, a user mesh's, moved


def _filled(ax) -> list[np.ndarray]:
    """The vertices of the filled polygons of ``ax`` (the cores), closed."""
    return [patch.get_path().vertices for patch in ax.patches]


def _trajectory_result(start: float = 0.3) -> SimpleNamespace:
    t = np.linspace(0, 2 * np.pi, 50)[:, None]
    radius = np.linspace(start, 1.0, 5)[None, :]
    paths = np.stack([1.1 * radius * np.cos(t), radius * np.sin(t)], axis=-1)
    return SimpleNamespace(
        paths=paths, initial=paths[0], snapshots={1: paths[-1]}, core_angle={1: math.radians(100)}
    )


def test_trajectories_draw_the_elliptic_core(tmp_path: Path, kept_figures) -> None:
    """An elliptic core is drawn as its ellipse at its angle, not as the disc of r; the radius
    lines lie along its long axis, at the start and turned by the core's angle."""
    from hypoflow.fe.geometry import Core, EllipseWithCore
    from hypoflow.output.figures import plot_trajectories

    g = EllipseWithCore(1.1, 0.3, core_aspect=2.0, core_angle_deg=30.0)
    plot_trajectories([(_trajectory_result(), g, "ellipse")], tmp_path / "t.png")
    (fig,) = kept_figures()
    (ax,) = fig.axes
    (core,) = _filled(ax)
    expected = Core(0.3, 2.0, 30.0).outline()
    np.testing.assert_allclose(core[: len(expected)], expected, atol=1e-12)
    assert np.hypot(*core.T).min() == pytest.approx(0.15, rel=1e-3)  # the short semi-axis
    ends = {
        tuple(np.round(line.get_xydata()[-1], 9))
        for line in ax.get_lines()
        if len(line.get_xdata()) == 2
    }
    for angle in (30.0, 130.0):  # the start, and turned by 100 degrees
        end = 0.3 * np.array([math.cos(math.radians(angle)), math.sin(math.radians(angle))])
        assert tuple(np.round(end, 9)) in ends


def test_several_cores_each_at_its_centre_and_moved() -> None:
    """Placed cores are drawn each at its centre and angle; a step log's placement moves them."""
    from hypoflow.fe.geometry import Core, EllipseWithCore
    from hypoflow.output.figures import core_outlines, placement_of, start_placement

    cores = (Core(0.15, 2.0, 30.0, (0.45, 0.0)), Core(0.1, 1.0, 0.0, (-0.45, 0.1)))
    g = EllipseWithCore(1.1, None, h=0.05, placed_cores=cores)
    drawn = core_outlines(g)
    for core, drawing in zip(cores, drawn, strict=True):
        np.testing.assert_allclose(drawing.outline[:-1], core.outline(), atol=1e-12)
        np.testing.assert_allclose(drawing.centre, core.centre)
    record = {"step": 3, "core_angle_deg": 50.0, "cores": [[0.4, 0.1, 50.0], [-0.4, 0.0, 20.0]]}
    placement = placement_of(record, start_placement(g))
    moved = core_outlines(g, placement)
    np.testing.assert_allclose(
        moved[0].outline[:-1], Core(0.15, 2.0, 50.0, (0.4, 0.1)).outline(), atol=1e-12
    )
    np.testing.assert_allclose(moved[1].centre, (-0.4, 0.0))
    np.testing.assert_allclose(
        moved[0].radius_end,
        (0.4 + 0.15 * math.cos(math.radians(50)), 0.1 + 0.15 * math.sin(math.radians(50))),
    )
    # one core that only turns: the log's core_angle_deg at the start's centre
    single = EllipseWithCore(1.1, 0.3, core_aspect=3.0, core_angle_deg=10.0)
    (turned,) = placement_of({"core_angle_deg": 70.0, "cores": None}, start_placement(single))
    assert turned == (0.0, 0.0, 70.0)


def test_user_mesh_outline_and_turned_cores(tmp_path: Path, kept_figures) -> None:
    """A user's domain: its outer curve through its nodes, its cores' own outlines, a core that
    turned by θ turned about its centre by θ."""
    from hypoflow.fe.user_mesh import CoreOutline, UserDomain
    from hypoflow.output.figures import _outline, core_outlines, outer_curve

    t = np.linspace(0, 2 * np.pi, 64, endpoint=False)
    outer = np.column_stack([1.3 * np.cos(t), np.sin(t)])
    square = np.array([[0.1, -0.05], [0.1, 0.05], [-0.1, 0.05], [-0.1, -0.05]])
    core = CoreOutline(2, "core", (0.5, 0.0), 0.02, square + (0.5, 0.0))
    g = UserDomain("d.msh", 1.0, outer, (core,), None)
    np.testing.assert_allclose(outer_curve(g)[:-1], outer)
    (start,) = core_outlines(g)
    np.testing.assert_allclose(start.outline[:-1], square + (0.5, 0.0))
    (turned,) = core_outlines(g, [(0.5, 0.0, 90.0)])
    np.testing.assert_allclose(
        turned.outline[:-1], square[:, ::-1] * (-1, 1) + (0.5, 0.0), atol=1e-12
    )
    np.testing.assert_allclose(turned.radius_end, (0.5, 0.1), atol=1e-12)
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    _outline(ax, g)
    (drawn,) = _filled(ax)
    np.testing.assert_allclose(drawn[:4], square + (0.5, 0.0))
    assert ax.get_xlim()[1] > 1.3


def test_run_core_angle_shows_every_core(tmp_path: Path, kept_figures) -> None:
    """core_angle.png of a run with several cores: a line for each core's angle from the log."""
    from hypoflow.output.figures import plot_run_core_angle

    records = [
        {
            "step": n,
            "omega": 0.01,
            "core_angle_deg": 30 + math.degrees(0.01 * n),
            "cores": [
                [0.45, 0.0, 30 + math.degrees(0.01 * n)],
                [-0.45, 0.0, math.degrees(0.02 * n)],
            ],
        }
        for n in range(1, 6)
    ]
    plot_run_core_angle(records, 100.0, tmp_path / "core_angle.png", "two", (30.0, 0.0))
    (fig,) = kept_figures()
    (ax,) = fig.axes
    labels = [text.get_text() for text in ax.get_legend().get_texts()]
    assert sum(label.startswith("core 1, evolving") for label in labels) == 1
    assert sum(label.startswith("core 2, evolving") for label in labels) == 1
    second = next(line for line in ax.get_lines() if line.get_label().startswith("core 2"))
    expected = math.degrees(0.02 * 5) - 360 * 5 / 100
    assert second.get_ydata()[-1] == pytest.approx(expected)
