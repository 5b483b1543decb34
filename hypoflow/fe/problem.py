"""One load step of the medium around free rigid cores (docs/model.md §2–3, Eqs. 6–10, §13).

Unknowns: the increment ``Δu = w + ω ψ`` (P2) with ``w = d τ`` on the outer ellipse and ``w = 0``
on the core, the medium's extra scalars (the nonlocal λ, or the pressure), the core's rotation
increment ``ω`` in a real (global) space.  ``ψ`` is a fixed field equal to the rigid rotation
``(−x2, x1)`` on the core and zero on the outer boundary, so ``Δu = ω(−x2, x1)`` on the core
(Eq. 9).  Testing with ``v + μ ψ`` makes the ``μ``-equation

    ∫ Δσ : ∇ψ dx = ∮_core x × (Δσ n) ds = M = 0     (Eq. 10)

by the divergence theorem and equilibrium, whatever ψ is inside the domain.

Several cores, or a core off the centre (docs/model.md §13): every rigid-body mode q of every
core — its rotation about its centre c, ``(−(x2 − c2), x1 − c1)``, and, when it may translate,
the translations e1 and e2 — has its own real unknown and lift ψ_q, ``Δu = w + Σ q ψ_q``, and its
μ-equation ∫ Δσ : ∇ψ_q dx = 0 is that core's zero moment or zero force.  A single core at the
centre of the ellipse keeps its centre: the loading is odd in x, so its force vanishes.

With the frictional core (docs/model.md §9) the core's Dirichlet condition on ``w`` is dropped:
``w`` on the core is the relative increment of the medium against the core, and the contact
traction ``T`` of :mod:`hypoflow.fe.interface` acts there instead (Nitsche, Eq. 9.8); the
``μ``-equation is the zero moment of ``T`` on the core (Eq. 9.9).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import dolfinx
import dolfinx.fem.petsc
import numpy as np
import ufl

from hypoflow.fe.geometry import OUTER, EllipseWithCore, core_tag
from hypoflow.fe.interface import (
    CONTACT_QUADRATURE_DEGREE,
    WALL_LINE_SEARCHES,
    CoreWall,
    FrictionalWall,
    check_interface,
)
from hypoflow.fe.linear_solver import DEFAULT_LINEAR_SOLVER, check_linear_solver
from hypoflow.fe.media import Medium, Polar
from hypoflow.fe.realspace import real_functionspace
from hypoflow.fe.solver import (
    DEFAULT_NEWTON_SCHEME,
    BlockedNonlinearProblem,
    NewtonReport,
    destroy_linear_problem,
    direct_linear_problem,
    jacobian_blocks,
)
from hypoflow.homogeneous.kepler import kepler_velocity, kepler_velocity_gradient
from hypoflow.support.errors import InputError, check_range

__all__ = [
    "BONDED",
    "QUADRATURE_DEGREE",
    "CoreProblem",
    "INTERFACE_KEYS",
    "CORE_MOTIONS",
    "Loading",
    "Lift",
    "StepResult",
    "WALL_ROTATIONS",
    "WallRotation",
    "cores_translate",
    "cycle_steps",
]

#: Degree of the cell quadrature of every form: the points where the law is evaluated and where
#: the load-step driver keeps the state (:mod:`hypoflow.evolution.state`).
QUADRATURE_DEGREE = 4

#: the bonded core of the paper's Eq. (9), the problem's default interface
BONDED = CoreWall()

Loading = Literal["constant-speed", "kepler"]
Lift = Literal["harmonic", "boundary"]
#: the polar medium's micro-rotation at the walls (docs/model.md §12): the grains turn with the
#: wall, or the wall exerts no couple on them
WallRotation = Literal["rough", "free"]
WALL_ROTATIONS: tuple[str, ...] = ("rough", "free")

#: how the cores may move (docs/model.md §13): ``rotate`` about their centres, or ``rigid``, turn
#: and translate; ``auto`` is ``rotate`` for the study's single centred core (its force vanishes
#: by symmetry) and ``rigid`` otherwise
CoreMotion = Literal["auto", "rotate", "rigid"]
CORE_MOTIONS: tuple[str, ...] = ("auto", "rotate", "rigid")
#: the rigid-body modes of a core in the plane, each a real unknown
RIGID_MODES: tuple[str, ...] = ("rotation", "x1", "x2")


@dataclass
class RigidMode:
    """One rigid-body mode of one core: its real unknown ``value`` (the increment per step) and
    its lift ``psi``, the mode's field on the core's degrees of freedom (docs/model.md §13)."""

    core: int
    kind: str  # one of RIGID_MODES
    value: dolfinx.fem.Function
    psi: dolfinx.fem.Function | None = None


#: what :meth:`CoreProblem.interface_report` gives besides ``core`` and ``wall_friction_deg``
#: (None for the bonded core); the keys of ``hypoflow solve --json``
INTERFACE_KEYS = (
    "open_fraction",
    "slip_fraction",
    "wall_inadmissible_start_fraction",
    "wall_slip_rms_over_d",
    "wall_slip_max_over_d",
    "wall_traction_change_rms_kpa",
)


@dataclass(frozen=True)
class StepResult:
    """The global outcome of one step."""

    omega: float  # rotation increment of the core per step
    d: float
    cycle_steps: float  # steps per loading cycle (P/d for Eq. 8)
    newton: NewtonReport

    @property
    def reduction_coefficient(self) -> float:
        """``k = ω · (steps per cycle) / 2π``: core revolutions per loading cycle (docs/model.md
        §6)."""
        return self.omega * self.cycle_steps / (2 * math.pi)

    @property
    def lag_deg_per_cycle(self) -> float:
        """How far the core falls behind one revolution per loading cycle, degrees (< 0: it
        leads)."""
        return 360.0 * (1.0 - self.reduction_coefficient)


def cycle_steps(geometry: EllipseWithCore, loading: Loading, d: float) -> float:
    """Steps of one loading cycle, one revolution of a boundary point (docs/model.md §6): P/d for
    Eq. (8); 2π b/d for the Kepler flow, whose angular rate is d/b."""
    if loading == "kepler":
        return 2 * math.pi / (d / geometry.b)
    return geometry.perimeter / d


def pace(lag_deg_per_cycle: float) -> str:
    """``the core lags by 1.616° per loading cycle`` / ``leads by …``: the sign in words."""
    if lag_deg_per_cycle >= 5e-4:
        return f"the core lags by {lag_deg_per_cycle:.3f}° per loading cycle"
    if lag_deg_per_cycle <= -5e-4:
        return f"the core leads by {-lag_deg_per_cycle:.3f}° per loading cycle"
    return "the core keeps pace with the loading (to 0.001° per cycle)"


class CoreProblem:
    """The incremental boundary-value problem of one load step, compiled once.

    ``medium`` is built on ``mesh`` (see :func:`hypoflow.fe.media`); ``loading`` is Eq. (8), the
    constant-speed tangential increment ``d τ``, or Eq. (1), the Kepler field
    ``(d/b)(−(a/b) x2, (b/a) x1)``; ``lift`` chooses ψ (results must not depend on it); ``wall``
    is the interface at the core (Eq. 9, or the frictional wall of docs/model.md §9).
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
        lift: Lift = "boundary",
        petsc_options: dict | None = None,
        rtol: float = 1e-10,
        atol: float = 0.0,
        wall: CoreWall = BONDED,
        newton_scheme: str = DEFAULT_NEWTON_SCHEME,
        linear_solver: str = DEFAULT_LINEAR_SOLVER,
        wall_rotation: WallRotation = "rough",
        core_motion: CoreMotion = "auto",
    ) -> None:
        self.mesh, self.geometry, self.medium = mesh, geometry, medium
        if wall_rotation not in WALL_ROTATIONS:
            raise InputError(
                f"wall_rotation must be 'rough' or 'free' (got {wall_rotation!r})", "wall_rotation"
            )
        self.polar = isinstance(medium, Polar)
        self.wall_rotation = wall_rotation
        check_linear_solver(linear_solver, medium.name, wall.interface)
        self._facet_tags = facet_tags
        self.d = check_range("d", d, gt=0.0)
        if loading not in ("constant-speed", "kepler"):
            raise InputError(f"loading must be 'constant-speed' or 'kepler' (got {loading!r})")
        self.loading = loading
        self.has_core = geometry.r_over_b is not None
        self.centres = [np.array(c, dtype=float) for c in geometry.core_centres()]
        self.translating = cores_translate(core_motion, geometry)
        self.wall_friction_deg = check_interface(
            wall.interface, wall.friction_deg, medium.name, self.has_core
        )
        if wall.interface == "frictional" and (len(self.centres) > 1 or self.translating):
            raise InputError(
                "core 'frictional' takes one core that only turns (got "
                f"{len(self.centres)} core(s), core_motion {core_motion!r})",
                "core",
            )
        self.core = wall.interface
        self.wall: FrictionalWall | None = None
        self._lifts: list[tuple] = []
        self._create_unknowns()
        bcs = self._boundary_conditions(lift)
        F = self._residual(wall)
        self.problem = self._newton(
            F,
            bcs,
            lift,
            petsc_options=dict(petsc_options or {}),
            rtol=rtol,
            atol=atol,
            newton_scheme=newton_scheme,
            linear_solver=linear_solver,
        )
        self.dofs = sum(
            u.function_space.dofmap.index_map.size_global * u.function_space.dofmap.index_map_bs
            for u in self.unknowns
        )

    # -- construction
    def _create_unknowns(self) -> None:
        """``w`` (P2), the medium's extra fields, and with a core ω in a real space; the
        increment Δu = w + ω ψ (Eq. 9) is :attr:`du` once ψ is built."""
        self.V = dolfinx.fem.functionspace(self.mesh, ("Lagrange", 2, (2,)))
        self.w = dolfinx.fem.Function(self.V, name="w")
        self.extra_functions = [
            dolfinx.fem.Function(dolfinx.fem.functionspace(self.mesh, element), name=name)
            for name, element in self.medium.extra_fields(self.mesh)
        ]
        # what the medium is given: the unknowns themselves, but for the polar medium with rough
        # walls the micro-rotation with the core's rotation added (see _boundary_conditions)
        self.extras: list[Any] = list(self.extra_functions)
        self.unknowns: list[dolfinx.fem.Function] = [self.w, *self.extra_functions]
        if self.medium.name == "viscous":
            # the multiplier of ∫ p dx = 0: the liquid's pressure is fixed up to its constant
            self.pressure_mean = dolfinx.fem.Function(
                real_functionspace(self.mesh), name="pressure_mean"
            )
            self.unknowns.append(self.pressure_mean)
        self.modes: list[RigidMode] = []
        kinds = RIGID_MODES if self.translating else RIGID_MODES[:1]
        for i in range(len(self.centres)):
            for kind in kinds:
                name = "omega" if (i, kind) == (0, "rotation") else f"core{i + 1}_{kind}"
                value = dolfinx.fem.Function(real_functionspace(self.mesh), name=name)
                self.modes.append(RigidMode(i, kind, value))
                self.unknowns.append(value)
        if self.has_core:
            self.omega = self.modes[0].value

    def _boundary_conditions(self, lift: Lift) -> list[dolfinx.fem.DirichletBC]:
        """``w`` = the loading on the outer ellipse (Eq. 8 or Eq. 1) and, on the bonded core,
        ``w = 0`` (Eq. 9: the frictional wall's ``w`` is the relative increment there); ψ and
        Δu = w + ω ψ."""
        fdim = self.mesh.topology.dim - 1
        outer_dofs = dolfinx.fem.locate_dofs_topological(self.V, fdim, self._facet_tags.find(OUTER))
        self.g = dolfinx.fem.Function(self.V, name="outer_increment")
        self.g.interpolate(self._outer_increment)
        bcs = [dolfinx.fem.dirichletbc(self.g, outer_dofs)]
        self.du = self.w
        if self.has_core:
            self._cores_dofs = [
                dolfinx.fem.locate_dofs_topological(
                    self.V, fdim, self._facet_tags.find(core_tag(i))
                )
                for i in range(len(self.centres))
            ]
            self._core_dofs = self._cores_dofs[0]
            if self.core == "bonded":
                bcs += [
                    dolfinx.fem.dirichletbc(np.zeros(2), dofs, self.V) for dofs in self._cores_dofs
                ]
            self._build_lifts(lift, outer_dofs)
            self.psi = self.modes[0].psi
            self.du = self.w + sum(m.value * m.psi for m in self.modes)
        self.grad_du = ufl.grad(self.du)
        if self.polar:
            bcs += self._micro_rotation_conditions()
        return bcs

    def _micro_rotation_conditions(self) -> list[dolfinx.fem.DirichletBC]:
        """The polar medium's Δθ at the walls (docs/model.md §12, Eq. 12.5).  ``rough``: on the
        core Δθ = ω, as Δθ = θ_w + ω ψ_θ with θ_w = 0 there and ψ_θ = 1 on the core's own degrees
        of freedom (the μ-equation then holds the couple on the core too); on the outer ellipse
        Δθ is the turn of the loading's line element there, d times the ellipse's curvature
        (Eq. 8), or the uniform spin of the Kepler field (Eq. 1).  ``free``: no condition (zero
        couple traction)."""
        if self.wall_rotation == "free":
            self.psi_theta = None
            return []
        theta = self.extra_functions[0]
        Q = theta.function_space
        fdim = self.mesh.topology.dim - 1
        outer = dolfinx.fem.locate_dofs_topological(Q, fdim, self._facet_tags.find(OUTER))
        self.theta_wall = dolfinx.fem.Function(Q, name="wall_rotation")
        self.theta_wall.interpolate(self._outer_rotation)
        bcs = [dolfinx.fem.dirichletbc(self.theta_wall, outer)]
        self.psi_theta = None
        if self.has_core:
            self.psi_thetas = []
            for i in range(len(self.centres)):
                core = dolfinx.fem.locate_dofs_topological(
                    Q, fdim, self._facet_tags.find(core_tag(i))
                )
                bcs.append(dolfinx.fem.dirichletbc(0.0, core, Q))
                psi_theta = dolfinx.fem.Function(Q, name=f"psi_theta{i}")
                psi_theta.x.array[core] = 1.0
                psi_theta.x.scatter_forward()
                self.psi_thetas.append(psi_theta)
            self.psi_theta = self.psi_thetas[0]
            self.extras = [
                theta
                + sum(m.value * self.psi_thetas[m.core] for m in self.modes if m.kind == "rotation")
            ]
        return bcs

    def _outer_rotation(self, x: np.ndarray) -> np.ndarray:
        g = self.geometry
        if self.loading == "kepler":
            L = kepler_velocity_gradient(g.a_over_b, self.d / g.b)
            return np.full(x.shape[1], (L[1, 0] - L[0, 1]) / 2)
        return self.d * g.outer_curvature(x)

    def _residual(self, wall: CoreWall) -> list[ufl.Form]:
        """Equilibrium tested with v, the medium's own equations, and the μ-equation: the zero
        moment of Eq. (10) for the bonded core; for the frictional one the contact traction on
        the core (Eq. 9.8) and its zero moment (Eq. 9.9)."""
        v = ufl.TestFunction(self.V)
        extra_tests = [ufl.TestFunction(f.function_space) for f in self.extra_functions]
        sigma = self.medium.stress(self.grad_du, self.extras)
        dx = ufl.Measure("dx", domain=self.mesh, metadata={"quadrature_degree": QUADRATURE_DEGREE})
        F = [ufl.inner(sigma, ufl.grad(v)) * dx]
        F += [r * dx for r in self.medium.extra_residuals(self.grad_du, self.extras, extra_tests)]
        if self.medium.name == "viscous":
            # the pressure's constant by the multiplier λ of ∫ p dx = 0 (docs/model.md §8): a
            # regular system, whose incompressibility holds as well as the boundary data's
            # discrete flux allows (λ takes up what it does not)
            lam, nu = self.pressure_mean, ufl.TestFunction(self.pressure_mean.function_space)
            F[1] = F[1] + lam * extra_tests[0] * dx
            F.append(self.extra_functions[0] * nu * dx)
        if not self.has_core:
            return F
        if self.core == "bonded":
            return [*F, *(self._mode_residual(m, sigma, dx) for m in self.modes)]
        mu = ufl.TestFunction(self.omega.function_space)
        couple = self._couple(self.modes[0], mu, dx)
        self.wall = self._frictional_wall(wall, sigma)
        T, ds_core = self.wall.traction.vector, self.wall.ds
        # Eq. (9.8): the traction change T − t⁰ acts on the medium instead of the condition w = 0
        F[0] = F[0] - ufl.inner(T - self.wall.t0, v) * ds_core
        # Eq. (9.9): the zero moment of the contact traction on the core
        return [*F, ufl.inner(T, self.wall.x_perp) * mu * ds_core + couple]

    def _couple(self, mode: RigidMode, mu: Any, dx: ufl.Measure) -> Any:
        """Eq. (12.5): the grains on a rough core turn with it, so its moment holds their
        couple (the polar medium with rough walls, rotation modes only)."""
        if not (self.polar and self.psi_theta is not None and mode.kind == "rotation"):
            return 0
        psi_theta = self.psi_thetas[mode.core]
        return self.medium.moment_residual(self.grad_du, self.extras, psi_theta) * mu * dx

    def _mode_residual(self, mode: RigidMode, sigma: Any, dx: ufl.Measure) -> ufl.Form:
        """The μ-equation of one rigid mode: ∫ Δσ : ∇ψ_q dx, the core's moment (Eq. 10) or
        force (docs/model.md §13), with the grains' couple for a rotation."""
        mu = ufl.TestFunction(mode.value.function_space)
        return ufl.inner(sigma, ufl.grad(mode.psi)) * mu * dx + self._couple(mode, mu, dx)

    def _frictional_wall(self, wall: CoreWall, sigma: Any) -> FrictionalWall:
        """The wall of docs/model.md §9 on the core, about the medium's ``sigma`` or, when the
        state is a field of cell quadrature points (which cannot be evaluated on the core's
        facets), about the driver's DG1 image of it, ``wall.medium``."""
        dsigma = sigma if wall.medium is None else wall.medium.stress(self.grad_du, self.extras)
        return FrictionalWall(
            wall,
            self.medium,
            self._facet_tags,
            self._core_dofs,
            self.w,
            self.omega,
            self.du,
            dsigma,
            self.d,
        )

    def _newton(
        self,
        F: list[ufl.Form],
        bcs: list[dolfinx.fem.DirichletBC],
        lift: Lift,
        *,
        petsc_options: dict,
        rtol: float,
        atol: float,
        newton_scheme: str,
        linear_solver: str,
    ) -> BlockedNonlinearProblem:
        """Newton on the residuals ``F`` (Eqs. 11–12), the ω coupling confined to the cells of
        the ``boundary`` lift."""
        J = None
        if self.has_core and lift == "boundary":
            F, J = _confine_rotation_coupling(
                F, self.unknowns, self._lift_support(), len(self.modes)
            )
        options = petsc_options
        problem = BlockedNonlinearProblem(
            F,
            self.unknowns,
            bcs=bcs,
            J=J,
            petsc_options=options,
            rtol=rtol,
            atol=atol,
            newton_scheme=newton_scheme,
            linear_solver=linear_solver,
        )
        if self.wall is not None and "snes_linesearch_type" not in options:
            # the line searches the wall's stages try in turn (a user's choice is kept alone)
            self.wall.line_searches = WALL_LINE_SEARCHES
        return problem

    # -- boundary data
    def _outer_increment(self, x: np.ndarray) -> np.ndarray:
        g = self.geometry
        if self.loading == "kepler":
            return (self.d / g.b) * kepler_velocity(x.T, g.a_over_b).T
        return self.d * g.outer_tangent(x)

    @property
    def cycle_steps(self) -> float:
        """Steps of one loading cycle (:func:`cycle_steps`)."""
        return cycle_steps(self.geometry, self.loading, self.d)

    def _build_lifts(self, lift: Lift, outer_dofs) -> None:
        """ψ_q of every rigid mode: the mode's field on its core, 0 on the outer boundary and the
        other cores.

        ``harmonic``: the vector-Laplace extension; ``boundary``: nonzero on the core's own
        degrees of freedom only (a one-element-thick bump).  Kept (compiled) so that
        :meth:`refresh_geometry` can recompute ψ on a moved mesh.
        """
        if lift not in ("harmonic", "boundary"):
            raise InputError(f"lift must be 'harmonic' or 'boundary' (got {lift!r})")
        self._lifts = []
        for mode in self.modes:
            field = dolfinx.fem.Function(self.V)
            mode.psi = dolfinx.fem.Function(self.V, name="psi" if mode is self.modes[0] else None)
            on_core = dolfinx.fem.dirichletbc(field, self._cores_dofs[mode.core])
            laplace = None
            if lift == "harmonic":
                others = [dofs for i, dofs in enumerate(self._cores_dofs) if i != mode.core]
                fixed = np.concatenate([outer_dofs, *others]).astype(np.int32)
                zero = dolfinx.fem.dirichletbc(np.zeros(2), fixed, self.V)
                p, t = ufl.TrialFunction(self.V), ufl.TestFunction(self.V)
                f = dolfinx.fem.Constant(self.mesh, np.zeros(2))
                laplace = direct_linear_problem(
                    ufl.inner(ufl.grad(p), ufl.grad(t)) * ufl.dx,
                    ufl.inner(f, t) * ufl.dx,
                    mode.psi,
                    bcs=[on_core, zero],
                )
            self._lifts.append((mode, field, on_core, laplace))
            self._update_lift(mode, field, on_core, laplace)

    def _lift_support(self) -> dolfinx.mesh.MeshTags:
        """The cells where the ``boundary`` lift ψ can be nonzero: those with a degree of freedom
        on the core (every cell touching one of its vertices), ghosts included, tagged 1."""
        tdim = self.mesh.topology.dim
        self.mesh.topology.create_connectivity(0, tdim)
        core_facets = np.concatenate(
            [self._facet_tags.find(core_tag(i)) for i in range(len(self.centres))]
        )
        vertices = dolfinx.mesh.compute_incident_entities(
            self.mesh.topology, core_facets, tdim - 1, 0
        )
        cells = np.unique(
            dolfinx.mesh.compute_incident_entities(self.mesh.topology, vertices, 0, tdim)
        )
        return dolfinx.mesh.meshtags(
            self.mesh, tdim, cells.astype(np.int32), np.ones(cells.size, dtype=np.int32)
        )

    def _update_lift(self, mode: RigidMode, field, on_core, laplace) -> None:
        field.interpolate(lambda x: rigid_mode_field(mode.kind, self.centres[mode.core], x))
        if laplace is None:
            mode.psi.x.array[:] = 0.0
            on_core.set(mode.psi.x.array)
            mode.psi.x.scatter_forward()
        else:
            laplace.solve()

    def destroy(self) -> None:
        """Free the PETSc objects now; every rank at the same point (see
        :mod:`hypoflow.fe.solver`)."""
        self.problem.destroy()
        for *_, laplace in self._lifts:
            if laplace is not None:
                destroy_linear_problem(laplace)
        if self.wall is not None:
            self.wall.destroy()

    def move_cores(self, increments: list[tuple[float, np.ndarray]]) -> None:
        """The cores' centres after their translations (``increments`` of
        :meth:`rigid_increments`), before :meth:`refresh_geometry` on the moved mesh."""
        for centre, (_, shift) in zip(self.centres, increments, strict=True):
            centre += shift

    def refresh_geometry(self) -> None:
        """Recompute the boundary data and ψ after the mesh has moved (Lagrangian frame).

        The forms read the mesh coordinates at assembly, so nothing is recompiled; only the
        fields interpolated from coordinates are out of date.
        """
        self.g.interpolate(self._outer_increment)
        if self.polar and self.wall_rotation == "rough":
            self.theta_wall.interpolate(self._outer_rotation)
        for lift in self._lifts:
            self._update_lift(*lift)

    # -- solving
    def solve(self, what: str = "load step") -> StepResult:
        if self.wall is None:
            report = self.problem.solve(what)
        else:
            report = self.wall.solve(self.problem, what)
        return StepResult(
            omega=self.omega_value, d=self.d, cycle_steps=self.cycle_steps, newton=report
        )

    def increment(self, into: dolfinx.fem.Function | None = None) -> dolfinx.fem.Function:
        """Δu = w + ω ψ as a P2 function (``into``, or a new one)."""
        # "du": the name the field files carry
        du = dolfinx.fem.Function(self.V, name="du") if into is None else into
        du.x.array[:] = self.w.x.array
        for mode in self.modes:
            du.x.array[:] += float(mode.value.x.array[0]) * mode.psi.x.array
        return du

    def reset_unknowns(self) -> None:
        """Zero every unknown: the next solve starts as the first step did."""
        for f in self.unknowns:
            f.x.array[:] = 0.0

    @property
    def omega_value(self) -> float:
        """ω after the last solve (the real space's one value is a ghost on every other rank)."""
        return float(self.omega.x.array[0]) if self.has_core else 0.0

    def rigid_increments(self) -> list[tuple[float, np.ndarray]]:
        """Each core's increment after the last solve: its rotation ω about its centre and its
        translation (zero when it only turns)."""
        out = [(0.0, np.zeros(2)) for _ in self.centres]
        for mode in self.modes:
            value = float(mode.value.x.array[0])
            omega, shift = out[mode.core]
            if mode.kind == "rotation":
                out[mode.core] = (value, shift)
            else:
                shift[RIGID_MODES.index(mode.kind) - 1] = value
        return out

    def core_moment(self) -> float:
        """The moment on the (first) core about its centre (:meth:`core_loads`); 0 without a
        core."""
        loads = self.core_loads()
        return loads[0][2] if loads else 0.0

    def core_loads(self) -> list[tuple[float, float, float]]:
        """(F1, F2, M) on each core (collective): the force of the tractions on it and their
        moment about its centre, ∮ (x − c) × (Δσ n) ds, as boundary integrals; for the
        frictional core, of the contact traction T (Eq. 9.9: the total traction, whose moment at
        the start of the step is zero); for the polar medium the moment with the couple
        ∮ Δm · n ds.

        Independent of the μ-equations (different integrals over different points); with n the
        normal pointing out of the medium, i.e. into the core.
        """
        x = ufl.SpatialCoordinate(self.mesh)
        n = ufl.FacetNormal(self.mesh)
        if self.wall is not None:
            # not the contact law's own quadrature (CONTACT_QUADRATURE_DEGREE): an independent
            # check
            degree = 2 * CONTACT_QUADRATURE_DEGREE
            t = self.wall.traction.vector
        else:
            degree = 6
            t = ufl.dot(self.medium.stress(self.grad_du, self.extras), n)
        ds = ufl.Measure(
            "ds",
            domain=self.mesh,
            subdomain_data=self._facet_tags,
            metadata={"quadrature_degree": degree},
        )
        loads = []
        for i, centre in enumerate(self.centres):
            arm = x - ufl.as_vector(centre) if np.any(centre) else x
            moment = arm[0] * t[1] - arm[1] * t[0]
            if self.polar:
                # the couple traction m · n of the grains on the core (Eq. 12.5), zero on a free
                # wall
                moment += ufl.dot(self.medium.couple_stress(self.grad_du, self.extras), n)
            values = [
                dolfinx.fem.assemble_scalar(dolfinx.fem.form(q * ds(core_tag(i))))
                for q in (t[0], t[1], moment)
            ]
            loads.append(tuple(float(v) for v in self.mesh.comm.allreduce(np.array(values))))
        return loads

    # -- the interface at the core (docs/model.md §9)
    def interface_report(self) -> dict:
        """The wall after the last solve (collective): for the frictional core the fractions of the
        core's perimeter that are open (T_n = 0) and slipping (|T_τ| at the bound), and more (see
        :meth:`FrictionalWall.report`); for the bonded core the fractions are None."""
        numbers = dict.fromkeys(INTERFACE_KEYS) if self.wall is None else self.wall.report()
        return {
            "core": self.core if self.has_core else None,
            "wall_friction_deg": self.wall_friction_deg,
            **numbers,
        }

    def promote_interface(self) -> None:
        """After a promoted step (collective): the wall's traction and opening become those at the
        end of the step (Eq. 9.10).  Nothing for the bonded core.  The driver calls it with the
        state's promotion."""
        if self.wall is not None:
            self.wall.promote()

    def interface_functions(self) -> list[dolfinx.fem.Function]:
        """The wall's state (what a checkpoint of a frictional run must hold); empty when bonded."""
        return [] if self.wall is None else [self.wall.traction_change, self.wall.opening]


def rigid_mode_field(kind: str, centre: np.ndarray, x: np.ndarray) -> np.ndarray:
    """The field (2, n) of a rigid-body mode at the points ``x``: the rotation about ``centre``,
    ``(−(x2 − c2), x1 − c1)``, or a unit translation along x1 or x2."""
    if kind == "rotation":
        return np.vstack([-(x[1] - centre[1]), x[0] - centre[0]])
    field = np.zeros((2, x.shape[1]))
    field[RIGID_MODES.index(kind) - 1] = 1.0
    return field


def cores_translate(motion: str, geometry: Any) -> bool:
    """Whether the cores of ``geometry`` translate under ``motion`` (:data:`CORE_MOTIONS`)."""
    centres = geometry.core_centres()
    if motion not in CORE_MOTIONS:
        raise InputError(
            f"core_motion must be one of {', '.join(CORE_MOTIONS)} (got {motion!r})", "core_motion"
        )
    if motion != "auto":
        return motion == "rigid" and bool(centres)
    study = isinstance(geometry, EllipseWithCore) and not geometry.placed_cores
    return bool(centres) and not study


def _confine_rotation_coupling(
    F: list, unknowns: list, support: dolfinx.mesh.MeshTags, real_blocks: int = 1
) -> tuple[list, list]:
    """The residuals and Jacobian blocks with the rows and columns of the last ``real_blocks``
    unknowns (the cores' rigid modes) integrated over ``support`` alone, for cell integrals.

    With the ``boundary`` lift, ∇ψ vanishes off ``support``, and so does every cell integrand of
    the μ-equation and of the derivatives by ω: integrating them over all cells changes no value
    but gives the matrix a dense row and column (the real space's degree of freedom is in every
    cell's dofmap).  That dense pair made MUMPS' analysis cost twice a numeric factorisation
    (docs/results.md "Where one solve's time goes"); over ``support`` the row and column have the
    core's few entries.  Facet integrals (the frictional wall's) are kept as they are."""

    def confined(form):
        return ufl.Form(
            [
                integral.reconstruct(subdomain_id=1, subdomain_data=support)
                if integral.integral_type() == "cell"
                else integral
                for integral in form.integrals()
            ]
        )

    first = len(unknowns) - real_blocks
    J = [
        [
            confined(Jij) if (i >= first or j >= first) and not Jij.empty() else Jij
            for j, Jij in enumerate(row)
        ]
        for i, row in enumerate(jacobian_blocks(F, unknowns))
    ]
    return F[:first] + [confined(f) for f in F[first:]], J
