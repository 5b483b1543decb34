"""Element tests (hypoflow/homogeneous/element.py, `hypoflow element`): properties of the laws and
of the driver, not curves.  The numbers quoted are those measured when the tests were written
(docs/element_tests.md)."""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest

from hypoflow.homogeneous.element import NEWTON_TOL, element_test
from hypoflow.laws import load_intergranular, load_law, material_names
from hypoflow.laws.algebra import NUMPY
from hypoflow.output.element_figures import CYCLIC_FIGURE, FIGURES
from hypoflow.support.errors import InputError

from helpers.cli_run import assert_one_line_error, hypoflow, listing

SIGMA0 = -0.1  # MPa
STRESSES = ("sig11_kpa", "sig22_kpa", "sig33_kpa", "sig12_kpa")


@pytest.fixture(scope="module")
def karlsruhe():
    return load_law("vw96", "karlsruhe")


def _stresses(result) -> np.ndarray:
    return np.array([[row[k] for k in STRESSES] for row in result.rows])


def _matsuoka_nakai(row: dict) -> float:
    """``I1 I2 / I3`` of the principal stresses (compressive positive)."""
    sigma = np.array(
        [
            [row["sig11_kpa"], row["sig12_kpa"], 0],
            [row["sig12_kpa"], row["sig22_kpa"], 0],
            [0, 0, row["sig33_kpa"]],
        ]
    )
    s = -np.linalg.eigvalsh(sigma)
    return s.sum() * (s[0] * s[1] + s[1] * s[2] + s[0] * s[2]) / s.prod()


@pytest.mark.parametrize("e0", [0.85, 0.60], ids=["loose", "dense"])
def test_triaxial_reaches_the_critical_state(karlsruhe, e0: float) -> None:
    """Drained triaxial compression to ε11 = −3: q/p → M = 6 sin φ_c/(3 − sin φ_c) and e → e_c(p).
    vW96 approaches the critical state with a characteristic strain of ~0.5, so at ε11 = −0.5 the
    dense sample is still 7 % below e_c; at −3 measured |q/(pM) − 1| = 8e-5 (loose), 3.3e-4 (dense)
    and |e/e_c − 1| = 2e-4, 5e-4."""
    r = element_test(karlsruhe, "triaxial", e0, SIGMA0, 3.0, samples=13)
    M = karlsruhe.critical_stress_ratio
    ratio = r.column("q_kpa")[1:] / r.column("p_kpa")[1:] / M - 1
    density = r.column("e") / r.column("e_c") - 1
    assert abs(ratio[-1]) < 1e-3 and abs(density[-1]) < 1e-3, (ratio[-1], density[-1])
    # approached, not crossed by chance: from the side of its start, and closer than halfway
    assert (
        np.sign(density[-1])
        == np.sign(density[0])
        == (1 if e0 > karlsruhe.reference_void_ratio(3 * SIGMA0) else -1)
    )
    assert abs(density[-1]) < abs(density[6]) / 5 and abs(ratio[-1]) < abs(ratio[6])


def test_isotropic_compression_from_e_i_stays_on_e_i(karlsruhe) -> None:
    """Bauer's f_b makes e_i(p) the isotropic compression curve from e_i.  The domain is open
    (e < e_i), so the start is δ = 1e-6 below it: from 100 kPa to 7.8 MPa the relative distance to
    e_i(p) stays within δ to the tolerance 1e-8 (measured: 0.89 δ at the end), and the stress stays
    isotropic."""
    delta, tol = 1e-6, 1e-8
    e_i0 = karlsruhe.limit_void_ratios(3 * SIGMA0, NUMPY)[2]
    r = element_test(karlsruhe, "isotropic", e_i0 * (1 - delta), SIGMA0, 0.07, tol=tol, samples=29)
    p = r.column("p_kpa")
    e_i = karlsruhe.limit_void_ratios(-3 * p * 1e-3, NUMPY)[2]
    distance = r.column("e") / e_i - 1
    assert p[-1] > 5e3
    assert np.all(distance <= 10 * tol) and np.all(distance >= -delta - 10 * tol), distance
    assert np.max(r.column("q_kpa") / p) < 1e-9


def test_isotropic_compression_from_a_denser_state_stays_off_e_i(karlsruhe) -> None:
    """The e_i curve attracts only weakly (a start 5 % below is still 4.46 % below at 9 MPa): the
    small distance of the test above comes from its start on e_i, not from an attractor that any
    start would reach, so a wrong f_b would show there."""
    e_i0 = karlsruhe.limit_void_ratios(3 * SIGMA0, NUMPY)[2]
    r = element_test(karlsruhe, "isotropic", 0.95 * e_i0, SIGMA0, 0.07, samples=3)
    e_i = karlsruhe.limit_void_ratios(-3 * r.column("p_kpa") * 1e-3, NUMPY)[2]
    distance = r.column("e") / e_i - 1
    assert distance[0] == pytest.approx(-0.05, rel=1e-9)
    assert distance[0] < distance[-1] < -0.04


def test_isochoric_shear_keeps_volume_and_tends_to_the_critical_state(karlsruhe) -> None:
    """Constant-volume simple shear to γ = 8 from e0 = 0.75 (dense of e_c at 100 kPa): e is e0
    exactly, the stress ends stationary on the Matsuoka–Nakai surface of φ_c (measured 1 + 1e-6),
    at the pressure where e_c(p) = e0 within 1e-3 in e (measured e/e_c = 0.99946, p/p_c = 0.983).
    Not exactly there: the stationary state of simple shear has Ṫ = 0, so the Jaumann rate is
    T° = T W − W T ≠ 0 rather than the law's critical state T° = 0 (without the spin the driver
    reaches p_c to 1e-6)."""
    e0 = 0.75
    r = element_test(karlsruhe, "isochoric-shear", e0, SIGMA0, 8.0, samples=17)
    assert np.all(r.column("e") == e0)
    assert np.all(r.column("eps_v") == 0.0)
    s = math.sin(math.radians(karlsruhe.phi_c_deg))
    target = (9 - s * s) / (1 - s * s)
    last, before = r.rows[-1], r.rows[-2]
    assert _matsuoka_nakai(last) / target == pytest.approx(1.0, abs=1e-4)
    assert last["e"] / last["e_c"] == pytest.approx(1.0, abs=1e-3)
    assert np.max(np.abs(_stresses(r)[-1] - _stresses(r)[-2])) < 1e-3 * last["p_kpa"], (
        last,
        before,
    )
    assert (
        last["p_kpa"] > 5 * abs(SIGMA0) * 1e3
    )  # dense: the pressure had to rise, it did not start there


def test_oedometer_lateral_strains_are_zero(karlsruhe) -> None:
    r = element_test(karlsruhe, "oedometer", 0.7, SIGMA0, 0.05, samples=11)
    assert np.all(r.column("eps22") == 0.0) and np.all(r.column("eps33") == 0.0)
    assert r.column("eps11") == pytest.approx(-np.linspace(0, 0.05, 11), abs=1e-15)
    # a compression test: the lateral stress rises too (K0 < 1), no shear appears
    assert np.all(np.diff(r.column("sig22_kpa")) < 0) and np.all(r.column("sig12_kpa") == 0.0)
    assert np.all(r.column("sig22_kpa")[1:] > r.column("sig11_kpa")[1:])


def test_triaxial_mixed_control_holds_the_cell_pressure(karlsruhe) -> None:
    """σ22 = σ33 = σ0 to the Newton tolerance: the held stress rates are solved to 1e-12 of the
    stiffness at every evaluation (measured drift 5e-12 |σ0| over ε11 = −0.3)."""
    r = element_test(karlsruhe, "triaxial", 0.6, SIGMA0, 0.3)
    assert r.newton_iterations > 0 and r.newton_max_residual <= NEWTON_TOL
    for name in ("sig22_kpa", "sig33_kpa"):
        assert np.max(np.abs(r.column(name) / (SIGMA0 * 1e3) - 1)) < 1e-9
    # while the free stretchings did work: the sample bulges and, dense, dilates
    assert r.column("eps22")[-1] > 0 and r.column("eps_v")[-1] > 0
    assert r.column("eps22") == pytest.approx(r.column("eps33"), rel=1e-12)


def test_rate_independence(karlsruhe) -> None:
    """The same table when the loading runs 7.3 times faster (the laws are positively homogeneous
    of degree one in D); measured difference 1e-14."""
    slow = element_test(karlsruhe, "triaxial", 0.6, SIGMA0, 0.3, tol=1e-6)
    fast = element_test(karlsruhe, "triaxial", 0.6, SIGMA0, 0.3, tol=1e-6, rate=7.3)
    scale = np.max(np.abs(_stresses(slow)))
    assert np.max(np.abs(_stresses(fast) - _stresses(slow))) / scale < 1e-6
    assert np.max(np.abs(fast.column("e") - slow.column("e"))) < 1e-6
    assert np.max(np.abs(fast.column("eps22") - slow.column("eps22"))) < 1e-6


def test_tolerance_controls_the_steps_and_the_error(karlsruhe) -> None:
    """Halving tol changes the table by less than a few tol (measured at tol 1e-6, ε11 = −0.3:
    1.7e-6 of the largest stress, 7e-7 in e: the global error of some 90 steps each within rtol),
    and takes more steps; a loose tol changes it by much more."""
    runs = {
        tol: element_test(karlsruhe, "triaxial", 0.6, SIGMA0, 0.3, tol=tol)
        for tol in (1e-6, 5e-7, 1e-3)
    }
    base, half, loose = runs[1e-6], runs[5e-7], runs[1e-3]
    scale = np.max(np.abs(_stresses(base)))
    assert np.max(np.abs(_stresses(half) - _stresses(base))) / scale < 3e-6
    assert np.max(np.abs(half.column("e") - base.column("e"))) < 3e-6
    assert np.max(np.abs(_stresses(loose) - _stresses(base))) / scale > 1e-5
    assert loose.steps < base.steps < half.steps and base.evaluations < half.evaluations


@pytest.mark.parametrize("test", ["oedometer", "triaxial", "isotropic", "isochoric-shear"])
def test_khw_law_runs_through_the_same_driver(test: str) -> None:
    """The KHW law of the paper (lavrikov2002): the driver serves both laws."""
    law = load_law("khw95", None)
    strain = {"oedometer": 0.03, "triaxial": 0.2, "isotropic": 0.05, "isochoric-shear": 0.5}[test]
    r = element_test(law, test, 0.7, SIGMA0, strain, samples=11)
    table = np.array([list(row.values()) for row in r.rows])
    assert np.all(np.isfinite(table)) and "e_c" not in r.rows[0]
    assert (
        r.column("p_kpa")[-1] > abs(SIGMA0) * 1e3
    )  # every one of these tests compresses or dilates it
    if test != "isotropic":
        assert r.column("q_kpa")[-1] > 0.1 * r.column("p_kpa")[-1]
    if test == "triaxial":
        # measured 1.3e-9: LSODA's implicit corrector mixes the components through its difference-
        # quotient Jacobian, so the held one moves at the corrector's tolerance (RK45: 7e-13)
        assert np.max(np.abs(r.column("sig22_kpa") / (SIGMA0 * 1e3) - 1)) < 1e-8


def test_leaving_the_domain_names_the_strain_reached(karlsruhe) -> None:
    """Loose of e_c0 at constant volume the pressure falls to nothing (static liquefaction)."""
    with pytest.raises(
        InputError, match=r"leaves the domain of vw96 \(karlsruhe\) at gamma = 0\.\d+ of the 10"
    ) as info:
        element_test(karlsruhe, "isochoric-shear", 0.9, SIGMA0, 10.0)
    assert info.value.parameter == "strain"
    with pytest.raises(
        InputError, match=r"mean stress passes 100000 kPa at -eps11 = 0\.\d+ of the 0.5"
    ):
        element_test(karlsruhe, "oedometer", 0.7, SIGMA0, 0.5)


# --- cyclic tests and the intergranular strain (Niemunis & Herle 1997)


@pytest.fixture(scope="module")
def igs(karlsruhe):
    return load_intergranular("karlsruhe", karlsruhe)


def test_cyclic_path_turns_at_the_amplitude(karlsruhe) -> None:
    """Three cycles of γ about the start: the rows fall on the reversals, 0 → X → −X → X → … → 0."""
    X = 1e-3
    r = element_test(karlsruhe, "isochoric-shear", 0.7, SIGMA0, X, cycles=3)
    gamma = 2 * r.column("eps12")
    assert len(r.rows) == 3 * 40 + 1
    turns = [0.0, X, -X, X, -X, X, -X, 0.0]
    expected = np.interp(
        np.linspace(0, 12 * X, len(r.rows)),
        np.linspace(0, 12 * X, 13),
        [0.0, X, 0.0, -X, 0.0, X, 0.0, -X, 0.0, X, 0.0, -X, 0.0],
    )
    assert gamma == pytest.approx(expected, abs=1e-15)
    assert gamma[10::20] == pytest.approx(turns[1:-1], abs=1e-15)
    assert r.cycles == 3 and r.summary()["cycles"] == 3 and "h_norm_over_R" not in r.rows[0]


def test_small_strain_shear_stiffness_is_m_R_times_the_law(karlsruhe, igs) -> None:
    """From h = 0 the stiffness is m_R L: at the isotropic start N has no shear component, so the
    shear modulus of the first rows is m_R times the law's (measured G = 10.57 MPa without, 52.84
    MPa with: ratio 5.00003 over the first γ = 1e-7, a secant of a stress path that bends)."""
    kwargs = dict(samples=11)
    plain = element_test(karlsruhe, "isochoric-shear", 0.7, SIGMA0, 1e-6, **kwargs)
    with_igs = element_test(
        karlsruhe, "isochoric-shear", 0.7, SIGMA0, 1e-6, intergranular=igs, **kwargs
    )
    G = [r.column("sig12_kpa")[1] / (2 * r.column("eps12")[1]) for r in (plain, with_igs)]
    assert G[1] / G[0] == pytest.approx(igs.m_R, rel=1e-4), G
    assert with_igs.rows[1]["h_norm_over_R"] < 1e-2  # still at the start of the elastic range


def test_monotonic_loading_from_a_mobilised_h_is_the_law(karlsruhe, igs) -> None:
    """h0 = loading (ρ = 1 along D) in an oedometer and an isotropic test, whose D is fixed: the
    table is the law's (measured 2e-16 and 2e-14 of the largest stress); from h = 0 it is not
    (0.43 and 0.55: five times stiffer at first).  h0 = isotropic is the same start in the
    isotropic test."""
    for test in ("oedometer", "isotropic"):
        plain = element_test(karlsruhe, test, 0.7, SIGMA0, 0.02, samples=11)
        loading = element_test(
            karlsruhe, test, 0.7, SIGMA0, 0.02, samples=11, intergranular=igs, h0="loading"
        )
        zero = element_test(karlsruhe, test, 0.7, SIGMA0, 0.02, samples=11, intergranular=igs)
        scale = np.max(np.abs(_stresses(plain)))
        assert np.max(np.abs(_stresses(loading) - _stresses(plain))) < 1e-12 * scale
        assert np.max(np.abs(_stresses(zero) - _stresses(plain))) > 0.1 * scale
        assert np.all(loading.column("h_norm_over_R") == pytest.approx(1.0, abs=1e-12))
        if test == "isotropic":  # h0 = isotropic is mobilised along −I, the direction of this test
            consolidated = element_test(
                karlsruhe, test, 0.7, SIGMA0, 0.02, samples=11, intergranular=igs, h0="isotropic"
            )
            assert np.max(np.abs(_stresses(consolidated) - _stresses(plain))) < 1e-12 * scale


def test_intergranular_strain_reduces_the_ratcheting(karlsruhe, igs) -> None:
    """Ten cycles of isochoric shear, γ amplitude 1e-3, from −100 kPa and e0 = 0.70: without the
    intergranular strain p falls 46.0 kPa in the first cycle and to 10.4 kPa after three (to 0.003
    kPa after seven); with it 18.6 kPa in the first cycle (ratio 0.40) and 41.0 kPa after three
    (2.8 kPa after ten).  ρ ≤ 1 in every row (the largest 0.99898)."""
    runs = [
        element_test(karlsruhe, "isochoric-shear", 0.70, SIGMA0, 1e-3, cycles=10, intergranular=g)
        for g in (None, igs)
    ]
    plain, with_igs = (r.column("p_kpa")[::40] for r in runs)
    first = (with_igs[0] - with_igs[1]) / (plain[0] - plain[1])
    assert 0 < first < 0.5, first
    assert np.all(with_igs[1:] > plain[1:]) and np.all(np.diff(with_igs) < 0)
    rho = runs[1].column("h_norm_over_R")
    assert np.max(rho) <= 1 + 1e-6 and np.max(rho) > 0.99


# --- the command


def test_cli_end_to_end(tmp_path) -> None:
    out = tmp_path / "tx"
    run = hypoflow(
        "element",
        "--material",
        "karlsruhe",
        "--test",
        "triaxial",
        "--void-ratio0",
        "0.6",
        "--strain",
        "0.2",
        "--samples",
        "21",
        "--json",
        "--out",
        str(out),
        cwd=tmp_path,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    assert run.stderr == ""
    document = json.loads(run.stdout)
    columns = [
        "eps11",
        "eps22",
        "eps33",
        "eps12",
        "sig11_kpa",
        "sig22_kpa",
        "sig33_kpa",
        "sig12_kpa",
        "e",
        "p_kpa",
        "q_kpa",
        "phi_mob_deg",
        "e_c",
    ]
    assert set(columns) <= set(document["columns"]) and len(document["rows"]) == 21
    # the material's law
    assert document["law"] == "vw96" and document["material"] == "karlsruhe"
    assert document["steps"] > 0 and document["evaluations"] >= document["steps"]
    assert document["rows"][-1]["eps11"] == pytest.approx(-0.2, abs=1e-15)
    names = {p.name for p in out.iterdir()}
    assert {"element.csv", "element.json", *FIGURES} <= names
    with open(out / "element.csv") as f:
        rows = list(csv.DictReader(f))
    assert set(columns) <= set(rows[0]) and len(rows) == 21
    assert float(rows[-1]["q_kpa"]) == document["rows"][-1]["q_kpa"]
    assert json.loads((out / "element.json").read_text())["rows"] == document["rows"]
    assert not (tmp_path / "tx.partial").exists()


BAD_ELEMENT_INPUT = [
    (["--void-ratio0", "0.45"], "--void-ratio0 must be in (e_d, e_i) = (0.4976, 0.9389)"),
    (["--void-ratio0", "0.95"], "--void-ratio0 must be in (e_d, e_i) = (0.4976, 0.9389)"),
    (["--test", "shear"], "argument --test: invalid choice"),
    (["--strain", "0"], "--strain must be in [1e-08, 3] for the triaxial test"),
    (["--strain", "-0.1"], "--strain must be in [1e-08, 3]"),
    (
        ["--strain", "1e-300"],
        "--strain must be in [1e-08, 3]",
    ),  # LSODA's first step would underflow
    (["--strain", "nan"], "--strain must be"),
    (["--sigma33-kpa", "100"], "--sigma33-kpa must be in [-100000, -0.1]"),
    (["--tol", "0"], "--tol must be in [1e-12, 0.01]"),
    (["--tol", "1e-300"], "--tol must be in [1e-12, 0.01]"),
    (["--law", "mohr"], "argument --law: invalid choice: 'mohr' (choose from khw95, vw96)"),
    (["--material", "sand"], "--material must be one of"),
    (["--law", "vw96", "--material", "lavrikov2002"], "--material 'lavrikov2002' is for law khw95"),
    (["--law", "khw95", "--void-ratio0", "1.2"], "--void-ratio0 1.2 is too loose"),
    # inside KHW's domain, but so loose that no lateral stretching holds the cell pressure
    (
        ["--law", "khw95", "--void-ratio0", "0.95"],
        "no stretching D22, D33 makes the held stress rates zero",
    ),
    (["--samples", "1"], "--samples must be in [2, 100000]"),
    # the path, not the start, leaves the domain: refused after the work, still nothing written
    (["--test", "isochoric-shear", "--void-ratio0", "0.9", "--strain", "10"], "at gamma = 0."),
    # the intergranular strain needs a material's table; a cyclic test an amplitude and not --strain
    (
        ["--law", "khw95", "--void-ratio0", "0.7", "--intergranular"],
        "--intergranular needs a material with an '[intergranular]' table (material "
        "'lavrikov2002' has none)",
    ),
    (["--h0", "loading"], "--h0 is the initial intergranular strain: it needs --intergranular"),
    (["--cycles", "3", "--amplitude", "1e-3"], "--strain is the end of a monotonic test"),
    (["--strain", None, "--cycles", "3"], "--amplitude is required with --cycles"),
    (["--strain", None, "--amplitude", "1e-3"], "--amplitude is for a cyclic test"),
    (["--strain", None], "--strain is required"),
    (
        ["--strain", None, "--cycles", "0", "--amplitude", "1e-3"],
        "--cycles must be an integer in [1, 1000]",
    ),
    (
        ["--strain", None, "--cycles", "2", "--amplitude", "4"],
        "--amplitude must be in [1e-08, 3] for the triaxial",
    ),
]


@pytest.mark.parametrize(
    ("extra", "message"),
    BAD_ELEMENT_INPUT,
    ids=[" ".join(str(x) for x in a) for a, _ in BAD_ELEMENT_INPUT],
)
def test_cli_bad_input(tmp_path, extra: list[str], message: str) -> None:
    args: dict[str, str | None] = {
        "--law": "vw96",
        "--test": "triaxial",
        "--void-ratio0": "0.6",
        "--strain": "0.2",
    }
    flags = iter(extra)
    for flag in flags:
        args[flag] = None if flag == "--intergranular" else next(flags)
    words = [
        x
        for flag, value in args.items()
        if value is not None or flag == "--intergranular"
        for x in (flag, value)
        if x is not None
    ]
    before = listing(tmp_path)
    run = hypoflow("element", *words, "--out", "new", cwd=tmp_path, timeout=120)
    assert message in assert_one_line_error(
        run, message.split()[0] if message.startswith("-") else "hypoflow"
    )
    assert listing(tmp_path) == before  # no OUT, no OUT.partial


def test_cli_cyclic_with_intergranular_strain(tmp_path) -> None:
    """Two cycles with the intergranular strain: ρ in the table, the constants in the summary,
    the loops in cyclic.png, and the pressure at the end of each cycle on stdout."""
    out = tmp_path / "cyc"
    run = hypoflow(
        "element",
        "--material",
        "karlsruhe",
        "--test",
        "isochoric-shear",
        "--void-ratio0",
        "0.7",
        "--cycles",
        "2",
        "--amplitude",
        "1e-3",
        "--intergranular",
        "--out",
        str(out),
        cwd=tmp_path,
        timeout=120,
    )
    assert run.returncode == 0, run.stderr
    assert "R = 0.0001, m_R = 5, m_T = 2, beta_r = 0.5, chi = 6; h0 = zero" in run.stdout
    assert "p at the end of each cycle: 100, 81.45, 58.33 kPa" in run.stdout
    document = json.loads((out / "element.json").read_text())
    assert (
        document["cycles"] == 2
        and document["h0"] == "zero"
        and document["intergranular"]["m_R"] == 5.0
    )
    assert document["columns"][-1] == "h_norm_over_R" and len(document["rows"]) == 81
    assert {CYCLIC_FIGURE, *FIGURES} <= {p.name for p in out.iterdir()}


def test_help_names_the_packaged_materials() -> None:
    run = hypoflow("element", "--help", timeout=60)
    assert run.returncode == 0
    text = " ".join(run.stdout.split())
    for name in material_names():
        assert name in text
    assert "the material's law; khw95 without --material" in text
