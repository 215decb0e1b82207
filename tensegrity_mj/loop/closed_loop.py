"""The closed loop: desired motion → controller → rest lengths written into a plant, every step.

Each control period k (length dt, zero-order hold):

1. read the plant at t_k: q, q̇, tendon lengths l, Jacobian A(q), bar end points;
2. u from eq 41 with the desired q^d, q̇^d, q̈^d precomputed on the step grid;
3. active tensions T^a = A^a(q)⁻¹(u0 − u); rest lengths l_r = k l/(k + T) (eq 38), T ≤ 0
   clamped (slack); passive tendons keep their prestress rest lengths;
4. write all rest lengths and spring rates k/l_r into the plant; advance dt.

Monitors run on every step and record faults with time and cause: slack tendons, bars
closer than their diameter, the state leaving the design domain D, near-singular A^a,
engine divergence. The run stops cleanly when the *desired* motion leaves D (the
controller's guarantee is only claimed inside D) or on divergence.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..control import RobustTracker, spring_tensions
from ..errors import SimulationError
from ..model.geometry import segment_distances

ANGLE_HALF_WIDTH = math.radians(30.0)  #: D's half width in ψ, φ, θ (paper, after eq 52)
CHANNELS = ("psi", "phi", "theta", "X", "Y", "Z")
SINGULAR_COND = 1e8  #: 1-norm cond(A^a) above which the active tensions are numerically meaningless


@dataclasses.dataclass(frozen=True)
class Domain:
    """The controller's design domain D: a box in q around the nominal equilibrium (paper, eq 52 ff.)."""

    lower: np.ndarray
    upper: np.ndarray

    @classmethod
    def paper(cls, q_g, base_side: float) -> Domain:
        """[ψ_g ± 30°] × [±30°]² × [±b/3]² × [Z_g ± b/3]."""
        half = np.array([ANGLE_HALF_WIDTH] * 3 + [base_side / 3] * 3)
        centre = np.array([q_g[0], 0, 0, 0, 0, q_g[5]], dtype=float)
        return cls(centre - half, centre + half)

    def violation(self, q) -> int | None:
        """Index of the first coordinate outside D, or None."""
        out = np.nonzero((q < self.lower) | (q > self.upper))[0]
        return int(out[0]) if out.size else None


#: the 9 pairs (base bar, cabin bar) whose distance changes with the motion
_CROSS_PAIRS = np.array([(i, j) for i in range(3) for j in range(3, 6)])


def min_cross_bar_distance(bars: np.ndarray) -> float:
    """Least axis distance between a base bar and a cabin bar (bars: (6, 2, 3))."""
    i, j = _CROSS_PAIRS[:, 0], _CROSS_PAIRS[:, 1]
    return float(segment_distances(bars[i, 0], bars[i, 1], bars[j, 0], bars[j, 1]).min())


def min_same_stage_bar_distance(bars: np.ndarray) -> float:
    pairs = np.array([(0, 1), (0, 2), (1, 2), (3, 4), (3, 5), (4, 5)])
    i, j = pairs[:, 0], pairs[:, 1]
    return float(segment_distances(bars[i, 0], bars[i, 1], bars[j, 0], bars[j, 1]).min())


@dataclasses.dataclass
class Fault:
    time: float
    kind: str  #: 'slack', 'bars_touch', 'state_left_domain', 'singular_active_set', 'divergence', 'desired_left_domain'
    detail: str

    def as_dict(self) -> dict:
        return {"time": self.time, "kind": self.kind, "detail": self.detail}


@dataclasses.dataclass
class RunResult:
    """Time histories of a closed-loop run (arrays share the first axis, time)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    q_des: np.ndarray
    qd_des: np.ndarray
    qdd_des: np.ndarray
    rest_lengths: np.ndarray  #: (n, 12) held over [t_k, t_k+1)
    tensions: np.ndarray  #: (n, 12) at t_k with the rest lengths of period k
    requested_tensions: np.ndarray  #: (n, 6) controller's T^a before clamping
    slack: np.ndarray  #: (n, 12) bool
    min_bar_distance: np.ndarray  #: (n,)
    control: np.ndarray  #: (n, 6) u
    faults: list
    stop_reason: str | None
    active: tuple
    dt: float

    def arrays(self) -> dict:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if isinstance(getattr(self, f.name), np.ndarray)}


def run_closed_loop(plant, tracker: RobustTracker, desired, domain: Domain, *, passive_rest_lengths,
                    stiffness, bar_diameter: float, t_end: float, on_fault: str = "record") -> RunResult:
    """Fly ``plant`` along ``desired`` (t grid, q^d, q̇^d, q̈^d arrays on the plant's step grid).

    ``passive_rest_lengths`` (12,) gives the rest lengths of the tendons not in the active set;
    ``stiffness`` k (12,). ``on_fault='stop'`` stops at the first fault of any kind;
    ``'record'`` (default) records slack, touching bars and leaving D, and stops only on
    divergence or when the desired motion leaves D.

    With ``'record'`` the monitors only observe, so they run after the loop, vectorized over
    the recorded histories (:func:`_monitor`), and the desired motion's exit from D is found
    once before it; the loop itself reads, controls, writes and steps. On a MujocoPlant with
    numba installed the work between MuJoCo calls is one compiled kernel per step
    (:mod:`tensegrity_mj.loop.kernels`), which agrees with :func:`run_closed_loop_reference` (the
    plain per-step loop, which ``'stop'`` uses) to round-off; otherwise (or with
    ``TENSEGRITY_MJ_NO_NUMBA=1``) the numpy loop runs, bit-identical to it. tests/test_batch.py
    compares them.
    """
    if on_fault not in ("stop", "record"):
        raise ValueError(f"on_fault must be 'stop' or 'record', got {on_fault!r}")
    if on_fault == "stop":
        return run_closed_loop_reference(plant, tracker, desired, domain, passive_rest_lengths=passive_rest_lengths,
                                         stiffness=stiffness, bar_diameter=bar_diameter, t_end=t_end, on_fault=on_fault)
    t_grid, q_des, qd_des, qdd_des = desired
    n = min(len(t_grid), int(round(t_end / plant.dt)) + 1)
    k = np.broadcast_to(np.asarray(stiffness, dtype=float), (12,))
    active = tracker.active_index
    rest = np.array(passive_rest_lengths, dtype=float)
    n_run, left = n, None
    viol = first_violations(domain, q_des[:n])
    hit = np.nonzero(viol >= 0)[0]
    if hit.size:
        n_run, left = int(hit[0]), int(hit[0])
    if _use_kernel(plant):
        (q_rec, qd_rec, qdd_rec, rest_rec, len_rec, req_rec, u_rec, slack_act_hist, cond_hist, bars_hist, divergence,
         last) = _loop_kernel(plant, tracker, t_grid, q_des, qd_des, qdd_des, n, n_run, k, rest)
    else:
        (q_rec, qd_rec, qdd_rec, rest_rec, len_rec, req_rec, u_rec, slack_act_hist, cond_hist, bars_hist, divergence,
         last) = _loop_numpy(plant, tracker, t_grid, q_des, qd_des, qdd_des, n, n_run, k, rest)
    sl = slice(0, last)
    tension = spring_tensions(len_rec[sl], rest_rec[sl], k)
    slack = tension <= 0.0
    slack[:, active] |= slack_act_hist[sl]
    dist = min_cross_bar_distances(bars_hist[sl])
    faults = _monitor(t_grid, slack, dist, first_violations(domain, q_rec[sl]), cond_hist[sl], bar_diameter)
    stop_reason = None
    if divergence is not None:
        faults.append(divergence)
        stop_reason = divergence.detail
    elif left is not None:
        t = float(t_grid[left])
        stop_reason = f"desired motion left the design domain D in {CHANNELS[viol[left]]} at t = {t:.4g} s"
        faults.append(Fault(t, "desired_left_domain", stop_reason))
    return RunResult(
        t=np.asarray(t_grid[sl], dtype=float), q=q_rec[sl], qd=qd_rec[sl], qdd=qdd_rec[sl],
        q_des=q_des[sl], qd_des=qd_des[sl], qdd_des=qdd_des[sl], rest_lengths=rest_rec[sl],
        tensions=tension, requested_tensions=req_rec[sl], slack=slack, min_bar_distance=dist,
        control=u_rec[sl], faults=faults, stop_reason=stop_reason, active=tracker.active, dt=plant.dt)


def _loop_numpy(plant, tracker, t_grid, q_des, qd_des, qdd_des, n, n_run, k, rest):
    """run_closed_loop's loop on any plant, through its interface (bit-identical to the reference)."""
    active = tracker.active_index
    rec = {name: np.full((n, w), np.nan) for name, w in
           (("q", 6), ("qd", 6), ("qdd", 6), ("rest", 12), ("len", 12), ("req", 6), ("u", 6))}
    slack_act_hist = np.zeros((n, 6), dtype=bool)
    cond_hist = np.full(n, np.nan)
    bars_hist = np.zeros((n, 6, 2, 3))
    q_rec, qd_rec, qdd_rec, rest_rec, len_rec, req_rec, u_rec = (
        rec[x] for x in ("q", "qd", "qdd", "rest", "len", "req", "u"))
    control, active_tensions, rest_lengths = tracker.control, tracker.active_tensions, tracker.rest_lengths
    read, set_tendons, step, acceleration = plant.read, plant.set_tendons, plant.step, plant.acceleration
    divergence = None
    last = n_run
    qdd_rec[0] = acceleration()
    for i in range(n_run):
        r = read()
        q_rec[i], qd_rec[i] = r.q, r.qd
        u = control(r.q, r.qd, q_des[i], qd_des[i], qdd_des[i])
        t_req, cond = active_tensions(u, r.jacobian[:, active])
        rest_act, slack_act = rest_lengths(t_req, r.lengths[active])
        rest[active] = rest_act
        set_tendons(rest, k / rest)
        rest_rec[i], len_rec[i], req_rec[i], u_rec[i] = rest, r.lengths, t_req, u
        slack_act_hist[i], cond_hist[i], bars_hist[i] = slack_act, cond, r.bars
        if i == n - 1:
            break
        try:
            step()
        except SimulationError as exc:
            divergence = Fault(float(t_grid[i]), "divergence", str(exc))
            last = i + 1
            break
        qdd_rec[i + 1] = acceleration()
    return (q_rec, qd_rec, qdd_rec, rest_rec, len_rec, req_rec, u_rec, slack_act_hist, cond_hist, bars_hist, divergence,
            last)


def _use_kernel(plant) -> bool:
    from . import kernels

    if not kernels.enabled():
        return False
    from ..plants.mujoco_plant import MujocoPlant

    return type(plant) is MujocoPlant and kernels.supports(plant.model) and plant.kernel_ready()


def _loop_kernel(plant, tracker, t_grid, q_des, qd_des, qdd_des, n, n_run, k, rest):
    """The same loop on a MujocoPlant with the compiled kernel (:mod:`tensegrity_mj.loop.kernels`).

    Per step: one kernel call (state conversion, q̈ of this row, control, T^a, rest lengths,
    tendon writes, history row), then exactly what MujocoPlant.step does (mj_checkPos,
    mj_checkVel, mj_forwardSkip from the position stage, mj_checkAcc, mj_RungeKutta, the
    divergence check, mj_forward). Agrees with the numpy loop to round-off (tests/test_batch.py).
    """
    import mujoco

    from ..model.mjcf import PSI0
    from . import kernels as kn

    m, d = plant.model, plant.data
    fp, ip = kn.pack(tracker, k, PSI0, plant._site_flat, m)
    des = kn.desired_rows(q_des[:n_run], qd_des[:n_run], qdd_des[:n_run])
    hist = np.full((n, kn.WIDTH), np.nan)
    st = np.empty(13)
    st[:12], st[12] = rest, plant._psi_ref
    wk = np.zeros(kn.SCRATCH)
    qpos, qvel, qacc, tenj, tenlen = plant._qpos, plant._qvel, plant._qacc, plant._ten_J, plant._ten_length
    xpos, spring, stiff = d.site_xpos, plant._lengthspring, plant._stiffness
    kern, check, dt = kn.step_one, plant._raise_if_diverged, float(m.opt.timestep)
    check_pos, check_vel, check_acc = mujoco.mj_checkPos, mujoco.mj_checkVel, mujoco.mj_checkAcc
    forward_skip, runge_kutta, forward, stage_pos = mujoco.mj_forwardSkip, mujoco.mj_RungeKutta, mujoco.mj_forward, \
        mujoco.mjtStage.mjSTAGE_POS
    divergence = None
    last = n_run
    try:
        for i in range(n_run):
            if kern(i, qpos, qvel, qacc, tenj, tenlen, xpos, spring, stiff, des, fp, ip, st, hist, wk):
                raise np.linalg.LinAlgError("Singular matrix")
            if i == n - 1:
                break
            t_end = d.time + dt  # MuJoCo resets data (time included) when it diverges
            check_pos(m, d)
            check_vel(m, d)
            forward_skip(m, d, stage_pos, 0)
            check_acc(m, d)
            runge_kutta(m, d, 4)
            try:
                check(t_end)
            except SimulationError as exc:
                divergence = Fault(float(t_grid[i]), "divergence", str(exc))
                last = i + 1
                break
            forward(m, d)
    finally:
        plant._psi_ref = float(st[12])
        plant._spring[:, 1] = st[:12]
        plant._state = None
        if divergence is None:
            plant._qpos_forwarded = qpos.tolist()
    rest[:] = st[:12]
    col = lambda a, w: np.ascontiguousarray(hist[:, a:a + w])  # noqa: E731
    return (col(kn.Q, 6), col(kn.QD, 6), col(kn.QDD, 6), col(kn.REST, 12), col(kn.LEN, 12), col(kn.REQ, 6),
            col(kn.U, 6), col(kn.SLACK, 6) > 0.5, hist[:, kn.COND], col(kn.BARS, 36).reshape(n, 6, 2, 3), divergence, last)


def first_violations(domain: Domain, q) -> np.ndarray:
    """Per row of ``q`` (..., 6), :meth:`Domain.violation` vectorized: first coordinate outside D, or −1."""
    out = (q < domain.lower) | (q > domain.upper)
    return np.where(out.any(axis=-1), np.argmax(out, axis=-1), -1)


def min_cross_bar_distances(bars: np.ndarray) -> np.ndarray:
    """:func:`min_cross_bar_distance` for a stack of bar sets (..., 6, 2, 3) at once."""
    bars = np.asarray(bars, dtype=float)
    lead = bars.shape[:-3]
    if not np.prod(lead, dtype=int):
        return np.zeros(lead)
    i, j = _CROSS_PAIRS[:, 0], _CROSS_PAIRS[:, 1]
    pi, pj = bars[..., i, :, :].reshape(-1, 2, 3), bars[..., j, :, :].reshape(-1, 2, 3)
    d = segment_distances(pi[:, 0], pi[:, 1], pj[:, 0], pj[:, 1])
    return d.reshape(*lead, len(_CROSS_PAIRS)).min(axis=-1)


def _rising(flags: np.ndarray) -> np.ndarray:
    """Rows (axis 0) where a flag is set and was not on the row before (the first row counts as rising)."""
    prev = np.zeros_like(flags)
    prev[1:] = flags[:-1]
    return flags & ~prev


def _monitor(t_grid, slack, dist, state_viol, cond, bar_diameter) -> list:
    """The faults the per-step monitors of :func:`run_closed_loop_reference` record, in its order.

    Per step: new slack tendons (ascending), bars touching, state leaving D, near-singular
    A^a, each reported when it starts (a flag that stays on is reported once).
    """
    new_slack = _rising(slack)
    touch = _rising(dist < bar_diameter)
    left = _rising(state_viol >= 0)
    singular = _rising(cond > SINGULAR_COND)
    faults = []
    for i in np.nonzero(new_slack.any(axis=1) | touch | left | singular)[0]:
        t = float(t_grid[i])
        for idx in np.nonzero(new_slack[i])[0]:
            faults.append(Fault(t, "slack", f"tendon {idx + 1} slack (requested or actual tension <= 0)"))
        if touch[i]:
            faults.append(Fault(t, "bars_touch", f"bar axes {dist[i]:.4g} m apart < diameter {bar_diameter:.4g} m"))
        if left[i]:
            faults.append(Fault(t, "state_left_domain", f"state left D in {CHANNELS[state_viol[i]]}"))
        if singular[i]:
            faults.append(Fault(t, "singular_active_set", f"cond(A^a) = {cond[i]:.3g}"))
    return faults


def run_closed_loop_reference(plant, tracker: RobustTracker, desired, domain: Domain, *, passive_rest_lengths,
                              stiffness, bar_diameter: float, t_end: float, on_fault: str = "record") -> RunResult:
    """The closed loop step by step, every monitor inside the loop: the reference for the fast path."""
    if on_fault not in ("stop", "record"):
        raise ValueError(f"on_fault must be 'stop' or 'record', got {on_fault!r}")
    t_grid, q_des, qd_des, qdd_des = desired
    n = min(len(t_grid), int(round(t_end / plant.dt)) + 1)
    k = np.broadcast_to(np.asarray(stiffness, dtype=float), (12,))
    active = tracker.active_index
    rest = np.array(passive_rest_lengths, dtype=float)
    rec = {name: np.full((n, w), np.nan) for name, w in
           (("q", 6), ("qd", 6), ("qdd", 6), ("rest", 12), ("tens", 12), ("req", 6), ("u", 6))}
    slack_hist = np.zeros((n, 12), dtype=bool)
    dist_hist = np.full(n, np.nan)
    faults: list[Fault] = []
    stop_reason = None
    slack_prev = np.zeros(12, dtype=bool)
    flags = {"bars_touch": False, "state_left_domain": False, "singular_active_set": False}
    last = n
    # q̈ is recorded as the left limit at t_k (the state after period k−1 with its tendons)
    rec["qdd"][0] = plant.acceleration()
    for i in range(n):
        t = float(t_grid[i])
        viol = domain.violation(q_des[i])
        if viol is not None:
            stop_reason = f"desired motion left the design domain D in {CHANNELS[viol]} at t = {t:.4g} s"
            faults.append(Fault(t, "desired_left_domain", stop_reason))
            last = i
            break
        r = plant.read()
        rec["q"][i], rec["qd"][i] = r.q, r.qd
        u = tracker.control(r.q, r.qd, q_des[i], qd_des[i], qdd_des[i])
        a_act = r.jacobian[:, active]
        t_req, cond = tracker.active_tensions(u, a_act)
        rest_act, slack_act = tracker.rest_lengths(t_req, r.lengths[active])
        rest[active] = rest_act
        rate = k / rest
        plant.set_tendons(rest, rate)
        tension = spring_tensions(r.lengths, rest, k)
        slack = tension <= 0.0
        slack[active] |= slack_act
        dist = min_cross_bar_distance(r.bars)
        rec["rest"][i], rec["tens"][i], rec["req"][i], rec["u"][i] = rest, tension, t_req, u
        slack_hist[i], dist_hist[i] = slack, dist
        new_faults = []
        for idx in np.nonzero(slack & ~slack_prev)[0]:
            new_faults.append(Fault(t, "slack", f"tendon {idx + 1} slack (requested or actual tension <= 0)"))
        slack_prev = slack
        if dist < bar_diameter and not flags["bars_touch"]:
            new_faults.append(Fault(t, "bars_touch", f"bar axes {dist:.4g} m apart < diameter {bar_diameter:.4g} m"))
        flags["bars_touch"] = dist < bar_diameter
        vq = domain.violation(r.q)
        if vq is not None and not flags["state_left_domain"]:
            new_faults.append(Fault(t, "state_left_domain", f"state left D in {CHANNELS[vq]}"))
        flags["state_left_domain"] = vq is not None
        if cond > SINGULAR_COND and not flags["singular_active_set"]:
            new_faults.append(Fault(t, "singular_active_set", f"cond(A^a) = {cond:.3g}"))
        flags["singular_active_set"] = cond > SINGULAR_COND
        faults.extend(new_faults)
        if new_faults and on_fault == "stop":
            stop_reason = f"stopped on fault: {new_faults[0].kind} at t = {t:.4g} s ({new_faults[0].detail})"
            last = i + 1
            break
        if i == n - 1:
            break
        try:
            plant.step()
        except SimulationError as exc:
            faults.append(Fault(t, "divergence", str(exc)))
            stop_reason = str(exc)
            last = i + 1
            break
        rec["qdd"][i + 1] = plant.acceleration()
    sl = slice(0, last)
    return RunResult(
        t=np.asarray(t_grid[sl], dtype=float), q=rec["q"][sl], qd=rec["qd"][sl], qdd=rec["qdd"][sl],
        q_des=q_des[sl], qd_des=qd_des[sl], qdd_des=qdd_des[sl], rest_lengths=rec["rest"][sl],
        tensions=rec["tens"][sl], requested_tensions=rec["req"][sl], slack=slack_hist[sl],
        min_bar_distance=dist_hist[sl], control=rec["u"][sl], faults=faults, stop_reason=stop_reason,
        active=tracker.active, dt=plant.dt)
