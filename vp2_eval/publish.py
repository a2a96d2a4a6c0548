"""``vp2-eval publish``: every published results table regenerated from its records, and every document region that
shows one, so that no number in prose is typed by hand.

The manifest (``results/manifest.toml``, paths relative to the repository root) lists:
- ``[[table]]``: a name, its results files, its other ``vp2-eval table`` options, and its output folder;
- ``[[published]]``: a row of someone else's figures (a paper's), by short task name, with its source;
- ``[[region]]``: a document, a region name, and what fills it: a table's success table (with published rows under
  it), or the output of a command (a benchmark script that prints a table).
A region is the text between ``<!-- publish:NAME -->`` and ``<!-- /publish:NAME -->``. ``--check`` writes nothing and
fails, naming each file or region, where anything committed differs from what the records give.
"""
from __future__ import annotations

import argparse
import filecmp
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import tomllib
from dataclasses import dataclass, field

# files of a table folder that must be what the records give (the chart is rewritten, not compared: its bytes follow
# the matplotlib version)
CHECKED_FILES = ("table.md", "table.csv", "eval_info.json", "by_instance.md")


class PublishError(ValueError):
    """A manifest or document that cannot be published as it is: one line naming the entry and what is wrong."""


@dataclass(frozen=True)
class PublishConfig:
    """Regenerate every published table (results/manifest.toml) and the README and docs regions that show them."""

    manifest: str = field(default="results/manifest.toml", metadata={"help": "the manifest of published tables"})
    check: bool = field(default=False, metadata={
        "help": "write nothing; exit 1 naming every table file or document region that differs from what the "
                "records give"})


@dataclass(frozen=True)
class TableEntry:
    name: str
    results: tuple[str, ...]
    out: str
    options: str = ""


@dataclass(frozen=True)
class PublishedRow:
    name: str
    label: str
    source: str
    values: dict
    aggregate: float | None = None


@dataclass(frozen=True)
class Region:
    document: str
    name: str
    table: str = ""
    published: tuple[str, ...] = ()
    command: str = ""
    before: str = ""  # fixed text above a command's output (a table header the command does not print)


@dataclass(frozen=True)
class Manifest:
    tables: dict[str, TableEntry]
    published: dict[str, PublishedRow]
    regions: tuple[Region, ...]


def _entries(data: dict, key: str, kind, path: str) -> list:
    entries = []
    for number, entry in enumerate(data.get(key, []), start=1):
        try:
            entries.append(kind(**{k: tuple(v) if isinstance(v, list) else v for k, v in entry.items()}))
        except TypeError as error:
            raise PublishError(f"{path}: [[{key}]] number {number}: {error}") from None
    return entries


def load_manifest(path: str) -> Manifest:
    if not os.path.isfile(path):
        raise PublishError(f"manifest: no such file {path}")
    with open(path, "rb") as f:
        try:
            data = tomllib.load(f)
        except tomllib.TOMLDecodeError as error:
            raise PublishError(f"manifest {path}: {error}") from None
    unknown = sorted(set(data) - {"table", "published", "region"})
    if unknown:
        raise PublishError(f"manifest {path}: unknown section {unknown[0]!r}; valid: table, published, region")
    tables = {t.name: t for t in _entries(data, "table", TableEntry, path)}
    published = {p.name: p for p in _entries(data, "published", PublishedRow, path)}
    regions = tuple(_entries(data, "region", Region, path))
    for region in regions:
        where = f"manifest {path}: region {region.name!r} of {region.document}"
        if bool(region.table) == bool(region.command):
            raise PublishError(f"{where}: give exactly one of table or command")
        if region.table and region.table not in tables:
            raise PublishError(f"{where}: no [[table]] named {region.table!r}; valid: {', '.join(tables)}")
        for name in region.published:
            if name not in published:
                raise PublishError(f"{where}: no [[published]] row named {name!r}; valid: {', '.join(published)}")
    return Manifest(tables, published, regions)


def build_table_folder(entry: TableEntry, folder: str) -> None:
    """What ``vp2-eval table RESULTS OPTIONS --out folder`` writes."""
    from sim_envs.cli import add_config_arguments, config_from_arguments

    from vp2_eval.tables import TableConfig, write_table

    class Parser(argparse.ArgumentParser):
        def error(self, message):
            raise PublishError(f"manifest table {entry.name}: {message}")

    parser = Parser(prog=f"vp2-eval table (manifest table {entry.name})")
    add_config_arguments(parser, TableConfig, positional=("results",))
    words = [*entry.results, *shlex.split(entry.options)]
    if "--out" in words:
        raise PublishError(f"manifest table {entry.name}: give the folder as out, not --out in options")
    write_table(config_from_arguments(TableConfig, parser.parse_args([*words, "--out", folder])))


def success_table(table_md: str) -> list[str]:
    """The first block of a table.md: its success table."""
    return table_md.split("\n\n", 1)[0].strip().splitlines()


def published_line(header: list[str], row: PublishedRow) -> str:
    cells = [row.label]
    for column in header[1:]:
        if column in row.values:
            cells.append(f"{row.values[column]:.2f}")
        elif column == "aggregate (normalized)" and row.aggregate is not None:
            cells.append(f"{row.aggregate:.2f}")
        else:
            cells.append("-")
    return "| " + " | ".join(cells) + " |"


def region_text(region: Region, manifest: Manifest, built: dict[str, str]) -> str:
    """The region's generated content: the table and a line saying where it comes from."""
    if region.command:
        words = shlex.split(region.command)
        if words[0].endswith(".py"):
            words = [sys.executable, *words]
        done = subprocess.run(words, capture_output=True, text=True)
        if done.returncode != 0:
            tail = (done.stderr.strip().splitlines() or ["no output"])[-1]
            raise PublishError(f"region {region.name} of {region.document}: `{region.command}` failed: {tail}")
        before = region.before.strip() + "\n" if region.before else ""
        return before + done.stdout.strip() + f"\n\n<sub>generated by `vp2-eval publish`: `{region.command}`</sub>"
    entry = manifest.tables[region.table]
    lines = success_table(open(os.path.join(built[region.table], "table.md")).read())
    header = [cell.strip() for cell in lines[0].strip("|").split("|")]
    rows = [manifest.published[name] for name in region.published]
    lines += [published_line(header, row) for row in rows]
    by_source: dict[str, list[str]] = {}
    for row in rows:
        by_source.setdefault(row.source, []).append(row.label)
    sources = "; ".join(f"{', '.join(labels)}: {source}" for source, labels in by_source.items())
    return ("\n".join(lines) + f"\n\n<sub>generated by `vp2-eval publish` from `{entry.out}/table.md` (manifest table "
            f"`{entry.name}`)" + (f"; {sources}" if sources else "") + "</sub>")


def marked(name: str) -> re.Pattern:
    return re.compile(rf"(<!-- publish:{re.escape(name)} -->)(.*?)(<!-- /publish:{re.escape(name)} -->)", re.DOTALL)


def region_content(text: str, document: str, name: str) -> str:
    found = marked(name).search(text)
    if not found:
        raise PublishError(f"{document}: no region {name!r} (mark it with <!-- publish:{name} --> and "
                           f"<!-- /publish:{name} -->)")
    return found.group(2).strip("\n")


def rewrite_regions(text: str, document: str, contents: dict[str, str]) -> str:
    for name, content in contents.items():
        region_content(text, document, name)
        text = marked(name).sub(lambda m: f"{m.group(1)}\n{content}\n{m.group(3)}", text, count=1)
    return text


def publish(config: PublishConfig) -> list[str]:
    """Regenerate (or, with ``check``, compare) everything the manifest lists. Returns the differences found (with
    ``check``) or the paths rewritten."""
    from sim_envs.files import write_text_atomically

    manifest = load_manifest(config.manifest)
    for region in manifest.regions:
        if not os.path.isfile(region.document):
            raise PublishError(f"manifest region {region.name!r}: no such document {region.document}")
    changed = []
    with tempfile.TemporaryDirectory(prefix="vp2-publish-") as scratch:
        built = {}
        for name, entry in manifest.tables.items():
            built[name] = os.path.join(scratch, name)
            build_table_folder(entry, built[name])
            for file in sorted(os.listdir(built[name])):
                target = os.path.join(entry.out, file)
                if file in CHECKED_FILES and not (os.path.isfile(target)
                                                  and filecmp.cmp(target, os.path.join(built[name], file), False)):
                    changed.append(target)
                if not config.check and (file in CHECKED_FILES or file.endswith(".png")):
                    os.makedirs(entry.out, exist_ok=True)
                    shutil.copyfile(os.path.join(built[name], file), target + ".tmp")
                    os.replace(target + ".tmp", target)
        by_document: dict[str, dict[str, str]] = {}
        for region in manifest.regions:
            by_document.setdefault(region.document, {})[region.name] = region_text(region, manifest, built)
        for document, contents in by_document.items():
            text = open(document).read()
            new = rewrite_regions(text, document, contents)  # refuses a document without one of its regions
            for name, content in contents.items():
                if region_content(text, document, name) != content:
                    changed.append(f"{document} (region {name})")
            if new != text and not config.check:
                write_text_atomically(document, new)
    return changed


def main(config: PublishConfig) -> int:
    changed = publish(config)
    if config.check:
        for item in changed:
            print(f"differs from what the records give: {item}")
        print("publish --check: " + (f"{len(changed)} differ; run vp2-eval publish and commit" if changed
                                     else "every published table and region is what its records give"))
        return 1 if changed else 0
    print("rewrote " + (", ".join(changed) if changed else "nothing: everything was up to date"))
    return 0
