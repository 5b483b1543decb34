"""Coaxiality of stress and stretching (hypoflow.fe.alignment, docs/model.md §11): the angle
function on constructed tensors, the liquid's exact coaxiality, the homogeneous steady state in
closed form, and a hypoplastic case around the core."""

from __future__ import annotations

import math

import dolfinx
import numpy as np
import pytest
import ufl

from hypoflow.fe.alignment import (
    ALIGNMENT_THRESHOLD,
    alignment_map,
    alignment_summary,
    deviator_norm,
    misalignment_deg,
    principal_angle_deg,
)
from hypoflow.fe.geometry import EllipseWithCore, build_mesh
from hypoflow.fe.media import Hypoplastic, Viscous
from hypoflow.fe.problem import CoreProblem
from hypoflow.homogeneous.steady import solve_steady_state

from helpers.cli_run import two_ranks


def rotation(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s], [s, c]])


def tensor(deg: float, major: float, minor: float) -> np.ndarray:
    """Eigenvalues major > minor, the major axis at ``deg`` from x1."""
    R = rotation(deg)
    return R @ np.diag([major, minor]) @ R.T


@pytest.mark.parametrize("deg", [0.0, 17.0, 45.0, 89.0, 90.0, 133.0, -62.0, 271.0])
def test_principal_angle_of_a_rotated_tensor(deg) -> None:
    A = tensor(deg, -0.01, -0.03)
    expected = (deg + 90.0) % 180.0 - 90.0  # an axis: modulo 180°, in (−90, 90]
    if expected == -90.0:
        expected = 90.0
    assert principal_angle_deg(A[0, 0], A[1, 1], A[0, 1]) == pytest.approx(expected, abs=1e-12)
    assert deviator_norm(A[0, 0], A[1, 1], A[0, 1]) == pytest.approx(0.02 / math.sqrt(2), rel=1e-12)


@pytest.mark.parametrize(
    ("first", "second", "expected"),
    [
        (30.0, 30.0, 0.0),
        (40.0, 10.0, 30.0),
        (10.0, 40.0, 30.0),
        (100.0, 0.0, 80.0),
        (90.0, 0.0, 90.0),
        (180.0, 0.0, 0.0),
        (-80.0, 80.0, 20.0),
        (0.0, 135.0, 45.0),
        (5.0, 95.0, 90.0),
    ],
)
def test_misalignment_folds_at_90(first, second, expected) -> None:
    """The difference of the major axes modulo 180°, folded to [0, 90]."""
    A, B = tensor(first, 2.0, -1.0), tensor(second, 0.3, 0.1)
    assert misalignment_deg(A, B) == pytest.approx(expected, abs=1e-10)


def test_misalignment_invariances(rng) -> None:
    """The angle is a property of the pair of axes: unchanged by a common rotation or by the swap
    x1 ↔ x2 (a reflection), by isotropic parts and positive factors; a negated deviator turns its
    major axis by 90° (σ* ∝ −D* is 90°)."""
    S = rng.normal(size=(200, 2, 2))
    A, B = S + S.transpose(0, 2, 1), rng.normal(size=(200, 2, 2))
    B = B + B.transpose(0, 2, 1)
    angle = misalignment_deg(A, B)
    assert np.all((angle >= 0) & (angle <= 90)) and angle.max() > 80 and angle.min() < 10
    for Q in (rotation(37.0), rotation(-112.0), np.array([[0.0, 1.0], [1.0, 0.0]])):
        assert np.allclose(misalignment_deg(Q @ A @ Q.T, Q @ B @ Q.T), angle, atol=1e-9)
    eye = np.eye(2)
    assert np.allclose(misalignment_deg(3.0 * A - 5.0 * eye, 0.2 * B + 7.0 * eye), angle, atol=1e-9)
    assert np.allclose(misalignment_deg(-A, B), 90.0 - angle, atol=1e-9)


@pytest.fixture(scope="module")
def case_a_coarse():
    g = EllipseWithCore(1.1, 0.21, h=0.15, h_core=0.04)
    mesh, _, facets = build_mesh(g)
    return g, mesh, facets


def test_viscous_liquid_is_coaxial(case_a_coarse) -> None:
    """σ = −pI + 2ηD: the liquid's stress deviator is 2ηD* at every point, 0° to round-off."""
    g, mesh, facets = case_a_coarse
    problem = CoreProblem(mesh, facets, g, Viscous(eta=3.0), d=0.01)
    problem.solve()
    m = alignment_map(problem)
    assert set(m.maps) == {"stress", "increment"}  # the liquid has no state
    for name in m.maps:
        values = m.maps[name].x.array
        assert np.nanmax(values) < 1e-10
        assert m.area_mean_deg[name] < 1e-12 and m.weighted_mean_deg[name] < 1e-12
        # only the rigidly turning liquid at the core has ‖D*‖ < 1e-2 d/b
        assert 0.9 < m.defined_fraction[name] < 1.0


def test_homogeneous_steady_state() -> None:
    """No core, the Kepler flow from its steady state: D is homogeneous (D11 = D22 = 0), so the
    state's angle is the closed-form one of σ⁰ and D everywhere, and Δσ = 0 (the state is steady):
    its direction is undefined at every point, and the threshold must say so."""
    g = EllipseWithCore(1.1, None, h=0.25)
    mesh, _, facets = build_mesh(g)
    state = solve_steady_state(1.1, -0.020).state
    d = 0.01
    problem = CoreProblem(
        mesh,
        facets,
        g,
        Hypoplastic.from_state(mesh, state, delta=1e-6 * d),
        d=d,
        loading="kepler",
        rtol=1e-14,
    )
    problem.solve()
    m = alignment_map(problem)
    # the Kepler flow's D12 = (c/2)(b/a − a/b) < 0: its major axis at −45°
    expected = abs(principal_angle_deg(*state.in_plane_mpa[[0, 1, 2]]) - (-45.0))
    assert 0.5 < expected < 2.0  # the steady state is nearly, not exactly, coaxial
    for name in ("stress", "state"):
        assert np.allclose(m.maps[name].x.array, expected, atol=1e-9)
        assert m.area_mean_deg[name] == pytest.approx(expected, abs=1e-9)
        assert m.weighted_mean_deg[name] == pytest.approx(expected, abs=1e-9)
        assert m.defined_fraction[name] == pytest.approx(1.0, abs=1e-12)
    assert m.defined_fraction["increment"] == 0.0
    assert m.area_mean_deg["increment"] is None and np.all(np.isnan(m.maps["increment"].x.array))


def test_hypoplastic_case_is_misaligned(case_a_coarse) -> None:
    """Case A, the local KHW law from the steady state: around the core stress and stretching are
    not coaxial (a finite mean angle, not 0, within [0, 90]); the response Δσ much less so."""
    g, mesh, facets = case_a_coarse
    d = 0.01
    medium = Hypoplastic.from_state(mesh, solve_steady_state(1.1, -0.020).state, delta=1e-6 * d)
    problem = CoreProblem(mesh, facets, g, medium, d=d)
    problem.solve()
    m = alignment_map(problem)
    assert set(m.maps) == {"stress", "state", "increment"}
    for name in m.maps:
        values = m.maps[name].x.array
        finite = values[np.isfinite(values)]
        assert finite.size > 0.9 * values.size
        assert np.all((finite >= 0) & (finite <= 90))
        assert 0.5 < m.area_mean_deg[name] < 90 and 0.5 < m.weighted_mean_deg[name] < 90
        assert m.area_mean_deg[name] != pytest.approx(m.weighted_mean_deg[name], rel=1e-3)
    # above the homogeneous steady state's 1.1°: the core disturbs the alignment
    assert m.area_mean_deg["stress"] > 1.5
    assert m.area_mean_deg["increment"] > 10 * m.area_mean_deg["stress"]
    # Δσ is O(d) against σ⁰: the stress after the step is close to the state's
    assert m.area_mean_deg["stress"] == pytest.approx(m.area_mean_deg["state"], rel=0.5)

    # the threshold only removes points: the fraction falls as it rises, all points count at 0
    fractions = [
        alignment_map(problem, threshold=t).defined_fraction["increment"] for t in (0.0, 1e-2, 0.3)
    ]
    assert fractions[0] == pytest.approx(1.0, abs=1e-12)
    assert fractions[0] >= fractions[1] > fractions[2]
    assert fractions[1] == m.defined_fraction["increment"] and m.threshold == ALIGNMENT_THRESHOLD

    # the means are those of the DG0 maps (an independent integral of the cell averages, which
    # carry the quadrature weights and |det J| of the curved cells) where every point counts
    everywhere = alignment_map(problem, threshold=0.0)
    dx = ufl.dx(domain=mesh)
    area = mesh.comm.allreduce(dolfinx.fem.assemble_scalar(dolfinx.fem.form(1.0 * dx)))
    for name in ("state", "increment"):
        integral = mesh.comm.allreduce(
            dolfinx.fem.assemble_scalar(dolfinx.fem.form(everywhere.maps[name] * dx))
        )
        assert everywhere.area_mean_deg[name] == pytest.approx(integral / area, rel=1e-10)

    summary = alignment_summary(problem)
    assert summary["alignment_deg"]["stress"] == m.area_mean_deg["stress"]
    assert summary["alignment_deg"]["increment_weighted"] == m.weighted_mean_deg["increment"]
    assert summary["alignment_defined_fraction"]["state"] == m.defined_fraction["state"]


def test_threshold_is_checked(case_a_coarse) -> None:
    g, mesh, facets = case_a_coarse
    problem = CoreProblem(mesh, facets, g, Viscous(), d=0.01)
    with pytest.raises(ValueError, match="threshold"):
        alignment_map(problem, threshold=1.0)


@pytest.mark.mpi
def test_serial_equals_two_ranks() -> None:
    """The means are sums over owned cells only, reduced: `mpirun -n 2` gives the serial numbers."""
    from helpers.mpi_alignment import alignment_means

    parallel = two_ranks("mpi_alignment.py")
    parallel.pop("ranks")
    serial = alignment_means()
    assert parallel.keys() == serial.keys()
    for medium, means in serial.items():
        for key, value in means.items():
            # the step itself agrees to Newton's tolerance in both runs (k: 1e-10, test_mpi.py)
            assert parallel[medium][key] == pytest.approx(value, rel=1e-8, abs=1e-12), (medium, key)
