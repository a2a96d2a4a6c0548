"""The robosuite push task: its action semantics, its goal-based success, and physical pushes."""
import numpy as np
import pytest

import sim_envs
from sim_envs.robosuite_push import SUCCESS_DISTANCE_M


@pytest.fixture(scope="module")
def env():
    env = sim_envs.make("vp2/RobosuitePush-v1")
    yield env.unwrapped
    env.close()


def _move_to(env, target, steps):
    for _ in range(steps):
        hand = env._observation_state()[:3]
        env.step(np.r_[np.clip((target - hand) / 0.05, -1, 1), 0.0].astype(np.float32))


def test_an_action_moves_the_gripper_by_five_centimetres_per_unit(env):
    env.reset(seed=0)
    start = env._observation_state()[:3].copy()
    env.step(np.array([1.0, 0.0, 0.0, 0.0], np.float32))
    moved = env._observation_state()[:3] - start
    assert moved[0] == pytest.approx(0.05, abs=0.005)
    assert abs(moved[1]) < 0.005 and abs(moved[2]) < 0.005


def test_success_is_false_at_reset_and_true_in_the_goal_state(env):
    env.reset(seed=2)
    initial = env.get_state()
    goal = initial.copy()
    cube_x = 1 + env.scene.object_qpos_addresses[0]  # state = [time, qpos, ...]
    goal[cube_x] += 0.15
    assert not env.success(goal)
    assert env.score(goal) == pytest.approx(0.15)
    env.set_state(goal)
    assert env.success(goal)
    goal[cube_x] += SUCCESS_DISTANCE_M * 1.2
    assert not env.success(goal)


def test_a_scripted_push_moves_the_object_it_pushes(env):
    env.reset(seed=3)
    cube = env.object_positions()[0].copy()
    start = env.get_state()
    _move_to(env, cube + np.array([-0.12, 0.0, 0.12]), 4)
    _move_to(env, cube + np.array([-0.12, 0.0, 0.0]), 2)
    _move_to(env, cube + np.array([0.15, 0.0, 0.0]), 6)
    moved = env.object_positions() - env.object_positions(start)
    assert moved[0, 0] > 0.08, "the cube was not pushed forward"
    assert np.abs(moved[0, 2]) < 0.01, "the cube left the table surface"
    assert env.score(start) > 0.08


@pytest.mark.renders
def test_textures_are_part_of_the_state(env):
    env.reset(seed=4)
    saved, frame = env.get_state(), env.render()
    env.reset(seed=5)
    env.set_state(saved)
    np.testing.assert_array_equal(env.render(), frame)


def test_an_unstable_step_raises_instead_of_returning_a_reset_scene(env):
    import mujoco

    from sim_envs.base import SimulationUnstableError

    env.reset(seed=0)
    env.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number = 1  # what mj_step records when it resets the data
    with pytest.raises(SimulationUnstableError, match="unstable at step 1"):
        env.step(np.zeros(4, np.float32))
    env.step(np.zeros(4, np.float32))  # the next step is judged afresh
