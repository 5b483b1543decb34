# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # A free rigid core in sand under complex loading: one load step
#
# The cylinder $x_1^2/a^2 + x_2^2/b^2 \le 1$ holds a rigid disc of radius $r$ at its centre.  The
# outer boundary is moved tangentially by $d$ per load step (Eq. 8 of Lavrikov 2002),
#
# $$ \Delta u = d\,\tau, \qquad \tau \propto (-a^2 x_2,\ b^2 x_1), $$
#
# and the core turns rigidly, $\Delta u = \omega(-x_2, x_1)$, by an unknown $\omega$ that makes the
# moment of the tractions on it vanish (Eq. 10).  Writing $\Delta u = w + \omega\psi$, with $\psi$
# equal to the rigid rotation on the core and zero outside, and testing with $v + \mu\psi$:
#
# $$ \int_\Omega \Delta\sigma(\nabla\Delta u) : \nabla v\,dx = 0, \quad
#    \mu \int_\Omega \Delta\sigma(\nabla\Delta u) : \nabla\psi\,dx = 0 , $$
#
# the last being $M = \oint_{\text{core}} x \times \Delta\sigma n\,ds = 0$.  $\Delta\sigma$ is the
# hypoplastic increment $H(\sigma, e; D) + W\sigma - \sigma W$ about the homogeneous steady state.
# The out-of-plane strain $\Delta\varepsilon_{33}$ in $D$ is no unknown: at every point the
# plane-stress condition
#
# $$ \Delta\sigma_{33} = \alpha + \beta\,\Delta\varepsilon_{33} + \gamma\,\|D\| = 0 $$
#
# gives it in closed form from $\nabla\Delta u$ and the state (docs/model.md §2, Eqs. 2.1–2.2), so
# the residuals are those of $\Delta u$ and $\omega$ alone (and of $\lambda$ for the nonlocal
# medium below).  For comparison, a Newtonian liquid $\sigma = -pI + 2\eta D$ with
# $\operatorname{div}\Delta u = 0$ in the same geometry.  $\omega$ lives in a real (one-number,
# global) function space; Newton is PETSc SNES.

# %%
from mpi4py import MPI

from hypoflow.fe.case import CaseParameters, solve_case
from hypoflow.fe.problem import pace
from hypoflow.output.case_files import plot_increment

from _output import output_path

rank = MPI.COMM_WORLD.rank
media = {
    "viscous": dict(medium="viscous"),
    "hypoplastic": dict(medium="hypoplastic", l_over_b=0.0),
    "nonlocal l/b=0.05": dict(medium="hypoplastic", l_over_b=0.05),
}
results = {}
for label, medium in media.items():
    case = solve_case(CaseParameters(a_over_b=1.1, r_over_b=0.21, h=0.1, h_core=0.025, **medium))
    results[label] = case.summary.as_json()
    plot_increment(case, output_path(f"core_{label.split()[0]}_du.png"))
    case.problem.destroy()  # collective: every rank frees the solvers here

# %% [markdown]
# ## The core's rotation
#
# One loading cycle, a revolution of a boundary point, takes $P/d$ steps ($P$ the perimeter), so
# the core turns $\omega P / d$ per cycle and the reduction coefficient is
# $k = \omega P / (2\pi d)$; $k < 1$ means the core lags behind the loading, $k > 1$ that it leads.

# %%
if rank == 0:
    for medium, s in results.items():
        print(
            f"{medium:>18}: k = {s['reduction_coefficient']:.6f}, {pace(s['lag_deg_per_cycle'])}, "
            f"{s['newton_iterations']} Newton iterations, {s['dofs']} DOFs on {s['ranks']} rank(s)"
        )

# %% [markdown]
# ## Is the step well posed?
#
# The local law at the steady state is not strongly elliptic (see the steady-state demo).  In the
# solved step hypoflow measures, per cell, $\min_n \det A(n)$ of the plane-stress-condensed tangent:
# where it is $\le 0$, shear bands can form, and $k$ then depends on the mesh. The nonlocal medium
# replaces $\|D\|$ by $\lambda$ with $\lambda - \ell^2\Delta\lambda = \|D\|$: waves much shorter
# than $\ell$ see only the linear and spin terms, which are elliptic, and its $k$ converges under
# refinement (README). The steadiness $\max|\Delta\tilde\sigma / \tilde d|$ (docs/model.md §4) says
# how far the step is from leaving the state unchanged; the paper reports 0.07.

# %%
if rank == 0:
    s = results["hypoplastic"]
    print(
        f"local law: ellipticity lost in {100 * s['ellipticity_lost_fraction']:.1f} % of the area; "
        f"steadiness max {s['steadiness_max']:.3g}, median {s['steadiness_median']:.3g}"
    )
