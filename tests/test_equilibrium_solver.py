"""The engines' equilibrium solver (plants.rigid_cabin.solve_equilibrium, scipy.optimize.root)."""

import numpy as np
import pytest

from tensegrity_mj.errors import InfeasibleError
from tensegrity_mj.plants.rigid_cabin import solve_equilibrium

EPS = np.finfo(float).eps


def test_solver_reaches_the_rounding_floor_of_a_nonlinear_balance():
    """A stiff coupled balance r(q) = K (q − q*) + c sin(q − q*)³ (zero at q*), started 0.2 away.

    At the rounding floor |r| ~ ε·|K q*| (~1e-12 for |K| ~ 1e3, |q*| ~ 5), so |q − q*| ≲
    ‖K⁻¹‖·that ~ 1e-14: 1e-12 allows the central-difference Jacobian's inexactness."""
    rng = np.random.default_rng(0)
    a = rng.standard_normal((6, 6))
    stiffness = 1e3 * (a @ a.T / 6 + np.eye(6))
    q_star = np.array([5.2, 0.1, -0.2, 0.3, -0.1, 3.5])

    def residual(q):
        d = q - q_star
        return stiffness @ d + 50.0 * np.sin(d) ** 3

    q = solve_equilibrium(residual, q_star + 0.2 * rng.standard_normal(6), tol=1e-9)
    np.testing.assert_allclose(q, q_star, rtol=0, atol=1e-12)
    assert np.abs(residual(q)).max() <= 100 * EPS * np.abs(stiffness @ q_star).max()


def test_a_balance_without_a_zero_is_infeasible_not_a_wrong_answer():
    with pytest.raises(
        InfeasibleError, match=r"^no equilibrium found on the engine: residual 1 > 1e-09$"
    ):
        solve_equilibrium(lambda q: 1.0 + q * q, np.zeros(6), tol=1e-9)
