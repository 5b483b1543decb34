"""Coaxiality of stress and stretching in a solved load step (docs/model.md §11, the alignment
hypothesis).

Lavrikov (2002) argues that whether the free core leads or lags the loading (k > 1 or k < 1,
docs/model.md §6) depends on whether the stress and the strain rate are *aligned* (coaxial), as
they are in a viscous liquid (docs/model.md §8: σ = −pI + 2ηD).  This module measures the
misalignment: the angle between the principal axes of an in-plane stress deviator and those of
the in-plane stretching D of the step (docs/model.md §2, D = sym ∇Δu, an increment per step).

Three stresses are compared with D:

- ``state``: the state σ⁰, the stress at the start of the step (docs/model.md §4–5).  This is the
  physically meaningful one: the rate law (Eq. 3) relates the current stress T to the current D,
  and σ⁰ vs D is that pair; it does not depend on the load step d (the law is rate independent,
  docs/model.md §1 decision 5, and an angle is unchanged by a positive factor of D).  The liquid
  has no state (None), and an isotropic state (``initial="isotropic"``) has no axes: every
  direction is principal, and the angle is undefined (None), not 0.
- ``stress``: the stress after the step, σ⁰ + Δσ (the step is a backward-Euler step of the rate
  law, Eq. 13; the frictional wall measures its cone against the same total stress,
  docs/model.md §9).  It tends to σ⁰ vs D as d → 0 and differs from it by O(d ‖Δσ/d‖/‖σ⁰*‖):
  little near a steady state, but a state far from steady can turn by tens of degrees in one
  step of d = 0.01.  It is defined for an isotropic start (the axes are then those of Δσ).
- ``increment``: the stress increment Δσ of the step (the fixed-frame increment of Eq. 7, the spin
  terms Wσ − σW included): whether the medium's *response* is coaxial with D; independent of d.
  About an isotropic state every term of a hypoplastic law is a combination of I and D (and the
  spin terms vanish), so it is exactly 0° there.  For the liquid, whose stress is a function of
  the rate alone, the "increment" is its stress (:meth:`hypoflow.fe.media.Viscous.stress`) and the
  stress after the step is the same tensor.

Angles: for a symmetric 2×2 tensor A the major principal direction (largest eigenvalue, i.e. the
most tensile axis with tension positive, docs/model.md conventions) is at
θ(A) = ½ atan2(2A₁₂, A₁₁ − A₂₂) from x₁; it depends on the deviator only.  The misalignment of
A and B is θ(A) − θ(B) taken modulo 180° (axes have no sense) and folded to [0°, 90°]: 0° is
coaxial with the same order of the eigenvalues (σ* ∝ +D*, the liquid), 90° is coaxial with the
order reversed (σ* ∝ −D*).

Where the angle is evaluated: at the cell quadrature points of the forms
(:data:`hypoflow.fe.problem.QUADRATURE_DEGREE`), the points where the law is evaluated and where a
run keeps its state (a quadrature field can be evaluated nowhere else,
:mod:`hypoflow.evolution.state`). The angle is computed per point (not of cell-averaged tensors,
which would mix directions) and averaged over the cell with the quadrature weights times |det J|
(curved cells): the DG0 maps.

Where an angle is undefined: a deviator that vanishes (an isotropic stress point, D ≈ 0 in a
part that moves rigidly, or Δσ ≈ 0 where the state is steady) has no principal axes, and near
such a point its direction is decided by round-off and discretisation error.  A point counts for
an angle only where both deviators exceed ``threshold`` (default 1e-2) times their scale, the
scales of the step (absolute, so that a field that vanishes everywhere is not read as noise
with a direction): for D, the strain of a step d/b (docs/model.md §6); for the stresses σ⁰ and
σ⁰ + Δσ, |σ⁰₃₃| (the stress held along the axis, docs/model.md §2), and for Δσ, |σ⁰₃₃| d/b (the
normalisation of the steadiness, docs/model.md §4: a point counts where Δσ̃/d̃ ≳ threshold).  The
liquid's stress is 2ηD* plus a pressure: its scale is 2η d/b, so the liquid's points are those
of D.  Excluded points leave every mean and are reported as the *defined fraction* of the area;
a cell with no defined point is NaN in the map.  Two means over the defined points: by area, and
weighted by ‖D*‖, the norm of the in-plane deviator of D (where the medium hardly deforms, the
direction of its stress matters little for the flow).

Parallel: every sum runs over this rank's owned cells and is reduced over the communicator, so
the means are those of a serial run (to round-off of the summation order).
"""

from __future__ import annotations

from dataclasses import dataclass

import basix
import dolfinx
import numpy as np
import ufl
from mpi4py import MPI

from hypoflow.fe.media import Hypoplastic, Viscous
from hypoflow.fe.problem import QUADRATURE_DEGREE, CoreProblem

__all__ = [
    "ALIGNMENT_THRESHOLD",
    "ANGLES",
    "AlignmentMap",
    "alignment_map",
    "alignment_means",
    "alignment_summary",
    "deviator_norm",
    "misalignment_deg",
    "principal_angle_deg",
]

#: a deviator counts where its norm exceeds this fraction of its scale (the module's docstring)
ALIGNMENT_THRESHOLD = 1e-2

#: the stresses whose axes are compared with those of D (see the module's docstring)
ANGLES = ("state", "stress", "increment")


def principal_angle_deg(a11: np.ndarray, a22: np.ndarray, a12: np.ndarray) -> np.ndarray:
    """Direction of the major principal axis of the symmetric 2×2 tensor(s) A from x₁, degrees in
    (−90, 90]: ½ atan2(2A₁₂, A₁₁ − A₂₂)."""
    return np.degrees(0.5 * np.arctan2(2.0 * np.asarray(a12), np.asarray(a11) - np.asarray(a22)))


def deviator_norm(a11: np.ndarray, a22: np.ndarray, a12: np.ndarray) -> np.ndarray:
    """Frobenius norm of the in-plane deviator A − ½ tr(A) I of the symmetric 2×2 tensor(s) A."""
    return np.sqrt(0.5 * (np.asarray(a11) - np.asarray(a22)) ** 2 + 2.0 * np.asarray(a12) ** 2)


def misalignment_deg(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Angle between the principal axes of the symmetric 2×2 tensors ``A`` and ``B`` (arrays of
    shape (..., 2, 2)), degrees in [0, 90]: the difference of the major directions modulo 180°,
    folded at 90° (the module's docstring)."""
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    difference = principal_angle_deg(
        A[..., 0, 0], A[..., 1, 1], 0.5 * (A[..., 0, 1] + A[..., 1, 0])
    ) - principal_angle_deg(B[..., 0, 0], B[..., 1, 1], 0.5 * (B[..., 0, 1] + B[..., 1, 0]))
    difference = np.mod(difference, 180.0)
    return np.minimum(difference, 180.0 - difference)


@dataclass(frozen=True)
class AlignmentMap:
    """The misalignments of one solved step: per cell (DG0 maps, degrees, NaN where undefined)
    and their means over the domain (degrees; None where no point is defined).  Keys of the
    dicts: :data:`ANGLES` (``state`` absent for the liquid)."""

    maps: dict[str, dolfinx.fem.Function]
    area_mean_deg: dict[str, float | None]
    weighted_mean_deg: dict[str, float | None]  # weighted by ‖D*‖, the in-plane deviator of D
    defined_fraction: dict[str, float]  # of the area
    threshold: float


def _in_plane(A) -> ufl.core.expr.Expr:
    return ufl.as_vector([A[0, 0], A[1, 1], 0.5 * (A[0, 1] + A[1, 0])])


def _tensors(
    problem: CoreProblem,
) -> tuple[dict[str, ufl.core.expr.Expr], dict[str, ufl.core.expr.Expr]]:
    """(11, 22, 12) of D and of each stress of :data:`ANGLES`, as UFL of the solved unknowns (the
    medium's own stress increment, :mod:`hypoflow.fe.media`: no second statement of the law), and
    the scale each deviator is measured against (the module's docstring)."""
    medium = problem.medium
    strain = problem.d / problem.geometry.b
    increment = _in_plane(medium.stress(problem.grad_du, problem.extras))
    tensors = {"D": _in_plane(ufl.sym(problem.grad_du)), "increment": increment}
    scales = {"D": ufl.as_ufl(strain)}
    if isinstance(medium, Hypoplastic):
        state = _in_plane(medium.sigma)
        tensors.update(state=state, stress=state + increment)
        axial = abs(medium.sigma[2, 2])
        scales.update(stress=axial, state=axial, increment=axial * strain)
    elif isinstance(medium, Viscous):
        tensors["stress"] = increment  # the liquid's stress is its response to the rate
        scales.update(
            stress=ufl.as_ufl(2 * medium.eta * strain),
            increment=ufl.as_ufl(2 * medium.eta * strain),
        )
    else:
        raise TypeError(f"no alignment for the medium {medium.name!r}")
    return tensors, scales


def _matrix(c: np.ndarray) -> np.ndarray:
    """(..., 3) components (11, 22, 12) → (..., 2, 2) symmetric matrices."""
    return np.stack(
        [np.stack([c[..., 0], c[..., 2]], -1), np.stack([c[..., 2], c[..., 1]], -1)], -2
    )


def _global_sum(comm: MPI.Comm, value: float) -> float:
    return float(comm.allreduce(float(value), op=MPI.SUM))


def alignment_map(
    problem: CoreProblem,
    threshold: float = ALIGNMENT_THRESHOLD,
    quadrature_degree: int = QUADRATURE_DEGREE,
) -> AlignmentMap:
    """The misalignments of the step last solved by ``problem`` (collective; see the module's
    docstring for what is measured, where, and which points count)."""
    if not 0.0 <= threshold < 1.0:
        raise ValueError(f"threshold must be in [0, 1) (got {threshold!r})")
    mesh, comm = problem.mesh, problem.mesh.comm
    tensors, scales = _tensors(problem)
    names = [n for n in ("D", *ANGLES) if n in tensors]
    points, weights = basix.make_quadrature(basix.CellType.triangle, quadrature_degree)
    detJ = abs(ufl.JacobianDeterminant(mesh))
    # one compiled expression for every component: the law's UFL is compiled once
    packed = ufl.as_vector(
        [c for n in names for c in tensors[n]] + [scales[n] for n in names] + [detJ]
    )
    cells = np.arange(mesh.topology.index_map(mesh.topology.dim).size_local, dtype=np.int32)
    values = (
        dolfinx.fem.Expression(packed, points)
        .eval(mesh, cells)
        .reshape(len(cells), len(points), -1)
    )
    area_element = weights[None, :] * values[..., -1]  # (cells, points)
    component = {n: values[..., 3 * i : 3 * i + 3] for i, n in enumerate(names)}
    counts = {
        n: deviator_norm(c[..., 0], c[..., 1], c[..., 2])
        > threshold * values[..., 3 * len(names) + i]
        for i, (n, c) in enumerate(component.items())
    }
    norm_d = deviator_norm(*(component["D"][..., j] for j in range(3)))
    area = _global_sum(comm, area_element.sum())

    Q0 = dolfinx.fem.functionspace(mesh, ("DG", 0))
    dofs = Q0.dofmap.list[cells, 0]
    maps, area_mean, weighted_mean, defined_fraction = {}, {}, {}, {}
    for name in names[1:]:
        angle = misalignment_deg(_matrix(component[name]), _matrix(component["D"]))
        w = np.where(counts["D"] & counts[name], area_element, 0.0)
        wd = w * norm_d
        cell_weight = w.sum(axis=1)
        f = dolfinx.fem.Function(Q0, name=f"misalignment_{name}_deg")
        with np.errstate(invalid="ignore", divide="ignore"):
            f.x.array[dofs] = np.where(
                cell_weight > 0, (w * angle).sum(axis=1) / cell_weight, np.nan
            )
        f.x.scatter_forward()
        maps[name] = f
        total, total_d = _global_sum(comm, w.sum()), _global_sum(comm, wd.sum())
        area_mean[name] = _global_sum(comm, np.sum(w * angle)) / total if total > 0 else None
        weighted_mean[name] = (
            _global_sum(comm, np.sum(wd * angle)) / total_d if total_d > 0 else None
        )
        defined_fraction[name] = total / area
    return AlignmentMap(maps, area_mean, weighted_mean, defined_fraction, threshold)


def alignment_summary(problem: CoreProblem, threshold: float = ALIGNMENT_THRESHOLD) -> dict:
    """:func:`alignment_means` of :func:`alignment_map` (collective)."""
    return alignment_means(alignment_map(problem, threshold))


def alignment_means(m: AlignmentMap) -> dict:
    """The means of a map for a case summary (``hypoflow solve --json``): ``alignment_deg`` holds,
    for each stress of :data:`ANGLES`, the area mean and (``…_weighted``) the ‖D*‖-weighted mean;
    ``alignment_defined_fraction`` the fraction of the area where each angle is defined.  The
    liquid has no ``state``."""
    means = {}
    for name in m.area_mean_deg:
        means[name] = m.area_mean_deg[name]
        means[f"{name}_weighted"] = m.weighted_mean_deg[name]
    return {"alignment_deg": means, "alignment_defined_fraction": dict(m.defined_fraction)}
