"""`tensegrity-mj score TRAJ.csv --case NAME [--data DIR] [--kind K --dt S | --tolerance TOL] [--json]`."""

from __future__ import annotations

import argparse
import json
import math


def _run(args: argparse.Namespace) -> int:
    from validation.reference_data import DATA_CASES, compute_case, load_case, score, trajectory_from_csv

    from ...errors import TensegrityError
    from ...model.design import Design

    if args.case not in DATA_CASES:
        raise TensegrityError(f"unknown case {args.case!r}: choose one of {', '.join(DATA_CASES)}")
    traj = trajectory_from_csv(args.trajectory)
    if args.data:
        ref = load_case(args.data, args.case)
        design = ref["design"]
    else:
        design = Design.paper()
        ref = compute_case(design, args.case)
    result = score(traj, args.case, ref, design, kind=args.kind, dt=args.dt, tolerance=args.tolerance,
                   precision=args.precision)
    if args.json:
        print(json.dumps(result, indent=2, default=float))
    else:
        for key, value in result.items():
            if isinstance(value, float):
                value = f"{value:.6g}" if math.isfinite(value) else str(value)
            print(f"{key:28s} {value}")
    return 0 if result["pass"] is not False else 1


def register(sub, add_design_arguments) -> None:
    p = sub.add_parser("score", help="score a trajectory (CSV) against a case's analytic reference",
                       description="The metrics, thresholds and verdicts of the validation cases for a trajectory "
                                   "from any engine: CSV with a header naming t, psi, phi, theta, X, Y, Z (and their "
                                   "rates psi_dot ... Z_dot for the energy), sampled at the reference's times. "
                                   "Thresholds need what produced it: --kind and --dt, or --tolerance. Exit 1 if a "
                                   "verdict fails.")
    p.add_argument("trajectory", metavar="TRAJ.csv", help="the trajectory to score")
    p.add_argument("--case", required=True, help="equilibrium, free_response, modes, slack or elevator")
    p.add_argument("--data", metavar="DIR", help="dataset from reference-data (default: the paper's design, computed now)")
    p.add_argument("--kind", choices=("rk4", "rk2", "rk5", "symplectic_euler"), help="the engine's one-step method")
    p.add_argument("--dt", type=float, metavar="S", help="its step (s)")
    p.add_argument("--tolerance", type=float, metavar="TOL", help="its relative tolerance, if error-controlled")
    p.add_argument("--precision", choices=("float64", "float32"), default="float64", help="its floating-point type")
    p.add_argument("--json", action="store_true", help="print JSON")
    p.set_defaults(func=_run)
