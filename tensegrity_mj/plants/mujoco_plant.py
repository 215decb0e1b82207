"""The MuJoCo plant: the generated MJCF model stepped by MuJoCo, read in the paper's coordinates.

MuJoCo's free joint has qpos = [x y z qw qx qy qz] and qvel = [v (world), ω (body)]; with
the paper's Ω, ω = Ω q̇_rot, so q̇_rot = Ω⁻¹ω and ∂l/∂q_rot = (∂l/∂ω) Ω. A(q) is built from
MuJoCo's own tendon Jacobian (ten_J), not from the analytic model.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ..control import solve_vector
from ..errors import SimulationError, TensegrityError
from ..model.geometry import BARS
from ..model.mjcf import PSI0, GeneratedModel, generate, q_from_qpos, qpos_from_q
from ..model.rotations import omega_matrix
from .base import PlantReadings

_DIVERGENCE = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL)
_BADQACC, _BADQPOS, _BADQVEL = (int(w) for w in _DIVERGENCE)
_RK4 = mujoco.mjtIntegrator.mjINT_RK4
_arcsin, _arctan2 = np.arcsin, np.arctan2
_STAGE_POS = mujoco.mjtStage.mjSTAGE_POS

class MujocoPlant:
    """A compiled model of ``design`` (or a given :class:`GeneratedModel`) stepped by MuJoCo."""

    name = "mujoco"
    precision = "float64"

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
        self.integrator = mujoco.mjtIntegrator(self.model.opt.integrator).name[len("mjINT_"):].lower()
        self.data = mujoco.MjData(self.model)
        self._site = np.array([[self.model.site(n).id for n in bar] for bar in BARS])
        self._jac = np.zeros((self.model.ntendon, self.model.nv))
        self._psi_ref = float(design.prestress.q0[0])
        self._spring = self.model.tendon_lengthspring.copy()
        self._state = None  # (q, q̇, Ω) of the current MuJoCo state, cleared whenever it changes
        # Live views, fetched once (each attribute access builds a new numpy view): the
        # closed loop's fast path reads and writes through them every step.
        self._qpos, self._qvel, self._qacc = self.data.qpos, self.data.qvel, self.data.qacc
        self._ten_length, self._ten_J = self.data.ten_length, self.data.ten_J
        self._lengthspring, self._stiffness = self.model.tendon_lengthspring, self.model.tendon_stiffness
        self._warning_number = self.data.warning.number
        #: qpos at our last mj_forward: step() skips the position stage only while data.qpos
        #: still equals it (an outside write to qpos falls back to a plain mj_step)
        self._qpos_forwarded = None
        self._rk4 = self.model.opt.integrator == _RK4
        self._site_flat = self._site.ravel()
        self.reset_keyframe("equilibrium")

    # -- state ---------------------------------------------------------------------------
    def reset_keyframe(self, name: str) -> None:
        mujoco.mj_resetDataKeyframe(self.model, self.data, self.model.key(name).id)
        mujoco.mj_forward(self.model, self.data)
        self._qpos_forwarded = self._qpos.tolist()
        self._state = None
        self._psi_ref = float(q_from_qpos(self.data.qpos)[0])

    def reset_equilibrium(self) -> None:
        """At rest in the generated model's equilibrium keyframe (prestress rest lengths)."""
        self.reset_keyframe("equilibrium")

    def reset(self, q, qd) -> None:
        q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = qpos_from_q(q)
        om = omega_matrix(q[1], q[2])
        self.data.qvel[:3] = qd[3:]
        self.data.qvel[3:] = om @ qd[:3]
        self._psi_ref = float(q[0])
        mujoco.mj_forward(self.model, self.data)
        self._qpos_forwarded = self._qpos.tolist()
        self._state = None

    def _q_qd(self):
        """(q, q̇, Ω) of the current state, converted once per state (read and acceleration share it).

        The arithmetic is that of :func:`~tensegrity_mj.model.mjcf.q_from_qpos` (quat_to_matrix,
        matrix_to_euler312) and :func:`~tensegrity_mj.model.rotations.omega_matrix`, operation by
        operation on Python floats (IEEE doubles like numpy's scalars, so the results are
        bit-identical) instead of through 3×3 temporaries; tests check it on random states.
        """
        if self._state is not None:
            return self._state
        qpos = self._qpos
        quat = qpos[3:7]
        w, x, y, z = (quat / math.sqrt(quat.dot(quat))).tolist()  # np.linalg.norm is sqrt(x·x)
        r21 = 2 * (y * z + x * w)
        phi = float(_arcsin(min(max(r21, -1.0), 1.0)))
        psi = float(_arctan2(-(2 * (x * y - z * w)), 1 - 2 * (x * x + z * z)))
        theta = float(_arctan2(-(2 * (x * z - y * w)), 1 - 2 * (x * x + y * y)))
        psi += 2 * math.pi * round((PSI0 - psi) / (2 * math.pi))
        psi += 2 * math.pi * round((self._psi_ref - psi) / (2 * math.pi))
        self._psi_ref = psi
        q = np.array([psi, phi, theta, *qpos[:3].tolist()])
        # math.cos/sin agree with np.cos/sin bit for bit here (checked in tests); arcsin and
        # arctan2 do not, so those stay numpy's
        cp, ct, sp, st = math.cos(phi), math.cos(theta), math.sin(phi), math.sin(theta)
        om = np.array([[-cp * st, ct, 0.0], [sp, 0.0, 1.0], [cp * ct, st, 0.0]])
        qd = np.empty(6)
        qd[:3] = solve_vector(om, self._qvel[3:])
        qd[3:] = self._qvel[:3]
        self._state = (q, qd, om, (cp, sp, ct, st))
        return self._state

    def read(self) -> PlantReadings:
        """Readings at the current state (mj_forward has run: after reset or step)."""
        q, qd, om, _ = self._q_qd()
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
        self._lengthspring[:] = self._spring  # whole-array write: the per-tendon accessor misindexes lengthspring
        self._stiffness[:] = spring_rates

    def step(self) -> None:
        """One RK4 period, then mj_forward at the new state (readings and left-limit accelerations).

        ``mj_step`` is ``mj_checkPos; mj_checkVel; mj_forward; mj_checkAcc; mj_RungeKutta``
        (engine_forward.c). Its mj_forward would redo the position stage that our own
        mj_forward after the previous step already computed for this very qpos: the position
        stage (kinematics, tendon lengths and Jacobian, mass matrix) reads qpos and the model's
        geometry and inertia, never the tendon stiffness or springlength that set_tendons
        changed. So we run the velocity and acceleration stages only (mj_forwardSkip from
        mjSTAGE_POS), which recompute the passive tendon forces with the new values. The
        result is bit-identical to mj_step (tests/test_batch.py checks it). Any external
        write to qpos between steps (reset) is followed by mj_forward, which keeps this valid.
        """
        m, d = self.model, self.data
        t_end = d.time + m.opt.timestep  # MuJoCo resets data (time included) when it diverges
        if self._rk4 and self._qpos.tolist() == self._qpos_forwarded:
            mujoco.mj_checkPos(m, d)
            mujoco.mj_checkVel(m, d)
            mujoco.mj_forwardSkip(m, d, _STAGE_POS, 0)
            mujoco.mj_checkAcc(m, d)
            mujoco.mj_RungeKutta(m, d, 4)
        else:
            mujoco.mj_step(m, d)
        self._raise_if_diverged(t_end)
        mujoco.mj_forward(m, d)  # readings and accelerations at the new state
        self._qpos_forwarded = self._qpos.tolist()
        self._state = None

    def _raise_if_diverged(self, t_end: float) -> None:
        """SimulationError with the cause if the step just taken diverged (MuJoCo's warning or a non-finite state)."""
        num = self._warning_number
        qpos, qvel = self._qpos, self._qvel
        # finite state ⇔ finite sum of squares, unless a huge (> 1e154) entry overflows it: then check exactly
        if num[_BADQACC] or num[_BADQPOS] or num[_BADQVEL] or (not math.isfinite(qpos.dot(qpos) + qvel.dot(qvel)) and not (
                np.isfinite(qpos).all() and np.isfinite(qvel).all())):
            raise SimulationError(f"MuJoCo diverged in the step ending at t = {t_end:.6g} s ({divergence_cause(self.data)})")

    def kernel_ready(self) -> bool:
        """Whether the closed loop's compiled path may drive this plant: RK4, and our own mj_forward
        at the current qpos (step() would take the same skip-position path)."""
        return self._rk4 and self._qpos.tolist() == self._qpos_forwarded

    def acceleration(self) -> np.ndarray:
        q, qd, om, (cp, sp, ct, st) = self._q_qd()
        wdot = self._qacc[3:]
        phid, thetad = qd[1], qd[2]
        om_dot = np.array([[sp * st * phid - cp * ct * thetad, -st * thetad, 0.0],  # omega_dot_matrix
                           [cp * phid, 0.0, 0.0],
                           [-sp * ct * phid - cp * st * thetad, ct * thetad, 0.0]])
        out = np.empty(6)
        out[:3] = solve_vector(om, wdot - om_dot @ qd[:3])
        out[3:] = self._qacc[:3]
        return out

    def energy(self) -> float:
        """Kinetic + tendon-spring + gravity energy, computed by MuJoCo (mj_energyPos, mj_energyVel)."""
        mujoco.mj_energyPos(self.model, self.data)
        mujoco.mj_energyVel(self.model, self.data)
        return float(self.data.energy[0] + self.data.energy[1])

    @property
    def time(self) -> float:
        return float(self.data.time)


_WARNING_TEXT = {_BADQACC: "Nan, Inf or huge value in QACC", _BADQPOS: "Nan, Inf or huge value in QPOS",
                 _BADQVEL: "Nan, Inf or huge value in QVEL"}


def divergence_cause(data) -> str:
    """MuJoCo's divergence warnings raised on ``data`` (its own counters, no global handler), in words."""
    said = [f"{_WARNING_TEXT[int(w)]} at DOF {int(data.warning[int(w)].lastinfo)} ({w.name})"
            for w in _DIVERGENCE if data.warning[int(w)].number]
    return "; ".join(said) or "non-finite state"
