"""Runs whose cores move the geometry (docs/model.md §13): the liquid's elliptic core follows
the Jeffery orbit (Eq. 13.1), the cores' placement is exact on restart, a symmetric pair stays
symmetric, the paper frame is refused."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from hypoflow.evolution.driver import RunControls
from hypoflow.fe.case import CaseParameters, solve_case
from hypoflow.homogeneous.jeffery import jeffery_orbit, jeffery_rate
from hypoflow.homogeneous.kepler import kepler_velocity_gradient
from hypoflow.studies.orbit import liquid_orbit
from hypoflow.studies.run import run
from hypoflow.support.errors import InputError

from helpers.cli_run import hypoflow

#: the liquid's orbit: a small elliptic core in the Kepler flow, coarse elsewhere
ORBIT = dict(
    medium="viscous",
    loading="kepler",
    core_shape="ellipse",
    core_aspect=2.0,
    r_over_b=0.05,
    h=0.2,
    h_core=0.005,
)


def orbit(d: float) -> tuple[np.ndarray, np.ndarray]:
    """φ after every step of one loading cycle of the liquid in the core frame, and Eq. (13.1)
    integrated over the same steps."""
    found = liquid_orbit(CaseParameters(**ORBIT, d=d))
    return found.phi, found.exact


def one_step_gap_deg_per_cycle(phi_deg: float) -> float:
    """How far one step's k at orientation φ is from Eq. (13.1), as degrees a cycle."""
    case = solve_case(CaseParameters(**ORBIT, core_angle_deg=phi_deg))
    p = case.parameters
    L = kepler_velocity_gradient(p.a_over_b, p.d)
    k_exact = jeffery_rate(math.radians(phi_deg), 2.0, L) * case.problem.cycle_steps / (2 * math.pi)
    case.problem.destroy()
    return 360.0 * (case.summary.reduction_coefficient - k_exact)


@pytest.mark.slow
def test_liquid_follows_the_jeffery_orbit() -> None:
    """Over one cycle (63 and 126 steps) the core's orientation follows Eq. (13.1) integrated as
    an ODE: the largest deviation on the way is the explicit step's, first order in d (it halves
    with d), and after the cycle the core is where the ODE has it to within what one step's k
    is off Eq. (13.1) at this r/b (the confinement of the small core, at most its extreme over
    the orientations, 0° and 90°), independently of d."""
    coarse, exact_coarse = orbit(0.1)
    fine, exact_fine = orbit(0.05)
    largest = [np.abs(coarse - exact_coarse).max(), np.abs(fine - exact_fine).max()]
    order = math.log2(largest[0] / largest[1])
    assert 0.8 < order < 1.2, (largest, order)
    assert math.degrees(largest[1]) < 0.25
    bound = max(abs(one_step_gap_deg_per_cycle(phi)) for phi in (0.0, 90.0))
    for phi, exact in ((coarse, exact_coarse), (fine, exact_fine)):
        assert math.degrees(abs(phi[-1] - exact[-1])) < bound, (phi[-1], exact[-1], bound)
    # one whole turn and a little: k about 1
    assert 2 * math.pi < fine[-1] < 2 * math.pi * 1.01


def without_timings(records: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in records]


@pytest.mark.slow
@pytest.mark.parametrize(
    "case",
    [
        dict(core_shape="ellipse", core_aspect=2.0, core_angle_deg=30.0, h=0.2),
        dict(medium="viscous", cores="pair", h=0.2),
    ],
    ids=["ellipse-sand", "pair-liquid"],
)
def test_restart_is_exact_with_moving_cores(tmp_path, case) -> None:
    """4 steps, and 2 + restart + 2, in the core frame: the same step log bit for bit, the cores'
    orientation and placement included, and the mesh follows the core (it has turned)."""
    if case.get("cores") == "pair":
        case = {**case, "cores": str(write_pair(tmp_path))}
    p = CaseParameters(**case)

    def go(name: str, steps: int, restart=None) -> list[dict]:
        result = run(
            p,
            RunControls(steps=steps, frame="core", checkpoint_every=2),
            tmp_path / name,
            restart=restart,
            progress=False,
        )
        result.driver.destroy()
        return without_timings(result.records)

    whole = go("whole", 4)
    go("half", 2)
    assert go("other", 4, restart=tmp_path / "half") == whole
    assert whole[-1]["core_angle_deg"] != (case.get("core_angle_deg") or 0.0)
    if p.cores is not None:
        (x1, x2, _), (y1, y2, _) = whole[-1]["cores"]
        assert (x1, x2) != (0.45, 0.0)
        # the pair is point-symmetric: so are the centres it moves to, to the mesh's asymmetry
        assert abs(x1 + y1) + abs(x2 + y2) < 1e-3 * math.hypot(x1 - 0.45, x2)


def write_pair(directory) -> object:
    path = directory / "pair.toml"
    path.write_text(
        "".join(
            f"[[core]]\ncentre = [{x}, 0.0]\nr_over_b = 0.15\naspect = 2.0\nangle_deg = 30.0\n\n"
            for x in (0.45, -0.45)
        )
    )
    return path


def test_paper_frame_refused_for_a_turning_ellipse(tmp_path) -> None:
    p = CaseParameters(core_shape="ellipse", h=0.25)
    assert p.default_frame == "core"
    assert CaseParameters(h=0.25).default_frame == "paper"
    with pytest.raises(InputError, match="frame 'paper' keeps the domain fixed"):
        run(p, RunControls(steps=1, frame="paper"), tmp_path / "out", progress=False)
    assert not (tmp_path / "out").exists()


def test_jeffery_orbit_has_its_period() -> None:
    """Eq. (13.1) integrated: with D11 = D22 the orbit advances by π in π / √(A² − B²), A the
    spin and B = (R² − 1)/(R² + 1) D12 (the closed form of the ODE dφ/dt = A + B cos 2φ)."""
    L = kepler_velocity_gradient(1.3, 0.01)
    spin, d12 = 0.5 * (L[1, 0] - L[0, 1]), 0.5 * (L[0, 1] + L[1, 0])
    B = (4.0**2 - 1) / (4.0**2 + 1) * d12
    period = math.pi / math.sqrt(spin**2 - B**2)
    (phi,) = jeffery_orbit(0.2, 4.0, L, np.array([period]))
    assert phi == pytest.approx(0.2 + math.pi, rel=1e-10)
    assert jeffery_rate(0.0, 1.0, L) == pytest.approx(spin, rel=1e-15)


@pytest.mark.mpi
@pytest.mark.slow
def test_core_frame_serial_equals_two_ranks(tmp_path) -> None:
    """3 steps of an elliptic core in the sand, core frame, on 1 and on 2 ranks: the same k and
    orientation every step (the mesh follows the core on each rank's own nodes)."""
    args = ["run", "--core-shape", "ellipse", "--core-angle", "30", "--h", "0.2", "--steps", "3"]
    logs = []
    for ranks in (0, 2):
        out = tmp_path / f"ranks{ranks}"
        done = hypoflow(*args, "--json", "--out", str(out), mpi=ranks)
        assert done.returncode == 0, done.stderr[-2000:]
        logs.append(json.loads((out / "steps.json").read_text()))
    for one, two in zip(*logs, strict=True):
        assert two["reduction_coefficient"] == pytest.approx(
            one["reduction_coefficient"], rel=1e-10
        )
        assert two["core_angle_deg"] == pytest.approx(one["core_angle_deg"], rel=1e-10)
