"""Request dependencies: the app's state, and grouped, documented parameters."""

from __future__ import annotations

import dataclasses
from typing import Annotated, Literal

from fastapi import Path, Query, Request

from app.settings import Settings
from worldgen.noise import SEED_MAX, SEED_MIN
from worldgen.service import ChunkService
from worldgen.terrain import topdown

SeedPath = Annotated[
    int,
    Path(
        ge=SEED_MIN,
        le=SEED_MAX,
        description="World seed: a signed 64-bit integer.",
        examples=[42],
    ),
]
ChunkCoordinate = Annotated[
    int,
    Path(
        description="Chunk coordinate (chunk (cx, cy, cz) owns blocks [c*32, c*32 + 32)).",
        examples=[0],
    ),
]


# Dependencies are coroutines: FastAPI runs plain functions (and classes) in a thread pool,
# two thread hops that cost more than the rest of a cache hit.


async def get_settings(request: Request) -> Settings:
    """The settings the app was created with."""
    settings: Settings = request.app.state.settings
    return settings


async def get_service(request: Request) -> ChunkService:
    """The chunk service facade of this process."""
    service: ChunkService = request.app.state.service
    return service


@dataclasses.dataclass(frozen=True)
class ChunkQuery:
    """Query parameters shared by the chunk endpoints."""

    preset: str
    quantize: bool
    compression: str = "none"


async def chunk_query(
    preset: Annotated[
        str,
        Query(
            description="World preset (see /v1/presets).",
            examples=["default"],
            max_length=64,
        ),
    ] = "default",
    quantize: Annotated[
        bool,
        Query(description="glb only: KHR_mesh_quantization (integer positions, int8 normals)."),
    ] = False,
    compression: Annotated[
        Literal["none", "meshopt"],
        Query(
            description="glb only: `meshopt` writes EXT_meshopt_compression (required) over "
            "KHR_mesh_quantization (implied): about a quarter of the quantized bytes; clients "
            "need a meshopt decoder (three.js: GLTFLoader.setMeshoptDecoder)."
        ),
    ] = "none",
) -> ChunkQuery:
    """The chunk endpoints' query parameters, grouped."""
    return ChunkQuery(preset, quantize, compression)


@dataclasses.dataclass(frozen=True)
class MapQuery:
    """Query parameters of the map picture."""

    x: int
    z: int
    size: int
    scale: int
    preset: str


async def map_query(
    x: Annotated[int, Query(description="Block x of the centre.", examples=[0])] = 0,
    z: Annotated[int, Query(description="Block z of the centre.", examples=[0])] = 0,
    size: Annotated[
        int,
        Query(description=f"Pixels per side, 1..{topdown.MAX_SIZE}.", examples=[256]),
    ] = 256,
    scale: Annotated[
        int,
        Query(
            description=(
                f"Blocks per pixel, 1..{topdown.MAX_SCALE}; size * scale at most "
                f"{topdown.MAX_EXTENT} blocks."
            ),
            examples=[1],
        ),
    ] = 1,
    preset: Annotated[
        str,
        Query(description="World preset (see /v1/presets).", examples=["default"], max_length=64),
    ] = "default",
) -> MapQuery:
    """The map's query parameters (the limits of ``worldgen map``), grouped."""
    return MapQuery(x, z, size, scale, preset)
