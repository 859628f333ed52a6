"""Values of the 2014 OpenSimplex against the Java reference samples and the `opensimplex` package.

The package (lmas/opensimplex) is a faithful port of Kurt Spencer's v1.1 Java with int64 lattice
coordinates, so it serves as an oracle for any seed and for coordinates far beyond the Java's
32-bit range. Argument checking, broadcasting and dtypes are covered by the shared API tests.
"""

from __future__ import annotations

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
REFERENCE_TOLERANCE = 1e-12  # the contract's bound against the Java output
SEEDS = [0, 1, -1, 42, -123456789, 2**63 - 1, -(2**63), 7_046_029_254_386_353_131]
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


@pytest.mark.parametrize("dimensions", [2, 3, 4])
def test_far_coordinates_stay_defined_and_equal_oracle(dimensions: int) -> None:
    # Beyond 2**31 the Java's int floor saturates; int64 lattice coordinates keep the
    # intended value, which the package (int64 floor too) also computes.
    rng = np.random.default_rng(dimensions)
    axes = [rng.uniform(-FAR, FAR, 5) for _ in range(dimensions)]
    axes[0] = np.concatenate([axes[0], FAR + np.arange(8) * 0.05, -FAR - np.arange(8) * 0.05])
    values = _grid(99, axes)
    assert np.isfinite(values).all()
    assert np.abs(values).max() <= 1.0
    assert np.abs(values).max() > 0.1  # not collapsed to zero by lost precision
    assert np.array_equal(values, _oracle_grid(99, axes))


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
