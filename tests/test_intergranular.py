"""The intergranular strain of Niemunis & Herle (1997) (hypoflow/laws/intergranular.py): the
properties of its rates on either law, and its [intergranular] table.  Element tests with it are in
tests/test_element.py; the numbers quoted are those measured (docs/element_tests.md)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.integrate

from hypoflow.laws import Intergranular, load_intergranular, load_law
from hypoflow.laws.algebra import NUMPY
from hypoflow.laws.numerics import complex_step_jacobian
from hypoflow.support.errors import InputError

# the constants Niemunis & Herle (1997) give, and those of the packaged vW96 sands
PAPER = {"R": 1e-4, "m_R": 5.0, "m_T": 2.0, "beta_r": 0.5, "chi": 6.0}
_SYM = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def _laws() -> dict[str, Intergranular]:
    vw96 = load_law("vw96", "karlsruhe")
    return {
        "vw96": load_intergranular("karlsruhe", vw96),
        # KHW has no packaged table: the option is generic, so the paper's constants on it
        "khw95": Intergranular(load_law("khw95", None), **PAPER),
    }


LAWS = _laws()


def _symmetric(rng: np.random.Generator, scale: float = 1.0) -> np.ndarray:
    A = rng.normal(size=(3, 3)) * scale
    return 0.5 * (A + A.T)


def _state(rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """An anisotropic compressive stress near 100 kPa and a void ratio inside both laws' domains."""
    return -0.1 * np.eye(3) + _symmetric(rng, 0.02), 0.7


def _unit(X: np.ndarray) -> np.ndarray:
    return X / np.sqrt(np.trace(X @ X))


def _L(igs: Intergranular, T, e, X) -> np.ndarray:
    """``L:X`` of the base law: its rate with ‖D‖ replaced by 0."""
    return igs.law.objective_stress_rate(T, e, X, NUMPY, norm=0.0)


def _rotation(rng: np.random.Generator) -> np.ndarray:
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Q


@pytest.mark.parametrize("name", list(LAWS))
def test_fully_mobilised_along_D_is_the_law(name: str) -> None:
    """ρ = 1 and ĥ = D/‖D‖ (a long monotonic stretching continued): M:D is the law's own rate
    L:D + N‖D‖, to round-off (measured 3e-16 of the rate)."""
    igs, rng = LAWS[name], np.random.default_rng(1)
    for _ in range(5):
        T, e = _state(rng)
        D = _symmetric(rng)
        plain = igs.law.objective_stress_rate(T, e, D, NUMPY)
        rate = igs.objective_stress_rate(T, e, igs.R * _unit(D), D, NUMPY)
        assert np.max(np.abs(rate - plain)) < 1e-13 * np.max(np.abs(plain)), (rate, plain)
        # the N‖D‖ term matters here: without it (the rate at ρ = 1 after a 90° turn) it differs
        assert np.max(np.abs(_L(igs, T, e, D) - plain)) > 1e-2 * np.max(np.abs(plain))


@pytest.mark.parametrize("name", list(LAWS))
def test_reversal_90_degree_turn_and_zero_h(name: str) -> None:
    """After a reversal (ρ = 1, ĥ = −D/‖D‖) the stiffness is m_R L, after a 90° turn (ρ = 1,
    ĥ:D = 0) m_T L, and at h = 0 m_R L for any D, to round-off (measured 3e-16 of the rate; at
    h = 0 exactly)."""
    igs, rng = LAWS[name], np.random.default_rng(2)
    for _ in range(5):
        T, e = _state(rng)
        D = _symmetric(rng)
        L_D = _L(igs, T, e, D)
        scale = np.max(np.abs(L_D)) * igs.m_R
        reversed_ = igs.objective_stress_rate(T, e, -igs.R * _unit(D), D, NUMPY)
        assert np.max(np.abs(reversed_ - igs.m_R * L_D)) < 1e-13 * scale
        X = _symmetric(rng)
        turned = _unit(X - np.trace(X @ _unit(D)) * _unit(D))  # ⊥ D
        assert abs(np.trace(turned @ D)) < 1e-14
        rate = igs.objective_stress_rate(T, e, igs.R * turned, D, NUMPY)
        assert np.max(np.abs(rate - igs.m_T * L_D)) < 1e-13 * scale
        zero = igs.objective_stress_rate(T, e, np.zeros((3, 3)), D, NUMPY)
        assert np.max(np.abs(zero - igs.m_R * L_D)) < 1e-13 * scale


@pytest.mark.parametrize("name", list(LAWS))
def test_the_two_branches_meet_at_right_angles(name: str) -> None:
    """Continuous across ĥ:D = 0 at any ρ: the response is piecewise linear in D, not broken.  A
    step of ±1e-7 along ĥ changes the rate by O(1e-7) of it (measured 4e-8 to 1e-7)."""
    igs, rng = LAWS[name], np.random.default_rng(3)
    T, e = _state(rng)
    h_hat = _unit(_symmetric(rng))
    X = _symmetric(rng)
    D0 = X - np.trace(X @ h_hat) * h_hat
    for rho in (0.3, 0.9, 1.0):
        h = rho * igs.R * h_hat
        across = [igs.objective_stress_rate(T, e, h, D0 + s * 1e-7 * h_hat, NUMPY) for s in (-1, 1)]
        assert np.max(np.abs(across[1] - across[0])) < 1e-6 * np.max(np.abs(across[0]))


@pytest.mark.parametrize("name", list(LAWS))
def test_objectivity_and_rate_independence(name: str) -> None:
    """T, h and D rotated by Q give the rates rotated by Q (the laws are isotropic); the rates
    are positively homogeneous of degree one in D (measured 3e-15 and 4e-16 relative)."""
    igs, rng = LAWS[name], np.random.default_rng(4)
    for rho in (0.0, 0.5, 1.0):
        T, e = _state(rng)
        h = rho * igs.R * _unit(_symmetric(rng))
        for D in (_symmetric(rng), -_symmetric(rng)):
            Q = _rotation(rng)
            rate = igs.objective_stress_rate(T, e, h, D, NUMPY)
            rotated = igs.objective_stress_rate(Q @ T @ Q.T, e, Q @ h @ Q.T, Q @ D @ Q.T, NUMPY)
            assert np.max(np.abs(rotated - Q @ rate @ Q.T)) < 1e-12 * np.max(np.abs(rate))
            h_rate = igs.intergranular_strain_rate(h, D, NUMPY)
            h_rotated = igs.intergranular_strain_rate(Q @ h @ Q.T, Q @ D @ Q.T, NUMPY)
            assert np.max(np.abs(h_rotated - Q @ h_rate @ Q.T)) < 1e-12 * np.max(np.abs(h_rate))
            for factor in (7.3, 1e-3):
                faster = igs.objective_stress_rate(T, e, h, factor * D, NUMPY)
                assert np.max(np.abs(faster - factor * rate)) < 1e-12 * factor * np.max(
                    np.abs(rate)
                )
                h_faster = igs.intergranular_strain_rate(h, factor * D, NUMPY)
                assert np.max(np.abs(h_faster - factor * h_rate)) < 1e-12 * factor * np.max(
                    np.abs(h_rate)
                )


@pytest.mark.parametrize("name", list(LAWS))
def test_complex_step_tangent(name: str) -> None:
    """The complex step differentiates the response in D exactly within a branch: the tangent
    agrees with central differences of step 1e-6 (measured 7e-11 relative) and, the response being
    linear in D there, the tangent applied to D gives the rate back (Euler; measured 3e-16).  So
    is the response in h (both rates; measured within 1e-8 of central differences, asserted)."""
    igs, rng = LAWS[name], np.random.default_rng(5)
    T, e = _state(rng)
    h = 0.8 * igs.R * _unit(_symmetric(rng))

    def rate(d: np.ndarray) -> np.ndarray:
        D = np.zeros((3, 3), dtype=d.dtype)
        for k, (i, j) in enumerate(_SYM):
            D[i, j] = D[j, i] = d[k]
        M = igs.objective_stress_rate(T, e, h, D, NUMPY)
        return np.array([M[i, j] for i, j in _SYM])

    for sign in (1, -1):  # the loading and the unloading branch
        d = sign * np.array([h[i, j] for i, j in _SYM]) / igs.R + 0.3 * rng.normal(size=6)
        value, jac = complex_step_jacobian(rate, d)
        step = 1e-6
        central = np.column_stack(
            [(rate(d + step * u) - rate(d - step * u)) / (2 * step) for u in np.eye(6)]
        )
        assert np.max(np.abs(jac - central)) < 1e-8 * np.max(np.abs(jac))
        assert np.max(np.abs(jac @ d - value)) < 1e-12 * np.max(np.abs(value))
        # and in h (‖h‖ = √(tr h²), no abs): the tangent of the stress and of the h rate in h
        D = np.zeros((3, 3))
        for k, (i, j) in enumerate(_SYM):
            D[i, j] = D[j, i] = d[k]
        for of_h in (
            lambda x, D=D: igs.objective_stress_rate(T, e, x, D, NUMPY),
            lambda x, D=D: igs.intergranular_strain_rate(x, D, NUMPY),
        ):

            def in_h(g: np.ndarray, of_h=of_h) -> np.ndarray:
                x = np.zeros((3, 3), dtype=g.dtype)
                for k, (i, j) in enumerate(_SYM):
                    x[i, j] = x[j, i] = g[k]
                return of_h(x).ravel()

            g = np.array([h[i, j] for i, j in _SYM])
            _, jac_h = complex_step_jacobian(in_h, g)
            step = 1e-6 * igs.R
            central = np.column_stack(
                [(in_h(g + step * u) - in_h(g - step * u)) / (2 * step) for u in np.eye(6)]
            )
            assert np.max(np.abs(jac_h - central)) <= 1e-8 * np.max(np.abs(jac_h))


def test_the_elastic_range_is_kept_along_any_path() -> None:
    """‖h‖ ≤ R along 40 stretchings of random direction, each of a random length up to 3 R:
    the evolution gives d‖h‖/dt = (1 − ρ^β_r) ĥ:D while loading and ĥ:D ≤ 0 otherwise.  Integrated
    to rtol 1e-10, max ρ = 0.99911: the bound is approached (within 1e-3), never passed."""
    igs, rng = LAWS["vw96"], np.random.default_rng(6)

    def rhs(D: np.ndarray):
        def f(_t: float, y: np.ndarray) -> np.ndarray:
            return igs.intergranular_strain_rate(y.reshape(3, 3), D, NUMPY).ravel()

        return f

    h, rho = np.zeros((3, 3)), [0.0]
    for _ in range(40):
        D = _unit(_symmetric(rng))
        length = rng.uniform(0.1, 3.0) * igs.R
        sol = scipy.integrate.solve_ivp(
            rhs(D), (0.0, length), h.ravel(), rtol=1e-10, atol=1e-10 * igs.R, dense_output=True
        )
        for t in np.linspace(0.0, length, 21):
            x = sol.sol(t).reshape(3, 3)
            rho.append(np.sqrt(np.trace(x @ x)) / igs.R)
        h = sol.y[:, -1].reshape(3, 3)
    assert max(rho) <= 1 + 1e-8, max(rho)
    assert max(rho) > 0.999


def test_packaged_tables_and_load_law_unchanged() -> None:
    """The three vW96 sands carry the constants of the paper; load_law ignores the table."""
    for material in ("karlsruhe", "toyoura", "hochstetten"):
        law = load_law("vw96", material)
        assert load_intergranular(material, law).constants() == PAPER
        assert "R" not in law.constants()
    assert load_intergranular(None, load_law("vw96", None)).law.material == "karlsruhe"
    with pytest.raises(
        InputError,
        match=r"intergranular needs a material with an '\[intergranular\]' table "
        r"\(material 'lavrikov2002' has none\)",
    ) as info:
        load_intergranular("lavrikov2002", load_law("khw95", None))
    assert info.value.parameter == "intergranular"


_KARLSRUHE = (
    "law = 'vw96'\nname = 'mine'\n[constants]\nphi_c_deg = 30.0\nh_s_mpa = 5800.0\nn = 0.28\n"
    "e_d0 = 0.53\ne_c0 = 0.84\ne_i0 = 1.0\nalpha = 0.13\nbeta = 1.05\n"
)


@pytest.mark.parametrize(
    "table, message",
    [
        ("R = 1e-4\nm_R = 5.0\nm_T = 2.0\nbeta_r = 0.5", "constant 'chi' is missing"),
        (
            "R = 1e-4\nm_R = 5.0\nm_T = 2.0\nbeta_r = 0.5\nchi = 6.0\nbeta = 1.0",
            "unknown constant 'beta'",
        ),
        (
            "R = 0.0\nm_R = 5.0\nm_T = 2.0\nbeta_r = 0.5\nchi = 6.0",
            r"constant R must be in \(0, 0.01\)",
        ),
        (
            "R = 1e-4\nm_R = 5.0\nm_T = 0.9\nbeta_r = 0.5\nchi = 6.0",
            r"constant m_T must be in \[1, 50\)",
        ),
        ("R = 1e-4\nm_R = 2.0\nm_T = 3.0\nbeta_r = 0.5\nchi = 6.0", "ordered m_R >= m_T"),
        (
            "R = 1e-4\nm_R = 5.0\nm_T = 2.0\nbeta_r = 0.0\nchi = 6.0",
            r"constant beta_r must be in \(0, 1\)",
        ),
        (
            "R = 1e-4\nm_R = 5.0\nm_T = 2.0\nbeta_r = 0.5\nchi = 1.0",
            r"constant chi must be in \(1, 20\)",
        ),
        (
            "R = 1e-4\nm_R = '5'\nm_T = 2.0\nbeta_r = 0.5\nchi = 6.0",
            "constant m_R must be a finite number",
        ),
    ],
)
def test_intergranular_table_errors(tmp_path, table: str, message: str) -> None:
    path = tmp_path / "mine.toml"
    path.write_text(_KARLSRUHE + "[intergranular]\n" + table + "\n")
    law = load_law("vw96", str(path))  # the base law does not read the table
    with pytest.raises(InputError, match=message) as info:
        load_intergranular(str(path), law)
    assert info.value.parameter == "material"


def test_intergranular_table_of_a_users_file(tmp_path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text(
        _KARLSRUHE + "[intergranular]\nR = 2e-4\nm_R = 4\nm_T = 4\nbeta_r = 0.2\nchi = 2\n"
    )
    igs = load_intergranular(str(path), load_law("vw96", str(path)))
    assert igs.constants() == {"R": 2e-4, "m_R": 4.0, "m_T": 4.0, "beta_r": 0.2, "chi": 2.0}
    with pytest.raises(InputError, match="is for law vw96, not khw95"):
        load_intergranular(str(path), load_law("khw95", None))
