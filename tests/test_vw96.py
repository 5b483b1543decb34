"""The von Wolffersdorff (1996) law (docs/model.md §10): its defining properties, its two
algebras, its domain and its parameter sets as data."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq
from scipy.stats import special_ortho_group

from hypoflow.homogeneous.plane import (
    HomogeneousState,
    kinematics,
    plane_stress_coefficients,
    plane_stress_root,
)
from hypoflow.laws import VW96, incremental_stress, load_law, material_names
from hypoflow.laws.algebra import NUMPY, UFL
from hypoflow.support.errors import InputError

from helpers.ufl_eval import evaluate


@pytest.fixture(scope="module", params=["karlsruhe", "toyoura", "hochstetten"])
def sand(request) -> VW96:
    return load_law("vw96", request.param)


def _state(rng) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An anisotropic compressive stress (MPa), a stretching and a spin, all 3×3."""
    A = rng.normal(size=(3, 3))
    T = -0.1 * np.eye(3) + 0.02 * (A + A.T) / 2
    B = rng.normal(size=(3, 3))
    return T, (B + B.T) / 2, (B - B.T) / 2


def _mid_void_ratio(law: VW96, T: np.ndarray, where: float = 0.5) -> float:
    e_d, _, e_i = law.limit_void_ratios(np.trace(T), NUMPY)
    return float(e_d + where * (e_i - e_d))


def test_packaged_materials() -> None:
    names = material_names()
    assert {"karlsruhe", "toyoura", "hochstetten"} <= {
        n for n, law in names.items() if law == "vw96"
    }
    karlsruhe = load_law("vw96", "karlsruhe")
    # the parameter set of the issue, Herle & Gudehus (1999)
    assert (
        karlsruhe.phi_c_deg,
        karlsruhe.h_s_mpa,
        karlsruhe.n,
        karlsruhe.e_d0,
        karlsruhe.e_c0,
        karlsruhe.e_i0,
        karlsruhe.alpha,
        karlsruhe.beta,
    ) == (30.0, 5800.0, 0.28, 0.53, 0.84, 1.00, 0.13, 1.05)
    assert "Herle" in karlsruhe.source
    assert load_law("vw96") == karlsruhe  # the law's default material


def test_objectivity(sand, rng) -> None:
    """``H(Q T Qᵀ, e; Q D Qᵀ) = Q H(T, e; D) Qᵀ`` for rotations Q, and with the spin terms the
    increment of a rotated state is the rotated increment."""
    T, D, W = _state(rng)
    e = _mid_void_ratio(sand, T)
    reference = incremental_stress(T, e, D, W, sand, NUMPY)
    for Q in special_ortho_group.rvs(3, size=3, random_state=7):
        rotated = incremental_stress(Q @ T @ Q.T, e, Q @ D @ Q.T, Q @ W @ Q.T, sand, NUMPY)
        assert np.abs(rotated - Q @ reference @ Q.T).max() < 1e-12 * np.abs(reference).max()


def test_rate_independence(sand, rng) -> None:
    """Positively homogeneous of degree one in (D, W) with δ = 0; not odd (the ‖D‖ term)."""
    T, D, W = _state(rng)
    e = _mid_void_ratio(sand, T)
    base = incremental_stress(T, e, D, W, sand, NUMPY)
    for lam in (1e-3, 0.5, 7.0):
        assert (
            np.abs(incremental_stress(T, e, lam * D, lam * W, sand, NUMPY) - lam * base).max()
            < 1e-12 * lam * np.abs(base).max()
        )
    reversed_ = incremental_stress(T, e, -D, -W, sand, NUMPY)
    assert np.abs(reversed_ + base).max() > 1e-3 * np.abs(base).max()


def test_ufl_equals_numpy(sand, rng) -> None:
    T, D, W = _state(rng)
    e = _mid_void_ratio(sand, T, 0.3)
    expected = incremental_stress(T, e, D, W, sand, NUMPY, 1e-3)
    got = evaluate(lambda s, ee, d, w: incremental_stress(s, ee, d, w, sand, UFL, 1e-3), T, e, D, W)
    assert np.abs(got - expected).max() < 1e-12 * np.abs(expected).max()


def test_isotropic_compression_stays_on_e_i(sand) -> None:
    """f_b (Eq. 10.6) is chosen so that isotropic compression from e_i(p) follows e_i(p): the
    rates of e and of e_i(tr T) agree at every pressure (checked to round-off)."""
    D = -np.eye(3) / math.sqrt(3)
    for p_kpa in (1.0, 50.0, 1000.0, 20000.0):
        T = -p_kpa * 1e-3 * np.eye(3)
        e_i = float(sand.limit_void_ratios(np.trace(T), NUMPY)[2])
        rate = sand.objective_stress_rate(T, e_i, D, NUMPY)
        assert np.abs(rate - np.diag(np.diag(rate))).max() == 0 and np.ptp(
            np.diag(rate)
        ) < 1e-12 * abs(rate[0, 0])
        e_rate = (1 + e_i) * np.trace(D)
        h = 1e-30
        de_i_dtrace = np.imag(sand.limit_void_ratios(np.trace(T) + 1j * h, NUMPY)[2]) / h
        assert e_rate == pytest.approx(de_i_dtrace * np.trace(rate), rel=1e-12), p_kpa


def _triaxial(ratio: float, compression: bool) -> np.ndarray:
    """A stress with q/p = ``ratio`` (p = 100 kPa) in triaxial compression (σ1 the most compressive,
    σ2 = σ3) or extension (σ1 = σ2 more compressive than σ3)."""
    p = 0.1
    q = ratio * p
    major, minor = (p + 2 * q / 3, p - q / 3) if compression else (p + q / 3, p - 2 * q / 3)
    return -np.diag([major, minor, minor] if compression else [major, major, minor])


@pytest.mark.parametrize("compression", [True, False])
def test_critical_state_is_matsuoka_nakai(sand, compression) -> None:
    """At the critical state (e = e_c, Eq. 10.5) the stress rate vanishes for the isochoric
    stretching ``D = −T̂*/‖T̂*‖`` exactly where ``a ‖T̂*‖ = F`` (docs/model.md §10).  On the
    triaxial meridians the Matsuoka–Nakai surface of φ_c has the Mohr–Coulomb ratios
    ``q/p = 6 sin φ_c/(3 ∓ sin φ_c)``: the surface, a(φ_c) and the sign of cos 3θ in F together."""
    s = math.sin(math.radians(sand.phi_c_deg))
    ratio = 6 * s / (3 - s) if compression else 6 * s / (3 + s)
    if compression:
        assert ratio == pytest.approx(sand.critical_stress_ratio, rel=1e-15)

    def surface(r: float) -> float:
        T = _triaxial(r, compression)
        dev = T / np.trace(T) - np.eye(3) / 3
        return sand.a * math.sqrt(np.trace(dev @ dev)) - sand.stress_function(dev, NUMPY)

    assert brentq(
        surface, 0.1 * ratio, min(1.4 * ratio, 2.9 if compression else 1.4)
    ) == pytest.approx(ratio, rel=1e-10)
    T = _triaxial(ratio, compression)
    dev = T / np.trace(T) - np.eye(3) / 3
    D = -dev / math.sqrt(np.trace(dev @ dev))
    e_c = float(sand.limit_void_ratios(np.trace(T), NUMPY)[1])
    rate = sand.objective_stress_rate(T, e_c, D, NUMPY)
    scale = sand.objective_stress_rate(T, e_c, -D, NUMPY)  # loading the other way: far from zero
    assert np.abs(rate).max() < 1e-12 * np.abs(scale).max()


def test_isotropic_stress_is_regular(sand) -> None:
    """At an isotropic stress tan ψ cos 3θ → 0 and F = 1; no NaN from the 0/0 of cos 3θ."""
    assert sand.stress_function(np.zeros((3, 3)), NUMPY) == 1.0
    T = -0.05 * np.eye(3)
    assert np.isfinite(
        sand.objective_stress_rate(T, _mid_void_ratio(sand, T), np.diag([-1.0, 0.2, 0.3]), NUMPY)
    ).all()


def test_plane_stress_root(sand, rng) -> None:
    """The law is linear in D apart from its ‖D‖ term, so Δσ33 = α + β Δε33 + γ ‖D‖ exactly and
    the closed-form root of docs/model.md §2 is the root of Δσ33 (checked by bracketing)."""
    T, _, _ = _state(rng)
    T[0, 2] = T[2, 0] = T[1, 2] = T[2, 1] = 0.0
    e = _mid_void_ratio(sand, T)
    L = rng.normal(size=(2, 2))
    alpha, beta, gamma = plane_stress_coefficients(T, e, L, sand, NUMPY)
    assert abs(gamma) < abs(beta)

    def s33(d33: float) -> float:
        D, W = kinematics(L, d33, NUMPY)
        return incremental_stress(T, e, D, W, sand, NUMPY)[2, 2]

    for d33 in (-3.0, 0.4, 2.5):
        D, _ = kinematics(L, d33, NUMPY)
        assert s33(d33) == pytest.approx(
            alpha + beta * d33 + gamma * math.sqrt(np.trace(D @ D)), rel=1e-12
        )
    root = plane_stress_root(T, e, L, sand, NUMPY)
    assert root == pytest.approx(brentq(s33, -50, 50, xtol=1e-14), abs=1e-11)


def test_domain(sand) -> None:
    """e must lie in (e_d(p), e_i(p)): a clear error naming the parameter, not a NaN."""
    trace = -0.3
    e_d, e_c, e_i = sand.limit_void_ratios(trace, NUMPY)
    assert e_d < e_c < e_i
    sand.check_state(trace, float(e_c))
    for e in (0.99 * e_d, 1.01 * e_i):
        with pytest.raises(InputError, match=r"void_ratio0 must be in \(e_d, e_i\)") as info:
            sand.check_state(trace, float(e), "void_ratio0")
        assert info.value.parameter == "void_ratio0"
    margin = sand.domain_margin(np.full(3, trace), np.array([0.99 * e_d, e_c, 1.01 * e_i]))
    assert margin[0] < 0 < margin[1] and margin[2] < 0
    with np.errstate(invalid="ignore"):
        assert np.isnan(
            sand.objective_stress_rate(trace / 3 * np.eye(3), 0.99 * e_d, np.eye(3), NUMPY)
        ).all()


@pytest.mark.parametrize(
    "text, message",
    [
        (
            "law = 'vw96'\n[constants]\nphi_c_deg = 30.0",
            "constant 'h_s_mpa' of law vw96 is missing",
        ),
        ("law = 'vw96'\n[constants]\nphi_c = 30.0", "unknown constant 'phi_c'"),
        ("law = 'mohr'\n[constants]\n", "law must be one of khw95, vw96"),
        ("law = 'vw96'\n", "has no \\[constants\\] table"),
        ("law = 'vw96'\n[constants\n", "is not valid TOML"),
        (
            "law = 'vw96'\n[constants]\nphi_c_deg = 30.0\n[intergranullar]\nR = 1e-4",
            "unknown key 'intergranullar'",
        ),
    ],
)
def test_material_file_errors(tmp_path, text, message) -> None:
    path = tmp_path / "sand.toml"
    path.write_text(text)
    with pytest.raises(InputError, match=message) as info:
        load_law(material=str(path))
    assert info.value.parameter == "material"


def _karlsruhe_file(tmp_path, **changes) -> str:
    constants = dict(
        phi_c_deg=30.0,
        h_s_mpa=5800.0,
        n=0.28,
        e_d0=0.53,
        e_c0=0.84,
        e_i0=1.0,
        alpha=0.13,
        beta=1.05,
    )
    constants.update(changes)
    path = tmp_path / "mine.toml"
    path.write_text(
        "law = 'vw96'\nname = 'mine'\n[constants]\n"
        + "".join(f"{k} = {v!r}\n" for k, v in constants.items())
    )
    return str(path)


def test_material_file(tmp_path) -> None:
    """A user's file of the packaged form gives the same law; ranges and the ordering are
    checked."""
    mine = load_law("vw96", _karlsruhe_file(tmp_path))
    # named by its path (its own name key could be that of a packaged set)
    assert mine.material == str(tmp_path / "mine.toml") and mine.constants()["h_s_mpa"] == 5800.0
    T = -0.1 * np.eye(3)
    D = np.diag([-1.0, 0.3, 0.2])
    assert np.array_equal(
        mine.objective_stress_rate(T, 0.7, D, NUMPY),
        load_law("vw96", "karlsruhe").objective_stress_rate(T, 0.7, D, NUMPY),
    )
    with pytest.raises(InputError, match=r"constant n must be in \(0, 1\)"):
        load_law(material=_karlsruhe_file(tmp_path, n=1.2))
    with pytest.raises(InputError, match="e_d0 < e_c0 < e_i0"):
        load_law(material=_karlsruhe_file(tmp_path, e_c0=1.2))
    # in range one by one, but f_b < 0 (the bracket of Eq. 10.6 is −4.4): compression would unload
    with pytest.raises(InputError, match="make f_b negative"):
        load_law(material=_karlsruhe_file(tmp_path, e_d0=0.50, e_c0=0.55, alpha=0.5))
    with pytest.raises(InputError, match="is for law vw96, not khw95"):
        load_law("khw95", _karlsruhe_file(tmp_path))
    with pytest.raises(InputError, match="does not exist"):
        load_law(material=str(tmp_path / "missing.toml"))
    with pytest.raises(InputError, match="material must be one of"):
        load_law(material="sandy")


def test_steady_state_vw96() -> None:
    """The Kepler steady state of vW96 (docs/model.md §5) solves the steady equations and sits
    inside the domain, below the critical void ratio (the flow is not isochoric shear alone)."""
    from hypoflow.homogeneous.steady import homogeneous_flow, solve_steady_state, steady_residual

    law = load_law("vw96", "karlsruhe")
    steady = solve_steady_state(1.1, -0.020, law=law)
    s = steady.state
    assert steady.residual < 1e-12 and steady_residual(s, 1.1, law) < 1e-12
    trace = s.sigma11_mpa + s.sigma22_mpa + s.sigma33_mpa
    e_d, e_c, e_i = law.limit_void_ratios(trace, NUMPY)
    assert e_d < s.void_ratio < e_i
    # an attractor, whatever the density: the homogeneous flow from a dense and a loose isotropic
    # start reaches the same state (measured: |Δe| 5e-7 and 4e-7 after a strain of 10)
    for where in (0.05, 0.9):
        e0 = _mid_void_ratio(law, -0.02 * np.eye(3), where)
        end = homogeneous_flow(
            HomogeneousState(-0.02, -0.02, 0.0, -0.02, e0), 1.1, 10.0, law, samples=2
        ).states[-1]
        assert (
            abs(end.void_ratio - s.void_ratio) < 1e-5
            and abs(end.sigma12_mpa - s.sigma12_mpa) < 1e-5 * 0.02
        )


def test_the_law_follows_the_material() -> None:
    """Without --law the case's law is its material's; without either, the paper's KHW law."""
    from hypoflow.fe.case import CaseParameters

    assert CaseParameters().law == "khw95"
    assert CaseParameters(material="toyoura").law == "vw96"
    assert CaseParameters(material="lavrikov2002").law == "khw95"
    with pytest.raises(InputError, match="is for law vw96, not khw95"):
        CaseParameters(law="khw95", material="karlsruhe")
