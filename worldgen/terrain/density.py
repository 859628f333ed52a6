"""The density field: numba kernels from world coordinates to density (> 0 is solid).

How a chunk's density is made, step by step:

1. **Columns.** On a coarse 2D lattice (every ``cell_width`` blocks, aligned to world
   multiples) the climate-like fields are sampled: continentalness C, erosion E, ridges R and
   hills H, all OpenSimplex2S ``noise2`` fBm of (x, z). Splines map them to the surface height
   ``h`` and the overhang amplitude ``A(E)``; the cave ceiling follows ``h`` (see
   ``CaveConfig``). Where the config has rivers, the river valley lowers ``h`` and fades
   ``A`` (:mod:`worldgen.terrain.rivers`) before the cave ceiling is taken.
2. **Lattice.** At every coarse 3D point (``cell_height`` apart in y) the terrain density is
   ``t = clamp(h - y + A * fBm3(x, y * stretch, z), -L, L)`` (3D noise by
   ``noise3_improve_xz``, Y being up), and the final density
   ``d = clamp(min(t, caves), -L, L)``, caves being the cheese and spaghetti terms lifted
   above the ceiling. ``L`` is ``density_limit``. Noise whose contribution provably cannot
   change a clamped value is not evaluated (for instance the overhang noise where
   ``|h - y| >= A + L``); that skips work without changing a bit.
3. **Interpolation.** Every integer point takes the trilinear interpolation of its lattice
   cell, always the cell ``floor(p / cell)`` with the form ``a + f * (b - a)`` along x, then z,
   then y. The lattice and the cell choice depend only on world coordinates, so a point shared
   by two chunks gets the same bits in both.

A chunk whose lattice is provably all ``+L`` or all ``-L`` (deep rock, open sky) is uniform:
its density is that constant exactly, so it needs no noise at all.

Level-of-detail chunks sample every ``2^k`` blocks. Their points are computed directly, by
the same steps on only the lattice coordinates their cells use (``axis_cells``,
``sparse_column_grid``, ``sparse_lattice_grid``, ``sparse_interpolate``), so each equals the
dense result at that world point bit for bit. ``World`` keeps a chunk column's column fields
for its other chunks (``fill_column_grid``). Cave noise is sampled only where it can change
the value (``lazy_lattice_density``, ``capped_layer3``), at every level.

All arithmetic is float64 (no fastmath, fixed order); the fine grid is stored as float32.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numba
import numpy as np
import numpy.typing as npt

from worldgen.noise import perlin
from worldgen.noise.fractal import fbm2_kernel, fbm3_kernel, ridged2_kernel
from worldgen.noise.opensimplex2s import noise2_kernel, noise3_improve_xz_kernel
from worldgen.terrain import params, rivers

Floats = npt.NDArray[np.float64]
"""The kernels' float64 arrays (the packed parameters of ``params``, lattices, columns)."""
Ints = npt.NDArray[np.int64]
"""The kernels' int64 arrays (layer seeds, spline point counts, cell indices)."""
Tables = npt.NDArray[np.int64]
"""(LAYER_COUNT, MAX_OCTAVES, 512) int64: the Perlin layers' per-octave permutation tables."""
Fractal2 = Callable[..., float]
"""A 2D octave sum of :mod:`worldgen.noise.fractal` (``fbm2_kernel``, ``ridged2_kernel``)."""


@numba.njit(cache=True, nogil=True)
def spline_value(splines: Floats, counts: Ints, index: int, x: float) -> float:
    """Piecewise-linear spline ``index`` at ``x``, constant beyond its end points."""
    xs = splines[index, 0]
    ys = splines[index, 1]
    n = counts[index]
    if x <= xs[0]:
        return float(ys[0])
    for i in range(1, n):
        if x < xs[i]:
            t = (x - xs[i - 1]) / (xs[i] - xs[i - 1])
            return float(ys[i - 1] + t * (ys[i] - ys[i - 1]))
    return float(ys[n - 1])


# Inlined, so ``fractal`` and the noise kernel are direct calls (see worldgen.noise.fractal).
@numba.njit(cache=True, nogil=True, inline="always")
def _fractal2(
    fractal: Fractal2,
    layers: Floats,
    seeds: Ints,
    tables: Tables,
    index: int,
    x: float,
    z: float,
) -> float:
    """``fractal`` (a 2D octave sum of :mod:`worldgen.noise.fractal`) of layer ``index`` at
    column (x, z) over its family's ``noise2``; 0 for a layer that is off."""
    octaves = int(layers[index, params.OCTAVES])
    if octaves == 0:
        return 0.0
    frequency = layers[index, params.FREQUENCY]
    lacunarity = layers[index, params.LACUNARITY]
    gain = layers[index, params.GAIN]
    fx = x * frequency
    fz = z * frequency
    if layers[index, params.FAMILY] == params.PERLIN:
        return fractal(perlin.noise2_kernel, tables[index], fx, fz, octaves, lacunarity, gain)
    return fractal(noise2_kernel, seeds[index], fx, fz, octaves, lacunarity, gain)


@numba.njit(cache=True, nogil=True)
def layer2(layers: Floats, seeds: Ints, tables: Tables, index: int, x: float, z: float) -> float:
    """fBm of layer ``index`` at column (x, z), in [-1, 1]; 0 for a layer that is off."""
    return _fractal2(fbm2_kernel, layers, seeds, tables, index, x, z)


@numba.njit(cache=True, nogil=True)
def ridged_layer2(
    layers: Floats, seeds: Ints, tables: Tables, index: int, x: float, z: float
) -> float:
    """Ridged noise of layer ``index`` at column (x, z), in [0, 1]; 0 for a layer that is off."""
    return _fractal2(ridged2_kernel, layers, seeds, tables, index, x, z)


@numba.njit(cache=True, nogil=True)
def layer3(
    layers: Floats, seeds: Ints, tables: Tables, index: int, x: float, y: float, z: float
) -> float:
    """fBm of layer ``index`` at (x, y, z) (Y up), in [-1, 1]; 0 for a layer that is off.

    OpenSimplex2S layers use ``noise3_improve_xz`` (isotropic in XZ, Y up); Perlin layers
    ``perlin.noise3``, whose lattice has no preferred plane."""
    return _fbm3(layer3_parameters(layers, index), seeds, tables, x, y, z)


@numba.njit(cache=True, nogil=True)
def river_channel(
    layers: Floats,
    seeds: Ints,
    tables: Tables,
    splines: Floats,
    counts: Ints,
    scalars: Floats,
    x: float,
    z: float,
    continentalness: float,
) -> tuple[float, float]:
    """(distance outside the river channel, valley in [0, 1]) of column (x, z).

    See :mod:`worldgen.terrain.rivers`; ``continentalness`` is the column's C.
    """
    river = layer2(layers, seeds, tables, params.RIVER, x, z)
    width = spline_value(splines, counts, params.RIVER_WIDTH, continentalness)
    return rivers.channel(river, width, scalars[params.RIVER_BANK])


@numba.njit(cache=True, nogil=True)
def column_fields(
    layers: Floats,
    seeds: Ints,
    tables: Tables,
    splines: Floats,
    counts: Ints,
    scalars: Floats,
    x: float,
    z: float,
) -> tuple[float, float, float]:
    """Surface height, overhang amplitude and cave ceiling (all in blocks) of column (x, z)."""
    continentalness = layer2(layers, seeds, tables, params.CONTINENTALNESS, x, z)
    erosion = layer2(layers, seeds, tables, params.EROSION, x, z)
    ridges = ridged_layer2(layers, seeds, tables, params.RIDGES, x, z)
    hills = layer2(layers, seeds, tables, params.HILLS_NOISE, x, z)
    sea_level = scalars[params.SEA_LEVEL]
    height = (
        sea_level
        + spline_value(splines, counts, params.CONTINENT, continentalness)
        + spline_value(splines, counts, params.INLAND, continentalness)
        * spline_value(splines, counts, params.MOUNTAINS, erosion)
        * spline_value(splines, counts, params.RIDGE_SHAPE, ridges)
        + spline_value(splines, counts, params.HILLS, erosion) * hills
    )
    amplitude = spline_value(splines, counts, params.OVERHANG_AMPLITUDE, erosion)
    if scalars[params.RIVERS_ENABLED] != 0.0:
        # The river valley lowers the surface and fades the overhangs (worldgen.terrain.rivers).
        distance, valley = river_channel(
            layers, seeds, tables, splines, counts, scalars, x, z, continentalness
        )
        bed = sea_level + spline_value(splines, counts, params.RIVER_BED, continentalness)
        height = rivers.carve(
            height,
            bed,
            distance,
            scalars[params.RIVER_BANK],
            scalars[params.RIVER_BANK_SLOPE],
        )
        amplitude = amplitude * (1.0 - valley)
    # Sea-floor rule: the cave margin blends from sea_margin (surface under water) to
    # land_margin (surface above) over coast_blend blocks of surface height.
    land = min(max((height - sea_level) / scalars[params.COAST_BLEND], 0.0), 1.0)
    margin = scalars[params.SEA_MARGIN] + land * (
        scalars[params.LAND_MARGIN] - scalars[params.SEA_MARGIN]
    )
    return height, amplitude, height - margin


@numba.njit(cache=True, nogil=True)
def _clamp(value: float, limit: float) -> float:
    return min(max(value, -limit), limit)


@numba.njit(cache=True, nogil=True)
def lattice_density(
    layers: Floats,
    seeds: Ints,
    tables: Tables,
    scalars: Floats,
    x: float,
    y: float,
    z: float,
    height: float,
    amplitude: float,
    ceiling: float,
) -> tuple[float, float]:
    """(terrain, final) density at lattice point (x, y, z), each clamped to [-L, L]."""
    limit = scalars[params.DENSITY_LIMIT]
    base = height - y
    terrain = base
    if amplitude > 0.0 and abs(base) < amplitude + limit:
        stretch = scalars[params.OVERHANG_STRETCH]
        terrain = base + amplitude * layer3(
            layers, seeds, tables, params.OVERHANG, x, y * stretch, z
        )
    terrain = _clamp(terrain, limit)
    final = terrain
    if (
        scalars[params.CAVES_ENABLED] != 0.0
        and terrain > -limit
        and y >= scalars[params.CAVE_MIN_Y]
    ):
        # Above the ceiling caves are lifted shut at `fade` blocks of density per block.
        lift = max(y - ceiling, 0.0) * scalars[params.CAVE_FADE]
        threshold = scalars[params.CHEESE_THRESHOLD]
        cheese_sharpness = scalars[params.CHEESE_SHARPNESS]
        radius = scalars[params.SPAGHETTI_RADIUS]
        spaghetti_sharpness = scalars[params.SPAGHETTI_SHARPNESS]
        # The least any cave term can be (noise in [-1, 1]); at or above `terrain` it
        # cannot win the min, so the cave noise need not be sampled.
        lowest = min((threshold - 1.0) * cheese_sharpness, -radius * spaghetti_sharpness) + lift
        if lowest < terrain:
            cheese_y = y * scalars[params.CHEESE_STRETCH]
            cheese = (
                threshold - layer3(layers, seeds, tables, params.CHEESE, x, cheese_y, z)
            ) * cheese_sharpness
            a = layer3(layers, seeds, tables, params.SPAGHETTI_A, x, y, z)
            b = layer3(layers, seeds, tables, params.SPAGHETTI_B, x, y, z)
            spaghetti = (math.sqrt(a * a + b * b) - radius) * spaghetti_sharpness
            final = _clamp(min(terrain, min(cheese, spaghetti) + lift), limit)
    return terrain, final


CAP_MARGIN = 1e-9
"""Slack in :func:`capped_layer3`'s proof against rounding (its sums err by ~1e-15)."""

Layer3 = tuple[bool, int, int, float, float, float]
"""One 3D layer's parameters, read once (:func:`layer3_parameters`): Perlin family or not,
index (of its seed and Perlin tables), octaves, frequency, lacunarity, gain."""


@numba.njit(cache=True, nogil=True, inline="always")
def layer3_parameters(layers: Floats, index: int) -> Layer3:
    """Layer ``index``'s parameters as :func:`layer3` reads them."""
    return (
        layers[index, params.FAMILY] == params.PERLIN,
        index,
        int(layers[index, params.OCTAVES]),
        layers[index, params.FREQUENCY],
        layers[index, params.LACUNARITY],
        layers[index, params.GAIN],
    )


@numba.njit(cache=True, nogil=True, inline="always")
def _fbm3(layer: Layer3, seeds: Ints, tables: Tables, x: float, y: float, z: float) -> float:
    """:func:`layer3` of a layer whose parameters are ``layer``: the same operations."""
    perlin_family, index, octaves, frequency, lacunarity, gain = layer
    if octaves == 0:
        return 0.0
    fx = x * frequency
    fy = y * frequency
    fz = z * frequency
    if perlin_family:
        return float(
            fbm3_kernel(perlin.noise3_kernel, tables[index], fx, fy, fz, octaves, lacunarity, gain)
        )
    return float(
        fbm3_kernel(noise3_improve_xz_kernel, seeds[index], fx, fy, fz, octaves, lacunarity, gain)
    )


@numba.njit(cache=True, nogil=True, inline="always")
def _octave_bounds(layer: Layer3) -> tuple[float, float]:
    """(norm, reach) of a layer's fBm: the sum of its octaves' amplitudes, and of their
    absolute values (what all octaves can add), summed in octave order."""
    gain = layer[5]
    norm = 0.0
    reach = 0.0
    amplitude = 1.0
    for _ in range(layer[2]):
        norm += amplitude
        reach += abs(amplitude)
        amplitude *= gain
    return norm, reach


@numba.njit(cache=True, nogil=True, inline="always")
def _capped_fbm3(
    layer: Layer3,
    bounds: tuple[float, float],
    seeds: Ints,
    tables: Tables,
    x: float,
    y: float,
    z: float,
    cap: float,
) -> tuple[float, bool]:
    """:func:`capped_layer3` of a layer whose parameters are ``layer`` and whose
    :func:`_octave_bounds` are ``bounds``."""
    perlin_family, index, octaves, frequency, lacunarity, gain = layer
    if octaves == 0:
        return 0.0, True
    norm, reach = bounds
    fx = x * frequency
    fy = y * frequency
    fz = z * frequency
    total = 0.0
    octave_frequency = 1.0
    amplitude = 1.0
    for octave in range(octaves):
        if perlin_family:
            value = perlin.noise3_kernel(
                tables[index][octave],
                fx * octave_frequency,
                fy * octave_frequency,
                fz * octave_frequency,
            )
        else:
            value = noise3_improve_xz_kernel(
                seeds[index] + octave,  # int64 + int64, wrapping as the fBm's seeds do
                fx * octave_frequency,
                fy * octave_frequency,
                fz * octave_frequency,
            )
        total += amplitude * float(value)  # float32 to float64 exactly, as the fBm promotes
        reach -= abs(amplitude)
        octave_frequency *= lacunarity
        amplitude *= gain
        if octave + 1 < octaves and norm > 0.0 and (total + reach) / norm <= cap - CAP_MARGIN:
            return total, False
    return float(total / norm), True


@numba.njit(cache=True, nogil=True)
def capped_layer3(
    layers: Floats,
    seeds: Ints,
    tables: Tables,
    index: int,
    x: float,
    y: float,
    z: float,
    cap: float,
) -> tuple[float, bool]:
    """(:func:`layer3` bit for bit, True), or (partial sum, False) once it is proved <= cap.

    The octaves are summed as :func:`layer3`'s fBm does (same operations, same order); after
    each octave but the last, if the sum so far plus the most the remaining octaves can add
    (each noise in [-1, 1], the premise :func:`lattice_density` already bounds caves with),
    normalised, is at most ``cap - CAP_MARGIN``, the final value is at most ``cap`` and the
    rest is not sampled.
    """
    layer = layer3_parameters(layers, index)
    return _capped_fbm3(layer, _octave_bounds(layer), seeds, tables, x, y, z, cap)


LazyTerms = tuple[
    tuple[float, float, float, float, float, float, float, float, float, float, float],
    tuple[Layer3, Layer3, Layer3, Layer3],
    tuple[float, float],
]
"""What :func:`lazy_point` reads, read once per grid (:func:`lazy_terms`): the scalars (density
limit, the lowest y caves carve at (+inf without caves), fade, cheese threshold and sharpness,
spaghetti radius and sharpness, the least cheese and spaghetti terms, overhang and cheese
stretch), the overhang, cheese, spaghetti A and B layers, and the cheese's octave bounds."""


@numba.njit(cache=True, nogil=True)
def lazy_terms(layers: Floats, scalars: Floats) -> LazyTerms:
    """The :data:`LazyTerms` of a world's packed parameters."""
    threshold = scalars[params.CHEESE_THRESHOLD]
    cheese_sharpness = scalars[params.CHEESE_SHARPNESS]
    radius = scalars[params.SPAGHETTI_RADIUS]
    spaghetti_sharpness = scalars[params.SPAGHETTI_SHARPNESS]
    caves_enabled = scalars[params.CAVES_ENABLED] != 0.0
    cheese = layer3_parameters(layers, params.CHEESE)
    return (
        (
            scalars[params.DENSITY_LIMIT],
            scalars[params.CAVE_MIN_Y] if caves_enabled else np.inf,
            scalars[params.CAVE_FADE],
            threshold,
            cheese_sharpness,
            radius,
            spaghetti_sharpness,
            (threshold - 1.0) * cheese_sharpness,
            -radius * spaghetti_sharpness,
            scalars[params.OVERHANG_STRETCH],
            scalars[params.CHEESE_STRETCH],
        ),
        (
            layer3_parameters(layers, params.OVERHANG),
            cheese,
            layer3_parameters(layers, params.SPAGHETTI_A),
            layer3_parameters(layers, params.SPAGHETTI_B),
        ),
        _octave_bounds(cheese),
    )


@numba.njit(cache=True, nogil=True, inline="always")
def lazy_point(
    terms: LazyTerms,
    seeds: Ints,
    tables: Tables,
    x: float,
    y: float,
    z: float,
    height: float,
    amplitude: float,
    ceiling: float,
) -> tuple[float, float]:
    """:func:`lazy_lattice_density` with the world's :func:`lazy_terms` read once (the grid
    kernels call it per point, inlined; the same operations, so the same bits)."""
    scalar, layer, cheese_bounds = terms
    limit, caves_below, fade = scalar[0], scalar[1], scalar[2]
    threshold, cheese_sharpness, radius, spaghetti_sharpness = scalar[3:7]
    lowest_cheese, lowest_spaghetti = scalar[7], scalar[8]
    base = height - y
    terrain = base
    if amplitude > 0.0 and abs(base) < amplitude + limit:
        terrain = base + amplitude * _fbm3(layer[0], seeds, tables, x, y * scalar[9], z)
    terrain = _clamp(terrain, limit)
    if not (terrain > -limit and y >= caves_below):
        return terrain, terrain
    # Above the ceiling caves are lifted shut at `fade` blocks of density per block.
    lift = max(y - ceiling, 0.0) * fade
    if min(lowest_cheese, lowest_spaghetti) + lift >= terrain:
        return terrain, terrain  # lattice_density's own skip
    least = terrain  # the running minimum
    if lowest_cheese + lift < least:
        # cheese + lift >= least (cannot matter) once the noise is at most this:
        cap = threshold - (least - lift) / cheese_sharpness if cheese_sharpness > 0 else -np.inf
        noise, exact = _capped_fbm3(
            layer[1], cheese_bounds, seeds, tables, x, y * scalar[10], z, cap
        )
        if exact:
            cheese = (threshold - noise) * cheese_sharpness
            least = min(least, cheese + lift)
    if least > -limit and lowest_spaghetti + lift < least:
        a = _fbm3(layer[2], seeds, tables, x, y, z)
        if (math.sqrt(a * a) - radius) * spaghetti_sharpness + lift < least:
            b = _fbm3(layer[3], seeds, tables, x, y, z)
            spaghetti = (math.sqrt(a * a + b * b) - radius) * spaghetti_sharpness
            least = min(least, spaghetti + lift)
    return terrain, _clamp(least, limit)


@numba.njit(cache=True, nogil=True)
def lazy_lattice_density(
    layers: Floats,
    seeds: Ints,
    tables: Tables,
    scalars: Floats,
    x: float,
    y: float,
    z: float,
    height: float,
    amplitude: float,
    ceiling: float,
) -> tuple[float, float]:
    """:func:`lattice_density`, bit for bit, sampling a cave noise only if it can matter.

    The terrain term is computed as there. The final density there is
    ``clamp(min(terrain, min(cheese, spaghetti) + lift))``; rounding is monotone, so
    ``min(cheese, spaghetti) + lift`` equals ``min(cheese + lift, spaghetti + lift)`` exactly
    (neither is ever -0.0: ``lift >= +0``), and the terms are taken one at a time: cheese
    first (its octaves only until they prove it cannot matter, :func:`capped_layer3`), then
    spaghetti noise ``a``; noise ``b`` only if the least spaghetti can be given
    ``a`` (``b = 0``: ``sqrt(a*a + b*b)`` rounds to at least ``sqrt(a*a)``) is below the
    running minimum, and the spaghetti only if the least it can be at all is (the cheese
    already at ``-L`` decides the clamp). A term at or above the running minimum cannot
    change it, so the result is the same value; the noise lies in [-1, 1] as
    :func:`lattice_density` assumes for its own bound. (:func:`lazy_point` does the work.)
    """
    terms = lazy_terms(layers, scalars)
    return lazy_point(terms, seeds, tables, x, y, z, height, amplitude, ceiling)


@numba.njit(cache=True, nogil=True)
def column_grid(
    layers: Floats,
    seeds: Ints,
    tables: Tables,
    splines: Floats,
    counts: Ints,
    scalars: Floats,
    x0: int,
    z0: int,
    nx: int,
    nz: int,
    cell: int,
) -> tuple[Floats, Floats, Floats]:
    """Column fields on the coarse lattice columns X = x0 + i*cell, Z = z0 + k*cell.

    Returns three (nz, nx) float64 arrays: height, overhang amplitude, cave ceiling.
    """
    height = np.empty((nz, nx), dtype=np.float64)  # every element written below
    amplitude = np.empty((nz, nx), dtype=np.float64)
    ceiling = np.empty((nz, nx), dtype=np.float64)
    for k in range(nz):
        for i in range(nx):
            h, a, c = column_fields(
                layers,
                seeds,
                tables,
                splines,
                counts,
                scalars,
                float(x0 + i * cell),
                float(z0 + k * cell),
            )
            height[k, i] = h
            amplitude[k, i] = a
            ceiling[k, i] = c
    return height, amplitude, ceiling


@numba.njit(cache=True, nogil=True)
def lattice_grid(
    layers: Floats,
    seeds: Ints,
    tables: Tables,
    scalars: Floats,
    x0: int,
    y0: int,
    z0: int,
    ny: int,
    cell: int,
    cell_y: int,
    height: Floats,
    amplitude: Floats,
    ceiling: Floats,
) -> tuple[Floats, Floats]:
    """Terrain and final density on the coarse 3D lattice.

    Lattice point (j, k, i) is world (x0 + i*cell, y0 + j*cell_y, z0 + k*cell); the column
    arrays are (nz, nx) from :func:`column_grid`. Returns two (ny, nz, nx) float64 arrays.
    """
    nz, nx = height.shape
    xs = x0 + cell * np.arange(nx, dtype=np.int64)
    ys = y0 + cell_y * np.arange(ny, dtype=np.int64)
    zs = z0 + cell * np.arange(nz, dtype=np.int64)
    return sparse_lattice_grid(
        layers, seeds, tables, scalars, xs, ys, zs, height, amplitude, ceiling
    )


@numba.njit(cache=True, nogil=True)
def _axis_cells(start: int, count: int, lattice_start: int, cell: int) -> tuple[Ints, Floats]:
    """Lattice cell index (relative to ``lattice_start``) and fraction of points start + i."""
    cells = np.empty(count, dtype=np.int64)  # every element written below
    fractions = np.empty(count, dtype=np.float64)
    for i in range(count):
        p = start + i
        c = p // cell  # floor division: the cell is floor(p / cell) for negative p too
        cells[i] = c - lattice_start // cell
        fractions[i] = (p - c * cell) / cell
    return cells, fractions


@numba.njit(cache=True, nogil=True)
def interpolate(
    lattice: Floats,
    lattice_origin: tuple[int, int, int],
    cell: int,
    cell_y: int,
    origin: tuple[int, int, int],
    shape: tuple[int, int, int],
) -> npt.NDArray[np.float32]:
    """Trilinear interpolation of a coarse lattice onto integer points, as float32.

    lattice : (LY, LZ, LX) float64, point (j, k, i) at world
        (lattice_origin[0] + i*cell, lattice_origin[1] + j*cell_y, lattice_origin[2] + k*cell)
    origin : world (x, y, z) of fine point [0, 0, 0]; shape : (ny, nz, nx)
    Returns (ny, nz, nx) float32, indexed [y, z, x].

    Done in three separable passes (x, then z, then y), each ``a + f * (b - a)``: the same
    operations in the same order as the textbook 8-corner formula, so the same bits, but each
    pass runs over contiguous rows.
    """
    ny, nz, nx = shape
    lattice_y, lattice_z = lattice.shape[0], lattice.shape[1]
    cx, fxs = _axis_cells(origin[0], nx, lattice_origin[0], cell)
    cy, fys = _axis_cells(origin[1], ny, lattice_origin[1], cell_y)
    cz, fzs = _axis_cells(origin[2], nz, lattice_origin[2], cell)
    along_x = np.empty((lattice_y, lattice_z, nx), dtype=np.float64)  # all written below
    for j in range(lattice_y):
        for k in range(lattice_z):
            for i in range(nx):
                a = lattice[j, k, cx[i]]
                along_x[j, k, i] = a + fxs[i] * (lattice[j, k, cx[i] + 1] - a)
    along_z = np.empty((lattice_y, nz, nx), dtype=np.float64)  # all written below
    for j in range(lattice_y):
        for k in range(nz):
            fz = fzs[k]
            row0 = along_x[j, cz[k]]
            row1 = along_x[j, cz[k] + 1]
            for i in range(nx):
                along_z[j, k, i] = row0[i] + fz * (row1[i] - row0[i])
    out = np.empty((ny, nz, nx), dtype=np.float32)  # every element written below
    for j in range(ny):
        fy = fys[j]
        plane0 = along_z[cy[j]]
        plane1 = along_z[cy[j] + 1]
        for k in range(nz):
            for i in range(nx):
                out[j, k, i] = plane0[k, i] + fy * (plane1[k, i] - plane0[k, i])
    return out


# --- sparse sampling (level-of-detail chunks) ------------------------------------------------
#
# A LOD-k chunk samples every 2^k blocks. Its points are a tensor product of three axis lists,
# so only the lattice coordinates those points' cells use are evaluated: per axis a sorted
# list of lattice coordinates, and per sample its cell's lower and upper slot in that list.
#
# A sample whose fraction is 0 (lattice-aligned) needs no upper point: `a + 0 * (b - a)` is
# `a` bit for bit unless `a` is -0.0 (then the sign of `b - a` decides), and no lattice value
# is ever -0.0: `height` is `sea_level + ...` (a sum is -0.0 only if every term is, and
# float(int) never is), `height - y` is -0.0 only if `height` is, so `base` and thus `terrain`
# never are; `lift >= +0` so `min(cheese, spaghetti) + lift` never is; and clamping to
# +-L (L > 0) yields a value or a bound. An interpolation `a + f * (b - a)` of values that are
# never -0.0 is never -0.0 either, so the rule holds in every pass.


@numba.njit(cache=True, nogil=True)
def axis_cells(points: Ints, cell: int) -> tuple[Ints, Ints, Ints, Floats]:
    """The lattice coordinates sample points ``points`` need along one axis, and how.

    points : (n,) int64 world coordinates, ascending.
    Returns ``(lattice, lower, upper, fractions)``: ``lattice`` the needed lattice
    coordinates (world blocks, ascending, multiples of ``cell``); for sample i, ``lower[i]``
    and ``upper[i]`` the slots in ``lattice`` of its cell's ends (``upper[i] == -1`` when the
    fraction is 0 and the upper end is not needed) and ``fractions[i] = (p - c*cell) / cell``
    with ``c = floor(p / cell)``, exactly as the dense interpolation computes it.
    """
    n = points.size
    needed = np.empty(2 * n, dtype=np.int64)  # the first `count` elements are written below
    count = 0
    for i in range(n):
        c = points[i] // cell
        ends = 1 if points[i] == c * cell else 2
        for end in range(ends):
            coordinate = (c + end) * cell
            # Points ascend, so cells do: a coordinate not above the last listed one is
            # already listed.
            if count == 0 or needed[count - 1] < coordinate:
                needed[count] = coordinate
                count += 1
    lattice = needed[:count].copy()
    lower = np.empty(n, dtype=np.int64)  # every element written below
    upper = np.empty(n, dtype=np.int64)
    fractions = np.empty(n, dtype=np.float64)
    slot = 0
    for i in range(n):
        p = points[i]
        c = p // cell
        while lattice[slot] < c * cell:
            slot += 1
        lower[i] = slot
        upper[i] = -1 if p == c * cell else slot + 1
        fractions[i] = (p - c * cell) / cell
    return lattice, lower, upper, fractions


@numba.njit(cache=True, nogil=True)
def sparse_column_grid(
    layers: Floats,
    seeds: Ints,
    tables: Tables,
    splines: Floats,
    counts: Ints,
    scalars: Floats,
    xs: Ints,
    zs: Ints,
) -> tuple[Floats, Floats, Floats]:
    """Column fields at the columns (xs[i], zs[k]): :func:`column_grid` on arbitrary lists.

    Returns three (len(zs), len(xs)) float64 arrays: height, overhang amplitude, cave ceiling.
    """
    nz, nx = zs.size, xs.size
    height = np.empty((nz, nx), dtype=np.float64)  # every element written below
    amplitude = np.empty((nz, nx), dtype=np.float64)
    ceiling = np.empty((nz, nx), dtype=np.float64)
    for k in range(nz):
        for i in range(nx):
            h, a, c = column_fields(
                layers, seeds, tables, splines, counts, scalars, float(xs[i]), float(zs[k])
            )
            height[k, i] = h
            amplitude[k, i] = a
            ceiling[k, i] = c
    return height, amplitude, ceiling


@numba.njit(cache=True, nogil=True)
def fill_column_grid(
    layers: Floats,
    seeds: Ints,
    tables: Tables,
    splines: Floats,
    counts: Ints,
    scalars: Floats,
    xs: Ints,
    zs: Ints,
    rows: Ints,
    columns: Ints,
    fields: Floats,
    done: npt.NDArray[np.bool_],
) -> None:
    """Fill the column fields of grid entries [rows[k], columns[i]] not yet ``done``.

    xs, zs : the grid's (nx,) and (nz,) int64 world coordinates; fields : (3, nz, nx)
    float64, height, overhang amplitude and cave ceiling of column (xs[i], zs[k]) (the
    values of :func:`column_fields`), written where ``done`` (nz, nx) is False, which is then
    set. Entries already done are left as they are, so a grid filled in parts holds what one
    :func:`sparse_column_grid` call over all of it would.
    """
    for k in rows:
        for i in columns:
            if done[k, i]:
                continue
            h, a, c = column_fields(
                layers, seeds, tables, splines, counts, scalars, float(xs[i]), float(zs[k])
            )
            fields[0, k, i] = h
            fields[1, k, i] = a
            fields[2, k, i] = c
            done[k, i] = True


@numba.njit(cache=True, nogil=True)
def sparse_lattice_grid(
    layers: Floats,
    seeds: Ints,
    tables: Tables,
    scalars: Floats,
    xs: Ints,
    ys: Ints,
    zs: Ints,
    height: Floats,
    amplitude: Floats,
    ceiling: Floats,
) -> tuple[Floats, Floats]:
    """Terrain and final density at the lattice points (xs[i], ys[j], zs[k]).

    The column arrays are (len(zs), len(xs)) from :func:`sparse_column_grid`. Returns two
    (len(ys), len(zs), len(xs)) float64 arrays, the values :func:`lattice_grid` gives there.
    """
    nz, nx = height.shape
    ny = ys.size
    terrain = np.empty((ny, nz, nx), dtype=np.float64)  # every element written below
    final = np.empty((ny, nz, nx), dtype=np.float64)
    terms = lazy_terms(layers, scalars)  # read once, not per point
    limit, caves_below = terms[0][0], terms[0][1]
    for j in range(ny):
        y = float(ys[j])
        for k in range(nz):
            z = float(zs[k])
            for i in range(nx):
                # Open sky, or rock where no cave reaches, decided here without lazy_point
                # (most points of a chunk are one or the other): there the overhang noise is
                # skipped (|base| >= A + L or A <= 0) and the clamp gives -L (sky: the caves
                # are skipped too) or +L (below caves.min_y), as lazy_point would.
                base = height[k, i] - y
                a = amplitude[k, i]
                if a <= 0.0 or not abs(base) < a + limit:
                    if base <= -limit:
                        terrain[j, k, i] = -limit
                        final[j, k, i] = -limit
                        continue
                    if base >= limit and y < caves_below:
                        terrain[j, k, i] = limit
                        final[j, k, i] = limit
                        continue
                t, d = lazy_point(
                    terms,
                    seeds,
                    tables,
                    float(xs[i]),
                    y,
                    z,
                    height[k, i],
                    amplitude[k, i],
                    ceiling[k, i],
                )
                terrain[j, k, i] = t
                final[j, k, i] = d
    return terrain, final


@numba.njit(cache=True, nogil=True)
def lerp_slot(lower: float, upper_slot: int, upper: float, fraction: float) -> float:
    """``lower + fraction * (upper - lower)``, or ``lower`` where there is no upper corner
    (``upper_slot < 0``: the fraction is 0; see the note above on skipping it)."""
    if upper_slot < 0:
        return lower
    return lower + fraction * (upper - lower)


@numba.njit(cache=True, nogil=True)
def sparse_interpolate(
    lattice: Floats,
    x_cells: tuple[Ints, Ints, Floats],
    y_cells: tuple[Ints, Ints, Floats],
    z_cells: tuple[Ints, Ints, Floats],
) -> npt.NDArray[np.float32]:
    """Trilinear interpolation of a sparse lattice onto sample points, as float32.

    lattice : (LY, LZ, LX) float64 at the lattice coordinates of :func:`axis_cells`.
    *_cells : ``(lower, upper, fractions)`` of :func:`axis_cells` for each axis.
    Returns (ny, nz, nx) float32 [y, z, x]: bit for bit what :func:`interpolate` gives at
    those points (same passes x, z, y; same ``a + f * (b - a)``).
    """
    x_lower, x_upper, fxs = x_cells
    y_lower, y_upper, fys = y_cells
    z_lower, z_upper, fzs = z_cells
    nx, ny, nz = fxs.size, fys.size, fzs.size
    out = np.empty((ny, nz, nx), dtype=np.float32)  # every element written below
    if x_upper.max() < 0 and y_upper.max() < 0 and z_upper.max() < 0:
        # Every sample is a lattice point (coarse levels): each pass would return its lower
        # value unchanged (see the note above), so the samples are the lattice values.
        for j in range(ny):
            for k in range(nz):
                row = lattice[y_lower[j], z_lower[k]]
                for i in range(nx):
                    out[j, k, i] = row[x_lower[i]]
        return out
    lattice_y, lattice_z = lattice.shape[0], lattice.shape[1]
    along_x = np.empty((lattice_y, lattice_z, nx), dtype=np.float64)  # all written below
    for j in range(lattice_y):
        for k in range(lattice_z):
            row = lattice[j, k]
            for i in range(nx):
                up = x_upper[i]
                along_x[j, k, i] = lerp_slot(row[x_lower[i]], up, row[max(up, 0)], fxs[i])
    along_z = np.empty((lattice_y, nz, nx), dtype=np.float64)  # all written below
    for j in range(lattice_y):
        for k in range(nz):
            fz = fzs[k]
            up = z_upper[k]
            row0 = along_x[j, z_lower[k]]
            row1 = along_x[j, max(up, 0)]
            for i in range(nx):
                along_z[j, k, i] = lerp_slot(row0[i], up, row1[i], fz)
    for j in range(ny):
        fy = fys[j]
        up = y_upper[j]
        plane0 = along_z[y_lower[j]]
        plane1 = along_z[max(up, 0)]
        for k in range(nz):
            for i in range(nx):
                out[j, k, i] = lerp_slot(plane0[k, i], up, plane1[k, i], fy)
    return out
