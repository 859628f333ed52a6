"""Value noise: vertex values from the permutation, the quintic blend, bounds and periods.

The oracles follow the module docstring's definition: vertex value ``h * (2/255) - 1`` of the
hash ``h`` through the seed's permutation (itself checked against the published table and the
documented shuffle in test_perlin.py), blended with Perlin's quintic fade.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest

from worldgen.noise import _lattice, fractal, value

noise2: Callable[..., Any] = value.noise2
noise3: Callable[..., Any] = value.noise3

P = _lattice.permutation(0).tolist()


def vertex_value(hash_: int) -> float:
    """The documented vertex value: hash h in 0..255 mapped evenly onto [-1, 1]."""
    return -1.0 + 2.0 * hash_ / 255.0


def smoothstep5(t: float) -> float:
    return 6 * t**5 - 15 * t**4 + 10 * t**3


def brute_force_value3(x: float, y: float, z: float) -> float:
    """Trilinear blend of the eight vertex values with quintic weights, summed per corner."""
    base = [math.floor(c) for c in (x, y, z)]
    weights = [smoothstep5(c - b) for c, b in zip((x, y, z), base, strict=True)]
    total = 0.0
    for corner in np.ndindex(2, 2, 2):
        X, Y, Z = ((b + c) & 255 for b, c in zip(base, corner, strict=True))
        weight = math.prod(w if c else 1 - w for w, c in zip(weights, corner, strict=True))
        total += weight * vertex_value(P[P[P[X] + Y] + Z])
    return total


def ref_fade(t: float) -> float:
    """Perlin's reference fade, in its operation order."""
    return t * t * t * (t * (t * 6 - 15) + 10)


def ref_lerp(t: float, a: float, b: float) -> float:
    return a + t * (b - a)


def documented_vertex(hash_: int) -> float:
    """The vertex value as the module computes it: the hash times 2/255, minus 1."""
    return hash_ * (2.0 / 255) - 1.0


def ref_value2(table: list[int], x: float, y: float) -> float:
    """The documented 2D noise written as Perlin's reference blends: corner hashes
    ``p[p[X] + Y]``, lerps along x, then y, in float64 (math.floor is exact at any size)."""
    X, Y = math.floor(x) & 255, math.floor(y) & 255
    u, v = ref_fade(x - math.floor(x)), ref_fade(y - math.floor(y))
    A, B = table[X] + Y, table[X + 1] + Y

    def vertex(i: int) -> float:
        return documented_vertex(table[i])

    return ref_lerp(v, ref_lerp(u, vertex(A), vertex(B)), ref_lerp(u, vertex(A + 1), vertex(B + 1)))


def ref_value3(table: list[int], x: float, y: float, z: float) -> float:
    """The documented 3D noise: hashes ``p[p[p[X] + Y] + Z]``, lerps along x, y, then z."""
    X, Y, Z = (math.floor(c) & 255 for c in (x, y, z))
    u, v, w = (ref_fade(c - math.floor(c)) for c in (x, y, z))
    A, B = table[X] + Y, table[X + 1] + Y
    AA, AB, BA, BB = table[A] + Z, table[A + 1] + Z, table[B] + Z, table[B + 1] + Z

    def vertex(i: int) -> float:
        return documented_vertex(table[i])

    return ref_lerp(
        w,
        ref_lerp(v, ref_lerp(u, vertex(AA), vertex(BA)), ref_lerp(u, vertex(AB), vertex(BB))),
        ref_lerp(
            v,
            ref_lerp(u, vertex(AA + 1), vertex(BA + 1)),
            ref_lerp(u, vertex(AB + 1), vertex(BB + 1)),
        ),
    )


# From 1e3 past 2**31 and 2**52 (every float64 an integer) to 1e300; fractions on a 1/4096 grid
# below 2**40, a quarter of the points on lattice vertices.
FAR_MAGNITUDES = (1e3, 1e6, 1e9, 2.0**31 - 1, 2.0**40, 2.0**52, 2.0**60, 1e300)
FAR_SEEDS = (0, 1, -1, 42, 2**63 - 1, -(2**63))
# Value noise has no outside reference (docs/noise.md): these points are the Perlin ladder of
# tests/data/perlin_far.csv.gz, checked against the documented blend instead. Across float32's
# 2**24, to the ends of Java's int range (where Perlin's reference stops) and past them.
LADDER_MAGNITUDES: tuple[float, ...] = (1e3, 1e5, 1e6, 2.0**24 - 1, 2.0**24, 2.0**24 + 1, -1e7)
LADDER_MAGNITUDES += (1e8, -1e9)
LADDER_MAGNITUDES += (2.0**31 - 1, -(2.0**31), 2.0**31, -(2.0**31) - 1)


def ladder_points(dims: int) -> np.ndarray:
    """(dims, n): every axis on the integer M, on M + 1/2, mixed signs and halves, fractions."""
    signs = np.array([(-1.0) ** k for k in range(dims)])
    fractions = np.array([0.1875, -0.7109375, 0.4140625])[:dims]
    columns = []
    for m in LADDER_MAGNITUDES:
        columns += [np.full(dims, m), np.full(dims, m + 0.5)]
        columns += [signs * m + 0.5 * (np.arange(dims) % 2), m + fractions]
    columns.append(np.full(dims, math.nextafter(2.0**31, 0.0)))
    return np.array(columns).T


@pytest.mark.parametrize("dims", [2, 3])
@pytest.mark.parametrize("seed", FAR_SEEDS)
def test_near_and_far_values_equal_the_documented_blend_bit_for_bit(seed: int, dims: int) -> None:
    rng = np.random.default_rng(abs(seed) % 2**32 + dims)
    columns = [rng.uniform(-300, 300, size=(dims, 40)), ladder_points(dims)]
    for magnitude in FAR_MAGNITUDES:
        points = rng.uniform(-1, 1, size=(dims, 12)) * magnitude
        if magnitude < 2.0**40:
            points = np.round(points * 4096) / 4096
            points[:, ::4] = np.round(points[:, ::4])
        columns.append(points)
    points = np.hstack(columns)
    table = _lattice.permutation(seed).tolist()
    ref_value = ref_value2 if dims == 2 else ref_value3
    expected = np.array([ref_value(table, *p) for p in points.T], dtype=np.float32)
    got = (noise2 if dims == 2 else noise3)(seed, *points)
    np.testing.assert_array_equal(got.view(np.uint32), expected.view(np.uint32))


def test_vertices_take_their_hashed_value_exactly() -> None:
    for corner in [(0, 0), (5, -3), (255, 256), (-1000, 17)]:
        X, Y = (c & 255 for c in corner)
        expected = np.float32(vertex_value(P[P[X] + Y]))
        assert value.noise2(0, *map(float, corner)) == pytest.approx(float(expected), abs=1e-7)
    X, Y, Z = 3, 250, 8
    assert value.noise3(0, 3.0, 250.0, 8.0) == pytest.approx(
        vertex_value(P[P[P[X] + Y] + Z]), abs=1e-7
    )


def test_noise3_equals_a_brute_force_blend() -> None:
    points = np.random.default_rng(1).uniform(-300, 300, size=(3, 3000))
    got = value.noise3(0, *points)
    expected = np.array([brute_force_value3(*p) for p in points.T])
    # float32 output rounding; a wrong vertex moves values by ~1/255 * weight or more.
    assert np.abs(got - expected).max() < 1e-6


@pytest.mark.parametrize("dims", [2, 3])
def test_values_fill_minus_one_to_one(dims: int) -> None:
    evaluate = noise2 if dims == 2 else noise3
    points = np.random.default_rng(dims).uniform(-500, 500, size=(dims, 200_000))
    values = evaluate(3, *points)
    assert values.dtype == np.float32
    assert -1.0 <= values.min() < -0.9
    assert 0.9 < values.max() <= 1.0


@pytest.mark.parametrize("dims", [2, 3])
def test_periodic_edges_are_bit_exact_and_grid_equals_flat(dims: int) -> None:
    evaluate = noise2 if dims == 2 else noise3
    periods = (5, 9, 2)[:dims]
    axes = [np.arange(0, 4 * p + 1) / 4 for p in periods]
    shaped = [a.reshape([-1 if i == k else 1 for i in range(dims)]) for k, a in enumerate(axes)]
    grid = evaluate(2, *shaped, period=periods)
    flat = evaluate(2, *np.broadcast_arrays(*shaped), period=periods)
    assert np.array_equal(grid, flat)
    for axis in range(dims):
        assert np.array_equal(np.take(grid, 0, axis=axis), np.take(grid, -1, axis=axis))


def test_fbm_of_value_noise_sums_octaves_with_seed_plus_i() -> None:
    expected = (value.noise2(7, 0.3, 0.9) + 0.5 * value.noise2(8, 0.6, 1.8)) / 1.5
    assert fractal.fbm2(value.noise2, 7, 0.3, 0.9, octaves=2) == pytest.approx(expected, abs=1e-12)
