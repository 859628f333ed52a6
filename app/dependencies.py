"""Request dependencies: the app's state, and grouped, documented parameters."""

from __future__ import annotations

import dataclasses
from typing import Annotated

from fastapi import Path, Query, Request

from app.settings import Settings
from worldgen.noise._api import SEED_MAX, SEED_MIN
from worldgen.service import ChunkService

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


def get_settings(request: Request) -> Settings:
    """The settings the app was created with."""
    settings: Settings = request.app.state.settings
    return settings


def get_service(request: Request) -> ChunkService:
    """The chunk service facade of this process."""
    service: ChunkService = request.app.state.service
    return service


@dataclasses.dataclass
class ChunkQuery:
    """Query parameters shared by the chunk endpoints."""

    preset: Annotated[
        str,
        Query(
            description="World preset (see /v1/presets).",
            examples=["default"],
            max_length=64,
        ),
    ] = "default"
    quantize: Annotated[
        bool,
        Query(description="glb only: KHR_mesh_quantization (integer positions, int8 normals)."),
    ] = False
