"""`tensegrity-mj fly` end to end (a short flight), its outputs, and its one-line errors."""

import json
import subprocess
import sys

import numpy as np
import pytest

from tensegrity_mj.outputs.inputs import load_run
from tensegrity_mj.studies.cued_flight import SUMMARY_KEYS


def run_cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "tensegrity_mj", *args], capture_output=True, text=True
    )


@pytest.mark.slow
@pytest.mark.parametrize("cueing", ["classical", "mpc"])
def test_fly_writes_a_run_a_summary_and_plots(tmp_path, cueing):
    npz, js, plots = tmp_path / "run.npz", tmp_path / "s.json", tmp_path / "plots"
    r = run_cli(
        "fly",
        "--aircraft",
        "c172p",
        "--manoeuvre",
        "turn",
        "--duration",
        "3",
        "--cueing",
        cueing,
        "-o",
        str(npz),
        "--summary-json",
        str(js),
        "--plot",
        str(plots),
    )
    assert r.returncode == 0, r.stderr
    s = json.loads(js.read_text())
    assert set(SUMMARY_KEYS) <= set(s) and s["experiment"] == "fly"
    assert (
        s["completed"] and s["stopped_reason"] is None and s["duration_flown"] == pytest.approx(3.0)
    )
    assert set(s["perceived"]) == {
        "specific_force_x",
        "specific_force_y",
        "specific_force_z",
        "angular_velocity_x",
        "angular_velocity_y",
        "angular_velocity_z",
    }
    assert set(s["perceived"]["specific_force_z"]) == {
        "rmse",
        "correlation",
        "delay_s",
        "delay_reason",
        "false_cue_fraction",
    }
    assert (s["solve_time_max_s"] is not None) == (cueing == "mpc")
    # the octave-band vibration at the head, every channel and band, and the units of every number
    assert set(s["vibration"]["channels"]["specific_force_y"]) == {
        "2-4 Hz",
        "4-8 Hz",
        "8-16 Hz",
        "16-32 Hz",
    }
    assert set(s["vibration"]["channels"]["angular_velocity_x"]["8-16 Hz"]) == {
        "simulator",
        "aircraft",
        "limit",
        "within",
    }
    assert "vibration" in r.stdout
    units = s["units"]
    assert units["perceived.angular_velocity_*.rmse"] == "rad/s" and units["min_tension"] == "N"
    assert units["vibration.channels.specific_force_*"].startswith("m/s^2")
    data, summary = load_run(npz)  # the run loads like simulate's
    assert data["q"].shape == (3001, 6) and summary["cueing"] == cueing
    assert sorted(p.name for p in plots.iterdir()) == [
        f"c172p_turn_{cueing}_channels.png",
        f"c172p_turn_{cueing}_workspace.png",
    ]


@pytest.mark.slow
def test_fly_none_leaves_the_domain_and_says_so(tmp_path):
    # the paper's exact tracking of the paper's elevator step leaves D after about 2 s
    # (docs/sign_conventions.md)
    npz, js = tmp_path / "run.npz", tmp_path / "s.json"
    r = run_cli(
        "fly",
        "--aircraft",
        "paper",
        "--manoeuvre",
        "elevator",
        "--duration",
        "4",
        "--cueing",
        "none",
        "-o",
        str(npz),
        "--summary-json",
        str(js),
    )
    assert r.returncode == 0, r.stderr
    s = json.loads(js.read_text())
    assert not s["completed"] and "left the design domain D" in s["stopped_reason"]
    assert 1.5 < s["duration_flown"] < 3.0


@pytest.mark.slow
@pytest.mark.parametrize(
    "args,message",
    [
        (
            ["--aircraft", "b52", "--manoeuvre", "turn"],
            "unknown aircraft 'b52': choose one of paper, 737",
        ),
        (["--manoeuvre", "loop"], "unknown manoeuvre 'loop': choose one of elevator"),
        (["--manoeuvre", "turn", "--duration", "0"], "--duration must be positive"),
        (["--manoeuvre", "turn", "--duration", "-3"], "--duration must be positive"),
        (["--aircraft", "paper", "--manoeuvre", "turn"], "longitudinal only"),
        (["--manoeuvre", "turn", "--cueing", "fuzzy"], "unknown cueing 'fuzzy'"),
        (["--manoeuvre", "turn", "--speed", "-5"], "--speed must be positive"),
    ],
)
def test_bad_inputs_are_one_line_errors(tmp_path, args, message):
    out = tmp_path / "run.npz"
    r = run_cli("fly", *args, "-o", str(out))
    assert r.returncode == 2
    assert r.stderr.startswith("tensegrity-mj fly: error:") and message in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.slow
def test_plot_folder_that_is_a_file_is_refused_before_the_flight(tmp_path):
    # --plot names a folder; an existing file there cannot hold the figures: a one-line error before
    # any work, the run file not written and the file left as it was
    taken = tmp_path / "plots"
    taken.write_text("mine\n")
    out = tmp_path / "run.npz"
    r = run_cli(
        "fly",
        "--manoeuvre",
        "turn",
        "--duration",
        "1",
        "--cueing",
        "classical",
        "-o",
        str(out),
        "--plot",
        str(taken),
    )
    assert r.returncode == 2 and r.stderr.startswith("tensegrity-mj fly: error:"), r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and str(taken) in r.stderr
    assert not out.exists() and taken.read_text() == "mine\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "plots"
    ]  # no temporary file left behind either


def test_jsbsims_own_messages_stay_off_stdout(tmp_path):
    # the ball's file makes JSBSim warn on std::cout while loading ("No direction element ..."):
    # stdout is the command's own (empty here: the run is refused), stderr one line
    r = run_cli("fly", "--aircraft", "ball", "--manoeuvre", "turn", "-o", str(tmp_path / "run.npz"))
    assert r.returncode == 2 and r.stdout == "", r.stdout
    assert r.stderr.strip().splitlines() == [
        "tensegrity-mj fly: error: no default trim for aircraft 'ball': give the altitude and speed"
    ]


def test_missing_extra_is_named(tmp_path):
    # without jsbsim importable, a JSBSim aircraft names the extra to install (no traceback)
    code = (
        "import sys; sys.modules['jsbsim'] = None\n"
        "from tensegrity_mj.cli import main\n"
        f"sys.exit(main(['fly', '--manoeuvre', 'turn', '-o', {str(tmp_path / 'r.npz')!r}]))"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 2 and "pip install 'tensegrity-mj[flight]'" in r.stderr


@pytest.mark.slow
def test_fly_on_the_analytic_backend_agrees_with_mujoco(tmp_path):
    # the paper's elevator step (at 0.5 s) through classical washout, 1 s, on the analytic plant
    # from the command line and on MuJoCo in process: both integrate the same rigid structure with
    # the same controller, so they agree within the validation suite's closed-loop cross-check
    # threshold, 1e-8 (MuJoCo's RK4 at 1 ms errs by ≲ (ω dt)⁴ ≈ 5e-8 of the excursion, here ≲ 0.03
    # m; the analytic plant by its DOP853 rtol 1e-10). Classical cueing: a linear filter of the
    # workspace, which both plants give alike to ~1e-12 (the MPC's iterative solver could take
    # another iteration count on such a difference)
    from tensegrity_mj.studies.cued_flight import fly

    npz = tmp_path / "an.npz"
    r = run_cli(
        "fly",
        "--aircraft",
        "paper",
        "--manoeuvre",
        "elevator",
        "--duration",
        "1",
        "--cueing",
        "classical",
        "--backend",
        "analytic",
        "-o",
        str(npz),
    )
    assert r.returncode == 0, r.stderr
    assert "on analytic" in r.stdout
    an, summary = load_run(npz)
    assert (
        summary["backend"] == "analytic" and summary["completed"] and summary["slack_events"] == []
    )
    mj = fly("paper", "elevator", 1.0, "classical", "mujoco")
    assert np.abs(mj.result.q - mj.q_g).max() > 1e-3  # the cabin moved
    np.testing.assert_allclose(an["q"], mj.result.q, rtol=0, atol=1e-8)
    np.testing.assert_allclose(an["rest_lengths"], mj.result.rest_lengths, rtol=0, atol=1e-8)
    # what the pilot perceives: the head's specific force is linear in q̈ (and g × the angles); a
    # position error δ of a mode at ω is an acceleration error ω²δ ≤ 15.2² · 1e-8 ≈ 2.3e-6 m/s², and
    # the vestibular filters' gains are ≤ 1 (otolith mid-band 0.99, canals 1): tolerance 3e-6
    # (observed ~2e-12)
    np.testing.assert_allclose(an["simulator_perceived"], mj.simulator_perceived, rtol=0, atol=3e-6)
    assert summary["perceived"]["specific_force_z"]["rmse"] == pytest.approx(
        mj.summary()["perceived"]["specific_force_z"]["rmse"], abs=3e-6
    )


@pytest.mark.slow
def test_mpc_on_the_a320_turn_carries_no_vibration_and_repeats():
    # the 90 s turn where the MPC's plan alternated from one update to the next (f_y in 8-16 Hz
    # 0.018 m/s² against the aircraft's 0.0067): now in no octave band above 2 Hz does any channel
    # exceed max(2 × the aircraft's, 0.01 m/s² or 0.2 °/s); and a second identical flight gives the
    # same poses and tensions bit for bit (the iteration bound, not the wall clock, stops each solve
    # offline)
    from tensegrity_mj.studies.cued_flight import fly

    runs = [fly("A320", "turn", 90.0, "mpc") for _ in range(2)]
    v = runs[0].vibration
    assert v["within_target"], v["worst"]
    np.testing.assert_array_equal(runs[0].result.q, runs[1].result.q)
    np.testing.assert_array_equal(runs[0].result.tensions, runs[1].result.tensions)
