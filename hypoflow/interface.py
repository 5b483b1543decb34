"""The interface between the medium and the rigid core (docs/model.md §9, Eqs. 9.1–9.9).

Two interfaces: ``bonded`` (the paper's Eq. 9: the wall moves with the core) and ``frictional``:
unilateral contact with Coulomb friction, angle δ, between the medium and the core turning by ω,
imposed by Nitsche's method (θ = 0 variant) and solved by the same (semismooth) Newton as the
medium.  This module holds the law once, as UFL: the contact traction of a trial traction and a
relative increment (:func:`wall_traction`), and the checks of the input (:func:`check_interface`).  :mod:`hypoflow.problem` builds the forms
with it.

Everything is measured against the *total* traction of the wall, that of the current state plus
its increment (Eq. 9.3): the friction cone bounds the traction after the step, not its increment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import ufl

from hypoflow.errors import InputError, check_range

__all__ = ["CORE_INTERFACES", "NITSCHE_GAMMA0", "NITSCHE_GAMMA0_START", "gamma0_ladder", "CoreInterface", "WallTraction", "check_interface",
           "check_wall_friction_deg", "wall_traction"]

CoreInterface = Literal["bonded", "frictional"]
CORE_INTERFACES: tuple[str, ...] = ("bonded", "frictional")

#: γ₀ of the Nitsche parameter γ = γ₀ E/h (Eq. 9.7), and the γ₀ a step's Newton starts from
#: (docs/model.md §9, measured on case A): with the wall sticking, k differs from the bonded k
#: like 1/γ₀ (at γ₀ = 100: 4e-7 at h = 0.2, 1e-8 at h = 0.05); with a slipping wall Newton from
#: zero converges at γ₀ = 10 but may cycle at 100, so each step climbs γ₀ = 10, 31.6, 100
#: (:func:`gamma0_ladder`), each stage from the one before, with a backtracking line search.
NITSCHE_GAMMA0 = 100.0
NITSCHE_GAMMA0_START = 10.0


def gamma0_ladder(target: float, start: float = NITSCHE_GAMMA0_START) -> list[float]:
    """The γ₀ of the stages of one step: from ``start`` up to ``target`` by factors of √10 (just
    ``target`` when it is not above ``start``)."""
    if target <= start:
        return [target]
    stages = max(1, math.ceil(2 * math.log10(target / start) - 1e-9))
    return [start * (target / start) ** (i / stages) for i in range(stages + 1)]


def check_wall_friction_deg(value: float) -> float:
    """δ in degrees, in the open interval (0, 90): δ = 0 (a smooth wall) transmits no moment, so
    the core's rotation would be undetermined; δ = 90 is no bound at all."""
    return check_range("wall_friction_deg", value, gt=0.0, lt=90.0)


def check_interface(core: str, wall_friction_deg: float | None, medium: str, has_core: bool) -> float | None:
    """The interface's input, checked once for the case and the problem: the friction angle (or
    None for the bonded core), or :class:`InputError` naming the parameter."""
    if core not in CORE_INTERFACES:
        raise InputError(f"core must be one of {', '.join(CORE_INTERFACES)} (got {core!r})", "core")
    if core == "bonded":
        if wall_friction_deg is not None:
            raise InputError(f"wall_friction_deg applies to the frictional core only (got {wall_friction_deg:g} "
                             "with core 'bonded'; add --core frictional)", "wall_friction_deg")
        return None
    if not has_core:
        raise InputError("core 'frictional' needs r_over_b in (0, 1) (got none)", "core")
    if medium != "hypoplastic":
        raise InputError(f"core 'frictional' is for the hypoplastic medium only (got medium {medium!r})", "core")
    if wall_friction_deg is None:
        raise InputError("wall_friction_deg is required with core 'frictional', in (0, 90) degrees",
                         "wall_friction_deg")
    return check_wall_friction_deg(wall_friction_deg)


@dataclass(frozen=True)
class WallTraction:
    """The contact traction on the medium at the wall (UFL), Eqs. (9.4)–(9.6), and its parts."""

    vector: Any  # T = T_n n + T_τ τ
    normal: Any  # T_n = min(P_n, 0)
    tangential: Any  # T_τ, |T_τ| ≤ tan δ (−T_n)
    trial_normal: Any  # P_n
    trial_tangential: Any  # P_τ
    bound: Any  # tan δ (−T_n)

    def open(self) -> Any:
        """1 where the wall carries no normal traction (P_n ≥ 0: open or opening), else 0."""
        return ufl.conditional(ufl.ge(self.trial_normal, 0.0), 1.0, 0.0)

    def slipping(self) -> Any:
        """1 where the wall is closed and the tangential traction is at the bound, else 0."""
        return ufl.conditional(ufl.And(ufl.lt(self.trial_normal, 0.0), ufl.gt(abs(self.trial_tangential), self.bound)),
                               1.0, 0.0)


def wall_traction(t: Any, jump: Any, gap: Any, n: Any, gamma: Any, friction: Any) -> WallTraction:
    """The contact traction of Eqs. (9.4)–(9.6).

    ``t`` is the medium's total traction ``(σ⁰ + Δσ) n`` (Eq. 9.3), ``jump`` the relative
    increment ``[Δu] = Δu − ω x⊥`` (Eq. 9.2), ``gap`` the opening of the wall at the start of the
    step (≥ 0), ``n`` the unit normal out of the medium (into the core), ``gamma`` the Nitsche
    parameter, ``friction`` the coefficient tan δ.  In the plane the tangential part is a scalar
    along ``τ = (−n2, n1)``, and its projection onto the friction disc is a clip.
    """
    tau = ufl.as_vector([-n[1], n[0]])
    trial_normal = ufl.dot(t, n) - gamma * (ufl.dot(jump, n) - gap)
    trial_tangential = ufl.dot(t, tau) - gamma * ufl.dot(jump, tau)
    normal = ufl.min_value(trial_normal, 0.0)
    bound = friction * (-normal)
    tangential = ufl.max_value(-bound, ufl.min_value(trial_tangential, bound))
    return WallTraction(normal * n + tangential * tau, normal, tangential, trial_normal, trial_tangential, bound)
