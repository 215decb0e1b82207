"""Time integration of eq 2 with scipy's DOP853 (8th-order Dormand–Prince).

State ``y = [q, q̇]`` (12,). Terminal events: a tendon going slack (``l_n − l_rn`` crossing 0
downwards; the pull-only law has a kink there, so the run stops rather than stepping over it)
and leaving a box domain ``lo ≤ q ≤ hi`` (optional).

The right-hand side and the slack events use the compiled kernels of :mod:`.compiled` when
numba is there and no extra force is given (``use_compiled``), else the numpy model; the two
agree to round-off (tests/analytic/test_compiled.py).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.integrate import solve_ivp

from . import compiled
from .dynamics import AnalyticModel
from .errors import AnalyticError, IntegrationError
from .kinematics import check_q


@dataclasses.dataclass
class Trajectory:
    t: np.ndarray  #: (N,) s
    q: np.ndarray  #: (N, 6)
    qd: np.ndarray  #: (N, 6)
    status: str  #: 'done' | 'slack' | 'domain'
    event_time: float | None = None
    slack_tendon: int | None = None  #: paper number (1..12) of the tendon that went slack
    nfev: int = 0
    sol: object = None  #: dense output (callable t -> y) when requested


def simulate(
    design,
    variant: str = "rigid",
    q0=None,
    qdot0=None,
    t_span=(0.0, 1.0),
    rest_lengths=None,
    t_eval=None,
    rtol: float = 1e-12,
    atol: float = 1e-12,
    box=None,
    stop_on_slack: bool = True,
    extra_force=None,
    dense_output: bool = False,
    max_step: float = np.inf,
    use_compiled: bool | None = None,
) -> Trajectory:
    """Integrate M q̈ + C q̇ + A T + Ĝ = Q_extra from (q0, q̇0).

    Parameters
    ----------
    design : Design
    variant : 'rigid' | 'paper'
    q0, qdot0 : (6,) initial state; default the prestressable configuration at rest.
    t_span : (t0, t1) s
    rest_lengths : (12,) optional override of the eq 25 rest lengths.
    box : (lo, hi), each (6,), optional domain; leaving it ends the run (status 'domain').
    extra_force : callable ``f(t, q, qd) -> (6,)`` generalized force, or a constant (6,) array.
    use_compiled : the compiled right-hand side (default: when numba is there and no extra force).
    """
    model = AnalyticModel(design, variant, rest_lengths)
    q0, qd0, t_span = _initial(design, q0, qdot0, t_span)
    fext = _extra_force(extra_force)
    rhs, lengths = _right_hand_side(model, design, variant, fext, use_compiled)
    events = _slack_events(lengths, model.rest_lengths, q0) if stop_on_slack else []
    if box is not None:
        events.append(_box_event(box, q0))
    sol = solve_ivp(
        rhs,
        t_span,
        np.concatenate([q0, qd0]),
        method="DOP853",
        rtol=rtol,
        atol=atol,
        t_eval=t_eval,
        events=events or None,
        dense_output=dense_output,
        max_step=max_step,
    )
    if sol.status == -1:
        raise IntegrationError(f"integration failed: {sol.message}")
    status, t_ev, slack_n = "done", None, None
    if sol.status == 1:
        i = next(i for i, te in enumerate(sol.t_events) if len(te))
        t_ev = float(sol.t_events[i][0])
        status, slack_n = ("slack", i + 1) if stop_on_slack and i < 12 else ("domain", None)
    y = sol.y.T
    return Trajectory(
        t=sol.t,
        q=y[:, :6],
        qd=y[:, 6:],
        status=status,
        event_time=t_ev,
        slack_tendon=slack_n,
        nfev=sol.nfev,
        sol=sol.sol if dense_output else None,
    )


def _initial(design, q0, qdot0, t_span):
    q0 = np.asarray(design.prestress.q0 if q0 is None else check_q(q0, "q0"), float)
    qd0 = np.zeros(6) if qdot0 is None else np.asarray(check_q(qdot0, "qdot0"), float)
    if q0.shape != (6,) or qd0.shape != (6,):
        raise AnalyticError(f"q0 and qdot0 must have shape (6,), got {q0.shape} and {qd0.shape}")
    t_span = tuple(float(x) for x in t_span)
    if len(t_span) != 2 or not np.all(np.isfinite(t_span)) or t_span[1] <= t_span[0]:
        raise AnalyticError(f"t_span must be (t0, t1) with t1 > t0, got {t_span}")
    return q0, qd0, t_span


def _extra_force(extra_force):
    """``f(t, q, q̇)`` from a callable, a constant (6,) force or None."""
    if callable(extra_force) or extra_force is None:
        return extra_force
    f0 = np.asarray(extra_force, float)
    if f0.shape != (6,):
        raise AnalyticError(f"extra_force must have shape (6,), got {f0.shape}")
    return lambda t, q, qd: f0


def _right_hand_side(model, design, variant, fext, use_compiled):
    """(rhs(t, y), tendon_lengths(q)): compiled when numba is there, no extra force acts and it is
    not refused."""
    lr = model.rest_lengths
    if compiled.AVAILABLE and fext is None and (use_compiled is None or use_compiled):
        consts, rate = compiled.pack(design, variant), model.stiffness / lr
        compiled_rhs = lambda t, y: compiled.rhs(y, lr, rate, consts, np.empty(12))  # noqa: E731
        return compiled_rhs, lambda q: compiled.lengths(
            np.ascontiguousarray(q), consts, np.empty(12)
        )

    def rhs(t, y):
        q, qd = y[:6], y[6:]
        f = None if fext is None else fext(t, q, qd)
        return np.concatenate([qd, model.qdd(q, qd, extra_force=f)])

    return rhs, model.tendon_lengths


def _slack_events(lengths, lr, q0) -> list:
    """Terminal events: tendon n's length crossing its rest length downwards (the pull-only law's
    kink)."""
    if np.any(lengths(q0) <= lr):
        raise AnalyticError("a tendon is slack at q0; pass stop_on_slack=False to integrate anyway")
    events = []
    for n in range(12):

        def ev(t, y, n=n):
            return float(lengths(y[:6])[n] - lr[n])

        ev.terminal, ev.direction = True, -1.0  # type: ignore[attr-defined]  # solve_ivp's event flags
        events.append(ev)
    return events


def _box_event(box, q0):
    lo, hi = (np.asarray(x, float) for x in box)
    if lo.shape != (6,) or hi.shape != (6,) or np.any(lo >= hi):
        raise AnalyticError("box must be (lo, hi) with lo < hi, each of shape (6,)")
    if np.any(q0 < lo) or np.any(q0 > hi):
        raise AnalyticError("q0 lies outside the box domain")
    ev = lambda t, y: float(np.min(np.minimum(y[:6] - lo, hi - y[:6])))  # noqa: E731
    ev.terminal, ev.direction = True, -1.0  # type: ignore[attr-defined]  # solve_ivp's event flags
    return ev
