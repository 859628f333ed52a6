"""Secrets stay secret: every spelling of a DSN's password is redacted in what the store's
breakers log, and no problem document a client gets names a store tier's address."""

from __future__ import annotations

import json
import logging
import socket
from pathlib import Path

import anyio
import httpx
import pytest

from app.errors import STORE_UNAVAILABLE, problem_of
from app.main import create_app
from app.settings import Settings
from worldgen.errors import StoreError
from worldgen.store import MemoryStore, TieredStore
from worldgen.store.postgres import PostgresStore
from worldgen.store.urls import MASK, redact, scrub
from worldgen.terrain import presets
from worldgen.tools.servers import AppThread

PASSWORD = "s3cr3t-Pa55"


@pytest.mark.parametrize(
    ("dsn", "shown"),
    [
        (
            f"host=db port=5432 password={PASSWORD} dbname=worldgen",
            f"host=db port=5432 password={MASK} dbname=worldgen",
        ),
        (
            f"host=db password = '{PASSWORD} with \\' and \\\\' dbname=worldgen",
            f"host=db password = {MASK} dbname=worldgen",
        ),
        (f"password='{PASSWORD}", f"password={MASK}"),  # an unterminated quote: to the end
        (f"user=app password=a\\ {PASSWORD} host=db", f"user=app password={MASK} host=db"),
        (f"host=db sslpassword={PASSWORD}", f"host=db sslpassword={MASK}"),
        (f"PASSWORD={PASSWORD}", f"PASSWORD={MASK}"),
        (f"host=db password=\n{PASSWORD}", f"host=db password=\n{MASK}"),  # libpq skips blanks
        (
            f"postgresql://app:{PASSWORD}@db:5432/worldgen",
            f"postgresql://app:{MASK}@db:5432/worldgen",
        ),
        (
            f"postgresql://app@db/worldgen?sslmode=require&password={PASSWORD}",
            f"postgresql://app@db/worldgen?sslmode=require&password={MASK}",
        ),
        (f"postgresql://db/w?sslpassword={PASSWORD}", f"postgresql://db/w?sslpassword={MASK}"),
        (f"postgresql://app:pa/{PASSWORD}@db/worldgen", MASK),  # a raw '/' in the password
        ("host=db dbname=worldgen", "host=db dbname=worldgen"),
        ("postgresql://app@db/worldgen", "postgresql://app@db/worldgen"),
    ],
)
def test_every_dsn_spelling_is_redacted(dsn: str, shown: str) -> None:
    assert redact(dsn) == shown
    assert PASSWORD not in redact(dsn)


def test_scrub_knows_libpq_passwords_as_written_and_as_read() -> None:
    dsn = f"host=db password='{PASSWORD} \\'x' dbname=w"
    text = f"auth failed for '{PASSWORD} \\'x' (read as {PASSWORD} 'x)"
    assert PASSWORD not in scrub(text, dsn)


def test_a_failing_keyword_dsn_is_logged_redacted(caplog: pytest.LogCaptureFixture) -> None:
    dsn = f"host=127.0.0.1 port=1 user=worldgen password='{PASSWORD}' dbname=worldgen"

    async def fail_reads() -> None:
        store = TieredStore(memory=MemoryStore(), postgres=PostgresStore(dsn))
        try:
            for _ in range(4):  # past the breaker's threshold: the circuit opens, logged
                assert await store.get("wg:missing") is None
        finally:
            await store.close()

    with caplog.at_level(logging.INFO, logger="worldgen.store"):
        anyio.run(fail_reads)
    assert "postgres (reads): circuit open" in caplog.text
    assert "password=***" in caplog.text
    assert PASSWORD not in caplog.text


def test_a_store_error_in_a_batch_frame_names_no_tier() -> None:
    error = StoreError("world index redis://:***@10.1.2.3:6379/0: ConnectionError('refused')")
    assert problem_of(error)["detail"] == STORE_UNAVAILABLE


def _closed_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port: int = probe.getsockname()[1]
        return port


def test_an_anonymous_503_names_no_tier(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    port = _closed_port()
    url = f"redis://:{PASSWORD}@127.0.0.1:{port}/0"
    settings = Settings(cache_dir=tmp_path, warmup=False, redis_url=url)
    body = json.dumps({**presets.get("default").to_json(), "name": "x"})
    with (
        caplog.at_level(logging.WARNING, logger="app"),
        AppThread(lambda _: create_app(settings)) as server,
        httpx.Client(base_url=server.url, timeout=30) as http,
    ):
        answer = http.post("/v1/worlds", content=body, headers={"Content-Type": "application/json"})
    assert (answer.status_code, answer.json()["detail"]) == (503, STORE_UNAVAILABLE)
    for secret in (PASSWORD, str(port), "redis", "127.0.0.1"):
        assert secret not in answer.text
    assert f"redis://:***@127.0.0.1:{port}/0" in caplog.text  # the operator's log says which
    assert PASSWORD not in caplog.text
