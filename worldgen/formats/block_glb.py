"""A chunk's block mesh as GLB content: a textured primitive per material and face kind.

The mesh is :func:`worldgen.mesh.blocks.block_mesh` of the chunk's voxels and apron: cubes'
faces, greedily merged, with per-vertex ambient occlusion. One vertex set for all parts, as
the smooth mesh (:data:`worldgen.formats.chunk_mesh.SHARED_VERTICES`); parts in order of
palette id, water (transparent) after the ground.

Attributes an engine reads (see :mod:`worldgen.formats.gltf` for the layouts):

- ``POSITION``: block corners, chunk-local; quantized, whole voxels (:func:`encode`);
- ``TEXCOORD_0``: the corner's chunk-local block coordinates along the face (t from the
  chunk's far side, never negative), so a merged quad of w x h faces repeats a material's
  texture w x h times (wrap REPEAT); on side faces t runs down the world's y axis, so an
  image's top is up;
- ``_AO``: the corner's ambient occlusion level, unsigned byte 0 (most occluded) to 3 (open);
  an engine shades it as it likes (:data:`AO_LEVELS` is what the viewer multiplies the
  texture by: 0.4, 0.6, 0.8, 1.0).

No NORMAL: every face is axis-aligned and flat, so the flat normals a glTF client computes
when NORMAL is absent (three.js: ``flatShading``) are exact. No ``COLOR_0`` (a grey RGBA
per vertex cost five times the meshopt bytes of ``_AO``) and no ``_MATERIAL`` (a primitive's
material names its palette material).

**Materials and textures.** A primitive's glTF material is named after its palette material
(``stone``), or, for a material whose faces differ (:data:`block_textures.SPLIT_FACES`),
after the material and the faces' kind: ``grass_top`` (normal +y), ``grass_side``,
``grass_bottom`` (normal -y), one primitive each, in that order. A client with its own
textures picks them by that name. Each material's ``baseColorTexture`` is its texture of the
default set (:mod:`worldgen.formats.block_textures`), sampled with nearest filtering and
REPEAT; its ``baseColorFactor`` is white, glTF's default and so left out (water's alpha
:data:`chunk_mesh.WATER_ALPHA`), so what is seen is the texture (times the AO an engine
applies). The image is either
(:data:`TEXTURES`):

- ``referenced``: a relative URI, ``../`` up to the generator's prefix of the chunk's URL
  and then ``textures/<name>.png`` (:func:`texture_uri`), the service's texture route; a
  client resolves it against the chunk's URL (three.js's GLTFLoader does, given that URL);
- ``embedded``: the PNG in the BIN chunk, a file that needs nothing else.

Block corners are whole blocks, so quantized positions (and meshopt) are exact.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import numpy.typing as npt

from worldgen.errors import InvalidArgumentValue
from worldgen.formats import block_textures, gltf, meshopt_codec
from worldgen.formats.chunk_mesh import GROUND_ROUGHNESS, WATER_ALPHA, WATER_ROUGHNESS
from worldgen.formats.gltf import Group, Material, Part, Texture
from worldgen.mesh.blocks import AO_LEVELS, BlockMesh, block_mesh
from worldgen.terrain import Chunk, materials

__all__ = [
    "AO_ATTRIBUTE",
    "AO_LEVELS",
    "TEXTURES",
    "block_groups",
    "chunk_block_mesh",
    "encode",
    "material_textures",
    "texture_uri",
]

AO_ATTRIBUTE = "_AO"
"""The glTF attribute of each vertex's AO level, 0..3 (three.js names it ``_ao``)."""

TEXTURES = ("referenced", "embedded")
"""How a block GLB carries its textures: URIs of the service's texture route, or the PNGs."""
URL_DEPTH = {False: 6, True: 8}
"""Directories between a chunk URL's own and the generator's prefix ``/v1/g/<generator>/``:
``worlds/<world>/<seed>/chunks/<cx>/<cy>/`` (six), at a level of detail
``worlds/<world>/<seed>/lod/<k>/chunks/<cx>/<cy>/`` (eight); see ``app.urls``."""
_TOP, _SIDE, _BOTTOM = range(3)  # a quad's face kind, the order of block_textures.FACE_KINDS
_SAMPLER = tuple(sorted(block_textures.SAMPLER.items()))
_WHITE = (1.0, 1.0, 1.0)


def chunk_block_mesh(chunk: Chunk, skirts: tuple[str, ...] = ()) -> BlockMesh:
    """The block mesh of ``chunk`` (positions in blocks, chunk-local), with skirts on the
    faces ``skirts`` names (those whose neighbour is of another level; see
    :func:`worldgen.mesh.blocks.block_mesh`)."""
    return block_mesh(chunk.materials_halo, chunk.spacing, skirts)


def encode(
    blocks: BlockMesh,
    chunk: Chunk,
    textures: str = "referenced",
    quantize: bool = False,
    compression: str = "none",
) -> bytes:
    """The GLB of ``chunk``'s block mesh ``blocks`` (:func:`block_groups`). Quantized, its
    positions count whole voxels (``chunk.spacing`` blocks, the node's scale): every block
    corner lies on that grid, and the small counts cost the vertex codec a third fewer bytes
    than the smooth meshes' steps of 1/512."""
    return gltf.encode_glb(
        block_groups(blocks, textures, chunk.lod),
        chunk.origin,
        quantize=quantize,
        compression=compression,
        step=float(chunk.spacing),
    )


def texture_uri(name: str, lod: int) -> str:
    """The URI a block GLB of level ``lod`` references texture ``name`` by, relative to the
    chunk's URL: ``../../../../../../textures/grass_top.png`` at level 0."""
    return "../" * URL_DEPTH[lod > 0] + f"textures/{name}.png"


def material_textures() -> dict[str, str]:
    """Every glTF material name a block GLB may have, and the texture it samples:
    ``{"stone": "stone", ..., "grass_top": "grass_top", "grass_bottom": "dirt", ...}``."""
    names = {}
    for entry in materials.PALETTE:
        if entry.id == materials.AIR:
            continue
        faces = block_textures.face_textures(entry.id)
        if entry.id not in block_textures.SPLIT_FACES:
            names[entry.name] = faces[0]
            continue
        for kind, texture in zip(block_textures.FACE_KINDS, faces, strict=True):
            names[f"{entry.name}_{kind}"] = texture
    return names


def check_textures(textures: object) -> str:
    """``textures`` if it is one of :data:`TEXTURES`, else ``InvalidArgumentValue``."""
    if not isinstance(textures, str) or textures not in TEXTURES:
        raise InvalidArgumentValue(
            f"textures must be one of {', '.join(TEXTURES)}, got {textures!r}",
            parameter="textures",
        )
    return textures


def block_groups(blocks: BlockMesh, textures: str = "referenced", lod: int = 0) -> list[Group]:
    """The GLB content of a block mesh: one group, a part per material (and per face kind of
    a split material), water last, each part's triangles in meshoptimizer's cache order and
    the vertices in order of first use (measured: a tenth fewer meshopt bytes than the
    mesher's scan order). ``textures`` (:data:`TEXTURES`) and ``lod`` choose the images."""
    check_textures(textures)
    if blocks.quad_count == 0:
        return []
    mesh = blocks.mesh
    faces = _quad_faces(blocks)
    order = np.lexsort((faces, blocks.quad_materials, blocks.quad_kinds))
    quad_materials, faces = blocks.quad_materials[order], faces[order]
    triangles = mesh.indices.reshape(-1, 2, 3)[order].reshape(-1, 3)
    parts = []
    run_start = 0
    for quad in range(1, blocks.quad_count + 1):
        if (
            quad == blocks.quad_count
            or quad_materials[quad] != quad_materials[run_start]
            or faces[quad] != faces[run_start]
        ):
            material = _material(
                int(quad_materials[run_start]), int(faces[run_start]), textures, lod
            )
            parts.append(Part(material, 2 * (quad - run_start)))
            run_start = quad
    indices, vertex_order = meshopt_codec.reorder(
        triangles, mesh.vertex_count, [part.triangles for part in parts]
    )
    assert mesh.uvs is not None  # a block mesh has every attribute
    reordered = dataclasses.replace(
        mesh,
        positions=mesh.positions[vertex_order],
        normals=mesh.normals[vertex_order],
        indices=indices,
        materials=None,
        colors=None,
        uvs=mesh.uvs[vertex_order],
    )
    ao = ((AO_ATTRIBUTE, blocks.ao[vertex_order]),)
    return [Group(reordered, tuple(parts), normals=False, scalars=ao)]


def _quad_faces(blocks: BlockMesh) -> npt.NDArray[np.int64]:
    """(Q,) each quad's face kind, top, side or bottom, for the materials whose faces differ;
    top (one part) for the others."""
    mesh = blocks.mesh
    up = mesh.normals[mesh.indices[0::2, 0], 1]  # the y of the normal of the quad's corner
    kinds = np.where(up > 0, _TOP, np.where(up < 0, _BOTTOM, _SIDE))
    split = np.isin(blocks.quad_materials, list(block_textures.SPLIT_FACES))
    return np.where(split, kinds, _TOP).astype(np.int64)


@functools.cache
def _material(material_id: int, face: int, textures: str, lod: int) -> Material:
    """The glTF material of a palette material's faces of kind ``face``."""
    entry = materials.PALETTE[material_id]
    name = entry.name
    if material_id in block_textures.SPLIT_FACES:
        name = f"{name}_{block_textures.FACE_KINDS[face]}"
    image = block_textures.face_textures(material_id)[face]
    texture = (
        Texture(png=block_textures.texture_png(image), sampler=_SAMPLER)
        if textures == "embedded"
        else Texture(uri=texture_uri(image, lod), sampler=_SAMPLER)
    )
    if material_id == materials.WATER:
        return Material(name, (*_WHITE, WATER_ALPHA), WATER_ROUGHNESS, True, texture)
    return Material(name, (*_WHITE, 1.0), GROUND_ROUGHNESS, texture=texture)
