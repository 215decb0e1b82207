"""``tensegrity-mj serve``: the motion base as a live device, cueing a simulator's UDP stream."""

from __future__ import annotations

import argparse
import math


def _seconds(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(
            f"expected a positive, finite number of seconds, got {text!r}"
        )
    return v


def _run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ...errors import TensegrityError
    from ...live.server import ServeOptions, serve
    from ..main import design_from_args, stopped_early

    out = Path(args.output)
    if out.suffix.lower() != ".npz":
        raise TensegrityError(f"output {str(out)!r} must end in .npz")
    if args.summary_json and Path(args.summary_json).resolve() == out.resolve():
        raise TensegrityError("--summary-json must differ from the run file -o")
    options = ServeOptions(
        listen=args.listen,
        protocol=args.protocol,
        cueing=args.cueing,
        active=args.active,
        backend=args.backend,
        duration=args.duration,
        command_out=args.command_out,
        view=args.view,
        record_seconds=args.record_seconds,
    )
    s = serve(
        options, out, args.summary_json, design=design_from_args(args), command=args.invocation
    )
    lat = s["latency_ms"]
    line = (
        f"served {s['duration_flown']:.3g} s with {s['cueing']} cueing on {s['backend']} "
        f"(ended by {s['ended_by']}): {stopped_early(s['stopped_reason'])}packets received "
        f"{s['packets_received']}, rejected {s['packets_rejected']}, out of order "
        f"{s['packets_out_of_order']}, stream gaps {s['stream_gap_count']}; "
        "latency p50 / p99 / max "
        + (
            "-"
            if lat["count"] == 0
            else f"{lat['p50']:.3g} / {lat['p99']:.3g} / {lat['max']:.3g} ms"
        )
        + f"; late steps {s['late_steps']} of {s['steps']}; slack events {len(s['slack_events'])}"
    )
    print(line, flush=True)
    print(f"wrote {out}" + (f", {args.summary_json}" if args.summary_json else ""), flush=True)
    return 0


def register(sub, add_design_arguments) -> None:
    from ...live.server import BACKENDS, CUEINGS, DEFAULT_WINDOW_S, PROTOCOLS
    from ..parsing import add_subcommand, option

    add_subcommand(
        sub,
        "serve",
        func=_run,
        help="cue and fly a flight simulator's live UDP stream in real time",
        description="Listen for a flight simulator's motion (FlightGear's FGNetFDM, version 24: "
        "FlightGear's native-fdm output or JSBSim's FLIGHTGEAR output), cue it causally (classical "
        "washout, or the MPC re-planned every 40 ms) and fly the cabin with the paper's "
        "controller, one control step per plant step, paced to the wall clock. Prints "
        "'listening on udp://HOST:PORT' when ready. Bad packets are rejected and counted; with no "
        "valid packet for 0.5 s the cabin washes out to neutral until the stream returns."
        " SIGINT or SIGTERM (or --duration) ends it: the run and its summary are written and it "
        "exits 0. The run file holds the latest --record-seconds at the full rate (render and view "
        "replay it); the summary covers the whole session.",
        examples=(
            "tensegrity-mj serve --listen 127.0.0.1:5500 -o live.npz --summary-json live.json",
            "tensegrity-mj serve --listen 127.0.0.1:5500 --cueing mpc --duration 60 -o mpc.npz",
            "tensegrity-mj serve --listen 127.0.0.1:5500 --command-out 127.0.0.1:5600 -o w.npz",
        ),
        options=(
            option(
                "--listen",
                default="127.0.0.1:5500",
                metavar="HOST:PORT",
                help="where to listen for FGNetFDM; another interface than 127.0.0.1 only when "
                "named (it is logged as a warning); port 0 picks a free one (the ready line says "
                "which)",
            ),
            option("--protocol", choices=PROTOCOLS, default="flightgear", help="the packet format"),
            option("--cueing", choices=CUEINGS, default="classical", help="the motion cueing"),
            option(
                "--active",
                default=None,
                metavar="LIST",
                help="six active tendons, e.g. 1,2,3,4,5,6 (default: the saddles 1-6)",
            ),
            option(
                "--backend",
                choices=BACKENDS,
                default="mujoco",
                help="the engine that simulates the plant",
            ),
            option(
                "-o", "--output", required=True, metavar="RUN.npz", help="the run file to write"
            ),
            option("--summary-json", metavar="PATH", help="also write the summary as JSON"),
            option(
                "--duration",
                type=_seconds,
                default=None,
                metavar="S",
                help="stop after S seconds of plant time (default: run until SIGINT or SIGTERM)",
            ),
            option(
                "--command-out",
                default=None,
                metavar="HOST:PORT",
                help="send every step's 12 rest lengths, their rates and the tensions there as UDP "
                "datagrams (sequence number, timestamps; format in docs/live.md)",
            ),
            option(
                "--view",
                action="store_true",
                help="show the cabin live in MuJoCo's viewer (needs a display)",
            ),
            option(
                "--record-seconds",
                type=_seconds,
                default=DEFAULT_WINDOW_S,
                metavar="S",
                help="the run file keeps the latest S seconds at the full rate (memory taken up "
                "front)",
            ),
        ),
        design_arguments=add_design_arguments,
    )
