"""`hypoflow paper` and `hypoflow sweep` as a user runs them; the sweep's split communicator."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from hypoflow.sweep import sweep_rows

SWEEP_BASE = {"medium": "viscous", "h": 0.2}


def hypoflow(*args: str, mpi: int = 0) -> subprocess.CompletedProcess:
    prefix = ["mpirun", "-n", str(mpi)] if mpi else []
    return subprocess.run([*prefix, sys.executable, "-m", "hypoflow", *args], capture_output=True, text=True,
                          timeout=600)


def test_paper_table_and_figures(tmp_path) -> None:
    out = tmp_path / "paper"
    run = hypoflow("paper", "--out", str(out), "--media", "viscous", "--points", "5", "--h", "0.2", "--json")
    assert run.returncode == 0, run.stderr
    rows = json.loads(run.stdout)
    assert [(r["case"], r["loading"]) for r in rows] == [("A", "constant-speed"), ("A", "kepler"),
                                                         ("B", "constant-speed"), ("C", "constant-speed")]
    assert all(r["error"] is None and r["lost_euler"] == 0 and r["lost_rk4"] == 0 for r in rows)
    assert [r["cycles_rk4"] for r in rows] == [15, 15, 1, 6]
    # steps of a cycle: P/d for condition (8), 2π b/d for (1)
    assert rows[0]["steps_euler"] == round(15 * 6.601085094137697 / 0.01)
    assert rows[1]["steps_rk4"] == round(15 * 200 * 3.141592653589793)
    # Euler's chords spiral outward; RK4 keeps the orbits
    assert rows[0]["radial_drift_rk4"] < 0.1 * rows[0]["radial_drift_euler"]
    names = {p.name for p in out.iterdir()}
    assert {"results.json", "results.csv", "core_angle.png", "loading_A.png", "trajectories_A_viscous.png",
            "trajectories_B_viscous.png", "trajectories_C_viscous.png", "fields_A_viscous"} <= names
    assert (out / "fields_A_viscous" / "du.png").exists()


def test_paper_bad_media_one_line(tmp_path) -> None:
    run = hypoflow("paper", "--out", str(tmp_path / "p"), "--media", "sand")
    assert run.returncode == 2 and len(run.stderr.splitlines()) == 1 and "media must be among" in run.stderr
    assert not (tmp_path / "p").exists() and not (tmp_path / "p.partial").exists()


@pytest.mark.mpi
def test_sweep_split_communicator_equals_serial(tmp_path) -> None:
    """Two groups of one rank each give the serial table; the impossible case (r/b = 0.95: no
    room for the mesh) is a row with its error, and the sweep goes on."""
    a, r = [1.05, 1.1], [0.21, 0.95]
    serial = sweep_rows(a, r, SWEEP_BASE)
    run = hypoflow("sweep", "--a-over-b", "1.05,1.1", "--r-over-b", "0.21,0.95", "--medium", "viscous",
                   "--h", "0.2", "--out", str(tmp_path / "sweep"), "--json", mpi=2)
    assert run.returncode == 0, run.stderr[-3000:]
    parallel = json.loads(run.stdout)
    assert [(x["a_over_b"], x["r_over_b"]) for x in parallel] == [(x["a_over_b"], x["r_over_b"]) for x in serial]
    for p, s in zip(parallel, serial):
        assert p["error"] == s["error"]
        if s["error"] is None:
            assert p["reduction_coefficient"] == pytest.approx(s["reduction_coefficient"], rel=1e-12)
            assert p["ranks"] == 1
    failed = [x for x in serial if x["error"]]
    assert [x["r_over_b"] for x in failed] == [0.95, 0.95] and "h must" in failed[0]["error"]
    assert {p.name for p in (tmp_path / "sweep").iterdir()} == {"sweep.csv", "sweep.json", "sweep.png"}
