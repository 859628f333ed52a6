"""Marching-cubes case tables, derived at import from one face rule.

A cube has 8 corners and 12 edges. Corner ``c`` sits at offset ``(c & 1, (c >> 1) & 1,
(c >> 2) & 1)`` in (x, y, z) from the cube's lowest corner, and bit ``c`` of a cube's case
index is set when that corner is solid. Each edge is named by its axis (0 = x, 1 = y, 2 = z)
and the offset of its lower corner.

The tables are not typed in by hand: each of the 256 cases is built from the cube's six faces.
On a face, the surface crosses every edge whose two corners differ, and crossings are joined
into segments; segments chain into closed polygons, which are split into triangles. A face
with two solid corners on one diagonal and two air corners on the other is ambiguous; this
table always **separates the solid corners** (each solid corner of such a face is cut off on
its own, so air connects across the face). Because the segments on a face depend only on that
face's four corners, the two cubes sharing a face always cut it the same way, which is what
makes the whole mesh a 2-manifold: every interior face segment is an edge of exactly two
triangles, one in each cube, provided no triangle side inside a cube joins two vertices of
one face (:func:`_triangulate` sees to that). Vertex sets equal those of any classic table
(one vertex per crossed edge); only the triangles joining them may differ on ambiguous cases.

Segments are directed so that, seen from outside the cube, solid lies on their right; the
polygons they chain into then run counter-clockwise seen from the air side, glTF's front face.

Worked example: case 1 (only corner 0 solid) crosses the three edges at corner 0, x-edge 0,
y-edge 4 and z-edge 8, giving one triangle ``(0, 4, 8)`` or a rotation of it.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

CORNER_COUNT = 8
CASE_COUNT = 1 << CORNER_COUNT  # one case per solid/air pattern of the 8 corners
AXIS_COUNT = 3


def _corner_offset(corner: int) -> tuple[int, int, int]:
    """(x, y, z) offset of ``corner`` from the cube's lowest corner."""
    return corner & 1, (corner >> 1) & 1, (corner >> 2) & 1


def _corner_at(offset: tuple[int, int, int]) -> int:
    """Inverse of :func:`_corner_offset`."""
    return offset[0] | (offset[1] << 1) | (offset[2] << 2)


def _build_edges() -> list[tuple[int, tuple[int, int, int]]]:
    """The 12 edges as (axis, lower-corner offset), x-edges first, then y, then z."""
    edges = []
    for axis in range(AXIS_COUNT):
        others = [a for a in range(AXIS_COUNT) if a != axis]
        for step in range(4):
            offset = [0, 0, 0]
            offset[others[0]] = step & 1
            offset[others[1]] = step >> 1
            edges.append((axis, (offset[0], offset[1], offset[2])))
    return edges


_EDGES = _build_edges()


def _edge_between(corner_a: int, corner_b: int) -> int:
    """Index of the edge joining two corners that differ in one coordinate."""
    a, b = _corner_offset(corner_a), _corner_offset(corner_b)
    axis = next(i for i in range(AXIS_COUNT) if a[i] != b[i])
    lower = min(a, b)
    return _EDGES.index((axis, lower))


def _face_loops() -> list[list[int]]:
    """The 6 faces, each as its 4 corners counter-clockwise seen from outside the cube."""
    loops = []
    for axis in range(AXIS_COUNT):
        u, v = (axis + 1) % AXIS_COUNT, (axis + 2) % AXIS_COUNT
        for side in (0, 1):
            square = []
            for du, dv in ((0, 0), (1, 0), (1, 1), (0, 1)):
                offset = [0, 0, 0]
                offset[axis], offset[u], offset[v] = side, du, dv
                square.append(_corner_at((offset[0], offset[1], offset[2])))
            # (u, v, axis) is right-handed, so this square runs counter-clockwise seen from
            # +axis: right for the upper face, reversed for the lower one.
            loops.append(square if side == 1 else square[::-1])
    return loops


_FACE_LOOPS = _face_loops()
_EDGE_BETWEEN = {
    (a, b): _edge_between(a, b)
    for a in range(CORNER_COUNT)
    for b in range(CORNER_COUNT)
    if bin(a ^ b).count("1") == 1
}


def _face_segments(case: int, loop: list[int]) -> list[tuple[int, int]]:
    """Directed segments (from-edge, to-edge) of the surface on one face.

    Walking the face's corners counter-clockwise (seen from outside), a segment starts where
    the walk enters solid and ends at the next crossing, where it leaves solid; so each solid
    run of corners is cut off on its own and solid lies on the segment's right.
    """
    crossings = []
    for k in range(4):
        here, after = loop[k], loop[(k + 1) % 4]
        here_solid, after_solid = bool(case >> here & 1), bool(case >> after & 1)
        if here_solid != after_solid:
            crossings.append((_EDGE_BETWEEN[here, after], after_solid))
    segments = []
    for k, (edge, enters_solid) in enumerate(crossings):
        if enters_solid:
            segments.append((edge, crossings[(k + 1) % len(crossings)][0]))
    return segments


def _edge_faces(edge: int) -> set[tuple[int, int]]:
    """The two cube faces, as (axis, side), that contain ``edge``."""
    axis, offset = _EDGES[edge]
    return {(other, offset[other]) for other in range(AXIS_COUNT) if other != axis}


def _edge_midpoint(edge: int) -> tuple[float, ...]:
    """(x, y, z) midpoint of ``edge`` in cube units, a stand-in for its vertex."""
    axis, offset = _EDGES[edge]
    return tuple(offset[a] + (0.5 if a == axis else 0.0) for a in range(AXIS_COUNT))


_EDGE_FACES = [_edge_faces(edge) for edge in range(len(_EDGES))]
_EDGE_MIDPOINTS = [_edge_midpoint(edge) for edge in range(len(_EDGES))]


def _triangulate(polygon: list[int]) -> list[tuple[int, int, int]]:
    """The triangulation of a surface polygon used in the table, keeping its winding.

    A diagonal must not join two vertices on one cube face: such a pair lies on the two
    segments of an ambiguous face, and the neighbouring cube may join it too, which would give
    one edge four triangles. Among the triangulations left (one always is), the one with the
    shortest diagonals (between edge midpoints) wins, so triangles stay well shaped; ties go to
    the lowest apex. Found by the usual dynamic programme over sub-polygons ``i..j``.
    """
    n = len(polygon)

    def weight(i: int, j: int) -> float:
        if j - i == 1 or (i, j) == (0, n - 1):
            return 0.0  # a side of the polygon, not a diagonal
        if _EDGE_FACES[polygon[i]] & _EDGE_FACES[polygon[j]]:
            return math.inf
        return math.dist(_EDGE_MIDPOINTS[polygon[i]], _EDGE_MIDPOINTS[polygon[j]])

    cost: dict[tuple[int, int], float] = {(i, i + 1): 0.0 for i in range(n - 1)}
    apex: dict[tuple[int, int], int] = {}
    for span in range(2, n):
        for i in range(n - span):
            j = i + span
            options = [
                (cost[i, k] + cost[k, j] + weight(i, k) + weight(k, j), k) for k in range(i + 1, j)
            ]
            cost[i, j], apex[i, j] = min(options)
    if math.isinf(cost[0, n - 1]):
        raise AssertionError(f"polygon {polygon} has no manifold triangulation")

    def triangles(i: int, j: int) -> list[tuple[int, int, int]]:
        if j - i < 2:
            return []
        k = apex[i, j]
        return [*triangles(i, k), (polygon[i], polygon[k], polygon[j]), *triangles(k, j)]

    return triangles(0, n - 1)


def chain_loops(segments: list[tuple[int, int]]) -> list[list[int]]:
    """Directed segments (from, to), each id the start of exactly one, chained into closed
    loops; each loop starts at its smallest id, loops in order of their starts."""
    next_edge = dict(segments)
    loops = []
    while next_edge:
        start = min(next_edge)
        loop = [start]
        edge = next_edge.pop(start)
        while edge != start:
            loop.append(edge)
            edge = next_edge.pop(edge)
        loops.append(loop)
    return loops


def pack_cases(
    per_case: list[list[tuple[int, int, int]]],
) -> tuple[npt.NDArray[np.int8], npt.NDArray[np.uint8]]:
    """The triangles of every case as a read-only (cases, most triangles, 3) int8 table, -1
    padded, and the read-only (cases,) uint8 count of each case's triangles."""
    width = max(len(triangles) for triangles in per_case)
    table = np.full((len(per_case), width, 3), -1, dtype=np.int8)
    for case, triangles in enumerate(per_case):
        for slot, triangle in enumerate(triangles):
            table[case, slot] = triangle
    counts = np.array([len(triangles) for triangles in per_case], dtype=np.uint8)
    table.flags.writeable = False
    counts.flags.writeable = False
    return table, counts


def _case_triangles(case: int) -> list[tuple[int, int, int]]:
    """Triangles (as edge triples) of one case: face segments chained into polygons."""
    segments = [seg for loop in _FACE_LOOPS for seg in _face_segments(case, loop)]
    return [t for polygon in chain_loops(segments) for t in _triangulate(polygon)]


EDGE_AXIS = np.array([axis for axis, _ in _EDGES], dtype=np.int64)
"""(12,) int64: axis of each edge (0 = x, 1 = y, 2 = z)."""
EDGE_OFFSET = np.array([offset for _, offset in _EDGES], dtype=np.int64)
"""(12, 3) int64: (x, y, z) offset of each edge's lower corner from the cube's lowest corner."""
CORNER_OFFSET = np.array([_corner_offset(c) for c in range(CORNER_COUNT)], dtype=np.int64)
"""(8, 3) int64: (x, y, z) offset of each corner; bit ``c`` of a case is corner ``c``."""
TRIANGLES, TRIANGLE_COUNT = pack_cases([_case_triangles(case) for case in range(CASE_COUNT)])
"""TRIANGLES: (256, MAX_TRIANGLES, 3) int8 edge indices, -1 padded; TRIANGLE_COUNT: (256,) uint8."""
MAX_TRIANGLES_PER_CUBE = TRIANGLES.shape[1]

for _table in (EDGE_AXIS, EDGE_OFFSET, CORNER_OFFSET):
    _table.flags.writeable = False
