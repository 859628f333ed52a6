"""``GET /v1/worlds/{seed}/map.png``: a top-down picture of a world, cached like chunks."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Request, Response

from app.dependencies import MapQuery, SeedPath, get_service, map_query
from app.errors import PROBLEM_RESPONSE
from app.negotiation import none_match
from app.responses import IMMUTABLE, canonical_path, redirect_response
from app.routes.chunks import BINARY, CHUNK_HEADERS, REDIRECT_RESPONSE
from app.routes.worlds import world_config
from worldgen.service import ChunkService, MapRequest
from worldgen.terrain.config import WorldConfig

router = APIRouter(tags=["maps"])

MAP_PATH = "/v1/worlds/{seed}/map.png"

MAP_RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {
        "description": "The map as a PNG image.",
        "headers": {k: v for k, v in CHUNK_HEADERS.items() if k != "Vary"},
        "content": {"image/png": BINARY},
    },
    304: {"description": "Not modified: the If-None-Match ETag is current."},
    308: REDIRECT_RESPONSE,
    404: {"description": "Unknown preset or world.", **PROBLEM_RESPONSE},
    422: {
        "description": "Bad seed, centre, size or scale, or both world and preset.",
        **PROBLEM_RESPONSE,
    },
    503: {
        "description": "Another map is being rendered: retry after Retry-After.",
        **PROBLEM_RESPONSE,
    },
}


@router.get(
    MAP_PATH,
    operation_id="get_map",
    summary="A top-down picture of a world",
    description=(
        "Shaded height, materials and water seen from above, `size` x `size` pixels of "
        "`scale` blocks each, centred on block (x, z): the same picture as `worldgen map`. "
        "Cached like chunks; a seed spelt other than canonically is redirected (308)."
    ),
    responses=MAP_RESPONSES,
    response_class=Response,
)
async def get_map(
    request: Request,
    seed: SeedPath,
    query: Annotated[MapQuery, Depends(map_query)],
    service: Annotated[ChunkService, Depends(get_service)],
    config: Annotated[WorldConfig | None, Depends(world_config)],
) -> Response:
    """Serve one map picture."""
    canonical = canonical_path(MAP_PATH, request.path_params, {"seed": seed})
    if canonical is not None:
        return redirect_response(
            canonical, request.scope["query_string"], ("seed",), request.scope["path"]
        )
    prepared = service.prepare_map(
        MapRequest(seed, query.x, query.z, query.size, query.scale, query.preset, config)
    )
    headers = {"ETag": prepared.etag, "Cache-Control": IMMUTABLE}
    if none_match(request.headers.get("if-none-match"), prepared.etag):
        return Response(status_code=304, headers=headers)
    result = await service.fetch_map(prepared)
    headers["X-Cache"] = result.cache
    return Response(result.data, media_type="image/png", headers=headers)
