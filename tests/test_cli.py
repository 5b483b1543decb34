"""The `hypoflow` command as a user runs it: JSON output, and one-line errors for bad input."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from hypoflow.steady import solve_steady_state


def hypoflow(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hypoflow", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=300)


def test_steady_json_matches_library() -> None:
    run = hypoflow("steady", "--a-over-b", "1.1", "--sigma33-kpa", "-20", "--json")
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    for key in ("sigma11_kpa", "sigma22_kpa", "sigma12_kpa", "sigma33_kpa", "void_ratio", "a_over_b",
                "residual", "ellipticity_min_det"):
        assert key in result
    library = solve_steady_state(1.1, -0.020).as_dict()
    assert result["sigma12_kpa"] == pytest.approx(library["sigma12_kpa"], rel=1e-12)
    assert result["void_ratio"] == pytest.approx(library["void_ratio"], rel=1e-12)
    assert result["sigma33_kpa"] == -20.0


def test_steady_integrate_from_reaches_state() -> None:
    run = hypoflow("steady", "--integrate-from=-30,-16,4,0.6", "--strain", "8", "--json")
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout)["integrated_distance"] < 1e-8


@pytest.mark.parametrize(
    ("args", "names"),
    [
        (["--a-over-b", "0.9"], "a_over_b"),
        (["--a-over-b", "1"], "a_over_b"),
        (["--a-over-b", "nan"], "a_over_b"),
        (["--sigma33-kpa", "5"], "sigma33_kpa"),
        (["--sigma33-kpa", "0"], "sigma33_kpa"),
        (["--sigma33-kpa=-inf"], "sigma33_kpa"),
        (["--integrate-from=30,16,4,0.6"], "stress trace"),
        (["--integrate-from=-20,-20,0,0.95"], "tr(σ + S)"),
        (["--integrate-from=-20,-20,0,-0.1"], "void_ratio"),
        (["--integrate-from=1,2"], "SIGMA11_KPA,SIGMA22_KPA"),
        (["--a-over-b", "x"], "--a-over-b"),
    ],
)
def test_bad_input_one_line_error(args, names, tmp_path) -> None:
    assert_one_line_error(hypoflow("steady", *args, cwd=tmp_path), names, tmp_path)


def assert_one_line_error(run: subprocess.CompletedProcess, name: str, cwd) -> None:
    """Exit status 2, one line on stderr naming ``name``, nothing on stdout, no files in ``cwd``."""
    assert run.returncode == 2
    lines = run.stderr.splitlines()
    assert len(lines) == 1, run.stderr
    assert name in lines[0]
    assert "Traceback" not in run.stderr
    assert run.stdout == ""
    assert list(cwd.iterdir()) == []


SOLVE_KEYS = ("reduction_coefficient", "lag_deg_per_cycle", "omega", "d", "perimeter", "newton_iterations",
              "converged", "steadiness_max", "steadiness_median", "ellipticity_lost_fraction", "dofs", "ranks",
              "wall_s")


def test_solve_json_and_files(tmp_path) -> None:
    out = tmp_path / "case_a"
    run = hypoflow("solve", "--h", "0.15", "--h-core", "0.04", "--json", "--out", str(out))
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    for key in SOLVE_KEYS:
        assert key in result, key
    assert result["converged"] and result["ranks"] == 1
    # k = ω P / (2π d), lag = 360 (1 − k)
    assert result["reduction_coefficient"] == pytest.approx(
        result["omega"] * result["perimeter"] / (2 * 3.141592653589793 * result["d"]), rel=1e-12)
    assert result["lag_deg_per_cycle"] == pytest.approx(360 * (1 - result["reduction_coefficient"]), rel=1e-12)
    assert 0.0 <= result["ellipticity_lost_fraction"] <= 1.0
    assert {p.name for p in out.iterdir()} >= {"du.bp", "dsigma.bp", "ellipticity.xdmf", "du.png", "summary.json"}
    assert json.loads((out / "summary.json").read_text())["omega"] == result["omega"]
    assert not (tmp_path / "case_a.partial").exists()


@pytest.mark.parametrize(
    ("args", "name"),
    [
        (["--a-over-b", "0.9"], "a_over_b"),
        (["--r-over-b", "0"], "r_over_b"),
        (["--r-over-b", "1"], "r_over_b"),
        (["--h", "0"], "h must"),
        (["--h", "0.6"], "h must"),
        (["--h-core", "0.2"], "h_core"),
        (["--d", "0"], "d must"),
        (["--newton-rtol", "0"], "newton_rtol and newton_atol"),
        (["--medium", "sand"], "--medium"),
        (["-snes_monitor"], "unrecognized arguments"),
        # non-convergence: two Newton iterations are not enough; the residual history is named
        (["--h", "0.15", "--h-core", "0.04", "-hypoflow_snes_max_it", "2"], "Newton did not converge"),
    ],
)
def test_solve_bad_input_one_line_no_files(args, name, tmp_path) -> None:
    assert_one_line_error(hypoflow("solve", *args, "--out", str(tmp_path / "out"), cwd=tmp_path), name, tmp_path)


def test_solve_nonlocal_json() -> None:
    run = hypoflow("solve", "--h", "0.15", "--h-core", "0.04", "--l-over-b", "0.1", "--json")
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    assert result["l_over_b"] == 0.1 and result["converged"]
    assert result["newton_iterations"] <= 7
