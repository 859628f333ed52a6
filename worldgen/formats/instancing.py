"""Trees in GLB: one low-poly mesh per kind, drawn per tree with EXT_mesh_gpu_instancing.

A chunk's trees (``Chunk.trees``, those standing on its voxels) become one node per kind
present (:func:`tree_instances`), named ``trees-<kind>``, at the chunk origin like the terrain
node, with per-instance accessors:

===========  ======  =========================================================================
attribute    type    value per tree
===========  ======  =========================================================================
TRANSLATION  VEC3 f  (x, top, z) - chunk origin: the trunk's foot on its top voxel, in blocks
ROTATION     VEC4 f  (0, sin(yaw / 2), 0, cos(yaw / 2)): a turn about +y
SCALE        VEC3 f  (1, height / nominal height, 1): the trunk stretched to its height
===========  ======  =========================================================================

The same three values are the tree's ``rotation``, ``scale`` and ``position`` (minus the
origin) in the ``.json`` metadata (:meth:`worldgen.terrain.trees.Tree.to_json`).

The meshes (:func:`tree_mesh`) are in blocks with +y up and the foot at the origin, and
follow the voxel shapes (:func:`worldgen.terrain.trees.shape`) in outline: a voxel at sample
point p spans p +- 1/2, as the terrain mesh draws solid samples, so a trunk of height h
rises from 0 (the top voxel's sample, under the ground surface) to h + 1/2. Flat-shaded
(every face has its own vertices, with the face normal); a part per material (wood, then
leaves) with the palette's glTF materials (``chunk_mesh.MATERIALS``). Sizes: broadleaf 38
triangles, conifer 34, palm 50, cactus 18.

Why instances and not merged geometry (measured on a ``default@2`` forest chunk with 15
trees of two kinds): its plain GLB is 70.8 KB of terrain, 76.8 KB with the trees instanced
and 136.9 KB with them merged (every tree repeats its mesh; encoding 0.6 against 1.0 ms);
under meshopt 15.3 KB of terrain and 20.4 KB instanced, while merged crowns that overhang
the chunk's faces do not even fit its quantization box (positions must lie in 0..N). The
client draws each kind in one call.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from worldgen.formats.chunk_mesh import MATERIALS
from worldgen.formats.gltf import Group, Instances, Part
from worldgen.mesh import Mesh
from worldgen.terrain import Chunk
from worldgen.terrain.trees import BROADLEAF, CACTUS, CONIFER, KINDS, PALM, TreeKind

VOXEL_HALF = 0.5
"""A voxel's sample spans +- half a block: the meshes' edges follow the voxels' faces."""
TRUNK_SIDES = 6
"""Sides of a trunk prism: round enough from a few blocks away, 12 triangles."""
CROWN_SIDES = 8
"""Sides of a conifer's cone and of a palm's star of fronds (its voxels have 8 rays)."""
TRUNK_RADIUS = {BROADLEAF.id: 0.35, CONIFER.id: 0.3, PALM.id: 0.25, CACTUS.id: 0.45}
"""Trunk radii in blocks: thinner than the voxel, as trees look."""
FROND_WIDTH = 0.7
"""Width of a palm frond in blocks at its base."""
FROND_DROOP = 1.0
"""Blocks a frond's tip hangs below its base, as the voxel fronds droop one block."""

Triangles = list[tuple[tuple[float, float, float], ...]]
"""Triangles as three (x, y, z) corners each, counter-clockwise seen from outside."""


def _prism(radius: float, bottom: float, top: float, sides: int) -> Triangles:
    """The sides and top cap of a vertical prism (its foot is hidden in the ground)."""
    ring = [
        (radius * math.cos(2 * math.pi * s / sides), radius * math.sin(2 * math.pi * s / sides))
        for s in range(sides)
    ]
    triangles: Triangles = []
    for s in range(sides):
        (x0, z0), (x1, z1) = ring[s], ring[(s + 1) % sides]
        triangles.append(((x0, bottom, z0), (x0, top, z0), (x1, top, z1)))
        triangles.append(((x0, bottom, z0), (x1, top, z1), (x1, bottom, z1)))
        triangles.append(((0.0, top, 0.0), (x1, top, z1), (x0, top, z0)))
    return triangles


def _icosahedron(
    center: tuple[float, float, float], radii: tuple[float, float, float]
) -> Triangles:
    """A stretched icosahedron: the broadleaf's rounded crown in 20 faces."""
    golden = (1 + math.sqrt(5)) / 2
    corners = [
        (-1, golden, 0), (1, golden, 0), (-1, -golden, 0), (1, -golden, 0),
        (0, -1, golden), (0, 1, golden), (0, -1, -golden), (0, 1, -golden),
        (golden, 0, -1), (golden, 0, 1), (-golden, 0, -1), (-golden, 0, 1),
    ]  # fmt: skip
    faces = [
        (0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
        (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
        (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1),
    ]  # fmt: skip
    norm = math.sqrt(1 + golden * golden)
    points = [
        (
            center[0] + radii[0] * x / norm,
            center[1] + radii[1] * y / norm,
            center[2] + radii[2] * z / norm,
        )
        for x, y, z in corners
    ]
    return [(points[a], points[b], points[c]) for a, b, c in faces]


def _cone(radius: float, bottom: float, tip: float, sides: int) -> Triangles:
    """A cone with its base disc: the conifer's crown."""
    triangles: Triangles = []
    for s in range(sides):
        a0, a1 = 2 * math.pi * s / sides, 2 * math.pi * (s + 1) / sides
        p0 = (radius * math.cos(a0), bottom, radius * math.sin(a0))
        p1 = (radius * math.cos(a1), bottom, radius * math.sin(a1))
        triangles.append((p0, (0.0, tip, 0.0), p1))
        triangles.append((p0, p1, (0.0, bottom, 0.0)))
    return triangles


def _fronds(length: float, height: float, sides: int) -> Triangles:
    """A star of drooping fronds, each a quad with a face up and a face down."""
    triangles: Triangles = []
    half = FROND_WIDTH / 2
    for s in range(sides):
        angle = 2 * math.pi * s / sides
        cos, sin = math.cos(angle), math.sin(angle)
        base = (0.0, height, 0.0)
        left = (-half * sin, height, half * cos)
        right = (half * sin, height, -half * cos)
        tip = (length * cos, height - FROND_DROOP, length * sin)
        triangles += [(base, left, tip), (base, tip, right)]  # seen from above
        triangles += [(base, tip, left), (base, right, tip)]  # seen from below
    return triangles


def _mesh(parts: list[tuple[int, Triangles]]) -> Group:
    """A flat-shaded mesh of (material id, triangles) parts, as one group."""
    corners = np.array([t for _, triangles in parts for t in triangles], dtype=np.float64)
    normals = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    ids = np.concatenate(
        [np.full(3 * len(triangles), material, dtype=np.uint8) for material, triangles in parts]
    )
    mesh = Mesh(
        positions=corners.reshape(-1, 3).astype(np.float32),
        normals=np.repeat(normals, 3, axis=0).astype(np.float32),
        indices=np.arange(corners.shape[0] * 3, dtype=np.uint32).reshape(-1, 3),
        materials=ids,
    )
    return Group(mesh, tuple(Part(MATERIALS[m], len(triangles)) for m, triangles in parts))


@functools.cache
def tree_mesh(kind: TreeKind) -> Group:
    """The low-poly mesh of ``kind`` at its nominal trunk height (see the module)."""
    height = kind.nominal_height
    trunk_top = height + VOXEL_HALF
    radius = TRUNK_RADIUS[kind.id]
    if kind is CACTUS:
        return _mesh([(kind.wood, _prism(radius, 0.0, trunk_top, TRUNK_SIDES))])
    trunk = _prism(radius, 0.0, trunk_top, TRUNK_SIDES)
    # Crown voxels sit dy above the foot (x, top + 1, z): at mesh height dy + 1.
    top_voxel = height
    reach = kind.radius + VOXEL_HALF
    if kind is BROADLEAF:
        low, high = top_voxel - 1 - VOXEL_HALF, top_voxel + kind.crown + VOXEL_HALF
        crown = _icosahedron((0.0, (low + high) / 2, 0.0), (reach, (high - low) / 2, reach))
    elif kind is CONIFER:
        crown = _cone(reach, 3 - VOXEL_HALF, top_voxel + kind.crown + VOXEL_HALF, CROWN_SIDES)
    else:
        crown = _fronds(reach, top_voxel + kind.crown, CROWN_SIDES)
    return _mesh([(kind.wood, trunk), (kind.leaves, crown)])


def tree_instances(chunk: Chunk) -> list[Instances]:
    """One :class:`Instances` per kind among ``chunk.trees``, in kind order (see the module)."""
    origin = np.array(chunk.origin, dtype=np.float64)
    result = []
    for kind in KINDS:
        trees = [t for t in chunk.trees if t.kind is kind]
        if not trees:
            continue
        feet = np.array([(t.x, t.top, t.z) for t in trees], dtype=np.float64)
        result.append(
            Instances(
                name=f"trees-{kind.name}",
                group=tree_mesh(kind),
                translation=(feet - origin).astype(np.float32),
                rotation=np.array([t.rotation for t in trees], dtype=np.float32),
                scale=np.array([t.scale for t in trees], dtype=np.float32),
            )
        )
    return result


def placements(chunk: Chunk) -> list[dict[str, object]]:
    """The ``.json`` metadata's ``trees``: the chunk's trees as kind, position, rotation,
    scale and height (:meth:`worldgen.terrain.trees.Tree.to_json`), in order."""
    return [tree.to_json() for tree in chunk.trees]
