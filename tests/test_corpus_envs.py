"""The pretraining-corpus envs render real 64×64 video, and the pretrain mix never draws a benchmark env."""
import numpy as np
import pytest

import sim_envs
from data_gen.cli import main as data_gen_main
from data_gen.inspection import summarize
from data_gen.mixes import benchmark_env_ids, resolve_mix, source_for_episode


@pytest.mark.renders
@pytest.mark.parametrize("env_id", ["dmc/cartpole-swingup", "dmc/walker-walk", "rs/Lift"])
def test_corpus_env_gives_moving_64x64_frames(env_id):
    env = sim_envs.make(env_id)
    observation, _ = env.reset(seed=0)
    first = observation["image"]
    assert first.shape == (64, 64, 3) and first.dtype == np.uint8 and first.std() > 5
    for _ in range(5):
        observation, *_ = env.step(np.ones(env.action_space.shape, np.float32))
    assert not np.array_equal(first, observation["image"])
    assert np.isfinite(observation["state"]).all()
    env.close()


def test_the_registered_dm_control_tasks_are_the_librarys():
    from sim_envs.dmc_suite import dmc_task_names
    from sim_envs.registry import DMC_TASKS

    assert tuple(f"{d}-{t}" for d, t in dmc_task_names()) == DMC_TASKS


def test_the_pretrain_mix_excludes_every_benchmark_env():
    resolved = resolve_mix("pretrain")
    drawn = {env_id for envs, _, _ in resolved for env_id in envs}
    assert drawn and not drawn & benchmark_env_ids()
    assert abs(sum(weight for *_, weight in resolved) - 1.0) < 1e-9
    episodes = [source_for_episode(resolved, 0, i)[0] for i in range(300)]
    assert {e.split("/")[0] for e in episodes} >= {"dmc", "rs"}


def test_a_mixed_collection_records_its_mix(tmp_path):
    out = str(tmp_path / "mix.hdf5")
    assert data_gen_main(["collect", "--mix", "pretrain", "--episodes", "3", "--steps", "4", "--workers", "1",
                          "--seed", "5", "--out", out, "--no-progress"]) == 0
    summary = summarize(out)
    assert summary["mix"] == "pretrain" and summary["episodes"] == 3
    assert not set(summary["envs"]) & benchmark_env_ids()
