"""Leg forces that move the cabin, and the limits of the legs (stroke, speed, force, joints).

**Cabin.** Newton–Euler about the mass centre, in e: the legs must apply

    f = M_t (Ẍ + g e3),    n = R (J ω̇ + ω × J ω),

with ω = Ω q̇_rot and ω̇ = Ω q̈_rot + Ω̇ q̇_rot in the body frame (``docs/conventions.md``).

**Legs** (quasi-static: their weight, not their inertia). Leg i pushes the cabin with
F_i = τ_i u_i + G_i. The universal and spherical joints carry no moment across the leg, so
the moments about the base joint of the leg's weight and of −F_i balance:

    G_i = −(g S_i / L_i) (e3 − (e3·u_i) u_i),   S_i = m_h h/2 + m_r (L_i − r/2)

(S_i the first moment of housing and rod about the base joint, :class:`.LegBuild`). The
axial forces τ solve the 6×6 system Σ τ_i [u_i; r_i × u_i] = [f; n] − Σ [G_i; r_i × G_i]
with r_i = R p_i, and the actuator, which pushes the rod out of the housing, also carries the
rod's weight along the leg: f_i = τ_i + m_r g (e3·u_i).

**Limits** (:func:`leg_limits`), sized so that the scaled platform can do what the datasheet
says, and no more:

* stroke: [L_min, L_max] (:mod:`.geometry`);
* speed: the largest |L̇_i| that any one datasheet velocity (0.5 m/s along X, Y or Z,
  40 °/s about ψ, φ or θ) asks at home;
* force: the largest |f_i| over home and the datasheet's twelve single-axis excursion ends
  (translations scaled by σ), each at rest and with ±0.6 g along each of e1, e2, e3;
* joints: the universal and spherical limits of :mod:`.geometry`; clearance: one leg diameter.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..errors import InfeasibleError
from ..model.rotations import omega_matrix
from . import datasheet as ds
from .geometry import StewartGeometry

#: datasheet axes in the paper's coordinates at home (ψ = 0: surge ∥ e1, sway ∥ e2)
DATASHEET_AXES = {"yaw": 0, "roll": 1, "pitch": 2, "surge": 3, "sway": 4, "heave": 5}
#: above this 1-norm condition number of the legs' wrench matrix the pose is called singular
SINGULAR_COND = 1e8


def omega_dot_terms(q, qd) -> np.ndarray:
    """Ω̇ q̇_rot (..., 3), so that ω̇ = Ω q̈_rot + Ω̇ q̇_rot."""
    q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    cp, sp, ct, st = np.cos(q[..., 1]), np.sin(q[..., 1]), np.cos(q[..., 2]), np.sin(q[..., 2])
    psid, phid, thetad = qd[..., 0], qd[..., 1], qd[..., 2]
    return np.stack(
        [
            (sp * st * phid - cp * ct * thetad) * psid - st * thetad * phid,
            cp * phid * psid,
            (-sp * ct * phid - cp * st * thetad) * psid + ct * thetad * phid,
        ],
        axis=-1,
    )


def cabin_wrench(geometry: StewartGeometry, q, qd, qdd) -> tuple[np.ndarray, np.ndarray]:
    """(f, n) (..., 3) each, in e: the force and the moment about the mass centre that the legs
    must apply for the cabin to move with q, q̇, q̈ (gravity included)."""
    d = geometry.design
    q, qd, qdd = (np.asarray(x, dtype=float) for x in (q, qd, qdd))
    om = omega_matrix(q[..., 1], q[..., 2])
    w = (om @ qd[..., :3, None])[..., 0]
    wdot = (om @ qdd[..., :3, None])[..., 0] + omega_dot_terms(q, qd)
    inertia = np.asarray(d.inertia, dtype=float)
    n_body = inertia * wdot + np.cross(w, inertia * w)
    force = d.mass * qdd[..., 3:]
    force[..., 2] += d.mass * d.gravity
    return force, (geometry.rotations(q) @ n_body[..., None])[..., 0]


def leg_forces(geometry: StewartGeometry, q, force, moment) -> np.ndarray:
    """Actuator forces f (..., 6), N, positive extending, that apply ``force`` and ``moment``
    (e, about the mass centre) to the cabin at pose(s) q with the legs at rest (module docstring).

    Raises :class:`~tensegrity_mj.errors.InfeasibleError` at a singular pose.
    """
    g = geometry.design.gravity
    s = geometry.legs_at(q)
    length, u, arm = s.length, s.unit, s.arm  # arm: r_i = R p_i
    e3 = np.array([0.0, 0.0, 1.0])
    uz = u[..., 2]
    weight = -(g * geometry.legs.first_moment(length) / length)[..., None] * (
        e3 - uz[..., None] * u
    )
    wrench = np.concatenate(
        [np.swapaxes(u, -1, -2), np.swapaxes(np.cross(arm, u), -1, -2)], axis=-2
    )
    rhs = np.concatenate(
        [force - weight.sum(axis=-2), moment - np.cross(arm, weight).sum(axis=-2)], axis=-1
    )
    cond = np.linalg.cond(wrench, 1)
    if np.any(~np.isfinite(cond) | (cond > SINGULAR_COND)):
        raise InfeasibleError(
            f"the legs cannot hold the cabin at this pose: their wrench matrix is singular "
            f"(1-norm condition number {np.max(cond):.3g})"
        )
    tau = np.linalg.solve(wrench, rhs[..., None])[..., 0]
    return tau + geometry.legs.rod_mass * g * uz


def inverse_dynamics(geometry: StewartGeometry, q, qd, qdd) -> np.ndarray:
    """Leg forces (..., 6) for the cabin's motion q, q̇, q̈: :func:`cabin_wrench`, then
    :func:`leg_forces`."""
    return leg_forces(geometry, q, *cabin_wrench(geometry, q, qd, qdd))


@dataclasses.dataclass(frozen=True)
class LegLimits:
    """What a leg and its joints can do (SI: m, m/s, N, rad)."""

    length_min: float
    length_max: float
    speed: float  #: largest |L̇|
    force: float  #: largest |f|
    universal: float  #: largest hinge angle of a universal joint
    spherical: float  #: largest tilt in a spherical joint
    clearance: float  #: least distance between leg axes

    def as_dict(self) -> dict:
        return {
            "leg_length_min": self.length_min,
            "leg_length_max": self.length_max,
            "leg_speed_max": self.speed,
            "leg_force_max": self.force,
            "universal_limit_deg": math.degrees(self.universal),
            "spherical_limit_deg": math.degrees(self.spherical),
            "leg_clearance": self.clearance,
        }


def datasheet_poses(geometry: StewartGeometry) -> np.ndarray:
    """Home and the datasheet's twelve single-axis excursion ends (13, 6), translations × σ."""
    poses = [geometry.home]
    for axis, (lo, hi) in ds.EXCURSIONS.items():
        k = DATASHEET_AXES[axis]
        for v in (lo, hi):
            p = geometry.home.copy()
            p[k] += v * (geometry.scale if k >= 3 else 1.0)
            poses.append(p)
    return np.array(poses)


def speed_limit(geometry: StewartGeometry) -> float:
    """The largest leg speed a single-axis datasheet velocity asks at home (m/s)."""
    rates = np.diag([ds.ANGULAR_VELOCITY] * 3 + [ds.LINEAR_VELOCITY] * 3)  # one row per axis
    return float(np.abs(geometry.leg_rates(np.broadcast_to(geometry.home, (6, 6)), rates)).max())


def force_limit(geometry: StewartGeometry) -> float:
    """The largest leg force over the datasheet's excursions and ±0.6 g accelerations (N)."""
    poses = datasheet_poses(geometry)
    accel = ds.ACCELERATION_G * ds.STANDARD_GRAVITY
    cases = np.vstack([np.zeros(3), accel * np.eye(3), -accel * np.eye(3)])  # Ẍ of each case
    q = np.repeat(poses, len(cases), axis=0)
    qdd = np.zeros_like(q)
    qdd[:, 3:] = np.tile(cases, (len(poses), 1))
    return float(np.abs(inverse_dynamics(geometry, q, np.zeros_like(q), qdd)).max())


def leg_limits(geometry: StewartGeometry) -> LegLimits:
    """The limits of :class:`LegLimits` for ``geometry`` (module docstring)."""
    return LegLimits(
        geometry.leg_length_min,
        geometry.leg_length_max,
        speed_limit(geometry),
        force_limit(geometry),
        geometry.universal_limit,
        geometry.spherical_limit,
        geometry.clearance,
    )
