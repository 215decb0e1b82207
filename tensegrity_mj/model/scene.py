"""The scene around a model (floor, sky, lights, viewpoint), menagerie style, and models derived
from it.

One description (:class:`SceneLayout` and the constants below) serves two writers:

* :func:`scene_lines` / :func:`scene_xml`: MJCF text, for the scene *files* (one that
  ``<include>``s the model file beside it, or a standalone one that follows the model's own
  sections, :meth:`~tensegrity_mj.model.mjcf.GeneratedModel.standalone_scene_xml`);
* :func:`add_scene`: the same elements added to a :class:`mujoco.MjSpec` of the model, for
  models derived in memory (the scene, the render model with its ghost).

Files are written as text, not with ``MjSpec.to_xml``: MuJoCo 4.0.1's XML writer keeps six
significant digits (a rest length 2.77612966 m comes back as 2.77613 m, the equilibrium
keyframe's Z as 3.49589 m), and drops the comments beside the derived numbers.

``tests/test_mjcf.py`` compiles both and checks that they give the same model.
"""

from __future__ import annotations

import dataclasses
import math

from .design import Design
from .xmltext import num as _f
from .xmltext import nums as _v

HEADLIGHT = {"diffuse": (0.6, 0.6, 0.6), "ambient": (0.3, 0.3, 0.3), "specular": (0.0, 0.0, 0.0)}
HAZE = (0.15, 0.25, 0.35, 1.0)
VIEW = {"azimuth": 135.0, "elevation": -20.0}  #: the free camera's default direction (deg)
SKY = {"rgb1": (0.3, 0.5, 0.7), "rgb2": (0.0, 0.0, 0.0), "width": 512, "height": 3072}
GROUND = {
    "rgb1": (0.2, 0.3, 0.4),
    "rgb2": (0.1, 0.2, 0.3),
    "markrgb": (0.8, 0.8, 0.8),
    "width": 300,
    "height": 300,
}
GROUND_REPEAT = (5.0, 5.0)
GROUND_REFLECTANCE = 0.2
SCENE_MODEL_NAME = "tensegrity_simulator scene"


@dataclasses.dataclass(frozen=True)
class SceneLayout:
    """Sizes of the scene, all from the structure's height scale s = 2 l cos δ + l (m)."""

    scale: float  #: s: the structure's overall height scale
    floor_half: float  #: half side of the floor plane, 4 s
    floor_z: float  #: floor height, just under the base plate (−0.04 l)
    lights: tuple  #: (pos, dir, diffuse or None, directional) of each light

    @classmethod
    def of(cls, design: Design) -> SceneLayout:
        l = design.bar_length
        return cls.of_scale(2 * l * math.cos(design.delta) + l, -0.04 * l)

    @classmethod
    def of_scale(cls, s: float, floor_z: float) -> SceneLayout:
        """The layout of a structure of height scale ``s`` (m) standing on a floor at ``floor_z``
        (another motion base's scene uses it with its own scale)."""
        lights = (
            ((0.0, 0.0, 2.5 * s), (0.0, 0.0, -1.0), None, True),
            ((s, -s, 2 * s), (-1.0, 1.0, -2.0), (0.4, 0.4, 0.4), False),
        )
        return cls(s, 4.0 * s, floor_z, lights)

    @property
    def center(self) -> tuple:
        """``<statistic center>``: what the free camera looks at."""
        return (0.0, 0.0, 0.5 * self.scale)


def scene_lines(design: Design, layout: SceneLayout | None = None) -> list[str]:
    """The scene's children of ``<mujoco>`` (statistic, visual, asset, worldbody) as MJCF text lines
    (``layout``: the design's tensegrity by default)."""
    lay = layout or SceneLayout.of(design)
    h, g, s = HEADLIGHT, GROUND, SKY
    lights = [
        f'    <light pos="{_v(pos)}" dir="{_v(d)}"'
        + (f' diffuse="{_v(diffuse)}"' if diffuse else "")
        + (' directional="true"' if directional else "")
        + "/>"
        for pos, d, diffuse, directional in lay.lights
    ]
    return [
        f'  <statistic center="{_v(lay.center)}" extent="{_f(lay.scale)}"/>',
        "  <visual>",
        f'    <headlight diffuse="{_v(h["diffuse"])}" '
        f'ambient="{_v(h["ambient"])}" specular="{_v(h["specular"])}"/>',
        f'    <rgba haze="{_v(HAZE)}"/>',
        f'    <global azimuth="{_f(VIEW["azimuth"])}" elevation="{_f(VIEW["elevation"])}"/>',
        "  </visual>",
        "  <asset>",
        f'    <texture type="skybox" builtin="gradient" rgb1="{_v(s["rgb1"])}" '
        f'rgb2="{_v(s["rgb2"])}" width="{s["width"]}" height="{s["height"]}"/>',
        '    <texture type="2d" name="groundplane" builtin="checker" mark="edge" '
        f'rgb1="{_v(g["rgb1"])}" rgb2="{_v(g["rgb2"])}" markrgb="{_v(g["markrgb"])}" '
        f'width="{g["width"]}" height="{g["height"]}"/>',
        '    <material name="groundplane" texture="groundplane" texuniform="true" '
        f'texrepeat="{_v(GROUND_REPEAT)}" reflectance="{_f(GROUND_REFLECTANCE)}"/>',
        "  </asset>",
        "  <worldbody>",
        *lights,
        f'    <geom name="floor" size="{_f(lay.floor_half)} {_f(lay.floor_half)} 0.05" pos="0 '
        f'0 {_f(lay.floor_z)}" type="plane" material="groundplane" contype="0" conaffinity="0"/>',
        "  </worldbody>",
    ]


def scene_xml(
    design: Design,
    model_file: str,
    layout: SceneLayout | None = None,
    model_name: str = SCENE_MODEL_NAME,
) -> str:
    """The text of a scene file that includes ``model_file`` (a path relative to the scene)."""
    return (
        "\n".join(
            [
                f'<mujoco model="{model_name}">',
                f'  <include file="{model_file}"/>',
                *scene_lines(design, layout),
                "</mujoco>",
            ]
        )
        + "\n"
    )


def add_scene(
    spec, design: Design, layout: SceneLayout | None = None, model_name: str = SCENE_MODEL_NAME
):
    """Add the floor, sky, lights and viewpoint of :func:`scene_xml` to ``spec`` (a
    :class:`mujoco.MjSpec` of the model); returns ``spec``."""
    import mujoco

    lay = layout or SceneLayout.of(design)
    spec.modelname = model_name
    spec.stat.center, spec.stat.extent = lay.center, lay.scale
    head = spec.visual.headlight
    head.diffuse, head.ambient, head.specular = (
        HEADLIGHT["diffuse"],
        HEADLIGHT["ambient"],
        HEADLIGHT["specular"],
    )
    spec.visual.rgba.haze = HAZE
    spec.visual.global_.azimuth, spec.visual.global_.elevation = VIEW["azimuth"], VIEW["elevation"]
    spec.add_texture(
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=SKY["rgb1"],
        rgb2=SKY["rgb2"],
        width=SKY["width"],
        height=SKY["height"],
    )
    spec.add_texture(
        name="groundplane",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER,
        mark=mujoco.mjtMark.mjMARK_EDGE,
        rgb1=GROUND["rgb1"],
        rgb2=GROUND["rgb2"],
        markrgb=GROUND["markrgb"],
        width=GROUND["width"],
        height=GROUND["height"],
    )
    ground = spec.add_material(
        name="groundplane", texuniform=True, texrepeat=GROUND_REPEAT, reflectance=GROUND_REFLECTANCE
    )
    ground.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "groundplane"
    for pos, d, diffuse, directional in lay.lights:
        light = spec.worldbody.add_light(pos=pos, dir=d)
        if diffuse:
            light.diffuse = diffuse
        if directional:
            light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=(lay.floor_half, lay.floor_half, 0.05),
        pos=(0.0, 0.0, lay.floor_z),
        material="groundplane",
        contype=0,
        conaffinity=0,
    )
    return spec
