"""Write the meshes of the study cases (docs/model.md §6) for ParaView, from the one geometry
definition in :mod:`hypoflow.fe.geometry`.

    ./in-env python3 meshes/write_meshes.py --h 0.05 --out results/meshes
    ./in-env mpirun -n 2 python3 meshes/write_meshes.py          # built on rank 0, distributed
"""

from __future__ import annotations

import argparse
from pathlib import Path

import dolfinx.io
from mpi4py import MPI

from hypoflow.fe.case import STUDY_CASES
from hypoflow.fe.geometry import EllipseWithCore, build_mesh


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--h", type=float, default=0.1, help="bulk element size / b (default 0.1)")
    parser.add_argument(
        "--h-core", type=float, default=None, help="size on the core / b (default h/4)"
    )
    parser.add_argument("--out", type=Path, default=Path("results/meshes"))
    args = parser.parse_args()
    comm = MPI.COMM_WORLD
    for name, (a_over_b, r_over_b) in STUDY_CASES.items():
        geometry = EllipseWithCore(a_over_b, r_over_b, h=args.h, h_core=args.h_core)
        mesh, _, facets = build_mesh(geometry, comm)
        mesh.topology.create_connectivity(1, 2)
        path = args.out / f"case_{name}_h{args.h:g}.xdmf"
        with dolfinx.io.XDMFFile(comm, path, "w") as xdmf:
            xdmf.write_mesh(mesh)
            xdmf.write_meshtags(facets, mesh.geometry)
        if comm.rank == 0:
            cells = mesh.topology.index_map(2).size_global
            print(f"case {name}: a/b = {a_over_b}, r/b = {r_over_b}: {cells} cells -> {path}")


if __name__ == "__main__":
    main()
