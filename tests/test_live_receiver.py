"""The UDP side on 127.0.0.1: receiver counters, gaps, timestamps, binding policy, command stream.

Every socket here is on the loopback, every wait has a timeout, every stream a fixed count.
"""

import logging
import socket
import time

import numpy as np
import pytest

from tensegrity_mj.errors import NetworkError, PortInUseError
from tensegrity_mj.live import command_stream as cs
from tensegrity_mj.live import net_fdm as nf
from tensegrity_mj.live.receiver import FdmReceiver
from tensegrity_mj.live.udp import listen_address, parse_endpoint


@pytest.fixture
def receiver():
    with FdmReceiver("127.0.0.1", 0, gap_timeout=0.5) as rx:
        yield rx


@pytest.fixture
def sender():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    s.settimeout(1.0)
    yield s
    s.close()


def packets(n, start=0):
    """n distinct valid packets (latitude differs)."""
    return [nf.pack(nf.blank_packet(latitude=(start + k) * 1e-7)) for k in range(n)]


def drain_until(rx, total, timeout=2.0):
    """Drain until ``total`` datagrams were read (loopback delivery is immediate, but bounded)."""
    got, deadline = [], time.monotonic() + timeout
    while rx.packets_received < total and time.monotonic() < deadline:
        got += rx.drain()
        time.sleep(0.001)
    return got + rx.drain()


def test_mixed_stream_counts_are_exact(receiver, sender):
    good = packets(40)
    nan_phi = good[0][:36] + b"\x7f\xc0\x00\x00" + good[0][40:]  # float32 NaN at phi's offset
    after = {  # malformed datagrams sent right after good[k]
        5: [good[5], good[5]],  # duplicates of the previous packet
        9: [good[3]],  # a repeat with packets between: a duplicate too (within the window)
        12: [good[0][:100]], 20: [good[0] + b"x"], 33: [b""],  # wrong sizes
        34: [b"\x00\x00\x00\x17" + good[1][4:]],  # version 23
        35: [nan_phi],
        36: [nf.pack(nf.blank_packet(theta=2.0)), nf.pack(nf.blank_packet(num_tanks=9))],
    }  # fmt: skip
    plan = [d for k, data in enumerate(good) for d in (data, *after.get(k, ()))]
    for data in plan:
        sender.sendto(data, receiver.address)
    got = drain_until(receiver, len(plan))
    assert [r.data for r in got] == good  # every valid one, in order, nothing else
    s = receiver.stats()
    expected = {"wrong_size": 3, "wrong_version": 1, "non_finite": 1, "out_of_range": 2,
                "duplicate": 3, "out_of_order": 0}  # fmt: skip
    assert s["rejected_by_reason"] == expected
    assert s["packets_received"] == len(plan) == 40 + 10
    assert (s["packets_accepted"], s["packets_rejected"]) == (40, 10)
    assert s["packets_out_of_order"] == 0 and s["stream_gaps"] == []
    assert len(receiver.recent_rejections) == 10
    assert all(r.read_ns >= r.arrival_ns for r in got)


def test_drain_reads_at_most_its_share(sender):
    with FdmReceiver(port=0, max_per_drain=4) as rx:
        for data in packets(10):
            sender.sendto(data, rx.address)
        time.sleep(0.05)
        assert [len(rx.drain()) for _ in range(4)] == [4, 4, 2, 0]


def test_out_of_order_where_the_clock_advances(receiver, sender):
    clocks = [10, 11, 12, 11, 13, 13, 12, 14]
    for k, c in enumerate(clocks):
        sender.sendto(nf.pack(nf.blank_packet(cur_time=c, latitude=k * 1e-7)), receiver.address)
    got = drain_until(receiver, len(clocks))
    assert [r.packet.cur_time for r in got] == [10, 11, 12, 13, 13, 14]
    assert receiver.packets_out_of_order == 2 == receiver.rejected["out_of_order"]


def test_gap_recorded_when_the_stream_pauses(receiver, sender):
    for data in packets(10):
        sender.sendto(data, receiver.address)
        time.sleep(0.01)
    drain_until(receiver, 10)
    last = receiver.gap.last_ns
    assert not receiver.in_gap(last + 499_000_000) and receiver.in_gap(last + 500_000_000)
    time.sleep(1.0)
    assert receiver.in_gap()
    for data in packets(5, start=10):
        sender.sendto(data, receiver.address)
    got = drain_until(receiver, 15)
    assert not receiver.in_gap()
    gaps = receiver.stats()["stream_gaps"]
    assert len(gaps) == 1 and receiver.gap.count == 1
    # the silence ran from the last packet before it to the first after: ≥ the 1 s slept
    assert gaps[0]["start"] == last / 1e9 and gaps[0]["end"] == got[0].arrival_ns / 1e9
    assert gaps[0]["duration"] >= 1.0
    # rejected datagrams neither end a gap nor keep the stream alive
    receiver.drain()
    sender.sendto(b"junk", receiver.address)
    drain_until(receiver, 16)
    assert receiver.in_gap(receiver.gap.last_ns + 600_000_000)


def test_arrival_is_the_kernels_timestamp(receiver, sender):
    if not receiver.kernel_timestamps:
        pytest.skip("no SO_TIMESTAMPNS on this platform: arrival is the read time")
    sender.sendto(packets(1)[0], receiver.address)
    time.sleep(0.05)
    (r,) = drain_until(receiver, 1)
    # it waited 50 ms (the sleep) in the socket buffer before drain() read it; the read time
    # would give ~µs. 25 ms leaves room for the kernel deferring the stamp on a busy host.
    assert r.read_ns - r.arrival_ns >= 25_000_000


def test_kernel_drops_are_counted(sender):
    with FdmReceiver(port=0, receive_buffer=4096) as rx:
        if not rx.kernel_drop_count:
            pytest.skip("no SO_RXQ_OVFL on this platform")
        burst = packets(300)
        for data in burst:  # far more than a 4 kB buffer holds: the kernel drops the rest
            sender.sendto(data, rx.address)
        first = len(rx.drain())
        sender.sendto(packets(1, start=1000)[0], rx.address)  # the drop count rides on the next one
        time.sleep(0.01)
        second = len(rx.drain())
        assert second == 1 and first < 300
        assert rx.packets_received + rx.packets_dropped == 301  # every datagram accounted for


def test_memory_is_bounded(sender):
    with FdmReceiver(port=0, duplicate_window=8) as rx:
        for k in range(6):  # batches of 100: less than the default socket buffer holds
            for data in packets(100, start=100 * k):
                sender.sendto(data, rx.address)
            drain_until(rx, 100 * (k + 1))
        assert rx.packets_accepted == 600 and rx.packets_dropped in (0, None)
        assert len(rx.checker._recent) == len(rx.checker._recent_set) == 8


def test_second_receiver_on_the_port_gets_a_typed_error(receiver):
    with pytest.raises(
        PortInUseError,
        match=r"^cannot listen for FGNetFDM on udp://127\.0\.0\.1:"
        r"\d+: the port is already in use",
    ):
        FdmReceiver("127.0.0.1", receiver.port)


def test_listening_policy(caplog):
    with caplog.at_level(logging.WARNING, logger="tensegrity_mj.live.udp"):
        listen_address("127.0.0.1", 5500)
        listen_address("localhost", 5500)
        assert caplog.records == []
        listen_address("0.0.0.0", 5500)  # asked for by name: allowed, and warned about
    assert len(caplog.records) == 1 and "non-loopback" in caplog.records[0].getMessage()
    with pytest.raises(NetworkError, match="name the interface"):
        listen_address("", 5500)
    with pytest.raises(NetworkError, match="cannot resolve host"):
        listen_address("no-such-host.invalid", 5500)
    with pytest.raises(NetworkError, match=r"cannot listen for FGNetFDM on udp://192\.0\.2\.1:"):
        FdmReceiver("192.0.2.1", 0)  # TEST-NET-1: an address that is not on this host


@pytest.mark.parametrize(
    "text, expected",
    [("127.0.0.1:5500", ("127.0.0.1", 5500)), ("5500", ("127.0.0.1", 5500)),
     ("[::1]:6000", ("::1", 6000)), ("localhost:0", ("localhost", 0))],
)  # fmt: skip
def test_parse_endpoint(text, expected):
    assert parse_endpoint(text) == expected


@pytest.mark.parametrize("text", [":5500", "host:", "host:70000", "host:5.5", "::1:5", "", "a:b"])
def test_parse_endpoint_refuses(text):
    with pytest.raises(NetworkError):
        parse_endpoint(text)


def test_command_stream_round_trip():
    rng = np.random.default_rng(3)
    with cs.CommandReceiver() as winch, cs.CommandSender("127.0.0.1", winch.port) as out:
        sent = [
            out.send(0.001 * k, 2 + rng.random(12), rng.normal(0, 0.1, 12), 500 * rng.random(12))
            for k in range(50)
        ]
        got = winch.receive(50, timeout=2.0)
    assert len(got) == 50 and winch.rejected == {} and out.sent == 50 and out.send_errors == 0
    assert [d.sequence for d in got] == list(range(50))
    for a, b in zip(sent, got, strict=False):  # float64 on the wire: bit-exact
        assert (a.sequence, a.plant_time, a.send_time) == (b.sequence, b.plant_time, b.send_time)
        for field in ("rest_lengths", "rest_length_rates", "tensions"):
            assert np.array_equal(getattr(a, field), getattr(b, field))
    assert all(0 <= time.time() - d.send_time < 60 for d in got)  # stamped with the wall clock


def test_command_sender_survives_a_missing_receiver():
    probe = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()  # nothing listens there now
    with cs.CommandSender("127.0.0.1", port) as out:
        for k in range(5):
            out.send(k * 0.001, np.ones(12), np.zeros(12), np.ones(12))
        assert out.sequence == 5 and out.sent + out.send_errors == 5
