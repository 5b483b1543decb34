"""`hypoflow paper` and `hypoflow sweep` as a user runs them; the sweep's split communicator."""

from __future__ import annotations

import json

import pytest

from hypoflow.studies.sweep import sweep_rows

from helpers.cli_run import assert_one_line_error, hypoflow

SWEEP_BASE = {"medium": "viscous", "h": 0.2}


@pytest.mark.slow
def test_paper_table_and_figures(tmp_path) -> None:
    out = tmp_path / "paper"
    run = hypoflow(
        "paper", "--out", str(out), "--medium", "viscous", "--points", "5", "--h", "0.2", "--json"
    )
    assert run.returncode == 0, run.stderr
    rows = json.loads(run.stdout)
    assert [(r["case"], r["loading"]) for r in rows] == [
        ("A", "constant-speed"),
        ("A", "kepler"),
        ("B", "constant-speed"),
        ("C", "constant-speed"),
    ]
    assert all(r["error"] is None and r["lost_euler"] == 0 and r["lost_rk4"] == 0 for r in rows)
    assert [r["cycles_rk4"] for r in rows] == [15, 15, 1, 6]
    # steps of a cycle: P/d for condition (8), 2π b/d for (1)
    assert rows[0]["steps_euler"] == round(15 * 6.601085094137697 / 0.01)
    assert rows[1]["steps_rk4"] == round(15 * 200 * 3.141592653589793)
    # Euler's chords spiral outward; RK4 keeps the orbits
    assert rows[0]["radial_drift_rk4"] < 0.1 * rows[0]["radial_drift_euler"]
    names = {p.name for p in out.iterdir()}
    assert {
        "results.json",
        "results.csv",
        "core_angle.png",
        "loading_A.png",
        "trajectories_A_viscous.png",
        "trajectories_B_viscous.png",
        "trajectories_C_viscous.png",
        "fields_A_viscous",
    } <= names
    assert (out / "fields_A_viscous" / "du.png").exists()


def test_paper_bad_media_one_line(tmp_path) -> None:
    assert_one_line_error(
        hypoflow("paper", "--out", str(tmp_path / "p"), "--medium", "sand"), "--medium"
    )
    assert list(tmp_path.iterdir()) == []


def test_paper_medium_labels() -> None:
    from hypoflow.studies.study import media_variants, medium_label, medium_tag

    choices = media_variants(["hypoplastic", "viscous"], [0.05, 0.0])
    assert choices == [("hypoplastic", 0.05), ("hypoplastic", 0.0), ("viscous", 0.0)]
    assert [medium_label(c) for c in choices] == [
        "hypoplastic l/b = 0.05",
        "hypoplastic (local)",
        "viscous",
    ]
    assert [medium_tag(c) for c in choices] == ["hypoplastic-l0.05", "hypoplastic-local", "viscous"]


@pytest.mark.mpi
def test_sweep_split_communicator_equals_serial(tmp_path) -> None:
    """Two groups of one rank each give the serial table."""
    a, r = [1.05, 1.1], [0.21, 0.3]
    serial = sweep_rows(a, r, SWEEP_BASE)
    run = hypoflow(
        "sweep",
        "--a-over-b",
        "1.05,1.1",
        "--r-over-b",
        "0.21,0.3",
        "--medium",
        "viscous",
        "--h",
        "0.2",
        "--out",
        str(tmp_path / "sweep"),
        "--json",
        mpi=2,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    parallel = json.loads(run.stdout)
    assert [(x["a_over_b"], x["r_over_b"]) for x in parallel] == [
        (x["a_over_b"], x["r_over_b"]) for x in serial
    ]
    for p, s in zip(parallel, serial, strict=True):
        assert p["error"] == s["error"]
        if s["error"] is None:
            assert p["reduction_coefficient"] == pytest.approx(
                s["reduction_coefficient"], rel=1e-12
            )
            assert p["ranks"] == 1
    assert all(x["error"] is None for x in serial)
    assert {p.name for p in (tmp_path / "sweep").iterdir()} == {
        ".hypoflow-result",
        "sweep.csv",
        "sweep.json",
        "sweep.png",
    }


def test_sweep_of_an_elliptic_core(tmp_path) -> None:
    """sweep takes the core's shape: every case's core is the ellipse, and the table and the
    figure's title say so."""
    out = tmp_path / "sweep"
    run = hypoflow(
        "sweep",
        *("--a-over-b", "1.1", "--r-over-b", "0.2,0.3", "--medium", "viscous", "--h", "0.25"),
        *("--core-shape", "ellipse", "--core-aspect", "2", "--core-angle", "30"),
        *("--out", str(out), "--json"),
    )
    assert run.returncode == 0, run.stderr[-3000:]
    rows = json.loads(run.stdout)
    assert [r["r_over_b"] for r in rows] == [0.2, 0.3]
    for row in rows:
        assert row["error"] is None
        assert (row["core_shape"], row["core_aspect"], row["core_angle_deg"]) == (
            "ellipse",
            2.0,
            30.0,
        )
    header = (out / "sweep.csv").read_text().splitlines()[0].split(",")
    assert {"core_shape", "core_aspect", "core_angle_deg"} <= set(header)


def test_sweep_title_says_the_core(tmp_path, monkeypatch) -> None:
    import hypoflow.studies.sweep as sweep

    titles = []
    monkeypatch.setattr(sweep, "plot_sweep", lambda rows, path, title: titles.append(title))
    monkeypatch.setattr(sweep, "write_table", lambda *args: None)
    base = {"medium": "viscous", "core_shape": "ellipse", "core_angle_deg": 30.0}
    sweep._write_sweep([], base, tmp_path)
    assert "elliptic core R = 2 at 30°" in titles[0]


def test_paper_passes_the_core_shape(tmp_path, monkeypatch) -> None:
    """paper --core-shape/--core-aspect/--core-angle reach every case; without them the cases
    are the study's discs (the defaults unchanged)."""
    import hypoflow.studies.paper as paper
    from hypoflow.cli.main import parse
    from hypoflow.support.errors import HypoflowError

    seen = []

    def refuse(p, comm):
        seen.append(p)
        raise HypoflowError("not solved in this test")

    monkeypatch.setattr(paper, "solve_case", refuse)
    monkeypatch.setattr(paper, "_write_study", lambda *args: None)
    args = parse(
        ["paper", "--core-shape", "ellipse", "--core-aspect", "3", "--core-angle", "45"]
        + ["--medium", "viscous", "--out", str(tmp_path / "p")]
    )
    shape = {n: getattr(args, n) for n in ("core_shape", "core_aspect", "core_angle_deg")}
    assert shape == {"core_shape": "ellipse", "core_aspect": 3.0, "core_angle_deg": 45.0}
    rows = paper.run_paper(tmp_path / "p", media=["viscous"], progress=False, **shape)
    assert len(seen) == len(rows) == 4 and all(r["error"] for r in rows)
    assert {(p.core_shape, p.core_aspect, p.core_angle_deg) for p in seen} == {
        ("ellipse", 3.0, 45.0)
    }
    default = parse(["paper", "--out", "x"])
    assert not hasattr(default, "core_shape") and not hasattr(default, "core_aspect")
    seen.clear()
    paper.run_paper(tmp_path / "q", media=["viscous"], progress=False)
    assert {(p.core_shape, p.core_aspect, p.a_over_b, p.r_over_b) for p in seen} == {
        ("circle", 1.0, 1.1, 0.21),
        ("circle", 1.0, 1.3, 0.21),
        ("circle", 1.0, 1.1, 0.4),
    }


def test_paper_refuses_cores_and_meshes_in_one_line(tmp_path) -> None:
    for option in ("--cores", "--mesh"):
        line = assert_one_line_error(
            hypoflow("paper", "--out", str(tmp_path / "p"), option, "x.toml"), option
        )
        assert "--core-shape" in line
    assert list(tmp_path.iterdir()) == []
