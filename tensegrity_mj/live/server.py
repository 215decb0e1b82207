"""The motion base as a live device: a simulator streams FGNetFDM, the cabin is cued and flown.

:func:`serve` (``tensegrity-mj serve``) binds the FGNetFDM receiver, sets the platform up as
``fly`` does (the plant at rest in its equilibrium, the paper's controller designed on it, the
domain D, the cueing's workspace), prints ``listening on udp://HOST:PORT`` and then runs one
control step per plant step dt, paced to the wall clock:

1. wait until the step is due (t0 + k·dt on the monotonic clock);
2. drain the receiver (every pending datagram, validated and counted) into the stimulus hold
   (zero-order hold of the latest accepted packet, :mod:`.stimulus`);
3. the stimulus the cueing gets: the held one, faded to the neutral (0, 0, g, 0, 0, 0) while the
   stream is in a gap (no valid packet for 0.5 s), back when it returns (:class:`GapFade`: half a
   cosine over :data:`FADE_S`, so the cueing's input has no step); the washout then brings the
   cabin back to neutral smoothly;
4. the cueing's desired state at t_k (:mod:`.cueing_feed`: classical washout, or the MPC
   re-planned in a worker process);
5. :meth:`Stepper.step <tensegrity_mj.loop.stepper.Stepper.step>`: the plant flown to t_k, read,
   the controller's command written into it, recorded and monitored;
6. the command out (``--command-out``: one datagram per step, :mod:`.command_stream`), and the
   latency of every packet this command is the first to use (arrival → command sent);
7. a command sent after its step's period ended is a late step; in spare time the record is
   brought up to date and the viewer drawn.

The loop stops on SIGINT or SIGTERM (the step under way is finished), at ``duration`` s of plant
time, or when the closed loop ends the run (divergence, a singular active set, the desired
motion outside D). Then the run and its summary are written atomically. A step that falls more
than :data:`RESYNC_S` behind the wall clock (the process was starved) re-bases the clock: the
steps in between are late, and the plant's time then trails the wall clock.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import signal
import threading
import time

import numpy as np

from ..errors import TensegrityError
from .latency import LatencyHistogram

PROTOCOLS = ("flightgear",)
CUEINGS = ("classical", "mpc")
BACKENDS = ("mujoco", "analytic")
GAP_TIMEOUT_S = 0.5  #: no valid packet for this long is a stream gap
FADE_S = 1.0  #: the stimulus fades to neutral (and back) over this long
RESYNC_S = 0.25  #: behind the wall clock by more than this: the clock is re-based
DEFAULT_WINDOW_S = 60.0  #: the run file holds the latest this many seconds at the full rate
FLUSH_MIN, FLUSH_MAX = (
    64,
    512,
)  #: steps pending before the record is brought up to date (in spare time / at once)
FLUSH_SLACK_S = 4e-4  #: spare time before the next step needed for a flush


@dataclasses.dataclass(frozen=True)
class ServeOptions:
    """What ``serve`` is asked (the CLI's options)."""

    listen: str = "127.0.0.1:5500"
    protocol: str = "flightgear"
    cueing: str = "classical"
    active: str | tuple | None = None
    backend: str = "mujoco"
    duration: float | None = None
    command_out: str | None = None
    view: bool = False
    record_seconds: float = DEFAULT_WINDOW_S

    def checked(self) -> ServeOptions:
        """The options validated (else a one-line :class:`TensegrityError`), ``active`` a tuple."""
        from ..studies.experiments import parse_active

        if self.protocol not in PROTOCOLS:
            raise TensegrityError(
                f"unknown protocol {self.protocol!r}: choose {', '.join(PROTOCOLS)}"
            )
        if self.cueing not in CUEINGS:
            raise TensegrityError(
                f"a live stream is cued with {' or '.join(CUEINGS)}, got {self.cueing!r}"
            )
        if self.backend not in BACKENDS:
            raise TensegrityError(f"serve flies on {' or '.join(BACKENDS)}, got {self.backend!r}")
        for name, value, least in (
            ("--duration", self.duration, 0.0),
            ("--record-seconds", self.record_seconds, 1.0),
        ):
            if value is not None and not (
                isinstance(value, (int, float))
                and not isinstance(value, bool)
                and math.isfinite(value)
                and value > 0
                and value >= least
            ):
                raise TensegrityError(
                    f"{name} must be a positive, finite number of seconds"
                    + (f" (at least {least:g})" if least else "")
                    + f", got {value!r}"
                )
        active = self.active if isinstance(self.active, tuple) else parse_active(self.active)
        return dataclasses.replace(self, active=active)


class GapFade:
    """The weight w of the held stimulus against neutral: toward 1 while the stream flows, toward 0
    in a gap, along half a cosine, w = (1 − cos πp)/2 with p moving by dt/``seconds`` per step;
    dw/dt is continuous at both ends, so the cueing's input ramps instead of stepping."""

    def __init__(self, seconds: float, dt: float):
        self.step_p = dt / seconds
        self.p = 0.0  #: before the first packet: neutral

    def update(self, streaming: bool) -> float:
        self.p = min(1.0, self.p + self.step_p) if streaming else max(0.0, self.p - self.step_p)
        return 0.5 * (1.0 - math.cos(math.pi * self.p))


class Pacer:
    """Step k is due at t0 + k·dt (monotonic); a command out after t0 + (k + 1)·dt is late."""

    def __init__(self, dt: float):
        self.dt_ns = int(round(dt * 1e9))
        self.t0 = 0
        self.late = self.resyncs = 0
        self.delay = LatencyHistogram()  #: due time → command out

    def start(self) -> int:
        self.t0 = time.monotonic_ns()
        return self.t0

    def wait(self, k: int) -> int:
        """Sleep until step k is due (re-basing the clock if it is far behind); its due time."""
        due = self.t0 + k * self.dt_ns
        now = time.monotonic_ns()
        if now < due:
            time.sleep((due - now) / 1e9)
        elif now - due > RESYNC_S * 1e9:
            self.t0 += now - due
            self.resyncs += 1
            due = now
        return due

    def finished(self, due: int, out_ns: int) -> None:
        self.delay.add(max(0, out_ns - due) / 1e9)
        if out_ns > due + self.dt_ns:
            self.late += 1

    def slack(self, k: int) -> float:
        """Seconds until step k is due (negative: overdue)."""
        return (self.t0 + k * self.dt_ns - time.monotonic_ns()) / 1e9


@contextlib.contextmanager
def stop_on_signals(flag: dict):
    """SIGINT and SIGTERM set ``flag['signal']`` (their name) instead of interrupting; restored
    after.
    Only the main thread can take signals: elsewhere nothing is installed."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        flag.setdefault("signal", signal.Signals(signum).name)

    previous = {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


# ------------------------------------------------------------------------------------- set-up
@dataclasses.dataclass
class Platform:
    """The cabin as ``fly`` sets it up: plant at rest in its equilibrium, controller, D, cueing."""

    design: object
    backend: str
    active: tuple
    plant: object
    tracker: object
    q_g: np.ndarray
    domain: object
    workspace: object


def build_platform(design, backend: str, active: tuple) -> Platform:
    from ..control import ControllerParams
    from ..loop.monitors import Domain
    from ..plants import make_plant
    from ..studies.cued_flight import workspace
    from ..studies.experiments import design_tracker, equilibrium_reading

    plant = make_plant(backend, design)
    tracker = design_tracker(plant, design, active, ControllerParams.paper())
    q_g = equilibrium_reading(plant).q.copy()
    domain = Domain.paper(q_g, design.base_side)
    ws = workspace(
        plant, tracker, design, q_g, domain
    )  # leaves the plant at rest in its equilibrium
    return Platform(design, backend, active, plant, tracker, q_g, domain, ws)


def make_stepper(platform: Platform, keep: int):
    from ..loop.stepper import Stepper

    d = platform.design
    stepper = Stepper(
        [platform.plant],
        platform.tracker,
        [platform.domain],
        bar_diameter=2 * d.bar_radius,
        keep=keep,
        passive_rest_lengths=d.prestress.rest_lengths,
        stiffness=np.full(12, d.stiffness),
    )
    stepper.reset()
    return stepper


# ------------------------------------------------------------------------------------ serving
class Session:
    """One served session: the pieces the loop uses and what it counts (module docstring)."""

    def __init__(
        self,
        options: ServeOptions,
        platform: Platform,
        receiver,
        *,
        sender=None,
        view=None,
        stop: threading.Event | None = None,
    ):
        from ..studies.cued_flight import control_period
        from .cueing_feed import make_feed
        from .record import SessionRecord
        from .stimulus import StimulusHold

        self.options, self.platform, self.rx, self.sender, self.view = (
            options,
            platform,
            receiver,
            sender,
            view,
        )
        self.dt = float(platform.plant.dt)
        window = int(round(options.record_seconds / self.dt))
        self.stepper = make_stepper(platform, window)
        self.record = SessionRecord(
            self.stepper,
            platform.workspace,
            window_rows=window,
            sample_every=int(round(control_period(self.dt) / self.dt)),
        )
        self.hold = StimulusHold(gravity=platform.design.gravity)
        self.feed = make_feed(options.cueing, platform.workspace, self.dt)
        self.fade = GapFade(FADE_S, self.dt)
        self.pacer = Pacer(self.dt)
        self.latency = LatencyHistogram()
        self.flag: dict = {}
        self.stop_event = stop
        self.neutral = self.hold.vector(neutral=True)
        self.ended_by: str | None = None
        self._view_info: dict | None = None
        self.start_ns = 0
        self.n_steps = None if options.duration is None else int(round(options.duration / self.dt))

    def start(self) -> None:
        """What must run before the ready line: the MPC's worker and its first plan; then what
        arrived is drained (counted, not timed: it came before the server said it was ready)."""
        if hasattr(self.feed, "start"):
            self.feed.start()
        self.hold.update(self.rx.drain())
        self.hold.take_fresh()

    def close(self) -> dict | None:
        """Stop the MPC's worker and close the viewer (once); what the viewer showed."""
        self.feed.close()
        if self.view is not None and self._view_info is None:
            self._view_info = self.view.close()
        return self._view_info

    def stopping(self) -> str | None:
        if "signal" in self.flag:
            return self.flag["signal"]
        if self.stop_event is not None and self.stop_event.is_set():
            return "stop"
        return None

    def run(self) -> str:
        """The loop, until a signal, the duration or the closed loop ends it; how it ended."""
        self.start_ns = self.pacer.start()
        previous = None
        k = 0
        try:
            while True:
                why = self.stopping() or (
                    "duration" if self.n_steps is not None and k > self.n_steps else None
                )
                if why:
                    return why
                row, previous = self._step(k, previous)
                if row is None or not self.stepper.live[0]:
                    return "stopped"
                self._spare_time(k, row)
                k += 1
        finally:
            self.rx.drain()  # what arrived during the last step is counted too (not flown)

    def _step(self, k: int, previous):
        due = self.pacer.wait(k)
        received = self.rx.drain()
        if received:
            self.hold.update(received)
        now = time.monotonic_ns()
        gap = self.rx.in_gap(now)
        weight = self.fade.update(self.hold.latest is not None and not gap)
        stimulus = self.neutral + weight * (self.hold.vector() - self.neutral)
        desired, used = self.feed.step(k, stimulus, self.hold.take_fresh)
        rows = self.record.rows()
        self.stepper.step(desired)
        if self.record.rows() == rows:  # the run ended before this step was recorded
            return None, previous
        rec = self.stepper.record
        rest = rec.view("rest_lengths", 0, rows, rows + 1)[0]
        tension = rec.view("tensions", 0, rows, rows + 1)[0]
        rates = np.zeros(12) if previous is None else (rest - previous) / self.dt
        sent = None if self.sender is None else self.sender.send(k * self.dt, rest, rates, tension)
        out = time.monotonic_ns()
        for arrival in used:
            self.latency.add(max(0, out - arrival) / 1e9)
        self.pacer.finished(due, out)
        latest = self.hold.latest
        self.record.put_step(
            rows,
            {
                "stimulus": stimulus,
                "stimulus_weight": weight,
                "in_gap": gap,
                "packet_age": np.nan if latest is None else (now - latest.arrival_ns) / 1e9,
                "rest_length_rates": rates,
                "command_delay": (out - due) / 1e9,
                **(
                    {}
                    if sent is None
                    else {"command_sequence": sent.sequence, "command_send_time": sent.send_time}
                ),
            },
        )
        return rows, rest.copy()

    def _spare_time(self, k: int, row: int) -> None:
        """Bring the record up to date and draw the viewer when the next step leaves time for it."""
        pending = self.record.rows() - self.record.flushed
        if pending >= FLUSH_MAX or (
            pending >= FLUSH_MIN and self.pacer.slack(k + 1) > FLUSH_SLACK_S
        ):
            self.record.flush()
        if self.view is not None and self.view.due(self.pacer.slack(k + 1)):
            rec = self.stepper.record
            q = rec.view("q", 0, row, row + 1)[0]
            rest = rec.view("rest_lengths", 0, row, row + 1)[0]
            self.view.show(
                k * self.dt,
                q,
                rest,
                f"\npackets {self.rx.packets_accepted}"
                + ("  (stream gap)" if self.rx.gap.poll(time.monotonic_ns()) else ""),
            )

    # -- the end ---------------------------------------------------------------------------------
    def summary(self, view_info: dict | None) -> dict:
        """The run's summary: ``fly``'s keys, the stream's counters, latency, late steps."""
        from ..studies.cued_flight import HEAD

        st, rec, p = self.stepper, self.record, self.platform
        totals = rec.totals()
        faults = st.faults(0)
        stop_reason = st.stop_reason(0)
        flown = totals["duration_flown"]
        requested = self.options.duration
        completed = stop_reason is None and (
            requested is None or flown >= requested - 0.5 * self.dt
        )
        rx = self.rx.stats()
        start_s = self.start_ns / 1e9
        for g in rx[
            "stream_gaps"
        ]:  # the receiver's monotonic seconds, and seconds since the session began
            g["session_start_s"] = g["start"] - start_s
            g["session_end_s"] = None if g["end"] is None else g["end"] - start_s
        steps = totals["steps"]
        info = self.feed.info()
        return {
            "experiment": "serve",
            "protocol": self.options.protocol,
            "listen": self.rx.url,
            "cueing": self.options.cueing,
            "backend": p.backend,
            "active_tendons": list(p.active),
            "duration": requested,
            "dt": self.dt,
            "steps": steps,
            "ended_by": self.ended_by,
            # fly's summary keys
            "duration_flown": flown,
            "completed": completed,
            "stopped_reason": stop_reason,
            "slack_events": [f.as_dict() for f in faults if f.kind == "slack"],
            "min_tension": totals["min_tension"],
            "min_bar_distance": totals["min_bar_distance"],
            "workspace_use": totals["workspace_use"],
            "perceived": rec.perceived(),
            "solve_time_max_s": info.get("solve_time_max_s"),
            "inside_domain": not any(f.kind == "state_left_domain" for f in faults),
            "bars_touch": any(f.kind == "bars_touch" for f in faults),
            "faults": [f.as_dict() for f in faults],
            # the stream
            **rx,
            "latency_ms": self.latency.summary_ms(),
            "late_steps": self.pacer.late,
            "late_step_fraction": self.pacer.late / steps if steps else None,
            "command_delay_ms": self.pacer.delay.summary_ms(),
            "clock_resyncs": self.pacer.resyncs,
            "command_out": None
            if self.sender is None
            else {
                "url": self.sender.url,
                "sent": self.sender.sent,
                "send_errors": self.sender.send_errors,
            },
            "view": view_info,
            "record": {
                k: totals[k]
                for k in ("rows_recorded", "record_window_s", "samples_recorded", "sample_period")
            },
            "perceived_over": "the recorded window (the whole session when it fits)",
            "cueing_info": info,
            "head": list(HEAD),
            "q_g": {"psi_deg": math.degrees(p.q_g[0]), "z": float(p.q_g[5])},
            "design": p.design.as_dict(),
            "design_hash": p.design.digest(),
        }


def write_run(session: Session, summary: dict, output, summary_path=None) -> None:
    """The run file (``fly``'s layout: the closed loop's arrays, the perceived signals, the server's
    columns) and the summary JSON, each atomically."""
    from ..io import atomic_path, write_text_atomic

    arrays = session.record.arrays()
    with atomic_path(output) as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(
                fh,
                **arrays,
                active=np.array(session.platform.active),
                q_g=session.platform.q_g,
                summary_json=np.array(json.dumps(summary)),
            )
    if summary_path is not None:
        write_text_atomic(summary_path, json.dumps(summary, indent=2) + "\n")


def serve(
    options: ServeOptions,
    output,
    summary_path=None,
    *,
    design=None,
    ready=None,
    command=None,
    stop: threading.Event | None = None,
) -> dict:
    """Serve a live FGNetFDM stream until stopped (module docstring); returns the summary written.

    ``output``: the run file (.npz) or its :class:`~tensegrity_mj.io.Reservation`; ``ready(line)``
    is called with ``listening on udp://HOST:PORT`` (default: print it and flush); ``stop``: an
    event that ends the session like a signal.
    """
    from ..io import reserved
    from ..model.design import Design
    from ..provenance import provenance
    from .command_stream import CommandSender
    from .receiver import FdmReceiver
    from .udp import parse_endpoint

    options = options.checked()
    host, port = parse_endpoint(options.listen)
    out_host_port = parse_endpoint(options.command_out) if options.command_out else None
    if out_host_port is not None and out_host_port[1] == 0:
        raise TensegrityError(f"--command-out needs a port (1-65535), got {options.command_out!r}")
    design = design or Design.paper()
    if options.view:
        from ..outputs.viewer import check_display

        check_display()
    paths = [output] + ([summary_path] if summary_path is not None else [])
    with reserved(*paths) as outputs, FdmReceiver(host, port, gap_timeout=GAP_TIMEOUT_S) as rx:
        platform = build_platform(design, options.backend, options.active)
        sender = CommandSender(*out_host_port) if out_host_port else None
        view = None
        session = None
        try:
            if options.view:
                from .view import LiveView

                view = LiveView(design, platform.q_g, f"served cabin, {options.cueing} cueing")
            session = Session(options, platform, rx, sender=sender, view=view, stop=stop)
            session.start()
            with stop_on_signals(session.flag):
                (ready or _print_ready)(f"listening on {rx.url}")
                session.ended_by = session.run()
                view_info = session.close()
                summary = session.summary(view_info)
                summary["provenance"] = provenance(design, command)
                write_run(session, summary, outputs[0], outputs[1] if len(outputs) > 1 else None)
        finally:
            if session is not None:
                session.close()
            elif view is not None:
                view.close()
            if sender is not None:
                sender.close()
    return summary


def _print_ready(line: str) -> None:
    print(line, flush=True)
