"""Bring your own controller: the documented example (docs/examples/linear_feedback.py) through the
API and the CLI."""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from tensegrity_mj.cli import main
from tensegrity_mj.studies.experiments import run_experiment

EXAMPLE = Path(__file__).resolve().parents[1] / "docs" / "examples" / "linear_feedback.py"


def _example():
    spec = importlib.util.spec_from_file_location("linear_feedback", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _passive(setup):
    rest = np.array(setup.design.prestress.rest_lengths)
    return lambda reading, desired: (rest, setup.design.stiffness / rest)


@pytest.mark.slow
def test_linear_feedback_example_flies_through_the_api():
    fb = run_experiment("elevator", duration=2.0, controller_factory=_example().make_controller)
    still = run_experiment("elevator", duration=2.0, controller_factory=_passive)
    assert fb.result.stop_reason is None and np.isfinite(fb.result.q).all()
    err_fb = np.linalg.norm(fb.result.q - fb.result.q_des, axis=1).max()
    err_still = np.linalg.norm(still.result.q - still.result.q_des, axis=1).max()
    # the feedback tracks: ~0.05 against ~1.0 when the rest lengths are held (measured), so a
    # sign error or a dead gain fails this by an order of magnitude
    assert err_fb < 0.1 * err_still, (err_fb, err_still)
    # its rest lengths are what the loop wrote: passive tendons untouched, spring rates k/l_r
    rest0 = fb.design.prestress.rest_lengths
    passive = [i for i in range(12) if i + 1 not in fb.active]
    np.testing.assert_array_equal(
        fb.result.rest_lengths[:, passive], np.broadcast_to(rest0[passive], (len(fb.result.t), 6))
    )
    assert np.isnan(fb.result.requested_tensions).all()  # this controller reports no tensions


@pytest.mark.slow
def test_linear_feedback_example_flies_through_the_cli(tmp_path, capsys):
    out = tmp_path / "run.npz"
    assert (
        main(
            [
                "simulate",
                "elevator",
                "--duration",
                "0.5",
                "-o",
                str(out),
                "--controller",
                f"{EXAMPLE}:make_controller",
            ]
        )
        == 0
    )
    from tensegrity_mj.outputs.inputs import load_run

    data, _ = load_run(out)
    api = run_experiment("elevator", duration=0.5, controller_factory=_example().make_controller)
    np.testing.assert_array_equal(data["q"], api.result.q)
    assert "elevator on mujoco/rigid: 501 steps" in capsys.readouterr().out


@pytest.mark.parametrize(
    "spec,expected",
    [
        ("nosuchmodule:make", "cannot import 'nosuchmodule' (ModuleNotFoundError"),
        ("math:pi", "'math:pi' is not callable"),
        ("math:nosuch", "'math' has no 'nosuch'"),
        ("math", "must be module:function or file.py:function"),
        ("missing.py:make", "no file 'missing.py'"),
        ("json:dumps", "json:dumps raised TypeError"),
    ],
)
def test_bad_controller_is_one_line(spec, expected, tmp_path, capsys):
    out = tmp_path / "run.npz"
    assert (
        main(["simulate", "elevator", "--duration", "0.01", "-o", str(out), "--controller", spec])
        == 2
    )
    err = capsys.readouterr().err
    assert expected in err and err.strip().count("\n") == 0, err
    assert not out.exists()
