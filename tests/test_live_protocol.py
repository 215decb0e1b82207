"""FGNetFDM v24 and the command datagram: layout, units, validation, fuzzing; kinematics; streams.

No sockets here (tests/test_live_receiver.py has them). The byte offsets below are written out
from FlightGear's net_fdm.hxx field list (4-byte uint32 and float, 8-byte double, no padding),
independently of the module's layout table.
"""

import math
import struct

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from tensegrity_mj.errors import PacketError, TensegrityError
from tensegrity_mj.live import command_stream as cs
from tensegrity_mj.live import net_fdm as nf
from tensegrity_mj.live.frames import FOOT, KNOT, body_rates_321, euler_rates_321
from tensegrity_mj.live.latency import LatencyHistogram
from tensegrity_mj.live.receiver import GapTracker, StreamChecker
from tensegrity_mj.live.stimulus import StimulusHold, stimulus_of

F32 = 2.0**-24  # float32 round-to-nearest: relative error of one rounding (normal numbers)

HEADER_OFFSETS = {
    "version": 0, "padding": 4, "longitude": 8, "latitude": 16, "altitude": 24, "agl": 32,
    "phi": 36, "theta": 40, "psi": 44, "alpha": 48, "beta": 52, "phidot": 56, "thetadot": 60,
    "psidot": 64, "vcas": 68, "climb_rate": 72, "v_north": 76, "v_east": 80, "v_down": 84,
    "v_body_u": 88, "v_body_v": 92, "v_body_w": 96, "a_x_pilot": 100, "a_y_pilot": 104,
    "a_z_pilot": 108, "stall_warning": 112, "slip": 116, "num_engines": 120, "eng_state": 124,
    "rpm": 140, "fuel_flow": 156, "fuel_px": 172, "egt": 188, "cht": 204, "mp_osi": 220,
    "tit": 236, "oil_temp": 252, "oil_px": 268, "num_tanks": 284, "fuel_quantity": 288,
    "num_wheels": 304, "wow": 308, "gear_pos": 320, "gear_steer": 332, "gear_compression": 344,
    "cur_time": 356, "warp": 360, "visibility": 364, "elevator": 368, "elevator_trim_tab": 372,
    "left_flap": 376, "right_flap": 380, "left_aileron": 384, "right_aileron": 388,
    "rudder": 392, "nose_wheel": 396, "speedbrake": 400, "spoilers": 404,
}  # fmt: skip


def wire_packet(**values) -> bytearray:
    """408 bytes written field by field at HEADER_OFFSETS (big-endian), zeros elsewhere."""
    data = bytearray(408)
    struct.pack_into("!I", data, 0, 24)
    for name, value in values.items():
        code = "d" if name in ("longitude", "latitude", "altitude") else "f"
        code = "I" if name in ("version", "num_engines", "num_wheels", "cur_time") else code
        struct.pack_into("!" + code, data, HEADER_OFFSETS[name], value)
    return data


# ----------------------------------------------------------------------------- layout and units
def test_layout_matches_net_fdm_hxx():
    assert nf.SIZE == 408
    assert nf.OFFSETS == HEADER_OFFSETS


def test_fields_land_in_si_from_their_bytes():
    data = wire_packet(
        altitude=1234.5, phi=0.25, theta=-0.125, psi=6.0, phidot=0.5, vcas=100.0,
        climb_rate=-10.0, v_north=200.0, a_x_pilot=1.5, a_y_pilot=-0.5, a_z_pilot=-32.0,
        cur_time=1234567890,
    )  # fmt: skip
    struct.pack_into("!i", data, 360, -7)  # warp
    struct.pack_into("!f", data, 116, 2.0)  # slip_deg
    p = nf.parse(bytes(data))
    assert (p.version, p.cur_time, p.warp, p.clock) == (24, 1234567890, -7, 1234567883)
    assert p.altitude == 1234.5 and (p.phi, p.theta, p.psi, p.phidot) == (0.25, -0.125, 6.0, 0.5)
    # 100 kt, −10 ft/s, 200 ft/s, −32 ft/s² in SI (the float32 values are exact: one product)
    assert p.vcas == 100.0 * KNOT and p.climb_rate == -10.0 * FOOT and p.v_north == 200.0 * FOOT
    assert p.specific_force_frd() == (1.5 * FOOT, -0.5 * FOOT, -32.0 * FOOT)
    assert p.slip == math.radians(2.0)


def test_pack_parse_round_trip_is_byte_exact():
    data = bytes(
        wire_packet(
            latitude=0.7,
            longitude=-2.1,
            altitude=3000.0,
            phi=0.1,
            theta=0.05,
            psi=3.0,
            phidot=0.01,
            thetadot=-0.02,
            psidot=0.03,
            a_z_pilot=-31.9,
            num_engines=2,
            cur_time=7,
        )
    )
    assert nf.pack(nf.parse(data)) == data
    p = nf.blank_packet(phi=0.5, eng_state=(2, 2, 0, 0))
    assert nf.parse(nf.pack(p)).eng_state == (2, 2, 0, 0)
    with pytest.raises(TensegrityError, match="no field"):
        nf.blank_packet(roll=1.0)
    with pytest.raises(TensegrityError, match="cannot pack"):
        nf.pack(nf.blank_packet(num_engines=-1))


# ----------------------------------------------------------------------------- rejections
@pytest.mark.parametrize(
    "data, reason, message",
    [
        (bytes(407), "wrong_size", r"407 bytes, FGNetFDM v24 has 408"),
        (bytes(409), "wrong_size", r"409 bytes"),
        (b"", "wrong_size", r"0 bytes"),
        (bytes(wire_packet(version=25)), "wrong_version", r"version 25, expected 24"),
        (bytes(wire_packet(version=24 << 24)), "wrong_version", r"version 402653184"),
        (bytes(wire_packet(phi=math.nan)), "non_finite", r"phi = nan"),
        (bytes(wire_packet(altitude=-math.inf)), "non_finite", r"altitude = -inf"),
        (bytes(wire_packet(spoilers=math.inf)), "non_finite", r"spoilers = inf"),
        (bytes(wire_packet(theta=1.6)), "out_of_range", r"theta = 1\.6"),
        (bytes(wire_packet(phi=3.2)), "out_of_range", r"phi = 3\.2"),
        (bytes(wire_packet(latitude=1.6)), "out_of_range", r"latitude"),
        (bytes(wire_packet(altitude=2e5)), "out_of_range", r"altitude = 200000"),
        (bytes(wire_packet(v_down=-1e4)), "out_of_range", r"v_down"),
        (bytes(wire_packet(num_engines=5)), "out_of_range", r"num_engines = 5 above FGNetFDM's 4"),
        (bytes(wire_packet(num_wheels=4)), "out_of_range", r"num_wheels = 4"),
        (bytes(wire_packet(a_z_pilot=-21 * 32.174)), "out_of_range", r"specific force"),
        (bytes(wire_packet(phidot=25.0)), "out_of_range", r"body rate"),
        (bytes(wire_packet(psidot=3e38)), "out_of_range", r"body rate"),
    ],
)
def test_each_rejection_has_its_reason(data, reason, message):
    with pytest.raises(
        PacketError, match=r"FGNetFDM packet rejected \(" + reason + r"\): " + message
    ) as e:
        nf.parse(data)
    assert e.value.reason == reason


def test_bounds_accept_their_edges():
    # π, π/2 and 2π as a sender's float32 rounds them (upward) are still in range
    pi32, half32, two32 = (float(np.float32(x)) for x in (math.pi, math.pi / 2, 2 * math.pi))
    assert pi32 > math.pi and two32 > 2 * math.pi
    nf.parse(bytes(wire_packet(phi=-pi32, theta=half32, psi=two32)))
    nf.parse(bytes(wire_packet(psi=-pi32, alpha=pi32, beta=-pi32)))
    # just below 20 g and 20 rad/s
    nf.parse(bytes(wire_packet(a_z_pilot=float(np.float32(-19.9999 * 9.80665 / FOOT)))))
    nf.parse(bytes(wire_packet(phidot=19.999)))


# ----------------------------------------------------------------------------- fuzzing
def _is_valid(p: nf.FdmPacket) -> bool:
    values = [v for f in p for v in (f if isinstance(f, tuple) else (f,))]
    finite = all(math.isfinite(v) for v in values)
    bounded = all(lo <= getattr(p, k) <= hi for k, (lo, hi) in nf.BOUNDS.items())
    force = math.hypot(*p.specific_force_frd()) <= nf.MAX_SPECIFIC_FORCE
    rate = math.hypot(*p.body_rates_frd()) <= nf.MAX_BODY_RATE
    counts = p.num_engines <= 4 and p.num_tanks <= 4 and p.num_wheels <= 3
    return finite and bounded and force and rate and counts


def _parse_or_reject(data: bytes):
    try:
        p = nf.parse(data)
    except PacketError as exc:
        assert exc.reason in nf.REASONS
        return None
    assert _is_valid(p)
    assert nf.pack(p) == data  # what is accepted is exactly what was sent
    return p


@given(st.binary(min_size=0, max_size=900))
def test_fuzz_random_bytes(data):
    _parse_or_reject(data)


@given(st.binary(min_size=404, max_size=404))
def test_fuzz_random_bytes_with_the_right_size_and_version(tail):
    _parse_or_reject(struct.pack("!I", 24) + tail)


_CODES = [c for _, c, n, _ in nf.LAYOUT for _ in range(n)]
_ANY = {"f": st.floats(width=32), "d": st.floats(), "i": st.integers(-(2**31), 2**31 - 1),
        "I": st.integers(0, 2**32 - 1)}  # fmt: skip


@st.composite
def _wire_values(draw):
    """Raw wire values: every field inside the flight envelope's scale (floats in ±3, doubles in
    ±1.5, counts 0–5, version 24 nine times in ten), then up to three fields anything at all
    (NaN, ±inf, huge, any integer)."""
    n_f, n_d = _CODES.count("f"), _CODES.count("d")
    floats = iter(draw(st.lists(st.floats(-3.0, 3.0, width=32), min_size=n_f, max_size=n_f)))
    doubles = iter(draw(st.lists(st.floats(-1.5, 1.5), min_size=n_d, max_size=n_d)))
    n_i = len(_CODES) - n_f - n_d
    counts = iter(draw(st.lists(st.integers(0, 5), min_size=n_i, max_size=n_i)))
    wire = [
        next(floats) if c == "f" else next(doubles) if c == "d" else next(counts) for c in _CODES
    ]
    wire[0] = draw(st.sampled_from([24] * 9 + [25]))
    for _ in range(draw(st.integers(0, 3))):
        i = draw(st.integers(0, len(wire) - 1))
        wire[i] = draw(_ANY[_CODES[i]])
    return wire


@given(_wire_values())
def test_fuzz_random_field_values(wire):
    data = struct.pack("!" + "".join(_CODES), *wire)
    p = _parse_or_reject(data)
    if p is None and wire[0] == 24:  # rejected beyond the version: for a value, not the framing
        with pytest.raises(PacketError) as e:
            nf.parse(data)
        assert e.value.reason in ("non_finite", "out_of_range", "wrong_version")


# ----------------------------------------------------------------------------- kinematics
@given(st.floats(-math.pi, math.pi), st.floats(-1.5, 1.5), st.tuples(*[st.floats(-5, 5)] * 3))
def test_body_rates_invert_jsbsims_euler_rates(phi, theta, pqr):
    back = body_rates_321(phi, theta, *euler_rates_321(phi, theta, *pqr))
    # two maps of condition ≤ 1/cos θ (≤ 15 at |θ| ≤ 1.5), each a few roundings of 2^-52
    tol = 16 * 2.0**-52 / math.cos(theta) * (1 + sum(map(abs, pqr)))
    assert np.allclose(back, pqr, rtol=0, atol=tol)


def test_body_rates_in_simple_attitudes():
    assert body_rates_321(0.0, 0.0, 0.1, 0.2, 0.3) == (0.1, 0.2, 0.3)  # level: rates coincide
    # banked 90° right, a heading rate shows as a pitch rate: q = ψ̇
    p, q, r = body_rates_321(math.pi / 2, 0.0, 0.0, 0.0, 0.3)
    assert (p, q) == (0.0, 0.3) and abs(r) < 1e-16
    # pitched up 30°, a heading rate has a roll part p = −ψ̇ sin θ
    p, q, r = body_rates_321(0.0, math.radians(30), 0.0, 0.0, 0.2)
    assert math.isclose(p, -0.1, rel_tol=1e-15) and math.isclose(
        r, 0.2 * math.cos(math.radians(30))
    )


# ----------------------------------------------------------------------------- stimulus
def test_stimulus_is_in_the_pilot_frame():
    p = nf.blank_packet(
        a_x_pilot=1.0,
        a_y_pilot=2.0,
        a_z_pilot=-9.0,
        phidot=0.1,
        thetadot=0.2,
        psidot=0.3,
        phi=0.0,
        theta=0.0,
        psi=1.0,
        v_north=5.0,
        num_wheels=3,
        wow=(0, 1, 0),
    )
    s = stimulus_of(p, 42)
    # FRD → forward, left, up: y and z flip; level attitude: body rates = Euler rates
    assert s.specific_force.tolist() == [1.0, -2.0, 9.0]
    assert s.angular_velocity.tolist() == [0.1, -0.2, -0.3]
    assert s.attitude.tolist() == [0.0, 0.0, 1.0] and s.velocity_ned.tolist() == [5.0, 0.0, 0.0]
    assert s.on_ground and s.arrival_ns == 42
    assert not stimulus_of(nf.blank_packet(wow=(1, 0, 0), num_wheels=0)).on_ground


def _received(packet, arrival_ns):
    from tensegrity_mj.live.receiver import Received

    return Received(packet, nf.pack(packet), arrival_ns, arrival_ns, ("127.0.0.1", 1))


def test_hold_is_trim_relative_like_aircraft_motion():
    hold = StimulusHold(gravity=9.81)
    assert hold.vector().tolist() == [0, 0, 9.81, 0, 0, 0] and hold.take_fresh() is None
    first = nf.blank_packet(a_x_pilot=0.5, a_z_pilot=-9.7)
    hold.update([_received(first, 10)])
    assert hold.vector().tolist() == [0, 0, 9.81, 0, 0, 0]  # f − f(0) + g at the reference
    later = nf.blank_packet(a_x_pilot=1.5, a_z_pilot=-10.7, phidot=0.25)
    hold.update([_received(later, 20), _received(first._replace(phidot=0.5), 30)])
    assert hold.latest.arrival_ns == 30  # the newest of a drained batch is held
    assert np.allclose(hold.vector(), [0, 0, 9.81, 0.5, 0, 0], rtol=0, atol=1e-15)
    assert hold.vector(neutral=True).tolist() == [0, 0, 9.81, 0, 0, 0]
    assert hold.take_fresh() == 30 and hold.take_fresh() is None  # one latency per packet
    assert not hold.update([])
    hold.reset_reference()
    hold.update(_received(later, 40))
    assert np.allclose(hold.vector()[:3], [0, 0, 9.81], rtol=0, atol=0)


def test_hold_unwraps_the_heading():
    hold = StimulusHold()
    seen = []
    for k, psi in enumerate([6.2, 6.28, 0.01, 0.1, 6.25]):  # north crossed turning right, then back
        hold.update(_received(nf.blank_packet(psi=psi), k))
        seen.append(hold.latest.attitude[2])
    expected = [6.2, 6.28, 0.01 + 2 * math.pi, 0.1 + 2 * math.pi, 6.25]
    assert np.allclose(seen, expected, rtol=0, atol=1e-12)  # a few roundings of 2π
    hold.update([_received(nf.blank_packet(psi=p), 9) for p in (0.5, 1.0, 1.5)])  # a batch too
    assert math.isclose(hold.latest.attitude[2], 1.5 + 2 * math.pi, rel_tol=1e-12)


# ----------------------------------------------------------------------------- stream logic
def test_duplicates_within_the_window():
    c = StreamChecker(window=2)
    a, b, d = (nf.pack(nf.blank_packet(latitude=x)) for x in (0.1, 0.2, 0.3))
    for data in (a, b):
        c.check(nf.parse(data), data)
    with pytest.raises(PacketError, match="duplicate") as e:
        c.check(nf.parse(a), a)  # a repeat with another packet between: still caught
    assert e.value.reason == "duplicate"
    c.check(nf.parse(d), d)
    c.check(nf.parse(a), a)  # out of the window of 2: accepted again
    assert len(c._recent) == len(c._recent_set) == 2  # bounded


def test_order_is_judged_only_where_the_clock_advances():
    c = StreamChecker(resync_after=3)
    for k in range(5):  # a constant clock (JSBSim's) is never out of order
        p = nf.blank_packet(latitude=k * 1e-6)
        c.check(p, nf.pack(p))
    assert c.out_of_order == 0
    c = StreamChecker(resync_after=3)

    def send(clock, k):
        p = nf.blank_packet(cur_time=clock, latitude=1 + k * 1e-6)
        c.check(p, nf.pack(p))

    send(100, 0)
    send(101, 1)
    with pytest.raises(PacketError, match=r"out_of_order\): sender clock 100 behind 101"):
        send(100, 2)
    send(101, 3)  # equal clocks are in order
    send(102, 4)
    with pytest.raises(PacketError):
        send(5, 5)
    with pytest.raises(PacketError):
        send(6, 6)
    send(7, 7)  # the third behind in a row: the sender restarted its clock
    send(8, 8)
    assert (c.out_of_order, c.clock_resets) == (4, 1)
    p = nf.blank_packet(cur_time=9, warp=-5, latitude=3.0)  # the clock is cur_time + warp = 4
    with pytest.raises(PacketError, match="clock 4 behind 8"):
        c.check(p, nf.pack(p))


def test_gap_tracker():
    s = 1_000_000_000
    g = GapTracker(timeout=0.5, capacity=2)
    assert not g.poll(10 * s)  # no stream yet: no gap
    g.accepted(1 * s)
    assert not g.poll(int(1.499 * s))
    assert g.poll(int(1.5 * s)) and g.count == 1
    assert g.gaps()[0].end is None
    g.accepted(3 * s)  # packets return: the gap is [1, 3] s
    assert [x.as_dict() for x in g.gaps()] == [{"start": 1.0, "end": 3.0, "duration": 2.0}]
    g.accepted(int(3.4 * s))
    g.accepted(int(4.0 * s))  # a silence of 0.6 s nobody polled during is found at arrival
    g.accepted(int(5.0 * s))
    assert g.count == 3 and len(g.closed) == 2  # all counted, the first two kept
    assert [x.start for x in g.closed] == [1.0, 3.4]
    with pytest.raises(TensegrityError, match="gap timeout"):
        GapTracker(timeout=0)


# ----------------------------------------------------------------------------- commands
def test_command_datagram_layout_and_round_trip():
    lengths, rates, tensions = np.linspace(1, 2, 12), np.linspace(-0.1, 0.1, 12), np.arange(12.0)
    data = cs.pack(7, 1.25, 1.7e9, lengths, rates, tensions)
    assert len(data) == cs.SIZE == 320
    assert data[:4] == b"TMJC" and struct.unpack_from("!HHQdd", data, 4) == (1, 12, 7, 1.25, 1.7e9)
    assert struct.unpack_from("!12d", data, 32) == tuple(lengths)
    assert struct.unpack_from("!12d", data, 128) == tuple(rates)
    assert struct.unpack_from("!12d", data, 224) == tuple(tensions)
    d = cs.unpack(data)
    assert (d.sequence, d.plant_time, d.send_time) == (7, 1.25, 1.7e9)
    assert np.array_equal(d.rest_lengths, lengths) and np.array_equal(d.tensions, tensions)
    assert np.array_equal(d.rest_length_rates, rates)


@pytest.mark.parametrize(
    "mutate, reason",
    [
        (lambda b: b[:-1], "wrong_size"),
        (lambda b: b"XXXX" + b[4:], "wrong_magic"),
        (lambda b: b[:4] + struct.pack("!H", 2) + b[6:], "wrong_version"),
        (lambda b: b[:32] + struct.pack("!d", math.nan) + b[40:], "non_finite"),
    ],
)
def test_command_datagram_rejections(mutate, reason):
    data = cs.pack(0, 0.0, 0.0, np.ones(12), np.zeros(12), np.ones(12))
    with pytest.raises(PacketError) as e:
        cs.unpack(mutate(data))
    assert e.value.reason == reason


def test_command_pack_refuses_bad_commands():
    ok = np.ones(12)
    with pytest.raises(TensegrityError, match=r"rest_lengths must have 12 values \(m\)"):
        cs.pack(0, 0.0, 0.0, np.ones(11), ok, ok)
    with pytest.raises(TensegrityError, match="tensions must be finite"):
        cs.pack(0, 0.0, 0.0, ok, ok, np.full(12, np.nan))
    with pytest.raises(TensegrityError, match="sequence"):
        cs.pack(-1, 0.0, 0.0, ok, ok, ok)
    with pytest.raises(TensegrityError, match="plant_time must be a finite"):
        cs.pack(0, math.inf, 0.0, ok, ok, ok)


# ----------------------------------------------------------------------------- latency
@pytest.mark.parametrize("seed", [0, 1])
def test_latency_histogram_bounds_numpys_percentiles(seed):
    x = np.random.default_rng(seed).lognormal(math.log(2e-3), 1.5, 5000)
    h = LatencyHistogram(resolution=0.01)
    for v in x:
        h.add(float(v))
    for p in (1, 50, 99, 99.9, 100):
        true = float(np.percentile(x, p, method="inverted_cdf"))  # nearest rank
        # the bin's upper edge: ≥ the sample, ≤ ρ = 1.01 times it (1e-12: log/exp round-off)
        assert true * (1 - 1e-12) <= h.percentile(p) <= true * 1.01 * (1 + 1e-12)
    s = h.summary_ms()
    assert s["count"] == 5000 and s["max"] == x.max() * 1e3
    assert len(h.counts) < 2000  # fixed memory whatever the count
    assert LatencyHistogram().summary_ms() == {"p50": None, "p99": None, "max": None, "count": 0}
    with pytest.raises(TensegrityError):
        h.add(-1.0)
