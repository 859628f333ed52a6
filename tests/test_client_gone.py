"""A client that closes its connection while its tile waits for a background thread: the tile
is not rendered for nobody (a real ``worldgen serve``: only a real server disconnects)."""

from __future__ import annotations

import re
import socket
import threading
import time
from collections.abc import Callable
from pathlib import Path

import httpx
import pytest
from conftest import worldgen_server
from urls import world_url

pytestmark = pytest.mark.slow

SEED = 12
BUSY_TILE = f"{world_url(SEED)}/tiles/0/0/0.png"
"""A zoom-0 tile: about a second of one thread's work, which holds the one background thread."""
ABANDONED_TILE = f"{world_url(SEED)}/tiles/0/-1/0.png"
POLL_SECONDS = 0.05
TIMEOUT_SECONDS = 120.0


def _metric(url: str, name: str) -> float:
    text = httpx.get(f"{url}/metrics", timeout=TIMEOUT_SECONDS).text
    found = re.search(rf"^{re.escape(name)} (\S+)$", text, flags=re.MULTILINE)
    assert found is not None, name
    return float(found.group(1))


def _lane_items(url: str) -> float:
    return _metric(url, 'worldgen_lane_items{lane="background"}')


def _wait_for(condition: Callable[[], bool], what: str) -> None:
    deadline = time.monotonic() + TIMEOUT_SECONDS
    while not condition():
        assert time.monotonic() < deadline, what
        time.sleep(POLL_SECONDS)


def test_a_tile_whose_client_left_before_it_started_is_not_rendered(tmp_path: Path) -> None:
    settings = {"WORLDGEN_GENERATION_THREADS": "1", "WORLDGEN_DISK_CACHE_MB": "0"}
    with worldgen_server(tmp_path, settings=settings) as server:
        busy: list[httpx.Response] = []
        holder = threading.Thread(
            target=lambda: busy.append(httpx.get(server.url + BUSY_TILE, timeout=TIMEOUT_SECONDS))
        )
        holder.start()
        _wait_for(lambda: _lane_items(server.url) == 1, "the busy tile was admitted")
        leaving = socket.create_connection(("127.0.0.1", server.port))
        leaving.sendall(f"GET {ABANDONED_TILE} HTTP/1.1\r\nHost: 127.0.0.1\r\n\r\n".encode())
        _wait_for(lambda: _lane_items(server.url) == 2, "the second tile waits for the thread")
        leaving.close()  # before its turn: nobody waits for it any more
        _wait_for(lambda: _lane_items(server.url) == 1, "the abandoned tile left the lane")
        holder.join()
        assert busy[0].status_code == 200
        assert _metric(server.url, 'worldgen_lane_cancelled_total{lane="background"}') == 1
        again = httpx.get(server.url + ABANDONED_TILE, timeout=TIMEOUT_SECONDS)
        assert (again.status_code, again.headers["x-cache"]) == (200, "miss")  # never stored
        assert _metric(server.url, "worldgen_work_started_total") == 3
