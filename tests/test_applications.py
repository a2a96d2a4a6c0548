"""Latent actions without training: action transfer and control options by clustering, on the square video."""
from __future__ import annotations

import json

import imageio.v2 as imageio
import pytest
import torch

from adaworld_robot.applications import kmeans
from adaworld_robot.cli import main as adaworld_main
from tests.test_adaworld_robot import square_video

TINY = ["--dim", "32", "--batch-size", "16", "--precision", "fp32", "--no-progress", "--warmup-steps", "5",
        "--learning-rate", "1e-3"]


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny LAM that reads the square's move (ΔPSNR > 0, as test_adaworld_robot checks) and a latent-action world
    model on its latents, both through the CLI."""
    root = tmp_path_factory.mktemp("applications")
    video = square_video(str(root / "square.hdf5"))
    lam, wm = str(root / "lam"), str(root / "wm")
    assert adaworld_main(["train-lam", "--data", video, "--out", lam, "--steps", "200", "--encoder-blocks", "1",
                          "--decoder-blocks", "1", *TINY]) == 0
    assert adaworld_main(["train-wm", "--data", video, "--lam", lam, "--out", wm, "--steps", "30", "--blocks", "1",
                          "--memory", "2", *TINY]) == 0
    return {"video": video, "lam": lam, "wm": wm, "root": root}


def test_kmeans_finds_well_separated_clusters():
    generator = torch.Generator().manual_seed(0)
    truth = torch.tensor([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    points = torch.cat([c + 0.1 * torch.randn(50, 2, generator=generator) for c in truth])
    centres = kmeans(points, 3, 20, generator)
    distances = torch.cdist(truth, centres)
    assert (distances.min(dim=1).values < 0.1).all() and len(set(distances.argmin(dim=1).tolist())) == 3


def test_control_options_from_clustered_latents_steer_the_decoder(trained, capsys):
    out = trained["root"] / "options.json"
    assert adaworld_main(["action-options", "--lam", trained["lam"], "--data", trained["video"], "--k", "2", "6",
                          "--pairs", "200", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    table = json.loads(out.read_text())
    assert set(table["options"]) == {"2", "6"} and "ΔPSNR" in printed
    # the nearest option predicts the square's move better than another option would
    assert table["options"]["6"]["delta_psnr_db"] > 0
    assert table["raw_latents"]["delta_psnr_db"] > 0


def test_transfer_replays_a_demos_latent_actions_from_another_first_frame(trained, capsys):
    out = trained["root"] / "transfer.gif"
    video = trained["video"]
    assert adaworld_main(["transfer", "--lam", trained["lam"], "--world-model", trained["wm"], "--demo",
                          f"{video}:demo_10", "--target", f"{video}:demo_11", "--horizon", "5", "--out", str(out)]) == 0
    frames = imageio.mimread(str(out))
    assert len(frames) == 6 and frames[0].shape[:2] == (64 * 3, 64 * 3 * 3)  # demo | target | transferred, 3x
    assert "cosine" in capsys.readouterr().out


def test_transfer_refuses_bad_input_in_one_line(trained, tmp_path, capsys):
    video = trained["video"]
    agnostic = str(tmp_path / "agnostic")
    assert adaworld_main(["train-wm", "--data", video, "--action-agnostic", "--out", agnostic, "--steps", "1",
                          "--blocks", "1", "--memory", "2", *TINY]) == 0
    capsys.readouterr()
    cases = [(["--world-model", agnostic, "--demo", f"{video}:demo_1"], "action-agnostic"),
             (["--world-model", trained["wm"], "--demo", f"{video}:demo_99"], "no data/demo_99"),
             (["--world-model", trained["wm"], "--demo", "demo_1"], "FILE:demo_N")]
    for arguments, message in cases:
        assert adaworld_main(["transfer", "--lam", trained["lam"], "--target", f"{video}:demo_0", *arguments,
                              "--out", str(tmp_path / "t.gif")]) == 2
        error = capsys.readouterr().err.strip()
        assert message in error and len(error.splitlines()) == 1


def test_the_adaptation_curve_scores_each_step_per_model_and_resumes(trained, tmp_path, capsys):
    video = trained["video"]
    agnostic = str(tmp_path / "agnostic")
    assert adaworld_main(["train-wm", "--data", video, "--action-agnostic", "--out", agnostic, "--steps", "5",
                          "--blocks", "1", "--memory", "2", *TINY]) == 0
    arguments = ["adaptation-curve", "--data", video, "--world-models", trained["wm"], agnostic, "--lam",
                 trained["lam"], "--at-steps", "0", "2", "4", "8", "--demos", "2", "--horizon", "3", "--out",
                 str(tmp_path / "curve"), "--batch-size", "8", "--precision", "fp32", "--no-progress"]
    assert adaworld_main(arguments) == 0
    curve = json.loads((tmp_path / "curve" / "curve.json").read_text())
    assert len(curve["models"]) == 2 and all(set(points) == {"0", "2", "4", "8"} for points in curve["models"].values())
    assert (tmp_path / "curve" / "curve.png").stat().st_size > 0 and "adaworld" in capsys.readouterr().out
    assert adaworld_main(arguments) == 0  # again: the finished runs resume and score the same
    assert json.loads((tmp_path / "curve" / "curve.json").read_text())["models"] == curve["models"]


def test_a_pretrained_latent_action_model_is_evaluated_on_the_latents_its_lam_reads(trained):
    from adaworld_robot.evaluation import EvaluateRun, evaluate

    run = EvaluateRun(checkpoints=(trained["wm"],), data=(trained["video"],), horizon=3, lam=trained["lam"])
    (scores,) = evaluate(run)["models"].values()
    assert len(scores["psnr_db"]) == 3 and "delta_psnr_db" in scores
    with pytest.raises(ValueError, match="give --lam"):
        evaluate(EvaluateRun(checkpoints=(trained["wm"],), data=(trained["video"],), horizon=3))


def test_an_adapted_latent_action_model_is_also_scored_on_the_latents_its_lam_reads(trained, tmp_path):
    from adaworld_robot.evaluation import EvaluateRun, evaluate, format_results

    adapted = str(tmp_path / "adapted")
    assert adaworld_main(["adapt", "--data", trained["video"], "--world-model", trained["wm"], "--lam", trained["lam"],
                          "--steps", "2", "--adapter-fit-steps", "5", "--out", adapted, "--batch-size", "8",
                          "--precision", "fp32", "--no-progress"]) == 0
    results = evaluate(EvaluateRun(checkpoints=(adapted,), data=(trained["video"],), horizon=3, lam=trained["lam"],
                                   demos=4))
    models = results["models"]
    (raw,) = [name for name in models if not name.endswith("on LAM latents")]
    assert set(models) == {raw, f"{raw} on LAM latents"}
    assert f"{raw} on LAM latents minus {raw}, paired over the demos" in format_results(results)
    assert models[raw]["psnr_db"] != models[f"{raw} on LAM latents"]["psnr_db"]  # driven by other conditions
    # without --lam, only the raw actions
    assert list(evaluate(EvaluateRun(checkpoints=(adapted,), data=(trained["video"],), horizon=3, demos=4))["models"]) \
        == [raw]


def test_a_paired_difference_is_the_mean_per_demo_gap_with_its_standard_error():
    from adaworld_robot.evaluation import paired_difference

    model, baseline = {"per_demo": {"psnr_db": [2.0, 3.0, 4.0]}}, {"per_demo": {"psnr_db": [1.0, 1.0, 5.0]}}
    mean, error, ahead = paired_difference(model, baseline, "psnr_db")  # differences 1, 2, -1
    assert mean == pytest.approx(2 / 3) and error == pytest.approx(1.5275 / 3 ** 0.5, rel=1e-3)
    assert ahead == pytest.approx(2 / 3)


def test_threads_already_hold_while_adapt_reads_the_latent_actions(trained, tmp_path, monkeypatch):
    """Beside another job, reading latents on every core instead of --threads ran several times slower."""
    from adaworld_robot import recipes

    seen = []
    original = recipes.infer_latent_actions
    monkeypatch.setattr(recipes, "infer_latent_actions",
                        lambda *args, **kwargs: seen.append(torch.get_num_threads()) or original(*args, **kwargs))
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        assert adaworld_main(["adapt", "--data", trained["video"], "--world-model", trained["wm"], "--lam",
                              trained["lam"], "--steps", "1", "--adapter-fit-steps", "1", "--threads", "1", "--out",
                              str(tmp_path / "adapted"), "--batch-size", "4", "--precision", "fp32",
                              "--no-progress"]) == 0
    finally:
        torch.set_num_threads(before)
    assert seen == [1]


def test_the_conditions_a_world_model_is_trained_on_are_kept_for_its_resume(trained, tmp_path):
    import os

    import numpy as np

    from adaworld_robot.data import load_trajectories
    from adaworld_robot.recipes import cached_conditions

    assert os.path.exists(os.path.join(trained["wm"], "conditions_rank0.npz"))  # written by the fixture's train-wm
    trajectories = load_trajectories([trained["video"]], "train")
    calls = []

    def compute():
        calls.append(1)
        return [np.full((len(f) - 1, 3), i, np.float32) for i, f in enumerate(trajectories.frames)]
    first = cached_conditions(str(tmp_path), trajectories, "latent:abc", compute)
    again = cached_conditions(str(tmp_path), trajectories, "latent:abc", compute)
    assert len(calls) == 1 and all(np.array_equal(a, b) for a, b in zip(first, again))
    cached_conditions(str(tmp_path), trajectories, "latent:other-weights", compute)
    assert len(calls) == 2  # another LAM: read again
