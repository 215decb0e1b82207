"""Model-predictive motion cueing: the vestibular model in the prediction, the domain D as constraints.

Every ``period`` the MPC solves one quadratic programme (OSQP; optional extra ``flight``) over a
horizon of ``fine_steps`` periods and ``coarse_steps`` periods × ``coarse_factor``, and flies
the first period of its plan. The prediction model, exact for the piecewise-constant input:

* platform: each cueing coordinate d ∈ {x, y, z, roll, pitch, yaw} is a triple integrator
  (position, velocity, acceleration) driven by its jerk j_d, held over each step (so the
  acceleration is piecewise linear and the knots are C² — :func:`.cueing.sample_knots`
  reproduces the plan exactly);
* stimulus at the pilot's head (linearized, see :mod:`.cueing`): Δf = a + g(−pitch, roll, 0)
  + ω̇ × r_head, ω = (roll rate, pitch rate, yaw rate);
* perception: the continuous vestibular model of :mod:`.vestibular` (otoliths and canals,
  the same matrices as the metrics use) driven by that stimulus.

The augmented continuous system is discretized by the matrix exponential at each step length.
The reference is what the pilot of the aircraft perceives: the aircraft's vestibular state at
the update instant, driven over the horizon by its current stimulus held constant (the
future pilot inputs are unknown to a real-time cueing algorithm).

Cost (each term integrated over the step's length τ_i): perceived-error² in units of the
perception thresholds (angular channels weighted by ``rotation_weight``), the raw stimulus
error² against the aircraft's held stimulus (``stimulus_weight``: without it the optimizer
exploits the otoliths' lag with large, fast, wrong-signed stimuli), plus washout terms —
position / x_max, velocity / (x_max ω_w), acceleration / ā — and jerk / (ā ω_j), with the
weights of :class:`MPCParams`. The decision variables are the accelerations at the end of
each step (jerks are their differences): far better conditioned than the jerks themselves.
Constraints on every predicted step: |c_d| ≤ D less its margin (:meth:`.cueing.Workspace.room`)
and ≤ ``excursion`` × the axis' own taut range (:meth:`.cueing.Workspace.taut_range`, where the
tensions' linearization about q_g holds), and every tendon between its floor and a ceiling,
T_floor ≤ T_g + K_c c + K_a c̈ ≤ T_g + ``tension_ceiling`` (T_g − T_floor) (the workspace's
linearized tensions: poses and accelerations together, so one axis may use the whole budget
when the others rest; the ceiling bounds the accelerations that would pull harder on every
tendon); at the horizon's end velocity and acceleration are zero, so the plan ends at rest
inside the taut workspace (a state from which staying there is always feasible). If a solve
fails (status other than solved / solved inaccurate), the previous
plan's next input is flown instead and counted in ``info['fallbacks']``.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from scipy import signal

from ..errors import TensegrityError
from .cueing import CabinKnots, CueingResult, Workspace
from .vestibular import VestibularModel

NDOF = 6
NPLAT = 3 * NDOF  #: platform states: (position, velocity, acceleration) per coordinate


@dataclasses.dataclass(frozen=True)
class MPCParams:
    """MPC cueing settings (SI units). Weights are dimensionless (everything is normalized)."""

    period: float = 0.04  #: s between updates (rounded to a multiple of the aircraft's sample period)
    fine_steps: int = 10
    coarse_steps: int = 10
    coarse_factor: int = 5
    position_weight: float = 0.05
    velocity_weight: float = 0.05
    acceleration_weight: float = 0.01
    jerk_weight: float = 0.001
    washout_frequency: float = 0.5  #: ω_w, rad/s: velocity scale x_max ω_w
    jerk_frequency: float = 10.0  #: ω_j, rad/s: jerk scale ā ω_j
    excursion: float = 2.0  #: pose bound in units of each axis' own taut range
    tension_ceiling: float = 1.0  #: tendons may gain at most this many budgets (T_g − T_floor) of tension
    rotation_weight: float = 4.0  #: weight of the angular channels' squared errors (false rotation cues count double)
    stimulus_weight: float = 0.5  #: weight of the raw stimulus error (threshold units), beside the perceived one
    reference_decay: float | None = None  #: s: the aircraft's stimulus is predicted to decay to trim as e^(−t/τ); None holds it
    tolerance: float = 1e-3  #: OSQP eps_abs = eps_rel (the cost is in threshold units, the constraints carry margins)
    max_iter: int = 10000


def require_osqp():
    try:
        import osqp
    except ImportError:
        raise TensegrityError("the mpc cueing needs the Python package 'osqp': pip install 'tensegrity-mj[flight]'") from None
    return osqp


def stimulus_matrix(workspace: Workspace) -> np.ndarray:
    """S (6, 18): linearized stimulus deviation (Δf_x, Δf_y, Δf_z, ω_x, ω_y, ω_z) = S z_platform."""
    g = workspace.gravity
    rx, ry, rz = np.asarray(workspace.head, dtype=float)
    skew = np.array([[0.0, -rz, ry], [rz, 0.0, -rx], [-ry, rx, 0.0]])
    s = np.zeros((6, NPLAT))
    for i in range(3):
        s[i, 3 * i + 2] = 1.0  # translational acceleration
        s[3 + i, 3 * (3 + i) + 1] = 1.0  # angular rate
    s[:3, [11, 14, 17]] = -skew  # ω̇ × r = −[r]× ω̇
    s[0, 12] += -g  # nose-down pitch: backward specific force
    s[1, 9] += g  # right-side-down roll: leftward specific force
    return s


def continuous_model(workspace: Workspace, model: VestibularModel):
    """Augmented continuous (A, B, C): state [platform (18); vestibular], input jerks (6), output perceived (6)."""
    av, bv, cv, dv = model.continuous()
    s = stimulus_matrix(workspace)
    nv = av.shape[0]
    a = np.zeros((NPLAT + nv, NPLAT + nv))
    b = np.zeros((NPLAT + nv, NDOF))
    for d in range(NDOF):
        a[3 * d, 3 * d + 1] = a[3 * d + 1, 3 * d + 2] = 1.0
        b[3 * d + 2, d] = 1.0
    a[NPLAT:, :NPLAT] = bv @ s
    a[NPLAT:, NPLAT:] = av
    c = np.hstack([dv @ s, cv])
    return a, b, c


def _discretize(a, b, dt):
    ad, bd, _, _, _ = signal.cont2discrete((a, b, np.zeros((1, a.shape[0])), np.zeros((1, b.shape[1]))), dt,
                                           method="zoh")
    return ad, bd


class MPCCueing:
    """The condensed QP of the MPC and its solver, set up once; :meth:`step` per update."""

    def __init__(self, workspace: Workspace, params: MPCParams, model: VestibularModel, period: float):
        self.params, self.model, self.workspace, self.period = params, model, workspace, float(period)
        self.steps = np.array([period] * params.fine_steps + [period * params.coarse_factor] * params.coarse_steps)
        self.scale_c, self.acc = workspace.box(simultaneity=1.0)  # normalization scales of the cost
        # poses: inside D less its margin, and within each axis' own taut range (where the tensions'
        # linearization about q_g holds: it must not buy tension on one axis with a far excursion on another)
        self.lim = np.minimum(workspace.room(), params.excursion * workspace.taut_range())
        self.a_c, self.b_c, self.c_y = continuous_model(workspace, model)
        self.nz = self.a_c.shape[0]
        self._build()

    def _build(self):
        phi, gam, ref_x, ref_u = self._prediction()
        self._cost(phi, gam, ref_x, ref_u)
        self._constraints(phi, gam)
        self._setup()

    def _prediction(self):
        """Condensed prediction z_i = Φ_i z_0 + Γ_i U (i = 1..N) and the reference r_i = R^x_i x_air + R^u_i u_air."""
        p, n, nz = self.params, len(self.steps), self.nz
        disc = {tau: _discretize(self.a_c, self.b_c, tau) for tau in set(self.steps.tolist())}
        vest = {tau: self.model.discrete(tau) for tau in disc}
        self.a0, self.b0 = disc[self.steps[0]]
        nv = vest[self.steps[0]].a.shape[0]
        phi, gam = np.zeros((n, nz, nz)), np.zeros((n, nz, n * NDOF))
        ref_x, ref_u = np.zeros((n, 6, nv)), np.zeros((n, 6, 6))
        cur_phi, cur_gam = np.eye(nz), np.zeros((nz, n * NDOF))
        xa, ua = np.eye(nv), np.zeros((nv, 6))
        ends = np.cumsum(self.steps)
        decay = (lambda t: 1.0) if p.reference_decay is None else (lambda t: math.exp(-t / p.reference_decay))
        for i, tau in enumerate(self.steps):
            ad, bd = disc[tau]
            cur_phi, cur_gam = ad @ cur_phi, ad @ cur_gam
            cur_gam[:, i * NDOF:(i + 1) * NDOF] += bd
            phi[i], gam[i] = cur_phi, cur_gam
            v = vest[tau]
            xa, ua = v.a @ xa, v.a @ ua + v.b * decay(ends[i] - 0.5 * tau)
            ref_x[i], ref_u[i] = v.c @ xa, v.c @ ua + v.d * decay(ends[i])
        # decision variables: the accelerations at the end of each step (far better conditioned than
        # the jerks): jerk = D U + E z0, j_i = (U_i − U_{i−1})/τ_i with U_{−1} = the current acceleration
        self.jerk_u, self.jerk_z = np.zeros((n * NDOF, n * NDOF)), np.zeros((n * NDOF, nz))
        for i, tau in enumerate(self.steps):
            blk = slice(i * NDOF, (i + 1) * NDOF)
            self.jerk_u[blk, blk] = np.eye(NDOF) / tau
            if i:
                self.jerk_u[blk, (i - 1) * NDOF:i * NDOF] = -np.eye(NDOF) / tau
        self.jerk_z[:NDOF, [3 * d + 2 for d in range(NDOF)]] = -np.eye(NDOF) / self.steps[0]
        for i in range(n):
            phi[i] = phi[i] + gam[i] @ self.jerk_z
            gam[i] = gam[i] @ self.jerk_u
        return phi, gam, ref_x, ref_u

    def _cost(self, phi, gam, ref_x, ref_u):
        """Residual rows L_U U + L_z z0 + L_x x_air + L_u u_air; OSQP's P = 2 L_Uᵀ L_U, q = 2 L_Uᵀ (the rest)."""
        p, n, nz = self.params, len(self.steps), self.nz
        nv = ref_x.shape[2]
        thr = np.array(self.model.thresholds)
        scale_z = np.concatenate([[1 / lim, 1 / (lim * p.washout_frequency), 1 / acc]
                                  for lim, acc in zip(self.scale_c, self.acc)])
        w_z = np.tile([p.position_weight, p.velocity_weight, p.acceleration_weight], NDOF)
        stim = np.hstack([stimulus_matrix(self.workspace), np.zeros((6, nz - NPLAT))])
        channel_w = np.array([1.0] * 3 + [p.rotation_weight] * 3)
        blocks = []  # (L_U, L_z, L_x, L_u)
        for i, tau in enumerate(self.steps):
            sq = math.sqrt(tau)
            w = (sq * np.sqrt(channel_w) / thr)[:, None]
            blocks.append((w * (self.c_y @ gam[i]), w * (self.c_y @ phi[i]), -w * ref_x[i], -w * ref_u[i]))
            if p.stimulus_weight > 0:  # the stimulus itself (Δf, ω) against the aircraft's held stimulus
                ws = math.sqrt(p.stimulus_weight) * w
                blocks.append((ws * (stim @ gam[i]), ws * (stim @ phi[i]), np.zeros((6, nv)), -ws * np.eye(6)))
            wz = (sq * np.sqrt(w_z) * scale_z)[:, None]
            blocks.append((wz * gam[i][:NPLAT], wz * phi[i][:NPLAT], np.zeros((NPLAT, nv)), np.zeros((NPLAT, 6))))
        jerk = np.concatenate([math.sqrt(p.jerk_weight * tau) / (self.acc * p.jerk_frequency) for tau in self.steps])
        blocks.append((jerk[:, None] * self.jerk_u, jerk[:, None] * self.jerk_z, np.zeros((n * NDOF, nv)),
                       np.zeros((n * NDOF, 6))))
        lu, lz, lx, la = (np.vstack(part) for part in zip(*blocks))
        self.hessian = 2 * lu.T @ lu
        self.q_z, self.q_x, self.q_u = 2 * lu.T @ lz, 2 * lu.T @ lx, 2 * lu.T @ la

    def _constraints(self, phi, gam):
        n, ws = len(self.steps), self.workspace
        pos, vel, acc = ([3 * d + k for d in range(NDOF)] for k in range(3))
        tension = np.zeros((12, self.nz))
        tension[:, pos], tension[:, acc] = ws.tension_pose, ws.tension_accel
        rows_g = [np.vstack([g[pos], tension @ g]) for g in gam] + [gam[-1][vel], gam[-1][acc]]
        rows_p = [np.vstack([f[pos], tension @ f]) for f in phi] + [phi[-1][vel], phi[-1][acc]]
        self.c_gam, self.c_phi = np.vstack(rows_g), np.vstack(rows_p)
        budget = ws.budget()
        lo = np.concatenate([-self.lim, -budget])
        hi = np.concatenate([self.lim, self.params.tension_ceiling * budget])
        self.c_lo = np.concatenate([np.tile(lo, n), np.zeros(2 * NDOF)])
        self.c_hi = np.concatenate([np.tile(hi, n), np.zeros(2 * NDOF)])

    def _setup(self):
        import scipy.sparse as sp

        osqp = require_osqp()
        p = self.params
        self.solver = osqp.OSQP()
        self.solver.setup(sp.triu(sp.csc_matrix(self.hessian), format="csc"), np.zeros(self.hessian.shape[0]),
                          sp.csc_matrix(self.c_gam), self.c_lo, self.c_hi, verbose=False, eps_abs=p.tolerance,
                          eps_rel=p.tolerance, max_iter=p.max_iter, polishing=False, warm_starting=True)
        self._ok = {osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE}
        self._previous = np.zeros(self.hessian.shape[0])

    def step(self, z, x_air, u_air) -> tuple[np.ndarray, bool]:
        """Jerks (6,) to fly over the next period from augmented state z, given the aircraft's vestibular state and stimulus."""
        q = self.q_z @ z + self.q_x @ x_air + self.q_u @ u_air
        off = self.c_phi @ z
        self.solver.update(q=q, l=self.c_lo - off, u=self.c_hi - off)
        res = self.solver.solve(raise_error=False)
        ok = res.info.status_val in self._ok and np.all(np.isfinite(res.x))
        self.last_status = res.info.status
        self._previous = res.x if ok else np.concatenate([self._previous[NDOF:], np.zeros(NDOF)])
        jerk = self.jerk_u[:NDOF] @ self._previous + self.jerk_z[:NDOF] @ z
        return jerk, ok


def cue_mpc(motion, workspace: Workspace, params: MPCParams | None = None,
            model: VestibularModel | None = None) -> CueingResult:
    """MPC cueing of an :class:`~.sources.AircraftMotion`; knots every period, solve time per update measured."""
    params = params or MPCParams()
    model = model or VestibularModel()
    h = motion.dt
    m = max(1, int(round(params.period / h)))
    mpc = MPCCueing(workspace, params, model, m * h)
    stim = motion.stimulus(workspace.gravity) - np.array([0.0, 0.0, workspace.gravity, 0.0, 0.0, 0.0])
    _, x_air = model.discrete(h).simulate(stim)
    updates = range(0, len(motion.t), m)
    knots = np.zeros((len(updates) + 1, NPLAT))
    times, ok_count = np.empty(len(updates)), 0
    z = np.zeros(mpc.nz)
    for j, k in enumerate(updates):
        knots[j] = z[:NPLAT]
        start = time.perf_counter()
        jerk, ok = mpc.step(z, x_air[k], stim[k])
        times[j] = time.perf_counter() - start
        ok_count += ok
        z = mpc.a0 @ z + mpc.b0 @ jerk
    knots[-1] = z[:NPLAT]
    t = np.arange(len(knots)) * mpc.period
    c, cd, cdd = knots[:, 0::3], knots[:, 1::3], knots[:, 2::3]
    info = {"period": mpc.period, "horizon_s": float(mpc.steps.sum()), "updates": len(updates),
            "fallbacks": int(len(updates) - ok_count), "solve_time_mean_s": float(times.mean()),
            "limits": mpc.lim.tolist(), "cost_scales": mpc.scale_c.tolist(), "accel_scales": mpc.acc.tolist()}
    return CueingResult("mpc", CabinKnots(t, c, cd, cdd), solve_times=times, info=info)
