"""Trajectories of case A (nonlocal, coarse) over one cycle; run under mpirun by the tests."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
from mpi4py import MPI

from hypoflow.fe.case import CaseParameters, solve_case
from hypoflow.studies.study import follow_points


def trajectories() -> dict:
    case = solve_case(CaseParameters(h=0.2, l_over_b=0.05))
    out: dict = {"ranks": MPI.COMM_WORLD.size}
    for integrator in ("euler", "rk4"):
        result = follow_points(case, (1,), points=21, integrator=integrator)
        out[integrator] = np.asarray(result.snapshots[1]).tolist()
        out[f"{integrator}_counts"] = dataclasses.asdict(result.counts)
    case.problem.destroy()
    return out


if __name__ == "__main__":
    result = trajectories()
    if MPI.COMM_WORLD.rank == 0:
        print(json.dumps(result))
