"""The cabin as the project computes it for engines without pull-only springs (Drake, PyBullet).

Those engines integrate a free rigid body with their own dynamics; the 12 tendon forces are
evaluated here, from the engine's pose of the cabin and the Design's geometry
(:mod:`tensegrity_mj.model.geometry`), and handed to the engine as one wrench:

    x_n = p + R s_n                       cabin node of tendon n in e (s_n in the cabin frame)
    r_n = x_n − b_n,  l_n = ‖r_n‖,  u_n = r_n / l_n     b_n its base node in e
    T_n = (k/l_r)_n (l_n − l_r,n)  if l_n > l_r,n, else 0     (pull-only, dead band below l_r)
    f_n = −T_n u_n on the cabin node;  F = Σ f_n,  τ = Σ (R s_n) × f_n  (about the mass centre, in e)

Conversions between the paper's coordinates q = [ψ φ θ X Y Z] and a rigid-body state:
R = R3(ψ) R1(φ) R2(θ), body angular velocity ω_b = Ω q̇_rot (the paper's Ω, det Ω = cos φ),
world angular velocity ω_W = R ω_b; q̈_rot = Ω⁻¹ (ω̇_b − Ω̇ q̇_rot), with ω̇_b = Rᵀ ω̇_W.
"""

from __future__ import annotations

import math

import numpy as np

from ..control import solve_vector, spring_tensions
from ..errors import InfeasibleError
from ..model import geometry
from ..model.prestress import PSI0
from ..model.rotations import euler312_to_matrix, euler312_to_quat, matrix_to_euler312, omega_matrix


class CabinTendons:
    """The Design's tendon attachment points: body points s_n (cabin frame) and base points b_n (e)."""

    def __init__(self, design):
        base, cabin = geometry.base_nodes(design), geometry.cabin_nodes(design)
        self.body_points = np.array([cabin[a] if a in cabin else cabin[b] for a, b in (t.nodes for t in geometry.TENDONS)])
        self.base_points = np.array([base[a] if a in base else base[b] for a, b in (t.nodes for t in geometry.TENDONS)])
        self.bar_body = np.array([[cabin[a], cabin[b]] for a, b in geometry.BARS[3:]])  # (3, 2, 3) in s
        self.bar_base = np.array([[base[a], base[b]] for a, b in geometry.BARS[:3]])  # (3, 2, 3) in e

    def geometry(self, rot, pos):
        """(R s_n (12, 3), r_n (12, 3), l_n (12,)) for the cabin at rotation ``rot``, position ``pos``."""
        lever = self.body_points @ rot.T
        r = pos + lever - self.base_points
        return lever, r, np.sqrt(np.einsum("ij,ij->i", r, r))

    def wrench(self, rot, pos, rest, rates):
        """(F (3,), τ (3,), tensions (12,)): net tendon force and torque about the mass centre, in e."""
        lever, r, lengths = self.geometry(rot, pos)
        tensions = spring_tensions(lengths, rest, rates * rest)
        f = -(tensions / lengths)[:, None] * r
        return f.sum(axis=0), np.cross(lever, f).sum(axis=0), tensions

    def jacobian(self, q, rot, pos) -> np.ndarray:
        """A = ∂l/∂q (6, 12) by the Design geometry: A_rot,n = Ωᵀ (s_n × Rᵀ u_n), A_trans,n = u_n.

        (δx_n = R(δθ_b × s_n) for a body-frame rotation δθ_b = Ω δq_rot.)
        """
        _, r, lengths = self.geometry(rot, pos)
        u = r / lengths[:, None]
        lever_b = np.cross(self.body_points, u @ rot)  # s_n × Rᵀu_n, row n
        a = np.empty((6, 12))
        a[:3] = omega_matrix(q[1], q[2]).T @ lever_b.T
        a[3:] = u.T
        return a

    def bars(self, rot, pos) -> np.ndarray:
        """Bar end points (6, 2, 3) in e: base bars A_i1B_i1, then cabin bars A_i2B_i2."""
        return np.concatenate([self.bar_base, pos + self.bar_body @ rot.T], axis=0)

    @staticmethod
    def elastic_energy(lengths, rest, rates) -> float:
        """½ Σ_taut (k/l_r)(l − l_r)² (J)."""
        stretch = np.maximum(np.asarray(lengths) - rest, 0.0)
        return float(0.5 * np.sum(rates * stretch * stretch))


# ------------------------------------------------------------------------------- conversions
def pose_from_q(q) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of the paper's q = [ψ φ θ X Y Z]."""
    return euler312_to_matrix(q[0], q[1], q[2]), np.array(q[3:6], dtype=float)


def quat_from_q(q) -> np.ndarray:
    """Unit quaternion [w, x, y, z] of q's rotation."""
    return euler312_to_quat(q[0], q[1], q[2])


def q_from_pose(rot, pos, psi_ref: float = PSI0) -> np.ndarray:
    """q = [ψ φ θ X Y Z] of a pose, ψ on the branch nearest ``psi_ref``."""
    psi, phi, theta = matrix_to_euler312(rot, psi_ref=psi_ref)
    return np.array([psi, phi, theta, *np.asarray(pos, dtype=float)])


def body_rate(q, qd) -> np.ndarray:
    """ω_b = Ω q̇_rot (rad/s, cabin frame)."""
    return omega_matrix(q[1], q[2]) @ np.asarray(qd[:3], dtype=float)


def qd_from_rates(q, omega_body, velocity) -> np.ndarray:
    """q̇ = [Ω⁻¹ ω_b, v] from the body angular velocity and the mass-centre velocity in e."""
    out = np.empty(6)
    out[:3] = solve_vector(omega_matrix(q[1], q[2]), np.asarray(omega_body, dtype=float))
    out[3:] = velocity
    return out


def qdd_from_rates(q, qd, omega_dot_body, acceleration) -> np.ndarray:
    """q̈ = [Ω⁻¹(ω̇_b − Ω̇ q̇_rot), a] (the time derivative of ω_b = Ω q̇_rot solved for q̈_rot)."""
    phi, theta = q[1], q[2]
    cp, sp, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
    phid, thetad = qd[1], qd[2]
    om_dot = np.array([[sp * st * phid - cp * ct * thetad, -st * thetad, 0.0], [cp * phid, 0.0, 0.0],
                       [-sp * ct * phid - cp * st * thetad, ct * thetad, 0.0]])
    out = np.empty(6)
    out[:3] = solve_vector(omega_matrix(phi, theta), np.asarray(omega_dot_body) - om_dot @ np.asarray(qd[:3]))
    out[3:] = acceleration
    return out


# ------------------------------------------------------------------------------- statics
def newton_equilibrium(residual, q_start, *, fd_step: float = 1e-6, tol: float, max_iter: int = 30) -> np.ndarray:
    """The zero of ``residual(q)`` (a 6-vector of generalized forces or accelerations) near ``q_start``.

    Newton's method with a central-difference Jacobian in the paper's coordinates (step
    ``fd_step``: truncation h²·f‴ against rounding ε·|f|/h), iterated until the residual no
    longer halves (the engine's rounding floor), so the result is the engine's own zero, not
    the start's. Raises InfeasibleError when the residual ends above ``tol``.
    """
    q = np.array(q_start, dtype=float)
    r = residual(q)
    best = float(np.abs(r).max())
    for _ in range(max_iter):
        jac = np.empty((6, 6))
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = fd_step
            jac[:, j] = (residual(q + dq) - residual(q - dq)) / (2 * fd_step)
        q_new = q - np.linalg.solve(jac, r)
        r_new = residual(q_new)
        size = float(np.abs(r_new).max())
        if not size < best:
            break
        q, r, previous, best = q_new, r_new, best, size
        if best > 0.5 * previous:
            break
    if not best <= tol:
        raise InfeasibleError(f"no equilibrium found on the engine: residual {best:.3g} > {tol:.3g}")
    return q
