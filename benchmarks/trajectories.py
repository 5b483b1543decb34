"""Cost of following material points (case A, nonlocal l/b = 0.05, h = 0.1, d = 0.01 b).

    ./in-env python3 benchmarks/trajectories.py [--points 1000] [--cycles 15]
    ./in-env mpirun -n 2 python3 benchmarks/trajectories.py

1,000 points spread over the medium, 15 cycles (P/d = 660 steps a cycle: 9,902 steps), Euler and
RK4; then the vectorised sweep against a naive loop that locates and evaluates one point at a
time, on 100 points.  Prints one markdown row per measurement.  Timings, not a test.
"""

from __future__ import annotations

import argparse
import time

import dolfinx.geometry
import numpy as np
from mpi4py import MPI

from hypoflow.evolution.trajectories import Tracers
from hypoflow.fe.case import CaseParameters, solve_case


def spread_points(count: int, a: float, b: float, r: float, seed: int = 20021106) -> np.ndarray:
    """``count`` points uniformly in the ellipse outside the core (the same on every rank)."""
    rng = np.random.default_rng(seed)
    points = []
    while len(points) < count:
        x = rng.uniform([-a, -b], [a, b], size=(4 * count, 2))
        keep = ((x[:, 0] / a) ** 2 + (x[:, 1] / b) ** 2 < 0.98) & (
            np.hypot(x[:, 0], x[:, 1]) > 1.02 * r
        )
        points.extend(x[keep])
    return np.array(points[:count])


def naive_steps(unit, d: float, points: np.ndarray, steps: int) -> float:
    """Seconds per step of locating and evaluating one point at a time (serial only)."""
    mesh = unit.function_space.mesh
    tree = dolfinx.geometry.bb_tree(mesh, 2)
    x = np.hstack([points, np.zeros((len(points), 1))])
    start = time.perf_counter()
    for _ in range(steps):
        for i in range(len(x)):
            p = x[i : i + 1]
            cells = dolfinx.geometry.compute_colliding_cells(
                mesh, dolfinx.geometry.compute_collisions_points(tree, p), p
            )
            if len(cells.links(0)):
                x[i, :2] += d * unit.eval(p, cells.links(0)[:1])
    return (time.perf_counter() - start) / steps


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--points", type=int, default=1000)
    parser.add_argument("--cycles", type=int, default=15)
    args = parser.parse_args()
    comm = MPI.COMM_WORLD
    case = solve_case(CaseParameters(l_over_b=0.05))
    problem = case.problem
    unit = problem.increment()
    unit.x.array[:] /= problem.d
    g = problem.geometry
    steps = int(round(args.cycles * problem.cycle_steps))
    points = spread_points(args.points, g.a, g.b, g.r)
    if comm.rank == 0:
        print(
            "| points | integrator | steps | ranks | wall s | µs per point-step | lost | put back |"
        )
        print("|---|---|---|---|---|---|---|---|")
    for integrator in ("euler", "rk4"):
        tracers = Tracers(unit, g, points, problem.d, problem.omega_value / problem.d, integrator)
        comm.barrier()
        start = time.perf_counter()
        tracers.advance(steps)
        wall = comm.allreduce(time.perf_counter() - start, op=MPI.MAX)
        if comm.rank == 0:
            print(
                f"| {args.points} | {integrator} | {steps} | {comm.size} | {wall:.1f} "
                f"| {1e6 * wall / (steps * args.points):.2f} | {tracers.counts.lost} "
                f"| {tracers.counts.put_back_on_boundary} |",
                flush=True,
            )
    if comm.size == 1:
        few = points[:100]
        tracers = Tracers(unit, g, few, problem.d, problem.omega_value / problem.d, "euler")
        start = time.perf_counter()
        tracers.advance(200)
        vectorised = (time.perf_counter() - start) / 200
        naive = naive_steps(unit, problem.d, few, 20)
        print(
            f"\n100 points, Euler, one step: vectorised {1e3 * vectorised:.3f} ms, naive per-point "
            f"loop {1e3 * naive:.3f} ms: ratio {naive / vectorised:.1f}"
        )
    case.problem.destroy()


if __name__ == "__main__":
    main()
