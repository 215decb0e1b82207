"""The one conversion (tensegrity_mj.model.rotations, .coordinates) against independent oracles.

R = R3(ψ) R1(φ) R2(θ) is the intrinsic z-x'-y'' sequence: SciPy's ``from_euler("ZXY", [ψ, φ, θ])``
(SciPy: upper case intrinsic), equally its extrinsic ``"yxz"`` with [θ, φ, ψ], and MuJoCo's
``mju_euler2Quat(…, "zxy")`` (MuJoCo: lower case intrinsic). Quaternion ↔ matrix against
``mju_quat2Mat`` / ``mju_mat2Quat``; qvel = [v, Ω q̇_rot] against MuJoCo's free-joint
integration (``mj_integratePos``) and Rᵀ Ṙ; the tendon Jacobian A = ∂l/∂q against finite
differences of MuJoCo's tendon lengths. The compiled kernels' mirrors of these functions are
pinned to them in tests/test_fast_path.py.

Tolerances. A matrix entry is a sum of at most two products of at most three rounded sines
and cosines: each side is within ~4 ε of the exact value, so 8 ε between two implementations
(measured: 2.5 ε). Angles read back from a quaternion go through asin/atan2, whose arguments
carry a few ε of absolute error and which amplify it by 1/cos φ: 16 ε/cos φ (measured:
4 ε/cos φ). Central differences with step h are off by h²/6·|f‴| (f‴ of trigonometric
polynomials of unit-order rates: O(1)) plus rounding ε·|f|/h; each bound below states its h.
"""

import math

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tensegrity_mj.model.coordinates import (
    nearest_branch,
    paper_acceleration,
    paper_jacobian,
    paper_state,
    q_from_qpos,
    qpos_from_q,
    qvel_from_qd,
)
from tensegrity_mj.model.prestress import PSI0
from tensegrity_mj.model.rotations import (
    euler312_from_quat,
    euler312_to_matrix,
    euler312_to_quat,
    omega_matrix,
    omega_rate_matrix,
    rot_x,
    rot_y,
    rot_z,
)

EPS = np.finfo(float).eps


def _angles(rng, n, phi_max=math.pi / 2):
    """(n, 3) random [ψ, φ, θ]: ψ, θ over a full turn, |φ| < phi_max."""
    a = rng.uniform(-math.pi, math.pi, (n, 3))
    a[:, 1] *= phi_max / math.pi
    return a


def _same_quat(p, q):
    """q or −q (the same rotation), whichever is nearer p."""
    return np.where(np.sum(p * q, axis=-1, keepdims=True) < 0, -q, q)


@pytest.fixture(scope="module")
def mujoco_model(paper_model):
    return mujoco.MjModel.from_xml_string(paper_model.xml)


def test_matrix_is_the_intrinsic_zxy_sequence_of_scipy():
    a = _angles(np.random.default_rng(0), 500)
    rot = euler312_to_matrix(a[:, 0], a[:, 1], a[:, 2])
    np.testing.assert_allclose(rot, Rotation.from_euler("ZXY", a).as_matrix(), rtol=0, atol=8 * EPS)
    np.testing.assert_allclose(
        rot, Rotation.from_euler("yxz", a[:, ::-1]).as_matrix(), rtol=0, atol=8 * EPS
    )
    # the extrinsic reading of the same letters is another rotation: the check tells them apart
    assert np.abs(rot - Rotation.from_euler("zxy", a).as_matrix()).max() > 0.1
    # elementary factors: R1, R2, R3 about e1, e2, e3 (active)
    x = a[:, 0]
    for factor, axis in ((rot_x, "x"), (rot_y, "y"), (rot_z, "z")):
        np.testing.assert_allclose(
            factor(x), Rotation.from_euler(axis, x[:, None]).as_matrix(), rtol=0, atol=8 * EPS
        )


def test_quaternion_is_scipys_and_mujocos_and_matches_the_matrix():
    a = _angles(np.random.default_rng(1), 100)
    quat = euler312_to_quat(a[:, 0], a[:, 1], a[:, 2])
    rot = euler312_to_matrix(a[:, 0], a[:, 1], a[:, 2])
    scipy_quat = Rotation.from_euler("ZXY", a).as_quat(scalar_first=True)
    np.testing.assert_allclose(quat, _same_quat(quat, scipy_quat), rtol=0, atol=8 * EPS)
    mj_quat, mj_mat = np.zeros(4), np.zeros(9)
    for k in range(len(a)):
        mujoco.mju_euler2Quat(mj_quat, a[k], "zxy")
        np.testing.assert_allclose(quat[k], _same_quat(quat[k], mj_quat), rtol=0, atol=8 * EPS)
        mujoco.mju_quat2Mat(mj_mat, quat[k])
        np.testing.assert_allclose(mj_mat.reshape(3, 3), rot[k], rtol=0, atol=8 * EPS)
        mujoco.mju_mat2Quat(mj_quat, rot[k].ravel())
        np.testing.assert_allclose(quat[k], _same_quat(quat[k], mj_quat), rtol=0, atol=8 * EPS)
    np.testing.assert_allclose(np.linalg.norm(quat, axis=-1), 1.0, rtol=0, atol=4 * EPS)


def test_angles_from_a_quaternion_invert_the_map_and_agree_with_scipy():
    a = _angles(np.random.default_rng(2), 2000)
    quat = euler312_to_quat(a[:, 0], a[:, 1], a[:, 2])
    got = np.stack(euler312_from_quat(3.0 * quat), axis=-1)  # any norm: normalized first
    bound = 16 * EPS / np.cos(a[:, 1])
    for ref in (a, Rotation.from_quat(quat, scalar_first=True).as_euler("ZXY")):
        diff = np.abs(got - ref)
        diff[:, [0, 2]] = np.minimum(
            diff[:, [0, 2]], 2 * math.pi - diff[:, [0, 2]]
        )  # ψ, θ modulo 2π
        assert np.all(diff.max(axis=1) <= bound), float((diff.max(axis=1) / bound).max())


def test_every_map_takes_stacks_and_equals_itself_element_by_element():
    rng = np.random.default_rng(3)
    a = _angles(rng, 12).reshape(3, 4, 3)
    psi, phi, theta = np.moveaxis(a, -1, 0)
    rates = rng.standard_normal((3, 4, 2))
    stacked = (
        euler312_to_matrix(psi, phi, theta),
        euler312_to_quat(psi, phi, theta),
        np.stack(euler312_from_quat(euler312_to_quat(psi, phi, theta)), -1),
        omega_matrix(phi, theta),
        omega_rate_matrix(phi, theta, rates[..., 0], rates[..., 1]),
    )
    assert [s.shape for s in stacked] == [
        (3, 4, 3, 3),
        (3, 4, 4),
        (3, 4, 3),
        (3, 4, 3, 3),
        (3, 4, 3, 3),
    ]
    for i, j in np.ndindex(3, 4):
        one = (
            euler312_to_matrix(*a[i, j]),
            euler312_to_quat(*a[i, j]),
            np.array(euler312_from_quat(euler312_to_quat(*a[i, j]))),
            omega_matrix(a[i, j, 1], a[i, j, 2]),
            omega_rate_matrix(a[i, j, 1], a[i, j, 2], *rates[i, j]),
        )
        for s, o in zip(stacked, one, strict=False):
            assert np.array_equal(s[i, j], o)
    # scalars broadcast against stacks
    assert euler312_to_matrix(0.3, phi, 0.1).shape == (3, 4, 3, 3)
    q = np.concatenate([a, rng.standard_normal((3, 4, 3))], axis=-1)
    qd = rng.standard_normal((3, 4, 6))
    for i, j in np.ndindex(3, 4):
        assert np.array_equal(qpos_from_q(q)[i, j], qpos_from_q(q[i, j]))
        assert np.array_equal(qvel_from_qd(q, qd)[i, j], qvel_from_qd(q[i, j], qd[i, j]))


def test_qvel_is_mujocos_free_joint_velocity_and_omega_the_body_rate(mujoco_model):
    """qvel = [v in e, ω = Ω q̇_rot in s] moves MuJoCo's free joint (mj_integratePos) as
    q + t q̇ moves qpos, and Rᵀ Ṙ = [ω]× (ω in the cabin frame s).

    Central differences in t at h = 1e-5 on both sides: h²/6·|f‴| ~ 2e-11 (unit rates), rounding
    ε/h ~ 2e-11: 1e-9.
    """
    rng = np.random.default_rng(4)
    h = 1e-5
    for a in _angles(rng, 100, phi_max=1.3):
        q = np.concatenate([a, rng.standard_normal(3)])
        qd = rng.standard_normal(6)
        qpos, qvel = qpos_from_q(q), qvel_from_qd(q, qd)
        moved = []
        for sign in (1.0, -1.0):
            x = qpos.copy()
            mujoco.mj_integratePos(mujoco_model, x, qvel, sign * h)
            moved.append(x)
        fd_mujoco = (moved[0] - moved[1]) / (2 * h)
        fd_paper = (qpos_from_q(q + h * qd) - qpos_from_q(q - h * qd)) / (2 * h)
        np.testing.assert_allclose(fd_paper, fd_mujoco, rtol=0, atol=1e-9)
        rdot = (euler312_to_matrix(*(a + h * qd[:3])) - euler312_to_matrix(*(a - h * qd[:3]))) / (
            2 * h
        )
        skew = euler312_to_matrix(*a).T @ rdot
        np.testing.assert_allclose(
            [skew[2, 1], skew[0, 2], skew[1, 0]], qvel[3:], rtol=0, atol=1e-9
        )


def test_omega_rate_is_the_time_derivative_of_omega():
    """Ω̇ against central differences of Ω(φ + t φ̇, θ + t θ̇) at h = 1e-5 (1e-9 as above)."""
    rng = np.random.default_rng(5)
    h = 1e-5
    a = _angles(rng, 200)
    rate = rng.standard_normal((200, 2))
    fd = (
        omega_matrix(a[:, 1] + h * rate[:, 0], a[:, 2] + h * rate[:, 1])
        - omega_matrix(a[:, 1] - h * rate[:, 0], a[:, 2] - h * rate[:, 1])
    ) / (2 * h)
    np.testing.assert_allclose(
        omega_rate_matrix(a[:, 1], a[:, 2], rate[:, 0], rate[:, 1]), fd, rtol=0, atol=1e-9
    )


def test_paper_state_round_trips_mujocos_free_joint_on_the_branch_near_psi0():
    """q, q̇ → qpos, qvel → q, q̇ within 16 ε/cos φ·(1 + |q|) (the angle bound; ψ ≈ 5 rad)."""
    rng = np.random.default_rng(6)
    n = 500
    a = _angles(rng, n, phi_max=1.3)
    a[:, 0] += PSI0  # ψ in (ψ0 − π, ψ0 + π): the branch paper_state reads
    q = np.concatenate([a, rng.uniform(-1, 1, (n, 2)), rng.uniform(3, 4, (n, 1))], axis=1)
    qd = rng.standard_normal((n, 6))
    state = paper_state(qpos_from_q(q), qvel_from_qd(q, qd))
    bound = (16 * EPS / np.cos(a[:, 1]) * (1 + np.abs(q).max(axis=1)))[:, None]
    assert np.all(np.abs(state.q - q) <= bound)
    assert np.all(np.abs(state.qd - qd) <= bound * (1 + np.abs(qd).max(axis=1))[:, None])
    assert np.array_equal(q_from_qpos(qpos_from_q(q)), state.q)
    # a reference ψ picks the branch next to it: continuity across a full turn
    shifted = paper_state(qpos_from_q(q), qvel_from_qd(q, qd), psi_ref=q[:, 0] + 2 * math.pi)
    np.testing.assert_allclose(shifted.q[:, 0], state.q[:, 0] + 2 * math.pi, rtol=0, atol=1e-13)
    assert nearest_branch(0.1, 2 * math.pi) == pytest.approx(0.1 + 2 * math.pi, abs=4 * EPS)


def test_paper_acceleration_inverts_omega_dot():
    """q̈ from [v̇, ω̇] with ω̇ = Ω q̈_rot + Ω̇ q̇_rot, the map written independently: round-off only,
    ~ cond(Ω) ε·|ω̇| with cond(Ω) ≤ 2/cos φ: 1e-12 for |φ| ≤ 1.3 and unit-order rates."""
    rng = np.random.default_rng(7)
    n = 200
    q = np.concatenate([_angles(rng, n, phi_max=1.3), rng.standard_normal((n, 3))], axis=1)
    qd, qdd = rng.standard_normal((n, 6)), rng.standard_normal((n, 6))
    om = omega_matrix(q[:, 1], q[:, 2])
    omega_dot = np.einsum("nij,nj->ni", om, qdd[:, :3]) + np.einsum(
        "nij,nj->ni", omega_rate_matrix(q[:, 1], q[:, 2], qd[:, 1], qd[:, 2]), qd[:, :3]
    )
    state = paper_state(qpos_from_q(q), qvel_from_qd(q, qd), psi_ref=q[:, 0])
    got = paper_acceleration(np.concatenate([qdd[:, 3:], omega_dot], axis=1), state)
    np.testing.assert_allclose(got, qdd, rtol=0, atol=1e-12)


def test_paper_jacobian_is_the_derivative_of_mujocos_tendon_lengths(mujoco_model):
    """A = ∂l/∂q from MuJoCo's ten_J against central differences of its ten_length in q.

    h = 1e-6: truncation h²/6·|l‴| with l‴ ~ l/r³ (tendon length l ~ 5 m over lever arms r ~ 1 m):
    ~1e-12; rounding ε·l/h ~ 1e-9 m/m: 1e-8.
    """
    m = mujoco_model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(8)
    h = 1e-6
    jac = np.zeros((m.ntendon, m.nv))

    def lengths(q):
        d.qpos[:] = qpos_from_q(q)
        mujoco.mj_fwdPosition(m, d)
        return d.ten_length.copy()

    for _ in range(5):
        q = np.array(
            [
                PSI0 + rng.uniform(-0.3, 0.3),
                *rng.uniform(-0.3, 0.3, 2),
                *rng.uniform(-0.3, 0.3, 2),
                3.4,
            ]
        )
        fd = np.stack([(lengths(q + h * e) - lengths(q - h * e)) / (2 * h) for e in np.eye(6)])
        lengths(q)
        mujoco.mju_sparse2dense(jac, d.ten_J, m.ten_J_rownnz, m.ten_J_rowadr, m.ten_J_colind)
        np.testing.assert_allclose(
            paper_jacobian(jac, paper_state(d.qpos, d.qvel)), fd, rtol=0, atol=1e-8
        )
