"""Malformed FGNetFDM packets, and a relay that mixes them into a real stream (tests, benches).

:func:`malformed` derives from one real packet a datagram that a receiver must reject for a given
reason (:data:`KINDS`). :class:`Relay` sits between a sender (JSBSim) and a receiver: it forwards
every datagram it gets and, after every ``every``-th, sends one malformed datagram made from it,
cycling through the kinds; :attr:`Relay.expected` counts them by reason, so a receiver's
rejection counters can be checked exactly. :meth:`Relay.mute` drops the real stream for a while
(a stream gap).

Each kind, made from a valid packet P that was just forwarded:

* ``wrong_size``: P cut short, P with bytes appended, P twice, or an empty datagram;
* ``wrong_version``: P with another version (23, 25, 0, 2³²−1, or 24 in little-endian order);
* ``non_finite``: P with a NaN or an infinity in one of its floating-point fields;
* ``out_of_range``: P with one kinematic field beyond its bound (20 g, 20 rad/s, an attitude
  outside its range, an altitude of 10⁶ m, five engines);
* ``duplicate``: P again, byte for byte;
* ``out_of_order``: P with its clock (cur_time) one tick behind (only when it is above 0).
"""

from __future__ import annotations

import collections
import struct
import time

import numpy as np

from ..errors import TensegrityError
from . import net_fdm
from .frames import FOOT, STANDARD_GRAVITY
from .udp import DEFAULT_HOST, bind_udp, resolve, sender_socket

KINDS = ("wrong_size", "wrong_version", "non_finite", "out_of_range", "duplicate", "out_of_order")
_FLOAT_FIELDS = tuple((name, code) for name, code, _, _ in net_fdm.LAYOUT if code in "fd")


def _put(data: bytes, name: str, fmt: str, value, index: int = 0) -> bytes:
    out = bytearray(data)
    struct.pack_into(fmt, out, net_fdm.OFFSETS[name] + index * struct.calcsize(fmt), value)
    return bytes(out)


def _out_of_range(real: bytes, rng: np.random.Generator) -> bytes:
    choice = int(rng.integers(7))
    if choice == 0:  # 25 g along z, in ft/s²
        return _put(real, "a_z_pilot", "!f", -25.0 * STANDARD_GRAVITY / FOOT)
    if choice == 1:
        return _put(real, "phi", "!f", 4.0)
    if choice == 2:
        return _put(real, "theta", "!f", 2.0)
    if choice == 3:  # a roll rate of 30 rad/s
        return _put(_put(real, "phidot", "!f", 30.0), "psidot", "!f", 0.0)
    if choice == 4:
        return _put(real, "altitude", "!d", 1e6)
    if choice == 5:
        return _put(real, "latitude", "!d", 2.0)
    return _put(real, "num_engines", "!I", 5)


def malformed(kind: str, real: bytes, rng: np.random.Generator) -> bytes:
    """A datagram made from the valid packet ``real`` that must be rejected with reason ``kind``."""
    if len(real) != net_fdm.SIZE:
        raise TensegrityError(
            f"the template must be a {net_fdm.SIZE}-byte packet, got {len(real)} bytes"
        )
    if kind == "wrong_size":
        choice = int(rng.integers(4))
        if choice == 0:
            return real[: int(rng.integers(1, net_fdm.SIZE))]
        if choice == 1:
            return real + bytes(rng.integers(0, 256, int(rng.integers(1, 1200)), dtype=np.uint8))
        return real * 2 if choice == 2 else b""
    if kind == "wrong_version":
        return _put(real, "version", "!I", int(rng.choice([23, 25, 0, 2**32 - 1, 24 << 24])))
    if kind == "non_finite":
        name, code = _FLOAT_FIELDS[int(rng.integers(len(_FLOAT_FIELDS)))]
        count = next(n for f, _, n, _ in net_fdm.LAYOUT if f == name)
        value = [float("nan"), float("inf"), float("-inf")][int(rng.integers(3))]
        return _put(real, name, "!" + code, value, int(rng.integers(count)))
    if kind == "out_of_range":
        return _out_of_range(real, rng)
    if kind == "duplicate":
        return real
    if kind == "out_of_order":
        clock = struct.unpack_from("!I", real, net_fdm.OFFSETS["cur_time"])[0]
        if clock == 0:
            raise TensegrityError(
                "an out-of-order packet needs a template whose cur_time is above 0"
            )
        return _put(real, "cur_time", "!I", clock - 1)
    raise TensegrityError(f"unknown kind {kind!r}: choose one of {', '.join(KINDS)}")


class Relay:
    """Forwards datagrams from its own port (127.0.0.1) to ``target``, mixing in malformed ones.

    Parameters
    ----------
    target : (host, port)
        Where the receiver listens.
    every : int
        A malformed datagram follows every ``every``-th forwarded one (0: none).
    kinds : sequence of str
        The kinds injected, in turn (see the module).
    """

    def __init__(
        self,
        target: tuple[str, int],
        *,
        every: int = 5,
        kinds=KINDS,
        seed: int = 0,
        host: str = DEFAULT_HOST,
        port: int = 0,
    ):
        unknown = set(kinds) - set(KINDS)
        if unknown or not kinds:
            raise TensegrityError(f"kinds must be among {', '.join(KINDS)}, got {kinds!r}")
        self.every, self.kinds = int(every), tuple(kinds)
        family, self.target = resolve(*target)
        self._rng = np.random.default_rng(seed)
        self._in = bind_udp(host, port, purpose="relay FGNetFDM")
        self.address = self._in.getsockname()
        self._out = sender_socket(family, self.target)
        self.forwarded = 0  #: real datagrams passed on
        self.muted = 0  #: real datagrams dropped by :meth:`mute`
        self.expected: collections.Counter = collections.Counter()  #: injected datagrams by reason
        self._mute_until = 0.0
        self._turn = 0

    @property
    def port(self) -> int:
        return self.address[1]

    @property
    def injected(self) -> int:
        return sum(self.expected.values())

    def mute(self, seconds: float) -> None:
        """Drop the real stream for ``seconds`` from now (no injection meanwhile either)."""
        self._mute_until = time.monotonic() + float(seconds)

    def pump(self, max_datagrams: int = 1000) -> int:
        """Forward what is pending (non-blocking), injecting as configured; the number forwarded."""
        done = 0
        for _ in range(max_datagrams):
            try:
                data = self._in.recv(65536)
            except (BlockingIOError, InterruptedError):
                break
            if time.monotonic() < self._mute_until:
                self.muted += 1
                continue
            self._out.sendto(data, self.target)
            self.forwarded += 1
            done += 1
            if self.every and self.forwarded % self.every == 0:
                self._inject(data)
        return done

    def _inject(self, real: bytes) -> None:
        kind = self.kinds[self._turn % len(self.kinds)]
        self._turn += 1
        if (
            kind == "out_of_order"
            and struct.unpack_from("!I", real, net_fdm.OFFSETS["cur_time"])[0] == 0
        ):
            return  # no clock to go back from: nothing sent, nothing expected
        self._out.sendto(malformed(kind, real, self._rng), self.target)
        self.expected[kind] += 1

    def close(self) -> None:
        self._in.close()
        self._out.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
