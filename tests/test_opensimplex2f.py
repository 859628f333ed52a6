"""Values of OpenSimplex2 "fast" against KdotJPG's Java reference, near and far from the origin.

Argument checking, broadcasting and dtypes are tested for all families in a shared test file;
this one is about the values.
"""

from __future__ import annotations

import csv
import functools
import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from worldgen.noise import opensimplex2f

REFERENCE_CSV = Path(__file__).parent / "data" / "opensimplex2_reference.csv"

# Reference evaluator name -> (our evaluator, number of coordinates).
VARIANTS: dict[str, tuple[Callable[..., Any], int]] = {
    "noise2": (opensimplex2f.noise2, 2),
    "noise2_ImproveX": (opensimplex2f.noise2_improve_x, 2),
    "noise3_ImproveXY": (opensimplex2f.noise3_improve_xy, 3),
    "noise3_ImproveXZ": (opensimplex2f.noise3_improve_xz, 3),
    "noise3_Fallback": (opensimplex2f.noise3_fallback, 3),
    "noise4_ImproveXYZ_ImproveXY": (opensimplex2f.noise4_improve_xyz_improve_xy, 4),
    "noise4_ImproveXYZ_ImproveXZ": (opensimplex2f.noise4_improve_xyz_improve_xz, 4),
    "noise4_ImproveXYZ": (opensimplex2f.noise4_improve_xyz, 4),
    "noise4_ImproveXY_ImproveZW": (opensimplex2f.noise4_improve_xy_improve_zw, 4),
    "noise4_Fallback": (opensimplex2f.noise4_fallback, 4),
}

# 2**40: the contract's "far from the origin", well past Java's int32 lattice base.
FAR = 2.0**40
MASK_64 = (1 << 64) - 1


@functools.cache
def _reference_rows(variant: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Seeds (int64), coordinates (n, dims float64) and values (float32) of one variant.

    Cached: callers must not modify the arrays.
    """
    dims = VARIANTS[variant][1]
    with REFERENCE_CSV.open(newline="") as file:
        rows = [
            r
            for r in csv.DictReader(file)
            if r["family"] == "opensimplex2f" and r["variant"] == variant
        ]
    seeds = np.array([int(r["seed"]) for r in rows], dtype=np.int64)
    coordinates = np.array([[float(r[k]) for k in "xyzw"[:dims]] for r in rows])
    # Java's Float.toString is the shortest decimal that parses back to the same float.
    values = np.array([np.float32(r["value"]) for r in rows], dtype=np.float32)
    return seeds, coordinates, values


@pytest.fixture(scope="module", params=sorted(VARIANTS))
def variant(request: pytest.FixtureRequest) -> str:
    return str(request.param)


def test_reference_csv_covers_every_variant_and_seed() -> None:
    for name in VARIANTS:
        seeds, _, _ = _reference_rows(name)
        assert len(seeds) == 500
        assert set(seeds.tolist()) == {-1, 0, 1, 42, 2**63 - 1}


def test_array_path_equals_reference_bits(variant: str) -> None:
    """Every reference value, bit for bit (the contract allows 1e-6; we match exactly)."""
    function, _ = VARIANTS[variant]
    seeds, coordinates, expected = _reference_rows(variant)
    actual = np.empty_like(expected)
    for seed in np.unique(seeds):
        rows = seeds == seed
        actual[rows] = function(int(seed), *coordinates[rows].T)
    worst = np.max(np.abs(actual.astype(np.float64) - expected))
    assert np.array_equal(actual.view(np.int32), expected.view(np.int32)), (
        f"{np.count_nonzero(actual != expected)} of {len(expected)} differ, worst by {worst:.3g}"
    )


def test_scalar_path_equals_array_path_bits(variant: str) -> None:
    function, _ = VARIANTS[variant]
    seeds, coordinates, _ = _reference_rows(variant)
    for seed, point in zip(seeds.tolist(), coordinates, strict=True):
        scalar = function(seed, *point.tolist())
        array = function(seed, *(np.array([c]) for c in point))
        assert type(scalar) is float
        assert np.float32(scalar).view(np.int32) == array.view(np.int32)[0], (seed, point)


def test_values_stay_within_unit_interval(variant: str) -> None:
    function, dims = VARIANTS[variant]
    points = np.random.default_rng(20220101).uniform(-500.0, 500.0, size=(dims, 200_000))
    for seed in (0, -1, 2**63 - 1):
        values = function(seed, *points)
        assert np.isfinite(values).all()
        assert np.abs(values).max() <= 1.0


def test_far_values_vary_like_near_values(variant: str) -> None:
    """At 2**40 the noise is as lively as near the origin.

    With a floor or round into Java's int32 (saturating, or poison in LLVM) the offset from the
    lattice base would be huge and every vertex out of range: the far values would be all zero.
    """
    function, dims = VARIANTS[variant]
    offsets = np.random.default_rng(7).uniform(0.0, 100.0, size=(dims, 5_000))
    near = function(3, *offsets)
    far = function(3, *(offsets + FAR * np.array([1, -1, 1, -1][:dims])[:, None]))
    assert np.isfinite(far).all()
    assert np.abs(far).max() <= 1.0
    assert far.std() > 0.5 * near.std()


def _signed_64(value: int) -> int:
    """Wrap a Python int to Java's signed 64-bit ``long``."""
    value &= MASK_64
    return value - (1 << 64) if value >> 63 else value


def _python_grad2(seed: int, xsvp: int, ysvp: int, dx: np.float32, dy: np.float32) -> np.float32:
    hashed = _signed_64((seed ^ xsvp ^ ysvp) * opensimplex2f.HASH_MULTIPLIER)
    hashed ^= hashed >> opensimplex2f.HASH_SHIFT_2D
    gi = hashed & opensimplex2f.GRADIENT_MASK_2D
    table = opensimplex2f.GRADIENTS_2D
    return np.float32(table[gi] * dx + table[gi | 1] * dy)


def _python_noise2(seed: int, x: float, y: float) -> np.float32:
    """The reference's noise2 with unbounded Python ints for the lattice base (mod 2**64 hash)."""
    m = opensimplex2f
    s = m.SKEW_2D * (x + y)
    xs, ys = x + s, y + s
    xsb, ysb = math.floor(xs), math.floor(ys)
    xi, yi = np.float32(xs - xsb), np.float32(ys - ysb)
    xsbp, ysbp = _signed_64(xsb * m.PRIME_X), _signed_64(ysb * m.PRIME_Y)
    t = (xi + yi) * m.UNSKEW_2D_F32
    dx0, dy0 = xi + t, yi + t
    vertices = [(xsbp, ysbp, dx0, dy0, m.RSQUARED_2D - dx0 * dx0 - dy0 * dy0)]
    a1 = m.A1_FROM_T_2D * t + (m.A1_OFFSET_2D + vertices[0][4])
    far = m.FAR_VERTEX_OFFSET_2D
    vertices.append(
        (_signed_64(xsbp + m.PRIME_X), _signed_64(ysbp + m.PRIME_Y), dx0 - far, dy0 - far, a1)
    )
    if dy0 > dx0:
        dx2, dy2 = dx0 - m.UNSKEW_2D_F32, dy0 - m.UNSKEW_2D_PLUS_1_F32
        middle = (xsbp, _signed_64(ysbp + m.PRIME_Y))
    else:
        dx2, dy2 = dx0 - m.UNSKEW_2D_PLUS_1_F32, dy0 - m.UNSKEW_2D_F32
        middle = (_signed_64(xsbp + m.PRIME_X), ysbp)
    vertices.append((*middle, dx2, dy2, m.RSQUARED_2D - dx2 * dx2 - dy2 * dy2))
    value = np.float32(0.0)
    for xv, yv, dx, dy, a in vertices:
        if a > 0:
            value += (a * a) * (a * a) * _python_grad2(seed, xv, yv, dx, dy)
    return np.float32(value)


FAR_POINTS_2D = [
    (FAR + 0.37, -FAR + 0.81),
    (-FAR - 12.25, FAR / 3),
    (3 * FAR + 0.5, 5 * FAR - 0.125),
    (2.0**45 + 0.75, 2.0**44 + 0.5),
    (-(2.0**46), -(2.0**46) + 0.25),
]


@pytest.mark.parametrize("seed", [0, -1, 2**63 - 1])
def test_noise2_far_from_origin_matches_exact_integer_evaluation(seed: int) -> None:
    """noise2 beyond the int32 range equals an evaluation with exact Python-int lattice bases.

    Near points check the Python evaluation itself against the Java reference values.
    """
    seeds, coordinates, values = _reference_rows("noise2")
    for row in range(0, 500, 50):
        assert _python_noise2(int(seeds[row]), *coordinates[row]) == values[row]
    expected = [_python_noise2(seed, x, y) for x, y in FAR_POINTS_2D]
    assert max(abs(v) for v in expected) > 0.05  # a saturated int32 base would give zeros
    for (x, y), value in zip(FAR_POINTS_2D, expected, strict=True):
        assert np.float32(opensimplex2f.noise2(seed, x, y)) == value, (x, y)


@pytest.mark.parametrize(
    ("table", "width", "normalizer", "base"),
    [
        (opensimplex2f.GRADIENTS_2D, 2, opensimplex2f.NORMALIZER_2D, 24),
        (opensimplex2f.GRADIENTS_3D, 4, opensimplex2f.NORMALIZER_3D, 48),
        (opensimplex2f.GRADIENTS_4D, 4, opensimplex2f.NORMALIZER_4D, 160),
    ],
)
def test_gradient_tables_repeat_one_set_of_equal_lengths(
    table: np.ndarray, width: int, normalizer: float, base: int
) -> None:
    """Catches a mistyped table entry that the reference points happen not to reach."""
    gradients = table.reshape(-1, width).astype(np.float64) * normalizer
    lengths = np.linalg.norm(gradients, axis=1)
    np.testing.assert_allclose(lengths, lengths[0], rtol=1e-6)
    assert len({tuple(g) for g in gradients[:base].round(6)}) == base
    np.testing.assert_array_equal(gradients, np.resize(gradients[:base], gradients.shape))
    assert not table.flags.writeable


# --- The dense-grid path of noise3_improve_xz (separable 1-D axes) ----------------------------

CSV_SEEDS = (-1, 0, 1, 42, 2**63 - 1)
# Grid origins: near zero, negative, past the 32-bit range and far (2**40) from the origin.
GRID_ORIGINS = (0.0, -7.3, -3.1e9, FAR)
GRID_SPACING = 0.05
# Typed loosely: it returns arrays here, and has the grid_kernel attribute of grid evaluators.
NOISE3_IMPROVE_XZ: Callable[..., Any] = opensimplex2f.noise3_improve_xz


def _grid_axes(origin: float) -> list[np.ndarray]:
    """x, y, z axes of different lengths (a mixed-up axis changes the shape) from ``origin``."""
    return [origin + 0.37 * d + GRID_SPACING * np.arange(9 + 2 * d) for d in range(3)]


def _as_separable(axes: list[np.ndarray], dims: tuple[int, ...]) -> list[np.ndarray]:
    """Axis ``c`` as an array whose only long dimension is ``dims[c]``."""
    shaped = []
    for axis_values, dim in zip(axes, dims, strict=True):
        shape = [1] * len(dims)
        shape[dim] = axis_values.size
        shaped.append(axis_values.reshape(shape))
    return shaped


def _dense(separable: list[np.ndarray]) -> list[np.ndarray]:
    """Full copies of a separable broadcast: not separable, so they take the ufunc path."""
    return [np.array(a) for a in np.broadcast_arrays(*separable)]


@pytest.mark.parametrize("origin", GRID_ORIGINS)
@pytest.mark.parametrize("dims", [(2, 0, 1), (0, 1, 2)], ids=["terrain-yzx", "zyx"])
def test_grid_path_equals_array_path_bit_for_bit(origin: float, dims: tuple[int, ...]) -> None:
    evaluate = NOISE3_IMPROVE_XZ
    axes = _grid_axes(origin)
    separable = _as_separable(axes, dims)
    for seed in CSV_SEEDS:
        expected = evaluate(seed, *_dense(separable))
        # The grid kernel takes the grid (a silent fallback would hide it from the comparison).
        out = np.zeros((axes[1].size, axes[2].size, axes[0].size), dtype=np.float32)
        assert evaluate.grid_kernel(np.int64(seed), *axes, out)  # type: ignore[attr-defined]
        got = evaluate(seed, *separable)
        assert got.shape == expected.shape
        assert got.dtype == np.float32
        assert got.flags.c_contiguous
        assert np.array_equal(got.view(np.uint32), expected.view(np.uint32)), seed
        flat = [a.ravel() for a in _dense(separable)]
        for i in (0, flat[0].size // 2, flat[0].size - 1):
            assert float(got.ravel()[i]) == evaluate(seed, *(float(a[i]) for a in flat))


def test_grid_path_matches_reference_csv_points_on_a_grid() -> None:
    """A grid whose first sample is a CSV point gives the Java reference's bits there."""
    seeds, coordinates, expected = _reference_rows("noise3_ImproveXZ")
    for row in range(0, len(seeds), 10):
        axes = [np.array([c, c + 0.5]) for c in coordinates[row]]
        got = NOISE3_IMPROVE_XZ(int(seeds[row]), *_as_separable(axes, (2, 0, 1)))
        assert got.ravel()[0].view(np.uint32) == expected[row].view(np.uint32), row


def test_sparse_grid_falls_back_to_the_array_path() -> None:
    evaluate = NOISE3_IMPROVE_XZ
    # Samples 1000 apart: the lattice box is far too large for a table, so the grid kernel
    # declines and the ufunc computes the values.
    axes = [1000.0 * np.arange(50) + d for d in range(3)]
    out = np.zeros((50, 50, 50), dtype=np.float32)
    assert not evaluate.grid_kernel(np.int64(5), *axes, out)  # type: ignore[attr-defined]
    assert not out.any()
    separable = _as_separable(axes, (2, 0, 1))
    got = evaluate(5, *separable)
    expected = evaluate(5, *_dense(separable))
    assert np.array_equal(got.view(np.uint32), expected.view(np.uint32))
    assert np.abs(got).max() > 0.1
