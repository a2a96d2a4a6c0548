"""The best and the worst episode of each task, kept as GIFs beside a results file (``results/oracle.jsonl`` ->
``results/oracle.episodes/``) for ``vp2-eval report``: a picture of what a model does at its best and at its worst,
without storing a GIF per episode (a full protocol run has a thousand).

Ranking: a solved episode beats an unsolved one, then the lower best score (closer to the goal) wins; ties keep the
earlier episode. ``index.json`` records which episode each GIF shows. The GIFs are written before the episode's record,
and a resumed run checks the index against the records (``ExtremeEpisodes``): a kill between the two leaves the
episode to be played again, never an index that names an episode the records lack.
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
    """The GIFs and index of one results file. The index is checked against the file's ``records`` at the start: an
    entry naming an episode they lack (a kill between its GIF and its record) is dropped with its GIF, and a new
    episode must beat the best (worst) of the records, not of the index, so the two never disagree."""

    def __init__(self, results_path: str, records: list[dict] | None = None):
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
        self.bounds: dict[str, dict[str, tuple]] = {}  # per task, the rank of the records' best and worst
        for record in records or ():
            self._widen(record)
        self._drop_unrecorded(records or [])

    def _widen(self, record: dict) -> None:
        bounds = self.bounds.setdefault(record["task"], {})
        r = rank(record)
        if "best" not in bounds or r > bounds["best"]:
            bounds["best"] = r
        if "worst" not in bounds or r < bounds["worst"]:
            bounds["worst"] = r

    def _drop_unrecorded(self, records: list[dict]) -> None:
        recorded = {(r["task"], int(r["instance"]), int(r["seed"])) for r in records}
        changed = False
        for task, kept in self.index.items():
            for which in list(kept):
                if (task, int(kept[which]["instance"]), int(kept[which]["seed"])) not in recorded:
                    del kept[which]
                    gif = os.path.join(self.folder, gif_name(task, which))
                    if os.path.exists(gif):
                        os.unlink(gif)
                    changed = True
        if changed:
            self._write_index()

    def _write_index(self) -> None:
        from sim_envs.files import write_atomically

        os.makedirs(self.folder, exist_ok=True)

        def write(tmp: str) -> None:
            with open(tmp, "w") as f:
                json.dump(self.index, f, indent=1)
        write_atomically(self.index_path, write)

    def update(self, record: dict, result, goal_image) -> list[str]:
        """Write the episode's GIF where it is the task's new best or worst; returns the GIFs written."""
        from vp2_eval.episode import write_episode_gif

        task = record["task"]
        bounds = dict(self.bounds.get(task, {}))  # before this episode
        self._widen(record)
        if not result.executed:  # an episode that diverged at once has no frames
            return []
        kept = self.index.setdefault(task, {})
        written = []
        for which, better in (("best", lambda a, b: a > b), ("worst", lambda a, b: a < b)):
            if which in bounds and not better(rank(record), bounds[which]):
                continue
            path = os.path.join(self.folder, gif_name(task, which))
            write_episode_gif(path, result, goal_image)
            kept[which] = {key: record[key] for key in ("instance", "seed", "success", "best_score")}
            written.append(path)
        if written:
            self._write_index()
        return written
