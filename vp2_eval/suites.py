"""Which tasks a run covers, where their instances live, and the planner settings the protocol gives each family.

``vp2`` is the paper's table: robosuite push and the five RoboDesk tasks it reports (the paper omits flat block and
open drawer, "as they do not yield meaningful scores"); ``vp2-full`` adds those two back.
"""
from __future__ import annotations

import os

from data_gen.task_sets import LEGACY_ROBOSUITE, METAWORLD, ROBODESK, ROBODESK_V2, ROBOSUITE, task_file_name
from vp2_eval.planners import MPPIConfig

PAPER_ROBODESK = tuple(f"vp2/RoboDesk-{name}-v1" for name in (
    "OpenSlide", "PushBlue", "PushGreen", "PushRed", "UprightBlockOffTable"))
SUITES: dict[str, tuple[str, ...]] = {
    "vp2": ROBOSUITE + PAPER_ROBODESK,
    "vp2-full": ROBOSUITE + ROBODESK,
    "robosuite": ROBOSUITE,
    "robosuite-v1": LEGACY_ROBOSUITE,
    "robodesk": ROBODESK,
    "robodesk-v2": ROBODESK_V2,  # the parity candidates: the package's physics, VP²'s instances (not yet in vp2)
    "metaworld": METAWORLD,
}
ALL_TASKS = tuple(dict.fromkeys(ROBOSUITE + LEGACY_ROBOSUITE + ROBODESK + ROBODESK_V2 + METAWORLD))
# The tasks the protocol plans with 800 samples instead of 200.
WIDE_SEARCH_TASKS = tuple(f"vp2/RoboDesk-{name}-{version}" for name in ("OpenSlide", "OpenDrawer")
                          for version in ("v1", "v2"))
DEFAULT_TASKS_DIR = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "tasks")


def resolve_tasks(names: tuple[str, ...] | list[str]) -> list[str]:
    """Suite names and task ids (``vp2/RoboDesk-PushRed-v1`` or the short ``RoboDesk-PushRed-v1``), in order,
    without repeats."""
    tasks: list[str] = []
    for name in names:
        if name in SUITES:
            tasks.extend(SUITES[name])
            continue
        task = name if name.startswith("vp2/") else f"vp2/{name}"
        if task not in ALL_TASKS:
            raise ValueError(f"unknown suite or task {name!r}; valid suites: {', '.join(SUITES)}; "
                             f"valid tasks: {', '.join(ALL_TASKS)}")
        tasks.append(task)
    return list(dict.fromkeys(tasks))


def task_file(task: str, tasks_dir: str = DEFAULT_TASKS_DIR) -> str:
    return os.path.join(tasks_dir, task_file_name(task))


def protocol_mppi(task: str, action_dim: int) -> MPPIConfig:
    """The protocol's MPPI for a task: robosuite noise (0.5, 0.5, 0.5, 0) (the gripper never moves), RoboDesk
    (0.5, 0.5, 0.5, 0.1, 0.1); Meta-World, which the protocol does not cover, as robosuite; 800 samples for the
    slide and the drawer."""
    if "RoboDesk" in task:
        noise = (0.5, 0.5, 0.5, 0.1, 0.1)
    else:
        noise = (0.5, 0.5, 0.5, 0.0)[:action_dim]
    return MPPIConfig(samples=800 if task in WIDE_SEARCH_TASKS else 200, noise_std=noise)
