"""GLB encoding: Khronos glTF-Validator, trimesh and pygltflib load-back, layout, index types,
materials and parts, EXT_meshopt_compression."""

from __future__ import annotations

import dataclasses
import io
import json
import struct
from typing import Any

import meshopt
import numpy as np
import numpy.typing as npt
import pygltflib
import pytest
import trimesh
from gltf_validator import validate

from worldgen.errors import InvalidArgumentValue
from worldgen.formats.gltf import POSITION_STEP, Group, Material, Part, encode_glb
from worldgen.mesh import Mesh, marching_cubes
from worldgen.version import GENERATOR_VERSION

ORIGIN = (96, -32, -224)  # a chunk origin in world units, negative on two axes
UINT16_LIMIT = 65_536


def ball_mesh() -> Mesh:
    """A sphere of radius 6 with materials (by height) and colours."""
    axis = np.arange(16, dtype=np.float64) - 7.5
    density = 6.0 - np.sqrt(axis[:, None, None] ** 2 + axis[None, :, None] ** 2 + axis**2)
    heights = np.broadcast_to(np.arange(16, dtype=np.uint8)[:, None, None], density.shape)
    mesh = marching_cubes(density.astype(np.float32), materials=np.ascontiguousarray(heights))
    assert mesh.materials is not None
    shade = mesh.materials * 16
    colors = np.stack([shade, 255 - shade, mesh.materials, np.full_like(shade, 255)], axis=1)
    return dataclasses.replace(mesh, colors=colors.astype(np.uint8))


def index_boundary_mesh(vertex_count: int) -> Mesh:
    """``vertex_count`` vertices on a line of unit quads, every vertex used by a triangle."""
    strip = np.arange(vertex_count // 2 * 2, dtype=np.float32)
    positions = np.zeros((vertex_count, 3), dtype=np.float32)
    positions[: len(strip), 0] = strip // 2 / 64
    positions[: len(strip), 2] = strip % 2
    positions[len(strip) :] = [0.5, 1.0, 0.0]
    first = np.arange(0, len(strip) - 2, 2, dtype=np.uint32)
    triangles = np.concatenate(
        [np.stack([first, first + 1, first + 2], 1), np.stack([first + 1, first + 3, first + 2], 1)]
    )
    if vertex_count % 2:
        triangles = np.vstack([triangles, [[0, 2, vertex_count - 1]]]).astype(np.uint32)
    normals = np.tile(np.array([0, 1, 0], dtype=np.float32), (vertex_count, 1))
    return Mesh(positions, normals, triangles.astype(np.uint32))


def without_extras(mesh: Mesh) -> Mesh:
    """``mesh`` with no materials and no colours, as :func:`marching_cubes` returns by default."""
    return dataclasses.replace(mesh, materials=None, colors=None)


ROCK = Material("rock", (0.2, 0.2, 0.2, 1.0), 0.9)
SEA = Material("sea", (0.03, 0.1, 0.45, 0.7), 0.1, transparent=True)


def parted_ball() -> list[Group]:
    """The ball (no colours) as one vertex set: the lower half rock, the upper half sea."""
    mesh = dataclasses.replace(ball_mesh(), colors=None)
    upper = mesh.positions[mesh.indices].mean(axis=1)[:, 1] > 7.5
    order = np.argsort(upper, kind="stable")
    sorted_mesh = dataclasses.replace(mesh, indices=mesh.indices[order])
    lower = int((~upper).sum())
    return [Group(sorted_mesh, (Part(ROCK, lower), Part(SEA, mesh.triangle_count - lower)))]


Content = Mesh | list[Group]
VARIANTS: dict[str, tuple[Content, bool, str]] = {
    "plain": (ball_mesh(), False, "none"),
    "plain bare": (without_extras(ball_mesh()), False, "none"),
    "quantized": (ball_mesh(), True, "none"),
    "quantized bare": (without_extras(ball_mesh()), True, "none"),
    "meshopt": (ball_mesh(), True, "meshopt"),
    "meshopt bare": (without_extras(ball_mesh()), False, "meshopt"),
    "parts": (parted_ball(), False, "none"),
    "parts quantized": (parted_ball(), True, "none"),
    "parts meshopt": (parted_ball(), True, "meshopt"),
    "empty": (Mesh.empty(), False, "none"),
    "empty quantized": (Mesh.empty(), True, "none"),
    "empty meshopt": (Mesh.empty(), True, "meshopt"),
    "uint16 limit": (index_boundary_mesh(UINT16_LIMIT - 1), False, "none"),
    "uint32 from limit": (index_boundary_mesh(UINT16_LIMIT), False, "none"),
}


@pytest.fixture(scope="module")
def reports(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict[str, Any]]:
    """One validator run over every variant (Node starts once)."""
    folder = tmp_path_factory.mktemp("glb")
    files = {}
    for name, (content, quantize, compression) in VARIANTS.items():
        files[name] = folder / f"{name.replace(' ', '_')}.glb"
        files[name].write_bytes(encode_glb(content, ORIGIN, quantize, compression))
    return dict(zip(files, validate(list(files.values())), strict=True))


@pytest.mark.parametrize("variant", VARIANTS)
def test_validator_reports_no_errors_or_warnings(
    reports: dict[str, dict[str, Any]], variant: str
) -> None:
    report = reports[variant]
    problems = [m for m in report["messages"] if m["severity"] in ("error", "warning")]
    assert (report["errors"], report["warnings"], problems) == (0, 0, [])


def load_scene(glb: bytes) -> tuple[trimesh.Trimesh, npt.NDArray[np.float64]]:
    """The GLB's one geometry (unprocessed) and its node's 4x4 transform, through trimesh."""
    scene = trimesh.load(io.BytesIO(glb), file_type="glb", process=False)
    assert isinstance(scene, trimesh.Scene)
    (name,) = scene.graph.nodes_geometry
    transform, geometry = scene.graph[name]
    return scene.geometry[geometry], transform


@pytest.mark.parametrize("colors", [True, False])
def test_trimesh_reads_back_the_geometry(colors: bool) -> None:
    mesh = ball_mesh() if colors else without_extras(ball_mesh())
    loaded, transform = load_scene(encode_glb(mesh, ORIGIN))
    np.testing.assert_array_equal(transform[:3, 3], ORIGIN)
    np.testing.assert_array_equal(loaded.vertices, mesh.positions)
    np.testing.assert_array_equal(loaded.faces, mesh.indices)
    np.testing.assert_allclose(loaded.vertex_normals, mesh.normals, atol=1e-6)
    if colors:
        assert mesh.colors is not None
        assert isinstance(loaded.visual, trimesh.visual.ColorVisuals)
        np.testing.assert_array_equal(loaded.visual.vertex_colors, mesh.colors)


def accessor_data(gltf: pygltflib.GLTF2, index: int) -> npt.NDArray[Any]:
    """(count, components) array of one accessor, honouring the buffer view's stride."""
    accessor = gltf.accessors[index]
    view = gltf.bufferViews[accessor.bufferView]
    dtype = {5120: np.int8, 5121: np.uint8, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[accessor.type]
    item = np.dtype(dtype[accessor.componentType])
    stride = view.byteStride or item.itemsize * width
    blob = gltf.binary_blob()[view.byteOffset : view.byteOffset + view.byteLength]
    start = accessor.byteOffset or 0
    rows = np.frombuffer(blob, dtype=np.uint8)[start : start + accessor.count * stride]
    rows = rows.reshape(accessor.count, stride)[:, : item.itemsize * width]
    return np.ascontiguousarray(rows).view(item).reshape(accessor.count, width)


def test_quantized_round_trip() -> None:
    mesh = ball_mesh()
    gltf = pygltflib.GLTF2.load_from_bytes(encode_glb(mesh, ORIGIN, quantize=True))
    assert gltf.extensionsRequired == ["KHR_mesh_quantization"]
    assert gltf.extensionsUsed == ["KHR_mesh_quantization"]
    node = gltf.nodes[0]
    assert (node.translation, node.scale) == (list(ORIGIN), [POSITION_STEP] * 3)
    primitive = gltf.meshes[0].primitives[0]
    positions = accessor_data(gltf, primitive.attributes.POSITION) * node.scale[0]
    np.testing.assert_allclose(positions, mesh.positions, atol=POSITION_STEP / 2)
    normals = accessor_data(gltf, primitive.attributes.NORMAL) / 127
    np.testing.assert_allclose(normals, mesh.normals, atol=0.5 / 127)
    materials = accessor_data(gltf, primitive.attributes._MATERIAL)
    np.testing.assert_array_equal(materials[:, 0], mesh.materials)
    indices = accessor_data(gltf, primitive.indices).reshape(-1, 3)
    np.testing.assert_array_equal(indices, mesh.indices)


@pytest.mark.parametrize(
    ("vertex_count", "component_type"), [(UINT16_LIMIT - 1, 5123), (UINT16_LIMIT, 5125)]
)
def test_index_type_switches_at_65536_vertices(vertex_count: int, component_type: int) -> None:
    mesh = index_boundary_mesh(vertex_count)
    document = glb_json(encode_glb(mesh, ORIGIN))
    indices = document["accessors"][document["meshes"][0]["primitives"][0]["indices"]]
    assert indices["componentType"] == component_type
    assert indices["count"] == mesh.indices.size


def glb_json(glb: bytes) -> dict[str, Any]:
    """The JSON chunk of a GLB, parsed."""
    length, kind = struct.unpack_from("<II", glb, 12)
    assert kind == 0x4E4F534A
    document: dict[str, Any] = json.loads(glb[20 : 20 + length])
    return document


@pytest.mark.parametrize("quantize", [False, True])
def test_layout_is_padded_exact_and_deterministic(quantize: bool) -> None:
    glb = encode_glb(ball_mesh(), ORIGIN, quantize=quantize)
    assert glb == encode_glb(ball_mesh(), ORIGIN, quantize=quantize)
    magic, version, total = struct.unpack_from("<III", glb)
    assert (magic, version, total) == (0x46546C67, 2, len(glb))
    json_length = struct.unpack_from("<I", glb, 12)[0]
    text = glb[20 : 20 + json_length]
    assert json_length % 4 == 0
    assert text.rstrip(b" ").endswith(b"}")
    bin_length, bin_kind = struct.unpack_from("<II", glb, 20 + json_length)
    assert bin_kind == 0x004E4942
    assert 20 + json_length + 8 + bin_length == len(glb)
    document = glb_json(glb)
    assert document["buffers"] == [{"byteLength": bin_length}]
    assert all(view["byteOffset"] % 4 == 0 for view in document["bufferViews"])
    assert document["asset"]["generator"].endswith(f"(generator {GENERATOR_VERSION})")


def test_empty_mesh_is_a_node_without_mesh() -> None:
    glb = encode_glb(Mesh.empty(), ORIGIN)
    document = glb_json(glb)
    assert document["nodes"] == [{"translation": list(ORIGIN)}]
    assert "meshes" not in document
    assert len(glb) == 20 + struct.unpack_from("<I", glb, 12)[0]  # no BIN chunk


def test_positions_too_large_to_quantize_raise() -> None:
    mesh = index_boundary_mesh(4)
    far = dataclasses.replace(mesh, positions=mesh.positions + np.float32(200))
    with pytest.raises(InvalidArgumentValue, match="quantized"):
        encode_glb(far, ORIGIN, quantize=True)


def test_origin_needs_three_coordinates() -> None:
    with pytest.raises(InvalidArgumentValue, match="origin"):
        encode_glb(Mesh.empty(), (1, 2))


def test_only_expected_infos(reports: dict[str, dict[str, Any]]) -> None:
    """NODE_EMPTY for the meshless node of a sky chunk; under meshopt, the validator (which
    does not know EXT_meshopt_compression) calls it unsupported and its buffer unused."""
    codes = {name: {m["code"] for m in report["messages"]} for name, report in reports.items()}
    for name, found in codes.items():
        if name.startswith("empty"):
            assert found == {"NODE_EMPTY"}
        elif "meshopt" in name:
            assert found == {"UNSUPPORTED_EXTENSION", "UNUSED_OBJECT"}
        else:
            assert found == set()


def test_parts_are_primitives_sharing_one_vertex_set() -> None:
    groups = parted_ball()
    document = glb_json(encode_glb(groups, ORIGIN))
    rock, sea = document["meshes"][0]["primitives"]
    assert rock["attributes"] == sea["attributes"]
    assert set(rock["attributes"]) == {"POSITION", "NORMAL", "_MATERIAL"}
    assert document["materials"] == [ROCK.to_json(), SEA.to_json()]
    assert (rock["material"], sea["material"]) == (0, 1)
    assert document["materials"][1]["alphaMode"] == "BLEND"
    assert "alphaMode" not in document["materials"][0]  # OPAQUE, the default
    first, second = (document["accessors"][p["indices"]] for p in (rock, sea))
    assert first["bufferView"] == second["bufferView"]
    assert second["byteOffset"] == groups[0].parts[0].triangles * 3 * 2  # uint16
    assert first["count"] + second["count"] == groups[0].mesh.indices.size


@pytest.mark.parametrize("quantize", [False, True])
def test_trimesh_and_pygltflib_read_the_parts(quantize: bool) -> None:
    groups = parted_ball()
    glb = encode_glb(groups, ORIGIN, quantize=quantize)
    scene = trimesh.load(io.BytesIO(glb), file_type="glb", process=False)
    assert isinstance(scene, trimesh.Scene)
    faces = sorted(len(g.faces) for g in scene.geometry.values())
    assert faces == sorted(p.triangles for p in groups[0].parts)
    gltf = pygltflib.GLTF2.load_from_bytes(glb)
    assert [m.name for m in gltf.materials] == ["rock", "sea"]
    primitive = gltf.meshes[0].primitives[1]
    indices = accessor_data(gltf, primitive.indices).reshape(-1, 3)
    np.testing.assert_array_equal(indices, groups[0].mesh.indices[groups[0].parts[0].triangles :])


def views(glb: bytes) -> tuple[dict[str, Any], bytes]:
    """A GLB's JSON and its BIN chunk."""
    document = glb_json(glb)
    start = 20 + struct.unpack_from("<I", glb, 12)[0]
    return document, glb[start + 8 :]


@pytest.mark.parametrize("content", [ball_mesh(), parted_ball()], ids=["mesh", "parts"])
def test_meshopt_decodes_to_the_quantized_layout(content: Content) -> None:
    """Every compressed view, decoded by meshoptimizer, is the quantized GLB's view: bytes
    equal for positions and materials, normals within the octahedral filter's error,
    triangles equal up to the rotation the index codec may apply."""
    packed, packed_bin = views(encode_glb(content, ORIGIN, compression="meshopt"))
    plain, plain_bin = views(encode_glb(content, ORIGIN, quantize=True))
    assert packed["extensionsRequired"] == ["KHR_mesh_quantization", "EXT_meshopt_compression"]
    assert packed["buffers"][1]["extensions"] == {"EXT_meshopt_compression": {"fallback": True}}
    assert packed["buffers"][1]["byteLength"] == plain["buffers"][0]["byteLength"]
    assert packed["buffers"][0]["byteLength"] == len(packed_bin)
    for view, reference in zip(packed["bufferViews"], plain["bufferViews"], strict=True):
        extension = view["extensions"]["EXT_meshopt_compression"]
        assert (view["buffer"], extension["buffer"]) == (1, 0)
        assert (view["byteOffset"], view["byteLength"]) == (
            reference["byteOffset"],
            reference["byteLength"],
        )
        start = extension["byteOffset"]
        data = packed_bin[start : start + extension["byteLength"]]
        expected = plain_bin[view["byteOffset"] : view["byteOffset"] + view["byteLength"]]
        stride, count, mode = extension["byteStride"], extension["count"], extension["mode"]
        if mode == "TRIANGLES":
            assert data[0] == 0xE1  # index codec, version 1 (EXT reads versions 0 and 1)
            decoded = meshopt.decode_index_buffer(data, count, stride).astype(np.int64)
            wanted = np.frombuffer(expected, dtype=f"<u{stride}").astype(np.int64)
            assert sorted(map(tuple, np.sort(decoded.reshape(-1, 3), axis=1))) == sorted(
                map(tuple, np.sort(wanted.reshape(-1, 3), axis=1))
            )
            continue
        assert data[0] == 0xA0  # vertex codec, version 0: what EXT_meshopt_compression reads
        rows = meshopt.decode_vertex_buffer(data, count, stride, extension.get("filter"))
        if extension.get("filter") == "OCTAHEDRAL":
            normals = rows.view(np.int8)[:, :3] / 127
            reference_normals = np.frombuffer(expected, dtype=np.int8).reshape(count, 4)[:, :3]
            np.testing.assert_allclose(normals, reference_normals / 127, atol=0.03)
        else:
            assert rows.tobytes() == expected
