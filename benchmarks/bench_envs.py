"""Speed of every registered env on one core: step + 64×64 frame, its physics/render split, state round trip.

The simulator is the oracle planner's model (200 sequences × 10 rendered steps per planning call), so these numbers
are the benchmark's speed. Targets: ≥ 100 steps+frames/s per core, get_state/set_state round trip < 1 ms.

    .venv/bin/python benchmarks/bench_envs.py [--envs ID ...] [--steps 100]
"""
from __future__ import annotations

import argparse
import time

import sim_envs
import numpy as np


def measure(env_id: str, steps: int) -> dict[str, float]:
    env = sim_envs.make(env_id).unwrapped
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(steps, *env.action_space.shape)).astype(np.float32)
    started = time.perf_counter()
    for t, action in enumerate(actions):
        if t % 15 == 0:
            env.reset(seed=t)
        env.step(action)
    total = time.perf_counter() - started
    env.reset(seed=0)
    started = time.perf_counter()
    for action in actions:
        env._apply_action(env._validate_action(action))
    physics = (time.perf_counter() - started) / steps
    started = time.perf_counter()
    for _ in range(steps):
        env._render_frame()
    render = (time.perf_counter() - started) / steps
    state = env.get_state()
    started = time.perf_counter()
    for _ in range(200):
        env.set_state(state)
        env.get_state()
    round_trip = (time.perf_counter() - started) / 200
    started = time.perf_counter()
    env.reset(seed=1)
    reset = time.perf_counter() - started
    env.close()
    return {"physics_ms": physics * 1e3, "render_ms": render * 1e3, "step_frame_ms": (physics + render) * 1e3,
            "steps_per_s": 1.0 / (physics + render), "with_resets_steps_per_s": steps / total,
            "round_trip_ms": round_trip * 1e3, "reset_ms": reset * 1e3}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--envs", nargs="+", default=list(sim_envs.ENV_IDS), help="env ids (default: all)")
    parser.add_argument("--steps", type=int, default=100, help="steps timed per env")
    args = parser.parse_args()
    header = f"{'env':38s} {'physics ms':>10s} {'render ms':>9s} {'step+frame/s':>12s} {'w/ resets/s':>11s} " \
             f"{'state rt ms':>11s} {'reset ms':>8s}"
    rows = []
    for env_id in args.envs:
        r = measure(env_id, args.steps)
        rows.append(f"{env_id:38s} {r['physics_ms']:10.2f} {r['render_ms']:9.2f} {r['steps_per_s']:12.0f} "
                    f"{r['with_resets_steps_per_s']:11.0f} {r['round_trip_ms']:11.3f} {r['reset_ms']:8.1f}")
        print(rows[-1], flush=True)
    print("\n" + header + "\n" + "\n".join(rows))


if __name__ == "__main__":
    main()
