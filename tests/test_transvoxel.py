"""Transvoxel: the derived transition table's invariants, and crack-free seams between levels.

Seams are checked on the union of a coarse chunk and its finer neighbours in float64 world
coordinates, as a client draws them (the rule: a face whose neighbour is one level finer gets
morph weight 1 and its transition part shown; every other face weight 0, part hidden). Vertices
closer than ``weld_tolerance`` (float32 rounding of local coordinates, about 2**-20 of the
chunk's extent in blocks) are welded.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from functools import cache

import numpy as np
import pytest
from transvoxel_support import (
    FACE_AXES,
    IN_PLANE,
    Field,
    Part,
    Report,
    box_boundary,
    check_union,
    chunk_meshes,
    face_density,
    grid,
    materials_of,
    placed,
    ring_layout,
    weld_tolerance,
)

from worldgen.errors import ChunkOutOfBounds, InvalidArgumentType, InvalidArgumentValue
from worldgen.mesh import marching_cubes_with_halo
from worldgen.mesh.faces import FACES
from worldgen.mesh.transition_tables import (
    CASE_COUNT,
    CELL_FACES,
    EDGE_FACES,
    FRONT_FACES,
    TRANSITION_TRIANGLE_COUNT,
    TRANSITION_TRIANGLES,
    case_segments,
)
from worldgen.mesh.transvoxel import TRANSITION_WIDTH, LodMesh, lod_mesh
from worldgen.terrain import World
from worldgen.terrain import materials as palette

SMALL = 8  # voxels per chunk axis for the analytic seams: several crossings per face


# --- the table ---------------------------------------------------------------------------------


def _triangles(case: int) -> list[tuple[int, int, int]]:
    count = int(TRANSITION_TRIANGLE_COUNT[case])
    return [tuple(int(v) for v in row) for row in TRANSITION_TRIANGLES[case, :count]]  # type: ignore[misc]


def test_every_case_is_closed_and_consistently_wound() -> None:
    """Every face segment is a (directed) side of exactly one triangle; every other triangle
    side is shared by exactly two triangles, in opposite directions; all 512 cases."""
    for case in range(CASE_COUNT):
        triangles = _triangles(case)
        directed = Counter((t[k], t[(k + 1) % 3]) for t in triangles for k in range(3))
        segments = case_segments(case)
        assert all(count == 1 for count in directed.values()), case
        for segment in segments:
            assert directed[segment] == 1, (case, segment)
            assert directed[segment[::-1]] == 0, (case, segment)
        for a, b in directed:
            if (a, b) not in segments:
                assert directed[b, a] == 1, (case, a, b)


def test_no_triangle_side_joins_two_vertices_of_a_shared_face() -> None:
    """Other than segments, no triangle side joins two vertices of the back or of one side
    (faces a body cube or the next transition cell shares)."""
    for case in range(CASE_COUNT):
        segments = {frozenset(s) for s in case_segments(case)}
        for t in _triangles(case):
            for k in range(3):
                a, b = t[k], t[(k + 1) % 3]
                if frozenset((a, b)) not in segments:
                    assert not (EDGE_FACES[a] & EDGE_FACES[b]) - FRONT_FACES, (case, a, b)


def test_no_triangle_is_flat_with_vertices_at_edge_midpoints() -> None:
    """Saturated densities (both samples at the density limit) put vertices at midpoints."""
    midpoints = {}
    for edge, faces in enumerate(EDGE_FACES):
        del faces
        midpoints[edge] = _midpoint(edge)
    for case in range(CASE_COUNT):
        for t in _triangles(case):
            a, b, c = (midpoints[v] for v in t)
            assert np.cross(b - a, c - a).any(), (case, t)


def test_cases_without_crossings_have_no_triangles_and_the_others_do() -> None:
    assert TRANSITION_TRIANGLE_COUNT[0] == TRANSITION_TRIANGLE_COUNT[CASE_COUNT - 1] == 0
    assert all(TRANSITION_TRIANGLE_COUNT[case] > 0 for case in range(1, CASE_COUNT - 1))


def test_front_segments_match_marching_cubes_on_every_square() -> None:
    """The front squares are cut as a marching-cubes cube face with the same four corners:
    the same crossed edges joined in pairs (checked on the 16 patterns of one square)."""
    square = CELL_FACES[0]
    for pattern in range(16):
        case = 0
        for bit, sample in enumerate(square):
            _, p, q = sample
            case |= (pattern >> bit & 1) << (3 * p + q)
        solid = [pattern >> bit & 1 for bit in range(4)]
        on_square = [s for s in case_segments(case) if all(0 in EDGE_FACES[e] for e in s)]
        crossings = sum(solid[k] != solid[(k + 1) % 4] for k in range(4))
        assert len(on_square) == crossings // 2
        if crossings == 4:  # ambiguous: each solid corner cut off on its own
            ends = {frozenset(s) for s in on_square}
            assert len(ends) == 2


def _loops(case: int) -> list[set[int]]:
    """The vertex sets of the case's surface loops (its segments chained)."""
    following = dict(case_segments(case))
    loops = []
    while following:
        start, edge = following.popitem()
        loop = {start}
        while edge != start:
            loop.add(edge)
            edge = following.pop(edge)
        loops.append(loop)
    return loops


def test_flat_caps_only_where_a_loop_lies_wholly_on_the_front() -> None:
    """A triangle with all three corners on the front (in the face plane) only appears in a
    loop none of whose vertices is on the back: the cap over a bump of the finer chunk."""
    caps = 0
    for case in range(CASE_COUNT):
        loops = _loops(case)
        for t in _triangles(case):
            if all(EDGE_FACES[v] & FRONT_FACES for v in t):
                (loop,) = [loop for loop in loops if t[0] in loop]
                assert all(EDGE_FACES[v] & FRONT_FACES for v in loop), case
                caps += 1
    assert caps > 0


def _midpoint(edge: int) -> np.ndarray:
    """(p, q, d) midpoint of a vertex slot, from the slot numbering in the table's docstring."""
    if edge < 6:
        return np.array([edge // 3 + 0.5, edge % 3, 0.0])
    if edge < 12:
        return np.array([(edge - 6) // 2, (edge - 6) % 2 + 0.5, 0.0])
    if edge < 14:
        return np.array([1.0, 2 * (edge - 12), 1.0])
    return np.array([2 * (edge - 14), 1.0, 1.0])


# --- seams: a coarse chunk and the four finer chunks on one face --------------------------------


def _sphere(center: Sequence[float], radius: float) -> Field:
    def field(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        return radius - np.sqrt((x - center[0]) ** 2 + (y - center[1]) ** 2 + (z - center[2]) ** 2)

    return field


def _waves(scale: float) -> Field:
    def field(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        return (
            np.sin(x * 0.31 * scale)
            + np.sin(y * 0.23 * scale + 1)
            + np.sin(z * 0.27 * scale + 2)
            + 0.3
        )

    return field


def _tilted(center: Sequence[float], scale: float) -> Field:
    """A plane: density linear everywhere (fine and coarse crossings coincide on every edge)."""

    def field(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        return (center[1] - y) + 0.3 * (x - center[0]) - 0.45 * (z - center[2]) + 0.1 * scale

    return field


def _face_union(field: Field, origin: Sequence[int], n: int, level: int, face: str) -> Report:
    """Coarse chunk (``level``) with transition ``face`` shown, and its four finer neighbours."""
    axis, side = FACE_AXES[face]
    p_axis, q_axis = IN_PLANE[axis]
    extent = n * 2**level
    half = extent // 2
    parts = placed(chunk_meshes(field, origin, n, level), origin, [face])
    for i in range(2):
        for j in range(2):
            fine = list(origin)
            fine[axis] = origin[axis] - half if side == 0 else origin[axis] + extent
            fine[p_axis] += i * half
            fine[q_axis] += j * half
            parts += placed(chunk_meshes(field, fine, n, level - 1), fine)
    low = [float(o) for o in origin]
    high = [float(o + extent) for o in origin]
    if side == 0:
        low[axis] -= half
    else:
        high[axis] += half
    tolerance = weld_tolerance(n, level)
    return check_union(parts, tolerance, box_boundary(low, high, tolerance))


def _assert_closed(report: Report, collapsed_allowed: bool = False) -> None:
    """No open edge inside the union, none crowded or misoriented, no zero-area triangle; the
    only triangles the weld may collapse (where allowed) are transition slivers."""
    assert report.triangles > 0
    assert report.open_edges == []
    assert report.crowded_edges == 0
    assert report.misoriented_edges == 0
    assert report.zero_area == 0
    assert report.collapsed_outside_transitions == 0
    if not collapsed_allowed:
        assert report.collapsed == 0


@pytest.mark.parametrize("face", FACES)
@pytest.mark.parametrize("level", range(1, 7))
def test_coarse_chunk_and_four_finer_ones_close(face: str, level: int) -> None:
    """Levels 1..6 against 0..5, every face (so both directions), at negative coordinates."""
    extent = SMALL * 2**level
    origin = (-extent, 0, extent)
    axis, side = FACE_AXES[face]
    center = [o + extent / 2 for o in origin]
    center[axis] = origin[axis] + side * extent
    for field in (
        _sphere(center, 0.37 * extent),
        _waves(4 / 2**level),
    ):
        _assert_closed(_face_union(field, origin, SMALL, level, face))


def test_the_seam_opens_when_the_rule_is_not_followed() -> None:
    """Controls: the checks see cracks with the transition hidden, or shown without its shift."""
    level, face = 2, "+z"
    extent = SMALL * 2**level
    origin = (0, 0, -extent)
    field = _waves(1.0)
    coarse = chunk_meshes(field, origin, SMALL, level)
    assert isinstance(coarse, LodMesh)
    fine = []
    for i in range(2):
        for j in range(2):
            corner = (origin[0] + j * extent // 2, origin[1] + i * extent // 2, 0)
            fine += placed(chunk_meshes(field, corner, SMALL, level - 1), corner)
    tolerance = weld_tolerance(SMALL, level)
    allowed = box_boundary(origin, (extent, extent, extent // 2), tolerance)
    hidden = placed(coarse, origin)
    assert check_union(hidden + fine, tolerance, allowed).open_edges
    body, transition = placed(coarse, origin, [face])
    unshifted = Part(body.positions - coarse.body_shifts[FACES.index(face)], body.indices)
    assert check_union([unshifted, transition, *fine], tolerance, allowed).open_edges
    assert not check_union([body, transition, *fine], tolerance, allowed).open_edges


@pytest.mark.parametrize("face", FACES)
def test_a_linear_field_closes(face: str) -> None:
    """A plane: fine and coarse crossings coincide on every edge, so where a transition cell's
    side lies on the chunk's edge line the triangle bridging them would have no area; the
    mesher leaves it out and the union still closes, with nothing left to collapse."""
    level = 2
    extent = SMALL * 2**level
    origin = (0, -extent, 0)
    center = [o + extent / 2 for o in origin]
    report = _face_union(_tilted(center, 1.0), origin, SMALL, level, face)
    _assert_closed(report)


# --- nested square rings of levels 0-1-2, as a client lays them out ------------------------------


def _rings(field: Field, n: int, low: Sequence[int], top: int = 2) -> Report:
    """Nested rings (see :func:`transvoxel_support.ring_level`) of chunks sampled from
    ``field``, each column one level-``top`` chunk high."""
    big = n * 2**top
    parts: list[Part] = []
    for level, origin, finer in ring_layout(low, n, top):
        parts += placed(chunk_meshes(field, origin, n, level), origin, finer)
    tolerance = weld_tolerance(n, top)
    high = (low[0] + 4 * big, low[1] + big, low[2] + 4 * big)
    return check_union(parts, tolerance, box_boundary(low, high, tolerance))


@pytest.mark.parametrize("n", [4, 8])
def test_nested_rings_of_levels_0_1_2_close(n: int) -> None:
    """Straight ring sides (coarse chunks side by side, both facing finer ones), inner ring
    corners (a coarse chunk diagonal to a finer one) and vertically stacked chunks."""
    y0 = -4 * n
    low = (-8 * n, y0, -7 * n)
    scale = 4 / n

    def terrain(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        return (
            (y0 + 2 * n - y)
            + 1.7 / scale * np.sin(x * 0.37 * scale)
            + 1.3 / scale * np.cos(z * 0.29 * scale + 0.5)
        )

    _assert_closed(_rings(_waves(scale), n, low))
    # Where a fine and a coarse crossing on a chunk's edge line nearly coincide (here: closer
    # than the weld tolerance without being equal) the sliver bridging them collapses in the
    # weld; exactly coinciding ones are left out by the mesher (the plane below has many).
    report = _rings(terrain, n, low)
    _assert_closed(report, collapsed_allowed=True)
    plane = _rings(_tilted((0, y0 + 2 * n, 0), 1.0), n, low)
    _assert_closed(plane)


@pytest.mark.parametrize("level", [1, 3])
def test_finer_neighbours_on_two_adjacent_faces_close(level: int) -> None:
    """Not needed by the ring layout, but it closes too: finer chunks across -x and -z and in
    the column diagonal to both. (Only the topology and areas are checked: the two transition
    layers share the corner column [0, w*s]^2 and are not checked for intersecting.)"""
    n = SMALL
    extent = n * 2**level
    half = extent // 2
    for field in (_waves(4 / 2**level), _sphere((0, half, 0), 0.4 * extent)):
        parts = placed(chunk_meshes(field, (0, 0, 0), n, level), (0, 0, 0), ["-x", "-z"])
        for x in range(-half, extent, half):
            for z in range(-half, extent, half):
                if x < 0 or z < 0:
                    for y in (0, half):
                        parts += placed(chunk_meshes(field, (x, y, z), n, level - 1), (x, y, z))
        tolerance = weld_tolerance(n, level)
        allowed = box_boundary((-half, 0, -half), (extent, extent, extent), tolerance)
        _assert_closed(check_union(parts, tolerance, allowed))


# --- real terrain -------------------------------------------------------------------------------


@cache
def _terrain_region(
    seed: int, low: tuple[int, int, int], chunks: tuple[int, int, int]
) -> tuple[np.ndarray, tuple[int, int, int]]:
    """LOD-0 density of ``World(seed)`` over whole chunks from chunk ``low``, stitched [y, z, x]."""
    world = World(seed, "default")
    n = world.chunk_size
    cx0, cy0, cz0 = low
    nx, ny, nz = chunks
    out = np.empty((ny * n + 1, nz * n + 1, nx * n + 1), dtype=np.float32)
    for i in range(nx):
        for j in range(ny):
            for k in range(nz):
                density = world.chunk(cx0 + i, cy0 + j, cz0 + k).density
                out[j * n : j * n + n + 1, k * n : k * n + n + 1, i * n : i * n + n + 1] = density
    return out, (cx0 * n, cy0 * n, cz0 * n)


def _lookup(region: np.ndarray, start: tuple[int, int, int]) -> Field:
    def field(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
        xi, yi, zi = (np.asarray(a).astype(np.int64) for a in (x, y, z))
        return region[yi - start[1], zi - start[2], xi - start[0]]

    return field


@pytest.mark.parametrize("face", FACES)
def test_real_terrain_level_1_against_level_0(face: str) -> None:
    """``default`` terrain, LOD-1 chunk (-1, cy, 0) with N = 32 and four LOD-0 chunks."""
    n = 32
    cy = 0
    origin = (-2 * n, 2 * n * cy, 0)
    region, start = _terrain_region(1234, (-4, -2, -2), (6, 6, 6))
    report = _face_union(_lookup(region, start), origin, n, 1, face)
    _assert_closed(report)


def test_real_terrain_level_2_against_level_1() -> None:
    """``default`` terrain, LOD-2 chunk (-1, 0, 0) with N = 32 and four LOD-1 chunks at -x."""
    n = 32
    region, start = _terrain_region(1234, (-7, -1, -1), (8, 6, 6))
    report = _face_union(_lookup(region, start), (-4 * n, 0, 0), n, 2, "-x")
    _assert_closed(report)


# --- real LOD chunks from World.chunk(..., lod=k) ------------------------------------------------


@cache
def _world() -> World:
    return World(1234, "default")


@cache
def _world_chunk(coords: tuple[int, int, int], level: int) -> LodMesh | Part:
    """What the client gets for one chunk: LOD 0's mesh, or the LodMesh of a LOD-k chunk."""
    chunk = _world().chunk(*coords, lod=level)
    if level == 0:
        mesh = chunk.mesh()
        return Part(mesh.positions.astype(np.float64) + chunk.origin, mesh.indices.astype(np.int64))
    assert chunk.face_density is not None
    return lod_mesh(chunk.density_halo, chunk.materials_halo, chunk.face_density, chunk.spacing)


def _origin(coords: Sequence[int], level: int) -> tuple[int, int, int]:
    n = _world().chunk_size * 2**level
    return (coords[0] * n, coords[1] * n, coords[2] * n)


@pytest.mark.parametrize("face", FACES)
@pytest.mark.parametrize("level", range(1, 7))
def test_world_lod_chunks_close_on_every_face(face: str, level: int) -> None:
    """``default`` at seed 1234: the LOD-``level`` chunk (-1, cy, 0) (cy = -1, or 0 for the -y
    face so its finer neighbours are in the world) and the four LOD-(level-1) chunks on one
    face, as ``World.chunk`` makes them; every level 1..6. At levels 4..6 a chunk is taller
    than the world, and finer neighbours outside its height range do not exist."""
    axis, side = FACE_AXES[face]
    p_axis, q_axis = IN_PLANE[axis]
    coarse = [-1, 0 if face == "-y" else -1, 0]
    origin = _origin(coarse, level)
    mesh = _world_chunk((coarse[0], coarse[1], coarse[2]), level)
    assert isinstance(mesh, LodMesh)
    assert not mesh.transitions[FACES.index(face)].is_empty
    parts = placed(mesh, origin, [face])
    for i in range(2):
        for j in range(2):
            fine = [2 * c for c in coarse]
            fine[axis] += -1 if side == 0 else 2
            fine[p_axis] += i
            fine[q_axis] += j
            fine_coords = (fine[0], fine[1], fine[2])
            try:
                fine_mesh = _world_chunk(fine_coords, level - 1)
            except ChunkOutOfBounds:
                continue  # beyond the world's height: no surface there to close
            parts += placed(fine_mesh, _origin(fine_coords, level - 1))
    extent = _world().chunk_size * 2**level
    low = [float(o) for o in origin]
    high = [float(o + extent) for o in origin]
    if side == 0:
        low[axis] -= extent / 2
    else:
        high[axis] += extent / 2
    tolerance = weld_tolerance(_world().chunk_size, level)
    report = check_union(parts, tolerance, box_boundary(low, high, tolerance))
    _assert_closed(report)


@pytest.mark.parametrize("level", range(1, 7))
def test_world_transition_parts_have_no_zero_area_triangle(level: int) -> None:
    """Terrain is often linear along an edge, so fine and coarse crossings on a chunk's edge
    line coincide exactly; the bridging triangle would have no area and is left out."""
    for coarse in ((-1, -1, 0), (-1, 0, 0), (0, -1, -1)):
        mesh = _world_chunk(coarse, level)
        assert isinstance(mesh, LodMesh)
        for part in mesh.transitions:
            corners = part.positions[part.indices].astype(np.float64)
            area = np.linalg.norm(
                np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0]), axis=1
            )
            assert (area > 0).all()


def test_world_nested_rings_of_levels_0_1_2_close() -> None:
    """A client's layout of real chunks: a 4x4 block of LOD-2 columns (one chunk high) whose
    middle 2x2 is LOD 1, whose middle 2x2 is LOD 0, around chunk (-1, -1, -1) of LOD 2."""
    n = _world().chunk_size
    low = (-8 * n, -4 * n, -8 * n)

    def world_rings() -> Report:
        big = 4 * n
        parts: list[Part] = []
        for level, origin, finer in ring_layout(low, n):
            coords = (
                origin[0] // (n * 2**level),
                origin[1] // (n * 2**level),
                origin[2] // (n * 2**level),
            )
            parts += placed(_world_chunk(coords, level), origin, finer)
        tolerance = weld_tolerance(n, 2)
        high = (low[0] + 4 * big, low[1] + big, low[2] + 4 * big)
        return check_union(parts, tolerance, box_boundary(low, high, tolerance))

    _assert_closed(world_rings())


# --- the mesh's contents ------------------------------------------------------------------------


def _chunk(level: int, field: Field, origin: Sequence[int], n: int = SMALL) -> LodMesh:
    mesh = chunk_meshes(field, origin, n, level)
    assert isinstance(mesh, LodMesh)
    return mesh


def test_body_is_marching_cubes_in_blocks_and_shapes_are_documented() -> None:
    level, n = 2, SMALL
    step = 2**level
    origin = (0, 0, 0)
    field = _waves(1.0)
    mesh = _chunk(level, field, origin)
    plain = marching_cubes_with_halo(grid(field, origin, -1, n + 3, step))
    np.testing.assert_array_equal(mesh.body.positions, plain.positions * step)
    np.testing.assert_array_equal(mesh.body.indices, plain.indices)
    assert mesh.body_shifts.shape == (6, mesh.body.vertex_count, 3)
    assert mesh.body_shifts.dtype == np.float32
    assert len(mesh.transitions) == len(FACES)
    for part in mesh.transitions:
        assert part.materials is not None
        assert part.materials.shape == (part.vertex_count,)
        assert not part.is_empty


def test_shifts_compress_the_boundary_layer_and_spare_other_faces() -> None:
    level, n = 1, SMALL
    step = 2**level
    extent = n * step
    mesh = _chunk(level, _waves(2.0), (0, 0, 0))
    positions = mesh.body.positions
    for index, face in enumerate(FACES):
        axis, side = FACE_AXES[face]
        shift = mesh.body_shifts[index]
        others = [a for a in range(3) if a != axis]
        assert not shift[:, others].any()
        on_other = np.zeros(len(positions), dtype=bool)
        for a in others:
            on_other |= (positions[:, a] == 0) | (positions[:, a] == extent)
        depth = positions[:, axis] if side == 0 else extent - positions[:, axis]
        layer = (depth < step) & ~on_other
        moved = shift[:, axis] != 0
        assert not (moved & ~layer).any()
        on_face = layer & (depth == 0)
        assert on_face.any()
        inward = shift[on_face, axis] * (1 if side == 0 else -1)
        np.testing.assert_array_equal(inward, np.float32(TRANSITION_WIDTH * step))
        # Inside the layer the shift maps depth d to w*s + (1 - w)*d.
        new_depth = depth[layer] + shift[layer, axis] * (1 if side == 0 else -1)
        expected = TRANSITION_WIDTH * step + (1 - TRANSITION_WIDTH) * depth[layer]
        np.testing.assert_allclose(new_depth, expected, rtol=0, atol=1e-5 * step)


def test_transition_vertices_lie_on_the_face_or_the_inner_plane_with_unit_normals() -> None:
    level, n = 3, SMALL
    step = 2**level
    extent = n * step
    mesh = _chunk(level, _waves(0.5), (-extent, extent, 0))
    for index, face in enumerate(FACES):
        axis, side = FACE_AXES[face]
        part = mesh.transitions[index]
        depth = part.positions[:, axis] if side == 0 else extent - part.positions[:, axis]
        in_plane = [a for a in range(3) if a != axis]
        on_edge_line = np.zeros(part.vertex_count, dtype=bool)
        for a in in_plane:
            on_edge_line |= (part.positions[:, a] == 0) | (part.positions[:, a] == extent)
        assert set(np.unique(depth[~on_edge_line])) <= {0.0, TRANSITION_WIDTH * step}
        assert (depth[on_edge_line] == 0).all()
        assert ((part.positions >= 0) & (part.positions <= extent)).all()
        np.testing.assert_allclose(np.linalg.norm(part.normals, axis=1), 1.0, atol=1e-6)


def test_inner_vertices_are_the_shifted_body_vertices_bit_for_bit() -> None:
    """Every transition vertex off the face plane is a body vertex of that face plus its shift
    (float32, as a client adds a morph target with weight 1), and every such body vertex is
    one; on the chunk's edge lines the body vertices do not move and the part has them too."""
    level, n = 2, SMALL
    extent = n * 2**level
    mesh = _chunk(level, _waves(1.0), (0, -extent, 0))
    for index, face in enumerate(FACES):
        axis, side = FACE_AXES[face]
        body = mesh.body.positions
        on_face = body[:, axis] == side * extent
        moved = body[on_face] + mesh.body_shifts[index][on_face]
        part = mesh.transitions[index].positions
        inner = part[part[:, axis] != side * extent]
        expected = moved[moved[:, axis] != side * extent]
        assert len(inner) > 0
        assert {tuple(v) for v in inner.tolist()} == {tuple(v) for v in expected.tolist()}
        still = {tuple(v) for v in moved[moved[:, axis] == side * extent].tolist()}
        assert still <= {tuple(v) for v in part.tolist()}


def test_transition_normals_point_from_solid_into_air() -> None:
    """On a sphere the normals point outward, and the triangles face the same way."""
    level, n = 2, SMALL
    extent = n * 2**level
    center = (extent / 2, extent / 2, extent / 2)
    mesh = _chunk(level, _sphere(center, 0.55 * extent), (0, 0, 0))
    for part in mesh.transitions:
        outward = part.positions - np.asarray(center, dtype=np.float32)
        outward /= np.linalg.norm(outward, axis=1, keepdims=True)
        assert (np.sum(part.normals * outward, axis=1) > 0.9).all()
        corners = part.positions[part.indices].astype(np.float64)
        facing = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
        middle = corners.mean(axis=1) - center
        assert (np.sum(facing * middle, axis=1) > 0).all()


def _nearest_solid(
    density: np.ndarray, materials: np.ndarray, point: np.ndarray, step: int
) -> tuple[int, bool]:
    """Reference rule, by brute force: the material of the solid coarse sample nearest
    ``point`` (chunk-local blocks, x y z) among the halo samples the materials cover, ties to
    the larger density then the lower (y, z, x) index; and whether the coarse voxel ``point``
    falls in (what the vertex took before this rule) is one of air."""
    covered = density[: materials.shape[0], : materials.shape[1], : materials.shape[2]]
    y, z, x = np.nonzero(covered > 0)
    xyz = (np.stack([x, y, z], axis=1) - 1) * step  # chunk-local blocks of each sample
    d2 = np.sum((xyz - point) ** 2, axis=1)
    order = np.lexsort((x, z, y, -covered[y, z, x], d2))
    best = order[0]
    voxel = np.floor(point / step).astype(np.int64) + 1
    in_air = bool(density[voxel[1], voxel[2], voxel[0]] <= 0)
    return int(materials[y[best], z[best], x[best]]), in_air


def test_transition_materials_are_the_nearest_solid_coarse_sample() -> None:
    """Front vertices (on the face) sit on fine edges, inner ones on coarse edges; off the
    chunk's edge lines the depth says which. Each takes the material of the solid coarse
    sample nearest its edge's solid end (a brute-force reference here), which for a fine
    bump between coarse samples of air is a neighbour's, not the air voxel's."""
    level, n = 1, SMALL
    step = 2**level
    extent = n * step
    origin = (extent, 0, -extent)
    field = _waves(2.0)
    mesh = _chunk(level, field, origin)
    density = grid(field, origin, -1, n + 3, step)
    voxels = materials_of(origin, n, step)
    checked = in_air_voxel = 0
    for index, face in enumerate(FACES):
        axis, side = FACE_AXES[face]
        part = mesh.transitions[index]
        assert part.materials is not None
        for v in range(part.vertex_count):
            local = part.positions[v].astype(np.float64)
            in_plane = [a for a in range(3) if a != axis]
            if any(local[a] in (0, extent) for a in in_plane):
                continue  # on an edge line, front and inner vertices look alike
            length = step / 2 if local[axis] == side * extent else step
            local[axis] = side * extent
            (along,) = [a for a in in_plane if local[a] % length != 0]
            below, above = local.copy(), local.copy()
            below[along] = np.floor(local[along] / length) * length
            above[along] = below[along] + length
            values = [
                field(*(np.array([origin[c] + end[c]]) for c in range(3))).astype(np.float32)[0]
                for end in (below, above)
            ]
            solid = below if values[0] > 0 else above
            expected, in_air = _nearest_solid(density, voxels, solid, step)
            assert part.materials[v] == expected, (face, v)
            checked += 1
            in_air_voxel += in_air
    assert checked > 100
    assert in_air_voxel > 0, "the field must have fine solid samples in coarse voxels of air"


def test_a_chunk_without_solid_samples_gives_the_fallback_material() -> None:
    """A fine bump on the face of a chunk whose own samples are all air: nothing to take a
    material from, so the transition vertices take ``fallback_material``."""
    n, step = 4, 2
    density = np.full((n + 3,) * 3, -1.0, dtype=np.float32)
    faces = np.full((6, 2 * n + 1, 2 * n + 1), -1.0, dtype=np.float32)
    faces[FACES.index("+y"), 3, 5] = 1.0  # an odd sample: between coarse samples
    materials = np.zeros((n + 2,) * 3, dtype=np.uint8)
    for fallback, expected in ((None, 0), (9, 9)):
        if fallback is None:  # the default
            mesh = lod_mesh(density, materials, faces, step)
        else:
            mesh = lod_mesh(density, materials, faces, step, fallback_material=fallback)
        part = mesh.transitions[FACES.index("+y")]
        assert part.triangle_count > 0
        assert part.materials is not None
        assert set(part.materials.tolist()) == {expected}
    with pytest.raises(InvalidArgumentValue, match="fallback_material"):
        lod_mesh(density, materials, faces, step, fallback_material=256)
    with pytest.raises(InvalidArgumentType, match="fallback_material"):
        lod_mesh(density, materials, faces, step, fallback_material=1.0)  # type: ignore[arg-type]


@pytest.mark.parametrize("level", range(1, 7))
def test_world_transition_vertices_are_never_air_or_water_and_match_the_body(level: int) -> None:
    """Real chunks of two worlds at every level: no transition vertex has the material of air
    or water (every one is on a solid sample's edge), and every inner vertex (the body's face
    vertex after the shift) has exactly the body vertex's material."""
    checked = 0
    for seed, coords in ((42, (0, -1, 0)), (1234, (-1, -1, 0)), (1234, (0, -1, -1))):
        chunk = World(seed, "default").chunk(*coords, lod=level)
        assert chunk.face_density is not None
        mesh = lod_mesh(chunk.density_halo, chunk.materials_halo, chunk.face_density, chunk.spacing)
        assert mesh.body.materials is not None
        for index, face in enumerate(FACES):
            part = mesh.transitions[index]
            assert part.materials is not None
            assert not np.isin(part.materials, [palette.AIR, palette.WATER]).any(), face
            axis, side = FACE_AXES[face]
            extent = chunk.size * chunk.spacing
            moved = mesh.body.positions + mesh.body_shifts[index]
            body_material = {
                tuple(p): int(m)
                for p, m, on in zip(
                    moved.tolist(),
                    mesh.body.materials.tolist(),
                    (mesh.body.positions[:, axis] == side * extent).tolist(),
                    strict=True,
                )
                if on
            }
            inner = part.positions[:, axis] != side * extent
            for position, material in zip(
                part.positions[inner].tolist(), part.materials[inner].tolist(), strict=True
            ):
                assert body_material[tuple(position)] == material, (seed, coords, face)
                checked += 1
    assert checked > 0


def test_uniform_chunk_has_empty_transitions() -> None:
    n, step = 4, 2
    density = np.full((n + 3,) * 3, -1.0, dtype=np.float32)
    faces = np.full((6, 2 * n + 1, 2 * n + 1), -1.0, dtype=np.float32)
    mesh = lod_mesh(density, np.zeros((n + 2,) * 3, dtype=np.uint8), faces, step)
    assert mesh.body.is_empty
    assert mesh.body_shifts.shape == (6, 0, 3)
    assert all(part.is_empty and part.materials is not None for part in mesh.transitions)


def test_bad_arguments_raise_specific_errors() -> None:
    n, step = 4, 2
    density = grid(_waves(1.0), (0, 0, 0), -1, n + 3, step)
    materials = materials_of((0, 0, 0), n, step)
    faces = face_density(_waves(1.0), (0, 0, 0), n, step)
    with pytest.raises(InvalidArgumentValue, match="spacing"):
        lod_mesh(density, materials, faces, 1)
    with pytest.raises(InvalidArgumentValue, match="spacing"):
        lod_mesh(density, materials, faces, 6)
    with pytest.raises(InvalidArgumentType, match="spacing"):
        lod_mesh(density, materials, faces, 2.0)  # type: ignore[arg-type]
    with pytest.raises(InvalidArgumentValue, match="face_density"):
        lod_mesh(density, materials, faces[:, :-1], step)
    wrong = faces.copy()
    wrong[3, 2, 4] += 1.0
    with pytest.raises(InvalidArgumentValue, match=r"face_density\[3\]"):
        lod_mesh(density, materials, wrong, step)
    with pytest.raises(InvalidArgumentValue, match="materials_halo"):
        lod_mesh(density, materials[1:], faces, step)
    with pytest.raises(InvalidArgumentType, match="materials_halo"):
        lod_mesh(density, materials.astype(np.int16), faces, step)
    with pytest.raises(InvalidArgumentValue, match="density_halo"):
        lod_mesh(density[:, :-1], materials, faces, step)
    nan = faces.copy()
    nan[0, 1, 1] = np.nan
    with pytest.raises(InvalidArgumentValue, match="finite"):
        lod_mesh(density, materials, nan, step)
