"""Command-line interface: ``tensegrity-mj SUBCOMMAND ...``.

Units at the CLI: angles in degrees, everything else SI. Any bad input ends with a
one-line ``error:`` message on stderr and exit code 2, and writes no file.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from ..checks import cli_number, positive
from ..errors import REPORTED_ERRORS, TensegrityError
from ..model.design import Design
from ..plants import ENGINES
from .parsing import Parser, VersionAction, add_subcommand, examples_epilog, option


def add_design_arguments(p: argparse.ArgumentParser) -> None:
    """The design options (paper defaults, eqs 33 and 51), shared by the subcommands that build a
    design."""
    d = Design.paper()
    g = p.add_argument_group("design (defaults: the paper's, eqs 33 and 51)")
    g.add_argument(
        "--alpha",
        type=cli_number("deg"),
        default=math.degrees(d.alpha),
        metavar="DEG",
        help="bar azimuth alpha in degrees, in (30, 90) or (210, 270)",
    )
    g.add_argument(
        "--delta",
        type=cli_number("deg"),
        default=math.degrees(d.delta),
        metavar="DEG",
        help="bar inclination delta from the vertical in degrees, in (0, 90)",
    )
    g.add_argument(
        "--bar-length",
        type=cli_number("m"),
        default=d.bar_length,
        metavar="M",
        help="bar length l in metres",
    )
    g.add_argument(
        "--base-side",
        type=cli_number("m"),
        default=d.base_side,
        metavar="M",
        help="side b of the base and cabin triangles in metres",
    )
    g.add_argument(
        "--stiffness",
        type=cli_number("N"),
        default=d.stiffness,
        metavar="N",
        help="tendon stiffness k in newtons; spring rate is k/l_r",
    )
    g.add_argument(
        "--pretension",
        type=cli_number("dimensionless"),
        default=d.pretension,
        metavar="P",
        help=(
            "pretension coefficient P (dimensionless, eq 22): the "
            "Euclidean norm of the 12 prestress tensions divided by 1 N"
        ),
    )
    g.add_argument(
        "--mass",
        type=cli_number("kg"),
        default=d.mass,
        metavar="KG",
        help="cabin (second stage) mass M_t in kg",
    )
    g.add_argument(
        "--inertia",
        type=cli_number("kg m^2"),
        nargs=3,
        default=list(d.inertia),
        metavar=("J1", "J2", "J3"),
        help="cabin principal inertia in kg m^2",
    )
    g.add_argument(
        "--gravity",
        type=cli_number("m/s^2"),
        default=d.gravity,
        metavar="G",
        help="gravitational acceleration in m/s^2",
    )
    g.add_argument(
        "--bar-radius",
        type=cli_number("m"),
        default=d.bar_radius,
        metavar="M",
        help="bar radius in metres; bars touch when closer than a diameter",
    )


def design_from_args(args: argparse.Namespace) -> Design:
    return Design.from_degrees(
        args.alpha,
        args.delta,
        bar_length=args.bar_length,
        base_side=args.base_side,
        stiffness=args.stiffness,
        pretension=args.pretension,
        mass=args.mass,
        inertia=tuple(args.inertia),
        gravity=args.gravity,
        bar_radius=args.bar_radius,
    )


def generate_command(
    design: Design,
    scene: bool | str | None = False,
    output: str = "models/tensegrity_simulator.xml",
) -> str:
    """The command line that regenerates this design's model (written into the file header): the
    design options that differ from the paper's; ``scene`` True or 'include' adds ``--scene``,
    'standalone' ``--scene standalone``."""
    from ..model.xmltext import num, nums

    ref = Design.paper()
    parts = ["tensegrity-mj generate", f"-o {output}"]
    opts = (
        ("--alpha", math.degrees(design.alpha), math.degrees(ref.alpha)),
        ("--delta", math.degrees(design.delta), math.degrees(ref.delta)),
        ("--bar-length", design.bar_length, ref.bar_length),
        ("--base-side", design.base_side, ref.base_side),
        ("--stiffness", design.stiffness, ref.stiffness),
        ("--pretension", design.pretension, ref.pretension),
        ("--mass", design.mass, ref.mass),
        ("--gravity", design.gravity, ref.gravity),
        ("--bar-radius", design.bar_radius, ref.bar_radius),
    )
    for flag, value, default in opts:
        if not math.isclose(value, default, rel_tol=1e-12):
            parts.append(f"{flag} {num(value)}")
    if design.inertia != ref.inertia:
        parts.append("--inertia " + nums(design.inertia))
    if scene:
        parts.append("--scene standalone" if scene == "standalone" else "--scene")
    return " ".join(parts)


def stopped_early(stop_reason: str | None) -> str:
    """The first words of a run's summary line when it stopped before its end (else nothing): a
    reader must not take "guarantee holds" for a whole flight that was cut short."""
    return f"STOPPED EARLY ({stop_reason}); over the part flown: " if stop_reason else ""


def _output(path: str, suffix: str):
    """Reserve ``path`` as an output file with ``suffix`` (its temporary file is made now, parents
    created): a :class:`~tensegrity_mj.io.Reservation` to use in a ``with`` block."""
    from ..io import reserve_output

    out = Path(path)
    if out.suffix.lower() != suffix:
        raise TensegrityError(f"output {str(out)!r} must end in {suffix}")
    return reserve_output(out)


# ---------------------------------------------------------------------------------------- generate
def _cmd_generate(args: argparse.Namespace) -> int:
    from ..io import reserved
    from ..model import files
    from ..model.mjcf import generate

    if Path(args.output).suffix.lower() != ".xml":
        raise TensegrityError(f"output {args.output!r} must end in .xml")
    design = design_from_args(args)
    if args.base == "stewart":  # the same-footprint hexapod (tensegrity_mj/stewart/)
        from ..stewart.mjcf import write_stewart_model

        command = generate_command(design, args.scene, str(args.output)).replace(
            "tensegrity-mj generate", "tensegrity-mj generate --base stewart", 1
        )
        print(write_stewart_model(design, args.output, args.scene, command))
        return 0
    files.refuse_foreign(args.output, args.scene)
    # The model inlines its meshes (it loads alone, from any folder); the same meshes go to
    # NAME_assets/ beside it as STL, the scene to NAME_scene.xml: every file is named for its model.
    with reserved(*files.planned_files(args.output, args.scene)) as (out, *_):
        model = generate(design, command=generate_command(design, args.scene, str(args.output)))
        written = files.write_model_files(model, out, scene=args.scene)
    meshes = [p for p in written if p.suffix == ".stl"]
    shown = [str(p) for p in written if p.suffix != ".stl"] + [
        f"{meshes[0].parent}/*.stl ({len(meshes)} meshes)"
    ]
    print(
        f"wrote {', '.join(shown)} (timestep {model.timestep:g} "
        f"s, equilibrium Z = {model.qpos_equilibrium[2]:.4f} m)"
    )
    return 0


def _cmd_design(args: argparse.Namespace) -> int:
    design = design_from_args(args)
    ps = design.prestress
    info: dict[str, Any] = {
        "design": design.as_dict(),
        "design_hash": design.digest(),
        "prestress": {
            "h0": ps.h0,
            "z0": ps.z0,
            "saddle_length": ps.saddle_length,
            "diagonal_length": ps.diagonal_length,
            "saddle_tension": ps.saddle_tension,
            "diagonal_tension": ps.diagonal_tension,
            "saddle_rest_length": ps.saddle_rest_length,
            "diagonal_rest_length": ps.diagonal_rest_length,
        },
    }
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        print(design)
        for key, value in info["prestress"].items():
            print(f"  {key:22s} {value:.6g}")
    return 0


# ---------------------------------------------------------------------------------------- trim
def _cmd_trim(args: argparse.Namespace) -> int:
    from ..flight.aircraft import Aircraft

    trim = Aircraft().trim(args.altitude, args.speed, math.radians(args.flap))
    out = {
        "altitude": trim.altitude,
        "speed": trim.speed,
        "alpha_deg": math.degrees(trim.alpha),
        "theta_deg": math.degrees(trim.alpha),
        "delta_e_deg": math.degrees(trim.delta_e),
        "delta_f_deg": math.degrees(trim.delta_f),
        "thrust": trim.thrust,
        "residual": list(trim.residual),
    }
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        print(
            f"trim at {trim.altitude:g} m, {trim.speed:g} m/s: alpha = {out['alpha_deg']:.4f} deg, "
            f"delta_e = {out['delta_e_deg']:.4f} deg, thrust = {trim.thrust:.2f} N"
        )
    return 0


# ---------------------------------------------------------------------------------------- simulate
def load_controller_factory(spec: str):
    """``module:function`` or ``path/to/file.py:function`` -> the factory
    ``function(setup) -> Controller``."""
    import importlib
    import importlib.util

    module_name, sep, func = spec.rpartition(":")
    if not sep or not module_name or not func:
        raise TensegrityError(
            f"--controller must be module:function or file.py:function, got {spec!r}"
        )
    try:
        if module_name.endswith(".py"):
            path = Path(module_name)
            if not path.is_file():
                raise TensegrityError(f"--controller: no file {module_name!r}")
            mod_spec = importlib.util.spec_from_file_location(path.stem, path)
            if mod_spec is None or mod_spec.loader is None:
                raise TensegrityError(
                    f"--controller: cannot import {module_name!r} (not a Python source file)"
                )
            module = importlib.util.module_from_spec(mod_spec)
            mod_spec.loader.exec_module(module)
        else:
            module = importlib.import_module(module_name)
    except TensegrityError:
        raise
    except Exception as exc:  # ImportError, SyntaxError, anything the module raises on import
        raise TensegrityError(
            f"--controller: cannot import {module_name!r} ({type(exc).__name__}: "
            f"{' '.join(str(exc).split())})"
        ) from None
    factory = getattr(module, func, None)
    if factory is None:
        raise TensegrityError(f"--controller: {module_name!r} has no {func!r}")
    if not callable(factory):
        raise TensegrityError(
            f"--controller: {spec!r} is not callable (a factory function(setup) -> controller)"
        )

    def checked(setup):
        try:
            return factory(setup)
        except Exception as exc:
            raise TensegrityError(
                f"--controller: {spec} raised {type(exc).__name__}: {' '.join(str(exc).split())}"
            ) from None

    return checked


def _cmd_simulate(args: argparse.Namespace) -> int:
    from ..io import check_writable, reserved
    from ..studies import experiments as ex

    ex.experiment(args.scenario)
    active = ex.parse_active(args.active, allow_all=True)
    positive("--duration", args.duration, "s")
    from ..outputs.runfile import save_run

    factory = load_controller_factory(args.controller) if args.controller else None
    design = design_from_args(args)
    suffix = ".csv" if args.output.lower().endswith(".csv") else ".npz"
    with (
        _output(args.output, suffix) as out,
        reserved(*([args.summary_json] if args.summary_json else [])) as extra,
    ):
        if args.plot:  # the figures' names are known: try the folder now, not after the flight
            for kind in ("accelerations", "controls", "forces"):
                check_writable(Path(args.plot) / f"{args.scenario}_{kind}.png")
        exp = ex.run_experiment(
            args.scenario,
            backend=args.backend,
            variant=args.model,
            design=design,
            duration=args.duration,
            active=active,
            surge=args.surge,
            on_fault=args.on_fault,
            controller_factory=factory,
            integrator=args.integrator,
        )
        summary = save_run(exp, out, extra[0] if extra else None, command=args.invocation)
    if args.plot:
        from ..outputs.plots import experiment_figures

        experiment_figures(exp, args.plot, command=args.invocation)
    holds = summary[
        "guarantee_holds"
    ]  # None: another controller than the paper's (eq 39 is not claimed)
    guarantee = "not claimed (own controller)" if holds is None else "holds" if holds else "FAILS"
    print(
        f"{args.scenario} on {args.backend}/{args.model}: {stopped_early(summary['stop_reason'])}"
        f"{summary['steps']} steps, max |q~| = {summary['max_tracking_error']:.3g}, guarantee "
        f"{guarantee}, min tension {summary['min_tension']:.4g} N, min bar distance "
        f"{summary['min_bar_distance']:.3g} m"
    )
    return 0


# ---------------------------------------------------------------------------------------- statics
def _cmd_statics(args: argparse.Namespace) -> int:
    from analytic.statics import statics_report

    design = design_from_args(args)
    report = statics_report(design, args.mass, args.model)
    if args.json:
        print(json.dumps(report, indent=2))
    else:
        print(
            f"{args.model} variant, M_t = {report['mass']:g} kg: psi_g = {report['psi_deg']:.4f} "
            f"deg, Z_g = {report['z']:.4f} m, min bar distance {report['min_bar_distance']:.4f} "
            f"m, {'stable' if report['stable'] else 'UNSTABLE'}, active set "
            f"{report['active_tendons']} (sigma_min {report['active_sigma_min']:.4g})"
        )
    return 0


def _cmd_continuation(args: argparse.Namespace) -> int:
    from analytic.statics import continuation

    from ..io import save_figure
    from ..outputs.plots import continuation_figure

    positive("--mass-max", args.mass_max, "kg")
    design = design_from_args(args)
    variants = ("rigid", "paper") if args.model == "both" else (args.model,)
    with _output(args.output, ".png") as reservation:
        results = [continuation(design, args.mass_max, v, n_steps=args.steps) for v in variants]
        out = save_figure(
            continuation_figure(results if len(results) > 1 else results[0]),
            reservation,
            design=design,
            command=args.invocation,
        )
    if args.json:
        print(
            json.dumps(
                {
                    r.variant: {k: v for k, v in r.as_dict().items() if k not in ("q", "tensions")}
                    for r in results
                },
                indent=2,
            )
        )
    else:
        for r in results:
            print(
                f"{r.variant}: {len(r.mass)} points to {r.mass[-1]:g} kg ({r.stop_reason}); "
                f"min bar distance {r.min_bar_distance.min():.4f} m; wrote {out}"
            )
    return 0


def _cmd_bounds(args: argparse.Namespace) -> int:
    from analytic.bounds import controller_bounds
    from analytic.statics import equilibrium

    from ..studies.experiments import parse_active

    design = design_from_args(args)
    active = parse_active(args.active, allow_all=True)
    paper = {"beta0": 90.0, "beta1": 700.0, "beta2": 500.0, "beta3": 40000.0}
    out = {"paper_eq52": paper}
    for variant in ("rigid", "paper") if args.model == "both" else (args.model,):
        q_g = equilibrium(design, variant=variant).q
        b = controller_bounds(design, q_g, active, variant=variant).as_dict()
        b["psi_g_deg"], b["z_g"] = math.degrees(q_g[0]), float(q_g[5])
        b["paper_values_are_valid_bounds"] = bool(
            paper["beta0"] <= b["beta0"]
            and all(paper[k] >= b[k] for k in ("beta1", "beta2", "beta3"))
        )
        out[variant] = b
    if args.json:
        print(json.dumps(out, indent=2))
    else:
        for variant, b in out.items():
            print(
                f"{variant:10s} "
                + "  ".join(f"{k} = {b[k]:.6g}" for k in ("beta0", "beta1", "beta2", "beta3"))
                + (f"  ({b['n_points']} points in {b['seconds']:.2f} s)" if "n_points" in b else "")
            )
    return 0


def _cmd_robustness_figure(args: argparse.Namespace) -> int:
    from ..outputs.plots import robustness
    from ..studies import experiments as ex

    positive("--duration", args.duration, "s")
    design = design_from_args(args)
    with _output(args.output, ".png") as reservation:
        runs = {
            name: ex.run_experiment(name, design=design, duration=args.duration, surge=args.surge)
            for name in ("robust-nominal", "robust-plus", "robust-minus")
        }
        out = robustness(runs, reservation, command=args.invocation)
    for name, exp in runs.items():
        s = exp.summary()
        rel = s["rms_accel_error_relative"]["Z"]
        print(
            f"{name}: {stopped_early(s['stop_reason'])}max |q~| = {s['max_tracking_error']:.3g}, "
            f"heave rms error / peak = {'n/a' if rel is None else f'{rel:.3g}'}, min tension "
            f"{s['min_tension']:.4g} N, slack events {len(s['slack_events'])}"
        )
    print(f"wrote {out}")
    return 0


ROOT_DESCRIPTION = (
    "The tensegrity flight simulator of Sultan, Corless and Skelton in MuJoCo: its model, the "
    "robust tracking controller flying the paper's manoeuvres, and an independent analytic model "
    "that cross-checks the engine. Angles in degrees at the command line, everything else SI. Bad "
    "input ends in a one-line error and exit code 2, and writes no file. 'tensegrity-mj "
    "SUBCOMMAND --help' describes each subcommand."
)
ROOT_EXAMPLES = (
    "tensegrity-mj generate -o models/tensegrity_simulator.xml --scene",
    "tensegrity-mj simulate elevator -o elevator.npz --plot figures",
    "tensegrity-mj reproduce -o out --quick",
)
OUTPUT = "-o", "--output"
JSON = option("--json", action="store_true", help="print one JSON object")
SURGE = option(
    "--surge",
    choices=("cabin", "paper"),
    default="cabin",
    help="surge along the cabin's forward axis, or along e1 as eq 49 prints",
)


def _model_and_statics_commands() -> list[dict]:
    return [
        dict(
            name="generate",
            func=_cmd_generate,
            help="write the MJCF model of a design, its scene and meshes",
            description=(
                "Write a self-contained MuJoCo model (MJCF) of a design: bars, 12 pull-only "
                "tendons, keyframes 'prestress' and 'equilibrium'; with --scene also "
                "NAME_scene.xml (floor, sky, lights); the meshes as STL in NAME_assets/. Every "
                "file is named for its model."
            ),
            examples=(
                "tensegrity-mj generate -o models/tensegrity_simulator.xml --scene",
                "tensegrity-mj generate -o light.xml --mass "
                "100 --inertia 200 260 330 --scene standalone",
                "tensegrity-mj generate --base stewart -o models/stewart_platform.xml --scene",
            ),
            options=(
                option(
                    *OUTPUT, required=True, metavar="NAME.xml", help="model file to write (.xml)"
                ),
                option(
                    "--scene",
                    nargs="?",
                    const="include",
                    choices=("include", "standalone"),
                    default=None,
                    help=(
                        "also write NAME_scene.xml: 'include' (when given alone) includes "
                        "NAME.xml beside it, 'standalone' is one self-contained file"
                    ),
                ),
                option(
                    "--base",
                    choices=("tensegrity", "stewart"),
                    default="tensegrity",
                    help="the motion base: the tensegrity, or a Stewart platform of the "
                    "design's footprint (docs/stewart.md)",
                ),
            ),
            design_arguments=add_design_arguments,
        ),
        dict(
            name="design",
            func=_cmd_design,
            help="print a design and its prestressable configuration",
            description=(
                "Print the design, its prestressable configuration q0 and rest lengths (eqs 16-25)."
            ),
            examples=("tensegrity-mj design --json", "tensegrity-mj design --alpha 50 --delta 45"),
            options=(JSON,),
            design_arguments=add_design_arguments,
        ),
        dict(
            name="trim",
            func=_cmd_trim,
            help="trim the aircraft in level flight",
            description=(
                "Level-flight trim of the paper's aircraft (eqs 44-47, App. C): angle of attack, "
                "elevator and thrust. The paper's two flight conditions: 3000 m at 86.4 m/s "
                "(elevator and robustness manoeuvres) and 100 m at 74.8 m/s (flap and throttle); "
                "both trim at delta_e0 = -1.34 deg, T_r0 = 1479 N. Altitude in m, speed in m/s, "
                "angles printed in degrees."
            ),
            examples=(
                "tensegrity-mj trim --altitude 3000 --speed 86.4",
                "tensegrity-mj trim --altitude 100 --speed 74.8",
            ),
            options=(
                option(
                    "--altitude",
                    type=cli_number("m"),
                    required=True,
                    metavar="M",
                    help="altitude in metres",
                ),
                option(
                    "--speed",
                    type=cli_number("m/s"),
                    required=True,
                    metavar="MPS",
                    help="airspeed in m/s",
                ),
                option(
                    "--flap",
                    type=cli_number("deg"),
                    default=0.0,
                    metavar="DEG",
                    help="flap deflection, deg",
                ),
                JSON,
            ),
        ),
        dict(
            name="statics",
            func=_cmd_statics,
            help="equilibrium, stiffness, clearance and active set (analytic model)",
            description=(
                "Statics of a design with the analytic model: feasible equilibrium under "
                "gravity, stiffness eigenvalues, bar clearance, the best six active tendons."
            ),
            examples=("tensegrity-mj statics", "tensegrity-mj statics --model paper --json"),
            options=(
                option(
                    "--model", choices=("rigid", "paper"), default="rigid", help="analytic variant"
                ),
                JSON,
            ),
            design_arguments=add_design_arguments,
        ),
        dict(
            name="continuation",
            func=_cmd_continuation,
            help="equilibria versus cabin mass (Fig. 3)",
            description=(
                "Continuation of the feasible equilibrium in M_t from 0 (Newton steps), "
                "stopping when a tendon goes slack or bars touch; writes a Fig. 3-style PNG."
            ),
            examples=(
                "tensegrity-mj continuation -o fig3.png",
                "tensegrity-mj continuation -o fig3.png --mass-max 300",
            ),
            options=(
                option(
                    "--model",
                    choices=("rigid", "paper", "both"),
                    default="both",
                    help="analytic variant(s)",
                ),
                option(
                    "--mass-max",
                    type=cli_number("kg"),
                    default=200.0,
                    metavar="KG",
                    help="largest cabin mass, kg",
                ),
                option("--steps", type=int, default=50, metavar="N", help="continuation steps"),
                option(*OUTPUT, required=True, metavar="FIG.png", help="figure to write"),
                option("--json", action="store_true", help="print the branch as JSON"),
            ),
            design_arguments=add_design_arguments,
        ),
        dict(
            name="bounds",
            func=_cmd_bounds,
            help="controller bounds beta0..beta3 on the paper's grid (eq 40)",
            description=(
                "beta0..beta3 of eq 40 over the paper's grid of D x Delta (5 deg, "
                "b/6, 2 kg over [90, 190] kg), next to the paper's eq 52 values."
            ),
            examples=(
                "tensegrity-mj bounds",
                "tensegrity-mj bounds --model rigid --json",
                "tensegrity-mj bounds --active all",
            ),
            options=(
                option(
                    "--model",
                    choices=("rigid", "paper", "both"),
                    default="both",
                    help="analytic variant(s)",
                ),
                option(
                    "--active",
                    default=None,
                    metavar="LIST|all",
                    help="six active tendons (default 1,2,3,4,5,6), or all: every tendon "
                    "active, no passive term in F (beta3 bounds the mass uncertainty "
                    "alone)",
                ),
                JSON,
            ),
            design_arguments=add_design_arguments,
        ),
    ]


def _flight_commands() -> list[dict]:
    from ..studies.experiments import DEFAULT_DURATION, EXPERIMENTS

    duration = option(
        "--duration",
        type=cli_number("s"),
        default=DEFAULT_DURATION,
        metavar="S",
        help="seconds to fly",
    )
    return [
        dict(
            name="simulate",
            func=_cmd_simulate,
            help="fly one of the paper's experiments in closed loop",
            description=(
                "Closed-loop flight of an experiment: the robust controller (or your own, "
                "--controller) writes rest lengths into the plant every step. Saves time "
                "histories (npz or CSV) and a summary; a run that stops early (the desired motion "
                "leaves the design domain D) says so first."
            ),
            examples=(
                "tensegrity-mj simulate elevator -o elevator.npz",
                "tensegrity-mj simulate flap --backend analytic "
                "--duration 2 -o flap.csv --plot figures",
                "tensegrity-mj simulate throttle --backend "
                "drake --integrator runge_kutta2 -o throttle.npz",
                "tensegrity-mj simulate elevator -o lf.npz --controller "
                "docs/examples/linear_feedback.py:make_controller",
                "tensegrity-mj simulate elevator --active all -o elevator_all.npz",
            ),
            options=(
                option(
                    "scenario",
                    choices=list(EXPERIMENTS),
                    metavar="SCENARIO",
                    help=", ".join(EXPERIMENTS),
                ),
                option(
                    "--backend",
                    choices=tuple(ENGINES),
                    default="mujoco",
                    help="the engine that simulates the plant (docs/engines.md)",
                ),
                option(
                    "--integrator",
                    default=None,
                    metavar="NAME",
                    help="one of the engine's integrators (default: the engine's first; "
                    + "; ".join(f"{n}: {', '.join(e.integrators)}" for n, e in ENGINES.items())
                    + ")",
                ),
                option(
                    "--model",
                    choices=("rigid", "paper"),
                    default="rigid",
                    help=(
                        "structure: rigid (every engine) or paper "
                        "(Appendix A as printed: analytic only)"
                    ),
                ),
                duration,
                option(
                    "--active",
                    default=None,
                    metavar="LIST|all",
                    help="six active tendons, e.g. 1,2,3,4,5,6 (default: the saddles "
                    "1-6), or all: every tendon commanded through a tension distribution "
                    "(50 N <= T <= 10 kN)",
                ),
                SURGE,
                option(
                    "--on-fault",
                    choices=("record", "stop"),
                    default="record",
                    help="record faults and go on (divergence always stops), or stop at the first",
                ),
                option(
                    *OUTPUT,
                    required=True,
                    metavar="RUN.npz",
                    help=(
                        "time histories to write: .npz (arrays with their "
                        "column names) or .csv (named columns with units)"
                    ),
                ),
                option("--summary-json", metavar="PATH", help="also write the summary as JSON"),
                option("--plot", metavar="DIR", help="write Figs 4-10 style plots into DIR"),
                option(
                    "--controller",
                    metavar="MODULE:FUNCTION",
                    default=None,
                    help=(
                        "fly your own controller instead of the paper's: FUNCTION(setup) returns "
                        "a controller (reading, desired) -> TendonCommand; MODULE may be a .py "
                        "file, e.g. docs/examples/linear_feedback.py:make_controller "
                        "(docs/controllers.md)"
                    ),
                ),
                option(
                    "--debug",
                    action="store_true",
                    default=argparse.SUPPRESS,
                    help=(
                        "on an error (e.g. your controller raising), "
                        "print its traceback before the one-line message"
                    ),
                ),
            ),
            design_arguments=add_design_arguments,
        ),
        dict(
            name="robustness-figure",
            func=_cmd_robustness_figure,
            help="Fig. 11: nominal controller on the nominal and +/-50%% cabins",
            description=(
                "Runs robust-nominal, robust-plus and robust-minus on MuJoCo and "
                "overlays their vertical accelerations on the desired one (Fig. 11)."
            ),
            examples=("tensegrity-mj robustness-figure -o fig11.png",),
            options=(
                option(*OUTPUT, required=True, metavar="FIG.png", help="figure to write"),
                duration,
                SURGE,
            ),
            design_arguments=add_design_arguments,
        ),
    ]


def build_parser() -> argparse.ArgumentParser:
    """The CLI: the subcommands above (data, one dict each) and those of :mod:`.commands`."""
    import importlib

    from .commands import COMMAND_MODULES

    parser = Parser(
        prog="tensegrity-mj", description=ROOT_DESCRIPTION, epilog=examples_epilog(ROOT_EXAMPLES)
    )
    parser.add_argument("--version", action=VersionAction)
    parser.add_argument(
        "--debug",
        action="store_true",
        help="on an error, print its traceback before the one-line message "
        "(e.g. your controller's)",
    )
    sub = parser.add_subparsers(
        dest="command", required=True, parser_class=Parser, metavar="SUBCOMMAND"
    )
    for spec in _model_and_statics_commands() + _flight_commands():
        add_subcommand(sub, **spec)
    for name in COMMAND_MODULES:
        importlib.import_module(f".commands.{name}", __package__).register(
            sub, add_design_arguments
        )
    return parser


def main(argv: list[str] | None = None) -> int:
    from ..io import Terminated, sigterm_as_interrupt
    from ..provenance import cli_command

    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    args.invocation = cli_command(argv)  # recorded by every output this command writes
    try:
        # SIGTERM unwinds like Ctrl-C: temporary files go on the way out
        with sigterm_as_interrupt():
            return int(args.func(args) or 0)
    # bad input (ours or the analytic model's), or a run that could not go on
    except REPORTED_ERRORS as exc:
        if getattr(args, "debug", False):
            import traceback

            traceback.print_exception(exc, file=sys.stderr)
        print(f"tensegrity-mj {args.command}: error: {as_flags(exc)}", file=sys.stderr)
        return 2
    except Terminated:
        print(
            f"tensegrity-mj {args.command}: terminated (SIGTERM); no partial output was written",
            file=sys.stderr,
        )
        return 128 + 15  # the shell's code for a process ended by SIGTERM
    except KeyboardInterrupt:
        print(
            f"tensegrity-mj {args.command}: interrupted; no partial output was written",
            file=sys.stderr,
        )
        return 130
    except BrokenPipeError:  # stdout closed early (e.g. piped into head): not an error of ours
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (
        OSError
    ) as exc:  # the machine refused something (a file, a folder): still one line, no traceback
        where = f" {exc.filename!r}" if exc.filename else ""
        print(
            f"tensegrity-mj {args.command}: error: {exc.strerror or type(exc).__name__}{where}",
            file=sys.stderr,
        )
        return 2
    except (ImportError, RuntimeError) as exc:
        if not _raised_while_importing(exc):
            raise
        # a package that cannot be loaded here (missing, or refusing the environment, e.g.
        # MUJOCO_GL=bogus)
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(
            f"tensegrity-mj {args.command}: error: cannot load a dependency: {first} "
            "(check the installed packages and MUJOCO_GL)",
            file=sys.stderr,
        )
        return 2


def as_flags(exc: BaseException) -> str:
    """An error's message as the command line says it: the library names the parameters an error is
    about (``errors.about``: ``close_after must be positive``), the CLI the flags that set them
    (``--close-after must be positive``)."""
    import re

    text = str(exc)
    for name in getattr(exc, "parameters", ()):
        text = re.sub(rf"(?<![\w-]){re.escape(name)}(?![\w-])", "--" + name.replace("_", "-"), text)
    return text


def _raised_while_importing(exc: BaseException) -> bool:
    """Whether ``exc`` came out of an import statement (a module failing to load), not out of our
    code's logic."""
    tb = exc.__traceback__
    while (
        tb is not None
    ):  # a frame running a module's body: the error came from loading that module
        if tb.tb_frame.f_code.co_name == "<module>":
            return True
        tb = tb.tb_next
    return isinstance(exc, ImportError)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
