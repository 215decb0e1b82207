"""The cabin as the project computes it for engines without pull-only springs (Drake, PyBullet).

Those engines integrate a free rigid body with their own dynamics; the 12 tendon forces are
evaluated here, from the engine's pose of the cabin and the Design's geometry
(:mod:`tensegrity_mj.model.geometry`), and handed to the engine as one wrench:

    x_n = p + R s_n                       cabin node of tendon n in e (s_n in the cabin frame)
    r_n = x_n − b_n,  l_n = ‖r_n‖,  u_n = r_n / l_n     b_n its base node in e
    T_n = (k/l_r)_n (l_n − l_r,n)  if l_n > l_r,n, else 0     (pull-only, dead band below l_r)
    f_n = −T_n u_n on the cabin node;  F = Σ f_n,
    τ = Σ (R s_n) × f_n  (about the mass centre, in e)

Conversions between the paper's coordinates q = [ψ φ θ X Y Z] and a rigid-body state use
:mod:`tensegrity_mj.model.coordinates` (R = R3(ψ) R1(φ) R2(θ), ω_s = Ω q̇_rot); an engine that
keeps its angular velocity in e converts with ω_s = Rᵀ ω_e (and ω̇_s = Rᵀ ω̇_e, since ω_e × ω_e = 0).
"""

from __future__ import annotations

import mujoco
import numpy as np
import scipy.optimize

from ..errors import InfeasibleError
from ..model import geometry
from ..model.coordinates import (
    PaperState,
    paper_acceleration,
    paper_jacobian,
    paper_state,
    qpos_from_q,
    qvel_from_qd,
)
from ..model.rotations import euler312_to_matrix
from ..model.tendons import spring_tensions


class CabinTendons:
    """The Design's tendon attachment points: body points s_n (cabin frame) and base points b_n
    (e)."""

    def __init__(self, design):
        base, cabin = geometry.base_nodes(design), geometry.cabin_nodes(design)
        self.body_points = np.array(
            [cabin[a] if a in cabin else cabin[b] for a, b in (t.nodes for t in geometry.TENDONS)]
        )
        self.base_points = np.array(
            [base[a] if a in base else base[b] for a, b in (t.nodes for t in geometry.TENDONS)]
        )
        self.bar_body = np.array(
            [[cabin[a], cabin[b]] for a, b in geometry.BARS[3:]]
        )  # (3, 2, 3) in s
        self.bar_base = np.array(
            [[base[a], base[b]] for a, b in geometry.BARS[:3]]
        )  # (3, 2, 3) in e

    def geometry(self, rot, pos):
        """(R s_n (12, 3), r_n (12, 3), l_n (12,)) for the cabin at rotation ``rot``, position
        ``pos``."""
        lever = self.body_points @ rot.T
        r = pos + lever - self.base_points
        return lever, r, np.sqrt(np.einsum("ij,ij->i", r, r))

    def wrench(self, rot, pos, rest, rates):
        """(F (3,), τ (3,), tensions (12,)): net tendon force and torque about the mass centre,
        in e."""
        lever, r, lengths = self.geometry(rot, pos)
        tensions = spring_tensions(lengths, rest, rates * rest)
        f = -(tensions / lengths)[:, None] * r
        return f.sum(axis=0), np.cross(lever, f).sum(axis=0), tensions

    def jacobian(self, state: PaperState, rot, pos) -> np.ndarray:
        """A = ∂l/∂q (6, 12) by the Design geometry: ∂l_n/∂v = u_n, ∂l_n/∂ω_s = s_n × Rᵀu_n
        (δx_n = R(δθ × s_n) for a rotation δθ in s), mapped to q by the one conversion."""
        _, r, lengths = self.geometry(rot, pos)
        u = r / lengths[:, None]
        return paper_jacobian(np.hstack([u, np.cross(self.body_points, u @ rot)]), state)

    def bars(self, rot, pos) -> np.ndarray:
        """Bar end points (6, 2, 3) in e: base bars A_i1B_i1, then cabin bars A_i2B_i2."""
        return np.concatenate([self.bar_base, pos + self.bar_body @ rot.T], axis=0)

    @staticmethod
    def elastic_energy(lengths, rest, rates) -> float:
        """½ Σ_taut (k/l_r)(l − l_r)² (J)."""
        stretch = np.maximum(np.asarray(lengths) - rest, 0.0)
        return float(0.5 * np.sum(rates * stretch * stretch))


# ------------------------------------------------------------------------------- conversions
# The paper's coordinates ↔ a free rigid body go through tensegrity_mj.model.coordinates (the one
# conversion), whose velocity convention is MuJoCo's: [v in e, ω in s].
def pose_from_q(q) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of the paper's q = [ψ φ θ X Y Z]."""
    return euler312_to_matrix(q[0], q[1], q[2]), np.array(q[3:6], dtype=float)


def matrix_of_quat(quat_wxyz) -> np.ndarray:
    """R (3, 3) of a quaternion [w, x, y, z], normalised first (a float32 engine's quaternion is
    unit only to ~1e-7)."""
    quat = np.asarray(quat_wxyz, dtype=float)
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, quat / np.linalg.norm(quat))
    return rot.reshape(3, 3)


def quat_from_q(q) -> np.ndarray:
    """Unit quaternion [w, x, y, z] of q's rotation."""
    return qpos_from_q(q)[3:]


def velocities(q, qd) -> tuple[np.ndarray, np.ndarray]:
    """(v_e, ω_s): mass-centre velocity in e and body angular velocity ω_s = Ω q̇_rot."""
    qvel = qvel_from_qd(q, qd)
    return qvel[:3], qvel[3:]


def state_of(position, quat_wxyz, velocity, omega_body, psi_ref: float) -> PaperState:
    """The paper's state of a rigid-body state (position and velocity in e, ω in s), ψ near
    ``psi_ref``."""
    return paper_state(
        np.concatenate([position, quat_wxyz]), np.concatenate([velocity, omega_body]), psi_ref
    )


def acceleration_of(state: PaperState, acceleration, omega_dot_body) -> np.ndarray:
    """q̈ from the mass-centre acceleration in e and ω̇ in s (q̈_rot = Ω⁻¹(ω̇ − Ω̇ q̇_rot))."""
    return paper_acceleration(np.concatenate([acceleration, omega_dot_body]), state)


# ------------------------------------------------------------------------------- statics
def solve_equilibrium(
    residual, q_start, *, fd_step: float = 1e-6, tol: float, max_evaluations: int = 200
) -> np.ndarray:
    """The zero of ``residual(q)`` (a 6-vector of generalized forces or accelerations) near
    ``q_start``.

    ``scipy.optimize.root`` with MINPACK's hybrj (Powell's hybrid method: Newton steps in a
    trust region, Broyden updates between Jacobians) and a central-difference Jacobian in the
    paper's coordinates (step ``fd_step``: truncation h²·f‴ against rounding ε·|f|/h). Its step
    tolerance is ε, so it iterates until no step improves the residual (the engine's rounding
    floor): the result is the engine's own zero, not the start's. Raises InfeasibleError when
    the residual ends above ``tol``.
    """

    def jacobian(q):
        jac = np.empty((6, 6))
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = fd_step
            jac[:, j] = (residual(q + dq) - residual(q - dq)) / (2 * fd_step)
        return jac

    sol = scipy.optimize.root(
        residual,
        np.array(q_start, dtype=float),
        jac=jacobian,
        method="hybr",
        options={"xtol": np.finfo(float).eps, "maxfev": max_evaluations},
    )
    q = np.asarray(sol.x, dtype=float)
    best = float(np.abs(residual(q)).max())
    if not best <= tol:
        raise InfeasibleError(
            f"no equilibrium found on the engine: residual {best:.3g} > {tol:.3g}"
        )
    return q
