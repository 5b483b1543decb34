"""The core problem with the vW96 law (docs/model.md §10): a run reports e/e_c(p), and a state that
leaves the law's domain stops the run at the point where it does, with that point's path."""

from __future__ import annotations

import json

import pytest

from hypoflow.laws import load_law
from hypoflow.laws.algebra import NUMPY
from hypoflow.laws.materials import MATERIALS_DIR

from helpers.cli_run import assert_one_line_error, hypoflow


def test_run_stops_at_the_law_domain(tmp_path) -> None:
    """From a loose isotropic start just below e_i(p), the wall layer dilates (measured at h = 0.1,
    e0 = 0.90: +0.11 d/b a step) and e reaches e_i within a few steps: the run stops on the
    domain margin, names the point, keeps OUT.partial and its summary (exit 2)."""
    law = load_law("vw96", "karlsruhe")
    e_i = float(law.limit_void_ratios(-0.060, NUMPY)[2])
    out = tmp_path / "loose"
    done = hypoflow(
        "run",
        "--law",
        "vw96",
        "--h",
        "0.3",
        "--l-over-b",
        "0.05",
        "--initial",
        "isotropic",
        "--void-ratio0",
        f"{e_i - 0.004:.6f}",
        "--steps",
        "40",
        "--out",
        str(out),
        "--json",
        timeout=300,
    )
    assert done.returncode == 2, done.stderr[-2000:]
    assert "left the domain of the law (vw96: e_d(p) < e < e_i(p)): e = " in done.stderr
    assert "against e_i(p) = " in done.stderr
    summary = json.loads(done.stdout)
    assert summary["stopped"] == "error" and summary["stop"]["quantity"] == "law_domain"
    assert 1 <= summary["steps"] < 40
    # the point that stopped was inside the domain at its last good step
    last = summary["stop"]["path"][-1]
    e_d, _, e_i_there = law.limit_void_ratios(last["trace_kpa"] * 1e-3, NUMPY)
    assert e_d < last["void_ratio"] < e_i_there
    assert (tmp_path / "loose.partial" / "summary.json").is_file() and not out.exists()
    assert (
        0
        < summary["critical_ratio_min"]
        <= summary["critical_ratio_mean"]
        <= summary["critical_ratio_max"]
    )


@pytest.mark.parametrize("law", ["khw95", "vw96"])
def test_run_reports_the_critical_ratio(tmp_path, law) -> None:
    """e/e_c(p) over the state for a law with a critical state; None for the KHW law."""
    done = hypoflow(
        "run",
        "--law",
        law,
        "--h",
        "0.3",
        "--l-over-b",
        "0.05",
        "--steps",
        "2",
        "--out",
        str(tmp_path / law),
        "--json",
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    s = json.loads(done.stdout)
    assert s["law"] == law and s["material"] == {"khw95": "lavrikov2002", "vw96": "karlsruhe"}[law]
    if law == "khw95":
        assert s["critical_ratio_mean"] is None
    else:
        # from the steady state, e/e_c = 0.992 (docs/model.md §10), and two steps change it little
        assert s["critical_ratio_min"] == pytest.approx(0.992, abs=0.02)
        assert s["critical_ratio_max"] == pytest.approx(0.992, abs=0.02)


@pytest.mark.mpi
def test_run_serial_equals_two_ranks(tmp_path) -> None:
    """A vW96 run under `mpirun -n 2`: the same k and e/e_c(p) as in serial (the reductions over
    the ranks' own points)."""
    args = ["run", "--law", "vw96", "--h", "0.3", "--l-over-b", "0.05", "--steps", "2", "--json"]
    summaries = []
    for ranks in (0, 2):
        done = hypoflow(*args, "--out", str(tmp_path / f"ranks{ranks}"), mpi=ranks, timeout=300)
        assert done.returncode == 0, done.stderr[-2000:]
        summaries.append(json.loads(done.stdout))
    serial, parallel = summaries
    assert parallel["ranks"] == 2
    assert parallel["reduction_coefficient"] == pytest.approx(
        serial["reduction_coefficient"], rel=1e-10
    )
    for key in ("critical_ratio_min", "critical_ratio_mean", "critical_ratio_max"):
        assert parallel[key] == pytest.approx(serial[key], rel=1e-10), key


@pytest.mark.slow
def test_restart_keeps_the_material(tmp_path) -> None:
    """The run keeps the constants it computed with: a restart after the user's material file has
    changed refuses (naming the constant), and runs again once the file is restored; the law's
    default material named explicitly is the stored one."""
    original = (MATERIALS_DIR / "karlsruhe.toml").read_text()
    sand = tmp_path / "my sand.toml"
    sand.write_text(original)
    out = tmp_path / "run"
    common = ["--law", "vw96", "--h", "0.3", "--l-over-b", "0.05"]
    done = hypoflow(
        "run",
        *common,
        "--material",
        str(sand),
        "--steps",
        "2",
        "--checkpoint-every",
        "1",
        "--out",
        str(out),
        timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    sand.write_text(original.replace("phi_c_deg = 30.0", "phi_c_deg = 40.0"))
    refused = hypoflow(
        "run", "--restart", str(out), "--steps", "3", "--out", str(tmp_path / "more"), timeout=300
    )
    assert_one_line_error(refused, "--material")
    assert "phi_c_deg: 30.0 then, 40.0 now" in refused.stderr
    sand.write_text(original)
    again = hypoflow(
        "run", "--restart", str(out), "--steps", "3", "--out", str(tmp_path / "more"), timeout=300
    )
    assert again.returncode == 0, again.stderr[-2000:]
    default = tmp_path / "default"
    assert (
        hypoflow("run", *common, "--steps", "1", "--out", str(default), timeout=300).returncode == 0
    )
    named = hypoflow(
        "run",
        "--restart",
        str(default),
        "--material",
        "karlsruhe",
        "--steps",
        "2",
        "--out",
        str(tmp_path / "named"),
        timeout=300,
    )
    assert named.returncode == 0, named.stderr[-2000:]
