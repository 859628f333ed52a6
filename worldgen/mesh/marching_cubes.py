"""Marching cubes: a welded, manifold, consistently wound triangle mesh of ``density > level``.

Conventions
-----------
- The density is sampled on a grid indexed ``[y, z, x]``; positions come out as (x, y, z) in
  grid units, sample ``[j, k, i]`` at ``(i, j, k)`` (minus the halo, see below).
- **Solid is ``density > level``; a sample exactly at the level is air.** An edge is crossed
  when exactly one of its two samples is solid, and gets one vertex, shared by every triangle
  that uses the edge (the mesh is welded; vertex ``v`` is the ``v``-th crossed edge in
  ``[y, z, x]`` order, x-edge before y-edge before z-edge at each sample).
- The vertex sits at ``lower + t`` along its edge, ``t = (level - d_lower) / (d_upper -
  d_lower)`` computed in float64 from the two samples, always lower sample first, clamped to
  ``[GRID_CLEARANCE, 1 - GRID_CLEARANCE]`` and then rounded to float32. **A vertex keeps at
  least** :data:`GRID_CLEARANCE` **from every grid point**, a power of two that is also the
  GLB's quantization step: a sample exactly at the level (``t = 0`` or ``1``) or within that
  distance of it moves the vertex to the clearance. The clearance survives what a client does
  to the vertex: adding an integer chunk origin (exact in float64 for any world coordinate)
  and rounding to multiples of the quantization step (``lower + k * step`` with ``1 <= k <=
  1/step - 1``). Vertices on distinct edges are then distinct points strictly inside their
  edges, in chunk and in world coordinates, quantized or not; no line meets the insides of
  three edges of a cube, so **no triangle has zero area and no edge is shared by more than
  two triangles**, whatever the input.
- Normals are the negated density gradient (central differences; one-sided on the array's
  border), interpolated along the edge with ``t`` and normalised, so they point from solid into
  air. Where that gradient vanishes, the normal is the edge's direction from solid to air.
- Cube cases come from :mod:`worldgen.mesh.tables`, which resolves every ambiguous face by one
  rule (solid corners on a face diagonal are separated), so neighbouring cubes always agree and
  the mesh is a 2-manifold with boundary only on the array's border. Triangles are
  counter-clockwise seen from the air side.

Chunks
------
:func:`marching_cubes_with_halo` meshes the interior of an array with one extra sample on every
side: for a chunk of N voxels, density of shape (N+3, N+3, N+3) covering world points c*N-1 ..
c*N+N+1 per axis, it meshes the (N+1)^3 points c*N .. c*N+N and returns chunk-local positions
in 0..N. The halo only feeds central differences, so every normal uses the same samples in
both chunks sharing it. A vertex on a chunk face lies on an edge within that face; its
coordinate across the face is the integer 0 or N, and its other two come from the same samples
in the same order in both chunks, so after adding the chunk origins they are bit-identical.
"""

from __future__ import annotations

import numba
import numpy as np
import numpy.typing as npt

from worldgen import _warmup
from worldgen.errors import InvalidArgumentType, InvalidArgumentValue
from worldgen.mesh.tables import EDGE_AXIS, EDGE_OFFSET, TRIANGLE_COUNT, TRIANGLES
from worldgen.mesh.types import Mesh

_NO_VERTEX = -1  # edge id of an edge the surface does not cross
_HALO = 1  # samples on each side of a chunk's density that only feed normals
_MIN_SAMPLES = 2  # samples per axis needed for one cube
_X, _Y, _Z = 0, 1, 2  # axis numbers, as in the edge table
_AXIS_DIMENSION = (2, 0, 1)  # array dimension of axis x, y, z: arrays are [y, z, x]
_CENTRAL_WEIGHT = 0.5  # a central difference spans two sample spacings

GRID_CLEARANCE = 2.0**-9
"""Least distance, in grid units, from a vertex to the ends of its edge. A power of two, so
``origin + lower + k * GRID_CLEARANCE`` is exact in float64 and in float32 chunk-local
coordinates (N <= 127 needs 7 + 9 bits); equal to the GLB's quantization step
(``worldgen.formats.gltf.POSITION_STEP``), so quantized vertices keep at least one step too.
It moves a vertex by less than 2 mm for 1 m voxels."""


@numba.njit(cache=True, nogil=True)
def _difference(density: np.ndarray, y: int, z: int, x: int, axis: int) -> float:
    """Derivative of ``density`` along ``axis`` at ``[y, z, x]``.

    Central difference inside the array, one-sided on its border (as ``np.gradient``).
    """
    index = x if axis == _X else (y if axis == _Y else z)
    low = index - 1 if index > 0 else index
    high = index + 1 if index < density.shape[_AXIS_DIMENSION[axis]] - 1 else index
    weight = _CENTRAL_WEIGHT if high - low == 2 else 1.0
    if axis == _X:
        return float((np.float64(density[y, z, high]) - density[y, z, low]) * weight)
    if axis == _Y:
        return float((np.float64(density[high, z, x]) - density[low, z, x]) * weight)
    return float((np.float64(density[y, high, x]) - density[y, low, x]) * weight)


@numba.njit(cache=True, nogil=True)
def _interpolated_difference(
    density: np.ndarray,
    lower: tuple[int, int, int],
    upper: tuple[int, int, int],
    axis: int,
    t: float,
) -> float:
    """Derivative along ``axis`` at the two [y, z, x] ends of an edge, interpolated at ``t``."""
    at_lower = _difference(density, lower[0], lower[1], lower[2], axis)
    at_upper = _difference(density, upper[0], upper[1], upper[2], axis)
    return (1.0 - t) * at_lower + t * at_upper


@numba.njit(cache=True, nogil=True, inline="always")
def _edge_fraction(lower: float, upper: float, level: float) -> float:
    """Where the level lies between two samples, kept ``GRID_CLEARANCE`` from either end."""
    t = (level - lower) / (upper - lower)
    return min(max(t, GRID_CLEARANCE), 1.0 - GRID_CLEARANCE)


@numba.njit(cache=True, nogil=True, inline="always")
def _add_edge(
    edge_ids: np.ndarray, edges: np.ndarray, count: int, y: int, z: int, x: int, axis: int
) -> int:
    """Give the edge from (y, z, x) along ``axis`` vertex id ``count``; return the next id."""
    edge_ids[axis, y, z, x] = count
    edges[count, 0] = y
    edges[count, 1] = z
    edges[count, 2] = x
    edges[count, 3] = axis
    return count + 1


@numba.njit(cache=True, nogil=True)
def _crossed_edges(solid: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """Number the crossed edges.

    Returns the (3, Y, Z, X) int32 vertex id of the edge from each sample along each axis
    (``_NO_VERTEX`` where not crossed), the (V, 4) int32 (y, z, x, axis) of each vertex's edge,
    and V. Listing the crossed edges lets later passes visit only them.
    """
    my, mz, mx = solid.shape
    edge_ids = np.empty((3, my, mz, mx), dtype=np.int32)  # every element written below
    edges = np.empty((3 * my * mz * mx, 4), dtype=np.int32)  # the first V rows are written
    count = 0
    for y in range(my):
        for z in range(mz):
            for x in range(mx):
                here = solid[y, z, x]
                # One test per axis, unrolled: this loop visits every sample.
                edge_ids[_X, y, z, x] = _NO_VERTEX
                edge_ids[_Y, y, z, x] = _NO_VERTEX
                edge_ids[_Z, y, z, x] = _NO_VERTEX
                if x + 1 < mx and solid[y, z, x + 1] != here:
                    count = _add_edge(edge_ids, edges, count, y, z, x, _X)
                if y + 1 < my and solid[y + 1, z, x] != here:
                    count = _add_edge(edge_ids, edges, count, y, z, x, _Y)
                if z + 1 < mz and solid[y, z + 1, x] != here:
                    count = _add_edge(edge_ids, edges, count, y, z, x, _Z)
    return edge_ids, edges, count


@numba.njit(cache=True, nogil=True)
def _cube_cases(solid: np.ndarray) -> tuple[np.ndarray, np.ndarray, int, int]:
    """The case of every cube that the surface crosses.

    Returns (C,) int64 flat sample indices ``(y * Z + z) * X + x`` of the minimum corners
    and (C,) uint8 cases of the C crossed cubes, then C and F (the triangle count). Bit ``c``
    of a case is corner ``c``, at (x, y, z) offset ``(c & 1, c >> 1 & 1, c >> 2 & 1)``.
    """
    my, mz, mx = solid.shape
    total = (my - 1) * (mz - 1) * (mx - 1)
    cubes = np.empty(total, dtype=np.int64)  # the first C elements are written
    cases = np.empty(total, dtype=np.uint8)
    crossed = 0
    count = 0
    for y in range(my - 1):
        for z in range(mz - 1):
            for x in range(mx - 1):
                case = (
                    solid[y, z, x]
                    | solid[y, z, x + 1] << 1
                    | solid[y + 1, z, x] << 2
                    | solid[y + 1, z, x + 1] << 3
                    | solid[y, z + 1, x] << 4
                    | solid[y, z + 1, x + 1] << 5
                    | solid[y + 1, z + 1, x] << 6
                    | solid[y + 1, z + 1, x + 1] << 7
                )
                if TRIANGLE_COUNT[case]:
                    cubes[crossed] = (y * mz + z) * mx + x
                    cases[crossed] = case
                    crossed += 1
                    count += TRIANGLE_COUNT[case]
    return cubes, cases, crossed, count


@numba.njit(cache=True, nogil=True)
def _write_vertex(
    density: np.ndarray,
    level: float,
    halo: int,
    point: tuple[int, int, int],
    axis: int,
    positions: np.ndarray,
    normals: np.ndarray,
    vertex: int,
) -> tuple[int, int, int]:
    """Write the position and normal of the vertex on the edge from ``point`` along ``axis``.

    ``point`` is (y, z, x) in the meshed region. Returns the array index [y, z, x] of the
    edge's solid sample.
    """
    y, z, x = point
    ay, az, ax = y + halo, z + halo, x + halo
    by, bz, bx = ay + (axis == _Y), az + (axis == _Z), ax + (axis == _X)
    lower, upper = np.float64(density[ay, az, ax]), np.float64(density[by, bz, bx])
    t = _edge_fraction(lower, upper, level)
    positions[vertex, _X] = x
    positions[vertex, _Y] = y
    positions[vertex, _Z] = z
    start = x if axis == _X else (y if axis == _Y else z)
    positions[vertex, axis] = np.float32(start + t)
    # Normal: minus the gradient interpolated along the edge, normalised.
    gx = _interpolated_difference(density, (ay, az, ax), (by, bz, bx), _X, t)
    gy = _interpolated_difference(density, (ay, az, ax), (by, bz, bx), _Y, t)
    gz = _interpolated_difference(density, (ay, az, ax), (by, bz, bx), _Z, t)
    length = np.sqrt(gx * gx + gy * gy + gz * gz)
    lower_solid = lower > level
    if length > 0.0:
        scale = -1.0 / length
        normals[vertex, _X] = np.float32(gx * scale)
        normals[vertex, _Y] = np.float32(gy * scale)
        normals[vertex, _Z] = np.float32(gz * scale)
    else:
        # No gradient: point along the edge, from its solid sample to its air sample.
        normals[vertex, axis] = np.float32(1.0 if lower_solid else -1.0)
    if lower_solid:
        return ay, az, ax
    return by, bz, bx


@numba.njit(cache=True, nogil=True)
def _march(
    density: np.ndarray,
    level: float,
    halo: int,
    materials: np.ndarray,
    with_materials: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Mesh ``density[halo:-halo, ...]`` (all of it for ``halo = 0``); see the module docstring.

    Returns positions (V, 3) float32, normals (V, 3) float32, indices (F, 3) uint32 and
    materials (V,) uint8 (zeros unless ``with_materials``, then looked up at solid samples).
    """
    ny, nz, nx = density.shape
    my, mz, mx = ny - 2 * halo, nz - 2 * halo, nx - 2 * halo
    # 1. Classify the samples of the meshed region.
    solid = np.empty((my, mz, mx), dtype=np.uint8)
    for y in range(my):
        for z in range(mz):
            for x in range(mx):
                solid[y, z, x] = density[y + halo, z + halo, x + halo] > level
    # 2. Number the crossed edges and list the crossed cubes.
    edge_ids, edges, vertex_count = _crossed_edges(solid)
    cubes, cases, crossed, triangle_count = _cube_cases(solid)
    # 3. One vertex per crossed edge.
    positions = np.empty((vertex_count, 3), dtype=np.float32)  # every row written below
    normals = np.zeros((vertex_count, 3), dtype=np.float32)
    vertex_materials = np.zeros(vertex_count, dtype=np.uint8)
    for vertex in range(vertex_count):
        point = (edges[vertex, 0], edges[vertex, 1], edges[vertex, 2])
        sy, sz, sx = _write_vertex(
            density, level, halo, point, edges[vertex, 3], positions, normals, vertex
        )
        if with_materials:
            vertex_materials[vertex] = materials[sy, sz, sx]
    # 4. Triangles from the case table; an edge's id sits at a fixed offset from the cube's.
    edge_offsets = np.empty(len(EDGE_AXIS), dtype=np.int64)
    for edge in range(len(EDGE_AXIS)):
        edge_offsets[edge] = (
            (EDGE_AXIS[edge] * my + EDGE_OFFSET[edge, _Y]) * mz + EDGE_OFFSET[edge, _Z]
        ) * mx + EDGE_OFFSET[edge, _X]
    flat_ids = edge_ids.ravel()
    indices = np.empty((triangle_count, 3), dtype=np.uint32)  # every row written below
    triangle = 0
    for index in range(crossed):
        case = cases[index]
        cube = cubes[index]
        for slot in range(TRIANGLE_COUNT[case]):
            for corner in range(3):
                edge = TRIANGLES[case, slot, corner]
                indices[triangle, corner] = flat_ids[cube + edge_offsets[edge]]
            triangle += 1
    return positions, normals, indices, vertex_materials


def marching_cubes(
    density: npt.ArrayLike,
    level: float = 0.0,
    *,
    materials: npt.NDArray[np.uint8] | None = None,
) -> Mesh:
    """Mesh the surface ``density == level`` of a whole grid.

    Parameters
    ----------
    density : (Y, Z, X) real array, [y, z, x]
        Samples; ``density > level`` is solid. Cast to float32; must be finite.
    level : float
        The iso-level.
    materials : (Y, Z, X) uint8, optional
        Material of each sample; each vertex gets the material of its edge's solid sample.

    Returns
    -------
    Mesh
        Positions (x, y, z) in grid units (sample ``[j, k, i]`` is at ``(i, j, k)``), unit
        normals from solid to air (one-sided differences on the border), triangles
        counter-clockwise from the air side, ``materials`` when given. An array with fewer
        than 2 samples on an axis, or with no crossed edge, gives an empty mesh.
    """
    return _mesh(density, level, materials, halo=0)


def marching_cubes_with_halo(
    density: npt.ArrayLike,
    level: float = 0.0,
    *,
    materials: npt.NDArray[np.uint8] | None = None,
) -> Mesh:
    """Mesh the interior of a grid with a one-sample halo: the entry point for chunks.

    Parameters
    ----------
    density : (Y+2, Z+2, X+2) real array, [y, z, x]
        Samples of the meshed points plus one on each side; a chunk of N voxels passes
        (N+3)^3 samples covering world points c*N-1 .. c*N+N+1. Cast to float32; finite.
    level : float
        The iso-level; ``density > level`` is solid.
    materials : (Y+1, Z+1, X+1) uint8, optional
        Material of each sample, indexed like ``density`` (so ``materials[1:, 1:, 1:]`` are
        the meshed points); a chunk passes (N+2)^3 covering c*N-1 .. c*N+N. Only the meshed
        points are read: the last halo layer of ``density`` is never a vertex's solid sample.

    Returns
    -------
    Mesh
        As :func:`marching_cubes`, positions local to the first interior sample (0..N for a
        chunk), normals from central differences everywhere.
    """
    return _mesh(density, level, materials, halo=_HALO)


def _mesh(
    density: npt.ArrayLike, level: float, materials: npt.NDArray[np.uint8] | None, halo: int
) -> Mesh:
    """Check the arguments, run the kernel, and wrap its arrays in a :class:`Mesh`."""
    samples = _as_density(density)
    level = _as_level(level)
    material_shape = tuple(max(n - halo, 0) for n in samples.shape)
    material_array = _as_materials(materials, material_shape)
    if min(samples.shape) - 2 * halo < _MIN_SAMPLES:
        empty = Mesh.empty()
        if material_array is None:
            return empty
        return Mesh(empty.positions, empty.normals, empty.indices, np.zeros(0, dtype=np.uint8))
    positions, normals, indices, vertex_materials = _march(
        samples,
        level,
        halo,
        np.zeros((1, 1, 1), dtype=np.uint8) if material_array is None else material_array,
        material_array is not None,
    )
    return Mesh(
        positions=positions,
        normals=normals,
        indices=indices,
        materials=None if material_array is None else vertex_materials,
    )


def _as_density(density: npt.ArrayLike) -> npt.NDArray[np.float32]:
    """``density`` as a C-contiguous float32 3-D array, or raise."""
    array = np.asarray(density)
    if array.dtype.kind not in "iuf":
        raise InvalidArgumentType(
            f"density must be an array of real numbers, got dtype {array.dtype}",
            parameter="density",
        )
    if array.ndim != 3:
        raise InvalidArgumentValue(
            f"density must be 3-D [y, z, x], got shape {array.shape}", parameter="density"
        )
    samples = np.ascontiguousarray(array, dtype=np.float32)
    if not np.isfinite(samples).all():
        raise InvalidArgumentValue(
            "density must be finite, got NaN or infinity", parameter="density"
        )
    return samples


def _as_level(level: object) -> float:
    """``level`` as a finite float, or raise."""
    if isinstance(level, bool | np.bool_) or not isinstance(level, int | float | np.number):
        raise InvalidArgumentType(
            f"level must be a real number, got {type(level).__name__}", parameter="level"
        )
    value = float(level)
    if not np.isfinite(value):
        raise InvalidArgumentValue(f"level must be finite, got {value}", parameter="level")
    return value


def _as_materials(
    materials: npt.NDArray[np.uint8] | None, shape: tuple[int, ...]
) -> npt.NDArray[np.uint8] | None:
    """``materials`` as a C-contiguous uint8 array of ``shape``, or raise; None stays None."""
    if materials is None:
        return None
    array = np.asarray(materials)
    if array.dtype != np.uint8:
        raise InvalidArgumentType(
            f"materials must be uint8, got dtype {array.dtype}", parameter="materials"
        )
    if array.shape != shape:
        raise InvalidArgumentValue(
            f"materials must have shape {shape}, got {array.shape}", parameter="materials"
        )
    return np.ascontiguousarray(array)


@_warmup.register
def _compile() -> None:
    """Compile the kernel (or load it from numba's cache) on a tiny sphere, with materials."""
    axis = np.arange(-2, 3, dtype=np.float32)
    ball = 1.5 - np.sqrt(axis[:, None, None] ** 2 + axis[None, :, None] ** 2 + axis**2)
    marching_cubes(ball, materials=np.ones(ball.shape, dtype=np.uint8))
