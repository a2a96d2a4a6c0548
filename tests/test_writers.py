"""Who may write a results file: one vp2-eval run at a time (a second refuses in its first seconds, naming the
holder), nothing is simulated before the output is known writable, and a table refuses a file two writers filled."""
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
