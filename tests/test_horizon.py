"""The LOD ring layout (worldgen.tools.horizon): aligned nested squares, levels one apart."""

from __future__ import annotations

import pytest

from worldgen.tools import horizon

N = horizon.CHUNK_SIZE
CAMERAS = [(0, 0), (1000, -77), (-5003, 2049), (31, 33)]


def extent(column: horizon.Column) -> tuple[int, int, int, int]:
    lod, cx, cz = column
    side = N << lod
    return cx * side, cz * side, (cx + 1) * side, (cz + 1) * side


def test_reaches_double_from_128_and_end_at_the_radius() -> None:
    assert horizon.reaches(4096) == [128, 256, 512, 1024, 2048, 4096]
    assert horizon.reaches(1000) == [128, 256, 512, 1000]
    assert horizon.reaches(100) == [100]
    for bad in (0, -1, 128 * 64 + 1):
        with pytest.raises(ValueError, match="radius"):
            horizon.reaches(bad)


def test_worked_example_at_the_origin() -> None:
    rings = horizon.squares(0, 0, 4096)
    assert [(s.lod, s.x0, s.z0, s.x1, s.z1) for s in rings] == [
        (k, -(128 << k), -(128 << k), 128 << k, 128 << k) for k in range(6)
    ]
    columns = horizon.columns(0, 0, 4096)
    assert [sum(c[0] == k for c in columns) for k in range(6)] == [64, 48, 48, 48, 48, 48]
    assert columns[0] in {(0, -1, -1), (0, 0, -1), (0, -1, 0), (0, 0, 0)}  # nearest first


@pytest.mark.parametrize(("x", "z"), CAMERAS)
@pytest.mark.parametrize("radius", [4096, 1500, 300])
def test_squares_are_aligned_nested_with_a_spare_ring_and_reach_far_enough(
    x: int, z: int, radius: int
) -> None:
    rings = horizon.squares(x, z, radius)
    for square, reach in zip(rings, horizon.reaches(radius), strict=True):
        last = square.lod == len(rings) - 1
        grid = N << (square.lod if last else square.lod + 1)
        assert all(v % grid == 0 for v in (square.x0, square.z0, square.x1, square.z1))
        assert square.x0 <= x - reach
        assert x + reach <= square.x1
        assert square.z0 <= z - reach
        assert z + reach <= square.z1
        if square.lod:
            inner, spare = rings[square.lod - 1], N << square.lod
            assert square.x0 <= inner.x0 - spare
            assert inner.x1 + spare <= square.x1
            assert square.z0 <= inner.z0 - spare
            assert inner.z1 + spare <= square.z1


@pytest.mark.parametrize(("x", "z"), CAMERAS)
def test_columns_tile_the_outer_square_once_and_faces_meet_per_the_rule(x: int, z: int) -> None:
    rings = horizon.squares(x, z, 4096)
    columns = horizon.columns(x, z, 4096)
    assert len(set(columns)) == len(columns)
    # Every 32-block cell of the outer square is covered by exactly one column.
    owner: dict[tuple[int, int], horizon.Column] = {}
    for column in columns:
        x0, z0, x1, z1 = extent(column)
        for bz in range(z0, z1, N):
            for bx in range(x0, x1, N):
                assert (bx, bz) not in owner
                owner[(bx, bz)] = column
    outer = rings[-1]
    assert len(owner) == ((outer.x1 - outer.x0) // N) * ((outer.z1 - outer.z0) // N)
    for column in columns:
        lod = column[0]
        x0, z0, x1, z1 = extent(column)
        outside = {
            "-x": [(x0 - N, bz) for bz in range(z0, z1, N)],
            "+x": [(x1, bz) for bz in range(z0, z1, N)],
            "-z": [(bx, z0 - N) for bx in range(x0, x1, N)],
            "+z": [(bx, z1) for bx in range(x0, x1, N)],
        }
        finer = []
        for face, cells in outside.items():
            neighbours = {owner[cell] for cell in cells if cell in owner}
            if not neighbours:
                continue  # the edge of the view
            levels = {n[0] for n in neighbours}
            assert len(levels) == 1, (column, face)
            level = levels.pop()
            assert abs(level - lod) <= 1, (column, face)
            if level == lod - 1:
                assert len(neighbours) == 2  # two columns: with two chunks each, 2 x 2
                finer.append(face)
            elif level == lod:
                assert len(neighbours) == 1
            else:  # coarser: this face lies inside half of the neighbour's face
                assert len(neighbours) == 1
        assert horizon.finer_faces(rings, column) == finer
