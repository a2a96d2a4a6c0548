"""``data-gen info`` and ``data-gen preview``: look at a dataset (or task set) without writing code."""
from __future__ import annotations

import os
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from data_gen import dataset


@dataclass
class InfoConfig:
    file: str = field(default="", metadata={"help": "dataset HDF5 file"})
    frame_sample: int = field(default=50, metadata={"help": "demos sampled for the frame statistics"})


@dataclass
class PreviewConfig:
    file: str = field(default="", metadata={"help": "dataset HDF5 file, or a task-set file"})
    demo: tuple[int, ...] = field(default=(0,), metadata={"help": "demo index; several make a grid GIF"})
    out: str = field(default="out/preview.gif", metadata={"help": "GIF (demos) or PNG (task sets) to write"})
    scale: int = field(default=3, metadata={"help": "upscale factor of the frames"})


def summarize(path: str, frame_sample: int = 50) -> dict:
    with dataset.open_dataset(path) as f:
        attributes = dataset.file_attributes(f)
        names = dataset.demo_names(f)
        steps = [int(f["data"][n].attrs["num_samples"]) for n in names]
        envs = Counter(str(f["data"][n].attrs["env_id"]) for n in names)
        policies = Counter(str(f["data"][n].attrs.get("policy", "")) for n in names)
        solved = [bool(f["data"][n].attrs["solved"]) for n in names]
        attempts = [int(f["data"][n].attrs["attempts"]) for n in names]
        sample = names[:: max(1, len(names) // max(1, frame_sample))][:frame_sample]
        frames = np.concatenate([f["data"][n]["obs"]["image"][()] for n in sample]) if sample else np.zeros((0, 1, 1, 3))
        action_arrays = [f["data"][n]["actions"][()] for n in names]
        action_dims = sorted({a.shape[1] for a in action_arrays})
        actions = np.concatenate(action_arrays) if len(action_dims) == 1 else np.zeros((0, 1))
        return {
            "file": path,
            "size_mb": os.path.getsize(path) / 2**20,
            "episodes": len(names),
            "steps": {"total": int(sum(steps)), "min": min(steps, default=0), "max": max(steps, default=0)},
            "envs": dict(envs),
            "policies": dict(policies),
            "mix": attributes.get("mix", {}).get("name", ""),
            "noise": attributes.get("noise"),
            "noise_beta": attributes.get("noise_beta"),
            "seed": attributes.get("seed"),
            "package_version": attributes.get("package_version"),
            "command_line": attributes.get("command_line"),
            "train": len(dataset.demo_names(f, "train")),
            "valid": len(dataset.demo_names(f, "valid")),
            "solved_pct": 100.0 * float(np.mean(solved)) if solved else 0.0,
            "attempts_per_kept_episode": float(np.mean(attempts)) if attempts else 0.0,
            "frame_mean_rgb": frames.reshape(-1, 3).mean(0).round(1).tolist() if len(frames) else [],
            "frame_std": float(frames.std()) if len(frames) else 0.0,
            "action_dims": action_dims,
            "action_mean": actions.mean(0).round(3).tolist() if len(actions) else "mixed action sizes",
            "action_std": actions.std(0).round(3).tolist() if len(actions) else "mixed action sizes",
        }


def summarize_task_file(path: str) -> dict:
    """A task-set file: its env, version and instances."""
    import h5py

    from data_gen import task_sets

    instances = task_sets.load_task_file(path)
    with h5py.File(path, "r") as f:
        attributes = {key: f.attrs[key] for key in ("task_set_version", "suite_seed", "package_version")}
    goals = np.stack([i.goal_image for i in instances])
    return {"file": path, "kind": "task set", "env_id": instances[0].env_id, **{k: str(v) for k, v in
                                                                                 attributes.items()},
            "instances": len(instances), "state_size": int(instances[0].initial_state.size),
            "goal_image_mean_rgb": goals.reshape(-1, 3).mean(0).round(1).tolist(),
            "size_mb": round(os.path.getsize(path) / 1e6, 3)}


def info(config: InfoConfig) -> dict:
    from data_gen import task_sets

    summary = (summarize_task_file(config.file) if task_sets.is_task_file(config.file)
               else summarize(config.file, config.frame_sample))
    width = max(len(key) for key in summary)
    for key, value in summary.items():
        print(f"{key:{width}s}  {value}")
    return summary


def _demo_frames(path: str, index: int) -> np.ndarray:
    with dataset.open_dataset(path) as f:
        names = dataset.demo_names(f)
        if not 0 <= index < len(names):
            raise ValueError(f"demo: {index} is out of range; {path} has demos 0..{len(names) - 1}")
        return f["data"][f"demo_{index}"]["obs"]["image"][()]


def preview(config: PreviewConfig) -> str:
    import imageio.v2 as imageio

    from sim_envs.files import write_atomically

    os.makedirs(os.path.dirname(os.path.abspath(config.out)), exist_ok=True)
    from data_gen import task_sets

    if task_sets.is_task_file(config.file):
        sheet = task_sets.preview_sheet(config.file)
        big = np.kron(sheet, np.ones((config.scale, config.scale, 1), np.uint8))
        write_atomically(config.out, lambda tmp: imageio.imwrite(tmp, big, format="png"))
        print(f"wrote {config.out} (initial | goal image per instance)")
        return config.out
    clips = [_demo_frames(config.file, i) for i in config.demo]
    length = max(len(c) for c in clips)
    clips = [np.concatenate([c, np.repeat(c[-1:], length - len(c), 0)]) for c in clips]  # hold the last frame
    columns = int(np.ceil(np.sqrt(len(clips))))
    rows = -(-len(clips) // columns)
    h, w = clips[0].shape[1:3]
    grid = np.full((length, rows * h, columns * w, 3), 255, np.uint8)
    for i, clip in enumerate(clips):
        r, c = divmod(i, columns)
        grid[:, r * h:(r + 1) * h, c * w:(c + 1) * w] = clip
    frames = [np.kron(g, np.ones((config.scale, config.scale, 1), np.uint8)) for g in grid]
    write_atomically(config.out, lambda tmp: imageio.mimsave(tmp, frames, format="gif", duration=0.2, loop=0))
    print(f"wrote {config.out} ({len(clips)} demo(s), {length} frames)")
    return config.out
