"""Cueing: knots to a consistent C² desired motion; washout filters; the MPC's constraints and its
vestibular model."""

import dataclasses
import math

import numpy as np
import pytest

from tensegrity_mj.flight import cueing as cu
from tensegrity_mj.flight import cueing_mpc as cm
from tensegrity_mj.flight import fidelity as fd
from tensegrity_mj.flight.sources import AircraftMotion
from tensegrity_mj.flight.vestibular import VestibularModel

G = 9.81
H = 0.008
#: the MPC without a wall-clock budget even in real time: iteration counts alone decide (as offline
#: by default)
DETERMINISTIC = cm.MPCParams(solve_budget=0.0)


@pytest.fixture(scope="module")
def workspace():
    """The paper's design's workspace, as fly() builds it (MuJoCo plant at its equilibrium)."""
    from tensegrity_mj.control import ACTIVE_SADDLES, ControllerParams
    from tensegrity_mj.loop.reference import Domain
    from tensegrity_mj.model.design import Design
    from tensegrity_mj.plants import make_plant
    from tensegrity_mj.studies import cued_flight
    from tensegrity_mj.studies.experiments import design_tracker, equilibrium_reading

    d = Design.paper()
    plant = make_plant("mujoco", d)
    tracker = design_tracker(plant, d, ACTIVE_SADDLES, ControllerParams.paper())
    q_g = equilibrium_reading(plant).q.copy()
    return cued_flight.workspace(plant, tracker, d, q_g, Domain.paper(q_g, d.base_side))


def synthetic(duration, f=None, w=None):
    """An AircraftMotion with given stimulus functions of t (specific-force deviation (N, 3), rates
    (N, 3))."""
    t = H * np.arange(int(round(duration / H)) + 1)
    z = np.zeros((len(t), 3))
    fs = z.copy() if f is None else f(t)
    fs[:, 2] += G
    return AircraftMotion(
        "synthetic",
        "synthetic",
        H,
        t,
        fs,
        z.copy() if w is None else w(t),
        z,
        z,
        z,
        z,
        z,
        z,
        {},
        {},
    )


def test_quintic_knots_give_consistent_c2_motion():
    # knots of a smooth motion (sines): the interpolant reproduces position, velocity and
    # acceleration at the knots exactly, is C² across them, and q̇, q̈ are its derivatives: central
    # differences of step δ agree to δ²|q'''|/6 + 2ε|q|/δ (q''' of the quintic ≤ 60|Δc|/Δ³ ~
    # 1e3 here): δ = 1e-5 → tolerance 1e-6
    tk = np.arange(0.0, 2.0 + 1e-12, 0.04)
    om = np.array([1.0, 2.0, 3.0, 0.5, 1.5, 4.0])
    c, cd, cdd = (
        np.sin(np.outer(tk, om)),
        om * np.cos(np.outer(tk, om)),
        -(om**2) * np.sin(np.outer(tk, om)),
    )
    knots = cu.CabinKnots(tk, c, cd, cdd)
    t, q, qd, qdd = cu.sample_knots(knots, 0.001, 1.96)
    on = np.round(tk[:-2] / 0.001).astype(int)
    np.testing.assert_allclose(q[on], c[:-2], atol=1e-12)
    np.testing.assert_allclose(qd[on], cd[:-2], atol=1e-11)
    np.testing.assert_allclose(qdd[on], cdd[:-2], atol=1e-9)
    dl = 1e-5
    probe = np.array([0.0213, 0.5, 1.2345, 1.9])
    for tp in probe:
        (_, qa, qda, qdda), (_, qb, qdb, qddb) = (
            cu.sample_knots(dataclasses.replace(knots, t=tk - tp + s), 1.0, 0.0) for s in (dl, -dl)
        )
        _, qm, qdm, qddm = cu.sample_knots(dataclasses.replace(knots, t=tk - tp), 1.0, 0.0)
        np.testing.assert_allclose((qb[0] - qa[0]) / (2 * dl), qdm[0], atol=1e-6)
        np.testing.assert_allclose((qdb[0] - qda[0]) / (2 * dl), qddm[0], atol=1e-5)
    # interpolation error of a quintic Hermite: Δ⁶ max|c⁽⁶⁾|/(6!·2⁶) ≈ 0.04⁶·4⁶/46080 ≈ 4e-10
    np.testing.assert_allclose(q, np.sin(np.outer(t, om)), atol=1e-8)


@pytest.mark.slow
def test_washout_high_pass_kills_a_constant():
    # a sustained deviation through s³/((s² + 2ζω s + ω²)(s + ω_b)), twice integrated: displacement,
    # velocity and acceleration all return to zero (the slowest pole ω_b = 0.1 ω_n decays as e^{−ω_b
    # t}: after 60 s at ω_n ≈ 3 rad/s, e^{−18} of the peak: tolerance 1e-6 m)
    ad, bd, cd, dd = cu.translation_filter(3.0, 1.0, 0.1, H)
    out = cu._run_filter(ad, bd, cd, dd, np.ones(int(60 / H)))
    assert np.abs(out[:, 0]).max() > 1e-2
    np.testing.assert_allclose(out[-1], 0.0, atol=1e-6)
    # and the L1 bound holds: |p| ≤ c K L/ω_n² for |ũ| ≤ 1 — a worst-case bang-bang input reaches it
    c = cu.position_gain(1.0, 0.1)
    assert np.abs(out[:, 0]).max() <= c / 9.0


@pytest.mark.slow
def test_tilt_coordination_reproduces_a_sustained_force_by_tilt(workspace):
    # a sustained forward specific force f within the tilt limit: the cabin ends pitched nose up by
    # asin(ũ/g) with ũ = K L tanh(f/L) (the washout's scaled, limited input), and the pilot at its
    # head feels ũ forward (the translation has washed out; head-motion terms vanish at rest):
    # tolerance 1e-4 m/s² (washout decay)
    params = cu.ClassicalParams()
    des = cu.classical_design(params, workspace, VestibularModel())
    kl, lim = des["input_limit"][0], des["input_limit"][0] / params.scale[0]
    f = 0.2 * G * math.sin(des["tilt_max"][1])
    u = kl * math.tanh(f / lim)
    motion = synthetic(120.0, f=lambda t: np.outer(t >= 1.0, [f, 0.0, 0.0]))
    res = cu.cue_classical(motion, workspace, params)
    target = -math.asin(u / G)
    target = des["tilt_max"][1] * math.tanh(target / des["tilt_max"][1])
    assert res.knots.c[-1, 4] == pytest.approx(target, rel=1e-3)
    t, c, cd, cdd = cu.sample_knots(res.knots, 0.001, 119.0)
    q, qd, qdd = workspace.to_paper(c[-1:], cd[-1:], cdd[-1:])
    fs, _ = fd.head_motion(q, qd, qdd, workspace.head, G)
    assert fs[0, 0] == pytest.approx(G * math.sin(-target), abs=1e-4)


@pytest.mark.slow
def test_tilt_rate_limit_is_respected(workspace):
    # the rate-limited tilt loop on a target far beyond what it can reach in a second (0.3 rad): the
    # rate stays below r_max at every sample (exact first-order rate lag toward |r*| < r_max) and
    # gets within 5 % of it (the saturation is smooth);
    # in the classical washout (the paper's design: its tilt room is small) the knots respect it too
    rmax = math.radians(3.0)
    tilt = cu._tilt(np.full(5000, 0.3), rmax, 1.0, H)
    assert np.abs(tilt[:, 1]).max() < rmax
    assert (
        np.abs(tilt[:, 1]).max() > 0.95 * rmax
    )  # tanh saturation: r* = r_max tanh(k e/r_max) ≥ 0.96 r_max here
    assert tilt[-1, 0] == pytest.approx(0.3, rel=1e-3)  # and it gets there
    des = cu.classical_design(cu.ClassicalParams(), workspace, VestibularModel())
    motion = synthetic(30.0, f=lambda t: np.outer(t >= 1.0, [3.0, -3.0, 0.0]))
    res = cu.cue_classical(motion, workspace, cu.ClassicalParams(rotation_scale=(0.0, 0.0, 0.0)))
    assert np.abs(res.knots.cd[:, 3]).max() < des["tilt_rate_max"][0]
    assert np.abs(res.knots.cd[:, 4]).max() < des["tilt_rate_max"][1]


@pytest.mark.slow
def test_mpc_keeps_the_domain_margin_and_the_tension_floor_on_a_hard_step(workspace):
    # a hard step (1 g forward, 0.5 g up, 20°/s roll): the plan stays within its pose bounds (D less
    # the margin and the taut ranges) and its linearized tensions above the floor, to OSQP's
    # tolerance ε (1e-3) scaled by the bounds; the margin is what is kept free of D
    motion = synthetic(
        8.0,
        f=lambda t: np.outer(t >= 0.5, [G, 0.0, 0.5 * G]),
        w=lambda t: np.outer(t >= 0.5, [math.radians(20.0), 0.0, 0.0]),
    )
    res = cu.cue("mpc", motion, workspace, DETERMINISTIC)
    mpc = cm.MPCCueing(workspace, DETERMINISTIC, VestibularModel(), res.info["period"])
    lim = mpc.lim
    assert np.all(np.abs(res.knots.c) <= lim * (1 + 1e-2) + 1e-3)
    assert np.all(lim <= workspace.room() + 1e-15)
    tension = (
        workspace.tension
        + res.knots.c @ workspace.tension_pose.T
        + res.knots.cdd @ workspace.tension_accel.T
    )
    assert tension.min() >= workspace.tension_floor.min() - 1e-2 * workspace.budget().max()
    assert np.abs(res.knots.c[:, 0]).max() > 0.3 * lim[0]  # it did move
    q, _, _ = workspace.to_paper(res.knots.c, res.knots.cd, res.knots.cdd)
    room = np.minimum(workspace.upper - workspace.q_g, workspace.q_g - workspace.lower)
    assert np.all(np.abs(q - workspace.q_g) <= (1 - workspace.margin) * room + 1e-3)


def test_mpc_prediction_uses_the_vestibular_model_itself(workspace):
    # one implementation: the augmented model's perception block is VestibularModel.continuous()
    # verbatim, and the QP's predicted perceived outputs equal the vestibular model run on the
    # predicted stimulus
    model = VestibularModel()
    a, b, c = cm.continuous_model(workspace, model)
    av, bv, cv, dv = model.continuous()
    n = cm.NPLAT
    np.testing.assert_array_equal(a[n:, n:], av)
    np.testing.assert_array_equal(a[n:, :n], bv @ cm.stimulus_matrix(workspace))
    np.testing.assert_array_equal(c[:, n:], cv)
    # stimulus matrix = the linearization of the exact head kinematics (fidelity.head_motion): they
    # differ by second-order terms (g θ²/2, ω × (ω × r), ...) ≤ 10 g |z|²; at |z| ~ 1e-6 that is
    # 1e-10 against first-order terms of 1e-5, and round-off ε g ≈ 2e-15
    rng = np.random.default_rng(1)
    z = rng.normal(size=n) * 1e-6
    q, qd, qdd = workspace.to_paper(z[0::3][None], z[1::3][None], z[2::3][None])
    f, w = fd.head_motion(q, qd, qdd, workspace.head, G)
    exact = np.concatenate([f[0] - [0, 0, G], w[0]])
    np.testing.assert_allclose(
        cm.stimulus_matrix(workspace) @ z, exact, atol=10 * G * np.abs(z).max() ** 2 + 1e-14
    )


def test_none_cueing_of_the_paper_aircraft_is_the_papers_desired_motion(workspace):
    # the quintic through exact knots every h = 8 ms, delayed by h, against DesiredMotion (eqs
    # 48–50) delayed by h: interpolation errors ~ h⁶ |q⁽⁶⁾|/46080, h⁵ |q⁽⁶⁾|/1000, h⁴ |q⁽⁶⁾|/100 for
    # q, q̇, q̈ where the motion is smooth, i.e. away from the knot interval holding the command's
    # onset at 0.5 s (there q̈_a has a kink). The elevator's lag τ = 0.2 s makes |q⁽⁶⁾| ~ a
    # few |q̈|/τ⁴ ~ 3e3 just after it: tolerances 1e-9, 1e-7, 5e-5
    from tensegrity_mj.flight import aircraft as ac
    from tensegrity_mj.flight.motion import DesiredMotion
    from tensegrity_mj.flight.sources import fly_aircraft

    motion = fly_aircraft("paper", "elevator", 2.0 + 2 * H, H, pilot_offset=(0.0, 0.0, 0.0))
    res = cu.cue_none(motion, workspace)
    t, c, cd, cdd = cu.sample_knots(res.knots, 0.001, 2.0)
    q, qd, qdd = workspace.to_paper(c, cd, cdd)
    dm = DesiredMotion(ac.run_scenario("elevator", t_end=2.1), workspace.q_g, surge="cabin")
    later = (t >= H) & (np.abs(t - H - 0.5) > H)
    qe, qde, qdde = dm.evaluate(t[later] - H)
    np.testing.assert_allclose(q[later], qe, atol=1e-9)
    np.testing.assert_allclose(qd[later], qde, atol=1e-7)
    np.testing.assert_allclose(qdd[later], qdde, atol=5e-5)


def _perceived_plan(res, motion, workspace, t_end):
    """Perceived (simulator, aircraft) (N, 6) of the MPC's planned cabin motion at the head."""
    t, c, cd, cdd = cu.sample_knots(res.knots, H, t_end)
    q, qd, qdd = workspace.to_paper(c, cd, cdd)
    f, w = fd.head_motion(q, qd, qdd, workspace.head, G)
    _, sim, air = fd.perceived_metrics(np.hstack([f, w]), motion.stimulus(G)[: len(t)], H)
    return sim, air, c


@pytest.mark.slow
def test_mpc_tilts_for_a_sustained_force_without_a_perceived_rotation(workspace):
    # 1 m/s² leftward from 0.5 s, no rotation: the MPC gives it by rolling right (tilt) and, with
    # its dead band at 0.8 thresholds, keeps the pilot's perceived roll rate below the threshold:
    # its soft-constraint weight bounds the excess over the band by ~0.2 threshold
    # (MPCParams.false_cue_weight): < 1 threshold (observed 0.85). Without the band the same MPC
    # tilts faster and the pilot perceives a roll the aircraft does not make (1.6 thresholds)
    motion = synthetic(10.0, f=lambda t: np.outer(t >= 0.5, [0.0, 1.0, 0.0]))
    thr = VestibularModel().thresholds[3]
    out = {}
    for w in (1000.0, 0.0):
        res = cu.cue(
            "mpc", motion, workspace, dataclasses.replace(DETERMINISTIC, false_cue_weight=w)
        )
        sim, air, c = _perceived_plan(res, motion, workspace, 9.9)
        out[w] = np.abs(sim[:, 3]).max() / thr, sim[-1, 1], c[-1, 3]
    assert out[1000.0][0] < 1.0 < 1.3 < out[0.0][0]
    # both end on the same tilt (5.6°), giving the same perceived sustained force (the band costs no
    # fidelity there; observed within 1 %), and that is the aircraft's own (0.532 against
    # 0.516 m/s²: 3 %)
    assert out[1000.0][1] == pytest.approx(out[0.0][1], rel=0.02) and out[1000.0][
        2
    ] == pytest.approx(out[0.0][2], rel=0.02)
    assert out[1000.0][2] > 0.0 and out[1000.0][1] == pytest.approx(air[-1, 1], rel=0.05)


def test_mpc_dead_band_follows_the_aircrafts_cue():
    # where the aircraft's predicted cue â ≥ b the simulator may perceive anything above −b; where â
    # ≤ −b, anything below b; in between it must stay within ±b (b = 0.8 threshold): the rule on
    # three reference values
    class Fake:
        band = np.full(3, 0.8)
        ref_x, ref_u = np.zeros((3, 1)), np.diag([2.0, -2.0, 0.5])[:, :3]

    lo, hi = cm.MPCCueing._false_cue_bounds(Fake(), np.zeros(1), np.ones(3))
    np.testing.assert_array_equal(lo, [-0.8, -np.inf, -0.8])
    np.testing.assert_array_equal(hi, [np.inf, 0.8, 0.8])


@pytest.mark.slow
def test_mpc_update_that_does_not_finish_flies_the_previous_plan_exactly(workspace):
    # one solved update, then 15 that stop after one iteration (max iterations reached: a fallback
    # each): the platform's acceleration follows the solved plan's piecewise-linear acceleration at
    # every update instant, into its coarse steps (from the 11th), to round-off of the exact
    # integrator (1e-12 of the acceleration scale)
    model = VestibularModel()
    period = 5 * H
    mpc = cm.MPCCueing(workspace, DETERMINISTIC, model, period)
    stim = np.array([1.0, -0.5, 0.8, math.radians(5.0), 0.0, 0.0])
    x_air = np.zeros(model.discrete(H).a.shape[0])
    z = np.zeros(mpc.nz)
    jerk, (ok, info) = mpc.step(z, x_air, stim)
    assert ok
    plan_t, plan_a = mpc._plan_t.copy(), mpc._plan_a.copy()
    z = mpc.a0 @ z + mpc.b0 @ jerk
    mpc.solver.update_settings(max_iter=1)
    for k in range(1, 16):
        jerk, (ok, info) = mpc.step(z, x_air, stim)
        assert not ok and info.status == "maximum iterations reached"
        z = mpc.a0 @ z + mpc.b0 @ jerk
        expected = [np.interp((k + 1) * period, plan_t, plan_a[:, d]) for d in range(6)]
        np.testing.assert_allclose(
            z[2 : cm.NPLAT : 3], expected, rtol=0, atol=1e-12 * np.abs(plan_a).max()
        )
    # and the cabin stays inside the plan's pose bounds (the plan was feasible; D less its margin)
    assert np.all(np.abs(z[0 : cm.NPLAT : 3]) <= mpc.lim * (1 + 1e-2))


@pytest.mark.slow
def test_mpc_reports_its_bounded_update_times(workspace):
    # offline the iteration bound alone stops OSQP (no wall-clock budget applies, and the run says
    # so); the run reports the distribution of the update times, wall and CPU, and of the
    # iterations, and the solver's statuses (no wall-clock assertion: timing is benchmarked)
    motion = synthetic(2.0, f=lambda t: np.outer(t >= 0.5, [0.5, 0.5, 0.0]))
    res = cu.cue("mpc", motion, workspace)
    i = res.info
    assert (
        not i["wall_clock_budget_applied"]
        and i["wall_clock_budget_s"] is None
        and i["updates_over_budget"] is None
    )
    assert (
        i["iteration_limit"] == cm.MPCParams().max_iter
        and i["updates"] == len(res.solve_times) == 51
    )
    assert (
        i["solve_time_mean_s"]
        <= i["solve_time_p99_s"]
        <= i["solve_time_max_s"]
        == res.solve_times.max()
    )
    assert 0 < i["update_cpu_mean_s"] <= i["update_cpu_p99_s"] <= i["update_cpu_max_s"]
    assert 1 <= i["iterations_mean"] <= i["iterations_max"] <= i["iteration_limit"]
    assert sum(i["solver_status"].values()) == i["updates"] and i["fallbacks"] <= i["updates"]


def test_mpc_offline_repeats_exactly_whatever_its_wall_clock_budget(workspace):
    # a budget of 1 µs per update would stop every solve at its first check if it applied: offline
    # it does not, so the plans are those of no budget at all, bit for bit (the iterations alone
    # decide; a loaded machine gives the same plans); in real time it applies, is recorded, and the
    # updates it cuts short fly the previous plan
    motion = synthetic(2.0, f=lambda t: np.outer(t >= 0.5, [0.5, -0.5, 0.0]))
    tiny = dataclasses.replace(DETERMINISTIC, solve_budget=1e-6 / DETERMINISTIC.period)
    a, b = cu.cue("mpc", motion, workspace, tiny), cu.cue("mpc", motion, workspace, DETERMINISTIC)
    for name in ("t", "c", "cd", "cdd"):
        np.testing.assert_array_equal(getattr(a.knots, name), getattr(b.knots, name))
    assert a.info["fallbacks"] == 0 and not a.info["wall_clock_budget_applied"]
    live = cu.cue("mpc", motion, workspace, tiny, realtime=True).info
    assert live["wall_clock_budget_applied"] and live["wall_clock_budget_s"] == pytest.approx(1e-6)
    assert live["updates_over_budget"] == live["updates"] and live["fallbacks"] > 0
    assert live["solver_status"].get("run time limit reached", 0) > 0


def unconstrained_closed_loop(mpc) -> np.ndarray:
    """The platform's update map z⁺ = A_cl z of the receding-horizon MPC without constraints and
    with the aircraft at trim: U* = −H⁻¹ q_z z (the QP's minimizer), the first period's jerk (U*_0 −
    a_now)/τ flown exactly."""
    gain = -np.linalg.solve(mpc.hessian, mpc.q_z)[: cm.NDOF]
    acc_now = np.zeros((cm.NDOF, mpc.nz))
    acc_now[np.arange(cm.NDOF), np.arange(2, cm.NPLAT, 3)] = 1.0
    return mpc.a0 + mpc.b0 @ (gain - acc_now) / mpc.period


def test_mpc_has_no_ringing_mode_at_half_its_update_rate(workspace):
    # the plan's acceleration is piecewise linear: an acceleration that alternates from one knot to
    # the next moves no velocity or position at the knots, and split as a_y = h φ̈ not even the
    # head's specific force, so only the acceleration and jerk weights damp it. Every pole of the
    # unconstrained loop whose frequency exceeds a quarter of the update rate (|arg λ| > π/2) must
    # have |λ| ≤ 0.25: such a mode loses 12 dB per update, so a gust does not ring at 12.5 Hz into
    # the next second (a jerk weight of 0.001 left real poles at −0.80, −0.63, −0.54)
    mpc = cm.MPCCueing(workspace, DETERMINISTIC, VestibularModel(), 5 * H)
    lam = np.linalg.eigvals(unconstrained_closed_loop(mpc))
    fast = lam[np.abs(np.angle(lam)) > math.pi / 2]
    assert np.all(np.abs(fast) <= 0.25), np.sort_complex(fast)[:4]
    assert np.all(
        np.abs(lam) < 1.0
    )  # and the loop is stable (the washout brings the platform home)
