"""Newton's method for blocked nonlinear problems, by PETSc SNES (docs/model.md §4, Eqs. 11–12).

:class:`BlockedNonlinearProblem` keeps its signature close to DOLFINx 0.10's
``dolfinx.fem.petsc.NonlinearProblem(F, u, bcs=..., J=..., petsc_options_prefix=...,
petsc_options=...)`` so that moving to 0.10 is small; with 0.9 it assembles with
``assemble_vector_block`` / ``assemble_matrix_block``.

:func:`direct_linear_problem` is the linear counterpart (auxiliary fields: the rotation lift,
projections), a ``dolfinx.fem.petsc.LinearProblem`` by MUMPS LU.

Both own PETSc objects, freed by ``destroy()`` and :func:`destroy_linear_problem`, which every
rank must call at the same point: freeing MUMPS is collective, and left to Python's object
lifetimes it can happen at different moments on different ranks (an exception caught on one rank
only keeps its caller's frame, and the objects there, alive until the cyclic collector runs): a
hang under mpirun.

Convergence is measured in the max norm of the residual, as in the paper (``max_i |F_i| < ε``):
converged when ``‖F‖∞ ≤ max(atol, rtol ‖F₀‖∞)``, with ``F₀`` the residual of the zero guess
(the step's load) whatever Newton starts from.  The default is relative (``rtol = 1e-10``,
``atol = 0``) because the residual scales with the load parameter d; the paper's absolute
criterion is ``rtol = 0, atol = 1e-9``.

This criterion is hypoflow's, whatever the PETSc options say: SNES's own verdict is not enough
(``-hypoflow_snes_type ksponly`` and ``-hypoflow_snes_convergence_test skip`` report success
after any number of iterations).  After every SNESSolve the residual of the answer, assembled by
hypoflow's own residual callback at the returned unknowns, is checked against it
(:meth:`BlockedNonlinearProblem._checked_residual`); a solve that fails the check raises
:class:`ConvergenceError`.  When the last residual assembled was at the returned unknowns to the
bit (Newton ends so: its line search assembles at the new iterate), its norm is taken and the
check assembles nothing; otherwise (``ksponly``, whose answer is never assembled) it costs one
residual assembly.  Every path judges by it: a cold solve, a warm start and its redo from
zero (``reuse``), and each stage and line search of the frictional wall (with that wall's
``atol``).

Two schemes (``newton_scheme``, docs/model.md §4 "Cost of a step") for the direct linear solver:

``fresh``
    each iteration's Jacobian is factorised (MUMPS LU, KSP ``preonly``): exact Newton.
``reuse`` (the default)
    the linear systems are solved by GMRES preconditioned by an LU factorisation that is kept
    across iterations and across solves, in a matrix of its own, and refreshed (a copy of the
    Jacobian, factorised numerically) only when the last linear solve needed more than
    :data:`REFACTOR_AFTER_KRYLOV_ITS` Krylov iterations.  A solve that starts from zero is exact
    Newton (a factorisation at every iteration, KSP ``preonly``): the ``fresh`` scheme's Newton.
    A solve from a nonzero guess (a warm start) that fails is redone from zero that way.

In both the sparsity pattern of the matrices is fixed, so MUMPS' analysis (the symbolic
factorisation) is done once per problem.  With ``linear_solver="iterative"``
(:mod:`hypoflow.fe.linear_solver`) every linear system is solved by preconditioned GMRES, the
preconditioner built from each Jacobian; the schemes then differ only in the warm start.

What the ``reuse`` scheme carries from one solve to the next is state of the computation, as the
unknowns are: the kept matrix and whether the next Jacobian refreshes it.  The matrix is the
Jacobian at its *linearisation point*, the values of the forms' coefficients and constants and
of the mesh geometry when it was taken; :meth:`BlockedNonlinearProblem.kept_factorisation` gives
that point and :meth:`BlockedNonlinearProblem.restore_kept_factorisation` rebuilds the matrix
from it (assembled at that point, factorised when next used), so that a run restarted from a
checkpoint holding it solves exactly as the uninterrupted run (docs/verification.md "Restart").
"""

from __future__ import annotations

import math
import re
import sys
import weakref
from collections.abc import Sequence
from dataclasses import dataclass, field

import dolfinx
import dolfinx.fem.petsc
import numpy as np
import ufl
from mpi4py import MPI
from petsc4py import PETSc

from hypoflow.fe.linear_solver import (
    DEFAULT_LINEAR_SOLVER,
    check_linear_solver,
    configure_direct,
    configure_iterative,
    default_option,
    user_option,
)
from hypoflow.support.errors import ConvergenceError, InputError

__all__ = [
    "BlockedNonlinearProblem",
    "DIRECT_LU_OPTIONS",
    "KeptFactorisation",
    "NewtonReport",
    "DEFAULT_PETSC_OPTIONS",
    "NEWTON_SCHEMES",
    "DEFAULT_NEWTON_SCHEME",
    "REFACTOR_AFTER_KRYLOV_ITS",
    "check_newton_scheme",
    "check_petsc_options",
    "destroy_linear_problem",
    "direct_linear_problem",
    "jacobian_blocks",
    "unused_petsc_options",
]

#: What both schemes share.  The Krylov method is the scheme's (``preonly`` or GMRES) and, with the
#: preconditioner, the linear solver's (:mod:`hypoflow.fe.linear_solver`); both are set on the KSP
#: object itself, not in the options database: the database is one per process, and a value put
#: there for one problem would be read by the next one, whatever its scheme.
DEFAULT_PETSC_OPTIONS: dict[str, object] = {
    "snes_type": "newtonls",
    "snes_linesearch_type": "basic",
    "snes_max_it": 25,
}

NEWTON_SCHEMES = ("reuse", "fresh")
DEFAULT_NEWTON_SCHEME = "reuse"

#: ``reuse``: the factorisation is refreshed once a linear solve needed more GMRES iterations than
#: this.  A GMRES iteration costs about one triangular solve with the factors, 1/20 to 1/25 of a
#: numeric factorisation (10k and 40k DOFs, 1 rank), and a step makes 2 to 3 linear solves; of
#: 3, 5, 8, 12 and 20, 8 gave the cheapest steps on one rank at both sizes (benchmarks/step_cost.py,
#: docs/results.md "Cost of a step of a run").
REFACTOR_AFTER_KRYLOV_ITS = 8
#: GMRES' relative tolerance (preconditioned residual) in the ``reuse`` scheme: an inexact Newton
#: step; Newton's own criterion on ‖F‖∞ decides convergence, so this changes the path, not the
#: answer beyond Newton's tolerance.
KRYLOV_RTOL = 1e-6
KRYLOV_MAX_IT = 100


def check_newton_scheme(scheme: object) -> str:
    """``scheme`` if it is one of :data:`NEWTON_SCHEMES`, else a one-line :class:`InputError`."""
    if scheme not in NEWTON_SCHEMES:
        raise InputError(
            f"newton_scheme must be one of {', '.join(NEWTON_SCHEMES)} (got {scheme!r})",
            "newton_scheme",
        )
    return scheme


def check_petsc_options(options: dict[str, object], prefix: str = "hypoflow_") -> None:
    """Refuse a solver option PETSc cannot read (an unknown SNES/KSP/PC type, a number that is
    not one, a factorisation package that is not there) before any work, one option at a time so
    that the message names it.

    Each is tried on a throwaway serial SNES under a prefix of its own, as PETSc reads it in the
    solver: an option of a sub-solver (``fieldsplit_0_pc_type``) as its own (``pc_type``); one of
    a preconditioner's implementation (``pc_fieldsplit_*``, ``pc_factor_*``, ``mat_mumps_*``)
    with that preconditioner chosen, since PETSc reads it only then; and, but for the
    preconditioners that need the solver's own fields or code (fieldsplit, shell, python), set
    up on a 4 × 4 diagonal matrix, which is where a factorisation package is looked up and the
    options of MUMPS are read."""
    database = PETSc.Options()
    probe = "hypoflowprobe_"
    for key, value in options.items():
        own = _as_read(key)
        implied = {} if own.startswith("pc_type") else _implied_by(own)
        for name, setting in {**implied, own: value}.items():
            database.setValue(probe + name, setting)
        try:
            _probe(probe)
        except PETSc.Error as exc:
            reason = str(exc).splitlines()[-1].removeprefix("[0] ").strip()
            reason = reason.replace(f"-{probe}", f"-{prefix}")
            shown = f"-{prefix}{key}" + (f" {value}" if value != "" else "")
            raise InputError(f"PETSc option {shown}: {reason}", "petsc") from None
        finally:
            for name in {**implied, own: value}:
                database.delValue(probe + name)


#: a preconditioner's own options, and the preconditioner (and factorisation package) with which
#: PETSc reads them
_IMPLIED_PC: dict[str, dict[str, str]] = {
    "pc_fieldsplit_": {"pc_type": "fieldsplit"},
    "pc_factor_": {"pc_type": "lu"},
    "mat_mumps_": {"pc_type": "lu", "pc_factor_mat_solver_type": "mumps"},
    "pc_gamg_": {"pc_type": "gamg"},
    "pc_mg_": {"pc_type": "mg"},
    "pc_asm_": {"pc_type": "asm"},
    "pc_bjacobi_": {"pc_type": "bjacobi"},
    "pc_hypre_": {"pc_type": "hypre"},
}

#: preconditioners that cannot be set up without the solver's fields or the user's code
_NOT_SET_UP = ("fieldsplit", "shell", "python", "composite")

_OBJECT = re.compile(r"(?:^|_)((?:snes|ksp|pc|mat)_.*)$")


def _as_read(key: str) -> str:
    """The option as its solver object reads it: ``fieldsplit_0_pc_type`` → ``pc_type``."""
    match = _OBJECT.search(key)
    return match.group(1) if match else key


def _implied_by(key: str) -> dict[str, str]:
    return next((pc for start, pc in _IMPLIED_PC.items() if key.startswith(start)), {})


def _probe(prefix: str) -> None:
    """A serial SNES reading the options under ``prefix``, its KSP set up on a tiny matrix."""
    snes = PETSc.SNES().create(PETSc.COMM_SELF)
    matrix = PETSc.Mat().createAIJ([4, 4], nnz=1, comm=PETSc.COMM_SELF)
    try:
        snes.setOptionsPrefix(prefix)
        snes.setFromOptions()
        ksp = snes.getKSP()
        if ksp.getPC().getType() in _NOT_SET_UP or ksp.getType() == "python":
            return
        for i in range(4):
            matrix.setValue(i, i, 1.0)
        matrix.assemble()
        ksp.setOperators(matrix)
        ksp.setUp()
    finally:
        matrix.destroy()
        snes.destroy()


def unused_petsc_options(options: dict[str, object], prefix: str = "hypoflow_") -> list[str]:
    """Those of ``options`` that no PETSc object has read (a misspelt name), as ``-prefix_key``.

    petsc4py does not expose ``PetscOptionsUsed``; it is called from the PETSc library this
    process has loaded.  Where that cannot be done, nothing is reported."""
    import ctypes

    try:
        with open("/proc/self/maps") as maps:
            library = next(
                line.split()[-1] for line in maps if "/libpetsc" in line and ".so" in line
            )
        used = ctypes.CDLL(library).PetscOptionsUsed
    except (OSError, StopIteration, AttributeError):
        return []
    unused = []
    for key in options:
        flag = ctypes.c_int(0)
        if used(None, f"{prefix}{key}".encode(), ctypes.byref(flag)) == 0 and not flag.value:
            unused.append(f"-{prefix}{key}")
    return unused


@dataclass
class KeptFactorisation:
    """The ``reuse`` scheme's kept matrix, as what rebuilds it: the arrays (ghosts included) of
    :attr:`BlockedNonlinearProblem.coefficients`, the values of its constants and the mesh
    geometry when it was taken (its linearisation point); ``krylov_iterations``, the last linear
    solve's, which decides whether the next Jacobian refreshes it."""

    coefficients: list[np.ndarray]
    constants: list[np.ndarray]
    geometry: np.ndarray
    krylov_iterations: int


@dataclass
class NewtonReport:
    """What one solve did: iterations, the max-norm residual history, PETSc's reason; whether it
    started from the zero guess (``cold``), its Krylov iterations, (``reuse`` scheme) the
    Newton iterations of a warm start that failed and was redone from zero, and the linear solver
    that gave the answer."""

    iterations: int
    residuals: list[float] = field(default_factory=list)
    reason: int = 0
    cold: bool = True
    linear_iterations: int = 0
    failed_warm_iterations: int | None = None
    linear_solver: str = "direct"
    #: ``‖F‖∞`` of the answer, checked by hypoflow after SNESSolve, and ``‖F₀‖∞``, the reference of
    #: the relative criterion (the module docstring)
    residual: float = math.nan
    reference: float = math.nan
    tolerance: float = math.nan

    @property
    def converged(self) -> bool:
        """SNES reports success and the answer meets hypoflow's criterion (NaN never does)."""
        return self.reason > 0 and self.residual <= self.tolerance


def _not_converged(what: str, report: NewtonReport, rtol: float, atol: float) -> str:
    """The one line of a solve that failed: SNES's reason, or hypoflow's criterion (the module
    docstring) with the value reached when SNES reported success without meeting it."""
    history = ", ".join(f"{r:.3e}" for r in report.residuals)
    if report.reason <= 0:
        return (
            f"{what}: Newton did not converge (SNES reason {report.reason}) after "
            f"{report.iterations} iterations; max-norm residual history: {history}"
        )
    return (
        f"{what}: Newton did not converge: the residual of the answer is |F|_inf = "
        f"{report.residual:.3e}, not <= max(atol, rtol |F0|_inf) = {report.tolerance:.3e} "
        f"(rtol {rtol:g}, atol {atol:g}, |F0|_inf {report.reference:.3e}), although SNES reported "
        f"success (reason {report.reason}) after {report.iterations} iterations"
    )


def jacobian_blocks(
    F: Sequence[ufl.Form], u: Sequence[dolfinx.fem.Function]
) -> list[list[ufl.Form]]:
    """``J[i][j] = ∂F_i/∂u_j``, UFL's derivatives of the residuals by each block (Eq. 11)."""
    return [
        [
            ufl.algorithms.expand_derivatives(
                ufl.derivative(Fi, uj, ufl.TrialFunction(uj.function_space))
            )
            for uj in u
        ]
        for Fi in F
    ]


def _unique(items) -> list:
    """``items`` without repeats, in their first order."""
    seen: dict[int, object] = {}
    for item in items:
        seen.setdefault(id(item), item)
    return list(seen.values())


def _is_empty(form: ufl.Form) -> bool:
    return form.empty() if hasattr(form, "empty") else False


class BlockedNonlinearProblem:
    """``F_i(u_0, …, u_n) = 0`` for the blocks ``u``, solved by SNES with a blocked Jacobian, by
    the ``newton_scheme`` of the module docstring."""

    def __init__(
        self,
        F: Sequence[ufl.Form],
        u: Sequence[dolfinx.fem.Function],
        bcs: Sequence[dolfinx.fem.DirichletBC] = (),
        J: Sequence[Sequence[ufl.Form | None]] | None = None,
        petsc_options_prefix: str = "hypoflow_",
        petsc_options: dict[str, object] | None = None,
        rtol: float = 1e-10,
        atol: float = 0.0,
        jit_options: dict | None = None,
        newton_scheme: str = DEFAULT_NEWTON_SCHEME,
        linear_solver: str = DEFAULT_LINEAR_SOLVER,
    ) -> None:
        self.scheme = check_newton_scheme(newton_scheme)
        self.linear_solver = check_linear_solver(linear_solver)
        self.fallback: str | None = None  # why an iterative problem went over to the direct solver
        self.u = list(u)
        self.bcs = list(bcs)
        if J is None:
            J = jacobian_blocks(F, self.u)
        J = [[None if (Jij is None or _is_empty(Jij)) else Jij for Jij in row] for row in J]
        # what the Jacobian depends on besides the geometry, in a fixed order (UFL's counts)
        blocks = [Jij for row in J for Jij in row if Jij is not None]
        self.coefficients: list[dolfinx.fem.Function] = _unique(
            c for Jij in blocks for c in Jij.coefficients()
        )
        self.constants: list[dolfinx.fem.Constant] = _unique(
            c for Jij in blocks for c in Jij.constants()
        )
        self._kept: KeptFactorisation | None = None  # reuse: the kept matrix's linearisation point
        self._krylov_iterations: int | None = None  # restored: the last linear solve's iterations
        self.L = dolfinx.fem.form(list(F), jit_options=jit_options)
        self.a = dolfinx.fem.form(J, jit_options=jit_options)
        self.rtol, self.atol = rtol, atol

        if self.scheme == "reuse":
            # GMRES' multiple dot products and updates through BLAS gemv (PETSc's default) round
            # differently with the alignment malloc gives the Krylov basis: two identical runs
            # then differ at round-off and a restart does not reproduce a run bit for bit; PETSc's
            # own loops do not depend on it.  Process-wide options, read when a vector is created,
            # so before b (the Krylov basis is duplicated from it).
            for key in ("vec_mdot_use_gemv", "vec_maxpy_use_gemv"):
                if not PETSc.Options().hasName(key):
                    PETSc.Options().setValue(key, 0)
        self.b = dolfinx.fem.petsc.create_vector_block(self.L)
        self.x = self.b.duplicate()
        self.A = dolfinx.fem.petsc.create_matrix_block(self.a)
        # reuse: the factorised matrix is a copy of A taken only when the factorisation is to be
        # refreshed; PCSetUp refactorises only when its matrix has changed
        # (the iterative solver builds its preconditioner from each Jacobian: no copy)
        kept = self.scheme == "reuse" and self.linear_solver == "direct"
        self.P = dolfinx.fem.petsc.create_matrix_block(self.a) if kept else self.A
        self._exact = True  # reuse: factorise every Jacobian (a solve from zero)
        self._reference = math.nan  # ‖F₀‖∞ of the solve under way
        self._awaiting_reference = False  # a cold solve: its first residual is ‖F₀‖∞
        # (the point, ‖F‖∞ there) of the last residual assembled
        self._assembled_at: tuple[np.ndarray, float] | None = None

        comm = self.u[0].function_space.mesh.comm
        self.comm = comm
        self.snes = PETSc.SNES().create(comm)
        self.snes.setOptionsPrefix(petsc_options_prefix)
        # the KSP's type under the direct solver: set per solve (_set_krylov)
        self._krylov: str | None = None
        # the user's options first, so that the linear solver's defaults below know them
        for key, value in DEFAULT_PETSC_OPTIONS.items():
            default_option(petsc_options_prefix + key, value)
        for key, value in (petsc_options or {}).items():
            user_option(petsc_options_prefix + key, value)
        self._split_objects: list = []
        if self.linear_solver == "iterative":
            self._split_objects = configure_iterative(
                self.snes.getKSP(), petsc_options_prefix, self.u, self.x.getOwnershipRange()[0]
            )
        else:
            configure_direct(self.snes.getKSP(), petsc_options_prefix)
            self._set_krylov(exact=True)
        # The callbacks hold this object weakly: a strong reference would make a cycle
        # (self → snes → callback → self) that only the cyclic garbage collector frees, at a
        # different moment on each rank, and PETSc's destroy is collective: a hang under MPI.
        # Without the cycle the objects go, by reference counting, at the same line everywhere.
        me = weakref.ref(self)
        self.snes.setFunction(lambda snes, x, b: me()._F(snes, x, b), self.b)
        self.snes.setJacobian(lambda snes, x, A, P: me()._J(snes, x, A, P), self.A, self.P)
        self.snes.setConvergenceTest(lambda snes, it, norms: me()._converged(snes, it, norms))
        self.snes.setFromOptions()
        self._report = NewtonReport(0)

    def _set_krylov(self, exact: bool) -> None:
        """``preonly`` when every iteration's Jacobian is factorised (the ``fresh`` scheme, and a
        ``reuse`` solve from zero): the factors solve the system, and GMRES would only add a
        second triangular solve per iteration; GMRES about the kept factors otherwise."""
        if self.linear_solver == "iterative":
            return
        kind = "preonly" if exact or self.scheme == "fresh" else "gmres"
        if kind == self._krylov or PETSc.Options().hasName(
            self.snes.getOptionsPrefix() + "ksp_type"
        ):
            return
        ksp = self.snes.getKSP()
        ksp.setType(kind)
        if kind == "gmres":
            ksp.setGMRESRestart(KRYLOV_MAX_IT)
            ksp.setTolerances(rtol=KRYLOV_RTOL, atol=0.0, max_it=KRYLOV_MAX_IT)
        self._krylov = kind

    # -- the blocks of the PETSc vector <-> the functions
    def _functions_to_vec(self, x: PETSc.Vec) -> None:
        offset = 0
        array = x.array  # a writable view of the owned entries
        for ui in self.u:
            n = ui.x.petsc_vec.getLocalSize()
            array[offset : offset + n] = ui.x.petsc_vec.array_r
            offset += n

    def _vec_to_functions(self, x: PETSc.Vec) -> None:
        offset = 0
        array = x.getArray(readonly=True)
        for ui in self.u:
            n = ui.x.petsc_vec.getLocalSize()
            ui.x.petsc_vec.array[:] = array[offset : offset + n]
            ui.x.petsc_vec.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
            offset += n

    def _F(self, _snes: PETSc.SNES, x: PETSc.Vec, b: PETSc.Vec) -> None:
        # the lifting of the Dirichlet rows reads x's ghost entries too
        x.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        self._vec_to_functions(x)
        with b.localForm() as b_local:
            b_local.set(0.0)
        dolfinx.fem.petsc.assemble_vector_block(b, self.L, self.a, bcs=self.bcs, x0=x, alpha=-1.0)
        b.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
        # remembered with the point (a copy of its owned entries, far cheaper than an assembly):
        # the check after the solve takes this norm if the answer is that point to the bit
        # (Newton's line search assembles at a work vector and copies it into the solution)
        fnorm = float(b.norm(PETSc.NormType.NORM_INFINITY))
        self._assembled_at = (x.array_r.copy(), fnorm)
        if self._awaiting_reference:  # the first residual of a cold solve, at the zero guess
            self._reference, self._awaiting_reference = fnorm, False

    def _J(self, snes: PETSc.SNES, x: PETSc.Vec, A: PETSc.Mat, P: PETSc.Mat) -> None:
        # zeroEntries and the assembly keep A's nonzero pattern (dolfinx inserts every entry of
        # every cell matrix, the real-space ω row and column included): MUMPS' analysis is done
        # once per problem (counted in tests/test_driver.py)
        A.zeroEntries()
        dolfinx.fem.petsc.assemble_matrix_block(A, self.a, bcs=self.bcs)
        A.assemble()
        # the KSP's count is of its last solve, a solve before (restored: the checkpoint's)
        its = self._krylov_iterations
        if its is None:
            its = snes.getKSP().getIterationNumber()
        self._krylov_iterations = None
        if P is not A and (self._exact or its > REFACTOR_AFTER_KRYLOV_ITS):
            if P.assembled:
                A.copy(P, structure=PETSc.Mat.Structure.SAME_NONZERO_PATTERN)
            else:  # the first time: P's pattern from the forms, as A's (values added to zeros)
                self._assemble_kept()
            self._kept = KeptFactorisation(
                [f.x.array.copy() for f in self.coefficients],
                [np.array(c.value, copy=True) for c in self.constants],
                self.u[0].function_space.mesh.geometry.x.copy(),
                0,
            )

    def _assemble_kept(self) -> None:
        self.P.zeroEntries()
        dolfinx.fem.petsc.assemble_matrix_block(self.P, self.a, bcs=self.bcs)
        self.P.assemble()

    def kept_factorisation(self) -> KeptFactorisation | None:
        """The ``reuse`` scheme's kept matrix as what rebuilds it (None: no matrix is kept, or
        none yet), with the last linear solve's iterations (the module docstring)."""
        if self._kept is None:
            return None
        self._kept.krylov_iterations = int(self.snes.getKSP().getIterationNumber())
        return self._kept

    def restore_kept_factorisation(self, kept: KeptFactorisation) -> None:
        """The kept matrix assembled at ``kept``'s linearisation point, the coefficients, constants
        and geometry left as they are (collective); the next solve continues from it as the solve
        after the one that left ``kept`` did."""
        if self.P is self.A:
            return
        mesh = self.u[0].function_space.mesh
        now = (
            [f.x.array.copy() for f in self.coefficients],
            [np.array(c.value, copy=True) for c in self.constants],
            mesh.geometry.x.copy(),
        )
        try:
            for f, values in zip(self.coefficients, kept.coefficients, strict=True):
                f.x.array[:] = values
            for c, value in zip(self.constants, kept.constants, strict=True):
                c.value = value
            mesh.geometry.x[:] = kept.geometry
            self._assemble_kept()
        finally:
            for f, values in zip(self.coefficients, now[0], strict=True):
                f.x.array[:] = values
            for c, value in zip(self.constants, now[1], strict=True):
                c.value = value
            mesh.geometry.x[:] = now[2]
        self._kept = kept
        self._krylov_iterations = kept.krylov_iterations

    def tolerance(self) -> float:
        """``max(atol, rtol ‖F₀‖∞)`` of the solve under way: the one bound every path checks."""
        return max(self.atol, self.rtol * self._reference)

    def _converged(self, snes: PETSc.SNES, it: int, _norms) -> int:
        fnorm = snes.getFunction()[0].norm(PETSc.NormType.NORM_INFINITY)
        self._report.residuals.append(float(fnorm))
        self._report.iterations = it
        if fnorm != fnorm:  # NaN
            return PETSc.SNES.ConvergedReason.DIVERGED_FNORM_NAN
        if fnorm <= self.atol:
            return PETSc.SNES.ConvergedReason.CONVERGED_FNORM_ABS
        # from the zero guess the first residual is the reference and cannot pass (rtol < 1);
        # a warm start may be converged already
        if fnorm <= self.tolerance():
            return PETSc.SNES.ConvergedReason.CONVERGED_FNORM_RELATIVE
        if it >= snes.getTolerances()[3]:
            return PETSc.SNES.ConvergedReason.DIVERGED_MAX_IT
        return PETSc.SNES.ConvergedReason.ITERATING

    def _checked_residual(self) -> float:
        """``‖F‖∞`` at the unknowns SNESSolve returned (collective): the norm of the last residual
        assembled if that was at these very values (on every rank), else assembled now (one
        assembly)."""
        last = self._assembled_at
        same = last is not None and np.array_equal(last[0], self.x.array_r)
        if not self.comm.allreduce(same, op=MPI.LAND):
            self._F(self.snes, self.x, self.b)
        return self._assembled_at[1]

    def solve(self, what: str = "load step", retry_cold: bool = True) -> NewtonReport:
        """Newton from the current values of ``u`` (all zero: a cold start; else a warm start),
        with the Dirichlet values imposed first.  Collective.  ``retry_cold=False``: a failed warm
        start raises at once (for a caller with its own fallback, the frictional wall's stages).

        Raises :class:`ConvergenceError` with the residual history if SNES does not converge
        (``reuse``: a warm start that fails is redone from zero first, and the message is that
        of the cold solve).
        """
        cold = self.is_zero()
        self._reference = math.nan if cold else self._zero_guess_residual()
        self._exact = cold
        self._set_krylov(exact=cold)
        self._report = NewtonReport(0, cold=cold)
        self._impose_dirichlet()
        self._functions_to_vec(self.x)
        self._assembled_at = None
        self._awaiting_reference = cold
        self.snes.solve(None, self.x)
        report = self._report
        report.reason = int(self.snes.getConvergedReason())
        report.linear_iterations = int(self.snes.getLinearSolveIterations())
        if not report.residuals:  # SNES ran without hypoflow's convergence test
            report.iterations = int(self.snes.getIterationNumber())
        report.residual = self._checked_residual()
        self._vec_to_functions(self.x)
        if self._awaiting_reference:  # no residual was assembled at the start (not SNES's way)
            self._awaiting_reference = False
            self._reference = self._zero_guess_residual()
        report.reference, report.tolerance = self._reference, self.tolerance()
        self._report.linear_solver = self.linear_solver
        linear_failed = self._report.reason == PETSc.SNES.ConvergedReason.DIVERGED_LINEAR_SOLVE
        if linear_failed and self.linear_solver == "iterative":
            self._fall_back(what)
            for ui in self.u:
                ui.x.array[:] = 0.0
            return self.solve(what, retry_cold)
        if not self._report.converged and not cold and self.scheme == "reuse" and retry_cold:
            failed = self._report.iterations
            for ui in self.u:
                ui.x.array[:] = 0.0
            report = self.solve(what)
            report.failed_warm_iterations = failed
            return report
        if not self._report.converged:
            raise ConvergenceError(_not_converged(what, self._report, self.rtol, self.atol))
        return self._report

    def _fall_back(self, what: str) -> None:
        """The iterative linear solve failed: the direct solver from now on, said once on stderr
        (module :mod:`hypoflow.fe.linear_solver`: where the iterative solver does not work)."""
        ksp = self.snes.getKSP()
        self.fallback = (
            f"{what}: the iterative linear solve did not converge (KSP reason "
            f"{int(ksp.getConvergedReason())} after {ksp.getIterationNumber()} iterations at "
            f"Newton iteration {self._report.iterations}); the direct solver (MUMPS LU) from here "
            "on"
        )
        if self.comm.rank == 0:
            print(f"hypoflow: warning: {self.fallback}", file=sys.stderr)
        self.linear_solver = "direct"
        configure_direct(ksp, self.snes.getOptionsPrefix())
        self._set_krylov(exact=True)

    def is_zero(self) -> bool:
        """Whether every unknown is zero on every rank (collective)."""
        local = not any(ui.x.array.any() for ui in self.u)
        return bool(self.comm.allreduce(local, op=MPI.LAND))

    def _zero_guess_residual(self) -> float:
        """``‖F₀‖∞``, the residual of the Dirichlet-satisfying zero guess (the step's load), with
        ``u`` left as it was: the reference of the relative criterion for a warm start, so that
        it means the same as from zero."""
        saved = [ui.x.array.copy() for ui in self.u]
        for ui in self.u:
            ui.x.array[:] = 0.0
        self._impose_dirichlet()
        self._functions_to_vec(self.x)
        self._F(self.snes, self.x, self.b)
        reference = self.b.norm(PETSc.NormType.NORM_INFINITY)
        for ui, values in zip(self.u, saved, strict=True):
            ui.x.array[:] = values
        return float(reference)

    def _impose_dirichlet(self) -> None:
        # start from Dirichlet-satisfying values, so that ‖F₀‖ measures equilibrium, not the
        # boundary rows, and the relative criterion means what it says
        for ui in self.u:
            for bc in self.bcs:
                if ui.function_space._cpp_object.contains(bc.function_space):
                    bc.set(ui.x.array)
            ui.x.scatter_forward()

    def destroy(self) -> None:
        """Free the PETSc objects now (collective); otherwise they go with this object."""
        for obj in (self.snes, self.A, self.b, self.x) + (
            (self.P,) if self.P is not self.A else ()
        ):
            obj.destroy()
        for obj in self._split_objects:
            obj.destroy()


#: MUMPS LU for the auxiliary linear problems (the rotation lift, the wall's and the state's
#: projections)
DIRECT_LU_OPTIONS: dict[str, object] = {
    "ksp_type": "preonly",
    "pc_type": "lu",
    "pc_factor_mat_solver_type": "mumps",
}


def direct_linear_problem(
    a: ufl.Form,
    L: ufl.Form,
    u: dolfinx.fem.Function,
    bcs: Sequence[dolfinx.fem.DirichletBC] = (),
) -> dolfinx.fem.petsc.LinearProblem:
    """``a(u, v) = L(v)`` with Dirichlet ``bcs`` by MUMPS LU, compiled once; every
    ``solve()`` assembles the matrix again and factorises it (the coefficients or the mesh may
    have changed since the last).  Free it with :func:`destroy_linear_problem`."""
    return dolfinx.fem.petsc.LinearProblem(
        a, L, bcs=list(bcs), u=u, petsc_options=dict(DIRECT_LU_OPTIONS)
    )


def destroy_linear_problem(problem: dolfinx.fem.petsc.LinearProblem) -> None:
    """Free ``problem``'s PETSc objects now, on every rank at the same point (collective; see the
    module docstring), not when Python drops it."""
    for obj in (problem.solver, problem.A, problem.b):
        obj.destroy()
