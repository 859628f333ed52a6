"""``GET``/``HEAD /v1/g/{generator}/noise/{family}.png``: a noise texture (tileable on request),
cached like chunks. The generator names its bytes (:mod:`app.urls`): canonical integers and
options (defaults left out, ``frequency`` as Python's shortest ``repr`` of it), or a 308."""

from __future__ import annotations

import dataclasses
from typing import Annotated, Any

from fastapi import APIRouter, Depends, Path, Query, Request, Response

from app import urls
from app.dependencies import get_service
from app.disconnect import while_connected
from app.errors import PROBLEM_RESPONSE
from app.negotiation import none_match
from app.responses import IMMUTABLE, canonical_redirect, head_or_get
from app.routes.chunks import REDIRECT_RESPONSE
from app.routing import StrictQueryRoute, add_get_and_head
from app.world_ref import GeneratorPath, check_generator
from worldgen.noise import SEED_MAX, SEED_MIN, texture
from worldgen.noise.fractal import MAX_OCTAVES
from worldgen.service import ChunkService
from worldgen.service.textures import MAX_SIZE, TextureRequest, fetch_texture, prepare_texture

router = APIRouter(tags=["noise"], route_class=StrictQueryRoute)

NOISE_PATH = urls.GENERATOR_PREFIX + "/noise/{family}.png"
NOISE_DEFAULTS: dict[str, object] = {
    "frequency": 1 / 32,
    "octaves": 1,
    "period": None,
    "seed": 0,
    "size": 256,
}
"""A texture's options when left out (left out of its canonical URL when so)."""

_BINARY = {"schema": {"type": "string", "format": "binary"}}
_HEADERS = {
    "ETag": {"description": "Strong ETag of the texture", "schema": {"type": "string"}},
    "Cache-Control": {"description": IMMUTABLE, "schema": {"type": "string"}},
    "X-Cache": {
        "description": "Which tier answered: memory, disk, redis, postgres or miss (rendered).",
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
    308: REDIRECT_RESPONSE,
    404: {"description": "Unknown noise family or generator.", **PROBLEM_RESPONSE},
    422: {
        "description": "Bad seed, size, frequency, octaves or period, or an unknown query "
        "parameter.",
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

    def canonical(self) -> str:
        """The canonical query (no ``?``): defaults left out, names in alphabetical order."""
        values = {
            name: None if value == NOISE_DEFAULTS[name] else value
            for name, value in dataclasses.asdict(self).items()
        }
        return urls.expand("{?frequency,octaves,period,seed,size}", values).removeprefix("?")


async def noise_query(
    seed: Annotated[
        int,
        Query(ge=SEED_MIN, le=SEED_MAX, description="Noise seed (signed 64-bit).", examples=[0]),
    ] = 0,  # NOISE_DEFAULTS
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


_DESCRIPTION = (
    "`size` x `size` pixels of fBm noise of one family as a grayscale PNG, the same image as "
    "`worldgen texture`: tileable with `period`. Cached like chunks (ETag, immutable)."
)


async def get_noise_texture(
    request: Request,
    generator: GeneratorPath,
    family: FamilyPath,
    query: Annotated[NoiseQuery, Depends(noise_query)],
    service: Annotated[ChunkService, Depends(get_service)],
) -> Response:
    """Serve one noise texture (GET), or only its headers (HEAD)."""
    check_generator(generator)
    prepared = prepare_texture(
        TextureRequest(family, query.seed, query.size, query.frequency, query.octaves, query.period)
    )
    canonical = canonical_redirect(
        request, NOISE_PATH, {"generator": urls.GENERATOR}, query.canonical()
    )
    if canonical is not None:
        return canonical
    headers = {"ETag": prepared.etag, "Cache-Control": IMMUTABLE}
    if none_match(request.headers.get("if-none-match"), prepared.etag):
        return Response(status_code=304, headers=headers)
    result = await while_connected(request, fetch_texture(service, prepared))
    headers["X-Cache"] = result.cache
    return head_or_get(request.method, result.data, result.content_type, headers)


add_get_and_head(
    router,
    NOISE_PATH,
    get_noise_texture,
    name="noise_texture",
    summary="A noise texture",
    head_summary="The headers of a noise texture without its body",
    description=_DESCRIPTION,
    responses=RESPONSES,
    response_class=Response,
)
