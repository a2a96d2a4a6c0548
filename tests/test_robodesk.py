"""RoboDesk envs: success read from simulator state, the protocol's two bug fixes, exact state restore, real frames."""
import sim_envs  # noqa: F401  (fixes the GL backend before mujoco loads)

import mujoco
import numpy as np
import pytest

from sim_envs.robodesk import BLOCKS, STATE_DIM, STATE_LAYOUT, TASKS, RoboDeskEnv


@pytest.fixture(scope="module")
def envs():
    made = {task: RoboDeskEnv(task) for task in TASKS}
    yield made
    for env in made.values():
        env.close()


def _set_joint(env: RoboDeskEnv, joint: str, value: float) -> None:
    env.data.qpos[env.scene.qpos_address(joint)] = value
    mujoco.mj_forward(env.model, env.data)


def _move_block(env: RoboDeskEnv, block: str, offset) -> None:
    address = env.scene.block_qpos_addresses[BLOCKS.index(block)]
    env.data.qpos[address:address + 3] += offset
    mujoco.mj_forward(env.model, env.data)


def _solve(env: RoboDeskEnv) -> None:
    """Put the simulator into a configuration that solves the env's task."""
    task = env.task
    if task == "open_slide":
        _set_joint(env, "slide_joint", 0.58)
    elif task == "open_drawer":
        _set_joint(env, "drawer_joint", -0.25)
    elif task.startswith("push_"):
        color = task.removeprefix("push_")
        _set_joint(env, f"{color}_button", -0.0049)
        _set_joint(env, f"{color}_light", -0.0049)
    else:
        block = task.removesuffix("_off_table")
        _move_block(env, block, (0.0, -0.5, 0.6 - env.block_positions()[BLOCKS.index(block)][2] - 0.2))


@pytest.mark.parametrize("task", TASKS)
def test_success_false_at_reset_true_when_solved(envs, task):
    env = envs[task]
    env.reset(seed=1)
    assert not env.success()
    assert env.score() > 0.0
    _solve(env)
    assert env.success()
    assert env.score() == 0.0


@pytest.mark.parametrize("task", ["upright_block_off_table", "flat_block_off_table"])
def test_one_state_scored_both_ways_vp2_ignores_the_other_blocks_strict_does_not(envs, task):
    """VP²'s compute_score resets to the scored state, so the other blocks are compared with themselves: a block off
    the table succeeds even though another block was shoved 5 cm. The strict scoring (VP²'s text) fails that state."""
    vp2, strict = envs[task], RoboDeskEnv(task, scoring="strict")
    try:
        vp2.reset(seed=2)
        _solve(vp2)
        other = next(b for b in BLOCKS if b != task.removesuffix("_off_table"))
        _move_block(vp2, other, (0.05, 0.0, 0.0))
        strict.reset(seed=0)
        strict.set_state(vp2.get_state())
        assert vp2.success() and vp2.score() == 0.0
        assert not strict.success() and strict.score() == pytest.approx(0.04)
        _move_block(vp2, other, (-0.05, 0.0, 0.0))  # back where it was: both scorings agree
        strict.set_state(vp2.get_state())
        assert vp2.success() and strict.success()
    finally:
        strict.close()


def test_the_scoring_is_an_env_kwarg_and_a_bad_one_names_the_choices():
    env = sim_envs.make("vp2/RoboDesk-UprightBlockOffTable-v1", scoring="strict")
    assert env.unwrapped.scoring == "strict"
    env.close()
    env = sim_envs.make("vp2/RoboDesk-PushRed-v1")
    assert env.unwrapped.scoring == "vp2"  # the default: as VP² runs it
    env.close()
    with pytest.raises(ValueError, match="scoring: unknown 'loose'; valid choices: vp2, strict"):
        RoboDeskEnv("upright_block_off_table", scoring="loose")


def test_reset_positions_are_copies(envs):
    env = envs["upright_block_off_table"]
    env.reset(seed=3)
    at_reset = env.reset_block_positions
    assert not np.shares_memory(env._reset_block_positions, env.data.xpos)
    _move_block(env, "ball", (0.1, 0.0, 0.0))
    np.testing.assert_array_equal(env.reset_block_positions, at_reset)
    assert not np.allclose(env.block_positions(), at_reset)


def test_observation_state_holds_positions_not_velocities(envs):
    env = envs["open_slide"]
    env.reset(seed=4)
    for block in BLOCKS:
        env.data.qvel[env.model.joint(block).dofadr[0]] = 0.3  # moving blocks: a velocity reader would show this
    observation = env._observation()
    state, offsets = observation["state"], np.cumsum([0] + [size for _, size in STATE_LAYOUT])
    layout = {name: state[start:start + size] for (name, size), start in zip(STATE_LAYOUT, offsets)}
    assert state.shape == (STATE_DIM,)
    np.testing.assert_array_equal(layout["end_effector_pos"], env.end_effector_position())
    for index, block in enumerate(BLOCKS):
        np.testing.assert_array_equal(layout[f"{block}_pose"][:3], env.block_positions()[index])
        assert layout[f"{block}_pose"][2] > 0.7  # resting on the desk top (z ≈ 0.76); a velocity would read 0 or 0.3


def test_unknown_task_names_valid_tasks():
    with pytest.raises(ValueError, match="open_slide"):
        RoboDeskEnv("stack")


@pytest.mark.renders
def test_frame_is_upright_and_not_blank(envs):
    env = envs["open_slide"]
    image = env.reset(seed=0)[0]["image"]
    assert image.shape == (64, 64, 3) and image.dtype == np.uint8
    assert image.std() > 10
    # The teal bin stands at the desk's front right, so it must show in the bottom right of the picture.
    teal = (image[..., 0] < 60) & (image[..., 1] > 100) & (image[..., 2] > 100)
    rows, cols = np.nonzero(teal)
    assert teal.sum() > 20 and rows.mean() > 40 and cols.mean() > 32


@pytest.mark.renders
def test_set_state_restores_next_state_and_frame(envs):
    env = envs["push_green"]
    env.reset(seed=5)
    env.step(np.array([0.4, -0.3, -0.5, 0.2, 0.5]))
    saved, frame_then = env.get_state(), env.render()
    action = np.array([-0.6, 0.5, 0.2, -0.4, -1.0])
    expected_observation = env.step(action)[0]
    expected_state = env.get_state()
    env.reset(seed=6)
    env.set_state(saved)
    np.testing.assert_array_equal(env.render(), frame_then)
    observation = env.step(action)[0]
    np.testing.assert_array_equal(env.get_state(), expected_state)
    np.testing.assert_array_equal(observation["image"], expected_observation["image"])
    np.testing.assert_array_equal(observation["state"], expected_observation["state"])


def test_reset_is_seeded_by_np_random_only(envs):
    env = envs["open_drawer"]
    np.random.seed(0)
    first = env.reset(seed=7)[0]["state"]
    np.random.seed(1)
    second = env.reset(seed=7)[0]["state"]
    np.testing.assert_array_equal(first, second)
    assert not np.array_equal(first, env.reset(seed=8)[0]["state"])


def test_hand_follows_the_action_with_the_elbow_at_its_limit(envs):
    """With the elbow folded onto its joint limit (as pulling the drawer leaves it), a pull towards the robot must
    still move the hand along -y and keep its height (the limit-blind IK lifted it by 28 cm in these two steps)."""
    env = envs["open_drawer"]
    env.reset(seed=3)
    elbow_low = env.model.joint("panda0_joint4").range[0]
    _set_joint(env, "panda0_joint4", elbow_low + 0.005)
    env.data.ctrl[:7] = env.data.qpos[:7]
    start = env.end_effector_position().copy()
    for _ in range(2):
        env.step(np.array([0.0, -1.0, 0.0, 0.0, -1.0], dtype=np.float32))
    moved = env.end_effector_position() - start
    assert moved[1] < -0.08, f"the hand moved only {moved[1]:.3f} m along -y"
    assert abs(moved[2]) < 0.06, f"the hand's height changed by {moved[2]:.3f} m"  # limit-blind: +0.28
    assert env.data.qpos[env.scene.qpos_address("panda0_joint4")] >= elbow_low - 1e-3


def test_the_package_controls_ik_is_dm_controls_solve_bit_for_bit():
    """vp2/RoboDesk-*-v2's controller ports dm_control's qpos_from_site_pose, which the robodesk package calls 50
    times an action: from the same joints and target, both land on the same joints, to the last bit (near
    convergence dm_control's lstsq turns round-off into a null-space step of millimetres; a port that is only
    equal to round-off parts from the package by centimetres within a few steps of contact)."""
    from dm_control import mujoco as dm_mujoco
    from dm_control.utils.inverse_kinematics import qpos_from_site_pose

    from sim_envs.robodesk_scene import desk_xml_path

    env = sim_envs.make("vp2/RoboDesk-PushRed-v2").unwrapped
    physics = dm_mujoco.Physics.from_xml_path(desk_xml_path())
    rng = np.random.default_rng(0)
    for _ in range(40):
        env.reset(seed=int(rng.integers(1000)))
        hand = env.data.site_xpos[env.scene.end_effector_site].copy()
        target = hand + 0.01 * rng.uniform(-2, 2, 3)  # one control update's target at the package's scale
        physics.data.qpos[:] = env.data.qpos
        expected = qpos_from_site_pose(physics, "end_effector", target, joint_names=[
            f"panda0_joint{i}" for i in range(1, 7)], inplace=True).qpos[:6].copy()
        ours = env._controller.solve(env.data.qpos, target)
        np.testing.assert_array_equal(ours, expected)
        assert np.abs(ours - env.data.qpos[:6]).max() > 1e-4  # the joints did move
    env.close()


def test_a_v2_action_is_the_packages_control_loop_bit_for_bit():
    """One action of vp2/RoboDesk-*-v2 against the robodesk package's step, written out on dm_control's Physics (its
    50 IK solves in place on a copy, 10 legacy steps each with gravity and Coriolis cancelled), from the package's
    reset: fresh data, the joints, one forward, ctrl left at 0."""
    from dm_control import mujoco as dm_mujoco
    from dm_control.utils.inverse_kinematics import qpos_from_site_pose

    from sim_envs.robodesk_scene import desk_xml_path

    env = sim_envs.make("vp2/RoboDesk-UprightBlockOffTable-v2").unwrapped
    env.reset(seed=5)
    physics = dm_mujoco.Physics.from_xml_path(desk_xml_path())
    physics.reset()
    physics.data.qpos[:] = env.data.qpos
    physics.forward()
    solver = physics.copy(share_model=True)
    low, high = physics.model.actuator_ctrlrange.T
    action = np.array([1.7, 1.2, 0.6, 0.3, -0.2])  # beyond ±1, as VP²'s scripts send: neither side clips
    for _ in range(50):
        joints = qpos_from_site_pose(solver, "end_effector", physics.named.data.site_xpos["end_effector"]
                                     + 0.01 * action[:3], joint_names=[f"panda0_joint{i}" for i in range(1, 7)],
                                     inplace=True).qpos[:9].copy()
        joints[6] = np.clip(0.02 * ((action[3] + 1) * (high[6] - low[6]) / 2 + low[6]) + physics.data.qpos[6],
                            low[6], high[6])
        joints[7] = joints[8] = (action[4] + 1) * (high[7] - low[7]) / 2 + low[7]
        for _ in range(10):
            physics.data.ctrl[:9] = joints
            physics.data.qfrc_applied[:9] = physics.data.qfrc_bias[:9]
            physics.step()
        solver.data.qpos[:] = physics.data.qpos
    env.step(action)
    np.testing.assert_array_equal(env.data.qpos, physics.data.qpos)
    env.close()


def test_the_package_control_candidate_restores_state_exactly_and_moves_the_hand_as_told():
    env = sim_envs.make("vp2/RoboDesk-PushRed-v2").unwrapped
    env.reset(seed=3)
    start = env.end_effector_position().copy()
    state = env.get_state()
    first = env.step(np.array([1.0, 0, 0, 0, -1], np.float32))[0]["image"]
    moved = env.end_effector_position() - start
    env.set_state(state)
    again = env.step(np.array([1.0, 0, 0, 0, -1], np.float32))[0]["image"]
    np.testing.assert_array_equal(first, again)
    assert moved[0] > 0.05 and abs(moved[1]) < 0.03  # 50 updates of 1 cm towards +x, less what the servos lag
    env.close()


def test_a_package_physics_step_that_does_not_divide_the_control_update_is_refused():
    with pytest.raises(ValueError, match="package_physics_timestep: 0.003 s does not divide the package's 0.02 s"):
        sim_envs.make("vp2/RoboDesk-PushRed-v2", package_physics_timestep=0.003)
