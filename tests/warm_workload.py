"""What a server computes, run after ``worldgen.warmup()`` in a fresh process: every kernel
signature it compiles beyond the warm-up's is printed as JSON (``tests/test_warmup.py``).

A kernel the warm-up misses is compiled where a request first needs it, in every worker (the
sealed kernel cache keeps it in memory only): that request waits a second or more, and the
cost model takes the compile for the work's cost. Run as
``python -c "import warm_workload; warm_workload.main()"`` with ``tests/`` on the path.
"""

from __future__ import annotations

import importlib
import itertools
import json
import pkgutil

import numba
import numba.core.registry

import worldgen
from worldgen import World
from worldgen.errors import ChunkOutOfBounds
from worldgen.formats import heights
from worldgen.formats.chunk import encode_chunk, get_format
from worldgen.noise import texture
from worldgen.terrain import columns, presets, tiles, topdown

CHUNK_FORMATS = ("glb", "voxels", "rle", "npy", "biomes", "json")
GLB_VARIANTS = ({"quantize": True}, {"compression": "meshopt"}, {"mesh": "blocks"})
SURFACE = list(itertools.product(range(-1, 2), (-1, 0, 1), range(-1, 2)))
"""Chunks around the origin's surface: trees, water, caves and sky among them."""


def signatures() -> dict[str, set[str]]:
    """Every numba dispatcher of the package, by module and name: its compiled signatures."""
    found: dict[str, set[str]] = {}
    for info in pkgutil.walk_packages(worldgen.__path__, "worldgen."):
        module = importlib.import_module(info.name)
        for name, value in vars(module).items():
            if isinstance(value, numba.core.registry.CPUDispatcher):
                found[f"{info.name}.{name}"] = {str(s) for s in value.signatures}
    return found


def serve_like_a_server() -> int:
    """Chunks of every preset in every format and variant, LOD chunks, maps, tiles, column
    indexes, height tiles and noise textures of every family; the trees the chunks hold."""
    trees = 0
    for preset in presets.pinned_names():
        world = World(42, preset)
        for coords in SURFACE:
            chunk = world.chunk(*coords)
            trees += len(chunk.trees)
            for fmt in CHUNK_FORMATS:
                encode_chunk(world, chunk, get_format(fmt))
            for options in GLB_VARIANTS:
                encode_chunk(world, chunk, get_format("glb"), **options)
        for lod in (1, 3):
            for coords in SURFACE:
                try:
                    chunk = world.chunk(*coords, lod)
                except ChunkOutOfBounds:
                    continue
                encode_chunk(world, chunk, get_format("glb"))
                encode_chunk(world, chunk, get_format("glb"), mesh="blocks")
        topdown.render_map(world, 0, 0, 32, 1)
        topdown.render_map(world, 0, 0, 32, 4)
        for z in (0, tiles.MAX_ZOOM):
            tiles.render_tile(world, z, 0, 0)
            tiles.render_biome_tile(world, z, 0, 0)
        for lod in (0, 3):
            columns.column_index(world, lod, 0, 0)
            columns.column_region(world, lod, 0, 0)
            for fmt in ("bin", "npy", "png"):
                heights.encode_heights(columns.height_tile(world, lod, 0, 0), fmt)
    for family in texture.FAMILIES:
        for period, frames in ((None, None), (16, None), (None, 3)):
            texture.texture_png(texture.check_texture(family, 3, 16, 0.25, 3, period, frames))
    return trees


def main() -> None:
    """Print ``{"trees": n, "compiled": {kernel: [signature, ...]}}``."""
    worldgen.warmup()
    before = signatures()
    trees = serve_like_a_server()
    compiled = {
        name: sorted(now - before.get(name, set()))
        for name, now in signatures().items()
        if now - before.get(name, set())
    }
    print(json.dumps({"trees": trees, "compiled": compiled}))
