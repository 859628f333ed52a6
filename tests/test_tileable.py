"""Tileable noise: bit-exact opposite edges and no visible seam in a 2 x 2 tiling."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from worldgen.errors import InvalidArgumentType, InvalidArgumentValue
from worldgen.noise import opensimplex2s, perlin, tileable, value

SIZE = 128
# Tiles: (name, function of (seed, xs, ys) sampling one period per tile, period).
PeriodicNoise = Callable[[int, NDArray[np.float64], NDArray[np.float64]], Any]
TILES: list[tuple[str, PeriodicNoise, float]] = [
    ("perlin", lambda s, x, y: perlin.noise2(s, x, y, period=(8, 8)), 8),
    ("value", lambda s, x, y: value.noise2(s, x, y, period=(8, 8)), 8),
    (
        "opensimplex2s",
        lambda s, x, y: tileable.opensimplex2s_noise2(s, x, y, period=(10.5, 10.5)),
        10.5,
    ),
    (
        "opensimplex2f",
        lambda s, x, y: tileable.opensimplex2f_noise2(s, x, y, period=(10.5, 10.5)),
        10.5,
    ),
]
IDS = [t[0] for t in TILES]


def tile(noise: PeriodicNoise, period: float, samples: int) -> NDArray[np.float32]:
    """``samples`` x ``samples`` pixels of one period, [y, x]: pixel i at i * period / size."""
    coordinates = np.arange(samples, dtype=np.float64) * (period / SIZE)
    return np.asarray(noise(5, coordinates[None, :], coordinates[:, None]))


@pytest.mark.parametrize(("name", "noise", "period"), TILES, ids=IDS)
def test_opposite_edges_are_equal_bit_for_bit(
    name: str, noise: PeriodicNoise, period: float
) -> None:
    closed = tile(noise, period, SIZE + 1)  # includes x = period and y = period
    assert np.array_equal(closed[:, 0], closed[:, SIZE])
    assert np.array_equal(closed[0, :], closed[SIZE, :])


@pytest.mark.parametrize(("name", "noise", "period"), TILES, ids=IDS)
def test_a_2x2_tiling_has_no_seam(name: str, noise: PeriodicNoise, period: float) -> None:
    image = tile(noise, period, SIZE)
    tiled = np.tile(image, (2, 2))
    # Steps between horizontal neighbours: across the seam (column SIZE - 1 to SIZE) and
    # everywhere inside the tile. A seam would make its steps stand out of the others.
    steps = np.abs(np.diff(tiled.astype(np.float64), axis=1))
    across = steps[:, SIZE - 1]
    inside = np.delete(steps, SIZE - 1, axis=1)
    assert across.max() <= inside.max()
    assert across.mean() <= 2 * inside.mean()
    vertical = np.abs(np.diff(tiled.astype(np.float64), axis=0))
    assert vertical[SIZE - 1].max() <= np.delete(vertical, SIZE - 1, axis=0).max()


def test_without_the_period_a_tiling_shows_a_seam() -> None:
    # The test above can fail: plain noise over the same span jumps at the seam.
    image = tile(lambda s, x, y: opensimplex2s.noise2(s, x, y), 10.5, SIZE)
    steps = np.abs(np.diff(np.tile(image, (1, 2)).astype(np.float64), axis=1))
    assert steps[:, SIZE - 1].mean() > 2 * np.delete(steps, SIZE - 1, axis=1).mean()


def test_torus_noise_looks_like_noise() -> None:
    image = tile(TILES[2][1], 64.0, SIZE)
    assert image.dtype == np.float32
    assert 0.1 < image.std() < 0.5
    assert np.abs(image).max() <= 1.0


def test_the_period_is_in_world_units_and_repeats_further_out() -> None:
    xs = np.linspace(-30, 30, 241)
    here = tileable.opensimplex2s_noise2(3, xs, 1.25, period=(7.5, 3.0))
    there = tileable.opensimplex2s_noise2(3, xs + 7.5 * 4, 1.25 + 3.0, period=(7.5, 3.0))
    # x + 30 and x are on the same phase to a rounding of the division: a few ulps.
    assert np.abs(here - there).max() < 1e-5


@pytest.mark.parametrize(
    ("period", "error"),
    [
        ((0.0, 1.0), InvalidArgumentValue),
        ((float("inf"), 1.0), InvalidArgumentValue),
        ((float("nan"), 1.0), InvalidArgumentValue),
        ((2.0**41, 1.0), InvalidArgumentValue),
        ((1.0,), InvalidArgumentValue),
        (("1", 1.0), InvalidArgumentType),
        (3.0, InvalidArgumentType),
    ],
)
def test_bad_periods_are_rejected(period: object, error: type) -> None:
    with pytest.raises(error, match="period"):
        tileable.opensimplex2s_noise2(1, 0.5, 0.5, period=period)  # type: ignore[arg-type]
