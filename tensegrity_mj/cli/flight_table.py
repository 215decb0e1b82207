"""``python -m tensegrity_mj.cli.flight_table --table FILE.md``: the cued flights' results table.

Flies every manoeuvre × cueing × aircraft for ``--duration`` s
(:func:`~tensegrity_mj.studies.cued_flight.table_rows`), then writes the Markdown table with
the target checks (:func:`~tensegrity_mj.outputs.cued_flight.table_markdown`) and the rows as
JSON beside it (``FILE.json``). Both outputs are checked writable before the first flight.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from ..errors import INPUT_ERRORS, TensegrityError

PROG = "python -m tensegrity_mj.cli.flight_table"


def build_parser() -> argparse.ArgumentParser:
    from ..studies.cued_flight import TABLE_AIRCRAFT

    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Fly every manoeuvre x cueing x aircraft and write the results table.",
    )
    parser.add_argument(
        "--table", required=True, metavar="FILE.md", help="Markdown table to write (JSON beside it)"
    )
    parser.add_argument(
        "--duration", type=float, default=60.0, help="seconds flown per flight (default 60)"
    )
    parser.add_argument(
        "--aircraft", default=",".join(TABLE_AIRCRAFT), help="comma-separated aircraft"
    )
    return parser


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return _run(args)
    except INPUT_ERRORS as exc:
        from .main import as_flags

        print(f"{PROG}: error: {as_flags(exc)}", file=sys.stderr)
        return 2


def _run(args) -> int:
    from ..io import check_writable, write_text_atomic
    from ..outputs.cued_flight import table_markdown
    from ..studies.cued_flight import table_rows

    if not (math.isfinite(args.duration) and args.duration > 0):
        raise TensegrityError(f"--duration must be positive and finite (s), got {args.duration!r}")
    table, rows_json = Path(args.table), Path(args.table).with_suffix(".json")
    for out in (table, rows_json):
        check_writable(out)
    rows = table_rows(
        tuple(args.aircraft.split(",")),
        duration=args.duration,
        progress=lambda r: print(
            f"{r['aircraft']} {r['manoeuvre']} {r['cueing']}: {r['wall_s']:.1f} s",
            file=sys.stderr,
            flush=True,
        ),
    )
    write_text_atomic(table, table_markdown(rows))
    write_text_atomic(rows_json, json.dumps(rows, indent=1, default=float) + "\n")
    return 0


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
