"""The benchmark's push, vp2/RobosuitePush-v2: exact state round trips, success from simulator state, VP²'s camera
with an anti-aliased frame, the protocol's pusher, and (slow) parity with the robosuite reference."""
import os

import numpy as np
import pytest

import sim_envs
from data_gen.policies.vp2_pusher import PushPlan, VP2PusherConfig, keep_push, pusher_action
from sim_envs.render import RenderConfig, Renderer
from sim_envs.robosuite_push_v2 import SUCCESS_DISTANCE_M, RobosuitePushV2Config, RobosuitePushV2Env
from sim_envs.robosuite_reference import area_downsample
from sim_envs.robosuite_scene import RENDER_GROUP, VP2_CAMERA, VP2_CAMERA_POSE


@pytest.fixture(scope="module")
def env():
    env = sim_envs.make("vp2/RobosuitePush-v2")
    yield env.unwrapped
    env.close()


def _push_actions(env, steps, seed):
    """The protocol's pusher on the ball's neighbour object, so that contact happens within a few steps."""
    rng = np.random.default_rng(seed)
    plan = PushPlan(0, np.clip(env.object_positions()[0, :2] + [0.3, 0.0], -0.35, 0.35))
    config = VP2PusherConfig()
    actions = []
    for t in range(1, steps + 1):
        action = pusher_action(config, t, env.hand_position(), env.object_positions(), plan, rng)
        env.step(action.astype(np.float32))
        actions.append(action)
    return actions


@pytest.mark.renders
def test_a_saved_state_replays_the_same_steps_and_frames_bit_for_bit(env):
    env.reset(seed=5)
    _push_actions(env, 3, seed=0)
    saved = env.get_state()
    actions = [np.array([0.8, -0.3, -0.5, 0.0]), np.array([-0.2, 0.9, 0.1, 1.0]), np.array([0.5, 0.5, -1.0, -1.0])]
    first = [(env.step(a.astype(np.float32))[0]["state"], env.render()) for a in actions]
    env.reset(seed=99)  # another arrangement and other textures in between
    env.set_state(saved)
    second = [(env.step(a.astype(np.float32))[0]["state"], env.render()) for a in actions]
    for (state_a, frame_a), (state_b, frame_b) in zip(first, second):
        np.testing.assert_array_equal(state_a, state_b)
        np.testing.assert_array_equal(frame_a, frame_b)


def test_a_reset_after_an_episode_is_a_fresh_envs_reset_bit_for_bit(env):
    """The controller's gains live in the model: a reset must not carry the last episode's into the solver's warm
    start (collection, task sets and resumed jobs reset one env many times)."""
    env.reset(seed=3)
    _push_actions(env, 3, seed=0)
    env.reset(seed=5)
    fresh = RobosuitePushV2Env()
    fresh.reset(seed=5)
    np.testing.assert_array_equal(env.get_state(), fresh.get_state())
    fresh.close()


def test_an_action_moves_the_hand_towards_five_centimetres_per_unit(env):
    env.reset(seed=1)
    start = env.hand_position()
    env.step(np.array([0.0, 1.0, 0.0, 0.0], np.float32))
    moved = env.hand_position() - start
    assert 0.035 < moved[1] < 0.055, moved  # OSC at kp 150 settles within 1 s, a little short of the goal
    assert abs(moved[0]) < 0.01 and abs(moved[2]) < 0.01


def test_success_is_read_from_the_objects_in_simulator_state(env):
    env.reset(seed=2)
    goal = env.get_state()
    assert env.success(goal) and env.score(goal) == 0.0
    moved = goal.copy()
    ball_x = 1 + env.scene.object_qpos_addresses[3]  # state = [time, qpos, ...]
    moved[ball_x] += 0.8 * SUCCESS_DISTANCE_M
    assert env.success(moved)
    moved[ball_x] += 0.4 * SUCCESS_DISTANCE_M
    assert not env.success(moved)
    assert env.score(moved) == pytest.approx(1.2 * SUCCESS_DISTANCE_M)
    with pytest.raises(ValueError, match="goal_state"):
        env.success()


@pytest.mark.renders
def test_the_frame_is_vp2s_camera_anti_aliased_like_a_256_render_area_downsampled(env):
    camera = env.model.camera(VP2_CAMERA)
    position, quaternion = (np.array(VP2_CAMERA_POSE[key].split(), float) for key in ("pos", "quat"))
    np.testing.assert_allclose(camera.pos, position, atol=1e-9)
    np.testing.assert_allclose(abs(camera.quat @ quaternion / np.linalg.norm(quaternion)), 1.0, atol=1e-6)
    env.reset(seed=3)
    fine = Renderer(env.model, RenderConfig(height=256, width=256, camera=VP2_CAMERA,
                                            visible_geom_groups=(RENDER_GROUP,)))
    reference = area_downsample(fine.render(env.data), 64).astype(np.float64)
    fine.close()
    aliased = RobosuitePushV2Env(RobosuitePushV2Config(supersample=1))
    aliased.reset(seed=0)
    aliased.set_state(env.get_state())

    def psnr(frame):
        return 10 * np.log10(255.0 ** 2 / np.mean((frame.astype(np.float64) - reference) ** 2))
    assert psnr(env.render()) > 30.0
    assert psnr(env.render()) > psnr(aliased.render()) + 2.0
    aliased.close()


@pytest.mark.renders
def test_the_objects_wear_the_forks_own_textures_and_robosuites_stock_ones_are_an_option(env):
    """VP²'s PushCenterMulti draws each object's image from the fork's 13 (shipped with the package); robosuite's
    stock 13 (task set 5) fill the same slots, so the state, texture draws included, is the same under both."""
    from sim_envs.robosuite_scene import texture_files

    assert all(os.path.exists(path) for path in texture_files("vp2"))
    stock = RobosuitePushV2Env(RobosuitePushV2Config(textures="stock"))
    env.reset(seed=5)
    stock.reset(seed=5)
    np.testing.assert_array_equal(env.get_state(), stock.get_state())
    changed = np.abs(env.render().astype(int) - stock.render().astype(int)).sum(axis=2) > 30
    assert 50 < changed.sum() < 0.5 * changed.size  # the objects' pixels, not the table's or the arm's
    stock.close()
    with pytest.raises(ValueError, match="textures: unknown 'fork'; valid choices: vp2, stock"):
        RobosuitePushV2Config(textures="fork")


@pytest.mark.renders
def test_the_hand_sits_near_the_top_of_the_frame_and_the_objects_below_it(env):
    env.reset(seed=4)
    before = env.render().astype(int)
    env.step(np.array([0.0, 0.0, 1.0, 0.0], np.float32))  # lift the hand: only its pixels change
    changed = np.abs(env.render().astype(int) - before).sum(axis=2) > 30
    rows = np.nonzero(changed.any(axis=1))[0]
    assert len(rows) and rows.mean() < 32, "the hand is not in the upper half of VP²'s frame"


def test_the_pusher_keeps_a_push_only_if_an_object_moved_eight_centimetres_and_none_fell():
    config = VP2PusherConfig()
    start = np.zeros((4, 3))
    pushed = start.copy()
    pushed[1, 0] = 0.09
    assert keep_push(config, start, pushed, target_object=1)
    ball_only = start.copy()
    ball_only[3, 0] = 0.3
    assert not keep_push(config, start, ball_only, target_object=0)  # the ball counts only as the target
    assert keep_push(config, start, ball_only, target_object=3)
    fell = pushed.copy()
    fell[2, 2] = -0.6
    assert not keep_push(config, start, fell, target_object=1)


def test_the_pusher_descends_at_its_steps_and_stops_at_the_workspace_bound():
    config, plan = VP2PusherConfig(noise_std=0.0), PushPlan(0, np.array([0.3, 0.0]))
    objects = np.array([[0.1, 0.0, 0.83]] * 4)
    high, low = np.array([-0.2, 0.0, 0.95]), np.array([-0.2, 0.0, 0.84])
    rng = np.random.default_rng(0)
    assert pusher_action(config, 2, high, objects, plan, rng)[2] == pytest.approx(-0.75)
    assert pusher_action(config, 12, high, objects, plan, rng)[:2] == pytest.approx([0.0, 0.0])
    assert pusher_action(config, 12, low, objects, plan, rng)[0] == pytest.approx(0.6)  # gain 3 on the object's error
    beyond = np.array([0.36, 0.0, 0.84])
    assert pusher_action(config, 16, beyond, objects, plan, rng)[0] == 0.0


def test_the_task_set_starts_partway_along_the_push_and_old_files_still_load():
    from data_gen.task_sets import PARTWAY_STARTS, load_task_file
    from vp2_eval.suites import task_file

    instances = load_task_file(task_file("vp2/RobosuitePush-v2"))
    start, _ = PARTWAY_STARTS["vp2/RobosuitePush-v2"]
    assert {i.start_index for i in instances} == {start} and {i.task_set_version for i in instances} == {7}
    env = sim_envs.make("vp2/RobosuitePush-v2").unwrapped
    env.reset(seed=instances[0].seed)
    env.set_state(instances[0].initial_state)
    assert not env.success(instances[0].goal_state)
    env.close()
    legacy = load_task_file(task_file("vp2/RobosuitePush-v1"))
    assert legacy[0].task_set_version == 3 and legacy[0].start_index == 0


@pytest.mark.slow
def test_v2_follows_the_robosuite_reference_through_scripted_pushes():
    import os
    import sys

    sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    from benchmarks.parity_robosuite import play, start_from_reference
    from data_gen.policies.vp2_pusher import plan_push
    from sim_envs.robosuite_reference import PushCenterMultiReference

    reference, env = PushCenterMultiReference(), RobosuitePushV2Env()
    config, timing = VP2PusherConfig(), {"reference": [], "v2": []}
    for seed in (3, 6):
        start_from_reference(reference, env, seed)
        rng = np.random.default_rng(seed)
        plan = plan_push(config, reference.object_positions(), seed % 4, rng)
        errors = play(reference, env, lambda t: pusher_action(config, t, reference.hand_position(),
                                                              reference.object_positions(), plan, rng),
                      15, timing)
        assert errors[:, 0].max() < 0.01, "the hand left the reference's path"
        assert errors[-1, 1:].max() < 0.01, "an object ended more than 1 cm from the reference's"
    reference.close()
    env.close()
