"""``tensegrity-mj render``: fly a manoeuvre on MuJoCo, or read a recorded run, and render it
headless to MP4 (and GIF)."""

from __future__ import annotations

import argparse

DEFAULT_DURATION = 2.5  #: s flown and rendered of a scenario (a run file: all of it)


def _is_run_file(target: str) -> bool:
    return target.lower().endswith(".npz")


def _cmd_render(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ...io import reserved
    from ...outputs.render import check_options, render_experiment, render_run_file
    from ..main import design_from_args, stopped_early

    run_file = _is_run_file(args.target)
    if run_file:
        from ...outputs.inputs import load_run

        load_run(args.target)  # a missing or foreign file is refused before anything is written
    else:
        from ...studies.experiments import experiment

        experiment(args.target)
    duration = args.duration if args.duration is not None or run_file else DEFAULT_DURATION
    check_options(
        args.output,
        width=args.width,
        height=args.height,
        fps=args.fps,
        camera=args.camera,
        duration=duration,
    )
    out = Path(args.output)
    gif = [out.with_suffix(".gif")] if args.gif and out.suffix.lower() == ".mp4" else []
    options = dict(
        width=args.width,
        height=args.height,
        fps=args.fps,
        camera=args.camera,
        duration=duration,
        gif=args.gif,
        panel=not args.no_panel,
        command=args.invocation,
    )
    with reserved(out, *gif) as outputs:  # before the flight: an unwritable output is refused first
        if run_file:
            stats, stop = render_run_file(args.target, outputs[0], **options), None
        else:
            from ...studies.experiments import run_experiment

            exp = run_experiment(args.target, design=design_from_args(args), duration=duration)
            stats, stop = render_experiment(exp, outputs[0], **options), exp.result.stop_reason
    print(
        f"{Path(args.target).name if run_file else args.target}: "
        f"{stopped_early(stop)}{stats.line()}"
    )
    print("wrote " + ", ".join(str(p) for p in stats.outputs))
    return 0


def register(sub, add_design_arguments) -> None:
    from ...outputs.render import CAMERAS
    from ...studies.experiments import EXPERIMENTS
    from ..parsing import add_subcommand, option

    add_subcommand(
        sub,
        "render",
        func=_cmd_render,
        help="render a manoeuvre or a recorded run headless to MP4/GIF",
        description=(
            "SCENARIO: runs the experiment on MuJoCo first. RUN.npz (written by simulate or fly): "
            "the recorded run, with the design it was flown with (the design options apply to a "
            "scenario only). The recorded states are replayed at the video frame rate (EGL, or "
            "OSMesa) with the rest lengths in force at each instant: tendons coloured by tension "
            "(red and thin when slack), a green ghost at the desired cabin pose, and a panel of "
            "desired vs simulated accelerations (a fly run: the specific force at the pilot's "
            "head, aircraft vs simulator). Output .mp4 (H.264) or .gif."
        ),
        examples=(
            "tensegrity-mj render elevator -o elevator.mp4",
            "tensegrity-mj render flap -o flap.mp4 --duration 2 --width 960 --height 540 --gif",
            "tensegrity-mj render turn.npz -o turn.mp4 --duration 20",
        ),
        options=(
            option(
                "target",
                metavar="SCENARIO|RUN.npz",
                help=f"{', '.join(EXPERIMENTS)}, or a run file",
            ),
            option(
                "-o",
                "--output",
                required=True,
                metavar="FILE.mp4",
                help="video to write (.mp4 or .gif)",
            ),
            option(
                "--width", type=int, default=640, metavar="W", help="frame width in pixels, even"
            ),
            option(
                "--height", type=int, default=360, metavar="H", help="frame height in pixels, even"
            ),
            option("--fps", type=float, default=30.0, metavar="F", help="frames per second"),
            option(
                "--camera",
                default="auto",
                metavar="NAME",
                help=f"{', '.join(CAMERAS)} (auto: a fixed view that frames the whole run)",
            ),
            option(
                "--duration",
                type=float,
                default=None,
                metavar="S",
                help=(
                    "seconds to render: of a scenario, flown first (default "
                    f"{DEFAULT_DURATION:g}; the video ends earlier if the run stops); of a run "
                    "file (default: all of it)"
                ),
            ),
            option("--gif", action="store_true", help="also write a small GIF beside the MP4"),
            option("--no-panel", action="store_true", help="3-D view only, no acceleration panel"),
        ),
        design_arguments=add_design_arguments,
    )
