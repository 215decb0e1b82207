"""Statics: equilibria under gravity, stiffness (eqs 26–30), clearance (eqs 31–32), active sets."""

import json
import math

import numpy as np
import pytest

from analytic import (
    AnalyticModel,
    Kinematics,
    active_tendon_selection,
    bar_distances,
    clearance_map,
    continuation,
    equilibrium,
    k0_closed_form,
    min_bar_distance,
    segment_distance_sq,
    statics_report,
    stiffness_analysis,
)
from analytic.errors import AnalyticError, InfeasibleError


@pytest.fixture(scope="module")
def reports(request):
    from tensegrity_mj.model.design import Design

    d = Design.paper()
    return {v: statics_report(d, 140.0, v) for v in ("paper", "rigid")}


@pytest.fixture(scope="module")
def branches():
    from tensegrity_mj.model.design import Design

    d = Design.paper()
    return {v: continuation(d, 140.0, v, n_steps=28) for v in ("paper", "rigid")}


# ----------------------------------------------------------------------------- equilibria
@pytest.mark.parametrize("variant", ["paper", "rigid"])
def test_equilibrium_residual_and_symmetry(variant, paper_design):
    eq = equilibrium(paper_design, 140.0, variant)
    m = AnalyticModel(paper_design, variant)
    F = m.generalized_tendon_force(eq.q) + m.gravity_force(140.0)
    # Newton stops at ‖F‖ < 1e-10 × max(M g, k) ≈ 5e-7 N (forces are O(1e3 N))
    assert np.linalg.norm(F) < 1e-9 * paper_design.stiffness
    assert np.all(eq.tensions > 0)  # feasible (eq 8)
    # the full 6-D solve stays on the symmetric configuration of eq 9 (no asymmetric drift):
    # φ, θ, X, Y are zero to Newton's tolerance
    np.testing.assert_allclose(eq.q[1:5], 0.0, atol=1e-10)


@pytest.mark.parametrize("variant", ["paper", "rigid"])
def test_continuation_monotone(variant, branches):
    br = branches[variant]
    assert br.stop_reason == "mass" and br.mass[-1] == 140.0
    assert np.all(np.diff(br.z) < 0)  # the cabin sinks as M_t grows
    assert np.all(np.diff(br.min_bar_distance) < 0)  # and the bars approach each other
    if variant == "paper":
        assert np.all(np.diff(br.psi_deg) > 0)  # ψ_g grows from 300° (Fig. 3)
    else:
        # rigid cabin: K(q0) has no ψ–Z coupling (checked below), ψ_g stays at 300°
        np.testing.assert_allclose(br.psi_deg, 300.0, atol=1e-9)


@pytest.mark.slow
def test_paper_variant_reproduces_published_statics(reports):
    r = reports["paper"]
    # the paper prints 302.2 deg and 3.46 m: rounding half-widths 0.05 deg and 0.005 m
    assert abs(r["psi_deg"] - 302.2) <= 0.05
    assert abs(r["z"] - 3.46) <= 0.005
    # clearance at q0 printed as 1.2 m: ±0.05 m rounding
    assert abs(r["clearance_q0"] - 1.2) <= 0.05
    assert r["active_tendons"] == [1, 2, 3, 4, 5, 6]  # saddles (paper, M_t = 140 kg)
    assert r["stable"]


def test_recorded_numbers(reports):
    """Regression values (docs/errata.md). Newton converges to ‖F‖ ~ 1e-7 N with K ~ 1e4,
    so q is good to ~1e-11; 1e-6 leaves room for platform round-off."""
    p, r = reports["paper"], reports["rigid"]
    assert p["psi_deg"] == pytest.approx(302.174300, abs=1e-6)
    assert p["z"] == pytest.approx(3.460315, abs=1e-6)
    assert p["min_bar_distance"] == pytest.approx(0.951547, abs=1e-6)
    assert r["psi_deg"] == pytest.approx(300.0, abs=1e-9)
    assert r["z"] == pytest.approx(3.495885, abs=1e-6)
    assert r["min_bar_distance"] == pytest.approx(1.029972, abs=1e-6)
    assert p["clearance_q0"] == pytest.approx(1.196330, abs=1e-6) == r["clearance_q0"]
    assert r["active_tendons"] == [1, 4, 5, 10, 11, 12]
    assert r["runner_up_tendons"] == [1, 2, 3, 4, 5, 6]
    assert r["active_sigma_min"] == pytest.approx(0.951961, abs=1e-6)
    assert p["active_sigma_min"] == pytest.approx(0.979310, abs=1e-6)
    assert p["runner_up_sigma_min"] == pytest.approx(0.778138, abs=1e-6)


def test_report_is_json_ready(reports):
    for r in reports.values():
        s = json.loads(json.dumps(r))
        for key in (
            "psi_deg",
            "z",
            "tensions",
            "rest_lengths",
            "min_bar_distance",
            "stiffness_eigenvalues",
            "stable",
            "active_tendons",
            "active_sigma_min",
        ):
            assert key in s
        assert (
            len(s["tensions"]) == 12
            and len(s["rest_lengths"]) == 12
            and len(s["stiffness_eigenvalues"]) == 6
        )


@pytest.mark.slow
def test_branch_ends_by_bar_contact_not_slack(paper_design):
    """No tendon goes slack along either branch; it ends where bars come within one diameter
    (0.1 m): 777.9 kg (paper variant), 1039.7 kg (rigid). The paper's 0.7 m is reached at
    294.5 kg (paper variant)."""
    br = continuation(paper_design, None, "paper", max_step=25.0)
    assert br.stop_reason == "bars" and br.stop_mass == pytest.approx(777.92, abs=0.01)
    assert np.all(br.tensions > -1e-6)
    assert br.min_bar_distance[-1] == pytest.approx(2 * paper_design.bar_radius, abs=1e-8)
    br7 = continuation(paper_design, None, "paper", max_step=25.0, min_distance=0.7)
    assert br7.stop_mass == pytest.approx(294.48, abs=0.01)
    with pytest.raises(
        InfeasibleError, match=r"mass 800 kg cannot be carried \(paper variant\): bars come"
    ):
        equilibrium(paper_design, 800.0, "paper", max_step=25.0)


def test_slack_reported(paper_design):
    # barely pretensioned: rest lengths 0.5 % short of q0's lengths, so the saddles (which shorten
    # as the cabin sinks) go slack at a small mass
    lr = 0.995 * paper_design.prestress.lengths
    br = continuation(paper_design, 500.0, "rigid", n_steps=50, rest_lengths=lr)
    assert br.stop_reason == "slack" and br.slack_tendon is not None
    assert abs(br.tensions[-1].min()) < 1e-6  # end point located on T_min = 0 (Brent, 1e-9 kg)
    with pytest.raises(
        InfeasibleError,
        match=r"mass 500 kg cannot be carried \(rigid variant\): tendon \d+ goes slack",
    ):
        equilibrium(paper_design, 500.0, "rigid", rest_lengths=lr, max_step=10.0)


@pytest.mark.slow
def test_plot(branches, tmp_path):
    from tensegrity_mj.outputs.plots import continuation_figure

    p = tmp_path / "fig3.png"
    continuation_figure(list(branches.values())).savefig(p, dpi=120)
    assert p.exists() and p.stat().st_size > 1000


def test_bad_mass(paper_design):
    with pytest.raises(AnalyticError, match="mass must be finite"):
        equilibrium(paper_design, -1.0)


# ----------------------------------------------------------------------------- stiffness
@pytest.mark.parametrize("variant", ["paper", "rigid"])
def test_stiffness_matches_finite_differences(variant, paper_design, rng):
    # K = ∂(A T)/∂q; central differences of the closed-form A T with h = 1e-6: truncation
    # ~h²·|∂³(AT)| ~ 1e-8 and round-off eps·|AT|/h ~ 1e-7 on entries of O(1e4): 1e-4 absolute.
    m = AnalyticModel(paper_design, variant)
    q = paper_design.prestress.q0 + rng.normal(size=6) * 0.02
    K = m.stiffness_matrix(q)
    h = 1e-6
    fd = np.array(
        [
            (m.generalized_tendon_force(q + h * e) - m.generalized_tendon_force(q - h * e))
            / (2 * h)
            for e in np.eye(6)
        ]
    )
    np.testing.assert_allclose(K, fd, atol=1e-4, rtol=1e-7)
    np.testing.assert_allclose(K, K.T, atol=1e-8)


@pytest.mark.parametrize("variant", ["paper", "rigid"])
def test_k0_printed_closed_form_disagrees(variant, paper_design, other_design):
    """Eqs 28–30 do not match the Hessian of V = ½Σ(k/l_r)(l − l_r)² (nor of eq 26's V = 2×
    that)."""
    for d in (paper_design, other_design):
        m = AnalyticModel(d, variant)
        st = stiffness_analysis(m, d.prestress.q0)
        K = st.K
        assert st.stable  # q0 is stable (the paper's conclusion holds)
        printed = k0_closed_form(d)
        # K0 is not diagonal: rotation–translation coupling (φ,θ)–(X,Y) in both variants
        assert abs(K[1, 3]) + abs(K[1, 4]) > 1e-2 * K[1, 1]
        # translational diagonal: K_XX = K_YY ≠ K_ZZ, while eq 28 has three equal K44
        assert abs(K[3, 3] - K[5, 5]) > 0.1 * K[3, 3]
        for V_factor in (1.0, 2.0):  # our V, and eq 26 as printed (no ½)
            assert np.abs(V_factor * np.diag(K) - printed).max() > 0.1 * printed.max()
    # the paper variant also couples ψ and Z at q0 (why ψ_g drifts under gravity); the rigid does
    # not
    K = stiffness_analysis(AnalyticModel(paper_design, variant), paper_design.prestress.q0).K
    if variant == "rigid":
        assert abs(K[0, 5]) < 1e-8 * K[0, 0]
    else:
        assert abs(K[0, 5]) > 0.05 * K[0, 0]


def test_k_translation_block_closed_form(paper_design):
    """Independent check of the translational block at q0, identical in both variants:
    K_tt = Σ_n [(k/l_rn) u uᵀ + (T_n/l_n)(I − u uᵀ)], u = unit tendon vector."""
    d = paper_design
    for variant in ("paper", "rigid"):
        m = AnalyticModel(d, variant)
        r = m.kin.tendon_vectors(d.prestress.q0)
        ln = np.linalg.norm(r, axis=1)
        u = r / ln[:, None]
        T = m.tensions(d.prestress.q0)
        Ktt = sum(
            d.stiffness / m.rest_lengths[n] * np.outer(u[n], u[n])
            + T[n] / ln[n] * (np.eye(3) - np.outer(u[n], u[n]))
            for n in range(12)
        )
        np.testing.assert_allclose(
            m.stiffness_matrix(d.prestress.q0)[3:, 3:], Ktt, rtol=1e-12, atol=1e-9
        )


# ----------------------------------------------------------------------------- clearance
@pytest.mark.slow
def test_qp_exact_vs_brute_force(rng):
    n = 200
    p1, q1, p2, q2 = (rng.normal(size=(n, 3)) for _ in range(4))
    # include near-parallel and crossing pairs
    q2[:20] = p2[:20] + (q1[:20] - p1[:20]) * 0.7 + 1e-9
    d2, w1, w2 = segment_distance_sq(p1, q1, p2, q2)
    assert np.all((w1 >= 0) & (w1 <= 1) & (w2 >= 0) & (w2 <= 1))
    g = np.linspace(0.0, 1.0, 401)
    dw = g[1] - g[0]
    W1, W2 = np.meshgrid(g, g, indexing="ij")
    for k in range(n):
        a, v1, v2 = p2[k] - p1[k], q1[k] - p1[k], q2[k] - p2[k]
        diff = a + W2[..., None] * v2 - W1[..., None] * v1
        brute = np.min(np.sum(diff * diff, -1))
        # the exact minimum is never above the brute-force one (1e-12: round-off) and the grid
        # point nearest the minimiser is within Δw/2 per coordinate, so
        # f_grid − f* ≤ |∇f*|·Δw/√2 + (|v1| + |v2|)² Δw²/4, |∇f*| ≤ 2 √f* (|v1| + |v2|)
        s = np.linalg.norm(v1) + np.linalg.norm(v2)
        bound = 2 * math.sqrt(d2[k]) * s * dw / math.sqrt(2) + s * s * dw * dw / 4
        assert d2[k] <= brute + 1e-12
        assert brute - d2[k] <= bound + 1e-12


def test_clearance_at_q0_and_map(paper_design):
    kin = Kinematics(paper_design, "rigid")
    d, pair = min_bar_distance(kin, paper_design.prestress.q0)
    assert d == pytest.approx(1.196330, abs=1e-6)
    assert len(bar_distances(kin, paper_design.prestress.q0)) == 15
    grid = clearance_map(np.radians([20.0, 60.0]), np.radians([30.0, 60.0]))
    assert np.isnan(grid[0]).all()  # α = 20° has no prestressable configuration (eq 20)
    assert grid[1, 1] == pytest.approx(d, abs=1e-12)


# ----------------------------------------------------------------------------- active sets
@pytest.mark.slow
def test_active_set_selection(paper_design):
    m = AnalyticModel(paper_design, "paper")
    eq = equilibrium(paper_design, 140.0, "paper")
    A = m.jacobian(eq.q)
    res = active_tendon_selection(A)
    assert len(res.sigma_min) == math.comb(12, 6) == 924
    assert np.all(np.diff(res.sigma_min) <= 0)
    assert res.best == [1, 2, 3, 4, 5, 6]
    cols = np.array(res.best) - 1
    assert res.sigma_min[0] == pytest.approx(
        np.linalg.svd(A[:, cols], compute_uv=False)[-1], rel=1e-12
    )
    with pytest.raises(AnalyticError, match="A must have shape"):
        active_tendon_selection(A[:, :11])
