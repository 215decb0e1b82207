"""Controller bounds (eq 40) on the paper's grid: the structured evaluation against a naive one."""

import math

import numpy as np
import pytest

from analytic.bounds import BoundsGrid, controller_bounds, naive_point_values
from tensegrity_mj.model.design import Design

EPS = np.finfo(float).eps
Q_G_PAPER = np.array([math.radians(302.1743), 0, 0, 0, 0, 3.46031])  # paper variant's q_g at 140 kg


@pytest.fixture(scope="module")
def bounds():
    return controller_bounds(Design.paper(), Q_G_PAPER, variant="paper")


@pytest.mark.slow
def test_grid_is_the_papers(bounds):
    # 13 angles (±30° by 5°) cubed, 5 positions (±b/3 by b/6) cubed, 51 masses (90..190 by 2 kg)
    assert bounds.n_points == 13**3 * 5**3 * 51 == 14_005_875


@pytest.mark.slow
def test_structured_bounds_equal_the_naive_evaluation(bounds):
    d = Design.paper()
    grid = BoundsGrid.paper(Q_G_PAPER, d.base_side)
    poses = grid.poses()
    rng = np.random.default_rng(1)
    active = (1, 2, 3, 4, 5, 6)
    # every sampled point lies within the bounds (each naive value is one the grid maximises over)
    for i in rng.choice(len(poses), 40, replace=False):
        lo, hi, sig, f = naive_point_values(
            d, Q_G_PAPER, active, poses[i], rng.choice(grid.masses), variant="paper"
        )
        assert bounds.beta0 <= lo * (1 + 1e-12) and hi <= bounds.beta1 * (1 + 1e-12)
        assert sig <= bounds.beta2 * (1 + 1e-12) and f <= bounds.beta3 * (1 + 1e-12)
    # and the maximum of ‖F‖ is attained where the structured search says, to rounding
    q, mu = bounds.argmax_beta3
    assert naive_point_values(d, Q_G_PAPER, active, q, mu, variant="paper")[3] == pytest.approx(
        bounds.beta3, rel=1e-12
    )


@pytest.mark.slow
def test_mass_convexity_shortcut_is_exact():
    # ‖F(q, μ)‖ is convex in μ, so no interior mass beats both ends: check on random poses
    d = Design.paper()
    grid = BoundsGrid.paper(Q_G_PAPER, d.base_side)
    poses = grid.poses()
    rng = np.random.default_rng(2)
    for i in rng.choice(len(poses), 10, replace=False):
        vals = [
            naive_point_values(d, Q_G_PAPER, (1, 2, 3, 4, 5, 6), poses[i], m, variant="paper")[3]
            for m in grid.masses
        ]
        assert max(vals) == pytest.approx(max(vals[0], vals[-1]), rel=1e-12)


@pytest.mark.slow
def test_paper_bounds_cover_the_paper_variant_but_not_the_rigid_beta3(bounds):
    # eq 52: β0 = 90, β1 = 700, β2 = 500, β3 = 40000 — valid bounds must satisfy β0 ≤ min, others
    # ≥ max
    assert bounds.beta0 == pytest.approx(90.0)  # the lightest cabin mass
    assert bounds.beta1 <= 700 and bounds.beta2 <= 500 and bounds.beta3 <= 40000
    rigid = controller_bounds(
        Design.paper(), np.array([math.radians(300.0), 0, 0, 0, 0, 3.49589]), variant="rigid"
    )
    assert rigid.beta3 > 40000  # docs/errata.md: the printed β3 does not bound the rigid structure
