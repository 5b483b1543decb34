"""The real (global, one-value) function space of the core's rotation ω.

``scifem.create_real_functionspace`` (0.6) builds the space's index map on ``MPI_COMM_WORLD``, so
it cannot serve a mesh on a sub-communicator (a sweep's groups: it hangs).  On such meshes the
same construction is made here on the mesh's own communicator: one degree of freedom, owned by
rank 0 of that communicator, a ghost on the others, every cell mapping to it.
"""

from __future__ import annotations

import basix
import basix.ufl
import dolfinx
import dolfinx.cpp as cpp
import numpy as np
import scifem
from mpi4py import MPI

__all__ = ["real_functionspace"]


def real_functionspace(mesh: dolfinx.mesh.Mesh) -> dolfinx.fem.FunctionSpace:
    """A scalar real space on ``mesh``, whatever its communicator."""
    if MPI.Comm.Compare(mesh.comm, MPI.COMM_WORLD) in (MPI.IDENT, MPI.CONGRUENT):
        return scifem.create_real_functionspace(mesh)
    comm = mesh.comm
    element = basix.create_element(
        basix.ElementFamily.P,
        mesh.basix_cell(),
        0,
        basix.LagrangeVariant.unset,
        basix.DPCVariant.unset,
        True,
    )
    ghosts = 0 if comm.rank == 0 else 1
    index_map = cpp.common.IndexMap(
        comm, 1 - ghosts, np.zeros(ghosts, dtype=np.int64), np.zeros(ghosts, dtype=np.int32)
    )
    layout = cpp.fem.ElementDofLayout(1, element.entity_dofs, element.entity_closure_dofs, [], [])
    tdim = mesh.topology.dim
    cells = mesh.topology.index_map(tdim).size_local + mesh.topology.index_map(tdim).num_ghosts
    dofmap = cpp.fem.DofMap(
        layout,
        index_map,
        1,
        cpp.graph.AdjacencyList_int32(
            np.zeros(cells, dtype=np.int32), np.arange(cells + 1, dtype=np.int32)
        ),
        1,
    )
    space = cpp.fem.FunctionSpace_float64(
        mesh._cpp_object, cpp.fem.FiniteElement_float64(element._e, 1, False), dofmap, []
    )
    return dolfinx.fem.FunctionSpace(
        mesh, basix.ufl.element("P", mesh.basix_cell(), 0, discontinuous=True), space
    )
