"""The homogeneous steady state under the Kepler flow (docs/model.md §5, Eq. 14)."""

from __future__ import annotations

import numpy as np
import pytest
import ufl

from hypoflow.homogeneous.plane import HomogeneousState, condensed_tangent, stress_increment
from hypoflow.homogeneous.steady import (
    PAPER_STATE_RATIOS,
    homogeneous_flow,
    kepler_direction,
    paper_initial_state,
    solve_steady_state,
    steady_residual,
)
from hypoflow.laws.algebra import NUMPY, UFL
from hypoflow.laws.numerics import complex_step_jacobian
from hypoflow.support.errors import InputError

from helpers.ufl_eval import evaluate

S33 = -0.020  # MPa


@pytest.fixture(scope="module")
def steady():
    return solve_steady_state(1.1, S33)


def _distance(a: HomogeneousState, b: HomogeneousState) -> float:
    return max(
        np.abs(a.in_plane_mpa - b.in_plane_mpa).max() / abs(S33), abs(a.void_ratio - b.void_ratio)
    )


def test_steady_residual_is_round_off(steady) -> None:
    assert steady.residual < 1e-12
    assert steady_residual(steady.state, 1.1) < 1e-12
    # not trivially small: the paper's rounded state is far from steady under this law
    assert steady_residual(paper_initial_state(S33), 1.1) > 1.0


@pytest.mark.parametrize(
    "start",
    [
        HomogeneousState(S33, S33, 0.0, S33, 0.70),  # isotropic, medium dense
        HomogeneousState(-0.030, -0.016, 0.004, S33, 0.60),  # anisotropic, dense, opposite shear
        HomogeneousState(-0.018, -0.024, -0.010, S33, 0.80),  # loose
    ],
)
def test_flow_forgets_its_history(steady, start) -> None:
    """The homogeneous flow with σ33 fixed drives different admissible states to the Newton
    state."""
    history = homogeneous_flow(start, 1.1, strain=8.0, samples=9)
    assert _distance(history.states[0], steady.state) > 1e-2
    assert _distance(history.states[-1], steady.state) < 1e-8
    # dilatancy vanishes at the steady state: ė = (1 + e) D33 = 0
    assert abs(history.d33[-1]) < 1e-8


def test_rate_independence_of_steady_state(steady, params) -> None:
    """The state depends on the direction of the flow only: Ṫ is of degree one in the speed."""
    L = kepler_direction(1.1)
    sigma = steady.state.tensor()
    for c in (1e-4, 1.0, 30.0):
        rate = stress_increment(sigma, steady.state.void_ratio, c * L, 0.0, params, NUMPY)
        assert np.abs(rate).max() < 1e-11 * c * abs(S33)


def test_state_against_paper_eq14(steady) -> None:
    """Eq. (14), rounded, for a/b = 1.1: σ12 = 0.7 σ33 and the normal ratios 1.25 and 1.19.

    What matches: σ12/σ33 to the paper's rounding, and the larger normal ratio.  What does not:
    the order (here |σ22| > |σ11|; the paper's order follows with the opposite spin sign, see
    test_opposite_spin_swaps_normal_stresses), the smaller ratio is 1.199 (paper 1.19), and the
    void ratio is 0.767 (paper 0.83711).  README.md discusses these.
    """
    s = steady.state
    ratios = {k: getattr(s, f"{k}_mpa") / S33 for k in ("sigma11", "sigma22", "sigma12")}
    assert ratios["sigma12"] == pytest.approx(PAPER_STATE_RATIOS["sigma12"], abs=0.005)
    larger, smaller = (
        max(ratios["sigma11"], ratios["sigma22"]),
        min(ratios["sigma11"], ratios["sigma22"]),
    )
    assert larger == pytest.approx(PAPER_STATE_RATIOS["sigma11"], abs=0.005)
    assert smaller == pytest.approx(PAPER_STATE_RATIOS["sigma22"], abs=0.01)
    assert ratios["sigma22"] > ratios["sigma11"]
    assert 0.76 < s.void_ratio < 0.78


def test_opposite_spin_swaps_normal_stresses(steady, monkeypatch) -> None:
    """With W of the opposite sign (Lᵀ for L) σ11 and σ22 trade places exactly: the paper's
    order."""
    import hypoflow.homogeneous.steady as module

    monkeypatch.setattr(module, "kepler_direction", lambda ab: kepler_direction(ab).T)
    flipped = module.solve_steady_state(1.1, S33).state
    assert flipped.sigma11_mpa == pytest.approx(steady.state.sigma22_mpa, rel=1e-9)
    assert flipped.sigma22_mpa == pytest.approx(steady.state.sigma11_mpa, rel=1e-9)
    assert flipped.void_ratio == pytest.approx(steady.state.void_ratio, rel=1e-9)


def test_tangent_paths_agree(steady, params) -> None:
    """∂Δσ/∂L by ufl.diff, compiled by DOLFINx, equals the complex-step derivative of the NumPy
    path."""
    s = steady.state
    L = kepler_direction(1.1)
    d33 = 0.013
    _, jac = complex_step_jacobian(
        lambda x: stress_increment(s.tensor(), s.void_ratio, x.reshape(2, 2), d33, params, NUMPY),
        L.ravel(),
    )

    def tangent(sigma, e, grad):
        Lv = ufl.variable(grad)
        return ufl.diff(stress_increment(sigma, e, Lv, d33, params, UFL), Lv)

    got = evaluate(tangent, s.tensor(), s.void_ratio, L)
    np.testing.assert_allclose(got.reshape(3, 3, 4), jac, rtol=0, atol=1e-12 * np.abs(jac).max())


def test_ellipticity_at_steady_state(steady, params) -> None:
    """The local law's tangent at the steady state of a/b = 1.1 is not strongly elliptic, while near
    a/b = 1 it is: measured, not assumed (the load step's regularisation, docs/model.md §7, builds
    on this)."""
    assert steady.ellipticity_min_det < 0
    near_circle = solve_steady_state(1.01, S33)
    assert near_circle.ellipticity_min_det > 0
    # scaling: det A is of degree two in the stress, hence the division by σ33²
    C = condensed_tangent(steady.state, kepler_direction(1.1), params)
    assert np.isfinite(C).all()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"a_over_b": 0.9, "sigma33_mpa": S33}, "a_over_b must be in \\[1.001, inf\\)"),
        ({"a_over_b": 1.0001, "sigma33_mpa": S33}, "nearly a rigid rotation"),
        ({"a_over_b": 1.0, "sigma33_mpa": S33}, "a_over_b"),
        ({"a_over_b": float("nan"), "sigma33_mpa": S33}, "a_over_b must be a finite number"),
        ({"a_over_b": 1.1, "sigma33_mpa": 0.0}, "sigma33_mpa must be in \\(-inf, 0\\)"),
        ({"a_over_b": 1.1, "sigma33_mpa": float("inf")}, "sigma33_mpa must be a finite"),
    ],
)
def test_bad_input(kwargs, match) -> None:
    with pytest.raises(InputError, match=match):
        solve_steady_state(**kwargs)


def test_inadmissible_states() -> None:
    with pytest.raises(InputError, match="stress trace must be < 0"):
        HomogeneousState(0.01, 0.01, 0.0, -0.01, 0.7)
    with pytest.raises(InputError, match="void ratio must be > 0"):
        HomogeneousState(-0.02, -0.02, 0.0, -0.02, 0.0)
    with pytest.raises(InputError, match="needs tr\\(σ \\+ S\\) < 0"):
        homogeneous_flow(HomogeneousState(S33, S33, 0.0, S33, 0.95), 1.1, 1.0)
