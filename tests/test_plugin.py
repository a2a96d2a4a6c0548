"""A user's model through `vp2-eval run --model module:Class`: the contract is checked at the boundary, so each way
of breaking it stops the run in its first second with one line naming the model, what was expected and what came
back; a good model runs with a checkpoint file, a checkpoint folder, or none."""
import json
import re
import sys
import textwrap

import pytest

from vp2_eval.cli import main

TASK = "vp2/RoboDesk-PushRed-v1"

MODELS = textwrap.dedent('''
    import numpy as np

    class Good:
        def __init__(self, env_id, action_dim, checkpoint=None):
            self.checkpoint = checkpoint
        def predict(self, context_frames, actions):
            return np.repeat(context_frames[:, -1:], actions.shape[1], axis=1)
        def fingerprint(self):
            return f"good:{self.checkpoint}"

    class ThreeContext(Good):
        context_frames = 3
        seen = []
        def predict(self, context_frames, actions):
            assert context_frames.shape[1] == 3
            return super().predict(context_frames, actions)

    class OneFrameShort(Good):
        def predict(self, context_frames, actions):
            return super().predict(context_frames, actions)[:, 1:]

    class Uint8(Good):
        def predict(self, context_frames, actions):
            return (super().predict(context_frames, actions) * 255).astype(np.uint8)

    class Range255(Good):
        def predict(self, context_frames, actions):
            return super().predict(context_frames, actions) * 255

    class NaNs(Good):
        def predict(self, context_frames, actions):
            frames = super().predict(context_frames, actions).copy()
            frames[:, 3] = np.nan
            return frames

    class BatchShort(Good):
        def predict(self, context_frames, actions):
            return super().predict(context_frames, actions)[:-1] if len(actions) > 1 else np.zeros((0, 1))

    class Raises(Good):
        def predict(self, context_frames, actions):
            raise RuntimeError("out of GPU memory")

    class WrongKeywords:
        def __init__(self, env, dims):
            pass
''')


@pytest.fixture
def plugins(tmp_path, monkeypatch):
    (tmp_path / "plugs.py").write_text(MODELS)
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop("plugs", None)
    return tmp_path


def run_model(tmp_path, model, *extra):
    return main(["run", "--model", f"plugs:{model}", "--suite", TASK, "--instances", "0", "--seeds", "1",
                 "--samples", "4", "--workers", "1", "--no-progress", "--out", str(tmp_path / f"{model}.jsonl"), *extra])


@pytest.mark.parametrize("model, message", [
    ("OneFrameShort", "predict returned shape (1, 10, 64, 64, 3); expected (1, 11, 64, 64, 3) floats in [0, 1]"),
    ("Uint8", "predict returned uint8 frames; expected (1, 11, 64, 64, 3) floats in [0, 1] (uint8 frames in 0-255 "
              "must be divided by 255)"),
    ("Range255", "predict returned values in [128, 128]; expected"),
    ("NaNs", "predict returned 12288 NaN or infinite values; expected"),
    ("BatchShort", "predict returned shape (0, 1); expected (1, 11, 64, 64, 3)"),
    ("Raises", "predict raised RuntimeError: out of GPU memory"),
    ("WrongKeywords", "WrongKeywords(env_id='vp2/RoboDesk-PushRed-v1', action_dim=5, checkpoint=None) raised "
                      "TypeError"),
])
def test_a_model_that_breaks_the_contract_stops_the_run_with_one_line(plugins, capsys, model, message):
    assert run_model(plugins, model) == 1
    error = capsys.readouterr().err
    assert f"vp2-eval: error: model plugs:{model}" in error and message in error and error.count("\n") == 1, error
    assert not (plugins / f"{model}.jsonl").exists() or not (plugins / f"{model}.jsonl").read_text()


def test_a_batch_one_sample_short_is_named_at_full_batch_size(plugins, capsys):
    """The probe's batch of one passes a model that drops the last sample of a batch; the first planning call's
    check names the batch."""
    (plugins / "plugs.py").write_text(MODELS + textwrap.dedent('''
        class ShortOfFull(Good):
            def predict(self, context_frames, actions):
                frames = super().predict(context_frames, actions)
                return frames[:-1] if len(actions) > 1 else frames
    '''))
    assert run_model(plugins, "ShortOfFull") == 1
    assert "predict returned shape (3, 11, 64, 64, 3); expected (4, 11, 64, 64, 3)" in capsys.readouterr().err


@pytest.mark.parametrize("checkpoint", ["file", "folder", "none"])
def test_a_good_model_gets_its_checkpoint_as_given_a_file_a_folder_or_none(plugins, checkpoint):
    path = {"file": plugins / "weights.bin", "folder": plugins / "weights", "none": None}[checkpoint]
    if checkpoint == "file":
        path.write_bytes(b"\0")
    elif checkpoint == "folder":
        path.mkdir()
    extra = ["--checkpoint", str(path)] if path else []
    assert run_model(plugins, "Good", *extra) == 0
    record = json.loads((plugins / "Good.jsonl").read_text().splitlines()[0])
    assert record["checkpoint_hash"] == f"good:{path}" and record["steps_played"] == 15


def test_a_model_declares_its_own_context_length(plugins):
    assert run_model(plugins, "ThreeContext") == 0


def test_a_missing_checkpoint_and_zero_workers_are_refused_before_the_work(plugins, capsys):
    assert run_model(plugins, "Good", "--checkpoint", str(plugins / "nowhere")) == 2
    assert "checkpoint" in capsys.readouterr().err
    assert main(["run", "--model", "random", "--suite", TASK, "--workers", "0", "--out", str(plugins / "r.jsonl")]) == 2
    assert "workers must be >= 1, got 0" in capsys.readouterr().err


VP2_MODEL = textwrap.dedent('''
    import numpy as np

    class CopyLastVP2:
        """Written for VP²'s interface: constructed from its config's keywords, called with VP²'s batch dict."""
        def __init__(self, n_past, planning_modalities, checkpoint_dir=None):
            assert planning_modalities == ["rgb"]
            self.num_context, self.base_prediction_modality = n_past, "rgb"
            self.calls = 0
        def __call__(self, batch):
            video, actions = batch["video"], batch["actions"]
            assert video.shape[1] == self.num_context and actions.shape[1] == self.num_context - 1 + 10
            return {"rgb": np.repeat(video[:, -1:], actions.shape[1], axis=1)}
        def close(self):
            pass
''')


def test_a_model_written_for_vp2s_interface_runs_unchanged_from_its_config(tmp_path, monkeypatch):
    (tmp_path / "vp2_style.py").write_text(VP2_MODEL)
    (tmp_path / "model.yaml").write_text("_target_: vp2_style.CopyLastVP2\nn_past: 2\nplanning_modalities: [rgb]\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "vp2.jsonl"
    assert main(["run", "--model", "vp2:vp2_style:CopyLastVP2", "--model-config", str(tmp_path / "model.yaml"),
                 "--suite", TASK, "--instances", "0", "--seeds", "1", "--samples", "4", "--workers", "1",
                 "--no-progress", "--out", str(out)]) == 0
    record = json.loads(out.read_text().splitlines()[0])
    assert record["model"] == "vp2:vp2_style:CopyLastVP2" and record["steps_played"] == 15


def test_a_model_config_without_a_vp2_model_is_refused(plugins, capsys):
    assert run_model(plugins, "Good", "--model-config", "x.yaml") == 2
    assert "model-config: only for a VP²-interface model" in capsys.readouterr().err


def test_a_model_an_installed_package_registers_is_found_by_its_name(plugins, capsys):
    """A package registers its model under the vp2_eval.models entry-point group; vp2-eval lists it and runs it
    by name. (A dist-info folder on sys.path is what pip installs.)"""
    info = plugins / "plugdist-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: plugdist\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[vp2_eval.models]\ngood-model = plugs:Good\n")
    assert main(["models"]) == 0
    listed = capsys.readouterr().out
    assert re.search(r"^  good-model +plugs:Good$", listed, re.M)
    assert re.search(r"^  adaworld +adaworld_robot.planning:AdaWorld$", listed, re.M)  # ours, registered as anyone's
    out = plugins / "named.jsonl"
    assert main(["run", "--model", "good-model", "--suite", TASK, "--instances", "0", "--seeds", "1", "--samples", "4",
                 "--workers", "1", "--no-progress", "--out", str(out)]) == 0
    assert json.loads(out.read_text().splitlines()[0])["checkpoint_hash"] == "good:None"
