"""Shared fixtures: a private Redis server for the store tests; ``worldgen serve`` processes.

The Redis tests run against a real ``redis-server``: a private one on a free loopback port (no
persistence, its own temporary directory) when the binary exists, which the tests may kill,
pause and restart; or the server at ``WORLDGEN_TEST_REDIS_URL`` for tests that only need a
Redis. The machine's shared Redis is never used.

No test skips unseen: a skip (``pytest.skip``, a ``skip``/``skipif`` mark, ``importorskip``, a
component that cannot be found) fails the run, naming what was missing and the command that
installs it, and the summary line says ``0 skipped``. ``make test`` installs everything the tests
drive first (``make system-deps``, the dev extra, ``tests/node_modules``), so it runs every test.
Only ``WORLDGEN_TEST_ALLOW_SKIPS=1`` lets a test skip (``make test-fast``, the edit loop on a
machine without the system packages), and never under ``CI=true``.

The load and fleet tests run ``worldgen serve`` as a real process (:func:`worldgen_server`).
Both kinds of server are started and stopped by :mod:`worldgen.tools.servers`, as in the
benchmarks and ``make fleet``.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import shutil
import signal
import subprocess
import sys
import types
import uuid
from collections.abc import Generator, Iterator, Mapping
from pathlib import Path

import pytest

from worldgen.tools.servers import (
    ServerProcess,
    clean_environment,
    free_port,
    redis_process,
    worldgen_process,
)

REDIS_BINARY = os.environ.get("WORLDGEN_TEST_REDIS_SERVER", "/usr/bin/redis-server")
REDIS_START_TIMEOUT_SECONDS = 10.0  # a cold start takes ~10 ms; a loaded CI box, far longer
WARMUP_TIMEOUT_SECONDS = 1800.0  # a cold compile of every kernel: ~2-4 min on 2 loaded cores


ALLOW_SKIPS = "WORLDGEN_TEST_ALLOW_SKIPS"
"""``1``: a test whose component is missing may skip (``make test-fast``); otherwise it fails."""
INSTALL_HINT = (
    "`make test` installs every component the tests drive (`make system-deps`: "
    "scripts/install-test-deps.sh; the dev extra; `cd tests && npm ci`)"
)


def skips_allowed() -> bool:
    """Whether a skip stays a skip: only with ``WORLDGEN_TEST_ALLOW_SKIPS=1``, never under
    ``CI=true``."""
    return os.environ.get(ALLOW_SKIPS) == "1" and os.environ.get("CI") != "true"


def unavailable(reason: str) -> None:
    """Skip the calling test for a missing component ``reason`` (which names the command that
    installs it): a failure unless skips are allowed (:func:`skips_allowed`)."""
    pytest.skip(reason)


class RedisServer:
    """A private redis-server process on 127.0.0.1 that a test may kill, pause and restart."""

    def __init__(self, binary: str, directory: Path) -> None:
        self.server = redis_process(binary, free_port(), directory, log=directory / "redis.log")
        self.port = self.server.port

    @property
    def url(self) -> str:
        return f"{self.server.url}/0"

    def start(self) -> None:
        """Start the server (again, on the same port) and wait until it answers PING."""
        self.server.start(timeout=REDIS_START_TIMEOUT_SECONDS)

    def kill(self) -> None:
        """Kill the server at once (SIGKILL works on a paused process too)."""
        self.server.kill()

    def pause(self) -> None:
        """Freeze the server (SIGSTOP): connections stay open, nothing is answered."""
        self.server.signal(signal.SIGSTOP)

    def resume(self) -> None:
        """Let a paused server continue (SIGCONT)."""
        self.server.signal(signal.SIGCONT)


@pytest.fixture
def redis_server(tmp_path: Path) -> Iterator[RedisServer]:
    """A private, running redis-server; killed at the end of the test."""
    if shutil.which(REDIS_BINARY) is None:
        unavailable(
            f"no redis-server binary at {REDIS_BINARY} "
            "(apt-get install redis-server; `make system-deps` installs it)"
        )
    server = RedisServer(REDIS_BINARY, tmp_path)
    server.start()
    yield server
    server.kill()


@pytest.fixture
def redis_url(request: pytest.FixtureRequest) -> str:
    """``WORLDGEN_TEST_REDIS_URL`` if set, else the URL of a private server."""
    url = os.environ.get("WORLDGEN_TEST_REDIS_URL")
    if url:
        return url
    server: RedisServer = request.getfixturevalue("redis_server")
    return server.url


@pytest.fixture
def key_prefix() -> str:
    """A prefix unique to the test, so tests sharing a Redis never see each other's keys."""
    return f"test:{uuid.uuid4().hex}:"


def worldgen_server(
    directory: Path,
    *,
    redis_url: str | None = None,
    workers: int = 1,
    settings: Mapping[str, str] | None = None,
) -> ServerProcess:
    """``worldgen serve --workers N`` on a free port with its own disk cache in
    ``directory/cache`` (and the Redis at ``redis_url``), warming up, its log in
    ``directory/server.log``; not started. ``settings`` adds ``WORLDGEN_*`` variables; no
    ``WORLDGEN_*`` variable of the test's environment reaches it."""
    environment = {
        "WORLDGEN_CACHE_DIR": str(directory / "cache"),
        "WORLDGEN_WARMUP": "true",
        "WORLDGEN_LOG_LEVEL": "warning",
        **(settings or {}),
    }
    if redis_url is not None:
        environment["WORLDGEN_REDIS_URL"] = redis_url
    return worldgen_process(
        free_port(), clean_environment(environment), workers=workers, log=directory / "server.log"
    )


@functools.cache
def load_script(name: str) -> types.ModuleType:
    """The module ``scripts/<name>.py`` (the scripts are not a package), loaded once."""
    path = Path(__file__).resolve().parents[1] / "scripts" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None
    assert spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


EARLY_WORK = pytest.StashKey[dict[str, object]]()
"""What test modules started as the session began, by module name: a module whose tests are
to run and that defines ``start_early()`` gets it called before the session's warm-up (work
that would otherwise wait for a core, as the rolling upgrade's cold compile); the object it
returns is the module's to use, and its ``stop()`` runs when the session ends."""


def pytest_collection_finish(session: pytest.Session) -> None:
    """Start the modules' early work, then fill the kernel cache once, in a process of its own,
    before any test runs: every test process and every server or CLI child a test starts then
    reads a sealed cache without locks, as a server's workers do (``worldgen._kernel_cache``).
    ``WORLDGEN_TEST_WARMUP=0`` leaves the warm-up out, for a quick run of a few tests after an
    edit: their processes then compile what they use, one at a time, and keep it."""
    session.config.stash[EARLY_WORK] = {}
    if session.config.option.collectonly:
        return
    modules = {
        item.module.__name__: item.module
        for item in session.items
        if isinstance(item, pytest.Function) and item.module is not None
    }
    for name, module in sorted(modules.items()):
        if hasattr(module, "start_early"):
            session.config.stash[EARLY_WORK][name] = module.start_early()
    if os.environ.get("WORLDGEN_TEST_WARMUP", "1") == "0":
        return
    subprocess.run(
        [sys.executable, "-m", "worldgen.tools.cli", "warmup"],
        check=True,
        timeout=WARMUP_TIMEOUT_SECONDS,
    )


def pytest_report_header(config: pytest.Config) -> str:
    if skips_allowed():
        return f"skips: allowed ({ALLOW_SKIPS}=1)"
    return f"skips: none allowed, a skip fails the run ({ALLOW_SKIPS}=1 allows them)"


def _skip_reason(report: pytest.TestReport | pytest.CollectReport) -> str:
    longrepr = report.longrepr
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        return str(longrepr[2]).removeprefix("Skipped: ")
    return str(longrepr)


def _fail_skip(report: pytest.TestReport | pytest.CollectReport) -> None:
    """Turn a skip ``report`` into a failure that says what was skipped and how to install it."""
    if not report.skipped or hasattr(report, "wasxfail") or skips_allowed():
        return
    report.outcome = "failed"
    report.longrepr = (
        f"skipped, and no test may skip: {_skip_reason(report)}\n"
        f"{INSTALL_HINT}; {ALLOW_SKIPS}=1 lets a test skip outside CI (`make test-fast`)"
    )


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(
    item: pytest.Item, call: pytest.CallInfo[None]
) -> Generator[None, pytest.TestReport, pytest.TestReport]:
    report: pytest.TestReport = yield
    _fail_skip(report)
    return report


@pytest.hookimpl(wrapper=True)
def pytest_make_collect_report(
    collector: pytest.Collector,
) -> Generator[None, pytest.CollectReport, pytest.CollectReport]:
    report: pytest.CollectReport = yield
    _fail_skip(report)
    return report


@pytest.hookimpl(trylast=True)
def pytest_configure(config: pytest.Config) -> None:
    """Say ``0 skipped`` in the summary line when no test skipped (pytest leaves zero counts
    out), so a run shows it skipped nothing."""
    reporter = config.pluginmanager.get_plugin("terminalreporter")
    if reporter is None or not hasattr(reporter, "build_summary_stats_line"):
        return
    build = reporter.build_summary_stats_line

    def with_skips() -> tuple[list[tuple[str, dict[str, bool]]], str]:
        parts, color = build()
        if not config.option.collectonly and not reporter.stats.get("skipped"):
            parts.append(("0 skipped", {"green": color == "green", "bold": color == "green"}))
        return parts, color

    reporter.build_summary_stats_line = with_skips


def pytest_sessionfinish(session: pytest.Session) -> None:
    """Stop the early work a session that ended before its tests ran left behind."""
    for work in session.config.stash.get(EARLY_WORK, {}).values():
        stop = getattr(work, "stop", None)
        if stop is not None:
            stop()
