"""glTF 2.0 binary (GLB) encoding of chunk meshes, written directly from numpy arrays.

A GLB is a 12-byte header, a JSON chunk and a BIN chunk, all little-endian::

    67 6C 54 46  02 00 00 00  <total length>         "glTF", version 2, file length
    <json length>  4A 53 4F 4E  {"accessors":...}    "JSON", padded with spaces to 4 bytes
    <bin length>   42 49 4E 00  <vertex and index data>  "BIN\\0", padded with zeros

The scene has one node whose ``translation`` is the chunk origin in world units; its one mesh
keeps chunk-local positions. The mesh is a list of :class:`Group`: each group is one set of
vertices (one accessor per attribute) and one index buffer view, cut into consecutive
:class:`Part` ranges of triangles, one glTF primitive each with its own material (``None``: no
material, the glTF default). Attributes, in this order of buffer views per group:

==========  ==============================  ============================  ==================
attribute   plain                           quantized                     stride (bytes)
==========  ==============================  ============================  ==================
POSITION    float32 x, y, z (min and max)   uint16 x, y, z in steps of    12 / 8 (6 + 2 pad)
                                            POSITION_STEP (min and max)
NORMAL      float32 x, y, z                 normalised int8 x, y, z       12 / 4 (3 + 1 pad;
                                                                          unless the group
                                                                          has none)
COLOR_0     normalised uint8 RGBA           the same                      4 (if the mesh has
                                                                          colours)
TEXCOORD_0  float32 s, t                    int16 s, t when all are whole 8 / 4 (if the mesh
                                            numbers (else float32)        has UVs)
_MATERIAL   uint8 material id               the same                      4 (1 + 3 pad)
_<name>     uint8 (the group's scalars)     the same                      4 (1 + 3 pad)
indices     uint16 (group < 65,536          the same                      2 / 4, no stride
            vertices) or uint32
==========  ==============================  ============================  ==================

A :class:`Material` may carry a :class:`Texture` (its ``baseColorTexture``, read through
TEXCOORD_0): ``images`` (by ``uri``, or embedded PNG bytes as a buffer view of buffer 0 after
the attributes and indices, uncompressed under meshopt too), ``samplers`` and ``textures``,
each distinct one written once in order of first use.

Every element starts on a 4-byte boundary as the specification requires (so a one-byte
material takes four). A part's indices accessor starts at the part's first triangle within the
group's index view. A mesh with no triangles gives a node with no mesh and no BIN chunk, which
is still a valid GLB (a sky chunk).

``quantize=True`` uses KHR_mesh_quantization (required): positions become uint16 counts of
:data:`POSITION_STEP` grid units, restored by the node's uniform ``scale``. Because the step is
a power of two, quantised positions are exact multiples of it and chunk seams stay exact.

``compression="meshopt"`` writes EXT_meshopt_compression (required) over the quantized layout:
the BIN chunk (buffer 0) holds each buffer view compressed (vertex codec version 0 per
attribute, normals through the OCTAHEDRAL filter; the index codec for the triangles), one after
the other on 4-byte boundaries; the buffer views point into buffer 1, a fallback buffer with no
data (``"fallback": true``) of the uncompressed size, as the extension specifies, so a decoder
writes each view where the plain layout would have it.

Level-of-detail chunks (:func:`encode_lod_glb`) have a different scene: a root node ``chunk``
(the translation, and the quantization scale) without a mesh, and one child node per part with
triangles, in this order and named so: ``body`` (the chunk's own surface and water), then
``transition-x``, ``transition+x``, ``transition-y``, ``transition+y``, ``transition-z``,
``transition+z`` (the transition part of each face; faces without triangles have no node).
Each child's mesh has the child's name and one primitive per material as above; the body's
has six morph targets, POSITION displacements only, named in ``mesh.extras.targetNames`` as
the faces ``-x``, ``+x``, ``-y``, ``+y``, ``-z``, ``+z`` (three.js reads them into
``morphTargetDictionary``), default ``weights`` 0. Transition meshes have none: each of their
vertices lies on its own face's plane, which no other face's displacement moves.

A group's target accessors follow its attributes, before the indices. Plain and quantized,
each is sparse over zeros: only the vertices the target moves are stored (their uint16 or
uint32 indices, then their values, tightly packed views; a target that moves nothing has no
view), float32 VEC3 plain and non-normalised int16 VEC3 quantized (which KHR_mesh_quantization
allows for morph targets). A LOD chunk's targets move about a fifth of its body vertices, so
its plain GLB is about half as large as with dense targets (with brotli, 1-2 % larger). Under
meshopt they are dense int16 VEC3 (stride 8), compressed like the attributes (vertex codec, no
filter): there the zero rows cost next to nothing and dense is smaller.
Positions are in blocks relative to the origin; quantized, they are counts of half the
chunk's step ``spacing * position_step(N)`` (1/512 of a cell at N <= 32, 1/256 at N = 64, as
at level 0), rounded to whole
steps except where a vertex meets a finer chunk, so that quantized neighbours of every level
pair join exactly (see :func:`encode_lod_glb`).

glTF cannot say "hidden by default", so the client applies the rule: for each face whose
neighbour chunk is one level finer, set that face's weight to 1 on the body mesh and show that
face's transition node; otherwise weight 0 and hide the node (a face whose neighbour is
coarser or of the same level needs nothing: the coarser chunk applies the rule).

``instances`` of :func:`encode_glb` add one root node per :class:`Instances` after the
chunk's, at the same translation, named as the instances, with its own mesh (float positions
and normals, never quantized, compressed like the rest under meshopt). How it is drawn at each
place depends on ``instancing`` (:data:`INSTANCINGS`):

- ``nodes`` (the default, plain glTF that every engine loads): the root node has one child per
  instance, with that instance's translation, rotation and scale, each child drawing the mesh;
- ``gpu``: the root node draws the mesh itself with EXT_mesh_gpu_instancing (then required),
  whose three float accessors TRANSLATION, ROTATION (unit quaternions) and SCALE hold one entry
  per instance, laid out like vertex attributes (4-byte aligned rows): one draw call a kind.

A chunk with instances but no terrain has a chunk node without a mesh.

Output is deterministic: keys are sorted, no timestamps; ``asset.generator`` names the project
and ``GENERATOR_VERSION`` only, so bytes change exactly when the generator version does.
"""

from __future__ import annotations

import dataclasses
import json
import math
import struct
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from worldgen.errors import InvalidArgumentType, InvalidArgumentValue
from worldgen.formats import meshopt_codec
from worldgen.mesh import GRID_CLEARANCE, Mesh
from worldgen.version import GENERATOR_VERSION

GENERATOR = f"worldgen (generator {GENERATOR_VERSION})"
QUANTIZATION_EXTENSION = "KHR_mesh_quantization"
MESHOPT_EXTENSION = "EXT_meshopt_compression"
INSTANCING_EXTENSION = "EXT_mesh_gpu_instancing"
COMPRESSIONS = ("none", "meshopt")
"""Values of ``compression``: none, or EXT_meshopt_compression (which implies quantization)."""
INSTANCINGS = ("nodes", "gpu")
"""Values of ``instancing``: a node per instance, or EXT_mesh_gpu_instancing."""

POSITION_STEP = GRID_CLEARANCE
"""Grid units per step of a quantised position: 1/512, the mesher's clearance from grid
points, so no quantized vertex lands on a grid point. A power of two keeps dequantised
positions exact; 1/1024 would overflow uint16 at N = 64 (64 * 1024 = 65,536), 1/512 fits
chunks up to N = 127 and is finer than anyone sees (2 mm for 1 m voxels). A level-of-detail
chunk counts half steps, twice as many: :func:`position_step` is the step of each chunk
size."""


def position_step(chunk_size: int) -> float:
    """Grid units per step of a quantized position in chunks of ``chunk_size``.

    :data:`POSITION_STEP`, doubled until a level-of-detail chunk's half steps fit uint16: a
    LOD chunk counts ``2 * N / step`` half steps along an axis (``0..N`` cells, both ends
    included), so N = 16 and 32 keep 1/512 (32,768 counts at N = 32), and N = 64 takes 1/256
    (the same 32,768), at every level and in plain chunks alike, so that quantized
    neighbours of every level pair still join exactly. There a vertex may round onto a grid
    point (its clearance is 1/512): a triangle may then have no area, which nothing draws.
    """
    step = POSITION_STEP
    while 2 * chunk_size / step > np.iinfo(np.uint16).max:
        step *= 2
    return step


OPAQUE_WHITE = (1.0, 1.0, 1.0, 1.0)
"""glTF's default ``baseColorFactor``: a material with it leaves the factor out."""
NORMAL_SCALE = 127  # normalised int8: -127..127 maps to -1..1

GLB_MAGIC = 0x46546C67  # "glTF"
GLB_VERSION = 2
CHUNK_JSON = 0x4E4F534A  # "JSON"
CHUNK_BIN = 0x004E4942  # "BIN\0"
ALIGNMENT = 4  # chunks, buffer views and vertex elements start on 4-byte boundaries
UINT16_VERTEX_LIMIT = 65_536  # uint16 indices below this many vertices (65,535 stays unused)

# glTF enumerations
BYTE, UNSIGNED_BYTE, SHORT, UNSIGNED_SHORT, UNSIGNED_INT, FLOAT = 5120, 5121, 5122, 5123, 5125, 5126
ARRAY_BUFFER, ELEMENT_ARRAY_BUFFER = 34962, 34963
TRIANGLES = 4


@dataclasses.dataclass(frozen=True)
class Texture:
    """A PNG image that a material's ``baseColorTexture`` samples through ``sampler``.

    Exactly one of ``uri`` (an external image: a URI reference, relative to the GLB's own
    URL) and ``png`` (the image's bytes, embedded in the BIN chunk as a buffer view of
    buffer 0, never meshopt-compressed). Images are written once per distinct ``uri`` or
    ``png``, samplers once per distinct ``sampler`` (glTF sampler fields: filters, wraps).
    """

    uri: str | None = None
    png: bytes | None = None
    sampler: tuple[tuple[str, int], ...] = ()

    def __post_init__(self) -> None:
        if (self.uri is None) == (self.png is None):
            raise InvalidArgumentValue(
                "a texture has a uri or embedded png bytes, not both or neither",
                parameter="texture",
            )


@dataclasses.dataclass(frozen=True)
class Material:
    """A glTF metallic-roughness material.

    base_color : linear RGBA factors in 0..1 (glTF's ``baseColorFactor``, not sRGB).
    roughness : ``roughnessFactor``; metals are never written (``metallicFactor`` 0).
    transparent : ``alphaMode`` BLEND and double-sided (a water surface seen from below too).
    texture : the ``baseColorTexture`` (TEXCOORD_0), multiplied with ``base_color``.
    """

    name: str
    base_color: tuple[float, float, float, float]
    roughness: float
    transparent: bool = False
    texture: Texture | None = None

    def to_json(self, texture_index: int | None = None) -> dict[str, Any]:
        """The glTF ``materials`` entry (``texture_index``: its texture's, when it has one)."""
        pbr: dict[str, Any] = {"metallicFactor": 0.0, "roughnessFactor": self.roughness}
        if self.base_color != OPAQUE_WHITE:  # glTF's default, left out
            pbr["baseColorFactor"] = list(self.base_color)
        entry: dict[str, Any] = {"name": self.name, "pbrMetallicRoughness": pbr}
        if texture_index is not None:
            entry["pbrMetallicRoughness"]["baseColorTexture"] = {"index": texture_index}
        if self.transparent:
            entry.update(alphaMode="BLEND", doubleSided=True)
        return entry


@dataclasses.dataclass(frozen=True)
class Part:
    """``triangles`` consecutive triangles of a group, drawn with ``material``: one primitive."""

    material: Material | None
    triangles: int


@dataclasses.dataclass(frozen=True)
class Group:
    """One vertex set with its parts; the parts' triangle counts add up to the mesh's.

    ``morph`` : (T, V, 3) float32 or None: T morph targets, each a POSITION displacement of
    every vertex (same units as the positions); every primitive of the group gets them.
    ``normals`` : whether NORMAL is written; without it a glTF client computes flat normals,
    exact for the axis-aligned faces of block meshes.
    ``scalars`` : application-specific attributes after the mesh's, each a name (starting
    with ``_``) and (V,) uint8 values, written as unsigned byte SCALAR (4-byte rows).
    """

    mesh: Mesh
    parts: tuple[Part, ...]
    morph: npt.NDArray[np.float32] | None = None
    normals: bool = True
    scalars: tuple[tuple[str, npt.NDArray[np.uint8]], ...] = ()

    def __post_init__(self) -> None:
        if sum(part.triangles for part in self.parts) != self.mesh.triangle_count:
            raise InvalidArgumentValue(
                f"the parts hold {sum(p.triangles for p in self.parts)} triangles, the mesh "
                f"{self.mesh.triangle_count}",
                parameter="parts",
            )
        morph = self.morph
        if morph is not None and (
            morph.dtype != np.float32
            or morph.ndim != 3
            or morph.shape[1:] != (self.mesh.vertex_count, 3)
        ):
            raise InvalidArgumentValue(
                f"morph must be (T, {self.mesh.vertex_count}, 3) float32, got "
                f"{morph.shape} {morph.dtype}",
                parameter="morph",
            )

    @classmethod
    def whole(cls, mesh: Mesh, material: Material | None = None) -> Group:
        """All of ``mesh`` as one part."""
        return cls(mesh, (Part(material, mesh.triangle_count),))


@dataclasses.dataclass(frozen=True)
class LodPart:
    """One named mesh of a level-of-detail chunk (:func:`encode_lod_glb`): a child node.

    fine_plane : (axis, coordinate) or None: the face plane (axis 0, 1, 2 for x, y, z; the
        coordinate in the positions' units) that a transition part shares with the finer
        chunks: quantized, its vertices on that plane round to the finer level's step (see
        :func:`encode_lod_glb`). Such a part carries no morph targets.
    """

    name: str
    groups: Sequence[Group]
    fine_plane: tuple[int, float] | None = None


@dataclasses.dataclass(frozen=True)
class Instances:
    """One mesh drawn at many places (EXT_mesh_gpu_instancing): a node of its own.

    group : the mesh (float positions, in its own units) and its parts.
    translation : (n, 3) float32 per instance, relative to the chunk origin.
    rotation : (n, 4) float32 unit quaternions (x, y, z, w). scale : (n, 3) float32.
    """

    name: str
    group: Group
    translation: npt.NDArray[np.float32]
    rotation: npt.NDArray[np.float32]
    scale: npt.NDArray[np.float32]


def encode_glb(
    content: Mesh | Sequence[Group],
    origin: Sequence[float],
    quantize: bool = False,
    compression: str = "none",
    instances: Sequence[Instances] = (),
    instancing: str = "nodes",
    step: float = POSITION_STEP,
) -> bytes:
    """Encode a mesh, or groups of parts with materials, as GLB bytes placed at ``origin``.

    Parameters
    ----------
    content : Mesh or sequence of Group
        Chunk-local positions (grid units), unit normals, optional materials and colours. A
        bare Mesh is one group of one part without material.
    origin : sequence of 3 real numbers
        (x, y, z) of the chunk's first sample in world units: the node's translation.
    quantize : bool
        Write KHR_mesh_quantization: uint16 positions in steps of :data:`POSITION_STEP` with
        a node scale, and normalised int8 normals.
    compression : "none" or "meshopt"
        "meshopt" writes EXT_meshopt_compression over the quantized layout (whatever
        ``quantize`` says).
    instances : sequence of Instances
        Meshes drawn per instance: one root node each after the chunk's, placed at
        ``origin``, its mesh never quantized.
    instancing : "nodes" or "gpu"
        How ``instances`` are drawn: a child node per instance (plain glTF), or
        EXT_mesh_gpu_instancing (required then).
    step : float
        Grid units per quantized step: :func:`position_step` of the chunk size.

    Returns
    -------
    bytes
        A glTF 2.0 binary file.
    """
    groups = [Group.whole(content)] if isinstance(content, Mesh) else list(content)
    grid = _Grid(step, lod=False)
    return _encode(
        [LodPart("", groups)], origin, quantize, compression, grid, (), instances, instancing
    )


def encode_lod_glb(
    parts: Sequence[LodPart],
    origin: Sequence[float],
    spacing: int,
    targets: Sequence[tuple[str, tuple[int, float]]],
    quantize: bool = False,
    compression: str = "none",
    step: float = POSITION_STEP,
) -> bytes:
    """Encode the named parts of one level-of-detail chunk, some with the same morph targets.

    The scene's one root node ``chunk`` holds the translation ``origin`` (and the quantization
    scale) and has one child node per part with triangles, in the given order, named as given
    (``body``, ``transition-x``, ...). A part's groups all carry ``morph`` with one target per
    name of ``target_names`` (its mesh then lists them in ``extras.targetNames``, default
    ``weights`` 0), or none do (a mesh without targets).

    ``targets`` are the (name, face plane) of each morph target: the displacement for the
    finer neighbour on that face, and the plane it shares with that neighbour.

    Positions are in blocks (chunk-local, ``0..N * spacing``). Quantized, they are counts of
    half the chunk's step ``spacing * step`` (``step``: :func:`position_step` of the chunk
    size, so that the ``2 * N / step`` half steps fit uint16), rounded so that every level
    meets its neighbours' quantized vertices exactly:

    - to whole steps (even counts), what a neighbour of the same level or a coarser one's
      transition part rounds them to, except
    - a transition vertex on its ``fine_plane``, and a body vertex displaced by a target that
      lies on that target's plane after the displacement: to half steps, the finer level's
      own step (``2**(k-1) * step``), which the finer chunks round theirs to.

    Morph displacements are signed int16 counts: the rounded displaced position less the
    rounded position.
    """
    for part in parts:
        counts = {0 if g.morph is None else len(g.morph) for g in part.groups}
        allowed = {0} if part.fine_plane is not None else {0, len(targets)}
        if counts - allowed or len(counts) > 1:
            raise InvalidArgumentValue(
                f"the groups of {part.name} need {len(targets)} morph targets each, or "
                f"none (a part with a fine plane: none), got {sorted(counts)}",
                parameter="morph",
            )
    grid = _Grid(step * _check_spacing(spacing) / 2, lod=True)
    return _encode(parts, origin, quantize, compression, grid, tuple(targets))


@dataclasses.dataclass(frozen=True)
class _Grid:
    """How quantized positions are counted: in ``unit``s; for a LOD chunk (``lod``), ``unit``
    is half the chunk's step and positions round to whole steps except on a fine plane."""

    unit: float
    lod: bool

    def counts(
        self, positions: npt.NDArray[np.float64], plane: tuple[int, float] | None
    ) -> npt.NDArray[np.float64]:
        """(V, 3) integral float64 counts of ``unit`` for (V, 3) ``positions``; with a
        ``plane``, those of the points on it to the nearest unit."""
        if not self.lod:
            return np.rint(positions / self.unit)
        whole = 2 * np.rint(positions / (2 * self.unit))
        if plane is None:
            return whole
        axis, coordinate = plane
        on_plane = (positions[:, axis] == coordinate)[:, None]
        return np.where(on_plane, np.rint(positions / self.unit), whole)


def _check_spacing(spacing: object) -> int:
    if isinstance(spacing, bool) or not isinstance(spacing, int) or spacing < 1:
        raise InvalidArgumentValue(
            f"spacing must be a positive int, got {spacing!r}", parameter="spacing"
        )
    if spacing & (spacing - 1):
        raise InvalidArgumentValue(
            f"spacing must be a power of two (quantized positions stay exact), got {spacing}",
            parameter="spacing",
        )
    return spacing


def _encode(
    parts: Sequence[LodPart],
    origin: Sequence[float],
    quantize: bool,
    compression: str,
    grid: _Grid,
    targets: tuple[tuple[str, tuple[int, float]], ...],
    instances: Sequence[Instances] = (),
    instancing: str = "nodes",
) -> bytes:
    """The GLB of ``parts``: one node with the one unnamed mesh (``encode_glb``: one part
    named ""), or a root ``chunk`` node with a child per named part (``encode_lod_glb``)."""
    translation = _as_origin(origin)
    if compression not in COMPRESSIONS:
        raise InvalidArgumentValue(
            f"compression must be one of {', '.join(COMPRESSIONS)}, got {compression!r}",
            parameter="compression",
        )
    if instancing not in INSTANCINGS:
        raise InvalidArgumentValue(
            f"instancing must be one of {', '.join(INSTANCINGS)}, got {instancing!r}",
            parameter="instancing",
        )
    meshopt = compression == "meshopt"
    quantize = quantize or meshopt
    named = any(part.name for part in parts)
    kept = [
        dataclasses.replace(part, groups=[g for g in part.groups if not g.mesh.is_empty])
        for part in parts
    ]
    kept = [part for part in kept if part.groups]
    node: dict[str, Any] = {"translation": translation}
    document: dict[str, Any] = {
        "asset": {"generator": GENERATOR, "version": "2.0"},
        "nodes": [node],
        "scene": 0,
        "scenes": [{"nodes": [0]}],
    }
    if named:
        node["name"] = "chunk"
    instances = [i for i in instances if len(i.translation)]
    if not kept and not instances:
        return _glb(document, b"")
    extensions = (
        [INSTANCING_EXTENSION] * (bool(instances) and instancing == "gpu")
        + [QUANTIZATION_EXTENSION] * quantize
        + [MESHOPT_EXTENSION] * meshopt
    )
    if extensions:
        document["extensionsRequired"] = extensions
        document["extensionsUsed"] = extensions
    if quantize:
        node["scale"] = [grid.unit] * 3
    writer = _BufferWriter(meshopt)
    materials: list[Material] = []
    document["meshes"] = []
    for lod_part in kept:
        primitives = []
        for group in lod_part.groups:
            quantized = (
                _quantized_positions(group.mesh.positions, grid, lod_part.fine_plane)
                if quantize
                else None
            )
            attributes = _write_attributes(writer, group, quantized)
            planes = [plane for _, plane in targets]
            accessors = _write_targets(writer, group, grid if quantize else None, planes)
            first_accessor = writer.indices(
                group.mesh.indices, group.mesh.vertex_count, group.parts
            )
            primitives += _primitives(group, attributes, first_accessor, accessors, materials)
        mesh_json: dict[str, Any] = {"primitives": primitives}
        if targets and lod_part.groups[0].morph is not None:
            mesh_json["weights"] = [0.0] * len(targets)
            mesh_json["extras"] = {"targetNames": [name for name, _ in targets]}
        if not named:
            node["mesh"] = len(document["meshes"])
        else:
            mesh_json["name"] = lod_part.name
            node.setdefault("children", []).append(len(document["nodes"]))
            document["nodes"].append({"mesh": len(document["meshes"]), "name": lod_part.name})
        document["meshes"].append(mesh_json)
    for instanced in instances:
        _write_instances(document, writer, instanced, translation, materials, instancing)
    if materials:
        document["materials"] = _materials_json(document, writer, materials)
    document["accessors"] = writer.accessors
    document["bufferViews"] = writer.buffer_views
    binary = b"".join(writer.blobs)
    document["buffers"] = [{"byteLength": len(binary)}]
    if meshopt:
        document["buffers"].append(
            {"byteLength": writer.offset, "extensions": {MESHOPT_EXTENSION: {"fallback": True}}}
        )
    return _glb(document, binary)


def _materials_json(
    document: dict[str, Any], writer: _BufferWriter, materials: list[Material]
) -> list[dict[str, Any]]:
    """The ``materials`` entries; their textures' ``images``, ``samplers`` and ``textures``
    go into ``document`` (each distinct one once, in order of first use), embedded images
    into the BIN chunk."""
    images: list[str | bytes] = []
    samplers: list[tuple[tuple[str, int], ...]] = []
    textures: list[tuple[int, int]] = []
    entries = []
    for material in materials:
        texture = material.texture
        if texture is None:
            entries.append(material.to_json())
            continue
        source = texture.uri if texture.uri is not None else texture.png
        assert source is not None
        if source not in images:
            images.append(source)
        if texture.sampler not in samplers:
            samplers.append(texture.sampler)
        pair = (images.index(source), samplers.index(texture.sampler))
        if pair not in textures:
            textures.append(pair)
        entries.append(material.to_json(textures.index(pair)))
    if images:
        document["images"] = [
            {"uri": source}
            if isinstance(source, str)
            else {"bufferView": writer.image(source), "mimeType": "image/png"}
            for source in images
        ]
        document["samplers"] = [dict(sampler) for sampler in samplers]
        document["textures"] = [{"sampler": s, "source": i} for i, s in textures]
    return entries


def _write_instances(
    document: dict[str, Any],
    writer: _BufferWriter,
    instanced: Instances,
    translation: list[int | float],
    materials: list[Material],
    instancing: str,
) -> None:
    """Add the mesh of ``instanced`` and a root node drawing it at every instance: through a
    child node each (``nodes``) or EXT_mesh_gpu_instancing's accessors (``gpu``)."""
    group = instanced.group
    attributes = _write_attributes(writer, group, None)
    first_accessor = writer.indices(group.mesh.indices, group.mesh.vertex_count, group.parts)
    mesh = len(document["meshes"])
    document["meshes"].append(
        {"primitives": _primitives(group, attributes, first_accessor, [], materials)}
    )
    root: dict[str, Any] = {"name": instanced.name, "translation": translation}
    if instancing == "gpu":
        root["mesh"] = mesh
        root["extensions"] = {
            INSTANCING_EXTENSION: {
                "attributes": {
                    "TRANSLATION": writer.vertices(instanced.translation, FLOAT, "VEC3"),
                    "ROTATION": writer.vertices(instanced.rotation, FLOAT, "VEC4"),
                    "SCALE": writer.vertices(instanced.scale, FLOAT, "VEC3"),
                }
            }
        }
    else:
        first_child = len(document["nodes"]) + 1
        root["children"] = list(range(first_child, first_child + len(instanced.translation)))
    document["scenes"][0]["nodes"].append(len(document["nodes"]))
    document["nodes"].append(root)
    if instancing == "nodes":
        for place, turn, scale in zip(
            instanced.translation, instanced.rotation, instanced.scale, strict=True
        ):
            document["nodes"].append(
                {
                    "mesh": mesh,
                    "translation": [_json_number(v) for v in place],
                    "rotation": [_json_number(v) for v in turn],
                    "scale": [_json_number(v) for v in scale],
                }
            )


def _write_targets(
    writer: _BufferWriter,
    group: Group,
    grid: _Grid | None,
    planes: Sequence[tuple[int, float]],
) -> list[dict[str, int]]:
    """Add the group's morph targets (POSITION displacements; quantized on ``grid``, each
    target's displaced points rounded finely on its plane); return the primitives'
    ``targets`` (empty without morph)."""
    if group.morph is None:
        return []
    accessors = []
    positions = group.mesh.positions.astype(np.float64)
    base = None if grid is None else grid.counts(positions, None)
    for displacement, plane in zip(group.morph, planes, strict=True):
        if grid is None or base is None:
            accessor = writer.sparse(displacement, FLOAT)  # (never under meshopt)
        else:
            steps = grid.counts(positions + displacement, plane) - base
            if steps.size and np.abs(steps).max() > np.iinfo(np.int16).max:
                raise InvalidArgumentValue(
                    f"quantized displacements must stay within {np.iinfo(np.int16).max} "
                    f"steps of {grid.unit}, got {np.abs(steps).max()}",
                    parameter="morph",
                )
            values = steps.astype(np.int16)
            if writer.meshopt:  # zero rows cost the vertex codec next to nothing: dense
                accessor = writer.vertices(values, SHORT, "VEC3", with_bounds=True)
            else:
                accessor = writer.sparse(values, SHORT)
        accessors.append({"POSITION": accessor})
    return accessors


def _primitives(
    group: Group,
    attributes: dict[str, int],
    first_accessor: int,
    targets: list[dict[str, int]],
    materials: list[Material],
) -> list[dict[str, Any]]:
    """The primitives of a group's parts with triangles (``materials`` grows)."""
    primitives = []
    for number, part in enumerate(p for p in group.parts if p.triangles):
        primitive: dict[str, Any] = {
            "attributes": attributes,
            "indices": first_accessor + number,
            "mode": TRIANGLES,
        }
        if targets:
            primitive["targets"] = targets
        if part.material is not None:
            if part.material not in materials:
                materials.append(part.material)
            primitive["material"] = materials.index(part.material)
        primitives.append(primitive)
    return primitives


def _write_attributes(
    writer: _BufferWriter, group: Group, quantized: npt.NDArray[np.uint16] | None
) -> dict[str, int]:
    """Add the vertex attributes of ``group`` (its positions ``quantized``, when given);
    return the primitive's ``attributes``."""
    mesh = group.mesh
    if quantized is not None:
        attributes = {
            "POSITION": writer.vertices(quantized, UNSIGNED_SHORT, "VEC3", with_bounds=True)
        }
        if group.normals:
            attributes["NORMAL"] = writer.normals(mesh.normals)
    else:
        attributes = {"POSITION": writer.vertices(mesh.positions, FLOAT, "VEC3", with_bounds=True)}
        if group.normals:
            attributes["NORMAL"] = writer.vertices(mesh.normals, FLOAT, "VEC3")
    if mesh.colors is not None:
        attributes["COLOR_0"] = writer.vertices(mesh.colors, UNSIGNED_BYTE, "VEC4", normalized=True)
    if mesh.uvs is not None:
        uvs = _whole_uvs(mesh.uvs) if quantized is not None else None
        attributes["TEXCOORD_0"] = (
            writer.vertices(mesh.uvs, FLOAT, "VEC2")
            if uvs is None
            else writer.vertices(uvs, SHORT, "VEC2")
        )
    if mesh.materials is not None:
        attributes["_MATERIAL"] = writer.vertices(mesh.materials[:, None], UNSIGNED_BYTE, "SCALAR")
    for name, values in group.scalars:
        attributes[name] = writer.vertices(values[:, None], UNSIGNED_BYTE, "SCALAR")
    return attributes


class _BufferWriter:
    """Collects buffer views (one per attribute) and accessors for one binary buffer.

    With ``meshopt``, ``blobs`` hold the compressed views and ``offset`` counts the fallback
    buffer's (uncompressed) bytes, where the views' own offsets point.
    """

    def __init__(self, meshopt: bool) -> None:
        self.meshopt = meshopt
        self.accessors: list[dict[str, Any]] = []
        self.buffer_views: list[dict[str, Any]] = []
        self.blobs: list[bytes] = []
        self.offset = 0
        self.compressed_offset = 0

    def vertices(
        self,
        values: npt.NDArray[Any],
        component_type: int,
        kind: str,
        *,
        normalized: bool = False,
        with_bounds: bool = False,
    ) -> int:
        """Add a (V, C) vertex attribute, each element padded to 4 bytes; return its accessor."""
        count, width = values.shape
        element = values.dtype.itemsize * width
        stride = -(-element // ALIGNMENT) * ALIGNMENT
        rows = np.zeros((count, stride), dtype=np.uint8)
        rows[:, :element] = np.ascontiguousarray(values).view(np.uint8).reshape(count, -1)
        accessor: dict[str, Any] = {"componentType": component_type, "count": count, "type": kind}
        if normalized:
            accessor["normalized"] = True
        if with_bounds:
            accessor["min"], accessor["max"] = _bounds(values)
        return self._add_vertices(rows, accessor)

    def normals(self, normals: npt.NDArray[np.float32]) -> int:
        """Add (V, 3) unit normals as normalised int8 (octahedral-filtered under meshopt)."""
        accessor = {"componentType": BYTE, "count": len(normals), "type": "VEC3"}
        accessor["normalized"] = True
        if self.meshopt:
            rows = meshopt_codec.octahedral_normals(normals)
            return self._add_vertices(rows, accessor, "OCTAHEDRAL")
        rows = np.zeros((len(normals), ALIGNMENT), dtype=np.int8)
        rows[:, :3] = _quantized_normals(normals)
        return self._add_vertices(rows.view(np.uint8), accessor)

    def indices(
        self, triangles: npt.NDArray[np.uint32], vertex_count: int, parts: Sequence[Part]
    ) -> int:
        """Add the (F, 3) triangles as one view, uint16 when they fit, and one accessor per
        non-empty part; return the first part's accessor."""
        small = vertex_count < UINT16_VERTEX_LIMIT
        values = triangles.astype(np.uint16) if small else triangles
        view: dict[str, Any] = {"target": ELEMENT_ARRAY_BUFFER}
        if self.meshopt:
            encoded = meshopt_codec.encode_triangles(values)
            self._compressed(view, encoded, values.itemsize, values.size, "TRIANGLES")
        self._view(values.tobytes(), view)
        first = len(self.accessors)
        start = 0
        for part in parts:
            if part.triangles:
                accessor = {
                    "bufferView": len(self.buffer_views) - 1,
                    "byteOffset": start * 3 * values.itemsize,
                    "componentType": UNSIGNED_SHORT if small else UNSIGNED_INT,
                    "count": part.triangles * 3,
                    "type": "SCALAR",
                }
                self.accessors.append(accessor)
            start += part.triangles
        return first

    def sparse(
        self,
        values: npt.NDArray[np.float32] | npt.NDArray[np.int16],
        component_type: int,
    ) -> int:
        """Add (V, 3) POSITION displacements as a sparse accessor over zeros (not under
        meshopt): only the rows that are not all zero, their indices (uint16 below 65,536
        vertices, else uint32) then their values, each a tightly packed view (no rows: no
        view at all); return the accessor."""
        low, high = _bounds(values)
        accessor: dict[str, Any] = {
            "componentType": component_type,
            "count": len(values),
            "type": "VEC3",
            "min": low,
            "max": high,
        }
        moved = np.flatnonzero(values.any(axis=1))
        if len(moved):
            small = len(values) < UINT16_VERTEX_LIMIT
            indices = moved.astype(np.uint16 if small else np.uint32)
            accessor["sparse"] = {
                "count": len(moved),
                "indices": {
                    "bufferView": self._view(indices.tobytes(), {}),
                    "componentType": UNSIGNED_SHORT if small else UNSIGNED_INT,
                },
                "values": {"bufferView": self._view(values[moved].tobytes(), {})},
            }
        self.accessors.append(accessor)
        return len(self.accessors) - 1

    def _add_vertices(
        self, rows: npt.NDArray[np.uint8], accessor: dict[str, Any], filter_name: str = "NONE"
    ) -> int:
        """Add (V, stride) rows as a vertex buffer view read by ``accessor``."""
        count, stride = rows.shape
        view: dict[str, Any] = {"byteStride": stride, "target": ARRAY_BUFFER}
        if self.meshopt:
            encoded = meshopt_codec.encode_attributes(rows)
            self._compressed(view, encoded, stride, count, "ATTRIBUTES", filter_name)
        accessor["bufferView"] = self._view(rows.tobytes(), view)
        self.accessors.append(accessor)
        return len(self.accessors) - 1

    def _compressed(
        self,
        view: dict[str, Any],
        encoded: bytes,
        stride: int,
        count: int,
        mode: str,
        filter_name: str = "NONE",
    ) -> None:
        """Put ``encoded`` into the BIN chunk and describe it in ``view``'s extension."""
        extension: dict[str, Any] = {
            "buffer": 0,
            "byteOffset": self.compressed_offset,
            "byteLength": len(encoded),
            "byteStride": stride,
            "count": count,
            "mode": mode,
        }
        if filter_name != "NONE":
            extension["filter"] = filter_name
        view["extensions"] = {MESHOPT_EXTENSION: extension}
        padding = -len(encoded) % ALIGNMENT
        self.blobs.append(encoded + b"\0" * padding)
        self.compressed_offset += len(encoded) + padding

    def image(self, data: bytes) -> int:
        """Add an embedded image as a buffer view of buffer 0 (under meshopt too: images are
        not meshopt data); return the view's index."""
        if not self.meshopt:
            return self._view(data, {})
        padding = -len(data) % ALIGNMENT
        self.buffer_views.append(
            {"buffer": 0, "byteOffset": self.compressed_offset, "byteLength": len(data)}
        )
        self.blobs.append(data + b"\0" * padding)
        self.compressed_offset += len(data) + padding
        return len(self.buffer_views) - 1

    def _view(self, data: bytes, view: dict[str, Any]) -> int:
        """Append ``data`` as a new buffer view (padded to 4 bytes); return its index.

        Under meshopt the data only sizes the fallback buffer: the BIN chunk holds it
        compressed (see :meth:`_compressed`).
        """
        view.update(buffer=1 if self.meshopt else 0, byteOffset=self.offset, byteLength=len(data))
        padding = -len(data) % ALIGNMENT
        if not self.meshopt:
            self.blobs.append(data + b"\0" * padding)
        self.offset += len(data) + padding
        self.buffer_views.append(view)
        return len(self.buffer_views) - 1


def _glb(document: dict[str, Any], binary: bytes) -> bytes:
    """Assemble header, JSON chunk (space-padded) and BIN chunk (zero-padded, if any)."""
    text = json.dumps(document, separators=(",", ":"), sort_keys=True).encode()
    text += b" " * (-len(text) % ALIGNMENT)
    chunks = [struct.pack("<II", len(text), CHUNK_JSON), text]
    if binary:
        binary += b"\0" * (-len(binary) % ALIGNMENT)
        chunks += [struct.pack("<II", len(binary), CHUNK_BIN), binary]
    body = b"".join(chunks)
    return struct.pack("<III", GLB_MAGIC, GLB_VERSION, 12 + len(body)) + body


def _quantized_positions(
    positions: npt.NDArray[np.float32], grid: _Grid, plane: tuple[int, float] | None
) -> npt.NDArray[np.uint16]:
    """(V, 3) uint16 counts of ``grid`` for ``positions``, or raise if one does not fit."""
    steps = grid.counts(positions.astype(np.float64), plane)
    step = grid.unit
    if steps.size and (steps.min() < 0 or steps.max() > np.iinfo(np.uint16).max):
        raise InvalidArgumentValue(
            f"quantized positions must lie in [0, {np.iinfo(np.uint16).max * step}] "
            f"units, got [{positions.min()}, {positions.max()}]",
            parameter="mesh",
        )
    return steps.astype(np.uint16)


def _whole_uvs(uvs: npt.NDArray[np.float32]) -> npt.NDArray[np.int16] | None:
    """(V, 2) int16 of texture coordinates that are all whole numbers in int16's range (block
    meshes' are: whole blocks), else None. KHR_mesh_quantization lets TEXCOORD_0 be
    non-normalised shorts: the same values, in half the bytes."""
    limits = np.iinfo(np.int16)
    if not (
        np.all(uvs == np.round(uvs))
        and uvs.min(initial=0) >= limits.min
        and uvs.max(initial=0) <= limits.max
    ):
        return None
    return uvs.astype(np.int16)


def _quantized_normals(normals: npt.NDArray[np.float32]) -> npt.NDArray[np.int8]:
    """(V, 3) normalised int8 normals."""
    return np.rint(normals * NORMAL_SCALE).astype(np.int8)


def _bounds(values: npt.NDArray[Any]) -> tuple[list[int | float], list[int | float]]:
    """Per-component min and max of (V, C) ``values`` (V >= 1) as JSON numbers.

    Reduced over a (C, V) copy: numpy reduces a (V, 3) array along axis 0 some 15x slower
    than three contiguous rows (55-85 us against 4 for 2,000 rows), and a LOD chunk's GLB
    takes about 40 such bounds."""
    rows = np.ascontiguousarray(values.T)
    return (
        [_json_number(v) for v in rows.min(axis=1)],
        [_json_number(v) for v in rows.max(axis=1)],
    )


def _json_number(value: np.generic) -> int | float:
    """A numpy scalar as the JSON number of exactly its value."""
    return int(value) if isinstance(value, np.integer) else float(value)


def _as_origin(origin: Sequence[float]) -> list[int | float]:
    """``origin`` as three finite JSON numbers (ints stay ints), or raise."""
    values = list(origin)
    if len(values) != 3:
        raise InvalidArgumentValue(
            f"origin must have 3 coordinates (x, y, z), got {len(values)}", parameter="origin"
        )
    result: list[int | float] = []
    for value in values:
        if isinstance(value, bool | np.bool_) or not isinstance(value, int | float | np.number):
            raise InvalidArgumentType(
                f"origin coordinates must be real numbers, got {type(value).__name__}",
                parameter="origin",
            )
        number = int(value) if isinstance(value, int | np.integer) else float(value)
        if not math.isfinite(number):
            raise InvalidArgumentValue("origin must be finite", parameter="origin")
        result.append(number)
    return result
