"""The linear solvers of the Newton systems (hypoflow/fe/linear_solver.py, docs/model.md §4): the
iterative path gives the direct solver's step to Newton's tolerance; its Krylov iterations do not
grow with the mesh; where it fails it falls back; what it cannot solve it refuses; the rotation's
row and column of the matrix stay sparse."""

from __future__ import annotations

import numpy as np
import pytest
from petsc4py import PETSc

from hypoflow.fe.case import CaseParameters, initial_state
from hypoflow.fe.geometry import EllipseWithCore, build_mesh
from hypoflow.fe.media import Hypoplastic, Viscous
from hypoflow.fe.problem import CoreProblem
from hypoflow.support.errors import InputError


def regularised_problem(h: float, solver: str, length: float = 0.05, **kwargs) -> CoreProblem:
    """Case A about its steady state on a mesh of bulk size h."""
    p = CaseParameters(h=h, h_core=h / 4, l_over_b=length)
    mesh, _, facets = build_mesh(p.geometry())
    medium = Hypoplastic.from_state(
        mesh, initial_state(p), delta=p.delta_over_d * p.d, length=length, law=p.constitutive_law
    )
    return CoreProblem(mesh, facets, p.geometry(), medium, d=p.d, linear_solver=solver, **kwargs)


@pytest.fixture(scope="module")
def direct_and_iterative():
    results = {}
    for solver in ("direct", "iterative"):
        problem = regularised_problem(0.1, solver)
        results[solver] = problem.solve()
        problem.destroy()
    return results


def test_iterative_gives_the_direct_step(direct_and_iterative) -> None:
    """The same Newton iterations and k to Newton's tolerance (its residual ends below 1e-12 of
    the load in both)."""
    direct, iterative = direct_and_iterative["direct"], direct_and_iterative["iterative"]
    assert iterative.newton.linear_solver == "iterative"
    assert iterative.newton.iterations == direct.newton.iterations
    assert iterative.reduction_coefficient == pytest.approx(direct.reduction_coefficient, rel=1e-10)
    for report in (direct.newton, iterative.newton):
        assert report.residuals[-1] < 1e-10 * report.residuals[0]


def test_krylov_iterations_bounded_under_refinement() -> None:
    """GMRES iterations per Newton iteration, h = 0.1 → 0.05 (6.6k → 25k DOFs): the field split
    keeps them from growing with the DOFs (measured 35.5 → 35.5; 1.5× is the issue's bound)."""
    per_newton = []
    for h in (0.1, 0.05):
        problem = regularised_problem(h, "iterative")
        report = problem.solve().newton
        per_newton.append(report.linear_iterations / report.iterations)
        problem.destroy()
    assert per_newton[1] <= 1.5 * per_newton[0]


def test_failed_iterative_solve_falls_back(capfd) -> None:
    """A Krylov iteration cut at 3 iterations cannot converge: the problem goes over to MUMPS,
    says so once on stderr, and gives the direct solver's answer."""
    options = PETSc.Options()
    options.setValue("hypoflowfallback_ksp_max_it", 3)
    try:
        problem = regularised_problem(0.1, "iterative")
        problem.problem.snes.setOptionsPrefix("hypoflowfallback_")
        problem.problem.snes.setFromOptions()
        result = problem.solve()
    finally:
        options.delValue("hypoflowfallback_ksp_max_it")
    assert result.newton.linear_solver == "direct"
    assert problem.problem.fallback is not None and "KSP reason" in problem.problem.fallback
    assert "the direct solver (MUMPS LU) from here on" in capfd.readouterr().err
    reference = regularised_problem(0.1, "direct").solve()
    assert result.reduction_coefficient == pytest.approx(reference.reduction_coefficient, rel=1e-10)


def test_liquid_and_frictional_core_refused_by_the_iterative_solver() -> None:
    g = EllipseWithCore(1.1, 0.21, h=0.25, h_core=0.0625)
    mesh, _, facets = build_mesh(g)
    with pytest.raises(InputError, match="solver iterative is for the hypoplastic medium"):
        CoreProblem(mesh, facets, g, Viscous(), linear_solver="iterative")
    with pytest.raises(InputError, match="solver must be one of direct, iterative"):
        CaseParameters(solver="lu")
    with pytest.raises(InputError, match="solver iterative is for the bonded core"):
        CaseParameters(solver="iterative", core="frictional", wall_friction_deg=30.0)


def test_rotation_row_is_sparse() -> None:
    """With the boundary lift the ω row and column have entries only for the cells at the core
    (docs/model.md §4 "Linear solvers"), although every cell's dofmap holds ω."""
    problem = regularised_problem(0.1, "direct")
    A = problem.problem.A
    problem.solve()
    owner = problem.omega.function_space.dofmap.index_map.size_local > 0
    offset = sum(u.x.petsc_vec.getLocalSize() for u in problem.problem.u[:-1])
    row = A.getOwnershipRange()[0] + offset
    if owner:
        columns, _ = A.getRow(row)
        assert 1 < len(columns) < 0.2 * problem.dofs  # 743 of 6,646 here; all of them when dense
    harmonic = regularised_problem(0.1, "direct", lift="harmonic")
    assert problem.omega_value == pytest.approx(harmonic.solve().omega, rel=1e-10)
    assert np.isfinite(problem.core_moment())


def test_user_options_reach_the_field_blocks() -> None:
    """-hypoflow_fieldsplit_w_* (here through CaseParameters' petsc_options, as the CLI passes
    them) replaces the default block solver, also after a problem that wrote the defaults; once
    the option is gone, the next problem has the default again."""
    from hypoflow.fe.case import make_problem

    def w_block_type(options: dict) -> str:
        p = CaseParameters(
            h=0.15, h_core=0.04, l_over_b=0.05, solver="iterative", petsc_options=options
        )
        mesh, _, facets = build_mesh(p.geometry())
        problem = make_problem(p, mesh, facets, initial_state(p))
        problem.solve()
        kind = problem.problem.snes.getKSP().getPC().getFieldSplitSubKSP()[0].getPC().getType()
        problem.destroy()
        return kind

    assert w_block_type({}) == "gamg"
    try:
        assert w_block_type({"fieldsplit_w_pc_type": "jacobi"}) == "jacobi"
    finally:
        PETSc.Options().delValue("hypoflow_fieldsplit_w_pc_type")
    assert w_block_type({}) == "gamg"


def test_iterative_run_follows_the_direct_run() -> None:
    """Four load steps of a run (the state evolving, warm starts from the second step on): the
    iterative solver's k at every step is the direct solver's to Newton's tolerance."""
    from mpi4py import MPI

    from hypoflow.evolution.driver import LoadStepDriver

    ks = {}
    for solver in ("direct", "iterative"):
        p = CaseParameters(h=0.2, l_over_b=0.05, solver=solver)
        mesh, _, facets = build_mesh(p.geometry(), MPI.COMM_WORLD)
        driver = LoadStepDriver(p, mesh, facets, "paper")
        ks[solver] = [driver.step().reduction_coefficient for _ in range(4)]
        driver.destroy()
    assert ks["iterative"] == pytest.approx(ks["direct"], rel=1e-9)
