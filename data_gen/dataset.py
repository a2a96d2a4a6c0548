"""Dataset files in the robomimic-style HDF5 layout the original benchmark uses, written so nothing is ever lost.

    data/demo_N/actions        (T, A) float32     the action taken after frame t
    data/demo_N/states         (T+1, S) float64   env.get_state() before the first action and after each one
    data/demo_N/obs/image      (T+1, 64, 64, 3) uint8, chunked per frame, gzip-compressed
    data/demo_N/obs/state      (T+1, D) float64   the observation's low-dimensional state
    mask/train, mask/valid     demo names
    file attributes            format version, env ids, policy, noise, seed, package version, command line (JSON)

A collection writes one shard file per finished episode into ``<out>.parts/`` (temporary file, then rename), and only
then merges the shards into ``<out>`` (again through a temporary file). A run killed at any moment leaves finished
shards and no half-written file; the same command with ``--resume`` collects only the missing episodes.
"""
from __future__ import annotations

import io
import json
import os
import tempfile
from dataclasses import dataclass

import h5py
import numpy as np

from sim_envs.files import is_disk_full, human_bytes, replace_with_default_mode

FORMAT = "adaworld-robot/trajectories"
FORMAT_VERSION = 1
VALID_FRACTION = 0.1


class DatasetError(ValueError):
    """A file that is not (or no longer) a dataset this package can read or extend."""


class DiskFullError(RuntimeError):
    """The disk filled while a file was written: one line naming the file and how much of it was written; the file's
    temporary is removed, and every finished shard is kept."""


def _disk_full(path: str, tmp: str, total: int | None, advice: str) -> DiskFullError:
    written = os.path.getsize(tmp) if os.path.exists(tmp) else 0
    of = f" of {human_bytes(total)}" if total else ""
    return DiskFullError(f"{path}: the disk is full ({human_bytes(written)}{of} written); {advice}")


@dataclass
class Episode:
    env_id: str
    index: int  # position in the collection, 0-based
    seed: int  # the reset seed
    actions: np.ndarray  # (T, A)
    states: np.ndarray  # (T+1, S)
    images: np.ndarray  # (T+1, H, W, 3) uint8
    observation_states: np.ndarray  # (T+1, D)
    attempts: int = 1  # episodes tried for this slot before one passed the policy's acceptance test
    solved: bool = False  # the env reported success at some step
    policy: str = ""


def _write_episode_group(group: h5py.Group, episode: Episode) -> None:
    group.create_dataset("actions", data=episode.actions.astype(np.float32))
    group.create_dataset("states", data=episode.states.astype(np.float64))
    obs = group.create_group("obs")
    frames = episode.images.shape[0]
    obs.create_dataset("image", data=episode.images, chunks=(1, *episode.images.shape[1:]), compression="gzip",
                       compression_opts=4, shuffle=True)
    obs.create_dataset("state", data=episode.observation_states.astype(np.float64))
    group.attrs.update({"env_id": episode.env_id, "index": episode.index, "seed": episode.seed,
                        "num_samples": frames - 1, "attempts": episode.attempts, "solved": episode.solved,
                        "policy": episode.policy})


def _atomic_h5(path: str):
    """A temporary HDF5 file beside ``path``, named after it (``.tmp-<name>-…``); ``replace_with_default_mode``
    renames it into place."""
    directory, name = os.path.split(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".tmp-{name}-", suffix=".hdf5")
    os.close(fd)
    return tmp


def write_shard(parts_dir: str, episode: Episode) -> str:
    """The episode's shard, built in memory and then written as plain bytes: a full disk fails a Python write, never
    an HDF5 handle mid-write."""
    path = shard_path(parts_dir, episode.index)
    buffer = io.BytesIO()
    with h5py.File(buffer, "w") as f:
        _write_episode_group(f.create_group("episode"), episode)
    data = buffer.getbuffer()
    tmp = _atomic_h5(path)
    try:
        with open(tmp, "wb") as f:
            f.write(data)
        replace_with_default_mode(tmp, path)
    except BaseException as error:
        full = _disk_full(path, tmp, len(data), f"the finished shards are kept in {parts_dir}; free some space and "
                          "rerun the same command with --resume") if is_disk_full(error) else None
        if os.path.exists(tmp):
            os.unlink(tmp)
        if full is not None:
            raise full from None
        raise
    return path


def shard_path(parts_dir: str, index: int) -> str:
    return os.path.join(parts_dir, f"episode_{index:07d}.hdf5")


def read_shard(parts_dir: str, index: int) -> dict[str, np.ndarray]:
    """One finished shard's actions, states and frames."""
    with h5py.File(shard_path(parts_dir, index), "r") as f:
        group = f["episode"]
        return {"actions": group["actions"][()], "states": group["states"][()], "images": group["obs/image"][()]}


def finished_indices(parts_dir: str) -> set[int]:
    """Episodes whose shard is complete (a shard exists only once renamed into place)."""
    if not os.path.isdir(parts_dir):
        return set()
    done = set()
    for name in os.listdir(parts_dir):
        if name.startswith("episode_") and name.endswith(".hdf5"):
            done.add(int(name[len("episode_"):-len(".hdf5")]))
    return done


def remove_stale_temporaries(parts_dir: str | None, out_path: str | None = None) -> None:
    """The temporary files a killed run left: every ``.tmp-*`` in ``parts_dir``, and beside ``out_path`` the ones
    named after it (a merge killed before its rename)."""
    for name in os.listdir(parts_dir) if parts_dir else ():
        if name.startswith(".tmp-"):
            os.unlink(os.path.join(parts_dir, name))
    if out_path:
        directory, base = os.path.split(os.path.abspath(out_path))
        for name in os.listdir(directory):
            if name.startswith(f".tmp-{base}-"):
                os.unlink(os.path.join(directory, name))


def validation_demos(count: int) -> np.ndarray:
    """Every tenth episode is held out: deterministic, and spread over envs and policies of a mixed run."""
    return np.arange(count) % round(1 / VALID_FRACTION) == round(1 / VALID_FRACTION) - 1


def merge_room(parts_dir: str, count: int) -> int:
    """Bytes the merge needs free beside the output: the shards' size again, and a margin for the index."""
    return sum(os.path.getsize(shard_path(parts_dir, i)) for i in range(count)) + 2**20


def merge_shards(parts_dir: str, out_path: str, count: int, attributes: dict) -> None:
    """Copy shards 0..count-1 into one file (temporary, then renamed), then remove the shards."""
    needed = merge_room(parts_dir, count)
    tmp = _atomic_h5(out_path)
    out = None
    try:
        out = h5py.File(tmp, "w")
        out.attrs["format"] = FORMAT
        out.attrs["format_version"] = FORMAT_VERSION
        for key, value in attributes.items():
            out.attrs[key] = json.dumps(value) if isinstance(value, (dict, list, tuple)) else value
        data = out.create_group("data")
        for index in range(count):
            with h5py.File(shard_path(parts_dir, index), "r") as shard:
                shard.copy(shard["episode"], data, name=f"demo_{index}")
        names = np.array([f"demo_{i}".encode() for i in range(count)])
        held_out = validation_demos(count)
        mask = out.create_group("mask")
        mask.create_dataset("train", data=names[~held_out])
        mask.create_dataset("valid", data=names[held_out])
        data.attrs["total"] = int(sum(data[f"demo_{i}"].attrs["num_samples"] for i in range(count)))
        out.close()
        out = None
        replace_with_default_mode(tmp, out_path)
    except BaseException as error:
        full = _disk_full(out_path, tmp, needed, f"the {count} shards are kept in {parts_dir}; free some space and "
                          "rerun the same command with --resume to merge them") if is_disk_full(error) else None
        _close_quietly(out)
        if os.path.exists(tmp):
            os.unlink(tmp)
        if full is not None:
            raise full from None
        raise
    for index in range(count):
        os.unlink(shard_path(parts_dir, index))
    for name in os.listdir(parts_dir):
        os.unlink(os.path.join(parts_dir, name))
    os.rmdir(parts_dir)


def _close_quietly(f: h5py.File | None) -> None:
    """Close a file whose write failed: its own close may fail too (the disk is still full), and must not leave an
    open handle for h5py to flush again at exit."""
    if f is None:
        return
    try:
        f.close()
    except Exception:
        try:
            f.id.close()
        except Exception:
            pass


def open_dataset(path: str) -> h5py.File:
    """Open a dataset for reading; a missing, corrupt or foreign file is a one-line DatasetError."""
    if not os.path.exists(path):
        raise DatasetError(f"{path}: no such file")
    try:
        f = h5py.File(path, "r")
    except OSError as error:
        raise DatasetError(f"{path}: not a readable HDF5 file ({error.__class__.__name__}: {error})") from None
    if f.attrs.get("format") != FORMAT:
        f.close()
        raise DatasetError(f"{path}: HDF5 file without the '{FORMAT}' format attribute; not made by data-gen collect")
    if int(f.attrs.get("format_version", -1)) != FORMAT_VERSION:
        version = f.attrs.get("format_version")
        f.close()
        raise DatasetError(f"{path}: format version {version}, this package reads version {FORMAT_VERSION}")
    return f


def file_attributes(f: h5py.File) -> dict:
    """The file's attributes with JSON-encoded values decoded."""
    decoded = {}
    for key, value in f.attrs.items():
        if isinstance(value, bytes):
            value = value.decode()
        if isinstance(value, str) and value[:1] in "[{":
            try:
                value = json.loads(value)
            except json.JSONDecodeError:
                pass
        decoded[key] = value
    return decoded


def demo_names(f: h5py.File, split: str | None = None) -> list[str]:
    """Demo names in collection order, optionally only the 'train' or 'valid' split."""
    if split is None:
        return sorted(f["data"].keys(), key=lambda name: int(name.split("_")[1]))
    if split not in ("train", "valid"):
        raise ValueError(f"unknown split {split!r}; valid choices: train, valid")
    return [name.decode() for name in f["mask"][split][()]]
