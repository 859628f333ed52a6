"""Store URLs never show a password: the redaction function, and the Redis clients' messages."""

from __future__ import annotations

import logging
import socket

import pytest

from worldgen.errors import StoreError
from worldgen.store import RedisStore, StoredValue, TieredStore
from worldgen.store.lock import FleetLock
from worldgen.store.urls import MASK, redact, scrub

PASSWORD = "s3cr3t-Pa55"

pytestmark = pytest.mark.anyio


@pytest.mark.parametrize(
    ("url", "shown"),
    [
        ("redis://cache:6379/0", "redis://cache:6379/0"),
        (f"redis://:{PASSWORD}@cache:6379/0", "redis://:***@cache:6379/0"),
        (f"redis://app:{PASSWORD}@cache:6379/0", "redis://app:***@cache:6379/0"),
        (
            f"rediss://app:{PASSWORD}@cache/2?ssl_cert_reqs=none",
            "rediss://app:***@cache/2?ssl_cert_reqs=none",
        ),
        (f"redis://:{PASSWORD}@[::1]:6379/0", "redis://:***@[::1]:6379/0"),
        (f"redis://:p%40ss{PASSWORD}@cache/0", "redis://:***@cache/0"),  # an encoded @
        (f"redis://:p@ss{PASSWORD}@cache/0", "redis://:***@cache/0"),  # a raw @
        (f"redis://cache/0?password={PASSWORD}&db=1", "redis://cache/0?password=***&db=1"),
        (
            f"unix:///run/redis.sock?db=0&password={PASSWORD}",
            "unix:///run/redis.sock?db=0&password=***",
        ),
        (f"redis://[::1:{PASSWORD}@cache/0", MASK),  # unparseable: masked whole
    ],
)
def test_redact_keeps_the_server_and_drops_the_password(url: str, shown: str) -> None:
    assert redact(url) == shown
    assert PASSWORD not in redact(url)


def test_scrub_removes_the_password_in_every_spelling() -> None:
    url = f"redis://:{PASSWORD}%21@cache/0"
    text = f"AUTH {PASSWORD}%21 failed; decoded {PASSWORD}! too"
    assert scrub(text, url) == f"AUTH {MASK} failed; decoded {MASK} too"
    assert scrub("nothing to hide", "redis://cache/0") == "nothing to hide"


def _closed_port_url() -> str:
    """A URL with a password to a loopback port nothing listens on (connections refused)."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    return f"redis://app:{PASSWORD}@127.0.0.1:{port}/0"


async def test_redis_store_errors_and_breaker_logs_hold_no_password(
    caplog: pytest.LogCaptureFixture,
) -> None:
    caplog.set_level(logging.DEBUG)
    redis = RedisStore(_closed_port_url())
    tiered = TieredStore(redis=redis)
    with pytest.raises(StoreError) as raised:
        await redis.get("key")
    assert "redis://app:***@127.0.0.1" in str(raised.value)
    for _ in range(5):  # past the breaker's threshold: it opens and says so
        await tiered.put("key", StoredValue(b"x", "text/plain", '"x"'))
    await tiered.close()
    assert "circuit open" in caplog.text
    assert "redis://app:***@127.0.0.1" in caplog.text
    assert PASSWORD not in str(raised.value) + caplog.text + repr(redis.url)


async def test_fleet_lock_errors_and_logs_hold_no_password(
    caplog: pytest.LogCaptureFixture,
) -> None:
    caplog.set_level(logging.DEBUG)
    lock = FleetLock(_closed_port_url())
    failures = []
    for _ in range(5):
        with pytest.raises(StoreError) as raised:
            await lock.acquire("key")
        failures.append(str(raised.value))
    await lock.close()
    assert "redis://app:***@127.0.0.1" in failures[0]
    assert "circuit open" in caplog.text
    assert PASSWORD not in "".join(failures) + caplog.text + lock.url
