"""The first starts of ``worldgen serve`` on a new machine: four workers, an empty home.

Each start runs the real command with ``HOME`` set to a new directory and no cache variables, as
``make run`` does for a newcomer, and reads its log: every worker must finish its warm-up, and
no worker may die. The starts cover a cold cache (one worker compiles, the others wait and
load), a second start on that cache, a cache whose files were truncated and garbled, and a
cache left by a worker killed while it compiled (the cold cache's last quarter, compiled again).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import time
from pathlib import Path

import httpx
import pytest
from urls import world_url

from worldgen import _kernel_cache
from worldgen.tools.servers import ServerProcess, clean_environment, free_port, worldgen_process

COLD_START_SECONDS = 900.0
"""A cold start compiles every kernel once (two to four minutes on a loaded 2-core machine)."""
pytestmark = [pytest.mark.slow, pytest.mark.timeout(2 * COLD_START_SECONDS)]

WORKERS = 4
SECOND_START_SECONDS = 60.0
"""A bound on a start on a warm cache that only a defect breaks: compiling the kernels takes two
to four minutes, loading them a few seconds a worker (10 s from ``make run`` to ready with two
workers on a quiet machine, 19 s for four with the machine's cores busy with other work). The
speed itself is for the operations page's measured first starts, not this test: what a defect
would change, and the test checks, is that every worker loads, none waits for another's lock
(a sealed cache is read without one) and none dies."""
SETTLE_SECONDS = 3.0
"""After the last warm-up, how long the log is watched for a late death (the reported crash
hit workers as they loaded kernels)."""

WARM_UP_DONE = re.compile(r"warm-up done: kernels (\w+)")
DEATH = re.compile(r"Child process \[\d+\] died|worker process \[\d+\] .* replaces it")
"""uvicorn's line for a replaced worker, and the supervisor's, which says why it ended."""


def serve(home: Path, log: Path) -> ServerProcess:
    """``worldgen serve`` with ``WORKERS`` workers and nothing but ``home`` to keep files in."""
    environment = {
        name: value
        for name, value in clean_environment({"WORLDGEN_LOG_LEVEL": "info"}).items()
        if name not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME", "PROMETHEUS_MULTIPROC_DIR")
    }
    environment["HOME"] = str(home)
    return worldgen_process(free_port(), environment, workers=WORKERS, log=log)


def kernel_cache(home: Path) -> Path:
    return home / ".cache" / "worldgen" / "numba" / _kernel_cache.cache_key()


def warm_ups(server: ServerProcess) -> list[str]:
    """What each worker's warm-up did so far ("compiled", "loaded", "repaired", ...)."""
    return WARM_UP_DONE.findall(server.log_text())


def deaths(server: ServerProcess) -> list[str]:
    return [line for line in server.log_text().splitlines() if DEATH.search(line)]


def wait_for_every_worker(server: ServerProcess, timeout: float) -> float:
    """Seconds from now until all workers have warmed up; fails on a death or the deadline."""
    started = time.monotonic()
    while len(warm_ups(server)) < WORKERS:
        assert not deaths(server), f"a worker died:\n{server.log_tail()}"
        assert time.monotonic() - started < timeout, f"not ready in {timeout} s"
        time.sleep(0.1)
    return time.monotonic() - started


def assert_healthy(server: ServerProcess) -> None:
    """Every worker serves a chunk, and nothing died meanwhile."""
    with httpx.Client(base_url=server.url, timeout=60) as http:
        for x in range(8):
            response = http.get(f"{world_url(42)}/chunks/{x}/0/0.glb")
            assert response.status_code == 200, response.text
        assert http.get("/readyz").status_code == 200
    time.sleep(SETTLE_SECONDS)
    assert deaths(server) == [], server.log_tail()


@pytest.fixture(scope="module")
def warm_home(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A home whose kernel cache a cold start filled (the first test's)."""
    return tmp_path_factory.mktemp("first-start") / "home"


def test_a_cold_start_compiles_once_and_no_worker_dies(warm_home: Path) -> None:
    warm_home.mkdir()
    server = serve(warm_home, warm_home.parent / "cold.log")
    server.launch()
    try:
        wait_for_every_worker(server, COLD_START_SECONDS)
        assert sorted(warm_ups(server)) == ["compiled"] + ["loaded"] * (WORKERS - 1)
        assert_healthy(server)
    finally:
        server.stop()


def test_a_second_start_loads_in_seconds(warm_home: Path) -> None:
    server = serve(warm_home, warm_home.parent / "second.log")
    server.launch()
    try:
        seconds = wait_for_every_worker(server, COLD_START_SECONDS)
        assert warm_ups(server) == ["loaded"] * WORKERS
        assert "waiting for another process" not in server.log_text(), server.log_tail()
        assert seconds <= SECOND_START_SECONDS
        assert_healthy(server)
    finally:
        server.stop()


def test_a_damaged_cache_is_repaired_and_no_worker_dies(warm_home: Path, tmp_path: Path) -> None:
    home = tmp_path / "home"
    shutil.copytree(warm_home, home, ignore=shutil.ignore_patterns(".lock", "chunks"))
    files = sorted(p for p in kernel_cache(home).rglob("*") if p.suffix in (".nbi", ".nbc"))
    wrappers = [p for p in files if p.name.startswith("guf-")]
    for path in wrappers[:2] + files[::97]:  # the reported crash's wrappers, and a spread
        content = path.read_bytes()
        if path.suffix == ".nbi":
            path.write_bytes(content[: len(content) // 3])  # truncated
        else:
            middle = len(content) // 2
            path.write_bytes(content[:middle] + bytes(256) + content[middle + 256 :])  # garbled
    server = serve(home, tmp_path / "damaged.log")
    server.launch()
    try:
        wait_for_every_worker(server, COLD_START_SECONDS)
        assert sorted(warm_ups(server)) == ["loaded"] * (WORKERS - 1) + ["repaired"]
        assert_healthy(server)
    finally:
        server.stop()


def without_its_last_quarter(cache: Path) -> set[str]:
    """Make ``cache`` (complete) what a writer killed three quarters into a cold warm-up leaves:
    the journal's first three quarters of records (no seal), and only the files they list.
    Returns the names listed."""
    journal = cache / _kernel_cache.JOURNAL_NAME
    lines = journal.read_bytes().splitlines(keepends=True)
    kept = lines[: len(lines) * 3 // 4]
    listed = {json.loads(line)["file"] for line in kept[1:]}
    for path in cache.rglob("*"):
        if path.is_file() and path != journal and path.relative_to(cache).as_posix() not in listed:
            path.unlink()
    journal.write_bytes(b"".join(kept))
    return listed


def test_a_worker_killed_while_it_compiles_leaves_a_cache_that_starts(
    warm_home: Path, tmp_path: Path
) -> None:
    # A cold cache would do (the first kill came 40 records in), but the cold start's cache
    # with its last quarter missing makes a writer compile just as surely, in a quarter of the
    # time: the worker that completes it is killed once it has saved a few new kernels.
    home = tmp_path / "home"
    shutil.copytree(warm_home, home, ignore=shutil.ignore_patterns(".lock", "chunks"))
    listed = without_its_last_quarter(kernel_cache(home))
    server = serve(home, tmp_path / "killed.log")
    server.launch()
    try:
        deadline = time.monotonic() + COLD_START_SECONDS
        while len(set(_kernel_cache.Journal(kernel_cache(home)).read()[1]) - listed) < 6:
            assert time.monotonic() < deadline
            time.sleep(0.05)
        writer = int((kernel_cache(home) / _kernel_cache.LOCK_NAME).read_text())
        os.kill(writer, signal.SIGKILL)
        while not deaths(server):
            assert time.monotonic() < deadline
            time.sleep(0.1)
        # The supervisor says what ended the worker.
        assert f"worker process [{writer}] was ended by SIGKILL" in server.log_text()
    finally:
        server.stop()
    assert not _kernel_cache.Journal(kernel_cache(home)).read()[2], "sealed by a killed writer?"
    restart = serve(home, tmp_path / "restart.log")
    restart.launch()
    try:
        wait_for_every_worker(restart, COLD_START_SECONDS)
        outcomes = warm_ups(restart)
        assert outcomes.count("loaded") == WORKERS - 1
        assert set(outcomes) - {"loaded"} <= {"completed", "repaired"}
        assert_healthy(restart)
    finally:
        restart.stop()
