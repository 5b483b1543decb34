# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # Directional mass transfer: material points under the rotating load
#
# A load step moves the boundary of the elliptic cylinder along itself by $d$; the principal axes
# of strain turn with the load.  Lavrikov (2002) takes the increment field $\Delta u$ of one step
# as the steady flow and follows material points through it, one load step per step:
#
# $$ x_{n+1} = x_n + \Delta u(x_n) \qquad\text{(explicit Euler)}, $$
#
# so one loading cycle is $P/d$ steps ($P$ the perimeter) and the core, turning by $\omega$ a step,
# makes $k = \omega P / (2\pi d)$ revolutions a cycle.  A point that steps into the core turns
# with it; one that steps out through the ellipse (Euler's chord leaves it by $O(d^2)$) is put
# back on it.  Here: case A ($a/b = 1.1$, $r/b = 0.21$) in the regularised sand
# ($\ell/b = 0.05$) and in a Newtonian liquid.

# %%
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from mpi4py import MPI

from hypoflow.fe.case import CaseParameters, solve_case
from hypoflow.output.figures import draw_trajectories
from hypoflow.studies.study import follow_points

from _output import output_path

rank = MPI.COMM_WORLD.rank
media = {
    "sand, l/b = 0.05": dict(medium="hypoplastic", l_over_b=0.05),
    "liquid": dict(medium="viscous"),
}
followed = {}
for label, medium in media.items():
    case = solve_case(CaseParameters(a_over_b=1.1, r_over_b=0.21, h=0.1, **medium))
    followed[label] = (follow_points(case, cycles=(1, 3), points=21), case.problem.geometry)
    case.problem.destroy()

# %% [markdown]
# ## The core's lag and the points' drift
#
# A rigid rotation would bring every point of the initially straight line back to the line after
# each cycle.  The angle a point has fallen behind (or gone ahead of) its start after three cycles
# is the mass transfer; the core's own angle is $3 \cdot 2\pi k$.

# %%
for label, (result, _geometry) in followed.items():
    end = result.snapshots[3]
    angles = np.degrees(np.unwrap(np.arctan2(end[:, 1], end[:, 0])))
    if rank == 0:
        k = result.summary["reduction_coefficient"]
        print(
            f"{label:>17}: k = {k:.6f}; after 3 cycles the core is "
            f"{math.degrees(result.core_angle[3]) - 3 * 360:+.2f} deg from a full turn; points at "
            f"{angles.min():+.2f} .. {angles.max():+.2f} deg; {result.counts.lost} lost, "
            f"{result.steps} steps in {result.trajectory_wall_s:.2f} s"
        )

# %% [markdown]
# ## The paths
#
# Grey: the paths; black: the line of points at the start; colours: after one and three cycles,
# with a radius of the core turned by its angle.

# %%
if rank == 0:
    fig, axes = plt.subplots(1, 2, figsize=(10.4, 4.6))
    for ax, (label, (result, geometry)) in zip(axes, followed.items(), strict=True):
        draw_trajectories(
            ax, result, geometry, f"{label}: k = {result.summary['reduction_coefficient']:.4f}"
        )
    fig.tight_layout()
    fig.savefig(output_path("mass_transfer.png"), dpi=100)
