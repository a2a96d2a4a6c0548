"""vp2-eval's results files and tables: the tables' arithmetic and refusals, and what reading a results file refuses or
repairs, on hand-written records."""
import json
import os

import pytest

from vp2_eval.by_instance import PAIRS_CAPTION
from vp2_eval.results import PROTOCOL_VERSION, ResultsError, append_record, cpu_from_cpuinfo, read_records, repair_tail
from vp2_eval.cli import main
from vp2_eval.tables import TableConfig, build_table, markdown, write_table


def record(model, task, instance, seed, success, version=2, instance_hash=None):
    return {"protocol_version": PROTOCOL_VERSION, "task": task, "instance": instance, "seed": seed,
            "success": success, "final_score": 0.0, "best_score": 0.0, "model": model, "checkpoint_hash": "",
            "config_hash": "h", "task_set_version": version, "instance_hash": instance_hash or f"instance{instance}",
            "package_version": "0"}


def write_jsonl(path, records):
    with open(path, "w") as f:
        f.write("".join(json.dumps(r) + "\n" for r in records))
    return str(path)


def test_table_means_standard_errors_and_normalization_match_hand_computed_values(tmp_path):
    a, b = "vp2/A-v0", "vp2/B-v0"
    # model: task A seed 1: 1/2, seed 2: 2/2 -> 75 ± 25; task B: 0/2, 1/2 -> 25 ± 25
    model = [record("m", a, 0, 1, True), record("m", a, 1, 1, False), record("m", a, 0, 2, True),
             record("m", a, 1, 2, True), record("m", b, 0, 1, False), record("m", b, 1, 1, False),
             record("m", b, 0, 2, True), record("m", b, 1, 2, False)]
    # oracle: A 100 %, B 50 %
    oracle = [record("simulator", t, i, s, t == a or i == 0) for t in (a, b) for i in (0, 1) for s in (1, 2)]
    table = build_table(TableConfig(results=(write_jsonl(tmp_path / "m.jsonl", model),),
                                    normalize_by=write_jsonl(tmp_path / "oracle.jsonl", oracle)))
    tasks = table["models"]["m"]["tasks"]
    assert tasks[a]["success_pct"] == pytest.approx(75.0) and tasks[a]["stderr_pct"] == pytest.approx(25.0)
    assert tasks[b]["success_pct"] == pytest.approx(25.0) and tasks[b]["stderr_pct"] == pytest.approx(25.0)
    # normalized: mean(75 / 100, 25 / 50) = 0.625
    assert table["models"]["m"]["normalized_aggregate"] == pytest.approx(62.5)
    text, paths = write_table(TableConfig(results=(str(tmp_path / "m.jsonl"),),
                                          normalize_by=str(tmp_path / "oracle.jsonl"), out=str(tmp_path / "t")))
    assert "75.00 ± 25.00" in text and "62.50" in text
    assert sorted(os.path.basename(p) for p in paths) == ["eval_info.json", "success.png", "table.csv", "table.md"]
    assert json.load(open(tmp_path / "t" / "eval_info.json"))["models"]["m"]["normalized_aggregate"] == 62.5


def test_tasks_the_oracle_never_solves_or_never_ran_are_left_out_of_the_aggregate_and_named(tmp_path):
    a, b = "vp2/A-v0", "vp2/B-v0"
    model = [record("m", t, 0, s, True) for t in (a, b) for s in (1, 2)]  # solves both
    oracle = [record("simulator", t, 0, s, t == a) for t in (a, b) for s in (1, 2)]  # solves only A
    text, _ = write_table(TableConfig(results=(write_jsonl(tmp_path / "m.jsonl", model),),
                                      normalize_by=write_jsonl(tmp_path / "oracle.jsonl", oracle),
                                      out=str(tmp_path / "t")))
    assert json.load(open(tmp_path / "t" / "eval_info.json"))["models"]["m"]["normalized_aggregate"] == 100.0
    assert text.splitlines()[-1] == "normalized aggregate over the tasks the oracle solves; left out (oracle 0 %): B"
    # a task the oracle never ran is left out too, and named
    with_c = model + [record("m", "vp2/C-v0", 0, s, False) for s in (1, 2)]
    text, _ = write_table(TableConfig(results=(write_jsonl(tmp_path / "m.jsonl", with_c),),
                                      normalize_by=str(tmp_path / "oracle.jsonl"), out=str(tmp_path / "t")))
    assert json.load(open(tmp_path / "t" / "eval_info.json"))["models"]["m"]["normalized_aggregate"] == 100.0
    assert text.splitlines()[-1] == "left out of the normalized aggregate (no oracle results): C"


def test_table_refuses_to_normalize_across_instances_task_set_versions_or_task_files(tmp_path):
    model = write_jsonl(tmp_path / "m.jsonl", [record("m", "vp2/A-v0", 0, 1, True), record("m", "vp2/A-v0", 1, 1, True)])
    other_instances = write_jsonl(tmp_path / "o.jsonl", [record("simulator", "vp2/A-v0", 0, 1, True),
                                                         record("simulator", "vp2/A-v0", 2, 1, True)])
    with pytest.raises(ResultsError, match=r"different instances \(only in m: \[1\]; only in the oracle: \[2\]\)"):
        build_table(TableConfig(results=(model,), normalize_by=other_instances))
    # restricted to the instances both ran, they normalize: the model 1/1 on instance 0, the oracle 1/1
    shared = build_table(TableConfig(results=(model,), normalize_by=other_instances, instances=(0,)))
    assert shared["models"]["m"]["tasks"]["vp2/A-v0"]["instances"] == [0]
    assert shared["models"]["m"]["normalized_aggregate"] == pytest.approx(100.0)
    with pytest.raises(ResultsError, match=r"m.jsonl: no episode records of instances \[5\]"):
        build_table(TableConfig(results=(model,), instances=(5,)))
    other_version = write_jsonl(tmp_path / "v.jsonl", [record("simulator", "vp2/A-v0", i, 1, True, version=1)
                                                       for i in (0, 1)])
    with pytest.raises(ResultsError, match="task-set version 2, the oracle's 1"):
        build_table(TableConfig(results=(model,), normalize_by=other_version))
    # the same indices and version, but instance 1 from a rebuilt task file (another script made its goal)
    rebuilt = write_jsonl(tmp_path / "rebuilt.jsonl", [
        record("simulator", "vp2/A-v0", 0, 1, True), record("simulator", "vp2/A-v0", 1, 1, True, instance_hash="new")])
    with pytest.raises(ResultsError, match=r"instances \[1\] are not the oracle's"):
        build_table(TableConfig(results=(model,), normalize_by=rebuilt))
    assert build_table(TableConfig(results=(model,), normalize_by=rebuilt, instances=(0,)))["models"]["m"][
        "normalized_aggregate"] == pytest.approx(100.0)
    mixed = write_jsonl(tmp_path / "mixed.jsonl", [record("m", "vp2/A-v0", 0, 1, True),
                                                   record("m", "vp2/A-v0", 0, 2, True, instance_hash="new")])
    with pytest.raises(ResultsError, match="instance 0 ran on two different task files"):
        build_table(TableConfig(results=(mixed,)))


def test_results_from_another_protocol_version_and_foreign_lines_are_refused(tmp_path):
    old = dict(record("m", "vp2/A-v0", 0, 1, True), protocol_version=PROTOCOL_VERSION + 1)
    with pytest.raises(ResultsError, match="protocol version"):
        read_records(write_jsonl(tmp_path / "old.jsonl", [old]))
    with pytest.raises(ResultsError, match="line 1 is not a vp2-eval episode record"):
        read_records(write_jsonl(tmp_path / "foreign.jsonl", [{"hello": 1}]))
    unnamed = {k: v for k, v in record("m", "vp2/A-v0", 0, 1, True).items() if k != "instance_hash"}
    with pytest.raises(ResultsError, match="line 1 is from before records named their task instance"):
        read_records(write_jsonl(tmp_path / "unnamed.jsonl", [unnamed]))


def test_a_line_cut_short_is_refused_by_readers_or_named_with_allow_partial_and_cut_away_only_before_an_append(
        tmp_path, capsys):
    path = write_jsonl(tmp_path / "r.jsonl", [record("m", "vp2/A-v0", 0, 1, True), record("m", "vp2/A-v0", 1, 1, True)])
    oracle = write_jsonl(tmp_path / "o.jsonl", [record("s", "vp2/A-v0", 0, 1, True), record("s", "vp2/A-v0", 1, 1, True)])
    with open(path, "a") as f:
        f.write('{"protocol_version": 1, "task": "vp2/A')
    before = open(path).read()
    with pytest.raises(ResultsError, match=r"r.jsonl: line 3 is cut short .*--allow-partial"):
        read_records(path)
    assert main(["table", path, "--normalize-by", oracle, "--out", str(tmp_path / "t")]) == 2
    assert "line 3 is cut short" in capsys.readouterr().err
    assert len(read_records(path, allow_partial=True)) == 2
    table = build_table(TableConfig(results=(path,), normalize_by=oracle, allow_partial=True))
    assert table["skipped_lines"] == [f"{path} line 3"] and "cut short (--allow-partial): " + path in markdown(table)
    assert open(path).read() == before  # a table beside a live run must not touch the file the run appends to
    repair_tail(path)
    append_record(path, record("m", "vp2/A-v0", 0, 2, False))
    assert [r["seed"] for r in read_records(path)] == [1, 1, 2]


def test_appending_after_a_whole_last_record_without_its_newline_keeps_both(tmp_path):
    path = str(tmp_path / "r.jsonl")
    with open(path, "w") as f:
        f.write(json.dumps(record("m", "vp2/A-v0", 0, 1, True)))  # hand-edited: no newline at the end
    repair_tail(path)
    append_record(path, record("m", "vp2/A-v0", 0, 2, False))
    assert [r["seed"] for r in read_records(path)] == [1, 2]


def test_a_table_over_episodes_planned_in_bf16_and_fp32_says_how_many_of_each(tmp_path):
    a = "vp2/A-v0"
    mixed = [record("m", a, i, 1, True) | {"precision": "bf16" if i < 3 else "fp32"} for i in range(4)]
    same = [record("n", a, i, 1, False) | {"precision": "fp32"} for i in range(4)]
    text, _ = write_table(TableConfig(results=(write_jsonl(tmp_path / "m.jsonl", mixed),
                                               write_jsonl(tmp_path / "n.jsonl", same)), out=str(tmp_path / "t")))
    assert text.splitlines()[-1] == "planned in mixed arithmetic (episodes): m bf16 3, fp32 1"
    assert json.load(open(tmp_path / "t" / "eval_info.json"))["models"]["n"]["precision_episodes"] == {"fp32": 4}


@pytest.mark.parametrize("command", [["table"], ["run"], ["report"]])
def test_help_never_shows_an_empty_default(command, capsys):
    from vp2_eval.cli import main

    with pytest.raises(SystemExit):
        main([*command, "--help"])
    out = capsys.readouterr().out
    assert "--out" in out and "(default: )" not in out


def test_instances_given_as_a_range_count_as_listed_and_a_backwards_range_is_refused(tmp_path, capsys):
    from vp2_eval.cli import main

    model = write_jsonl(tmp_path / "m.jsonl", [record("m", "vp2/A-v0", i, 1, i % 2 == 0) for i in range(6)])
    assert main(["table", model, "--instances", "0-2", "5", "--out", str(tmp_path / "range")]) == 0
    assert main(["table", model, "--instances", "0", "1", "2", "5", "--out", str(tmp_path / "listed")]) == 0
    ranged, listed = (json.load(open(tmp_path / name / "eval_info.json")) for name in ("range", "listed"))
    assert ranged == listed and ranged["instances"] == [0, 1, 2, 5]
    with pytest.raises(SystemExit):
        main(["table", model, "--instances", "5-2"])
    assert "argument --instances: range 5-2 is empty: write the low end first (2-5)" in capsys.readouterr().err


def test_a_report_goes_into_a_folder_it_makes_and_carries_the_tables_notes(tmp_path):
    from vp2_eval.report import ReportConfig, build_report

    a, b = "vp2/A-v0", "vp2/B-v0"
    write_jsonl(tmp_path / "m.jsonl", [record("m", t, 0, s, True) for t in (a, b) for s in (1, 2)])
    write_jsonl(tmp_path / "oracle.jsonl", [record("simulator", t, 0, s, t == a) for t in (a, b) for s in (1, 2)])
    page = open(build_report(ReportConfig(results=str(tmp_path), out=str(tmp_path / "new" / "report.html")))).read()
    assert "left out (oracle 0 %): B" in page and "episodes: m 4, simulator 4" in page


def test_the_table_gives_median_seconds_per_episode_and_planning_call_from_the_records_clocks(tmp_path):
    a = "vp2/A-v0"
    planned = [record("m", a, i, 1, False) | {"episode_seconds": e, "planning_call_seconds": c}
               for i, (e, c) in enumerate([(10.0, 1.0), (30.0, 2.0), (20.0, 4.0)])]
    unplanned = [record("random", a, i, 1, False) | {"episode_seconds": 2.0, "planning_call_seconds": 0.0}
                 for i in range(3)]
    text, _ = write_table(TableConfig(results=(write_jsonl(tmp_path / "m.jsonl", planned),
                                               write_jsonl(tmp_path / "r.jsonl", unplanned)), out=str(tmp_path / "t")))
    assert text.splitlines()[-2:] == ["| m | 20.0 / 2.0 |", "| random | 2.0 / - |"]
    rows = open(tmp_path / "t" / "table.csv").read().splitlines()
    assert rows[1].endswith(",20.000,2.000") and rows[2].endswith(",2.000,")
    # clocks from two processors are pooled, and the table says how many episodes each gave
    planned[0]["cpu"] = "AMD EPYC"
    text, _ = write_table(TableConfig(results=(write_jsonl(tmp_path / "m.jsonl", planned),), out=str(tmp_path / "t")))
    assert text.splitlines()[-1] == "clocks pooled over processors (episodes): m AMD EPYC 1, unnamed 2"


def test_by_instance_counts_each_instance_and_pairs_every_two_columns_the_oracles_among_them(tmp_path):
    a, b = "vp2/RoboDesk-PushBlue-v1", "vp2/RobosuitePush-v1"
    # instance 0: m solves A seeds 1, 2 and B seed 1; n solves A seed 1 -> only m 2, only n 0
    # instance 1: m solves nothing; n solves B seed 2 -> only m 0, only n 1
    m = [record("m", a, 0, 1, True), record("m", a, 0, 2, True), record("m", b, 0, 1, True),
         record("m", b, 0, 2, False), record("m", a, 1, 1, False), record("m", b, 1, 2, False)]
    n = [record("n", a, 0, 1, True), record("n", a, 0, 2, False), record("n", b, 0, 1, False),
         record("n", b, 0, 2, False), record("n", a, 1, 1, False), record("n", b, 1, 2, True)]
    oracle = [record("simulator", t, i, s, True) for t in (a, b) for i in (0, 1) for s in (1, 2)]
    text, paths = write_table(TableConfig(results=(write_jsonl(tmp_path / "m.jsonl", m),
                                                   write_jsonl(tmp_path / "n.jsonl", n)),
                                          normalize_by=write_jsonl(tmp_path / "o.jsonl", oracle),
                                          out=str(tmp_path / "t"), by_instance=True))
    rows = open(tmp_path / "t" / "by_instance.md").read().splitlines()
    assert paths[-1] == str(tmp_path / "t" / "by_instance.md") and rows[0] in text
    assert rows[0] == "| instance | m | n | only m / only n | oracle |"
    assert rows[2] == ("| 0 | 3/4 (PushBlue 2, RobosuitePush 1) | 1/4 (PushBlue 1) | 2 / 0 "
                       "| 4/4 (PushBlue 2, RobosuitePush 2) |")
    assert rows[3] == "| 1 | 0/2 | 1/2 (RobosuitePush 1) | 0 / 1 | 4/4 (PushBlue 2, RobosuitePush 2) |"
    assert rows[4].startswith("| all | 3/6 (PushBlue 2, RobosuitePush 1) | 2/6 (PushBlue 1, RobosuitePush 1) | 2 / 1 |")
    # three discordant episodes, the rarer side 1: p = 2 * (C(3,0) + C(3,1)) / 2^3 = 1 (capped); m solves more seeds
    # of A's and B's instance 0, n of B's instance 1; A's instance 1 is a tie and left out. The oracle, given only to
    # normalize by, is paired too: it solves every episode, so it is ahead wherever m or n missed a seed
    assert rows[-2:] == ["", PAIRS_CAPTION], "the pairs table says why a model can solve what the oracle does not"
    assert rows[-7:-2] == ["| pair | episodes both ran | solved by only one | McNemar's exact p | task instances ahead "
                         "| sign test p |", "|---|---|---|---|---|---|",
                         "| m / n | 6 | 2 / 1 | 1.0000 | 2 / 1 | 1.0000 |",
                         "| m / oracle | 6 | 0 / 3 | 0.2500 | 0 / 3 | 0.2500 |",
                         "| n / oracle | 6 | 0 / 4 | 0.1250 | 0 / 3 | 0.2500 |"]


def test_by_instance_pairs_every_two_runs_in_the_order_given(tmp_path):
    task = "vp2/RobosuitePush-v1"
    # m solves seeds 1-2, n seed 1, r none: m / n 1 / 0, m / r 2 / 0, n / r 1 / 0
    runs = {name: [record(name, task, 0, s, s <= solved) for s in (1, 2)] for name, solved in (("m", 2), ("n", 1),
                                                                                               ("r", 0))}
    paths = tuple(write_jsonl(tmp_path / f"{name}.jsonl", rs) for name, rs in runs.items())
    write_table(TableConfig(results=paths, out=str(tmp_path / "t"), by_instance=True))
    rows = open(tmp_path / "t" / "by_instance.md").read().splitlines()
    assert [row.split(" | ")[:3] for row in rows[-5:-2]] == [["| m / n", "2", "1 / 0"], ["| m / r", "2", "2 / 0"],
                                                           ["| n / r", "2", "1 / 0"]]


def test_instances_ahead_counts_an_instance_once_however_many_of_its_seeds_differ():
    from vp2_eval.by_instance import instances_ahead, paired_counts

    task = "vp2/RobosuitePush-v1"
    # instance 0: m solves all three seeds, n none; instance 1: n solves seed 1 only; seed 4 only m ran
    m = [record("m", task, 0, s, True) for s in (1, 2, 3)] + [record("m", task, 1, 1, False),
                                                             record("m", task, 1, 4, True)]
    n = [record("n", task, 0, s, False) for s in (1, 2, 3)] + [record("n", task, 1, 1, True)]
    assert paired_counts(m, n) == (3, 1, 4)
    assert instances_ahead(m, n) == (1, 1)


def test_mcnemar_exact_p_matches_the_binomial_tail():
    from vp2_eval.by_instance import mcnemar_exact_p

    assert mcnemar_exact_p(5, 0) == 2 / 32  # all five discordant episodes on one side
    assert mcnemar_exact_p(0, 0) == 1.0
    assert mcnemar_exact_p(1, 9) == 2 * (1 + 10) / 1024  # C(10,0) + C(10,1) on the rarer side, both tails


def test_the_aggregate_interval_resamples_instances_and_leaves_out_a_task_the_oracle_misses_in_a_draw():
    import numpy as np

    from vp2_eval.aggregate_interval import IntervalConfig, aggregate_draws, aggregate_interval, difference_interval

    a, b = "vp2/A-v0", "vp2/B-v0"
    # one task: the oracle solves both instances, the model instance 0 only; a draw of two instances gives 100 % ({0, 0},
    # probability 1/4), 50 % (one of each, 1/2) or 0 % ({1, 1}, 1/4), so the central 95 % spans 0 to 100
    model = [record("m", a, 0, 1, True), record("m", a, 1, 1, False)]
    oracle = [record("simulator", a, i, 1, True) for i in (0, 1)]
    draws = aggregate_draws(model, oracle, IntervalConfig())
    assert set(np.round(draws, 6)) == {0.0, 50.0, 100.0}
    assert np.mean(draws == 50.0) == pytest.approx(0.5, abs=0.05)
    assert aggregate_interval(model, oracle) == (0.0, 100.0)
    # a second task the oracle solves on instance 1 only and the model on instance 0 only: a draw of {0, 0} has no
    # oracle success on it and counts task A alone (model = oracle there: 100); {1, 1} gives mean(100, 0) = 50; one of
    # each gives B's ratio (1/2) / (1/2) = 1, so 100
    model = [record("m", a, i, 1, True) for i in (0, 1)] + [record("m", b, 0, 1, True), record("m", b, 1, 1, False)]
    oracle = [record("simulator", a, i, 1, True) for i in (0, 1)] + [record("simulator", b, 0, 1, False),
                                                                     record("simulator", b, 1, 1, True)]
    draws = aggregate_draws(model, oracle, IntervalConfig())
    assert set(np.round(draws, 6)) == {50.0, 100.0}
    assert np.mean(draws == 50.0) == pytest.approx(0.25, abs=0.05)
    # the difference of two models uses the same draws: a model against itself differs by exactly 0 in every draw,
    # against one that solves nothing by its own aggregate; models over different instances are not paired
    assert difference_interval(model, model, oracle) == (0.0, 0.0)
    never = [r | {"success": False} for r in model]
    assert difference_interval(model, never, oracle) == aggregate_interval(model, oracle)
    assert difference_interval(model, never[1:], oracle) is None
    # one instance of a task: every draw repeats it, so no interval rather than a falsely certain one
    assert aggregate_interval(model[:2] + model[3:], oracle) is None


def test_the_table_prints_the_aggregate_interval_the_same_on_every_rebuild_and_not_when_told_not_to(tmp_path):
    a = "vp2/A-v0"
    model = [record("m", a, i, s, i == 0) for i in (0, 1, 2) for s in (1, 2)]
    oracle = [record("simulator", a, i, s, i < 2) for i in (0, 1, 2) for s in (1, 2)]
    config = TableConfig(results=(write_jsonl(tmp_path / "m.jsonl", model),),
                         normalize_by=write_jsonl(tmp_path / "oracle.jsonl", oracle), out=str(tmp_path / "t"))
    text, _ = write_table(config)
    first = json.load(open(tmp_path / "t" / "eval_info.json"))["models"]["m"]["normalized_aggregate_interval"]
    assert text.splitlines()[0].endswith("| aggregate (normalized) | 95% interval |")
    assert text.splitlines()[2] == f"| m | 33.33 ± 0.00 | 33.33 | 50.00 | {first[0]:.2f} to {first[1]:.2f} |"
    assert 0.0 <= first[0] < 50.0 < first[1] <= 100.0
    assert write_table(config)[0] == text  # a fixed seed: the same files print the same interval
    # a second model: the first two's difference, over the same resamples, under the table
    never = [r | {"model": "n", "success": False} for r in model]
    text, _ = write_table(TableConfig(results=(*config.results, write_jsonl(tmp_path / "n.jsonl", never)),
                                      normalize_by=config.normalize_by, out=config.out))
    assert f"aggregate of m minus n: 50.00, 95% interval {first[0]:.2f} to {first[1]:.2f} (the same resamples)" in text
    paired = json.load(open(tmp_path / "t" / "eval_info.json"))["aggregate_difference"]
    assert paired["interval"] == pytest.approx(first) and paired["no_interval_because"] is None
    row = open(tmp_path / "t" / "table.csv").read().splitlines()[1].split(",")
    assert [float(v) for v in row[7:9]] == pytest.approx(first, abs=1e-4)
    text, _ = write_table(TableConfig(results=config.results, normalize_by=config.normalize_by, out=config.out,
                                      resamples=0))
    assert "interval" not in text and text.splitlines()[2] == "| m | 33.33 ± 0.00 | 33.33 | 50.00 |"
    with pytest.raises(ValueError, match="resamples: must be >= 0"):
        build_table(TableConfig(results=config.results, resamples=-1))


def test_a_task_left_out_leaves_every_file_and_the_aggregate_and_the_table_says_so(tmp_path):
    push, upright = "vp2/RobosuitePush-v1", "vp2/RoboDesk-UprightBlockOffTable-v1"
    # the oracle solves the upright block once in two episodes, the model too: 100 % of the oracle there, 0 % on push
    model = [record("m", push, 0, s, False) for s in (1, 2)] + [record("m", upright, 0, s, s == 1) for s in (1, 2)]
    oracle = [record("simulator", t, 0, s, s == 1) for t in (push, upright) for s in (1, 2)]
    files = dict(results=(write_jsonl(tmp_path / "m.jsonl", model),),
                 normalize_by=write_jsonl(tmp_path / "oracle.jsonl", oracle), out=str(tmp_path / "t"))
    assert build_table(TableConfig(**files))["models"]["m"]["normalized_aggregate"] == pytest.approx(50.0)
    text, _ = write_table(TableConfig(**files, leave_out=("RoboDesk-UprightBlockOffTable-v1",)))
    table = json.load(open(tmp_path / "t" / "eval_info.json"))
    assert table["tasks"] == [push] and table["models"]["m"]["normalized_aggregate"] == 0.0
    assert "episodes: m 2; left out: RoboDesk-UprightBlockOffTable" in text
    with pytest.raises(ValueError, match="leave-out: unknown suite or task 'Upright'; valid suites: vp2"):
        build_table(TableConfig(**files, leave_out=("Upright",)))


def test_records_tell_apart_processors_that_share_a_model_name():
    zen3 = "processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: 25\nmodel\t\t: 1\nmodel name\t: AMD EPYC\n\n" \
           "processor\t: 1\ncpu family\t: 26\nmodel\t\t: 2\nmodel name\t: other\n"
    zen5 = zen3.replace("25", "26", 1).replace("model\t\t: 1", "model\t\t: 2", 1)
    assert cpu_from_cpuinfo(zen3) == "AMD EPYC (family 25, model 1)"
    assert cpu_from_cpuinfo(zen5) == "AMD EPYC (family 26, model 2)"
    assert cpu_from_cpuinfo("processor\t: 0\nmodel name\t: ARMv8 Processor\n") == "ARMv8 Processor"


def test_a_seed_partway_through_its_instances_counts_by_episode_not_as_a_whole_seed(tmp_path):
    """A campaign that has run seed 1 on two instances and seed 2 on one reports 2 of 3 episodes, not the mean of
    the seeds' rates (100 % and 0 %); with every seed complete the two are the same."""
    partial = [record("m", "vp2/A-v0", 0, 1, True), record("m", "vp2/A-v0", 1, 1, True), record("m", "vp2/A-v0", 0, 2, False)]
    table = build_table(TableConfig(results=(write_jsonl(tmp_path / "p.jsonl", partial),)))
    assert table["models"]["m"]["tasks"]["vp2/A-v0"]["success_pct"] == pytest.approx(200 / 3)
    complete = partial + [record("m", "vp2/A-v0", 1, 2, True)]
    table = build_table(TableConfig(results=(write_jsonl(tmp_path / "c.jsonl", complete),)))
    assert table["models"]["m"]["tasks"]["vp2/A-v0"]["success_pct"] == pytest.approx(75.0)


def test_two_files_of_one_model_are_both_named_by_their_files_in_their_order(tmp_path):
    """A results file whose stem is the other's model name must not replace it (a report folder holding random.jsonl
    and one.jsonl, both of the random model, once showed one row)."""
    first = write_jsonl(tmp_path / "one.jsonl", [record("random", "vp2/A-v0", 0, 1, True)])
    second = write_jsonl(tmp_path / "random.jsonl", [record("random", "vp2/A-v0", 0, 1, False)])
    assert list(build_table(TableConfig(results=(first, second)))["models"]) == ["one", "random"]
