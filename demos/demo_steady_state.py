# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # The homogeneous steady state of sand under the Kepler flow
#
# Before the rigid core enters, hypoflow needs the state from which every load step starts
# (docs/model.md §5, Eq. 14 of Lavrikov 2002): the stress $\sigma$ and void ratio $e$ that the
# *homogeneous* flow of the ellipse $x_1^2/a^2 + x_2^2/b^2 = 1$ leaves unchanged.
#
# The ideal (Kepler) loading moves every point along its own ellipse,
#
# $$ v = c\left(-\tfrac{a}{b}\,x_2,\ \tfrac{b}{a}\,x_1\right), \qquad
#    D = \operatorname{sym}\nabla v,\quad W = \operatorname{skew}\nabla v, $$
#
# a pure shear $D_{12} = \tfrac{c}{2}(b/a - a/b)$ whose principal axes rotate relative to the
# material at the spin $W_{12} = -\tfrac{c}{2}(a/b + b/a)$: *complex loading*.  The hypoplastic law
# (Eq. 3) gives the stress rate in the fixed frame,
#
# $$ \dot T = H(T, e; D) + W T - T W, \qquad \dot e = (1 + e)\operatorname{tr} D, $$
#
# and $\sigma_{33}$ is held at $-20$ kPa, so $D_{33}$ follows pointwise from $\dot T_{33} = 0$.
# A steady state has $\dot T = 0$ and $\dot e = 0$, hence $D_{33} = 0$: four equations
# $\dot T_{11} = \dot T_{22} = \dot T_{12} = \dot T_{33} = 0$ for $\sigma_{11}, \sigma_{22},
# \sigma_{12}, e$, solved by Newton with Jacobians taken from the one definition of the law.

# %%
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from mpi4py import MPI

from hypoflow.homogeneous.plane import HomogeneousState
from hypoflow.homogeneous.steady import (
    homogeneous_flow,
    paper_initial_state,
    solve_steady_state,
    steady_residual,
)

from _output import output_path

a_over_b = 1.1
sigma33 = -0.020  # MPa: tension positive, so compression is negative

steady = solve_steady_state(a_over_b, sigma33)
s = steady.state
print(
    f"steady state, a/b = {a_over_b}: residual {steady.residual:.1e} "
    f"after {steady.newton_iterations} Newton iterations"
)
for name in ("sigma11", "sigma22", "sigma12"):
    value = getattr(s, f"{name}_mpa")
    print(f"  {name} = {value * 1e3:8.3f} kPa = {value / sigma33:.4f} sigma33")
print(f"  e = {s.void_ratio:.5f}")

# %% [markdown]
# ## The medium forgets its history
#
# The steady state is an attractor: integrating the homogeneous flow from quite different
# admissible states — isotropic, anisotropic with the opposite shear, loose — leads to the
# same stress and void ratio.  The "time" is the accumulated in-plane strain $\int\|D\|\,dt$.

# %%
starts = {
    "isotropic, e = 0.70": HomogeneousState(sigma33, sigma33, 0.0, sigma33, 0.70),
    "anisotropic, e = 0.60": HomogeneousState(-0.030, -0.016, 0.004, sigma33, 0.60),
    "loose, e = 0.80": HomogeneousState(-0.018, -0.024, -0.010, sigma33, 0.80),
}
fig, (ax_s, ax_e) = plt.subplots(1, 2, figsize=(10, 4))
for label, start in starts.items():
    history = homogeneous_flow(start, a_over_b, strain=4.0)
    ratio12 = [st.sigma12_mpa / sigma33 for st in history.states]
    ax_s.plot(history.strain, ratio12, label=label)
    ax_e.plot(history.strain, [st.void_ratio for st in history.states], label=label)
    end = history.states[-1]
    print(f"{label:>24}: after strain 4, |e - e_steady| = {abs(end.void_ratio - s.void_ratio):.1e}")
ax_s.axhline(s.sigma12_mpa / sigma33, color="k", ls=":", label="Newton steady state")
ax_e.axhline(s.void_ratio, color="k", ls=":")
ax_s.set(xlabel="accumulated strain", ylabel=r"$\sigma_{12}/\sigma_{33}$")
ax_e.set(xlabel="accumulated strain", ylabel="void ratio e")
ax_s.legend()
fig.tight_layout()
if MPI.COMM_WORLD.rank == 0:  # the computation is serial NumPy; under mpirun one rank writes
    fig.savefig(output_path("steady_state_history.png"), dpi=120)

# %% [markdown]
# ## Against the paper, and whether the next problem is well posed
#
# Lavrikov prints, for a/b = 1.1, $\sigma_{11} = 1.25\sigma_{33}$, $\sigma_{22} = 1.19\sigma_{33}$,
# $\sigma_{12} = 0.7\sigma_{33}$, $e = 0.83711$.  The shear ratio agrees; the normal ratios
# agree as a pair but in the other order, and the void ratio does not (README.md discusses why).
# Finally the incremental tangent at the steady state, linearised about the Kepler direction
# with $\Delta\varepsilon_{33}$ condensed out: strong ellipticity needs
# $\det A(n) > 0$ for all directions $n$.

# %%
paper = paper_initial_state(sigma33)
print(
    f"paper's Eq. (14) under this law: steady residual {steady_residual(paper, a_over_b):.2f} "
    f"(ours {steady.residual:.1e})"
)
print(
    f"min_n det A(n)/sigma33^2 = {steady.ellipticity_min_det:.1f} at n = "
    f"{steady.ellipticity_normal_deg:.1f} deg from x1"
)
for ab in (1.01, 1.05, 1.1, 1.3):
    st = solve_steady_state(ab, sigma33)
    print(
        f"a/b = {ab:4.2f}: e = {st.state.void_ratio:.5f}, min det A/sigma33^2 = "
        f"{st.ellipticity_min_det:9.1f}"
    )
assert steady.residual < 1e-12
