"""Faults under load: a real two-worker ``worldgen serve`` on a private Redis, under
``worldgen loadtest`` players, while the tiers and the processes under it fail.

One scenario runs once for the module (``scenario``), one phase per fault, each with its own
players in a fresh part of a fresh world (so they miss every cache tier and reach Redis and
the generation queue), and the tests below assert on what each phase recorded:

=================  ===========================================================================
phase              fault
=================  ===========================================================================
``warm-up``        none (a fresh worker's first load is slower than the rest)
``baseline``       none
``redis stall``    Redis frozen with SIGSTOP for ``STALL_SECONDS``: connections stay open and
                   nothing answers, the worst way for a tier to fail
``after stall``    Redis resumed (SIGCONT); players go on until every breaker seen closed
``disk locked``    another process holds the disk cache's SQLite write lock for the phase (as
                   a long transaction or a stalled fsync would): every write waits for the
                   busy timeout and fails. Chosen because it needs no privilege: a full,
                   size-limited volume needs a mount (CAP_SYS_ADMIN), and a read-only
                   directory does not stop root, which the tests may run as
``slow batches``   ``SLOW_BATCHES`` clients each ask a 256-chunk batch and read nothing
``worker killed``  one of the two workers SIGKILLed half a second into the phase, with
                   requests in flight
=================  ===========================================================================

Beside the players, during every phase, a checker fetches chunks the players ask for and
compares each body with the library's bytes for that chunk, and a watcher polls ``/readyz``
and ``/metrics`` on one keep-alive connection per worker process (found by the socket's owner
in ``/proc``), so it sees each worker's breakers and counters, and reads each worker's RSS.

The p50/p99 and error counts of every phase are printed as a table (the closing note of the
reliability issue quotes it).
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import itertools
import os
import random
import re
import signal
import sqlite3
import time
from collections.abc import AsyncIterator, Awaitable, Callable, Coroutine, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from conftest import REDIS_BINARY, RedisServer, unavailable, worldgen_server
from server_support import Reference, first_views, open_slow_batch, rss_mib, worker_pids
from urls import world_url

from worldgen.store.breaker import DEFAULT_COOLDOWN_SECONDS, DEFAULT_FAILURE_THRESHOLD
from worldgen.tools import loadtest
from worldgen.tools.loadtest import LoadTest, Results
from worldgen.tools.servers import ServerProcess

pytestmark = [pytest.mark.faults, pytest.mark.slow]

WORKERS = 2
PLAYERS = 4
"""Players per phase: each asks 54 chunks on arrival, 216 cold chunks at once in all: both
workers' queues busy for a few hundred milliseconds on two cores, never full (see below)."""
RADIUS = 1
BASELINE_SECONDS = 3.0
STALL_SECONDS = 5.0
"""Redis frozen this long: more than three of its 1.5 s call deadlines."""
PHASE_SECONDS = 4.0
"""Load per phase of the other faults."""
RECOVERY_SECONDS = DEFAULT_COOLDOWN_SECONDS + 1.0
"""Load after Redis resumes: a breaker that opened during the stall probes (and closes) at the
first Redis call one cool-down after it opened, so by the end of this every breaker is closed."""
KILL_AFTER_SECONDS = 0.5
"""Into the phase, so the killed worker has the players' requests in flight."""
REPLACEMENT_TIMEOUT_SECONDS = 60.0
"""A killed worker's replacement loads every kernel from numba's cache before it is ready."""
SLOW_BATCHES = 8
"""Slow batch clients: the per-process cap, so none may be refused whichever worker each meets."""
PIN_TIMEOUT_SECONDS = 60.0
"""How long to keep opening connections until one reaches each worker (the kernel picks which
worker accepts; a worker that is still starting accepts none)."""
POLL_SECONDS = 0.1
CHECK_SECONDS = 0.05
"""Pause between two checked chunks (the checker should sample, not add load)."""
REQUEST_TIMEOUT_SECONDS = 30.0
MEMORY_CACHE_MB = 64
"""Each worker's memory tier, small enough that the run fills it and memory must stay put."""
QUEUE_LIMIT = 64
"""Each worker's generation queue: more than the players' requests in flight (4 each), the
checker's one and every slow batch's window (2 per generation thread) all at one worker, so
the queue cannot fill, and a 503 without a fault would be a bug."""
WORKER_RSS_GROWTH_BOUND_MIB = MEMORY_CACHE_MB + 128.0
"""What a worker's RSS may grow at any moment beyond what the workers had once warm (~285 MiB:
numba, numpy, the kernels; measured in the same run, so a heavier library or another Python
moves the baseline, not the verdict): the full 64 MiB memory tier, and generation and
write-behind buffers, each slow batch's window, the lanes' threads and allocator slack, ~50
MiB measured (at most 381 to 400 MiB in all). Twice that slack, so that a failure is memory
that something keeps without bound: the eight slow batches generated whole, unread, add ~500
MiB."""
FAILURES_BEFORE_OPEN_BOUND = 2 * (
    DEFAULT_FAILURE_THRESHOLD + PLAYERS * loadtest.REQUESTS_IN_FLIGHT_PER_PLAYER
)
"""Redis errors a worker may count before its breaker shows open. The tier's error counter
adds up its two breakers, reads and writes (each has its own), and each may count its threshold
plus the calls already started when Redis froze that fail after the threshold was reached: at
most every player's requests in flight, all at one worker, and as many write-behind puts of the
chunks they generated."""
PROBE_SEED = 77
"""The world of the chunks asked on each watcher connection after the stall."""
PROBE_ERRORS_PER_COOLDOWN = 1
"""While open, a breaker lets one probe through per cool-down."""
STALL_P99_HANG_BOUND_MS = 1000.0 * STALL_SECONDS / 2
"""What the stall may add to the baseline's p99 before it means requests waited for Redis
itself instead of its timeouts (0.1 s a call), which are what a stall costs a miss. The issue's
aim is 250 ms; measured: the stall phase's p99 at 243 and 394 ms against the baseline's 412 and
521 (the cold players' own load), but on a shared machine other work moves either by more
than that, so the aim is the table's to show and the benchmarks' to watch, and this bound
only catches a hang."""
STALL_ANSWERED_SHARE = 0.5
"""Of what the players asked, the share the stall phase must answer, relative to the baseline's
share: requests that hang on the stalled Redis stay unanswered (unfinished) to its end."""


@dataclasses.dataclass
class Observation:
    """What one watcher connection saw at one moment."""

    at: float
    readyz: int | None  # None: the connection failed (its worker was killed)
    warmup: str
    redis: str
    disk: str
    redis_errors: float
    lock_skipped: float = 0.0
    """Misses of this worker that did not try the fleet lock because Redis reads were failing."""


@dataclasses.dataclass
class Phase:
    """What one phase recorded."""

    name: str
    results: Results = dataclasses.field(default_factory=Results)
    checked: int = 0
    wrong: list[str] = dataclasses.field(default_factory=list)
    checker_503s: list[dict[str, str]] = dataclasses.field(default_factory=list)
    observations: dict[int, list[Observation]] = dataclasses.field(default_factory=dict)
    rss_mib: dict[int, float] = dataclasses.field(default_factory=dict)
    batch_statuses: list[int] = dataclasses.field(default_factory=list)
    workers_seen: set[int] = dataclasses.field(default_factory=set)
    started: float = 0.0
    ended: float = 0.0

    def row(self) -> str:
        r = self.results
        failures = sum(r.failures.values())
        seen = [o for observations in self.observations.values() for o in observations]
        redis = "/".join(sorted({o.redis for o in seen if o.redis}))
        disk = "/".join(sorted({o.disk for o in seen if o.disk}))
        rss = max(self.rss_mib.values(), default=0.0)
        return (
            f"| {self.name} | {r.requests} | {r.elapsed_seconds:.1f} | {r.percentile(50):.0f} | "
            f"{r.percentile(99):.0f} | {r.errors} | {r.statuses.get(503, 0)} | {failures} | "
            f"{r.unfinished} | {self.checked} | {len(self.wrong)} | {rss:.0f} | "
            f"{redis} · {disk} |"
        )


@dataclasses.dataclass
class Scenario:
    """Every phase, and the worker processes before and after the kill."""

    phases: dict[str, Phase]
    watched: list[int]
    """The worker behind each watcher connection (until the kill)."""
    workers_before_kill: list[int]
    killed: int
    workers_after_kill: list[int]
    replacement_ready: bool
    warm_rss_mib: float
    """The most RSS of a worker once every worker was ready, before any load."""

    def table(self) -> str:
        head = (
            "| phase | requests | s | p50 ms | p99 ms | errors | 503 | no answer | "
            "unfinished | checked | wrong | worker RSS max MiB | breakers seen (redis · disk) |\n"
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"
        )
        rows = [head, *(phase.row() for phase in self.phases.values())]
        return "\n".join([*rows, f"worker RSS once warm: {self.warm_rss_mib:.0f} MiB"])

    def breakers(self) -> str:
        """Per watched worker: when its Redis breaker opened and closed, and its errors."""
        stall, after = self.phases["redis stall"], self.phases["after stall"]
        lines = []
        for index, seen in stall.observations.items():
            opened = next((o for o in seen if o.redis == "open"), None)
            closed = next((o for o in after.observations[index] if o.redis == "closed"), None)
            worker = f"worker {self.watched[index]}"
            if opened is None:
                lines.append(f"{worker}: Redis breaker never seen open")
                continue
            lines.append(
                f"{worker}: open {opened.at - stall.started:.1f} s into the stall "
                f"after {opened.redis_errors:.0f} Redis errors; "
                + (
                    f"closed {closed.at - after.started:.1f} s after Redis resumed"
                    if closed is not None
                    else "not closed after Redis resumed"
                )
            )
        return "\n".join(lines)


# --- processes ------------------------------------------------------------------------------


def worker_of(connection: httpx.Response, workers: list[int]) -> int | None:
    """Which of ``workers`` holds the server side of the connection ``connection`` came on:
    the socket whose inode ``/proc/net/tcp`` lists for that pair of ports."""
    stream = connection.extensions["network_stream"]
    client_port = stream.get_extra_info("client_addr")[1]
    server_port = stream.get_extra_info("server_addr")[1]
    wanted = f":{server_port:04X} "
    inode = None
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        fields = line.split()
        if f"{fields[1]} ".endswith(wanted) and fields[2].endswith(f":{client_port:04X}"):
            inode = fields[9]
    if inode is None:
        return None
    for pid in workers:
        with contextlib.suppress(OSError):
            for fd in Path(f"/proc/{pid}/fd").iterdir():
                with contextlib.suppress(OSError):
                    if os.readlink(fd) == f"socket:[{inode}]":
                        return pid
    return None


async def pin_workers(url: str, master: int) -> tuple[list[httpx.AsyncClient], list[int]]:
    """One keep-alive client per worker process (those found within ``PIN_TIMEOUT_SECONDS``),
    and the worker each is connected to."""
    workers = worker_pids(master)
    pinned: dict[int, httpx.AsyncClient] = {}
    deadline = time.monotonic() + PIN_TIMEOUT_SECONDS
    while len(pinned) < len(workers) and time.monotonic() < deadline:
        client = httpx.AsyncClient(
            base_url=url,
            timeout=REQUEST_TIMEOUT_SECONDS,
            limits=httpx.Limits(max_connections=1),
        )
        async with client.stream("GET", "/healthz") as response:
            worker = worker_of(response, workers)
            await response.aread()
        if worker is None or worker in pinned:
            await client.aclose()
            await asyncio.sleep(POLL_SECONDS)
        else:
            pinned[worker] = client
    return list(pinned.values()), list(pinned)


async def all_ready(pinned: list[httpx.AsyncClient]) -> bool:
    """Whether ``/readyz`` is 200 on every pinned connection (so in every worker)."""
    answers = [await client.get("/readyz") for client in pinned]
    return all(answer.status_code == 200 for answer in answers)


# --- the phase's companions -----------------------------------------------------------------


async def check_bytes(
    url: str, paths: list[str], reference: Reference, phase: Phase, stop: asyncio.Event
) -> None:
    """Fetch random chunks of ``paths`` until ``stop``; compare each 200 with the library."""
    rng = random.Random(phase.name)
    async with httpx.AsyncClient(base_url=url, timeout=REQUEST_TIMEOUT_SECONDS) as client:
        while not stop.is_set():
            path = rng.choice(paths)
            try:
                response = await client.get(path, headers={"Accept-Encoding": "identity"})
            except httpx.HTTPError:
                response = None  # a killed worker's connection; the players count those
            if response is None:
                pass
            elif response.status_code == 200:
                expected = await asyncio.to_thread(reference.of, path)
                phase.checked += 1
                if response.content != expected:
                    phase.wrong.append(path)
            elif response.status_code == 503:
                phase.checker_503s.append(
                    {
                        "retry-after": response.headers.get("Retry-After", ""),
                        "type": response.json().get("type", ""),
                    }
                )
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(stop.wait(), CHECK_SECONDS)


async def observe(client: httpx.AsyncClient) -> Observation:
    """``/readyz`` and the Redis error count of the worker behind ``client``'s connection."""
    at = time.monotonic()
    try:
        ready = await client.get("/readyz")
        metrics = await client.get("/metrics")
    except httpx.HTTPError:
        return Observation(at, None, "", "", "", 0.0)
    body = ready.json()
    found = re.search(
        r'^worldgen_store_errors_total\{tier="redis"\} (\S+)$', metrics.text, flags=re.MULTILINE
    )
    errors = float(found.group(1)) if found else 0.0
    found = re.search(
        r'^worldgen_fleet_lock_total\{outcome="skipped"\} (\S+)$', metrics.text, flags=re.MULTILINE
    )
    skipped = float(found.group(1)) if found else 0.0
    tiers = body["tiers"]
    return Observation(
        at,
        ready.status_code,
        body["warmup"],
        str(tiers["redis"]),
        str(tiers["disk"]),
        errors,
        skipped,
    )


async def watch(
    url: str, master: int, phase: Phase, stop: asyncio.Event, *, pinned: list[httpx.AsyncClient]
) -> None:
    """Poll readiness, breakers and worker memory until ``stop``."""
    while not stop.is_set():
        seen = await asyncio.gather(*(observe(client) for client in pinned))
        for index, observation in enumerate(seen):
            phase.observations.setdefault(index, []).append(observation)
        for pid in worker_pids(master):
            phase.workers_seen.add(pid)
            rss = rss_mib(pid)
            if rss is not None:
                phase.rss_mib[pid] = max(phase.rss_mib.get(pid, 0.0), rss)
        with contextlib.suppress(asyncio.TimeoutError):
            await asyncio.wait_for(stop.wait(), POLL_SECONDS)


async def run_phase(
    server: ServerProcess,
    phase: Phase,
    seconds: float,
    world_seed: int,
    reference: Reference,
    pinned: list[httpx.AsyncClient],
    *,
    beside: Callable[[asyncio.Event], Coroutine[Any, Any, None]] | None = None,
) -> None:
    """Players for ``seconds`` in a fresh world, with the checker, the watcher and ``beside``
    (if given) running until they are done."""
    test = LoadTest(server.url, PLAYERS, seconds, radius=RADIUS, seed=world_seed)
    stop = asyncio.Event()
    companions = [
        asyncio.create_task(check_bytes(server.url, first_views(test), reference, phase, stop)),
        asyncio.create_task(watch(server.url, server.pid, phase, stop, pinned=pinned)),
    ]
    if beside is not None:
        companions.append(asyncio.create_task(beside(stop)))
    phase.started = time.monotonic()
    try:
        phase.results = await loadtest.run(test)
    finally:
        phase.ended = time.monotonic()
        stop.set()
        await asyncio.gather(*companions)


# --- faults ---------------------------------------------------------------------------------


@contextlib.asynccontextmanager
async def disk_write_lock(cache_dir: Path) -> AsyncIterator[None]:
    """Hold the disk cache's SQLite write lock from this process (WAL: readers go on)."""
    database = sqlite3.connect(
        cache_dir / "cache.db", timeout=REQUEST_TIMEOUT_SECONDS, check_same_thread=False
    )
    try:
        await asyncio.to_thread(database.execute, "BEGIN EXCLUSIVE")
        yield
    finally:
        database.rollback()
        database.close()


async def wait_for(condition: Callable[[], Awaitable[bool]], timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if await condition():
            return True
        await asyncio.sleep(POLL_SECONDS)
    return False


async def play(server: ServerProcess, cache_dir: Path, redis: RedisServer) -> Scenario:
    """Every phase in turn; the kill last, so the replacement's warm-up skews no other phase."""
    master = server.pid
    reference = Reference()
    await asyncio.to_thread(reference.of, f"{world_url(1)}/chunks/0/0/0.glb")  # load the kernels
    phases = {
        name: Phase(name)
        for name in (
            "warm-up",
            "baseline",
            "redis stall",
            "after stall",
            "disk locked",
            "slow batches",
            "worker killed",
        )
    }
    pinned, watched = await pin_workers(server.url, master)
    try:
        # ServerProcess saw one worker ready; the other may still be loading its kernels.
        assert await wait_for(lambda: all_ready(pinned), REPLACEMENT_TIMEOUT_SECONDS)
        warm_rss = max(filter(None, (rss_mib(pid) for pid in worker_pids(master))))
        # The first load a fresh worker sees is slower (first calls, memory growing): the
        # baseline that the stall is compared with comes after it.
        await run_phase(server, phases["warm-up"], BASELINE_SECONDS, 10, reference, pinned)
        await run_phase(server, phases["baseline"], BASELINE_SECONDS, 11, reference, pinned)

        redis.pause()
        try:
            await run_phase(server, phases["redis stall"], STALL_SECONDS, 12, reference, pinned)
        finally:
            redis.resume()
        # Players go on, and each worker gets misses of its own (the players' connections may
        # all have gone to one worker): each miss asks Redis, so the next probe closes it.
        recovery = phases["after stall"]

        async def miss_on_every_worker(stop: asyncio.Event) -> None:
            for x in itertools.count():
                for z, client in enumerate(pinned):
                    path = f"{world_url(PROBE_SEED)}/chunks/{x}/0/{z}.voxels"
                    response = await client.get(path)
                    if response.status_code == 503:  # judged with the checker's 503s
                        recovery.checker_503s.append(
                            {
                                "retry-after": response.headers.get("Retry-After", ""),
                                "type": response.json().get("type", ""),
                            }
                        )
                        continue
                    recovery.checked += 1
                    if response.content != await asyncio.to_thread(reference.of, path):
                        recovery.wrong.append(path)
                with contextlib.suppress(asyncio.TimeoutError):
                    await asyncio.wait_for(stop.wait(), POLL_SECONDS)
                if stop.is_set():
                    return

        await run_phase(
            server, recovery, RECOVERY_SECONDS, 13, reference, pinned, beside=miss_on_every_worker
        )

        async with disk_write_lock(cache_dir):
            await run_phase(server, phases["disk locked"], PHASE_SECONDS, 14, reference, pinned)

        slow = [
            await asyncio.to_thread(open_slow_batch, server.port, 1000 + i)
            for i in range(SLOW_BATCHES)
        ]
        try:
            phases["slow batches"].batch_statuses = [status for _, status in slow]
            await run_phase(server, phases["slow batches"], PHASE_SECONDS, 15, reference, pinned)
        finally:
            for connection, _ in slow:
                connection.close()

        before = worker_pids(master)
        killed = before[0]

        async def kill() -> None:
            await asyncio.sleep(KILL_AFTER_SECONDS)
            os.kill(killed, signal.SIGKILL)

        killing = asyncio.create_task(kill())
        await run_phase(server, phases["worker killed"], PHASE_SECONDS, 16, reference, pinned)
        await killing

        async def replaced() -> bool:
            now = worker_pids(master)
            return len(now) == WORKERS and killed not in now

        await wait_for(replaced, REPLACEMENT_TIMEOUT_SECONDS)
        after = worker_pids(master)

        fresh, _ = await pin_workers(server.url, master)
        try:
            ready = len(fresh) == WORKERS and await wait_for(
                lambda: all_ready(fresh), REPLACEMENT_TIMEOUT_SECONDS
            )
        finally:
            for client in fresh:
                await client.aclose()
    finally:
        for client in pinned:
            await client.aclose()
    return Scenario(phases, watched, before, killed, after, ready, warm_rss)


@pytest.fixture(scope="module")
def scenario(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Scenario]:
    if not Path(REDIS_BINARY).exists():
        unavailable(f"no redis-server binary at {REDIS_BINARY}")
    redis = RedisServer(REDIS_BINARY, tmp_path_factory.mktemp("faults-redis"))
    redis.start()
    directory = tmp_path_factory.mktemp("faults-server")
    server = worldgen_server(
        directory,
        redis_url=redis.url,
        workers=WORKERS,
        settings={
            "WORLDGEN_MEMORY_CACHE_MB": str(MEMORY_CACHE_MB),
            "WORLDGEN_QUEUE_LIMIT": str(QUEUE_LIMIT),
        },
    )
    try:
        server.start()
        yield asyncio.run(play(server, directory / "cache", redis))
    finally:
        server.stop()
        redis.kill()


# --- what must hold -------------------------------------------------------------------------


def test_report(scenario: Scenario, capsys: pytest.CaptureFixture[str]) -> None:
    with capsys.disabled():
        print(f"\nfaults under load ({PLAYERS} players, {WORKERS} workers):\n{scenario.table()}")
        print(scenario.breakers())
    assert all(phase.results.requests > 0 for phase in scenario.phases.values())


def test_no_wrong_bytes_ever(scenario: Scenario) -> None:
    for phase in scenario.phases.values():
        assert phase.checked > 0, phase.name
        assert phase.wrong == [], phase.name


def test_worker_memory_stays_bounded(scenario: Scenario) -> None:
    bound = scenario.warm_rss_mib + WORKER_RSS_GROWTH_BOUND_MIB
    for phase in scenario.phases.values():
        assert phase.rss_mib, phase.name
        assert max(phase.rss_mib.values()) < bound, (phase.name, phase.rss_mib, bound)


def test_every_503_is_an_overload_with_retry_after(scenario: Scenario) -> None:
    for phase in scenario.phases.values():
        assert phase.results.unhinted_503s == 0, phase.name
        for refusal in phase.checker_503s:
            assert refusal["type"] == "urn:worldgen:problem:overloaded", phase.name
            assert int(refusal["retry-after"]) >= 1, phase.name


def test_no_503_without_overload(scenario: Scenario) -> None:
    # Without a fault, and with slow batch readers held to their window, nothing is refused.
    for name in ("warm-up", "baseline", "slow batches"):
        phase = scenario.phases[name]
        assert phase.results.statuses.get(503, 0) == 0, name
        assert not phase.checker_503s, name
    assert scenario.phases["slow batches"].batch_statuses == [200] * SLOW_BATCHES


def test_no_errors_but_from_the_killed_worker(scenario: Scenario) -> None:
    # A tier failing costs hit rate, never a request: 503 (overloaded) at most.
    for name, phase in scenario.phases.items():
        statuses = {s for s in phase.results.statuses if s >= 400 and s != 503}
        assert statuses == set(), name
        if name != "worker killed":
            assert not phase.results.failures, (name, phase.results.failures)


def test_readyz_stays_200(scenario: Scenario) -> None:
    for name, phase in scenario.phases.items():
        for observation in (o for seen in phase.observations.values() for o in seen):
            if name == "worker killed" and (
                observation.readyz is None or observation.warmup != "done"
            ):
                continue  # the killed worker's connection, or its replacement warming up
            # A worker uvicorn restarted (its health check timed out) shows in workers_seen.
            assert observation.readyz == 200, (name, observation, phase.workers_seen)


def test_no_other_fault_costs_a_worker(scenario: Scenario) -> None:
    # A worker whose event loop stalls past uvicorn's health check would be killed and
    # restarted: no fault before the kill may do that.
    for name, phase in scenario.phases.items():
        if name != "worker killed":
            assert phase.workers_seen == set(scenario.workers_before_kill), name


def test_killed_worker_is_replaced(scenario: Scenario) -> None:
    assert len(scenario.workers_before_kill) == WORKERS
    assert scenario.killed not in scenario.workers_after_kill
    assert len(scenario.workers_after_kill) == WORKERS
    assert scenario.replacement_ready


def test_redis_breaker_opens_within_its_failures_and_closes_after_a_probe(
    scenario: Scenario,
) -> None:
    stall, after = scenario.phases["redis stall"], scenario.phases["after stall"]
    watched = 0
    for index, seen in stall.observations.items():
        opened = next((o for o in seen if o.redis == "open"), None)
        if opened is None:
            continue  # this connection's worker got no Redis call (rare): nothing to judge
        watched += 1
        assert opened.redis_errors <= FAILURES_BEFORE_OPEN_BOUND, opened
        later = after.observations[index]
        assert later[-1].redis == "closed", later[-1]
        # Open until Redis resumed: from then on no error but one probe per cool-down.
        settled = [o for o in seen if o.at >= opened.at + STALL_SECONDS / 2]
        if settled:
            cooldowns = (settled[-1].at - settled[0].at) / DEFAULT_COOLDOWN_SECONDS
            added = settled[-1].redis_errors - settled[0].redis_errors
            assert added <= PROBE_ERRORS_PER_COOLDOWN * (int(cooldowns) + 1), settled
    assert watched > 0


def test_every_worker_is_watched(scenario: Scenario) -> None:
    assert sorted(scenario.watched) == scenario.workers_before_kill


def test_a_redis_stall_skips_the_fleet_lock_while_reads_fail(scenario: Scenario) -> None:
    # A worker whose Redis read breaker opened does not try the fleet lock on the same Redis
    # for its misses (a second timeout each): they are counted as skipped.
    stall = scenario.phases["redis stall"]
    judged = 0
    for seen in stall.observations.values():
        opened = [o for o in seen if o.redis == "open"]
        if not opened:
            continue  # this connection's worker got no Redis call (rare): nothing to judge
        judged += 1
        assert seen[-1].lock_skipped > seen[0].lock_skipped, seen
    assert judged > 0


def test_redis_stall_costs_little_latency(scenario: Scenario) -> None:
    baseline, stall = scenario.phases["baseline"].results, scenario.phases["redis stall"].results

    def answered_share(results: Results) -> float:
        asked = results.requests + sum(results.failures.values()) + results.unfinished
        return results.requests / asked

    # No request waited for the stalled Redis itself: it would be unanswered at the end of
    # the stall, or have taken seconds.
    assert answered_share(stall) >= STALL_ANSWERED_SHARE * answered_share(baseline), (
        stall.report(),
        baseline.report(),
    )
    p99 = (stall.percentile(99), baseline.percentile(99))
    assert p99[0] - p99[1] < STALL_P99_HANG_BOUND_MS, p99
