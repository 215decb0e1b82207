"""Dynamics (eqs 2–6): Ω, M, ∂M/∂q, C, q̈ and energy conservation."""

import math

import numpy as np
import pytest
from conftest import random_q
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from analytic import AnalyticModel, omega_matrix, rotation, simulate
from analytic.errors import AnalyticError
from tensegrity_mj.errors import DesignError
from tensegrity_mj.model.design import Design


def _skew_to_vec(S):
    return np.array([S[2, 1], S[0, 2], S[1, 0]])


def test_omega_is_body_angular_velocity(rng):
    # Rᵀ Ṙ = [ω]×; Ṙ by central differences along q̇: truncation h²|R'''| ~ 1e-12, round-off
    # eps/h ~ 1e-10 for h = 1e-6, so 1e-8.
    h = 1e-6
    for q in random_q(rng, 5, scale=0.6):
        qd = rng.normal(size=6)
        Rdot = (rotation(q + h * qd) - rotation(q - h * qd)) / (2 * h)
        w = _skew_to_vec(rotation(q).T @ Rdot)
        np.testing.assert_allclose(omega_matrix(q) @ qd[:3], w, atol=1e-8)


@pytest.mark.parametrize("variant", ["rigid", "paper"])
def test_mass_matrix_and_derivative(variant, paper_design, rng):
    m = AnalyticModel(paper_design, variant)
    h = 1e-6  # central differences, as above: 1e-8 relative to |J| ~ 500
    for q in random_q(rng, 3, scale=0.6):
        M = m.mass_matrix(q)
        np.testing.assert_allclose(M, M.T, atol=1e-12)
        assert np.all(np.linalg.eigvalsh(M) > 0)
        dM = m.mass_matrix_derivatives(q)
        fd = np.array(
            [(m.mass_matrix(q + h * e) - m.mass_matrix(q - h * e)) / (2 * h) for e in np.eye(6)]
        )
        np.testing.assert_allclose(dM, fd, atol=1e-8 * 500)


def test_coriolis_skew_and_eq4(paper_design, rng):
    m = AnalyticModel(paper_design)
    for q in random_q(rng, 5, scale=0.6):
        qd = rng.normal(size=6)
        C = m.coriolis(q, qd)
        Mdot = np.einsum("mij,m->ij", m.mass_matrix_derivatives(q), qd)
        S = Mdot - 2 * C
        np.testing.assert_allclose(
            S, -S.T, atol=1e-10
        )  # exact algebra, round-off of O(500) entries
        np.testing.assert_allclose(C @ qd, m.coriolis_vector(q, qd), atol=1e-10)


def test_printed_eq6_sign_fails(paper_design, rng):
    """Eq 6 as transcribed (+∂M_jm/∂q_i) gives neither skew Ṁ − 2C nor C q̇ = eq 4 (errata)."""
    m = AnalyticModel(paper_design)
    q = random_q(rng, scale=0.6)
    qd = rng.normal(size=6)
    dM = m.mass_matrix_derivatives(q)
    printed = 0.5 * (
        np.einsum("mij,m->ij", dM, qd)
        + np.einsum("jim,m->ij", dM, qd)
        + np.einsum("ijm,m->ij", dM, qd)
    )
    S = np.einsum("mij,m->ij", dM, qd) - 2 * printed
    assert np.abs(S + S.T).max() > 1.0
    assert np.abs(printed @ qd - m.coriolis_vector(q, qd)).max() > 1.0


@pytest.mark.parametrize("variant", ["rigid", "paper"])
def test_qdd_satisfies_eq2(variant, paper_design, rng):
    m = AnalyticModel(paper_design, variant)
    q = random_q(rng, scale=0.1, z=paper_design.prestress.z0)
    qd = rng.normal(size=6)
    f = rng.normal(size=6) * 100
    lr = paper_design.prestress.rest_lengths * 0.99
    a = m.qdd(q, qd, rest_lengths=lr, extra_force=f)
    lhs = (
        m.mass_matrix(q) @ a
        + m.coriolis(q, qd) @ qd
        + m.jacobian(q) @ m.tensions(q, lr)
        + m.gravity_force()
    )
    np.testing.assert_allclose(lhs, f, atol=1e-8)
    # batched call gives the same answer
    a2 = m.qdd(np.stack([q, q]), np.stack([qd, qd]), rest_lengths=lr, extra_force=f)
    np.testing.assert_allclose(a2, [a, a], atol=1e-12)
    with pytest.raises(AnalyticError, match="extra_force"):
        m.qdd(q, qd, extra_force=np.ones(5))


def test_tension_gradient_of_elastic_energy(paper_design, rng):
    # A T = ∂V/∂q with V = ½ Σ (k/l_r)(l − l_r)² (the ½ eq 26 lacks). Central differences: 1e-5 rel.
    m = AnalyticModel(paper_design, "paper")
    q = random_q(rng, scale=0.05, z=paper_design.prestress.z0)
    h = 1e-6
    g = np.array(
        [(m.elastic_energy(q + h * e) - m.elastic_energy(q - h * e)) / (2 * h) for e in np.eye(6)]
    )
    np.testing.assert_allclose(m.generalized_tendon_force(q), g, rtol=1e-5, atol=1e-5)


def _free_run(d, variant, t1=1.0):
    m = AnalyticModel(d, variant)
    q0 = d.prestress.q0 + np.array([0.02, 0.01, -0.015, 0.01, -0.02, 0.01])
    qd0 = np.array([0.05, -0.03, 0.02, 0.02, 0.01, -0.03])
    tr = simulate(d, variant, q0, qd0, (0.0, t1))
    return m, tr


@pytest.mark.slow
@pytest.mark.parametrize("variant", ["rigid", "paper"])
def test_energy_conserved(variant, paper_design):
    # DOP853 at rtol = atol = 1e-12 over ~100 steps: the global error stays within ~1e3 local
    # tolerances, so |ΔE|/E ≤ 1e-9 (measured ~3e-14). The perturbation keeps every tendon taut
    # (min tension > 100 N of ~577 N), so the pull-only kink is never crossed.
    m, tr = _free_run(paper_design, variant)
    assert tr.status == "done"
    assert m.tensions(tr.q).min() > 50.0
    E = m.energy(tr.q, tr.qd)
    assert np.abs(E - E[0]).max() < 1e-9 * abs(E[0])


def test_slack_event_and_box(paper_design):
    d = paper_design
    q0 = d.prestress.q0.copy()
    # barely pretensioned (rest lengths 0.1 % short of q0's lengths): a small kick slackens a tendon
    lr = 0.999 * d.prestress.lengths
    tr = simulate(d, "rigid", q0, np.array([0, 0, 0, 0.3, 0, 0]), (0, 2.0), rest_lengths=lr)
    assert tr.status == "slack" and tr.slack_tendon is not None and 0 < tr.event_time < 2
    lo = q0 - 0.01
    hi = q0 + 0.01
    tr = simulate(
        d, "rigid", q0, np.array([0, 0, 0, 0.1, 0, 0]), (0, 2.0), box=(lo, hi), stop_on_slack=False
    )
    assert tr.status == "domain"
    # the run ends on the box boundary (gravity pulls Z out first); event located to ~1e-12
    assert math.isclose(np.min(np.minimum(tr.q[-1] - lo, hi - tr.q[-1])), 0.0, abs_tol=1e-9)


@pytest.mark.slow
@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(alpha=st.floats(35.0, 85.0), delta=st.floats(10.0, 80.0))
def test_energy_conserved_hypothesis_designs(alpha, delta):
    try:
        d = Design.from_degrees(alpha, delta, mass=140.0)
    except DesignError:
        assume(False)
    m = AnalyticModel(d, "rigid")
    q0 = d.prestress.q0 + np.array([0.005, 0.003, -0.004, 0.003, -0.004, 0.003])
    assume(m.tensions(q0).min() > 0.2 * m.tensions(d.prestress.q0).min())
    tr = simulate(d, "rigid", q0, np.zeros(6), (0.0, 0.3), stop_on_slack=True)
    E = m.energy(tr.q, tr.qd)
    if tr.status == "done":
        assert np.abs(E - E[0]).max() < 1e-9 * max(abs(E[0]), 1.0)
