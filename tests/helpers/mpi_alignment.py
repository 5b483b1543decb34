"""The alignment means of case A on a coarse mesh for both media, printed as JSON by rank 0 (run
by test_alignment.py under `mpirun -n 2`)."""

import json

from mpi4py import MPI

from hypoflow.fe.alignment import alignment_summary
from hypoflow.fe.geometry import EllipseWithCore, build_mesh
from hypoflow.fe.media import Hypoplastic, Viscous
from hypoflow.fe.problem import CoreProblem
from hypoflow.homogeneous.steady import solve_steady_state


def alignment_means() -> dict[str, dict[str, float]]:
    g = EllipseWithCore(1.1, 0.21, h=0.15, h_core=0.04)
    mesh, _, facets = build_mesh(g)
    state = solve_steady_state(1.1, -0.020).state
    means = {}
    for medium in (Viscous(), Hypoplastic.from_state(mesh, state, delta=1e-8)):
        problem = CoreProblem(mesh, facets, g, medium, d=0.01)
        problem.solve()
        summary = alignment_summary(problem)
        means[medium.name] = {
            **summary["alignment_deg"],
            **{
                f"{k}_defined_fraction": v for k, v in summary["alignment_defined_fraction"].items()
            },
        }
        problem.destroy()
    return means


if __name__ == "__main__":
    means = alignment_means()
    if MPI.COMM_WORLD.rank == 0:
        print(json.dumps({"ranks": MPI.COMM_WORLD.size, **means}))
