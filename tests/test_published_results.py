"""The README's published results: each `vp2-eval table` command its results section gives rebuilds the committed
tables from the committed records byte for byte, and the README's own tables and counts carry the same numbers. These
are the first promises a reader checks, and the README's tables are typed by hand."""
import functools
import os
import re
import shlex

from data_gen.task_sets import load_task_file
from published import (ROOT, assert_p_as_written, committed_pair, committed_table, results_prose, results_section,
                       solved_episodes)
from vp2_eval.cli import main
from vp2_eval.suites import task_file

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


def assert_sign_test_as_written(prose_after: str, folder: str) -> None:
    """The next sign test after a paragraph's McNemar p: its instance counts are the committed by_instance.md's."""
    written = re.search(r"by task instance AdaWorld solves more seeds on (\d+), the twin on (\d+): sign test "
                        r"p = ([\d.]+)", prose_after)
    assert written, "the README no longer gives the sign test beside its McNemar p in the sentence this test reads"
    committed = committed_pair(folder, "adaworld", "action-agnostic")[3:]
    assert written.groups()[:2] == committed, f"README: sign test over {written.groups()[:2]} instances"
    assert_p_as_written(written.group(3), *committed)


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
