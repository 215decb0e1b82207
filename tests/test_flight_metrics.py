"""Fidelity metrics on synthetic signals with known answers, and the head kinematics against finite
differences."""

import math

import numpy as np
import pytest
from scipy import signal

from tensegrity_mj.flight import fidelity as fd


def test_delay_of_a_shifted_sine():
    # a 0.3 Hz sine and its copy 0.25 s later, sampled at 10 ms: the cross-correlation peaks at the
    # shift's sample (25); the parabola through it and its neighbours moves the estimate by the
    # sum's overlap-length bias (the overlap shrinks with the lag: (n − |τ|)/n over a 60 s record),
    # < dt/5 here
    dt = 0.01
    t = np.arange(0, 60, dt)
    ref = np.sin(2 * np.pi * 0.3 * t)
    assert fd.estimate_delay(np.sin(2 * np.pi * 0.3 * (t - 0.25)), ref, dt) == (
        pytest.approx(0.25, abs=dt / 5),
        None,
    )
    assert fd.estimate_delay(np.sin(2 * np.pi * 0.3 * (t + 0.1)), ref, dt) == (
        pytest.approx(-0.1, abs=dt / 5),
        None,
    )
    # a shift between samples (0.255 s): found to the same accuracy, not rounded to a sample
    assert fd.estimate_delay(np.sin(2 * np.pi * 0.3 * (t - 0.255)), ref, dt) == (
        pytest.approx(0.255, abs=dt / 5),
        None,
    )
    assert fd.estimate_delay(np.ones_like(t), ref, dt) == (None, "a signal is constant")


def test_delay_is_none_with_its_reason_where_it_means_nothing():
    dt = 0.01
    t = np.arange(0, 60, dt)
    ref = np.sin(2 * np.pi * 0.3 * t)
    # the same 0.25 s shift, but the cues stay within a threshold of 1.2 of their start (peak
    # deviation 1 from the aircraft's sin starting at 0): nothing perceivable to be late
    small = fd.estimate_delay(np.sin(2 * np.pi * 0.3 * (t - 0.25)), ref, dt, threshold=1.2)
    assert small == (
        None,
        "the aircraft's perceived cue stays below the perception threshold (1 < 1.2)",
    )
    # ... above it the lag is reported; and a brief cue in a long record counts (a Gaussian pulse of
    # 3, σ = 0.4 s, in 60 s: its standard deviation, 0.32, is below the threshold 0.5, its peak is
    # not)
    assert fd.estimate_delay(np.sin(2 * np.pi * 0.3 * (t - 0.25)), ref, dt, threshold=0.5)[
        0
    ] == pytest.approx(0.25, abs=dt / 5)
    pulse = 3.0 * np.exp(-0.5 * ((t - 30.0) / 0.4) ** 2)
    late_pulse = 3.0 * np.exp(-0.5 * ((t - 30.3) / 0.4) ** 2)
    assert pulse.std() < 0.5 and fd.estimate_delay(late_pulse, pulse, dt, threshold=0.5)[
        0
    ] == pytest.approx(0.3, abs=dt / 5)
    # a sustained signal: a step 3 s late, beyond the ±2 s window; the correlation grows up to the
    # window's edge
    step = (t >= 20.0).astype(float)
    late = fd.estimate_delay((t >= 23.0).astype(float), step, dt)
    assert late == (
        None,
        "the cross-correlation peaks at the window's edge (+2 s): no lag resolved",
    )
    # opposite signals of a period much longer than the window: negative correlation at every lag
    slow = np.sin(2 * np.pi * t / 30.0)
    assert fd.estimate_delay(-slow, slow, dt) == (None, "no positive correlation within ±2 s")
    # channel_metrics carries the reason beside the None
    m = fd.channel_metrics((t >= 23.0).astype(float), step, dt, 0.1)
    assert m["delay_s"] is None and m["delay_reason"].startswith(
        "the cross-correlation peaks at the window's edge"
    )


def test_identical_signals_correlate_perfectly_and_have_no_error():
    t = np.linspace(0, 10, 1001)
    x = np.sin(t) + 0.3 * np.cos(3 * t)
    m = fd.channel_metrics(x, x, 0.01, 0.1)
    assert m["correlation"] == pytest.approx(1.0, abs=1e-12)
    assert m["rmse"] == 0.0 and m["false_cue_fraction"] == 0.0
    assert m["delay_s"] == pytest.approx(
        0.0, abs=1e-9
    )  # the sums at ±1 are equal: the parabola is centred


@pytest.mark.slow
def test_false_cue_fraction_of_a_sign_flipped_signal():
    # s = −a for a = A sin(ω t): every sample with |a| > threshold is a false cue; the fraction of a
    # period where |sin| > θ/A is 1 − (2/π) arcsin(θ/A); over 50 whole periods of 1000 samples the
    # sampling error is < 1/1000
    a_amp, thr = 1.0, 0.5
    t = np.arange(50_000) / 1000.0
    a = a_amp * np.sin(2 * np.pi * t)
    m = fd.channel_metrics(-a, a, 0.001, thr)
    assert m["false_cue_fraction"] == pytest.approx(
        1 - 2 / math.pi * math.asin(thr / a_amp), abs=2e-3
    )
    assert m["correlation"] == pytest.approx(-1.0, abs=1e-12)
    assert m["rmse"] == pytest.approx(2 * a_amp / math.sqrt(2), rel=1e-6)  # rms of 2A sin


def test_workspace_use():
    q_g = np.zeros(6)
    lo, hi = -np.ones(6), 2 * np.ones(6)
    q = np.zeros((3, 6))
    q[1, 0], q[2, 0], q[2, 5] = 1.0, -0.5, 1.5
    per, over_time = fd.workspace_use(q, q_g, lo, hi)
    assert per["psi"] == 0.5 and per["Z"] == 0.75 and per["max"] == 0.75
    np.testing.assert_allclose(over_time, [0.0, 0.5, 0.75])


def test_head_motion_against_finite_differences_of_the_head_point():
    # a smooth cabin trajectory q(t): the head at p(t) = X(t) + R(q(t)) r; f = Rᵀ(p̈ + g e3) in cabin
    # axes and [ω]× = Rᵀ Ṙ. Central differences of step δ = 1e-4 s err by δ²|p⁽⁴⁾|/12 + ε|p|/δ² ~
    # 1e-7 m/s² (ω: 1e-9)
    from tensegrity_mj.model.rotations import euler312_to_matrix

    r = np.array([0.1, -0.2, 1.0])

    def q_of(t):
        return np.array(
            [
                5.2 + 0.3 * math.sin(t),
                0.2 * math.sin(1.3 * t),
                -0.25 * math.cos(0.7 * t),
                0.4 * math.sin(0.9 * t),
                -0.3 * math.cos(1.1 * t),
                3.5 + 0.2 * math.sin(1.7 * t),
            ]
        )

    def head(t):
        q = q_of(t)
        return q[3:] + euler312_to_matrix(*q[:3]) @ r

    d = 1e-4
    for t in (0.3, 1.7, 4.2):
        qs = np.array([q_of(t + k * d) for k in (-1, 0, 1)])
        q, qd, qdd = qs[1], (qs[2] - qs[0]) / (2 * d), (qs[2] - 2 * qs[1] + qs[0]) / d**2
        f, w = fd.head_motion(q[None], qd[None], qdd[None], r, 9.81)
        rot = euler312_to_matrix(*q[:3])
        acc = (head(t + d) - 2 * head(t) + head(t - d)) / d**2
        np.testing.assert_allclose(f[0], rot.T @ (acc + [0, 0, 9.81]), atol=2e-5)
        rdot = (euler312_to_matrix(*q_of(t + d)[:3]) - euler312_to_matrix(*q_of(t - d)[:3])) / (
            2 * d
        )
        skew = rot.T @ rdot
        np.testing.assert_allclose(w[0], [skew[2, 1], skew[0, 2], skew[1, 0]], atol=1e-7)


def test_band_rms_of_sines_is_the_filters_gain_times_their_rms():
    # 3 Hz and 11 Hz sines over a large 0.1 Hz swing (a manoeuvre), 60 s at 8 ms: each band's RMS is
    # sqrt(Σ (a_i² / 2) |H(f_i)|⁴) (|H|² per pass, forward and back) with H the band's Butterworth
    # response, to 1 %. The swing leaks |H(0.1 Hz)|² ≤ 1e-7 of itself (3rd order, a decade and more
    # below 2 Hz); the record's edges leak about (the filter's transient, ≤ 0.5 s) / (60 s) of the
    # sines' RMS (0.014): 1.2e-4 absolute, which decides in the bands that hold neither sine
    # (observed 1e-5 there)
    dt = 0.008
    t = dt * np.arange(7500)
    x = (
        0.02 * np.sin(2 * np.pi * 3.0 * t)
        + 0.005 * np.sin(2 * np.pi * 11.0 * t)
        + 2.0 * np.sin(2 * np.pi * 0.1 * t)
    )
    for band in fd.OCTAVE_BANDS:
        sos = signal.butter(fd.BAND_ORDER, band, btype="bandpass", fs=1 / dt, output="sos")
        gain = [abs(signal.sosfreqz(sos, worN=[f], fs=1 / dt)[1][0]) ** 2 for f in (3.0, 11.0)]
        expected = math.sqrt((0.02 * gain[0]) ** 2 / 2 + (0.005 * gain[1]) ** 2 / 2)
        got = fd.band_rms(x[:, None], dt, band)[0]
        assert got == pytest.approx(expected, rel=0.01, abs=1.2e-4), band


def test_vibration_catches_an_alternation_at_half_the_update_rate():
    # the MPC's chatter, an acceleration alternating every 40 ms: its fundamental, 12.5 Hz of
    # 0.03 m/s² (0.021 RMS) on a smooth aircraft signal, exceeds the 0.01 m/s² floor in 8-16 Hz
    # (gain ≈ 1 there); the neighbouring bands' skirts pass |H(12.5 Hz)|² ≤ 0.031 of it (3rd-order
    # Butterworth), far below the floor, so every other band of every channel holds. The perception
    # metrics would not see it: the otoliths pass 12.5 Hz at about 0.4·13.2/(5.33·0.66·2π·12.5)
    # ≈ 0.03
    dt = 0.008
    t = dt * np.arange(7500)
    air = np.zeros((len(t), 6))
    air[:, 1] = 0.5 * np.sin(2 * np.pi * 0.2 * t)
    sim = air.copy()
    sim[:, 1] += 0.03 * np.sin(2 * np.pi * 12.5 * t)
    v = fd.vibration_metrics(sim, air, dt)
    bad = [
        (ch, b) for ch, bands in v["channels"].items() for b, m in bands.items() if not m["within"]
    ]
    assert bad == [("specific_force_y", "8-16 Hz")] and not v["within_target"]
    assert v["worst"]["channel"] == "specific_force_y" and v["worst"]["band"] == "8-16 Hz"
    assert fd.vibration_metrics(air, air, dt)["within_target"]
    assert set(v["channels"]["angular_velocity_z"]) == {"2-4 Hz", "4-8 Hz", "8-16 Hz", "16-32 Hz"}
    # a band the sampling cannot resolve (16-32 Hz needs more than 64 samples/s: here 41.7) is left
    # out, not made up
    coarse = fd.vibration_metrics(sim[::3], air[::3], 3 * dt)["channels"]["specific_force_x"]
    assert set(coarse) == {"2-4 Hz", "4-8 Hz", "8-16 Hz"}
