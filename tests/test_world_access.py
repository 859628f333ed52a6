"""Who may create worlds, and how often: the rate limit of ``POST /v1/worlds`` against spelt
X-Forwarded-For headers (a real ``worldgen serve``, and real nginx in front of one), wrong API
keys and refused bodies, fleet-wide through a real Redis, and the media type a browser's
cross-origin form cannot send."""

from __future__ import annotations

import asyncio
import contextlib
import itertools
import json
import shutil
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from conftest import RedisServer, load_script, unavailable, worldgen_server

from app.main import create_app
from app.ratelimit import REDIS_DEADLINE_SECONDS, SharedRateLimiter
from app.routes.worlds import MAX_CONFIG_BYTES
from app.settings import Settings
from worldgen.terrain import presets
from worldgen.tools.servers import AppThread, ServerProcess

PROBLEM = "application/problem+json"
TIMEOUT_SECONDS = 60
PROXY_ADDRESS = "127.0.0.5"
"""The address nginx connects to the replica from (``proxy_bind``): not loopback's usual
127.0.0.1, as in a deployment where the proxy is another host."""


def custom(name: str, **changes: Any) -> dict[str, Any]:
    """The default preset's JSON renamed (a new digest), with top-level ``changes``."""
    return {**presets.get("default").to_json(), "name": name, **changes}


def post(http: httpx.Client, name: str, **headers: str) -> httpx.Response:
    """POST a new config named ``name`` as JSON, with ``headers``."""
    body = json.dumps(custom(name)).encode()
    return http.post(
        "/v1/worlds", content=body, headers={"Content-Type": "application/json", **headers}
    )


def client(url: str, source: str = "127.0.0.1") -> httpx.Client:
    """An HTTP client of ``url`` connecting from the loopback address ``source``."""
    transport = httpx.HTTPTransport(local_address=source)
    return httpx.Client(base_url=url, transport=transport, timeout=TIMEOUT_SECONDS)


@pytest.fixture
def serve(tmp_path: Path) -> Iterator[Any]:
    """Start in-process servers with given settings; all are stopped at the end of the test."""
    running: list[AppThread] = []
    clients: list[httpx.Client] = []

    def start(name: str = "a", **settings: Any) -> httpx.Client:
        cache = tmp_path / name
        server = AppThread(
            lambda port: create_app(Settings(cache_dir=cache, port=port, warmup=False, **settings))
        )
        server.start()
        running.append(server)
        clients.append(httpx.Client(base_url=server.url, timeout=TIMEOUT_SECONDS))
        return clients[-1]

    yield start
    for http in clients:
        http.close()
    for server in running:
        server.stop()


@pytest.fixture
def replica(tmp_path: Path) -> Iterator[Any]:
    """Start ``worldgen serve`` with given ``WORLDGEN_*`` settings, not warming up; stopped at
    the end of the test."""
    numbers = itertools.count()
    with contextlib.ExitStack() as running:

        def start(**settings: str) -> ServerProcess:
            directory = tmp_path / f"replica-{next(numbers)}"
            directory.mkdir()
            server = worldgen_server(directory, settings={"WORLDGEN_WARMUP": "false", **settings})
            return running.enter_context(server)

        yield start


def test_a_spelt_forwarded_for_does_not_dodge_the_limit(replica: Any) -> None:
    with client(replica().url) as http:
        answers = [
            post(http, f"w{n}", **{"X-Forwarded-For": f"203.0.113.{n}"}).status_code
            for n in range(12)
        ]
    assert answers == [201] * 10 + [429] * 2


def edge(upstream: ServerProcess, root: Path) -> ServerProcess:
    """docker/nginx.conf's nginx in front of ``upstream``, connecting from PROXY_ADDRESS; not
    started (the test is skipped where nginx is not installed)."""
    if shutil.which("nginx") is None and not Path("/usr/sbin/nginx").exists():
        unavailable("nginx is not installed (make test installs it)")
    nginx: ServerProcess = load_script("edge").edge_process([f"127.0.0.1:{upstream.port}"], root)
    config = root / "nginx.conf"
    text = config.read_text()
    assert "proxy_http_version 1.1;\n" in text
    bind = f"proxy_http_version 1.1;\nproxy_bind {PROXY_ADDRESS};\n"
    config.write_text(text.replace("proxy_http_version 1.1;\n", bind))
    return nginx


def test_behind_a_trusted_proxy_each_client_has_its_own_budget(
    replica: Any, tmp_path: Path
) -> None:
    upstream = replica(WORLDGEN_TRUSTED_PROXIES=PROXY_ADDRESS, WORLDGEN_WORLDS_POST_BURST="2")
    with (
        edge(upstream, tmp_path / "edge") as nginx,
        client(nginx.url, "127.0.0.2") as first,
        client(nginx.url, "127.0.0.3") as second,
    ):
        assert [post(first, "a").status_code, post(first, "b").status_code] == [201, 201]
        spelt = post(first, "c", **{"X-Forwarded-For": "127.0.0.9"})  # nginx appends the real one
        assert (spelt.status_code, spelt.headers["content-type"]) == (429, PROBLEM)
        assert post(second, "d").status_code == 201  # not nginx's address, shared by all


def test_the_trusted_proxies_setting_takes_addresses_and_networks() -> None:
    settings = Settings(trusted_proxies="172.30.0.10, 10.0.0.0/8,::1", warmup=False)
    assert settings.trusted_proxies == ["172.30.0.10", "10.0.0.0/8", "::1"]
    assert Settings(warmup=False).trusted_proxies == []
    with pytest.raises(ValueError, match="neither an IP address nor a network"):
        Settings(trusted_proxies="nginx", warmup=False)


def test_wrong_api_keys_count_toward_the_limit(serve: Any) -> None:
    http = serve(api_keys="the-key", worlds_post_burst=3, worlds_posts_per_minute=1)
    wrong = [post(http, f"w{n}", Authorization=f"Bearer guess-{n}").status_code for n in range(5)]
    assert wrong == [401, 401, 401, 429, 429]
    assert post(http, "mine", Authorization="Bearer the-key").status_code == 201  # its own bucket


def test_refused_bodies_spend_no_token(serve: Any) -> None:
    http = serve(worlds_post_burst=2, worlds_posts_per_minute=1)
    headers = {"Content-Type": "application/json"}
    too_large = b"{" + b" " * MAX_CONFIG_BYTES + b"}"
    for _ in range(3):
        assert http.post("/v1/worlds", content=too_large, headers=headers).status_code == 413
        assert http.post("/v1/worlds", content=b"{not json", headers=headers).status_code == 422
        assert http.post("/v1/worlds", json=custom("x", min_y="low")).status_code == 422
        assert http.post("/v1/worlds", content=b"{}", headers={}).status_code == 415
    assert [post(http, "a").status_code, post(http, "b").status_code] == [201, 201]
    assert post(http, "c").status_code == 429


def test_the_limit_is_fleet_wide_through_redis(serve: Any, redis_server: RedisServer) -> None:
    settings = {"redis_url": redis_server.url, "worlds_post_burst": 3, "worlds_posts_per_minute": 1}
    one, two = serve("one", **settings), serve("two", **settings)
    assert [post(one, "a").status_code, post(two, "b").status_code] == [201, 201]
    assert post(one, "c").status_code == 201
    refused = post(two, "d")  # the fourth of the client's posts, whichever replica answers
    assert (refused.status_code, refused.headers["content-type"]) == (429, PROBLEM)
    assert 1 <= int(refused.headers["retry-after"]) <= 60


@pytest.mark.parametrize("failure", ["kill", "pause"])
def test_a_failing_redis_leaves_the_limit_in_process(
    redis_server: RedisServer, failure: str
) -> None:
    async def takes() -> tuple[list[float], float]:
        limiter = SharedRateLimiter(1 / 60, 2, redis_url=redis_server.url)
        try:
            first = await limiter.take("c")  # from Redis's bucket
            getattr(redis_server, failure)()
            started = time.monotonic()
            degraded = [await limiter.take("c") for _ in range(3)]
            return [first, *degraded], time.monotonic() - started
        finally:
            await limiter.close()

    (first, *degraded), seconds = asyncio.run(takes())
    assert first == 0.0
    # In process: a full bucket of its own, then refusals, never an error.
    assert degraded[:2] == [0.0, 0.0]
    assert degraded[2] == pytest.approx(60, abs=1)
    assert seconds < 3 * REDIS_DEADLINE_SECONDS + 1  # a stalled Redis is waited for briefly


def test_a_post_while_redis_is_down_is_limited_in_process(
    serve: Any, redis_server: RedisServer
) -> None:
    http = serve(redis_url=redis_server.url, worlds_post_burst=2, worlds_posts_per_minute=1)
    assert post(http, "a").status_code == 201
    redis_server.kill()
    # The world index cannot record a world without Redis (503); the limiter goes on in
    # process (a full bucket of its own), and nothing is a 500.
    answers = [post(http, f"w{n}") for n in range(3)]
    assert [answer.status_code for answer in answers] == [503, 503, 429]
    assert {answer.headers["content-type"] for answer in answers} == {PROBLEM}


@pytest.mark.parametrize(
    "content_type",
    [
        None,
        "text/plain",
        "text/plain; charset=utf-8",
        "application/x-www-form-urlencoded",
        "multipart/form-data; boundary=x",
        "application/jsonx",
        "text/json",
    ],
)
def test_a_config_not_sent_as_json_is_415(serve: Any, content_type: str | None) -> None:
    headers = {} if content_type is None else {"Content-Type": content_type}
    body = json.dumps(custom("csrf")).encode()
    answer = serve().post("/v1/worlds", content=body, headers=headers)
    assert (answer.status_code, answer.headers["content-type"]) == (415, PROBLEM)
    assert answer.json()["type"] == "urn:worldgen:problem:unsupported-media-type"
    assert answer.headers["accept-post"] == "application/json"


@pytest.mark.parametrize(
    "content_type",
    [
        "application/json",
        "application/json; charset=utf-8",
        "Application/JSON",
        "application/vnd.worldgen.config+json",
    ],
)
def test_a_config_sent_as_json_is_accepted(serve: Any, content_type: str) -> None:
    body = json.dumps(custom("json")).encode()
    answer = serve().post("/v1/worlds", content=body, headers={"Content-Type": content_type})
    assert answer.status_code == 201


def test_the_contract_documents_415(serve: Any) -> None:
    post_world = serve().get("/openapi.json").json()["paths"]["/v1/worlds"]["post"]
    assert "415" in post_world["responses"]
    assert "Accept-Post" in post_world["responses"]["415"]["headers"]
