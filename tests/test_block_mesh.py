"""Block meshes (worldgen.mesh.blocks): exact against a naive per-face mesher written here.

The naive mesher is numpy over the apron: a face of every solid voxel whose neighbour is not
solid, of every water voxel whose neighbour is air, and the three-voxel AO rule at each of its
corners. The block mesh is unrolled back into unit faces (each merged quad into the faces it
covers, each face taking the quad's corner AO) and must give the same faces, once each, with
the same materials and AO, wound counter-clockwise from outside. Chunks of every preset,
surface and underground, and 2x2x2 blocks of chunks against the mesh of their union.
"""

from __future__ import annotations

import itertools
import json
import random
import struct
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pytest
from gltf_validator import validate

from worldgen import World
from worldgen.formats import block_glb
from worldgen.formats.block_glb import block_groups, chunk_block_mesh
from worldgen.mesh.blocks import AO_BYTES, LIQUID, OPAQUE, BlockMesh, block_mesh
from worldgen.terrain import materials, presets

AIR, WATER = materials.AIR, materials.WATER
DIRECTIONS = [(axis, sign) for axis in range(3) for sign in (-1, 1)]
"""Face normals as (array axis of [y, z, x], sign)."""
XYZ_OF_ARRAY_AXIS = (1, 2, 0)
"""Position column of each array axis."""
Faces = dict[tuple[int, int], npt.NDArray[np.int64]]
"""Per direction, (N, N, N) [y, z, x]: what is at the face of each voxel (or a count)."""


def shifted(halo: npt.NDArray[np.generic], offset: tuple[int, int, int]) -> npt.NDArray:
    """The (N, N, N) view of ``halo`` ((N+2)^3) of the voxels at ``offset`` from each voxel."""
    n = len(halo) - 2
    return halo[tuple(slice(1 + d, 1 + d + n) for d in offset)]


def unit(axis: int, sign: int = 1) -> tuple[int, int, int]:
    vector = [0, 0, 0]
    vector[axis] = sign
    return (vector[0], vector[1], vector[2])


def plus(*vectors: tuple[int, int, int]) -> tuple[int, int, int]:
    total = np.sum(vectors, axis=0)
    return (int(total[0]), int(total[1]), int(total[2]))


def naive_faces(halo: npt.NDArray[np.uint8]) -> tuple[Faces, Faces, dict]:
    """Per direction: the kind of face of each voxel (-1 none), its material, and its corner
    AO (4, N, N, N) in the corner order 00, 10, 01, 11 of the plane's axes."""
    solid = (halo != AIR) & (halo != WATER)
    kinds: Faces = {}
    face_materials: Faces = {}
    corner_ao: dict = {}
    inner = shifted(halo, (0, 0, 0))
    for axis, sign in DIRECTIONS:
        normal = unit(axis, sign)
        beyond = shifted(halo, normal)
        opaque = shifted(solid, (0, 0, 0)) & ~shifted(solid, normal)
        liquid = (inner == WATER) & (beyond == AIR)
        kinds[axis, sign] = np.where(opaque, OPAQUE, np.where(liquid, LIQUID, -1))
        face_materials[axis, sign] = inner.astype(np.int64)
        u_axis, v_axis = (a for a in range(3) if a != axis)
        levels = []
        for corner in range(4):
            du = unit(u_axis, 1 if corner & 1 else -1)
            dv = unit(v_axis, 1 if corner & 2 else -1)
            edge_u = shifted(solid, plus(normal, du)).astype(int)
            edge_v = shifted(solid, plus(normal, dv)).astype(int)
            diagonal = shifted(solid, plus(normal, du, dv)).astype(int)
            level = np.where(edge_u + edge_v == 2, 0, 3 - edge_u - edge_v - diagonal)
            levels.append(np.where(liquid, 3, level))
        corner_ao[axis, sign] = np.stack(levels)
    return kinds, face_materials, corner_ao


def unrolled(blocks: BlockMesh, n: int, spacing: int = 1) -> tuple[Faces, Faces, Faces, dict]:
    """The block mesh as unit faces: per direction, how many quads cover each voxel's face,
    their kind and material, and the corner AO they give it."""
    counts = {d: np.zeros((n, n, n), np.int64) for d in DIRECTIONS}
    kinds = {d: np.full((n, n, n), -1, np.int64) for d in DIRECTIONS}
    face_materials = {d: np.full((n, n, n), -1, np.int64) for d in DIRECTIONS}
    corner_ao = {d: np.full((4, n, n, n), -1, np.int64) for d in DIRECTIONS}
    mesh = blocks.mesh
    for quad in range(blocks.quad_count):
        vertices = quad_vertices(blocks, quad)
        corners = mesh.positions[vertices][:, XYZ_OF_ARRAY_AXIS] / spacing  # [y, z, x] order
        normals = mesh.normals[vertices]
        normal = normals[0][list(XYZ_OF_ARRAY_AXIS)]
        axis = int(np.flatnonzero(normal)[0])
        sign = int(normal[axis])
        assert (normals == normals[0]).all()
        low, high = corners.min(axis=0).astype(int), corners.max(axis=0).astype(int)
        assert low[axis] == high[axis], "a quad lies in one plane"
        layer = low[axis] - 1 if sign > 0 else low[axis]
        region = [slice(low[a], high[a]) for a in range(3)]
        region[axis] = slice(layer, layer + 1)
        key = (axis, sign)
        counts[key][tuple(region)] += 1
        kinds[key][tuple(region)] = blocks.quad_kinds[quad]
        face_materials[key][tuple(region)] = blocks.quad_materials[quad]
        u_axis, v_axis = (a for a in range(3) if a != axis)
        for number, vertex in enumerate(vertices):
            at_high_u = corners[number, u_axis] == high[u_axis]
            at_high_v = corners[number, v_axis] == high[v_axis]
            corner = int(at_high_u) + 2 * int(at_high_v)
            corner_ao[key][corner][tuple(region)] = blocks.ao[vertex]
    return counts, kinds, face_materials, corner_ao


def quad_vertices(blocks: BlockMesh, quad: int) -> npt.NDArray[np.int64]:
    """The four vertices of quad ``quad`` (its triangles 2q and 2q + 1), ascending."""
    vertices = np.unique(blocks.mesh.indices[2 * quad : 2 * quad + 2])
    assert len(vertices) == 4
    return vertices.astype(np.int64)


def assert_exact(halo: npt.NDArray[np.uint8], blocks: BlockMesh, spacing: int = 1) -> None:
    """The block mesh of ``halo`` is the naive mesh's faces, merged (see the module)."""
    n = len(halo) - 2
    kinds, face_materials, corner_ao = naive_faces(halo)
    counts, got_kinds, got_materials, got_ao = unrolled(blocks, n, spacing)
    for direction in DIRECTIONS:
        has_face = kinds[direction] >= 0
        np.testing.assert_array_equal(counts[direction], has_face.astype(np.int64))
        np.testing.assert_array_equal(got_kinds[direction], kinds[direction])
        np.testing.assert_array_equal(
            got_materials[direction][has_face], face_materials[direction][has_face]
        )
        np.testing.assert_array_equal(
            got_ao[direction][:, has_face], corner_ao[direction][:, has_face]
        )
    assert_outward(blocks)


def assert_outward(blocks: BlockMesh) -> None:
    """Every triangle is counter-clockwise seen from the side its normal points to."""
    mesh = blocks.mesh
    corners = mesh.positions[mesh.indices]
    cross = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    facing = np.einsum("fi,fi->f", cross, mesh.normals[mesh.indices[:, 0]])
    assert (facing > 0).all()


def chunks_of(preset: str, count: int, rng: random.Random) -> list[tuple[int, int, int]]:
    """Coordinates of ``count`` chunks with faces near the surface of ``preset`` at seed 42,
    and the corner chunk (0, 0, 0)."""
    world = World(42, preset=preset)
    span = world.chunk_size
    levels = range(world.config.min_y // span, -(-world.config.max_y // span))
    found = [(0, 0, 0)]
    while len(found) < count:
        cx, cz = rng.randrange(-200, 200), rng.randrange(-200, 200)
        for cy in levels:
            if block_mesh(world.chunk(cx, cy, cz).materials_halo).quad_count:
                found.append((cx, cy, cz))
                break
    return found


@pytest.mark.parametrize("preset", presets.names())
def test_block_meshes_are_the_naive_faces_merged(preset: str) -> None:
    world = World(42, preset=preset)
    rng = random.Random(preset)
    for coords in chunks_of(preset, 5, rng):
        chunk = world.chunk(*coords)
        assert_exact(chunk.materials_halo, chunk_block_mesh(chunk))


def test_block_mesh_of_made_up_voxels_every_case() -> None:
    # Random voxels of stone, dirt, air and water, apron included: every AO case, faces on
    # every border and corner of the chunk, water against air and against stone.
    rng = np.random.default_rng(7)
    palette = np.array([AIR, AIR, materials.STONE, materials.DIRT, WATER], np.uint8)
    for size in (1, 2, 5, 16):
        halo = palette[rng.integers(0, len(palette), (size + 2,) * 3)]
        assert_exact(halo, block_mesh(halo))


def test_greedy_merge_of_a_flat_floor_is_one_quad_per_face() -> None:
    # A stone floor one block thick under air, with stone below (apron): the top is one
    # 16 x 16 quad of AO 3, the sides at the borders are culled against the apron's stone.
    halo = np.zeros((18, 18, 18), np.uint8)
    halo[:2] = materials.STONE
    halo[2:, 0, :] = AIR
    blocks = block_mesh(halo)
    assert blocks.quad_count == 1
    assert sorted(map(tuple, blocks.mesh.positions.tolist())) == sorted(
        [(0.0, 1.0, 0.0), (16.0, 1.0, 0.0), (0.0, 1.0, 16.0), (16.0, 1.0, 16.0)]
    )
    assert (blocks.ao == 3).all()
    assert blocks.mesh.uvs is not None
    assert sorted(map(tuple, blocks.mesh.uvs.tolist())) == sorted(
        [(0.0, 16.0), (16.0, 16.0), (0.0, 0.0), (16.0, 0.0)]
    )  # (x, 16 - z) on a top face: whole blocks, the texture once a block


def test_a_wall_shades_the_floor_at_its_foot_and_the_quad_split_follows_the_shade() -> None:
    # A floor with a one-block wall on it along x = 4: the floor's faces beside the wall have
    # AO 1 on their corners at the wall (an edge voxel and the diagonal one are wall) and 3
    # away from it; the two triangles of each strip meet on a diagonal from shade to light.
    halo = np.zeros((10, 10, 10), np.uint8)
    halo[:2] = materials.STONE
    halo[2, :, 5] = materials.STONE  # voxel x = 4, y = 1
    blocks = block_mesh(halo)
    assert_exact(halo, blocks)
    quads = [quad_vertices(blocks, q) for q in range(blocks.quad_count)]
    tops = [v for v in quads if (blocks.mesh.normals[v, 1] == 1).all()]
    beside = [v for v in tops if set(blocks.mesh.positions[v, 0]) in ({3.0, 4.0}, {5.0, 6.0})]
    assert len(beside) == 2  # the strips beside the wall, merged along z
    for vertices in beside:
        at_wall = np.isin(blocks.mesh.positions[vertices, 0], (4.0, 5.0))  # wall: x in [4, 5]
        assert (blocks.ao[vertices][at_wall] == 1).all()
        assert (blocks.ao[vertices][~at_wall] == 3).all()


def test_block_meshes_of_2x2x2_chunks_are_the_mesh_of_their_union() -> None:
    # Borders culled against the neighbour's voxels: the eight chunks' faces, each moved to
    # its chunk's place, are exactly the faces of the 64^3 region meshed as one.
    world = World(42, preset="default")
    corner = (3, 0, -7)
    n = 32
    union = np.zeros((2 * n + 2,) * 3, np.uint8)
    meshes = []
    for dy, dz, dx in itertools.product((0, 1), repeat=3):
        chunk = world.chunk(corner[0] + dx, corner[1] + dy, corner[2] + dz)
        window = tuple(slice(d * n, d * n + n + 2) for d in (dy, dz, dx))
        overlap = union[window] != 0
        assert (union[window][overlap] == chunk.materials_halo[overlap]).all()
        union[window] = chunk.materials_halo
        meshes.append(((dx, dy, dz), chunk_block_mesh(chunk)))
    whole, _, _, _ = unrolled(block_mesh(union), 2 * n)
    assert sum(int(count.sum()) for count in whole.values()) > 1000  # a surface, not sky
    together = {d: np.zeros((2 * n,) * 3, np.int64) for d in DIRECTIONS}
    for (dx, dy, dz), blocks in meshes:
        counts, _, _, _ = unrolled(blocks, n)
        for direction in DIRECTIONS:
            together[direction][dy * n : dy * n + n, dz * n : dz * n + n, dx * n : dx * n + n] += (
                counts[direction]
            )
    for direction in DIRECTIONS:
        np.testing.assert_array_equal(together[direction], whole[direction])


def test_block_mesh_of_a_lod_chunk_is_in_blocks() -> None:
    world = World(42, preset="default")
    chunk = world.chunk(0, 0, 0, lod=2)
    blocks = chunk_block_mesh(chunk)
    assert blocks.quad_count > 0
    assert_exact(chunk.materials_halo, blocks, spacing=4)
    assert set(np.unique(blocks.mesh.positions % 4)) == {0.0}


def test_surface_chunks_merge_to_fewer_triangles_than_faces() -> None:
    # Not the bench's target, a floor: greedy merging must pay on real terrain.
    world = World(42, preset="default")
    faces = triangles = 0
    for coords in chunks_of("default", 8, random.Random(3)):
        chunk = world.chunk(*coords)
        kinds, _, _ = naive_faces(chunk.materials_halo)
        faces += sum(int((k >= 0).sum()) for k in kinds.values())
        triangles += chunk_block_mesh(chunk).mesh.triangle_count
    assert triangles < 2 * faces * 0.8


def glb_json(glb: bytes) -> dict:
    (length,) = struct.unpack_from("<I", glb, 12)
    document: dict = json.loads(glb[20 : 20 + length])
    return document


@pytest.mark.parametrize("compression", ["none", "quantized", "meshopt"])
def test_block_glb_passes_the_khronos_validator(tmp_path: Path, compression: str) -> None:
    # Textures embedded here (the validator reads them from the BIN chunk); referenced ones
    # are validated against the texture route in test_block_mesh_http.
    world = World(42, preset="default")
    files = []
    for coords in [(3, 0, -7), (0, 0, 0)]:
        chunk = world.chunk(*coords)
        glb = block_glb.encode(
            chunk_block_mesh(chunk),
            chunk,
            "embedded",
            quantize=compression == "quantized",
            compression="meshopt" if compression == "meshopt" else "none",
        )
        document = glb_json(glb)
        primitives = document["meshes"][0]["primitives"]
        names = [document["materials"][p["material"]]["name"] for p in primitives]
        assert len(names) == len(set(names)), "one primitive per material"
        assert set(primitives[0]["attributes"]) == {"POSITION", "TEXCOORD_0", "_AO"}
        assert len(document["images"]) == len(document["textures"]) <= len(names)
        assert all(image["mimeType"] == "image/png" for image in document["images"])
        path = tmp_path / f"{coords}.glb"
        path.write_bytes(glb)
        files.append(path)
    for file, report in zip(files, validate(files), strict=True):
        problems = [m for m in report["messages"] if m["severity"] in ("error", "warning")]
        assert (report["errors"], report["warnings"], problems) == (0, 0, [])
        images = [r for r in report["info"]["resources"] if r["pointer"].startswith("/images/")]
        assert len(images) == len(glb_json(file.read_bytes())["images"])
        for image in images:  # the validator decoded every embedded image
            assert (image["storage"], image["image"]["width"], image["image"]["height"]) == (
                "buffer-view",
                16,
                16,
            )


def test_ao_levels_are_what_colors_and_the_glbs_ao_hold() -> None:
    assert AO_BYTES.tolist() == [102, 153, 204, 255]
    halo = np.zeros((4, 4, 4), np.uint8)
    halo[1, 1, 1] = materials.STONE
    halo[2, 1, 2] = materials.STONE  # shades the +y face of the voxel at (0, 0, 0)
    blocks = block_mesh(halo)
    assert blocks.mesh.colors is not None
    assert (blocks.mesh.colors[:, :3] == AO_BYTES[blocks.ao][:, None]).all()
    assert set(blocks.ao.tolist()) >= {2, 3}
    (group,) = block_groups(blocks)
    assert not group.normals
    assert (group.mesh.colors, group.mesh.materials) == (None, None)
    ((name, levels),) = group.scalars
    assert name == block_glb.AO_ATTRIBUTE == "_AO"
    # the same corners, in the GLB's vertex order: each position keeps its AO
    before = {(tuple(p), int(a)) for p, a in zip(blocks.mesh.positions, blocks.ao, strict=True)}
    after = {(tuple(p), int(a)) for p, a in zip(group.mesh.positions, levels, strict=True)}
    assert before == after


def test_bad_input_is_refused() -> None:
    with pytest.raises(ValueError, match="uint8 cube"):
        block_mesh(np.zeros((4, 4, 5), np.uint8))
    with pytest.raises(ValueError, match="uint8 cube"):
        block_mesh(np.zeros((4, 4, 4), np.int32))
    with pytest.raises(ValueError, match="spacing"):
        block_mesh(np.zeros((4, 4, 4), np.uint8), spacing=0)


def test_corners_alike_are_one_vertex() -> None:
    chunk = World(42, preset="default").chunk(3, 0, -7)
    blocks = chunk_block_mesh(chunk)
    mesh = blocks.mesh
    assert mesh.materials is not None
    alike = np.column_stack([mesh.positions, mesh.normals, blocks.ao, mesh.materials])
    assert len(np.unique(alike, axis=0)) == mesh.vertex_count  # no two vertices alike
    assert mesh.vertex_count < 3 * blocks.quad_count  # and neighbours do share
    used = np.zeros(mesh.vertex_count, np.bool_)
    used[mesh.indices] = True
    assert used.all()
