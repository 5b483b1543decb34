"""Serial and `mpirun -n 2` give the same k (1e-10 relative)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from mpi_case_a import case_a_k


@pytest.mark.mpi
def test_serial_equals_two_ranks() -> None:
    script = Path(__file__).with_name("mpi_case_a.py")
    run = subprocess.run(["mpirun", "-n", "2", sys.executable, str(script)], capture_output=True, text=True,
                         timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    parallel = json.loads(run.stdout.strip().splitlines()[-1])
    assert parallel["ranks"] == 2
    serial = case_a_k()
    for medium, k in serial.items():
        assert parallel[medium] == pytest.approx(k, rel=1e-10)
