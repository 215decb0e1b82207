"""Tension distribution: the twelve tendon tensions that deliver one generalized force.

Twelve tendons hold a six-degree-of-freedom cabin, so at a pose q the tensions T (12,) that
deliver a generalized force f (6,) through the map A(q) = ∂l/∂q (6×12, the tendons push the
cabin with −A T, ``docs/conventions.md``) form a six-dimensional affine family. We take, of
those within the bounds, the one nearest a reference tension c:

    minimize ½‖T − c‖²   subject to   A T = f,   T_min ≤ T ≤ T_max.                (QP)

With the controller's sign convention f = u0 − u (the paper's eq 37 for the six active
tendons, ``A^a T^a = u0 − u``, extended to all twelve).

**Why this QP and not Pott's improved closed form.** The closed form is this QP without its
bounds, T = c + A⁺(f − A c) about the middle of the bounds; the improved form then pins each
tendon that leaves its bounds and solves again for the rest, never releasing one. It can fail
where a feasible T exists (a pinned tendon that should come off its bound), so the controller
would report infeasible where the workspace, an LP question, says reachable. The QP finds a T
exactly where one exists (it is feasible if and only if the LP is), and the dual active-set
method that solves it (Goldfarb & Idnani 1983, the algorithm of quadprog) *starts* from the
closed form and adds bounds one at a time, dropping one when its multiplier would turn
negative: inside the workspace, where no bound binds, it is the closed form after one check.
Infeasibility is a certificate, not a tolerance: the bound being added is linearly dependent
on the active ones and no active multiplier can give way (Farkas).

**Continuity in time.** The objective is strictly convex, so T is unique, and it is a
continuous function of (A, f, c) wherever the feasible set has a relative interior point
(the projection onto a polyhedron that moves continuously moves continuously; Lipschitz
under linear independence of the active constraints, which the method maintains). A(q(t))
and f(t) are continuous along a flight, so T(t) has no jumps: its active set changes where
a tendon reaches a bound with zero multiplier. No pull toward the previous T is needed (it
would only add lag). With c = the tensions at the equilibrium q_g, the first command at q_g
is exactly the prestress: T = c.

**Infeasible rows.** :func:`distribute` reports them (``feasible`` False; status
``infeasible``, ``singular`` for a rank-deficient A, ``iteration_limit``); the caller reports
a fault, never a silent clip. With ``closest=True`` their tensions are, instead of the last
iterate, the solution of the same QP with the wrench as a heavily weighted penalty,
``½‖T − c‖² + ½ W‖A T − f‖²`` within the bounds: augmented variables (T, y) with
A T + y/√W = f and y free keep the identity Hessian, so the same solver does it, and it is
always feasible.

**Implementation.** Plain numpy on stacks of rows (leading axes), every row taking its own
steps in lockstep (masks, no Python branch per row), no scipy: the controller's per-step call
and the workspace's many poses run the same function, and the arithmetic ports as it is to a
compiled kernel (a loop over rows of the same steps).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .checks import nonnegative, number
from .errors import TensegrityError

OPTIMAL, INFEASIBLE, SINGULAR, ITERATION_LIMIT = 1, 2, 3, 4
_RUNNING = 0
STATUS_NAMES = {
    OPTIMAL: "optimal",
    INFEASIBLE: "infeasible",
    SINGULAR: "singular",
    ITERATION_LIMIT: "iteration_limit",
}
#: cond₂(A) above which A(q) counts as singular: λ_min(AAᵀ) ≤ 1e-16 λ_max is below what a
#: double resolves in the Gram matrix (ε λ_max), so (AAᵀ)⁻¹ carries no digits
SINGULAR_COND = 1e8
#: ‖z‖² of a new bound's step below which it is taken as linearly dependent on the active
#: constraints (z is the normal's part orthogonal to them; the normal has norm 1)
DEPENDENT = 1e-10
#: relative tolerance on a bound: violations below 1e-9 × (1 + the row's largest bound or
#: reference, N) are rounding (the steps lose ~cond(A) ε ≈ 1e-13 relative)
BOUND_TOL = 1e-9
#: weight W of the wrench penalty in the closest-within-bounds tensions: 1 N (or N m) of
#: wrench error costs as much as 1000 N of departure from the reference
CLOSEST_WEIGHT = 1e6


@dataclasses.dataclass(frozen=True)
class TensionLimits:
    """Bounds on every tendon tension, T_min ≤ T ≤ T_max (N); T_max may be infinite."""

    t_min: float = 50.0
    t_max: float = 10000.0

    def __post_init__(self):
        lo = nonnegative("t_min", self.t_min, "N")
        hi = number("t_max", self.t_max, "N")
        if not hi > lo:  # also refuses NaN
            raise TensegrityError(f"t_max must exceed t_min = {lo:g} N, got {self.t_max!r}")
        object.__setattr__(self, "t_min", lo)
        object.__setattr__(self, "t_max", hi)


@dataclasses.dataclass(frozen=True)
class Distribution:
    """Tensions of a stack of rows and how each was found (leading shape of the inputs)."""

    tensions: np.ndarray  #: (..., n) N: the QP's solution; NaN (or the closest) where infeasible
    status: np.ndarray  #: (...,) int: OPTIMAL, INFEASIBLE, SINGULAR or ITERATION_LIMIT
    iterations: np.ndarray  #: (...,) active-set steps taken
    residual: np.ndarray  #: (..., m) A T − f of the returned tensions
    condition: np.ndarray  #: (...,) cond₂(A) = √(λ_max/λ_min) of AAᵀ (inf where singular)

    @property
    def feasible(self) -> np.ndarray:
        """(...,) bool: a T within the bounds delivers f exactly."""
        return self.status == OPTIMAL


def distribute(
    A, f, t_min, t_max, reference=None, *, closest: bool = False, max_iter: int | None = None
) -> Distribution:
    """Solve (QP) for every row: the tensions nearest ``reference`` delivering ``f`` within bounds.

    Parameters
    ----------
    A : (..., m, n) map from tensions to generalized force (m ≤ n; the tendons' ∂l/∂q)
    f : (..., m) the generalized force A T must equal
    t_min, t_max : bounds, broadcast to (..., n); −inf / inf leave a side open
    reference : (..., n) c, default the middle of the bounds (a finite bound where one is open)
    closest : infeasible rows get the closest-within-bounds tensions instead of NaN
    max_iter : active-set steps per row (default 20 n; the method is finite, this guards rounding)
    """
    A = np.asarray(A, dtype=float)
    if A.ndim < 2 or A.shape[-2] > A.shape[-1]:
        raise TensegrityError(f"A must have shape (..., m, n) with m <= n, got {A.shape}")
    m, n = A.shape[-2:]
    lead = np.broadcast_shapes(A.shape[:-2], np.shape(f)[:-1])
    A = np.broadcast_to(A, lead + (m, n)).reshape(-1, m, n)
    f = np.broadcast_to(np.asarray(f, dtype=float), lead + (m,)).reshape(-1, m)
    lo = np.broadcast_to(np.asarray(t_min, dtype=float), lead + (n,)).reshape(-1, n)
    hi = np.broadcast_to(np.asarray(t_max, dtype=float), lead + (n,)).reshape(-1, n)
    if np.any(lo > hi) or np.isnan(lo).any() or np.isnan(hi).any():
        raise TensegrityError("tension bounds must satisfy t_min <= t_max")
    c = (
        _default_reference(lo, hi)
        if reference is None
        else np.broadcast_to(np.asarray(reference, dtype=float), lead + (n,)).reshape(-1, n)
    )
    if not (np.isfinite(A).all() and np.isfinite(f).all() and np.isfinite(c).all()):
        raise TensegrityError("A, f and the reference tensions must be finite")
    max_iter = 20 * n if max_iter is None else int(max_iter)
    T, status, iters, cond = solve_rows(A, f, lo, hi, c, max_iter)
    bad = status != OPTIMAL
    if bad.any():
        if closest:
            T[bad] = closest_within_bounds(
                A[bad], f[bad], lo[bad], hi[bad], c[bad], max_iter=max_iter
            )
        else:
            T[bad] = np.nan
    residual = np.einsum("kmn,kn->km", A, T) - f
    return Distribution(
        T.reshape(lead + (n,)),
        status.reshape(lead),
        iters.reshape(lead),
        residual.reshape(lead + (m,)),
        cond.reshape(lead),
    )


def _default_reference(lo, hi) -> np.ndarray:
    mid = 0.5 * (lo + hi)
    one_side = np.where(np.isfinite(lo), lo, np.where(np.isfinite(hi), hi, 0.0))
    return np.where(np.isfinite(mid), mid, one_side)


def closest_within_bounds(
    A, f, lo, hi, c, *, weight: float = CLOSEST_WEIGHT, max_iter: int = 400
) -> np.ndarray:
    """argmin ½‖T − c‖² + ½ W‖A T − f‖² over lo ≤ T ≤ hi, rows (k, m, n): always feasible.

    Augmented variables x = (T, y), y = √W (f − A T) free: A T + y/√W = f keeps (QP)'s form.
    """
    k, m, n = A.shape
    aug = np.concatenate([A, np.broadcast_to(np.eye(m) / np.sqrt(weight), (k, m, m))], axis=2)
    free = np.full((k, m), np.inf)
    x = solve_rows(
        aug,
        f,
        np.concatenate([lo, -free], 1),
        np.concatenate([hi, free], 1),
        np.concatenate([c, np.zeros((k, m))], 1),
        max_iter,
    )[0]
    return x[:, :n]


def solve_rows(A, f, lo, hi, c, max_iter: int) -> tuple[np.ndarray, ...]:
    """The dual active-set method on rows (k, m, n): T (k, n), status, steps, cond₂(A) (k,).


    State per row: T (satisfies A T = f and the active bounds), ``active`` (+1 at the lower
    bound, −1 at the upper, 0 free), the multipliers of the active bounds (≥ 0), and the bound
    being added (``adding``, −1 for none) with its sign and multiplier so far.
    """
    k, m, n = A.shape
    s = _State.start(A, f, c, lo, hi)
    for _ in range(max_iter + 1):
        s.pick_violated(lo, hi)
        live = np.nonzero(s.status == _RUNNING)[0]
        if not live.size:
            break
        if s.steps[live].max() >= max_iter:
            s.status[live[s.steps[live] >= max_iter]] = ITERATION_LIMIT
            continue
        s.steps[live] += 1
        s.step(live, A, lo, hi)
    s.polish(A, f, lo, hi)
    return s.T, s.status, s.steps, s.cond


@dataclasses.dataclass
class _State:
    T: np.ndarray  #: (k, n)
    status: np.ndarray  #: (k,) int8
    active: np.ndarray  #: (k, n) int8: +1 lower, −1 upper, 0 free
    mult: np.ndarray  #: (k, n) multipliers of the active bounds
    adding: np.ndarray  #: (k,) index of the bound being added, −1 for none
    sign: np.ndarray  #: (k,) +1 adding a lower bound, −1 an upper
    mult_adding: np.ndarray  #: (k,) its multiplier so far
    steps: np.ndarray  #: (k,)
    tol: np.ndarray  #: (k,) N
    cond: np.ndarray  #: (k,) cond₂(A)

    @classmethod
    def start(cls, A, f, c, lo, hi) -> _State:
        """Pott's closed form about c: T = c + Aᵀ(AAᵀ)⁻¹(f − A c), every bound inactive."""
        k, m, n = A.shape
        gram = A @ A.swapaxes(1, 2)
        eig = np.linalg.eigvalsh(gram)
        with np.errstate(divide="ignore"):
            cond = np.sqrt(eig[:, -1] / np.maximum(eig[:, 0], 0.0))
        ok = cond < SINGULAR_COND
        w = _solve(gram, f - (A @ c[:, :, None])[:, :, 0], ok)
        T = c + (w[:, None, :] @ A)[:, 0]
        status = np.where(ok, _RUNNING, SINGULAR).astype(np.int8)
        bounds = np.abs(np.concatenate([lo, hi], 1))
        scale = np.max(np.where(bounds < np.inf, bounds, 0.0), axis=1)
        tol = BOUND_TOL * (1.0 + np.maximum(scale, np.abs(c).max(axis=1)))
        return cls(
            T,
            status,
            np.zeros((k, n), np.int8),
            np.zeros((k, n)),
            np.full(k, -1),
            np.zeros(k),
            np.zeros(k),
            np.zeros(k, np.int64),
            tol,
            cond,
        )

    def pick_violated(self, lo, hi) -> None:
        """Rows with no bound being added take their most violated free bound, or are optimal."""
        need = np.nonzero((self.status == _RUNNING) & (self.adding < 0))[0]
        if not need.size:
            return
        with np.errstate(invalid="ignore"):  # inf − inf cannot occur: T is finite
            below, above = lo[need] - self.T[need], self.T[need] - hi[need]
        worst = np.where(self.active[need] != 0, -np.inf, np.maximum(below, above))
        j = np.argmax(worst, axis=1)
        rows = np.arange(need.size)
        done = worst[rows, j] <= self.tol[need]
        self.status[need[done]] = OPTIMAL
        go, jg = need[~done], j[~done]
        self.adding[go] = jg
        self.sign[go] = np.where(below[~done, jg] >= above[~done, jg], 1.0, -1.0)
        self.mult_adding[go] = 0.0

    def step(self, live, A, lo, hi) -> None:
        """One step of every live row: toward the bound being added, or drop an active one."""
        Al, act, p, sg = A[live], self.active[live], self.adding[live], self.sign[live]
        rows = np.arange(live.size)
        free = (act == 0).astype(float)
        # A_F A_Fᵀ: invertible while the active constraints are linearly independent
        gram = (Al * free[:, None, :]) @ Al.swapaxes(1, 2)
        w = _solve(gram, Al[rows, :, p], np.ones(live.size, bool))
        atw = (w[:, None, :] @ Al)[:, 0]
        z = -free * atw  # the new normal's part orthogonal to the active constraints (sign aside)
        z[rows, p] += 1.0
        zeta = np.einsum("kn,kn->k", z, z)  # ‖z‖² from z itself: ~ε² cond⁴ where z = 0, not ε cond²
        # with only m tendons free, A_F is square and every bound is dependent on the active set
        dependent = (zeta <= DEPENDENT) | (free.sum(axis=1) <= Al.shape[1])
        z *= np.where(dependent, 0.0, sg)[:, None]
        r_bound = -act * sg[:, None] * atw  # the active bounds' multiplier rates (0 where free)
        Tp = self.T[live, p]
        value = np.where(sg > 0, Tp - lo[live, p], hi[live, p] - Tp)  # < 0: the bound is violated
        with np.errstate(divide="ignore"):
            t_full = np.where(dependent, np.inf, -value / np.where(dependent, 1.0, zeta))
            shrink = (act != 0) & (r_bound > 1e-12)
            ratio = np.where(shrink, self.mult[live] / np.where(shrink, r_bound, 1.0), np.inf)
        drop = np.argmin(ratio, axis=1)
        t_part = ratio[rows, drop]
        t = np.minimum(t_full, t_part)
        stuck = ~np.isfinite(t)  # dependent and no multiplier can give way: no T exists
        self.status[live[stuck]] = INFEASIBLE
        go = ~stuck
        self.T[live[go]] += t[go, None] * z[go]
        self.mult[live[go]] = np.maximum(self.mult[live[go]] - t[go, None] * r_bound[go], 0.0)
        self.mult_adding[live[go]] += t[go]
        self._add_or_drop(live, go & (t_full <= t_part), go & (t_full > t_part), drop, lo, hi)

    def _add_or_drop(self, live, full, part, drop, lo, hi) -> None:
        r = live[full]
        p = self.adding[r]
        self.active[r, p] = self.sign[r].astype(np.int8)
        self.mult[r, p] = self.mult_adding[r]
        self.T[r, p] = np.where(self.sign[r] > 0, lo[r, p], hi[r, p])  # exactly on the bound
        self.adding[r] = -1
        r, d = live[part], drop[part]
        self.active[r, d] = 0
        self.mult[r, d] = 0.0

    def polish(self, A, f, lo, hi) -> None:
        """Optimal rows that took steps: active tendons exactly on their bounds, the free ones
        projected onto A T = f (the closed form of a row that took none satisfies both already)."""
        r = np.nonzero((self.status == OPTIMAL) & (self.steps > 0))[0]
        if not r.size:
            return
        act = self.active[r]
        T = np.where(act > 0, lo[r], np.where(act < 0, hi[r], self.T[r]))
        free = (act == 0).astype(float)
        Ar = A[r]
        gram = (Ar * free[:, None, :]) @ Ar.swapaxes(1, 2)
        w = _solve(gram, f[r] - (Ar @ T[:, :, None])[:, :, 0], np.ones(r.size, bool))
        self.T[r] = T + free * (w[:, None, :] @ Ar)[:, 0]


def _solve(gram, rhs, ok) -> np.ndarray:
    """gram⁻¹ rhs for rows with ``ok`` (zeros elsewhere); exactly singular rows: least squares."""
    out = np.zeros(rhs.shape)
    idx = np.nonzero(ok)[0]
    if not idx.size:
        return out
    try:
        out[idx] = np.linalg.solve(gram[idx], rhs[idx][..., None])[..., 0]
    except np.linalg.LinAlgError:
        out[idx] = np.stack(
            [
                np.linalg.lstsq(g, b, rcond=None)[0]
                for g, b in zip(gram[idx], rhs[idx], strict=False)
            ]
        )
    return out
