"""The load test against a real ``worldgen serve`` process; its players and its report."""

from __future__ import annotations

import asyncio
import contextlib
import json
import subprocess
import sys
from collections.abc import Iterator

import httpx
import pytest
from conftest import worldgen_server

from app.urls import templates_of
from worldgen.errors import InvalidArgumentValue
from worldgen.tools import loadtest
from worldgen.tools.loadtest import LoadTest, Player, Results
from worldgen.tools.servers import ServerProcess

LOADTEST = (sys.executable, "-m", "worldgen.tools.cli", "loadtest")
CHUNKS = templates_of("default@2", 0)["chunk"]
"""The chunk template of the load test's default world (seed 0, ``default``)."""


@pytest.fixture(scope="module")
def server(tmp_path_factory: pytest.TempPathFactory) -> Iterator[ServerProcess]:
    with worldgen_server(tmp_path_factory.mktemp("server")) as process:
        yield process


def _reported(report: str, label: str) -> int:
    """The count after ``label`` in a load test's report; 0 for a line it leaves out."""
    return int(report.split(label)[1].split()[0]) if label in report else 0


@pytest.mark.slow
def test_loadtest_command_has_no_errors(server: ServerProcess) -> None:
    players = 3
    result = subprocess.run(
        [*LOADTEST, server.url, "--players", str(players), "--duration", "3", "--radius", "1"],
        capture_output=True,
        timeout=120,
        check=False,
    )
    report = result.stdout.decode()
    assert result.returncode == 0, report + result.stderr.decode()
    assert "errors: 0" in report
    answered = _reported(report, "requests: ")
    unfinished = _reported(report, "unfinished at the end of the run: ")
    # Each player asks its whole first view at once; what the run's 3 s did not see answered
    # (a loaded machine answers fewer) is reported as unfinished: every request is accounted
    # for, and none failed.
    test = LoadTest(server.url, players=players, duration_seconds=3, radius=1)
    first_views = sum(len(Player(test, i, CHUNKS).view()) for i in range(players))
    assert answered + unfinished >= first_views, report
    assert answered > 0, report


def test_requests_unanswered_at_the_end_are_counted_unfinished() -> None:
    # A server that answers the entry points and never a chunk: every request of the
    # player's first view is still in flight (or waiting for one of its slots) at the end.
    connections: list[asyncio.Task[None]] = []

    async def handle(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        connections.append(asyncio.current_task())  # type: ignore[arg-type]
        with contextlib.suppress(asyncio.IncompleteReadError):
            while True:  # requests on this keep-alive connection, until a chunk's
                path = (await reader.readuntil(b"\r\n\r\n")).split()[1].decode()
                if path == "/v1/info":
                    body = {"templates": {"descriptor": "/descriptor/{seed}/{preset}"}}
                elif path.startswith("/descriptor/"):
                    body = {"templates": {"chunk": CHUNKS}}
                else:
                    break  # a chunk: never answered
                data = json.dumps(body).encode()
                writer.write(
                    b"HTTP/1.1 200 OK\r\nContent-Type: application/json\r\n"
                    b"Content-Length: %d\r\n\r\n%s" % (len(data), data)
                )
        await reader.read()  # until the load test hangs up
        writer.close()
        await writer.wait_closed()

    async def run() -> tuple[Results, int]:
        server = await asyncio.start_server(handle, "127.0.0.1", 0)
        port = server.sockets[0].getsockname()[1]
        test = LoadTest(f"http://127.0.0.1:{port}", players=1, duration_seconds=0.5, radius=0)
        async with server:
            results = await loadtest.run(test)
            await asyncio.gather(*connections)
        return results, len(Player(test, 0, CHUNKS).view())

    results, asked = asyncio.run(run())
    assert (results.requests, results.errors) == (0, 0)
    assert results.unfinished == asked
    assert f"unfinished at the end of the run: {asked}" in results.report()


def test_loadtest_fails_on_errors() -> None:
    # Nothing listens on port 9 (discard) of loopback: every request fails.
    result = subprocess.run(
        [*LOADTEST, "http://127.0.0.1:9", "--players", "1", "--duration", "0.5", "--radius", "0"],
        capture_output=True,
        timeout=60,
        check=False,
    )
    assert result.returncode == 1
    # It cannot read the entry points: one line saying so, no traceback.
    error = result.stderr.decode()
    assert error.startswith("worldgen loadtest: error: http://127.0.0.1:9: ConnectError"), error
    assert "Traceback" not in error


@pytest.mark.slow
def test_seen_chunks_are_revalidated(server: ServerProcess) -> None:
    player = Player(LoadTest(server.url, players=1, duration_seconds=1), 0, CHUNKS)
    path = player.view()[0]
    first = httpx.get(server.url + path, timeout=60)
    assert first.status_code == 200
    again = httpx.get(server.url + path, headers={"If-None-Match": first.headers["ETag"]})
    assert again.status_code == 304
    assert again.content == b""


def test_players_walk_reproducibly() -> None:
    test = LoadTest("http://127.0.0.1:8000", players=2, duration_seconds=1)
    walks = []
    for _ in range(2):
        player = Player(test, 1, CHUNKS)
        for _ in range(200):
            player.step()
        walks.append((player.x, player.z))
    assert walks[0] == walks[1]
    start = Player(test, 1, CHUNKS)
    assert walks[0] != (start.x, start.z)  # it moved
    assert (Player(test, 0, CHUNKS).x, Player(test, 0, CHUNKS).z) != (
        start.x,
        start.z,
    )  # players differ


def test_view_asks_glb_around_and_voxels_near() -> None:
    player = Player(LoadTest("http://h", players=1, duration_seconds=1, radius=2), 0, CHUNKS)
    view = player.view()
    assert sum(p.endswith(".glb") for p in view) == 25 * 3
    assert sum(p.endswith(".voxels") for p in view) == 9 * 3
    assert len(set(view)) == len(view)


@pytest.mark.parametrize(
    ("field", "value"),
    [("players", 0), ("players", 1001), ("duration_seconds", 3601.0), ("radius", 9)],
)
def test_limits(field: str, value: float) -> None:
    arguments: dict[str, object] = {"players": 1, "duration_seconds": 1.0, field: value}
    with pytest.raises(InvalidArgumentValue):
        LoadTest("http://127.0.0.1:8000", **arguments).check()  # type: ignore[arg-type]


def test_report_percentiles() -> None:
    results = Results(latencies_ms=[float(i) for i in range(1, 101)], elapsed_seconds=2.0)
    results.statuses[200] = 100
    results.cache["memory"] = 75
    results.cache["miss"] = 25
    assert results.percentile(50) == pytest.approx(50.5)
    assert results.percentile(99) == pytest.approx(99.01)
    report = results.report()
    assert "(50.0/s)" in report
    assert "memory 75.0%" in report
    assert results.errors == 0


def test_players_beyond_the_open_file_limit_are_refused_naming_players() -> None:
    # Each player keeps a connection per request in flight: 300 players need 1,264 open
    # files, more than a hard limit of 512 allows; the run says so before it starts.
    code = (
        "import asyncio, resource\n"
        "resource.setrlimit(resource.RLIMIT_NOFILE, (256, 512))\n"
        "from worldgen.errors import InvalidArgumentValue\n"
        "from worldgen.tools import loadtest\n"
        "try:\n"
        "    asyncio.run(loadtest.run(loadtest.LoadTest('http://127.0.0.1:9', 300, 1.0)))\n"
        "except InvalidArgumentValue as error:\n"
        "    print(error.parameter, error)\n"
    )
    child = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True
    )
    assert child.stdout.startswith("players "), child.stdout + child.stderr
    assert "1264 open files" in child.stdout
    assert "hard limit of 512" in child.stdout
