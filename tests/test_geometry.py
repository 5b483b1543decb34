"""The geometry (docs/model.md §3): area, boundary lengths, tags, refinement towards the core, bad input."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import dolfinx
import pytest
import ufl

from hypoflow.errors import InputError
from hypoflow.geometry import CORE, OUTER, EllipseWithCore, build_mesh, ellipse_perimeter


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


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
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
    run = subprocess.run([sys.executable, str(script), "--h", "0.2", "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert sorted(p.name for p in tmp_path.glob("*.xdmf")) == [f"case_{c}_h0.2.xdmf" for c in "ABC"]
