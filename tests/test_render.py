"""Offscreen rendering: frames, sizes, decoded frame counts, colours, and one-line errors for bad
input."""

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
    from tensegrity_mj.studies.experiments import run_experiment

    return run_experiment(
        "elevator", duration=1.2
    )  # the command comes at 0.5 s: the cabin moves after it


def decoded(path):
    reader = imageio.get_reader(str(path))
    try:
        return [np.asarray(f) for f in reader]
    finally:
        reader.close()


@pytest.mark.slow
def test_video_has_the_expected_frames_size_and_motion(gl, flight, tmp_path):
    out = tmp_path / "v" / "elevator.mp4"
    stats = render.render_experiment(
        flight, out, width=320, height=180, fps=10, duration=1.2, gif=True
    )
    assert stats.frames == 13  # t = 0, 0.1, ..., 1.2 s
    frames = decoded(out)
    assert len(frames) == stats.frames
    assert all(f.shape == (180, 320, 3) for f in frames)
    view_w = 320 - 2 * round(render.PANEL_FRACTION * 320 / 2)
    # the structure moves after the command at 0.5 s: the 3-D view of the last frame differs from
    # the first
    diff = np.abs(frames[-1][:, :view_w].astype(int) - frames[0][:, :view_w].astype(int)).mean()
    assert diff > 1.0
    # ... and the panel's time cursor moves in every frame
    assert all(
        np.any(a[:, view_w:] != b[:, view_w:]) for a, b in zip(frames, frames[1:], strict=False)
    )
    gif = out.with_suffix(".gif")
    assert gif.exists() and stats.outputs == [out, gif]
    assert len(decoded(gif)) == stats.frames  # 10 fps ≤ GIF_MAX_FPS: every frame kept
    assert stats.render_fps > 5  # generous: llvmpipe on two cores gives ~50 frames/s at this size


@pytest.mark.slow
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

        lookat, dist = render._auto_camera(
            model, data, [q_from_qpos(data.qpos)], model.vis.global_.fovy, 320 / 240
        )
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


@pytest.mark.slow
def test_still_png(gl, tmp_path):
    out = render.render_still(tmp_path / "s.png", width=320, height=200)
    img = imageio.imread(out)
    assert img.shape == (200, 320, 3) and img.std() > 10


@pytest.mark.parametrize(
    "args,message",
    [
        (["nosuch", "-o", "{d}/v.mp4"], "unknown scenario 'nosuch'"),
        (
            ["elevator", "-o", "{d}/v.mp4", "--camera", "top"],
            "unknown camera 'top': choose one of auto, track, side",
        ),
        (
            ["elevator", "-o", "{d}/v.mp4", "--width", "321"],
            "--width must be an even number of pixels in [160, 3840]",
        ),
        (
            ["elevator", "-o", "{d}/v.mp4", "--height", "20"],
            "--height must be an even number of pixels in [120, 2160]",
        ),
        (["elevator", "-o", "{d}/v.mp4", "--fps", "0"], "--fps must be in [1, 120]"),
        (["elevator", "-o", "{d}/v.mp4", "--duration", "-1"], "--duration must be positive"),
        (["elevator", "-o", "{d}/v.avi"], "must end in .mp4 or .gif"),
        (["elevator", "-o", "{d}/file.txt/v.mp4"], "cannot create the folder for output"),
        (["{d}/missing.npz", "-o", "{d}/v.mp4"], "run file '{d}/missing.npz' does not exist"),
        (["{d}/file.txt", "-o", "{d}/v.mp4"], "unknown scenario '{d}/file.txt'"),
    ],
)
def test_bad_input_is_one_line_and_writes_nothing(tmp_path, capsys, args, message):
    (tmp_path / "file.txt").write_text("x")
    before = sorted(p.name for p in tmp_path.rglob("*"))
    assert main(["render", *[a.format(d=tmp_path) for a in args]]) == 2
    err = capsys.readouterr().err
    assert (
        message.format(d=tmp_path) in err
        and err.count("\n") == 1
        and err.startswith("tensegrity-mj render: error: ")
    )
    assert sorted(p.name for p in tmp_path.rglob("*")) == before


def test_check_options_rejects_non_integer_sizes(tmp_path):
    with pytest.raises(TensegrityError, match="whole number of pixels"):
        render.check_options(
            tmp_path / "v.mp4", width=320.0, height=240, fps=30, camera="auto", duration=1
        )


@pytest.fixture(scope="module")
def flap():
    from tensegrity_mj.studies.experiments import run_experiment

    return run_experiment(
        "flap", duration=2.0
    )  # active tendons far below their prestress rest length by 1.5 s


@pytest.mark.slow
def test_every_frame_is_drawn_with_the_rest_lengths_in_force(gl, flap, tmp_path, monkeypatch):
    """Tendons carrying kN are drawn taut, not as slack catenaries (as videos once were). MuJoCo
    draws a pull-only tendon (springlength 0 X) as a catenary of length X whenever it is shorter
    than X, so each frame must carry the rest lengths (and rates k/l_r) the run held at that
    instant. Checked on
    MuJoCo's own drawing decision: the scene's geoms per tendon (one segment straight, many for
    a catenary)."""
    import mujoco

    seen = []
    original = render.FrameRenderer.render

    def spy(self, data, top=None, bottom=None):
        img = original(self, data, top, bottom)
        segments = np.zeros(self.model.ntendon, dtype=int)
        for j in range(self.scn.ngeom):
            if self.scn.geoms[j].objtype == mujoco.mjtObj.mjOBJ_TENDON:
                segments[self.scn.geoms[j].objid] += 1
        seen.append(
            (
                self.model.tendon_lengthspring.copy(),
                self.model.tendon_stiffness.copy(),
                segments,
                data.ten_length.copy(),
            )
        )
        return img

    monkeypatch.setattr(render.FrameRenderer, "render", spy)
    fps = 10.0
    stats = render.render_experiment(
        flap, tmp_path / "flap.mp4", width=160, height=120, fps=fps, duration=2.0, panel=False
    )
    r = flap.result
    assert stats.frames == len(seen) == 21  # t = 0, 0.1, ..., 2.0 s
    prestress_rest = flap.design.prestress.rest_lengths
    below_prestress_and_taut = 0
    for k, (spring, stiffness, segments, length) in enumerate(seen):
        i = int(
            round(k / fps / r.dt)
        )  # the recorded step the frame shows; its rest lengths hold over [t_i, t_i+1)
        np.testing.assert_array_equal(spring[:, 0], 0.0)
        np.testing.assert_array_equal(spring[:, 1], r.rest_lengths[i])
        np.testing.assert_array_equal(stiffness, flap.nominal.stiffness / r.rest_lengths[i])
        # 1e-6 N: far above the round-off of (k/l_r)(l − l_r) (~1e-12 N), far below any tension
        # drawn
        taut = r.tensions[i] > 1e-6
        assert np.all(segments[taut] == 1), (k, segments, r.tensions[i])
        assert np.all(segments[r.tensions[i] <= 0.0] > 1), (k, segments)  # a slack tendon hangs
        below_prestress_and_taut += int(np.sum(taut & (length < prestress_rest)))
    # the case the bug drew wrong occurs in this run: taut tendons shorter than their prestress rest
    # length
    assert below_prestress_and_taut > 0


def _spy_frames(monkeypatch):
    """Record, per frame drawn, the rest lengths the render model holds (tendon_lengthspring[:,
    1])."""
    seen = []
    original = render.FrameRenderer.render

    def spy(self, data, top=None, bottom=None):
        seen.append(self.model.tendon_lengthspring[:, 1].copy())
        return original(self, data, top, bottom)

    monkeypatch.setattr(render.FrameRenderer, "render", spy)
    return seen


@pytest.mark.slow
def test_render_replays_a_fly_run_with_its_channels(gl, fly_run_file, tmp_path, monkeypatch):
    from tensegrity_mj.outputs.inputs import load_run

    seen = _spy_frames(monkeypatch)
    out = tmp_path / "fly.mp4"
    assert (
        main(
            [
                "render",
                str(fly_run_file),
                "-o",
                str(out),
                "--fps",
                "5",
                "--width",
                "320",
                "--height",
                "180",
            ]
        )
        == 0
    )
    data, summary = load_run(fly_run_file)
    frames = decoded(out)
    assert len(frames) == len(seen) == 11 and frames[0].shape == (
        180,
        320,
        3,
    )  # t = 0, 0.2, ..., 2 s: the whole run
    for k, rest in enumerate(seen):  # each frame holds the rest lengths recorded at its instant
        np.testing.assert_array_equal(rest, data["rest_lengths"][int(round(k / 5 / summary["dt"]))])
    # the panel shows the flight's own channels: the specific force at the head, aircraft vs
    # simulator
    spec = render.file_recording(fly_run_file).panel
    assert (spec.reference, spec.simulated) == (
        "aircraft",
        "simulator",
    ) and "c172p turbulence, mpc cueing" in spec.title
    for i, (label, t, want, got) in enumerate(spec.rows):
        assert label.startswith(f"f_{'xyz'[i]}")
        np.testing.assert_array_equal(t, data["sample_t"])
        np.testing.assert_array_equal(want, data["aircraft_stimulus"][:, i])
        np.testing.assert_array_equal(got, data["simulator_stimulus"][:, i])
    view_w = 320 - 2 * round(render.PANEL_FRACTION * 320 / 2)
    assert (
        np.abs(frames[-1][:, :view_w].astype(int) - frames[0][:, :view_w].astype(int)).mean() > 0.5
    )  # it moved


@pytest.mark.slow
def test_render_replays_a_simulate_run_file(gl, flight, tmp_path, monkeypatch):
    from tensegrity_mj.outputs.runfile import save_run

    run = tmp_path / "elevator.npz"
    save_run(flight, run)
    seen = _spy_frames(monkeypatch)
    stats = render.render_run_file(
        run, tmp_path / "e.mp4", width=160, height=120, fps=10, duration=0.5
    )
    assert stats.frames == len(seen) == 6
    for k, rest in enumerate(seen):
        np.testing.assert_array_equal(
            rest, flight.result.rest_lengths[int(round(k / 10 / flight.result.dt))]
        )
    spec = render.file_recording(run).panel
    assert spec.simulated == "MuJoCo" and spec.rows[0][0].startswith("heave")
    np.testing.assert_array_equal(spec.rows[0][3], flight.result.qdd[:, 5])
