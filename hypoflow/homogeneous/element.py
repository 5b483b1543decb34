"""Element tests: one homogeneous material point under mixed strain/stress control.

What a geotechnical user runs first to see a law and to calibrate a sand (docs/element_tests.md):
from an isotropic state ``σ = σ0 I`` with void ratio ``e0`` the point is loaded along a fixed
velocity-gradient direction ``L`` (3×3).  Some diagonal components of the stretching are unknown;
for each of them the stress-rate component is held at zero instead, so that the stress component
stays at its initial value (a drained triaxial test holds ``σ22 = σ33 = σ0``).  The law, either
KHW-1995 (docs/model.md §1, Eqs. (3)–(4)) or von Wolffersdorff 1996 (docs/model.md §10,
Eqs. (10.1)–(10.7)), gives the Jaumann rate, turned into the fixed-frame rate by
:func:`hypoflow.laws.incremental_stress`; the void ratio follows ``ė = (1 + e) tr D`` (Eq. 4).

At every evaluation of the right-hand side the unknown stretching components are found by Newton
on the exact tangent ``∂Ṫ/∂D`` of the law, taken by the complex step
(:func:`hypoflow.laws.numerics.complex_step_jacobian`).  The strains are accumulated ``ε = ∫ D dt``
(logarithmic strains for the coaxial tests; ``ε12 = γ/2`` in simple shear).  The integration is
adaptive (scipy's LSODA by default), its steps chosen by the tolerance ``tol`` (``rtol = tol``,
``atol = tol`` times the scale of each component); the number of steps, right-hand-side
evaluations and Newton iterations is reported.  Tension is positive and stresses are in MPa.

A cyclic test (``cycles`` ≥ 1) runs the controlled strain ``λ`` as a triangle wave about the
start, ``0 → X → −X → … → X → −X → 0`` (``X`` the amplitude), each monotonic leg integrated on
its own so that no step straddles a reversal.  With the intergranular strain of Niemunis & Herle
(1997) (:class:`hypoflow.laws.Intergranular`) the state carries ``h`` as well, and the stress
rate is the law's with its small-strain stiffness (docs/element_tests.md); the core problem does
not take it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from itertools import pairwise
from typing import TYPE_CHECKING, Any

import numpy as np

from hypoflow.support.errors import ConvergenceError, HypoflowError, InputError, check_range

# the law, the algebra (UFL) and SciPy are imported where used: the command line reads this
# module's limits for its help, and `hypoflow --help` should not load them
if TYPE_CHECKING:
    from hypoflow.laws import Intergranular, Law

__all__ = [
    "COLUMNS",
    "ElementResult",
    "H0",
    "MAX_CYCLES",
    "MAX_STRAIN",
    "METHODS",
    "MixedControl",
    "P_MAX_KPA",
    "SAMPLES_PER_CYCLE",
    "SIGMA0_KPA_RANGE",
    "TESTS",
    "STRAIN_MIN",
    "TOL_MAX",
    "TOL_MIN",
    "check_element_inputs",
    "element_test",
    "mixed_control",
    "mobilised_friction_deg",
]

#: the tests and the largest controlled strain each accepts.  Compression to a logarithmic strain
#: of 0.5 (a sample at 61 % of its height, or volume) is beyond any laboratory test and takes the
#: pressure past :data:`P_MAX_KPA` from most starts.  The critical state is an asymptote: vW96
#: approaches it with a characteristic strain of about 0.5 (Karlsruhe sand, docs/element_tests.md),
#: so drained triaxial compression (its mean stress stays bounded) goes to |ε11| = 3 and simple
#: shear to γ = 10, where q/p and e/e_c are within 1e-3 of their limits
MAX_STRAIN = {"oedometer": 0.5, "triaxial": 3.0, "isotropic": 0.5, "isochoric-shear": 10.0}
TESTS = tuple(MAX_STRAIN)

#: initial isotropic stress σ0 (kPa): from 0.1 kPa (a sand bed a few mm deep) to 100 MPa (where
#: grains crush and neither law's constants apply)
SIGMA0_KPA_RANGE = (-1e5, -0.1)

#: the mean stress (kPa) where a path stops: grains crush long before, and neither law's constants
#: (nor Bauer's compression law, calibrated to some MPa) apply there
P_MAX_KPA = 1e5

#: loosest tolerance accepted: beyond it the curves are no longer worth plotting
TOL_MAX = 1e-2
#: below this LSODA asks for more accuracy than double precision holds (scipy refuses rtol < 100 ε)
TOL_MIN = 1e-12
#: below this the first step of the integrator underflows: no laboratory strain is that small
STRAIN_MIN = 1e-8

#: the most cycles a cyclic test runs: a thousand cycles of the law's ratcheting is already far
#: beyond what either law was calibrated for, and takes minutes
MAX_CYCLES = 1000

#: rows per cycle of a cyclic test's table by default: the reversals fall on rows
SAMPLES_PER_CYCLE = 40

#: the initial intergranular strain: ``zero`` (ρ = 0: the stiffness is m_R L in every direction),
#: ``loading`` (ρ = 1 along the first leg's stretching: a long monotonic loading continued, the
#: law's own response at the start), ``isotropic`` (ρ = 1 along −I: after isotropic consolidation)
H0 = ("zero", "loading", "isotropic")

#: the columns of the table, in order (vW96 adds ``e_c``, the intergranular strain
#: ``h_norm_over_R``)
COLUMNS = (
    "eps11",
    "eps22",
    "eps33",
    "eps12",
    "eps_v",
    "sig11_kpa",
    "sig22_kpa",
    "sig33_kpa",
    "sig12_kpa",
    "e",
    "p_kpa",
    "q_kpa",
    "phi_mob_deg",
)

#: the scipy integrators accepted (scipy.integrate's classes of these names)
METHODS = ("LSODA", "RK45", "DOP853", "Radau", "BDF")

#: stress rates of the held components below this fraction of the stiffness times the rate count
#: as zero: the terms of the laws are some hundred times |σ| and cancel, so round-off is ~1e-14
NEWTON_TOL = 1e-12
NEWTON_MAX_ITERATIONS = 25

# the symmetric 3×3 tensors of the state vector, component by component
_SYM = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


@dataclass(frozen=True)
class MixedControl:
    """A loading direction: the velocity gradient ``L`` (3×3, per unit controlled strain) whose
    diagonal components ``free`` are unknown, the stress rates ``Ṫ_ii`` (i in ``free``) held at
    zero in their place.  ``measure`` names the controlled strain (``−ε11``, ``γ``, ``−ε_v``)."""

    L: np.ndarray
    free: tuple[int, ...]
    measure: str


def mixed_control(test: str) -> MixedControl:
    """The control of each test, per unit of its controlled strain ``λ`` (docs/element_tests.md):

    * ``oedometer``: ``L = −e1⊗e1``, nothing free: ``ε11 = −λ``, ``ε22 = ε33 = 0``;
    * ``triaxial``: ``L = −e1⊗e1`` with ``D22``, ``D33`` free and ``σ22``, ``σ33`` held: drained
      triaxial compression, ``ε11 = −λ``;
    * ``isotropic``: ``L = −I/3``: ``ε11 = ε22 = ε33 = −λ/3``, the volumetric strain ``ε_v = −λ``;
    * ``isochoric-shear``: ``L = e1⊗e2``: constant-volume simple shear to ``γ = λ`` (the spin
      ``W12 = γ̇/2`` enters through the Jaumann rate).
    """
    L = np.zeros((3, 3))
    if test in ("oedometer", "triaxial"):
        L[0, 0] = -1.0
        return MixedControl(L, (1, 2) if test == "triaxial" else (), "-eps11")
    if test == "isotropic":
        return MixedControl(-np.eye(3) / 3, (), "-eps_v")
    if test == "isochoric-shear":
        L[0, 1] = 1.0
        return MixedControl(L, (), "gamma")
    raise InputError(f"test must be one of {', '.join(TESTS)} (got {test!r})", "test")


def mobilised_friction_deg(sigma: np.ndarray) -> float:
    """``φ_mob = asin[(σ1 − σ3)/(σ1 + σ3)]`` from the principal stresses taken
    compressive-positive."""
    s = -np.linalg.eigvalsh(sigma)
    return math.degrees(math.asin(min(1.0, (s.max() - s.min()) / (s.max() + s.min()))))


@dataclass
class _Counters:
    evaluations: int = 0
    newton_iterations: int = 0
    newton_max_residual: float = 0.0
    failures: list[Exception] = field(default_factory=list)


@dataclass(frozen=True)
class ElementResult:
    """The table of an element test and what the integration cost."""

    test: str
    law: str
    material: str
    e0: float
    sigma0_kpa: float
    strain: float
    tol: float
    rate: float
    rows: list[dict[str, float]]
    steps: int  # accepted steps of the integrator
    evaluations: int  # right-hand-side evaluations, each with its Newton solve
    newton_iterations: int  # over all evaluations
    newton_max_residual: float  # the largest held stress rate left, relative to stiffness × rate
    method: str
    cycles: int = 0  # ≥ 1: a cyclic test, ``strain`` its amplitude
    intergranular: dict[str, float] | None = None  # the constants, when on
    h0: str | None = None  # the initial intergranular strain (:data:`H0`), when on

    def column(self, name: str) -> np.ndarray:
        return np.array([row[name] for row in self.rows])

    def summary(self) -> dict[str, Any]:
        return {
            "test": self.test,
            "law": self.law,
            "material": self.material,
            "e0": self.e0,
            "sigma0_kpa": self.sigma0_kpa,
            "strain": self.strain,
            "tol": self.tol,
            "method": self.method,
            "steps": self.steps,
            "evaluations": self.evaluations,
            "newton_iterations": self.newton_iterations,
            "newton_max_residual": self.newton_max_residual,
            **({"cycles": self.cycles} if self.cycles else {}),
            **({"intergranular": self.intergranular, "h0": self.h0} if self.intergranular else {}),
        }

    def document(self) -> dict[str, Any]:
        """The summary with the table (``--json``, ``element.json``)."""
        return {**self.summary(), "columns": list(self.rows[0]), "rows": self.rows}


def check_element_inputs(
    law: Law, test: str, e0: float, sigma0_kpa: float, strain: float, tol: float, cycles: int = 0
) -> MixedControl:
    """Every input checked before any work; :class:`InputError` naming the first that is wrong.
    With ``cycles`` ≥ 1, ``strain`` is the amplitude of a cyclic test."""
    control = mixed_control(test)
    low, high = SIGMA0_KPA_RANGE
    check_range("sigma0_kpa", sigma0_kpa, ge=low, le=high)
    if isinstance(cycles, bool) or not isinstance(cycles, int) or not 0 <= cycles <= MAX_CYCLES:
        raise InputError(
            f"cycles must be an integer in [1, {MAX_CYCLES}] (got {cycles!r})", "cycles"
        )
    name = "amplitude" if cycles else "strain"
    top = MAX_STRAIN[test]
    if not check_range(name, strain) >= STRAIN_MIN or not strain <= top:
        raise InputError(
            f"{name} must be in [{STRAIN_MIN:g}, {top:g}] for the {test} test (got {strain!r})",
            name,
        )
    check_range("tol", tol, ge=TOL_MIN, le=TOL_MAX)
    law.check_state(
        3 * sigma0_kpa * 1e-3, e0, "e0"
    )  # the law's domain, with its range in the message
    return control


def _tensor(v: np.ndarray) -> np.ndarray:
    T = np.empty((3, 3), dtype=v.dtype)
    for k, (i, j) in enumerate(_SYM):
        T[i, j] = T[j, i] = v[k]
    return T


def _components(T: np.ndarray) -> np.ndarray:
    return np.array([T[i, j] for i, j in _SYM])


def _stretching(L: np.ndarray, free: Sequence[int], x: np.ndarray) -> np.ndarray:
    D = 0.5 * (L + L.T).astype(x.dtype)
    for k, i in enumerate(free):
        D[i, i] = x[k]
    return D


def _solve_free(
    T: np.ndarray,
    e: float,
    L: np.ndarray,
    W: np.ndarray,
    control: MixedControl,
    law: Law,
    guess: np.ndarray,
    scale: float,
    counters: _Counters,
) -> np.ndarray:
    """The free stretching components making the held stress rates zero: Newton on the exact
    complex-step tangent ``∂Ṫ_ii/∂D_jj`` (i, j free) of the law."""
    from hypoflow.laws import incremental_stress
    from hypoflow.laws.algebra import NUMPY
    from hypoflow.laws.numerics import complex_step_jacobian

    free = control.free

    def held(x: np.ndarray) -> np.ndarray:
        rate = incremental_stress(T, e, _stretching(L, free, x), W, law, NUMPY)
        return np.array([rate[i, i] for i in free])

    x = guess.copy()
    history = []
    for _ in range(NEWTON_MAX_ITERATIONS + 1):
        f, jac = complex_step_jacobian(held, x)
        history.append(float(np.max(np.abs(f))) / scale)
        if history[-1] <= NEWTON_TOL:
            counters.newton_max_residual = max(counters.newton_max_residual, history[-1])
            return x
        counters.newton_iterations += 1
        step = np.linalg.solve(jac, f)
        # far from the root (the first evaluation, a state that changed sharply) a full Newton
        # step can overshoot: halve it until the residual drops, at most to 1/4096 of the step
        for _ in range(12):
            if np.max(np.abs(held(x - step))) < np.max(np.abs(f)):
                break
            step = step / 2
        x = x - step
    names = ", ".join(f"D{i + 1}{i + 1}" for i in free)
    raise ConvergenceError(
        f"mixed control: no stretching {names} makes the held stress rates zero at e = {e:.6g}, "
        f"p = {-np.trace(T) / 3 * 1e3:.6g} kPa, q = {_q(T) * 1e3:.6g} kPa (Newton, "
        f"{NEWTON_MAX_ITERATIONS} iterations, residuals relative to the stiffness "
        f"{', '.join(f'{r:.1e}' for r in history[-3:])}): the law has no response to this "
        "loading here"
    )


def _turning_points(strain: float, cycles: int) -> list[float]:
    """The controlled strain at the ends of the monotonic legs."""
    return [0.0, strain] if not cycles else [0.0, *[strain, -strain] * cycles, 0.0]


def _check_driver_inputs(
    law: Law,
    rate: float,
    samples: int | None,
    method: str,
    cycles: int,
    intergranular: Intergranular | None,
    h0: str,
) -> int:
    """The inputs of :func:`element_test` beyond :func:`check_element_inputs`; the number of rows
    of the table (``samples``, or its default)."""
    check_range("rate", rate, gt=0.0)
    if samples is None:
        samples = SAMPLES_PER_CYCLE * cycles + 1 if cycles else 101
    check_range("samples", samples, ge=2)
    if method not in METHODS:
        raise InputError(f"method must be one of {', '.join(METHODS)} (got {method!r})", "method")
    if intergranular is not None and intergranular.law != law:
        raise InputError(
            f"intergranular: the intergranular strain is on {intergranular.law.law} "
            f"({intergranular.law.material}), not on the test's law {law.law} ({law.material})",
            "intergranular",
        )
    if h0 not in H0:
        raise InputError(f"h0 must be one of {', '.join(H0)} (got {h0!r})", "h0")
    if intergranular is None and h0 != "zero":
        raise InputError(
            f"h0 = {h0!r} is an initial intergranular strain: it needs the intergranular strain on",
            "h0",
        )
    return samples


#: one accepted step of the integrator: its interval of time and its dense output
_Piece = tuple[float, float, Callable[[float], np.ndarray]]


class _MixedControlDriver:
    """The integration of one element test: the state vector ``y`` = (σ, e, ε[, h]) along the
    monotonic legs of the controlled strain (:func:`_turning_points`), the rate of ``y`` at one
    evaluation (the free stretching by Newton, the law's stress rate, Eq. 4's void ratio rate),
    and the stops (the integrator's failure, the law's domain, :data:`P_MAX_KPA`)."""

    def __init__(
        self,
        law: Law,
        control: MixedControl,
        intergranular: Intergranular | None,
        strain: float,
        rate: float,
        cycles: int,
    ) -> None:
        self.law, self.control, self.igs = law, control, intergranular
        self.strain, self.rate, self.cycles = strain, rate, cycles
        self.counters = _Counters()
        self.points = _turning_points(strain, cycles)
        # the last solution, per unit of the leg's L
        self.guess: np.ndarray = np.zeros(len(control.free))
        self.pieces: list[_Piece] = []
        self.steps = 0
        self._leg: tuple[np.ndarray, np.ndarray, float] | None = None  # L, W, speed

    # -- the state
    def initial_state(self, e0: float, sigma0_mpa: float, h0: str) -> tuple[np.ndarray, np.ndarray]:
        """``y`` at ``σ = σ0 I``, ``e0``, no strain (and ``h`` from ``h0``), and the scale of
        each component for the absolute tolerance (stresses: |σ0|, e: 1, strains: the final
        strain or the amplitude, h: R)."""
        T0 = sigma0_mpa * np.eye(3)
        y0 = np.concatenate([_components(T0), [e0], np.zeros(6)])
        scales = np.concatenate([np.full(6, abs(sigma0_mpa)), [1.0], np.full(6, self.strain)])
        if self.igs is None:
            return y0, scales
        h_start = self._initial_intergranular_strain(self.igs, T0, e0, h0)
        y0 = np.concatenate([y0, _components(h_start)])
        return y0, np.concatenate([scales, np.full(6, self.igs.R)])

    def _initial_intergranular_strain(
        self, igs: Intergranular, T0: np.ndarray, e0: float, h0: str
    ) -> np.ndarray:
        """``h`` at the start (:data:`H0`)."""
        if h0 == "zero":
            return np.zeros((3, 3))
        if h0 == "isotropic":
            return igs.mobilised(-np.eye(3))
        # the first leg's stretching under the law itself, which is the response at ρ = 1 along
        # it: the start is consistent
        L = self.control.L * self.rate
        return igs.mobilised(self._stretching(T0, e0, self.law, L, 0.5 * (L - L.T), self.rate))

    # -- one evaluation
    def _stiffness(self, T: np.ndarray, e: float) -> float:
        # with the intergranular strain the terms are up to m_R times the law's, and so is
        # round-off; abs: a scale, whatever the law's sign conventions make of its modulus
        m_R = 1.0 if self.igs is None else self.igs.m_R
        return abs(self.law.stiffness_mpa(float(np.trace(T)), e)) * m_R

    def _stretching(
        self, T: np.ndarray, e: float, at: Any, L: np.ndarray, W: np.ndarray, speed: float
    ) -> np.ndarray:
        """D of the leg: ``L``'s symmetric part with the free components that hold their stress
        rates at zero, Newton from the last solution."""
        x = self.guess * speed
        free = self.control.free
        if free:
            scale = self._stiffness(T, e) * abs(speed)
            x = _solve_free(T, e, L, W, self.control, at, x, scale, self.counters)
            self.guess = x / speed
        return _stretching(L, free, x)

    def _rate(self, y: np.ndarray) -> np.ndarray:
        """ẏ of the current leg: the stress rate of the law (Eq. 3 or Eqs. 10.1–10.7, with the
        intergranular strain's stiffness when on), ė = (1 + e) tr D (Eq. 4), D, and ḣ."""
        from hypoflow.laws import incremental_stress, void_ratio_rate
        from hypoflow.laws.algebra import NUMPY

        assert self._leg is not None, "a rate is evaluated inside a leg only"
        L, W, speed = self._leg
        T, e = _tensor(y[:6]), float(y[6])
        if not (np.all(np.isfinite(y)) and np.trace(T) < 0):
            raise InputError(
                f"stress trace must be < 0 (compressive; got {np.trace(T) * 1e3:g} kPa)", "sigma"
            )
        h = _tensor(y[13:]) if self.igs is not None else None
        at = self.law if self.igs is None else self.igs.at(h)
        D = self._stretching(T, e, at, L, W, speed)
        dT = incremental_stress(T, e, D, W, at, NUMPY)
        parts: list[Any] = [_components(dT), [void_ratio_rate(e, D, NUMPY)], _components(D)]
        if self.igs is not None:
            parts.append(_components(self.igs.intergranular_strain_increment(h, D, W, NUMPY)))
        dy = np.concatenate(parts)
        if not np.all(np.isfinite(dy)):
            raise ConvergenceError(
                f"the law's stress rate is not finite at e = {e:.6g}, "
                f"tr σ = {np.trace(T) * 1e3:.6g} kPa"
            )
        return dy

    def rhs(self, _t: float, y: np.ndarray) -> np.ndarray:
        """The integrator's right-hand side.  An exception raised inside LSODA's Fortran callback
        is printed by f2py and lost: it is kept, a harmless rate returned, and the integration
        stopped after the step (as :mod:`hypoflow.homogeneous.steady` does)."""
        self.counters.evaluations += 1
        if self.counters.failures:
            return np.zeros_like(y)
        try:
            return self._rate(y)
        except Exception as exc:  # any: re-raised after the step, outside the Fortran frame
            self.counters.failures.append(exc)
            return np.zeros_like(y)

    # -- the legs
    def integrate(self, y0: np.ndarray, method: str, rtol: float, atol: np.ndarray) -> None:
        """Every leg, each from the end of the last, its steps' dense outputs in :attr:`pieces`."""
        import scipy.integrate

        y, t_start = y0, 0.0
        legs = pairwise(self.points)
        with np.errstate(all="ignore"):  # a trial state outside the domain is caught as a failure
            for leg, (a, b) in enumerate(legs):
                speed = math.copysign(self.rate, b - a)
                L = self.control.L * speed
                self._leg = (L, 0.5 * (L - L.T), speed)
                t_end = t_start + abs(b - a) / self.rate
                solver = getattr(scipy.integrate, method)(
                    self.rhs, t_start, y, t_end, rtol=rtol, atol=atol
                )
                self._run_leg(leg, t_start, solver)
                y, t_start = solver.y, t_end

    def _run_leg(self, leg: int, t_start: float, solver: Any) -> None:
        """The steps of one leg, each checked (:meth:`_check_step`)."""
        while solver.status == "running":
            message = solver.step()
            reached = solver.t_old if solver.t_old is not None else t_start
            if self.counters.failures:
                raise _left_domain(self.counters.failures[0], *self.where(leg, reached), self.law)
            if solver.status == "failed":
                raise ConvergenceError(
                    f"element test: the integrator stopped at {self.where(leg, reached)[0]}: "
                    f"{message}"
                )
            self.steps += 1
            self._check_step(leg, solver)
            self.pieces.append((solver.t_old, solver.t, solver.dense_output()))

    # -- the stops
    def _check_step(self, leg: int, solver: Any) -> None:
        """The state after an accepted step is in the law's domain and below :data:`P_MAX_KPA`."""
        trace = float(solver.y[0] + solver.y[1] + solver.y[2])
        try:
            self.law.check_state(trace, float(solver.y[6]))
        except InputError as exc:
            raise _left_domain(exc, *self.where(leg, solver.t), self.law) from None
        if -trace / 3 * 1e3 > P_MAX_KPA:
            text, name = self.where(leg, solver.t)
            raise InputError(
                f"the mean stress passes {P_MAX_KPA:g} kPa at {text} (grains crush there; "
                f"neither law applies): ask a smaller {name}",
                name,
            )

    def where(self, leg: int, t: float) -> tuple[str, str]:
        """The controlled strain at time ``t`` of leg ``leg``, and the parameter to name."""
        points, rate, strain, cycles = self.points, self.rate, self.strain, self.cycles
        a, b = points[leg], points[leg + 1]
        start = sum(abs(q - p) for p, q in pairwise(points[: leg + 1]))
        value = a + math.copysign(1.0, b - a) * (t * rate - start)
        measure = self.control.measure
        if not cycles:
            return f"{measure} = {value:.4g} of the {strain:g} asked", "strain"
        cycle = min(cycles, int(t * rate / (4 * strain)) + 1)
        return (
            f"{measure} = {value:.4g} in cycle {cycle} of {cycles} (amplitude {strain:g})",
            "amplitude",
        )

    # -- the table
    def rows(self, y0: np.ndarray, samples: int) -> list[dict[str, float]]:
        """``samples`` rows evenly spaced along the path of the controlled strain, from the
        steps' dense outputs."""
        path = sum(abs(b - a) for a, b in pairwise(self.points))
        rows = []
        piece = 0
        for value in np.linspace(0.0, path, samples):
            t = value / self.rate
            while piece < len(self.pieces) - 1 and t > self.pieces[piece][1]:
                piece += 1
            y = y0 if value == 0 else self.pieces[piece][2](t)
            rows.append(_row(y, self.law, self.igs))
        return rows


def element_test(
    law: Law,
    test: str,
    e0: float,
    sigma0_mpa: float,
    strain: float,
    tol: float = 1e-6,
    rate: float = 1.0,
    samples: int | None = None,
    method: str = "LSODA",
    *,
    cycles: int = 0,
    intergranular: Intergranular | None = None,
    h0: str = "zero",
) -> ElementResult:
    """Integrate the element test ``test`` from ``σ = σ0 I``, void ratio ``e0``, to the
    controlled strain ``strain`` (:func:`mixed_control`), or with ``cycles`` ≥ 1 through that many
    cycles of amplitude ``strain`` about the start (``λ: 0 → strain → −strain → … → 0``).

    ``intergranular`` (on ``law``) adds the intergranular strain ``h``, starting from ``h0``
    (:data:`H0`).  ``rate`` scales the loading speed (``L`` per unit time): the laws are rate
    independent, so the table does not depend on it.  The table has ``samples`` rows (default
    101, or :data:`SAMPLES_PER_CYCLE` per cycle and one) evenly spaced along the path of the
    controlled strain, from the integrator's dense output.  Raises :class:`InputError` (naming the
    strain reached) if the state leaves the law's domain (:meth:`~hypoflow.laws.Law.check_state`),
    and :class:`ConvergenceError` if Newton or the integrator fails.
    """
    control = check_element_inputs(law, test, e0, sigma0_mpa * 1e3, strain, tol, cycles)
    samples = _check_driver_inputs(law, rate, samples, method, cycles, intergranular, h0)
    driver = _MixedControlDriver(law, control, intergranular, strain, rate, cycles)
    y0, scales = driver.initial_state(e0, sigma0_mpa, h0)
    driver.integrate(y0, method, rtol=tol, atol=tol * scales)
    counters = driver.counters
    return ElementResult(
        test=test,
        law=law.law,
        material=law.material,
        e0=float(e0),
        sigma0_kpa=float(sigma0_mpa * 1e3),
        strain=float(strain),
        tol=float(tol),
        rate=float(rate),
        rows=driver.rows(y0, samples),
        steps=driver.steps,
        evaluations=counters.evaluations,
        newton_iterations=counters.newton_iterations,
        newton_max_residual=counters.newton_max_residual,
        method=method,
        cycles=cycles,
        intergranular=intergranular.constants() if intergranular is not None else None,
        h0=h0 if intergranular is not None else None,
    )


def _left_domain(exc: Exception, where: str, parameter: str, law: Law) -> Exception:
    """The error that ends a path: where it ended, and the law's own reason.  Anything but a
    numerical failure (a defect) is passed on as it is, to be reported as such."""
    reason = str(exc).replace("void_ratio", "the void ratio")
    if isinstance(exc, InputError):
        return InputError(
            f"the state leaves the domain of {law.law} ({law.material}) at {where}: {reason}",
            parameter,
        )
    if isinstance(exc, HypoflowError):
        return type(exc)(f"element test stopped at {where}: {reason}")
    if isinstance(exc, (ArithmeticError, ValueError, np.linalg.LinAlgError)):
        return ConvergenceError(f"element test stopped at {where}: {type(exc).__name__}: {reason}")
    return exc


def _q(sigma: np.ndarray) -> float:
    """``q = √(3/2) ‖σ*‖``."""
    return math.sqrt(1.5) * float(np.linalg.norm(sigma - np.trace(sigma) / 3 * np.eye(3)))


def _row(y: np.ndarray, law: Law, igs: Intergranular | None) -> dict[str, float]:
    sigma, e, eps = _tensor(y[:6]), float(y[6]), _tensor(y[7:])
    trace = float(np.trace(sigma))
    row = {
        "eps11": eps[0, 0],
        "eps22": eps[1, 1],
        "eps33": eps[2, 2],
        "eps12": eps[0, 1],
        "eps_v": float(np.trace(eps)),
        "sig11_kpa": sigma[0, 0] * 1e3,
        "sig22_kpa": sigma[1, 1] * 1e3,
        "sig33_kpa": sigma[2, 2] * 1e3,
        "sig12_kpa": sigma[0, 1] * 1e3,
        "e": e,
        "p_kpa": -trace / 3 * 1e3,
        "q_kpa": _q(sigma) * 1e3,
        "phi_mob_deg": mobilised_friction_deg(sigma),
    }
    e_c = law.critical_void_ratio(trace)
    if e_c is not None:
        row["e_c"] = float(e_c)
    if igs is not None:
        h = _tensor(y[13:])
        row["h_norm_over_R"] = math.sqrt(float(np.trace(h @ h))) / igs.R
    return {k: float(v) for k, v in row.items()}
