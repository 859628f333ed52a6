"""Shared helpers of the transvoxel tests: exact LOD inputs from a field, and seam checks.

A LOD-k sample equals the LOD-0 density at the same world point, so a LOD-k chunk's inputs are
the field sampled at spacing ``2**k`` (and at half that on its faces). Meshes are joined in
float64 world coordinates and welded within :func:`weld_tolerance`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from worldgen.mesh import marching_cubes_with_halo
from worldgen.mesh.faces import FACES
from worldgen.mesh.transvoxel import LodMesh, lod_mesh

Field = Callable[
    [npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]],
    npt.NDArray[np.float64],
]
"""A density function of world (x, y, z), vectorised; float32 of it is the sample."""

FACE_AXES = {face: (index // 2, index % 2) for index, face in enumerate(FACES)}
"""(normal axis x=0/y=1/z=2, 0 = min face / 1 = max face) of each face."""
IN_PLANE = {0: (1, 2), 1: (2, 0), 2: (1, 0)}
"""(p, q) axes of the face arrays for each normal axis (x faces [y, z], y [z, x], z [y, x])."""


def grid(field: Field, origin: Sequence[float], start: int, count: int, step: float) -> np.ndarray:
    """float32 [y, z, x] samples at origin + (start + i) * step, i in 0..count-1, per axis."""
    axis = [origin[a] + (start + np.arange(count)) * step for a in range(3)]
    y, z, x = np.meshgrid(axis[1], axis[2], axis[0], indexing="ij")
    return np.asarray(field(x, y, z), dtype=np.float32)


def materials_of(origin: Sequence[int], n: int, step: int) -> npt.NDArray[np.uint8]:
    """A deterministic (N+2)^3 [y, z, x] material pattern of the voxels at origin + (i-1)*step."""
    axis = [(origin[a] // step - 1 + np.arange(n + 2)) for a in range(3)]
    y, z, x = np.meshgrid(axis[1], axis[2], axis[0], indexing="ij")
    return ((x + 3 * y + 7 * z) % 5 + 1).astype(np.uint8)


def face_density(field: Field, origin: Sequence[int], n: int, step: int) -> np.ndarray:
    """(6, 2N+1, 2N+1) float32 density on the chunk's face planes at spacing step / 2."""
    out = np.empty((6, 2 * n + 1, 2 * n + 1), dtype=np.float32)
    offsets = np.arange(2 * n + 1) * (step / 2)
    for index, face in enumerate(FACES):
        axis, side = FACE_AXES[face]
        p_axis, q_axis = IN_PLANE[axis]
        coords: list[np.ndarray] = [np.zeros(1)] * 3
        coords[axis] = np.array([origin[axis] + side * n * step], dtype=np.float64)
        coords[p_axis] = origin[p_axis] + offsets
        coords[q_axis] = origin[q_axis] + offsets
        mesh = np.meshgrid(coords[p_axis], coords[q_axis], indexing="ij")
        xyz: list[np.ndarray] = [np.empty(0)] * 3
        xyz[p_axis], xyz[q_axis] = mesh
        xyz[axis] = np.full(mesh[0].shape, coords[axis][0])
        out[index] = np.asarray(field(xyz[0], xyz[1], xyz[2]), dtype=np.float32)
    return out


@dataclass(frozen=True)
class Part:
    """One mesh in world coordinates: (V, 3) float64 positions, (F, 3) int64 indices, and
    whether it is a transition part."""

    positions: np.ndarray
    indices: np.ndarray
    transition: bool = False


def chunk_meshes(field: Field, origin: Sequence[int], n: int, level: int) -> LodMesh | Part:
    """The LOD-``level`` chunk at ``origin``: a LodMesh for level >= 1, else the LOD-0 mesh."""
    step = 2**level
    density = grid(field, origin, -1, n + 3, step)
    if level == 0:
        mesh = marching_cubes_with_halo(density)
        return Part(mesh.positions.astype(np.float64) + origin, mesh.indices.astype(np.int64))
    return lod_mesh(
        density, materials_of(origin, n, step), face_density(field, origin, n, step), step
    )


def placed(chunk: LodMesh | Part, origin: Sequence[int], finer: Sequence[str] = ()) -> list[Part]:
    """The parts a client draws for ``chunk`` when its faces ``finer`` have finer neighbours."""
    if isinstance(chunk, Part):
        return [chunk]
    shift = np.zeros_like(chunk.body.positions)
    for face in finer:
        shift = shift + chunk.body_shifts[FACES.index(face)]
    parts = [
        Part(
            (chunk.body.positions + shift).astype(np.float64) + origin,
            chunk.body.indices.astype(np.int64),
        )
    ]
    for face in finer:
        mesh = chunk.transitions[FACES.index(face)]
        parts.append(
            Part(
                mesh.positions.astype(np.float64) + origin,
                mesh.indices.astype(np.int64),
                transition=True,
            )
        )
    return parts


def ring_level(x: float, z: float, low: Sequence[int], big: int, top: int = 2) -> int | None:
    """Level at (x, z) in a 4x4 block of level-``top`` columns of width ``big`` from ``low``
    whose middle 2x2 is one level finer, recursively down to ``top - 2``; None outside."""
    span = 4 * big
    if not (low[0] <= x < low[0] + span and low[2] <= z < low[2] + span):
        return None
    level = top
    u, w = (x - low[0]) / big, (z - low[2]) / big
    while level > top - 2 and 1 <= u < 3 and 1 <= w < 3:
        u, w = (u - 1) * 2, (w - 1) * 2
        level -= 1
    return level


def finer_faces(
    x: int, z: int, size: int, level: int, low: Sequence[int], big: int, top: int = 2
) -> list[str]:
    """The x/z faces of the column at (x, z) whose neighbour is one level finer."""
    middle = size / 2
    across = {
        "-x": (x - 0.5, z + middle),
        "+x": (x + size + 0.5, z + middle),
        "-z": (x + middle, z - 0.5),
        "+z": (x + middle, z + size + 0.5),
    }
    finer = []
    for face, point in across.items():
        other = ring_level(*point, low, big, top)
        if other is not None and other < level:
            assert other == level - 1
            finer.append(face)
    return finer


def ring_layout(
    low: Sequence[int], n: int, top: int = 2
) -> list[tuple[int, tuple[int, int, int], list[str]]]:
    """A client's layout of nested square rings in x and z (see :func:`ring_level`), each
    column one level-``top`` chunk high from ``low`` (block coordinates, multiples of the
    level-``top`` chunk extent): (level, origin in blocks, faces whose neighbour is one level
    finer) of every chunk, finest level first."""
    big = n * 2**top
    layout = []
    for level in range(top - 2, top + 1):
        size = n * 2**level
        for i in range(4 * big // size):
            for k in range(4 * big // size):
                x, z = low[0] + i * size, low[2] + k * size
                if ring_level(x + size / 2, z + size / 2, low, big, top) != level:
                    continue
                finer = finer_faces(x, z, size, level, low, big, top)
                for j in range(big // size):
                    layout.append((level, (x, low[1] + j * size, z), finer))
    return layout


def weld_tolerance(n: int, level: int) -> float:
    """Welding distance in blocks: float32 rounding of local coordinates up to N * 2**level."""
    return float(max(n * 2**level * 2.0**-20, 2.0**-16))


@dataclass(frozen=True)
class Report:
    """What the seam checks found in a union of meshes (lists of offending items)."""

    open_edges: list[tuple[np.ndarray, np.ndarray]]
    crowded_edges: int
    misoriented_edges: int
    zero_area: int
    collapsed: int
    collapsed_outside_transitions: int
    triangles: int


def check_union(
    parts: Sequence[Part], tolerance: float, allowed_open: Callable[[np.ndarray], np.ndarray]
) -> Report:
    """Weld ``parts`` and look for open, crowded or misoriented edges and zero-area triangles.

    ``allowed_open`` maps (E, 2, 3) endpoint pairs to a bool mask of edges that may be open (on
    the union's outer boundary). Triangles that the weld collapses (two corners closer than
    ``tolerance``: slivers bridging a fine and a coarse crossing that coincide on a chunk's
    edge line) are counted in ``collapsed`` and dropped before the edge checks.
    """
    positions = np.concatenate([part.positions for part in parts])
    offsets = np.cumsum([0] + [len(part.positions) for part in parts])
    indices = np.concatenate([part.indices + offsets[k] for k, part in enumerate(parts)])
    in_transition = np.concatenate([np.full(len(part.indices), part.transition) for part in parts])
    parent = np.arange(len(positions))
    pairs = cKDTree(positions).query_pairs(tolerance, output_type="ndarray")

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = int(parent[i])
        return i

    for a, b in pairs:
        ra, rb = root(int(a)), root(int(b))
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    canonical = np.array([root(i) for i in range(len(positions))], dtype=np.int64)
    welded = canonical[indices]
    collapsed = (
        (welded[:, 0] == welded[:, 1])
        | (welded[:, 1] == welded[:, 2])
        | (welded[:, 0] == welded[:, 2])
    )
    kept = welded[~collapsed]
    corners = positions[kept]
    area = 0.5 * np.linalg.norm(
        np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
    )
    directed = np.concatenate([kept[:, [0, 1]], kept[:, [1, 2]], kept[:, [2, 0]]])
    undirected = np.sort(directed, axis=1)
    unique, inverse, counts = np.unique(undirected, axis=0, return_inverse=True, return_counts=True)
    forward = directed[:, 0] < directed[:, 1]
    forward_count = np.bincount(inverse.ravel(), weights=forward, minlength=len(unique))
    shared = counts == 2
    misoriented = int(np.sum(shared & (forward_count != 1)))
    single = unique[counts == 1]
    ends = positions[single]
    open_mask = ~allowed_open(ends)
    return Report(
        open_edges=[(ends[k, 0], ends[k, 1]) for k in np.nonzero(open_mask)[0]],
        crowded_edges=int(np.sum(counts > 2)),
        misoriented_edges=misoriented,
        zero_area=int(np.sum(area <= 0.0)),
        collapsed=int(np.sum(collapsed)),
        collapsed_outside_transitions=int(np.sum(collapsed & ~in_transition)),
        triangles=len(kept),
    )


def box_boundary(
    low: Sequence[float], high: Sequence[float], tolerance: float
) -> Callable[[np.ndarray], np.ndarray]:
    """``allowed_open`` for edges lying in one face plane of the box [low, high]."""
    lo, hi = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)

    def allowed(ends: np.ndarray) -> np.ndarray:
        on_low = np.all(np.abs(ends - lo) <= tolerance, axis=1)  # (E, 3): both ends on a plane
        on_high = np.all(np.abs(ends - hi) <= tolerance, axis=1)
        return np.asarray(np.any(on_low | on_high, axis=1))

    return allowed
