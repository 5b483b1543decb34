"""Serial and `mpirun -n 2` give the same k (1e-10 relative), with either linear solver."""

from __future__ import annotations

import pytest

from helpers.cli_run import two_ranks
from helpers.mpi_case_a import case_a_k


@pytest.mark.mpi
def test_serial_equals_two_ranks() -> None:
    parallel = two_ranks("mpi_case_a.py")
    serial = case_a_k()
    for medium, k in serial.items():
        assert parallel[medium] == pytest.approx(k, rel=1e-10)
