"""The evolving state of the medium: stress and void ratio at the quadrature points (Eq. 13).

The law (Eq. 3) is evaluated only at the cell quadrature points of the forms
(:data:`hypoflow.fe.problem.QUADRATURE_DEGREE`), so that is where the state is kept: a quadrature
space holds ``(σ11, σ22, σ12, σ33)`` and another ``e``.  Updating there is Eq. (13) exactly,
with no projection between steps; a discontinuous polynomial space would smear the state each
step (Δσ is a nonlinear function of the DG1 strains of P2 displacements, not a DG1 field).
For ParaView the state is L²-projected onto DG1 (:class:`StateProjection`), output only.

Units: MPa (tension positive), as in :mod:`hypoflow.laws`.  By plane symmetry σ13 = σ23 = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import basix.ufl
import dolfinx
import numpy as np
import ufl
from mpi4py import MPI

from hypoflow.fe.media import Hypoplastic
from hypoflow.fe.problem import QUADRATURE_DEGREE, CoreProblem
from hypoflow.fe.solver import destroy_linear_problem, direct_linear_problem
from hypoflow.homogeneous.plane import HomogeneousState, kinematics, stress_tensor
from hypoflow.laws import Law, void_ratio_rate
from hypoflow.laws.algebra import UFL

__all__ = [
    "COMPONENTS",
    "Admissibility",
    "MaterialState",
    "PointHistory",
    "StateIncrement",
    "StateProjection",
    "WorstPoint",
    "owned_values",
    "state_extremes",
]

#: order of the stored stress components
COMPONENTS = ("sigma11", "sigma22", "sigma12", "sigma33")


class MaterialState:
    """σ and e as quadrature functions on ``mesh`` (the coefficients of the compiled forms)."""

    def __init__(self, mesh: dolfinx.mesh.Mesh) -> None:
        cell = mesh.basix_cell()
        self.mesh = mesh
        self.sigma = dolfinx.fem.Function(
            dolfinx.fem.functionspace(
                mesh, basix.ufl.quadrature_element(cell, value_shape=(4,), degree=QUADRATURE_DEGREE)
            ),
            name="sigma",
        )
        self.void_ratio = dolfinx.fem.Function(
            dolfinx.fem.functionspace(
                mesh, basix.ufl.quadrature_element(cell, value_shape=(), degree=QUADRATURE_DEGREE)
            ),
            name="void_ratio",
        )

    @property
    def points(self) -> np.ndarray:
        """Reference coordinates of the quadrature points of one cell."""
        return self.void_ratio.function_space.element.interpolation_points()

    def tensor(self) -> ufl.core.expr.Expr:
        s = self.sigma
        return stress_tensor(s[0], s[1], s[2], s[3], UFL)

    def set_homogeneous(self, state: HomogeneousState) -> None:
        self.sigma.x.array.reshape(-1, 4)[:] = [
            state.sigma11_mpa,
            state.sigma22_mpa,
            state.sigma12_mpa,
            state.sigma33_mpa,
        ]
        self.void_ratio.x.array[:] = state.void_ratio

    def functions(self) -> list[dolfinx.fem.Function]:
        return [self.sigma, self.void_ratio]


@dataclass(frozen=True)
class WorstPoint:
    """Where a quantity is worst over all ranks: its value and the point (x1, x2)."""

    value: float
    x: tuple[float, float]
    rank: int = 0  # where the point is owned, and its index among that rank's points
    index: int = -1


@dataclass(frozen=True)
class Admissibility:
    """Of a candidate state: the largest tr σ (must be < 0), the smallest e (must be > 0) and the
    least margin of the law's own domain (:meth:`~hypoflow.laws.Law.domain_margin`, must be > 0)."""

    max_trace: WorstPoint  # MPa
    min_void_ratio: WorstPoint
    min_domain_margin: WorstPoint
    domain_detail: str  # the law's words for the state at the least margin

    @property
    def admissible(self) -> bool:
        return (
            self.max_trace.value < 0
            and self.min_void_ratio.value > 0
            and self.min_domain_margin.value > 0
        )


def _worst(comm: MPI.Comm, values: np.ndarray, coords: np.ndarray, largest: bool) -> WorstPoint:
    """Global extreme of ``values`` with the coordinates where it occurs (collective)."""
    if values.size:
        i = int(np.argmax(values) if largest else np.argmin(values))
        local = (float(values[i]), float(coords[i, 0]), float(coords[i, 1]), comm.rank, i)
    else:
        local = (-np.inf if largest else np.inf, np.nan, np.nan, comm.rank, -1)
    candidates = comm.allgather(local)
    value, x1, x2, rank, index = (max if largest else min)(candidates, key=lambda c: c[0])
    return WorstPoint(value, (x1, x2), rank, index)


def owned_values(f: dolfinx.fem.Function) -> np.ndarray:
    """The values of a quadrature function at this rank's own points, one row a point."""
    bs = f.function_space.dofmap.index_map_bs
    return f.x.array.reshape(-1, bs)[: f.function_space.dofmap.index_map.size_local]


class StateIncrement:
    """Δσ (Eq. 7, with Δσ13 = Δσ23 = 0) and Δe (Eq. 4) of the step just solved, at the quadrature
    points of the state, compiled once for the problem; promotes them (Eq. 13)."""

    def __init__(self, problem: CoreProblem, state: MaterialState) -> None:
        medium = problem.medium
        if not isinstance(medium, Hypoplastic):
            raise TypeError("a material state evolves in the hypoplastic medium only")
        self.problem, self.state = problem, state
        mesh = problem.mesh
        increment = medium.full_increment(problem.grad_du, problem.extras)
        D, _ = kinematics(problem.grad_du, medium.d33(problem.grad_du, problem.extras), UFL)
        points = state.points
        self._dsigma = dolfinx.fem.Expression(
            ufl.as_vector([increment[0, 0], increment[1, 1], increment[0, 1], increment[2, 2]]),
            points,
        )
        self._de = dolfinx.fem.Expression(void_ratio_rate(state.void_ratio, D, UFL), points)
        self._x = dolfinx.fem.Expression(ufl.SpatialCoordinate(mesh), points)
        self._margin = dolfinx.fem.Expression(medium.plane_stress_margin(), points)
        self.dsigma = dolfinx.fem.Function(state.sigma.function_space, name="dsigma")
        self.de = dolfinx.fem.Function(state.void_ratio.function_space, name="de")
        self.n_owned = mesh.topology.index_map(mesh.topology.dim).size_local

    def evaluate(self) -> None:
        self.dsigma.interpolate(self._dsigma)
        self.de.interpolate(self._de)

    def coordinates(self) -> np.ndarray:
        """Physical coordinates of the owned quadrature points, in the state's dof order."""
        cells = np.arange(self.n_owned, dtype=np.int32)
        x = self._x.eval(self.problem.mesh, cells).reshape(-1, 2)
        # a quadrature space numbers its dofs cell by cell, point by point
        dofs = self.state.void_ratio.function_space.dofmap.list[cells].ravel()
        out = np.empty_like(x)
        out[dofs] = x
        return out

    def plane_stress_margin(self) -> np.ndarray:
        """``1 − |γ|/|β|`` of the current state at the owned points, in the state's dof order
        (docs/model.md §2): where it is ≤ 0, Δσ33 = 0 has no unique root and a step cannot be
        posed."""
        cells = np.arange(self.n_owned, dtype=np.int32)
        margin = np.empty(len(cells) * len(self.state.points))
        margin[self.state.void_ratio.function_space.dofmap.list[cells].ravel()] = self._margin.eval(
            self.problem.mesh, cells
        ).ravel()
        return margin

    def least(self, values: np.ndarray) -> WorstPoint:
        """The least of ``values`` at the owned points, where it is (collective)."""
        return _worst(self.problem.mesh.comm, values, self.coordinates(), largest=False)

    def trace_d(self) -> np.ndarray:
        """tr D of the step just solved at the owned points (from Δe = (1 + e) tr D, Eq. 4)."""
        return owned_values(self.de)[:, 0] / (1 + owned_values(self.state.void_ratio)[:, 0])

    def check(self) -> Admissibility:
        """Admissibility of σ + Δσ, e + Δe (collective), before anything is promoted."""
        s = owned_values(self.state.sigma) + owned_values(self.dsigma)
        e = owned_values(self.state.void_ratio)[:, 0] + owned_values(self.de)[:, 0]
        x = self.coordinates()
        comm = self.problem.mesh.comm
        trace = s[:, 0] + s[:, 1] + s[:, 3]
        law = self.problem.medium.law
        with np.errstate(
            invalid="ignore", divide="ignore"
        ):  # outside the domain: NaN, reported below
            margin = law.domain_margin(np.minimum(trace, 0.0), np.maximum(e, 0.0))
        least = _worst(comm, np.nan_to_num(margin, nan=-np.inf), x, largest=False)
        detail = None
        if comm.rank == least.rank:
            with np.errstate(invalid="ignore", divide="ignore"):
                detail = law.domain_violation(float(trace[least.index]), float(e[least.index]))
        return Admissibility(
            _worst(comm, trace, x, largest=True),
            _worst(comm, e, x, largest=False),
            least,
            comm.bcast(detail, root=least.rank),
        )

    def promote(self) -> None:
        """σ ← σ + Δσ, e ← e + Δe (Eq. 13)."""
        self.state.sigma.x.array[:] += self.dsigma.x.array
        self.state.void_ratio.x.array[:] += self.de.x.array


class PointHistory:
    """The last ``window`` steps of the path of every point of the state on this rank: tr σ (kPa),
    e, tr D/(d/b) of the step, and the plane-stress margin; so that a run that stops can show how
    the point where it stopped got there (issue: the stress path at that point)."""

    COLUMNS = ("step", "trace_kpa", "void_ratio", "trace_d_over_d", "plane_stress_margin")

    def __init__(self, window: int = 100) -> None:
        self.window = window
        self._rows: list[tuple[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = []

    def record(
        self,
        step: int,
        sigma: np.ndarray,
        void_ratio: np.ndarray,
        trace_d_over_d: np.ndarray,
        margin: np.ndarray,
    ) -> None:
        trace_kpa = 1e3 * (sigma[:, 0] + sigma[:, 1] + sigma[:, 3])
        self._rows.append(
            (step, trace_kpa, void_ratio.copy(), trace_d_over_d.copy(), margin.copy())
        )
        del self._rows[: -self.window]

    def path(self, index: int) -> list[dict]:
        """The rows of point ``index`` (this rank's numbering), oldest first."""
        return [
            dict(zip(self.COLUMNS, (step, *(float(a[index]) for a in arrays)), strict=True))
            for step, *arrays in self._rows
        ]

    def path_of(self, worst: WorstPoint, comm: MPI.Comm) -> list[dict]:
        """The path of the point ``worst`` names, on every rank (collective)."""
        return comm.bcast(
            self.path(worst.index) if comm.rank == worst.rank and worst.index >= 0 else [],
            root=worst.rank,
        )


def state_extremes(
    state: MaterialState, sigma33_initial_mpa: float, law: Law
) -> dict[str, float | None]:
    """min/max e, min |tr σ| (kPa), the drift of σ33, max |σ33 − σ33⁰|/|σ33⁰|, and for a law with
    a critical state the least, mean and largest e/e_c(p) (docs/model.md §10), over all
    quadrature points (collective; the mean is that of the points, not weighted by area)."""
    comm = state.mesh.comm
    e = owned_values(state.void_ratio)[:, 0]
    s = owned_values(state.sigma)
    n = len(e)
    trace = np.abs(s[:, 0] + s[:, 1] + s[:, 3])
    big = np.inf
    return {
        "void_ratio_min": comm.allreduce(float(e.min()) if n else big, op=MPI.MIN),
        "void_ratio_max": comm.allreduce(float(e.max()) if n else -big, op=MPI.MAX),
        "trace_abs_min_kpa": 1e3 * comm.allreduce(float(trace.min()) if n else big, op=MPI.MIN),
        "sigma33_drift": comm.allreduce(
            float(np.abs(s[:, 3] - sigma33_initial_mpa).max()) if n else 0.0, op=MPI.MAX
        )
        / abs(sigma33_initial_mpa),
        **_critical_ratio(comm, e, -trace, law),
    }


def _critical_ratio(
    comm: MPI.Comm, e: np.ndarray, trace: np.ndarray, law: Law
) -> dict[str, float | None]:
    e_c = law.critical_void_ratio(trace)
    if e_c is None:
        return {"critical_ratio_min": None, "critical_ratio_mean": None, "critical_ratio_max": None}
    ratio = e / e_c
    total, count = comm.allreduce(float(ratio.sum())), comm.allreduce(len(ratio))
    return {
        "critical_ratio_min": comm.allreduce(
            float(ratio.min()) if len(ratio) else np.inf, op=MPI.MIN
        ),
        "critical_ratio_mean": total / count,
        "critical_ratio_max": comm.allreduce(
            float(ratio.max()) if len(ratio) else -np.inf, op=MPI.MAX
        ),
    }


class StateProjection:
    """L² projection of the state onto DG1 for ParaView (σ in kPa), compiled once."""

    def __init__(self, state: MaterialState) -> None:
        mesh = state.mesh
        dx = ufl.Measure("dx", domain=mesh, metadata={"quadrature_degree": QUADRATURE_DEGREE})
        T = dolfinx.fem.functionspace(mesh, ("DG", 1, (4,)))
        S = dolfinx.fem.functionspace(mesh, ("DG", 1))
        self.sigma_kpa = dolfinx.fem.Function(
            T, name="sigma_kpa"
        )  # sigma11, sigma22, sigma12, sigma33
        self.void_ratio = dolfinx.fem.Function(S, name="void_ratio")
        self._solves = []
        for target, source in (
            (self.sigma_kpa, 1e3 * state.sigma),
            (self.void_ratio, state.void_ratio),
        ):
            p, q = ufl.TrialFunction(target.function_space), ufl.TestFunction(target.function_space)
            self._solves.append(
                direct_linear_problem(ufl.inner(p, q) * dx, ufl.inner(source, q) * dx, target)
            )

    def update(self) -> list[dolfinx.fem.Function]:
        for solve in self._solves:
            solve.solve()
        return [self.sigma_kpa, self.void_ratio]

    def destroy(self) -> None:
        for solve in self._solves:
            destroy_linear_problem(solve)
