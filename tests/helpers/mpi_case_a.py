"""k of case A on a coarse mesh for both media, and for the regularised medium with each linear
solver, printed as JSON by rank 0 (run by test_mpi.py)."""

import json

from mpi4py import MPI

from hypoflow.fe.geometry import EllipseWithCore, build_mesh
from hypoflow.fe.media import Hypoplastic, Viscous
from hypoflow.fe.problem import CoreProblem
from hypoflow.homogeneous.steady import solve_steady_state


def case_a_k() -> dict[str, float]:
    g = EllipseWithCore(1.1, 0.21, h=0.15, h_core=0.04)
    mesh, _, facets = build_mesh(g)
    state = solve_steady_state(1.1, -0.020).state
    media = [Viscous(), Hypoplastic.from_state(mesh, state, delta=1e-8)]
    k = {
        m.name: CoreProblem(mesh, facets, g, m, d=0.01).solve().reduction_coefficient for m in media
    }
    regularised = Hypoplastic.from_state(mesh, state, delta=1e-8, length=0.05)
    for solver in ("direct", "iterative"):
        problem = CoreProblem(mesh, facets, g, regularised, d=0.01, linear_solver=solver)
        k[f"regularised_{solver}"] = problem.solve().reduction_coefficient
        problem.destroy()
    return k


if __name__ == "__main__":
    k = case_a_k()
    if MPI.COMM_WORLD.rank == 0:
        print(json.dumps({"ranks": MPI.COMM_WORLD.size, **k}))
