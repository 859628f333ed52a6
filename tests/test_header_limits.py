"""Bounded request heads on a real ``worldgen serve``: too many or too large header fields are
a 431 problem, and a header that never ends costs the server a bounded amount of memory."""

from __future__ import annotations

import socket
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
import uvicorn
from conftest import worldgen_server

from app.http_head import BoundedHttpToolsProtocol
from app.limits import MAX_FIELD_BYTES, MAX_HEAD_BYTES, MAX_HEADERS
from app.serve import http_options
from worldgen.tools.servers import LOOPBACK, ServerProcess, free_port

SOCKET_TIMEOUT_SECONDS = 30
ENDLESS_BYTES = 64 << 20
"""What each of the slow clients sends of a header line that never ends."""
ENDLESS_CLIENTS = 4
RSS_GROWTH_BOUND = 24 << 20
"""The server's peak memory may grow by this much at most while they send: a few reads of
256 KiB per connection, and the allocator's slack, not a copy of what they sent."""


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    directory = tmp_path_factory.mktemp("server")
    with worldgen_server(directory, settings={"WORLDGEN_WARMUP": "false"}) as running:
        yield running


def exchange(port: int, head: bytes) -> bytes:
    """Send ``head`` on a new connection and read the answer until the server closes it or
    sends a whole response head (b"" if the connection was reset)."""
    with socket.create_connection((LOOPBACK, port), timeout=SOCKET_TIMEOUT_SECONDS) as sock:
        try:
            sock.sendall(head)
            answer = b""
            while b"\r\n\r\n" not in answer:
                part = sock.recv(65536)
                if not part:
                    break
                answer += part
        except (ConnectionResetError, BrokenPipeError):
            return b""
        return answer


def request(*fields: tuple[str, str]) -> bytes:
    lines = [f"{name}: {value}\r\n" for name, value in (("Host", "worldgen"), *fields)]
    return ("GET /healthz HTTP/1.1\r\n" + "".join(lines) + "Connection: close\r\n\r\n").encode()


def status_of(answer: bytes) -> int:
    return int(answer.split(b" ", 2)[1]) if answer else 0


def test_an_ordinary_request_passes(server: ServerProcess) -> None:
    answer = exchange(server.port, request(("If-None-Match", '"a", "b"'), ("Accept", "*/*")))
    assert status_of(answer) == 200


@pytest.mark.parametrize(
    "fields",
    [
        [(f"X-Field-{n}", "v") for n in range(MAX_HEADERS + 1)],
        [("If-None-Match", '"' + "e" * MAX_FIELD_BYTES + '"')],
        [(f"X-Field-{n}", "v" * 6000) for n in range(6)],  # each fits, together over the bound
    ],
    ids=["count", "one-field", "all-fields"],
)
def test_too_many_or_too_large_fields_are_431(
    server: ServerProcess, fields: list[tuple[str, str]]
) -> None:
    answer = exchange(server.port, request(*fields))
    assert status_of(answer) == 431
    assert b"content-type: application/problem+json" in answer.lower()


@pytest.mark.parametrize(
    "fields",
    [
        [("If-None-Match", '"' + "e" * (1 << 20) + '"')],
        [(f"X-Field-{n}", "v") for n in range(20_000)],
    ],
    ids=["1-MB-field", "20000-fields"],
)
def test_a_huge_head_is_refused_while_it_is_read(
    server: ServerProcess, fields: list[tuple[str, str]]
) -> None:
    answer = exchange(server.port, request(*fields))
    assert status_of(answer) in (0, 431)  # answered 431 and closed (or reset: unread bytes)


def peak_rss(pid: int) -> int:
    """The peak resident memory of process ``pid`` so far, in bytes (VmHWM)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) * 1024
    raise AssertionError(f"no VmHWM for {pid}")


def send_endless_header(port: int) -> None:
    """Send a header line of ENDLESS_BYTES that never ends, until the server stops reading."""
    with socket.create_connection((LOOPBACK, port), timeout=SOCKET_TIMEOUT_SECONDS) as sock:
        piece = b"a" * 65536
        try:
            sock.sendall(b"GET /healthz HTTP/1.1\r\nHost: worldgen\r\nX-Endless: ")
            for _ in range(ENDLESS_BYTES // len(piece)):
                sock.sendall(piece)
        except (ConnectionResetError, BrokenPipeError):
            return  # refused: what a bounded server does


def test_endless_headers_keep_the_servers_memory_bounded(server: ServerProcess) -> None:
    before = peak_rss(server.pid)
    clients = [
        threading.Thread(target=send_endless_header, args=(server.port,))
        for _ in range(ENDLESS_CLIENTS)
    ]
    for thread in clients:
        thread.start()
    for thread in clients:
        thread.join()
    growth = peak_rss(server.pid) - before
    assert growth < RSS_GROWTH_BOUND, f"peak RSS grew by {growth >> 20} MiB"
    assert status_of(exchange(server.port, request())) == 200  # and it still serves


def test_serve_bounds_whichever_http_protocol_it_uses() -> None:
    options = http_options()
    assert options["http"] is BoundedHttpToolsProtocol  # httptools is in uvicorn[standard]
    assert options["h11_max_incomplete_event_size"] == MAX_HEAD_BYTES


async def _ok(scope: dict[str, object], receive: object, send: object) -> None:
    """An ASGI app answering 200 to every request."""
    assert callable(send)
    await send({"type": "http.response.start", "status": 200, "headers": []})
    await send({"type": "http.response.body", "body": b"ok"})


def test_the_h11_bound_applies_where_httptools_is_missing() -> None:
    options = {**http_options(), "http": "h11"}
    port = free_port()
    config = uvicorn.Config(_ok, host=LOOPBACK, port=port, log_level="critical", **options)
    server = uvicorn.Server(config)
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    try:
        while not server.started:
            assert thread.is_alive()
            threading.Event().wait(0.02)
        big = request(("If-None-Match", "e" * (2 * MAX_HEAD_BYTES)))
        assert status_of(exchange(port, big)) in (0, 400, 431)
        assert status_of(exchange(port, request())) == 200
    finally:
        server.should_exit = True
        thread.join(timeout=10)
