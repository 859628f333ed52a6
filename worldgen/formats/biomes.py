"""The ``.biomes`` chunk format: the biome id of every column of a chunk, N x N bytes.

Layout: exactly ``N * N`` bytes (N the chunk size, 32 for every preset), no header, in C
order [z][x]: byte ``z * N + x`` is the biome of the column at block
``(origin_x + x * s, origin_z + z * s)``, where ``origin`` is the chunk's origin and
``s = 2**lod`` its spacing (1 at level 0; at level k the columns of the chunk's own voxels,
``s`` blocks apart). The value is a biome id of ``worldgen.terrain.biomes.BIOMES`` (names and
colours: ``GET /v1/biomes``), exactly the biome whose surface the chunk's voxels show.

A world without biomes (every first-wave preset, ``default@1`` included) answers a chunk of
all ``NO_BIOME`` (255) rather than an error: a client can ask every world the same question
and reads 255 as "this world has no biomes".

Biomes are a property of the column, not of the voxel: every chunk of one column (any cy) has
the same bytes. Worked example: a 32 x 32 chunk whose west half (x < 16) is plains (3) and east
half forest (4) is 1,024 bytes, each row ``03`` x 16 then ``04`` x 16, the 32 rows alike.

:func:`biome_grid` computes the grid; :func:`encode_biomes` and :func:`decode_biomes` turn it
into bytes and back. The chunk's ``json`` metadata carries the same grid
(:func:`biome_metadata`).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from worldgen.errors import InvalidArgumentValue
from worldgen.terrain import Chunk, World, biomes

_CHUNK_SIZES = (16, 32, 64)


def biome_grid(world: World, chunk: Chunk) -> npt.NDArray[np.uint8]:
    """(N, N) uint8 biome ids [z, x] of the columns of ``chunk`` (of ``world``), ``chunk.spacing``
    blocks apart from its origin; all ``biomes.NO_BIOME`` for a world without biomes."""
    return column_grid(world, chunk.origin[0], chunk.origin[2], chunk.spacing, chunk.size)


def column_grid(world: World, x0: int, z0: int, spacing: int, size: int) -> npt.NDArray[np.uint8]:
    """(size, size) uint8 biome ids [z, x] of the columns (x0 + i * spacing, z0 + k * spacing):
    :func:`biome_grid` of the chunk with that origin, spacing and size, without the chunk."""
    steps = spacing * np.arange(size, dtype=np.int64)
    return biomes.biome_ids(world, x0 + steps, z0 + steps)


def encode_biomes(grid: npt.NDArray[np.uint8]) -> bytes:
    """The ``N * N`` bytes of ``grid`` ((N, N) uint8 [z, x]) in C order."""
    if grid.dtype != np.uint8 or grid.ndim != 2 or grid.shape[0] != grid.shape[1]:
        raise InvalidArgumentValue(
            f"biomes must be an (N, N) uint8 array, got {grid.shape} {grid.dtype}",
            parameter="biomes",
        )
    if grid.shape[0] not in _CHUNK_SIZES:
        raise InvalidArgumentValue(
            f"chunk size must be one of {_CHUNK_SIZES}, got {grid.shape[0]}", parameter="biomes"
        )
    return np.ascontiguousarray(grid).tobytes()


def decode_biomes(data: bytes, size: int) -> npt.NDArray[np.uint8]:
    """(size, size) uint8 biome ids [z, x] from ``.biomes`` bytes (exactly size^2 of them)."""
    if len(data) != size * size:
        raise InvalidArgumentValue(
            f"the biomes of a {size}^2 chunk are {size * size} bytes, got {len(data)}",
            parameter="data",
        )
    return np.frombuffer(data, dtype=np.uint8).reshape(size, size).copy()


def biome_metadata(world: World, grid: npt.NDArray[np.uint8]) -> dict[str, object]:
    """The ``json`` metadata fields of a chunk's biomes (``grid`` from :func:`biome_grid`).

    Empty for a world without biomes (its ``json`` keeps the first wave's bytes); otherwise
    ``biomes``, the number of columns of each biome by name, and ``biome_ids``, the N x N grid
    as N lists (rows of z) of N ids (x), the ``.biomes`` bytes as JSON.
    """
    if not biomes.enabled(world.config):
        return {}
    counts = np.bincount(grid.ravel(), minlength=256)
    return {
        "biomes": {b.name: int(counts[b.id]) for b in biomes.BIOMES if counts[b.id]},
        "biome_ids": grid.tolist(),
    }
