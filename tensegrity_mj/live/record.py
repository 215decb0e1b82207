"""A served session's record in bounded memory: the latest rows of the run, totals over all of it.

A motion base may serve for hours at 1 kHz; keeping every row (≈ 1.1 kB with the bar end points
the monitors need) would grow by ~4 GB an hour. The record is therefore a **window**: the latest
``window_rows`` control steps at the full rate, in rings preallocated (and filled) when the session
starts, so the memory is taken once, up front, and does not grow with the duration:

* the closed loop's rows: the :class:`~tensegrity_mj.loop.stepper.Stepper`'s own ring
  (``keep=window_rows``);
* what the server adds to each row (:data:`STEP_COLUMNS`: the stimulus the cueing was given, the
  fade weight, the gap flag, the held packet's age, the command datagram's sequence number, send
  time and rest-length rates, the command's delay after its due time);
* on the aircraft's sample grid (every ``sample_every`` steps, as ``fly``): the aircraft's and
  the simulator's stimulus at the pilot's head and what the pilot perceives of each.

Over the whole session, whatever the window: the faults (the stepper's monitors see every row),
the least tension and bar distance, the workspace use, the duration flown. The perceived signals
are computed as the session goes, chunk by chunk, with the vestibular states carried across
chunks from the first sample's steady state: the same recursion ``fly``'s
:func:`~tensegrity_mj.flight.fidelity.perceived_metrics` runs over a whole flight, so the window's
perceived signals are exactly those of the whole session (no start-up transient where the window
begins), and the metrics (:func:`~tensegrity_mj.flight.fidelity.channel_metrics`, ``fly``'s) are
over the window: the whole session when it fits.
"""

from __future__ import annotations

import math

import numpy as np

from ..flight import fidelity as fd
from ..flight.vestibular import CHANNELS, VestibularModel

#: per control step: name -> (shape of a row, dtype, fill)
STEP_COLUMNS = {
    "stimulus": (
        (6,),
        float,
        np.nan,
    ),  #: (f, ω) given to the cueing (after the gap fade), pilot frame
    "stimulus_weight": ((), float, np.nan),  #: fade weight: 1 streaming, 0 neutral
    "in_gap": ((), bool, False),  #: the stream was in a gap
    "packet_age": ((), float, np.nan),  #: s since the held packet arrived (NaN before the first)
    "rest_length_rates": ((12,), float, np.nan),  #: m/s, (l_r(t_k) − l_r(t_{k−1}))/dt
    "command_sequence": ((), np.int64, -1),  #: the datagram's sequence number (−1: none sent)
    "command_send_time": ((), float, np.nan),  #: its send time, s since the UNIX epoch
    "command_delay": ((), float, np.nan),  #: s from the step's due time to its command going out
}
USE_NAMES = ("psi", "phi", "theta", "X", "Y", "Z")  #: fidelity.workspace_use's coordinates
#: per aircraft sample (every ``sample_every`` steps)
SAMPLE_COLUMNS = {
    "sample_t": ((), float, np.nan),
    "aircraft_stimulus": ((6,), float, np.nan),
    "simulator_stimulus": ((6,), float, np.nan),
    "aircraft_perceived": ((6,), float, np.nan),
    "simulator_perceived": ((6,), float, np.nan),
}


class Ring:
    """Named columns of the latest ``capacity`` rows, preallocated and filled (row r in slot
    r mod capacity)."""

    def __init__(self, capacity: int, columns: dict):
        self.capacity = int(capacity)
        self.columns = {
            name: np.full((self.capacity, *shape), fill, dtype=dtype)
            for name, (shape, dtype, fill) in columns.items()
        }
        self.rows = 0  #: rows written since the start

    def put(self, r: int, values: dict) -> None:
        """Row r (the next one, or one already held) of each column in ``values``."""
        i = r % self.capacity
        for name, v in values.items():
            self.columns[name][i] = v
        self.rows = max(self.rows, r + 1)

    def kept(self) -> tuple[int, int]:
        """(first row held, rows written)."""
        return max(0, self.rows - self.capacity), self.rows

    def view(self, name: str, first: int, end: int) -> np.ndarray:
        """Rows first..end−1 of column ``name``, oldest first (a copy where the ring wraps)."""
        a = self.columns[name]
        start = first % self.capacity
        if start + (end - first) <= self.capacity:
            return a[start : start + end - first]
        return a[np.arange(first, end) % self.capacity]

    def ordered(self, name: str) -> np.ndarray:
        return np.array(self.view(name, *self.kept()))


class SessionRecord:
    """The window of a session and its totals (module docstring).

    ``stepper``: the session's :class:`~tensegrity_mj.loop.stepper.Stepper` (one cabin) with
    ``keep=window_rows``; ``workspace``: the cueing's (q_g, D, the head, g).
    """

    def __init__(
        self,
        stepper,
        workspace,
        *,
        window_rows: int,
        sample_every: int,
        model: VestibularModel | None = None,
    ):
        self.stepper, self.workspace = stepper, workspace
        self.window_rows, self.sample_every = int(window_rows), int(sample_every)
        self.dt = stepper.dt
        self.h = self.sample_every * self.dt
        self.steps = Ring(self.window_rows, STEP_COLUMNS)
        self.samples = Ring(math.ceil(self.window_rows / self.sample_every) + 1, SAMPLE_COLUMNS)
        self.model = model or VestibularModel()
        self._vest = self.model.discrete(self.h)
        self._x_air = self._x_sim = None  #: vestibular states before the next sample
        self.flushed = 0  #: stepper rows taken into the totals and samples
        self.min_tension = self.min_bar_distance = math.inf
        self.use_max = np.zeros(6)
        self.t_first = self.t_last = None

    def rows(self) -> int:
        """Rows the stepper has recorded since the start."""
        return int(self.stepper.record.rows[0])

    def put_step(self, k: int, values: dict) -> None:
        """The server's columns of row k (:data:`STEP_COLUMNS`)."""
        self.steps.put(k, values)

    def flush(self) -> None:
        """Monitor the rows recorded since the last flush; take them into the totals and samples."""
        self.stepper.faults(0)  # runs the monitors on the new rows (it writes their bar distances)
        first, end = self.flushed, self.rows()
        if end == first:
            return
        rec = self.stepper.record

        def view(name):
            return rec.view(name, 0, first, end)

        t = view("t")
        self.t_first = float(t[0]) if self.t_first is None else self.t_first
        self.t_last = float(t[-1])
        tension, dist = view("tensions"), view("min_bar_distance")
        if np.isfinite(tension).any():
            self.min_tension = min(self.min_tension, float(np.nanmin(tension)))
        if np.isfinite(dist).any():
            self.min_bar_distance = min(self.min_bar_distance, float(np.nanmin(dist)))
        q = view("q")
        use, _ = fd.workspace_use(q, self.workspace.q_g, self.workspace.lower, self.workspace.upper)
        self.use_max = np.maximum(self.use_max, [use[n] for n in USE_NAMES])
        rows = np.arange(first + (-first) % self.sample_every, end, self.sample_every)
        if rows.size:
            self._sample(rows, rows - first, view)
        self.flushed = end

    def _sample(self, rows: np.ndarray, at: np.ndarray, view) -> None:
        """The aircraft samples among the new rows: stimuli at the head, what the pilot feels."""
        ws = self.workspace
        f, w = fd.head_motion(view("q")[at], view("qd")[at], view("qdd")[at], ws.head, ws.gravity)
        sim = np.hstack([f, w])
        air = np.array(
            self.steps.view("stimulus", int(rows[0]), int(rows[-1]) + 1)[:: self.sample_every]
        )
        if (
            self._x_air is None
        ):  # the session's first sample: both at the trim's steady state, as fly
            self._x_air = self._x_sim = self._vest.steady_state(air[0])
        air_p, self._x_air = self._simulate(air, self._x_air)
        sim_p, self._x_sim = self._simulate(sim, self._x_sim)
        t = view("t")[at]
        for j, r in enumerate(rows):
            self.samples.put(
                int(r) // self.sample_every,
                {
                    "sample_t": t[j],
                    "aircraft_stimulus": air[j],
                    "simulator_stimulus": sim[j],
                    "aircraft_perceived": air_p[j],
                    "simulator_perceived": sim_p[j],
                },
            )

    def _simulate(self, u, x0):
        """The vestibular model over one chunk from state x0: (perceived, the state after it)."""
        y, states = self._vest.simulate(u, x0=x0)
        return y, self._vest.a @ states[-1] + self._vest.b @ u[-1]

    # -- the end -----------------------------------------------------------------------------
    def window_samples(self) -> dict:
        """The samples (:data:`SAMPLE_COLUMNS`) among the window's rows, oldest first."""
        first, _ = self.stepper.record.kept(0)
        columns = {name: self.samples.ordered(name) for name in SAMPLE_COLUMNS}
        keep = columns["sample_t"] >= first * self.dt - 0.5 * self.dt
        return {name: x[keep] for name, x in columns.items()}

    def perceived(self) -> dict:
        """``fly``'s perceived metrics per channel over the window's samples."""
        samples = self.window_samples()
        air, sim = samples["aircraft_perceived"], samples["simulator_perceived"]
        if not len(air):
            return {}
        thr = self.model.thresholds
        return {
            name: fd.channel_metrics(sim[:, i], air[:, i], self.h, thr[i])
            for i, name in enumerate(CHANNELS)
        }

    def arrays(self) -> dict:
        """The window's arrays for the run file (the closed loop's, the server's, the samples')."""
        self.flush()
        result = self.stepper.result(0)
        first, end = self.stepper.record.kept(0)
        out = dict(result.arrays())
        out.update({name: np.array(self.steps.view(name, first, end)) for name in STEP_COLUMNS})
        out.update(self.window_samples())
        ws = self.workspace
        out["workspace_use_t"] = fd.workspace_use(result.q, ws.q_g, ws.lower, ws.upper)[1]
        return out

    def totals(self) -> dict:
        """Over the whole session: duration flown, least tension and bar distance, workspace use."""
        self.flush()
        use = {n: float(u) for n, u in zip(USE_NAMES, self.use_max, strict=False)}
        use["max"] = max(use.values())
        kept_first, kept_end = self.stepper.record.kept(0)
        return {
            "duration_flown": 0.0 if self.t_first is None else self.t_last - self.t_first,
            "min_tension": None if math.isinf(self.min_tension) else self.min_tension,
            "min_bar_distance": None
            if math.isinf(self.min_bar_distance)
            else self.min_bar_distance,
            "workspace_use": use,
            "steps": kept_end,
            "rows_recorded": kept_end - kept_first,
            "record_window_s": self.window_rows * self.dt,
            "samples_recorded": len(self.window_samples()["sample_t"]),
            "sample_period": self.h,
        }
