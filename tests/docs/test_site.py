"""The documentation: the MkDocs site builds with --strict (a broken link or anchor, a missing image, a page left out
of the navigation all fail), and the README stays a short front page with the chapter table."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
PAGES = ("index", "getting-started", "part1-tabular", "part2-value-based", "part3-policy-gradient",
         "part4-distributed-ppo", "part4-curiosity", "part4-alphazero", "swapping", "design", "results",
         "benchmarks", "differences", "changelog")


def mkdocs_command() -> list[str] | None:
    exe = Path(sys.executable).with_name("mkdocs")
    if exe.is_file():
        return [str(exe)]
    try:
        import mkdocs  # noqa: F401
    except ImportError:
        return None
    return [sys.executable, "-m", "mkdocs"]


def test_the_site_builds_strict(tmp_path):
    cmd = mkdocs_command()
    if cmd is None:
        pytest.skip("mkdocs is not installed in this environment (it is pinned in requirements.lock: "
                    "bash scripts/setup.sh installs it)")
    site = tmp_path / "site"
    args = ["build", "--strict", "--config-file", str(ROOT / "mkdocs.yml"), "--site-dir", str(site)]
    out = subprocess.run([*cmd, *args], cwd=ROOT, capture_output=True, text=True, timeout=600,
                         env={**os.environ, "NO_MKDOCS_2_WARNING": "1"})
    assert out.returncode == 0, f"mkdocs build --strict failed:\n{out.stdout}\n{out.stderr}"
    for page in PAGES:
        assert (site / f"{page}.html").is_file(), f"docs/{page}.md did not become {page}.html"


def test_the_readme_is_short():
    lines = README.read_text(encoding="utf-8").splitlines()
    assert len(lines) <= 200, f"README.md has {len(lines)} lines (at most 200: the rest belongs in docs/)"
    long = [(i + 1, len(line)) for i, line in enumerate(lines) if len(line) > 120]
    assert not long, f"README.md lines longer than 120 characters (line, length): {long}"


def chapter_table(text: str) -> list[list[str]]:
    """The rows of the table that follows the README's chapters marker (a hand-written or a generated one)."""
    m = re.search(r"<!-- (?:table|generated): chapters -->", text)
    assert m, "README.md has no chapter table (a line <!-- table: chapters --> before it)"
    rows, started = [], False
    for line in text[m.end():].splitlines():
        if line.startswith("|"):
            started = True
            rows.append([c.strip() for c in line.strip().strip("|").split("|")])
        elif started:
            break
    assert len(rows) > 2, "the chapters marker is not followed by a table"
    return rows[2:]  # past the header and the separator


def test_the_readme_has_one_row_per_chapter_linking_to_its_page():
    text = README.read_text(encoding="utf-8")
    refs = dict(re.findall(r"^\[([^\]]+)\]:\s*(\S+)", text, re.M))
    chapters = []
    for row in chapter_table(text):
        cell = row[0]
        m = re.fullmatch(r"\[(\d+)\](?:\(([^)]+)\)|\[([^\]]+)\])", cell)
        assert m, f"the chapter cell {cell!r} is not a link to the chapter's page"
        target = m.group(2) or refs.get(m.group(3))
        assert target, f"the link of chapter {m.group(1)} has no target"
        assert (ROOT / target.split("#")[0]).is_file(), f"chapter {m.group(1)} links to a missing page {target}"
        assert len(row) >= 5 and "`" in row[2], f"chapter {m.group(1)}: no command in its row"
        chapters.append(int(m.group(1)))
    assert chapters == list(range(2, 15)), f"the chapter table's rows are chapters {chapters}, not 2-14 in order"


def test_the_readme_keeps_its_two_commands_and_links_to_files_that_exist():
    text = README.read_text(encoding="utf-8")
    assert "./run.sh" in text and "./test.sh" in text
    targets = re.findall(r"\]\(([^)#\s]+)[^)]*\)", text) + re.findall(r"^\[[^\]]+\]:\s*(\S+)", text, re.M)
    local = [t for t in targets if not re.match(r"[a-z]+://", t)]
    missing = [t for t in local if not (ROOT / t.split("#")[0]).exists()]
    assert not missing, f"README.md links to files that do not exist: {missing}"
