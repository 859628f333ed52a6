"""Trees: where they stand (a per-column hash and the biome), their shapes, their voxels.

A world with a ``trees`` section (:class:`~worldgen.terrain.config.TreesConfig`, e.g.
``"trees": {}`` in a config's JSON for the defaults) grows trees; without one nothing here
runs and every chunk keeps its bytes.

**Placement.** The (x, z) plane is cut into square cells of ``spacing`` blocks. Cell (i, k)
holds one candidate column, ``(i * spacing + jx, k * spacing + jz)`` with jitters
``jx, jz`` in ``[0, spacing - min_distance]`` drawn from a 64-bit hash of (seed, i, k), so
candidates of different cells are at least ``min_distance`` blocks apart along x or z. The
same hash draws a chance ``u`` in [0, 1), the trunk height and the yaw. The candidate's biome
(:data:`BIOME_TREES`) gives a kind and a density; it becomes a tree where
``u < density * config.density`` and its exact top surface
(:func:`worldgen.terrain.topdown.top_surface_at`: the top solid voxel, its material and water
depth exactly as the chunks have them) suits the kind:

- dry: no water above it (``water_depth == 0``) and at or above sea level;
- not steep: its four neighbours' tops differ from it by at most ``max_slope`` blocks;
- not in a cave or on rock: the top's material is a soil of the kind (:data:`KINDS`; cliffs,
  cave mouths and bare peaks are stone), and the top solid voxel of a column has only air
  above it, so no tree stands under an overhang;
- room to grow: its crown stays below the world's ``max_y``.

The order keeps the work small: the chance against the largest density any biome has, then
the biome (:func:`worldgen.terrain.biomes.biome_ids_at`, ~4 us a column), the chance against
its density, and only then the surface of the candidate and the heights of its four
neighbours (~10-15 us).
The top material is judged as the chunks show it: the biome's surface
(``biomes.SURFACE_MAP``) over the surface rules' (ores only ever replace stone).

Without a biome layer (every first-wave preset) the soil picks the kind (:data:`SOIL_KINDS`:
grass grows broadleaf trees, snow conifers, sand palms) at :data:`NO_BIOME_DENSITY`.
Everything is a pure function of (config, seed, column): a chunk finds the trees that can
reach its voxels from the columns around it (up to :data:`REACH` blocks beyond its faces),
never from other chunks, so a tree across a border is the same tree in every chunk.

**Voxels.** A tree is a trunk standing on the top voxel, (x, top + 1 .. top + height, z),
and a crown around its upper end (:func:`shape`), in the kind's wood and leaf materials.
Trees change **materials only, and only in air voxels**: the density is untouched, so a
tree never changes the terrain mesh, its seams or the water (crowns start two blocks above
the trunk's foot, which is above sea level, so they never rest on water). Where trees
overlap, wood wins over leaves, and among equals the tree of the lower cell (k, then i).
The terrain mesh does not show trees: GLB files carry them as instances
(:mod:`worldgen.formats.instancing`), ``.json`` metadata as placements.

**Level of detail.** LOD-k chunks (k >= 1) have no trees: neither voxels nor instances. A
trunk is one block wide, so samples ``2^k`` blocks apart would show scattered specks of it;
far trees are for the client to draw (from the LOD-0 placements, or as impostors).

**Cost** (``bench/trees.py``, one thread, on a shared 2-core machine, so +-20 %): a
``default`` surface chunk takes 0.27-0.39 ms more with trees (0.54-0.58 -> 0.80-0.96 ms), a
``default@2`` one 0.46-0.68 ms more (0.79-0.86 -> 1.30-1.50 ms); the search itself is
0.18-0.21 and 0.32-0.36 ms, mostly the exact top surface of the candidates and their
neighbours' heights. Chunks above the surface pay about as much (their candidates' tops must
be found to know the crowns miss them); chunks without air, and those above every surface by
more than :data:`TALLEST` blocks, nothing.

**Ownership.** A tree belongs to the chunk holding its top solid voxel (x, top, z), where its
instance's translation lies; that chunk is never empty (the voxel is solid). Its voxels may
lie in up to eight chunks, which all have them.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numba
import numpy as np
import numpy.typing as npt

from worldgen import _warmup
from worldgen.terrain import World, biomes, materials
from worldgen.terrain.biomes import (
    BADLANDS,
    BEACH,
    DESERT,
    FOREST,
    JUNGLE,
    NO_BIOME,
    PLAINS,
    SAVANNA,
    SNOWY_TUNDRA,
    SWAMP,
    TAIGA,
)
from worldgen.terrain.config import WorldConfig
from worldgen.terrain.topdown import top_surface_at


@dataclasses.dataclass(frozen=True)
class TreeKind:
    """One kind of tree.

    id : its index in :data:`KINDS` (stable: clients may hard-code it).
    wood, leaves : palette ids of its trunk and crown (a cactus is all ``wood``).
    trunk : (least, most) trunk height in blocks, both included.
    radius : how far (blocks, along x or z) the crown reaches from the trunk.
    crown : blocks the crown rises above the trunk's top voxel.
    soils : palette ids of the top voxels it grows on.
    """

    id: int
    name: str
    wood: int
    leaves: int
    trunk: tuple[int, int]
    radius: int
    crown: int
    soils: frozenset[int]

    @property
    def nominal_height(self) -> int:
        """The trunk height of its instanced mesh at scale 1: the middle of ``trunk``."""
        return (self.trunk[0] + self.trunk[1]) // 2


BROADLEAF = TreeKind(
    0,
    "broadleaf",
    materials.WOOD,
    materials.LEAVES,
    (4, 6),
    2,
    2,
    frozenset(
        {
            materials.GRASS,
            materials.DIRT,
            materials.DRY_GRASS,
            materials.JUNGLE_GRASS,
            materials.PODZOL,
            materials.MUD,
        }
    ),
)
CONIFER = TreeKind(
    1,
    "conifer",
    materials.CONIFER_WOOD,
    materials.CONIFER_LEAVES,
    (6, 9),
    2,
    1,
    frozenset({materials.GRASS, materials.DIRT, materials.PODZOL, materials.SNOW}),
)
PALM = TreeKind(
    2,
    "palm",
    materials.WOOD,
    materials.PALM_LEAVES,
    (5, 8),
    3,
    1,
    frozenset({materials.SAND, materials.GRASS, materials.JUNGLE_GRASS, materials.DRY_GRASS}),
)
CACTUS = TreeKind(
    3,
    "cactus",
    materials.CACTUS,
    materials.CACTUS,
    (2, 4),
    0,
    0,
    frozenset({materials.SAND, materials.RED_SAND}),
)
KINDS: tuple[TreeKind, ...] = (BROADLEAF, CONIFER, PALM, CACTUS)
"""Every kind, indexed by id."""

REACH = max(kind.radius for kind in KINDS)
"""Blocks a tree reaches from its trunk along x or z: the margin searched around a chunk."""
TALLEST = max(kind.trunk[1] + kind.crown for kind in KINDS)
"""Most blocks a tree rises above its top voxel (trunk and crown)."""

BIOME_TREES: dict[int, tuple[TreeKind, float]] = {
    BEACH: (PALM, 0.15),
    PLAINS: (BROADLEAF, 0.06),
    FOREST: (BROADLEAF, 0.9),
    DESERT: (CACTUS, 0.08),
    SAVANNA: (BROADLEAF, 0.1),
    TAIGA: (CONIFER, 0.8),
    SNOWY_TUNDRA: (CONIFER, 0.08),
    SWAMP: (BROADLEAF, 0.4),
    JUNGLE: (PALM, 0.95),
    BADLANDS: (CACTUS, 0.05),
}
"""(kind, density) by biome id: the share of candidate cells that hold a tree where the
surface suits it. Oceans, rivers and bare peaks have none."""

SOIL_KINDS: dict[int, TreeKind] = {
    materials.GRASS: BROADLEAF,
    materials.SNOW: CONIFER,
    materials.SAND: PALM,
}
"""The kind by top material in a world without biomes."""
NO_BIOME_DENSITY = 0.25
"""Share of candidate cells with a tree in a world without biomes: an open woodland."""

YAW_STEPS = 256
"""Yaws are multiples of a full turn / 256: exact in the JSON, finer than anyone sees."""

_MIX_1 = np.uint64(0xBF58476D1CE4E5B9)  # splitmix64 finaliser constants (Steele et al.)
_MIX_2 = np.uint64(0x94D049BB133111EB)
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)  # 2^64 / phi: the splitmix64 increment
_PRIME_X = np.uint64(0x8CB92BA72F3D8DD7)  # odd constants that spread cell i and k
_PRIME_Z = np.uint64(0xD6E8FEB86659FD93)
_TREES_SALT = np.uint64(0x7472656573)  # "trees": this layer's own stream of the seed
_DRAW_SALT = np.uint64(0x68656967687420)  # "height ": the second draw (trunk height, yaw)
_JITTER_Z_SHIFT = np.uint64(16)  # hash bits 0-15 jitter x, 16-31 jitter z
_CHANCE_SHIFT = np.uint64(32)  # bits 32-55 draw the chance
_CHANCE_BITS = 24  # finer than any density anyone sets
_YAW_SHIFT = np.uint64(16)  # the second draw: bits 0-15 the trunk height, 16+ the yaw
_NO_KIND = -1
_SOIL_KIND = -2  # the kind comes from the top material (no biome layer)


def _tables() -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Per biome id (256): density and kind (or _NO_KIND / _SOIL_KIND); per material the
    soil kind; all read-only."""
    density = np.zeros(256, dtype=np.float64)
    kind = np.full(256, _NO_KIND, dtype=np.int64)
    for biome, (tree_kind, share) in BIOME_TREES.items():
        density[biome], kind[biome] = share, tree_kind.id
    density[NO_BIOME], kind[NO_BIOME] = NO_BIOME_DENSITY, _SOIL_KIND
    soil_kind = np.full(256, _NO_KIND, dtype=np.int64)
    for material, tree_kind in SOIL_KINDS.items():
        soil_kind[material] = tree_kind.id
    for table in (density, kind, soil_kind):
        table.setflags(write=False)
    return density, kind, soil_kind


_BIOME_DENSITY, _BIOME_KIND, _SOIL_KIND_OF = _tables()
_MOST_DENSITY = float(max(share for _, share in BIOME_TREES.values()))
"""The largest density of any biome: candidates that cannot draw a tree anywhere are
dropped before their surface is looked at (``NO_BIOME_DENSITY`` in worlds without biomes)."""


def _kind_table() -> npt.NDArray[np.int64]:
    """(kinds, 5 + 256) int64: least and most trunk, radius, crown, wood, then a 0/1 flag per
    material: whether the kind grows on it. Read-only."""
    table = np.zeros((len(KINDS), 5 + 256), dtype=np.int64)
    for kind in KINDS:
        table[kind.id, :5] = (*kind.trunk, kind.radius, kind.crown, kind.wood)
        table[kind.id, [5 + m for m in kind.soils]] = 1
    table.setflags(write=False)
    return table


_KIND_TABLE = _kind_table()
_LEAST, _MOST, _RADIUS, _CROWN, _WOOD, _SOILS = 0, 1, 2, 3, 4, 5  # its columns


@dataclasses.dataclass(frozen=True)
class Tree:
    """One placed tree.

    kind : its :class:`TreeKind`.
    x, z : its trunk's column (blocks). top : y of the top solid voxel it stands on; the trunk
        fills (x, top + 1 .. top + height, z).
    height : trunk height in blocks, within ``kind.trunk``.
    yaw : turn about +y, in steps of a full turn / :data:`YAW_STEPS` (the instance's
        rotation; the voxels do not turn: every crown is symmetric under quarter turns).
    order : its cell (k, i) as one sortable key: overlaps resolve by it.
    """

    kind: TreeKind
    x: int
    top: int
    z: int
    height: int
    yaw: int
    order: tuple[int, int]

    @property
    def scale(self) -> tuple[float, float, float]:
        """The instance's scale: its mesh (trunk ``kind.nominal_height``) stretched up."""
        return 1.0, self.height / self.kind.nominal_height, 1.0

    @property
    def rotation(self) -> tuple[float, float, float, float]:
        """The instance's rotation as a unit quaternion (x, y, z, w) about +y."""
        half = math.pi * self.yaw / YAW_STEPS
        return 0.0, math.sin(half), 0.0, math.cos(half)

    def to_json(self) -> dict[str, object]:
        """As JSON: kind, position (world blocks: the trunk's foot on the top voxel),
        rotation (quaternion x, y, z, w), scale, and the trunk height in blocks."""
        return {
            "kind": self.kind.name,
            "position": [self.x, self.top, self.z],
            "rotation": list(self.rotation),
            "scale": list(self.scale),
            "height": self.height,
        }


# --- the hash ---------------------------------------------------------------------------


@numba.njit(cache=True, nogil=True, inline="always")
def _mix(value: np.uint64) -> np.uint64:
    """splitmix64's finaliser: each input bit flips about half the output bits (mod 2^64)."""
    value = (value ^ (value >> np.uint64(30))) * _MIX_1
    value = (value ^ (value >> np.uint64(27))) * _MIX_2
    return value ^ (value >> np.uint64(31))


@numba.njit(cache=True, nogil=True, inline="always")
def _cell_hash(world_hash: np.uint64, i: int, k: int) -> np.uint64:
    """64-bit hash of cell (i, k); integers enter as two's-complement patterns, all mod 2^64."""
    return _mix(world_hash + np.uint64(i) * _PRIME_X + np.uint64(k) * _PRIME_Z + _GOLDEN)


def _world_hash(seed: int) -> np.uint64:
    """The trees' hash of the world seed: every cell hash starts from it."""
    pattern = np.array([seed], dtype=np.int64).view(np.uint64)[0]
    return np.uint64(_mix(pattern ^ _TREES_SALT))


# --- shapes -----------------------------------------------------------------------------


@functools.cache
def shape(kind: TreeKind, height: int) -> npt.NDArray[np.int64]:
    """(m, 4) int64 voxels of a tree: rows (dx, dy, dz, material), read-only.

    Offsets from the trunk's foot (x, top + 1, z); wood rows first, then leaves, none twice.

    - broadleaf: a rounded crown of radius 2 around the trunk's top two voxels, narrowing
      over the two above;
    - conifer: a cone from 2 blocks up (radius 2) to a tip one above the trunk;
    - palm: a star of fronds at the trunk's top, drooping one block at their tips (radius 3);
    - cactus: a column.
    """
    wood = [(0, dy, 0) for dy in range(height)]
    top = height - 1
    leaves: list[tuple[int, int, int]] = []
    span = range(-kind.radius, kind.radius + 1)
    if kind is BROADLEAF:
        for dy in range(top - 1, top + kind.crown + 1):
            limit = 5 if dy <= top else (2 if dy == top + 1 else 0)  # squared radii
            leaves += [(dx, dy, dz) for dz in span for dx in span if dx * dx + dz * dz <= limit]
    elif kind is CONIFER:
        bottom, tip = 2, top + kind.crown
        for dy in range(bottom, tip + 1):
            radius = kind.radius * (tip - dy) / (tip - bottom)
            leaves += [
                (dx, dy, dz)
                for dz in span
                for dx in span
                if dx * dx + dz * dz <= radius * radius + 0.5
            ]
    elif kind is PALM:
        for dz in span:
            for dx in span:
                on_ray = dx == 0 or dz == 0 or abs(dx) == abs(dz)
                reach = max(abs(dx), abs(dz))
                if on_ray:
                    leaves.append((dx, top + 1 if reach < kind.radius else top, dz))
    trunk = set(wood)
    rows = [(*v, kind.wood) for v in wood] + [
        (*v, kind.leaves) for v in dict.fromkeys(leaves) if v not in trunk
    ]
    voxels = np.array(rows, dtype=np.int64).reshape(-1, 4)
    voxels.setflags(write=False)
    return voxels


def _shape_table() -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """Every shape as rows of one (M, 4) array, and (kinds, tallest trunk + 1, 2) [start,
    end) rows of each (kind, trunk height); read-only."""
    spans = np.zeros((len(KINDS), max(k.trunk[1] for k in KINDS) + 1, 2), dtype=np.int64)
    rows = []
    start = 0
    for kind in KINDS:
        for height in range(kind.trunk[0], kind.trunk[1] + 1):
            voxels = shape(kind, height)
            spans[kind.id, height] = start, start + len(voxels)
            rows.append(voxels)
            start += len(voxels)
    table = np.concatenate(rows)
    for array in (table, spans):
        array.setflags(write=False)
    return table, spans


_SHAPES, _SHAPE_SPANS = _shape_table()


# --- placement --------------------------------------------------------------------------

_CELL_I, _CELL_K, _X, _Z = 0, 1, 2, 3  # columns of a candidate row
_KIND, _TOP, _HEIGHT, _YAW = 4, 5, 6, 7  # and of a tree row (the candidate's, then these)
_TREE_FIELDS = 8


@numba.njit(cache=True, nogil=True)
def _candidates(
    world_hash: np.uint64,
    spacing: int,
    jitter: int,
    low: tuple[int, int, int],
    high: tuple[int, int, int],
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], npt.NDArray[np.uint64]]:
    """The candidates of the cells whose tree can reach the box [low, high) in x and z.

    Returns rows (n, 4) int64 (cell i, cell k, x, z), their chances (n,) in [0, 1) and
    second draws (n,) uint64, cells in order (k, then i).
    """
    # Cells whose candidate, jittered by up to jitter - 1, reaches the box within REACH.
    i0 = (low[0] - REACH - jitter + 1) // spacing
    i1 = (high[0] - 1 + REACH) // spacing
    k0 = (low[2] - REACH - jitter + 1) // spacing
    k1 = (high[2] - 1 + REACH) // spacing
    capacity = (i1 - i0 + 1) * (k1 - k0 + 1)
    rows = np.zeros((capacity, 4), dtype=np.int64)
    chances = np.zeros(capacity, dtype=np.float64)
    draws = np.zeros(capacity, dtype=np.uint64)
    count = 0
    for k in range(k0, k1 + 1):
        for i in range(i0, i1 + 1):
            hashed = _cell_hash(world_hash, i, k)
            x = i * spacing + np.int64(hashed % np.uint64(jitter))
            z = k * spacing + np.int64((hashed >> _JITTER_Z_SHIFT) % np.uint64(jitter))
            if x + REACH < low[0] or x - REACH >= high[0]:
                continue
            if z + REACH < low[2] or z - REACH >= high[2]:
                continue
            rows[count, _CELL_I] = i
            rows[count, _CELL_K] = k
            rows[count, _X] = x
            rows[count, _Z] = z
            bits = (hashed >> _CHANCE_SHIFT) & np.uint64((1 << _CHANCE_BITS) - 1)
            chances[count] = float(bits) / float(1 << _CHANCE_BITS)
            draws[count] = _mix(hashed ^ _DRAW_SALT)
            count += 1
    return rows[:count], chances[:count], draws[:count]


@numba.njit(cache=True, nogil=True)
def _judge(
    rows: npt.NDArray[np.int64],
    draws: npt.NDArray[np.uint64],
    kinds: npt.NDArray[np.int64],
    tops: npt.NDArray[np.int64],
    ground: npt.NDArray[np.uint8],
    max_y: int,
    low: tuple[int, int, int],
    high: tuple[int, int, int],
    kind_table: npt.NDArray[np.int64],
    soil_kind: npt.NDArray[np.int64],
) -> npt.NDArray[np.int64]:
    """The candidates that become trees reaching the box [low, high): (m, 8) int64 rows.

    rows : (n, 4) dry, gentle candidates that drew their chance; draws their second draws;
    kinds (n,) their biome's kind id (or _SOIL_KIND); tops (n,) int64 their top voxels' y,
    ground (n,) those voxels' materials as the chunks have them. A tree row is the
    candidate's row followed by kind, top, trunk height and yaw.
    """
    n = rows.shape[0]
    trees = np.zeros((n, _TREE_FIELDS), dtype=np.int64)
    count = 0
    for c in range(n):
        top, material = tops[c], ground[c]
        kind = kinds[c] if kinds[c] != _SOIL_KIND else soil_kind[material]
        if kind < 0 or kind_table[kind, _SOILS + material] == 0:
            continue  # no trees in this biome, or not on this ground (rock, cave, ...)
        least, most = kind_table[kind, _LEAST], kind_table[kind, _MOST]
        height = least + np.int64(draws[c] % np.uint64(most - least + 1))
        radius, crown = kind_table[kind, _RADIUS], kind_table[kind, _CROWN]
        if top + height + crown >= max_y:
            continue  # no room to grow
        x, z = rows[c, _X], rows[c, _Z]
        if x + radius < low[0] or x - radius >= high[0] or z + radius < low[2]:
            continue
        if z - radius >= high[2] or top + height + crown < low[1] or top + 1 >= high[1]:
            continue
        trees[count, :4] = rows[c]
        trees[count, _KIND] = kind
        trees[count, _TOP] = top
        trees[count, _HEIGHT] = height
        trees[count, _YAW] = np.int64((draws[c] >> _YAW_SHIFT) % np.uint64(YAW_STEPS))
        count += 1
    return trees[:count]


@numba.njit(cache=True, nogil=True)
def _stamp(
    trees: npt.NDArray[np.int64],
    ids: npt.NDArray[np.uint8],
    origin: tuple[int, int, int],
    shapes: npt.NDArray[np.int64],
    spans: npt.NDArray[np.int64],
    kind_table: npt.NDArray[np.int64],
) -> None:
    """Write the voxels of tree rows ``trees`` into ``ids`` (voxel [0, 0, 0] at ``origin``)
    where it holds air: all wood first, then all leaves, each in the rows' order."""
    ny, nz, nx = ids.shape
    for leaves in range(2):
        for t in range(trees.shape[0]):
            kind = trees[t, _KIND]
            wood = kind_table[kind, _WOOD]
            x = trees[t, _X] - origin[0]
            y = trees[t, _TOP] + 1 - origin[1]
            z = trees[t, _Z] - origin[2]
            start, end = spans[kind, trees[t, _HEIGHT]]
            for r in range(start, end):
                material = shapes[r, 3]
                if (material != wood) != (leaves == 1):
                    continue
                vx, vy, vz = x + shapes[r, 0], y + shapes[r, 1], z + shapes[r, 2]
                inside = 0 <= vx < nx and 0 <= vy < ny and 0 <= vz < nz
                if inside and ids[vy, vz, vx] == materials.AIR:
                    ids[vy, vz, vx] = material


def _tree_band(config: WorldConfig) -> tuple[int, int]:
    """[low, high) of the y any tree voxel of a world can have (~6 us: cheaper than hashing
    the config for a cache)."""
    _, surface_high = config.surface_bounds()
    return config.sea_level + 1, math.floor(surface_high) + TALLEST + 1


def _find(
    world: World, low: tuple[int, int, int], high: tuple[int, int, int]
) -> npt.NDArray[np.int64]:
    """(m, 8) int64 rows of the trees reaching the box [low, high), in order."""
    config = world.config.trees
    nothing = np.zeros((0, _TREE_FIELDS), dtype=np.int64)
    if config is None:
        return nothing
    band_low, band_high = _tree_band(world.config)
    if high[1] <= band_low or low[1] >= band_high:
        return nothing
    jitter = config.spacing - config.min_distance + 1
    rows, chances, draws = _candidates(_world_hash(world.seed), config.spacing, jitter, low, high)
    # Only candidates that can draw a tree in some biome need their biome (~4 us each),
    # and only those that drew one in theirs their surface (~20 us with the neighbours).
    most = _MOST_DENSITY if biomes.enabled(world.config) else NO_BIOME_DENSITY
    hopeful = np.flatnonzero(chances < most * config.density)
    biome = biomes.biome_ids_at(world, rows[hopeful, _X], rows[hopeful, _Z])
    drawn = chances[hopeful] < _BIOME_DENSITY[biome] * config.density
    lucky, biome = hopeful[drawn], biome[drawn]
    if not lucky.size:
        return nothing
    rows, draws = rows[lucky], draws[lucky]
    # Their tops and their four neighbours' (for the slope), in one call.
    x, z = rows[:, _X], rows[:, _Z]
    surface = top_surface_at(
        world,
        np.concatenate([x, x - 1, x + 1, x, x]),
        np.concatenate([z, z, z, z - 1, z + 1]),
        decorated=False,
        heights_from=len(rows),
    )
    count = len(rows)
    tops = surface.height[:count]
    slope = np.abs(surface.height[count:].reshape(4, count) - tops).max(axis=0)
    dry = (surface.water_depth[:count] == 0) & (tops >= world.config.sea_level)
    reach = (tops + TALLEST >= low[1]) & (tops + 1 < high[1])  # in y, for any kind
    fit = np.flatnonzero(dry & reach & (slope <= config.max_slope))
    # The top material as the chunks have it, as far as soils go: the biome's surface
    # (ores only ever replace stone, which no tree grows on).
    ground = surface.material[fit]
    if biomes.enabled(world.config):
        ground = biomes.SURFACE_MAP[biome[fit], ground]
    return _judge(
        rows[fit],
        draws[fit],
        _BIOME_KIND[biome[fit]],
        tops[fit],
        np.ascontiguousarray(ground),
        world.config.max_y,
        low,
        high,
        _KIND_TABLE,
        _SOIL_KIND_OF,
    )


def _tree(row: npt.NDArray[np.int64]) -> Tree:
    return Tree(
        kind=KINDS[row[_KIND]],
        x=int(row[_X]),
        top=int(row[_TOP]),
        z=int(row[_Z]),
        height=int(row[_HEIGHT]),
        yaw=int(row[_YAW]),
        order=(int(row[_CELL_K]), int(row[_CELL_I])),
    )


def trees_near(world: World, low: tuple[int, int, int], high: tuple[int, int, int]) -> list[Tree]:
    """Every tree of ``world`` with a voxel in the box [low, high) (blocks, x y z), by order.

    Found from the candidate cells whose trees can reach the box (see the module), each
    judged on its own column: whether a tree stands never depends on the box asked for.
    """
    return [_tree(row) for row in _find(world, low, high)]


def stamp(trees: list[Tree], ids: npt.NDArray[np.uint8], origin: tuple[int, int, int]) -> None:
    """Write the voxels of ``trees`` (in their order) into ``ids`` where it holds air.

    ids : (ny, nz, nx) uint8, [y, z, x], writable; voxel [0, 0, 0] is block ``origin``.
    Wood before leaves, each in the trees' order: the first claim on a voxel wins.
    """
    rows = np.array(
        [(*reversed(t.order), t.x, t.z, t.kind.id, t.top, t.height, t.yaw) for t in trees],
        dtype=np.int64,
    ).reshape(-1, _TREE_FIELDS)
    _stamp(rows, ids, origin, _SHAPES, _SHAPE_SPANS, _KIND_TABLE)


def plant(
    world: World, origin: tuple[int, int, int], ids: npt.NDArray[np.uint8]
) -> tuple[npt.NDArray[np.uint8], tuple[Tree, ...]]:
    """A LOD-0 chunk's materials with its trees, and the trees it owns.

    ids : (N+2, N+2, N+2) uint8 ``materials_halo`` of the chunk at ``origin`` (voxels
    origin - 1 .. origin + N). Returns a new array (``ids`` itself if no tree reaches it)
    and the trees whose top voxel lies in the chunk, in order.
    """
    # Trees fill air only, and a tree this chunk owns has air above its top voxel (in the
    # halo at least): a chunk without air has nothing to do with trees.
    if not (ids == materials.AIR).any():
        return ids, ()
    side = ids.shape[0]
    low = (origin[0] - 1, origin[1] - 1, origin[2] - 1)
    high = (low[0] + side, low[1] + side, low[2] + side)
    rows = _find(world, low, high)
    if not len(rows):
        return ids, ()
    planted = np.array(ids)  # a writable copy (a uniform chunk's ids are a broadcast view)
    _stamp(rows, planted, low, _SHAPES, _SHAPE_SPANS, _KIND_TABLE)
    size = side - 2
    local = rows[:, [_X, _TOP, _Z]] - np.array(origin, dtype=np.int64)
    owned = np.flatnonzero(((local >= 0) & (local < size)).all(axis=1))
    return planted, tuple(_tree(rows[r]) for r in owned)


@functools.cache
def _warm_trees() -> None:
    """Compile the stamping kernel with the types :func:`plant` gives it: the world's warm-up
    chunk grows no tree, and a kernel first compiled at a request costs that request (and the
    cost model's estimate of its class) a second of CPU in every worker."""
    stamp([], np.zeros((1, 1, 1), dtype=np.uint8), (0, 0, 0))


_warmup.register(_warm_trees)
