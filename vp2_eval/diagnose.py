"""``vp2-eval diagnose``: where planning with a model falls short, measured one planning call at a time.

At a state an episode visits, the planner's first-round samples are played in the simulator (true frames, and the
task's score after every step) and predicted by the model; the two are then compared on what planning needs:
- prediction: PSNR of the model's frames against the true ones per step, under the planner's own action
  distribution (not the demonstrations' actions the model was trained and evaluated on);
- ranking: the rank correlation of the cost on predicted frames with the cost on true frames (does the model order
  the plans as reality does?), and of the cost on true frames with the true score (does the cost point to the goal
  at all?);
- choice: the true score of the plans each would pick (the 10 lowest-cost sequences), beside the mean of all samples
  (choosing at random) and the best sample (a perfect choice).
The states: the episode's start, and points along the noise-free scripted run that made the instance's goal (where
the arm is already at work, so that plans differ in their outcome).
"""
from __future__ import annotations

import json
import os
import zlib
from dataclasses import asdict, dataclass, field

import numpy as np

from vp2_eval.suites import DEFAULT_TASKS_DIR, SUITES

TOP_PLANS = 10


@dataclass(frozen=True)
class DiagnoseConfig:
    """Compare a model's planning calls with the simulator's at states along each task's scripted solution."""

    model: str = field(default="adaworld", metadata={
        "help": "adaworld, action-agnostic, optical-flow, package.module:Class (as vp2-eval run), or simulator "
                "(a self-check: it must agree with itself)"})
    checkpoint: str = field(default="", metadata={"help": "as vp2-eval run: a checkpoint, or a folder per action space"})
    suite: tuple[str, ...] = field(default=("vp2",), metadata={
        "help": f"suites ({', '.join(SUITES)}) and/or task ids"})
    first_instances: int = field(default=3, metadata={"help": "diagnose the first N instances of each task"})
    along: tuple[float, ...] = field(default=(0.0, 0.8), metadata={
        "help": "where to plan: 0 is the episode's start, f > 0 the state a fraction f along the scripted run "
                "to the goal"})
    samples: int = field(default=0, metadata={"help": "sequences per call (0: the protocol's)"})
    sampling_steps: int = field(default=0, metadata={"help": "world-model denoising steps (0: the checkpoint's)"})
    precision: str = field(default="auto", metadata={"help": "world-model arithmetic: auto, fp32 or bf16 (as run)"})
    cost: str = field(default="protocol", metadata={"help": "protocol or pixel_sse (as vp2-eval run)"})
    workers: int = field(default=2, metadata={"help": "simulator worker processes and torch threads"})
    seed: int = field(default=0, metadata={"help": "seed of the sampled sequences"})
    tasks_dir: str = field(default=DEFAULT_TASKS_DIR, metadata={"help": "folder of task-set files"})
    out: str = field(default="results/diagnose.json", metadata={
        "help": "JSON of every call's measurements; a PNG per call beside it (<out>.frames/)"})
    progress: bool = field(default=True, metadata={"help": "show a progress bar"})


def average_ranks(values: np.ndarray) -> np.ndarray:
    """Ranks 0..n-1, ties sharing their mean rank (Spearman's convention)."""
    order = np.argsort(values, kind="stable")
    ranks = np.empty(len(values))
    ranks[order] = np.arange(len(values))
    _, inverse = np.unique(values, return_inverse=True)
    return (np.bincount(inverse, ranks) / np.bincount(inverse))[inverse]


def spearman(a: np.ndarray, b: np.ndarray) -> float | None:
    """Spearman's rank correlation; None where either side is constant (nothing to rank)."""
    ra, rb = average_ranks(np.asarray(a, float)), average_ranks(np.asarray(b, float))
    if ra.std() == 0 or rb.std() == 0:
        return None
    return float(np.corrcoef(ra, rb)[0, 1])


def psnr_per_step(predicted: np.ndarray, true: np.ndarray) -> np.ndarray:
    """(S, N, H, W, 3) in [0, 1] each -> (N,) mean over sequences of each frame's PSNR."""
    error = np.square(np.asarray(predicted, np.float64) - np.asarray(true, np.float64))
    mse = np.maximum(error.reshape(*error.shape[:2], -1).mean(axis=2), 1e-10)  # (S, N)
    return (10 * np.log10(1.0 / mse)).mean(axis=0)


def compare_call(model_costs: np.ndarray, true_costs: np.ndarray, outcome: np.ndarray, solved: np.ndarray) -> dict:
    """The ranking and choice measures of one call. outcome (S,): each sequence's best true score over its steps
    (lower is better); solved (S,): whether it solves the task at some step."""
    by_model = np.argsort(model_costs, kind="stable")[:TOP_PLANS]
    by_truth = np.argsort(true_costs, kind="stable")[:TOP_PLANS]
    return {
        "rank_model_vs_true_cost": spearman(model_costs, true_costs),
        "rank_true_cost_vs_score": spearman(true_costs, outcome),
        "rank_model_cost_vs_score": spearman(model_costs, outcome),
        "score_model_choice": float(outcome[by_model].mean()),
        "score_true_cost_choice": float(outcome[by_truth].mean()),
        "score_random_choice": float(outcome.mean()),
        "score_best_sample": float(outcome.min()),
        "solved_model_choice": float(solved[by_model].mean()),
        "solved_true_cost_choice": float(solved[by_truth].mean()),
        "solved_random_choice": float(solved.mean()),
        "solved_any_sample": float(solved.any()),
    }


def scripted_states(env, instance, steps: int) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray]]:
    """States, frames and actions of the noise-free scripted run that made the instance's goal (as data-gen tasks
    ran it: from the instance seed's reset, until solved or ``steps``)."""
    from data_gen.policies import NoiseConfig, make_policy
    from data_gen.task_sets import scripted_run

    policy = make_policy("scripted", instance.env_id, NoiseConfig())
    states, frames, actions = [], [], []
    for observation, action in scripted_run(env, policy, instance.seed, instance.index, steps):
        states.append(env.unwrapped.get_state())
        frames.append(observation["image"])
        if action is not None:
            actions.append(action)
    return states, frames, actions


def planning_points(env, instance, along: tuple[float, ...]) -> list[tuple[float, np.ndarray, np.ndarray, np.ndarray]]:
    """(fraction, state, context frames (2, 64, 64, 3) uint8, action taken between them) for each fraction."""
    from data_gen.task_sets import GOAL_SEARCH_STEPS
    from vp2_eval.episode import EPISODE_STEPS

    points = []
    unwrapped = env.unwrapped
    zero = np.zeros(env.action_space.shape, np.float32)
    if 0.0 in along:  # the episode's start: the instance restored, the reset's zero action, the first agent step
        unwrapped.reset(seed=instance.seed)
        unwrapped.set_state(instance.initial_state)
        first = unwrapped.step(zero)[0]["image"]
        second = unwrapped.step(zero)[0]["image"]
        points.append((0.0, unwrapped.get_state(), np.stack([first, second]), zero))
    later = [f for f in along if f > 0]
    if later:
        states, frames, actions = scripted_states(env, instance, GOAL_SEARCH_STEPS.get(instance.env_id, EPISODE_STEPS))
        for fraction in later:
            k = min(len(actions), max(1, int(round(fraction * len(actions)))))
            points.append((fraction, states[k], np.stack(frames[k - 1:k + 1]), actions[k - 1]))
    return points


def call_sheet(true_frames: np.ndarray, predicted: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Two rows for the sequence the model picks: what the simulator does, what the model predicted; goal at the end."""
    top = np.concatenate(list(true_frames) + [goal], axis=1)
    bottom = np.concatenate(list((np.clip(predicted, 0, 1) * 255).round().astype(np.uint8)) + [goal], axis=1)
    return np.concatenate([top, bottom], axis=0)


def diagnose_call(task_model, oracle, instance, point, goal_state, rng: np.random.Generator) -> tuple[dict, np.ndarray]:
    """One planning call through the model and through the simulator: its measures, and the picture of the
    model's favourite plan (true frames above predicted ones)."""
    from vp2_eval.planners import evaluate_sequences, mppi_samples

    fraction, state, context, past_action = point
    mppi = task_model.planner_config  # the first round of a plan: no warm start
    action_dim = len(mppi.noise_std)
    sequences = mppi_samples(np.zeros((mppi.horizon, action_dim)), mppi, rng)
    goal = instance.goal_image.astype(np.float32) / 255.0
    if task_model.sync is not None:  # the simulator as the model: it plays from the same state
        task_model.sync(state)
    model_rewards, predicted = evaluate_sequences(task_model.model, context.astype(np.float32) / 255.0, past_action,
                                                  sequences, goal, task_model.cost)
    oracle.sync(state)
    played = np.concatenate([np.broadcast_to(past_action, (len(sequences), 1, action_dim)), sequences], axis=1)
    true_frames, scores, solved = oracle.play(played, goal_state)
    true01 = true_frames.astype(np.float32) / 255.0
    record = {"task": instance.env_id, "instance": instance.index, "along": fraction, "score_now": float(scores[0, 0]),
              "psnr_per_step": [round(float(v), 3) for v in psnr_per_step(predicted[:, 1:], true01[:, 1:])],
              **compare_call(-model_rewards, task_model.cost(true01, goal), scores.min(axis=1), solved.any(axis=1))}
    pick = int(np.argmax(model_rewards))
    return record, call_sheet(true_frames[pick], predicted[pick], instance.goal_image)


def diagnose(config: DiagnoseConfig) -> dict:
    import imageio.v2 as imageio
    from tqdm import tqdm

    import sim_envs
    from data_gen.task_sets import load_task_file
    from sim_envs.files import write_atomically
    from vp2_eval.models import SimulatorModel, installed_models
    from vp2_eval.run_config import RunConfig, validate
    from vp2_eval.task_model import TaskModel
    from vp2_eval.suites import task_file

    if config.model == "random":
        raise ValueError("model 'random' does not plan; valid choices: simulator (a self-check: it agrees with "
                         f"itself), {', '.join(installed_models())}, or package.module:Class")
    if config.first_instances <= 0:
        raise ValueError(f"first_instances must be > 0, got {config.first_instances}")
    if not config.along or any(not 0.0 <= f <= 1.0 for f in config.along):
        raise ValueError(f"along: give fractions in [0, 1], got {list(config.along)}")
    run_config = RunConfig(model=config.model, checkpoint=config.checkpoint, suite=config.suite,
                           samples=config.samples, sampling_steps=config.sampling_steps, precision=config.precision,
                           cost=config.cost, workers=config.workers, tasks_dir=config.tasks_dir)
    tasks = validate(run_config)
    frames_dir = config.out + ".frames"
    os.makedirs(frames_dir, exist_ok=True)
    calls = []
    work = [(task, instance) for task in tasks
            for instance in load_task_file(task_file(task, config.tasks_dir))[:config.first_instances]]
    progress = tqdm(total=len(work) * len(config.along), desc="diagnose", unit="call", disable=not config.progress)
    for task in tasks:
        env = sim_envs.make(task)
        action_dim = env.action_space.shape[0]
        task_model = TaskModel(run_config, task, action_dim)
        oracle = SimulatorModel(task, workers=max(1, config.workers))
        rng = np.random.default_rng([config.seed, zlib.crc32(task.encode())])
        for _, instance in [w for w in work if w[0] == task]:
            goal_state = instance.goal_state if env.unwrapped.goal_conditioned else None
            for point in planning_points(env, instance, config.along):
                record, sheet_image = diagnose_call(task_model, oracle, instance, point, goal_state, rng)
                sheet = f"{task.split('/')[1]}_i{instance.index}_at{point[0]:.2f}.png"
                write_atomically(os.path.join(frames_dir, sheet),
                                 lambda tmp, image=sheet_image: imageio.imwrite(tmp, image, format="PNG"))
                record["sheet"] = sheet
                calls.append(record)
                progress.update()
        oracle.close()
        task_model.close()
        env.close()
    progress.close()
    report = {"config": asdict(config), "calls": calls, "summary": summarise(calls)}
    write_atomically(config.out, lambda tmp: open(tmp, "w").write(json.dumps(report, indent=1)))
    return report


SUMMARY_FIELDS = ("rank_model_vs_true_cost", "rank_true_cost_vs_score", "rank_model_cost_vs_score",
                  "score_model_choice", "score_true_cost_choice", "score_random_choice", "score_best_sample",
                  "solved_model_choice", "solved_true_cost_choice", "solved_random_choice", "solved_any_sample")


def summarise(calls: list[dict]) -> dict:
    """Per task and planning point: the mean of each measure over instances (None values left out)."""
    summary: dict[str, dict] = {}
    for key in dict.fromkeys((c["task"], c["along"]) for c in calls):
        group = [c for c in calls if (c["task"], c["along"]) == key]
        row = {"calls": len(group),
               "psnr_first": float(np.mean([c["psnr_per_step"][0] for c in group])),
               "psnr_last": float(np.mean([c["psnr_per_step"][-1] for c in group]))}
        for name in SUMMARY_FIELDS:
            values = [c[name] for c in group if c[name] is not None]
            row[name] = float(np.mean(values)) if values else None
        summary[f"{key[0]} @ {key[1]:.2f}"] = row
    return summary


def format_summary(summary: dict) -> str:
    columns = [("calls", "calls", "{:d}"), ("psnr_first", "PSNR t+1", "{:.1f}"), ("psnr_last", "PSNR t+10", "{:.1f}"),
               ("rank_model_vs_true_cost", "ρ model/true cost", "{:+.2f}"),
               ("rank_true_cost_vs_score", "ρ true cost/score", "{:+.2f}"),
               ("rank_model_cost_vs_score", "ρ model cost/score", "{:+.2f}"),
               ("score_model_choice", "score: model pick", "{:.3f}"),
               ("score_true_cost_choice", "true-cost pick", "{:.3f}"), ("score_random_choice", "random", "{:.3f}"),
               ("score_best_sample", "best", "{:.3f}"),
               ("solved_model_choice", "solved: model pick", "{:.2f}"),
               ("solved_true_cost_choice", "true-cost pick", "{:.2f}"), ("solved_random_choice", "random", "{:.2f}"),
               ("solved_any_sample", "any sample", "{:.2f}")]
    lines = ["| task @ along | " + " | ".join(title for _, title, _ in columns) + " |",
             "|---" * (len(columns) + 1) + "|"]
    for key, row in summary.items():
        cells = ["-" if row[name] is None else fmt.format(row[name]) for name, _, fmt in columns]
        lines.append(f"| {key} | " + " | ".join(cells) + " |")
    return "\n".join(lines)
