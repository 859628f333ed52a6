"""Level-of-detail constants shared by the terrain and the meshers.

A LOD-k chunk samples the world every ``2^k`` blocks (see ``World.chunk``). ``FACES`` orders
the six faces of a chunk in ``Chunk.face_density``; the transition mesher uses the same order.
"""

from __future__ import annotations

MAX_LOD = 6
"""The coarsest level: samples 2^6 = 64 blocks apart."""

FACES = ("-x", "+x", "-y", "+y", "-z", "+z")
"""The six faces of a chunk, in the order of ``Chunk.face_density``'s first axis."""
