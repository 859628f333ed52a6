"""worldgen: voxel world generation with reference-exact OpenSimplex noise.

``World(seed, preset)`` generates chunks (``world.chunk(cx, cy, cz)``); ``worldgen.noise``
holds the noise functions. The library never imports FastAPI or pydantic; the HTTP service in
``app`` is built on it. Nothing is compiled at import: :func:`warmup` compiles every kernel
up front (or loads it from numba's on-disk cache).
"""

# First, before any kernel is defined: importing it points numba's cache at a directory of
# this version of the source and guards it (worldgen/_kernel_cache.py).
from worldgen import (
    _kernel_cache,
    _warmup,
)

# Importing a module registers its kernels' warm-up tasks (nothing is compiled here): these
# noise modules, the noise textures, the top-down map and the trees are the ones the terrain
# does not import already (or not at first).
from worldgen.noise import (  # noqa: F401
    fractal,
    opensimplex,
    opensimplex2f,
    opensimplex2s,
    perlin,
    texture,
    tileable,
    value,
)
from worldgen.terrain import Chunk, World, WorldConfig, topdown, trees  # noqa: F401
from worldgen.version import GENERATOR_VERSION, __version__


def warmup() -> _kernel_cache.Outcome:
    """Compile (or load from numba's cache) every kernel the library registers: the noise
    families and their textures, fractals, marching cubes, chunk generation, trees and the
    top-down map.

    Any number of processes may call it at once on one cache: one compiles and writes, the
    others wait and load; a damaged cache is repaired first (see ``worldgen._kernel_cache``).
    Returns what was done, for the log (``outcome.describe()``).
    """
    return _kernel_cache.guard.prepare(_warmup.tasks())


__all__ = ["GENERATOR_VERSION", "Chunk", "World", "WorldConfig", "__version__", "warmup"]
