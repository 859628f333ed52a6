"""``GET``/``HEAD /v1/worlds/{seed}/chunks/{cx}/{cy}/{cz}.{fmt}``: one chunk, cached forever."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Path, Request, Response

from app.dependencies import (
    ChunkCoordinate,
    ChunkQuery,
    MapQuery,
    SeedPath,
    chunk_query,
    get_service,
    map_query,
)
from app.errors import PROBLEM_RESPONSE
from app.negotiation import choose_encoding, none_match
from worldgen.formats.chunk import FORMATS
from worldgen.formats.compression import IDENTITY
from worldgen.service import ChunkRequest, ChunkResult, ChunkService, MapRequest, PreparedRequest

router = APIRouter(tags=["chunks"])

IMMUTABLE = "public, max-age=31536000, immutable"
"""A chunk's bytes never change under its URL until the generator version does (which changes
its ETag too), so caches may keep it for a year without revalidating."""

FormatPath = Annotated[
    str,
    Path(
        description="Output format: " + ", ".join(FORMATS) + ".",
        examples=["glb"],
        max_length=16,
    ),
]

_CHUNK_HEADERS = {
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
_BINARY = {"schema": {"type": "string", "format": "binary"}}
CHUNK_RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {
        "description": "The chunk in the requested format.",
        "headers": _CHUNK_HEADERS,
        "content": {
            "model/gltf-binary": _BINARY,
            "application/octet-stream": _BINARY,
            "application/x-npy": _BINARY,
            "application/json": {"schema": {"type": "object"}},
        },
    },
    304: {
        "description": "Not modified: the If-None-Match ETag is current.",
        "headers": {k: _CHUNK_HEADERS[k] for k in ("ETag", "Cache-Control", "Vary")},
    },
    404: {"description": "Unknown format or preset.", **PROBLEM_RESPONSE},
    422: {
        "description": "Bad seed or coordinates, or a chunk outside the world.",
        **PROBLEM_RESPONSE,
    },
    503: {"description": "Overloaded: retry after the Retry-After seconds.", **PROBLEM_RESPONSE},
}


def _cache_headers(prepared: PreparedRequest) -> dict[str, str]:
    return {"ETag": prepared.etag, "Cache-Control": IMMUTABLE, "Vary": "Accept-Encoding"}


def server_timing(result: ChunkResult) -> str:
    """The ``Server-Timing`` value of a miss: its stage times in milliseconds."""
    return ", ".join(f"{stage};dur={ms:.3f}" for stage, ms in result.timings.items())


def chunk_response(request: Request, result: ChunkResult, headers: dict[str, str]) -> Response:
    """The 200 response of a chunk result (no body for HEAD)."""
    headers = {**headers, "X-Cache": result.cache, "Content-Length": str(len(result.data))}
    if result.timings:
        headers["Server-Timing"] = server_timing(result)
    if result.encoding != IDENTITY:
        headers["Content-Encoding"] = result.encoding
    body = b"" if request.method == "HEAD" else result.data
    return Response(body, media_type=result.content_type, headers=headers)


async def get_chunk(
    request: Request,
    seed: SeedPath,
    cx: ChunkCoordinate,
    cy: ChunkCoordinate,
    cz: ChunkCoordinate,
    fmt: FormatPath,
    query: Annotated[ChunkQuery, Depends(chunk_query)],
    service: Annotated[ChunkService, Depends(get_service)],
) -> Response:
    """Serve one chunk (GET), or only its headers (HEAD)."""
    encoding = choose_encoding(request.headers.get("accept-encoding"))
    prepared = service.prepare(
        ChunkRequest(
            seed, cx, cy, cz, fmt, query.preset, query.quantize, encoding, query.compression
        )
    )
    headers = _cache_headers(prepared)
    if none_match(request.headers.get("if-none-match"), prepared.etag):
        return Response(status_code=304, headers=headers)
    return chunk_response(request, await service.fetch(prepared), headers)


_DESCRIPTION = (
    "The chunk (cx, cy, cz) of world `seed`, generated on first request and cached "
    "(memory, disk, Redis). Send the ETag back as If-None-Match to revalidate for free. "
    "Bodies are compressed when the client accepts gzip (or br, zstd)."
)
CHUNK_PATH = "/v1/worlds/{seed}/chunks/{cx}/{cy}/{cz}.{fmt}"
router.add_api_route(
    CHUNK_PATH,
    get_chunk,
    methods=["GET"],
    operation_id="get_chunk",
    summary="One chunk of a world",
    description=_DESCRIPTION,
    responses=CHUNK_RESPONSES,
    response_class=Response,
)
router.add_api_route(
    CHUNK_PATH,
    get_chunk,
    methods=["HEAD"],
    operation_id="head_chunk",
    summary="The headers of one chunk (size, ETag) without its body",
    description=_DESCRIPTION,
    responses=CHUNK_RESPONSES,
    response_class=Response,
)


MAP_RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {
        "description": "The map as a PNG image.",
        "headers": {k: v for k, v in _CHUNK_HEADERS.items() if k != "Vary"},
        "content": {"image/png": _BINARY},
    },
    304: {"description": "Not modified: the If-None-Match ETag is current."},
    404: {"description": "Unknown preset.", **PROBLEM_RESPONSE},
    422: {"description": "Bad seed, centre, size or scale.", **PROBLEM_RESPONSE},
    503: {
        "description": "Another map is being rendered: retry after Retry-After.",
        **PROBLEM_RESPONSE,
    },
}


@router.get(
    "/v1/worlds/{seed}/map.png",
    operation_id="get_map",
    summary="A top-down picture of a world",
    description=(
        "Shaded height, materials and water seen from above, `size` x `size` pixels of "
        "`scale` blocks each, centred on block (x, z): the same picture as `worldgen map`. "
        "Cached like chunks."
    ),
    responses=MAP_RESPONSES,
    response_class=Response,
    tags=["maps"],
)
async def get_map(
    request: Request,
    seed: SeedPath,
    query: Annotated[MapQuery, Depends(map_query)],
    service: Annotated[ChunkService, Depends(get_service)],
) -> Response:
    """Serve one map picture."""
    prepared = service.prepare_map(
        MapRequest(seed, query.x, query.z, query.size, query.scale, query.preset)
    )
    headers = {"ETag": prepared.etag, "Cache-Control": IMMUTABLE}
    if none_match(request.headers.get("if-none-match"), prepared.etag):
        return Response(status_code=304, headers=headers)
    result = await service.fetch_map(prepared)
    headers["X-Cache"] = result.cache
    return Response(result.data, media_type="image/png", headers=headers)
