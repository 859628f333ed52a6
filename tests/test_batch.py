"""Batches under slow clients and hostile bodies: bounded memory, a cap on batches, a cheap 413.

The memory test runs a real ``worldgen serve`` process and real clients that send a batch and
then read nothing (a small receive buffer, as a phone on a bad link has): the server must
generate only a small window ahead of what it has sent, so eight such batches of 256 chunks
cost it tens of MB, not the hundreds that generating every chunk at once did.
"""

from __future__ import annotations

import json
import re
import socket
import time
import tracemalloc
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from conftest import worldgen_server
from fastapi.testclient import TestClient
from urls import world_url

from app.main import MAX_BODY_BYTES, create_app
from app.routes.batch import MAX_BATCH_CHUNKS
from app.settings import Settings
from worldgen.formats.batchstream import read_frames
from worldgen.tools.servers import ServerProcess

SLOW_BATCHES = 8
"""Concurrent slow batches: the default cap, and what the issue measured (133 -> 533 MiB)."""
CHUNKS_PER_BATCH = 256
PRESET = "caves@1"
"""Its chunks are big (70 to 150 KB as GLB at cy = -1), as the worst case a client can ask."""
RSS_GROWTH_BOUND_MIB = 64.0
"""What eight unread batches may add to the server: tens of MB (a window of frames each, the
socket buffers, allocator slack), not the ~200 MB of frames and cached chunks of 2,048."""
QUIET_SAMPLES = 3
"""The server counts as done generating once this many answers of ``/metrics`` in a row show
no work admitted in any lane and the same generation count. A paused or slow server cannot
fake it (nothing it has admitted leaves its lanes while it stands still), as it could a
generation count that held still for a while on the test's clock."""
QUIET_TIMEOUT_SECONDS = 120.0
POLL_SECONDS = 0.1
SEND_TIMEOUT_SECONDS = 2.0
"""The send timeout of the server whose stalled readers are let go."""
RECEIVE_BUFFER_BYTES = 4096
"""The slow clients' socket receive buffer: they take in almost nothing."""
REQUEST_TIMEOUT_SECONDS = 60.0
HUGE_BODY_COORDINATES = 130_000
"""The issue's hostile body: 130,000 coordinates fit in the 1 MiB body limit."""
HUGE_BODY_PEAK_BOUND = 4 * MAX_BODY_BYTES
"""Python memory a refused 1 MiB body may cost in-process (the body and a copy or two, on the
client's side and the server's); parsing it into lists took over 20 MB."""


def _batch_request(port: int, seed: int, chunks: list[list[int]]) -> bytes:
    body = json.dumps({"format": "glb", "chunks": chunks}).encode()
    head = (
        f"POST {world_url(seed, PRESET)}/batch HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\n"
        f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n\r\n"
    )
    return head.encode() + body


def _open_slow_batch(port: int, seed: int, chunks: list[list[int]]) -> tuple[socket.socket, int]:
    """Send a batch and read only its status line; the caller then reads (almost) nothing."""
    connection = socket.socket()
    connection.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
    connection.settimeout(REQUEST_TIMEOUT_SECONDS)
    connection.connect(("127.0.0.1", port))
    connection.sendall(_batch_request(port, seed, chunks))
    status_line = connection.recv(64).split(b"\r\n", 1)[0]
    return connection, int(status_line.split()[1])


def _rss_mib(pid: int) -> float:
    status = Path(f"/proc/{pid}/status").read_text()
    found = re.search(r"^VmRSS:\s+(\d+) kB", status, flags=re.MULTILINE)
    assert found is not None
    return int(found.group(1)) / 1024


def _metric(text: str, name: str) -> float:
    found = re.search(rf"^{name} (\S+)$", text, flags=re.MULTILINE)
    assert found is not None, name
    return float(found.group(1))


def _wait_until_quiet(url: str) -> float:
    """The generation count once the server has stopped generating: ``QUIET_SAMPLES`` answers
    in a row with nothing queued or running and no new generation."""
    deadline = time.monotonic() + QUIET_TIMEOUT_SECONDS
    last, quiet = -1.0, 0
    while quiet < QUIET_SAMPLES:
        assert time.monotonic() < deadline, "the server kept generating"
        text = httpx.get(f"{url}/metrics", timeout=REQUEST_TIMEOUT_SECONDS).text
        now = _metric(text, "worldgen_generations_total")
        idle = _metric(text, "worldgen_queue_depth") == 0
        quiet = quiet + 1 if idle and now == last else 0
        last = now
        time.sleep(POLL_SECONDS)
    return last


def _grid(count: int) -> list[list[int]]:
    side = int(count**0.5)
    return [[x, -1, z] for x in range(side) for z in range(count // side)]


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    process = worldgen_server(
        tmp_path_factory.mktemp("batch-server"),
        settings={
            "WORLDGEN_GENERATION_THREADS": "2",
            "WORLDGEN_DISK_CACHE_MB": "0",
            # The stalled readers here must hold their slots for the whole test.
            "WORLDGEN_BATCH_SEND_TIMEOUT_SECONDS": str(10 * REQUEST_TIMEOUT_SECONDS),
        },
    )
    process.start()
    try:
        yield process
    finally:
        process.stop()


@pytest.mark.slow
def test_readers_that_stop_reading_lose_their_slots_after_the_send_timeout(
    tmp_path: Path,
) -> None:
    process = worldgen_server(
        tmp_path,
        settings={
            "WORLDGEN_GENERATION_THREADS": "2",
            "WORLDGEN_DISK_CACHE_MB": "0",
            "WORLDGEN_BATCH_SEND_TIMEOUT_SECONDS": str(SEND_TIMEOUT_SECONDS),
        },
    )
    process.start()
    chunks = _grid(CHUNKS_PER_BATCH)
    opened = [_open_slow_batch(process.port, seed, chunks) for seed in range(SLOW_BATCHES)]
    try:
        assert [status for _, status in opened] == [200] * SLOW_BATCHES
        full = httpx.post(
            f"{process.url}{world_url(7)}/batch",
            json={"format": "rle", "chunks": [[0, 0, 0]]},
            timeout=REQUEST_TIMEOUT_SECONDS,
        )
        assert full.status_code == 503  # every slot is held by a reader that does not read
        # Each stalled stream ends once a frame waited the send timeout, though its client
        # keeps the connection open and still reads nothing: the slots are free again.
        deadline = time.monotonic() + REQUEST_TIMEOUT_SECONDS
        while process.log_text().count("for the client to read") < SLOW_BATCHES:
            assert time.monotonic() < deadline, process.log_text()[-2000:]
            time.sleep(POLL_SECONDS)
        probe = httpx.post(
            f"{process.url}{world_url(7)}/batch",
            json={"format": "rle", "chunks": [[0, 0, 0]]},
            timeout=REQUEST_TIMEOUT_SECONDS,
        )
        assert probe.status_code == 200, "the stalled readers still hold the slots"
    finally:
        for connection, _ in opened:
            connection.close()
        process.stop()


@pytest.mark.slow
def test_slow_readers_cost_a_window_not_their_batches(server: ServerProcess) -> None:
    pid = server.pid
    chunks = _grid(CHUNKS_PER_BATCH)
    before = _rss_mib(pid)
    opened = [_open_slow_batch(server.port, seed, chunks) for seed in range(1, SLOW_BATCHES + 1)]
    try:
        assert [status for _, status in opened] == [200] * SLOW_BATCHES
        generated = _wait_until_quiet(server.url)
        grown = _rss_mib(pid) - before
        print(f"\n{SLOW_BATCHES} unread batches: RSS +{grown:.1f} MiB, {generated:.0f} generated")
        assert grown < RSS_GROWTH_BOUND_MIB
        assert generated < CHUNKS_PER_BATCH  # of 2,048 asked: a window per batch, not all
        # Beyond the cap a batch is refused before any work, with a hint when to come back.
        refused = httpx.post(
            f"{server.url}{world_url(99)}/batch",
            json={"chunks": [[0, 0, 0]]},
            timeout=REQUEST_TIMEOUT_SECONDS,
        )
        assert refused.status_code == 503
        assert refused.headers["content-type"] == "application/problem+json"
        assert refused.json()["type"] == "urn:worldgen:problem:overloaded"
        assert int(refused.headers["retry-after"]) >= 1
        # Plain chunk requests still get in while the batches wait for their readers.
        single = httpx.get(f"{server.url}{world_url(99)}/chunks/0/0/0.glb", timeout=60)
        assert single.status_code == 200
    finally:
        for connection, _ in opened:
            connection.close()


@pytest.mark.slow
def test_an_abandoned_batch_gives_its_slot_back(server: ServerProcess) -> None:
    chunks = _grid(CHUNKS_PER_BATCH)
    for round_ in range(2):  # twice the cap in turn: each closed batch frees its slot
        opened = [
            _open_slow_batch(server.port, 100 * round_ + seed, chunks)
            for seed in range(SLOW_BATCHES)
        ]
        for connection, _ in opened:
            connection.close()
        assert [status for _, status in opened] == [200] * SLOW_BATCHES
        deadline = time.monotonic() + REQUEST_TIMEOUT_SECONDS
        while True:  # the server notices the disconnects within moments
            probe = httpx.post(
                f"{server.url}{world_url(7)}/batch",
                json={"format": "rle", "chunks": [[0, 0, 0]]},
                timeout=REQUEST_TIMEOUT_SECONDS,
            )
            if probe.status_code == 200 or time.monotonic() > deadline:
                break
            time.sleep(POLL_SECONDS)
        assert probe.status_code == 200


@pytest.mark.slow
def test_a_reader_that_keeps_up_gets_every_chunk(server: ServerProcess) -> None:
    chunks = _grid(CHUNKS_PER_BATCH)
    with (
        httpx.Client(base_url=server.url, timeout=REQUEST_TIMEOUT_SECONDS) as http,
        http.stream(
            "POST",
            f"{world_url(3, PRESET)}/batch",
            json={"format": "rle", "chunks": chunks},
        ) as response,
    ):
        assert response.status_code == 200
        frames = list(read_frames(response.iter_bytes()))
    assert frames[-1].header == {"end": True, "chunks": 256, "errors": 0, "length": 0}
    assert sorted(f.header["chunk"] for f in frames[:-1]) == sorted(chunks)
    sample = next(f for f in frames[:-1] if f.header["chunk"] == [5, -1, 7])
    single = httpx.get(
        f"{server.url}{world_url(3, PRESET)}/chunks/5/-1/7.rle",
        headers={"Accept-Encoding": "identity"},
    )
    assert sample.payload == single.content


# --- bodies ------------------------------------------------------------------------------


@pytest.fixture
def client(tmp_path: Path) -> Iterator[TestClient]:
    settings = Settings(cache_dir=tmp_path / "cache", warmup=False)
    with TestClient(create_app(settings)) as client:
        yield client


def test_a_huge_coordinate_list_is_refused_before_it_is_parsed(client: TestClient) -> None:
    body = json.dumps(
        {"chunks": [[0, 0, 0]] * HUGE_BODY_COORDINATES}, separators=(",", ":")
    ).encode()
    assert len(body) <= MAX_BODY_BYTES  # under the body limit: only the chunk bound stops it
    tracemalloc.start()
    started = time.perf_counter()
    response = client.post(
        f"{world_url(42)}/batch", content=body, headers={"Content-Type": "application/json"}
    )
    elapsed_ms = (time.perf_counter() - started) * 1000
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    print(
        f"\n1 MiB of 130,000 coordinates: 413 in {elapsed_ms:.1f} ms, peak {peak / 2**20:.1f} MiB"
    )
    assert response.status_code == 413
    assert response.headers["content-type"] == "application/problem+json"
    assert "at most 256 chunks" in response.json()["detail"]
    assert peak < HUGE_BODY_PEAK_BOUND


@pytest.mark.parametrize(
    "chunks",
    [
        [[0, 0, 0]] * 257,  # just over: counted after parsing
        [[0, 0, 0]] * 400,  # far over: refused by the '[' count before parsing
    ],
)
def test_too_many_chunks_is_413_either_way(client: TestClient, chunks: list[list[int]]) -> None:
    response = client.post(f"{world_url(42)}/batch", json={"chunks": chunks})
    assert response.status_code == 413
    assert response.headers["content-type"] == "application/problem+json"


def test_brackets_in_the_strings_do_not_refuse_a_valid_batch(client: TestClient) -> None:
    # The longest strings a body may hold, all brackets, in 256 chunks: parsed, not refused as
    # too big or too deep. The versioned POST: the format is unknown.
    chunks = [[0, 0, 0]] * 256
    response = client.post(f"{world_url(42)}/batch", json={"format": "[" * 16, "chunks": chunks})
    assert response.status_code == 404
    assert response.json()["parameter"] == "format"
    # The unversioned POST, whose body names the world too: the world is looked up first.
    response = client.post(
        "/v1/worlds/42/batch", json={"format": "[" * 16, "preset": "[" * 64, "chunks": chunks}
    )
    assert response.status_code == 404
    assert response.json()["parameter"] == "preset"


def test_the_model_bounds_the_list_at_the_settings_limit() -> None:
    bounds = Settings.model_fields["batch_max_chunks"].metadata
    assert [b.le for b in bounds if hasattr(b, "le")] == [MAX_BATCH_CHUNKS]
    # The model takes the most any setting allows; each app's contract says its own limit.
    for limit in (256, MAX_BATCH_CHUNKS):
        app = create_app(Settings(warmup=False, batch_max_chunks=limit))
        schema = app.openapi()["components"]["schemas"]
        assert schema["BatchRequest"]["properties"]["chunks"]["maxItems"] == limit
