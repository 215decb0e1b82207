"""The served cabin in MuJoCo's viewer, live (``serve --view``).

The window (``mujoco.viewer.launch_passive``, as ``tensegrity-mj view``) shows the scene of the
design, whatever the backend that flies it: each frame poses the cabin with the latest control
step's state and rest lengths (:func:`~tensegrity_mj.outputs.viewer.pose_scene`, as a replay
does), about 30 times a second, when the loop has time to spare. Closing the window does not stop
the server. A display is needed (X11 or Wayland; Xvfb under CI).
"""

from __future__ import annotations

import threading
import time

FRAME_S = 1.0 / 30.0  #: the period of the frames, s
FORCE_AFTER_S = 0.25  #: a frame is drawn after this long even without spare time


class LiveView:
    """A viewer window on the served cabin (module docstring); :meth:`show` draws one frame."""

    def __init__(self, design, q_g, title: str):
        import mujoco
        import mujoco.viewer

        from ..model.mjcf import generate
        from ..outputs.viewer import _set_camera, check_display, pose_scene

        check_display()
        self._pose = pose_scene
        self.model = generate(design).scene_spec().compile()
        self.data = mujoco.MjData(self.model)
        self.stiffness, self.title = design.stiffness, title
        self._spring = self.model.tendon_lengthspring.copy()
        self._font = (mujoco.mjtFontScale.mjFONTSCALE_150, mujoco.mjtGridPos.mjGRID_BOTTOMLEFT)
        pose_scene(
            self.model,
            self.data,
            q_g,
            design.prestress.rest_lengths,
            self.stiffness,
            0.0,
            self._spring,
        )
        before = set(threading.enumerate())
        self.handle = mujoco.viewer.launch_passive(
            self.model, self.data, show_left_ui=False, show_right_ui=False
        )
        self._threads = [th for th in threading.enumerate() if th not in before]
        self.camera = _set_camera(self.handle, self)
        self.frames = 0
        self.closed_by_user = False
        self._last = time.perf_counter()

    def due(self, slack_s: float) -> bool:
        """Whether to draw a frame now: a frame period has passed and the loop has ``slack_s``
        (or a frame is long overdue)."""
        waited = time.perf_counter() - self._last
        return (
            not self.closed_by_user
            and waited >= FRAME_S
            and (slack_s > 0.004 or waited >= FORCE_AFTER_S)
        )

    def show(self, t: float, q, rest_lengths, text: str = "") -> None:
        """Draw the cabin at pose q with the rest lengths in force, at plant time t."""
        self._last = time.perf_counter()
        if not self.handle.is_running():
            self.closed_by_user = True
            return
        with self.handle.lock():
            self._pose(self.model, self.data, q, rest_lengths, self.stiffness, t, self._spring)
        self.handle.set_texts((*self._font, f"{self.title}\nt = {t:7.2f} s" + text, "live"))
        self.handle.sync()
        self.frames += 1

    def close(self) -> dict:
        """Close the window (waiting for its thread); what was shown."""
        self.handle.close()
        for th in self._threads:
            th.join(timeout=10.0)
        return {"frames": self.frames, "closed_by_user": self.closed_by_user, "camera": self.camera}
