"""RoboDesk scripts: each noise-free script still solves its task on one known seed, and `data-gen tasks` uses them.

The seeds are regression fixtures (instance seeds of the robodesk suite, suite seed 0), picked where the script
succeeds; benchmarks/bench_scripted_policies.py measures how often it does over many seeds.
"""
import sim_envs  # noqa: F401  (fixes the GL backend before mujoco loads)

import numpy as np
import pytest

from data_gen.cli import main as data_gen_main
from data_gen.policies import NoiseConfig, make_policy, scripted_env_ids
from data_gen.policies.robodesk_scripts import TASK_OF_ENV_ID, RoboDeskScript
from data_gen.task_sets import load_task_file
from sim_envs.base import EPISODE_STEPS

# env id -> (reset seed, the step by which the noise-free script has solved the task on it)
SOLVED_SEEDS = {
    "vp2/RoboDesk-PushRed-v1": (4186630518, 7),
    "vp2/RoboDesk-PushGreen-v1": (1824478994, 9),
    "vp2/RoboDesk-PushBlue-v1": (2215872331, 4),
    "vp2/RoboDesk-OpenSlide-v1": (2715538967, 23),  # the slide's friction: longer than an episode
    "vp2/RoboDesk-OpenDrawer-v1": (1238339811, 8),
    "vp2/RoboDesk-UprightBlockOffTable-v1": (1143606677, 14),
    "vp2/RoboDesk-FlatBlockOffTable-v1": (2616194026, 10),
}


def test_every_robodesk_env_has_a_script():
    assert set(SOLVED_SEEDS) == set(TASK_OF_ENV_ID)
    for env_id, task in TASK_OF_ENV_ID.items():
        assert env_id in scripted_env_ids()
        policy = make_policy("scripted", env_id, NoiseConfig())
        assert isinstance(policy, RoboDeskScript) and policy.task == task


@pytest.mark.parametrize("env_id", sorted(SOLVED_SEEDS))
def test_noise_free_script_solves_its_task_on_a_known_seed(env_id):
    seed, solved_by = SOLVED_SEEDS[env_id]
    env = sim_envs.make(env_id)
    policy = make_policy("scripted", env_id, NoiseConfig())
    observation, _ = env.reset(seed=seed)
    policy.reset(env, np.random.default_rng(seed), 0)
    solved_at = None
    for step in range(1, max(EPISODE_STEPS, solved_by) + 1):
        action = np.asarray(policy.act(env, observation), dtype=np.float32)
        assert action.shape == (5,) and np.all(np.abs(action) <= 1.0)
        observation, *_ = env.unwrapped.step(action)  # no 15-step truncation
        if env.unwrapped.success():
            solved_at = step
            break
    env.close()
    assert solved_at is not None and solved_at <= solved_by, f"solved at step {solved_at}, expected by {solved_by}"


def test_data_gen_tasks_builds_robodesk_instances(tmp_path):
    argv = ["tasks", "--suite", "robodesk", "--env", "vp2/RoboDesk-PushRed-v1", "--instances", "2",
            "--no-progress", "--out", str(tmp_path)]
    assert data_gen_main(argv) == 0
    instances = load_task_file(str(tmp_path / "RoboDesk-PushRed-v1.hdf5"))
    assert len(instances) == 2
    env = sim_envs.make("vp2/RoboDesk-PushRed-v1")
    for instance in instances:
        env.reset(seed=instance.seed)
        assert not env.unwrapped.success()
        env.unwrapped.set_state(instance.goal_state)  # the goal is the first solved state
        assert env.unwrapped.success()
        np.testing.assert_array_equal(env.render(), instance.goal_image)
    env.close()


# --- vp2/RoboDesk-*-v2: VP²'s own scripts ----------------------------------------------------------------------------

def test_v2_envs_get_vp2s_scripts_and_its_unclipped_noise():
    from data_gen.policies.base import Perturbed
    from data_gen.policies.vp2_robodesk_scripts import VP2RoboDeskScript

    for env_id, task in TASK_OF_ENV_ID.items():
        v2 = env_id.replace("-v1", "-v2")
        assert isinstance(make_policy("scripted", v2, NoiseConfig()), VP2RoboDeskScript)
        noisy = make_policy("scripted", v2, NoiseConfig(std=0.1))
        assert isinstance(noisy, Perturbed) and not noisy.clip and noisy.policy.task == task


def test_the_proportional_step_keeps_the_originals_short_step_arithmetic():
    from data_gen.policies.vp2_robodesk_scripts import proportional_step

    np.testing.assert_allclose(proportional_step(np.zeros(3), np.array([0.3, 0, 0])), [1.5, 0, 0])  # not clipped
    # shorter than 0.1 after the gain: the scaled offset over the unscaled distance, times 0.1 (length 5 × 0.1)
    np.testing.assert_allclose(proportional_step(np.zeros(3), np.array([0.01, 0, 0])), [0.5, 0, 0])
    np.testing.assert_allclose(proportional_step(np.zeros(3), np.array([0.0, 0.01, 0]), (5.0, 2.0, 5.0)), [0, 0.2, 0])


def test_v2_applies_actions_beyond_one_as_the_package_does_and_v1_clips_them():
    moved = {}
    for version in ("v1", "v2"):
        env = sim_envs.make(f"vp2/RoboDesk-PushBlue-{version}").unwrapped
        for size in (1.0, 2.0):
            env.reset(seed=3)
            start = env.end_effector_position()
            env.step(np.array([0.0, 0.0, size, 0.0, 0.0]))
            moved[version, size] = env.end_effector_position()[2] - start[2]
        env.close()
    assert moved["v1", 2.0] == pytest.approx(moved["v1", 1.0], abs=1e-9)
    assert moved["v2", 2.0] > 1.5 * moved["v2", 1.0] > 0.1


def test_vp2s_button_script_presses_the_blue_button():
    env = sim_envs.make("vp2/RoboDesk-PushBlue-v2")
    observation, _ = env.reset(seed=1)
    policy = make_policy("scripted", "vp2/RoboDesk-PushBlue-v2", NoiseConfig())
    policy.reset(env, np.random.default_rng(0), 0)
    solved_at = None
    for step in range(8):
        observation = env.step(policy.act(env, observation))[0]
        if env.unwrapped.success():
            solved_at = step + 1
            break
    assert solved_at is not None, "VP²'s script did not press the blue button in 8 steps from reset seed 1"
    env.close()
