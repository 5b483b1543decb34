"""What the wall layer of the core does in a run: the stretching and the stress next to the core.

    ./in-env python3 benchmarks/wall_layer.py [--law vw96] [--steps 100] [--d 0.005] [--r 0.213]

Runs case A (ℓ/b = 0.05, from the law's steady state) for N steps and prints, at points of the
circle r next to the core (r_core = 0.21), the polar components of the last step's stretching
(per d/b) and of the state's stress (kPa) and its void ratio, averaged over the quadrature
points of the cell that holds the point: where the layer is stretched and sheared, and where it
is compressed (docs/results.md, "Through the loading cycles with vW96").
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import dolfinx
import numpy as np
import ufl

from hypoflow.evolution.driver import RunControls
from hypoflow.fe.case import CaseParameters
from hypoflow.homogeneous.plane import kinematics
from hypoflow.laws.algebra import UFL
from hypoflow.studies.run import run


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--law", default="vw96")
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--d", type=float, default=0.005)
    parser.add_argument("--r", type=float, default=0.213)
    parser.add_argument("--angles", type=float, nargs="+", default=[-80, -45, 0, 45, 100, 135, 180])
    args = parser.parse_args()
    p = CaseParameters(law=args.law, l_over_b=0.05, d=args.d)
    with tempfile.TemporaryDirectory() as tmp:
        result = run(
            p,
            RunControls(steps=args.steps, checkpoint_every=args.steps, series_every=args.steps),
            Path(tmp) / "run",
            progress=False,
        )
    driver = result.driver
    problem, medium = driver.problem, driver.problem.medium
    D, _ = kinematics(problem.grad_du, medium.d33(problem.grad_du, problem.extras), UFL)
    sigma = medium.sigma
    fields = ufl.as_vector(
        [D[0, 0], D[1, 1], D[0, 1], D[2, 2], sigma[0, 0], sigma[1, 1], sigma[0, 1], medium.e]
    )
    expression = dolfinx.fem.Expression(fields, driver.state.points)
    mesh = problem.mesh
    tree = dolfinx.geometry.bb_tree(mesh, mesh.topology.dim)
    print(
        f"{args.law}, {result.summary['steps']} steps of d = {args.d:g}: k = "
        f"{result.summary['reduction_coefficient']:.6f}"
    )
    for angle in args.angles:
        c, s = np.cos(np.radians(angle)), np.sin(np.radians(angle))
        x = np.array([[args.r * c, args.r * s, 0.0]])
        cell = dolfinx.geometry.compute_colliding_cells(
            mesh, dolfinx.geometry.compute_collisions_points(tree, x), x
        ).links(0)[0]
        v = expression.eval(mesh, np.array([cell], dtype=np.int32)).reshape(-1, 8).mean(axis=0)
        R = np.array([[c, -s], [s, c]])
        D_polar = R.T @ np.array([[v[0], v[2]], [v[2], v[1]]]) @ R / p.d
        sigma_polar = R.T @ np.array([[v[4], v[6]], [v[6], v[5]]]) @ R * 1e3
        print(
            f"  {angle:6.0f}°: D_rr {D_polar[0, 0]:+.3f} D_tt {D_polar[1, 1]:+.3f} D_rt "
            f"{D_polar[0, 1]:+.3f} D33 {v[3] / p.d:+.3f} tr D {(v[0] + v[1] + v[3]) / p.d:+.3f} "
            f"(per d/b) | sigma_rr {sigma_polar[0, 0]:.1f} sigma_tt {sigma_polar[1, 1]:.1f} "
            f"sigma_rt {sigma_polar[0, 1]:.1f} kPa | e {v[7]:.3f}"
        )
    driver.destroy()


if __name__ == "__main__":
    main()
