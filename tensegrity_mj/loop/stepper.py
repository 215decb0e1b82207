"""The closed loop one control period at a time: reset, step, then read the state, faults and record.

A :class:`Stepper` flies N cabins (a single run is N = 1), each a
:class:`~tensegrity_mj.plants.base.Plant` with its design domain D, with one
:class:`~tensegrity_mj.control.Controller`. Like ``dm_control``'s ``Environment.step``,
Gymnasium's ``Env.step`` or Drake's ``Simulator.AdvanceTo``, the caller owns the clock::

    stepper = Stepper(plants, controller, domains, bar_diameter=0.1)
    stepper.reset()
    for desired in feed:                 # one DesiredState per control period, causally
        stepper.step(desired)
        if not stepper.live.any():
            break
    stepper.faults(0), stepper.result(0)

One :meth:`~Stepper.step` with the desired state q^d, q̇^d, q̈^d at t_k does, for every
cabin still flying:

1. the desired state outside D ends the cabin's run (the controller's guarantee, eq 39, is only
   claimed inside D) with a ``desired_left_domain`` fault, before anything else;
2. the plant advances from t_{k−1} to t_k with the tendons of the last command, unless it is
   at t_k already (:meth:`~Stepper.advance` did it); a divergence ends the run;
3. **read** the plant at t_k, the controller's **command** from the readings and the desired
   state, **write** all 12 rest lengths and spring rates into the plant, **record** the row k
   (q, q̇, the left-limit q̈ — reached with the tendons of period k − 1 —, the desired state,
   the rest lengths held over [t_k, t_k+1), the tensions at t_k, the controller's T^a, u and
   cond(A^a), slack flags, bar end points);
4. **monitor**: :func:`~.monitors.detect_faults` on the new rows — at once with
   ``on_fault='stop'`` (a fault ends the run), otherwise when the faults, the latest row or the
   result are asked for, or, with a bounded record, before the ring would overwrite a row not
   yet monitored (the same function on the same rows, so the same faults; a live caller asks
   for the faults when it has the time, and the rows are then monitored in one vectorized call).

The advance of step 2 is left to the next step so that a run ends where its last row was
recorded, with the last command written and not flown (what the compiled fast path leaves
too), and so that the desired state of the next period is seen before the plant is flown
into it. Callers who want the plant at t_{k+1} now (a Gymnasium step, a viewer frame) call
:meth:`~Stepper.advance`.

An A^a with no inverse (a non-finite command) ends a cabin's run as ``singular``; the
cabin's plant keeps its tendons. ``keep`` bounds the record to the latest rows per cabin (a
live feed that runs for hours); ``keep=None`` keeps every row, and :meth:`~Stepper.result` is
then the whole run, as :func:`~.closed_loop.run_cabins_reference` returns it (a for-loop over
this class).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ..control import DesiredState, RobustTracker, TendonCommand, TrackingController
from ..errors import ControllerError, SimulationError, TensegrityError
from ..model.tendons import tensions_at_rates
from .monitors import (
    Fault,
    Inspection,
    MonitorFlags,
    desired_outside,
    detect_faults,
    first_violations,
    inspect_state,
    min_cross_bar_distances,
    singular_active_set,
)

ON_FAULT = ("stop", "record")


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


def as_controller(controller, passive_rest_lengths=None, stiffness=None):
    """A :class:`RobustTracker` becomes the paper's :class:`TrackingController`; a Controller stays."""
    if isinstance(controller, RobustTracker):
        if passive_rest_lengths is None or stiffness is None:
            raise ControllerError("a RobustTracker needs passive_rest_lengths and stiffness (k) to fly")
        return TrackingController(controller, passive_rest_lengths, stiffness)
    if not callable(controller):
        raise ControllerError(f"controller must be callable (reading, desired) -> TendonCommand, "
                              f"got {controller!r}")
    return controller


def checked_command(out, t: float) -> TendonCommand:
    """A controller's return value as a TendonCommand; a one-line ControllerError if it is not one."""
    if not isinstance(out, TendonCommand):
        try:
            rest, rates = out
        except (TypeError, ValueError):
            raise ControllerError(f"the controller returned {type(out).__name__} at t = {t:.4g} s: "
                                  "expected a TendonCommand or (rest_lengths, spring_rates)") from None
        out = TendonCommand(np.asarray(rest, dtype=float), np.asarray(rates, dtype=float))
    for name in ("rest_lengths", "spring_rates"):
        v = np.asarray(getattr(out, name), dtype=float)
        if v.shape != (12,) or not (np.isfinite(v).all() and (v > 0).all()):
            raise ControllerError(f"the controller's {name} at t = {t:.4g} s must be 12 positive finite "
                                  f"numbers, got shape {v.shape}")
        setattr(out, name, v)
    return out


def _stacked_commands(controller, readings: list, desired: DesiredState, live: np.ndarray) -> TendonCommand:
    """The tendon commands of the live cabins (rows in ``live`` order); ``desired`` has a row per cabin."""
    q_des, qd_des, qdd_des = (x if len(live) == len(x) else x[live] for x in (desired.q, desired.qd, desired.qdd))
    if isinstance(controller, TrackingController):
        st = lambda name: np.array([getattr(r, name) for r in readings])  # noqa: E731
        return controller.commands(st("q"), st("qd"), st("lengths"), st("jacobian"), q_des, qd_des, qdd_des)
    t = float(desired.t)
    rows = [checked_command(controller(r, DesiredState(t, q_des[j], qd_des[j], qdd_des[j])), t)
            for j, r in enumerate(readings)]

    def stack(name, fill):
        return np.stack([fill if getattr(c, name) is None else getattr(c, name) for c in rows])

    return TendonCommand(stack("rest_lengths", None), stack("spring_rates", None), stack("slack", np.zeros(12, bool)),
                         stack("requested_tensions", np.full(6, np.nan)), stack("control", np.full(6, np.nan)),
                         np.array([float(c.condition) for c in rows]))


#: the recorded columns per row: name → (shape of one row, dtype, fill before it is written)
_COLUMNS = {"t": ((), float, np.nan), "q": ((6,), float, np.nan), "qd": ((6,), float, np.nan),
            "qdd": ((6,), float, np.nan), "q_des": ((6,), float, np.nan), "qd_des": ((6,), float, np.nan),
            "qdd_des": ((6,), float, np.nan), "rest_lengths": ((12,), float, np.nan),
            "tensions": ((12,), float, np.nan), "requested_tensions": ((6,), float, np.nan),
            "control": ((6,), float, np.nan), "condition": ((), float, np.nan), "slack": ((12,), bool, False),
            "min_bar_distance": ((), float, np.nan), "bars": ((6, 2, 3), float, 0.0)}


class Record:
    """The rows of N cabins: every row (``keep=None``; grows as needed) or the latest ``keep`` (a ring).

    ``rows[s]`` counts cabin s's rows since the reset; row r lives in slot r (r mod keep in a ring).
    """

    def __init__(self, n_cabins: int, keep: int | None, capacity: int = 64):
        self.keep = keep
        self.rows = np.zeros(n_cabins, dtype=np.int64)
        self.columns = {name: np.full((n_cabins, keep or max(capacity, 1), *shape), fill, dtype=dtype)
                        for name, (shape, dtype, fill) in _COLUMNS.items()}

    def slot(self, s: int) -> int:
        """The slot of cabin s's next row (the record grows first if it is full)."""
        r = int(self.rows[s])
        if self.keep is not None:
            return r % self.keep
        cap = self.columns["t"].shape[1]
        if r >= cap:
            for name, (_shape, _dtype, fill) in _COLUMNS.items():
                a = self.columns[name]
                self.columns[name] = np.concatenate([a, np.full_like(a, fill)], axis=1)
        return r

    def kept(self, s: int) -> tuple[int, int]:
        """(first row still held, rows recorded) of cabin s."""
        r = int(self.rows[s])
        return (max(0, r - self.keep) if self.keep is not None else 0), r

    def view(self, name: str, s: int, first: int, end: int) -> np.ndarray:
        """Column ``name`` of cabin s, rows first..end−1 in order (a view unless the ring wraps there)."""
        a = self.columns[name][s]
        if self.keep is None:
            return a[first:end]
        start = first % self.keep
        if start + (end - first) <= self.keep:
            return a[start:start + end - first]
        return a[np.arange(first, end) % self.keep]

    def write(self, name: str, s: int, first: int, end: int, values) -> None:
        """Column ``name`` of cabin s, rows first..end−1, set to ``values``."""
        a = self.columns[name][s]
        if self.keep is None:
            a[first:end] = values
        else:
            a[np.arange(first, end) % self.keep] = values


class Stepper:
    """The closed loop of N cabins, stepped by the caller (module docstring).

    Parameters
    ----------
    plants : the N plants (one each; a plant flown twice is refused)
    controller : a :class:`~tensegrity_mj.control.Controller`, or a
        :class:`~tensegrity_mj.control.RobustTracker` with ``passive_rest_lengths`` (12,) and the
        tendons' ``stiffness`` k (12,)
    domains : the N design domains D (:class:`~.monitors.Domain`)
    bar_diameter : m, the distance below which bars touch
    on_fault : ``'record'`` (faults are recorded; a run stops only on divergence, a singular A^a
        or a desired state outside D) or ``'stop'`` (also at the first fault of any kind)
    keep : rows kept per cabin (None: all; a positive number: only the latest ones)
    """

    def __init__(self, plants, controller, domains, *, bar_diameter: float, on_fault: str = "record",
                 keep: int | None = None, passive_rest_lengths=None, stiffness=None):
        if on_fault not in ON_FAULT:
            raise ValueError(f"on_fault must be 'stop' or 'record', got {on_fault!r}")
        if keep is not None and (int(keep) != keep or keep < 1):
            raise ValueError(f"keep must be None or a whole number of rows >= 1, got {keep!r}")
        self.plants, self.domains = list(plants), list(domains)
        if len(self.domains) != len(self.plants) or not self.plants:
            raise TensegrityError(f"{len(self.plants)} plants need as many domains, got {len(self.domains)}")
        if len({id(p) for p in self.plants}) != len(self.plants):
            raise TensegrityError("a plant appears twice among the cabins: each cabin needs its own")
        self.controller = as_controller(controller, passive_rest_lengths, stiffness)
        self.bar_diameter, self.on_fault, self.keep = float(bar_diameter), on_fault, keep
        self.dt = float(self.plants[0].dt)
        self._lower = np.stack([d.lower for d in self.domains])
        self._upper = np.stack([d.upper for d in self.domains])
        self.reset_state(rows=None)

    # -- running ---------------------------------------------------------------------------
    def reset(self, *, equilibrium: bool = False, rows: int | None = None) -> None:
        """Start a new run from the plants' state now (``equilibrium=True``: each plant at rest in its
        own equilibrium first, ``Plant.reset_equilibrium``). ``rows`` sizes the record for a run of
        that many rows (it grows past them)."""
        if equilibrium:
            for p in self.plants:
                p.reset_equilibrium()
        self.reset_state(rows)
        for s, p in enumerate(self.plants):
            self._qdd[s] = p.acceleration()

    def reset_state(self, rows: int | None) -> None:
        n = len(self.plants)
        self.record = Record(n, self.keep, rows or 64)
        self.live = np.ones(n, dtype=bool)  #: cabins still flying
        self._stop: list[str | None] = [None] * n
        self._end: list[Fault | None] = [None] * n  #: the fault that ended the run (after the monitors')
        self._faults: list[list[Fault]] = [[] for _ in range(n)]  #: the monitors' faults so far
        self._flags: list[MonitorFlags | None] = [None] * n
        self._scanned = np.zeros(n, dtype=np.int64)  #: rows the monitors have seen
        self._pending = np.zeros(n, dtype=bool)  #: a command written, its period not yet flown
        self._qdd = np.full((n, 6), np.nan)  #: left-limit q̈ of each cabin's next row
        self._readings: list = [None] * n  #: readings at the plant's state now (None: not read yet)
        self._held: list = [None] * n  #: (rest lengths, spring rates) last written by the loop

    def step(self, desired: DesiredState) -> np.ndarray:
        """One control period at the desired state (t, q^d, q̇^d, q̈^d): each field one row for every
        cabin, or (6,) rows that every cabin shares. Returns :attr:`live` after the step."""
        t = float(desired.t)
        n = len(self.plants)
        des = DesiredState(t, *(np.broadcast_to(np.asarray(x, dtype=float), (n, 6))
                                for x in (desired.q, desired.qd, desired.qdd)))
        outside = ((des.q < self._lower) | (des.q > self._upper)).any(axis=1) & self.live
        for s in np.nonzero(outside)[0]:
            self._finish(s, None, desired_outside(self.domains[s], t, des.q[s]))
        self.advance()
        live = np.nonzero(self.live)[0]
        if not live.size:
            return self.live
        readings = [self.reading(s) for s in live]
        cmd = _stacked_commands(self.controller, readings, des, live)
        for j, s in enumerate(live):
            commanded = np.isfinite(cmd.rest_lengths[j]).all()  # NaN: A^a had no inverse
            if commanded:
                self.plants[s].set_tendons(cmd.rest_lengths[j], cmd.spring_rates[j])
                self._held[s] = (cmd.rest_lengths[j], cmd.spring_rates[j])
            self._record_row(s, readings[j], des, cmd, j)
            if self.on_fault == "stop":
                new = self._scan(s)
                if new:
                    self._finish(s, f"stopped on fault: {new[0].kind} at t = {t:.4g} s ({new[0].detail})")
            elif self.keep is not None and self.record.rows[s] - self._scanned[s] >= self.keep:
                self._scan(s)  # the ring is about to overwrite the oldest row not yet monitored
            if not commanded:  # ends the run, whatever else this row showed
                fault, reason = singular_active_set(t)
                self._finish(s, reason, fault)
            elif self.live[s]:
                self._pending[s] = True
        return self.live

    def advance(self) -> np.ndarray:
        """Fly every live cabin with a command written through its period (to t_{k+1}) now; a divergence
        ends that cabin's run. Returns :attr:`live`."""
        for s in np.nonzero(self._pending & self.live)[0]:
            self._pending[s] = False
            self._readings[s] = None
            try:
                self.plants[s].step()
            except SimulationError as exc:
                self._finish(s, str(exc), Fault(self._last_t(s), "divergence", str(exc)))
                continue
            self._qdd[s] = self.plants[s].acceleration()
        return self.live

    # -- reading ---------------------------------------------------------------------------
    def reading(self, s: int = 0):
        """Cabin s's plant readings at its state now (read once per state)."""
        if self._readings[s] is None:
            self._readings[s] = self.plants[s].read()
        return self._readings[s]

    def faults(self, s: int = 0) -> list[Fault]:
        """Cabin s's faults so far: the monitors' on every row recorded, then the one that ended the run."""
        self._scan(s)
        return self._faults[s] + ([self._end[s]] if self._end[s] is not None else [])

    def stop_reason(self, s: int = 0) -> str | None:
        """Why cabin s's run ended (None while it flies, or when it was not stopped)."""
        return self._stop[s]

    def inspect(self, s: int = 0) -> Inspection:
        """What the monitors see in cabin s's state now with the tendons in force (not recorded): after
        :meth:`advance`, the state at t_{k+1} under the command of period k (:func:`~.monitors.inspect_state`)."""
        t = self._last_t(s) + (self.dt if not self._pending[s] and self.record.rows[s] else 0.0)
        return inspect_state(t, self.reading(s), self._held[s], self.domains[s], self.bar_diameter)

    def latest(self, s: int = 0) -> dict | None:
        """Cabin s's last recorded row (a dict of the result's columns, copies), None before the first."""
        first, end = self.record.kept(s)
        if end == first:
            return None
        self._scan(s)
        return {name: np.copy(self.record.view(name, s, end - 1, end)[0]) for name in _COLUMNS}

    def result(self, s: int = 0) -> RunResult:
        """Cabin s's run as a :class:`RunResult`: the rows kept (all of them with ``keep=None``)."""
        faults = self.faults(s)
        first, end = self.record.kept(s)
        col = {name: self.record.view(name, s, first, end) for name in _COLUMNS}
        return RunResult(t=col["t"], q=col["q"], qd=col["qd"], qdd=col["qdd"], q_des=col["q_des"],
                         qd_des=col["qd_des"], qdd_des=col["qdd_des"], rest_lengths=col["rest_lengths"],
                         tensions=col["tensions"], requested_tensions=col["requested_tensions"],
                         slack=col["slack"], min_bar_distance=col["min_bar_distance"], control=col["control"],
                         faults=faults, stop_reason=self._stop[s],
                         active=tuple(getattr(self.controller, "active", ())), dt=self.dt)

    def results(self) -> list[RunResult]:
        return [self.result(s) for s in range(len(self.plants))]

    # -- inside ----------------------------------------------------------------------------
    def _record_row(self, s: int, r, des: DesiredState, cmd: TendonCommand, j: int) -> None:
        c, i = self.record.columns, self.record.slot(s)
        rest, rates = cmd.rest_lengths[j], cmd.spring_rates[j]
        c["t"][s, i] = des.t
        c["q"][s, i], c["qd"][s, i], c["qdd"][s, i] = r.q, r.qd, self._qdd[s]
        c["q_des"][s, i], c["qd_des"][s, i], c["qdd_des"][s, i] = des.q[s], des.qd[s], des.qdd[s]
        c["rest_lengths"][s, i] = rest
        tension = c["tensions"][s, i] = tensions_at_rates(r.lengths, rest, rates)
        c["requested_tensions"][s, i], c["control"][s, i] = cmd.requested_tensions[j], cmd.control[j]
        c["condition"][s, i] = cmd.condition[j]
        c["slack"][s, i] = (tension <= 0.0) | cmd.slack[j]
        c["bars"][s, i] = r.bars
        self.record.rows[s] += 1

    def _scan(self, s: int) -> list[Fault]:
        """The monitors on cabin s's rows not yet seen (one call for all of them); returns the new faults."""
        first, end = int(self._scanned[s]), int(self.record.rows[s])
        if end == first:
            return []
        view = lambda name: self.record.view(name, s, first, end)  # noqa: E731
        dist = min_cross_bar_distances(view("bars"))
        self.record.write("min_bar_distance", s, first, end, dist)
        new, self._flags[s] = detect_faults(view("t"), view("slack"), dist, first_violations(self.domains[s], view("q")),
                                            view("condition"), self.bar_diameter, self._flags[s])
        self._faults[s] += new
        self._scanned[s] = end
        return new

    def _finish(self, s: int, reason: str | None, end: Fault | None = None) -> None:
        """End cabin s's run: no more rows, no more steps."""
        self.live[s], self._pending[s] = False, False
        self._stop[s] = reason if reason is not None else (end.detail if end is not None else None)
        self._end[s] = end

    def _last_t(self, s: int) -> float:
        first, end = self.record.kept(s)
        return float(self.record.view("t", s, end - 1, end)[0]) if end > first else 0.0
