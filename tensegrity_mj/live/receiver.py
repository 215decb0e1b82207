"""Receiving the FGNetFDM stream: a non-blocking UDP socket, exact counters, stream gaps.

:class:`FdmReceiver` binds HOST:PORT (127.0.0.1 unless another interface is named, see
:mod:`.udp`) and, on each :meth:`~FdmReceiver.drain`, reads every pending datagram, parses it
(:func:`.net_fdm.parse`), judges it against the stream (:class:`StreamChecker`: repeats and a
sender clock that goes backwards) and returns the accepted ones, each with its arrival time.
Nothing blocks and nothing grows with the duration except what the caller keeps: the counters are
integers, the recent-packet window and the list of recorded gaps have fixed capacities.

Arrival time. Where the kernel offers it (Linux, ``SO_TIMESTAMPNS``) a datagram's arrival is the
kernel's receive timestamp, converted to ``time.monotonic_ns``; so a packet that waited in the
socket buffer while the caller was busy is charged that wait. Elsewhere it is the time it was read.
Where Linux's ``SO_RXQ_OVFL`` is available, datagrams the kernel dropped because the socket buffer
was full are counted too (``packets_dropped``, as reported with the next datagram received).

Stream gaps (:class:`GapTracker`): no accepted packet for ``gap_timeout`` (0.5 s by default) is a
gap. It is recorded as (start, end) in monotonic seconds: start = the arrival of the last
accepted packet before the silence, end = the arrival of the first accepted packet after it (None
while the gap lasts). Rejected datagrams neither end nor prevent a gap. Before the first accepted
packet there is no stream, hence no gap.
"""

from __future__ import annotations

import collections
import dataclasses
import platform
import socket
import struct
import sys
import time
from typing import NamedTuple

from ..errors import PacketError, TensegrityError
from . import net_fdm
from .udp import DEFAULT_HOST, bind_udp, endpoint_text

#: every reason a datagram is rejected for: the parser's, then the stream's
REASONS = (*net_fdm.REASONS, "duplicate", "out_of_order")
_BUFFER = 65536  # larger than any UDP payload: a datagram is never truncated, its size is exact

# Linux socket options Python does not name (asm-generic values: x86, arm, riscv, ppc, s390)
_GENERIC_MACHINES = ("x86_64", "i386", "i686", "aarch64", "arm64", "armv7l", "armv8l", "riscv64",
                     "ppc64le", "s390x")  # fmt: skip
_LINUX_GENERIC = sys.platform.startswith("linux") and platform.machine() in _GENERIC_MACHINES
_SO_TIMESTAMPNS, _SO_RXQ_OVFL = 35, 40


class Received(NamedTuple):
    """An accepted packet: the record, its bytes, when it arrived and was read, who sent it."""

    packet: net_fdm.FdmPacket
    data: bytes
    arrival_ns: int  #: time.monotonic_ns of its arrival (kernel timestamp where available)
    read_ns: int  #: time.monotonic_ns when drain() read it
    sender: tuple


class StreamChecker:
    """Judges a valid packet against the stream: a repeat, or a sender clock going backwards.

    ``duplicate``: byte-identical to one of the last ``window`` accepted packets (1 = only the
    previous one; a window also catches a repeat sent after another packet came between).
    ``out_of_order``: its clock (cur_time + warp) is behind the latest accepted packet's. FGNetFDM
    has no sequence number, so order is judged only where the sender's clock advances; a constant
    clock (JSBSim's 1234567890) is never out of order. Every packet behind the clock is counted in
    ``out_of_order``; it is rejected, except the ``resync_after``-th in a row, which is taken as
    the sender having restarted its clock: it is accepted and becomes the new reference
    (``clock_resets``).
    """

    def __init__(self, window: int = 32, resync_after: int = 3):
        if not (isinstance(window, int) and window >= 1):
            raise TensegrityError(f"duplicate window must be an integer >= 1, got {window!r}")
        if not (isinstance(resync_after, int) and resync_after >= 1):
            raise TensegrityError(f"resync_after must be an integer >= 1, got {resync_after!r}")
        self.window, self.resync_after = window, resync_after
        self._recent: collections.deque[bytes] = collections.deque()
        self._recent_set: set[bytes] = set()
        self._clock: int | None = None
        self._behind = 0
        self.out_of_order = 0
        self.clock_resets = 0

    def check(self, packet: net_fdm.FdmPacket, data: bytes) -> None:
        """Accept (record it) or raise :class:`PacketError` (``duplicate`` / ``out_of_order``)."""
        if data in self._recent_set:
            raise PacketError(
                "duplicate",
                "FGNetFDM packet rejected (duplicate): byte-identical to "
                "a recently accepted packet",
            )
        clock = packet.clock
        if self._clock is not None and clock < self._clock:
            self.out_of_order += 1
            self._behind += 1
            if self._behind < self.resync_after:
                raise PacketError(
                    "out_of_order",
                    f"FGNetFDM packet rejected (out_of_order): sender "
                    f"clock {clock} behind {self._clock}",
                )
            self.clock_resets += 1
        self._behind = 0
        self._clock = clock
        self._recent.append(data)
        self._recent_set.add(data)
        if len(self._recent) > self.window:
            self._recent_set.discard(self._recent.popleft())


@dataclasses.dataclass(frozen=True)
class StreamGap:
    """A silence of the stream: monotonic s from the last packet before it to the first after."""

    start: float
    end: float | None  #: None while it lasts

    def as_dict(self) -> dict:
        return {
            "start": self.start,
            "end": self.end,
            "duration": None if self.end is None else self.end - self.start,
        }


class GapTracker:
    """Gap bookkeeping from accepted arrivals and the current time (see the module's definition).

    At most ``capacity`` closed gaps are kept (the earliest); ``count`` counts every gap, open ones
    included.
    """

    def __init__(self, timeout: float = 0.5, capacity: int = 1000):
        if isinstance(timeout, bool) or not (
            isinstance(timeout, (int, float)) and 0 < timeout < float("inf")
        ):
            raise TensegrityError(f"gap timeout must be positive and finite (s), got {timeout!r}")
        self.timeout_ns = int(round(timeout * 1e9))
        self.capacity = int(capacity)
        self.closed: list[StreamGap] = []
        self.count = 0
        self.last_ns: int | None = None  #: arrival of the latest accepted packet
        self._open_ns: int | None = None  #: start of the gap now open

    def _open_if_silent(self, now_ns: int) -> None:
        if (
            self._open_ns is None
            and self.last_ns is not None
            and now_ns - self.last_ns >= self.timeout_ns
        ):
            self._open_ns = self.last_ns
            self.count += 1

    def accepted(self, arrival_ns: int) -> None:
        """An accepted packet arrived: it ends the gap open, or one the caller never polled for."""
        self._open_if_silent(arrival_ns)
        if self._open_ns is not None:
            if len(self.closed) < self.capacity:
                self.closed.append(StreamGap(self._open_ns / 1e9, arrival_ns / 1e9))
            self._open_ns = None
        self.last_ns = arrival_ns if self.last_ns is None else max(self.last_ns, arrival_ns)

    def poll(self, now_ns: int) -> bool:
        """Whether the stream is in a gap at ``now_ns`` (opening one once the timeout passed)."""
        self._open_if_silent(now_ns)
        return self._open_ns is not None

    def gaps(self) -> list[StreamGap]:
        """The recorded gaps, with the one still open (end None) last."""
        if self._open_ns is None:
            return list(self.closed)
        return [*self.closed, StreamGap(self._open_ns / 1e9, None)]


def _enable(sock: socket.socket, option: int) -> bool:
    if not _LINUX_GENERIC:
        return False
    try:
        sock.setsockopt(socket.SOL_SOCKET, option, 1)
        return sock.getsockopt(socket.SOL_SOCKET, option) == 1
    except OSError:
        return False


class FdmReceiver:
    """The FGNetFDM stream on udp://HOST:PORT: drain, count, time, detect gaps (see the module).

    Parameters
    ----------
    host, port : str, int
        Interface and port to listen on; port 0 picks a free one (:attr:`port` tells which).
    gap_timeout : float
        s without an accepted packet that make a gap (:class:`GapTracker`).
    duplicate_window, resync_after : int
        See :class:`StreamChecker`.
    max_per_drain : int
        Datagrams read by one :meth:`drain` at most, so that a flood cannot stall the caller's
        loop; the rest wait in the socket buffer for the next call.
    max_gaps : int
        Closed gaps kept (all are counted).
    receive_buffer : int, optional
        SO_RCVBUF in bytes (the system's default when None).

    Raises :class:`~tensegrity_mj.errors.PortInUseError` when the port is taken and
    :class:`~tensegrity_mj.errors.NetworkError` for any other address trouble.
    """

    def __init__(
        self,
        host: str = DEFAULT_HOST,
        port: int = 0,
        *,
        gap_timeout: float = 0.5,
        duplicate_window: int = 32,
        resync_after: int = 3,
        max_per_drain: int = 256,
        max_gaps: int = 1000,
        receive_buffer: int | None = None,
    ):
        if not (isinstance(max_per_drain, int) and max_per_drain >= 1):
            raise TensegrityError(f"max_per_drain must be an integer >= 1, got {max_per_drain!r}")
        self.checker = StreamChecker(duplicate_window, resync_after)
        self.gap = GapTracker(gap_timeout, max_gaps)
        self.max_per_drain = max_per_drain
        self._sock = bind_udp(
            host, port, purpose="listen for FGNetFDM", receive_buffer=receive_buffer
        )
        self.address = self._sock.getsockname()
        self.kernel_timestamps = _enable(self._sock, _SO_TIMESTAMPNS)
        self.kernel_drop_count = _enable(self._sock, _SO_RXQ_OVFL)
        self._ancillary = socket.CMSG_SPACE(16) + socket.CMSG_SPACE(4)
        self._buffer = bytearray(_BUFFER)
        self._view = memoryview(self._buffer)
        self.packets_received = 0
        self.packets_accepted = 0
        self.rejected = dict.fromkeys(REASONS, 0)
        self.packets_dropped = 0 if self.kernel_drop_count else None
        self.socket_errors = 0
        self.recent_rejections: collections.deque = collections.deque(maxlen=16)

    # ------------------------------------------------------------------ properties
    @property
    def port(self) -> int:
        return self.address[1]

    @property
    def url(self) -> str:
        """``udp://HOST:PORT`` actually bound."""
        return endpoint_text(self.address)

    @property
    def packets_rejected(self) -> int:
        return sum(self.rejected.values())

    @property
    def packets_out_of_order(self) -> int:
        return self.checker.out_of_order

    # ------------------------------------------------------------------ reading
    def drain(self, now_ns: int | None = None) -> list[Received]:
        """Read every pending datagram (at most ``max_per_drain``); the accepted ones, oldest first.

        ``now_ns`` (time.monotonic_ns; default: now) is the instant the gap state is judged at.
        """
        accepted: list[Received] = []
        offset = (
            time.clock_gettime_ns(time.CLOCK_REALTIME) - time.monotonic_ns()
            if self.kernel_timestamps
            else 0
        )
        for _ in range(self.max_per_drain):
            try:
                n, ancillary, _, sender = self._sock.recvmsg_into([self._buffer], self._ancillary)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:
                self.socket_errors += 1
                break
            read_ns = time.monotonic_ns()
            arrival_ns = min(self._ancillary_data(ancillary, offset, read_ns), read_ns)
            self.packets_received += 1
            data = bytes(self._view[:n])
            try:
                packet = net_fdm.parse(data)
                self.checker.check(packet, data)
            except PacketError as exc:
                self.rejected[exc.reason] += 1
                self.recent_rejections.append((arrival_ns / 1e9, exc.reason, str(exc)))
                continue
            self.packets_accepted += 1
            self.gap.accepted(arrival_ns)
            accepted.append(Received(packet, data, arrival_ns, read_ns, sender))
        self.gap.poll(time.monotonic_ns() if now_ns is None else now_ns)
        return accepted

    def _ancillary_data(self, ancillary, offset: int, read_ns: int) -> int:
        """The kernel arrival time, monotonic ns (else ``read_ns``); records the drop count."""
        arrival = read_ns
        for level, kind, data in ancillary:
            if level != socket.SOL_SOCKET:
                continue
            if kind == _SO_TIMESTAMPNS and len(data) in (8, 16):
                sec, nsec = struct.unpack("@qq" if len(data) == 16 else "@ii", data)
                arrival = sec * 1_000_000_000 + nsec - offset
            elif kind == _SO_RXQ_OVFL and len(data) == 4:
                self.packets_dropped = max(self.packets_dropped or 0, struct.unpack("@I", data)[0])
        return arrival

    def in_gap(self, now_ns: int | None = None) -> bool:
        """Whether no packet has been accepted for the gap timeout (False before the first one)."""
        return self.gap.poll(time.monotonic_ns() if now_ns is None else now_ns)

    def stats(self) -> dict:
        """The counters, as the summary reports them (JSON-ready)."""
        return {
            "packets_received": self.packets_received,
            "packets_accepted": self.packets_accepted,
            "packets_rejected": self.packets_rejected,
            "rejected_by_reason": dict(self.rejected),
            "packets_out_of_order": self.packets_out_of_order,
            "clock_resets": self.checker.clock_resets,
            "packets_dropped": self.packets_dropped,
            "socket_errors": self.socket_errors,
            "stream_gap_count": self.gap.count,
            "stream_gaps": [g.as_dict() for g in self.gap.gaps()],
        }

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        self._sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
