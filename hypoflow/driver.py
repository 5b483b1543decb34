"""The load-step driver: Eq. (13) iterated, each step the problem of :mod:`hypoflow.problem`
solved from the current state (docs/model.md §4).

One step: Newton for (Δu, Δε33[, λ], ω) with the state as coefficients of the forms compiled
once; then Δσ, Δe at the quadrature points; the candidate state σ + Δσ, e + Δe checked
(tr σ < 0, e > 0 everywhere); only then promoted, ``σ ← σ + Δσ, e ← e + Δe, u ← u + Δu``, and
in the Lagrangian frame the mesh moved by Δu (:mod:`hypoflow.frames`).  A step that fails
(Newton, or an inadmissible state) changes nothing.

Where a step's Newton starts (docs/model.md §4 "Cost of a step"): with the ``reuse`` scheme
(the default, :mod:`hypoflow.solver`) from the last step's unknowns, which are the answer once
the flow is steady, and with the factorisation kept; with ``fresh`` from zero.  The first step,
the step after a failed one, and the step after a checkpoint was taken start from zero under
either scheme: a checkpoint holds the state, not the last increment, so a run restarted from it
starts that way, and the uninterrupted run does the same so that a restart reproduces it bit
for bit.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import dolfinx
from mpi4py import MPI

from hypoflow.case import CaseParameters, initial_state, make_problem
from hypoflow.diagnostics import steadiness_of
from hypoflow.errors import HypoflowError, InadmissibleStateError, InputError, check_range
from hypoflow.frames import FRAMES, Frame, MeshMotion
from hypoflow.problem import StepResult
from hypoflow.state import MaterialState, StateIncrement, owned_values, state_extremes

__all__ = ["LoadStepDriver", "RunControls", "StepRecord"]


@dataclass(frozen=True)
class RunControls:
    """How many steps, when to stop early, in which frame, how often to checkpoint."""

    steps: int = 10
    steady_tol: float | None = None  # stop once steadiness max < steady_tol
    frame: Frame = "paper"
    checkpoint_every: int = 10

    def __post_init__(self) -> None:
        if not isinstance(self.steps, int) or self.steps < 1:
            raise InputError(f"steps must be an integer >= 1 (got {self.steps!r})", "steps")
        if self.steady_tol is not None:
            check_range("steady_tol", self.steady_tol, gt=0.0)
        if self.frame not in FRAMES:
            raise InputError(f"frame must be one of {', '.join(FRAMES)} (got {self.frame!r})", "frame")
        if not isinstance(self.checkpoint_every, int) or self.checkpoint_every < 1:
            raise InputError(f"checkpoint_every must be an integer >= 1 (got {self.checkpoint_every!r})", "checkpoint_every")


@dataclass(frozen=True)
class StepRecord:
    """One line of the step log.  The state columns are None for the liquid (no state)."""

    step: int
    omega: float
    reduction_coefficient: float
    lag_deg_per_cycle: float
    newton_iterations: int
    newton_residual: float  # last max-norm residual
    steadiness_max: float | None
    steadiness_median: float | None
    void_ratio_min: float | None
    void_ratio_max: float | None
    trace_abs_min_kpa: float | None  # min |tr σ| over the domain
    wall_s: float

    def as_dict(self) -> dict:
        return asdict(self)


class LoadStepDriver:
    """Case ``p`` on ``mesh``: the state, the problem about it, and the step."""

    def __init__(self, p: CaseParameters, mesh: dolfinx.mesh.Mesh, facets: dolfinx.mesh.MeshTags,
                 frame: Frame = "paper") -> None:
        if frame not in FRAMES:
            raise InputError(f"frame must be one of {', '.join(FRAMES)} (got {frame!r})", "frame")
        self.parameters, self.frame, self.comm = p, frame, mesh.comm
        self.initial = initial_state(p)
        self.state: MaterialState | None = None
        if self.initial is not None:
            self.state = MaterialState(mesh)
            self.state.set_homogeneous(self.initial)
            self.problem = make_problem(p, mesh, facets, self.initial, self.state.tensor(), self.state.void_ratio)
            self.increment = StateIncrement(self.problem, self.state)
        else:
            self.problem = make_problem(p, mesh, facets, None)
        V = self.problem.V
        self.u = dolfinx.fem.Function(V, name="u")
        self.du = dolfinx.fem.Function(V, name="du")
        self.motion = MeshMotion(mesh, V, facets, self.problem.geometry) if frame == "lagrangian" else None
        self._positions = dolfinx.fem.Function(V, name="positions")
        self.step_index = 0
        self.last: StepResult | None = None
        #: whether a step may start from the last one's unknowns (the scheme's choice; a benchmark
        #: may set it to measure the warm start apart from the kept factorisation)
        self.warm_start = p.newton_scheme == "reuse"
        self._cold_next = True  # the next step starts from zero

    @property
    def mesh(self) -> dolfinx.mesh.Mesh:
        return self.problem.mesh

    def destroy(self) -> None:
        """Free the PETSc objects now; every rank at the same point (see :mod:`hypoflow.solver`)."""
        self.problem.destroy()

    # -- what a checkpoint holds
    def checkpoint_functions(self) -> list[dolfinx.fem.Function]:
        """Everything a restart needs: the state, u and (Lagrangian frame) the node positions.

        Not the last increment: asking for these makes the next step start from zero, as the first
        step of a run restarted from them does, so that both compute the same (bit for bit)."""
        self._cold_next = True
        functions = self.state.functions() if self.state is not None else []
        functions.append(self.u)
        if self.motion is not None:
            functions.append(self.motion.positions(self._positions))
        return functions

    def restore(self, step: int) -> None:
        """After the checkpoint functions were filled from a checkpoint of ``step``."""
        if self.motion is not None:
            self.motion.set_positions(self._positions)
            self.problem.refresh_geometry()
        self.step_index = step

    # -- the step
    def step(self) -> StepRecord:
        """Solve, check, promote (collective).  Raises a :class:`HypoflowError` naming the step."""
        n = self.step_index + 1
        start = time.perf_counter()
        try:
            record = self._step(n)
        except BaseException:
            self._cold_next = True  # the unknowns are those of a failed or rejected solve
            raise
        self._cold_next = False
        return StepRecord(**record, wall_s=self.comm.allreduce(time.perf_counter() - start, op=MPI.MAX))

    def _step(self, n: int) -> dict:
        if self._cold_next or not self.warm_start:
            self.problem.reset_unknowns()
        result = self.problem.solve(f"step {n}")
        du = self.problem.increment(into=self.du)
        record = dict(steadiness_max=None, steadiness_median=None, void_ratio_min=None, void_ratio_max=None,
                      trace_abs_min_kpa=None)
        if self.state is not None:
            self.increment.evaluate()
            check = self.increment.check()
            if not check.admissible:
                raise InadmissibleStateError(self._inadmissible(n, check))
            # docs/model.md §4, from the Δσ just evaluated at the state's points (the forms' quadrature)
            p = self.parameters
            steadiness = steadiness_of(owned_values(self.increment.dsigma)[:, :3], p.sigma33_kpa * 1e-3,
                                       p.d / self.problem.geometry.b, self.comm)
            self.increment.promote()
            record.update(steadiness_max=steadiness.max, steadiness_median=steadiness.median,
                          **state_extremes(self.state))
        self.u.x.array[:] += du.x.array
        if self.motion is not None:
            try:
                self.motion.move(du)
            except HypoflowError as exc:
                raise type(exc)(f"step {n}: {exc}") from None
            self.problem.refresh_geometry()
        self.step_index, self.last = n, result
        residuals = result.newton.residuals
        return dict(
            step=n, omega=result.omega, reduction_coefficient=result.reduction_coefficient,
            lag_deg_per_cycle=result.lag_deg_per_cycle, newton_iterations=result.newton.iterations,
            newton_residual=residuals[-1] if residuals else math.nan, **record,
        )

    @staticmethod
    def _inadmissible(n: int, check) -> str:
        if check.max_trace.value >= 0:
            x1, x2 = check.max_trace.x
            return (f"step {n}: the state left the admissible range: tr sigma = {check.max_trace.value * 1e3:+.4g} kPa "
                    f"(must be < 0) at (x1, x2) = ({x1:.4f}, {x2:.4f})")
        x1, x2 = check.min_void_ratio.x
        return (f"step {n}: the state left the admissible range: void ratio e = {check.min_void_ratio.value:.4g} "
                f"(must be > 0) at (x1, x2) = ({x1:.4f}, {x2:.4f})")
