"""Cost of a load step (benchmarks/README.md): Newton iterations and time per iteration, warm (forms
compiled, first solve done), for the local law, the nonlocal medium and the liquid, case A.

    ./in-env python3 benchmarks/newton_cost.py
    ./in-env mpirun -n 2 python3 benchmarks/newton_cost.py
"""

from __future__ import annotations

import argparse
import time

from mpi4py import MPI

from hypoflow.fe.geometry import EllipseWithCore, build_mesh
from hypoflow.fe.media import Hypoplastic, Viscous
from hypoflow.fe.problem import CoreProblem
from hypoflow.homogeneous.steady import solve_steady_state
from hypoflow.support.errors import ConvergenceError


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--h", type=float, nargs="+", default=[0.045, 0.0225])
    parser.add_argument("--l-over-b", type=float, default=0.05)
    args = parser.parse_args()
    comm = MPI.COMM_WORLD
    state = solve_steady_state(1.1, -0.020).state
    d = 0.01
    for h in args.h:
        g = EllipseWithCore(1.1, 0.21, h=h, h_core=h / 4)
        mesh, _, facets = build_mesh(g, comm)
        media = {
            "local": lambda mesh=mesh: Hypoplastic.from_state(mesh, state, delta=1e-6 * d),
            f"nonlocal l/b={args.l_over_b:g}": lambda mesh=mesh: Hypoplastic.from_state(
                mesh, state, delta=1e-6 * d, length=args.l_over_b
            ),
            "viscous": Viscous,
        }
        for name, make in media.items():
            problem = CoreProblem(mesh, facets, g, make(), d=d)
            try:
                problem.solve()  # warm: JIT, sparsity, MUMPS analysis
            except ConvergenceError:
                pass
            for u in problem.problem.u:
                u.x.array[:] = 0.0
            start = time.perf_counter()
            try:
                result = problem.solve()
            except ConvergenceError as exc:
                if comm.rank == 0:
                    print(
                        f"h = {h:g}, {name:>18}: {problem.dofs:7d} DOFs: {str(exc)[:90]}",
                        flush=True,
                    )
                continue
            wall = comm.allreduce(time.perf_counter() - start, op=MPI.MAX)
            if comm.rank == 0:
                its = result.newton.iterations
                print(
                    f"h = {h:g}, {name:>18}: {problem.dofs:7d} DOFs, {comm.size} rank(s): {its} "
                    f"Newton iterations, {wall:.2f} s, {wall / max(its, 1):.2f} s/iteration, k = "
                    f"{result.reduction_coefficient:.6f}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
