"""Block meshes: the exposed faces of a chunk's voxels as cubes, greedily merged, with AO.

Conventions
-----------
- Input is a chunk's ``materials_halo``: (N+2, N+2, N+2) uint8 ``[y, z, x]``, the chunk's
  N^3 voxels and a one-voxel apron of its neighbours' (voxel ``i`` of the chunk at index
  ``i + 1``). The apron is what makes chunks seamless: a face on a chunk border is culled
  against the neighbour's voxel, so no hidden face is drawn there and none is missing.
- A voxel is **solid** when it is neither air nor water. An **opaque face** lies between a
  solid voxel of the chunk and a voxel that is not solid (air or water, the apron's too),
  facing out of the solid one; a **water face** between a water voxel and air, facing the
  air. Each face belongs to the chunk whose voxel it faces out of.
- **Ambient occlusion** per face corner, the usual rule of block games' smooth lighting: of
  the three voxels in the layer the face looks into that touch the corner (two along the
  edges, one diagonal), ``ao = 0`` when both edge voxels are solid, else
  ``3 - edges - diagonal`` (3: open, 0: most occluded). Water faces are 3 everywhere.
- **Greedy merging**: in each face plane, faces of one kind, material and corner AO merge
  into rectangles, first along the plane's second axis, then along its first. A face whose
  AO changes along an axis never merges along that axis, so a merged quad interpolates its
  corner AO exactly as its faces would, one by one.
- **Skirts** close a chunk's side where its neighbour is of another level of detail: on a
  face of the chunk named in ``skirts``, every solid voxel of the border layer has its face
  on the chunk's border plane, culled against nothing (the apron describes this chunk's
  level, not the neighbour's). Those the apron would hide take AO 3 everywhere: the apron
  says nothing of the shade the other level's blocks cast. A skirt lies inside the neighbour's
  blocks wherever they are solid, so it shows only where the two levels' surfaces part.
- A quad is split into two triangles along the diagonal whose two corners have the smaller
  AO sum (ties: the corner at the quad's minimum and its opposite), which keeps a lone dark
  corner's shade symmetric instead of a bright triangle beside a dark one.

Positions are chunk-local in voxels (corners are integers 0..N); ``spacing`` scales them to
blocks for LOD chunks. Quads are ordered by kind (opaque first, water last) and material id,
then in the mesher's scan order; quad q is triangles 2q and 2q + 1. Corners alike in
position, normal, AO and material are one vertex (neighbouring coplanar faces agree on the
AO of the corners they share: the rule reads the same voxels from either side).
"""

from __future__ import annotations

import dataclasses

import numba
import numpy as np
import numpy.typing as npt

from worldgen import _warmup
from worldgen.errors import InvalidArgumentValue
from worldgen.mesh.faces import check_faces
from worldgen.mesh.types import RGBA, Mesh

AIR = 0
"""Palette id of air (``worldgen.terrain.materials.AIR``; the mesher imports no terrain)."""
WATER = 7
"""Palette id of water (``worldgen.terrain.materials.WATER``)."""
OPAQUE, LIQUID = 0, 1
"""Kinds of face: between solid and open, between water and air."""
AO_LEVELS = (0.4, 0.6, 0.8, 1.0)
"""Brightness of a corner of AO 0, 1, 2, 3: the mesh's grey ``colors`` (and the viewer's
shade of a block GLB's ``_AO``)."""
AO_BYTES = np.array([round(level * 255) for level in AO_LEVELS], dtype=np.uint8)
"""``AO_LEVELS`` as normalised bytes, the mesh's ``colors``: 102, 153, 204, 255."""

OPEN_AO = 0xFF
"""Four corners of AO 3 packed as the mesher packs them: a skirt face's shade."""
_ARRAY_DIRECTION = {"-x": 4, "+x": 5, "-y": 0, "+y": 1, "-z": 2, "+z": 3}
"""The mesher's direction ``2 * axis + (sign > 0)`` (array axes 0 y, 1 z, 2 x) of a face."""
_FIELDS = 10  # a quad record: axis, sign, plane, u, v, du, dv, material, kind, ao (packed)
_FIRST_CAPACITY = 1024


@dataclasses.dataclass(frozen=True)
class BlockMesh:
    """A block mesh: two triangles a quad, its vertices shared where they are alike.

    mesh : Mesh
        Positions (V, 3) float32 in blocks, chunk-local; normals (V, 3) float32 axis-aligned;
        indices (F, 3) uint32 counter-clockwise seen from outside; materials (V,) uint8 the
        palette id of the face; colors (V, 4) uint8 the corner's AO brightness (grey, alpha
        255); uvs (V, 2) float32 in blocks along the face, 0..N * spacing (a quad of w x h
        faces spans ``w x h`` texture repeats).
    ao : (V,) uint8
        Each vertex's AO level, 0..3.
    quad_materials : (Q,) uint8
        Each quad's material, in quad order (triangles ``2q`` and ``2q + 1``).
    quad_kinds : (Q,) uint8
        ``OPAQUE`` or ``LIQUID``.
    """

    mesh: Mesh
    ao: npt.NDArray[np.uint8]
    quad_materials: npt.NDArray[np.uint8]
    quad_kinds: npt.NDArray[np.uint8]

    @property
    def quad_count(self) -> int:
        """Number of quads, Q (F = 2Q triangles)."""
        return len(self.quad_materials)


def block_mesh(
    materials_halo: npt.NDArray[np.uint8], spacing: int = 1, skirts: tuple[str, ...] = ()
) -> BlockMesh:
    """Mesh the exposed faces of the voxels inside ``materials_halo``; see the module.

    Parameters
    ----------
    materials_halo : (N+2, N+2, N+2) uint8, [y, z, x]
        A chunk's voxels and their one-voxel apron.
    spacing : int
        Blocks per voxel (2^k at LOD k): positions and UVs are scaled by it.
    skirts : tuple of str
        Faces of the chunk (names of ``worldgen.mesh.faces.FACES``, in that order) that get
        skirts: those whose neighbour is of another level. None by default: exact meshes.

    Raises
    ------
    InvalidArgumentValue
        If ``materials_halo`` is not a uint8 cube of side at least 3, or ``spacing < 1``;
        ``InvalidArgumentType`` or ``InvalidArgumentValue`` (naming ``faces``) if ``skirts``
        is not a list of faces.
    """
    halo = np.asarray(materials_halo)
    if halo.dtype != np.uint8 or halo.ndim != 3 or len(set(halo.shape)) != 1 or len(halo) < 3:
        raise InvalidArgumentValue(
            f"materials_halo must be a uint8 cube of side N + 2 >= 3, got {halo.dtype} "
            f"of shape {halo.shape}",
            parameter="materials_halo",
        )
    if isinstance(spacing, bool) or not isinstance(spacing, int) or spacing < 1:
        raise InvalidArgumentValue(
            f"spacing must be an integer >= 1, got {spacing!r}", parameter="spacing"
        )
    skirted = np.zeros(len(_ARRAY_DIRECTION), dtype=np.uint8)
    for face in check_faces(skirts):
        skirted[_ARRAY_DIRECTION[face]] = 1
    quads = _greedy_quads(np.ascontiguousarray(halo), skirted)
    order = np.lexsort((quads[:, 7], quads[:, 8]))  # kind, then material; stable
    return _assemble(quads[order], spacing, len(halo) - 2)


@numba.njit(cache=True, nogil=True)
def _greedy_quads(
    halo: npt.NDArray[np.uint8], skirted: npt.NDArray[np.uint8]
) -> npt.NDArray[np.int32]:  # pragma: no cover
    """(Q, 10) int32 quad records (see ``_FIELDS``), in scan order: axis (array axis of the
    normal: 0 y, 1 z, 2 x), sign (+1/-1), plane (array coordinate of the face plane), u and v
    (first corner along the other two array axes, in increasing axis order), du and dv (its
    size), material, kind, AO packed two bits a corner (00, 10, 01, 11 of (u, v)).
    ``skirted`` (6,) uint8: 1 where direction ``2 * axis + (sign > 0)`` has a skirt."""
    side = halo.shape[0]
    n = side - 2
    voxels = halo.ravel()
    solid = np.empty(voxels.size, dtype=np.int32)
    for i in range(voxels.size):
        solid[i] = 1 if voxels[i] != AIR and voxels[i] != WATER else 0
    quads = np.empty((_FIRST_CAPACITY, _FIELDS), dtype=np.int32)
    count = 0
    keys = np.zeros((n, n), dtype=np.int32)
    used = np.zeros((n, n), dtype=np.bool_)
    for axis in range(3):
        # flat strides of the normal's axis and of the plane's two axes (array order)
        along = side * side if axis == 0 else (side if axis == 1 else 1)
        stride_u = side if axis == 0 else side * side
        stride_v = side if axis == 2 else 1
        for sign in (-1, 1):
            outward = sign * along
            border = 0 if sign < 0 else n - 1
            for layer in range(n):
                skirt = layer == border and skirted[2 * axis + (sign > 0)] == 1
                # keys[u, v]: 0 no face, else 1 + (material | kind << 8 | ao << 9)
                for u in range(n):
                    row = (layer + 1) * along + (u + 1) * stride_u + stride_v
                    for v in range(n):
                        here = row + v * stride_v
                        there = here + outward
                        key = 0
                        if solid[here] == 1 and solid[there] == 1 and skirt:
                            key = 1 + (int(voxels[here]) | OPAQUE << 8 | OPEN_AO << 9)
                        elif solid[here] == 1 and solid[there] == 0:
                            ao = 0
                            for corner in range(4):
                                step_u = stride_u if corner & 1 else -stride_u
                                step_v = stride_v if corner & 2 else -stride_v
                                edge_u = solid[there + step_u]
                                edge_v = solid[there + step_v]
                                diagonal = solid[there + step_u + step_v]
                                level = (
                                    0 if edge_u + edge_v == 2 else 3 - edge_u - edge_v - diagonal
                                )
                                ao |= level << (2 * corner)
                            key = 1 + (int(voxels[here]) | OPAQUE << 8 | ao << 9)
                        elif voxels[here] == WATER and voxels[there] == AIR:
                            key = 1 + (WATER | LIQUID << 8 | 0xFF << 9)
                        keys[u, v] = key
                        used[u, v] = False
                plane = layer + 1 if sign > 0 else layer
                for u in range(n):
                    for v in range(n):
                        key = keys[u, v]
                        if key == 0 or used[u, v]:
                            continue
                        ao = (key - 1) >> 9
                        along_v = (ao & 3) == ((ao >> 4) & 3) and ((ao >> 2) & 3) == (ao >> 6)
                        along_u = (ao & 3) == ((ao >> 2) & 3) and ((ao >> 4) & 3) == (ao >> 6)
                        width = 1
                        if along_v:
                            while v + width < n and keys[u, v + width] == key:
                                if used[u, v + width]:
                                    break
                                width += 1
                        height = 1
                        if along_u:
                            while u + height < n:
                                row_matches = True
                                for w in range(width):
                                    if keys[u + height, v + w] != key or used[u + height, v + w]:
                                        row_matches = False
                                        break
                                if not row_matches:
                                    break
                                height += 1
                        for h in range(height):
                            for w in range(width):
                                used[u + h, v + w] = True
                        if count == len(quads):
                            grown = np.empty((2 * len(quads), _FIELDS), dtype=np.int32)
                            grown[:count] = quads
                            quads = grown
                        record = quads[count]
                        record[0] = axis
                        record[1] = sign
                        record[2] = plane
                        record[3] = u
                        record[4] = v
                        record[5] = height
                        record[6] = width
                        record[7] = (key - 1) & 0xFF
                        record[8] = ((key - 1) >> 8) & 1
                        record[9] = ao
                        count += 1
    return quads[:count].copy()


_XYZ_OF_ARRAY_AXIS = np.array([1, 2, 0], dtype=np.int64)
"""Position column (x 0, y 1, z 2) of array axes 0 (y), 1 (z) and 2 (x)."""
_ORIENTATION = np.array([1, -1, 1], dtype=np.int64)
"""Per normal axis (array order), the sign of (first in-plane axis) x (second) along it in
x, y, z: z x x = +y, y x x = -z, y x z = +x. A quad's triangles (00, 10, 11) and (00, 11, 01)
turn that way; they are reversed where it is not the face's outward sign."""


def _assemble(quads: npt.NDArray[np.int32], spacing: int, n: int) -> BlockMesh:
    """The vertices, triangles and attributes of sorted quad records of a chunk of side n."""
    positions, normals, uvs, ao, vertex_materials, indices = _vertices(quads, spacing, n)
    colors = np.empty((len(ao), RGBA), dtype=np.uint8)
    colors[:, :3] = AO_BYTES[ao][:, None]
    colors[:, 3] = 255
    mesh = Mesh(
        positions=positions,
        normals=normals,
        indices=indices,
        materials=vertex_materials,
        colors=colors,
        uvs=uvs,
    )
    return BlockMesh(mesh, ao, quads[:, 7].astype(np.uint8), quads[:, 8].astype(np.uint8))


@numba.njit(cache=True, nogil=True)
def _vertices(
    quads: npt.NDArray[np.int32], spacing: int, n: int
) -> tuple[
    npt.NDArray[np.float32],
    npt.NDArray[np.float32],
    npt.NDArray[np.float32],
    npt.NDArray[np.uint8],
    npt.NDArray[np.uint8],
    npt.NDArray[np.uint32],
]:  # pragma: no cover
    """Positions (V, 3), normals (V, 3), UVs (V, 2) float32, AO (V,) and material (V,) uint8
    of the vertices, and triangles (2Q, 3) uint32, of quad records. A quad's corners are 00,
    10, 01, 11 of (u, v); a corner alike in position, normal, AO and material to one already
    made is that vertex (vertices numbered in order of first use). UVs are the corner's
    chunk-local block coordinates along the plane: s along its second axis, t against its
    first, from the chunk's far side (on side faces the first axis is y, so an image's top is
    up, and t counts blocks down from the chunk's top); whole numbers from 0 to N * spacing,
    so a texture repeats once a block on every quad."""
    count = len(quads)
    positions = np.zeros((4 * count, 3), dtype=np.float32)
    normals = np.zeros((4 * count, 3), dtype=np.float32)
    uvs = np.empty((4 * count, 2), dtype=np.float32)
    ao = np.empty(4 * count, dtype=np.uint8)
    vertex_materials = np.empty(4 * count, dtype=np.uint8)
    indices = np.empty((2 * count, 3), dtype=np.uint32)
    made = numba.typed.Dict.empty(key_type=numba.types.int64, value_type=numba.types.int64)
    corner_vertex = np.empty(4, dtype=np.int64)
    vertices = 0
    for quad in range(count):
        axis, sign, plane = quads[quad, 0], quads[quad, 1], quads[quad, 2]
        u_axis = 1 if axis == 0 else 0
        v_axis = 1 if axis == 2 else 2
        packed, material = quads[quad, 9], quads[quad, 7]
        direction = 2 * axis + (sign > 0)
        for corner in range(4):
            u = quads[quad, 3] + quads[quad, 5] * (corner & 1)
            v = quads[quad, 4] + quads[quad, 6] * (corner >> 1)
            level = (packed >> (2 * corner)) & 3
            key = ((((plane * 128 + u) * 128 + v) * 8 + direction) * 4 + level) * 256 + material
            vertex = made.get(key, -1)
            if vertex < 0:
                vertex = vertices
                vertices += 1
                made[key] = vertex
                positions[vertex, _XYZ_OF_ARRAY_AXIS[axis]] = plane * spacing
                positions[vertex, _XYZ_OF_ARRAY_AXIS[u_axis]] = u * spacing
                positions[vertex, _XYZ_OF_ARRAY_AXIS[v_axis]] = v * spacing
                normals[vertex, _XYZ_OF_ARRAY_AXIS[axis]] = sign
                uvs[vertex, 0] = v * spacing
                uvs[vertex, 1] = (n - u) * spacing
                ao[vertex] = level
                vertex_materials[vertex] = material
            corner_vertex[corner] = vertex
        # The diagonal of the smaller AO sum: 00-11, or 10-01 (see the module).
        if (packed & 3) + (packed >> 6) <= ((packed >> 2) & 3) + ((packed >> 4) & 3):
            a, b, c, d, e, f = 0, 1, 3, 0, 3, 2
        else:
            a, b, c, d, e, f = 0, 1, 2, 1, 3, 2
        if _ORIENTATION[axis] * sign < 0:
            b, c, e, f = c, b, f, e
        indices[2 * quad, 0] = corner_vertex[a]
        indices[2 * quad, 1] = corner_vertex[b]
        indices[2 * quad, 2] = corner_vertex[c]
        indices[2 * quad + 1, 0] = corner_vertex[d]
        indices[2 * quad + 1, 1] = corner_vertex[e]
        indices[2 * quad + 1, 2] = corner_vertex[f]
    return (
        positions[:vertices].copy(),
        normals[:vertices].copy(),
        uvs[:vertices].copy(),
        ao[:vertices].copy(),
        vertex_materials[:vertices].copy(),
        indices,
    )


@_warmup.register
def _compile() -> None:
    """Compile the kernel (or load it from numba's cache) on one stone voxel in water."""
    halo = np.full((3, 3, 3), WATER, dtype=np.uint8)
    halo[1, 1, 1] = 1
    _vertices(_greedy_quads(halo, np.zeros(len(_ARRAY_DIRECTION), dtype=np.uint8)), 1, 1)
