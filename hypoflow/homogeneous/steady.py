"""The homogeneous steady state of the medium under the Kepler flow (docs/model.md §5, Eq. 14).

Under the homogeneous flow of the ellipse the stress and void ratio evolve by ``Ṫ = H(T, e; D) + W T
− T W`` and ``ė = (1 + e) tr D`` with ``σ33`` held fixed, so that ``D33`` follows from the
plane-stress condition ``Ṫ33 = 0`` (the same condition as in the boundary-value problem,
docs/model.md §2).  The steady state is the fixed point: ``Ṫ = 0`` and ``ė = 0``; ``ė = 0`` needs
``tr D = D33 = 0``, which leaves four equations ``Ṫ11 = Ṫ22 = Ṫ12 = Ṫ33 = 0`` for ``σ11, σ22, σ12,
e``.  The law is rate independent, so the state depends on a/b, not on the speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from hypoflow.homogeneous.kepler import kepler_velocity_gradient
from hypoflow.homogeneous.plane import (
    HomogeneousState,
    condensed_tangent,
    ellipticity_min_det,
    plane_stress_d33,
    stress_increment,
    stress_tensor,
)
from hypoflow.laws import Law, default_law
from hypoflow.laws.algebra import NUMPY
from hypoflow.laws.numerics import complex_step_jacobian
from hypoflow.support import interrupt
from hypoflow.support.errors import ConvergenceError, InputError, check_finite, check_range

__all__ = [
    "FlowHistory",
    "SteadyState",
    "homogeneous_flow",
    "kepler_direction",
    "paper_initial_state",
    "solve_steady_state",
    "steady_residual",
]

#: Eq. (14) as printed for a/b = 1.1: ratios to σ33 = −20 kPa, and the void ratio.
PAPER_STATE_RATIOS = {"sigma11": 1.25, "sigma22": 1.19, "sigma12": 0.7, "void_ratio": 0.83711}


def paper_initial_state(sigma33_mpa: float = -0.020) -> HomogeneousState:
    """The paper's initial state (14), literally (rounded figures, for a/b = 1.1)."""
    r = PAPER_STATE_RATIOS
    return HomogeneousState(
        r["sigma11"] * sigma33_mpa,
        r["sigma22"] * sigma33_mpa,
        r["sigma12"] * sigma33_mpa,
        sigma33_mpa,
        r["void_ratio"],
    )


def kepler_direction(a_over_b: float) -> np.ndarray:
    """The Kepler velocity gradient scaled to a unit in-plane strain rate, ``‖D‖ = 1``.

    Only the direction matters (rate independence); a/b must exceed 1, for a/b = 1 the flow is a
    rigid rotation (``D = 0``) and every in-plane isotropic stress is steady.
    """
    check_range("a_over_b", a_over_b, gt=1.0)
    L = kepler_velocity_gradient(a_over_b)
    return L / (math.sqrt(2.0) * abs(0.5 * (L[0, 1] + L[1, 0])))


def _unknowns(state: HomogeneousState) -> np.ndarray:
    return np.array([state.sigma11_mpa, state.sigma22_mpa, state.sigma12_mpa, state.void_ratio])


def _state(x: np.ndarray, sigma33_mpa: float) -> HomogeneousState:
    return HomogeneousState(float(x[0]), float(x[1]), float(x[2]), sigma33_mpa, float(x[3]))


def _steady_equations(x: np.ndarray, sigma33_mpa: float, L: np.ndarray, law: Law) -> np.ndarray:
    """``(Ṫ11, Ṫ22, Ṫ12, Ṫ33) / |σ33|`` at ``D33 = 0`` for the unknowns ``x = (σ11, σ22, σ12,
    e)``."""
    sigma = stress_tensor(x[0], x[1], x[2], sigma33_mpa, NUMPY)
    rate = stress_increment(sigma, x[3], L, 0.0, law, NUMPY)
    return np.array([rate[0, 0], rate[1, 1], rate[0, 1], rate[2, 2]]) / abs(sigma33_mpa)


def steady_residual(state: HomogeneousState, a_over_b: float, law: Law | None = None) -> float:
    """``max |Ṫ_ij| / |σ33|`` at ``D33 = 0`` per unit ``‖D‖``: zero at the steady state."""
    law = law or default_law()
    x = _unknowns(state)
    return float(
        np.max(np.abs(_steady_equations(x, state.sigma33_mpa, kepler_direction(a_over_b), law)))
    )


@dataclass(frozen=True)
class FlowHistory:
    """States along the homogeneous plane-stress flow, against accumulated strain ``∫‖D‖ dt``."""

    strain: np.ndarray  # (n,)
    states: list[HomogeneousState]
    d33: np.ndarray  # (n,) out-of-plane rate per unit ‖D_in-plane‖ (dilatancy)


def homogeneous_flow(
    initial: HomogeneousState,
    a_over_b: float,
    strain: float,
    law: Law | None = None,
    samples: int = 201,
) -> FlowHistory:
    """Integrate the homogeneous Kepler flow with ``σ33`` fixed (plane stress) from ``initial``.

    Time is measured by the accumulated in-plane strain (``‖D_in-plane‖ = 1``).  LSODA, because
    the relaxation towards the steady state is stiff.  Raises :class:`InputError` if the path
    leaves the range where the law is defined (:meth:`~hypoflow.laws.Law.check_state`).
    """
    law = law or default_law()
    check_range("strain", strain, gt=0.0)
    L = kepler_direction(a_over_b)
    s33 = initial.sigma33_mpa

    failures: list[BaseException] = []

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        # an exception raised inside LSODA's Fortran callback is printed by f2py and lost:
        # keep it, let the integration coast to its end, and raise it afterwards; Ctrl-C too
        # (the KeyboardInterrupt of hypoflow.support.interrupt), lest f2py print it and go on
        if failures:
            return np.zeros(4)
        try:
            interrupt.phase("steady-state")
            state = _state(y, s33)
            d33 = plane_stress_d33(state, L, law)
            rate = stress_increment(state.tensor(), state.void_ratio, L, d33, law, NUMPY)
        except (Exception, KeyboardInterrupt) as exc:  # re-raised below, outside the Fortran frame
            failures.append(exc)
            return np.zeros(4)
        return np.array([rate[0, 0], rate[1, 1], rate[0, 1], (1 + y[3]) * d33])

    _check_law_defined(initial, law)
    sol = solve_ivp(
        rhs,
        (0.0, strain),
        _unknowns(initial),
        method="LSODA",
        rtol=1e-10,
        atol=1e-12 * abs(s33),
        dense_output=True,
    )
    if failures:
        raise failures[0]
    if not sol.success:
        raise ConvergenceError(f"homogeneous flow integration failed: {sol.message}")
    t = np.linspace(0.0, strain, samples)
    states = [_state(sol.sol(ti), s33) for ti in t]
    for st in states:
        _check_law_defined(st, law)
    d33 = np.array([plane_stress_d33(st, L, law) for st in states])
    return FlowHistory(strain=t, states=states, d33=d33)


def _check_law_defined(state: HomogeneousState, law: Law) -> None:
    """:class:`InputError` where the law is not defined (e.g. KHW: ``tr(σ + S) ≥ 0``; vW96: e
    outside (e_d, e_i))."""
    law.check_state(state.sigma11_mpa + state.sigma22_mpa + state.sigma33_mpa, state.void_ratio)


@dataclass(frozen=True)
class SteadyState:
    """The homogeneous steady state and what was measured about it."""

    state: HomogeneousState
    a_over_b: float
    residual: float  # max |Ṫ_ij| / |σ33| per unit ‖D‖
    newton_iterations: int
    ellipticity_min_det: float  # min_n det A(n) / σ33², spin and plane-stress condensation included
    ellipticity_normal_deg: float  # angle of the minimising n from x1

    def as_dict(self) -> dict[str, float | int]:
        s = self.state
        return {
            "sigma11_kpa": s.sigma11_mpa * 1e3,
            "sigma22_kpa": s.sigma22_mpa * 1e3,
            "sigma12_kpa": s.sigma12_mpa * 1e3,
            "sigma33_kpa": s.sigma33_mpa * 1e3,
            "void_ratio": s.void_ratio,
            "a_over_b": self.a_over_b,
            "residual": self.residual,
            "newton_iterations": self.newton_iterations,
            "ellipticity_min_det": self.ellipticity_min_det,
            "ellipticity_normal_deg": self.ellipticity_normal_deg,
        }


#: Below this a/b the Kepler flow is nearly a rigid rotation: its spin is (a/b + b/a)/(a/b − b/a)
#: ≈ 1/(a/b − 1) times its strain rate, so the flow that brings Newton near the state turns the
#: stress through ~160 revolutions per unit strain at 1.001 (1 s) and ten times more at 1.0001,
#: where Newton's Jacobian is also numerically singular.
STEADY_MIN_A_OVER_B = 1.001


def check_steady_a_over_b(a_over_b: float) -> float:
    """``a_over_b`` if the steady state can be computed for it, else :class:`InputError`."""
    x = check_finite("a_over_b", a_over_b)
    if not x >= STEADY_MIN_A_OVER_B:
        raise InputError(
            f"a_over_b must be in [{STEADY_MIN_A_OVER_B:g}, inf) for the steady state: closer to 1 "
            f"the Kepler flow is nearly a rigid rotation (got {a_over_b!r})",
            "a_over_b",
        )
    return x


#: The out-of-plane stresses (kPa) the steady state is computed for, checked to converge in 1–4
#: Newton iterations over the whole range; far beyond it the law's power laws overflow.
SIGMA33_KPA_RANGE = (-1e5, -0.01)


#: a residual above this is no round-off floor (the floor is about 1e-13, solve_steady_state)
STALLED_RESIDUAL = 1e-8


def check_sigma33_kpa(sigma33_kpa: float) -> float:
    """``sigma33_kpa`` if it is within :data:`SIGMA33_KPA_RANGE`, else :class:`InputError`."""
    low, high = SIGMA33_KPA_RANGE
    return check_range("sigma33_kpa", sigma33_kpa, ge=low, le=high)


def solve_steady_state(
    a_over_b: float,
    sigma33_mpa: float,
    law: Law | None = None,
    initial: HomogeneousState | None = None,
    tol: float = 1e-12,
    max_iter: int = 30,
) -> SteadyState:
    """Newton on the four steady equations (docs/model.md §5), Jacobian by complex step of the law.

    Without ``initial`` the start is the end of the homogeneous flow from an isotropic state (``σ =
    σ33 I``, the law's reference void ratio: 0.7 for KHW, e_c(p) for vW96) over a strain of 1, which
    the flow drives close to the fixed point. Converged when ``max |Ṫ_ij| / |σ33| < tol`` per unit
    ``‖D‖``, or when the Newton update is at round-off (the terms of Eq. 3 are some hundred times
    ``|σ33|`` and cancel, so the residual floor is about 1e-13).  Where it cannot be solved (no
    convergence, a singular Newton matrix, an overflow, a path that leaves the law's domain, a
    state that is not finite), :class:`InputError` names the material.
    """
    law = law or default_law()
    check_steady_a_over_b(a_over_b)
    s33 = check_range("sigma33_mpa", sigma33_mpa, lt=0.0)
    # every computation starts here: a law whose constants admit no steady state (a singular
    # Newton matrix, an overflow, a path leaving the law's domain) is the material's fault, and
    # is said so in one line before any work
    try:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            steady = _steady_state(a_over_b, s33, law, initial, tol, max_iter)
    except (np.linalg.LinAlgError, ArithmeticError, InputError) as exc:
        raise _no_steady_state(law, a_over_b, s33, exc) from None
    measured = (*steady.state.tensor().ravel(), steady.state.void_ratio, steady.residual)
    if not all(math.isfinite(v) for v in (*measured, steady.ellipticity_min_det)):
        raise _no_steady_state(law, a_over_b, s33, ArithmeticError("the state is not finite"))
    return steady


def _no_steady_state(law: Law, a_over_b: float, s33: float, exc: Exception) -> InputError:
    """The one-line refusal of a material whose steady state (docs/model.md §5) does not exist."""
    if isinstance(exc, np.linalg.LinAlgError):
        what = "the Newton matrix of the steady equations is singular"
    elif isinstance(exc, OverflowError):
        what = "the law overflows"
    else:
        what = (str(exc).splitlines() or [type(exc).__name__])[0] or type(exc).__name__
    return InputError(
        f"material {law.material!r} ({law.law}) has no homogeneous steady state under the Kepler "
        f"loading at a/b = {a_over_b:g}, sigma33 = {s33 * 1e3:g} kPa: {what}",
        "material",
    )


def _steady_state(
    a_over_b: float,
    s33: float,
    law: Law,
    initial: HomogeneousState | None,
    tol: float,
    max_iter: int,
) -> SteadyState:
    """:func:`solve_steady_state` on checked arguments."""
    if initial is None:
        isotropic = HomogeneousState(s33, s33, 0.0, s33, law.reference_void_ratio(3 * s33))
        initial = homogeneous_flow(isotropic, a_over_b, 1.0, law, samples=2).states[-1]
    L = kepler_direction(a_over_b)
    x = _unknowns(initial)

    def equations(y: np.ndarray) -> np.ndarray:
        return _steady_equations(y, s33, L, law)

    # Steps are measured relative to |σ33| for the stresses and to 1 for e.
    step_scale = np.array([abs(s33), abs(s33), abs(s33), 1.0])
    history = []
    for iteration in range(max_iter + 1):
        f, jac = complex_step_jacobian(equations, x)
        history.append(float(np.max(np.abs(f))))
        if history[-1] < tol:
            break
        if iteration == max_iter:
            raise ConvergenceError(
                f"steady state: Newton did not converge in {max_iter} iterations "
                f"(residual history {', '.join(f'{r:.2e}' for r in history)})"
            )
        dx = np.linalg.solve(jac, f)
        x = x - dx
        step_scale[3] = abs(x[3])  # e relative to itself: a sand's e may be far below 1
        if (
            np.max(np.abs(dx) / step_scale) < 1e-14
        ):  # at round-off: the residual cannot drop further
            history.append(float(np.max(np.abs(equations(x)))))
            if history[-1] > STALLED_RESIDUAL:
                raise ConvergenceError(
                    f"steady state: Newton stalled at a residual of {history[-1]:.2e} (residual "
                    f"history {', '.join(f'{r:.2e}' for r in history)})"
                )
            break
    state = _state(x, s33)
    _check_law_defined(state, law)
    C = condensed_tangent(state, L, law)
    det, normal = ellipticity_min_det(C)
    return SteadyState(
        state=state,
        a_over_b=float(a_over_b),
        residual=history[-1],
        newton_iterations=iteration,
        ellipticity_min_det=det / s33**2,
        ellipticity_normal_deg=math.degrees(normal),
    )
