"""Kinematics of both variants: Appendix A, q0, closed-form A(q) and ∂²l against derivatives."""

import math

import numpy as np
import pytest
from appendix_a import corrected_lengths, printed_lengths
from conftest import random_q
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from analytic import AnalyticModel, Kinematics
from analytic.errors import AnalyticError
from tensegrity_mj.errors import DesignError
from tensegrity_mj.model.design import Design

# Lengths are O(1–10 m) sums of O(10) double-precision terms: round-off ≲ 1e-14 m, so 1e-10 m
# separates "same formula" from "different formula" by many orders of magnitude.
SAME = 1e-10


def _design_args(d):
    return d.alpha, d.delta, d.bar_length, d.base_side


@pytest.mark.parametrize("which", ["paper_design", "other_design"])
def test_paper_variant_matches_appendix_a_except_l4(which, request, rng):
    d = request.getfixturevalue(which)
    kin = Kinematics(d, "paper")
    for q in random_q(rng, 25, scale=0.5, z=d.prestress.z0):
        printed = np.array(printed_lengths(q, *_design_args(d)))
        ours = kin.tendon_lengths(q)
        ok = np.abs(printed - ours) < SAME
        # every printed expression but l_4 is exactly our geometry
        assert ok[np.arange(12) != 3].all(), np.abs(printed - ours)


@pytest.mark.parametrize("which", ["paper_design", "other_design"])
def test_appendix_a_l4_transcription_error_and_correction(which, request, rng):
    d = request.getfixturevalue(which)
    kin = Kinematics(d, "paper")
    # already at q0 the printed l_4 is not S0 (coefficient b√3/6 instead of b√3/3)
    q0 = d.prestress.q0
    assert abs(printed_lengths(q0, *_design_args(d))[3] - d.prestress.saddle_length) > 1e-2
    for q in random_q(rng, 25, scale=0.5, z=d.prestress.z0):
        ours = kin.tendon_lengths(q)
        assert (
            abs(printed_lengths(q, *_design_args(d))[3] - ours[3]) > 1e-4
        )  # printed form disagrees
        np.testing.assert_allclose(corrected_lengths(q, *_design_args(d)), ours, rtol=0, atol=SAME)


@pytest.mark.parametrize("which", ["paper_design", "other_design"])
def test_variants_coincide_at_psi300_and_differ_elsewhere(which, request, rng):
    d = request.getfixturevalue(which)
    kr, kp = Kinematics(d, "rigid"), Kinematics(d, "paper")
    q = np.zeros((20, 6))
    q[:, 0] = math.radians(300.0)
    q[:, 3:] = rng.normal(size=(20, 3)) + [0, 0, 3]
    np.testing.assert_allclose(kr.node_positions(q), kp.node_positions(q), atol=SAME)
    qq = random_q(rng, 20)
    diff = np.abs(kr.tendon_lengths(qq) - kp.tendon_lengths(qq)).max(axis=1)
    assert np.all(diff > 1e-3)
    # the cabin triangle (B_i2) is the same rigid triangle in both variants
    np.testing.assert_allclose(kr.cabin_nodes(qq)[:, 3:], kp.cabin_nodes(qq)[:, 3:], atol=SAME)


@pytest.mark.parametrize("variant", ["rigid", "paper"])
@pytest.mark.parametrize("which", ["paper_design", "other_design"])
def test_prestress_lengths_and_zero_force(variant, which, request):
    d = request.getfixturevalue(which)
    ps = d.prestress
    m = AnalyticModel(d, variant)
    ln = m.tendon_lengths(ps.q0)
    np.testing.assert_allclose(ln[:6], ps.saddle_length, rtol=1e-13)  # S0, eq 17
    np.testing.assert_allclose(ln[6:], ps.diagonal_length, rtol=1e-13)  # D0, eq 18
    np.testing.assert_allclose(
        m.tensions(ps.q0), ps.tensions, rtol=1e-9
    )  # T = (k/l_r)(l-l_r), eq 24
    # q0 is an equilibrium without gravity: A T = 0. Scale: |A| ~ O(b) and T ~ P/√12;
    # the residual is round-off of sums of O(10) such products.
    at = m.generalized_tendon_force(ps.q0)
    assert np.linalg.norm(at) < 1e-9 * d.pretension * d.base_side


@pytest.mark.parametrize("variant", ["rigid", "paper"])
def test_jacobian_complex_step(variant, other_design, rng):
    # complex step: ∂l/∂q_m = Im l(q + i h e_m)/h with no subtractive cancellation, exact to
    # machine precision for h = 1e-30, so the closed form must agree to ~1e-13 relative.
    kin = Kinematics(other_design, variant)
    for q in random_q(rng, 5, z=other_design.prestress.z0):
        A = kin.jacobian(q)
        h = 1e-30
        Acs = np.array([kin.tendon_lengths(q + 1j * h * e).imag / h for e in np.eye(6)])
        np.testing.assert_allclose(A, Acs, rtol=0, atol=1e-13 * max(1.0, np.abs(A).max()))


@pytest.mark.parametrize("variant", ["rigid", "paper"])
def test_length_hessian_central_differences(variant, paper_design, rng):
    # central differences of the closed-form A: truncation h²|∂³l|/6 ~ 1e-12 and round-off
    # eps|A|/h ~ 1e-10 for h = 1e-6, so 1e-8 absolute is a safe bound.
    kin = Kinematics(paper_design, variant)
    h = 1e-6
    for q in random_q(rng, 3):
        _, A, H = kin.length_hessians(q)
        fd = np.array(
            [(kin.jacobian(q + h * e) - kin.jacobian(q - h * e)) / (2 * h) for e in np.eye(6)]
        )
        np.testing.assert_allclose(H, np.transpose(fd, (2, 0, 1)), atol=1e-8)
        np.testing.assert_allclose(A, kin.jacobian(q), atol=0)


def test_vectorised_equals_loop(paper_design, rng):
    kin = Kinematics(paper_design, "rigid")
    qs = random_q(rng, 7).reshape(7, 6)
    batch = kin.jacobian(qs.reshape(7, 1, 6))[:, 0]
    np.testing.assert_allclose(batch, np.array([kin.jacobian(q) for q in qs]), atol=1e-14)
    np.testing.assert_allclose(
        kin.tendon_lengths(qs), np.array([kin.tendon_lengths(q) for q in qs]), atol=1e-14
    )


def test_bad_input_raises(paper_design):
    with pytest.raises(AnalyticError, match="variant must be one of"):
        AnalyticModel(paper_design, "flexible")
    m = AnalyticModel(paper_design)
    with pytest.raises(AnalyticError, match=r"q must have shape \(\.\.\., 6\)"):
        m.tendon_lengths(np.zeros(5))
    with pytest.raises(AnalyticError, match="q must be finite"):
        m.jacobian([np.nan, 0, 0, 0, 0, 3])
    with pytest.raises(AnalyticError, match="rest_lengths must have shape"):
        m.tensions(paper_design.prestress.q0, rest_lengths=np.ones(11))
    assert issubclass(AnalyticError, ValueError)


@pytest.mark.slow
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    alpha=st.floats(30.5, 89.5),
    delta=st.floats(1.0, 89.0),
    variant=st.sampled_from(["rigid", "paper"]),
    seed=st.integers(0, 2**31),
)
def test_hypothesis_designs(alpha, delta, variant, seed):
    try:
        d = Design.from_degrees(alpha, delta)
    except DesignError:
        assume(False)
    ps = d.prestress
    m = AnalyticModel(d, variant)
    ln = m.tendon_lengths(ps.q0)
    np.testing.assert_allclose(ln, ps.lengths, rtol=1e-12)
    at = m.generalized_tendon_force(ps.q0)
    assert np.linalg.norm(at) < 1e-9 * d.pretension * max(d.base_side, d.bar_length)
    q = random_q(np.random.default_rng(seed), scale=0.2, z=ps.z0)
    A = m.jacobian(q)
    h = 1e-30  # complex step, exact to round-off
    Acs = np.array([m.tendon_lengths(q + 1j * h * e).imag / h for e in np.eye(6)])
    np.testing.assert_allclose(A, Acs, atol=1e-12 * max(1.0, np.abs(A).max()))
