"""Is the pixel cost what keeps the simulator oracle from VP²'s 93.5 % on the v2 push? Replay oracle episodes with
the protocol's planner and seed, the ground-truth simulator as the model, and one change: the cost is the task's own
score (the largest object distance to its goal, in millimetres, summed over the 11 frames as the pixel SSE is) in
place of the pixel SSE against the goal image.

Where the state cost solves the episodes the pixel cost failed, the gap lies in the image (camera, rendering, textures:
what the pixels say about the objects); where it fails too, it lies in the task and its dynamics. A diagnostic, not
the protocol: the protocol's cost is the pixel SSE. Writes OUT.json and OUT.md.

    .venv/bin/python benchmarks/push_state_cost.py [--records results/push_v2/oracle.jsonl] [--which failed]
        [--limit 8] [--workers 2] [--out results/push_v2/state_cost]
"""
from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

import sim_envs  # noqa: F401  (fixes the GL backend before mujoco loads)
from data_gen.task_sets import env_options, load_task_file
from sim_envs.files import write_text_atomically
from vp2_eval.episode import run_episode
from vp2_eval.models import SimulatorModel
from vp2_eval.planners import mppi_plan
from vp2_eval.results import cpu_model, read_records
from vp2_eval.suites import protocol_mppi, task_file
from vp2_eval.task_model import episode_rng

ENV_ID = "vp2/RobosuitePush-v2"
MM_PER_M = 1000.0


class StateCostOracle:
    """The oracle, keeping each call's per-frame scores (S, N) for the cost."""

    def __init__(self, oracle: SimulatorModel, goal_state: np.ndarray):
        self.oracle, self.goal_state, self.scores = oracle, goal_state, None

    def predict(self, context_frames: np.ndarray, actions: np.ndarray) -> np.ndarray:
        frames, self.scores, _ = self.oracle.play(actions, self.goal_state)
        return frames.astype(np.float32) / 255.0

    def cost(self, predicted: np.ndarray, goal: np.ndarray) -> np.ndarray:
        return MM_PER_M * self.scores.sum(axis=1)


def replay_with_state_cost(record: dict, instances: list, workers: int) -> dict:
    instance = instances[int(record["instance"])]
    options = env_options(ENV_ID, instance.task_set_version)  # the env its goal images were rendered with
    env = sim_envs.make(ENV_ID, **options).unwrapped
    oracle = SimulatorModel(ENV_ID, workers=workers, env_kwargs=options)
    model = StateCostOracle(oracle, instance.goal_state)
    config = protocol_mppi(ENV_ID, env.action_space.shape[0])
    rng = episode_rng(ENV_ID, instance.index, int(record["seed"]))
    goal = instance.goal_image.astype(np.float32) / 255.0

    def plan(context, previous, past_action):
        return mppi_plan(model, context, goal, model.cost, config, rng, previous, past_action)

    start = time.perf_counter()
    try:
        result = run_episode(env, instance, plan, rng, oracle.sync, stop_at_success=True)
    finally:
        oracle.close()
        env.close()
    return {"instance": int(record["instance"]), "seed": int(record["seed"]),
            "pixel_cost_success": bool(record["success"]), "pixel_cost_best_score": float(record["best_score"]),
            "state_cost_success": bool(result.success), "state_cost_best_score": float(result.best_score),
            "steps_played": result.steps_played, "seconds": round(time.perf_counter() - start, 1)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--records", default="results/push_v2/oracle.jsonl")
    parser.add_argument("--which", default="failed", choices=("failed", "solved", "all"),
                        help="the oracle episodes to replay, by their pixel-cost outcome")
    parser.add_argument("--limit", type=int, default=0, help="replay only the first N chosen (0: all)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--out", default="results/push_v2/state_cost")
    args = parser.parse_args()
    if args.limit < 0 or args.workers < 1:
        parser.error("--limit must be >= 0 and --workers >= 1")
    records = [r for r in read_records(args.records) if r["task"] == ENV_ID]
    chosen = [r for r in records if args.which == "all" or r["success"] == (args.which == "solved")]
    chosen = chosen[:args.limit or None]
    instances = load_task_file(task_file(ENV_ID))
    done = {}
    if os.path.exists(args.out + ".json"):  # resumable: episodes already replayed are kept
        with open(args.out + ".json") as f:
            done = {(e["instance"], e["seed"]): e for e in json.load(f)["episodes"]}
    from tqdm import tqdm

    episodes = []
    for record in tqdm(chosen, desc="state-cost oracle", unit="episode"):
        key = (int(record["instance"]), int(record["seed"]))
        episodes.append(done.get(key) or replay_with_state_cost(record, instances, args.workers))
        write(args, episodes)
    write(args, episodes)


def write(args, episodes: list[dict]) -> None:
    solved = sum(e["state_cost_success"] for e in episodes)
    summary = {"episodes": len(episodes), "state_cost_solved": solved,
               "pixel_cost_solved": sum(e["pixel_cost_success"] for e in episodes)}
    record = {"command": f"benchmarks/push_state_cost.py --which {args.which} --limit {args.limit}",
              "records": args.records, "cpu": cpu_model(), "summary": summary, "episodes": episodes}
    write_text_atomically(args.out + ".json", json.dumps(record, indent=1) + "\n")
    lines = [f"# Oracle episodes replayed with the state cost ({args.which} under the pixel cost)", "",
             f"{solved} of {len(episodes)} solved with the task's score as the cost; "
             f"{summary['pixel_cost_solved']} of them were solved with the protocol's pixel cost.", "",
             "| instance | seed | pixel cost: solved / best score (m) | state cost: solved / best score (m) | steps |",
             "|---|---|---|---|---|"]
    for e in episodes:
        lines.append(f"| {e['instance']} | {e['seed']} | {e['pixel_cost_success']} / {e['pixel_cost_best_score']:.3f} "
                     f"| {e['state_cost_success']} / {e['state_cost_best_score']:.3f} | {e['steps_played']} |")
    write_text_atomically(args.out + ".md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
