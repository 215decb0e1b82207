"""``tensegrity-mj score TRAJ.csv --case NAME [--data DIR]``
``[--kind K --dt S | --tolerance TOL] [--json]``."""

from __future__ import annotations

import argparse
import json
import math


def _run(args: argparse.Namespace) -> int:
    from validation.reference_data import (
        DATA_CASES,
        compute_case,
        load_case,
        score,
        trajectory_from_csv,
    )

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
    result = score(
        traj,
        args.case,
        ref,
        design,
        kind=args.kind,
        dt=args.dt,
        tolerance=args.tolerance,
        precision=args.precision,
    )
    if args.json:
        print(json.dumps(result, indent=2, default=float))
    else:
        for key, value in result.items():
            if isinstance(value, float):
                value = f"{value:.6g}" if math.isfinite(value) else str(value)
            print(f"{key:28s} {value}")
    return 0 if result["pass"] is not False else 1


def register(sub, add_design_arguments) -> None:
    from ..parsing import add_subcommand, option

    add_subcommand(
        sub,
        "score",
        func=_run,
        help="score a trajectory (CSV) against a case's analytic reference",
        description=(
            "The metrics, thresholds and verdicts of the validation cases for a trajectory from "
            "any engine: CSV with a header naming t, psi, phi, theta, X, Y, Z (and their rates "
            "psi_dot ... Z_dot for the energy), sampled at the reference's times, all of them: a "
            "trajectory that stops before the case's end fails it. Thresholds need what produced "
            "it: --kind and --dt, or --tolerance. Exit 1 if a verdict fails."
        ),
        examples=(
            "tensegrity-mj score run.csv --case free_response "
            "--data reference --kind rk4 --dt 0.001",
            "tensegrity-mj score run.csv --case slack --kind symplectic_euler --dt 0.001 --json",
        ),
        options=(
            option("trajectory", metavar="TRAJ.csv", help="the trajectory to score"),
            option(
                "--case", required=True, help="equilibrium, free_response, modes, slack or elevator"
            ),
            option(
                "--data",
                metavar="DIR",
                help="dataset from reference-data (else: the paper's design, computed now)",
            ),
            option(
                "--kind",
                choices=("rk4", "rk2", "rk5", "symplectic_euler"),
                help="the engine's one-step method",
            ),
            option("--dt", type=float, metavar="S", help="its step (s)"),
            option(
                "--tolerance",
                type=float,
                metavar="TOL",
                help="its relative tolerance, if error-controlled",
            ),
            option(
                "--precision",
                choices=("float64", "float32"),
                default="float64",
                help="its floating-point type",
            ),
            option("--json", action="store_true", help="print JSON"),
        ),
    )
