"""``POST /v1/worlds`` (create a custom world from a ``WorldConfig``) and ``GET
/v1/worlds/{world_id}`` (its stored config), over ``worldgen.service.worlds``.

Creating a world is the one write a client can make, so a POST passes, in order:

1. **The API key** (``WORLDGEN_API_KEYS``): when keys are set, ``Authorization: Bearer <key>``
   must carry one of them, compared in constant time; else 401, after a token of the client's
   address is spent (429 once they are gone), so guessing keys is rate limited too. Reads stay
   open.
2. **The media type**: ``application/json`` (or ``application/*+json``), with any parameters;
   else 415. A browser sends a cross-origin POST without asking CORS first only as
   ``text/plain``, form data or multipart, so no page a visitor opens can create worlds.
3. **The body size**: at most :data:`MAX_CONFIG_BYTES`; a larger ``Content-Length`` is refused
   before anything is read, and a body without one is read only up to the bound; else 413.
4. **Validation and cost**: the config as ``WorldConfig.from_json`` validates it, then the cost
   limits (``worldgen.service.cost.COST_LIMITS``); else 422 naming the field's path.
5. **The rate limit**: per client (its API key, else its address: the peer's, or the one a
   trusted proxy forwards, ``WORLDGEN_TRUSTED_PROXIES``), a token bucket
   (``worlds_posts_per_minute``, ``worlds_post_burst``), fleet-wide through Redis when there is
   one (:class:`app.ratelimit.SharedRateLimiter`); else 429 with ``Retry-After``. Refusals of
   steps 2 to 4 spend no token: a client's mistakes do not use up its budget.
6. **The cap** on stored configs (``worlds_max``): the least recently posted are evicted.

A new world answers 201, a config already stored 200 (the same body: the id is its digest,
so posting it again is harmless and refreshes its place against eviction); both carry the
world's URL in ``Location`` and its ETag.
"""

from __future__ import annotations

import dataclasses
import hashlib
import hmac
import json
import math
import re
from typing import Annotated, Any

from fastapi import APIRouter, Depends, FastAPI, Path, Request, Response
from fastapi.responses import JSONResponse

from app import urls
from app.dependencies import get_settings
from app.errors import PROBLEM_RESPONSE, problem_response
from app.negotiation import none_match
from app.ratelimit import SharedRateLimiter
from app.responses import IMMUTABLE, head_or_get
from app.routing import StrictQueryRoute, add_get_and_head
from app.settings import Settings
from app.world_ref import PresetQuery, WorldQuery, resolve
from worldgen.errors import InvalidArgumentType, InvalidArgumentValue, InvalidConfig
from worldgen.noise import check_seed
from worldgen.service.cost import COST_LIMITS
from worldgen.service.worlds import (
    CONFIG_MEDIA_TYPE,
    WORLD_ID,
    MemoryWorldIndex,
    RedisWorldIndex,
    StoredWorld,
    WorldIndex,
    WorldRegistry,
    check_world_id,
    config_schema,
    parse_config,
)
from worldgen.store.tiered import TieredStore
from worldgen.terrain import presets
from worldgen.terrain.lod import FACES, MAX_LOD

router = APIRouter(tags=["worlds"], route_class=StrictQueryRoute)

MAX_CONFIG_BYTES = 64 * 1024
"""Largest config body: the default preset's JSON is ~1.7 KB, a config with every optional
section a few KB; 64 KiB leaves room for long spline tables and nothing more."""
WORLDS_PATH = "/v1/worlds"
WORLD_PATH = "/v1/worlds/{world_id}"
SECURITY_SCHEME = "apiKey"
LIMITER_KEY_PREFIX = "wg:ratelimit:worlds:"
"""Prefix of the limiter's Redis buckets (after ``WORLDGEN_REDIS_KEY_PREFIX``)."""
_JSON_MEDIA_TYPE = re.compile(r"application/(?:json|[a-z0-9!#$&^_.-]+\+json)", re.ASCII)
"""The media types a config may be posted as (parameters such as ``charset`` aside)."""


async def get_registry(request: Request) -> WorldRegistry:
    """The world registry of this process."""
    registry: WorldRegistry = request.app.state.worlds
    return registry


async def get_limiter(request: Request) -> SharedRateLimiter:
    """The POST rate limiter (made at start-up, :func:`build_limiter`)."""
    limiter: SharedRateLimiter = request.app.state.world_limiter
    return limiter


_SEED = re.compile(r"-?[0-9]{1,20}", re.ASCII)
"""A seed as a descriptor's path spells it (the range is checked after)."""


def build_registry(settings: Settings, store: TieredStore) -> WorldRegistry:
    """The registry over the service's tiers, its index in Redis when there is one."""
    index: WorldIndex = MemoryWorldIndex()
    if settings.redis_url is not None:
        index = RedisWorldIndex(
            settings.redis_url.get_secret_value(), key_prefix=settings.redis_key_prefix
        )
    return WorldRegistry(store, index, max_worlds=settings.worlds_max)


def build_limiter(settings: Settings) -> SharedRateLimiter:
    """The POST rate limiter: its buckets in Redis when there is one (fleet-wide)."""
    return SharedRateLimiter(
        settings.worlds_posts_per_minute / 60.0,
        settings.worlds_post_burst,
        redis_url=settings.redis_url.get_secret_value() if settings.redis_url else None,
        key_prefix=f"{settings.redis_key_prefix}{LIMITER_KEY_PREFIX}",
    )


def _presented_key(request: Request) -> str | None:
    scheme, _, credentials = request.headers.get("authorization", "").partition(" ")
    if scheme.lower() != "bearer" or not credentials.strip():
        return None
    return credentials.strip()


def _key_matches(presented: str, settings: Settings) -> bool:
    """Whether ``presented`` is one of the keys: every key is compared (no early exit), as
    SHA-256 digests (equal lengths), with ``hmac.compare_digest``."""
    wanted = hashlib.sha256(presented.encode()).digest()
    matches = [
        hmac.compare_digest(wanted, hashlib.sha256(key.get_secret_value().encode()).digest())
        for key in settings.api_keys
    ]
    return any(matches)


def _is_json(content_type: str | None) -> bool:
    """Whether a Content-Type header names JSON (``application/json``, ``application/*+json``)."""
    media_type = (content_type or "").partition(";")[0].strip().lower()
    return _JSON_MEDIA_TYPE.fullmatch(media_type) is not None


def _client(request: Request, key: str | None) -> str:
    """Whom the rate limit counts: the key (by digest, never the key itself), else the peer."""
    if key is not None:
        return "key:" + hashlib.sha256(key.encode()).hexdigest()[:32]
    return "addr:" + (request.client.host if request.client else "unknown")


async def _read_body(request: Request) -> bytes | None:
    """The body, or None if it is larger than ``MAX_CONFIG_BYTES`` (then not read on)."""
    declared = request.headers.get("content-length")
    if declared is not None and (not declared.isdigit() or int(declared) > MAX_CONFIG_BYTES):
        return None
    body = bytearray()
    async for part in request.stream():
        body += part
        if len(body) > MAX_CONFIG_BYTES:
            return None
    return bytes(body)


def _world_document(world: StoredWorld) -> dict[str, Any]:
    url = f"{WORLDS_PATH}/{world.world_id}"
    return {
        "id": world.world_id,
        "name": world.config.name,
        "url": url,
        "chunks": urls.world_templates()["chunk"].replace("{+world}", world.world_id),
        "descriptor": urls.DESCRIPTOR.replace("{?preset,world}", f"?world={world.world_id}"),
    }


CREATED_SCHEMA: dict[str, Any] = {
    "type": "object",
    "properties": {
        "id": {"type": "string", "description": "The world id: the config's digest."},
        "name": {"type": "string", "description": "The config's name."},
        "url": {"type": "string", "description": "Where its config is (GET)."},
        "chunks": {"type": "string", "description": "Its chunk URLs' template."},
        "descriptor": {
            "type": "string",
            "description": "The template of its descriptors (one per seed): every template.",
        },
    },
    "required": ["id", "name", "url", "chunks", "descriptor"],
}
_CREATED_HEADERS = {
    "Location": {"description": "The world's URL.", "schema": {"type": "string"}},
    "ETag": {"description": "The config's ETag (its digest).", "schema": {"type": "string"}},
}
_COST = (
    f"at most {COST_LIMITS.noise_layers} noise layers switched on, "
    f"{COST_LIMITS.total_octaves} octaves over all layers, "
    f"{COST_LIMITS.lattice_octaves:g} 3D octaves per 4x4x4 blocks (overhangs, caves and "
    "ores, spaghetti and ores twice, times the lattice points per 4x4x4 cell), and at most "
    f"{COST_LIMITS.ratio:g} times default@2's work per chunk, per map tile pixel, per map "
    "pixel and per height tile, counted in units of one 3D noise octave at one point: the "
    "lattice points a chunk evaluates times its 3D octaves, its voxels, the cells its surface "
    "crosses (overhang amplitude and frequency, cave frequencies), its tree candidates; the "
    "lattice levels a top-surface scan walks down (overhang amplitude / cell_height) "
    "times the 3D octaves (the units are in `/v1/info` `limits.worlds.cost`; "
    "the 422 names the field whose reduction helps most)"
)


@router.post(
    WORLDS_PATH,
    operation_id="create_world",
    summary="Create a custom world from a WorldConfig",
    description=(
        "Stores the config and answers its id (the config's digest), for the chunk, batch, "
        "map, tile and column URLs' `world` parameter. The body is a `WorldConfig` as "
        "`/v1/presets/{name}` shows them, at most "
        f"{MAX_CONFIG_BYTES} bytes (413 beyond). Cost limits (422 beyond): {_COST}. "
        "201 for a new world, 200 for a config already stored (same body). When the server "
        "has API keys, `Authorization: Bearer <key>` is required (401). The body must be sent "
        "as `application/json` (415 otherwise). Per client (its key, else its address), POSTs "
        "are rate limited (429 with Retry-After); refused bodies (413, 415, 422) are not "
        "counted, wrong keys are. At most `worlds_max` configs are "
        "kept; beyond, the least recently posted are evicted (their URLs answer 404 until "
        "posted again, which gives the same id)."
    ),
    responses={
        200: {
            "description": "The config was stored already: the same world.",
            "headers": _CREATED_HEADERS,
            "content": {"application/json": {"schema": CREATED_SCHEMA}},
        },
        201: {
            "description": "A new world.",
            "headers": _CREATED_HEADERS,
            "content": {"application/json": {"schema": CREATED_SCHEMA}},
        },
        401: {
            "description": "API keys are set and none of them was given (counted against "
            "the rate limit of the client's address).",
            "headers": {"WWW-Authenticate": {"schema": {"type": "string"}}},
            **PROBLEM_RESPONSE,
        },
        413: {"description": f"Body over {MAX_CONFIG_BYTES} bytes.", **PROBLEM_RESPONSE},
        415: {
            "description": "The body is not sent as `application/json` (or `application/*+json`).",
            "headers": {
                "Accept-Post": {
                    "description": "The media type to send.",
                    "schema": {"type": "string"},
                }
            },
            **PROBLEM_RESPONSE,
        },
        422: {
            "description": "Not a valid config (the problem's `parameter` is the field path), "
            "or one that costs more than the limits.",
            **PROBLEM_RESPONSE,
        },
        429: {
            "description": "Too many worlds created: retry after Retry-After seconds.",
            "headers": {"Retry-After": {"schema": {"type": "integer"}}},
            **PROBLEM_RESPONSE,
        },
        503: {"description": "The shared store could not record it.", **PROBLEM_RESPONSE},
    },
    openapi_extra={
        "requestBody": {
            "required": True,
            "content": {
                "application/json": {"schema": {"$ref": "#/components/schemas/WorldConfig"}}
            },
        },
        "security": [{}, {SECURITY_SCHEME: []}],
    },
    response_class=JSONResponse,
    status_code=201,
)
async def create_world(
    request: Request,
    settings: Annotated[Settings, Depends(get_settings)],
    registry: Annotated[WorldRegistry, Depends(get_registry)],
    limiter: Annotated[SharedRateLimiter, Depends(get_limiter)],
) -> Response:
    """Create (or find) the world of the posted config."""
    key = _presented_key(request)
    if settings.api_keys and (key is None or not _key_matches(key, settings)):
        # Counted against the address, so keys cannot be guessed faster than worlds made.
        limited = await _rate_limited(request, settings, limiter, _client(request, None))
        return limited or problem_response(
            401,
            "Unauthorized",
            "creating worlds needs an API key: Authorization: Bearer <key>",
            request=request,
            headers={"WWW-Authenticate": "Bearer"},
        )
    content_type = request.headers.get("content-type")
    if not _is_json(content_type):
        return problem_response(
            415,
            "UnsupportedMediaType",
            "a world config is posted as Content-Type: application/json, "
            f"got {(content_type or 'none')[:80]!r}",
            request=request,
            headers={"Accept-Post": "application/json"},
        )
    body = await _read_body(request)
    if body is None:
        return problem_response(
            413,
            "ContentTooLarge",
            f"a world config is at most {MAX_CONFIG_BYTES} bytes",
            request=request,
        )
    try:
        data = json.loads(body)
    except (ValueError, RecursionError) as error:  # also too deep, or a 5,000-digit int
        raise InvalidConfig(f"config: not JSON ({error})", parameter="config") from None
    config = parse_config(data)
    limited = await _rate_limited(
        request, settings, limiter, _client(request, key if settings.api_keys else None)
    )
    if limited is not None:
        return limited
    created = await registry.create(config)
    world = created.world
    return JSONResponse(
        _world_document(world),
        status_code=201 if created.new else 200,
        headers={"Location": f"{WORLDS_PATH}/{world.world_id}", "ETag": world.etag},
    )


async def _rate_limited(
    request: Request, settings: Settings, limiter: SharedRateLimiter, client: str
) -> Response | None:
    """Spend one of ``client``'s tokens: None, or the 429 saying when to retry."""
    wait = await limiter.take(client)
    if wait <= 0:
        return None
    return problem_response(
        429,
        "TooManyRequests",
        f"at most {settings.worlds_post_burst} worlds at once and "
        f"{settings.worlds_posts_per_minute:g} a minute per client",
        request=request,
        headers={"Retry-After": str(max(1, math.ceil(wait)))},
    )


_SEED_SPELLING = re.compile(r"\s*[+-]?[0-9]+\s*", re.ASCII)
"""What the descriptor reads as a seed (its parser then judges the spelling and the range)."""

WorldRefPath = Annotated[
    str,
    Path(
        description="A custom world's id (64 hex digits, as POST /v1/worlds answers): its "
        "config; or a seed (a signed 64-bit integer): the descriptor of that world, of the "
        "`preset` or `world` the query names.",
        max_length=64,
        examples=["42", "0" * 64],
        json_schema_extra={"pattern": rf"^(?:{WORLD_ID.pattern}|-?[0-9]{{1,19}})$"},
    ),
]


async def get_world(
    request: Request,
    world_id: WorldRefPath,
    registry: Annotated[WorldRegistry, Depends(get_registry)],
    preset: PresetQuery = None,
    world: WorldQuery = None,
) -> Response:
    """Serve a world's stored config, or a world's descriptor."""
    if not urls.is_world_id(world_id) and _SEED_SPELLING.fullmatch(world_id) is None:
        check_world_id(world_id)  # neither an id nor a seed: no such world (404)
    if not urls.is_world_id(world_id):
        descriptor = await world_descriptor(request, world_id, preset, world)
        body = JSONResponse(descriptor).body
        return head_or_get(
            request.method, bytes(body), "application/json", {"Cache-Control": urls.SHORT_LIVED}
        )
    if preset is not None or world is not None:
        raise InvalidArgumentValue(
            "a world's config takes no query: its id names it", parameter="preset"
        )
    stored = await registry.get(world_id)
    headers = {"ETag": stored.etag, "Cache-Control": IMMUTABLE}
    if none_match(request.headers.get("if-none-match"), stored.etag):
        return Response(status_code=304, headers=headers)
    return head_or_get(request.method, stored.body, CONFIG_MEDIA_TYPE, headers)


add_get_and_head(
    router,
    WORLD_PATH,
    get_world,
    name="world",
    summary="A custom world's config, or a world's descriptor",
    description=(
        "`/v1/worlds/{world_id}`: the stored `WorldConfig` of a custom world, as canonical "
        "JSON (sorted keys, no spaces: its SHA-256 is the id). Immutable: the ETag is the id. "
        "`/v1/worlds/{seed}?preset=...` (or `?world=<id>`): the world's descriptor, an entry "
        "point (short-lived): the world its preset names for now (an alias resolved to its "
        "pinned name), the generator, the world's bounds, and the URL templates of all its "
        "resources (root-relative; RFC 6570)."
    ),
    responses={
        200: {
            "description": "The config, or the descriptor.",
            "headers": {
                "ETag": {
                    "description": "A config's: the id, quoted.",
                    "schema": {"type": "string"},
                },
                "Cache-Control": {
                    "description": f"A config: {IMMUTABLE}; a descriptor: {urls.SHORT_LIVED}.",
                    "schema": {"type": "string"},
                },
            },
            "content": {
                "application/json": {
                    "schema": {
                        "oneOf": [
                            {"$ref": "#/components/schemas/WorldConfig"},
                            {"type": "object", "additionalProperties": True},
                        ]
                    }
                }
            },
        },
        304: {"description": "Not modified: the If-None-Match ETag is current."},
        404: {
            "description": "No such world (never created, or evicted), or no such preset.",
            **PROBLEM_RESPONSE,
        },
        422: {"description": "A bad seed, or both world and preset.", **PROBLEM_RESPONSE},
    },
    response_class=Response,
)


async def world_descriptor(
    request: Request, spelt_seed: str, preset: str | None, world: str | None
) -> dict[str, Any]:
    """One world's descriptor: what it is for now, and its URL templates."""
    if _SEED.fullmatch(spelt_seed) is None:
        raise InvalidArgumentType(
            f"seed must be an integer in decimal digits, got {spelt_seed[:40]!r}",
            parameter="seed",
        )
    seed = check_seed(int(spelt_seed))
    resolved = await resolve(request, preset, world)
    config = resolved.config or presets.get(resolved.preset)
    query = {"world": resolved.segment} if resolved.config else {"preset": resolved.segment}
    return {
        "seed": seed,
        "world": resolved.segment,
        "name": config.name,
        "custom": resolved.config is not None,
        "generator": urls.GENERATOR,
        "config": f"/v1/presets/{resolved.segment}"
        if resolved.config is None
        else f"{WORLDS_PATH}/{resolved.segment}",
        "chunk_size": config.chunk_size,
        "min_y": config.min_y,
        "max_y": config.max_y,
        "sea_level": config.sea_level,
        "max_lod": MAX_LOD,
        "lod_faces": list(FACES),
        "templates": {
            **urls.templates_of(resolved.segment, seed),
            "tilejson": urls.expand(urls.TILEJSON, {"seed": seed, **query}),
        },
    }


def limits(settings: Settings) -> dict[str, Any]:
    """The bounds on creating worlds, for ``/v1/info``."""
    return {
        "max_worlds": settings.worlds_max,
        "posts_per_minute": settings.worlds_posts_per_minute,
        "post_burst": settings.worlds_post_burst,
        "max_config_bytes": MAX_CONFIG_BYTES,
        "api_key_required": bool(settings.api_keys),
        "cost": dataclasses.asdict(COST_LIMITS),
    }


def install(app: FastAPI, settings: Settings) -> None:
    """Add the routes, and the config schemas and the API key scheme to the OpenAPI document
    (call after ``app.contract.install``; the registry and the rate limiter are made at
    start-up, :func:`build_registry` and :func:`build_limiter`, as they hold connections)."""
    app.include_router(router)
    generate = app.openapi

    def openapi() -> dict[str, Any]:
        document = generate()
        operation = document["paths"][WORLDS_PATH]["post"]
        operation["description"] = (
            operation["description"]
            .replace(
                "`worlds_max` configs",
                f"{settings.worlds_max} configs (`WORLDGEN_WORLDS_MAX`)",
            )
            .replace(
                "rate limited (429",
                f"rate limited to {settings.worlds_post_burst} at once and "
                f"{settings.worlds_posts_per_minute:g} a minute (429",
            )
        )
        components = document.setdefault("components", {})
        components.setdefault("schemas", {}).update(config_schema())
        components.setdefault("securitySchemes", {})[SECURITY_SCHEME] = {
            "type": "http",
            "scheme": "bearer",
            "description": "One of the server's WORLDGEN_API_KEYS (only when it has any; only "
            "for POST /v1/worlds).",
        }
        return document

    app.openapi = openapi  # type: ignore[method-assign]
