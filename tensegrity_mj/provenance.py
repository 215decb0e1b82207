"""Provenance: what every output records about how it was made.

The package and MuJoCo versions, the command line, and (when a design is involved) the
design and its hash. Deterministic: no wall-clock time, so identical inputs give identical
files.
"""

from __future__ import annotations

import json
import sys

_COMMAND: list[str] = []  #: the command line being served, set by the CLI's main()


def set_command(argv: list[str]) -> None:
    """Record the command line (``tensegrity-mj`` plus its arguments) for the outputs it makes."""
    _COMMAND[:] = ["tensegrity-mj", *argv]


def provenance(design=None, command: list[str] | None = None) -> dict:
    """Versions, command (default: the CLI's, else this process's argv), design and its hash."""
    import mujoco

    from . import __version__

    out = {"tensegrity_mj_version": __version__, "mujoco_version": mujoco.__version__,
           "command": " ".join(command if command is not None else (_COMMAND or sys.argv))}
    if design is not None:
        out["design"] = design.as_dict()
        out["design_hash"] = design.digest()
    return out


def one_line(design=None) -> str:
    """A short provenance string (for file headers with little room, e.g. STL's 80 bytes)."""
    p = provenance(design, command=[])
    text = f"tensegrity-mj {p['tensegrity_mj_version']} MuJoCo {p['mujoco_version']}"
    return text + (f" design {p['design_hash']}" if design is not None else "")


def png_metadata(design=None) -> dict:
    """PNG text chunks for matplotlib's savefig(metadata=...)."""
    return {"Software": one_line(), "Description": json.dumps(provenance(design), sort_keys=True)}
