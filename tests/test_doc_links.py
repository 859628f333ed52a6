"""Every relative link and image of every tracked Markdown file names a tracked file: a picture
that exists only on the machine that made it (``*.png`` is ignored but for listed folders) is
invisible to everyone else. And the table of promises in ``docs/testing.md`` names, for each
promise, tests that exist: a test renamed or deleted fails here, not silently in the table."""

from __future__ import annotations

import ast
import posixpath
import re
import subprocess
import urllib.parse
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
"""An inline Markdown link or image: ``[text](target)`` or ``![alt](target "title")``."""


def tracked() -> set[str]:
    listing = subprocess.run(
        ["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout
    return set(listing.splitlines())


FILES = tracked()
MARKDOWN = sorted(name for name in FILES if name.endswith(".md"))


def relative_targets(markdown: str) -> list[str]:
    """The targets of ``markdown``'s links that point into the repository, anchors cut off."""
    text = re.sub(r"```.*?```", "", (ROOT / markdown).read_text(), flags=re.DOTALL)
    targets = []
    for target in LINK.findall(text):
        if urllib.parse.urlsplit(target).scheme or target.startswith(("#", "/")):
            continue  # another site, an anchor of this page, a URL of the service
        path = urllib.parse.unquote(target.split("#", 1)[0])
        targets.append(posixpath.normpath(posixpath.join(posixpath.dirname(markdown), path)))
    return targets


def test_the_repository_has_markdown_with_relative_links() -> None:
    assert "README.md" in MARKDOWN
    assert any(relative_targets(name) for name in MARKDOWN)


@pytest.mark.parametrize("markdown", MARKDOWN)
def test_relative_links_name_tracked_files(markdown: str) -> None:
    directories = {posixpath.dirname(name) for name in FILES}
    missing = [t for t in relative_targets(markdown) if t not in FILES and t not in directories]
    assert missing == [], f"{markdown} links to files git does not track: {missing}"


TESTING_PAGE = ROOT / "docs" / "testing.md"
TEST_REFERENCE = re.compile(r"`(tests/[\w/]+\.py)::(\w+)`")
"""A test named in a page: ``tests/<file>.py::<function>`` in backquotes."""
PROMISE_ROWS = 30
"""The promise table holds at least this many rows: a table cut short fails too."""


def defined_functions(path: Path) -> set[str]:
    """The names of the functions (sync or async, at any depth) defined in ``path``."""
    tree = ast.parse(path.read_text())
    kinds = (ast.FunctionDef, ast.AsyncFunctionDef)
    return {node.name for node in ast.walk(tree) if isinstance(node, kinds)}


def promise_rows() -> list[list[str]]:
    """The cells of each body row of the table under "## Promises and their tests"."""
    section = TESTING_PAGE.read_text().split("## Promises and their tests", 1)[1]
    rows = []
    for line in section.split("\n## ", 1)[0].splitlines():
        if line.startswith("|") and not line.startswith("|---"):
            rows.append([cell.strip() for cell in line.strip().strip("|").split("|")])
    return rows[1:]  # the header row


def test_every_promise_names_a_test() -> None:
    rows = promise_rows()
    assert len(rows) >= PROMISE_ROWS
    unnamed = [row[0] for row in rows if not TEST_REFERENCE.search(row[-1])]
    assert unnamed == [], f"promises without a test in docs/testing.md: {unnamed}"


def test_every_test_the_testing_page_names_exists() -> None:
    named = TEST_REFERENCE.findall(TESTING_PAGE.read_text())
    assert len(named) >= PROMISE_ROWS
    missing = [
        f"{path}::{name}"
        for path, name in named
        if path not in FILES
        or not name.startswith("test_")
        or name not in defined_functions(ROOT / path)
    ]
    assert missing == [], f"docs/testing.md names tests that do not exist: {missing}"
