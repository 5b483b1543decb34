"""Final states of runs, comparable across runs; as a script (under mpirun), restart equality.

Two fresh runs may number (under MPI: partition) their meshes differently, so states are compared
point by point after sorting the quadrature points by their coordinates.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import dolfinx
import numpy as np
import ufl
from mpi4py import MPI

from hypoflow.evolution.checkpoint import CheckpointStore, find_checkpoints
from hypoflow.evolution.state import MaterialState


def sorted_final_state(out: Path, comm: MPI.Comm = MPI.COMM_WORLD) -> np.ndarray:
    """(σ11, σ22, σ12, σ33, e) at every quadrature point of the newest checkpoint, sorted by the
    point's coordinates (on every rank)."""
    store = CheckpointStore.open(find_checkpoints(out), comm)
    mesh, _ = store.read_mesh()
    state = MaterialState(mesh)
    store.read(store.last_step, state.functions())
    cells = np.arange(mesh.topology.index_map(2).size_local, dtype=np.int32)
    x = (
        dolfinx.fem.Expression(ufl.SpatialCoordinate(mesh), state.points)
        .eval(mesh, cells)
        .reshape(-1, 2)
    )
    dofs = state.void_ratio.function_space.dofmap.list[cells].ravel()
    values = np.hstack(
        [state.sigma.x.array.reshape(-1, 4)[dofs], state.void_ratio.x.array[dofs, None]]
    )
    x, values = np.concatenate(comm.allgather(x)), np.concatenate(comm.allgather(values))
    order = np.lexsort((np.round(x[:, 1], 9), np.round(x[:, 0], 9)))
    return values[order]


def main(directory: Path) -> None:
    from hypoflow.evolution.driver import RunControls
    from hypoflow.fe.case import CaseParameters
    from hypoflow.studies.run import run

    comm = MPI.COMM_WORLD
    p = CaseParameters(h=0.2, l_over_b=0.05)
    report: dict = {"ranks": comm.size}
    for frame in ("paper", "lagrangian"):
        logs = {}
        for name, steps, restart in (("whole", 4, None), ("half", 2, None), ("rest", 4, "half")):
            result = run(
                p,
                RunControls(steps=steps, frame=frame, checkpoint_every=2),
                directory / f"{name}_{frame}",
                restart=None if restart is None else directory / f"{restart}_{frame}",
                progress=False,
            )
            result.driver.destroy()
            logs[name] = [r["reduction_coefficient"] for r in result.records]
        a = sorted_final_state(directory / f"whole_{frame}")
        b = sorted_final_state(directory / f"rest_{frame}")
        report[frame] = {
            "state_difference": float(np.abs(a - b).max()),
            "k_difference": max(
                abs(x - y) for x, y in zip(logs["whole"], logs["rest"], strict=True)
            ),
            "k": logs["whole"],
        }
    if comm.rank == 0:
        print(json.dumps(report))


if __name__ == "__main__":
    main(Path(sys.argv[1]))
