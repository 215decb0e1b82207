"""``tensegrity-mj export``: the structure at a pose as GLB/STL/OBJ, and the cabin mesh's mass
properties."""

from __future__ import annotations

import argparse


def _cmd_export(args: argparse.Namespace) -> int:
    from ...model.assets import cabin_mass_properties
    from ...outputs.export import export_structure
    from ..main import design_from_args

    design = design_from_args(args)
    info = export_structure(args.output, design, args.pose, command=args.invocation)
    lo, hi = info["bounds"]
    print(
        f"wrote {info['output']}: {info['parts']} parts, {info['faces']} faces at the {args.pose} "
        f"pose; bounds x [{lo[0]:.3f}, {hi[0]:.3f}] y [{lo[1]:.3f}, {hi[1]:.3f}] z [{lo[2]:.3f}, "
        f"{hi[2]:.3f}] m; every part closed: {info['all_parts_watertight']}"
    )
    mp = cabin_mass_properties(design)
    print(
        f"cabin mesh (deck + fuselage, uniform, scaled to M_t = {mp.mass:g} kg): volume "
        f"{mp.volume:.4f} m^3, mass centre {mp.centre_of_mass[2]:.3f} m above the frame origin; "
        "diagonal inertia about it "
        + ", ".join(f"{j:.1f}" for j in mp.inertia_com.diagonal())
        + " kg m^2 vs the design's J = "
        + ", ".join(f"{j:g}" for j in mp.design_inertia)
    )
    return 0


def register(sub, add_design_arguments) -> None:
    from ...outputs.export import POSES
    from ..parsing import add_subcommand, option

    add_subcommand(
        sub,
        "export",
        func=_cmd_export,
        help="export the whole structure at a pose as GLB, STL or OBJ",
        description=(
            "Bars as capsules, tendons as thin cylinders, base plate and cabin meshes, at the "
            "prestressable configuration q0 or the equilibrium under gravity; .glb keeps named "
            "coloured parts, .stl/.obj one merged mesh (m). Also prints the cabin mesh's mass "
            "properties next to the design's inertia."
        ),
        examples=(
            "tensegrity-mj export -o simulator.glb",
            "tensegrity-mj export -o q0.stl --pose prestress",
        ),
        options=(
            option(
                "-o",
                "--output",
                required=True,
                metavar="FILE",
                help="file to write (.glb, .stl or .obj)",
            ),
            option("--pose", choices=POSES, default="equilibrium", help="which configuration"),
        ),
        design_arguments=add_design_arguments,
    )
