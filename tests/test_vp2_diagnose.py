"""vp2-eval diagnose: the measures of a planning call, and the simulator agreeing with itself end to end."""
import json
import os

import sim_envs  # noqa: F401  (fixes the GL backend before mujoco loads)

import numpy as np
import pytest

from vp2_eval.diagnose import DiagnoseConfig, average_ranks, compare_call, diagnose, spearman


def test_ranks_share_ties_and_spearman_is_none_when_nothing_varies():
    np.testing.assert_allclose(average_ranks(np.array([3.0, 1.0, 3.0, 2.0])), [2.5, 0.0, 2.5, 1.0])
    assert spearman(np.array([1, 2, 3, 4]), np.array([10, 20, 30, 40])) == pytest.approx(1.0)
    assert spearman(np.array([1, 2, 3, 4]), np.array([4, 3, 2, 1])) == pytest.approx(-1.0)
    assert spearman(np.array([1, 2, 3]), np.array([5, 5, 5])) is None


def test_a_call_reports_what_each_cost_would_choose():
    true_costs = np.arange(20.0)  # sequence i costs i in reality
    model_costs = true_costs[::-1].copy()  # the model orders them backwards
    outcome = np.arange(20.0) / 100  # and the true score follows the true cost
    solved = outcome < 0.05
    measures = compare_call(model_costs, true_costs, outcome, solved)
    assert measures["rank_model_vs_true_cost"] == pytest.approx(-1.0)
    assert measures["rank_true_cost_vs_score"] == pytest.approx(1.0)
    assert measures["score_true_cost_choice"] == pytest.approx(np.mean(outcome[:10]))  # the ten cheapest in reality
    assert measures["score_model_choice"] == pytest.approx(np.mean(outcome[10:]))  # the ten the model likes
    assert measures["score_random_choice"] == pytest.approx(outcome.mean())
    assert measures["score_best_sample"] == 0.0
    assert measures["solved_true_cost_choice"] == 0.5 and measures["solved_model_choice"] == 0.0
    assert measures["solved_any_sample"] == 1.0


def test_the_simulator_diagnosed_as_a_model_agrees_with_itself(tmp_path):
    """The plumbing check: the same sequences from the same states through the same cost, so the model side and
    the true side are identical frame for frame (any offset of a frame or an action would break this)."""
    out = str(tmp_path / "diagnose.json")
    report = diagnose(DiagnoseConfig(model="simulator", suite=("RoboDesk-PushRed-v1",), first_instances=1,
                                     along=(0.0, 0.5), samples=6, workers=1, cost="pixel_sse", out=out,
                                     progress=False))
    assert [c["along"] for c in report["calls"]] == [0.0, 0.5]
    for call in report["calls"]:
        assert len(call["psnr_per_step"]) == 10 and min(call["psnr_per_step"]) == 100.0  # identical frames
        assert call["rank_model_vs_true_cost"] == pytest.approx(1.0)
        assert call["score_model_choice"] == call["score_true_cost_choice"]
        assert os.path.exists(os.path.join(out + ".frames", call["sheet"]))
    assert json.load(open(out))["summary"]["vp2/RoboDesk-PushRed-v1 @ 0.50"]["calls"] == 1


def test_diagnose_refuses_the_random_model_and_bad_fractions(tmp_path):
    with pytest.raises(ValueError, match="does not plan"):
        diagnose(DiagnoseConfig(model="random", out=str(tmp_path / "d.json")))
    with pytest.raises(ValueError, match="along"):
        diagnose(DiagnoseConfig(model="simulator", along=(1.5,), out=str(tmp_path / "d.json")))
