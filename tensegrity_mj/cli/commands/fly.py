"""`tensegrity-mj fly`: an aircraft's manoeuvre on the simulator with motion cueing; what the pilot
feels."""

from __future__ import annotations

import argparse
import json
import math

from ...errors import TensegrityError


def _finite(kind: str):
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a number ({kind}), got {text!r}") from None
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError(f"expected a finite number ({kind}), got {text!r}")
        return v

    return parse


def _run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from ...flight import cueing, manoeuvres
    from ...flight.sources import check_aircraft
    from ...io import check_writable
    from ...outputs.cued_flight import save
    from ...studies import cued_flight
    from ..main import design_from_args

    if not args.duration > 0:
        raise TensegrityError(f"--duration must be positive (s), got {args.duration:g}")
    for name, value in (("--altitude", args.altitude), ("--speed", args.speed)):
        if value is not None and not value > 0:
            raise TensegrityError(f"{name} must be positive, got {value:g}")
    check_aircraft(args.aircraft)
    manoeuvres.check(args.manoeuvre, args.aircraft)
    if args.cueing not in cueing.ALGORITHMS:
        raise TensegrityError(
            f"unknown cueing {args.cueing!r}: choose one of {', '.join(cueing.ALGORITHMS)}"
        )
    if args.cueing == "mpc":
        from ...flight.cueing_mpc import require_osqp

        require_osqp()
    out = Path(args.output)
    if out.suffix.lower() != ".npz":
        raise TensegrityError(f"output {str(out)!r} must end in .npz")
    check_writable(out)
    if args.summary_json:
        check_writable(args.summary_json)
    if (
        args.plot
    ):  # the figures' names are known: try them now, not after the flight has written the run
        from ...outputs.cued_flight_plots import figure_paths

        for path in figure_paths(args.aircraft, args.manoeuvre, args.cueing, args.plot):
            check_writable(path)
    design = design_from_args(args)
    run = cued_flight.fly(
        args.aircraft,
        args.manoeuvre,
        args.duration,
        args.cueing,
        args.backend,
        design,
        altitude=args.altitude,
        speed=args.speed,
        seed=args.seed,
        realtime=args.realtime,
        integrator=args.integrator,
    )
    record = save(run, out, args.summary_json, command=getattr(args, "invocation", None))
    if args.plot:
        from ...outputs.cued_flight_plots import flight_figures

        flight_figures(run, args.plot)
    s = run.summary()
    f_rmse = [
        s["perceived"][c]["rmse"]
        for c in ("specific_force_x", "specific_force_y", "specific_force_z")
    ]
    line = (
        f"{args.aircraft} {args.manoeuvre} with {args.cueing} cueing on {args.backend}: flew "
        f"{s['duration_flown']:.3g} s of {args.duration:g}, slack events "
        f"{len(s['slack_events'])}, min tension {s['min_tension']:.4g} N, workspace use "
        f"{s['workspace_use']['max']:.2f}, perceived specific-force RMSE "
        f"{', '.join(f'{x:.3g}' for x in f_rmse)} m/s^2"
    )
    if s["solve_time_max_s"] is not None:
        i = run.cue.info
        limit = (
            f"wall-clock budget {1e3 * i['wall_clock_budget_s']:.3g} "
            f"ms, {i['updates_over_budget']} over it"
            if i["wall_clock_budget_applied"]
            else f"at most {i['iteration_limit']} iterations"
        )
        line += (
            f", MPC updates mean {1e3 * i['solve_time_mean_s']:.3g} / p99 "
            f"{1e3 * i['solve_time_p99_s']:.3g} / max {1e3 * s['solve_time_max_s']:.3g} ms "
            f"({limit}), {i['fallbacks']} fallbacks"
        )
    w = s["vibration"]["worst"]
    if w["channel"] is not None:
        m = s["vibration"]["channels"][w["channel"]][w["band"]]
        unit = "m/s^2" if w["channel"].startswith("specific") else "deg/s"
        scale = 1.0 if unit == "m/s^2" else 180.0 / math.pi
        line += (
            f"; vibration {'within' if s['vibration']['within_target'] else 'OVER'} target, "
            f"nearest its limit {w['channel']} {w['band']}: {m['simulator'] * scale:.2g} of "
            f"{m['limit'] * scale:.2g} {unit} RMS"
        )
    if run.realtime is not None:
        rt = run.realtime
        line += (
            f"; realtime: {rt['late_chunks']} of {rt['chunks']} "
            f"chunks late (worst {1e3 * rt['worst_lag_s']:.3g} ms)"
        )
    if s["stopped_reason"]:
        line += f"; stopped: {s['stopped_reason']}"
    print(line)
    if args.json:
        print(json.dumps(record, indent=2))
    return 0


def register(sub, add_design_arguments) -> None:
    p = sub.add_parser(
        "fly",
        help="fly an aircraft's manoeuvre with motion cueing; what the pilot feels",
        description=(
            "Trim an aircraft (paper, or any the jsbsim package ships), fly a manoeuvre, turn its "
            "motion into cabin motion with a cueing algorithm, fly that in closed loop and "
            "compare what the pilot perceives (vestibular model) in the aircraft and in the "
            "simulator. JSBSim aircraft and the mpc cueing need the extra 'flight'."
        ),
    )
    from ...plants import ENGINES
    from ..parsing import examples_epilog

    p.epilog = examples_epilog(
        (
            "tensegrity-mj fly --aircraft c172p --manoeuvre turn "
            "--cueing mpc -o turn.npz --summary-json turn.json",
            "tensegrity-mj fly --aircraft A320 --manoeuvre takeoff "
            "--duration 60 --cueing classical -o t.npz --plot plots",
            "tensegrity-mj fly --aircraft paper --manoeuvre "
            "elevator --duration 4 --cueing none -o e.npz",
        )
    )
    p.add_argument(
        "--aircraft",
        default="c172p",
        metavar="NAME",
        help="paper, or a JSBSim aircraft (c172p, 737, A320...)",
    )
    p.add_argument(
        "--manoeuvre",
        required=True,
        metavar="NAME",
        help="elevator, flap, throttle, turn, climb, approach, takeoff, turbulence",
    )
    p.add_argument(
        "--duration", type=_finite("s"), default=60.0, metavar="S", help="seconds to fly"
    )
    p.add_argument("--cueing", default="classical", metavar="ALG", help="none, classical or mpc")
    p.add_argument(
        "--backend",
        choices=tuple(ENGINES),
        default="mujoco",
        help="the engine that simulates the plant",
    )
    p.add_argument(
        "--integrator",
        default=None,
        metavar="NAME",
        help=(
            "one of the engine's integrators (default: its "
            "first; analytic rk4 flies on the compiled path)"
        ),
    )
    p.add_argument(
        "--altitude",
        type=_finite("m"),
        default=None,
        metavar="M",
        help="trim altitude (default: per aircraft, e.g. c172p 1000 m, A320 3000 m)",
    )
    p.add_argument(
        "--speed",
        type=_finite("m/s"),
        default=None,
        metavar="MPS",
        help="trim true airspeed (default: per aircraft, e.g. c172p 50 m/s, A320 130 m/s)",
    )
    p.add_argument("--seed", type=int, default=1, help="turbulence seed")
    p.add_argument(
        "-o", "--output", required=True, metavar="RUN.npz", help="time histories to write"
    )
    p.add_argument("--summary-json", metavar="PATH", help="also write the summary as JSON")
    p.add_argument(
        "--plot",
        metavar="DIR",
        help="write plots (aircraft vs simulator vs perceived; workspace use) into DIR",
    )
    p.add_argument(
        "--realtime",
        action="store_true",
        help="pace the closed loop to the wall clock and give each MPC update its wall-clock "
        "budget (half its period; offline an iteration bound alone, so runs repeat exactly); "
        "report late chunks",
    )
    p.add_argument("--json", action="store_true", help="also print the summary as JSON")
    add_design_arguments(p)
    p.set_defaults(func=_run)
