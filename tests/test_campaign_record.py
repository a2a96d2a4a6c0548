"""results/vp2_sampler/CAMPAIGN.md, the campaign's sitting-by-sitting record: its push rows and timing rows are pasted
from scripts under benchmarks/, and the README's minutes an instance are its rows' range."""
import os
import re
import subprocess
import sys

from published import ROOT, results_prose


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
