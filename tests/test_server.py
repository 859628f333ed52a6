"""The app under a real uvicorn server on loopback: HTTP round trips and graceful shutdown."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
import uvicorn

from app.main import create_app
from app.settings import Settings
from worldgen.formats.batchstream import read_frames
from worldgen.tools.client import ApiError, WorldgenClient


class ServerThread:
    """A uvicorn server running the app in a background thread, on a loopback port of its own.

    The listening socket is bound before uvicorn starts (port 0: the system picks a free one),
    so no other process can take the port in between.
    """

    def __init__(self, cache_dir: Path, **settings: Any) -> None:
        self.socket = socket.socket()
        self.socket.bind(("127.0.0.1", 0))
        self.port: int = self.socket.getsockname()[1]
        app = create_app(Settings(cache_dir=cache_dir, port=self.port, warmup=False, **settings))
        config = uvicorn.Config(app, log_level="warning", timeout_graceful_shutdown=30)
        self.server = uvicorn.Server(config)
        self.thread = threading.Thread(
            target=self.server.run, kwargs={"sockets": [self.socket]}, daemon=True
        )

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def start(self) -> None:
        self.thread.start()
        deadline = time.monotonic() + 60
        while not self.server.started:
            assert time.monotonic() < deadline, "uvicorn did not start"
            assert self.thread.is_alive(), "uvicorn exited"
            time.sleep(0.02)

    def stop(self) -> None:
        self.server.should_exit = True
        self.thread.join(timeout=60)
        self.socket.close()


@pytest.fixture
def server(tmp_path: Path) -> Iterator[ServerThread]:
    running = ServerThread(tmp_path / "cache")
    running.start()
    try:
        yield running
    finally:
        running.stop()


def test_client_round_trip_with_revalidation(server: ServerThread) -> None:
    with WorldgenClient(server.url) as client:
        ids = client.voxels(42, 0, 0, 0)
        assert ids.shape == (32, 32, 32)
        first = client.chunk(42, 0, 0, 0, "glb")
        second = client.chunk(42, 0, 0, 0, "glb")  # a 304 under the hood
        assert first == second
        assert first[:4] == b"glTF"
        assert client.info()["chunk_size"] == 32
        frames = list(client.batch(42, [(0, 0, 0), (0, 1, 0)], fmt="rle"))
        assert frames[-1].is_end
        with pytest.raises(ApiError) as info:
            client.chunk(42, 0, 99, 0)
        assert info.value.status == 422
        assert info.value.problem["parameter"] == "cy"


def test_revalidation_over_the_wire(server: ServerThread) -> None:
    with httpx.Client(base_url=server.url) as http:
        first = http.get("/v1/worlds/1/chunks/0/0/0.glb")
        again = http.get(
            "/v1/worlds/1/chunks/0/0/0.glb", headers={"If-None-Match": first.headers["etag"]}
        )
    assert (first.status_code, again.status_code) == (200, 304)
    assert first.headers["x-cache"] == "miss"


def test_graceful_shutdown_finishes_an_in_flight_batch(tmp_path: Path) -> None:
    server = ServerThread(tmp_path / "cache")
    server.start()
    chunks = [[x, 0, z] for x in range(8) for z in range(8)]
    received: list[bytes] = []
    with (
        httpx.Client(base_url=server.url, timeout=60) as http,
        http.stream(
            "POST", "/v1/worlds/5/batch", json={"format": "glb", "chunks": chunks}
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
    assert not server.thread.is_alive()
    with pytest.raises(httpx.ConnectError):
        httpx.get(f"{server.url}/healthz")
