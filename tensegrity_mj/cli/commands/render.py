"""``tensegrity-mj render``: fly a manoeuvre on MuJoCo and render it headless to MP4 (and GIF)."""

from __future__ import annotations

import argparse


def _cmd_render(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ...io import reserved
    from ...loop.experiments import experiment, run_experiment
    from ...outputs.render import check_options, render_experiment
    from ..main import design_from_args

    experiment(args.scenario)
    check_options(args.output, width=args.width, height=args.height, fps=args.fps, camera=args.camera,
                  duration=args.duration)
    design = design_from_args(args)
    out = Path(args.output)
    gif = [out.with_suffix(".gif")] if args.gif and out.suffix.lower() == ".mp4" else []
    with reserved(out, *gif) as outputs:  # before the flight: an unwritable output is refused first
        exp = run_experiment(args.scenario, design=design, duration=args.duration)
        stats = render_experiment(exp, outputs[0], width=args.width, height=args.height, fps=args.fps,
                                  camera=args.camera, duration=args.duration, gif=args.gif, panel=not args.no_panel,
                                  command=args.invocation)
    from ..main import stopped_early

    print(f"{args.scenario}: {stopped_early(exp.result.stop_reason)}{stats.line()}")
    print("wrote " + ", ".join(str(p) for p in stats.outputs))
    return 0


def register(sub, add_design_arguments) -> None:
    from ...loop.experiments import EXPERIMENTS
    from ...outputs.render import CAMERAS
    from ..parsing import add_subcommand, option

    add_subcommand(
        sub, "render", func=_cmd_render, help="fly a manoeuvre and render it headless to MP4/GIF",
        description="Runs the experiment on MuJoCo, then replays the recorded states at the video frame rate (EGL, "
                    "or OSMesa) with the rest lengths in force at each instant: tendons coloured by tension (red and "
                    "thin when slack), a green ghost at the desired cabin pose, and a panel of desired vs simulated "
                    "accelerations. Output .mp4 (H.264) or .gif.",
        examples=("tensegrity-mj render elevator -o elevator.mp4",
                  "tensegrity-mj render flap -o flap.mp4 --duration 2 --width 960 --height 540 --gif"),
        options=(option("scenario", metavar="SCENARIO", help=", ".join(EXPERIMENTS)),
                 option("-o", "--output", required=True, metavar="FILE.mp4", help="video to write (.mp4 or .gif)"),
                 option("--width", type=int, default=640, metavar="W", help="frame width in pixels, even"),
                 option("--height", type=int, default=360, metavar="H", help="frame height in pixels, even"),
                 option("--fps", type=float, default=30.0, metavar="F", help="frames per second"),
                 option("--camera", default="auto", metavar="NAME",
                        help=f"{', '.join(CAMERAS)} (auto: a fixed view that frames the whole run)"),
                 option("--duration", type=float, default=2.5, metavar="S",
                        help="seconds of flight to fly and render (the video ends earlier if the run stops)"),
                 option("--gif", action="store_true", help="also write a small GIF beside the MP4"),
                 option("--no-panel", action="store_true", help="3-D view only, no acceleration panel")),
        design_arguments=add_design_arguments)
