"""The cueing of a live stream, one control step at a time: the held stimulus → the desired state.

A server calls :meth:`~ClassicalFeed.step` once per control step k (plant time t_k = k·dt) with
the stimulus row held then ((f, ω), :meth:`~tensegrity_mj.live.stimulus.StimulusHold.vector`)
and gets the desired cabin state (q^d, q̇^d, q̈^d) at t_k, causally, plus the arrival times of
the packets whose first use is the tendon command of this step (their latency ends when that
command goes out). Both feeds share the cueing of ``fly``:

* :class:`ClassicalFeed`: :class:`~tensegrity_mj.flight.cueing.ClassicalWashout` stepped at the
  loop's dt. The desired state at t_k is the filters' output for the stimulus held from t_k on
  (the high-pass filters pass the acceleration through: C x + D u), so a packet is flown by the
  first step after it arrives. ``fly`` samples the same filters on the aircraft's 8 ms grid and
  interpolates; at the loop's 1 ms there is nothing to interpolate.
* :class:`MPCFeed`: :class:`~tensegrity_mj.flight.cueing_mpc.MPCCueing` re-planned every period P
  (40 ms, rounded to steps) in a worker process (OSQP holds the interpreter lock while it
  solves: in a thread it would stall the 1 kHz loop). Update j plans the jerks from τ_j = jP on;
  it is dispatched a lead L (the wall-clock budget, half the period) before τ_j, from the state
  z(τ_j), which is already known (the plan flown since τ_{j−1} fixes it), the aircraft's
  vestibular state predicted to τ_j with the stimulus held (as the MPC itself predicts), and that
  stimulus. OSQP's own wall-clock limit is 3/4 of the lead, the rest is for the process hand-off.
  Its result is needed at τ_j: if it is late, the loop waits for it (counted, and the steps then
  late are counted by the server). Between updates the plan (constant jerk) is flown exactly:
  the platform's triple integrators discretized at dt, reset to the MPC's own z(τ_j) at each
  update. A packet consumed by update j is first used by the command at τ_j + dt.
"""

from __future__ import annotations

import multiprocessing
import signal
import time

import numpy as np
from scipy import signal as sig

from ..control import DesiredState
from ..errors import TensegrityError
from ..flight import cueing as cu
from ..flight.vestibular import VestibularModel
from .latency import LatencyHistogram

BUDGET_FRACTION = (
    0.5  #: the MPC's lead (its wall-clock budget per update), as a fraction of its period
)
SOLVER_SHARE = (
    0.75  #: OSQP's time limit as a fraction of the lead (the rest: the update's own work, IPC)
)
WORKER_TIMEOUT_S = 30.0  #: a plan not back this long after it was due: the worker is taken as dead


class _ToPaper:
    """:meth:`Workspace.to_paper <tensegrity_mj.flight.cueing.Workspace.to_paper>` with its map made
    once: the same products (q_g + c Mᵀ, ċ Mᵀ, c̈ Mᵀ), so the same numbers, at every step."""

    def __init__(self, workspace: cu.Workspace):
        self.q_g, self.mt = workspace.q_g, workspace.paper_map().T

    def __call__(self, t: float, c, cd, cdd) -> DesiredState:
        return DesiredState(t, self.q_g + c @ self.mt, cd @ self.mt, cdd @ self.mt)


class ClassicalFeed:
    """Classical washout at the loop's step (module docstring)."""

    name = "classical"

    def __init__(
        self, workspace: cu.Workspace, dt: float, params: cu.ClassicalParams | None = None
    ):
        self.workspace, self.dt = workspace, float(dt)
        self.washout = cu.ClassicalWashout(workspace, dt, params)
        self._desired = _ToPaper(workspace)

    def step(self, k: int, stimulus, take_fresh) -> tuple[DesiredState, list[int]]:
        """The desired state at t_k for the stimulus held from t_k on; ``take_fresh()`` gives the
        arrival of the held packet if no command has used it yet."""
        c, cd, cdd = self.washout.update(stimulus)
        fresh = take_fresh()
        return self._desired(k * self.dt, c, cd, cdd), ([] if fresh is None else [fresh])

    def info(self) -> dict:
        return {"algorithm": "classical", "step_s": self.dt, **self.washout.info()}

    def close(self) -> None:
        pass


# ---------------------------------------------------------------------------------------- MPC
def _plan_worker(conn, workspace, params, model, period: float, time_limit: float) -> None:
    """The worker process: one :class:`MPCCueing`, an update per request, until the pipe closes."""
    signal.signal(
        signal.SIGINT, signal.SIG_IGN
    )  # the server decides when to stop (it closes the pipe)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    from ..flight.cueing_mpc import MPCCueing

    mpc = MPCCueing(workspace, params, model, period)
    # the real-time budget, whatever the offline one (1e10 s: none, as MPCCueing writes it)
    mpc.solver.update_settings(time_limit=time_limit if time_limit > 0 else 1e10)
    conn.send(("ready", mpc.nz))
    while True:
        try:
            request = conn.recv()
        except (EOFError, OSError):
            return
        if request is None:
            return
        j, z, x_air, u_air = request
        start = time.perf_counter()
        jerk, (ok, info) = mpc.step(z, x_air, u_air)
        z_next = mpc.a0 @ z + mpc.b0 @ jerk
        conn.send(
            (
                j,
                jerk,
                z_next,
                bool(ok),
                str(info.status),
                int(info.iter),
                time.perf_counter() - start,
            )
        )


class MPCFeed:
    """MPC cueing re-planned every period in a worker process (module docstring).

    ``budget`` (s): the lead with which an update is dispatched before it is flown (default
    :data:`BUDGET_FRACTION` of the period, rounded to steps, at least one step). ``time_limit``
    (s): OSQP's wall-clock limit per update (default :data:`SOLVER_SHARE` of the lead; 0: none,
    the iteration limit alone bounds a solve, so a loaded machine gives the same plans).
    """

    name = "mpc"

    def __init__(
        self,
        workspace: cu.Workspace,
        dt: float,
        params=None,
        model: VestibularModel | None = None,
        budget: float | None = None,
        time_limit: float | None = None,
    ):
        from ..flight.cueing_mpc import NPLAT, MPCParams, continuous_model, require_osqp

        require_osqp()
        self.workspace, self.dt = workspace, float(dt)
        self._desired = _ToPaper(workspace)
        self.params = params or MPCParams()
        self.model = model or VestibularModel()
        self.steps_per_update = max(1, int(round(self.params.period / self.dt)))
        self.period = self.steps_per_update * self.dt
        lead = BUDGET_FRACTION * self.period if budget is None else float(budget)
        self.lead = min(self.steps_per_update, max(1, int(round(lead / self.dt))))  # steps
        self.budget_s = self.lead * self.dt
        self.time_limit_s = (
            SOLVER_SHARE * self.budget_s if time_limit is None else float(time_limit)
        )
        a, b, _ = continuous_model(workspace, self.model)
        self._a_dt, self._b_dt = _zoh(
            a[:NPLAT, :NPLAT], b[:NPLAT], self.dt
        )  # the platform: triple integrators
        g = workspace.gravity
        self._trim = np.array([0.0, 0.0, g, 0.0, 0.0, 0.0])
        vest = self.model.discrete(self.dt)
        self._vest_a, self._vest_b = vest.a, vest.b
        ahead = self.model.discrete(self.lead * self.dt)
        self._ahead_a, self._ahead_b = ahead.a, ahead.b
        self._x_air = np.zeros(
            vest.a.shape[0]
        )  #: the aircraft's vestibular state now (trim: at rest)
        self.solve_times = LatencyHistogram()
        self.round_trips = LatencyHistogram()
        self.status: dict[str, int] = {}
        self.updates = self.fallbacks = self.late = 0
        self.iterations_max, self._iterations = 0, 0
        self.solve_time_sum = 0.0
        self.wait_max_s = 0.0
        self._conn = self._proc = None
        self._first_use = None  #: (step, arrival) of the latest update's first command

    # -- lifetime ----------------------------------------------------------------------------
    def start(self) -> None:
        """Start the worker and plan update 0 (from rest, the trim's stimulus) before the stream."""
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(
            target=_plan_worker,
            name="tensegrity-mj-mpc",
            daemon=True,
            args=(child, self.workspace, self.params, self.model, self.period, self.time_limit_s),
        )
        self._proc.start()
        child.close()
        kind, nz = self._receive(120.0)  # the worker imports and sets its QP up (a few s)
        if kind != "ready":
            raise TensegrityError("the MPC worker did not start")
        self._z = np.zeros(nz)  #: the MPC's state at the next update instant
        self._plat = np.zeros(self._a_dt.shape[0])  #: the platform's state now
        self._dispatch(0, time.monotonic_ns(), None)
        self._collect(0)

    def close(self) -> None:
        if self._conn is not None:
            try:
                self._conn.send(None)
            except (OSError, ValueError):
                pass
            self._conn.close()
            self._conn = None
        if self._proc is not None:
            self._proc.join(timeout=5.0)
            if self._proc.is_alive():
                self._proc.terminate()
                self._proc.join(timeout=5.0)
            self._proc = None

    # -- the loop ----------------------------------------------------------------------------
    def step(self, k: int, stimulus, take_fresh) -> tuple[DesiredState, list[int]]:
        """The desired state at t_k (the plan flown); updates dispatched and collected on time."""
        m = self.steps_per_update
        used = []
        if k and k % m == 0:  # τ_j: the plan of update j is flown from now on
            self._collect(k // m)
        if (k + self.lead) % m == 0:  # dispatch update j + 1, flown from τ_{j+1} = k + lead
            u = np.asarray(stimulus, dtype=float) - self._trim
            x_then = self._ahead_a @ self._x_air + self._ahead_b @ u
            self._dispatch((k + self.lead) // m, take_fresh(), (x_then, u))
        if self._first_use is not None and k == self._first_use[0]:
            used, self._first_use = [a for a in self._first_use[1:] if a is not None], None
        p = self._plat
        desired = self._desired(k * self.dt, p[0::3], p[1::3], p[2::3])
        self._plat = self._a_dt @ p + self._b_dt @ self._jerk
        self._x_air = self._vest_a @ self._x_air + self._vest_b @ (
            np.asarray(stimulus, dtype=float) - self._trim
        )
        return desired, used

    def _dispatch(self, j: int, arrival, aircraft) -> None:
        x_air, u = (np.zeros(self._x_air.shape), np.zeros(6)) if aircraft is None else aircraft
        self._conn.send((j, self._z, x_air, u))
        self._pending = (j, time.monotonic_ns(), arrival)

    def _collect(self, j: int) -> None:
        pj, sent_ns, arrival = self._pending
        if pj != j:
            raise TensegrityError(f"MPC update {j} was never dispatched (pending: {pj})")
        late = not self._conn.poll(0)
        start = time.perf_counter()
        reply = self._receive(WORKER_TIMEOUT_S)
        if late:
            self.late += 1
            self.wait_max_s = max(self.wait_max_s, time.perf_counter() - start)
        rj, jerk, z_next, ok, status, iters, solve_s = reply
        self.round_trips.add((time.monotonic_ns() - sent_ns) / 1e9)
        self.solve_times.add(solve_s)
        self.solve_time_sum += solve_s
        self.updates += 1
        self.fallbacks += not ok
        self.status[status] = self.status.get(status, 0) + 1
        self._iterations += iters
        self.iterations_max = max(self.iterations_max, iters)
        self._plat = self._z[: self._plat.shape[0]].copy()  # z(τ_j) exactly, as the MPC has it
        self._jerk, self._z = np.asarray(jerk, dtype=float), np.asarray(z_next, dtype=float)
        self._first_use = (j * self.steps_per_update + 1, arrival)

    def _receive(self, timeout: float):
        if not self._conn.poll(timeout):
            alive = self._proc is not None and self._proc.is_alive()
            raise TensegrityError(
                f"the MPC worker {'did not answer within' if alive else 'exited; waited'} "
                f"{timeout:g} s"
            )
        try:
            return self._conn.recv()
        except (EOFError, OSError):
            raise TensegrityError("the MPC worker exited") from None

    def info(self) -> dict:
        """What the updates did and the budget they were given, JSON-ready."""
        st = self.solve_times
        p = self.params
        horizon = self.period * (p.fine_steps + p.coarse_steps * p.coarse_factor)
        return {
            "algorithm": "mpc",
            "period": self.period,
            "horizon_s": horizon,
            "updates": self.updates,
            "budget_s": self.budget_s,
            "lead_steps": self.lead,
            "osqp_time_limit_s": self.time_limit_s,
            "max_iter": self.params.max_iter,
            "fallbacks": self.fallbacks,
            "solver_status": dict(self.status),
            "updates_late": self.late,
            "wait_max_s": self.wait_max_s,
            "solve_time_mean_s": self.solve_time_sum / self.updates if self.updates else None,
            "solve_time_p50_s": st.percentile(50) if st.count else None,
            "solve_time_p99_s": st.percentile(99) if st.count else None,
            "solve_time_max_s": st.max if st.count else None,
            "round_trip_p99_s": self.round_trips.percentile(99) if self.round_trips.count else None,
            "round_trip_max_s": self.round_trips.max if self.round_trips.count else None,
            "iterations_mean": self._iterations / self.updates if self.updates else None,
            "iterations_max": self.iterations_max,
        }


def _zoh(a, b, dt):
    ad, bd, _, _, _ = sig.cont2discrete(
        (a, b, np.zeros((1, a.shape[0])), np.zeros((1, b.shape[1]))), dt, method="zoh"
    )
    return ad, bd


def make_feed(cueing: str, workspace: cu.Workspace, dt: float, params=None):
    """The feed of cueing ``cueing`` ('classical' or 'mpc') at step ``dt``."""
    if cueing == "classical":
        return ClassicalFeed(workspace, dt, params)
    if cueing == "mpc":
        return MPCFeed(workspace, dt, params)
    raise TensegrityError(f"a live stream is cued with classical or mpc, got {cueing!r}")
