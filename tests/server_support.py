"""What the tests that load a real ``worldgen serve`` share: its worker processes and their
memory, the chunks the players ask first and the library's bytes of them, and clients that
never read."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import re
import socket
from pathlib import Path

from urls import world_url

from app.urls import pinned_world, templates_of
from worldgen import World
from worldgen.formats.chunk import encode_chunk, get_format
from worldgen.tools.loadtest import LoadTest, Player

SLOW_BATCH_PRESET = "caves"
"""Its GLBs at cy = -1 are 70 to 150 KB: the biggest chunks a client can ask."""
RECEIVE_BUFFER_BYTES = 4096
"""A slow client's socket receive buffer: it takes in almost nothing."""
SOCKET_TIMEOUT_SECONDS = 30.0


def worker_pids(master: int) -> list[int]:
    """The uvicorn worker processes of ``master`` (its spawned children; not the tracker)."""
    children: list[int] = []
    for task in Path(f"/proc/{master}/task").iterdir():
        with contextlib.suppress(OSError):
            children += [int(pid) for pid in (task / "children").read_text().split()]
    workers = []
    for pid in children:
        with contextlib.suppress(OSError):
            if b"spawn_main" in Path(f"/proc/{pid}/cmdline").read_bytes():
                workers.append(pid)
    return sorted(workers)


def rss_mib(pid: int) -> float | None:
    """Resident memory of ``pid`` in MiB, or None once it is gone."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    found = re.search(r"^VmRSS:\s+(\d+) kB", status, flags=re.MULTILINE)
    return int(found.group(1)) / 1024 if found else None


def first_views(test: LoadTest) -> list[str]:
    """Every chunk the players of ``test`` ask for where they start."""
    template = templates_of(pinned_world(test.preset), test.seed)["chunk"]
    return sorted({path for i in range(test.players) for path in Player(test, i, template).view()})


CHUNK_PATH = re.compile(
    r"^/v1/g/\d+/worlds/([\w@]+)/(-?\d+)/chunks/(-?\d+)/(-?\d+)/(-?\d+)\.(\w+)$"
)


@dataclasses.dataclass
class Reference:
    """The library's bytes of chunk paths (of preset worlds), computed once each."""

    worlds: dict[tuple[str, int], World] = dataclasses.field(default_factory=dict)
    known: dict[str, bytes] = dataclasses.field(default_factory=dict)

    def of(self, path: str) -> bytes:
        """The bytes the service must answer for ``path`` (identity-coded)."""
        if path not in self.known:
            found = CHUNK_PATH.match(path)
            assert found is not None, path
            name = found.group(1)
            seed, cx, cy, cz = (int(part) for part in found.groups()[1:5])
            world = self.worlds.setdefault((name, seed), World(seed, name))
            chunk = world.chunk(cx, cy, cz)
            self.known[path] = encode_chunk(world, chunk, get_format(found.group(6))).data
        return self.known[path]


def open_slow_batch(port: int, seed: int) -> tuple[socket.socket, int]:
    """Send a 256-chunk batch of big chunks and read only its status line; the caller then
    reads (almost) nothing."""
    chunks = [[x, -1, z] for x in range(16) for z in range(16)]
    body = json.dumps({"format": "glb", "chunks": chunks}).encode()
    connection = socket.socket()
    connection.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
    connection.settimeout(SOCKET_TIMEOUT_SECONDS)
    connection.connect(("127.0.0.1", port))
    connection.sendall(
        f"POST {world_url(seed, pinned_world(SLOW_BATCH_PRESET))}/batch HTTP/1.1\r\n"
        "Host: 127.0.0.1\r\n"
        f"Content-Type: application/json\r\nContent-Length: {len(body)}\r\n\r\n".encode()
        + body
    )
    status_line = connection.recv(64).split(b"\r\n", 1)[0]
    return connection, int(status_line.split()[1])
