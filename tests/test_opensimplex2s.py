"""Values of OpenSimplex2S against KdotJPG's Java reference and an independent brute force.

Three sets of Java values (:mod:`opensimplex2_reference`): points within 50 of the origin
("near"), points far from it up to the ends of the int range the reference floors into ("far"),
and points beyond that range ("beyond"). Beyond it the reference is undefined and this port
deliberately continues with int64 lattice bases: there the Java values are those of the
reference with its ``fastFloor`` widened to return a ``long``, and the brute force (every
lattice vertex in range, summed in float64, written from the algorithm rather than the Java)
checks every evaluator too.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import opensimplex2_reference as reference
import pytest
from numpy.typing import NDArray

from worldgen.noise import _grid
from worldgen.noise import opensimplex2s as os2s

FAMILY = "opensimplex2s"

# Reference (Java) evaluator name -> ours.
VARIANTS: dict[str, Callable[..., Any]] = {
    "noise2": os2s.noise2,
    "noise2_ImproveX": os2s.noise2_improve_x,
    "noise3_ImproveXY": os2s.noise3_improve_xy,
    "noise3_ImproveXZ": os2s.noise3_improve_xz,
    "noise3_Fallback": os2s.noise3_fallback,
    "noise4_ImproveXYZ_ImproveXY": os2s.noise4_improve_xyz_improve_xy,
    "noise4_ImproveXYZ_ImproveXZ": os2s.noise4_improve_xyz_improve_xz,
    "noise4_ImproveXYZ": os2s.noise4_improve_xyz,
    "noise4_ImproveXY_ImproveZW": os2s.noise4_improve_xy_improve_zw,
    "noise4_Fallback": os2s.noise4_fallback,
}
FAR_SEEDS = {0, -1, 42, 2**63 - 1, -(2**63), -0x61C8864680B583EB}

# Float32 error of the reference's arithmetic against the float64 brute force below; a wrong
# lattice vertex or hash changes values by orders of magnitude more.
BRUTE_FORCE_TOLERANCE = 2e-5
# The reference's 3D evaluator skips some vertices that are in range: its rules "if vertex A is
# in range then B and C are not" do not always hold, so about 5% of points miss a contribution
# with a small falloff (at most 2.3e-3 seen over 400,000 random points). The bit-exact tests
# above pin our values to the reference; against the brute force 3D gets this bound, and most
# points must still agree to BRUTE_FORCE_TOLERANCE.
REFERENCE_SKIPS_TOLERANCE_3D = 5e-3
AGREEING_FRACTION = 0.9
# Random points per seed of the near-origin comparison: dense enough that every 4D lookup-table
# cell is visited many times (256 cells; a vertex code missing from one shows up).
BRUTE_FORCE_POINTS = 20_000


def dimensions_of(variant: str) -> int:
    return reference.dimensions_of(variant)


def reference_arrays(
    variant: str, dataset: str = "near"
) -> tuple[NDArray[np.int64], list[NDArray[np.float64]], NDArray[np.float32]]:
    """Seeds, coordinate columns and expected float32 values of one variant's rows in one set
    ("near", "far" or "beyond")."""
    far, beyond = dataset != "near", dataset == "beyond"
    return reference.vectors(FAMILY, variant, far=far, beyond=beyond)


@pytest.fixture(params=["near", "far", "beyond"])
def dataset(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.mark.parametrize("variant", VARIANTS)
def test_far_vectors_reach_the_ends_of_the_reference_int_range(variant: str) -> None:
    """The far set: every seed, all inside the range where the reference's int casts are exact
    (for 4D that includes 4 times each lattice coordinate), some cast within 3% of each end of
    it, no point within 500 of the origin."""
    seeds, coordinates, _ = reference_arrays(variant, "far")
    assert set(seeds.tolist()) == FAR_SEEDS
    assert len(seeds) >= 250
    assert np.all(reference.defined_margin(FAMILY, variant, *coordinates) > 0)
    casts = np.array(reference.int_casts(FAMILY, variant, *coordinates))
    assert casts.max() > 0.97 * 2**31
    assert casts.min() < -0.97 * 2**31
    assert np.all(np.abs(coordinates).max(axis=0) >= 500)
    # The ladder: 1e3 to 1e8 across float32's 2**24, each on lattice points and half-integers.
    assert reference.ladder_missing(coordinates) == []
    # And the edge: some int cast within one lattice unit of the int range's end.
    assert reference.defined_margin(FAMILY, variant, *coordinates).min() <= 1.0


@pytest.mark.parametrize("variant", VARIANTS)
def test_beyond_vectors_lie_beyond_the_reference_int_range(variant: str) -> None:
    """The beyond set: every seed, every point with an int cast the reference saturates, from
    just past the int range (the nearest point's largest cast within 5 times 2**31) to beyond
    2**48, below 2**52 (where float64 still holds fractions)."""
    seeds, coordinates, values = reference_arrays(variant, "beyond")
    assert set(seeds.tolist()) == FAR_SEEDS
    assert len(seeds) >= 200
    assert np.all(reference.defined_margin(FAMILY, variant, *coordinates) < 0)
    casts = np.abs(reference.int_casts(FAMILY, variant, *coordinates)).max(axis=0)
    assert casts.min() < 5 * 2**31
    assert 2**48 < casts.max() < 2**52
    assert np.abs(values).max() > 0.5


@pytest.mark.parametrize("variant", VARIANTS)
def test_array_path_equals_reference_bit_for_bit(variant: str, dataset: str) -> None:
    seeds, coordinates, expected = reference_arrays(variant, dataset)
    if dataset == "near":
        assert len(expected) == 500
        assert {-1, 2**63 - 1} <= set(seeds.tolist())
    evaluate = VARIANTS[variant]
    for seed in np.unique(seeds):
        rows = seeds == seed
        got = evaluate(int(seed), *(c[rows] for c in coordinates))
        assert got.dtype == np.float32
        np.testing.assert_array_equal(got.view(np.uint32), expected[rows].view(np.uint32))


def array_path(
    variant: str, dataset: str = "near"
) -> tuple[NDArray[np.int64], list[NDArray[np.float64]], Any]:
    """The rows' seeds and coordinates, and the array path's values for them."""
    seeds, coordinates, _ = reference_arrays(variant, dataset)
    values = np.empty(len(seeds), dtype=np.float32)
    for seed in np.unique(seeds):
        rows = seeds == seed
        values[rows] = VARIANTS[variant](int(seed), *(c[rows] for c in coordinates))
    return seeds, coordinates, values


@pytest.mark.parametrize("variant", VARIANTS)
def test_scalar_path_equals_array_path_bit_for_bit(variant: str, dataset: str) -> None:
    seeds, coordinates, array_values = array_path(variant, dataset)
    evaluate = VARIANTS[variant]
    scalar_values = [
        evaluate(int(seed), *(float(c[i]) for c in coordinates))
        for i, seed in enumerate(seeds.tolist())
    ]
    assert all(type(value) is float for value in scalar_values)
    # The scalar path widens the kernel's float32 to a Python float, which is exact.
    np.testing.assert_array_equal(np.array(scalar_values), array_values.astype(np.float64))


@pytest.mark.parametrize("dimensions", [2, 3, 4])
def test_gradient_tables_are_the_reference_bits(dimensions: int) -> None:
    ours = getattr(os2s, f"GRADIENTS_{dimensions}D")
    theirs = reference.gradient_table(FAMILY, dimensions)
    np.testing.assert_array_equal(ours.view(np.uint32), theirs.view(np.uint32))


# --- An independent brute force: every lattice vertex near the point, in float64 --------------
# Each evaluator is one of three lattices behind one of the reference's input transforms
# (opensimplex2_reference.lattice_coordinates): the brute forces sum over the lattice vertices
# around the transformed point, with the reference's hash and gradient tables.


# numpy int64 array arithmetic wraps modulo 2**64 like Java long, and >> is arithmetic.
PRIMES = (reference.PRIME_X, reference.PRIME_Y, reference.PRIME_Z, reference.PRIME_W)
# The lattices' geometry, in float64: the A2 unskew, the falloff radii squared (2/3, 3/4, 4/5)
# and the A4 unskew (the reference's float constant, widened).
UNSKEW_2D = reference.UNSKEW_2D
UNSKEW_4D = float(np.float32(-0.138196601125011))
RADIUS_SQUARED = {2: 2.0 / 3.0, 3: 0.75, 4: 0.8}


def gradient_index(hash_: NDArray[np.int64], dimensions: int) -> NDArray[np.int64]:
    hash_ = hash_ * reference.HASH_MULTIPLIER
    shifted = hash_ ^ (hash_ >> reference.HASH_SHIFTS[dimensions])
    return np.asarray(shifted & reference.GRADIENT_MASKS[dimensions])


def vertex_hash(seed: int, bases: list[NDArray[np.int64]], steps: list[int]) -> Any:
    hash_ = np.full_like(bases[0], seed)
    for base, step, prime in zip(bases, steps, PRIMES, strict=False):
        hash_ = hash_ ^ (base + step) * prime
    return hash_


def contribution(seed: int, bases: list[Any], steps: list[int], d: list[Any]) -> Any:
    """Falloff times extrapolation of the vertex ``bases + steps`` at offsets ``d``."""
    dimensions = len(d)
    gradients = reference.gradient_table(FAMILY, dimensions).astype(np.float64)
    a = RADIUS_SQUARED[dimensions] - sum(c * c for c in d)
    gi = gradient_index(vertex_hash(seed, bases, steps), dimensions)
    extrapolation = sum(gradients[gi | k] * d[k] for k in range(dimensions))
    return np.where(a > 0, a**4 * extrapolation, 0.0)


def brute_force_base2(seed: int, xs: Any, ys: Any, *, base_bits: int = 64) -> Any:
    """The A2 lattice: a sum over the 4x4 skewed vertices around each point.

    ``base_bits=32`` wraps the lattice base to 32 bits before hashing: the bug the far tests
    must catch.
    """
    bases = [np.floor(xs).astype(np.int64), np.floor(ys).astype(np.int64)]
    fx, fy = xs - bases[0], ys - bases[1]
    if base_bits == 32:
        bases = [b.astype(np.int32).astype(np.int64) for b in bases]
    value = np.zeros_like(xs)
    for offset in np.ndindex(4, 4):
        steps = [o - 1 for o in offset]
        skewed_d = [fx - steps[0], fy - steps[1]]
        t = (skewed_d[0] + skewed_d[1]) * UNSKEW_2D
        value += contribution(seed, bases, steps, [c + t for c in skewed_d])
    return value


def brute_force_base3(seed: int, xr: Any, yr: Any, zr: Any) -> Any:
    """The BCC lattice: both cubic lattices' vertices around each point.

    Lattice 0: integer vertices, the seed. Lattice 1: vertices at integer - 1/2, hashed at the
    integer, with the flipped seed.
    """
    rotated = (xr, yr, zr)
    bases = [np.floor(r).astype(np.int64) for r in rotated]
    fractions = [r - b for r, b in zip(rotated, bases, strict=True)]
    value = np.zeros_like(xr)
    for lattice_seed, shift in ((seed, 0.0), (seed ^ reference.SEED_FLIP_3D, 0.5)):
        for offset in np.ndindex(4, 4, 4):
            steps = [o - 1 for o in offset]
            d = [f - s + shift for f, s in zip(fractions, steps, strict=True)]
            value += contribution(lattice_seed, bases, steps, d)
    return value


def brute_force_base4(seed: int, xs: Any, ys: Any, zs: Any, ws: Any) -> Any:
    """The A4 lattice: all 4**4 vertex offsets the reference's lookup codes can name."""
    skewed = (xs, ys, zs, ws)
    bases = [np.floor(c).astype(np.int64) for c in skewed]
    fractions = [c - b for c, b in zip(skewed, bases, strict=True)]
    value = np.zeros_like(xs)
    for offset in np.ndindex(4, 4, 4, 4):
        steps = [o - 1 for o in offset]
        skewed_d = [f - s for f, s in zip(fractions, steps, strict=True)]
        t = sum(skewed_d) * UNSKEW_4D
        value += contribution(seed, bases, steps, [c + t for c in skewed_d])
    return value


def brute_force(variant: str, seed: int, *coordinates: Any) -> Any:
    """``variant`` as the brute force of its lattice at the reference's transformed point."""
    lattice = reference.lattice_coordinates(FAMILY, variant, *coordinates)
    if len(lattice) == 2:
        return brute_force_base2(seed, *lattice)
    if len(lattice) == 3:
        return brute_force_base3(seed, *lattice)
    return brute_force_base4(seed, *lattice)


def brute_force_tolerance(variant: str) -> float:
    return REFERENCE_SKIPS_TOLERANCE_3D if dimensions_of(variant) == 3 else BRUTE_FORCE_TOLERANCE


def assert_agrees_with_brute_force(got: Any, expected: Any, tolerance: float) -> None:
    difference = np.abs(np.asarray(got, dtype=np.float64) - expected)
    assert difference.max() <= tolerance
    assert np.mean(difference <= BRUTE_FORCE_TOLERANCE) >= AGREEING_FRACTION


@pytest.mark.parametrize("variant", VARIANTS)
def test_brute_force_agrees_near_origin(variant: str) -> None:
    # Dense random sampling: for 4D this also checks that each sub-cell's vertex list in the
    # lookup table holds every vertex in range (a dropped code shows up as a mismatch).
    rng = np.random.default_rng(20220101)
    points = rng.uniform(-20.0, 20.0, size=(dimensions_of(variant), BRUTE_FORCE_POINTS))
    for seed in (0, -1, 2**63 - 1):
        assert_agrees_with_brute_force(
            VARIANTS[variant](seed, *points),
            brute_force(variant, seed, *points),
            brute_force_tolerance(variant),
        )


def far_points(far: float, dimensions: int) -> list[NDArray[np.float64]]:
    """40 points near ``far`` on every axis, with exactly representable fractions."""
    fractions = np.linspace(0.03, 0.97, 40)
    return [far + np.roll(fractions, 7 * axis) for axis in range(dimensions)]


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("far", [2.0**33, -(2.0**35), 2.0**40])
def test_far_coordinates_use_a_64_bit_lattice_base(variant: str, far: float) -> None:
    # Beyond the int range the reference's int floor saturates (a 32-bit one wraps) and the hash
    # names the wrong vertices: our documented difference. The brute force floors in int64 and
    # works in float64.
    points = far_points(far, dimensions_of(variant))
    assert np.all(reference.defined_margin(FAMILY, variant, *points) < 0)
    got = VARIANTS[variant](42, *points)
    assert np.all(np.isfinite(got))
    assert np.all(np.abs(got) <= 1.0)
    assert np.ptp(got) > 0.1  # varies along the points, not a constant from a clamped base
    assert_agrees_with_brute_force(
        got, brute_force(variant, 42, *points), brute_force_tolerance(variant)
    )


@pytest.mark.parametrize("variant", VARIANTS)
def test_brute_force_agrees_with_the_widened_reference_beyond_the_int_range(variant: str) -> None:
    # Two oracles of the documented extension, one from the algorithm, one from the Java: they
    # agree as the reference and the brute force do near the origin.
    seeds, coordinates, expected = reference_arrays(variant, "beyond")
    for seed in np.unique(seeds):
        rows = seeds == seed
        assert_agrees_with_brute_force(
            expected[rows],
            brute_force(variant, int(seed), *(c[rows] for c in coordinates)),
            brute_force_tolerance(variant),
        )


@pytest.mark.parametrize("far", [2.0**33, 2.0**40])
def test_far_comparison_rejects_a_32_bit_lattice_base(far: float) -> None:
    # The far test above can fail: a 32-bit lattice base gives values far outside its tolerance.
    x, y = far_points(far, 2)
    xs, ys = reference.lattice_coordinates(FAMILY, "noise2", x, y)
    difference = os2s.noise2(42, x, y) - brute_force_base2(42, xs, ys, base_bits=32)
    assert np.abs(difference).max() > 100 * BRUTE_FORCE_TOLERANCE


@pytest.mark.parametrize("variant", VARIANTS)
def test_values_stay_in_unit_range(variant: str) -> None:
    rng = np.random.default_rng(7)
    points = rng.uniform(-1000.0, 1000.0, size=(dimensions_of(variant), 200_000))
    values = VARIANTS[variant](123456789, *points)
    assert np.all(np.isfinite(values))
    assert values.min() >= -1.0
    assert values.max() <= 1.0
    # The normalization brings the extremes close to +-1; a broken table would not.
    assert np.abs(values).max() > 0.7


# Squared length of every 3D gradient before normalization: (2.2247..., 2.2247..., 1) and
# (3.0862..., 1.1721..., 0) both have this length, (1 + sqrt(6))**2 / 2 + 1 / 2 ... as listed.
GRADIENT_3D_SQUARED_LENGTH = 2 * 2.22474487139**2 + 1


@pytest.mark.parametrize(
    ("table", "width", "normalizer", "squared_length"),
    [
        pytest.param(os2s.GRADIENTS_2D, 2, os2s.NORMALIZER_2D, 1.0, id="2d"),
        pytest.param(os2s.GRADIENTS_3D, 4, os2s.NORMALIZER_3D, GRADIENT_3D_SQUARED_LENGTH, id="3d"),
        pytest.param(os2s.GRADIENTS_4D, 4, os2s.NORMALIZER_4D, 1.0, id="4d"),
    ],
)
def test_gradient_tables_have_equal_length_gradients(
    table: NDArray[np.float32], width: int, normalizer: float, squared_length: float
) -> None:
    # Catches a mistyped digit in the transcribed gradient sets.
    rows = table.reshape(-1, width).astype(np.float64) * normalizer
    np.testing.assert_allclose((rows**2).sum(axis=1), squared_length, rtol=1e-5)
    assert not table.flags.writeable


def test_lookup_4d_vertex_lists_are_increasing() -> None:
    # Contributions are summed in list order; the reference lists each sub-cell's vertex codes
    # in increasing order, so a transcription slip usually breaks the order.
    assert len(os2s.LOOKUP_4D_RANGES) == 4**4 + 1
    assert np.all(np.diff(os2s.LOOKUP_4D_RANGES) >= 10)
    for line in os2s._LOOKUP_4D_VERTEX_CODES:
        codes = [int(code, 16) for code in line.split()]
        assert codes == sorted(set(codes))


# --- The dense-grid path (separable 1-D axes) -------------------------------------------------

GRID_EVALUATORS: dict[str, Callable[..., Any]] = {
    "noise2": os2s.noise2,
    "noise3_improve_xz": os2s.noise3_improve_xz,
}
# Grid origins: near zero, negative, past the 32-bit range and far (2**40) from the origin.
GRID_ORIGINS = (0.0, -7.3, -3.1e9, 2.0**40)
GRID_SPACING = 0.05


def csv_seeds() -> list[int]:
    seeds, _, _ = reference_arrays("noise2")
    return sorted(set(seeds.tolist()))


def grid_axes(dimensions: int, origin: float) -> list[Any]:
    """Axes of different lengths (so a mixed-up axis changes the shape) from ``origin``."""
    return [origin + 0.37 * d + GRID_SPACING * np.arange(9 + 2 * d) for d in range(dimensions)]


def as_separable(axes: list[Any], dims: tuple[int, ...]) -> list[Any]:
    """Axis ``c`` as an array whose only long dimension is ``dims[c]``."""
    shaped = []
    for axis_values, dim in zip(axes, dims, strict=True):
        shape = [1] * len(dims)
        shape[dim] = axis_values.size
        shaped.append(axis_values.reshape(shape))
    return shaped


def bits(values: NDArray[np.float32]) -> NDArray[np.uint32]:
    return values.view(np.uint32)


@pytest.mark.parametrize("name", GRID_EVALUATORS)
@pytest.mark.parametrize("origin", GRID_ORIGINS)
def test_grid_path_equals_array_path_bit_for_bit(name: str, origin: float) -> None:
    evaluate = GRID_EVALUATORS[name]
    dimensions = dimensions_of(name)
    axes = grid_axes(dimensions, origin)
    # The terrain's layout ([y, z, x] or [y, x]) and the reversed one.
    layouts = [
        tuple(range(dimensions))[::-1],
        (2, 0, 1)[:dimensions] if dimensions == 3 else (0, 1),
    ]
    for seed in csv_seeds():
        for dims in layouts:
            separable = as_separable(axes, dims)
            got = evaluate(seed, *separable)
            # Full copies are not separable: the ufunc path, the scalar kernel per element.
            dense = [np.array(a) for a in np.broadcast_arrays(*separable)]
            expected = evaluate(seed, *dense)
            assert got.shape == expected.shape
            assert got.dtype == np.float32
            assert got.flags.c_contiguous
            np.testing.assert_array_equal(bits(got), bits(expected))
            flat = [a.ravel() for a in dense]
            for i in (0, flat[0].size // 2, flat[0].size - 1):
                assert float(got.ravel()[i]) == evaluate(seed, *(float(a[i]) for a in flat))


@pytest.mark.parametrize("name", GRID_EVALUATORS)
def test_grid_path_matches_reference_csv_points_on_a_grid(name: str, dataset: str) -> None:
    # A grid whose axes are one CSV point's coordinates plus a neighbour: its first sample is
    # that point, so the grid path reproduces the Java reference bits.
    seeds, coordinates, expected = reference_arrays(
        {"noise2": "noise2", "noise3_improve_xz": "noise3_ImproveXZ"}[name], dataset
    )
    evaluate = GRID_EVALUATORS[name]
    dims = tuple(range(len(coordinates)))
    for row in range(0, len(seeds), 25 if dataset == "near" else 1):
        axes = [np.array([c[row], c[row] + 0.5]) for c in coordinates]
        got = evaluate(int(seeds[row]), *as_separable(axes, dims))
        assert got.ravel()[0] == expected[row]


@pytest.mark.parametrize("name", GRID_EVALUATORS)
def test_sparse_grid_falls_back_to_the_array_path(name: str) -> None:
    evaluate = GRID_EVALUATORS[name]
    dimensions = dimensions_of(name)
    # Samples 1000 apart: the lattice box is far too large for a table, so the grid kernel
    # declines and the ufunc computes the same values.
    axes = [1000.0 * np.arange(50) + d for d in range(dimensions)]
    out = np.zeros([a.size for a in axes], dtype=np.float32)
    assert not evaluate.grid_kernel(np.int64(5), *axes, out)  # type: ignore[attr-defined]
    separable = as_separable(axes, tuple(range(dimensions))[::-1])
    got = evaluate(5, *separable)
    expected = evaluate(5, *[np.array(a) for a in np.broadcast_arrays(*separable)])
    np.testing.assert_array_equal(bits(got), bits(expected))


@pytest.mark.parametrize(
    ("shapes", "separable"),
    [
        (((1, 1, 4), (3, 1, 1), (1, 5, 1)), True),
        (((4,), (3, 1), (5, 1, 1)), True),
        (((1, 1, 4), (3, 1, 4), (1, 5, 1)), False),  # y has two long dimensions
        (((1, 1, 4), (1, 1, 4), (1, 5, 1)), False),  # x and y share a dimension
        (((1, 1, 4), (), (1, 5, 1)), False),  # a scalar coordinate
    ],
)
def test_separable_axes_detection(shapes: tuple[tuple[int, ...], ...], separable: bool) -> None:
    arrays = [np.zeros(shape) for shape in shapes]
    found = _grid.separable_axes(arrays)
    assert (found is not None) == separable
    if found is not None:
        axes, dims = found
        assert [a.ndim for a in axes] == [1, 1, 1]
        assert len(set(dims)) == 3
