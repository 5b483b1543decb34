"""What a solved load step says about the medium: steadiness (docs/model.md §4) and strong
ellipticity.

Both are evaluated from the UFL expressions of the law itself, compiled once per problem as
:class:`dolfinx.fem.Expression` and evaluated at points of every local cell.
"""

from __future__ import annotations

from dataclasses import dataclass

import basix
import dolfinx
import numpy as np
import ufl
from mpi4py import MPI

from hypoflow.fe.media import Hypoplastic
from hypoflow.fe.problem import QUADRATURE_DEGREE, CoreProblem
from hypoflow.homogeneous.plane import sampled_min_det

__all__ = ["EllipticityMap", "Steadiness", "ellipticity_map", "steadiness", "steadiness_of"]


def _local_cells(mesh: dolfinx.mesh.Mesh) -> np.ndarray:
    return np.arange(mesh.topology.index_map(mesh.topology.dim).size_local, dtype=np.int32)


def _gather(comm: MPI.Comm, values: np.ndarray) -> np.ndarray:
    return np.concatenate(comm.allgather(values))


@dataclass(frozen=True)
class Steadiness:
    """``max`` and median over quadrature points and in-plane components of
    ``|Δσ̃_ij / d̃|``, ``Δσ̃ = Δσ/|σ33|``, ``d̃ = d/b`` (docs/model.md §4)."""

    max: float
    median: float


def steadiness_of(
    in_plane: np.ndarray, sigma33_mpa: float, d_over_b: float, comm: MPI.Comm
) -> Steadiness:
    """Steadiness of increments ``in_plane`` (rows Δσ11, Δσ22, Δσ12 at this rank's points;
    collective)."""
    everything = _gather(comm, np.abs(np.asarray(in_plane)).ravel() / (abs(sigma33_mpa) * d_over_b))
    return Steadiness(max=float(everything.max()), median=float(np.median(everything)))


def steadiness(
    problem: CoreProblem, sigma33_mpa: float, quadrature_degree: int = QUADRATURE_DEGREE
) -> Steadiness:
    """Steadiness of the step just solved, at the quadrature points of the forms (hypoplastic
    media; the liquid has no state to keep)."""
    medium = problem.medium
    if not isinstance(medium, Hypoplastic):
        raise TypeError("steadiness is defined for the hypoplastic medium")
    mesh = problem.mesh
    points, _ = basix.make_quadrature(basix.CellType.triangle, quadrature_degree)
    increment = dolfinx.fem.Expression(medium.stress(problem.grad_du, problem.extras), points)
    values = increment.eval(mesh, _local_cells(mesh)).reshape(-1, 2, 2)
    in_plane = np.stack([values[:, 0, 0], values[:, 1, 1], values[:, 0, 1]], axis=1)
    return steadiness_of(in_plane, sigma33_mpa, problem.d / problem.geometry.b, mesh.comm)


@dataclass(frozen=True)
class EllipticityMap:
    """Per cell: ``min_n det A(n) / σ33²`` of the condensed incremental tangent, and the normal."""

    min_det: dolfinx.fem.Function  # DG0
    normal_deg: dolfinx.fem.Function  # DG0, angle of the minimising n from x1
    lost_fraction: float  # area fraction of the cells with min det ≤ 0


def ellipticity_map(
    problem: CoreProblem,
    sigma33_mpa: float,
    samples: int = 180,
    points: np.ndarray | None = None,
    long_waves: bool = False,
) -> EllipticityMap:
    """Strong ellipticity of the tangent of the step just solved: per cell, the least over
    ``points`` (reference coordinates; default the midpoint, and the state's quadrature points
    when the state is a quadrature field, which can be evaluated nowhere else).

    The tangent is ``dΔσ/d∇Δu`` with the spin terms, linearised about the solved increment, and Δε33
    condensed by the plane-stress condition (as in
    :func:`hypoflow.homogeneous.plane.condensed_tangent`, here from ``ufl.diff`` of the same law).
    For the nonlocal medium λ is held: the tangent seen by waves much shorter than ℓ (the terms
    linear in D and the spin, docs/model.md §7); ``long_waves`` takes ‖D‖ of the increment
    instead of λ, the local law's tangent, the limit for waves much longer than ℓ: where that is
    lost, waves longer than about 100 ℓ are unstable and ℓ decides (§7 "Why it helps").  For the
    local law both are the same.
    """
    medium = problem.medium
    if not isinstance(medium, Hypoplastic):
        raise TypeError("the ellipticity map is defined for the hypoplastic medium")
    mesh = problem.mesh
    L = ufl.variable(problem.grad_du)
    d33 = ufl.variable(medium.d33(problem.grad_du, problem.extras))
    norm = None if long_waves else medium.norm_field(problem.extras)  # None: ‖D‖ of L and d33
    increment = medium.increment(L, d33, norm)
    points = np.array([[1.0 / 3.0, 1.0 / 3.0]]) if points is None else points
    cells = _local_cells(mesh)
    dL = (
        dolfinx.fem.Expression(ufl.diff(increment, L), points)
        .eval(mesh, cells)
        .reshape(-1, 3, 3, 2, 2)
    )
    d3 = (
        dolfinx.fem.Expression(ufl.diff(increment, d33), points).eval(mesh, cells).reshape(-1, 3, 3)
    )
    dd33_dL = -dL[:, 2, 2] / d3[:, 2, 2][:, None, None]
    C = dL[:, :2, :2] + np.einsum("cij,ckl->cijkl", d3[:, :2, :2], dd33_dL)
    det_at_points, theta_at_points = sampled_min_det(C, samples)
    worst = np.argmin(det_at_points.reshape(len(cells), -1), axis=1)
    det = det_at_points.reshape(len(cells), -1)[np.arange(len(cells)), worst]
    theta = theta_at_points.reshape(len(cells), -1)[np.arange(len(cells)), worst]

    Q0 = dolfinx.fem.functionspace(mesh, ("DG", 0))
    dofs = Q0.dofmap.list[cells, 0]  # DG0 dofs are numbered by the dofmap, not by cell index

    def cellwise(values: np.ndarray, name: str | None = None) -> dolfinx.fem.Function:
        f = dolfinx.fem.Function(Q0, name=name)
        f.x.array[dofs] = values
        f.x.scatter_forward()
        return f

    min_det = cellwise(det / sigma33_mpa**2, "ellipticity_min_det")
    normal = cellwise(np.degrees(theta), "ellipticity_normal_deg")
    lost = cellwise((det <= 0).astype(float))
    dx = ufl.dx(domain=mesh)
    area_lost = mesh.comm.allreduce(dolfinx.fem.assemble_scalar(dolfinx.fem.form(lost * dx)))
    area = mesh.comm.allreduce(dolfinx.fem.assemble_scalar(dolfinx.fem.form(1.0 * dx)))
    return EllipticityMap(min_det=min_det, normal_deg=normal, lost_fraction=float(area_lost / area))
