"""`tensegrity-mj validate -o DIR [--engines ...] [--engine-factory module:function] [--quick]`."""

from __future__ import annotations

import argparse
from pathlib import Path


def _run(args: argparse.Namespace) -> int:
    import sys

    from tqdm import tqdm

    from validation import run_validation
    from validation.engines import from_factory, parse_engines
    from validation.suite import CASES

    engines = parse_engines(args.engines)
    if args.engine_factory:
        engines.append(from_factory(args.engine_factory))
    total = len(engines) * (len(CASES) - 1) + 1
    with tqdm(
        total=total, desc="validate", unit="case", leave=False, disable=not sys.stderr.isatty()
    ) as bar:
        metrics = run_validation(
            Path(args.output),
            quick=args.quick,
            engines=engines,
            progress=lambda name: bar.update(1),
        )
    for name, e in metrics["engines"].items():
        print(
            f"{name:12s} "
            + "  ".join(f"{case} {'pass' if ok else 'FAIL'}" for case, ok in e["verdicts"].items())
        )
    print(f"wrote {Path(args.output) / 'report.md'} and metrics.json")
    return 0 if metrics["all_pass"] else 1


def register(sub, add_design_arguments) -> None:
    p = sub.add_parser(
        "validate",
        help="cross-check engines against the analytic model; write a report",
        description="Seven cases (equilibrium, free response and convergence order, energy, small "
        "oscillations, slack, closed loop, paper vs rigid) on the paper's design and two "
        "others, on every engine named, each integrator of it over a ladder of steps; "
        "writes DIR/report.md (the engine x case matrix, a work-precision figure), "
        "DIR/metrics.json and figures. Exit 1 if an engine misses a case.",
    )
    from ...plants import ENGINES
    from ..parsing import examples_epilog

    p.epilog = examples_epilog(
        (
            "tensegrity-mj validate -o validation --quick",
            "tensegrity-mj validate -o validation --engines all",
            "tensegrity-mj validate -o validation --engines "
            "mujoco,drake --engine-factory mypkg.engine:make",
        )
    )
    p.add_argument("-o", "--output", required=True, metavar="DIR", help="folder for the report")
    p.add_argument(
        "--quick", action="store_true", help="paper's design only, shorter runs and ladders"
    )
    p.add_argument(
        "--engines",
        default="mujoco",
        metavar="LIST",
        help=f"comma-separated engines: {', '.join(ENGINES)}, or all",
    )
    p.add_argument(
        "--engine-factory",
        metavar="MODULE:FUNCTION",
        help=(
            "add your own engine: FUNCTION(design, dt, "
            "integrator) returns a plant (docs/validation.md)"
        ),
    )
    p.set_defaults(func=_run)
