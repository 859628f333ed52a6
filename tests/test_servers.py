"""``worldgen.tools.servers``: start, readiness, failure messages and shutdown of real child
processes (a Python HTTP server and small scripts standing in for a misbehaving server)."""

from __future__ import annotations

import os
import signal
import socket
import sys
import textwrap
import time
import urllib.request
from pathlib import Path

import pytest

from worldgen.tools.servers import (
    LOOPBACK,
    ServerProcess,
    clean_environment,
    free_port,
    http_ready,
    redis_ready,
)

QUICK_SECONDS = 2.0
"""Deadlines of the failure tests: far above a Python start (~50 ms), far below a test's."""


def python(code: str) -> list[str]:
    return [sys.executable, "-c", textwrap.dedent(code)]


def http_server(port: int, directory: Path) -> ServerProcess:
    """The standard library's file server: ready when ``GET /`` answers 200."""
    command = [sys.executable, "-m", "http.server", "--bind", LOOPBACK, str(port)]
    return ServerProcess(
        "http.server", command, port, http_ready(port, "/"), cwd=directory, log=directory / "log"
    )


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}/stat").read_text().split(")")[1].split()[0] != "Z"


def test_free_port_can_be_bound_on_loopback() -> None:
    port = free_port()
    with socket.socket() as sock:
        sock.bind((LOOPBACK, port))
    assert 1024 <= port <= 65535


def test_a_server_is_ready_served_and_stopped(tmp_path: Path) -> None:
    (tmp_path / "hello.txt").write_text("hello")
    server = http_server(free_port(), tmp_path)
    with server:
        pid = server.pid
        assert urllib.request.urlopen(f"{server.url}/hello.txt", timeout=5).read() == b"hello"
    assert server.process is None
    assert not alive(pid)
    assert not http_ready(server.port, "/")()


def test_a_server_can_start_again_on_its_port(tmp_path: Path) -> None:
    server = http_server(free_port(), tmp_path)
    server.start()
    server.kill()
    assert not http_ready(server.port, "/")()
    server.start()
    try:
        assert http_ready(server.port, "/")()
    finally:
        server.stop()


def test_a_server_that_exits_fails_with_its_log(tmp_path: Path) -> None:
    command = python("import sys; print('port already in use', flush=True); sys.exit(3)")
    port = free_port()
    server = ServerProcess("broken", command, port, http_ready(port), log=tmp_path / "log")
    started = time.monotonic()
    with pytest.raises(RuntimeError, match=r"(?s)broken exited with status 3.*port already in use"):
        server.start(timeout=60)
    assert time.monotonic() - started < 30  # noticed the exit, did not wait for the deadline
    assert server.process is None


def test_a_server_never_ready_fails_at_the_deadline_and_is_killed(tmp_path: Path) -> None:
    command = python("import time; print('warming up', flush=True); time.sleep(600)")
    port = free_port()
    server = ServerProcess("slow", command, port, http_ready(port), log=tmp_path / "log")
    with pytest.raises(RuntimeError, match=r"(?s)slow was not ready on port \d+ within 2 s.*warm"):
        server.start(timeout=QUICK_SECONDS)
    assert server.process is None


def test_sigterm_first_then_sigkill(tmp_path: Path) -> None:
    marker = tmp_path / "got-sigterm"
    stubborn = f"""
        import pathlib, signal, time
        def note(*_):
            pathlib.Path({str(marker)!r}).touch()
        signal.signal(signal.SIGTERM, note)
        print('ready', flush=True)
        time.sleep(600)
    """
    log = tmp_path / "log"
    server = ServerProcess(
        "stubborn", python(stubborn), 0, lambda: "ready" in log.read_text(), log=log
    )
    server.start(timeout=60)
    assert server.stop(timeout=QUICK_SECONDS) == -signal.SIGKILL
    assert marker.exists()  # it was asked politely first


def test_stop_leaves_no_process_of_the_group_behind(tmp_path: Path) -> None:
    # The leader exits on SIGTERM; its child ignores SIGTERM (an orphaned worker).
    child_pid = tmp_path / "child.pid"
    family = f"""
        import pathlib, subprocess, sys, time
        child = subprocess.Popen([sys.executable, "-c",
            "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); time.sleep(600)"])
        pathlib.Path({str(child_pid)!r}).write_text(str(child.pid))
        time.sleep(600)
    """
    server = ServerProcess("family", python(family), 0, child_pid.exists, log=tmp_path / "log")
    server.start(timeout=60)
    pid = int(child_pid.read_text())
    assert alive(pid)
    assert server.stop(timeout=QUICK_SECONDS) == -signal.SIGTERM
    deadline = time.monotonic() + QUICK_SECONDS
    while alive(pid) and time.monotonic() < deadline:
        time.sleep(0.01)  # SIGKILL is delivered asynchronously; reaping takes a moment
    assert not alive(pid)


def test_redis_probe_is_false_for_a_server_that_is_not_redis(tmp_path: Path) -> None:
    server = http_server(free_port(), tmp_path)
    with server:
        assert not redis_ready(server.port)()


def test_clean_environment_drops_inherited_settings(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("WORLDGEN_REDIS_URL", "redis://elsewhere:6379/0")
    monkeypatch.setenv("KEEP_ME", "1")
    env = clean_environment({"WORLDGEN_WARMUP": "false"})
    assert "WORLDGEN_REDIS_URL" not in env
    assert env["WORLDGEN_WARMUP"] == "false"
    assert env["KEEP_ME"] == "1"
