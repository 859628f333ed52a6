"""The HTTP service's contract: chunk endpoints, headers, caching, batch, reference routes."""

from __future__ import annotations

import concurrent.futures
import contextlib
import dataclasses
import gzip
import json
import logging
import socket
import sqlite3
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import brotli
import diskcache
import numpy as np
import pytest
import zstandard
from fastapi.routing import iter_route_contexts
from fastapi.testclient import TestClient
from prometheus_client.parser import text_string_to_metric_families
from urls import world_url

from app.main import READINESS_PROBE_SECONDS, create_app
from app.settings import Settings
from app.urls import GENERATOR
from worldgen import World
from worldgen.formats import voxels
from worldgen.formats.batchstream import MEDIA_TYPE, read_frames
from worldgen.formats.chunk import FORMATS
from worldgen.service import ChunkRequest
from worldgen.terrain import materials, presets

CHUNK = world_url(42) + "/chunks/3/0/-7"
G = f"/v1/g/{GENERATOR}/worlds"


def _client(tmp_path: Path, **overrides: Any) -> TestClient:
    settings = Settings(cache_dir=tmp_path / "cache", warmup=False, **overrides)
    return TestClient(create_app(settings))


@pytest.fixture
def client(tmp_path: Path) -> Iterator[TestClient]:
    with _client(tmp_path) as client:
        yield client


def _stats(client: TestClient) -> dict[str, Any]:
    stats: dict[str, Any] = client.app.state.service.stats()  # type: ignore[attr-defined]
    return stats


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_chunk_in_every_format(client: TestClient, fmt: str) -> None:
    response = client.get(f"{CHUNK}.{fmt}")
    assert response.status_code == 200
    assert response.headers["content-type"] == FORMATS[fmt].content_type
    assert response.headers["cache-control"] == "public, max-age=31536000, immutable"
    assert response.headers["vary"] == "Accept-Encoding"
    assert response.headers["x-cache"] == "miss"
    etag = response.headers["etag"]
    assert etag.startswith('"')
    assert etag.endswith('"')
    again = client.get(f"{CHUNK}.{fmt}")
    assert again.headers["x-cache"] == "memory"
    assert again.headers["etag"] == etag
    assert again.content == response.content


def test_bodies_are_the_library_encodings(client: TestClient) -> None:
    chunk = World(42, "default").chunk(3, 0, -7)
    raw = client.get(f"{CHUNK}.voxels").content
    assert raw == voxels.encode_raw(chunk.materials)
    assert np.array_equal(voxels.decode_rle(client.get(f"{CHUNK}.rle").content), chunk.materials)
    glb = client.get(f"{CHUNK}.glb").content
    assert glb[:4] == b"glTF"
    quantized = client.get(f"{CHUNK}.glb", params={"quantize": "true"}).content
    assert quantized != glb
    assert b"KHR_mesh_quantization" in quantized
    packed = client.get(f"{CHUNK}.glb", params={"compression": "meshopt"}).content
    assert b"EXT_meshopt_compression" in packed
    assert len(packed) < len(quantized) / 2  # default@2: 0.37 of the quantized bytes
    document = client.get(f"{CHUNK}.json").json()
    assert document["origin"] == [96, 0, -224]
    assert sum(document["materials"].values()) == 32**3


def test_head_sends_the_headers_without_the_body(client: TestClient) -> None:
    plain = {"Accept-Encoding": "identity"}
    get = client.get(f"{CHUNK}.glb", headers=plain)
    head = client.head(f"{CHUNK}.glb", headers=plain)
    assert head.status_code == 200
    assert head.content == b""
    assert head.headers["content-length"] == str(len(get.content))
    assert head.headers["etag"] == get.headers["etag"]


def test_every_get_route_answers_head() -> None:
    # Through the included routers too: app.routes holds one entry per include_router, not
    # the routes inside it.
    routes = iter_route_contexts(create_app(Settings(warmup=False)).routes)
    methods: dict[str, set[str]] = {}
    for route in routes:
        methods.setdefault(route.path or "", set()).update(route.methods or set())
    assert {"/", "/v1/info", "/viewer", "/docs"} <= {
        path for path, known in methods.items() if "GET" in known
    }
    assert (
        sorted(path for path, known in methods.items() if known & {"GET", "HEAD"} == {"GET"}) == []
    )


@pytest.mark.parametrize(
    "path",
    [
        "/healthz",
        "/v1/info",
        "/metrics",
        f"{world_url(5)}/map.png?size=64",
        "/v1/g/{generator}/noise/perlin.png?size=64",
    ],
)
def test_head_answers_what_get_does_without_the_body(client: TestClient, path: str) -> None:
    path = path.replace("{generator}", str(GENERATOR))
    plain = {"Accept-Encoding": "identity"}
    get = client.get(path, headers=plain)
    head = client.head(path, headers=plain)
    assert (head.status_code, get.status_code) == (200, 200)
    assert head.content == b""
    assert head.headers["content-type"] == get.headers["content-type"]
    if path != "/metrics":  # its counters move between the two requests
        assert head.headers["content-length"] == str(len(get.content))


def test_head_of_a_custom_world(client: TestClient) -> None:
    body = {**presets.get("default").to_json(), "name": "headed"}
    created = client.post("/v1/worlds", json=body)
    assert created.status_code == 201
    url = created.headers["location"]
    get, head = client.get(url), client.head(url)
    assert (head.status_code, head.content) == (200, b"")
    assert head.headers["etag"] == get.headers["etag"]
    assert head.headers["content-length"] == str(len(get.content))


def test_server_timing_on_a_miss(client: TestClient) -> None:
    timing = client.get(f"{CHUNK}.glb").headers["server-timing"]
    assert {part.split(";")[0].strip() for part in timing.split(",")} == {
        "generate",
        "mesh",
        "encode",
        "compress",
    }
    assert "server-timing" not in client.get(f"{CHUNK}.glb").headers


@pytest.mark.parametrize(
    "if_none_match",
    ["{etag}", "W/{etag}", '"other", {etag}', "*"],
)
def test_revalidation_answers_304_without_touching_store_or_generator(
    client: TestClient, if_none_match: str
) -> None:
    etag = client.get(f"{CHUNK}.glb").headers["etag"]
    before = _stats(client)
    response = client.get(
        f"{CHUNK}.glb", headers={"If-None-Match": if_none_match.format(etag=etag)}
    )
    assert response.status_code == 304
    assert response.content == b""
    assert response.headers["etag"] == etag
    after = _stats(client)
    assert after["generations"] == before["generations"]
    assert after["store"]["answered"] == before["store"]["answered"]


def test_etag_is_known_before_generation(client: TestClient) -> None:
    # A client holding the ETag (from another replica, or from the key function) revalidates
    # a chunk this server never generated: 304, and nothing is looked up or generated.
    from worldgen.service.keys import chunk_key

    etag = chunk_key(
        config_digest=presets.get("default").digest(),
        seed=42,
        chunk_size=32,
        coords=(3, 0, -7),
        fmt="voxels",
    ).etag
    response = client.get(
        f"{CHUNK}.voxels", headers={"If-None-Match": etag, "Accept-Encoding": "identity"}
    )
    assert response.status_code == 304
    assert response.headers["etag"] == etag
    stats = _stats(client)
    assert stats["generations"] == 0
    assert sum(stats["store"]["answered"].values()) == 0


def test_a_stale_etag_gets_the_body(client: TestClient) -> None:
    response = client.get(f"{CHUNK}.glb", headers={"If-None-Match": '"0123"'})
    assert response.status_code == 200
    assert response.content[:4] == b"glTF"


@pytest.mark.parametrize(
    "path",
    [
        "/v1/info",
        "/v1/worlds/42",
        "/v1/worlds/42?preset=islands",
        "/v1/worlds/42/tiles.json",
    ],
)
def test_entry_points_are_short_lived(client: TestClient, path: str) -> None:
    # The entry points hand out the templates of the current generator: an upgrade changes
    # them, so a client or an edge may keep them a minute, never a year.
    response = client.get(path)
    assert response.status_code == 200
    assert response.headers["cache-control"] == "public, max-age=60"


def test_an_unknown_generator_is_a_404_nobody_stores(client: TestClient) -> None:
    # Another replica behind the same edge (an old or a new one) may serve that generator, so
    # the refusal must not be kept in place of its answer; it names what this replica serves.
    response = client.get(f"/v1/g/{int(GENERATOR) + 1}/worlds/default@2/42/chunks/3/0/-7.glb")
    assert response.status_code == 404
    assert response.headers["cache-control"] == "no-store"
    problem = response.json()
    assert problem["type"] == "urn:worldgen:problem:unknown-generator"
    assert problem["generators"] == [int(GENERATOR)]


@pytest.mark.parametrize(
    ("accept", "encoding", "decode"),
    [
        ("gzip", "gzip", gzip.decompress),
        ("br", "br", brotli.decompress),
        ("zstd", "zstd", lambda data: zstandard.ZstdDecompressor().decompress(data)),
        ("gzip;q=0.5, br;q=0.9", "br", brotli.decompress),
        ("gzip, br, zstd", "zstd", lambda data: zstandard.ZstdDecompressor().decompress(data)),
        ("*", "zstd", lambda data: zstandard.ZstdDecompressor().decompress(data)),
        ("identity", None, None),
        ("gzip;q=0", None, None),
        ("compress, lzma", None, None),
    ],
)
def test_compression_negotiation(
    client: TestClient, accept: str, encoding: str | None, decode: Any
) -> None:
    plain = client.get(f"{CHUNK}.voxels", headers={"Accept-Encoding": "identity"}).content
    # httpx decodes gzip, br and zstd itself; ask for the raw bytes to see what was sent.
    with client.stream("GET", f"{CHUNK}.voxels", headers={"Accept-Encoding": accept}) as response:
        body = b"".join(response.iter_raw())
        assert response.headers.get("content-encoding") == encoding
        assert response.headers["vary"] == "Accept-Encoding"
    if encoding is None:
        assert body == plain
    else:
        assert decode(body) == plain
        assert len(body) < len(plain) / 4


def _raw_get(client: TestClient, path: str, accept: str) -> tuple[Any, bytes]:
    """The response and the bytes sent (httpx would decode a content coding itself)."""
    with client.stream("GET", path, headers={"Accept-Encoding": accept}) as response:
        return response, b"".join(response.iter_raw())


def _compressions(client: TestClient) -> float:
    """Bodies compressed since the start (the compress stage of each generation, /metrics)."""
    text = client.get("/metrics").text
    for family in text_string_to_metric_families(text):
        for sample in family.samples:
            if (
                sample.name.endswith("_stage_seconds_count")
                and sample.labels["stage"] == "compress"
            ):
                return sample.value
    return 0.0


@pytest.mark.parametrize("tier", ["memory", "disk"])
def test_compressed_hits_are_the_stored_bytes_never_compressed_again(
    client: TestClient, tier: str
) -> None:
    path = f"{CHUNK}.voxels"
    first, sent = _raw_get(client, path, "gzip")
    assert (first.headers["x-cache"], first.headers["content-encoding"]) == ("miss", "gzip")
    plain = client.get(path, headers={"Accept-Encoding": "identity"}).content
    service = client.app.state.service  # type: ignore[attr-defined]
    prepared = service.prepare(
        ChunkRequest(42, 3, 0, -7, "voxels", preset="default@2", encoding="gzip")
    )
    assert prepared.etag == first.headers["etag"]
    key = prepared.key.key
    portal = client.portal
    assert portal is not None
    portal.call(service.store.flush)  # the write-behind to disk
    # What the store holds under the gzip body's own key is the body as it was sent: compressed.
    stored = portal.call(service.store.tier(tier).get, key)
    assert stored.data == sent
    assert gzip.decompress(stored.data) == plain
    # Put another valid gzip stream of the same body there (level 1, a timestamp): a hit must
    # send exactly it, where compressing the body again would send the service's own bytes.
    other = gzip.compress(plain, compresslevel=1, mtime=1_234_567_890)
    assert other != sent
    portal.call(service.store.tier(tier).put, key, dataclasses.replace(stored, data=other))
    if tier == "disk":
        assert portal.call(service.store.tier("memory").delete, key)
    compressed = _compressions(client)
    hit, body = _raw_get(client, path, "gzip")
    assert (hit.headers["x-cache"], hit.headers["content-encoding"]) == (tier, "gzip")
    assert hit.headers["etag"] == first.headers["etag"]
    assert body == other
    assert _compressions(client) == compressed


# --- errors -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("path", "status", "kind", "parameter"),
    [
        (f"{world_url(42)}/chunks/0/99/0.glb", 422, "chunk-out-of-bounds", "cy"),
        # validated before a redirect: never a redirect to a refusal
        (f"{world_url(42)}/chunks/0/099/0.glb", 422, "chunk-out-of-bounds", "cy"),
        (f"{world_url(42)}/chunks/1048576/0/0.glb", 422, "chunk-out-of-bounds", "cx"),
        (f"{world_url(42)}/chunks/0/0/-1048577.voxels", 422, "chunk-out-of-bounds", "cz"),
        (f"{world_url(42, 'flat@1')}/chunks/0/-3/0.glb", 422, "chunk-out-of-bounds", "cy"),
        (f"{world_url(42)}/chunks/1.5/0/0.glb", 422, "invalid-parameter", "cx"),
        (f"{world_url(42)}/chunks/0/true/0.glb", 422, "invalid-parameter", "cy"),
        (f"{world_url(42)}/chunks/0/0/1e3.glb", 422, "invalid-parameter", "cz"),
        (f"{world_url(42)}/chunks/0/0/0.0.glb", 422, "invalid-argument-type", "cz"),
        (f"{world_url(42)}/chunks/0/1_0/0.glb", 422, "invalid-argument-type", "cy"),
        ("/v1/worlds/4.0/map.png", 422, "invalid-argument-type", "seed"),
        ("/v1/worlds/4.2/chunks/0/0/0.glb", 422, "invalid-argument-type", "seed"),  # unversioned
        (f"{G}/default@2/4.2/chunks/0/0/0.glb", 422, "invalid-parameter", "seed"),
        (
            f"{world_url(42)}/chunks/0/0/0.glb?Preset=islands",
            422,
            "invalid-argument-value",
            "Preset",
        ),
        (
            f"{world_url(42)}/chunks/0/0/0.glb?qunatize=true",
            422,
            "invalid-argument-value",
            "qunatize",
        ),
        (f"{world_url(42)}/chunks/0/0/0.glb?quantize=on", 422, "invalid-parameter", "quantize"),
        (f"{world_url(42)}/chunks/0/0/0.glb?quantize=false", 422, "invalid-parameter", "quantize"),
        (
            f"{world_url(42)}/chunks/0/0/0.glb?instancing=nodes",
            422,
            "invalid-parameter",
            "instancing",
        ),
        (
            f"{world_url(42)}/chunks/0/0/0.voxels?quantize=true",
            422,
            "invalid-argument-value",
            "quantize",
        ),
        (f"{world_url(42)}/chunks/0/0/0.glb?faces=none", 422, "invalid-argument-value", "faces"),
        (
            "/v1/worlds/42/chunks/0/0/0.glb?World=" + "0" * 64,
            422,
            "invalid-argument-value",
            "World",
        ),
        ("/v1/worlds/42/chunks/0/0/0.glb?worlds=x", 422, "invalid-argument-value", "worlds"),
        ("/v1/g/3/worlds/default@2/42/chunks/0/0/0.glb", 404, "unknown-generator", "generator"),
        (f"{world_url(9223372036854775808)}/chunks/0/0/0.glb", 422, "invalid-parameter", "seed"),
        (f"{world_url(-9223372036854775809)}/chunks/0/0/0.glb", 422, "invalid-parameter", "seed"),
        (f"{world_url(42)}/chunks/0/0/0.glb?quantize=maybe", 422, "invalid-parameter", "quantize"),
        (
            f"{world_url(42)}/chunks/0/0/0.glb?compression=draco",
            422,
            "invalid-parameter",
            "compression",
        ),
        (f"{world_url(42)}/chunks/0/0/0.gif", 404, "unknown-format", "format"),
        (f"{world_url(42, 'mars')}/chunks/0/0/0.glb", 404, "unknown-preset", "preset"),
        ("/v1/presets/mars", 404, "unknown-preset", "preset"),
        ("/v1/nothing", 404, "not-found", None),
    ],
)
def test_bad_input_gets_a_problem_document(
    client: TestClient, path: str, status: int, kind: str, parameter: str | None
) -> None:
    response = client.get(path)
    assert response.status_code == status
    assert response.headers["content-type"] == "application/problem+json"
    problem = response.json()
    assert problem["type"] == f"urn:worldgen:problem:{kind}"
    assert problem["status"] == status
    assert problem["title"]
    assert problem["detail"]
    assert problem.get("parameter") == parameter
    assert _stats(client)["generations"] == 0


def test_out_of_bounds_names_the_bound(client: TestClient) -> None:
    detail = client.get(f"{world_url(42)}/chunks/0/99/0.glb").json()["detail"]
    assert "[-256, 384)" in detail
    assert "[-8, 11]" in detail


def test_method_not_allowed(client: TestClient) -> None:
    response = client.delete(f"{CHUNK}.glb")
    assert response.status_code == 405
    assert response.headers["content-type"] == "application/problem+json"


def test_overload_answers_503_with_retry_after(tmp_path: Path) -> None:
    with _client(
        tmp_path, generation_threads=1, queue_limit=1, memory_cache_mb=0, disk_cache_mb=0
    ) as client:
        paths = [f"{world_url(7)}/chunks/{i}/0/{i}.glb" for i in range(12)]
        with concurrent.futures.ThreadPoolExecutor(max_workers=12) as pool:
            responses = list(pool.map(client.get, paths))
    statuses = sorted(r.status_code for r in responses)
    assert 200 in statuses
    assert 503 in statuses
    refused = next(r for r in responses if r.status_code == 503)
    assert refused.headers["retry-after"] == "1"
    assert refused.json()["type"] == "urn:worldgen:problem:overloaded"
    assert refused.json()["instance"] == refused.request.url.path


@pytest.mark.parametrize("fast_path", [True, False])
def test_an_overloaded_request_is_looked_up_and_counted_once(
    tmp_path: Path, fast_path: bool
) -> None:
    # Through either path, each request costs one store lookup, and each 503 one rejection.
    with _client(
        tmp_path,
        generation_threads=1,
        queue_limit=1,
        memory_cache_mb=0,
        disk_cache_mb=0,
        fast_path=fast_path,
    ) as client:
        paths = [f"{world_url(7)}/chunks/{i}/0/{i}.glb" for i in range(12)]
        with concurrent.futures.ThreadPoolExecutor(max_workers=12) as pool:
            responses = list(pool.map(client.get, paths))
        refused = [r for r in responses if r.status_code == 503]
        assert refused
        stats = _stats(client)
        assert stats["overloaded"] == len(refused)
        assert sum(stats["store"]["answered"].values()) == stats["store"]["answered"]["miss"]
        assert stats["store"]["answered"]["miss"] == len(paths)
        metrics = client.get("/metrics").text
    assert f"worldgen_overload_rejections_total {len(refused)}.0" in metrics
    assert f'worldgen_lane_refused_total{{lane="chunks"}} {len(refused)}.0' in metrics
    assert 'worldgen_lane_refused_total{lane="background"} 0.0' in metrics
    assert f"worldgen_work_started_total {len(paths) - len(refused)}.0" in metrics
    assert f"worldgen_http_fast_path_responses_total {len(paths) if fast_path else 0}.0" in metrics


# --- batch ------------------------------------------------------------------------------------


def _batch(client: TestClient, body: object) -> Any:
    return client.post("/v1/worlds/42/batch", json=body)


def test_batch_streams_frames_with_per_chunk_errors(client: TestClient) -> None:
    chunks = [[0, 0, 0], [1, 0, 0], [0, 99, 0], [-1, 0, 2], [0, 0, 0]]
    response = _batch(client, {"format": "rle", "chunks": chunks})
    assert response.status_code == 200
    assert response.headers["content-type"] == MEDIA_TYPE
    frames = list(read_frames([response.content]))
    assert frames[-1].header == {"end": True, "chunks": 5, "errors": 1, "length": 0}
    by_chunk: dict[tuple[int, ...], list[Any]] = {}
    for frame in frames[:-1]:
        by_chunk.setdefault(tuple(frame.header["chunk"]), []).append(frame)
    assert sorted(len(v) for v in by_chunk.values()) == [1, 1, 1, 2]
    bad = by_chunk[(0, 99, 0)][0]
    assert bad.header["status"] == 422
    assert bad.header["problem"]["parameter"] == "cy"
    assert bad.payload == b""
    good = by_chunk[(-1, 0, 2)][0]
    assert good.header["status"] == 200
    single = client.get(
        f"{world_url(42)}/chunks/-1/0/2.rle", headers={"Accept-Encoding": "identity"}
    )
    assert good.payload == single.content
    assert good.header["etag"] == single.headers["etag"]


def test_the_batch_stream_has_the_documented_layout(client: TestClient) -> None:
    # Read as docs/formats.md spells it, without the module's reader (which a change of the
    # layout would change alike): b"WGB1", then per chunk uint32 big-endian header length,
    # JSON header, payload of the header's length; then the end frame, and nothing after it.
    stream = _batch(client, {"format": "rle", "chunks": [[-1, 0, 2], [0, 99, 0]]}).content
    assert stream[:4] == b"WGB1"
    at, headers, payloads = 4, [], []
    while at < len(stream):
        size = int.from_bytes(stream[at : at + 4], "big")
        header = json.loads(stream[at + 4 : at + 4 + size])
        at += 4 + size
        length = header.get("length", 0)
        headers.append(header)
        payloads.append(stream[at : at + length])
        at += length
    assert at == len(stream)
    assert headers[-1] == {"end": True, "chunks": 2, "errors": 1, "length": 0}
    by_chunk = {tuple(h["chunk"]): (h, p) for h, p in zip(headers[:-1], payloads[:-1], strict=True)}
    single = client.get(
        f"{world_url(42)}/chunks/-1/0/2.rle", headers={"Accept-Encoding": "identity"}
    )
    good, payload = by_chunk[(-1, 0, 2)]
    assert (good["status"], good["etag"], good["content_type"]) == (
        200,
        single.headers["etag"],
        single.headers["content-type"],
    )
    assert (good["length"], payload) == (len(single.content), single.content)
    bad, nothing = by_chunk[(0, 99, 0)]
    assert (bad["status"], bad["length"], bad["problem"]["parameter"]) == (422, 0, "cy")
    assert nothing == b""


def test_batch_of_meshopt_glbs_is_the_single_chunk_bodies(client: TestClient) -> None:
    body = {"format": "glb", "compression": "meshopt", "chunks": [[3, 0, -7]]}
    frame = next(iter(read_frames([_batch(client, body).content])))
    single = client.get(
        f"{CHUNK}.glb",
        params={"compression": "meshopt"},
        headers={"Accept-Encoding": "identity"},
    )
    assert b"EXT_meshopt_compression" in single.content
    assert (frame.payload, frame.header["etag"]) == (single.content, single.headers["etag"])


def test_batch_frames_survive_any_split_of_the_stream(client: TestClient) -> None:
    content = _batch(client, {"format": "voxels", "chunks": [[0, 0, 0], [0, 1, 0]]}).content
    pieces = [content[i : i + 7] for i in range(0, len(content), 7)]
    frames = list(read_frames(pieces))
    assert [len(f.payload) for f in frames[:-1]] == [32**3, 32**3]


@pytest.mark.parametrize(
    ("body", "status", "parameter"),
    [
        ({"format": "glb", "chunks": [[0, 0, "1"]]}, 422, "chunks.0.2"),
        ({"format": "glb", "chunks": [[0, 0, 1.0]]}, 422, "chunks.0.2"),
        ({"format": "glb", "chunks": [[0, 0]]}, 422, "chunks.0.2"),
        ({"format": "glb", "chunks": []}, 422, "chunks"),
        ({"format": "glb"}, 422, "chunks"),
        ({"format": "glb", "chunks": [[0, 0, 0]], "colour": 1}, 422, "colour"),
        ({"format": "gif", "chunks": [[0, 0, 0]]}, 404, "format"),
        ({"preset": "mars", "chunks": [[0, 0, 0]]}, 404, "preset"),
        ({"chunks": [[0, 0, 0]] * 257}, 413, None),
        ([1, 2, 3], 422, None),
    ],
)
def test_malformed_batches(
    client: TestClient, body: object, status: int, parameter: str | None
) -> None:
    response = _batch(client, body)
    assert response.status_code == status, response.text
    assert response.headers["content-type"] == "application/problem+json"
    if parameter is not None:
        assert response.json()["parameter"] == parameter


def test_batch_body_that_is_not_json(client: TestClient) -> None:
    response = client.post(
        "/v1/worlds/42/batch", content=b"{not json", headers={"Content-Type": "application/json"}
    )
    assert response.status_code == 422


def test_oversized_body_is_refused_before_parsing(client: TestClient) -> None:
    response = client.post(
        "/v1/worlds/42/batch",
        content=b" " * (2 << 20),
        headers={"Content-Type": "application/json"},
    )
    assert response.status_code == 413
    assert response.headers["content-type"] == "application/problem+json"


# --- reference routes ---------------------------------------------------------------------


def test_presets_materials_and_info(client: TestClient) -> None:
    listed = client.get("/v1/presets").json()
    assert [p["name"] for p in listed] == presets.names()
    assert listed[0]["digest"] == presets.get("default").digest()
    config = client.get("/v1/presets/islands@1").json()
    assert config == json.loads(json.dumps(presets.get("islands").to_json()))
    palette = client.get("/v1/materials").json()
    assert palette == [m.to_json() for m in materials.PALETTE]
    info = client.get("/v1/info").json()
    assert info["chunk_size"] == 32
    assert info["generator_version"] == "6"
    assert info["generators"] == [6]
    assert set(info["formats"]) == set(FORMATS)
    assert info["limits"]["batch_max_chunks"] == 256
    assert info["bounds"]["y"]["flat"] == [-64, 64]
    assert info["aliases"]["default"] == "default@2"


def test_cors_when_configured(tmp_path: Path) -> None:
    with _client(tmp_path, cors_origins=["https://game.example"]) as client:
        response = client.get(f"{CHUNK}.rle", headers={"Origin": "https://game.example"})
        assert response.headers["access-control-allow-origin"] == "https://game.example"
        assert "ETag" in response.headers["access-control-expose-headers"]
        other = client.get(f"{CHUNK}.rle", headers={"Origin": "https://evil.example"})
        assert "access-control-allow-origin" not in other.headers


def test_no_cors_by_default(client: TestClient) -> None:
    response = client.get(f"{CHUNK}.rle", headers={"Origin": "https://game.example"})
    assert "access-control-allow-origin" not in response.headers


# --- operations -----------------------------------------------------------------------------


def test_metrics_cover_requests_stages_tiers_and_queue(client: TestClient) -> None:
    client.get(f"{CHUNK}.glb")
    client.get(f"{CHUNK}.glb")
    client.get(f"{world_url(42)}/chunks/0/99/0.glb")
    text = client.get("/metrics").text
    route = 'route="/v1/g/{generator}/worlds/{world}/{seed}/chunks/{cx}/{cy}/{cz}.{fmt}"'
    assert f'worldgen_http_requests_total{{method="GET",{route},status="200"}} 2.0' in text
    assert f'worldgen_http_requests_total{{method="GET",{route},status="422"}} 1.0' in text
    assert "worldgen_http_request_duration_seconds_bucket" in text
    assert 'worldgen_generation_stage_seconds_count{stage="mesh"} 1.0' in text
    assert 'worldgen_cache_answers_total{tier="memory"} 1.0' in text
    assert 'worldgen_cache_answers_total{tier="miss"} 1.0' in text
    assert "worldgen_queue_depth 0.0" in text
    assert "worldgen_overload_rejections_total 0.0" in text
    assert 'worldgen_lane_items{lane="chunks"} 0.0' in text
    assert 'worldgen_lane_cost_ms{lane="background"} 0.0' in text
    assert "worldgen_work_joined_total 0.0" in text
    assert 'worldgen_store_errors_total{tier="disk"} 0.0' in text


def test_a_redis_password_is_never_shown(tmp_path: Path, caplog: pytest.LogCaptureFixture) -> None:
    # A Redis that refuses connections: every lookup and lock fails, the breakers open and log.
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    password = "s3cr3t-Pa55"
    url = f"redis://app:{password}@127.0.0.1:{port}/0"
    caplog.set_level(logging.DEBUG)
    with _client(tmp_path, redis_url=url, log_level="debug") as client:
        settings = client.app.state.settings  # type: ignore[attr-defined]
        assert settings.redis_url.get_secret_value() == url
        for i in range(6):
            assert client.get(f"{world_url(1)}/chunks/{i}/0/0.rle").status_code == 200
        shown = [
            repr(settings),
            str(settings),
            settings.model_dump_json(),
            client.get("/v1/info").text,
            client.get("/metrics").text,
            client.get("/readyz").text,
            caplog.text,
        ]
        assert 'worldgen_store_errors_total{tier="redis"} 0.0' not in shown[4]
    assert "redis://app:***@127.0.0.1" in caplog.text
    assert not [text for text in shown if password in text]


def test_healthz(client: TestClient) -> None:
    assert client.get("/healthz").json() == {"status": "ok"}


def _hold_disk_write_lock(cache_dir: Path) -> sqlite3.Connection:
    """Take the disk cache's SQLite write lock from here (``rollback`` and ``close`` release
    it): the tier's writes fail (its busy timeout) while it is held, as on a full or stalled
    disk; reads go on."""
    database = sqlite3.connect(cache_dir / "cache.db", check_same_thread=False)
    database.execute("BEGIN EXCLUSIVE")
    return database


@contextlib.contextmanager
def _disk_write_lock(cache_dir: Path) -> Iterator[None]:
    database = _hold_disk_write_lock(cache_dir)
    with contextlib.closing(database):
        yield
        database.rollback()


def _readiness_until(client: TestClient, local_store: str) -> Any:
    """``/readyz`` once its ``local_store`` reads ``local_store`` (the probe repeats every
    ``READINESS_PROBE_SECONDS``)."""
    deadline = time.monotonic() + 10 * READINESS_PROBE_SECONDS
    while True:
        answer = client.get("/readyz")
        if answer.json()["local_store"] == local_store:
            return answer
        assert time.monotonic() < deadline, answer.json()
        time.sleep(0.1)


def test_readiness_probes_the_disk_again(tmp_path: Path) -> None:
    cache_dir = tmp_path / "cache"
    diskcache.Cache(cache_dir).close()
    held = _hold_disk_write_lock(cache_dir)
    with contextlib.closing(held), _client(tmp_path) as client:
        refused = _readiness_until(client, "failed")  # a disk failing at start-up keeps it out
        assert refused.status_code == 503
        held.rollback()
        assert _readiness_until(client, "ok").status_code == 200  # ... until it works
        with _disk_write_lock(cache_dir):
            failing = _readiness_until(client, "failed")  # failing later shows ...
            assert failing.status_code == 200  # ... and it goes on serving from memory
            assert client.get(f"{world_url(1)}/chunks/0/0/0.rle").status_code == 200
        assert _readiness_until(client, "ok").status_code == 200


def test_readiness_waits_for_warm_up(tmp_path: Path) -> None:
    settings = Settings(cache_dir=tmp_path / "cache", warmup=True)
    with TestClient(create_app(settings)) as client:
        first = client.get("/readyz")
        assert first.status_code == 503
        assert first.json()["warmup"] in ("pending", "running")
        deadline = time.monotonic() + 300
        while client.get("/readyz").status_code != 200:
            assert time.monotonic() < deadline
            time.sleep(0.1)
        body = client.get("/readyz").json()
        assert body == {
            "ready": True,
            "warmup": "done",
            "local_store": "ok",
            "tiers": {"memory": "closed", "disk": "closed"},
        }


# --- maps -----------------------------------------------------------------------------------


def test_map_png_is_cached_and_revalidated(client: TestClient) -> None:
    from worldgen.terrain import topdown

    response = client.get(
        f"{world_url(42)}/map.png", params={"x": 100, "z": -50, "size": 64, "scale": 2}
    )
    assert response.status_code == 200
    assert response.headers["content-type"] == "image/png"
    assert response.content == topdown.render_map(World(42, "default"), 100, -50, 64, 2)
    assert response.headers["x-cache"] == "miss"
    again = client.get(
        f"{world_url(42)}/map.png", params={"x": 100, "z": -50, "size": 64, "scale": 2}
    )
    assert again.headers["x-cache"] == "memory"
    revalidated = client.get(
        f"{world_url(42)}/map.png",
        params={"x": 100, "z": -50, "size": 64, "scale": 2},
        headers={"If-None-Match": response.headers["etag"]},
    )
    assert revalidated.status_code == 304


@pytest.mark.parametrize(
    ("params", "status", "parameter"),
    [
        ({"size": 0}, 422, "size"),
        ({"size": 5000}, 422, "size"),
        ({"scale": 65}, 422, "scale"),
        ({"size": 1024, "scale": 32}, 422, "scale"),
        ({"x": 2**26}, 422, "x"),
        ({"z": "north"}, 422, "z"),
        ({"preset": "islands"}, 422, "preset"),  # the world is in the path: unknown here
    ],
)
def test_bad_map_requests(
    client: TestClient, params: dict[str, int | str], status: int, parameter: str
) -> None:
    response = client.get(f"{world_url(42)}/map.png", params=params)
    assert response.status_code == status
    assert response.json()["parameter"] == parameter


def test_batch_over_any_limit_is_413(client: TestClient) -> None:
    response = _batch(client, {"chunks": [[0, 0, 0]] * 5000})
    assert response.status_code == 413
    assert response.headers["content-type"] == "application/problem+json"


def test_chunked_oversized_body_is_413(client: TestClient) -> None:
    def body() -> Iterator[bytes]:
        for _ in range(40):
            yield b" " * 65536

    response = client.post(
        "/v1/worlds/42/batch", content=body(), headers={"Content-Type": "application/json"}
    )
    assert response.status_code == 413
    assert response.headers["content-type"] == "application/problem+json"


# --- the fast path ----------------------------------------------------------------------------

_VOLATILE = {"x-cache", "server-timing", "date", "server"}


def _fast_path_count(client: TestClient) -> float:
    """How many requests the fast path answered so far (the route answers the others)."""
    value = client.app.state.metrics.registry.get_sample_value(  # type: ignore[attr-defined]
        "worldgen_http_fast_path_responses_total"
    )
    assert value is not None
    return float(value)


def _answered_by(client: TestClient, method: str, path: str, **kwargs: Any) -> tuple[Any, str]:
    """The response to ``path``, and which path answered it: ``fast`` or ``route``."""
    before = _fast_path_count(client)
    response = client.request(method, path, follow_redirects=False, **kwargs)
    return response, "fast" if _fast_path_count(client) > before else "route"


@pytest.fixture
def routed(tmp_path: Path) -> Iterator[TestClient]:
    """A client of the same service without its fast path: every request through the routes."""
    with _client(tmp_path / "routed", fast_path=False) as client:
        yield client


@pytest.mark.parametrize("fmt", list(FORMATS))
@pytest.mark.parametrize("method", ["GET", "HEAD"])
@pytest.mark.parametrize("accept", ["identity", "gzip, br, zstd"])
def test_fast_path_and_route_answer_alike(
    client: TestClient, routed: TestClient, fmt: str, method: str, accept: str
) -> None:
    headers = {"Accept-Encoding": accept}
    query = "?quantize=true" if fmt == "glb" else ""
    path = f"{CHUNK}.{fmt}{query}"
    fast, by = _answered_by(client, method, path, headers=headers)
    via_route, by_route = _answered_by(routed, method, path, headers=headers)
    assert (by, by_route) == ("fast", "route")
    assert fast.status_code == via_route.status_code == 200
    assert fast.content == via_route.content
    strip = lambda r: {k: v for k, v in r.headers.items() if k not in _VOLATILE}  # noqa: E731
    assert strip(fast) == strip(via_route)
    etag = fast.headers["etag"]
    for app, expected in ((client, "fast"), (routed, "route")):
        again, by = _answered_by(app, method, path, headers={**headers, "If-None-Match": etag})
        assert (again.status_code, by) == (304, expected)
        assert again.content == b""
        assert strip(again) == {k: v for k, v in strip(fast).items() if k in _NOT_MODIFIED}


def test_fast_path_and_route_answer_meshopt_alike(client: TestClient, routed: TestClient) -> None:
    path = f"{CHUNK}.glb?compression=meshopt"
    fast, by = _answered_by(client, "GET", path)
    via_route, by_route = _answered_by(routed, "GET", path)
    assert (by, by_route) == ("fast", "route")
    assert fast.content == via_route.content
    assert fast.headers["etag"] == via_route.headers["etag"]
    assert b"EXT_meshopt_compression" in fast.content


_NOT_MODIFIED = {"etag", "cache-control", "vary"}
"""The headers of a 304 (RFC 9110 15.4.5: those a 200 would carry that describe the body's
identity and caching)."""


@pytest.mark.parametrize(
    ("path", "by", "status", "problem"),
    [
        # prepare refuses: the route's problem
        (f"{world_url(42)}/chunks/0/99/0.glb", "route", 422, "chunk-out-of-bounds"),
        (f"{world_url(42)}/chunks/0/0/0.gif", "route", 404, "unknown-format"),
        (f"{world_url(42, 'mars')}/chunks/0/0/0.glb", "route", 404, "unknown-preset"),
        (f"{world_url(9223372036854775808)}/chunks/0/0/0.glb", "route", 422, "invalid-parameter"),
        (f"{world_url(42)}/chunks/3/0/-7.glb?quantize=yes", "route", 422, "invalid-parameter"),
        (f"{world_url(42)}/chunks/3/0/-7.glb?quantize=false", "route", 422, "invalid-parameter"),
        (
            f"{world_url(42)}/chunks/3/0/-7.glb?quantize=true&quantize=true",
            "route",
            422,
            "invalid-argument-value",
        ),
        (
            f"{world_url(42)}/chunks/3/0/-7.glb?compression=meshopt&quantize=true",
            "route",
            308,  # to the canonical query: meshopt implies quantize
            "redirect",
        ),
        (f"{world_url(42, 'default')}/chunks/3/0/-7.glb", "route", 308, "redirect"),  # an alias
        ("/v1/g/3/worlds/default@2/42/chunks/3/0/-7.glb", "route", 404, "unknown-generator"),
        (f"{world_url(42)}/chunks/3/0/-7.glb", "fast", 200, None),
        (f"{world_url(42)}/chunks/3/0/-7.glb?quantize=true", "fast", 200, None),
        (f"{world_url(42)}/chunks/3/0/-7.glb?compression=meshopt", "fast", 200, None),
        (f"{world_url(42)}/chunks/3/0/-7.glb?instancing=gpu", "fast", 200, None),
        (
            f"{world_url(42)}/lod/2/chunks/0/0/0.glb?compression=meshopt&faces=-x%2C%2Bz",
            "fast",
            200,
            None,
        ),
        (
            f"{world_url(42)}/lod/2/chunks/0/0/0.glb?compression=meshopt&faces=-x,%2Bz",
            "route",
            308,  # to the comma spelt %2C
            "redirect",
        ),
        (f"{world_url(42)}/chunks/3/0/-7.glb?compression=zip", "route", 422, "invalid-parameter"),
    ],
)
def test_which_path_answers(
    client: TestClient, path: str, by: str, status: int, problem: str | None
) -> None:
    response, answered = _answered_by(client, "GET", path)
    assert answered == by
    assert response.status_code == status
    if problem is None:
        assert response.content[:4] == b"glTF"
    else:
        assert response.headers["content-type"] == "application/problem+json"
        assert response.json()["type"] == f"urn:worldgen:problem:{problem}"


@pytest.mark.parametrize(
    ("path", "canonical"),
    [
        (f"{world_url(42)}/chunks/03/00/-07.rle", f"{world_url(42)}/chunks/3/0/-7.rle"),
        (f"{G}/default@2/-0/chunks/-0/0/0.glb", f"{world_url(0)}/chunks/0/0/0.glb"),
        (
            f"{world_url(42, 'caves@1')}/chunks/03/0/-7.glb?quantize=true",
            f"{world_url(42, 'caves@1')}/chunks/3/0/-7.glb?quantize=true",
        ),
        (f"{G}/default@2/+42/chunks/3/0/-7.glb", f"{world_url(42)}/chunks/3/0/-7.glb"),
        (f"{G}/default@2/%2042/chunks/3/0/-7.glb", f"{world_url(42)}/chunks/3/0/-7.glb"),
        (f"{world_url(42)}/chunks/3/0/-7%20.glb", f"{world_url(42)}/chunks/3/0/-7.glb"),
        (f"{world_url(42)}/chunks/+3/0/-7.json", f"{world_url(42)}/chunks/3/0/-7.json"),
        (
            f"/v1/g/0{GENERATOR}/worlds/default@2/42/chunks/3/0/-7.json",
            f"{world_url(42)}/chunks/3/0/-7.json",
        ),
        (
            f"{world_url(42)}/chunks/3/0/-7.glb?quantize=true&compression=meshopt",
            f"{world_url(42)}/chunks/3/0/-7.glb?compression=meshopt",
        ),
        (f"{world_url(42, 'default')}/chunks/3/0/-7.glb", f"{world_url(42)}/chunks/3/0/-7.glb"),
        (f"{G}/default@2/+42/map.png?size=64", f"{world_url(42)}/map.png?size=64"),
        (f"{world_url(7)}/map.png?size=256&x=0", f"{world_url(7)}/map.png"),
        ("/v1/worlds/042/chunks/3/0/-7.glb", f"{world_url(42)}/chunks/3/0/-7.glb"),
        (
            "/v1/worlds/42/chunks/3/0/-7.glb?quantize=1",
            f"{world_url(42)}/chunks/3/0/-7.glb?quantize=true",
        ),
        ("/v1/worlds/42/chunks/3/0/-7.rle?quantize=on", f"{world_url(42)}/chunks/3/0/-7.rle"),
        ("/v1/worlds/007/map.png?preset=islands", f"{world_url(7, 'islands@1')}/map.png"),
        # Percent-encoded where the canonical URL is not: one URL per resource for the edge.
        (f"{G}/default@2/%342/chunks/3/0/-7.glb", f"{world_url(42)}/chunks/3/0/-7.glb"),
        (f"{G}/default%402/42/chunks/3/0/-7.glb", f"{world_url(42)}/chunks/3/0/-7.glb"),
        (f"{G}/%64efault@2/42/chunks/3/0/-7.rle", f"{world_url(42)}/chunks/3/0/-7.rle"),
        (f"{world_url(42)}/chunks/3/0/-7.%67lb", f"{world_url(42)}/chunks/3/0/-7.glb"),
        (f"{G}/default%402/42/map.png", f"{world_url(42)}/map.png"),
        (f"{G}/default%402/42/tiles/6/0/0.png", f"{world_url(42)}/tiles/6/0/0.png"),
    ],
)
@pytest.mark.parametrize("method", ["GET", "HEAD"])
def test_non_canonical_spellings_are_redirected(
    client: TestClient, path: str, canonical: str, method: str
) -> None:
    response, answered = _answered_by(client, method, path)
    assert (response.status_code, answered) == (308, "route")
    assert response.headers["location"] == canonical
    assert response.headers["cache-control"] == "public, max-age=60"
    assert response.headers["content-type"] == "application/problem+json"
    if method == "GET":
        problem = response.json()
        assert problem["type"] == "urn:worldgen:problem:redirect"
        assert problem["status"] == 308
        assert canonical in problem["detail"]
    assert _stats(client)["generations"] == 0
    # Followed, the redirect gives what the canonical URL gives.
    followed = client.request(method, path)
    direct = client.request(method, canonical)
    assert followed.status_code == direct.status_code
    assert followed.content == direct.content


def test_canonical_urls_are_not_redirected(client: TestClient) -> None:
    for path in (
        f"{world_url(-42)}/chunks/-3/-1/0.glb",
        f"{world_url(0)}/chunks/10/0/-10.glb",
        f"{world_url(9223372036854775807)}/chunks/100/-8/-1000.rle",
        f"{world_url(-9223372036854775808)}/chunks/1048575/11/-1048576.rle",
    ):
        response, by = _answered_by(client, "GET", path)
        assert (response.status_code, by) == (200, "fast")
