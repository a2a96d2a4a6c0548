"""Cooperating writers of one results file (``vp2-eval run --cooperate``): processes on one machine or on several
sharing a disk each claim episodes no other has claimed, so together they play every episode once.

Each worker holds a shared lock on ``<out>.lock`` (a run without ``--cooperate`` takes it exclusively, so the two kinds
exclude each other) and an exclusive one on its own ``<out>.workers/<host>-<pid>.lock`` for its whole run. Claims are
JSON lines in ``<out>.claims``; claiming, and appending a record, happen under a lock on that file. A claim counts while
its worker's lock is held: a worker that died, however, releases its claims with its lock, and another takes them.
"""
from __future__ import annotations

import contextlib
import fcntl
import json
import os
import socket

from vp2_eval.results import ResultsError, episode_key, read_records, repair_tail


def worker_name() -> str:
    return f"{socket.gethostname()}-{os.getpid()}"


class EpisodeClaims:
    def __init__(self, out: str):
        self.out = out
        self.path = out + ".claims"
        self.workers = out + ".workers"
        self.name = worker_name()
        self._run_lock = None
        self._worker_lock = None

    def __enter__(self) -> "EpisodeClaims":
        from sim_envs.files import OutputLock

        self._run_lock = OutputLock(self.out, "vp2-eval run, without --cooperate,",
                                    "wait for it to end, or give this run another --out", ResultsError, shared=True,
                                    holder=f"cooperating workers: {self.workers}/").__enter__()
        os.makedirs(self.workers, exist_ok=True)
        self._worker_lock = open(os.path.join(self.workers, self.name + ".lock"), "w")
        fcntl.flock(self._worker_lock, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc) -> None:
        if self._worker_lock is not None:
            os.unlink(self._worker_lock.name)  # others then find this worker gone, as they would find a dead one
            self._worker_lock.close()
        if self._run_lock is not None:
            self._run_lock.__exit__()
        self._run_lock = self._worker_lock = None

    @contextlib.contextmanager
    def exclusive(self):
        """The claims file's lock: claiming and appending records happen under it."""
        with open(self.path, "a+") as handle:
            fcntl.flock(handle, fcntl.LOCK_EX)
            try:
                yield handle
            finally:
                fcntl.flock(handle, fcntl.LOCK_UN)

    def _alive(self, worker: str) -> bool:
        if worker == self.name:
            return True
        path = os.path.join(self.workers, worker + ".lock")
        try:
            handle = open(path)
        except FileNotFoundError:  # it ended (and removed its lock file)
            return False
        with handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except BlockingIOError:
                return True  # its holder is running
            return False  # it died holding nothing: its claims are free

    def claim(self, key: tuple[str, int, int]) -> bool:
        """Claim the episode (task, instance, seed) unless it is recorded, or claimed by a worker still running."""
        with self.exclusive() as handle:
            repair_tail(self.out)
            if key in {episode_key(r) for r in read_records(self.out)}:
                return False
            handle.seek(0)
            living: dict[str, bool] = {}
            for line in handle.read().splitlines():
                try:
                    claim = json.loads(line)
                except json.JSONDecodeError:  # a claim cut short by a kill: it claimed nothing
                    continue
                if (claim["task"], claim["instance"], claim["seed"]) == key:
                    worker = claim["worker"]
                    if living.setdefault(worker, self._alive(worker)):
                        return False
            handle.seek(0, os.SEEK_END)
            handle.write(json.dumps({"task": key[0], "instance": key[1], "seed": key[2], "worker": self.name}) + "\n")
            handle.flush()
            os.fsync(handle.fileno())
            return True
