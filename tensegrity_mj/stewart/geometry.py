"""Geometry of a 6-UPS Stewart platform with the footprint of a tensegrity design.

Frames and coordinates are the tensegrity's (``docs/conventions.md``): the inertial frame e
has its origin at the centre of the design's base triangle, e3 up; the cabin frame s has its
origin at the cabin's mass centre; q = [ψ φ θ X Y Z] with R = R3(ψ) R1(φ) R2(θ) mapping s to e
and X, Y, Z the mass centre in e.

**Footprint and proportions.** The base joints lie on the circumcircle of the design's base
triangle, radius R_b = b/√3 (b = ``Design.base_side``). Everything else is the Moog 6DOF2000E
class (:mod:`.datasheet`) scaled by σ = R_b / 0.787 m: the platform joint circle, the joint
spacing, the settled height and the stroke. A joint pair of half-spacing d on a circle of
radius r sits at the azimuths c ± asin(d/r) (a chord of 2d). Base pairs are centred at
c = 60°, 180°, 300° in e, platform pairs at 0°, 120°, 240° in s, so a platform pair points
forward (+s1): the layout is mirror-symmetric about s1 and, as the datasheet's surge
(+0.259 / −0.241 m), reaches farther forward than back. Leg i joins base joint i to the
nearest platform joint of the neighbouring pair (legs 1, 2 leave the pair at 60°, …).

**Joints.** The platform joints lie in the plane of the cabin's mass centre (as the tendon
nodes B_i2 of the tensegrity's cabin do), so the mass, inertia and pilot's head of the design
sit in the same place relative to the cabin's attachments. Settled (legs fully retracted) the
joint planes are σ·0.478 m apart, which fixes the shortest leg L_min; L_max = L_min + σ·0.34 m.
The neutral pose ``home`` is level, ψ = 0 (s1 = e1, the pilot facing e1), X = Y = 0, at the
height where every leg is at mid-stroke.

**Leg kinematics.** With p_i the platform joint in s and a_i the base joint in e,
l_i = X + R p_i − a_i, L_i = ‖l_i‖, u_i = l_i/L_i, and

    L̇_i = u_i · v + (p_i × Rᵀu_i) · ω,   ω = Ω(φ, θ) q̇_rot (body frame),

so the leg Jacobian A = ∂L/∂q (6×6, column i for leg i, as the tendons' A in the tensegrity)
has A_rot = Ωᵀ (p_i × Rᵀu_i) and A_trans = u_i.

**Joint angles.** The universal joint at a_i is two hinges: the first about x_i = e3 × u_i⁰/‖·‖
(u_i⁰ the leg's direction at home), the second about the once-turned y_i = u_i⁰ × x_i; with
F_i = [x_i y_i u_i⁰] the leg's axis is F_i Rx(α) Ry(β) e3, so β = asin(u'_x), α = atan2(−u'_y,
u'_z) for u' = F_iᵀ u_i. The spherical joint's angle is that between the leg's axis seen from
the cabin, Rᵀu_i, and its direction at home.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from functools import cached_property

import numpy as np

from ..model.design import Design
from ..model.geometry import segment_distances
from ..model.rotations import omega_matrix
from . import datasheet as ds

BASE_PAIR_AZIMUTHS = np.radians([60.0, 180.0, 300.0])  #: centres of the base joint pairs in e
PLATFORM_PAIR_AZIMUTHS = np.radians(
    [0.0, 120.0, 240.0]
)  #: centres of the platform joint pairs in s
#: each hinge of a universal joint turns at most this far from its position at home (rad);
#: cardan joints reach 45°; 40° keeps a margin. It does not bind on any single axis here.
UNIVERSAL_LIMIT = math.radians(40.0)
#: the spherical joint's cone: the leg tilts at most this far from its direction at home (rad),
#: what precision spherical joints of motion bases allow
SPHERICAL_LIMIT = math.radians(30.0)
#: the legs are tubes of aluminium (density kg/m³) with this wall (m) and the design's bar
#: radius: the same strut as the tensegrity's bars. The electric drive's own mass is not
#: modelled (it would add to the housing).
ALUMINIUM_DENSITY = 2700.0
LEG_WALL = 0.005
LEG_PAIRS = tuple(itertools.combinations(range(6), 2))  #: the 15 pairs of legs, for clearance


def _pair_joints(radius: float, half_spacing: float, centres) -> np.ndarray:
    """Six joints (6, 3), in z = 0: for each centre c, at c − γ then c + γ with γ = asin(d/r)."""
    gamma = math.asin(half_spacing / radius)
    az = np.array([[c - gamma, c + gamma] for c in centres]).ravel()
    return np.column_stack([radius * np.cos(az), radius * np.sin(az), np.zeros(6)])


def _leg_order(base: np.ndarray, platform: np.ndarray) -> np.ndarray:
    """Platform joint of each base joint: the nearest in azimuth that belongs to another pair."""
    az_b = np.arctan2(base[:, 1], base[:, 0])
    az_p = np.arctan2(platform[:, 1], platform[:, 0])
    gap = np.abs(np.angle(np.exp(1j * (az_b[:, None] - az_p[None, :]))))
    order = np.argmin(gap, axis=1)
    if sorted(order.tolist()) != list(
        range(6)
    ):  # pragma: no cover (the fixed layout pairs one to one)
        raise AssertionError("the joint layout does not pair base and platform joints one to one")
    return order


@dataclasses.dataclass(frozen=True)
class LegBuild:
    """The two bodies of a leg: the housing (from the base joint up) and the rod (from the
    platform joint down), tubes of the leg's radius; lengths m, masses kg, inertias kg m².

    Each is L_min − 2r long: fully retracted, the rod's end is one leg diameter short of the
    base joint, and the housing's one short of the platform joint; fully extended they still
    overlap by 2(L_min − 2r) − L_max.
    """

    radius: float
    housing_length: float
    rod_length: float
    housing_mass: float
    rod_mass: float
    housing_inertia: tuple  #: (transverse, transverse, axial) about its own mass centre
    rod_inertia: tuple

    @classmethod
    def of(cls, radius: float, leg_length_min: float) -> LegBuild:
        length = leg_length_min - 2.0 * radius
        inner = radius - LEG_WALL
        line_density = ALUMINIUM_DENSITY * math.pi * (radius**2 - inner**2)  # kg/m
        mass = line_density * length
        axial = 0.5 * mass * (radius**2 + inner**2)
        transverse = mass * (3.0 * (radius**2 + inner**2) + length**2) / 12.0
        inertia = (transverse, transverse, axial)
        return cls(radius, length, length, mass, mass, inertia, inertia)

    @property
    def mass(self) -> float:
        return self.housing_mass + self.rod_mass

    def first_moment(self, leg_length):
        """Σ m_k c_k about the base joint (kg m): housing centre at h/2, rod centre at L − r_l/2."""
        return self.housing_mass * 0.5 * self.housing_length + self.rod_mass * (
            np.asarray(leg_length) - 0.5 * self.rod_length
        )


@dataclasses.dataclass(frozen=True)
class LegState:
    """The legs at poses q (..., 6): what every leg quantity is computed from."""

    q: np.ndarray  #: (..., 6)
    rot: np.ndarray  #: (..., 3, 3) R
    arm: np.ndarray  #: (..., 6, 3) R p_i, from the mass centre to the platform joints, in e
    top: np.ndarray  #: (..., 6, 3) the platform joints X + R p_i, in e
    length: np.ndarray  #: (..., 6) L_i
    unit: np.ndarray  #: (..., 6, 3) u_i


@dataclasses.dataclass(frozen=True)
class StewartGeometry:
    """The hexapod of a design: joints, leg limits, the neutral pose, joint limits, legs.

    Build it with :meth:`of`. Every method takes one pose q (6,) or a stack (..., 6).
    """

    design: Design
    scale: float  #: σ = (b/√3) / 0.787 m
    base_joints: np.ndarray  #: (6, 3) a_i in e, m
    platform_joints: np.ndarray  #: (6, 3) p_i in s (about the cabin's mass centre), m
    leg_length_min: float  #: m (settled)
    leg_length_max: float  #: m
    home: np.ndarray  #: (6,) the neutral pose q (rad, m)
    legs: LegBuild
    universal_limit: float = UNIVERSAL_LIMIT
    spherical_limit: float = SPHERICAL_LIMIT

    @classmethod
    def of(cls, design: Design | None = None) -> StewartGeometry:
        """The Stewart platform of ``design``'s footprint (the paper's design by default)."""
        design = design or Design.paper()
        radius = design.base_side / math.sqrt(3.0)
        scale = radius / ds.BASE_RADIUS
        base = _pair_joints(radius, scale * ds.BASE_HALF_SPACING, BASE_PAIR_AZIMUTHS)
        platform = _pair_joints(
            scale * ds.PLATFORM_RADIUS, scale * ds.PLATFORM_HALF_SPACING, PLATFORM_PAIR_AZIMUTHS
        )
        platform = platform[_leg_order(base, platform)]
        reach = float(
            np.linalg.norm(platform[0, :2] - base[0, :2])
        )  # the same for every leg (symmetry)
        l_min = math.hypot(reach, scale * ds.SETTLED_HEIGHT)
        l_max = l_min + scale * ds.LEG_STROKE
        z_home = math.sqrt((0.5 * (l_min + l_max)) ** 2 - reach**2)
        home = np.array([0.0, 0.0, 0.0, 0.0, 0.0, z_home])
        return cls(
            design, scale, base, platform, l_min, l_max, home, LegBuild.of(design.bar_radius, l_min)
        )

    # -- derived constants ---------------------------------------------------------------
    @property
    def stroke(self) -> float:
        return self.leg_length_max - self.leg_length_min

    @property
    def leg_length_home(self) -> float:
        return 0.5 * (self.leg_length_min + self.leg_length_max)

    @property
    def clearance(self) -> float:
        """Least distance between two leg axes: one leg diameter (m)."""
        return 2.0 * self.legs.radius

    @cached_property
    def home_directions(self) -> np.ndarray:
        """u_i⁰ (6, 3): each leg's unit axis at home, in e (= in s, since R = I at home)."""
        d = self.platform_joints + self.home[3:] - self.base_joints
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    @cached_property
    def base_frames(self) -> np.ndarray:
        """F_i (6, 3, 3): columns x_i (first hinge), y_i (second hinge at zero), u_i⁰, in e."""
        u = self.home_directions
        x = np.cross(np.array([0.0, 0.0, 1.0]), u)
        x /= np.linalg.norm(x, axis=1, keepdims=True)
        y = np.cross(u, x)
        return np.stack([x, y, u], axis=-1)

    # -- kinematics ----------------------------------------------------------------------
    def rotations(self, q) -> np.ndarray:
        """R (..., 3, 3) of poses q (..., 6)."""
        q = np.asarray(q, dtype=float)
        return _rotations(q.reshape(-1, 6)).reshape(q.shape[:-1] + (3, 3))

    def legs_at(self, q) -> LegState:
        """Every leg's terms at poses q (..., 6), computed once (:class:`LegState`)."""
        q = np.asarray(q, dtype=float)
        rot = self.rotations(q)
        arm = np.swapaxes(rot @ self.platform_joints.T, -1, -2)  # R p_i (..., 6, 3)
        top = arm + q[..., None, 3:]
        vec = top - self.base_joints
        length = np.sqrt(np.sum(vec * vec, axis=-1))
        return LegState(q, rot, arm, top, length, vec / length[..., None])

    def platform_points(self, q) -> np.ndarray:
        """X + R p_i (..., 6, 3): the platform joints in e."""
        return self.legs_at(q).top

    def leg_vectors(self, q) -> np.ndarray:
        """l_i = X + R p_i − a_i (..., 6, 3), m."""
        s = self.legs_at(q)
        return s.top - self.base_joints

    def leg_lengths(self, q) -> np.ndarray:
        """L_i (..., 6), m."""
        return self.legs_at(q).length

    def leg_jacobian(self, q, state: LegState | None = None) -> np.ndarray:
        """A = ∂L/∂q (..., 6, 6): row = coordinate of q, column = leg (see the module docstring)."""
        s = state or self.legs_at(q)
        u_body = s.unit @ s.rot  # rows (Rᵀ u_i)ᵀ
        moment = np.cross(self.platform_joints, u_body)  # ∂L_i/∂ω (..., 6, 3)
        om = omega_matrix(s.q[..., 1], s.q[..., 2])  # (..., 3, 3)
        a = np.empty(s.q.shape[:-1] + (6, 6))
        a[..., :3, :] = np.swapaxes(moment @ om, -1, -2)  # Ωᵀ ∂L/∂ω
        a[..., 3:, :] = np.swapaxes(s.unit, -1, -2)
        return a

    def leg_rates(self, q, qd) -> np.ndarray:
        """L̇ = Aᵀ q̇ (..., 6), m/s."""
        qd = np.asarray(qd, dtype=float)
        return (np.swapaxes(self.leg_jacobian(q), -1, -2) @ qd[..., None])[..., 0]

    # -- joints and clearance --------------------------------------------------------------
    def universal_angles(self, q, state: LegState | None = None) -> np.ndarray:
        """The two hinge angles (α, β) of each universal joint (..., 6, 2), rad (zero at home)."""
        s = state or self.legs_at(q)
        local = (s.unit[..., None, :] @ self.base_frames)[..., 0, :]  # F_iᵀ u_i
        beta = np.arcsin(np.clip(local[..., 0], -1.0, 1.0))
        alpha = np.arctan2(-local[..., 1], local[..., 2])
        return np.stack([alpha, beta], axis=-1)

    def spherical_angles(self, q, state: LegState | None = None) -> np.ndarray:
        """Tilt of each leg in its spherical joint (..., 6): angle between Rᵀu_i and u_i⁰, rad."""
        s = state or self.legs_at(q)
        u_body = s.unit @ s.rot
        home = self.home_directions
        cross = np.cross(u_body, home)
        # atan2 of |u × u0| and u·u0 keeps the digits that the arccos of the cosine loses near 0
        return np.arctan2(np.sqrt(np.sum(cross * cross, axis=-1)), np.sum(u_body * home, axis=-1))

    def leg_distances(self, q, state: LegState | None = None) -> np.ndarray:
        """Distance between the axes of each pair of legs (..., 15), m (pairs :data:`LEG_PAIRS`)."""
        s = state or self.legs_at(q)
        lead = s.top.shape[:-2]
        top = s.top.reshape(-1, 6, 3)
        i, j = (np.array(k) for k in zip(*LEG_PAIRS, strict=False))
        n = len(top)
        d = segment_distances(
            np.broadcast_to(self.base_joints[i], (n, 15, 3)).reshape(-1, 3),
            top[:, i].reshape(-1, 3),
            np.broadcast_to(self.base_joints[j], (n, 15, 3)).reshape(-1, 3),
            top[:, j].reshape(-1, 3),
        )
        return d.reshape(lead + (15,))

    def as_dict(self) -> dict:
        """The geometry as the workspace JSON carries it (m, degrees)."""
        h = self.home
        return {
            "base_joints": self.base_joints.tolist(),
            "platform_joints": self.platform_joints.tolist(),
            "leg_length_min": self.leg_length_min,
            "leg_length_max": self.leg_length_max,
            "home": {
                "psi": math.degrees(h[0]),
                "phi": math.degrees(h[1]),
                "theta": math.degrees(h[2]),
                "X": float(h[3]),
                "Y": float(h[4]),
                "Z": float(h[5]),
            },
            "scale": self.scale,
            "leg_radius": self.legs.radius,
            "universal_limit_deg": math.degrees(self.universal_limit),
            "spherical_limit_deg": math.degrees(self.spherical_limit),
        }


def _rotations(q: np.ndarray) -> np.ndarray:
    """R3(ψ) R1(φ) R2(θ) for rows of q (n, 6): ``euler312_to_matrix`` of
    :mod:`tensegrity_mj.model.rotations` multiplied out, for stacks of poses
    (``tests/test_stewart_geometry.py`` checks the two agree)."""
    cs, ss = np.cos(q[:, 0]), np.sin(q[:, 0])
    cp, sp = np.cos(q[:, 1]), np.sin(q[:, 1])
    ct, st = np.cos(q[:, 2]), np.sin(q[:, 2])
    r = np.empty((len(q), 3, 3))
    r[:, 0, 0] = cs * ct - ss * sp * st
    r[:, 0, 1] = -ss * cp
    r[:, 0, 2] = cs * st + ss * sp * ct
    r[:, 1, 0] = ss * ct + cs * sp * st
    r[:, 1, 1] = cs * cp
    r[:, 1, 2] = ss * st - cs * sp * ct
    r[:, 2, 0] = -cp * st
    r[:, 2, 1] = sp
    r[:, 2, 2] = cp * ct
    return r
