"""The Stewart platform's leg servo in closed loop: tracking, the legs' limits as faults, the
loop's two paths."""

import math

import numpy as np
import pytest

from tensegrity_mj.errors import ControllerError
from tensegrity_mj.loop.monitors import Domain
from tensegrity_mj.model.design import Design
from tensegrity_mj.stewart.control import LegCommand, LegServo, ServoGains, leg_space_inertia
from tensegrity_mj.stewart.loop import run_stewart
from tensegrity_mj.stewart.monitors import LEG_FAULT_KINDS, LegRows, detect_leg_faults
from tensegrity_mj.stewart.plant import StewartPlant


@pytest.fixture(scope="module")
def plant():
    return StewartPlant(Design.paper())


@pytest.fixture
def servo(plant):
    plant.reset_equilibrium()
    return LegServo(plant.geometry, plant.limits)


def excursion(plant, amplitude, duration=2.0, kind="out-and-back"):
    """q^d = home + amplitude · s(t), s = (1 − cos 2πt/T)/2 (out and back in T), and its
    derivatives."""
    n = int(round(duration / plant.dt)) + 1
    t = np.arange(n) * plant.dt
    w = 2 * math.pi / duration
    s, sd, sdd = (1 - np.cos(w * t)) / 2, w * np.sin(w * t) / 2, w * w * np.cos(w * t) / 2
    a = np.asarray(amplitude, dtype=float)
    return t, plant.geometry.home + np.outer(s, a), np.outer(sd, a), np.outer(sdd, a)


def test_gains_put_the_slowest_mode_at_the_bandwidth(plant):
    k = ServoGains.for_geometry(plant.geometry)
    mu = np.linalg.eigvalsh(leg_space_inertia(plant.geometry))
    w = np.sqrt(k.stiffness / mu)  # the leg-space modes near home
    assert w.min() == pytest.approx(2 * math.pi * 5.0, rel=1e-12)
    assert (k.damping / (2 * np.sqrt(k.stiffness * mu)) >= 1.0 - 1e-12).all()  # none underdamped
    assert (
        k.damping / mu.min() * plant.dt < 0.5
    )  # fastest pole × dt, inside the explicit loop's limit 2


def test_tracks_a_smooth_two_second_excursion(plant, servo):
    """All six coordinates at once (10°, 8°, −8°, 0.2 m, −0.2 m, 0.15 m out and back in 2 s).

    Tolerance from the servo's bandwidth: a leg servo with natural frequency ω_n lags an
    acceleration it does not anticipate by a/ω_n². The feedforward anticipates the cabin's; what
    it leaves out is the legs' own inertia, at most their share of the moving mass,
    ρ = 6 m_leg / (M_t + 6 m_leg) (0.36 here). So |L − L^d| ≤ ρ max|L̈^d| / ω_n² (0.69 mm; without
    the inertial feedforward the error would be ≈ 2 mm). The pose error follows through A⁻ᵀ, plus
    the connects' sag (≤ 0.1 mm, test_stewart_model)."""
    t, q, qd, qdd = excursion(
        plant, [math.radians(10), math.radians(8), math.radians(-8), 0.2, -0.2, 0.15]
    )
    run = run_stewart(plant, servo, (t, q, qd, qdd), t_end=t[-1])
    assert run.stop_reason is None and run.faults == []
    g, d = plant.geometry, plant.design
    lengths, rates, _ = servo.references(q, qd, qdd)
    accel = np.abs(np.gradient(rates, plant.dt, axis=0)).max()  # second-order differences of L̇^d
    rho = 6 * g.legs.mass / (d.mass + 6 * g.legs.mass)
    tol = rho * accel / servo.gains.natural_frequency**2
    assert np.abs(run.leg_lengths - lengths).max() <= tol
    a_inv_t = (
        np.abs(np.linalg.inv(np.swapaxes(g.leg_jacobian(q), -1, -2))).sum(axis=-1).max()
    )  # ‖A⁻ᵀ‖∞
    assert np.abs(run.q - q).max() <= a_inv_t * tol + 1e-4
    assert (
        np.abs(run.leg_forces).max() < plant.limits.force
        and np.abs(run.leg_rates).max() < plant.limits.speed
    )


def test_whole_track_references_are_the_per_step_controller(plant, servo):
    """The loop computes the servo's references for the whole track at once; a plain callable gets
    one DesiredState per step. Same law, same numbers (vectorised vs one row: rounding, 1e-9)."""
    t, q, qd, qdd = excursion(plant, [0.05, 0.0, 0.03, 0.05, 0.0, -0.05], duration=0.3)
    fast = run_stewart(plant, servo, (t, q, qd, qdd), t_end=t[-1])
    plant.reset_equilibrium()
    plain = run_stewart(plant, lambda r, desired: servo(r, desired), (t, q, qd, qdd), t_end=t[-1])
    for name in ("q", "qd", "leg_lengths", "leg_forces", "requested_forces"):
        np.testing.assert_allclose(getattr(fast, name), getattr(plain, name), rtol=0, atol=1e-9)


def kinds(run):
    return [f.kind for f in run.faults]


def test_overstroke_is_a_leg_stroke_fault_when_the_legs_reach_the_end(plant, servo):
    """Heave up 0.55 m (the range ends at +0.497 m): every leg passes L_max, reported once each, in
    leg order, when it passes (within the servo's lag, a few ms, of the desired legs' crossing)."""
    t, q, qd, qdd = excursion(plant, [0, 0, 0, 0, 0, 0.55])
    run = run_stewart(plant, servo, (t, q, qd, qdd), t_end=t[-1])
    stroke = [f for f in run.faults if f.kind == "leg_stroke"]
    assert [f.detail.split()[1] for f in stroke[:6]] == ["1", "2", "3", "4", "5", "6"]
    assert all("> L_max" in f.detail for f in stroke[:6])
    crossing = t[np.argmax(plant.geometry.leg_lengths(q)[:, 0] > plant.limits.length_max)]
    assert abs(stroke[0].time - crossing) < 0.02
    # the legs come back within the stroke: no second report of the same legs
    assert len(stroke) == 6 and run.stop_reason is None


def test_fast_yaw_is_a_leg_speed_fault(plant, servo):
    """Yaw ±5° at 12 rad/s: 60 °/s, half again the datasheet's 40 °/s that sizes the speed limit."""
    n = 1001
    t = np.arange(n) * plant.dt
    w, a = 12.0, math.radians(5.0)
    q = np.tile(plant.geometry.home, (n, 1))
    qd, qdd = np.zeros((n, 6)), np.zeros((n, 6))
    q[:, 0], qd[:, 0], qdd[:, 0] = (
        a * np.sin(w * t),
        a * w * np.cos(w * t),
        -a * w * w * np.sin(w * t),
    )
    run = run_stewart(plant, servo, (t, q, qd, qdd), t_end=t[-1])
    assert "leg_speed" in kinds(run) and set(kinds(run)) <= {"leg_speed", "leg_force"}
    assert np.abs(run.leg_rates).max() > plant.limits.speed


def test_violent_heave_is_a_leg_force_fault_and_the_force_is_clamped(plant, servo):
    """Heave ±0.1 m at 13 rad/s: 1.7 g, beyond the ±0.6 g that sizes the force limit."""
    n = 801
    t = np.arange(n) * plant.dt
    w, a = 13.0, 0.1
    q = np.tile(plant.geometry.home, (n, 1))
    qd, qdd = np.zeros((n, 6)), np.zeros((n, 6))
    q[:, 5] += a * np.sin(w * t)
    qd[:, 5], qdd[:, 5] = a * w * np.cos(w * t), -a * w * w * np.sin(w * t)
    run = run_stewart(plant, servo, (t, q, qd, qdd), t_end=t[-1])
    force = [f for f in run.faults if f.kind == "leg_force"]
    assert force and "clamped" in force[0].detail
    assert np.nanmax(np.abs(run.requested_forces)) > plant.limits.force
    assert np.abs(run.leg_forces).max() == pytest.approx(plant.limits.force, rel=1e-12)


def test_on_fault_stop_ends_the_run_at_the_first_fault(plant, servo):
    t, q, qd, qdd = excursion(plant, [0, 0, 0, 0, 0, 0.55])
    run = run_stewart(plant, servo, (t, q, qd, qdd), t_end=t[-1], on_fault="stop")
    assert run.faults and run.faults[0].kind == "leg_stroke"
    assert run.t[-1] == run.faults[0].time and run.stop_reason.startswith(
        "stopped on fault: leg_stroke"
    )


def test_the_domain_ends_the_run_where_the_desired_motion_leaves_it(plant, servo):
    t, q, qd, qdd = excursion(plant, [0, 0, 0, 0.1, 0, 0])
    home = plant.geometry.home
    box = Domain(home - np.array([1, 1, 1, 1, 0.05, 1]), home + np.array([1, 1, 1, 0.05, 1, 1]))
    run = run_stewart(plant, servo, (t, q, qd, qdd), t_end=t[-1], domain=box)
    assert run.faults[-1].kind == "desired_left_domain" and "in X" in run.stop_reason
    assert run.t[-1] < t[np.argmax(q[:, 3] > home[3] + 0.05)]
    assert "state_left_domain" not in kinds(
        run
    )  # the cabin follows the desired motion, a step behind


def test_a_controller_that_returns_no_leg_command_is_refused(plant):
    t, q, qd, qdd = excursion(plant, np.zeros(6), duration=0.01)
    with pytest.raises(ControllerError, match="expected a LegCommand"):
        run_stewart(plant, lambda r, d: (np.ones(12), np.ones(12)), (t, q, qd, qdd), t_end=t[-1])
    with pytest.raises(ControllerError, match="6 finite numbers"):
        run_stewart(
            plant, lambda r, d: LegCommand(np.full(6, np.nan)), (t, q, qd, qdd), t_end=t[-1]
        )


def test_monitors_report_each_limit_when_it_starts(plant):
    """Rows built to cross each limit once, clear, and cross again: one fault per start."""
    lim = plant.limits
    n = 6
    mid = 0.5 * (lim.length_min + lim.length_max)
    rows = LegRows(
        np.arange(n) * 0.1,
        np.full((n, 6), mid),
        np.zeros((n, 6)),
        np.zeros((n, 6)),
        np.zeros((n, 6, 2)),
        np.zeros((n, 6)),
        np.full((n, 15), 1.0),
    )
    rows.lengths[1, 2] = lim.length_max + 1e-6  # leg 3 over its stroke at row 1 …
    rows.lengths[3, 2] = lim.length_max + 1e-6  # … and again at row 3
    rows.rates[2, 0] = -1.01 * lim.speed
    rows.requested[2, 5] = -1.01 * lim.force
    rows.universal[4, 1, 1] = lim.universal + 1e-9
    rows.spherical[4, 3] = lim.spherical + 1e-9
    rows.distances[5, 14] = lim.clearance - 1e-9
    faults, last = detect_leg_faults(rows, lim)
    assert [(round(f.time, 6), f.kind) for f in faults] == [
        (0.1, "leg_stroke"),
        (0.2, "leg_speed"),
        (0.2, "leg_force"),
        (0.3, "leg_stroke"),
        (0.4, "joint_angle"),
        (0.4, "joint_angle"),
        (0.5, "legs_touch"),
    ]
    assert {f.kind for f in faults} == set(LEG_FAULT_KINDS)
    assert "leg 3 length" in faults[0].detail and "legs 5 and 6" in faults[-1].detail
    assert (
        "universal" in faults[4].detail
        and "leg 2" in faults[4].detail
        and "spherical" in faults[5].detail
    )
    # row by row with the flags carried over: the same faults
    step, flags = [], None
    for i in range(n):
        new, flags = detect_leg_faults(
            LegRows(
                *(
                    getattr(rows, f)[i : i + 1]
                    for f in (
                        "t",
                        "lengths",
                        "rates",
                        "requested",
                        "universal",
                        "spherical",
                        "distances",
                    )
                )
            ),
            lim,
            flags,
        )
        step += new
    assert [(f.time, f.kind, f.detail) for f in step] == [
        (f.time, f.kind, f.detail) for f in faults
    ]
