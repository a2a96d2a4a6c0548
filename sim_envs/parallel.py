"""Where env work runs: a spawn process pool on this machine, or Ray tasks on a Ray cluster (``pip install
adaworld-robot[ray]``, imported only when asked for). Both call the same function on the same items and hand the
results back to the caller as they finish, so whatever the caller writes comes out the same either way.

Simulators render, and a process that rendered must never fork: the local pool spawns its workers, and Ray's
workers are fresh processes started by its raylet. Each worker imports ``sim_envs`` (fixing the GL backend) before
anything else, and keeps whatever envs the function caches for the next item it gets. A spawned worker ends when
the process that started it ends, however that ended (see ``die_with_parent``).
"""
from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

BACKENDS = ("local", "ray")
PR_SET_PDEATHSIG = 1  # prctl's option (linux/prctl.h)


@dataclass(frozen=True)
class WorkerDied:
    """The result of an item whose worker process died under it (killed, out of memory, a crash in C code)."""

    reason: str


def check_backend(backend: str) -> None:
    if backend not in BACKENDS:
        raise ValueError(f"unknown backend {backend!r}; valid choices: {', '.join(BACKENDS)}")
    if backend == "ray":
        try:
            import ray  # noqa: F401
        except ImportError:
            raise ValueError("backend 'ray' needs Ray: pip install 'adaworld-robot[ray]'") from None


def die_with_parent(parent_pid: int) -> bool:
    """Have the kernel end this process when ``parent_pid``, the process that spawned it, ends. Without it a driver
    killed by SIGTERM or SIGKILL (a scheduler's time limit, ``timeout``, a preemption) leaves its workers
    simulating for nobody until their current item ends, each holding a core. Linux only (prctl); returns whether
    it took."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        prctl = ctypes.CDLL(None).prctl
    except (OSError, AttributeError):
        return False
    prctl.argtypes, prctl.restype = [ctypes.c_int, ctypes.c_ulong], ctypes.c_int
    if prctl(PR_SET_PDEATHSIG, signal.SIGTERM) != 0:
        return False
    if os.getppid() != parent_pid:  # the parent ended before the request took: nobody will signal us
        os._exit(1)
    return True


def _worker_init(parent_pid: int | None = None) -> None:
    if parent_pid is not None:
        die_with_parent(parent_pid)
    import sim_envs  # noqa: F401  (GL backend before mujoco, in every worker)


def _call_in_worker(function: Callable, item: Any) -> Any:
    _worker_init()
    return function(item)


def imap_unordered(function: Callable[[Any], Any], items: Iterable[Any], backend: str = "local", workers: int = 2,
                   address: str = "") -> Iterator[tuple[Any, Any]]:
    """(item, function(item)) for every item, in the order they finish; a worker that died yields ``WorkerDied``.
    An exception raised by ``function`` ends the iteration: return expected failures as values instead. ``workers``: local processes (1 runs in this process)
    or, for Ray without ``address``, the CPUs of the Ray instance started here; ``address`` joins a running cluster
    (``auto``: the one this machine belongs to). Stopping early (Ctrl-C) drops the items not yet started."""
    check_backend(backend)
    items = list(items)
    if backend == "ray":
        yield from _ray_imap(function, items, workers, address)
    elif workers == 1:
        _worker_init()
        for item in items:
            yield item, function(item)
    else:
        yield from _pool_imap(function, items, workers)


def _pool_imap(function, items, workers):
    context = multiprocessing.get_context("spawn")  # a process that rendered must never fork
    pool = ProcessPoolExecutor(workers, mp_context=context, initializer=_worker_init, initargs=(os.getpid(),))
    try:
        pending = {pool.submit(function, item): item for item in items}
        while pending:
            finished, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in finished:
                item = pending.pop(future)
                try:
                    yield item, future.result()
                except BrokenProcessPool:
                    yield item, WorkerDied("its worker process died")
    finally:  # on Ctrl-C too: drop queued items instead of waiting for them
        pool.shutdown(wait=True, cancel_futures=True)


def _ray_imap(function, items, workers, address):
    import ray
    from ray.exceptions import RayTaskError, WorkerCrashedError

    started_here = not ray.is_initialized()
    if started_here:
        ray.init(address=address or None, num_cpus=None if address else workers, include_dashboard=False,
                 log_to_driver=False, configure_logging=False)
    remote = ray.remote(num_cpus=1, max_retries=0)(_call_in_worker)
    pending = {remote.remote(function, item): item for item in items}
    try:
        while pending:
            finished, _ = ray.wait(list(pending), num_returns=1)
            for reference in finished:
                item = pending.pop(reference)
                try:
                    yield item, ray.get(reference)
                except WorkerCrashedError:
                    yield item, WorkerDied("its Ray worker process died")
                except RayTaskError as error:
                    raise error.as_instanceof_cause() from None
    finally:
        for reference in pending:
            ray.cancel(reference, force=True)
        if started_here:
            ray.shutdown()
