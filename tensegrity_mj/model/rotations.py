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


def matrix_to_euler312(r: np.ndarray, psi_ref: float | None = None) -> tuple[float, float, float]:
    """Inverse of :func:`euler312_to_matrix` for |φ| < 90°.

    R[2,1] = sin φ, R[0,1] = −sin ψ cos φ, R[1,1] = cos ψ cos φ, R[2,0] = −cos φ sin θ,
    R[2,2] = cos φ cos θ. ψ is returned in [0, 2π), or unwrapped to the branch nearest
    ``psi_ref`` when given (the paper's ψ sits near 300°).
    """
    phi = float(np.arcsin(np.clip(r[2, 1], -1.0, 1.0)))
    psi = float(np.arctan2(-r[0, 1], r[1, 1]))
    theta = float(np.arctan2(-r[2, 0], r[2, 2]))
    if psi_ref is None:
        psi %= 2 * np.pi
    else:
        psi += 2 * np.pi * np.round((psi_ref - psi) / (2 * np.pi))
    return psi, phi, theta


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    w, x, y, z = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def omega_matrix(phi: float, theta: float) -> np.ndarray:
    """The paper's Ω (eq 3): body angular velocity ω = Ω [ψ̇, φ̇, θ̇]."""
    cp, sp, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
    return np.array([[-cp * st, ct, 0.0], [sp, 0.0, 1.0], [cp * ct, st, 0.0]])
