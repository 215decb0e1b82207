"""Statics: feasible equilibria under gravity, stiffness, bar clearance, active tendons.

* **Equilibria** (eqs 7–8): ``F(q; M_t) = A(q) T(q) + Ĝ(M_t) = 0`` in the full 6-D q, solved by
  Newton's method (Jacobian ``∂F/∂q = K(q)``, the analytic Hessian of V) with continuation in
  M_t from 0 (where q0 is the solution) and a tangent predictor ``dq/dM = −K⁻¹ ∂Ĝ/∂M``.
  Newton uses the smooth two-sided spring law (tension may go negative); feasibility
  (eq 8) is checked on the result, so along a feasible branch the pull-only model and
  the smooth model coincide. The branch stops where a tendon goes slack (the slack mass is
  found by Brent's method on min T_n), where bars come closer than ``min_distance`` or at
  the requested mass.
* **Stiffness** ``K = ∂²V/∂q²`` with ``V = ½ Σ_taut (k/l_r)(l − l_r)²``: closed form
  ``Σ (k/l_r) ∂l ∂lᵀ + T ∂²l`` from :meth:`analytic.kinematics.Kinematics.length_hessians`
  (tests check it against central differences of the closed-form A T). Compared with the
  printed eqs 28–30 by :func:`k0_closed_form`.
* **Clearance** (eqs 31–32): the box-constrained QP for the squared axis distance of two
  bars is solved exactly (interior stationary point, the four edges with the 1-D minimiser
  clipped to [0, 1], which includes the corners); ``d = √min``.
* **Active tendons**: σ_min of every 6-column submatrix of A(q_g) (C(12,6) = 924 sets).
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from types import SimpleNamespace

import numpy as np
from scipy.optimize import brentq

from .dynamics import AnalyticModel
from .errors import AnalyticError, InfeasibleError
from .kinematics import BAR_LABELS, TENDON_LABELS, Kinematics

#: 15 unordered bar pairs (indices into kinematics.BARS).
BAR_PAIRS = tuple(itertools.combinations(range(6), 2))
#: Upper end of an open-ended continuation (kg).
MASS_CAP = 1.0e4


# =========================================================================== clearance
def segment_distance_sq(p1, q1, p2, q2):
    """Exact solution of eqs 31–32: min over 0 ≤ w1, w2 ≤ 1 of ‖a + w2 v2 − w1 v1‖².

    ``a = p2 − p1``, ``v1 = q1 − p1``, ``v2 = q2 − p2`` (bar 1 from p1 to q1, bar 2 from p2 to q2).
    All inputs (..., 3); returns (min squared distance (...), w1 (...), w2 (...)). The objective
    ``wᵀHw + fᵀw + c`` is convex; its minimum over the box is the interior stationary point when
    that lies inside, otherwise on an edge, where the 1-D minimiser clipped to [0, 1] is exact.
    """
    p1, q1, p2, q2 = (np.asarray(x, dtype=float) for x in (p1, q1, p2, q2))
    a, v1, v2 = p2 - p1, q1 - p1, q2 - p2
    h11, h22, h12 = np.sum(v1 * v1, -1), np.sum(v2 * v2, -1), np.sum(v1 * v2, -1)
    av1, av2 = np.sum(a * v1, -1), np.sum(a * v2, -1)

    def obj(w1, w2):
        d = a + w2[..., None] * v2 - w1[..., None] * v1
        return np.sum(d * d, -1)

    cands = []
    det = h11 * h22 - h12 * h12
    with np.errstate(divide="ignore", invalid="ignore"):
        # interior: ∂/∂w1 = 2(h11 w1 − h12 w2 − a·v1) = 0, ∂/∂w2 = 2(h22 w2 − h12 w1 + a·v2) = 0
        w1i = (h22 * av1 - h12 * av2) / det
        w2i = (h12 * av1 - h11 * av2) / det
    inside = (det > 1e-14 * h11 * h22) & (w1i >= 0) & (w1i <= 1) & (w2i >= 0) & (w2i <= 1)
    w1i, w2i = np.where(inside, w1i, 0.0), np.where(inside, w2i, 0.0)
    fi = np.where(inside, obj(w1i, w2i), np.inf)
    cands.append((fi, w1i, w2i))
    for w1v in (0.0, 1.0):
        w1 = np.full_like(h11, w1v)
        w2 = np.clip((h12 * w1 - av2) / h22, 0.0, 1.0)
        cands.append((obj(w1, w2), w1, w2))
    for w2v in (0.0, 1.0):
        w2 = np.full_like(h11, w2v)
        w1 = np.clip((av1 + h12 * w2) / h11, 0.0, 1.0)
        cands.append((obj(w1, w2), w1, w2))
    f = np.stack([c[0] for c in cands], -1)
    k = np.argmin(f, axis=-1)[..., None]
    pick = lambda j: np.take_along_axis(np.stack([c[j] for c in cands], -1), k, -1)[..., 0]  # noqa: E731
    return np.maximum(pick(0), 0.0), pick(1), pick(2)


def bar_distances(kin: Kinematics, q):
    """Axis distances of the 15 bar pairs (..., 15), m, order :data:`BAR_PAIRS`."""
    A, B = kin.bar_endpoints(q)
    i, j = np.array(BAR_PAIRS).T
    d2, _, _ = segment_distance_sq(A[..., i, :], B[..., i, :], A[..., j, :], B[..., j, :])
    return np.sqrt(d2)


def min_bar_distance(kin: Kinematics, q):
    """(distance (...), pair labels of the closest pair for scalar q)."""
    d = bar_distances(kin, q)
    k = np.argmin(d, axis=-1)
    if np.ndim(k) == 0:
        i, j = BAR_PAIRS[int(k)]
        return float(d[k]), (BAR_LABELS[i], BAR_LABELS[j])
    return d.min(axis=-1), None


def overlap_h0(alpha, delta, bar_length):
    """Eq 21: h0 = −l cosδ cos(α + 60°)/cos(α − 60°) (recomputed here, vectorised)."""
    return -bar_length * np.cos(delta) * np.cos(alpha + np.pi / 3) / np.cos(alpha - np.pi / 3)


def clearance_map(alpha, delta, bar_length=5.0, base_side=3.33):
    """d(α, δ): min bar distance at the prestressable configuration q0 over a grid.

    ``alpha``, ``delta`` (rad) 1-D arrays; returns (len(alpha), len(delta)). q0 is the same for
    both variants, so no variant is needed. NaN where eq 20 (0 < h0 < l cosδ) fails.
    """
    alpha, delta = np.asarray(alpha, float), np.asarray(delta, float)
    out = np.full((alpha.size, delta.size), np.nan)
    for ia, a in enumerate(alpha):
        for idd, d in enumerate(delta):
            h0 = float(overlap_h0(a, d, bar_length))
            if not (0.0 < h0 < bar_length * math.cos(d)):
                continue
            des = SimpleNamespace(alpha=a, delta=d, bar_length=bar_length, base_side=base_side)
            kin = Kinematics(des, "rigid")
            q0 = np.array([math.radians(300.0), 0, 0, 0, 0, 2 * bar_length * math.cos(d) - h0])
            out[ia, idd] = bar_distances(kin, q0).min()
    return out


# =========================================================================== stiffness
def k0_closed_form(design) -> np.ndarray:
    """Diagonal of K0 as printed in eqs 28–30 (6,): [K11, K11/2, K11/2, K44, K44, K44]."""
    ps = design.prestress
    l, b, a, d = design.bar_length, design.base_side, design.alpha, design.delta
    ts, td = ps.saddle_tension / ps.saddle_length, ps.diagonal_tension / ps.diagonal_length
    k11 = 2 * b**2 * (ts + td) + 2 * math.sqrt(3) * l * b * math.sin(d) * (
        ts * math.sin(a + math.pi / 3) + td * math.sin(a)
    )
    k44 = 12 * (ts + td)
    return np.array([k11, k11 / 2, k11 / 2, k44, k44, k44])


@dataclasses.dataclass
class StiffnessResult:
    K: np.ndarray  #: (6, 6) ∂²V/∂q², units N·m/rad², N/rad, N/m by block
    eigenvalues: np.ndarray  #: ascending
    stable: bool  #: all eigenvalues > 0 (strict local minimum of V + M_t g Z)


def stiffness_analysis(model: AnalyticModel, q, rest_lengths=None) -> StiffnessResult:
    K = model.stiffness_matrix(q, rest_lengths)
    K = 0.5 * (K + K.T)
    ev = np.linalg.eigvalsh(K)
    tol = 1e-9 * np.max(np.abs(ev))  # eigenvalues within round-off of 0 are not "positive"
    return StiffnessResult(K=K, eigenvalues=ev, stable=bool(np.all(ev > tol)))


# =========================================================================== equilibria
def _newton(model: AnalyticModel, q, mass, rest_lengths, tol=1e-10, maxit=50):
    """Newton on A T + Ĝ = 0 (smooth spring law). Returns (q, residual norm, iterations)."""
    G = model.gravity_force(mass)
    scale = max(1.0, mass * model.g, float(np.max(model.stiffness)))
    for it in range(maxit):
        F = model.generalized_tendon_force(q, rest_lengths, signed=True) + G
        res = float(np.linalg.norm(F))
        if res < tol * scale:
            return q, res, it
        K = model.stiffness_matrix(q, rest_lengths, signed=True)
        try:
            dq = np.linalg.solve(K, -F)
        except np.linalg.LinAlgError:
            break
        # damp very large steps (|Δψ| > 0.2 rad or |Δx| > 0.2 m) to stay on the branch
        s = min(1.0, 0.2 / max(np.max(np.abs(dq)), 1e-300))
        q = q + s * dq
    F = model.generalized_tendon_force(q, rest_lengths, signed=True) + G
    res = float(np.linalg.norm(F))
    if res < tol * scale * 1e3:
        return q, res, maxit
    raise InfeasibleError(f"Newton did not converge at M_t = {mass:.6g} kg (residual {res:.3g} N)")


def _tangent(model, q, rest_lengths):
    K = model.stiffness_matrix(q, rest_lengths, signed=True)
    dG = np.zeros(6)
    dG[5] = model.g
    return np.linalg.solve(K, -dG)


@dataclasses.dataclass
class ContinuationResult:
    """The feasible branch q_g(M_t) from M_t = 0 (arrays over the points of the branch)."""

    variant: str
    mass: np.ndarray  #: (N,) kg
    q: np.ndarray  #: (N, 6)
    tensions: np.ndarray  #: (N, 12) N (smooth law; all > 0 on a feasible branch)
    min_bar_distance: np.ndarray  #: (N,) m
    residual: np.ndarray  #: (N,) ‖A T + Ĝ‖, N
    stop_reason: str  #: 'mass' | 'slack' | 'bars' | 'newton'
    stop_mass: float | None = None  #: mass where the branch ends (slack / clearance), kg
    slack_tendon: int | None = None  #: paper number of the tendon going slack
    closest_pair: tuple | None = None

    @property
    def psi_deg(self):
        return np.degrees(self.q[:, 0])

    @property
    def z(self):
        return self.q[:, 5]

    def as_dict(self) -> dict:
        return {
            "variant": self.variant,
            "mass": self.mass.tolist(),
            "psi_deg": self.psi_deg.tolist(),
            "z": self.z.tolist(),
            "q": self.q.tolist(),
            "tensions": self.tensions.tolist(),
            "min_bar_distance": self.min_bar_distance.tolist(),
            "stop_reason": self.stop_reason,
            "stop_mass": self.stop_mass,
            "slack_tendon": self.slack_tendon,
        }


def continuation(
    design,
    mass_max=None,
    variant: str = "rigid",
    n_steps: int = 50,
    rest_lengths=None,
    min_distance=None,
    max_step: float | None = None,
) -> ContinuationResult:
    """Follow the feasible equilibrium branch from M_t = 0 up to ``mass_max`` (kg).

    ``mass_max=None`` continues until a tendon goes slack or bars touch (steps of
    ``max_step``, default 10 kg, up to ``MASS_CAP`` = 10⁴ kg). ``min_distance`` defaults to the bar
    diameter ``2 design.bar_radius``. The last point is the exact end of the branch (slack /
    clearance mass located by Brent's method to 1e-9 kg) when it ends early.
    """
    model = AnalyticModel(design, variant, rest_lengths)
    lr = model.rest_lengths
    dmin = 2.0 * design.bar_radius if min_distance is None else float(min_distance)
    if mass_max is None:
        step = 10.0 if max_step is None else float(max_step)
        masses = np.arange(0.0, MASS_CAP + step, step)
    else:
        if not (math.isfinite(mass_max) and mass_max >= 0):
            raise AnalyticError(f"mass_max must be finite and >= 0 (kg), got {mass_max!r}")
        n = max(int(n_steps), 1)
        if max_step is not None:
            n = max(n, int(math.ceil(mass_max / max_step)))
        masses = np.linspace(0.0, mass_max, n + 1)

    q = np.asarray(design.prestress.q0, float)
    if rest_lengths is not None:
        q, _, _ = _newton(model, q, 0.0, lr)
    rows = []
    stop, stop_mass, slack_n, pair = "mass", None, None, None

    def solve_at(m, q_prev, m_prev):
        qp = q_prev + (m - m_prev) * _tangent(model, q_prev, lr)
        return _newton(model, qp, m, lr)

    def record(m, q_, res):
        t = model.tensions(q_, lr, signed=True)
        d, pr = min_bar_distance(model.kin, q_)
        rows.append((m, q_, t, d, res))
        return t, d, pr

    m_prev = 0.0
    q, res, _ = _newton(model, q, 0.0, lr)
    t, d, _ = record(0.0, q, res)
    for m in masses[1:]:
        try:
            q_new, res, _ = solve_at(m, q, m_prev)
        except InfeasibleError:
            stop, stop_mass = "newton", float(m)
            break
        t_new = model.tensions(q_new, lr, signed=True)
        d_new, _ = min_bar_distance(model.kin, q_new)
        if np.min(t_new) <= 0.0 or d_new < dmin:
            slack = np.min(t_new) <= 0.0
            q_ref, m_ref = q, m_prev

            def g(mm, q_ref=q_ref, m_ref=m_ref, slack=slack):
                qq, _, _ = solve_at(mm, q_ref, m_ref) if mm > m_ref else (q_ref, 0, 0)
                if slack:
                    return float(np.min(model.tensions(qq, lr, signed=True)))
                return float(min_bar_distance(model.kin, qq)[0] - dmin)

            ms = brentq(g, m_ref, m, xtol=1e-9, rtol=1e-14)
            qs, res_s, _ = solve_at(ms, q_ref, m_ref)
            ts_, _, pair = record(ms, qs, res_s)
            stop, stop_mass = ("slack", float(ms)) if slack else ("bars", float(ms))
            if slack:
                slack_n = int(np.argmin(ts_)) + 1
            break
        q, m_prev = q_new, m
        record(m, q, res)
    mass, qs, ts, ds, rs = (np.array(x) for x in zip(*rows, strict=False))
    return ContinuationResult(
        variant=variant,
        mass=mass,
        q=qs,
        tensions=ts,
        min_bar_distance=ds,
        residual=rs,
        stop_reason=stop,
        stop_mass=stop_mass,
        slack_tendon=slack_n,
        closest_pair=pair,
    )


@dataclasses.dataclass
class Equilibrium:
    variant: str
    mass: float
    q: np.ndarray  #: q_g (6,)
    tensions: np.ndarray  #: (12,) N
    residual: float  #: ‖A T + Ĝ‖ N
    min_bar_distance: float
    closest_pair: tuple
    branch: ContinuationResult

    @property
    def psi_deg(self) -> float:
        return math.degrees(self.q[0])

    @property
    def z(self) -> float:
        return float(self.q[5])


def equilibrium(
    design,
    mass=None,
    variant: str = "rigid",
    rest_lengths=None,
    max_step: float = 5.0,
    min_distance=None,
) -> Equilibrium:
    """Feasible equilibrium q_g for cabin mass ``mass`` (default ``design.mass``) by continuation.

    Raises :class:`~analytic.errors.InfeasibleError` when the branch from M_t = 0 ends
    (a tendon goes slack, bars touch, Newton fails) before ``mass``.
    """
    m = float(design.mass if mass is None else mass)
    if not (math.isfinite(m) and m >= 0):
        raise AnalyticError(f"mass must be finite and >= 0 (kg), got {mass!r}")
    br = continuation(
        design,
        m,
        variant,
        n_steps=1,
        rest_lengths=rest_lengths,
        max_step=max_step,
        min_distance=min_distance,
    )
    if br.stop_reason != "mass":
        what = {
            "slack": f"tendon {br.slack_tendon} goes slack",
            "bars": "bars come within "
            f"{2 * design.bar_radius if min_distance is None else min_distance:.3g} m",
            "newton": "Newton's method fails",
        }[br.stop_reason]
        raise InfeasibleError(
            f"mass {m:.6g} kg cannot be carried ({variant} variant): {what} at "
            f"M_t = {br.stop_mass:.6g} kg"
        )
    model = AnalyticModel(design, variant, rest_lengths)
    q = br.q[-1]
    d, pair = min_bar_distance(model.kin, q)
    return Equilibrium(
        variant=variant,
        mass=m,
        q=q,
        tensions=br.tensions[-1],
        residual=float(br.residual[-1]),
        min_bar_distance=d,
        closest_pair=pair,
        branch=br,
    )


# =========================================================================== active tendons
@dataclasses.dataclass
class ActiveSetResult:
    sets: np.ndarray  #: (924, 6) tendon numbers (1-based), sorted by σ_min descending
    sigma_min: np.ndarray  #: (924,)

    @property
    def best(self) -> list[int]:
        return [int(x) for x in self.sets[0]]

    @property
    def runner_up(self) -> list[int]:
        return [int(x) for x in self.sets[1]]


def active_tendon_selection(A) -> ActiveSetResult:
    """σ_min of A[:, S] for every 6-subset S of the 12 tendons (A is 6 × 12)."""
    A = np.asarray(A, float)
    if A.shape != (6, 12):
        raise AnalyticError(f"A must have shape (6, 12), got {A.shape}")
    combos = np.array(list(itertools.combinations(range(12), 6)))
    sub = np.swapaxes(A[:, combos], 0, 1)  # (924, 6, 6)
    sv = np.linalg.svd(sub, compute_uv=False)[:, -1]
    order = np.argsort(-sv, kind="stable")
    return ActiveSetResult(sets=combos[order] + 1, sigma_min=sv[order])


# =========================================================================== report / plot
def statics_report(design, mass=None, variant: str = "rigid") -> dict:
    """JSON-ready statics summary of ``design`` at cabin mass ``mass`` (default design.mass)."""
    eq = equilibrium(design, mass, variant)
    model = AnalyticModel(design, variant)
    st = stiffness_analysis(model, eq.q)
    st0 = stiffness_analysis(model, design.prestress.q0)
    act = active_tendon_selection(model.jacobian(eq.q))
    d0, pair0 = min_bar_distance(model.kin, design.prestress.q0)
    br = eq.branch
    return {
        "variant": variant,
        "mass": eq.mass,
        "psi_deg": eq.psi_deg,
        "z": eq.z,
        "q": eq.q.tolist(),
        "tensions": eq.tensions.tolist(),
        "rest_lengths": model.rest_lengths.tolist(),
        "residual": eq.residual,
        "min_bar_distance": eq.min_bar_distance,
        "closest_bar_pair": list(eq.closest_pair),
        "min_bar_distance_along_branch": float(np.min(br.min_bar_distance)),
        "clearance_q0": d0,
        "closest_bar_pair_q0": list(pair0),
        "stiffness_eigenvalues": st.eigenvalues.tolist(),
        "stable": st.stable,
        "stiffness_eigenvalues_q0": st0.eigenvalues.tolist(),
        "stiffness_diag_q0": np.diag(st0.K).tolist(),
        "k0_closed_form_eqs_28_30": k0_closed_form(design).tolist(),
        "active_tendons": act.best,
        "active_sigma_min": float(act.sigma_min[0]),
        "runner_up_tendons": act.runner_up,
        "runner_up_sigma_min": float(act.sigma_min[1]),
        "tendon_labels": list(TENDON_LABELS),
    }
