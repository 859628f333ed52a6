"""What a custom world costs the server, and the limits a config must stay within.

Work is counted in units: one unit is one octave of 3D noise at one point (25-50 ns on one
core), the figure every other term is expressed in. :func:`config_cost` counts, for each kind
of request (a chunk, a map tile pixel, a map pixel, a height tile), the units one piece of it
costs a config, by the model laid out in :class:`CostLimits`; :func:`check_cost` refuses a
config (``ConfigTooCostly``, an ``InvalidConfig`` naming the field whose reduction helps most)
that costs more than :data:`COST_RATIO` times ``default@2`` of any kind, or has more noise
layers or octaves than :data:`COST_LIMITS` allow. ``bench/world_cost.py`` measures the model
against real generation, ``tests/test_world_cost.py`` holds the worst accepted config to it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from typing import Any

from worldgen.errors import ConfigTooCostly
from worldgen.terrain import presets, trees
from worldgen.terrain.config import CHUNK_SIZES, NoiseLayer, WorldConfig

COST_RATIO = 4.0
"""A custom world may cost this many times ``default@2`` per chunk, per map tile pixel, per
map pixel and per height tile (``bench/world_cost.py`` measures it)."""
COST_REFERENCE = "default@2"
"""The preset every cost limit is a multiple of."""

UNITS_2D = 0.5
"""Units of one octave of 2D noise at one point (half a 3D one, measured)."""
UNITS_VOXEL = 0.5
"""Units per voxel of a chunk: interpolating the density, the surface rules, the biome pass."""
UNITS_MESH_CELL = 15.0
"""Units per voxel cell the surface crosses: marching cubes, normals and the GLB's bytes
(``default@2``'s surface chunks spend 60 % of their time there)."""
UNITS_TILE_PIXEL = 9.5
"""Units per map pixel at coarse zooms besides the noise: interpolation, rules, colour, PNG."""
UNITS_MAP_PIXEL = 3.5
"""Units per map pixel at one block a pixel besides the noise (less: no lattice column of
its own, and the scan's voxels are shared by the pixels of a cell)."""
UNITS_MAP_LEVEL = 3.0
"""Units per map pixel and lattice level its scan walks down: the pixel's own walk through
the level's cell (its corners' final densities, the interpolation where it may be solid)."""
TILE_COLUMNS = 4
"""Lattice columns scanned per map tile pixel: the four corners of its cell, which pixels a
cell or more apart do not share."""
TREE_POINTS = 2.0
"""Scans per tree candidate: its own top and its four neighbours' heights, which share most
of its lattice corners."""
_HALO_CELLS = 3
"""Lattice points per axis a chunk evaluates beyond its N / cell: the shared plane and the
halo of its normals, one cell each side."""


@dataclasses.dataclass(frozen=True)
class WorldCost:
    """The units (see :class:`CostLimits`) one piece of each kind of work costs a config.

    Attributes
    ----------
    chunk : float
        A LOD-0 chunk in the surface band with its mesh and GLB.
    tile_pixel : float
        One pixel of a map tile at a coarse zoom (the lattice columns of its cell's corners).
    map_pixel : float
        One pixel of a map at one block a pixel.
    height_tile : float
        A height tile: N x N columns of one chunk column.
    """

    chunk: float
    tile_pixel: float
    map_pixel: float
    height_tile: float

    def ratio(self, other: WorldCost) -> dict[str, float]:
        """Each kind's units over ``other``'s."""
        return {
            f.name: getattr(self, f.name) / getattr(other, f.name) for f in dataclasses.fields(self)
        }


@dataclasses.dataclass(frozen=True)
class CostInputs:
    """The numbers of a config that multiply work (:data:`_REDUCTIONS` names their fields).

    Attributes
    ----------
    chunk_size, cell_width, cell_height : int
        N and the lattice cell: N^3 voxels, (N / cell + 3)^3 lattice points a chunk.
    amplitude : float
        The overhangs' largest amplitude (blocks): how far the surface folds around the
        height, and how far down from ``height + amplitude`` a top-surface scan goes.
        (``density_limit`` costs nothing of its own: it widens the band of chunks that
        evaluate 3D noise, and the worst chunk evaluates all of it anyway.)
    vertical_range : int
        ``max_y - min_y``: the most a scan can go down.
    overhang_octaves, cheese_octaves, spaghetti_octaves, ore_octaves : int
        3D octaves per lattice point (caves and ores 0 when off; spaghetti and ores are two
        fields each).
    overhang_frequency, cave_frequency : float
        Cycles per block: how often the surface crosses a voxel column (mesh cells).
    column_octaves : int
        2D octaves of a column's fields (the four height layers and the river).
    biome_octaves : int
        2D octaves of a column's climate (temperature and humidity) when biomes are on.
    tree_density, tree_spacing : float, int
        Tree candidates a chunk judges, each with top-surface scans (density 0: no trees).
    """

    chunk_size: int
    cell_width: int
    cell_height: int
    amplitude: float
    vertical_range: int
    overhang_octaves: int
    cheese_octaves: int
    spaghetti_octaves: int
    ore_octaves: int
    overhang_frequency: float
    cave_frequency: float
    column_octaves: int
    biome_octaves: int
    tree_density: float
    tree_spacing: int

    @classmethod
    def of(cls, config: WorldConfig) -> CostInputs:
        """The inputs of ``config``."""
        caves, overhangs = config.caves, config.overhangs
        column_layers = [
            config.height.continentalness,
            config.height.erosion,
            config.height.ridges,
            config.height.hills_noise,
        ]
        if config.rivers is not None:
            column_layers.append(config.rivers.noise)
        biome_octaves = 0
        if config.biomes is not None:
            biome_octaves = config.biomes.temperature.octaves + config.biomes.humidity.octaves
        planted = config.trees
        return cls(
            chunk_size=config.chunk_size,
            cell_width=config.cell_width,
            cell_height=config.cell_height,
            amplitude=max(overhangs.amplitude.high, 0.0),
            vertical_range=config.max_y - config.min_y,
            overhang_octaves=overhangs.noise.octaves,
            cheese_octaves=caves.cheese.octaves if caves.enabled else 0,
            spaghetti_octaves=caves.spaghetti.octaves if caves.enabled else 0,
            ore_octaves=config.ores.noise.octaves if config.ores is not None else 0,
            overhang_frequency=overhangs.noise.frequency if overhangs.noise.octaves else 0.0,
            cave_frequency=(
                max(caves.cheese.frequency, caves.spaghetti.frequency) if caves.enabled else 0.0
            ),
            column_octaves=sum(layer.octaves for layer in column_layers),
            biome_octaves=biome_octaves,
            tree_density=planted.density if planted is not None else 0.0,
            tree_spacing=planted.spacing if planted is not None else 64,
        )


def cost_of(inputs: CostInputs) -> WorldCost:
    """The units of each kind of work for ``inputs`` (the model of :class:`CostLimits`)."""
    n = inputs.chunk_size
    octaves_3d = inputs.overhang_octaves + inputs.cheese_octaves + 2 * inputs.spaghetti_octaves
    # A top-surface scan: the lattice levels from height + amplitude down to the surface.
    levels = min(
        inputs.amplitude / inputs.cell_height + 2,
        inputs.vertical_range / inputs.cell_height,
    )
    scan = scan_2d(inputs) + levels * max(octaves_3d, 1)
    climate = (inputs.column_octaves + inputs.biome_octaves) * UNITS_2D
    tile_pixel = TILE_COLUMNS * scan + climate + UNITS_TILE_PIXEL
    map_pixel = scan / inputs.cell_width**2 + levels * UNITS_MAP_LEVEL + climate + UNITS_MAP_PIXEL
    # A chunk: every lattice point in the band, every voxel, the cells the surface crosses.
    side = n / inputs.cell_width + _HALO_CELLS
    points = side**2 * (n / inputs.cell_height + _HALO_CELLS)
    lattice = points * (octaves_3d + 2 * inputs.ore_octaves) + side**2 * scan_2d(inputs)
    mesh = n**2 * surface_crossings(inputs) * UNITS_MESH_CELL
    candidates = ((n + 2 * trees.REACH + inputs.tree_spacing) / inputs.tree_spacing) ** 2
    judged = candidates * min(inputs.tree_density, 1.0) * TREE_POINTS * scan
    chunk = lattice + n**2 * climate + n**3 * UNITS_VOXEL + mesh + judged
    return WorldCost(chunk, tile_pixel, map_pixel, n**2 * map_pixel)


def surface_crossings(inputs: CostInputs) -> float:
    """Voxel cells the surface crosses per column of a chunk, at most N / 2.

    One for a height field; the overhang noise folds it where its slope beats the height's
    (one block per block), about ``amplitude * frequency`` of the time, adding four crossings
    per cycle of the band it spans (``2 * amplitude``, at most N); the
    caves four per cycle over the whole chunk.
    """
    n = inputs.chunk_size
    band = min(2 * inputs.amplitude, n)
    folds = min(inputs.amplitude * inputs.overhang_frequency, 1.0)
    crossings = 1 + 4 * band * inputs.overhang_frequency * folds
    crossings += 4 * n * inputs.cave_frequency
    return min(crossings, n / 2)


def scan_2d(inputs: CostInputs) -> float:
    """Units of one lattice column's fields (its 2D noise)."""
    return inputs.column_octaves * UNITS_2D


def config_cost(config: WorldConfig) -> WorldCost:
    """The units of each kind of work ``config`` costs (see :class:`CostLimits`)."""
    return cost_of(CostInputs.of(config))


_REDUCTIONS: dict[str, tuple[str, Any]] = {
    "chunk_size": ("chunk_size", CHUNK_SIZES[0]),
    "cell_width": ("cell_width", 8),
    "cell_height": ("cell_height", 8),
    "amplitude": ("overhangs.amplitude", 0.0),
    "overhang_octaves": ("overhangs.noise.octaves", 0),
    "cheese_octaves": ("caves.cheese.octaves", 0),
    "spaghetti_octaves": ("caves.spaghetti.octaves", 0),
    "ore_octaves": ("ores.noise.octaves", 0),
    "overhang_frequency": ("overhangs.noise.frequency", 0.0),
    "cave_frequency": ("caves.frequency", 0.0),
    "column_octaves": ("height", 0),
    "biome_octaves": ("biomes", 0),
    "tree_density": ("trees.density", 0.0),
    "tree_spacing": ("trees.spacing", 64),
}
"""What each cost input is reduced to, to see how much it helps, and the field it names."""


def costliest_field(inputs: CostInputs, kind: str) -> str:
    """The field path whose reduction lowers ``kind``'s units the most."""
    units = getattr(cost_of(inputs), kind)
    best, saved = "overhangs.amplitude", -1.0
    for name, (path, cheapest) in _REDUCTIONS.items():
        reduced = CostInputs(**{**dataclasses.asdict(inputs), name: cheapest})
        gain = units - getattr(cost_of(reduced), kind)
        if gain > saved:
            best, saved = path, gain
    return best


@dataclasses.dataclass(frozen=True)
class CostLimits:
    """What one config may cost to generate; each bound is documented in the API.

    The model (:func:`config_cost`) counts units of work, one unit being one octave of 3D
    noise at one point, for each kind of request, with N the chunk size, cw x ch the lattice
    cell, A the overhangs' largest amplitude, o3 the 3D octaves of a
    lattice point (overhangs, cheese, spaghetti twice, and ores twice in chunks), o2 the 2D
    octaves of a column (height layers, river; climate: temperature, humidity):

    - a **top-surface scan** of one lattice column (maps, tiles, height tiles, tree
      candidates): ``0.5 * o2 + levels * o3`` with ``levels = min(A / ch + 2,
      (max_y - min_y) / ch)``: it starts at height + A and walks down a lattice level at a
      time, every corner evaluating all 3D octaves;
    - a **tile pixel** (a coarse zoom): four scans (its cell's corners), the climate and 9.5
      units of rules and colour;
    - a **map pixel** (one block a pixel): a scan shared by the cw^2 pixels of a cell, 3 units
      per level of its own walk down, the climate and 3.5 units; a **height tile**: N^2 map
      pixels;
    - a **chunk**: (N / cw + 3)^2 (N / ch + 3) lattice points times o3 (the worst chunk lies
      in the band, where every octave is evaluated), its lattice columns' 2D fields, N^2
      columns of climate, 0.5 a voxel, 15 a mesh cell (N^2 columns, each crossed by the
      surface :func:`surface_crossings` times), and two scans per tree candidate
      (``((N + 2 * trees.REACH + spacing) / spacing)^2 * min(density, 1)``).

    The vertical range multiplies no request's work by itself (a scan starts at the surface's
    reach, not at max_y); it only lets the amplitude grow, which the scans pay for. The
    weights are calibrated against ``bench/world_cost.py``; the model is conservative (the
    worst accepted config measures below its limit, ``tests/test_world_cost.py``).

    Attributes
    ----------
    noise_layers : int
        Noise layers switched on (``octaves > 0``) in the whole config, every section counted.
    total_octaves : int
        Octaves summed over every layer: each is one noise evaluation per sample.
    lattice_octaves : float
        3D octaves per 4 x 4 x 4 blocks (the default lattice cell): the octaves of the 3D layers
        (overhangs, the caves when enabled, the ores when on; spaghetti and the ores count
        twice, each is two noises) times
        the lattice points per default cell, ``(4 / cell_width)^2 * (4 / cell_height)``. 3D
        noise on the lattice is most of a deep chunk's time.
    ratio : float
        Units of each kind at most, as a multiple of ``default@2``'s (:data:`COST_RATIO`).
    chunk, tile_pixel, map_pixel, height_tile : float or None
        Those units: ``ratio`` times ``default@2``'s for each kind (:meth:`default`); None
        leaves the kind unbounded.
    """

    noise_layers: int = 32
    total_octaves: int = 64
    lattice_octaves: float = 16.0
    ratio: float = COST_RATIO
    chunk: float | None = None
    tile_pixel: float | None = None
    map_pixel: float | None = None
    height_tile: float | None = None

    @classmethod
    def default(cls) -> CostLimits:
        """The limits: :data:`COST_RATIO` times ``default@2``'s units of each kind."""
        reference = config_cost(presets.get(COST_REFERENCE))
        return cls(
            **{
                f.name: COST_RATIO * getattr(reference, f.name)
                for f in dataclasses.fields(WorldCost)
            }
        )


COST_LIMITS = CostLimits.default()
"""``default@2`` (biomes, rivers and ores on) uses 11 layers, 27 octaves and 8 lattice octaves
(``default@1`` 7, 18 and 6); its units per kind are a quarter of the unit limits."""
_DEFAULT_CELL = 4


def noise_layers(value: object, path: str = "") -> Iterator[tuple[str, NoiseLayer]]:
    """Every ``NoiseLayer`` in a config tree, with its field path, depth first."""
    if isinstance(value, NoiseLayer):
        yield path, value
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            yield from noise_layers(getattr(value, f.name), f"{path}.{f.name}".lstrip("."))
    elif isinstance(value, tuple):
        for index, item in enumerate(value):
            yield from noise_layers(item, f"{path}[{index}]")


def lattice_octaves(config: WorldConfig) -> float:
    """3D octaves per default lattice cell of ``config`` (see :class:`CostLimits`)."""
    octaves = config.overhangs.noise.octaves
    if config.caves.enabled:
        octaves += config.caves.cheese.octaves + 2 * config.caves.spaghetti.octaves
    if config.ores is not None:
        octaves += 2 * config.ores.noise.octaves  # two fields of one layer
    cells = (_DEFAULT_CELL / config.cell_width) ** 2 * (_DEFAULT_CELL / config.cell_height)
    return octaves * cells


def check_cost(config: WorldConfig, limits: CostLimits = COST_LIMITS) -> None:
    """Raise ``ConfigTooCostly`` naming a field if ``config`` costs more than ``limits``:
    the counts of layers and octaves, then the units of each kind of work (the field named
    is the one whose reduction lowers the exceeded kind's units most)."""
    active = [(path, layer) for path, layer in noise_layers(config) if layer.octaves > 0]
    if len(active) > limits.noise_layers:
        path = active[limits.noise_layers][0]
        raise ConfigTooCostly(
            f"{path}: {len(active)} noise layers are on; at most {limits.noise_layers} may be",
            parameter=path,
        )
    total = sum(layer.octaves for _, layer in active)
    if total > limits.total_octaves:
        path = max(active, key=lambda item: item[1].octaves)[0]
        raise ConfigTooCostly(
            f"{path}.octaves: {total} octaves over all layers; at most {limits.total_octaves}",
            parameter=f"{path}.octaves",
        )
    lattice = lattice_octaves(config)
    if lattice > limits.lattice_octaves:
        raise ConfigTooCostly(
            f"cell_width: {lattice:g} 3D octaves per 4x4x4 blocks (overhangs, caves and ores "
            f"times the lattice points of cell {config.cell_width}x{config.cell_height}); at most "
            f"{limits.lattice_octaves:g}",
            parameter="cell_width",
        )
    _check_units(config, limits)


def _check_units(config: WorldConfig, limits: CostLimits) -> None:
    """Raise ``ConfigTooCostly`` if a kind of work costs more units than ``limits`` allow."""
    inputs = CostInputs.of(config)
    cost = cost_of(inputs)
    for f in dataclasses.fields(WorldCost):
        kind = f.name
        units, most = getattr(cost, kind), getattr(limits, kind)
        if most is not None and units > most:
            path = _refined(config, costliest_field(inputs, kind))
            raise ConfigTooCostly(
                f"{path}: a {kind.replace('_', ' ')} would cost {units:,.0f} units of work, "
                f"more than the {most:,.0f} allowed ({limits.ratio:g} x {COST_REFERENCE}'s); "
                f"reducing {path} lowers it most",
                parameter=path,
            )


def _refined(config: WorldConfig, path: str) -> str:
    """``path``, or for a group of layers its layer that costs most: of ``height`` and
    ``biomes`` the one of most octaves, of the caves' frequency the higher one."""
    if path == "caves.frequency":
        caves = config.caves
        layer = "cheese" if caves.cheese.frequency >= caves.spaghetti.frequency else "spaghetti"
        return f"caves.{layer}.frequency"
    if path not in ("height", "biomes"):
        return path
    layers = [(p, layer) for p, layer in noise_layers(getattr(config, path), path)]
    return f"{max(layers, key=lambda item: item[1].octaves)[0]}.octaves"
