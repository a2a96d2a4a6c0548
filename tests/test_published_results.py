"""The README's published results: each `vp2-eval table` command its results section gives rebuilds the committed
tables from the committed records byte for byte, and the README's own tables carry the same numbers. These are the
first promises a reader checks, and the README's tables are typed by hand."""
import functools
import json
import os
import re
import shlex
import subprocess
import sys
from types import SimpleNamespace

import pytest

from data_gen.task_sets import load_task_file
from vp2_eval.cli import main
from vp2_eval.tables import normalized_aggregate
from vp2_eval.suites import task_file

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
REBUILT_FILES = ("table.md", "table.csv", "eval_info.json", "by_instance.md")
# the README's names for the table's models and tasks
MODELS = {"random": "random", "simulator oracle": "simulator", "action-agnostic twin": "action-agnostic",
          "AdaWorld": "adaworld", "optical-flow condition": "optical-flow", "discrete condition": "adaworld-discrete"}
TASKS = {"Robosuite push": "vp2/RobosuitePush-v1", "Open slide": "vp2/RoboDesk-OpenSlide-v1",
         "Blue button": "vp2/RoboDesk-PushBlue-v1", "Green button": "vp2/RoboDesk-PushGreen-v1",
         "Red button": "vp2/RoboDesk-PushRed-v1", "Upright block": "vp2/RoboDesk-UprightBlockOffTable-v1"}
# each results table of the README, in order: the folder its columns come from, and where its last column's does
README_TABLES = ({"out": "results/vp2_sampler", "without the upright block": "results/vp2_sampler/five_tasks"},
                 {"out": "results"})


def results_section() -> str:
    text = open(os.path.join(ROOT, "README.md")).read()
    start = text.index("## Results so far")
    return text[start:text.index("\n## ", start + 1)]


def results_prose() -> str:
    """The results section on one line: its sentences break across lines anywhere."""
    return " ".join(results_section().split())


def committed_table(folder: str) -> dict:
    return json.load(open(os.path.join(ROOT, folder, "eval_info.json")))


def expand_braces(word: str) -> list[str]:
    match = re.search(r"\{([^{}]*,[^{}]*)\}", word)
    if not match:
        return [word]
    return [expanded for choice in match.group(1).split(",")
            for expanded in expand_braces(word[:match.start()] + choice + word[match.end():])]


def table_commands(section: str) -> list[list[str]]:
    """Every `vp2-eval table` command of the section: in code blocks (lines joined, comments cut) or inline."""
    joined = re.sub(r"\\\n\s*", " ", section)
    blocks = re.findall(r"```bash\n(.*?)```", joined, re.DOTALL)
    lines = [line.split("  #")[0] for block in blocks for line in block.splitlines()]
    prose = " ".join(re.sub(r"```bash\n.*?```", "", joined, flags=re.DOTALL).split())  # a line may break anywhere
    inline = re.findall(r"`([^`]*vp2-eval table\s[^`]+)`", prose)
    commands = [line for line in lines + inline if re.search(r"vp2-eval table\s", line)]
    return [[word for token in shlex.split(command.split("vp2-eval table", 1)[1]) for word in expand_braces(token)]
            for command in commands]


def test_every_table_command_of_the_readme_rebuilds_the_committed_tables(tmp_path, monkeypatch):
    monkeypatch.chdir(ROOT)
    commands = table_commands(results_section())
    outs = [command[command.index("--out") + 1] for command in commands]
    assert {"results/vp2_sampler", "results/vp2_sampler/five_tasks", "results/vp2_sampler/push",
            "results/vp2_sampler/four_conditions", "results", "results/main_job"} <= set(outs)
    for number, (command, out) in enumerate(zip(commands, outs)):
        rebuilt = tmp_path / str(number)
        command[command.index("--out") + 1] = str(rebuilt)
        assert main(["table", *command]) == 0, command
        for name in REBUILT_FILES:
            if os.path.exists(os.path.join(out, name)):
                assert (rebuilt / name).read_text() == open(os.path.join(out, name)).read(), \
                    f"{out}/{name} is not what the README's command builds from the records: rebuild and commit it"


def markdown_tables(section: str) -> list[list[dict]]:
    tables, rows = [], None
    for line in section.splitlines() + [""]:
        if line.startswith("|") and rows is None:
            header, rows = [cell.strip() for cell in line.strip("|").split("|")], []
        elif line.startswith("|---"):
            continue
        elif line.startswith("|"):
            rows.append(dict(zip(header, (cell.strip() for cell in line.strip("|").split("|")))))
        elif rows is not None:
            tables.append(rows)
            rows = None
    return tables


def cell(table: dict, model: str, column: str) -> str:
    entry = table["models"][model]
    if column == "aggregate":
        interval = entry.get("normalized_aggregate_interval")
        value = f"{entry['normalized_aggregate']:.2f}"
        return value if model == "simulator" or not interval else f"{value} ({interval[0]:.2f}-{interval[1]:.2f})"
    task = entry["tasks"].get(TASKS[column])
    return f"{task['success_pct']:.2f} ± {task['stderr_pct']:.2f}" if task else "-"


@functools.cache
def instances_in_task_file(task: str) -> int:
    return len(load_task_file(task_file(task)))


def test_the_readme_results_tables_carry_the_numbers_of_the_committed_tables():
    section_tables = [rows for rows in markdown_tables(results_section()) if "Robosuite push" in rows[0]]
    assert len(section_tables) == len(README_TABLES)
    for rows, sources in zip(section_tables, README_TABLES):
        tables = {column: committed_table(folder) for column, folder in sources.items()}
        checked = []
        for row in rows:
            label = row["model"].split(" (")[0]
            if label not in MODELS:
                assert label.startswith("paper:"), f"README results row {label!r}: not a model of ours or the paper's"
                continue
            model, table = MODELS[label], tables["out"]
            if "(all instances" in row["model"]:
                for task, entry in table["models"][model]["tasks"].items():
                    in_file = instances_in_task_file(task)
                    assert entry["instances"] == list(range(in_file)), \
                        f"README {label}: all instances, the table {len(entry['instances'])} of {task}'s {in_file}"
            else:
                instances = re.search(r"\(instances (\d+)-(\d+)", row["model"]).groups()
                assert [int(i) for i in instances] == [min(table["instances"]), max(table["instances"])], row["model"]
            for column, value in row.items():
                if column in TASKS:
                    assert value == cell(table, model, column), f"README {label} {column}: {value}"
                elif column.startswith("aggregate"):
                    assert value.replace("**", "") == cell(table, model, "aggregate"), f"README {label} {column}"
                elif column in tables:
                    assert value == cell(tables[column], model, "aggregate"), f"README {label} {column}: {value}"
            checked.append(model)
        assert sorted(checked) == sorted(tables["out"]["models"]), f"README table from {sources['out']}: a row a model"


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


def assert_sign_test_as_written(prose_after: str, folder: str) -> None:
    """The next sign test after a paragraph's McNemar p: its instance counts are the committed by_instance.md's."""
    written = re.search(r"by task instance AdaWorld solves more seeds on (\d+), the twin on (\d+): sign test "
                        r"p = ([\d.]+)", prose_after)
    assert written, "the README no longer gives the sign test beside its McNemar p in the sentence this test reads"
    committed = committed_pair(folder, "adaworld", "action-agnostic")[3:]
    assert written.groups()[:2] == committed, f"README: sign test over {written.groups()[:2]} instances"
    assert_p_as_written(written.group(3), *committed)


def assert_p_as_written(p: str, only_one: str, only_other: str) -> None:
    """The README gives an exact McNemar p to its first significant figure or more: compare it at its own figures."""
    from vp2_eval.by_instance import mcnemar_exact_p

    digits = len(p.replace(".", "").lstrip("0"))
    assert float(p) == float(f"{mcnemar_exact_p(int(only_one), int(only_other)):.{digits}g}"), \
        f"README McNemar p = {p} for {only_one} / {only_other}"


def test_the_readme_counts_of_solved_episodes_and_their_pairing_are_the_committed_tables():
    """The results prose's counts (solved per model, AdaWorld and the twin paired by episode) are typed by hand, like
    the tables."""
    prose = results_prose()
    found = re.search(r"The oracle solves (\d+) of ([\d,]+) episodes, AdaWorld (\d+), the twin (\d+), uniform random "
                      r"actions (\d+); paired by episode, AdaWorld alone solves (\d+) and the twin alone (\d+) "
                      r"\(exact McNemar p = ([\d.]+)", prose)
    assert found, "the README's results section no longer gives its solved counts in the sentence this test reads"
    oracle, episodes, adaworld, twin, random, only_adaworld, only_twin, p = found.groups()
    episodes = episodes.replace(",", "")  # 1,000
    table = committed_table("results/vp2_sampler")
    for label, model, count in (("oracle", "simulator", oracle), ("AdaWorld", "adaworld", adaworld),
                                ("twin", "action-agnostic", twin), ("random", "random", random)):
        assert (int(count), int(episodes)) == solved_episodes(table, model), f"README: {label} solves {count}"
    paired = committed_pair("results/vp2_sampler", "adaworld", "action-agnostic")[:3]
    assert (episodes, only_adaworld, only_twin) == paired, f"README pairs {only_adaworld} / {only_twin}"
    assert_p_as_written(p, only_adaworld, only_twin)
    assert_sign_test_as_written(prose[found.end():], "results/vp2_sampler")
    beyond = re.search(r"the oracle is no upper bound: AdaWorld solves (\d+) episodes it does not, the twin (\d+) ",
                       prose)
    assert beyond, "the README no longer says how many episodes each model solves that the oracle does not"
    for model, count in zip(("adaworld", "action-agnostic"), beyond.groups()):
        assert count == committed_pair("results/vp2_sampler", model, "simulator")[1], f"README: {model} beyond {count}"


def test_the_readme_push_counts_are_the_committed_push_table():
    """The push's own table, the learned models paired on the paper's headline task alone: its counts, like the main
    table's, are typed by hand."""
    prose = results_prose()
    found = re.search(r"over its instances 0-(\d+) \((\d+) episodes a model\) the oracle solves (\d+) \(([\d.]+) %\), "
                      r"AdaWorld (\d+) \(([\d.]+) %\), the twin (\d+) \(([\d.]+) %\), the flow condition (\d+) "
                      r"\(([\d.]+) %\), the discrete condition (\d+) \(([\d.]+) %\), uniform random actions (\d+) "
                      r"\(([\d.]+) %\); paired by episode AdaWorld alone solves (\d+) and the twin alone (\d+) \(exact "
                      r"McNemar p = ([\d.]+)\)", prose)
    assert found, "the README's push paragraph no longer gives its counts in the sentence this test reads"
    last, episodes, *counts, only_adaworld, only_twin, p = found.groups()
    table = committed_table("results/vp2_sampler/push")
    assert table["instances"] == list(range(int(last) + 1)), f"README: push instances 0-{last}"
    in_the_sentence = ("simulator", "adaworld", "action-agnostic", "optical-flow", "adaworld-discrete", "random")
    for n, model in enumerate(in_the_sentence):
        count, percent = counts[2 * n: 2 * n + 2]
        assert (int(count), int(episodes)) == solved_episodes(table, model), f"README: {model} solves {count}"
        push = table["models"][model]["tasks"]["vp2/RobosuitePush-v1"]
        assert percent == f"{push['success_pct']:.2f}", f"README: {model} {percent} %"
    paired = committed_pair("results/vp2_sampler/push", "adaworld", "action-agnostic")[1:3]
    assert (only_adaworld, only_twin) == paired, f"README pairs the push {only_adaworld} / {only_twin}"
    assert_p_as_written(p, only_adaworld, only_twin)
    assert_sign_test_as_written(prose[found.end():], "results/vp2_sampler/push")


def test_the_readme_push_pairings_of_flow_and_discrete_are_the_committed_push_table():
    prose = results_prose()
    found = re.search(r"flow is level with the twin on the push \(flow alone solves (\d+), the twin alone (\d+), "
                      r"p = ([\d.]+)\) and ahead of AdaWorld but not significantly \((\d+) / (\d+), p = ([\d.]+)\), "
                      r"while the discrete condition falls behind flow \((\d+) / (\d+), p = ([\d.]+)\) and the twin "
                      r"\((\d+) / (\d+), p = ([\d.]+);", prose)
    assert found, "the README's push paragraph no longer pairs flow and discrete in the sentence this test reads"
    # by_instance.md names each pair once, in the table's file order; the README gives each the other way round
    pairs = (("action-agnostic", "optical-flow"), ("adaworld", "optical-flow"), ("optical-flow", "adaworld-discrete"),
             ("action-agnostic", "adaworld-discrete"))
    for n, (first, second) in enumerate(pairs):
        only_second, only_first, p = found.groups()[3 * n: 3 * n + 3]
        committed = committed_pair("results/vp2_sampler/push", first, second)[1:3]
        assert (only_first, only_second) == committed, f"README pairs the push's {first} / {second}"
        assert_p_as_written(p, only_first, only_second)


def test_the_campaign_push_rows_are_what_the_task_file_and_the_records_say():
    """CAMPAIGN.md's push rows (objects, reach, seeds solved, objects knocked off), its reach check and its
    nearer / farther table are pasted from benchmarks/push_instances.py: a re-run record or a retyped number would
    otherwise go unnoticed (a miscounted group once did)."""
    section = campaign_section("## The push past instance 29")
    rows = instance_rows(section)
    instances = [row.split("|")[1].strip() for row in rows]
    assert instances, "CAMPAIGN.md's push section no longer has its one-row-per-instance table"
    flat = " ".join(section.split())
    assert f"push_instances.py --instances {instances[0]}-{instances[-1]}`" in flat, "the rows' command names them"
    for committed, computed in zip(rows, benchmark_lines("push_instances.py", "--instances", *instances), strict=True):
        assert committed == computed
    for shown in ("--moves", "--reach"):
        command = re.search(rf"push_instances.py\s+(--instances\s+[\d-]+\s+{shown})`", section)
        assert command, f"CAMPAIGN.md's push section no longer gives its {shown} command"
        printed = " ".join(" ".join(benchmark_lines("push_instances.py", *command.group(1).split())).split())
        assert printed in flat, f"CAMPAIGN.md's {shown} output is not {printed}"


def test_the_campaign_flow_and_discrete_timings_are_what_the_records_say():
    """CAMPAIGN.md's flow and discrete rows (precision, minutes, planning calls per task) are pasted from
    benchmarks/campaign_timings.py, so each instance's timings are its records', not retyped."""
    section = campaign_section("## The flow and discrete conditions")
    command = re.search(r"`\.venv/bin/python benchmarks/campaign_timings\.py ([^`]+)`", " ".join(section.split()))
    assert command, "CAMPAIGN.md's flow and discrete section no longer gives the command its rows come from"
    table = [line for line in section.splitlines() if line.startswith("|")]
    assert table == benchmark_lines("campaign_timings.py", *command.group(1).split())


def test_the_readme_minutes_an_instance_of_flow_and_discrete_are_the_campaign_rows():
    """The README sums CAMPAIGN.md's flow and discrete rows as a range of minutes per precision, the push-only
    instances past 29 apart: each instance took about the larger of its two conditions' minutes, and a slower instance
    must widen the range the README gives."""
    section = campaign_section("## The flow and discrete conditions")
    larger = {}
    for row in instance_rows(section):
        precision, minutes, _, slide_calls = (cell.strip() for cell in row.split("|")[3:7])
        push_only = slide_calls == "-"
        larger.setdefault((precision, push_only), []).append(max(int(m) for m in minutes.split(" / ")))
    prose = results_prose()
    for (precision, push_only), minutes in larger.items():
        where = "only the push has instances, " if push_only else "side by side, .*?"
        written = re.search(rf"{where}(\d+(?:-\d+)?)(?: minutes an instance)? in {precision}\b", prose)
        scope = "a push-only instance" if push_only else "an instance"
        assert written, f"the README no longer gives the flow and discrete minutes {scope} in {precision}"
        span = f"{min(minutes)}-{max(minutes)}" if min(minutes) != max(minutes) else str(min(minutes))
        assert written.group(1) == span, f"README: {precision} {written.group(0)}"


def campaign_section(heading: str) -> str:
    """CAMPAIGN.md from a section's heading to the next one (or the end)."""
    campaign = open(os.path.join(ROOT, "results/vp2_sampler/CAMPAIGN.md")).read()
    return campaign[campaign.index(heading):].split("\n## ")[0]


def instance_rows(section: str) -> list[str]:
    """A CAMPAIGN.md section's table rows that start with an instance number (not its header or rule)."""
    return re.findall(r"^\| \d+ \|.*\|$", section, flags=re.MULTILINE)


def benchmark_lines(script: str, *arguments: str) -> list[str]:
    """What a script under benchmarks/ prints, line by line: CAMPAIGN.md's rows are pasted from it."""
    run = subprocess.run([sys.executable, os.path.join(ROOT, "benchmarks", script), *arguments],
                         capture_output=True, text=True, check=True, cwd=ROOT)
    return run.stdout.splitlines()


NUMBER_WORDS = ("no", "one", "two", "three", "four", "five", "six")
# the README's four-conditions paragraph names its models in this order
FOUR_CONDITIONS = ("optical-flow", "adaworld", "adaworld-discrete", "action-agnostic")

# the results prose's short names for tasks, in its solved-by-task parentheses
PROSE_TASKS = {"push": "vp2/RobosuitePush-v1", "slide": "vp2/RoboDesk-OpenSlide-v1", "blue": "vp2/RoboDesk-PushBlue-v1",
               "green": "vp2/RoboDesk-PushGreen-v1", "red": "vp2/RoboDesk-PushRed-v1",
               "upright": "vp2/RoboDesk-UprightBlockOffTable-v1"}


def test_the_readme_four_conditions_counts_and_aggregates_are_the_committed_table():
    prose = results_prose()
    solved = r"(\d+) \(([a-z\d, ]+)\)"
    found = re.search(rf"the flow condition solves {solved}, AdaWorld {solved}, the discrete one {solved} and the twin "
                      rf"{solved}, the oracle (\d+); normalized over the \w+ tasks the oracle solves there, ([\d.]+), "
                      r"([\d.]+), ([\d.]+) and ([\d.]+) \(95% intervals ([\d.-]+), ([\d.-]+), ([\d.-]+) and ([\d.-]+):"
                      r".*?flow minus AdaWorld (-?[\d.]+), (-?[\d.]+) to (-?[\d.]+)\)", prose)
    assert found, "the README's four-conditions paragraph no longer reads the way this test parses it"
    values = found.groups()
    table = committed_table("results/vp2_sampler/four_conditions")
    oracle_solves = [task for task, t in table["models"]["simulator"]["tasks"].items() if t["success_pct"] > 0]
    tasks_word = re.search(r"normalized over the (\w+) tasks the oracle solves there", prose).group(1)
    assert tasks_word == NUMBER_WORDS[len(oracle_solves)], f"README: the oracle solves {len(oracle_solves)} tasks"
    for n, model in enumerate(FOUR_CONDITIONS):
        total, by_task = values[2 * n: 2 * n + 2]
        by_id = solved_by_task(table, model)
        counts = {name: by_id[task] for name, task in PROSE_TASKS.items()}
        assert int(total) == solved_episodes(table, model)[0], f"README: {model} solves {total}"
        assert by_task == ", ".join(f"{name} {c}" for name, c in counts.items() if c), f"README: {model} {by_task}"
        entry = table["models"][model]
        assert values[9 + n] == f"{entry['normalized_aggregate']:.2f}", f"README: {model} {values[9 + n]}"
        assert values[13 + n] == "-".join(f"{v:.2f}" for v in entry["normalized_aggregate_interval"]), model
    assert int(values[8]) == solved_episodes(table, "simulator")[0], f"README: the oracle solves {values[8]}"
    difference = table["aggregate_difference"]
    assert difference["models"] == ["optical-flow", "adaworld"]
    assert values[17:] == tuple(f"{v:.2f}" for v in (difference["difference"], *difference["interval"]))


def test_the_readme_four_conditions_aggregates_without_the_thinnest_task_are_the_committed_table():
    """Where the oracle solves a task only a few times, one episode there swings a normalized aggregate: the README
    gives the four aggregates without that task too, and they are the committed table's ratios without it."""
    found = re.search(r"without the (\w+) \w+ the four would be (\d+\.\d+), (\d+\.\d+), (\d+\.\d+) and (\d+\.\d+)",
                      results_prose())
    assert found, "the README no longer gives the four-conditions aggregates without the task the oracle rarely solves"
    left_out = PROSE_TASKS[found.group(1)]
    table = committed_table("results/vp2_sampler/four_conditions")

    def stats(model: str) -> dict[str, SimpleNamespace]:
        """A model's committed per-task figures, as the TaskStats fields normalized_aggregate reads."""
        return {task: SimpleNamespace(**t) for task, t in table["models"][model]["tasks"].items() if task != left_out}

    for written, model in zip(found.groups()[1:], FOUR_CONDITIONS, strict=True):
        aggregate = normalized_aggregate(stats(model), stats("simulator"))
        assert written == f"{aggregate:.2f}", f"README: {model} without {left_out} {written}"


def test_the_readme_four_conditions_ranking_is_what_their_pairings_say():
    """The README reads the pairings as a ranking: flow and AdaWorld not told apart (exact McNemar p at least 0.05 by
    episode), each ahead of the discrete condition and the twin (p below 0.05, and more episodes only it solved). More
    instances can overturn that, and then the sentence must change."""
    from vp2_eval.by_instance import mcnemar_exact_p

    found = re.search(r"flow and AdaWorld are not told apart \(p = ([\d.]+) by episode\) and each beats the discrete "
                      r"condition and the twin", results_prose())
    assert found, "the README no longer ranks the four conditions in the sentence this test reads"
    folder = "results/vp2_sampler/four_conditions"
    _, only_flow, only_adaworld, *_ = committed_pair(folder, "optical-flow", "adaworld")
    assert_p_as_written(found.group(1), only_flow, only_adaworld)
    assert mcnemar_exact_p(int(only_flow), int(only_adaworld)) >= 0.05
    for first in FOUR_CONDITIONS[:2]:  # flow and AdaWorld, each against the discrete condition and the twin
        for second in FOUR_CONDITIONS[2:]:
            _, only_first, only_second, *_ = committed_pair(folder, first, second)
            assert int(only_first) > int(only_second), f"{first} / {second}: {only_first} / {only_second}"
            assert mcnemar_exact_p(int(only_first), int(only_second)) < 0.05, f"{first} / {second}"


def test_the_readme_four_conditions_pairings_are_the_committed_by_instance_md():
    """Five pairs, by episode (McNemar) and by task instance (sign test), each typed by hand from the pairs table."""
    prose = results_prose()
    count = r"(\d+) / (\d+) \(p = ([\d.]+)\)"
    by_episode = re.search(rf"flow alone solves (\d+) and AdaWorld alone (\d+) \(exact McNemar p = ([\d.]+),.*?flow "
                           rf"against the discrete condition {count}, AdaWorld against the discrete condition {count}, "
                           rf"flow against the twin {count}, AdaWorld against the twin {count};", prose)
    ahead = r"(\d+) to (\d+) \(p = ([\d.]+)\)"
    by_instance = re.search(rf"flow leads AdaWorld on (\d+) instances to (\d+) \(p = ([\d.]+)\), flow the discrete "
                            rf"condition {ahead}, AdaWorld the discrete condition {ahead}, flow the twin {ahead}, "
                            rf"AdaWorld the twin {ahead}\.", prose)
    assert by_episode and by_instance, "the README's four-conditions pairings no longer read the way this test parses"
    pairs = [("optical-flow", "adaworld"), ("optical-flow", "adaworld-discrete"), ("adaworld", "adaworld-discrete"),
             ("optical-flow", "action-agnostic"), ("adaworld", "action-agnostic")]
    for n, (first, second) in enumerate(pairs):
        committed = committed_pair("results/vp2_sampler/four_conditions", first, second)
        for written, counts in ((by_episode, committed[1:3]), (by_instance, committed[3:])):
            only_first, only_second, p = written.groups()[3 * n: 3 * n + 3]
            assert (only_first, only_second) == counts, f"README: {first} / {second} {only_first} / {only_second}"
            assert_p_as_written(p, only_first, only_second)
