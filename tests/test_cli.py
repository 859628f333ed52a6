"""The ``worldgen`` command as a subprocess: every command, errors, pregen resume, Ctrl-C."""

from __future__ import annotations

import asyncio
import io
import json
import os
import signal
import sqlite3
import subprocess
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import diskcache
import pytest
from PIL import Image

from worldgen.formats.chunk import encode_chunk, get_format
from worldgen.service import ChunkService
from worldgen.store import DiskStore, MemoryStore, TieredStore
from worldgen.terrain import World
from worldgen.tools.pregen import (
    Pregenerator,
    PregenJob,
    PregenSummary,
    default_y_range,
    open_store,
    pregen_service,
    spiral,
)

COMMANDS = ("serve", "chunk", "pregen", "map", "loadtest", "warmup")
TIMEOUT_SECONDS = 120  # a cold numba cache compiles for ~60 s
T = TypeVar("T")


def worldgen(*args: str) -> subprocess.CompletedProcess[bytes]:
    return subprocess.run(
        [sys.executable, "-m", "worldgen.tools.cli", *args],
        capture_output=True,
        timeout=TIMEOUT_SECONDS,
        check=False,
    )


@pytest.mark.parametrize("command", COMMANDS)
def test_every_command_has_help(command: str) -> None:
    result = worldgen(command, "--help")
    assert result.returncode == 0
    assert f"usage: worldgen {command}" in result.stdout.decode()


def test_import_does_not_load_the_service() -> None:
    code = (
        "import sys, worldgen.tools.cli; "
        "print([m for m in ('fastapi', 'pydantic', 'uvicorn', 'app', 'httpx') if m in sys.modules])"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, check=True)
    assert result.stdout.decode().strip() == "[]"


def test_chunk_json_to_stdout() -> None:
    result = worldgen("chunk", "42", "3", "0", "-7", "--format", "json")
    assert result.returncode == 0
    body = json.loads(result.stdout)
    assert body["coords"] == [3, 0, -7]
    assert body["seed"] == 42


@pytest.mark.parametrize(
    ("fmt", "magic"), [("glb", b"glTF"), ("npy", b"\x93NUMPY"), ("ply", b"ply")]
)
def test_chunk_to_file(tmp_path: Path, fmt: str, magic: bytes) -> None:
    out = tmp_path / f"chunk.{fmt}"
    result = worldgen("chunk", "42", "0", "0", "0", "--format", fmt, "-o", str(out))
    assert result.returncode == 0
    assert out.read_bytes().startswith(magic)


def test_chunk_glb_with_meshopt_is_the_library_bytes() -> None:
    result = worldgen("chunk", "42", "3", "0", "-7", "--format", "glb", "--compression", "meshopt")
    world = World(42, "default")
    fmt = get_format("glb")
    expected = encode_chunk(world, world.chunk(3, 0, -7), fmt, compression="meshopt").data
    assert result.stdout == expected


def test_chunk_voxels_are_the_library_bytes() -> None:
    result = worldgen("chunk", "7", "1", "0", "2", "--format", "voxels", "--preset", "islands")
    expected = World(7, "islands").chunk(1, 0, 2).materials.tobytes()
    assert result.stdout == expected  # binary safe on stdout


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("chunk", "1", "0", "99", "0", "--format", "glb"), "cy=99 lies outside the world"),
        (("chunk", "1", "0", "0", "0", "--format", "glb", "--preset", "nope"), "unknown preset"),
        (("map", "1", "--x", "0", "--z", "0", "--size", "99999", "-o", "x.png"), "size=99999"),
        (("pregen", "1", "--center", "0", "--radius", "1"), "X,Z"),
        (("pregen", "1", "--center", "0,0", "--radius", "1", "--store", "ftp:x"), "store"),
        (("loadtest", "http://127.0.0.1:1", "--players", "0", "--duration", "1"), "players=0"),
    ],
)
def test_bad_input_is_one_line_and_status_2(args: tuple[str, ...], message: str) -> None:
    result = worldgen(*args)
    stderr = result.stderr.decode()
    assert result.returncode == 2
    assert message in stderr
    assert "Traceback" not in stderr
    assert len(stderr.strip().splitlines()) == 1


def test_map_writes_a_png(tmp_path: Path) -> None:
    out = tmp_path / "map.png"
    result = worldgen(
        "map", "42", "--x", "0", "--z", "0", "--size", "48", "--scale", "2", "-o", str(out)
    )
    assert result.returncode == 0
    assert Image.open(io.BytesIO(out.read_bytes())).size == (48, 48)


def test_warmup_reports_its_time() -> None:
    result = worldgen("warmup")
    assert result.returncode == 0
    assert result.stdout.decode().startswith("warm-up took ")


# --- pregen -------------------------------------------------------------------------------


def test_spiral_covers_the_disk_once_from_the_centre() -> None:
    offsets = list(spiral(5))
    assert offsets[0] == (0, 0)
    assert len(offsets) == len(set(offsets))
    expected = {(x, z) for x in range(-5, 6) for z in range(-5, 6) if x * x + z * z <= 25}
    assert set(offsets) == expected
    rings = [max(abs(x), abs(z)) for x, z in offsets]
    assert rings == sorted(rings)  # outward, ring by ring


def test_default_y_range_brackets_the_surface() -> None:
    world = World(0, "flat")
    low, high = default_y_range(world)
    assert low <= 0 // 32 <= high  # flat grass lies at y = 0


def summary_line(stderr: bytes) -> str:
    return stderr.decode().strip().splitlines()[-1]


def pregen(store: Path, *extra: str) -> list[str]:
    return [
        sys.executable, "-m", "worldgen.tools.cli", "pregen", "11", "--center", "2,-3",
        "--radius", "3", "--y-range=-1:1", "--format", "voxels", "--workers", "2",
        "--store", f"disk:{store}", *extra,
    ]  # fmt: skip


@pytest.mark.slow
def test_pregen_resumes(tmp_path: Path) -> None:
    first = subprocess.run(pregen(tmp_path), capture_output=True, timeout=TIMEOUT_SECONDS)
    assert first.returncode == 0
    total = len(list(spiral(3))) * 3
    assert summary_line(first.stderr).startswith(f"done: {total} generated, 0 skipped")
    second = subprocess.run(pregen(tmp_path), capture_output=True, timeout=TIMEOUT_SECONDS)
    assert second.returncode == 0
    assert summary_line(second.stderr).startswith(f"done: 0 generated, {total} skipped")


async def stored_and_valid(store: Path) -> tuple[int, int]:
    """(stored, total) chunks of the job, each stored one checked against the library."""
    service = ChunkService(open_store(f"disk:{store}"), workers=1)
    job = PregenJob(seed=11, center=(2, -3), radius=3, y_range=(-1, 1), fmt="voxels")
    stored = 0
    try:
        for request in job.requests():
            prepared = service.prepare(request)
            if await service.is_stored(prepared):
                stored += 1
                result = await service.fetch(prepared)
                chunk = prepared.world.chunk(*prepared.coords)
                assert result.data == chunk.materials.tobytes()
    finally:
        await service.close()
    return stored, job.count()


@pytest.mark.slow
@pytest.mark.parametrize("stop", [signal.SIGINT, signal.SIGTERM])
def test_pregen_ctrl_c_or_sigterm_stops_cleanly_and_resumes(tmp_path: Path, stop: int) -> None:
    # One chunk per second: the run is surely in the middle when interrupted.
    process = subprocess.Popen(
        pregen(tmp_path, "--rate", "8"), stderr=subprocess.PIPE, env=os.environ.copy()
    )
    try:
        assert process.stderr is not None
        for line in process.stderr:
            if b"(generated " in line and int(line.split(b"(generated ")[1].split(b",")[0]) >= 3:
                break
        process.send_signal(stop)
        _, rest = process.communicate(timeout=TIMEOUT_SECONDS)
    finally:
        process.kill()
        process.wait()
    assert process.returncode == 130
    assert summary_line(rest).startswith("interrupted: ")
    stored, total = asyncio.run(stored_and_valid(tmp_path))
    assert 3 <= stored < total
    resumed = subprocess.run(pregen(tmp_path), capture_output=True, timeout=TIMEOUT_SECONDS)
    assert resumed.returncode == 0
    assert f"{stored} skipped" in summary_line(resumed.stderr)
    assert asyncio.run(stored_and_valid(tmp_path)) == (total, total)


def test_pregen_into_an_unreachable_redis_fails_every_chunk() -> None:
    args = [*pregen(Path("unused"))[:-2], "--store", "redis://127.0.0.1:1/0", "--y-range=0:0"]
    result = subprocess.run(args, capture_output=True, timeout=TIMEOUT_SECONDS)
    total = len(list(spiral(3)))
    assert result.returncode == 1
    assert summary_line(result.stderr).startswith(
        f"done: 0 generated, 0 skipped (already stored), {total} failed"
    )


class FailingDisk(DiskStore):
    """A real DiskStore on a disk whose every write fails, as a full or read-only one does."""

    def _on_cache(self, operation: Callable[[diskcache.Cache], T]) -> T:
        if threading.current_thread() is not threading.main_thread():
            raise sqlite3.OperationalError("database or disk is full")
        return super()._on_cache(operation)


def test_pregen_counts_a_chunk_the_target_tier_did_not_store_as_failed(tmp_path: Path) -> None:
    job = PregenJob(seed=11, center=(2, -3), radius=1, y_range=(0, 0), fmt="voxels")

    async def run() -> PregenSummary:
        store = TieredStore(memory=MemoryStore(), disk=FailingDisk(tmp_path))
        service = pregen_service(store, workers=1)
        try:
            return await Pregenerator(service, stream=io.StringIO()).run(job)
        finally:
            await service.close()

    summary = asyncio.run(run())
    assert (summary.generated, summary.failed) == (0, job.count())


class FakeTime:
    """A clock that moves only when the code under test sleeps on it."""

    def __init__(self) -> None:
        self.now = 0.0

    def clock(self) -> float:
        return self.now

    async def sleep(self, seconds: float) -> None:
        self.now += seconds


@pytest.mark.parametrize(("rate", "taken", "seconds"), [(50.0, 100, 1.0), (0.5, 3, 4.0)])
def test_token_bucket_limits_the_rate(rate: float, taken: int, seconds: float) -> None:
    from worldgen.tools.pregen import TokenBucket

    async def take() -> float:
        time_ = FakeTime()
        bucket = TokenBucket(rate, clock=time_.clock, sleep=time_.sleep)
        for _ in range(taken):
            await bucket.acquire()
        return time_.now

    # 50/s: a burst of 50, then 50 more at 50 per second. 0.5/s: a burst of one token, then
    # one every two seconds.
    assert asyncio.run(take()) == pytest.approx(seconds)


@pytest.mark.parametrize("radius", [0, 1, 2, 5, 13])
def test_job_count_matches_its_lazy_requests(radius: int) -> None:
    job = PregenJob(seed=3, center=(-4, 9), radius=radius, y_range=(-1, 0), fmt="rle")
    requests = list(job.requests())
    assert job.count() == len(requests)
    assert len({(r.cx, r.cy, r.cz) for r in requests}) == len(requests)


def test_job_outside_the_world_is_refused_before_any_work() -> None:
    from worldgen.errors import ChunkOutOfBounds

    with pytest.raises(ChunkOutOfBounds):
        PregenJob(seed=3, center=(2**20 - 2, 0), radius=4).count()
