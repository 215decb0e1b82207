"""The whole structure as meshes at a pose (trimesh): GLB for viewers, STL/OBJ for CAD and printing.

Parts, all closed triangle meshes in the inertial frame e (m):

* bars: capsules of the design's bar radius r between their end nodes (as the MJCF draws them);
* tendons: cylinders of radius r/2 (the MJCF's tendon width) between their end nodes;
* the base plate and the cabin deck, fuselage and canopy of :mod:`tensegrity_mj.model.assets`,
  the cabin parts placed at the pose.

Poses: ``prestress`` (q0, eqs 16–25) or ``equilibrium`` (the rigid structure under gravity
for the design's mass, as MuJoCo finds it: the model's ``equilibrium`` keyframe).

A capsule mesh with n facets around its axis lies inside the true capsule, its faces at most
r(1 − cos(π/n)) inside; :func:`bar_clearance` measures bar-to-bar surface distances on the
meshes (trimesh's collision manager, python-fcl), which therefore exceed the exact axis
distance minus 2r by at most 2r(1 − cos(π/n)).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import cast

import numpy as np
import trimesh

from ..errors import TensegrityError
from ..io import Reservation, atomic_path, check_writable
from ..model import assets, geometry
from ..model.design import Design
from ..model.rotations import euler312_to_matrix
from ..provenance import one_line, provenance

POSES = ("prestress", "equilibrium")
FORMATS = (".glb", ".stl", ".obj")
BAR_SECTIONS = (
    32  #: facets around a bar: surface within r(1 − cos(π/32)) = 0.5 % of r of the true capsule
)
TENDON_SECTIONS = 12
COLOURS = {
    "bar": (190, 194, 199, 255),
    "saddle": (230, 115, 25, 255),
    "diagonal": (38, 115, 217, 255),
    "base_plate": (77, 82, 92, 255),
    "cabin_deck": (140, 145, 153, 255),
    "cabin_fuselage": (237, 237, 242, 255),
    "cabin_canopy": (38, 64, 102, 220),
}


def pose_q(design: Design, pose: str) -> np.ndarray:
    """q = [ψ φ θ X Y Z] of a named pose."""
    if pose == "prestress":
        return np.array(design.prestress.q0, dtype=float)
    if pose == "equilibrium":
        from ..model.mjcf import generate, q_from_qpos

        return q_from_qpos(generate(design).qpos_equilibrium)
    raise TensegrityError(f"unknown pose {pose!r}: choose one of {', '.join(POSES)}")


def _capsule(p0, p1, radius: float) -> trimesh.Trimesh:
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    mesh = trimesh.creation.capsule(
        height=length, radius=radius, count=[BAR_SECTIONS, BAR_SECTIONS]
    )
    transform = trimesh.geometry.align_vectors([0.0, 0.0, 1.0], axis / length)
    transform[:3, 3] = 0.5 * (p0 + p1)
    mesh.apply_transform(transform)
    return mesh


def _cylinder(p0, p1, radius: float) -> trimesh.Trimesh:
    return trimesh.creation.cylinder(
        radius=radius, segment=np.array([p0, p1], dtype=float), sections=TENDON_SECTIONS
    )


def cabin_transform(q) -> np.ndarray:
    """4×4 homogeneous transform of the cabin frame s in e at q."""
    t = np.eye(4)
    t[:3, :3] = euler312_to_matrix(q[0], q[1], q[2])
    t[:3, 3] = q[3:6]
    return t


def bar_meshes(design: Design, q) -> dict[str, trimesh.Trimesh]:
    nodes = geometry.world_nodes(design, q)
    return {
        f"bar_{name}": _capsule(nodes[a], nodes[b], design.bar_radius)
        for name, (a, b) in zip(geometry.BAR_NAMES, geometry.BARS, strict=False)
    }


def structure(
    design: Design | None = None, pose: str = "equilibrium"
) -> dict[str, trimesh.Trimesh]:
    """Every part of the structure at ``pose``, by name (bars, tendons t1..t12, plate, cabin
    parts)."""
    design = design or Design.paper()
    q = pose_q(design, pose)
    nodes = geometry.world_nodes(design, q)
    parts = dict(bar_meshes(design, q))
    for t in geometry.TENDONS:
        parts[t.name] = _cylinder(nodes[t.nodes[0]], nodes[t.nodes[1]], 0.5 * design.bar_radius)
    cabin = cabin_transform(q)
    for name, mesh in assets.meshes(design).items():
        mesh = mesh.copy()
        if assets.MESH_BODY[name] == "cabin":
            mesh.apply_transform(cabin)
        parts[name] = mesh
    return parts


def _colour(name: str) -> tuple:
    if name.startswith("bar_"):
        return COLOURS["bar"]
    if name.startswith("t") and name[1:].isdigit():
        return COLOURS["saddle" if int(name[1:]) <= 6 else "diagonal"]
    return COLOURS[name]


def export_structure(
    output, design: Design | None = None, pose: str = "equilibrium", *, command=None
) -> dict:
    """Write the structure at ``pose`` to ``output`` (.glb scene with named, coloured parts, or
    one merged .stl / .obj mesh); atomic. ``command`` is recorded as provenance (glTF extras,
    OBJ comment). Returns a summary (parts, bounds, watertightness)."""
    out = Path(output)
    fmt = out.suffix.lower()
    if fmt not in FORMATS:
        raise TensegrityError(f"export output {str(out)!r} must end in .glb, .stl or .obj")
    if pose not in POSES:
        raise TensegrityError(f"unknown pose {pose!r}: choose one of {', '.join(POSES)}")
    if not isinstance(output, Reservation):
        check_writable(out)  # tried before the work, not after
    design = design or Design.paper()
    parts = structure(design, pose)
    merged = cast(
        trimesh.Trimesh, trimesh.util.concatenate(list(parts.values()))
    )  # meshes give a mesh
    with atomic_path(output) as tmp:
        if fmt == ".glb":
            scene = trimesh.Scene()
            for name, mesh in parts.items():
                mesh = mesh.copy()
                mesh.visual = trimesh.visual.ColorVisuals(mesh, face_colors=_colour(name))
                scene.add_geometry(mesh, geom_name=name, node_name=name)
            scene.metadata["provenance"] = provenance(design, command)  # glTF "extras"
            tmp.write_bytes(scene.export(file_type="glb"))
        elif fmt == ".stl":  # binary STL: the 80-byte header carries the provenance
            data = bytearray(cast(bytes, merged.export(file_type="stl")))
            data[:80] = one_line(design).encode("ascii")[:80].ljust(80)
            tmp.write_bytes(bytes(data))
        else:  # OBJ: a comment line
            body = cast(str, merged.export(file_type="obj"))
            tmp.write_text(f"# {json.dumps(provenance(design, command), sort_keys=True)}\n{body}")
    return {
        "output": str(out),
        "pose": pose,
        "q": pose_q(design, pose).tolist(),
        "parts": len(parts),
        "faces": int(len(merged.faces)),
        "bounds": merged.bounds.tolist(),
        "all_parts_watertight": all(m.is_watertight for m in parts.values()),
    }


def bar_clearance(design: Design | None = None, q=None) -> dict[tuple[str, str], float]:
    """Surface distance of every pair of bars on their capsule meshes at q (default q0), via
    trimesh's collision manager (python-fcl). Compare with ``geometry.bar_distances − 2r``."""
    design = design or Design.paper()
    q = design.prestress.q0 if q is None else q
    bars = bar_meshes(design, q)
    names = list(bars)
    out = {}
    for i, a in enumerate(names):
        manager = trimesh.collision.CollisionManager()
        manager.add_object(a, bars[a])
        for b in names[i + 1 :]:
            out[(a[4:], b[4:])] = float(manager.min_distance_single(bars[b]))
    return out


def mesh_tolerance(design: Design) -> float:
    """How much a mesh distance may exceed the exact surface distance (two faceted capsules)."""
    return 2 * design.bar_radius * (1 - math.cos(math.pi / BAR_SECTIONS))
