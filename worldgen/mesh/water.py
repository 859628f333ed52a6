"""The surface of a liquid where it lies open to the air above: flat, welded quads.

Conventions
-----------
- Samples are indexed ``[y, z, x]`` as everywhere; ``liquid`` and ``open_above`` cover the
  (N+1)^3 points 0..N of a chunk (its own points and the first plane of each neighbour).
- A sample ``[y, z, x]`` (y < N) is **at the surface** when it is liquid and the sample above
  it, ``[y + 1, z, x]``, is open (air). The surface of level ``y`` is the plane
  ``y + SURFACE_HEIGHT`` through the liquid samples themselves.
- The chunk owns the cells ``[x, x + 1] x [z, z + 1]`` for x, z in 0..N-1 and levels y in
  0..N-1; a cell of a level gets a quad when **any of its four corner columns** is at the
  surface there. The quad reaches the corners that are not (a shore): such a corner is a solid
  sample, inside the ground, and marching cubes crosses the cell edge between it and a liquid
  corner, so the ground surface meets the water plane along the edge and the shoreline has no
  gap and no water over dry ground.
- Vertices sit at the cells' corners (integer x and z), one per corner in use, numbered in
  ``[y, z, x]`` order; quads, in ``[y, z, x]`` order of their cells, split along the
  (x + 1, z) -> (x, z + 1) diagonal into two triangles, counter-clockwise seen from above.
  Consecutive triangles of a row share an edge, the order meshoptimizer's index codec packs
  best (measured: 1.04 bytes per water triangle, its own cache optimizer gives no better).
  Cells of neighbouring chunks meet at the same corner points with the same values, so the
  water is seamless across chunks and no edge has more than two triangles. Normals are +y.

A level with no sample at the surface gives no triangles: water under a roof of rock, or a
chunk without water, has no water mesh.

Example: a 1x1 cell at level 0 with one liquid corner gives 4 vertices at y = 0 and the
triangles (0, 2, 1) and (1, 2, 3) over the corners (0, 0), (1, 0), (0, 1), (1, 1) in (x, z).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from worldgen.errors import InvalidArgumentValue
from worldgen.mesh.types import Mesh

SURFACE_HEIGHT = 0.0
"""Height of the surface above its liquid samples, in grid units. At the samples, not halfway
to the open sample above: there a shore corner's solid sample is inside the ground, so the
ground hides the quad's end; halfway up, the ground can lie below the plane at a solid sample
(its surface crossing lower on the edge above), and water would end in the air over the beach
(seen in a three.js render). Exact in every quantization step."""
_UP = (0.0, 1.0, 0.0)  # the surface's normal
_MAX_MATERIAL = 255  # material ids are bytes


def water_surface(
    liquid: npt.NDArray[np.bool_], open_above: npt.NDArray[np.bool_], material: int
) -> Mesh:
    """Mesh the open surface of ``liquid``; see the module docstring.

    Parameters
    ----------
    liquid, open_above : (N+1, N+1, N+1) bool, [y, z, x]
        Which samples of points 0..N hold the liquid, and which are open (air).
    material : int
        The material id every vertex gets (0..255).

    Returns
    -------
    Mesh
        Chunk-local positions with y = level + SURFACE_HEIGHT, +y normals, triangles
        counter-clockwise from above, ``materials`` all ``material``; empty without surface.
    """
    if liquid.shape != open_above.shape or liquid.ndim != 3 or min(liquid.shape) < 2:
        raise InvalidArgumentValue(
            f"liquid and open_above must have one shape (N+1, N+1, N+1), got {liquid.shape} "
            f"and {open_above.shape}",
            parameter="liquid",
        )
    if not 0 <= material <= _MAX_MATERIAL:
        raise InvalidArgumentValue(
            f"material must be in 0..{_MAX_MATERIAL}, got {material}", parameter="material"
        )
    # 1. Surface samples of levels 0..N-1 (the top plane is the neighbour's), then the cells.
    surface = np.asarray(liquid[:-1], dtype=bool) & np.asarray(open_above[1:], dtype=bool)
    cells = surface[:, :-1, :-1] | surface[:, :-1, 1:] | surface[:, 1:, :-1] | surface[:, 1:, 1:]
    if not cells.any():
        empty = Mesh.empty()
        return Mesh(empty.positions, empty.normals, empty.indices, np.zeros(0, dtype=np.uint8))
    # 2. Corners in use, numbered in [y, z, x] order.
    used = np.zeros(surface.shape, dtype=bool)
    for dz in (0, 1):
        for dx in (0, 1):
            used[:, dz : dz + cells.shape[1], dx : dx + cells.shape[2]] |= cells
    ids = np.cumsum(used.ravel()).reshape(used.shape) - 1
    y, z, x = np.nonzero(used)
    positions = np.stack([x, y + SURFACE_HEIGHT, z], axis=1).astype(np.float32)
    # 3. Two triangles per cell, from its corners a (x, z), b (x+1, z), c (x+1, z+1), d (x, z+1).
    cy, cz, cx = np.nonzero(cells)
    a, b = ids[cy, cz, cx], ids[cy, cz, cx + 1]
    c, d = ids[cy, cz + 1, cx + 1], ids[cy, cz + 1, cx]
    triangles = np.stack([np.stack([a, d, b], 1), np.stack([b, d, c], 1)], axis=1)
    normals = np.tile(np.array(_UP, dtype=np.float32), (len(positions), 1))
    return Mesh(
        positions=positions,
        normals=normals,
        indices=triangles.reshape(-1, 3).astype(np.uint32),
        materials=np.full(len(positions), material, dtype=np.uint8),
    )
