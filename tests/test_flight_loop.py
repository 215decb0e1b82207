"""The closed loop on the MuJoCo plant: A(q), rest-length writes, the elevator onset, leaving D."""

import math

import numpy as np
import pytest

from tensegrity_mj.loop.reference import Domain
from tensegrity_mj.model.design import Design
from tensegrity_mj.plants.mujoco_plant import MujocoPlant
from tensegrity_mj.studies.experiments import run_experiment

EPS = np.finfo(float).eps


@pytest.fixture(scope="module")
def plant():
    return MujocoPlant(Design.paper())


@pytest.mark.slow
def test_mujoco_jacobian_in_paper_coordinates_matches_finite_differences(plant):
    # A(q) from ten_J and Ω against central differences of MuJoCo's own tendon lengths in q:
    # truncation h²·l'''/6 ~ 1e-10 at h = 1e-5, rounding ε·l/h ~ 1e-10: tolerance 1e-8.
    q = np.array([math.radians(303.0), 0.05, -0.04, 0.1, -0.08, 3.4])
    plant.reset(q, np.zeros(6))
    a = plant.read().jacobian
    h = 1e-5
    fd = np.empty((6, 12))
    for m in range(6):
        dq = np.zeros(6)
        dq[m] = h
        plant.reset(q + dq, np.zeros(6))
        lp = plant.read().lengths
        plant.reset(q - dq, np.zeros(6))
        fd[m] = (lp - plant.read().lengths) / (2 * h)
    np.testing.assert_allclose(a, fd, atol=1e-8)


def test_state_round_trip_in_paper_coordinates(plant):
    q = np.array([math.radians(301.0), 0.1, -0.2, 0.3, -0.1, 3.3])
    qd = np.array([0.2, -0.1, 0.3, 0.05, -0.02, 0.1])
    plant.reset(q, qd)
    r = plant.read()
    np.testing.assert_allclose(r.q, q, atol=100 * EPS * 4)
    np.testing.assert_allclose(r.qd, qd, atol=100 * EPS)


@pytest.fixture(scope="module")
def elevator_onset():
    # the onset the paper studies: command at 0.5 s, the first second after it (passive
    # diagonals 11 and 8 go slack at 1.94 s, just before the dive leaves D at 2.04 s)
    return run_experiment("elevator", duration=1.5)


@pytest.mark.slow
def test_elevator_onset_tracks_without_slack_and_within_the_guarantee(elevator_onset):
    r = elevator_onset.result
    s = elevator_onset.summary()
    assert s["stop_reason"] is None and len(r.t) == 1501
    assert s["slack_events"] == [] and s["min_tension"] > 0
    # eq 39 from rest at q_g (q̃0 = 0, q̃̇0 = 0): ‖q̃(t)‖ ≤ r for all t
    assert s["guarantee_holds"] and s["max_tracking_error"] <= 0.2
    assert s["min_bar_distance"] > 2 * Design.paper().bar_radius
    # the heave acceleration — the dominant channel — is tracked to a few per cent of its peak
    assert s["rms_accel_error_relative"]["Z"] < 0.05


def test_rest_length_written_each_step_is_eq38(elevator_onset):
    # re-run a few steps by hand and compare with what MuJoCo holds after the write
    exp = elevator_onset
    r = exp.result
    k = Design.paper().stiffness
    idx = np.array(exp.active) - 1
    # T = (k/l_r)(l − l_r) for the recorded rest lengths reproduces the requested tensions where
    # positive
    lengths = r.tensions[:, idx] * r.rest_lengths[:, idx] / k + r.rest_lengths[:, idx]
    expected_rest = k * lengths / (k + np.maximum(r.requested_tensions, 0.0))
    np.testing.assert_allclose(r.rest_lengths[:, idx], expected_rest, rtol=1e-12)
    plant = MujocoPlant(Design.paper())
    plant.reset_keyframe("equilibrium")
    rest = np.linspace(2.7, 2.8, 12)
    plant.set_tendons(rest, k / rest)
    np.testing.assert_array_equal(plant.model.tendon_lengthspring[:, 1], rest)
    np.testing.assert_array_equal(plant.model.tendon_lengthspring[:, 0], 0.0)
    np.testing.assert_array_equal(plant.model.tendon_stiffness, k / rest)


@pytest.mark.slow
def test_run_pushed_out_of_the_domain_stops_with_the_reason():
    # the elevator dive leaves D (Z_g − b/3) a little after 2 s; a 3 s run must stop there
    exp = run_experiment("elevator", duration=3.0)
    s = exp.summary()
    assert s["left_domain_at"] is not None and 1.5 < s["left_domain_at"] < 3.0
    assert "left the design domain D in Z" in s["stop_reason"]
    assert exp.result.t[-1] < s["left_domain_at"]


def test_domain_is_the_papers_box():
    d = Domain.paper(np.array([math.radians(302.2), 0, 0, 0, 0, 3.46]), 3.33)
    assert (
        d.violation(np.array([math.radians(302.2 + 29.9), 0.5, -0.5, 1.1, -1.1, 3.46 + 1.1]))
        is None
    )
    assert d.violation(np.array([math.radians(302.2), 0, 0, 0, 1.12, 3.46])) == 4


@pytest.mark.slow
def test_same_controller_flies_the_analytic_plant_and_agrees_with_mujoco():
    # 0.8 s of the elevator onset (command at 0.5 s) on both plants with the same controller
    mj = run_experiment("elevator", duration=0.8)
    an = run_experiment("elevator", backend="analytic", variant="rigid", duration=0.8)
    assert an.summary()["guarantee_holds"] and an.summary()["slack_events"] == []
    # MuJoCo's RK4 at dt = 1 ms on modes up to ω = 15.2 rad/s errs by ≲ (ω dt)^4 ≈ 5e-8 of the
    # excursion (< 0.05 here) and the analytic plant by its rtol 1e-10 of |q| ≲ 6: bound 1e-8
    dq = np.abs(mj.result.q - an.result.q).max()
    assert dq < 1e-8
    np.testing.assert_allclose(mj.result.rest_lengths, an.result.rest_lengths, atol=1e-8)


@pytest.mark.slow
def test_paper_variant_closed_loop_holds_the_guarantee():
    s = run_experiment("elevator", backend="analytic", variant="paper", duration=0.8).summary()
    assert s["guarantee_holds"] and s["slack_events"] == []
    assert s["q_g"]["psi_deg"] == pytest.approx(302.2, abs=0.05)  # the paper's eq 54
