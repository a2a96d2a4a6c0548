"""vp2-eval run with our adapted world models: the checkpoints it refuses, what their records say, and their
arithmetic."""
import os

import sim_envs  # noqa: F401  (fixes the GL backend before mujoco loads)

import numpy as np
import pytest

from vp2_eval.results import cpu_model, read_records
from vp2_eval.runner import RunConfig, run

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PUSH_RED = "vp2/RoboDesk-PushRed-v1"


def test_a_checkpoint_for_another_action_space_is_refused(tmp_path):
    from adaworld_robot import checkpoints
    from adaworld_robot.adapt import ActionAdapter, AdaptedWorldModel, AdapterConfig
    from adaworld_robot.world_model import WorldModel, WorldModelConfig
    from dataclasses import asdict

    model_config = WorldModelConfig(dim=32, blocks=1, heads=2, memory=2)
    network = AdaptedWorldModel(WorldModel(model_config), ActionAdapter(AdapterConfig(action_dim=4)))
    config = {"kind": "adapted_world_model", "model": asdict(model_config), "adapter": asdict(AdapterConfig(4)),
              "action_condition": "latent"}
    checkpoints.save(str(tmp_path / "run"), 1, config, network.state_dict())
    with pytest.raises(ValueError, match="adapted to 4-D actions; this task's actions are 5-D"):
        run(RunConfig(model="adaworld", checkpoint=str(tmp_path / "run"), suite=(PUSH_RED,), seeds=(1,),
                      out=str(tmp_path / "r.jsonl"), progress=False, cost="pixel_sse"))
    # the model name labels the records: a checkpoint of another pretraining condition is refused
    checkpoints.save(str(tmp_path / "twin"), 1, {**config, "action_condition": "zeros"}, network.state_dict())
    with pytest.raises(ValueError, match="is an action-agnostic model .* use --model action-agnostic"):
        run(RunConfig(model="adaworld", checkpoint=str(tmp_path / "twin"), suite=(PUSH_RED,), seeds=(1,),
                      out=str(tmp_path / "r.jsonl"), progress=False, cost="pixel_sse"))


def test_a_learned_models_records_say_its_arithmetic_thread_count_and_cpu(tmp_path):
    """bf16 plans differ with the torch thread count, and timings with the processor, so a record must say what ran
    to be reproduced."""
    from adaworld_robot import checkpoints
    from adaworld_robot.adapt import ActionAdapter, AdaptedWorldModel, AdapterConfig
    from adaworld_robot.world_model import WorldModel, WorldModelConfig
    from dataclasses import asdict

    model_config = WorldModelConfig(dim=16, blocks=1, heads=2, memory=2, sampling_steps=1)
    network = AdaptedWorldModel(WorldModel(model_config), ActionAdapter(AdapterConfig(action_dim=5)))
    config = {"kind": "adapted_world_model", "model": asdict(model_config), "adapter": asdict(AdapterConfig(5)),
              "action_condition": "latent"}
    checkpoints.save(str(tmp_path / "run"), 1, config, network.state_dict())
    records = run(RunConfig(model="adaworld", checkpoint=str(tmp_path / "run"), suite=(PUSH_RED,), instances=(0,),
                            seeds=(1,), samples=4, workers=1, precision="fp32", out=str(tmp_path / "r.jsonl"),
                            progress=False, cost="pixel_sse", extremes=False))
    assert [(r["model"], r["precision"], r["torch_threads"]) for r in records] == [("adaworld", "fp32", 1)]
    assert read_records(str(tmp_path / "r.jsonl"))[0]["torch_threads"] == 1
    assert records[0]["cpu"] == cpu_model() and records[0]["cpu"].strip()


def test_learned_models_plan_in_bf16_where_the_cpu_has_it_with_frames_close_to_fp32(tmp_path, monkeypatch):
    import torch

    import adaworld_robot.train
    from adaworld_robot import checkpoints
    from adaworld_robot.adapt import ActionAdapter, AdaptedWorldModel, AdapterConfig
    from adaworld_robot.world_model import WorldModel, WorldModelConfig
    from dataclasses import asdict
    from adaworld_robot.planning import WorldModelPlanner

    torch.manual_seed(0)
    model_config = WorldModelConfig(dim=32, blocks=1, heads=2, memory=2)
    network = AdaptedWorldModel(WorldModel(model_config), ActionAdapter(AdapterConfig(action_dim=5)))
    config = {"kind": "adapted_world_model", "model": asdict(model_config), "adapter": asdict(AdapterConfig(5)),
              "action_condition": "latent"}
    checkpoints.save(str(tmp_path / "run"), 1, config, network.state_dict())
    context = np.random.default_rng(0).integers(0, 256, (3, 2, 64, 64, 3)).astype(np.uint8)
    actions = np.random.default_rng(1).uniform(-1, 1, (3, 4, 5)).astype(np.float32)
    frames = {}
    for has_bf16, precision, expected in [(False, "auto", "fp32"), (True, "auto", "bf16"), (False, "bf16", "bf16"),
                                          (True, "fp32", "fp32")]:
        monkeypatch.setattr(adaworld_robot.train, "cpu_has_bf16", lambda: has_bf16)
        model = WorldModelPlanner("vp2/RoboDesk-PushRed-v1", 5, str(tmp_path / "run"), precision=precision)
        assert model.precision == expected
        linear = next(m for m in model.network.modules() if isinstance(m, torch.nn.Linear))
        dtypes = set()
        linear.register_forward_hook(lambda module, inputs, output: dtypes.add(output.dtype))
        predicted = model.predict(context, actions)
        assert dtypes == {torch.bfloat16 if expected == "bf16" else torch.float32}
        assert predicted.dtype == np.float32 and predicted.shape == (3, 4, 64, 64, 3)
        frames[expected] = predicted
    assert np.abs(frames["bf16"] - frames["fp32"]).mean() < 0.02  # the same frames, to bf16's precision
