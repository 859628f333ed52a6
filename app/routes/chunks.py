"""``GET``/``HEAD`` of one chunk, ``/v1/g/{generator}/worlds/{world}/{seed}/chunks/{cx}/{cy}/{cz}
.{fmt}``, cached forever; and ``.../lod/{lod}/chunks/{cx}/{cy}/{cz}.{fmt}``, one chunk of a level
of detail. The URL scheme is :mod:`app.urls`.

The fast path (``app.fastpath``) answers most of these requests before FastAPI sees them, with
the same responses (``app.responses``); this route answers the rest and documents the API.

Levels: ``lod`` is one of the digits ``0`` to ``6`` (``worldgen.terrain.MAX_LOD``); any other
spelling (``7``, ``-1``, ``x``, ``01``) is a 422 problem naming the bound. A level is a name
from a short list, not a coordinate, so ``01`` is refused rather than redirected. Level 0 under
the LOD URL is answered, not redirected: the same body and ETag as the LOD-0 URL (one key), so
a client that builds every URL from its level pays no extra round trip; a cache in front may
store such a chunk under both URLs.

Canonical URLs: the path's integers spelt as ``str(int)`` spells them and the options as the
templates do (``CheckedOptions.query``); any other well-formed spelling is a 308 to the
canonical URL (``app.responses``), short-lived like every redirect.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Path, Request, Response

from app import urls
from app.dependencies import (
    ChunkOptions,
    CxPath,
    CyPath,
    CzPath,
    LodCxPath,
    LodCyPath,
    LodCzPath,
    SeedPath,
    chunk_options,
    get_service,
)
from app.errors import PROBLEM_RESPONSE
from app.negotiation import choose_encoding, none_match
from app.responses import IMMUTABLE, canonical_redirect, chunk_response
from app.routing import StrictQueryRoute, add_get_and_head
from app.urls import SHORT_LIVED, WORLD_PREFIX
from app.world_ref import WorldRef, versioned_world
from worldgen.errors import InvalidArgumentValue
from worldgen.formats.chunk import FORMATS
from worldgen.service import ChunkRequest, ChunkService
from worldgen.terrain.lod import MAX_LOD

router = APIRouter(tags=["chunks"], route_class=StrictQueryRoute)

CHUNK_PATH = WORLD_PREFIX + "/chunks/{cx}/{cy}/{cz}.{fmt}"
LOD_CHUNK_PATH = WORLD_PREFIX + "/lod/{lod}/chunks/{cx}/{cy}/{cz}.{fmt}"
LEVELS = {str(level): level for level in range(MAX_LOD + 1)}
"""The spellings of a level in a URL: one digit each."""
LodPath = Annotated[
    str,
    Path(
        description=(
            f"Level of detail, 0..{MAX_LOD}, one digit: a chunk of level k is 32 * 2^k blocks "
            "on a side, its samples 2^k blocks apart (the same byte layouts as level 0). Level "
            "0 is the chunk of the URL without `/lod/0`: the same body and ETag."
        ),
        examples=[1],
        json_schema_extra={"type": "integer", "minimum": 0, "maximum": MAX_LOD},
    ),
]
"""A level as the URL spells it: read by :func:`parse_lod` (so that ``01`` and ``1.0`` are
refused naming the bound, as pydantic would read them as 1); the contract declares the integer."""

FORMAT_PATTERN = "^[a-z]{1,16}$"
"""How a format name is spelt: the last dot of the path starts it, so it holds none (the
pattern is declared, not enforced: any other name is an unknown format, 404)."""
FormatPath = Annotated[
    str,
    Path(
        description="Output format: " + ", ".join(FORMATS) + ". `biomes` is the biome id "
        "(see /v1/biomes) of each of the chunk's N x N columns, N^2 bytes [z][x], the columns "
        "2^lod blocks apart; 255 in every column of a world without biomes.",
        examples=["glb"],
        max_length=16,
        json_schema_extra={"pattern": FORMAT_PATTERN},
    ),
]

CHUNK_HEADERS: dict[str, dict[str, Any]] = {
    "ETag": {
        "description": "Strong ETag of the chunk (weak for json)",
        "schema": {"type": "string"},
    },
    "Cache-Control": {"description": IMMUTABLE, "schema": {"type": "string"}},
    "X-Cache": {
        "description": "Which tier answered: memory, disk, redis, postgres or miss (generated).",
        "schema": {"type": "string", "enum": ["memory", "disk", "redis", "postgres", "miss"]},
    },
    "Server-Timing": {"description": "Stage times in ms on a miss.", "schema": {"type": "string"}},
    "Vary": {"description": "Accept-Encoding", "schema": {"type": "string"}},
}
BINARY = {"schema": {"type": "string", "format": "binary"}}
REDIRECT_RESPONSE: dict[str, Any] = {
    "description": (
        "Permanent redirect to the canonical URL: an integer spelt other than as a plain "
        "decimal integer (`+5`, `%205`, `05`, `-0`), an option's default spelt out, or a plain "
        "preset name (an alias) where the pinned one names the bytes (`default` -> "
        "`default@2`). Short-lived: an alias moves when a version is added."
    ),
    "headers": {
        "Location": {"description": "The canonical URL.", "schema": {"type": "string"}},
        "Cache-Control": {"description": SHORT_LIVED, "schema": {"type": "string"}},
    },
    **PROBLEM_RESPONSE,
}
CHUNK_RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {
        "description": "The chunk in the requested format.",
        "headers": CHUNK_HEADERS,
        "content": {
            "model/gltf-binary": BINARY,
            "application/octet-stream": BINARY,
            "application/x-npy": BINARY,
            "application/json": {"schema": {"type": "object"}},
        },
    },
    304: {
        "description": "Not modified: the If-None-Match ETag is current.",
        "headers": {k: CHUNK_HEADERS[k] for k in ("ETag", "Cache-Control", "Vary")},
    },
    308: REDIRECT_RESPONSE,
    404: {
        "description": "Unknown format, preset or world, or a generator this server does not "
        "serve (not cached: another replica may).",
        **PROBLEM_RESPONSE,
    },
    422: {
        "description": "Bad seed or coordinates, a chunk outside the world, an unknown query "
        "parameter, an option spelt otherwise than the templates do, or one that does not "
        "apply to the format or level.",
        **PROBLEM_RESPONSE,
    },
    503: {"description": "Overloaded: retry after the Retry-After seconds.", **PROBLEM_RESPONSE},
}


def parse_lod(text: str) -> int:
    """The level a URL spells (one digit, 0 to ``MAX_LOD``); else ``InvalidArgumentValue``
    naming the bound."""
    level = LEVELS.get(text)
    if level is None:
        raise InvalidArgumentValue(
            f"lod must be an integer in [0, {MAX_LOD}] written as one digit, got {text!r}",
            parameter="lod",
        )
    return level


async def get_chunk(
    request: Request,
    world: Annotated[WorldRef, Depends(versioned_world)],
    seed: SeedPath,
    cx: CxPath,
    cy: CyPath,
    cz: CzPath,
    fmt: FormatPath,
    options: Annotated[ChunkOptions, Depends(chunk_options)],
    service: Annotated[ChunkService, Depends(get_service)],
) -> Response:
    """Serve one chunk (GET), or only its headers (HEAD)."""
    return await _serve(request, CHUNK_PATH, world, seed, (cx, cy, cz), 0, fmt, options, service)


async def get_lod_chunk(
    request: Request,
    world: Annotated[WorldRef, Depends(versioned_world)],
    seed: SeedPath,
    lod: LodPath,
    cx: LodCxPath,
    cy: LodCyPath,
    cz: LodCzPath,
    fmt: FormatPath,
    options: Annotated[ChunkOptions, Depends(chunk_options)],
    service: Annotated[ChunkService, Depends(get_service)],
) -> Response:
    """Serve one chunk of level ``lod`` (GET), or only its headers (HEAD)."""
    level = parse_lod(lod)
    coords = (cx, cy, cz)
    return await _serve(request, LOD_CHUNK_PATH, world, seed, coords, level, fmt, options, service)


def chunk_request(
    world: WorldRef,
    seed: int,
    coords: tuple[int, int, int],
    lod: int,
    fmt: str,
    options: ChunkOptions,
    encoding: str,
) -> ChunkRequest:
    """The library's request for a chunk URL (options checked against format and level)."""
    checked = options.checked(fmt, lod)
    return ChunkRequest(
        seed=seed,
        cx=coords[0],
        cy=coords[1],
        cz=coords[2],
        fmt=fmt,
        preset=world.preset,
        quantize=checked.quantize,
        encoding=encoding,
        compression=checked.compression,
        lod=lod,
        config=world.config,
        faces=checked.faces,
        instancing=checked.instancing,
        mesh=checked.mesh,
        textures=checked.textures,
    )


async def _serve(
    request: Request,
    template: str,
    world: WorldRef,
    seed: int,
    coords: tuple[int, int, int],
    lod: int,
    fmt: str,
    options: ChunkOptions,
    service: ChunkService,
) -> Response:
    """The chunk's problem (raised) if the request is invalid, else the 308 to its canonical
    spelling, else its 304 or 200: validated first, so a redirect never leads to a refusal."""
    cx, cy, cz = coords
    encoding = choose_encoding(request.headers.get("accept-encoding"))
    prepared = service.prepare(chunk_request(world, seed, coords, lod, fmt, options, encoding))
    integers = {"generator": urls.GENERATOR, "seed": seed, "cx": cx, "cy": cy, "cz": cz}
    canonical = canonical_redirect(request, template, integers, options.checked(fmt, lod).query())
    if canonical is not None:
        return canonical
    if none_match(request.headers.get("if-none-match"), prepared.etag):
        return chunk_response(request.method, prepared.etag)
    return chunk_response(request.method, prepared.etag, await service.fetch(prepared))


_DESCRIPTION = (
    "The chunk (cx, cy, cz) of world `world` with seed `seed`, made by generator `generator`: "
    "generated on first request and cached (memory, disk, Redis, PostgreSQL), immutable. Send "
    "the ETag back as If-None-Match to revalidate for free. Bodies are compressed when the "
    "client accepts gzip (or br, zstd). Integers and options are spelt as the templates of "
    "/v1/info and the world descriptor spell them; other spellings, and an alias in place of "
    "a pinned preset, are redirected (308)."
)
add_get_and_head(
    router,
    CHUNK_PATH,
    get_chunk,
    name="chunk",
    summary="One chunk of a world",
    head_summary="The headers of one chunk (size, ETag) without its body",
    description=_DESCRIPTION,
    responses=CHUNK_RESPONSES,
    response_class=Response,
)


_LOD_DESCRIPTION = (
    "The chunk (cx, cy, cz) of level of detail `lod` of world `seed`: 32 * 2^lod blocks on a "
    "side, origin (cx, cy, cz) * 32 * 2^lod, its 33^3 density samples and 32^3 voxels 2^lod "
    "blocks apart, every sample the level-0 density at that point. Every format keeps its "
    "level-0 byte layout. The GLB's positions are in blocks relative to the origin (the root "
    "node `chunk` is translated there); the node `body` is the chunk's surface, and each face "
    "with triangles has a node `transition-x`, `transition+x`, `transition-y`, `transition+y`, "
    "`transition-z` or `transition+z`. The body's mesh has six morph targets named in "
    "`extras.targetNames` (`-x`, `+x`, `-y`, `+y`, `-z`, `+z`). Client rule: for each face whose "
    "neighbour chunk is one level finer, set that face's morph weight to 1 on the body and "
    "show that face's transition node; otherwise weight 0 and hide the node. A glb asked for "
    "with `faces` carries the targets (named so, in that order) and transition nodes of those "
    "faces only: a client that knows its neighbours' levels asks for the finer ones' (and "
    "fetches the chunk again when they change). "
    "Coordinates are bounded at each level (the bounds divided by 2^lod). Caching, ETags, "
    "304, compression and redirects are those of level 0."
)
add_get_and_head(
    router,
    LOD_CHUNK_PATH,
    get_lod_chunk,
    name="lod_chunk",
    summary="One chunk of a level of detail",
    head_summary="The headers of one chunk of a level of detail",
    description=_LOD_DESCRIPTION,
    responses=CHUNK_RESPONSES,
    response_class=Response,
)
