"""Custom worlds over the API: ``POST /v1/worlds`` and ``GET /v1/worlds/{id}`` on a real server
(and two sharing a real Redis), the registry's bounds, the generated schema, the cost limits."""

from __future__ import annotations

import copy
import dataclasses
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import jsonschema_rs
import pytest
from urls import world_url

from app.main import create_app
from app.ratelimit import RateLimiter
from app.routes.worlds import MAX_CONFIG_BYTES
from app.settings import Settings
from worldgen.errors import ConfigTooCostly, InvalidArgumentValue, InvalidConfig
from worldgen.formats.batchstream import read_frames
from worldgen.service.cost import CostLimits, check_cost, lattice_octaves
from worldgen.service.request import world_of
from worldgen.service.worlds import (
    MemoryWorldIndex,
    RedisWorldIndex,
    WorldRegistry,
    config_schema,
    read_config,
    world_key,
)
from worldgen.store import MemoryStore, TieredStore
from worldgen.terrain import presets
from worldgen.terrain.config import WorldConfig
from worldgen.tools import cli
from worldgen.tools.servers import AppThread

PROBLEM = "application/problem+json"
JSON = "application/json"
CLIENT_TIMEOUT_SECONDS = 120  # a cold numba cache compiles the map kernels for a minute


def server_thread(cache_dir: Path, **settings: Any) -> AppThread:
    """The app with ``settings`` (its cache in ``cache_dir``), not warming up, in a thread."""
    return AppThread(
        lambda port: create_app(Settings(cache_dir=cache_dir, port=port, warmup=False, **settings))
    )


@pytest.fixture
def serve(tmp_path: Path) -> Iterator[Any]:
    """Start servers with given settings; all are stopped at the end of the test."""
    running: list[AppThread] = []
    clients: list[httpx.Client] = []

    def start(name: str = "a", **settings: Any) -> httpx.Client:
        server = server_thread(tmp_path / name, **settings)
        server.start()
        running.append(server)
        clients.append(httpx.Client(base_url=server.url, timeout=CLIENT_TIMEOUT_SECONDS))
        return clients[-1]

    yield start
    for client in clients:
        client.close()
    for server in running:
        server.stop()


def custom(name: str = "mine", **changes: Any) -> dict[str, Any]:
    """The default preset's JSON renamed (so a new digest), with top-level ``changes``."""
    data = presets.get("default").to_json()
    return {**data, "name": name, **changes}


def test_create_then_read_a_world(serve: Any) -> None:
    http = serve(redis_url=None)
    body = custom()
    created = http.post("/v1/worlds", json=body)
    assert created.status_code == 201
    world_id = WorldConfig.from_json(body).digest()
    assert created.json()["id"] == world_id
    assert created.headers["location"] == f"/v1/worlds/{world_id}"
    assert created.headers["etag"] == f'"{world_id}"'

    stored = http.get(created.headers["location"])
    assert stored.status_code == 200
    assert stored.content == WorldConfig.from_json(body).canonical_json().encode()
    assert stored.json() == WorldConfig.from_json(body).to_json()
    assert stored.headers["etag"] == f'"{world_id}"'
    assert "immutable" in stored.headers["cache-control"]
    again = http.get(f"/v1/worlds/{world_id}", headers={"If-None-Match": stored.headers["etag"]})
    assert again.status_code == 304

    repeated = http.post("/v1/worlds", json=body)  # the same config: the same world
    assert (repeated.status_code, repeated.json()["id"]) == (200, world_id)


@pytest.mark.parametrize(
    ("change", "parameter"),
    [
        (("height", "erosion", "octaves", 99), "height.erosion.octaves"),
        (("caves", "cheese", "frequency", "fast"), "caves.cheese.frequency"),
        (("surface", "colour", "red"), "surface.colour"),
        (("chunk_size", 48), "chunk_size"),
        (("name", "nul\x00name"), "name"),
        (("name", "right\u202eto left"), "name"),
        (("name", "isolate\u2066d"), "name"),
    ],
)
def test_an_invalid_config_names_its_field(
    serve: Any, change: tuple[Any, ...], parameter: str
) -> None:
    http = serve()
    body = custom()
    *where, field, value = change
    node = body
    for part in where:
        node = node[part]
    node[field] = value
    answer = http.post("/v1/worlds", json=body)
    assert answer.status_code == 422
    assert answer.headers["content-type"] == PROBLEM
    assert answer.json()["parameter"] == parameter


def test_a_missing_field_is_named_by_its_path(serve: Any) -> None:
    body = custom()
    del body["height"]["erosion"]["frequency"]
    answer = serve().post("/v1/worlds", json=body)
    assert (answer.status_code, answer.json()["parameter"]) == (422, "height.erosion.frequency")
    assert "missing" in answer.json()["detail"]


def test_whole_floats_are_ints(serve: Any) -> None:
    # JSON has one kind of number: 3.0 is an integer to JSON Schema, and to the server.
    body = custom(min_y=-256.0)
    body["height"] = {**body["height"], "erosion": {**body["height"]["erosion"], "octaves": 3.0}}
    answer = serve().post("/v1/worlds", json=body)
    assert answer.status_code == 201
    assert answer.json()["id"] == WorldConfig.from_json(custom()).digest()
    fraction = serve("b").post("/v1/worlds", json=custom(min_y=-256.5))
    assert (fraction.status_code, fraction.json()["parameter"]) == (422, "min_y")


@pytest.mark.parametrize(
    "body",
    [b"{not json", b"\xff\xfe", b"[" * 50_000, b'{"name": ' + b"7" * 5_000 + b"}", b"[]"],
    ids=["syntax", "not-utf8", "too-deep", "long-int", "not-an-object"],
)
def test_a_body_that_is_not_a_config_object_is_a_problem(serve: Any, body: bytes) -> None:
    answer = serve().post("/v1/worlds", content=body, headers={"content-type": JSON})
    assert (answer.status_code, answer.json()["parameter"]) == (422, "config")


def test_a_costly_config_is_refused(serve: Any) -> None:
    # Cell 2 x 2 x 2 puts eight times the default's lattice points under the same 3D octaves.
    body = custom(cell_width=2, cell_height=2)
    answer = serve().post("/v1/worlds", json=body)
    assert answer.status_code == 422
    assert answer.json()["type"] == "urn:worldgen:problem:config-too-costly"
    assert answer.json()["parameter"] == "cell_width"


def test_the_optional_sections_are_in_the_schema() -> None:
    schemas = config_schema()
    top = schemas["WorldConfig"]["properties"]
    for section in ("biomes", "rivers", "ores"):
        assert section not in schemas["WorldConfig"]["required"]
        assert {"type": "null"} in top[section]["anyOf"]
    band = schemas["OreBand"]["properties"]["threshold"]
    assert (band["minimum"], band["maximum"]) == (0.0, 1.0)


def test_ores_count_in_the_lattice_cost() -> None:
    config = presets.get("default@2")
    assert config.ores is not None
    without = dataclasses.replace(config, ores=None)
    assert lattice_octaves(config) == lattice_octaves(without) + 2 * config.ores.noise.octaves


def test_cost_limits_count_layers_and_octaves() -> None:
    config = presets.get("default@1")
    assert lattice_octaves(config) == 2 + 2 + 2 * 1  # overhangs, cheese, spaghetti twice
    check_cost(config)
    with pytest.raises(ConfigTooCostly) as layers:
        check_cost(config, CostLimits(noise_layers=6))
    assert layers.value.parameter == "caves.spaghetti"  # the seventh layer switched on
    with pytest.raises(ConfigTooCostly) as octaves:
        check_cost(config, CostLimits(total_octaves=17))
    assert octaves.value.parameter == "height.continentalness.octaves"  # the most octaves
    no_caves = dataclasses.replace(config, caves=dataclasses.replace(config.caves, enabled=False))
    assert lattice_octaves(no_caves) == 2


def test_bodies_over_the_limit_get_413(serve: Any) -> None:
    assert MAX_CONFIG_BYTES == 64 * 1024  # the limit docs/worlds.md states
    http = serve()
    big = json.dumps(custom(description="x" * 10)).encode() + b" " * MAX_CONFIG_BYTES
    declared = http.post("/v1/worlds", content=big, headers={"content-type": "application/json"})
    assert (declared.status_code, declared.headers["content-type"]) == (413, PROBLEM)

    def chunked() -> Iterator[bytes]:  # no Content-Length: counted while read
        for start in range(0, len(big), 4096):
            yield big[start : start + 4096]

    streamed = http.post("/v1/worlds", content=chunked(), headers={"content-type": JSON})
    assert streamed.status_code == 413
    fits = json.dumps(custom()).encode() + b" " * (MAX_CONFIG_BYTES - len(json.dumps(custom())))
    assert len(fits) == MAX_CONFIG_BYTES
    assert http.post("/v1/worlds", content=fits, headers={"content-type": JSON}).status_code == 201


@pytest.mark.parametrize("world_id", ["0" * 64, "nope", "A" * 64])
def test_an_unknown_world_is_a_404_problem(serve: Any, world_id: str) -> None:
    answer = serve().get(f"/v1/worlds/{world_id}")
    assert (answer.status_code, answer.headers["content-type"]) == (404, PROBLEM)
    assert answer.json()["type"] == "urn:worldgen:problem:unknown-world"


def test_posts_are_rate_limited_per_client(serve: Any) -> None:
    http = serve(worlds_post_burst=2, worlds_posts_per_minute=1)
    assert http.post("/v1/worlds", json=custom("one")).status_code == 201
    assert http.post("/v1/worlds", json=custom("two")).status_code == 201
    refused = http.post("/v1/worlds", json=custom("three"))
    assert (refused.status_code, refused.headers["content-type"]) == (429, PROBLEM)
    assert 1 <= int(refused.headers["retry-after"]) <= 60
    assert http.get("/v1/presets").status_code == 200  # reads are not limited


def test_rate_limiter_refills_at_its_rate() -> None:
    now = [0.0]
    limiter = RateLimiter(rate=0.5, burst=2, max_clients=2, clock=lambda: now[0])
    assert [limiter.take("a"), limiter.take("a")] == [0.0, 0.0]
    assert limiter.take("a") == pytest.approx(2.0)  # one token takes 1 / 0.5 seconds
    assert limiter.take("b") == 0.0  # another client has its own bucket
    now[0] = 1.0
    assert limiter.take("a") == pytest.approx(1.0)  # half a token so far
    now[0] = 2.0
    assert limiter.take("a") == 0.0
    limiter.take("c")  # a third client: the least recently seen ("b") is forgotten
    assert limiter.take("b") == 0.0
    assert limiter.take("b") == 0.0


def test_api_keys_guard_creation_only(serve: Any) -> None:
    http = serve(api_keys="first-key, second-key")
    missing = http.post("/v1/worlds", json=custom())
    assert (missing.status_code, missing.headers["content-type"]) == (401, PROBLEM)
    assert missing.headers["www-authenticate"] == "Bearer"
    assert "first-key" not in missing.text
    wrong = http.post("/v1/worlds", json=custom(), headers={"Authorization": "Bearer first"})
    assert wrong.status_code == 401
    basic = http.post("/v1/worlds", json=custom(), headers={"Authorization": "Basic second-key"})
    assert basic.status_code == 401
    good = http.post("/v1/worlds", json=custom(), headers={"Authorization": "Bearer second-key"})
    assert good.status_code == 201
    assert http.get(good.headers["location"]).status_code == 200  # reads stay open
    assert http.get(f"{world_url(42)}/chunks/0/0/0.rle").status_code == 200


def test_api_keys_are_secrets() -> None:
    settings = Settings(api_keys="k-123,k-456", warmup=False)
    assert [key.get_secret_value() for key in settings.api_keys] == ["k-123", "k-456"]
    assert "k-123" not in repr(settings)
    assert "k-456" not in str(settings.model_dump())


def test_the_least_recently_posted_world_is_evicted(serve: Any) -> None:
    http = serve(worlds_max=2)
    first, second, third = (http.post("/v1/worlds", json=custom(n)) for n in ("a", "b", "c"))
    assert [r.status_code for r in (first, second, third)] == [201, 201, 201]
    assert http.get(first.headers["location"]).status_code == 404
    assert http.get(second.headers["location"]).status_code == 200
    again = http.post("/v1/worlds", json=custom("a"))  # posted again: the same id, stored anew
    assert (again.status_code, again.json()["id"]) == (201, first.json()["id"])
    assert http.get(second.headers["location"]).status_code == 404  # now the oldest


def test_replicas_share_worlds_and_their_cap_through_redis(serve: Any, redis_url: str) -> None:
    one = serve("one", redis_url=redis_url, worlds_max=2)
    two = serve("two", redis_url=redis_url, worlds_max=2)
    a = one.post("/v1/worlds", json=custom("a"))
    assert two.get(a.headers["location"]).status_code == 200  # through Redis
    assert two.post("/v1/worlds", json=custom("a")).status_code == 200  # known fleet-wide
    b = two.post("/v1/worlds", json=custom("b"))
    c = one.post("/v1/worlds", json=custom("c"))
    assert (b.status_code, c.status_code) == (201, 201)
    # The fleet holds two: "a", the least recently posted, is gone from Redis and disk.
    three = serve("three", redis_url=redis_url, worlds_max=2)
    assert three.get(a.headers["location"]).status_code == 404
    assert three.get(b.headers["location"]).status_code == 200


@pytest.mark.anyio
async def test_registry_with_a_redis_index(redis_url: str, key_prefix: str) -> None:
    store = TieredStore(memory=MemoryStore())
    registry = WorldRegistry(store, RedisWorldIndex(redis_url, key_prefix=key_prefix), max_worlds=2)
    try:
        configs = [WorldConfig.from_json(custom(name)) for name in ("x", "y", "z")]
        created = [await registry.create(config) for config in configs]
        assert [c.new for c in created] == [True, True, True]
        assert created[2].evicted == (configs[0].digest(),)
        assert await registry.count() == 2
        assert await store.get(world_key(configs[0].digest())) is None
        assert (await registry.get(configs[1].digest())).config == configs[1]
    finally:
        await registry.close()
        await store.close()


@pytest.mark.anyio
async def test_a_damaged_stored_config_is_not_served() -> None:
    store = TieredStore(memory=MemoryStore())
    registry = WorldRegistry(store, MemoryWorldIndex())
    config = WorldConfig.from_json(custom())
    world_id = config.digest()
    other = WorldConfig.from_json(custom("other"))
    await registry.create(other)
    forged = await store.get(world_key(other.digest()))
    assert forged is not None
    await store.put(world_key(world_id), forged)  # another config under this id
    fresh = WorldRegistry(store, MemoryWorldIndex())
    with pytest.raises(LookupError):
        await fresh.get(world_id)
    assert await store.get(world_key(world_id)) is None  # deleted


def test_custom_worlds_are_cached_by_config() -> None:
    config = WorldConfig.from_json(custom())
    world = world_of(7, "default", config)
    assert world.digest == config.digest()
    assert world_of(7, "default", WorldConfig.from_json(custom())) is world  # an equal config
    assert world_of(8, "default", config) is not world
    with pytest.raises(InvalidArgumentValue) as both:
        world_of(7, "flat", config)
    assert both.value.parameter == "world"


def test_read_config_from_a_file(tmp_path: Path) -> None:
    path = tmp_path / "world.json"
    path.write_text(json.dumps(custom(min_y=-256.0)))
    assert read_config(path) == WorldConfig.from_json(custom())
    path.write_text("{")
    with pytest.raises(InvalidConfig) as broken:
        read_config(path)
    assert broken.value.parameter == "config"
    with pytest.raises(InvalidConfig):
        read_config(tmp_path / "missing.json")


# --- the schema ---------------------------------------------------------------------------


def validator() -> Any:
    document = {
        "$ref": "#/components/schemas/WorldConfig",
        "components": {"schemas": config_schema()},
    }
    return jsonschema_rs.validator_for(document)


@pytest.mark.parametrize("name", presets.names())
def test_every_preset_fits_the_schema(name: str) -> None:
    validator().validate(presets.get(name).to_json())


def _leaves(
    schemas: dict[str, Any], data: dict[str, Any], cls: str, path: str
) -> Iterator[tuple[str, dict[str, Any]]]:
    """Each numeric leaf with a range in the schema, with its path in ``data``."""
    for name, schema in schemas[cls]["properties"].items():
        if name not in data:
            continue
        where = f"{path}.{name}".lstrip(".")
        ref = schema.get("$ref", "")
        if ref and not ref.endswith("/Spline"):
            yield from _leaves(schemas, data[name], ref.rsplit("/", 1)[1], where)
        elif "maximum" in schema or "minimum" in schema:
            yield where, schema


def _preset_leaves() -> list[tuple[str, str, dict[str, Any]]]:
    """(preset, path, schema) of every ranged leaf, each path once, in the first preset that
    has it (the later presets have the optional sections)."""
    found: dict[str, tuple[str, str, dict[str, Any]]] = {}
    for name in presets.names():
        for path, schema in _leaves(
            config_schema(), presets.get(name).to_json(), "WorldConfig", ""
        ):
            found.setdefault(path, (name, path, schema))
    return list(found.values())


@pytest.mark.parametrize(("preset", "path", "schema"), _preset_leaves(), ids=lambda v: str(v)[:40])
def test_schema_ranges_are_the_validations(preset: str, path: str, schema: dict[str, Any]) -> None:
    # Just beyond either end of the documented range, validation refuses the field's range by
    # name; at the end itself it does not (a rule across fields still may).
    ends = [(schema[k], sign) for k, sign in (("maximum", 1), ("minimum", -1)) if k in schema]
    for end, sign in ends:
        step = 1 if schema["type"] == "integer" else max(1e-9, abs(end) * 1e-6)
        beyond = _refusal(_set(presets.get(preset).to_json(), path, end + sign * step))
        assert beyond is not None
        assert (beyond.parameter, "must be in [" in str(beyond)) == (path, True)
        at_end = _refusal(_set(presets.get(preset).to_json(), path, end))
        assert at_end is None or at_end.parameter != path or "must be in [" not in str(at_end)


def _refusal(data: dict[str, Any]) -> InvalidConfig | None:
    """The validation error of the config ``data``, or None if it is valid."""
    try:
        WorldConfig.from_json(data)
    except InvalidConfig as error:
        return error
    return None


def _set(data: dict[str, Any], path: str, value: object) -> dict[str, Any]:
    """A copy of ``data`` with the field at the dotted ``path`` set to ``value``."""
    data = copy.deepcopy(data)
    *parents, last = path.split(".")
    node = data
    for part in parents:
        node = node[part]
    node[last] = value
    return data


def test_info_says_the_limits(serve: Any) -> None:
    limits = serve(api_keys="k", worlds_max=7).get("/v1/info").json()["limits"]["worlds"]
    assert limits["max_worlds"] == 7
    assert limits["api_key_required"] is True
    assert limits["max_config_bytes"] == MAX_CONFIG_BYTES
    assert limits["cost"]["total_octaves"] == CostLimits().total_octaves


def test_the_contract_documents_the_config(serve: Any) -> None:
    document = serve().get("/openapi.json").json()
    post = document["paths"]["/v1/worlds"]["post"]
    assert post["requestBody"]["content"]["application/json"]["schema"] == {
        "$ref": "#/components/schemas/WorldConfig"
    }
    assert {"200", "201", "401", "413", "422", "429"} <= set(post["responses"])
    noise = document["components"]["schemas"]["NoiseLayer"]["properties"]
    assert (noise["octaves"]["minimum"], noise["octaves"]["maximum"]) == (0, 8)
    assert str(MAX_CONFIG_BYTES) in post["description"]


# --- world=<id> in place of preset ------------------------------------------------------------

FLAT_LIKE = {**presets.get("flat").to_json(), "name": "plain"}
"""The flat preset under another name: another digest (and ETags), the same terrain."""
WORLD_RESOURCES = {
    "chunk": "/chunks/0/-1/0.rle",
    "map": "/map.png?size=32",
    "tile": "/tiles/6/0/0.png",
    "column": "/lod/0/columns/0/0.json",
    "region": "/lod/1/columns/regions/0/0.json",
    "heights": "/lod/0/heights/0/0.bin",
    "lod chunk": "/lod/1/chunks/0/-1/0.rle",
}
"""Resources of each kind a world's URLs name (after the world's prefix); their bodies depend
on the terrain alone."""


@pytest.fixture
def flat_like(serve: Any) -> tuple[httpx.Client, str]:
    """A server, and the id of a world with the flat preset's terrain."""
    http = serve()
    created = http.post("/v1/worlds", json=FLAT_LIKE)
    assert created.status_code == 201
    return http, created.json()["id"]


@pytest.mark.parametrize("resource", WORLD_RESOURCES.values(), ids=list(WORLD_RESOURCES))
def test_a_world_id_serves_its_config(flat_like: tuple[httpx.Client, str], resource: str) -> None:
    http, world_id = flat_like
    custom_answer = http.get(world_url(5, world_id) + resource)
    preset_answer = http.get(world_url(5, "flat@1") + resource)
    assert (custom_answer.status_code, preset_answer.status_code) == (200, 200)
    assert custom_answer.content == preset_answer.content
    assert custom_answer.headers["etag"] != preset_answer.headers["etag"]  # the digest's in it
    assert custom_answer.headers["cache-control"] == "public, max-age=31536000, immutable"
    again = http.get(
        world_url(5, world_id) + resource,
        headers={"If-None-Match": custom_answer.headers["etag"]},
    )
    assert again.status_code == 304


@pytest.mark.parametrize("resource", WORLD_RESOURCES.values(), ids=list(WORLD_RESOURCES))
def test_a_world_id_is_checked(flat_like: tuple[httpx.Client, str], resource: str) -> None:
    http, world_id = flat_like
    unknown = http.get(world_url(5, "0" * 64) + resource)
    assert (unknown.status_code, unknown.headers["content-type"]) == (404, PROBLEM)
    assert unknown.json()["type"] == "urn:worldgen:problem:unknown-world"
    # The unversioned spelling of the same URL names the world in its query: world and preset
    # together are refused, not redirected.
    legacy = "/v1/worlds/5" + resource
    both = http.get(legacy + ("&" if "?" in legacy else "?") + f"world={world_id}&preset=flat")
    assert (both.status_code, both.json()["parameter"]) == (422, "world")


def test_the_tilejson_of_a_world(flat_like: tuple[httpx.Client, str]) -> None:
    http, world_id = flat_like
    document = http.get(f"/v1/worlds/5/tiles.json?world={world_id}").json()
    assert document["tiles"][0] == f"{world_url(5, world_id)}/tiles/{{z}}/{{x}}/{{y}}.png"
    assert document["name"] == "worldgen 5 (plain)"


def test_a_batch_of_a_world(flat_like: tuple[httpx.Client, str]) -> None:
    http, world_id = flat_like
    chunks = [[0, -1, 0], [1, 0, 0]]

    def payloads(body: dict[str, Any]) -> list[bytes]:
        answer = http.post("/v1/worlds/5/batch", json={"format": "rle", "chunks": chunks, **body})
        assert answer.status_code == 200
        frames = list(read_frames([answer.content]))
        assert all(frame.header.get("status", 200) == 200 for frame in frames)
        ordered = sorted((f.header["chunk"], f.payload) for f in frames if not f.is_end)
        return [payload for _, payload in ordered]

    assert payloads({"world": world_id}) == payloads({"preset": "flat"})
    unknown = http.post("/v1/worlds/5/batch", json={"world": "f" * 64, "chunks": chunks})
    assert (unknown.status_code, unknown.json()["type"]) == (
        404,
        "urn:worldgen:problem:unknown-world",
    )
    both = http.post(
        "/v1/worlds/5/batch", json={"world": world_id, "preset": "flat", "chunks": chunks}
    )
    assert (both.status_code, both.json()["parameter"]) == (422, "world")


# --- the command line: --config FILE ----------------------------------------------------------


@pytest.fixture
def config_file(tmp_path: Path) -> Path:
    """The flat-like config as a JSON file."""
    path = tmp_path / "plain.json"
    path.write_text(json.dumps(FLAT_LIKE))
    return path


@pytest.mark.parametrize(
    "command",
    [
        ("chunk", "5", "0", "-1", "0", "--format", "rle"),
        ("chunk", "5", "0", "-1", "0", "--format", "glb", "--lod", "1"),
        ("map", "5", "--x", "0", "--z", "0", "--size", "16"),
    ],
    ids=["chunk", "lod-chunk", "map"],
)
def test_the_cli_takes_a_config_file(
    tmp_path: Path, config_file: Path, command: tuple[str, ...]
) -> None:
    outputs = []
    for world in (("--config", str(config_file)), ("--preset", "flat")):
        output = tmp_path / f"out-{world[0]}"
        assert cli.main([*command, *world, "-o", str(output)]) == 0
        outputs.append(output.read_bytes())
    assert outputs[0] == outputs[1]


def test_the_cli_takes_a_config_or_a_preset(
    config_file: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as both:
        cli.main(["map", "1", "--x", "0", "--z", "0", "--size", "8", "-o", "x.png",
                  "--preset", "flat", "--config", str(config_file)])  # fmt: skip
    assert both.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err
    config_file.write_text("{}")
    status = cli.main(
        ["chunk", "1", "0", "0", "0", "--format", "rle", "--config", str(config_file)]
    )
    assert status == 2
    assert "name: is required and missing" in capsys.readouterr().err


def test_pregen_with_a_config_fills_the_worlds_cache(serve: Any, config_file: Path) -> None:
    # Pre-generated with --config, served for world=<id> from the same disk cache: one key.
    store = config_file.parent / "a"
    args = ["pregen", "5", "--center", "0,0", "--radius", "0", "--y-range=-1:0"]
    assert cli.main([*args, "--format", "rle", "--config", str(config_file), "--store",
                     f"disk:{store}"]) == 0  # fmt: skip
    http = serve("a")  # its cache directory is the store
    world_id = http.post("/v1/worlds", json=FLAT_LIKE).json()["id"]
    url = f"{world_url(5, world_id)}/chunks/0/-1/0.rle"
    answer = http.get(url, headers={"Accept-Encoding": "identity"})  # as pregen stores them
    assert (answer.status_code, answer.headers["x-cache"]) == (200, "disk")


def test_a_creation_the_fleet_cannot_record_is_a_503(serve: Any) -> None:
    # No Redis answers: the index cannot bound the worlds, so none is created (reads go on).
    http = serve(redis_url="redis://127.0.0.1:1/0")
    refused = http.post("/v1/worlds", json=custom())
    assert (refused.status_code, refused.headers["content-type"]) == (503, PROBLEM)
    assert "127.0.0.1:1" not in refused.text  # the operator's log names the tier, not this
    assert http.get("/v1/worlds/" + "0" * 64).status_code == 404
