"""``GET``/``HEAD /v1/g/{generator}/worlds/{world}/{seed}/map.png``: a top-down picture of a
world, cached like chunks (:mod:`app.urls`)."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Request, Response

from app import urls
from app.dependencies import MapQuery, SeedPath, get_service, map_query
from app.disconnect import while_connected
from app.errors import PROBLEM_RESPONSE
from app.negotiation import none_match
from app.responses import IMMUTABLE, canonical_redirect, head_or_get
from app.routes.chunks import BINARY, CHUNK_HEADERS, REDIRECT_RESPONSE
from app.routing import StrictQueryRoute, add_get_and_head
from app.urls import WORLD_PREFIX
from app.world_ref import WorldRef, versioned_world
from worldgen.service import ChunkService, MapRequest

router = APIRouter(tags=["maps"], route_class=StrictQueryRoute)

MAP_PATH = WORLD_PREFIX + "/map.png"

MAP_RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {
        "description": "The map as a PNG image.",
        "headers": {k: v for k, v in CHUNK_HEADERS.items() if k != "Vary"},
        "content": {"image/png": BINARY},
    },
    304: {"description": "Not modified: the If-None-Match ETag is current."},
    308: REDIRECT_RESPONSE,
    404: {"description": "Unknown preset, world or generator.", **PROBLEM_RESPONSE},
    422: {
        "description": "Bad seed, centre, size or scale, or an unknown query parameter.",
        **PROBLEM_RESPONSE,
    },
    503: {
        "description": "Another map is being rendered: retry after Retry-After.",
        **PROBLEM_RESPONSE,
    },
}


_DESCRIPTION = (
    "Shaded height, materials and water seen from above, `size` x `size` pixels of `scale` "
    "blocks each, centred on block (x, z): the same picture as `worldgen map`. Cached like "
    "chunks; integers spelt other than canonically, and defaults spelt out, are redirected "
    "(308)."
)


async def get_map(
    request: Request,
    world: Annotated[WorldRef, Depends(versioned_world)],
    seed: SeedPath,
    query: Annotated[MapQuery, Depends(map_query)],
    service: Annotated[ChunkService, Depends(get_service)],
) -> Response:
    """Serve one map picture (GET), or only its headers (HEAD)."""
    prepared = service.prepare_map(
        MapRequest(seed, query.x, query.z, query.size, query.scale, world.preset, world.config)
    )
    canonical = canonical_redirect(
        request, MAP_PATH, {"generator": urls.GENERATOR, "seed": seed}, query.canonical()
    )
    if canonical is not None:
        return canonical
    headers = {"ETag": prepared.etag, "Cache-Control": IMMUTABLE}
    if none_match(request.headers.get("if-none-match"), prepared.etag):
        return Response(status_code=304, headers=headers)
    result = await while_connected(request, service.fetch_map(prepared))
    headers["X-Cache"] = result.cache
    return head_or_get(request.method, result.data, "image/png", headers)


add_get_and_head(
    router,
    MAP_PATH,
    get_map,
    name="map",
    summary="A top-down picture of a world",
    head_summary="The headers of a top-down picture without its body",
    description=_DESCRIPTION,
    responses=MAP_RESPONSES,
    response_class=Response,
)
