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
and the coarse crossing on such a line coincide (density linear along the edge) the triangle
bridging them is a sliver of near-zero area; that is inherent to closing the seam there.

Normals of transition vertices are the negated coarse density gradient (central differences
over the density halo, as the body), bilinearly interpolated on the face plane at the vertex.
Each vertex's material is that of the coarse voxel holding its edge's solid sample (the voxel
whose minimum corner is the coarse sample at or below it on the face).

Not supported (untested): a chunk with finer neighbours on two faces that share an edge; the
client layout (nested square rings in x and z) never needs it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TypeVar

import numpy as np
import numpy.typing as npt

from worldgen.errors import InvalidArgumentType, InvalidArgumentValue
from worldgen.mesh.marching_cubes import GRID_CLEARANCE, _as_density, marching_cubes_with_halo
from worldgen.mesh.transition_tables import TRANSITION_TRIANGLE_COUNT, TRANSITION_TRIANGLES
from worldgen.mesh.types import Mesh

FACES = ("-x", "+x", "-y", "+y", "-z", "+z")
"""The six faces of a chunk, in the order of every per-face array."""
TRANSITION_WIDTH = 0.5
"""Depth of the transition cells as a fraction of the chunk's spacing ``s``."""

_AXIS_DIMENSION = (2, 0, 1)  # array dimension of axis x, y, z: arrays are [y, z, x]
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
_T = TypeVar("_T", bound=np.generic)
_SLOTS = 16  # vertex slots of a transition cell
_CORNER_STRIDE = 2  # fine samples per coarse sample spacing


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
        applied with weight 1 when that face's neighbour is one level finer.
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
) -> LodMesh:
    """Mesh a LOD chunk: body, body shifts and the six transition parts.

    Parameters
    ----------
    density_halo : (N+3, N+3, N+3) real array, [y, z, x]
        The chunk's samples at spacing ``spacing`` with a one-sample halo (as a LOD-0 chunk's
        ``density_halo``); ``density > 0`` is solid.
    materials_halo : (N+2, N+2, N+2) uint8, [y, z, x]
        Material of each voxel, halo included (as a LOD-0 chunk's).
    face_density : (6, 2N+1, 2N+1) real array
        Density on each face plane at spacing ``spacing / 2``, :data:`FACES` order, in-plane
        dimensions those of the chunk arrays without the normal axis (x faces [y, z], y faces
        [z, x], z faces [y, x]); entries at even indices must equal the chunk's own samples.
    spacing : int
        Sample spacing ``s = 2**k`` in blocks, k >= 1.

    Returns
    -------
    LodMesh
        Positions in blocks relative to the chunk origin.

    Raises
    ------
    InvalidArgumentType, InvalidArgumentValue
        For arrays of the wrong kind or shape, non-finite samples, a spacing that is not a
        power of two >= 2, or face samples that disagree with the chunk's own.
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
    faces = _as_face_density(face_density, density, n)
    body = marching_cubes_with_halo(density, materials=materials)
    positions = body.positions * np.float32(step)
    body = Mesh(positions, body.normals, body.indices, body.materials)
    shifts = np.stack([_face_shift(positions, face, n, step) for face in range(len(FACES))])
    transitions = tuple(
        _transition(density, materials, faces[face], face, n, step) for face in range(len(FACES))
    )
    return LodMesh(body=body, body_shifts=shifts, transitions=transitions)


def _face_shift(
    positions: npt.NDArray[np.float32], face: int, n: int, step: int
) -> npt.NDArray[np.float32]:
    """(V, 3) float32 displacement of ``positions`` for face ``face`` (see the module doc)."""
    axis, side, _, _ = _FACE_AXES[face]
    extent = np.float32(n * step)
    s = np.float32(step)
    width = np.float32(TRANSITION_WIDTH)
    coord = positions[:, axis]
    on_other = np.zeros(len(positions), dtype=bool)
    for other in range(3):
        if other != axis:
            on_other |= (positions[:, other] == 0) | (positions[:, other] == extent)
    if side == 0:
        inside = coord < s
        moved = width * (s - coord)
    else:
        inside = coord > extent - s
        moved = -width * (coord - (extent - s))
    shift = np.zeros(positions.shape, dtype=np.float32)
    shift[:, axis] = np.where(inside & ~on_other, moved, np.float32(0))
    return shift


def _plane(array: npt.NDArray[_T], face: int, index: int) -> npt.NDArray[_T]:
    """The 2-D slice [p, q] of a [y, z, x] array at ``index`` along the face's normal axis."""
    axis = _FACE_AXES[face][0]
    plane: npt.NDArray[_T] = np.moveaxis(array, _AXIS_DIMENSION[axis], 0)[index]
    return plane


def _edge_fractions(
    lower: npt.NDArray[np.float64], upper: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """Where 0 lies between two samples, clamped as marching cubes' ``_edge_fraction``."""
    t = (0.0 - lower) / (upper - lower)
    return np.minimum(np.maximum(t, GRID_CLEARANCE), 1.0 - GRID_CLEARANCE)


@dataclass(frozen=True)
class _Crossings:
    """The crossed edges of one direction of a 2-D sample grid.

    ``ids`` is the vertex id of every edge (-1 where not crossed); ``p``, ``q`` are the
    float64 in-plane coordinates (grid units of that grid) of each crossing, ``solid_p``,
    ``solid_q`` the grid indices of its solid sample, ``lower_solid`` whether that is the
    edge's lower sample.
    """

    ids: npt.NDArray[np.int64]
    p: npt.NDArray[np.float64]
    q: npt.NDArray[np.float64]
    solid_p: npt.NDArray[np.int64]
    solid_q: npt.NDArray[np.int64]
    lower_solid: npt.NDArray[np.bool_]


def _crossings(grid: npt.NDArray[np.float32], along: int, first: int) -> _Crossings:
    """Crossed edges of ``grid`` along dimension ``along`` (0 = p, 1 = q), ids from ``first``."""
    solid = grid > 0
    crossed = solid[:-1, :] != solid[1:, :] if along == 0 else solid[:, :-1] != solid[:, 1:]
    a, b = np.nonzero(crossed)
    a2, b2 = (a + 1, b) if along == 0 else (a, b + 1)
    lower = grid[a, b].astype(np.float64)
    upper = grid[a2, b2].astype(np.float64)
    t = _edge_fractions(lower, upper)
    ids = np.full(crossed.shape, -1, dtype=np.int64)
    ids[a, b] = np.arange(first, first + len(a))
    lower_solid = lower > 0
    start_p, start_q = a.astype(np.float64), b.astype(np.float64)
    if along == 0:
        start_p = start_p + t
    else:
        start_q = start_q + t
    return _Crossings(
        ids=ids,
        p=start_p,
        q=start_q,
        solid_p=np.where(lower_solid, a, a2),
        solid_q=np.where(lower_solid, b, b2),
        lower_solid=lower_solid,
    )


def _transition(
    density: npt.NDArray[np.float32],
    materials: npt.NDArray[np.uint8],
    fine: npt.NDArray[np.float32],
    face: int,
    n: int,
    step: int,
) -> Mesh:
    """The transition part of one face: a layer of N x N transition cells."""
    axis, side, p_axis, q_axis = _FACE_AXES[face]
    half = step / 2
    coarse = fine[::_CORNER_STRIDE, ::_CORNER_STRIDE]
    # 1. Vertices: fine edges of the front, then coarse edges of the back, p before q.
    front_p = _crossings(fine, 0, 0)
    front_q = _crossings(fine, 1, len(front_p.p))
    back_p = _crossings(coarse, 0, len(front_p.p) + len(front_q.p))
    back_q = _crossings(coarse, 1, len(front_p.p) + len(front_q.p) + len(back_p.p))
    groups = (front_p, front_q, back_p, back_q)
    vertex_count = sum(len(group.p) for group in groups)
    if vertex_count == 0:
        return Mesh(*_empty_arrays())
    plane = np.float32(0 if side == 0 else n * step)
    positions = np.empty((vertex_count, 3), dtype=np.float32)
    positions[:, axis] = plane
    # Front: (start + t) rounded to float32 in fine units, then scaled, as the finer chunk
    # does; back: the same in coarse units, as the body does.
    fine_p = np.concatenate([front_p.p, front_q.p])
    fine_q = np.concatenate([front_p.q, front_q.q])
    coarse_p = np.concatenate([back_p.p, back_q.p])
    coarse_q = np.concatenate([back_p.q, back_q.q])
    front = len(fine_p)
    positions[:front, p_axis] = fine_p.astype(np.float32) * np.float32(half)
    positions[:front, q_axis] = fine_q.astype(np.float32) * np.float32(half)
    positions[front:, p_axis] = coarse_p.astype(np.float32) * np.float32(step)
    positions[front:, q_axis] = coarse_q.astype(np.float32) * np.float32(step)
    positions[front:] += _face_shift(positions[front:], face, n, step)
    # 2. Normals: the coarse gradient on the face plane, interpolated at each vertex.
    at_p = np.concatenate([fine_p / _CORNER_STRIDE, coarse_p])
    at_q = np.concatenate([fine_q / _CORNER_STRIDE, coarse_q])
    normals = _normals(density, face, n, at_p, at_q, groups)
    # 3. Materials: the coarse voxel holding each edge's solid sample.
    layer = _plane(materials, face, 1 + (0 if side == 0 else n))[1 : n + 2, 1 : n + 2]
    solid_p = np.concatenate(
        [front_p.solid_p // 2, front_q.solid_p // 2, back_p.solid_p, back_q.solid_p]
    )
    solid_q = np.concatenate(
        [front_p.solid_q // 2, front_q.solid_q // 2, back_p.solid_q, back_q.solid_q]
    )
    vertex_materials = np.ascontiguousarray(layer[solid_p, solid_q], dtype=np.uint8)
    # 4. Triangles from the case table.
    indices = _cell_triangles(fine, groups, n)
    if _flips_winding(face):
        indices = np.ascontiguousarray(indices[:, ::-1])
    return Mesh(positions, normals, indices, vertex_materials)


def _cell_triangles(
    fine: npt.NDArray[np.float32], groups: tuple[_Crossings, ...], n: int
) -> npt.NDArray[np.uint32]:
    """(F, 3) uint32 triangles of the N x N transition cells of one face."""
    solid = (fine > 0).astype(np.int64)
    cases = np.zeros((n, n), dtype=np.int64)
    for p in range(3):
        for q in range(3):
            cases |= solid[p::2, q::2][:n, :n] << (3 * p + q)
    front_p, front_q, back_p, back_q = (group.ids for group in groups)
    slots = np.empty((_SLOTS, n, n), dtype=np.int64)
    for p in range(2):
        for q in range(3):
            slots[3 * p + q] = front_p[p::2, q::2][:n, :n]
    for p in range(3):
        for q in range(2):
            slots[6 + 2 * p + q] = front_q[p::2, q::2][:n, :n]
    slots[12], slots[13] = back_p[:, :n], back_p[:, 1:]
    slots[14], slots[15] = back_q[:n, :], back_q[1:, :]
    flat_cases = cases.ravel()
    counts = TRANSITION_TRIANGLE_COUNT[flat_cases]
    cells = np.nonzero(counts)[0]
    counts = counts[cells].astype(np.int64)
    table = TRANSITION_TRIANGLES[flat_cases[cells]].astype(np.int64)
    used = np.arange(table.shape[1])[None, :] < counts[:, None]
    cell_ids = slots.reshape(_SLOTS, -1)[:, cells].T
    owner = np.repeat(np.arange(len(cells)), counts)
    return np.ascontiguousarray(cell_ids[owner[:, None], table[used]], dtype=np.uint32)


def _flips_winding(face: int) -> bool:
    """Whether the face's (p, q, d-inward) frame is left-handed in (x, y, z)."""
    axis, side, p_axis, q_axis = _FACE_AXES[face]
    frame = np.zeros((3, 3))
    frame[0, p_axis] = 1.0
    frame[1, q_axis] = 1.0
    frame[2, axis] = 1.0 if side == 0 else -1.0
    return bool(np.linalg.det(frame) < 0)


def _normals(
    density: npt.NDArray[np.float32],
    face: int,
    n: int,
    at_p: npt.NDArray[np.float64],
    at_q: npt.NDArray[np.float64],
    groups: tuple[_Crossings, ...],
) -> npt.NDArray[np.float32]:
    """Unit normals from the coarse gradient on the face, bilinear at (p, q) coarse units."""
    axis, side, p_axis, q_axis = _FACE_AXES[face]
    index = 1 + (0 if side == 0 else n)
    inner = slice(1, n + 2)
    gradient = np.empty((n + 1, n + 1, 3), dtype=np.float64)
    here = _plane(density, face, index).astype(np.float64)
    gradient[..., axis] = 0.5 * (
        _plane(density, face, index + 1)[inner, inner].astype(np.float64)
        - _plane(density, face, index - 1)[inner, inner].astype(np.float64)
    )
    gradient[..., p_axis] = 0.5 * (here[2:, inner] - here[:-2, inner])
    gradient[..., q_axis] = 0.5 * (here[inner, 2:] - here[inner, :-2])
    p0 = np.minimum(np.floor(at_p).astype(np.int64), n - 1)
    q0 = np.minimum(np.floor(at_q).astype(np.int64), n - 1)
    fp = (at_p - p0)[:, None]
    fq = (at_q - q0)[:, None]
    blended = (
        (1 - fp) * (1 - fq) * gradient[p0, q0]
        + fp * (1 - fq) * gradient[p0 + 1, q0]
        + (1 - fp) * fq * gradient[p0, q0 + 1]
        + fp * fq * gradient[p0 + 1, q0 + 1]
    )
    length = np.linalg.norm(blended, axis=1)
    normals = np.zeros((len(at_p), 3), dtype=np.float64)
    good = length > 0
    normals[good] = -blended[good] / length[good, None]
    # No gradient: along the edge, from its solid sample to its air sample.
    along = np.concatenate(
        [np.full(len(group.p), a) for a, group in zip((p_axis, q_axis) * 2, groups, strict=True)]
    )
    lower_solid = np.concatenate([group.lower_solid for group in groups])
    flat = np.nonzero(~good)[0]
    normals[flat, along[flat]] = np.where(lower_solid[flat], 1.0, -1.0)
    return normals.astype(np.float32)


def _empty_arrays() -> tuple[
    npt.NDArray[np.float32], npt.NDArray[np.float32], npt.NDArray[np.uint32], npt.NDArray[np.uint8]
]:
    return (
        np.zeros((0, 3), dtype=np.float32),
        np.zeros((0, 3), dtype=np.float32),
        np.zeros((0, 3), dtype=np.uint32),
        np.zeros(0, dtype=np.uint8),
    )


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
    face_density: npt.ArrayLike, density: npt.NDArray[np.float32], n: int
) -> npt.NDArray[np.float32]:
    """``face_density`` as (6, 2N+1, 2N+1) float32 agreeing with the chunk's samples, or raise."""
    array = np.asarray(face_density)
    if array.dtype.kind not in "iuf":
        raise InvalidArgumentType(
            f"face_density must be an array of real numbers, got dtype {array.dtype}",
            parameter="face_density",
        )
    shape = (len(FACES), 2 * n + 1, 2 * n + 1)
    if array.shape != shape:
        raise InvalidArgumentValue(
            f"face_density must have shape {shape}, got {array.shape}", parameter="face_density"
        )
    faces = np.ascontiguousarray(array, dtype=np.float32)
    if not np.isfinite(faces).all():
        raise InvalidArgumentValue(
            "face_density must be finite, got NaN or infinity", parameter="face_density"
        )
    for face in range(len(FACES)):
        side = _FACE_AXES[face][1]
        own = _plane(density, face, 1 + (0 if side == 0 else n))[1 : n + 2, 1 : n + 2]
        if not np.array_equal(faces[face, ::2, ::2], own):
            raise InvalidArgumentValue(
                f"face_density[{face}] ({FACES[face]}) at even indices must equal the chunk's "
                "own samples on that face",
                parameter="face_density",
            )
    return faces
