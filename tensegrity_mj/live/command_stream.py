"""The tendon-command datagram: what a winch controller reads from the motion base, one per step.

Layout (version 1), 320 bytes, network byte order (big-endian), no padding:

=====  =====  ===========  ==================================================================
 byte   size  type         field
=====  =====  ===========  ==================================================================
    0      4  char[4]      magic ``b"TMJC"`` (tensegrity-mj commands)
    4      2  uint16       format version, 1 (:data:`FORMAT_VERSION`)
    6      2  uint16       number of tendons, 12
    8      8  uint64       sequence number: 0 for a sender's first datagram, +1 for each next one
   16      8  float64      plant time of the command, s from the start of the run
   24      8  float64      wall-clock send time, s since the UNIX epoch (CLOCK_REALTIME)
   32     96  float64[12]  rest lengths l_r (m), tendons t1 … t12 in the model's numbering
  128     96  float64[12]  rest-length rates dl_r/dt (m/s), same order
  224     96  float64[12]  tensions (N), same order
=====  =====  ===========  ==================================================================

A receiver detects a lost datagram as a jump of the sequence number and a reordered one as a
step back; the plant time says which control step the command belongs to, the send time when it
left (comparable across hosts whose clocks are synchronized).
"""

from __future__ import annotations

import math
import struct
import time
from typing import NamedTuple

import numpy as np

from ..checks import finite
from ..errors import PacketError, TensegrityError
from .udp import DEFAULT_HOST, bind_udp, endpoint_text, resolve, sender_socket

MAGIC = b"TMJC"
FORMAT_VERSION = 1
N_TENDONS = 12
_HEADER = struct.Struct("!4sHHQdd")
_STRUCT = struct.Struct("!4sHHQdd" + f"{3 * N_TENDONS}d")
SIZE = _STRUCT.size  #: 320
OFFSETS = {
    "magic": 0,
    "format_version": 4,
    "n_tendons": 6,
    "sequence": 8,
    "plant_time": 16,
    "send_time": 24,
    "rest_lengths": 32,
    "rest_length_rates": 128,
    "tensions": 224,
}


class CommandDatagram(NamedTuple):
    """One tendon command as sent: (12,) arrays in tendon order t1 … t12."""

    sequence: int
    plant_time: float
    send_time: float
    rest_lengths: np.ndarray
    rest_length_rates: np.ndarray
    tensions: np.ndarray


def _vector(name: str, value, unit: str) -> np.ndarray:
    v = np.asarray(value, dtype=float)
    if v.shape != (N_TENDONS,):
        raise TensegrityError(f"{name} must have {N_TENDONS} values ({unit}), got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise TensegrityError(f"{name} must be finite ({unit}): a non-finite command is never sent")
    return v


def pack(
    sequence: int, plant_time: float, send_time: float, rest_lengths, rest_length_rates, tensions
) -> bytes:
    """The 320-byte datagram (arrays checked: 12 finite values each)."""
    if (
        isinstance(sequence, bool)
        or not isinstance(sequence, (int, np.integer))
        or not 0 <= sequence < 2**64
    ):
        raise TensegrityError(f"sequence must be an integer in [0, 2^64), got {sequence!r}")
    plant_time, send_time = (
        finite("plant_time", plant_time, "s"),
        finite("send_time", send_time, "s"),
    )
    arrays = (
        _vector("rest_lengths", rest_lengths, "m"),
        _vector("rest_length_rates", rest_length_rates, "m/s"),
        _vector("tensions", tensions, "N"),
    )
    return _STRUCT.pack(
        MAGIC,
        FORMAT_VERSION,
        N_TENDONS,
        int(sequence),
        plant_time,
        send_time,
        *np.concatenate(arrays),
    )


def unpack(data) -> CommandDatagram:
    """The datagram in ``data``; raises :class:`PacketError` (``wrong_size``, ``wrong_magic``,
    ``wrong_version``, ``non_finite``)."""
    if len(data) != SIZE:
        raise PacketError("wrong_size", f"command datagram of {len(data)} bytes, expected {SIZE}")
    magic, version, n, seq, t, sent = _HEADER.unpack_from(data)
    if magic != MAGIC:
        raise PacketError("wrong_magic", f"command datagram magic {magic!r}, expected {MAGIC!r}")
    if version != FORMAT_VERSION or n != N_TENDONS:
        raise PacketError(
            "wrong_version",
            f"command datagram version {version} with {n} tendons, "
            f"expected {FORMAT_VERSION} with {N_TENDONS}",
        )
    values = np.frombuffer(data, dtype=">f8", count=3 * N_TENDONS, offset=_HEADER.size).astype(
        float
    )
    if not (math.isfinite(t) and math.isfinite(sent) and np.all(np.isfinite(values))):
        raise PacketError("non_finite", "command datagram with a non-finite value")
    lengths, rates, tensions = values.reshape(3, N_TENDONS)
    return CommandDatagram(seq, t, sent, lengths, rates, tensions)


class CommandSender:
    """Sends command datagrams to HOST:PORT, numbering them 0, 1, 2, … (non-blocking, never raises
    on a send that fails: a missing or slow winch controller is counted in ``send_errors``)."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = 0):
        family, self.destination = resolve(host, port)
        if self.destination[1] == 0:
            raise TensegrityError("the command destination needs a port (1-65535)")
        self._sock = sender_socket(family, self.destination)
        self.sequence = 0  #: number of the next datagram
        self.sent = 0
        self.send_errors = 0

    @property
    def url(self) -> str:
        return endpoint_text(self.destination)

    def send(self, plant_time: float, rest_lengths, rest_length_rates, tensions) -> CommandDatagram:
        """Pack and send one command, stamped with the wall clock now; what was sent."""
        sent_at = time.time()
        data = pack(self.sequence, plant_time, sent_at, rest_lengths, rest_length_rates, tensions)
        record = CommandDatagram(
            self.sequence,
            float(plant_time),
            sent_at,
            *np.frombuffer(data, ">f8", offset=_HEADER.size).astype(float).reshape(3, -1),
        )
        self.sequence += 1
        try:
            self._sock.sendto(data, self.destination)
            self.sent += 1
        except OSError:
            self.send_errors += 1
        return record

    def close(self) -> None:
        self._sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class CommandReceiver:
    """A winch controller's end of the stream, for tests and tools, bound to HOST:PORT."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = 0):
        self._sock = bind_udp(host, port, purpose="listen for tendon commands")
        self.address = self._sock.getsockname()
        self.rejected: dict[str, int] = {}

    @property
    def port(self) -> int:
        return self.address[1]

    def receive(self, count: int, timeout: float) -> list[CommandDatagram]:
        """Up to ``count`` datagrams, waiting at most ``timeout`` s in all (malformed: counted)."""
        out: list[CommandDatagram] = []
        deadline = time.monotonic() + timeout
        while len(out) < count:
            left = deadline - time.monotonic()
            if left <= 0:
                break
            self._sock.settimeout(left)
            try:
                data = self._sock.recv(65536)
            except TimeoutError:
                break
            try:
                out.append(unpack(data))
            except PacketError as exc:
                self.rejected[exc.reason] = self.rejected.get(exc.reason, 0) + 1
        self._sock.setblocking(False)
        return out

    def close(self) -> None:
        self._sock.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
