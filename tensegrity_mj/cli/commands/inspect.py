"""`tensegrity-mj inspect FILE`: check and summarise a run (.npz) or a model (.xml)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ...errors import TensegrityError


def _run(args: argparse.Namespace) -> int:
    from ...outputs.inputs import load_model, load_run

    path = Path(args.file)
    if path.suffix == ".npz":
        data, summary = load_run(path)
        info = {"kind": "run", "steps": int(len(data["t"])), **{k: summary.get(k) for k in (
            "experiment", "backend", "variant", "duration", "max_tracking_error", "guarantee_holds", "min_tension",
            "min_bar_distance", "left_domain_at", "stop_reason")}, "provenance": summary.get("provenance")}
    elif path.suffix == ".xml":
        model = load_model(path)
        info = {"kind": "model", "timestep": model.opt.timestep, "cabin_mass": float(model.body("cabin").mass[0]),
                "cabin_inertia": model.body("cabin").inertia.tolist(),
                "rest_lengths": model.tendon_lengthspring[:, 1].tolist(), "spring_rates": model.tendon_stiffness.tolist()}
    else:
        raise TensegrityError(f"cannot inspect {str(path)!r}: expected a run (.npz) or a model (.xml)")
    print(json.dumps(info, indent=2) if args.json else "\n".join(f"{k}: {v}" for k, v in info.items()))
    return 0


def register(sub, add_design_arguments) -> None:
    p = sub.add_parser("inspect", help="check and summarise a run (.npz) or a model (.xml)",
                       description="Validate a file this tool wrote (or an edited model) and print what it holds; "
                                   "corrupt or foreign files get a one-line error.")
    p.add_argument("file", metavar="FILE", help="run .npz from simulate, or model .xml from generate")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_run)
