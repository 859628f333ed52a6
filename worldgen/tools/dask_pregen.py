"""Pre-generation on a Dask cluster: the job of :mod:`worldgen.tools.pregen`, spread over
machines.

The job's chunk columns are cut into square regions of ``REGION_COLUMNS`` x ``REGION_COLUMNS``
columns (every row of each), and each region is one task: a worker opens the shared store
(Redis, say), skips the chunks it already holds and generates the rest through a
:class:`~worldgen.service.ChunkService` of one thread, so keys, bytes and ETags are exactly
those the server would serve. Regions are submitted centre first, in the spiral order of the
local pre-generation, at most ``in_flight`` at a time (the driver holds no more than that in
memory, whatever the radius). A rerun resumes: stored chunks are skipped. A worker that dies
loses only the region it was on: Dask gives the task to another worker, which skips what was
stored before the death. With a Redis store the workers take the fleet lock, so two workers
never generate one chunk at once.

Addresses: ``tcp://HOST:PORT`` is a running scheduler (``dask scheduler`` on one machine,
``dask worker tcp://HOST:PORT --nthreads 1`` on each); ``local:N`` starts a cluster of N worker
processes on this machine for the run.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import dataclasses
import functools
import os
import socket
import sys
import time
from collections.abc import Iterator
from typing import Any, TextIO

import worldgen
from worldgen.errors import InvalidArgumentValue
from worldgen.service import ChunkRequest, ChunkService
from worldgen.store.lock import FleetLock
from worldgen.tools.pregen import PregenJob, PregenSummary, Progress, open_store, spiral

REGION_COLUMNS = 4
"""Columns per region side: 16 columns of ~6 rows is ~100 chunks, about a second of work per
task, so scheduling costs ~1% and a lost worker loses about a second."""
IN_FLIGHT_PER_WORKER = 2
"""Regions queued per worker thread: one running, one ready when it finishes."""
CHUNKS_IN_FLIGHT = 4
"""Chunks of a region in progress at once on a worker: one generating in its thread while the
others wait on the store (lookups, the fleet lock, writes), so round trips overlap the work."""
LOCAL_PREFIX = "local:"
MAX_LOCAL_WORKERS = 256


@dataclasses.dataclass(frozen=True)
class Region:
    """One task: the job's chunk columns ``columns`` (absolute cx, cz), every row of each."""

    index: tuple[int, int]
    columns: tuple[tuple[int, int], ...]


@dataclasses.dataclass(frozen=True)
class RegionReport:
    """What a worker did with one region."""

    region: tuple[int, int]
    worker: str
    generated: int
    skipped: int
    failed: int
    bytes_written: int
    seconds: float


@dataclasses.dataclass
class DaskSummary(PregenSummary):
    """A pre-generation summary plus bytes and what each worker did."""

    bytes_written: int = 0
    per_worker: dict[str, int] = dataclasses.field(default_factory=dict)
    workers: int = 0

    def describe(self) -> str:
        """The local summary's line, then bytes and the chunks each worker generated."""
        lines = [super().describe()]
        lines.append(f"{self.bytes_written / 1e6:.1f} MB written by {self.workers} workers")
        for worker, count in sorted(self.per_worker.items()):
            lines.append(f"  {worker}: {count} generated")
        return "\n".join(lines)


def regions(job: PregenJob) -> Iterator[Region]:
    """The job's columns grouped into regions, in the order the spiral first reaches them."""
    cx0, cz0 = job.center
    grouped: dict[tuple[int, int], list[tuple[int, int]]] = {}
    for dx, dz in spiral(job.radius):
        cx, cz = cx0 + dx, cz0 + dz
        grouped.setdefault((cx // REGION_COLUMNS, cz // REGION_COLUMNS), []).append((cx, cz))
    for index, columns in grouped.items():  # dicts keep insertion order: centre first
        yield Region(index, tuple(columns))


def pregen_region(job: PregenJob, store: str | None, region: Region) -> RegionReport:
    """Generate one region into ``store`` (runs on a worker; stored chunks are skipped)."""
    _warm_up_worker()
    return asyncio.run(_pregen_region(job, store, region))


@functools.cache
def _warm_up_worker() -> None:
    """Load every kernel once per worker process, before its first region (as the server and
    the local pre-generation do), so no region pays for a kernel it happens to need first."""
    worldgen.warmup()


async def _pregen_region(job: PregenJob, spec: str | None, region: Region) -> RegionReport:
    started = time.monotonic()
    low, high = job.rows()
    lock = FleetLock(spec, prefix="wg-lock:") if spec and spec.startswith("redis") else None
    service = ChunkService(open_store(spec), workers=1, fleet_lock=lock)
    slots = asyncio.Semaphore(CHUNKS_IN_FLIGHT)

    async def visit(request: ChunkRequest) -> tuple[str, int]:
        """("generated", bytes), ("skipped", 0) or ("failed", 0) for one chunk."""
        async with slots:
            prepared = service.prepare(request)
            if await service.is_stored(prepared):
                return "skipped", 0
            try:
                result = await service.fetch(prepared)
            except Exception:  # counted; the region goes on (as the local pregen does)
                return "failed", 0
            if result.cache != "miss":  # another worker stored it meanwhile
                return "skipped", 0
            return "generated", len(result.data)

    try:
        outcomes = await asyncio.gather(
            *(
                visit(
                    ChunkRequest(
                        job.seed,
                        *(cx, cy, cz),
                        fmt=job.fmt,
                        preset=job.preset,
                        lod=job.lod,
                        config=job.config,
                    )
                )
                for cx, cz in region.columns
                for cy in range(low, high + 1)
            )
        )
    finally:
        await service.close()
        if lock is not None:
            await lock.close()
    counts = collections.Counter(outcome for outcome, _ in outcomes)
    generated, skipped, failed = counts["generated"], counts["skipped"], counts["failed"]
    written = sum(size for _, size in outcomes)
    return RegionReport(
        region=region.index,
        worker=f"{socket.gethostname()}:{os.getpid()}",
        generated=generated,
        skipped=skipped,
        failed=failed,
        bytes_written=written,
        seconds=time.monotonic() - started,
    )


def parse_address(address: str) -> tuple[str, int | None]:
    """``("tcp://HOST:PORT", None)`` or ``("local", N)``; ``InvalidArgumentValue`` otherwise."""
    if address.startswith(LOCAL_PREFIX):
        text = address[len(LOCAL_PREFIX) :]
        if not text.isdigit() or not 1 <= int(text) <= MAX_LOCAL_WORKERS:
            raise InvalidArgumentValue(
                f"--dask {address!r}: local:N needs N in [1, {MAX_LOCAL_WORKERS}]",
                parameter="dask",
            )
        return "local", int(text)
    if address.startswith(("tcp://", "tls://")) and ":" in address.split("://", 1)[1]:
        return address, None
    raise InvalidArgumentValue(
        f"--dask {address!r} must be tcp://HOST:PORT (a scheduler) or local:N", parameter="dask"
    )


class DaskPregenerator:
    """Runs a job on a Dask cluster; ``stop()`` cancels what has not started (signal safe).

    Parameters
    ----------
    address : str
        ``tcp://HOST:PORT`` or ``local:N`` (see :func:`parse_address`).
    store : str or None
        The store spec every worker opens (:func:`worldgen.tools.pregen.open_store`); it must
        be shared by the workers (Redis, or a disk path on a shared file system).
    in_flight : int or None
        Regions submitted and not yet finished; None: ``IN_FLIGHT_PER_WORKER`` per worker.
    stream : text stream or None
        Where progress goes (stderr by default).
    """

    def __init__(
        self,
        address: str,
        store: str | None,
        *,
        in_flight: int | None = None,
        stream: TextIO | None = None,
    ) -> None:
        self.address, self.local_workers = parse_address(address)
        if in_flight is not None and in_flight < 1:
            raise InvalidArgumentValue(f"in_flight must be at least 1, got {in_flight}")
        self.store = store
        self.in_flight = in_flight
        self.stream = stream if stream is not None else sys.stderr
        self._stopped = False

    def stop(self) -> None:
        """Submit no more regions and cancel those not finished; the run then returns."""
        self._stopped = True

    def run(self, job: PregenJob) -> DaskSummary:
        """Run ``job``; validation errors are raised before the cluster is touched."""
        summary = DaskSummary(total=job.count())  # validates the job
        try:
            from dask.distributed import Client, LocalCluster
        except ImportError as error:
            raise InvalidArgumentValue(
                "--dask needs the dask extra: pip install 'worldgen[dask]'", parameter="dask"
            ) from error

        with contextlib.ExitStack() as cleanup:
            if self.local_workers is not None:
                cluster = cleanup.enter_context(
                    LocalCluster(
                        n_workers=self.local_workers,
                        threads_per_worker=1,
                        processes=True,
                        dashboard_address=None,
                        host="127.0.0.1",
                    )
                )
                client = cleanup.enter_context(Client(cluster))
            else:
                client = cleanup.enter_context(Client(self.address))
            self._run(client, job, summary)
        return summary

    def _run(self, client: Any, job: PregenJob, summary: DaskSummary) -> None:
        from dask.distributed import as_completed

        threads = sum(client.nthreads().values())
        summary.workers = len(client.nthreads())
        limit = self.in_flight or IN_FLIGHT_PER_WORKER * max(threads, 1)
        progress = Progress(self.stream, summary)
        started = time.monotonic()
        per_worker: collections.Counter[str] = collections.Counter()
        pending = regions(job)
        running = as_completed()
        submitted = 0

        def submit_one() -> bool:
            nonlocal submitted
            region = next(pending, None)
            if region is None:
                return False
            # pure=False: a rerun is new work even for the same arguments
            running.add(client.submit(pregen_region, job, self.store, region, pure=False))
            submitted += 1
            return True

        while submitted < limit and submit_one():
            pass
        try:
            for future in running:
                if self._stopped:
                    break
                report: RegionReport = future.result()
                summary.generated += report.generated
                summary.skipped += report.skipped
                summary.failed += report.failed
                summary.bytes_written += report.bytes_written
                per_worker[report.worker] += report.generated
                progress.update()
                if not self._stopped:
                    submit_one()
        except KeyboardInterrupt:
            self._stopped = True
        finally:
            if self._stopped:
                client.cancel(list(running.futures))
            summary.per_worker = dict(per_worker)
            summary.interrupted = self._stopped and summary.done < summary.total
            summary.elapsed_seconds = time.monotonic() - started
            progress.close()
