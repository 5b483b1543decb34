"""Result files of a run: ParaView time series, the step log (CSV and JSON) and its plot.

``displacement.bp``  u and Δu (P2), one time per step (time = step number);
``state.bp``         σ (kPa: σ11, σ22, σ12, σ33) and e, L²-projected from the quadrature
                     points onto DG1 (for viewing only; the run keeps the quadrature values).
In the Lagrangian frame both carry the moving mesh.
"""

from __future__ import annotations

import csv
from collections.abc import Sequence
from pathlib import Path

import dolfinx
import dolfinx.io
import numpy as np

from hypoflow.driver import LoadStepDriver, StepRecord
from hypoflow.state import StateProjection

__all__ = ["TimeSeries", "plot_step_log", "write_step_log"]


class TimeSeries:
    """The VTX files of one run, open for its duration (collective)."""

    def __init__(self, driver: LoadStepDriver, directory: Path) -> None:
        self.driver = driver
        comm = driver.mesh.comm
        self._writers = [dolfinx.io.VTXWriter(comm, Path(directory) / "displacement.bp", [driver.u, driver.du],
                                              engine="BP4")]
        self._projection = None
        if driver.state is not None:
            self._projection = StateProjection(driver.state)
            self._writers.append(dolfinx.io.VTXWriter(comm, Path(directory) / "state.bp",
                                                      [self._projection.sigma_kpa, self._projection.void_ratio],
                                                      engine="BP4"))

    def write(self, step: int) -> None:
        if self._projection is not None:
            self._projection.update()
        for writer in self._writers:
            writer.write(float(step))

    def close(self) -> None:
        """Close the files and free the projection's solvers (collective)."""
        for writer in self._writers:
            writer.close()
        if self._projection is not None:
            self._projection.destroy()


_FIELDS = list(StepRecord.__dataclass_fields__)


def write_step_log(records: Sequence[dict], directory: Path) -> None:
    """``steps.csv`` and ``steps.json`` (rank 0 only)."""
    import json

    directory = Path(directory)
    with open(directory / "steps.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=_FIELDS)
        writer.writeheader()
        for r in records:
            writer.writerow({k: ("" if r[k] is None else r[k]) for k in _FIELDS})
    (directory / "steps.json").write_text(json.dumps(list(records), indent=1) + "\n")


def plot_step_log(records: Sequence[dict], path: Path, title: str) -> None:
    """Steadiness (max and median, log scale) and k against the step number (rank 0 only)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = np.array([r["step"] for r in records])
    k = np.array([r["reduction_coefficient"] for r in records])
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(6.4, 6.4), sharex=True)
    if records and records[0]["steadiness_max"] is not None:
        top.semilogy(steps, [r["steadiness_max"] for r in records], "o-", label="max")
        top.semilogy(steps, [r["steadiness_median"] for r in records], "s-", label="median")
        top.legend()
    else:
        top.text(0.5, 0.5, "no state (viscous liquid)", ha="center", va="center", transform=top.transAxes)
    top.set_ylabel(r"steadiness $|\Delta\tilde\sigma_{ij} / \tilde d|$")
    top.set_title(title)
    bottom.plot(steps, k, "o-", color="C2")
    bottom.axhline(1.0, color="0.6", lw=0.8)
    bottom.set_ylabel("reduction coefficient k")
    bottom.set_xlabel("step")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
