"""The documentation: the README stays short, the site in ``docs/`` builds with ``mkdocs build
--strict`` (a broken link, anchor or image fails it), and the ``curl`` examples of the README and
of every page run against a live server, so the docs cannot drift from what the server does.

Two kinds of fenced block are examples:

- a ``sh`` block made only of ``curl`` commands (and ``NAME=value`` lines such as
  ``W=http://127.0.0.1:8000/...``): run by bash, each ``curl`` with ``--fail``, so every one
  must succeed (a redirect counts as success: it is what the example shows);
- a ``console`` block: lines ``$ command`` and below each what it prints. Each command runs by
  bash and its output must equal the lines shown: exactly, or as JSON when the shown output is
  JSON (so a page may indent a compact answer), and a line ``...`` stands for one or more lines.

Every page gets a server of its own with an empty cache (``X-Cache: miss`` on a first request
is part of what the pages show), and its examples run in the order the page gives them, in a
directory of their own (``curl -o`` writes there). ``127.0.0.1:8000`` in a command is the
server's address; in its output the server's address is written back as ``127.0.0.1:8000``.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from app.main import create_app
from app.settings import Settings
from worldgen.tools.servers import AppThread

ROOT = Path(__file__).resolve().parent.parent
README_MAX_LINES = 200
DOCUMENTED_ADDRESS = "127.0.0.1:8000"
"""The address the examples are written for: ``make run``'s default."""
COMMAND_TIMEOUT_SECONDS = 120.0
"""One example (a cold map or texture on a loaded machine takes seconds)."""
FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```", flags=re.DOTALL | re.MULTILINE)
ASSIGNMENT = re.compile(r"^[A-Za-z_]\w*=\S+$")
ANY_LINES = "..."
CURL_THAT_FAILS = 'curl() { command curl --fail --silent --show-error "$@"; }\n'
"""Prepended to a ``sh`` example: every request of it must succeed."""


def tracked_markdown() -> list[str]:
    """README.md and the pages of the site, as git tracks them."""
    listing = subprocess.run(
        ["git", "ls-files", "README.md", "docs/*.md"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return sorted(listing.splitlines())


@dataclasses.dataclass(frozen=True)
class Example:
    """One runnable example: a script, and what it must print (None: anything)."""

    line: int
    script: str
    expected: tuple[str, ...] | None


def logical_lines(block: str) -> list[str]:
    """The commands of a shell block: continuation lines joined, comments and blanks left out."""
    joined = re.sub(r"\\\n\s*", " ", block)
    lines = []
    for line in joined.splitlines():
        code = line.strip()
        if code and not code.startswith("#"):
            lines.append(code)
    return lines


def is_curl_block(block: str) -> bool:
    lines = logical_lines(block)
    return any(line.startswith("curl ") for line in lines) and all(
        line.startswith("curl ") or ASSIGNMENT.match(line) for line in lines
    )


def examples(markdown: str) -> list[Example]:
    """The runnable examples of ``markdown`` (a path under the repository), in page order."""
    return examples_in((ROOT / markdown).read_text(), markdown)


def examples_in(text: str, markdown: str = "<text>") -> list[Example]:
    """The runnable examples of the Markdown ``text``, in order."""
    found: list[Example] = []
    for fence in FENCE.finditer(text):
        language, block = fence.group(1), fence.group(2)
        first_line = text.count("\n", 0, fence.start()) + 2
        if language == "sh" and is_curl_block(block):
            found.append(Example(first_line, CURL_THAT_FAILS + block, None))
        elif language == "console":
            command: str | None = None
            start = first_line
            output: list[str] = []
            for offset, line in enumerate(block.splitlines()):
                if line.startswith("$ "):
                    if command is not None:
                        found.append(Example(start, command, tuple(output)))
                    command, start, output = line[2:], first_line + offset, []
                else:
                    assert command is not None, f"{markdown}:{first_line}: output before a $ line"
                    output.append(line)
            if command is not None:
                found.append(Example(start, command, tuple(output)))
    return found


def matches(expected: tuple[str, ...], printed: list[str]) -> bool:
    """Whether ``printed`` is what ``expected`` shows (``...``: one or more lines)."""
    if ANY_LINES in expected:
        pattern = "\n".join(".+(?:\n.+)*" if e == ANY_LINES else re.escape(e) for e in expected)
        return re.fullmatch(pattern, "\n".join(printed)) is not None
    if list(expected) == printed:
        return True
    try:
        return bool(json.loads("\n".join(expected)) == json.loads("\n".join(printed)))
    except ValueError:
        return False


PAGES = tracked_markdown()
PAGES_WITH_EXAMPLES = [page for page in PAGES if examples(page)]


def test_the_readme_is_short() -> None:
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= README_MAX_LINES, f"README.md has {len(lines)} lines"


def test_the_site_builds_strictly(tmp_path: Path) -> None:
    built = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path)],
        cwd=ROOT,
        env={**os.environ, "NO_MKDOCS_2_WARNING": "1"},  # the theme's banner about MkDocs 2
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert built.returncode == 0, built.stderr
    assert (tmp_path / "index.html").is_file()


def test_every_page_is_in_the_site() -> None:
    """``docs/*.md`` tracked is ``docs/*.md`` on disk: a page MkDocs builds is one git has."""
    on_disk = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md"))
    assert on_disk == [page for page in PAGES if page.startswith("docs/")]


def test_the_readme_and_the_pages_have_examples_with_output() -> None:
    shown = [e for page in PAGES_WITH_EXAMPLES for e in examples(page) if e.expected]
    assert "README.md" in PAGES_WITH_EXAMPLES
    assert len(shown) >= 10, len(shown)


def test_example_extraction() -> None:
    page = (
        "```sh\nW=http://127.0.0.1:8000/x\ncurl -o a $W/a \\\n  -H 'A: b'  # one\n```\n"
        "```sh\nmake run\ncurl http://127.0.0.1:8000/\n```\n"
        '```console\n$ curl -s http://127.0.0.1:8000/healthz\n{"status":"ok"}\n'
        "$ curl -s -I http://127.0.0.1:8000/\n...\n```\n"
    )
    found = examples_in(page)
    assert [(e.line, e.expected) for e in found] == [
        (2, None),
        (11, ('{"status":"ok"}',)),
        (13, (ANY_LINES,)),
    ]
    assert found[0].script.endswith("curl -o a $W/a \\\n  -H 'A: b'  # one\n")
    assert found[1].script == "curl -s http://127.0.0.1:8000/healthz"
    assert logical_lines("W=x\ncurl -o a $W/a \\\n  -H 'A: b'  # one\n\n# c\n") == [
        "W=x",
        "curl -o a $W/a  -H 'A: b'  # one",
    ]
    assert matches(('{"a": 1,', ' "b": [2]}'), ['{"a":1,"b":[2]}'])
    assert matches(("200", ANY_LINES, "end"), ["200", "x", "y", "end"])
    assert not matches(("200", ANY_LINES, "end"), ["200", "end"])
    assert not matches(("200 miss",), ["200 memory"])


@pytest.fixture
def bash() -> str:
    found = shutil.which("bash")
    if found is None or shutil.which("curl") is None:
        if os.environ.get("CI") == "true":
            pytest.fail("the doc examples need bash and curl (CI=true: they may not be skipped)")
        pytest.skip("the doc examples need bash and curl")
    return found


@pytest.fixture
def server(tmp_path: Path) -> Iterator[AppThread]:
    """The service under uvicorn on a free port, an empty disk cache of its own, no shared
    tiers, ready at once (the kernels are those this process loaded)."""
    running = AppThread(
        lambda port: create_app(
            Settings(
                cache_dir=tmp_path / "cache",
                port=port,
                warmup=False,
                redis_url=None,
                postgres_url=None,
                api_keys=[],
                public_url=None,
            )
        )
    )
    running.start()
    try:
        yield running
    finally:
        running.stop()


@pytest.mark.parametrize("page", PAGES_WITH_EXAMPLES)
def test_the_examples_print_what_the_page_shows(
    page: str, server: AppThread, bash: str, tmp_path: Path
) -> None:
    address = f"127.0.0.1:{server.port}"
    work = tmp_path / "work"
    work.mkdir()
    environment = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": str(tmp_path)}
    environment["CURL_HOME"] = str(tmp_path)  # no ~/.curlrc of the machine's
    for example in examples(page):
        ran = subprocess.run(
            [bash, "-euo", "pipefail", "-c", example.script.replace(DOCUMENTED_ADDRESS, address)],
            cwd=work,
            env=environment,
            capture_output=True,
            timeout=COMMAND_TIMEOUT_SECONDS,
            check=False,
        )
        where = f"{page}:{example.line}"
        errors = ran.stderr.decode(errors="replace")
        assert ran.returncode == 0, f"{where}: exit {ran.returncode}: {errors}"
        if example.expected is None:  # what it prints may be binary: only its status counts
            continue
        printed = ran.stdout.decode(errors="replace").replace(address, DOCUMENTED_ADDRESS)
        assert matches(example.expected, printed.splitlines()), (
            f"{where}: `{example.script}` printed\n{printed}\n{errors}"
        )
