"""Level-of-detail chunks: bounds, the bit-exact sample identity, faces, and their materials."""

from __future__ import annotations

import dataclasses
import functools
import random
from collections.abc import Mapping
from typing import Any

import numpy as np
import numpy.typing as npt
import pytest

from worldgen import World
from worldgen.errors import (
    ChunkOutOfBounds,
    InvalidArgumentType,
    InvalidArgumentValue,
    LevelOutOfRange,
)
from worldgen.terrain import density as density_field
from worldgen.terrain import materials, presets
from worldgen.terrain import world as world_module
from worldgen.terrain.lod import FACES, MAX_LOD
from worldgen.terrain.topdown import top_surface

N = 32
LEVELS = range(1, MAX_LOD + 1)


@functools.cache
def _world(preset: str, seed: int = 11) -> World:
    return World(seed, preset)


class Fine:
    """LOD-0 density and materials at any world point, from the LOD-0 chunks holding it.

    Chunks past the world's y bounds are generated too (coarse halos reach beyond them).
    """

    def __init__(self, world: World) -> None:
        self.world = world

    @functools.cache  # noqa: B019 - one Fine per test, dropped with it
    def chunk(
        self, cx: int, cy: int, cz: int
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.uint8]]:
        n = self.world.chunk_size
        halo, ids, _ = self.world._generate((cx * n, cy * n, cz * n))
        return halo[1 : n + 2, 1 : n + 2, 1 : n + 2], ids[1 : n + 1, 1 : n + 1, 1 : n + 1]

    def _locate(self, x: int, y: int, z: int) -> tuple[tuple[int, int, int], tuple[int, ...]]:
        n = self.world.chunk_size
        coords = (x // n, y // n, z // n)
        return coords, (y - coords[1] * n, z - coords[2] * n, x - coords[0] * n)

    def density(self, x: int, y: int, z: int) -> np.float32:
        coords, index = self._locate(x, y, z)
        value: np.float32 = self.chunk(*coords)[0][index]
        return value

    def material(self, x: int, y: int, z: int) -> int:
        coords, index = self._locate(x, y, z)
        return int(self.chunk(*coords)[1][index])


def _surface_cy(world: World, cx: int, cz: int, lod: int) -> int:
    """The lowest cy at level ``lod`` whose chunk holds both solid and air samples."""
    span = world.chunk_size << lod
    low, high = world.config.min_y // span, -(-world.config.max_y // span)
    for cy in range(low, high):
        density = world.chunk(cx, cy, cz, lod=lod).density
        if (density > 0).any() and (density <= 0).any():
            return cy
    return low


def _halo_points(chunk_origin: tuple[int, int, int], spacing: int) -> npt.NDArray[np.int64]:
    """(N+3, N+3, N+3, 3) world (x, y, z) of a chunk's density_halo samples, [y, z, x]."""
    axis = np.arange(-1, N + 2, dtype=np.int64) * spacing
    y, z, x = np.meshgrid(
        axis + chunk_origin[1], axis + chunk_origin[2], axis + chunk_origin[0], indexing="ij"
    )
    return np.stack([x, y, z], axis=-1)


def _assert_matches_lod0(world: World, chunk_coords: tuple[int, int, int], lod: int) -> int:
    """Compare a LOD chunk's halo density with LOD 0 at its world points; count points."""
    fine = Fine(world)
    chunk = world.chunk(*chunk_coords, lod=lod)
    points = _halo_points(chunk.origin, chunk.spacing)
    n = world.chunk_size
    # Every sample inside three LOD-0 chunks (at the minimum corner, the middle and the far
    # halo corner), plus random samples anywhere in the halo.
    chosen: list[tuple[int, ...]] = []
    for corner in (points[0, 0, 0], points[N // 2, N // 2, N // 2], points[-1, -1, -1]):
        low = (np.asarray(corner) // n) * n
        inside = np.all((points >= low) & (points <= low + n), axis=-1)
        chosen.extend(map(tuple, np.argwhere(inside)))
    rng = random.Random(lod)
    chosen.extend(tuple(rng.randrange(N + 3) for _ in range(3)) for _ in range(40))
    for index in chosen:
        x, y, z = (int(v) for v in points[index])
        expected = fine.density(x, y, z)
        got = chunk.density_halo[index]
        assert got.tobytes() == expected.tobytes(), (lod, index, (x, y, z), got, expected)
    return len(chosen)


# --- arguments and bounds ------------------------------------------------------------------


@pytest.mark.parametrize("bad", [1.0, True, "1", None, np.bool_(True), 2.5])
def test_lod_must_be_an_int(bad: object) -> None:
    world = _world("default")
    for call in (world.chunk, world.check_chunk):
        with pytest.raises(InvalidArgumentType) as error:
            call(0, 0, 0, lod=bad)
        assert error.value.parameter == "lod"


@pytest.mark.parametrize("bad", [-1, MAX_LOD + 1, 100])
def test_lod_out_of_range_names_the_bound(bad: int) -> None:
    with pytest.raises(LevelOutOfRange, match=rf"\[0, {MAX_LOD}\]") as error:
        _world("default").chunk(0, 0, 0, lod=bad)
    assert error.value.parameter == "lod"
    assert isinstance(error.value, ValueError)


def test_numpy_lod_is_accepted() -> None:
    chunk = _world("default").chunk(0, 0, 0, lod=np.int64(2))
    assert (chunk.lod, chunk.spacing) == (2, 4)
    assert type(chunk.lod) is int


@pytest.mark.parametrize("lod", range(MAX_LOD + 1))
def test_bounds_scale_with_the_level(lod: int) -> None:
    world = _world("default")  # y in [-256, 384)
    span = N << lod
    limit = 2**25 // span
    low, high = -256 // span, -(-384 // span)
    assert world.check_chunk(limit - 1, high - 1, -limit, lod) == (limit - 1, high - 1, -limit)
    assert world.check_chunk(0, low, 0, lod) == (0, low, 0)
    for coords, name, bound in (
        ((limit, 0, 0), "cx", f"[{-limit}, {limit - 1}]"),
        ((0, 0, -limit - 1), "cz", f"[{-limit}, {limit - 1}]"),
        ((0, high, 0), "cy", f"[{low}, {high - 1}]"),
        ((0, low - 1, 0), "cy", f"[{low}, {high - 1}]"),
    ):
        with pytest.raises(ChunkOutOfBounds) as error:
            world.chunk(*coords, lod=lod)
        assert error.value.parameter == name
        assert bound in str(error.value)
        if lod:
            assert f"lod {lod}" in str(error.value)


@pytest.mark.parametrize("lod", range(MAX_LOD + 1))
def test_levels_cover_the_world_height(lod: int) -> None:
    world = _world("default")
    span = N << lod
    low, high = -256 // span, -(-384 // span)
    assert low * span <= world.config.min_y
    assert high * span >= world.config.max_y


@pytest.mark.parametrize("lod", [0, 1, 3, 6])
def test_chunk_contract_at_every_level(lod: int) -> None:
    world = _world("default")
    cy = _surface_cy(world, -3, 2, lod)
    chunk = world.chunk(-3, cy, 2, lod=lod)
    s = 2**lod
    assert (chunk.lod, chunk.spacing) == (lod, s)
    assert chunk.origin == (-3 * N * s, cy * N * s, 2 * N * s)
    assert chunk.density.shape == (N + 1,) * 3
    assert chunk.density.dtype == np.float32
    assert chunk.density_halo.shape == (N + 3,) * 3
    assert chunk.materials.shape == (N,) * 3
    assert chunk.materials.dtype == np.uint8
    assert chunk.materials_halo.shape == (N + 2,) * 3
    solid = chunk.density[:-1, :-1, :-1] > 0
    ids = chunk.materials
    assert np.array_equal(solid, (ids != materials.AIR) & (ids != materials.WATER))
    ys = chunk.origin[1] + s * np.arange(N)[:, None, None]
    assert not ((ids == materials.WATER) & (ys >= world.config.sea_level)).any()
    assert (chunk.face_density is None) == (lod == 0)
    mesh = chunk.mesh()
    if mesh.vertex_count:
        assert mesh.positions.min() >= 0.0
        assert mesh.positions.max() <= N * s


# --- the bit-exact identity ----------------------------------------------------------------


@pytest.mark.parametrize("preset", presets.names())
@pytest.mark.parametrize("lod", LEVELS)
def test_lod_density_equals_lod0_bit_for_bit(preset: str, lod: int) -> None:
    world = _world(preset)
    cx, cz = -1, -2  # negative coordinates: floor division, cells below zero
    cy = _surface_cy(world, cx, cz, lod)
    assert _assert_matches_lod0(world, (cx, cy, cz), lod) > 40


@pytest.mark.parametrize("lod", [1, 2, 4])
def test_lod_density_equals_lod0_in_caves(lod: int) -> None:
    world = _world("default", 3)
    span = N << lod
    # Below the surface, above caves.min_y: the cave noise is evaluated.
    cy = max(world.config.caves.min_y // span + 1, world.config.min_y // span)
    chunk = world.chunk(5, cy, -7, lod=lod)
    assert chunk.uniform is None
    _assert_matches_lod0(world, (5, cy, -7), lod)


def test_lattice_has_no_negative_zero() -> None:
    """The premise of skipping a lattice-aligned sample's upper point (density.py)."""
    for preset in presets.names():
        world = _world(preset)
        packed = world._packed
        cell = world.config.cell_width
        xs = np.arange(-40, 41, dtype=np.int64) * cell
        ys = np.arange(-8, 9, dtype=np.int64) * world.config.cell_height
        columns = density_field.sparse_column_grid(
            packed.layers,
            packed.seeds,
            packed.tables,
            packed.splines,
            packed.spline_counts,
            packed.scalars,
            xs,
            xs,
        )
        for lattice in density_field.sparse_lattice_grid(
            packed.layers, packed.seeds, packed.tables, packed.scalars, xs, ys, xs, *columns
        ):
            assert not ((lattice == 0.0) & np.signbit(lattice)).any(), preset


def test_axis_cells_skip_the_upper_point_only_when_aligned() -> None:
    points = np.array([-9, -8, -6, -4, 0, 2, 4, 6, 8], dtype=np.int64)
    lattice, lower, upper, fractions = density_field.axis_cells(points, 4)
    assert lattice.tolist() == [-12, -8, -4, 0, 4, 8]
    assert lower.tolist() == [0, 1, 1, 2, 3, 3, 4, 4, 5]
    assert upper.tolist() == [1, -1, 2, -1, -1, 4, -1, 5, -1]
    assert fractions.tolist() == [0.75, 0.0, 0.5, 0.0, 0.0, 0.5, 0.0, 0.5, 0.0]
    aligned = density_field.axis_cells(np.arange(-64, 65, 16, dtype=np.int64), 4)
    assert aligned[0].size == 9
    assert (aligned[2] == -1).all()


def test_skipping_the_upper_point_keeps_the_sign_of_zero() -> None:
    """``a + 0 * (b - a)`` is ``a`` except for a == -0.0, which the lattice never holds."""
    _, x_lower, x_upper, x_fractions = density_field.axis_cells(np.array([0, 2], np.int64), 4)
    _, lower, upper, fractions = density_field.axis_cells(np.array([0], np.int64), 4)
    cells = ((x_lower, x_upper, x_fractions), (lower, upper, fractions), (lower, upper, fractions))
    for a, b in ((0.0, 1.0), (0.0, -1.0), (1.5, -2.0), (-2.0, 0.0), (-0.0, 1.0)):
        lattice = np.broadcast_to(np.array([a, b]), (2, 2, 2)).copy()
        sparse = density_field.sparse_interpolate(lattice, *cells)
        dense = density_field.interpolate(lattice, (0, 0, 0), 4, 4, (0, 0, 0), (1, 1, 3))
        assert sparse[0, 0, 1].tobytes() == dense[0, 0, 2].tobytes()  # fraction 0.5
        same = sparse[0, 0, 0].tobytes() == dense[0, 0, 0].tobytes()  # fraction 0: skipped
        # -0.0 + 0 * (1 - -0.0) is +0.0: the one case where skipping would change a bit.
        assert same == (np.signbit(a) == np.signbit(dense[0, 0, 0]))
        assert same or (a, b) == (-0.0, 1.0)


@pytest.mark.parametrize("preset", ["default", "flat"])
@pytest.mark.parametrize("lod", LEVELS)
def test_uniform_shortcuts_are_exact_at_every_level(preset: str, lod: int) -> None:
    """Sky and deep-rock chunks, proved uniform without noise, equal their full computation.

    Beyond the world's y range too (the bounds only limit requests), so every level has both.
    """
    world = _world(preset)
    s = 2**lod
    span = N * s
    limit = world.config.density_limit
    sky = -(-int(world._surface_high) // span) + 1
    deep = int(world.config.min_y) // span - 1
    seen = []
    for cy, value in ((sky, -limit), (sky - 1, -limit), (deep, limit), (deep + 1, limit)):
        origin = (4 * span, cy * span, -5 * span)
        density, ids, uniform = world._generate_sparse(origin, s)
        full_density, full_ids, full_uniform = world._generate_sparse(origin, s, skip_uniform=False)
        assert full_uniform is None
        assert density.tobytes() == full_density.tobytes()
        assert ids.tobytes() == full_ids.tobytes()
        if uniform is not None:
            assert uniform == value
            seen.append(value)
    assert -limit in seen
    assert limit in seen


# --- faces ---------------------------------------------------------------------------------


def _finer_plane(world: World, chunk_coords: tuple[int, int, int], lod: int, face: int) -> None:
    """Check face ``face`` of a LOD chunk against its own samples and the finer neighbours."""
    chunk = world.chunk(*chunk_coords, lod=lod)
    n = world.chunk_size
    faces = chunk.face_density
    assert faces is not None
    assert faces.shape == (6, 2 * N + 1, 2 * N + 1)
    assert faces.dtype == np.float32
    plane = faces[face]
    axis, high = divmod(face, 2)  # axis 0 x, 1 y, 2 z
    array_axis = (2, 0, 1)[axis]
    own = np.take(chunk.density, N if high else 0, axis=array_axis)
    assert plane[::2, ::2].tobytes() == own.tobytes()
    # The four LOD-(k-1) chunks just outside this face, each covering a quarter of it.
    fine_coords = [2 * c for c in chunk_coords]
    fine_coords[axis] += 2 if high else -1
    in_plane = [a for a in (1, 2, 0) if a != axis]  # [y, z, x] without the normal
    for a in range(2):
        for b in range(2):
            coords = list(fine_coords)
            coords[in_plane[0]] += a
            coords[in_plane[1]] += b
            # Generated past the world's y bounds where need be (the coarse levels span them).
            span = n << (lod - 1)
            origin = (coords[0] * span, coords[1] * span, coords[2] * span)
            halo, _, _ = (
                world._generate(origin)
                if lod == 1
                else world._generate_sparse(origin, 2 ** (lod - 1))
            )
            fine = np.take(halo[1:-1, 1:-1, 1:-1], 0 if high else N, axis=array_axis)
            part = plane[a * N : a * N + N + 1, b * N : b * N + N + 1]
            assert part.tobytes() == fine.tobytes(), (FACES[face], a, b)


@pytest.mark.parametrize("lod", LEVELS)
def test_face_density_matches_own_and_finer_samples(lod: int) -> None:
    world = _world("default")
    cy = _surface_cy(world, -2, 1, lod)
    for face in range(len(FACES)):
        _finer_plane(world, (-2, cy, 1), lod, face)


def test_face_density_of_uniform_chunks() -> None:
    world = _world("default")
    chunk = world.chunk(0, 5, 0, lod=1)  # y from 320: above every surface (188)
    assert chunk.uniform is not None
    faces = chunk.face_density
    assert faces is not None
    assert (faces == chunk.uniform).all()
    assert not faces.flags.writeable
    assert world.chunk(0, 0, 0).face_density is None


def test_face_order() -> None:
    assert FACES == ("-x", "+x", "-y", "+y", "-z", "+z")


# --- materials from afar -------------------------------------------------------------------


def _top_voxels(chunk_density: npt.NDArray[np.float32]) -> npt.NDArray[np.int64]:
    """(N, N) index of the highest solid voxel in each column (-1 if none)."""
    solid = chunk_density[:-1, :-1, :-1] > 0
    highest = N - 1 - np.argmax(solid[::-1], axis=0)
    return np.where(solid.any(axis=0), highest, -1)


def _match_rates(world: World, lod: int, columns: list[tuple[int, int]]) -> tuple[float, float]:
    """Share of top-surface columns whose LOD material equals the LOD-0 top material.

    For each LOD chunk column whose LOD-0 top (``top_surface``) lies inside the chunk, the
    LOD mesh shows the material of the highest solid LOD voxel (the solid end of the
    vertical edge through the surface). Returns (this rule, the min-corner rule).
    """
    fine = Fine(world)
    ours = corner = total = 0
    s = 2**lod
    for cx, cz in columns:
        xs = cx * N * s + s * np.arange(N)
        zs = cz * N * s + s * np.arange(N)
        truth = top_surface(world, xs, zs, threads=1)
        # The chunks of this column that hold LOD-0 tops.
        for level_cy in np.unique(truth.height // (N * s)).tolist():
            chunk = world.chunk(cx, level_cy, cz, lod=lod)
            top = _top_voxels(chunk.density)
            y_low, y_high = chunk.origin[1], chunk.origin[1] + N * s
            for k in range(N):
                for i in range(N):
                    if not y_low <= truth.height[k, i] < y_high or top[k, i] < 0:
                        continue
                    if (chunk.density[top[k, i] + 1 :, k, i] > 0).any():
                        continue  # an overhang inside the chunk hides it
                    total += 1
                    expected = int(truth.material[k, i])
                    y = int(chunk.origin[1] + s * top[k, i])
                    ours += int(chunk.materials[top[k, i], k, i]) == expected
                    corner += fine.material(int(xs[i]), y, int(zs[k])) == expected
    assert total > 500, total
    return ours / total, corner / total


@pytest.mark.parametrize("lod", [2, 3, 4])
def test_lod_materials_look_like_lod0_from_afar(lod: int) -> None:
    world = _world("default", 2024)
    # Grassland, a coast and sea floor (picked from the map of seed 2024).
    columns = {2: [(-1, -3), (1, -2), (0, 0)], 3: [(4, -1), (2, 3), (0, 0)], 4: [(-3, -3), (0, 0)]}[
        lod
    ]
    ours, corner = _match_rates(world, lod, columns)
    print(
        f"lod {lod}: top material matches LOD 0 in {ours:.1%} (surface rules on LOD samples)"
        f" vs {corner:.1%} (LOD-0 voxel at the minimum corner)"
    )
    assert ours >= corner + 0.4
    assert ours >= 0.75


@pytest.mark.parametrize(("cell_width", "cell_height", "chunk_size"), [(2, 8, 16), (8, 2, 64)])
@pytest.mark.parametrize("lod", [1, 2, 3])
def test_other_lattices_and_chunk_sizes(
    cell_width: int, cell_height: int, chunk_size: int, lod: int
) -> None:
    """Cells of unequal width and height, and other N: the identity and the faces still hold."""
    config = dataclasses.replace(
        presets.get("default"),
        cell_width=cell_width,
        cell_height=cell_height,
        chunk_size=chunk_size,
    )
    world = World.from_config(config, 99)
    cy = _surface_cy(world, -1, 0, lod)
    fine = Fine(world)
    chunk = world.chunk(-1, cy, 0, lod=lod)
    n, s = chunk_size, chunk.spacing
    rng = random.Random(lod)
    for _ in range(60):
        j, k, i = (rng.randrange(n + 3) for _ in range(3))
        x, y, z = (chunk.origin[a] + (index - 1) * s for a, index in ((0, i), (1, j), (2, k)))
        assert chunk.density_halo[j, k, i].tobytes() == fine.density(x, y, z).tobytes()
    faces = chunk.face_density
    assert faces is not None
    assert faces.shape == (6, 2 * n + 1, 2 * n + 1)
    half = s // 2
    for face in range(6):
        axis, high = divmod(face, 2)
        rows, columns = (a for a in (1, 2, 0) if a != axis)
        for _ in range(20):
            m, p = rng.randrange(2 * n + 1), rng.randrange(2 * n + 1)
            point = [0, 0, 0]
            point[axis] = chunk.origin[axis] + (n * s if high else 0)
            point[rows] = chunk.origin[rows] + m * half
            point[columns] = chunk.origin[columns] + p * half
            assert faces[face, m, p].tobytes() == fine.density(*point).tobytes()


@pytest.mark.parametrize("lod", [3, 6])
def test_chunks_at_the_edge_of_the_world(lod: int) -> None:
    world = _world("default")
    limit = 2**25 // (N << lod)
    for cx, cz in ((limit - 1, -limit), (-limit, limit - 1)):
        cy = _surface_cy(world, cx, cz, lod)
        _assert_matches_lod0(world, (cx, cy, cz), lod)
        assert world.chunk(cx, cy, cz, lod=lod).face_density is not None


# --- the column cache ----------------------------------------------------------------------


def _kept(world: World, cache: Mapping[tuple[Any, ...], object]) -> list[tuple[Any, ...]]:
    """The keys of ``world``'s entries in one of the process's LOD caches."""
    return [key for key in cache if key[:2] == world._cache_id]


def _chunk_bytes(world: World, coords: tuple[int, int, int], lod: int) -> bytes:
    chunk = world.chunk(*coords, lod=lod)
    faces = chunk.face_density
    assert faces is not None
    return chunk.density_halo.tobytes() + chunk.materials_halo.tobytes() + faces.tobytes()


@pytest.mark.parametrize("lod", [1, 3])
def test_column_cache_hits_give_the_same_bytes(lod: int) -> None:
    """Chunks of one column in any order, faces first or last, equal fresh worlds' chunks."""
    span = N << lod
    stack = [(2, cy, -3) for cy in range(-(-384 // span) - 1, -256 // span - 1, -1)]
    alone = []
    for c in stack:
        world_module.clear_lod_caches()
        alone.append(_chunk_bytes(World(11, "default"), c, lod))
    world_module.clear_lod_caches()
    shared = World(11, "default")
    cy = _surface_cy(shared, 2, -3, lod)  # fills the body columns
    faces_first = shared.chunk(2, cy, -3, lod=lod).face_density  # and the face columns
    assert faces_first is not None
    assert [_chunk_bytes(shared, c, lod) for c in stack] == alone
    assert len(_kept(shared, world_module._COLUMNS)) == 1


def test_column_cache_is_bounded_and_shared_by_equal_worlds() -> None:
    world_module.clear_lod_caches()
    world = World(11, "default")
    size = world_module.COLUMN_CACHE_SIZE
    for cx in range(size + 3):
        world.chunk(cx, 0, 0, lod=2)
    kept = world_module._COLUMNS
    assert len(kept) == size
    assert (*world._cache_id, 4, 0, 0) not in kept  # the least recently used went first
    assert (*world._cache_id, 4, (size + 2) * N * 4, 0) in kept
    World(11, "default").chunk(size + 2, 0, 0, lod=2)  # the same config and seed: a hit
    World(12, "default").chunk(size + 2, 0, 0, lod=2)  # another seed: its own entry
    assert len(kept) == size
    assert len(_kept(World(12, "default"), kept)) == 1


@pytest.mark.parametrize("preset", presets.names())
def test_lazy_cave_terms_equal_lattice_density(preset: str) -> None:
    """``lazy_lattice_density`` skips cave noise that cannot matter: same bits everywhere."""
    world = _world(preset, 5)
    packed = world._packed
    config = world.config
    rng = np.random.default_rng(17)
    low = config.caves.min_y if config.caves.enabled else config.min_y
    caves_seen = 0
    for _ in range(3000):
        x, z = (float(v) for v in rng.integers(-5000, 5000, 2))
        h, a, c = density_field.column_fields(
            packed.layers,
            packed.seeds,
            packed.tables,
            packed.splines,
            packed.spline_counts,
            packed.scalars,
            x,
            z,
        )
        y = float(rng.integers(low - 8, int(h) + 24))
        args = (packed.layers, packed.seeds, packed.tables, packed.scalars, x, y, z, h, a, c)
        expected = density_field.lattice_density(*args)
        got = density_field.lazy_lattice_density(*args)
        assert np.array(got).tobytes() == np.array(expected).tobytes(), (x, y, z)
        caves_seen += expected[1] < expected[0]
    if config.caves.enabled:
        assert caves_seen > 30, caves_seen  # the cave terms won somewhere


@pytest.mark.parametrize("preset", ["default", "perlin", "caves"])
def test_capped_layer3_is_layer3_or_a_proof(preset: str) -> None:
    """Exact answers are layer3's bits; a stop means layer3 really is at most the cap."""
    from worldgen.terrain import params

    packed = _world(preset, 8)._packed
    rng = np.random.default_rng(3)
    stopped = 0
    for _ in range(4000):
        x, y, z = (float(v) for v in rng.uniform(-3000, 3000, 3))
        cap = float(rng.uniform(-0.3, 0.6))
        args = (packed.layers, packed.seeds, packed.tables, params.CHEESE, x, y, z)
        value = density_field.layer3(*args)
        got, exact = density_field.capped_layer3(*args, cap)
        if exact:
            assert np.float64(got).tobytes() == np.float64(value).tobytes()
        else:
            stopped += 1
            assert value <= cap
    assert stopped > 400, stopped


@pytest.mark.parametrize("lod", [1, 2, 4])
def test_lod_column_fields_are_column_grid_and_shared(lod: int) -> None:
    """What the column index can ask for: column_grid's values, kept for the chunks."""
    world_module.clear_lod_caches()
    world = World(11, "default")
    packed = world._packed
    span, step = N << lod, max(world.config.cell_width, (1 << lod) // 2)
    xs = -span + step * np.arange(span // step + 1, dtype=np.int64)  # chunk column cx = -1
    zs = 2 * span + step * np.arange(span // step + 1, dtype=np.int64)  # cz = 2
    got = world.lod_column_fields(lod, -1, 2, xs, zs)
    expected = density_field.column_grid(
        packed.layers,
        packed.seeds,
        packed.tables,
        packed.splines,
        packed.spline_counts,
        packed.scalars,
        int(xs[0]),
        int(zs[0]),
        xs.size,
        zs.size,
        step,
    )
    for field, want in zip(got, expected, strict=True):
        assert field.tobytes() == want.tobytes()
    grid = world_module._COLUMNS[(*world._cache_id, 1 << lod, -span, 2 * span)]
    assert int(grid.done.sum()) == xs.size * zs.size
    cy = _surface_cy(world, -1, 2, lod)
    assert _chunk_bytes(world, (-1, cy, 2), lod) == _chunk_bytes(
        World(11, "default"), (-1, cy, 2), lod
    )
    with pytest.raises(InvalidArgumentValue):
        world.lod_column_fields(lod, -1, 2, xs + 1, zs)
    with pytest.raises(InvalidArgumentValue):
        world.lod_column_fields(lod, -1, 2, xs, zs + 10 * span)
    with pytest.raises(InvalidArgumentValue):
        world.lod_column_fields(0, -1, 2, xs, zs)


@pytest.mark.parametrize("lod", [1, 3])
def test_shared_face_planes_give_the_same_bytes(lod: int) -> None:
    """Neighbours across a face (beside and below) reuse its plane: same bytes as alone."""
    cy = _surface_cy(_world("default"), 1, 1, lod)
    coords = [(1, cy, 1), (2, cy, 1), (1, cy, 2), (1, cy + 1, 1)]
    alone = []
    for c in coords:
        world_module.clear_lod_caches()
        alone.append(_chunk_bytes(World(11, "default"), c, lod))
    world_module.clear_lod_caches()
    shared = World(11, "default")
    assert [_chunk_bytes(shared, c, lod) for c in coords] == alone
    # Three planes computed once for two chunks.
    assert len(_kept(shared, world_module._PLANES)) == 6 * len(coords) - 3
