"""data-gen collect: parallel, deterministic whatever the worker count, resumable after a kill, clear errors."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from data_gen import dataset
from data_gen.cli import main as data_gen_main
from data_gen.inspection import summarize

COLLECT = ["collect", "--env", "vp2/RobosuitePush-v1", "--policy", "scripted", "--steps", "20", "--noise", "0.05",
           "--seed", "3", "--no-progress"]


def _content(path):
    with dataset.open_dataset(path) as f:
        return {name: (f["data"][name]["actions"][()], f["data"][name]["states"][()],
                       f["data"][name]["obs"]["image"][()]) for name in dataset.demo_names(f)}


def _assert_same_content(a, b):
    assert a.keys() == b.keys()
    for name in a:
        for x, y in zip(a[name], b[name]):
            np.testing.assert_array_equal(x, y)


@pytest.fixture(scope="module")
def two_worker_run(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("collect") / "push.hdf5")
    assert data_gen_main([*COLLECT, "--episodes", "4", "--workers", "2", "--out", out]) == 0
    return out


@pytest.mark.renders
def test_two_workers_write_a_complete_robomimic_style_file(two_worker_run):
    with h5py.File(two_worker_run, "r") as f:
        assert sorted(f["data"].keys()) == ["demo_0", "demo_1", "demo_2", "demo_3"]
        demo = f["data"]["demo_2"]
        assert demo["actions"].shape == (20, 4)
        assert demo["obs"]["image"].shape == (21, 64, 64, 3) and demo["obs"]["image"].dtype == np.uint8
        assert demo["obs"]["image"].compression == "gzip"
        assert demo["states"].shape[0] == 21
        assert len(f["mask"]["train"]) + len(f["mask"]["valid"]) == 4
    summary = summarize(two_worker_run)
    assert summary["episodes"] == 4 and summary["envs"] == {"vp2/RobosuitePush-v1": 4}
    assert summary["policies"] == {"scripted": 4} and summary["noise"] == 0.05 and summary["seed"] == 3
    assert "collect" in summary["command_line"]
    assert not os.path.exists(two_worker_run + ".parts")


def test_the_worker_count_does_not_change_the_content(two_worker_run, tmp_path):
    out = str(tmp_path / "one_worker.hdf5")
    assert data_gen_main([*COLLECT, "--episodes", "4", "--workers", "1", "--out", out]) == 0
    _assert_same_content(_content(out), _content(two_worker_run))


def test_every_kept_push_moved_an_object(two_worker_run):
    with dataset.open_dataset(two_worker_run) as f:
        for name in dataset.demo_names(f):
            states = f["data"][name]["obs"]["state"][()]
            objects = states[:, 3:].reshape(len(states), 4, 7)[:, :, :3]
            assert np.linalg.norm(objects[-1] - objects[0], axis=1).max() > 0.08


def test_resume_after_a_kill_gives_the_uninterrupted_content(two_worker_run, tmp_path):
    out = str(tmp_path / "killed.hdf5")
    command = [sys.executable, "-m", "data_gen", *COLLECT, "--episodes", "4", "--workers", "2", "--out", out]
    process = subprocess.Popen(command, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    while not dataset.finished_indices(out + ".parts") and time.time() < deadline:
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    assert not os.path.exists(out), "the kill came too late to test resuming"
    assert data_gen_main([*COLLECT, "--episodes", "4", "--workers", "2", "--out", out]) == 2, \
        "an interrupted run must not restart without --resume"
    assert data_gen_main([*COLLECT, "--episodes", "4", "--workers", "2", "--out", out, "--resume"]) == 0
    _assert_same_content(_content(out), _content(two_worker_run))


def test_a_resume_refuses_when_the_env_no_longer_plays_the_stored_episodes(tmp_path, capsys):
    """A resume across a change to the env (its look, dynamics or reset) would mix two envs' episodes in one file."""
    import json

    from data_gen import collect

    out = str(tmp_path / "push.hdf5")
    config = collect.CollectConfig(envs=("vp2/RobosuitePush-v1",), policy="scripted", steps=20, noise=0.05, seed=3,
                                   episodes=2, workers=1, out=out, progress=False)
    parts = out + ".parts"
    os.makedirs(parts)
    with open(os.path.join(parts, collect.RUN_FILE), "w") as f:  # an interrupted run of the command below
        json.dump(collect._content(config), f)
    episode = collect.collect_episode(config, 0)
    episode.images[5, 10, 10, 0] ^= 1  # as the env drew it before a change to its look
    dataset.write_shard(parts, episode)
    command = [*COLLECT, "--episodes", "2", "--workers", "1", "--out", out, "--resume"]
    assert data_gen_main(command) == 2
    error = capsys.readouterr().err
    assert "episode 0 (vp2/RobosuitePush-v1)" in error and "--overwrite" in error and error.count("\n") == 1
    assert not os.path.exists(out) and dataset.finished_indices(parts) == {0}


@pytest.mark.parametrize("arguments, message", [
    (["--env", "vp2/Nope-v0"], "valid choices: vp2/RobosuitePush-v1"),
    (["--policy", "magic"], "valid choices: scripted, random, biased"),
    (["--episodes", "0"], "episodes must be > 0"),
    (["--steps", "-1"], "steps must be > 0"),
    (["--out", "/proc/none/x.hdf5"], "out: cannot"),
])
def test_bad_input_is_one_clear_line(arguments, message, capsys, tmp_path):
    base = ["collect", "--out", str(tmp_path / "x.hdf5"), "--no-progress"]
    assert data_gen_main(base + arguments) == 2
    error = capsys.readouterr().err.strip()
    assert message in error and len(error.splitlines()) == 1


def test_existing_output_and_changed_settings_are_refused(two_worker_run, capsys):
    assert data_gen_main([*COLLECT, "--episodes", "4", "--out", two_worker_run]) == 2
    assert "--resume" in capsys.readouterr().err
    assert data_gen_main([*COLLECT[:-1], "--episodes", "5", "--out", two_worker_run, "--resume", "--no-progress"]) == 2
    assert "episodes: 4 there, 5 now" in capsys.readouterr().err


def test_foreign_and_corrupt_files_are_named(tmp_path, capsys):
    foreign = tmp_path / "foreign.hdf5"
    with h5py.File(foreign, "w") as f:
        f["x"] = 1
    corrupt = tmp_path / "corrupt.hdf5"
    corrupt.write_bytes(b"\x89HDF\r\n\x1a\n" + b"\0" * 100)
    assert data_gen_main(["info", str(foreign)]) == 2
    assert "not made by data-gen collect" in capsys.readouterr().err
    assert data_gen_main(["info", str(corrupt)]) == 2
    assert "not a readable HDF5 file" in capsys.readouterr().err


@pytest.mark.renders
def test_preview_writes_a_gif_grid(two_worker_run, tmp_path):
    import imageio.v2 as imageio

    out = tmp_path / "grid.gif"
    assert data_gen_main(["preview", two_worker_run, "--demo", "0", "1", "2", "--out", str(out), "--scale", "1"]) == 0
    frames = imageio.mimread(out)
    assert len(frames) == 21 and frames[0].shape[:2] == (128, 128)


def test_the_gallery_plays_each_task_by_its_script_so_its_sheet_shows_the_task_solved(tmp_path):
    """The RoboDesk tasks share one scene: played by random actions their tiles looked alike. Played by its script,
    the red button's last frame shows the button pressed; an env without a script still gets random actions."""
    import imageio.v2 as imageio

    out = tmp_path / "gallery"
    assert data_gen_main(["gallery", "--envs", "vp2/RoboDesk-PushRed-v1", "vp2/RoboDesk-PushBlue-v1",
                          "--out", str(out)]) == 0
    sheet = imageio.imread(out / "contact_sheet.png")  # 2× upscaled: each env a 128-wide, 256-tall column
    red_first, red_last = sheet[:128, :128], sheet[128:256, :128]
    blue_last = sheet[128:256, 128:256]
    assert (out / "vp2_RoboDesk-PushRed-v1.gif").exists() and (out / "vp2_RoboDesk-PushBlue-v1.gif").exists()
    assert np.abs(red_first.astype(int) - red_last).mean() > 1 and np.abs(red_last.astype(int) - blue_last).mean() > 1


def test_leftovers_of_killed_or_failed_runs_never_block_a_retry_and_files_are_readable_by_others(tmp_path):
    """An empty .parts/ (a finished merge killed before removing it), a .parts/ holding only a half-written run
    record (a start on a full disk), and a merge's temporary file beside the output: none makes a retry or --resume
    refuse, and --resume removes the temporary. The output is created per the umask (0644 here), not mkstemp's 0600."""
    out = str(tmp_path / "push.hdf5")
    os.makedirs(out + ".parts")
    with open(os.path.join(out + ".parts", "run.json.tmp"), "w") as f:
        f.write('{"episo')
    old_umask = os.umask(0o022)
    try:
        assert data_gen_main([*COLLECT, "--episodes", "1", "--workers", "1", "--out", out]) == 0
    finally:
        os.umask(old_umask)
    assert os.stat(out).st_mode & 0o777 == 0o644
    os.makedirs(out + ".parts")  # left empty by a kill after a complete merge
    leftover = tmp_path / ".tmp-push.hdf5-killedmerge.hdf5"
    leftover.write_bytes(b"\0" * 1024)
    assert data_gen_main([*COLLECT, "--episodes", "1", "--workers", "1", "--out", out, "--resume"]) == 0
    assert not os.path.exists(out + ".parts") and not leftover.exists()
