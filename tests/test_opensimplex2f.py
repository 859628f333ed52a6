"""Values of OpenSimplex2 "fast" against KdotJPG's Java reference, near and far from the origin.

Three sets of Java values (:mod:`opensimplex2_reference`): points within 50 of the origin
("near"), points far from it up to the ends of the int range the reference floors or rounds
into ("far"), and points beyond that range ("beyond"). Beyond it the reference is undefined and
this port deliberately continues with int64 lattice bases: there the Java values are those of
the reference with its ``fastFloor`` and ``fastRound`` widened to return a ``long``, and a
transcription of the reference written here with exact (Python int) lattice bases checks the
same, itself checked against all three sets first.

Argument checking, broadcasting and dtypes are tested for all families in a shared test file;
this one is about the values.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import opensimplex2_reference as reference
import pytest

from worldgen.noise import opensimplex2f

FAMILY = "opensimplex2f"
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
NEAR_SEEDS = {-1, 0, 1, 42, 2**63 - 1}
FAR_SEEDS = {0, -1, 42, 2**63 - 1, -(2**63), -0x61C8864680B583EB}


def _reference_rows(
    variant: str, dataset: str = "near"
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Seeds (int64), coordinates (n, dims float64) and values (float32) of one variant in one
    set ("near", "far" or "beyond")."""
    far, beyond = dataset != "near", dataset == "beyond"
    seeds, columns, values = reference.vectors(FAMILY, variant, far=far, beyond=beyond)
    return seeds, np.stack(columns, axis=1), values


@pytest.fixture(scope="module", params=sorted(VARIANTS))
def variant(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture(scope="module", params=["near", "far", "beyond"])
def dataset(request: pytest.FixtureRequest) -> str:
    return str(request.param)


def test_reference_csv_covers_every_variant_and_seed() -> None:
    for name in VARIANTS:
        seeds, _, _ = _reference_rows(name)
        assert len(seeds) == 500
        assert set(seeds.tolist()) == NEAR_SEEDS


def test_far_vectors_reach_the_ends_of_the_reference_int_range(variant: str) -> None:
    """The far set: every seed, all inside the range where the reference's int casts are exact,
    some lattice coordinate within 3% of each end of it, no point within 500 of the origin."""
    seeds, coordinates, _ = _reference_rows(variant, "far")
    assert set(seeds.tolist()) == FAR_SEEDS
    assert len(seeds) >= 250
    columns = list(coordinates.T)
    assert np.all(reference.defined_margin(FAMILY, variant, *columns) > 0)
    lattice = np.array(reference.lattice_coordinates(FAMILY, variant, *columns))
    assert lattice.max() > 0.97 * 2**31
    assert lattice.min() < -0.97 * 2**31
    assert np.all(np.abs(coordinates).max(axis=1) >= 500)
    # The ladder: 1e3 to 1e8 across float32's 2**24, each on lattice points and half-integers.
    assert reference.ladder_missing(columns) == []
    # And the edge: some int cast within one lattice unit of the int range's end.
    assert reference.defined_margin(FAMILY, variant, *columns).min() <= 1.0


def test_beyond_vectors_lie_beyond_the_reference_int_range(variant: str) -> None:
    """The beyond set: every seed, every point with an int cast the reference saturates, from
    just past the int range (the nearest point's largest cast within 5 times 2**31) to beyond
    2**48, below 2**52 (where float64 still holds fractions)."""
    seeds, coordinates, values = _reference_rows(variant, "beyond")
    assert set(seeds.tolist()) == FAR_SEEDS
    assert len(seeds) >= 200
    columns = list(coordinates.T)
    assert np.all(reference.defined_margin(FAMILY, variant, *columns) < 0)
    casts = np.abs(reference.int_casts(FAMILY, variant, *columns)).max(axis=0)
    assert casts.min() < 5 * 2**31
    assert 2**48 < casts.max() < 2**52
    assert np.abs(values).max() > 0.5


def test_array_path_equals_reference_bits(variant: str, dataset: str) -> None:
    """Every reference value, bit for bit (the contract allows 1e-6; we match exactly)."""
    function, _ = VARIANTS[variant]
    seeds, coordinates, expected = _reference_rows(variant, dataset)
    actual = np.empty_like(expected)
    for seed in np.unique(seeds):
        rows = seeds == seed
        actual[rows] = function(int(seed), *coordinates[rows].T)
    worst = np.max(np.abs(actual.astype(np.float64) - expected))
    assert np.array_equal(actual.view(np.int32), expected.view(np.int32)), (
        f"{np.count_nonzero(actual != expected)} of {len(expected)} differ, worst by {worst:.3g}"
    )


def test_scalar_path_equals_array_path_bits(variant: str, dataset: str) -> None:
    function, _ = VARIANTS[variant]
    seeds, coordinates, _ = _reference_rows(variant, dataset)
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


def test_gradient_tables_are_the_reference_bits() -> None:
    for dims in (2, 3, 4):
        ours = getattr(opensimplex2f, f"GRADIENTS_{dims}D")
        theirs = reference.gradient_table(FAMILY, dims)
        assert np.array_equal(ours.view(np.uint32), theirs.view(np.uint32)), dims


# --- A transcription of the reference with exact lattice bases ------------------------------
# Written from the Java, operation for operation: float32 numpy scalars where the Java has float
# (numpy keeps float32 op Python number in float32), Python floats where it has double, Python
# ints wrapped to 64 bits where it has long. Only the lattice bases differ: the Java's int casts
# saturate beyond 2**31, these are exact at any size (``base_bits=32`` hashes them wrapped to 32
# bits, the bug of a port that keeps an int32 base, for the negative control).

F32 = np.float32
RSQUARED_2D, RSQUARED_3D, RSQUARED_4D = F32(0.5), F32(0.6), F32(0.6)
U2 = reference.UNSKEW_2D
UNSKEW_4D, LATTICE_STEP_4D = F32(0.309016994374947), F32(0.2)


def _grad(seed: int, vertex: tuple[int, ...], offsets: tuple[np.float32, ...]) -> np.float32:
    """The reference's ``grad``: the hashed gradient of ``vertex`` (its prime-multiplied
    coordinates; only their low 64 bits count) dotted with ``offsets``."""
    dims = len(offsets)
    hash_ = seed
    for term in vertex:
        hash_ ^= term
    gi = reference.gradient_offset(hash_, dims)
    g = reference.gradient_table(FAMILY, dims)
    if dims == 2:
        return F32(g[gi] * offsets[0] + g[gi | 1] * offsets[1])
    if dims == 3:
        return F32(g[gi] * offsets[0] + g[gi | 1] * offsets[1] + g[gi | 2] * offsets[2])
    dx, dy, dz, dw = offsets
    return F32((g[gi] * dx + g[gi | 1] * dy) + (g[gi | 2] * dz + g[gi | 3] * dw))


def _premultiplied(base: int, prime: int, base_bits: int) -> int:
    """The hash term ``base * prime`` of a lattice base (wrapped to ``base_bits`` bits first)."""
    if base_bits == 32:
        base = (base + 2**31) % 2**32 - 2**31
    return reference.wrap64(base * prime)


def _round(value: float) -> int:
    """The reference's fastRound: half away from zero, via +-0.5 and truncation."""
    return int(value - 0.5) if value < 0 else int(value + 0.5)


def _transcribed_base2(seed: int, xs: float, ys: float, *, base_bits: int) -> np.float32:
    xsb, ysb = math.floor(xs), math.floor(ys)
    xi, yi = F32(xs - xsb), F32(ys - ysb)
    px, py = reference.PRIME_X, reference.PRIME_Y
    xsbp, ysbp = _premultiplied(xsb, px, base_bits), _premultiplied(ysb, py, base_bits)
    t = (xi + yi) * F32(U2)
    dx0, dy0 = xi + t, yi + t
    value = F32(0)
    a0 = RSQUARED_2D - dx0 * dx0 - dy0 * dy0
    if a0 > 0:
        value = (a0 * a0) * (a0 * a0) * _grad(seed, (xsbp, ysbp), (dx0, dy0))
    a1 = F32(2 * (1 + 2 * U2) * (1 / U2 + 2)) * t + (F32(-2 * (1 + 2 * U2) * (1 + 2 * U2)) + a0)
    if a1 > 0:
        dx1, dy1 = dx0 - F32(1 + 2 * U2), dy0 - F32(1 + 2 * U2)
        value += (a1 * a1) * (a1 * a1) * _grad(seed, (xsbp + px, ysbp + py), (dx1, dy1))
    if dy0 > dx0:
        dx2, dy2, vertex = dx0 - F32(U2), dy0 - F32(U2 + 1), (xsbp, ysbp + py)
    else:
        dx2, dy2, vertex = dx0 - F32(U2 + 1), dy0 - F32(U2), (xsbp + px, ysbp)
    a2 = RSQUARED_2D - dx2 * dx2 - dy2 * dy2
    if a2 > 0:
        value += (a2 * a2) * (a2 * a2) * _grad(seed, vertex, (dx2, dy2))
    return F32(value)


def _transcribed_base3(seed: int, xr: float, yr: float, zr: float, *, base_bits: int) -> np.float32:
    """The two cubic lattices of the BCC lattice: on each, the closest vertex and the next."""
    bases = [_round(c) for c in (xr, yr, zr)]
    ri = [F32(c - b) for c, b in zip((xr, yr, zr), bases, strict=True)]
    signs = [int(F32(-1.0) - r) | 1 for r in ri]  # -1 where the offset is positive, else 1
    absolute = [F32(s) * -r for s, r in zip(signs, ri, strict=True)]
    primes = (reference.PRIME_X, reference.PRIME_Y, reference.PRIME_Z)
    vertex = [_premultiplied(b, p, base_bits) for b, p in zip(bases, primes, strict=True)]
    value = F32(0)
    a = (RSQUARED_3D - ri[0] * ri[0]) - (ri[1] * ri[1] + ri[2] * ri[2])
    for lattice in (0, 1):
        if a > 0:
            value += (a * a) * (a * a) * _grad(seed, tuple(vertex), tuple(ri))
        ax, ay, az = absolute
        # The second-closest vertex: one step along the axis of the largest |offset|.
        axis = 0 if ax >= ay and ax >= az else 1 if ay > ax and ay >= az else 2
        b = a + absolute[axis] + absolute[axis]
        if b > 1:
            b -= 1
            step = list(vertex)
            step[axis] -= signs[axis] * primes[axis]
            offsets = list(ri)
            offsets[axis] = ri[axis] + signs[axis]
            value += (b * b) * (b * b) * _grad(seed, tuple(step), tuple(offsets))
        if lattice == 1:
            break
        absolute = [F32(0.5) - c for c in absolute]
        ri = [F32(s) * c for s, c in zip(signs, absolute, strict=True)]
        a += (F32(0.75) - absolute[0]) - (absolute[1] + absolute[2])
        vertex = [v + ((s >> 1) & p) for v, s, p in zip(vertex, signs, primes, strict=True)]
        signs = [-s for s in signs]
        seed ^= reference.SEED_FLIP_3D
    return F32(value)


def _transcribed_base4(
    seed: int, xs: float, ys: float, zs: float, ws: float, *, base_bits: int
) -> np.float32:
    """Five copies of the A4 lattice, 0.2 apart along the diagonal: one vertex from each."""
    bases = [math.floor(c) for c in (xs, ys, zs, ws)]
    si = [F32(c - b) for c, b in zip((xs, ys, zs, ws), bases, strict=True)]
    si_sum = (si[0] + si[1]) + (si[2] + si[3])
    starting_lattice = int(float(si_sum) * 1.25)
    seed = reference.wrap64(seed + starting_lattice * reference.SEED_OFFSET_4D)
    starting_offset = F32(starting_lattice) * -LATTICE_STEP_4D
    si = [c + starting_offset for c in si]
    ssi = (si_sum + starting_offset * F32(4)) * UNSKEW_4D
    primes = (reference.PRIME_X, reference.PRIME_Y, reference.PRIME_Z, reference.PRIME_W)
    vertex = [_premultiplied(b, p, base_bits) for b, p in zip(bases, primes, strict=True)]
    value = F32(0)
    for i in range(5):
        # Step to the simplex vertex with the largest skewed offset, if it beats the base's score.
        score0 = 1.0 + float(ssi) * (-1.0 / float(UNSKEW_4D))
        for axis in range(4):
            others = [si[axis] > si[k] if k < axis else si[axis] >= si[k] for k in range(4)]
            # float >= double compares in double in Java; numpy would round score0 to float32.
            if all(others[k] for k in range(4) if k != axis) and float(si[axis]) >= score0:
                vertex[axis] += primes[axis]
                si[axis] -= F32(1)
                ssi -= UNSKEW_4D
                break
        d = tuple(c + ssi for c in si)
        a = (d[0] * d[0] + d[1] * d[1]) + (d[2] * d[2] + d[3] * d[3])
        if a < RSQUARED_4D:
            a -= RSQUARED_4D
            a *= a
            value += a * a * _grad(seed, tuple(vertex), d)
        if i == 4:
            break
        si = [c + LATTICE_STEP_4D for c in si]
        ssi += F32(LATTICE_STEP_4D * F32(4)) * UNSKEW_4D
        seed = reference.wrap64(seed - reference.SEED_OFFSET_4D)
        if i == starting_lattice:
            vertex = [v - p for v, p in zip(vertex, primes, strict=True)]
            seed = reference.wrap64(seed + reference.SEED_OFFSET_4D * 5)
    return F32(value)


def transcribed(variant: str, seed: int, *point: float, base_bits: int = 64) -> np.float32:
    """The reference's ``variant`` at one point, with lattice bases of ``base_bits`` bits."""
    columns = [np.array([c]) for c in point]
    lattice = [float(t[0]) for t in reference.lattice_coordinates(FAMILY, variant, *columns)]
    if len(point) == 2:
        return _transcribed_base2(seed, *lattice, base_bits=base_bits)
    if len(point) == 3:
        return _transcribed_base3(seed, *lattice, base_bits=base_bits)
    return _transcribed_base4(seed, *lattice, base_bits=base_bits)


def test_transcription_equals_the_reference(variant: str, dataset: str) -> None:
    """The transcription reproduces the Java values it is checked against (every 3rd row),
    beyond the int range the widened reference's."""
    seeds, coordinates, expected = _reference_rows(variant, dataset)
    for i in range(0, len(seeds), 3):
        got = transcribed(variant, int(seeds[i]), *coordinates[i].tolist())
        assert got.view(np.uint32) == expected[i].view(np.uint32), (seeds[i], coordinates[i])


# Beyond the int range: from just past it (2**33) to 2**46 (where float64 still resolves 1/64 of
# a unit), every axis far, with mixed signs and fractions.
BEYOND_MAGNITUDES = (2.0**33, -(2.0**35), 2.0**40, -(2.0**43), 2.0**46)
BEYOND_SIGNS = (1, -1, -1, 1)
BEYOND_FRACTIONS = (0.25, 0.625, 0.875, 0.125)
BEYOND_SEEDS = (0, -1, 2**63 - 1)


def beyond_points(dims: int) -> list[list[float]]:
    points = []
    for k, magnitude in enumerate(BEYOND_MAGNITUDES):
        fractions = np.roll(BEYOND_FRACTIONS, k)
        points.append(
            [
                magnitude * BEYOND_SIGNS[axis] * (1 + 0.37 * axis) + fractions[axis] * (axis + 1)
                for axis in range(dims)
            ]
        )
    return points


def test_beyond_the_int_range_equals_the_transcription(variant: str) -> None:
    """Where the reference's int casts saturate (the documented difference of the port), the
    values are the reference's algorithm with exact lattice bases, bit for bit."""
    function, dims = VARIANTS[variant]
    points = beyond_points(dims)
    columns = [np.array(c) for c in zip(*points, strict=True)]
    assert np.all(reference.defined_margin(FAMILY, variant, *columns) < 0)
    for seed in BEYOND_SEEDS:
        expected = np.array([transcribed(variant, seed, *p) for p in points], dtype=np.float32)
        assert np.abs(expected).max() > 0.05  # a saturated or lost base would give zeros
        got = function(seed, *columns)
        assert np.array_equal(got.view(np.uint32), expected.view(np.uint32)), seed


def test_beyond_the_int_range_a_32_bit_base_is_caught(variant: str) -> None:
    """The comparison above can fail: 32-bit lattice bases give other values there."""
    function, dims = VARIANTS[variant]
    points = beyond_points(dims)
    wrapped = np.array([transcribed(variant, 42, *p, base_bits=32) for p in points])
    got = function(42, *(np.array(c) for c in zip(*points, strict=True)))
    assert np.count_nonzero(got != wrapped) >= len(points) - 1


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


def test_grid_path_matches_reference_csv_points_on_a_grid(dataset: str) -> None:
    """A grid whose first sample is a CSV point gives the Java reference's bits there."""
    seeds, coordinates, expected = _reference_rows("noise3_ImproveXZ", dataset)
    for row in range(0, len(seeds), 10 if dataset == "near" else 1):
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
