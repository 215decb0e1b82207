"""The Stewart platform's geometry: footprint, proportions, leg kinematics, statics, datasheet."""

import math

import mujoco
import numpy as np
import pytest

from tensegrity_mj.model.design import Design
from tensegrity_mj.model.rotations import euler312_to_matrix, rot_x, rot_y
from tensegrity_mj.stewart import datasheet as ds
from tensegrity_mj.stewart.geometry import StewartGeometry
from tensegrity_mj.stewart.statics import DATASHEET_AXES, inverse_dynamics, leg_forces, leg_limits
from tensegrity_mj.stewart.workspace import axis_ranges

EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def geometry():
    return StewartGeometry.of(Design.paper())


def random_poses(geometry, n, seed=3):
    """Poses around home inside the workspace (±10°, ±0.2 m)."""
    rng = np.random.default_rng(seed)
    return geometry.home + rng.uniform(-1, 1, (n, 6)) * np.array(
        [*(math.radians(10),) * 3, 0.2, 0.2, 0.2]
    )


@pytest.mark.parametrize("base_side", [3.33, 2.5])
def test_footprint_and_proportions_are_the_moog_class_scaled(base_side):
    d = Design(base_side=base_side)
    g = StewartGeometry.of(d)
    radius = base_side / math.sqrt(3.0)
    sigma = radius / ds.BASE_RADIUS
    assert g.scale == pytest.approx(sigma, rel=4 * EPS)
    # base joints on the base triangle's circumcircle, in its plane; platform joints at σ·0.572 m
    np.testing.assert_allclose(np.linalg.norm(g.base_joints, axis=1), radius, rtol=4 * EPS)
    np.testing.assert_array_equal(g.base_joints[:, 2], 0.0)
    np.testing.assert_allclose(
        np.linalg.norm(g.platform_joints, axis=1), sigma * ds.PLATFORM_RADIUS, rtol=4 * EPS
    )
    # the two joints of each pair sit σ·0.102 m either side of the pair's centre line
    for joints, half in (
        (g.base_joints, ds.BASE_HALF_SPACING),
        (g.platform_joints, ds.PLATFORM_HALF_SPACING),
    ):
        spacing = sorted(
            np.linalg.norm(joints[i] - joints[j]) for i in range(6) for j in range(i + 1, 6)
        )
        assert spacing[:3] == pytest.approx([2 * sigma * half] * 3, rel=1e-12)
    # settled at σ·0.478 m with every leg at L_min; stroke σ·0.34 m; home level at mid-stroke
    settled = g.home.copy()
    settled[5] = sigma * ds.SETTLED_HEIGHT
    np.testing.assert_allclose(g.leg_lengths(settled), g.leg_length_min, rtol=1e-14)
    assert g.stroke == pytest.approx(sigma * ds.LEG_STROKE, rel=1e-13)
    np.testing.assert_allclose(
        g.leg_lengths(g.home), 0.5 * (g.leg_length_min + g.leg_length_max), rtol=1e-14
    )
    np.testing.assert_array_equal(g.home[:5], 0.0)


def test_rotations_are_the_papers_euler_angles(geometry):
    poses = random_poses(geometry, 20)
    for q, r in zip(poses, geometry.rotations(poses), strict=False):
        np.testing.assert_allclose(r, euler312_to_matrix(*q[:3]), atol=8 * EPS)


def test_leg_jacobian_matches_central_differences(geometry):
    """Central differences with h = 1e-5: truncation h²/6·|L'''| ≈ 2e-11 (|L'''| ≲ 1 for legs of 2 m
    and arms of 1.4 m) plus rounding ε·L/h ≈ 6e-11; 1e-9 leaves a margin of ten."""
    h = 1e-5
    for q in random_poses(geometry, 5):
        fd = np.array(
            [
                (geometry.leg_lengths(q + h * e) - geometry.leg_lengths(q - h * e)) / (2 * h)
                for e in np.eye(6)
            ]
        )
        np.testing.assert_allclose(geometry.leg_jacobian(q), fd, atol=1e-9)


def test_universal_angles_turn_each_leg_onto_its_axis(geometry):
    """F_i Rx(α) Ry(β) e3 is the leg's direction (the hinges composed as in MuJoCo's body of two
    hinges)."""
    poses = random_poses(geometry, 10)
    angles = geometry.universal_angles(poses)
    vec = geometry.leg_vectors(poses)
    unit = vec / np.linalg.norm(vec, axis=-1, keepdims=True)
    for k in range(len(poses)):
        for i in range(6):
            a, b = angles[k, i]
            axis = geometry.base_frames[i] @ rot_x(a) @ rot_y(b) @ np.array([0.0, 0.0, 1.0])
            np.testing.assert_allclose(axis, unit[k, i], atol=16 * EPS)
    np.testing.assert_allclose(geometry.universal_angles(geometry.home), 0.0, atol=16 * EPS)


def test_spherical_tilt_is_the_angle_from_home_seen_from_the_cabin(geometry):
    for q in random_poses(geometry, 5):
        rot = geometry.rotations(q)
        vec = geometry.leg_vectors(q)
        u_body = (vec / np.linalg.norm(vec, axis=-1, keepdims=True)) @ rot
        cos = np.sum(u_body * geometry.home_directions, axis=1)
        # arccos differs from the atan2 form by its own rounding, ε/sin(angle) (angles here ≥ 0.5°)
        np.testing.assert_allclose(geometry.spherical_angles(q), np.arccos(cos), atol=1e-12)


@pytest.fixture(scope="module")
def plant():
    from tensegrity_mj.stewart.plant import StewartPlant

    return StewartPlant(Design.paper())


def static_residual(plant, q, forces):
    """Virtual work with MuJoCo's own Jacobians and gravity: the leg forces hold the closed chain
    at rest at q when Nᵀ(τ_actuators − τ_gravity) = 0, N a basis of the motions the connects
    allow."""
    plant.reset(q, np.zeros(6))
    m, d = plant.model, plant.data
    jac = np.zeros((18, m.nv))
    jp, jr, jq = np.zeros((3, m.nv)), np.zeros((3, m.nv)), np.zeros((3, m.nv))
    for i in range(6):
        mujoco.mj_jacSite(m, d, jp, jr, m.site(f"leg{i + 1}_tip").id)
        mujoco.mj_jacSite(m, d, jq, jr, m.site(f"platform_joint_{i + 1}").id)
        jac[3 * i : 3 * i + 3] = jp - jq
    null = np.linalg.svd(jac)[2][18:].T  # (24, 6): the closed chain's six motions
    tau = np.zeros(m.nv)
    tau[[m.joint(f"leg{n}").dofadr[0] for n in range(1, 7)]] = forces
    gravity = d.qfrc_bias.copy()  # at rest, the bias force is gravity's
    return np.linalg.norm(null.T @ (tau - gravity)) / np.linalg.norm(null.T @ gravity)


def test_leg_statics_hold_the_closed_chain_at_rest(geometry, plant):
    """The analytic leg forces (cabin and legs' weight) against MuJoCo's virtual work: a relative
    residual of rounding only. The model file prints 12 significant digits (joints, masses: 5e-13
    relative), which the 6×6 leg statics amplify by its condition number (≈ 10): 1e-10."""
    for q in [geometry.home, *random_poses(geometry, 3)]:
        forces = leg_forces(
            geometry,
            q,
            np.array([0.0, 0.0, geometry.design.mass * geometry.design.gravity]),
            np.zeros(3),
        )
        assert static_residual(plant, q, forces) < 1e-10
        # without the legs' weight the forces are visibly wrong: the check can fail
        bare = forces - leg_forces(geometry, q, np.zeros(3), np.zeros(3))
        assert static_residual(plant, q, bare) > 1e-3


def test_inverse_dynamics_is_newton_euler_of_the_cabin(geometry):
    """The leg forces' wrench on the cabin, less the legs' weight's, is M_t Ẍ and R(Jω̇ + ω×Jω)."""
    rng = np.random.default_rng(5)
    q = random_poses(geometry, 1)[0]
    qd, qdd = rng.normal(size=6) * 0.3, rng.normal(size=6)
    f = inverse_dynamics(geometry, q, qd, qdd) - inverse_dynamics(
        geometry, q, np.zeros(6), np.zeros(6)
    )
    # the difference is the pure inertial wrench, carried by the legs along their axes
    s = geometry.legs_at(q)
    force = (s.unit * f[:, None]).sum(axis=0)
    moment = np.cross(s.arm, s.unit * f[:, None]).sum(axis=0)
    d = geometry.design
    from tensegrity_mj.model.rotations import omega_matrix
    from tensegrity_mj.stewart.statics import omega_dot_terms

    om = omega_matrix(q[1], q[2])
    w, wdot = om @ qd[:3], om @ qdd[:3] + omega_dot_terms(q, qd)
    inertia = np.array(d.inertia)
    np.testing.assert_allclose(force, d.mass * qdd[3:], atol=1e-9)
    np.testing.assert_allclose(
        moment, s.rot @ (inertia * wdot + np.cross(w, inertia * w)), atol=1e-9
    )


def test_speed_and_force_limits_are_what_the_datasheet_asks(geometry):
    lim = leg_limits(geometry)
    rates = np.diag([ds.ANGULAR_VELOCITY] * 3 + [ds.LINEAR_VELOCITY] * 3)
    asked = np.abs(geometry.leg_rates(np.broadcast_to(geometry.home, (6, 6)), rates)).max(axis=1)
    assert asked.max() == pytest.approx(lim.speed, rel=1e-14) and (asked <= lim.speed).all()
    static = inverse_dynamics(geometry, geometry.home, np.zeros(6), np.zeros(6))
    up = np.zeros(6)
    up[5] = ds.ACCELERATION_G * ds.STANDARD_GRAVITY
    heave = inverse_dynamics(geometry, geometry.home, np.zeros(6), up)
    assert static.max() < heave.max() <= lim.force


#: the geometry's single-axis range ends over the datasheet's, less 1 (measured; docs/stewart.md):
#: within 10 % on surge aft, sway, roll and pitch; heave, yaw and surge forward exceed the datasheet
DEVIATIONS = {
    ("surge", 0): 0.0906,
    ("surge", 1): 0.1389,
    ("sway", 0): -0.0214,
    ("sway", 1): -0.0214,
    ("heave", 0): 0.2869,
    ("heave", 1): 0.1435,
    ("roll", 0): 0.0121,
    ("roll", 1): 0.0121,
    ("pitch", 0): -0.0225,
    ("pitch", 1): 0.0619,
    ("yaw", 0): 0.1703,
    ("yaw", 1): 0.1703,
}


def test_single_axis_excursions_against_the_datasheet(geometry):
    """Ranges recomputed from the geometry (stroke, joints, clearance), translations over σ.
    Each deviation is pinned to 0.1 percentage point (the ranges' resolution, 1 mm/σ over 0.18 m and
    0.05° over 21°, is 0.25 %, and the bisection refines that by 1024)."""
    ranges = axis_ranges(geometry)
    within = 0
    for (axis, end), expected in DEVIATIONS.items():
        k = DATASHEET_AXES[axis]
        r = ranges[k]
        mine = (r.lower, r.upper)[end] / (geometry.scale if k >= 3 else 1.0)
        sheet = ds.EXCURSIONS[axis][end]
        deviation = mine / sheet - 1.0
        assert deviation == pytest.approx(expected, abs=1e-3), (axis, end)
        within += abs(deviation) <= 0.10
        assert deviation > -0.03, "the geometry reaches (nearly) every end the datasheet rates"
    assert within == 7


def test_cueing_constraints_are_the_leg_margins_linearized(geometry):
    """The 24 linear margins against the nonlinear ones: exact in c̈ (the forces are linear in q̈ at
    rest), second order in c (halving c quarters the error, to within 10 %)."""
    from tensegrity_mj.flight.cueing import paper_map
    from tensegrity_mj.stewart.cueing import leg_constraints

    lim = leg_limits(geometry)
    lc = leg_constraints(geometry, lim)
    m = paper_map(geometry.home[0])

    def margins(c, cdd):
        q = geometry.home + m @ c
        lengths = geometry.leg_lengths(q)
        f = inverse_dynamics(geometry, q, np.zeros(6), m @ cdd)
        return np.concatenate(
            [lengths - lim.length_min, lim.length_max - lengths, lim.force - f, lim.force + f]
        )

    np.testing.assert_allclose(margins(np.zeros(6), np.zeros(6)), lc.value, rtol=1e-14)
    cdd = np.array([1.0, -2.0, 3.0, 0.5, -0.4, 0.3])
    np.testing.assert_allclose(
        margins(np.zeros(6), cdd), lc.value + lc.accel @ cdd, rtol=0, atol=1e-9
    )
    c = np.array([0.02, -0.03, 0.01, 0.02, -0.01, 0.015])
    err = [
        np.abs(margins(s * c, np.zeros(6)) - (lc.value + lc.pose @ (s * c))).max()
        for s in (1.0, 0.5)
    ]
    assert err[0] / err[1] == pytest.approx(4.0, rel=0.1)
    assert (lc.value > 0).all() and (lc.floor == 0).all()
