"""The simulator oracle plays each sequence from the synced state, exactly as the env would; planning processes
keep the memory they free."""
import subprocess
import sys

import numpy as np
import pytest

import sim_envs
from vp2_eval.costs import pixel_sse
from vp2_eval.models import SimulatorModel


@pytest.mark.renders
def test_the_oracle_predicts_what_the_env_does():
    env = sim_envs.make("vp2/RobosuitePush-v1").unwrapped
    env.reset(seed=3)
    state = env.get_state()
    actions = np.random.default_rng(0).uniform(-1, 1, size=(2, 4, 4))
    model = SimulatorModel("vp2/RobosuitePush-v1", workers=1)
    model.sync(state)
    predicted = model.predict(np.zeros((2, 2, 64, 64, 3)), actions)
    assert predicted.shape == (2, 4, 64, 64, 3) and predicted.dtype == np.float32
    goal = env.get_state()
    _, scores, solved = model.play(actions, goal_state=goal)  # the task judged after every frame, as diagnose reads it
    for s in range(2):
        env.set_state(state)
        expected = [env.render()] + [env.step(a.astype(np.float32))[0]["image"] for a in actions[s, 1:]]
        np.testing.assert_array_equal((predicted[s] * 255).round().astype(np.uint8), np.stack(expected))
        assert scores[s, 0] == 0.0 and solved[s, 0]  # frame 0 is the state itself, here the goal
        assert scores[s, -1] == env.score(goal) and solved[s, -1] == env.success(goal)
    model.close()
    env.close()


def test_the_replaying_oracle_starts_one_step_back_after_a_zero_action_as_vp2s_simulator_model():
    """VP²'s simulator model restores the state before the last action, plays a zero action, the last action again,
    then the plan; "current" plays from the present. Both frame sequences are the env's own."""
    env = sim_envs.make("vp2/RobosuitePush-v1").unwrapped
    env.reset(seed=3)
    before = env.get_state()
    last_action = np.array([0.8, -0.5, 0.0, 0.0])
    env.step(last_action.astype(np.float32))
    now = env.get_state()
    actions = np.random.default_rng(1).uniform(-1, 1, size=(2, 3, 4))
    actions[:, 0] = last_action
    replaying = SimulatorModel("vp2/RobosuitePush-v1", workers=1, start="replay")
    replaying.sync(now, before)
    replayed = (replaying.predict(np.zeros((2, 2, 64, 64, 3)), actions) * 255).round().astype(np.uint8)
    current = SimulatorModel("vp2/RobosuitePush-v1", workers=1, start="current")
    current.sync(now, before)
    exact = (current.predict(np.zeros((2, 2, 64, 64, 3)), actions) * 255).round().astype(np.uint8)
    for s in range(2):
        env.set_state(before)
        env.step(np.zeros(4, np.float32))
        expected = [env.step(a.astype(np.float32))[0]["image"] for a in actions[s]]
        np.testing.assert_array_equal(replayed[s], np.stack(expected))
        env.set_state(now)
        expected = [env.render()] + [env.step(a.astype(np.float32))[0]["image"] for a in actions[s, 1:]]
        np.testing.assert_array_equal(exact[s], np.stack(expected))
    assert not np.array_equal(replayed, exact)  # the pause moves the arm's start: the two are different predictions
    with pytest.raises(ValueError, match="oracle-start: unknown 'past'; valid choices: replay, current"):
        SimulatorModel("vp2/RobosuitePush-v1", workers=1, start="past")
    replaying.close()
    current.close()
    env.close()


def test_pixel_sse_sums_every_frame_and_checks_the_goal_size():
    predicted = np.zeros((2, 3, 64, 64, 3))
    predicted[1, 2, 0, 0, 0] = 0.5
    goal = np.zeros((64, 64, 3))
    np.testing.assert_allclose(pixel_sse(predicted, goal), [0.0, 0.25])
    with pytest.raises(ValueError, match="goal image has shape"):
        pixel_sse(predicted, np.zeros((32, 32, 3)))


@pytest.mark.parametrize("model, task, action_dim", [
    ("adaworld", "vp2/RobosuitePush-v2", 4), ("adaworld", "vp2/RoboDesk-PushRed-v1", 5),
    ("action-agnostic", "vp2/RobosuitePush-v2", 4), ("action-agnostic", "vp2/RoboDesk-PushRed-v1", 5),
    ("optical-flow", "vp2/RobosuitePush-v2", 4), ("optical-flow", "vp2/RoboDesk-PushRed-v1", 5),
    ("adaworld-discrete", "vp2/RobosuitePush-v2", 4), ("adaworld-discrete", "vp2/RoboDesk-PushRed-v1", 5)])
def test_the_committed_checkpoints_load_under_their_registered_model_names(model, task, action_dim):
    """What `vp2-eval run --model M --checkpoint checkpoints/<M>` builds, found by entry point as a user's model would
    be: the task's action-space subfolder, the right condition, frames predicted from a context."""
    import os

    from vp2_eval.models import installed_models, load_user_model

    folder = os.path.join(os.path.dirname(__file__), "..", "checkpoints", model.replace("-", "_"))
    planning_model = load_user_model(installed_models()[model], task, action_dim, folder,
                                     {"threads": 1, "sampling_steps": 1}, name=model)
    context = np.random.default_rng(0).uniform(0, 1, (2, 2, 64, 64, 3)).astype(np.float32)  # as the planner gives it
    frames = planning_model.predict(context, np.zeros((2, 3, action_dim), np.float32))
    assert frames.shape == (2, 3, 64, 64, 3) and 0.0 <= frames.min() and frames.max() <= 1.0
    assert len(planning_model.fingerprint()) == 16


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's allocator")
def test_a_planning_process_keeps_the_memory_it_freed():
    """Planning allocates each call's frames afresh; pages handed back to the kernel cost ~50 µs each to touch
    again in a VM that reports free pages to its host (seconds per call), so vp2-eval's processes keep them."""
    script = """
import numpy as np
from vp2_eval.memory import keep_freed_memory
def rss_mb():
    return int(open("/proc/self/statm").read().split()[1]) * 4096 / 2**20
assert keep_freed_memory()
frames = np.ones((200, 11, 64, 64, 3), np.float32)  # a 200-sample plan's predicted batch, 108 MB
held = rss_mb()
del frames
print(held - rss_mb())
"""
    returned_mb = float(subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                                       check=True).stdout)
    assert returned_mb < 1.0


def test_the_probe_leaves_a_sampling_models_plans_unchanged():
    """vp2-eval probes every model with one sample before the first episode; our world models sample noise, and
    restore their generator after the probe, so a probed model plans as an unprobed one (and as before the probe)."""
    import os

    from vp2_eval.api import CheckedModel
    from vp2_eval.models import installed_models, load_user_model

    folder = os.path.join(os.path.dirname(__file__), "..", "checkpoints", "adaworld")
    build = lambda: load_user_model(installed_models()["adaworld"], "vp2/RobosuitePush-v2", 4, folder,  # noqa: E731
                                    {"threads": 1, "sampling_steps": 1}, name="adaworld")
    context = np.random.default_rng(0).uniform(0, 1, (2, 2, 64, 64, 3)).astype(np.float32)
    actions = np.random.default_rng(1).uniform(-1, 1, (2, 3, 4)).astype(np.float32)
    probed = CheckedModel(build(), name="adaworld")
    probed.probe(4, 11)
    fresh = build()
    first = fresh.predict(context, actions)
    np.testing.assert_array_equal(probed.predict(context, actions), first)
    assert not np.array_equal(fresh.predict(context, actions), first)  # its draws do move on from call to call


def test_the_true_success_cost_scores_each_frame_by_the_simulators_own_success():
    """The oracle's RoboDesk cost with a perfect classifier: pixel SSE plus ±logit(0.99) per frame, by the success
    the simulator reports for that frame; a pressing sequence earns it where a lifting one does not."""
    from data_gen.policies import NoiseConfig, make_policy
    from vp2_eval.costs import TRUE_SUCCESS_LOGIT, TrueSuccessCost

    env_id = "vp2/RoboDesk-PushBlue-v1"
    env = sim_envs.make(env_id)
    observation, _ = env.reset(seed=2215872331)  # its script presses the button by step 4
    policy = make_policy("scripted", env_id, NoiseConfig())
    policy.reset(env, np.random.default_rng(0), 0)
    pressing = []
    for _ in range(6):
        action = np.asarray(policy.act(env, observation), np.float32)
        pressing.append(action)
        observation = env.step(action)[0]
    env.reset(seed=2215872331)
    state = env.unwrapped.get_state()
    goal = env.render().astype(np.float32) / 255.0
    lifting = np.tile(np.array([0.0, 0.0, 1.0, 0.0, -1.0], np.float32), (6, 1))
    actions = np.stack([np.concatenate([np.zeros((1, 5), np.float32), pressing]),
                        np.concatenate([np.zeros((1, 5), np.float32), lifting])])
    oracle = SimulatorModel(env_id, workers=1)
    cost = TrueSuccessCost(oracle)
    oracle.sync(state)
    frames = oracle.predict(None, actions)
    solved = oracle.last_successes
    assert solved[0].any() and not solved[1].any()
    expected = 0.5 * pixel_sse(frames, goal) - 10.0 * TRUE_SUCCESS_LOGIT * (2 * solved.sum(1) - actions.shape[1])
    np.testing.assert_allclose(cost(frames, goal), expected, rtol=1e-6)
    oracle.close()
    env.close()


def test_the_true_success_cost_is_refused_for_a_model_without_simulator_state():
    from vp2_eval.run_config import RunConfig, validate

    with pytest.raises(ValueError, match="cost: true_success .* only --model simulator"):
        validate(RunConfig(model="random", cost="true_success"))
