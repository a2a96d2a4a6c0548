"""The best and the worst episode of each task, kept as GIFs beside a results file (``results/oracle.jsonl`` ->
``results/oracle.episodes/``) for ``vp2-eval report``: a picture of what a model does at its best and at its worst,
without storing a GIF per episode (a full protocol run has a thousand).

Ranking: a solved episode beats an unsolved one, then the lower best score (closer to the goal) wins; ties keep the
earlier episode. ``index.json`` records which episode each GIF shows, so a resumed run goes on comparing against it.
The GIFs are written before the episode's record: a kill between the two leaves the episode to be played again,
never an index that names a better or worse episode than the records hold.
"""
from __future__ import annotations

import json
import os

EPISODES_SUFFIX = ".episodes"


def episodes_folder(results_path: str) -> str:
    return os.path.splitext(results_path)[0] + EPISODES_SUFFIX


def rank(record: dict) -> tuple[int, float]:
    """Larger is better."""
    return int(bool(record["success"])), -float(record["best_score"])


def gif_name(task: str, which: str) -> str:
    return f"{task.removeprefix('vp2/')}_{which}.gif"


class ExtremeEpisodes:
    def __init__(self, results_path: str):
        self.folder = episodes_folder(results_path)
        self.index_path = os.path.join(self.folder, "index.json")
        self.index: dict[str, dict[str, dict]] = {}
        if os.path.isdir(self.folder):  # the temporary GIFs and index of a killed run
            for name in os.listdir(self.folder):
                if name.startswith(".tmp-"):
                    os.unlink(os.path.join(self.folder, name))
        if os.path.exists(self.index_path):
            with open(self.index_path) as f:
                self.index = json.load(f)

    def update(self, record: dict, result, goal_image) -> list[str]:
        """Write the episode's GIF where it is the task's new best or worst; returns the GIFs written."""
        from sim_envs.cli import write_atomically
        from vp2_eval.runner import write_episode_gif

        if not result.executed:  # an episode that diverged at once has no frames
            return []
        task = record["task"]
        kept = self.index.setdefault(task, {})
        written = []
        for which, better in (("best", lambda a, b: a > b), ("worst", lambda a, b: a < b)):
            if which in kept and not better(rank(record), rank(kept[which])):
                continue
            path = os.path.join(self.folder, gif_name(task, which))
            write_episode_gif(path, result, goal_image)
            kept[which] = {key: record[key] for key in ("instance", "seed", "success", "best_score")}
            written.append(path)
        if written:
            os.makedirs(self.folder, exist_ok=True)

            def write(tmp: str) -> None:
                with open(tmp, "w") as f:
                    json.dump(self.index, f, indent=1)
            write_atomically(self.index_path, write)
        return written
