"""Figures of the study (rank 0 only; matplotlib without a display)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from hypoflow.evolution.trajectories import TrajectoryResult
from hypoflow.fe.geometry import EllipseWithCore

__all__ = [
    "LEGEND_FONTSIZE",
    "core_outlines",
    "outer_curve",
    "placement_of",
    "plot_core_angle",
    "plot_sweep",
    "plot_trajectories",
]

#: the legends' font size, points (the axes' labels are 10)
LEGEND_FONTSIZE = 9
#: the most paths drawn in a panel: more turn the domain grey
MAX_PATHS = 9


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


#: a core's placement: its centre's x1, x2 and its long axis's angle from x1, degrees
Placement = tuple[float, float, float]


@dataclasses.dataclass(frozen=True)
class CoreDrawing:
    """One core as drawn: its closed outline (n + 1, 2), its centre and the end of its radius
    along the long axis (an elliptic core) or along its own x1 direction turned (a disc, a
    user's core)."""

    outline: np.ndarray
    centre: np.ndarray
    radius_end: np.ndarray


def outer_curve(g: Any, n: int = 400) -> np.ndarray:
    """The closed outer boundary (n + 1, 2): the ellipse, or a user mesh's outer curve through
    its nodes (:class:`hypoflow.fe.user_mesh.UserDomain`)."""
    if hasattr(g, "outer_nodes"):
        x = np.asarray(g.outer_nodes, dtype=float)[:, :2]
    else:
        t = np.linspace(0, 2 * np.pi, n, endpoint=False)
        x = np.column_stack([g.a * np.cos(t), g.b * np.sin(t)])
    return np.vstack([x, x[:1]])


def _rotation(angle_deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(angle_deg)), math.sin(math.radians(angle_deg))
    return np.array([[c, -s], [s, c]])


def core_outlines(g: Any, placement: Sequence[Placement] | None = None) -> list[CoreDrawing]:
    """Every core of ``g`` (the built-in domain's :class:`~hypoflow.fe.geometry.Core`, or a user
    mesh's :class:`~hypoflow.fe.user_mesh.CoreOutline`) at its placement: the start's, or
    ``placement`` (per core the step log's ``[x1, x2, angle_deg]``, :func:`placement_of`). A user
    core's angle is its turn from the start (it starts at 0): its outline is turned by it about
    its centre."""
    drawings = []
    for i, core in enumerate(g.cores):
        if hasattr(core, "semi_axes"):  # a built-in core: an ellipse (a disc: aspect 1)
            b = g.b
            x1, x2, angle = (
                (core.centre[0] * b, core.centre[1] * b, core.angle_deg)
                if placement is None
                else placement[i]
            )
            moved = dataclasses.replace(core, centre=(x1 / b, x2 / b))
            outline = moved.outline(b, angle_deg=angle)
            long, _ = core.semi_axes(b)
        else:  # a user's core: its outline from the mesh, turned and moved as a rigid body
            start = np.asarray(core.centre, dtype=float)
            x1, x2, angle = (start[0], start[1], 0.0) if placement is None else placement[i]
            relative = np.asarray(core.outline, dtype=float)[:, :2] - start
            outline = relative @ _rotation(angle).T + (x1, x2)
            long = float(np.max(relative[:, 0]))  # its reach along its own x1 direction
        centre = np.array([x1, x2], dtype=float)
        direction = _rotation(angle) @ np.array([1.0, 0.0])
        drawings.append(
            CoreDrawing(np.vstack([outline, outline[:1]]), centre, centre + long * direction)
        )
    return drawings


def placement_of(record: dict, start: Sequence[Placement]) -> list[Placement]:
    """The cores' placement after the step of the step log's ``record``: its ``cores`` (several
    or translating cores), else the first core's ``core_angle_deg`` at the ``start`` centres."""
    if record.get("cores"):
        return [(float(x1), float(x2), float(angle)) for x1, x2, angle in record["cores"]]
    placed = list(start)
    if placed and record.get("core_angle_deg") is not None:
        placed[0] = (placed[0][0], placed[0][1], float(record["core_angle_deg"]))
    return placed


def start_placement(g: Any) -> list[Placement]:
    """The cores' placement at the start (a user's cores at angle 0)."""
    return [
        (float(d.centre[0]), float(d.centre[1]), float(getattr(core, "angle_deg", 0.0)))
        for d, core in zip(core_outlines(g), g.cores, strict=True)
    ]


def _outline(ax, g: Any, placement: Sequence[Placement] | None = None) -> list[CoreDrawing]:
    """The outer boundary, and every core filled at its placement; returns the cores drawn."""
    outer = outer_curve(g)
    ax.plot(outer[:, 0], outer[:, 1], "k", lw=1)
    drawings = core_outlines(g, placement)
    for core in drawings:
        ax.fill(core.outline[:, 0], core.outline[:, 1], color="0.8", zorder=0)
    ax.set_aspect("equal")
    low, high = outer.min(axis=0), outer.max(axis=0)
    margin = 0.05 * (high - low) / 2
    ax.set_xlim(low[0] - margin[0], high[0] + margin[0])
    ax.set_ylim(low[1] - margin[1], high[1] + margin[1])
    ax.set_xlabel("x1 / b")
    ax.set_ylabel("x2 / b")
    return drawings


def drawn_paths(count: int, most: int = MAX_PATHS) -> np.ndarray:
    """The indices of the points whose paths are drawn: at most ``most``, evenly along the line
    and with both ends."""
    return np.unique(np.round(np.linspace(0, count - 1, min(count, most))).astype(int))


def draw_trajectories(ax, result: TrajectoryResult, g: Any, title: str) -> None:
    """Paths (grey, of at most :data:`MAX_PATHS` of the points, evenly along the line: all of
    them turn the domain grey), the initially straight line of points and its images at each
    snapshot, the cores as they are at the start (an elliptic core turned to its angle, each at
    its centre) and the first core's radius along its long axis at the start and at each
    snapshot's core angle (its turn since the start)."""
    drawings = _outline(ax, g)
    start = start_placement(g)
    paths = result.paths
    shown = drawn_paths(paths.shape[1])
    for n, i in enumerate(shown):
        label = f"paths of {len(shown)} of the {paths.shape[1]} points" if n == 0 else None
        ax.plot(paths[:, i, 0], paths[:, i, 1], color="0.6", lw=0.3, alpha=0.6, label=label)
    colours = ["C0", "C3", "C2", "C1"]
    ax.plot(
        result.initial[:, 0], result.initial[:, 1], "o-", color="k", ms=2.5, lw=1, label="start"
    )
    for (cycle, x), colour in zip(sorted(result.snapshots.items()), colours, strict=False):
        ax.plot(x[:, 0], x[:, 1], "o-", color=colour, ms=2.5, lw=1, label=f"after {cycle} cycle(s)")
        if drawings:
            x1, x2, angle = start[0]
            turned = [(x1, x2, angle + math.degrees(result.core_angle[cycle])), *start[1:]]
            _radius(ax, core_outlines(g, turned)[0], colour)
    if drawings:
        _radius(ax, drawings[0], "k")
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=LEGEND_FONTSIZE, loc="lower left", framealpha=0.85)


def _radius(ax, core: CoreDrawing, colour: str) -> None:
    ax.plot(
        [core.centre[0], core.radius_end[0]],
        [core.centre[1], core.radius_end[1]],
        color=colour,
        lw=2,
    )


def plot_trajectories(
    results: Sequence[tuple[TrajectoryResult, EllipseWithCore | Any, str]],
    path: Path,
    columns: int | None = None,
) -> None:
    """One panel per result, ``columns`` to a row (default: all in one row)."""
    plt = _pyplot()
    columns = columns or len(results)
    rows = -(-len(results) // columns)
    fig, axes = plt.subplots(rows, columns, figsize=(5.2 * columns, 4.6 * rows), squeeze=False)
    for ax, (result, g, title) in zip(axes.ravel(), results, strict=False):
        draw_trajectories(ax, result, g, title)
    for ax in axes.ravel()[len(results) :]:
        ax.set_visible(False)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def relative_core_angle_deg(core_angle: dict[int, float]) -> tuple[np.ndarray, np.ndarray]:
    """Cycles (with 0) and the core's angle relative to the loading, ``core angle − 2π·cycles``,
    in degrees: 360 (k − 1) per cycle for a frozen field; > 0: the core leads, < 0: it lags."""
    cycles = np.array([0, *sorted(c for c in core_angle if c != 0)], dtype=float)
    angles = np.array([0.0, *[core_angle[int(c)] for c in cycles[1:]]])
    return cycles, np.degrees(angles - 2 * math.pi * cycles)


#: what :func:`plot_core_angle` draws, in its title
FROZEN_TITLE = (
    "the core's angle relative to the loading, extrapolated: the first step's field frozen\n"
    "over the cycles (slope 360 (k − 1)); the state does not evolve (an evolving run: hypoflow run)"
)


def plot_core_angle(results: Sequence[tuple[TrajectoryResult, str]], path: Path) -> None:
    """The core's angle relative to the loading, in degrees, cycle by cycle (slope 360 (k − 1)
    for a frozen field, which is what ``hypoflow paper`` follows, so the title says it is an
    extrapolation, :data:`FROZEN_TITLE`): above 0 the core leads the boundary, below it lags."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(10.4, 4.8))
    longest = 1.0
    markers = "osD^vP*X"
    for i, (result, label) in enumerate(results):
        cycles, relative = relative_core_angle_deg(result.core_angle)
        ax.plot(
            cycles,
            relative,
            "-",
            marker=markers[i % len(markers)],
            ms=4,
            lw=1.2,
            label=f"{label} ({relative[-1]:+.3g}° after {cycles[-1]:g} cycles)",
        )
        longest = max(longest, float(cycles.max()))
    ax.axhline(0.0, color="k", lw=0.9, label="boundary (k = 1)")
    ax.set_xlim(0, longest)
    ax.set_xlabel("loading cycles (boundary revolutions)")
    ax.set_ylabel("core angle − boundary angle, degrees\n(> 0: core leads)")
    ax.set_title(FROZEN_TITLE, fontsize=9)
    ax.grid(True, lw=0.4, color="0.85")
    # beside the axes: inside, the legend of nine cases covers their lines
    ax.legend(fontsize=LEGEND_FONTSIZE, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_core_angles_deg(
    records: Sequence[dict], steps_per_cycle: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cycles after each step of a run's log and the core's angle relative to the boundary, in
    degrees: turned by each step's own ω (evolving) and by the first step's ω (frozen)."""
    steps = np.array([0, *[r["step"] for r in records]], dtype=float)
    omega = np.array([0.0, *[r["omega"] for r in records]])
    boundary = 2 * math.pi * steps / steps_per_cycle
    evolving = np.degrees(np.cumsum(omega) - boundary)
    frozen = np.degrees(steps * (omega[1] if len(omega) > 1 else 0.0) - boundary)
    return steps / steps_per_cycle, evolving, frozen


def each_core_angle_deg(
    records: Sequence[dict], steps_per_cycle: float, start_deg: Sequence[float]
) -> tuple[np.ndarray, list[np.ndarray]] | None:
    """Cycles after each step and every core's angle relative to the boundary, in degrees, from
    the step log's ``cores`` (each core's ``[x1, x2, angle_deg]``) and the cores' angles at the
    start; None unless the log places several cores at every step."""
    count = len(start_deg)
    if count < 2 or not records or not all(len(r.get("cores") or ()) == count for r in records):
        return None
    steps = np.array([0, *[r["step"] for r in records]], dtype=float)
    boundary = 360.0 * steps / steps_per_cycle
    angles = [
        np.array([start_deg[i], *[r["cores"][i][2] for r in records]]) - start_deg[i] - boundary
        for i in range(count)
    ]
    return steps / steps_per_cycle, angles


def plot_run_core_angle(
    records: Sequence[dict],
    steps_per_cycle: float,
    path: Path,
    title: str,
    start_angles_deg: Sequence[float] = (),
) -> None:
    """The core's angle relative to the loading over a run: the evolving state's ω step by step
    beside the first step's ω frozen (what `hypoflow paper` draws); with several cores (their
    angles at the start ``start_angles_deg``), every core's angle from the step log."""
    plt = _pyplot()
    cycles, evolving, frozen = run_core_angles_deg(records, steps_per_cycle)
    fig, ax = plt.subplots(figsize=(7.2, 4.4))
    each = each_core_angle_deg(records, steps_per_cycle, start_angles_deg)
    if each is None:
        ax.plot(
            cycles,
            evolving,
            "-",
            color="C0",
            lw=1.4,
            label=f"evolving state ({evolving[-1]:+.3g}°)",
        )
    else:
        for i, angle in enumerate(each[1]):
            ax.plot(
                each[0],
                angle,
                "-",
                color=f"C{(0, 1, 2, 4, 5, 6, 7, 8, 9)[i % 9]}",
                lw=1.4,
                label=f"core {i + 1}, evolving state ({angle[-1]:+.3g}°)",
            )
    ax.plot(
        cycles,
        frozen,
        "--",
        color="C3",
        lw=1.2,
        label=("core 1, " if each is not None else "")
        + f"first step's field, frozen ({frozen[-1]:+.3g}°)",
    )
    ax.axhline(0.0, color="k", lw=0.9, label="boundary (k = 1)")
    ax.set_xlabel(f"loading cycles ({steps_per_cycle:.1f} steps a cycle)")
    ax.set_ylabel("core angle − boundary angle, degrees\n(> 0: core leads)")
    ax.set_title(title, fontsize=9)
    ax.grid(True, lw=0.4, color="0.85")
    ax.legend(fontsize=LEGEND_FONTSIZE, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_sweep(rows: Sequence[dict], path: Path, title: str) -> None:
    """k(a/b, r/b): filled contours when both lists have two or more values, else a line."""
    plt = _pyplot()
    a = sorted({r["a_over_b"] for r in rows})
    rr = sorted({r["r_over_b"] for r in rows})
    k = np.full((len(rr), len(a)), np.nan)
    for r in rows:
        if r.get("reduction_coefficient") is not None:
            k[rr.index(r["r_over_b"]), a.index(r["a_over_b"])] = r["reduction_coefficient"]
    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    if len(a) > 1 and len(rr) > 1:
        from matplotlib.ticker import MaxNLocator

        # levels at round steps (1, 2 or 5 times a power of ten), so the bar's ticks are round
        levels = MaxNLocator(nbins=20, steps=[1, 2, 5, 10]).tick_values(
            float(np.nanmin(k)), float(np.nanmax(k))
        )
        shade = ax.contourf(a, rr, k, levels=levels, cmap="viridis")
        lines = ax.contour(a, rr, k, levels=levels[::2], colors="k", linewidths=0.5)
        ax.clabel(lines, fontsize=8)
        fig.colorbar(shade, ax=ax, label="k", ticks=levels[::2])
        failed = np.isnan(k)
        A, R = np.meshgrid(a, rr)
        ax.plot(A[failed], R[failed], "rx", label="failed")
        ax.set_xlabel("a/b")
        ax.set_ylabel("r/b")
    else:
        x, label = (a, "a/b") if len(a) > 1 else (rr, "r/b")
        ax.plot(x, k.ravel(), "o-")
        ax.set_xlabel(label)
        ax.set_ylabel("k")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
