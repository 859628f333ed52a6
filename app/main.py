"""The FastAPI application: ``create_app(settings)`` wires settings, stores, facade and routes.

``create_app()`` with no argument reads ``Settings()`` from ``WORLDGEN_*`` variables; uvicorn
calls it that way as a factory (``worldgen serve``). Start-up builds the stores and the
``ChunkService`` and starts the warm-up in the background (``/readyz`` answers 503 until it is
done); shut-down lets in-flight generations finish, then closes the stores.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import functools
import logging
import math
import threading
import time
import uuid
from collections.abc import AsyncIterator, Callable, Coroutine
from typing import Any, TypeVar, cast

from fastapi import FastAPI
from starlette.middleware.cors import CORSMiddleware

import worldgen
from app import contract, disconnect, errors
from app.fastpath import ChunkFastPath
from app.legacy import LegacyRedirects
from app.limits import BodySizeLimit, HeaderLimits
from app.metrics import Metrics, RequestMetrics
from app.routes import (
    batch,
    chunks,
    columns,
    health,
    maps,
    meta,
    noise,
    pages,
    textures,
    tiles,
    worlds,
)
from app.settings import Settings
from app.trailing_slash import TrailingSlashRedirect
from worldgen.service import ChunkService, usable_cores
from worldgen.store import DiskStore, MemoryStore, StoredValue, TierOptions, build_store
from worldgen.store.lock import FleetLock

log = logging.getLogger("app")

MAX_BODY_BYTES = 1 << 20
"""Request bodies (batches) above 1 MiB are refused: 4,096 chunks fit in a tenth of that."""
MIB = 1 << 20
T = TypeVar("T")


READINESS_PROBE_SECONDS = 2.0
"""The local tiers are probed again once their last probe is older than this (``/readyz``
starts the probe and answers at once with what the last one found): a disk that failed at
start-up is seen working once it works, and one that fails later is seen."""
PROBE_TIMEOUT_SECONDS = 5.0
"""A probe that has not answered by then counts as failed (a disk whose writes all wait)."""


@dataclasses.dataclass
class Readiness:
    """What ``/readyz`` reports, and the probe of the local tiers behind ``local_store``."""

    probe: Callable[[], Coroutine[Any, Any, bool]] | None = None
    warmup: str = "pending"  # pending | running | done | failed
    local_store: str = "unknown"  # unknown | ok | failed: its latest probe
    worked: bool = False  # the local tiers answered a probe since start-up
    probed_at: float = -math.inf
    _probing: asyncio.Task[None] | None = None

    @property
    def ready(self) -> bool:
        """Warm-up done and the local tiers answered a probe since start-up.

        A local store that fails later shows in ``local_store`` and in its tier's breaker, but
        keeps the replica ready: it goes on serving from memory and the shared tiers, as it
        does through a Redis outage, rather than leave the load balancer's rotation."""
        return self.warmup == "done" and self.worked

    async def probe_now(self) -> None:
        """Probe the local tiers and wait for the outcome (at start-up)."""
        if self._probing is None:
            self._probing = asyncio.create_task(self._run_probe())
        await asyncio.shield(self._probing)

    def refresh(self) -> None:
        """Start a probe in the background if the last one is older than
        ``READINESS_PROBE_SECONDS`` and none is running: a readiness check never waits for
        a slow disk, and sees what the probe found at its next call."""
        stale = time.monotonic() - self.probed_at >= READINESS_PROBE_SECONDS
        if self.probe is not None and self._probing is None and stale:
            self._probing = asyncio.create_task(self._run_probe())

    async def _run_probe(self) -> None:
        assert self.probe is not None
        try:
            works = await asyncio.wait_for(self.probe(), PROBE_TIMEOUT_SECONDS)
        except TimeoutError:
            log.error("local store probe had no answer within %g s", PROBE_TIMEOUT_SECONDS)
            works = False
        finally:
            self._probing = None
            self.probed_at = time.monotonic()
        self.local_store = "ok" if works else "failed"
        self.worked = self.worked or works

    def stop(self) -> None:
        """Cancel a probe still running (shut-down)."""
        if self._probing is not None:
            self._probing.cancel()


def build_service(
    settings: Settings, metrics: Metrics
) -> tuple[ChunkService, list[MemoryStore | DiskStore]]:
    """The facade over the tiers the settings ask for, and its local tiers (for probing)."""
    redis_url = settings.redis_url.get_secret_value() if settings.redis_url else None
    postgres_url = settings.postgres_url.get_secret_value() if settings.postgres_url else None
    store = build_store(
        TierOptions(
            memory_bytes=settings.memory_cache_mb * MIB,
            disk_dir=settings.cache_dir if settings.disk_cache_mb else None,
            disk_bytes=settings.disk_cache_mb * MIB,
            redis_url=redis_url,
            redis_key_prefix=settings.redis_key_prefix,
            redis_ttl_seconds=settings.redis_ttl_seconds,
            postgres_url=postgres_url,
        )
    )
    lock = None
    if redis_url and settings.fleet_lock:
        lock = FleetLock(redis_url, prefix=settings.redis_key_prefix + "wg-lock:")
    # Worker processes share the cores: by default each gets its share of generation threads.
    threads = settings.generation_threads or max(1, usable_cores() // settings.workers)
    service = ChunkService(
        store,
        workers=threads,
        queue_limit=settings.queue_limit,
        fleet_lock=lock,
        on_generated=metrics.observe_stages,
    )
    local = [
        tier
        for tier in map(store.tier, store.tier_names)
        if isinstance(tier, MemoryStore | DiskStore)
    ]
    return service, local


async def _probe(stores: list[MemoryStore | DiskStore]) -> bool:
    """Write, read back and delete a small value in every local tier."""
    key = f"wg:probe:{uuid.uuid4().hex}"  # unique: worker processes share the disk tier
    value = StoredValue(b"probe", "text/plain", '"probe"')
    try:
        for store in stores:
            await store.put(key, value)
            found = await store.get(key)
            await store.delete(key)
            if found is None or found.data != value.data:
                return False
    except worldgen.errors.StoreError as error:
        log.error("local store probe failed: %s", error)
        return False
    return True


async def _warm_up(app: FastAPI, settings: Settings, local: list[MemoryStore | DiskStore]) -> None:
    state: Readiness = app.state.readiness
    state.probe = functools.partial(_probe, local)
    await state.probe_now()
    if not settings.warmup:
        state.warmup = "done"
        return
    state.warmup = "running"
    try:
        outcome = await _in_daemon_thread(worldgen.warmup)
    except Exception:
        state.warmup = "failed"
        log.exception("warm-up failed")
        return
    state.warmup = "done"
    log.info("warm-up done: %s", outcome.describe())


async def _in_daemon_thread(function: Callable[[], T]) -> T:
    """``function()`` in a daemon thread: a worker told to stop while it compiles kernels
    exits at once instead of finishing minutes of compilation first (asyncio's executor
    threads are joined at exit). What it leaves in the kernel cache is checked at the next
    start (``worldgen._kernel_cache``)."""
    loop = asyncio.get_running_loop()
    future: asyncio.Future[T] = loop.create_future()

    def deliver(outcome: T | None, error: BaseException | None) -> None:
        if future.cancelled():
            return
        if error is not None:
            future.set_exception(error)
        else:
            future.set_result(cast(T, outcome))

    def run() -> None:
        outcome: T | None = None
        error: BaseException | None = None
        try:
            outcome = function()
        except BaseException as raised:  # handed to the awaiting task
            error = raised
        with contextlib.suppress(RuntimeError):  # the loop closed: nobody waits any more
            loop.call_soon_threadsafe(deliver, outcome, error)

    threading.Thread(target=run, name="worldgen-warmup", daemon=True).start()
    return await future


def create_app(settings: Settings | None = None) -> FastAPI:
    """The worldgen HTTP application for ``settings`` (default: from the environment)."""
    settings = settings or Settings()
    logging.getLogger("worldgen").setLevel(settings.log_level.upper())
    logging.getLogger("app").setLevel(settings.log_level.upper())

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        service, local = build_service(settings, app.state.metrics)
        app.state.service = service
        app.state.worlds = worlds.build_registry(settings, service.store)
        app.state.world_limiter = worlds.build_limiter(settings)
        app.state.metrics.watch(service)
        warming = asyncio.create_task(_warm_up(app, settings, local))
        try:
            yield
        finally:
            warming.cancel()
            app.state.readiness.stop()
            await service.close()
            await app.state.worlds.close()
            await app.state.world_limiter.close()

    app = FastAPI(
        title="worldgen",
        version=worldgen.__version__,
        summary="Voxel world generation: seamless chunks of OpenSimplex terrain as glTF or voxels.",
        description=(
            "Chunks of a world given by its seed and preset, generated on demand with "
            "reference-exact OpenSimplex noise, meshed by marching cubes, and cached in memory, "
            "on disk, in Redis and PostgreSQL. Every data URL names its generator version and "
            "its pinned world (`/v1/g/3/worlds/default@2/42/chunks/0/0/0.glb`) and is "
            "immutable; clients build them from the templates of `/v1/info` and of the world "
            "descriptor `GET /v1/worlds/{seed}?preset=...`, which are short-lived. The "
            "unversioned spellings of earlier versions (`/v1/worlds/42/chunks/0/0/0.glb`) are "
            "redirected (308) to the versioned URL. Errors are RFC 9457 problem documents."
        ),
        lifespan=lifespan,
        docs_url=None,  # app.routes.pages serves /docs and /redoc from vendored files
        redoc_url=None,
        redirect_slashes=False,  # app.trailing_slash answers those, naming no host
        # Prometheus is this service's telemetry; FastAPI's OpenTelemetry hooks cost about a
        # tenth of a cache hit and export nothing here.
        telemetry={"tracing": False, "metrics": False, "logs": False},
    )
    app.state.settings = settings
    app.state.readiness = Readiness()
    app.state.metrics = Metrics()
    app.state.batch_slots = batch.batch_slots(settings.batch_max_concurrent)
    errors.install(app)
    disconnect.install(app)
    contract.install(app, settings)
    for router in (
        chunks.router,
        columns.router,
        maps.router,
        tiles.router,
        batch.router,
        meta.router,
        health.router,
        noise.router,
        textures.router,
    ):
        app.include_router(router)
    worlds.install(app, settings)
    pages.install(app)
    # Innermost first: CORS, the body and header limits and the request metrics wrap the
    # fast path too.
    if settings.fast_path:
        app.add_middleware(ChunkFastPath, fastapi_app=app)
    app.add_middleware(LegacyRedirects)
    app.add_middleware(TrailingSlashRedirect)
    if settings.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=settings.cors_origins,
            allow_methods=["GET", "HEAD", "POST"],
            allow_headers=["If-None-Match", "Content-Type"],
            expose_headers=["ETag", "X-Cache", "Server-Timing", "Content-Encoding"],
            max_age=86400,
        )
    app.add_middleware(BodySizeLimit, max_bytes=MAX_BODY_BYTES)
    app.add_middleware(HeaderLimits)
    app.add_middleware(RequestMetrics, metrics=app.state.metrics)
    return app
