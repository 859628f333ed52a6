"""Custom worlds: client-supplied ``WorldConfig`` s, stored by digest in the store tiers.

A world id is the config's digest (``WorldConfig.digest()``, SHA-256 of its canonical JSON, 64
lowercase hex digits), so the same config always gets the same id, on every replica, and an id
names its config for ever. The registry keeps:

- **The configs** in the store tiers, under ``wg:world:<id>``: the canonical JSON bytes, whose
  SHA-256 is the id (checked on every read, so a damaged or forged entry is never served). The
  tiers are the chunks' (memory, disk, Redis, PostgreSQL), so every replica behind a load
  balancer finds a world created on another through Redis, and a restarted server through its
  disk cache.
- **An index** of the ids in the order they were last created (posted), which bounds the
  number of stored configs: past ``max_worlds`` the least recently posted worlds are evicted
  (their configs deleted from the tiers this process reaches). With Redis the index is a sorted
  set shared by the fleet (:class:`RedisWorldIndex`, one atomic script per creation); without
  it, an in-process one (:class:`MemoryWorldIndex`), so the bound holds per process.

Eviction is safe because ids are digests: posting an evicted config again gives the same id
back, and the chunks cached under it are still valid (their keys hold the digest). Until then
its URLs answer 404. A replica may go on serving an evicted config out of its own memory tier
until that tier drops it: the config is immutable, so what it serves is still right. The
tiers are caches and bound themselves too (memory LRU, disk size limit, Redis TTL or
``maxmemory``): a config may leave them before the cap evicts it, with the same remedy.

Cost: a config whose generation would cost more than the limits of
:mod:`worldgen.service.cost` allow is refused with ``ConfigTooCostly`` (an ``InvalidConfig``
naming the field), see :func:`~worldgen.service.cost.check_cost`.

The JSON schema of a config (:func:`config_schema`) is generated from the config classes: the
structure from their fields and types, every range from their own validation (each leaf is
probed with a value of the wrong type, and the range the validation states is read back), so
the documented ranges are the enforced ones.
"""

from __future__ import annotations

import asyncio
import collections
import dataclasses
import functools
import hashlib
import json
import os
import re
import types
import typing
from collections.abc import Awaitable, Iterator
from pathlib import Path
from typing import Any, Protocol, TypeVar

import redis.asyncio
import redis.exceptions
from redis.asyncio.retry import Retry
from redis.backoff import NoBackoff

from worldgen.errors import (
    InvalidConfig,
    StoreError,
    UnknownWorld,
)
from worldgen.service.cost import check_cost
from worldgen.service.keys import KEY_NAMESPACE
from worldgen.service.work import WorkBoard
from worldgen.store.base import StoredValue
from worldgen.store.tiered import TieredStore
from worldgen.store.urls import redact, scrub
from worldgen.terrain import presets
from worldgen.terrain.config import (
    CHUNK_SIZES,
    MAX_SPLINE_POINTS,
    WORLD_Y_MAX,
    WORLD_Y_MIN,
    Spline,
    WorldConfig,
)

T = TypeVar("T")

WORLD_ID = re.compile(r"[0-9a-f]{64}")
"""A world id: a config digest, SHA-256 as 64 lowercase hex digits."""
CONFIG_MEDIA_TYPE = "application/json"
DEFAULT_MAX_WORLDS = 10_000
"""Configs stored at most: a config is ~2 KB of JSON, so 10,000 hold ~20 MB in each tier."""
PARSED_CACHE_SIZE = 256
"""Parsed configs kept per registry, so a chunk request of a known world parses nothing."""

INDEX_TIMEOUT_SECONDS = 0.5
"""Seconds a Redis index call may take (connect, pool and reply together): a creation is rare
and may wait longer than a chunk read, but not hang."""


def parse_config(data: object) -> WorldConfig:
    """A validated, affordable config from parsed JSON; ``InvalidConfig`` names the field.

    JSON has one kind of number, so a whole float where an int is expected (``"octaves":
    2.0``, as JSON Schema's ``integer`` allows) is read as that int (the digest is the same).
    """
    config = WorldConfig.from_json(_whole_numbers(data, WorldConfig))
    check_cost(config)
    return config


def read_config(path: str | os.PathLike[str]) -> WorldConfig:
    """The config in the JSON file ``path`` (as ``/v1/presets/{name}`` or ``GET
    /v1/worlds/{id}`` answer it), validated; for the command line, so without the service's
    cost limits. ``InvalidConfig`` (parameter ``config``) if it cannot be read as JSON."""
    try:
        data = json.loads(Path(path).read_bytes())
    except (OSError, ValueError, RecursionError) as error:
        message = f"config: cannot read {path} as JSON ({error})"
        raise InvalidConfig(message, parameter="config") from None
    return WorldConfig.from_json(_whole_numbers(data, WorldConfig))


def _whole_numbers(data: object, cls: type) -> object:
    """``data`` (a config class's JSON) with whole floats in its int fields made ints."""
    if not isinstance(data, dict):
        return data
    hints = typing.get_type_hints(cls)
    fields = {f.name for f in dataclasses.fields(cls)}
    result = dict(data)
    for name, value in data.items():
        if name not in fields:
            continue  # from_json names it
        hint = hints[name]
        nested = _dataclass_of(hint)
        if nested is not None and nested is not Spline:
            result[name] = _whole_numbers(value, nested)
        elif hint is int and isinstance(value, float) and value.is_integer():
            result[name] = int(value)
        elif typing.get_origin(hint) is tuple and isinstance(value, list):
            items = _dataclass_of(typing.get_args(hint)[0])
            if items is not None and items is not Spline:
                result[name] = [_whole_numbers(item, items) for item in value]
    return result


# --- the schema -------------------------------------------------------------------------------

_PROBE = "?"
"""A value of no config field's type: validation answers it with the field's allowed range."""
_RANGE = re.compile(r"must be (?:an int|a number) in \[([^,\]]+), ([^\]]+)\]")
_CHOICES = re.compile(r"must be one of \(([^)]*)\)")
_NAMES = re.compile(r"must be one of (.+), got ")
_LENGTH = re.compile(r"must be a string of (?:(\d+) to )?(?:at most )?(\d+) characters")
_DEPENDENT = "A bound left out here depends on other fields (the 422 problem states it)."
_CROSS_FIELD = (
    "The server checks rules across fields as well (min_y < max_y, the surface between them, "
    "spline y ranges, the cost limits); a 422 problem names the field."
)


def config_schema() -> dict[str, dict[str, Any]]:
    """JSON schemas of ``WorldConfig`` and the classes it nests, by class name (OpenAPI
    components, referring to each other as ``#/components/schemas/<name>``)."""
    return _schemas()


@functools.cache
def _schemas() -> dict[str, dict[str, Any]]:
    schemas: dict[str, dict[str, Any]] = {}
    _describe(WorldConfig, schemas)
    ranges: dict[tuple[str, str], dict[str, Any]] = {}
    for base in _probe_bases():
        _probe_ranges(base, WorldConfig, "", ranges)
    for (cls_name, field_name), keywords in ranges.items():
        schemas[cls_name]["properties"][field_name].update(keywords)
    schemas[WorldConfig.__name__]["description"] += " " + _CROSS_FIELD
    return schemas


def _probe_bases() -> Iterator[dict[str, Any]]:
    """The configs whose fields are probed: every preset, and each stretched to the whole
    vertical range at the smallest chunk size, so that bounds which depend on other fields
    (``min_y``'s on ``chunk_size``, ``sea_level``'s on both ends) are seen to vary."""
    for name in presets.names():
        data = presets.get(name).to_json()
        yield data
        widest = {**data, "min_y": WORLD_Y_MIN, "max_y": WORLD_Y_MAX, "chunk_size": CHUNK_SIZES[0]}
        try:
            WorldConfig.from_json(widest)
        except InvalidConfig:
            continue
        yield widest


def _describe(cls: type, schemas: dict[str, dict[str, Any]]) -> None:
    """Add the schema of dataclass ``cls`` (and of those it nests) to ``schemas``."""
    if cls.__name__ in schemas:
        return
    hints = typing.get_type_hints(cls)
    properties: dict[str, Any] = {}
    required = []
    schemas[cls.__name__] = {}  # placeholder: a class may nest itself through others
    for f in dataclasses.fields(cls):
        properties[f.name] = _type_schema(hints[f.name], schemas)
        if f.default is not dataclasses.MISSING:
            properties[f.name]["default"] = _plain(f.default)
        elif f.default_factory is not dataclasses.MISSING:
            properties[f.name]["default"] = _plain(f.default_factory())
        else:
            required.append(f.name)
    doc = (cls.__doc__ or "").strip().split("\n\n")[0]
    schemas[cls.__name__] = {
        "type": "object",
        "description": " ".join(doc.split()),
        "properties": properties,
        "required": required,
        "additionalProperties": False,
    }


def _type_schema(hint: object, schemas: dict[str, dict[str, Any]]) -> dict[str, Any]:
    origin = typing.get_origin(hint)
    if hint is Spline:
        _describe_spline(schemas)
        return {"$ref": f"#/components/schemas/{Spline.__name__}"}
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        _describe(hint, schemas)
        return {"$ref": f"#/components/schemas/{hint.__name__}"}
    if origin in (types.UnionType, typing.Union):
        options = [arg for arg in typing.get_args(hint) if arg is not type(None)]
        schema = _type_schema(options[0], schemas) if len(options) == 1 else {}
        return {"anyOf": [schema, {"type": "null"}]}
    if origin is tuple:
        args = typing.get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            return {"type": "array", "items": _type_schema(args[0], schemas)}
        items = [_type_schema(arg, schemas) for arg in args]
        return {"type": "array", "prefixItems": items, "minItems": len(args), "maxItems": len(args)}
    simple = {bool: "boolean", int: "integer", float: "number", str: "string"}
    if hint in simple:
        return {"type": simple[hint]}
    raise TypeError(f"no JSON schema for the config field type {hint!r}")


def _describe_spline(schemas: dict[str, dict[str, Any]]) -> None:
    """A spline in JSON is ``{"points": [[x, y], ...]}`` (``WorldConfig.to_json``)."""
    if Spline.__name__ in schemas:
        return
    number = _probe_spline_number()
    pair = {"type": "array", "prefixItems": [number, number], "minItems": 2, "maxItems": 2}
    schemas[Spline.__name__] = {
        "type": "object",
        "description": "A piecewise-linear map from a noise value to a height or factor: "
        "[x, y] pairs with strictly increasing x.",
        "properties": {
            "points": {"type": "array", "items": pair, "minItems": 1, "maxItems": MAX_SPLINE_POINTS}
        },
        "required": ["points"],
        "additionalProperties": False,
    }


def _probe(data: dict[str, Any], path: str, value: object) -> InvalidConfig | None:
    """The validation error of the config ``data`` with the field at ``path`` set to
    ``value``, if it names that field; else None."""
    probe = json.loads(json.dumps(data))
    *parents, last = re.split(r"\.|\[(\d+)\]", path)
    target = probe
    for part in filter(None, parents):
        target = target[int(part)] if part.isdigit() else target[part]
    target[int(last) if last.isdigit() else last] = value
    try:
        WorldConfig.from_json(probe)
    except InvalidConfig as error:
        return error if error.parameter == path else None
    return None


def _probe_ranges(
    data: dict[str, Any], cls: type, path: str, ranges: dict[tuple[str, str], dict[str, Any]]
) -> None:
    """Read back each leaf field's allowed range from the validation of ``cls`` at ``path``
    of the preset ``data``. A bound that differs between the probed configs depends on other
    fields (``max_y`` on ``min_y``, ...): it is left out, so the schema never refuses what
    the validation allows."""
    hints = typing.get_type_hints(cls)
    node = _node(data, path)
    if not isinstance(node, dict):
        return
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        field_path = f"{path}.{f.name}".lstrip(".")
        if f.name not in node:
            continue
        nested = _dataclass_of(hint)
        if nested is Spline or hint in (bool,):
            continue
        if nested is not None:
            _probe_ranges(data, nested, field_path, ranges)
            continue
        if hint not in (int, float, str):
            continue
        error = _probe(data, field_path, _PROBE if hint is not str else 0)
        if error is None:
            continue
        keywords = _keywords(str(error), hint)
        known = ranges.setdefault((cls.__name__, f.name), keywords)
        for bound in ("minimum", "maximum"):
            if bound in known and known[bound] != keywords.get(bound):
                del known[bound]  # it depends on other fields: the 422 states it
                known["description"] = _DEPENDENT


def _keywords(message: str, hint: object) -> dict[str, Any]:
    """JSON schema keywords for the range a validation message states."""
    number = int if hint is int else float
    if match := _RANGE.search(message):
        return {"minimum": number(match[1]), "maximum": number(match[2])}
    if match := _CHOICES.search(message):
        return {"enum": [int(item) for item in match[1].split(",") if item.strip()]}
    if match := _NAMES.search(message):
        return {"enum": [item.strip() for item in match[1].split(",")]}
    if match := _LENGTH.search(message):
        return {"minLength": int(match[1] or 0), "maxLength": int(match[2])}
    return {}


def _probe_spline_number() -> dict[str, Any]:
    data = presets.get(presets.names()[0]).to_json()
    path = "height.continent.points[0].x"
    probe = json.loads(json.dumps(data))
    probe["height"]["continent"]["points"][0][0] = _PROBE
    try:
        WorldConfig.from_json(probe)
    except InvalidConfig as error:
        if error.parameter == path:
            return {"type": "number", **_keywords(str(error), float)}
    return {"type": "number"}


def _node(data: object, path: str) -> object:
    for part in filter(None, path.split(".")):
        if not isinstance(data, dict) or part not in data:
            return None
        data = data[part]
    return data


def _dataclass_of(hint: object) -> type | None:
    """The config class a field holds (also inside ``X | None``), or None for a plain value."""
    if typing.get_origin(hint) in (types.UnionType, typing.Union):
        options = [arg for arg in typing.get_args(hint) if arg is not type(None)]
        hint = options[0] if len(options) == 1 else None
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return hint
    return None


def _plain(value: object) -> object:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, tuple):
        return [_plain(item) for item in value]
    return value


# --- the index --------------------------------------------------------------------------------


class WorldIndex(Protocol):
    """The ids of the stored worlds, least recently posted first, bounded."""

    async def add(self, world_id: str, limit: int) -> list[str]:
        """Record ``world_id`` as the most recently posted; return the ids evicted to keep at
        most ``limit`` (never ``world_id`` itself)."""
        ...

    async def count(self) -> int:
        """How many ids the index holds."""
        ...

    async def close(self) -> None:
        """Release connections."""
        ...


class MemoryWorldIndex:
    """An in-process index (one per process; without Redis the cap holds per process)."""

    def __init__(self) -> None:
        self._ids: collections.OrderedDict[str, None] = collections.OrderedDict()

    async def add(self, world_id: str, limit: int) -> list[str]:
        """See :meth:`WorldIndex.add`."""
        self._ids[world_id] = None
        self._ids.move_to_end(world_id)
        evicted = []
        while len(self._ids) > max(1, limit):
            evicted.append(self._ids.popitem(last=False)[0])
        return evicted

    async def count(self) -> int:
        """See :meth:`WorldIndex.count`."""
        return len(self._ids)

    async def close(self) -> None:
        """Nothing to release."""


_ADD_SCRIPT = """
local order = redis.call('INCR', KEYS[2])
redis.call('ZADD', KEYS[1], order, ARGV[1])
local excess = redis.call('ZCARD', KEYS[1]) - tonumber(ARGV[2])
if excess > 0 then
  return redis.call('ZPOPMIN', KEYS[1], excess)
end
return {}
"""
"""Add an id as the newest (a counter orders them: clocks of replicas differ) and pop the
oldest beyond the limit, atomically: two replicas creating at once never overshoot the cap."""


class RedisWorldIndex:
    """The fleet's index: a sorted set ``<prefix>wg:worlds`` in Redis ordered by a counter
    ``<prefix>wg:worlds:order``; one atomic script per creation. Failures are ``StoreError``
    (a creation is refused, 503, rather than left unbounded)."""

    def __init__(self, url: str, *, key_prefix: str = "") -> None:
        self.url = redact(url)
        self._secret_url = url
        self._keys = [
            f"{key_prefix}{KEY_NAMESPACE}:worlds",
            f"{key_prefix}{KEY_NAMESPACE}:worlds:order",
        ]
        self._client = redis.asyncio.Redis.from_url(
            url,
            socket_timeout=INDEX_TIMEOUT_SECONDS,
            socket_connect_timeout=INDEX_TIMEOUT_SECONDS,
            retry=Retry(NoBackoff(), retries=0),
        )

    async def add(self, world_id: str, limit: int) -> list[str]:
        """See :meth:`WorldIndex.add`."""
        popped = await self._call(
            self._client.eval(_ADD_SCRIPT, 2, *self._keys, world_id, max(1, limit))
        )
        members = popped[::2]  # ZPOPMIN answers member, score, member, score, ...
        return [m.decode() if isinstance(m, bytes) else str(m) for m in members]

    async def count(self) -> int:
        """See :meth:`WorldIndex.count`."""
        return int(await self._call(self._client.zcard(self._keys[0])))

    async def close(self) -> None:
        """Close the client and its connections."""
        await self._client.aclose()

    async def _call(self, command: Awaitable[T]) -> T:
        try:
            async with asyncio.timeout(3 * INDEX_TIMEOUT_SECONDS):
                return await command
        except (redis.exceptions.RedisError, OSError, TimeoutError) as error:
            detail = scrub(repr(error), self._secret_url)
            raise StoreError(f"world index {self.url}: {detail}") from error


# --- the registry -----------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class StoredWorld:
    """A world's config as stored: its id, the canonical JSON bytes and the parsed config."""

    world_id: str
    body: bytes
    config: WorldConfig

    @property
    def etag(self) -> str:
        """The strong ETag of ``body``: its SHA-256, which is the id."""
        return f'"{self.world_id}"'


@dataclasses.dataclass(frozen=True)
class Created:
    """The answer to a creation: the world, and whether it was new (else already stored)."""

    world: StoredWorld
    new: bool
    evicted: tuple[str, ...] = ()


def world_key(world_id: str) -> str:
    """The store key of a world's config: ``wg:world:<id>`` (apart from every chunk key,
    whose second field is ``v<version>``)."""
    return f"{KEY_NAMESPACE}:world:{world_id}"


def check_world_id(world_id: object) -> str:
    """``world_id`` if it is a well-formed id; otherwise ``UnknownWorld`` (no such world)."""
    if not isinstance(world_id, str) or not WORLD_ID.fullmatch(world_id):
        raise UnknownWorld(
            f"unknown world {str(world_id)[:80]!r}: a world id is the 64 hex digits of a "
            "config digest, as POST /v1/worlds answers",
            parameter="world",
        )
    return world_id


class WorldRegistry:
    """Create and look up custom worlds (see the module docstring).

    Parameters
    ----------
    store : TieredStore
        The service's tiers (configs live beside the chunks).
    index : WorldIndex
        Bounds the stored configs; :class:`RedisWorldIndex` for a fleet.
    max_worlds : int
        Stored configs at most; the least recently posted are evicted beyond it.
    """

    def __init__(
        self, store: TieredStore, index: WorldIndex, *, max_worlds: int = DEFAULT_MAX_WORLDS
    ) -> None:
        if max_worlds < 1:
            raise ValueError(f"max_worlds must be at least 1, got {max_worlds}")
        self.store = store
        self.index = index
        self.max_worlds = max_worlds
        self._parsed: collections.OrderedDict[str, StoredWorld] = collections.OrderedDict()
        self._lookups = WorkBoard()

    async def create(self, config: WorldConfig) -> Created:
        """Store ``config`` (validated; see :func:`parse_config`) and index it as the most
        recently posted, evicting the least recently posted beyond the cap.

        Raises ``StoreError`` when the index cannot be updated, or when no tier, or no shared
        tier where there is one, stored the config (other replicas would not know it).
        """
        body = config.canonical_json().encode()
        world = StoredWorld(hashlib.sha256(body).hexdigest(), body, config)
        key = world_key(world.world_id)
        existing = await self.store.get(key)
        evicted = await self.index.add(world.world_id, self.max_worlds)
        # Written every time, not only when new: a tier may have dropped it (another
        # replica's eviction, a TTL) while a faster one still holds it.
        failed = await self.store.put_through(key, StoredValue(body, CONFIG_MEDIA_TYPE, world.etag))
        shared = {"redis", "postgres"} & set(self.store.tier_names)
        if len(failed) == len(self.store.tier_names) or (shared and shared <= set(failed)):
            raise StoreError(f"world {world.world_id}: no tier stored its config")
        for gone in evicted:
            self._parsed.pop(gone, None)
            await self.store.delete(world_key(gone))
        self._remember(world)
        return Created(world, existing is None, tuple(evicted))

    async def get(self, world_id: object) -> StoredWorld:
        """The stored world ``world_id``; ``UnknownWorld`` if there is none."""
        world_id = check_world_id(world_id)
        found = self._parsed.get(world_id)
        if found is not None:
            self._parsed.move_to_end(world_id)
            return found
        # Concurrent first requests of one world read it once (a Redis round trip, a parse).
        world = await self._lookups.share(world_key(world_id), lambda _: self._read(world_id))
        if world is None:
            raise UnknownWorld(
                f"unknown world {world_id}: never created here, or evicted (POST its config "
                "to /v1/worlds again: the id stays the same)",
                parameter="world",
            )
        self._remember(world)
        return world

    async def count(self) -> int:
        """How many worlds the index holds."""
        return await self.index.count()

    async def _read(self, world_id: str) -> StoredWorld | None:
        """The world stored under ``world_id``, or None (absent, or not its config: a
        damaged entry is deleted)."""
        cached = self._parsed.get(world_id)
        if cached is not None:
            return cached
        value = await self.store.get(world_key(world_id))
        if value is None:
            return None
        if hashlib.sha256(value.data).hexdigest() != world_id:
            await self.store.delete(world_key(world_id))
            return None
        config = WorldConfig.from_json(json.loads(value.data))
        return StoredWorld(world_id, value.data, config)

    def _remember(self, world: StoredWorld) -> None:
        self._parsed[world.world_id] = world
        self._parsed.move_to_end(world.world_id)
        while len(self._parsed) > PARSED_CACHE_SIZE:
            self._parsed.popitem(last=False)

    async def close(self) -> None:
        """Close the index (the store belongs to the chunk service)."""
        await self.index.close()
