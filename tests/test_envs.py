"""Behaviour every registered env promises: Gymnasium API, 64×64 frames, determinism, exact state restore."""
from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim_envs
from sim_envs.base import EPISODE_STEPS

_ENVS: dict[str, gym.Env] = {}


def _env(env_id: str) -> gym.Env:
    """One env per id for the whole session: building a scene and a GL context costs seconds."""
    if env_id not in _ENVS:
        _ENVS[env_id] = sim_envs.make(env_id)
    return _ENVS[env_id]


@pytest.fixture(scope="session", autouse=True)
def _close_envs():
    yield
    for env in _ENVS.values():
        env.close()


def _actions(env: gym.Env, seed: int, steps: int = EPISODE_STEPS) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, size=(steps, *env.action_space.shape)).astype(np.float32)


@pytest.mark.renders
@pytest.mark.parametrize("env_id", sim_envs.ENV_IDS)
def test_gymnasium_env_checker(env_id):
    check_env(_env(env_id).unwrapped, skip_render_check=False)


@pytest.mark.renders
@pytest.mark.parametrize("env_id", sim_envs.ENV_IDS)
def test_observation_is_a_64x64_frame_that_is_not_blank(env_id):
    env = _env(env_id)
    observation, _ = env.reset(seed=1)
    image = observation["image"]
    assert image.shape == (64, 64, 3) and image.dtype == np.uint8
    assert image.std() > 5.0, "frame is nearly uniform"
    np.testing.assert_array_equal(env.render(), image)
    assert observation["state"].dtype == np.float64 and np.isfinite(observation["state"]).all()


@pytest.mark.renders
@pytest.mark.parametrize("env_id", sim_envs.ENV_IDS)
def test_same_seed_gives_the_same_trajectory(env_id):
    """Whatever the env played before: the second run follows another episode (collection resets one env many
    times, so nothing of an episode may leak into the next reset)."""
    env = _env(env_id)
    runs = []
    for before in (0, 5):
        env.reset(seed=11)
        for action in _actions(env, seed=4, steps=before):
            env.step(action)
        observation, _ = env.reset(seed=7)
        frames, states = [observation["image"]], [observation["state"]]
        for t, action in enumerate(_actions(env, seed=3)):
            observation, reward, terminated, truncated, _ = env.step(action)
            frames.append(observation["image"])
            states.append(observation["state"])
            assert truncated == (t == EPISODE_STEPS - 1)
        runs.append((np.stack(frames), np.stack(states)))
    np.testing.assert_array_equal(runs[0][0], runs[1][0])
    np.testing.assert_array_equal(runs[0][1], runs[1][1])
    assert not np.array_equal(runs[0][0][0], runs[0][0][-1]), "the actions changed nothing in the frame"


@pytest.mark.parametrize("env_id", sim_envs.ENV_IDS)
def test_different_seeds_give_different_scenes(env_id):
    env = _env(env_id)
    first = env.reset(seed=11)[0]["state"]
    second = env.reset(seed=12)[0]["state"]
    assert not np.array_equal(first, second)


@pytest.mark.renders
@pytest.mark.parametrize("env_id", sim_envs.ENV_IDS)
def test_state_round_trip_is_exact(env_id):
    """Restoring a saved state, even after another reset, gives the same next state and the same frame, bit for bit."""
    env = _env(env_id).unwrapped
    env.reset(seed=5)
    actions = _actions(env, seed=9, steps=4)
    for action in actions[:2]:
        env.step(action)
    saved = env.get_state()
    saved_frame = env.render()
    expected = [env.step(action)[0] for action in actions[2:]]
    env.reset(seed=6)
    env.set_state(saved)
    np.testing.assert_array_equal(env.get_state(), saved)
    np.testing.assert_array_equal(env.render(), saved_frame)
    replayed = [env.step(action)[0] for action in actions[2:]]
    for want, got in zip(expected, replayed):
        np.testing.assert_array_equal(got["state"], want["state"])
        np.testing.assert_array_equal(got["image"], want["image"])


@pytest.mark.parametrize("env_id", sim_envs.ENV_IDS)
def test_bad_actions_are_refused_with_a_clear_error(env_id):
    env = _env(env_id)
    env.reset(seed=0)
    dim = env.action_space.shape[0]
    with pytest.raises(ValueError, match=rf"expects shape \({dim},\)"):
        env.step(np.zeros(dim + 1, np.float32))
    bad = np.zeros(dim, np.float32)
    bad[0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        env.step(bad)


def test_unknown_env_id_names_the_valid_ones():
    with pytest.raises(ValueError, match="valid choices: vp2/RobosuitePush-v1"):
        sim_envs.make("vp2/RobosuitePull-v0")


def test_files_written_atomically_get_the_permissions_of_a_plain_open(tmp_path):
    """Results, tables and task files are shared between users of a cluster: not owner-only like mkstemp's."""
    import os

    from sim_envs.files import TEMPORARY_PREFIX, write_atomically

    path = tmp_path / "table.md"
    temporary = []

    def write(tmp):
        temporary.append(os.path.basename(tmp))
        open(tmp, "w").write("| a |\n")
    write_atomically(str(path), write)
    umask = os.umask(0)
    os.umask(umask)
    assert path.read_text() == "| a |\n"
    assert (path.stat().st_mode & 0o777) == 0o666 & ~umask
    assert os.listdir(tmp_path) == ["table.md"]  # no temporary file left beside it
    # one a kill leaves behind is hidden, says what it was for, and git ignores it (never committed with results)
    assert temporary[0].startswith(TEMPORARY_PREFIX + "table.md-")
    gitignore = open(os.path.join(os.path.dirname(os.path.dirname(__file__)), ".gitignore")).read().split()
    assert TEMPORARY_PREFIX + "*" in gitignore


def test_a_console_script_stopped_before_its_own_handler_says_so_in_one_line(capsys):
    """SIGTERM while a command still imports (before its KeyboardInterrupt handler): status 130, no traceback."""
    import os
    import signal
    import time

    from sim_envs.cli import console_script

    @console_script
    def main(argv=None):
        os.kill(os.getpid(), signal.SIGTERM)  # what `kill` or a cluster's time limit sends
        time.sleep(5)  # the handler raises at the next bytecode
        return 0

    before = signal.getsignal(signal.SIGTERM)
    assert main() == 130
    assert capsys.readouterr().err == f"\n{__name__.split('.')[0].replace('_', '-')}: interrupted\n"
    assert signal.getsignal(signal.SIGTERM) == before  # the command's handler does not outlive it


@pytest.mark.parametrize("module, argv", [("sim_envs.cli", ["list", "--all"]), ("vp2_eval.cli", ["models"])])
def test_console_scripts_stop_quietly_when_their_reader_goes_away(module, argv):
    """`sim-envs list | head -1`, `vp2-eval models | head -1`: no BrokenPipeError traceback or error line."""
    import os
    import subprocess
    import sys

    script = f"import sys; from {module} import main; sys.exit(main({argv!r}))"
    reader, writer = os.pipe()
    os.close(reader)  # the reader is gone before the first line is written
    result = subprocess.run([sys.executable, "-c", script], stdout=writer, stderr=subprocess.PIPE, text=True,
                            timeout=120)
    os.close(writer)
    assert "Traceback" not in result.stderr and "BrokenPipeError" not in result.stderr, result.stderr
    assert "error" not in result.stderr and result.returncode == 141, result.stderr


@pytest.mark.renders
@pytest.mark.parametrize("env_id", ["vp2/RobosuitePush-v2", "vp2/RobosuitePush-v1", "vp2/RoboDesk-PushRed-v1"])
def test_frames_are_the_same_with_the_geoms_outside_the_view_left_out(env_id):
    """Culling is a speed-up only: the frame it gives is bit for bit the one with every geom drawn."""
    from dataclasses import replace

    from sim_envs.render import Renderer

    env = _env(env_id).unwrapped
    culling = env._renderer
    drawing_all = Renderer(culling._model, replace(culling.config, cull_outside_view=False))
    try:
        env.reset(seed=2)
        culled = 0
        for action in _actions(env, seed=5, steps=6):
            env.step(action)
            culled += int(culling._outside_view(env.data).sum())
            np.testing.assert_array_equal(culling.render(env.data), drawing_all.render(env.data))
        if env_id == "vp2/RobosuitePush-v2":
            assert culled > 0, "VP²'s close camera leaves most of the arm out of view: something must be culled"
    finally:
        drawing_all.close()
