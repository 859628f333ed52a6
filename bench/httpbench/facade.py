"""The ceiling of cold generation: the ``ChunkService`` facade itself, in this process (one per
server worker), with the server's generation threads, the same number of requests in flight,
and the same cold chunks."""

from __future__ import annotations

import asyncio
import itertools
import multiprocessing
import time
from multiprocessing.synchronize import Barrier
from pathlib import Path

import worldgen
from bench.httpbench.measurements import Load, median_load, percentile, run_async
from bench.httpbench.runs import Bench
from bench.httpbench.scenarios import SEED, ColdWalk, cold_chunk, walk_slices
from worldgen.service import ChunkRequest, ChunkService
from worldgen.store import TierOptions, build_store

MEMORY_CACHE_BYTES = 256 << 20
DISK_CACHE_BYTES = 2048 << 20
"""The server's default tiers (``app.settings``), mirrored by the in-process memory+disk row."""
STOP_TIMEOUT_S = 30.0
"""How long a facade process may take to exit after its last run."""


async def facade_walk(
    service: ChunkService, walk: ColdWalk, duration: float, concurrency: int, step: int, first: int
) -> tuple[int, list[float]]:
    """Chunks served and their latencies (s) with ``concurrency`` requests always in flight."""
    indices = itertools.count(walk.start + first, step)
    latencies: list[float] = []
    deadline = time.perf_counter() + duration

    async def client() -> None:
        while (started := time.perf_counter()) < deadline:
            cx, cy, cz = cold_chunk(next(indices))
            result = await service.get(ChunkRequest(SEED, cx, cy, cz, "glb"))
            ended = time.perf_counter()
            if ended <= deadline and result.cache == "miss":
                latencies.append(ended - started)

    await asyncio.gather(*(client() for _ in range(concurrency)))
    return len(latencies), latencies


def build_facade(threads: int, disk_dir: Path | None) -> ChunkService:
    """The facade over memory (and disk when ``disk_dir``), as ``app.main.build_service``."""
    options = TierOptions(
        memory_bytes=MEMORY_CACHE_BYTES, disk_dir=disk_dir, disk_bytes=DISK_CACHE_BYTES
    )
    return ChunkService(build_store(options), workers=threads)


def facade_process(
    bench: Bench,
    threads: int,
    disk_dir: Path | None,
    rank: int,
    processes: int,
    barrier: Barrier | None,
) -> list[tuple[int, list[float], float]]:
    """Per repetition: chunks, latencies and CPU seconds of one facade (one server worker)."""
    worldgen.warmup()
    results = []

    async def repetitions() -> None:
        service = build_facade(threads, disk_dir)
        try:
            for repetition in range(bench.repeats):
                warm, measured = walk_slices(repetition)
                await facade_walk(service, warm, bench.warmup, bench.connections, processes, rank)
                if barrier is not None:
                    await asyncio.to_thread(barrier.wait)
                before = time.process_time()
                count, latencies = await facade_walk(
                    service, measured, bench.duration, bench.connections, processes, rank
                )
                results.append((count, latencies, time.process_time() - before))
        finally:
            await service.close()

    run_async(repetitions())
    return results


def _facade_child(
    arguments: tuple[Bench, int, Path | None, int, int, Barrier],
    queue: multiprocessing.Queue[list[tuple[int, list[float], float]]],
) -> None:
    queue.put(facade_process(*arguments))


def facade_row(bench: Bench, processes: int, threads: int, disk_dir: Path | None) -> Load:
    """The facade's cold chunks/s: one per server worker process, each with ``threads``."""
    if processes == 1:
        per_process = [facade_process(bench, threads, disk_dir, 0, 1, None)]
    else:
        # fork: the children need none of this process's state and start at once (spawn
        # would import numpy, numba and the kernels again in each).
        context = multiprocessing.get_context("fork")
        barrier = context.Barrier(processes)
        queue: multiprocessing.Queue[list[tuple[int, list[float], float]]] = context.Queue()
        children = [
            context.Process(
                target=_facade_child,
                args=((bench, threads, disk_dir, rank, processes, barrier), queue),
            )
            for rank in range(processes)
        ]
        for child in children:
            child.start()
        try:
            per_process = [queue.get() for _ in children]
        finally:
            for child in children:
                child.join(timeout=STOP_TIMEOUT_S)
                if child.is_alive():
                    child.kill()
    loads = []
    for repetition in range(bench.repeats):
        count = sum(results[repetition][0] for results in per_process)
        latencies = sorted(t for results in per_process for t in results[repetition][1])
        cpu = sum(results[repetition][2] for results in per_process)
        loads.append(
            Load(
                requests_per_s=count / bench.duration,
                p50_ms=percentile(latencies, 0.5) * 1e3,
                p99_ms=percentile(latencies, 0.99) * 1e3,
                bad=0,
                client_cpu=0.0,
                server_cpu_us=cpu / max(count, 1) * 1e6,
            )
        )
    return median_load(loads)
