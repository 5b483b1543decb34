"""Evaluate a UFL expression of constants with DOLFINx, to compare against the NumPy path."""

from __future__ import annotations

from collections.abc import Callable

import dolfinx
import numpy as np
import ufl
from mpi4py import MPI

_mesh = dolfinx.mesh.create_unit_square(MPI.COMM_SELF, 1, 1)


def evaluate(build: Callable[..., ufl.core.expr.Expr], *arrays: np.ndarray) -> np.ndarray:
    """``build(*constants)`` compiled and evaluated once, each array entering as a Constant."""
    constants = [dolfinx.fem.Constant(_mesh, np.asarray(a, dtype=float)) for a in arrays]
    expr = build(*constants)
    compiled = dolfinx.fem.Expression(expr, np.zeros((1, 2)))
    values = compiled.eval(_mesh, np.array([0], dtype=np.int32))
    return values.reshape(expr.ufl_shape)
