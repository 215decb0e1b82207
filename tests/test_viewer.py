"""`tensegrity-mj view`: MuJoCo's interactive viewer on a model, a recorded run and a live flight,
under Xvfb.

Each kind is opened in a real GLFW window on a private Xvfb display, closed after a few
seconds, and its screenshot checked: not blank, and the cabin drawn where the viewer's own
camera puts it (its pixels found by an offscreen segmentation render of the same model,
state and camera).
"""

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tensegrity_mj.outputs.viewer import PlaybackClock

XVFB = shutil.which("Xvfb")
REPO = Path(__file__).resolve().parents[1]


def _cli(args, env_display, timeout=180):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    if env_display:
        env["DISPLAY"] = env_display
    return subprocess.run(
        [sys.executable, "-m", "tensegrity_mj", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
        cwd=REPO,
    )


@pytest.fixture(scope="module")
def display():
    if XVFB is None:
        pytest.skip(
            "Xvfb is not installed (`make test` installs it "
            "with .ci/system-deps.sh; apt-get install xvfb)"
        )
    for n in range(91, 191):
        if os.path.exists(f"/tmp/.X11-unix/X{n}") or os.path.exists(f"/tmp/.X{n}-lock"):
            continue
        proc = subprocess.Popen(
            [XVFB, f":{n}", "-screen", "0", "1280x960x24", "-nolisten", "tcp"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + 15
        while (
            time.monotonic() < deadline
            and proc.poll() is None
            and not os.path.exists(f"/tmp/.X11-unix/X{n}")
        ):
            time.sleep(0.05)
        if proc.poll() is None and os.path.exists(f"/tmp/.X11-unix/X{n}"):
            try:
                yield f":{n}"
            finally:
                proc.terminate()
                proc.wait(timeout=10)
            return
        proc.kill()
    pytest.skip("no free X display number for Xvfb in :91..:190")


def _cabin_mask(model, qpos, camera, size):
    """Pixels of the cabin's geoms in an offscreen segmentation render of ``model`` at ``qpos`` seen
    by ``camera``."""
    import mujoco

    from tensegrity_mj.outputs.render import FrameRenderer

    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    w, h = size
    r = FrameRenderer(model, w, h)
    try:
        r.set_camera(
            "auto", camera["lookat"], camera["distance"], camera["azimuth"], camera["elevation"]
        )
        r.scn.flags[mujoco.mjtRndFlag.mjRND_SEGMENT] = 1
        r.scn.flags[mujoco.mjtRndFlag.mjRND_IDCOLOR] = 1
        seg = r.render(data).astype(np.int64)
        segid = (
            seg[..., 0] + (seg[..., 1] << 8) + (seg[..., 2] << 16) - 1
        )  # index into scn.geoms, -1: background
        cabin = model.body("cabin").id
        cabin_seg = [
            i
            for i in range(r.scn.ngeom)
            if r.scn.geoms[i].objtype == mujoco.mjtObj.mjOBJ_GEOM
            and model.geom_bodyid[r.scn.geoms[i].objid] == cabin
            and model.geom(r.scn.geoms[i].objid).name in ("cabin_deck", "fuselage", "canopy")
        ]
    finally:
        r.close()
    return np.isin(segid, [r.scn.geoms[i].segid for i in cabin_seg])


def _check_screenshot(path, mask):
    from PIL import Image

    img = np.asarray(Image.open(path).convert("RGB"), dtype=float)
    assert img.shape[:2] == mask.shape
    # not blank: a uniform window has std 0; the scene (floor, structure, cabin) gives tens of
    # levels
    assert img.std() > 15.0, f"screenshot looks blank (std {img.std():.1f})"
    # the cabin is in view (the viewer's camera frames the structure) ...
    assert mask.mean() > 0.002, f"cabin covers only {mask.mean():.4f} of the view"
    # ... and drawn there: the deck, fuselage and canopy stand out from what surrounds them
    # (white/grey against the blue sky and floor or the black background) by far more than
    # the 4x-multisampling edge blur of a few levels
    inside, outside = img[mask].mean(axis=0), img[~mask].mean(axis=0)
    assert np.abs(inside - outside).max() > 30.0, (inside, outside)


def _view(target, display, tmp_path, *extra):
    shot = tmp_path / f"{Path(target).stem}.png"
    res = _cli(
        [
            "view",
            str(target),
            "--close-after",
            "4",
            "--no-ui",
            "--screenshot",
            str(shot),
            "--json",
            *extra,
        ],
        display,
    )
    assert res.returncode == 0, res.stderr
    info = json.loads(res.stdout)
    assert shot.exists() and info["screenshot_size"] and info["frames"] > 0
    return info, shot


@pytest.mark.slow
def test_model_opens_at_rest_at_its_equilibrium(display, tmp_path):
    import mujoco

    from tensegrity_mj.outputs.viewer import _still

    info, shot = _view(REPO / "models" / "tensegrity_simulator_scene.xml", display, tmp_path)
    show = _still(REPO / "models" / "tensegrity_simulator_scene.xml")
    eq = show.model.key("equilibrium").qpos
    # nothing is stepped: the qpos shown is the keyframe's, to the last bit
    np.testing.assert_array_equal(info["qpos"], eq)
    assert info["kind"] == "model" and show.model.nlight >= 1
    _check_screenshot(shot, _cabin_mask(show.model, eq, info["camera"], info["screenshot_size"]))
    del mujoco


@pytest.mark.slow
def test_run_replays_with_its_recorded_rest_lengths(display, tmp_path):
    from tensegrity_mj.cli import main
    from tensegrity_mj.outputs.inputs import load_run
    from tensegrity_mj.outputs.viewer import _Replay

    run = tmp_path / "elevator.npz"
    assert main(["simulate", "elevator", "--duration", "1.0", "-o", str(run)]) == 0
    info, shot = _view(run, display, tmp_path)
    data, _ = load_run(run)
    # 4 s of wall time > the 1 s run: the replay ends on the last recorded state
    assert info["shown_s"] == pytest.approx(float(data["t"][-1] - data["t"][0]), abs=1e-12)
    replay = _Replay(run)
    replay.advance(replay.duration)
    np.testing.assert_array_equal(info["qpos"], replay.data.qpos)
    # the model drawn holds the run's rest lengths and spring rates k/l_r of that step
    np.testing.assert_array_equal(replay.model.tendon_lengthspring[:, 1], data["rest_lengths"][-1])
    np.testing.assert_array_equal(
        replay.model.tendon_stiffness, replay.k / data["rest_lengths"][-1]
    )
    _check_screenshot(
        shot, _cabin_mask(replay.model, info["qpos"], info["camera"], info["screenshot_size"])
    )


@pytest.mark.slow
def test_fly_run_replays_with_its_rest_lengths_and_cues(display, tmp_path, fly_run_file):
    from tensegrity_mj.outputs.inputs import load_run
    from tensegrity_mj.outputs.viewer import _Replay

    info, shot = _view(fly_run_file, display, tmp_path)
    data, _ = load_run(fly_run_file)
    assert info["kind"] == "run" and info["title"] == "c172p turbulence, mpc cueing replay"
    # 4 s of wall time > the 2 s flight: the replay ends on its last recorded state, with its rest
    # lengths
    assert info["shown_s"] == pytest.approx(float(data["t"][-1] - data["t"][0]), abs=1e-12)
    replay = _Replay(fly_run_file)
    replay.advance(replay.duration)
    np.testing.assert_array_equal(info["qpos"], replay.data.qpos)
    np.testing.assert_array_equal(replay.model.tendon_lengthspring[:, 1], data["rest_lengths"][-1])
    # the overlay names the specific force at the head then, aircraft vs simulator
    last = replay.cues().splitlines()
    assert last[1:] == [
        f"f_{a} aircraft {data['aircraft_stimulus'][-1, j]:+6.2f}  simulator "
        f"{data['simulator_stimulus'][-1, j]:+6.2f} m/s2"
        for j, a in enumerate("xyz")
    ]
    _check_screenshot(
        shot, _cabin_mask(replay.model, info["qpos"], info["camera"], info["screenshot_size"])
    )


@pytest.mark.slow
def test_scenario_flies_live_like_simulate(display, tmp_path):
    import mujoco

    from tensegrity_mj.model.mjcf import generate, q_from_qpos
    from tensegrity_mj.studies.experiments import run_experiment

    info, shot = _view("throttle", display, tmp_path, "--duration", "0.5")
    assert (
        info["kind"] == "scenario"
        and info["stopped"] is None
        and info["shown_s"] == pytest.approx(0.5)
    )
    # the live flight is the closed loop, step for step: its last state is simulate's
    exp = run_experiment("throttle", duration=0.5)
    # simulate may take the compiled path, within 1e-10 of the per-step loop (tests/test_batch.py
    # KERNEL_ATOL)
    np.testing.assert_allclose(
        q_from_qpos(np.array(info["qpos"])), exp.result.q[-1], rtol=0, atol=1e-10
    )
    model = mujoco.MjModel.from_xml_string(generate().xml)
    _check_screenshot(
        shot, _cabin_mask(model, info["qpos"], info["camera"], info["screenshot_size"])
    )


def test_plain_viewer_starts_the_scene_at_rest():
    """`python -m mujoco.viewer --mjcf models/tensegrity_simulator_scene.xml` steps from qpos0 (the
    body poses in the XML)."""
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(REPO / "models" / "tensegrity_simulator_scene.xml"))
    data = mujoco.MjData(model)
    start = data.qpos.copy()
    # qpos0 is the equilibrium keyframe to the XML's 12 significant digits (MuJoCo renormalises the
    # quaternion)
    np.testing.assert_allclose(start, model.key("equilibrium").qpos, rtol=0, atol=1e-11)
    for _ in range(int(round(1.0 / model.opt.timestep))):
        mujoco.mj_step(model, data)
    # 1 s later it has not moved: a 1e-12 offset from the equilibrium oscillates with amplitude
    # ~1e-12; starting from the prestress pose instead moves the cabin by ~0.25 m
    assert np.abs(data.qpos - start).max() < 1e-9 and np.abs(data.qvel).max() < 1e-8
    assert model.nlight >= 2  # lit: the scene's directional and spot lights, besides the headlight


def test_playback_clock_pauses():
    clock = PlaybackClock()
    assert clock.at(10.0) == 0.0 and clock.at(10.5) == 0.5
    clock.toggle()
    assert clock.at(12.0) == 0.5 and clock.paused
    clock.toggle()
    # the time from the last reading to the resume counts as running (at most one frame)
    assert clock.at(12.25) == 0.75 and clock.at(13.0) == 1.5


@pytest.mark.slow
@pytest.mark.parametrize(
    "args,display_value,expected",
    [
        (["view", "missing.xml"], ":0", "model file 'missing.xml' does not exist"),
        (["view", "missing.npz"], ":0", "run file 'missing.npz' does not exist"),
        (
            ["view", "barrel-roll"],
            ":0",
            "cannot view 'barrel-roll': expected a model (.xml), a run (.npz) or a scenario",
        ),
        (["view", "pyproject.toml"], ":0", "cannot view 'pyproject.toml'"),
        (
            ["view", "models/tensegrity_simulator_scene.xml"],
            None,
            "no display to open the viewer on",
        ),
        (
            ["view", "models/tensegrity_simulator_scene.xml"],
            ":189",
            "cannot open a window on display ':189'",
        ),
        (
            ["view", "models/tensegrity_simulator_scene.xml", "--screenshot", "x.png"],
            ":0",
            "--screenshot needs --close-after",
        ),
        (
            [
                "view",
                "models/tensegrity_simulator_scene.xml",
                "--close-after",
                "1",
                "--screenshot",
                "x.jpg",
            ],
            ":0",
            "must end in .png",
        ),
        (
            ["view", "models/tensegrity_simulator_scene.xml", "--close-after", "-1"],
            ":0",
            "--close-after must be positive",
        ),
    ],
)
def test_bad_input_is_one_line(args, display_value, expected, tmp_path):
    res = _cli(args, display_value, timeout=120)
    assert res.returncode == 2, res.stderr
    assert (
        expected in res.stderr
        and res.stderr.strip().count("\n") == 0
        and "Traceback" not in res.stderr
    )
    assert not (REPO / "x.png").exists()


@pytest.mark.slow
def test_not_a_model_is_one_line(tmp_path):
    bad = tmp_path / "bad.xml"
    bad.write_text("<html></html>")
    res = _cli(["view", str(bad)], ":0")
    assert (
        res.returncode == 2 and "does not compile" in res.stderr and "Traceback" not in res.stderr
    )
