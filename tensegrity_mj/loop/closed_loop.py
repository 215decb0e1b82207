"""The closed loop: desired motion → controller → rest lengths written into the plants, every step.

Each control period k (length dt, zero-order hold), for every cabin still flying:

1. read the plant at t_k: q, q̇, tendon lengths l, Jacobian A(q), bar end points;
2. the controller's tendon command from the reading and the desired q^d, q̇^d, q̈^d at t_k
   (the paper's: u from eq 41, T^a = A^a(q)⁻¹(u0 − u), rest lengths l_r = k l/(k + T) of
   eq 38 with T ≤ 0 clamped (slack); passive tendons keep their prestress rest lengths);
3. write all 12 rest lengths and spring rates into the plant; advance it dt;
4. the monitors (:mod:`.monitors`): slack tendons, bars closer than their diameter, the state
   leaving the design domain D, near-singular A^a — each recorded when it starts.

A cabin's run stops cleanly when its *desired* motion leaves D (the controller's guarantee
is only claimed inside D), on engine divergence, on an A^a with no inverse, or — with
``on_fault='stop'`` — at the first fault of any kind. With ``on_fault='record'`` the monitors
only observe, so they run once on the recorded histories after the flight (the same
function, :func:`~.monitors.detect_faults`, that ``'stop'`` calls on every new row).

:func:`run_cabins_reference` is the plain loop, written once for N cabins (a single run is
N = 1): every step for every cabin through the :class:`~tensegrity_mj.plants.base.Plant`
and :class:`~tensegrity_mj.control.Controller` interfaces, monitors inline. MuJoCo plants and
analytic plants with the compiled RK4, flown by the paper's controller, take the compiled fast
path (:mod:`.fast_path`) instead, which computes the same maths and is checked against this
loop (``tests/test_fast_path.py``, ``tests/test_fast_path_analytic.py``).
:func:`run_closed_loop` (one plant) and :func:`run_cabins` (several) choose between them.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..all_tendon_control import AllTendonController
from ..control import DesiredState, RobustTracker, TendonCommand, TrackingController, tensions_at_rates
from ..errors import ControllerError, SimulationError
from .monitors import (
    CHANNELS,
    SINGULAR_COND,
    Domain,
    Fault,
    desired_left_domain,
    detect_faults,
    first_violations,
    min_cross_bar_distances,
)

__all__ = ["CHANNELS", "SINGULAR_COND", "DesiredTrack", "Domain", "Fault", "RunResult", "run_cabins",
           "run_cabins_reference", "run_closed_loop", "run_closed_loop_reference"]


@dataclasses.dataclass
class RunResult:
    """Time histories of a closed-loop run (arrays share the first axis, time)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray  #: left limit at t_k: the state reached with the tendons of period k − 1
    q_des: np.ndarray
    qd_des: np.ndarray
    qdd_des: np.ndarray
    rest_lengths: np.ndarray  #: (n, 12) held over [t_k, t_k+1)
    tensions: np.ndarray  #: (n, 12) at t_k with the rest lengths of period k
    requested_tensions: np.ndarray  #: (n, 6) controller's T^a before clamping (NaN if it has none)
    slack: np.ndarray  #: (n, 12) bool
    min_bar_distance: np.ndarray  #: (n,)
    control: np.ndarray  #: (n, 6) u (NaN if the controller has none)
    faults: list
    stop_reason: str | None
    active: tuple
    dt: float

    def arrays(self) -> dict:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if isinstance(getattr(self, f.name), np.ndarray)}


@dataclasses.dataclass
class DesiredTrack:
    """Desired motions on the control grid: t (n,), K motions q, q̇, q̈ (K, n, 6), and the motion
    each of the N cabins flies, ``index`` (N,) (cabins that share a motion share its rows)."""

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    index: np.ndarray

    @classmethod
    def of(cls, desired, n_cabins: int) -> DesiredTrack:
        """From a (t, q^d, q̇^d, q̈^d) tuple with (n, 6) arrays (one motion for all cabins) or (N, n, 6)."""
        if isinstance(desired, DesiredTrack):
            if len(desired.index) != n_cabins:
                raise SimulationError(f"desired motions for {len(desired.index)} cabins, not {n_cabins}")
            return desired
        t, q, qd, qdd = (np.asarray(x, dtype=float) for x in desired)
        if q.ndim == 2:
            q, qd, qdd = q[None], qd[None], qdd[None]
        if q.shape[0] not in (1, n_cabins) or not q.shape == qd.shape == qdd.shape or q.shape[1:] != (len(t), 6):
            raise SimulationError(f"desired motion of shape {q.shape} does not fit {n_cabins} cabins on {len(t)} steps")
        index = np.zeros(n_cabins, dtype=np.int64) if q.shape[0] == 1 else np.arange(n_cabins)
        return cls(t, q, qd, qdd, index)

    def of_cabin(self, s: int, rows=slice(None)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(q^d, q̇^d, q̈^d) of cabin ``s`` on ``rows``."""
        k = self.index[s]
        return self.q[k, rows], self.qd[k, rows], self.qdd[k, rows]


def as_controller(controller, passive_rest_lengths=None, stiffness=None):
    """A :class:`RobustTracker` becomes the paper's :class:`TrackingController`; a Controller stays."""
    if isinstance(controller, RobustTracker):
        if passive_rest_lengths is None or stiffness is None:
            raise ControllerError("a RobustTracker needs passive_rest_lengths and stiffness (k) to fly")
        return TrackingController(controller, passive_rest_lengths, stiffness)
    if not callable(controller):
        raise ControllerError(f"controller must be callable (reading, desired) -> TendonCommand, got {controller!r}")
    return controller


def run_closed_loop(plant, controller, desired, domain: Domain, *, passive_rest_lengths=None, stiffness=None,
                    bar_diameter: float, t_end: float, on_fault: str = "record", fast: bool | None = None) -> RunResult:
    """Fly ``plant`` along ``desired`` = (t, q^d, q̇^d, q̈^d) on the plant's step grid with ``controller``.

    ``controller`` is any :class:`~tensegrity_mj.control.Controller`, or a
    :class:`~tensegrity_mj.control.RobustTracker` with ``passive_rest_lengths`` (12,) for the
    tendons outside its active set and the tendons' ``stiffness`` k (12,). ``on_fault='stop'``
    stops at the first fault of any kind; ``'record'`` (default) records slack, touching bars,
    leaving D and near-singular A^a, and stops only on divergence, on a singular A^a or when the
    desired motion leaves D. ``fast`` forces (True) or forbids (False) the compiled fast path;
    None takes it where it applies.
    """
    return run_cabins([plant], controller, desired, [domain], passive_rest_lengths=passive_rest_lengths,
                      stiffness=stiffness, bar_diameter=bar_diameter, t_end=t_end, on_fault=on_fault, fast=fast)[0]


def run_closed_loop_reference(plant, controller, desired, domain: Domain, *, passive_rest_lengths=None, stiffness=None,
                              bar_diameter: float, t_end: float, on_fault: str = "record") -> RunResult:
    """:func:`run_closed_loop` on the plain per-step loop, whatever the plant."""
    return run_closed_loop(plant, controller, desired, domain, passive_rest_lengths=passive_rest_lengths,
                           stiffness=stiffness, bar_diameter=bar_diameter, t_end=t_end, on_fault=on_fault, fast=False)


def run_cabins(plants, controller, desired, domains, *, passive_rest_lengths=None, stiffness=None,
               bar_diameter: float, t_end: float, on_fault: str = "record", fast: bool | None = None,
               record: bool = True, threads: int | None = None) -> list[RunResult]:
    """Fly N cabins (``plants``, each with its domain) with one controller; a RunResult per cabin.

    ``desired`` holds one motion for all cabins ((n, 6) arrays) or one each ((N, n, 6)).
    ``record=False`` (fast path only) keeps only the last row of each history, for timing.
    ``threads`` caps the fast path's worker threads (default: every core).
    """
    if on_fault not in ("stop", "record"):
        raise ValueError(f"on_fault must be 'stop' or 'record', got {on_fault!r}")
    plants = list(plants)
    controller = as_controller(controller, passive_rest_lengths, stiffness)
    track = DesiredTrack.of(desired, len(plants))
    from . import fast_path

    back_end = fast_path.backend(plants, controller) if on_fault == "record" else None
    eligible = back_end is not None
    if fast and not eligible:
        raise SimulationError("the compiled fast path needs MuJoCo plants or analytic plants with integrator 'rk4', "
                              "the paper's controller, on_fault='record' and numba (pip install 'tensegrity-mj[perf]')")
    if eligible and fast is not False:
        return fast_path.run(plants, controller, track, domains, bar_diameter=bar_diameter, t_end=t_end,
                             record=record, threads=threads, back_end=back_end)
    if not record:
        raise SimulationError("record=False needs the compiled fast path")
    return run_cabins_reference(plants, controller, track, domains, bar_diameter=bar_diameter, t_end=t_end,
                                on_fault=on_fault)


# ------------------------------------------------------------------------------------- reference
def steps_to_fly(track: DesiredTrack, domains, dt: float, t_end: float) -> tuple[int, np.ndarray, list]:
    """(n, per-cabin steps before the desired motion leaves D, the fault that ends each there or None)."""
    n = min(len(track.t), int(round(t_end / dt)) + 1)
    n_run, ends = np.full(len(domains), n), []
    for s, domain in enumerate(domains):
        viol = first_violations(domain, track.of_cabin(s, slice(0, n))[0])
        hit = np.nonzero(viol >= 0)[0]
        if hit.size:
            n_run[s] = hit[0]
            ends.append(desired_left_domain(float(track.t[hit[0]]), int(viol[hit[0]])))
        else:
            ends.append(None)
    return n, n_run, ends


def _commands(controller, readings: list, track: DesiredTrack, live: list, i: int) -> TendonCommand:
    """Stacked tendon commands for the live cabins (rows in ``live`` order)."""
    if isinstance(controller, (TrackingController, AllTendonController)):
        st = lambda name: np.array([getattr(r, name) for r in readings])  # noqa: E731
        k = track.index[live]
        return controller.commands(st("q"), st("qd"), st("lengths"), st("jacobian"), track.q[k, i], track.qd[k, i],
                                   track.qdd[k, i])
    rows = []
    for r, s in zip(readings, live):
        out = controller(r, DesiredState(float(track.t[i]), *track.of_cabin(s, i)))
        rows.append(_checked_command(out, float(track.t[i])))
    stack = lambda name, fill: np.stack([fill if getattr(c, name) is None else getattr(c, name) for c in rows])  # noqa: E731
    return TendonCommand(stack("rest_lengths", None), stack("spring_rates", None), stack("slack", np.zeros(12, bool)),
                         stack("requested_tensions", np.full(_requested_width(controller), np.nan)),
                         stack("control", np.full(6, np.nan)),
                         np.array([float(c.condition) for c in rows]),
                         np.array([bool(np.any(c.infeasible)) for c in rows]))


def _requested_width(controller) -> int:
    """``requested_tensions``' columns: one per active tendon (six if the controller names none)."""
    return len(getattr(controller, "active", ())) or 6


def _checked_command(out, t: float) -> TendonCommand:
    if not isinstance(out, TendonCommand):
        try:
            rest, rates = out
        except (TypeError, ValueError):
            raise ControllerError(f"the controller returned {type(out).__name__} at t = {t:.4g} s: expected a "
                                  "TendonCommand or (rest_lengths, spring_rates)") from None
        out = TendonCommand(np.asarray(rest, dtype=float), np.asarray(rates, dtype=float))
    for name in ("rest_lengths", "spring_rates"):
        v = np.asarray(getattr(out, name), dtype=float)
        if v.shape != (12,) or not (np.isfinite(v).all() and (v > 0).all()):
            raise ControllerError(f"the controller's {name} at t = {t:.4g} s must be 12 positive finite numbers, "
                                  f"got shape {v.shape}")
        setattr(out, name, v)
    return out


@dataclasses.dataclass
class _History:
    """Per-cabin histories of the reference loop (NaN until written)."""

    n_cabins: int
    n: int
    n_requested: int = 6  #: columns of the requested tensions (the active tendons)

    def __post_init__(self):
        shape = lambda w: (self.n_cabins, self.n, w)  # noqa: E731
        self.q, self.qd, self.qdd = (np.full(shape(6), np.nan) for _ in range(3))
        self.rest, self.tension = np.full(shape(12), np.nan), np.full(shape(12), np.nan)
        self.req, self.u = np.full(shape(self.n_requested), np.nan), np.full(shape(6), np.nan)
        self.slack = np.zeros(shape(12), dtype=bool)
        self.infeasible = np.zeros((self.n_cabins, self.n), dtype=bool)
        self.bars = np.zeros((self.n_cabins, self.n, 6, 2, 3))
        self.dist, self.cond = np.full((self.n_cabins, self.n), np.nan), np.full((self.n_cabins, self.n), np.nan)


def run_cabins_reference(plants, controller, track: DesiredTrack, domains, *, bar_diameter: float, t_end: float,
                         on_fault: str = "record") -> list[RunResult]:
    """The plain loop: every step, every live cabin, through the Plant and Controller interfaces."""
    n_cab = len(plants)
    dt = float(plants[0].dt)
    n, n_run, ends = steps_to_fly(track, domains, dt, t_end)
    h = _History(n_cab, n, _requested_width(controller))
    faults = [[] for _ in range(n_cab)]
    flags = [None] * n_cab
    stop = [None] * n_cab  #: stop reason of a cabin that stopped before its n_run
    last = n_run.copy()  #: rows recorded
    for s, plant in enumerate(plants):
        h.qdd[s, 0] = plant.acceleration()
    for i in range(n):
        live = [s for s in range(n_cab) if i < last[s]]
        if not live:
            break
        readings = [plants[s].read() for s in live]
        cmd = _commands(controller, readings, track, live, i)
        for j, s in enumerate(live):
            r = readings[j]
            commanded = np.isfinite(cmd.rest_lengths[j]).all()  # NaN: A^a had no inverse
            if commanded:
                plants[s].set_tendons(cmd.rest_lengths[j], cmd.spring_rates[j])
            _record_row(h, s, i, r, cmd, j)
            if on_fault == "stop":
                h.dist[s, i] = min_cross_bar_distances(r.bars)
                new, flags[s] = detect_faults(track.t[i:i + 1], h.slack[s, i:i + 1], h.dist[s, i:i + 1],
                                              first_violations(domains[s], r.q[None]), h.cond[s, i:i + 1],
                                              bar_diameter, flags[s],
                                              infeasible=h.infeasible[s, i:i + 1])
                faults[s] += new
                if new:
                    stop[s] = f"stopped on fault: {new[0].kind} at t = {track.t[i]:.4g} s ({new[0].detail})"
                    last[s] = i + 1
            if not commanded:
                stop[s], last[s] = "singular", i + 1
        for s in live:
            if i + 1 >= last[s] or i == n - 1:
                last[s] = min(last[s], i + 1)
                continue
            try:
                plants[s].step()
            except SimulationError as exc:
                faults[s].append(Fault(float(track.t[i]), "divergence", str(exc)))
                stop[s], last[s] = str(exc), i + 1
                continue
            h.qdd[s, i + 1] = plants[s].acceleration()
    results = []
    for s in range(n_cab):
        if on_fault == "record":  # the monitors observed only: run them on the history once
            h.dist[s, :last[s]] = min_cross_bar_distances(h.bars[s, :last[s]])
            faults[s] = detect_faults(track.t[:last[s]], h.slack[s, :last[s]], h.dist[s, :last[s]],
                                      first_violations(domains[s], h.q[s, :last[s]]), h.cond[s, :last[s]],
                                      bar_diameter,
                                      infeasible=h.infeasible[s, :last[s]])[0] + faults[s]
        stop_reason, end = stop[s], (ends[s] if stop[s] is None else None)
        if stop_reason == "singular":
            stop_reason = singular_stop(float(track.t[last[s] - 1]), faults[s])
        results.append(_result(h, s, last[s], track, faults[s], stop_reason or (end and end.detail), end, controller,
                               dt))
    return results


def singular_stop(t: float, faults: list) -> str:
    """Record the fault of an A^a with no inverse at ``t``; returns the run's stop reason."""
    faults.append(Fault(t, "singular_active_set", "A^a has no inverse: the active tensions are undefined"))
    return f"stopped: the active tendon matrix A^a is singular at t = {t:.4g} s"


def _record_row(h: _History, s: int, i: int, r, cmd: TendonCommand, j: int) -> None:
    rest, rates = cmd.rest_lengths[j], cmd.spring_rates[j]
    h.q[s, i], h.qd[s, i] = r.q, r.qd
    h.rest[s, i] = rest
    h.tension[s, i] = tensions_at_rates(r.lengths, rest, rates)
    h.req[s, i], h.u[s, i], h.cond[s, i] = cmd.requested_tensions[j], cmd.control[j], cmd.condition[j]
    h.slack[s, i] = (h.tension[s, i] <= 0.0) | cmd.slack[j]
    infeasible = np.asarray(cmd.infeasible)  # a scalar False from controllers without bounds
    h.infeasible[s, i] = bool(infeasible[j] if infeasible.ndim else infeasible)
    h.bars[s, i] = r.bars


def _result(h: _History, s: int, last: int, track: DesiredTrack, faults: list, stop_reason, end: Fault | None,
            controller, dt: float) -> RunResult:
    if end is not None:
        faults = faults + [end]
    sl = slice(0, int(last))
    q_des, qd_des, qdd_des = (np.array(x) for x in track.of_cabin(s, sl))
    return RunResult(t=np.asarray(track.t[sl], dtype=float), q=h.q[s, sl], qd=h.qd[s, sl], qdd=h.qdd[s, sl],
                     q_des=q_des, qd_des=qd_des, qdd_des=qdd_des, rest_lengths=h.rest[s, sl],
                     tensions=h.tension[s, sl], requested_tensions=h.req[s, sl],
                     slack=h.slack[s, sl], min_bar_distance=h.dist[s, sl], control=h.u[s, sl], faults=faults,
                     stop_reason=stop_reason, active=tuple(getattr(controller, "active", ())), dt=dt)


def guarantee_holds(result: RunResult, params) -> bool:
    """Eq 39 along a run: ‖q̃(t)‖ ≤ (c1‖q̃0‖ + c2‖q̃̇0‖)e^{−γt} + r at every recorded step."""
    err = np.linalg.norm(result.q - result.q_des, axis=1)
    derr0 = float(np.linalg.norm(result.qd[0] - result.qd_des[0]))
    return bool(np.all(err <= params.guarantee(result.t - result.t[0], float(err[0]), derr0)))

