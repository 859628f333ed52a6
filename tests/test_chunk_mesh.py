"""Meshes of real terrain chunks: seams, materials, water, validity, the validator, three.js."""

from __future__ import annotations

import itertools
import json
from typing import Any

import numpy as np
import pytest
import trimesh
from gltf_validator import decode_with_three, validate

from worldgen import World
from worldgen.formats.chunk import encode_chunk, get_format
from worldgen.formats.chunk_mesh import MATERIALS, chunk_groups, water_mesh
from worldgen.formats.gltf import POSITION_STEP, encode_glb
from worldgen.terrain import materials

N = 32
FLOAT32_EXACT = 2**15  # below this |world coordinate|, float32 keeps one POSITION_STEP


@pytest.fixture(scope="module")
def world() -> World:
    # the first-wave world these chunks were chosen in (default is default@2: rivers, trees)
    return World(77, "default@1")


def _face_vertices(
    world: World, coords: tuple[int, int, int], axis: int, local: float
) -> dict[bytes, bytes]:
    """World position bytes -> normal and material bytes of the vertices on a chunk face.

    A vertex is on the face when its chunk-local coordinate on ``axis`` is exactly ``local``
    (0 or N): it then lies on an edge inside the face, which both neighbours mesh.
    """
    chunk = world.chunk(*coords)
    mesh = chunk.mesh()
    assert mesh.materials is not None
    on_face = mesh.positions[:, axis] == local
    # Translation by an integer origin is exact in float64 for these magnitudes.
    positions = mesh.positions[on_face].astype(np.float64) + np.array(chunk.origin, np.float64)
    return {
        p.tobytes(): n.tobytes() + bytes([m])
        for p, n, m in zip(positions, mesh.normals[on_face], mesh.materials[on_face], strict=True)
    }


SEAM_CHUNKS = [(0, -1, 0), (6, 0, 3), (2, -1, 4), (-1, -4, -1)]
"""Chunks whose three upper faces (+x, +y, +z) the surface crosses, each at 10 or more vertices:
near the origin, on a slope, a coast and deep underground (caves)."""
FACE_VERTICES = 10


@pytest.mark.parametrize("coords", SEAM_CHUNKS)
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_vertices_on_a_shared_face_coincide_bit_for_bit(
    world: World, coords: tuple[int, int, int], axis: int
) -> None:
    step = [0, 0, 0]
    step[axis] = 1
    neighbour = (coords[0] + step[0], coords[1] + step[1], coords[2] + step[2])
    mine = _face_vertices(world, coords, axis, float(N))
    theirs = _face_vertices(world, neighbour, axis, 0.0)
    assert len(mine) >= FACE_VERTICES  # the surface really crosses this face
    assert mine == theirs  # positions, normals and materials alike


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_eight_chunks_meeting_at_a_corner_agree_on_its_edges(world: World, axis: int) -> None:
    # The line through the corner point (0, 0, 0) along `axis` is shared by the four chunks
    # around it; each meshes the half of the line inside it, so the vertices on the line
    # agree between the chunks that hold the same half.
    others = [a for a in range(3) if a != axis]
    halves: dict[int, list[dict[bytes, bytes]]] = {-1: [], 0: []}
    for dx, dy, dz in itertools.product((-1, 0), repeat=3):
        offset = (dx, dy, dz)
        chunk_face = {}
        for p, a in _face_vertices(
            world, offset, others[0], 0.0 if offset[others[0]] == 0 else float(N)
        ).items():
            xyz = np.frombuffer(p, dtype=np.float64)
            if xyz[others[1]] == 0.0:
                chunk_face[p] = a
        halves[offset[axis]].append(chunk_face)
    for half in halves.values():
        assert half[0]  # the surface crosses the line in this half: there is something to compare
        assert all(vertices == half[0] for vertices in half)


def test_chunk_mesh_is_manifold_with_unit_outward_normals(world: World) -> None:
    chunk = world.chunk(0, 0, 0)
    mesh = chunk.mesh()
    assert mesh.triangle_count > 100
    edges = np.sort(mesh.indices[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert counts.max() <= 2
    assert np.allclose(np.linalg.norm(mesh.normals, axis=1), 1.0, atol=1e-5)
    # Outward: density decreases along the normal.
    probe = mesh.positions + 0.5 * mesh.normals + 1.0  # +1: density_halo index of local 0
    index = np.clip(np.rint(probe).astype(int), 0, chunk.density_halo.shape[0] - 1)
    outside = chunk.density_halo[index[:, 1], index[:, 2], index[:, 0]]
    assert (outside <= 0.5).mean() > 0.95


def test_vertex_materials_are_solid_and_coloured_from_the_palette(world: World) -> None:
    mesh = world.chunk(0, 0, 0).mesh()
    assert mesh.materials is not None
    assert mesh.colors is not None
    assert not np.isin(mesh.materials, [materials.AIR, materials.WATER]).any()
    assert np.array_equal(mesh.colors[:, :3], materials.COLOR_TABLE[mesh.materials])
    assert (mesh.colors[:, 3] == 255).all()
    assert len(np.unique(mesh.materials)) >= 2


def test_positions_are_chunk_local(world: World) -> None:
    mesh = world.chunk(6, 0, 3).mesh()
    assert mesh.positions.min() >= 0.0
    assert mesh.positions.max() <= N


@pytest.mark.parametrize(("preset", "coords"), [("default", (0, 8, 0)), ("flat", (3, -2, 1))])
def test_sky_and_rock_chunks_have_empty_meshes(preset: str, coords: tuple[int, int, int]) -> None:
    chunk = World(77, preset).chunk(*coords)
    assert chunk.uniform is not None
    mesh = chunk.mesh()
    assert mesh.is_empty
    assert mesh.materials is not None
    assert mesh.materials.shape == (0,)


TERRAIN_GLB_CHUNKS = [(0, 0, 0), (6, 0, 3), (0, 8, 0)]
"""Dry land, a slope and the sky (an empty mesh)."""


@pytest.fixture(scope="module")
def terrain_glbs(
    world: World, tmp_path_factory: pytest.TempPathFactory
) -> dict[tuple[tuple[int, int, int], bool], Any]:
    """The terrain mesh of each of ``TERRAIN_GLB_CHUNKS`` as a plain and a quantized GLB."""
    folder = tmp_path_factory.mktemp("terrain-glbs")
    paths = {}
    for index, coords in enumerate(TERRAIN_GLB_CHUNKS):
        chunk = world.chunk(*coords)
        for quantize in (False, True):
            path = folder / f"chunk{index}{'q' if quantize else ''}.glb"
            path.write_bytes(encode_glb(chunk.mesh(), chunk.origin, quantize=quantize))
            paths[coords, quantize] = path
    return paths


def test_terrain_glbs_pass_the_validator(
    terrain_glbs: dict[tuple[tuple[int, int, int], bool], Any],
) -> None:
    reports = validate(list(terrain_glbs.values()))
    assert len(reports) == len(terrain_glbs)
    for report in reports:
        assert (report["errors"], report["warnings"]) == (0, 0), report


@pytest.mark.parametrize("coords", [c for c in TERRAIN_GLB_CHUNKS if c != (0, 8, 0)])
def test_terrain_glbs_load_in_trimesh(
    world: World,
    terrain_glbs: dict[tuple[tuple[int, int, int], bool], Any],
    coords: tuple[int, int, int],
) -> None:
    # Apart from the validator: these checks need no Node, trimesh reads the GLB in Python.
    chunk = world.chunk(*coords)
    mesh = chunk.mesh()
    assert not mesh.is_empty
    scene: Any = trimesh.load(terrain_glbs[coords, False], file_type="glb")
    loaded = next(iter(scene.geometry.values()))
    assert len(loaded.faces) == mesh.triangle_count
    node_transform = scene.graph.get(scene.graph.nodes_geometry[0])[0]
    assert np.allclose(node_transform[:3, 3], chunk.origin)


def _world_block(
    world: World, corner: tuple[int, int, int], rounding: str, surface: str = "terrain"
) -> tuple[np.ndarray, np.ndarray]:
    """The 2x2x2 chunks from ``corner`` welded in world coordinates: (P, 3) points, (F, 3) ids.

    ``rounding`` says how a client turns chunk-local float32 positions into world points:
    ``float64`` (exact), ``float32`` (a GPU adding the node translation) or ``quantized``
    (KHR_mesh_quantization steps, then the translation). Equal points are one vertex.
    ``surface`` is ``terrain`` (marching cubes) or ``water`` (the open water surface).
    """
    points, triangles, offset = [], [], 0
    for step in itertools.product((0, 1), repeat=3):
        chunk = world.chunk(*(c + d for c, d in zip(corner, step, strict=True)))
        mesh = chunk.mesh() if surface == "terrain" else water_mesh(chunk)
        local = mesh.positions.astype(np.float64)
        if rounding == "quantized":
            local = np.rint(local / POSITION_STEP) * POSITION_STEP
        if rounding == "float32":
            assert max(map(abs, chunk.origin)) + N < FLOAT32_EXACT
            points.append((mesh.positions + np.array(chunk.origin, np.float32)).astype(float))
        else:
            points.append(local + np.array(chunk.origin, np.float64))
        triangles.append(mesh.indices.astype(np.int64) + offset)
        offset += mesh.vertex_count
    unique, inverse = np.unique(np.concatenate(points), axis=0, return_inverse=True)
    return unique, inverse.reshape(-1)[np.concatenate(triangles)]


@pytest.mark.parametrize(
    ("corner", "surface"),
    [
        ((0, -1, 0), "terrain"),
        ((2, -1, 3), "terrain"),
        ((5, -1, -6), "terrain"),
        ((-5, -2, -1), "water"),
    ],
)
@pytest.mark.parametrize("rounding", ["float64", "float32", "quantized"])
def test_welded_block_has_no_zero_area_or_over_shared_edges(
    world: World, corner: tuple[int, int, int], surface: str, rounding: str
) -> None:
    # Before the clearance, vertices a float32 step off a grid point merged with the point
    # in float32 world coordinates (dozens per block here) and after quantization (hundreds).
    points, triangles = _world_block(world, corner, rounding, surface)
    assert len(triangles) > 5_000
    corners = points[triangles]
    doubled_area = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    assert np.linalg.norm(doubled_area, axis=1).min() > 0
    edges = np.sort(triangles[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, uses = np.unique(edges, axis=0, return_counts=True)
    assert uses.max() == 2  # welded across the seams, and never more than two


# Chunks of World(77, "default@1") by content (sea level 0: water surfaces at y = -0.5).
CONTENT = {
    "terrain+water": (-4, -1, 0),  # a coast: stone, sand and the sea
    "water-only": (-200, -1, 157),  # open sea above a deep floor: no terrain mesh
    "terrain": (0, 0, 0),  # dry land
    "empty": (0, 8, 0),  # sky
}
GLB_VARIANTS = {"plain": (False, "none"), "quantized": (True, "none"), "meshopt": (True, "meshopt")}
INT8_TOLERANCE = 0.5 / 127 + 1e-6  # half a step of a normalised int8 component
OCTAHEDRAL_DEGREES = 1.5  # 8-bit octahedral normals (~1 degree) decoded to int8 (~0.4 degree)


def test_content_chunks_hold_what_their_names_say(world: World) -> None:
    terrain = world.chunk(*CONTENT["terrain+water"]).mesh()
    water = water_mesh(world.chunk(*CONTENT["terrain+water"]))
    assert terrain.triangle_count > 1000
    assert water.triangle_count > 1000
    only = world.chunk(*CONTENT["water-only"])
    assert only.mesh().is_empty
    assert not water_mesh(only).is_empty
    assert water_mesh(world.chunk(*CONTENT["terrain"])).is_empty
    assert water_mesh(world.chunk(*CONTENT["empty"])).is_empty


@pytest.fixture(scope="module")
def glb_files(world: World, tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], Any]:
    """Every content chunk in every GLB variant, written to files, with its chunk."""
    folder = tmp_path_factory.mktemp("chunks")
    files = {}
    for content, coords in CONTENT.items():
        chunk = world.chunk(*coords)
        for variant, (quantize, compression) in GLB_VARIANTS.items():
            body = encode_chunk(
                world, chunk, get_format("glb"), quantize=quantize, compression=compression
            ).data
            path = folder / f"{content}-{variant}.glb".replace("+", "_")
            path.write_bytes(body)
            files[content, variant] = path
    return files


def test_every_variant_passes_the_validator(glb_files: dict[tuple[str, str], Any]) -> None:
    reports = dict(zip(glb_files, validate(list(glb_files.values())), strict=True))
    for (content, variant), report in reports.items():
        assert (report["errors"], report["warnings"]) == (0, 0), report
        codes = {m["code"] for m in report["messages"]}
        expected = set()
        if content == "empty":
            expected = {"NODE_EMPTY"}
        elif variant == "meshopt":
            # The validator does not know EXT_meshopt_compression, so it reports the extension
            # as unsupported and the compressed buffer (read only through it) as unused.
            expected = {"UNSUPPORTED_EXTENSION", "UNUSED_OBJECT"}
        assert codes == expected, (content, variant, report["messages"])


@pytest.fixture(scope="module")
def decoded(glb_files: dict[tuple[str, str], Any]) -> dict[tuple[str, str], dict[str, Any]]:
    """What three.js's GLTFLoader (with MeshoptDecoder) draws for every file."""
    return dict(zip(glb_files, decode_with_three(list(glb_files.values())), strict=True))


@pytest.mark.parametrize("content", CONTENT)
@pytest.mark.parametrize("variant", GLB_VARIANTS)
def test_three_js_decodes_every_variant_as_the_mesh(
    world: World, decoded: dict[tuple[str, str], dict[str, Any]], content: str, variant: str
) -> None:
    chunk = world.chunk(*CONTENT[content])
    groups = chunk_groups(chunk, chunk.mesh())
    expected = [(group, part) for group in groups for part in group.parts if part.triangles]
    meshes = decoded[content, variant]["meshes"]
    assert len(meshes) == len(expected)
    tolerance = 1e-6 if variant == "plain" else POSITION_STEP / 2
    start = {id(group): 0 for group in groups}
    for mesh, (group, part) in zip(meshes, expected, strict=True):
        assert part.material is not None
        material = mesh["material"]
        assert material["name"] == part.material.name
        np.testing.assert_allclose(material["color"], part.material.base_color[:3], atol=1e-6)
        assert material["opacity"] == pytest.approx(part.material.base_color[3])
        assert material["transparent"] == part.material.transparent
        assert material["roughness"] == pytest.approx(part.material.roughness)
        world_positions = group.mesh.positions.astype(np.float64) + np.array(chunk.origin)
        positions = np.array(mesh["positions"]).reshape(-1, 3)
        np.testing.assert_allclose(positions, world_positions, rtol=0, atol=tolerance)
        normals = np.array(mesh["normals"]).reshape(-1, 3)
        if variant == "meshopt":
            unit = normals / np.linalg.norm(normals, axis=1, keepdims=True)
            cosine = np.einsum("ij,ij->i", unit, group.mesh.normals.astype(np.float64))
            assert np.degrees(np.arccos(np.clip(cosine, -1, 1))).max() < OCTAHEDRAL_DEGREES
        else:
            atol = 1e-6 if variant == "plain" else INT8_TOLERANCE
            np.testing.assert_allclose(normals, group.mesh.normals, rtol=0, atol=atol)
        triangles = group.mesh.indices[start[id(group)] : start[id(group)] + part.triangles]
        start[id(group)] += part.triangles
        # The index codec may rotate a triangle's corners (never its winding or its place).
        got = np.array(mesh["indices"]).reshape(-1, 3)
        np.testing.assert_array_equal(rotated_first_min(got), rotated_first_min(triangles))
        np.testing.assert_array_equal(mesh["materialIds"], group.mesh.materials)


def rotated_first_min(triangles: np.ndarray) -> np.ndarray:
    """(F, 3) triangles with each rotated to start at its smallest index (winding kept)."""
    shift = np.argmin(triangles, axis=1)
    columns = (shift[:, None] + np.arange(3)) % 3
    return np.take_along_axis(triangles.astype(np.int64), columns, axis=1)


def test_water_surface_is_flat_at_sea_level_and_seamless(world: World) -> None:
    sea = world.config.sea_level
    pieces = {}
    for dx in (0, 1):
        chunk = world.chunk(-4 + dx, -1, 0)
        water = water_mesh(chunk)
        assert not water.is_empty
        placed = water.positions.astype(np.float64) + np.array(chunk.origin)
        # docs/formats.md: through the top water voxels' sample points, the top at y = sea - 1
        assert np.all(placed[:, 1] == sea - 1)
        assert np.all(water.normals == np.array([0, 1, 0], np.float32))
        pieces[dx] = {
            p.tobytes() for p in placed if p[0] == chunk.origin[0] + (N if dx == 0 else 0)
        }
    assert pieces[0]
    assert pieces[0] == pieces[1]


def test_water_is_absent_where_no_water_touches_air(world: World) -> None:
    # Below the surface layer (chunk y -2: water over water, or rock) and on dry land.
    for coords in [(-4, -2, 0), (-200, -2, 157), (0, 0, 0)]:
        assert water_mesh(world.chunk(*coords)).is_empty


def test_json_counts_triangles_per_primitive(world: World) -> None:
    chunk = world.chunk(*CONTENT["terrain+water"])
    document = json.loads(encode_chunk(world, chunk, get_format("json")).data)
    counts = document["primitives"]
    assert list(counts) == ["stone", "sand", "water"]
    assert sum(v for k, v in counts.items() if k != "water") == document["mesh"]["triangles"]
    assert counts["water"] == water_mesh(chunk).triangle_count
    assert document["bytes"]["glb_meshopt"] < document["bytes"]["glb_quantized"] / 3


def test_ground_materials_are_the_palette_in_linear_rgb() -> None:
    grass = MATERIALS[materials.GRASS]
    assert grass.name == "grass"
    assert not grass.transparent
    # sRGB 91, 135, 49 -> linear (IEC 61966-2-1)
    np.testing.assert_allclose(grass.base_color, (0.1046, 0.2423, 0.0307, 1.0), atol=1e-4)
    water = MATERIALS[materials.WATER]
    assert water.transparent
    assert water.base_color[3] < 1


@pytest.mark.parametrize("variant", ["plain", "quantized"])
def test_trimesh_reads_the_served_primitives(
    world: World, glb_files: dict[tuple[str, str], Any], variant: str
) -> None:
    chunk = world.chunk(*CONTENT["terrain+water"])
    groups = chunk_groups(chunk, chunk.mesh())
    scene: Any = trimesh.load(glb_files["terrain+water", variant], file_type="glb", process=False)
    faces = sorted(len(geometry.faces) for geometry in scene.geometry.values())
    assert faces == sorted(part.triangles for part in groups[0].parts)
    transform = scene.graph.get(scene.graph.nodes_geometry[0])[0]
    np.testing.assert_allclose(transform[:3, 3], chunk.origin)
