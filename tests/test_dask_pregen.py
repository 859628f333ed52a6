"""Pre-generation on Dask: a LocalCluster of real worker processes writing into a real Redis
gives the local pre-generation's chunks and bytes, resumes, and survives a killed worker."""

from __future__ import annotations

import asyncio
import io
import os
import signal
import threading
import time
from collections.abc import Iterator

import pytest
import redis
from conftest import RedisServer
from dask import distributed

from worldgen.errors import InvalidArgumentValue
from worldgen.service import ChunkService
from worldgen.store import RedisStore, StoredValue
from worldgen.tools import dask_pregen
from worldgen.tools.pregen import Pregenerator, PregenJob, open_store

pytestmark = pytest.mark.slow

JOB = PregenJob(seed=77, center=(3, -2), radius=3, y_range=(0, 1), fmt="voxels")
"""29 columns x 2 rows = 58 chunks in 4 regions: small enough for a loaded test machine."""
KILL_AFTER_STORED = 10
"""Chunks in Redis before the test kills a worker: the run is under way, far from done."""


def stored_values(url: str) -> dict[str, StoredValue]:
    """Every chunk in the Redis at ``url``, decoded and verified (locks are not chunks)."""
    names = redis.Redis.from_url(url, decode_responses=True).keys("*")
    keys = [str(name) for name in names if not str(name).startswith("wg-lock:")]

    async def read() -> dict[str, StoredValue]:
        store = RedisStore(url)
        try:
            found = {key: await store.get(key) for key in keys}
        finally:
            await store.close()
        return {key: value for key, value in found.items() if value is not None}

    return asyncio.run(read())


def local_pregen(url: str) -> None:
    async def run() -> None:
        service = ChunkService(open_store(url), workers=1)
        try:
            await Pregenerator(service, stream=io.StringIO()).run(JOB)
        finally:
            await service.close()

    asyncio.run(run())


@pytest.fixture(scope="module")
def cluster() -> Iterator[distributed.LocalCluster]:
    """Two worker processes of one thread each, on loopback."""
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address=None,
        host="127.0.0.1",
    ) as running:
        yield running


def test_the_regions_cover_the_job_once_centre_first() -> None:
    regions = list(dask_pregen.regions(JOB))
    columns = [column for region in regions for column in region.columns]
    assert len(columns) == len(set(columns)) == 29
    assert regions[0].columns[0] == JOB.center
    assert len(columns) * 2 == JOB.count()


def test_addresses_are_checked() -> None:
    for address in ("local:0", "local:x", "tcp://nohost", "http://h:1", "h:1"):
        with pytest.raises(InvalidArgumentValue, match="--dask"):
            dask_pregen.DaskPregenerator(address, None)


def test_same_chunks_and_bytes_as_the_local_pregen_and_a_rerun_skips_all(
    cluster: distributed.LocalCluster, redis_server: RedisServer
) -> None:
    local_url = redis_server.url
    dask_url = redis_server.url.replace("/0", "/1")
    local_pregen(local_url)
    runner = dask_pregen.DaskPregenerator(cluster.scheduler_address, dask_url, stream=io.StringIO())
    summary = runner.run(JOB)
    assert (summary.generated, summary.skipped, summary.failed) == (JOB.count(), 0, 0)
    assert not summary.interrupted
    assert summary.workers == 2
    assert sum(summary.per_worker.values()) == JOB.count()
    expected = stored_values(local_url)
    got = stored_values(dask_url)
    assert len(expected) == JOB.count()
    assert got.keys() == expected.keys()
    for key, value in expected.items():
        assert (got[key].data, got[key].etag, got[key].content_type) == (
            value.data,
            value.etag,
            value.content_type,
        )
    assert summary.bytes_written == sum(len(value.data) for value in got.values())

    again = dask_pregen.DaskPregenerator(cluster.scheduler_address, dask_url, stream=io.StringIO())
    rerun = again.run(JOB)
    assert (rerun.generated, rerun.skipped) == (0, JOB.count())


def test_a_killed_worker_loses_no_chunk_and_duplicates_nothing(
    cluster: distributed.LocalCluster, redis_server: RedisServer
) -> None:
    url = redis_server.url.replace("/0", "/2")
    client = distributed.Client(cluster)
    pids: dict[str, int] = client.run(os.getpid)
    client.close()
    victim = sorted(pids.values())[0]
    killed = threading.Event()

    def kill_when_under_way() -> None:
        connection = redis.Redis.from_url(url)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and connection.dbsize() < KILL_AFTER_STORED:
            time.sleep(0.05)
        os.kill(victim, signal.SIGKILL)
        killed.set()

    killer = threading.Thread(target=kill_when_under_way, daemon=True)
    killer.start()
    runner = dask_pregen.DaskPregenerator(cluster.scheduler_address, url, stream=io.StringIO())
    summary = runner.run(JOB)
    killer.join(timeout=10)
    assert killed.is_set()
    assert not summary.interrupted
    assert summary.failed == 0
    stored = stored_values(url)
    assert len(stored) == JOB.count()  # every chunk, the killed worker's region included
    # a region's report is lost with its worker and its task runs again, skipping what was
    # stored: the reports add up to the whole job, and no chunk is generated twice by them
    assert summary.done == JOB.count()
    assert summary.generated <= JOB.count()


def test_the_cli_runs_on_a_local_cluster(redis_server: RedisServer) -> None:
    import subprocess
    import sys

    result = subprocess.run(
        [
            *(sys.executable, "-m", "worldgen.tools.cli", "pregen", str(JOB.seed)),
            *("--center", "3,-2", "--radius", "1", "--y-range", "0:0", "--format", "voxels"),
            *("--store", redis_server.url, "--dask", "local:1"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    assert "done: 5 generated, 0 skipped" in result.stderr
    assert "written by 1 workers" in result.stderr


def test_ctrl_c_cancels_cleanly_with_a_summary(redis_server: RedisServer) -> None:
    import subprocess
    import sys

    command = [
        *(sys.executable, "-m", "worldgen.tools.cli", "pregen", "78", "--center", "0,0"),
        *("--radius", "12", "--y-range", "0:1", "--format", "glb"),  # minutes of work
        *("--store", redis_server.url, "--dask", "local:1"),
    ]
    process = subprocess.Popen(command, stderr=subprocess.PIPE, text=True)
    assert process.stderr is not None
    try:
        for line in process.stderr:  # the first progress line: regions are finishing
            if line.startswith("["):
                break
        process.send_signal(signal.SIGINT)
        rest = process.stderr.read()
        status = process.wait(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
        process.stderr.close()
    assert status == 130, rest
    assert "interrupted:" in rest
    generated = int(rest.split("interrupted: ")[1].split(" generated")[0])
    assert 0 < generated < PregenJob(78, (0, 0), 12, (0, 1)).count()
