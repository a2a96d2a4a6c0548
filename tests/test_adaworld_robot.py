"""The models and their training: shapes, gradients, β, checkpoints, bit-exact resume, adaptation that helps."""
from __future__ import annotations

import json
import os

import h5py
import numpy as np
import pytest
import torch

from adaworld_robot import checkpoints, loading
from adaworld_robot.adapt import ActionAdapter, AdaptedWorldModel, AdapterConfig, fit_adapter
from adaworld_robot.cli import main as adaworld_main
from adaworld_robot.lam import LAMConfig, LatentActionModel, to_unit_range
from adaworld_robot.world_model import WorldModel, WorldModelConfig

TINY_LAM = LAMConfig(dim=32, heads=2, encoder_blocks=1, decoder_blocks=1)
TINY_WM = WorldModelConfig(dim=32, heads=2, blocks=1, memory=2)


def square_video(path: str, demos: int = 12, steps: int = 12, seed: int = 0) -> str:
    """A synthetic robot: a white 8×8 square on grey that each 2-D action moves by up to 6 pixels."""
    rng = np.random.default_rng(seed)
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        for d in range(demos):
            position = rng.uniform(12, 44, size=2)
            actions = rng.uniform(-1, 1, size=(steps, 2)).astype(np.float32)
            frames = np.full((steps + 1, 64, 64, 3), 60, np.uint8)
            for t in range(steps + 1):
                if t:
                    position = np.clip(position + 6 * actions[t - 1], 4, 52)
                y, x = position.round().astype(int)
                frames[t, y:y + 8, x:x + 8] = 255
            demo = data.create_group(f"demo_{d}")
            demo["actions"] = actions
            demo.create_group("obs")["image"] = frames
            demo.attrs["env_id"] = "square"
        names = np.array([f"demo_{d}".encode() for d in range(demos)])
        f.create_group("mask")["train"] = names[:-2]
        f["mask"]["valid"] = names[-2:]
    return path


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    return square_video(str(tmp_path_factory.mktemp("video") / "square.hdf5"))


def test_lam_shapes_and_a_gradient_step():
    torch.manual_seed(0)
    model = LatentActionModel(TINY_LAM)
    pair = torch.randint(0, 256, (4, 2, 64, 64, 3), dtype=torch.uint8)
    loss, logs = model({"frames": pair})
    loss.backward()
    assert all(p.grad is not None for p in model.parameters())
    assert model.infer(torch.randint(0, 256, (2, 5, 64, 64, 3), dtype=torch.uint8)).shape == (2, 4, 32)
    assert set(model.controllability(pair)) == {"psnr_db", "psnr_other_latent_db", "delta_psnr_db"}


def train_lam_on_square(video: str, config: LAMConfig, steps: int):
    """``steps`` seeded AdamW steps (lr 1e-3, batch 16) on the square video's first 10 demos: the model, the last
    step's logs, and the held-out frame pairs of the other two demos."""
    with h5py.File(video) as f:
        frames = np.stack([f[f"data/demo_{d}/obs/image"][:] for d in range(12)])
    torch.manual_seed(0)
    model = LatentActionModel(config)
    optimizer = torch.optim.AdamW(model.parameters(), lr=1e-3)
    rng = np.random.default_rng(0)
    for _ in range(steps):
        d, t = rng.integers(0, 10, 16), rng.integers(0, 12, 16)
        loss, logs = model({"frames": torch.as_tensor(np.stack([frames[d, t], frames[d, t + 1]], 1))})
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    held_out = torch.as_tensor(np.stack([frames[10:, :-1], frames[10:, 1:]], 2).reshape(-1, 2, 64, 64, 3))
    return model.eval(), logs, held_out


def test_the_lam_learns_a_latent_that_controls_its_decoder(video):
    """On the square video the inferred latent must carry the move: ΔPSNR clearly above 0 after 200 tiny steps (the
    paper's encoder without the frame-difference input and position scaling stayed at 0.00 dB after 400 steps of a
    larger model)."""
    model, _, held_out = train_lam_on_square(video, TINY_LAM, steps=200)
    assert model.controllability(held_out)["delta_psnr_db"] > 0.2


def test_the_discrete_lam_learns_codes_that_control_its_decoder(video):
    """The 8-code LAM warmed up as the continuous one, its codebook following the encodings as online k-means,
    then quantized: its codes carry the square's move (quantized from the first step, as the paper's VQ, ΔPSNR
    stays at 0.00-0.02 dB here over three seeds; with the warm-up 0.13-0.59)."""
    config = LAMConfig(**{**TINY_LAM.__dict__, "discrete": True, "discrete_warmup_steps": 200})
    model, logs, held_out = train_lam_on_square(video, config, steps=250)
    assert logs["kl"] == 0.0 and model.codebook.grad is not None  # past the warm-up: quantized
    assert model.controllability(held_out)["delta_psnr_db"] > 0.1
    assert model.quantize(model.encoder(to_unit_range(held_out))[0])[1].unique().numel() > 1  # several codes used


def test_the_kl_term_follows_beta():
    pair = torch.randint(0, 256, (4, 2, 64, 64, 3), dtype=torch.uint8)
    losses = []
    for beta in (0.0, 1.0):
        torch.manual_seed(0)
        model = LatentActionModel(LAMConfig(**{**TINY_LAM.__dict__, "beta": beta})).eval()
        loss, logs = model({"frames": pair})
        losses.append((loss.item(), logs["reconstruction_mse"], logs["kl"]))
    (loss0, rec0, kl0), (loss1, rec1, kl1) = losses
    assert loss0 == pytest.approx(rec0) and kl0 > 0
    assert loss1 == pytest.approx(rec1 + kl1 / (64 * 64 * 3), rel=1e-5)  # β weighs a pixel-summed likelihood


def test_discrete_lam_uses_its_codebook():
    torch.manual_seed(0)
    model = LatentActionModel(LAMConfig(**{**TINY_LAM.__dict__, "discrete": True, "discrete_warmup_steps": 0}))
    loss, _ = model({"frames": torch.randint(0, 256, (4, 2, 64, 64, 3), dtype=torch.uint8)})
    loss.backward()
    assert model.codebook.grad is not None
    codes = model.infer(torch.randint(0, 256, (1, 6, 64, 64, 3), dtype=torch.uint8))[0]
    assert all(any(torch.equal(c, k) for k in model.codebook) for c in codes)


def test_discrete_lam_restarts_codes_no_clip_uses():
    """Codes far from every encoding (as the N(0, 0.5²) draw is from the encoder's first outputs) would never be
    chosen: training moves them onto encodings of the batch, so clips spread over several codes."""
    torch.manual_seed(0)
    model = LatentActionModel(LAMConfig(**{**TINY_LAM.__dict__, "discrete": True, "code_usage_decay": 0.5,
                                           "discrete_warmup_steps": 0}))
    frames = torch.randint(0, 256, (16, 2, 64, 64, 3), dtype=torch.uint8)
    with torch.no_grad():
        model.codebook[1:] = 100.0  # every clip's nearest code is code 0
    model.eval()
    assert model.quantize(model.encoder(to_unit_range(frames))[0])[1].unique().numel() == 1
    model.train()
    for _ in range(8):
        _, logs = model({"frames": frames})
    model.eval()
    assert model.quantize(model.encoder(to_unit_range(frames))[0])[1].unique().numel() > 1
    assert logs["code_perplexity"] > 1.5


@pytest.mark.parametrize("backbone", ["stacked", "spatiotemporal"])
def test_world_model_shapes_gradient_and_rollout(backbone):
    torch.manual_seed(0)
    model = WorldModel(WorldModelConfig(**{**TINY_WM.__dict__, "backbone": backbone}))
    batch = {"frames": torch.randint(0, 256, (3, 3, 64, 64, 3), dtype=torch.uint8), "actions": torch.randn(3, 32)}
    loss, _ = model(batch)
    loss.backward()
    assert all(p.grad is not None for p in model.parameters())
    frames = model.rollout(batch["frames"][:, :1], torch.randn(3, 4, 32), steps=2)
    assert frames.shape == (3, 4, 64, 64, 3) and 0 <= frames.min() and frames.max() <= 1


def test_checkpoint_save_load_gives_identical_outputs(tmp_path):
    torch.manual_seed(0)
    model = WorldModel(TINY_WM).eval()
    config = {"kind": "world_model", "model": TINY_WM.__dict__, "action_condition": "latent"}
    checkpoints.save(str(tmp_path), 3, config, model.state_dict())
    loaded = loading.load(str(tmp_path), expect="world_model")
    context, actions = torch.randint(0, 256, (2, 2, 64, 64, 3), dtype=torch.uint8), torch.randn(2, 3, 32)
    torch.testing.assert_close(loaded.rollout(context, actions, 2, torch.Generator().manual_seed(1)),
                               model.rollout(context, actions, 2, torch.Generator().manual_seed(1)))
    with pytest.raises(checkpoints.CheckpointError, match="expected lam"):
        loading.load(str(tmp_path), expect="lam")


LAM_ARGS = ["--dim", "32", "--encoder-blocks", "1", "--decoder-blocks", "1", "--batch-size", "4", "--log-every", "1",
            "--checkpoint-every", "3", "--precision", "fp32", "--no-progress", "--warmup-steps", "2"]


def test_resume_after_a_stop_reproduces_the_uninterrupted_run(video, tmp_path):
    whole, split = str(tmp_path / "whole"), str(tmp_path / "split")
    assert adaworld_main(["train-lam", "--data", video, "--out", whole, "--steps", "6", *LAM_ARGS]) == 0
    assert adaworld_main(["train-lam", "--data", video, "--out", split, "--steps", "3", *LAM_ARGS]) == 0
    assert adaworld_main(["train-lam", "--data", video, "--out", split, "--steps", "6", "--resume", *LAM_ARGS]) == 0
    read = lambda run: [json.loads(line) for line in open(os.path.join(run, "metrics.jsonl"))]
    assert read(whole) == read(split)
    for name, tensor in checkpoints.load_weights(whole).items():
        torch.testing.assert_close(checkpoints.load_weights(split)[name], tensor, rtol=0, atol=0)


def test_sigterm_stops_training_with_a_checkpoint_that_resumes_as_the_uninterrupted_run(video, tmp_path, monkeypatch,
                                                                                        capsys):
    """A cluster's time limit sends SIGTERM: the steps done since the last checkpoint are kept, not lost."""
    import signal

    from adaworld_robot import train

    whole, stopped = str(tmp_path / "whole"), str(tmp_path / "stopped")
    assert adaworld_main(["train-lam", "--data", video, "--out", whole, "--steps", "6", *LAM_ARGS]) == 0
    ema_update = train.Trainer._ema_update

    def signalled_after_step_4(self):
        ema_update(self)
        if self.step == 3:  # counted up right after this: SIGTERM arrives inside step 4
            os.kill(os.getpid(), signal.SIGTERM)

    monkeypatch.setattr(train.Trainer, "_ema_update", signalled_after_step_4)
    assert adaworld_main(["train-lam", "--data", video, "--out", stopped, "--steps", "6", *LAM_ARGS]) == 130
    assert "interrupted; continue with the same command and --resume" in capsys.readouterr().err
    assert checkpoints.completed_steps(stopped) == [3, 4]  # --checkpoint-every 3, and the stop's own
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL  # the loop's handler does not outlive it
    monkeypatch.setattr(train.Trainer, "_ema_update", ema_update)
    assert adaworld_main(["train-lam", "--data", video, "--out", stopped, "--steps", "6", "--resume", *LAM_ARGS]) == 0
    read = lambda run: [json.loads(line) for line in open(os.path.join(run, "metrics.jsonl"))]
    assert read(whole) == read(stopped)
    for name, tensor in checkpoints.load_weights(whole).items():
        torch.testing.assert_close(checkpoints.load_weights(stopped)[name], tensor, rtol=0, atol=0)


def test_an_existing_run_is_not_overwritten(video, tmp_path, capsys):
    out = str(tmp_path / "run")
    assert adaworld_main(["train-lam", "--data", video, "--out", out, "--steps", "1", *LAM_ARGS]) == 0
    assert adaworld_main(["train-lam", "--data", video, "--out", out, "--steps", "2", *LAM_ARGS]) == 2
    assert "--resume" in capsys.readouterr().err


def test_bad_inputs_are_one_clear_line(video, tmp_path, capsys):
    assert adaworld_main(["train-lam", "--data", str(tmp_path / "missing.hdf5"), "--out", str(tmp_path / "a")]) == 2
    assert "no such dataset file" in capsys.readouterr().err
    bad = tmp_path / "small.hdf5"
    with h5py.File(bad, "w") as f:
        f.create_group("data/demo_0/obs")["image"] = np.zeros((3, 32, 32, 3), np.uint8)
        f["mask/train"] = np.array([b"demo_0"])
    assert adaworld_main(["train-lam", "--data", str(bad), "--out", str(tmp_path / "b")]) == 2
    assert "expected uint8 (64, 64, 3)" in capsys.readouterr().err


def _prediction_error(model: AdaptedWorldModel, video: str) -> float:
    from adaworld_robot.data import ClipSampler, load_trajectories

    clips = ClipSampler(load_trajectories([video], "valid"), length=3).sample(np.random.default_rng(0), 16)
    torch.manual_seed(0)
    predicted = model.rollout(torch.as_tensor(clips["frames"][:, :2]), torch.as_tensor(clips["actions"][:, 1:2]), 2)
    target = torch.as_tensor(clips["frames"][:, 2:]).float() / 255
    return (predicted - target).pow(2).mean().item()


def test_adaptation_lowers_prediction_error_where_the_action_moves_a_square(video, tmp_path):
    wm_out, adapted_out = str(tmp_path / "wm"), str(tmp_path / "adapted")
    assert adaworld_main(["train-wm", "--data", video, "--out", wm_out, "--action-agnostic", "--steps", "30",
                          "--batch-size", "16", "--learning-rate", "2e-3", "--warmup-steps", "5", "--dim", "32",
                          "--blocks", "2", "--memory", "2", "--precision", "fp32", "--no-progress"]) == 0
    base = loading.load(wm_out, expect="world_model")
    torch.manual_seed(0)
    before = _prediction_error(AdaptedWorldModel(base, ActionAdapter(AdapterConfig(action_dim=2))), video)
    assert adaworld_main(["adapt", "--data", video, "--world-model", wm_out, "--out", adapted_out, "--steps", "160",
                          "--batch-size", "16", "--learning-rate", "3e-3", "--pretrained-lr-scale", "1.0",
                          "--warmup-steps", "5", "--precision", "fp32", "--no-progress", "--ema-decay", "0"]) == 0
    after = _prediction_error(loading.load(adapted_out, expect="adapted_world_model"), video)
    assert after < 0.9 * before  # measured: 16 % lower (the base model, predicting change, starts at copying)
    # the held-out evaluation: per-step scores of the model and of the copy-last-frame baseline, as JSON too
    from adaworld_robot.evaluation import EvaluateRun, evaluate, format_results

    results = evaluate(EvaluateRun(checkpoints=(adapted_out,), data=(video,), horizon=4, out=str(tmp_path / "e.json")))
    (name, scores), = results["models"].items()
    threads = torch.get_num_threads()
    try:  # --threads holds for the evaluation, as for training (the cores a simulator leaves free)
        pretrained = evaluate(EvaluateRun(checkpoints=(wm_out,), data=(video,), horizon=4, threads=1))["models"]
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(threads)
    assert len(next(iter(pretrained.values()))["psnr_db"]) == 4  # a pretrained twin rolls out on its zero condition
    assert name.startswith("action-agnostic") and len(scores["psnr_db"]) == len(scores["ssim"]) == 4
    assert results["demos"] == 2 and all(s < 1.0 for s in results["copy_last_frame"]["ssim"])
    assert scores["delta_psnr_db"] > 0  # its own actions predict the square better than the other demo's
    assert json.load(open(tmp_path / "e.json"))["models"][name] == scores
    assert "copy last frame" in format_results(results)


def test_psnr_and_ssim_follow_their_definitions():
    from adaworld_robot.metrics import psnr, ssim

    rng = torch.Generator().manual_seed(0)
    image = torch.rand(2, 64, 64, 3, generator=rng)
    torch.testing.assert_close(ssim(image, image), torch.ones(2))
    torch.testing.assert_close(psnr(image, (image + 0.1).clamp(0, 1)), psnr(image, (image + 0.1).clamp(0, 1)))
    torch.testing.assert_close(psnr(torch.zeros(1, 8, 8, 3), torch.full((1, 8, 8, 3), 0.1)), torch.tensor([20.0]))
    noisy = [ssim(image, (image + level * torch.randn(image.shape, generator=rng)).clamp(0, 1)).mean().item()
             for level in (0.05, 0.2)]
    assert 1.0 > noisy[0] > noisy[1] > 0.0
    # a uniform brightness change on a flat image: SSIM = (2 μx μy + c1) / (μx² + μy² + c1), the luminance term
    flat_a, flat_b = torch.full((1, 16, 16, 3), 0.5), torch.full((1, 16, 16, 3), 0.25)
    c1 = 0.01 ** 2
    torch.testing.assert_close(ssim(flat_a, flat_b), torch.tensor([(2 * 0.5 * 0.25 + c1) / (0.25 + 0.0625 + c1)]))


def test_fit_adapter_regresses_latents_and_discrete_init_averages():
    torch.manual_seed(0)
    actions = torch.rand(256, 3)
    latents = torch.cat([actions, actions ** 2], dim=1) @ torch.randn(6, 32)
    adapter = ActionAdapter(AdapterConfig(action_dim=3))
    untrained = ((adapter(actions) - latents) ** 2).mean().item()
    assert fit_adapter(adapter, actions, latents, steps=200) < 0.2 * untrained
    discrete = ActionAdapter(AdapterConfig(action_dim=2, discrete=True))
    ids = torch.tensor([0, 0, 1])
    values = torch.tensor([[1.0] * 32, [3.0] * 32, [5.0] * 32])
    fit_adapter(discrete, ids, values)
    torch.testing.assert_close(discrete(torch.tensor([0, 1])), torch.tensor([[2.0] * 32, [5.0] * 32]))


def test_optical_flow_conditions_a_world_model_and_its_adapter_is_fitted_onto_it(video, tmp_path):
    """The paper's flow condition: 16×16 cell means of Farnebäck flow (512-d) in place of the latent action."""
    from adaworld_robot.flow import FLOW_DIM, flow_condition

    still = np.full((64, 64, 3), 60, np.uint8)
    moved = still.copy()
    still[20:28, 20:28], moved[20:28, 23:31] = 255, 255  # the square 3 px to the right
    cells = flow_condition(still, moved).reshape(16, 16, 2)
    assert cells.shape[0] * cells.shape[1] * 2 == FLOW_DIM
    assert abs(cells[5, 5, 0] - 3.0) < 0.2 and abs(cells[5, 5, 1]) < 0.2 and abs(cells[12, 12]).max() < 0.01
    wm_out, adapted_out = str(tmp_path / "wm"), str(tmp_path / "adapted")
    tiny = ["--steps", "3", "--batch-size", "4", "--dim", "32", "--blocks", "1", "--memory", "2", "--precision",
            "fp32", "--no-progress", "--warmup-steps", "1"]
    assert adaworld_main(["train-wm", "--data", video, "--condition", "flow", "--out", wm_out, *tiny]) == 0
    assert loading.load(wm_out, expect="world_model").config.action_dim == FLOW_DIM
    assert adaworld_main(["adapt", "--data", video, "--world-model", wm_out, "--out", adapted_out, "--steps", "2",
                          "--batch-size", "4", "--adapter-fit-steps", "20", "--precision", "fp32", "--no-progress"]) == 0
    record = checkpoints.read_config(adapted_out)
    assert record["action_condition"] == "flow" and record["adapter_fit_mse"] is not None
    assert adaworld_main(["train-wm", "--data", video, "--condition", "pixels", "--out", str(tmp_path / "x"),
                          *tiny]) == 2


def test_a_world_model_on_a_discrete_lam_is_recorded_and_planned_as_the_discrete_condition(video, tmp_path):
    """The paper's discrete condition: the same recipe on an 8-code VQ LAM; its checkpoints say "discrete", so
    `vp2-eval run` labels them adaworld-discrete and refuses them under the continuous model's name."""
    from adaworld_robot.planning import check_condition

    lam, wm_out, adapted_out = str(tmp_path / "lam"), str(tmp_path / "wm"), str(tmp_path / "adapted")
    assert adaworld_main(["train-lam", "--data", video, "--out", lam, "--steps", "2", "--discrete", *LAM_ARGS]) == 0
    assert adaworld_main(["train-wm", "--data", video, "--lam", lam, "--out", wm_out, "--steps", "2", "--batch-size",
                          "4", "--dim", "32", "--blocks", "1", "--memory", "2", "--precision", "fp32",
                          "--no-progress"]) == 0
    assert checkpoints.read_config(wm_out)["action_condition"] == "discrete"
    assert adaworld_main(["adapt", "--data", video, "--world-model", wm_out, "--lam", lam, "--out", adapted_out,
                          "--steps", "1", "--batch-size", "4", "--adapter-fit-steps", "5", "--precision", "fp32",
                          "--no-progress"]) == 0
    record = checkpoints.read_config(adapted_out)
    assert record["action_condition"] == "discrete" and record["adapter_fit_mse"] is not None
    check_condition("adaworld-discrete", adapted_out)
    with pytest.raises(ValueError, match="use --model adaworld-discrete"):
        check_condition("adaworld", adapted_out)


def test_the_training_noise_levels_are_train_wm_fields_that_the_checkpoint_and_its_adaptation_keep(video, tmp_path):
    wm_out, adapted_out = str(tmp_path / "wm"), str(tmp_path / "adapted")
    assert adaworld_main(["train-wm", "--data", video, "--action-agnostic", "--out", wm_out, "--steps", "2",
                          "--batch-size", "4", "--dim", "32", "--blocks", "1", "--memory", "2", "--precision", "fp32",
                          "--no-progress", "--train-log-sigma-mean", "1.5", "--train-log-sigma-std", "0.3"]) == 0
    config = loading.load(wm_out, expect="world_model").config
    assert (config.train_log_sigma_mean, config.train_log_sigma_std) == (1.5, 0.3)
    assert adaworld_main(["adapt", "--data", video, "--world-model", wm_out, "--out", adapted_out, "--steps", "1",
                          "--batch-size", "4", "--precision", "fp32", "--no-progress"]) == 0
    adapted = loading.load(adapted_out, expect="adapted_world_model").world_model.config
    assert (adapted.train_log_sigma_mean, adapted.train_log_sigma_std) == (1.5, 0.3)
