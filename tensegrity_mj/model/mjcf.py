"""MJCF generator: a MuJoCo model of the two-stage tensegrity simulator for any :class:`Design`.

Why XML text rather than ``MjSpec`` for the model file: the file is the product users read,
diff and edit, so it is written menagerie-style with a comment beside every derived number,
in a stable order that makes golden-file tests meaningful (and ``MjSpec.to_xml`` keeps only
six significant digits); MuJoCo compiles it in the generator before it is returned, so an
invalid model never leaves this module. Models derived from it in memory (the scene, the
render model's ghost) are built with ``MjSpec``: :meth:`GeneratedModel.spec`,
:meth:`GeneratedModel.scene_spec`.

Model layout (names are the project's public interface, see docs/conventions.md):

* body ``base`` (welded to the world, frame e): base plate, bars A_i1B_i1, sites A11..B31;
* body ``cabin`` with free joint ``cabin`` (frame s): inertial (M_t, J) at its origin, deck,
  cockpit, bars A_i2B_i2, sites B12..A32;
* spatial tendons ``t1``..``t12`` (paper numbering), stiffness k/l_r, springlength ``0 l_r``:
  a dead band below l_r, so a tendon only pulls (it may go slack);
* site ``pilot_head`` on the cabin (:data:`~tensegrity_mj.model.geometry.PILOT_HEAD` in s) and
  sensors: its accelerometer (specific force, s axes: (0, 0, g) at rest) and gyro (body angular
  velocity), each tendon's length and velocity (``t1_length``, ``t1_velocity``, ...), the cabin
  frame's origin and orientation in e (``cabin_pos``, ``cabin_quat``). Sensors read the state; they
  do not change the dynamics;
* keyframes ``prestress`` (q0) and ``equilibrium`` (feasible equilibrium under gravity).

The model has no actuators: it is driven by writing, every control step, both arrays
``model.tendon_lengthspring[:, 1]`` = l_r (column 0 stays 0) and ``model.tendon_stiffness`` = k/l_r
(the tendon's spring rate follows its rest length; both are live views, read at the next step).

Contacts are disabled: bars are modelled as lines (as in the paper) and their clearance is
monitored by the simulation, not resolved by a contact solver.
"""

from __future__ import annotations

import dataclasses
import math
from importlib import metadata

import mujoco
import numpy as np

from ..errors import InfeasibleError
from . import assets, geometry, scene
from .coordinates import q_from_qpos, qpos_from_q  # noqa: F401 (re-exported: the MJCF's coordinates)
from .design import Design
from .equilibrium import find_equilibrium, oscillation_frequencies
from .xmltext import num as _f
from .xmltext import nums as _v

#: what a model's header says regenerates it when its maker gives no command
LIBRARY_COMMAND = "tensegrity_mj.model.mjcf.generate(design) with the design below"

#: RK4 accuracy target: ω_max·dt ≤ 0.05 gives a per-step phase error (ω dt)⁵/120 ≈ 3e-9
#: on the fastest passive mode; 1 ms caps dt at the controller's time scale (closed-loop
#: poles of the paper's gains sit near 200–300 s⁻¹, so λ·dt ≈ 0.3).
OMEGA_DT = 0.05
MAX_TIMESTEP = 1e-3

SADDLE_RGBA = "0.90 0.45 0.10 1"
DIAGONAL_RGBA = "0.15 0.45 0.85 1"


def choose_timestep(omega_max: float) -> float:
    """Largest 1-2-5 step with ω_max·dt ≤ OMEGA_DT, capped at MAX_TIMESTEP."""
    target = min(MAX_TIMESTEP, OMEGA_DT / omega_max)
    exponent = math.floor(math.log10(target))
    for mantissa in (5.0, 2.0, 1.0):
        dt = mantissa * 10.0**exponent
        if dt <= target * (1 + 1e-12):
            return float(f"{dt:.3g}")
    return float(f"{10.0**exponent:.3g}")  # pragma: no cover (mantissa 1 always fits)


@dataclasses.dataclass(frozen=True)
class GeneratedModel:
    """What :func:`generate` returns: the XML text plus the numbers it was built from."""

    design: Design
    xml: str  #: the model (``tensegrity_simulator.xml``)
    timestep: float  #: s
    qpos_prestress: np.ndarray  #: MuJoCo qpos at q0
    qpos_equilibrium: np.ndarray  #: MuJoCo qpos at the feasible equilibrium under gravity
    omega_max: float  #: fastest passive mode at the equilibrium, rad/s
    command: str = ""  #: the command written into the header ("Regenerate: ...")

    def spec(self):
        """A fresh :class:`mujoco.MjSpec` of the model, to derive other models from."""
        return mujoco.MjSpec.from_string(self.xml)

    def scene_xml(self, model_file: str = "tensegrity_simulator.xml") -> str:
        """The text of a scene file that includes ``model_file`` (floor, lights, sky), menagerie
        style."""
        return scene.scene_xml(self.design, model_file)

    def scene_spec(self):
        """The model with its scene (:func:`~tensegrity_mj.model.scene.add_scene`), as an MjSpec."""
        return scene.add_scene(self.spec(), self.design)

    def standalone_scene_xml(self) -> str:
        """One self-contained file with the model and its scene (no include): the model's sections
        followed by the scene's, with every number and comment of the model file."""
        return _model_xml(
            self.design,
            self.timestep,
            self.qpos_prestress,
            self.qpos_equilibrium,
            self.omega_max,
            self.command,
            scene_of=scene.SCENE_MODEL_NAME,
        )


def _version() -> str:
    try:
        return metadata.version("tensegrity-mj")
    except metadata.PackageNotFoundError:  # pragma: no cover (running from a bare checkout)
        return "dev"


def _header_lines(design: Design, command: str) -> list[str]:
    """The comment that says what made the file, how to regenerate it and from which design."""
    l, b, r = design.bar_length, design.base_side, design.bar_radius
    return [
        "  <!-- Two-stage tensegrity flight simulator (Sultan, Corless, Skelton), "
        f"generated by tensegrity-mj {_version()} with MuJoCo {mujoco.__version__}.",
        f"       Regenerate: {command}",
        f"       Design: alpha={_f(math.degrees(design.alpha))} deg, "
        f"delta={_f(math.degrees(design.delta))} deg, l={_f(l)} m, b={_f(b)} m, "
        f"k={_f(design.stiffness)} N, P={_f(design.pretension)},",
        f"       M_t={_f(design.mass)} kg, J={_v(design.inertia)} kg m^2, "
        f"g={_f(design.gravity)} m/s^2, bar radius={_f(r)} m (design hash {design.digest()}). -->",
    ]


def _option_lines(design: Design, timestep: float, omega_max: float) -> list[str]:
    """Compiler, simulation options (timestep and why, RK4, gravity, no contacts) and offscreen
    size."""
    return [
        '  <compiler angle="radian" autolimits="true"/>',
        f"  <!-- timestep: fastest passive mode omega_max = {_f(omega_max)} rad/s at the "
        f"equilibrium; omega_max*dt <= {OMEGA_DT} (RK4 phase error per step ~(omega dt)^5/120), "
        f"capped at {MAX_TIMESTEP} s. -->",
        f'  <option timestep="{_f(timestep)}" '
        f'integrator="RK4" gravity="0 0 {_f(-design.gravity)}">',
        '    <flag contact="disable"/>  <!-- bars are '
        "lines; clearance is monitored, not resolved -->",
        "  </option>",
        "  <visual>",
        '    <global offwidth="1280" offheight="960"/>',
        '    <map znear="0.01"/>',
        "  </visual>",
    ]


def _default_lines(r: float) -> list[str]:
    """Default classes: visual-only geoms and sites, bars of radius r, saddle and diagonal
    tendons."""
    return [
        "  <default>",
        '    <default class="tensegrity">',
        '      <geom contype="0" conaffinity="0" density="0" group="2"/>',
        f'      <site type="sphere" size="{_f(1.6 * r)}" rgba="0.85 0.85 0.85 1" group="2"/>',
        '      <default class="bar">',
        f'        <geom type="capsule" size="{_f(r)}" '
        'material="bar"/>  <!-- bar radius (Design.bar_radius) -->',
        "      </default>",
        '      <default class="saddle">',
        f'        <tendon width="{_f(0.5 * r)}" rgba="{SADDLE_RGBA}"/>',
        "      </default>",
        '      <default class="diagonal">',
        f'        <tendon width="{_f(0.5 * r)}" rgba="{DIAGONAL_RGBA}"/>',
        "      </default>",
        "    </default>",
        "  </default>",
    ]


def _asset_lines(design: Design) -> list[str]:
    """Materials and the trimesh meshes, inlined (vertex=, face=) so the model compiles from its
    text alone."""
    l = design.bar_length
    circum = design.base_side / math.sqrt(3.0)
    lines = [
        "  <asset>",
        '    <material name="bar" rgba="0.75 0.76 0.78 1" specular="0.6" shininess="0.8"/>',
        '    <material name="plate" rgba="0.30 0.32 0.36 1" specular="0.2"/>',
        '    <material name="deck" rgba="0.55 0.57 0.60 1" specular="0.3"/>',
        '    <material name="fuselage" rgba="0.93 0.93 0.95 1" specular="0.5" shininess="0.6"/>',
        '    <material name="canopy" rgba="0.15 0.25 0.40 0.85" specular="1" shininess="1"/>',
        "    <!-- base_plate: truncated triangle 1.25x the base circumradius b/sqrt(3) = "
        f"{_f(circum)} m, {_f(0.04 * l)} m thick; cabin_deck 1.1x, {_f(0.02 * l)} m thick; "
        "cabin_fuselage: body of revolution about s1 (nose at +s1); cabin_canopy: glass. Visual "
        "only: the cabin's inertia is the design's. -->",
    ]
    lines += [
        f'    <mesh name="{name}" {assets.mjcf_mesh_attributes(mesh)}/>'
        for name, mesh in assets.meshes(design).items()
    ]
    return lines + ["  </asset>"]


def _bar_and_site_lines(nodes: dict, bars, node_names) -> list[str]:
    lines = [
        f'      <geom name="bar_{a}{b}" class="bar" fromto="{_v(nodes[a])} {_v(nodes[b])}"/>'
        for a, b in bars
    ]
    return lines + [f'      <site name="{name}" pos="{_v(nodes[name])}"/>' for name in node_names]


def _worldbody_lines(design: Design, qpos_equilibrium) -> list[str]:
    """Cameras, the base (welded, frame e) and the cabin (free joint, frame s) with bars and sites.

    The cabin body's pose is qpos0, where MuJoCo's plain viewer and mj_resetData start: the
    equilibrium under gravity, so the model opens at rest (q0 is the 'prestress' keyframe)."""
    ps = design.prestress
    scale = (
        2 * design.bar_length * math.cos(design.delta) + design.bar_length
    )  # overall height scale
    cam_d = 0.75 * scale
    lines = [
        "  <worldbody>",
        '    <camera name="track" mode="targetbody" target="cabin" '
        f'pos="{_v((cam_d, -cam_d, 0.55 * scale))}"/>',
        '    <camera name="side" mode="fixed" '
        f'pos="{_v((0, -1.15 * scale, 0.2 * scale))}" xyaxes="1 0 0 0 0.05 1"/>',
        '    <body name="base" childclass="tensegrity">  '
        "<!-- first stage, welded to the world; frame e -->",
        '      <geom name="base_plate" type="mesh" mesh="base_plate" material="plate"/>',
        *_bar_and_site_lines(geometry.base_nodes(design), geometry.BARS[:3], geometry.BASE_NODES),
        "    </body>",
        f'    <body name="cabin" childclass="tensegrity" pos="{_v(qpos_equilibrium[:3])}" '
        f'quat="{_v(qpos_equilibrium[3:])}">  <!-- second stage at its equilibrium under gravity '
        "(keyframe "
        f"'equilibrium'); q0: psi = 300 deg, Z0 = {_f(ps.z0)} m -->",
        '      <freejoint name="cabin"/>',
        f'      <inertial pos="0 0 0" mass="{_f(design.mass)}" diaginertia="{_v(design.inertia)}"/>'
        "  <!-- M_t and J (eq 51): mass centre at the centre of B12B22B32 -->",
        # a cockpit on the deck (fuselage along s1, canopy): visual only (the inertia is above)
        '      <geom name="cabin_deck" type="mesh" mesh="cabin_deck" material="deck"/>',
        '      <geom name="fuselage" type="mesh" mesh="cabin_fuselage" material="fuselage"/>',
        '      <geom name="canopy" type="mesh" mesh="cabin_canopy" material="canopy"/>',
        *_bar_and_site_lines(geometry.cabin_nodes(design), geometry.BARS[3:], geometry.CABIN_NODES),
        f'      <site name="pilot_head" pos="{_v(geometry.PILOT_HEAD)}" '
        f'size="{_f(0.8 * design.bar_radius)}" rgba="0.95 0.80 0.20 1" group="3"/>  <!-- the '
        "pilot's head: its sensors measure what the pilot feels -->",
        "    </body>",
        "  </worldbody>",
    ]
    return lines


def _tendon_lines(design: Design) -> list[str]:
    """The 12 spatial tendons (paper numbering): stiffness k/l_r, dead band springlength 0 l_r."""
    ps = design.prestress
    lines = [
        "  <tendon>",
        f"    <!-- rest lengths (eq 25): S_r = {_f(ps.saddle_rest_length)} m, D_r = "
        f"{_f(ps.diagonal_rest_length)} m; stiffness k/l_r; prestress tensions T_S = "
        f"{_f(ps.saddle_tension)} N, T_D = {_f(ps.diagonal_tension)} N.",
        "         No actuators: a controller drives the model by writing, every step, BOTH "
        "model.tendon_lengthspring[:, 1] = l_r (column 0 stays 0: pull only) AND "
        f"model.tendon_stiffness = k/l_r (k = {_f(design.stiffness)} N); the rate follows the "
        "rest length, a tendon's tension is (k/l_r)(l - l_r) when l > l_r, else 0. -->",
    ]
    for t in geometry.TENDONS:
        lr = ps.rest_lengths[t.number - 1]
        lines += [
            f'    <spatial name="{t.name}" class="{t.kind}" '
            f'stiffness="{_f(design.stiffness / lr)}" springlength="0 {_f(lr)}">  <!-- '
            f"{t.nodes[0]}{t.nodes[1]}, {t.kind} {t.group} -->",
            f'      <site site="{t.nodes[0]}"/>',
            f'      <site site="{t.nodes[1]}"/>',
            "    </spatial>",
        ]
    return lines + ["  </tendon>"]


def _sensor_lines() -> list[str]:
    """MuJoCo's own measurements: at the pilot's head, of every tendon, of the cabin frame."""
    lines = [
        "  <sensor>",
        "    <!-- at the pilot's head, cabin axes s: specific force (acceleration minus "
        "gravity: (0 0 g) at rest) and body angular velocity, what the pilot feels -->",
        '    <accelerometer name="pilot_head_accelerometer" site="pilot_head"/>',
        '    <gyro name="pilot_head_gyro" site="pilot_head"/>',
        "    <!-- the cabin frame s in e: origin (the "
        "cabin's mass centre) and orientation (w x y z) -->",
        '    <framepos name="cabin_pos" objtype="body" objname="cabin"/>',
        '    <framequat name="cabin_quat" objtype="body" objname="cabin"/>',
        "    <!-- every tendon's length (m) and its rate (m/s), paper numbering -->",
    ]
    lines += [
        f'    <tendonpos name="{t.name}_length" tendon="{t.name}"/>' for t in geometry.TENDONS
    ]
    lines += [
        f'    <tendonvel name="{t.name}_velocity" tendon="{t.name}"/>' for t in geometry.TENDONS
    ]
    return lines + ["  </sensor>"]


def _keyframe_lines(qpos_prestress, qpos_equilibrium) -> list[str]:
    return [
        "  <keyframe>",
        f'    <key name="prestress" qpos="{_v(qpos_prestress)}"/>  '
        "<!-- q0, an equilibrium without gravity -->",
        f'    <key name="equilibrium" qpos="{_v(qpos_equilibrium)}"/>  '
        "<!-- feasible equilibrium under gravity -->",
        "  </keyframe>",
    ]


def _model_lines(
    design: Design,
    timestep: float,
    qpos_prestress,
    qpos_equilibrium,
    omega_max: float,
    command: str,
) -> list[str]:
    """The children of ``<mujoco>`` of the model file, section by section."""
    return [
        *_header_lines(design, command),
        *_option_lines(design, timestep, omega_max),
        *_default_lines(design.bar_radius),
        *_asset_lines(design),
        *_worldbody_lines(design, qpos_equilibrium),
        *_tendon_lines(design),
        *_sensor_lines(),
        *_keyframe_lines(qpos_prestress, qpos_equilibrium),
    ]


def _model_xml(
    design: Design,
    timestep: float,
    qpos_prestress,
    qpos_equilibrium,
    omega_max: float,
    command: str,
    scene_of: str | None = None,
) -> str:
    """The model file's text; with ``scene_of`` (the scene's model name) a standalone scene: the
    model's sections followed by the scene's (:func:`~tensegrity_mj.model.scene.scene_lines`)."""
    body = _model_lines(design, timestep, qpos_prestress, qpos_equilibrium, omega_max, command)
    if scene_of is None:
        return "\n".join(['<mujoco model="tensegrity_simulator">', *body, "</mujoco>"]) + "\n"
    return (
        "\n".join([f'<mujoco model="{scene_of}">', *body, *scene.scene_lines(design), "</mujoco>"])
        + "\n"
    )


def _refuse_touching_bars(design: Design, qpos, fraction: float) -> None:
    pair, dist = geometry.closest_bar_pair_at(design, q_from_qpos(qpos))
    if dist < 2 * design.bar_radius:
        raise InfeasibleError(
            f"the structure cannot carry its mass: bars {pair[0]} and {pair[1]} touch (axis "
            f"distance {dist:.3g} m < diameter {2 * design.bar_radius:.3g} m) at "
            f"{100 * fraction:.0f}% of gravity"
        )


def _refuse_cabin_below_the_base(design: Design, qpos) -> None:
    """The equilibrium must hold every cabin node (B_i2, A_i2) above the base plate's top face (z
    = 0) by at least a bar's diameter, the clearance the bars keep from each other: a cabin resting
    on or under the base is no flight simulator (a 1 mm bar puts its equilibrium at Z = −0.34 m)."""
    nodes = geometry.world_nodes(design, q_from_qpos(qpos))
    name, z = min(((n, float(nodes[n][2])) for n in geometry.CABIN_NODES), key=lambda item: item[1])
    clearance = 2 * design.bar_radius
    if z < clearance:
        raise InfeasibleError(
            f"the cabin's equilibrium is not above the base: node {name} sits at z = {z:.3g} m "
            f"(cabin centre Z = {float(qpos[2]):.3g} m), less than a bar diameter "
            f"({clearance:.3g} m) above the base plate; longer bars (--bar-length) or stiffer, "
            "more pretensioned tendons raise it"
        )


def generate(design: Design | None = None, *, command: str | None = None) -> GeneratedModel:
    """Build, compile and return the MJCF model of ``design`` (the paper's by default).

    ``command`` is what the file's header says regenerates it (the CLI passes its command line;
    by default the call itself, with the design the header lists).

    The equilibrium keyframe is found with MuJoCo on the compiled model (Newton with
    continuation in gravity, :func:`~tensegrity_mj.model.equilibrium.find_equilibrium`); a design
    that cannot carry its mass, or whose equilibrium does not hold the cabin clear above the base,
    raises :class:`~tensegrity_mj.errors.InfeasibleError`.
    """
    design = design or Design.paper()
    command = command or LIBRARY_COMMAND
    qpos0 = qpos_from_q(design.prestress.q0)
    # Pass 1: compile with a provisional timestep to find the equilibrium and its fastest mode.
    draft = mujoco.MjModel.from_xml_string(
        _model_xml(design, MAX_TIMESTEP, qpos0, qpos0, 0.0, command)
    )
    qpos_eq = find_equilibrium(
        draft, qpos0, check=lambda qpos, fraction: _refuse_touching_bars(design, qpos, fraction)
    )
    _refuse_cabin_below_the_base(design, qpos_eq)
    omega_max = float(oscillation_frequencies(draft, qpos_eq)[-1])
    timestep = choose_timestep(omega_max)
    xml = _model_xml(design, timestep, qpos0, qpos_eq, omega_max, command)
    mujoco.MjModel.from_xml_string(xml)  # never hand out a model MuJoCo refuses
    return GeneratedModel(design, xml, timestep, qpos0, qpos_eq, omega_max, command)
