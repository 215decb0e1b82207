"""Longitudinal aircraft model (eqs 44–47, App. C): trims, commands, dense trajectory."""

import math

import numpy as np
import pytest

from tensegrity_mj.errors import InfeasibleError, TensegrityError
from tensegrity_mj.flight.aircraft import (
    ALPHA_STALL,
    SCENARIOS,
    Aircraft,
    Command,
    aero_coefficients,
    run_scenario,
    scenario,
    simulate,
)

AC = Aircraft()
W = AC.mass * AC.gravity
# (altitude m, speed m/s) of eqs 53 and 56; the paper prints both trims as
# alpha_a0 = 0, delta_e0 = -1.34 deg, T_r0 = 1479 N.
CONDITIONS = [(3000.0, 86.4), (100.0, 74.8)]
DE_PAPER = math.radians(-1.34)
T_PAPER = 1479.0
DE_ROUND = math.radians(0.005)  # half a unit in the last printed digit of -1.34 deg
T_ROUND = 0.5  # ... of 1479 N
V_ROUND = 0.05  # ... of 86.4 and 74.8 m/s


@pytest.fixture(scope="module")
def elevator():
    return run_scenario("elevator")


def _qbar_s(z, v):
    return 0.5 * AC.density(z) * v * v * AC.area


def test_density_eq47():
    assert AC.density(0.0) == pytest.approx(1.22625, rel=1e-15)
    # eq 47 is (1 - Z/44300)^4.256 written with exp/log
    assert AC.density(3000.0) == pytest.approx(1.22625 * (1 - 3000 / 44300) ** 4.256, rel=1e-13)
    assert AC.density(3000.0) < AC.density(100.0)


@pytest.mark.parametrize("z,v", CONDITIONS)
def test_trim_matches_paper(z, v):
    tr = AC.trim(z, v)
    # the solver converges to 1e-13 in the scaled residuals; the returned balance in N
    # and N m is at the level of float rounding of forces of order m g = 13734 N
    assert np.max(np.abs(tr.residual)) < 1e-9 * W
    assert abs(math.degrees(tr.delta_e) - math.degrees(DE_PAPER)) <= 0.005  # printed -1.34 deg
    assert abs(tr.thrust - T_PAPER) <= T_ROUND  # printed 1479 N
    # "alpha_a0 = 0": the speed is printed to 0.05 m/s, which moves the lift by up to
    # 2 m g V_ROUND / v; the alpha that absorbs that lift is bounded by dL/dalpha = qbar S 6.2083
    alpha_tol = 2 * W * V_ROUND / v / (_qbar_s(z, v) * 6.2083)
    assert abs(tr.alpha) <= alpha_tol
    np.testing.assert_array_equal(tr.state, [0.0, z, tr.alpha, v, tr.alpha, 0.0])
    # the trim is an equilibrium of the full right-hand side (only Xdot = v remains)
    xd = AC.rhs(tr.state, *tr.controls)
    np.testing.assert_allclose(xd, [v, 0, 0, 0, 0, 0], atol=1e-12 * v)


@pytest.mark.parametrize("z,v", CONDITIONS)
def test_balance_at_printed_values(z, v):
    """The paper's printed trim balances forces and moment to within its rounding."""
    res = AC.balance(z, v, 0.0, DE_PAPER, T_PAPER)
    qs = _qbar_s(z, v)
    # along the velocity: thrust rounding plus drag change from the speed rounding (D ~ v^2)
    assert abs(res[0]) <= T_ROUND + 2 * T_PAPER * V_ROUND / v
    # normal: lift change from the speed rounding plus from the elevator rounding (C_l^de = 0.40165
    # de)
    assert abs(res[1]) <= 2 * W * V_ROUND / v + qs * 0.40165 * DE_ROUND
    # moment: elevator rounding, C_M^de = -3 de (alpha = 0)
    assert abs(res[2]) <= qs * AC.chord * 3.0 * DE_ROUND
    # and overall the imbalance is 1e-3 of the weight or less
    assert np.max(np.abs(res[:2])) < 1e-3 * W


def test_trim_with_flap_and_coefficients():
    tr = AC.trim(100.0, 74.8, delta_f=math.radians(5.0))
    assert np.max(np.abs(tr.residual)) < 1e-9 * W
    assert tr.alpha < AC.trim(100.0, 74.8).alpha  # flaps add lift: less alpha needed
    cl, cd, cm = aero_coefficients(0.0, 0.0, 0.0)
    assert (cl, cm) == (pytest.approx(0.3492), pytest.approx(-0.07))
    assert cd == pytest.approx(0.01 * (4.2084 + 0.3492 * (-5.049 + 8.8544 * 0.3492)))


def test_no_trim_when_too_slow():
    with pytest.raises(
        InfeasibleError, match=r"no level-flight trim at altitude=3000 m, speed=20 m/s: speed must"
    ):
        AC.trim(3000.0, 20.0)
    assert 0.3 < ALPHA_STALL < 0.5


@pytest.mark.parametrize(
    "kwargs,match",
    [
        (dict(altitude=3000.0, speed=-5.0), r"speed must be positive and finite \(m/s\), got -5.0"),
        (
            dict(altitude=-1.0, speed=80.0),
            r"altitude must lie in \[0, 44300\) m \(eq 47\), got -1.0",
        ),
        (dict(altitude=44300.0, speed=80.0), r"altitude must lie in \[0, 44300\) m"),
    ],
)
def test_trim_bad_inputs(kwargs, match):
    with pytest.raises(TensegrityError, match=match):
        AC.trim(**kwargs)


def test_bad_parameters_and_commands():
    with pytest.raises(TensegrityError, match=r"mass must be positive and finite \(kg\), got -1"):
        Aircraft(mass=-1)
    with pytest.raises(TensegrityError, match=r"tau must be positive and finite \(s\), got 0"):
        Command("elevator", 0.01, 0.5, 0)
    with pytest.raises(TensegrityError, match=r"tau must be positive and finite \(s\), got -0.2"):
        Command("flap", 0.01, 0.5, -0.2)
    with pytest.raises(TensegrityError, match=r"t0 must be >= 0 s, got -1"):
        Command("flap", 0.01, -1, 0.2)
    with pytest.raises(
        TensegrityError,
        match=r"kind must be one of \('elevator', 'flap', 'throttle'\), got 'rudder'",
    ):
        Command("rudder", 0.01)
    with pytest.raises(
        TensegrityError,
        match=r"scenario must be one of \('elevator', 'flap', 'throttle', "
        r"'robustness'\), got 'loop'",
    ):
        scenario("loop")


def test_command_profile_eq55():
    c = Command("elevator", math.radians(2.0), t0=0.5, tau=0.2)
    t = np.array([0.0, 0.4999, 0.5, 0.7, 100.0])
    inc = c.increment(t)
    np.testing.assert_array_equal(inc[:3], 0.0)
    assert inc[3] == pytest.approx(c.amplitude * (1 - math.exp(-1)), rel=1e-14)
    assert inc[4] == pytest.approx(c.amplitude, rel=1e-14)


def test_scenario_registry():
    assert SCENARIOS["elevator"].command == Command("elevator", math.radians(2), 0.5, 0.2)
    assert (SCENARIOS["elevator"].altitude, SCENARIOS["elevator"].speed) == (3000.0, 86.4)
    assert SCENARIOS["flap"].command == Command("flap", math.radians(5), 0.5, 0.5)
    assert SCENARIOS["throttle"].command == Command("throttle", 500.0, 0.5, 0.5)
    assert (SCENARIOS["throttle"].altitude, SCENARIOS["throttle"].speed) == (100.0, 74.8)
    assert SCENARIOS["robustness"].command == Command("elevator", math.radians(5), 0.5, 0.2)


def test_trajectory_rests_at_trim_before_command(elevator):
    t = np.linspace(0.0, 0.5, 51)
    q, qd, qdd = elevator.evaluate(t)
    tr = elevator.trim
    # before t0 the state is the equilibrium; the trim residual (< 1e-9 m g) gives
    # accelerations below 1e-9 g, and the integration adds at most rtol-level drift
    np.testing.assert_allclose(qdd, 0.0, atol=1e-8)
    np.testing.assert_allclose(qd[:, 3], tr.speed, rtol=1e-10)
    np.testing.assert_allclose(q[:, 3], tr.speed * t, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(q[:, 5], tr.altitude, rtol=1e-12)


def test_qddot_from_rhs_matches_central_difference(elevator):
    tj = elevator
    h = 1e-3
    # keep t -/+ h away from the kink at t0 = 0.5 s, where the third derivative jumps
    t = np.linspace(0.5 + 2 * h, tj.t_end - 2 * h, 400)
    fd = (tj.qdot(t + h) - tj.qdot(t - h)) / (2 * h)
    qdd = tj.qddot(t)
    # truncation error of the central difference: h^2/6 max|q''''|; estimate q'''' with a
    # second difference of the analytic qddot (step H), times 2 for that estimate's own error
    H = 1e-2
    tt = np.arange(0.5 + H, tj.t_end - H, H / 4)
    q4 = np.abs(tj.qddot(tt + H) - 2 * tj.qddot(tt) + tj.qddot(tt - H)).max(axis=0) / H**2
    # plus the dense-output error (~ rtol |qdot| + atol = 1e-11 |qdot| + 1e-11) divided by h
    interp = (1e-11 * np.abs(tj.qdot(t)).max(axis=0) + 1e-11) / h
    tol = 2 * h * h / 6 * q4 + 10 * interp + 1e-12
    err = np.abs(qdd - fd).max(axis=0)
    assert np.all(err <= tol), (err, tol)
    assert np.abs(qdd[:, 5]).max() > 1.0  # the test is not vacuous: Zdd reaches several m/s^2


def test_vectorized_evaluation_and_shapes(elevator):
    t = np.array([[0.3, 0.8], [1.7, 4.2]])
    q, qd, qdd = elevator.evaluate(t)
    assert q.shape == qd.shape == qdd.shape == (2, 2, 6)
    for i in range(2):
        for j in range(2):
            np.testing.assert_allclose(elevator.qddot(t[i, j]), qdd[i, j], rtol=1e-13, atol=1e-15)
            np.testing.assert_allclose(elevator.q(t[i, j]), q[i, j], rtol=1e-13, atol=1e-15)
    assert elevator.q(1.0).shape == (6,)
    np.testing.assert_array_equal(q[..., [0, 1, 4]], 0.0)  # psi_a = phi_a = Y_a = 0
    with pytest.raises(TensegrityError, match=r"t must lie in \[0, 10\] s"):
        elevator.q(10.5)


def test_two_piece_integration_matches_tighter_single_solve(elevator):
    """Splitting at t0 is what makes the 1e-11 tolerance meaningful; a looser single run agrees."""
    tr = elevator.trim
    loose = simulate(AC, tr, SCENARIOS["elevator"].command, 3.0, rtol=1e-9, atol=1e-9)
    t = np.linspace(0, 3, 31)
    np.testing.assert_allclose(loose.q(t), elevator.q(t), rtol=1e-6, atol=1e-6)


def test_physical_responses():
    """Elevator +2 deg (trailing edge down) pitches nose-down and descends; flaps climb; throttle
    speeds up."""
    t = np.array([0.7, 1.5])
    el = run_scenario("elevator", t_end=2.0)
    assert np.all(el.qddot(t)[:, 2] < 0) and el.q(2.0)[2] < el.trim.alpha
    fl = run_scenario("flap", t_end=2.0)
    assert fl.qddot(0.7)[5] > 0 and fl.q(2.0)[5] > 100.0
    th = run_scenario("throttle", t_end=2.0)
    assert np.all(th.qddot(t)[:, 3] > 0)
