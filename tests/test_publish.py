"""Published results and the docs site: every committed table and document region is what its records give
(`vp2-eval publish --check`), an edited number is caught and rewritten, and the mkdocs site builds with nothing
broken."""
import os
import shutil
import subprocess
import sys

import pytest

from vp2_eval.cli import main

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

SMALL_MANIFEST = """
[[table]]
name = "main_job"
results = ["results/main_job/oracle.jsonl", "results/main_job/adaworld.jsonl"]
options = "--normalize-by results/main_job/oracle.jsonl"
out = "out/main_job"

[[published]]
name = "paper"
label = "paper: AdaWorld"
source = "AdaWorld (ICML 2025)"
values = { RobosuitePush = 63.50 }
aggregate = 21.54

[[region]]
document = "NOTES.md"
name = "table"
table = "main_job"
published = ["paper"]
"""


def test_every_published_table_and_region_is_what_its_records_give(monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    assert main(["publish", "--check"]) == 0, capsys.readouterr().out


@pytest.fixture
def small_project(tmp_path, monkeypatch):
    (tmp_path / "results").mkdir()
    shutil.copytree(os.path.join(ROOT, "results", "main_job"), tmp_path / "results" / "main_job")
    (tmp_path / "results" / "manifest.toml").write_text(SMALL_MANIFEST)
    (tmp_path / "NOTES.md").write_text("# Notes\n\n<!-- publish:table -->\n<!-- /publish:table -->\n\nThe end.\n")
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_publish_writes_the_tables_and_regions_and_check_catches_an_edited_number(small_project, capsys):
    assert main(["publish", "--check"]) == 1  # nothing written yet: the table folder and the region are missing
    assert main(["publish"]) == 0
    notes = (small_project / "NOTES.md").read_text()
    table = (small_project / "out" / "main_job" / "table.md").read_text()
    assert table.split("\n\n")[0] in notes and "| paper: AdaWorld | 63.50 |" in notes and notes.endswith("The end.\n")
    assert main(["publish", "--check"]) == 0
    capsys.readouterr()
    edited = notes.replace("| 100.00 |", "| 99.00 |", 1)
    assert edited != notes
    (small_project / "NOTES.md").write_text(edited)
    assert main(["publish", "--check"]) == 1
    assert "differs from what the records give: NOTES.md (region table)" in capsys.readouterr().out
    assert (small_project / "NOTES.md").read_text() == edited  # --check writes nothing
    assert main(["publish"]) == 0 and (small_project / "NOTES.md").read_text() == notes


@pytest.mark.parametrize("change, message", [
    (('table = "main_job"\npublished', 'table = "nope"\npublished'), "no [[table]] named 'nope'; valid: main_job"),
    (('published = ["paper"]', 'published = ["other"]'), "no [[published]] row named 'other'; valid: paper"),
    (('name = "table"', 'name = "missing"'), "NOTES.md: no region 'missing'"),
    (('options = "', 'options = "--bogus '), "manifest table main_job: unrecognized arguments: --bogus"),
])
def test_a_bad_manifest_is_one_line_naming_the_entry(small_project, capsys, change, message):
    manifest = small_project / "results" / "manifest.toml"
    manifest.write_text(manifest.read_text().replace(*change))
    assert main(["publish"]) == 2
    error = capsys.readouterr().err
    assert message in error and error.count("\n") == 1


def mkdocs_build(project_dir, site_dir):
    environment = dict(os.environ, NO_MKDOCS_2_WARNING="1")
    return subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f",
                           os.path.join(project_dir, "mkdocs.yml"), "-d", str(site_dir)],
                          capture_output=True, text=True, env=environment)


def test_the_docs_site_builds_strictly_and_a_broken_link_fails_it(tmp_path):
    built = mkdocs_build(ROOT, tmp_path / "site")
    assert built.returncode == 0, built.stderr
    assert (tmp_path / "site" / "results" / "index.html").exists()
    shutil.copytree(os.path.join(ROOT, "docs"), tmp_path / "copy" / "docs")
    shutil.copy(os.path.join(ROOT, "mkdocs.yml"), tmp_path / "copy")
    with open(tmp_path / "copy" / "docs" / "results.md", "a") as f:
        f.write("\nSee [the missing page](no-such-page.md).\n")
    broken = mkdocs_build(tmp_path / "copy", tmp_path / "site2")
    assert broken.returncode != 0 and "no-such-page.md" in broken.stderr
