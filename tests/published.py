"""What the README's and CAMPAIGN.md's published-results tests share: the results section as prose, the committed
tables and pairings they are checked against, and how a written p is compared."""
import json
import os
import re

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def results_section() -> str:
    text = open(os.path.join(ROOT, "README.md")).read()
    start = text.index("## Results so far")
    return text[start:text.index("\n## ", start + 1)]


def results_prose() -> str:
    """The results section on one line: its sentences break across lines anywhere."""
    return " ".join(results_section().split())


def committed_table(folder: str) -> dict:
    return json.load(open(os.path.join(ROOT, folder, "eval_info.json")))


def solved_by_task(table: dict, model: str) -> dict[str, int]:
    """Episodes solved per task of a committed table: the mean over seeds of equal size, times the episodes."""
    return {task: round(t["success_pct"] * t["episodes"] / 100) for task, t in table["models"][model]["tasks"].items()}


def solved_episodes(table: dict, model: str) -> tuple[int, int]:
    """(solved, run) over a committed table's tasks."""
    return (sum(solved_by_task(table, model).values()),
            sum(t["episodes"] for t in table["models"][model]["tasks"].values()))


def committed_pair(folder: str, first: str, second: str) -> tuple[str, ...]:
    """(episodes paired, solved only by first, only by second, instances where first solved more seeds, where second
    did) from a committed by_instance.md's pairs table."""
    by_instance = open(os.path.join(ROOT, folder, "by_instance.md")).read()
    cells = r" \| (\d+) \| (\d+) / (\d+) \| [^|]+ \| (\d+) / (\d+) \|"
    row = re.search(rf"^\| {re.escape(first)} / {re.escape(second)}{cells}", by_instance, re.MULTILINE)
    assert row, f"{folder}/by_instance.md pairs no {first} with {second}"
    return row.groups()


def assert_p_as_written(p: str, only_one: str, only_other: str) -> None:
    """The README gives an exact McNemar p to its first significant figure or more: compare it at its own figures."""
    from vp2_eval.by_instance import mcnemar_exact_p

    digits = len(p.replace(".", "").lstrip("0"))
    assert float(p) == float(f"{mcnemar_exact_p(int(only_one), int(only_other)):.{digits}g}"), \
        f"README McNemar p = {p} for {only_one} / {only_other}"
