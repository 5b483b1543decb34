"""Ctrl-C (SIGINT): a run stops between steps, everything else at once, and either way the command
ends as an interruption (exit 130), not as a defect.

Python raises ``KeyboardInterrupt`` wherever the signal lands; inside a SNES callback PETSc turns
it into a bare ``PETSc.Error``.  :func:`install` records that the signal came, so the command
can tell an interruption from a failure whatever form it arrives in.  During a run,
:class:`StopBetweenSteps` defers the first SIGINT to the end of the step under way, where all
ranks agree on it (one ``allreduce``: mpirun may deliver the signal to the ranks at different
moments), so the run checkpoints the step it finished and stops; a second SIGINT stops at once.
"""

from __future__ import annotations

import signal
import threading

from mpi4py import MPI

__all__ = ["StopBetweenSteps", "install", "received"]

_received = False

#: what asks a run to stop: Ctrl-C, and the SIGTERM by which mpirun passes Ctrl-C on to the ranks
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def received() -> bool:
    """Whether a SIGINT came since :func:`install`."""
    return _received


def _raise(_signum, _frame) -> None:
    global _received
    _received = True
    raise KeyboardInterrupt


def install() -> None:
    """SIGINT raises ``KeyboardInterrupt`` as usual, and is remembered (main thread only)."""
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGINT, _raise)


class StopBetweenSteps:
    """Within ``with``: the first SIGINT is a request to stop after the current step."""

    def __init__(self) -> None:
        self._requests = 0
        self._previous: dict | None = None

    def _request(self, signum, frame) -> None:
        global _received
        _received = True
        self._requests += 1
        if self._requests > 1:
            raise KeyboardInterrupt

    def __enter__(self) -> StopBetweenSteps:
        if threading.current_thread() is threading.main_thread():
            self._previous = {sig: signal.signal(sig, self._request) for sig in STOP_SIGNALS}
        return self

    def __exit__(self, *exc) -> bool:
        for sig, handler in (self._previous or {}).items():
            signal.signal(sig, handler)
        return False

    def requested(self, comm: MPI.Comm) -> bool:
        """Whether any rank was asked to stop (collective)."""
        return bool(comm.allreduce(self._requests > 0, op=MPI.LOR))
