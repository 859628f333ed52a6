"""Pre-generation throughput: chunks/s of the local ``pregen`` and of ``pregen --dask``.

Run ``python bench/pregen.py [--radius R] [--out FILE]``. Every run generates the same job (GLB
chunks of two rows within ``--radius`` columns of a centre, a new seed per run so nothing is
stored yet) into a private Redis on loopback: the local pre-generation with 1 and 2 generation
threads, then a Dask ``LocalCluster`` of 1 and 2 worker processes (one thread each). The
clusters are started, and each worker has generated one warm-up region, before the clock
starts, so the figures are steady-state throughput, not process start-up. ``--out`` writes the
figures as JSON for scripts/capacity.py.
"""

from __future__ import annotations

import argparse
import asyncio
import io
import json
import os
import shutil
import tempfile
import time
from pathlib import Path

from dask import distributed

import worldgen
from worldgen.service import ChunkService
from worldgen.tools.dask_pregen import DaskPregenerator
from worldgen.tools.pregen import Pregenerator, PregenJob, open_store
from worldgen.tools.servers import free_port, redis_process

REDIS_BINARY = "/usr/bin/redis-server"
RADIUS = 4
"""49 columns x 2 rows: ~100 chunks, tens of seconds per run on a loaded 2-core machine."""
ROWS = (0, 1)
CENTER = (40, -40)


def job(seed: int, radius: int) -> PregenJob:
    return PregenJob(seed=seed, center=CENTER, radius=radius, y_range=ROWS, fmt="glb")


def local_run(url: str, threads: int, pregen_job: PregenJob) -> float:
    """Chunks/s of the local pre-generation with ``threads`` generation threads."""

    async def run() -> float:
        service = ChunkService(open_store(url), workers=threads)
        try:
            summary = await Pregenerator(service, stream=io.StringIO()).run(pregen_job)
        finally:
            await service.close()
        assert summary.generated == pregen_job.count(), summary.describe()
        return summary.generated / summary.elapsed_seconds

    return asyncio.run(run())


def dask_run(url: str, workers: int, seed: int, radius: int) -> tuple[float, list[int]]:
    """Chunks/s of ``pregen --dask`` on a local cluster of ``workers`` processes."""
    with distributed.LocalCluster(
        n_workers=workers,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        host="127.0.0.1",
    ) as cluster:
        warm = DaskPregenerator(cluster.scheduler_address, url, stream=io.StringIO())
        warm.run(job(seed + 1000, 1))  # every worker loads the kernels once
        runner = DaskPregenerator(cluster.scheduler_address, url, stream=io.StringIO())
        started = time.monotonic()
        summary = runner.run(job(seed, radius))
        elapsed = time.monotonic() - started
    assert summary.generated == job(seed, radius).count(), summary.describe()
    # the chunks each worker generated, without the workers' host names and process ids
    return summary.generated / elapsed, sorted(summary.per_worker.values())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--radius", type=int, default=RADIUS)
    parser.add_argument("--out", type=Path, help="write the figures here as JSON")
    args = parser.parse_args()
    if shutil.which(REDIS_BINARY) is None:
        raise SystemExit(f"no {REDIS_BINARY}")
    worldgen.warmup()
    figures: dict[str, float] = {}
    per_worker: dict[str, list[int]] = {}
    with tempfile.TemporaryDirectory() as directory:
        root = Path(directory)
        with redis_process(REDIS_BINARY, free_port(), root, log=root / "redis.log") as redis:
            url = f"{redis.url}/0"
            for threads in (1, 2):
                local_run(url, threads, job(threads, 1))  # untimed: every thread warms up
                figures[f"local, {threads} thread(s)"] = local_run(
                    url, threads, job(100 + threads, args.radius)
                )
            for workers in (1, 2):
                name = f"dask, {workers} worker process(es)"
                figures[name], per_worker[name] = dask_run(url, workers, 200 + workers, args.radius)
    chunks = job(0, args.radius).count()
    print(
        f"{chunks} GLB chunks per run (radius {args.radius}, rows {ROWS}), cores: {os.cpu_count()}"
    )
    print(f"{'pre-generation':<32} {'chunks/s':>9}")
    for name, rate in figures.items():
        print(f"{name:<32} {rate:>9.1f}")
    for name, counts in per_worker.items():
        print(f"{name}: generated per worker {counts}")
    if args.out is not None:
        report = {
            "bench": "pregen",
            "chunks_per_run": chunks,
            "format": "glb",
            "chunks_per_s": figures,
            "per_worker": per_worker,
            "cores": os.cpu_count(),
        }
        args.out.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
