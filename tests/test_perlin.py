"""Improved Perlin noise against Ken Perlin's reference, the PyPI ``noise`` package and calculus."""

from __future__ import annotations

import csv
import functools
import gzip
import importlib
import itertools
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from worldgen.errors import InvalidArgumentType, InvalidArgumentValue
from worldgen.noise import _lattice, fractal, perlin

# The PyPI package `noise` (imported by name: mypy takes bench/noise.py for module `noise`).
pypi_noise: Any = importlib.import_module("noise")
# The evaluators return a float or an array; these tests pass arrays.
noise2: Callable[..., Any] = perlin.noise2
noise3: Callable[..., Any] = perlin.noise3
noise4: Callable[..., Any] = perlin.noise4

# --- Ken Perlin's ImprovedNoise (2002), transcribed from the Java, kept here as the oracle ------
# The permutation as published with the reference (typed from it, not imported from the module).
PUBLISHED_PERMUTATION = [
    151, 160, 137, 91, 90, 15, 131, 13, 201, 95, 96, 53, 194, 233, 7, 225, 140, 36, 103, 30,
    69, 142, 8, 99, 37, 240, 21, 10, 23, 190, 6, 148, 247, 120, 234, 75, 0, 26, 197, 62, 94,
    252, 219, 203, 117, 35, 11, 32, 57, 177, 33, 88, 237, 149, 56, 87, 174, 20, 125, 136, 171,
    168, 68, 175, 74, 165, 71, 134, 139, 48, 27, 166, 77, 146, 158, 231, 83, 111, 229, 122, 60,
    211, 133, 230, 220, 105, 92, 41, 55, 46, 245, 40, 244, 102, 143, 54, 65, 25, 63, 161, 1,
    216, 80, 73, 209, 76, 132, 187, 208, 89, 18, 169, 200, 196, 135, 130, 116, 188, 159, 86,
    164, 100, 109, 198, 173, 186, 3, 64, 52, 217, 226, 250, 124, 123, 5, 202, 38, 147, 118, 126,
    255, 82, 85, 212, 207, 206, 59, 227, 47, 16, 58, 17, 182, 189, 28, 42, 223, 183, 170, 213,
    119, 248, 152, 2, 44, 154, 163, 70, 221, 153, 101, 155, 167, 43, 172, 9, 129, 22, 39, 253,
    19, 98, 108, 110, 79, 113, 224, 232, 178, 185, 112, 104, 218, 246, 97, 228, 251, 34, 242,
    193, 238, 210, 144, 12, 191, 179, 162, 241, 81, 51, 145, 235, 249, 14, 239, 107, 49, 192,
    214, 31, 181, 199, 106, 157, 184, 84, 204, 176, 115, 121, 50, 45, 127, 4, 150, 254, 138,
    236, 205, 93, 222, 114, 67, 29, 24, 72, 243, 141, 128, 195, 78, 66, 215, 61, 156, 180,
]  # fmt: skip
P = PUBLISHED_PERMUTATION * 2


def ref_fade(t: float) -> float:
    return t * t * t * (t * (t * 6 - 15) + 10)


def ref_lerp(t: float, a: float, b: float) -> float:
    return a + t * (b - a)


def ref_grad(hash_: int, x: float, y: float, z: float) -> float:
    h = hash_ & 15
    u = x if h < 8 else y
    v = y if h < 4 else (x if h in (12, 14) else z)
    return (u if (h & 1) == 0 else -u) + (v if (h & 2) == 0 else -v)


def ref_noise(x: float, y: float, z: float, *, table: list[int] = P) -> float:
    """The reference's ``noise(x, y, z)`` over a doubled permutation (its own by default).

    Python's ``math.floor`` returns the exact integer of any float, where the Java's
    ``(int)Math.floor`` saturates beyond 2**31: up to there this is the Java, beyond it the same
    formula with exact cells, which is what the port documents.
    """
    X = math.floor(x) & 255
    Y = math.floor(y) & 255
    Z = math.floor(z) & 255
    x -= math.floor(x)
    y -= math.floor(y)
    z -= math.floor(z)
    u, v, w = ref_fade(x), ref_fade(y), ref_fade(z)
    P = table  # the reference's name
    A = P[X] + Y
    AA = P[A] + Z
    AB = P[A + 1] + Z
    B = P[X + 1] + Y
    BA = P[B] + Z
    BB = P[B + 1] + Z
    return ref_lerp(
        w,
        ref_lerp(
            v,
            ref_lerp(u, ref_grad(P[AA], x, y, z), ref_grad(P[BA], x - 1, y, z)),
            ref_lerp(u, ref_grad(P[AB], x, y - 1, z), ref_grad(P[BB], x - 1, y - 1, z)),
        ),
        ref_lerp(
            v,
            ref_lerp(u, ref_grad(P[AA + 1], x, y, z - 1), ref_grad(P[BA + 1], x - 1, y, z - 1)),
            ref_lerp(
                u, ref_grad(P[AB + 1], x, y - 1, z - 1), ref_grad(P[BB + 1], x - 1, y - 1, z - 1)
            ),
        ),
    )


def ref_corner_hashes(x: float, y: float, z: float) -> list[int]:
    """The gradient cases (hash & 15) of the eight corners of the cell of (x, y, z)."""
    X, Y, Z = (math.floor(c) & 255 for c in (x, y, z))
    return [P[P[P[X + i] + Y + j] + Z + k] & 15 for i in (0, 1) for j in (0, 1) for k in (0, 1)]


# The 16 gradient cases as the 2002 paper lists them: the 12 cube-edge directions, then
# (1,1,0), (-1,1,0), (0,-1,1), (0,-1,-1) repeated to fill 16 (an independent check of grad).
PAPER_GRADIENTS = [
    (1, 1, 0), (-1, 1, 0), (1, -1, 0), (-1, -1, 0),
    (1, 0, 1), (-1, 0, 1), (1, 0, -1), (-1, 0, -1),
    (0, 1, 1), (0, -1, 1), (0, 1, -1), (0, -1, -1),
    (1, 1, 0), (0, -1, 1), (-1, 1, 0), (0, -1, -1),
]  # fmt: skip
# The PyPI `noise` package's GRAD3 rows 12-15 are (1,0,-1), (-1,0,-1), (0,-1,1), (0,1,1), not the
# reference's: its pnoise2/pnoise3 agree with the reference only in cells whose corners all use
# cases 0-11. That difference is theirs; we follow the reference.
NOISE_PACKAGE_AGREES_BELOW = 12
# pnoise computes in float32 throughout, we in float64 as the reference: a few float32 ulps.
FLOAT32_ARITHMETIC_TOLERANCE = 2e-6

SEED = 0  # the reference permutation


def random_points(count: int, low: float, high: float, dims: int, seed: int) -> NDArray[np.float64]:
    """Points on a 1/1024 grid (exact in float32, so pnoise sees the same coordinates)."""
    rng = np.random.default_rng(seed)
    return np.round(rng.uniform(low, high, size=(dims, count)) * 1024) / 1024


# --- The reference permutation and the shuffle --------------------------------------------------


def test_seed_zero_is_the_published_permutation() -> None:
    table = _lattice.permutation(_lattice.REFERENCE_SEED)
    assert table.tolist() == P
    assert sorted(PUBLISHED_PERMUTATION) == list(range(256))
    assert not table.flags.writeable


def shuffle_as_documented(seed: int) -> list[int]:
    """The module docstring's Fisher-Yates over SplitMix64, written from the docstring."""
    mask = 2**64 - 1
    table = list(PUBLISHED_PERMUTATION)
    state = seed % 2**64
    for i in range(255, 0, -1):
        state = (state + 0x9E3779B97F4A7C15) & mask
        z = state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
        z ^= z >> 31
        j = z % (i + 1)
        table[i], table[j] = table[j], table[i]
    return table


@pytest.mark.parametrize("seed", [1, -1, 12345, 2**63 - 1, -(2**63)])
def test_other_seeds_shuffle_as_documented(seed: int) -> None:
    table = _lattice.permutation(seed).tolist()
    assert table[:256] == shuffle_as_documented(seed)
    assert table[256:] == table[:256]
    assert sorted(table[:256]) == list(range(256))


def test_worked_example_of_the_docstring() -> None:
    assert _lattice.permutation(1)[:6].tolist() == [92, 220, 68, 237, 109, 183]
    assert "[92, 220, 68, 237, 109, 183, ...]" in (_lattice.__doc__ or "")


def seed_table(seed: int) -> list[int]:
    """The doubled permutation of ``seed``: the published one for 0, else the documented shuffle."""
    return P if seed == 0 else shuffle_as_documented(seed) * 2


def test_seeds_give_different_noise() -> None:
    xs = np.linspace(0.1, 40.1, 401)
    fields = {seed: noise3(seed, xs, 0.3, 0.7).tobytes() for seed in (0, 1, -1, 2**62)}
    assert len(set(fields.values())) == 4


# --- Values against the reference --------------------------------------------------------------


def test_noise3_equals_the_reference_bit_for_bit() -> None:
    # Negative and beyond 256 on every axis: the & 255 wrap and floor of negatives.
    points = np.random.default_rng(3).uniform(-300, 300, size=(3, 4000))
    got = noise3(SEED, *points)
    expected = np.array([ref_noise(*p) for p in points.T], dtype=np.float32)
    assert got.dtype == np.float32
    assert np.array_equal(got, expected)


def test_noise2_is_the_reference_on_the_plane_z_0() -> None:
    points = np.random.default_rng(4).uniform(-300, 300, size=(2, 4000))
    got = noise2(SEED, *points)
    expected = np.array([ref_noise(x, y, 0.0) for x, y in points.T], dtype=np.float32)
    assert np.array_equal(got, expected)


def test_grid_path_gives_the_scalar_bits() -> None:
    xs = np.linspace(-3.3, 70.1, 37)
    ys = np.linspace(250.0, 262.5, 11)
    zs = np.linspace(-1.0, 1.0, 5)
    grid = noise3(SEED, xs[None, None, :], ys[:, None, None], zs[None, :, None])
    flat = noise3(
        SEED, *np.broadcast_arrays(xs[None, None, :], ys[:, None, None], zs[None, :, None])
    )
    assert grid.shape == (11, 5, 37)
    assert np.array_equal(grid, flat)
    # The same grid with the axes in other result dimensions (the kernel's layout transposed).
    other = noise3(SEED, xs[:, None, None], ys[None, None, :], zs[None, :, None])
    assert np.array_equal(other, grid.transpose(2, 1, 0))
    assert grid[3, 2, 7] == np.float32(ref_noise(xs[7], ys[3], zs[2]))


@pytest.mark.parametrize("dims", [2, 3])
def test_against_the_noise_package_where_the_gradients_agree(dims: int) -> None:
    # Within [0, 1024) pnoise's default repeat does not act; its lattice and fade are the
    # reference's, its arithmetic float32.
    points = random_points(6000, -200, 800, dims, seed=dims)
    ours = (noise2 if dims == 2 else noise3)(SEED, *points)
    pnoise = pypi_noise.pnoise2 if dims == 2 else pypi_noise.pnoise3
    theirs = np.array([pnoise(*p) for p in points.T])
    full = points if dims == 3 else np.vstack([points, np.zeros(points.shape[1])])
    agree = np.array([max(ref_corner_hashes(*p)) < NOISE_PACKAGE_AGREES_BELOW for p in full.T])
    assert agree.sum() > 500
    assert np.abs(ours[agree] - theirs[agree]).max() <= FLOAT32_ARITHMETIC_TOLERANCE
    # Elsewhere the documented gradient difference shows: far beyond float32 rounding.
    assert np.abs(ours[~agree] - theirs[~agree]).max() > 0.1


def test_periods_match_the_noise_package_repeat_on_the_positive_side() -> None:
    # pnoise3(repeatx=...) wraps the lattice like period= for x >= 0 (its fmodf keeps the sign
    # of negative x, so there it does not repeat; ours does).
    points = random_points(3000, 0, 40, 3, seed=7)
    period = (5, 7, 3)
    ours = noise3(SEED, *points, period=period)
    theirs = np.array([pypi_noise.pnoise3(*p, repeatx=5, repeaty=7, repeatz=3) for p in points.T])
    cells = np.floor(points).astype(np.int64)
    agree = []
    for i, j, k in cells.T:
        corners = [
            P[P[P[(i + a) % 5] + (j + b) % 7] + (k + c) % 3] & 15
            for a in (0, 1) for b in (0, 1) for c in (0, 1)
        ]  # fmt: skip
        agree.append(max(corners) < NOISE_PACKAGE_AGREES_BELOW)
    mask = np.array(agree)
    assert mask.sum() > 100
    assert np.abs(ours[mask] - theirs[mask]).max() <= FLOAT32_ARITHMETIC_TOLERANCE


# --- Calculus: what any gradient noise must satisfy ---------------------------------------------


def finite_gradient(
    evaluate: Callable[..., Any], point: list[float], step: float = 1e-4
) -> list[float]:
    gradient = []
    for axis in range(len(point)):
        plus = list(point)
        minus = list(point)
        plus[axis] += step
        minus[axis] -= step
        gradient.append((evaluate(*plus) - evaluate(*minus)) / (2 * step))
    return gradient


# Central differences of float32 values at step 1e-4: about 1e-7 / 1e-4 of error.
GRADIENT_TOLERANCE = 5e-3


@pytest.mark.parametrize("corner", [(0, 0, 0), (17, -4, 255), (-1, 300, 42)])
def test_noise3_is_zero_at_vertices_with_the_papers_gradient(corner: tuple[int, int, int]) -> None:
    x, y, z = (float(c) for c in corner)
    assert noise3(SEED, x, y, z) == 0.0
    X, Y, Z = (c & 255 for c in corner)
    case = P[P[P[X] + Y] + Z] & 15
    got = finite_gradient(lambda *p: noise3(SEED, *p), [x, y, z])
    assert got == pytest.approx(PAPER_GRADIENTS[case], abs=GRADIENT_TOLERANCE)


@pytest.mark.parametrize("corner", [(0, 0, 0, 0), (3, -7, 250, 9), (-20, 5, 5, 300)])
def test_noise4_is_zero_at_vertices_with_a_hypercube_edge_gradient(
    corner: tuple[int, int, int, int],
) -> None:
    point = [float(c) for c in corner]
    assert noise4(SEED, *point) == 0.0
    X, Y, Z, W = (c & 255 for c in corner)
    case = P[P[P[P[X] + Y] + Z] + W] & 31
    gradient = np.array(finite_gradient(lambda *p: noise4(SEED, *p), point))
    expected = perlin.GRADIENTS_4D[case] * perlin.NORMALIZER_4D
    assert gradient == pytest.approx(expected, abs=GRADIENT_TOLERANCE)
    assert sorted(np.abs(perlin.GRADIENTS_4D[case]).tolist()) == [0.0, 1.0, 1.0, 1.0]


def brute_force_noise4(point: NDArray[np.float64]) -> float:
    """Sum over the 16 corners with explicit multilinear weights (a different order of sums)."""
    base = np.floor(point).astype(np.int64)
    offset = point - base
    weights = ref_fade_array(offset)
    total = 0.0
    for corner in np.ndindex(2, 2, 2, 2):
        c = np.array(corner)
        X, Y, Z, W = (base + c) & 255
        gradient = perlin.GRADIENTS_4D[P[P[P[P[X] + Y] + Z] + W] & 31]
        weight = np.prod(np.where(c == 1, weights, 1 - weights))
        total += weight * float(gradient @ (offset - c))
    return total * perlin.NORMALIZER_4D


def ref_fade_array(t: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.array([ref_fade(float(v)) for v in t])


def test_noise4_equals_a_brute_force_corner_sum() -> None:
    points = np.random.default_rng(8).uniform(-300, 300, size=(4, 500))
    got = noise4(SEED, *points)
    expected = np.array([brute_force_noise4(p) for p in points.T])
    assert np.abs(got - expected).max() < 1e-6


@pytest.mark.parametrize("dims", [2, 3, 4])
def test_values_are_bounded_and_spread(dims: int) -> None:
    evaluate = {2: noise2, 3: noise3, 4: noise4}[dims]
    points = np.random.default_rng(dims).uniform(-1000, 1000, size=(dims, 200_000))
    values = evaluate(5, *points)
    assert np.abs(values).max() <= 1.0
    assert np.abs(values).max() > 0.6
    assert abs(float(values.mean())) < 0.01


# --- Periods -------------------------------------------------------------------------------------


@pytest.mark.parametrize("dims", [2, 3, 4])
@pytest.mark.parametrize("period", [1, 3, 7, 256, 1000])
def test_opposite_edges_are_equal_bit_for_bit(dims: int, period: int) -> None:
    evaluate = {2: noise2, 3: noise3, 4: noise4}[dims]
    periods = tuple(period + d for d in range(dims))
    rng = np.random.default_rng(period)
    others = rng.uniform(-50, 50, size=(dims, 300))
    for axis in range(dims):
        low = others.copy()
        high = others.copy()
        low[axis] = np.round(others[axis] * 64) / 64  # exact under x + period
        high[axis] = low[axis] + periods[axis]
        assert np.array_equal(evaluate(9, *low, period=periods), evaluate(9, *high, period=periods))
        assert np.array_equal(
            evaluate(9, *low, period=periods),
            evaluate(
                9, *(low - periods[axis] * (np.arange(dims) == axis)[:, None]), period=periods
            ),
        )


def test_period_256_is_the_reference_and_differs_from_other_periods() -> None:
    points = np.random.default_rng(11).uniform(-600, 600, size=(3, 2000))
    plain = noise3(SEED, *points)
    assert np.array_equal(noise3(SEED, *points, period=(256, 256, 256)), plain)
    assert not np.array_equal(noise3(SEED, *points, period=(255, 256, 256)), plain)


def test_periodic_grid_and_scalar_paths_agree() -> None:
    xs = np.arange(0, 24) * 0.25
    ys = np.arange(0, 16) * 0.25
    grid = noise2(4, xs[None, :], ys[:, None], period=(6, 4))
    assert np.array_equal(grid[:, 0], noise2(4, 6.0, ys, period=(6, 4)))
    for j, i in [(0, 0), (5, 23), (15, 7)]:
        assert grid[j, i] == np.float32(noise2(4, xs[i], ys[j], period=(6, 4)))


# --- Far from the origin: the Java reference's own values ---------------------------------------
# ``perlin_far.csv.gz`` (tests/data/README.md): Ken Perlin's ImprovedNoise run as Java, up to the
# ends of the int range its (int)Math.floor is exact in, for 6 seeds: seed 0 with the class's own
# table, the others with the documented shuffle's table written into its p[] (the shuffle itself
# is checked above). 2D rows are its noise(x, y, 0).
JAVA_FAR = Path(__file__).parent / "data" / "perlin_far.csv.gz"
JAVA_FAR_SEEDS = {0, -1, 42, 2**63 - 1, -(2**63), -0x61C8864680B583EB}
JAVA_INT_MIN, JAVA_INT_MAX = -(2**31), 2**31 - 1


@functools.cache
def java_far_vectors(dims: int) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[Any]]:
    """Seeds, coordinates (dims, n) and the Java doubles of the far CSV's ``dims`` rows."""
    with gzip.open(JAVA_FAR, "rt", newline="") as file:
        rows = [row for row in csv.DictReader(file) if int(row["dimensions"]) == dims]
    seeds = np.array([int(row["seed"]) for row in rows], dtype=np.int64)
    points = np.array([[float(row[axis]) for row in rows] for axis in "xyz"[:dims]])
    return seeds, points, np.array([float(row["value"]) for row in rows])


def java_evaluate(dims: int) -> tuple[NDArray[np.float64], NDArray[np.float32]]:
    """The Java doubles of the ``dims`` rows and ours for the same seeds and points."""
    seeds, points, expected = java_far_vectors(dims)
    got = np.empty(len(seeds), dtype=np.float32)
    for seed in np.unique(seeds):
        rows = seeds == seed
        got[rows] = (noise2 if dims == 2 else noise3)(int(seed), *points[:, rows])
    return expected, got


@pytest.mark.parametrize("dims", [2, 3])
def test_java_far_vectors_reach_the_ends_of_the_int_range(dims: int) -> None:
    seeds, points, values = java_far_vectors(dims)
    assert set(seeds.tolist()) == JAVA_FAR_SEEDS
    assert len(seeds) >= 500
    floors = np.floor(points)
    assert floors.min() == JAVA_INT_MIN
    assert floors.max() == JAVA_INT_MAX
    assert points.max() == math.nextafter(2.0**31, 0.0)  # the last double whose floor fits
    assert np.all(np.abs(points).max(axis=0) >= 500)
    # Across float32's 2**24, on lattice points and half-integers, and fractions elsewhere.
    for m in (2.0**24 - 1, 2.0**24, 2.0**24 + 1, -1e7):
        for offset in (0.0, 0.5):
            assert np.any(np.all(points == m + offset, axis=0)), m + offset
    assert np.count_nonzero(values) > 0.7 * len(values)


def test_noise3_equals_the_java_reference_far_from_the_origin_bit_for_bit() -> None:
    expected, got = java_evaluate(3)
    differ = bits(got) != bits(expected)
    assert not differ.any(), java_far_vectors(3)[1][:, differ].T[:5]


def test_noise2_equals_the_java_reference_on_z_0_far_from_the_origin() -> None:
    """Bit for bit, but for the sign of zero (see the transcription's test below): the Java's
    zeros are +0.0, ours are sometimes -0.0."""
    expected, got = java_evaluate(2)
    zero = expected == 0
    assert np.array_equal(bits(got[~zero]), bits(expected[~zero]))
    assert np.all(got[zero] == 0)


@pytest.mark.parametrize("dims", [2, 3])
def test_transcription_equals_the_java_reference_far_from_the_origin(dims: int) -> None:
    # The oracle of the tests below (which go on past the Java's int range), checked first.
    seeds, points, expected = java_far_vectors(dims)
    for i in range(0, len(seeds), 2):
        point = [*points[:, i].tolist(), 0.0][:3]
        assert ref_noise(*point, table=seed_table(int(seeds[i]))) == expected[i], (seeds[i], point)


# --- Far from the origin, bit for bit ---------------------------------------------------------
# Magnitudes from 1e3 to the end of the Java's int range (2**31, where its (int)Math.floor
# saturates), then beyond it (the documented int64 cells) to 2**52, past which every float64 is
# an integer, and on to 1e300 (cells reduced by fmod).
FAR_MAGNITUDES = (1e3, 1e6, 1e9, 2.0**31 - 1, 2.0**40, 2.0**52, 2.0**60, 1e300)
FAR_SEEDS = (0, 1, -1, 42, 2**63 - 1, -(2**63))
FAR_POINTS_PER_MAGNITUDE = 12


def far_points(dims: int, seed: int) -> NDArray[np.float64]:
    """(dims, n) points of every magnitude with random signs; fractions on a 1/4096 grid (exact
    below 2**40), a quarter of them on lattice points."""
    rng = np.random.default_rng(abs(seed) % 2**32 + dims)
    columns = []
    for magnitude in FAR_MAGNITUDES:
        points = rng.uniform(-1, 1, size=(dims, FAR_POINTS_PER_MAGNITUDE)) * magnitude
        if magnitude < 2.0**40:
            points = np.round(points * 4096) / 4096
            points[:, ::4] = np.round(points[:, ::4])
        columns.append(points)
    return np.hstack(columns)


# The 32 4D gradients as the module docstring describes them: the zero's axis (x first), then
# the signs of the other three axes in order, + before -, counting in binary.
DOCUMENTED_GRADIENTS_4D = [
    (*signs[:axis], 0.0, *signs[axis:])
    for axis in range(4)
    for signs in itertools.product((1.0, -1.0), repeat=3)
]


def ref_noise4(x: float, y: float, z: float, w: float, *, table: list[int] = P) -> float:
    """The documented 4D construction written like the reference's 3D: hash
    ``p[p[p[p[X] + Y] + Z] + W]``, gradient ``hash & 31``, lerps along x, then y, z and w, the
    sum times 2/3."""
    cells = [math.floor(c) for c in (x, y, z, w)]
    X, Y, Z, W = (c & 255 for c in cells)
    x, y, z, w = (c - k for c, k in zip((x, y, z, w), cells, strict=True))
    u, v, s, t = ref_fade(x), ref_fade(y), ref_fade(z), ref_fade(w)

    def grad(i: int, j: int, k: int, m: int) -> float:
        p = table
        g = DOCUMENTED_GRADIENTS_4D[p[p[p[p[X + i] + Y + j] + Z + k] + W + m] & 31]
        return g[0] * (x - i) + g[1] * (y - j) + g[2] * (z - k) + g[3] * (w - m)

    def along_x(j: int, k: int, m: int) -> float:
        return ref_lerp(u, grad(0, j, k, m), grad(1, j, k, m))

    def layer(m: int) -> float:
        return ref_lerp(
            s,
            ref_lerp(v, along_x(0, 0, m), along_x(1, 0, m)),
            ref_lerp(v, along_x(0, 1, m), along_x(1, 1, m)),
        )

    return ref_lerp(t, layer(0), layer(1)) * (2.0 / 3.0)


def bits(values: Any) -> NDArray[np.uint32]:
    return np.asarray(values, dtype=np.float32).view(np.uint32)


@pytest.mark.parametrize("seed", FAR_SEEDS)
def test_noise3_far_from_the_origin_equals_the_reference_bit_for_bit(seed: int) -> None:
    points = far_points(3, seed)
    expected = [ref_noise(*p, table=seed_table(seed)) for p in points.T]
    np.testing.assert_array_equal(bits(noise3(seed, *points)), bits(expected))


@pytest.mark.parametrize("seed", FAR_SEEDS)
def test_noise2_far_from_the_origin_equals_the_reference_on_z_0(seed: int) -> None:
    """Bit for bit, but for the sign of zero: the reference's noise(x, y, 0) also blends its
    z = 1 layer with weight fade(0) = 0, and a + 0 * (b - a) is a for every a except -0.0. At
    lattice points (every point beyond 2**52) the value is a zero whose sign can differ."""
    points = far_points(2, seed)
    expected = np.array([ref_noise(x, y, 0.0, table=seed_table(seed)) for x, y in points.T])
    got = noise2(seed, *points)
    zero = expected == 0
    assert np.array_equal(zero, np.all(points == np.floor(points), axis=0))
    np.testing.assert_array_equal(bits(got[~zero]), bits(expected[~zero]))
    assert np.all(got[zero] == 0)


@pytest.mark.parametrize("seed", FAR_SEEDS)
def test_noise4_far_from_the_origin_equals_the_documented_construction(seed: int) -> None:
    points = far_points(4, seed)
    expected = [ref_noise4(*p, table=seed_table(seed)) for p in points.T]
    np.testing.assert_array_equal(bits(noise4(seed, *points)), bits(expected))


@pytest.mark.parametrize("dims", [2, 3])
@pytest.mark.parametrize("base", [2.0**20 - 2048, -(2.0**20)])
def test_against_the_noise_package_far_from_the_origin(dims: int, base: float) -> None:
    # Near 2**20 float32 still holds a 1/16 grid exactly, so pnoise sees our coordinates; its
    # default repeat (1024, a multiple of 256) then acts like the reference's & 255.
    points = np.round(np.random.default_rng(dims).uniform(0, 1000, size=(dims, 3000)) * 16) / 16
    points += base
    ours = (noise2 if dims == 2 else noise3)(SEED, *points)
    pnoise = pypi_noise.pnoise2 if dims == 2 else pypi_noise.pnoise3
    theirs = np.array([pnoise(*p) for p in points.T])
    full = points if dims == 3 else np.vstack([points, np.zeros(points.shape[1])])
    agree = np.array([max(ref_corner_hashes(*p)) < NOISE_PACKAGE_AGREES_BELOW for p in full.T])
    assert agree.sum() > 200
    assert np.abs(ours[agree] - theirs[agree]).max() <= FLOAT32_ARITHMETIC_TOLERANCE


def test_far_from_the_origin_the_lattice_stays_exact() -> None:
    # 2**45 + 0.375 is exact: its cell is a multiple of 256 away from 0.375's.
    y, z = 0.3, 0.7
    assert noise3(SEED, 2.0**45 + 0.375, y, z) == noise3(SEED, 0.375, y, z)
    # Beyond 2**53 every float is an integer (at 2**54 floats are 4 apart, so 2**54 + 12 is
    # exact); the cell is reduced exactly (fmod) and 2**54 is a multiple of 256.
    assert noise3(SEED, 2.0**54 + 12, y, z) == noise3(SEED, 12.0, y, z)
    assert noise3(SEED, -(2.0**54) + 12, y, z) == noise3(SEED, 12.0, y, z)
    assert noise3(SEED, 2.0**60, y, z) == noise3(SEED, 0.0, y, z)
    assert noise3(SEED, 1e300, y, z, period=(7, 1, 1)) == noise3(
        SEED, math.fmod(1e300, 7), y, z, period=(7, 1, 1)
    )


@pytest.mark.parametrize(
    ("period", "error"),
    [
        ((0, 4), InvalidArgumentValue),
        ((-3, 4), InvalidArgumentValue),
        ((4,), InvalidArgumentValue),
        ((4, 4, 4), InvalidArgumentValue),
        ((2**53 + 1, 4), InvalidArgumentValue),
        ((4.0, 4), InvalidArgumentType),
        ((True, 4), InvalidArgumentType),
        (4, InvalidArgumentType),
        ("44", InvalidArgumentType),
    ],
)
def test_bad_periods_are_rejected(period: object, error: type) -> None:
    with pytest.raises(error, match="period"):
        noise2(1, 0.5, 0.5, period=period)
    with pytest.raises(error, match="period"):
        noise2(1, np.zeros(3), 0.5, period=period)


def test_numpy_integer_periods_are_accepted() -> None:
    assert noise2(1, 0.5, 0.5, period=np.array([3, 5])) == noise2(1, 0.5, 0.5, period=(3, 5))


# --- Fractal sums over the Perlin family --------------------------------------------------------


def test_fbm_of_perlin_is_the_documented_octave_sum() -> None:
    x, y, z = 3.7, -1.25, 9.5
    expected: Any = 0.0
    for octave in range(4):
        frequency, amplitude = 2.0**octave, 0.5**octave
        expected += amplitude * noise3(100 + octave, x * frequency, y * frequency, z * frequency)
    assert fractal.fbm3(perlin.noise3, 100, x, y, z, octaves=4) == expected / 1.875


def test_octave_tables_wrap_at_64_bits() -> None:
    top = 2**63 - 1
    value = fractal.fbm2(perlin.noise2, top, 0.3, 0.7, octaves=2)
    expected = (noise2(top, 0.3, 0.7) + 0.5 * noise2(-(2**63), 0.6, 1.4)) / 1.5
    assert value == pytest.approx(expected, abs=1e-12)


@pytest.mark.parametrize("function", [fractal.ridged2, fractal.billow2, fractal.fbm2])
def test_fractals_accept_perlin_2d(function: Callable[..., Any]) -> None:
    points = np.random.default_rng(2).uniform(-100, 100, size=(2, 5000))
    values = function(perlin.noise2, 42, *points, octaves=5)
    low = 0.0 if function is fractal.ridged2 else -1.0
    assert values.min() >= low
    assert values.max() <= 1.0
    assert values.std() > 0.05


def test_warp_of_perlin_uses_seed_plus_axis() -> None:
    warped = fractal.warp3(perlin.noise3, 9, 1.5, 2.25, -3.5, amplitude=2.0, frequency=0.5)
    expected = [
        c + 2.0 * noise3(9 + k, 0.75, 1.125, -1.75) for k, c in enumerate((1.5, 2.25, -3.5))
    ]
    assert warped == pytest.approx(tuple(expected), abs=1e-12)
