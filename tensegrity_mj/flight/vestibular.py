"""What the pilot perceives: semicircular canals and otoliths as linear transfer functions.

Six channels in the pilot's frame p (x forward, y left, z up; see ``docs/flight.md``):
specific force f = (f_x, f_y, f_z) through the otoliths and angular velocity
ω = (ω_x, ω_y, ω_z) (roll, pitch, yaw rates about the same axes) through the canals.

Otolith (each axis), Telban & Cardullo (2005), NASA CR-2005-213747:

    f̂/f = K (1 + T_A s) / ((1 + T_L s)(1 + T_S s)),
    K = 0.4, T_A = 13.2 s, T_L = 5.33 s, T_S = 0.66 s

(steady-state gain K; mid-band gain K T_A / T_L ≈ 0.99). Semicircular canal (each axis), same
source:

    ω̂/ω = T_L T_A s² / ((1 + T_A s)(1 + T_L s)(1 + T_S s)),   T_S = 0.1 s, T_A = 30 s (adaptation),
    T_L = 6.1 s (roll), 5.3 s (pitch), 10.2 s (yaw)

(zero steady-state gain, unit mid-band gain). Perception thresholds as tabulated there:
0.17 m/s² (x, y), 0.28 m/s² (z); 3.0 °/s (roll), 3.6 °/s (pitch), 2.6 °/s (yaw).

Each channel is realized in state space (controllable canonical form of the transfer
function) and discretized **exactly** for a zero-order-hold input at the sample period
(matrix exponential, :func:`scipy.signal.cont2discrete`); the six channels form one
block-diagonal system. The same continuous matrices serve the motion-cueing MPC's
prediction (:mod:`.cueing`), so there is one implementation of the model.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.signal import cont2discrete, tf2ss

from ..errors import TensegrityError

CHANNELS = (
    "specific_force_x",
    "specific_force_y",
    "specific_force_z",
    "angular_velocity_x",
    "angular_velocity_y",
    "angular_velocity_z",
)


@dataclasses.dataclass(frozen=True)
class OtolithParams:
    """f̂/f = K (1 + T_A s)/((1 + T_L s)(1 + T_S s)) (Telban & Cardullo 2005)."""

    gain: float = 0.4
    t_a: float = 13.2
    t_l: float = 5.33
    t_s: float = 0.66

    def transfer_function(self) -> tuple[np.ndarray, np.ndarray]:
        """(numerator, denominator) polynomial coefficients in s, highest power first."""
        num = self.gain * np.array([self.t_a, 1.0])
        den = np.polymul([self.t_l, 1.0], [self.t_s, 1.0])
        return num, den


@dataclasses.dataclass(frozen=True)
class CanalParams:
    """ω̂/ω = T_L T_A s²/((1 + T_A s)(1 + T_L s)(1 + T_S s)) (Telban & Cardullo 2005)."""

    t_l: float
    t_a: float = 30.0
    t_s: float = 0.1

    def transfer_function(self) -> tuple[np.ndarray, np.ndarray]:
        num = np.array([self.t_l * self.t_a, 0.0, 0.0])
        den = np.polymul(np.polymul([self.t_a, 1.0], [self.t_l, 1.0]), [self.t_s, 1.0])
        return num, den


@dataclasses.dataclass(frozen=True)
class VestibularModel:
    """The six channels (otoliths x, y, z; canals roll, pitch, yaw) and their thresholds (SI
    units)."""

    otolith: tuple[OtolithParams, OtolithParams, OtolithParams] = (
        OtolithParams(),
        OtolithParams(),
        OtolithParams(),
    )
    canal: tuple[CanalParams, CanalParams, CanalParams] = (
        CanalParams(6.1),
        CanalParams(5.3),
        CanalParams(10.2),
    )
    #: perception thresholds: specific force (m/s²) x, y, z, then angular velocity (rad/s) roll,
    #: pitch, yaw
    thresholds: tuple[float, ...] = (
        0.17,
        0.17,
        0.28,
        math.radians(3.0),
        math.radians(3.6),
        math.radians(2.6),
    )

    @classmethod
    def telban_cardullo(cls) -> VestibularModel:
        return cls()

    def channel_params(self):
        return (*self.otolith, *self.canal)

    def continuous(
        self, channels=range(6)
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Block-diagonal continuous (A, B, C, D) of the chosen channels: ẋ = A x + B u, ŷ = C x +
        D u.

        Input u and output ŷ have one entry per chosen channel, in the order given.
        """
        blocks = [tf2ss(*self.channel_params()[c].transfer_function()) for c in channels]
        n = sum(b[0].shape[0] for b in blocks)
        m = len(blocks)
        a, b, c, d = np.zeros((n, n)), np.zeros((n, m)), np.zeros((m, n)), np.zeros((m, m))
        i = 0
        for j, (aj, bj, cj, dj) in enumerate(blocks):
            k = aj.shape[0]
            a[i : i + k, i : i + k], b[i : i + k, j], c[j, i : i + k], d[j, j] = (
                aj,
                bj[:, 0],
                cj[0],
                dj[0, 0],
            )
            i += k
        return a, b, c, d

    def discrete(self, dt: float, channels=range(6)) -> DiscreteVestibular:
        """Exact zero-order-hold discretization at period ``dt`` (s)."""
        dt = float(dt)
        if not (math.isfinite(dt) and dt > 0):
            raise TensegrityError(f"vestibular sample period must be positive (s), got {dt!r}")
        ad, bd, cd, dd, _ = cont2discrete(self.continuous(channels), dt, method="zoh")
        return DiscreteVestibular(ad, bd, cd, dd, dt)


@dataclasses.dataclass(frozen=True)
class DiscreteVestibular:
    """x_{k+1} = A x_k + B u_k,  ŷ_k = C x_k + D u_k (u held constant over each period)."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    dt: float

    def steady_state(self, u) -> np.ndarray:
        """The state that a constant input u holds still: x = (I − A)⁻¹ B u."""
        return np.linalg.solve(
            np.eye(self.a.shape[0]) - self.a, self.b @ np.asarray(u, dtype=float)
        )

    def simulate(self, u, x0=None) -> tuple[np.ndarray, np.ndarray]:
        """Perceived ŷ (N, m) for inputs u (N, m) sampled every dt; returns (ŷ, states (N, n) before
        each input).

        ``x0`` defaults to the steady state of the first input (no start-up transient: the
        pilot has been flying the trim for a long time).
        """
        u = np.asarray(u, dtype=float)
        if u.ndim != 2 or u.shape[1] != self.b.shape[1]:
            raise TensegrityError(
                f"vestibular input must have shape (N, {self.b.shape[1]}), got {u.shape}"
            )
        x = self.steady_state(u[0]) if x0 is None else np.array(x0, dtype=float)
        states = np.empty((len(u), self.a.shape[0]))
        a, b = self.a, self.b
        for k in range(len(u)):
            states[k] = x
            x = a @ x + b @ u[k]
        return states @ self.c.T + u @ self.d.T, states


def perceive(stimulus, dt: float, model: VestibularModel | None = None) -> np.ndarray:
    """Perceived (f̂, ω̂) (N, 6) of a stimulus (N, 6) = (f_x, f_y, f_z, ω_x, ω_y, ω_z) sampled every
    dt."""
    model = model or VestibularModel()
    return model.discrete(dt).simulate(stimulus)[0]
