"""Why the simulator oracle fails a v2 push episode: the pixel cost, the search, or the task itself.

For every oracle record (``vp2-eval run --model simulator``), three trajectories from the instance's start, each
played as an episode is (the reset's zero action and the first agent step's zero action, then 14 actions):
- executed: the record's own actions (a replay of the episode, checked against its success);
- script: the scripted pusher's remaining actions of the instance's trajectory (which lead to its goal when played
  right from the start), then zeros;
- still: zeros throughout.
Each gets the protocol's pixel cost summed over the episode's 16 frames against the goal image, its best score (the
largest object distance to the goal, m) and the hand's highest rise above its start. A failure is then one of:
- ``task``: the script, after the protocol's two zero actions, does not reach the goal either;
- ``cost``: the script reaches it, but the pixel cost ranks the executed failure at or below it;
- ``search``: the script reaches it and the cost prefers it, yet MPPI did not find such a plan.
Also counted: episodes whose hand rose > 5 cm above the script's highest (out of the frame). Writes JSON and markdown.

    .venv/bin/python benchmarks/push_oracle_failures.py [--records results/push_v2/oracle.jsonl]
        [--tasks tasks/RobosuitePush-v2.hdf5] [--out results/push_v2/oracle_failures]
"""
from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

import sim_envs
from data_gen.policies import NoiseConfig, make_policy
from data_gen.task_sets import PARTWAY_STARTS, env_options, load_task_file, scripted_run
from sim_envs.files import write_text_atomically
from sim_envs.robosuite_scene import PUSH_CENTER_MULTI
from vp2_eval.costs import pixel_sse
from vp2_eval.episode import EPISODE_STEPS
from vp2_eval.results import cpu_model, read_records
from vp2_eval.suites import task_file

ENV_ID = "vp2/RobosuitePush-v2"
LIFTED_M = 0.05  # a rise this far above the script's own highest counts as lifting the hand away


def script_actions(env, policy, instance) -> np.ndarray:
    """The pusher's actions after the instance's start index, from the same seeded run that made the instance."""
    start, steps = PARTWAY_STARTS[ENV_ID]
    actions = [action for _, action in scripted_run(env, policy, instance.seed, instance.index, steps)][1:]
    return np.array(actions[start:], np.float32)


def play(env, instance, actions: np.ndarray) -> tuple[float, float, bool, float]:
    """Episode-shaped play from the start: (pixel cost over the 16 frames, best score, solved at any frame, the
    hand's highest rise above its start in m)."""
    env.reset(seed=instance.seed)
    env.set_state(instance.initial_state)
    start_z, lift = env.hand_position()[2], 0.0
    frames, best = [], np.inf
    for action in actions:
        frames.append(env.step(np.asarray(action, np.float32))[0]["image"])
        best = min(best, env.score(instance.goal_state))
        lift = max(lift, env.hand_position()[2] - start_z)
    cost = float(pixel_sse(np.array(frames, np.float32)[None] / 255.0, instance.goal_image.astype(np.float32) / 255.0)[0])
    return cost, float(best), bool(best < 0.05), float(lift)


def episode_actions(continuation: np.ndarray) -> np.ndarray:
    """The reset's zero action, the first agent step's zero action, then up to 14 actions, zero-padded."""
    actions = np.zeros((EPISODE_STEPS + 1, 4), np.float32)
    planned = continuation[:EPISODE_STEPS - 1]
    actions[2:2 + len(planned)] = planned
    return actions


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--records", default="results/push_v2/oracle.jsonl")
    parser.add_argument("--tasks", default=task_file(ENV_ID), help="the task file the records were run on")
    parser.add_argument("--out", default="results/push_v2/oracle_failures", help="writes OUT.json and OUT.md")
    args = parser.parse_args()
    if not os.path.isfile(args.records):
        parser.error(f"--records: no such file {args.records}")
    records = [r for r in read_records(args.records) if r["task"] == ENV_ID]
    if not records:
        parser.error(f"--records: {args.records} holds no {ENV_ID} episode")
    if not os.path.isfile(args.tasks):
        parser.error(f"--tasks: no such file {args.tasks}")
    instances = load_task_file(args.tasks)
    for record in records:
        if record["instance"] >= len(instances) or instances[record["instance"]].fingerprint() != record["instance_hash"]:
            parser.error(f"--tasks: instance {record['instance']} of {args.tasks} is not the one the records ran "
                         f"(task-set version {record['task_set_version']}); pass that task file")
    env = sim_envs.make(ENV_ID, **env_options(ENV_ID, instances[0].task_set_version)).unwrapped  # its goals' look
    policy = make_policy("scripted", ENV_ID, NoiseConfig())
    rows, scripts = [], {}
    for record in records:
        instance = instances[record["instance"]]
        if instance.index not in scripts:
            scripts[instance.index] = script_actions(env, policy, instance)
        executed = np.array(record["actions"], np.float32)
        executed = np.concatenate([executed, np.zeros((EPISODE_STEPS + 1 - len(executed), 4), np.float32)])
        exec_cost, exec_best, exec_solved, exec_lift = play(env, instance, executed)
        script_cost, script_best, script_solved, script_lift = play(env, instance,
                                                                    episode_actions(scripts[instance.index]))
        still_cost, still_best, _, _ = play(env, instance, np.zeros((EPISODE_STEPS + 1, 4), np.float32))
        moved = np.linalg.norm(env.object_positions(instance.goal_state) - env.object_positions(instance.initial_state),
                               axis=1)
        cause = None
        if not record["success"]:
            cause = "task" if not script_solved else ("cost" if exec_cost <= script_cost else "search")
        rows.append({
            "instance": instance.index, "seed": record["seed"], "success": record["success"],
            "replay_agrees": exec_solved == record["success"] or (record["success"] and record["stopped_at_success"]),
            "executed_cost": exec_cost, "executed_best_m": exec_best,
            "script_cost": script_cost, "script_best_m": script_best, "script_solves": script_solved,
            "still_cost": still_cost, "still_best_m": still_best,
            "executed_lift_m": exec_lift, "script_lift_m": script_lift,
            "objects_moved_m": {obj.name: float(d) for obj, d in zip(PUSH_CENTER_MULTI, moved)},
            "cause": cause,
        })
    env.close()
    failures = [r for r in rows if not r["success"]]
    causes = {c: sum(r["cause"] == c for r in failures) for c in ("task", "cost", "search")}
    # the planner's way out of the pixel cost: the hand lifted out of the frame, far above where the script keeps it
    lifted = {outcome: sum(r["executed_lift_m"] > r["script_lift_m"] + LIFTED_M for r in rows if r["success"] == outcome)
              for outcome in (False, True)}
    result = {"command": f"benchmarks/push_oracle_failures.py --records {args.records} --tasks {args.tasks}", "cpu": cpu_model(),
              "date": time.strftime("%Y-%m-%d"), "episodes": len(rows), "failures": len(failures),
              "causes": causes, "lifted_beyond_script": {"failures": lifted[False], "successes": lifted[True],
                                                         "margin_m": LIFTED_M}, "rows": rows}
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    write_text_atomically(args.out + ".json", json.dumps(result, indent=1) + "\n")
    lines = [f"oracle failures on {ENV_ID}: {len(failures)} of {len(rows)} episodes; causes: "
             + ", ".join(f"{c} {n}" for c, n in causes.items()),
             f"hand lifted more than {100 * LIFTED_M:.0f} cm above the script's highest: {lifted[False]} of "
             f"{len(failures)} failures, {lifted[True]} of {len(rows) - len(failures)} successes", "",
             "| instance | seed | success | cause | executed cost / best m / lift cm | script cost / best m / lift cm "
             "| still cost / best m | objects moved ≥ 2 cm (m) |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        moved = ", ".join(f"{name} {d:.2f}" for name, d in r["objects_moved_m"].items() if d >= 0.02)
        lines.append(f"| {r['instance']} | {r['seed']} | {r['success']} | {r['cause'] or ''} | "
                     f"{r['executed_cost']:.0f} / {r['executed_best_m']:.3f} / {100 * r['executed_lift_m']:.1f} | "
                     f"{r['script_cost']:.0f} / {r['script_best_m']:.3f} / {100 * r['script_lift_m']:.1f} | "
                     f"{r['still_cost']:.0f} / {r['still_best_m']:.3f} | {moved} |")
    write_text_atomically(args.out + ".md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
