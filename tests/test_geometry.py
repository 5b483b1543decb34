"""The geometry (docs/model.md §3): area, boundary lengths, tags, refinement towards the core, the
band of a graded mesh, bad input."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import dolfinx
import numpy as np
import pytest
import ufl

from hypoflow.fe.geometry import CORE, OUTER, EllipseWithCore, build_mesh, ellipse_perimeter
from hypoflow.support.errors import InputError


def _integral(mesh, form) -> float:
    return mesh.comm.allreduce(dolfinx.fem.assemble_scalar(dolfinx.fem.form(form)))


@pytest.mark.parametrize("order", [1, 2])
def test_area_and_boundary_lengths(order) -> None:
    g = EllipseWithCore(1.3, 0.21, h=0.1, h_core=0.025, order=order)
    mesh, _, facets = build_mesh(g)
    ds = ufl.Measure("ds", domain=mesh, subdomain_data=facets)
    one = dolfinx.fem.Constant(mesh, 1.0)
    area = _integral(mesh, one * ufl.dx(domain=mesh))
    outer = _integral(mesh, one * ds(OUTER))
    core = _integral(mesh, one * ds(CORE))
    exact_area = math.pi * (g.a * g.b - g.r**2)
    # curved (second-order) geometry is far more accurate than straight edges
    tol = 1e-6 if order == 2 else 2e-3
    assert area == pytest.approx(exact_area, rel=tol)
    assert outer == pytest.approx(ellipse_perimeter(g.a, g.b), rel=tol)
    assert core == pytest.approx(2 * math.pi * g.r, rel=tol)


def test_perimeter() -> None:
    assert ellipse_perimeter(1.0, 1.0) == pytest.approx(2 * math.pi, rel=1e-15)
    # Ramanujan's second approximation is accurate to ~1e-10 at this eccentricity
    a, b = 1.3, 1.0
    hh = ((a - b) / (a + b)) ** 2
    ramanujan = math.pi * (a + b) * (1 + 3 * hh / (10 + math.sqrt(4 - 3 * hh)))
    assert ellipse_perimeter(a, b) == pytest.approx(ramanujan, rel=1e-9)


def test_grading_towards_core() -> None:
    g = EllipseWithCore(1.1, 0.21, h=0.1, h_core=0.02, order=1)  # CellDiameter needs affine cells
    mesh, _, _ = build_mesh(g)
    x = ufl.SpatialCoordinate(mesh)
    near = ufl.conditional(ufl.lt(ufl.sqrt(x[0] ** 2 + x[1] ** 2), 0.3), 1.0, 0.0)
    cells_h = ufl.CellDiameter(mesh)
    mean_near = _integral(mesh, near * cells_h * ufl.dx) / _integral(mesh, near * ufl.dx)
    far = 1.0 - near
    mean_far = _integral(mesh, far * cells_h * ufl.dx) / _integral(mesh, far * ufl.dx)
    assert mean_near < 0.5 * mean_far


def test_band_around_core() -> None:
    """A graded mesh (docs/model.md §3 Meshes): cells of about h_band out to band_width from the
    core and about h far away; the cell count is what ``estimated_cells`` promised (to 15 %)."""
    g = EllipseWithCore(1.1, 0.21, h=0.1, h_core=0.025, h_band=0.02, band_width=0.15)
    assert g.size_at(np.array([0.21, 0.3, 0.36]) - 0.21)[:3] == pytest.approx([0.02, 0.02, 0.02])
    assert g.size_at(np.array([0.36 + g.grading - 0.21]))[0] == pytest.approx(0.1)
    mesh, _, _ = build_mesh(g)
    tdim = mesh.topology.dim
    cells = np.arange(mesh.topology.index_map(tdim).size_local, dtype=np.int32)
    sizes = mesh.h(tdim, cells)  # longest edge
    midpoints = dolfinx.mesh.compute_midpoints(mesh, tdim, cells)
    rho = np.hypot(midpoints[:, 0], midpoints[:, 1])
    in_band, far = sizes[rho < 0.21 + 0.12], sizes[rho > 0.8]
    assert np.median(in_band) < 1.5 * 0.02 < np.median(far) / 2
    count = mesh.topology.index_map(tdim).size_global
    assert count == pytest.approx(g.estimated_cells(), rel=0.15)
    plain = EllipseWithCore(1.1, 0.21, h=0.1, h_core=0.025)
    assert g.estimated_cells() > 2 * plain.estimated_cells()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (
            {"a_over_b": 1.1, "r_over_b": 0.2, "h": 0.1, "h_band": 0.2, "band_width": 0.1},
            r"h_band must be in \(0, h\]",
        ),
        (
            {"a_over_b": 1.1, "r_over_b": 0.2, "h": 0.1, "h_band": 0.01, "band_width": 0.9},
            "band_width must be in",
        ),
        ({"a_over_b": 1.1, "r_over_b": 0.2, "h": 0.1, "band_width": 0.1}, "needs h_band"),
        (
            {"a_over_b": 1.1, "r_over_b": None, "h": 0.1, "h_band": 0.01, "band_width": 0.1},
            "need a core",
        ),
        ({"a_over_b": 0.9, "r_over_b": 0.2}, "a_over_b"),
        ({"a_over_b": 1.1, "r_over_b": 1.0}, "r_over_b"),
        ({"a_over_b": 1.1, "r_over_b": 0.2, "h": -1}, "h must"),
        ({"a_over_b": 1.1, "r_over_b": 0.2, "h": 0.5}, "across the gap"),
        ({"a_over_b": 1.1, "r_over_b": 0.2, "h": 0.1, "h_core": 0.2}, "resolve the core"),
        ({"a_over_b": 1.1, "r_over_b": 0.2, "order": 3}, "order"),
    ],
)
def test_bad_geometry(kwargs, match) -> None:
    with pytest.raises(InputError, match=match):
        EllipseWithCore(**kwargs)


def test_write_meshes_script(tmp_path) -> None:
    script = Path(__file__).parents[1] / "meshes" / "write_meshes.py"
    run = subprocess.run(
        [sys.executable, str(script), "--h", "0.2", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    assert sorted(p.name for p in tmp_path.glob("*.xdmf")) == [f"case_{c}_h0.2.xdmf" for c in "ABC"]


def test_band_from_internal_length() -> None:
    """A case's band: h_band = ℓ/2 when only the width is given, the width 20 ℓ (at most 0.4 b)
    when only the size is; neither needs ℓ when both are given."""
    from hypoflow.fe.case import CaseParameters

    assert CaseParameters(h=0.05, l_over_b=0.01, band_width=0.1).band() == (0.005, 0.1)
    assert CaseParameters(h=0.05, l_over_b=0.01, h_band=0.004).band() == (0.004, pytest.approx(0.2))
    assert CaseParameters(h=0.05, l_over_b=0.05, h_band=0.02).band() == (0.02, 0.4)
    assert CaseParameters(h=0.05, l_over_b=0.0, h_band=0.02, band_width=0.1).band() == (0.02, 0.1)
    assert CaseParameters(h=0.05, l_over_b=0.05).band() == (None, 0.0)
    with pytest.raises(InputError, match="needs an internal length"):
        CaseParameters(h=0.05, l_over_b=0.0, band_width=0.1)


def test_mesh_graded_from_internal_length() -> None:
    """No mesh option and ℓ/2 below the default h_core = h/4: the band of the graded mesh from ℓ
    (docs/model.md §3 Meshes), h_core = h_band = ℓ/2, width 20 ℓ (at most 0.4 b and half the
    gap); the default ℓ/b = 0.05 (h_core = ℓ/2 already) and a given mesh option keep the mesh."""
    from hypoflow.fe.case import CaseParameters

    default = CaseParameters().geometry()
    assert (default.h, default.core_size, default.h_band) == (0.1, 0.025, None)
    assert default.band_width == 0
    assert CaseParameters(l_over_b=0.1).geometry() == default
    fine = CaseParameters(l_over_b=0.005).geometry()
    assert (fine.h, fine.core_size, fine.h_band, fine.band_width) == (0.1, 0.0025, 0.0025, 0.1)
    assert CaseParameters(l_over_b=0.01, a_over_b=1.3).geometry().band_width == pytest.approx(0.2)
    gap_capped = CaseParameters(l_over_b=0.02, r_over_b=0.7).geometry()
    assert (gap_capped.h_band, gap_capped.band_width) == (0.01, pytest.approx(0.15))
    given = CaseParameters(l_over_b=0.005, h=0.05).geometry()
    assert (given.core_size, given.h_band) == (0.0125, None)
    assert CaseParameters(l_over_b=0.0).geometry() == default
    assert CaseParameters(medium="viscous").geometry() == default


def test_mesh_from_internal_length_resolves_it() -> None:
    """The mesh graded from ℓ/b = 0.03 has cells of about ℓ/2 on the core and in the band, and
    as many cells as estimated (to 15 %)."""
    from hypoflow.fe.case import CaseParameters

    g = CaseParameters(l_over_b=0.03).geometry()
    assert (g.core_size, g.h_band, g.band_width) == (0.015, 0.015, 0.395)  # half the gap
    mesh, _, _ = build_mesh(g)
    tdim = mesh.topology.dim
    cells = np.arange(mesh.topology.index_map(tdim).size_local, dtype=np.int32)
    sizes = mesh.h(tdim, cells)  # longest edge
    rho = np.hypot(*dolfinx.mesh.compute_midpoints(mesh, tdim, cells)[:, :2].T)
    assert np.median(sizes[rho < 0.21 + 0.05]) < 1.5 * 0.015
    assert np.median(sizes[rho < 0.21 + 0.35]) < 1.5 * 0.015
    assert mesh.topology.index_map(tdim).size_global == pytest.approx(g.estimated_cells(), rel=0.15)


def test_unresolving_mesh_warns() -> None:
    """A mesh coarser than ℓ/2 on the core or in the band: one line naming the options that
    resolve it; none for a resolving mesh, the local law, the liquid and no core."""
    from hypoflow.fe.case import CaseParameters

    for resolved in (
        CaseParameters(),
        CaseParameters(l_over_b=0.005),
        CaseParameters(l_over_b=0.01, h=0.05, band_width=0.2),
        CaseParameters(h=0.2, l_over_b=0.0),
        CaseParameters(h=0.2, medium="viscous"),
        CaseParameters(h=0.2, r_over_b=None),
    ):
        assert resolved.mesh_warning() is None, resolved
    coarse = CaseParameters(h=0.2).mesh_warning()
    assert "\n" not in coarse and "on the core 0.05 > l/2 = 0.025" in coarse
    assert "--h-band 0.025 --band-width 0.395 resolves it" in coarse
    assert "no mesh option" not in coarse  # h was given
    small = CaseParameters(l_over_b=0.005, h=0.05).mesh_warning()
    assert "--h-band 0.0025 --band-width 0.1 resolves it" in small
    band = CaseParameters(l_over_b=0.005, h_band=0.01, band_width=0.1).mesh_warning()
    assert "on the core 0.01 and in the band 0.01 > l/2 = 0.0025" in band
    assert "(or no mesh option)" in band
