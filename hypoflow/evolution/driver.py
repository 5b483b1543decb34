"""The load-step driver: Eq. (13) iterated, each step the problem of :mod:`hypoflow.fe.problem`
solved from the current state (docs/model.md §4).

One step: Newton for (Δu[, λ], ω) (Δε33 condensed at every point, docs/model.md §2) with the state
as coefficients of the forms compiled once; then Δσ, Δe at the quadrature points; the candidate
state σ + Δσ, e + Δe checked (tr σ < 0, e > 0 everywhere); only then promoted, ``σ ← σ + Δσ, e ← e +
Δe, u ← u + Δu``, and in the Lagrangian frame the mesh moved by Δu
(:mod:`hypoflow.evolution.frames`).  A step that fails (Newton, or an inadmissible state) changes
nothing.

Where a step's Newton starts (docs/model.md §4 "Cost of a step"): with the ``reuse`` scheme
(the default, :mod:`hypoflow.fe.solver`) from the last step's unknowns, which are the answer once
the flow is steady, and with the factorisation kept; with ``fresh`` from zero.  The first step
and the step after a failed one start from zero under either scheme.

A checkpoint holds all a step starts from: the state (and the wall's, the node positions), and
with ``reuse`` the last step's unknowns and the kept factorisation's linearisation point
(:class:`~hypoflow.fe.solver.KeptFactorisation`; its coefficients that are the current ones,
the state once it is promoted, are not stored twice).  Taking one changes nothing in the run, so
k after N steps does not depend on how often checkpoints are taken, and a run restarted from any
of them, on the schedule or where it was interrupted, continues as the uninterrupted run: bit for
bit on the same number of ranks (the same distributed mesh, docs/verification.md "Restart").
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass

import dolfinx
import numpy as np
from mpi4py import MPI

from hypoflow.evolution.checkpoint import CheckpointStore
from hypoflow.evolution.frames import FRAMES, CoreFollowingMotion, Frame, MeshMotion
from hypoflow.evolution.state import (
    MaterialState,
    PointHistory,
    StateIncrement,
    StateProjection,
    WorstPoint,
    owned_values,
    state_extremes,
)
from hypoflow.fe.case import CaseParameters, initial_state, make_problem
from hypoflow.fe.diagnostics import steadiness_of
from hypoflow.fe.problem import StepResult
from hypoflow.fe.solver import KeptFactorisation
from hypoflow.homogeneous.plane import stress_tensor
from hypoflow.laws.algebra import UFL
from hypoflow.support.errors import HypoflowError, InadmissibleStateError, InputError, check_range

__all__ = [
    "MAX_CYCLES",
    "MAX_STEPS",
    "SERIES_FRAMES_PER_CYCLE",
    "LoadStepDriver",
    "NewtonStart",
    "RunControls",
    "StepRecord",
]

#: the most loading cycles a run may be asked for (the paper's longest picture is 15), and steps
MAX_CYCLES = 1000.0
MAX_STEPS = 10_000_000
#: frames of the time series a loading cycle when a run is given in cycles (a frame is some
#: 180 kB at h = 0.1: a frame every step of 15 cycles would be 3.5 GB)
SERIES_FRAMES_PER_CYCLE = 100


@dataclass(frozen=True)
class RunControls:
    """How many steps (``cycles``: the loading cycles they make, when the run was asked for
    cycles), when to stop early, in which frame, how often to checkpoint and to write a frame of
    the time series (``series_every``; the last step is always written)."""

    steps: int = 10
    steady_tol: float | None = None  # stop once steadiness max < steady_tol
    frame: Frame = "paper"
    checkpoint_every: int = 10
    cycles: float | None = None
    series_every: int = 1

    @classmethod
    def for_cycles(
        cls, cycles: float, steps_per_cycle: float, series_every: int | None = None, **kwargs
    ) -> RunControls:
        """The steps of ``cycles`` loading cycles (rounded up: the boundary travels at least that
        far); by default :data:`SERIES_FRAMES_PER_CYCLE` frames of the time series a cycle."""
        check_range("cycles", cycles, gt=0.0, le=MAX_CYCLES)
        if series_every is None:
            series_every = max(1, int(steps_per_cycle // SERIES_FRAMES_PER_CYCLE))
        return cls(
            steps=max(1, math.ceil(cycles * steps_per_cycle - 1e-9)),
            cycles=float(cycles),
            series_every=series_every,
            **kwargs,
        )

    def __post_init__(self) -> None:
        if not isinstance(self.steps, int) or not 1 <= self.steps <= MAX_STEPS:
            raise InputError(
                f"steps must be an integer in [1, {MAX_STEPS:,}] (got {self.steps!r})", "steps"
            )
        if self.steady_tol is not None:
            check_range("steady_tol", self.steady_tol, gt=0.0)
        if self.frame not in FRAMES:
            raise InputError(
                f"frame must be one of {', '.join(FRAMES)} (got {self.frame!r})", "frame"
            )
        if not isinstance(self.checkpoint_every, int) or self.checkpoint_every < 1:
            raise InputError(
                f"checkpoint_every must be an integer >= 1 (got {self.checkpoint_every!r})",
                "checkpoint_every",
            )
        if not isinstance(self.series_every, int) or self.series_every < 1:
            raise InputError(
                f"series_every must be an integer >= 1 (got {self.series_every!r})", "series_every"
            )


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
    sigma33_drift: float | None  # max |σ33 − σ33⁰| / |σ33⁰| over the state's points
    critical_ratio_min: (
        float | None
    )  # e/e_c(p) over the state's points (a law with a critical state)
    critical_ratio_mean: float | None
    critical_ratio_max: float | None
    slip_fraction: float | None  # frictional core: fractions of its perimeter slipping and open
    open_fraction: float | None
    # the (first) core's orientation after the step, degrees: its start plus every ω since
    core_angle_deg: float | None
    # every core's [x1, x2, angle_deg] after the step, when there are several or they translate
    cores: list[list[float]] | None
    wall_s: float

    def as_dict(self) -> dict:
        return asdict(self)


class LoadStepDriver:
    """Case ``p`` on ``mesh``: the state, the problem about it, and the step."""

    def __init__(
        self,
        p: CaseParameters,
        mesh: dolfinx.mesh.Mesh,
        facets: dolfinx.mesh.MeshTags,
        frame: Frame = "paper",
    ) -> None:
        if frame not in FRAMES:
            raise InputError(f"frame must be one of {', '.join(FRAMES)} (got {frame!r})", "frame")
        self.parameters, self.frame, self.comm = p, frame, mesh.comm
        self.initial = initial_state(p)
        self.state: MaterialState | None = None
        self.wall_state: StateProjection | None = None
        if frame == "paper" and p.moving_cores:
            raise InputError(
                "frame 'paper' keeps the domain fixed, but a core that is not a disc turns and "
                "cores that translate move: use the core frame (their default) or the lagrangian "
                "frame (docs/model.md §13)",
                "frame",
            )
        if p.core == "frictional" and frame != "paper":
            raise InputError(
                "core 'frictional' runs in the paper frame only (in the lagrangian frame the "
                "wall's traction would have to move with the mesh)",
                "frame",
            )
        if self.initial is not None:
            self.state = MaterialState(mesh)
            self.state.set_homogeneous(self.initial)
            # the frictional wall reads the state on the core's facets: its DG1 image, kept current
            self.wall_state = StateProjection(self.state) if p.core == "frictional" else None
            wall = None
            if self.wall_state is not None:
                self.wall_state.update()
                s = 1e-3 * self.wall_state.sigma_kpa
                wall = (stress_tensor(s[0], s[1], s[2], s[3], UFL), self.wall_state.void_ratio)
            self.problem = make_problem(
                p,
                mesh,
                facets,
                self.initial,
                self.state.tensor(),
                self.state.void_ratio,
                wall_state=wall,
            )
            self.increment = StateIncrement(self.problem, self.state)
            self.history = PointHistory()
            self._record_path(0, trace_d=None)
        else:
            self.problem = make_problem(p, mesh, facets, None)
        V = self.problem.V
        self.u = dolfinx.fem.Function(V, name="u")
        self.du = dolfinx.fem.Function(V, name="du")
        geometry = self.problem.geometry
        self.motion = (
            MeshMotion(mesh, V, facets, geometry) if frame in ("lagrangian", "core") else None
        )
        self._positions = dolfinx.fem.Function(V, name="positions")
        self.core_angles_deg = [float(getattr(core, "angle_deg", 0.0)) for core in geometry.cores]
        self.follow = None
        if frame == "core":
            self.follow = CoreFollowingMotion(
                mesh, geometry, self.core_angles_deg, self._symmetry_periods(), self.motion
            )
        self.step_index = 0
        self.last: StepResult | None = None
        self.last_interface: dict | None = None  # the frictional wall's report of the last step
        #: whether a step may start from the last one's unknowns (the scheme's choice; a benchmark
        #: may set it to measure the warm start apart from the kept factorisation)
        self.warm_start = p.newton_scheme == "reuse"
        self._cold_next = True  # the next step starts from zero

    @property
    def mesh(self) -> dolfinx.mesh.Mesh:
        return self.problem.mesh

    def destroy(self) -> None:
        """Free the PETSc objects now; every rank at the same point (see
        :mod:`hypoflow.fe.solver`)."""
        self.problem.destroy()
        if self.wall_state is not None:
            self.wall_state.destroy()

    # -- what a checkpoint holds
    def checkpoint_functions(self) -> list[dolfinx.fem.Function]:
        """The state, u and (Lagrangian frame) the node positions; with :meth:`checkpoint` also
        where the next step's Newton starts."""
        functions = self.state.functions() if self.state is not None else []
        functions += self.problem.interface_functions()
        functions.append(self.u)
        if self.motion is not None:
            functions.append(self.motion.positions(self._positions))
        return functions

    def checkpoint(self, store: CheckpointStore, step: int, log: list[dict]) -> None:
        """Write checkpoint ``step`` with the step ``log`` (collective): the functions of
        :meth:`checkpoint_functions` and Newton's start (:class:`NewtonStart`)."""
        start = NewtonStart.of(self)
        store.write(step, self.checkpoint_functions() + start.functions, log, solver=start.record)

    def restart_from(self, store: CheckpointStore, step: int) -> list[dict]:
        """Continue from checkpoint ``step`` of ``store`` (collective); its step log.  A
        checkpoint without Newton's start (of an earlier version) starts the next step from
        zero."""
        record = store.solver_record(step)
        start = NewtonStart.reading(self, record)
        log = store.read(step, self.checkpoint_functions() + start.functions)
        if log:
            self._place_cores(log[-1])
        self.restore(step)
        start.restore()
        return log

    def restore(self, step: int) -> None:
        """After the checkpoint functions were filled from a checkpoint of ``step``."""
        if self.motion is not None:
            self.motion.set_positions(self._positions)
            self.problem.refresh_geometry()
        self.step_index = step
        if self.wall_state is not None:
            self.wall_state.update()
        if self.state is not None:
            self.history = PointHistory(self.history.window)
            self._record_path(step, trace_d=None)

    def _record_path(self, step: int, trace_d) -> None:
        """The state's margin (checked at the next step) and the points' path row of ``step``."""
        self.margin = self.increment.plane_stress_margin()
        e = owned_values(self.state.void_ratio)[:, 0]
        scale = self.parameters.d / self.problem.geometry.b
        self.history.record(
            step,
            owned_values(self.state.sigma),
            e,
            np.zeros_like(e) if trace_d is None else trace_d / scale,
            self.margin,
        )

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
        return StepRecord(
            **record, wall_s=self.comm.allreduce(time.perf_counter() - start, op=MPI.MAX)
        )

    def _step(self, n: int) -> dict:
        if self.state is not None:
            margin = self.increment.least(self.margin)
            if not margin.value > 0:  # NaN too
                self._stop(
                    n,
                    margin,
                    "plane_stress_margin",
                    f"cannot start: in the state after step {n - 1} the plane-stress condition has "
                    f"no unique root, 1 - |gamma|/|beta| = {margin.value:.3g} (must be > 0; "
                    "docs/model.md §2)",
                )
        if self._cold_next or not self.warm_start:
            self.problem.reset_unknowns()
        result = self.problem.solve(f"step {n}")
        du = self.problem.increment(into=self.du)
        record = dict(
            steadiness_max=None,
            steadiness_median=None,
            void_ratio_min=None,
            void_ratio_max=None,
            trace_abs_min_kpa=None,
            sigma33_drift=None,
            slip_fraction=None,
            open_fraction=None,
            critical_ratio_min=None,
            critical_ratio_mean=None,
            critical_ratio_max=None,
        )
        if self.state is not None:
            self.increment.evaluate()
            check = self.increment.check()
            if not check.admissible:
                self._inadmissible(n, check)
            # docs/model.md §4, from the Δσ just evaluated at the state's points (forms' quadrature)
            p = self.parameters
            steadiness = steadiness_of(
                owned_values(self.increment.dsigma)[:, :3],
                p.sigma33_kpa * 1e-3,
                p.d / self.problem.geometry.b,
                self.comm,
            )
            trace_d = self.increment.trace_d()
            if self.problem.wall is not None:
                # before the promotion: afterwards the wall's t⁰ holds this step's traction already
                wall = self.problem.interface_report()
                record.update(
                    slip_fraction=wall["slip_fraction"], open_fraction=wall["open_fraction"]
                )
                self.last_interface = wall
            self.increment.promote()
            self.problem.promote_interface()  # the wall's traction and opening (docs/model.md §9)
            if self.wall_state is not None:
                self.wall_state.update()
            self._record_path(n, trace_d)
            record.update(
                steadiness_max=steadiness.max,
                steadiness_median=steadiness.median,
                **state_extremes(self.state, self.initial.sigma33_mpa, self.problem.medium.law),
            )
        self.u.x.array[:] += du.x.array
        increments = self.problem.rigid_increments()
        rigid = [
            (centre.copy(), omega, shift)
            for centre, (omega, shift) in zip(self.problem.centres, increments, strict=True)
        ]
        for i, (omega, _) in enumerate(increments):
            self.core_angles_deg[i] += math.degrees(omega)
        if self.motion is not None:
            self.problem.move_cores(increments)
            try:
                if self.follow is None:
                    self.motion.move(du, rigid)
                else:
                    self.follow.place(self.problem.centres, self.core_angles_deg)
            except HypoflowError as exc:
                raise type(exc)(f"step {n}: {exc}") from None
            self.problem.refresh_geometry()
        record.update(self._placement())
        self.step_index, self.last = n, result
        return dict(
            step=n,
            omega=result.omega,
            reduction_coefficient=result.reduction_coefficient,
            lag_deg_per_cycle=result.lag_deg_per_cycle,
            newton_iterations=result.newton.iterations,
            newton_residual=result.newton.residual,
            **record,
        )

    def _symmetry_periods(self) -> list[float | None]:
        """The turn after which each core's section is itself again, degrees, for the core
        frame's wrap: 0 for a disc (its turn changes no geometry, so its mesh does not turn and
        the core frame is the paper frame for it); for a medium without a state 180 for an
        ellipse and 360 for a user's core; none with a state (it turns with the mesh, which must
        then turn all the way)."""
        periods: list[float | None] = []
        for core in self.problem.geometry.cores:
            if getattr(core, "circular", False):
                periods.append(0.0)
            elif self.state is not None:
                periods.append(None)
            else:
                periods.append(180.0 if hasattr(core, "circular") else 360.0)
        return periods

    def _placement(self) -> dict:
        """The cores' orientation and, with several or translating ones, their placement: the
        step log's ``core_angle_deg`` and ``cores``."""
        if not self.core_angles_deg:
            return {"core_angle_deg": None, "cores": None}
        cores = None
        if len(self.core_angles_deg) > 1 or self.problem.translating:
            cores = [
                [float(c[0]), float(c[1]), angle]
                for c, angle in zip(self.problem.centres, self.core_angles_deg, strict=True)
            ]
        return {"core_angle_deg": self.core_angles_deg[0], "cores": cores}

    def _place_cores(self, record: dict) -> None:
        """The cores where the step log's ``record`` leaves them (a restart)."""
        if record.get("core_angle_deg") is None:
            return
        if record.get("cores"):
            for i, (x1, x2, angle) in enumerate(record["cores"]):
                self.problem.centres[i][:] = (x1, x2)
                self.core_angles_deg[i] = angle
        else:
            self.core_angles_deg[0] = record["core_angle_deg"]

    def _inadmissible(self, n: int, check) -> None:
        if check.max_trace.value >= 0:
            self._stop(
                n,
                check.max_trace,
                "trace",
                "the state left the admissible range: tr sigma = "
                f"{check.max_trace.value * 1e3:+.4g} kPa (must be < 0)",
            )
        if check.min_void_ratio.value <= 0:
            self._stop(
                n,
                check.min_void_ratio,
                "void_ratio",
                "the state left the admissible range: void ratio e = "
                f"{check.min_void_ratio.value:.4g} (must be > 0)",
            )
        law = self.problem.medium.law
        self._stop(
            n,
            check.min_domain_margin,
            "law_domain",
            f"the state left the domain of the law ({law.law}: {law.domain}): "
            f"{check.domain_detail}, margin {check.min_domain_margin.value:.4g} (must be > 0)",
        )

    def _stop(self, n: int, where: WorstPoint, quantity: str, what: str) -> None:
        """Raise the stop of step ``n`` at ``where``, with the path of that point (collective)."""
        x1, x2 = where.x
        path = self.history.path_of(where, self.comm)
        shown = path[-3:]
        trail = "; ".join(
            f"step {r['step']}: tr sigma {r['trace_kpa']:.4g} kPa, e {r['void_ratio']:.4g}, "
            f"tr D/(d/b) {r['trace_d_over_d']:+.3g}, margin {r['plane_stress_margin']:.3g}"
            for r in shown
        )
        raise InadmissibleStateError(
            f"step {n}: {what} at (x1, x2) = ({x1:.4f}, {x2:.4f}) (there, {trail})",
            point=(x1, x2),
            path=path,
            quantity=quantity,
        )


def _is_scalar(f: dolfinx.fem.Function) -> bool:
    """A function of the real space (ω): one value, kept in the checkpoint's JSON record."""
    index_map = f.function_space.dofmap.index_map
    return index_map.size_global * f.function_space.dofmap.index_map_bs == 1


def _same_everywhere(comm: MPI.Comm, a: np.ndarray, b: np.ndarray) -> bool:
    return bool(comm.allreduce(np.array_equal(a, b), op=MPI.LAND))


class NewtonStart:
    """Where the next step's Newton starts, as a checkpoint holds it (module docstring): the
    unknowns (a warm start) and the kept factorisation's linearisation point, as ``functions``
    (adios4dolfinx) and ``record`` (the step's ``solver.json``: what is stored, and the real-space
    values and the constants exactly, as JSON numbers)."""

    def __init__(self, driver: LoadStepDriver, record: dict | None) -> None:
        self.driver, self.record = driver, record
        self.functions: list[dolfinx.fem.Function] = []
        self._twins: dict[int, dolfinx.fem.Function] = {}  # coefficient index -> its stored values
        self._positions: dolfinx.fem.Function | None = None
        self._kept = False  # whether the record's factorisation is this problem's

    @property
    def _newton(self):
        return self.driver.problem.problem

    def _warm(self) -> bool:
        return bool(self.record and self.record.get("warm") and self.driver.warm_start)

    def _vector_unknowns(self) -> list[dolfinx.fem.Function]:
        return [f for f in self.driver.problem.unknowns if not _is_scalar(f)]

    # -- writing
    @classmethod
    def of(cls, driver: LoadStepDriver) -> NewtonStart:
        """What ``driver`` would start its next step from (collective)."""
        warm = driver.warm_start and not driver._cold_next
        start = cls(driver, {"warm": warm, "scalars": {}, "kept": None})
        if warm:
            start.functions += start._vector_unknowns()
            start.record["scalars"] = {
                f.name: f.x.array[:1].tolist() for f in driver.problem.unknowns if _is_scalar(f)
            }
            kept = start._newton.kept_factorisation()
            if kept is not None:
                start.record["kept"] = start._kept_record(kept)
        return start

    def _kept_record(self, kept: KeptFactorisation) -> dict:
        """The record of ``kept``; the coefficients that differ from the current ones (and the
        node positions, if they do) become functions to write."""
        comm = self.driver.comm
        coefficients = []
        pairs = zip(self._newton.coefficients, kept.coefficients, strict=True)
        for i, (f, values) in enumerate(pairs):
            entry: dict = {"name": f.name, "stored": None, "scalar": None}
            if _is_scalar(f):
                entry["scalar"] = values[:1].tolist()
            elif not _same_everywhere(comm, values, f.x.array):
                twin = dolfinx.fem.Function(f.function_space, name=f"kept_{i}_{f.name}")
                twin.x.array[:] = values
                self.functions.append(twin)
                entry["stored"] = twin.name
            coefficients.append(entry)
        geometry = self.driver.mesh.geometry
        moved = not _same_everywhere(comm, kept.geometry, geometry.x)
        if moved:  # the Lagrangian frame: the node positions then, as a function of V
            now = geometry.x.copy()
            geometry.x[:] = kept.geometry
            twin = dolfinx.fem.Function(self.driver.problem.V, name="kept_positions")
            self.driver.motion.positions(twin)
            geometry.x[:] = now
            self.functions.append(twin)
        return {
            "krylov_iterations": kept.krylov_iterations,
            "coefficients": coefficients,
            "constants": [c.tolist() for c in kept.constants],
            "positions": "kept_positions" if moved else None,
        }

    # -- reading
    @classmethod
    def reading(cls, driver: LoadStepDriver, record: dict | None) -> NewtonStart:
        """The functions to fill from a checkpoint whose ``solver.json`` is ``record``."""
        start = cls(driver, record)
        if not start._warm():
            return start
        start.functions += start._vector_unknowns()
        kept = record.get("kept")
        names = [f.name for f in start._newton.coefficients]
        # another problem's factorisation (of another version) is not restored: built anew
        start._kept = kept is not None and [c["name"] for c in kept["coefficients"]] == names
        if not start._kept:
            return start
        pairs = zip(start._newton.coefficients, kept["coefficients"], strict=True)
        for i, (f, entry) in enumerate(pairs):
            if entry["stored"] is not None:
                start._twins[i] = dolfinx.fem.Function(f.function_space, name=entry["stored"])
                start.functions.append(start._twins[i])
        if kept["positions"] is not None:
            start._positions = dolfinx.fem.Function(driver.problem.V, name=kept["positions"])
            start.functions.append(start._positions)
        return start

    def restore(self) -> None:
        """After the functions were read and the driver restored (collective): the unknowns and
        the kept factorisation as the run left them."""
        if not self._warm():
            return
        for f in self.driver.problem.unknowns:
            if _is_scalar(f):
                f.x.array[:] = self.record["scalars"][f.name][0]
            else:
                f.x.scatter_forward()
        self.driver._cold_next = False
        if self._kept:
            self._newton.restore_kept_factorisation(self._kept_factorisation())

    def _kept_factorisation(self) -> KeptFactorisation:
        kept = self.record["kept"]
        coefficients = []
        pairs = zip(self._newton.coefficients, kept["coefficients"], strict=True)
        for i, (f, entry) in enumerate(pairs):
            if entry["scalar"] is not None:
                coefficients.append(np.full_like(f.x.array, entry["scalar"][0]))
            elif i in self._twins:
                self._twins[i].x.scatter_forward()
                coefficients.append(self._twins[i].x.array.copy())
            else:  # the current values, as they were when the checkpoint was written
                coefficients.append(f.x.array.copy())
        geometry = self.driver.mesh.geometry
        positions = geometry.x.copy()
        if self._positions is not None:
            self.driver.motion.set_positions(self._positions)
            positions, geometry.x[:] = geometry.x.copy(), positions
        return KeptFactorisation(
            coefficients,
            [np.asarray(c, dtype=geometry.x.dtype) for c in kept["constants"]],
            positions,
            int(kept["krylov_iterations"]),
        )
