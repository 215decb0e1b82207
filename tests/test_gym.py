"""The Gymnasium environment TensegrityFlight-v0: the API contract, and the paper's controller flown
through it."""

import numpy as np
import pytest

gymnasium = pytest.importorskip(
    "gymnasium", reason="the gym extra is not installed (pip install -e '.[gym]')"
)

import tensegrity_mj.gym as tgym  # noqa: E402  (registers the env)
from tensegrity_mj.errors import TensegrityError  # noqa: E402
from tensegrity_mj.loop.reference import run_closed_loop_reference  # noqa: E402
from tensegrity_mj.model.design import Design  # noqa: E402
from tensegrity_mj.studies import experiments as ex  # noqa: E402


def _fly_paper_controller(env):
    """The paper's controller as the policy: its rest lengths of the active tendons are the
    actions."""
    base = env.unwrapped
    controller = base.setup.paper_controller()
    obs, _ = env.reset(seed=0)
    qs, rests, rewards, done, info = [obs[:6].copy()], [], [], False, {}
    while not done:
        cmd = controller(base.reading, base.desired_state())
        rests.append(cmd.rest_lengths.copy())
        obs, reward, terminated, truncated, info = env.step(cmd.rest_lengths[base.active_index])
        qs.append(obs[:6].copy())
        rewards.append(reward)
        done = terminated or truncated
    return np.array(qs), np.array(rests), np.array(rewards), info


@pytest.mark.slow
def test_registered_on_import_of_tensegrity_mj_gym_only():
    import subprocess
    import sys

    code = (
        "import sys, tensegrity_mj, tensegrity_mj.studies.experiments\n"
        "assert 'gymnasium' not in sys.modules\n"
        "import gymnasium, tensegrity_mj.gym\n"
        "assert 'TensegrityFlight-v0' in gymnasium.registry\n"
    )
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


@pytest.mark.slow
@pytest.mark.parametrize("action_type", ["rest_lengths", "rates"])
def test_passes_gymnasiums_env_checker(action_type):
    from gymnasium.utils.env_checker import check_env

    env = gymnasium.make(
        "TensegrityFlight-v0", scenario="throttle", duration=0.05, action_type=action_type
    )
    check_env(env.unwrapped, skip_render_check=True)
    assert env.observation_space.shape == (30,) and env.action_space.shape == (6,)


@pytest.mark.slow
def test_paper_controller_through_the_env_matches_simulate(monkeypatch):
    design = Design.paper()
    env = gymnasium.make("TensegrityFlight-v0", design=design, scenario="elevator", duration=1.0)
    qs, rests, rewards, info = _fly_paper_controller(env)
    assert info["fault"] == "end of the scenario" and len(qs) == 1001
    # the controller's rest lengths lie inside the action bounds (nothing was clipped)
    base = env.unwrapped
    act = rests[:, base.active_index]
    assert np.all(act >= base.rest_low) and np.all(act <= base.rest_high)
    # the env steps exactly as the per-step reference loop: bit for bit
    monkeypatch.setattr(ex, "run_closed_loop", run_closed_loop_reference)
    ref = ex.run_experiment("elevator", design=design, duration=1.0).result
    np.testing.assert_array_equal(qs, ref.q)
    np.testing.assert_array_equal(
        rests, ref.rest_lengths[:-1]
    )  # the reference also sets (not flies) the last row
    monkeypatch.undo()
    # and simulate (which may take the compiled path) to its stated round-off, 1e-10
    # (tests/test_batch.py)
    fast = ex.run_experiment("elevator", design=design, duration=1.0).result
    np.testing.assert_allclose(qs, fast.q, rtol=0, atol=1e-10)
    # the reward is minus the tracking error here (no slack, bars far, inside D)
    err = np.linalg.norm(ref.q[1:] - ref.q_des[1:], axis=1)
    np.testing.assert_allclose(rewards, -err, rtol=0, atol=1e-15)


@pytest.mark.slow
def test_other_design_and_scenario_as_options():
    design = Design.from_degrees(55, 50, bar_length=4.0)
    env = gymnasium.make(
        "TensegrityFlight-v0", design=design, scenario="robust-plus", duration=0.02
    )
    obs, _ = env.reset(seed=1)
    assert env.unwrapped.design.mass == pytest.approx(1.5 * design.mass)
    np.testing.assert_allclose(
        obs[:6], obs[12:18], atol=1e-12
    )  # starts on the desired pose, at rest
    env.unwrapped.setup.desired[0][0]
    with pytest.raises(TensegrityError, match="unknown scenario"):
        gymnasium.make("TensegrityFlight-v0", scenario="barrel-roll")
    with pytest.raises(TensegrityError, match="action_type"):
        gymnasium.make("TensegrityFlight-v0", duration=0.02, action_type="torques")


@pytest.mark.slow
def test_slack_tendons_end_in_termination_and_penalties():
    # every active rest length at its upper bound: the saddles go slack and the cabin drops out of D
    env = gymnasium.make("TensegrityFlight-v0", scenario="throttle", duration=2.0)
    env.reset(seed=0)
    high = env.action_space.high
    for _ in range(2000):
        obs, reward, terminated, truncated, info = env.step(high)
        if terminated or truncated:
            break
    assert terminated and info["fault"] in ("state left D", "bars touch")
    assert reward < -env.unwrapped.weights["domain"] * 0.99 or info["fault"] == "bars touch"


@pytest.mark.slow
def test_rgb_array_render_draws_the_cabin():
    from tensegrity_mj.outputs.render import gl_backend

    try:
        gl_backend()
    except TensegrityError as exc:
        pytest.skip(str(exc))
    env = gymnasium.make(
        "TensegrityFlight-v0",
        scenario="throttle",
        duration=0.05,
        render_mode="rgb_array",
        width=320,
        height=240,
    )
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8 and frame.std() > 10
    env.step(env.unwrapped.setup.passive_rest_lengths[env.unwrapped.active_index])
    # the drawn model holds the rest lengths in force
    model = env.unwrapped._renderer.model
    np.testing.assert_array_equal(model.tendon_lengthspring[:, 1], env.unwrapped.rest)
    env.close()


@pytest.mark.slow
def test_action_bounds_come_from_the_design():
    env = gymnasium.make("TensegrityFlight-v0", scenario="throttle", duration=0.02)
    base = env.unwrapped
    shortest, longest = tgym.tendon_length_range(base.design, base.setup.domain)
    np.testing.assert_array_equal(base.rest_low, 0.25 * shortest[base.active_index])
    np.testing.assert_array_equal(base.rest_high, longest[base.active_index])
    # the prestress rest lengths are inside
    rest0 = base.setup.passive_rest_lengths[base.active_index]
    assert np.all((base.rest_low < rest0) & (rest0 < base.rest_high))
