"""The tension distribution QP (tensegrity_mj.tension_distribution) against independent solutions.

Random problems (A ~ N(0, 1), 6×12, bounds [1, 20]) and the paper's A(q_g): feasibility against
scipy's HiGHS LP, optimality by the KKT conditions checked from the returned T alone, the
closest-within-bounds fallback against scipy's bounded least squares, continuity along a path.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import linprog, lsq_linear

from tensegrity_mj.errors import TensegrityError
from tensegrity_mj.tension_distribution import (
    CLOSEST_WEIGHT,
    INFEASIBLE,
    OPTIMAL,
    SINGULAR,
    TensionLimits,
    distribute,
)

LO, HI = 1.0, 20.0


def _problems(n_rows: int, seed: int):
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n_rows, 6, 12))
    # about 30 % of the rows feasible
    f = rng.normal(size=(n_rows, 6)) * rng.uniform(0.0, 20.0, size=(n_rows, 1))
    c = rng.uniform(LO, HI, size=(n_rows, 12))
    return A, f, c


def _lp_feasible(A, f, lo, hi) -> bool:
    res = linprog(
        np.zeros(A.shape[1]), A_eq=A, b_eq=f, bounds=list(zip(lo, hi, strict=False)), method="highs"
    )
    return res.status == 0


def test_feasible_exactly_where_the_lp_is():
    A, f, c = _problems(400, 1)
    d = distribute(A, f, LO, HI, c)
    assert 0.1 < d.feasible.mean() < 0.9  # both answers well represented
    lp = np.array([_lp_feasible(A[i], f[i], [LO] * 12, [HI] * 12) for i in range(len(A))])
    np.testing.assert_array_equal(d.feasible, lp)
    assert set(np.unique(d.status)) <= {OPTIMAL, INFEASIBLE}
    assert np.isnan(d.tensions[~d.feasible]).all()


def test_solution_satisfies_the_kkt_conditions():
    """T = c + Aᵀλ + μ_lo − μ_hi with μ ≥ 0 on the bounds T touches, A T = f, bounds held.

    λ is recovered from the free tendons by least squares; tolerances: the solver's steps lose
    ~cond(A)² ε relative (normal equations) on tensions of order 20 N: 1e-9 N absolute covers
    cond ≤ 10³ with margin; the multipliers' sign to −1e-8 (same scale, one more solve).
    """
    A, f, c = _problems(300, 2)
    d = distribute(A, f, LO, HI, c)
    assert d.feasible.sum() > 50
    for i in np.nonzero(d.feasible)[0]:
        T = d.tensions[i]
        np.testing.assert_allclose(A[i] @ T, f[i], rtol=0, atol=1e-9 * (1 + np.abs(f[i]).max()))
        assert T.min() >= LO - 1e-9 and T.max() <= HI + 1e-9
        at_lo, at_hi = np.isclose(T, LO, rtol=0, atol=1e-9), np.isclose(T, HI, rtol=0, atol=1e-9)
        free = ~(at_lo | at_hi)
        lam = np.linalg.lstsq(A[i][:, free].T, (T - c[i])[free], rcond=None)[0]
        mult = T - c[i] - A[i].T @ lam  # μ_lo − μ_hi
        np.testing.assert_allclose(mult[free], 0.0, atol=1e-8)
        assert (mult[at_lo] >= -1e-8).all() and (mult[at_hi] <= 1e-8).all()


def test_inside_the_bounds_it_is_the_closed_form_without_a_step():
    """Where c + A⁺(f − A c) lies within the bounds it is the answer, after no active-set step."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(50, 6, 12))
    c = np.full(12, 10.0)
    f = np.einsum("kmn,n->km", A, c) + rng.normal(size=(50, 6)) * 0.5
    w = np.linalg.solve(A @ A.swapaxes(1, 2), (f - A @ c)[..., None])[..., 0]
    closed = c + np.einsum("kmn,km->kn", A, w)
    inside = (closed > LO).all(1) & (closed < HI).all(1)
    assert inside.sum() > 40
    d = distribute(A, f, LO, HI, c)
    np.testing.assert_allclose(d.tensions[inside], closed[inside], rtol=0, atol=1e-12 * HI)
    assert (d.iterations[inside] == 0).all()


def test_pinned_tendons_give_the_direct_solve_of_the_others():
    """Bounds t_min = t_max on six tendons fix them; the other six are then the direct solve."""
    rng = np.random.default_rng(4)
    A = rng.normal(size=(6, 12))
    fixed = rng.uniform(5.0, 15.0, 6)
    active = rng.uniform(5.0, 15.0, 6)
    f = A[:, :6] @ active + A[:, 6:] @ fixed
    lo = np.concatenate([np.full(6, LO), fixed])
    hi = np.concatenate([np.full(6, HI), fixed])
    d = distribute(A, f, lo, hi)
    assert d.feasible
    direct = np.linalg.solve(A[:, :6], f - A[:, 6:] @ fixed)
    np.testing.assert_allclose(d.tensions[:6], direct, rtol=0, atol=1e-9)
    np.testing.assert_array_equal(d.tensions[6:], fixed)


def test_closest_within_bounds_matches_bounded_least_squares():
    """closest=True: argmin ½‖T − c‖² + ½W‖AT − f‖² over the box, as scipy's BVLS finds it.

    Agreement to 1e-6 N: BVLS's own tolerance (1e-10 relative on a system scaled by √W = 1e3).
    """
    A, f, c = _problems(120, 5)
    d = distribute(A, f, LO, HI, c, closest=True)
    bad = np.nonzero(~d.feasible)[0][:40]
    assert bad.size >= 20
    w = np.sqrt(CLOSEST_WEIGHT)
    for i in bad:
        res = lsq_linear(
            np.vstack([w * A[i], np.eye(12)]),
            np.concatenate([w * f[i], c[i]]),
            bounds=(LO, HI),
            method="bvls",
            tol=1e-12,
        )
        np.testing.assert_allclose(d.tensions[i], res.x, rtol=0, atol=1e-6)
    assert d.tensions[bad].min() >= LO and d.tensions[bad].max() <= HI


def test_continuous_along_a_path_through_active_set_changes():
    """T(s) along f(s) = f0 + s Δf: halving the sampling step halves the largest increment (a
    Lipschitz path; a jump would keep the largest increment the same)."""
    rng = np.random.default_rng(6)
    A = rng.normal(size=(6, 12))
    c = np.full(12, 10.0)
    f0 = A @ c
    direction = rng.normal(size=6) * 40.0
    jumps = []
    for n in (2000, 4000):
        s = np.linspace(0.0, 1.0, n)
        d = distribute(A, f0 + s[:, None] * direction, LO, HI, c)
        last = np.nonzero(~d.feasible)[0]
        end = last[0] if last.size else n
        assert end > n // 4  # the path crosses several bound changes before leaving
        T = d.tensions[:end]
        assert len({tuple(np.isclose(t, LO) | np.isclose(t, HI)) for t in T}) >= 3
        jumps.append(np.abs(np.diff(T, axis=0)).max())
    assert jumps[1] < 0.55 * jumps[0]


def test_singular_map_and_bad_input():
    A = np.zeros((6, 12))
    A[:5, :5] = np.eye(5)  # rank 5
    assert distribute(A, np.ones(6), LO, HI).status == SINGULAR
    with pytest.raises(TensegrityError, match="m <= n"):
        distribute(np.ones((12, 6)), np.ones(12), LO, HI)
    with pytest.raises(TensegrityError, match="t_min <= t_max"):
        distribute(np.eye(6, 12), np.ones(6), 5.0, 1.0)
    with pytest.raises(TensegrityError, match="finite"):
        distribute(np.eye(6, 12), np.full(6, np.nan), LO, HI)
    with pytest.raises(TensegrityError, match="t_max must exceed"):
        TensionLimits(50.0, 50.0)
    with pytest.raises(TensegrityError, match="t_min must be finite and >= 0"):
        TensionLimits(-1.0, 50.0)


def test_a_stack_solves_each_row_as_alone():
    A, f, c = _problems(30, 7)
    d = distribute(
        A.reshape(5, 6, 6, 12), f.reshape(5, 6, 6), LO, HI, c.reshape(5, 6, 12), closest=True
    )
    assert d.tensions.shape == (5, 6, 12) and d.status.shape == (5, 6)
    for i in (0, 7, 29):
        one = distribute(A[i], f[i], LO, HI, c[i], closest=True)
        np.testing.assert_array_equal(one.tensions, d.tensions.reshape(30, 12)[i])
