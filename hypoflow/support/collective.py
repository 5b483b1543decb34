"""Work that one rank does for all, and whose failure every rank must meet.

Under ``mpirun`` an exception raised on rank 0 alone (a file it cannot write, a directory that
is in the way) leaves the other ranks waiting in the next collective call: a hang.  Whatever
only rank 0 does with files goes through :func:`on_rank0`, which broadcasts the outcome, so an
error is raised on every rank at the same line and the command ends on all of them together.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

from mpi4py import MPI

from hypoflow.support.errors import HypoflowError, InternalError

__all__ = ["on_rank0", "os_error_message"]

T = TypeVar("T")


def os_error_message(exc: OSError) -> str:
    """``cannot write results/x: Permission denied``: the path and the system's reason."""
    path = exc.filename if exc.filename is not None else ""
    other = f" -> {exc.filename2}" if exc.filename2 is not None else ""
    return f"{path}{other}: {exc.strerror or exc}"


def on_rank0(
    comm: MPI.Comm,
    work: Callable[..., T],
    *args,
    failure: Callable[[str], HypoflowError] | None = None,
    **kwargs,
) -> T:
    """``work(*args, **kwargs)`` on rank 0, its result on every rank (collective).

    A :class:`~hypoflow.support.errors.HypoflowError` raised by ``work`` is raised on every rank;
    any ``OSError`` as a ``HypoflowError`` naming the path and the reason, any other exception as an
    :class:`~hypoflow.support.errors.InternalError`.  With ``failure``, every error is instead
    raised as ``failure(message)`` (e.g. a damaged file read is bad input, a picture that cannot be
    drawn a warning)."""
    result, caught = None, None
    if comm.rank == 0:
        try:
            result = work(*args, **kwargs)
        except HypoflowError as exc:
            caught = (type(exc), str(exc), getattr(exc, "parameter", None))
        except OSError as exc:
            caught = (HypoflowError, os_error_message(exc), None)
        except Exception as exc:  # raised alone, it would leave the others waiting
            caught = (
                InternalError,
                f"internal error: {type(exc).__name__}: {exc} (please report it)",
                None,
            )
            if failure is not None:
                caught = (InternalError, f"{type(exc).__name__}: {exc}", None)
    result, caught = comm.bcast((result, caught), root=0)
    if caught is not None:
        kind, message, parameter = caught
        if failure is not None:
            raise failure(message)
        error = kind(message)
        if parameter is not None:
            error.parameter = parameter
        raise error
    return result
