"""The paper's coordinates and MuJoCo's free joint: the one conversion every path uses.

The paper's generalized coordinates are q = [ψ φ θ X Y Z]: 3-1-2 Euler angles of the cabin
frame s (R = R3(ψ) R1(φ) R2(θ) maps s to e) and the cabin mass centre in e. The body angular
velocity is ω = Ω(φ, θ) q̇_rot with

    Ω = [[−cφ sθ, cθ, 0],
         [  sφ,    0, 1],
         [ cφ cθ, sθ, 0]],      det Ω = cφ,

so, in closed form (φ ≠ ±90°),

    ψ̇ = (cθ ω₃ − sθ ω₁)/cφ,   φ̇ = cθ ω₁ + sθ ω₃,   θ̇ = ω₂ − sφ ψ̇

(ω₁, ω₂, ω₃ its components in s). MuJoCo's free joint has qpos = [x y z qw qx qy qz] and
qvel = [v in e, ω in s], hence q̇_rot = Ω⁻¹ω, q̈_rot = Ω⁻¹(ω̇ − Ω̇ q̇_rot), and a tendon
Jacobian ∂l/∂(v, ω) maps to A = ∂l/∂q as A_rot = Ωᵀ (∂l/∂ω)ᵀ, A_trans = (∂l/∂v)ᵀ.

ψ is defined up to 2π: it is taken on the branch nearest ψ0 = 300° (the prestressable
configuration) and then nearest a reference ψ (the last value read), so that a trajectory
is continuous. Every function takes stacks (leading axes) and returns stacks; the rotations
themselves are :mod:`.rotations`. ``tests/test_coordinates.py`` checks these maps against SciPy
and MuJoCo (``mju_*``, ``mj_integratePos``, finite differences of its tendon lengths); the
compiled kernels (:mod:`tensegrity_mj.compiled.kernels`) mirror the formulas operation by
operation, and ``tests/test_fast_path.py`` pins them to these functions.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .prestress import PSI0
from .rotations import euler312_from_quat, euler312_to_quat, omega_from_trig, omega_matrix

TWO_PI = 2.0 * np.pi


@dataclasses.dataclass
class PaperState:
    """A free-joint state in paper coordinates, with the trigonometry the other maps reuse."""

    q: np.ndarray  #: (..., 6)
    qd: np.ndarray  #: (..., 6)
    omega: np.ndarray  #: (..., 3, 3) Ω(φ, θ)
    cos_phi: np.ndarray
    sin_phi: np.ndarray
    cos_theta: np.ndarray
    sin_theta: np.ndarray


def nearest_branch(psi, psi_ref):
    """ψ + 2πk nearest ``psi_ref``."""
    return psi + TWO_PI * np.round((psi_ref - psi) / TWO_PI)


def paper_state(qpos, qvel, psi_ref=PSI0) -> PaperState:
    """q, q̇ of free-joint states ``qpos`` (..., 7), ``qvel`` (..., 6); ψ near ψ0, then near
    ``psi_ref``."""
    qpos, qvel = np.asarray(qpos, dtype=float), np.asarray(qvel, dtype=float)
    psi, phi, theta = euler312_from_quat(qpos[..., 3:7])
    psi = nearest_branch(nearest_branch(psi, PSI0), psi_ref)
    cp, sp, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
    w0, w1, w2 = qvel[..., 3], qvel[..., 4], qvel[..., 5]
    psid = (ct * w2 - st * w0) / cp
    q = np.stack([psi, phi, theta, qpos[..., 0], qpos[..., 1], qpos[..., 2]], axis=-1)
    qd = np.stack(
        [psid, ct * w0 + st * w2, w1 - sp * psid, qvel[..., 0], qvel[..., 1], qvel[..., 2]], axis=-1
    )
    return PaperState(q, qd, omega_from_trig(cp, sp, ct, st), cp, sp, ct, st)


def paper_acceleration(qacc, state: PaperState) -> np.ndarray:
    """q̈ from MuJoCo's qacc (..., 6) = [v̇ in e, ω̇ in s]: q̈_rot = Ω⁻¹(ω̇ − Ω̇ q̇_rot)."""
    qacc = np.asarray(qacc, dtype=float)
    cp, sp, ct, st = state.cos_phi, state.sin_phi, state.cos_theta, state.sin_theta
    psid, phid, thetad = state.qd[..., 0], state.qd[..., 1], state.qd[..., 2]
    # Ω̇ q̇_rot, Ω̇ = ∂Ω/∂φ φ̇ + ∂Ω/∂θ θ̇ (its last column is zero)
    r0 = qacc[..., 3] - ((sp * st * phid - cp * ct * thetad) * psid - st * thetad * phid)
    r1 = qacc[..., 4] - cp * phid * psid
    r2 = qacc[..., 5] - ((-sp * ct * phid - cp * st * thetad) * psid + ct * thetad * phid)
    psidd = (ct * r2 - st * r0) / cp
    return np.stack(
        [psidd, ct * r0 + st * r2, r1 - sp * psidd, qacc[..., 0], qacc[..., 1], qacc[..., 2]],
        axis=-1,
    )


def paper_jacobian(tendon_jacobian, state: PaperState) -> np.ndarray:
    """A = ∂l/∂q (..., 6, 12) from a dense tendon Jacobian ∂l/∂(v, ω) (..., 12, 6)."""
    jac = np.asarray(tendon_jacobian, dtype=float)
    a = np.empty(jac.shape[:-2] + (6, jac.shape[-2]))
    a[..., :3, :] = np.swapaxes(jac[..., :, 3:] @ state.omega, -1, -2)
    a[..., 3:, :] = np.swapaxes(jac[..., :, :3], -1, -2)
    return a


def q_from_qpos(qpos) -> np.ndarray:
    """The paper's q (..., 6) from free-joint qpos (..., 7) (ψ on the branch nearest 300°)."""
    qpos = np.asarray(qpos, dtype=float)
    return paper_state(qpos, np.zeros(qpos.shape[:-1] + (6,))).q


def qpos_from_q(q) -> np.ndarray:
    """MuJoCo free-joint qpos [x y z qw qx qy qz] (..., 7) from the paper's q = [ψ φ θ X Y Z] (...,
    6)."""
    q = np.asarray(q, dtype=float)
    return np.concatenate([q[..., 3:6], euler312_to_quat(q[..., 0], q[..., 1], q[..., 2])], axis=-1)


def qvel_from_qd(q, qd) -> np.ndarray:
    """MuJoCo free-joint qvel [v in e, ω in s] (..., 6) from the paper's q, q̇: ω = Ω(φ, θ) q̇_rot."""
    q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    omega = (omega_matrix(q[..., 1], q[..., 2]) @ qd[..., :3, None])[..., 0]
    return np.concatenate([np.broadcast_to(qd[..., 3:6], omega.shape), omega], axis=-1)
