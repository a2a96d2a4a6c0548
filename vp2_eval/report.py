"""``vp2-eval report results/ --out report.html``: one self-contained page (images inline as data URIs, nothing
fetched) with the success table, the bar chart and, per task and model, the GIFs of its best and worst episode
(executed | predicted | goal) that ``vp2-eval run`` keeps beside each results file.

The page checks its own images once loaded and writes the count into ``#image-check`` (the test reads it through
headless Chromium), so a broken image is a visible line, not a silent gap.
"""
from __future__ import annotations

import base64
import glob
import html
import io
import json
import os
from dataclasses import dataclass, field

from vp2_eval.extremes import episodes_folder, gif_name
from vp2_eval.results import ResultsError, read_records
from vp2_eval.success_stats import short_task
from vp2_eval.tables import TableConfig, bar_chart, build_table, interval_text, table_notes

ORACLE_FILE = "oracle.jsonl"


@dataclass(frozen=True)
class ReportConfig:
    """Write one self-contained HTML page of a results folder: tables, bar chart, best and worst episodes."""

    results: str = field(default="results", metadata={"help": "folder of results files (*.jsonl)"})
    normalize_by: str = field(default="", metadata={
        "help": f"the oracle's results file (default: {ORACLE_FILE} in the folder, when there)"})
    out: str = field(default="report.html", metadata={"help": "the HTML file to write"})
    instances: tuple[int, ...] = field(default=(), metadata={
        "help": "count only these instance indices of each task (as vp2-eval table; default: all)"})


def data_uri(path_or_bytes, mime: str) -> str:
    data = path_or_bytes if isinstance(path_or_bytes, bytes) else open(path_or_bytes, "rb").read()
    return f"data:{mime};base64,{base64.b64encode(data).decode()}"


def _table_html(table: dict) -> str:
    tasks, normalized = table["tasks"], bool(table["normalized_by"])
    head = "".join(f"<th>{html.escape(short_task(t))}</th>" for t in tasks)
    rows = []
    for name, model in table["models"].items():
        cells = []
        for task in tasks:
            s, seconds = model["tasks"].get(task), model["median_seconds"].get(task)
            took = f", median {seconds['episode']:.0f} s" if seconds else ""
            count = f"{s['episodes']} episode{'' if s['episodes'] == 1 else 's'}" if s else ""
            cells.append(f"<td>{s['success_pct']:.2f} ± {s['stderr_pct']:.2f}<br><small>{count}"
                         f"{took}</small></td>" if s else "<td>-</td>")
        aggregate = model["normalized_aggregate"]
        interval = model["normalized_aggregate_interval"]
        spread = "" if interval is None else f"<br><small>95%: {interval_text(interval)}</small>"
        extra = f"<td>{'-' if aggregate is None else f'{aggregate:.2f}'}{spread}</td>" if normalized else ""
        rows.append(f"<tr><th>{html.escape(name)}</th>{''.join(cells)}<td>{model['mean_success_pct']:.2f}</td>"
                    f"{extra}</tr>")
    extra_head = "<th>aggregate (normalized)</th>" if normalized else ""
    return (f"<table><tr><th>model</th>{head}<th>mean success %</th>{extra_head}</tr>{''.join(rows)}</table>"
            + "".join(f"<p><small>{html.escape(note)}</small></p>" for note in table_notes(table)))


def _episodes_html(results_files: list[str], tasks: list[str]) -> str:
    sections = []
    for path in results_files:
        records = read_records(path)
        model = records[0]["model"] if records else os.path.basename(path)
        folder = episodes_folder(path)
        index_path = os.path.join(folder, "index.json")
        index = json.load(open(index_path)) if os.path.exists(index_path) else {}
        cells = []
        for task in tasks:
            kept = index.get(task, {})
            # one episode of a task (or its best also its worst): one GIF, not the same one twice
            only = [key for key in ("best", "worst") if key in kept]
            same = len(only) == 2 and all(kept["best"].get(k) == kept["worst"].get(k) for k in ("instance", "seed"))
            for which in ("best",) if same else ("best", "worst"):
                gif = os.path.join(folder, gif_name(task, which))
                shown = kept.get(which)
                if shown is None or not os.path.exists(gif):
                    continue
                label = "its only episode" if same else which
                caption = (f"{short_task(task)}, {label}: instance {shown['instance']} seed {shown['seed']}, "
                           f"{'solved' if shown['success'] else 'unsolved'}, best score {shown['best_score']:.3f}")
                cells.append(f"<figure><img src=\"{data_uri(gif, 'image/gif')}\" alt=\"{html.escape(caption)}\">"
                             f"<figcaption>{html.escape(caption)}</figcaption></figure>")
        body = "".join(cells) or ("<p>no episode GIFs kept for this run (they are written by <code>vp2-eval run"
                                  "</code> beside its results file)</p>")
        sections.append(f"<h3>{html.escape(model)} <small>({html.escape(os.path.basename(path))})</small></h3>"
                        f"<div class=\"episodes\">{body}</div>")
    return "".join(sections)


CHECK_SCRIPT = """<script>
window.addEventListener('load', function () {
  var images = Array.prototype.slice.call(document.images);
  var loaded = images.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length;
  document.getElementById('image-check').textContent = 'images loaded: ' + loaded + ' of ' + images.length;
});
</script>"""

STYLE = """<style>
body { font-family: sans-serif; margin: 2em; }
table { border-collapse: collapse; } td, th { border: 1px solid #ccc; padding: 4px 8px; text-align: center; }
figure { display: inline-block; margin: 0.5em; } figcaption { font-size: 0.8em; max-width: 384px; }
</style>"""


def in_table_order(files: list[str], folder: str) -> list[str]:
    """The files in the row order of the folder's own ``vp2-eval table`` (its eval_info.json), so the page's rows,
    sections and paired difference read as table.md does; files it does not name follow, alphabetically."""
    info = os.path.join(folder, "eval_info.json")
    if not os.path.exists(info):
        return files
    order = list(json.load(open(info)).get("models", {}))
    names = {}
    for path in files:
        records = read_records(path)
        names[path] = records[0]["model"] if records else ""
    return sorted(files, key=lambda p: order.index(names[p]) if names[p] in order else len(order))


def build_report(config: ReportConfig) -> str:
    from sim_envs.files import write_atomically

    files = sorted(glob.glob(os.path.join(config.results, "*.jsonl")))
    if not files:
        raise ValueError(f"results: no *.jsonl results files in {config.results!r}")
    files = in_table_order(files, config.results)
    oracle = config.normalize_by or os.path.join(config.results, ORACLE_FILE)
    if not os.path.exists(oracle):
        if config.normalize_by:
            raise ValueError(f"normalize-by file {config.normalize_by!r} does not exist")
        oracle = ""
    note = f"normalized by {html.escape(oracle)}" if oracle else "no oracle results: not normalized"
    try:
        table = build_table(TableConfig(results=tuple(files), normalize_by=oracle, instances=config.instances))
    except ResultsError as refused:  # e.g. a run on other instances than the oracle's: show it, unnormalized
        table = build_table(TableConfig(results=tuple(files), instances=config.instances))
        note = f"not normalized: {html.escape(str(refused))}"
    os.makedirs(os.path.dirname(os.path.abspath(config.out)) or ".", exist_ok=True)
    chart = io.BytesIO()
    chart_path = config.out + ".chart.png"
    bar_chart(table, chart_path)
    with open(chart_path, "rb") as f:
        chart.write(f.read())
    os.unlink(chart_path)
    page = (f"<!DOCTYPE html><html><head><meta charset=\"utf-8\"><title>vp2-eval report</title>{STYLE}</head><body>"
            f"<h1>VP² results</h1><p>{len(files)} results files in {html.escape(config.results)}; {note}</p>"
            f"<p id=\"image-check\">images not checked</p>"
            f"<h2>Success</h2>{_table_html(table)}"
            f"<img src=\"{data_uri(chart.getvalue(), 'image/png')}\" alt=\"success per task and model\">"
            f"<h2>Best and worst episodes</h2><p>each GIF: executed | predicted by the chosen plan | goal</p>"
            f"{_episodes_html(files, table['tasks'])}{CHECK_SCRIPT}</body></html>")

    def write(tmp: str) -> None:
        with open(tmp, "w") as f:
            f.write(page)
    write_atomically(config.out, write)
    os.chmod(config.out, 0o644)  # a page to share: readable by others, unlike the temporary file it was
    return config.out
