"""``World`` and ``Chunk``: a seeded world, generated chunk by chunk.

Axes: Y up, right-handed, one voxel per world unit. Chunk (cx, cy, cz) of size N owns the
integer points [cx*N, cx*N + N) on each axis. Its ``density`` covers [c*N, c*N + N] inclusive
(N + 1 points per axis), so neighbours share a plane and that plane is bit-identical in both;
its ``materials`` cover the N^3 voxels it owns. Both are C-ordered [y, z, x]: x varies fastest
in the bytes.

Generation is a pure function of (config, seed, coordinates): any process, thread or order
gives the same bytes.

Level of detail: a LOD-k chunk (``World.chunk(cx, cy, cz, lod=k)``) holds the same arrays
with samples ``s = 2^k`` blocks apart, so it covers [c*N*s, (c + 1)*N*s) per axis. Each
density sample is the LOD-0 density at that world point bit for bit, computed there directly
from only the lattice points it needs (``density.axis_cells``). The process keeps the
lattice column fields of the last ``COLUMN_CACHE_SIZE`` LOD chunk columns generated, which
all chunks of a column share (they depend on x and z only), and the last
``PLANE_CACHE_SIZE`` face planes, which neighbours across a face share.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, TypeVar

import numpy as np
import numpy.typing as npt

from worldgen import _warmup
from worldgen.errors import (
    ChunkOutOfBounds,
    InvalidArgumentType,
    InvalidArgumentValue,
    LevelOutOfRange,
)
from worldgen.mesh import Mesh, marching_cubes_with_halo
from worldgen.noise import check_seed
from worldgen.terrain import biomes, materials, presets
from worldgen.terrain import density as density_field
from worldgen.terrain.config import WORLD_XZ_LIMIT, WorldConfig
from worldgen.terrain.lod import FACES, MAX_LOD, check_faces
from worldgen.terrain.params import PackedWorld, pack
from worldgen.terrain.surface import assign_materials, surface_scan

if TYPE_CHECKING:
    from worldgen.terrain.trees import Tree

ArrayT = TypeVar("ArrayT", bound=np.ndarray)

HALO = 2
"""Extra density points generated on each side of a chunk: one for central-difference normals
of the mesh, one more for the steepness of the materials on the chunk's outer voxels."""

COLUMN_CACHE_SIZE = 256
"""LOD chunk columns (world, lod, cx, cz) whose lattice column fields the process keeps (one
cache for every ``World``, worlds of one config digest and seed sharing entries), least
recently used dropped first. Column fields depend on (x, z) only, so every chunk of a chunk
column (any cy) and its face planes use the same ones: the second and later chunks of a
column compute none. An entry is at most (N + 4 + N + 1)^2 columns (the body's halo columns
at spacing s and the face planes' at s/2) of three float64 and a flag: about 110 KB for
N = 32 with faces, 31 KB without, so at most about 28 MB. Hit or miss, a chunk's
bytes are the same (the fields are a pure function of the column)."""


def _readonly(array: ArrayT) -> ArrayT:
    # Chunks hand out one array per property: read-only, so no caller can change another's.
    array.setflags(write=False)
    return array


def _check_coordinate(name: str, value: object) -> int:
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise InvalidArgumentType(
            f"chunk coordinate {name} must be an int, got {type(value).__name__} {value!r}",
            parameter=name,
        )
    return int(value)


def _check_lod(value: object) -> int:
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer):
        raise InvalidArgumentType(
            f"level of detail lod must be an int in [0, {MAX_LOD}], "
            f"got {type(value).__name__} {value!r}",
            parameter="lod",
        )
    if not 0 <= value <= MAX_LOD:
        raise LevelOutOfRange(
            f"level of detail lod={value} is out of range: lod must be in [0, {MAX_LOD}] "
            f"(samples 1 to {2**MAX_LOD} blocks apart)",
            parameter="lod",
        )
    return int(value)


def _axis(start: int, count: int, spacing: int) -> npt.NDArray[np.int64]:
    """(count,) int64 world coordinates start, start + spacing, ..."""
    return start + spacing * np.arange(count, dtype=np.int64)


@dataclass(eq=False)
class Chunk:
    """One generated chunk, at level of detail ``lod`` (samples ``spacing = 2^lod`` apart).

    coords : (cx, cy, cz) chunk coordinates at its level.
    origin : (x, y, z) world coordinates (blocks) of its minimum corner, ``coords * size *
        spacing``.
    size : N, voxels per axis.
    lod, spacing : the level k and s = 2^k, the blocks between neighbouring samples.
    density : (N+1, N+1, N+1) float32, [y, z, x], world points origin + s * [0, N]; each
        the LOD-0 density at that point, bit for bit.
    materials : (N, N, N) uint8, [y, z, x], palette ids of ``worldgen.terrain.materials``.
        At LOD 0 the surface rules per block; at LOD k the same rules applied to the LOD
        samples (``worldgen.terrain.surface``): depth below open air in LOD voxels (a surface
        depth while ``depth * s < dirt_depth``), steepness from the LOD gradient, height bands
        at the world height ``top = y + depth * s``, water and bedrock by world y. So the top
        of a LOD column shows the material of the LOD-0 top (grass, snow, sand), where the
        LOD-0 voxel at the LOD voxel's minimum corner, up to s - 1 blocks under the surface,
        would mostly show dirt.
    density_halo : (N+3, N+3, N+3) float32, world points origin + s * [-1, N + 1]; what the
        mesher needs for central-difference normals.
    materials_halo : (N+2, N+2, N+2) uint8, voxels origin + s * [-1, N].
    uniform : the density value if the whole chunk (halo included) was provably uniform and
        produced without noise, else None.
    generation_ms : wall time generation took (``face_density`` not included).
    trees : the trees this chunk owns (``worldgen.terrain.trees``: those standing on one of
        its voxels), by order; their voxels, and those of every tree reaching in, are in
        ``materials``. Empty without a ``trees`` config section and at LOD k >= 1.
    """

    coords: tuple[int, int, int]
    origin: tuple[int, int, int]
    size: int
    density_halo: npt.NDArray[np.float32]
    materials_halo: npt.NDArray[np.uint8]
    uniform: float | None = None
    generation_ms: float = 0.0
    lod: int = 0
    spacing: int = 1
    _faces: Callable[[tuple[str, ...]], npt.NDArray[np.float32]] | None = field(
        default=None, repr=False
    )
    trees: tuple[Tree, ...] = ()

    @functools.cached_property
    def density(self) -> npt.NDArray[np.float32]:
        """(N+1, N+1, N+1) float32 [y, z, x] density, C-contiguous and read-only; > 0 is solid."""
        n = self.size
        return _readonly(np.ascontiguousarray(self.density_halo[1 : n + 2, 1 : n + 2, 1 : n + 2]))

    @functools.cached_property
    def materials(self) -> npt.NDArray[np.uint8]:
        """(N, N, N) uint8 [y, z, x] material ids, C-contiguous and read-only."""
        n = self.size
        return _readonly(np.ascontiguousarray(self.materials_halo[1 : n + 1, 1 : n + 1, 1 : n + 1]))

    @functools.cached_property
    def face_density(self) -> npt.NDArray[np.float32] | None:
        """(6, 2N+1, 2N+1) float32 density on the six face planes at spacing s/2; None at LOD 0.

        Faces in the order ``worldgen.terrain.lod.FACES`` ("-x", "+x", "-y", "+y", "-z",
        "+z"); plane coordinate origin (min faces) or origin + N*s (max faces); in-plane axes
        those of [y, z, x] without the normal: x faces [y, z], y faces [z, x], z faces [y, x],
        entry m at origin + m * s/2. Even entries are this chunk's own density on the face,
        odd ones the finer level's; all bit for bit the LOD-0 density there. Computed on first
        use (what a transition mesher needs), read-only.
        """
        if self._faces is None:
            return None
        return _readonly(self._faces(FACES))

    def face_planes(self, faces: tuple[str, ...]) -> npt.NDArray[np.float32] | None:
        """(len(faces), 2N+1, 2N+1) float32: the planes of ``face_density`` of ``faces``
        (names of ``FACES`` in that order, ``worldgen.terrain.lod.check_faces``) only, in that
        order, computing no other face's; None at LOD 0. Read-only."""
        faces = check_faces(faces)
        if self._faces is None:
            return None
        if faces == FACES:
            return self.face_density
        if "face_density" in self.__dict__:  # already computed: a slice of it
            planes = self.face_density
            assert planes is not None  # a LOD chunk
            return _readonly(planes[[FACES.index(face) for face in faces]])
        return _readonly(self._faces(faces))

    def mesh(self) -> Mesh:
        """The chunk's surface: seamless marching cubes with per-vertex material and colour.

        Positions are chunk-local in blocks (0..N*s); normals come from central differences
        that use the density halo, so they agree across seams. Each vertex carries the
        material of the solid sample of its edge and that material's palette colour (opaque
        RGBA). A uniform chunk gives an empty mesh without meshing.
        """
        if self.uniform is not None:
            mesh = Mesh.empty()
            vertex_materials = np.zeros(0, dtype=np.uint8)
        else:
            mesh = marching_cubes_with_halo(self.density_halo, materials=self.materials_halo)
            assert mesh.materials is not None  # asked for by passing materials
            vertex_materials = mesh.materials
            if self.spacing != 1:
                mesh = dataclasses.replace(mesh, positions=mesh.positions * self.spacing)
        return dataclasses.replace(
            mesh, materials=vertex_materials, colors=materials.COLOR_TABLE_RGBA[vertex_materials]
        )

    def digest(self) -> str:
        """SHA-256 (hex) of the density bytes followed by the materials bytes.

        The same in every process and machine for the same generator version, config, seed
        and coordinates; the golden tests pin it.
        """
        return hashlib.sha256(self.density.tobytes() + self.materials.tobytes()).hexdigest()

    @property
    def is_empty(self) -> bool:
        """Whether the chunk holds no solid voxel (air and water only)."""
        return not bool((self.density[:-1, :-1, :-1] > 0).any())


PLANE_CACHE_SIZE = 1024
"""LOD face planes (one (2N+1)^2 float32 plane of ``Chunk.face_density``, 17 KB for N = 32)
the process keeps (one cache for every ``World``, as ``COLUMN_CACHE_SIZE``), least recently
used dropped first: at most about 17 MB. Two chunks that
share a face (the same level, neighbours across it, vertically or horizontally) share its
plane, so the second one's ``face_density`` computes none of it; the bytes are the same
either way (a plane holds world points' densities)."""


class _ColumnGrid:
    """The lattice column fields of one LOD chunk column, computed on demand and kept.

    A grid over the union of the lattice x (and z) coordinates its chunks' bodies and face
    planes use (``xs``, ``zs``: ascending int64 world blocks); ``fields`` (3, nz, nx)
    float64 height, overhang amplitude and cave ceiling, valid where ``done`` (nz, nx).
    Thread-safe: one lock per grid, held while missing entries are computed.
    """

    def __init__(self, xs: npt.NDArray[np.int64], zs: npt.NDArray[np.int64]) -> None:
        self.xs = xs
        self.zs = zs
        self.fields = np.empty((3, zs.size, xs.size), dtype=np.float64)  # valid where done
        self.done = np.zeros((zs.size, xs.size), dtype=np.bool_)
        self._lock = threading.Lock()

    def get(
        self,
        packed: PackedWorld,
        lattice_x: npt.NDArray[np.int64],
        lattice_z: npt.NDArray[np.int64],
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Height, amplitude, ceiling ((len(lattice_z), len(lattice_x)) float64, fresh arrays)
        at the columns (lattice_x[i], lattice_z[k]), all of which the grid holds."""
        columns = np.searchsorted(self.xs, lattice_x)
        rows = np.searchsorted(self.zs, lattice_z)
        # Callers ask only for columns of the grid (World.lod_column_fields checks its input).
        assert (self.xs[columns] == lattice_x).all()
        assert (self.zs[rows] == lattice_z).all()
        with self._lock:
            if not self.done[np.ix_(rows, columns)].all():
                density_field.fill_column_grid(
                    packed.layers,
                    packed.seeds,
                    packed.tables,
                    packed.splines,
                    packed.spline_counts,
                    packed.scalars,
                    self.xs,
                    self.zs,
                    rows,
                    columns,
                    self.fields,
                    self.done,
                )
            picked = self.fields[:, rows[:, None], columns[None, :]]
        return picked[0], picked[1], picked[2]


_CACHE_LOCK = threading.Lock()
_COLUMNS: OrderedDict[tuple[str, int, int, int, int], _ColumnGrid] = OrderedDict()
"""The process's kept chunk-column grids, by (config digest, seed, spacing, x, z)."""
_PLANES: OrderedDict[tuple[str, int, int, int, int, int, int], npt.NDArray[np.float32]] = (
    OrderedDict()
)
"""The process's kept face planes, by (config digest, seed, axis, spacing, plane
coordinate, in-plane origins)."""


def clear_lod_caches() -> None:
    """Drop every kept column grid and face plane (``COLUMN_CACHE_SIZE``,
    ``PLANE_CACHE_SIZE``); benchmarks use it for cold figures. Changes no chunk's bytes."""
    with _CACHE_LOCK:
        _COLUMNS.clear()
        _PLANES.clear()


class World:
    """A world: a config and a seed. Cheap to create; chunks are generated on demand.

    ``World(seed, preset="default")`` uses a preset of ``worldgen.terrain.presets``;
    ``World.from_config(config, seed)`` any validated ``WorldConfig``.
    """

    def __init__(self, seed: int, preset: str = "default") -> None:
        self._init(presets.get(preset), seed)

    @classmethod
    def from_config(cls, config: WorldConfig, seed: int) -> World:
        """A world of ``config`` (a validated ``WorldConfig``) and ``seed``."""
        if not isinstance(config, WorldConfig):
            raise InvalidArgumentType(
                f"config must be a WorldConfig, got {type(config).__name__}", parameter="config"
            )
        world = cls.__new__(cls)
        world._init(config, seed)
        return world

    def _init(self, config: WorldConfig, seed: int) -> None:
        self.seed = check_seed(seed)
        self.config = config
        self.chunk_size = config.chunk_size
        self.digest = config.digest()
        self._packed: PackedWorld = pack(config, self.seed)
        low, high = config.surface_bounds()
        self._surface_low = low
        self._surface_high = high
        # The key of this world's entries in the process's LOD caches: worlds of one config
        # and seed have the same column fields and planes.
        self._cache_id = (self.digest, self.seed)

    def __repr__(self) -> str:
        return f"World(seed={self.seed}, preset={self.config.name!r})"

    # --- bounds ---------------------------------------------------------------------------

    def check_chunk(
        self, cx: object, cy: object, cz: object, lod: object = 0
    ) -> tuple[int, int, int]:
        """Validate chunk coordinates at level of detail ``lod``; return them as ints.

        Raises ``InvalidArgumentType`` for non-integers (floats, bools, strings: never
        truncated), ``LevelOutOfRange`` for a level outside [0, MAX_LOD] and
        ``ChunkOutOfBounds`` naming the bound (at that level) for a chunk outside the world.
        Bounds scale with s = 2^lod: cx and cz in [-2^25 / (N*s), 2^25 / (N*s)), cy from
        floor(min_y / (N*s)) to ceil(max_y / (N*s)) - 1, so the levels cover the same world.
        """
        coords = (
            _check_coordinate("cx", cx),
            _check_coordinate("cy", cy),
            _check_coordinate("cz", cz),
        )
        level = _check_lod(lod)
        n = self.chunk_size
        span = n << level
        at = f"chunk size {n}" if level == 0 else f"chunk size {n} at lod {level} ({span} blocks)"
        limit = WORLD_XZ_LIMIT // span
        for name, value in (("cx", coords[0]), ("cz", coords[2])):
            if not -limit <= value < limit:
                raise ChunkOutOfBounds(
                    f"chunk {name}={value} lies outside the world: |{name[1]}| of every block "
                    f"must stay below 2^25 = {WORLD_XZ_LIMIT}, so {name} must be in "
                    f"[{-limit}, {limit - 1}] for {at}",
                    parameter=name,
                )
        low, high = self.config.min_y // span, -(-self.config.max_y // span)
        if not low <= coords[1] < high:
            raise ChunkOutOfBounds(
                f"chunk cy={coords[1]} lies outside the world: y must be in "
                f"[{self.config.min_y}, {self.config.max_y}) for preset {self.config.name!r}, "
                f"so cy must be in [{low}, {high - 1}] for {at}",
                parameter="cy",
            )
        return coords

    # --- generation -----------------------------------------------------------------------

    def chunk(self, cx: object, cy: object, cz: object, lod: object = 0) -> Chunk:
        """Generate chunk (cx, cy, cz) at level of detail ``lod``: density, materials, halos.

        ``lod`` k in [0, MAX_LOD] samples every s = 2^k blocks (see ``Chunk``); coordinates
        are validated as by :meth:`check_chunk`. A LOD-k chunk is computed at its own sample
        points (never from LOD-0 chunks); its densities equal LOD 0's at the same world
        points bit for bit, its materials follow the surface rules applied to its samples
        (``Chunk.materials``), and for k >= 1 ``face_density`` gives the face planes at the
        finer spacing.
        """
        coords = self.check_chunk(cx, cy, cz, lod)
        level = _check_lod(lod)
        started = time.perf_counter()
        n = self.chunk_size
        spacing = 1 << level
        origin = (coords[0] * n * spacing, coords[1] * n * spacing, coords[2] * n * spacing)
        if level == 0:
            density, ids, uniform = self._generate(origin)
            faces = None
        else:
            density, ids, uniform = self._generate_sparse(origin, spacing)
            faces = functools.partial(self._face_density, origin, spacing, density)
        owned: tuple[Tree, ...] = ()
        if self.config.trees is not None and level == 0:
            # Imported here: trees read the top surface (topdown), which is built on World.
            from worldgen.terrain import trees

            ids, owned = trees.plant(self, origin, ids)
        return Chunk(
            coords=coords,
            origin=origin,
            size=n,
            density_halo=density,
            materials_halo=ids,
            uniform=uniform,
            generation_ms=(time.perf_counter() - started) * 1000.0,
            lod=level,
            spacing=spacing,
            _faces=faces,
            trees=owned,
        )

    def _fine_extent(
        self, origin: tuple[int, int, int]
    ) -> tuple[tuple[int, int, int], tuple[int, int, int]]:
        """World origin and (ny, nz, nx) of the fine grid a chunk at ``origin`` needs."""
        n = self.chunk_size
        lookahead = max(HALO, self.config.surface.dirt_depth)
        side = n + 2 * HALO + 1
        fine_origin = (origin[0] - HALO, origin[1] - HALO, origin[2] - HALO)
        return fine_origin, (n + HALO + 1 + lookahead, side, side)

    def _generate(
        self, origin: tuple[int, int, int], *, skip_uniform: bool = True
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.uint8], float | None]:
        """Density with halo, materials with halo, and the uniform value if one was proved.

        ``skip_uniform=False`` computes every chunk in full (tests use it to check that a
        proved-uniform chunk equals its full computation bit for bit).
        """
        config = self.config
        n = self.chunk_size
        packed = self._packed
        cell, cell_y = config.cell_width, config.cell_height
        limit = config.density_limit
        fine_origin, shape = self._fine_extent(origin)
        ny, nz, nx = shape
        # The lattice covers every cell the fine grid touches, plus the far corners.
        lx0 = (fine_origin[0] // cell) * cell
        lz0 = (fine_origin[2] // cell) * cell
        ly0 = (fine_origin[1] // cell_y) * cell_y
        lnx = (fine_origin[0] + nx - 1) // cell - lx0 // cell + 2
        lnz = (fine_origin[2] + nz - 1) // cell - lz0 // cell + 2
        lny = (fine_origin[1] + ny - 1) // cell_y - ly0 // cell_y + 2
        ly_top = ly0 + (lny - 1) * cell_y

        # Whole-world bounds: above every possible surface, or below it and every cave.
        if skip_uniform and ly0 >= self._surface_high:
            return self._uniform(origin, -limit, open_air=True)
        # Caves carve only at or above caves.min_y; without caves nothing is carved anywhere.
        caves_reach = config.caves.min_y if config.caves.enabled else np.inf
        if skip_uniform and ly_top <= self._surface_low and ly_top < caves_reach:
            return self._uniform(origin, limit, open_air=False)

        heights, amplitudes, ceilings = density_field.column_grid(
            packed.layers,
            packed.seeds,
            packed.tables,
            packed.splines,
            packed.spline_counts,
            packed.scalars,
            lx0,
            lz0,
            lnx,
            lnz,
            cell,
        )
        # The same bounds for this chunk's columns only.
        if skip_uniform and ly0 >= float((heights + amplitudes).max()) + limit:
            return self._uniform(origin, -limit, open_air=True)
        if (
            skip_uniform
            and ly_top <= float((heights - amplitudes).min()) - limit
            and ly_top < caves_reach
        ):
            return self._uniform(origin, limit, open_air=False)

        terrain_lattice, final_lattice = density_field.lattice_grid(
            packed.layers,
            packed.seeds,
            packed.tables,
            packed.scalars,
            lx0,
            ly0,
            lz0,
            lny,
            cell,
            cell_y,
            heights,
            amplitudes,
            ceilings,
        )
        lattice_origin = (lx0, ly0, lz0)
        density = density_field.interpolate(
            final_lattice, lattice_origin, cell, cell_y, fine_origin, shape
        )
        terrain = density_field.interpolate(
            terrain_lattice, lattice_origin, cell, cell_y, fine_origin, shape
        )
        voxel_origin = (origin[0] - 1, origin[1] - 1, origin[2] - 1)
        ids = assign_materials(
            density, terrain, fine_origin, voxel_origin, n + 2, packed.scalars, 1
        )
        ids = biomes.decorate(packed, config, ids, voxel_origin, 1)  # issue 13 content (F)
        return density[1 : n + 4, 1 : n + 4, 1 : n + 4], ids, None

    def _generate_sparse(
        self, origin: tuple[int, int, int], spacing: int, *, skip_uniform: bool = True
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.uint8], float | None]:
        """:meth:`_generate` for a LOD chunk whose samples lie ``spacing`` blocks apart."""
        n = self.chunk_size
        xs, ys, zs = self.sample_axes(origin, spacing)
        fine_origin = (int(xs[0]), int(ys[0]), int(zs[0]))
        fields = self._sparse_density(
            xs,
            ys,
            zs,
            functools.partial(self._column_grid, origin, spacing),
            skip_uniform=skip_uniform,
        )
        if isinstance(fields, float):
            return self._uniform(origin, fields, open_air=fields < 0, spacing=spacing)
        density, terrain = fields
        assert terrain is not None  # asked for
        voxel_origin = (origin[0] - spacing, origin[1] - spacing, origin[2] - spacing)
        ids = assign_materials(
            density, terrain, fine_origin, voxel_origin, n + 2, self._packed.scalars, spacing
        )
        ids = biomes.decorate(self._packed, self.config, ids, voxel_origin, spacing)  # (F)
        return density[1 : n + 4, 1 : n + 4, 1 : n + 4], ids, None

    def lod_column_fields(
        self,
        lod: object,
        cx: object,
        cz: object,
        xs: npt.NDArray[np.int64],
        zs: npt.NDArray[np.int64],
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """Column fields of lattice columns of LOD chunk column (lod, cx, cz), kept for its chunks.

        xs, zs : ascending int64 world x and z, each a lattice column (a multiple of
        ``cell_width``) of the column's bodies or face planes: within [ox, ox + N*s] (ox =
        cx * N * s) at steps of ``max(cell_width, s // 2)``, for instance. Returns height,
        overhang amplitude and cave ceiling, each (len(zs), len(xs)) float64 [z][x], the
        values of ``density.column_grid``; they stay in the process's column cache
        (``COLUMN_CACHE_SIZE``), so the column's chunks generated next compute none of them
        (what the column index, ``worldgen.terrain.columns``, can share with the chunks).
        ``lod`` must be at least 1 (LOD 0 keeps no columns); raises the errors of
        :meth:`check_chunk` and ``InvalidArgumentValue`` for columns outside the grid.
        """
        level = _check_lod(lod)
        span = self.chunk_size << level
        x, _, z = self.check_chunk(cx, self.config.min_y // span, cz, level)
        if level == 0:
            raise InvalidArgumentValue(
                "lod_column_fields needs lod >= 1: LOD-0 chunks keep no column fields",
                parameter="lod",
            )
        grid = self._column_grid((x * span, 0, z * span), 1 << level)
        xs, zs = np.asarray(xs, dtype=np.int64), np.asarray(zs, dtype=np.int64)
        for name, wanted, axis in (("xs", xs, grid.xs), ("zs", zs, grid.zs)):
            slots = np.searchsorted(axis, wanted)
            if wanted.ndim != 1 or not (
                (slots < axis.size).all()
                and (axis[np.minimum(slots, axis.size - 1)] == wanted).all()
            ):
                raise InvalidArgumentValue(
                    f"{name} must be lattice columns of chunk column (lod={level}, cx={x}, "
                    f"cz={z}): multiples of {self.config.cell_width} its chunks sample",
                    parameter=name,
                )
        return grid.get(self._packed, xs, zs)

    def _column_grid(self, origin: tuple[int, int, int], spacing: int) -> _ColumnGrid:
        """The kept column fields of the LOD chunk column at ``origin`` (x and z), made empty on
        first use; least recently used ones beyond ``COLUMN_CACHE_SIZE`` are dropped."""
        key = (*self._cache_id, spacing, origin[0], origin[2])
        with _CACHE_LOCK:
            grid = _COLUMNS.get(key)
            if grid is not None:
                _COLUMNS.move_to_end(key)
                return grid
        n, cell = self.chunk_size, self.config.cell_width
        body_x, _, body_z = self.sample_axes(origin, spacing)
        axes = []
        for a, body in ((0, body_x), (2, body_z)):
            face = _axis(origin[a], 2 * n + 1, spacing // 2)
            axes.append(
                np.union1d(
                    density_field.axis_cells(body, cell)[0], density_field.axis_cells(face, cell)[0]
                )
            )
        with _CACHE_LOCK:
            grid = _COLUMNS.setdefault(key, _ColumnGrid(axes[0], axes[1]))
            _COLUMNS.move_to_end(key)
            while len(_COLUMNS) > COLUMN_CACHE_SIZE:
                _COLUMNS.popitem(last=False)
        return grid

    def sample_axes(
        self, origin: tuple[int, int, int], spacing: int
    ) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64], npt.NDArray[np.int64]]:
        """World x, y, z (int64, ascending) of the samples a LOD chunk at ``origin`` computes.

        In sample units from -HALO to N + 1 on x and z (the density halo reaches N + 1, and
        so do the normals of the materials halo's last voxel) and to N + max(1, scan) on y,
        scan being the surface rules' look-ahead (``surface.surface_scan``).
        """
        n = self.chunk_size
        scan = surface_scan(self.config.surface.dirt_depth, spacing)
        return (
            _axis(origin[0] - HALO * spacing, n + HALO + 2, spacing),
            _axis(origin[1] - HALO * spacing, n + HALO + 1 + max(1, scan), spacing),
            _axis(origin[2] - HALO * spacing, n + HALO + 2, spacing),
        )

    def _sparse_density(
        self,
        xs: npt.NDArray[np.int64],
        ys: npt.NDArray[np.int64],
        zs: npt.NDArray[np.int64],
        columns: Callable[[], _ColumnGrid],
        *,
        skip_uniform: bool = True,
        terrain: bool = True,
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32] | None] | float:
        """Final and terrain density (each (ny, nz, nx) float32) at the points (xs, ys, zs).

        xs, ys, zs : ascending int64 world coordinates. Only the lattice points those points'
        cells use are evaluated; their column fields come from ``columns()`` (the chunk
        column's :meth:`_column_grid`, asked for only past the whole-world bounds), which must
        hold every lattice column they need.
        ``terrain=False`` leaves the terrain density out (None).
        Returns instead the value (+L or -L) every point provably
        has when the needed lattice lies wholly above every surface or below every surface
        and cave (the same bounds as :meth:`_generate`, over the needed lattice only; a
        trilinear mix of equal corners is that value exactly).
        """
        config = self.config
        packed = self._packed
        cell, cell_y = config.cell_width, config.cell_height
        limit = config.density_limit
        lattice_x, x_lower, x_upper, x_fractions = density_field.axis_cells(xs, cell)
        lattice_y, y_lower, y_upper, y_fractions = density_field.axis_cells(ys, cell_y)
        lattice_z, z_lower, z_upper, z_fractions = density_field.axis_cells(zs, cell)
        cells = (
            (x_lower, x_upper, x_fractions),
            (y_lower, y_upper, y_fractions),
            (z_lower, z_upper, z_fractions),
        )
        ly0, ly_top = int(lattice_y[0]), int(lattice_y[-1])
        caves_reach = config.caves.min_y if config.caves.enabled else np.inf
        if skip_uniform and ly0 >= self._surface_high:
            return -limit
        if skip_uniform and ly_top <= self._surface_low and ly_top < caves_reach:
            return limit
        heights, amplitudes, ceilings = columns().get(packed, lattice_x, lattice_z)
        if skip_uniform and ly0 >= float((heights + amplitudes).max()) + limit:
            return -limit
        if (
            skip_uniform
            and ly_top <= float((heights - amplitudes).min()) - limit
            and ly_top < caves_reach
        ):
            return limit
        terrain_lattice, final_lattice = density_field.sparse_lattice_grid(
            packed.layers,
            packed.seeds,
            packed.tables,
            packed.scalars,
            lattice_x,
            lattice_y,
            lattice_z,
            heights,
            amplitudes,
            ceilings,
        )
        density = density_field.sparse_interpolate(final_lattice, *cells)
        if not terrain:
            return density, None
        return density, density_field.sparse_interpolate(terrain_lattice, *cells)

    def _face_density(
        self,
        origin: tuple[int, int, int],
        spacing: int,
        density_halo: npt.NDArray[np.float32],
        wanted: tuple[str, ...],
    ) -> npt.NDArray[np.float32]:
        """(len(wanted), 2N+1, 2N+1) float32: the planes of ``Chunk.face_density`` of the LOD
        chunk at ``origin`` of the faces ``wanted`` (in ``FACES`` order), no other computed.

        The even entries are the chunk's own samples (``density_halo``, copied). Where the
        finer spacing is at least a lattice cell the odd entries need lattice points of their
        own, so only they are computed, in two tensor products per pair of opposite planes
        (odd rows by every column, even rows by odd columns); finer, both share the lattice
        and one product computes each pair whole. Planes the world keeps
        (``PLANE_CACHE_SIZE``: a neighbour's face) are copied instead.
        """
        n = self.chunk_size
        half = spacing // 2
        side = 2 * n + 1
        faces = np.empty((len(FACES), side, side), dtype=np.float32)  # the wanted written
        density = density_halo[1 : n + 2, 1 : n + 2, 1 : n + 2]
        every = [_axis(origin[a], side, half) for a in range(3)]
        grid = functools.partial(self._column_grid, origin, spacing)
        for axis in range(3):  # x, y, z: one pair of opposite planes at a time
            array_axis = (2, 0, 1)[axis]
            # World axes of the in-plane array axes, in array order ([y, z, x] minus normal).
            rows, columns = (a for a in (1, 2, 0) if a != axis)
            # A plane another chunk (the neighbour across it) already computed is taken as it
            # is: its samples are world points' densities, the same in every chunk.
            keys = [
                (axis, spacing, origin[axis] + high * n * spacing, origin[rows], origin[columns])
                for high in (0, 1)
            ]
            todo = []
            for high, key in enumerate(keys):
                if FACES[2 * axis + high] not in wanted:
                    continue
                kept = self._kept_plane(key)
                if kept is None:
                    todo.append(high)
                else:
                    faces[2 * axis + high] = kept
            if not todo:
                continue
            pair = np.empty((len(todo), side, side), dtype=np.float32)
            pair[:, ::2, ::2] = np.stack([np.take(density, h * n, array_axis) for h in todo])
            products = (
                (((1, 2), (0, 1), (slice(1, None, 2), slice(None))),
                 ((0, 2), (1, 2), (slice(None, None, 2), slice(1, None, 2))))
                if half >= max(self.config.cell_width, self.config.cell_height)
                else (((0, 1), (0, 1), (slice(None), slice(None))),)
            )  # fmt: skip
            for row_step, column_step, target in products:
                points = list(every)
                points[axis] = np.array([keys[h][2] for h in todo], dtype=np.int64)
                points[rows] = np.ascontiguousarray(every[rows][row_step[0] :: row_step[1]])
                points[columns] = np.ascontiguousarray(
                    every[columns][column_step[0] :: column_step[1]]
                )
                fields = self._sparse_density(points[0], points[1], points[2], grid, terrain=False)
                pair[(slice(None), *target)] = (
                    fields if isinstance(fields, float) else np.moveaxis(fields[0], array_axis, 0)
                )
            for plane, high in zip(pair, todo, strict=True):
                faces[2 * axis + high] = plane
                self._keep_plane(keys[high], plane.copy())  # its own 17 KB, not the pair
        return faces if wanted == FACES else faces[[FACES.index(face) for face in wanted]]

    def _kept_plane(self, key: tuple[int, int, int, int, int]) -> npt.NDArray[np.float32] | None:
        """This world's face plane kept under ``key`` (axis, spacing, plane coordinate,
        in-plane origins), or None."""
        with _CACHE_LOCK:
            plane = _PLANES.get((*self._cache_id, *key))
            if plane is not None:
                _PLANES.move_to_end((*self._cache_id, *key))
            return plane

    def _keep_plane(
        self, key: tuple[int, int, int, int, int], plane: npt.NDArray[np.float32]
    ) -> None:
        """Keep face plane ``plane`` ((2N+1, 2N+1) float32, not changed after) under ``key``."""
        with _CACHE_LOCK:
            _PLANES[(*self._cache_id, *key)] = plane
            _PLANES.move_to_end((*self._cache_id, *key))
            while len(_PLANES) > PLANE_CACHE_SIZE:
                _PLANES.popitem(last=False)

    def _uniform(
        self, origin: tuple[int, int, int], value: float, *, open_air: bool, spacing: int = 1
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.uint8], float]:
        """Density and materials of a chunk whose lattice is all ``value`` (+L or -L)."""
        n = self.chunk_size
        density = np.full((n + 3, n + 3, n + 3), value, dtype=np.float32)
        ys = _axis(origin[1] - spacing, n + 2, spacing)
        if open_air:
            rows = np.where(ys < self.config.sea_level, materials.WATER, materials.AIR)
        else:
            floor = self.config.min_y + self.config.surface.bedrock_layers
            rows = np.where(ys < floor, materials.BEDROCK, materials.STONE)
        ids = np.broadcast_to(rows.astype(np.uint8)[:, None, None], (n + 2, n + 2, n + 2))
        if not open_air:  # issue 13 content (F): ores and deepslate in solid rock
            corner = (origin[0] - spacing, origin[1] - spacing, origin[2] - spacing)
            ids = biomes.decorate(self._packed, self.config, ids, corner, spacing)
        return density, ids, value


@functools.cache
def _warm_world() -> None:
    world = World(0, "default")
    world.chunk(0, 0, 0)


_warmup.register(_warm_world)
