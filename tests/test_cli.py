"""The `hypoflow` command as a user runs it: JSON output, and one-line errors for bad input."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hypoflow.cli.parser import petsc_option_warnings
from hypoflow.homogeneous.steady import solve_steady_state

from helpers.cli_run import assert_one_line_error, error_lines, hypoflow
from helpers.run_state import sorted_final_state


def test_steady_json_matches_library() -> None:
    run = hypoflow("steady", "--a-over-b", "1.1", "--sigma33-kpa", "-20", "--json")
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    for key in (
        "sigma11_kpa",
        "sigma22_kpa",
        "sigma12_kpa",
        "sigma33_kpa",
        "void_ratio",
        "a_over_b",
        "residual",
        "ellipticity_min_det",
    ):
        assert key in result
    library = solve_steady_state(1.1, -0.020).as_dict()
    assert result["sigma12_kpa"] == pytest.approx(library["sigma12_kpa"], rel=1e-12)
    assert result["void_ratio"] == pytest.approx(library["void_ratio"], rel=1e-12)
    assert result["sigma33_kpa"] == -20.0


def test_steady_integrate_from_reaches_state() -> None:
    run = hypoflow("steady", "--integrate-from=-30,-16,4,0.6", "--strain", "8", "--json")
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout)["integrated_distance"] < 1e-8


SOLVE_KEYS = (
    "reduction_coefficient",
    "lag_deg_per_cycle",
    "omega",
    "d",
    "perimeter",
    "newton_iterations",
    "converged",
    "steadiness_max",
    "steadiness_median",
    "ellipticity_lost_fraction",
    "dofs",
    "ranks",
    "wall_s",
)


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
        result["omega"] * result["perimeter"] / (2 * 3.141592653589793 * result["d"]), rel=1e-12
    )
    assert result["lag_deg_per_cycle"] == pytest.approx(
        360 * (1 - result["reduction_coefficient"]), rel=1e-12
    )
    assert 0.0 <= result["ellipticity_lost_fraction"] <= 1.0
    assert {p.name for p in out.iterdir()} >= {
        "du.bp",
        "dsigma.bp",
        "ellipticity.xdmf",
        "alignment.xdmf",
        "du.png",
        "summary.json",
    }
    assert json.loads((out / "summary.json").read_text())["omega"] == result["omega"]
    assert not (tmp_path / "case_a.partial").exists()


@pytest.mark.parametrize(
    "domain",
    [
        ["--mesh", "meshes/stadium_two_cores.geo"],
        ["--core-shape", "ellipse", "--core-angle", "30", "--h", "0.25"],
    ],
    ids=["user-mesh", "elliptic-core"],
)
def test_solve_du_png_of_other_domains(tmp_path, domain: list[str]) -> None:
    """solve --out draws du.png on a user's mesh (its outer curve, its cores) and with an
    elliptic core: the cores as they are, not the disc of r."""
    top = Path(__file__).parents[1]
    out = tmp_path / "case"
    run = hypoflow("solve", "--medium", "viscous", *domain, "--out", str(out), cwd=top)
    assert run.returncode == 0, run.stderr[-3000:]
    assert (out / "du.png").stat().st_size > 10_000


def test_solve_newton_failure_one_line_no_files(tmp_path) -> None:
    """Two Newton iterations are not enough: one line naming the residual history, nothing
    written."""
    run = hypoflow(
        "solve",
        "--h",
        "0.15",
        "--h-core",
        "0.04",
        "-hypoflow_snes_max_it",
        "2",
        "--out",
        str(tmp_path / "out"),
        cwd=tmp_path,
    )
    assert_one_line_error(run, "Newton did not converge")
    assert list(tmp_path.iterdir()) == []


def test_solve_local_law_warns(tmp_path) -> None:
    """--l-over-b 0, the paper's law: a warning on stderr with the lost area; the JSON untouched."""
    run = hypoflow("solve", "--h", "0.2", "--l-over-b", "0", "--json")
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    (line,) = run.stderr.splitlines()
    assert (
        line.startswith("hypoflow solve: warning: the local law") and "depends on the mesh" in line
    )
    assert f"{100 * result['ellipticity_lost_fraction']:.1f} %" in line


def test_solve_default_is_regularised_and_says_lead_or_lag() -> None:
    run = hypoflow("solve", "--h", "0.2")
    assert run.returncode == 0, run.stderr
    assert "(khw95, lavrikov2002, l/b = 0.05)" in run.stdout and "the core leads by" in run.stdout
    # h_core = h/4 = 0.05 > l/2: the one warning of a mesh that does not resolve l
    assert run.stderr.splitlines() == [f"hypoflow solve: warning: {MESH_WARNING}"]
    viscous = hypoflow("solve", "--h", "0.2", "--medium", "viscous")
    assert "the core lags by" in viscous.stdout


def test_version() -> None:
    from hypoflow import __version__

    run = hypoflow("--version")
    assert run.returncode == 0 and run.stdout.strip() == f"hypoflow {__version__}"


@pytest.mark.parametrize(
    "command",
    [["solve"], ["run", "--steps", "1", "--out", "x"], ["solve", "--medium", "viscous"]],
    ids=" ".join,
)
def test_python_and_command_line_defaults_are_the_same_case(command: list[str]) -> None:
    """No option given: the case the command computes is CaseParameters() from Python (the
    regularised medium, l/b = 0.05; the viscous one without an internal length)."""
    from hypoflow.cli.main import case_parameters, parse
    from hypoflow.fe.case import DEFAULT_L_OVER_B, CaseParameters

    medium = {"medium": "viscous"} if "viscous" in command else {}
    assert case_parameters(parse(command)) == CaseParameters(**medium)
    assert CaseParameters().l_over_b == DEFAULT_L_OVER_B == 0.05
    assert CaseParameters(medium="viscous").l_over_b == 0.0


def test_help_shows_the_library_defaults() -> None:
    """Every case option's help ends with its CaseParameters default (or what None means)."""
    import dataclasses

    from hypoflow.cli.parser import build_parser, in_option_terms, option_names
    from hypoflow.fe.case import CaseParameters

    solve = build_parser().commands["solve"]
    text = " ".join(solve.format_help().split())
    for item in dataclasses.fields(CaseParameters):
        if "help" in item.metadata:
            default = item.metadata.get("default_text", item.default)
            shown = f"{default:g}" if isinstance(default, float) else str(default)
            assert in_option_terms(f"(default {shown})", option_names(solve)) in text, item.name
    assert "(default the material's law; khw95 without --material)" in text


ELEMENT = ["element", "--test", "triaxial", "--strain", "0.05", "--samples", "5", "--json"]


def test_element_law_is_the_material_law_as_everywhere() -> None:
    """Without --law and --material, the element test is of the case's law, khw95 with
    lavrikov2002; with a material, of the material's law."""
    plain = hypoflow(*ELEMENT, "--void-ratio0", "0.7", timeout=120)
    assert plain.returncode == 0, plain.stderr
    document = json.loads(plain.stdout)
    assert (document["law"], document["material"]) == ("khw95", "lavrikov2002")
    sand = hypoflow(*ELEMENT, "--void-ratio0", "0.7", "--material", "karlsruhe", timeout=120)
    assert json.loads(sand.stdout)["law"] == "vw96", sand.stderr


def test_old_spellings_are_accepted_with_one_warning_each() -> None:
    """--e0 and --sigma0-kpa (element) are --void-ratio0 and --sigma33-kpa: the same test, and
    one warning per old spelling, however often it is given."""
    new = hypoflow(*ELEMENT, "--void-ratio0", "0.7", "--sigma33-kpa", "-50", timeout=120)
    old = hypoflow(*ELEMENT, "--e0", "0.7", "--e0", "0.7", "--sigma0-kpa", "-50", timeout=120)
    assert new.returncode == old.returncode == 0, old.stderr
    assert new.stderr == "" and old.stdout == new.stdout
    assert old.stderr.splitlines() == [
        "hypoflow: warning: --e0 is deprecated; use --void-ratio0",
        "hypoflow: warning: --sigma0-kpa is deprecated; use --sigma33-kpa",
    ]


def test_paper_medium_old_spelling(capsys) -> None:
    """paper --media is --medium, a comma-separated list like the other lists of paper."""
    from hypoflow.cli.main import parse

    assert parse(["paper", "--media", "viscous", "--out", "x"]).media == ["viscous"]
    assert capsys.readouterr().err == "hypoflow: warning: --media is deprecated; use --medium\n"
    assert parse(["paper", "--medium", "viscous", "--out", "x"]).media == ["viscous"]
    assert capsys.readouterr().err == ""


@pytest.mark.mpi
def test_old_spelling_warns_once_under_mpirun() -> None:
    run = hypoflow(*ELEMENT[:-1], "--e0", "0.7", mpi=2, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stderr.count("--e0 is deprecated") == 1


def test_solve_nonlocal_json() -> None:
    run = hypoflow("solve", "--h", "0.15", "--h-core", "0.04", "--l-over-b", "0.1", "--json")
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    assert result["l_over_b"] == 0.1 and result["converged"]
    assert result["newton_iterations"] <= 7


#: the warning of h = 0.2 at l/b = 0.05 (CaseParameters.mesh_warning)
MESH_WARNING = (
    "the mesh does not resolve the internal length: element size on the core 0.05 > l/2 = 0.025, "
    "so k depends on the mesh; --h-band 0.025 --band-width 0.395 resolves it (docs/model.md §3 "
    "Meshes)"
)
RUN_CASE = ["--h", "0.2"]  # case A, the nonlocal medium (run's default l/b = 0.05), a coarse mesh


def test_run_json_files_and_restart(tmp_path) -> None:
    out = tmp_path / "run"
    first = hypoflow(
        "run", *RUN_CASE, "--steps", "2", "--checkpoint-every", "1", "--out", str(out), "--json"
    )
    assert first.returncode == 0, first.stderr
    # no progress bar with --json; the mesh (h_core 0.05) is coarser than l/2
    assert first.stderr.splitlines() == [f"hypoflow run: warning: {MESH_WARNING}"]
    result = json.loads(first.stdout)
    for key in (*SOLVE_KEYS, "steps", "steadiness_history", "frame", "stopped"):
        assert key in result, key
    assert (
        result["steps"] == 2
        and len(result["steadiness_history"]) == 2
        and result["l_over_b"] == 0.05
    )
    assert {p.name for p in out.iterdir()} == {
        ".hypoflow-result",
        "checkpoints",
        "displacement.bp",
        "state.bp",
        "steps.csv",
        "steps.json",
        "steadiness.png",
        "summary.json",
        "void_ratio.png",
        "trace_sigma.png",
        "core_angle.png",
    }
    assert json.loads((out / "checkpoints" / "manifest.json").read_text())["checkpoints"] == [
        0,
        1,
        2,
    ]
    assert len((out / "steps.csv").read_text().splitlines()) == 3
    # --steps is the total: the restart does steps 3 and 4, into the same directory
    more = hypoflow(
        "run", "--steps", "4", "--restart", str(out), "--out", str(out), "--overwrite", "--json"
    )
    assert more.returncode == 0, more.stderr
    continued = json.loads(more.stdout)
    assert (
        continued["steps"] == 4
        and continued["steadiness_history"][:2] == result["steadiness_history"]
    )
    # the run's checkpoints are kept, and its --checkpoint-every 1 goes on
    assert json.loads((out / "checkpoints" / "manifest.json").read_text())["checkpoints"] == [
        0,
        1,
        2,
        3,
        4,
    ]


def test_run_stops_when_steady(tmp_path) -> None:
    run = hypoflow(
        "run",
        "--r-over-b",
        "none",
        "--loading",
        "kepler",
        "--h",
        "0.25",
        "--steps",
        "5",
        "--steady-tol",
        "1e-4",
        "--out",
        str(tmp_path / "kepler"),
        "--json",
    )
    assert run.returncode == 0, run.stderr
    result = json.loads(run.stdout)
    assert result["stopped"] == "steady" and result["steps"] == 1
    # no core: no ω, k, lag or core angle (not the 0 and 360° they would compute to)
    assert all(
        result[key] is None
        for key in (
            "omega",
            "reduction_coefficient",
            "lag_deg_per_cycle",
            "core",
            "core_angle_relative_deg",
            "reduction_coefficient_history",
        )
    )


def test_run_restart_must_match_checkpoint(tmp_path) -> None:
    out = tmp_path / "a"
    assert hypoflow("run", *RUN_CASE, "--steps", "1", "--out", str(out), "--json").returncode == 0
    for args, name in (
        (["--steps", "3", "--a-over-b", "1.3"], "--a-over-b"),
        (["--steps", "3", "--frame", "lagrangian"], "--frame"),
        (["--steps", "1"], "--steps"),
    ):
        run = hypoflow("run", *args, "--restart", str(out), "--out", str(tmp_path / "b"))
        assert_one_line_error(run, name)
        assert not (tmp_path / "b").exists() and not (tmp_path / "b.partial").exists()


def test_run_inadmissible_state_keeps_checkpoint(tmp_path) -> None:
    """d = 0.05 b: the first step puts the stress near the core into tension."""
    out = tmp_path / "run"
    run = hypoflow("run", *RUN_CASE, "--d", "0.05", "--steps", "3", "--out", str(out))
    assert run.returncode == 2
    (line,) = run.stderr.splitlines()[-1:]
    assert (
        "step 1: the state left the admissible range: tr sigma = +" in line
        and "(x1, x2) = (" in line
    )
    assert "last good checkpoint: step 0" in line and "Traceback" not in run.stderr
    x1, x2 = (float(v) for v in line.split("(x1, x2) = (")[1].split(")")[0].split(","))
    assert math.hypot(x1, x2) < 0.3  # beside the core (r = 0.21)
    assert not out.exists()
    manifest = json.loads((tmp_path / "run.partial" / "checkpoints" / "manifest.json").read_text())
    assert manifest["checkpoints"] == [0]
    state = sorted_final_state(tmp_path / "run.partial")
    steady = solve_steady_state(1.1, -0.020).state
    assert np.all(state[:, 4] == steady.void_ratio) and np.all(state[:, 0] == steady.sigma11_mpa)


def test_run_newton_failure_keeps_checkpoint(tmp_path) -> None:
    """The local law (l/b = 0): the second step's Newton does not converge; step 1 is kept and is
    the state a one-step run reaches."""
    out = tmp_path / "run"
    run = hypoflow(
        "run",
        *RUN_CASE,
        "--l-over-b",
        "0",
        "--steps",
        "3",
        "--checkpoint-every",
        "1",
        "--out",
        str(out),
    )
    assert run.returncode == 2
    line = run.stderr.splitlines()[-1]
    assert "step 2: Newton did not converge" in line and "last good checkpoint: step 1" in line
    assert not out.exists()
    one = hypoflow(
        "run",
        *RUN_CASE,
        "--l-over-b",
        "0",
        "--steps",
        "1",
        "--out",
        str(tmp_path / "one"),
        "--json",
    )
    assert one.returncode == 0, one.stderr
    assert np.array_equal(
        sorted_final_state(tmp_path / "run.partial"), sorted_final_state(tmp_path / "one")
    )


@pytest.mark.mpi
def test_run_error_under_mpi_is_one_line(tmp_path) -> None:
    run = hypoflow(
        "run",
        *RUN_CASE,
        "--d",
        "0.05",
        "--steps",
        "2",
        "--out",
        str(tmp_path / "run"),
        mpi=2,
        timeout=300,
    )
    assert run.returncode != 0
    errors = error_lines(run)
    assert len(errors) == 1 and errors[0].startswith("hypoflow run: error: step 1")


def test_json_is_one_strict_document_whatever_petsc_prints() -> None:
    """A PETSc monitor writes to stdout; with --json it goes to stderr and stdout parses."""
    run = hypoflow("solve", "--medium", "viscous", "--h", "0.3", "--json", "-hypoflow_snes_monitor")
    assert run.returncode == 0, run.stderr
    result = json.loads(
        run.stdout, parse_constant=lambda name: pytest.fail(f"non-strict JSON: {name}")
    )
    assert result["converged"] and "SNES Function norm" in run.stderr


def test_strict_json_writes_null_for_non_finite_numbers() -> None:
    from hypoflow.support import strictjson

    text = strictjson.dumps(
        {"k": float("nan"), "rows": [np.float64(1.5), float("inf")], "n": np.int64(3)}
    )
    assert json.loads(text) == {"k": None, "rows": [1.5, None], "n": 3}


def test_petsc_option_twice_or_without_its_value_is_warned_about() -> None:
    """PETSc takes the last of an option given twice, and ignores a value option given without
    one: each is said, once; a flag (a monitor) is not."""
    warnings = petsc_option_warnings(
        [
            "--h",
            "0.3",
            "-hypoflow_snes_rtol",
            "1e-8",
            "-hypoflow_snes_rtol",
            "1e-9",
            "-hypoflow_snes_max_it",
            "-hypoflow_snes_monitor",
        ]
    )
    assert len(warnings) == 2, warnings
    assert "-hypoflow_snes_rtol" in warnings[0] and "1e-9" in warnings[0]
    assert "-hypoflow_snes_max_it" in warnings[1] and "without a value" in warnings[1]
    assert petsc_option_warnings(["-hypoflow_snes_monitor", "-hypoflow_ksp_type", "gmres"]) == []


def test_petsc_option_warnings_are_one_line_each() -> None:
    run = hypoflow(
        "solve",
        "--medium",
        "viscous",
        "--h",
        "0.3",
        "--json",
        "-hypoflow_snes_max_it",
        "-hypoflow_snes_rtol",
        "1e-9",
        "-hypoflow_snes_rtol",
        "1e-10",
    )
    assert run.returncode == 0, run.stderr
    json.loads(run.stdout)
    lines = error_lines(run)
    assert len(lines) == 2 and all(": warning: PETSc option -hypoflow_snes_" in x for x in lines)


@pytest.mark.mpi
@pytest.mark.parametrize(
    "args",
    [
        ["steady"],
        ["element", "--material", "karlsruhe", "--test", "triaxial", "--strain", "0.1"]
        + ["--void-ratio0", "0.6"],
    ],
    ids=["steady", "element"],
)
def test_every_command_prints_once_under_mpirun(args: list[str]) -> None:
    """Every rank computes, rank 0 alone prints: one JSON document, and the text once."""
    document = hypoflow(*args, "--json", mpi=2, timeout=300)
    assert document.returncode == 0, document.stderr[-2000:]
    assert len(document.stdout.splitlines()) == 1
    json.loads(document.stdout)
    text = hypoflow(*args, mpi=2, timeout=300)
    serial = hypoflow(*args, timeout=300)
    assert text.returncode == 0 == serial.returncode, text.stderr[-2000:]
    assert len(text.stdout.splitlines()) == len(serial.stdout.splitlines())
