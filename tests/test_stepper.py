"""The closed loop as a stepper: a causal feed, a bounded record, states between rows, bad input."""

import numpy as np
import pytest

from tensegrity_mj.compiled.closed_loop import run_cabins
from tensegrity_mj.control import DesiredState
from tensegrity_mj.errors import TensegrityError
from tensegrity_mj.loop.monitors import Domain
from tensegrity_mj.loop.stepper import Stepper
from tensegrity_mj.plants import make_plant
from tensegrity_mj.studies import experiments as ex
from tensegrity_mj.studies.cued_flight import _paced
from tests.test_faults import Q_G, ScriptedPlant


def _same(a, b):
    """Two RunResults equal bit for bit: every array, the faults and the stop reason."""
    for name, x in a.arrays().items():
        np.testing.assert_array_equal(x, b.arrays()[name], err_msg=name)
    assert [f.as_dict() for f in a.faults] == [
        f.as_dict() for f in b.faults
    ] and a.stop_reason == b.stop_reason


def _cabins(setup, n):
    plants = [make_plant("mujoco", setup.design) for _ in range(n)]
    for p in plants:
        p.reset_equilibrium()
    return plants


def test_a_causal_feed_flies_what_the_whole_track_flies():
    # two cabins; the second's D ends 2 mm above q_g in Z, so its desired motion (the elevator's
    # dive) leaves it and its run stops there, unflown
    s = ex.prepare_run("elevator", duration=1.0)
    narrow = Domain(s.domain.lower, np.r_[s.domain.upper[:5], s.q_g[5] + 2e-3])
    kw = dict(bar_diameter=2 * s.nominal.bar_radius)
    whole = run_cabins(
        _cabins(s, 2),
        s.paper_controller(),
        s.desired,
        [s.domain, narrow],
        t_end=1.0,
        fast=False,
        **kw,
    )
    plants = _cabins(s, 2)
    stepper = Stepper(plants, s.paper_controller(), [s.domain, narrow], **kw)
    stepper.reset()  # no size given: the record grows as the rows come
    t, q, qd, qdd = s.desired
    for i in range(
        len(t)
    ):  # one state per period, each a fresh copy (nothing of the track is kept)
        stepper.step(DesiredState(float(t[i]), q[i].copy(), qd[i].copy(), qdd[i].copy()))
    for s_, r in enumerate(whole):
        _same(stepper.result(s_), r)
    assert stepper.live.tolist() == [
        True,
        False,
    ] and "left the design domain D in Z" in stepper.stop_reason(1)
    assert stepper.faults(1)[-1].kind == "desired_left_domain" and len(whole[1].t) < len(whole[0].t)
    # each plant stands where its last row was recorded (its last command written, not flown)
    for s_, r in enumerate(whole):
        np.testing.assert_array_equal(plants[s_].read().q, r.q[-1])


def test_a_bounded_record_keeps_the_latest_rows_and_sees_every_fault():
    # the elevator's dive: slack tendons late in the run, then the desired motion leaves D
    s = ex.prepare_run("elevator", duration=2.2)
    kw = dict(bar_diameter=2 * s.nominal.bar_radius)
    full = run_cabins(
        _cabins(s, 1), s.paper_controller(), s.desired, [s.domain], t_end=2.2, fast=False, **kw
    )[0]
    stepper = Stepper(_cabins(s, 1), s.paper_controller(), [s.domain], keep=50, **kw)
    stepper.reset()
    for i in range(len(s.desired[0])):
        if not stepper.step(s.desired_state(i))[0]:
            break
    kept = stepper.result()
    assert len(kept.t) == 50 and [f.kind for f in full.faults].count("slack") >= 2
    for name, x in kept.arrays().items():
        np.testing.assert_array_equal(x, full.arrays()[name][-50:], err_msg=name)
    assert [f.as_dict() for f in kept.faults] == [f.as_dict() for f in full.faults]
    last = stepper.latest()
    np.testing.assert_array_equal(last["q"], full.q[-1])
    assert last["t"] == full.t[-1]


def test_inspect_sees_the_new_state_as_the_next_row_will():
    # the scripted plant leaves D (X beyond b/3) from its 5th step on
    plant = ScriptedPlant("leave_domain", at=5)
    ctrl = ex.RobustTracker(
        ex.ControllerParams.paper(),
        (1, 2, 3, 4, 5, 6),
        plant.jac[:, :6] @ np.full(6, 500.0),
        5000.0,
    )
    domain = Domain.paper(Q_G, 3.33)
    stepper = Stepper(
        [plant],
        ctrl,
        [domain],
        bar_diameter=0.1,
        passive_rest_lengths=np.full(12, 2.8),
        stiffness=5000.0,
    )
    stepper.reset()
    desired = DesiredState(0.0, Q_G, np.zeros(6), np.zeros(6))
    for k in range(5):
        stepper.step(DesiredState(k * plant.dt, desired.q, desired.qd, desired.qdd))
        assert not stepper.inspect().faults
    stepper.advance()  # now at t_5, outside D: seen before the row there is recorded ...
    seen = stepper.inspect()
    assert [f.kind for f in seen.faults] == ["state_left_domain"] and seen.t == pytest.approx(
        5 * plant.dt
    )
    assert stepper.faults() == []
    stepper.step(
        DesiredState(5 * plant.dt, desired.q, desired.qd, desired.qdd)
    )  # ... and then in the row
    # (where the new command, far off its desired pose, also asks some tendons to go slack)
    in_row = [f.as_dict() for f in stepper.faults() if f.kind != "slack"]
    assert in_row == [f.as_dict() for f in seen.faults]


def test_paced_flights_fly_the_reference_loop():
    s = ex.prepare_run("elevator", duration=0.2)
    loop = dict(
        passive_rest_lengths=s.passive_rest_lengths,
        stiffness=s.stiffness,
        bar_diameter=2 * s.nominal.bar_radius,
    )
    paced, info = _paced(s.plant, s.tracker, s.desired, s.domain, loop, 0.2, chunk=0.05)
    s.plant.reset_equilibrium()
    ref = run_cabins([s.plant], s.tracker, s.desired, [s.domain], t_end=0.2, fast=False, **loop)[0]
    _same(paced, ref)
    assert info["chunks"] == 5 and 0 <= info["late_chunks"] <= 5  # 201 rows in 50-step pieces


def test_bad_input_is_a_one_line_error():
    s = ex.prepare_run("elevator", duration=0.05)
    kw = dict(bar_diameter=0.1)
    with pytest.raises(TensegrityError, match="appears twice"):
        Stepper([s.plant, s.plant], s.paper_controller(), [s.domain] * 2, **kw)
    with pytest.raises(TensegrityError, match="need as many domains"):
        Stepper([s.plant], s.paper_controller(), [s.domain] * 2, **kw)
    with pytest.raises(TensegrityError, match="keep must be"):
        Stepper([s.plant], s.paper_controller(), [s.domain], keep=0, **kw)
    with pytest.raises(TensegrityError, match="on_fault"):
        Stepper([s.plant], s.paper_controller(), [s.domain], on_fault="ignore", **kw)
