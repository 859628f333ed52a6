"""Level-of-detail constants shared by the terrain and the meshers.

A LOD-k chunk samples the world every ``2^k`` blocks (see ``World.chunk``). ``FACES`` orders
the six faces of a chunk in ``Chunk.face_density``; the transition mesher uses the same order.
The faces and their checks live with the meshers (:mod:`worldgen.mesh.faces`); this module
names them for the terrain.
"""

from __future__ import annotations

from worldgen.mesh.faces import FACES, NO_FACES, check_faces, faces_spelling, parse_faces

__all__ = ["FACES", "MAX_LOD", "NO_FACES", "check_faces", "faces_spelling", "parse_faces"]

MAX_LOD = 6
"""The coarsest level: samples 2^6 = 64 blocks apart."""
