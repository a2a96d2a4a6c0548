"""Parity of our RoboDesk envs with the ``robodesk`` package, at the package's own physics, IK and timestep.

The package runs under ``--reference-python`` (gym + dm_control; venv: benchmarks/bench_robodesk.py); there only,
its frames are blanked while states are compared, and its step + frame is timed with real frames. Per task,
15-action sequences (our script at noise 0.1 and 0.2, replayed on the package; uniform random) are played from the
package's reset copied into ours. Reported: end-effector, block and joint errors (median, p90 per step) and success
agreement after the last step under VP² scoring; and a floor, ours against ours from a start nudged by 1e-12 rad
(where ours equals the package bit for bit, how far the package parts from itself on round-off). Targets (issue "RoboDesk parity"): blocks ≤ 1 cm at p90 after 15
steps, agreement ≥ 95 %, ours ≥ 20× faster. Writes OUT.json and OUT.md; docs/decisions/robodesk-parity.md.

    .venv/bin/python benchmarks/parity_robodesk.py --reference-python /tmp/refvenv/bin/python [--sequences 4]
        [--tasks open_slide push_red ...] [--env-version v1] [--out results/parity_robodesk]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import tempfile
import time

import sim_envs  # noqa: F401  (fixes the GL backend before mujoco loads)

import mujoco
import numpy as np

from sim_envs.files import write_text_atomically
from sim_envs.robodesk import BLOCKS, TASKS
from vp2_eval.results import cpu_model

STEPS = 15
JOINTS = ("slide_joint", "drawer_joint", "red_light", "green_light", "blue_light")
NOISES = (0.1, 0.2)
TARGET_BLOCK_P90_M = 0.01
TARGET_AGREEMENT = 0.95
TARGET_SPEEDUP = 20.0
NUDGE_RAD = 1e-12  # the floor's start perturbation: round-off-sized
ENV_IDS = {task: f"vp2/RoboDesk-{''.join(w.capitalize() for w in task.split('_'))}" for task in TASKS}

# Runs under the reference interpreter. "reset": the package's reset qpos per seed; "play": the readouts after each
# action of each sequence, from that seed's reset.
REFERENCE_SCRIPT = r'''
import json, sys, time
import numpy as np
import PIL.Image
PIL.Image.ANTIALIAS = PIL.Image.LANCZOS  # removed in Pillow 10; the package's render still asks for it
from robodesk import robodesk

args = json.loads(open(sys.argv[1]).read())
env = robodesk.RoboDesk(task=args["task"], action_repeat=50, image_size=64)
out = {}
np.random.seed(12345)
env.reset()
rng = np.random.default_rng(0)
start = time.perf_counter()
for action in rng.uniform(-1, 1, (args["timed_steps"], 5)):
    env.step(action)  # with its real frame
out["step_frame_s"] = (time.perf_counter() - start) / args["timed_steps"]
blank = np.zeros((64, 64, 3), np.uint8)
env.render = lambda *a, **k: blank  # states only from here on

def readout():
    named = env.physics.named.data
    # VP²'s compute_score: reset_to(state) saves the state's own block positions as the originals, then scores
    env.original_pos = {b: named.xpos[b].copy() for b in ("ball", "upright_block", "flat_block")}
    return {"end_effector": named.site_xpos["end_effector"].tolist(),
            "blocks": [named.xpos[b].tolist() for b in args["blocks"]],
            "joints": [float(named.qpos[j][0]) for j in args["joints"]],
            "success": bool(env._get_task_reward(args["task"], "success"))}

if args["mode"] == "reset":
    out["qpos"] = []
    for seed in args["seeds"]:
        np.random.seed(seed)
        env.reset()
        out["qpos"].append(env.physics.data.qpos.tolist())
else:
    out["readouts"] = []
    for seed, actions in zip(args["seeds"], args["actions"]):
        np.random.seed(seed)
        env.reset()
        steps = []
        for action in actions:
            env.step(np.asarray(action, float))
            steps.append(readout())
        out["readouts"].append(steps)
json.dump(out, open(args["out"], "w"))
'''


def run_reference(python: str, args: dict) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        args = {**args, "out": os.path.join(tmp, "out.json"), "blocks": list(BLOCKS), "joints": list(JOINTS)}
        with open(os.path.join(tmp, "args.json"), "w") as f:
            json.dump(args, f)
        env = {**os.environ, "MUJOCO_GL": "egl"}
        env.pop("PYOPENGL_PLATFORM", None)
        subprocess.run([python, "-c", REFERENCE_SCRIPT, os.path.join(tmp, "args.json")], check=True, env=env, cwd=tmp)
        with open(args["out"]) as f:
            return json.load(f)


def start_from_qpos(env, qpos) -> None:
    """Our env in the package's reset state (same model layout): robot at rest, blocks' reset positions there."""
    env.reset(seed=0)
    desk = env.unwrapped
    # as the package's reset: fresh data (its solver warm start zero), the qpos, one forward; with any other warm
    # start the first steps differ at round-off, which the package's IK grows to centimetres (docs/decisions)
    mujoco.mj_resetData(desk.model, desk.data)
    desk.data.qpos[:] = qpos
    desk.data.qvel[:] = 0.0  # and ctrl 0, as the package leaves it
    mujoco.mj_forward(desk.model, desk.data)
    state = desk.get_state()
    state[-3 * len(BLOCKS):] = desk.block_positions().ravel()
    desk.set_state(state)


def readout(desk) -> dict:
    return {"end_effector": desk.end_effector_position().tolist(), "blocks": desk.block_positions().tolist(),
            "joints": [float(desk.data.qpos[desk.scene.qpos_address(j)]) for j in JOINTS],
            "success": bool(desk.success())}


def scripted_actions(env, env_id: str, qpos, noise: float, seed: int) -> np.ndarray:
    from data_gen.policies import NoiseConfig, make_policy

    policy = make_policy("scripted", env_id, NoiseConfig(std=noise))
    start_from_qpos(env, qpos)
    observation = env.unwrapped._observation()
    policy.reset(env, np.random.default_rng(seed), seed)
    actions = []
    for _ in range(STEPS):
        action = np.asarray(policy.act(env, observation), np.float32)
        observation = env.step(action)[0]
        actions.append(action)
    return np.array(actions)


def play_ours(env, qpos, actions) -> tuple[list[dict], float]:
    start_from_qpos(env, qpos)
    steps, start = [], time.perf_counter()
    for action in actions:
        env.step(np.asarray(action, np.float32))
        steps.append(readout(env.unwrapped))
    return steps, (time.perf_counter() - start) / len(actions)


def errors(ours: list[list[dict]], reference: list[list[dict]]) -> dict[str, np.ndarray]:
    """(sequences, steps) errors per readout: end effector, each block (m), each joint (its qpos units)."""
    out = {}
    pairs = [(o, r) for seq_o, seq_r in zip(ours, reference) for o, r in zip(seq_o, seq_r)]
    shape = (len(ours), STEPS)
    out["end_effector"] = np.array([np.linalg.norm(np.subtract(o["end_effector"], r["end_effector"]))
                                    for o, r in pairs]).reshape(shape)
    for i, block in enumerate(BLOCKS):
        out[block] = np.array([np.linalg.norm(np.subtract(o["blocks"][i], r["blocks"][i]))
                               for o, r in pairs]).reshape(shape)
    for i, joint in enumerate(JOINTS):
        out[joint] = np.array([abs(o["joints"][i] - r["joints"][i]) for o, r in pairs]).reshape(shape)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reference-python", required=True, help="interpreter with gym, dm_control and robodesk")
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), help=f"of {', '.join(TASKS)}")
    parser.add_argument("--sequences", type=int, default=4, help="per kind (scripted: per noise level)")
    parser.add_argument("--env-version", default="v1", help="which of our RoboDesk envs (vp2/RoboDesk-*-VERSION)")
    parser.add_argument("--env-kwargs", default="{}", help="JSON keyword arguments for our env, e.g. "
                        "'{\"package_physics_timestep\": 0.004}' for a v2 candidate on coarser steps")
    parser.add_argument("--out", default="results/parity_robodesk", help="writes OUT.json and OUT.md")
    args = parser.parse_args()
    unknown = [t for t in args.tasks if t not in TASKS]
    if unknown:
        parser.error(f"--tasks: unknown {', '.join(unknown)}; valid choices: {', '.join(TASKS)}")
    if args.sequences < 1:
        parser.error(f"--sequences must be >= 1, got {args.sequences}")
    if not os.path.isfile(args.reference_python):
        parser.error(f"--reference-python: no such interpreter {args.reference_python}")
    try:
        env_kwargs = json.loads(args.env_kwargs)
    except json.JSONDecodeError as error:
        parser.error(f"--env-kwargs: not JSON ({error})")
    if not isinstance(env_kwargs, dict):
        parser.error("--env-kwargs: give a JSON object of keyword arguments")
    env_ids = {t: f"{ENV_IDS[t]}-{args.env_version}" for t in args.tasks}
    missing = [e for e in env_ids.values() if e not in (*sim_envs.ENV_IDS, *sim_envs.CANDIDATE_ENV_IDS)]
    if missing:
        parser.error(f"--env-version: no env {', '.join(missing)}")
    os.makedirs(os.path.dirname(args.out) or ".", exist_ok=True)
    record = {"command": "benchmarks/parity_robodesk.py --sequences %d --env-version %s --env-kwargs '%s'" % (
              args.sequences, args.env_version, args.env_kwargs), "cpu": cpu_model(),
              "date": time.strftime("%Y-%m-%d"), "steps": STEPS, "tasks": {}}
    lines = []
    for task in args.tasks:
        env_id = env_ids[task]
        env = sim_envs.make(env_id, **env_kwargs)
        kinds = [f"scripted_{noise}" for noise in NOISES] + ["random"]
        seeds = {kind: [1000 * k + i for i in range(args.sequences)] for k, kind in enumerate(kinds)}
        every_seed = [s for kind in kinds for s in seeds[kind]]
        started = time.perf_counter()
        qpos = dict(zip(every_seed, run_reference(args.reference_python, {
            "mode": "reset", "task": task, "seeds": every_seed, "timed_steps": 1})["qpos"]))
        actions = {}
        for kind in kinds:
            for seed in seeds[kind]:
                if kind == "random":
                    actions[seed] = np.random.default_rng(seed).uniform(-1, 1, (STEPS, 5))
                else:
                    actions[seed] = scripted_actions(env, env_id, qpos[seed], float(kind.split("_")[1]), seed)
        reference = run_reference(args.reference_python, {
            "mode": "play", "task": task, "seeds": every_seed, "timed_steps": 3,
            "actions": [actions[s].tolist() for s in every_seed]})
        ours, step_s = zip(*(play_ours(env, qpos[s], actions[s]) for s in every_seed))
        # the floor: ours against ours from a start nudged by NUDGE_RAD in the first arm joint. Where ours equals the
        # package bit for bit, this is how far the package parts from itself on round-off-sized differences
        nudged = [play_ours(env, qpos[s] + np.eye(len(qpos[s]))[0] * NUDGE_RAD, actions[s])[0] for s in every_seed]
        floor = errors(nudged, list(ours))
        floor_agreement = float(np.mean([a[-1]["success"] == b[-1]["success"] for a, b in zip(nudged, ours)]))
        env.reset(seed=0)
        start = time.perf_counter()
        for action in np.random.default_rng(0).uniform(-1, 1, (10, 5)).astype(np.float32):
            env.step(action)  # step + frame: a step renders its observation
        ours_step_frame = (time.perf_counter() - start) / 10
        env.close()
        by_kind = {}
        for kind in kinds:
            index = [every_seed.index(s) for s in seeds[kind]]
            o, r = [ours[i] for i in index], [reference["readouts"][i] for i in index]
            e = errors(o, r)
            agree = float(np.mean([a[-1]["success"] == b[-1]["success"] for a, b in zip(o, r)]))
            by_kind[kind] = {
                "final_p90": {name: float(np.percentile(v[:, -1], 90)) for name, v in e.items()},
                "final_median": {name: float(np.median(v[:, -1])) for name, v in e.items()},
                "p90_per_step": {name: np.percentile(v, 90, axis=0).round(5).tolist() for name, v in e.items()},
                "success_agreement": agree,
                "success_ours": [a[-1]["success"] for a in o], "success_reference": [b[-1]["success"] for b in r]}
        every = [k for k in by_kind.values()]
        agreement = float(np.mean([a == b for k in every for a, b in zip(k["success_ours"], k["success_reference"])]))
        block_p90 = max(k["final_p90"][b] for k in every for b in BLOCKS)
        speedup = reference["step_frame_s"] / ours_step_frame
        record["tasks"][task] = {
            "env_id": env_id, "kinds": by_kind, "success_agreement": agreement, "block_p90_final_m": block_p90,
            "floor_block_p90_final_m": max(float(np.percentile(floor[b][:, -1], 90)) for b in BLOCKS),
            "floor_success_agreement": floor_agreement, "floor_nudge_rad": NUDGE_RAD,
            "reference_step_frame_s": reference["step_frame_s"], "ours_step_frame_s": ours_step_frame,
            "speedup": speedup, "ours_step_s": float(np.mean(step_s)), "seconds": time.perf_counter() - started,
            "targets_met": {"blocks": block_p90 <= TARGET_BLOCK_P90_M, "agreement": agreement >= TARGET_AGREEMENT,
                            "speed": speedup >= TARGET_SPEEDUP}}
        print(f"{task}: blocks p90 after {STEPS} steps {100 * block_p90:.2f} cm, success agreement "
              f"{100 * agreement:.0f} %, step+frame {1000 * reference['step_frame_s']:.0f} ms vs "
              f"{1000 * ours_step_frame:.1f} ms ({speedup:.0f}x)", flush=True)
    lines = [f"# RoboDesk parity: ours (`{args.env_version}`) against the robodesk package",
             "", f"`{record['command']}` on {record['cpu']}, {record['date']}; {args.sequences} sequences per kind "
             f"(scripted at noise {' and '.join(map(str, NOISES))}, random), {STEPS} steps each.", "",
             "| task | kind | end effector p90 (cm) | " + " | ".join(f"{b} p90 (cm)" for b in BLOCKS)
             + " | " + " | ".join(f"{j} p90" for j in JOINTS) + " | success agreement |",
             "|---|---|---|" + "---|" * (len(BLOCKS) + len(JOINTS)) + "---|"]
    for task, result in record["tasks"].items():
        for kind, k in result["kinds"].items():
            p = k["final_p90"]
            lines.append(f"| {task} | {kind} | {100 * p['end_effector']:.2f} | "
                         + " | ".join(f"{100 * p[b]:.2f}" for b in BLOCKS) + " | "
                         + " | ".join(f"{p[j]:.4f}" for j in JOINTS) + f" | {100 * k['success_agreement']:.0f} % |")
    lines += ["", "| task | blocks p90 after 15 steps (cm) | success agreement | floor: blocks p90 (cm) / agreement "
              f"(ours from a start nudged {NUDGE_RAD:g} rad) | step + frame: package / ours (ms) "
              "| speed-up | targets met (blocks ≤ 1 cm, agreement ≥ 95 %, ≥ 20×) |", "|---|---|---|---|---|---|---|"]
    for task, r in record["tasks"].items():
        met = ", ".join(name for name, ok in r["targets_met"].items() if ok) or "none"
        lines.append(f"| {task} | {100 * r['block_p90_final_m']:.2f} | {100 * r['success_agreement']:.0f} % | "
                     f"{100 * r['floor_block_p90_final_m']:.2f} / {100 * r['floor_success_agreement']:.0f} % | "
                     f"{1000 * r['reference_step_frame_s']:.0f} / {1000 * r['ours_step_frame_s']:.1f} | "
                     f"{r['speedup']:.0f}× | {met} |")

    write_text_atomically(args.out + ".json", json.dumps(record, indent=1) + "\n")
    write_text_atomically(args.out + ".md", "\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
