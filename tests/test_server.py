"""The app under a real uvicorn server on loopback: HTTP round trips and graceful shutdown."""

from __future__ import annotations

import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from prometheus_client.parser import text_string_to_metric_families
from urls import world_url

from app.main import create_app
from app.settings import Settings
from worldgen.formats.batchstream import read_frames
from worldgen.tools.client import ApiError, WorldgenClient
from worldgen.tools.servers import AppThread


def server_thread(cache_dir: Path, **settings: Any) -> AppThread:
    """The app with ``settings`` (and its cache in ``cache_dir``), not warming up, in a thread."""
    return AppThread(
        lambda port: create_app(Settings(cache_dir=cache_dir, port=port, warmup=False, **settings))
    )


@pytest.fixture
def server(tmp_path: Path) -> Iterator[AppThread]:
    running = server_thread(tmp_path / "cache")
    running.start()
    try:
        yield running
    finally:
        running.stop()


CHUNK_ROUTE = "/v1/g/{generator}/worlds/{world}/{seed}/chunks/{cx}/{cy}/{cz}.{fmt}"


def chunk_answers(server: AppThread) -> dict[str, float]:
    """The server's count of chunk GETs by status, and of chunks generated (``/metrics``)."""
    text = httpx.get(f"{server.url}/metrics").text
    counts: dict[str, float] = {}
    for family in text_string_to_metric_families(text):
        for sample in family.samples:
            if sample.name == "worldgen_generations_total":
                counts["generated"] = sample.value
            elif (
                sample.name == "worldgen_http_requests_total"
                and sample.labels["route"] == CHUNK_ROUTE
                and sample.labels["method"] == "GET"
            ):
                counts[sample.labels["status"]] = sample.value
    return counts


def test_client_round_trip_with_revalidation(server: AppThread) -> None:
    with WorldgenClient(server.url) as client:
        ids = client.voxels(42, 0, 0, 0)
        assert ids.shape == (32, 32, 32)
        before = chunk_answers(server)
        first = client.chunk(42, 0, 0, 0, "glb")
        assert chunk_answers(server) == {**before, "200": 2.0, "generated": 2.0}
        second = client.chunk(42, 0, 0, 0, "glb")  # a 304 under the hood
        assert chunk_answers(server) == {**before, "200": 2.0, "304": 1.0, "generated": 2.0}
        assert first == second
        assert first[:4] == b"glTF"
        assert client.info()["chunk_size"] == 32
        frames = list(client.batch(42, [(0, 0, 0), (0, 1, 0)], fmt="rle"))
        assert frames[-1].is_end
        with pytest.raises(ApiError) as info:
            client.chunk(42, 0, 99, 0)
        assert info.value.status == 422
        assert info.value.problem["parameter"] == "cy"


def test_revalidation_over_the_wire(server: AppThread) -> None:
    with httpx.Client(base_url=server.url) as http:
        first = http.get(f"{world_url(1)}/chunks/0/0/0.glb")
        again = http.get(
            f"{world_url(1)}/chunks/0/0/0.glb", headers={"If-None-Match": first.headers["etag"]}
        )
    assert (first.status_code, again.status_code) == (200, 304)
    assert first.headers["x-cache"] == "miss"


def test_graceful_shutdown_finishes_an_in_flight_batch(tmp_path: Path) -> None:
    server = server_thread(tmp_path / "cache")
    server.start()
    chunks = [[x, 0, z] for x in range(8) for z in range(8)]
    received: list[bytes] = []
    with (
        httpx.Client(base_url=server.url, timeout=60) as http,
        http.stream(
            "POST", f"{world_url(5)}/batch", json={"format": "glb", "chunks": chunks}
        ) as response,
    ):
        stream = response.iter_bytes()
        received.append(next(stream))
        stopper = threading.Thread(target=server.stop)
        stopper.start()  # SIGTERM-like: stop accepting, let in-flight requests finish
        received.extend(stream)
    stopper.join(timeout=60)
    frames = list(read_frames(received))
    assert frames[-1].header == {"end": True, "chunks": 64, "errors": 0, "length": 0}
    assert not server.running
    with pytest.raises(httpx.ConnectError):
        httpx.get(f"{server.url}/healthz")
