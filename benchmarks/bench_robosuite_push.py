"""vp2/RobosuitePush-v1 against stock robosuite configured as the original benchmark, side by side.

Stock: robosuite 1.5 Lift scene, Panda, OSC_POSITION (±0.05 m per action), 1 Hz control = 500 physics steps of 2 ms
per action, hard_reset=False, a 64×64 agentview frame at robosuite's default render quality each step.
Ours: the same robot, displacement per action and frame size. Both play the same scripted push (approach behind the
cube, lower, push it 15 cm forward); the frames go to one side-by-side GIF.

    .venv/bin/python benchmarks/bench_robosuite_push.py [--out out/robosuite_side_by_side.gif]
"""
from __future__ import annotations

import argparse
import os
import time

import sim_envs  # noqa: F401  (GL backend first)
import imageio.v2 as imageio
import numpy as np

PUSH_STEPS = 14


def scripted_push_action(hand: np.ndarray, cube: np.ndarray, t: int) -> np.ndarray:
    """Hover behind the cube, lower to it, then push along +x; proportional, clipped to the action box."""
    if t < 4:
        target = cube + np.array([-0.12, 0.0, 0.12])
    elif t < 6:
        target = cube + np.array([-0.12, 0.0, 0.0])
    else:
        target = cube + np.array([0.15, 0.0, 0.0])
    return np.r_[np.clip((target - hand) / 0.05, -1.0, 1.0), 1.0]  # gripper closed


def run_stock(steps: int):
    import robosuite as suite
    from robosuite.controllers import load_part_controller_config
    from robosuite.controllers.composite.composite_controller_factory import refactor_composite_controller_config

    arm = load_part_controller_config(default_controller="OSC_POSITION")
    env = suite.make(
        "Lift", robots="Panda", controller_configs=refactor_composite_controller_config(arm, "Panda", ["right"]),
        control_freq=1, has_renderer=False, has_offscreen_renderer=True, use_camera_obs=True,
        camera_names="agentview", camera_heights=64, camera_widths=64, hard_reset=False, horizon=10_000,
        reward_shaping=False, ignore_done=True,
    )
    obs = env.reset()
    cube_start = obs["cube_pos"].copy()
    frames, step_seconds = [obs["agentview_image"][::-1]], []
    for t in range(steps):
        action = scripted_push_action(obs["robot0_eef_pos"], cube_start, t)
        started = time.perf_counter()
        obs, *_ = env.step(action)
        step_seconds.append(time.perf_counter() - started)
        frames.append(obs["agentview_image"][::-1])  # robosuite frames are upside down
    physics_seconds = []
    env.modify_observable(observable_name="agentview_image", attribute="enabled", modifier=False)
    for _ in range(3):
        started = time.perf_counter()
        env.step(np.zeros(4))
        physics_seconds.append(time.perf_counter() - started)
    moved = np.linalg.norm(obs["cube_pos"] - cube_start)
    env.close()
    return frames, float(np.median(step_seconds)), float(np.median(physics_seconds)), moved


def run_ours(steps: int):
    env = sim_envs.make("vp2/RobosuitePush-v1").unwrapped
    obs, _ = env.reset(seed=0)
    cube_start = env.object_positions()[0].copy()
    frames, step_seconds = [obs["image"]], []
    for t in range(steps):
        action = scripted_push_action(obs["state"][:3], cube_start, t).astype(np.float32)
        started = time.perf_counter()
        obs, *_ = env.step(action)
        step_seconds.append(time.perf_counter() - started)
        frames.append(obs["image"])
    physics_seconds = []
    for _ in range(20):
        started = time.perf_counter()
        env._apply_action(np.zeros(4))
        physics_seconds.append(time.perf_counter() - started)
    moved = np.linalg.norm(env.object_positions()[0] - cube_start)
    state = env.get_state()
    started = time.perf_counter()
    for _ in range(200):
        env.set_state(state)
        env.get_state()
    round_trip = (time.perf_counter() - started) / 200
    env.close()
    return frames, float(np.median(step_seconds)), float(np.median(physics_seconds)), moved, round_trip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="out/robosuite_side_by_side.gif", help="side-by-side GIF (stock | ours)")
    parser.add_argument("--steps", type=int, default=PUSH_STEPS, help="actions in the scripted push")
    args = parser.parse_args()
    stock_frames, stock_step, stock_physics, stock_moved = run_stock(args.steps)
    our_frames, our_step, our_physics, our_moved, round_trip = run_ours(args.steps)
    print(f"\n{'env':34s} {'step+frame ms':>14s} {'physics ms':>11s} {'frame ms':>9s} {'steps/s':>8s} {'cube moved m':>13s}")
    for name, step, physics, moved in (("stock robosuite (1 Hz OSC, 500x2ms)", stock_step, stock_physics, stock_moved),
                                       ("vp2/RobosuitePush-v1", our_step, our_physics, our_moved)):
        print(f"{name:34s} {step * 1e3:14.1f} {physics * 1e3:11.1f} {(step - physics) * 1e3:9.1f} {1 / step:8.1f} "
              f"{moved:13.3f}")
    print(f"speed-up: {stock_step / our_step:.1f}x   (target >= 10x);  get_state+set_state round trip: "
          f"{round_trip * 1e3:.3f} ms (target < 1 ms)")
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    scale = np.ones((3, 3, 1), np.uint8)
    side_by_side = [np.kron(np.concatenate([a, b], axis=1), scale) for a, b in zip(stock_frames, our_frames)]
    imageio.mimsave(args.out, side_by_side, duration=0.4, loop=0)
    print(f"side-by-side GIF (stock | ours): {args.out}")


if __name__ == "__main__":
    main()
