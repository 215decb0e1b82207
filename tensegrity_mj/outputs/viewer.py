"""MuJoCo's interactive viewer on a model, a recorded run, or a scenario flown live.

``tensegrity-mj view TARGET`` opens ``mujoco.viewer.launch_passive`` (the GLFW window of
MuJoCo's ``simulate``) on one of three things:

* a model file (``.xml`` with this project's structure): the standalone scene at its
  ``equilibrium`` keyframe, at rest (nothing is stepped; drag bodies with the mouse as usual);
* a recorded run (``.npz`` written by ``simulate`` or ``fly``): replayed at real speed, each frame
  with the state recorded at that instant and the rest lengths and spring rates k/l_r in force
  then, so a taut tendon is drawn straight and a slack one (MuJoCo draws a tendon shorter
  than its rest length sagging) only where the run was slack; a ``fly`` run also shows the
  specific force at the pilot's head then, aircraft vs simulator;
* a scenario (``elevator``, ``flap``, ...): flown live by the paper's controller on the MuJoCo
  plant, one control period per step, paced to the wall clock (the window shows the plant's
  own MjModel and MjData).

Space pauses and resumes a replay or a live run. ``close_after`` closes the window after that
many seconds of wall time; with ``screenshot`` the window's 3-D view is saved as PNG just
before. A display is needed (X11 ``DISPLAY`` or Wayland); under CI, Xvfb provides one.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import time
import warnings
from pathlib import Path

import numpy as np

from ..errors import TensegrityError, about
from ..io import atomic_path, check_writable

KEY_SPACE = 32  #: GLFW key code of the space bar
FRAME_S = 1.0 / 60.0  #: the window is synced at about this period
LIVE_ROWS = 1024  #: rows a live run keeps (its monitors see every row; nothing else reads them)


@dataclasses.dataclass(frozen=True)
class Target:
    kind: str  #: 'model', 'run' or 'scenario'
    value: str  #: path or scenario name


def resolve(target: str) -> Target:
    """What ``target`` names: a scenario, a model file (.xml) or a run file (.npz); one-line error
    otherwise."""
    from ..studies.experiments import EXPERIMENTS

    if target in EXPERIMENTS:
        return Target("scenario", target)
    p = Path(target)
    suffix = p.suffix.lower()
    if suffix in (".xml", ".npz"):
        if not p.exists():
            raise TensegrityError(
                f"{'model' if suffix == '.xml' else 'run'} file {target!r} does not exist"
            )
        return Target("model" if suffix == ".xml" else "run", target)
    raise TensegrityError(
        f"cannot view {target!r}: expected a model (.xml), a run (.npz) or a scenario "
        f"({', '.join(EXPERIMENTS)})"
    )


def check_options(close_after: float | None, screenshot) -> Path | None:
    if close_after is not None and not (math.isfinite(close_after) and close_after > 0):
        raise about(
            TensegrityError(f"close_after must be positive (s), got {close_after:g}"), "close_after"
        )
    if screenshot is None:
        return None
    if close_after is None:
        raise about(
            TensegrityError(
                "screenshot needs close_after S (the picture is taken as the window closes)"
            ),
            "screenshot",
            "close_after",
        )
    out = Path(screenshot)
    if out.suffix.lower() != ".png":
        raise TensegrityError(f"screenshot {str(out)!r} must end in .png")
    return check_writable(out)


def check_display() -> None:
    """Raise a one-line error unless a window can be opened (a display and GLFW)."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise TensegrityError(
            "no display to open the viewer on: DISPLAY is not set (on a headless machine run "
            "it under Xvfb: xvfb-run tensegrity-mj view ...)"
        )
    try:
        import glfw
    except Exception as exc:  # ImportError, or no GLFW shared library
        raise TensegrityError(f"the viewer needs GLFW: {exc}") from None
    with warnings.catch_warnings():
        warnings.simplefilter(
            "ignore"
        )  # glfw reports its errors as warnings: we say it in one line
        ok = glfw.init()
    if not ok:
        where = os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        raise TensegrityError(
            f"cannot open a window on display {where!r} (GLFW could not initialise: is the X "
            "server running?)"
        )


# ------------------------------------------------------------------------------------ what is shown
class _Show:
    """A model and data to show, and how to advance them to a wall-clock time."""

    title = ""
    duration = 0.0  #: s of simulated time it has (0: a still)
    stopped: str | None = None  #: why a live run ended early
    shown = 0.0  #: simulated time on screen, s

    def advance(self, t: float) -> None:  # pragma: no cover - interface
        """Bring model and data to simulated time ``t`` (called under the viewer's lock)."""

    def cues(self) -> str:
        """Extra lines for the overlay at the time shown (a fly run's specific force at the
        head)."""
        return ""


class _Still(_Show):
    def __init__(self, model, data, title: str):
        self.model, self.data, self.title = model, data, title


class _Replay(_Show):
    """A recorded run (``simulate``'s or ``fly``'s): state, rest lengths and spring rates of the
    step in force at t.

    A fly run also shows, beside the time, the specific force at the pilot's head then: aircraft vs
    simulator.
    """

    def __init__(self, path):
        import mujoco

        from ..model.mjcf import generate
        from .inputs import load_recorded

        run = load_recorded(path)
        data = run.arrays
        self.model = generate(run.design).scene_spec().compile()  # the scene, derived with MjSpec
        self.data = mujoco.MjData(self.model)
        ok = np.all(np.isfinite(data["q"]), axis=1) & np.all(
            np.isfinite(data["rest_lengths"]), axis=1
        )
        if not ok.any():
            raise TensegrityError(f"run file {str(path)!r} recorded no finite state to replay")
        last = int(np.nonzero(ok)[0][-1])
        self.t = data["t"][: last + 1] - data["t"][0]
        self.q, self.rest = data["q"][: last + 1], data["rest_lengths"][: last + 1]
        self.k = run.design.stiffness
        self.duration = float(self.t[-1])
        self.title = f"{run.title} replay"
        self._spring = self.model.tendon_lengthspring.copy()
        self._cues = (
            (data["sample_t"] - data["t"][0], data["aircraft_stimulus"], data["simulator_stimulus"])
            if run.is_fly
            else None
        )

    def index(self, t: float) -> int:
        return int(np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, len(self.t) - 1))

    def advance(self, t: float) -> None:
        i = self.index(t)
        self.shown = float(self.t[i])
        pose_scene(self.model, self.data, self.q[i], self.rest[i], self.k, self.shown, self._spring)

    def cues(self) -> str:
        """A fly run's specific force at the head at the time shown (aircraft vs simulator), else
        nothing."""
        if self._cues is None:
            return ""
        t, air, sim = self._cues
        k = int(np.clip(np.searchsorted(t, self.shown, side="right") - 1, 0, len(t) - 1))
        return "\n" + "\n".join(
            f"f_{a} aircraft {air[k, j]:+6.2f}  simulator {sim[k, j]:+6.2f} m/s2"
            for j, a in enumerate("xyz")
        )


def pose_scene(model, data, q, rest_lengths, stiffness: float, t: float, spring=None) -> None:
    """The scene's cabin at pose q (6,) with the rest lengths (12,) and spring rates k/l_r in force,
    so a taut tendon is drawn straight and a slack one sagging; ``spring``: a copy of the model's
    ``tendon_lengthspring`` to write through (one is made when None)."""
    import mujoco

    from ..model.mjcf import qpos_from_q

    spring = model.tendon_lengthspring.copy() if spring is None else spring
    data.qpos[:] = qpos_from_q(q)
    spring[:, 1] = rest_lengths
    model.tendon_lengthspring[:] = spring  # whole-array write (see the MuJoCo plant)
    model.tendon_stiffness[:] = stiffness / np.asarray(rest_lengths)
    data.time = float(t)
    mujoco.mj_forward(model, data)


class _Live(_Show):
    """A scenario flown by the paper's controller on the MuJoCo plant, one control period per step.

    The run is the closed loop's :class:`~tensegrity_mj.loop.stepper.Stepper` (the reference loop
    of ``simulate``), keeping only its latest rows; each frame advances it to the wall clock's time,
    and its monitors decide what a fault is (the latest is shown beside the time).
    """

    def __init__(self, scenario: str, design, duration: float, active=None):
        from ..loop.stepper import Stepper
        from ..studies.experiments import prepare_run

        s = prepare_run(scenario, design=design, duration=duration, active=active)
        self.setup, self.plant = s, s.plant
        self.model, self.data = s.plant.model, s.plant.data
        # the plant's model has no scene lights: brighten its headlight (visual only) as the scene
        # does
        self.model.vis.headlight.ambient[:] = 0.3
        self.model.vis.headlight.diffuse[:] = 0.6
        self.stepper = Stepper(
            [s.plant],
            s.paper_controller(),
            [s.domain],
            bar_diameter=2 * s.nominal.bar_radius,
            keep=LIVE_ROWS,
        )
        self.stepper.reset()
        self.n = len(s.desired[0])
        self.i = 0
        self.duration = float(s.desired[0][-1])
        self.title = f"{scenario} live"

    def advance(self, t: float) -> None:
        target = min(int(math.floor(t / self.plant.dt + 1e-9)), self.n - 1)
        while self.i < target and self.stopped is None:
            self.stepper.step(self.setup.desired_state(self.i))
            if self.stepper.advance()[0]:
                self.i += 1
            else:
                self.stopped = self.stepper.stop_reason()
        self.shown = float(self.setup.desired[0][self.i])

    def cues(self) -> str:
        """The latest fault the loop's monitors reported, if any."""
        faults = self.stepper.faults()
        return f"\nlast fault: {faults[-1].kind} at t = {faults[-1].time:.3g} s" if faults else ""


def _still(path) -> _Still:
    import mujoco

    from .inputs import load_model

    model = load_model(path)  # one-line errors for a file that is not this project's model
    if (
        model.nlight == 0
    ):  # a bare model (no scene): show it inside the standard scene (floor, sky, lights)
        from ..model.scene import add_scene

        size = _SceneSize(bar_length=float(model.stat.extent) / 2, delta=math.radians(60.0))
        model = add_scene(mujoco.MjSpec.from_file(str(path)), size).compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("equilibrium").id)
    mujoco.mj_forward(model, data)
    return _Still(model, data, f"{Path(path).name} at equilibrium")


@dataclasses.dataclass(frozen=True)
class _SceneSize:
    """What :func:`~tensegrity_mj.model.scene.add_scene` reads of a design: its size scale 2 l cos
    δ + l (here δ = 60°, so the scale is 2 l = the model's extent)."""

    bar_length: float
    delta: float


# ------------------------------------------------------------------------------------ the window
def _set_camera(handle, show: _Show) -> dict:
    """A free camera from the side of the cabin (as the videos), framing the structure in the 3-D
    view."""
    import mujoco

    from ..model.mjcf import q_from_qpos
    from .render import _auto_camera, side_azimuth

    data = mujoco.MjData(show.model)
    q = q_from_qpos(show.data.qpos[:7])
    vp = handle.viewport
    aspect = vp.width / vp.height if vp is not None and vp.width > 0 and vp.height > 0 else 4 / 3
    lookat, dist = _auto_camera(show.model, data, [q], show.model.vis.global_.fovy, aspect)
    camera = {
        "lookat": [float(x) for x in lookat],
        "distance": 1.1 * dist,
        "azimuth": side_azimuth(q[0]),
        "elevation": -15.0,
    }
    with handle.lock():
        handle.cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        handle.cam.lookat[:] = camera["lookat"]
        handle.cam.distance, handle.cam.azimuth = camera["distance"], camera["azimuth"]
        handle.cam.elevation = camera["elevation"]
    return camera


def run_viewer(
    show: _Show,
    *,
    close_after: float | None = None,
    screenshot: Path | None = None,
    ui: bool = True,
) -> dict:
    """Open the viewer on ``show`` and drive it until the window closes (or ``close_after`` s).

    Returns what happened: frames synced, simulated seconds shown, whether it was paused,
    the screenshot path. ``ui=False`` hides the viewer's side panels (Tab and Shift+Tab
    toggle them too). Waits for the viewer's thread to end before returning.
    """
    import threading

    import mujoco
    import mujoco.viewer

    clock = PlaybackClock()

    def on_key(keycode: int) -> None:
        if keycode == KEY_SPACE:
            clock.toggle()

    before = set(threading.enumerate())
    handle = mujoco.viewer.launch_passive(
        show.model, show.data, key_callback=on_key, show_left_ui=ui, show_right_ui=ui
    )
    ui_threads = [th for th in threading.enumerate() if th not in before]
    frames, camera, size = 0, None, None
    try:
        camera = _set_camera(handle, show)
        start = time.perf_counter()
        while handle.is_running():
            now = time.perf_counter()
            if close_after is not None and now - start >= close_after:
                break
            t = min(clock.at(now), show.duration)
            with handle.lock():
                if show.duration:
                    show.advance(t)
            handle.set_texts(
                (
                    mujoco.mjtFontScale.mjFONTSCALE_150,
                    mujoco.mjtGridPos.mjGRID_BOTTOMLEFT,
                    f"{show.title}\nt = {show.shown:5.2f} s"
                    + (f" / {show.duration:.2f} s" if show.duration else "")
                    + show.cues(),
                    _status(show, clock.paused, t),
                )
            )
            handle.sync()
            frames += 1
            time.sleep(max(0.0, FRAME_S - (time.perf_counter() - now)))
        if screenshot is not None and handle.is_running():
            handle.sync()
            time.sleep(3 * FRAME_S)  # let the render thread draw the synced frame
            size = grab_window(handle, screenshot)
    finally:
        handle.close()
        for th in ui_threads:  # the window is torn down in its own thread: let it finish
            th.join(timeout=10.0)
    return {
        "frames": frames,
        "shown_s": show.shown,
        "paused": clock.paused,
        "screenshot": None if size is None else str(screenshot),
        "screenshot_size": size,
        "stopped": show.stopped,
        "camera": camera,
        "qpos": [float(x) for x in show.data.qpos],
    }


def _status(show: _Show, paused: bool, t: float) -> str:
    if not show.duration:
        return "at rest"
    state = (
        "paused"
        if paused
        else f"stopped: {show.stopped}"
        if show.stopped
        else "done"
        if t >= show.duration
        else ""
    )
    return state + "\n[space] pause"


class PlaybackClock:
    """Simulated time that follows the wall clock while running and stands still while paused."""

    def __init__(self):
        self.paused = False
        self._t = 0.0
        self._last: float | None = None

    def at(self, now: float) -> float:
        """The playback time at wall-clock time ``now`` (s, any monotonic origin)."""
        if self._last is not None and not self.paused:
            self._t += now - self._last
        self._last = now
        return self._t

    def toggle(self) -> None:
        """Pause or resume (the viewer's space bar)."""
        self.paused = not self.paused


def view(
    target: str,
    *,
    design=None,
    duration: float | None = None,
    active=None,
    close_after: float | None = None,
    screenshot=None,
    ui: bool = True,
) -> dict:
    """Open the viewer on ``target`` (model .xml, run .npz or scenario name); see the module
    docstring."""
    from ..studies.experiments import DEFAULT_DURATION

    what = resolve(target)
    out = check_options(close_after, screenshot)
    if duration is not None and not (math.isfinite(duration) and duration > 0):
        raise about(TensegrityError(f"duration must be positive (s), got {duration:g}"), "duration")
    if what.kind == "model":
        show = _still(what.value)
    elif what.kind == "run":
        show = _Replay(what.value)
    else:
        show = _Live(what.value, design, duration or DEFAULT_DURATION, active)
    check_display()
    info = run_viewer(show, close_after=close_after, screenshot=out, ui=ui)
    info["kind"], info["title"] = what.kind, show.title
    return info


# ------------------------------------------------------------------------------------ screenshot
def grab_window(handle, path: Path) -> tuple[int, int]:
    """Save the viewer's 3-D view (``handle.viewport`` inside its window) from the X server as PNG;
    returns its (width, height) in pixels."""
    from PIL import ImageGrab

    display = os.environ.get("DISPLAY")
    if not display:
        raise about(TensegrityError("screenshot needs an X display (DISPLAY)"), "screenshot")
    box = window_box(display, "MuJoCo")
    try:
        image = ImageGrab.grab(xdisplay=display)
    except OSError as exc:
        raise TensegrityError(f"cannot read the screen of display {display!r}: {exc}") from None
    if box is not None:
        x, y, w, h = box
        vp = handle.viewport
        if (
            vp is not None and vp.width > 0 and vp.height > 0
        ):  # viewport: framebuffer pixels from the bottom left
            x, y, w, h = x + vp.left, y + h - vp.bottom - vp.height, vp.width, vp.height
        image = image.crop((x, y, x + w, y + h))
    with atomic_path(path) as tmp:
        image.save(tmp, format="PNG")
    return image.size


def window_box(display: str, title_prefix: str):
    """(x, y, width, height) on the screen of the first top-level window whose name starts with
    ``title_prefix``, through Xlib (libX11 by ctypes); None if none is found or Xlib is missing."""
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("X11")
    if not name:
        return None
    x11 = ctypes.CDLL(name)
    x11.XOpenDisplay.restype = ctypes.c_void_p
    x11.XOpenDisplay.argtypes = [ctypes.c_char_p]
    x11.XDefaultRootWindow.restype = ctypes.c_ulong
    x11.XDefaultRootWindow.argtypes = [ctypes.c_void_p]
    x11.XQueryTree.argtypes = [
        ctypes.c_void_p,
        ctypes.c_ulong,
        ctypes.POINTER(ctypes.c_ulong),
        ctypes.POINTER(ctypes.c_ulong),
        ctypes.POINTER(ctypes.POINTER(ctypes.c_ulong)),
        ctypes.POINTER(ctypes.c_uint),
    ]
    x11.XFetchName.argtypes = [ctypes.c_void_p, ctypes.c_ulong, ctypes.POINTER(ctypes.c_char_p)]
    x11.XGetGeometry.argtypes = (
        [ctypes.c_void_p, ctypes.c_ulong, ctypes.POINTER(ctypes.c_ulong)]
        + [ctypes.POINTER(ctypes.c_int)] * 2
        + [ctypes.POINTER(ctypes.c_uint)] * 4
    )
    x11.XTranslateCoordinates.argtypes = [
        ctypes.c_void_p,
        ctypes.c_ulong,
        ctypes.c_ulong,
        ctypes.c_int,
        ctypes.c_int,
        ctypes.POINTER(ctypes.c_int),
        ctypes.POINTER(ctypes.c_int),
        ctypes.POINTER(ctypes.c_ulong),
    ]
    x11.XFree.argtypes = [ctypes.c_void_p]
    x11.XCloseDisplay.argtypes = [ctypes.c_void_p]
    dpy = x11.XOpenDisplay(display.encode())
    if not dpy:
        return None
    try:
        root = x11.XDefaultRootWindow(dpy)
        stack = [root]
        while stack:
            win = stack.pop()
            title = ctypes.c_char_p()
            if win != root and x11.XFetchName(dpy, win, ctypes.byref(title)) and title.value:
                found = title.value.decode(errors="replace").startswith(title_prefix)
                x11.XFree(title)
                if found:
                    r, c = ctypes.c_ulong(), ctypes.c_ulong()
                    gx, gy, sx, sy = (ctypes.c_int() for _ in range(4))
                    w, h, b, d = (ctypes.c_uint() for _ in range(4))
                    x11.XGetGeometry(
                        dpy,
                        win,
                        ctypes.byref(r),
                        ctypes.byref(gx),
                        ctypes.byref(gy),
                        ctypes.byref(w),
                        ctypes.byref(h),
                        ctypes.byref(b),
                        ctypes.byref(d),
                    )
                    x11.XTranslateCoordinates(
                        dpy, win, root, 0, 0, ctypes.byref(sx), ctypes.byref(sy), ctypes.byref(c)
                    )
                    return sx.value, sy.value, w.value, h.value
            parent, children, n = (
                ctypes.c_ulong(),
                ctypes.POINTER(ctypes.c_ulong)(),
                ctypes.c_uint(),
            )
            if x11.XQueryTree(
                dpy,
                win,
                ctypes.byref(r := ctypes.c_ulong()),
                ctypes.byref(parent),
                ctypes.byref(children),
                ctypes.byref(n),
            ):
                stack.extend(children[i] for i in range(n.value))
                if children:
                    x11.XFree(children)
        return None
    finally:
        with contextlib.suppress(Exception):
            x11.XCloseDisplay(dpy)
