# ---
# jupyter:
#   jupytext:
#     text_representation:
#       extension: .py
#       format_name: percent
# ---

# %% [markdown]
# # A second law: von Wolffersdorff's sand hypoplasticity
#
# hypoflow's laws share one signature (docs/model.md §10): a frozen dataclass of constants whose
# `objective_stress_rate(T, e, D, alg)` is the Jaumann stress rate, written once over an algebra
# that builds UFL forms or evaluates NumPy arrays.  The constants are data: a TOML file per sand.
# Here Karlsruhe sand (Herle & Gudehus 1999) goes through what a geotechnical user does first, an
# element test, and then into the problem of the paper, the elliptic cylinder with a free core.

# %%
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from mpi4py import MPI

from hypoflow.fe.case import CaseParameters, solve_case
from hypoflow.homogeneous.element import element_test
from hypoflow.homogeneous.steady import solve_steady_state
from hypoflow.laws import load_law
from hypoflow.laws.algebra import NUMPY

from _output import output_path

sand = load_law("vw96", "karlsruhe")
paper = load_law("khw95")  # Lavrikov's constants for the law of Kolymbas, Herle & von Wolffersdorff
root = MPI.COMM_WORLD.rank == 0

# %% [markdown]
# ## Its density bounds
#
# The void ratio of vW96 lives between the densest and the loosest state, both falling with the
# pressure by Bauer's law $e_x = e_{x0}\exp[-(-\operatorname{tr}T/h_s)^n]$ (Eq. 10.5), with the
# critical void ratio $e_c$ between them.  The KHW law has no such bounds.

# %%
for p_kpa in (20.0, 100.0, 1000.0):
    e_d, e_c, e_i = sand.limit_void_ratios(-3 * p_kpa * 1e-3, NUMPY)
    if root:
        print(f"p = {p_kpa:6.0f} kPa: e_d = {e_d:.4f}, e_c = {e_c:.4f}, e_i = {e_i:.4f}")

# %% [markdown]
# ## A drained triaxial test
#
# From an isotropic $-100$ kPa, $\varepsilon_{11}$ decreases while $\sigma_{22} = \sigma_{33}$ are
# held: the lateral stretchings are found at every evaluation by Newton on the law's complex-step
# tangent, and the path is integrated to a tolerance (docs/element_tests.md).  Dense and loose
# samples head for the same critical state, $q/p = M = 6\sin\varphi_c/(3 - \sin\varphi_c)$ and
# $e = e_c(p)$.

# %%
tests = {e0: element_test(sand, "triaxial", e0, -0.100, 1.0) for e0 in (0.60, 0.85)}
for e0, result in tests.items():
    last = result.rows[-1]
    if root:
        print(
            f"e0 = {e0}: at eps11 = {last['eps11']:.2f}, q/p = {last['q_kpa'] / last['p_kpa']:.4f} "
            f"(M = {sand.critical_stress_ratio:.4f}), e/e_c = {last['e'] / last['e_c']:.4f}"
        )

# %% [markdown]
# ## The steady state of the Kepler flow, and one load step around the core
#
# The steady state of §5 comes from the same Newton for either law.  The load step is that of
# `hypoflow solve` (regularised, $\ell/b = 0.05$, on a coarse mesh here); the summary also holds
# the misalignment of the stress with $D$ (docs/model.md §11).

# %%
for law in (paper, sand):
    state = solve_steady_state(1.1, -0.020, law=law).state
    if root:
        print(
            f"{law.law} steady state: sigma11, sigma22, sigma12 = {state.sigma11_mpa / -0.02:.4f}, "
            f"{state.sigma22_mpa / -0.02:.4f}, {state.sigma12_mpa / -0.02:.4f} sigma33, e = "
            f"{state.void_ratio:.5f}"
        )
for law in ("khw95", "vw96"):
    case = solve_case(CaseParameters(law=law, h=0.2, l_over_b=0.05))
    s = case.summary.as_json()
    case.problem.destroy()
    if root:
        print(
            f"{law}: k = {s['reduction_coefficient']:.6f} ({s['dofs']} DOFs); misalignment of the "
            f"state with D {s['alignment_deg']['state']:.2f} deg, of the increment "
            f"{s['alignment_deg']['increment']:.2f} deg"
        )

# %%
if root:
    fig, ax = plt.subplots(figsize=(6, 4))
    for e0, result in tests.items():
        ax.plot(
            -result.column("eps11"),
            result.column("q_kpa") / result.column("p_kpa"),
            label=f"e0 = {e0}",
        )
    ax.axhline(sand.critical_stress_ratio, color="k", lw=0.8, ls="--", label="M")
    ax.set_xlabel("−ε11")
    ax.set_ylabel("q / p")
    ax.legend()
    fig.savefig(output_path("second_law_triaxial.png"), dpi=100, bbox_inches="tight")
