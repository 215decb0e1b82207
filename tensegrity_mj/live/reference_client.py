"""A reference client nobody here wrote: JSBSim itself, streaming FGNetFDM to a UDP port.

:func:`stream_jsbsim` loads a JSBSim aircraft as the project's JSBSim source does
(:class:`~tensegrity_mj.flight.jsbsim_aircraft.JSBSimAircraft`), trims it where the manoeuvre
starts (:func:`~tensegrity_mj.flight.sources.trim_for`), points JSBSim's own FlightGear output at
HOST:PORT with :meth:`set_output_directive` on a file

    <output name="127.0.0.1" type="FLIGHTGEAR" port="P" protocol="UDP" rate="60"/>

and flies the manoeuvre with the project's autopilot
(:class:`~tensegrity_mj.flight.manoeuvres.Pilot`) for a bounded duration, paced to the wall
clock (or as fast as it runs). The packets are built and sent by JSBSim's ``FGOutputFG``; this
module only steps the aircraft.

What JSBSim prints stays out of the caller's output. Its banner, tables and notes follow its
process-wide debug level, which :func:`~tensegrity_mj.flight.jsbsim_aircraft.quiet` sets to 0 around
every call; its errors (e.g. ``Socket error in Send - UDP data sending: Connection refused`` when
nothing listens on the port) go to a JSBSim logger of this thread, which forwards them to
:mod:`logging` at DEBUG level and counts them (:attr:`ClientReport.jsbsim_errors`). The output is
disabled during the trim, so no packet of an untrimmed state is ever sent (``run_ic`` itself
runs the output once otherwise).

Run it on its own: ``python -m tensegrity_mj.live.reference_client --port 5500 --duration 10``.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import dataclasses
import ipaddress
import logging
import math
import os
import sys
import tempfile
import threading
import time

from ..errors import TensegrityError
from ..flight import manoeuvres as mv
from ..flight.jsbsim_aircraft import DEFAULT_DT, JSBSimAircraft, _jsbsim, quiet
from ..flight.sources import trim_for
from .udp import check_port

log = logging.getLogger(__name__)


@dataclasses.dataclass
class ClientReport:
    """What a JSBSim stream did."""

    aircraft: str
    manoeuvre: str
    steps: int  #: JSBSim steps flown
    sim_time: float  #: s of simulated flight
    wall_time: float  #: s it took
    late_steps: int  #: paced steps that began more than one step period after their time
    jsbsim_errors: int  #: error records JSBSim logged (socket send failures and the like)
    jsbsim_messages: list  #: the last few of JSBSim's log records (level, text)
    stopped_reason: str  #: "duration", "stopped" (the stop event) or what ended the flight


def output_directive(
    host: str, port: int, rate_hz: float, sim_clock_resolution: float | None = None
) -> str:
    """The XML of JSBSim's FlightGear output to udp://host:port at ``rate_hz``.

    ``sim_clock_resolution`` (s, in [1e-9, 1]): JSBSim then sends its simulation time divided by
    it as ``cur_time`` (an advancing clock) instead of the constant 1234567890.
    """
    # JSBSim's UDP output is IPv4; a literal leaves nothing to resolve and nothing to escape in XML
    try:
        address = ipaddress.IPv4Address(host)
    except ValueError:
        raise TensegrityError(
            f"JSBSim's output needs an IPv4 address such as 127.0.0.1, got {host!r}"
        ) from None
    if check_port(port) == 0:
        raise TensegrityError("JSBSim's output needs a port in [1, 65535], got 0")
    if not (math.isfinite(rate_hz) and 0 < rate_hz <= 1000):
        raise TensegrityError(f"output rate must be in (0, 1000] Hz, got {rate_hz!r}")
    clock = ""
    if sim_clock_resolution is not None:
        if not 1e-9 <= sim_clock_resolution <= 1:
            raise TensegrityError(
                f"clock resolution must be in [1e-9, 1] s, got {sim_clock_resolution!r}"
            )
        clock = f'\n  <time type="simulation" resolution="{sim_clock_resolution!r}"/>\n'
    return (
        f'<?xml version="1.0"?>\n<output name="{address}" type="FLIGHTGEAR" port="{int(port)}" '
        f'protocol="UDP" rate="{rate_hz!r}">{clock}</output>\n'
    )


def _logger_class():
    jsbsim = _jsbsim()

    class _JSBSimLog(jsbsim.FGLogger):
        """JSBSim's records forwarded to :mod:`logging` (DEBUG), errors counted, the last kept."""

        def __init__(self):
            super().__init__()
            self.errors = 0
            self.recent: collections.deque = collections.deque(maxlen=20)
            self._level = 0
            self._parts: list[str] = []

        def set_level(self, level):
            self._level, self._parts = int(level), []

        def file_location(self, filename, line):
            pass

        def message(self, message):
            self._parts.append(message)

        def format(self, format):
            pass

        def flush(self):
            text = "".join(self._parts).strip()
            self._parts = []
            if not text:
                return
            if self._level >= int(jsbsim.LogLevel.ERROR):
                self.errors += 1
            self.recent.append((self._level, text))
            log.debug("JSBSim: %s", text)

    return _JSBSimLog


@contextlib.contextmanager
def _captured_log():
    """This thread's JSBSim logger replaced by a capturing one, and restored after.

    Every JSBSim object made inside must be destroyed inside: one outliving its logger crashes
    the process when it logs at destruction (found with jsbsim 1.3.3).
    """
    jsbsim = _jsbsim()
    capture = _logger_class()()
    previous = jsbsim.get_logger()
    jsbsim.set_logger(capture)
    try:
        yield capture
    finally:
        jsbsim.set_logger(previous)


def _check_duration(duration) -> float:
    if isinstance(duration, bool) or not (
        isinstance(duration, (int, float)) and math.isfinite(duration) and duration > 0
    ):
        raise TensegrityError(f"duration must be positive and finite (s), got {duration!r}")
    return float(duration)


def stream_jsbsim(
    port: int,
    *,
    host: str = "127.0.0.1",
    aircraft: str = "c172p",
    manoeuvre: str = "turn",
    duration: float = 5.0,
    rate_hz: float = 60.0,
    realtime: bool = True,
    sim_clock_resolution: float | None = None,
    altitude: float | None = None,
    speed: float | None = None,
    dt: float = DEFAULT_DT,
    seed: int = 1,
    stop: threading.Event | None = None,
    on_step=None,
) -> ClientReport:
    """Fly ``aircraft`` through ``manoeuvre`` for ``duration`` s, JSBSim streaming to host:port.

    ``realtime`` paces the steps to the wall clock: the state at simulated time (k + 1)·dt is
    computed and sent no earlier than (k + 1)·dt s after the start (otherwise as fast as JSBSim
    runs); ``stop`` ends the stream early; ``on_step(k, plane, reading)`` is called
    after each step k with the :class:`JSBSimAircraft` and its :meth:`~JSBSimAircraft.read`.
    """
    duration = _check_duration(duration)
    mv.check(manoeuvre, aircraft)
    directive = output_directive(host, port, rate_hz, sim_clock_resolution)
    with (
        _captured_log() as jsblog,
        tempfile.TemporaryDirectory(prefix="tensegrity-mj-fgout-") as tmp,
    ):
        plane = JSBSimAircraft(aircraft, dt=dt)
        try:
            return _fly(
                plane,
                directive,
                tmp,
                manoeuvre,
                duration,
                realtime,
                altitude,
                speed,
                seed,
                stop,
                on_step,
                jsblog,
            )
        finally:
            plane.fdm = (
                None  # destroyed while its logger is still this thread's (see _captured_log)
            )
            del plane


def _fly(
    plane,
    directive,
    tmp,
    manoeuvre,
    duration,
    realtime,
    altitude,
    speed,
    seed,
    stop,
    on_step,
    jsblog,
) -> ClientReport:
    path = os.path.join(tmp, "flightgear_output.xml")
    with open(path, "w", encoding="utf-8") as f:
        f.write(directive)
    with quiet():
        if not plane.fdm.set_output_directive(path):
            raise TensegrityError(f"JSBSim refused the output directive {directive.strip()!r}")
        plane.fdm.disable_output()
    trim = trim_for(plane, manoeuvre, altitude, speed)
    pilot = mv.Pilot(manoeuvre, duration, trim, mv.gains_for(plane), plane.dt)
    n = int(math.floor(duration / plane.dt * (1 + 1e-12)))
    late, reason, steps = 0, "duration", 0
    start = time.perf_counter()
    with quiet():
        if manoeuvre == "turbulence":
            plane.set_turbulence(seed=seed)
        plane.fdm.enable_output()
        reading = plane.read()
        while steps < n:
            if stop is not None and stop.is_set():
                reason = "stopped"
                break
            if realtime:
                late += _pace(
                    start + (steps + 1) * plane.dt, plane.dt
                )  # sent once its time has come
            plane.set_controls(**pilot.controls(steps * plane.dt, reading))
            plane.step()
            reading = plane.read()
            if on_step is not None:
                on_step(steps, plane, reading)
            steps += 1
            if reading.on_ground and manoeuvre != "takeoff":
                reason = f"the {plane.name} touched the ground at t = {steps * plane.dt:.3g} s"
                break
    return ClientReport(
        plane.name,
        manoeuvre,
        steps,
        steps * plane.dt,
        time.perf_counter() - start,
        late,
        jsblog.errors,
        list(jsblog.recent),
        reason,
    )


def _pace(target: float, period: float) -> int:
    """Sleep until perf_counter reaches ``target``; 1 if already more than a period late."""
    left = target - time.perf_counter()
    if left > 0:
        time.sleep(left)
        return 0
    return int(-left > period)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m tensegrity_mj.live.reference_client",
        description="JSBSim streaming FlightGear's FGNetFDM over UDP (127.0.0.1).",
    )
    p.add_argument("--host", default="127.0.0.1")
    p.add_argument("--port", type=int, required=True)
    p.add_argument("--aircraft", default="c172p")
    p.add_argument("--manoeuvre", default="turn", choices=mv.NAMES)
    p.add_argument("--duration", type=float, default=10.0, help="s (default 10)")
    p.add_argument("--rate", type=float, default=60.0, help="output rate, Hz (default 60)")
    p.add_argument("--fast", action="store_true", help="as fast as possible instead of real time")
    p.add_argument(
        "--sim-clock",
        type=float,
        default=None,
        metavar="RESOLUTION",
        help="send the simulation time in units of RESOLUTION s as cur_time",
    )
    a = p.parse_args(argv)
    try:
        r = stream_jsbsim(
            a.port,
            host=a.host,
            aircraft=a.aircraft,
            manoeuvre=a.manoeuvre,
            duration=a.duration,
            rate_hz=a.rate,
            realtime=not a.fast,
            sim_clock_resolution=a.sim_clock,
        )
    except (TensegrityError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(
        f"{r.aircraft} {r.manoeuvre}: {r.steps} steps, {r.sim_time:.3f} s simulated in "
        f"{r.wall_time:.3f} s, "
        f"{r.late_steps} late, {r.jsbsim_errors} JSBSim errors ({r.stopped_reason})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
