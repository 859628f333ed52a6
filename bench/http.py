"""Requests/s and latency of the HTTP service on loopback, next to the ceiling of its stack.

Run from the repository root: ``.venv/bin/python -m bench.http`` (``python bench/http.py`` works
too, as long as nothing this script imports at the top imports the standard library's ``http``:
run as a path, this file's directory comes first on ``sys.path`` and the file shadows it).

One run measures, with the same load generator, the same uvicorn settings and the same bytes:

- **hits**: 64 GLB chunks near the surface (seed 42, cx and cz in 0..7, cy 0), fetched once so
  they sit in the memory tier, then requested round-robin;
- **304**: the same URLs sent with their ETag as ``If-None-Match``;
- **cold**: chunks never requested before (a walk over a large square at cy 0 and -1), so
  every request generates, meshes and encodes one chunk;
- **bare**: a bare Starlette endpoint under the same uvicorn command line that returns the
  same bytes and headers from a dict (and answers the same 304s): the ceiling of this stack;
- **in-process**: the ``ChunkService`` facade itself, in this process (one per server worker),
  over ``TieredStore(memory=MemoryStore())``, with the server's generation threads, the same
  number of requests in flight, and the same cold chunks: the ceiling of cold generation. A
  second row adds the disk tier the server also writes to.

Every request says ``Accept-Encoding: identity``: both sides store and send the same GLB bytes.
The load generator is ``wrk`` when it is on ``PATH`` (``--load-generator`` overrides), else the
asyncio client below. Each figure is the median of ``REPEATS`` runs of ``DURATION_S`` seconds,
each after its own ``WARMUP_S`` second warm-up run. The "server CPU" column is the CPU time the
server's process tree (or the in-process facade) spent per request in the measured window: it
does not depend on whether the load generator kept up.

Targets (issue 6): hits at least 70 % of the bare endpoint's requests/s, 304s at least 80 %,
cold generation at least 85 % of the in-process facade's chunks/s on the same cores.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import itertools
import json
import multiprocessing
import os
import pickle
import platform
import resource
import shutil
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Coroutine, Iterator, Sequence
from importlib import metadata, util
from multiprocessing.synchronize import Barrier
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import worldgen
from worldgen.service import ChunkRequest, ChunkService
from worldgen.store import TierOptions, build_store

if TYPE_CHECKING:
    from starlette.applications import Starlette

T = TypeVar("T")

HOST = "127.0.0.1"
REPO = Path(__file__).resolve().parent.parent
SCRATCH = Path("/tmp/http_bench")
SEED = 42
HIT_CHUNKS = tuple((cx, 0, cz) for cz in range(8) for cx in range(8))
CHUNK_PATH = "/v1/worlds/{seed}/chunks/{cx}/{cy}/{cz}.glb"
COLD_ORIGIN = 1000
"""cx and cz of the first cold chunk: far from the hit chunks, and well inside the world."""
COLD_ROW = 256
"""Chunk columns per row of the cold walk (the walk covers rows of a square, cy 0 then -1)."""
COLD_SLICE = 1 << 15
"""Walk indices reserved per repetition; its first half feeds the warm-up run, the second the
measured run. ~1,000 chunks/s for 5 s uses a third of a half."""
CONNECTIONS = 32
DURATION_S = 5
WARMUP_S = 1
REPEATS = 3
TARGETS = {"hits": 0.70, "304": 0.80, "cold": 0.85}
MEMORY_CACHE_BYTES = 256 << 20
DISK_CACHE_BYTES = 2048 << 20
"""The server's default tiers (``app.settings``), mirrored by the in-process memory+disk row."""
READY_TIMEOUT_S = 180.0
"""Start-up plus warm-up (compilation when numba's cache is cold takes about a minute)."""
STOP_TIMEOUT_S = 30.0
BODIES_ENV = "WORLDGEN_BENCH_BODIES"
"""Environment variable naming the pickle of ``{path: (body, headers)}`` the bare app serves."""
REVALIDATION_HEADERS = ("etag", "cache-control", "vary")
"""What our 304 carries (``app.routes.chunks``); the bare 304 sends the same."""
WRK_THREADS = 1
"""One load-generator thread: one core for it, the other for the server (a 2-core machine)."""
WRK_TIMEOUT = "10s"


# --- what to request ----------------------------------------------------------------------


def chunk_path(cx: int, cy: int, cz: int) -> str:
    """The URL path of one GLB chunk of world ``SEED``."""
    return CHUNK_PATH.format(seed=SEED, cx=cx, cy=cy, cz=cz)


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
    """The cold walk from index ``start``: every request a chunk never requested before."""

    start: int


Plan = Cycle | ColdWalk


@dataclasses.dataclass(frozen=True)
class Expect:
    """The answer every request of a scenario must get: a status, and an X-Cache when set."""

    status: int
    cache: str | None = None


HIT = Expect(200, "memory")
NOT_MODIFIED = Expect(304)
MISS = Expect(200, "miss")


def walk_slices(repetition: int) -> tuple[ColdWalk, ColdWalk]:
    """The warm-up and measured cold walks of one repetition (disjoint from all others)."""
    start = repetition * COLD_SLICE
    return ColdWalk(start), ColdWalk(start + COLD_SLICE // 2)


# --- measurements ---------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Load:
    """One measured run.

    requests_per_s : completed requests (or chunks) per second in the window.
    p50_ms, p99_ms : latency percentiles, ms.
    bad : responses with an unexpected status (e.g. 503 overload) or X-Cache, or errors.
    client_cpu : CPU seconds of the load generator per second of the window.
    server_cpu_us : CPU microseconds of the server's process tree per request.
    """

    requests_per_s: float
    p50_ms: float
    p99_ms: float
    bad: int
    client_cpu: float
    server_cpu_us: float


def percentile(sorted_values: Sequence[float], q: float) -> float:
    """The ``q`` quantile (0..1) of ascending ``sorted_values`` (nearest rank)."""
    if not sorted_values:
        return float("nan")
    rank = min(len(sorted_values) - 1, max(0, round(q * len(sorted_values)) - 1))
    return sorted_values[rank]


def median_load(runs: Sequence[Load]) -> Load:
    """Each field's median over ``runs`` (``bad`` is summed: any is worth seeing)."""
    return Load(
        requests_per_s=statistics.median(r.requests_per_s for r in runs),
        p50_ms=statistics.median(r.p50_ms for r in runs),
        p99_ms=statistics.median(r.p99_ms for r in runs),
        bad=sum(r.bad for r in runs),
        client_cpu=statistics.median(r.client_cpu for r in runs),
        server_cpu_us=statistics.median(r.server_cpu_us for r in runs),
    )


CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def tree_cpu_seconds(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` and its live descendants (Linux /proc)."""
    total = 0.0
    pending = [pid]
    while pending:
        current = pending.pop()
        try:
            stat = Path(f"/proc/{current}/stat").read_text()
            # Fields after the parenthesised command name; utime and stime are the 12th, 13th.
            fields = stat.rsplit(")", 1)[1].split()
            total += (int(fields[11]) + int(fields[12])) / CLOCK_TICKS
            for task in Path(f"/proc/{current}/task").iterdir():
                pending.extend(int(child) for child in (task / "children").read_text().split())
        except (FileNotFoundError, ProcessLookupError):
            continue  # exited meanwhile
    return total


def run_async(coroutine: Coroutine[Any, Any, T]) -> T:
    """Run ``coroutine`` on uvloop when installed (as uvicorn does), else asyncio's loop."""
    if util.find_spec("uvloop") is not None:
        import uvloop

        with asyncio.Runner(loop_factory=uvloop.new_event_loop) as runner:
            return runner.run(coroutine)
    return asyncio.run(coroutine)


# --- the asyncio load generator -------------------------------------------------------------


def request_bytes(port: int, path: str, etag: str | None = None) -> bytes:
    """One keep-alive HTTP/1.1 GET, identity encoding, with ``If-None-Match`` when ``etag``."""
    lines = [
        f"GET {path} HTTP/1.1",
        f"Host: {HOST}:{port}",
        "Accept-Encoding: identity",
        "User-Agent: worldgen-bench",
    ]
    if etag is not None:
        lines.append(f"If-None-Match: {etag}")
    return ("\r\n".join(lines) + "\r\n\r\n").encode("ascii")


def parse_head(head: bytes) -> tuple[int, dict[str, str]]:
    """Status and lower-cased headers of a response head (status line to the blank line)."""
    status_line, *header_lines = head.decode("latin-1").split("\r\n")
    headers = {}
    for line in header_lines:
        if line:
            name, _, value = line.partition(":")
            headers[name.strip().lower()] = value.strip()
    return int(status_line.split(" ", 2)[1]), headers


async def read_response(reader: asyncio.StreamReader) -> tuple[int, dict[str, str], bytes]:
    """One response from a keep-alive connection: the head, then exactly Content-Length bytes.

    Both servers send a Content-Length on every response they give here (no chunked bodies);
    a 304 has none and no body.
    """
    status, headers = parse_head(await reader.readuntil(b"\r\n\r\n"))
    length = int(headers.get("content-length", "0"))
    body = await reader.readexactly(length) if length else b""
    return status, headers, body


async def get_once(
    port: int, path: str, etag: str | None = None
) -> tuple[int, dict[str, str], bytes]:
    """One GET on a fresh connection (set-up and checks, not load)."""
    reader, writer = await asyncio.open_connection(HOST, port)
    try:
        writer.write(request_bytes(port, path, etag))
        return await read_response(reader)
    finally:
        writer.close()
        await writer.wait_closed()


def plan_requests(plan: Plan, port: int) -> Iterator[bytes]:
    """The endless request stream of ``plan``."""
    if isinstance(plan, Cycle):
        etags: Sequence[str | None] = plan.etags or [None] * len(plan.paths)
        return itertools.cycle(
            [request_bytes(port, p, e) for p, e in zip(plan.paths, etags, strict=True)]
        )
    return (
        request_bytes(port, chunk_path(*cold_chunk(index))) for index in itertools.count(plan.start)
    )


async def python_load(
    port: int, plan: Plan, duration: float, connections: int, expected: Expect
) -> tuple[int, list[float], int]:
    """Completed requests, their latencies (s) and bad answers over ``duration`` seconds.

    ``connections`` keep-alive connections each send one GET, read the whole response, and
    send the next (no pipelining), all drawing from one request stream, until the deadline.
    A request counts when its response ended before the deadline; the ones still in flight
    then are dropped (at most one per connection, alike for every server).
    """
    requests = plan_requests(plan, port)
    latencies: list[float] = []
    bad = 0
    deadline = time.perf_counter() + duration

    async def connection() -> None:
        nonlocal bad
        reader, writer = await asyncio.open_connection(HOST, port)
        try:
            while (started := time.perf_counter()) < deadline:
                writer.write(next(requests))
                status, headers, _ = await read_response(reader)
                ended = time.perf_counter()
                if ended <= deadline:
                    latencies.append(ended - started)
                    cache = headers.get("x-cache") if expected.cache else None
                    bad += status != expected.status or cache != expected.cache
        finally:
            writer.close()
            with contextlib.suppress(ConnectionError):
                await writer.wait_closed()

    await asyncio.gather(*(connection() for _ in range(connections)))
    return len(latencies), latencies, bad


def measure_python(
    port: int, plan: Plan, duration: float, connections: int, expected: Expect
) -> tuple[int, float, float, int]:
    """Requests, p50 (ms), p99 (ms) and bad answers of one asyncio load-generator run."""
    count, latencies, bad = run_async(python_load(port, plan, duration, connections, expected))
    latencies.sort()
    return count, percentile(latencies, 0.50) * 1e3, percentile(latencies, 0.99) * 1e3, bad


# --- wrk ------------------------------------------------------------------------------------

WRK_COMMON = """
wrk.headers["Accept-Encoding"] = "identity"
wrk.headers["User-Agent"] = "worldgen-bench"
local threads = {}
function setup(thread)
  thread:set("id", #threads)
  table.insert(threads, thread)
end
bad = 0
function response(status, headers, body)
  if status ~= %(status)d or (%(cache)s and headers["x-cache"] ~= %(cache)s) then
    bad = bad + 1
  end
end
function done(summary, latency, requests)
  local e = summary.errors
  local unexpected = e.connect + e.read + e.write + e.timeout
  for _, thread in ipairs(threads) do unexpected = unexpected + thread:get("bad") end
  io.write(string.format(
    '{"requests": %%d, "duration_us": %%d, "p50_us": %%.1f, "p99_us": %%.1f, "bad": %%d}\\n',
    summary.requests, summary.duration, latency:percentile(50), latency:percentile(99),
    unexpected))
end
"""
"""Headers, one id per wrk thread, a check of every response against the scenario's
:class:`Expect` (``response`` makes wrk parse each response's headers: on both servers alike),
and a JSON line at the end."""

WRK_CYCLE = """
local paths = {%(paths)s}
local etags = {%(etags)s}
local prepared = {}
local counter = 0
function init(args)
  for i, path in ipairs(paths) do
    local headers = {}
    if etags[i] then headers["If-None-Match"] = etags[i] end
    prepared[i] = wrk.format("GET", path, headers)
  end
  counter = id * 7  -- threads start at different paths
end
function request()
  counter = counter + 1
  return prepared[counter %% #prepared + 1]
end
"""

WRK_WALK = """
local counter = 0
function request()
  local index = %(start)d + counter * %(threads)d + id
  counter = counter + 1
  local column = math.floor(index / 2)
  local cy = -(index %% 2)
  local cx = %(origin)d + column %% %(row)d
  local cz = %(origin)d + math.floor(column / %(row)d)
  return wrk.format("GET", string.format("%(template)s", cx, cy, cz))
end
"""


def lua_string(text: str) -> str:
    """``text`` as a Lua string literal (JSON's escapes are valid Lua for these ASCII strings)."""
    return json.dumps(text)


def wrk_script(plan: Plan, expected: Expect) -> str:
    """The Lua script that makes wrk request ``plan`` (same order as the asyncio client)."""
    cache = lua_string(expected.cache) if expected.cache else "nil"
    common = WRK_COMMON % {"status": expected.status, "cache": cache}
    if isinstance(plan, Cycle):
        etags = plan.etags or []
        body = WRK_CYCLE % {
            "paths": ", ".join(lua_string(p) for p in plan.paths),
            "etags": ", ".join(lua_string(e) for e in etags),
        }
    else:
        template = CHUNK_PATH.format(seed=SEED, cx="%d", cy="%d", cz="%d")
        body = WRK_WALK % {
            "start": plan.start,
            "threads": WRK_THREADS,
            "origin": COLD_ORIGIN,
            "row": COLD_ROW,
            "template": template,
        }
    return common + body


def measure_wrk(
    wrk: str, port: int, plan: Plan, duration: float, connections: int, expected: Expect
) -> tuple[int, float, float, int]:
    """Requests, p50 (ms), p99 (ms) and bad answers of one wrk run."""
    script = SCRATCH / "plan.lua"
    script.write_text(wrk_script(plan, expected))
    command = [
        wrk,
        f"-t{WRK_THREADS}",
        f"-c{connections}",
        f"-d{round(duration)}s",
        f"--timeout={WRK_TIMEOUT}",
        f"-s{script}",
        f"http://{HOST}:{port}/",
    ]
    output = subprocess.run(command, check=True, capture_output=True, text=True).stdout
    report = json.loads(output.strip().splitlines()[-1])
    return report["requests"], report["p50_us"] / 1e3, report["p99_us"] / 1e3, report["bad"]


# --- servers --------------------------------------------------------------------------------


def free_port() -> int:
    """A TCP port free on loopback right now."""
    with socket.socket() as sock:
        sock.bind((HOST, 0))
        port: int = sock.getsockname()[1]
        return port


def uvicorn_command(app: str, port: int, workers: int) -> list[str]:
    """The one uvicorn command line both servers run under (loop and http: uvicorn's auto)."""
    return [
        sys.executable,
        "-m",
        "uvicorn",
        app,
        "--factory",
        "--host",
        HOST,
        "--port",
        str(port),
        "--workers",
        str(workers),
        "--log-level",
        "warning",
        "--no-access-log",
    ]


def clean_environment(**extra: str) -> dict[str, str]:
    """This process's environment without any ``WORLDGEN_*`` setting, plus ``extra``."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("WORLDGEN_")}
    return {**env, **extra}


def stop(process: subprocess.Popen[bytes]) -> None:
    """SIGTERM the server's process group (its own session), SIGKILL it if it lingers."""
    if process.poll() is not None:
        return
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGTERM)
    try:
        process.wait(timeout=STOP_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGKILL)
        process.wait()


@contextlib.contextmanager
def serve(
    app: str, workers: int, env: dict[str, str], cwd: Path = REPO
) -> Iterator[tuple[int, int]]:
    """Run ``app`` (a factory) under uvicorn in ``cwd`` until ``/readyz`` says 200.

    Yields the port and the server's process id. ``python -m`` puts ``cwd`` first on the
    server's ``sys.path``, so ``cwd`` decides which ``app`` package is served.
    """
    port = free_port()
    process = subprocess.Popen(
        uvicorn_command(app, port, workers), cwd=cwd, env=env, start_new_session=True
    )
    try:
        deadline = time.monotonic() + READY_TIMEOUT_S
        while True:
            if process.poll() is not None:
                raise RuntimeError(f"{app} exited with status {process.returncode}")
            with contextlib.suppress(OSError, asyncio.IncompleteReadError):
                if run_async(get_once(port, "/readyz"))[0] == 200:
                    break
            if time.monotonic() > deadline:
                raise RuntimeError(f"{app} was not ready in {READY_TIMEOUT_S:.0f} s")
            time.sleep(0.2)
        yield port, process.pid
    finally:
        stop(process)


def create_bare_app() -> Starlette:
    """The ceiling: one Starlette route on the chunk path, answering from a dict.

    The dict is the pickle named by ``WORLDGEN_BENCH_BODIES``: ``{path: (body, headers)}`` with
    our server's headers for each chunk. A matching ``If-None-Match`` gets the same 304 as ours.
    """
    # Imported here, in the server process only: Starlette imports the standard library's
    # ``http``, which this file shadows when it runs as ``python bench/http.py``.
    from starlette.applications import Starlette
    from starlette.requests import Request
    from starlette.responses import Response
    from starlette.routing import Route

    with open(os.environ[BODIES_ENV], "rb") as file:
        bodies: dict[str, tuple[bytes, dict[str, str]]] = pickle.load(file)

    async def chunk(request: Request) -> Response:
        body, headers = bodies[request.scope["path"]]
        if request.headers.get("if-none-match") == headers["etag"]:
            return Response(status_code=304, headers={k: headers[k] for k in REVALIDATION_HEADERS})
        return Response(body, headers=headers)

    async def ready(request: Request) -> Response:
        return Response(b"ok", media_type="text/plain")

    return Starlette(
        routes=[
            Route("/v1/worlds/{seed}/chunks/{cx}/{cy}/{cz}.{fmt}", chunk),
            Route("/readyz", ready),
        ]
    )


# --- runs -----------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Bench:
    """How to load a server: the generator (wrk's path, or None for asyncio) and its shape."""

    wrk: str | None
    connections: int
    duration: float
    warmup: float
    repeats: int

    def run(
        self, port: int, pid: int, plans: Callable[[int], tuple[Plan, Plan]], expected: Expect
    ) -> Load:
        """Median over repetitions of (warm-up run, measured run) of ``plans(repetition)``."""
        loads = []
        for repetition in range(self.repeats):
            warm, measured = plans(repetition)
            self._generate(port, warm, self.warmup, expected)
            server_before = tree_cpu_seconds(pid)
            client_before = _client_cpu()
            started = time.perf_counter()
            count, p50, p99, bad = self._generate(port, measured, self.duration, expected)
            elapsed = time.perf_counter() - started
            server_cpu = tree_cpu_seconds(pid) - server_before
            loads.append(
                Load(
                    requests_per_s=count / self.duration,
                    p50_ms=p50,
                    p99_ms=p99,
                    bad=bad,
                    client_cpu=(_client_cpu() - client_before) / elapsed,
                    server_cpu_us=server_cpu / max(count, 1) * 1e6,
                )
            )
        return median_load(loads)

    def _generate(
        self, port: int, plan: Plan, duration: float, expected: Expect
    ) -> tuple[int, float, float, int]:
        if self.wrk is not None:
            return measure_wrk(self.wrk, port, plan, duration, self.connections, expected)
        return measure_python(port, plan, duration, self.connections, expected)


def _client_cpu() -> float:
    """CPU seconds of this process and its waited-for children (wrk runs)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def prefetch(port: int, workers: int) -> dict[str, tuple[bytes, dict[str, str]]]:
    """Fetch every hit chunk until it is cached; its body and the headers of a memory hit.

    Each worker process has its own memory tier and the kernel picks the worker of each new
    connection, so with several workers the last fetch may come from the disk tier; that hit
    promotes the chunk into the answering worker's memory, and the warm-up run does the rest
    (the ``bad`` column counts any hit still not answered from memory).
    """
    cached = {"memory"} if workers == 1 else {"memory", "disk"}
    bodies = {}
    for chunk in HIT_CHUNKS:
        path = chunk_path(*chunk)
        for _ in range(2 * workers + 1):
            status, headers, body = run_async(get_once(port, path))
            if status != 200:
                raise RuntimeError(f"{path}: status {status}")
        if headers["x-cache"] not in cached or not body.startswith(b"glTF"):
            raise RuntimeError(f"{path}: not a cached GLB ({headers})")
        kept = ("content-type", "etag", "cache-control", "vary")
        bodies[path] = (body, {**{k: headers[k] for k in kept}, "x-cache": "memory"})
    return bodies


def server_rows(
    bench: Bench, workers: int, threads: int, workdir: Path, app_dir: Path
) -> tuple[dict[str, Load], dict[str, tuple[bytes, dict[str, str]]]]:
    """Hits, 304s and cold generation against the worldgen server (``app_dir``'s ``app``)."""
    env = clean_environment(
        WORLDGEN_CACHE_DIR=str(workdir / "cache"),
        WORLDGEN_GENERATION_THREADS=str(threads),
        WORLDGEN_WORKERS=str(workers),
    )
    rows = {}
    with serve("app.main:create_app", workers, env, app_dir) as (port, pid):
        bodies = prefetch(port, workers)
        paths = list(bodies)
        hits = Cycle(paths)
        revalidations = Cycle(paths, [bodies[p][1]["etag"] for p in paths])
        rows["hits"] = bench.run(port, pid, lambda _: (hits, hits), HIT)
        rows["304"] = bench.run(port, pid, lambda _: (revalidations, revalidations), NOT_MODIFIED)
        rows["cold"] = bench.run(port, pid, walk_slices, MISS)
    return rows, bodies


def bare_rows(
    bench: Bench, workers: int, bodies: dict[str, tuple[bytes, dict[str, str]]], workdir: Path
) -> dict[str, Load]:
    """Hits and 304s against the bare Starlette endpoint, same bytes, same uvicorn flags."""
    pickled = workdir / "bodies.pickle"
    pickled.write_bytes(pickle.dumps(bodies))
    paths = list(bodies)
    hits = Cycle(paths)
    revalidations = Cycle(paths, [bodies[p][1]["etag"] for p in paths])
    env = clean_environment(**{BODIES_ENV: str(pickled)})
    with serve("bench.http:create_bare_app", workers, env) as (port, pid):
        return {
            "hits": bench.run(port, pid, lambda _: (hits, hits), HIT),
            "304": bench.run(port, pid, lambda _: (revalidations, revalidations), NOT_MODIFIED),
        }


# --- the in-process facade ------------------------------------------------------------------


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
        # fork: the children need none of this process's state, and spawn would re-import
        # this file by path (see the module docstring).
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


# --- report ---------------------------------------------------------------------------------


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo``), or the platform's guess."""
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    return platform.processor() or "unknown"


def version(package: str) -> str:
    """The installed version of ``package``, or "not installed"."""
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "not installed"


def describe_machine(workers: int, threads: int, wrk: str | None, bench: Bench) -> None:
    """Print the machine, its load, versions and the run's settings."""
    loop = "uvloop" if util.find_spec("uvloop") else "asyncio"
    http = "httptools" if util.find_spec("httptools") else "h11"
    print(f"machine: {cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    print(f"load average (1, 5, 15 min): {', '.join(f'{v:.2f}' for v in os.getloadavg())}")
    packages = ("uvicorn", "starlette", "fastapi", "uvloop", "httptools", "numba", "numpy")
    print("versions: " + ", ".join(f"{p} {version(p)}" for p in packages))
    print(f"worldgen {worldgen.__version__}; uvicorn loop={loop}, http={http} (auto)")
    generator = "asyncio client (wrk not found)"
    if wrk is not None:
        banner = subprocess.run([wrk, "-v"], capture_output=True, text=True).stdout.split()
        generator = " ".join(banner[:2]) + f", {WRK_THREADS} thread"
    print(
        f"load generator: {generator}; {bench.connections} keep-alive connections, "
        f"{bench.warmup:g} s warm-up + {bench.duration:g} s, median of {bench.repeats}"
    )
    print(f"server: {workers} uvicorn worker(s), {threads} generation thread(s) each")


def print_table(ours: dict[str, Load], bare: dict[str, Load], facade: dict[str, Load]) -> None:
    """The markdown table: every row, with its reference and target where it has one."""
    print()
    print(
        "| scenario | req/s | p50 ms | p99 ms | server CPU us/req | load-gen CPU | bad "
        "| ratio | target | met |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---|")

    def row(name: str, load: Load, reference: Load | None = None, target: float = 0) -> None:
        ratio = verdict = goal = ""
        if reference is not None:
            value = load.requests_per_s / reference.requests_per_s
            ratio = f"{value:.2f}"
            goal = f">= {target:.2f}"
            verdict = "met" if value >= target else "MISSED"
        print(
            f"| {name} | {load.requests_per_s:,.0f} | {load.p50_ms:.2f} | {load.p99_ms:.2f} "
            f"| {load.server_cpu_us:,.0f} | {load.client_cpu:.2f} | {load.bad} "
            f"| {ratio} | {goal} | {verdict} |"
        )

    row("bare Starlette, 200 from a dict", bare["hits"])
    row("worldgen, cache hit (memory)", ours["hits"], bare["hits"], TARGETS["hits"])
    row("bare Starlette, 304", bare["304"])
    row("worldgen, 304 revalidation", ours["304"], bare["304"], TARGETS["304"])
    row("in-process facade, memory", facade["memory"])
    row("in-process facade, memory + disk", facade["disk"])
    row("worldgen, cold generation", ours["cold"], facade["memory"], TARGETS["cold"])
    cold_vs_same_tiers = ours["cold"].requests_per_s / facade["disk"].requests_per_s
    print()
    print(
        "ratio: requests/s over the bare row above it; cold: over the memory-only facade (the "
        f"target's reference). Cold over the facade with the server's tiers (memory + disk): "
        f"{cold_vs_same_tiers:.2f}."
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--workers", type=int, default=1, help="uvicorn worker processes")
    parser.add_argument(
        "--threads", type=int, default=os.cpu_count() or 1, help="generation threads per worker"
    )
    parser.add_argument("--connections", type=int, default=CONNECTIONS)
    parser.add_argument("--duration", type=int, default=DURATION_S, help="seconds per run")
    parser.add_argument("--repeats", type=int, default=REPEATS)
    parser.add_argument("--load-generator", choices=("auto", "wrk", "python"), default="auto")
    parser.add_argument(
        "--app-dir",
        type=Path,
        default=REPO,
        help="directory holding the app package to serve (A/B a change; default: this repo)",
    )
    args = parser.parse_args()
    wrk = shutil.which("wrk") if args.load_generator != "python" else None
    if args.load_generator == "wrk" and wrk is None:
        parser.error("wrk is not on PATH")
    bench = Bench(wrk, args.connections, args.duration, WARMUP_S, args.repeats)
    # A SIGTERM unwinds like Ctrl-C, so every ``finally`` stops its server.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(128 + signal.SIGTERM))
    SCRATCH.mkdir(parents=True, exist_ok=True)
    describe_machine(args.workers, args.threads, wrk, bench)
    with tempfile.TemporaryDirectory(dir=SCRATCH) as scratch:
        workdir = Path(scratch)
        ours, bodies = server_rows(bench, args.workers, args.threads, workdir, args.app_dir)
        bare = bare_rows(bench, args.workers, bodies, workdir)
        facade = {
            "memory": facade_row(bench, args.workers, args.threads, None),
            "disk": facade_row(bench, args.workers, args.threads, workdir / "facade-disk"),
        }
    print(f"load average after: {', '.join(f'{v:.2f}' for v in os.getloadavg())}")
    print_table(ours, bare, facade)


if __name__ == "__main__":
    main()
