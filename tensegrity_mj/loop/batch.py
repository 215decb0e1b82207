"""Many closed-loop simulations at once: ``mujoco.batch.Batch`` plus the controller vectorized across them.

Each simulation is one cabin (mass M_t and inertia J of its own, written into the batch's
per-simulation ``body_mass``/``body_inertia``) flown by the *same* controller, the one
designed for the nominal cabin (u0, bounds and gains unchanged), as the robustness
experiments do. Per control period, for all simulations together:

1. read q, q̇ (paper coordinates), tendon lengths and A(q) from the batch's bound fields;
2. u of eq 41, T^a = A^a(q)⁻¹(u0 − u), rest lengths of eq 38 — the same formulas as
   :class:`~tensegrity_mj.control.RobustTracker`, on (N, …) stacks;
3. write every simulation's 12 rest lengths and spring rates (the expanded
   ``tendon_lengthspring``/``tendon_stiffness``);
4. ``Batch.step(stage=mjSTAGE_ACC)``: one RK4 ``mj_step`` per simulation, then ``mj_forward``
   at the new state, exactly what :class:`~tensegrity_mj.plants.mujoco_plant.MujocoPlant`
   does, so readings and the recorded left-limit q̈ are the same quantities.

The monitors (slack, bars touching, leaving D, near-singular A^a) run after the loop on the
histories, with the code of :func:`tensegrity_mj.loop.closed_loop.run_closed_loop`. For a single
simulation the result equals ``run_closed_loop`` on a ``MujocoPlant`` of that cabin bit for
bit (tests/test_batch.py): each stacked operation is the per-simulation operation of the
single loop (LAPACK gufuncs and matmul loop over the stack; the rest is elementwise). A
simulation that diverges stops there with a 'divergence' fault; the others go on.

With numba installed, steps 1–3 are one compiled call per control period over all live
simulations (:func:`tensegrity_mj.loop.kernels.step_batch`, the same per-simulation kernel as the
single loop's, so the bit-for-bit equality with ``run_closed_loop`` holds there too); without
it, or with ``TENSEGRITY_MJ_NO_NUMBA=1``, the numpy code above runs.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
from mujoco import batch as mjbatch

from ..control import ACTIVE_SADDLES, ControllerParams, RobustTracker, inverse, solve_vector, spring_tensions
from ..errors import SimulationError, TensegrityError
from ..flight import aircraft as ac
from ..flight.motion import DesiredMotion
from ..model.design import Design
from ..model.geometry import BARS
from ..model.mjcf import PSI0, generate
from . import kernels
from .closed_loop import CHANNELS, Domain, Fault, RunResult, _monitor, first_violations, min_cross_bar_distances
from .experiments import EXPERIMENTS, design_tracker, experiment

_DIVERGENCE = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL)


@dataclasses.dataclass
class BatchRun:
    """What :func:`run_batch` returns: one RunResult per cabin, and the set-up they share."""

    designs: list  #: the plants' designs
    nominal: Design  #: what the controller was designed for
    results: list  #: RunResult per simulation
    q_g: np.ndarray  #: (N, 6) each plant's equilibrium (start of its run)
    params: ControllerParams
    active: tuple
    dt: float
    wall_s: float  #: seconds in the stepping loop (all simulations)
    steps: int  #: simulation-steps taken in the loop (sum over simulations)


def nominal_tracker(nominal: Design, active=ACTIVE_SADDLES, params: ControllerParams | None = None,
                    generated=None, dt=None):
    """The controller designed on the nominal plant (as run_experiment builds it) and its MujocoPlant."""
    from ..plants.mujoco_plant import MujocoPlant

    plant = MujocoPlant(nominal, dt=dt, generated=generated)
    return design_tracker(plant, nominal, active, params or ControllerParams.paper()), plant


class _Views:
    """Per-simulation quantities in the paper's coordinates from the batch's bound fields."""

    def __init__(self, batch: mjbatch.Batch, model: mujoco.MjModel):
        self.qpos, self.qvel = batch.bind("qpos"), batch.bind("qvel")
        self.qacc, self.ten_length = batch.bind("qacc"), batch.bind("ten_length")
        self.ten_J, self.site_xpos = batch.bind("ten_J"), batch.bind("site_xpos")
        rows, cols, src = [], [], []
        for r in range(model.ntendon):
            for j in range(model.ten_J_rownnz[r]):
                rows.append(r)
                cols.append(model.ten_J_colind[model.ten_J_rowadr[r] + j])
                src.append(model.ten_J_rowadr[r] + j)
        self._jrows, self._jcols, self._jsrc = np.array(rows), np.array(cols), np.array(src)
        self._shape = (model.ntendon, model.nv)
        self.site = np.array([[model.site(n).id for n in bar] for bar in BARS])

    def jacobian_dense(self, ids) -> np.ndarray:
        """ten_J densified (n, 12, 6) for simulations ``ids`` (mju_sparse2dense's copy)."""
        src = self.ten_J[ids]
        out = np.zeros((len(src), *self._shape))
        out[:, self._jrows, self._jcols] = src[:, self._jsrc]
        return out


def _rowdot(x):
    """x[i]·x[i] per row, the value ndarray.dot gives for each row (BLAS ddot): einsum and sum
    add in another order and differ in the last bit."""
    if hasattr(np, "vecdot"):
        return np.vecdot(x, x)
    return (x[:, None, :] @ x[:, :, None])[:, 0, 0]  # pragma: no cover (numpy < 2)


def _euler_state(qpos, qvel, psi_ref):
    """q, q̇, Ω and (cos φ, sin φ, cos θ, sin θ) for stacks, as MujocoPlant._q_qd does per state."""
    quat = qpos[:, 3:7]
    nrm = np.sqrt(_rowdot(quat))
    w, x, y, z = (quat / nrm[:, None]).T
    r21 = 2 * (y * z + x * w)
    phi = np.arcsin(np.clip(r21, -1.0, 1.0))
    psi = np.arctan2(-(2 * (x * y - z * w)), 1 - 2 * (x * x + z * z))
    theta = np.arctan2(-(2 * (x * z - y * w)), 1 - 2 * (x * x + y * y))
    psi = psi + 2 * np.pi * np.round((PSI0 - psi) / (2 * np.pi))
    psi = psi + 2 * np.pi * np.round((psi_ref - psi) / (2 * np.pi))
    q = np.empty((len(qpos), 6))
    q[:, 0], q[:, 1], q[:, 2], q[:, 3:] = psi, phi, theta, qpos[:, :3]
    cp, ct, sp, st = np.cos(phi), np.cos(theta), np.sin(phi), np.sin(theta)
    om = np.zeros((len(qpos), 3, 3))
    om[:, 0, 0], om[:, 0, 1] = -cp * st, ct
    om[:, 1, 0], om[:, 1, 2] = sp, 1.0
    om[:, 2, 0], om[:, 2, 1] = cp * ct, st
    qd = np.empty((len(qpos), 6))
    qd[:, :3] = solve_vector(om, qvel[:, 3:])
    qd[:, 3:] = qvel[:, :3]
    return q, qd, om, (cp, sp, ct, st)


def _acceleration(qacc, qd, om, trig):
    cp, sp, ct, st = trig
    phid, thetad = qd[:, 1], qd[:, 2]
    om_dot = np.zeros_like(om)
    om_dot[:, 0, 0], om_dot[:, 0, 1] = sp * st * phid - cp * ct * thetad, -st * thetad
    om_dot[:, 1, 0] = cp * phid
    om_dot[:, 2, 0], om_dot[:, 2, 1] = -sp * ct * phid - cp * st * thetad, ct * thetad
    out = np.empty((len(qacc), 6))
    out[:, :3] = solve_vector(om, qacc[:, 3:] - (om_dot @ qd[:, :3, None])[..., 0])
    out[:, 3:] = qacc[:, :3]
    return out


def _control(tracker: RobustTracker, q, qd, q_des, qd_des, qdd_des):
    """Eq 41 on stacks (rows are simulations): RobustTracker.control row by row."""
    L, Q = tracker._L, tracker._Q
    q_err = q - q_des
    qd_err = qd - qd_des
    lq = (L @ q_err[..., None])[..., 0]
    nu = qd_des - lq
    nu_dot = qdd_des - (L @ qd_err[..., None])[..., 0]
    eta = qd_err + lq
    norm = lambda v: np.sqrt(_rowdot(v))  # noqa: E731
    rho = tracker._b1 * norm(nu_dot) + tracker._b2 * norm(qd) * norm(nu) + tracker._b3
    return -(Q @ eta[..., None])[..., 0] - (rho * rho / (rho * norm(eta) + tracker._eps))[:, None] * eta


def _loop_kernel(batch, v, tracker, k, site, des, n, n_run, last, rest, psi_ref, record, t_grid, divergence):
    """run_batch's loop with the compiled kernel: per step one call for every live simulation
    (divergence check of the last step, state, control, tendon writes, history row), then
    Batch.step. Returns (simulation-steps, wall seconds, history (nsim, n or 1, WIDTH))."""
    import time

    n_sim = batch.nsim
    fp, ip = kernels.pack(tracker, k, PSI0, site, batch.model)
    hist = np.full((n_sim, n if record else 1, kernels.WIDTH), np.nan)
    st = np.empty((n_sim, 13))
    st[:, :12], st[:, 12] = rest, psi_ref
    wk = np.zeros(kernels.SCRATCH)
    alive = (n_run > 0).astype(np.uint8)
    stepped = np.zeros(n_sim, dtype=np.uint8)
    bad_out, go_out = np.empty(n_sim, dtype=np.int64), np.empty(n_sim, dtype=np.int64)
    warn_cols = np.array([int(w) for w in _DIVERGENCE], dtype=np.int64)
    kern, acc, warning = kernels.step_batch, mujoco.mjtStage.mjSTAGE_ACC, batch.warning
    args = (v.qpos, v.qvel, v.qacc, v.ten_J, v.ten_length, v.site_xpos, warning, warn_cols, batch.expand("tendon_lengthspring"),
            batch.expand("tendon_stiffness"), des, fp, ip, st, hist, wk, bad_out, go_out)
    steps = 0
    start = time.perf_counter()
    for i in range(n):
        nbad, ngo, singular = kern(i, i if record else 0, n, alive, stepped, n_run, *args)
        for s in bad_out[:nbad]:  # diverged in the step of period i − 1
            names = [w.name for w in _DIVERGENCE if warning[s, int(w), 1]]
            msg = f"MuJoCo diverged at t = {float(batch.bind('time')[s]):.6g} s ({', '.join(names) or 'non-finite state'})"
            divergence[int(s)] = Fault(float(t_grid[i - 1]), "divergence", str(SimulationError(msg)))
            n_run[s] = last[s] = i
        if singular >= 0:
            raise np.linalg.LinAlgError("Singular matrix")
        if ngo == 0:
            break
        try:
            batch.step(None if ngo == n_sim else go_out[:ngo], stage=acc)
        except mjbatch.SimulationError as exc:
            stepped[np.asarray(exc.ids)] = 2
        steps += ngo
    wall = time.perf_counter() - start
    rest[:] = st[:, :12]
    return steps, wall, hist



def run_batch(designs, nominal: Design | None = None, *, scenario: str = "robust-nominal", duration: float = 3.0,
              active=ACTIVE_SADDLES, params: ControllerParams | None = None, nthread: int = 0,
              surge: str = "cabin", record: bool = True) -> BatchRun:
    """Fly every cabin of ``designs`` (they may differ from ``nominal`` only in mass and inertia).

    ``scenario`` names the desired motion as in :data:`~tensegrity_mj.loop.experiments.EXPERIMENTS`
    ('robust-nominal': δ_e^A = 5°, Fig. 11; 'elevator': 2°); its mass factor is ignored, the
    cabins are those given. ``record=False`` keeps only what the loop needs (for timing).
    """
    import time

    nominal = nominal or Design.paper()
    designs = list(designs)
    if not designs:
        raise TensegrityError("designs must hold at least one cabin")
    if scenario not in EXPERIMENTS:
        experiment(scenario)  # raises with the list
    if not (isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0):
        raise TensegrityError(f"duration must be positive and finite (s), got {duration!r}")
    fields = ("mass", "inertia")
    for d in designs:
        if dataclasses.replace(nominal, **{f: getattr(d, f) for f in fields}) != d:
            raise TensegrityError("batched cabins may differ from the nominal design only in mass and inertia")
    tracker, nominal_plant = nominal_tracker(nominal, active, params)
    model = nominal_plant.model
    dt = float(model.opt.timestep)
    # Each cabin's compiled model, as MujocoPlant(design) has it: mass, inertia, equilibrium keyframe.
    per = []
    for d in designs:
        m = model if d == nominal else mujoco.MjModel.from_xml_string(generate(d).xml)
        if float(m.opt.timestep) != dt:
            raise TensegrityError(f"cabin M_t = {d.mass:g} kg needs timestep {m.opt.timestep:g} s, the nominal "
                                  f"{dt:g} s: batch only cabins that share it")
        per.append(m)
    n_sim = len(designs)
    batch = mjbatch.Batch(model, n_sim, nthread)
    mass, inertia = batch.expand("body_mass"), batch.expand("body_inertia")
    for s, m in enumerate(per):
        mass[s], inertia[s] = m.body_mass, m.body_inertia
    batch.set_const()
    spring = batch.expand("tendon_lengthspring")
    stiff = batch.expand("tendon_stiffness")
    spring[:] = model.tendon_lengthspring
    stiff[:] = model.tendon_stiffness
    v = _Views(batch, model)  # bind the derived fields before the first call (they fill at each call)
    batch.reset()
    key = model.key("equilibrium").id
    batch.bind("qpos")[:] = np.stack([m.key_qpos[key] for m in per])
    batch.forward()

    ids_all = np.arange(n_sim)
    q_g, _, _, _ = _euler_state(v.qpos, v.qvel, np.full(n_sim, PSI0))
    psi_ref = q_g[:, 0].copy()
    scenario_name, _ = experiment(scenario)
    traj = ac.run_scenario(scenario_name, t_end=duration + dt)
    desired = [DesiredMotion(traj, q_g[s], surge=surge).sample(dt, t_end=duration) for s in range(n_sim)]
    t_grid = desired[0][0]
    n = min(len(t_grid), int(round(duration / dt)) + 1)
    q_des = np.stack([d[1][:n] for d in desired])
    qd_des = np.stack([d[2][:n] for d in desired])
    qdd_des = np.stack([d[3][:n] for d in desired])
    domains = [Domain.paper(q_g[s], nominal.base_side) for s in range(n_sim)]
    # each simulation runs until its desired motion leaves its D (or the end, or divergence)
    n_run = np.full(n_sim, n)
    viol_des = np.stack([first_violations(domains[s], q_des[s]) for s in range(n_sim)])
    for s in range(n_sim):
        hit = np.nonzero(viol_des[s] >= 0)[0]
        if hit.size:
            n_run[s] = hit[0]
    last = n_run.copy()
    divergence: dict[int, Fault] = {}

    k = np.broadcast_to(np.full(12, nominal.stiffness), (12,))
    act = tracker.active_index
    rest = np.tile(np.array(nominal.prestress.rest_lengths, dtype=float), (n_sim, 1))
    shape = {"q": 6, "qd": 6, "qdd": 6, "rest": 12, "len": 12, "req": 6, "u": 6}
    rec = {name: np.full((n_sim, n, w), np.nan) for name, w in shape.items()} if record else None
    slack_act_hist = np.zeros((n_sim, n, 6), dtype=bool)
    cond_hist = np.full((n_sim, n), np.nan)
    bars_hist = np.zeros((n_sim, n, 6, 2, 3)) if record else None
    site = v.site.ravel()
    kk = tracker.k
    u0 = tracker.u0

    if kernels.enabled() and kernels.supports(model):
        steps, wall, hist = _loop_kernel(batch, v, tracker, k, site, kernels.desired_rows(q_des, qd_des, qdd_des), n,
                                         n_run, last, rest, psi_ref, record, t_grid, divergence)
        slack_act_hist, cond_hist = hist[..., kernels.SLACK:kernels.SLACK + 6] > 0.5, hist[..., kernels.COND]
        if record:
            offsets = {"q": kernels.Q, "qd": kernels.QD, "qdd": kernels.QDD, "rest": kernels.REST, "len": kernels.LEN,
                       "req": kernels.REQ, "u": kernels.U}
            rec = {name: np.ascontiguousarray(hist[..., offsets[name]:offsets[name] + w]) for name, w in shape.items()}
            bars_hist = hist[..., kernels.BARS:kernels.BARS + 36].reshape(n_sim, n, 6, 2, 3)
    else:
        q, qd, om, trig = _euler_state(v.qpos, v.qvel, psi_ref)
        if record:
            rec["qdd"][:, 0] = _acceleration(v.qacc, qd, om, trig)
        warn_cols = [int(w) for w in _DIVERGENCE]
        steps = 0
        start = time.perf_counter()
        ids = ids_all[n_run > 0]
        for i in range(n):
            if ids.size == 0:
                break
            sel = slice(None) if ids.size == n_sim else ids  # a view, not a copy, while all run
            # q, qd, om, trig hold the state of the simulations ``ids`` (converted after the last step)
            psi_ref[sel] = q[:, 0]
            jac = v.jacobian_dense(sel)
            a = np.empty((len(ids), 6, 12))
            a[:, :3] = np.swapaxes(jac[:, :, 3:] @ om, 1, 2)
            a[:, 3:] = np.swapaxes(jac[:, :, :3], 1, 2)
            lengths = v.ten_length[sel]
            u = _control(tracker, q, qd, q_des[sel, i], qd_des[sel, i], qdd_des[sel, i])
            a_act = a[:, :, act]
            inv = inverse(a_act)
            cond = np.abs(a_act).sum(axis=1).max(axis=1) * np.abs(inv).sum(axis=1).max(axis=1)
            t_req = (inv @ (u0 - u)[..., None])[..., 0]
            slack_act = t_req <= 0.0
            tt = np.where(slack_act, 0.0, t_req)
            r_act = rest[sel]
            r_act[:, act] = kk * lengths[:, act] / (kk + tt)
            rest[sel] = r_act
            spring[sel, :, 1] = r_act
            stiff[sel] = k / r_act
            if record:
                rec["q"][sel, i], rec["qd"][sel, i], rec["rest"][sel, i] = q, qd, r_act
                rec["len"][sel, i], rec["req"][sel, i], rec["u"][sel, i] = lengths, t_req, u
                bars_hist[sel, i] = v.site_xpos[sel][:, site].reshape(len(ids), 6, 2, 3)
            slack_act_hist[sel, i], cond_hist[sel, i] = slack_act, cond
            go = ids[n_run[ids] > i + 1] if i < n - 1 else ids[:0]
            if go.size == 0:
                break
            try:
                batch.step(None if go.size == n_sim else go, stage=mujoco.mjtStage.mjSTAGE_ACC)
                failed = np.zeros(0, dtype=int)
            except mjbatch.SimulationError as exc:
                failed = np.asarray(exc.ids)
            steps += go.size
            gsel = slice(None) if go.size == n_sim else go
            qpos, qvel = v.qpos[gsel], v.qvel[gsel]
            bad = batch.warning[gsel][:, warn_cols, 1].any(axis=1) | ~(
                np.isfinite(qpos).all(axis=1) & np.isfinite(qvel).all(axis=1))
            if failed.size:
                bad |= np.isin(go, failed)
            for s in go[bad]:
                names = [w.name for w in _DIVERGENCE if batch.warning[s, int(w), 1]]
                msg = f"MuJoCo diverged at t = {float(batch.bind('time')[s]):.6g} s ({', '.join(names) or 'non-finite state'})"
                divergence[int(s)] = Fault(float(t_grid[i]), "divergence", str(SimulationError(msg)))
                n_run[s] = last[s] = i + 1
            ids = go[~bad]
            if bad.any():
                qpos, qvel = qpos[~bad], qvel[~bad]
            q, qd, om, trig = _euler_state(qpos, qvel, psi_ref[ids])
            if record:
                asel = slice(None) if ids.size == n_sim else ids
                rec["qdd"][asel, i + 1] = _acceleration(v.qacc[asel], qd, om, trig)
        wall = time.perf_counter() - start

    results = []
    if record:
        for s in range(n_sim):
            sl = slice(0, int(last[s]))
            tension = spring_tensions(rec["len"][s, sl], rec["rest"][s, sl], k)
            slack = tension <= 0.0
            slack[:, act] |= slack_act_hist[s, sl]
            dist = min_cross_bar_distances(bars_hist[s, sl])
            faults = _monitor(t_grid, slack, dist, first_violations(domains[s], rec["q"][s, sl]), cond_hist[s, sl],
                              2 * nominal.bar_radius)
            stop_reason = None
            if s in divergence:
                faults.append(divergence[s])
                stop_reason = divergence[s].detail
            elif n_run[s] < n:
                t = float(t_grid[n_run[s]])
                stop_reason = (f"desired motion left the design domain D in {CHANNELS[viol_des[s, n_run[s]]]} "
                               f"at t = {t:.4g} s")
                faults.append(Fault(t, "desired_left_domain", stop_reason))
            results.append(RunResult(
                t=np.asarray(t_grid[sl], dtype=float), q=rec["q"][s, sl], qd=rec["qd"][s, sl], qdd=rec["qdd"][s, sl],
                q_des=q_des[s, sl], qd_des=qd_des[s, sl], qdd_des=qdd_des[s, sl], rest_lengths=rec["rest"][s, sl],
                tensions=tension, requested_tensions=rec["req"][s, sl], slack=slack, min_bar_distance=dist,
                control=rec["u"][s, sl], faults=faults, stop_reason=stop_reason, active=tracker.active, dt=dt))
    return BatchRun(designs, nominal, results, q_g, tracker.params, tracker.active, dt, wall, steps)
