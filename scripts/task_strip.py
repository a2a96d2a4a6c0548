"""The README's picture: for each benchmark task, instance 0's start frame over its goal image, from the shipped
task files (`python scripts/task_strip.py` rewrites docs/images/tasks.png)."""
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))
import sim_envs  # noqa: E402  (the GL backend before mujoco)
from data_gen.task_sets import load_task_file  # noqa: E402
from sim_envs.files import write_atomically  # noqa: E402

TASKS = ("RobosuitePush-v2", "RoboDesk-PushRed-v1", "RoboDesk-PushGreen-v1", "RoboDesk-PushBlue-v1",
         "RoboDesk-OpenSlide-v1", "RoboDesk-OpenDrawer-v1", "RoboDesk-UprightBlockOffTable-v1",
         "RoboDesk-FlatBlockOffTable-v1")


def main() -> None:
    import imageio.v2 as imageio

    columns = []
    for name in TASKS:
        instance = load_task_file(os.path.join("tasks", name + ".hdf5"))[0]
        env = sim_envs.make(instance.env_id).unwrapped
        env.reset(seed=instance.seed)
        env.set_state(instance.initial_state)
        start = env.render()
        env.close()
        columns.append(np.concatenate([start, np.full((2, 64, 3), 255, np.uint8), instance.goal_image], axis=0))
        columns.append(np.full((130, 2, 3), 255, np.uint8))
    strip = np.kron(np.concatenate(columns[:-1], axis=1), np.ones((2, 2, 1), np.uint8))
    write_atomically("docs/images/tasks.png", lambda tmp: imageio.imwrite(tmp, strip, format="png"))
    print("wrote docs/images/tasks.png")


if __name__ == "__main__":
    main()
