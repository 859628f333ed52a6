"""Terrain: world configuration, the density field, surface materials, ``World`` and ``Chunk``."""

from worldgen.terrain.config import WorldConfig
from worldgen.terrain.world import Chunk, World

__all__ = ["Chunk", "World", "WorldConfig"]
