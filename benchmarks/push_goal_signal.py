"""How much of a push goal's pixel error is the objects', and how much the arm's? For each instance, the pixel SSE
between its start and goal frames rendered without the robot (objects on the table), and without the objects (the
robot over the table); the objects' share is what the protocol's pixel cost can learn about the push before the hand reaches the goal pose. Set beside
each instance's oracle success from a records file (instances with every seed run). Writes OUT.json and OUT.md.

    .venv/bin/python benchmarks/push_goal_signal.py [--records results/push_v2_taskset5/oracle.jsonl]
        [--tasks tasks/RobosuitePush-v2.hdf5] [--instances 25] [--out results/push_v2/goal_signal]
"""
from __future__ import annotations

import argparse
import collections
import json
import os

import numpy as np

import sim_envs  # noqa: F401  (fixes the GL backend before mujoco loads)
from data_gen.task_sets import env_options, load_task_file
from sim_envs.files import write_text_atomically
from sim_envs.robosuite_scene import HIDDEN_GROUP, RENDER_GROUP
from vp2_eval.results import cpu_model, read_records
from vp2_eval.suites import task_file

ENV_ID = "vp2/RobosuitePush-v2"


def frames_of(env, state: np.ndarray, shown: np.ndarray) -> np.ndarray:
    """The frame of ``state`` with only the drawn geoms in ``shown`` (a mask over the model's geoms)."""
    model = env.model
    drawn = model.geom_group == RENDER_GROUP
    saved = model.geom_group.copy()
    model.geom_group[drawn & ~shown] = HIDDEN_GROUP
    try:
        env.set_state(state)
        return env.render().astype(np.float64) / 255.0
    finally:
        model.geom_group[:] = saved


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--records", default="results/push_v2_taskset5/oracle.jsonl")
    parser.add_argument("--tasks", default=task_file(ENV_ID))
    parser.add_argument("--instances", type=int, default=25, help="the first N instances")
    parser.add_argument("--out", default="results/push_v2/goal_signal")
    args = parser.parse_args()
    for name in ("records", "tasks"):
        if not os.path.isfile(getattr(args, name)):
            parser.error(f"--{name}: no such file {getattr(args, name)}")
    instances = load_task_file(args.tasks)[:args.instances]
    outcomes = collections.defaultdict(list)
    for record in read_records(args.records):
        outcomes[int(record["instance"])].append(bool(record["success"]))
    seeds = max((len(v) for v in outcomes.values()), default=0)
    env = sim_envs.make(ENV_ID, **env_options(ENV_ID, instances[0].task_set_version)).unwrapped
    env.reset(seed=0)
    model = env.model
    robot = np.array([model.body(model.geom_bodyid[g]).name.startswith(("robot0_", "gripper0_", "fixed_mount0_"))
                      for g in range(model.ngeom)])
    objects = np.isin(np.arange(model.ngeom), env.scene.object_visual_geoms)
    rows = []
    for instance in instances:
        env.reset(seed=instance.seed)
        object_sse = float(((frames_of(env, instance.initial_state, ~robot)
                             - frames_of(env, instance.goal_state, ~robot)) ** 2).sum())
        robot_sse = float(((frames_of(env, instance.initial_state, ~objects)
                            - frames_of(env, instance.goal_state, ~objects)) ** 2).sum())
        solved = outcomes.get(instance.index, [])
        rows.append({"instance": instance.index, "object_sse": round(object_sse, 2), "robot_sse": round(robot_sse, 2),
                     "object_share": round(object_sse / max(object_sse + robot_sse, 1e-9), 3),
                     "solved": sum(solved), "episodes": len(solved)})
    env.close()
    full = [r for r in rows if r["episodes"] == seeds and seeds]
    hard = [r for r in full if r["solved"] <= seeds // 4]
    easy = [r for r in full if r["solved"] > seeds // 4]
    summary = {group: {"instances": len(members),
                       "median_object_share": round(float(np.median([r["object_share"] for r in members])), 3)
                       if members else None,
                       "median_object_sse": round(float(np.median([r["object_sse"] for r in members])), 2)
                       if members else None,
                       "median_robot_sse": round(float(np.median([r["robot_sse"] for r in members])), 2)
                       if members else None,
                       "solved": sum(r["solved"] for r in members), "episodes": sum(r["episodes"] for r in members)}
               for group, members in (("hard", hard), ("rest", easy))}
    command = (f"benchmarks/push_goal_signal.py --records {args.records} --tasks {args.tasks} "
               f"--instances {args.instances}")
    result = {"command": command, "cpu": cpu_model(), "seeds": seeds, "summary": summary, "rows": rows}
    lines = [f"# How much of each push goal's pixel error is the objects' ({ENV_ID}, first {len(rows)} instances)", "",
             f"`{command}`", "",
             f"Instances whose every seed ran ({seeds} each): **hard** = solved in at most {seeds // 4} of them.", "",
             "| group | instances | solved / episodes | median object share | median object SSE | median robot SSE |",
             "|---|---|---|---|---|---|"]
    lines += [f"| {group} | {s['instances']} | {s['solved']} / {s['episodes']} | {s['median_object_share']} | "
              f"{s['median_object_sse']} | {s['median_robot_sse']} |" for group, s in summary.items()]
    lines += ["", "| instance | object SSE | robot SSE | object share | solved |", "|---|---|---|---|---|"]
    lines += [f"| {r['instance']} | {r['object_sse']} | {r['robot_sse']} | {r['object_share']} | "
              f"{r['solved']} / {r['episodes']} |" for r in rows]
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    write_text_atomically(args.out + ".json", json.dumps(result, indent=1) + "\n")
    write_text_atomically(args.out + ".md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
