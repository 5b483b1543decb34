"""The load-step driver (Eq. 13): the exact steady Kepler flow, frames, restart, compiled-once
forms, and what a failed step leaves behind."""

from __future__ import annotations

import json
import math
from pathlib import Path

import dolfinx.jit
import numpy as np
import pytest
from mpi4py import MPI

from hypoflow.evolution.driver import LoadStepDriver, RunControls
from hypoflow.fe.case import CaseParameters, solve_case
from hypoflow.fe.geometry import build_mesh
from hypoflow.studies.run import run
from hypoflow.support.errors import InputError

from helpers.cli_run import two_ranks
from helpers.run_state import sorted_final_state

KEPLER = CaseParameters(
    a_over_b=1.1, r_over_b=None, h=0.25, l_over_b=0.0, loading="kepler", newton_rtol=1e-13
)


def driver_for(p: CaseParameters, frame: str) -> LoadStepDriver:
    mesh, _, facets = build_mesh(p.geometry(), MPI.COMM_WORLD)
    return LoadStepDriver(p, mesh, facets, frame)


@pytest.mark.parametrize("frame", ["paper", "lagrangian"])
def test_homogeneous_kepler_flow_stays_steady(frame) -> None:
    """From the steady state, without a core, Eq. (13) keeps σ and e: 20 steps, both frames.

    The drift is set by Newton's tolerance (rtol 1e-13 here: about 2e-12 |σ33| per step; with the
    default 1e-10 it is 5e-9 per step), so the bound is tied to it, not to the number of steps.
    """
    driver = driver_for(KEPLER, frame)
    sigma0 = driver.state.sigma.x.array.copy()
    e0 = driver.state.void_ratio.x.array.copy()
    outer_before = (
        driver.mesh.geometry.x[driver.motion._outer, :2].copy() if driver.motion else None
    )
    for _ in range(20):
        record = driver.step()
    sigma33 = abs(KEPLER.sigma33_kpa) * 1e-3
    assert np.abs(driver.state.sigma.x.array - sigma0).max() / sigma33 < 1e-9
    assert np.abs(driver.state.void_ratio.x.array - e0).max() < 1e-10
    assert record.steadiness_max < 1e-7
    if frame == "lagrangian":
        # the mesh moved with the flow: x + (d/b) K x, put back on the ellipse, turns a boundary
        # point's parametric angle by exactly atan(d/b) per step
        g = KEPLER.geometry()
        after = driver.mesh.geometry.x[driver.motion._outer, :2]
        turned = np.angle(
            (after[:, 0] / g.a + 1j * after[:, 1] / g.b)
            / (outer_before[:, 0] / g.a + 1j * outer_before[:, 1] / g.b)
        )
        assert np.allclose(turned, 20 * math.atan(KEPLER.d / g.b), atol=1e-12)
        assert np.allclose((after[:, 0] / g.a) ** 2 + (after[:, 1] / g.b) ** 2, 1.0, atol=1e-14)
    driver.destroy()


def test_first_step_is_the_single_solve() -> None:
    """The driver's first step from the homogeneous state is `hypoflow solve` (state as quadrature
    values instead of constants; the checkpoint's mesh numbering differs from the gmsh one)."""
    p = CaseParameters(h=0.2, l_over_b=0.05)
    driver = driver_for(p, "paper")
    record = driver.step()
    single = solve_case(p)
    assert record.reduction_coefficient == pytest.approx(
        single.summary.reduction_coefficient, rel=1e-10
    )
    assert record.newton_iterations == single.summary.newton_iterations
    assert record.steadiness_max == pytest.approx(single.summary.steadiness_max, rel=1e-8)
    single.problem.destroy()
    driver.destroy()


@pytest.mark.parametrize("l_over_b, steps", [(0.05, 6), (0.0, 1)])
def test_plane_stress_holds_at_every_point(l_over_b, steps) -> None:
    """docs/model.md §2: Δε33 is the root of Δσ33 = 0 at each point of the state, so σ33 keeps its
    initial value at every point of every step to round-off (the issue's bound: 1e-8 |σ33⁰|),
    whatever Newton's tolerance; and Δe uses that Δε33 (tr D ≠ 0 somewhere: the test can see it)."""
    p = CaseParameters(h=0.2, l_over_b=l_over_b, newton_rtol=1e-8)
    driver = driver_for(p, "paper")
    sigma33 = p.sigma33_kpa * 1e-3
    e0 = driver.state.void_ratio.x.array.copy()
    for _ in range(steps):
        record = driver.step()
        assert record.sigma33_drift <= 1e-8
    values = driver.state.sigma.x.array.reshape(-1, 4)[:, 3]
    assert np.abs(values - sigma33).max() <= 1e-8 * abs(sigma33)
    assert (
        np.abs(driver.state.void_ratio.x.array - e0).max() > 1e-4
    )  # the medium dilates near the core
    driver.destroy()


def test_forms_are_compiled_once(monkeypatch) -> None:
    """After the first step no form or expression is compiled (nor fetched from the JIT cache)."""
    driver = driver_for(CaseParameters(h=0.2, l_over_b=0.05), "lagrangian")
    driver.step()
    calls = []
    original = dolfinx.jit.ffcx_jit
    monkeypatch.setattr(
        dolfinx.jit, "ffcx_jit", lambda *a, **k: calls.append(1) or original(*a, **k)
    )
    for _ in range(2):
        driver.step()
    assert calls == []
    driver.destroy()


def test_frames_differ_only_by_convection() -> None:
    """Case A, 3 steps: the two frames agree on the first step and then part (by the convection of
    the state's gradients, which the paper frame drops); the same mesh and law."""
    p = CaseParameters(h=0.2, l_over_b=0.05)
    ks = {}
    for frame in ("paper", "lagrangian"):
        driver = driver_for(p, frame)
        ks[frame] = [driver.step().reduction_coefficient for _ in range(3)]
        driver.destroy()
    assert ks["paper"][0] == ks["lagrangian"][0]
    assert abs(ks["paper"][2] - ks["lagrangian"][2]) > 1e-6


def test_viscous_liquid_runs_and_repeats() -> None:
    """The liquid has no state: in the paper frame every step is the same problem."""
    driver = driver_for(CaseParameters(medium="viscous", h=0.2), "paper")
    k = [driver.step().reduction_coefficient for _ in range(3)]
    assert k[0] == pytest.approx(k[2], rel=1e-12) and driver.state is None
    driver.destroy()


def read_log(out: Path) -> list[dict]:
    """The step log without the timings."""
    return [
        {k: v for k, v in r.items() if k != "wall_s"}
        for r in json.loads((out / "steps.json").read_text())
    ]


def test_restart_reproduces_uninterrupted_run(tmp_path) -> None:
    """4 steps at once = 2 steps, restart, 2 more: bit for bit in serial, in both frames."""
    p = CaseParameters(h=0.2, l_over_b=0.05)
    for frame in ("paper", "lagrangian"):
        whole = run(
            p,
            RunControls(steps=4, frame=frame, checkpoint_every=2),
            tmp_path / f"whole_{frame}",
            progress=False,
        )
        whole.driver.destroy()
        half = run(
            p,
            RunControls(steps=2, frame=frame, checkpoint_every=2),
            tmp_path / f"half_{frame}",
            progress=False,
        )
        half.driver.destroy()
        rest = run(
            p,
            RunControls(steps=4, frame=frame, checkpoint_every=2),
            tmp_path / f"rest_{frame}",
            restart=tmp_path / f"half_{frame}",
            progress=False,
        )
        rest.driver.destroy()
        assert read_log(tmp_path / f"rest_{frame}") == read_log(tmp_path / f"whole_{frame}")
        a = sorted_final_state(tmp_path / f"whole_{frame}")
        b = sorted_final_state(tmp_path / f"rest_{frame}")
        assert np.array_equal(a, b)


@pytest.mark.mpi
def test_restart_under_two_ranks(tmp_path) -> None:
    """The same under mpirun -n 2, to 1e-12 |σ33| (a fresh run may partition differently)."""
    report = two_ranks("run_state.py", str(tmp_path))
    for frame in ("paper", "lagrangian"):
        assert report[frame]["state_difference"] / 0.020 < 1e-12
        assert report[frame]["k_difference"] < 1e-12
    # and the two-rank run is the serial one
    serial = read_log_k(tmp_path, "paper")
    assert serial == pytest.approx(report["paper"]["k"], rel=1e-10)


def read_log_k(tmp_path: Path, frame: str) -> list[float]:
    p = CaseParameters(h=0.2, l_over_b=0.05)
    result = run(
        p,
        RunControls(steps=4, frame=frame, checkpoint_every=2),
        tmp_path / "serial",
        progress=False,
    )
    result.driver.destroy()
    return [r["reduction_coefficient"] for r in result.records]


def test_run_controls_checked() -> None:
    for kwargs, name in (
        ({"steps": 0}, "steps"),
        ({"frame": "eulerian"}, "frame"),
        ({"checkpoint_every": 0}, "checkpoint_every"),
        ({"steady_tol": -1.0}, "steady_tol"),
    ):
        with pytest.raises(InputError, match=name):
            RunControls(**kwargs)


def lu_factorisations() -> tuple[int, int]:
    """PETSc's counts of numeric and symbolic LU factorisations so far (this rank)."""
    from petsc4py import PETSc

    PETSc.Log.begin()  # idempotent; counts from the first call on
    return tuple(
        PETSc.Log.Event(name).getPerfInfo()["count"]
        for name in ("MatLUFactorNum", "MatLUFactorSym")
    )


def test_reuse_scheme_is_the_fresh_one_at_fewer_factorisations() -> None:
    """Case A, 4 steps on one mesh, both Newton schemes (docs/model.md §4 "Cost of a step"): the
    same steps, and the kept factorisation is refreshed at most once a warm step.

    Newton's rtol is 1e-13 here so that what separates the schemes is round-off, not where each
    stopped inside the default tolerance (at 1e-10 the fresh scheme's own k is 2.6e-9 from the
    converged one at step 3, the reuse scheme's 2.4e-11: it starts closer and ends lower)."""
    lu_factorisations()
    mesh, _, facets = build_mesh(CaseParameters(h=0.2).geometry(), MPI.COMM_WORLD)
    runs = {}
    for scheme in ("fresh", "reuse"):
        p = CaseParameters(h=0.2, l_over_b=0.05, newton_rtol=1e-13, newton_scheme=scheme)
        driver = LoadStepDriver(p, mesh, facets, "paper")
        symbolic_before = lu_factorisations()[1]
        steps = []
        for _ in range(4):
            numeric_before = lu_factorisations()[0]
            record = driver.step()
            steps.append(
                (
                    record.reduction_coefficient,
                    record.newton_iterations,
                    lu_factorisations()[0] - numeric_before,
                    driver.last.newton.cold,
                )
            )
        runs[scheme] = dict(
            steps=steps,
            symbolic=lu_factorisations()[1] - symbolic_before,
            sigma=driver.state.sigma.x.array.copy(),
            e=driver.state.void_ratio.x.array.copy(),
            u=driver.u.x.array.copy(),
        )
        driver.destroy()
    fresh, reuse = runs["fresh"], runs["reuse"]
    # the same steps: k, and the state the steps leave
    for (k_fresh, *_), (k_reuse, *_) in zip(fresh["steps"], reuse["steps"], strict=True):
        assert abs(k_fresh - k_reuse) < 1e-12
    assert np.abs(fresh["sigma"] - reuse["sigma"]).max() < 1e-10 * 0.020
    assert np.abs(fresh["e"] - reuse["e"]).max() < 1e-12
    assert np.abs(fresh["u"] - reuse["u"]).max() < 1e-12 * np.abs(fresh["u"]).max()
    # MUMPS' analysis once per problem: the matrices' pattern never changes
    assert fresh["symbolic"] == 1 and reuse["symbolic"] == 1
    # fresh: a numeric factorisation at every Newton iteration, every step from zero
    assert all(numeric == its and cold for _, its, numeric, cold in fresh["steps"])
    # reuse: the first step is exact Newton from zero; the others start from the last increment,
    # need no more iterations, and share at most one factorisation a step
    _, its, numeric, cold = reuse["steps"][0]
    assert cold and numeric == its == fresh["steps"][0][1]
    warm = reuse["steps"][1:]
    assert not any(cold for *_, cold in warm)
    assert all(
        its <= fresh_its
        for (_, its, *_), (_, fresh_its, *_) in zip(warm, fresh["steps"][1:], strict=True)
    )
    assert sum(numeric for _, _, numeric, _ in warm) <= len(warm)
    assert sum(numeric for _, _, numeric, _ in fresh["steps"][1:]) >= 3 * len(warm)


def test_failed_warm_start_is_redone_from_zero() -> None:
    """A warm start that fails (here: a guess of NaN) is solved again from zero, as exact Newton:
    the cold solve's k, and the report says so."""
    case = solve_case(CaseParameters(h=0.2, l_over_b=0.05))
    k = case.summary.reduction_coefficient
    for u in case.problem.problem.u:
        u.x.array[:] = np.nan
    result = case.problem.solve()
    assert result.newton.cold and result.newton.failed_warm_iterations == 0
    assert result.reduction_coefficient == k
    case.problem.destroy()


def test_newton_scheme_checked() -> None:
    with pytest.raises(
        InputError, match=r"newton_scheme must be one of reuse, fresh \(got 'lagged'\)"
    ) as error:
        CaseParameters(newton_scheme="lagged")
    assert error.value.parameter == "newton_scheme"
