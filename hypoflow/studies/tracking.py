"""Material points carried through the evolving field of a run, beside the frozen first step
(docs/model.md §6–7).

`hypoflow paper` follows points through the increment field of one solved step, taken as steady (the
paper's Fig. 4).  A run has the field of every step: here the same points are moved by each step's
own increment, ``x ← x + Δu_n(x)`` with the core turning by that step's ω_n, and, in the same run,
by the first step's field frozen, so that the two pictures differ only by the evolution of the
state.  The machinery is the paper's (:class:`hypoflow.evolution.trajectories.Tracers`, explicit
Euler). Only in the paper frame: in the Lagrangian frame the mesh itself moves with the material.
"""

from __future__ import annotations

import time
from pathlib import Path

import dolfinx
import numpy as np
from mpi4py import MPI

from hypoflow.evolution.trajectories import Tracers, TrajectoryResult, major_semi_axis_points
from hypoflow.output.figures import plot_trajectories
from hypoflow.support.collective import on_rank0
from hypoflow.support.errors import InputError, check_range
from hypoflow.support.strictjson import dumps

__all__ = ["RunTracking"]

#: path samples kept per loading cycle (the paper study's)
SAMPLES_PER_CYCLE = 24
#: the cycles after which the paper shows its points (docs/model.md §6), drawn when reached
DRAWN_CYCLES = (1, 3, 6, 15)


class _Followed:
    """One set of tracers and what the figures need of it."""

    def __init__(
        self, field: dolfinx.fem.Function, driver, start: np.ndarray, omega: float
    ) -> None:
        problem = driver.problem
        self.field = field
        self.tracers = Tracers(field, problem.geometry, start, problem.d, omega / problem.d)
        self.snapshots: dict[int, np.ndarray] = {}
        self.core_angle: dict[int, float] = {}
        self.paths = [start]

    def result(
        self, summary: dict, start: np.ndarray, wall_s: float, end: np.ndarray, cycles: float
    ) -> TrajectoryResult:
        """For the figure: the snapshots of the paper's cycles (1, 3, 6, 15) and the end."""
        shown = {c: self.snapshots[c] for c in DRAWN_CYCLES if c in self.snapshots}
        angles = {c: self.core_angle[c] for c in shown}
        if not shown or max(shown) < cycles - 1e-9:
            end_cycles = round(cycles, 3)
            shown[end_cycles], angles[end_cycles] = end, self.tracers.core_angle
        shown = dict(sorted(shown.items())[-4:])  # the figure has four colours
        return TrajectoryResult(
            summary,
            start,
            shown,
            {c: angles[c] for c in shown},
            np.array(self.paths),
            self.tracers.counts,
            "euler",
            self.tracers.steps,
            wall_s,
            self.tracers.flags()[0],
        )


class RunTracking:
    """``count`` points of the major semi-axis followed through a run (collective: every rank
    calls every method), from the step the run starts at (step 0: the tracking needs the first
    step's field, so it is refused after a restart by the command line)."""

    @staticmethod
    def check(count: int, frame: str) -> None:
        """Refuse a count or a frame the tracking cannot follow (before any work)."""
        check_range("track_points", count, ge=2, le=10_000)
        if frame != "paper":
            raise InputError(
                "track_points needs the paper frame (in the lagrangian frame the mesh nodes are "
                "the material points)",
                "track_points",
            )

    def __init__(self, driver, count: int) -> None:
        self.check(count, driver.frame)
        self.driver = driver
        problem = driver.problem
        self.start = major_semi_axis_points(problem.geometry, count)
        self.per_cycle = problem.cycle_steps
        self.sample = max(1, int(self.per_cycle // SAMPLES_PER_CYCLE))
        self.evolving: _Followed | None = None
        self.frozen: _Followed | None = None
        self.wall_s = 0.0

    def after_step(self, record: dict) -> None:
        """Move the points by the step just made (``record``: its step-log row)."""
        begin = time.perf_counter()
        problem = self.driver.problem
        if self.evolving is None:
            V = problem.V
            fields = [
                dolfinx.fem.Function(V, name=name)
                for name in ("unit_increment", "first_unit_increment")
            ]
            for f in fields:
                f.x.array[:] = self.driver.du.x.array / problem.d
            self.evolving = _Followed(fields[0], self.driver, self.start, record["omega"])
            self.frozen = _Followed(fields[1], self.driver, self.start, record["omega"])
        else:
            self.evolving.field.x.array[:] = self.driver.du.x.array / problem.d
            self.evolving.tracers.omega = record["omega"]
        n = record["step"]
        for followed in (self.evolving, self.frozen):
            followed.tracers.step()
            if n % self.sample == 0:
                followed.paths.append(followed.tracers.positions())
            cycle = n / self.per_cycle
            if (
                abs(cycle - round(cycle)) * self.per_cycle < 0.5 and round(cycle) >= 1
            ):  # the step closest to a whole cycle
                followed.snapshots[round(cycle)] = followed.tracers.positions()
                followed.core_angle[round(cycle)] = followed.tracers.core_angle
        self.wall_s += time.perf_counter() - begin

    def write(self, directory: Path, summary: dict) -> list[str]:
        """``trajectories.png`` (frozen first step | evolving) and ``trajectories.json`` (the
        positions at each whole cycle and at the end; collective, rank 0 writes); the names."""
        if self.evolving is None:
            return []
        comm = self.driver.comm
        wall = comm.allreduce(self.wall_s, op=MPI.MAX)
        ends = {
            name: (followed, followed.tracers.positions())
            for name, followed in (("frozen_first_step", self.frozen), ("evolving", self.evolving))
        }
        g = self.driver.problem.geometry
        steps = self.driver.step_index
        cycles = steps / self.per_cycle
        results = {
            name: followed.result(summary, self.start, wall, end, cycles)
            for name, (followed, end) in ends.items()
        }
        panels = [
            (results["frozen_first_step"], g, f"first step's field, frozen ({cycles:.3g} cycles)"),
            (results["evolving"], g, f"each step's own field ({cycles:.3g} cycles)"),
        ]
        document = {
            "steps": steps,
            "cycles": cycles,
            "points": len(self.start),
            "start": self.start.tolist(),
            **{
                name: {
                    "end": end.tolist(),
                    "snapshots": {str(c): x.tolist() for c, x in followed.snapshots.items()},
                    "core_angle_rad": {str(c): a for c, a in followed.core_angle.items()},
                    "core_angle_end_rad": followed.tracers.core_angle,
                    "captured_by_core": followed.tracers.counts.captured_by_core,
                    "lost": followed.tracers.counts.lost,
                }
                for name, (followed, end) in ends.items()
            },
        }
        on_rank0(comm, _write, panels, document, Path(directory))
        return ["trajectories.png", "trajectories.json"]


def _write(panels, document: dict, directory: Path) -> None:
    plot_trajectories(panels, directory / "trajectories.png")
    (directory / "trajectories.json").write_text(dumps(document) + "\n")
