"""Who may write an output: one vp2-eval run or data-gen collection at a time (a second refuses in its first
seconds, naming the holder); nothing is simulated before the output is known writable with room for one episode; a
full disk is one line that keeps what is finished; a table refuses a file two writers filled."""
import json
import os
import subprocess
import sys
import time

import pytest

from vp2_eval.cli import main
from vp2_eval.results import PROTOCOL_VERSION, ResultsError
from vp2_eval.tables import TableConfig, build_table

TASK = "vp2/RoboDesk-PushRed-v1"
COMMAND = [sys.executable, "-m", "vp2_eval", "run", "--model", "random", "--suite", TASK, "--first-instances", "10",
           "--seeds", "1", "2", "3", "4", "--no-progress"]


def test_a_second_run_on_the_same_results_file_refuses_at_once_and_the_first_writes_each_episode_once(tmp_path):
    out = tmp_path / "r.jsonl"
    first = subprocess.Popen([*COMMAND, "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    lock = tmp_path / "r.jsonl.lock"
    deadline = time.time() + 120
    while not (lock.exists() and lock.read_text().strip()) and time.time() < deadline:
        time.sleep(0.1)
    started = time.time()
    second = subprocess.run([*COMMAND, "--out", str(out)], capture_output=True, text=True, timeout=120)
    refused_after = time.time() - started
    assert first.wait(timeout=600) == 0, first.stderr.read()
    assert second.returncode == 2 and f"pid {first.pid} on " in second.stderr, second.stderr
    assert "is being written by another vp2-eval run" in second.stderr and refused_after < 30
    records = [json.loads(line) for line in out.read_text().splitlines()]
    keys = [(r["task"], r["instance"], r["seed"]) for r in records]
    assert len(records) == 40 and len(set(keys)) == 40


def test_an_output_that_cannot_be_written_is_refused_before_any_episode(tmp_path, capsys):
    started = time.time()
    assert main(["run", "--model", "random", "--suite", TASK, "--instances", "0", "--seeds", "1",
                 "--out", "/proc/vp2-eval-test/r.jsonl"]) == 2
    assert "out: cannot create the folder /proc/vp2-eval-test" in capsys.readouterr().err
    if os.geteuid() != 0:  # root writes a read-only folder anyway
        folder = tmp_path / "ro"
        folder.mkdir()
        folder.chmod(0o555)
        assert main(["run", "--model", "random", "--suite", TASK, "--instances", "0", "--seeds", "1",
                     "--out", str(folder / "r.jsonl")]) == 2
        assert "cannot be written" in capsys.readouterr().err
    assert time.time() - started < 10


def test_a_table_refuses_a_results_file_holding_one_episode_twice(tmp_path):
    record = {"protocol_version": PROTOCOL_VERSION, "task": TASK, "instance": 0, "seed": 1, "success": True,
              "final_score": 0.0, "best_score": 0.0, "model": "m", "checkpoint_hash": "", "config_hash": "h",
              "task_set_version": 2, "instance_hash": "i0", "package_version": "0"}
    path = tmp_path / "twice.jsonl"
    path.write_text("\n".join(json.dumps(r) for r in (record, dict(record, seed=2), record)) + "\n")
    with pytest.raises(ResultsError, match=r"twice.jsonl: line 3 repeats line 1 \(.* instance 0 seed 1"):
        build_table(TableConfig(results=(str(path),)))


def test_a_full_disk_is_one_line_keeps_every_whole_record_and_the_same_command_resumes(tmp_path, monkeypatch, capsys):
    import errno

    from vp2_eval.results import read_records

    out = str(tmp_path / "r.jsonl")
    command = ["run", "--model", "random", "--suite", TASK, "--first-instances", "3", "--seeds", "1", "--no-progress",
               "--out", out]
    assert main([*command[:5], "--first-instances", "2", *command[7:]]) == 0
    real_fsync = os.fsync

    def full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(os, "fsync", full)
    assert main(command) == 1
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and f"vp2-eval: error: {out}: No space left on device" in error
    assert "rerun the same command" in error
    assert len(read_records(out)) == 2  # the cut line is gone; no --allow-partial needed
    monkeypatch.setattr(os, "fsync", real_fsync)
    assert main(command) == 0 and len(read_records(out)) == 3


def test_a_resumed_run_removes_the_temporary_gifs_a_killed_one_left(tmp_path):
    out = str(tmp_path / "r.jsonl")
    assert main(["run", "--model", "random", "--suite", TASK, "--instances", "0", "--seeds", "1", "--no-progress",
                 "--out", out]) == 0
    stale = tmp_path / "r.episodes" / ".tmp-RoboDesk-PushRed-v1_best.gif-killed.gif"
    stale.write_bytes(b"GIF89a")
    assert main(["run", "--model", "random", "--suite", TASK, "--instances", "0", "1", "--seeds", "1",
                 "--no-progress", "--out", out]) == 0
    assert not stale.exists() and (tmp_path / "r.episodes" / "index.json").exists()


DATA_GEN = [sys.executable, "-m", "data_gen", "collect", "--env", TASK, "--policy", "random",
            "--steps", "5", "--noise", "0.1", "--seed", "0", "--workers", "1", "--no-progress"]


def test_a_second_collection_on_the_same_output_refuses_at_once_naming_the_holder(tmp_path):
    """Two `data-gen collect --resume` on one output: the second refuses in its first seconds, where it used to
    crash once the first removed .parts/."""
    from sim_envs.files import OutputLock

    out = str(tmp_path / "push.hdf5")
    with OutputLock(out, "data-gen collect", "wait"):  # this test process holds it, as a running collection would
        started = time.time()
        second = subprocess.run([*DATA_GEN, "--episodes", "2", "--resume", "--out", out], capture_output=True,
                                text=True, timeout=120)
    assert second.returncode == 2 and time.time() - started < 30
    assert f"{out} is being written by another data-gen collect (pid {os.getpid()} on " in second.stderr
    assert second.stderr.count("\n") == 1 and not os.path.exists(out + ".parts")


def test_a_collection_without_room_for_a_shard_is_refused_before_any_episode(tmp_path, monkeypatch, capsys):
    import shutil

    from data_gen.cli import main as data_gen_main

    real = shutil.disk_usage
    monkeypatch.setattr(shutil, "disk_usage", lambda path: real(path)._replace(free=100 * 1024))
    started = time.time()
    assert data_gen_main([*DATA_GEN[3:], "--episodes", "2", "--out", str(tmp_path / "push.hdf5")]) == 2
    error = capsys.readouterr().err
    assert f"out: {tmp_path} has 100 KB free; one episode's shard needs about" in error and error.count("\n") == 1
    assert time.time() - started < 10 and not os.path.exists(tmp_path / "push.hdf5.parts" / "episode_0000000.hdf5")
    monkeypatch.setattr(shutil, "disk_usage", lambda path: real(path)._replace(free=100))
    assert main(["run", "--model", "random", "--suite", TASK, "--instances", "0", "--seeds", "1", "--no-progress",
                 "--out", str(tmp_path / "r.jsonl")]) == 2
    assert "has 100 bytes free; an episode's record and GIFs needs about 1.0 MB" in capsys.readouterr().err


def test_a_disk_that_fills_during_a_collection_is_one_line_and_resume_finishes_it(tmp_path, monkeypatch, capsys):
    """The disk fills while the third shard is written (and the merge has no room): one line each naming the file
    and how much was written, exit status 1, every finished shard kept and no temporary left; --resume, once there
    is room, gives the same file as an uninterrupted run."""
    import errno
    import shutil

    import h5py
    import numpy as np

    import data_gen.dataset
    from data_gen.cli import main as data_gen_main

    out = str(tmp_path / "push.hdf5")
    arguments = [*DATA_GEN[3:], "--episodes", "4", "--out", out]
    writes = []

    class FillingFile:
        """A shard file on a disk with room for two shards and half of a third."""
        def __init__(self, path, mode):
            self.file = open(path, mode)

        def write(self, data):
            writes.append(len(data))
            if len(writes) >= 3:
                self.file.write(bytes(data)[:len(data) // 2])
                self.file.flush()
                raise OSError(errno.ENOSPC, "No space left on device")
            return self.file.write(data)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.file.close()
    monkeypatch.setattr(data_gen.dataset, "open", FillingFile, raising=False)
    assert data_gen_main(arguments) == 1
    error = capsys.readouterr().err
    assert error.count("\n") == 1 and "episode_00000" in error and "the disk is full (" in error
    assert "KB written); the finished shards are kept in" in error and "--resume" in error
    parts = sorted(os.listdir(out + ".parts"))
    assert parts == ["episode_0000000.hdf5", "episode_0000001.hdf5", "run.json"]  # no temporary left
    monkeypatch.undo()

    real = shutil.disk_usage  # room for a shard, not for the merge (the shards' size again)
    monkeypatch.setattr(shutil, "disk_usage", lambda path: real(path)._replace(free=600 * 1024))
    assert data_gen_main([*arguments, "--resume"]) == 1
    assert "needs about" in capsys.readouterr().err and len(os.listdir(out + ".parts")) == 5
    monkeypatch.undo()
    assert data_gen_main([*arguments, "--resume"]) == 0 and not os.path.exists(out + ".parts")
    whole = str(tmp_path / "whole.hdf5")
    assert data_gen_main([*DATA_GEN[3:], "--episodes", "4", "--out", whole]) == 0
    with h5py.File(out) as a, h5py.File(whole) as b:
        for demo in a["data"]:
            np.testing.assert_array_equal(a["data"][demo]["obs"]["image"][()], b["data"][demo]["obs"]["image"][()])


def test_an_index_naming_an_episode_the_records_lack_is_rebuilt_from_them(tmp_path):
    """A kill between an episode's GIFs and its record leaves an index naming an unrecorded episode: the next run
    drops that entry and its GIF, and compares new episodes with the records' best and worst."""
    out = str(tmp_path / "r.jsonl")
    command = ["run", "--model", "random", "--suite", TASK, "--seeds", "1", "--no-progress", "--out", out]
    assert main([*command, "--instances", "0", "1"]) == 0
    index_path = tmp_path / "r.episodes" / "index.json"
    index = json.loads(index_path.read_text())
    index[TASK]["best"] = dict(index[TASK]["best"], instance=7, seed=3, success=True, best_score=-1.0)
    index_path.write_text(json.dumps(index))
    assert main([*command, "--instances", "0", "1", "2"]) == 0
    from vp2_eval.results import read_records

    recorded = {(r["instance"], r["seed"]) for r in read_records(out)}
    kept = json.loads(index_path.read_text())[TASK]
    assert {(e["instance"], e["seed"]) for e in kept.values()} <= recorded
    best = max(read_records(out), key=lambda r: (r["success"], -r["best_score"]))
    if "best" in kept:  # the new episode beat the records' best: its GIF is the best now
        assert (kept["best"]["instance"], kept["best"]["seed"]) == (best["instance"], best["seed"])
    else:
        assert not (tmp_path / "r.episodes" / "RoboDesk-PushRed-v1_best.gif").exists()


def test_cooperating_runs_share_the_episodes_of_one_results_file_each_played_once(tmp_path):
    """Two `--cooperate` runs on one --out (as two machines on a shared disk would): each claims episodes the other
    has not, both exit 0, and every episode is recorded once. A claim whose worker is gone is taken over; a run
    without --cooperate refuses while cooperators hold the file."""
    out = tmp_path / "r.jsonl"
    (tmp_path / "r.jsonl.claims").write_text(
        json.dumps({"task": TASK, "instance": 0, "seed": 1, "worker": "gone-host-1"}) + "\n")  # a dead worker's
    command = [*COMMAND, "--cooperate", "--out", str(out)]
    workers = [subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in range(2)]
    lock = tmp_path / "r.jsonl.lock"
    deadline = time.time() + 120
    while not (lock.exists() and "cooperating" in lock.read_text()) and time.time() < deadline:
        time.sleep(0.1)
    solo = subprocess.run([*COMMAND, "--out", str(out)], capture_output=True, text=True, timeout=120)
    outputs = [w.communicate(timeout=600) for w in workers]
    assert [w.returncode for w in workers] == [0, 0], outputs
    appended = [int(stdout.split()[0]) for stdout, _ in outputs]
    records = [json.loads(line) for line in out.read_text().splitlines()]
    keys = {(r["task"], r["instance"], r["seed"]) for r in records}
    assert len(records) == 40 and len(keys) == 40 and sum(appended) == 40
    if solo.returncode != 0:  # it started before both cooperators had finished
        assert solo.returncode == 2 and "cooperating workers" in solo.stderr
    assert not os.listdir(tmp_path / "r.jsonl.workers")  # each removed its own lock file at the end
