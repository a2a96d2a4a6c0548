"""vp2/MetaWorld-*-v0 against stock Meta-World, and Meta-World's scripted experts within the protocol's 15 steps.

Speed, per task: our step + 64×64 frame (median ms, steps/s), split into physics (``action_repeat`` Meta-World steps)
and render; stock Meta-World's ``step`` (one of its steps: physics, observation, reward) and its default render path
(gymnasium's MujocoRenderer, 64×64 'corner' camera, MSAA and shadows as the model sets them), and the two combined
into one of our steps (``action_repeat`` stock steps + one frame); get_state + set_state round trip; reset.
Experts: metaworld.policies' expert for the task, queried once per env step, over ``--seeds`` seeds; success =
Meta-World's criterion at any step within 15. "zero first" plays the protocol's zero first action, then 14 expert
actions.

    .venv/bin/python benchmarks/bench_metaworld.py [--seeds 20] [--repeats 6 8 10 12] [--film out/metaworld_expert.png]
"""
from __future__ import annotations

import argparse
import os
import time

import sim_envs  # noqa: F401  (GL backend first)
import imageio.v2 as imageio
import numpy as np
from metaworld.env_dict import ALL_V3_ENVIRONMENTS
from metaworld.policies import ENV_POLICY_MAP

from sim_envs.base import EPISODE_STEPS
from sim_envs.metaworld_tasks import TASKS, MetaWorldConfig, MetaWorldEnv


def median_ms(function, repeats: int) -> float:
    seconds = []
    for _ in range(repeats):
        started = time.perf_counter()
        function()
        seconds.append(time.perf_counter() - started)
    return float(np.median(seconds)) * 1e3


def time_ours(task: str, steps: int) -> dict[str, float]:
    env = MetaWorldEnv(task)
    env.reset(seed=0)
    actions = iter(np.random.default_rng(0).uniform(-1, 1, size=(3 * steps + 10, 4)))
    timings = {
        "step_ms": median_ms(lambda: env.step(next(actions)), steps),
        "physics_ms": median_ms(lambda: env._apply_action(next(actions)), steps),
        "render_ms": median_ms(env._render_frame, steps),
        "success_ms": median_ms(env.success, 50),
    }
    state = env.get_state()
    timings["round_trip_ms"] = median_ms(lambda: env.set_state(env.get_state()), 200)
    env.set_state(state)
    timings["reset_ms"] = median_ms(lambda: env.reset(seed=1), 10)
    env.close()
    return timings


def time_stock(task: str, steps: int, action_repeat: int) -> dict[str, float]:
    """Stock Meta-World, configured as its benchmark constructors do, rendering through its own default path."""
    env = ALL_V3_ENVIRONMENTS[task](render_mode="rgb_array", camera_name="corner", width=64, height=64)
    env._freeze_rand_vec, env.seeded_rand_vec, env._set_task_called = False, True, True
    env.np_random = np.random.default_rng(0)
    env.reset()
    env.render()  # makes the GL context
    actions = iter(np.random.default_rng(0).uniform(-1, 1, size=(steps, 4)).astype(np.float32))
    step_ms = median_ms(lambda: env.step(next(actions)), steps)
    render_ms = median_ms(env.render, min(steps, 30))  # ~0.1-0.2 s a frame
    env.close()
    return {"step_ms": step_ms, "render_ms": render_ms, "per_env_step_ms": action_repeat * step_ms + render_ms}


def expert_rollout(env: MetaWorldEnv, policy, seed: int, zero_first: bool) -> tuple[int | None, list[np.ndarray]]:
    """Steps until Meta-World's success (None if never within the episode), and the frames."""
    observation, _ = env.reset(seed=seed)
    frames, solved_at = [observation["image"]], None
    for step in range(EPISODE_STEPS):
        if zero_first and step == 0:
            action = np.zeros(4)
        else:
            action = np.clip(policy.get_action(env.metaworld_observation()), -1.0, 1.0)
        observation, *_ = env.step(action)
        frames.append(observation["image"])
        if solved_at is None and env.success():
            solved_at = step + 1
    return solved_at, frames


def expert_success(task: str, seeds: int, config: MetaWorldConfig) -> tuple[dict[str, float], list[np.ndarray]]:
    env, policy = MetaWorldEnv(task, config), ENV_POLICY_MAP[task]()
    result, film = {}, []
    for zero_first in (False, True):
        solved = []
        for seed in range(seeds):
            solved_at, frames = expert_rollout(env, policy, seed, zero_first)
            solved.append(solved_at)
            if seed == 0 and not zero_first:
                film = frames
        hits = [s for s in solved if s is not None]
        key = "zero_first" if zero_first else "plain"
        result[f"{key}_success_pct"] = 100.0 * len(hits) / seeds
        if not zero_first:
            result["median_steps_to_success"] = float(np.median(hits)) if hits else float("nan")
    env.close()
    return result, film


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", type=int, default=20, help="expert episodes per task (seeds 0..N-1)")
    parser.add_argument("--steps", type=int, default=200, help="timed steps per measurement")
    parser.add_argument("--repeats", type=int, nargs="*", default=[],
                        help="also sweep expert success over these action repeats (slow: ~10 s per repeat and task)")
    parser.add_argument("--film", default="out/metaworld_expert.png",
                        help="expert episode frames, seed 0, one row a task")
    args = parser.parse_args()
    config = MetaWorldConfig()

    print(f"speed (median over {args.steps} steps; action repeat {config.action_repeat}; "
          f"GL {sim_envs.GL_BACKEND.name})")
    print(f"{'task':25s} {'step+frame ms':>13s} {'steps/s':>8s} {'physics ms':>10s} {'render ms':>9s} "
          f"{'success ms':>10s} {'round trip ms':>13s} {'reset ms':>8s} | {'stock step ms':>13s} "
          f"{'stock frame ms':>14s} {'stock per step ms':>17s} {'stock steps/s':>13s}")
    for task in TASKS:
        ours, stock = time_ours(task, args.steps), time_stock(task, args.steps, config.action_repeat)
        print(f"{task:25s} {ours['step_ms']:13.2f} {1e3 / ours['step_ms']:8.1f} {ours['physics_ms']:10.2f} "
              f"{ours['render_ms']:9.2f} {ours['success_ms']:10.3f} {ours['round_trip_ms']:13.3f} "
              f"{ours['reset_ms']:8.1f} | {stock['step_ms']:13.3f} {stock['render_ms']:14.2f} "
              f"{stock['per_env_step_ms']:17.2f} {1e3 / stock['per_env_step_ms']:13.1f}")

    print(f"\nexpert success within {EPISODE_STEPS} steps, {args.seeds} seeds, action repeat {config.action_repeat}")
    print(f"{'task':25s} {'success_pct':>11s} {'zero first success_pct':>22s} {'median steps':>12s}")
    films = []
    for task in TASKS:
        result, film = expert_success(task, args.seeds, config)
        films.append(np.concatenate(film, axis=1))
        print(f"{task:25s} {result['plain_success_pct']:11.0f} {result['zero_first_success_pct']:22.0f} "
              f"{result['median_steps_to_success']:12.1f}")
    os.makedirs(os.path.dirname(os.path.abspath(args.film)), exist_ok=True)
    imageio.imwrite(args.film, np.concatenate(films, axis=0))
    print(f"expert frames (seed 0, one row a task): {args.film}")

    if args.repeats:
        print(f"\nexpert success_pct by action repeat (plain / zero first), {args.seeds} seeds")
        print(f"{'task':25s} " + " ".join(f"{f'repeat {k}':>13s}" for k in args.repeats))
        for task in TASKS:
            cells = []
            for repeat in args.repeats:
                result, _ = expert_success(task, args.seeds, MetaWorldConfig(action_repeat=repeat))
                cells.append(f"{result['plain_success_pct']:5.0f} / {result['zero_first_success_pct']:3.0f}")
            print(f"{task:25s} " + " ".join(f"{c:>13s}" for c in cells))


if __name__ == "__main__":
    main()
