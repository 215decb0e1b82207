"""3-1-2 Euler angles (the paper's ψ, φ, θ), rotation matrices and MuJoCo quaternions.

R = R3(ψ) R1(φ) R2(θ) maps cabin-frame (s) coordinates to inertial (e) ones. The body
angular velocity is ω = Ω(φ, θ) [ψ̇, φ̇, θ̇] with the paper's Ω (eq 3). MuJoCo quaternions
are [w, x, y, z].
"""

from __future__ import annotations

import numpy as np


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def euler312_to_matrix(psi: float, phi: float, theta: float) -> np.ndarray:
    """R = R3(ψ) R1(φ) R2(θ)."""
    return rot_z(psi) @ rot_x(phi) @ rot_y(theta)


def _qmul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = p
    w2, x2, y2, z2 = q
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


def euler312_to_quat(psi: float, phi: float, theta: float) -> np.ndarray:
    """Unit quaternion [w, x, y, z] of R3(ψ) R1(φ) R2(θ)."""
    qz = np.array([np.cos(psi / 2), 0.0, 0.0, np.sin(psi / 2)])
    qx = np.array([np.cos(phi / 2), np.sin(phi / 2), 0.0, 0.0])
    qy = np.array([np.cos(theta / 2), 0.0, np.sin(theta / 2), 0.0])
    return _qmul(_qmul(qz, qx), qy)


def omega_matrix(phi, theta) -> np.ndarray:
    """The paper's Ω (eq 3): body angular velocity ω = Ω [ψ̇, φ̇, θ̇]; stacks give (..., 3, 3)."""
    return omega_from_trig(np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta))


def omega_from_trig(cp, sp, ct, st) -> np.ndarray:
    """Ω from cos φ, sin φ, cos θ, sin θ (scalars or stacks)."""
    cp, sp, ct, st = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (cp, sp, ct, st)))
    zero, one = np.zeros_like(cp), np.ones_like(cp)
    return np.stack([np.stack([-cp * st, ct, zero], -1), np.stack([sp, zero, one], -1),
                     np.stack([cp * ct, st, zero], -1)], -2)
