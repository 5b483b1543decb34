"""The hypoplastic law (docs/model.md §1, Eqs. 3–5): invariants and evaluation paths of the one
definition."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from hypoflow.homogeneous.plane import (
    condensed_d33,
    kinematics,
    plane_stress_coefficients,
    plane_stress_d33,
    plane_stress_margin,
    stress_increment,
)
from hypoflow.laws import incremental_stress, strain_rate_norm_squared, void_ratio_rate
from hypoflow.laws.algebra import NUMPY, UFL

from helpers.ufl_eval import evaluate


def _random_rates(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    L = rng.normal(size=(3, 3))
    return 0.5 * (L + L.T), 0.5 * (L - L.T)


def test_back_stress_hand_values(params) -> None:
    # k by hand: (0.5/0.729)^0.1 = 0.962995, ln(1.73/1.54) = 0.116339, 0.149 / 0.112034 = 1.32995
    assert params.k_mpa == pytest.approx(1.32995, abs=1e-5)
    assert params.back_stress(params.p0_mpa, params.e0, NUMPY) == pytest.approx(
        params.s0_mpa, rel=1e-14
    )
    # (5) is built so that the back stress vanishes at the reference state (pr, er)
    assert abs(params.back_stress(params.pr_mpa, params.er, NUMPY)) < 1e-15
    # p = p0, e = 0.7: s = s0 + k ln(1.7/1.54) = -0.149 + 1.32995 * 0.098846 = -0.017539
    assert params.back_stress(params.p0_mpa, 0.7, NUMPY) == pytest.approx(-0.017539, abs=2e-6)
    # p = p0/4, e = e0: s = s0 (1/4)^0.6 = -0.149 * 0.435275 = -0.064856
    assert params.back_stress(params.p0_mpa / 4, params.e0, NUMPY) == pytest.approx(
        -0.064856, abs=1e-6
    )


@pytest.mark.parametrize("delta", [0.0, 1e-3])
def test_objectivity(params, anisotropic_state, rng, delta) -> None:
    """Δσ(QσQᵀ, QDQᵀ, QWQᵀ) = Q Δσ(σ, D, W) Qᵀ for any rotation Q: the law is isotropic."""
    sigma = anisotropic_state.tensor()
    D, W = _random_rates(rng)
    reference = incremental_stress(sigma, 0.7, D, W, params, NUMPY, delta)
    for Q in Rotation.random(5, random_state=1).as_matrix():
        rotated = incremental_stress(
            Q @ sigma @ Q.T, 0.7, Q @ D @ Q.T, Q @ W @ Q.T, params, NUMPY, delta
        )
        np.testing.assert_allclose(
            rotated, Q @ reference @ Q.T, rtol=0, atol=1e-14 * np.abs(reference).max()
        )


def test_positive_homogeneity_of_degree_one(params, anisotropic_state, rng) -> None:
    """Rate independence (δ = 0): Δσ(λD, λW) = λ Δσ(D, W) for λ > 0, and not for λ < 0."""
    sigma = anisotropic_state.tensor()
    D, W = _random_rates(rng)
    base = incremental_stress(sigma, 0.7, D, W, params, NUMPY)
    for lam in (1e-6, 0.37, 1.0, 42.0):
        scaled = incremental_stress(sigma, 0.7, lam * D, lam * W, params, NUMPY)
        np.testing.assert_allclose(scaled, lam * base, rtol=1e-13, atol=1e-15 * lam)
    # ‖D‖ makes the law nonlinear: reversing the increment does not reverse the response
    reversed_ = incremental_stress(sigma, 0.7, -D, -W, params, NUMPY)
    assert np.abs(reversed_ + base).max() > 0.1 * np.abs(base).max()


@pytest.mark.parametrize("delta", [0.0, 1e-2])
def test_ufl_and_numpy_paths_agree(params, anisotropic_state, rng, delta) -> None:
    """The UFL expression compiled by DOLFINx and the NumPy evaluation give the same Δσ."""
    sigma = anisotropic_state.tensor()
    D, W = _random_rates(rng)
    e = 0.71
    expected = incremental_stress(sigma, e, D, W, params, NUMPY, delta)
    got = evaluate(
        lambda s, ee, d, w: incremental_stress(s, ee, d, w, params, UFL, delta), sigma, e, D, W
    )
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-13 * np.abs(expected).max())
    # the void-ratio increment through both paths too
    de = evaluate(lambda ee, d: void_ratio_rate(ee, d, UFL), e, D)
    assert float(de) == pytest.approx(void_ratio_rate(e, D, NUMPY), rel=1e-14)


def test_regularised_norm_converges_to_law(params, anisotropic_state, rng) -> None:
    """√(tr D² + δ²) → ‖D‖: the difference in Δσ is O(δ²/‖D‖) relative."""
    sigma = anisotropic_state.tensor()
    D, W = _random_rates(rng)
    exact = incremental_stress(sigma, 0.7, D, W, params, NUMPY)
    errors = [
        np.abs(incremental_stress(sigma, 0.7, D, W, params, NUMPY, delta) - exact).max()
        for delta in (1e-2, 1e-3)
    ]
    assert errors[1] < errors[0] / 50  # second order: a factor 100 expected


def test_spin_convention_corotates_stress(params, anisotropic_state) -> None:
    """A rigid rotation v = ω(−x2, x1) (D = 0, δ = 0) must carry the stress with the material:
    Δσ = d/dt (R σ Rᵀ) with R the rotation by ωt, which fixes the sign of W σ − σ W in Eq. (7)."""
    omega = 0.3
    L = omega * np.array([[0.0, -1.0], [1.0, 0.0]])  # (∇v)_ij = ∂v_i/∂x_j
    sigma = anisotropic_state.tensor()
    rate = stress_increment(sigma, 0.7, L, 0.0, params, NUMPY)
    dt = 1e-6
    R = Rotation.from_rotvec([0.0, 0.0, omega * dt]).as_matrix()
    np.testing.assert_allclose(
        rate, (R @ sigma @ R.T - sigma) / dt, atol=1e-7 * np.abs(sigma).max()
    )


def test_plane_stress_reduction(params, anisotropic_state, rng) -> None:
    """Given in-plane L, Δε33 from Δσ33 = 0 does give Δσ33 = 0; and ‖D‖ makes Δε33 nonlinear in
    L."""
    for _ in range(5):
        L = rng.normal(size=(2, 2))
        d33 = plane_stress_d33(anisotropic_state, L, params)
        increment = stress_increment(anisotropic_state.tensor(), 0.68, L, d33, params, NUMPY)
        assert abs(increment[2, 2]) < 1e-15 * np.abs(increment).max() * 10
        # positively homogeneous, but not odd, in L
        assert plane_stress_d33(anisotropic_state, 3.0 * L, params) == pytest.approx(
            3.0 * d33, rel=1e-12
        )
        assert not math.isclose(plane_stress_d33(anisotropic_state, -L, params), -d33, rel_tol=1e-3)


@pytest.mark.parametrize("delta", [0.0, 1e-2])
def test_condensed_d33_is_the_only_root(params, anisotropic_state, rng, delta) -> None:
    """docs/model.md §2: Δσ33 = α + βΔε33 + γN exactly, and the closed-form root is the one root of
    Δσ33(Δε33) = 0, found independently by bracketing over a wide interval."""
    sigma, e = anisotropic_state.tensor(), anisotropic_state.void_ratio
    assert plane_stress_margin(sigma, e, params, NUMPY) > 0
    for _ in range(5):
        L = rng.normal(size=(2, 2))
        alpha, beta, gamma = plane_stress_coefficients(sigma, e, L, params, NUMPY)
        d33, norm = rng.normal(size=2)
        direct = stress_increment(sigma, e, L, d33, params, NUMPY, delta, norm)[2, 2]
        assert alpha + beta * d33 + gamma * norm == pytest.approx(
            direct, rel=1e-13, abs=1e-13 * abs(beta)
        )

        def s33(x: float, L: np.ndarray = L) -> float:
            return stress_increment(sigma, e, L, x, params, NUMPY, delta)[2, 2]

        scale = 100 * np.abs(L).max()
        grid = np.linspace(-scale, scale, 2001)
        signs = np.sign([s33(x) for x in grid])
        assert np.count_nonzero(np.diff(signs)) == 1  # one sign change: one root
        root = brentq(s33, -scale, scale, xtol=1e-15, rtol=1e-15)
        q = strain_rate_norm_squared(kinematics(L, 0.0, NUMPY)[0], NUMPY, delta)
        assert condensed_d33(alpha, beta, gamma, q, NUMPY) == pytest.approx(root, rel=1e-12)


def test_condensation_in_ufl_matches_numpy(params, anisotropic_state, rng) -> None:
    """The forms' Δε33 (UFL) is the homogeneous computation's (NumPy) to round-off."""
    sigma, e = anisotropic_state.tensor(), anisotropic_state.void_ratio
    L = rng.normal(size=(2, 2))

    def build(S, E, G):
        alpha, beta, gamma = plane_stress_coefficients(S, E, G, params, UFL)
        q = strain_rate_norm_squared(kinematics(G, 0.0, UFL)[0], UFL, 1e-3)
        return condensed_d33(alpha, beta, gamma, q, UFL)

    expected = plane_stress_d33(anisotropic_state, L, params, delta=1e-3)
    assert float(evaluate(build, sigma, e, L)) == pytest.approx(expected, rel=1e-13)


def test_kinematics_split(rng) -> None:
    L = rng.normal(size=(2, 2))
    D, W = kinematics(L, 0.25, NUMPY)
    np.testing.assert_allclose(D[:2, :2] + W[:2, :2], L, atol=1e-15)
    np.testing.assert_allclose(D, D.T, atol=0)
    np.testing.assert_allclose(W, -W.T, atol=0)
    assert D[2, 2] == 0.25
