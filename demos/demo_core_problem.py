# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # The load step around the free core, built from hypoflow's pieces
#
# `hypoflow solve` and `hypoflow.fe.case.solve_case` assemble this problem for you.  Here it is put
# together in view, one piece at a time: the geometry and its mesh, the law about the steady
# state, the real space of the core's rotation $\omega$, the residual in UFL and PETSc SNES.
# The model is in `docs/model.md` (§2–§4 for what follows).

# %%
import math

import dolfinx
import numpy as np
import ufl
from mpi4py import MPI
from scifem import create_real_functionspace

from hypoflow.fe.case import CaseParameters, solve_case
from hypoflow.fe.geometry import CORE, OUTER, EllipseWithCore, build_mesh, outer_tangent
from hypoflow.fe.media import Hypoplastic
from hypoflow.fe.problem import QUADRATURE_DEGREE, pace
from hypoflow.fe.solver import BlockedNonlinearProblem
from hypoflow.homogeneous.steady import solve_steady_state

from _output import output_path

comm = MPI.COMM_WORLD

# %% [markdown]
# ## Geometry, state and law
#
# Case A: the ellipse $a/b = 1.1$ with a core $r/b = 0.21$, elements of $h = 0.1\,b$ refined
# towards the core.  The medium starts from the homogeneous steady state of the Kepler flow
# (§5, Eq. 14) with $\sigma_{33} = -20$ kPa.  The law is the regularised one: $\|D\|$ is
# replaced by $\lambda$ with $\lambda - \ell^2\Delta\lambda = \sqrt{\operatorname{tr}D^2 +
# \delta^2}$, $\ell = 0.05\,b$ (§7).  Stresses are in MPa.

# %%
geometry = EllipseWithCore(a_over_b=1.1, r_over_b=0.21, h=0.1)
mesh, _, facets = build_mesh(geometry, comm)
d = 0.01  # the load step: the boundary moves by d b
state = solve_steady_state(geometry.a_over_b, sigma33_mpa=-0.020).state
medium = Hypoplastic.from_state(mesh, state, delta=1e-6 * d, length=0.05 * geometry.b)

# %% [markdown]
# ## Unknowns
#
# $\Delta u = w + \omega\psi$: $w$ (P2) is $d\tau$ on the ellipse and $0$ on the core, $\psi$ is the
# rigid rotation $(-x_2, x_1)$ on the core's degrees of freedom and $0$ elsewhere, and $\omega$
# lives in a real space (one number shared by all ranks).  The medium adds its own field $\lambda$.
# The out-of-plane strain $\Delta\varepsilon_{33}$ is no unknown: the plane-stress condition
# $\Delta\sigma_{33} = \alpha + \beta\Delta\varepsilon_{33} + \gamma\lambda = 0$ gives it at every
# point, inside `medium.stress` (§2, Eqs. 2.1–2.2).

# %%
V = dolfinx.fem.functionspace(mesh, ("Lagrange", 2, (2,)))
w = dolfinx.fem.Function(V, name="w")
extras = [
    dolfinx.fem.Function(dolfinx.fem.functionspace(mesh, element), name=name)
    for name, element in medium.extra_fields(mesh)
]
R = create_real_functionspace(mesh)
omega = dolfinx.fem.Function(R, name="omega")

fdim = mesh.topology.dim - 1
outer_dofs = dolfinx.fem.locate_dofs_topological(V, fdim, facets.find(OUTER))
core_dofs = dolfinx.fem.locate_dofs_topological(V, fdim, facets.find(CORE))
g = dolfinx.fem.Function(V)
g.interpolate(lambda x: d * outer_tangent(x, geometry.a, geometry.b))  # Eq. (8)
bcs = [dolfinx.fem.dirichletbc(g, outer_dofs), dolfinx.fem.dirichletbc(np.zeros(2), core_dofs, V)]

rotation = dolfinx.fem.Function(V)
rotation.interpolate(lambda x: np.vstack([-x[1], x[0]]))
psi = dolfinx.fem.Function(V, name="psi")
dolfinx.fem.dirichletbc(rotation, core_dofs).set(psi.x.array)  # ψ: the rotation on the core only
psi.x.scatter_forward()

# %% [markdown]
# ## The residual
#
# Testing with $v + \mu\psi$ gives equilibrium, the medium's own equations, and the zero moment
# of the core (Eq. 10) as the $\mu$-row:
#
# $$ \int_\Omega \Delta\sigma : \nabla v\,dx = 0, \qquad
#    \mu\int_\Omega \Delta\sigma : \nabla\psi\,dx = 0, \qquad
#    \Delta\sigma = H(\sigma, e; D) + W\sigma - \sigma W \ \ \text{(Eq. 3)}. $$

# %%
du = w + omega * psi
v, mu = ufl.TestFunction(V), ufl.TestFunction(R)
tests = [ufl.TestFunction(f.function_space) for f in extras]
dx = ufl.Measure("dx", domain=mesh, metadata={"quadrature_degree": QUADRATURE_DEGREE})
dsigma = medium.stress(ufl.grad(du), extras)
F = [
    ufl.inner(dsigma, ufl.grad(v)) * dx,
    *[r * dx for r in medium.extra_residuals(ufl.grad(du), extras, tests)],
    ufl.inner(dsigma, ufl.grad(psi)) * mu * dx,
]

# %% [markdown]
# ## Newton by SNES
#
# The Jacobian is UFL's derivative of $F$ with respect to every block; each iteration is a MUMPS
# LU of the blocked system.  Converged when $\max|F| \le 10^{-10}\max|F_0|$ (§4).

# %%
newton = BlockedNonlinearProblem(F, [w, *extras, omega], bcs=bcs, rtol=1e-10)
report = newton.solve()
omega_step = float(omega.x.array[0])
k = omega_step * geometry.perimeter / (2 * math.pi * d)  # core revolutions per loading cycle
newton.destroy()

# %% [markdown]
# The same Newton with the iterative linear solver (§4 "Linear solvers"): GMRES preconditioned
# by one block Gauss–Seidel sweep over $(w, \lambda, \omega)$, algebraic multigrid on the
# displacement block with the rigid-body modes as its near-null space.

# %%
for f in (w, *extras, omega):
    f.x.array[:] = 0.0
newton = BlockedNonlinearProblem(
    F, [w, *extras, omega], bcs=bcs, rtol=1e-10, linear_solver="iterative"
)
iterative = newton.solve()
k_iterative = float(omega.x.array[0]) * geometry.perimeter / (2 * math.pi * d)
newton.destroy()
assert abs(k_iterative - k) < 1e-9

# %% [markdown]
# ## The same case through `solve_case`
#
# The package's `CoreProblem` uses the same bump for $\psi$, but integrates the $\mu$-equation and
# the derivatives by $\omega$ over the cells at the core alone, where $\nabla\psi \ne 0$: the same
# values, without the dense row and column the integrals over every cell give the matrix (§3).

# %%
case = solve_case(CaseParameters(a_over_b=1.1, r_over_b=0.21, h=0.1, d=d, l_over_b=0.05), comm)
k_driver = case.summary.reduction_coefficient
du_field = case.problem.increment()
case.problem.destroy()
if comm.rank == 0:
    print(f"built here: k = {k:.8f} ({report.iterations} Newton iterations): {pace(360 * (1 - k))}")
    print(
        f"iterative:  k = {k_iterative:.8f} ({iterative.iterations} Newton, "
        f"{iterative.linear_iterations} GMRES iterations)"
    )
    print(f"solve_case: k = {k_driver:.8f}; difference {abs(k - k_driver):.1e}")
assert abs(k - k_driver) < 1e-6

# %% [markdown]
# ## The increment field
#
# $|\Delta u|/d$ at the P2 nodes: the medium near the core is carried round faster than the
# loading alone would carry it.

# %%
n_owned = V.dofmap.index_map.size_local
parts = comm.gather(
    (V.tabulate_dof_coordinates()[:n_owned, :2], du_field.x.array.reshape(-1, 2)[:n_owned])
)
if comm.rank == 0:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    xy = np.concatenate([p[0] for p in parts])
    speed = np.linalg.norm(np.concatenate([p[1] for p in parts]), axis=1) / d
    fig, ax = plt.subplots(figsize=(6.4, 5.6))
    dots = ax.scatter(xy[:, 0], xy[:, 1], c=speed, s=3, cmap="viridis")
    fig.colorbar(dots, ax=ax, label=r"$|\Delta u|/d$")
    ax.set_aspect("equal")
    ax.set_title(f"case A, regularised sand: k = {k:.5f}")
    fig.savefig(output_path("core_problem.png"), dpi=100, bbox_inches="tight")
