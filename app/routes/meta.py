"""Reference data for clients: presets, the material palette, the biomes, and the service's
limits."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Depends, Path
from pydantic import BaseModel

from app.dependencies import MAX_PRESET_LENGTH, get_service, get_settings
from app.errors import PROBLEM_RESPONSE
from app.routes import worlds
from app.settings import Settings
from worldgen import GENERATOR_VERSION, __version__
from worldgen.formats import compression
from worldgen.formats.chunk import FORMATS
from worldgen.service import ChunkService
from worldgen.terrain import biomes, materials, presets
from worldgen.terrain.config import CHUNK_SIZES, WORLD_XZ_LIMIT
from worldgen.terrain.lod import FACES, MAX_LOD

router = APIRouter(tags=["reference"])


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


@router.get("/v1/presets", summary="The world presets")
async def list_presets() -> list[PresetEntry]:
    """Every preset once: name, description, config digest (part of every chunk's ETag),
    version, and the pinned name ``name@version`` that always means this very config (the
    plain name may move to a newer version; ``?preset=default@1`` never does). Every URL that
    takes a preset takes plain and pinned names alike; a plain name and its pinned name are one
    world (same digest, same bytes and ETags)."""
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


@router.get(
    "/v1/presets/{name}",
    summary="One preset's full configuration",
    responses={404: {"description": "Unknown preset.", **PROBLEM_RESPONSE}},
)
async def get_preset(
    name: Annotated[
        str, Path(description="Preset name.", examples=["default"], max_length=MAX_PRESET_LENGTH)
    ],
) -> dict[str, Any]:
    """The preset's ``WorldConfig`` as JSON (every tunable of its terrain)."""
    return presets.get(name).to_json()


@router.get("/v1/materials", summary="The material palette")
async def list_materials() -> list[dict[str, object]]:
    """Material ids as they appear in voxel bytes, with names and sRGB colours."""
    return [material.to_json() for material in materials.PALETTE]


@router.get("/v1/biomes", summary="The biomes")
async def list_biomes() -> list[BiomeEntry]:
    """Biome ids as they appear in ``.biomes`` chunks, json metadata and biome map tiles, with
    names and sRGB map colours. A world without biomes has the id 255 in every column."""
    return [BiomeEntry(id=b.id, name=b.name, color=list(b.color)) for b in biomes.BIOMES]


@router.get("/v1/info", summary="Generator version, chunk layout, bounds, formats and limits")
async def info(
    settings: Annotated[Settings, Depends(get_settings)],
    service: Annotated[ChunkService, Depends(get_service)],
) -> dict[str, Any]:
    """What a client needs to know before asking for chunks (``max_lod``: the levels of the LOD
    chunk URLs are 0..max_lod; ``lod_faces``: the order of a LOD GLB's morph targets)."""
    return {
        "service": "worldgen",
        "version": __version__,
        "generator_version": GENERATOR_VERSION,
        "chunk_size": presets.get("default").chunk_size,
        "chunk_sizes": list(CHUNK_SIZES),
        "axes": "Y up, right-handed; arrays [y][z][x], x fastest",
        "max_lod": MAX_LOD,
        "lod_faces": list(FACES),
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
