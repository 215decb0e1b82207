"""``tensegrity-mj workspace``: the poses a design's tendons can hold: ranges, slices, volume."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

OUTPUTS = ("workspace.json",)


def _settings(args: argparse.Namespace):
    from ...errors import TensegrityError
    from ...workspace import ALL_TENDONS, WorkspaceSettings

    text = str(args.active).strip()
    try:
        active = ALL_TENDONS if text.lower() == "all" else tuple(int(x) for x in text.split(","))
    except ValueError:
        raise TensegrityError(
            f"--active must be all or comma-separated tendon numbers 1..12, got {text!r}"
        ) from None
    return WorkspaceSettings(
        active=active,
        t_min=args.t_min,
        t_max=args.t_max,
        clearance=args.clearance,
        accel=args.accel,
        ang_accel=math.radians(args.ang_accel),
    )


def _cmd(args: argparse.Namespace) -> int:
    from ... import workspace as ws
    from ...errors import TensegrityError
    from ...io import reserved, write_text_atomic
    from ...outputs.workspace_figures import FIGURES, workspace_figures
    from ...studies.sweep import check_executor
    from ..main import design_from_args

    settings = _settings(args)
    check_executor(args.executor, args.workers, args.scheduler)
    design = design_from_args(args)
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise TensegrityError(f"output {str(out)!r} must be a folder")
    with reserved(*(out / name for name in OUTPUTS + FIGURES)) as (json_file, *pictures):
        executor = ws.Executor(args.executor, args.workers, args.scheduler)
        report = ws.measure(
            design, settings, executor, slice_points=ws.SLICE_POINTS, volume_cell=ws.VOLUME_CELL
        )
        data = report.as_json(command=args.invocation)  # no wall time: identical inputs, same file
        write_text_atomic(json_file, json.dumps(data, indent=2) + "\n")
        workspace_figures(report, pictures, command=args.invocation)
    if args.json:
        print(json.dumps(data, indent=2))
    else:
        _print_table(data, out, report.seconds)
    return 0


def _print_table(data: dict, out: Path, seconds: float) -> None:
    s = data["settings"]
    act = s["active"]
    print(
        f"workspace of {'all twelve' if len(act) == 12 else 'active ' + ','.join(map(str, act))} "
        f"(T in [{s['t_min']:g}, {s['t_max']:g}] N, bar axes >= {s['clearance']:g} m apart); "
        f"beside it {data['compared']['active']}"
    )
    for axis, r in data["ranges"].items():
        unit = "deg" if axis in ("psi", "phi", "theta") else "m"
        other = data["compared"]["ranges"][axis]
        print(
            f"  {axis:5s} {r['lower']:+9.4f} ({r['lower_limit']}) .. {r['upper']:+9.4f} "
            f"({r['upper_limit']}) {unit}   compared: {other['lower']:+.4f} .. "
            f"{other['upper']:+.4f}"
        )
    print(
        f"  reachable volume at q_g's orientation: {data['volume_m3']:.4g} m^3 "
        f"(compared: {data['compared']['volume_m3']:.4g} m^3)"
    )
    rate = data["poses_checked"] / seconds
    print(
        f"{data['poses_checked']} poses in {seconds:.1f} s ({rate:.0f} poses/s); wrote "
        f"{out}/workspace.json, workspace_xy.png, workspace_roll_pitch.png, "
        "workspace_x_pitch.png"
    )


def _options() -> tuple:
    from ...checks import cli_number
    from ..parsing import option

    return (
        option(
            "--active",
            default="all",
            metavar="LIST|all",
            help="tendons the controller commands (six or more; the others keep their "
            "prestress rest lengths), or all",
        ),
        option("--t-min", type=cli_number("N"), default=50.0, metavar="N", help="least tension, N"),
        option(
            "--t-max", type=cli_number("N"), default=10000.0, metavar="N", help="largest tension, N"
        ),
        option(
            "--clearance",
            type=cli_number("m"),
            default=0.2,
            metavar="M",
            help="least distance between bar axes, m",
        ),
        option(
            "--accel",
            type=cli_number("m/s^2"),
            default=0.0,
            metavar="A",
            help="linear acceleration envelope, per axis, m/s^2",
        ),
        option(
            "--ang-accel",
            type=cli_number("deg/s^2"),
            default=0.0,
            metavar="B",
            help="angular acceleration envelope, per cabin axis, deg/s^2",
        ),
        option(
            "--executor",
            default="local",
            metavar="local|dask",
            help="process pool or a Dask cluster",
        ),
        option(
            "--scheduler", default=None, metavar="ADDRESS", help="Dask scheduler (tcp://host:port)"
        ),
        option(
            "--workers",
            type=int,
            default=None,
            metavar="N",
            help="worker processes (local pool or new Dask cluster; default every core)",
        ),
        option(
            "-o",
            "--output",
            required=True,
            metavar="DIR",
            help="folder for workspace.json and the slices' PNGs",
        ),
        option("--json", action="store_true", help="print the JSON report"),
    )


def register(sub, add_design_arguments) -> None:
    from ..parsing import add_subcommand

    add_subcommand(
        sub,
        "workspace",
        func=_cmd,
        help="poses the tendons can hold: ranges per axis, slices, volume",
        description="The wrench-feasible workspace of a design at rest (analytic rigid model): "
        "every tendon between --t-min and --t-max, bar axes at least --clearance "
        "apart, with an optional acceleration envelope (every corner). Per axis of q: "
        "the first exit from q_g and the constraint that binds there (0.05 deg and 1 "
        "mm grid, bisected); slices X-Y at three heights, roll-pitch and X-pitch, the "
        "paper's six beside all twelve; the reachable volume at q_g's orientation. "
        "Writes workspace.json and three PNGs into the folder.",
        examples=(
            "tensegrity-mj workspace -o ws",
            "tensegrity-mj workspace --active 1,2,3,4,5,6 -o ws-six --json",
            "tensegrity-mj workspace --accel 2 --ang-accel 20 --alpha 55 -o ws-accel",
        ),
        options=_options(),
        design_arguments=add_design_arguments,
    )
