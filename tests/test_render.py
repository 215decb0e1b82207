"""Offscreen rendering: frames, sizes, decoded frame counts, colours, and one-line errors for bad input."""

import imageio.v2 as imageio
import numpy as np
import pytest

from tensegrity_mj.cli import main
from tensegrity_mj.errors import TensegrityError
from tensegrity_mj.outputs import render


@pytest.fixture(scope="module")
def gl():
    """A headless GL context, or a skip that says why (install with `make system-deps`)."""
    import mujoco

    from tensegrity_mj.model.mjcf import generate

    try:
        fr = render.FrameRenderer(mujoco.MjModel.from_xml_string(generate().xml), 160, 120)
    except TensegrityError as exc:  # pragma: no cover (machines with EGL or OSMesa do not get here)
        pytest.skip(f"no headless OpenGL here: {exc}")
    fr.close()
    return render.gl_backend()


@pytest.fixture(scope="module")
def flight():
    from tensegrity_mj.loop.experiments import run_experiment

    return run_experiment("elevator", duration=1.2)  # the command comes at 0.5 s: the cabin moves after it


def decoded(path):
    reader = imageio.get_reader(str(path))
    try:
        return [np.asarray(f) for f in reader]
    finally:
        reader.close()


def test_video_has_the_expected_frames_size_and_motion(gl, flight, tmp_path):
    out = tmp_path / "v" / "elevator.mp4"
    stats = render.render_experiment(flight, out, width=320, height=180, fps=10, duration=1.2, gif=True)
    assert stats.frames == 13  # t = 0, 0.1, ..., 1.2 s
    frames = decoded(out)
    assert len(frames) == stats.frames
    assert all(f.shape == (180, 320, 3) for f in frames)
    view_w = 320 - 2 * round(render.PANEL_FRACTION * 320 / 2)
    # the structure moves after the command at 0.5 s: the 3-D view of the last frame differs from the first
    diff = np.abs(frames[-1][:, :view_w].astype(int) - frames[0][:, :view_w].astype(int)).mean()
    assert diff > 1.0
    # ... and the panel's time cursor moves in every frame
    assert all(np.any(a[:, view_w:] != b[:, view_w:]) for a, b in zip(frames, frames[1:]))
    gif = out.with_suffix(".gif")
    assert gif.exists() and stats.outputs == [out, gif]
    assert len(decoded(gif)) == stats.frames  # 10 fps ≤ GIF_MAX_FPS: every frame kept
    assert stats.render_fps > 5  # generous: llvmpipe on two cores gives ~50 frames/s at this size


def test_tendon_colours_follow_tension_and_slack_is_red(gl, flight, tmp_path):
    import mujoco

    from tensegrity_mj.model.mjcf import generate, qpos_from_q

    gen = generate()
    model = render.render_model(gen)
    assert model.body("ghost").mocapid[0] == 0 and model.nmocap == 1
    data = mujoco.MjData(model)
    data.qpos[:] = qpos_from_q(flight.q_g)
    mujoco.mj_forward(model, data)
    fr = render.FrameRenderer(model, 320, 240)
    try:
        from tensegrity_mj.model.mjcf import q_from_qpos

        lookat, dist = render._auto_camera(model, data, [q_from_qpos(data.qpos)], model.vis.global_.fovy, 320 / 240)
        fr.set_camera("auto", lookat, dist)
        model.tendon_rgba[:] = (0.0, 0.0, 1.0, 1.0)
        blue = fr.render(data).copy()
        model.tendon_rgba[:] = render.SLACK_RGBA
        red = fr.render(data).copy()
        with pytest.raises(TensegrityError, match="unknown camera 'nope'"):
            fr.set_camera("nope")
    finally:
        fr.close()
    redness = lambda img: np.sum((img[..., 0] > 150) & (img[..., 1] < 80) & (img[..., 2] < 80))  # noqa: E731
    assert redness(red) > redness(blue) + 200


def test_still_png(gl, tmp_path):
    out = render.render_still(tmp_path / "s.png", width=320, height=200)
    img = imageio.imread(out)
    assert img.shape == (200, 320, 3) and img.std() > 10


@pytest.mark.parametrize("args,message", [
    (["nosuch", "-o", "{d}/v.mp4"], "unknown scenario 'nosuch'"),
    (["elevator", "-o", "{d}/v.mp4", "--camera", "top"], "unknown camera 'top': choose one of auto, track, side"),
    (["elevator", "-o", "{d}/v.mp4", "--width", "321"], "--width must be an even number of pixels in [160, 3840]"),
    (["elevator", "-o", "{d}/v.mp4", "--height", "20"], "--height must be an even number of pixels in [120, 2160]"),
    (["elevator", "-o", "{d}/v.mp4", "--fps", "0"], "--fps must be in [1, 120]"),
    (["elevator", "-o", "{d}/v.mp4", "--duration", "-1"], "--duration must be positive"),
    (["elevator", "-o", "{d}/v.avi"], "must end in .mp4 or .gif"),
    (["elevator", "-o", "{d}/file.txt/v.mp4"], "cannot create the folder for output"),
])
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, args, message):
    (tmp_path / "file.txt").write_text("x")
    before = sorted(p.name for p in tmp_path.rglob("*"))
    assert main(["render", *[a.format(d=tmp_path) for a in args]]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and err.startswith("tensegrity-mj render: error: ")
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


def test_check_options_rejects_non_integer_sizes(tmp_path):
    with pytest.raises(TensegrityError, match="whole number of pixels"):
        render.check_options(tmp_path / "v.mp4", width=320.0, height=240, fps=30, camera="auto", duration=1)
