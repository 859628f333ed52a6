"""Map tile requests: validated, keyed and rendered without HTTP (``worldgen.terrain.tiles``).

``prepare_tile`` checks a :class:`TileRequest` and computes its key and strong ETag with no
I/O, so revalidation (304) costs nothing; ``render_tile_value`` renders it (in a worker
thread) into the value the store keeps. Key layout::

    wg:v<GENERATOR_VERSION>:<config digest>:<seed>:tile:<z>/<x>/<y>:<tile pixels>:png<level>

The ``tile`` field keeps tile keys apart from chunk keys (a chunk size there) and map keys; the
PNG's zlib level (``tiles.PNG_LEVEL``) is in the key as the bytes depend on it. A tile of
another mode than ``terrain`` (``MODES``) has its mode as one more field, so terrain tiles
keep their keys::

    wg:v<GENERATOR_VERSION>:<config digest>:<seed>:tile:<z>/<x>/<y>:<tile pixels>:png<level>:biomes
"""

from __future__ import annotations

import dataclasses
import functools
import time

from worldgen.errors import InvalidArgumentType, InvalidArgumentValue
from worldgen.noise import check_seed
from worldgen.service.keys import KEY_NAMESPACE, ChunkKey, etag_of
from worldgen.service.request import ChunkResult, world_of
from worldgen.store.base import StoredValue
from worldgen.store.tiered import Answer
from worldgen.terrain import World, presets, tiles
from worldgen.terrain.config import WorldConfig
from worldgen.version import GENERATOR_VERSION

PNG = "image/png"
PREPARED_CACHE_SIZE = 4096
"""Validated tile requests kept: a few map views' worth at every zoom."""
TERRAIN = "terrain"
MODES = (TERRAIN, "biomes")
"""Tile colour modes: ``terrain`` (shaded height, materials, water: ``tiles.render_tile``) and
``biomes`` (each column's biome colour: ``tiles.render_biome_tile``)."""


@dataclasses.dataclass(frozen=True)
class TileRequest:
    """Tile (z, x, y) of world (seed, preset); see :mod:`worldgen.terrain.tiles`. ``config``:
    a custom world's, in place of ``preset`` (as for chunks)."""

    seed: int
    z: int
    x: int
    y: int
    preset: str = "default"
    config: WorldConfig | None = None
    mode: str = dataclasses.field(default=TERRAIN, kw_only=True)  # one of MODES


@dataclasses.dataclass(frozen=True)
class PreparedTile:
    """A validated tile request with its key; its world comes from the service's world cache,
    so cached prepared tiles keep no worlds alive."""

    request: TileRequest
    key: ChunkKey

    @property
    def world(self) -> World:
        """The tile's world (``world_of``)."""
        return world_of(self.request.seed, self.request.preset, self.request.config)

    @property
    def etag(self) -> str:
        """The tile's strong ETag."""
        return self.key.etag


def prepare_tile(request: TileRequest) -> PreparedTile:
    """Validate ``request`` (``UnknownPreset``, ``InvalidArgumentType``, ``InvalidArgumentValue``
    naming the parameter) and compute its key; cached."""
    for name in ("seed", "z", "x", "y"):
        value = getattr(request, name)
        if isinstance(value, bool) or not isinstance(value, int):
            raise InvalidArgumentType(
                f"{name} must be an int, got {type(value).__name__} {value!r}", parameter=name
            )
    if not isinstance(request.preset, str):
        raise InvalidArgumentType(
            f"preset must be a string, got {request.preset!r}", parameter="preset"
        )
    if not isinstance(request.mode, str) or request.mode not in MODES:
        raise InvalidArgumentValue(
            f"mode must be one of {', '.join(MODES)}, got {request.mode!r}", parameter="mode"
        )
    return _prepare(request)


@functools.lru_cache(maxsize=PREPARED_CACHE_SIZE)
def _prepare(request: TileRequest) -> PreparedTile:
    check_seed(request.seed)
    presets.get(request.preset)  # UnknownPreset before any work
    z, x, y = tiles.check_tile(request.z, request.x, request.y)
    world = world_of(request.seed, request.preset, request.config)
    fields = (KEY_NAMESPACE, f"v{GENERATOR_VERSION}", world.digest, str(world.seed), "tile")
    key = ":".join((*fields, f"{z}/{x}/{y}", str(tiles.TILE_PIXELS), f"png{tiles.PNG_LEVEL}"))
    if request.mode != TERRAIN:
        key = f"{key}:{request.mode}"
    return PreparedTile(request=request, key=ChunkKey(key=key, etag=etag_of(key)))


def render_tile_value(prepared: PreparedTile) -> StoredValue:
    """Render the tile's PNG on this thread (one core) as the value to store."""
    started = time.perf_counter()
    request = prepared.request
    if request.mode == TERRAIN:
        data = tiles.render_tile(prepared.world, request.z, request.x, request.y, threads=1)
    else:
        data = tiles.render_biome_tile(prepared.world, request.z, request.x, request.y)
    elapsed_ms = (time.perf_counter() - started) * 1000.0
    return StoredValue(data, PNG, prepared.etag, elapsed_ms)


def tile_result(prepared: PreparedTile, value: StoredValue, answered_by: Answer) -> ChunkResult:
    """The service's result for a tile answered by ``answered_by`` (a tier, or ``miss``)."""
    return ChunkResult(value.data, PNG, prepared.etag, "identity", answered_by, value.generation_ms)
