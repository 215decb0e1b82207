"""A Gymnasium environment: fly the cabin through a scenario by setting the six active rest lengths.

``import tensegrity_mj.gym`` registers ``TensegrityFlight-v0`` (importing ``tensegrity_mj``
alone does not import gymnasium)::

    import gymnasium
    import tensegrity_mj.gym  # noqa: F401  (registers the env)

    env = gymnasium.make("TensegrityFlight-v0", scenario="elevator", design=Design.paper())

Needs the ``gym`` extra (``pip install 'tensegrity-mj[gym]'``).

**Plant and timing.** The MuJoCo plant of ``design`` at rest in its equilibrium, the desired
motion q^d, q̇^d, q̈^d of ``scenario`` on the plant's step grid (dt = the model's timestep, also
the control period) and the design domain D, all exactly as ``simulate`` builds them
(:func:`~tensegrity_mj.studies.experiments.prepare_run`). The env flies the closed loop's
:class:`~tensegrity_mj.loop.stepper.Stepper` (the reference loop of ``simulate``) with the
action as its controller: one ``step`` is one control period, the six active rest lengths
from the action, the six passive ones at their prestress values, all 12 written with spring
rates k/l_r, the row recorded and the plant advanced one period; the next observation is the
plant's reading then, with the desired motion of the next step. A policy that returns the
paper's controller's rest lengths therefore flies exactly ``simulate``'s run.

**Observation** (30 floats): q (6), q̇ (6), q^d (6), q̇^d (6), q̈^d (6); q = [ψ φ θ X Y Z] in rad
and m (3-1-2 Euler angles, cabin mass centre), per s and per s² for the rates.

**Action** (6 floats, the active tendons in the order of ``active``): with
``action_type="rest_lengths"`` (default) the rest lengths l_r in m; with ``"rates"`` their
rates dl_r/dt in m/s, integrated over the step (l_r += rate·dt) and clipped to the same
bounds. Bounds from the design: for each active tendon, l_min and l_max are its shortest and
longest length over the corners and centre of D (rigid geometry). Above l_max the tendon is
slack wherever the cabin is in D, so the rest length is at most l_max; below l_min/4 it would
pull with more than 3k (k the stiffness, N; T = k(l − l_r)/l_r) at its shortest, so it is at
least l_min/4. Rates are bounded by ±(l_max − l_min/4)/0.1 s (the whole range in 0.1 s, a few
times the controller's time constant 1/γ = 0.04 s).

**Reward** per step (weights in ``reward_weights``):
``−tracking·‖q − q^d‖ − slack·(slack tendons)/12 − bars·clip((d_near − d)/(d_near − 2r), 0, 1)
− domain·[q outside D]``, with ‖·‖ over rad and m mixed as the paper's tolerance r, d the least
base-to-cabin bar axis distance, 2r the bar diameter and d_near = 4r.

**Episode end.** Terminated when the state leaves D, when bars touch (d < 2r) or when the
engine diverges; truncated at the scenario's ``duration`` or when the desired motion leaves D
(where ``simulate`` stops). What counts as a fault is the loop's monitors'
(:func:`~tensegrity_mj.loop.monitors.detect_faults`, asked about the new state by
:meth:`~tensegrity_mj.loop.stepper.Stepper.inspect`), the slack flags with the rest lengths in
force over the step that just ended. ``info`` carries ``t``, ``tracking_error``, ``slack`` (12
flags), ``min_bar_distance`` and ``fault`` (why it ended, or None).

``render_mode="rgb_array"`` draws the cabin with the offscreen renderer of ``tensegrity-mj
render`` (:class:`~tensegrity_mj.outputs.render.FrameRenderer` on the render model: the scene
plus the green ghost at q^d), with the rest lengths in force written into the drawn model.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from .control import TendonCommand
from .errors import TensegrityError
from .loop.monitors import desired_outside
from .loop.stepper import Stepper
from .model.tendons import spring_rates

try:
    import gymnasium
    from gymnasium import spaces
except ImportError:  # pragma: no cover - the extra is missing
    raise TensegrityError(
        "the Gymnasium environment needs gymnasium: pip install 'tensegrity-mj[gym]'"
    ) from None

ENV_ID = "TensegrityFlight-v0"
ACTION_TYPES = ("rest_lengths", "rates")
RATE_RANGE_S = 0.1  #: the whole rest-length range may be swept in this time (action_type="rates")
MIN_REST_FRACTION = (
    0.25  #: lower rest-length bound as a fraction of the tendon's shortest length in D
)
DEFAULT_WEIGHTS = {"tracking": 1.0, "slack": 0.1, "bars": 1.0, "domain": 10.0}


def tendon_length_range(design, domain) -> tuple[np.ndarray, np.ndarray]:
    """(shortest, longest) length of each of the 12 tendons over the 64 corners and the centre of
    D, m."""
    from .model.geometry import tendon_lengths

    corners = [
        np.where(np.array(c), domain.upper, domain.lower)
        for c in itertools.product((0, 1), repeat=6)
    ]
    lengths = np.array(
        [tendon_lengths(design, q) for q in [*corners, 0.5 * (domain.lower + domain.upper)]]
    )
    return lengths.min(axis=0), lengths.max(axis=0)


class TensegrityFlightEnv(gymnasium.Env):
    """Fly ``scenario`` on the MuJoCo plant of ``design`` by setting the active rest lengths (module
    docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(
        self,
        design=None,
        scenario: str = "elevator",
        *,
        duration: float | None = None,
        active=None,
        action_type: str = "rest_lengths",
        reward_weights: dict | None = None,
        render_mode: str | None = None,
        width: int = 480,
        height: int = 360,
    ):
        from .studies.experiments import DEFAULT_DURATION, prepare_run

        if action_type not in ACTION_TYPES:
            raise TensegrityError(
                f"action_type must be one of {', '.join(ACTION_TYPES)}, got {action_type!r}"
            )
        if render_mode not in (None, "rgb_array"):
            raise TensegrityError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        weights = {**DEFAULT_WEIGHTS, **(reward_weights or {})}
        if set(weights) != set(DEFAULT_WEIGHTS) or not all(
            math.isfinite(w) and w >= 0 for w in weights.values()
        ):
            raise TensegrityError(
                f"reward_weights takes non-negative finite {', '.join(DEFAULT_WEIGHTS)}, "
                f"got {reward_weights!r}"
            )
        self.setup = s = prepare_run(
            scenario, design=design, duration=duration or DEFAULT_DURATION, active=active
        )
        self.plant, self.design = s.plant, s.design
        self.action_type, self.weights, self.render_mode = action_type, weights, render_mode
        self.active_index = np.array(s.active) - 1
        self.k = np.asarray(s.stiffness, dtype=float)
        self.bar_diameter = 2 * s.nominal.bar_radius
        self.near_distance = 2 * self.bar_diameter
        shortest, longest = tendon_length_range(s.design, s.domain)
        self.rest_low = MIN_REST_FRACTION * shortest[self.active_index]
        self.rest_high = longest[self.active_index]
        self.n_steps = len(s.desired[0])
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(30,), dtype=np.float64)
        if action_type == "rest_lengths":
            self.action_space = spaces.Box(self.rest_low, self.rest_high, dtype=np.float64)
        else:
            rate = (self.rest_high - self.rest_low) / RATE_RANGE_S
            self.action_space = spaces.Box(-rate, rate, dtype=np.float64)
        self._size = (int(width), int(height))
        self._renderer = None
        self.i = 0
        self.rest = s.passive_rest_lengths.copy()
        self.reading = None
        #: the closed loop the env flies; its record holds the episode (``stepper.result()``)
        self.stepper = Stepper(
            [self.plant], self._held_action, [s.domain], bar_diameter=self.bar_diameter
        )

    # -- helpers -------------------------------------------------------------------------
    def desired_state(self, i: int | None = None):
        """The desired motion at step ``i`` (default: the current step)."""
        return self.setup.desired_state(self.i if i is None else i)

    def _held_action(self, reading, desired) -> TendonCommand:
        """The stepper's controller: the rest lengths the last action set, spring rates k/l_r."""
        return TendonCommand(self.rest, spring_rates(self.k, self.rest))

    def _observation(self) -> np.ndarray:
        _, q_d, qd_d, qdd_d = self.setup.desired
        r, i = self.reading, self.i
        return np.concatenate([r.q, r.qd, q_d[i], qd_d[i], qdd_d[i]]).astype(np.float64)

    def _info(self, fault=None, slack=None, distance=None) -> dict:
        from .loop.monitors import min_cross_bar_distance

        r = self.reading
        dist = min_cross_bar_distance(r.bars) if distance is None else distance
        return {
            "t": float(self.setup.desired[0][self.i]),
            "tracking_error": float(np.linalg.norm(r.q - self.setup.desired[1][self.i])),
            "slack": np.zeros(12, dtype=bool) if slack is None else slack,
            "min_bar_distance": dist,
            "fault": fault,
        }

    # -- Gymnasium API ---------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """At rest in the plant's equilibrium with the prestress rest lengths, step 0
        (deterministic)."""
        super().reset(seed=seed)
        self.plant.reset_equilibrium()
        self.rest = self.setup.passive_rest_lengths.copy()
        self.plant.set_tendons(self.rest, spring_rates(self.k, self.rest))
        self.i = 0
        self.stepper.reset(rows=self.n_steps)
        self.reading = self.stepper.reading()
        return self._observation(), self._info()

    def step(self, action):
        if self.reading is None:
            raise TensegrityError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64).reshape(6)
        if not np.all(np.isfinite(a)):
            raise TensegrityError(f"the action must be 6 finite numbers, got {a!r}")
        if self.action_type == "rest_lengths":
            active = np.clip(a, self.rest_low, self.rest_high)
        else:
            active = np.clip(
                self.rest[self.active_index] + a * self.plant.dt, self.rest_low, self.rest_high
            )
        rest = self.setup.passive_rest_lengths.copy()
        rest[self.active_index] = active
        self.rest = rest
        self.stepper.step(self.desired_state())
        if not self.stepper.advance()[
            0
        ]:  # diverged: the last good observation, and the episode ends
            return (
                self._observation(),
                -self.weights["domain"],
                True,
                False,
                self._info(self.stepper.stop_reason()),
            )
        self.i += 1
        self.reading = r = self.stepper.reading()
        seen = self.stepper.inspect()
        kinds = {f.kind for f in seen.faults}
        err = float(np.linalg.norm(r.q - self.setup.desired[1][self.i]))
        outside = "state_left_domain" in kinds
        near = float(
            np.clip(
                (self.near_distance - seen.min_bar_distance)
                / (self.near_distance - self.bar_diameter),
                0.0,
                1.0,
            )
        )
        w = self.weights
        reward = -(
            w["tracking"] * err
            + w["slack"] * seen.slack.sum() / 12
            + w["bars"] * near
            + w["domain"] * outside
        )
        fault = "state left D" if outside else "bars touch" if "bars_touch" in kinds else None
        terminated = fault is not None
        truncated = False
        if not terminated:
            if self.i >= self.n_steps - 1:
                truncated, fault = True, "end of the scenario"
            elif (
                desired_outside(self.setup.domain, self._info()["t"], self.setup.desired[1][self.i])
                is not None
            ):
                truncated, fault = True, "desired motion left D"
        return (
            self._observation(),
            float(reward),
            terminated,
            truncated,
            self._info(fault, seen.slack, seen.min_bar_distance),
        )

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        import mujoco

        from .model.mjcf import qpos_from_q
        from .model.rotations import euler312_to_quat
        from .outputs.render import FrameRenderer, _auto_camera, render_model, side_azimuth

        if self._renderer is None:
            gen = getattr(self.plant, "generated", None)
            if gen is None:
                from .model.mjcf import generate

                gen = generate(self.design)
            model = render_model(gen)
            self._render_data = mujoco.MjData(model)
            self._renderer = FrameRenderer(model, *self._size)
            lookat, dist = _auto_camera(
                model,
                self._render_data,
                [self.setup.q_g],
                model.vis.global_.fovy,
                self._size[0] / self._size[1],
            )
            self._renderer.set_camera(
                "auto", lookat, 1.3 * dist, azimuth=side_azimuth(self.setup.q_g[0])
            )
            self._spring = model.tendon_lengthspring.copy()
        model, data = self._renderer.model, self._render_data
        q = self.reading.q if self.reading is not None else self.setup.q_g
        data.qpos[:] = qpos_from_q(q)
        ghost = model.body("ghost").mocapid[0]
        q_d = self.setup.desired[1][self.i]
        data.mocap_pos[ghost], data.mocap_quat[ghost] = q_d[3:6], euler312_to_quat(*q_d[:3])
        self._spring[:, 1] = self.rest
        model.tendon_lengthspring[:] = (
            self._spring
        )  # the rest lengths in force, so taut tendons are drawn straight
        model.tendon_stiffness[:] = spring_rates(self.k, self.rest)
        mujoco.mj_forward(model, data)
        return self._renderer.render(data).copy()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


if ENV_ID not in gymnasium.registry:
    gymnasium.register(id=ENV_ID, entry_point="tensegrity_mj.gym:TensegrityFlightEnv")
