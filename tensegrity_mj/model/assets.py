"""Generated meshes (trimesh): the base plate and a cockpit-like cabin, in their bodies' frames.

Every mesh is a closed, outward-oriented triangle mesh (watertight), built from the design's
dimensions only, so the MJCF, the exports and ``models/tensegrity_simulator_assets/`` all carry the
same shapes:

* ``base_plate`` (frame e): a truncated-triangle plate under the base triangle A11A21A31,
  circumradius 1.25 b/√3, thickness 0.04 l, top face at z = 0;
* ``cabin_deck`` (frame s): a truncated-triangle deck, circumradius 1.1 b/√3, thickness
  0.02 l, bottom face at z = 0 (the plane of B12B22B32);
* ``cabin_fuselage`` (frame s): a body of revolution about s1 (the pilot's forward axis,
  nose at +s1) resting on the deck, length 0.9 b/√3 ... 1.0 b/√3, radius 0.22 b/√3;
* ``cabin_canopy`` (frame s): an ellipsoidal glass canopy over the front of the fuselage.

The meshes are *visual*: the cabin's mass and inertia in the MJCF are the design's M_t and J
(eq 51). :func:`cabin_mass_properties` says what a uniform solid of the deck + fuselage
(the canopy is glass and counted massless) with mass M_t would have, next to J.

Vertex coordinates are rounded to :data:`DIGITS` significant digits (0.1 mm at these sizes)
so that the MJCF text, which inlines them, is stable under regeneration.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import cast

import numpy as np
import trimesh

from ..errors import TensegrityError
from ..io import atomic_path
from .design import Design

#: significant digits of a mesh vertex coordinate (visual geometry; the model's numbers keep 12)
DIGITS = 6
SECTIONS = 24  #: facets around the fuselage axis
MESH_NAMES = ("base_plate", "cabin_deck", "cabin_fuselage", "cabin_canopy")
#: which body frame each mesh lives in
MESH_BODY = {
    "base_plate": "base",
    "cabin_deck": "cabin",
    "cabin_fuselage": "cabin",
    "cabin_canopy": "cabin",
}


def _round(v: np.ndarray) -> np.ndarray:
    return np.array([float(f"{x:.{DIGITS}g}") for x in np.asarray(v, dtype=float).ravel()]).reshape(
        np.shape(v)
    )


def _clean(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    out = trimesh.Trimesh(
        vertices=_round(mesh.vertices), faces=np.asarray(mesh.faces), process=True
    )
    if out.volume < 0:
        out.invert()
    assert out.is_watertight and out.is_winding_consistent, "generated mesh is not closed"
    return out


def _truncated_triangle(
    circumradius: float, z_lo: float, z_hi: float, cut: float = 0.18
) -> trimesh.Trimesh:
    """A triangular plate (vertices at 210°, 90°, 330° as the stage triangles) with its corners
    cut."""
    corners = np.radians([210.0, 90.0, 330.0])
    tri = np.column_stack([circumradius * np.cos(corners), circumradius * np.sin(corners)])
    outline = []
    for i in range(3):
        a, b, c = tri[i - 1], tri[i], tri[(i + 1) % 3]
        outline += [b + cut * (a - b), b + cut * (c - b)]
    pts = [(x, y, z) for z in (z_lo, z_hi) for x, y in outline]
    return _clean(trimesh.convex.convex_hull(np.array(pts)))


def _fuselage(length: float, radius: float, z_axis: float) -> trimesh.Trimesh:
    """A body of revolution about s1: blunt tail at −s1, rounded nose at +s1."""
    u = np.linspace(0.0, 1.0, 13)  # tail (0) → nose (1)
    r = radius * np.where(
        u < 0.55,
        0.62 + 0.38 * np.sin(np.pi / 2 * u / 0.55),
        np.sqrt(np.clip(1.0 - ((u - 0.55) / 0.45) ** 2, 0.0, 1.0)),
    )
    x = (u - 0.5) * length
    profile = np.column_stack(
        [np.r_[0.0, r[:-1], 0.0], np.r_[x[0], x[:-1], x[-1]]]
    )  # (radius, height), closed on the axis
    mesh = trimesh.creation.revolve(profile, sections=SECTIONS)
    # revolve() builds about z; turn z → s1 (x), keep the seam underneath
    mesh.apply_transform(trimesh.transformations.rotation_matrix(math.pi / 2, [0, 1, 0]))
    mesh.apply_translation([0.0, 0.0, z_axis])
    return _clean(mesh)


def _canopy(centre, radii) -> trimesh.Trimesh:
    mesh = trimesh.creation.icosphere(subdivisions=2)
    mesh.apply_scale(radii)
    mesh.apply_translation(centre)
    return _clean(mesh)


@dataclasses.dataclass(frozen=True)
class Dimensions:
    """The sizes the meshes are built from (m), all derived from the design."""

    circumradius: float  #: b/√3
    plate_thickness: float
    deck_thickness: float
    fuselage_length: float
    fuselage_radius: float

    @classmethod
    def of(cls, design: Design) -> Dimensions:
        c = design.base_side / math.sqrt(3.0)
        return cls(c, 0.04 * design.bar_length, 0.02 * design.bar_length, 1.0 * c, 0.22 * c)


def meshes(design: Design | None = None) -> dict[str, trimesh.Trimesh]:
    """The four meshes of :data:`MESH_NAMES`, each in its body's frame (see module docstring)."""
    design = design or Design.paper()
    d = Dimensions.of(design)
    deck_top = d.deck_thickness
    fl, fr = d.fuselage_length, d.fuselage_radius
    z_axis = deck_top + fr  # the fuselage rests on the deck along a line (no shared volume)
    return {
        "base_plate": _truncated_triangle(1.25 * d.circumradius, -d.plate_thickness, 0.0),
        "cabin_deck": _truncated_triangle(1.1 * d.circumradius, 0.0, deck_top),
        "cabin_fuselage": _fuselage(fl, fr, z_axis),
        "cabin_canopy": _canopy(
            (0.18 * fl, 0.0, z_axis + 0.62 * fr), (0.3 * fl, 0.72 * fr, 0.62 * fr)
        ),
    }


def mjcf_mesh_attributes(mesh: trimesh.Trimesh) -> str:
    """``vertex="..." face="..."`` for an inline MJCF <mesh> (coordinates already rounded)."""
    vert = " ".join(f"{x:.{DIGITS}g}" for x in np.asarray(mesh.vertices).ravel())
    face = " ".join(str(int(i)) for i in np.asarray(mesh.faces).ravel())
    return f'vertex="{vert}" face="{face}"'


@dataclasses.dataclass(frozen=True)
class MassProperties:
    """Mass properties of a uniform solid of the cabin mesh, scaled to the design's mass."""

    mass: float  #: kg (= M_t by construction)
    volume: float  #: m³ of the solid (deck + fuselage)
    density: float  #: kg/m³ that gives M_t
    centre_of_mass: (
        np.ndarray
    )  #: in s (m): above the frame origin, which the design puts at the mass centre
    inertia_com: np.ndarray  #: 3×3 about the mesh's own mass centre, s axes (kg m²)
    inertia_origin: np.ndarray  #: 3×3 about the origin of s, where the design's J acts (kg m²)
    design_inertia: tuple  #: diag J of the design (kg m²)

    def as_dict(self) -> dict:
        return {
            "mass": self.mass,
            "volume": self.volume,
            "density": self.density,
            "centre_of_mass": self.centre_of_mass.tolist(),
            "inertia_com": self.inertia_com.tolist(),
            "inertia_origin": self.inertia_origin.tolist(),
            "principal_inertia_com": np.linalg.eigvalsh(self.inertia_com).tolist(),
            "design_inertia": list(self.design_inertia),
        }

    def table(self) -> str:
        """A markdown table: mesh solid vs design, diagonal inertias."""
        rows = ["| | J11 (s1, roll) | J22 (s2, pitch) | J33 (s3, yaw) |", "|---|---|---|---|"]
        rows.append(
            "| design J (eq 51) | " + " | ".join(f"{j:.1f}" for j in self.design_inertia) + " |"
        )
        rows.append(
            "| mesh solid, about its mass centre | "
            + " | ".join(f"{j:.1f}" for j in np.diag(self.inertia_com))
            + " |"
        )
        rows.append(
            "| mesh solid, about the origin of s | "
            + " | ".join(f"{j:.1f}" for j in np.diag(self.inertia_origin))
            + " |"
        )
        return "\n".join(rows)


def cabin_mass_properties(design: Design | None = None) -> MassProperties:
    """What a uniform solid of the deck and fuselage (canopy massless) of mass M_t would have."""
    design = design or Design.paper()
    m = meshes(design)
    solid = cast(trimesh.Trimesh, trimesh.util.concatenate([m["cabin_deck"], m["cabin_fuselage"]]))
    volume = float(solid.volume)
    density = design.mass / volume
    solid.density = density
    com = np.asarray(solid.center_mass, dtype=float)
    inertia_com = np.asarray(solid.moment_inertia, dtype=float)  # about the centre of mass
    shift = design.mass * (float(com @ com) * np.eye(3) - np.outer(com, com))  # parallel axis
    return MassProperties(
        design.mass, volume, density, com, inertia_com, inertia_com + shift, tuple(design.inertia)
    )


def write_assets(folder, design: Design | None = None, fmt: str = "stl") -> list[Path]:
    """Write each mesh to ``folder/NAME.fmt`` (stl or obj), atomically; returns the paths."""
    if fmt not in ("stl", "obj"):
        raise TensegrityError(f"mesh format must be stl or obj, got {fmt!r}")
    folder = Path(folder)
    out = []
    for name, mesh in meshes(design).items():
        path = folder / f"{name}.{fmt}"
        with atomic_path(path) as tmp:
            mesh.export(tmp, file_type=fmt)
        out.append(path)
    return out
