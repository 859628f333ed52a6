"""The chunk service facade: a request in, bytes and metadata out, through the store.

Both the HTTP service and the CLI's pre-generation call this; it knows nothing of HTTP.

The path of a request::

    prepare(request)   validate (library errors), key and ETag: no I/O, microseconds
    fetch(prepared)    single flight -> store lookup: memory -> disk -> Redis (a hit says
                       which tier) -> miss: admitted to the chunk lane -> fleet lock
                       (optional) -> generate, mesh, encode, compress -> store put

Every piece of work (chunks, maps, tiles here; textures, column indexes, regions, height tiles
and column batches in their modules) is shared and admitted by one primitive, the service's
:class:`worldgen.service.work.WorkBoard` (``board``): concurrent
requests for one key in this process share one computation; a request joins it before it asks
the store and again after the store missed, and the store asks its fastest tier once more
after a miss in the slower ones, so a computation that finished during a slow (Redis) lookup is
found, not repeated. A computation runs as a task of its own: a caller that goes away does not
cancel it while others wait; the last one to go cancels it if it has not started (nobody waits
for it). One that fails with an unexpected exception after its last caller left is logged once.

Bounded work, two lanes (``chunk_lane``, ``background_lane``), each with ``workers`` threads:
at most ``queue_limit`` pieces of work and a budget of their estimated CPU milliseconds are
admitted in each. Chunks, column indexes and height tiles go to the chunk lane, which refuses
what does not fit with ``Overloaded`` at once (the HTTP service answers 503 with Retry-After;
a player asks again for what is in view then). Maps, tiles, textures, regions and the work of
batches (tens to thousands of chunks' worth each) go to the background lane, whose threads
yield the cores to the chunk lane's, and which keeps a line bounded by its estimated
milliseconds: a screenful of tiles waits its turn, a flood of costly requests is refused. The
numba kernels release the GIL, so the threads use every core.

Fleet lock (optional): before generating, a replica takes a Redis lock on the key. If another
replica holds it, this one polls the store for that replica's result for at most
``lock_wait_seconds``, then generates locally (the holder may have died). A Redis outage
skips the lock: it saves work and is never needed for correctness; while the store's Redis
reads fail (its read breaker open) the lock is not even tried, so a miss does not wait for a
second timeout. The lock is held until the shared tier has the value (released in the
background once the write-behind to Redis is done), so a replica that takes the lock next
finds the chunk instead of generating it again.
"""

from __future__ import annotations

import asyncio
import dataclasses
import functools
import logging
import time
from collections.abc import Awaitable, Callable, Mapping
from typing import TypeVar

from worldgen.errors import StoreError
from worldgen.formats import compression
from worldgen.formats.chunk import encode_chunk, encode_columns
from worldgen.service.cores import usable_cores
from worldgen.service.request import (
    ChunkRequest,
    ChunkResult,
    MapRequest,
    PreparedMap,
    PreparedRequest,
    prepare_chunk,
    prepare_map,
)
from worldgen.service.tiles import (
    PreparedTile,
    TileRequest,
    prepare_tile,
    render_tile_value,
    tile_result,
)
from worldgen.service.work import BACKGROUND_NICENESS, Cost, Lane, Runner, Slots, WorkBoard
from worldgen.store.base import StoredValue
from worldgen.store.breaker import BreakerState
from worldgen.store.lock import FleetLock
from worldgen.store.tiered import Answer, TieredStore
from worldgen.terrain import tiles, topdown

log = logging.getLogger("worldgen.service")

T = TypeVar("T")

CHUNK_LANE = "chunks"
BACKGROUND_LANE = "background"
DEFAULT_QUEUE_PER_WORKER = 32
"""Pieces of work admitted per worker in each lane before overload."""
CHUNK_BUDGET_MS_PER_WORKER = 1000.0
"""Estimated CPU milliseconds of chunk work admitted per worker: a second of waiting at most.
Chunks of the presets (1.5 to 10 ms) meet the item limit first; a world whose chunks cost
50 ms is admitted 20 a worker at once."""
BACKGROUND_BUDGET_MS_PER_WORKER = 2000.0
"""Estimated CPU milliseconds of background work admitted per worker: a few coarse tiles or
one large map each."""
BACKGROUND_LINE_MS_PER_WORKER = 20_000.0
"""Estimated CPU milliseconds of background work waiting in line per worker beyond what was
admitted: a map client's screenful of tiles or a viewer's regions wait their turn instead of
failing; a flood of costly requests past this is refused (503)."""
OVERLOAD_RETRY_SECONDS = 1.0
BACKGROUND_RETRY_SECONDS = 2.0
"""Background work takes tenths of a second to seconds: ask to come back after a couple."""
COLUMN_BATCHES = 16
"""Column batches one process works on at once (``column_batches``), whatever its threads:
their columns take turns in line on the background lane, so more batches would only wait
longer; beyond that a batch is refused whole (503) before anything is computed."""
CHUNK_PRIOR_MS = 2.0
"""A chunk's expected milliseconds before its level was measured (``default@2`` ~1.5)."""
TILE_PRIOR_MS = 70.0
COARSE_TILE_PRIOR_MS = 550.0
"""A map tile's expected milliseconds before its zoom was measured: at ``MAX_ZOOM`` and at the
coarser zooms (which sample several blocks per pixel)."""
MAP_PRIOR_MS_PER_PIXEL = 0.002
"""A map's expected milliseconds per pixel before its size was measured."""


@dataclasses.dataclass
class ServiceCounters:
    """Counters of the facade (the store keeps its own)."""

    generations: int = 0
    lock_waits: int = 0
    lock_served: int = 0
    lock_timeouts: int = 0
    lock_errors: int = 0
    lock_skipped: int = 0


class ChunkService:
    """Serve chunks (and the service's other work) through ``store``, each miss computed once,
    admitted to a lane of its own (:mod:`worldgen.service.work`).

    Parameters
    ----------
    store : TieredStore
        The cache tiers.
    workers : int or None
        Threads of each lane; None: one per core.
    queue_limit : int or None
        Pieces of work queued or running in each lane before ``Overloaded``; None: 32 per
        worker.
    fleet_lock : FleetLock or None
        The Redis lock shared by replicas, or None for none.
    lock_wait_seconds, lock_poll_seconds : float
        How long to wait for another replica's generation, and how often to look.
    on_generated : callable or None
        Called with each generation's stage times (ms), once per generation (metrics).
    write_through : bool
        Write every generated chunk to every tier before ``fetch`` returns, and raise
        ``StoreError`` if a tier did not store it (pre-generation, whose job is the storing).
        By default the slower tiers are written behind: a request waits for memory only.
    """

    def __init__(
        self,
        store: TieredStore,
        *,
        workers: int | None = None,
        queue_limit: int | None = None,
        fleet_lock: FleetLock | None = None,
        lock_wait_seconds: float = 2.0,
        lock_poll_seconds: float = 0.02,
        on_generated: Callable[[Mapping[str, float]], None] | None = None,
        write_through: bool = False,
    ) -> None:
        self.store = store
        self.workers = workers or usable_cores()
        self.queue_limit = queue_limit or DEFAULT_QUEUE_PER_WORKER * self.workers
        self.fleet_lock = fleet_lock
        self.lock_wait_seconds = lock_wait_seconds
        self.lock_poll_seconds = lock_poll_seconds
        self.on_generated = on_generated
        self.write_through = write_through
        self.counters = ServiceCounters()
        self.board = WorkBoard()
        self.chunk_lane = Lane(
            CHUNK_LANE,
            threads=self.workers,
            max_items=self.queue_limit,
            budget_ms=CHUNK_BUDGET_MS_PER_WORKER * self.workers,
            retry_after=OVERLOAD_RETRY_SECONDS,
        )
        self.background_lane = Lane(
            BACKGROUND_LANE,
            threads=self.workers,
            max_items=self.queue_limit,
            budget_ms=BACKGROUND_BUDGET_MS_PER_WORKER * self.workers,
            retry_after=BACKGROUND_RETRY_SECONDS,
            line_budget_ms=BACKGROUND_LINE_MS_PER_WORKER * self.workers,
            niceness=BACKGROUND_NICENESS,
        )
        self.column_batches = Slots("column batches", COLUMN_BATCHES, BACKGROUND_RETRY_SECONDS)
        self._releases: set[asyncio.Task[None]] = set()  # fleet locks held for a slow put

    # --- shared work ----------------------------------------------------------------------

    async def stored(self, key: str, answer: Callable[[StoredValue, Answer], T]) -> T | None:
        """``answer`` of the store's value of ``key``, or None on a miss."""
        lookup = await self.store.lookup(key)
        return None if lookup.value is None else answer(lookup.value, lookup.answered_by)

    # --- requests -------------------------------------------------------------------------

    def prepare(self, request: ChunkRequest) -> PreparedRequest:
        """:func:`worldgen.service.request.prepare_chunk`: validated, keyed, no I/O."""
        return prepare_chunk(request)

    async def get(self, request: ChunkRequest, *, bulk: bool = False) -> ChunkResult:
        """``fetch(prepare(request), bulk=bulk)``."""
        return await self.fetch(self.prepare(request), bulk=bulk)

    async def fetch(self, prepared: PreparedRequest, *, bulk: bool = False) -> ChunkResult:
        """The chunk's body from the store, or generated (once) and stored.

        A chunk is generated on the chunk lane, or refused (``Overloaded``) when it is full
        (it keeps no line: a player asks again, for what is in view then); with ``bulk`` (a
        chunk of a batch, whose caller bounds what it asks at once) it waits in line on the
        background lane instead, so batches neither fail chunk by chunk nor take the chunk
        lane's room from interactive requests."""
        key = prepared.key.key
        return await self.board.share(
            key,
            functools.partial(self._produce, prepared),
            lookup=functools.partial(self.stored, key, functools.partial(_result, prepared)),
            lane=self.background_lane if bulk else self.chunk_lane,
            cost=self.chunk_cost(prepared),
            what=f"chunk {prepared.coords}",
        )

    def prepare_map(self, request: MapRequest) -> PreparedMap:
        """:func:`worldgen.service.request.prepare_map`."""
        return prepare_map(request)

    async def fetch_map(self, prepared: PreparedMap) -> ChunkResult:
        """The map's PNG from the store, or rendered (once, on the background lane: chunk
        generation goes on beside it) and stored."""
        key = prepared.key.key
        request = prepared.request
        return await self.board.share(
            key,
            functools.partial(self._render_map, prepared),
            lookup=functools.partial(self.stored, key, functools.partial(_map_result, prepared)),
            lane=self.background_lane,
            cost=Cost(
                "map",
                f"{request.size}/{request.scale}",
                request.size * request.size * MAP_PRIOR_MS_PER_PIXEL,
                prepared.world.digest,
            ),
            what=f"map {request.size} px",
        )

    async def _render_map(self, prepared: PreparedMap, runner: Runner | None) -> ChunkResult:
        assert runner is not None  # work of a lane
        request = prepared.request
        started = time.perf_counter()
        data = await runner.run(
            topdown.render_map,
            prepared.world,
            request.x,
            request.z,
            request.size,
            request.scale,
        )
        elapsed_ms = (time.perf_counter() - started) * 1000.0
        value = StoredValue(data, "image/png", prepared.etag, elapsed_ms)
        await self.store.put(prepared.key.key, value, behind=True)
        return _map_result(prepared, value, "miss")

    def prepare_tile(self, request: TileRequest) -> PreparedTile:
        """:func:`worldgen.service.tiles.prepare_tile`."""
        return prepare_tile(request)

    async def fetch_tile(self, prepared: PreparedTile) -> ChunkResult:
        """A map tile's PNG from the store, or rendered once (on the background lane) and
        stored."""
        key = prepared.key.key
        request = prepared.request
        return await self.board.share(
            key,
            functools.partial(self._render_tile, prepared),
            lookup=functools.partial(self.stored, key, functools.partial(tile_result, prepared)),
            lane=self.background_lane,
            cost=self.tile_cost(prepared),
            what=f"tile {request.z}/{request.x}/{request.y}",
        )

    @staticmethod
    def chunk_cost(prepared: PreparedRequest) -> Cost:
        """The cost class of a chunk: its level, in its world."""
        return Cost("chunk", f"lod{prepared.request.lod}", CHUNK_PRIOR_MS, prepared.world.digest)

    @staticmethod
    def tile_cost(prepared: PreparedTile) -> Cost:
        """The cost class of a tile: its zoom and mode, in its world."""
        request = prepared.request
        prior = TILE_PRIOR_MS if request.z == tiles.MAX_ZOOM else COARSE_TILE_PRIOR_MS
        return Cost("tile", f"z{request.z}:{request.mode}", prior, prepared.world.digest)

    async def _render_tile(self, prepared: PreparedTile, runner: Runner | None) -> ChunkResult:
        assert runner is not None  # work of a lane
        value = await runner.run(render_tile_value, prepared)
        await self.store.put(prepared.key.key, value, behind=True)
        return tile_result(prepared, value, "miss")

    async def is_stored(self, prepared: PreparedRequest) -> bool:
        """Whether some tier holds the chunk (the pre-generation's resume check): no value is
        read; a corrupt entry is found and replaced when the chunk is next requested."""
        return await self.store.contains(prepared.key.key)

    # --- generation -----------------------------------------------------------------------

    def _shared_tier_failing(self) -> bool:
        """Whether the store's Redis tier is failing reads now (its read breaker is open): the
        fleet lock, on the same Redis, would only add its timeout to every miss."""
        if "redis" not in self.store.tier_names:
            return False
        return self.store.breaker("redis").state is BreakerState.OPEN

    async def _produce(self, prepared: PreparedRequest, runner: Runner | None) -> ChunkResult:
        assert runner is not None  # work of a lane
        key = prepared.key.key
        token = None
        if self.fleet_lock is not None and self._shared_tier_failing():
            self.counters.lock_skipped += 1
        elif self.fleet_lock is not None:
            try:
                token = await self.fleet_lock.acquire(key)
            except StoreError as error:
                self.counters.lock_errors += 1
                log.debug("generating without the fleet lock: %s", error)
            else:
                if token is None:
                    waited = await self._await_other_replica(prepared)
                    if waited is not None:
                        return waited
        release_now = token is not None
        try:
            value, timings = await runner.run(_generate, prepared)
            self.counters.generations += 1
            if self.on_generated is not None:
                self.on_generated(timings)  # once per generation, however many requests wait
            if self.write_through:
                missed = await self.store.put_through(key, value)
                if missed:
                    raise StoreError(
                        f"chunk {prepared.coords} generated but not stored in {', '.join(missed)}"
                    )
            else:
                # The slower tiers are written behind: a cold request waits for memory only;
                # a fleet lock is held until they (the shared tier among them) have it.
                slower = await self.store.put_behind(key, value)
                if token is not None:
                    self._release_after(slower, key, token)
                    release_now = False
            return _result(prepared, value, "miss", timings)
        finally:
            if release_now and token is not None:
                await self._release(key, token)

    def _release_after(self, written: Awaitable[object], key: str, token: str) -> None:
        """Release the fleet lock of ``key`` in the background once ``written`` is done."""

        async def release() -> None:
            try:
                await written
            except Exception:  # a tier's bug, not its failure (the breakers take those)
                log.exception("writing %s behind failed", key)
            finally:
                await self._release(key, token)

        task = asyncio.create_task(release())
        self._releases.add(task)
        task.add_done_callback(self._releases.discard)

    async def _release(self, key: str, token: str) -> None:
        if self.fleet_lock is None:
            return  # only a service with a fleet lock holds tokens
        try:
            await self.fleet_lock.release(key, token)
        except StoreError:
            self.counters.lock_errors += 1  # it expires on its own

    async def _await_other_replica(self, prepared: PreparedRequest) -> ChunkResult | None:
        """Poll the store while another replica generates; None when it took too long."""
        self.counters.lock_waits += 1
        deadline = time.monotonic() + self.lock_wait_seconds
        while time.monotonic() < deadline:
            await asyncio.sleep(self.lock_poll_seconds)
            lookup = await self.store.lookup(prepared.key.key, count=False)
            if lookup.value is not None:
                self.counters.lock_served += 1
                return _result(prepared, lookup.value, lookup.answered_by)
        self.counters.lock_timeouts += 1
        return None

    # --- lifecycle ------------------------------------------------------------------------

    @property
    def queue_depth(self) -> int:
        """Pieces of work admitted (queued or running) in every lane now."""
        return sum(lane.items for lane in self.lanes)

    @property
    def overloaded(self) -> int:
        """Requests refused with ``Overloaded`` since start: by a full lane, or past the column
        batches' slots (each refusal counted once, where it was refused)."""
        return sum(lane.counters.refused for lane in self.lanes) + self.column_batches.refused

    @property
    def lanes(self) -> tuple[Lane, ...]:
        """The chunk lane and the background lane."""
        return self.chunk_lane, self.background_lane

    def stats(self) -> dict[str, object]:
        """Facade counters, queue depth, the lanes' and the store's per-tier stats."""
        return {
            **dataclasses.asdict(self.counters),
            **dataclasses.asdict(self.board.counters),
            "overloaded": self.overloaded,
            "queue_depth": self.queue_depth,
            "queue_limit": self.queue_limit,
            "workers": self.workers,
            "lanes": {lane.name: lane.stats() for lane in self.lanes},
            "store": self.store.stats(),
        }

    async def drain(self) -> None:
        """Wait until the work and fleet-lock releases in flight now (and any they start)
        have finished; their outcomes go to their callers, not here."""
        while len(self.board) or self._releases:
            await self.board.drain()
            await asyncio.gather(*self._releases, return_exceptions=True)

    async def close(self) -> None:
        """Let running work finish, then close the lanes, the lock and the store."""
        await self.drain()
        for lane in self.lanes:
            await asyncio.to_thread(lane.shutdown)
        if self.fleet_lock is not None:
            await self.fleet_lock.close()
        await self.store.close()


def _map_result(prepared: PreparedMap, value: StoredValue, answered_by: Answer) -> ChunkResult:
    return ChunkResult(
        value.data,
        "image/png",
        prepared.etag,
        compression.IDENTITY,
        answered_by,
        value.generation_ms,
    )


def _generate(prepared: PreparedRequest) -> tuple[StoredValue, dict[str, float]]:
    """Generate, mesh, encode and compress one chunk (runs in a worker thread)."""
    started = time.perf_counter()
    request = prepared.request
    if prepared.format.needs_voxels:
        chunk = prepared.world.chunk(*prepared.coords, lod=request.lod)
        generation_ms = chunk.generation_ms
        encoded = encode_chunk(
            prepared.world,
            chunk,
            prepared.format,
            quantize=request.quantize,
            compression=request.compression,
            faces=request.faces,
            trees=request.instancing,
            mesh=request.mesh,
            textures=request.textures,
        )
    else:  # the chunk's columns alone (biomes): no chunk to generate
        generation_ms = 0.0
        encoded = encode_columns(prepared.world, prepared.coords, prepared.format, lod=request.lod)
    compressed_at = time.perf_counter()
    data = compression.compress(encoded.data, request.encoding, prepared.format.name)
    finished = time.perf_counter()
    timings = {
        "generate": generation_ms,
        "mesh": encoded.mesh_ms,
        "encode": encoded.encode_ms,
        "compress": (finished - compressed_at) * 1000.0,
    }
    value = StoredValue(
        data=data,
        content_type=encoded.content_type,
        etag=prepared.etag,
        generation_ms=(finished - started) * 1000.0,
    )
    return value, timings


def _result(
    prepared: PreparedRequest,
    value: StoredValue,
    answered_by: Answer,
    timings: Mapping[str, float] | None = None,
) -> ChunkResult:
    return ChunkResult(
        data=value.data,
        content_type=value.content_type,
        etag=prepared.etag,
        encoding=prepared.request.encoding,
        cache=answered_by,
        generation_ms=value.generation_ms,
        timings=timings or {},
    )
