"""``tensegrity-mj sweep``: feasibility, clearance, largest mass and best active set over (α, δ)."""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def _cmd(args: argparse.Namespace) -> int:
    from ...checks import positive
    from ...errors import TensegrityError
    from ...io import reserved, write_text_atomic
    from ...studies import sweep as sw

    alpha = sw.parse_range(args.alpha, "--alpha")
    delta = sw.parse_range(args.delta, "--delta")
    bar_length = sw.parse_range(args.bar_length, "--bar-length")
    base_side = sw.parse_range(args.base_side, "--base-side")
    positive("--duration", args.duration, "s")
    sw.check_executor(args.executor, args.workers, args.scheduler)
    from ...studies.batch import check_backend

    check_backend(args.backend)
    if args.backend != "mujoco" and not args.closed_loop:
        raise TensegrityError(
            f"--backend {args.backend} needs --closed-loop (the statics are analytic)"
        )
    out = Path(args.output)
    if out.exists() and not out.is_dir():
        raise TensegrityError(f"output {str(out)!r} must be a folder")
    overrides = (
        ("stiffness", args.stiffness),
        ("pretension", args.pretension),
        ("mass", args.mass),
        ("inertia", tuple(args.inertia)),
        ("gravity", args.gravity),
        ("bar_radius", args.bar_radius),
    )
    points = sw.grid_points(
        alpha,
        delta,
        bar_length,
        base_side,
        overrides=overrides,
        closed_loop=args.closed_loop,
        duration=args.duration,
        backend=args.backend,
    )
    with reserved(*(out / name for name in ("sweep.csv", "sweep.json", "sweep_maps.png"))) as (
        csv_file,
        json_file,
        png,
    ):
        start = time.perf_counter()
        rows = sw.run_points(points, args.executor, workers=args.workers, scheduler=args.scheduler)
        wall = time.perf_counter() - start
        write_text_atomic(csv_file, sw.table_csv(rows))
        write_text_atomic(json_file, sw.summary_json(rows, command=args.invocation))
        sw.plot_maps(rows, alpha, delta, png, command=args.invocation)
    feas = sum(bool(r["feasible"]) for r in rows)
    print(
        f"{len(rows)} designs ({feas} feasible) on {args.executor} in "
        f"{wall:.2f} s; wrote {out}/sweep.csv, sweep.json, sweep_maps.png"
    )
    return 0


def register(sub, add_design_arguments) -> None:
    from ..parsing import add_subcommand, option

    p = add_subcommand(
        sub,
        "sweep",
        func=_cmd,
        help="design-space sweep over alpha, delta (statics, optional closed loop)",
        description=(
            "For every (alpha, delta[, bar length, base side]): feasibility (with the reason), "
            "clearance at q0, the largest cabin mass before a tendon slackens or bars touch, the "
            "best active set and its sigma_min at q_g; maps (PNG) and a CSV/JSON table. Ranges "
            "are START:STOP:N (inclusive) or one number."
        ),
        examples=(
            "tensegrity-mj sweep --alpha 40:80:9 --delta 40:80:9 -o sweep",
            "tensegrity-mj sweep --alpha 50:70:3 --delta 60 --closed-loop --duration 1 -o sweep-cl",
        ),
        options=(
            option(
                "--closed-loop",
                action="store_true",
                help="also fly the elevator onset on MuJoCo per design",
            ),
            option("--duration", type=float, default=1.5, metavar="S", help="closed-loop seconds"),
            option(
                "--backend",
                default="mujoco",
                metavar="mujoco|mujoco-warp",
                help="closed-loop engine: MuJoCo C or MuJoCo Warp (float32; the engines extra)",
            ),
            option(
                "--executor",
                default="local",
                metavar="local|dask",
                help="process pool or a Dask cluster",
            ),
            option(
                "--scheduler",
                default=None,
                metavar="ADDRESS",
                help="Dask scheduler (tcp://host:port)",
            ),
            option(
                "--workers",
                type=int,
                default=None,
                metavar="N",
                help="worker processes (local or new Dask cluster)",
            ),
            option(
                "-o",
                "--output",
                required=True,
                metavar="DIR",
                help="folder for sweep.csv, sweep.json, sweep_maps.png",
            ),
        ),
        design_arguments=add_design_arguments,
    )
    # --alpha, --delta, --bar-length and --base-side take ranges here (START:STOP:N or one number)
    for action in p._actions:
        if action.dest in ("alpha", "delta", "bar_length", "base_side"):
            action.type, action.metavar = str, "START:STOP:N"
            action.default = f"{action.default:g}"
            action.help = f"{action.dest.replace('_', ' ')} range"
