"""The few tensor operations that the constitutive law is written against.

Each constitutive law (:mod:`hypoflow.laws`) is defined once, as a function of an
:class:`Algebra`.  With :data:`UFL` it builds a UFL expression for variational forms; with
:data:`NUMPY` it evaluates homogeneous states on 3×3 arrays.  The NumPy algebra accepts complex
arrays, so derivatives of the law are taken by the complex step (exact to round-off) from the
same definition, instead of by a second hand-written tangent that could drift.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import ufl

__all__ = ["Algebra", "NUMPY", "UFL"]


@dataclass(frozen=True)
class Algebra:
    """Tensor operations on 3×3 matrices and scalars, shared by UFL and NumPy."""

    name: str
    tr: Callable[[Any], Any]
    dot: Callable[[Any, Any], Any]
    sqrt: Callable[[Any], Any]
    ln: Callable[[Any], Any]
    exp: Callable[[Any], Any]
    sign: Callable[[Any], Any]
    identity: Callable[[], Any]
    as_matrix: Callable[[Any], Any]


UFL = Algebra(
    name="ufl",
    tr=ufl.tr,
    dot=ufl.dot,
    sqrt=ufl.sqrt,
    ln=ufl.ln,
    exp=ufl.exp,
    sign=ufl.sign,
    identity=lambda: ufl.Identity(3),
    as_matrix=ufl.as_matrix,
)

NUMPY = Algebra(
    name="numpy",
    tr=np.trace,
    dot=np.matmul,
    sqrt=np.sqrt,
    ln=np.log,
    exp=np.exp,
    sign=np.sign,
    identity=lambda: np.eye(3),
    as_matrix=np.array,
)
