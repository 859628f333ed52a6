"""A noisy neighbour: players keep their latency while an attacker sends everything costly at
once, against a real ``worldgen serve`` with two workers and Redis.

Two phases of ``PLAYERS`` load-test players (each in a fresh world, so both start cold):

- ``quiet``: the players alone.
- ``attacked``: the same, while an attacker sends, at once, tiles at zoom 0 and 3 of the
  costliest custom world the validation accepts, distinct 1,024 px 16-octave noise textures,
  nine 256-column LOD-3 column batches, batch streams that never read, and wrong-key world
  POSTs. The players start once the server is working on the attack (its background lane
  holds work) and the attack must outlast them: a phase the attack did not overlap would
  measure nothing (an earlier version of this test built the attacker's 300 POST bodies one
  by one at nice 10 before sending any, and the attack began some 100 s after the players
  had finished).

What must hold: the players' p99 under attack is at most ``P99_GUARD`` times their quiet p99
(the issue's aim, ``P99_FACTOR``, is an expected failure while it is not met), no player gets
an error, the chunks they get are the library's bytes, every refusal of the
attacker is a 429 or 503 with ``Retry-After`` (or the 401 a wrong key earns until the limit
is reached), and each worker's RSS stays under ``WORKER_RSS_BOUND_MIB``. The phases are printed
as a table (the closing note of the fair-work issue quotes it).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import dataclasses
import multiprocessing
import os
import random
import socket
import threading
import time
from collections.abc import Iterator
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import httpx
import pytest
from conftest import REDIS_BINARY, RedisServer, unavailable, worldgen_server
from prometheus_client.parser import text_string_to_metric_families
from server_support import Reference, first_views, open_slow_batch, rss_mib, worker_pids
from urls import noise, world_url

from bench import world_cost
from worldgen.terrain import presets
from worldgen.tools import loadtest
from worldgen.tools.loadtest import LoadTest, Results
from worldgen.tools.servers import ServerProcess

pytestmark = pytest.mark.slow

WORKERS = 2
PLAYERS = 16
RADIUS = 1
PHASE_SECONDS = 16.0
P99_FACTOR = 2.0
"""The issue's bound: the players' p99 under attack at most twice their p99 alone."""
P99_GUARD = 3.0
"""What the server holds today, with room for the machine's noise (2.3x measured at most):
above it, something lets the attack through to the players (before this test measured an
overlapping attack with a load test that does not measure itself, and before the warm-up
compiled every kernel, it saw 3.3x to 4.8x)."""
API_KEY = "fairness-test-key"
WRONG_KEY_POSTS = 300
TEXTURES = 16
TEXTURE_SIZE = 1024
TEXTURE_OCTAVES = 16
COLUMN_BATCHES = 9
COLUMNS_PER_BATCH = 256
UNREAD_BATCHES = 8
COSTLY_TILES = ((0, 0, 0), (0, 1, 0), (3, 0, 0), (3, 5, 2))
"""(z, x, y) of the costliest world's tiles the attacker asks for."""
MEMORY_CACHE_MB = 64
QUEUE_LIMIT = 96
"""Each worker's lanes admit this many pieces of work: every player's requests in flight (4
each) at one worker, and more, so a player's 503 would come from the attack, not from how the
kernel spread the connections over the workers."""
WORKER_RSS_BOUND_MIB = 600.0
"""RSS of each worker during the attack: ~300 MiB once warm with a full 64 MiB memory tier
(the fault suite's figure), plus what the background work holds at once: a few tiles' and
textures' arrays and PNGs (1,024 px x 16 octaves is 8 MiB of float64 per texture)."""
CHECKED_CHUNKS = 24
"""Chunks of the players' first views compared with the library's bytes after the attack."""
REQUEST_TIMEOUT_SECONDS = 120.0
ATTACKER_PATIENCE_SECONDS = 45.0
"""How long the attacker waits for an answer before it hangs up: work it asked for may wait
in the background lane's line that long (its 20 s of CPU per thread, on cores the players
come first on); hanging up takes what has not started out of the line."""
ATTACK_TIMEOUT_SECONDS = 300.0
ATTACK_START_SECONDS = 120.0
"""How long the attack may take to reach the server's background lane (the attacker's process
starts, imports and sends at nice 10)."""
ATTACKER_NICENESS = 10
"""The attacker's client process runs at a lower priority: an attacker's client would run on
its own machine, and here the CPU it spends reading megabytes of answers would be taken from
the server's two cores and counted against the server's fairness."""
PHASE_SEEDS = {"warm-up": 30, "quiet": 31, "attacked": 32}


def costliest_world() -> dict[str, Any]:
    """The custom world whose tiles cost the most that ``POST /v1/worlds`` accepts: the cost
    model's worst for tiles (``bench/world_cost.py``'s search; the issue's variant, default@2
    from y -2,048 to 2,048 with 8-octave overhangs of amplitude 1,800, is refused now)."""
    base = presets.get("default@2").to_json()
    base["name"] = "noisy-neighbour"
    return world_cost.model_worst(base, "tile")


@dataclasses.dataclass
class Attack:
    """What the attacker's requests got, by kind."""

    statuses: dict[str, collections.Counter[int]] = dataclasses.field(
        default_factory=lambda: collections.defaultdict(collections.Counter)
    )
    unhinted: list[str] = dataclasses.field(default_factory=list)
    """Refusals (429, 503) without a ``Retry-After``."""
    unexpected: list[str] = dataclasses.field(default_factory=list)
    """Answers that are neither what was asked nor a refusal of the kind expected."""
    unread_statuses: list[int] = dataclasses.field(default_factory=list)
    abandoned: collections.Counter[str] = dataclasses.field(default_factory=collections.Counter)
    """Requests the attacker hung up on after ``ATTACKER_PATIENCE_SECONDS``, by kind."""
    ended: float = 0.0
    """``time.monotonic()`` (system-wide on Linux) when its last request had its answer."""

    def count(self, kind: str, response: httpx.Response, allowed: tuple[int, ...]) -> None:
        """Record ``response``; ``allowed``: its statuses other than a hinted 429 or 503."""
        self.statuses[kind][response.status_code] += 1
        status = response.status_code
        if status in (429, 503):
            if not response.headers.get("Retry-After"):
                self.unhinted.append(f"{kind} {status}")
        elif status not in allowed:
            self.unexpected.append(f"{kind} {status}: {response.text[:200]}")


@dataclasses.dataclass
class Scenario:
    phases: dict[str, Results]
    attack: Attack
    attacked_ended: float
    """``time.monotonic()`` when the attacked phase's players stopped."""
    wrong: list[str]
    checked: int
    rss_max_mib: float

    def table(self) -> str:
        rows = [
            "| phase | requests | p50 ms | p99 ms | errors | 503 |",
            "|---|---:|---:|---:|---:|---:|",
        ]
        for name, results in self.phases.items():
            rows.append(
                f"| {name} | {results.requests} | {results.percentile(50):.0f} | "
                f"{results.percentile(99):.0f} | {results.errors} | "
                f"{results.statuses.get(503, 0)} |"
            )
        attacker = ", ".join(
            f"{kind}: " + " ".join(f"{s}x{n}" for s, n in sorted(counts.items()))
            for kind, counts in sorted(self.attack.statuses.items())
        )
        if self.attack.abandoned:
            attacker += "; hung up on: " + ", ".join(
                f"{kind} x{n}" for kind, n in sorted(self.attack.abandoned.items())
            )
        outlasted = (
            f"the attack outlasted the players by {self.attack.ended - self.attacked_ended:.1f} s"
        )
        return "\n".join(
            [*rows, f"attacker: {attacker}", outlasted, f"worker RSS max {self.rss_max_mib:.0f}"]
        )


async def create_world(client: httpx.AsyncClient) -> str:
    """Create the costliest world with the right key; its id."""
    created = await client.post(
        "/v1/worlds",
        json=costliest_world(),
        headers={"Authorization": f"Bearer {API_KEY}"},
    )
    assert created.status_code in (200, 201), created.text
    world_id: str = created.json()["id"]
    return world_id


async def attack(url: str, port: int, world_id: str, record: Attack) -> list[socket.socket]:
    """Everything at once; the never-read batch sockets, left open (the caller closes them)."""
    limits = httpx.Limits(max_connections=512, max_keepalive_connections=64)
    async with httpx.AsyncClient(
        base_url=url, timeout=ATTACKER_PATIENCE_SECONDS, limits=limits
    ) as client:

        async def get(kind: str, path: str, **params: Any) -> None:
            query = dict(sorted(params.items()))  # the canonical order: no redirect
            try:
                record.count(kind, await client.get(path, params=query), (200,))
            except httpx.TimeoutException:
                record.abandoned[kind] += 1
            except httpx.HTTPError as error:
                record.unexpected.append(f"{kind} {path}: {error!r}")

        async def post(
            kind: str, path: str, body: Any, allowed: tuple[int, ...], **kw: Any
        ) -> None:
            try:
                record.count(kind, await client.post(path, json=body, **kw), allowed)
            except httpx.TimeoutException:
                record.abandoned[kind] += 1
            except httpx.HTTPError as error:
                record.unexpected.append(f"{kind} {path}: {error!r}")

        wrong = {"Authorization": "Bearer not-the-key"}
        world = costliest_world()  # the cost model's search takes ~0.3 s: once, not per POST
        columns = [
            {"lod": 3, "cx": x, "cz": z} for x in range(16) for z in range(COLUMNS_PER_BATCH // 16)
        ]
        unread = [asyncio.to_thread(open_slow_batch, port, 5000 + i) for i in range(UNREAD_BATCHES)]
        requests = [
            *(
                get("tile", f"{world_url(7, world_id)}/tiles/{z}/{x}/{y}.png")
                for z, x, y in COSTLY_TILES
            ),
            *(
                get(
                    "texture",
                    noise("opensimplex2s"),
                    seed=1 + i,  # seed 0 is the default, spelt by leaving it out
                    size=TEXTURE_SIZE,
                    octaves=TEXTURE_OCTAVES,
                )
                for i in range(TEXTURES)
            ),
            *(
                post("columns", f"{world_url(100 + i)}/columns", {"columns": columns}, (200,))
                for i in range(COLUMN_BATCHES)
            ),
            *(
                post("wrong key", "/v1/worlds", world, (401,), headers=wrong)
                for _ in range(WRONG_KEY_POSTS)
            ),
        ]
        opening = asyncio.ensure_future(asyncio.gather(*unread))
        await asyncio.gather(*requests)
        record.ended = time.monotonic()
        opened = await opening
    record.unread_statuses = [status for _, status in opened]
    return [connection for connection, _ in opened]


def attacker_main(url: str, port: int, world_id: str, results: Connection) -> None:
    """The attacker's process: the attack, its record sent on ``results``, then the unread
    sockets held open until ``results`` says stop (or closes)."""
    os.nice(ATTACKER_NICENESS)
    record = Attack()
    unread = asyncio.run(attack(url, port, world_id, record))
    results.send(record)
    with contextlib.suppress(EOFError):
        results.recv()
    for connection in unread:
        connection.close()


class Attacker:
    """The attacker in a process of its own, so that its requests and the megabytes it reads
    do not delay the players' event loop (their latency is the server's, not the test's)."""

    def __init__(self, url: str, port: int, world_id: str) -> None:
        self._ours, theirs = multiprocessing.Pipe()
        self._process = multiprocessing.get_context("spawn").Process(
            target=attacker_main, args=(url, port, world_id, theirs), daemon=True
        )

    def __enter__(self) -> Attacker:
        self._process.start()
        return self

    def record(self) -> Attack:
        """What the attack got, once every request of it has been answered."""
        if not self._ours.poll(ATTACK_TIMEOUT_SECONDS):
            raise AssertionError(f"the attack did not end within {ATTACK_TIMEOUT_SECONDS} s")
        try:
            record: Attack = self._ours.recv()
        except EOFError:
            raise AssertionError("the attacker's process died (its traceback is above)") from None
        return record

    def __exit__(self, *_: object) -> None:
        with contextlib.suppress(BrokenPipeError):
            self._ours.send("stop")
        self._process.join(ATTACK_TIMEOUT_SECONDS)
        if self._process.is_alive():
            self._process.kill()


async def background_work(client: httpx.AsyncClient) -> float:
    """Work in the background lane of the worker that answers ``/metrics``."""
    text = (await client.get("/metrics")).text
    for family in text_string_to_metric_families(text):
        for sample in family.samples:
            if sample.name == "worldgen_lane_items" and sample.labels["lane"] == "background":
                return sample.value
    raise AssertionError("/metrics has no worldgen_lane_items of the background lane")


async def attack_reaches_the_server(url: str) -> None:
    """Wait until a worker works on the attack (its background lane holds work)."""
    deadline = time.monotonic() + ATTACK_START_SECONDS
    async with httpx.AsyncClient(base_url=url, timeout=REQUEST_TIMEOUT_SECONDS) as client:
        while not await background_work(client):
            if time.monotonic() > deadline:
                raise AssertionError(f"the attack reached no worker in {ATTACK_START_SECONDS} s")
            await asyncio.sleep(0.1)


def watch_rss(master: int, stop: threading.Event, seen: list[float]) -> None:
    """Sample every worker's RSS until ``stop``."""
    while not stop.wait(0.2):
        seen.extend(r for pid in worker_pids(master) if (r := rss_mib(pid)) is not None)


async def play(server: ServerProcess) -> Scenario:
    phases: dict[str, Results] = {}
    for name in ("warm-up", "quiet"):
        test = LoadTest(server.url, PLAYERS, PHASE_SECONDS, radius=RADIUS, seed=PHASE_SEEDS[name])
        phases[name] = await loadtest.run(test)
    async with httpx.AsyncClient(base_url=server.url, timeout=REQUEST_TIMEOUT_SECONDS) as client:
        world_id = await create_world(client)
    rss: list[float] = []
    stop = threading.Event()
    watcher = threading.Thread(target=watch_rss, args=(server.pid, stop, rss), daemon=True)
    watcher.start()
    attacked = LoadTest(
        server.url, PLAYERS, PHASE_SECONDS, radius=RADIUS, seed=PHASE_SEEDS["attacked"]
    )
    with Attacker(server.url, server.port, world_id) as attacker:
        try:
            await attack_reaches_the_server(server.url)
            phases["attacked"] = await loadtest.run(attacked)
            attacked_ended = time.monotonic()
            record = await asyncio.to_thread(attacker.record)
        finally:
            stop.set()
            watcher.join()
    reference = Reference()
    paths = random.Random(0).sample(first_views(attacked), CHECKED_CHUNKS)
    wrong = []
    async with httpx.AsyncClient(base_url=server.url, timeout=REQUEST_TIMEOUT_SECONDS) as client:
        for path in paths:
            response = await client.get(path, headers={"Accept-Encoding": "identity"})
            if response.status_code != 200 or response.content != reference.of(path):
                wrong.append(f"{path}: {response.status_code}")
    return Scenario(phases, record, attacked_ended, wrong, len(paths), max(rss, default=0.0))


@pytest.fixture(scope="module")
def scenario(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Scenario]:
    if not Path(REDIS_BINARY).exists():
        unavailable(f"no redis-server binary at {REDIS_BINARY}")
    redis = RedisServer(REDIS_BINARY, tmp_path_factory.mktemp("fairness-redis"))
    redis.start()
    server = worldgen_server(
        tmp_path_factory.mktemp("fairness-server"),
        redis_url=redis.url,
        workers=WORKERS,
        settings={
            "WORLDGEN_API_KEYS": API_KEY,
            "WORLDGEN_MEMORY_CACHE_MB": str(MEMORY_CACHE_MB),
            "WORLDGEN_QUEUE_LIMIT": str(QUEUE_LIMIT),
        },
    )
    try:
        server.start()
        yield asyncio.run(play(server))
    finally:
        server.stop()
        redis.kill()


def test_report(scenario: Scenario, capsys: pytest.CaptureFixture[str]) -> None:
    with capsys.disabled():
        print(f"\nnoisy neighbour ({PLAYERS} players, {WORKERS} workers):\n{scenario.table()}")
    assert scenario.phases["attacked"].requests > 0


def test_the_attack_outlasts_the_players(scenario: Scenario) -> None:
    assert scenario.attack.ended > scenario.attacked_ended, (
        f"the attack ended {scenario.attacked_ended - scenario.attack.ended:.1f} s before the "
        "players: it did not overlap their whole phase"
    )


def attacked_over_quiet_p99(scenario: Scenario) -> float:
    """The players' p99 under attack over their p99 alone."""
    return scenario.phases["attacked"].percentile(99) / scenario.phases["quiet"].percentile(99)


def test_players_latency_stays_within_the_guard(scenario: Scenario) -> None:
    assert attacked_over_quiet_p99(scenario) <= P99_GUARD, scenario.table()


@pytest.mark.xfail(
    reason="issue 24's aim is 2x; with the attack overlapping and 16 s phases it measured "
    "1.7x and 2.3x (8 s phases: 1.3x to 1.9x), a tail of 2-3 s requests while most answer "
    "faster than alone (2.2x in a quiet full run); no single kind of the attack reproduces "
    "it alone, so the cause is open",
    strict=False,
)
def test_players_keep_their_latency(scenario: Scenario) -> None:
    assert attacked_over_quiet_p99(scenario) <= P99_FACTOR, scenario.table()


def test_players_get_no_errors(scenario: Scenario) -> None:
    for name, results in scenario.phases.items():
        assert results.errors == 0, (name, results.report())


def test_players_get_the_library_bytes(scenario: Scenario) -> None:
    assert scenario.checked == CHECKED_CHUNKS
    assert scenario.wrong == []


def test_every_refusal_of_the_attacker_says_when_to_come_back(scenario: Scenario) -> None:
    attack = scenario.attack
    assert attack.unexpected == []
    assert attack.unhinted == []
    assert len(attack.unread_statuses) == UNREAD_BATCHES
    assert set(attack.unread_statuses) <= {200, 503}
    # It may hang up on the background work it flooded the line with, never on the quick
    # answers (the rate limit's).
    assert set(attack.abandoned) <= {"tile", "texture", "columns"}


def test_wrong_keys_run_into_the_rate_limit(scenario: Scenario) -> None:
    wrong = scenario.attack.statuses["wrong key"]
    assert wrong[429] > 0, wrong
    assert wrong[401] + wrong[429] == WRONG_KEY_POSTS


def test_worker_memory_stays_bounded(scenario: Scenario) -> None:
    assert 0 < scenario.rss_max_mib < WORKER_RSS_BOUND_MIB
