"""Shared fixtures: a private Redis server for the store tests.

The Redis tests run against a real ``redis-server``: a private one on a free loopback port (no
persistence, its own temporary directory) when the binary exists, which the tests may kill,
pause and restart; or the server at ``WORLDGEN_TEST_REDIS_URL`` for tests that only need a
Redis. The machine's shared Redis is never used. Under ``CI=true`` a Redis test that cannot
run fails instead of being skipped.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import shutil
import signal
import socket
import subprocess
import time
import types
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest

REDIS_BINARY = os.environ.get("WORLDGEN_TEST_REDIS_SERVER", "/usr/bin/redis-server")
REDIS_START_TIMEOUT_SECONDS = 10.0  # a cold start takes ~10 ms; a loaded CI box, far longer
_POLL_SECONDS = 0.01


def unavailable(reason: str) -> None:
    """Skip the calling test, or fail it under CI=true where every Redis test must run."""
    if os.environ.get("CI") == "true":
        pytest.fail(f"{reason} (CI=true: Redis tests may not be skipped)")
    pytest.skip(reason)


class RedisServer:
    """A private redis-server process on 127.0.0.1 that a test may kill, pause and restart."""

    def __init__(self, binary: str, directory: Path) -> None:
        self.binary = binary
        self.directory = directory
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            self.port = probe.getsockname()[1]
        self.process: subprocess.Popen[bytes] | None = None

    @property
    def url(self) -> str:
        return f"redis://127.0.0.1:{self.port}/0"

    def start(self) -> None:
        """Start the server (again, on the same port) and wait until it answers PING."""
        self.process = subprocess.Popen(
            [
                self.binary,
                *("--port", str(self.port), "--bind", "127.0.0.1"),
                *("--save", "", "--appendonly", "no", "--dir", str(self.directory)),
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        deadline = time.monotonic() + REDIS_START_TIMEOUT_SECONDS
        while not self._answers_ping():
            if time.monotonic() > deadline or self.process.poll() is not None:
                self.kill()
                raise RuntimeError(f"redis-server did not start on port {self.port}")
            time.sleep(_POLL_SECONDS)

    def kill(self) -> None:
        """Kill the server at once (SIGKILL works on a paused process too)."""
        if self.process is not None:
            self.process.kill()
            self.process.wait()
            self.process = None

    def pause(self) -> None:
        """Freeze the server (SIGSTOP): connections stay open, nothing is answered."""
        assert self.process is not None
        self.process.send_signal(signal.SIGSTOP)

    def resume(self) -> None:
        """Let a paused server continue (SIGCONT)."""
        assert self.process is not None
        self.process.send_signal(signal.SIGCONT)

    def _answers_ping(self) -> bool:
        try:
            with socket.create_connection(("127.0.0.1", self.port), timeout=0.5) as connection:
                connection.sendall(b"PING\r\n")
                return connection.recv(7) == b"+PONG\r\n"
        except OSError:
            return False


@pytest.fixture
def redis_server(tmp_path: Path) -> Iterator[RedisServer]:
    """A private, running redis-server; killed at the end of the test."""
    if shutil.which(REDIS_BINARY) is None:
        unavailable(f"no redis-server binary at {REDIS_BINARY}")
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
