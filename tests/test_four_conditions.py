"""The README's four-conditions paragraph (flow, AdaWorld, the discrete condition, the twin): its counts, aggregates,
pairings and the ranking it reads from them are `results/vp2_sampler/four_conditions/`'s, typed by hand."""
import re
from types import SimpleNamespace

from published import (assert_p_as_written, committed_pair, committed_table, results_prose, solved_by_task,
                       solved_episodes)
from vp2_eval.tables import normalized_aggregate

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
