"""The files of one generated model, all named for it, so that models can share a folder.

For a model file ``NAME.xml``:

* ``NAME.xml``: the model (meshes inlined: it loads alone, from any folder);
* ``NAME_scene.xml``: the scene (floor, sky, lights), which ``<include>``s ``NAME.xml`` beside
  it, or, with ``scene="standalone"``, one self-contained file (model and scene, no include);
* ``NAME_assets/*.stl``: the same meshes as STL, for CAD and for MJCF readers that only take
  ``file=`` meshes.

Generating ``a.xml`` and then ``d.xml`` into one folder leaves ``a``'s files alone. A file
that belongs to another model is never overwritten: a scene file that includes another model,
or a scene where a model is to be written, is refused with a one-line error.
"""

from __future__ import annotations

import re
from pathlib import Path

from ..errors import TensegrityError

SCENES = ("include", "standalone")
_INCLUDE = re.compile(r'<include\s+file="([^"]+)"')


def scene_path(model_path) -> Path:
    """``NAME_scene.xml`` beside ``NAME.xml``."""
    p = Path(model_path)
    return p.with_name(f"{p.stem}_scene.xml")


def assets_folder(model_path) -> Path:
    """``NAME_assets/`` beside ``NAME.xml``."""
    p = Path(model_path)
    return p.with_name(f"{p.stem}_assets")


def planned_files(model_path, scene: str | None) -> list[Path]:
    """Every file :func:`write_model_files` writes for ``model_path``."""
    from .assets import MESH_NAMES

    p = Path(model_path)
    return [
        p,
        *([scene_path(p)] if scene else []),
        *(assets_folder(p) / f"{n}.stl" for n in MESH_NAMES),
    ]


def _head(path: Path) -> str:
    try:
        with open(path, encoding="utf-8", errors="replace") as fh:
            return fh.read(2000)
    except OSError:
        return ""


def refuse_foreign(model_path, scene: str | None) -> None:
    """Raise :class:`TensegrityError` if writing the files of ``model_path`` would overwrite a file
    that belongs to another model (checked on what the existing files say, before anything is
    written)."""
    p = Path(model_path)
    if p.is_file():
        included = _INCLUDE.search(_head(p))
        if included:
            raise TensegrityError(
                f"{str(p)!r} is the scene of {included.group(1)!r}, not a model: choose another "
                "name for the model"
            )
    s = scene_path(p)
    if scene and s.is_file():
        included = _INCLUDE.search(_head(s))
        if included and included.group(1) != p.name:
            raise TensegrityError(
                f"{str(s)!r} is the scene of {included.group(1)!r}; it would be overwritten by the "
                f"scene of {p.name!r}: choose another name or folder"
            )


def write_model_files(
    generated, model_path, *, scene: str | None = None, assets: bool = True
) -> list[Path]:
    """Write ``generated`` (a :class:`~tensegrity_mj.model.mjcf.GeneratedModel`) as ``model_path``
    and the files named for it (see the module docstring), each atomically; returns the paths
    written.

    ``model_path`` may be a :class:`~tensegrity_mj.io.Reservation` (its temporary file is used)."""
    from ..io import write_text_atomic
    from .assets import write_assets

    if scene is not None and scene not in SCENES:
        raise TensegrityError(f"scene must be one of {', '.join(SCENES)}, got {scene!r}")
    p = Path(model_path)
    if p.suffix.lower() != ".xml":
        raise TensegrityError(f"model output {str(p)!r} must end in .xml")
    refuse_foreign(p, scene)
    written = [write_text_atomic(model_path, generated.xml)]
    if scene:
        text = (
            generated.scene_xml(p.name) if scene == "include" else generated.standalone_scene_xml()
        )
        written.append(write_text_atomic(scene_path(p), text))
    if assets:
        written += write_assets(assets_folder(p), generated.design)
    return written
