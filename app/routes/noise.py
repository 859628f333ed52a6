"""``GET /v1/noise/{family}.png``: a noise texture (tileable on request), cached like chunks."""

from __future__ import annotations

import dataclasses
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Path, Query, Request, Response

from app.dependencies import get_service
from app.errors import PROBLEM_RESPONSE
from app.negotiation import none_match
from app.responses import IMMUTABLE
from worldgen.noise import SEED_MAX, SEED_MIN, texture
from worldgen.noise.fractal import MAX_OCTAVES
from worldgen.service import ChunkService
from worldgen.service.textures import MAX_SIZE, TextureRequest, fetch_texture, prepare_texture

router = APIRouter(tags=["noise"])

_BINARY = {"schema": {"type": "string", "format": "binary"}}
_HEADERS = {
    "ETag": {"description": "Strong ETag of the texture", "schema": {"type": "string"}},
    "Cache-Control": {"description": IMMUTABLE, "schema": {"type": "string"}},
    "X-Cache": {
        "description": "Which tier answered: memory, disk, redis or miss (rendered).",
        "schema": {"type": "string", "enum": ["memory", "disk", "redis", "miss"]},
    },
}
RESPONSES: dict[int | str, dict[str, Any]] = {
    200: {
        "description": "The texture as a grayscale PNG.",
        "headers": _HEADERS,
        "content": {"image/png": _BINARY},
    },
    304: {
        "description": "Not modified: the If-None-Match ETag is current.",
        "headers": {k: _HEADERS[k] for k in ("ETag", "Cache-Control")},
    },
    404: {"description": "Unknown noise family.", **PROBLEM_RESPONSE},
    422: {
        "description": "Bad seed, size, frequency, octaves or period.",
        **PROBLEM_RESPONSE,
    },
}


@dataclasses.dataclass(frozen=True)
class NoiseQuery:
    """Query parameters of a noise texture."""

    seed: int
    size: int
    frequency: float
    octaves: int
    period: int | None


async def noise_query(
    seed: Annotated[
        int,
        Query(ge=SEED_MIN, le=SEED_MAX, description="Noise seed (signed 64-bit).", examples=[0]),
    ] = 0,
    size: Annotated[
        int, Query(ge=1, le=MAX_SIZE, description=f"Pixels per side, 1..{MAX_SIZE}.")
    ] = 256,
    frequency: Annotated[
        float,
        Query(
            ge=texture.MIN_FREQUENCY,
            le=texture.MAX_FREQUENCY,
            description=(
                "World units per pixel, in "
                f"[{texture.MIN_FREQUENCY}, {texture.MAX_FREQUENCY}]: pixel (i, j) samples "
                "(i, j) * frequency."
            ),
        ),
    ] = 1 / 32,
    octaves: Annotated[
        int,
        Query(
            ge=1,
            le=MAX_OCTAVES,
            description=f"fBm octaves, 1..{MAX_OCTAVES} (lacunarity 2, gain 1/2).",
        ),
    ] = 1,
    period: Annotated[
        int | None,
        Query(
            ge=1,
            le=MAX_SIZE,
            description=(
                "Repeat every `period` pixels on both axes (size a multiple of it: the image "
                "tiles). For perlin and value, period * frequency must also be a whole number "
                "of lattice cells (else 422)."
            ),
        ),
    ] = None,
) -> NoiseQuery:
    """The texture route's query parameters, grouped."""
    return NoiseQuery(seed, size, frequency, octaves, period)


FamilyPath = Annotated[
    str,
    Path(
        description="Noise family: " + ", ".join(texture.FAMILIES) + ".",
        examples=["perlin"],
        max_length=32,
    ),
]


@router.get(
    "/v1/noise/{family}.png",
    operation_id="get_noise_texture",
    summary="A noise texture",
    description=(
        "`size` x `size` pixels of fBm noise of one family as a grayscale PNG, the same image "
        "as `worldgen texture`: tileable with `period`. Cached like chunks (ETag, immutable)."
    ),
    responses=RESPONSES,
    response_class=Response,
)
async def get_noise_texture(
    request: Request,
    family: FamilyPath,
    query: Annotated[NoiseQuery, Depends(noise_query)],
    service: Annotated[ChunkService, Depends(get_service)],
) -> Response:
    """Serve one noise texture."""
    prepared = prepare_texture(
        TextureRequest(family, query.seed, query.size, query.frequency, query.octaves, query.period)
    )
    headers = {"ETag": prepared.etag, "Cache-Control": IMMUTABLE}
    if none_match(request.headers.get("if-none-match"), prepared.etag):
        return Response(status_code=304, headers=headers)
    result = await fetch_texture(service.store, prepared)
    headers["X-Cache"] = result.cache
    return Response(result.data, media_type=result.content_type, headers=headers)
