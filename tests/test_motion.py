"""Desired motion (eqs 48–50) and its sign conventions (docs/sign_conventions.md)."""

import math

import numpy as np
import pytest

from tensegrity_mj.errors import TensegrityError
from tensegrity_mj.flight.aircraft import Aircraft, Command, run_scenario, simulate
from tensegrity_mj.flight.motion import DesiredMotion, felt_motion
from tensegrity_mj.model.rotations import euler312_to_matrix

PSI_G = math.radians(302.2)  # eq 54
Q_G = np.array([PSI_G, 0.0, 0.0, 0.0, 0.0, 3.46])
AC = Aircraft()


def _motion(name=None, command=None, altitude=3000.0, speed=86.4, t_end=3.0, surge="paper"):
    if name is not None:
        traj = run_scenario(name, t_end=t_end)
    else:
        traj = simulate(AC, AC.trim(altitude, speed), command, t_end)
    return DesiredMotion(traj, Q_G, surge=surge)


def test_starts_at_equilibrium_at_rest():
    dm = _motion("elevator")
    q, qd, qdd = dm.evaluate(np.linspace(0.0, 0.5, 11))
    # before t0 the aircraft flies its trim: q^d = q_g, at rest, to integration accuracy
    # (positions: rtol 1e-11 of X_a ~ 43 m -> < 1e-9 m)
    np.testing.assert_allclose(q, np.broadcast_to(Q_G, q.shape), atol=1e-8)
    np.testing.assert_allclose(qd, 0.0, atol=1e-9)
    np.testing.assert_allclose(qdd, 0.0, atol=1e-8)


def test_eq50_relation_to_aircraft():
    dm = _motion("flap", t_end=3.0)
    t = np.linspace(0, 3, 61)
    qa, qda, qdda = dm.trajectory.evaluate(t)
    q, qd, qdd = dm.evaluate(t)
    tr = dm.trajectory.trim
    np.testing.assert_allclose(q[:, 2], -(qa[:, 2] - tr.alpha), atol=1e-14)
    np.testing.assert_allclose(q[:, 3], qa[:, 3] - tr.speed * t, atol=1e-10)
    np.testing.assert_allclose(q[:, 5], qa[:, 5] - tr.altitude + Q_G[5], atol=1e-10)
    np.testing.assert_array_equal(q[:, [0, 1, 4]], np.broadcast_to(Q_G[[0, 1, 4]], (61, 3)))
    np.testing.assert_allclose(qdd[:, [2, 3, 5]], qdda[:, [2, 3, 5]] * [-1, 1, 1], atol=1e-14)


def test_sign_climb_raises_cabin():
    """Flaps +5 deg add lift (C_l^df = 1.153 df): the aircraft climbs, and so must the cabin."""
    dm = _motion("flap", t_end=3.0)
    t = np.linspace(0.6, 3.0, 25)
    qa_dd = dm.trajectory.qddot(t)
    assert qa_dd[0, 5] > 0  # physics: upward acceleration at the onset
    assert np.all(dm.trajectory.q(t)[:, 5] > 100.0)  # and the altitude grows
    q, qd, qdd = dm.evaluate(t)
    assert np.all(q[:, 5] > Q_G[5]) and np.all(qd[:, 5] > 0) and qdd[0, 5] > 0


def test_sign_nose_up_pitches_cabin_nose_up():
    """Elevator -2 deg (trailing edge up) gives a nose-up moment (C_M^de = -3 de > 0)."""
    dm = _motion(command=Command("elevator", math.radians(-2.0), 0.5, 0.2), t_end=2.0)
    t = np.linspace(0.6, 2.0, 15)
    assert dm.trajectory.qddot(0.6)[2] > 0  # physics: nose-up
    assert np.all(dm.trajectory.q(t)[:, 2] > dm.trajectory.trim.alpha)
    fwd = dm.cabin_forward(t)
    assert np.all(fwd[:, 2] > 0)  # cabin nose (s1) gains a +e3 component
    # cabin_forward agrees with the package's rotation matrix
    q = dm.q(1.3)
    np.testing.assert_allclose(dm.cabin_forward(1.3), euler312_to_matrix(*q[:3])[:, 0], atol=1e-15)
    # at the trim the nose is horizontal
    np.testing.assert_allclose(dm.cabin_forward(0.0)[2], 0.0, atol=1e-14)


@pytest.mark.parametrize("surge", ["paper", "cabin"])
def test_sign_forward_acceleration_along_cabin_forward(surge):
    """Throttle +500 N accelerates the aircraft forward; the cabin must accelerate along its
    nose."""
    dm = _motion("throttle", t_end=2.0, surge=surge)
    t = np.linspace(0.6, 2.0, 15)
    assert np.all(dm.trajectory.qddot(t)[:, 3] > 0)  # physics
    _, _, qdd = dm.evaluate(t)
    acc_h = qdd[:, 3:5]
    fwd_h = dm.cabin_forward(t)[:, :2]
    fwd_h /= np.linalg.norm(fwd_h, axis=1, keepdims=True)
    along = np.sum(acc_h * fwd_h, axis=1)
    assert np.all(along > 0)
    if surge == "cabin":
        # exactly along the cabin's horizontal forward axis (the pitch changes by < 0.01 deg here)
        np.testing.assert_allclose(along, np.linalg.norm(acc_h, axis=1), rtol=1e-12)
    else:
        # eq 49 moves along e1, which is psi_g = 302.2 deg off the cabin axis: cos(psi_g) = 0.533
        np.testing.assert_allclose(
            along / np.linalg.norm(acc_h, axis=1), math.cos(PSI_G), rtol=1e-6
        )


def test_sample_grid_matches_pointwise():
    dm = _motion("elevator", t_end=3.0)
    t, q, qd, qdd = dm.sample(1e-3)
    assert t.shape == (3001,) and q.shape == qd.shape == qdd.shape == (3001, 6)
    assert t[0] == 0.0 and t[-1] == pytest.approx(3.0, abs=1e-12)
    k = [0, 777, 1500, 3000]
    for a, b in zip(dm.evaluate(t[k]), (q[k], qd[k], qdd[k]), strict=False):
        np.testing.assert_allclose(a, b, rtol=1e-14, atol=1e-15)


def test_felt_motion_matches_aircraft():
    dm = _motion("robustness", t_end=3.0)
    f = felt_motion(dm, np.linspace(0, 3, 301))
    np.testing.assert_allclose(f.desired_surge, f.aircraft_ax, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(f.desired_az, f.aircraft_az, rtol=1e-14, atol=1e-14)
    np.testing.assert_allclose(f.desired_pitch_rate, -f.aircraft_pitch_rate, atol=1e-15)
    assert f.aircraft_az.min() < -10.0  # 5 deg elevator: a strong push-over


def test_bad_inputs():
    traj = run_scenario("throttle", t_end=1.0)
    with pytest.raises(TensegrityError, match=r"q_g must be 6 finite numbers"):
        DesiredMotion(traj, [0, 0, 0])
    with pytest.raises(
        TensegrityError, match=r"surge must be one of \('paper', 'cabin'\), got 'sideways'"
    ):
        DesiredMotion(traj, Q_G, surge="sideways")
    dm = DesiredMotion(traj, Q_G)
    with pytest.raises(TensegrityError, match=r"dt must be positive and finite \(s\), got 0.0"):
        dm.sample(0.0)
    with pytest.raises(TensegrityError, match=r"need 0 <= t_start <= t_end <= 1 s"):
        dm.sample(0.01, t_end=2.0)
