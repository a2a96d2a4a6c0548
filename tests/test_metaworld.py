"""Meta-World envs: seeding, exact state round trips, Meta-World's own physics and success, upright frames."""
from __future__ import annotations

import sim_envs  # noqa: F401  (fixes the GL backend before mujoco loads)

import mujoco
import numpy as np
import pytest

from sim_envs.base import get_physics_state
from sim_envs.metaworld_tasks import OBSERVATION_STATE_DIM, TASKS, MetaWorldEnv
from sim_envs.registry import METAWORLD_TASKS


@pytest.fixture(scope="module", params=list(TASKS))
def env_pair(request):
    """Two instances of one task, built once per module: building a Meta-World env compiles its XML."""
    envs = (MetaWorldEnv(request.param), MetaWorldEnv(request.param))
    yield envs
    for env in envs:
        env.close()


def random_actions(seed: int, count: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1.0, 1.0, size=(count, 4))


def solved_state(env: MetaWorldEnv) -> np.ndarray:
    """The current state with the task done, from simulator quantities: the puck moved onto Meta-World's goal (at
    rest, same height), or the button pushed along its joint until its tip meets Meta-World's target (the hole)."""
    state = env.get_state()
    qpos_start = 1  # the state vector starts with time
    joint = env.model.joint(env.task_spec.object_joint)
    address = qpos_start + int(joint.qposadr[0])
    if env.model.jnt_type[joint.id] == mujoco.mjtJoint.mjJNT_FREE:
        state[address:address + 2] = env.metaworld._target_pos[:2]
    else:
        tip, target = env.metaworld._get_pos_objects(), env.metaworld._target_pos
        travel_axis = env.data.xaxis[joint.id]  # world direction of increasing joint position
        state[address] += np.dot(target - tip, travel_axis)
    return state


def test_unknown_task_names_the_valid_ones():
    with pytest.raises(ValueError, match="push-v3.*button-press-wall-v3"):
        MetaWorldEnv("pick-place-v2")


def test_registered_tasks_are_the_wrapped_ones():
    assert set(METAWORLD_TASKS.values()) == set(TASKS)


def test_not_solved_after_reset_and_solved_in_the_solved_configuration(env_pair):
    env, _ = env_pair
    for seed in (0, 1, 2):
        env.reset(seed=seed)
        assert not env.success()
        assert env.score() > env.task_spec.success_distance_m
        start = env.get_state()
        goal = solved_state(env)
        assert not env.success(goal)
        env.set_state(goal)
        assert env.success(), f"seed {seed}: score {env.score():.4f}"
        assert env.score() < 1e-6
        assert env.success(goal) and env.score(goal) == 0.0
        env.set_state(start)
        assert env.score(goal) > 0.0


def test_success_threshold_matches_metaworld(env_pair):
    """Our goal-state threshold is the one Meta-World's evaluate_state applies to its own goal."""
    env, _ = env_pair
    env.reset(seed=3)
    start, goal = env.get_state(), solved_state(env)
    threshold = env.task_spec.success_distance_m
    address = 1 + int(env.model.joint(env.task_spec.object_joint).qposadr[0])  # puck x, or button displacement
    back = np.sign(start[address] - goal[address])  # towards the start: the button is half pressed, not overpressed
    for fraction, expected in ((0.9, True), (1.1, False)):
        state = goal.copy()
        state[address] += back * fraction * threshold
        env.set_state(state)
        assert env.success() is expected
        assert env.success(goal) is expected
        assert env.score() == pytest.approx(fraction * threshold, abs=1e-6)


def test_same_seed_same_episode_different_seed_different_start(env_pair):
    first, second = env_pair
    second.reset(seed=11)
    second.step(random_actions(0, 1)[0])  # a different history before the same seed must not matter
    observations = []
    for env in env_pair:
        observation, _ = env.reset(seed=5)
        observations.append(observation)
    np.testing.assert_array_equal(first.get_state(), second.get_state())
    np.testing.assert_array_equal(observations[0]["image"], observations[1]["image"])
    for action in random_actions(1, 3):
        results = [env.step(action)[0] for env in env_pair]
        np.testing.assert_array_equal(results[0]["state"], results[1]["state"])
        np.testing.assert_array_equal(results[0]["image"], results[1]["image"])
    starts = set()
    for seed in range(4):
        observation, _ = first.reset(seed=seed)
        starts.add(tuple(np.round(observation["state"][4:], 6)))  # object and goal
    assert len(starts) == 4


def test_state_round_trip_across_instances(env_pair):
    source, target = env_pair
    source.reset(seed=1)
    for action in random_actions(2, 3):
        source.step(action)
    target.reset(seed=2)
    state = source.get_state()
    target.set_state(state)
    np.testing.assert_array_equal(target.get_state(), state)
    np.testing.assert_array_equal(target.render(), source.render())
    assert target.success() == source.success() and target.score() == source.score()
    for action in random_actions(3, 2):
        stepped = [env.step(action)[0] for env in env_pair]
        np.testing.assert_array_equal(source.get_state(), target.get_state())
        np.testing.assert_array_equal(stepped[0]["image"], stepped[1]["image"])


def test_physics_is_metaworlds_step(env_pair):
    """One env step is bit-identical to ``action_repeat`` calls of Meta-World's own ``step``."""
    env, _ = env_pair
    env.reset(seed=4)
    env.step(random_actions(4, 1)[0])
    start, action = env.get_state(), random_actions(5, 1)[0]
    env.step(action)
    ours = get_physics_state(env.model, env.data)
    env.set_state(start)
    env.metaworld.curr_path_length = 0
    for _ in range(env.config.action_repeat):
        env.metaworld.step(action)
    np.testing.assert_array_equal(get_physics_state(env.model, env.data), ours)


@pytest.mark.renders
def test_observation_and_frame(env_pair):
    env, _ = env_pair
    observation, _ = env.reset(seed=6)
    assert env.observation_space.contains(observation)
    assert observation["state"].shape == (OBSERVATION_STATE_DIM,) and np.isfinite(observation["state"]).all()
    np.testing.assert_array_equal(observation["state"][:3], env.data.body("hand").xpos)
    image = observation["image"]
    assert image.shape == (64, 64, 3) and image.dtype == np.uint8
    # Upright: the empty background (black, no skybox) is seen above the table, never below it, and the bottom rows
    # show the brown table top (red above blue).
    background = (image.max(axis=2) < 8)
    assert background[:32].sum() > 50 and background[32:].sum() == 0
    bottom = image[-8:].reshape(-1, 3).astype(int)
    assert (bottom[:, 0] > bottom[:, 2]).mean() > 0.9


def test_make_through_the_registry():
    env = sim_envs.make("vp2/MetaWorld-ButtonPress-v0")
    observation, _ = env.reset(seed=0)
    assert observation["image"].shape == (64, 64, 3)
    assert env.unwrapped.task == "button-press-v3"
    env.close()
