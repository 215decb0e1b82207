"""`tensegrity-mj inspect FILE`: check and summarise a run (.npz) or a model (.xml)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ...errors import TensegrityError


def _arrays(data: dict) -> dict:
    """name -> {shape, columns (names with units), meaning} for every array of a run file."""
    from ...outputs.columns import RUN_ARRAY_MEANING, RUN_EXTRAS, run_columns

    active = tuple(int(a) for a in data.get("active", (1, 2, 3, 4, 5, 6)))
    known = {**run_columns(active), **{k: cols for k, (cols, _) in RUN_EXTRAS.items()}}
    meaning = {**RUN_ARRAY_MEANING, **{k: m for k, (_, m) in RUN_EXTRAS.items()}}
    out = {}
    for name, value in data.items():
        if name.startswith("columns_"):
            continue
        stored = data.get(f"columns_{name}")
        out[name] = {
            "shape": list(value.shape),
            "columns": [str(c) for c in stored] if stored is not None else known.get(name, []),
            "meaning": meaning.get(name, ""),
        }
    return out


def _run(args: argparse.Namespace) -> int:
    from ...outputs.columns import SUMMARY_UNITS
    from ...outputs.inputs import load_model, load_run, load_run_csv, model_problems

    path = Path(args.file)
    if path.suffix == ".npz":
        data, summary = load_run(path)
        info = {
            "kind": "run",
            "steps": int(len(data["t"])),
            **{
                k: summary.get(k)
                for k in (
                    "experiment",
                    "backend",
                    "variant",
                    "duration",
                    "max_tracking_error",
                    "guarantee_holds",
                    "min_tension",
                    "min_bar_distance",
                    "left_domain_at",
                    "stop_reason",
                )
            },
            "provenance": summary.get("provenance"),
            "units": {
                k: SUMMARY_UNITS[k]
                for k in (
                    "duration",
                    "max_tracking_error",
                    "min_tension",
                    "min_bar_distance",
                    "left_domain_at",
                )
            },
            "arrays": _arrays(data),
        }
    elif path.suffix == ".csv":
        names, table = load_run_csv(path)
        info = {"kind": "run (CSV)", "steps": int(table.shape[0]), "columns": names}
    elif path.suffix == ".xml":
        model = load_model(path)
        problems = model_problems(model)
        if problems:
            raise TensegrityError(
                f"model file {str(path)!r} is not physical: " + "; ".join(problems)
            )
        info = {
            "kind": "model",
            "timestep": model.opt.timestep,
            "cabin_mass": float(model.body("cabin").mass[0]),
            "cabin_inertia": model.body("cabin").inertia.tolist(),
            "rest_lengths": model.tendon_lengthspring[:, 1].tolist(),
            "spring_rates": model.tendon_stiffness.tolist(),
        }
    else:
        raise TensegrityError(
            f"cannot inspect {str(path)!r}: expected a run (.npz, .csv) or a model (.xml)"
        )
    print(json.dumps(info, indent=2) if args.json else _text(info))
    return 0


def _text(info: dict) -> str:
    lines = [f"{k}: {v}" for k, v in info.items() if k not in ("arrays", "columns")]
    if "arrays" in info:
        lines.append("arrays (name, shape: columns with [unit]):")
        for name, a in info["arrays"].items():
            cols = ", ".join(a["columns"])
            lines.append(
                f"  {name} {tuple(a['shape'])}: {cols}"
                + (f"  -- {a['meaning']}" if a["meaning"] else "")
            )
    if "columns" in info:
        lines.append(
            f"columns ({len(info['columns'])}, name [unit]): " + ", ".join(info["columns"])
        )
    return "\n".join(lines)


def register(sub, add_design_arguments) -> None:
    p = sub.add_parser(
        "inspect",
        help="check and summarise a run (.npz, .csv) or a model (.xml)",
        description="Validate a file this tool wrote (or an edited model) and print what it holds: "
        "for a run, its summary and every array with its shape and column names with "
        "units; corrupt or foreign files get a one-line error.",
    )
    from ..parsing import examples_epilog

    p.epilog = examples_epilog(
        (
            "tensegrity-mj inspect elevator.npz",
            "tensegrity-mj inspect run.csv",
            "tensegrity-mj inspect models/tensegrity_simulator.xml --json",
        )
    )
    p.add_argument(
        "file", metavar="FILE", help="run .npz or .csv from simulate, or model .xml from generate"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=_run)
