"""data-gen tasks: deterministic, versioned task files whose goals the scripted policy reached."""
import h5py
import numpy as np
import pytest

from data_gen.cli import main as data_gen_main
from data_gen.task_sets import TaskSetError, load_task_file

TASKS = ["tasks", "--suite", "robosuite", "--instances", "2", "--no-progress"]


@pytest.fixture(scope="module")
def task_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("tasks")
    assert data_gen_main([*TASKS, "--out", str(out)]) == 0
    return out


def test_the_same_command_gives_identical_instances(task_dir, tmp_path):
    assert data_gen_main([*TASKS, "--out", str(tmp_path)]) == 0
    first = load_task_file(str(task_dir / "RobosuitePush-v2.hdf5"))
    second = load_task_file(str(tmp_path / "RobosuitePush-v2.hdf5"))
    assert len(first) == len(second) == 2
    for a, b in zip(first, second):
        assert a.seed == b.seed
        np.testing.assert_array_equal(a.initial_state, b.initial_state)
        np.testing.assert_array_equal(a.goal_state, b.goal_state)
        np.testing.assert_array_equal(a.goal_image, b.goal_image)


@pytest.mark.renders
def test_goal_images_are_renders_of_the_goal_states_and_goals_differ_from_starts(task_dir):
    import sim_envs
    from data_gen.policies import NoiseConfig, make_policy
    from data_gen.task_sets import scripted_run

    env = sim_envs.make("vp2/RobosuitePush-v2")
    policy = make_policy("scripted", "vp2/RobosuitePush-v2", NoiseConfig())
    for instance in load_task_file(str(task_dir / "RobosuitePush-v2.hdf5")):
        assert instance.start_index == 14
        # the instance starts where the protocol's pusher is after its approach, from the instance's reset
        run = scripted_run(env, policy, instance.seed, instance.index, instance.start_index)
        for _ in run:
            pass
        np.testing.assert_array_equal(env.unwrapped.get_state(), instance.initial_state)
        assert not env.unwrapped.success(instance.goal_state)
        env.unwrapped.set_state(instance.goal_state)
        np.testing.assert_array_equal(env.render(), instance.goal_image)
        assert env.unwrapped.success(instance.goal_state)
    env.close()


def test_every_push_goal_is_reached_by_the_script_after_the_episodes_two_zero_actions(task_dir):
    """An episode begins with two zero actions; the instance's goal must still be within reach of the script's own
    remaining actions played after them, so that the oracle is not asked for a chaotic contact's exact replay."""
    import sim_envs
    from data_gen.policies import NoiseConfig, make_policy
    from data_gen.task_sets import PARTWAY_STARTS, reached_after_pause, scripted_run

    env = sim_envs.make("vp2/RobosuitePush-v2")
    policy = make_policy("scripted", "vp2/RobosuitePush-v2", NoiseConfig())
    start, steps = PARTWAY_STARTS["vp2/RobosuitePush-v2"]
    for instance in load_task_file(str(task_dir / "RobosuitePush-v2.hdf5")):
        actions = [a for _, a in scripted_run(env, policy, instance.seed, instance.index, steps)][1 + start:]
        assert reached_after_pause(env.unwrapped, instance.initial_state, instance.goal_state, actions)
        # and the check can fail: without the script's actions the goal is not reached
        assert not reached_after_pause(env.unwrapped, instance.initial_state, instance.goal_state, [])
    env.close()


def test_a_version_mismatch_is_refused_at_load_time(task_dir, tmp_path):
    import shutil

    for attribute, value, message in (("task_set_version", 0, "task-set version 0"),
                                      ("env_id", "vp2/RobosuitePush-v9", "no longer registered")):
        path = tmp_path / f"{attribute}.hdf5"
        shutil.copy(task_dir / "RobosuitePush-v2.hdf5", path)
        with h5py.File(path, "r+") as f:
            f.attrs[attribute] = value
        with pytest.raises(TaskSetError, match=message):
            load_task_file(str(path))


def test_unknown_suite_is_one_clear_line(capsys, tmp_path):
    assert data_gen_main(["tasks", "--suite", "vp3", "--out", str(tmp_path)]) == 2
    assert "valid choices: vp2, robosuite, robosuite-v1, robodesk, robodesk-v2, metaworld" in capsys.readouterr().err


@pytest.mark.renders
def test_preview_of_a_task_file_is_a_png_of_initial_and_goal(task_dir, tmp_path):
    import imageio.v2 as imageio

    out = tmp_path / "tasks.png"
    assert data_gen_main(["preview", str(task_dir / "RobosuitePush-v2.hdf5"), "--out", str(out), "--scale", "1"]) == 0
    sheet = imageio.imread(out)
    assert sheet.shape[0] == 68 and sheet.shape[1] >= 2 * 64


def test_info_describes_a_task_file(task_dir, capsys):
    assert data_gen_main(["info", str(task_dir / "RobosuitePush-v2.hdf5")]) == 0
    printed = capsys.readouterr().out
    assert "task set" in printed and "vp2/RobosuitePush-v2" in printed and "instances" in printed


SHIPPED = sorted(__import__("glob").glob(str(__import__("pathlib").Path(__file__).parent.parent / "tasks" / "*.hdf5")))


@pytest.mark.renders
@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.rsplit("/", 1)[-1])
def test_shipped_task_sets_still_match_their_envs(path):
    """A change to an env's dynamics, rendering or reset must bump its -vN and rebuild tasks/: this catches it."""
    import sim_envs

    from data_gen.policies import NoiseConfig, make_policy
    from data_gen.task_sets import VP2_SCRIPTED_GOALS, scripted_run

    instances = load_task_file(path)
    assert len(instances) in (30, 100)
    env = sim_envs.make(instances[0].env_id)
    for instance in (instances[0], instances[-1]):
        env.reset(seed=instance.seed)
        if instance.start_index:  # partway along the scripted trajectory: replay the script up to the start
            policy = make_policy("scripted", instance.env_id, NoiseConfig())
            for _ in scripted_run(env, policy, instance.seed, instance.index, instance.start_index):
                pass
        np.testing.assert_array_equal(env.unwrapped.get_state(), instance.initial_state)
        env.unwrapped.set_state(instance.goal_state)
        np.testing.assert_array_equal(env.render(), instance.goal_image)
    # RoboDesk v2's goals are the dynamics' own outcome: replay one (the tasks share the scene and controller; the
    # flat block's push is the one most sensitive to a change)
    if instances[0].env_id in VP2_SCRIPTED_GOALS and "FlatBlock" in instances[0].env_id:
        steps, noise = VP2_SCRIPTED_GOALS[instances[0].env_id]
        policy = make_policy("scripted", instances[0].env_id, NoiseConfig(std=noise))
        observation, _ = env.reset(seed=instances[0].seed)
        policy.reset(env, np.random.default_rng(instances[0].seed), 0)
        for _ in range(steps):
            observation = env.unwrapped.step(policy.act(env, observation))[0]
        np.testing.assert_array_equal(env.unwrapped.get_state(), instances[0].goal_state)
    env.close()


def test_robodesk_v2_instances_start_at_the_reset_with_the_last_state_of_vp2s_noisy_script_as_goal(tmp_path):
    import sim_envs
    from data_gen.policies import NoiseConfig, make_policy
    from data_gen.task_sets import TASK_SET_VERSION, VP2_SCRIPTED_GOALS

    env_id = "vp2/RoboDesk-PushBlue-v2"
    assert data_gen_main(["tasks", "--suite", "robodesk-v2", "--env", env_id, "--instances", "1", "--no-progress",
                          "--out", str(tmp_path)]) == 0
    (instance,) = load_task_file(str(tmp_path / "RoboDesk-PushBlue-v2.hdf5"))
    assert instance.task_set_version == TASK_SET_VERSION and instance.start_index == 0
    env = sim_envs.make(env_id)
    env.reset(seed=instance.seed)
    np.testing.assert_array_equal(env.unwrapped.get_state(), instance.initial_state)  # the reset itself
    steps, noise = VP2_SCRIPTED_GOALS[env_id]
    policy = make_policy("scripted", env_id, NoiseConfig(std=noise))
    policy.reset(env, np.random.default_rng(instance.seed), 0)
    observation = env.unwrapped._observation()
    for _ in range(steps):
        observation = env.unwrapped.step(policy.act(env, observation))[0]
    np.testing.assert_array_equal(env.unwrapped.get_state(), instance.goal_state)  # the script's last state
    np.testing.assert_array_equal(env.render(), instance.goal_image)
    env.close()
