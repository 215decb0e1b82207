"""The MuJoCo plant: the generated MJCF model stepped by MuJoCo, read in the paper's coordinates.

MuJoCo's free joint has qpos = [x y z qw qx qy qz] and qvel = [v (world), ω (body)]; with
the paper's Ω, ω = Ω q̇_rot, so q̇_rot = Ω⁻¹ω and ∂l/∂q_rot = (∂l/∂ω) Ω. A(q) is built from
MuJoCo's own tendon Jacobian (ten_J), not from the analytic model.
"""

from __future__ import annotations

import mujoco
import numpy as np

from ..errors import SimulationError, TensegrityError
from ..geometry import BARS
from ..mjcf import GeneratedModel, generate, q_from_qpos, qpos_from_q
from ..rotations import omega_matrix
from .base import PlantReadings

_DIVERGENCE = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL)


def omega_dot_matrix(phi, theta, phid, thetad):
    """dΩ/dt for Ω(φ, θ) of eq 3."""
    cp, sp, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
    return np.array([[sp * st * phid - cp * ct * thetad, -st * thetad, 0.0],
                     [cp * phid, 0.0, 0.0],
                     [-sp * ct * phid - cp * st * thetad, ct * thetad, 0.0]])


class MujocoPlant:
    """A compiled model of ``design`` (or a given :class:`GeneratedModel`) stepped by MuJoCo."""

    name = "mujoco"

    def __init__(self, design, *, dt: float | None = None, generated: GeneratedModel | None = None,
                 integrator: str | None = None):
        self.design = design
        self.generated = generated or generate(design)
        self.model = mujoco.MjModel.from_xml_string(self.generated.xml)
        if dt is not None:
            if not (dt > 0 and np.isfinite(dt)):
                raise TensegrityError(f"timestep must be positive and finite (s), got {dt!r}")
            self.model.opt.timestep = dt
        if integrator is not None:
            try:
                self.model.opt.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator.upper()}")
            except AttributeError:
                raise TensegrityError(f"unknown integrator {integrator!r}: rk4, euler, implicit or implicitfast") from None
        self.dt = float(self.model.opt.timestep)
        self.data = mujoco.MjData(self.model)
        self._site = np.array([[self.model.site(n).id for n in bar] for bar in BARS])
        self._jac = np.zeros((self.model.ntendon, self.model.nv))
        self._psi_ref = float(design.prestress.q0[0])
        self._spring = self.model.tendon_lengthspring.copy()
        self._state = None  # (q, q̇, Ω) of the current MuJoCo state, cleared whenever it changes
        self.reset_keyframe("equilibrium")

    # -- state ---------------------------------------------------------------------------
    def reset_keyframe(self, name: str) -> None:
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key(name).id)
        mujoco.mj_forward(self.model, self.data)
        self._state = None
        self._psi_ref = float(q_from_qpos(self.data.qpos)[0])

    def reset(self, q, qd) -> None:
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = qpos_from_q(q)
        om = omega_matrix(q[1], q[2])
        self.data.qvel[:3] = qd[3:]
        self.data.qvel[3:] = om @ qd[:3]
        self._psi_ref = float(q[0])
        mujoco.mj_forward(self.model, self.data)
        self._state = None

    def _q_qd(self):
        """(q, q̇, Ω) of the current state, converted once per state (read and acceleration share it)."""
        if self._state is not None:
            return self._state
        q = q_from_qpos(self.data.qpos)
        q[0] += 2 * np.pi * np.round((self._psi_ref - q[0]) / (2 * np.pi))
        self._psi_ref = float(q[0])
        om = omega_matrix(q[1], q[2])
        qd = np.concatenate([np.linalg.solve(om, self.data.qvel[3:]), self.data.qvel[:3]])
        self._state = (q, qd, om)
        return self._state

    def read(self) -> PlantReadings:
        """Readings at the current state (mj_forward has run: after reset or step)."""
        q, qd, om = self._q_qd()
        mujoco.mju_sparse2dense(self._jac, self.data.ten_J, self.model.ten_J_rownnz, self.model.ten_J_rowadr,
                                self.model.ten_J_colind)
        a = np.empty((6, 12))
        a[:3] = (self._jac[:, 3:] @ om).T
        a[3:] = self._jac[:, :3].T
        bars = self.data.site_xpos[self._site]
        return PlantReadings(q.copy(), qd.copy(), self.data.ten_length.copy(), a, bars.copy())

    # -- actuation and stepping ------------------------------------------------------------
    def set_tendons(self, rest_lengths, spring_rates) -> None:
        self._spring[:, 1] = rest_lengths
        self.model.tendon_lengthspring[:] = self._spring  # whole-array write (GUIDE §4)
        self.model.tendon_stiffness[:] = spring_rates

    def step(self) -> None:
        mujoco.mj_step(self.model, self.data)
        bad = [w.name for w in _DIVERGENCE if self.data.warning[w].number]
        if bad or not (np.all(np.isfinite(self.data.qpos)) and np.all(np.isfinite(self.data.qvel))):
            raise SimulationError(f"MuJoCo diverged at t = {self.data.time:.6g} s ({', '.join(bad) or 'non-finite state'})")
        mujoco.mj_forward(self.model, self.data)  # readings and accelerations at the new state
        self._state = None

    def acceleration(self) -> np.ndarray:
        q, qd, om = self._q_qd()
        wdot = self.data.qacc[3:]
        om_dot = omega_dot_matrix(q[1], q[2], qd[1], qd[2])
        qdd_rot = np.linalg.solve(om, wdot - om_dot @ qd[:3])
        return np.concatenate([qdd_rot, self.data.qacc[:3]])

    @property
    def time(self) -> float:
        return float(self.data.time)
