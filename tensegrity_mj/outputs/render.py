"""Offscreen rendering of a flown manoeuvre: MP4 (imageio-ffmpeg) and GIF (pillow), headless.

The experiment is run first (:func:`tensegrity_mj.studies.experiments.run_experiment`), or a run
file of ``simulate`` or ``fly`` is read (:func:`render_run_file`); the recorded states are then
replayed at the video frame rate on a *render model*, derived from the model
with :class:`mujoco.MjSpec` (:func:`render_spec`): the scene (floor, sky, lights) plus a mocap
body ``ghost`` with translucent copies of the cabin geoms, placed at the desired pose q^d(t).
Nothing is simulated while rendering: each frame sets qpos from the recorded q
(:func:`~tensegrity_mj.model.mjcf.qpos_from_q`), the ghost from q^d, the tendon colours from
the recorded tensions, and calls ``mj_forward``.

What a frame shows:

* tendons coloured by tension (viridis, 0 → the run's largest tension; the colour bar is in
  the side panel); a slack tendon is drawn red and thin;
* the green translucent ghost: where the controller is asked to put the cabin;
* a side panel (matplotlib, drawn once; only the time cursor changes per frame): desired
  (black) and simulated (red, dashed) heave, pitch and surge accelerations; for a ``fly`` run the
  specific force at the pilot's head (forward, left, up), aircraft (black) and simulator (red,
  dashed).

OpenGL: ``MUJOCO_GL=egl`` or ``osmesa`` picks the backend; when it is unset, EGL is probed
in a subprocess and OSMesa is the fallback (``make system-deps`` installs either). The
context classes ``mujoco.egl.GLContext`` / ``mujoco.osmesa.GLContext`` are imported directly;
``os.environ`` is left as it was found (see ``docs/rendering.md`` for what MuJoCo itself reads).
Shadows and reflections are off and multisampling is off (``offsamples = 0``), which keeps a CPU
(Mesa llvmpipe) renderer at a few hundred frames per second at 640×360.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..checks import positive
from ..errors import TensegrityError, about
from ..io import Reservation, atomic_path, check_writable
from ..provenance import provenance

if TYPE_CHECKING:
    from ..model.design import Design

CAMERAS = ("auto", "track", "side")  #: 'auto' frames the whole run from a fixed free camera
VIDEO_SUFFIXES = (".mp4", ".gif")
MAX_SIZE = (3840, 2160)
MIN_SIZE = (160, 120)
MAX_FPS = 120.0
PANEL_FRACTION = 0.36  #: share of the frame width given to the acceleration panel
GHOST_RGBA = (0.2, 0.85, 0.35, 0.28)
SLACK_RGBA = (0.95, 0.08, 0.08, 1.0)
SLACK_WIDTH = 0.45  #: slack tendons drawn at this fraction of the normal width
TAUT_WIDTH = 1.3  #: taut tendons drawn at this multiple of the model's width (readable colours)
GIF_MAX_WIDTH = 480
GIF_MAX_FPS = 15.0


# ------------------------------------------------------------------------------------- checks
def check_options(
    output, *, width: int, height: int, fps: float, camera: str, duration: float | None
):
    """Validate the rendering options (one-line :class:`TensegrityError`); returns the output path
    (tried: its folder takes a new file), or ``output`` itself if it is a
    :class:`~tensegrity_mj.io.Reservation`."""
    out = Path(output)
    if out.suffix.lower() not in VIDEO_SUFFIXES:
        raise TensegrityError(f"video output {str(out)!r} must end in .mp4 or .gif")
    for name, value, lo, hi in (
        ("width", width, MIN_SIZE[0], MAX_SIZE[0]),
        ("height", height, MIN_SIZE[1], MAX_SIZE[1]),
    ):
        if not isinstance(value, (int, np.integer)) or isinstance(value, bool):
            raise about(
                TensegrityError(f"{name} must be a whole number of pixels, got {value!r}"), name
            )
        if not lo <= value <= hi or value % 2:
            raise about(
                TensegrityError(
                    f"{name} must be an even number of pixels in [{lo}, {hi}] (H.264 needs "
                    f"even sizes), got {value}"
                ),
                name,
            )
    fps_ok = not isinstance(fps, bool) and isinstance(fps, (int, float)) and math.isfinite(fps)
    if not (fps_ok and 1.0 <= fps <= MAX_FPS):
        raise about(
            TensegrityError(f"fps must be in [1, {MAX_FPS:g}] frames per second, got {fps!r}"),
            "fps",
        )
    if camera not in CAMERAS:
        raise TensegrityError(f"unknown camera {camera!r}: choose one of {', '.join(CAMERAS)}")
    if duration is not None:
        try:
            positive("duration", duration, "s")
        except TensegrityError as exc:
            raise about(exc, "duration") from None
    return output if isinstance(output, Reservation) else check_writable(out)


# ------------------------------------------------------------------------------------- OpenGL
_PROBED: dict[
    str, bool
] = {}  #: backend -> whether a context could be made (probed once per process)


def _probe(backend: str) -> bool:
    """Whether ``backend`` can make a context, tried in a child process (its environment, not ours):
    PyOpenGL fixes its platform when first imported, so a failed try here could not be undone."""
    code = (
        f"from mujoco.{backend} import GLContext\n"
        "c = GLContext(16, 16)\nc.make_current()\nc.free()\n"
    )
    env = dict(os.environ, MUJOCO_GL=backend, PYOPENGL_PLATFORM=backend)
    try:
        return (
            subprocess.run(
                [sys.executable, "-c", code], env=env, capture_output=True, timeout=120
            ).returncode
            == 0
        )
    except (OSError, subprocess.TimeoutExpired):
        return False


def gl_backend() -> str:
    """The headless OpenGL backend: ``MUJOCO_GL`` (or else ``PYOPENGL_PLATFORM``) if it names egl or
    osmesa, else EGL if it works here, else OSMesa. Reads the environment; never writes it."""
    requested = (
        (os.environ.get("MUJOCO_GL") or os.environ.get("PYOPENGL_PLATFORM") or "").strip().lower()
    )
    if requested in ("egl", "osmesa"):
        return requested
    if requested:
        raise TensegrityError(
            "offscreen rendering needs MUJOCO_GL=egl or "
            f"MUJOCO_GL=osmesa, got MUJOCO_GL={requested!r}"
        )
    for backend in ("egl", "osmesa"):
        if backend not in _PROBED:
            _PROBED[backend] = _probe(backend)
        if _PROBED[backend]:
            return backend
    raise TensegrityError(
        "no headless OpenGL: neither EGL nor OSMesa works here; install libegl1 and "
        "libgl1-mesa-dri, or libosmesa6 (`make system-deps`)"
    )


def _context_class(backend: str):
    """``mujoco.egl.GLContext`` or ``mujoco.osmesa.GLContext``, imported without leaving a trace in
    ``os.environ``: those modules set ``PYOPENGL_PLATFORM`` when it is unset (PyOpenGL reads it
    once, when it is first imported), so the variable is restored to what it was once the import is
    done."""
    import importlib

    before = os.environ.get("PYOPENGL_PLATFORM")
    try:
        return importlib.import_module(f"mujoco.{backend}").GLContext
    finally:
        if before is None:
            os.environ.pop("PYOPENGL_PLATFORM", None)
        else:
            os.environ["PYOPENGL_PLATFORM"] = before


def _gl_context(width: int, height: int):
    backend = gl_backend()
    try:
        ctx = _context_class(backend)(width, height)
        ctx.make_current()
    except Exception as exc:  # ImportError, OSError, OpenGL errors: all mean "no GL here"
        raise TensegrityError(
            f"cannot create a headless OpenGL context with MUJOCO_GL={backend}: "
            f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__} "
            "(install libegl1 + libgl1-mesa-dri or libosmesa6: `make system-deps`)"
        ) from None
    return ctx


# ------------------------------------------------------------------------------------- model
def render_spec(generated):
    """The scene of ``generated`` plus a mocap body ``ghost`` (desired cabin pose, rendering only),
    built with :class:`mujoco.MjSpec`: translucent copies of the deck, fuselage and cabin bars."""
    import mujoco

    from ..model import geometry

    spec = generated.scene_spec()
    ghost = spec.worldbody.add_body(name="ghost", mocap=True)
    look = dict(rgba=GHOST_RGBA, contype=0, conaffinity=0, density=0.0, group=1)
    for mesh in ("cabin_deck", "cabin_fuselage"):
        ghost.add_geom(name=f"ghost_{mesh}", type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh, **look)
    cabin = geometry.cabin_nodes(generated.design)
    for a, b in geometry.BARS[3:]:
        ghost.add_geom(
            name=f"ghost_bar_{a}{b}",
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=(1.4 * generated.design.bar_radius, 0.0, 0.0),
            fromto=(*cabin[a], *cabin[b]),
            **look,
        )
    return spec


def render_model(generated):
    """The compiled :func:`render_spec` (an :class:`mujoco.MjModel`)."""
    return render_spec(generated).compile()


@dataclasses.dataclass
class RenderStats:
    frames: int
    width: int
    height: int
    fps: float
    video_seconds: float  #: length of the video (s of simulated time)
    render_s: float  #: wall time in MuJoCo's renderer (scene update, draw, read back)
    total_s: float  #: wall time of the whole rendering (model, panel, compositing, encoding)
    backend: str
    outputs: list

    @property
    def render_fps(self) -> float:
        return self.frames / self.render_s if self.render_s > 0 else math.inf

    @property
    def total_fps(self) -> float:
        return self.frames / self.total_s if self.total_s > 0 else math.inf

    def as_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d.update(
            render_fps=self.render_fps,
            total_fps=self.total_fps,
            outputs=[str(p) for p in self.outputs],
        )
        return d

    def line(self) -> str:
        return (
            f"{self.frames} frames {self.width}x{self.height} at {self.fps:g} fps "
            f"({self.video_seconds:.2f} s of flight) in {self.total_s:.2f} s: MuJoCo renderer "
            f"{self.render_fps:.0f} frames/s, end to end {self.total_fps:.0f} frames/s "
            f"({self.backend})"
        )


class FrameRenderer:
    """MuJoCo's classic renderer on an offscreen buffer, shadows/reflections/multisampling off."""

    def __init__(self, model, width: int, height: int):
        import mujoco

        self.mujoco = mujoco
        model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
        model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
        model.vis.quality.offsamples = 0
        model.vis.quality.shadowsize = 0
        self.model, self.width, self.height = model, width, height
        self._ctx = _gl_context(width, height)
        scale = (
            mujoco.mjtFontScale.mjFONTSCALE_50
            if height < 500
            else mujoco.mjtFontScale.mjFONTSCALE_100
        )
        self.con = mujoco.MjrContext(model, scale)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.con)
        self.scn = mujoco.MjvScene(model, maxgeom=2000)
        self.scn.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        self.scn.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        self.opt = mujoco.MjvOption()
        self.pert = mujoco.MjvPerturb()
        self.cam = mujoco.MjvCamera()
        self.rect = mujoco.MjrRect(0, 0, width, height)
        self._rgb = np.empty((height, width, 3), dtype=np.uint8)

    def set_camera(self, name: str, lookat=None, distance=None, azimuth=135.0, elevation=-18.0):
        m = self.mujoco
        if name == "auto":
            self.cam.type = m.mjtCamera.mjCAMERA_FREE
            self.cam.lookat[:] = lookat
            self.cam.distance, self.cam.azimuth, self.cam.elevation = distance, azimuth, elevation
        else:
            cid = m.mj_name2id(self.model, m.mjtObj.mjOBJ_CAMERA, name)
            if cid < 0:
                raise TensegrityError(
                    f"unknown camera {name!r}: choose one of {', '.join(CAMERAS)}"
                )
            self.cam.type, self.cam.fixedcamid = m.mjtCamera.mjCAMERA_FIXED, cid

    def render(self, data, top: str | None = None, bottom: str | None = None) -> np.ndarray:
        m = self.mujoco
        m.mjv_updateScene(
            self.model, data, self.opt, self.pert, self.cam, m.mjtCatBit.mjCAT_ALL, self.scn
        )
        m.mjr_render(self.rect, self.scn, self.con)
        if top:
            m.mjr_overlay(
                m.mjtFont.mjFONT_NORMAL, m.mjtGridPos.mjGRID_TOPLEFT, self.rect, top, "", self.con
            )
        if bottom:
            m.mjr_overlay(
                m.mjtFont.mjFONT_NORMAL,
                m.mjtGridPos.mjGRID_BOTTOMLEFT,
                self.rect,
                bottom,
                "",
                self.con,
            )
        m.mjr_readPixels(self._rgb, None, self.rect, self.con)
        return self._rgb[::-1]

    def close(self):
        with contextlib.suppress(Exception):
            self.con.free()
        with contextlib.suppress(Exception):
            self._ctx.free()


# ------------------------------------------------------------------------------------- panel
@dataclasses.dataclass
class PanelSpec:
    """What the side panel plots: per row (y label, t, reference, simulated), and the legend's two
    names."""

    title: str
    rows: list
    reference: str = "desired"
    simulated: str = "MuJoCo"


def experiment_panel(name: str, result, q_g, surge: str, backend: str = "mujoco") -> PanelSpec:
    """Desired vs simulated heave, pitch and surge accelerations of a run of the paper's
    scenarios."""
    from .plots import surge_axis

    r = result
    axis = surge_axis(q_g[0], surge)
    rows = [
        ("heave Z̈ (m/s²)", r.t, r.qdd_des[:, 5], r.qdd[:, 5]),
        ("pitch θ̈ (deg/s²)", r.t, np.degrees(r.qdd_des[:, 2]), np.degrees(r.qdd[:, 2])),
        ("surge (m/s²)", r.t, r.qdd_des[:, 3:5] @ axis, r.qdd[:, 3:5] @ axis),
    ]
    return PanelSpec(
        f"{name}: desired vs {_engine_name(backend)}", rows, "desired", _engine_name(backend)
    )


def flight_panel(name: str, sample_t, aircraft_stimulus, simulator_stimulus) -> PanelSpec:
    """A ``fly`` run: the specific force at the pilot's head (frame p: forward, left, up), aircraft
    vs simulator."""
    rows = [
        (f"f_{axis} (m/s²)", sample_t, aircraft_stimulus[:, i], simulator_stimulus[:, i])
        for i, axis in enumerate("xyz")
    ]
    return PanelSpec(f"{name}: specific force at the pilot", rows, "aircraft", "simulator")


def _engine_name(backend: str) -> str:
    return {"mujoco": "MuJoCo", "analytic": "analytic"}.get(backend, backend)


class Panel:
    """Traces drawn once with matplotlib (:class:`PanelSpec`); a time cursor and a fade of the
    future per frame."""

    def __init__(
        self, spec: PanelSpec, width: int, height: int, t_end: float, t_max_tension: float
    ):
        from matplotlib import cm, colors
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        dpi = 100
        small = 6 if height < 300 else 6.5 if height < 400 else 8
        fig = Figure(figsize=(width / dpi, height / dpi), dpi=dpi)
        canvas = FigureCanvasAgg(fig)  # an Agg canvas for this figure only; no backend is chosen
        gs = fig.add_gridspec(
            4,
            1,
            height_ratios=[1, 1, 1, 0.12],
            hspace=0.7,
            left=0.24,
            right=0.96,
            top=0.93,
            bottom=0.07,
        )
        self.axes = []
        for i, (label, t, want, got) in enumerate(spec.rows):
            n = int(np.searchsorted(t, t_end + 1e-9))
            ax = fig.add_subplot(gs[i])
            ax.plot(t[:n], want[:n], "k-", lw=1.2, label=spec.reference)
            ax.plot(t[:n], got[:n], "r--", lw=1.0, label=spec.simulated)
            ax.set_xlim(0, t_end)
            ax.set_ylabel(label, fontsize=small)
            ax.tick_params(labelsize=small - 1)
            ax.grid(alpha=0.3)
            self.axes.append(ax)
        self.axes[0].legend(fontsize=small - 1, loc="upper right", ncol=2)
        title = f"{spec.title} (t in s)" if width >= 300 else f"{spec.title.split(':')[0]} (t in s)"
        self.axes[0].set_title(title, fontsize=small + 0.5)
        cax = fig.add_subplot(gs[3])
        fig.colorbar(
            cm.ScalarMappable(colors.Normalize(0, t_max_tension), "viridis"),
            cax=cax,
            orientation="horizontal",
        )
        cax.tick_params(labelsize=small - 1)
        cax.set_title("tension (N); red = slack", fontsize=small)
        canvas.draw()
        self.background = np.asarray(canvas.buffer_rgba())[..., :3].copy()
        h = self.background.shape[0]
        self.spans = []  # (row0, row1, col0, col1) of each axes, and its t → column map
        for ax in self.axes:
            x0, y0, x1, y1 = ax.get_window_extent().extents
            self.spans.append((int(h - y1), int(h - y0), int(x0), int(x1)))
        self.x_of = lambda tt: float(self.axes[0].transData.transform((tt, 0.0))[0])
        self.frame = np.empty_like(self.background)

    def at(self, t: float) -> np.ndarray:
        f = self.frame
        f[:] = self.background
        x = int(round(self.x_of(t)))
        for r0, r1, c0, c1 in self.spans:
            if x + 1 < c1:
                region = f[r0:r1, x + 1 : c1]
                region[:] = (0.35 * region + 0.65 * 255).astype(np.uint8)
            f[r0:r1, max(c0, x - 1) : x + 1] = (40, 40, 40)
        return f


# ------------------------------------------------------------------------------------- rendering
def _frame_indices(result, fps: float, duration: float | None):
    valid = np.nonzero(np.all(np.isfinite(result.q), axis=1))[0]
    if valid.size == 0:
        raise TensegrityError("the run recorded no state to render")
    t0 = float(result.t[0])
    t_last = float(result.t[valid[-1]]) - t0
    t_video = t_last if duration is None else min(duration, t_last)
    n = int(math.floor(t_video * fps + 1e-9)) + 1
    times = np.arange(n) / fps
    idx = np.clip(np.rint(times / result.dt).astype(int), 0, valid[-1])
    return times, idx, t_video


def _auto_camera(model, data, frames_q, fovy_deg: float, aspect: float):
    """Lookat and distance of a fixed free camera that keeps every node of every frame in view."""
    import mujoco

    from ..model.mjcf import qpos_from_q

    sites = []
    for q in frames_q[:: max(1, len(frames_q) // 40)]:
        data.qpos[:] = qpos_from_q(q)
        mujoco.mj_kinematics(model, data)
        sites.append(data.site_xpos.copy())
    pts = np.concatenate(sites)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    centre = 0.5 * (lo + hi)
    radius = 0.5 * float(np.linalg.norm(hi - lo))
    half = math.radians(fovy_deg) / 2
    half = min(half, math.atan(math.tan(half) * aspect))
    return centre, 1.02 * radius / math.sin(half)


def side_azimuth(psi: float) -> float:
    """Free-camera azimuth (deg) that looks at the cabin from its side, 25° towards its nose:
    the camera's forward direction is s2 = (−sin ψ, cos ψ) turned by 25°, so pitch (a rotation
    about s2) is seen nearly in the image plane."""
    return (math.degrees(psi) + 90.0 + 25.0) % 360.0


def _gif_frame(frame: np.ndarray) -> np.ndarray:
    """One GIF frame: at most :data:`GIF_MAX_WIDTH` wide, 128 colours (median cut)."""
    from PIL import Image

    img = Image.fromarray(frame)
    if img.width > GIF_MAX_WIDTH:
        img = img.resize(
            (GIF_MAX_WIDTH, int(round(img.height * GIF_MAX_WIDTH / img.width))),
            Image.Resampling.LANCZOS,
        )
    return np.asarray(img.quantize(colors=128, method=Image.Quantize.MEDIANCUT).convert("RGB"))


@dataclasses.dataclass
class Recording:
    """What a video replays: one run's histories (a RunResult), the design it was flown with, its
    panel."""

    name: str  #: in the captions
    design: Design
    q_g: np.ndarray
    #: a RunResult, or what a run file holds: t, q, q_des, rest_lengths, tensions, slack, dt
    result: Any
    panel: PanelSpec


def experiment_recording(exp) -> Recording:
    """An :class:`~tensegrity_mj.studies.experiments.Experiment` just flown."""
    return Recording(
        exp.name,
        exp.design,
        exp.q_g,
        exp.result,
        experiment_panel(exp.name, exp.result, exp.q_g, exp.surge, exp.backend),
    )


def file_recording(path) -> Recording:
    """A run file of ``simulate`` or ``fly`` (:func:`~tensegrity_mj.outputs.inputs.load_recorded`);
    a fly run's panel shows the specific force at the pilot's head, aircraft vs simulator."""
    from .inputs import load_recorded

    run = load_recorded(path)
    a = run.arrays
    if run.is_fly:
        panel = flight_panel(
            run.title, a["sample_t"], a["aircraft_stimulus"], a["simulator_stimulus"]
        )
    else:
        panel = experiment_panel(
            run.title,
            run.result,
            run.q_g,
            run.summary.get("surge", "cabin"),
            run.summary.get("backend", "mujoco"),
        )
    return Recording(run.title, run.design, run.q_g, run.result, panel)


class Replay:
    """Puts the render model in the recorded state of one step: pose, ghost, tendons.

    Each frame writes, besides qpos and the ghost's mocap pose, the rest lengths l_r the run
    held at that instant (``RunResult.rest_lengths``, held over [t_k, t_k+1)) into
    ``tendon_lengthspring[:, 1]`` and the spring rates k/l_r into ``tendon_stiffness``: MuJoCo
    draws a pull-only tendon shorter than its spring length as a hanging catenary, so without
    them every tendon shorter than its *prestress* rest length would be drawn slack, whatever it
    carries. Colours follow the recorded tensions (viridis up to ``tension_max``; slack red, thin).
    """

    def __init__(self, model, recording: Recording, tension_max: float):
        import mujoco
        from matplotlib import colormaps

        self.mujoco, self.model, self.recording = mujoco, model, recording
        self.data = mujoco.MjData(model)
        self.ghost = model.body("ghost").mocapid[0]
        #: k (N), the loop's (a perturbed plant's design scales mass and inertia only: k is the
        #: nominal one)
        self.stiffness = np.full(model.ntendon, float(recording.design.stiffness))
        self.tension_max = tension_max
        self.lut = colormaps["viridis"](np.linspace(0.0, 1.0, 256))
        self.width0 = model.tendon_width.copy()
        self.rest0 = model.tendon_lengthspring[:, 1].copy()

    def show(self, i: int) -> int:
        """Set the state of recorded step ``i`` and run ``mj_forward``; returns the number of slack
        tendons."""
        from ..model.mjcf import qpos_from_q
        from ..model.rotations import euler312_to_quat

        r, m, d = self.recording.result, self.model, self.data
        d.qpos[:] = qpos_from_q(r.q[i])
        qd = r.q_des[i] if np.all(np.isfinite(r.q_des[i])) else r.q[i]
        d.mocap_pos[self.ghost] = qd[3:6]
        d.mocap_quat[self.ghost] = euler312_to_quat(*qd[:3])
        rest = r.rest_lengths[i] if np.all(np.isfinite(r.rest_lengths[i])) else self.rest0
        m.tendon_lengthspring[:, 1] = rest  # whole arrays: the model's live views
        m.tendon_stiffness[:] = self.stiffness / rest
        tens = np.nan_to_num(r.tensions[i], nan=0.0)
        slack = r.slack[i] | (tens <= 0.0)
        rgba = self.lut[np.clip((tens / self.tension_max * 255).astype(int), 0, 255)]
        rgba[slack] = SLACK_RGBA
        m.tendon_rgba[:] = rgba
        m.tendon_width[:] = np.where(slack, SLACK_WIDTH, TAUT_WIDTH) * self.width0
        self.mujoco.mj_forward(m, d)
        return int(slack.sum())


def _tension_max(result, last: int) -> float:
    """The largest recorded tension up to step ``last`` (the top of the colour scale), N."""
    tens = result.tensions[: last + 1]
    return max(float(np.nanmax(tens)) if np.isfinite(tens).any() else 1.0, 1e-9)


def _draw_frames(replay: Replay, renderer: FrameRenderer, times, idx, panel, clock: dict):
    """One frame per (time, step), yielded as drawn: the 3-D view with its captions and the panel
    beside it (``clock['render_s']`` accumulates the time spent in MuJoCo's renderer)."""
    for tk, i in zip(times, idx, strict=False):
        n_slack = replay.show(int(i))
        t0 = time.perf_counter()
        view = renderer.render(
            replay.data,
            f"{replay.recording.name}   t = {tk:4.2f} s",
            f"green ghost: desired cabin pose\nslack tendons (red): {n_slack}",
        )
        clock["render_s"] += time.perf_counter() - t0
        yield np.concatenate([view, panel.at(tk)], axis=1) if panel else view.copy()


def _write_video(frames, out, fps: float, gif: bool, comment: str) -> tuple[list[Path], int]:
    """Encode the iterable ``frames`` as ``out`` (.mp4 with ``comment`` as metadata, or .gif), plus
    a GIF beside an MP4 when ``gif``; every file atomic (all or none). The MP4 is encoded as the
    frames come (a minute-long flight is thousands of frames); a GIF keeps only its reduced frames
    (at most :data:`GIF_MAX_FPS`). Returns (files written, frames encoded)."""
    import imageio.v2 as imageio
    import imageio.v3 as iio

    suffix = Path(out).suffix.lower()
    want_gif = suffix == ".gif" or gif
    gif_path = Path(out).with_suffix(".gif")
    gif_target = out if suffix == ".gif" else gif_path
    step = max(1, int(math.ceil(fps / GIF_MAX_FPS)))
    kept, count = [], 0
    with (
        contextlib.ExitStack() as stack
    ):  # exits in reverse: the MP4 writer closes, then each file is moved in
        gif_tmp = stack.enter_context(atomic_path(gif_target)) if want_gif else None
        writer = None
        if suffix == ".mp4":
            tmp = stack.enter_context(atomic_path(out))
            writer = imageio.get_writer(
                str(tmp),
                format="FFMPEG",
                mode="I",
                fps=fps,
                codec="libx264",
                pixelformat="yuv420p",
                macro_block_size=1,
                quality=7,
                ffmpeg_log_level="error",
                output_params=["-metadata", f"comment={comment}"],
            )
            stack.callback(writer.close)
        for f in frames:
            if writer is not None:
                writer.append_data(f)
            if want_gif and count % step == 0:
                kept.append(_gif_frame(f))
            count += 1
        if gif_tmp is not None:
            iio.imwrite(gif_tmp, kept, extension=".gif", duration=1000.0 * step / fps, loop=0)
    return ([Path(out)] if suffix == ".mp4" else []) + ([gif_path] if want_gif else []), count


def render_experiment(exp, output, **options) -> RenderStats:
    """Replay ``exp`` (an :class:`~tensegrity_mj.studies.experiments.Experiment`) into ``output``:
    :func:`render_recording`."""
    return render_recording(experiment_recording(exp), output, **options)


def render_run_file(path, output, **options) -> RenderStats:
    """Replay a run file of ``simulate`` or ``fly`` into ``output``: :func:`render_recording` of
    :func:`file_recording`."""
    return render_recording(file_recording(path), output, **options)


def render_recording(
    rec: Recording,
    output,
    *,
    width: int = 640,
    height: int = 360,
    fps: float = 30.0,
    camera: str = "auto",
    duration: float | None = None,
    gif: bool = False,
    panel: bool = True,
    generated=None,
    command=None,
) -> RenderStats:
    """Replay ``rec`` into ``output`` (.mp4 or .gif); ``duration`` None: the whole run.

    ``gif=True`` with an .mp4 output also writes the same stem as .gif (at most
    :data:`GIF_MAX_WIDTH` wide and :data:`GIF_MAX_FPS`). Every file is written atomically;
    ``command`` is recorded in the MP4's provenance comment.
    """
    out = check_options(
        output, width=width, height=height, fps=fps, camera=camera, duration=duration
    )
    start = time.perf_counter()
    from ..model.mjcf import generate

    r = rec.result
    times, idx, t_video = _frame_indices(r, fps, duration)
    replay = Replay(render_model(generated or generate(rec.design)), rec, _tension_max(r, idx[-1]))
    panel_w = 2 * int(round(PANEL_FRACTION * width / 2)) if panel else 0
    view_w = width - panel_w
    pan = Panel(rec.panel, panel_w, height, t_video, replay.tension_max) if panel else None
    renderer = FrameRenderer(replay.model, view_w, height)
    clock = {"render_s": 0.0}
    try:
        if camera == "auto":
            lookat, dist = _auto_camera(
                replay.model, replay.data, r.q[idx], replay.model.vis.global_.fovy, view_w / height
            )
            renderer.set_camera("auto", lookat, dist, azimuth=side_azimuth(rec.q_g[0]))
        else:
            renderer.set_camera(camera)
        outputs, frames = _write_video(
            _draw_frames(replay, renderer, times, idx, pan, clock),
            out,
            fps,
            gif,
            json.dumps(provenance(rec.design, command)),
        )
    finally:
        renderer.close()
    return RenderStats(
        frames,
        width,
        height,
        float(fps),
        float(t_video),
        clock["render_s"],
        time.perf_counter() - start,
        gl_backend(),
        outputs,
    )


def render_scenario(
    scenario: str,
    output,
    *,
    design=None,
    duration: float | None = 2.0,
    width: int = 640,
    height: int = 360,
    fps: float = 30.0,
    camera: str = "auto",
    gif: bool = False,
    panel: bool = True,
    flight_duration: float | None = None,
    command=None,
):
    """Fly ``scenario`` on MuJoCo and render it; returns (experiment, :class:`RenderStats`)."""
    from ..studies.experiments import experiment, run_experiment

    experiment(scenario)
    check_options(output, width=width, height=height, fps=fps, camera=camera, duration=duration)
    exp = run_experiment(scenario, design=design, duration=flight_duration or duration or 3.0)
    return exp, render_experiment(
        exp,
        output,
        width=width,
        height=height,
        fps=fps,
        camera=camera,
        duration=duration,
        gif=gif,
        panel=panel,
        command=command,
    )


def render_still(
    output,
    *,
    design=None,
    key: str = "equilibrium",
    width: int = 960,
    height: int = 600,
    camera: str = "auto",
) -> Path:
    """A PNG of the model at a keyframe (the README picture)."""
    import imageio.v3 as iio
    import mujoco

    from ..model.mjcf import generate

    out = Path(output)
    if out.suffix.lower() != ".png":
        raise TensegrityError(f"still output {str(out)!r} must end in .png")
    check_options(
        out.with_suffix(".mp4"), width=width, height=height, fps=30, camera=camera, duration=None
    )
    check_writable(out)
    gen = generate(design)
    model = render_model(gen)
    model.geom_rgba[[model.geom(f"ghost_{n}").id for n in ("cabin_deck", "cabin_fuselage")]] = 0.0
    for i in range(model.ngeom):
        if model.geom(i).name.startswith("ghost_"):
            model.geom_rgba[i] = 0.0
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(key).id)
    mujoco.mj_forward(model, data)
    renderer = FrameRenderer(model, width, height)
    try:
        if camera == "auto":
            from ..model.mjcf import q_from_qpos

            lookat, dist = _auto_camera(
                model, data, [q_from_qpos(data.qpos)], model.vis.global_.fovy, width / height
            )
            renderer.set_camera(
                "auto",
                lookat,
                0.9 * dist,
                azimuth=side_azimuth(gen.design.prestress.q0[0]),
                elevation=-15.0,
            )
            mujoco.mj_forward(model, data)
        else:
            renderer.set_camera(camera)
        mujoco.mj_resetDataKeyframe(model, data, model.key(key).id)
        mujoco.mj_forward(model, data)
        img = renderer.render(data).copy()
    finally:
        renderer.close()
    with atomic_path(out) as tmp:
        iio.imwrite(tmp, img, extension=".png")
    return out
