"""Column index and height tile requests: validated and keyed without I/O, then computed once.

``prepare_columns`` checks a :class:`ColumnRequest` (seed, preset, level, coordinates and
format, each naming its bound) and computes its key and strong ETag, so revalidation (304)
costs nothing; ``fetch_columns`` answers it from the service's store or computes it (once, on
one of the service's lanes) and stores it; :func:`fetch_column_batch` answers many column
indexes in one document. Key layout::

    wg:v<GENERATOR_VERSION>:<config digest>:<seed>:columns:<kind>:<lod>:<x>,<z>:<format>:<encoding>

``kind`` is ``column`` (x, z = cx, cz), ``region`` (x, z = rx, rz) or ``heights``; the
``columns`` field keeps these keys apart from chunk, map and tile keys. ``encoding`` is the
content coding the body is stored in (``identity``, ``gzip``, ``br``, ``zstd``): ``png`` is
always ``identity`` (its pixels are deflated already).

The documents (``column`` and ``region``, JSON, compact, keys in a fixed order)::

    {"lod": 0, "cx": 3, "cz": -2, "chunk_size": 32, "spacing": 1, "exact": false,
     "surface": {"cy_min": 0, "cy_max": 2}, "any_surface": {"cy_min": -8, "cy_max": 2}}

    {"lod": 0, "rx": 0, "rz": -1, "columns": 16, "cx_min": 0, "cz_min": -16,
     "chunk_size": 32, "spacing": 1, "exact": false,
     "surface_min": [[...16 ints...], ...16 rows], "surface_max": ..., "any_min": ...,
     "any_max": ...}

Region arrays are [z][x]: ``surface_min[j][i]`` is column (cx_min + i, cz_min + j).
"""

from __future__ import annotations

import asyncio
import dataclasses
import functools
import json
import time

from worldgen.errors import InvalidArgumentType, InvalidArgumentValue, UnknownFormat
from worldgen.formats import compression
from worldgen.formats.heights import MEDIA_TYPES, encode_heights
from worldgen.noise import check_seed
from worldgen.service.chunks import ChunkService
from worldgen.service.keys import KEY_NAMESPACE, ChunkKey, etag_of
from worldgen.service.request import ChunkResult, world_of
from worldgen.service.work import Cost, Runner
from worldgen.store.base import StoredValue
from worldgen.store.tiered import Answer
from worldgen.terrain import World, columns
from worldgen.terrain.config import WorldConfig
from worldgen.version import GENERATOR_VERSION

JSON = "application/json"
KINDS = ("column", "region", "heights")
"""What a request asks for: one column's index, a region's, or a height tile."""
PREPARED_CACHE_SIZE = 4096
"""Validated requests kept: a horizon's worth of columns at every level."""


@dataclasses.dataclass(frozen=True)
class ColumnRequest:
    """``kind`` of chunk column (x, z) = (cx, cz), or region (x, z) = (rx, rz), at ``lod``.

    ``fmt`` is ``json`` for the index kinds and ``bin``, ``npy`` or ``png`` for heights;
    ``encoding`` a content coding of :mod:`worldgen.formats.compression` (``png`` ignores it).
    """

    seed: int
    lod: int
    x: int
    z: int
    kind: str = "column"
    fmt: str = "json"
    preset: str = "default"
    encoding: str = compression.IDENTITY
    config: WorldConfig | None = None  # a custom world's, in place of preset (as for chunks)


@dataclasses.dataclass(frozen=True)
class PreparedColumns:
    """A validated request with its key, media type and the content coding of its body (its
    world: the service's cache)."""

    request: ColumnRequest
    key: ChunkKey
    media_type: str
    encoding: str

    @property
    def world(self) -> World:
        """The request's world (``world_of``)."""
        return world_of(self.request.seed, self.request.preset, self.request.config)

    @property
    def etag(self) -> str:
        """The strong ETag of the body."""
        return self.key.etag


def prepare_columns(request: ColumnRequest) -> PreparedColumns:
    """Validate ``request`` and compute its key; cached.

    Raises ``InvalidArgumentType`` (a field of the wrong type), ``UnknownPreset``,
    ``UnknownFormat``, ``LevelOutOfRange`` or ``ChunkOutOfBounds`` (naming the bound at the
    request's level), each naming the parameter.
    """
    for name in ("seed", "lod", "x", "z"):
        value = getattr(request, name)
        if isinstance(value, bool) or not isinstance(value, int):
            raise InvalidArgumentType(
                f"{name} must be an int, got {type(value).__name__} {value!r}", parameter=name
            )
    for name in ("kind", "fmt", "preset", "encoding"):
        if not isinstance(getattr(request, name), str):
            raise InvalidArgumentType(
                f"{name} must be a string, got {getattr(request, name)!r}", parameter=name
            )
    return _prepare(request)


@functools.lru_cache(maxsize=PREPARED_CACHE_SIZE)
def _prepare(request: ColumnRequest) -> PreparedColumns:
    check_seed(request.seed)
    world = world_of(request.seed, request.preset, request.config)  # UnknownPreset first
    if request.kind not in KINDS:
        raise UnknownFormat(
            f"unknown column request kind {request.kind!r}: use one of {', '.join(KINDS)}",
            parameter="kind",
        )
    formats = tuple(MEDIA_TYPES) if request.kind == "heights" else ("json",)
    if request.fmt not in formats:
        raise UnknownFormat(
            f"unknown {request.kind} format {request.fmt!r}: use one of {', '.join(formats)}",
            parameter="format",
        )
    if request.kind == "region":
        lod, x, z = columns.check_region(world, request.lod, request.x, request.z)
    else:
        lod, x, z = columns.check_column(world, request.lod, request.x, request.z)
    encoding = compression.IDENTITY if request.fmt == "png" else request.encoding
    if encoding != compression.IDENTITY and encoding not in compression.available_encodings():
        raise InvalidArgumentValue(f"unknown content encoding {encoding!r}", parameter="encoding")
    fields = (KEY_NAMESPACE, f"v{GENERATOR_VERSION}", world.digest, str(world.seed), "columns")
    key = ":".join((*fields, request.kind, str(lod), f"{x},{z}", request.fmt, encoding))
    media_type = MEDIA_TYPES[request.fmt] if request.kind == "heights" else JSON
    return PreparedColumns(request, ChunkKey(key=key, etag=etag_of(key)), media_type, encoding)


def _document(data: dict[str, object]) -> bytes:
    return json.dumps(data, separators=(",", ":")).encode()


def render_columns(prepared: PreparedColumns) -> bytes:
    """The body of ``prepared``: the JSON document (module docstring) or the height tile,
    before content coding."""
    request, world = prepared.request, prepared.world
    common = {"chunk_size": world.chunk_size, "spacing": 1 << request.lod, "exact": False}
    if request.kind == "heights":
        tile = columns.height_tile(world, request.lod, request.x, request.z)
        return encode_heights(tile, request.fmt)
    if request.kind == "region":
        region = columns.column_region(world, request.lod, request.x, request.z)
        return _document(
            {
                "lod": request.lod,
                "rx": request.x,
                "rz": request.z,
                "columns": columns.REGION_COLUMNS,
                "cx_min": request.x * columns.REGION_COLUMNS,
                "cz_min": request.z * columns.REGION_COLUMNS,
                **common,
                "surface_min": region.surface_min.tolist(),
                "surface_max": region.surface_max.tolist(),
                "any_min": region.any_min.tolist(),
                "any_max": region.any_max.tolist(),
            }
        )
    index = columns.column_index(world, request.lod, request.x, request.z)
    return _document(
        {
            "lod": index.lod,
            "cx": index.cx,
            "cz": index.cz,
            **common,
            "surface": {"cy_min": index.surface[0], "cy_max": index.surface[1]},
            "any_surface": {"cy_min": index.any_surface[0], "cy_max": index.any_surface[1]},
        }
    )


def render_columns_value(prepared: PreparedColumns) -> StoredValue:
    """:func:`render_columns` on this thread, as the value to store."""
    started = time.perf_counter()
    data = compression.compress(render_columns(prepared), prepared.encoding)
    elapsed_ms = (time.perf_counter() - started) * 1000.0
    return StoredValue(data, prepared.media_type, prepared.etag, elapsed_ms)


def _result(prepared: PreparedColumns, value: StoredValue, answered_by: Answer) -> ChunkResult:
    return ChunkResult(
        value.data,
        prepared.media_type,
        prepared.etag,
        prepared.encoding,
        answered_by,
        value.generation_ms,
    )


PRIOR_MS = {"column": 3.0, "heights": 30.0, "region": 1000.0}
"""Expected milliseconds of each kind before it was measured at a level (LOD 3-6 columns
2-3 ms, a height tile tens of ms, a region up to about a second)."""
COLUMN_BATCH_MAX = 1024
"""The most chunk columns one :func:`fetch_column_batch` may ask for: a view of 4,096 blocks
needs 304; a cold batch of this many costs at most about 2.5 s of CPU (2-3 ms a column at
LOD 3-6), so one request cannot hold the workers for long."""
COLUMN_BATCH_CONCURRENCY = 8
"""Columns of one batch looked up or computed at once: enough to keep every core busy; a
batch's columns wait in line on the background lane, so batches share it in turn."""


async def fetch_columns(
    service: ChunkService, prepared: PreparedColumns, *, in_batch: bool = False
) -> ChunkResult:
    """The body from ``service``'s store, or computed once (single flight) and stored.

    A column index or a height tile is computed on the chunk lane (milliseconds, what a
    viewer needs next; a full lane raises ``Overloaded``, HTTP 503 with Retry-After), a region
    or, with ``in_batch``, a column of a batch on the background lane, waiting in line there
    when it is full.
    """
    key = prepared.key.key
    request = prepared.request
    background = in_batch or request.kind == "region"

    async def compute(runner: Runner | None) -> ChunkResult:
        assert runner is not None  # work of a lane
        value = await runner.run(render_columns_value, prepared)
        await service.store.put(key, value, behind=True)
        return _result(prepared, value, "miss")

    return await service.board.share(
        key,
        compute,
        lookup=functools.partial(service.stored, key, functools.partial(_result, prepared)),
        lane=service.background_lane if background else service.chunk_lane,
        cost=Cost(request.kind, f"lod{request.lod}", PRIOR_MS[request.kind], prepared.world.digest),
        what=f"{request.kind} {request.x},{request.z} at level {request.lod}",
    )


async def fetch_column_batch(service: ChunkService, items: list[PreparedColumns]) -> bytes:
    """The JSON document ``{"columns": [...]}`` of the single-column indexes ``items``
    (prepared ``kind="column"``, ``fmt="json"``, ``encoding="identity"`` requests), in their
    order, each the bytes its ``GET .../columns/{cx}/{cz}.json`` has.

    Each column is answered as :func:`fetch_columns` answers a batch's (the store, or computed
    once on the background lane and stored), at most ``COLUMN_BATCH_CONCURRENCY`` at a time.
    Past ``service.column_batches`` ``Overloaded`` is raised (counted once) before anything is
    done; a batch that fails or is cancelled cancels its columns that nobody else waits for.
    At level >= 1 a computed column leaves its column fields in the process's column cache,
    where its chunks find them.
    """
    for prepared in items:
        request = prepared.request
        if (request.kind, request.fmt, prepared.encoding) != ("column", "json", "identity"):
            raise InvalidArgumentValue(
                "a column batch holds identity-coded JSON column indexes only, got "
                f"{request.kind} {request.fmt} {prepared.encoding}",
                parameter="columns",
            )
    service.column_batches.take()
    try:
        return await _documents(service, items)
    finally:
        service.column_batches.give_back()


async def _documents(service: ChunkService, items: list[PreparedColumns]) -> bytes:
    gate = asyncio.Semaphore(COLUMN_BATCH_CONCURRENCY)

    async def one(prepared: PreparedColumns) -> bytes:
        async with gate:
            return (await fetch_columns(service, prepared, in_batch=True)).data

    async with asyncio.TaskGroup() as group:  # one failure cancels the rest
        tasks = [group.create_task(one(prepared)) for prepared in items]
    return b'{"columns":[' + b",".join(task.result() for task in tasks) + b"]}"
