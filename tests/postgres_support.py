"""PostgreSQL for the tests: a database of the test's own on the machine's server, and a private
server that a test may stop and restart.

The machine's server is ``WORLDGEN_TEST_POSTGRES_URL`` (default: user postgres on
127.0.0.1:5432, trust authentication); each test gets a fresh database on it, dropped at the
end. A private server is a cluster made with ``initdb`` in a temporary directory, listening on
a free loopback port (as the ``postgres`` user when the tests run as root, since PostgreSQL
refuses to run as root). Under ``CI=true`` a test that cannot get its server fails.
"""

from __future__ import annotations

import asyncio
import glob
import os
import pwd
import shutil
import socket
import subprocess
import tempfile
import uuid
from collections.abc import Iterator
from pathlib import Path

import asyncpg
import pytest
from conftest import unavailable

ADMIN_URL = os.environ.get(
    "WORLDGEN_TEST_POSTGRES_URL", "postgresql://postgres@127.0.0.1:5432/postgres"
)
SERVER_USER = "postgres"
START_TIMEOUT_SECONDS = 60  # pg_ctl -w: a fresh cluster starts in ~1 s


def _admin_execute(statement: str) -> None:
    async def run() -> None:
        connection = await asyncpg.connect(ADMIN_URL, timeout=5)
        try:
            await connection.execute(statement)
        finally:
            await connection.close()

    asyncio.run(run())


def database_url(name: str) -> str:
    """The admin URL with its database replaced by ``name``."""
    base, _, _ = ADMIN_URL.rpartition("/")
    return f"{base}/{name}"


@pytest.fixture
def postgres_url() -> Iterator[str]:
    """A new, empty database on the machine's PostgreSQL; dropped after the test."""
    name = f"worldgen_test_{uuid.uuid4().hex[:16]}"
    try:
        _admin_execute(f"CREATE DATABASE {name}")
    except (OSError, asyncpg.PostgresError) as error:
        unavailable(f"no PostgreSQL answers at {ADMIN_URL}: {error!r}")
    yield database_url(name)
    _admin_execute(f"DROP DATABASE IF EXISTS {name} WITH (FORCE)")


class PostgresServer:
    """A private PostgreSQL cluster on 127.0.0.1 that a test may stop and start again."""

    def __init__(self) -> None:
        binaries = sorted(glob.glob("/usr/lib/postgresql/*/bin/initdb"))
        initdb = os.environ.get("WORLDGEN_TEST_INITDB") or (binaries[-1] if binaries else None)
        if initdb is None and shutil.which("initdb") is None:
            unavailable("no initdb binary (Debian's postgresql package)")
        self.bin = Path(initdb or str(shutil.which("initdb"))).parent
        self.as_user: list[str] = []
        self.directory = Path(tempfile.mkdtemp(prefix="worldgen-pg-"))
        if os.geteuid() == 0:
            entry = pwd.getpwnam(SERVER_USER)
            os.chown(self.directory, entry.pw_uid, entry.pw_gid)
            self.as_user = ["runuser", "-u", SERVER_USER, "--"]
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            self.port = probe.getsockname()[1]
        self._run("initdb", "--auth=trust", "--username=postgres", "-D", str(self.data))

    @property
    def data(self) -> Path:
        return self.directory / "data"

    @property
    def url(self) -> str:
        return f"postgresql://postgres@127.0.0.1:{self.port}/postgres"

    def start(self) -> None:
        options = f"-p {self.port} -k {self.directory} -c listen_addresses=127.0.0.1"
        self._run(
            "pg_ctl", "-D", str(self.data), "-o", options, "-l", str(self.directory / "log"),
            "-w", "-t", str(START_TIMEOUT_SECONDS), "start",
        )  # fmt: skip

    def stop(self) -> None:
        """A fast shutdown: sessions are disconnected, nothing committed is lost."""
        self._run("pg_ctl", "-D", str(self.data), "-m", "fast", "-w", "stop")

    def remove(self) -> None:
        subprocess.run(
            [*self.as_user, str(self.bin / "pg_ctl"), "-D", str(self.data), "-m", "immediate",
             "stop"],
            capture_output=True,
            check=False,
        )  # fmt: skip
        shutil.rmtree(self.directory, ignore_errors=True)

    def _run(self, program: str, *args: str) -> None:
        subprocess.run(
            [*self.as_user, str(self.bin / program), *args],
            capture_output=True,
            check=True,
            timeout=START_TIMEOUT_SECONDS * 2,
        )


@pytest.fixture
def postgres_server() -> Iterator[PostgresServer]:
    """A private, running PostgreSQL server; removed with its data after the test."""
    server = PostgresServer()
    try:
        server.start()
        yield server
    finally:
        server.remove()
