"""GLB of level-of-detail chunks: named body and transition nodes, six morph targets on the body,
Khronos glTF-Validator clean in the plain, quantized and meshopt layouts, decoded back by
pygltflib and three.js; LOD 0 unchanged.

The surface here is built by hand (a few triangles with known displacements), so every decoded
value has a reference; ``test_real_lod_chunks_validate`` runs the real chunks too.
"""

from __future__ import annotations

import dataclasses
import json
import struct
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import meshopt
import numpy as np
import numpy.typing as npt
import pygltflib
import pytest
import scipy.spatial
from gltf_validator import decode_with_three, validate
from transvoxel_support import Part, Report, box_boundary, check_union, ring_layout

from worldgen import World
from worldgen.errors import InvalidArgumentValue
from worldgen.formats import chunk_mesh, gltf
from worldgen.formats.chunk import encode_chunk, get_format
from worldgen.mesh import SURFACE_HEIGHT, LodMesh, Mesh
from worldgen.terrain import Chunk, materials
from worldgen.terrain import world as world_module
from worldgen.terrain.lod import FACES, MAX_LOD

SEED = 42
SEA_LEVEL = 0
"""default's sea level (the hand surface's chunk is in that world)."""
LOD = 2
SPACING = 2**LOD
SIDE = 32 * SPACING  # blocks on a side of a LOD-2 chunk
VARIANTS = {"plain": (False, "none"), "quantized": (True, "none"), "meshopt": (False, "meshopt")}
TRANSITION_NAMES = [
    "transition-x",
    "transition+x",
    "transition-y",
    "transition+y",
    "transition-z",
    "transition+z",
]


def _mesh(positions: list[list[float]], triangles: list[list[int]], material: int) -> Mesh:
    count = len(positions)
    normals = np.zeros((count, 3), np.float32)
    normals[:, 1] = 1.0
    return Mesh(
        positions=np.array(positions, np.float32),
        normals=normals,
        indices=np.array(triangles, np.uint32),
        materials=np.full(count, material, np.uint8),
    )


def hand_surface() -> LodMesh:
    """A flat square at y = 40 blocks over the chunk, in two materials; its vertices on the -x
    face move 1.5 blocks inward under target ``-x`` and its +z corner vertex 0.75 up under
    ``+z``. A transition strip on -x (in the slab x in [0, 1.5]); the other faces have no
    transition triangles."""
    body = _mesh(
        [[0, 40, 0], [SIDE, 40, 0], [SIDE, 40, SIDE], [0, 40, SIDE], [SIDE / 2, 40, SIDE / 2]],
        [[0, 4, 1], [1, 4, 2], [2, 4, 3], [3, 4, 0]],
        materials.GRASS,
    )
    assert body.materials is not None
    body = dataclasses.replace(
        body,
        materials=np.array(
            [materials.GRASS] * 2 + [materials.STONE, materials.GRASS, materials.STONE], np.uint8
        ),
    )
    body_morph = np.zeros((6, body.vertex_count, 3), np.float32)
    body_morph[FACES.index("-x"), [0, 3], 0] = 1.5
    body_morph[FACES.index("+z"), 2, 1] = 0.75
    strip = _mesh(
        [[0, 40, 0], [1.5, 40, 0], [0, 40, SIDE / 2], [1.5, 40, SIDE], [0, 40, SIDE]],
        [[0, 2, 1], [1, 2, 3], [2, 4, 3]],
        materials.SAND,
    )
    empty = dataclasses.replace(Mesh.empty(), materials=np.zeros(0, np.uint8))
    transitions = tuple(strip if face == "-x" else empty for face in FACES)
    return LodMesh(body, body_morph, transitions)


@pytest.fixture(scope="module")
def chunk() -> Chunk:
    """A LOD-2 chunk high in the sky (no water, no terrain: the hand surface is all there is)."""
    return World(SEED).chunk(0, 1, 0, lod=LOD)


def hand_glb(chunk: Chunk, variant: str) -> bytes:
    quantize, compression = VARIANTS[variant]
    content = chunk_mesh.lod_groups(chunk, hand_surface(), sea_level=SEA_LEVEL)
    targets = chunk_mesh.lod_targets(chunk)
    return gltf.encode_lod_glb(content, chunk.origin, SPACING, targets, quantize, compression)


def glb_json(glb: bytes) -> dict[str, Any]:
    length, kind = struct.unpack_from("<II", glb, 12)
    assert kind == gltf.CHUNK_JSON
    document: dict[str, Any] = json.loads(glb[20 : 20 + length])
    return document


_DTYPES = {
    gltf.FLOAT: np.float32,
    gltf.SHORT: np.int16,
    gltf.UNSIGNED_SHORT: np.uint16,
    gltf.UNSIGNED_INT: np.uint32,
}


def _view_bytes(document: pygltflib.GLTF2, index: int) -> bytes:
    view = document.bufferViews[index]
    return document.binary_blob()[view.byteOffset : view.byteOffset + view.byteLength]


def accessor_values(document: pygltflib.GLTF2, index: int) -> npt.NDArray[np.float64]:
    """(count, 3) float64 values of a VEC3 accessor of a plain or quantized GLB: strided, or
    sparse over zeros (as the LOD morph targets outside meshopt are)."""
    accessor = document.accessors[index]
    dtype = np.dtype(_DTYPES[accessor.componentType])
    if accessor.bufferView is None:
        values = np.zeros((accessor.count, 3), np.float64)
        sparse = accessor.sparse
        if sparse is not None:
            where = np.frombuffer(
                _view_bytes(document, sparse.indices.bufferView),
                _DTYPES[sparse.indices.componentType],
                sparse.count,
            )
            moved = np.frombuffer(_view_bytes(document, sparse.values.bufferView), dtype)
            values[where] = moved[: 3 * sparse.count].reshape(-1, 3)
        return values
    view = document.bufferViews[accessor.bufferView]
    blob = _view_bytes(document, accessor.bufferView)
    rows = np.frombuffer(blob, np.uint8).reshape(accessor.count, view.byteStride)
    strided = np.ascontiguousarray(rows[:, : 3 * dtype.itemsize]).view(dtype)
    return strided.reshape(accessor.count, 3).astype(np.float64)


@pytest.fixture(scope="module")
def files(chunk: Chunk, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The hand surface in every variant, and real LOD chunks (surface and sky) in each."""
    folder = tmp_path_factory.mktemp("lod-glb")
    world = World(SEED)
    surface = world.chunk(0, 0, 0, lod=1)
    real = {
        "surface": (surface, FACES),
        "sky": (world.chunk(0, 1, 0, lod=3), FACES),
        "surface -y,+x": (surface, ("+x", "-y")),
        "surface none": (surface, ()),
    }
    paths = {}
    for variant, (quantize, compression) in VARIANTS.items():
        paths[f"hand {variant}"] = folder / f"hand-{variant}.glb"
        paths[f"hand {variant}"].write_bytes(hand_glb(chunk, variant))
        for name, (real_chunk, faces) in real.items():
            path = folder / f"{name.replace(' ', '-')}-{variant}.glb"
            encoded = encode_chunk(
                world,
                real_chunk,
                get_format("glb"),
                quantize=quantize,
                compression=compression,
                faces=faces,
            )
            path.write_bytes(encoded.data)
            paths[f"{name} {variant}"] = path
    return paths


@pytest.fixture(scope="module")
def reports(files: dict[str, Path]) -> dict[str, dict[str, Any]]:
    return dict(zip(files, validate(list(files.values())), strict=True))


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("content", ["hand", "surface", "sky", "surface -y,+x", "surface none"])
def test_validator_reports_no_errors_or_warnings(
    reports: dict[str, dict[str, Any]], content: str, variant: str
) -> None:
    report = reports[f"{content} {variant}"]
    problems = [m for m in report["messages"] if m["severity"] in ("error", "warning")]
    assert (report["errors"], report["warnings"], problems) == (0, 0, [])


@pytest.mark.parametrize("variant", VARIANTS)
def test_nodes_are_the_body_and_the_non_empty_transitions(chunk: Chunk, variant: str) -> None:
    document = glb_json(hand_glb(chunk, variant))
    root, *children = document["nodes"]
    assert document["scenes"] == [{"nodes": [0]}]
    assert root["name"] == "chunk"
    assert root["translation"] == list(chunk.origin) == [0, SIDE, 0]
    assert "mesh" not in root
    quantized = variant != "plain"
    # Quantized: counts of half the level's step (the finer level's step, where levels meet).
    assert root.get("scale") == ([SPACING * gltf.POSITION_STEP / 2] * 3 if quantized else None)
    assert [document["nodes"][i]["name"] for i in root["children"]] == ["body", "transition-x"]
    assert [c["name"] for c in children] == ["body", "transition-x"]
    body, strip = (document["meshes"][child["mesh"]] for child in children)
    assert (body["name"], strip["name"]) == ("body", "transition-x")
    assert all("targets" not in primitive for primitive in strip["primitives"])
    assert "extras" not in strip
    assert "weights" not in strip
    for mesh in [body]:
        assert mesh["extras"] == {"targetNames": list(FACES)}
        assert mesh["weights"] == [0.0] * 6
        for primitive in mesh["primitives"]:
            assert len(primitive["targets"]) == 6
            for target in primitive["targets"]:
                accessor = document["accessors"][target["POSITION"]]
                assert accessor["componentType"] == (gltf.SHORT if quantized else gltf.FLOAT)
                # Sparse over zeros (only moved vertices stored) but under meshopt, dense.
                assert ("sparse" in accessor or "bufferView" not in accessor) == (
                    variant != "meshopt"
                )
                assert "min" in accessor
                assert "max" in accessor
    names = [
        [document["materials"][p["material"]]["name"] for p in m["primitives"]]
        for m in document["meshes"]
    ]
    assert names == [["stone", "grass"], ["sand"]]  # by material id


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("faces", [("+x", "-y"), ("-z",), ()])
def test_faces_keep_their_own_targets_and_transitions(variant: str, faces: tuple[str, ...]) -> None:
    """A GLB asked for with ``faces`` is the full GLB with only those faces' morph targets and
    transition nodes: the body's vertices and triangles, those targets and those transition
    parts decode to the same values."""
    world = World(SEED)
    chunk = world.chunk(0, 0, 0, lod=1)
    quantize, compression = VARIANTS[variant]
    fmt = get_format("glb")
    full = _load(encode_chunk(world, chunk, fmt, quantize=quantize, compression=compression).data)
    some = _load(
        encode_chunk(
            world, chunk, fmt, quantize=quantize, compression=compression, faces=faces
        ).data
    )

    def meshes(document: pygltflib.GLTF2) -> dict[str, Any]:
        return {
            node.name: document.meshes[node.mesh]
            for node in document.nodes
            if node.mesh is not None
        }

    full_meshes, some_meshes = meshes(full), meshes(some)
    wanted = {"body", *(chunk_mesh.transition_node(face) for face in faces)}
    assert set(some_meshes) == wanted & set(full_meshes)
    for name, mesh in some_meshes.items():
        reference = full_meshes[name]
        assert len(mesh.primitives) == len(reference.primitives)
        names = (mesh.extras or {}).get("targetNames", [])
        assert names == (list(faces) if name == "body" else [])
        assert (mesh.weights or []) == [0.0] * len(names)
        reference_names = (reference.extras or {}).get("targetNames", [])
        for primitive, expected in zip(mesh.primitives, reference.primitives, strict=True):
            np.testing.assert_array_equal(
                accessor_values(some, primitive.attributes.POSITION),
                accessor_values(full, expected.attributes.POSITION),
            )
            np.testing.assert_array_equal(
                _indices(some, primitive.indices), _indices(full, expected.indices)
            )
            assert len(primitive.targets or []) == len(names)
            for face, target in zip(names, primitive.targets or [], strict=True):
                own = expected.targets[reference_names.index(face)]["POSITION"]
                np.testing.assert_array_equal(
                    accessor_values(some, target["POSITION"]), accessor_values(full, own)
                )


def test_faces_compute_only_their_own_planes() -> None:
    # A fresh chunk asked for one face's transition part computes that face plane only.
    world_module.clear_lod_caches()
    chunk = World(SEED).chunk(0, 0, 0, lod=1)
    surface = chunk_mesh.lod_surface(chunk, ("+x",))
    assert len(world_module._PLANES) == 1
    full = chunk_mesh.lod_surface(chunk)
    assert len(world_module._PLANES) == len(FACES)
    for face, (mesh, reference) in enumerate(
        zip(surface.transitions, full.transitions, strict=True)
    ):
        if FACES[face] == "+x":
            np.testing.assert_array_equal(mesh.positions, reference.positions)
            np.testing.assert_array_equal(mesh.indices, reference.indices)
        else:
            assert mesh.is_empty
    np.testing.assert_array_equal(surface.body.positions, full.body.positions)
    np.testing.assert_array_equal(surface.body_shifts, full.body_shifts)


@pytest.mark.parametrize("variant", VARIANTS)
def test_the_sea_lies_where_level_0_has_it_at_every_level(variant: str) -> None:
    """The water plane of every level is LOD 0's (the top water block, y = sea_level - 1), in
    the decoded GLB: not the top water sample's, s blocks down at level k (a step at every
    ring and a sunken far sea)."""
    world = World(SEED)
    quantize, compression = VARIANTS[variant]
    heights = set()
    # Not level 6: its samples 64 blocks apart find the sea floor above y = -64 here.
    for lod in range(MAX_LOD):
        span = world.chunk_size << lod
        at_sea = (
            chunk
            for cx in range(-1, -9, -1)
            if chunk_mesh.water_mesh(
                chunk := world.chunk(cx, (SEA_LEVEL - 1) // span, 0, lod=lod)
            ).vertex_count
        )
        glb = encode_chunk(
            world, next(at_sea), get_format("glb"), quantize=quantize, compression=compression
        ).data
        document = _load(glb)
        root = document.nodes[0]
        scale = root.scale[0] if root.scale else 1.0
        water = [
            accessor_values(document, primitive.attributes.POSITION)[
                np.unique(_indices(document, primitive.indices))
            ]
            for mesh in document.meshes
            for primitive in mesh.primitives
            if document.materials[primitive.material].name == "water"
        ]
        assert water, f"no sea in the level-{lod} chunk"
        ys = root.translation[1] + scale * np.concatenate(water)[:, 1]
        heights.update(np.round(ys, 6).tolist())
    assert heights == {SEA_LEVEL - 1 + SURFACE_HEIGHT}


def test_transition_node_names_are_stable() -> None:
    assert [chunk_mesh.transition_node(face) for face in FACES] == TRANSITION_NAMES
    assert chunk_mesh.BODY_NODE == "body"


def _decoded(document: pygltflib.GLTF2, mesh_index: int) -> tuple[Any, list[Any]]:
    """(positions, [displacement per target]) of a mesh's first primitive, in blocks."""
    scale = document.nodes[0].scale[0] if document.nodes[0].scale else 1.0
    primitive = document.meshes[mesh_index].primitives[0]
    positions = accessor_values(document, primitive.attributes.POSITION) * scale
    targets = [accessor_values(document, t["POSITION"]) * scale for t in primitive.targets or []]
    return positions, targets


@pytest.mark.parametrize("variant", ["plain", "quantized"])
def test_morph_targets_decode_to_the_displacements(chunk: Chunk, variant: str) -> None:
    document = pygltflib.GLTF2.load_from_bytes(hand_glb(chunk, variant))
    step = SPACING * gltf.POSITION_STEP if variant == "quantized" else 0.0
    surface = hand_surface()
    no_targets = np.zeros((0, surface.transitions[0].vertex_count, 3), np.float32)
    for mesh_index, (mesh, morph) in enumerate(
        [(surface.body, surface.body_shifts), (surface.transitions[0], no_targets)]
    ):
        positions, targets = _decoded(document, mesh_index)
        assert len(targets) == len(morph)
        # Vertices are reordered: match them by position (all distinct in the hand surface).
        order = [int(np.argmin(np.abs(mesh.positions - p).sum(axis=1))) for p in positions]
        assert sorted(order) == list(range(mesh.vertex_count))
        np.testing.assert_allclose(positions, mesh.positions[order], atol=step / 2)
        for face, decoded in enumerate(targets):
            moved = positions + decoded
            np.testing.assert_allclose(moved, (mesh.positions + morph[face])[order], atol=step / 2)
            if step:  # displaced positions land on the step grid, as a vertex there would
                np.testing.assert_array_equal(np.rint(moved / step) * step, moved)


def test_three_js_sees_nodes_targets_and_displacements(
    files: dict[str, Path], chunk: Chunk
) -> None:
    variants = list(VARIANTS)
    decoded = decode_with_three([files[f"hand {v}"] for v in variants])
    surface = hand_surface()
    for variant, result in zip(variants, decoded, strict=True):
        tolerance = 1e-6 if variant == "plain" else SPACING * gltf.POSITION_STEP
        meshes = result["meshes"]
        assert [m["node"] for m in meshes] == ["body", "body", "transition-x"], variant
        assert [m["targetNames"] for m in meshes] == [list(FACES)] * 2 + [[]]
        # The -x target moves the body's two -x vertices 1.5 blocks in +x, nothing else.
        body = meshes[0]
        positions = np.array(body["positions"]).reshape(-1, 3) - chunk.origin
        shift = np.array(body["morphPositions"][FACES.index("-x")]).reshape(-1, 3)
        on_face = np.isclose(positions[:, 0], 0.0, atol=tolerance)
        assert on_face.sum() == 2
        np.testing.assert_allclose(shift[on_face], [[1.5, 0, 0]] * 2, atol=tolerance)
        np.testing.assert_allclose(shift[~on_face], 0.0, atol=tolerance)
        # The +z target lifts the body's +x+z corner 0.75.
        lift = np.array(body["morphPositions"][FACES.index("+z")]).reshape(-1, 3)
        corner = np.isclose(positions, [SIDE, 40, SIDE], atol=tolerance).all(axis=1)
        np.testing.assert_allclose(lift[corner], [[0, 0.75, 0]], atol=tolerance)
        np.testing.assert_allclose(lift[~corner], 0.0, atol=tolerance)
        strip = meshes[2]
        assert strip["morphPositions"] == []
        assert len(strip["positions"]) == 3 * surface.transitions[0].vertex_count


def test_lod_0_glb_has_no_targets_and_no_names() -> None:
    world = World(SEED)
    chunk = world.chunk(0, 0, 0)
    data = encode_chunk(world, chunk, get_format("glb")).data
    assert data == gltf.encode_glb(chunk_mesh.chunk_groups(chunk, chunk.mesh()), chunk.origin)
    document = glb_json(data)
    assert [set(node) for node in document["nodes"]] == [{"mesh", "translation"}]
    assert all("targets" not in p for m in document["meshes"] for p in m["primitives"])


def test_every_group_needs_one_target_per_name(chunk: Chunk) -> None:
    content = chunk_mesh.lod_groups(chunk, hand_surface(), sea_level=SEA_LEVEL)
    with pytest.raises(InvalidArgumentValue, match="12 morph targets each, or none"):
        gltf.encode_lod_glb(content, chunk.origin, SPACING, chunk_mesh.lod_targets(chunk) * 2)
    with pytest.raises(InvalidArgumentValue, match="power of two"):
        gltf.encode_lod_glb(content, chunk.origin, 3, chunk_mesh.lod_targets(chunk))


def test_json_lists_level_spacing_and_parts() -> None:
    world = World(SEED)
    chunk = world.chunk(0, 0, 0, lod=1)
    document = json.loads(encode_chunk(world, chunk, get_format("json")).data)
    assert (document["lod"], document["spacing"]) == (1, 2)
    assert set(document["parts"]) <= {"body", *TRANSITION_NAMES}
    assert document["parts"]["body"] == document["primitives"]
    glb = glb_json(encode_chunk(world, chunk, get_format("glb")).data)
    for mesh in glb["meshes"]:
        counts: dict[str, int] = {}
        for primitive in mesh["primitives"]:
            name = glb["materials"][primitive["material"]]["name"]
            counts[name] = (
                counts.get(name, 0) + glb["accessors"][primitive["indices"]]["count"] // 3
            )
        assert document["parts"][mesh["name"]] == counts


@pytest.mark.parametrize("lod", [1, 2, 3])
def test_transition_parts_have_no_air_or_water_material(lod: int) -> None:
    # The mesher gives every transition vertex a solid sample's material (a finer solid sample
    # in a coarse voxel of air takes its nearest solid coarse sample's), so no primitive of
    # the GLB is air, and water only in the body (the open water surface).
    world = World(SEED)
    chunk = world.chunk(0, -1, 0, lod=lod)
    surface = chunk_mesh.lod_surface(chunk)
    assert any(t.triangle_count for t in surface.transitions)
    for part in surface.transitions:
        assert part.materials is not None
        assert not np.isin(part.materials, [materials.AIR, materials.WATER]).any()
    document = glb_json(encode_chunk(world, chunk, get_format("glb")).data)
    for mesh in document["meshes"]:
        names = {document["materials"][p["material"]]["name"] for p in mesh["primitives"]}
        assert "air" not in names
        if mesh["name"] != chunk_mesh.BODY_NODE:
            assert "water" not in names


# --- seams across levels, through the GLB bytes ---------------------------------------------

PLAIN_WELD = 1e-3
"""Blocks within which the plain layout's vertices are welded: its float32 local positions of
the two levels agree only to float32 rounding (~2^-20 of the chunk's extent, ~1e-4 blocks at
level 2, as the mesher's own seam tests allow). The quantized layouts are welded exactly."""


def _world_triangles(glb: bytes, finer_faces: Sequence[str] = ()) -> npt.NDArray[np.float64]:
    """(F, 3, 3) world positions of a GLB's ground triangles as a client following the rule
    draws them when the neighbours on ``finer_faces`` are one level finer: those faces' morph
    weights 1, their transition nodes shown, the other transition nodes hidden."""
    document = _load(glb)
    root = document.nodes[0]
    translation = np.array(root.translation, np.float64)
    scale = root.scale[0] if root.scale else 1.0
    if root.mesh is not None:
        nodes = [root]
    else:
        shown = {"body", *(chunk_mesh.transition_node(face) for face in finer_faces)}
        nodes = [document.nodes[i] for i in root.children or []]
        nodes = [node for node in nodes if node.name in shown]
    triangles = []
    for node in nodes:
        mesh = document.meshes[node.mesh]
        names = (mesh.extras or {}).get("targetNames", [])
        for primitive in mesh.primitives:
            if document.materials[primitive.material].name == "water":
                continue
            positions = accessor_values(document, primitive.attributes.POSITION)
            for face in finer_faces:
                if primitive.targets:
                    target = primitive.targets[names.index(face)]["POSITION"]
                    positions = positions + accessor_values(document, target)
            indices = _indices(document, primitive.indices)
            triangles.append((translation + scale * positions)[indices])
    return np.concatenate(triangles) if triangles else np.zeros((0, 3, 3))


def _load(glb: bytes) -> pygltflib.GLTF2:
    """The GLB as pygltflib reads it; under EXT_meshopt_compression with the fallback buffer's
    views decoded by meshoptimizer into the binary blob (where the views point)."""
    document = pygltflib.GLTF2.load_from_bytes(glb)
    if gltf.MESHOPT_EXTENSION not in (document.extensionsUsed or []):
        return document
    packed = document.binary_blob()
    blob = bytearray(document.buffers[1].byteLength)
    for view in document.bufferViews:
        extension = view.extensions[gltf.MESHOPT_EXTENSION]
        data = packed[extension["byteOffset"] : extension["byteOffset"] + extension["byteLength"]]
        count, stride = extension["count"], extension["byteStride"]
        if extension["mode"] == "TRIANGLES":
            decoded = meshopt.decode_index_buffer(data, count, stride).astype(f"<u{stride}")
        else:
            decoded = meshopt.decode_vertex_buffer(data, count, stride, extension.get("filter"))
        raw = np.ascontiguousarray(decoded).tobytes()
        blob[view.byteOffset : view.byteOffset + len(raw)] = raw
    document.set_binary_blob(bytes(blob))
    return document


def _indices(document: pygltflib.GLTF2, index: int) -> npt.NDArray[np.int64]:
    accessor = document.accessors[index]
    view = document.bufferViews[accessor.bufferView]
    dtype = np.uint16 if accessor.componentType == gltf.UNSIGNED_SHORT else np.uint32
    start = view.byteOffset + (accessor.byteOffset or 0)
    values = np.frombuffer(document.binary_blob(), dtype, accessor.count, start)
    return values.astype(np.int64).reshape(-1, 3)


def _weld(points: npt.NDArray[np.float64], tolerance: float) -> npt.NDArray[np.int64]:
    """(P,) vertex ids: points closer than ``tolerance`` (transitively) share one; with a
    tolerance of 0 only equal points do."""
    if tolerance == 0:
        _, ids = np.unique(points, axis=0, return_inverse=True)
        return ids.reshape(-1).astype(np.int64)
    parent = np.arange(len(points))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = int(parent[i])
        return i

    for i, j in scipy.spatial.cKDTree(points).query_pairs(tolerance):
        parent[root(i)] = root(j)
    return np.array([root(i) for i in range(len(points))], np.int64)


def _open_edges(
    triangles: npt.NDArray[np.float64],
    tolerance: float,
    box: tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]],
) -> list[tuple[Any, Any, int]]:
    """Edges of the union (vertices welded within ``tolerance``) used by other than two
    triangles, but for those used once on the outside of ``box`` ((low, high) corners in
    blocks): where chunks left out of the union would join. Triangles with two corners welded
    together are left out (zero-area slivers of the mesher, not of the encoding)."""
    points = triangles.reshape(-1, 3)
    ids = _weld(points, tolerance).reshape(-1, 3)
    counts: dict[tuple[int, int], int] = {}
    for corners in ids.tolist():
        if len(set(corners)) < 3:
            continue
        for a, b in ((0, 1), (1, 2), (2, 0)):
            edge = (min(corners[a], corners[b]), max(corners[a], corners[b]))
            counts[edge] = counts.get(edge, 0) + 1
    first = {int(i): points[n] for n, i in enumerate(ids.reshape(-1))}
    low, high = box
    bad = []
    for (a, b), count in counts.items():
        pa, pb = first[a], first[b]
        outside = any(
            abs(pa[axis] - plane) <= tolerance and abs(pb[axis] - plane) <= tolerance
            for axis in range(3)
            for plane in (low[axis], high[axis])
        )
        if count != 2 and not (count == 1 and outside):
            bad.append((pa, pb, count))
    return bad


SEAMS = [  # (coarse LOD-k chunk, k, the face whose neighbours are level k - 1)
    ((1, 0, -4), 1, "-x"),
    ((0, 0, -2), 2, "+x"),
    ((0, 0, -1), 1, "-z"),
]


@pytest.mark.parametrize("asked", ["every face", "the finer face"])
@pytest.mark.parametrize("variant", ["plain", "quantized", "meshopt"])
@pytest.mark.parametrize(("coords", "lod", "face"), SEAMS)
def test_glbs_of_two_levels_join_without_cracks(
    coords: tuple[int, int, int], lod: int, face: str, variant: str, asked: str
) -> None:
    """The coarse chunk with the rule applied on ``face``, and the four finer chunks on that
    face, decoded from their GLBs: every edge is shared by exactly two triangles (but on the
    outside of the block they fill), in the plain layout and the quantized one (whose steps
    differ by level: the exactness comes from rounding where levels meet to the finer step),
    and under meshopt (decoded by meshoptimizer: the quantized values, losslessly); the
    coarse GLB with every face's parts, or only the finer face's (``faces``)."""
    world = World(SEED)
    quantize, compression = VARIANTS[variant]
    fmt = get_format("glb")
    coarse = world.chunk(*coords, lod=lod)
    axis = "xyz".index(face[1])
    side = 1 if face[0] == "+" else -1
    fine_coords: list[tuple[int, int, int]] = []
    for offset in np.ndindex(2, 2):
        fine = [2 * c for c in coords]
        others = [i for i in range(3) if i != axis]
        fine[others[0]] += offset[0]
        fine[others[1]] += offset[1]
        fine[axis] += 2 if side > 0 else -1
        fine_coords.append((fine[0], fine[1], fine[2]))
    faces = FACES if asked == "every face" else (face,)
    coarse_glb = encode_chunk(
        world, coarse, fmt, quantize=quantize, compression=compression, faces=faces
    ).data
    names = [node.get("name") for node in glb_json(coarse_glb)["nodes"]]
    assert chunk_mesh.transition_node(face) in names, "the seam must have surface"
    triangles = [_world_triangles(coarse_glb, [face])]
    for neighbour in fine_coords:
        chunk = world.chunk(*neighbour, lod=lod - 1)
        encoded = encode_chunk(world, chunk, fmt, quantize=quantize, compression=compression)
        triangles.append(_world_triangles(encoded.data))
    union = np.concatenate(triangles)
    assert any(len(t) for t in triangles[1:])
    n = coarse.size * coarse.spacing
    low = np.array(coarse.origin, np.float64)
    high = low + n
    if side > 0:
        high[axis] += n // 2
    else:
        low[axis] -= n // 2
    tolerance = PLAIN_WELD if variant == "plain" else 0.0
    assert _open_edges(union, tolerance, (low, high)) == []
    # Control: without the rule (weights 0, transition hidden) the check sees the cracks.
    ignored = np.concatenate([_world_triangles(coarse_glb), *triangles[1:]])
    assert _open_edges(ignored, tolerance, (low, high))


def test_vertices_no_triangle_uses_are_left_out(chunk: Chunk) -> None:
    # The mesher drops zero-area transition triangles and may keep their vertices.
    surface = hand_surface()
    strip = surface.transitions[0]
    assert strip.materials is not None
    extra = Mesh(
        positions=np.concatenate([strip.positions, [[0, 41, 3]]]).astype(np.float32),
        normals=np.concatenate([strip.normals, [[0, 1, 0]]]).astype(np.float32),
        indices=strip.indices,
        materials=np.concatenate([strip.materials, [materials.SAND]]).astype(np.uint8),
    )
    loose = dataclasses.replace(surface, transitions=(extra, *surface.transitions[1:]))
    parts = chunk_mesh.lod_groups(chunk, loose, sea_level=SEA_LEVEL)
    assert [p.name for p in parts] == ["body", "transition-x"]
    assert parts[1].groups[0].mesh.vertex_count == strip.vertex_count
    targets = chunk_mesh.lod_targets(chunk)
    packed = gltf.encode_lod_glb(parts, chunk.origin, SPACING, targets, compression="meshopt")
    assert packed[:4] == b"glTF"


# --- a mixed block of levels 0-1-2 as a client lays it out, through the GLB bytes ----------

RING_LOW = (-8 * 32, -4 * 32, -8 * 32)
"""Minimum corner (blocks) of the block: 4 x 4 LOD-2 columns one chunk high (y -128..0, where
seed 42 has its surface), their middle 2 x 2 LOD 1, whose middle 2 x 2 is LOD 0."""


@pytest.fixture(scope="module")
def ring_chunks() -> list[tuple[Chunk, list[str]]]:
    """Every chunk of the block with the faces whose neighbour is one level finer."""
    world = World(SEED)
    chunks = []
    for level, origin, finer in ring_layout(RING_LOW, world.chunk_size):
        extent = world.chunk_size * 2**level
        coords = (origin[0] // extent, origin[1] // extent, origin[2] // extent)
        chunks.append((world.chunk(*coords, lod=level), finer))
    return chunks


EXACT_WELD = 1e-6
"""Blocks within which the quantized (meshopt) layout is welded: below its finest step
(1/1024 block at LOD 0), so only equal points weld."""


def _union_report(soups: Sequence[npt.NDArray[np.float64]], tolerance: float) -> Report:
    """``check_union`` of (F, 3, 3) world triangles (points equal after decoding made one
    vertex first), open edges allowed on the block's outside only."""
    points = np.concatenate(soups).reshape(-1, 3)
    unique, inverse = np.unique(points, axis=0, return_inverse=True)
    union = Part(unique, inverse.reshape(-1, 3).astype(np.int64))
    extent = 32 * 4  # blocks on a side of a LOD-2 chunk
    high = (RING_LOW[0] + 4 * extent, RING_LOW[1] + extent, RING_LOW[2] + 4 * extent)
    return check_union([union], tolerance, box_boundary(RING_LOW, high, tolerance))


QUANTIZED_SPLIT = 4 * gltf.POSITION_STEP / 2
"""Blocks: the position unit of a LOD-2 chunk (half its step), the coarsest in the block."""


def _vertex_splits(open_edges: Sequence[tuple[Any, Any]], step: float) -> bool:
    """Whether every open edge has a twin among them whose ends each lie within ``step`` of
    its own (a vertex that two chunks quantized one unit apart, not a hole)."""

    def near(u: Any, v: Any) -> bool:
        return bool(np.abs(np.asarray(u) - np.asarray(v)).max() <= step)

    def twin(k: int) -> bool:
        a, b = open_edges[k]
        return any(
            (near(c, a) and near(d, b)) or (near(c, b) and near(d, a))
            for j, (c, d) in enumerate(open_edges)
            if j != k
        )

    return all(twin(k) for k in range(len(open_edges)))


@pytest.mark.parametrize("asked", ["every face", "the finer faces"])
@pytest.mark.parametrize("variant", ["plain", "meshopt"])
def test_mixed_block_of_levels_0_1_2_closes_through_glbs(
    ring_chunks: list[tuple[Chunk, list[str]]], variant: str, asked: str
) -> None:
    """The block's chunks (LOD 0, 1, 2 in nested square rings) encoded as the service encodes
    them, decoded (meshopt views by meshoptimizer), placed at their origins with the client
    rule (each face whose neighbour is one level finer: morph weight 1, transition node shown):
    in world coordinates no edge shared by more than two triangles or used twice in one
    direction, no zero-area triangle, and no open edge inside the block (plain, welded at
    :data:`PLAIN_WELD`). Control: the same GLBs without the rule (weights 0, transitions
    hidden) crack.

    Quantized (meshopt) the union is exact but for a few vertices that two chunks round one
    position unit apart (each shows as four open edges, two pairs of twins one unit apart):
    at a ring corner, where a coarse chunk's edge line on its finer face is shared with a
    chunk of its own level that has no finer face (the second rounds to its whole step, the
    first to the finer level's, as it must where fine and coarse crossings coincide), and
    where a transition front vertex and the finer chunk's, equal only to float32 rounding,
    straddle a rounding boundary. Both are limits of rounding each chunk on its own (a chunk
    cannot know its diagonal neighbour's level); the test pins them to such splits."""
    world = World(SEED)
    quantize, compression = VARIANTS[variant]
    fmt = get_format("glb")
    glbs = [
        encode_chunk(
            world,
            chunk,
            fmt,
            quantize=quantize,
            compression=compression,
            # A client that knows its rings asks for its finer faces' parts only (``faces``).
            faces=FACES
            if asked == "every face" or not chunk.lod
            else tuple(f for f in FACES if f in finer),
        ).data
        for chunk, finer in ring_chunks
    ]
    faces = [finer for _, finer in ring_chunks]
    assert {chunk.lod for chunk, _ in ring_chunks} == {0, 1, 2}
    # 8 of the 12 columns of each ring touch the finer middle (the 4 corners only diagonally):
    # 8 LOD-2 chunks and 8 x 2 LOD-1 chunks show transitions.
    assert sum(bool(finer) for finer in faces) == 8 + 2 * 8
    tolerance = PLAIN_WELD if variant == "plain" else EXACT_WELD
    drawn = [_world_triangles(glb, finer) for glb, finer in zip(glbs, faces, strict=True)]
    ignored = [_world_triangles(glb) for glb in glbs]
    transition_triangles = sum(map(len, drawn)) - sum(map(len, ignored))
    assert transition_triangles > 1000, "the rings' seams must cross the surface"
    report = _union_report(drawn, tolerance)
    assert report.triangles > 10000
    assert report.crowded_edges == 0
    assert report.misoriented_edges == 0
    assert report.zero_area == 0
    assert report.collapsed == 0
    if variant == "plain":
        assert report.open_edges == []
    else:
        assert len(report.open_edges) <= transition_triangles // 100
        assert _vertex_splits(report.open_edges, QUANTIZED_SPLIT)
    control = _union_report(ignored, tolerance).open_edges
    assert len(control) > 100
    assert not _vertex_splits(control, QUANTIZED_SPLIT)
