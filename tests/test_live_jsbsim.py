"""JSBSim as the reference client: its FlightGear output read by the receiver on 127.0.0.1.

The stream is checked against what the project's JSBSim source reads from JSBSim's properties
at the same step (JSBSimAircraft.read): both come from the same JSBSim calls (FGOutputFG's
SocketDataFill; the properties tie to the same FGAuxiliary/FGPropagate getters), so they differ
only by the packet's float32 rounding. Each packet is matched to its step by its float64
latitude and longitude, which the packet carries unrounded.
"""

import math
import subprocess
import sys
import threading

import numpy as np
import pytest

pytest.importorskip("jsbsim")

from tensegrity_mj.errors import TensegrityError  # noqa: E402
from tensegrity_mj.live import net_fdm as nf  # noqa: E402
from tensegrity_mj.live.injector import KINDS, Relay  # noqa: E402
from tensegrity_mj.live.receiver import FdmReceiver  # noqa: E402
from tensegrity_mj.live.reference_client import output_directive, stream_jsbsim  # noqa: E402
from tensegrity_mj.live.stimulus import stimulus_of  # noqa: E402

F32 = 2.0**-24  # one float32 rounding to nearest: relative error (normal numbers)
F64 = 2.0**-52


def _record(rx, steps, packets):
    """on_step callback: the properties the project's source reads, keyed by (lat, lon), and
    the packets drained so far (loopback delivers before sendto returns; later drains catch up)."""

    def on_step(k, plane, reading):
        key = (plane.fdm["position/lat-geod-rad"], plane.fdm["position/long-gc-rad"])
        steps[key] = (k, reading)
        packets.extend(rx.drain())

    return on_step


@pytest.fixture(scope="module")
def turn_stream():
    """3 s of the c172p's coordinated turn (rolling in from 1 s), as fast as JSBSim runs."""
    steps, packets = {}, []
    with FdmReceiver(port=0) as rx:
        report = stream_jsbsim(rx.port, aircraft="c172p", manoeuvre="turn", duration=3.0,
                               realtime=False, on_step=_record(rx, steps, packets))  # fmt: skip
        packets.extend(rx.drain())
        stats = rx.stats()
    return report, steps, packets, stats


def test_stream_matches_the_properties_the_source_reads(turn_stream):
    report, steps, packets, stats = turn_stream
    assert report.steps == 360 and report.jsbsim_errors == 0
    # 60 Hz output of a 120 Hz model: JSBSim sends every other step (rate = int(0.5 + 2) frames)
    assert len(packets) == stats["packets_accepted"] == stats["packets_received"] == 180
    rates_seen = 0.0
    for r in packets:
        k, reading = steps[(r.packet.latitude, r.packet.longitude)]  # every packet is some step's
        s = stimulus_of(r.packet, r.arrival_ns)
        # specific force: one float32 rounding of A_pilot (ft/s²) before the exact ×0.3048, and
        # the double rounding of the product on each side
        tol_f = (F32 + 2 * F64) * np.abs(reading.specific_force)
        assert np.all(np.abs(s.specific_force - reading.specific_force) <= tol_f)
        # attitude: one float32 rounding each
        assert np.all(np.abs(s.attitude - reading.attitude) <= F32 * np.abs(reading.attitude))
        # body rates from float32 Euler angles and rates: to first order each rounding moves
        # p, q, r by at most ε32 R (1 + |φ| + |θ|), R = |φ̇| + |θ̇| + |ψ̇| (the sines and cosines
        # are 1-Lipschitz), plus JSBSim's own forward map and our inverse in double
        # (≲ 8 ε64 R / cos θ); ×(1 + 1e-6) covers the second-order terms
        phi, theta = reading.attitude[:2]
        big_r = np.abs(reading.attitude_rate).sum()
        tol_w = (F32 * big_r * (1 + abs(phi) + abs(theta)) + 8 * F64 * big_r / math.cos(theta)) * (
            1 + 1e-6
        )
        assert np.all(np.abs(s.angular_velocity - reading.angular_velocity) <= tol_w)
        rates_seen = max(rates_seen, float(np.abs(reading.angular_velocity).max()))
    assert rates_seen > 0.05  # the roll-in flew: the rate comparison is not between zeros


def test_real_packets_carry_jsbsims_constants(turn_stream):
    _, steps, packets, _ = turn_stream
    first = packets[0].packet
    assert (first.version, first.cur_time, first.warp, first.padding) == (24, 1234567890, 0, 0)
    assert first.num_engines == 1 and first.eng_state[0] == 2  # the c172p's one engine, running
    assert first.visibility == 25000.0
    # level flight after the trim: A_Z ≈ −g cos θ in ft/s² (gravity excluded: specific force)
    theta = first.theta
    a_z_ft = first.a_z_pilot / nf.FOOT
    assert abs(a_z_ft + 9.78 * math.cos(theta) / nf.FOOT) < 0.05  # local g at 1000 m: 9.78 m/s²
    assert abs(first.phidot) < 1e-6 and abs(first.altitude - 1000.0) < 1.0


def test_a_sim_clock_advances_and_is_judged():
    """With <time type="simulation" resolution="0.001"/> JSBSim sends its time in ms: a clock."""
    packets = []
    with FdmReceiver(port=0) as rx:
        with Relay(("127.0.0.1", rx.port), every=4, kinds=("out_of_order",)) as relay:

            def on_step(k, plane, reading):
                relay.pump()
                packets.extend(rx.drain())

            stream_jsbsim(relay.port, duration=1.0, realtime=False, sim_clock_resolution=0.001,
                          manoeuvre="elevator", on_step=on_step)  # fmt: skip
            relay.pump()
            packets.extend(rx.drain())
        clocks = [r.packet.cur_time for r in packets]
        assert clocks == sorted(clocks) and clocks[-1] - clocks[0] > 900  # ms over ~1 s
        assert relay.expected["out_of_order"] == relay.forwarded // 4 > 0
        assert (
            rx.packets_out_of_order == rx.rejected["out_of_order"] == relay.expected["out_of_order"]
        )


def test_mixed_stream_through_a_relay_counts_exactly():
    """JSBSim → relay (after every 3rd real datagram a malformed one, kinds in turn) → receiver."""
    with FdmReceiver(port=0) as rx, Relay(("127.0.0.1", rx.port), every=3, seed=5) as relay:
        accepted = []

        def on_step(k, plane, reading):
            relay.pump()
            accepted.extend(rx.drain())

        stream_jsbsim(relay.port, duration=2.0, realtime=False, sim_clock_resolution=0.01,
                      on_step=on_step)  # fmt: skip
        relay.pump()
        accepted.extend(rx.drain())
        s = rx.stats()
    assert relay.forwarded == 120 and relay.injected == 40
    assert set(relay.expected) == set(KINDS)
    assert s["packets_received"] == relay.forwarded + relay.injected
    assert s["packets_accepted"] == len(accepted) == relay.forwarded  # every real one, nothing else
    assert s["rejected_by_reason"] == {k: relay.expected[k] for k in s["rejected_by_reason"]}
    assert s["packets_rejected"] == relay.injected


def test_relay_mute_makes_a_gap():
    with (
        FdmReceiver(port=0, gap_timeout=0.5) as rx,
        Relay(("127.0.0.1", rx.port), every=0) as relay,
    ):

        def on_step(k, plane, reading):
            if k == 30:
                relay.mute(0.7)
            relay.pump()
            rx.drain()

        report = stream_jsbsim(relay.port, duration=1.5, realtime=True, on_step=on_step)
        relay.pump()
        rx.drain()
    assert report.wall_time >= report.sim_time  # paced: never ahead of the wall clock
    assert relay.muted > 0 and rx.gap.count == 1
    (gap,) = rx.gap.gaps()
    assert gap.end is not None and 0.7 <= gap.end - gap.start < 1.5


def test_jsbsim_prints_nothing(capfd):
    with FdmReceiver(port=0) as rx:
        port = rx.port
    report = stream_jsbsim(port, duration=0.1, realtime=False)  # nobody listens: send errors
    out, err = capfd.readouterr()
    assert (out, err) == ("", "")
    assert report.jsbsim_errors > 0 and "Connection refused" in report.jsbsim_messages[-1][1]


def test_stop_event_ends_the_stream():
    stop = threading.Event()
    with FdmReceiver(port=0) as rx:

        def on_step(k, plane, reading):
            if k == 9:
                stop.set()

        report = stream_jsbsim(rx.port, duration=10.0, realtime=False, stop=stop, on_step=on_step)
    assert (report.steps, report.stopped_reason) == (10, "stopped")


def test_client_refuses_bad_requests():
    with pytest.raises(TensegrityError, match="IPv4 address"):
        output_directive("localhost", 5500, 60.0)
    with pytest.raises(TensegrityError, match="port"):
        output_directive("127.0.0.1", 0, 60.0)
    with pytest.raises(TensegrityError, match="output rate"):
        output_directive("127.0.0.1", 5500, 0.0)
    with pytest.raises(TensegrityError, match="duration"):
        stream_jsbsim(5500, duration=math.inf)
    assert 'resolution="0.001"' in output_directive("127.0.0.1", 5500, 60.0, 0.001)


def test_reference_client_runs_as_a_program():
    with FdmReceiver(port=0) as rx:
        r = subprocess.run(
            [sys.executable, "-m", "tensegrity_mj.live.reference_client", "--port", str(rx.port),
             "--duration", "0.5", "--fast", "--manoeuvre", "elevator"],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        got = rx.drain()
    assert r.returncode == 0, r.stderr
    assert r.stderr == "" and r.stdout.startswith("c172p elevator: 60 steps")
    assert len(got) == 30
