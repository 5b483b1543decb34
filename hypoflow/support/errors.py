"""Errors that reach the user as one line: which parameter, what range is accepted, what was
given."""

from __future__ import annotations

import math

__all__ = [
    "HypoflowError",
    "InputError",
    "ConvergenceError",
    "InadmissibleStateError",
    "InternalError",
    "Interrupted",
    "check_choice",
    "check_finite",
    "check_range",
]


class HypoflowError(Exception):
    """An error the command line reports as one line with a non-zero exit status.

    Raised on every rank alike (input checks are made on every rank or broadcast from rank 0 by
    :func:`hypoflow.support.collective.on_rank0`; SNES reasons are collective), so that the command
    can print it once and every rank exits with the same status, none waiting for another.
    """

    exit_status = 2


class InputError(HypoflowError, ValueError):
    """A parameter outside its accepted range.  ``parameter`` names it (the Python name, which
    the command line shows as its option, ``a_over_b`` → ``--a-over-b``)."""

    def __init__(self, message: str, parameter: str | None = None) -> None:
        super().__init__(message)
        self.parameter = parameter


class InternalError(HypoflowError):
    """A defect met on one rank and passed to all (:func:`hypoflow.support.collective.on_rank0`):
    reported as such, with its own exit status, not as bad input."""

    exit_status = 3


class Interrupted(HypoflowError):
    """The user stopped the command (Ctrl-C, SIGINT); the exit status of a shell's SIGINT."""

    exit_status = 130


class ConvergenceError(HypoflowError, ArithmeticError):
    """A nonlinear solve that did not converge."""


class InadmissibleStateError(HypoflowError, ArithmeticError):
    """A state outside the law's range: tr σ ≥ 0 (tension), e ≤ 0, or no unique plane-stress root
    somewhere.  ``point`` is (x1, x2) of the place and ``path`` the last steps there (rows of
    :class:`hypoflow.evolution.state.PointHistory`), when known."""

    def __init__(
        self,
        message: str,
        point: tuple[float, float] | None = None,
        path: list[dict] | None = None,
        quantity: str | None = None,
    ) -> None:
        super().__init__(message)
        self.point, self.path, self.quantity = point, path or [], quantity


def check_finite(name: str, value: float) -> float:
    """``value`` as a float, or :class:`InputError` if it is not a finite number."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a finite number (got {value!r})", name) from None
    if not math.isfinite(x):
        raise InputError(f"{name} must be a finite number (got {value!r})", name)
    return x


def check_range(
    name: str,
    value: float,
    *,
    gt: float | None = None,
    ge: float | None = None,
    lt: float | None = None,
    le: float | None = None,
) -> float:
    """``value`` if it is finite and within the given bounds, else :class:`InputError`.

    The message names the parameter and the accepted range, e.g. ``a_over_b must be in
    [1, inf) (got 0.9)``.
    """
    x = check_finite(name, value)
    lower = f"({gt:g}" if gt is not None else f"[{ge:g}" if ge is not None else "(-inf"
    upper = f"{lt:g})" if lt is not None else f"{le:g}]" if le is not None else "inf)"
    ok = (
        (gt is None or x > gt)
        and (ge is None or x >= ge)
        and (lt is None or x < lt)
        and (le is None or x <= le)
    )
    if not ok:
        raise InputError(f"{name} must be in {lower}, {upper} (got {value!r})", name)
    return x


def check_choice(name: str, value: object, choices: tuple[str, ...]) -> str:
    """``value`` if it is one of ``choices``, else :class:`InputError` naming ``name`` and them."""
    if value not in choices:
        raise InputError(f"{name} must be one of {', '.join(choices)} (got {value!r})", name)
    return value  # type: ignore[return-value]
