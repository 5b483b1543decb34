"""Checkpoints of a run (adios4dolfinx): the mesh once, then the state every K steps.

A checkpoint directory holds::

    mesh.bp              the mesh and its facet tags, with the partition it was computed on
    step_000010/         one per checkpoint: state.bp (functions at time = step), log.json
                         (the step log up to that step) and solver.json (where the next step's
                         Newton starts: :class:`~hypoflow.evolution.driver.NewtonStart`)
    manifest.json        the run's parameters, the completed checkpoints (newest last) and the
                         size and CRC-32 of every file of mesh.bp and of each step directory

A step directory is written as ``step_…partial`` and renamed when complete, and the manifest is
rewritten (atomically) only after that, so the newest checkpoint it lists is always whole.  The
run keeps its :data:`KEEP_CHECKPOINTS` newest checkpoints; older ones are removed after the
manifest that no longer lists them is written.

Every run computes on the mesh *read back* from ``mesh.bp`` (with its stored partition when the
number of ranks is the same), so a restarted run continues on the identical distributed mesh,
same numbering, and reproduces the uninterrupted run bit for bit.  On another number of ranks
adios4dolfinx repartitions and redistributes the functions (equal to round-off).

Damage is an error, not a hang.  :meth:`CheckpointStore.open` checks the manifest's schema, and
(``verify=True``) rank 0 checks the files of ``mesh.bp`` and of the checkpoint to restart from
against the recorded sizes and checksums *before any collective read*, and broadcasts its
verdict: every rank raises the same one-line :class:`~hypoflow.support.errors.InputError` together,
naming the damaged file and the newest earlier checkpoint that is intact (``--restart-step``).
A damaged ``mesh.bp`` makes every checkpoint unusable.  Checkpoints written before the records
existed (manifests without ``files``) are unverifiable: they are read as they are, once their
directory, ``state.bp`` (with its ``md.idx``, ``md.0``, ``data.0``) and ``log.json`` are
found (a truncated file of such a checkpoint cannot be told, and may still stall ADIOS2).

The records are written by rank 0 after every rank has written the files (a barrier).  CRC-32
(zlib, in 1 MiB chunks) finds truncated and overwritten bytes, not deliberate edits; at h = 0.1
recording or checking a checkpoint (0.9 MB) or the mesh (0.13 MB) takes about 1 ms (SHA-256:
as fast at this size, 1.2 GB/s against 2.2 GB/s for CRC-32 on large files).
"""

from __future__ import annotations

import json
import os
import shutil
import zlib
from pathlib import Path
from typing import Any

import adios4dolfinx
import dolfinx
from mpi4py import MPI

from hypoflow.support.collective import on_rank0
from hypoflow.support.diskspace import NoSpaceError, SpaceGuard, is_no_space
from hypoflow.support.errors import InputError

__all__ = ["KEEP_CHECKPOINTS", "CheckpointStore", "file_damage", "file_records", "find_checkpoints"]

#: a run keeps its newest checkpoints only: each holds the step log up to its step, so keeping
#: all of a long run's would grow as the square of its steps (some 2 GB for 15 cycles at d = 0.005)
KEEP_CHECKPOINTS = 10

MANIFEST = "manifest.json"
MESH = "mesh.bp"
SOLVER = "solver.json"
FACETS = "facets"
_CHUNK = 1 << 20
_BP4_FILES = ("md.idx", "md.0", "data.0")


def find_checkpoints(directory: Path) -> Path:
    """The checkpoint directory of a run's output ``directory`` (or ``directory`` itself)."""
    directory = Path(directory)
    for candidate in (directory / "checkpoints", directory):
        if (candidate / MANIFEST).is_file():
            return candidate
    raise InputError(
        f"restart: no checkpoint in {directory} (expected {directory}/checkpoints/{MANIFEST})"
    )


def _write_json(path: Path, data: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    os.replace(tmp, path)


def _crc32(path: Path) -> int:
    crc = 0
    with open(path, "rb") as f:
        while chunk := f.read(_CHUNK):
            crc = zlib.crc32(chunk, crc)
    return crc


def file_records(directory: Path) -> dict[str, list[int]]:
    """``{relative path: [size in bytes, CRC-32]}`` of every file under ``directory``."""
    directory = Path(directory)
    return {
        path.relative_to(directory).as_posix(): [path.stat().st_size, _crc32(path)]
        for path in sorted(directory.rglob("*"))
        if path.is_file()
    }


def file_damage(
    directory: Path, records: dict[str, list[int]] | None, prefix: str = ""
) -> str | None:
    """What is wrong with the files of ``directory`` against ``records`` (None: intact)."""
    if not directory.is_dir():
        return f"{directory.name} does not exist"
    if records is None:  # unverifiable: only what every BP4 file has must be there
        missing = [
            name
            for name in _BP4_FILES
            if directory.suffix == ".bp" and not (directory / name).is_file()
        ]
        return f"{prefix}{missing[0]} is missing" if missing else None
    for name, (size, crc) in records.items():
        path = directory / name
        if not path.is_file():
            return f"{prefix}{name} is missing"
        actual = path.stat().st_size
        if actual != size:
            return f"{prefix}{name} has {actual} bytes, {size} recorded"
        if _crc32(path) != crc:
            return f"{prefix}{name} differs from its recorded checksum"
    return None


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _schema_problem(manifest: Any) -> str | None:
    """What makes ``manifest`` unusable as one (None: it is well formed)."""
    if not isinstance(manifest, dict):
        return f"not a JSON object (got {type(manifest).__name__})"
    for key in ("parameters", "ranks", "checkpoints"):
        if key not in manifest:
            return f"no key {key!r}"
    parameters = manifest["parameters"]
    if (
        not isinstance(parameters, dict)
        or not isinstance(parameters.get("case"), dict)
        or not isinstance(parameters.get("frame"), str)
    ):
        return "'parameters' must be an object with 'case' (an object) and 'frame' (a string)"
    if not _is_int(manifest["ranks"]) or manifest["ranks"] < 1:
        return f"'ranks' must be an integer >= 1 (got {manifest['ranks']!r})"
    steps = manifest["checkpoints"]
    if not isinstance(steps, list) or not all(_is_int(s) and s >= 0 for s in steps):
        return f"'checkpoints' must be a list of step numbers >= 0 (got {steps!r})"
    if steps != sorted(set(steps)):
        return f"'checkpoints' must be increasing (got {steps})"
    files = manifest.get("files", {})
    if not isinstance(files, dict) or not all(
        isinstance(records, dict)
        and all(
            isinstance(r, list) and len(r) == 2 and all(_is_int(x) for x in r)
            for r in records.values()
        )
        for records in files.values()
    ):
        return "'files' must map directories to {file: [size, crc32]}"
    return None


class CheckpointStore:
    """The checkpoint directory of one run (all methods collective)."""

    def __init__(self, directory: Path, comm: MPI.Comm) -> None:
        self.directory, self.comm = Path(directory), comm
        self.manifest: dict = {}
        # free space before each checkpoint for twice the last (support.diskspace)
        self.space = SpaceGuard(comm, "checkpoint")

    # -- creation and opening
    @classmethod
    def create(
        cls,
        directory: Path,
        comm: MPI.Comm,
        mesh: dolfinx.mesh.Mesh,
        facet_tags: dolfinx.mesh.MeshTags,
        parameters: dict,
    ) -> CheckpointStore:
        store = cls(directory, comm)
        on_rank0(comm, store.directory.mkdir, parents=True, exist_ok=True)
        adios4dolfinx.write_mesh(store.directory / MESH, mesh, store_partition_info=True)
        adios4dolfinx.write_meshtags(store.directory / MESH, mesh, facet_tags, meshtag_name=FACETS)
        comm.barrier()
        store.manifest = {
            "parameters": parameters,
            "ranks": comm.size,
            "checkpoints": [],
            "files": {MESH: store._records(store.directory / MESH)},
        }
        store._save_manifest()
        return store

    @classmethod
    def open(
        cls, directory: Path, comm: MPI.Comm, step: int | None = None, verify: bool = True
    ) -> CheckpointStore:
        """The store at ``directory``, positioned at checkpoint ``step`` (default: the newest):
        ``last_step`` is that step, and the manifest's later checkpoints are forgotten (a run
        continued from here writes them anew).  The manifest is always checked; with ``verify``
        also the files of ``mesh.bp`` and of that checkpoint, before anything is read."""
        store = cls(directory, comm)
        # an unreadable file system entry too is the same error on every rank
        store.manifest = on_rank0(comm, store._load_manifest, step, verify, failure=InputError)
        return store

    def _load_manifest(self, step: int | None, verify: bool) -> dict:
        """Rank 0: the checked manifest, positioned at ``step``."""
        path = self.directory / MANIFEST
        where = str(self.directory)
        try:
            manifest = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"restart: cannot read {path} ({exc.__class__.__name__})") from None
        except json.JSONDecodeError as exc:
            raise InputError(
                f"restart: {path} is damaged (not JSON: {exc.msg} at line {exc.lineno} "
                f"column {exc.colno})"
            ) from None
        problem = _schema_problem(manifest)
        if problem is not None:
            raise InputError(f"restart: {path} is damaged ({problem})")
        steps = manifest["checkpoints"]
        if not steps:
            raise InputError(f"restart: {where} has no complete checkpoint")
        if step is None:
            step = steps[-1]
        elif step not in steps:
            raise InputError(
                f"restart: no checkpoint of step {step} in {where} "
                f"(its checkpoints: {', '.join(map(str, steps))})"
            )
        if verify:
            files = manifest.get("files", {})
            damage = file_damage(self.directory / MESH, files.get(MESH), prefix=f"{MESH}/")
            if damage is not None:
                raise InputError(
                    f"restart: the mesh of the checkpoints in {where} is damaged ({damage}); "
                    "no checkpoint is usable: start the run anew"
                )
            damage = self._step_damage(manifest, step)
            if damage is not None:
                usable = next(
                    (
                        s
                        for s in reversed(steps)
                        if s < step and self._step_damage(manifest, s) is None
                    ),
                    None,
                )
                advice = (
                    f"step {usable} is intact: restart from it with --restart-step {usable}"
                    if usable is not None
                    else "no earlier checkpoint is intact: start the run anew"
                )
                raise InputError(
                    f"restart: checkpoint step {step} in {where} is damaged ({damage}); {advice}"
                )
        manifest["checkpoints"] = [s for s in steps if s <= step]
        if "files" in manifest:
            kept = {MESH, *(self._step_dir(s).name for s in manifest["checkpoints"])}
            manifest["files"] = {name: r for name, r in manifest["files"].items() if name in kept}
        return manifest

    def _step_damage(self, manifest: dict, step: int) -> str | None:
        name = self._step_dir(step).name
        records = manifest.get("files", {}).get(name)
        if (
            records is None
        ):  # written before the records: unverifiable, read as it is if it is there
            if not self._step_dir(step).is_dir():
                return f"{name} does not exist"
            missing = [
                n for n in ("state.bp", "log.json") if not (self._step_dir(step) / n).exists()
            ]
            if missing:
                return f"{missing[0]} is missing"
            return file_damage(self._step_dir(step) / "state.bp", None, prefix="state.bp/")
        return file_damage(self._step_dir(step), records)

    def copy_to(self, directory: Path, step: int, earlier: bool = False) -> CheckpointStore:
        """A new store at ``directory`` with this one's mesh and its checkpoint ``step``, and with
        ``earlier`` its checkpoints before ``step`` too (a result that replaces this store's run
        keeps them: they are part of it)."""
        directory = Path(directory)
        steps = [s for s in self.manifest["checkpoints"] if s < step] if earlier else []
        steps.append(step)
        names = [self._step_dir(s).name for s in steps]

        def copy_files() -> None:
            directory.mkdir(parents=True, exist_ok=True)
            shutil.copytree(self.directory / MESH, directory / MESH, dirs_exist_ok=True)
            for name in names:
                shutil.copytree(self.directory / name, directory / name, dirs_exist_ok=True)

        on_rank0(self.comm, copy_files)
        copy = CheckpointStore(directory, self.comm)
        files = self.manifest.get("files", {})
        kept = {name: files[name] for name in (MESH, *names) if name in files}
        copy.manifest = {**self.manifest, "checkpoints": steps, "files": kept}
        copy._save_manifest()
        return copy

    def _save_manifest(self) -> None:
        on_rank0(self.comm, _write_json, self.directory / MANIFEST, self.manifest)

    def _records(self, directory: Path) -> dict[str, list[int]]:
        """The file records of ``directory`` (complete on every rank), computed on rank 0."""
        return self.comm.bcast(file_records(directory) if self.comm.rank == 0 else None, root=0)

    # -- contents
    @property
    def parameters(self) -> dict:
        return self.manifest["parameters"]

    @property
    def last_step(self) -> int:
        return int(self.manifest["checkpoints"][-1])

    def _step_dir(self, step: int) -> Path:
        return self.directory / f"step_{step:06d}"

    def read_mesh(self) -> tuple[dolfinx.mesh.Mesh, dolfinx.mesh.MeshTags]:
        same_partition = self.manifest["ranks"] == self.comm.size
        mesh = adios4dolfinx.read_mesh(
            self.directory / MESH, self.comm, read_from_partition=same_partition
        )
        facets = adios4dolfinx.read_meshtags(self.directory / MESH, mesh, meshtag_name=FACETS)
        return mesh, facets

    def write(
        self,
        step: int,
        functions: list[dolfinx.fem.Function],
        log: list[dict],
        solver: dict | None = None,
    ) -> Path:
        """Checkpoint ``step``: ``functions``, the step ``log`` and the ``solver`` record."""
        final = self._step_dir(step)
        partial = final.with_name(final.name + ".partial")

        def fresh() -> None:
            shutil.rmtree(partial, ignore_errors=True)
            partial.mkdir(parents=True)

        self.space.before(self.directory)
        on_rank0(self.comm, fresh)
        state = partial / "state.bp"
        try:
            for f in functions:
                # numbered as the cells of mesh.bp, the order every run's mesh is read from
                adios4dolfinx.write_function_on_input_mesh(state, f, time=float(step))
        except (RuntimeError, OSError) as exc:
            if not is_no_space(exc):
                raise
            # the incomplete checkpoint is debris: its space goes to the step log of the stop
            on_rank0(self.comm, shutil.rmtree, partial, ignore_errors=True)
            raise NoSpaceError(f"no space left on device writing {state}") from None
        on_rank0(self.comm, _write_json, partial / "log.json", log)
        if solver is not None:
            on_rank0(self.comm, _write_json, partial / SOLVER, solver)
        self.comm.barrier()  # every rank's part of state.bp is written before it is recorded
        records = self._records(partial)
        self.space.taken(sum(size for size, _ in records.values()))

        def complete() -> None:
            shutil.rmtree(final, ignore_errors=True)
            partial.rename(final)

        on_rank0(self.comm, complete)
        self.manifest["checkpoints"] = sorted({*self.manifest["checkpoints"], step})
        self.manifest.setdefault("files", {})[final.name] = records
        pruned = self.manifest["checkpoints"][:-KEEP_CHECKPOINTS]
        if pruned:
            self.manifest["checkpoints"] = self.manifest["checkpoints"][-KEEP_CHECKPOINTS:]
            for old in pruned:
                self.manifest["files"].pop(self._step_dir(old).name, None)
        # before the old directories go: a crash in between leaves only debris
        self._save_manifest()

        def prune() -> None:
            for old in pruned:
                shutil.rmtree(self._step_dir(old), ignore_errors=True)

        if pruned:
            on_rank0(self.comm, prune)
        return final

    def solver_record(self, step: int) -> dict | None:
        """The ``solver.json`` of checkpoint ``step`` (None: a checkpoint without one)."""
        path = self._step_dir(step) / SOLVER

        def load() -> dict | None:
            if not path.is_file():
                return None
            try:
                return json.loads(path.read_text())
            except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise InputError(f"restart: {path} is damaged ({type(exc).__name__})") from None

        return on_rank0(self.comm, load, failure=InputError)

    def read(self, step: int, functions: list[dolfinx.fem.Function]) -> list[dict]:
        """Fill ``functions`` (matched by name) from checkpoint ``step``; its step log."""
        state = self._step_dir(step) / "state.bp"
        for f in functions:
            adios4dolfinx.read_function(state, f, time=float(step))
        path = self._step_dir(step) / "log.json"
        text = path.read_text(errors="replace") if self.comm.rank == 0 else None
        try:  # on every rank alike (an unverifiable checkpoint of before the records)
            return json.loads(self.comm.bcast(text, root=0))
        except json.JSONDecodeError as exc:
            raise InputError(
                f"restart: {path} is damaged (not JSON: {exc.msg} at line {exc.lineno})"
            ) from None
