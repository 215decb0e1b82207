"""The MuJoCo Warp plant: the generated MJCF model stepped by MJWarp (``mujoco_warp``), one world.

The model is the same text MuJoCo C compiles (:func:`tensegrity_mj.model.mjcf.generate`), so
the tendons are MuJoCo's own dead-band springs (``springlength="0 l_r"``) and the dynamics
MJWarp's port of MuJoCo's pipeline. What differs is the arithmetic: MJWarp computes in
**float32**, so its results carry a relative rounding floor near 1e-7 per operation
(2⁻²³ ≈ 1.2e-7), which is part of what its numbers mean (:attr:`precision`).

Device: a CUDA GPU when Warp finds one, else Warp's CPU device (``device=`` overrides; the
chosen one is :attr:`device`). On the CPU device every step launches MJWarp's kernels one by
one (~5 ms a step on two cores, several hundred times MuJoCo C); kernels compile on first use
(~15 s, then cached by Warp). MJWarp's state layout is MuJoCo's: qpos = [x y z qw qx qy qz],
qvel = [v (world), ω (body)]; A = ∂l/∂q comes from MJWarp's own tendon Jacobian ``ten_J``.
"""

from __future__ import annotations

import contextlib
import math

import mujoco
import numpy as np

from ..errors import SimulationError, TensegrityError
from ..model.coordinates import (
    paper_acceleration,
    paper_jacobian,
    paper_state,
    q_from_qpos,
    qpos_from_q,
    qvel_from_qd,
)
from ..model.geometry import BARS
from ..model.mjcf import generate
from . import rigid_cabin as rc
from .base import PlantReadings

INTEGRATORS = ("rk4", "euler", "implicitfast")
#: the root of MJWarp's float32 forces: central differences need h ≫ √(ε₃₂) scale, so h = 1e-4
#: (truncation h²·f‴ ~ 1e-8 relative, rounding ε₃₂·|F|/h ~ 1e-3 relative: the solver still
#: converges)
FD_STEP = 1e-4
#: accept a residual acceleration (m/s², rad/s²) at the float32 floor: ε₃₂·(prestress force)/M_t
#: ≈ 1e-4
EQUILIBRIUM_TOL = 1e-3


@contextlib.contextmanager
def warp_scope(device=None):
    """Warp on ``device`` with its info log (init banner, one line per kernel module loaded) off,
    Warp's log level restored afterwards: the host process keeps its own setting."""
    import warp as wp

    level = wp.config.log_level
    wp.config.log_level = max(level, wp.LOG_WARNING)
    try:
        if device is None:
            yield wp
        else:
            with wp.ScopedDevice(device):
                yield wp
    finally:
        wp.config.log_level = level


def default_device() -> str:
    """'cuda:0' when Warp sees a CUDA device, else 'cpu'."""
    with warp_scope() as wp:
        return "cuda:0" if wp.is_cuda_available() else "cpu"


class WarpPlant:
    """The generated model of ``design`` on MJWarp (float32), one world, on ``device``."""

    name = "mujoco-warp"
    precision = "float32"

    def __init__(
        self,
        design,
        *,
        dt: float | None = None,
        integrator: str | None = None,
        device: str | None = None,
    ):
        with warp_scope():
            import mujoco_warp as mjw
        self._mjw = mjw
        self.design = design
        self.device = device or default_device()
        self.integrator = integrator or INTEGRATORS[0]
        if self.integrator not in INTEGRATORS:
            raise TensegrityError(
                f"unknown integrator {integrator!r} for "
                f"mujoco-warp: choose one of {', '.join(INTEGRATORS)}"
            )
        self.generated = generate(design)
        mjm = mujoco.MjModel.from_xml_string(self.generated.xml)
        if dt is not None:
            if not (dt > 0 and math.isfinite(dt)):
                raise TensegrityError(f"timestep must be positive and finite (s), got {dt!r}")
            mjm.opt.timestep = dt
        mjm.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{self.integrator.upper()}")
        mjm.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
        self.dt = float(mjm.opt.timestep)
        self._mjm, self._mjd = mjm, mujoco.MjData(mjm)
        self._site = np.array([[mjm.site(n).id for n in bar] for bar in BARS])
        self._jac = np.zeros((mjm.ntendon, mjm.nv))
        with warp_scope(self.device):
            self._m = mjw.put_model(mjm)
            self._d = mjw.put_data(mjm, self._mjd)
        self._spring = mjm.tendon_lengthspring.astype(np.float32)[None]
        self._psi_ref = float(design.prestress.q0[0])
        self._steps = 0
        self._forwarded = False
        self._equilibrium: np.ndarray | None = None
        self.reset_equilibrium()

    # -- state ---------------------------------------------------------------------------
    def reset(self, q, qd) -> None:
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        self._set_state(qpos_from_q(q), qvel_from_qd(q, qd))
        rest = self.design.prestress.rest_lengths
        self.set_tendons(rest, self.design.stiffness / rest)
        self._psi_ref = float(q[0])
        self._steps = 0

    def _set_state(self, qpos, qvel) -> None:
        with warp_scope(self.device):
            self._mjw.reset_data(self._m, self._d)
            self._d.qpos.assign(np.asarray(qpos, dtype=np.float32)[None])
            self._d.qvel.assign(np.asarray(qvel, dtype=np.float32)[None])
        self._forwarded = False

    def reset_equilibrium(self) -> None:
        """At rest in MJWarp's own equilibrium: MuJoCo C's keyframe refined by Newton on MJWarp's
        forces."""
        if self._equilibrium is None:
            start = q_from_qpos(self.generated.qpos_equilibrium)
            self._equilibrium = rc.solve_equilibrium(
                self._rest_acceleration, start, fd_step=FD_STEP, tol=EQUILIBRIUM_TOL
            )
        self.reset(self._equilibrium, np.zeros(6))

    def _rest_acceleration(self, q) -> np.ndarray:
        self.reset(q, np.zeros(6))
        self._forward()
        return self._d.qacc.numpy()[0].astype(float)

    def _forward(self) -> None:
        if not self._forwarded:
            with warp_scope(self.device):
                self._mjw.forward(self._m, self._d)
            self._forwarded = True

    def _state(self):
        self._forward()
        state = paper_state(
            self._d.qpos.numpy()[0].astype(float),
            self._d.qvel.numpy()[0].astype(float),
            self._psi_ref,
        )
        self._psi_ref = float(state.q[0])
        return state

    def read(self) -> PlantReadings:
        """Readings at the current state from MJWarp's own forward pass (lengths, ten_J, sites)."""
        state = self._state()
        d, mjm = self._d, self._mjm
        mujoco.mju_sparse2dense(
            self._jac,
            d.ten_J.numpy()[0].astype(float),
            mjm.ten_J_rownnz,
            mjm.ten_J_rowadr,
            mjm.ten_J_colind,
        )
        bars = d.site_xpos.numpy()[0].astype(float)[self._site]
        return PlantReadings(
            state.q.copy(),
            state.qd.copy(),
            d.ten_length.numpy()[0].astype(float),
            paper_jacobian(self._jac, state),
            bars,
        )

    # -- actuation and stepping ------------------------------------------------------------
    def set_tendons(self, rest_lengths, spring_rates) -> None:
        self._spring[0, :, 1] = rest_lengths
        with warp_scope(self.device):
            self._m.tendon_lengthspring.assign(self._spring)
            self._m.tendon_stiffness.assign(np.asarray(spring_rates, dtype=np.float32)[None])
        self._forwarded = False

    def step(self) -> None:
        with warp_scope(self.device):
            self._mjw.step(self._m, self._d)
        self._steps += 1
        self._forwarded = False
        qpos, qvel = self._d.qpos.numpy(), self._d.qvel.numpy()
        if not (np.all(np.isfinite(qpos)) and np.all(np.isfinite(qvel))):
            raise SimulationError(
                "MuJoCo Warp diverged in the step ending at "
                f"t = {self.time:.6g} s (non-finite state)"
            )

    def acceleration(self) -> np.ndarray:
        state = self._state()
        return paper_acceleration(self._d.qacc.numpy()[0].astype(float), state)

    def energy(self) -> float:
        """Kinetic + tendon-spring + gravity energy computed by MJWarp (energy_pos, energy_vel)."""
        self._forward()
        with warp_scope(self.device):
            self._mjw.energy_pos(self._m, self._d)
            self._mjw.energy_vel(self._m, self._d)
        return float(self._d.energy.numpy()[0].astype(float).sum())

    @property
    def time(self) -> float:
        return self._steps * self.dt
