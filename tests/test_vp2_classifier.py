"""RoboDesk's protocol cost: a success classifier trained from simulator labels, and the error without one."""
import os

import sim_envs  # noqa: F401  (fixes the GL backend before mujoco loads)

import numpy as np
import pytest

from vp2_eval.runner import RunConfig, run

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PUSH_RED = "vp2/RoboDesk-PushRed-v1"


@pytest.fixture(scope="module")
def push_red_data(tmp_path_factory):
    from data_gen.cli import main as data_gen_main

    out = str(tmp_path_factory.mktemp("robodesk") / "push_red.hdf5")
    assert data_gen_main(["collect", "--env", PUSH_RED, "--policy", "scripted", "--episodes", "10", "--steps", "12",
                          "--noise", "0.1", "--workers", "1", "--no-progress", "--out", out]) == 0
    return out


def test_a_success_classifier_trains_from_simulator_labels_and_drives_the_robodesk_cost(push_red_data, tmp_path):
    from vp2_eval.classifier import TrainClassifierConfig, label_frames, load_classifier, train_classifier
    from vp2_eval.costs import ClassifierCost, pixel_sse

    frames, labels = label_frames(PUSH_RED, (push_red_data,), "train")
    assert frames.shape == (len(labels), 64, 64, 3) and 0 < labels.sum() < len(labels)  # pressed and unpressed
    report = train_classifier(TrainClassifierConfig(task=PUSH_RED, data=(push_red_data,), steps=60, batch_size=16,
                                                    out=str(tmp_path / "classifiers")), str(tmp_path))
    assert report["train_fit"]["balanced_accuracy"] > 0.6
    assert set(report["held_out"]) >= {"accuracy", "balanced_accuracy", "frames"}
    (tmp_path / "tasks").mkdir()  # load_classifier reads <tasks dir>/classifiers/
    os.replace(tmp_path / "classifiers", tmp_path / "tasks" / "classifiers")
    classifier = load_classifier(str(tmp_path / "tasks"), PUSH_RED)
    predicted = np.random.default_rng(0).uniform(size=(3, 2, 64, 64, 3)).astype(np.float32)
    goal = predicted[0, 0]
    import torch
    with torch.no_grad():
        logits = classifier(torch.as_tensor(predicted.reshape(6, 64, 64, 3))).numpy().reshape(3, 2).sum(1)
    expected = 0.5 * pixel_sse(predicted, goal) - 10.0 * logits
    np.testing.assert_allclose(ClassifierCost(classifier)(predicted, goal), expected, rtol=1e-5)


def test_the_protocol_cost_without_a_trained_classifier_says_how_to_train_one(tmp_path):
    import shutil

    (tmp_path / "tasks").mkdir()  # the shipped task file, no classifiers/ beside it
    shutil.copy(os.path.join(ROOT, "tasks", "RoboDesk-PushRed-v1.hdf5"), tmp_path / "tasks")
    with pytest.raises(ValueError, match="no success classifier for vp2/RoboDesk-PushRed-v1 .* vp2-eval train-classifier"):
        run(RunConfig(model="simulator", suite=(PUSH_RED,), seeds=(1,), workers=1, tasks_dir=str(tmp_path / "tasks"),
                      out=str(tmp_path / "r.jsonl"), progress=False))


def test_the_vp2_architecture_is_vp2s_conv_predictor_layer_for_layer():
    from vp2_eval.classifier import ClassifierConfig, build_classifier

    model = build_classifier(ClassifierConfig(architecture="vp2"))
    # s-tian/vp2 util/conv_predictor.py, ConvPredictor(num_linear_layers=1), in the order its state dict holds them
    vp2_layout = [(32, 3, 3, 3), (32,)] + [(32, 32, 3, 3), (32,)] * 6 + [(3, 32, 3, 3), (3,), (1024, 12288), (1024,),
                                                                       (1, 1024), (1,)]
    assert [tuple(p.shape) for p in model.parameters()] == vp2_layout
    assert sum(p.numel() for p in model.parameters()) == 12_642_212
    import torch
    frames = torch.rand(2, 64, 64, 3)
    assert model(frames).shape == (2,)


def test_a_vp2_classifier_trains_with_vp2s_recipe_and_loads_back_as_trained(push_red_data, tmp_path):
    import torch

    from vp2_eval.classifier import TrainClassifierConfig, load_classifier, train_classifier

    report = train_classifier(TrainClassifierConfig(
        task=PUSH_RED, data=(push_red_data,), architecture="vp2", steps=3, batch_size=8, balanced=False,
        clip_grad_norm=1.0, progress=False, out=str(tmp_path / "tasks" / "classifiers")), str(tmp_path))
    assert report["config"]["architecture"] == "vp2" and report["train"]["clip_grad_norm"] == 1.0
    loaded = load_classifier(str(tmp_path / "tasks"), PUSH_RED)
    assert type(loaded).__name__ == "VP2SuccessClassifier"
    frames = torch.rand(3, 64, 64, 3)
    with torch.no_grad():
        logits = loaded(frames)
    assert torch.isfinite(logits).all() and logits.shape == (3,)


def test_an_unknown_architecture_is_one_line_naming_the_choices_before_any_labelling(tmp_path):
    from vp2_eval.classifier import TrainClassifierConfig, train_classifier

    with pytest.raises(ValueError, match=r"^architecture: unknown 'resnet'; valid choices: small, vp2$"):
        train_classifier(TrainClassifierConfig(task=PUSH_RED, data=(str(tmp_path / "missing.hdf5"),),
                                               architecture="resnet"), str(tmp_path))
