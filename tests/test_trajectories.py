"""Material points in the steady increment field: integrators, closed orbits, boundaries, MPI."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hypoflow.evolution.trajectories import Tracers
from hypoflow.fe.case import CaseParameters, solve_case

from helpers.cli_run import two_ranks


def unit_field(p: CaseParameters):
    """(Δu/d, ω/d, geometry) of one solved step, and the case to free."""
    case = solve_case(p)
    problem = case.problem
    unit = problem.increment()
    unit.x.array[:] /= problem.d
    return unit, problem.omega_value / problem.d, problem.geometry, case


@pytest.fixture(scope="module")
def liquid_a():
    unit, omega, geometry, case = unit_field(CaseParameters(h=0.2, medium="viscous"))
    yield unit, omega, geometry
    case.problem.destroy()


def positions_after(field, points: np.ndarray, d: float, steps: int, integrator: str) -> Tracers:
    unit, omega, geometry = field
    tracers = Tracers(unit, geometry, points, d, omega, integrator)
    tracers.advance(steps)
    return tracers


INTERIOR = np.array([[0.5, 0.0], [0.7, 0.2], [0.0, -0.6]])


def test_euler_and_rk4_converge_to_the_same_trajectory(liquid_a) -> None:
    """A quarter cycle with d = P/N: Euler converges at order 1; RK4 far faster, to the same
    limit.  RK4's observed order is about 2.6, not 4: the P2 field is only continuous across
    cells, its gradient jumps."""
    P = liquid_a[2].perimeter
    reference = positions_after(liquid_a, INTERIOR, P / 2560, 640, "rk4").positions()
    errors = {}
    for integrator in ("euler", "rk4"):
        errors[integrator] = [
            np.abs(
                positions_after(liquid_a, INTERIOR, P / n, n // 4, integrator).positions()
                - reference
            ).max()
            for n in (80, 160, 320)
        ]
    euler_orders = np.log2(np.array(errors["euler"][:-1]) / errors["euler"][1:])
    rk4_orders = np.log2(np.array(errors["rk4"][:-1]) / errors["rk4"][1:])
    assert np.all(np.abs(euler_orders - 1.0) < 0.1), euler_orders
    assert np.all(rk4_orders > 2.2), rk4_orders
    assert errors["rk4"][0] < 1e-3 * errors["euler"][0]


def test_boundary_point_returns_after_one_cycle(liquid_a) -> None:
    """P/d steps take a point of the ellipse once round.  Euler (chord, put back on the ellipse)
    closes the orbit at order 2 in d; RK4 closes it to the field's own accuracy on the P2
    boundary (2e-6 at h = 0.2, independent of d)."""
    g = liquid_a[2]
    start = np.array([[g.a, 0.0]])
    misses = {}
    for n in (330, 660):
        tracers = positions_after(liquid_a, start, g.perimeter / n, n, "euler")
        misses[n] = np.abs(tracers.positions() - start).max()
        assert misses[n] < 3 * (g.perimeter / n) ** 2
        assert tracers.counts.lost == 0
    assert math.log2(misses[330] / misses[660]) == pytest.approx(2.0, abs=0.2)
    rk4 = positions_after(liquid_a, start, g.perimeter / 330, 330, "rk4")
    assert np.abs(rk4.positions() - start).max() < 1e-5


@pytest.fixture(scope="module")
def kepler_fields():
    fields = {}
    cases = []
    for loading in ("kepler", "constant-speed"):
        unit, omega, geometry, case = unit_field(
            CaseParameters(r_over_b=None, h=0.2, medium="viscous", loading=loading)
        )
        fields[loading] = (unit, omega, geometry)
        cases.append(case)
    yield fields
    for case in cases:
        case.problem.destroy()


def test_kepler_flow_closed_orbits_no_transfer(kepler_fields) -> None:
    """Without a core the Kepler field is (d/b)(−(a/b) x2, (b/a) x1) exactly: every orbit is an
    ellipse with period 2π b/d, so adjacent points stay adjacent; under the constant-speed
    condition (8) the orbits' periods differ and the separation grows cycle by cycle."""
    line = np.column_stack([np.linspace(0.3, 0.9, 7), np.zeros(7)])
    n = 628
    kepler = Tracers(
        *kepler_fields["kepler"][:1], kepler_fields["kepler"][2], line, 2 * math.pi / n, 0.0, "rk4"
    )
    speed = Tracers(
        *kepler_fields["constant-speed"][:1],
        kepler_fields["constant-speed"][2],
        line,
        kepler_fields["constant-speed"][2].perimeter / n,
        0.0,
        "rk4",
    )
    spread = {"kepler": [], "constant-speed": []}
    for _ in range(3):
        kepler.advance(n)
        speed.advance(n)
        assert np.abs(kepler.positions() - line).max() < 1e-7
        for name, tracers in (("kepler", kepler), ("constant-speed", speed)):
            x = tracers.positions()
            spread[name].append(np.linalg.norm(np.diff(x, axis=0), axis=1).max())
    assert np.allclose(spread["kepler"], 0.1, atol=1e-7)
    # measured: 0.1004, 0.1016, 0.1035 (the orbits' phases drift apart linearly in the cycles)
    growth = np.diff([0.1, *spread["constant-speed"]])
    assert np.all(growth > 2e-4) and np.all(np.diff(growth) > 0)


def test_points_outside_are_reported_not_dropped(liquid_a) -> None:
    unit, omega, geometry = liquid_a
    points = np.array(
        [[0.5, 0.0], [2.0, 0.0], [0.05, 0.0]]
    )  # inside, outside the ellipse, in the core
    tracers = Tracers(unit, geometry, points, 0.01, omega, "euler")
    tracers.advance(10)
    on_core, lost = tracers.flags()
    assert lost.tolist() == [False, True, False] and on_core.tolist() == [False, False, True]
    assert tracers.counts.lost == 1 and tracers.counts.captured_by_core == 1
    x = tracers.positions()
    assert np.array_equal(x[1], points[1])
    # the core's point turned rigidly by 10 ω
    assert math.atan2(x[2, 1], x[2, 0]) == pytest.approx(10 * 0.01 * omega, rel=1e-12)
    assert np.hypot(*x[2]) == pytest.approx(0.05, rel=1e-14)


@pytest.mark.mpi
def test_trajectories_serial_equals_two_ranks(tmp_path) -> None:
    parallel = two_ranks("mpi_trajectories.py")
    from helpers.mpi_trajectories import trajectories

    serial = trajectories()
    for integrator in ("euler", "rk4"):
        difference = np.abs(np.array(parallel[integrator]) - np.array(serial[integrator])).max(
            axis=1
        )
        assert difference[:-1].max() < 1e-10
        # the point of the ellipse: RK4's stage points just outside the curved P2 boundary are
        # extrapolated from the closest local cell, which a partition can change (measured 7e-8)
        assert difference[-1] < (1e-10 if integrator == "euler" else 1e-6)
        for key in ("captured_by_core", "lost") + (
            ("put_back_on_boundary",) if integrator == "euler" else ()
        ):
            assert parallel[f"{integrator}_counts"][key] == serial[f"{integrator}_counts"][key]
