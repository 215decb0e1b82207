"""The server's pieces without sockets: the streaming cueing (fly's), the gap fade, the record."""

import math

import numpy as np
import pytest

from tensegrity_mj.flight import cueing as cu
from tensegrity_mj.flight.sources import AircraftMotion
from tensegrity_mj.live.record import Ring, SessionRecord
from tensegrity_mj.live.server import FADE_S, GapFade, build_platform, make_stepper

G = 9.81
H = 0.008  #: fly's aircraft sample period for the paper's 1 ms plant step
EPS = 2.0**-52


@pytest.fixture(scope="module")
def platform():
    from tensegrity_mj.control import ACTIVE_SADDLES
    from tensegrity_mj.model.design import Design

    return build_platform(Design.paper(), "mujoco", ACTIVE_SADDLES)


def _motion(stimulus: np.ndarray, dt: float) -> AircraftMotion:
    """An AircraftMotion whose stimulus (f − f(0) + g e3, ω) is ``stimulus`` (N, 6), f(0) = g e3."""
    n = len(stimulus)
    z = np.zeros((n, 3))
    return AircraftMotion(
        "test",
        "test",
        dt,
        dt * np.arange(n),
        stimulus[:, :3].copy(),
        stimulus[:, 3:].copy(),
        z,
        z,
        z,
        z,
        z,
        z,
        {},
        {},
    )


def _stimulus(n: int, dt: float) -> np.ndarray:
    """A manoeuvre-like stimulus: steps and sines on every channel, from the trim (f = g e3)."""
    t = dt * np.arange(n)
    on = (t >= 0.5).astype(float)
    s = np.zeros((n, 6))
    s[:, 0] = 1.5 * on * np.sin(0.7 * t)
    s[:, 1] = -0.8 * on + 0.3 * np.sin(2.1 * t) * on
    s[:, 2] = G + 2.0 * on * np.sin(1.3 * t)
    s[:, 3:] = np.outer(on * np.sin(1.1 * t), [0.2, -0.1, 0.15])
    return s


def test_classical_washout_streams_the_batch_filters(platform):
    # one stimulus row at a time, the classical washout returns exactly the samples cue_classical
    # computes (which it then places one period later, as knot k + 1). The stream sums the six
    # filters' products in one block-diagonal product (a different rounding order): per sample ≤ 30
    # terms, so ≤ 30 ε of the state's scale, carried by the stable recursion with gain ≤ 1/(1 −
    # e^(−ω_b H)) ≈ 510 for the slowest pole ω_b ≥ 0.2468 rad/s: ≤ 1.6e4 ε ≈ 3.4e-12 of each
    # output's scale
    ws = platform.workspace
    stim = _stimulus(int(20.0 / H), H)
    batch = cu.cue_classical(_motion(stim, H), ws)
    wash = cu.ClassicalWashout(ws, H)
    out = np.array([np.stack(wash.update(row)) for row in stim])  # (N, 3, 6)
    for i, knots in enumerate((batch.knots.c, batch.knots.cd, batch.knots.cdd)):
        scale = np.abs(knots).max(axis=0)
        assert scale.min() > 0
        np.testing.assert_allclose(out[:, i], knots[1:], rtol=0, atol=1.6e4 * EPS * scale.max())
    wash.reset()
    np.testing.assert_allclose(np.stack(wash.update(stim[0])), out[0], rtol=0, atol=0)


def test_classical_feed_flies_each_packet_from_the_next_step(platform):
    from tensegrity_mj.live.cueing_feed import ClassicalFeed

    ws, dt = platform.workspace, 0.001
    feed, wash = ClassicalFeed(ws, dt), cu.ClassicalWashout(ws, dt)
    stim = _stimulus(600, dt)
    fresh = {100: 7, 101: None, 350: 9}  # arrivals (ns) of packets held at those steps, taken once
    for k, row in enumerate(stim):
        desired, used = feed.step(k, row, lambda k=k: fresh.get(k))
        q, qd, qdd = ws.to_paper(*wash.update(row))
        assert desired.t == k * dt and used == ([fresh[k]] if fresh.get(k) is not None else [])
        np.testing.assert_array_equal(desired.q, q)
        np.testing.assert_array_equal(desired.qdd, qdd)


def test_gap_fade_is_a_half_cosine_without_steps():
    dt = 0.001
    fade = GapFade(FADE_S, dt)
    n = int(round(FADE_S / dt))
    up = np.array([fade.update(True) for _ in range(n + 5)])
    down = np.array([fade.update(False) for _ in range(n + 5)])
    p = np.minimum(1.0, dt / FADE_S * np.arange(1, n + 6))
    np.testing.assert_allclose(
        up, 0.5 * (1 - np.cos(math.pi * p)), rtol=0, atol=1e-12
    )  # p summed n times
    assert (
        up[n - 1] == pytest.approx(1.0, abs=1e-12)
        and np.all(up[n:] == 1.0)
        and np.all(down[n:] == 0.0)
    )
    # |dw/dp| = (π/2) sin πp ≤ π/2: no step, and the slope starts and ends at 0 (C¹ at both ends)
    steps = np.abs(np.diff(np.concatenate([[0.0], up, down])))
    assert steps.max() <= math.pi / 2 * dt / FADE_S * (1 + 1e-9)
    assert steps[0] < 1e-5 and abs(up[n - 1] - up[n - 2]) < 1e-5


def test_ring_keeps_the_latest_rows_in_order():
    ring = Ring(5, {"x": ((2,), float, np.nan), "k": ((), np.int64, -1)})
    assert ring.ordered("x").shape == (0, 2)
    for r in range(13):
        ring.put(r, {"x": [r, -r], "k": r})
    assert ring.kept() == (8, 13)
    np.testing.assert_array_equal(ring.ordered("k"), np.arange(8, 13))
    np.testing.assert_array_equal(ring.view("x", 9, 12)[:, 0], [9, 10, 11])  # across the wrap


def test_session_record_is_a_window_with_totals_over_everything(platform):
    # 300 steps at rest with a window of 100: the run file's arrays are the last 100 rows, the
    # totals (steps, duration, least tension, workspace use) and the faults cover all 300
    from tensegrity_mj.control import DesiredState

    z = np.zeros(6)
    stepper = make_stepper(platform, keep=100)
    rec = SessionRecord(stepper, platform.workspace, window_rows=100, sample_every=8)
    dt = stepper.dt
    for k in range(300):
        stepper.step(DesiredState(k * dt, platform.q_g, z, z))
        rec.put_step(k, {"stimulus": [0.0, 0.0, G, 0.0, 0.0, 0.0], "stimulus_weight": 0.0})
        if k % 37 == 0:
            rec.flush()
    a, totals = rec.arrays(), rec.totals()
    assert totals["steps"] == 300 and totals["rows_recorded"] == 100 and len(a["t"]) == 100
    np.testing.assert_allclose(a["t"], dt * np.arange(200, 300), rtol=0, atol=1e-12)
    assert totals["duration_flown"] == pytest.approx(299 * dt, abs=1e-12)
    assert totals["min_tension"] == pytest.approx(
        np.nanmin(a["tensions"]), rel=1e-3
    )  # at rest: all alike
    np.testing.assert_array_equal(a["sample_t"], a["t"][a["t"] * 1000 % 8 < 0.5])  # every 8th row
    assert (
        len(a["sample_t"]) == len(a["simulator_stimulus"]) == 13
    )  # ceil(100 / 8) + 1 slots, 13 in it
    # at rest in its equilibrium the pilot feels 1 g up and nothing else: both perceive the same
    np.testing.assert_allclose(
        a["simulator_stimulus"], np.tile([0, 0, G, 0, 0, 0], (13, 1)), atol=1e-6
    )
    perceived = rec.perceived()
    assert set(perceived) == {
        "specific_force_x",
        "specific_force_y",
        "specific_force_z",
        "angular_velocity_x",
        "angular_velocity_y",
        "angular_velocity_z",
    }
    assert max(m["rmse"] for m in perceived.values()) < 1e-5


def test_mpc_feed_flies_the_plan_of_fly_s_mpc(platform):
    # the feed's updates against cue_mpc on the same 1 ms grid. The feed plans update j from τ_j − L
    # (the lead L, half the period), predicting the aircraft's vestibular state to τ_j with the
    # stimulus then held; with a stimulus that only changes at τ_j − L it is held exactly, so both
    # give OSQP the same problem (to the rounding of e^(AL) against (e^(A dt))^L, ~1e-15) from the
    # same warm start: without a wall-clock limit (iteration counts alone decide) the same plan, to
    # ~1e-9 of its scale (OSQP's iterations amplify the ~1e-15 differences by its conditioning, far
    # below its own 1e-3 tolerance). Between updates the feed flies the constant-jerk cubic, which
    # fly's quintic interpolation of the knots reproduces.
    from tensegrity_mj.flight.cueing_mpc import MPCParams, cue_mpc
    from tensegrity_mj.live.cueing_feed import MPCFeed

    ws, dt = platform.workspace, 0.001
    params = MPCParams(solve_budget=0.0)
    feed = MPCFeed(ws, dt, params, time_limit=0.0)
    m, lead = feed.steps_per_update, feed.lead
    assert (m, lead, feed.budget_s) == (40, 20, 0.02)
    n = 30 * m
    rng = np.random.default_rng(4)
    stim = np.tile([0.0, 0.0, G, 0.0, 0.0, 0.0], (n, 1))
    for j in range(1, n // m + 1):  # a new value from τ_j − L on
        stim[j * m - lead :] = [
            *rng.normal(0, 1.0, 2),
            G + rng.normal(0, 1.0),
            *rng.normal(0, 0.1, 3),
        ]
    batch = cue_mpc(_motion(stim, dt), ws, params)
    feed.start()
    try:
        desired = [feed.step(k, stim[k], lambda: None)[0] for k in range(n)]
    finally:
        feed.close()
    t, c, cd, cdd = cu.sample_knots(batch.knots, dt, (n - 1) * dt)
    q, qd, qdd = ws.to_paper(c, cd, cdd)
    for name, ref in (("q", q), ("qd", qd), ("qdd", qdd)):
        got = np.array([getattr(d, name) for d in desired])
        scale = np.abs(ref - (ws.q_g if name == "q" else 0)).max()
        assert scale > 0
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-9 * scale, err_msg=name)
    info = feed.info()
    assert info["updates"] == n // m and info["fallbacks"] == 0 and info["updates_late"] >= 0
