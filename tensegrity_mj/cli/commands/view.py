"""``tensegrity-mj view TARGET``: MuJoCo's interactive viewer on a model, a recorded run, or a live
flight."""

from __future__ import annotations

import argparse


def _cmd_view(args: argparse.Namespace) -> int:
    from ...outputs.viewer import resolve, view
    from ...studies.experiments import parse_active
    from ..main import design_from_args

    what = resolve(args.target)
    design = design_from_args(args) if what.kind == "scenario" else None
    info = view(
        args.target,
        design=design,
        duration=args.duration,
        active=parse_active(args.active),
        close_after=args.close_after,
        screenshot=args.screenshot,
        ui=not args.no_ui,
    )
    if args.json:
        import json

        print(json.dumps(info))
        return 0
    line = f"viewed {info['title']}: {info['frames']} frames, {info['shown_s']:.2f} s shown"
    if info["stopped"]:
        line += f"; the flight stopped: {info['stopped']}"
    print(line + (f"; wrote {info['screenshot']}" if info["screenshot"] else ""))
    return 0


def register(sub, add_design_arguments) -> None:
    from ...studies.experiments import EXPERIMENTS

    p = sub.add_parser(
        "view",
        help="open MuJoCo's interactive viewer on a model, a run or a live flight",
        description="Opens MuJoCo's viewer (a window; needs a display, e.g. Xvfb when headless). "
        "MODEL.xml: the model at its equilibrium keyframe, at rest. RUN.npz (from "
        "simulate or fly): replayed at real speed with the rest lengths recorded at each "
        "instant (a fly run also shows the specific force at the pilot's head, aircraft vs "
        "simulator). "
        f"SCENARIO ({', '.join(EXPERIMENTS)}): flown live by the paper's controller in real "
        "time. Space pauses a replay or a flight.",
    )
    from ..parsing import examples_epilog

    p.epilog = examples_epilog(
        (
            "tensegrity-mj view models/tensegrity_simulator_scene.xml",
            "tensegrity-mj view flap.npz",
            "tensegrity-mj view turn.npz --close-after 30",
            "tensegrity-mj view elevator --close-after 5 --screenshot view.png",
        )
    )
    p.add_argument("target", metavar="TARGET", help="MODEL.xml, RUN.npz or a scenario name")
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="seconds of flight of a scenario (default 3, as simulate)",
    )
    p.add_argument(
        "--active",
        default=None,
        metavar="LIST",
        help="six active tendons of a scenario (default 1,2,3,4,5,6)",
    )
    p.add_argument(
        "--close-after",
        type=float,
        default=None,
        metavar="S",
        help="close the window after S seconds of wall time (default: when you close it)",
    )
    p.add_argument(
        "--screenshot",
        default=None,
        metavar="PATH.png",
        help="save the window's 3-D view as PNG just before --close-after closes it",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print what was shown (frames, camera, final qpos) as JSON",
    )
    p.add_argument(
        "--no-ui",
        action="store_true",
        help="hide the viewer's side panels (Tab, Shift+Tab toggle them)",
    )
    add_design_arguments(p)
    p.set_defaults(func=_cmd_view)
