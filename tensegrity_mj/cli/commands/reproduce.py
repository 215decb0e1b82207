"""``tensegrity-mj reproduce -o DIR [--quick]``: the main job (what ``make run`` runs)."""

from __future__ import annotations

import argparse
import sys


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ..reproduce import reproduce

    record = reproduce(
        args.output,
        quick=args.quick,
        show_progress=not args.no_progress and sys.stderr.isatty(),
        command=args.invocation,
    )
    out = Path(args.output)
    width = max(len(c["name"]) for c in record["checks"])
    print(f"\nreproduce{' --quick' if args.quick else ''}: {out / 'index.md'}")
    for c in record["checks"]:
        print(f"  {'pass' if c['passed'] else 'FAIL'}  {c['name']:{width}s}  {c['detail']}")
    print(
        "  time per stage: " + ", ".join(f"{k} {v:.1f} s" for k, v in record["timings_s"].items())
    )
    failed = [c["name"] for c in record["checks"] if not c["passed"]]
    print(
        f"{len(record['checks']) - len(failed)} of {len(record['checks'])} checks pass"
        + (f"; FAILED: {', '.join(failed)}" if failed else "")
    )
    return 1 if failed else 0


def register(sub, add_design_arguments) -> None:
    from ..parsing import add_subcommand, option

    add_subcommand(
        sub,
        "reproduce",
        func=_cmd_reproduce,
        help="the main job: statics, bounds, experiments, validation, video, index.md",
        description=(
            "Everything on the paper's defaults: models, statics of both variants (Fig. 3), "
            "controller bounds, the experiments on MuJoCo (Figs 4-11), the validation report, a "
            "video, and DIR/index.md with the paper's claims beside our numbers. Exit 1 if a "
            "check fails."
        ),
        examples=("tensegrity-mj reproduce -o out", "tensegrity-mj reproduce -o out-quick --quick"),
        options=(
            option("-o", "--output", required=True, metavar="DIR", help="folder to write into"),
            option(
                "--quick",
                action="store_true",
                help="shortened runs and a small video (under a minute)",
            ),
            option(
                "--no-progress",
                action="store_true",
                help="no progress bar (it is off anyway when stderr is not a terminal)",
            ),
        ),
    )
