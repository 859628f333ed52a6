"""Meshes of real terrain chunks: seams, materials, colours, validity and the validator."""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
import pytest
import trimesh
from gltf_validator import validate

from worldgen import World
from worldgen.formats.gltf import POSITION_STEP, encode_glb
from worldgen.terrain import materials

N = 32
FLOAT32_EXACT = 2**15  # below this |world coordinate|, float32 keeps one POSITION_STEP


@pytest.fixture(scope="module")
def world() -> World:
    return World(77, "default")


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


SEAM_CHUNKS = [(0, 0, 0), (6, 0, 3), (2, -1, 4), (-1, -3, -1)]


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
    assert mine == theirs  # positions, normals and materials alike
    if coords == (0, 0, 0) and axis != 1:
        assert len(mine) > 10  # the surface really crosses this face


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


def test_terrain_glbs_pass_the_validator_and_load_in_trimesh(world: World, tmp_path) -> None:
    paths = []
    for index, coords in enumerate([(0, 0, 0), (6, 0, 3), (0, 8, 0)]):
        chunk = world.chunk(*coords)
        mesh = chunk.mesh()
        for quantize in (False, True):
            path = tmp_path / f"chunk{index}{'q' if quantize else ''}.glb"
            path.write_bytes(encode_glb(mesh, chunk.origin, quantize=quantize))
            paths.append(path)
        if not mesh.is_empty:
            scene: Any = trimesh.load(paths[-2], file_type="glb")
            loaded = next(iter(scene.geometry.values()))
            assert len(loaded.faces) == mesh.triangle_count
            node_transform = scene.graph.get(scene.graph.nodes_geometry[0])[0]
            assert np.allclose(node_transform[:3, 3], chunk.origin)
    for report in validate(paths):
        assert (report["errors"], report["warnings"]) == (0, 0), report


def _world_block(
    world: World, corner: tuple[int, int, int], rounding: str
) -> tuple[np.ndarray, np.ndarray]:
    """The 2x2x2 chunks from ``corner`` welded in world coordinates: (P, 3) points, (F, 3) ids.

    ``rounding`` says how a client turns chunk-local float32 positions into world points:
    ``float64`` (exact), ``float32`` (a GPU adding the node translation) or ``quantized``
    (KHR_mesh_quantization steps, then the translation). Equal points are one vertex.
    """
    points, triangles, offset = [], [], 0
    for step in itertools.product((0, 1), repeat=3):
        chunk = world.chunk(*(c + d for c, d in zip(corner, step, strict=True)))
        mesh = chunk.mesh()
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


@pytest.mark.parametrize("corner", [(0, -1, 0), (2, -1, 3), (5, -1, -6)])
@pytest.mark.parametrize("rounding", ["float64", "float32", "quantized"])
def test_welded_block_has_no_zero_area_or_over_shared_edges(
    world: World, corner: tuple[int, int, int], rounding: str
) -> None:
    # Before the clearance, vertices a float32 step off a grid point merged with the point
    # in float32 world coordinates (dozens per block here) and after quantization (hundreds).
    points, triangles = _world_block(world, corner, rounding)
    assert len(triangles) > 10_000
    corners = points[triangles]
    doubled_area = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    assert np.linalg.norm(doubled_area, axis=1).min() > 0
    edges = np.sort(triangles[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    _, uses = np.unique(edges, axis=0, return_counts=True)
    assert uses.max() == 2  # welded across the seams, and never more than two
