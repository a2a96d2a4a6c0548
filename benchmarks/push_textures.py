"""Do the shipped 256×256 copies of the fork's object textures render as the fork's own images do? Renders the push
task set's goal states with both (the originals from s-tian/robosuite, branch perceptual_metrics,
robosuite/models/assets/textures/) and reports the 64×64 frames' PSNR and largest pixel difference. Writes OUT.json
and OUT.md.

    git -C <s-tian/robosuite clone> archive perceptual_metrics robosuite/models/assets/textures | tar -x -C /tmp/fork
    .venv/bin/python benchmarks/push_textures.py --original-dir /tmp/fork/robosuite/models/assets/textures
        [--instances 25] [--out results/push_textures]
"""
from __future__ import annotations

import argparse
import json
import os

import numpy as np

import sim_envs  # noqa: F401  (fixes the GL backend before mujoco loads)
from data_gen.task_sets import load_task_file
from sim_envs import robosuite_scene
from sim_envs.files import write_text_atomically
from sim_envs.robosuite_scene import VP2_TEXTURES
from vp2_eval.results import cpu_model
from vp2_eval.suites import task_file

ENV_ID = "vp2/RobosuitePush-v2"


def render_goals(instances: list, texture_dir: str) -> np.ndarray:
    shipped = robosuite_scene.VP2_TEXTURE_DIR
    robosuite_scene.VP2_TEXTURE_DIR = texture_dir  # read when the scene is built
    try:
        env = sim_envs.make(ENV_ID).unwrapped
    finally:
        robosuite_scene.VP2_TEXTURE_DIR = shipped
    env.reset(seed=0)
    frames = []
    for instance in instances:
        env.set_state(instance.goal_state)
        frames.append(env.render())
    env.close()
    return np.stack(frames)


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    mse = np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2)
    return float("inf") if mse == 0 else float(10 * np.log10(255.0 ** 2 / mse))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--original-dir", required=True, help="the fork's texture folder (the 13 full-size images)")
    parser.add_argument("--instances", type=int, default=25, help="the first N instances' goal states")
    parser.add_argument("--tasks-dir", default="tasks")
    parser.add_argument("--out", default="results/push_textures")
    args = parser.parse_args()
    missing = [n for n in VP2_TEXTURES if not os.path.exists(os.path.join(args.original_dir, f"{n}.png"))]
    if missing:
        raise SystemExit(f"original-dir: {args.original_dir} lacks {', '.join(f'{n}.png' for n in missing)}")
    instances = load_task_file(task_file(ENV_ID, args.tasks_dir))[:args.instances]
    shipped = render_goals(instances, robosuite_scene.VP2_TEXTURE_DIR)
    original = render_goals(instances, args.original_dir)
    per_frame = [psnr(a, b) for a, b in zip(shipped, original)]
    finite = [v for v in per_frame if np.isfinite(v)]
    record = {
        "command": f"benchmarks/push_textures.py --original-dir <fork textures> --instances {args.instances}",
        "cpu": cpu_model(), "frames": len(per_frame),
        "psnr_db_min": round(min(finite), 2) if finite else None,
        "psnr_db_median": round(float(np.median(finite)), 2) if finite else None,
        "identical_frames": len(per_frame) - len(finite),
        "max_abs_pixel_difference": int(np.abs(shipped.astype(int) - original.astype(int)).max()),
    }
    lines = [f"# The shipped 256×256 object textures against the fork's originals ({ENV_ID} goal frames, 64×64)", "",
             f"`{record['command']}` on {record['cpu']}", "",
             "| frames | identical | PSNR min (dB) | PSNR median (dB) | largest pixel difference (of 255) |",
             "|---|---|---|---|---|",
             f"| {record['frames']} | {record['identical_frames']} | {record['psnr_db_min']} | "
             f"{record['psnr_db_median']} | {record['max_abs_pixel_difference']} |", ""]
    os.makedirs(os.path.dirname(os.path.abspath(args.out)), exist_ok=True)
    write_text_atomically(args.out + ".json", json.dumps(record, indent=1) + "\n")
    write_text_atomically(args.out + ".md", "\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
