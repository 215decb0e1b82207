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

from .design import Design
from .errors import TensegrityError


class _Parser(argparse.ArgumentParser):
    """argparse with one-line errors (no usage dump) and exit code 2."""

    def error(self, message: str):  # noqa: D401 (argparse API)
        self.exit(2, f"{self.prog}: error: {message}\n")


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


def add_design_arguments(p: argparse.ArgumentParser) -> None:
    """The design options shared by every subcommand (paper defaults, eqs 33 and 51)."""
    d = Design.paper()
    g = p.add_argument_group("design (defaults: the paper's, eqs 33 and 51)")
    g.add_argument("--alpha", type=_finite("deg"), default=math.degrees(d.alpha), metavar="DEG",
                   help="bar azimuth alpha in degrees, in (30, 90) or (210, 270) (default %(default)g)")
    g.add_argument("--delta", type=_finite("deg"), default=math.degrees(d.delta), metavar="DEG",
                   help="bar inclination delta from the vertical in degrees, in (0, 90) (default %(default)g)")
    g.add_argument("--bar-length", type=_finite("m"), default=d.bar_length, metavar="M",
                   help="bar length l in metres (default %(default)g)")
    g.add_argument("--base-side", type=_finite("m"), default=d.base_side, metavar="M",
                   help="side b of the base and cabin triangles in metres (default %(default)g)")
    g.add_argument("--stiffness", type=_finite("N"), default=d.stiffness, metavar="N",
                   help="tendon stiffness k in newtons; spring rate is k/l_r (default %(default)g)")
    g.add_argument("--pretension", type=_finite("dimensionless"), default=d.pretension, metavar="P",
                   help="pretension coefficient P, the norm of the 12 prestress tensions in N (default %(default)g)")
    g.add_argument("--mass", type=_finite("kg"), default=d.mass, metavar="KG",
                   help="cabin (second stage) mass M_t in kg (default %(default)g)")
    g.add_argument("--inertia", type=_finite("kg m^2"), nargs=3, default=list(d.inertia), metavar=("J1", "J2", "J3"),
                   help="cabin principal inertia in kg m^2 (default %(default)s)")
    g.add_argument("--gravity", type=_finite("m/s^2"), default=d.gravity, metavar="G",
                   help="gravitational acceleration in m/s^2 (default %(default)g)")
    g.add_argument("--bar-radius", type=_finite("m"), default=d.bar_radius, metavar="M",
                   help="bar radius in metres; bars touch when closer than a diameter (default %(default)g)")


def design_from_args(args: argparse.Namespace) -> Design:
    return Design.from_degrees(
        args.alpha, args.delta, bar_length=args.bar_length, base_side=args.base_side, stiffness=args.stiffness,
        pretension=args.pretension, mass=args.mass, inertia=tuple(args.inertia), gravity=args.gravity,
        bar_radius=args.bar_radius)


# ---------------------------------------------------------------------------------------- generate
def _cmd_generate(args: argparse.Namespace) -> int:
    from .io import check_writable, write_text_atomic
    from .mjcf import default_command, generate

    out = Path(args.output)
    if out.suffix.lower() != ".xml":
        raise TensegrityError(f"output {str(out)!r} must end in .xml")
    if args.scene and out.name == "scene.xml":
        raise TensegrityError("with --scene the model cannot be named scene.xml (the scene is written beside it)")
    design = design_from_args(args)
    check_writable(out)
    model = generate(design, command=default_command(design, args.scene, str(args.output)))
    write_text_atomic(out, model.xml)
    written = [str(out)]
    if args.scene:
        scene = out.with_name("scene.xml")
        write_text_atomic(scene, model.scene_xml(out.name))
        written.append(str(scene))
    print(f"wrote {', '.join(written)} (timestep {model.timestep:g} s, equilibrium Z = {model.qpos_equilibrium[2]:.4f} m)")
    return 0


def _cmd_design(args: argparse.Namespace) -> int:
    design = design_from_args(args)
    ps = design.prestress
    info = {
        "design": design.as_dict(), "design_hash": design.digest(),
        "prestress": {"h0": ps.h0, "z0": ps.z0, "saddle_length": ps.saddle_length,
                      "diagonal_length": ps.diagonal_length, "saddle_tension": ps.saddle_tension,
                      "diagonal_tension": ps.diagonal_tension, "saddle_rest_length": ps.saddle_rest_length,
                      "diagonal_rest_length": ps.diagonal_rest_length},
    }
    if args.json:
        print(json.dumps(info, indent=2))
    else:
        print(design)
        for key, value in info["prestress"].items():
            print(f"  {key:22s} {value:.6g}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="tensegrity-mj", description=__doc__.split("\n\n")[0],
                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("generate", help="write the MJCF model of a design",
                       description="Write a self-contained MuJoCo model (MJCF) of a design: bars, 12 pull-only "
                                   "tendons, keyframes 'prestress' and 'equilibrium'. Angles in degrees, SI units.")
    p.add_argument("-o", "--output", required=True, metavar="PATH", help="model file to write (.xml)")
    p.add_argument("--scene", action="store_true", help="also write scene.xml (floor, lights) beside it")
    add_design_arguments(p)
    p.set_defaults(func=_cmd_generate)

    p = sub.add_parser("design", help="print a design and its prestressable configuration",
                       description="Print the design, its prestressable configuration q0 and rest lengths (eqs 16-25).")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    add_design_arguments(p)
    p.set_defaults(func=_cmd_design)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except TensegrityError as exc:
        print(f"tensegrity-mj {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"tensegrity-mj {args.command}: interrupted; no partial output was written", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
