"""Values of the 2014 OpenSimplex against the Java reference and the `opensimplex` package.

Two sets of Java values: the published samples (seed 0, near the origin) and values of the v1.1
Java far from the origin for several seeds (``opensimplex2014_far.csv.gz``, up to where its
``int`` lattice arithmetic holds; see ``tests/data/README.md``). The package (lmas/opensimplex)
is a faithful port of Kurt Spencer's v1.1 Java with int64 lattice coordinates, so it serves as
an oracle for any seed and for coordinates far beyond the Java's 32-bit range. Argument
checking, broadcasting and dtypes are covered by the shared API tests.
"""

from __future__ import annotations

import csv
import functools
import gzip
import json
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import opensimplex as oracle
import pytest

from worldgen.noise import opensimplex

SAMPLES = Path(__file__).parent / "data" / "opensimplex2014_samples.json.gz"
JAVA_FAR = Path(__file__).parent / "data" / "opensimplex2014_far.csv.gz"
REFERENCE_TOLERANCE = 1e-12  # the contract's bound against the Java output
SEEDS = [0, 1, -1, 42, -123456789, 2**63 - 1, -(2**63), 7_046_029_254_386_353_131]
# Seeds of the far Java vectors: zero, -1 (all bits set), the int64 extremes and a mixed one.
JAVA_FAR_SEEDS = (0, -1, 42, 2**63 - 1, -(2**63), -0x61C8864680B583EB)
FAR = 2.0**40  # the contract's "far from the origin"

EVALUATORS: dict[int, Callable[..., Any]] = {
    2: opensimplex.noise2,
    3: opensimplex.noise3,
    4: opensimplex.noise4,
}


def _oracle_grid(seed: int, axes: list[np.ndarray]) -> np.ndarray:
    """The package's dense grid over ``axes`` (x first), shaped [..., y, x] like numpy's."""
    noise = oracle.OpenSimplex(seed)
    arrays = {2: noise.noise2array, 3: noise.noise3array, 4: noise.noise4array}
    result: np.ndarray = arrays[len(axes)](*axes)
    return result


def _grid(seed: int, axes: list[np.ndarray]) -> np.ndarray:
    """Our dense grid over ``axes`` (x first) by broadcasting, shaped [..., y, x]."""
    dimensions = len(axes)
    shaped = [
        axis.reshape([-1 if k == dimensions - 1 - i else 1 for k in range(dimensions)])
        for i, axis in enumerate(axes)
    ]
    result: np.ndarray = EVALUATORS[dimensions](seed, *shaped)
    return result


# The Java's stretch factors (its STRETCH_CONSTANT_<d>D), written here from the reference.
JAVA_STRETCH = {2: -0.211324865405187, 3: -1.0 / 6, 4: -0.138196601125011}
JAVA_INT_MIN, JAVA_INT_MAX = -(2**31), 2**31 - 1


def java_int_margin(*coordinates: np.ndarray) -> np.ndarray:
    """Per point, how far inside Java's ``int`` range the v1.1 Java's lattice arithmetic stays.

    The Java floors the stretched coordinates ``c + (x + y + ...) * STRETCH`` into ``int``s
    (exact for values in [INT_MIN, INT_MAX + 1)) and adds those ints up for the squish offset
    (exact while the sum fits an ``int``: two's complement wraps of partial sums cancel). Its
    table lookups use only the low 8 bits of further int sums, which wrap-around keeps. Positive
    where every step is exact, so the Java's value is the noise's.
    """
    total = functools.reduce(np.add, coordinates)
    stretched = [c + total * JAVA_STRETCH[len(coordinates)] for c in coordinates]
    margins = [np.minimum(t - JAVA_INT_MIN, JAVA_INT_MAX + 1 - t) for t in stretched]
    floor_sum = sum(np.floor(t) for t in stretched)
    margins.append(np.minimum(floor_sum - JAVA_INT_MIN + 1, JAVA_INT_MAX + 1 - floor_sum))
    return np.min(margins, axis=0)


@functools.cache
def java_far_vectors(dimensions: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Seeds (int64), coordinates (dimensions, n) and Java double values of the far CSV."""
    with gzip.open(JAVA_FAR, "rt", newline="") as file:
        rows = [row for row in csv.DictReader(file) if int(row["dimensions"]) == dimensions]
    seeds = np.array([int(row["seed"]) for row in rows], dtype=np.int64)
    coordinates = np.array([[float(row[axis]) for row in rows] for axis in "xyzw"[:dimensions]])
    return seeds, coordinates, np.array([float(row["value"]) for row in rows])


@pytest.fixture(scope="module")
def reference_samples() -> dict[int, np.ndarray]:
    with gzip.open(SAMPLES, "rt") as lines:
        rows = [json.loads(line) for line in lines]
    by_dimension: dict[int, list[list[float]]] = {}
    for row in rows:
        by_dimension.setdefault(len(row) - 1, []).append(row)
    return {dimension: np.array(values) for dimension, values in by_dimension.items()}


@pytest.mark.parametrize("dimensions", [2, 3, 4])
def test_matches_java_reference_samples(
    reference_samples: dict[int, np.ndarray], dimensions: int
) -> None:
    samples = reference_samples[dimensions]
    assert len(samples) == 2048
    values = EVALUATORS[dimensions](0, *samples[:, :-1].T)
    np.testing.assert_allclose(values, samples[:, -1], rtol=0, atol=REFERENCE_TOLERANCE)


@pytest.mark.parametrize("dimensions", [2, 3, 4])
def test_java_far_vectors_cover_seeds_and_lie_where_the_java_is_exact(dimensions: int) -> None:
    seeds, coordinates, _ = java_far_vectors(dimensions)
    assert set(seeds.tolist()) == set(JAVA_FAR_SEEDS)
    assert np.all(java_int_margin(*coordinates) > 0)
    # Far indeed: a lattice coordinate at the int range's end, every point beyond 500.
    assert np.abs(coordinates).max() > 0.999 * 2**31
    assert np.all(np.abs(coordinates).max(axis=0) >= 500)
    # The ladder: 1e3 to -1e9 across float32's 2**24, each on lattice points and half-integers;
    # and the edge, some point whose int arithmetic is within one unit of the int range's end.
    for m in (1e3, 1e5, 1e6, 2.0**24 - 1, 2.0**24, 2.0**24 + 1, -1e7, 1e8, -1e9):
        for offset in (0.0, 0.5):
            assert np.any(np.all(coordinates == m + offset, axis=0)), m + offset
    assert java_int_margin(*coordinates).min() <= 1.0


@pytest.mark.parametrize("dimensions", [2, 3, 4])
def test_equals_java_far_from_origin_bit_for_bit(dimensions: int) -> None:
    seeds, coordinates, expected = java_far_vectors(dimensions)
    got = np.empty_like(expected)
    for seed in np.unique(seeds):
        rows = seeds == seed
        got[rows] = EVALUATORS[dimensions](int(seed), *coordinates[:, rows])
    assert np.abs(expected).max() > 0.1
    differ = got.view(np.int64) != expected.view(np.int64)
    assert not differ.any(), [(seeds[i], coordinates[:, i], got[i], expected[i]) for i in differ]


@pytest.mark.parametrize("dimensions", [2, 3, 4])
def test_scalar_path_equals_array_path_bit_for_bit(
    reference_samples: dict[int, np.ndarray], dimensions: int
) -> None:
    points = reference_samples[dimensions][:200, :-1]
    evaluate = EVALUATORS[dimensions]
    array_values = evaluate(-5, *points.T)
    scalar_values = [evaluate(-5, *(float(c) for c in point)) for point in points]
    assert all(isinstance(value, float) for value in scalar_values)
    assert np.array_equal(array_values.view(np.int64), np.array(scalar_values).view(np.int64))


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("dimensions", [2, 3, 4])
def test_equals_oracle_for_many_seeds(seed: int, dimensions: int) -> None:
    rng = np.random.default_rng(abs(seed) % 2**32 + dimensions)
    axes = [rng.uniform(-1e6, 1e6, 6) for _ in range(dimensions)]
    axes[0] = np.concatenate([axes[0], rng.uniform(-3, 3, 6), np.arange(-2, 3) * 0.5])
    expected = _oracle_grid(seed, axes)
    assert np.array_equal(_grid(seed, axes), expected)
    # The package's scalar methods agree too (same kernel as its array path).
    noise = oracle.OpenSimplex(seed)
    scalar = {2: noise.noise2, 3: noise.noise3, 4: noise.noise4}[dimensions]
    point = [float(axis[-1]) for axis in axes]
    assert EVALUATORS[dimensions](seed, *point) == scalar(*point)


@pytest.mark.parametrize("seed", [99, *JAVA_FAR_SEEDS])
@pytest.mark.parametrize("dimensions", [2, 3, 4])
def test_far_coordinates_stay_defined_and_equal_oracle(dimensions: int, seed: int) -> None:
    # Beyond 2**31 the Java's int floor saturates (the documented difference of the port);
    # int64 lattice coordinates keep the intended value, which the package (int64 floor too)
    # also computes.
    rng = np.random.default_rng(dimensions)
    axes = [rng.uniform(-FAR, FAR, 5) for _ in range(dimensions)]
    axes[0] = np.concatenate([axes[0], FAR + np.arange(8) * 0.05, -FAR - np.arange(8) * 0.05])
    assert np.all(java_int_margin(*np.meshgrid(*axes)) < 0)
    values = _grid(seed, axes)
    assert np.isfinite(values).all()
    assert np.abs(values).max() <= 1.0
    assert np.abs(values).max() > 0.1  # not collapsed to zero by lost precision
    assert np.array_equal(values, _oracle_grid(seed, axes))


@pytest.mark.parametrize("seed", SEEDS)
def test_tables_are_the_reference_shuffle(seed: int) -> None:
    perm, grad_index = opensimplex.tables(seed)
    assert sorted(perm.tolist()) == list(range(256))
    assert np.array_equal(grad_index, (perm % 24) * 3)
    assert not perm.flags.writeable
    assert not grad_index.flags.writeable
    reference = oracle.OpenSimplex(seed)
    assert np.array_equal(perm, reference._perm)
    assert np.array_equal(grad_index, reference._perm_grad_index3)


def test_seeds_give_different_noise() -> None:
    x = np.linspace(0, 10, 50)
    assert not np.array_equal(opensimplex.noise2(0, x, 0.3), opensimplex.noise2(1, x, 0.3))
    assert not np.array_equal(opensimplex.noise2(0, x, 0.3), opensimplex.noise2(-1, x, 0.3))


def test_table_cache_is_computed_once_under_concurrency() -> None:
    seeds = [2**62 + 17 * k for k in range(16)]  # seeds no other test has cached
    threads = 8
    barrier = threading.Barrier(threads)

    def fetch(_: int) -> list[int]:
        barrier.wait()
        return [id(opensimplex.tables(seed)) for seed in seeds]

    with ThreadPoolExecutor(threads) as pool:
        identities = list(pool.map(fetch, range(threads)))
    assert all(ids == identities[0] for ids in identities)


def test_concurrent_evaluation_equals_sequential() -> None:
    axis = np.arange(24) * 0.05
    seeds = [3 + k for k in range(8)]
    expected = {seed: _grid(seed, [axis, axis, axis]) for seed in seeds}
    barrier = threading.Barrier(len(seeds))

    def evaluate(seed: int) -> np.ndarray:
        barrier.wait()
        return _grid(seed, [axis, axis, axis])

    with ThreadPoolExecutor(len(seeds)) as pool:
        results = dict(zip(seeds, pool.map(evaluate, seeds), strict=True))
    assert all(np.array_equal(results[seed], expected[seed]) for seed in seeds)


def test_cache_is_bounded_and_evicted_seed_recomputes_the_same_tables() -> None:
    first = 2**61 + 5
    before = opensimplex.tables(first)
    for k in range(1, opensimplex.TABLE_CACHE_SIZE + 1):
        opensimplex.tables(first + k)
    after = opensimplex.tables(first)
    assert after is not before  # evicted: the cache holds at most TABLE_CACHE_SIZE seeds
    assert np.array_equal(after[0], before[0])
    assert np.array_equal(after[1], before[1])
