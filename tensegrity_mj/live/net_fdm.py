"""FlightGear's ``FGNetFDM`` packet, version 24: parse, validate, pack.

The layout is FlightGear's ``src/Network/net_fdm.hxx`` (public domain), as JSBSim's
``<output type="FLIGHTGEAR">`` and FlightGear's ``--native-fdm`` send it: 408 bytes, network
byte order (big-endian), no padding between fields (every field sits on its own size's
alignment). Byte offsets (:data:`OFFSETS`):

=====  =======================  ========  ========================================================
 byte  field                    wire      here (:class:`FdmPacket`)
=====  =======================  ========  ========================================================
    0  version                  uint32    24 (:data:`VERSION`)
    4  padding                  uint32    kept as sent
    8  longitude, latitude      float64   rad (geodetic)
   24  altitude                 float64   m above sea level
   32  agl                      float32   m above ground
   36  phi, theta, psi          float32   rad: roll, pitch, true heading (3-2-1 Euler, local NED)
   48  alpha, beta              float32   rad
   56  phidot, thetadot, psidot float32   rad/s: **Euler angle rates**, not body rates
   68  vcas                     float32   knots (JSBSim and FlightGear send knots) → m/s
   72  climb_rate               float32   ft/s → m/s
   76  v_north, v_east, v_down  float32   ft/s → m/s (local NED)
   88  v_body_u, _v, _w         float32   ft/s → m/s (body axes)
  100  A_X_pilot, _Y, _Z        float32   ft/s² → m/s²: specific force at the pilot, body axes
                                          x forward, y right, z down (≈ −g along z in level flight)
  112  stall_warning            float32   0–1
  116  slip_deg                 float32   deg → rad (field ``slip``)
  120  num_engines              uint32    ≤ 4
  124  eng_state[4]             uint32    0 off, 1 cranking, 2 running
  140  rpm … oil_px [4] each    float32   as sent: rpm, fuel_flow (gal/h), fuel_px (psi), egt,
                                          cht (°F), mp_osi (inHg), tit, oil_temp (°F), oil_px (psi)
  284  num_tanks                uint32    ≤ 4
  288  fuel_quantity[4]         float32   as sent (the sender's unit)
  304  num_wheels               uint32    ≤ 3
  308  wow[3]                   uint32    weight on wheels
  320  gear_pos, gear_steer,    float32   as sent
       gear_compression [3]
  356  cur_time                 uint32    sender's clock (JSBSim: the constant 1234567890)
  360  warp                     int32     s added to cur_time (JSBSim: 0)
  364  visibility               float32   m
  368  elevator … spoilers (10) float32   normalized surface positions
=====  =======================  ========  ========================================================

:func:`parse` checks, in this order, and raises :class:`~tensegrity_mj.errors.PacketError` with
its ``reason``: ``wrong_size`` (not 408 bytes), ``wrong_version`` (not 24), ``non_finite`` (a NaN
or infinity in any floating-point field), ``out_of_range`` (a count above its array, or a
kinematic field outside :data:`BOUNDS`, or the specific force or body rate beyond
:data:`MAX_SPECIFIC_FORCE` / :data:`MAX_BODY_RATE`). Whether a packet repeats or goes back in
time is a property of the stream, judged by :class:`~tensegrity_mj.live.receiver.StreamChecker`.
"""

from __future__ import annotations

import math
import operator
import struct
from typing import NamedTuple

import numpy as np

from ..errors import PacketError, TensegrityError
from .frames import FOOT, KNOT, STANDARD_GRAVITY, body_rates_321

VERSION = 24
#: what JSBSim sends as cur_time unless told to send its simulation time
JSBSIM_CUR_TIME = 1234567890
MAX_ENGINES, MAX_TANKS, MAX_WHEELS = 4, 4, 3

_FT, _DEG = FOOT, math.pi / 180.0
#: the fields in order: (name, struct code, count, factor from the wire unit to SI or None:
#: kept as sent)
LAYOUT = (
    ("version", "I", 1, None),
    ("padding", "I", 1, None),
    ("longitude", "d", 1, 1.0),
    ("latitude", "d", 1, 1.0),
    ("altitude", "d", 1, 1.0),
    ("agl", "f", 1, 1.0),
    ("phi", "f", 1, 1.0),
    ("theta", "f", 1, 1.0),
    ("psi", "f", 1, 1.0),
    ("alpha", "f", 1, 1.0),
    ("beta", "f", 1, 1.0),
    ("phidot", "f", 1, 1.0),
    ("thetadot", "f", 1, 1.0),
    ("psidot", "f", 1, 1.0),
    ("vcas", "f", 1, KNOT),
    ("climb_rate", "f", 1, _FT),
    ("v_north", "f", 1, _FT),
    ("v_east", "f", 1, _FT),
    ("v_down", "f", 1, _FT),
    ("v_body_u", "f", 1, _FT),
    ("v_body_v", "f", 1, _FT),
    ("v_body_w", "f", 1, _FT),
    ("a_x_pilot", "f", 1, _FT),
    ("a_y_pilot", "f", 1, _FT),
    ("a_z_pilot", "f", 1, _FT),
    ("stall_warning", "f", 1, None),
    ("slip", "f", 1, _DEG),
    ("num_engines", "I", 1, None),
    ("eng_state", "I", MAX_ENGINES, None),
    *(
        (name, "f", MAX_ENGINES, None)
        for name in (
            "rpm",
            "fuel_flow",
            "fuel_px",
            "egt",
            "cht",
            "mp_osi",
            "tit",
            "oil_temp",
            "oil_px",
        )
    ),
    ("num_tanks", "I", 1, None),
    ("fuel_quantity", "f", MAX_TANKS, None),
    ("num_wheels", "I", 1, None),
    ("wow", "I", MAX_WHEELS, None),
    ("gear_pos", "f", MAX_WHEELS, None),
    ("gear_steer", "f", MAX_WHEELS, None),
    ("gear_compression", "f", MAX_WHEELS, None),
    ("cur_time", "I", 1, None),
    ("warp", "i", 1, None),
    ("visibility", "f", 1, None),
    *(
        (name, "f", 1, None)
        for name in (
            "elevator",
            "elevator_trim_tab",
            "left_flap",
            "right_flap",
            "left_aileron",
            "right_aileron",
            "rudder",
            "nose_wheel",
            "speedbrake",
            "spoilers",
        )
    ),
)
_STRUCT = struct.Struct("!" + "".join(f"{n}{c}" for _, c, n, _ in LAYOUT))
SIZE = _STRUCT.size  #: 408
#: byte offset of each field in the packet
OFFSETS = {
    name: struct.calcsize("!" + "".join(f"{n}{c}" for _, c, n, _ in LAYOUT[:i]))
    for i, (name, _, _, _) in enumerate(LAYOUT)
}
#: wire-value indices of the floating-point fields (checked for NaN and infinity)
_FLOAT_INDEX = tuple(
    i for i, code in enumerate(c for _, c, n, _ in LAYOUT for _ in range(n)) if code in "fd"
)
_WIRE_NAMES = tuple(
    name if n == 1 else f"{name}[{k}]" for name, _, n, _ in LAYOUT for k in range(n)
)

_PI32 = float(
    np.float32(math.pi)
)  # π rounded up to float32: what a sender's atan2 result may become
_HALF_PI32 = float(np.float32(math.pi / 2))
_TWO_PI32 = float(np.float32(2 * math.pi))
#: allowed range of each kinematic field, SI (the angles' ranges as float32 can carry them)
BOUNDS = {
    "longitude": (-2 * math.pi, 2 * math.pi),
    "latitude": (-math.pi / 2, math.pi / 2),
    "altitude": (-1000.0, 150_000.0),
    "agl": (-1000.0, 150_000.0),
    "phi": (-_PI32, _PI32),
    "theta": (-_HALF_PI32, _HALF_PI32),
    "psi": (-_PI32, _TWO_PI32),
    "alpha": (-_PI32, _PI32),
    "beta": (-_PI32, _PI32),
    "vcas": (-3000.0, 3000.0),
    "climb_rate": (-3000.0, 3000.0),
    "v_north": (-3000.0, 3000.0),
    "v_east": (-3000.0, 3000.0),
    "v_down": (-3000.0, 3000.0),
    "v_body_u": (-3000.0, 3000.0),
    "v_body_v": (-3000.0, 3000.0),
    "v_body_w": (-3000.0, 3000.0),
}
MAX_SPECIFIC_FORCE = 20.0 * STANDARD_GRAVITY  #: m/s², |A_pilot| (airframes are certified far below)
MAX_BODY_RATE = 20.0  #: rad/s, |(p, q, r)| (3.2 rev/s; aerobatic roll rates reach ~7 rad/s)
_COUNTS = (("num_engines", MAX_ENGINES), ("num_tanks", MAX_TANKS), ("num_wheels", MAX_WHEELS))

REASONS = ("wrong_size", "wrong_version", "non_finite", "out_of_range")


class FdmPacket(NamedTuple):
    """One FGNetFDM v24 packet; kinematic fields in SI (the module's table), the rest as sent."""

    version: int
    padding: int
    longitude: float
    latitude: float
    altitude: float
    agl: float
    phi: float
    theta: float
    psi: float
    alpha: float
    beta: float
    phidot: float
    thetadot: float
    psidot: float
    vcas: float
    climb_rate: float
    v_north: float
    v_east: float
    v_down: float
    v_body_u: float
    v_body_v: float
    v_body_w: float
    a_x_pilot: float
    a_y_pilot: float
    a_z_pilot: float
    stall_warning: float
    slip: float
    num_engines: int
    eng_state: tuple
    rpm: tuple
    fuel_flow: tuple
    fuel_px: tuple
    egt: tuple
    cht: tuple
    mp_osi: tuple
    tit: tuple
    oil_temp: tuple
    oil_px: tuple
    num_tanks: int
    fuel_quantity: tuple
    num_wheels: int
    wow: tuple
    gear_pos: tuple
    gear_steer: tuple
    gear_compression: tuple
    cur_time: int
    warp: int
    visibility: float
    elevator: float
    elevator_trim_tab: float
    left_flap: float
    right_flap: float
    left_aileron: float
    right_aileron: float
    rudder: float
    nose_wheel: float
    speedbrake: float
    spoilers: float

    @property
    def clock(self) -> int:
        """The sender's clock, cur_time + warp (s for FlightGear; JSBSim: a constant by default)."""
        return self.cur_time + self.warp

    def specific_force_frd(self) -> tuple[float, float, float]:
        """Specific force at the pilot (m/s²), body axes x forward, y right, z down."""
        return (self.a_x_pilot, self.a_y_pilot, self.a_z_pilot)

    def body_rates_frd(self) -> tuple[float, float, float]:
        """Body rates (p, q, r), rad/s, from the Euler angle rates (:func:`.body_rates_321`)."""
        return body_rates_321(self.phi, self.theta, self.phidot, self.thetadot, self.psidot)


def blank_packet(**fields) -> FdmPacket:
    """A valid packet at rest (zeros, 1 g specific force, JSBSim's cur_time), ``fields`` set."""
    zero = {name: (0,) * n if n > 1 else 0 for name, _, n, _ in LAYOUT}
    zero.update(version=VERSION, cur_time=JSBSIM_CUR_TIME, a_z_pilot=-STANDARD_GRAVITY)
    unknown = set(fields) - set(zero)
    if unknown:
        raise TensegrityError(f"FGNetFDM has no field(s) {', '.join(sorted(unknown))}")
    zero.update(fields)
    return FdmPacket(**zero)


def _reject(reason: str, message: str):
    raise PacketError(reason, f"FGNetFDM packet rejected ({reason}): {message}")


def _non_finite(wire: tuple) -> None:
    if math.isfinite(sum(_floats_of(wire))):  # fast path; an overflowing sum of finite values
        return  # falls through to the exact check
    for i in _FLOAT_INDEX:
        if not math.isfinite(wire[i]):
            _reject("non_finite", f"{_WIRE_NAMES[i]} = {wire[i]!r}")


def _converter(direction: str):
    """A function of the wire values (``to_si``) or of a packet (``to_wire``), generated from the
    layout once at import, as ``collections.namedtuple`` does: one call per packet, no loop."""
    items, k = [], 0
    for i, (_, _, n, factor) in enumerate(LAYOUT):
        scale = (
            ""
            if factor is None or factor == 1.0
            else ("*" if direction == "to_si" else "/") + repr(factor)
        )
        if direction == "to_si":
            terms = [f"w[{k + j}]{scale}" for j in range(n)]
            items.append(terms[0] if n == 1 else "(" + ", ".join(terms) + ",)")
        else:
            items.extend(
                [f"p[{i}]{scale}"] if n == 1 else [f"p[{i}][{j}]{scale}" for j in range(n)]
            )
        k += n
    if direction == "to_si":
        source = "def to_si(w):\n    return _make((" + ", ".join(items) + ",))\n"
        namespace = {"_make": FdmPacket._make}
    else:
        source = "def to_wire(p):\n    return (" + ", ".join(items) + ",)\n"
        namespace = {}
    exec(source, namespace)  # noqa: S102 -- the source is built from the constant layout above
    return namespace[direction]


_floats_of = operator.itemgetter(*_FLOAT_INDEX)
_to_si = _converter("to_si")
_to_wire = _converter("to_wire")
_BOUND_INDEX = tuple(
    (FdmPacket._fields.index(name), name, lo, hi) for name, (lo, hi) in BOUNDS.items()
)
_COUNT_INDEX = tuple((FdmPacket._fields.index(name), name, most) for name, most in _COUNTS)


def _check_ranges(p: FdmPacket) -> None:
    for i, name, most in _COUNT_INDEX:
        if p[i] > most:
            _reject("out_of_range", f"{name} = {p[i]} above FGNetFDM's {most}")
    for i, name, lo, hi in _BOUND_INDEX:
        if not lo <= p[i] <= hi:
            _reject("out_of_range", f"{name} = {p[i]:.9g} outside [{lo:.9g}, {hi:.9g}] (SI)")
    f = math.sqrt(p.a_x_pilot**2 + p.a_y_pilot**2 + p.a_z_pilot**2)
    if f > MAX_SPECIFIC_FORCE:
        _reject(
            "out_of_range",
            f"specific force |A_pilot| = {f:.6g} m/s^2 above {MAX_SPECIFIC_FORCE:.6g} (20 g)",
        )
    w = math.sqrt(sum(x * x for x in p.body_rates_frd()))
    if not w <= MAX_BODY_RATE:  # also catches an overflow of huge Euler rates
        _reject("out_of_range", f"body rate |(p, q, r)| = {w:.6g} rad/s above {MAX_BODY_RATE:g}")


def parse(data) -> FdmPacket:
    """The packet in ``data`` (bytes-like), checked; raises :class:`PacketError` (the module)."""
    if len(data) != SIZE:
        _reject("wrong_size", f"{len(data)} bytes, FGNetFDM v{VERSION} has {SIZE}")
    wire = _STRUCT.unpack(data)
    if wire[0] != VERSION:
        _reject("wrong_version", f"version {wire[0]}, expected {VERSION}")
    _non_finite(wire)
    packet = _to_si(wire)
    _check_ranges(packet)
    return packet


def pack(packet: FdmPacket) -> bytes:
    """The 408 bytes of ``packet`` (SI values back in the wire units, rounded to float32)."""
    try:
        return _STRUCT.pack(*_to_wire(packet))
    except (struct.error, OverflowError, TypeError, IndexError) as exc:
        raise TensegrityError(f"cannot pack FGNetFDM packet: {exc}") from None
