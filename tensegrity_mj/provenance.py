"""Provenance: what every output records about how it was made.

The package and MuJoCo versions, the command that made the output, and (when a design is
involved) the design and its hash. Deterministic: no wall-clock time and nothing read from
the process (``sys.argv``), so identical inputs give identical files.

The command is passed explicitly by whoever writes: the CLI hands its own command line
(``tensegrity-mj SUBCOMMAND ...``) down to every writer; a call from Python that passes
nothing records :data:`API_COMMAND`.
"""

from __future__ import annotations

import json
import shlex
from collections.abc import Sequence

#: what an output made through the Python API (no command given) records as its command
API_COMMAND = "tensegrity_mj Python API"


def command_text(command: str | Sequence[str] | None) -> str:
    """The command as one line: a string as is, a sequence shell-quoted, None as
    :data:`API_COMMAND`."""
    if command is None:
        return API_COMMAND
    if isinstance(command, str):
        return command
    return shlex.join(str(c) for c in command)


def cli_command(argv: Sequence[str]) -> str:
    """The command line of a CLI call: ``tensegrity-mj`` and its arguments, shell-quoted."""
    return command_text(["tensegrity-mj", *argv])


def package_versions(packages: Sequence[str]) -> dict[str, str | None]:
    """Installed versions of the named distributions (None for one that is not installed),
    read from their metadata without importing them."""
    from importlib import metadata

    out: dict[str, str | None] = {}
    for name in packages:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def provenance(design=None, command: str | Sequence[str] | None = None) -> dict:
    """Versions, ``command`` (see :func:`command_text`), design and its hash."""
    import mujoco

    from . import __version__

    out = {
        "tensegrity_mj_version": __version__,
        "mujoco_version": mujoco.__version__,
        "command": command_text(command),
    }
    if design is not None:
        out["design"] = design.as_dict()
        out["design_hash"] = design.digest()
    return out


def one_line(design=None) -> str:
    """A short provenance string (for file headers with little room, e.g. STL's 80 bytes)."""
    p = provenance(design)
    text = f"tensegrity-mj {p['tensegrity_mj_version']} MuJoCo {p['mujoco_version']}"
    return text + (f" design {p['design_hash']}" if design is not None else "")


def png_metadata(design=None, command: str | Sequence[str] | None = None) -> dict:
    """PNG text chunks for matplotlib's savefig(metadata=...)."""
    return {
        "Software": one_line(),
        "Description": json.dumps(provenance(design, command), sort_keys=True),
    }
