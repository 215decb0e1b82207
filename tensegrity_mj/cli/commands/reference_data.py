"""`tensegrity-mj reference-data -o DIR [design options]`: the analytic reference of every case, for
any engine."""

from __future__ import annotations

import argparse


def _run(args: argparse.Namespace) -> int:
    from validation.reference_data import write_reference_data

    from ..main import design_from_args

    design = design_from_args(args)
    written = write_reference_data(args.output, design)
    print(
        f"wrote {len(written)} files into {args.output} "
        "(README.md explains coordinates, frames and files)"
    )
    return 0


def register(sub, add_design_arguments) -> None:
    from ..parsing import add_subcommand, option

    add_subcommand(
        sub,
        "reference-data",
        func=_run,
        help="write the analytic reference of every case for engines outside Python",
        description=(
            "For each case (equilibrium, free_response, modes, slack, elevator): the initial "
            "state, the rest lengths (a schedule for the elevator replay) and the analytic "
            "solution at DOP853 tolerance 1e-13 as CSV with named columns (t, psi, phi, theta, X, "
            "Y, Z, their rates, the 12 tensions; units in the header); plus design.json, "
            "model.xml (MJCF) and a README defining coordinates and frames."
        ),
        examples=(
            "tensegrity-mj reference-data -o reference",
            "tensegrity-mj reference-data -o compact --alpha 50 --delta 45 --bar-length "
            "4 --base-side 3 --mass 80 --inertia 100 120 150 --pretension 1500",
        ),
        options=(
            option("-o", "--output", required=True, metavar="DIR", help="folder for the dataset"),
        ),
        design_arguments=add_design_arguments,
    )
