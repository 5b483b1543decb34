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
    run = hypoflow("steady", *args, cwd=tmp_path)
    assert run.returncode == 2
    lines = run.stderr.splitlines()
    assert len(lines) == 1, run.stderr
    assert names in lines[0]
    assert "Traceback" not in run.stderr
    assert run.stdout == ""
    assert list(tmp_path.iterdir()) == []
