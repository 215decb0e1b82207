"""`tensegrity-mj serve` end to end: JSBSim's own FlightGear output (paced, 127.0.0.1) as client.

Each test runs the server as a child process, as a user would (the ready line, SIGINT or
SIGTERM, the exit status, the files), and reads back what it wrote. Every socket is on 127.0.0.1,
every stream bounded in time; nothing here asserts a latency or a count of late steps (the machine
that runs the tests may be busy): those are measured in ``benchmarks/run.py``.
"""

import json
import math
import signal
import socket
import threading
import time

import numpy as np
import pytest

pytest.importorskip("jsbsim")

from tensegrity_mj.live.command_stream import CommandReceiver  # noqa: E402
from tensegrity_mj.live.injector import Relay  # noqa: E402
from tensegrity_mj.live.reference_client import stream_jsbsim  # noqa: E402
from tensegrity_mj.live.server import FADE_S  # noqa: E402
from tensegrity_mj.outputs.inputs import FLY_ARRAYS, load_recorded  # noqa: E402
from tests.serve_helpers import Server, collect_commands, free_port  # noqa: E402

FLY_KEYS = (
    "duration_flown",
    "completed",
    "stopped_reason",
    "slack_events",
    "min_tension",
    "min_bar_distance",
    "workspace_use",
    "perceived",
    "solve_time_max_s",
)
STREAM_KEYS = (
    "packets_received",
    "packets_rejected",
    "rejected_by_reason",
    "packets_out_of_order",
    "stream_gaps",
    "latency_ms",
    "late_steps",
    "duration_flown",
)
NEUTRAL = np.array([0.0, 0.0, 9.81, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def platform():
    """The paper's cabin set up as the server sets it up (deterministic: the same workspace)."""
    from tensegrity_mj.control import ACTIVE_SADDLES
    from tensegrity_mj.live.server import build_platform
    from tensegrity_mj.model.design import Design

    return build_platform(Design.paper(), "mujoco", ACTIVE_SADDLES)


def _replayed_desired(platform, stimulus):
    """The classical washout of the recorded stimulus rows, offline: (q^d, q̇^d, q̈^d) per row."""
    from tensegrity_mj.flight.cueing import ClassicalWashout

    ws = platform.workspace
    wash = ClassicalWashout(ws, platform.plant.dt)
    rows = [ws.to_paper(*wash.update(s)) for s in stimulus]  # row by row, as the server maps them
    return tuple(np.array([r[i] for r in rows]) for i in range(3)), wash


@pytest.mark.slow
def test_jsbsim_stream_with_malformed_packets_stopped_by_sigint(tmp_path, platform):
    run, js = tmp_path / "live.npz", tmp_path / "live.json"
    commands, done = [], threading.Event()
    with CommandReceiver(port=0) as winch:
        reader = collect_commands(winch, done, commands)
        server = Server(
            "--listen",
            "127.0.0.1:0",
            "-o",
            run,
            "--summary-json",
            js,
            "--command-out",
            f"127.0.0.1:{winch.port}",
        )
        port = server.ready()
        with Relay(("127.0.0.1", port), every=4, seed=3) as relay:
            report = stream_jsbsim(
                relay.port,
                aircraft="c172p",
                manoeuvre="turn",
                duration=3.0,
                realtime=True,
                on_step=lambda k, plane, reading: relay.pump(),
            )
            relay.pump()
            time.sleep(0.3)  # the server's next steps drain what is still in its socket
            rc = server.stop(signal.SIGINT)
        done.set()
        reader.join(timeout=60)
    assert rc == 0, server.stderr
    assert server.stdout[0] == f"listening on udp://127.0.0.1:{port}\n"
    assert "Traceback" not in server.stderr
    s = json.loads(js.read_text())
    assert all(k in s for k in FLY_KEYS + STREAM_KEYS)
    assert s["ended_by"] == "SIGINT" and s["completed"] and s["stopped_reason"] is None
    # exact counts: every real datagram accepted, every malformed one rejected for its own reason
    assert report.jsbsim_errors == 0 and relay.forwarded == report.steps // 2 and relay.injected > 0
    assert s["packets_received"] == relay.forwarded + relay.injected
    assert s["packets_accepted"] == relay.forwarded and s["packets_rejected"] == relay.injected
    assert s["rejected_by_reason"] == {k: relay.expected.get(k, 0) for k in s["rejected_by_reason"]}
    assert (
        s["packets_out_of_order"] == relay.expected["out_of_order"] > 0
    )  # JSBSim's constant clock, one back
    lat = s["latency_ms"]
    assert 0 < lat["count"] <= relay.forwarded and 0 < lat["p50"] <= lat["p99"] <= lat["max"] * (
        1 + 1e-12
    )
    assert isinstance(s["late_steps"], int) and 0 <= s["late_steps"] <= s["steps"]

    rec = load_recorded(run)  # what render and view read
    a = rec.arrays
    n = s["steps"]
    assert rec.is_fly and len(a["t"]) == n and s["record"]["rows_recorded"] == n
    np.testing.assert_array_equal(
        a["t"], s["dt"] * np.arange(n)
    )  # one row per control step, t_k = k dt
    assert s["duration_flown"] == pytest.approx((n - 1) * s["dt"], abs=1e-9)
    assert all(a[k].shape == (len(a["sample_t"]), 6) for k in FLY_ARRAYS)

    # every command datagram the winch got is a row of the run file, bit for bit
    assert s["command_out"]["sent"] == n and s["command_out"]["send_errors"] == 0
    np.testing.assert_array_equal(a["command_sequence"], np.arange(n))
    assert len(commands) == n and winch.rejected == {}
    for d in commands:
        i = d.sequence
        assert d.plant_time == a["t"][i] and d.send_time == a["command_send_time"][i]
        np.testing.assert_array_equal(d.rest_lengths, a["rest_lengths"][i])
        np.testing.assert_array_equal(d.rest_length_rates, a["rest_length_rates"][i])
        np.testing.assert_array_equal(d.tensions, a["tensions"][i])
    np.testing.assert_array_equal(
        a["rest_length_rates"][1:], np.diff(a["rest_lengths"], axis=0) / s["dt"]
    )

    # the cueing flown is the classical washout of the stimulus recorded, causally, row by row: the
    # same operations on the same numbers, so the same bits
    (q, qd, qdd), _ = _replayed_desired(platform, a["stimulus"])
    np.testing.assert_array_equal(a["q_des"], q)
    np.testing.assert_array_equal(a["qd_des"], qd)
    np.testing.assert_array_equal(a["qdd_des"], qdd)
    assert np.abs(a["stimulus"] - NEUTRAL).max() > 1e-3  # the turn was felt

    # the perceived metrics are fly's on the signals recorded (vestibular states carried chunk to
    # chunk: the same recursion, so the signals agree to the rounding of the output products, ~1e-15
    # relative)
    from tensegrity_mj.flight import fidelity as fd

    metrics, sim_p, air_p = fd.perceived_metrics(
        a["simulator_stimulus"], a["aircraft_stimulus"], s["record"]["sample_period"]
    )
    np.testing.assert_allclose(a["simulator_perceived"], sim_p, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(a["aircraft_perceived"], air_p, rtol=1e-12, atol=1e-14)
    for name, m in metrics.items():
        assert s["perceived"][name]["rmse"] == pytest.approx(m["rmse"], rel=1e-9, abs=1e-15)


@pytest.mark.slow
def test_a_stream_that_stops_washes_out_to_neutral_and_goes_on(tmp_path, platform):
    run, js = tmp_path / "gap.npz", tmp_path / "gap.json"
    with CommandReceiver(port=0) as winch:
        commands, done = [], threading.Event()
        reader = collect_commands(winch, done, commands)
        server = Server(
            "--listen",
            "127.0.0.1:0",
            "-o",
            run,
            "--summary-json",
            js,
            "--command-out",
            f"127.0.0.1:{winch.port}",
        )
        port = server.ready()
        stream_jsbsim(port, manoeuvre="turn", duration=2.5, realtime=True)
        time.sleep(0.5 + 0.2)  # the gap opens 0.5 s after the last packet
        opened = _plant_time(commands)
        deadline = time.monotonic() + 240
        while _plant_time(commands) < opened + FADE_S + 1.0 and time.monotonic() < deadline:
            time.sleep(
                0.2
            )  # the fade and a second of washout, in plant time (the machine may be slow)
        stream_jsbsim(port, manoeuvre="elevator", duration=1.5, realtime=True)
        time.sleep(0.3)
        rc = server.stop(signal.SIGINT)
        done.set()
        reader.join(timeout=60)
    assert rc == 0, server.stderr
    s = json.loads(js.read_text())
    (gap,) = [g for g in s["stream_gaps"] if g["end"] is not None]
    assert gap["duration"] >= 0.5 + 0.2 and s["stream_gap_count"] in (
        1,
        2,
    )  # a second may open at the end
    a = load_recorded(run).arrays
    in_gap = a["in_gap"]
    start = int(np.argmax(in_gap))
    end = start + int(np.argmin(in_gap[start:]))  # the first row after the gap
    assert start > 0 and end > start and not in_gap[end:].all()
    w, stim, dt = a["stimulus_weight"], a["stimulus"], s["dt"]
    # the fade: w = (1 − cos πp)/2 with p moving by dt/FADE_S a step, so |Δw| ≤ (π/2) dt/FADE_S (+
    # rounding); down to 0 in FADE_S/dt steps, then the cueing's input is exactly the neutral
    # stimulus
    steps_to_zero = int(math.ceil(FADE_S / dt))
    fade = w[start - 1 : end]
    assert np.all(np.diff(fade) <= 0) and np.abs(
        np.diff(fade)
    ).max() <= math.pi / 2 * dt / FADE_S * (1 + 1e-9)
    assert end - start > steps_to_zero and np.all(w[start + steps_to_zero : end] == 0.0)
    np.testing.assert_array_equal(
        stim[start + steps_to_zero : end], np.tile(NEUTRAL, (end - start - steps_to_zero, 1))
    )
    held = (
        stim[start - 1] - NEUTRAL
    )  # the last packet's, held through the gap: the input ramps, no step
    np.testing.assert_allclose(
        stim[start:end],
        NEUTRAL + w[start:end, None] / w[start - 1] * held,
        rtol=0,
        atol=1e-12 * np.abs(stim).max(),
    )
    # the cabin follows the washout of that input (replayed offline bit for bit), and the washout
    # brings a cabin fed the neutral stimulus back to q_g: from the gap's last state, 40 s more of
    # it leave e^(−ω_b·40) ≈ 5e-5 of the excursion (slowest pole ω_b = 0.1 ω_n ≥ 0.2468 rad/s),
    # below 1e-3 of the peak with a factor 20 for the mode's weight (the tilt and rotation loops
    # settle within seconds)
    (q, _, _), wash = _replayed_desired(platform, stim[:end])
    np.testing.assert_array_equal(a["q_des"][:end], q)
    peak = np.abs(a["q_des"] - platform.q_g).max()
    for _ in range(int(40.0 / dt)):
        c, cd, cdd = wash.update(NEUTRAL)
    assert np.abs(c).max() <= 1e-3 * peak and peak > 0
    # and it goes on: packets after the gap are flown (the fade back in, until the stream ends)
    after = w[end : end + int(np.argmax(in_gap[end:])) if in_gap[end:].any() else None]
    assert after[-1] > 0 and np.all(np.diff(after) >= 0) and s["packets_accepted"] > 0


def _plant_time(commands) -> float:
    return commands[-1].plant_time if commands else 0.0


@pytest.mark.slow
def test_a_second_server_on_the_same_port_is_refused_in_one_line(tmp_path):
    first = Server("--listen", "127.0.0.1:0", "-o", tmp_path / "a.npz")
    port = first.ready()
    second = Server("--listen", f"127.0.0.1:{port}", "-o", tmp_path / "b.npz")
    assert second.wait(timeout=120) == 2
    assert second.stdout == [] and second.stderr.count("\n") == 1
    assert second.stderr == (
        f"tensegrity-mj serve: error: cannot listen for FGNetFDM on udp://127.0.0.1:{port}: "
        "the port is already in use (is another server running?)\n"
    )
    assert first.stop(signal.SIGTERM) == 0, first.stderr
    s = json.loads(str(np.load(tmp_path / "a.npz")["summary_json"]))
    assert (
        s["ended_by"] == "SIGTERM" and s["packets_received"] == 0 and s["latency_ms"]["count"] == 0
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npz"]  # the refused one left nothing


def test_bad_requests_are_refused_before_listening(tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        # the port is held here: a server that tried to listen would say so; each says what is wrong
        # first
        taken.bind(("127.0.0.1", 0))
        port = taken.getsockname()[1]
        for args, message in (
            (("-o", "/proc/serve.npz"), "cannot write output '/proc/serve.npz'"),
            (("-o", tmp_path / "x.csv"), "must end in .npz"),
            (
                ("-o", tmp_path / "x.npz", "--active", "1,2,3"),
                "--active must be six distinct tendon numbers",
            ),
            (("-o", tmp_path / "x.npz", "--command-out", "127.0.0.1:0"), "needs a port"),
            (("-o", tmp_path / "x.npz", "--cueing", "none"), "invalid choice: 'none'"),
            (("-o", tmp_path / "x.npz", "--duration", "-1"), "positive, finite number of seconds"),
        ):
            server = Server("--listen", f"127.0.0.1:{port}", *args)
            assert server.wait(timeout=120) == 2, (args, server.stderr)
            assert (
                server.stdout == [] and server.stderr.count("\n") == 1 and message in server.stderr
            ), server.stderr
            assert server.stderr.startswith("tensegrity-mj serve: error: ")
    assert list(tmp_path.iterdir()) == []
    port = free_port()
    # another interface than the loopback is taken only when named, with a warning; this one is not
    # on this host (TEST-NET-1), so nothing listens: the warning, then the one-line error
    server = Server("--listen", f"192.0.2.1:{port}", "-o", tmp_path / "x.npz")
    assert server.wait(timeout=120) == 2 and server.stdout == []
    warning, error = server.stderr.splitlines()
    assert "non-loopback interface" in warning and error.startswith(
        "tensegrity-mj serve: error: cannot listen for FGNetFDM on udp://192.0.2.1:"
    )


@pytest.mark.slow
def test_mpc_cueing_on_a_short_stream_stops_at_its_duration(tmp_path):
    run, js = tmp_path / "mpc.npz", tmp_path / "mpc.json"
    server = Server(
        "--listen",
        "127.0.0.1:0",
        "--cueing",
        "mpc",
        "--duration",
        "2.5",
        "--record-seconds",
        "1",
        "-o",
        run,
        "--summary-json",
        js,
    )
    port = server.ready()
    stop = threading.Event()
    client = threading.Thread(
        target=stream_jsbsim,
        args=(port,),
        daemon=True,
        kwargs=dict(manoeuvre="turn", duration=60.0, realtime=True, stop=stop),
    )
    client.start()
    rc = server.wait(timeout=600)  # it stops on its own after 2.5 s of plant time
    stop.set()
    client.join(timeout=60)
    assert rc == 0, server.stderr
    s = json.loads(js.read_text())
    assert s["ended_by"] == "duration" and s["completed"] and s["steps"] == 2501
    assert s["duration_flown"] == pytest.approx(2.5, abs=1e-9)
    info = s["cueing_info"]
    # an update every 40 ms of plant time (the first before the stream), each planned 20 ms ahead
    assert (
        info["algorithm"] == "mpc"
        and info["updates"] == 1 + 2500 // 40
        and info["budget_s"] == 0.02
    )
    assert sum(info["solver_status"].values()) == info["updates"] and s["solve_time_max_s"] > 0
    assert s["latency_ms"]["count"] > 0 and s["packets_accepted"] > 0
    # the run file is the window: the latest second at the full rate, t = 1.501 … 2.5 s
    a = load_recorded(run).arrays
    assert s["record"]["rows_recorded"] == 1000 == len(a["t"])
    np.testing.assert_allclose(a["t"], 0.001 * np.arange(1501, 2501), rtol=0, atol=1e-12)
    assert np.all(np.isfinite(a["q_des"])) and np.abs(a["q_des"] - a["q_des"][0]).max() > 0


def test_the_api_serves_the_analytic_plant_at_rest_until_its_duration(tmp_path):
    # no stream: the cabin waits at neutral; 0.2 s of plant time, then it stops on its own
    from tensegrity_mj.live.server import ServeOptions, serve

    lines = []
    s = serve(
        ServeOptions(listen="127.0.0.1:0", backend="analytic", duration=0.2),
        tmp_path / "a.npz",
        tmp_path / "a.json",
        ready=lines.append,
    )
    assert len(lines) == 1 and lines[0].startswith("listening on udp://127.0.0.1:")
    assert s == json.loads((tmp_path / "a.json").read_text())
    assert s["backend"] == "analytic" and s["ended_by"] == "duration" and s["completed"]
    assert s["steps"] == 201 and s["duration_flown"] == pytest.approx(0.2, abs=1e-12)
    assert (
        s["packets_received"] == 0 and s["latency_ms"]["count"] == 0 and s["stream_gap_count"] == 0
    )
    a = load_recorded(tmp_path / "a.npz").arrays
    np.testing.assert_array_equal(a["stimulus"], np.tile(NEUTRAL, (201, 1)))
    assert np.all(a["stimulus_weight"] == 0.0) and np.all(np.isnan(a["packet_age"]))
    q_g = a["q_g"]
    np.testing.assert_array_equal(
        a["q_des"], np.tile(q_g, (201, 1))
    )  # the washout of nothing is nothing
    # at rest in its own equilibrium and commanded to stay there: only round-off moves it
    assert np.abs(a["q"] - q_g).max() < 1e-9 and np.all(a["command_sequence"] == -1)
