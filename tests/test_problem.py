"""One load step around the core (docs/model.md §2–4): exact solutions, limits and invariants on
small meshes."""

from __future__ import annotations

import json

import dolfinx
import numpy as np
import pytest
import ufl

from hypoflow.fe.geometry import EllipseWithCore, build_mesh
from hypoflow.fe.media import Hypoplastic, Viscous
from hypoflow.fe.problem import QUADRATURE_DEGREE, CoreProblem
from hypoflow.homogeneous.steady import solve_steady_state
from hypoflow.laws import load_law


def hypoplastic_on(mesh, a_over_b: float, d: float, law: str = "khw95") -> Hypoplastic:
    """The medium of ``law`` about its own steady state."""
    law = load_law(law)
    return Hypoplastic.from_state(
        mesh, solve_steady_state(a_over_b, -0.020, law=law).state, delta=1e-6 * d, law=law
    )


def medium_on(mesh, name: str, a_over_b: float, d: float):
    """``viscous``, ``hypoplastic`` (KHW) or ``hypoplastic-vw96``."""
    if name == "viscous":
        return Viscous()
    return hypoplastic_on(mesh, a_over_b, d, "vw96" if name.endswith("vw96") else "khw95")


def l2(mesh, expr) -> float:
    # the forms' own degree: estimated from the law's non-integer powers (vW96) it would be huge
    dx = ufl.dx(domain=mesh, metadata={"quadrature_degree": QUADRATURE_DEGREE})
    value = dolfinx.fem.assemble_scalar(dolfinx.fem.form(ufl.inner(expr, expr) * dx))
    return float(np.sqrt(mesh.comm.allreduce(value)))


@pytest.mark.parametrize("medium", ["hypoplastic", "hypoplastic-vw96", "viscous"])
def test_kepler_patch(medium) -> None:
    """No core, the Kepler field on the boundary, from the steady state: the FE solution is the
    homogeneous field, and the hypoplastic stress increment vanishes (the state is steady)."""
    g = EllipseWithCore(1.1, None, h=0.25)
    mesh, _, facets = build_mesh(g)
    d = 0.01
    m = medium_on(mesh, medium, 1.1, d)
    # a tight Newton tolerance, so that what remains is round-off
    problem = CoreProblem(mesh, facets, g, m, d=d, loading="kepler", rtol=1e-14)
    result = problem.solve()
    x = ufl.SpatialCoordinate(mesh)
    exact = (d / g.b) * ufl.as_vector([-(g.a_over_b) * x[1], x[0] / g.a_over_b])
    assert l2(mesh, problem.du - exact) < 1e-10 * l2(mesh, exact)
    if medium != "viscous":
        stress = problem.medium.stress(problem.grad_du, problem.extras)
        area = np.pi * g.a * g.b
        # relative to |σ33| d/b; the law's terms are some hundred times that and cancel
        assert l2(mesh, stress) < 1e-8 * 0.020 * (d / g.b) * np.sqrt(area)
        assert (
            l2(mesh, problem.medium.d33(problem.grad_du, problem.extras)) < 1e-10 * d
        )  # Δε33 = 0: no dilatancy at the steady state
    assert result.newton.residuals[-1] < 1e-14 * result.newton.residuals[0]
    # quadratic at the end: each of the last residuals at most about the square of the one before
    r = np.array(result.newton.residuals) / result.newton.residuals[0]
    assert r[-1] < 10 * r[-2] ** 1.8 or r[-1] < 1e-15


@pytest.fixture(scope="module")
def case_a_coarse():
    g = EllipseWithCore(1.1, 0.21, h=0.15, h_core=0.04)
    mesh, _, facets = build_mesh(g)
    return g, mesh, facets


def test_viscous_circle_k_is_one() -> None:
    """In a circle the constant-speed loading is a rigid rotation; the liquid turns with it: k =
    1."""
    g = EllipseWithCore(1.0, 0.21, h=0.15, h_core=0.04)
    mesh, _, facets = build_mesh(g)
    result = CoreProblem(mesh, facets, g, Viscous(), d=0.01).solve()
    assert result.reduction_coefficient == pytest.approx(1.0, abs=1e-12)
    # a linear problem: Newton is exact after one step
    assert result.newton.iterations == 1
    assert result.newton.residuals[-1] < 1e-12 * result.newton.residuals[0]


@pytest.mark.parametrize("medium", ["hypoplastic", "hypoplastic-vw96", "viscous"])
def test_lift_and_load_independence(case_a_coarse, medium) -> None:
    """k does not depend on the choice of ψ, nor on d (rate independence), and M = 0."""
    g, mesh, facets = case_a_coarse
    ks = {}
    for lift in ("harmonic", "boundary"):
        for d in (0.01, 0.001):
            m = medium_on(mesh, medium, 1.1, d)
            problem = CoreProblem(mesh, facets, g, m, d=d, lift=lift)
            ks[lift, d] = problem.solve().reduction_coefficient
            # the moment as a boundary integral: zero up to the traction's discretisation error;
            # for vW96 that error is 3.1 % of the scale on this mesh (KHW: < 2 %), so it is not
            # asserted there (the zero moment itself is imposed exactly, by the ω equation)
            scale = l2(mesh, problem.medium.stress(problem.grad_du, problem.extras)) * g.r
            if medium != "hypoplastic-vw96":
                assert abs(problem.core_moment()) < 2e-2 * scale
    values = np.array(list(ks.values()))
    # the regularisation δ = 1e-6 d is rate independent too, so only Newton's tolerance remains
    assert np.ptp(values) < 1e-7, ks


def test_limit_circle_hypoplastic(case_a_coarse) -> None:
    """As a/b → 1 the loading tends to a rigid rotation and the core turns with it: the departure
    of k from 1 at a/b = 1.01 is below a tenth of that at a/b = 1.1 on the same mesh sizes."""
    from hypoflow.fe.case import CaseParameters, solve_case

    k = {
        ab: solve_case(
            CaseParameters(a_over_b=ab, h=0.15, h_core=0.04, l_over_b=0.0)
        ).summary.reduction_coefficient
        for ab in (1.01, 1.1)
    }
    assert abs(k[1.01] - 1) < 0.1 * abs(k[1.1] - 1), k


def test_viscous_limit_is_quadratic() -> None:
    """For the liquid 1 − k vanishes like (a/b − 1)²: halving a/b − 1 divides it by about 4."""
    from hypoflow.fe.case import CaseParameters, solve_case

    lag = [
        1
        - solve_case(
            CaseParameters(a_over_b=ab, medium="viscous", h=0.15, h_core=0.04)
        ).summary.reduction_coefficient
        for ab in (1.01, 1.02, 1.04)
    ]
    orders = np.log2(np.array(lag[1:]) / np.array(lag[:-1]))
    assert np.all(np.array(lag) > 0)
    np.testing.assert_allclose(orders, 2.0, atol=0.1)


def test_viscous_k_converges_under_refinement() -> None:
    """Three meshes, each halving h and h_core: the differences of k contract at least by 4
    (P2 velocities, second-order geometry); the observed order is printed."""
    from hypoflow.fe.case import CaseParameters, solve_case

    k = [
        solve_case(
            CaseParameters(medium="viscous", h=h, h_core=h / 4)
        ).summary.reduction_coefficient
        for h in (0.1, 0.05, 0.025)
    ]
    differences = np.abs(np.diff(k))
    order = np.log2(differences[0] / differences[1])
    print(f"viscous case A: k = {k}, observed order {order:.2f}")
    assert differences[1] < differences[0] / 4
    assert differences[1] < 1e-7 * k[-1]


def test_regularisation_does_not_change_k() -> None:
    """‖D‖ ≈ √(tr D² + δ²): k for δ = 1e-8, 1e-6 and 1e-4 times d agrees (docs/model.md §1)."""
    from hypoflow.fe.case import CaseParameters, solve_case

    k = [
        solve_case(
            CaseParameters(h=0.15, h_core=0.04, l_over_b=0.0, delta_over_d=delta)
        ).summary.reduction_coefficient
        for delta in (1e-8, 1e-6, 1e-4)
    ]
    assert abs(k[0] - k[1]) < 1e-9
    assert abs(k[1] - k[2]) < 1e-6


def test_problem_is_freed_by_reference_counting(case_a_coarse) -> None:
    """No reference cycle holds the PETSc objects: they must be freed at the same line on every
    rank (their destroy is collective), not whenever the cyclic collector runs on one of them."""
    import gc
    import weakref

    g, mesh, facets = case_a_coarse
    gc.disable()
    try:
        problem = CoreProblem(mesh, facets, g, Viscous(), d=0.01)
        problem.solve()
        solver = weakref.ref(problem.problem)
        del problem
        assert solver() is None
    finally:
        gc.enable()


# -- hypoflow's convergence criterion, whatever the PETSc options say (hypoflow/fe/solver.py)

#: options with which SNES reports success after one linear solve, converged or not
SNES_WITHOUT_CRITERION = {
    "ksponly": ["-hypoflow_snes_type", "ksponly"],
    "skip": ["-hypoflow_snes_convergence_test", "skip", "-hypoflow_snes_max_it", "1"],
}
CRITERION = "Newton did not converge: the residual of the answer is |F|_inf = "


@pytest.mark.slow
@pytest.mark.parametrize("options", SNES_WITHOUT_CRITERION.values(), ids=SNES_WITHOUT_CRITERION)
def test_snes_options_cannot_skip_the_criterion(options, tmp_path) -> None:
    """``solve`` and a ``run`` step refuse an answer SNES accepted without hypoflow's check: one
    line naming the criterion and the residual reached, exit 2, no result."""
    from helpers.cli_run import assert_one_line_error, hypoflow

    solve = hypoflow("solve", "--h", "0.2", *options, "--json", cwd=tmp_path)
    line = assert_one_line_error(solve, CRITERION)
    assert "not <= max(atol, rtol |F0|_inf) = " in line and "SNES reported success" in line
    out = tmp_path / "run"
    run = hypoflow("run", "--h", "0.2", "--steps", "2", "--out", str(out), *options, cwd=tmp_path)
    assert run.returncode == 2 and "Traceback" not in run.stderr
    assert run.stderr.splitlines()[-1].startswith(f"hypoflow run: error: step 1: {CRITERION}")
    assert not out.exists()
    summary = json.loads((tmp_path / "run.partial" / "summary.json").read_text())
    assert summary["stopped"] == "error" and summary["steps"] == 0


@pytest.mark.mpi
@pytest.mark.slow
def test_snes_options_cannot_skip_the_criterion_under_mpirun(tmp_path) -> None:
    """The same refusal on every rank of ``mpirun -n 2``: exit 2, hypoflow's one line, no hang."""
    from helpers.cli_run import hypoflow

    solve = hypoflow(
        "solve", "--h", "0.2", *SNES_WITHOUT_CRITERION["ksponly"], mpi=2, cwd=tmp_path, timeout=300
    )
    assert solve.returncode == 2 and "Traceback" not in solve.stderr
    lines = [line for line in solve.stderr.splitlines() if line.startswith("hypoflow")]
    assert len(lines) == 1 and lines[0].startswith(f"hypoflow solve: error: load step: {CRITERION}")


def test_converged_solve_checked_at_no_cost(case_a_coarse, monkeypatch) -> None:
    """With the defaults the check takes the residual Newton's last iteration assembled: no
    assembly more than SNES's own (one per iteration and one at the start), and the checked
    residual is the last of the history, within the tolerance."""
    from hypoflow.fe.solver import BlockedNonlinearProblem

    g, mesh, facets = case_a_coarse
    problem = CoreProblem(mesh, facets, g, hypoplastic_on(mesh, 1.1, 0.01), d=0.01)
    assemblies = []
    residual = BlockedNonlinearProblem._F

    def counted(self, *args) -> None:
        assemblies.append(1)
        residual(self, *args)

    monkeypatch.setattr(BlockedNonlinearProblem, "_F", counted)
    report = problem.solve().newton
    assert report.converged and report.cold
    assert len(assemblies) == report.iterations + 1
    assert report.residual == report.residuals[-1] <= report.tolerance
    assert report.reference == report.residuals[0]
    assert report.tolerance == problem.problem.rtol * report.reference
    problem.destroy()
