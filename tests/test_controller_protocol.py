"""Any Controller flies the same loop: readings and desired motion in, 12 rest lengths and rates
out."""

import numpy as np
import pytest

from tensegrity_mj.control import ControllerSetup, TendonCommand
from tensegrity_mj.errors import ControllerError
from tensegrity_mj.model.design import Design
from tensegrity_mj.studies import experiments as ex
from tensegrity_mj.studies.batch import run_batch


def hold_prestress(setup: ControllerSetup):
    """The simplest controller: the prestress rest lengths, whatever happens (open loop)."""
    rest = setup.design.prestress.rest_lengths.copy()
    rates = setup.design.stiffness / rest
    return lambda reading, desired: (rest, rates)


@pytest.mark.slow
def test_the_papers_controller_as_a_controller_equals_the_built_in_run():
    paper = ex.run_experiment("elevator", duration=0.3)

    def paper_again(setup):
        from tensegrity_mj.control import RobustTracker, TrackingController
        from tensegrity_mj.plants import make_plant

        plant = make_plant("mujoco", setup.design)
        tracker = ex.design_tracker(plant, setup.design, setup.active, setup.params)
        assert isinstance(tracker, RobustTracker)
        tc = TrackingController(
            tracker, setup.design.prestress.rest_lengths, np.full(12, setup.design.stiffness)
        )
        return lambda reading, desired: tc(
            reading, desired
        )  # a plain callable: the reference loop flies it

    user = ex.run_experiment("elevator", duration=0.3, controller_factory=paper_again)
    # the same maths on the reference loop instead of the fast path: round-off apart, within the
    # bound that tests/test_fast_path.py derives for q (1e3 ε of its scale, the loop contracting;
    # ×10 margin)
    eps = np.finfo(float).eps
    np.testing.assert_allclose(
        user.result.q, paper.result.q, rtol=0, atol=1e4 * eps * np.abs(paper.result.q).max()
    )
    assert user.controller.endswith("paper_again") and user.summary()["guarantee_holds"] is None
    assert paper.summary()["guarantee_holds"] is True


@pytest.mark.slow
def test_an_open_loop_controller_flies_and_is_recorded_as_such():
    e = ex.run_experiment("elevator", duration=0.5, controller_factory=hold_prestress)
    r = e.result
    assert (
        np.all(r.rest_lengths == Design.paper().prestress.rest_lengths)
        and np.isnan(r.control).all()
    )
    assert r.active == () and len(r.t) == 501


@pytest.mark.slow
@pytest.mark.parametrize(
    "bad,msg",
    [
        (lambda reading, desired: None, "expected a TendonCommand or"),
        (lambda reading, desired: (np.ones(11), np.ones(11)), "12 positive finite numbers"),
        (
            lambda reading, desired: TendonCommand(np.full(12, np.nan), np.ones(12)),
            "12 positive finite numbers",
        ),
    ],
)
def test_a_controller_returning_nonsense_is_a_typed_one_line_error(bad, msg):
    with pytest.raises(ControllerError, match=msg) as info:
        ex.run_experiment("elevator", duration=0.05, controller_factory=lambda setup: bad)
    assert "\n" not in str(info.value)


@pytest.mark.slow
def test_a_factory_that_is_not_callable_or_returns_no_controller_is_refused():
    with pytest.raises(ControllerError, match="must be callable"):
        ex.run_experiment("elevator", duration=0.05, controller_factory=3)
    with pytest.raises(ControllerError, match="not a callable"):
        ex.run_experiment("elevator", duration=0.05, controller_factory=lambda setup: 3)


@pytest.mark.slow
def test_the_batch_flies_a_user_controller_on_the_reference_loop():
    d = Design.paper()
    rest = d.prestress.rest_lengths
    run = run_batch(
        [d, ex.perturbed(d, 1.2)],
        d,
        duration=0.1,
        controller=lambda r, des: (rest, d.stiffness / rest),
    )
    assert all(np.all(r.rest_lengths == rest) for r in run.results) and run.steps == 2 * 100


def _raising_after(steps):
    def factory(setup):
        rest = setup.design.prestress.rest_lengths
        count = [0]

        def control(reading, desired):
            count[0] += 1
            if count[0] > steps:
                raise ZeroDivisionError("the gain went to zero")
            return rest, setup.design.stiffness / rest

        return control

    return factory


def test_a_controller_that_raises_is_named_with_the_step_and_the_exception():
    with pytest.raises(ControllerError) as info:
        ex.run_experiment("elevator", duration=0.05, controller_factory=_raising_after(5))
    msg = str(info.value)
    assert (
        "\n" not in msg
        and "control raised ZeroDivisionError at step 5 (t = 0.005 s): the gain went to zero" in msg
    )
    assert isinstance(
        info.value.__cause__, ZeroDivisionError
    )  # the user's traceback is kept for --debug


def test_nan_and_negative_rest_lengths_say_which_tendons_and_what_is_wrong():
    def factory(setup):
        rest = np.array(setup.design.prestress.rest_lengths, dtype=float)
        rest[2], rest[6] = np.nan, -0.1
        return lambda reading, desired: (rest, np.full(12, 1e4))

    with pytest.raises(ControllerError) as info:
        ex.run_experiment("elevator", duration=0.05, controller_factory=factory)
    msg = str(info.value)
    assert (
        "at step 0 (t = 0 s) returned rest_lengths that are not 12 positive finite numbers" in msg
    )
    assert (
        "NaN at 1 tendon(s) (t3 = nan)" in msg
        and "zero or negative at 1 tendon(s) (t7 = -0.1)" in msg
    )


def test_the_cli_shows_the_controllers_traceback_only_with_debug(tmp_path, capsys):
    from tensegrity_mj.cli import main

    user = tmp_path / "mine.py"
    user.write_text(
        "def make(setup):\n    def control(reading, "
        "desired):\n        return {}['gain']\n    return control\n"
    )
    args = [
        "simulate",
        "elevator",
        "--duration",
        "0.01",
        "-o",
        str(tmp_path / "r.npz"),
        "--controller",
        f"{user}:make",
    ]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "make.<locals>.control raised KeyError at step 0" in err[0], err
    assert main([*args, "--debug"]) == 2
    err = capsys.readouterr().err
    assert (
        "Traceback" in err
        and "return {}['gain']" in err
        and err.strip().splitlines()[-1].startswith("tensegrity-mj simulate: error: the controller")
    )
    assert not (tmp_path / "r.npz").exists()
