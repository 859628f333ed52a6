"""Slippy map tiles: ``GET /v1/g/{generator}/worlds/{world}/{seed}/tiles/{z}/{x}/{y}.png``, and
the TileJSON entry point ``GET /v1/worlds/{seed}/tiles.json?preset=...`` that names them.

Tiles are cached and revalidated like chunks (strong ETag known before rendering, 304,
immutable caching, X-Cache); the tile scheme is :mod:`worldgen.terrain.tiles`. ``?mode=biomes``
draws the biome colour mode (each column's biome, ``GET /v1/biomes``) over the same pixels, with
keys and ETags of its own; ``tiles.json`` lists every mode's URL template under ``modes``.

TileJSON is an entry point (:mod:`app.urls`): short-lived, it resolves the alias and names the
versioned tile URLs, absolute under ``WORLDGEN_PUBLIC_URL`` when that is set and root-relative
otherwise: never built from the request's ``Host`` header, which any client may spell.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from fastapi import APIRouter, Depends, Path, Query, Request, Response
from fastapi.responses import JSONResponse

from app import urls
from app.dependencies import SeedPath, get_service, get_settings
from app.disconnect import while_connected
from app.errors import PROBLEM_RESPONSE, redirect_problem
from app.negotiation import none_match
from app.responses import IMMUTABLE, canonical_path, canonical_redirect, head_or_get
from app.routes.chunks import REDIRECT_RESPONSE
from app.routing import StrictQueryRoute, add_get_and_head
from app.settings import Settings
from app.urls import SHORT_LIVED, WORLD_PREFIX, templates_of
from app.world_ref import WorldRef, query_world, versioned_world
from worldgen.service import ChunkService
from worldgen.service.tiles import MODES, PNG, TERRAIN, TileRequest
from worldgen.terrain import tiles
from worldgen.terrain.config import WORLD_XZ_LIMIT

router = APIRouter(tags=["maps"], route_class=StrictQueryRoute)

TILEJSON_VERSION = "3.0.0"
ATTRIBUTION = "worldgen: generated terrain"

ZoomPath = Annotated[
    int,
    Path(
        ge=0,
        le=tiles.MAX_ZOOM,
        description=f"Zoom, 0..{tiles.MAX_ZOOM}: {tiles.MAX_ZOOM} is one block per pixel, each "
        "lower zoom halves the resolution.",
        examples=[tiles.MAX_ZOOM],
    ),
]
TileIndex = Annotated[
    int,
    Path(
        description="Tile column (x: east) or row (y: block z, south); tile (z, x, y) covers "
        "blocks [x * 256 * 2^(6-z), (x + 1) * 256 * 2^(6-z)) and likewise for z. The range "
        "declared is the deepest zoom's; each zoom has its own (the 422 names it).",
        examples=[0],
        # Declared, not enforced here: the library's error names the bound of the tile's zoom.
        json_schema_extra=dict(
            zip(("minimum", "maximum"), tiles.tile_range(tiles.MAX_ZOOM), strict=True)
        ),
    ),
]
ModeQuery = Annotated[
    Literal["biomes"] | None,
    Query(
        description="Colour mode: left out, `terrain` (shaded height, materials, water); "
        "`biomes`, each column's biome colour as /v1/biomes lists it (black in a world without "
        "biomes). tiles.json lists each mode's URL template under `modes`."
    ),
]
TileJsonModeQuery = Annotated[
    Literal["terrain", "biomes"] | None,
    Query(description="The colour mode whose template `tiles` names (default `terrain`)."),
]

_HEADERS = {
    "ETag": {"description": "Strong ETag of the tile.", "schema": {"type": "string"}},
    "Cache-Control": {"description": IMMUTABLE, "schema": {"type": "string"}},
    "X-Cache": {
        "description": "Which tier answered: memory, disk, redis, postgres or miss (rendered).",
        "schema": {"type": "string", "enum": ["memory", "disk", "redis", "miss"]},
    },
}
TILE_RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {
        "description": "The tile: a 256 x 256 PNG.",
        "headers": _HEADERS,
        "content": {PNG: {"schema": {"type": "string", "format": "binary"}}},
    },
    304: {
        "description": "Not modified: the If-None-Match ETag is current.",
        "headers": {k: _HEADERS[k] for k in ("ETag", "Cache-Control")},
    },
    308: REDIRECT_RESPONSE,
    404: {"description": "Unknown preset, world or generator.", **PROBLEM_RESPONSE},
    422: {
        "description": "Bad seed, zoom or tile index (naming the bound), or an unknown query "
        "parameter.",
        **PROBLEM_RESPONSE,
    },
    503: {"description": "Overloaded: retry after the Retry-After seconds.", **PROBLEM_RESPONSE},
}


TILE_PATH = WORLD_PREFIX + "/tiles/{z}/{x}/{y}.png"
TILEJSON_PATH = "/v1/worlds/{seed}/tiles.json"


async def get_tile(
    request: Request,
    world: Annotated[WorldRef, Depends(versioned_world)],
    seed: SeedPath,
    z: ZoomPath,
    x: TileIndex,
    y: TileIndex,
    service: Annotated[ChunkService, Depends(get_service)],
    mode: ModeQuery = None,
) -> Response:
    """Serve one tile (GET), or only its headers (HEAD); a non-canonical spelling: 308 to the
    canonical URL."""
    prepared = service.prepare_tile(
        TileRequest(seed, z, x, y, world.preset, world.config, mode=mode or TERRAIN)
    )
    integers = {"generator": urls.GENERATOR, "seed": seed, "z": z, "x": x, "y": y}
    query = "" if mode is None else f"mode={mode}"
    canonical = canonical_redirect(request, TILE_PATH, integers, query)
    if canonical is not None:
        return canonical
    headers = {"ETag": prepared.etag, "Cache-Control": IMMUTABLE}
    if none_match(request.headers.get("if-none-match"), prepared.etag):
        return Response(status_code=304, headers=headers)
    result = await while_connected(request, service.fetch_tile(prepared))
    headers["X-Cache"] = result.cache
    return head_or_get(request.method, result.data, PNG, headers)


_TILE_DESCRIPTION = (
    "256 x 256 px of the same picture as `worldgen map` and `map.png` (shaded height, "
    "materials, water), in world block coordinates: x east, z south. Cached like chunks."
)
add_get_and_head(
    router,
    TILE_PATH,
    get_tile,
    name="tile",
    summary="One slippy-map tile of the top-down map",
    head_summary="The headers of one tile (size, ETag) without its body",
    description=_TILE_DESCRIPTION,
    responses=TILE_RESPONSES,
    response_class=Response,
)


async def get_tilejson(
    request: Request,
    seed: SeedPath,
    world: Annotated[WorldRef, Depends(query_world)],
    service: Annotated[ChunkService, Depends(get_service)],
    settings: Annotated[Settings, Depends(get_settings)],
    mode: TileJsonModeQuery = None,
) -> Response:
    """The world's TileJSON document (GET), or only its headers (HEAD): an entry point,
    short-lived; a non-canonical seed: 308 to the canonical URL."""
    canonical = canonical_path(TILEJSON_PATH, request.path_params, {"seed": seed})
    if canonical is not None:
        query = request.url.query
        return canonical_redirect_to(canonical + (f"?{query}" if query else ""), request)
    service.prepare_tile(TileRequest(seed, tiles.MAX_ZOOM, 0, 0, world.preset, world.config))
    template = templates_of(world.segment, seed, settings.public_url or "")["tile"]
    tile = template.replace("{?mode}", "")
    edge = WORLD_XZ_LIMIT - (tiles.TILE_PIXELS << tiles.MAX_ZOOM)
    chosen = mode or TERRAIN
    modes = {name: [tile if name == TERRAIN else f"{tile}?mode={name}"] for name in MODES}
    document = {
        "tilejson": TILEJSON_VERSION,
        "name": f"worldgen {seed} ({world.label})" + ("" if chosen == TERRAIN else f" {chosen}"),
        "tiles": modes[chosen],
        "modes": modes,
        "scheme": "xyz",
        "minzoom": 0,
        "maxzoom": tiles.MAX_ZOOM,
        "bounds": [-edge, -edge, edge, edge],
        "center": [0, 0, tiles.MAX_ZOOM - 2],
        "attribution": ATTRIBUTION,
    }
    body = JSONResponse(document).body
    return head_or_get(
        request.method, bytes(body), "application/json", {"Cache-Control": SHORT_LIVED}
    )


def canonical_redirect_to(location: str, request: Request) -> Response:
    """The 308 of a non-canonical seed in an entry point's URL."""
    return redirect_problem(location, "the canonical spelling of this URL", request.url.path)


_TILEJSON_RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {
        "description": "The TileJSON document.",
        "content": {
            "application/json": {"schema": {"type": "object", "additionalProperties": True}}
        },
    },
    308: REDIRECT_RESPONSE,
    404: {"description": "Unknown preset or world.", **PROBLEM_RESPONSE},
    422: {"description": "Bad seed, or both world and preset.", **PROBLEM_RESPONSE},
}
_TILEJSON_DESCRIPTION = (
    "The tile URL template, zooms, and bounds in blocks as [min x, min z, max x, max z] "
    "(x east, z south; not longitude and latitude): for map clients such as Leaflet "
    "with `L.CRS.Simple`."
)
add_get_and_head(
    router,
    TILEJSON_PATH,
    get_tilejson,
    name="tilejson",
    summary="TileJSON 3.0 of a world's tiles",
    head_summary="The headers of a world's TileJSON document without its body",
    description=_TILEJSON_DESCRIPTION,
    responses=_TILEJSON_RESPONSES,
    response_class=Response,
)
