"""What each robosuite push instance asks and what each model made of it, read from the task file's states and the
committed episode records: the rows of ``results/vp2_sampler/CAMPAIGN.md``'s push table, and with ``--moves`` how
often each model's episodes end with the objects nearer their goal than they started, or farther, and with ``--reach``
whether the instances the oracle solves start with their nearest object to move closer to the hand.

A row gives each object the goal moves more than the 5 cm success radius (its distance, its direction off +x, away
from the arm's base, and where it starts from the hand, ahead / beside), the nearest such object's reach (its distance
from the hand in the table's plane), and per model the seeds that solve it (at which step) and the episodes that knock
an object off the table (ending over 1 m from its goal). A test holds CAMPAIGN.md's rows to this script's.

    .venv/bin/python benchmarks/push_instances.py --instances 30-39
    .venv/bin/python benchmarks/push_instances.py --instances 0-39 --moves
    .venv/bin/python benchmarks/push_instances.py --instances 0-39 --reach
"""
from __future__ import annotations

import argparse
import math
import os
from dataclasses import dataclass

import sim_envs
import numpy as np

from data_gen.task_sets import TaskInstance, load_task_file
from sim_envs.cli import expand_ranges, int_or_range
from sim_envs.robosuite_push import SUCCESS_DISTANCE_M
from vp2_eval.results import read_records
from vp2_eval.suites import DEFAULT_TASKS_DIR, task_file

TASK = "vp2/RobosuitePush-v1"
OFF_THE_TABLE_M = 1.0  # a final score past this means an object fell: no push leaves one a metre off on the table
UNCHANGED_M = 0.01  # a final score within this of the start's counts as leaving the objects where they were
# CAMPAIGN.md's columns: (heading, model name in the records, the records' file under results/)
MODELS = (("oracle", "simulator", "vp2_sampler/oracle.jsonl"), ("AdaWorld", "adaworld", "vp2_sampler/adaworld.jsonl"),
          ("twin", "action-agnostic", "vp2_sampler/action_agnostic.jsonl"),
          ("flow", "optical-flow", "vp2_sampler/optical_flow.jsonl"),
          ("discrete", "adaworld-discrete", "vp2_sampler/adaworld_discrete.jsonl"), ("random", "random", "random.jsonl"))


@dataclass(frozen=True)
class PushLayout:
    """The objects of one instance, in the table's frame, as the planner sees them at reset."""
    hand: np.ndarray  # (3,)
    start: np.ndarray  # (4, 3) object positions
    goal: np.ndarray  # (4, 3)

    @property
    def moved(self) -> list[int]:
        """The objects the goal moves past the success radius: the ones a plan has to push."""
        return [i for i, d in enumerate(np.linalg.norm(self.goal - self.start, axis=1)) if d > SUCCESS_DISTANCE_M]

    @property
    def start_score(self) -> float:
        """The task's score before any action: the farthest object's distance from its goal."""
        return float(np.linalg.norm(self.goal - self.start, axis=1).max())


def layout(env, instance: TaskInstance) -> PushLayout:
    push = env.unwrapped
    push.set_state(instance.initial_state)
    return PushLayout(hand=push.data.xpos[push.scene.eef_body_id].copy(),
                      start=push.object_positions(instance.initial_state),
                      goal=push.object_positions(instance.goal_state))


def objects_cell(push: PushLayout) -> str:
    parts = []
    for i in push.moved:
        shift, from_hand = push.goal[i] - push.start[i], (push.start[i] - push.hand) * 100
        # rounded to whole degrees and centimetres first, and 0.0 added, so that a tiny negative prints "+0", not "-0"
        direction = round(math.degrees(math.atan2(shift[1], shift[0]))) + 0.0
        from_hand = np.round(from_hand) + 0.0
        parts.append(f"{np.linalg.norm(shift) * 100:.1f} cm at {direction:+.0f}°, "
                     f"from {from_hand[0]:+.0f} / {from_hand[1]:+.0f} cm")
    return "; ".join(parts)


def reach_cm(push: PushLayout) -> float:
    return min(float(np.linalg.norm((push.start[i] - push.hand)[:2])) * 100 for i in push.moved)


def outcome_cell(episodes: list[dict]) -> str:
    """The seeds that solve the instance, '(step)' after each, then how many episodes knock an object off."""
    solved = ", ".join(f"{r['seed']} ({r['steps_played']})" for r in sorted(episodes, key=lambda r: r["seed"])
                       if r["success"]) or "none"
    off = sum(r["final_score"] > OFF_THE_TABLE_M for r in episodes)
    return f"{solved}; {off} off the table" if off else solved


def model_records(results_dir: str) -> dict[str, dict[int, list[dict]]]:
    """Each model's push episodes by instance, the last record of an episode winning as in `vp2-eval table`."""
    by_model = {}
    for _, model, path in MODELS:
        episodes = {(r["instance"], r["seed"]): r for r in read_records(os.path.join(results_dir, path))
                    if r["task"] == TASK and r["model"] == model}
        by_model[model] = {}
        for (instance, _), record in sorted(episodes.items()):
            by_model[model].setdefault(instance, []).append(record)
    return by_model


def instance_rows(instances: list[TaskInstance], env, records: dict[str, dict[int, list[dict]]]) -> list[str]:
    rows = []
    for instance in instances:
        push = layout(env, instance)
        cells = [outcome_cell(records[model][instance.index]) if instance.index in records[model] else "not run"
                 for _, model, _ in MODELS]
        rows.append(f"| {instance.index} | {objects_cell(push)} | {reach_cm(push):.0f} | " + " | ".join(cells) + " |")
    return rows


def moves_table(instances: list[TaskInstance], env, records: dict[str, dict[int, list[dict]]]) -> str:
    """Per model, the share of episodes whose final score is below the start's by over 1 cm (nearer), above it
    (farther), or neither; those that knock an object off count as farther and are also counted apart."""
    start = {instance.index: layout(env, instance).start_score for instance in instances}
    lines = ["| model | episodes | nearer | farther | unchanged | off the table |", "|---|---|---|---|---|---|"]
    for heading, model, _ in MODELS:
        episodes = [r for index in start for r in records[model].get(index, [])]
        change = np.array([r["final_score"] - start[r["instance"]] for r in episodes])
        off = sum(r["final_score"] > OFF_THE_TABLE_M for r in episodes)
        shares = [np.mean(change < -UNCHANGED_M), np.mean(change > UNCHANGED_M), np.mean(abs(change) <= UNCHANGED_M)]
        percents = " | ".join(f"{100 * share:.0f} %" for share in shares)
        lines.append(f"| {heading} | {len(episodes)} | {percents} | {off} |")
    return "\n".join(lines)


def reach_sentence(instances: list[TaskInstance], env, records: dict[str, dict[int, list[dict]]]) -> str:
    """The reach check: the nearest object to move's reach on the instances the oracle solves at least once against
    those it never solves, by a two-sided Mann-Whitney U test (post hoc: it was looked at after the results)."""
    from scipy.stats import mannwhitneyu

    solved, never = [], []
    for instance in instances:
        oracle = records["simulator"].get(instance.index, [])
        (solved if any(r["success"] for r in oracle) else never).append(reach_cm(layout(env, instance)))
    if not solved or not never:
        raise SystemExit("--reach needs instances the oracle solves and instances it never solves")
    p = mannwhitneyu(solved, never, alternative="two-sided").pvalue
    first, last = instances[0].index, instances[-1].index
    return (f"a median {np.median(solved):.1f} cm from the hand on the {len(solved)} instances of {first}-{last} the "
            f"oracle solves at least once, {np.median(never):.1f} cm on the {len(never)} it never solves "
            f"({min(solved):.0f}-{max(solved):.0f} against {min(never):.0f}-{max(never):.0f} cm; p = {p:#.2g})")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--instances", type=int_or_range, nargs="+", default=[range(30, 40)],
                        help="push instances (or ranges A-B, inclusive)")
    shown = parser.add_mutually_exclusive_group()
    shown.add_argument("--moves", action="store_true", help="print the nearer / farther table instead of the rows")
    shown.add_argument("--reach", action="store_true", help="print the reach check instead of the rows")
    parser.add_argument("--results-dir", default="results", help="where the MODELS' record files are")
    parser.add_argument("--tasks-dir", default=DEFAULT_TASKS_DIR)
    args = parser.parse_args()
    wanted = list(expand_ranges(args.instances))
    all_instances = load_task_file(task_file(TASK, args.tasks_dir))
    unknown = [i for i in wanted if not 0 <= i < len(all_instances)]
    if unknown:
        parser.error(f"argument --instances: {unknown[0]} is not a push instance "
                     f"(the task file holds 0-{len(all_instances) - 1})")
    env = sim_envs.make(TASK)
    env.reset(seed=0)
    records = model_records(args.results_dir)
    instances = [all_instances[i] for i in wanted]
    if args.moves:
        print(moves_table(instances, env, records))
    elif args.reach:
        print(reach_sentence(instances, env, records))
    else:
        print("\n".join(instance_rows(instances, env, records)))
    env.close()


if __name__ == "__main__":
    main()
