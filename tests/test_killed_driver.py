"""A driver killed by a signal no handler sees (a scheduler's SIGKILL, ``timeout``) takes its spawned workers with
it, instead of leaving them simulating for nobody, each holding a core, until their current item ends."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

# Each driver prints its workers' pids once they are busy with work that takes them a minute or more.
ORACLE_DRIVER = """
import numpy as np
import sim_envs
from vp2_eval.models import SimulatorModel

if __name__ == "__main__":
    env = sim_envs.make("vp2/RobosuitePush-v1").unwrapped
    env.reset(seed=0)
    model = SimulatorModel("vp2/RobosuitePush-v1", workers=2)
    model.sync(env.get_state())
    model.play(np.zeros((2, 2, 4)))  # returns once both workers have built their env
    print(*(process.pid for process in model._pool._pool), flush=True)
    model.play(np.zeros((2 * 400, 15, 4)))  # ~6,000 steps per worker
"""

POOL_DRIVER = """
import os
import time
from sim_envs.parallel import imap_unordered

def work(item):
    os.write(1, f"{os.getpid()}\\n".encode())  # one write: print's two can interleave with the other worker's
    time.sleep(600)

if __name__ == "__main__":
    for _ in imap_unordered(work, [0, 1], workers=2):
        pass
"""


def _running(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"  # a zombie has ended, whoever reaps it
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the kernel's parent-death signal")
@pytest.mark.parametrize("driver", [ORACLE_DRIVER, POOL_DRIVER], ids=["oracle", "pool"])
def test_workers_end_with_a_killed_driver(driver, tmp_path):
    script = tmp_path / "driver.py"
    script.write_text(driver)
    process = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
    try:
        pids = []
        while len(pids) < 2:
            line = process.stdout.readline()
            assert line, f"the driver ended before printing its workers (rc {process.wait()})"
            pids += [int(pid) for pid in line.split()]
        assert all(_running(pid) for pid in pids)
        time.sleep(1.0)
        process.send_signal(signal.SIGKILL)
        process.wait()
        deadline = time.monotonic() + 10.0
        while any(_running(pid) for pid in pids) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(_running(pid) for pid in pids), "a worker outlived its driver"
    finally:
        process.kill()
        for pid in pids:
            if _running(pid):
                os.kill(pid, signal.SIGKILL)
