"""Signals: SIGINT (Ctrl-C) and SIGTERM (``kill``, and mpirun passing Ctrl-C on to the ranks) end
a command as an interruption in every phase, from its start to its exit (set-up, solve, steps,
final files, rendering), with the shell's status 128 + the signal (130, 143) and one line on
stderr (README "What each writes").

One handler (:func:`install`) serves both signals for the whole command.  It remembers the signal
and raises ``KeyboardInterrupt`` where it lands, except inside :class:`Deferred`: there the first
signal is a request, honoured where it is safe to stop, a second stops at once.  A run defers to
the end of the step under way, where all ranks agree on it (:meth:`Deferred.requested`, one
``allreduce``: mpirun may deliver the signal to the ranks at different moments), so it checkpoints
the step it finished; rendering defers to its end, because VTK swallows an exception raised
inside its imports.  Code that swallows exceptions (a Fortran callback, a library's import) may
lose the ``KeyboardInterrupt``, never the signal: :func:`received` still tells, and
:func:`check` raises :class:`~hypoflow.support.errors.Interrupted` from it.

Tests reach every phase deterministically: with ``HYPOFLOW_SIGNAL_AT=PHASE:SIGNAL`` (e.g.
``final:SIGTERM``) the process sends itself SIGNAL the first time it reaches :func:`phase`
``(PHASE)``; the phases are ``setup``, ``steady-state``, ``step-N``, ``final`` and ``render``.
"""

from __future__ import annotations

import os
import signal
import threading
from typing import TYPE_CHECKING

from hypoflow.support.errors import Interrupted

if TYPE_CHECKING:
    from mpi4py import MPI

__all__ = [
    "STOP_SIGNALS",
    "Deferred",
    "StopBetweenSteps",
    "check",
    "exit_status",
    "install",
    "interrupted",
    "phase",
    "received",
    "signal_name",
]

#: what interrupts a command: Ctrl-C, and the SIGTERM of ``kill`` and of mpirun passing Ctrl-C on
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)

_signal: int | None = None  # the first signal received since install()
_count = 0  # how many were received
_deferring = 0  # depth of the Deferred blocks under way


def received() -> bool:
    """Whether a SIGINT or SIGTERM came since :func:`install`."""
    return _signal is not None


def signal_name() -> str:
    """The name of the signal received (SIGINT when none was recorded: a bare Ctrl-C)."""
    return signal.Signals(_signal or signal.SIGINT).name


def exit_status() -> int:
    """The shell's status for the signal received: 128 + its number (130, 143)."""
    return 128 + int(_signal or signal.SIGINT)


def interrupted(message: str) -> Interrupted:
    """:class:`Interrupted` by the signal received: ``"interrupted (SIGNAL) MESSAGE"``, with the
    signal's exit status."""
    exc = Interrupted(f"interrupted ({signal_name()}) {message}".rstrip())
    exc.exit_status = exit_status()
    return exc


def check(message: str = "", comm: MPI.Comm | None = None) -> None:
    """Raise :func:`interrupted` if a signal came, wherever the ``KeyboardInterrupt`` went; with
    ``comm``, on every rank if it came to any (collective)."""
    if Deferred().requested(comm):
        raise interrupted(message)


def _handle(signum: int, _frame) -> None:
    global _signal, _count
    _signal = signum if _signal is None else _signal
    _count += 1
    if _deferring and _count == 1:
        return  # a request: honoured where the Deferred block can stop
    raise KeyboardInterrupt


def install() -> None:
    """SIGINT and SIGTERM raise ``KeyboardInterrupt`` and are remembered (main thread only)."""
    if threading.current_thread() is threading.main_thread():
        for sig in STOP_SIGNALS:
            signal.signal(sig, _handle)


class Deferred:
    """Within ``with``: the first signal is a request to stop where the block can (it then calls
    :meth:`requested`), or at its end (:func:`check`, with ``check_at_exit``); a second signal
    stops at once."""

    def __init__(self, check_at_exit: bool = True) -> None:
        self.check_at_exit = check_at_exit

    def __enter__(self) -> Deferred:
        global _deferring
        _deferring += 1
        return self

    def __exit__(self, kind, *_exc) -> bool:
        global _deferring
        _deferring -= 1
        if kind is None and self.check_at_exit:
            check()
        return False

    def requested(self, comm: MPI.Comm | None = None) -> bool:
        """Whether a signal came, on any rank of ``comm`` (collective when ``comm`` is given)."""
        if comm is None:
            return received()
        from mpi4py import MPI

        return bool(comm.allreduce(received(), op=MPI.LOR))


class StopBetweenSteps(Deferred):
    """A run's steps: the first signal stops the run after the step under way, where every rank
    agrees (the run asks :meth:`requested` after each step)."""

    def __init__(self) -> None:
        super().__init__(check_at_exit=False)  # the run itself stops: not a check on one rank


_hook: list[str] | None = None  # HYPOFLOW_SIGNAL_AT, split once: [phase, signal]


def phase(name: str) -> None:
    """A named point of the command, where ``HYPOFLOW_SIGNAL_AT=NAME:SIGNAL`` sends SIGNAL to
    this process once (for tests; a no-op otherwise)."""
    global _hook
    if _hook is None:
        _hook = os.environ.get("HYPOFLOW_SIGNAL_AT", "").split(":", 1) + [""]
    if _hook[0] and _hook[0] == name:
        sig = signal.Signals[_hook[1] or "SIGINT"]
        _hook = ["", ""]  # once
        os.kill(os.getpid(), sig)
