"""``WorldConfig``: every tunable of the terrain, as a frozen, JSON-serialisable dataclass tree.

A config plus a seed determines every byte of every chunk. ``digest()`` hashes the config's
canonical JSON (sorted keys, no whitespace, floats by ``repr``); it is part of cache keys, so
two configs that differ in any field never share a cached chunk. ``from_json(to_json(c)) == c``.

Validation happens on construction: a value outside its range raises ``InvalidConfig`` whose
message and ``parameter`` name the field by its path (``caves.cheese.frequency``) and the allowed
range.

Units: heights, margins and amplitudes are in blocks (one block = one world unit); noise
frequencies are in cycles per block; splines map a noise value to blocks or to a factor.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import unicodedata
from dataclasses import dataclass, field
from typing import Any, Self, cast

from worldgen.errors import InvalidConfig

CHUNK_SIZES = (16, 32, 64)
"""Chunk edge lengths a world may use (all multiples of every coarse cell size allowed)."""

WORLD_Y_MIN = -2048
WORLD_Y_MAX = 2048
"""The vertical range every world lives in; a preset may narrow it."""

WORLD_XZ_LIMIT = 2**25
"""|x| and |z| of any block stay below this (chunks beyond raise ChunkOutOfBounds)."""

CELL_SIZES = (2, 4, 8)
"""Coarse-lattice cell edges allowed for the interpolated 3D density (they divide every N)."""

MAX_SPLINE_POINTS = 16
MAX_OCTAVES = 8
MAX_FREQUENCY = 1.0
"""Above one cycle per block a noise aliases on the integer sample grid."""

NOISE_FAMILIES = ("opensimplex2s", "perlin")
"""Noise families a layer may use; the first is the default."""
DEFAULT_NOISE_FAMILY = NOISE_FAMILIES[0]

MAX_DIRT_DEPTH = 8
"""The surface rules look this far above a voxel at most; it bounds the chunk's halo."""


_UNPRINTABLE = ("Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp")
"""Unicode categories a name may not hold: controls (NUL, ESC), formats (the bidi overrides
such as U+202E, zero-width joiners), surrogates, private use, unassigned, line and paragraph
separators. A name is shown in pages, logs and file names, where these hide or reorder text."""


def _check_name(path: str, value: object) -> None:
    """Raise ``InvalidConfig`` unless ``value`` is 1 to 64 printable characters."""
    if not isinstance(value, str) or not 1 <= len(value) <= 64:
        raise _fail(path, "must be a string of 1 to 64 characters")
    for index, character in enumerate(value):
        category = unicodedata.category(character)
        if category in _UNPRINTABLE:
            raise _fail(
                path,
                f"must hold printable characters only, got U+{ord(character):04X} "
                f"({unicodedata.name(character, 'unnamed')}, category {category}) at {index}",
            )


def _fail(path: str, message: str) -> InvalidConfig:
    return InvalidConfig(f"{path}: {message}", parameter=path)


def _check_number(path: str, value: object, low: float, high: float) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _fail(path, f"must be a number in [{low}, {high}], got {value!r}")
    if not (math.isfinite(value) and low <= value <= high):
        raise _fail(path, f"must be in [{low}, {high}], got {value!r}")


def _check_int(path: str, value: object, low: int, high: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _fail(path, f"must be an int in [{low}, {high}], got {value!r}")
    if not low <= value <= high:
        raise _fail(path, f"must be in [{low}, {high}], got {value}")


@dataclass(frozen=True)
class Spline:
    """A piecewise-linear map from a noise value to a height or factor.

    ``points`` are (x, y) pairs with strictly increasing x; below the first x the first y
    holds, above the last x the last y.
    """

    points: tuple[tuple[float, float], ...]

    def validate(self, path: str) -> None:
        """Raise ``InvalidConfig`` naming ``path`` if the points are not a valid spline."""
        if not isinstance(self.points, tuple) or not 1 <= len(self.points) <= MAX_SPLINE_POINTS:
            raise _fail(f"{path}.points", f"must hold 1 to {MAX_SPLINE_POINTS} (x, y) pairs")
        previous = -math.inf
        for index, point in enumerate(self.points):
            if not isinstance(point, tuple) or len(point) != 2:
                raise _fail(f"{path}.points[{index}]", f"must be an (x, y) pair, got {point!r}")
            _check_number(f"{path}.points[{index}].x", point[0], -1e6, 1e6)
            _check_number(f"{path}.points[{index}].y", point[1], -1e6, 1e6)
            if point[0] <= previous:
                raise _fail(f"{path}.points[{index}].x", "x values must strictly increase")
            previous = point[0]

    @property
    def low(self) -> float:
        """The smallest value the spline takes."""
        return min(y for _, y in self.points)

    @property
    def high(self) -> float:
        """The largest value the spline takes."""
        return max(y for _, y in self.points)

    @property
    def constant(self) -> bool:
        """Whether the spline takes one value everywhere (its noise need not be sampled)."""
        return self.low == self.high


@dataclass(frozen=True)
class NoiseLayer:
    """One fractal noise field: ``octaves`` of ``family`` noise at ``frequency`` cycles per block.

    ``octaves == 0`` turns the layer off (it reads as 0 everywhere and costs nothing).
    ``family`` is ``opensimplex2s`` (the default: 2D ``noise2``, 3D ``noise3_improve_xz``) or
    ``perlin`` (improved Perlin ``noise2``/``noise3``, for comparison: it shows its square
    lattice). The default is left out of the JSON, so configs that do not name a family keep
    their digest, and their worlds their bytes.
    """

    frequency: float
    octaves: int = 1
    lacunarity: float = 2.0
    gain: float = 0.5
    family: str = field(default=DEFAULT_NOISE_FAMILY, metadata={"omit_default": True})

    def validate(self, path: str) -> None:
        """Raise ``InvalidConfig`` naming ``path`` if a field is out of range."""
        _check_number(f"{path}.frequency", self.frequency, 1e-6, MAX_FREQUENCY)
        _check_int(f"{path}.octaves", self.octaves, 0, MAX_OCTAVES)
        _check_number(f"{path}.lacunarity", self.lacunarity, 1.0, 4.0)
        _check_number(f"{path}.gain", self.gain, 0.0, 1.0)
        if self.family not in NOISE_FAMILIES:
            raise _fail(
                f"{path}.family",
                f"must be one of {', '.join(NOISE_FAMILIES)}, got {self.family!r}",
            )


@dataclass(frozen=True)
class HeightConfig:
    """The 2D "noise router": climate-like fields mapped by splines to the surface height.

    ``height = sea_level + continent(C) + inland(C) * mountains(E) * ridge_shape(R)
    + hills(E) * H``, with C the continentalness, E the erosion, R the ridged
    peaks-and-valleys field in [0, 1] and H a small-scale hills fBm.
    """

    continentalness: NoiseLayer
    erosion: NoiseLayer
    ridges: NoiseLayer
    hills_noise: NoiseLayer
    continent: Spline
    inland: Spline
    mountains: Spline
    ridge_shape: Spline
    hills: Spline

    def validate(self, path: str) -> None:
        """Validate every layer and spline; ``inland`` and ``ridge_shape`` stay in [0, 1]."""
        for name in ("continentalness", "erosion", "ridges", "hills_noise"):
            getattr(self, name).validate(f"{path}.{name}")
        for name in ("continent", "inland", "mountains", "ridge_shape", "hills"):
            getattr(self, name).validate(f"{path}.{name}")
        for name in ("inland", "ridge_shape"):
            spline: Spline = getattr(self, name)
            if spline.low < 0.0 or spline.high > 1.0:
                raise _fail(f"{path}.{name}.points", "y values must lie in [0, 1]")
        if self.mountains.low < 0.0:
            raise _fail(f"{path}.mountains.points", "y values (amplitudes) must be >= 0")

    def bounds(self) -> tuple[float, float]:
        """Lowest and highest possible surface height relative to sea level, in blocks."""
        hills_extent = max(abs(self.hills.low), abs(self.hills.high))
        low = self.continent.low - hills_extent
        high = (
            self.continent.high
            + self.inland.high * self.mountains.high * self.ridge_shape.high
            + hills_extent
        )
        return low, high


@dataclass(frozen=True)
class OverhangConfig:
    """3D noise added near the surface: cliffs, arches and overhangs.

    The density gains ``amplitude(E) * fBm3(x, y * vertical_stretch, z)`` blocks, E being the
    erosion (low erosion: rugged, high amplitude).
    """

    noise: NoiseLayer
    amplitude: Spline
    vertical_stretch: float = 1.0

    def validate(self, path: str) -> None:
        """Validate the layer, the spline (amplitudes >= 0) and the stretch."""
        self.noise.validate(f"{path}.noise")
        self.amplitude.validate(f"{path}.amplitude")
        if self.amplitude.low < 0.0:
            raise _fail(f"{path}.amplitude.points", "y values (amplitudes) must be >= 0")
        _check_number(f"{path}.vertical_stretch", self.vertical_stretch, 0.1, 10.0)


@dataclass(frozen=True)
class CaveConfig:
    """Caves carved out of the terrain: caverns ("cheese") and tunnels ("spaghetti").

    Cheese: air where ``fBm3(cheese) > cheese_threshold`` (y squashed by
    ``cheese_vertical_stretch`` for wide, flat caverns). Spaghetti: air where two independent
    noises are both near zero, ``sqrt(a^2 + b^2) < spaghetti_radius``: the intersection of two
    zero-surfaces is a winding tube. Both are expressed in blocks (``*_sharpness`` blocks of
    density per noise unit) and combined with the terrain by ``min``.

    The sea-floor rule: caves fade out above a ceiling that follows the surface height,
    ``land_margin`` blocks below it where the surface is above sea level (caves may open to
    the air on land) and ``sea_margin`` blocks below it where the surface is under water, with
    a linear ramp between over ``coast_blend`` blocks of surface height. So the floor of a sea
    or lake is never holed by a cave, and no cave floods. Nothing is carved below ``min_y``.
    """

    enabled: bool
    cheese: NoiseLayer
    cheese_threshold: float
    cheese_vertical_stretch: float
    cheese_sharpness: float
    spaghetti: NoiseLayer
    spaghetti_radius: float
    spaghetti_sharpness: float
    min_y: int
    land_margin: float
    sea_margin: float
    coast_blend: float = 8.0
    fade: float = 0.25

    def validate(self, path: str) -> None:
        """Validate layers and ranges."""
        if not isinstance(self.enabled, bool):
            raise _fail(f"{path}.enabled", f"must be true or false, got {self.enabled!r}")
        self.cheese.validate(f"{path}.cheese")
        self.spaghetti.validate(f"{path}.spaghetti")
        _check_number(f"{path}.cheese_threshold", self.cheese_threshold, -1.0, 1.0)
        _check_number(f"{path}.cheese_vertical_stretch", self.cheese_vertical_stretch, 0.1, 10.0)
        _check_number(f"{path}.cheese_sharpness", self.cheese_sharpness, 0.0, 1000.0)
        _check_number(f"{path}.spaghetti_radius", self.spaghetti_radius, 0.0, 1.0)
        _check_number(f"{path}.spaghetti_sharpness", self.spaghetti_sharpness, 0.0, 1000.0)
        _check_int(f"{path}.min_y", self.min_y, WORLD_Y_MIN, WORLD_Y_MAX)
        _check_number(f"{path}.land_margin", self.land_margin, 0.0, 256.0)
        _check_number(f"{path}.sea_margin", self.sea_margin, 0.0, 256.0)
        _check_number(f"{path}.coast_blend", self.coast_blend, 0.5, 256.0)
        _check_number(f"{path}.fade", self.fade, 0.01, 10.0)


@dataclass(frozen=True)
class SurfaceConfig:
    """Material rules by depth below open air, height and steepness.

    For a solid voxel, ``depth`` counts the solid voxels between it and the open air above
    (0: open air directly above). Cave air does not count as open air, so cave floors are
    stone. In order of precedence:

    - ``y < world.min_y + bedrock_layers``: bedrock;
    - ``depth >= dirt_depth``: stone;
    - steep (the surface normal's vertical component below ``cliff_normal_y``): stone;
    - ``top >= snow_line``: snow at depth 0, stone below;
    - under water (``top < sea_level``): gravel deeper than ``gravel_depth`` below sea level,
      sand above it;
    - a beach (``top <= sea_level + beach_height``): sand;
    - otherwise grass at depth 0 and dirt below;

    where ``top = y + depth`` is the height of the topmost solid voxel above this one, so each
    column is layered consistently.
    """

    dirt_depth: int
    beach_height: int
    snow_line: int
    cliff_normal_y: float
    gravel_depth: int
    bedrock_layers: int

    def validate(self, path: str) -> None:
        """Validate ranges."""
        _check_int(f"{path}.dirt_depth", self.dirt_depth, 1, MAX_DIRT_DEPTH)
        _check_int(f"{path}.beach_height", self.beach_height, 0, 64)
        _check_int(f"{path}.snow_line", self.snow_line, WORLD_Y_MIN, WORLD_Y_MAX)
        _check_number(f"{path}.cliff_normal_y", self.cliff_normal_y, 0.0, 1.0)
        _check_int(f"{path}.gravel_depth", self.gravel_depth, 0, 4096)
        _check_int(f"{path}.bedrock_layers", self.bedrock_layers, 0, 16)


@dataclass(frozen=True)
class BiomeConfig:
    """Climate biomes (``worldgen.terrain.biomes``): two more 2D fields and the border dither.

    ``temperature`` and ``humidity`` are fBm of (x, z) like the height fields; together with
    the continentalness, erosion, ridges and the river valley they place each column in the
    biome table's parameter space, and the column takes the nearest biome. ``dither`` is the
    half-width of a per-column hash jitter added to every parameter before the lookup (in
    parameter units): borders become a dithered band some ``dither / gradient`` blocks wide
    instead of a clean line. Biomes change surface materials (and, for the tree helper,
    plants), never the density.
    """

    temperature: NoiseLayer
    humidity: NoiseLayer
    dither: float = 0.02

    def validate(self, path: str) -> None:
        """Validate both layers and the dither (in [0, 0.5])."""
        self.temperature.validate(f"{path}.temperature")
        self.humidity.validate(f"{path}.humidity")
        _check_number(f"{path}.dither", self.dither, 0.0, 0.5)


@dataclass(frozen=True)
class RiverConfig:
    """Rivers carved into the surface height along the zero set of a 2D noise.

    With r the river noise at a column and C its continentalness, the channel is where
    ``|r| <= width(C)`` (noise units), its floor at ``sea_level + bed(C)`` blocks; outside it
    the height rises back to the terrain's over a bank of ``bank + bank_slope * (h - bed)``
    noise units (smoothstep), so valleys in high land are wider. Where the bed lies below sea
    level the channel holds water up to sea level (the ordinary water rule); upstream, where
    ``bed(C) >= 0``, the valley runs dry (a source). The river only ever lowers the height,
    and the overhang amplitude fades with the valley, so nothing overhangs the water.
    Rough scale: a noise unit is about ``1 / (2 * frequency)`` blocks across a river.
    """

    noise: NoiseLayer
    width: Spline
    bed: Spline
    bank: float = 0.04
    bank_slope: float = 0.002

    def validate(self, path: str) -> None:
        """Validate the layer, the splines (width in [0, 0.5], bed in [-64, 64]) and banks."""
        self.noise.validate(f"{path}.noise")
        self.width.validate(f"{path}.width")
        self.bed.validate(f"{path}.bed")
        if self.width.low < 0.0 or self.width.high > 0.5:
            raise _fail(f"{path}.width.points", "y values (noise units) must lie in [0, 0.5]")
        if self.bed.low < -64.0 or self.bed.high > 64.0:
            raise _fail(f"{path}.bed.points", "y values (blocks) must lie in [-64, 64]")
        _check_number(f"{path}.bank", self.bank, 1e-3, 1.0)
        _check_number(f"{path}.bank_slope", self.bank_slope, 0.0, 0.1)


@dataclass(frozen=True)
class OreBand:
    """Where one ore occurs: voxels with ``min_y <= y < max_y`` whose ore field passes
    ``threshold`` (see ``OreConfig``)."""

    min_y: int
    max_y: int
    threshold: float

    def validate(self, path: str) -> None:
        """Validate the band (min_y < max_y) and the threshold (in [0, 1])."""
        _check_int(f"{path}.min_y", self.min_y, WORLD_Y_MIN, WORLD_Y_MAX)
        _check_int(f"{path}.max_y", self.max_y, self.min_y + 1, WORLD_Y_MAX)
        _check_number(f"{path}.threshold", self.threshold, 0.0, 1.0)


@dataclass(frozen=True)
class OreConfig:
    """Ores in stone (``worldgen.terrain.ores``) and the deep-stone variant.

    Two independent 3D fields A and B of ``noise`` are evaluated on the coarse lattice and
    interpolated like the density; a stone voxel inside a band becomes coal where
    ``A >= coal.threshold``, iron where ``A <= -iron.threshold``, copper where
    ``B >= copper.threshold``, gold where ``B <= -gold.threshold`` (first match in that
    order). Stone below ``deepslate_y`` is deepslate, the boundary dithered over
    ``deepslate_blend`` blocks by a per-voxel hash (0: a flat boundary); a deepslate_y at or
    below the world's floor means none.
    """

    noise: NoiseLayer
    coal: OreBand
    iron: OreBand
    copper: OreBand
    gold: OreBand
    deepslate_y: int = -64
    deepslate_blend: int = 8

    def validate(self, path: str) -> None:
        """Validate the layer, the bands and the deepslate level."""
        self.noise.validate(f"{path}.noise")
        for name in ORE_NAMES:
            getattr(self, name).validate(f"{path}.{name}")
        _check_int(f"{path}.deepslate_y", self.deepslate_y, WORLD_Y_MIN, WORLD_Y_MAX)
        _check_int(f"{path}.deepslate_blend", self.deepslate_blend, 0, 64)


ORE_NAMES = ("coal", "iron", "copper", "gold")
"""The ores of ``OreConfig``, in the order their rules are tried."""

MAX_VERSION = 999
"""Highest ``WorldConfig.version``."""


@dataclass(frozen=True)
class TreesConfig:
    """Trees (:mod:`worldgen.terrain.trees`): where they may stand and how many there are.

    The world is cut into square cells of ``spacing`` blocks; each cell holds at most one
    candidate column, jittered inside the cell so that candidates of different cells lie at
    least ``min_distance`` blocks apart along x or z. A candidate becomes a tree with the
    probability its biome gives (``worldgen.terrain.trees.BIOME_TREES``) times ``density``
    (at most 1), where its top surface suits the kind (dry, not steeper than ``max_slope``
    blocks of height per block to any of its four neighbours, a soil the kind grows on).
    """

    spacing: int = 8
    min_distance: int = 4
    max_slope: float = 1.0
    density: float = 1.0

    def validate(self, path: str) -> None:
        """Validate ranges (``min_distance`` at most ``spacing``)."""
        _check_int(f"{path}.spacing", self.spacing, 2, 64)
        _check_int(f"{path}.min_distance", self.min_distance, 1, self.spacing)
        _check_number(f"{path}.max_slope", self.max_slope, 0.0, 16.0)
        _check_number(f"{path}.density", self.density, 0.0, 16.0)


@dataclass(frozen=True)
class WorldConfig:
    """Everything that shapes a world, apart from its seed.

    ``cell_width`` and ``cell_height`` set the coarse lattice on which the 3D density is
    evaluated and then trilinearly interpolated (aligned to world coordinates, so the planes two
    chunks share are bit-identical). ``density_limit`` clamps the density (in blocks) at the
    lattice points, which makes chunks far from the surface exactly uniform and lets them be
    produced without any noise.

    ``name`` and ``version`` label the config (a preset is pinned as ``name@version``, e.g.
    ``default@2``); like ``description`` they are part of the digest but never change a
    voxel. ``biomes``, ``rivers`` and ``ores`` switch those features on; None (the default)
    is off.
    """

    name: str
    height: HeightConfig
    overhangs: OverhangConfig
    caves: CaveConfig
    surface: SurfaceConfig
    chunk_size: int = 32
    min_y: int = -512
    max_y: int = 512
    sea_level: int = 0
    cell_width: int = 4
    cell_height: int = 4
    density_limit: float = 2.0
    description: str = field(default="", compare=True)
    # Issue 13: every field below is absent from the JSON at its default, so first-wave
    # configs keep their digest, and their worlds every byte.
    version: int = field(default=1, metadata={"omit_default": True})
    biomes: BiomeConfig | None = field(default=None, metadata={"omit_default": True})
    rivers: RiverConfig | None = field(default=None, metadata={"omit_default": True})
    ores: OreConfig | None = field(default=None, metadata={"omit_default": True})
    trees: TreesConfig | None = field(default=None, metadata={"omit_default": True})

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raise ``InvalidConfig`` naming the first field outside its allowed range."""
        _check_name("name", self.name)
        if not isinstance(self.description, str) or len(self.description) > 1000:
            raise _fail("description", "must be a string of at most 1000 characters")
        for name, allowed in (
            ("chunk_size", CHUNK_SIZES),
            ("cell_width", CELL_SIZES),
            ("cell_height", CELL_SIZES),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value not in allowed:
                raise _fail(name, f"must be one of {allowed}, got {value!r}")
        _check_int("min_y", self.min_y, WORLD_Y_MIN, WORLD_Y_MAX - self.chunk_size)
        _check_int("max_y", self.max_y, self.min_y + self.chunk_size, WORLD_Y_MAX)
        for name in ("min_y", "max_y"):
            if getattr(self, name) % self.chunk_size:
                raise _fail(name, f"must be a multiple of chunk_size ({self.chunk_size})")
        _check_int("sea_level", self.sea_level, self.min_y, self.max_y)
        _check_number("density_limit", self.density_limit, 0.25, 64.0)
        _check_int("version", self.version, 1, MAX_VERSION)
        for name, kind in (("biomes", BiomeConfig), ("rivers", RiverConfig), ("ores", OreConfig)):
            value = getattr(self, name)
            if value is not None and not isinstance(value, kind):
                raise _fail(name, f"must be a {kind.__name__} or null, got {value!r}")
        self.height.validate("height")
        self.overhangs.validate("overhangs")
        self.caves.validate("caves")
        self.surface.validate("surface")
        if self.biomes is not None:
            self.biomes.validate("biomes")
        if self.rivers is not None:
            self.rivers.validate("rivers")
        if self.ores is not None:
            self.ores.validate("ores")
        if self.trees is not None:
            if not isinstance(self.trees, TreesConfig):
                raise _fail("trees", "must be a trees section (an object) or absent")
            self.trees.validate("trees")
        low, high = self.surface_bounds()
        if low <= self.min_y + self.surface.bedrock_layers:
            raise _fail("height.continent", f"the surface can fall to {low:.1f}, below min_y")
        if high >= self.max_y:
            raise _fail("height", f"the surface can rise to {high:.1f}, above max_y")
        if self.caves.enabled and self.caves.min_y < self.min_y + self.surface.bedrock_layers:
            raise _fail("caves.min_y", "must lie above the bedrock floor")

    def surface_bounds(self) -> tuple[float, float]:
        """Lowest and highest y any solid surface can reach, overhangs included, in blocks."""
        low, high = self.height.bounds()
        if self.rivers is not None:  # a river only lowers the surface, to its bed at most
            low = min(low, self.rivers.bed.low)
        reach = self.overhangs.amplitude.high + self.density_limit
        return self.sea_level + low - reach, self.sea_level + high + reach

    # --- JSON ---------------------------------------------------------------------------

    def to_json(self) -> dict[str, Any]:
        """The config as a JSON-ready dict (splines as lists of [x, y] pairs)."""
        return cast(dict[str, Any], _to_plain(self))

    @classmethod
    def from_json(cls, data: object) -> Self:
        """Build and validate a config from a dict as produced by :meth:`to_json`."""
        return cast(Self, _from_plain(cls, data, ""))

    def canonical_json(self) -> str:
        """Compact JSON with sorted keys: the input of :meth:`digest`."""
        return json.dumps(self.to_json(), sort_keys=True, separators=(",", ":"), allow_nan=False)

    def digest(self) -> str:
        """SHA-256 of the canonical JSON, as 64 hex digits: stable across processes."""
        return hashlib.sha256(self.canonical_json().encode()).hexdigest()

    def with_chunk_size(self, chunk_size: int) -> WorldConfig:
        """A copy with another chunk size (validated)."""
        return dataclasses.replace(self, chunk_size=chunk_size)


def _to_plain(value: object) -> object:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {
            f.name: _to_plain(getattr(value, f.name))
            for f in dataclasses.fields(value)
            # Fields added later stay out at their default, so older configs keep their digest.
            if not (f.metadata.get("omit_default") and getattr(value, f.name) == f.default)
        }
    if isinstance(value, tuple):
        return [_to_plain(item) for item in value]
    return value


def _from_plain(cls: type, data: object, path: str) -> object:
    where = path or "config"
    if not isinstance(data, dict):
        raise _fail(where, f"must be a JSON object, got {type(data).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise _fail(f"{path}.{unknown[0]}".lstrip("."), "is not a field of this config")
    missing = [
        name
        for name, f in fields.items()
        if name not in data
        and f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
    ]
    if missing:
        required = f"{path}.{missing[0]}".lstrip(".")
        raise _fail(required, "is required and missing")
    values: dict[str, object] = {}
    for name, item in data.items():
        item_path = f"{path}.{name}".lstrip(".")
        kind = _NESTED.get(str(fields[name].type).removesuffix(" | None"))
        if item is None and str(fields[name].type).endswith(" | None"):
            values[name] = None
        elif kind is Spline:
            values[name] = _spline_from_plain(item, item_path)
        elif kind is not None:
            values[name] = _from_plain(kind, item, item_path)
        else:
            values[name] = item
    try:
        return cls(**values)
    except TypeError as error:
        raise _fail(where, f"missing or malformed fields ({error})") from error


def _spline_from_plain(data: object, path: str) -> Spline:
    if (
        not isinstance(data, dict)
        or set(data) != {"points"}
        or not isinstance(data["points"], list)
    ):
        raise _fail(path, 'must be {"points": [[x, y], ...]}')
    points = []
    for index, point in enumerate(data["points"]):
        if not isinstance(point, list) or len(point) != 2:
            raise _fail(f"{path}.points[{index}]", f"must be an [x, y] pair, got {point!r}")
        points.append((point[0], point[1]))
    spline = Spline(tuple(points))
    spline.validate(path)
    return spline


_NESTED: dict[str, type] = {
    kind.__name__: kind
    for kind in (
        Spline,
        NoiseLayer,
        HeightConfig,
        OverhangConfig,
        CaveConfig,
        SurfaceConfig,
        BiomeConfig,
        RiverConfig,
        OreBand,
        OreConfig,
        TreesConfig,
    )
}
"""Field annotations (strings under postponed evaluation) that name a nested config class."""
