"""A user's mesh (hypoflow.fe.user_mesh): the built-in ellipse read back from a .msh is the
ellipse, the spline of another smooth curve converges, the example with two cores, every refusal
as one line, and the same mesh on 1 and 2 ranks.

Run as a script (``mpirun -n 2 python tests/test_user_mesh.py FILE``) it prints the counts of
:func:`_counts` as JSON, for the 2-rank test."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from hypoflow.fe import geometry
from hypoflow.fe.geometry import (
    CORE,
    OUTER,
    EllipseWithCore,
    build_mesh,
    core_tag,
    ellipse_perimeter,
)
from hypoflow.fe.user_mesh import MEDIUM, UserDomain, UserMesh
from hypoflow.support.errors import InputError

EXAMPLE = Path(__file__).resolve().parents[1] / "meshes" / "stadium_two_cores.geo"


def _write_ellipse(path: Path, g: EllipseWithCore) -> Path:
    """The built-in geometry, meshed by gmsh as build_mesh meshes it, written to ``path``."""
    import gmsh

    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("ellipse")
        geometry._define(g, gmsh)
        gmsh.write(str(path))
    finally:
        gmsh.finalize()
    return path


def _counts(mesh, cells, facets) -> dict:
    """Global cells and owned facets per tag (ghosts counted once, by their owner)."""
    comm = mesh.comm
    owned = facets.indices < mesh.topology.index_map(1).size_local
    tags = {
        int(t): comm.allreduce(int(np.sum(facets.values[owned] == t)))
        for t in comm.allreduce(set(facets.values.tolist()), op=MPI.BOR)
    }
    return {
        "ranks": comm.size,
        "cells": mesh.topology.index_map(2).size_global,
        "cell_tags": sorted(comm.allreduce(set(cells.values.tolist()), op=MPI.BOR)),
        "facet_tags": {str(t): tags[t] for t in sorted(tags)},
    }


# -- (1) the built-in ellipse
def test_builtin_ellipse_is_recognised(tmp_path) -> None:
    g = EllipseWithCore(1.1, 0.21, h=0.2)
    user = UserMesh(_write_ellipse(tmp_path / "ellipse.msh", g))
    domain = user.domain()
    assert domain.ellipse is not None
    assert domain.ellipse == pytest.approx((1.1, 1.0), rel=1e-9, abs=0)
    assert domain.perimeter == ellipse_perimeter(*domain.ellipse)
    assert domain.perimeter == pytest.approx(g.perimeter, rel=1e-9)
    # the built-in loading, bit for bit
    x = np.vstack([domain.outer_nodes.T, np.zeros(len(domain.outer_nodes))])
    assert np.array_equal(domain.outer_tangent(x), geometry.outer_tangent(x, g.a, g.b))
    assert np.array_equal(domain.outer_curvature(x), geometry.outer_curvature(x, g.a, g.b))
    assert np.allclose(domain.project_outer(domain.outer_nodes), domain.outer_nodes, atol=1e-12)
    (core,) = domain.cores
    assert (core.tag, core.name) == (CORE, "core")
    assert domain.r_over_b == pytest.approx(0.21, rel=1e-5)  # the P2 circle's area
    assert core.centre == pytest.approx((0.0, 0.0), abs=1e-8)
    # the outer loop: counter-clockwise, midpoints included (an even count of nodes)
    nodes = domain.outer_nodes
    signed = 0.5 * np.sum(
        nodes[:, 0] * np.roll(nodes[:, 1], -1) - np.roll(nodes[:, 0], -1) * nodes[:, 1]
    )
    assert signed > 0 and len(nodes) % 2 == 0

    mesh, cells, facets = user.build()
    builtin = _counts(*build_mesh(g))
    counts = _counts(mesh, cells, facets)
    assert counts["cells"] == builtin["cells"]
    assert (
        counts["facet_tags"]
        == builtin["facet_tags"]
        == {
            str(OUTER): counts["facet_tags"][str(OUTER)],
            str(CORE): counts["facet_tags"][str(CORE)],
        }
    )
    assert counts["cell_tags"] == [MEDIUM]
    assert mesh.geometry.cmap.degree == 2


def test_first_order_msh_is_elevated(tmp_path) -> None:
    g = EllipseWithCore(1.1, 0.21, h=0.2, order=1)
    mesh, _, _ = UserMesh(_write_ellipse(tmp_path / "p1.msh", g)).build()
    assert mesh.geometry.cmap.degree == 2


def test_domain_is_cached_and_picklable(tmp_path) -> None:
    import pickle

    user = UserMesh(_write_ellipse(tmp_path / "ellipse.msh", EllipseWithCore(1.1, 0.21, h=0.2)))
    assert user.domain() is UserMesh(str(user.path)).domain()
    copy = pickle.loads(pickle.dumps(user.domain()))
    assert isinstance(copy, UserDomain) and copy.ellipse == user.domain().ellipse


# -- (2) the spline of a smooth curve that is not an ellipse
_CIRCLE = """
h = {h};
Point(1) = {{{cx}, {cy}, 0, h}};
Point(2) = {{{cx} + {r}, {cy}, 0, h}};
Point(3) = {{{cx}, {cy} + {r}, 0, h}};
Point(4) = {{{cx} - {r}, {cy}, 0, h}};
Point(5) = {{{cx}, {cy} - {r}, 0, h}};
Circle(1) = {{2, 1, 3}};
Circle(2) = {{3, 1, 4}};
Circle(3) = {{4, 1, 5}};
Circle(4) = {{5, 1, 2}};
Curve Loop(1) = {{1, 2, 3, 4}};
Plane Surface(1) = {{1}};
Physical Surface("medium") = {{1}};
Physical Curve("outer") = {{1 : 4}};
"""


def test_spline_converges_on_an_off_centre_circle(tmp_path) -> None:
    cx, cy, r = 0.3, -0.2, 0.8
    angle = np.linspace(0.0, 2 * np.pi, 301)[:-1] + 0.01
    on = np.vstack([cx + r * np.cos(angle), cy + r * np.sin(angle)])
    exact_tangent = np.vstack([-np.sin(angle), np.cos(angle)])
    errors = []
    for h in (0.2, 0.1, 0.05):
        path = tmp_path / f"circle_{h}.geo"
        path.write_text(_CIRCLE.format(h=h, cx=cx, cy=cy, r=r))
        domain = UserMesh(path).domain()
        assert domain.ellipse is None and domain.cores == () and domain.r_over_b is None
        inside = np.array([[cx], [cy]]) + 0.5 * (on - np.array([[cx], [cy]]))
        errors.append(
            [
                np.max(np.linalg.norm(domain.outer_tangent(on) - exact_tangent, axis=0)),
                np.max(np.abs(domain.outer_curvature(on) - 1 / r)),
                abs(domain.perimeter - 2 * np.pi * r),
                np.max(np.linalg.norm(domain.project_outer(on.T) - on.T, axis=1)),
                # far from the curve: the nearest point's tangent all the same
                np.max(np.linalg.norm(domain.outer_tangent(inside) - exact_tangent, axis=0)),
            ]
        )
    errors = np.array(errors)
    ratios = errors[:-1] / errors[1:]
    assert np.all(ratios > 3.0), ratios
    assert errors[-1, 0] < 1e-6 and errors[-1, 1] < 2e-4 and errors[-1, 2] < 1e-7


# -- (3) the example
def test_example_with_two_cores() -> None:
    domain = UserMesh(EXAMPLE).domain()
    assert domain.ellipse is None
    first, second = domain.cores
    assert (first.name, first.tag, second.name, second.tag) == ("core1", core_tag(0), "core2", 3)
    assert np.allclose(second.centre, -np.array(first.centre), atol=1e-6)
    assert first.centre == pytest.approx((0.45, 0.0), abs=1e-6)
    assert second.area == pytest.approx(first.area, rel=1e-9)
    assert first.area == pytest.approx(math.pi * 0.15 * 0.075, rel=1e-3)
    assert domain.r_over_b == pytest.approx(math.sqrt(0.15 * 0.075), rel=1e-3)
    assert domain.perimeter == pytest.approx(2 * math.pi + 1.2, rel=1e-5)  # the stadium
    # the tangent on the straight sides and at the round ends
    x = np.array([[0.0, -1.0], [0.0, 1.0], [1.3, 0.0], [-1.3, 0.0]]).T
    expected = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]]).T
    assert np.allclose(domain.outer_tangent(x), expected, atol=1e-6)
    mesh, cells, facets = UserMesh(EXAMPLE).build()
    counts = _counts(mesh, cells, facets)
    assert set(counts["facet_tags"]) == {str(OUTER), str(core_tag(0)), str(core_tag(1))}
    assert counts["facet_tags"][str(core_tag(0))] == counts["facet_tags"][str(core_tag(1))]


# -- (4) refusals
_DISC = """
Point({p}) = {{{x}, {y}, 0, {h}}};
Point({p} + 1) = {{{x} + {r}, {y}, 0, {h}}};
Point({p} + 2) = {{{x}, {y} + {r}, 0, {h}}};
Point({p} + 3) = {{{x} - {r}, {y}, 0, {h}}};
Point({p} + 4) = {{{x}, {y} - {r}, 0, {h}}};
Circle({c}) = {{{p} + 1, {p}, {p} + 2}};
Circle({c} + 1) = {{{p} + 2, {p}, {p} + 3}};
Circle({c} + 2) = {{{p} + 3, {p}, {p} + 4}};
Circle({c} + 3) = {{{p} + 4, {p}, {p} + 1}};
Curve Loop({c}) = {{{c} : {c} + 3}};
"""


def _disc(k: int, x: float, y: float, r: float, h: float = 0.1) -> str:
    """Circle ``k``: points 10k…10k+4, arcs and loop 10k…10k+3."""
    return _DISC.format(p=10 * k, c=10 * k, x=x, y=y, r=r, h=h)


_RING = _disc(1, 0, 0, 1.0) + _disc(2, 0, 0, 0.3, 0.05) + "Plane Surface(1) = {10, 20};\n"
_MEDIUM = 'Physical Surface("medium") = {1};\n'
_OUTER = 'Physical Curve("outer") = {10 : 13};\n'
_CORE = 'Physical Curve("core1") = {20 : 23};\n'
_SQUARE = """
Point(1) = {-1, -1, 0, 0.2}; Point(2) = {1, -1, 0, 0.2};
Point(3) = {1, 1, 0, 0.2}; Point(4) = {-1, 1, 0, 0.2};
Line(1) = {1, 2}; Line(2) = {2, 3}; Line(3) = {3, 4}; Line(4) = {4, 1};
Curve Loop(1) = {1 : 4}; Plane Surface(1) = {1};
Physical Surface("medium") = {1}; Physical Curve("outer") = {1 : 4};
"""

REFUSALS = {
    "good": (_RING + _MEDIUM + _OUTER + _CORE, None),
    "no outer group": (_RING + _MEDIUM + _CORE, "no 1D physical group named 'outer'"),
    "no medium": (_RING + _OUTER + _CORE, "no 2D physical group"),
    "unknown group": (
        _RING + _MEDIUM + 'Physical Curve("wall") = {10 : 13};\n' + _CORE,
        "'wall' is neither",
    ),
    "open core": (
        _RING + _MEDIUM + _OUTER + 'Physical Curve("core1") = {20};\n',
        "'core1' is not a closed loop",
    ),
    "core curve in outer": (
        _RING + _MEDIUM + 'Physical Curve("outer") = {10 : 13, 21};\n' + _CORE,
        "curve 21 is in both 'outer' and 'core1'",
    ),
    "core outside": (
        _RING
        + _disc(3, 2.0, 0.0, 0.2)
        + "Plane Surface(2) = {30};\n"
        + 'Physical Surface("medium") = {1, 2};\n'
        + _OUTER
        + _CORE
        + 'Physical Curve("core2") = {30 : 33};\n',
        "'core2' is not inside 'outer'",
    ),
    "overlapping cores": (
        _RING
        + _disc(3, 0.0, 0.0, 0.1, 0.05)
        + "Plane Surface(2) = {30};\n"
        + 'Physical Surface("medium") = {1, 2};\n'
        + _OUTER
        + _CORE
        + 'Physical Curve("core2") = {30 : 33};\n',
        "'core1' and 'core2' overlap",
    ),
    "two loops": (
        _RING + _MEDIUM + 'Physical Curve("outer") = {10 : 13, 20 : 23};\n',
        "'outer' is more than one closed loop",
    ),
    "unnamed boundary": (_RING + _MEDIUM + _OUTER, "are in no group"),
    "inner curve": (
        _disc(1, 0, 0, 1.0)
        + _disc(2, 0, 0, 0.3, 0.05)
        + "Plane Surface(1) = {10};\nCurve{20 : 23} In Surface{1};\n"
        + _MEDIUM
        + _OUTER
        + _CORE,
        "are not on the mesh's boundary",
    ),
    "corner": (_SQUARE, "'outer' has a corner at"),
    "syntax error": ("Point(1) = {0, 0, 0\n", "gmsh cannot read it"),
}


@pytest.mark.parametrize("case", sorted(REFUSALS))
def test_refusals(tmp_path, case) -> None:
    text, expected = REFUSALS[case]
    path = tmp_path / f"{case.replace(' ', '_')}.geo"
    path.write_text(text)
    if expected is None:
        domain = UserMesh(path).domain()
        assert [c.name for c in domain.cores] == ["core1"]
        return
    with pytest.raises(InputError) as refusal:
        UserMesh(path).domain()
    _assert_one_line(refusal.value, path, expected)


@pytest.mark.parametrize(
    "name, expected",
    [("absent.msh", "cannot be read"), ("mesh.stl", "not a gmsh file (accepted: .msh, .geo)")],
)
def test_refusals_of_the_file(tmp_path, name, expected) -> None:
    path = tmp_path / name
    if name.endswith(".stl"):
        path.write_text("solid nothing\nendsolid\n")
    with pytest.raises(InputError) as refusal:
        UserMesh(path).build()
    _assert_one_line(refusal.value, path, expected)


def _assert_one_line(error: InputError, path: Path, expected: str) -> None:
    message = str(error)
    assert error.parameter == "mesh"
    assert "\n" not in message and message.startswith(f"mesh file {str(path)!r}: "), message
    assert expected in message, message


# -- (5) 1 and 2 ranks
@pytest.mark.mpi
def test_two_ranks_build_the_same_mesh() -> None:
    serial = _counts(*UserMesh(EXAMPLE).build())
    done = subprocess.run(
        ["mpirun", "-n", "2", sys.executable, __file__, str(EXAMPLE)],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    parallel = json.loads(done.stdout.strip().splitlines()[-1])
    assert parallel["ranks"] == 2
    assert {**parallel, "ranks": 1} == serial


if __name__ == "__main__":
    report = _counts(*UserMesh(Path(sys.argv[1])).build())
    if MPI.COMM_WORLD.rank == 0:
        print(json.dumps(report))
