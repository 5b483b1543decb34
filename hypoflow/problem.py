"""One load step of the medium around a free rigid core (docs/model.md §2–3, Eqs. 6–10).

Unknowns: the increment ``Δu = w + ω ψ`` (P2) with ``w = d τ`` on the outer ellipse and ``w = 0``
on the core, the medium's extra scalars (Δε33 and λ, or the pressure), the core's rotation increment
``ω`` in a real (global) space.  ``ψ`` is a fixed field equal to the rigid rotation ``(−x2, x1)``
on the core and zero on the outer boundary, so ``Δu = ω(−x2, x1)`` on the core (Eq. 9).  Testing
with ``v + μ ψ`` makes the ``μ``-equation

    ∫ Δσ : ∇ψ dx = ∮_core x × (Δσ n) ds = M = 0     (Eq. 10)

by the divergence theorem and equilibrium, whatever ψ is inside the domain.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import dolfinx
import dolfinx.fem.petsc
import numpy as np
import ufl
from petsc4py import PETSc

from hypoflow.errors import InputError, check_range
from hypoflow.geometry import CORE, OUTER, EllipseWithCore, outer_tangent
from hypoflow.kepler import kepler_velocity
from hypoflow.media import Medium
from hypoflow.realspace import real_functionspace
from hypoflow.solver import DEFAULT_NEWTON_SCHEME, BlockedNonlinearProblem, LinearSolve, NewtonReport

__all__ = ["QUADRATURE_DEGREE", "CoreProblem", "Loading", "Lift", "StepResult"]

#: Degree of the cell quadrature of every form: the points where the law is evaluated and where
#: the load-step driver keeps the state (:mod:`hypoflow.state`).
QUADRATURE_DEGREE = 4

Loading = Literal["constant-speed", "kepler"]
Lift = Literal["harmonic", "boundary"]


@dataclass(frozen=True)
class StepResult:
    """The global outcome of one step."""

    omega: float  # rotation increment of the core per step
    d: float
    cycle_steps: float  # steps per loading cycle (P/d for Eq. 8)
    newton: NewtonReport

    @property
    def reduction_coefficient(self) -> float:
        """``k = ω · (steps per cycle) / 2π``: core revolutions per loading cycle (docs/model.md §6)."""
        return self.omega * self.cycle_steps / (2 * math.pi)

    @property
    def lag_deg_per_cycle(self) -> float:
        """How far the core falls behind one revolution per loading cycle, degrees (< 0: it leads)."""
        return 360.0 * (1.0 - self.reduction_coefficient)


def pace(lag_deg_per_cycle: float) -> str:
    """``the core lags by 1.616° per loading cycle`` / ``leads by …``: the sign in words."""
    if lag_deg_per_cycle >= 5e-4:
        return f"the core lags by {lag_deg_per_cycle:.3f}° per loading cycle"
    if lag_deg_per_cycle <= -5e-4:
        return f"the core leads by {-lag_deg_per_cycle:.3f}° per loading cycle"
    return "the core keeps pace with the loading (to 0.001° per cycle)"


class CoreProblem:
    """The incremental boundary-value problem of one load step, compiled once.

    ``medium`` is built on ``mesh`` (see :func:`hypoflow.media`); ``loading`` is Eq. (8), the
    constant-speed tangential increment ``d τ``, or Eq. (1), the Kepler field
    ``(d/b)(−(a/b) x2, (b/a) x1)``; ``lift`` chooses ψ (results must not depend on it).
    Without a core (``geometry.r_over_b is None``) there is no ω.
    """

    def __init__(
        self,
        mesh: dolfinx.mesh.Mesh,
        facet_tags: dolfinx.mesh.MeshTags,
        geometry: EllipseWithCore,
        medium: Medium,
        d: float = 0.01,
        loading: Loading = "constant-speed",
        lift: Lift = "harmonic",
        petsc_options: dict | None = None,
        rtol: float = 1e-10,
        atol: float = 0.0,
        newton_scheme: str = DEFAULT_NEWTON_SCHEME,
    ) -> None:
        self.mesh, self.geometry, self.medium = mesh, geometry, medium
        self._facet_tags = facet_tags
        self.d = check_range("d", d, gt=0.0)
        if loading not in ("constant-speed", "kepler"):
            raise InputError(f"loading must be 'constant-speed' or 'kepler' (got {loading!r})")
        self.loading = loading
        self.has_core = geometry.r_over_b is not None

        self.V = dolfinx.fem.functionspace(mesh, ("Lagrange", 2, (2,)))
        self.w = dolfinx.fem.Function(self.V, name="w")
        self.extras = [
            dolfinx.fem.Function(dolfinx.fem.functionspace(mesh, element), name=name)
            for name, element in medium.extra_fields(mesh)
        ]
        v = ufl.TestFunction(self.V)
        extra_tests = [ufl.TestFunction(f.function_space) for f in self.extras]

        fdim = mesh.topology.dim - 1
        outer_dofs = dolfinx.fem.locate_dofs_topological(self.V, fdim, facet_tags.find(OUTER))
        self.g = dolfinx.fem.Function(self.V, name="outer_increment")
        self.g.interpolate(self._outer_increment)
        bcs = [dolfinx.fem.dirichletbc(self.g, outer_dofs)]
        self._lift: tuple | None = None

        du = self.w
        unknowns = [self.w, *self.extras]
        if self.has_core:
            core_dofs = dolfinx.fem.locate_dofs_topological(self.V, fdim, facet_tags.find(CORE))
            bcs.append(dolfinx.fem.dirichletbc(np.zeros(2), core_dofs, self.V))
            self.psi = self._rotation_lift(lift, outer_dofs, core_dofs)
            R = real_functionspace(mesh)
            self.omega = dolfinx.fem.Function(R, name="omega")
            mu = ufl.TestFunction(R)
            du = self.w + self.omega * self.psi
            unknowns.append(self.omega)
        self.du = du
        self.grad_du = ufl.grad(du)

        sigma = medium.stress(self.grad_du, self.extras)
        dx = ufl.Measure("dx", domain=mesh, metadata={"quadrature_degree": QUADRATURE_DEGREE})
        F = [ufl.inner(sigma, ufl.grad(v)) * dx]
        F += [r * dx for r in medium.extra_residuals(self.grad_du, self.extras, extra_tests)]
        if self.has_core:
            F.append(ufl.inner(sigma, ufl.grad(self.psi)) * mu * dx)
        options = dict(petsc_options or {})
        if medium.name == "viscous":
            # singular but consistent (the pressure's constant): MUMPS' null-pivot detection
            # together with the null space attached to the matrix
            options = {"mat_mumps_icntl_24": 1, "mat_mumps_icntl_25": 0, **options}
        self.problem = BlockedNonlinearProblem(
            F, unknowns, bcs=bcs, petsc_options=options, rtol=rtol, atol=atol, newton_scheme=newton_scheme
        )
        if medium.name == "viscous":
            self.problem.A.setNullSpace(self._pressure_nullspace(unknowns))
        self.dofs = sum(u.function_space.dofmap.index_map.size_global * u.function_space.dofmap.index_map_bs
                        for u in unknowns)

    # -- boundary data
    def _outer_increment(self, x: np.ndarray) -> np.ndarray:
        g = self.geometry
        if self.loading == "kepler":
            return (self.d / g.b) * kepler_velocity(x.T, g.a_over_b).T
        return self.d * outer_tangent(x, g.a, g.b)

    @property
    def cycle_steps(self) -> float:
        """Steps of one loading cycle: one revolution of a boundary point (docs/model.md §6)."""
        if self.loading == "kepler":
            return 2 * math.pi / (self.d / self.geometry.b)  # the Kepler flow's angular rate is d/b
        return self.geometry.perimeter / self.d

    def _rotation_lift(self, lift: Lift, outer_dofs, core_dofs) -> dolfinx.fem.Function:
        """ψ = (−x2, x1) on the core, 0 on the outer boundary.

        ``harmonic``: the vector-Laplace extension; ``boundary``: nonzero on the core's own
        degrees of freedom only (a one-element-thick bump).  Kept (compiled) so that
        :meth:`refresh_geometry` can recompute ψ on a moved mesh.
        """
        if lift not in ("harmonic", "boundary"):
            raise InputError(f"lift must be 'harmonic' or 'boundary' (got {lift!r})")
        rotation = dolfinx.fem.Function(self.V)
        psi = dolfinx.fem.Function(self.V, name="psi")
        on_core = dolfinx.fem.dirichletbc(rotation, core_dofs)
        laplace = None
        if lift == "harmonic":
            zero = dolfinx.fem.dirichletbc(np.zeros(2), outer_dofs, self.V)
            p, t = ufl.TrialFunction(self.V), ufl.TestFunction(self.V)
            f = dolfinx.fem.Constant(self.mesh, np.zeros(2))
            laplace = LinearSolve(ufl.inner(ufl.grad(p), ufl.grad(t)) * ufl.dx, ufl.inner(f, t) * ufl.dx, psi,
                                  bcs=[on_core, zero])
        self._lift = (rotation, on_core, laplace)
        self._update_lift(psi)
        return psi

    def _update_lift(self, psi: dolfinx.fem.Function) -> None:
        rotation, on_core, laplace = self._lift
        rotation.interpolate(lambda x: np.vstack([-x[1], x[0]]))
        if laplace is None:
            psi.x.array[:] = 0.0
            on_core.set(psi.x.array)
            psi.x.scatter_forward()
        else:
            laplace.solve()

    def destroy(self) -> None:
        """Free the PETSc objects now; every rank at the same point (see :mod:`hypoflow.solver`)."""
        self.problem.destroy()
        if self._lift is not None and self._lift[2] is not None:
            self._lift[2].destroy()

    def refresh_geometry(self) -> None:
        """Recompute the boundary data and ψ after the mesh has moved (Lagrangian frame).

        The forms read the mesh coordinates at assembly, so nothing is recompiled; only the
        fields interpolated from coordinates are out of date.
        """
        self.g.interpolate(self._outer_increment)
        if self.has_core:
            self._update_lift(self.psi)

    def _pressure_nullspace(self, unknowns) -> PETSc.NullSpace:
        """The constant pressure: the viscous problem's only null vector (all velocities given)."""
        null = self.problem.b.duplicate()
        null.set(0.0)
        offset = unknowns[0].x.petsc_vec.getLocalSize()
        n = unknowns[1].x.petsc_vec.getLocalSize()
        null.array[offset : offset + n] = 1.0
        null.normalize()
        return PETSc.NullSpace().create(vectors=[null], comm=self.mesh.comm)

    # -- solving
    def solve(self, what: str = "load step") -> StepResult:
        report = self.problem.solve(what)
        return StepResult(omega=self.omega_value, d=self.d, cycle_steps=self.cycle_steps, newton=report)

    def increment(self, into: dolfinx.fem.Function | None = None) -> dolfinx.fem.Function:
        """Δu = w + ω ψ as a P2 function (``into``, or a new one)."""
        du = dolfinx.fem.Function(self.V, name="du") if into is None else into  # the name the field files carry
        du.x.array[:] = self.w.x.array
        if self.has_core:
            du.x.array[:] += self.omega_value * self.psi.x.array
        return du

    def reset_unknowns(self) -> None:
        """Zero every unknown: the next solve starts as the first step did."""
        for f in [self.w, *self.extras] + ([self.omega] if self.has_core else []):
            f.x.array[:] = 0.0

    @property
    def omega_value(self) -> float:
        """ω after the last solve (the real space's one value is a ghost on every other rank)."""
        return float(self.omega.x.array[0]) if self.has_core else 0.0

    def core_moment(self) -> float:
        """The moment of the tractions on the core, ∮ x × (Δσ n) ds, as a boundary integral.

        Independent of the μ-equation (a different integral over different points); with n the
        normal pointing out of the medium, i.e. into the core.
        """
        ds = ufl.Measure("ds", domain=self.mesh, subdomain_data=self._facet_tags, metadata={"quadrature_degree": 6})
        x = ufl.SpatialCoordinate(self.mesh)
        n = ufl.FacetNormal(self.mesh)
        t = ufl.dot(self.medium.stress(self.grad_du, self.extras), n)
        moment = dolfinx.fem.assemble_scalar(dolfinx.fem.form((x[0] * t[1] - x[1] * t[0]) * ds(CORE)))
        return self.mesh.comm.allreduce(moment)
