"""Scale-out on existing engines: Ray tasks write the files the local pool writes; DDP training over 2 gloo processes
follows the 1-process loss curve at the same global batch."""
from __future__ import annotations

import json
import os
import socket
import subprocess
import sys

import numpy as np
import pytest

from data_gen.cli import main as data_gen_main
from data_gen.dataset import demo_names, open_dataset
from vp2_eval.runner import RunConfig, run

ray = pytest.importorskip("ray")
# Timing fields differ from run to run; everything else in a results line must match.
TIMINGS = ("episode_seconds", "planning_seconds", "planning_call_seconds", "model_seconds")


def _content(path):
    with open_dataset(path) as f:
        return {name: [f["data"][name][key][()] for key in ("actions", "states", "obs/image")]
                for name in demo_names(f)}


def _comparable(records):
    return sorted((tuple(sorted((k, v) for k, v in r.items() if k not in TIMINGS)) for r in records))


def test_ray_collection_writes_the_local_pools_content(tmp_path):
    args = ["collect", "--env", "vp2/RoboDesk-PushRed-v1", "--env", "vp2/RobosuitePush-v1", "--policy", "random",
            "--episodes", "4", "--steps", "3", "--seed", "5", "--no-progress"]
    assert data_gen_main([*args, "--workers", "2", "--out", str(tmp_path / "local.hdf5")]) == 0
    assert data_gen_main([*args, "--workers", "2", "--backend", "ray", "--out", str(tmp_path / "ray.hdf5")]) == 0
    local, remote = _content(str(tmp_path / "local.hdf5")), _content(str(tmp_path / "ray.hdf5"))
    assert local.keys() == remote.keys()
    for name in local:
        for a, b in zip(local[name], remote[name]):
            np.testing.assert_array_equal(a, b)


def test_ray_evaluation_writes_the_local_results_and_resumes(tmp_path):
    config = RunConfig(model="random", suite=("vp2/RoboDesk-PushRed-v1",), first_instances=3, seeds=(1, 2),
                       progress=False)
    local = run(RunConfig(**{**config.__dict__, "out": str(tmp_path / "local.jsonl")}))
    partial = RunConfig(**{**config.__dict__, "first_instances": 1, "out": str(tmp_path / "ray.jsonl")})
    run(partial)  # a run stopped after the first instance, finished below by Ray
    resumed = run(RunConfig(**{**config.__dict__, "backend": "ray", "out": str(tmp_path / "ray.jsonl")}))
    assert len(resumed) == 4  # only the missing episodes
    with open(tmp_path / "ray.jsonl") as f:
        assert _comparable(json.loads(line) for line in f) == _comparable(local)


def test_an_unknown_backend_is_one_clear_line(tmp_path, capsys):
    assert data_gen_main(["collect", "--backend", "spark", "--out", str(tmp_path / "x.hdf5"), "--no-progress"]) == 2
    error = capsys.readouterr().err.strip()
    assert "valid choices: local, ray" in error and len(error.splitlines()) == 1


def _identical_clips(path: str, demos: int = 4) -> str:
    """Every demo the same two frames: whatever a process samples, it is the clip every other process samples."""
    import h5py

    frames = np.full((2, 64, 64, 3), 60, np.uint8)
    frames[0, 20:28, 20:28] = 255
    frames[1, 24:32, 26:34] = 255
    with h5py.File(path, "w") as f:
        for d in range(demos):
            f.create_group(f"data/demo_{d}/obs")["image"] = frames
        names = np.array([f"demo_{d}".encode() for d in range(demos)])
        f["mask/train"], f["mask/valid"] = names, names[:1]
    return path


def _free_port() -> int:
    """A port the OS says is free: a fixed, pid-derived one can be taken on a shared CI machine."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _torchrun(processes: int, arguments: list[str]) -> None:
    command = [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", str(processes),
               "--master-port", str(_free_port()), "-m", "adaworld_robot.train", *arguments]
    done = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"},
                          timeout=300)
    assert done.returncode == 0, f"torchrun exited {done.returncode}:\n{done.stderr[-4000:]}"


def _losses(run_dir: str) -> list[float]:
    with open(os.path.join(run_dir, "metrics.jsonl")) as f:
        return [json.loads(line)["loss"] for line in f]


def test_two_gloo_processes_follow_the_one_process_loss_curve_and_resume_across_sizes(tmp_path):
    """The discrete LAM quantized from its first step has no sampling noise and every clip is the same, so the two
    runs differ only by how the batch is split: DDP's averaged gradient must give the 1-process curve (to float
    rounding). Its warm-up (the continuous model's noisy steps, the codebook unused by the loss) runs under DDP too."""
    data = _identical_clips(str(tmp_path / "clips.hdf5"))
    model_args = ["train-lam", "--data", data, "--discrete", "--dim", "32", "--encoder-blocks", "1",
                  "--decoder-blocks", "1", "--batch-size", "8", "--log-every", "2", "--checkpoint-every", "6",
                  "--precision", "fp32", "--warmup-steps", "2", "--learning-rate", "3e-3", "--no-progress"]
    _torchrun(2, [*model_args, "--discrete-warmup-steps", "2", "--steps", "4", "--out", str(tmp_path / "warm")])
    warm = [json.loads(line) for line in open(tmp_path / "warm" / "metrics.jsonl")]
    assert warm[0]["kl"] > 0 and warm[-1]["kl"] == 0  # step 2 warming up, step 4 quantized
    args = [*model_args, "--discrete-warmup-steps", "0"]
    for processes, run_dir in ((1, "one"), (2, "two")):  # the first 6 steps on 1 or 2 processes, the rest on 1
        _torchrun(processes, [*args, "--steps", "6", "--out", str(tmp_path / run_dir)])
        _torchrun(1, [*args, "--steps", "12", "--resume", "--out", str(tmp_path / run_dir)])
    one, two = _losses(str(tmp_path / "one")), _losses(str(tmp_path / "two"))
    assert len(one) == len(two) == 6 and one[-1] < one[0]
    np.testing.assert_allclose(two, one, rtol=1e-4)
    assert sorted(os.listdir(tmp_path / "two")) == ["metrics.jsonl", "run_config.json", "step_0000006", "step_0000012"]
