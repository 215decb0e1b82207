"""JSBSim's pilot-station properties mean what jsbsim_aircraft.py says: specific force (gravity
excluded, m/s², pilot's frame x forward, y left, z up) and body angular velocity; and the paper's
aircraft behind the same interface."""

import math
import os
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from tensegrity_mj.errors import TensegrityError
from tensegrity_mj.flight import jsbsim_aircraft as ja
from tensegrity_mj.flight.sources import available_aircraft, fly_aircraft

DT = 1.0 / 120.0


def body_to_level(att):
    """Rows: R (N, 3, 3) from the pilot's frame (x fwd, y left, z up) to local level axes (north,
    west, up).

    JSBSim's body FRD → NED is R3(ψ)ᵀ... composed as the aviation 3-2-1 rotation; FLU = diag(1, −1,
    −1) FRD and (north, west, up) = diag(1, −1, −1) NED.
    """
    phi, th, psi = att[:, 0], att[:, 1], att[:, 2]
    cf, sf, ct, st, cp, sp = (
        np.cos(phi),
        np.sin(phi),
        np.cos(th),
        np.sin(th),
        np.cos(psi),
        np.sin(psi),
    )
    r = np.stack(
        [
            np.stack([ct * cp, sf * st * cp - cf * sp, cf * st * cp + sf * sp], -1),
            np.stack([ct * sp, sf * st * sp + cf * cp, cf * st * sp - sf * cp], -1),
            np.stack([-st, sf * ct, cf * ct], -1),
        ],
        -2,
    )  # FRD -> NED
    flip = np.diag([1.0, -1.0, -1.0])
    return flip @ r @ flip


@pytest.fixture(scope="module")
def turn():
    return fly_aircraft("c172p", "turn", 40.0, DT)


@pytest.mark.parametrize("name", ["737", "c172p"])
def test_level_flight_specific_force_is_one_g_up(name):
    # trimmed level flight, hands off for 0.5 s: f = (g sin θ, 0, g cos θ) in the pilot's frame with
    # g = |f| the local gravity. JSBSim's trim leaves accelerations below its 1e-3 ft/s² tolerance
    # (3e-4 m/s²) in x and z; sideways the c172p's propeller (P-factor, slipstream) keeps a trimmed
    # residual of ~1e-2 m/s², the symmetric 737 none: tolerances 2e-3 (x, z), 2e-2 (y)
    plane = ja.JSBSimAircraft(name, dt=DT)
    plane.trim_level(1000.0, 55.0 if name == "c172p" else 130.0)
    rows = []
    with ja.quiet():
        for _ in range(60):
            r = plane.read()
            rows.append((*r.specific_force, r.attitude[1]))
            plane.step()
    f, th = np.array(rows)[:, :3], np.array(rows)[:, 3]
    g = np.linalg.norm(f, axis=1)
    assert np.all(
        np.abs(g - 9.78) < 0.03
    )  # local gravity at 1000 m: JSBSim's WGS-84 model gives ≈ 9.78 there
    np.testing.assert_allclose(f[:, 0], g * np.sin(th), atol=2e-3)
    np.testing.assert_allclose(f[:, 1], 0.0, atol=2e-2)
    np.testing.assert_allclose(f[:, 2], g * np.cos(th), atol=2e-3)


@pytest.mark.slow
def test_coordinated_turn_gives_g_over_cos_bank_along_body_z(turn):
    # steady 30° turn (t in [14, 22] s): in level axes the specific force is (centripetal, 0... ,
    # g + ḧ); along the body z axis it is g/cos φ (cos θ ≈ 1 within 0.1 %). Sideslip is held near
    # zero by the rudder loop, so |f_y| stays below 0.3 m/s² (the loop's residual); the vertical
    # component equals g + ḧ to within the autopilot's altitude corrections: ḧ from finite
    # differences of the vertical speed
    sel = (turn.t >= 14.0) & (turn.t <= 22.0)
    f, att = turn.specific_force[sel], turn.attitude[sel]
    g = float(np.linalg.norm(turn.specific_force[0]))
    phi = att[:, 0]
    assert np.all(np.abs(np.degrees(phi) - 30.0) < 3.0)
    np.testing.assert_allclose(f[:, 2], g * np.cos(att[:, 1]) / np.cos(phi), rtol=0.02)
    assert np.all(np.abs(f[:, 1]) < 0.3)
    level = np.einsum("nij,nj->ni", body_to_level(att), f)
    hdd = np.gradient(turn.velocity[:, 2], DT)[sel]
    np.testing.assert_allclose(level[:, 2], g + hdd, atol=0.1)
    # horizontal: centripetal V ψ̇ toward the turn's centre (a right turn: ψ̇ > 0, centre to the right
    # = −west)
    v = np.linalg.norm(turn.velocity[sel, :2] + [turn.trim["speed"], 0.0], axis=1)
    psid = np.gradient(turn.attitude[:, 2], DT)[sel]
    np.testing.assert_allclose(np.hypot(level[:, 0], level[:, 1]), v * psid, rtol=0.05)


def test_coordinated_turn_holds_30_degrees_and_rolls_out(turn):
    # the 40 s turn: bank commanded 0 → 30° at 5°/s from t1 = 4 s (there at 10 s), back to 0 from t2
    # = 24 s (level at 30 s). The aileron loop's integral (held while the command ramps) trims out
    # the propeller's rolling moment that left a P-D loop 1.6° short. ±1°: the bank tolerance the
    # turn is flown to; observed 29.93–30.03° in the turn and ≤ 0.19° after the roll-out, while the
    # loop without the integral gave 28.3–28.4° and 1.44° (it fails both checks)
    phi = np.degrees(turn.attitude[:, 0])
    steady = (turn.t >= 14.0) & (turn.t <= 24.0)
    assert np.all(np.abs(phi[steady] - 30.0) < 1.0), (phi[steady].min(), phi[steady].max())
    assert phi.max() < 31.0
    rolled_out = turn.t >= 34.0
    assert np.all(np.abs(phi[rolled_out]) < 1.0), np.abs(phi[rolled_out]).max()


def test_body_rates_match_the_attitude_finite_differences(turn):
    # p = φ̇ − ψ̇ sin θ, q = θ̇ cos φ + ψ̇ cos θ sin φ, r = −θ̇ sin φ + ψ̇ cos θ cos φ (FRD); the pilot's
    # frame flips q and r. Central differences err by h²|d³/dt³|/6 (bounded from the data's own
    # third differences); JSBSim's rates are relative to the Earth and its Euler angles to the local
    # level frame, which turns at V/R ≈ 1e-5 rad/s: tolerance that bound + 1e-4 rad/s. Checked where
    # the motion is smooth — level flight before the roll-in and the steady turn — not at the
    # autopilot's command steps (roll-in at 4 s, roll-out at 24 s), where a rate kinks within a step
    # and no difference quotient holds.
    att = turn.attitude
    d = np.gradient(att, DT, axis=0)
    phi, th = att[:, 0], att[:, 1]
    p = d[:, 0] - d[:, 2] * np.sin(th)
    q = d[:, 1] * np.cos(phi) + d[:, 2] * np.cos(th) * np.sin(phi)
    r = -d[:, 1] * np.sin(phi) + d[:, 2] * np.cos(th) * np.cos(phi)
    sel = ((turn.t >= 1.0) & (turn.t <= 3.5)) | ((turn.t >= 14.0) & (turn.t <= 22.0))
    third = np.abs(np.diff(att, 3, axis=0)[sel[:-3]]).max() / DT**3
    tol = DT**2 * third / 6 + 1e-4
    np.testing.assert_allclose(turn.angular_velocity[sel], np.stack([p, -q, -r], 1)[sel], atol=tol)
    # a bound that still tells rates from their negatives and from deg/s (the turn rate is
    # 0.1 rad/s)
    assert tol < 1e-3


def test_aircraft_with_sockets_are_loaded_from_a_copy_without_them(tmp_path):
    path = ja._socket_free_copy("737", str(tmp_path))
    assert path is not None
    root = ET.parse(os.path.join(path, "737", "737.xml")).getroot()
    assert not [el for el in root if el.tag in ("input", "output")]
    assert (
        ja._socket_free_copy("c172p", str(tmp_path / "other")) is None
    )  # nothing to strip: loaded in place


def test_unknown_aircraft_lists_the_available_ones():
    with pytest.raises(TensegrityError, match="unknown aircraft 'b52'.*paper, .*c172p"):
        fly_aircraft("b52", "turn", 1.0, DT)
    assert {"paper", "c172p", "737", "A320"} <= set(available_aircraft())


def test_paper_aircraft_at_the_pilot_matches_its_accelerations():
    # the paper's elevator step: with the pilot at the mass centre, f = (Ẍ_a, 0, Z̈_a + g) rotated
    # into the body axes; exact formulas, so only the ODE solver's tolerance (1e-11) and round-off
    # remain
    from tensegrity_mj.flight import aircraft as ac

    m = fly_aircraft("paper", "elevator", 3.0, 0.01, pilot_offset=(0.0, 0.0, 0.0))
    traj = ac.run_scenario("elevator", t_end=3.01)
    q, qd, qdd = traj.evaluate(m.t)
    th = q[:, 2]
    fx, fz = qdd[:, 3], qdd[:, 5] + 9.81
    np.testing.assert_allclose(m.specific_force[:, 0], np.cos(th) * fx + np.sin(th) * fz, atol=1e-9)
    np.testing.assert_allclose(
        m.specific_force[:, 2], -np.sin(th) * fx + np.cos(th) * fz, atol=1e-9
    )
    np.testing.assert_allclose(m.angular_velocity[:, 1], -qd[:, 2], atol=1e-12)
    with pytest.raises(TensegrityError, match="longitudinal only"):
        fly_aircraft("paper", "turn", 1.0, 0.01)


def test_pilot_offset_adds_the_rotation_terms():
    # r = (0, 0, 1) m above the mass centre: f_p − f_cg = ω̇ × r + ω × (ω × r) = (−θ̈_a·1... ) exactly
    a = fly_aircraft("paper", "elevator", 2.0, 0.01, pilot_offset=(0.0, 0.0, 0.0))
    b = fly_aircraft("paper", "elevator", 2.0, 0.01, pilot_offset=(0.0, 0.0, 1.0))
    w, wd = a.angular_velocity, a.attitude_acceleration * np.array([0.0, -1.0, 0.0])
    r = np.array([0.0, 0.0, 1.0])
    np.testing.assert_allclose(
        b.specific_force - a.specific_force,
        np.cross(wd, r) + np.cross(w, np.cross(w, r)),
        atol=1e-12,
    )
    assert math.isfinite(float(np.abs(b.specific_force).max()))
