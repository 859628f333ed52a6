"""Every output format of a chunk, by name: what the service and the CLI serve.

========  ==========================  ============================================================
name      content type                body
========  ==========================  ============================================================
glb       model/gltf-binary           glTF 2.0 binary mesh (:mod:`worldgen.formats.gltf`): one
                                      primitive per material, then water
                                      (:mod:`worldgen.formats.chunk_mesh`), trees as instances
                                      (:mod:`worldgen.formats.instancing`); options ``quantize``
                                      (KHR_mesh_quantization), ``compression`` (``none`` or
                                      ``meshopt``: EXT_meshopt_compression, implies quantize)
                                      and ``instancing`` (trees as a node each, ``nodes``, or
                                      EXT_mesh_gpu_instancing, ``gpu``); ``mesh="blocks"``:
                                      the chunk's voxels as cubes instead
                                      (:mod:`worldgen.formats.block_glb`: greedy quads with
                                      ambient occlusion, trees as blocks, skirts on the faces
                                      named, no transition parts),
                                      its textures referenced or, ``textures="embedded"``,
                                      in the file
voxels    application/octet-stream    N^3 material ids, [y][z][x] (:mod:`worldgen.formats.voxels`)
rle       application/octet-stream    palette + run-length encoded material ids (documented there)
npy       application/x-npy           the (N, N, N) uint8 material array as a ``.npy`` file
biomes    application/octet-stream    N^2 biome ids of the chunk's columns, [z][x]
                                      (:mod:`worldgen.formats.biomes`); all 255 (``NO_BIOME``)
                                      in a world without biomes
json      application/json            metadata: origin, size, material counts, emptiness, mesh
                                      size, triangles per GLB primitive, byte sizes of the other
                                      encodings, generator version; with trees, their placements
                                      (:mod:`worldgen.formats.instancing`); with biomes, the
                                      biome of every column; the preset's version unless it is 1
========  ==========================  ============================================================

Level of detail ``k >= 1`` (``World.chunk(..., lod=k)``): every format keeps its byte layout,
its samples and voxels ``2**k`` blocks apart (voxel i of an axis is the block
``origin + i * 2**k``); ``glb`` adds the six per-face transition parts and morph targets
(:func:`worldgen.formats.gltf.encode_lod_glb`, :func:`worldgen.formats.chunk_mesh.lod_groups`),
and ``json`` adds ``lod``, ``spacing`` and the triangles of every GLB part (``parts``).

The CLI also writes ``obj``, ``ply`` and ``stl`` meshes (:mod:`worldgen.formats.exports`).
Fields of ``json`` that a first-wave world would not have are left out of its document, so
those bytes (and their ETags) stay the first wave's, as ``WorldConfig.to_json`` leaves out
its new sections: ``version`` (the preset's version; absent means 1, e.g. ``default@1``; a
``default@2`` chunk says ``"preset": "default@2", "version": 2``: the pinned name, never
an alias), ``biomes`` (columns per biome name) and ``biome_ids`` (N lists, rows of z, of N
biome ids, x: the ``.biomes`` bytes).

Every body is a pure function of the chunk, ``json`` included: the measured generation time
travels in the ``Server-Timing`` header, not in the body, so every format has a strong ETag.
"""

from __future__ import annotations

import dataclasses
import json
import time
from typing import Any

import numpy as np

from worldgen.errors import InvalidArgumentType, InvalidArgumentValue, UnknownFormat
from worldgen.formats import biomes, block_glb, chunk_mesh, gltf, instancing, voxels
from worldgen.terrain import Chunk, World, materials
from worldgen.terrain.lod import FACES, check_faces
from worldgen.version import GENERATOR_VERSION

MESHES = ("smooth", "blocks")
"""Values of a GLB's ``mesh``: the marching-cubes surface, or the voxels as cubes."""


@dataclasses.dataclass(frozen=True)
class Format:
    """One output format: its name, media type and which options it takes."""

    name: str
    content_type: str
    options: tuple[str, ...] = ()
    needs_mesh: bool = False
    needs_voxels: bool = True
    """False for a format of the chunk's columns alone (``biomes``): :func:`encode_columns`
    makes its bytes without generating the chunk."""


FORMATS: dict[str, Format] = {
    f.name: f
    for f in (
        Format(
            "glb",
            "model/gltf-binary",
            options=("quantize", "compression", "instancing", "mesh", "textures"),
            needs_mesh=True,
        ),
        Format("voxels", "application/octet-stream"),
        Format("rle", "application/octet-stream"),
        Format("npy", "application/x-npy"),
        Format("biomes", "application/octet-stream", needs_voxels=False),
        Format("json", "application/json"),
    )
}


@dataclasses.dataclass(frozen=True)
class EncodedChunk:
    """A chunk in one format: the body, its media type and the time each stage took (ms)."""

    data: bytes
    content_type: str
    mesh_ms: float
    encode_ms: float


def get_format(name: object) -> Format:
    """The format called ``name``; ``UnknownFormat`` (a LookupError) names the formats."""
    if not isinstance(name, str) or name not in FORMATS:
        raise UnknownFormat(
            f"unknown format {name!r}; formats are: {', '.join(FORMATS)}", parameter="format"
        )
    return FORMATS[name]


def check_options(
    fmt: Format,
    quantize: object,
    compression: object = "none",
    instancing: object = "nodes",
    mesh: object = "smooth",
    textures: object = "referenced",
) -> dict[str, bool | str]:
    """The format's options as a canonical mapping (part of the cache key).

    ``quantize`` must be a bool, ``compression`` one of ``gltf.COMPRESSIONS``, ``instancing``
    one of ``gltf.INSTANCINGS`` and ``mesh`` one of :data:`MESHES`; all are options of ``glb``
    only and are ignored (left out of the mapping) for the other formats, which have no
    variants. ``compression="meshopt"`` implies quantization, so its mapping has ``quantize``
    true whatever was asked: the two spellings are one body and one key. ``mesh`` is in the
    mapping only when it is ``blocks`` (the smooth GLBs' keys stay what they were); a block
    mesh draws trees as blocks, so it takes no ``instancing="gpu"``. ``textures`` (one of
    ``block_glb.TEXTURES``) applies to block meshes only; it is in the mapping when
    ``embedded``.
    """
    if not isinstance(quantize, bool):
        raise InvalidArgumentType(
            f"quantize must be true or false, got {quantize!r}", parameter="quantize"
        )
    if not isinstance(compression, str) or compression not in gltf.COMPRESSIONS:
        raise InvalidArgumentValue(
            f"compression must be one of {', '.join(gltf.COMPRESSIONS)}, got {compression!r}",
            parameter="compression",
        )
    if not isinstance(instancing, str) or instancing not in gltf.INSTANCINGS:
        raise InvalidArgumentValue(
            f"instancing must be one of {', '.join(gltf.INSTANCINGS)}, got {instancing!r}",
            parameter="instancing",
        )
    if not isinstance(mesh, str) or mesh not in MESHES:
        raise InvalidArgumentValue(
            f"mesh must be one of {', '.join(MESHES)}, got {mesh!r}", parameter="mesh"
        )
    if mesh == "blocks" and instancing != "nodes":
        raise InvalidArgumentValue(
            "a block mesh draws trees as blocks: instancing applies to smooth meshes only",
            parameter="instancing",
        )
    check_textures_option(mesh, textures)
    if "quantize" not in fmt.options:
        return {}
    options: dict[str, bool | str] = {
        "quantize": quantize or compression == "meshopt",
        "compression": compression,
        "instancing": instancing,
    }
    if mesh == "blocks":
        options["mesh"] = mesh
    if textures == "embedded":
        options["textures"] = textures
    return options


def check_textures_option(mesh: str, textures: object) -> str:
    """``textures`` (one of ``block_glb.TEXTURES``) checked as the option of a GLB of
    ``mesh``: anything but the default needs ``mesh="blocks"`` (``InvalidArgumentValue``
    naming ``textures``)."""
    block_glb.check_textures(textures)
    if textures != "referenced" and mesh != "blocks":
        raise InvalidArgumentValue(
            "textures chooses how a block mesh carries its textures: it needs mesh blocks",
            parameter="textures",
        )
    assert isinstance(textures, str)
    return textures


def check_faces_option(fmt: str, lod: int, faces: object, mesh: str = "smooth") -> tuple[str, ...]:
    """``faces`` checked (``worldgen.terrain.lod.check_faces``) as the option of a chunk of
    format ``fmt`` at level ``lod``: the faces whose neighbour is of another level. It
    chooses the transition parts of a smooth level-of-detail GLB, so it needs ``glb`` and,
    for a smooth mesh, ``lod >= 1``; a block GLB of any level takes it for its skirts
    (``InvalidArgumentValue`` naming ``faces`` otherwise)."""
    checked = check_faces(faces)
    if fmt != "glb" or (lod == 0 and mesh == "smooth"):
        raise InvalidArgumentValue(
            "faces chooses the transition parts of a level-of-detail GLB or the skirts of a "
            f"block GLB: it needs format glb and lod >= 1 or mesh blocks, got lod {lod}, "
            f"format {fmt} and mesh {mesh}",
            parameter="faces",
        )
    return checked


def default_faces(mesh: str) -> tuple[str, ...]:
    """The faces a GLB of ``mesh`` is meshed with when none are named: a smooth LOD GLB's
    six transition parts (a client shows those it needs), a block GLB's none (no skirts:
    the exact mesh of the chunk)."""
    return () if mesh == "blocks" else FACES


def encode_chunk(
    world: World,
    chunk: Chunk,
    fmt: Format,
    *,
    quantize: bool = False,
    compression: str = "none",
    faces: tuple[str, ...] | None = None,
    trees: str = "nodes",
    mesh: str = "smooth",
    textures: str = "referenced",
) -> EncodedChunk:
    """Encode ``chunk`` (of ``world``) as ``fmt``, timing meshing and encoding separately.

    A chunk of level ``chunk.lod >= 1`` is meshed with the transition parts of ``faces``
    (names of ``FACES`` in that order, None for :func:`default_faces`;
    :func:`worldgen.formats.chunk_mesh.lod_surface`); its
    GLB has them as named nodes and the body's morph targets of those faces
    (:func:`worldgen.formats.gltf.encode_lod_glb`); its voxel formats have the layouts of
    LOD 0, samples ``chunk.spacing`` blocks apart. ``trees`` is how a GLB draws the chunk's
    trees (``gltf.INSTANCINGS``: a node per tree, or GPU instancing). ``mesh="blocks"`` makes
    the GLB the chunk's block mesh (:mod:`worldgen.formats.block_glb`) at every level, its
    trees among its blocks (``trees`` does not apply), skirts on ``faces``
    (:func:`worldgen.mesh.blocks.block_mesh`), its textures as ``textures`` says
    (``block_glb.TEXTURES``).
    """
    started = time.perf_counter()
    faces = default_faces(mesh) if faces is None else faces
    as_blocks = fmt.name == "glb" and mesh == "blocks"
    blocks = block_glb.chunk_block_mesh(chunk, faces) if as_blocks else None
    lod = fmt.needs_mesh and chunk.lod > 0 and not as_blocks
    surface = chunk_mesh.lod_surface(chunk, faces) if lod else None
    smooth = chunk.mesh() if fmt.needs_mesh and not lod and not as_blocks else None
    meshed = time.perf_counter()
    if blocks is not None:
        data = block_glb.encode(blocks, chunk, textures, quantize, compression)
    elif surface is not None:
        data = gltf.encode_lod_glb(
            chunk_mesh.lod_groups(chunk, surface, faces, sea_level=world.config.sea_level),
            chunk.origin,
            chunk.spacing,
            chunk_mesh.lod_targets(chunk, faces),
            quantize=quantize,
            compression=compression,
            step=gltf.position_step(chunk.size),
        )
    elif fmt.name == "glb":
        assert smooth is not None
        groups = chunk_mesh.chunk_groups(chunk, smooth)
        data = gltf.encode_glb(
            groups,
            chunk.origin,
            quantize=quantize,
            compression=compression,
            instances=instancing.tree_instances(chunk),
            instancing=trees,
            step=gltf.position_step(chunk.size),
        )
    elif fmt.name == "voxels":
        data = voxels.encode_raw(chunk.materials)
    elif fmt.name == "rle":
        data = voxels.encode_rle(chunk.materials)
    elif fmt.name == "npy":
        data = voxels.encode_npy(chunk.materials)
    elif fmt.name == "biomes":
        data = biomes.encode_biomes(biomes.biome_grid(world, chunk))
    else:
        data = _metadata(world, chunk)
    finished = time.perf_counter()
    return EncodedChunk(
        data=data,
        content_type=fmt.content_type,
        mesh_ms=(meshed - started) * 1000.0,
        encode_ms=(finished - meshed) * 1000.0,
    )


def encode_columns(
    world: World, coords: tuple[int, int, int], fmt: Format, *, lod: int = 0
) -> EncodedChunk:
    """Encode chunk ``coords`` of level ``lod`` of ``world`` as ``fmt``, a format that needs no
    voxels (``not fmt.needs_voxels``), without generating the chunk: the bytes
    :func:`encode_chunk` makes of the generated chunk. ``coords`` must be valid
    (``World.check_chunk``). A ``biomes`` chunk costs ~0.06 ms this way, ~3 ms through a
    ``default@2`` surface chunk.
    """
    if fmt.needs_voxels:
        raise InvalidArgumentValue(
            f"format {fmt.name} needs the chunk's voxels: use encode_chunk", parameter="format"
        )
    started = time.perf_counter()
    size, spacing = world.chunk_size, 1 << lod
    x0, z0 = coords[0] * size * spacing, coords[2] * size * spacing
    data = biomes.encode_biomes(biomes.column_grid(world, x0, z0, spacing, size))
    return EncodedChunk(
        data=data,
        content_type=fmt.content_type,
        mesh_ms=0.0,
        encode_ms=(time.perf_counter() - started) * 1000.0,
    )


def _metadata(world: World, chunk: Chunk) -> bytes:
    if chunk.lod:
        return _lod_metadata(world, chunk)
    ids = chunk.materials
    counts = np.bincount(ids.ravel(), minlength=256)
    mesh = chunk.mesh()
    groups = chunk_mesh.chunk_groups(chunk, mesh)
    trees = instancing.tree_instances(chunk)
    step = gltf.position_step(chunk.size)
    document: dict[str, object] = {
        "generator_version": GENERATOR_VERSION,
        "preset": world.config.name,
        "config_digest": world.digest,
        "seed": world.seed,
        "coords": list(chunk.coords),
        "origin": list(chunk.origin),
        "size": chunk.size,
        "materials": {m.name: int(counts[m.id]) for m in materials.PALETTE if counts[m.id]},
        "empty": chunk.is_empty,
        "uniform": bool((ids == ids.flat[0]).all()),
        "mesh": {"vertices": mesh.vertex_count, "triangles": mesh.triangle_count},
        "primitives": chunk_mesh.part_triangles(groups),
        "bytes": {
            "voxels": ids.size,
            "rle": len(voxels.encode_rle(ids)),
            "glb": len(gltf.encode_glb(groups, chunk.origin, instances=trees)),
            "glb_quantized": len(
                gltf.encode_glb(groups, chunk.origin, quantize=True, instances=trees, step=step)
            ),
            "glb_meshopt": len(
                gltf.encode_glb(
                    groups, chunk.origin, compression="meshopt", instances=trees, step=step
                )
            ),
        },
    }
    if world.config.trees is not None:
        document["trees"] = instancing.placements(chunk)
    return _dump(world, chunk, document)


def _lod_metadata(world: World, chunk: Chunk) -> bytes:
    """The ``json`` body of a LOD chunk: LOD 0's fields (``mesh`` and ``primitives`` of the
    body) plus ``lod``, ``spacing`` and ``parts``, the triangles per material of every GLB
    part (``body``, ``transition-x``, ...; parts without triangles left out)."""
    ids = chunk.materials
    counts = np.bincount(ids.ravel(), minlength=256)
    surface = chunk_mesh.lod_surface(chunk)
    content = chunk_mesh.lod_groups(chunk, surface, sea_level=world.config.sea_level)

    def glb(**options: Any) -> int:
        targets = chunk_mesh.lod_targets(chunk)
        return len(
            gltf.encode_lod_glb(
                content,
                chunk.origin,
                chunk.spacing,
                targets,
                step=gltf.position_step(chunk.size),
                **options,
            )
        )

    parts = chunk_mesh.lod_part_triangles(content)
    document = {
        "generator_version": GENERATOR_VERSION,
        "preset": world.config.name,
        "config_digest": world.digest,
        "seed": world.seed,
        "lod": chunk.lod,
        "spacing": chunk.spacing,
        "coords": list(chunk.coords),
        "origin": list(chunk.origin),
        "size": chunk.size,
        "materials": {m.name: int(counts[m.id]) for m in materials.PALETTE if counts[m.id]},
        "empty": chunk.is_empty,
        "uniform": bool((ids == ids.flat[0]).all()),
        "mesh": {
            "vertices": surface.body.vertex_count,
            "triangles": surface.body.triangle_count,
        },
        "primitives": parts[chunk_mesh.BODY_NODE],
        "parts": {name: triangles for name, triangles in parts.items() if triangles},
        "bytes": {
            "voxels": ids.size,
            "rle": len(voxels.encode_rle(ids)),
            "glb": glb(),
            "glb_quantized": glb(quantize=True),
            "glb_meshopt": glb(compression="meshopt"),
        },
    }
    return _dump(world, chunk, document)


def _dump(world: World, chunk: Chunk, document: dict[str, Any]) -> bytes:
    """The ``json`` body: ``document`` and the fields a first-wave world leaves out (see the
    module docstring): ``version`` unless 1, the biome fields with biomes."""
    if world.config.version != 1:
        document["version"] = world.config.version
    document.update(biomes.biome_metadata(world, biomes.biome_grid(world, chunk)))
    return json.dumps(document, separators=(",", ":")).encode()
