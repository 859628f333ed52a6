"""Request dependencies: the app's state, and grouped, documented parameters."""

from __future__ import annotations

import dataclasses
from typing import Annotated, Any, Literal

from fastapi import Depends, Path, Query, Request

from app.settings import Settings
from worldgen.mesh.faces import FACES_PATTERN
from worldgen.noise import SEED_MAX, SEED_MIN
from worldgen.service import ChunkService
from worldgen.terrain import presets, topdown
from worldgen.terrain.config import WORLD_XZ_LIMIT
from worldgen.terrain.lod import FACES, NO_FACES, parse_faces

MAX_PRESET_LENGTH = 64
"""Longest preset name accepted: the longest preset is 9 characters (``default@2``); the bound
keeps arbitrary strings out of the error messages and the world cache's keys."""

PRESET_DESCRIPTION = (
    "World preset (see /v1/presets): a plain name (`default`), which may move to a newer "
    "version, or a pinned name `name@version` (`default@1`, `default@2`), which never changes."
)

SeedPath = Annotated[
    int,
    Path(
        ge=SEED_MIN,
        le=SEED_MAX,
        description="World seed: a signed 64-bit integer.",
        examples=[42],
    ),
]


def _chunk_bounds() -> dict[str, tuple[int, int]]:
    """The widest inclusive range of each chunk coordinate over the presets.

    x and z are bounded by the world (|block| < 2^25) for the chunk size, y by each preset's
    range: a cy inside this range may still lie outside the requested preset's world (the
    library says so, naming the preset's own bound).
    """
    configs = [presets.get(name) for name in presets.names()]
    xz = max(WORLD_XZ_LIMIT // config.chunk_size for config in configs)
    low = min(config.min_y // config.chunk_size for config in configs)
    high = max(config.max_y // config.chunk_size for config in configs) - 1
    return {"cx": (-xz, xz - 1), "cy": (low, high), "cz": (-xz, xz - 1)}


CHUNK_BOUNDS = _chunk_bounds()
"""Inclusive (low, high) of cx, cy and cz over every preset, as the contract declares them."""


def _coordinate(name: str, description: str) -> Any:
    # The bounds are declared, not enforced by FastAPI: the library checks them, with a
    # problem that names the bound (and the preset's own y range for cy).
    low, high = CHUNK_BOUNDS[name]
    return Path(
        description=f"{description} ({low}..{high}).",
        examples=[0],
        json_schema_extra={"minimum": low, "maximum": high},
    )


CxPath = Annotated[int, _coordinate("cx", "Chunk x: chunk cx owns blocks [cx*32, cx*32 + 32)")]
CyPath = Annotated[
    int, _coordinate("cy", "Chunk y, within the preset's y range (see /v1/info); widest range")
]
CzPath = Annotated[int, _coordinate("cz", "Chunk z: chunk cz owns blocks [cz*32, cz*32 + 32)")]
_AT_LEVEL = "; at level lod the world's range is level 0's divided by 2^lod; level 0's"
LodCxPath = Annotated[
    int, _coordinate("cx", "Chunk x: owns blocks [cx*32*2^lod, (cx + 1)*32*2^lod)" + _AT_LEVEL)
]
LodCyPath = Annotated[
    int, _coordinate("cy", "Chunk y, within the preset's y range at the level" + _AT_LEVEL)
]
LodCzPath = Annotated[
    int, _coordinate("cz", "Chunk z: owns blocks [cz*32*2^lod, (cz + 1)*32*2^lod)" + _AT_LEVEL)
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
    faces: tuple[str, ...] | None = None


async def chunk_query(
    preset: Annotated[
        str,
        Query(
            description=PRESET_DESCRIPTION,
            examples=["default"],
            max_length=MAX_PRESET_LENGTH,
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


FacesQuery = Annotated[
    str | None,
    Query(
        description="glb only, lod >= 1: the faces whose transition parts and morph targets "
        f"the GLB carries, comma-separated in the order `{','.join(FACES)}`, or `{NO_FACES}`; "
        "left out, all six. A client that knows its rings asks for the faces whose neighbour is "
        "one level finer (`none` for most chunks: about a third of the bytes, and less work); "
        "each list is a body and an ETag of its own.",
        examples=["-x,+z"],
        max_length=len(",".join(FACES)),
        json_schema_extra={"pattern": FACES_PATTERN},
    ),
]


async def lod_chunk_query(
    query: Annotated[ChunkQuery, Depends(chunk_query)], faces: FacesQuery = None
) -> ChunkQuery:
    """The LOD chunk endpoints' query parameters: those of :func:`chunk_query` and ``faces``
    (``InvalidArgumentValue`` for a list spelt otherwise than in ``FACES`` order)."""
    if faces is None:
        return query
    return dataclasses.replace(query, faces=parse_faces(faces))


@dataclasses.dataclass(frozen=True)
class MapQuery:
    """Query parameters of the map picture."""

    x: int
    z: int
    size: int
    scale: int
    preset: str


MAP_MAX_SCALE = topdown.MAX_EXTENT // topdown.MAX_SIZE
"""Most blocks per pixel over HTTP: every size up to ``MAX_SIZE`` at every scale up to this
spans at most ``MAX_EXTENT`` blocks, so size and scale are bounded independently and the
contract can say both bounds (``worldgen map`` also takes coarser scales for smaller maps)."""
_MAP_KERNEL_MARGIN = 2
"""Blocks beyond a map's extent that ``check_map_args`` keeps inside the world (the kernel
reads one block beyond each sampled one, for the steepness of the top)."""
MAP_MAX_CENTRE = WORLD_XZ_LIMIT - topdown.MAX_EXTENT - _MAP_KERNEL_MARGIN - topdown.MAX_EXTENT // 2
"""Largest |x|, |z| of a map's centre over HTTP: there every map of at most ``MAX_EXTENT``
blocks lies inside the world (``check_map_args``: half the extent, the extent again and the
kernel's margin), so the centre's bound does not depend on size and scale. The contract test
checks it against ``check_map_args`` at the largest extent."""


async def map_query(
    x: Annotated[
        int,
        Query(
            ge=-MAP_MAX_CENTRE,
            le=MAP_MAX_CENTRE,
            description=f"Block x of the centre, |x| <= {MAP_MAX_CENTRE}.",
            examples=[0],
        ),
    ] = 0,
    z: Annotated[
        int,
        Query(
            ge=-MAP_MAX_CENTRE,
            le=MAP_MAX_CENTRE,
            description=f"Block z of the centre, |z| <= {MAP_MAX_CENTRE}.",
            examples=[0],
        ),
    ] = 0,
    size: Annotated[
        int,
        Query(
            ge=1,
            le=topdown.MAX_SIZE,
            description=f"Pixels per side, 1..{topdown.MAX_SIZE}.",
            examples=[256],
        ),
    ] = 256,
    scale: Annotated[
        int,
        Query(
            ge=1,
            le=MAP_MAX_SCALE,
            description=f"Blocks per pixel, 1..{MAP_MAX_SCALE}.",
            examples=[1],
        ),
    ] = 1,
    preset: Annotated[
        str,
        Query(
            description=PRESET_DESCRIPTION,
            examples=["default"],
            max_length=MAX_PRESET_LENGTH,
        ),
    ] = "default",
) -> MapQuery:
    """The map's query parameters (within the limits of ``worldgen map``), grouped."""
    return MapQuery(x, z, size, scale, preset)
