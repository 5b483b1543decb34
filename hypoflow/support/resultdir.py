"""Where a command's results go, and what it may replace there.

Every command that writes (``solve --out``, ``run``, ``paper``, ``sweep``) writes into
``OUT.partial`` and renames it to ``OUT`` once complete, so a directory called ``OUT`` is always
a finished result.  Each result directory carries a marker file, :data:`MARKER`, naming the
command and the version that wrote it; only directories with the marker are ever removed, and
then only when the user said so:

* ``OUT`` that does not exist, or is empty: written;
* ``OUT`` holding an earlier hypoflow result: replaced with ``--overwrite`` only (a run that
  continues ``OUT`` into ``OUT`` with ``--restart OUT`` too), and only if it holds nothing but
  what hypoflow wrote there: the marker lists every file of the result, and a file someone added
  since is a refusal naming it;
* ``OUT`` holding anything else, or a file: refused, with or without ``--overwrite``;
* ``OUT.partial`` left by a failed run with checkpoints: kept; the message says ``--restart
  OUT.partial`` (continue) or ``--overwrite`` (discard); a leftover without checkpoints is
  hypoflow's own debris and is cleared;
* ``.``/``..``-style names, symbolic links, and any directory that contains the checkout, the
  working directory or the home directory: refused.
* ``OUT.partial`` is locked (flock on :data:`LOCK`) by the command writing it: another command
  into the same ``OUT`` is refused, and a complete result found under that name (its marker lists
  its contents) is kept unless ``--overwrite``.

All checks run on rank 0 before any work and their verdict is broadcast
(:func:`hypoflow.support.collective.on_rank0`), so under ``mpirun`` a refusal ends every rank at
once.
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import tempfile
from pathlib import Path

from mpi4py import MPI

from hypoflow.support.collective import on_rank0
from hypoflow.support.errors import HypoflowError, InputError
from hypoflow.support.source import checkout

__all__ = ["MARKER", "ResultDirectory", "is_result"]

MARKER = ".hypoflow-result"
LOCK = ".hypoflow-lock"  # held (flock) by the command writing OUT.partial
CHECKPOINT_MANIFEST = Path("checkpoints") / "manifest.json"


def is_result(directory: Path) -> bool:
    """Whether ``directory`` is a result directory that hypoflow wrote (it has the marker)."""
    return (Path(directory) / MARKER).is_file()


def _has_checkpoints(directory: Path) -> bool:
    """Whether ``directory`` holds a run's checkpoints a restart could use (in doubt: yes)."""
    manifest = Path(directory) / CHECKPOINT_MANIFEST
    if not manifest.is_file():
        return False
    try:
        return bool(json.loads(manifest.read_text())["checkpoints"])
    except (ValueError, KeyError, TypeError, OSError):
        return True


def _resumable(directory: Path) -> bool:
    """Whether the run in ``directory`` can go on from its checkpoints: its ``summary.json`` does
    not say ``resumable: false``, a stop of its physics (:mod:`hypoflow.studies.run`)."""
    try:
        return json.loads((Path(directory) / "summary.json").read_text()).get("resumable", True)
    except (ValueError, OSError, AttributeError):
        return True  # in doubt, as before: the checkpoints are there


def _contents(directory: Path) -> list[str]:
    """Every file and folder below ``directory``, relative, sorted (the marker itself excluded)."""
    return sorted(
        str(p.relative_to(directory))
        for p in Path(directory).rglob("*")
        if p.name not in (MARKER, LOCK)
    )


def _foreign(directory: Path) -> list[str]:
    """What is in a result ``directory`` that hypoflow did not write there (by its marker's list;
    a marker without a list, from before the list was kept, vouches for everything)."""
    try:
        written = json.loads((Path(directory) / MARKER).read_text()).get("contents")
    except (ValueError, OSError, AttributeError):
        return [MARKER]
    if written is None:
        return []
    return sorted(set(_contents(directory)) - set(written))


def _complete(directory: Path) -> bool:
    """Whether the marker says the result was complete (it lists its contents only then)."""
    try:
        return "contents" in json.loads((Path(directory) / MARKER).read_text())
    except (ValueError, OSError, TypeError):
        return True


def _lock(directory: Path) -> int:
    """An exclusive lock on ``directory`` for as long as this process writes it (the descriptor)."""
    fd = os.open(Path(directory) / LOCK, os.O_CREAT | os.O_RDWR, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        raise InputError(
            f"out: {directory} is being written by another hypoflow command; wait for it to end",
            "out",
        ) from None
    return fd


def _locked(directory: Path) -> bool:
    """Whether another process holds the lock of ``directory``."""
    path = Path(directory) / LOCK
    if not path.is_file():
        return False
    fd = os.open(path, os.O_RDWR)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return True
    finally:
        os.close(fd)  # closing also releases a lock it just took
    return False


def _partial_of(out: Path) -> Path:
    return out.with_name(out.name + ".partial")


class ResultDirectory:
    """``OUT.partial`` while a command writes, ``OUT`` when it has finished (all methods
    collective).  ``keep_partial``: an ``OUT.partial`` a restarted run continues in place."""

    def __init__(
        self,
        out: Path,
        comm: MPI.Comm,
        *,
        command: str,
        overwrite: bool = False,
        keep_partial: bool = False,
    ) -> None:
        self.given = str(out)
        self.out = Path(os.path.abspath(out))
        self.partial = _partial_of(self.out)
        self.comm, self.command, self.overwrite = comm, command, overwrite
        self.keep_partial = keep_partial
        self._lock: int | None = None  # rank 0's descriptor holding the lock of OUT.partial

    # -- the checks, before any work
    def check(self) -> None:
        """Refuse a target that is not ours to write (collective; writes nothing)."""
        on_rank0(self.comm, self._check)

    def _check(self) -> None:
        self._check_name()
        self._check_not_protected()
        self._check_out()
        if self.partial.exists() and not self.keep_partial:
            self._check_partial()
        self._check_writable()

    def _check_name(self) -> None:
        """OUT names a directory of its own, neither it nor OUT.partial a symbolic link."""
        name = Path(self.given).name
        if name in ("", ".", "..") or self.given.rstrip("/").endswith(("/.", "/..")):
            raise InputError(f"out must name a result directory, not {self.given!r}", "out")
        for path in (self.out, self.partial):
            if path.is_symlink():
                raise InputError(
                    f"out: {path} is a symbolic link; name the directory itself", "out"
                )

    def _check_not_protected(self) -> None:
        """OUT is not, and does not contain, the checkout, the working or the home directory."""
        target = self.out.resolve()
        protected = [
            p for p in (checkout(), Path.cwd().resolve(), Path.home().resolve()) if p is not None
        ]
        for p in protected:
            if target == p or target in p.parents:
                raise InputError(
                    f"out {self.given!r} would contain {p}; name a directory of its own", "out"
                )

    def _check_out(self) -> None:
        """An existing OUT is empty, or an earlier result of hypoflow's only, with --overwrite."""
        if self.out.exists() and not self.out.is_dir():
            raise InputError(f"out {self.given!r} is a file, not a directory", "out")
        if self.out.is_dir() and any(self.out.iterdir()):
            if not is_result(self.out):
                raise InputError(
                    f"out {self.given!r} exists and is not a hypoflow result; name a new or empty "
                    "directory",
                    "out",
                )
            if not self.overwrite:
                raise InputError(
                    f"out {self.given!r} holds an earlier hypoflow result; add --overwrite to "
                    "replace it",
                    "out",
                )
            foreign = _foreign(self.out)
            if foreign:
                shown = ", ".join(foreign[:3]) + (
                    f" and {len(foreign) - 3} more" if len(foreign) > 3 else ""
                )
                raise InputError(
                    f"out {self.given!r} is an earlier hypoflow result, but holds files hypoflow "
                    f"did not write ({shown}); move them away before --overwrite replaces it",
                    "out",
                )

    def _check_writable(self) -> None:
        """The nearest existing ancestor of OUT.partial is a writable directory."""
        ancestor = self.partial.parent
        while not ancestor.exists():
            ancestor = ancestor.parent
        if not ancestor.is_dir():
            raise InputError(f"out {self.given!r}: {ancestor} is a file, not a directory", "out")
        if not _can_make_directory_in(ancestor):
            raise InputError(f"out {self.given!r}: {ancestor} is not writable", "out")

    def _check_partial(self) -> None:
        partial = self.partial
        if not partial.is_dir() or not is_result(partial):
            raise InputError(f"out: {partial} exists and is not hypoflow's; move it away", "out")
        if _locked(partial):
            raise InputError(
                f"out: {partial} is being written by another hypoflow command; wait for it to end, "
                "or choose another --out",
                "out",
            )
        if _complete(partial) and not self.overwrite:
            raise InputError(
                f"out: {partial} holds a complete hypoflow result that was not renamed; move it "
                "away, or add --overwrite to discard it",
                "out",
            )
        if _has_checkpoints(partial) and not self.overwrite:
            if not _resumable(partial):
                raise InputError(
                    f"out: {partial} holds a run its physics stopped (its summary.json says "
                    "where; a --restart would stop there again): move it away, or add "
                    "--overwrite to discard it",
                    "out",
                )
            raise InputError(
                f"out: {partial} holds the checkpoints of an unfinished run: continue it with "
                f"--restart {partial}, or add --overwrite to discard it",
                "out",
            )

    # -- writing
    def open(self) -> Path:
        """Check, then make ``OUT.partial`` (empty, with the marker) or keep the one a restart
        continues; its path (collective)."""
        on_rank0(self.comm, self._open)
        return self.partial

    def _open(self) -> None:
        self._check()
        try:
            self._make()
        except OSError as exc:
            raise InputError(
                f"out {self.given!r}: cannot write {self.partial}: {exc.strerror or exc}", "out"
            ) from None

    def _make(self) -> None:
        if self.keep_partial and _locked(self.partial):
            raise InputError(
                f"out: {self.partial} is being written by another hypoflow command; wait for it to "
                "end",
                "out",
            )
        if not self.keep_partial:
            if self.partial.exists():
                shutil.rmtree(self.partial)  # hypoflow's own, checked above
            self.partial.mkdir(parents=True)
        self._lock = _lock(self.partial)
        from hypoflow import __version__

        (self.partial / MARKER).write_text(
            json.dumps({"command": self.command, "version": __version__}) + "\n"
        )

    def publish(self) -> Path:
        """``OUT.partial`` becomes ``OUT``, replacing the earlier result the checks allowed
        (collective)."""
        on_rank0(self.comm, self._publish)
        return self.out

    def _publish(self) -> None:
        marker = json.loads((self.partial / MARKER).read_text())
        marker["contents"] = _contents(self.partial)
        (self.partial / MARKER).write_text(json.dumps(marker) + "\n")
        if self.out.is_dir() and any(self.out.iterdir()):
            if not (is_result(self.out) and self.overwrite and not _foreign(self.out)):
                raise InputError(
                    f"out {self.given!r} was changed while the command ran; the results are in "
                    f"{self.partial}",
                    "out",
                )
            shutil.rmtree(self.out)
        elif self.out.is_dir():
            self.out.rmdir()
        self.partial.rename(self.out)
        (self.out / LOCK).unlink(missing_ok=True)
        self._release()

    def _release(self) -> None:
        if self._lock is not None:
            os.close(self._lock)
            self._lock = None

    def __enter__(self) -> Path:
        return self.open()

    def __exit__(self, kind, exc, traceback) -> bool:
        """Publish on success; after a failure that every rank meets (a ``HypoflowError``,
        Ctrl-C) discard the partial directory.  Any other exception may be on one rank only,
        where a collective call would hang: the command aborts the run instead."""
        if kind is None:
            self.publish()
        elif issubclass(kind, (HypoflowError, KeyboardInterrupt)):
            self.discard()
        return False

    def discard(self) -> None:
        """Remove ``OUT.partial`` after a failure, unless it holds checkpoints to restart from
        (collective; never raises: the failure being reported matters more)."""

        def remove() -> None:
            if (
                self.partial.is_dir()
                and is_result(self.partial)
                and not _has_checkpoints(self.partial)
            ):
                shutil.rmtree(self.partial, ignore_errors=True)

        try:
            on_rank0(self.comm, remove)
        except Exception:  # best effort while another error is on its way
            pass
        if self.comm.rank == 0:
            self._release()


def _can_make_directory_in(directory: Path) -> bool:
    """Whether a directory can be made in ``directory``, found by making one (a name of its own,
    removed at once): ``os.access`` answers yes to root everywhere, also in /proc or on a
    read-only mount, so that the same OUT would be refused for one user only, and for root only
    after the computation."""
    try:
        probe = tempfile.mkdtemp(prefix=".hypoflow-probe-", dir=directory)
    except OSError:
        return False
    os.rmdir(probe)
    return True
