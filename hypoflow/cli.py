"""The ``hypoflow`` command: one subcommand per computation.

Errors in the input or in a solve end the command with one line on stderr naming the parameter
and its accepted range, and exit status 2; nothing is written before the input is checked.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence

from hypoflow.errors import HypoflowError, check_range

__all__ = ["main"]


def _state_argument(text: str) -> tuple[float, float, float, float]:
    parts = text.split(",")
    if len(parts) != 4:
        raise argparse.ArgumentTypeError(
            f"expected SIGMA11_KPA,SIGMA22_KPA,SIGMA12_KPA,VOID_RATIO (got {text!r})"
        )
    try:
        return tuple(float(p) for p in parts)  # type: ignore[return-value]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected four numbers (got {text!r})") from None


def _steady(args: argparse.Namespace) -> int:
    from hypoflow.plane import HomogeneousState
    from hypoflow.steady import homogeneous_flow, paper_initial_state, solve_steady_state, steady_residual

    s33_mpa = check_range("sigma33_kpa", args.sigma33_kpa, lt=0.0) * 1e-3
    steady = solve_steady_state(args.a_over_b, s33_mpa)
    result = steady.as_dict()
    paper = paper_initial_state(s33_mpa)
    result["paper_state_residual"] = steady_residual(paper, args.a_over_b)
    if args.integrate_from is not None:
        s11, s22, s12, e = args.integrate_from
        start = HomogeneousState(s11 * 1e-3, s22 * 1e-3, s12 * 1e-3, s33_mpa, e)
        end = homogeneous_flow(start, args.a_over_b, args.strain, samples=2).states[-1]
        result["integrated_from"] = [s11, s22, s12, e]
        result["integrated_strain"] = args.strain
        result["integrated_distance"] = max(
            abs(end.sigma11_mpa - steady.state.sigma11_mpa) / abs(s33_mpa),
            abs(end.sigma22_mpa - steady.state.sigma22_mpa) / abs(s33_mpa),
            abs(end.sigma12_mpa - steady.state.sigma12_mpa) / abs(s33_mpa),
            abs(end.void_ratio - steady.state.void_ratio),
        )
    if args.json:
        print(json.dumps(result))
        return 0
    s = steady.state
    print(f"Homogeneous steady state under the Kepler flow, a/b = {args.a_over_b:g} (spec §5)")
    print(f"  sigma11 = {s.sigma11_mpa * 1e3:10.4f} kPa  ({s.sigma11_mpa / s33_mpa:.4f} sigma33)")
    print(f"  sigma22 = {s.sigma22_mpa * 1e3:10.4f} kPa  ({s.sigma22_mpa / s33_mpa:.4f} sigma33)")
    print(f"  sigma12 = {s.sigma12_mpa * 1e3:10.4f} kPa  ({s.sigma12_mpa / s33_mpa:.4f} sigma33)")
    print(f"  sigma33 = {s.sigma33_mpa * 1e3:10.4f} kPa")
    print(f"  void ratio e = {s.void_ratio:.6f}")
    print(f"  residual max|dT/dt|/|sigma33| = {steady.residual:.2e} after {steady.newton_iterations} Newton iterations")
    well_posed = "elliptic" if steady.ellipticity_min_det > 0 else "NOT strongly elliptic"
    print(f"  tangent: min_n det A(n)/sigma33^2 = {steady.ellipticity_min_det:.4g} at n = "
          f"{steady.ellipticity_normal_deg:.2f} deg from x1 ({well_posed})")
    print(f"  paper's Eq. (14) (1.25, 1.19, 0.7; e = 0.83711): steady residual {result['paper_state_residual']:.3g}")
    if args.integrate_from is not None:
        print(f"  flow from {args.integrate_from} over strain {args.strain:g}: "
              f"distance to the steady state {result['integrated_distance']:.2e}")
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors on one line (the usage itself is in ``--help``)."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="hypoflow",
        description="Granular flow with a free rigid core under complex loading (Lavrikov 2002).",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    steady = sub.add_parser(
        "steady",
        help="homogeneous steady state under the Kepler flow (spec §5)",
        description="Stress and void ratio that the homogeneous Kepler flow of the ellipse leaves "
        "unchanged (Newton on the steady equations), and whether the tangent is elliptic there.",
    )
    steady.add_argument("--a-over-b", type=float, default=1.1, help="ellipse axis ratio a/b > 1 (default 1.1)")
    steady.add_argument("--sigma33-kpa", type=float, default=-20.0,
                        help="fixed out-of-plane stress, kPa, < 0 (default -20)")
    steady.add_argument("--integrate-from", type=_state_argument, metavar="S11,S22,S12,E",
                        help="also integrate the homogeneous flow from this state (kPa, kPa, kPa, void "
                        "ratio) and report its distance to the steady state")
    steady.add_argument("--strain", type=float, default=10.0,
                        help="accumulated strain of that integration (default 10)")
    steady.add_argument("--json", action="store_true", help="print one JSON object")
    steady.set_defaults(run=_steady)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    run: Callable[[argparse.Namespace], int] = args.run
    try:
        return run(args)
    except HypoflowError as exc:
        print(f"hypoflow {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
