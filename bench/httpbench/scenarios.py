"""What the benchmark requests: the chunks, the request plans and the answers they must get.

- **hits**: 64 GLB chunks near the surface (seed 42, cx and cz in 0..7, cy 0), fetched once so
  they sit in the memory tier, then requested round-robin (a :class:`Cycle`);
- **304**: the same URLs sent with their ETag as ``If-None-Match`` (a :class:`Cycle` with
  ``etags``);
- **cold**: chunks never requested before, a :class:`ColdWalk` over a large square at cy 0 and
  -1, so every request generates, meshes and encodes one chunk.

Every path is the world's ``chunk`` template filled in: the server under test names it in the
descriptor of world (``SEED``, ``PRESET``) (:func:`chunk_template`,
:mod:`bench.entrypoints`); the bare endpoint is asked for the same paths.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import httpx
import uritemplate

from bench import entrypoints

HOST = "127.0.0.1"
"""Loopback: the servers and the load generator share the machine."""
SEED = 42
"""The world of every request (the documentation's examples use it too)."""
PRESET = "default"
HIT_CHUNKS = tuple((cx, 0, cz) for cz in range(8) for cx in range(8))
"""64 surface chunks: meshes of typical size, all held by the memory tier at once."""
COLD_ORIGIN = 1000
"""cx and cz of the first cold chunk: far from the hit chunks, and well inside the world."""
COLD_ROW = 256
"""Chunk columns per row of the cold walk (the walk covers rows of a square, cy 0 then -1)."""
COLD_SLICE = 1 << 15
"""Walk indices reserved per repetition; its first half feeds the warm-up run, the second the
measured run. ~1,000 chunks/s for 5 s uses a third of a half."""


def chunk_template(port: int) -> str:
    """The chunk template of world (``SEED``, ``PRESET``) of the server on ``port``: its
    ``/v1/info``'s descriptor template filled in, then that descriptor's ``chunk``."""
    with httpx.Client(base_url=f"http://{HOST}:{port}", timeout=60) as client:
        template: str = entrypoints.describe(client, SEED, PRESET)[1]["templates"]["chunk"]
    return template


def chunk_path(template: str, cx: int, cy: int, cz: int) -> str:
    """The URL path of one GLB chunk: ``template`` (:func:`chunk_template`) filled in."""
    return uritemplate.expand(template, cx=cx, cy=cy, cz=cz, format="glb")


def cold_chunk(index: int) -> tuple[int, int, int]:
    """The (cx, cy, cz) at ``index`` of the cold walk: column ``index // 2``, cy 0 then -1."""
    column, lower = divmod(index, 2)
    row, offset = divmod(column, COLD_ROW)
    return COLD_ORIGIN + offset, -lower, COLD_ORIGIN + row


@dataclasses.dataclass(frozen=True)
class Cycle:
    """Fixed paths requested round-robin, each with its ``If-None-Match`` when ``etags``."""

    paths: Sequence[str]
    etags: Sequence[str] | None = None


@dataclasses.dataclass(frozen=True)
class ColdWalk:
    """The cold walk from index ``start``: every request a chunk never requested before, its
    path ``template`` filled in (:func:`chunk_path`; the in-process facade needs none)."""

    start: int
    template: str = ""


Plan = Cycle | ColdWalk


@dataclasses.dataclass(frozen=True)
class Expect:
    """The answer every request of a scenario must get: a status, and an X-Cache when set."""

    status: int
    cache: str | None = None


HIT = Expect(200, "memory")
NOT_MODIFIED = Expect(304)
MISS = Expect(200, "miss")


def walk_slices(repetition: int, template: str = "") -> tuple[ColdWalk, ColdWalk]:
    """The warm-up and measured cold walks of one repetition (disjoint from all others)."""
    start = repetition * COLD_SLICE
    return ColdWalk(start, template), ColdWalk(start + COLD_SLICE // 2, template)
