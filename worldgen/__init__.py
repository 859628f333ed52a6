"""worldgen: voxel world generation with reference-exact OpenSimplex noise.

``World(seed, preset)`` generates chunks (``world.chunk(cx, cy, cz)``); ``worldgen.noise``
holds the noise functions. The library never imports FastAPI or pydantic; the HTTP service in
``app`` is built on it. Nothing is compiled at import: :func:`warmup` compiles every kernel
up front (or loads it from numba's on-disk cache).
"""

from worldgen._warmup import warmup
from worldgen.terrain import Chunk, World, WorldConfig
from worldgen.version import GENERATOR_VERSION, __version__

__all__ = ["GENERATOR_VERSION", "Chunk", "World", "WorldConfig", "__version__", "warmup"]
