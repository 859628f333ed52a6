"""Ores and deep stone: stone voxels turned into coal, iron, copper, gold or deepslate.

Two 3D fields A and B (``OreConfig.noise``, seeds of ``params.ORE_A`` and ``params.ORE_B``)
are evaluated on their own coarse lattice, every ``ORE_CELL`` blocks in x and z and
``ORE_CELL_Y`` in y (aligned to world multiples), and interpolated trilinearly to each voxel,
along z, then y (at the cell's two x corners, once per run of voxels in a cell), then x,
each step ``a + f * (b - a)`` with the upper corner skipped where the fraction is 0 (the
rule of ``density.axis_cells``). A lattice value is a pure function of its world point and a
voxel's value of its cell's corners, so any subset of voxels (a chunk at any level of detail,
the top voxel of a map column) gets the same bits: the field is seamless, and cheap (a noise
evaluation per lattice point, ~1/128 of the voxels, and only for the cells of stone voxels).

A stone voxel at height y becomes, first match wins (``OreConfig``):

- coal where ``A >= coal.threshold`` and y in the coal band,
- iron where ``A <= -iron.threshold`` and y in the iron band,
- copper where ``B >= copper.threshold`` and y in the copper band,
- gold where ``B <= -gold.threshold`` and y in the gold band,
- else deepslate where ``y + blend * u < deepslate_y`` (u in [0, 1) a hash of the voxel's
  world point: the boundary is dithered over ``deepslate_blend`` blocks), else stone.

The fields are fBm in [-1, 1] whose interpolation only smooths them, so high thresholds give
rare blobs near the fields' extremes, a few blocks across.
"""

from __future__ import annotations

import numba
import numpy as np
import numpy.typing as npt

from worldgen.terrain import materials, params
from worldgen.terrain.density import Floats, Ints, Tables, axis_cells, layer3, lerp_slot

ORE_CELL = 8
"""Blocks between ore lattice points in x and z: ore blobs are a few blocks across, so a
coarser lattice than the density's costs a quarter of the noise for the same look."""
ORE_CELL_Y = 4
"""Blocks between ore lattice levels: finer in y, so blobs are flatter, like seams."""
ORE_IDS = (materials.COAL_ORE, materials.IRON_ORE, materials.COPPER_ORE, materials.GOLD_ORE)
"""The material of each ore of ``config.ORE_NAMES``."""
_FIELD = np.array([0, 0, 1, 1], dtype=np.int64)
"""Field (A = 0, B = 1) each ore reads."""
_SIGN = np.array([1.0, -1.0, 1.0, -1.0])
"""Which end of its field each ore takes: +1 values >= threshold, -1 values <= -threshold."""
_SKIP_MARGIN = 1e-9
"""Slack in the per-cell test (corners bound the interpolation up to rounding)."""
_ORE_COUNT = len(ORE_IDS)
_ORE_MATERIALS = np.array(ORE_IDS, dtype=np.uint8)

# The hash: SplitMix64's finaliser over the seed and the point, int64 arithmetic wrapping
# modulo 2^64 as numba's int64 does; masks make the right shifts logical.
_HASH_X = -7046029254386353131  # 0x9E3779B97F4A7C15, the golden-ratio increment, as int64
_HASH_Y = 0x27D4EB2F165667C5  # xxHash64's PRIME64_3
_HASH_Z = -4417276706812531889  # 0xC2B2AE3D27D4EB4F, xxHash64's PRIME64_2, as int64
_MIX_1 = -4658895280553007687  # 0xBF58476D1CE4E5B9, SplitMix64
_MIX_2 = -7723592293110705685  # 0x94D049BB133111EB, SplitMix64
_UNIT_BITS = 24
"""Bits of a hash that make a uniform value in [0, 1)."""


@numba.njit(cache=True, nogil=True)
def block_hash(seed: int, x: int, y: int, z: int) -> int:
    """A well-mixed int64 of (seed, x, y, z): SplitMix64's finaliser of ``seed ^ x*A ^ ...``."""
    h = seed ^ (x * _HASH_X) ^ (y * _HASH_Y) ^ (z * _HASH_Z)
    h = (h ^ ((h >> 30) & 0x3FFFFFFFF)) * _MIX_1
    h = (h ^ ((h >> 27) & 0x1FFFFFFFFF)) * _MIX_2
    return h ^ ((h >> 31) & 0x1FFFFFFFF)


@numba.njit(cache=True, nogil=True)
def _fill_cell(
    layers: Floats,
    seeds: Ints,
    tables: Tables,
    lattice: tuple[Ints, Ints, Ints],
    j: int,
    k: int,
    i: int,
    values: Floats,
    known: npt.NDArray[np.bool_],
) -> None:
    """Fields A and B at the corners of the cell at lower slots (j, k, i) (clipped to the
    lattice) into ``values`` (LY, LZ, LX, 2), those not yet ``known``."""
    lattice_x, lattice_y, lattice_z = lattice
    for jj in range(j, min(j + 2, lattice_y.size)):
        y = float(lattice_y[jj])
        for kk in range(k, min(k + 2, lattice_z.size)):
            z = float(lattice_z[kk])
            for ii in range(i, min(i + 2, lattice_x.size)):
                if known[jj, kk, ii]:
                    continue
                x = float(lattice_x[ii])
                values[jj, kk, ii, 0] = layer3(layers, seeds, tables, params.ORE_A, x, y, z)
                values[jj, kk, ii, 1] = layer3(layers, seeds, tables, params.ORE_B, x, y, z)
                known[jj, kk, ii] = True


@numba.njit(cache=True, nogil=True)
def _run_holds(plane: npt.NDArray[np.uint8], k: int, start: int, stop: int, material: int) -> bool:
    """Whether row ``k`` of ``plane`` holds ``material`` in columns [start, stop)."""
    for i in range(start, stop):  # noqa: SIM110 (an explicit loop, as the kernels write them)
        if plane[k, i] == material:
            return True
    return False


@numba.njit(cache=True, nogil=True)
def _cell_ores(values: Floats, j: int, k: int, i: int, bands: Floats) -> int:
    """A bit per ore whose test a voxel of the cell at lower slots (j, k, i) can pass.

    The interpolation stays within its corners' range (up to rounding: ``_SKIP_MARGIN``);
    slots past the lattice's end are clipped (a voxel there uses its lower corner only).
    """
    low = np.full(2, np.inf)
    high = np.full(2, -np.inf)
    for dj in range(2):
        jj = min(j + dj, values.shape[0] - 1)
        for dk in range(2):
            kk = min(k + dk, values.shape[1] - 1)
            for di in range(2):
                ii = min(i + di, values.shape[2] - 1)
                for field in range(2):
                    v = values[jj, kk, ii, field]
                    low[field] = min(low[field], v)
                    high[field] = max(high[field], v)
    bits = 0
    for n in range(_ORE_COUNT):
        field = _FIELD[n]
        extreme = high[field] if _SIGN[n] > 0 else -low[field]
        if extreme + _SKIP_MARGIN >= bands[n, 2]:
            bits |= 1 << n
    return bits


@numba.njit(cache=True, nogil=True, inline="always")
def _column_value(
    values: Floats,
    i: int,
    kl: int,
    zu: int,
    fz: float,
    yl: int,
    yu: int,
    fy: float,
    field: int,
) -> float:
    """Field ``field`` at lattice x slot ``i``, interpolated along z, then y."""
    low = lerp_slot(values[yl, kl, i, field], zu, values[yl, max(zu, 0), i, field], fz)
    if yu < 0:
        return low
    high = lerp_slot(values[yu, kl, i, field], zu, values[yu, max(zu, 0), i, field], fz)
    return low + fy * (high - low)


@numba.njit(cache=True, nogil=True)
def _deep(seed: int, x: int, y: int, z: int, deepslate_y: float, blend: float) -> bool:
    """Whether stone at (x, y, z) is deepslate (the dithered boundary of the module doc)."""
    if y >= deepslate_y:
        return False
    if y < deepslate_y - blend:
        return True
    u = ((block_hash(seed, x, y, z) >> 8) & ((1 << _UNIT_BITS) - 1)) / (1 << _UNIT_BITS)
    return y + blend * u < deepslate_y


@numba.njit(cache=True, nogil=True)
def _holds(plane: npt.NDArray[np.uint8], material: int) -> bool:
    """Whether ``plane`` (2D) holds ``material``."""
    for k in range(plane.shape[0]):
        for i in range(plane.shape[1]):
            if plane[k, i] == material:
                return True
    return False


@numba.njit(cache=True, nogil=True)
def apply_ores(
    ids: npt.NDArray[np.uint8],
    xs: Ints,
    ys: Ints,
    zs: Ints,
    layers: Floats,
    seeds: Ints,
    tables: Tables,
    scalars: Floats,
) -> None:
    """Turn the stone of ``ids`` (ny, nz, nx) uint8 [y, z, x] into ores and deepslate in place.

    xs, ys, zs : ascending int64 world coordinates of the voxels along each axis.
    """
    bands = np.empty((_ORE_COUNT, 3), dtype=np.float64)
    for n in range(_ORE_COUNT):
        for c in range(3):
            bands[n, c] = scalars[params.ORE_BANDS + 3 * n + c]
    lattice_x, x_lower, x_upper, x_fractions = axis_cells(xs, ORE_CELL)
    lattice_y, y_lower, y_upper, y_fractions = axis_cells(ys, ORE_CELL_Y)
    lattice_z, z_lower, z_upper, z_fractions = axis_cells(zs, ORE_CELL)
    lattice = (lattice_x, lattice_y, lattice_z)
    ly, lz, lx = lattice_y.size, lattice_z.size, lattice_x.size
    values = np.zeros((ly, lz, lx, 2), dtype=np.float64)
    # Lattice points are evaluated only as the cells of stone voxels need them.
    known = np.zeros((ly, lz, lx), dtype=np.bool_)
    # Per cell (by its lower slots): a bit per ore whose test its corners can pass; -1 while
    # not yet known.
    possible = np.full((ly, lz, lx), -1, dtype=np.int8)
    ends = np.zeros((_ORE_COUNT, 2), dtype=np.float64)  # per ore: its field at a run's ends
    deepslate_y = scalars[params.DEEPSLATE_Y]
    blend = scalars[params.DEEPSLATE_BLEND]
    seed = seeds[params.ORE_A]
    # Voxel runs along x sharing a lattice cell: run r covers x_runs[r] to x_runs[r + 1].
    x_runs = np.empty(xs.size + 1, dtype=np.int64)  # the first `runs + 1` are written below
    runs = 0
    for i in range(xs.size):
        if i == 0 or x_lower[i] != x_lower[i - 1]:
            x_runs[runs] = i
            runs += 1
    x_runs[runs] = xs.size
    for j in range(ys.size):
        y = ys[j]
        in_band = 0  # a bit per ore whose band holds y
        for n in range(_ORE_COUNT):
            if bands[n, 0] <= y < bands[n, 1]:
                in_band |= 1 << n
        deep_row = y < deepslate_y
        if in_band == 0 and not deep_row:
            continue
        row = ids[j]
        if not _holds(row, materials.STONE):
            continue
        yl, yu, fy = y_lower[j], y_upper[j], y_fractions[j]
        for k in range(zs.size):
            kl, zu, fz = z_lower[k], z_upper[k], z_fractions[k]
            for r in range(runs):
                il = x_lower[x_runs[r]]
                if not _run_holds(row, k, x_runs[r], x_runs[r + 1], materials.STONE):
                    continue
                candidates_of_cell = 0
                if in_band != 0:
                    if possible[yl, kl, il] < 0:
                        _fill_cell(layers, seeds, tables, lattice, yl, kl, il, values, known)
                        possible[yl, kl, il] = _cell_ores(values, yl, kl, il, bands)
                    candidates_of_cell = possible[yl, kl, il] & in_band
                if candidates_of_cell == 0 and not deep_row:
                    continue  # no voxel of this run can change
                if candidates_of_cell != 0:
                    # Each candidate ore's field at the cell's two x corners, along z then y.
                    for n in range(_ORE_COUNT):
                        if candidates_of_cell & (1 << n):
                            field = _FIELD[n]
                            ends[n, 0] = _column_value(values, il, kl, zu, fz, yl, yu, fy, field)
                            top = min(il + 1, lx - 1)
                            ends[n, 1] = _column_value(values, top, kl, zu, fz, yl, yu, fy, field)
                            # Along x the field stays between its ends (up to rounding).
                            reach = max(_SIGN[n] * ends[n, 0], _SIGN[n] * ends[n, 1])
                            if reach + _SKIP_MARGIN < bands[n, 2]:
                                candidates_of_cell &= ~(1 << n)
                    if candidates_of_cell == 0 and not deep_row:
                        continue
                for i in range(x_runs[r], x_runs[r + 1]):
                    if row[k, i] != materials.STONE:
                        continue
                    material = materials.STONE
                    candidates = candidates_of_cell
                    n = 0
                    while candidates != 0:
                        if candidates & 1:
                            # Then along x.
                            value = lerp_slot(ends[n, 0], x_upper[i], ends[n, 1], x_fractions[i])
                            if _SIGN[n] * value >= bands[n, 2]:
                                material = _ORE_MATERIALS[n]
                                break
                        candidates >>= 1
                        n += 1
                    if material == materials.STONE and _deep(
                        seed, xs[i], y, zs[k], deepslate_y, blend
                    ):
                        material = materials.DEEPSLATE
                    row[k, i] = material
