"""`serve --view` on a private Xvfb display, and a served run replayed by `view` and `render`."""

import json
import math
import os
import signal

import numpy as np
import pytest

pytest.importorskip("jsbsim")

from tensegrity_mj.cli import main  # noqa: E402
from tensegrity_mj.live.reference_client import stream_jsbsim  # noqa: E402
from tests.serve_helpers import Server  # noqa: E402
from tests.test_render import decoded, gl  # noqa: E402, F401  (the headless-GL fixture)
from tests.test_viewer import _cli, display  # noqa: E402, F401  (the Xvfb fixture)


@pytest.fixture(scope="module")
def served_with_view(display, tmp_path_factory):  # noqa: F811
    """A served session shown live in the viewer, 3 s of JSBSim's stream then SIGINT: (run file,
    summary). Bounded by the wall clock, not by --duration: software GL competes for the cores."""
    folder = tmp_path_factory.mktemp("served")
    run, js = folder / "live.npz", folder / "live.json"
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env["DISPLAY"] = display
    server = Server("--listen", "127.0.0.1:0", "--view", "-o", run, "--summary-json", js, env=env)
    port = server.ready()
    stream_jsbsim(port, manoeuvre="turn", duration=3.0, realtime=True)
    rc = server.stop(signal.SIGINT)
    assert rc == 0, server.stderr
    return run, json.loads(js.read_text())


@pytest.mark.slow
def test_serve_shows_the_cabin_live(served_with_view):
    _, s = served_with_view
    assert s["ended_by"] == "SIGINT" and s["view"]["frames"] > 0 and not s["view"]["closed_by_user"]
    assert s["packets_accepted"] > 0


@pytest.mark.slow
def test_view_replays_a_served_run(served_with_view, display, tmp_path):  # noqa: F811
    run, s = served_with_view
    res = _cli(["view", str(run), "--close-after", "3", "--no-ui", "--json"], display)
    assert res.returncode == 0, res.stderr
    info = json.loads(res.stdout)
    assert (
        info["kind"] == "run"
        and info["title"] == "live stream, classical cueing replay"
        and info["frames"] > 0
    )
    # replayed at real speed for 3 s of wall time: to its end, or 3 s into it
    assert info["shown_s"] == pytest.approx(min(s["duration_flown"], 3.0), abs=0.1)


@pytest.mark.slow
def test_render_replays_a_served_run(served_with_view, gl, tmp_path):  # noqa: F811
    run, s = served_with_view
    out = tmp_path / "live.mp4"
    assert (
        main(
            ["render", str(run), "-o", str(out), "--fps", "4", "--width", "160", "--height", "120"]
        )
        == 0
    )
    frames = decoded(out)
    # t = 0, 0.25, … to the end: the whole run (a frame every 0.25 s)
    assert len(frames) == math.floor(s["duration_flown"] * 4 + 1e-9) + 1 and frames[0].shape == (
        120,
        160,
        3,
    )
    assert np.isfinite(np.asarray(frames, float)).all()


def test_serve_view_without_a_display_is_refused_before_listening(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    server = Server("--listen", "127.0.0.1:0", "--view", "-o", tmp_path / "x.npz", env=env)
    assert server.wait(timeout=120) == 2 and server.stdout == []
    assert server.stderr.startswith("tensegrity-mj serve: error: no display to open the viewer on")
    assert server.stderr.count("\n") == 1 and list(tmp_path.iterdir()) == []
