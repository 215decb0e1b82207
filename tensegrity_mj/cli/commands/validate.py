"""`tensegrity-mj validate -o DIR [--quick]`: the MuJoCo-vs-analytic validation report."""

from __future__ import annotations

import argparse
from pathlib import Path


def _run(args: argparse.Namespace) -> int:
    import sys

    from tqdm import tqdm

    from validation import run_validation

    stages = ["equilibrium", "free_response", "modes", "slack", "closed_loop", "paper_vs_rigid"]
    with tqdm(total=len(stages), desc="validate", unit="case", leave=False, disable=not sys.stderr.isatty()) as bar:
        metrics = run_validation(Path(args.output), quick=args.quick, progress=lambda name: bar.update(1))
    for case, ok in metrics["verdicts"].items():
        print(f"{case:15s} {'pass' if ok else 'FAIL'}")
    print(f"wrote {Path(args.output) / 'report.md'} and metrics.json")
    return 0 if metrics["all_pass"] else 1


def register(sub, add_design_arguments) -> None:
    p = sub.add_parser("validate", help="cross-check MuJoCo against the analytic model; write a report",
                       description="Seven cases (equilibrium, free response and convergence order, energy, small "
                                   "oscillations, slack, closed loop, paper vs rigid) on the paper's design and two "
                                   "others; writes DIR/report.md, DIR/metrics.json and figures. Exit 1 if a case fails.")
    from ..parsing import examples_epilog

    p.epilog = examples_epilog(("tensegrity-mj validate -o validation --quick", "tensegrity-mj validate -o validation"))
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="folder for the report")
    p.add_argument("--quick", action="store_true", help="paper's design only, shorter runs (seconds)")
    p.set_defaults(func=_run)
