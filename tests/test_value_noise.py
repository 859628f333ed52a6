"""Value noise: vertex values from the permutation, the quintic blend, bounds and periods."""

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
