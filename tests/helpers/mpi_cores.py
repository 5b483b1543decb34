"""k and each core's rotation and translation for an elliptic core (R 2, φ 30°) and a
point-symmetric pair of elliptic cores (a TOML file, the first argument), both in the hypoplastic
medium at h 0.2, printed as JSON by rank 0 (run by test_jeffery.py under `mpirun -n 2`)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from mpi4py import MPI

from hypoflow.fe.case import CaseParameters, solve_case

ELLIPSE_CASE = CaseParameters(
    medium="hypoplastic", core_shape="ellipse", core_aspect=2.0, core_angle_deg=30.0, h=0.2
)

PAIR = """\
[[core]]
centre = [0.45, 0.0]
r_over_b = 0.15
aspect = 2.0
angle_deg = 30.0

[[core]]
centre = [-0.45, 0.0]
r_over_b = 0.15
aspect = 2.0
angle_deg = 30.0
"""


def write_pair(path: Path) -> Path:
    """Two cores placed point-symmetrically about the ellipse's centre: (±0.45, 0), r/b 0.15,
    aspect 2, both at 30°."""
    path.write_text(PAIR)
    return path


def pair_case(path: Path, medium: str, h: float, motion: str = "auto") -> CaseParameters:
    return CaseParameters(medium=medium, cores=str(path), h=h, core_motion=motion)


def summary_of(params: CaseParameters, comm: MPI.Comm = MPI.COMM_WORLD) -> dict:
    """k and each core's ω and translation of one solve (collective)."""
    case = solve_case(params, comm)
    s = case.summary
    out = {
        "reduction_coefficient": s.reduction_coefficient,
        "each_core": [
            {"omega": c["omega"], "translation": list(c["translation"])} for c in s.each_core
        ],
    }
    case.problem.destroy()
    return out


if __name__ == "__main__":
    comm = MPI.COMM_WORLD
    report = {
        "ellipse": summary_of(ELLIPSE_CASE, comm),
        "pair": summary_of(pair_case(Path(sys.argv[1]), "hypoplastic", 0.2), comm),
    }
    if comm.rank == 0:
        print(json.dumps({"ranks": comm.size, **report}))
