"""Elliptic and several rigid cores (docs/model.md §13) against what is known without them:
Jeffery's law for an ellipse in the liquid, the circle as the ellipse of aspect 1, the symmetry of
a point-symmetric pair, the user's mesh of the built-in geometry, and serial = 2 ranks."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hypoflow.fe.case import CaseParameters, solve_case
from hypoflow.homogeneous.jeffery import jeffery_rate
from hypoflow.homogeneous.kepler import kepler_velocity_gradient

from helpers.cli_run import two_ranks
from helpers.mpi_cores import ELLIPSE_CASE, pair_case, summary_of, write_pair

#: the circle's gap k − k_exact at r/b = 0.025 (viscous, Kepler, a/b 1.1, h_core r/24): what the
#: elliptic core must meet (docs/verification.md "Elliptic cores: Jeffery's law")
CIRCLE_GAP = 2.4e-5


def jeffery_k(a_over_b: float, aspect: float, angle_deg: float, d: float, cycle_steps: float):
    """k of Jeffery's law (Eq. 13.1) for the Kepler loading of the ellipse a/b (b = 1)."""
    rate = jeffery_rate(math.radians(angle_deg), aspect, kepler_velocity_gradient(a_over_b, d))
    return rate * cycle_steps / (2.0 * math.pi)


def jeffery_gap(aspect: float, angle_deg: float, r_over_b: float, h: float = 0.1) -> float:
    """k − k_exact of the single centred elliptic core in the liquid, h_core = r/48 (R 4's tips,
    of radius r/16, want it: at r/24 its gap has 1e-5 of the mesh's)."""
    p = CaseParameters(
        a_over_b=1.1,
        r_over_b=r_over_b,
        medium="viscous",
        loading="kepler",
        core_shape="ellipse",
        core_aspect=aspect,
        core_angle_deg=angle_deg,
        h=h,
        h_core=r_over_b / 48,
    )
    case = solve_case(p)
    exact = jeffery_k(1.1, aspect, angle_deg, case.summary.d, case.problem.cycle_steps)
    k = case.summary.reduction_coefficient
    case.problem.destroy()
    return k - exact


# -- Jeffery's law
@pytest.mark.parametrize("angle_deg", [0.0, 45.0, 90.0, 135.0])
@pytest.mark.parametrize("aspect", [1.5, 2.0, 4.0])
def test_jeffery(aspect: float, angle_deg: float) -> None:
    # measured (h 0.1, h_core r/48): at most 1.84e-5, 0.77 of the bound (R 2, φ 0; R 1.5 1.69e-5,
    # R 4 1.28e-5 at φ 0; +1.2e-5 to +1.6e-5 at φ 90; below 1.8e-6 at 45 and 135°, where
    # cos 2φ = 0); the gap is the finite domain's, falling as (r/b)², plus 2e-6 of the bulk mesh
    assert abs(jeffery_gap(aspect, angle_deg, 0.0125)) < CIRCLE_GAP


def test_jeffery_gap_shrinks_with_the_core() -> None:
    # R 2, φ 0: −6.6e-5 at r/b 0.025, −1.8e-5 at 0.0125 (a finite domain's effect, ~ (r/b)²)
    coarse, fine = (jeffery_gap(2.0, 0.0, r) for r in (0.025, 0.0125))
    assert abs(fine) < abs(coarse) / 2


# -- the circle is the ellipse of aspect 1
@pytest.mark.parametrize("medium", ["viscous", "hypoplastic"])
def test_circle_is_the_ellipse_of_aspect_one(medium: str) -> None:
    k = {}
    for shape, aspect in (("circle", None), ("ellipse", 1.0)):
        case = solve_case(
            CaseParameters(medium=medium, core_shape=shape, core_aspect=aspect, h=0.2)
        )
        k[shape] = case.summary.reduction_coefficient
        case.problem.destroy()
    assert k["ellipse"] == pytest.approx(k["circle"], rel=1e-12, abs=0)


# -- two cores placed point-symmetrically
def _pair(path: Path, medium: str, h: float, motion: str = "auto") -> dict:
    case = solve_case(pair_case(path, medium, h, motion))
    cores = case.summary.each_core
    case.problem.destroy()
    omega = [c["omega"] for c in cores]
    shift = [np.asarray(c["translation"]) for c in cores]
    force = [np.asarray(c["force"]) for c in cores]
    return {
        # the relative asymmetries: of the rotations, and of the translations (opposite)
        "omega": abs(omega[0] - omega[1]) / abs(omega[0]),
        "shift": np.linalg.norm(shift[0] + shift[1]) / max(np.linalg.norm(shift[0]), 1e-300),
        "shift_size": min(np.linalg.norm(s) for s in shift),
        "force": max(np.linalg.norm(f) for f in force),
        "moment": max(abs(c["moment"]) for c in cores),
    }


@pytest.mark.parametrize("medium", ["viscous", "hypoplastic"])
def test_pair_is_point_symmetric(tmp_path: Path, medium: str) -> None:
    path = write_pair(tmp_path / "pair.toml")
    coarse, fine = (_pair(path, medium, h) for h in (0.1, 0.05))
    # the pair translates (off-centre cores are carried by the flow), and by opposite amounts
    assert fine["shift_size"] > 0.1 * 0.01
    # measured (omega, shift): viscous 7.6e-6, 1.5e-6 at h 0.1 -> 1.4e-7, 2.1e-7 at 0.05;
    # hypoplastic 5.5e-5, 1.0e-5 -> 6.9e-6, 1.4e-6: the mesh's asymmetry, falling with h
    for key in ("omega", "shift"):
        assert fine[key] < coarse[key] / 2, (key, coarse[key], fine[key])
        assert coarse[key] < 1e-3, (key, coarse[key])


@pytest.mark.parametrize("medium", ["viscous", "hypoplastic"])
def test_free_pair_carries_no_load(tmp_path: Path, medium: str) -> None:
    path = write_pair(tmp_path / "pair.toml")
    free = _pair(path, medium, 0.1)
    # the same pair held against translating (it only turns): the force that would move it
    held = _pair(path, medium, 0.1, motion="rotate")
    scale = held["force"]
    assert scale > 0
    # measured: the free pair's force 4e-4 (viscous) and 3.5e-4 (hypoplastic) of the held pair's,
    # its moment 1.0e-3 and 8e-4 of the held force times r; both boundary integrals, independent of
    # the equations of the rigid modes
    assert free["force"] < 2e-3 * scale
    assert free["moment"] < 2e-3 * scale * 0.15


# -- the user's mesh of the built-in geometry is the built-in
def _write_msh(path: Path, params: CaseParameters) -> Path:
    import gmsh

    from hypoflow.fe.geometry import _define

    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("builtin")
        _define(params.geometry(), gmsh)
        gmsh.write(str(path))
    finally:
        gmsh.finalize()
    return path


USER_MESH_CASES = {
    "viscous": {"medium": "viscous"},
    "hypoplastic": {"medium": "hypoplastic"},
    "ellipse viscous": {"medium": "viscous", "core_shape": "ellipse", "core_aspect": 2.0},
    "ellipse hypoplastic": {"medium": "hypoplastic", "core_shape": "ellipse", "core_aspect": 2.0},
}


def _user_mesh(tmp_path: Path, name: str, h: float) -> tuple[float, float, dict]:
    """k of the built-in case at h, and k and the translation / d of the same mesh as a file,
    with the core turning (``rotate``) and free (``rigid``, the default for a mesh)."""
    options = dict(USER_MESH_CASES[name])
    if "core_shape" in options:
        options["core_angle_deg"] = 30.0
    builtin = CaseParameters(h=h, **options)
    path = _write_msh(tmp_path / f"builtin_{h:g}.msh", builtin)
    case = solve_case(builtin)
    k, d = case.summary.reduction_coefficient, case.summary.d
    case.problem.destroy()
    user = {}
    for motion in ("rotate", "auto"):
        case = solve_case(CaseParameters(medium=builtin.medium, mesh=str(path), core_motion=motion))
        (_, shift), *_ = case.problem.rigid_increments()
        user[motion] = (case.summary.reduction_coefficient, float(np.linalg.norm(shift)) / d)
        case.problem.destroy()
    return k, user


@pytest.mark.parametrize("name", list(USER_MESH_CASES))
def test_user_mesh_of_the_builtin(tmp_path: Path, name: str) -> None:
    # h 0.1: the file's core turns about the centroid of its meshed outline, 1e-9 from the
    # ellipse's centre (at h 0.2 the elliptic core's is 1e-6 off, and k 1.7e-9 apart)
    k, user = _user_mesh(tmp_path, name, 0.1)
    assert user["rotate"][0] == pytest.approx(k, rel=1e-12, abs=0)
    assert user["rotate"][1] == 0
    # free to translate, the centred core stays put but for the mesh's asymmetry: measured
    # translation / d at h 0.2 -> 0.1 (-> 0.05): viscous circle 1.0e-6 -> 7.7e-8 (-> 2.7e-9),
    # ellipse 1.1e-5 -> 7.2e-7 (-> 3.7e-8); hypoplastic circle 7.0e-6 -> 1.2e-6, ellipse 2.4e-5
    # -> 9.7e-7; k moves by at most 2.2e-10 at h 0.1
    assert user["auto"][0] == pytest.approx(k, rel=1e-8, abs=0)
    assert user["auto"][1] < 1e-5
    _, coarse = _user_mesh(tmp_path, name, 0.2)
    assert user["auto"][1] < coarse["auto"][1] / 2, (coarse["auto"][1], user["auto"][1])


# -- serial = 2 ranks
@pytest.mark.mpi
def test_serial_equals_two_ranks(tmp_path: Path) -> None:
    path = write_pair(tmp_path / "pair.toml")
    parallel = two_ranks("mpi_cores.py", str(path))
    serial = {
        "ellipse": summary_of(ELLIPSE_CASE),
        "pair": summary_of(pair_case(path, "hypoplastic", 0.2)),
    }
    for name, s in serial.items():
        p = parallel[name]
        assert p["reduction_coefficient"] == pytest.approx(s["reduction_coefficient"], rel=1e-10)
        for pc, sc in zip(p["each_core"], s["each_core"], strict=True):
            assert pc["omega"] == pytest.approx(sc["omega"], rel=1e-10)
            assert pc["translation"] == pytest.approx(sc["translation"], rel=1e-8, abs=1e-14)
