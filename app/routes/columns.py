"""The column index and height tiles of a level of detail, cached like chunks.

- ``GET/HEAD /v1/worlds/{seed}/lod/{lod}/columns/{cx}/{cz}.json``: the cy ranges of chunk
  column (cx, cz) holding the top surface and any surface (conservative);
- ``GET/HEAD /v1/worlds/{seed}/lod/{lod}/columns/regions/{rx}/{rz}.json``: the same for the
  16 x 16 chunk columns of region (rx, rz) at once;
- ``GET/HEAD /v1/worlds/{seed}/lod/{lod}/heights/{cx}/{cz}.{fmt}``: the top voxel, its
  material and the water depth of the 32 x 32 columns of chunk column (cx, cz), 2^lod blocks
  apart, as ``bin``, ``npy`` or ``png`` (:mod:`worldgen.formats.heights`).

Strong ETag known before any work, 304, immutable caching, X-Cache, compression by
Accept-Encoding (not of ``png``), the ``preset`` query and 308 redirects of non-canonical
integers, as for chunks; bad input is a problem document.
"""

from __future__ import annotations

import dataclasses
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Path, Query, Request, Response

from app.dependencies import SeedPath, get_service
from app.errors import PROBLEM_RESPONSE
from app.negotiation import choose_encoding, none_match
from app.responses import IMMUTABLE, canonical_path, chunk_response, redirect_response
from app.routes.worlds import world_config
from worldgen.errors import InvalidArgumentValue
from worldgen.formats.heights import MEDIA_TYPES
from worldgen.service import ChunkService
from worldgen.service.columns import ColumnRequest, fetch_columns, prepare_columns
from worldgen.terrain.columns import REGION_COLUMNS
from worldgen.terrain.config import WorldConfig
from worldgen.terrain.lod import MAX_LOD

router = APIRouter(tags=["columns"])

COLUMN_PATH = "/v1/worlds/{seed}/lod/{lod}/columns/{cx}/{cz}.json"
REGION_PATH = "/v1/worlds/{seed}/lod/{lod}/columns/regions/{rx}/{rz}.json"
HEIGHTS_PATH = "/v1/worlds/{seed}/lod/{lod}/heights/{cx}/{cz}.{fmt}"

LEVELS = {str(level): level for level in range(10)}
"""The spellings of a level in a URL: one digit (the library names the bound of 7 to 9)."""
LodPath = Annotated[
    str,
    Path(
        description=(
            f"Level of detail, 0..{MAX_LOD}, one digit: a chunk column of level k is 32 * 2^k "
            "blocks on a side."
        ),
        examples=["2"],
        json_schema_extra={"type": "integer", "minimum": 0, "maximum": MAX_LOD},
    ),
]
_AT_LEVEL = "; the range of level 0, divided by 2^lod at level lod (the 422 names it)"
ColumnPath = Annotated[
    int,
    Path(
        description="Chunk column x or z: owns blocks [c * 32 * 2^lod, (c + 1) * 32 * 2^lod)"
        + _AT_LEVEL,
        examples=[0],
        json_schema_extra={"minimum": -(2**20), "maximum": 2**20 - 1},
    ),
]
RegionPath = Annotated[
    int,
    Path(
        description=f"Region x or z: region r holds chunk columns [r * {REGION_COLUMNS}, "
        f"(r + 1) * {REGION_COLUMNS})" + _AT_LEVEL,
        examples=[0],
        json_schema_extra={
            "minimum": -(2**20) // REGION_COLUMNS,
            "maximum": 2**20 // REGION_COLUMNS - 1,
        },
    ),
]
HeightsFormatPath = Annotated[
    str,
    Path(
        description="Height tile format: " + ", ".join(MEDIA_TYPES) + ".",
        examples=["bin"],
        max_length=16,
        json_schema_extra={"pattern": "^[a-z]{1,16}$"},
    ),
]
PresetQuery = Annotated[
    str,
    Query(description="World preset (see /v1/presets).", examples=["default"], max_length=64),
]

_HEADERS = {
    "ETag": {"description": "Strong ETag of the body.", "schema": {"type": "string"}},
    "Cache-Control": {"description": IMMUTABLE, "schema": {"type": "string"}},
    "Vary": {"description": "Accept-Encoding", "schema": {"type": "string"}},
    "X-Cache": {
        "description": "Which tier answered: memory, disk, redis, postgres or miss (computed).",
        "schema": {"type": "string", "enum": ["memory", "disk", "redis", "postgres", "miss"]},
    },
}
_REDIRECT = {
    "description": "Permanent redirect to the canonical URL (an integer spelt as `+5`, `05`, "
    "`-0`); the query string is kept.",
    "headers": {"Location": {"description": "The canonical URL.", "schema": {"type": "string"}}},
    **PROBLEM_RESPONSE,
}


def _responses(content: dict[str, Any], what: str) -> dict[int | str, dict[str, Any]]:
    return {
        200: {"description": what, "headers": _HEADERS, "content": content},
        304: {
            "description": "Not modified: the If-None-Match ETag is current.",
            "headers": {k: _HEADERS[k] for k in ("ETag", "Cache-Control", "Vary")},
        },
        308: _REDIRECT,
        404: {"description": "Unknown format, preset or world.", **PROBLEM_RESPONSE},
        422: {
            "description": "Bad seed or level, coordinates outside the world at that level, "
            "or both world and preset.",
            **PROBLEM_RESPONSE,
        },
        503: {
            "description": "Overloaded: retry after the Retry-After seconds.",
            **PROBLEM_RESPONSE,
        },
    }


_JSON = {"application/json": {"schema": {"type": "object", "additionalProperties": True}}}
_BINARY = {"schema": {"type": "string", "format": "binary"}}


def parse_lod(text: str) -> int:
    """The level a URL spells (one digit); else ``InvalidArgumentValue`` naming the bound."""
    level = LEVELS.get(text)
    if level is None:
        raise InvalidArgumentValue(
            f"lod must be an integer in [0, {MAX_LOD}] written as one digit, got {text!r}",
            parameter="lod",
        )
    return level


async def _serve(
    request: Request,
    template: str,
    integers: dict[str, int],
    columns: ColumnRequest,
    service: ChunkService,
) -> Response:
    """The shared body of the routes: redirect, validate, 304, or the (cached) body."""
    canonical = canonical_path(template, request.path_params, integers)
    if canonical is not None:
        return redirect_response(
            canonical, request.scope["query_string"], tuple(integers), request.scope["path"]
        )
    encoding = choose_encoding(request.headers.get("accept-encoding"))
    prepared = prepare_columns(dataclasses.replace(columns, encoding=encoding))
    if none_match(request.headers.get("if-none-match"), prepared.etag):
        return chunk_response(request.method, prepared.etag)
    result = await fetch_columns(service, prepared)
    return chunk_response(request.method, prepared.etag, result)


async def get_column(
    request: Request,
    seed: SeedPath,
    lod: LodPath,
    cx: ColumnPath,
    cz: ColumnPath,
    service: Annotated[ChunkService, Depends(get_service)],
    config: Annotated[WorldConfig | None, Depends(world_config)],
    preset: PresetQuery = "default",
) -> Response:
    """The index of one chunk column."""
    columns = ColumnRequest(seed, parse_lod(lod), cx, cz, "column", "json", preset, config=config)
    integers = {"seed": seed, "cx": cx, "cz": cz}
    return await _serve(request, COLUMN_PATH, integers, columns, service)


async def get_region(
    request: Request,
    seed: SeedPath,
    lod: LodPath,
    rx: RegionPath,
    rz: RegionPath,
    service: Annotated[ChunkService, Depends(get_service)],
    config: Annotated[WorldConfig | None, Depends(world_config)],
    preset: PresetQuery = "default",
) -> Response:
    """The index of the 16 x 16 chunk columns of one region."""
    columns = ColumnRequest(seed, parse_lod(lod), rx, rz, "region", "json", preset, config=config)
    integers = {"seed": seed, "rx": rx, "rz": rz}
    return await _serve(request, REGION_PATH, integers, columns, service)


async def get_heights(
    request: Request,
    seed: SeedPath,
    lod: LodPath,
    cx: ColumnPath,
    cz: ColumnPath,
    fmt: HeightsFormatPath,
    service: Annotated[ChunkService, Depends(get_service)],
    config: Annotated[WorldConfig | None, Depends(world_config)],
    preset: PresetQuery = "default",
) -> Response:
    """The height tile of one chunk column."""
    columns = ColumnRequest(seed, parse_lod(lod), cx, cz, "heights", fmt, preset, config=config)
    integers = {"seed": seed, "cx": cx, "cz": cz}
    return await _serve(request, HEIGHTS_PATH, integers, columns, service)


_CONSERVATIVE = (
    "Conservative: a listed chunk may be empty, a chunk with triangles (terrain, water, or a "
    "transition part) is never left out of `any_surface`; `surface` lists the chunks the "
    "terrain's top surface and the sea's surface may cross (where a cave opens to the sky, "
    "its walls continue into `any_surface` only). Chunks above are sky, below solid."
)
_ROUTES = (
    (
        COLUMN_PATH,
        get_column,
        "column",
        "The cy ranges of one chunk column holding terrain",
        "For the chunk column (cx, cz) of level `lod`: `surface` and `any_surface`, each "
        "{cy_min, cy_max} inclusive, in chunks of that level. " + _CONSERVATIVE,
        _responses(_JSON, "The column's index."),
    ),
    (
        REGION_PATH,
        get_region,
        "column_region",
        f"The cy ranges of {REGION_COLUMNS} x {REGION_COLUMNS} chunk columns",
        f"Region (rx, rz) of level `lod`: the chunk columns cx = rx * {REGION_COLUMNS} + i, "
        f"cz = rz * {REGION_COLUMNS} + j; `surface_min`, `surface_max`, `any_min` and "
        "`any_max` are [j][i] arrays, each entry what the column's own index says. "
        + _CONSERVATIVE,
        _responses(_JSON, "The region's index."),
    ),
    (
        HEIGHTS_PATH,
        get_heights,
        "heights",
        "The top surface of one chunk column, 2^lod blocks apart",
        "Per column x = cx * 32 * 2^lod + i * 2^lod (likewise z), [z][x]: the y of the top "
        "solid voxel, its material and the water depth above it, exactly as the level-0 "
        'chunks have them. `bin`: 16-byte header ("WGHT", version 1, lod, N, origin x and '
        "z) then int32 heights, uint16 water depths, uint8 materials, little-endian; `npy`: "
        "an (N, N) structured array (height <i4, water_depth <u2, material u1); `png`: "
        "16-bit grayscale, height + 32768.",
        _responses(
            dict.fromkeys(MEDIA_TYPES.values(), _BINARY),
            "The height tile.",
        ),
    ),
)
for _path, _endpoint, _name, _summary, _description, _responses_of in _ROUTES:
    for _method in ("GET", "HEAD"):
        router.add_api_route(
            _path,
            _endpoint,
            methods=[_method],
            operation_id=f"{_method.lower()}_{_name}",
            summary=_summary if _method == "GET" else f"{_summary}: headers only",
            description=_description,
            responses=_responses_of,
            response_class=Response,
        )
