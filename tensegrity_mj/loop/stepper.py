"""The closed loop one control period at a time: reset, step, then read state, faults and record.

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

from ..all_tendon_control import AllTendonController
from ..control import (
    DesiredState,
    RobustTracker,
    TendonCommand,
    TrackingController,
    command_problem,
    controller_name,
)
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
        return {
            f.name: getattr(self, f.name)
            for f in dataclasses.fields(self)
            if isinstance(getattr(self, f.name), np.ndarray)
        }


def as_controller(controller, passive_rest_lengths=None, stiffness=None):
    """A :class:`RobustTracker` becomes the paper's :class:`TrackingController`; others stay."""
    if isinstance(controller, RobustTracker):
        if passive_rest_lengths is None or stiffness is None:
            raise ControllerError(
                "a RobustTracker needs passive_rest_lengths and stiffness (k) to fly"
            )
        return TrackingController(controller, passive_rest_lengths, stiffness)
    if not callable(controller):
        raise ControllerError(
            f"controller must be callable (reading, desired) -> TendonCommand, got {controller!r}"
        )
    return controller


def checked_command(out, where: str) -> TendonCommand:
    """A controller's return value as a TendonCommand; a one-line ControllerError saying what is
    wrong with it otherwise (``where`` names the controller and the instant)."""
    if not isinstance(out, TendonCommand):
        try:
            rest, rates = out
        except (TypeError, ValueError):
            raise ControllerError(
                f"the controller {where} returned {type(out).__name__}: "
                "expected a TendonCommand or (rest_lengths, spring_rates)"
            ) from None
        out = TendonCommand(np.asarray(rest, dtype=float), np.asarray(rates, dtype=float))
    for name in ("rest_lengths", "spring_rates"):
        try:
            v = np.asarray(getattr(out, name), dtype=float)
        except (TypeError, ValueError):
            v = np.full(0, np.nan)
        wrong = command_problem(v)
        if wrong:
            raise ControllerError(
                f"the controller {where} returned {name} that are not 12 positive "
                f"finite numbers: {wrong}"
            )
        setattr(out, name, v)
    return out


def _user_command(controller, reading, desired: DesiredState, step: int) -> TendonCommand:
    """A user controller's command at row ``step``; what it raises becomes one line naming it,
    the step and the exception (the traceback stays on the chain: the CLI prints it
    with --debug)."""
    name, where = controller_name(controller), f"at step {step} (t = {desired.t:.4g} s)"
    try:
        out = controller(reading, desired)
    except Exception as exc:  # the user's code
        raise ControllerError(
            f"the controller {name} raised {type(exc).__name__} {where}: "
            f"{' '.join(str(exc).split()) or '(no message)'}"
        ) from exc
    return checked_command(out, f"{name} {where}")


def _stacked_commands(controller, readings: list, t: float, q, qd, qdd, live: list, steps):
    """The live cabins' TendonCommand (rows in ``live`` order); desired q, q̇, q̈: a row per cabin."""
    if len(live) != len(q):
        q, qd, qdd = q[live], qd[live], qdd[live]
    if isinstance(controller, (TrackingController, AllTendonController)):
        st = lambda name: np.array([getattr(r, name) for r in readings])  # noqa: E731
        return controller.commands(st("q"), st("qd"), st("lengths"), st("jacobian"), q, qd, qdd)
    rows = [
        _user_command(controller, r, DesiredState(t, q[j], qd[j], qdd[j]), int(steps[s]))
        for j, (r, s) in enumerate(zip(readings, live, strict=True))
    ]

    def stack(name, fill):
        return np.stack([fill if getattr(c, name) is None else getattr(c, name) for c in rows])

    return TendonCommand(
        stack("rest_lengths", None),
        stack("spring_rates", None),
        stack("slack", np.zeros(12, bool)),
        stack("requested_tensions", np.full(requested_width(controller), np.nan)),
        stack("control", np.full(6, np.nan)),
        np.array([float(c.condition) for c in rows]),
        np.array([bool(np.any(c.infeasible)) for c in rows]),
    )


def requested_width(controller) -> int:
    """``requested_tensions``' columns: one per active tendon (six if the controller names none)."""
    return len(getattr(controller, "active", ())) or 6


#: the recorded columns per row: name → (shape of one row, dtype, fill before it is written)
_COLUMNS = {
    "t": ((), float, np.nan),
    "q": ((6,), float, np.nan),
    "qd": ((6,), float, np.nan),
    "qdd": ((6,), float, np.nan),
    "q_des": ((6,), float, np.nan),
    "qd_des": ((6,), float, np.nan),
    "qdd_des": ((6,), float, np.nan),
    "rest_lengths": ((12,), float, np.nan),
    "tensions": ((12,), float, np.nan),
    "requested_tensions": ((6,), float, np.nan),
    "control": ((6,), float, np.nan),
    "condition": ((), float, np.nan),
    "slack": ((12,), bool, False),
    "infeasible": ((), bool, False),
    "min_bar_distance": ((), float, np.nan),
    "bars": ((6, 2, 3), float, 0.0),
}


class Record:
    """The rows of N cabins: all (``keep=None``, growing as needed) or the latest ``keep`` (a ring).

    ``rows[s]`` counts cabin s's rows since the reset; row r lives in slot r (r mod keep in a ring).
    """

    def __init__(self, n_cabins: int, keep: int | None, capacity: int = 64, requested: int = 6):
        self.keep = keep
        self.rows = np.zeros(n_cabins, dtype=np.int64)
        #: the columns' shapes: the requested tensions have one column per active tendon
        self.shapes = dict(_COLUMNS, requested_tensions=((requested,), float, np.nan))
        self.columns = {
            name: np.full((n_cabins, keep or max(capacity, 1), *shape), fill, dtype=dtype)
            for name, (shape, dtype, fill) in self.shapes.items()
        }

    def slot(self, s: int) -> int:
        """The slot of cabin s's next row (the record grows first if it is full)."""
        r = int(self.rows[s])
        if self.keep is not None:
            return r % self.keep
        cap = self.columns["t"].shape[1]
        if r >= cap:
            for name, (_shape, _dtype, fill) in self.shapes.items():
                a = self.columns[name]
                self.columns[name] = np.concatenate([a, np.full_like(a, fill)], axis=1)
        return r

    def kept(self, s: int) -> tuple[int, int]:
        """(first row still held, rows recorded) of cabin s."""
        r = int(self.rows[s])
        return (max(0, r - self.keep) if self.keep is not None else 0), r

    def view(self, name: str, s: int, first: int, end: int) -> np.ndarray:
        """Column ``name`` of cabin s, rows first..end−1 in order (a view unless the ring wraps)."""
        a = self.columns[name][s]
        if self.keep is None:
            return a[first:end]
        start = first % self.keep
        if start + (end - first) <= self.keep:
            return a[start : start + end - first]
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

    def __init__(
        self,
        plants,
        controller,
        domains,
        *,
        bar_diameter: float,
        on_fault: str = "record",
        keep: int | None = None,
        passive_rest_lengths=None,
        stiffness=None,
    ):
        if on_fault not in ON_FAULT:
            raise TensegrityError(f"on_fault must be 'stop' or 'record', got {on_fault!r}")
        if keep is not None and (isinstance(keep, bool) or not isinstance(keep, int) or keep < 1):
            raise TensegrityError(f"keep must be None or a whole number of rows >= 1, got {keep!r}")
        self.plants, self.domains = list(plants), list(domains)
        if len(self.domains) != len(self.plants) or not self.plants:
            raise TensegrityError(
                f"{len(self.plants)} plants need as many domains, got {len(self.domains)}"
            )
        if len({id(p) for p in self.plants}) != len(self.plants):
            raise TensegrityError("a plant appears twice among the cabins: each needs its own")
        self.controller = as_controller(controller, passive_rest_lengths, stiffness)
        self.bar_diameter, self.on_fault, self.keep = float(bar_diameter), on_fault, keep
        self.dt = float(self.plants[0].dt)
        self._lower = np.stack([d.lower for d in self.domains])
        self._upper = np.stack([d.upper for d in self.domains])
        #: the monitors see each row as it comes to stop at a fault; else when asked, or before a
        #: bounded record (a ring) would overwrite a row they have not seen
        self._scan_each_row = on_fault == "stop"
        self._reset_state(rows=None)

    # -- running ---------------------------------------------------------------------------
    def reset(self, *, equilibrium: bool = False, rows: int | None = None) -> None:
        """Start a new run from the plants' state now (``equilibrium=True``: each plant at rest in
        its own equilibrium first, ``Plant.reset_equilibrium``). ``rows`` sizes the record for a
        run of that many rows (it grows past them)."""
        if equilibrium:
            for p in self.plants:
                p.reset_equilibrium()
        self._reset_state(rows)
        for s, p in enumerate(self.plants):
            self._qdd[s] = p.acceleration()

    def _reset_state(self, rows: int | None) -> None:
        n = len(self.plants)
        self.record = Record(n, self.keep, rows or 64, requested_width(self.controller))
        self.live = np.ones(n, dtype=bool)  #: cabins still flying
        self.n_live = n  #: how many
        self._stop: list[str | None] = [None] * n
        #: the fault that ended each run (reported after the monitors')
        self._end: list[Fault | None] = [None] * n
        self._faults: list[list[Fault]] = [[] for _ in range(n)]  #: the monitors' faults so far
        self._flags: list[MonitorFlags | None] = [None] * n
        self._scanned = np.zeros(n, dtype=np.int64)  #: rows the monitors have seen
        self._pending = [False] * n  #: a command written, its period not yet flown
        self._qdd = np.full((n, 6), np.nan)  #: left-limit q̈ of each cabin's next row
        self._readings: list = [None] * n  #: readings at the plant's state now (None: not read yet)
        self._held: list = [None] * n  #: (rest lengths, spring rates) last written by the loop

    def step(self, desired: DesiredState, *, inside: bool = False) -> np.ndarray:
        """One control period at the desired state (t, q^d, q̇^d, q̈^d): each field one row for every
        cabin, or (6,) rows that every cabin shares. Returns :attr:`live` after the step.

        ``inside=True`` says the caller has checked these desired states against D already (a
        known track, checked whole, :func:`~.reference.steps_to_fly`) and ends each cabin's run
        where its motion leaves D itself (:meth:`end`)."""
        t = float(desired.t)
        q, qd, qdd = (self._rows(x) for x in (desired.q, desired.qd, desired.qdd))
        if not inside and ((q < self._lower) | (q > self._upper)).any():
            for s in range(len(self.plants)):
                end = desired_outside(self.domains[s], t, q[s]) if self.live[s] else None
                if end is not None:
                    self._finish(s, None, end)
        self.advance()
        live = [s for s in range(len(self.plants)) if self.live[s]]
        if not live:
            return self.live
        readings = [self.reading(s) for s in live]
        cmd = _stacked_commands(self.controller, readings, t, q, qd, qdd, live, self.record.rows)
        for j, s in enumerate(live):
            commanded = np.isfinite(cmd.rest_lengths[j]).all()  # NaN: A^a had no inverse
            if commanded:
                self.plants[s].set_tendons(cmd.rest_lengths[j], cmd.spring_rates[j])
                self._held[s] = (cmd.rest_lengths[j], cmd.spring_rates[j])
            self._record_row(s, readings[j], t, q[s], qd[s], qdd[s], cmd, j)
            if self._scan_each_row:
                new = self._scan(s)
                if new:
                    first = new[0]
                    reason = f"stopped on fault: {first.kind} at t = {t:.4g} s ({first.detail})"
                    self._finish(s, reason)
            elif self.keep is not None and self.record.rows[s] - self._scanned[s] >= self.keep:
                self._scan(s)  # the ring is about to overwrite the oldest row not yet monitored
            if not commanded:  # ends the run, whatever else this row showed
                fault, reason = singular_active_set(t)
                self._finish(s, reason, fault)
            elif self.live[s]:
                self._pending[s] = True
        return self.live

    def advance(self) -> np.ndarray:
        """Fly every live cabin with a command written through its period (to t_{k+1}) now; a
        divergence ends that cabin's run. Returns :attr:`live`."""
        for s, plant in enumerate(self.plants):
            if not self._pending[s]:
                continue
            self._pending[s] = False
            self._readings[s] = None
            try:
                plant.step()
            except SimulationError as exc:
                self._finish(s, str(exc), Fault(self._last_t(s), "divergence", str(exc)))
                continue
            self._qdd[s] = plant.acceleration()
        return self.live

    def end(self, s: int, fault: Fault) -> None:
        """End cabin s's run now, before its next row, with ``fault`` as the reason (its desired
        motion leaving D; a stop asked for from outside the loop)."""
        self._finish(s, None, fault)

    def _rows(self, x) -> np.ndarray:
        """A desired field as one row per cabin (a view when every cabin shares one row)."""
        if type(x) is not np.ndarray or x.dtype != float:
            x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            return x[None] if len(self.plants) == 1 else np.broadcast_to(x, (len(self.plants), 6))
        return x

    # -- reading ---------------------------------------------------------------------------
    def reading(self, s: int = 0):
        """Cabin s's plant readings at its state now (read once per state)."""
        if self._readings[s] is None:
            self._readings[s] = self.plants[s].read()
        return self._readings[s]

    def faults(self, s: int = 0) -> list[Fault]:
        """Cabin s's faults so far: the monitors' on every row, then the one that ended the run."""
        self._scan(s)
        end = self._end[s]
        return self._faults[s] + ([end] if end is not None else [])

    def stop_reason(self, s: int = 0) -> str | None:
        """Why cabin s's run ended (None while it flies, or when it was not stopped)."""
        return self._stop[s]

    def inspect(self, s: int = 0) -> Inspection:
        """What the monitors see in cabin s's state now with the tendons in force (not recorded):
        after :meth:`advance`, the state at t_{k+1} under the command of period k
        (:func:`~.monitors.inspect_state`)."""
        t = self._last_t(s) + (self.dt if not self._pending[s] and self.record.rows[s] else 0.0)
        return inspect_state(t, self.reading(s), self._held[s], self.domains[s], self.bar_diameter)

    def latest(self, s: int = 0) -> dict | None:
        """Cabin s's last recorded row (a dict of copies of its columns), None before the first."""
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
        return RunResult(
            t=col["t"],
            q=col["q"],
            qd=col["qd"],
            qdd=col["qdd"],
            q_des=col["q_des"],
            qd_des=col["qd_des"],
            qdd_des=col["qdd_des"],
            rest_lengths=col["rest_lengths"],
            tensions=col["tensions"],
            requested_tensions=col["requested_tensions"],
            slack=col["slack"],
            min_bar_distance=col["min_bar_distance"],
            control=col["control"],
            faults=faults,
            stop_reason=self._stop[s],
            active=tuple(getattr(self.controller, "active", ())),
            dt=self.dt,
        )

    def results(self) -> list[RunResult]:
        return [self.result(s) for s in range(len(self.plants))]

    # -- inside ----------------------------------------------------------------------------
    def _record_row(
        self, s: int, r, t: float, q_des, qd_des, qdd_des, cmd: TendonCommand, j: int
    ) -> None:
        c, i = self.record.columns, self.record.slot(s)
        rest, rates = cmd.rest_lengths[j], cmd.spring_rates[j]
        # a stacked command has every field (_stacked_commands fills what a controller left out)
        assert (
            cmd.slack is not None and cmd.requested_tensions is not None and cmd.control is not None
        )
        condition = np.asarray(cmd.condition)
        c["t"][s, i] = t
        c["q"][s, i], c["qd"][s, i], c["qdd"][s, i] = r.q, r.qd, self._qdd[s]
        c["q_des"][s, i], c["qd_des"][s, i], c["qdd_des"][s, i] = q_des, qd_des, qdd_des
        c["rest_lengths"][s, i] = rest
        tension = c["tensions"][s, i] = tensions_at_rates(r.lengths, rest, rates)
        c["requested_tensions"][s, i] = cmd.requested_tensions[j]
        c["control"][s, i] = cmd.control[j]
        c["condition"][s, i] = condition[j]
        c["slack"][s, i] = (tension <= 0.0) | cmd.slack[j]
        infeasible = np.asarray(cmd.infeasible)  # a scalar False from controllers without bounds
        c["infeasible"][s, i] = bool(infeasible[j] if infeasible.ndim else infeasible)
        c["bars"][s, i] = r.bars
        self.record.rows[s] += 1

    def _scan(self, s: int) -> list[Fault]:
        """The monitors on cabin s's rows not yet seen, in one call; returns the new faults."""
        first, end = int(self._scanned[s]), int(self.record.rows[s])
        if end == first:
            return []
        view = lambda name: self.record.view(name, s, first, end)  # noqa: E731
        dist = min_cross_bar_distances(view("bars"))
        self.record.write("min_bar_distance", s, first, end, dist)
        new, self._flags[s] = detect_faults(
            view("t"),
            view("slack"),
            dist,
            first_violations(self.domains[s], view("q")),
            view("condition"),
            self.bar_diameter,
            self._flags[s],
            infeasible=view("infeasible"),
        )
        self._faults[s] += new
        self._scanned[s] = end
        return new

    def _finish(self, s: int, reason: str | None, end: Fault | None = None) -> None:
        """End cabin s's run: no more rows, no more steps (a second call only rewords why)."""
        self.n_live -= bool(self.live[s])
        self.live[s], self._pending[s] = False, False
        self._stop[s] = reason if reason is not None else (end.detail if end is not None else None)
        self._end[s] = end

    def _last_t(self, s: int) -> float:
        first, end = self.record.kept(s)
        return float(self.record.view("t", s, end - 1, end)[0]) if end > first else 0.0
