"""The implicit-gradient (nonlocal) hypoplastic medium: λ − ℓ²Δλ = ‖D‖ replaces ‖D‖ in Eq. (3)."""

from __future__ import annotations

import numpy as np
import pytest
import ufl
from test_problem import l2

from hypoflow.fe.case import CaseParameters, solve_case
from hypoflow.fe.geometry import EllipseWithCore, build_mesh
from hypoflow.fe.media import Hypoplastic
from hypoflow.fe.problem import CoreProblem
from hypoflow.homogeneous.plane import (
    condensed_tangent,
    ellipticity_min_det,
    kinematics,
    nonlocal_unstable_wavelength,
)
from hypoflow.homogeneous.steady import kepler_direction, solve_steady_state
from hypoflow.laws import strain_rate_norm
from hypoflow.laws.algebra import UFL
from hypoflow.studies.convergence import newton_orders, richardson

S33 = -0.020


def test_kepler_patch_nonlocal() -> None:
    """ℓ > 0 leaves the homogeneous Kepler solution exact, with λ = ‖D‖ everywhere."""
    g = EllipseWithCore(1.1, None, h=0.25)
    mesh, _, facets = build_mesh(g)
    d = 0.01
    medium = Hypoplastic.from_state(
        mesh, solve_steady_state(1.1, S33).state, delta=1e-6 * d, length=0.1
    )
    problem = CoreProblem(mesh, facets, g, medium, d=d, loading="kepler", rtol=1e-14)
    problem.solve()
    x = ufl.SpatialCoordinate(mesh)
    exact = (d / g.b) * ufl.as_vector([-(g.a_over_b) * x[1], x[0] / g.a_over_b])
    assert l2(mesh, problem.du - exact) < 1e-10 * l2(mesh, exact)
    (lam,) = problem.extras
    norm = strain_rate_norm(
        kinematics(ufl.grad(exact), 0.0, UFL)[0], UFL, medium.delta
    )  # Δε33 = 0 there
    assert l2(mesh, lam - norm) < 1e-10 * l2(mesh, norm)
    area = np.pi * g.a * g.b
    assert l2(mesh, problem.medium.stress(problem.grad_du, problem.extras)) < 1e-8 * abs(
        S33
    ) * d * np.sqrt(area)


def test_short_waves_are_elliptic(params) -> None:
    """For wavelengths ≪ ℓ only the terms linear in D and the spin remain: strongly elliptic at
    the steady state, where the local tangent is not; the instability is for long waves only."""
    state = solve_steady_state(1.1, S33).state
    L = kepler_direction(1.1)
    assert ellipticity_min_det(condensed_tangent(state, L, params, norm_weight=0.0))[0] > 0
    assert ellipticity_min_det(condensed_tangent(state, L, params, norm_weight=1.0))[0] < 0
    wavelength = nonlocal_unstable_wavelength(state, L, params)
    print(f"nonlocal tangent at the steady state of a/b = 1.1: unstable above {wavelength:.2f} l")
    assert 1.0 < wavelength < np.inf
    # at that wavelength det A just vanishes
    kappa_l = 2 * np.pi / wavelength
    w = 1 / (1 + kappa_l**2)
    assert (
        abs(ellipticity_min_det(condensed_tangent(state, L, params, norm_weight=w))[0])
        < 1e-6 * S33**2
    )


def test_k_converges_for_fixed_length() -> None:
    """ℓ/b = 0.1: on three meshes (each resolving ℓ) k converges monotonically, at an observed
    order above 1; the Richardson error estimate is printed (README: the full study)."""
    hs = [0.1, 0.07, 0.05]
    runs = [solve_case(CaseParameters(h=h, h_core=h / 4, l_over_b=0.1)).summary for h in hs]
    k = [r.reduction_coefficient for r in runs]
    print(f"l/b = 0.1, case A: k = {k}")
    extrapolated = richardson(hs, k)  # raises unless monotone and contracting
    print(
        f"observed order {extrapolated.order:.2f}, k = {extrapolated.value:.7f} +- "
        f"{extrapolated.error:.1e}"
    )
    assert extrapolated.order > 1.0
    # and Newton is quadratic: some local order of the residual history reaches 1.8
    for r in runs:
        assert r.newton_iterations <= 7
        assert max(newton_orders(r.newton_residuals)) > 1.8, r.newton_residuals


def test_small_length_limit() -> None:
    """ℓ → 0 on a fixed mesh: k(ℓ) converges, to the law with ‖D‖ replaced by its P1 (L²)
    projection λ; that limit differs from the pointwise local law by the projection error, which
    the ill-posed local problem amplifies (README: 4e-4 at h = 0.15, 3e-3 at h = 0.07)."""
    base = dict(h=0.15, h_core=0.04)
    local = solve_case(CaseParameters(**base, l_over_b=0.0)).summary.reduction_coefficient
    k = [
        solve_case(CaseParameters(**base, l_over_b=ell)).summary.reduction_coefficient
        for ell in (1e-2, 1e-3, 1e-4, 1e-5)
    ]
    steps = np.abs(np.diff(k))
    print(f"k(l) for l/b = 1e-2 ... 1e-5: {k}; local law {local}")
    assert steps[2] < steps[1] < steps[0]
    assert steps[2] < 1e-2 * steps[0]


def test_length_needs_hypoplastic() -> None:
    from hypoflow.support.errors import InputError

    with pytest.raises(InputError, match="l_over_b applies to the hypoplastic medium"):
        CaseParameters(medium="viscous", l_over_b=0.05)
    with pytest.raises(InputError, match="l_over_b must be in"):
        CaseParameters(l_over_b=-0.1)
