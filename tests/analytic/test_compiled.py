"""The compiled fast path (analytic/compiled.py) pinned to the numpy reference
(analytic/dynamics.py)."""

import numpy as np
import pytest

from analytic import compiled
from analytic.dynamics import AnalyticModel
from analytic.integrate import simulate
from tensegrity_mj.model.design import Design

pytestmark = pytest.mark.skipif(
    not compiled.AVAILABLE, reason="numba (the perf extra) is not installed"
)
EPS = np.finfo(float).eps
DESIGNS = {
    "paper": Design.paper(),
    "compact": Design.from_degrees(
        50.0,
        45.0,
        bar_length=4.0,
        base_side=3.0,
        mass=80.0,
        inertia=(100.0, 120.0, 150.0),
        pretension=1500.0,
    ),
}


def _states(design, rng, n=60):
    """Random states around q0 (|φ| ≤ 0.45 rad), rest lengths ±5 % (some tendons slack), rates,
    stiffness."""
    for _ in range(n):
        q = design.prestress.q0 + rng.uniform(-1, 1, 6) * [0.5, 0.45, 0.45, 0.3, 0.3, 0.3]
        qd = rng.normal(size=6)
        rest = design.prestress.rest_lengths * (1 + 0.05 * rng.uniform(-1, 1, 12))
        k = design.stiffness * (1 + 0.2 * rng.random(12))
        yield q, qd, rest, k


@pytest.mark.slow
@pytest.mark.parametrize("variant", ["rigid", "paper"])
@pytest.mark.parametrize("name", DESIGNS)
def test_compiled_acceleration_matches_the_lagrangian_reference(name, variant):
    d = DESIGNS[name]
    model, consts = AnalyticModel(d, variant), compiled.pack(d, variant)
    out = np.empty(6)
    for q, qd, rest, k in _states(d, np.random.default_rng(1)):
        ref = model.qdd(q, qd, rest_lengths=rest, stiffness=k)
        compiled.qdd(q, qd, rest, k / rest, consts, out)
        # Newton–Euler and Lagrange–Christoffel evaluate the same q̈ in different orders: each
        # sums ~100 products of size ≤ the right-hand side's, then solves with M(q), so they
        # agree to ~100 ε κ(M) relative (κ(M) grows as 1/cos²φ)
        kappa = np.linalg.cond(model.mass_matrix(q))
        assert np.abs(out - ref).max() <= 100 * EPS * kappa * np.abs(ref).max()


@pytest.mark.slow
@pytest.mark.parametrize("variant", ["rigid", "paper"])
def test_compiled_kinematics_match_the_reference(variant):
    d = Design.paper()
    model, consts = AnalyticModel(d, variant), compiled.pack(d, variant)
    lengths, jac, bars = np.empty(12), np.empty((6, 12)), np.empty((6, 2, 3))
    for q, *_ in _states(d, np.random.default_rng(2)):
        compiled.kinematics(q, consts, lengths, jac, bars)
        ref_l, ref_a = model.kin.lengths_and_jacobian(q)
        # lengths and unit vectors of size ≤ 10 m, a few dozen flops each: 32 ε × 10 m
        assert np.abs(lengths - ref_l).max() <= 32 * EPS * 10
        assert np.abs(jac - ref_a).max() <= 32 * EPS * 10
        # bar end points p + R s + o (coordinates ≤ 10 m, a 3-term product per coordinate): 32 ε
        # × 10 m; the base bars are the same numbers copied
        a, b = model.kin.bar_endpoints(q)
        assert np.abs(bars - np.stack([a, b], axis=1)).max() <= 32 * EPS * 10
        assert np.array_equal(bars[:3], np.stack([a, b], axis=1)[:3])
        assert np.abs(compiled.lengths(q, consts, np.empty(12)) - ref_l).max() <= 32 * EPS * 10


@pytest.mark.slow
def test_compiled_rk4_step_matches_rk4_on_the_reference_right_hand_side():
    from tensegrity_mj.plants.analytic_plant import _rk4_numpy

    d = Design.paper()
    model, consts = AnalyticModel(d), compiled.pack(d)
    for q, qd, rest, k in _states(d, np.random.default_rng(3), n=10):
        y = np.concatenate([q, qd])

        def rhs(_t, y, rest=rest, k=k):
            return np.concatenate([y[6:], model.qdd(y[:6], y[6:], rest_lengths=rest, stiffness=k)])

        ref = _rk4_numpy(rhs, y, 1e-3)
        fast = compiled.rk4_steps(y.copy(), 1e-3, 1, rest, k / rest, consts)
        # one step: y + dt·(weighted sum of q̈ that agree to ~1e-13 relative, see above)
        assert np.abs(fast - ref).max() <= 1e-12 * np.abs(ref).max()


@pytest.mark.slow
def test_reference_integration_is_the_same_with_and_without_the_kernels():
    d = Design.paper()
    q0 = d.prestress.q0 + np.array([0.03, 0.02, -0.025, 0.03, -0.02, 0.04])
    t_eval = np.linspace(0, 0.5, 26)
    fast = simulate(
        d,
        "rigid",
        q0,
        np.zeros(6),
        (0, 0.5),
        t_eval=t_eval,
        rtol=1e-12,
        atol=1e-12,
        stop_on_slack=False,
    )
    slow = simulate(
        d,
        "rigid",
        q0,
        np.zeros(6),
        (0, 0.5),
        t_eval=t_eval,
        rtol=1e-12,
        atol=1e-12,
        stop_on_slack=False,
        use_compiled=False,
    )
    # the right-hand sides agree to ~1e-15 relative; DOP853 at 1e-12 may take a different step
    # somewhere, after which the two differ by at most their tolerance: 10 × 1e-12 × |q| (|ψ| ≈ 5)
    assert np.abs(fast.q - slow.q).max() <= 10 * 1e-12 * 5.3


@pytest.mark.slow
def test_analytic_plant_rk4_is_the_same_compiled_or_not():
    from tensegrity_mj.plants.analytic_plant import AnalyticPlant

    d = Design.paper()
    plants = [AnalyticPlant(d, integrator="rk4", use_compiled=c) for c in (True, False)]
    for p in plants:
        p.reset_equilibrium()
        p.reset(p.q, np.array([0.05, -0.04, 0.03, -0.05, 0.04, 0.06]))
        for _ in range(50):
            p.step()
    fast, slow = (p.read() for p in plants)
    assert plants[0].compiled and not plants[1].compiled
    # 50 steps of right-hand sides that agree to ~1e-15 relative: 50 × 1e-14 × |q|
    assert np.abs(fast.q - slow.q).max() <= 50 * 1e-14 * 5.3
    assert np.abs(fast.jacobian - slow.jacobian).max() <= 32 * EPS * 10
    assert np.abs(fast.bars - slow.bars).max() <= 32 * EPS * 10
