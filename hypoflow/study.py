"""The study of docs/model.md §6: each case and medium solved, its material points followed over cycles.

One loading cycle is P/d steps (one revolution of a boundary point; 2π b/d for the Kepler
condition); the core turns by ω per step, so after n steps its angle is n ω and the boundary's is
2π n / (P/d): their ratio is k.  What `hypoflow paper` and the trajectory demo run.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from mpi4py import MPI
from tqdm import tqdm

from hypoflow.case import CaseParameters, SolvedCase
from hypoflow.errors import InputError
from hypoflow.trajectories import Integrator, PointCounts, Tracers, major_semi_axis_points

__all__ = ["MEDIA", "PAPER_CYCLES", "MediumChoice", "TrajectoryResult", "case_parameters", "follow_points",
           "solve_columns"]

#: cycles after which the paper shows the points of each case (docs/model.md §6)
PAPER_CYCLES: dict[str, tuple[int, ...]] = {"A": (3, 15), "B": (1,), "C": (6,)}

#: the media of the study: the paper's law (ℓ = 0), the regularised one, the liquid
MEDIA: tuple[str, ...] = ("hypoplastic", "nonlocal", "viscous")
MediumChoice = str


def case_parameters(case: tuple[float, float], medium: MediumChoice, l_over_b: float, **kwargs) -> CaseParameters:
    """The parameters of one case for one of :data:`MEDIA`."""
    if medium not in MEDIA:
        raise InputError(f"media must be among {', '.join(MEDIA)} (got {medium!r})")
    a_over_b, r_over_b = case
    if medium == "viscous":
        return CaseParameters(a_over_b=a_over_b, r_over_b=r_over_b, medium="viscous", **kwargs)
    return CaseParameters(a_over_b=a_over_b, r_over_b=r_over_b, medium="hypoplastic",
                          l_over_b=l_over_b if medium == "nonlocal" else 0.0, **kwargs)


@dataclass
class TrajectoryResult:
    """Points followed in one solved case: snapshots at whole cycles and sampled paths."""

    summary: dict
    initial: np.ndarray  # (N, 2)
    snapshots: dict[int, np.ndarray]  # cycle -> (N, 2)
    core_angle: dict[int, float]  # cycle -> the core's angle, rad
    paths: np.ndarray  # (samples, N, 2)
    counts: PointCounts
    integrator: str
    steps: int
    trajectory_wall_s: float
    on_core: np.ndarray  # (N,) points that ended in the core

    def radial_drift(self, a: float, b: float) -> float:
        """Largest change of a point's elliptic radius √(x1²/a² + x2²/b²) from its start to the
        last snapshot: 0 for exact orbits of the Kepler flow; Euler's chords spiral outward."""
        def radius(x: np.ndarray) -> np.ndarray:
            return np.sqrt((x[:, 0] / a) ** 2 + (x[:, 1] / b) ** 2)

        free = ~self.on_core
        last = self.snapshots[max(self.snapshots)]
        return float(np.abs(radius(last[free]) - radius(self.initial[free])).max()) if free.any() else 0.0

    def table_row(self, a: float, b: float) -> dict:
        """The trajectory columns of the study's table, suffixed by the integrator."""
        suffix = f"_{self.integrator}"
        return {f"{key}{suffix}": value for key, value in {
            "cycles": max(self.snapshots), "steps": self.steps, "points": len(self.initial),
            "captured_by_core": self.counts.captured_by_core,
            "put_back_on_boundary": self.counts.put_back_on_boundary, "lost": self.counts.lost,
            "radial_drift": self.radial_drift(a, b), "trajectory_wall_s": self.trajectory_wall_s,
        }.items()}


def solve_columns(summary: dict) -> dict:
    """The solve columns of the study's table."""
    keys = ("a_over_b", "r_over_b", "medium", "l_over_b", "loading", "reduction_coefficient", "lag_deg_per_cycle",
            "steadiness_max", "steadiness_median", "newton_iterations", "h", "h_core", "cells", "dofs")
    return {**{k: summary[k] for k in keys}, "solve_wall_s": summary["wall_s"]}


def follow_points(case: SolvedCase, cycles: tuple[int, ...], points: int = 41, integrator: Integrator = "euler",
                  samples_per_cycle: int = 24, progress: bool = False) -> TrajectoryResult:
    """Follow ``points`` points of the major semi-axis through ``cycles`` loading cycles in the
    solved case's increment field (collective)."""
    problem = case.problem
    d = problem.d
    unit = problem.increment()
    unit.x.array[:] /= d
    start = major_semi_axis_points(problem.geometry, points)
    tracers = Tracers(unit, problem.geometry, start, d, problem.omega_value / d, integrator)
    per_cycle = problem.cycle_steps
    comm = problem.mesh.comm
    snapshots, core_angle, paths = {}, {}, [start]
    begin = time.perf_counter()
    bar = tqdm(total=max(cycles), unit="cycle", disable=not progress or comm.rank != 0, dynamic_ncols=True)
    sample = max(1, int(per_cycle // samples_per_cycle))
    for cycle in range(1, max(cycles) + 1):
        target = int(round(cycle * per_cycle))
        while tracers.steps < target:
            tracers.advance(min(sample - tracers.steps % sample, target - tracers.steps))
            if tracers.steps % sample == 0:
                paths.append(tracers.positions())
        if cycle in cycles:
            snapshots[cycle] = tracers.positions()
        core_angle[cycle] = tracers.core_angle
        bar.update(1)
    bar.close()
    wall = comm.allreduce(time.perf_counter() - begin, op=MPI.MAX)
    return TrajectoryResult(case.summary, start, snapshots, core_angle, np.array(paths), tracers.counts,
                            integrator, tracers.steps, wall, tracers.flags()[0])
