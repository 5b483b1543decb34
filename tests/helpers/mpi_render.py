"""Render a small solved case and the state after a one-step run on every rank of `mpirun -n 2`
(run by test_render.py); rank 0 prints the paths and its Xvfb's pid as JSON."""

import json
import sys
from pathlib import Path

from mpi4py import MPI

from hypoflow.evolution.driver import RunControls
from hypoflow.fe.case import CaseParameters, solve_case
from hypoflow.output import render
from hypoflow.studies.run import run


def main(directory: Path) -> None:
    comm = MPI.COMM_WORLD
    case = solve_case(CaseParameters(h=0.25, h_core=0.08, l_over_b=0.05), comm)
    (directory / "case").mkdir(parents=True, exist_ok=True)
    paths = render.render_case(case, directory / "case")
    case.problem.destroy()
    result = run(
        CaseParameters(h=0.25, h_core=0.08, l_over_b=0.0),
        RunControls(steps=1),
        directory / "run",
        comm=comm,
        progress=False,
    )
    paths += render.render_run_state(result.driver, result.out)
    result.driver.destroy()
    xvfb = render._xvfb.pid if render._xvfb is not None else None
    if comm.rank == 0:
        print(json.dumps({"ranks": comm.size, "paths": [str(p) for p in paths], "xvfb": xvfb}))


if __name__ == "__main__":
    main(Path(sys.argv[1]))
