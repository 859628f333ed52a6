"""A load test that behaves like players: ``worldgen loadtest URL --players P --duration S``.

Each simulated player walks through the world (a random walk with momentum: its heading
turns a little every step, from a seeded RNG, so a run is repeatable) and, like a game
client, asks for the chunks around it whenever it enters a new chunk column:

- every chunk within ``radius`` columns (a small band of rows around the surface) as GLB, to
  draw it;
- the chunks of its own and the adjacent columns also as voxels, for collision;
- a chunk it has fetched before (re-entering its view) with ``If-None-Match``: the server
  should answer 304 without a body.

Only the server at the given URL is contacted. The players' URLs come from the world's
descriptor (``/v1/info``'s descriptor template filled in, asked once: an unknown preset ends
the run before it starts, with the server's problem), filled in as its templates say. The run
stops at its duration: requests still in flight then are cancelled and counted as unfinished.
The report gives requests per second, latency percentiles, errors by status with the first
problem document of each status, and the share of each ``X-Cache`` answer.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import math
import random
import resource
import ssl
import time
from collections import Counter
from typing import TYPE_CHECKING

import numpy as np
import uritemplate
from uritemplate.variable import VariableValueDict

from worldgen.errors import InvalidArgumentValue, UnknownPreset, WorldgenError

if TYPE_CHECKING:
    import httpx

MAX_PLAYERS = 1000
"""More players than this is a job for Locust (``loadtest/locustfile.py``) on several hosts."""
MAX_DURATION_SECONDS = 3600
MAX_RADIUS = 8
"""View radius in chunk columns: 8 is 289 columns, a far view distance for one player."""
STEP_SECONDS = 0.25
"""Time between two steps of a player."""
WALK_SPEED_CHUNKS = 0.35
"""Chunk columns a player covers per second: a brisk run at 32 blocks a chunk (~11 m/s)."""
TURN_SIGMA_RADIANS = 0.35
"""Standard deviation of the heading change per step: momentum with some wandering."""
SURFACE_ROWS = (-1, 0, 1)
"""Chunk rows requested per column: the default presets' surface lies in y in [-32, 64)."""
COLLISION_RADIUS = 1
"""Columns (Chebyshev distance) a client needs voxels of, for physics."""
REQUESTS_IN_FLIGHT_PER_PLAYER = 4
"""Concurrent requests of one client, as a game's chunk loader limits them (browsers use 6)."""
REQUEST_TIMEOUT_SECONDS = 30.0
"""Generous: a cold server compiles nothing (warm-up) but may queue many generations."""
SPARE_FILE_DESCRIPTORS = 64
"""Open files the run needs besides its players' connections (the interpreter, its modules)."""


@dataclasses.dataclass
class Results:
    """What the players saw. ``latencies_ms``: one entry per completed request."""

    latencies_ms: list[float] = dataclasses.field(default_factory=list)
    statuses: Counter[int] = dataclasses.field(default_factory=Counter)
    cache: Counter[str] = dataclasses.field(default_factory=Counter)
    failures: Counter[str] = dataclasses.field(default_factory=Counter)
    unhinted_503s: int = 0
    """503 answers without ``Retry-After``: a client cannot tell when to come back."""
    problems: dict[int, str] = dataclasses.field(default_factory=dict)
    """The first problem document's detail of each status of 400 or more."""
    unfinished: int = 0
    """Requests still in flight at the end of the run (cancelled, not counted as answers)."""
    elapsed_seconds: float = 0.0

    @property
    def requests(self) -> int:
        """Requests answered, whatever the status."""
        return sum(self.statuses.values())

    @property
    def errors(self) -> int:
        """Answers with a status of 400 or more, plus requests that got no answer."""
        return sum(n for status, n in self.statuses.items() if status >= 400) + sum(
            self.failures.values()
        )

    def percentile(self, q: float) -> float:
        """Latency percentile ``q`` (0..100) in ms; NaN without requests."""
        if not self.latencies_ms:
            return math.nan
        return float(np.percentile(np.asarray(self.latencies_ms), q))

    def report(self) -> str:
        """A few lines for people."""
        rate = self.requests / self.elapsed_seconds if self.elapsed_seconds > 0 else 0.0
        answered = sum(self.cache.values())
        shares = ", ".join(
            f"{tier} {count / answered:.1%}" for tier, count in sorted(self.cache.items())
        )
        lines = [
            f"requests: {self.requests} in {self.elapsed_seconds:.1f} s ({rate:.1f}/s)",
            f"latency ms: p50 {self.percentile(50):.1f}, p95 {self.percentile(95):.1f}, "
            f"p99 {self.percentile(99):.1f}",
            "statuses: " + ", ".join(f"{s}: {n}" for s, n in sorted(self.statuses.items())),
            f"X-Cache of 200s: {shares or 'none'}",
            f"errors: {self.errors}"
            + (
                " (" + ", ".join(f"{name}: {n}" for name, n in self.failures.items()) + ")"
                if self.failures
                else ""
            ),
        ]
        if self.unhinted_503s:
            lines.append(f"503s without Retry-After: {self.unhinted_503s}")
        for status, detail in sorted(self.problems.items()):
            lines.append(f"first {status}: {detail}")
        if self.unfinished:
            lines.append(f"unfinished at the end of the run: {self.unfinished}")
        return "\n".join(lines)


@dataclasses.dataclass(frozen=True)
class LoadTest:
    """One run: the server, how many players for how long, and what world they walk."""

    url: str
    players: int
    duration_seconds: float
    radius: int = 2
    seed: int = 0
    preset: str = "default"
    rng_seed: int = 0

    def check(self) -> None:
        """Raise ``InvalidArgumentValue`` naming the bound a field breaks."""
        if not self.url.startswith(("http://", "https://")):
            raise InvalidArgumentValue(f"url {self.url!r} must be http(s)://", parameter="url")
        if not 1 <= self.players <= MAX_PLAYERS:
            raise InvalidArgumentValue(
                f"players={self.players} must be in [1, {MAX_PLAYERS}]", parameter="players"
            )
        if not 0 < self.duration_seconds <= MAX_DURATION_SECONDS:
            raise InvalidArgumentValue(
                f"duration={self.duration_seconds} must be in (0, {MAX_DURATION_SECONDS}] s",
                parameter="duration",
            )
        if not 0 <= self.radius <= MAX_RADIUS:
            raise InvalidArgumentValue(
                f"radius={self.radius} must be in [0, {MAX_RADIUS}]", parameter="radius"
            )


class Player:
    """One simulated client: a position (chunk units), a heading, and the ETags it holds."""

    def __init__(self, test: LoadTest, index: int, chunk_template: str) -> None:
        self.test = test
        self.chunk_template = chunk_template
        self.rng = random.Random(test.rng_seed * MAX_PLAYERS + index)
        self.x = self.rng.uniform(-64.0, 64.0)
        self.z = self.rng.uniform(-64.0, 64.0)
        self.heading = self.rng.uniform(0.0, 2.0 * math.pi)
        self.etags: dict[str, str] = {}
        self.in_view: set[str] = set()
        self.slots = asyncio.Semaphore(REQUESTS_IN_FLIGHT_PER_PLAYER)

    def step(self) -> None:
        """Turn a little and walk one step."""
        self.heading += self.rng.gauss(0.0, TURN_SIGMA_RADIANS)
        distance = WALK_SPEED_CHUNKS * STEP_SECONDS
        self.x += distance * math.cos(self.heading)
        self.z += distance * math.sin(self.heading)

    def column(self) -> tuple[int, int]:
        """The chunk column the player stands in."""
        return math.floor(self.x), math.floor(self.z)

    def view(self) -> list[str]:
        """Paths of every chunk the client wants where it stands."""
        cx, cz = self.column()
        r = self.test.radius
        paths = []
        for dz in range(-r, r + 1):
            for dx in range(-r, r + 1):
                formats = ["glb"]
                if max(abs(dx), abs(dz)) <= COLLISION_RADIUS:
                    formats.append("voxels")
                for cy in SURFACE_ROWS:
                    for fmt in formats:
                        coords: VariableValueDict = {
                            "cx": cx + dx,
                            "cy": cy,
                            "cz": cz + dz,
                            "format": fmt,
                        }
                        paths.append(uritemplate.expand(self.chunk_template, coords))
        return paths


async def _request(client: httpx.AsyncClient, player: Player, path: str, results: Results) -> None:
    import httpx

    headers = {}
    if path in player.etags:
        headers["If-None-Match"] = player.etags[path]
    try:
        async with player.slots:
            started = time.perf_counter()
            try:
                response = await client.get(path, headers=headers)
            except httpx.HTTPError as error:
                results.failures[type(error).__name__] += 1
                return
            results.latencies_ms.append((time.perf_counter() - started) * 1000.0)
    except asyncio.CancelledError:  # the run's end: asked (or waiting for a slot), no answer
        results.unfinished += 1
        raise
    results.statuses[response.status_code] += 1
    if response.status_code >= 400 and response.status_code not in results.problems:
        results.problems[response.status_code] = _detail(response)
    if response.status_code == 503 and "Retry-After" not in response.headers:
        results.unhinted_503s += 1
    if response.status_code == 200:
        results.cache[response.headers.get("X-Cache", "none")] += 1
        if "ETag" in response.headers:
            player.etags[path] = response.headers["ETag"]


def _detail(response: httpx.Response) -> str:
    try:
        problem = response.json()
    except ValueError:
        return response.text[:200]
    if isinstance(problem, dict):
        return str(problem.get("detail", problem))[:200]
    return str(problem)[:200]


async def _play(client: httpx.AsyncClient, player: Player, results: Results) -> None:
    column = None
    while True:
        if player.column() != column:
            column = player.column()
            view = player.view()
            entering = [path for path in view if path not in player.in_view]
            player.in_view = set(view)
            requests = [
                asyncio.ensure_future(_request(client, player, p, results)) for p in entering
            ]
            # At the run's end the gather cancels what is still in flight; each request
            # counts itself unfinished (once the gather raises, every one of them is done).
            await asyncio.gather(*requests)
        await asyncio.sleep(STEP_SECONDS)
        player.step()


class Unreachable(WorldgenError):
    """The load test's server did not answer its entry points (refused, timed out, reset)."""


async def chunk_template(client: httpx.AsyncClient, test: LoadTest) -> str:
    """The chunk template of the test's world: ``/v1/info``'s descriptor template filled with
    the test's seed and preset, and the descriptor's chunk template; ``UnknownPreset`` with the
    server's problem when the server has no such world, ``Unreachable`` when it cannot be
    asked."""
    import httpx

    try:
        return await _chunk_template(client, test)
    except httpx.TransportError as error:
        raise Unreachable(f"{test.url}: {type(error).__name__}: {error}") from error


async def _chunk_template(client: httpx.AsyncClient, test: LoadTest) -> str:
    info = await client.get("/v1/info")
    descriptor = info.json().get("templates", {}).get("descriptor") if info.is_success else None
    if descriptor is None:
        raise InvalidArgumentValue(
            f"{test.url}: /v1/info ({info.status_code}) lists no world descriptor template: "
            "not a worldgen server, or one from before the versioned URLs",
            parameter="url",
        )
    response = await client.get(
        uritemplate.expand(descriptor, {"seed": str(test.seed), "preset": test.preset})
    )
    if response.status_code != 200:
        raise UnknownPreset(
            f"the server has no world {test.preset!r} of seed {test.seed}: "
            f"{response.status_code} {_detail(response)}",
            parameter="preset",
        )
    template: str = response.json()["templates"]["chunk"]
    return template


def _allow_open_files(needed: int) -> None:
    """Raise this process's soft limit on open files to ``needed`` if it is lower (up to the
    hard limit); ``InvalidArgumentValue`` naming ``players`` if the hard limit is lower."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if soft == resource.RLIM_INFINITY or soft >= needed:
        return
    if hard != resource.RLIM_INFINITY and hard < needed:
        raise InvalidArgumentValue(
            f"the players need {needed} open files (a connection per request in flight), "
            f"more than this process's hard limit of {hard} (ulimit -Hn): run fewer players "
            "per load-test process",
            parameter="players",
        )
    resource.setrlimit(resource.RLIMIT_NOFILE, (needed, hard))


async def run(test: LoadTest) -> Results:
    """Run ``test`` for its duration; requests in flight at its end are cancelled.

    Each player has a client of its own with a connection per request it keeps in flight,
    as a game client has. One client shared by every player made the measurement measure
    itself: httpx's pool scans all its connections for every request, and with 16 players
    the load test's own process spent about 85 % of a core on that scan, so the latency it
    reported grew with any other work on the machine.
    """
    import httpx  # only the load test needs an HTTP client

    test.check()
    _allow_open_files(test.players * REQUESTS_IN_FLIGHT_PER_PLAYER + SPARE_FILE_DESCRIPTORS)
    results = Results()
    limits = httpx.Limits(
        max_connections=REQUESTS_IN_FLIGHT_PER_PLAYER,
        max_keepalive_connections=REQUESTS_IN_FLIGHT_PER_PLAYER,
    )
    tls = ssl.create_default_context()  # one for all: making one takes ~20 ms
    async with contextlib.AsyncExitStack() as stack:
        clients = [
            await stack.enter_async_context(
                httpx.AsyncClient(
                    base_url=test.url, timeout=REQUEST_TIMEOUT_SECONDS, limits=limits, verify=tls
                )
            )
            for _ in range(test.players)
        ]
        template = await chunk_template(clients[0], test)
        players = [(c, Player(test, i, template)) for i, c in enumerate(clients)]
        started = time.monotonic()
        playing = [asyncio.ensure_future(_play(c, p, results)) for c, p in players]
        await asyncio.wait(playing, timeout=test.duration_seconds)
        for task in playing:
            task.cancel()
        await asyncio.gather(*playing, return_exceptions=True)
        results.elapsed_seconds = time.monotonic() - started
    return results
