"""Model-predictive motion cueing: the vestibular model in the prediction, the domain D as
constraints.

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

False cues (``false_cue_band``, ``false_cue_weight``): every predicted perceived cue s_i (six
channels, every step) has a dead band of b = 0.8 × its perception threshold: where the aircraft's
predicted â_i ≥ b, s ≥ −b; where â_i ≤ −b, s ≤ b; in between |s| ≤ b. An excess v beyond the band
(one more decision variable per cue, s − v inside the band) costs w (v/threshold)² per second; a
cue inside the band, or along the aircraft's, is free. This is classical washout's tilt-rate limit
in the perceived channel: a tilt that gives a sustained specific force may rotate the cabin only as
fast as the pilot does not perceive (canal mid-band gain 1: tilt rate ≲ b), and the head's
tangential acceleration of a fast tilt (h φ̈) cannot be sold as a lateral cue of the wrong sign.
Constraints on every predicted step: |c_d| ≤ D less its margin (:meth:`.cueing.Workspace.room`)
and ≤ ``excursion`` × the axis' own taut range (:meth:`.cueing.Workspace.taut_range`, where the
tensions' linearization about q_g holds), and every tendon between its floor and a ceiling,
T_floor ≤ T_g + K_c c + K_a c̈ ≤ T_g + ``tension_ceiling`` (T_g − T_floor) (the workspace's
linearized tensions: poses and accelerations together, so one axis may use the whole budget
when the others rest; the ceiling bounds the accelerations that would pull harder on every
tendon); at the horizon's end velocity and acceleration are zero, so the plan ends at rest
inside the taut workspace (a state from which staying there is always feasible).

Each update is bounded: OSQP is warm-started from the previous plan shifted onto the new horizon
and stops after ``max_iter`` iterations (and at a fixed interval of its ρ adaptation: OSQP's
timing-based choice would tie the iterates to the machine), so identical inputs give identical
plans on any machine, however loaded. A wall-clock budget (``solve_budget`` × the period) applies
only in real time (``realtime=True``: ``fly --realtime``), where a late plan is worth less than the
previous one: OSQP then gets what is left of the budget after the update's own work, and ``info``
records that the budget applied and how many updates overran it. If OSQP does not return a solution
(status other than solved / solved inaccurate), the previous plan is flown on — exactly: its
acceleration is piecewise linear, evaluated at the next update instant, and at rest after its end.
The cabin's state followed that plan exactly, so the rest of the plan is still feasible (it ends at
rest inside the taut workspace). ``info`` counts the fallbacks and every solver status, and gives
the iterations and the update times (mean, p99, max), by the wall clock and in the thread's own CPU
time (what the update costs, whatever else the machine runs).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from scipy import signal

from ..errors import TensegrityError
from .knots import CabinKnots, CueingResult
from .vestibular import VestibularModel
from .workspace import Workspace

NDOF = 6
NPLAT = 3 * NDOF  #: platform states: (position, velocity, acceleration) per coordinate
NO_TIME_LIMIT = 1e10  #: s: OSQP's "no time limit" (its default)
MIN_SOLVE_TIME = (
    1e-4  #: s: OSQP's time limit when the update's own work has used up its budget (one iteration)
)


@dataclasses.dataclass(frozen=True)
class MPCParams:
    """MPC cueing settings (SI units). Weights are dimensionless (everything is normalized)."""

    period: float = (
        0.04  #: s between updates (rounded to a multiple of the aircraft's sample period)
    )
    fine_steps: int = 10
    coarse_steps: int = 10
    coarse_factor: int = 5
    position_weight: float = 0.05
    velocity_weight: float = 0.05
    acceleration_weight: float = 0.01
    #: 0.1, not less: the plan's acceleration is piecewise linear, so an acceleration alternating
    #: from one knot to the next moves neither velocity nor position and, split between translation
    #: and tilt (a_y = h φ̈), not even the head's specific force; only the acceleration and jerk
    #: terms see it. At 0.001 the receding-horizon loop (unconstrained) had real poles at −0.80
    #: (yaw), −0.63 (sway + roll) and −0.54 (surge + pitch): a mode at half the update rate that
    #: rang on every gust, and which the closed loop's unequal tracking of translation and rotation
    #: turned into vibration at the head. At 0.1 every pole of frequency above a quarter of the
    #: update rate has |λ| ≤ 0.18 (each such mode decays 5× per update) and the perceived errors do
    #: not change
    jerk_weight: float = 0.1
    washout_frequency: float = 0.5  #: ω_w, rad/s: velocity scale x_max ω_w
    jerk_frequency: float = 10.0  #: ω_j, rad/s: jerk scale ā ω_j
    excursion: float = 2.0  #: pose bound in units of each axis' own taut range
    tension_ceiling: float = (
        1.0  #: tendons may gain at most this many budgets (T_g − T_floor) of tension
    )
    rotation_weight: float = (
        4.0  #: weight of the angular channels' squared errors (false rotation cues count double)
    )
    stimulus_weight: float = (
        0.5  #: weight of the raw stimulus error (threshold units), beside the perceived one
    )
    reference_decay: float | None = (
        None  #: s: the aircraft's stimulus is predicted to decay to trim as e^(−t/τ); None holds it
    )
    #: dead band of the perceived cues, in units of each channel's perception threshold: 0.8, the
    #: margin classical washout keeps below the threshold for its tilt rate (room for the closed
    #: loop's tracking error)
    false_cue_band: float = 0.8
    #: weight of a perceived cue's excess beyond its band, per second, in threshold units² (0: no
    #: band). A soft constraint: against a tracking term of weight w_t ≤ 4 whose error E
    #: (thresholds) an excess v would reduce, the optimum excess is about w_t E/w per predicted cue;
    #: the errors of turbulence reach ~10 thresholds (the A320's lateral gusts: stimulus std 8.4
    #: thresholds), so 1000 keeps v ≲ 0.04 threshold per cue, within the 0.2-threshold margin
    #: between band and threshold even where one excursion serves five predicted cues
    false_cue_weight: float = 1000.0
    #: OSQP eps_abs = eps_rel (the cost is in threshold units, the constraints carry margins)
    tolerance: float = 1e-3
    max_iter: int = (
        4000  #: OSQP iterations per update: the bound offline (deterministic; ~60-80 µs each)
    )
    #: the wall-clock budget of an update in real time, as a fraction of the period (0: none);
    #: offline it does not apply
    solve_budget: float = 0.5
    adaptive_rho_interval: int = (
        50  #: OSQP iterations between ρ adaptations (fixed: 0 would make it timing-based)
    )


def require_osqp():
    try:
        import osqp
    except ImportError:
        raise TensegrityError(
            "the mpc cueing needs the Python package 'osqp': pip install 'tensegrity-mj[flight]'"
        ) from None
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
    """Augmented continuous (A, B, C): state [platform (18); vestibular], input jerks (6), output
    perceived (6)."""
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
    ad, bd, _, _, _ = signal.cont2discrete(
        (a, b, np.zeros((1, a.shape[0])), np.zeros((1, b.shape[1]))), dt, method="zoh"
    )
    return ad, bd


class MPCCueing:
    """The condensed QP of the MPC and its solver, set up once; :meth:`step` per update.

    Decision variables x = [U; v]: U (N·6) the accelerations at the end of each step, v (N·6) each
    predicted perceived cue's excess beyond its dead band (see :meth:`_false_cue_bounds`).
    """

    def __init__(
        self,
        workspace: Workspace,
        params: MPCParams,
        model: VestibularModel,
        period: float,
        *,
        realtime: bool = False,
    ):
        self.params, self.model, self.workspace, self.period = (
            params,
            model,
            workspace,
            float(period),
        )
        #: s of wall clock per update, None offline (iterations alone bound a solve there)
        self.budget = (
            params.solve_budget * self.period if realtime and params.solve_budget > 0 else None
        )
        self.steps = np.array(
            [period] * params.fine_steps + [period * params.coarse_factor] * params.coarse_steps
        )
        self.ends = np.cumsum(self.steps)
        self.nu = len(self.steps) * NDOF
        self.nv = self.nu if params.false_cue_weight > 0 else 0
        self.scale_c, self.acc = workspace.box(simultaneity=1.0)  # normalization scales of the cost
        # poses: inside D less its margin, and within each axis' own taut range (where the tensions'
        # linearization about q_g holds: it must not buy tension on one axis with a far excursion on
        # another)
        self.lim = np.minimum(workspace.room(), params.excursion * workspace.taut_range())
        self.a_c, self.b_c, self.c_y = continuous_model(workspace, model)
        self.nz = self.a_c.shape[0]
        self.band = np.tile(params.false_cue_band * np.array(model.thresholds), len(self.steps))
        self._build()
        self._clock = 0.0  #: time of the next update since the first, s
        self._plan_t = np.zeros(
            1
        )  #: the plan flown: accelerations (K, 6) at times (K,) (piecewise linear)
        self._plan_a = np.zeros((1, NDOF))

    def _build(self):
        phi, gam, ref_x, ref_u = self._prediction()
        self.perc_gam = np.vstack(
            [self.c_y @ g for g in gam]
        )  # predicted perceived cues = perc_gam U + perc_phi z0
        self.perc_phi = np.vstack([self.c_y @ f for f in phi])
        self.ref_x, self.ref_u = (
            np.vstack(ref_x),
            np.vstack(ref_u),
        )  # the aircraft's: ref_x x_air + ref_u u_air
        self._cost(phi, gam, ref_x, ref_u)
        self._constraints(phi, gam)
        self._setup()

    def _prediction(self):
        """Condensed prediction z_i = Φ_i z_0 + Γ_i U (i = 1..N) and the reference r_i = R^x_i
        x_air + R^u_i u_air."""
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
        decay = (
            (lambda t: 1.0)
            if p.reference_decay is None
            else (lambda t: math.exp(-t / p.reference_decay))
        )
        for i, tau in enumerate(self.steps):
            ad, bd = disc[tau]
            cur_phi, cur_gam = ad @ cur_phi, ad @ cur_gam
            cur_gam[:, i * NDOF : (i + 1) * NDOF] += bd
            phi[i], gam[i] = cur_phi, cur_gam
            v = vest[tau]
            xa, ua = v.a @ xa, v.a @ ua + v.b * decay(ends[i] - 0.5 * tau)
            ref_x[i], ref_u[i] = v.c @ xa, v.c @ ua + v.d * decay(ends[i])
        # decision variables: the accelerations at the end of each step (far better conditioned than
        # the jerks): jerk = D U + E z0, j_i = (U_i − U_{i−1})/τ_i with U_{−1} = the current
        # acceleration
        self.jerk_u, self.jerk_z = np.zeros((n * NDOF, n * NDOF)), np.zeros((n * NDOF, nz))
        for i, tau in enumerate(self.steps):
            blk = slice(i * NDOF, (i + 1) * NDOF)
            self.jerk_u[blk, blk] = np.eye(NDOF) / tau
            if i:
                self.jerk_u[blk, (i - 1) * NDOF : i * NDOF] = -np.eye(NDOF) / tau
        self.jerk_z[:NDOF, [3 * d + 2 for d in range(NDOF)]] = -np.eye(NDOF) / self.steps[0]
        for i in range(n):
            phi[i] = phi[i] + gam[i] @ self.jerk_z
            gam[i] = gam[i] @ self.jerk_u
        return phi, gam, ref_x, ref_u

    def _cost(self, phi, gam, ref_x, ref_u):
        """Residual rows L_U U + L_z z0 + L_x x_air + L_u u_air; OSQP's P = 2 L_Uᵀ L_U, q = 2 L_Uᵀ
        (the rest)."""
        p, n, nz = self.params, len(self.steps), self.nz
        nv = ref_x.shape[2]
        thr = np.array(self.model.thresholds)
        scale_z = np.concatenate(
            [
                [1 / lim, 1 / (lim * p.washout_frequency), 1 / acc]
                for lim, acc in zip(self.scale_c, self.acc, strict=False)
            ]
        )
        w_z = np.tile([p.position_weight, p.velocity_weight, p.acceleration_weight], NDOF)
        stim = np.hstack([stimulus_matrix(self.workspace), np.zeros((6, nz - NPLAT))])
        channel_w = np.array([1.0] * 3 + [p.rotation_weight] * 3)
        blocks = []  # (L_U, L_z, L_x, L_u)
        for i, tau in enumerate(self.steps):
            sq = math.sqrt(tau)
            w = (sq * np.sqrt(channel_w) / thr)[:, None]
            blocks.append(
                (w * (self.c_y @ gam[i]), w * (self.c_y @ phi[i]), -w * ref_x[i], -w * ref_u[i])
            )
            if (
                p.stimulus_weight > 0
            ):  # the stimulus itself (Δf, ω) against the aircraft's held stimulus
                ws = math.sqrt(p.stimulus_weight) * w
                blocks.append(
                    (ws * (stim @ gam[i]), ws * (stim @ phi[i]), np.zeros((6, nv)), -ws * np.eye(6))
                )
            wz = (sq * np.sqrt(w_z) * scale_z)[:, None]
            blocks.append(
                (
                    wz * gam[i][:NPLAT],
                    wz * phi[i][:NPLAT],
                    np.zeros((NPLAT, nv)),
                    np.zeros((NPLAT, 6)),
                )
            )
        jerk = np.concatenate(
            [math.sqrt(p.jerk_weight * tau) / (self.acc * p.jerk_frequency) for tau in self.steps]
        )
        blocks.append(
            (
                jerk[:, None] * self.jerk_u,
                jerk[:, None] * self.jerk_z,
                np.zeros((n * NDOF, nv)),
                np.zeros((n * NDOF, 6)),
            )
        )
        lu, lz, lx, la = (np.vstack(part) for part in zip(*blocks, strict=False))
        self.hessian = 2 * lu.T @ lu
        self.q_z, self.q_x, self.q_u = 2 * lu.T @ lz, 2 * lu.T @ lx, 2 * lu.T @ la

    def _constraints(self, phi, gam):
        n, ws = len(self.steps), self.workspace
        pos, vel, acc = ([3 * d + k for d in range(NDOF)] for k in range(3))
        tension = np.zeros((12, self.nz))
        tension[:, pos], tension[:, acc] = ws.tension_pose, ws.tension_accel
        rows_g = [np.vstack([g[pos], tension @ g]) for g in gam] + [gam[-1][vel], gam[-1][acc]]
        rows_p = [np.vstack([f[pos], tension @ f]) for f in phi] + [phi[-1][vel], phi[-1][acc]]
        budget = ws.budget()
        lo = np.concatenate([-self.lim, -budget])
        hi = np.concatenate([self.lim, self.params.tension_ceiling * budget])
        c_gam, c_phi = np.vstack(rows_g), np.vstack(rows_p)
        self.c_lo = np.concatenate([np.tile(lo, n), np.zeros(2 * NDOF)])
        self.c_hi = np.concatenate([np.tile(hi, n), np.zeros(2 * NDOF)])
        if not self.nv:
            self.c_gam, self.c_phi = c_gam, c_phi
            return
        # hard rows act on U alone; the false-cue rows: s − v within the dead band (v free: the
        # cue's excess)
        self.c_gam = np.vstack(
            [
                np.hstack([c_gam, np.zeros((len(c_gam), self.nv))]),
                np.hstack([self.perc_gam, -np.eye(self.nv)]),
            ]
        )
        self.c_phi = np.vstack([c_phi, self.perc_phi])

    def _false_cue_bounds(self, x_air, u_air) -> tuple[np.ndarray, np.ndarray]:
        """Dead band of each predicted perceived cue s_i (N·6): where the aircraft's â_i ≥ b it is s
        ≥ −b, where â_i ≤ −b it is s ≤ b, and in between |s| ≤ b, with b = ``false_cue_band`` × the
        channel's threshold.

        A cue beyond its band is a false one — perceived with the sign opposite the aircraft's, or
        where the aircraft's pilot perceives none — and costs ``false_cue_weight`` (v/threshold)²
        per second (v = the excess): a cue below the band, or along the aircraft's, is free. So a
        tilt that gives a sustained specific force is not perceived as a rotation: its rate stays
        within the band, as classical washout's tilt-rate limit does.
        """
        ref = self.ref_x @ x_air + self.ref_u @ u_air
        b = self.band
        return np.where(ref <= -b, -np.inf, -b), np.where(ref >= b, np.inf, b)

    def _setup(self):
        import scipy.sparse as sp

        osqp = require_osqp()
        p = self.params
        thr = np.tile(np.array(self.model.thresholds), len(self.steps))
        w_v = (
            2.0 * p.false_cue_weight * np.repeat(self.steps, NDOF) / thr**2
            if self.nv
            else np.zeros(0)
        )
        hessian = sp.block_diag([sp.csc_matrix(self.hessian), sp.diags(w_v)], format="csc")
        self.solver = osqp.OSQP()
        self.solver.setup(
            sp.triu(hessian, format="csc"),
            np.zeros(self.nu + self.nv),
            sp.csc_matrix(self.c_gam),
            *self._bounds(np.zeros(self.nz), None, None),
            verbose=False,
            eps_abs=p.tolerance,
            eps_rel=p.tolerance,
            max_iter=p.max_iter,
            polishing=False,
            warm_starting=True,
            adaptive_rho_interval=p.adaptive_rho_interval,
            time_limit=NO_TIME_LIMIT,
        )
        self._ok = {osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE}

    def _bounds(self, z, x_air, u_air):
        lo, hi = self.c_lo, self.c_hi
        if self.nv:
            flo, fhi = (
                (-self.band, self.band) if x_air is None else self._false_cue_bounds(x_air, u_air)
            )
            lo, hi = np.concatenate([lo, flo]), np.concatenate([hi, fhi])
        off = self.c_phi @ z
        return lo - off, hi - off

    def _plan_at(self, t) -> np.ndarray:
        """Accelerations (…, 6) of the plan flown at times t (its piecewise-linear interpolant; at
        rest after it)."""
        t = np.atleast_1d(t)
        return np.stack(
            [np.interp(t, self._plan_t, self._plan_a[:, d], right=0.0) for d in range(NDOF)],
            axis=-1,
        )

    def step(self, z, x_air, u_air, started: float | None = None) -> tuple[np.ndarray, object]:
        """Jerks (6,) to fly over the next period from augmented state z, given the aircraft's
        vestibular state and stimulus, and the solver's result. If OSQP does not solve the QP within
        its iteration limit (or, in real time, the wall-clock budget left since ``started``, a
        :func:`time.perf_counter` reading), the previous plan — feasible for this state, which
        followed it exactly — is flown on (``ok`` False)."""
        started = time.perf_counter() if started is None else started
        t0 = self._clock
        acc_now = z[2:NPLAT:3]
        q = np.concatenate([self.q_z @ z + self.q_x @ x_air + self.q_u @ u_air, np.zeros(self.nv)])
        lo, hi = self._bounds(z, x_air, u_air)
        self.solver.update(q=q, l=lo, u=hi)
        shifted = self._plan_at(
            t0 + self.ends
        ).ravel()  # the previous plan on this horizon: the warm start
        self.solver.warm_start(x=np.concatenate([shifted, np.zeros(self.nv)]))
        if self.budget is not None:
            left = self.budget - (time.perf_counter() - started)
            self.solver.update_settings(time_limit=max(left, MIN_SOLVE_TIME))
        res = self.solver.solve(raise_error=False)
        ok = res.info.status_val in self._ok and bool(np.all(np.isfinite(res.x)))
        if ok:
            self._plan_t = t0 + np.concatenate([[0.0], self.ends])
            self._plan_a = np.vstack([acc_now, res.x[: self.nu].reshape(-1, NDOF)])
        self._clock = t0 + self.period
        jerk = (self._plan_at(self._clock)[0] - acc_now) / self.period
        return jerk, (ok, res.info)


def cue_mpc(
    motion,
    workspace: Workspace,
    params: MPCParams | None = None,
    model: VestibularModel | None = None,
    *,
    realtime: bool = False,
) -> CueingResult:
    """MPC cueing of an :class:`~.sources.AircraftMotion`; knots every period, each update's time
    measured.

    ``realtime``: each update gets the wall-clock budget ``params.solve_budget`` × the period (see
    the module docstring); offline (the default) the iteration bound alone stops OSQP, so the plans
    repeat.
    """
    params = params or MPCParams()
    model = model or VestibularModel()
    h = motion.dt
    m = max(1, int(round(params.period / h)))
    mpc = MPCCueing(workspace, params, model, m * h, realtime=realtime)
    stim = motion.stimulus(workspace.gravity) - np.array(
        [0.0, 0.0, workspace.gravity, 0.0, 0.0, 0.0]
    )
    _, x_air = model.discrete(h).simulate(stim)
    updates = range(0, len(motion.t), m)
    knots = np.zeros((len(updates) + 1, NPLAT))
    times, cpu, iters = (np.empty(len(updates)) for _ in range(3))
    status: dict[str, int] = {}
    fallbacks = 0
    z = np.zeros(mpc.nz)
    for j, k in enumerate(updates):
        knots[j] = z[:NPLAT]
        start, start_cpu = time.perf_counter(), time.thread_time()
        jerk, (ok, info) = mpc.step(z, x_air[k], stim[k], started=start)
        times[j], cpu[j] = time.perf_counter() - start, time.thread_time() - start_cpu
        iters[j] = info.iter
        status[info.status] = status.get(info.status, 0) + 1
        fallbacks += not ok
        z = mpc.a0 @ z + mpc.b0 @ jerk
    knots[-1] = z[:NPLAT]
    t = np.arange(len(knots)) * mpc.period
    c, cd, cdd = knots[:, 0::3], knots[:, 1::3], knots[:, 2::3]
    info = {
        "period": mpc.period,
        "horizon_s": float(mpc.steps.sum()),
        "updates": len(updates),
        "fallbacks": int(fallbacks),
        "solver_status": status,
        "iteration_limit": params.max_iter,
        "wall_clock_budget_applied": mpc.budget is not None,
        "wall_clock_budget_s": mpc.budget,
        **_spread("solve_time", times),
        **_spread("update_cpu", cpu),
        **_spread("iterations", iters),
        "updates_over_budget": None if mpc.budget is None else int(np.sum(times > mpc.budget)),
        "updates_over_period": int(np.sum(times > mpc.period)),
        "limits": mpc.lim.tolist(),
        "cost_scales": mpc.scale_c.tolist(),
        "accel_scales": mpc.acc.tolist(),
    }
    return CueingResult("mpc", CabinKnots(t, c, cd, cdd), solve_times=times, info=info)


def _spread(name: str, values: np.ndarray) -> dict:
    """{name_mean(_s), name_p99(_s), name_max(_s)} of per-update values (seconds, unless
    iterations)."""
    unit = "" if name == "iterations" else "_s"
    return {
        f"{name}_{k}{unit}": float(f(values))
        for k, f in (("mean", np.mean), ("p99", lambda v: np.percentile(v, 99)), ("max", np.max))
    }
