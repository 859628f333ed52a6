"""Reference data for clients: presets, the material palette, the biomes, and ``/v1/info``:
the service's generator, URL templates (:mod:`app.urls`) and limits.

These are entry points, short-lived (``app.urls.SHORT_LIVED``), except a pinned preset's config
(``/v1/presets/default@2``), which never changes; a plain preset name there is an alias, a 308
to its pinned name."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Path, Response
from pydantic import BaseModel

from app import urls
from app.dependencies import get_service, get_settings
from app.errors import PROBLEM_RESPONSE
from app.responses import IMMUTABLE
from app.routes import worlds
from app.routing import StrictQueryRoute, add_get_and_head
from app.settings import Settings
from app.world_ref import MAX_PRESET_LENGTH, Redirect
from worldgen import GENERATOR_VERSION, __version__
from worldgen.formats import block_textures, compression
from worldgen.formats.chunk import FORMATS
from worldgen.service import ChunkService
from worldgen.terrain import biomes, materials, presets
from worldgen.terrain.config import CHUNK_SIZES, WORLD_XZ_LIMIT
from worldgen.terrain.lod import FACES, MAX_LOD

router = APIRouter(tags=["reference"], route_class=StrictQueryRoute)


class PresetEntry(BaseModel):
    """One preset of ``/v1/presets``."""

    name: str
    description: str
    digest: str
    version: int
    pinned: str


class BiomeEntry(BaseModel):
    """One biome of ``/v1/biomes``: its id (the byte of ``.biomes`` chunks), name and sRGB map
    colour [r, g, b]."""

    id: int
    name: str
    color: list[int]


async def list_presets(response: Response) -> list[PresetEntry]:
    """Every preset once: its name (a plain name, an alias of its family's latest version, or
    a pinned name no alias stands for), description, config digest (part of every chunk's
    ETag), version, and the pinned name ``name@version`` that always means this very config
    (the one versioned URLs name: the plain name moves to a newer version when one is
    added)."""
    response.headers["Cache-Control"] = urls.SHORT_LIVED
    return [
        PresetEntry(
            name=name,
            description=presets.get(name).description,
            digest=presets.get(name).digest(),
            version=presets.version(name),
            pinned=presets.pinned(name),
        )
        for name in presets.names()
    ]


add_get_and_head(
    router,
    "/v1/presets",
    list_presets,
    name="presets",
    summary="The world presets",
)


async def get_preset(
    name: Annotated[
        str,
        Path(description="Preset name.", examples=["default@2"], max_length=MAX_PRESET_LENGTH),
    ],
    response: Response,
) -> dict[str, Any]:
    """The preset's ``WorldConfig`` as JSON (every tunable of its terrain): immutable under
    its pinned name; a plain name is redirected to it."""
    pinned = presets.pinned(name)
    if pinned != name:
        raise Redirect(f"/v1/presets/{pinned}", f"{name!r} is an alias of {pinned!r}")
    response.headers["Cache-Control"] = IMMUTABLE
    return presets.get(name).to_json()


add_get_and_head(
    router,
    "/v1/presets/{name}",
    get_preset,
    name="preset",
    summary="One preset's full configuration",
    responses={
        308: {"description": "A plain name: to its pinned name (short-lived).", **PROBLEM_RESPONSE},
        404: {"description": "Unknown preset.", **PROBLEM_RESPONSE},
    },
)


async def list_materials(response: Response) -> list[dict[str, object]]:
    """Material ids as they appear in voxel bytes, with names and sRGB colours."""
    response.headers["Cache-Control"] = urls.SHORT_LIVED
    return [material.to_json() for material in materials.PALETTE]


add_get_and_head(
    router,
    "/v1/materials",
    list_materials,
    name="materials",
    summary="The material palette",
)


async def list_biomes(response: Response) -> list[BiomeEntry]:
    """Biome ids as they appear in ``.biomes`` chunks, json metadata and biome map tiles, with
    names and sRGB map colours. A world without biomes has the id 255 in every column."""
    response.headers["Cache-Control"] = urls.SHORT_LIVED
    return [BiomeEntry(id=b.id, name=b.name, color=list(b.color)) for b in biomes.BIOMES]


add_get_and_head(
    router,
    "/v1/biomes",
    list_biomes,
    name="biomes",
    summary="The biomes",
)


async def info(
    settings: Annotated[Settings, Depends(get_settings)],
    service: Annotated[ChunkService, Depends(get_service)],
    response: Response,
) -> dict[str, Any]:
    """What a client needs to know before asking for chunks: the generator this server serves
    and the URL templates of every resource (``templates``: RFC 6570, ``{world}`` a pinned
    preset or a custom world's id, ``{seed}`` the seed; ``descriptor`` gives one world's
    templates with its alias resolved), ``max_lod`` (the levels of the LOD chunk URLs are
    0..max_lod) and ``lod_faces`` (the order of a LOD GLB's morph targets). Short-lived."""
    response.headers["Cache-Control"] = urls.SHORT_LIVED
    return {
        "service": "worldgen",
        "version": __version__,
        "generator_version": GENERATOR_VERSION,
        "generators": list(urls.GENERATORS_SERVED),
        "templates": {
            **urls.world_templates(),
            "noise": urls.NOISE.replace("{generator}", str(urls.GENERATOR))
            + "{?frequency,octaves,period,seed,size}",
            "texture": urls.TEXTURE.replace("{generator}", str(urls.GENERATOR)),
            "descriptor": urls.DESCRIPTOR,
            "tilejson": urls.TILEJSON,
        },
        "aliases": dict(presets.ALIASES),
        "chunk_size": presets.get("default").chunk_size,
        "chunk_sizes": list(CHUNK_SIZES),
        "axes": "Y up, right-handed; arrays [y][z][x], x fastest",
        "max_lod": MAX_LOD,
        "lod_faces": list(FACES),
        "textures": list(block_textures.texture_names()),
        "bounds": {
            "x": [-WORLD_XZ_LIMIT, WORLD_XZ_LIMIT],
            "z": [-WORLD_XZ_LIMIT, WORLD_XZ_LIMIT],
            "y": {
                name: [presets.get(name).min_y, presets.get(name).max_y] for name in presets.names()
            },
        },
        "formats": {name: f.content_type for name, f in FORMATS.items()},
        "encodings": [compression.IDENTITY, *compression.available_encodings()],
        "limits": {
            "batch_max_chunks": settings.batch_max_chunks,
            "worlds": worlds.limits(settings),
            "queue_limit": service.queue_limit,
            "generation_threads": service.workers,
        },
    }


add_get_and_head(
    router,
    "/v1/info",
    info,
    name="info",
    summary="Generator version, URL templates, chunk layout, bounds, formats and limits",
)
