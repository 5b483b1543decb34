"""Free space for a command's writes, checked before they are made.

A full disk met inside ADIOS2 (the VTX series, the checkpoints) cannot always be caught: the engine
of a file whose write failed throws again when it is closed, and its C++ destructor closes it, so
that the process aborts with a backtrace.  A run therefore checks, before each write, that the
free space holds twice what the same write took the last time and a reserve for what a stopped run
still writes (its step log, summary and pictures), and stops as a resumable error if not
(:class:`NoSpaceError`, exit status 2); a failure that gets through all the same is recognised
(:func:`is_no_space`) and reported the same way.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

from mpi4py import MPI

from hypoflow.support.collective import on_rank0
from hypoflow.support.errors import HypoflowError

__all__ = [
    "RESERVE_BYTES",
    "NoSpaceError",
    "SpaceGuard",
    "check_free_space",
    "free_bytes",
    "is_no_space",
    "tree_bytes",
]

#: what a run that stops still writes beside its checkpoints: the step log (CSV and JSON), two
#: figures (45 and 60 kB at 20 steps) and the summary, with room
RESERVE_BYTES = 1 << 19


class NoSpaceError(HypoflowError):
    """The device of a result directory is (about to be) full; exit status 2 (the run is
    resumable once space is freed)."""


def free_bytes(path: Path) -> int:
    """The bytes an ordinary user may still write on the device of ``path`` (or of its nearest
    existing ancestor)."""
    path = Path(path).absolute()
    while not path.exists():
        path = path.parent
    stat = os.statvfs(path)
    return stat.f_bavail * stat.f_frsize


def tree_bytes(path: Path) -> int:
    """The space the files below ``path`` take on the device (allocated blocks)."""
    total = 0
    for root, _, files in os.walk(path):
        for name in files:
            try:
                total += os.lstat(os.path.join(root, name)).st_blocks * 512
            except OSError:  # removed meanwhile
                pass
    return total


def is_no_space(exc: BaseException) -> bool:
    """Whether ``exc`` is a full device: an ``OSError`` ENOSPC or EDQUOT, or ADIOS2's exception
    (a ``RuntimeError`` whose text has the errno, e.g. ``errno = 28: No space left on device``)."""
    if isinstance(exc, OSError):
        return exc.errno in (errno.ENOSPC, errno.EDQUOT)
    text = str(exc)
    return isinstance(exc, RuntimeError) and (
        f"errno = {errno.ENOSPC}" in text or os.strerror(errno.ENOSPC) in text
    )


def _megabytes(size: float) -> str:
    return f"{size / 1e6:.3g} MB"


def check_free_space(comm: MPI.Comm, directory: Path, need: int, what: str) -> None:
    """:class:`NoSpaceError` on every rank if the device of ``directory`` has less than ``need``
    bytes free (collective)."""
    on_rank0(comm, _check, Path(directory), need, what)


def _check(directory: Path, need: int, what: str) -> None:
    free = free_bytes(directory)
    if free < need:
        raise NoSpaceError(
            f"no space left on device writing {directory}: {_megabytes(free)} free, {what} needs "
            f"about {_megabytes(need)}"
        )


class SpaceGuard:
    """Before each of a sequence of like writes (a checkpoint, a frame of a series): free space
    for twice the last one and :data:`RESERVE_BYTES` (collective)."""

    def __init__(self, comm: MPI.Comm, what: str, first: int = 0) -> None:
        self.comm, self.what = comm, what
        self.last = first  # bytes the last write took (rank 0); ``first``: an estimate

    def before(self, directory: Path) -> None:
        on_rank0(
            self.comm,
            _check,
            Path(directory),
            2 * self.last + RESERVE_BYTES,
            f"the next {self.what} (twice the last one's, and room for the step log of a stopped "
            "run)",
        )

    def taken(self, size: int) -> None:
        """Record what the write took (rank 0's measure counts)."""
        if self.comm.rank == 0:
            self.last = size
