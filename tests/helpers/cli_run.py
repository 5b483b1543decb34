"""Running the `hypoflow` command as a user does, and what a clean refusal looks like."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

from helpers import script_path


def hypoflow(
    *args: str, cwd=None, mpi: int = 0, timeout: float = 600
) -> subprocess.CompletedProcess:
    """``python -m hypoflow ARGS`` (under ``mpirun -n MPI`` if given); a hang fails the test."""
    prefix = ["mpirun", "-n", str(mpi)] if mpi else []
    return subprocess.run(
        [*prefix, sys.executable, "-m", "hypoflow", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
    )


def two_ranks(script: str, *args: str) -> dict:
    """``mpirun -n 2 python tests/helpers/SCRIPT ARGS``: its last line of stdout, a JSON report (the
    scripts of the serial = parallel tests print one); a failure shows the ranks' stderr."""
    done = subprocess.run(
        ["mpirun", "-n", "2", sys.executable, str(script_path(script)), *args],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    report = json.loads(done.stdout.strip().splitlines()[-1])
    assert report["ranks"] == 2
    return report


def listing(directory: Path) -> dict[str, str]:
    """Every file and directory below ``directory`` with a digest of its contents."""
    entries = {}
    for path in sorted(Path(directory).rglob("*")):
        key = str(path.relative_to(directory))
        entries[key] = "dir" if path.is_dir() else hashlib.sha256(path.read_bytes()).hexdigest()
    return entries


def error_lines(run: subprocess.CompletedProcess) -> list[str]:
    """The lines hypoflow printed on stderr (under mpirun, without mpirun's own banner)."""
    return [line for line in run.stderr.splitlines() if line.startswith("hypoflow")]


def assert_one_line_error(run: subprocess.CompletedProcess, name: str, status: int = 2) -> str:
    """Exit ``status``, one line on stderr naming ``name``, no traceback, nothing on stdout."""
    assert run.returncode == status, (run.returncode, run.stderr[-2000:])
    lines = run.stderr.splitlines()
    assert len(lines) == 1, run.stderr
    assert name in lines[0], lines[0]
    assert "Traceback" not in run.stderr
    assert run.stdout == ""
    return lines[0]
