"""MJCF generator: a MuJoCo model of the Stewart platform of a design (:mod:`.geometry`).

Written as commented XML text for the same reasons as the tensegrity's model
(:mod:`tensegrity_mj.model.mjcf`): the file is the product users read and diff, with a comment
beside every derived number; MuJoCo compiles it here before it is returned.

Model layout (the names are the public interface, ``docs/stewart.md``):

* body ``cabin`` with free joint ``cabin`` (frame s): inertial M_t, J of the design at its
  origin, deck and cockpit (visual), sites ``platform_joint_1`` … ``_6`` and ``pilot_head``;
* body ``base`` (welded, frame e): base plate, sites ``base_joint_1`` … ``_6``;
* per leg i: body ``leg{i}_housing`` at base joint i with the universal joint, hinges
  ``leg{i}_u1`` (about x_i) and ``leg{i}_u2`` (about y_i), and its child ``leg{i}_rod`` on the
  prismatic joint ``leg{i}`` along the leg (qpos 0 at the home length), site ``leg{i}_tip``;
* equality ``leg{i}_spherical``: a connect constraint holding ``leg{i}_tip`` on
  ``platform_joint_{i}``. A connect constraint *is* the spherical joint (it keeps two points
  together and leaves every relative rotation free);
* motor ``leg{i}``: the leg's actuator force (N, positive extending), ctrlrange ± the force limit;
* keyframe ``home``: the neutral pose with the static leg forces that hold it.

**Why a free cabin closed by six connects.** The cabin's free joint (6) and the legs' hinges
and slides (6 × 3) give 24 degrees of freedom; the six connects remove 18, leaving the
platform's 6. The 18 constraint rows are independent away from singular poses (no redundant
constraint, so the constraint forces are unique), every moving body has mass, and the cabin's
pose is its free joint's qpos, read in the paper's coordinates by the tensegrity's own
conversion. Ending the chain at the cabin instead (the cabin a child of one leg) would make
its pose a function of that leg's joints and the model asymmetric.

The joint limits (stroke, hinges, spherical tilt) and leg clearance are *monitored* by the
loop (:mod:`.monitors`), not enforced by the solver: like the tensegrity's bars, which are lines
whose clearance is watched rather than resolved by contacts. Contacts are disabled.
"""

from __future__ import annotations

import dataclasses
import math
from importlib import metadata

import mujoco
import numpy as np

from ..model import assets
from ..model import scene as scene_mod
from ..model.design import Design
from ..model.mjcf import LIBRARY_COMMAND, MAX_TIMESTEP
from ..model.xmltext import num as _f
from ..model.xmltext import nums as _v
from .geometry import StewartGeometry
from .statics import inverse_dynamics, leg_limits

MODEL_NAME = "stewart_platform"
SCENE_MODEL_NAME = "stewart_platform scene"
DEFAULT_OUTPUT = "models/stewart_platform.xml"
#: the connects' solref: time constant 2 dt (MuJoCo's smallest stable one at the model's
#: timestep), critical damping; the closure is then stiff next to the servo's ≤ 10 Hz
CLOSURE_TIMECONST_STEPS = 2.0
ROD_RADIUS_FRACTION = 0.6  #: the rod's drawn radius over the housing's (visual)


def pilot_head() -> tuple:
    """The pilot's head in the cabin frame s (m): the tensegrity's, so both carry the same cabin."""
    from ..studies.cued_flight import HEAD

    return tuple(float(x) for x in HEAD)


@dataclasses.dataclass(frozen=True)
class GeneratedStewart:
    """What :func:`generate` returns: the model text and the numbers it was built from."""

    geometry: StewartGeometry
    xml: str
    timestep: float
    qpos_home: np.ndarray  #: (25,) cabin free joint, then (u1, u2, slide) of legs 1..6
    ctrl_home: np.ndarray  #: (6,) static leg forces at home, N
    command: str

    @property
    def design(self) -> Design:
        return self.geometry.design

    def scene_layout(self) -> scene_mod.SceneLayout:
        g = self.geometry
        return scene_mod.SceneLayout.of_scale(height_scale(g), -plate_thickness(g))

    def scene_xml(self, model_file: str = "stewart_platform.xml") -> str:
        """A scene file that includes ``model_file`` (floor, lights, sky), as the tensegrity's."""
        return scene_mod.scene_xml(self.design, model_file, self.scene_layout(), SCENE_MODEL_NAME)

    def standalone_scene_xml(self) -> str:
        """One self-contained file: the model's sections followed by the scene's."""
        return _model_xml(
            self.geometry,
            self.timestep,
            self.ctrl_home,
            self.command,
            scene_lines=scene_mod.scene_lines(self.design, self.scene_layout()),
        )


def _version() -> str:
    try:
        return metadata.version("tensegrity-mj")
    except metadata.PackageNotFoundError:  # pragma: no cover (running from a bare checkout)
        return "dev"


def height_scale(g: StewartGeometry) -> float:
    """The structure's height scale (m): home height plus the pilot's head above the mass centre."""
    return g.home[5] + pilot_head()[2]


def plate_thickness(g: StewartGeometry) -> float:
    return 0.04 * g.home[5]


def _header_lines(g: StewartGeometry, limits, command: str) -> list[str]:
    d = g.design
    deg = math.degrees
    return [
        "  <!-- Stewart platform (6-UPS hexapod, Moog 6DOF2000E class scaled to a tensegrity "
        f"design's footprint), generated by tensegrity-mj {_version()} with MuJoCo "
        f"{mujoco.__version__}.",
        f"       Regenerate: {command}",
        f"       Design: b={_f(d.base_side)} m (base joints on the circumcircle b/sqrt(3) = "
        f"{_f(d.base_side / math.sqrt(3))} m), M_t={_f(d.mass)} kg, J={_v(d.inertia)} kg m^2, "
        f"g={_f(d.gravity)} m/s^2, leg radius = bar radius = {_f(d.bar_radius)} m "
        f"(design hash {d.digest()}).",
        f"       Scale sigma = {_f(g.scale)} (b/sqrt(3) / 0.787 m); legs {_f(g.leg_length_min)} .. "
        f"{_f(g.leg_length_max)} m (stroke {_f(g.stroke)} m), home Z = {_f(g.home[5])} m at "
        "mid-stroke;",
        f"       limits: leg speed {_f(limits.speed)} m/s, leg force {_f(limits.force)} N, "
        f"universal hinges {_f(deg(limits.universal))} deg, spherical tilt "
        f"{_f(deg(limits.spherical))} deg, leg clearance {_f(limits.clearance)} m "
        "(monitored, not enforced). -->",
    ]


def _option_lines(g: StewartGeometry, timestep: float) -> list[str]:
    return [
        '  <compiler angle="radian" autolimits="true"/>',
        f"  <!-- timestep: the tensegrity's control period {_f(MAX_TIMESTEP)} s (the loop writes "
        "the leg forces every step); RK4 as the tensegrity's model. -->",
        f'  <option timestep="{_f(timestep)}" integrator="RK4" '
        f'gravity="0 0 {_f(-g.design.gravity)}">',
        '    <flag contact="disable"/>  '
        "<!-- joint limits and leg clearance are monitored, not resolved -->",
        "  </option>",
        "  <visual>",
        '    <global offwidth="1280" offheight="960"/>',
        '    <map znear="0.01"/>',
        "  </visual>",
    ]


def _default_lines(g: StewartGeometry, timestep: float) -> list[str]:
    r = g.legs.radius
    solref = _f(CLOSURE_TIMECONST_STEPS * timestep)
    return [
        "  <default>",
        '    <default class="stewart">',
        '      <geom contype="0" conaffinity="0" density="0" group="2"/>',
        f'      <site type="sphere" size="{_f(1.6 * r)}" rgba="0.85 0.85 0.85 1" group="2"/>',
        f'      <equality solref="{solref} 1"/>  <!-- closure: time constant 2 dt -->',
        '      <default class="housing">',
        f'        <geom type="capsule" size="{_f(r)}" material="housing"/>  '
        "<!-- leg radius (Design.bar_radius) -->",
        "      </default>",
        '      <default class="rod">',
        f'        <geom type="capsule" size="{_f(ROD_RADIUS_FRACTION * r)}" material="rod"/>',
        "      </default>",
        "    </default>",
        "  </default>",
    ]


def _asset_lines(design: Design) -> list[str]:
    meshes = assets.meshes(design)
    return [
        "  <asset>",
        '    <material name="housing" rgba="0.35 0.37 0.40 1" specular="0.4"/>',
        '    <material name="rod" rgba="0.80 0.81 0.83 1" specular="0.9" shininess="0.9"/>',
        '    <material name="plate" rgba="0.30 0.32 0.36 1" specular="0.2"/>',
        '    <material name="deck" rgba="0.55 0.57 0.60 1" specular="0.3"/>',
        '    <material name="fuselage" rgba="0.93 0.93 0.95 1" specular="0.5" shininess="0.6"/>',
        '    <material name="canopy" rgba="0.15 0.25 0.40 0.85" specular="1" shininess="1"/>',
        "    <!-- the tensegrity's cockpit meshes (visual only: the cabin's inertia is the "
        "design's) -->",
        *(
            f'    <mesh name="{n}" {assets.mjcf_mesh_attributes(meshes[n])}/>'
            for n in ("cabin_fuselage", "cabin_canopy")
        ),
        "  </asset>",
    ]


def _cabin_lines(g: StewartGeometry) -> list[str]:
    d = g.design
    deck = assets.Dimensions.of(d).deck_thickness
    deck_radius = 1.1 * float(np.linalg.norm(g.platform_joints[0]))
    head = f'pos="{_v(pilot_head())}" size="{_f(1.6 * g.legs.radius)}" rgba="0.9 0.2 0.2 1"'
    return [
        f'    <body name="cabin" childclass="stewart" pos="{_v(g.home[3:])}">  '
        "<!-- at home: level, psi = 0, legs at mid-stroke -->",
        '      <freejoint name="cabin"/>',
        f'      <inertial pos="0 0 0" mass="{_f(d.mass)}" diaginertia="{_v(d.inertia)}"/>'
        "  <!-- the design's M_t and J about the mass centre, the origin of s -->",
        f'      <geom name="cabin_deck" type="cylinder" size="{_f(deck_radius)} {_f(0.5 * deck)}" '
        f'pos="0 0 {_f(0.5 * deck)}" material="deck"/>',
        '      <geom name="fuselage" type="mesh" mesh="cabin_fuselage" material="fuselage"/>',
        '      <geom name="canopy" type="mesh" mesh="cabin_canopy" material="canopy"/>',
        *(
            f'      <site name="platform_joint_{i + 1}" pos="{_v(p)}"/>'
            for i, p in enumerate(g.platform_joints)
        ),
        f"      <site name=\"pilot_head\" {head}/>  <!-- the pilot's head, as the tensegrity's -->",
        "    </body>",
    ]


def _base_lines(g: StewartGeometry) -> list[str]:
    radius = 1.1 * float(np.linalg.norm(g.base_joints[0]))
    t = plate_thickness(g)
    return [
        '    <body name="base" childclass="stewart">  <!-- welded to the world; frame e -->',
        f'      <geom name="base_plate" type="cylinder" size="{_f(radius)} {_f(0.5 * t)}" '
        f'pos="0 0 {_f(-0.5 * t)}" material="plate"/>',
        *(
            f'      <site name="base_joint_{i + 1}" pos="{_v(a)}"/>'
            for i, a in enumerate(g.base_joints)
        ),
        "    </body>",
    ]


def _leg_lines(g: StewartGeometry, i: int) -> list[str]:
    """Leg i (0-based): housing on the universal joint, rod on the slide, tip at the platform
    joint."""
    b = g.legs
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, g.base_frames[i].ravel())
    lh = g.leg_length_home
    n = i + 1
    stroke = f"{_f(g.leg_length_min - lh)} .. {_f(g.leg_length_max - lh)}"
    return [
        f'    <body name="leg{n}_housing" childclass="stewart" pos="{_v(g.base_joints[i])}" '
        f'quat="{_v(quat)}">  <!-- z along the leg at home; x, y the hinges -->',
        f'      <joint name="leg{n}_u1" type="hinge" axis="1 0 0"/>  '
        "<!-- universal joint: x = e3 x u0 -->",
        f'      <joint name="leg{n}_u2" type="hinge" axis="0 1 0"/>',
        f'      <inertial pos="0 0 {_f(0.5 * b.housing_length)}" mass="{_f(b.housing_mass)}" '
        f'diaginertia="{_v(b.housing_inertia)}"/>  '
        "<!-- aluminium tube, L_min - 2r long, 5 mm wall -->",
        f'      <geom class="housing" fromto="0 0 0 0 0 {_f(b.housing_length)}"/>',
        f'      <body name="leg{n}_rod">',
        f'        <joint name="leg{n}" type="slide" axis="0 0 1"/>  '
        f"<!-- leg length = {_f(lh)} m + qpos (stroke {stroke}) -->",
        f'        <inertial pos="0 0 {_f(lh - 0.5 * b.rod_length)}" mass="{_f(b.rod_mass)}" '
        f'diaginertia="{_v(b.rod_inertia)}"/>',
        f'        <geom class="rod" fromto="0 0 {_f(lh - b.rod_length)} 0 0 {_f(lh)}"/>',
        f'        <site name="leg{n}_tip" pos="0 0 {_f(lh)}"/>',
        "      </body>",
        "    </body>",
    ]


def _worldbody_lines(g: StewartGeometry) -> list[str]:
    s = height_scale(g)
    cam = 0.9 * s
    lines = [
        "  <worldbody>",
        '    <camera name="track" mode="targetbody" target="cabin" '
        f'pos="{_v((2 * cam, -2 * cam, 1.2 * s))}"/>',
        f'    <camera name="side" mode="fixed" pos="{_v((0, -2.6 * s, 0.5 * s))}" '
        'xyaxes="1 0 0 0 0.05 1"/>',
        *_cabin_lines(g),
        *_base_lines(g),
    ]
    for i in range(6):
        lines += _leg_lines(g, i)
    return lines + ["  </worldbody>"]


def _equality_actuator_lines(g: StewartGeometry, force_limit: float) -> list[str]:
    lines = ["  <equality>  <!-- the spherical joints: connects close each leg on the cabin -->"]
    lines += [
        f'    <connect name="leg{n}_spherical" class="stewart" site1="leg{n}_tip" '
        f'site2="platform_joint_{n}"/>'
        for n in range(1, 7)
    ]
    lines += [
        "  </equality>",
        "  <actuator>  <!-- leg forces (N, positive extending); ctrlrange: the force limit "
        f"{_f(force_limit)} N -->",
    ]
    lines += [
        f'    <motor name="leg{n}" joint="leg{n}" '
        f'ctrlrange="{_f(-force_limit)} {_f(force_limit)}"/>'
        for n in range(1, 7)
    ]
    return lines + ["  </actuator>"]


def home_qpos(g: StewartGeometry) -> np.ndarray:
    """qpos at home: the cabin at home (identity quaternion), every hinge and slide at 0."""
    return np.concatenate([g.home[3:], [1.0, 0.0, 0.0, 0.0], np.zeros(18)])


def _keyframe_lines(g: StewartGeometry, ctrl_home) -> list[str]:
    return [
        "  <keyframe>",
        f'    <key name="home" qpos="{_v(home_qpos(g))}" ctrl="{_v(ctrl_home)}"/>'
        "  <!-- home; ctrl: the static leg forces that hold it -->",
        "  </keyframe>",
    ]


def _model_xml(
    g: StewartGeometry, timestep: float, ctrl_home, command: str, scene_lines=None
) -> str:
    limits = leg_limits(g)
    body = [
        *_header_lines(g, limits, command),
        *_option_lines(g, timestep),
        *_default_lines(g, timestep),
        *_asset_lines(g.design),
        *_worldbody_lines(g),
        *_equality_actuator_lines(g, limits.force),
        *_keyframe_lines(g, ctrl_home),
    ]
    if scene_lines is None:
        return "\n".join([f'<mujoco model="{MODEL_NAME}">', *body, "</mujoco>"]) + "\n"
    return (
        "\n".join([f'<mujoco model="{SCENE_MODEL_NAME}">', *body, *scene_lines, "</mujoco>"]) + "\n"
    )


def generate(design: Design | None = None, *, command: str | None = None) -> GeneratedStewart:
    """Build, compile and return the MJCF model of the Stewart platform of ``design``'s
    footprint (the paper's design by default)."""
    design = design or Design.paper()
    g = StewartGeometry.of(design)
    command = command or LIBRARY_COMMAND
    timestep = MAX_TIMESTEP
    ctrl = inverse_dynamics(g, g.home, np.zeros(6), np.zeros(6))
    xml = _model_xml(g, timestep, ctrl, command)
    mujoco.MjModel.from_xml_string(xml)  # never hand out a model MuJoCo refuses
    return GeneratedStewart(g, xml, timestep, home_qpos(g), ctrl, command)


def planned_files(model_path, scene: str | None) -> list:
    """The files :func:`write_model_files` writes: ``NAME.xml`` and, with a scene,
    ``NAME_scene.xml``
    (the meshes are inlined; the tensegrity's STL folder is not repeated)."""
    from pathlib import Path

    from ..model.files import scene_path

    p = Path(model_path)
    return [p, *([scene_path(p)] if scene else [])]


def write_model_files(generated: GeneratedStewart, model_path, *, scene: str | None = None) -> list:
    """Write the model as ``model_path`` and, with ``scene`` ('include' or 'standalone'), its scene
    beside it, each atomically; a file that belongs to another model is refused first
    (:func:`tensegrity_mj.model.files.refuse_foreign`). ``model_path`` may be a Reservation."""
    from pathlib import Path

    from ..errors import TensegrityError
    from ..io import write_text_atomic
    from ..model.files import SCENES, refuse_foreign, scene_path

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
    return written


def write_stewart_model(design: Design, output: str, scene: str | None, command: str) -> str:
    """Write the model's files (``command`` regenerates them: it goes into the header); return
    the line that says what was written."""
    from ..io import reserved
    from ..model.files import refuse_foreign

    refuse_foreign(output, scene)
    with reserved(*planned_files(output, scene)) as (out, *_):
        model = generate(design, command=command)
        written = write_model_files(model, out, scene=scene)
    g = model.geometry
    return (
        f"wrote {', '.join(str(p) for p in written)} (timestep {model.timestep:g} s, "
        f"home Z = {g.home[5]:.4f} m, "
        f"legs {g.leg_length_min:.4f} .. {g.leg_length_max:.4f} m)"
    )
