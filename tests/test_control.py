"""The robust tracker: eq 42 checks, eq 43 constants, the control law, eq 38."""

import numpy as np
import pytest

from tensegrity_mj.control import ControllerParams, RobustTracker
from tensegrity_mj.errors import ControllerError


def test_paper_parameters_satisfy_eq42_and_give_eq43_constants():
    p = ControllerParams.paper()
    # γ1 = 17501/700; c2 = β1/[β0(γ1 − γ)] = 700/(90 · 0.001428…) = 5444.4; c1 = 1 + 26 c2
    assert p.gamma1 == pytest.approx(17501 / 700)
    assert p.c2 == pytest.approx(700 / (90 * (17501 / 700 - 25)))
    assert p.c1 == pytest.approx(1 + 26 * p.c2)


@pytest.mark.parametrize(
    "kwargs,msg",
    [
        (dict(Q=17500.0), r"Q must satisfy Q > gamma\*beta1\*I \(eq 42\)"),
        (dict(epsilon=56254.0), r"epsilon must satisfy 0 < epsilon <= \(gamma r\)\^2"),
        (dict(Lambda=25.0), r"Lambda must satisfy Lambda > gamma\*I"),
        (dict(gamma=-1.0), "gamma must be positive"),
        (dict(beta=(800.0, 700.0, 500.0, 4e4)), "beta0 <= beta1"),
        (dict(beta=(90.0, 700.0, 500.0)), "four positive finite bounds"),
        (dict(Q=np.ones((3, 3))), "Q must be a finite scalar, 6-vector or 6x6 matrix"),
    ],
)
def test_eq42_violations_are_refused(kwargs, msg):
    with pytest.raises(ControllerError, match=msg):
        ControllerParams(**kwargs)


def test_design_for_meets_eq42_tightly():
    p = ControllerParams.design_for((50.0, 900.0, 300.0, 1e4), gamma=10.0, r=0.1)
    assert p.Q_matrix[0, 0] > 10 * 900
    assert p.epsilon <= (10 * 0.1) ** 2 * p.Q_matrix[0, 0] * 50 / 900


def test_control_law_is_eq41_with_qdot_in_rho():
    p = ControllerParams.paper()
    trk = RobustTracker(p, (1, 2, 3, 4, 5, 6), np.zeros(6), 5000.0)
    rng = np.random.default_rng(0)
    q, qd, qdes, qddes, qdddes = (rng.normal(size=6) for _ in range(5))
    lam, qg = 26.0, 17501.0
    e, ed = q - qdes, qd - qddes
    nu, nud, eta = qddes - lam * e, qdddes - lam * ed, ed + lam * e
    rho = 700 * np.linalg.norm(nud) + 500 * np.linalg.norm(qd) * np.linalg.norm(nu) + 40000
    expected = -qg * eta - rho**2 / (rho * np.linalg.norm(eta) + 56252) * eta
    np.testing.assert_allclose(trk.control(q, qd, qdes, qddes, qdddes), expected, rtol=1e-13)
    # zero error at rest: no control effort
    np.testing.assert_array_equal(trk.control(q, np.zeros(6), q, np.zeros(6), np.zeros(6)), 0.0)


def test_rest_lengths_invert_the_spring_law_and_clamp():
    trk = RobustTracker(ControllerParams.paper(), (1, 2, 3, 4, 5, 6), np.zeros(6), 5000.0)
    lengths = np.array([3.0, 3.1, 3.2, 2.9, 3.05, 3.0])
    tensions = np.array([600.0, 10.0, 0.0, -5.0, 1e4, 300.0])
    rest, slack = trk.rest_lengths(tensions, lengths)
    delivered = np.where(slack, 0.0, 5000.0 / rest * (lengths - rest))
    np.testing.assert_allclose(delivered, np.maximum(tensions, 0.0), rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(slack, [False, False, True, True, False, False])
    np.testing.assert_allclose(rest[slack], lengths[slack])


@pytest.mark.parametrize(
    "active", [(1, 2, 3, 4, 5), (1, 1, 2, 3, 4, 5), (0, 1, 2, 3, 4, 5), (1, 2, 3, 4, 5, 13)]
)
def test_bad_active_sets(active):
    with pytest.raises(ControllerError, match="six distinct tendon numbers"):
        RobustTracker(ControllerParams.paper(), active, np.zeros(6), 5000.0)


def test_one_singular_cabin_leaves_the_others_their_tensions():
    """numpy's inv refuses a whole stack if one matrix is singular: each cabin still gets its own
    row."""
    trk = RobustTracker(ControllerParams.paper(), (1, 2, 3, 4, 5, 6), np.full(6, 100.0), 5000.0)
    rng = np.random.default_rng(0)
    a = rng.normal(size=(3, 6, 6)) + 3 * np.eye(6)
    a[1, :, 2] = 0.0  # a zero column: no inverse
    u = rng.normal(size=(3, 6))
    t, cond = trk.active_tensions(u, a, singular="nan")
    assert np.isnan(t[1]).all() and np.isnan(cond[1])
    for i in (0, 2):  # bit for bit what the cabin gets alone
        alone, cond_alone = trk.active_tensions(u[i], a[i])
        assert np.array_equal(t[i], alone) and cond[i] == cond_alone
    with pytest.raises(ControllerError, match=r"singular \(A\^a has no inverse\) for cabins \[1\]"):
        trk.active_tensions(u, a)
