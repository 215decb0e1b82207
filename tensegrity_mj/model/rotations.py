"""3-1-2 Euler angles (the paper's ψ, φ, θ), rotation matrices and MuJoCo quaternions.

R = R3(ψ) R1(φ) R2(θ) maps cabin-frame (s) coordinates to inertial (e) ones (active,
intrinsic z-x'-y''; in SciPy's notation ``Rotation.from_euler("ZXY", [ψ, φ, θ])``). The body
angular velocity is ω = Ω(φ, θ) [ψ̇, φ̇, θ̇] with the paper's Ω (eq 3). MuJoCo quaternions
are [w, x, y, z].

Every function takes scalars or stacks: angles of any common (broadcast) shape ``S`` give
matrices ``S + (3, 3)`` and quaternions ``S + (4,)``. This is the one implementation of
these maps in the package (the analytic model keeps its own, for independence); the
compiled kernels mirror :func:`omega_from_trig` and ``tests/test_coordinates.py`` checks
all of them against SciPy and MuJoCo's ``mju_*``.
"""

from __future__ import annotations

import numpy as np


def _elementary(a, i: int, j: int) -> np.ndarray:
    """Rotations by ``a`` (any shape S) in the (i, j) plane, (S + (3, 3)): R[i,i] = R[j,j] = c,
    R[i,j] = −s, R[j,i] = s, the third diagonal entry 1."""
    a = np.asarray(a, dtype=float)
    c, s = np.cos(a), np.sin(a)
    out = np.zeros(a.shape + (3, 3))
    axis = 3 - i - j
    out[..., axis, axis] = 1.0
    out[..., i, i], out[..., i, j], out[..., j, i], out[..., j, j] = c, -s, s, c
    return out


def rot_x(a) -> np.ndarray:
    """R1(a): rotation by ``a`` about e1."""
    return _elementary(a, 1, 2)


def rot_y(a) -> np.ndarray:
    """R2(a): rotation by ``a`` about e2."""
    return _elementary(a, 2, 0)


def rot_z(a) -> np.ndarray:
    """R3(a): rotation by ``a`` about e3."""
    return _elementary(a, 0, 1)


def euler312_to_matrix(psi, phi, theta) -> np.ndarray:
    """R = R3(ψ) R1(φ) R2(θ) (S + (3, 3) for angles broadcasting to S)."""
    psi, phi, theta = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (psi, phi, theta)))
    return rot_z(psi) @ rot_x(phi) @ rot_y(theta)


def quat_multiply(p, q) -> np.ndarray:
    """Hamilton product p ⊗ q of quaternions [w, x, y, z] (stacks on leading axes)."""
    w1, x1, y1, z1 = np.moveaxis(np.asarray(p, dtype=float), -1, 0)
    w2, x2, y2, z2 = np.moveaxis(np.asarray(q, dtype=float), -1, 0)
    return np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        -1,
    )


def _axis_quat(a, axis: int) -> np.ndarray:
    """[cos a/2, sin a/2 e_axis] (S + (4,))."""
    a = np.asarray(a, dtype=float)
    out = np.zeros(a.shape + (4,))
    out[..., 0], out[..., 1 + axis] = np.cos(a / 2), np.sin(a / 2)
    return out


def euler312_to_quat(psi, phi, theta) -> np.ndarray:
    """Unit quaternion [w, x, y, z] of R3(ψ) R1(φ) R2(θ) (S + (4,))."""
    psi, phi, theta = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (psi, phi, theta)))
    yaw_roll = quat_multiply(_axis_quat(psi, 2), _axis_quat(phi, 0))
    return quat_multiply(yaw_roll, _axis_quat(theta, 1))


def euler312_from_quat(quat) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ψ, φ, θ) of quaternions [w, x, y, z] (..., 4), normalized first; φ ∈ [−90°, 90°],
    ψ, θ ∈ (−180°, 180°]. From R[2,1] = sin φ, R[0,1] = −sin ψ cos φ, R[1,1] = cos ψ cos φ,
    R[2,0] = −cos φ sin θ, R[2,2] = cos φ cos θ."""
    quat = np.asarray(quat, dtype=float)
    w, x, y, z = np.moveaxis(quat / np.sqrt(np.sum(quat * quat, axis=-1, keepdims=True)), -1, 0)
    phi = np.arcsin(np.clip(2 * (y * z + x * w), -1.0, 1.0))
    psi = np.arctan2(-(2 * (x * y - z * w)), 1 - 2 * (x * x + z * z))
    theta = np.arctan2(-(2 * (x * z - y * w)), 1 - 2 * (x * x + y * y))
    return psi, phi, theta


def omega_matrix(phi, theta) -> np.ndarray:
    """The paper's Ω (eq 3): body angular velocity ω = Ω [ψ̇, φ̇, θ̇]; stacks give (..., 3, 3)."""
    return omega_from_trig(np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta))


def omega_from_trig(cp, sp, ct, st) -> np.ndarray:
    """Ω from cos φ, sin φ, cos θ, sin θ (scalars or stacks)::

    Ω = [[−cφ sθ, cθ, 0],
         [  sφ,    0, 1],
         [ cφ cθ, sθ, 0]]
    """
    cp, sp, ct, st = np.broadcast_arrays(*(np.asarray(x, dtype=float) for x in (cp, sp, ct, st)))
    zero, one = np.zeros_like(cp), np.ones_like(cp)
    return np.stack(
        [
            np.stack([-cp * st, ct, zero], -1),
            np.stack([sp, zero, one], -1),
            np.stack([cp * ct, st, zero], -1),
        ],
        -2,
    )


def omega_rate_matrix(phi, theta, phi_dot, theta_dot) -> np.ndarray:
    """Ω̇ = ∂Ω/∂φ φ̇ + ∂Ω/∂θ θ̇ (..., 3, 3), so that ω̇ = Ω q̈_rot + Ω̇ q̇_rot (its last column is 0)."""
    phi, theta, phid, thetad = np.broadcast_arrays(
        *(np.asarray(x, dtype=float) for x in (phi, theta, phi_dot, theta_dot))
    )
    cp, sp, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
    z = np.zeros_like(cp)
    return np.stack(
        [
            np.stack([sp * st * phid - cp * ct * thetad, -st * thetad, z], -1),
            np.stack([cp * phid, z, z], -1),
            np.stack([-sp * ct * phid - cp * st * thetad, ct * thetad, z], -1),
        ],
        -2,
    )
