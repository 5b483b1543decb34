"""Checkpoints of a run (adios4dolfinx): the mesh once, then the state every K steps.

A checkpoint directory holds::

    mesh.bp              the mesh and its facet tags, with the partition it was computed on
    step_000010/         one per checkpoint: state.bp (functions at time = step) and log.json
                         (the step log up to that step)
    manifest.json        the run's parameters and the completed checkpoints, newest last

A step directory is written as ``step_…partial`` and renamed when complete, and the manifest is
rewritten (atomically) only after that, so the newest checkpoint it lists is always whole.

Every run computes on the mesh *read back* from ``mesh.bp`` (with its stored partition when the
number of ranks is the same), so a restarted run continues on the identical distributed mesh,
same numbering, and reproduces the uninterrupted run bit for bit.  On another number of ranks
adios4dolfinx repartitions and redistributes the functions (equal to round-off).
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import adios4dolfinx
import dolfinx
from mpi4py import MPI

from hypoflow.errors import InputError

__all__ = ["CheckpointStore", "find_checkpoints"]

MANIFEST = "manifest.json"
MESH = "mesh.bp"
FACETS = "facets"


def find_checkpoints(directory: Path) -> Path:
    """The checkpoint directory of a run's output ``directory`` (or ``directory`` itself)."""
    directory = Path(directory)
    for candidate in (directory / "checkpoints", directory):
        if (candidate / MANIFEST).is_file():
            return candidate
    raise InputError(f"restart: no checkpoint in {directory} (expected {directory}/checkpoints/{MANIFEST})")


def _write_json(path: Path, data: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1) + "\n")
    os.replace(tmp, path)


class CheckpointStore:
    """The checkpoint directory of one run (all methods collective)."""

    def __init__(self, directory: Path, comm: MPI.Comm) -> None:
        self.directory, self.comm = Path(directory), comm
        self.manifest: dict = {}

    # -- creation and opening
    @classmethod
    def create(cls, directory: Path, comm: MPI.Comm, mesh: dolfinx.mesh.Mesh, facet_tags: dolfinx.mesh.MeshTags,
               parameters: dict) -> "CheckpointStore":
        store = cls(directory, comm)
        if comm.rank == 0:
            store.directory.mkdir(parents=True, exist_ok=True)
        comm.barrier()
        adios4dolfinx.write_mesh(store.directory / MESH, mesh, store_partition_info=True)
        adios4dolfinx.write_meshtags(store.directory / MESH, mesh, facet_tags, meshtag_name=FACETS)
        store.manifest = {"parameters": parameters, "ranks": comm.size, "checkpoints": []}
        store._save_manifest()
        return store

    @classmethod
    def open(cls, directory: Path, comm: MPI.Comm) -> "CheckpointStore":
        store = cls(directory, comm)
        text = (store.directory / MANIFEST).read_text() if comm.rank == 0 else None
        store.manifest = json.loads(comm.bcast(text, root=0))
        if not store.manifest["checkpoints"]:
            raise InputError(f"restart: {directory} has no complete checkpoint")
        return store

    def copy_to(self, directory: Path, step: int) -> "CheckpointStore":
        """A new store at ``directory`` with this one's mesh and its checkpoint ``step``."""
        directory = Path(directory)
        if self.comm.rank == 0:
            directory.mkdir(parents=True, exist_ok=True)
            shutil.copytree(self.directory / MESH, directory / MESH, dirs_exist_ok=True)
            shutil.copytree(self._step_dir(step), directory / self._step_dir(step).name, dirs_exist_ok=True)
        self.comm.barrier()
        copy = CheckpointStore(directory, self.comm)
        copy.manifest = {**self.manifest, "checkpoints": [step]}
        copy._save_manifest()
        return copy

    def _save_manifest(self) -> None:
        if self.comm.rank == 0:
            _write_json(self.directory / MANIFEST, self.manifest)
        self.comm.barrier()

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
        mesh = adios4dolfinx.read_mesh(self.directory / MESH, self.comm, read_from_partition=same_partition)
        facets = adios4dolfinx.read_meshtags(self.directory / MESH, mesh, meshtag_name=FACETS)
        return mesh, facets

    def write(self, step: int, functions: list[dolfinx.fem.Function], log: list[dict]) -> Path:
        final = self._step_dir(step)
        partial = final.with_name(final.name + ".partial")
        if self.comm.rank == 0:
            shutil.rmtree(partial, ignore_errors=True)
            partial.mkdir(parents=True)
        self.comm.barrier()
        state = partial / "state.bp"
        for f in functions:
            # numbered as the cells of mesh.bp, the order every run's mesh is read from
            adios4dolfinx.write_function_on_input_mesh(state, f, time=float(step))
        if self.comm.rank == 0:
            _write_json(partial / "log.json", log)
            shutil.rmtree(final, ignore_errors=True)
            partial.rename(final)
        self.comm.barrier()
        self.manifest["checkpoints"] = sorted({*self.manifest["checkpoints"], step})
        self._save_manifest()
        return final

    def read(self, step: int, functions: list[dolfinx.fem.Function]) -> list[dict]:
        """Fill ``functions`` (matched by name) from checkpoint ``step``; its step log."""
        state = self._step_dir(step) / "state.bp"
        for f in functions:
            adios4dolfinx.read_function(state, f, time=float(step))
        text = (self._step_dir(step) / "log.json").read_text() if self.comm.rank == 0 else None
        return json.loads(self.comm.bcast(text, root=0))
