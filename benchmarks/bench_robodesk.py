"""Our RoboDesk env against the ``robodesk`` package's own, on one task: speed, end-effector displacement per action,
and a side-by-side GIF of one scripted push of the slide (original | ours).

The original needs ``gym`` and ``dm_control``, which our venv does not have, so it runs in a subprocess under a
separate interpreter, for example::

    python3 -m venv /tmp/refvenv && /tmp/refvenv/bin/pip install numpy==1.26.4 mujoco==3.3.0 dm-control==1.0.28 \\
        gym==0.26.2 pillow robodesk==1.0.0 imageio
    .venv/bin/python benchmarks/bench_robodesk.py --reference-python /tmp/refvenv/bin/python

Both start from the original's reset state; the scripted actions are chosen closed-loop on the original and replayed
unchanged on ours.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field, fields

import sim_envs  # noqa: F401  (fixes the GL backend before mujoco loads)

import imageio.v2 as imageio
import mujoco
import numpy as np

from sim_envs.robodesk import RoboDeskEnv

# Constant actions whose end-effector displacement (one env step from reset) is compared.
PROBE_ACTIONS = ((1, 0, 0, 0, -1), (0, 1, 0, 0, -1), (0, 0, 1, 0, -1), (0, 0, -1, 0, -1), (0.3, 0, 0, 0, -1))

# Runs under the reference interpreter: the robodesk package's env, configured as VP² uses it.
REFERENCE_SCRIPT = r'''
import json, sys, time
import numpy as np
import PIL.Image
PIL.Image.ANTIALIAS = PIL.Image.LANCZOS  # removed in Pillow 10; the original's render still asks for it
from robodesk import robodesk

args = json.loads(sys.argv[1])
env = robodesk.RoboDesk(task=args["task"], action_repeat=50, image_size=64)
out = {}

rng = np.random.default_rng(0)
np.random.seed(0)
env.reset()
actions = rng.uniform(-1, 1, (args["timed_steps"], 5))
start = time.perf_counter()
for action in actions:
    env.step(action)
out["step_s"] = (time.perf_counter() - start) / len(actions)
start = time.perf_counter()
for _ in range(5):
    env.render(resize=True)
out["render_s"] = (time.perf_counter() - start) / 5

displacements = []
for action in args["probe_actions"]:
    np.random.seed(args["seed"])
    before = env.reset()["end_effector"].copy()
    displacements.append((env.step(np.array(action, float))[0]["end_effector"] - before).tolist())
out["displacements"] = displacements

np.random.seed(args["seed"])
obs = env.reset()
out["initial_qpos"] = env.physics.data.qpos.tolist()
frames, script_actions, slide = [obs["image"].tolist()], [], []
handle = env.physics.named.data.site_xpos["slide_handle"].copy()
waypoints = [(handle + (-0.1, -0.08, 0.12), 4), (handle + (-0.1, 0.0, 0.0), 4), (handle + (0.6, 0.0, 0.0), 8)]
for target, steps in waypoints:
    for _ in range(steps):
        delta = (target - obs["end_effector"]) / 0.082  # about the hand's travel per unit action
        action = np.concatenate([np.clip(delta, -1, 1), [0.0, -1.0]])
        obs = env.step(action)[0]
        script_actions.append(action.tolist())
        frames.append(obs["image"].tolist())
        slide.append(float(env.physics.named.data.qpos["slide_joint"][0]))
out.update(script_actions=script_actions, frames=frames, slide=slide)
json.dump(out, open(args["out"], "w"))
'''


@dataclass(frozen=True)
class BenchConfig:
    reference_python: str | None = field(default=None, metadata={
        "help": "interpreter with gym, dm_control and robodesk for the original env; omitted: ours only"})
    task: str = field(default="open_slide", metadata={"help": "RoboDesk task to time"})
    timed_steps: int = field(default=10, metadata={"help": "env steps timed in the original (ours: 20x as many)"})
    seed: int = field(default=0, metadata={"help": "numpy seed of the original's reset"})
    gif: str = field(default="out/robodesk_side_by_side.gif", metadata={"help": "side-by-side GIF (original | ours)"})


def run_reference(config: BenchConfig) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "reference.json")
        args = {"task": config.task, "timed_steps": config.timed_steps, "seed": config.seed,
                "probe_actions": PROBE_ACTIONS, "out": out}
        env = {**os.environ, "MUJOCO_GL": "egl"}
        env.pop("PYOPENGL_PLATFORM", None)
        subprocess.run([config.reference_python, "-c", REFERENCE_SCRIPT, json.dumps(args)], check=True, env=env,
                       cwd=tmp)
        with open(out) as f:
            return json.load(f)


def start_from_qpos(env: RoboDeskEnv, qpos) -> None:
    """Put our env in the original's reset state (same model layout), robot at rest, blocks' reset positions there."""
    env.reset(seed=0)
    env.data.qpos[:] = qpos
    env.data.qvel[:] = 0.0
    env.data.ctrl[:9] = env.data.qpos[:9]
    mujoco.mj_forward(env.model, env.data)
    state = env.get_state()
    state[-9:] = env.block_positions().ravel()
    env.set_state(state)


def time_ours(env: RoboDeskEnv, steps: int) -> dict:
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    for action in rng.uniform(-1, 1, (5, 5)):  # warm up: the first frames compile the rasteriser's shaders
        env.step(action)
    physics = render = 0.0
    start = time.perf_counter()
    for action in rng.uniform(-1, 1, (steps, 5)):
        env.step(action)
    step_s = (time.perf_counter() - start) / steps
    for action in rng.uniform(-1, 1, (steps, 5)):
        t0 = time.perf_counter()
        env._apply_action(action)
        t1 = time.perf_counter()
        env._render_frame()
        physics, render = physics + t1 - t0, render + time.perf_counter() - t1
    state = env.get_state()
    start = time.perf_counter()
    for _ in range(1000):
        env.set_state(env.get_state())
    round_trip_s = (time.perf_counter() - start) / 1000
    env.set_state(state)
    return {"step_s": step_s, "physics_s": physics / steps, "render_s": render / steps, "round_trip_s": round_trip_s}


def displacements_ours(env: RoboDeskEnv, qpos) -> list[np.ndarray]:
    moved = []
    for action in PROBE_ACTIONS:
        start_from_qpos(env, qpos)
        before = env.end_effector_position()
        env.step(np.array(action, float))
        moved.append(env.end_effector_position() - before)
    return moved


def replay_ours(env: RoboDeskEnv, qpos, actions) -> tuple[list[np.ndarray], list[float]]:
    start_from_qpos(env, qpos)
    frames, slide = [env.render()], []
    for action in actions:
        frames.append(env.step(np.array(action))[0]["image"])
        slide.append(float(env.data.qpos[env.scene.qpos_address("slide_joint")]))
    return frames, slide


def write_gif(path: str, left: list[np.ndarray], right: list[np.ndarray], scale: int = 3) -> None:
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    gap = np.full((64, 2, 3), 255, np.uint8)
    frames = [np.concatenate([a, gap, b], axis=1).repeat(scale, 0).repeat(scale, 1) for a, b in zip(left, right)]
    imageio.mimsave(path, frames, duration=0.4, loop=0)


def print_table(ours: dict, reference: dict | None) -> None:
    print("| env | steps/s | ms/step | physics ms | render ms |")
    print("|---|---|---|---|---|")
    if reference is not None:
        physics = reference["step_s"] - reference["render_s"]
        print(f"| robodesk 1.0.0 (dm_control IK, 500 × 2 ms) | {1 / reference['step_s']:.2f} | "
              f"{reference['step_s'] * 1e3:.0f} | {physics * 1e3:.0f} | {reference['render_s'] * 1e3:.1f} |")
    print(f"| ours (DLS IK, 40 × 25 ms) | {1 / ours['step_s']:.0f} | {ours['step_s'] * 1e3:.2f} | "
          f"{ours['physics_s'] * 1e3:.2f} | {ours['render_s'] * 1e3:.2f} |")
    if reference is not None:
        print(f"speed-up: {reference['step_s'] / ours['step_s']:.0f}x")
    print(f"get_state + set_state round trip: {ours['round_trip_s'] * 1e6:.0f} µs")


def main(config: BenchConfig) -> None:
    reference = run_reference(config) if config.reference_python else None
    env = RoboDeskEnv(config.task)
    ours = time_ours(env, 20 * config.timed_steps)
    print_table(ours, reference)
    if reference is None:
        env.close()
        return
    qpos = reference["initial_qpos"]
    print("\nend-effector displacement after one action from the same reset state (m):")
    print("| action | original | ours | |difference| |")
    print("|---|---|---|---|")
    for action, theirs, mine in zip(PROBE_ACTIONS, reference["displacements"], displacements_ours(env, qpos)):
        theirs = np.array(theirs)
        print(f"| {action[:3]} | {np.round(theirs, 4).tolist()} | {np.round(mine, 4).tolist()} | "
              f"{np.linalg.norm(theirs - mine):.4f} |")
    frames, slide = replay_ours(env, qpos, reference["script_actions"])
    theirs = [np.array(f, np.uint8) for f in reference["frames"]]
    write_gif(config.gif, theirs, frames)
    print(f"\nscripted slide push, slide_joint after each step:\n  original {np.round(reference['slide'], 3).tolist()}"
          f"\n  ours     {np.round(slide, 3).tolist()}\nside-by-side GIF (original | ours): {config.gif}")
    env.close()


def parse_args(argv=None) -> BenchConfig:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for f in fields(BenchConfig):
        parser.add_argument(f"--{f.name.replace('_', '-')}", type=type(f.default) if f.default is not None else str,
                            default=f.default, help=f.metadata["help"])
    return BenchConfig(**vars(parser.parse_args(argv)))


if __name__ == "__main__":
    main(parse_args(sys.argv[1:]))
