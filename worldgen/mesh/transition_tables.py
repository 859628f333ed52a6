"""Transition-cell case tables (Transvoxel), derived at import from the same face rule as
:mod:`worldgen.mesh.tables`.

A transition cell joins one face of a coarse cell (spacing ``s``) to the four fine cells
(spacing ``s/2``) of the finer chunk across that face. It is a polyhedron in a frame ``(p, q,
d)``: ``p`` and ``q`` run along the face in fine units (0..2), ``d`` runs inward from the face
(0 on the face, 1 on the cell's inner side; the frame is right-handed). Its samples:

- 9 **front** samples on the face, ``(p, q)`` for ``p, q`` in 0..2; bit ``3 * p + q`` of a case
  is set when sample ``(p, q)`` is solid, so there are 512 cases;
- 4 **back** samples on the inner side at the four corners ``(0, 0), (0, 2), (2, 0), (2, 2)``,
  whose values are those of the front corners (they are the coarse chunk's samples).

Its faces: the front (4 fine squares), the back (1 coarse square), and 4 sides, each with 3
front samples and 2 back samples. A back sample equals the front corner it faces, so the
surface never crosses a front-to-back edge. The crossed edges are the 12 fine edges of the
front and the 4 coarse edges of the back; each lies on exactly two faces of the polyhedron.

On every face the surface's segments are found by the rule of :mod:`worldgen.mesh.tables`:
walking the face's samples counter-clockwise seen from outside the cell, a segment runs from
each crossing where the walk enters solid to the next crossing (solid corners of an ambiguous
square are separated). That depends only on the face's own samples, so a fine square of the
front is cut exactly as the finer chunk's cube face on it, the back exactly as the coarse
chunk's cube face, and a side exactly as the side of the neighbouring transition cell. Segments
chain into closed loops, each triangulated with no diagonal joining two vertices of the back or
of one side (so an edge never gets more than two triangles) and, where possible, none joining
two front vertices (triangles lying in the face plane are kept to loops that lie wholly on the
front, the flat caps over the finer chunk's bumps, and those avoid triangles that are flat when
the vertices sit at edge midpoints). Segments leave solid on their right seen from outside, so
the triangles run counter-clockwise seen from the air side, normals from solid into air.

Vertex slots (edge ids), each a pair of samples, lower coordinate first:

- 0..5: front p-edges from ``(p, q)`` to ``(p + 1, q)`` (``p`` in 0..1, ``q`` in 0..2), id
  ``3 * p + q``;
- 6..11: front q-edges from ``(p, q)`` to ``(p, q + 1)`` (``p`` in 0..2, ``q`` in 0..1), id
  ``6 + 2 * p + q``;
- 12, 13: back p-edges from ``(0, q)`` to ``(2, q)`` for ``q`` = 0, 2;
- 14, 15: back q-edges from ``(p, 0)`` to ``(p, 2)`` for ``p`` = 0, 2.

Worked example: case 1 (only front corner (0, 0) solid) crosses front edges 0 (p-edge at
(0, 0)) and 6 (q-edge at (0, 0)) and back edges 12 and 14: one quadrilateral 0, 6, 14, 12
(a front segment, a side segment, the back segment, a side segment), split along the diagonal
6-12 into ``(0, 6, 12)`` and ``(6, 14, 12)``.
"""

from __future__ import annotations

import functools
import math

from worldgen.mesh.tables import chain_loops, pack_cases

FRONT_SAMPLES = 9
CASE_COUNT = 1 << FRONT_SAMPLES  # one case per solid/air pattern of the 9 front samples
_BACK_CORNERS = ((0, 0), (0, 2), (2, 0), (2, 2))
_FRONT_PLANE_PENALTY = 1000.0  # cost of a diagonal joining two front vertices (see module doc)
_FLAT_PENALTY = 1.0e6  # cost of a triangle whose corners are collinear at the edge midpoints

Sample = tuple[str, int, int]  # ("f" | "b", p, q)


def _front(p: int, q: int) -> Sample:
    return ("f", p, q)


def _back(p: int, q: int) -> Sample:
    return ("b", p, q)


def _build_edges() -> list[tuple[Sample, Sample]]:
    """The 16 vertex slots as (lower sample, upper sample), in the documented order."""
    edges = [(_front(p, q), _front(p + 1, q)) for p in range(2) for q in range(3)]
    edges += [(_front(p, q), _front(p, q + 1)) for p in range(3) for q in range(2)]
    edges += [(_back(0, q), _back(2, q)) for q in (0, 2)]
    edges += [(_back(p, 0), _back(p, 2)) for p in (0, 2)]
    return edges


_EDGES = _build_edges()
_EDGE_OF = {frozenset(pair): index for index, pair in enumerate(_EDGES)}
EDGE_COUNT = len(_EDGES)


def _point(sample: Sample) -> tuple[float, float, float]:
    """(p, q, d) of a sample in fine units."""
    kind, p, q = sample
    return float(p), float(q), 0.0 if kind == "f" else 1.0


def _newell(loop: list[Sample]) -> tuple[float, float, float]:
    """Newell's normal of a planar polygon (its direction follows the loop's winding)."""
    nx = ny = nz = 0.0
    points = [_point(sample) for sample in loop]
    for k, (x0, y0, z0) in enumerate(points):
        x1, y1, z1 = points[(k + 1) % len(points)]
        nx += (y0 - y1) * (z0 + z1)
        ny += (z0 - z1) * (x0 + x1)
        nz += (x0 - x1) * (y0 + y1)
    return nx, ny, nz


def _oriented(loop: list[Sample], outward: tuple[int, int, int]) -> list[Sample]:
    """``loop`` wound counter-clockwise seen from the side ``outward`` points to."""
    normal = _newell(loop)
    if sum(n * o for n, o in zip(normal, outward, strict=True)) < 0:
        return loop[::-1]
    return loop


def _cell_faces() -> list[list[Sample]]:
    """The polyhedron's 9 faces as sample loops, counter-clockwise seen from outside.

    Order: the 4 front squares, the back, then the sides p = 0, p = 2, q = 0, q = 2.
    """
    faces = [
        _oriented(
            [_front(p, q), _front(p + 1, q), _front(p + 1, q + 1), _front(p, q + 1)], (0, 0, -1)
        )
        for p in range(2)
        for q in range(2)
    ]
    faces.append(_oriented([_back(0, 0), _back(2, 0), _back(2, 2), _back(0, 2)], (0, 0, 1)))
    for p, outward in ((0, -1), (2, 1)):
        side = [_front(p, 0), _front(p, 1), _front(p, 2), _back(p, 2), _back(p, 0)]
        faces.append(_oriented(side, (outward, 0, 0)))
    for q, outward in ((0, -1), (2, 1)):
        side = [_front(0, q), _front(1, q), _front(2, q), _back(2, q), _back(0, q)]
        faces.append(_oriented(side, (0, outward, 0)))
    return faces


CELL_FACES = _cell_faces()
FRONT_FACES = frozenset(range(4))
"""Indices in :data:`CELL_FACES` of the front squares (the rest: back, then the four sides)."""


def _solid(case: int, sample: Sample) -> bool:
    """Whether ``sample`` is solid in ``case`` (a back sample has its front corner's value)."""
    _, p, q = sample
    return bool(case >> (3 * p + q) & 1)


def face_segments(case: int, loop: list[Sample]) -> list[tuple[int, int]]:
    """Directed segments (from-edge, to-edge) of the surface on one face of the cell.

    Walking the face counter-clockwise seen from outside, a segment starts where the walk
    enters solid and ends at the next crossing, so solid lies on its right.
    """
    crossings = []
    for k, here in enumerate(loop):
        after = loop[(k + 1) % len(loop)]
        after_solid = _solid(case, after)
        if _solid(case, here) != after_solid:
            crossings.append((_EDGE_OF[frozenset((here, after))], after_solid))
    return [
        (edge, crossings[(k + 1) % len(crossings)][0])
        for k, (edge, enters_solid) in enumerate(crossings)
        if enters_solid
    ]


def _edge_faces(edge: int) -> frozenset[int]:
    """The two faces (indices into :data:`CELL_FACES`) that contain ``edge``."""
    lower, upper = _EDGES[edge]
    return frozenset(
        index
        for index, loop in enumerate(CELL_FACES)
        if lower in loop
        and upper in loop
        and abs(loop.index(lower) - loop.index(upper)) in (1, len(loop) - 1)
    )


EDGE_FACES = tuple(_edge_faces(edge) for edge in range(EDGE_COUNT))
"""For each vertex slot, the two cell faces it lies on."""
_MIDPOINTS = [
    tuple((a + b) / 2 for a, b in zip(_point(lo), _point(hi), strict=True)) for lo, hi in _EDGES
]


def _on_front(edge: int) -> bool:
    return bool(EDGE_FACES[edge] & FRONT_FACES)


def _triangulate(polygon: list[int]) -> list[tuple[int, int, int]]:
    """Triangulate one loop, keeping its winding (as ``tables._triangulate``).

    A diagonal joining two vertices of the back or of one side is forbidden (those faces are
    shared with a body cube or the next transition cell, which might join the same two
    vertices); on the front, which only the finer chunk's cube faces share and they never
    join two vertices of one face, a diagonal is allowed but costs
    :data:`_FRONT_PLANE_PENALTY` on top of its length, and a triangle that is flat when its
    corners sit at the edge midpoints (where saturated densities put them) costs
    :data:`_FLAT_PENALTY`. The cheapest triangulation wins, ties to the lowest apex.
    """
    n = len(polygon)

    @functools.cache
    def weight(i: int, j: int) -> float:
        if j - i == 1 or (i, j) == (0, n - 1):
            return 0.0
        a, b = polygon[i], polygon[j]
        if (EDGE_FACES[a] & EDGE_FACES[b]) - FRONT_FACES:
            return math.inf
        penalty = _FRONT_PLANE_PENALTY if _on_front(a) and _on_front(b) else 0.0
        return penalty + math.dist(_MIDPOINTS[a], _MIDPOINTS[b])

    def flatness(i: int, k: int, j: int) -> float:
        a, b, c = (_MIDPOINTS[polygon[m]] for m in (i, k, j))
        u = (b[0] - a[0], b[1] - a[1], b[2] - a[2])
        w = (c[0] - a[0], c[1] - a[1], c[2] - a[2])
        cross = (u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0])
        return _FLAT_PENALTY if cross == (0.0, 0.0, 0.0) else 0.0

    cost: dict[tuple[int, int], float] = {(i, i + 1): 0.0 for i in range(n - 1)}
    apex: dict[tuple[int, int], int] = {}
    for span in range(2, n):
        for i in range(n - span):
            j = i + span
            cost[i, j], apex[i, j] = min(
                (cost[i, k] + cost[k, j] + weight(i, k) + weight(k, j) + flatness(i, k, j), k)
                for k in range(i + 1, j)
            )
    if math.isinf(cost[0, n - 1]):
        raise AssertionError(f"transition loop {polygon} has no manifold triangulation")

    def triangles(i: int, j: int) -> list[tuple[int, int, int]]:
        if j - i < 2:
            return []
        k = apex[i, j]
        return [*triangles(i, k), (polygon[i], polygon[k], polygon[j]), *triangles(k, j)]

    return triangles(0, n - 1)


def case_segments(case: int) -> list[tuple[int, int]]:
    """Every directed face segment of ``case``, over all faces of the cell."""
    return [segment for loop in CELL_FACES for segment in face_segments(case, loop)]


def _case_triangles(case: int) -> list[tuple[int, int, int]]:
    """Triangles (as vertex-slot triples) of one case."""
    return [t for polygon in chain_loops(case_segments(case)) for t in _triangulate(polygon)]


TRANSITION_TRIANGLES, TRANSITION_TRIANGLE_COUNT = pack_cases(
    [_case_triangles(case) for case in range(CASE_COUNT)]
)
"""TRANSITION_TRIANGLES: (512, MAX, 3) int8 vertex slots, -1 padded, counter-clockwise seen from
the air side in the right-handed (p, q, d) frame; TRANSITION_TRIANGLE_COUNT: (512,) uint8."""
