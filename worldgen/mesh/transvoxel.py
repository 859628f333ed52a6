"""Level-of-detail chunk meshes whose seams with a finer neighbour close: Lengyel's Transvoxel.

A LOD-k chunk (k >= 1, sample spacing ``s = 2**k`` blocks, N voxels per axis) is meshed into

- a **body**: marching cubes over its own samples, exactly as a LOD-0 chunk but with positions
  in blocks (grid units times ``s``), so two neighbours at the same level join bit-exactly;
- six **transition parts**, one per face in :data:`FACES` order: one layer of transition cells
  (see :mod:`worldgen.mesh.transition_tables`) between the face's full-resolution samples
  (spacing ``s/2``, the finer level's) and the chunk's own samples on that face, pushed inward
  to the plane ``TRANSITION_WIDTH * s`` from the face;
- six **body shifts**, additive displacements (glTF morph targets) of the body's vertices: shift
  ``f`` compresses the boundary cell layer of face ``f`` so the face plane lands on the
  transition part's inner side, ``x -> w*s + (1 - w)*x`` across the face (``w`` =
  :data:`TRANSITION_WIDTH`). A vertex that lies on another face plane of the chunk never moves
  (a neighbour across that face may be at the same level and must still match), so the shifts
  add up where two faces meet.

**Client rule.** For every face whose neighbour is one level finer, set that face's morph
weight to 1 and show its transition part; for every other face, weight 0 and hide it.

Seams. The transition part's front vertices sit on the fine edges of the face, computed from
the same two samples in the same order (lower coordinate first) with the same clamped
``_edge_fraction`` as the finer chunk's marching cubes, so they agree with it to float32
rounding of the two chunks' local coordinates (a few ulp of ``N * s``, not bit for bit: the
local coordinates differ by a chunk offset). Its inner vertices are the body's face vertices
after the shift, computed by the same float32 operations, so they coincide with them exactly.
Where a transition cell's side lies on another face plane, its inner vertices do not move
(the rule above), the side collapses onto the chunk's edge line, and its segment there is the
one the neighbouring transition part (or the same-level chunk beyond) has too. Where the fine
and the coarse crossing on such a line coincide (density linear along the edge, common in
terrain interpolated from a lattice) the triangle bridging them has two corners at one point:
such zero-area triangles are left out (the neighbouring part leaves out its twin, and the
surface stays closed by position). Where they nearly coincide the bridge is a sliver of
near-zero area, inherent to closing the seam there.

Normals of transition vertices are the negated coarse density gradient (central differences
over the density halo, as the body), bilinearly interpolated on the face plane at the vertex.
Each vertex's material is that of the **nearest solid coarse sample** to its edge's solid
sample (the voxel whose minimum corner that sample is, as the body's vertices take theirs),
in 3-D over the samples the materials cover (halo included); ties go to the larger density,
then to the lower (y, z, x) index. So an inner vertex (its solid sample is a coarse one) has
the body's material bit for bit, and a front vertex whose solid sample is a finer one between
coarse samples of air (the finer chunk's bumps) never takes the air or water of the coarse
voxel it falls in, but the material of the surface next to it. Where the chunk holds no solid
sample at all (a feature thinner than the spacing, only on the face) a vertex takes
``fallback_material``. The rule depends on the point alone, not on the face, so a vertex on
a chunk edge line gets the same material in both faces' parts.

Finer neighbours on two faces that share an edge (which the client layout, nested square rings
in x and z, never has) close too in the tests, but the two transition layers then share the
column ``[0, w*s]^2`` along that edge and may intersect there: not supported.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
import numpy.typing as npt

from worldgen import _warmup
from worldgen.errors import InvalidArgumentType, InvalidArgumentValue
from worldgen.mesh.faces import FACES, check_faces
from worldgen.mesh.marching_cubes import _as_density, _edge_fraction, _march
from worldgen.mesh.transition_tables import TRANSITION_TRIANGLE_COUNT, TRANSITION_TRIANGLES
from worldgen.mesh.types import Mesh

TRANSITION_WIDTH = 0.5
"""Depth of the transition cells as a fraction of the chunk's spacing ``s``."""

_FACE_AXES = (
    # (normal axis, 0 = min face / 1 = max face, p axis, q axis): p, q are the face array's
    # dimensions, [y, z, x] without the normal axis.
    (0, 0, 1, 2),
    (0, 1, 1, 2),
    (1, 0, 2, 0),
    (1, 1, 2, 0),
    (2, 0, 1, 0),
    (2, 1, 1, 0),
)
_FACE_AXES_ARRAY = np.array(_FACE_AXES, dtype=np.int64)
_FACE_AXES_ARRAY.flags.writeable = False
_SLOTS = 16  # vertex slots of a transition cell
_PACK = 10  # bits per grid index in a packed edge location: kind << 20 | a << 10 | b


@dataclass(frozen=True)
class LodMesh:
    """A LOD chunk's meshes: body, per-face body shifts and per-face transition parts.

    Parameters
    ----------
    body : Mesh
        Marching cubes over the chunk's samples; positions (V, 3) float32 in blocks relative
        to the chunk origin (0..N*s), normals, triangles, ``materials`` (V,) uint8.
    body_shifts : (6, V, 3) float32
        Displacement of every body vertex for each face, :data:`FACES` order: the morph target
        applied with weight 1 when that face's neighbour is one level finer. Non-zero only
        along the face's normal axis and only for vertices within one cell of the face (a few
        per cent of V; a glTF sparse accessor holds it compactly).
    transitions : tuple of 6 Mesh
        Transition part of each face, :data:`FACES` order, positions final (already shifted),
        in blocks relative to the chunk origin, with ``materials``; empty where the surface
        does not cross the face. Its vertices never move (their shift for every other face is
        zero by the rule, since they lie on their own face's plane).
    """

    body: Mesh
    body_shifts: npt.NDArray[np.float32]
    transitions: tuple[Mesh, ...]


def lod_mesh(
    density_halo: npt.ArrayLike,
    materials_halo: npt.NDArray[np.uint8],
    face_density: npt.ArrayLike,
    spacing: int,
    *,
    fallback_material: int = 0,
    faces: tuple[str, ...] = FACES,
) -> LodMesh:
    """Mesh a LOD chunk: body, body shifts and the transition parts of ``faces``.

    Parameters
    ----------
    density_halo : (N+3, N+3, N+3) real array, [y, z, x]
        The chunk's samples at spacing ``spacing`` with a one-sample halo (as a LOD-0 chunk's
        ``density_halo``); ``density > 0`` is solid.
    materials_halo : (N+2, N+2, N+2) uint8, [y, z, x]
        Material of each voxel, halo included (as a LOD-0 chunk's).
    face_density : (len(faces), 2N+1, 2N+1) real array
        Density on each face plane of ``faces`` at spacing ``spacing / 2``, in that order,
        in-plane dimensions those of the chunk arrays without the normal axis (x faces [y, z],
        y faces [z, x], z faces [y, x]); entries at even indices must equal the chunk's own
        samples.
    spacing : int
        Sample spacing ``s = 2**k`` in blocks, k >= 1.
    fallback_material : int
        Material (0..255) of transition vertices when no sample of the chunk, halo included,
        is solid (see the module doc; a caller with a palette passes a solid one).
    faces : tuple of str
        The faces whose transition parts to mesh (names of :data:`FACES` in that order,
        ``worldgen.terrain.lod.check_faces``); the others' are empty. Every face's body shift
        is computed whatever ``faces`` says (it needs no face samples).

    Returns
    -------
    LodMesh
        Positions in blocks relative to the chunk origin.

    Raises
    ------
    InvalidArgumentType, InvalidArgumentValue
        For arrays of the wrong kind or shape, non-finite samples, a spacing that is not a
        power of two >= 2, face samples that disagree with the chunk's own, or a fallback
        material that is not an integer in 0..255.
    """
    step = _as_spacing(spacing)
    density = _as_density(density_halo)
    n = density.shape[0] - 3
    if n < 1 or density.shape != (n + 3,) * 3:
        raise InvalidArgumentValue(
            f"density_halo must be (N+3, N+3, N+3) with N >= 1, got {density.shape}",
            parameter="density_halo",
        )
    materials = _as_materials(materials_halo, n)
    fallback = _as_material_id(fallback_material)
    meshed = check_faces(faces)
    planes = _as_face_density(face_density, density, n, meshed)
    positions, normals, indices, vertex_materials = _march(density, 0.0, 1, materials, True)
    positions *= np.float32(step)
    body = Mesh(positions, normals, indices, vertex_materials)
    shifts = np.zeros((len(FACES), len(positions), 3), dtype=np.float32)
    _body_shifts(positions, n * step, step, _FACE_AXES_ARRAY, shifts)
    empty = dataclasses.replace(Mesh.empty(), materials=np.zeros(0, np.uint8))
    transitions = tuple(
        _transition(density, materials, planes[meshed.index(name)], face, n, step, fallback)
        if name in meshed
        else empty
        for face, name in enumerate(FACES)
    )
    return LodMesh(body=body, body_shifts=shifts, transitions=transitions)


@numba.njit(cache=True, nogil=True)
def _body_shifts(
    positions: np.ndarray, extent: int, step: int, face_axes: np.ndarray, out: np.ndarray
) -> None:
    """Write into ``out`` (6, V, 3) every face's shift of every position (float32 arithmetic;
    see the module doc)."""
    far = np.float32(extent)
    s = np.float32(step)
    width = np.float32(TRANSITION_WIDTH)
    for v in range(len(positions)):
        on_plane = 0  # how many face planes of the chunk the vertex lies on
        for other in range(3):
            on_plane += positions[v, other] == 0 or positions[v, other] == far
        for face in range(len(face_axes)):
            axis, side = face_axes[face, 0], face_axes[face, 1]
            coord = positions[v, axis]
            own = coord == 0 or coord == far
            if on_plane - own > 0:
                continue  # on another face plane: never moves for this face
            if side == 0 and coord < s:
                out[face, v, axis] = width * (s - coord)
            elif side == 1 and coord > far - s:
                out[face, v, axis] = -(width * (coord - (far - s)))


def _transition(
    density: npt.NDArray[np.float32],
    materials: npt.NDArray[np.uint8],
    fine: npt.NDArray[np.float32],
    face: int,
    n: int,
    step: int,
    fallback: int,
) -> Mesh:
    """The transition part of one face: a layer of N x N transition cells."""
    axis, side, p_axis, q_axis = _FACE_AXES[face]
    positions, normals, indices, vertex_materials = _transition_kernel(
        fine, density, materials, n, step, axis, side, p_axis, q_axis, _FLIPS[face], fallback
    )
    return Mesh(positions, normals, indices, vertex_materials)


@numba.njit(cache=True, nogil=True, inline="always")
def _at(array: np.ndarray, axes: tuple[int, int, int], normal: int, a: int, b: int) -> Any:
    """``array[y, z, x]`` at index ``normal`` on the face's normal axis, ``a`` on its p axis
    and ``b`` on its q axis (``axes`` = normal, p, q axis numbers)."""
    axis, p_axis, _ = axes
    ix = normal if axis == 0 else (a if p_axis == 0 else b)
    iy = normal if axis == 1 else (a if p_axis == 1 else b)
    iz = normal if axis == 2 else (a if p_axis == 2 else b)
    return array[iy, iz, ix]


@numba.njit(cache=True, nogil=True, inline="always")
def _add_edge(ids: np.ndarray, kind: int, a: int, b: int, where: np.ndarray, count: int) -> int:
    """Give the edge at (a, b) of the id grid of ``kind`` vertex id ``count``, noting where it
    is in ``where`` (packed, see :data:`_PACK`); return the next id."""
    ids[a, b] = count
    where[count] = (kind << (2 * _PACK)) | (a << _PACK) | b
    return count + 1


@numba.njit(cache=True, nogil=True)
def _face_gradient(
    density: np.ndarray, index: int, axes: tuple[int, int, int], n: int, gradient: np.ndarray
) -> None:
    """Fill ``gradient`` (N+1, N+1, 3) float64 with the x, y, z central differences at the
    face's samples (the face at ``index`` on its normal axis)."""
    axis, p_axis, q_axis = axes
    for p in range(n + 1):
        for q in range(n + 1):
            a, b = p + 1, q + 1
            gradient[p, q, axis] = 0.5 * (
                np.float64(_at(density, axes, index + 1, a, b))
                - _at(density, axes, index - 1, a, b)
            )
            gradient[p, q, p_axis] = 0.5 * (
                np.float64(_at(density, axes, index, a + 1, b))
                - _at(density, axes, index, a - 1, b)
            )
            gradient[p, q, q_axis] = 0.5 * (
                np.float64(_at(density, axes, index, a, b + 1))
                - _at(density, axes, index, a, b - 1)
            )


@numba.njit(cache=True, nogil=True, inline="always")
def _write_vertex(
    v: int,
    a: int,
    b: int,
    grid: np.ndarray,
    along: int,
    coarse: bool,
    density: np.ndarray,
    materials: np.ndarray,
    gradient: np.ndarray,
    frame: tuple[int, int, int, int, int, int, int],
    positions: np.ndarray,
    normals: np.ndarray,
    vertex_materials: np.ndarray,
) -> None:
    """Position, normal and material of vertex ``v``, on the edge of ``grid`` from (a, b)
    along ``along`` (0 = p, 1 = q).

    ``coarse`` grids (the back) are the chunk's own samples, spacing ``s``, shifted inward off
    the chunk's edge lines; the other is the face density, spacing ``s/2``. ``gradient`` is
    the density gradient at the face's samples (:func:`_face_gradient`). ``frame`` is (axis, side,
    p axis, q axis, N, spacing, fallback material).
    """
    axis, side, p_axis, q_axis, n, step, fallback = frame
    axes = (axis, p_axis, q_axis)
    index = 1 + (0 if side == 0 else n)
    extent = n * step
    ratio = 1 if coarse else 2  # grid samples per coarse sample
    last = n * ratio  # the grid's last index on either axis
    a2, b2 = (a + 1, b) if along == 0 else (a, b + 1)
    lower, upper = np.float64(grid[a, b]), np.float64(grid[a2, b2])
    t = _edge_fraction(lower, upper, 0.0)
    unit = np.float32(step if coarse else step / 2)
    if along == 0:
        positions[v, p_axis] = np.float32(a + t) * unit
        positions[v, q_axis] = np.float32(b) * unit
        edge_line = b in (0, last)
    else:
        positions[v, p_axis] = np.float32(a) * unit
        positions[v, q_axis] = np.float32(b + t) * unit
        edge_line = a in (0, last)
    if coarse and not edge_line:  # the body's face vertex after the face's shift
        inner = TRANSITION_WIDTH * step
        positions[v, axis] = np.float32(inner if side == 0 else extent - inner)
    else:
        positions[v, axis] = np.float32(0 if side == 0 else extent)
    # Normal: minus the coarse gradient, bilinear at the vertex (coarse units).
    cp = (a + (t if along == 0 else 0.0)) / ratio
    cq = (b + (t if along == 1 else 0.0)) / ratio
    p0, q0 = min(int(cp), n - 1), min(int(cq), n - 1)
    fp, fq = cp - p0, cq - q0
    length = 0.0
    for k in range(3):
        g = (
            (1 - fp) * (1 - fq) * gradient[p0, q0, k]
            + fp * (1 - fq) * gradient[p0 + 1, q0, k]
            + (1 - fp) * fq * gradient[p0, q0 + 1, k]
            + fp * fq * gradient[p0 + 1, q0 + 1, k]
        )
        normals[v, k] = -g
        length += g * g
    lower_solid = lower > 0
    if length > 0:
        scale = 1.0 / np.sqrt(length)
        for k in range(3):
            normals[v, k] = normals[v, k] * scale
    else:  # no gradient: along the edge, from its solid sample to its air sample
        normals[v, p_axis if along == 0 else q_axis] = 1.0 if lower_solid else -1.0
    # Material: that of the coarse sample nearest the edge's solid sample (see the module).
    sa, sb = (a, b) if lower_solid else (a2, b2)
    vertex_materials[v] = _nearest_solid_material(
        density, materials, axes, 2 * index, (2 // ratio) * sa + 2, (2 // ratio) * sb + 2, fallback
    )


@numba.njit(cache=True, nogil=True, inline="always")
def _nearest_solid_material(
    density: np.ndarray,
    materials: np.ndarray,
    axes: tuple[int, int, int],
    normal: int,
    p: int,
    q: int,
    fallback: int,
) -> int:
    """The material of the solid coarse sample nearest the point ``normal``, ``p``, ``q`` (on
    the face's normal, p and q axes, in half-spacing units from the halo's first sample),
    among the samples ``materials`` covers (halo indices 0..N+1); ties to the larger density,
    then to the lower (y, z, x) index; ``fallback`` if none is solid."""
    # (x, y, z) of the point in half spacings.
    tx = normal if axes[0] == 0 else (p if axes[1] == 0 else q)
    ty = normal if axes[0] == 1 else (p if axes[1] == 1 else q)
    tz = normal if axes[0] == 2 else (p if axes[1] == 2 else q)
    bx, by, bz = tx // 2, ty // 2, tz // 2
    last = materials.shape[0] - 1
    # The samples at or next to the point (1, 2 or 4: it lies on a sample, an edge or a
    # square) are all at the least distance any sample can have; if one is solid, the best
    # of them is the answer (the loops run in (y, z, x) order, so ties keep the first).
    best_value = np.float32(0)
    best_y = best_z = best_x = -1
    for y in range(by, min(by + ty % 2, last) + 1):
        for z in range(bz, min(bz + tz % 2, last) + 1):
            for x in range(bx, min(bx + tx % 2, last) + 1):
                value = density[y, z, x]
                if value > 0 and (best_y < 0 or value > best_value):
                    best_value, best_y, best_z, best_x = value, y, z, x
    if best_y >= 0:
        return int(materials[best_y, best_z, best_x])
    return _nearest_solid_search(density, materials, tx, ty, tz, fallback)


@numba.njit(cache=True, nogil=True)
def _nearest_solid_search(
    density: np.ndarray, materials: np.ndarray, tx: int, ty: int, tz: int, fallback: int
) -> int:
    """:func:`_nearest_solid_material` of the point (``tx``, ``ty``, ``tz``) (half spacings
    from the halo's first sample) when no sample next to it is solid: shells of growing
    Chebyshev radius ``r`` (in samples) around the sample at or below the point, which lie
    at least ``2r - 1`` half-spacings away, until a shell cannot hold anything nearer."""
    bx, by, bz = tx // 2, ty // 2, tz // 2
    last = materials.shape[0] - 1
    best_value = np.float32(0)
    best_y = best_z = best_x = -1
    reach = max(bx, by, bz, last - bx, last - by, last - bz)
    best_d2 = -1
    for r in range(reach + 1):
        if best_d2 >= 0 and best_d2 < (2 * r - 1) ** 2:
            break
        for y in range(max(by - r, 0), min(by + r, last) + 1):
            for z in range(max(bz - r, 0), min(bz + r, last) + 1):
                if abs(y - by) == r or abs(z - bz) == r:  # the whole row is on the shell
                    start, stop, stride = max(bx - r, 0), min(bx + r, last) + 1, 1
                else:  # only its two ends (r >= 1 here)
                    start, stop, stride = bx - r, bx + r + 1, 2 * r
                for x in range(start, stop, stride):
                    if x < 0 or x > last or density[y, z, x] <= 0:
                        continue
                    value = density[y, z, x]
                    d2 = (2 * x - tx) ** 2 + (2 * y - ty) ** 2 + (2 * z - tz) ** 2
                    if (
                        best_d2 < 0
                        or d2 < best_d2
                        or (d2 == best_d2 and value > best_value)
                        or (
                            d2 == best_d2
                            and value == best_value
                            and (y, z, x) < (best_y, best_z, best_x)
                        )
                    ):
                        best_d2, best_value = d2, value
                        best_y, best_z, best_x = y, z, x
    if best_d2 < 0:
        return fallback
    return int(materials[best_y, best_z, best_x])


@numba.njit(cache=True, nogil=True)
def _uniform(fine: np.ndarray) -> bool:
    """Whether every sample of the face is solid, or every one is air."""
    first = fine[0, 0] > 0
    for a in range(fine.shape[0]):
        for b in range(fine.shape[1]):
            if (fine[a, b] > 0) != first:
                return False
    return True


@numba.njit(cache=True, nogil=True)
def _transition_kernel(
    fine: np.ndarray,
    density: np.ndarray,
    materials: np.ndarray,
    n: int,
    step: int,
    axis: int,
    side: int,
    p_axis: int,
    q_axis: int,
    flip: bool,
    fallback: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Positions, normals, triangles and materials of one face's transition part.

    ``fine`` is the (2N+1, 2N+1) face density, ``density`` and ``materials`` the chunk's
    arrays with their halos.
    """
    size = 2 * n + 1
    if _uniform(fine):  # the surface does not cross the face
        return (
            np.zeros((0, 3), dtype=np.float32),
            np.zeros((0, 3), dtype=np.float32),
            np.zeros((0, 3), dtype=np.uint32),
            np.zeros(0, dtype=np.uint8),
        )
    # 1. Classify the face's samples and number the crossed edges in one pass: fine edges
    # (front) and, between even samples, coarse edges (back).
    solid = np.empty((size, size), dtype=np.bool_)
    # Vertex ids (int32, -1 where not crossed) of front p, front q, back p, back q edges.
    front_p = np.full((size - 1, size), -1, dtype=np.int32)
    front_q = np.full((size, size - 1), -1, dtype=np.int32)
    back_p = np.full((n, n + 1), -1, dtype=np.int32)
    back_q = np.full((n + 1, n), -1, dtype=np.int32)
    where = np.empty(2 * size * (size - 1) + 2 * n * (n + 1), dtype=np.int32)
    count = 0
    for a in range(size):
        for b in range(size):
            here = fine[a, b] > 0
            solid[a, b] = here
            if a > 0 and solid[a - 1, b] != here:
                count = _add_edge(front_p, 0, a - 1, b, where, count)
            if b > 0 and solid[a, b - 1] != here:
                count = _add_edge(front_q, 1, a, b - 1, where, count)
            if a % 2 == 0 and b % 2 == 0:
                if a > 0 and solid[a - 2, b] != here:
                    count = _add_edge(back_p, 2, a // 2 - 1, b // 2, where, count)
                if b > 0 and solid[a, b - 2] != here:
                    count = _add_edge(back_q, 3, a // 2, b // 2 - 1, where, count)
    # 2. Vertices.
    positions = np.empty((count, 3), dtype=np.float32)
    normals = np.zeros((count, 3), dtype=np.float32)
    vertex_materials = np.empty(count, dtype=np.uint8)
    coarse = np.ascontiguousarray(fine[::2, ::2])
    gradient = np.empty((n + 1, n + 1, 3), dtype=np.float64)
    _face_gradient(density, 1 + (0 if side == 0 else n), (axis, p_axis, q_axis), n, gradient)
    frame = (axis, side, p_axis, q_axis, n, step, fallback)
    mask = (1 << _PACK) - 1
    for v in range(count):
        kind = where[v] >> (2 * _PACK)
        _write_vertex(
            v,
            (where[v] >> _PACK) & mask,
            where[v] & mask,
            coarse if kind >= 2 else fine,
            kind % 2,
            kind >= 2,
            density,
            materials,
            gradient,
            frame,
            positions,
            normals,
            vertex_materials,
        )
    # 3. Triangles from the case table.
    total = 0
    cases = np.empty((n, n), dtype=np.int64)
    for cp in range(n):
        for cq in range(n):
            case = np.int64(0)
            for p in range(3):
                for q in range(3):
                    case |= np.int64(solid[2 * cp + p, 2 * cq + q]) << (3 * p + q)
            cases[cp, cq] = case
            total += TRANSITION_TRIANGLE_COUNT[case]
    indices = np.empty((total, 3), dtype=np.uint32)
    slots = np.empty(_SLOTS, dtype=np.int32)
    triangle = 0
    for cp in range(n):
        for cq in range(n):
            case = cases[cp, cq]
            if TRANSITION_TRIANGLE_COUNT[case] == 0:
                continue
            for p in range(2):
                for q in range(3):
                    slots[3 * p + q] = front_p[2 * cp + p, 2 * cq + q]
            for p in range(3):
                for q in range(2):
                    slots[6 + 2 * p + q] = front_q[2 * cp + p, 2 * cq + q]
            slots[12], slots[13] = back_p[cp, cq], back_p[cp, cq + 1]
            slots[14], slots[15] = back_q[cp, cq], back_q[cp + 1, cq]
            for k in range(TRANSITION_TRIANGLE_COUNT[case]):
                for corner in range(3):
                    slot = TRANSITION_TRIANGLES[case, k, 2 - corner if flip else corner]
                    indices[triangle, corner] = slots[slot]
                if not _has_coincident_corners(positions, indices[triangle]):
                    triangle += 1
    return positions, normals, indices[:triangle], vertex_materials


@numba.njit(cache=True, nogil=True, inline="always")
def _has_coincident_corners(positions: np.ndarray, corners: np.ndarray) -> bool:
    """Whether two corners of a triangle sit at the same point (a zero-area sliver)."""
    for k in range(3):
        a, b = corners[k], corners[(k + 1) % 3]
        if (
            positions[a, 0] == positions[b, 0]
            and positions[a, 1] == positions[b, 1]
            and positions[a, 2] == positions[b, 2]
        ):
            return True
    return False


def _flips_winding(face: int) -> bool:
    """Whether the face's (p, q, d-inward) frame is left-handed in (x, y, z)."""
    axis, side, p_axis, q_axis = _FACE_AXES[face]
    frame = np.zeros((3, 3))
    frame[0, p_axis] = 1.0
    frame[1, q_axis] = 1.0
    frame[2, axis] = 1.0 if side == 0 else -1.0
    return bool(np.linalg.det(frame) < 0)


_FLIPS = tuple(_flips_winding(face) for face in range(len(FACES)))


@numba.njit(cache=True, nogil=True)
def _disagreeing_face(faces: np.ndarray, density: np.ndarray, n: int, face_axes: np.ndarray) -> int:
    """The first face whose even-index samples differ from the chunk's own there, or -1."""
    for face in range(len(face_axes)):
        axis, side, p_axis, q_axis = face_axes[face]
        axes = (axis, p_axis, q_axis)
        index = 1 + (0 if side == 0 else n)
        for a in range(n + 1):
            for b in range(n + 1):
                if faces[face, 2 * a, 2 * b] != _at(density, axes, index, a + 1, b + 1):
                    return face
    return -1


def _as_spacing(spacing: object) -> int:
    """``spacing`` as an int power of two >= 2, or raise."""
    if isinstance(spacing, bool) or not isinstance(spacing, int | np.integer):
        raise InvalidArgumentType(
            f"spacing must be an integer, got {type(spacing).__name__}", parameter="spacing"
        )
    value = int(spacing)
    if value < 2 or value & (value - 1):
        raise InvalidArgumentValue(
            f"spacing must be a power of two >= 2 (LOD k >= 1), got {value}",
            parameter="spacing",
        )
    return value


def _as_material_id(material: object) -> int:
    """``material`` as an int in 0..255, or raise."""
    if isinstance(material, bool) or not isinstance(material, int | np.integer):
        raise InvalidArgumentType(
            f"fallback_material must be an integer, got {type(material).__name__}",
            parameter="fallback_material",
        )
    if not 0 <= int(material) <= np.iinfo(np.uint8).max:
        raise InvalidArgumentValue(
            f"fallback_material must be in [0, 255], got {int(material)}",
            parameter="fallback_material",
        )
    return int(material)


def _as_materials(materials: object, n: int) -> npt.NDArray[np.uint8]:
    """``materials_halo`` as a C-contiguous (N+2)^3 uint8 array, or raise."""
    array = np.asarray(materials)
    if array.dtype != np.uint8:
        raise InvalidArgumentType(
            f"materials_halo must be uint8, got dtype {array.dtype}", parameter="materials_halo"
        )
    if array.shape != (n + 2,) * 3:
        raise InvalidArgumentValue(
            f"materials_halo must have shape {(n + 2,) * 3}, got {array.shape}",
            parameter="materials_halo",
        )
    return np.ascontiguousarray(array)


def _as_face_density(
    face_density: npt.ArrayLike,
    density: npt.NDArray[np.float32],
    n: int,
    faces: tuple[str, ...],
) -> npt.NDArray[np.float32]:
    """``face_density`` as read-only (len(faces), 2N+1, 2N+1) float32 agreeing with the
    chunk's samples on those faces, or raise."""
    array = np.asarray(face_density)
    if array.dtype.kind not in "iuf":
        raise InvalidArgumentType(
            f"face_density must be an array of real numbers, got dtype {array.dtype}",
            parameter="face_density",
        )
    shape = (len(faces), 2 * n + 1, 2 * n + 1)
    if array.shape != shape:
        raise InvalidArgumentValue(
            f"face_density must have shape {shape}, got {array.shape}", parameter="face_density"
        )
    planes = np.ascontiguousarray(array, dtype=np.float32)
    if not np.isfinite(planes).all():
        raise InvalidArgumentValue(
            "face_density must be finite, got NaN or infinity", parameter="face_density"
        )
    # A read-only view, as ``Chunk.face_density`` is: one compiled signature for both.
    view = planes.view()
    view.flags.writeable = False
    axes = _FACE_AXES_ARRAY[[FACES.index(face) for face in faces]]
    mismatch = _disagreeing_face(view, density, n, axes)
    if mismatch >= 0:
        raise InvalidArgumentValue(
            f"face_density[{mismatch}] ({faces[mismatch]}) at even indices must equal the "
            "chunk's own samples on that face",
            parameter="face_density",
        )
    return view


@_warmup.register
def _compile() -> None:
    """Compile the kernels (or load them from numba's cache) on a small sphere."""
    n, step = 2, 2
    axis = (np.arange(-1, n + 2, dtype=np.float32) - n / 2) * step
    ball = 2.5 - np.sqrt(axis[:, None, None] ** 2 + axis[None, :, None] ** 2 + axis**2)
    fine = (np.arange(2 * n + 1, dtype=np.float32) - n) * (step / 2)
    faces = np.empty((len(FACES), 2 * n + 1, 2 * n + 1), dtype=np.float32)
    for face in range(len(FACES)):
        plane = np.float32(n * step / 2)
        faces[face] = 2.5 - np.sqrt(fine[:, None] ** 2 + fine**2 + plane**2)
    lod_mesh(ball, np.ones((n + 2,) * 3, dtype=np.uint8), faces, step)
