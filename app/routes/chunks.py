"""``GET``/``HEAD /v1/worlds/{seed}/chunks/{cx}/{cy}/{cz}.{fmt}``: one chunk, cached forever.

The fast path (``app.fastpath``) answers most of these requests before FastAPI sees them, with
the same responses (``app.responses``); this route answers the rest and documents the API.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Path, Request, Response

from app.dependencies import (
    ChunkQuery,
    CxPath,
    CyPath,
    CzPath,
    SeedPath,
    chunk_query,
    get_service,
)
from app.errors import PROBLEM_RESPONSE
from app.negotiation import choose_encoding, none_match
from app.responses import IMMUTABLE, canonical_path, chunk_response, redirect_response
from worldgen.formats.chunk import FORMATS
from worldgen.service import ChunkRequest, ChunkService

router = APIRouter(tags=["chunks"])

CHUNK_PATH = "/v1/worlds/{seed}/chunks/{cx}/{cy}/{cz}.{fmt}"
CHUNK_INTEGERS = ("seed", "cx", "cy", "cz")
"""The integers of a chunk URL: spelt any other way than canonically, they get a 308."""

FORMAT_PATTERN = "^[a-z]{1,16}$"
"""How a format name is spelt: the last dot of the path starts it, so it holds none (the
pattern is declared, not enforced: any other name is an unknown format, 404)."""
FormatPath = Annotated[
    str,
    Path(
        description="Output format: " + ", ".join(FORMATS) + ".",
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
        "Permanent redirect to the canonical URL: a seed or coordinate was spelt other than "
        "as a plain decimal integer (`+5`, `%205`, `05`, `-0`); the query string is kept."
    ),
    "headers": {
        "Location": {"description": "The canonical URL.", "schema": {"type": "string"}},
        "Cache-Control": {"description": IMMUTABLE, "schema": {"type": "string"}},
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
    404: {"description": "Unknown format or preset.", **PROBLEM_RESPONSE},
    422: {
        "description": "Bad seed or coordinates, or a chunk outside the world.",
        **PROBLEM_RESPONSE,
    },
    503: {"description": "Overloaded: retry after the Retry-After seconds.", **PROBLEM_RESPONSE},
}


async def get_chunk(
    request: Request,
    seed: SeedPath,
    cx: CxPath,
    cy: CyPath,
    cz: CzPath,
    fmt: FormatPath,
    query: Annotated[ChunkQuery, Depends(chunk_query)],
    service: Annotated[ChunkService, Depends(get_service)],
) -> Response:
    """Serve one chunk (GET), or only its headers (HEAD)."""
    canonical = canonical_path(
        CHUNK_PATH, request.path_params, {"seed": seed, "cx": cx, "cy": cy, "cz": cz}
    )
    if canonical is not None:
        return redirect_response(
            canonical, request.scope["query_string"], CHUNK_INTEGERS, request.scope["path"]
        )
    encoding = choose_encoding(request.headers.get("accept-encoding"))
    prepared = service.prepare(
        ChunkRequest(
            seed, cx, cy, cz, fmt, query.preset, query.quantize, encoding, query.compression
        )
    )
    if none_match(request.headers.get("if-none-match"), prepared.etag):
        return chunk_response(request.method, prepared.etag)
    return chunk_response(request.method, prepared.etag, await service.fetch(prepared))


_DESCRIPTION = (
    "The chunk (cx, cy, cz) of world `seed`, generated on first request and cached "
    "(memory, disk, Redis). Send the ETag back as If-None-Match to revalidate for free. "
    "Bodies are compressed when the client accepts gzip (or br, zstd). Integers are spelt "
    "canonically (`5`, not `+5` or `05`); other spellings are redirected (308)."
)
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
