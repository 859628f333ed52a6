"""A terrain chunk as GLB content: one primitive per palette material, then the water surface.

- **Terrain**: ``chunk.mesh()`` (marching cubes, each vertex with the material of its edge's
  solid sample). A triangle takes the material most of its three vertices have (all three
  different: its first vertex's); triangles are sorted by material id, stably, so each
  material's triangles form one part. The per-vertex ``_MATERIAL`` stays as the mesher gave
  it (clients that blend materials use it); ``COLOR_0`` is left out, because glTF multiplies
  it with ``baseColorFactor`` and the material already carries the colour.
- **Water**: :func:`worldgen.mesh.water_surface` over the chunk's points 0..N, water below
  air, in a transparent material (alpha blend, double-sided), last so engines that draw in
  order draw it over the ground.
- **One vertex set** (:data:`SHARED_VERTICES`): every part indexes the same accessors, water
  vertices after the terrain's. Terrain triangles are put in meshoptimizer's strip-friendly
  cache order per part and its vertices in order of first use, which the codecs and GPUs both
  like; the water grid is already in such an order (see :mod:`worldgen.mesh.water`).

Level-of-detail chunks (:func:`lod_groups`): the same parts from the body of
:func:`lod_surface` (positions in blocks, the water scaled to blocks too), then one group per
face's transition part; the body carries six morph targets (see :mod:`worldgen.formats.gltf`).
A client that asks for some faces only gets their targets and transition parts only.

Materials are the palette's: ``baseColorFactor`` is the palette's sRGB colour converted to
linear (glTF factors are linear), opaque for ground.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt

from worldgen.formats import meshopt_codec
from worldgen.formats.gltf import Group, LodPart, Material, Part
from worldgen.mesh import SURFACE_HEIGHT, LodMesh, Mesh, lod_mesh, water_surface
from worldgen.terrain import Chunk, materials
from worldgen.terrain.lod import FACES, check_faces

SHARED_VERTICES = True
"""One vertex set for all parts rather than one per part: bench/mesh.py measures both; shared
is smaller under meshopt (one set of accessors in the JSON, no vertex repeated on material
borders) and as small in the plain layouts."""
GROUND_ROUGHNESS = 0.9
"""Rock, soil and snow are matte; 1.0 would remove even the broad highlight of wet ground."""
WATER_ROUGHNESS = 0.1
"""A calm water surface: sharp reflections."""
WATER_ALPHA = 0.7
"""Water's opacity: the sea floor shows through the shallows, as on the map."""
_SRGB_KNEE, _SRGB_SLOPE, _SRGB_OFFSET, _SRGB_GAMMA = 0.04045, 12.92, 0.055, 2.4  # IEC 61966-2-1
_BYTE = 255.0  # palette colours are bytes
_DIGITS = 4  # decimals of a colour factor in the JSON: finer than an 8-bit colour step


def linear_color(
    srgb: tuple[int, int, int], alpha: float = 1.0
) -> tuple[float, float, float, float]:
    """An sRGB byte colour as linear RGBA factors (rounded to :data:`_DIGITS` decimals)."""
    channels = np.array(srgb, dtype=np.float64) / _BYTE
    linear = np.where(
        channels <= _SRGB_KNEE,
        channels / _SRGB_SLOPE,
        ((channels + _SRGB_OFFSET) / (1 + _SRGB_OFFSET)) ** _SRGB_GAMMA,
    )
    red, green, blue = (round(float(c), _DIGITS) for c in linear)
    return red, green, blue, alpha


def _material(material_id: int) -> Material:
    entry = materials.PALETTE[material_id]
    if material_id == materials.WATER:
        return Material(
            entry.name, linear_color(entry.color, WATER_ALPHA), WATER_ROUGHNESS, transparent=True
        )
    return Material(entry.name, linear_color(entry.color), GROUND_ROUGHNESS)


MATERIALS = {m.id: _material(m.id) for m in materials.PALETTE if m.id != materials.AIR}
"""The glTF material of each palette id (but air)."""


def triangle_materials(mesh: Mesh) -> npt.NDArray[np.uint8]:
    """(F,) uint8: each triangle's material, the one most of its vertices have, else its first
    vertex's."""
    assert mesh.materials is not None
    corner = mesh.materials[mesh.indices]
    first, second, third = corner[:, 0], corner[:, 1], corner[:, 2]
    return np.where((second == third) & (first != second), second, first)


def water_mesh(chunk: Chunk) -> Mesh:
    """The chunk's open water surface (points 0..N of ``materials_halo``)."""
    points = chunk.materials_halo[1:, 1:, 1:]
    return water_surface(points == materials.WATER, points == materials.AIR, materials.WATER)


def chunk_groups(chunk: Chunk, terrain: Mesh, *, shared: bool = SHARED_VERTICES) -> list[Group]:
    """The chunk's GLB content: terrain parts by material id, then water (see the module).

    ``terrain`` is ``chunk.mesh()``, passed in so a caller that has it meshes only once.
    """
    water = water_mesh(chunk)
    sorted_terrain, runs = _sorted_by_material(terrain)
    water_parts = [Part(MATERIALS[materials.WATER], water.triangle_count)]
    if shared:
        ground, _ = _reordered(sorted_terrain, [count for _, count in runs])
        parts = [Part(MATERIALS[i], count) for i, count in runs] + water_parts
        return [Group(_concatenate([ground, water]), tuple(parts))]
    groups = []
    start = 0
    for material_id, count in runs:
        part, _ = _reordered(_submesh(sorted_terrain, start, count), [count])
        groups.append(Group(part, (Part(MATERIALS[material_id], count),)))
        start += count
    return [*groups, Group(water, tuple(water_parts))]


_FACE_AXES = {"x": 0, "y": 1, "z": 2}
"""Position column (x, y, z) of each face's normal axis."""
BODY_NODE = "body"
"""Name of the node (and mesh) of a LOD chunk's own surface and its water."""


def transition_node(face: str) -> str:
    """Name of the node (and mesh) of the transition part on ``face`` ("-x" gives
    ``transition-x``)."""
    return f"transition{face}"


def lod_surface(chunk: Chunk, faces: tuple[str, ...] = FACES) -> LodMesh:
    """The surface of a LOD chunk (``chunk.lod >= 1``): :func:`worldgen.mesh.lod_mesh` over its
    samples and the face densities of ``faces`` (names of ``FACES`` in that order; the other
    faces' transition parts are empty and their planes never computed; a transition vertex of
    a chunk with no solid sample, on a feature thinner than its spacing, is stone); a
    proved-uniform chunk gives empty meshes without meshing (its face planes at the finer
    spacing lie inside the region proved uniform, so no transition part could have a
    triangle either)."""
    planes = None if chunk.uniform is not None else chunk.face_planes(faces)
    if planes is not None:
        return lod_mesh(
            chunk.density_halo,
            chunk.materials_halo,
            planes,
            chunk.spacing,
            fallback_material=materials.STONE,
            faces=faces,
        )
    empty = dataclasses.replace(Mesh.empty(), materials=np.zeros(0, np.uint8))
    return LodMesh(empty, np.zeros((len(FACES), 0, 3), np.float32), (empty,) * len(FACES))


def lod_groups(
    chunk: Chunk, surface: LodMesh, faces: tuple[str, ...] = FACES, *, sea_level: int
) -> list[LodPart]:
    """A LOD chunk's GLB content: the body (terrain parts by material id, then water, one
    vertex set) with a morph target per face of ``faces`` (water's zero; none without faces)
    as ``body``, then each of those faces' non-empty transition part (by material id, no
    targets) as ``transition<face>``, with its face plane as the ``fine_plane`` (quantized, it
    meets the finer chunks exactly). ``surface`` is :func:`lod_surface` of those faces (or of
    more).

    Positions are in blocks. The water surface (:func:`lod_water`) lies where LOD 0's does,
    at the top water block ``sea_level - 1``, at every level.
    """
    water = lod_water(chunk, sea_level)
    listed = [FACES.index(face) for face in check_faces(faces)]
    ground, ground_parts, ground_morph = _morphed_group(surface.body, surface.body_shifts[listed])
    morph = np.concatenate(
        [ground_morph, np.zeros((len(listed), water.vertex_count, 3), np.float32)], axis=1
    )
    body = Group(
        _concatenate([ground, water]),
        (*ground_parts, Part(MATERIALS[materials.WATER], water.triangle_count)),
        morph if listed else None,
    )
    content = [LodPart(BODY_NODE, [body])]
    for (face, plane), index in zip(lod_targets(chunk, faces), listed, strict=True):
        mesh = surface.transitions[index]
        if mesh.triangle_count:
            no_targets = np.zeros((0, mesh.vertex_count, 3), np.float32)
            part, parts, _ = _morphed_group(mesh, no_targets)
            content.append(LodPart(transition_node(face), [Group(part, parts)], plane))
    return content


def lod_water(chunk: Chunk, sea_level: int) -> Mesh:
    """The open water of a LOD chunk, positions in blocks, its plane at LOD 0's.

    :func:`water_mesh` puts the plane through the top water samples, ``spacing`` blocks apart:
    ``sea_level - spacing`` at level k, a step down at every ring of levels (and the far sea
    up to 63 blocks low). Every open water sample lies below the sea and the sample above it
    at or above it (water is what is not solid below ``sea_level``), so LOD 0's plane
    ``sea_level - 1 + SURFACE_HEIGHT`` lies within the sample's own spacing above it; a vertex
    is moved there, and one for which it would not (no such water today) keeps its plane.
    """
    water = water_mesh(chunk)
    spacing = np.float32(chunk.spacing)
    positions = water.positions * spacing
    target = np.float32(sea_level - 1 + SURFACE_HEIGHT - chunk.origin[1])
    own = positions[:, 1]
    positions[:, 1] = np.where((own <= target) & (target < own + spacing), target, own)
    return dataclasses.replace(water, positions=positions)


def lod_targets(
    chunk: Chunk, faces: tuple[str, ...] = FACES
) -> list[tuple[str, tuple[int, float]]]:
    """The morph targets of a LOD chunk's GLB: each face of ``faces`` (names of :data:`FACES`
    in that order) with its plane (position column 0, 1, 2 for x, y, z; coordinate 0 or
    N * spacing blocks)."""
    side = float(chunk.size * chunk.spacing)
    return [
        (face, (_FACE_AXES[face[1]], 0.0 if face[0] == "-" else side))
        for face in check_faces(faces)
    ]


def lod_part_triangles(content: list[LodPart]) -> dict[str, dict[str, int]]:
    """Triangles per material name of each named part of :func:`lod_groups`."""
    return {part.name: part_triangles(list(part.groups)) for part in content}


def _morphed_group(
    mesh: Mesh, morph: npt.NDArray[np.float32]
) -> tuple[Mesh, tuple[Part, ...], npt.NDArray[np.float32]]:
    """``mesh`` without vertices no triangle uses (the mesher may leave some, of a triangle it
    dropped), sorted by material and reordered (:func:`_reordered`), its parts, and its
    (T, V', 3) morph in the new vertex order."""
    # A mask, not np.unique: the same ascending vertices, without sorting the indices.
    in_use = np.zeros(mesh.vertex_count, dtype=np.bool_)
    in_use[mesh.indices] = True
    if not in_use.all():
        assert mesh.materials is not None
        used = np.flatnonzero(in_use)
        renumbered = (np.cumsum(in_use, dtype=np.int64) - 1).astype(np.uint32)
        mesh = Mesh(
            positions=mesh.positions[used],
            normals=mesh.normals[used],
            indices=renumbered[mesh.indices],
            materials=mesh.materials[used],
        )
        morph = morph[:, used]
    sorted_mesh, runs = _sorted_by_material(dataclasses.replace(mesh, colors=None))
    reordered, order = _reordered(sorted_mesh, [count for _, count in runs])
    parts = tuple(Part(MATERIALS[i], count) for i, count in runs)
    return reordered, parts, np.ascontiguousarray(morph[:, order], dtype=np.float32)


def _sorted_by_material(mesh: Mesh) -> tuple[Mesh, list[tuple[int, int]]]:
    """``mesh`` without colours, triangles sorted (stably) by :func:`triangle_materials`,
    and the (material id, triangles) of each run."""
    ids = triangle_materials(mesh)
    order = np.argsort(ids, kind="stable")
    return dataclasses.replace(mesh, indices=mesh.indices[order], colors=None), _runs(ids[order])


def part_triangles(groups: list[Group]) -> dict[str, int]:
    """Triangles per material name, in the order of the primitives."""
    counts: dict[str, int] = {}
    for group in groups:
        for part in (p for p in group.parts if p.triangles):
            assert part.material is not None
            counts[part.material.name] = counts.get(part.material.name, 0) + part.triangles
    return counts


def _runs(ids: npt.NDArray[np.uint8]) -> list[tuple[int, int]]:
    """(value, length) of each run of equal consecutive values in ``ids``."""
    if not len(ids):
        return []
    starts = np.concatenate([[0], np.nonzero(ids[1:] != ids[:-1])[0] + 1])
    lengths = np.diff(np.concatenate([starts, [len(ids)]]))
    return [(int(ids[s]), int(n)) for s, n in zip(starts, lengths, strict=True)]


def _reordered(mesh: Mesh, part_sizes: list[int]) -> tuple[Mesh, npt.NDArray[np.int64]]:
    """``mesh`` in meshoptimizer's order, each part's triangles kept together, and the (V,)
    old index of each new vertex."""
    if mesh.is_empty:
        return mesh, np.arange(mesh.vertex_count, dtype=np.int64)
    indices, order = meshopt_codec.reorder(mesh.indices, mesh.vertex_count, part_sizes)
    assert mesh.materials is not None
    reordered = Mesh(
        positions=mesh.positions[order],
        normals=mesh.normals[order],
        indices=indices,
        materials=mesh.materials[order],
    )
    return reordered, order


def _concatenate(meshes: list[Mesh]) -> Mesh:
    """One mesh of ``meshes`` (with materials, without colours), indices shifted."""
    offsets = np.cumsum([0] + [m.vertex_count for m in meshes])[:-1]
    materials_ = [m.materials for m in meshes]
    assert all(m is not None for m in materials_)
    return Mesh(
        positions=np.concatenate([m.positions for m in meshes]),
        normals=np.concatenate([m.normals for m in meshes]),
        indices=np.concatenate(
            [m.indices + np.uint32(o) for m, o in zip(meshes, offsets, strict=True)]
        ).astype(np.uint32),
        materials=np.concatenate([m for m in materials_ if m is not None]),
    )


def _submesh(mesh: Mesh, start: int, count: int) -> Mesh:
    """Triangles ``start:start + count`` of ``mesh`` with only the vertices they use."""
    triangles = mesh.indices[start : start + count]
    used, inverse = np.unique(triangles, return_inverse=True)
    assert mesh.materials is not None
    return Mesh(
        positions=mesh.positions[used],
        normals=mesh.normals[used],
        indices=inverse.reshape(-1, 3).astype(np.uint32),
        materials=mesh.materials[used],
    )
