"""A chunk's block mesh as GLB content: one primitive per material, water last.

The mesh is :func:`worldgen.mesh.blocks.block_mesh` of the chunk's voxels and apron: cubes'
faces, greedily merged, with per-vertex ambient occlusion. One vertex set for all parts, as
the smooth mesh (:data:`worldgen.formats.chunk_mesh.SHARED_VERTICES`); parts in order of
palette id, water (transparent) after the ground.

Attributes an engine reads (see :mod:`worldgen.formats.gltf` for the layouts):

- ``COLOR_0``: the corner's ambient occlusion as a grey level (:data:`AO_LEVELS`, the
  brightness of AO 0 to 3; glTF multiplies it with the material's base colour, so a plain
  glTF viewer shows the shading as it is);
- ``TEXCOORD_0``: texture coordinates in blocks from each quad's first corner, so a merged
  quad of w x h faces repeats a material's texture w x h times (wrap REPEAT); on side faces
  t runs down the world's y axis, so an image's top is up;
- ``_MATERIAL``: the palette id of each vertex's face (a client with its own textures picks
  them by id or by the primitive's material name, the palette's).

Block corners are whole blocks, so quantized positions (and meshopt) are exact.
"""

from __future__ import annotations

import dataclasses

from worldgen.formats import meshopt_codec
from worldgen.formats.chunk_mesh import MATERIALS
from worldgen.formats.gltf import Group, Part
from worldgen.mesh.blocks import AO_LEVELS, BlockMesh, block_mesh
from worldgen.terrain import Chunk

__all__ = ["AO_LEVELS", "block_groups", "chunk_block_mesh"]


def chunk_block_mesh(chunk: Chunk) -> BlockMesh:
    """The block mesh of ``chunk`` (positions in blocks, chunk-local)."""
    return block_mesh(chunk.materials_halo, chunk.spacing)


def block_groups(blocks: BlockMesh) -> list[Group]:
    """The GLB content of a block mesh: one group, a part per run of material (the mesher's
    quads are sorted by kind, water last, then material), each part's triangles in
    meshoptimizer's cache order and the vertices in order of first use (measured: a tenth
    fewer meshopt bytes than the mesher's scan order)."""
    if blocks.quad_count == 0:
        return []
    parts = []
    run_start = 0
    materials = blocks.quad_materials
    for quad in range(1, blocks.quad_count + 1):
        if quad == blocks.quad_count or materials[quad] != materials[run_start]:
            parts.append(Part(MATERIALS[int(materials[run_start])], 2 * (quad - run_start)))
            run_start = quad
    mesh = blocks.mesh
    indices, order = meshopt_codec.reorder(
        mesh.indices, mesh.vertex_count, [part.triangles for part in parts]
    )
    assert mesh.materials is not None  # a block mesh has every attribute
    assert mesh.colors is not None
    assert mesh.uvs is not None
    reordered = dataclasses.replace(
        mesh,
        positions=mesh.positions[order],
        normals=mesh.normals[order],
        indices=indices,
        materials=mesh.materials[order],
        colors=mesh.colors[order],
        uvs=mesh.uvs[order],
    )
    return [Group(reordered, tuple(parts))]
