"""Vestibular models: steady-state and mid-band gains, step responses against their closed forms."""

import math

import numpy as np
import pytest

from tensegrity_mj.flight.vestibular import CanalParams, OtolithParams, VestibularModel, perceive

EPS = np.finfo(float).eps


def otolith_step(t, p: OtolithParams):
    """Unit-step response of K(1 + T_A s)/((1 + T_L s)(1 + T_S s)) by partial fractions."""
    k, ta, tl, ts = p.gain, p.t_a, p.t_l, p.t_s
    return k * (
        1 - (tl - ta) / (tl - ts) * np.exp(-t / tl) - (ts - ta) / (ts - tl) * np.exp(-t / ts)
    )


def canal_step(t, p: CanalParams):
    """Unit-step response of T_L T_A s²/((1 + T_A s)(1 + T_L s)(1 + T_S s)) = (1/T_S) s²/Π(s + λ_i),
    λ_i = 1/T_i: the step's transform (1/T_S) s/Π(s + λ_i) has residues −λ_i/Π_{j≠i}(λ_j − λ_i) at
    −λ_i."""
    lam = np.array([1 / p.t_a, 1 / p.t_l, 1 / p.t_s])
    out = np.zeros_like(t)
    for i in range(3):
        out += (
            -lam[i] * np.exp(-lam[i] * t) / np.prod([lam[j] - lam[i] for j in range(3) if j != i])
        )
    return out / p.t_s


@pytest.mark.parametrize("dt", [0.008, 0.05])
def test_step_responses_match_closed_forms(dt):
    # a step is piecewise constant, so the zero-order-hold discretization is exact at the samples:
    # the only error is round-off, ~1e2 ε per state update summed over N = 60 s / dt updates; 1e-10
    # bounds it
    model = VestibularModel()
    t = dt * np.arange(int(60 / dt))
    u = np.zeros((len(t), 6))
    u[:, :] = 1.0
    y, _ = model.discrete(dt).simulate(u, x0=np.zeros(model.discrete(dt).a.shape[0]))
    for i, p in enumerate(model.otolith):
        np.testing.assert_allclose(y[:, i], otolith_step(t, p), atol=1e-10)
    for i, p in enumerate(model.canal):
        np.testing.assert_allclose(y[:, 3 + i], canal_step(t, p), atol=1e-10)


def test_steady_state_and_mid_band_gains():
    model = VestibularModel()
    for p in model.otolith:
        num, den = p.transfer_function()
        assert np.polyval(num, 0) / np.polyval(den, 0) == pytest.approx(0.4, rel=EPS * 10)  # K
        assert p.gain * p.t_a / p.t_l == pytest.approx(
            0.99, abs=0.005
        )  # the high-frequency asymptote before T_S: ≈ 1
    for p in model.canal:
        num, den = p.transfer_function()
        assert np.polyval(num, 0) == 0.0  # no steady-state perception of a constant rotation
        # mid band at ω = 1 rad/s: |H| = |1 + 1/(jωT_A)|/(|1 + 1/(jωT_L)| |1 + jωT_S|) = 0.98 at
        # worst (pitch)
        assert abs(np.polyval(num, 1j) / np.polyval(den, 1j)) == pytest.approx(1.0, abs=0.03)


def test_constant_input_from_its_steady_state_stays_put():
    # default x0 is the steady state of the first input: a pilot long in trim perceives (0, 0,
    # 0.4 g) and no rotation, without a start-up transient (error: the solve's round-off, ~1e3 ε)
    u = np.tile([0.0, 0.0, 9.81, 0.0, 0.0, 0.0], (500, 1))
    y = perceive(u, 0.01)
    np.testing.assert_allclose(
        y, np.tile([0.0, 0.0, 0.4 * 9.81, 0.0, 0.0, 0.0], (500, 1)), atol=1e-12
    )


def test_thresholds_are_the_tabulated_ones():
    th = VestibularModel().thresholds
    assert th[:3] == (0.17, 0.17, 0.28)
    assert th[3:] == pytest.approx(tuple(math.radians(x) for x in (3.0, 3.6, 2.6)))
