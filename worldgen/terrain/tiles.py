"""Slippy-map tiles of the top-down map: 256 px squares in world block coordinates.

Zoom ``z`` runs from 0 to :data:`MAX_ZOOM`; at ``MAX_ZOOM`` a pixel is one block and each lower
zoom halves the resolution, so a pixel is ``scale = 2 ** (MAX_ZOOM - z)`` blocks (at most
:data:`worldgen.terrain.topdown.MAX_SCALE`). Tile (z, x, y) covers the blocks::

    x in [x * 256 * scale, (x + 1) * 256 * scale)     (east)
    z in [y * 256 * scale, (y + 1) * 256 * scale)     (south: the tile row ``y`` is block z)

so block (0, 0) is the top-left corner of tile (z, 0, 0) at every zoom, and negative tile
indices cover negative blocks. Worked example: tile (6, -1, 2) is blocks x in [-256, 0),
z in [512, 768) at one block per pixel; tile (4, 0, 0) is x, z in [0, 1024) at 4 blocks per pixel.

A tile is the map of :func:`worldgen.terrain.topdown.render_map` over its area at its scale,
cut out of a larger one: its pixels sample the same blocks (``sample_blocks``), and the
hillshade at its edges sees the pixels beyond them (the surface is computed with one pixel
of margin), so neighbouring tiles join exactly where a single map would have no seam.

The biome colour mode (:func:`render_biome_tile`) samples the very same blocks and colours each
pixel by its column's biome (``worldgen.terrain.biomes.render_map`` over the tile's area).
"""

from __future__ import annotations

import io

from worldgen.errors import InvalidArgumentValue
from worldgen.terrain import World, biomes, topdown
from worldgen.terrain.config import WORLD_XZ_LIMIT

TILE_PIXELS = 256
"""Pixels per tile side: the web map convention (Leaflet, OpenLayers, TileJSON)."""
PNG_LEVEL = 3
"""zlib level of the tile PNGs: level 6 (Pillow's default) took 18-26 ms of a ~100 ms cold tile
for 10 % fewer bytes; level 3 takes ~5 ms. Part of the tile key (``service/tiles.py``): the bytes
of a tile change with it."""
MAX_ZOOM = 6
"""One block per pixel; zoom 0 is ``2 ** 6 = 64`` blocks per pixel, topdown.MAX_SCALE."""
MARGIN = 1
"""Pixels computed around a tile so its hillshade gradient is the one a larger map has."""
TILES_PER_HALF_AXIS_AT_ZOOM_0 = WORLD_XZ_LIMIT // (TILE_PIXELS << MAX_ZOOM)
"""2,048 tiles of 16,384 blocks on each side of 0 at zoom 0 (twice as many per zoom level)."""


def tile_scale(z: int) -> int:
    """Blocks per pixel at zoom ``z``."""
    return 1 << (MAX_ZOOM - z)


def tile_range(z: int) -> tuple[int, int]:
    """The lowest and highest tile index at zoom ``z`` (on both axes).

    The outermost tile of each side is left out: its margin and the surface rules' neighbour
    reads would step past the world's edge (|x|, |z| < 2^25).
    """
    half = TILES_PER_HALF_AXIS_AT_ZOOM_0 << z
    return -half + 1, half - 2


def check_tile(z: int, x: int, y: int) -> tuple[int, int, int]:
    """Validate tile coordinates; raise ``InvalidArgumentValue`` naming the bound."""
    if not 0 <= z <= MAX_ZOOM:
        raise InvalidArgumentValue(f"zoom z={z} must be in [0, {MAX_ZOOM}]", parameter="z")
    low, high = tile_range(z)
    for name, value in (("x", x), ("y", y)):
        if not low <= value <= high:
            raise InvalidArgumentValue(
                f"tile {name}={value} at zoom {z} must be in [{low}, {high}]", parameter=name
            )
    return z, x, y


def tile_bounds(z: int, x: int, y: int) -> tuple[int, int, int, int]:
    """(min x, min z, max x, max z) blocks of tile (z, x, y), max exclusive."""
    side = TILE_PIXELS * tile_scale(z)
    return x * side, y * side, (x + 1) * side, (y + 1) * side


def render_tile(world: World, z: int, x: int, y: int, *, threads: int = 1) -> bytes:
    """The PNG of tile (z, x, y) of ``world`` (see the module docstring); deterministic bytes.

    ``threads``: threads of the surface kernel (the service renders tiles one per worker).
    Raises the errors of :func:`check_tile`.
    """
    from PIL import Image  # Pillow is only needed for pictures

    z, x, y = check_tile(z, x, y)
    scale = tile_scale(z)
    west, north, _, _ = tile_bounds(z, x, y)
    size = TILE_PIXELS + 2 * MARGIN
    # The centre that makes topdown.sample_blocks start one pixel before the tile.
    half = (size * scale) // 2 - MARGIN * scale
    cell = world.config.cell_width
    xs = topdown.sample_blocks(west + half, size, scale, cell)
    zs = topdown.sample_blocks(north + half, size, scale, cell)
    surface = topdown.top_surface(world, xs, zs, threads=threads)
    pixels = topdown.colorize(surface, scale)[MARGIN:-MARGIN, MARGIN:-MARGIN]
    buffer = io.BytesIO()
    Image.fromarray(pixels, mode="RGB").save(buffer, format="PNG", compress_level=PNG_LEVEL)
    return buffer.getvalue()


def render_biome_tile(world: World, z: int, x: int, y: int) -> bytes:
    """The PNG of tile (z, x, y) in the biome colour mode: each pixel the biome of the column it
    samples (the blocks of :func:`render_tile`'s pixels) in its ``biomes.COLOR_TABLE`` colour,
    black in a world without biomes; the pixels of ``biomes.render_map`` over the tile's area
    at its scale. Raises the errors of :func:`check_tile`.
    """
    from PIL import Image  # Pillow is only needed for pictures

    z, x, y = check_tile(z, x, y)
    scale = tile_scale(z)
    west, north, _, _ = tile_bounds(z, x, y)
    half = (TILE_PIXELS * scale) // 2
    cell = world.config.cell_width
    ids = biomes.biome_ids(
        world,
        topdown.sample_blocks(west + half, TILE_PIXELS, scale, cell),
        topdown.sample_blocks(north + half, TILE_PIXELS, scale, cell),
    )
    buffer = io.BytesIO()
    Image.fromarray(biomes.colorize(ids), mode="RGB").save(buffer, format="PNG")
    return buffer.getvalue()
